#include "ajar/core/inputs.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <set>

#include "ajar/core/image_io.hpp"

namespace ajar {

namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::optional<fs::path> FindCompanion(const fs::path& dir, const std::string& stem, const std::string& suffix,
                                      const std::vector<std::string>& exts) {
  for (const auto& e : exts) {
    fs::path p = dir / (stem + suffix + e);
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p;
  }
  return std::nullopt;
}

InputItem MakeItem(const fs::path& image) {
  InputItem item;
  item.image = image;
  item.stem = image.stem().string();
  const fs::path dir = image.parent_path().empty() ? fs::path(".") : image.parent_path();
  const std::vector<std::string> img_ext = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".webp"};
  item.right = FindCompanion(dir, item.stem, "_right", img_ext);
  item.depth = FindCompanion(dir, item.stem, "_depth", {".png", ".tif", ".tiff", ".exr"});
  item.scan = FindCompanion(dir, item.stem, "_scan", {".csv", ".json"});
  item.cloud = FindCompanion(dir, item.stem, "_cloud", {".pcd"});
  if (!item.cloud) item.cloud = FindCompanion(dir, item.stem, "", {".pcd"});
  item.gravity = FindCompanion(dir, item.stem, "_gravity", {".json"});
  return item;
}

}  // namespace

bool IsCompanionStem(const std::string& stem) {
  return EndsWith(stem, "_right") || EndsWith(stem, "_depth") || EndsWith(stem, "_scan") || EndsWith(stem, "_cloud") ||
         EndsWith(stem, "_gravity");
}

namespace {

InputItem ErrorItem(const fs::path& path, const std::string& why) {
  InputItem bad;
  bad.image = path;
  bad.stem = path.stem().string();
  bad.error = path.string() + ": " + why;  // "FILE: why", as every reader writes it
  return bad;
}

/// What is wrong with a path that is not a regular file, or "" when it is one.
std::string NotAFileReason(const fs::path& p) {
  std::error_code ec;
  const fs::file_status link = fs::symlink_status(p, ec);
  if (ec) return "cannot stat: " + ec.message();
  if (fs::is_symlink(link)) {
    const fs::file_status target = fs::status(p, ec);
    if (ec || !fs::exists(target)) return "dangling symbolic link (its target does not exist)";
    if (fs::is_regular_file(target)) return "";
    return "symbolic link to something that is not a regular file";
  }
  if (fs::is_regular_file(link)) return "";
  if (fs::is_fifo(link)) return "a FIFO (named pipe), not a regular file: not read (it could block forever)";
  if (fs::is_socket(link)) return "a socket, not a regular file";
  if (fs::is_block_file(link) || fs::is_character_file(link)) return "a device, not a regular file";
  return "not a regular file";
}

/// Image files under `dir` (its sub-folders too when `recursive`; symbolic links to folders are not
/// followed, so a link loop cannot recurse). A folder that cannot be read and an entry with an
/// image extension that is no readable regular file become error items: nothing is dropped silently.
void Walk(const fs::path& dir, bool recursive, const std::vector<std::string>& exts, std::vector<fs::path>& found,
          std::vector<InputItem>& errors) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec), end;
  if (ec) {
    errors.push_back(ErrorItem(dir, "cannot read folder: " + ec.message()));
    return;
  }
  std::vector<fs::path> subdirs;
  for (; it != end; it.increment(ec)) {
    if (ec) {
      errors.push_back(ErrorItem(dir, "error while listing the folder: " + ec.message()));
      break;
    }
    const fs::path p = it->path();
    std::error_code e2;
    if (it->is_directory(e2) && !it->is_symlink(e2)) {
      if (recursive) subdirs.push_back(p);
      continue;
    }
    const std::string ext = Lower(p.extension().string());
    if (std::find(exts.begin(), exts.end(), ext) == exts.end()) continue;
    if (IsCompanionStem(p.stem().string())) continue;
    const std::string why = NotAFileReason(p);
    if (!why.empty()) {
      errors.push_back(ErrorItem(p, why));
      continue;
    }
    if (::access(p.c_str(), R_OK) != 0) {
      errors.push_back(ErrorItem(p, "not readable (permission denied)"));
      continue;
    }
    found.push_back(p);
  }
  std::sort(subdirs.begin(), subdirs.end());
  for (const auto& d : subdirs) Walk(d, recursive, exts, found, errors);
}

}  // namespace

std::vector<InputItem> CollectInputs(const std::vector<fs::path>& paths, const InputOptions& options) {
  const std::vector<std::string>& exts = options.extensions.empty() ? ImageExtensions() : options.extensions;
  std::vector<InputItem> items;
  for (const auto& arg : paths) {
    std::error_code ec;
    if (fs::is_directory(arg, ec)) {
      std::vector<fs::path> found;
      std::vector<InputItem> errors;
      Walk(arg, options.recursive, exts, found, errors);
      // Files and error items in one sorted order, so an error line sits where its file would.
      std::vector<InputItem> here;
      for (const auto& p : found) here.push_back(MakeItem(p));
      for (auto& e : errors) here.push_back(std::move(e));
      std::stable_sort(here.begin(), here.end(), [](const InputItem& a, const InputItem& b) { return a.image < b.image; });
      for (auto& i : here) items.push_back(std::move(i));
    } else if (fs::exists(fs::symlink_status(arg, ec)) || fs::is_symlink(fs::symlink_status(arg, ec))) {
      const std::string why = NotAFileReason(arg);
      items.push_back(why.empty() ? MakeItem(arg) : ErrorItem(arg, why));
    } else {
      items.push_back(ErrorItem(arg, "no such file or folder"));
    }
  }
  return items;
}

Progress::Progress(std::size_t total, std::string what, bool enabled, double line_every_s)
    : total_(total), what_(std::move(what)), enabled_(enabled), tty_(isatty(STDERR_FILENO) == 1),
      line_every_s_(line_every_s), start_(std::chrono::steady_clock::now()), last_(start_) {}

Progress::~Progress() { Finish(); }

double Progress::Rate() const {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return s > 0 ? static_cast<double>(done_) / s : 0.0;
}

void Progress::Tick(bool failed) {
  ++done_;
  failed_ += failed ? 1 : 0;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (tty_ || std::chrono::duration<double>(now - last_).count() >= line_every_s_) {
    last_ = now;
    Draw(false);
  }
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) Draw(true);
}

void Progress::Draw(bool final_line) {
  char buf[256];
  const double rate = Rate();
  if (tty_) {
    const int width = 30;
    const int filled = total_ ? static_cast<int>(width * done_ / total_) : width;
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(width, '.');
    std::snprintf(buf, sizeof buf, "\r[%s] %zu/%zu %s, %zu failed, %.1f/s", bar.c_str(), done_, total_, what_.c_str(),
                  failed_, rate);
    std::cerr << buf << (final_line ? "\n" : "") << std::flush;
  } else {
    std::snprintf(buf, sizeof buf, "%zu/%zu %s, %zu failed, %.1f/s", done_, total_, what_.c_str(), failed_, rate);
    std::cerr << buf << '\n' << std::flush;
  }
}

void BatchReport::Add(const std::string& input, const std::optional<std::string>& error) {
  ++processed;
  if (error) failures.emplace_back(input, *error);
}

int BatchReport::Summarise(const std::string& what) const {
  if (failures.empty()) return 0;
  std::cerr << failures.size() << " of " << processed << " " << what << " failed:\n";
  for (const auto& [input, why] : failures) {
    // Readers already name the file; do not repeat it.
    if (why.rfind(input, 0) == 0) std::cerr << "  " << why << '\n';
    else std::cerr << "  " << input << ": " << why << '\n';
  }
  return 1;
}

}  // namespace ajar
