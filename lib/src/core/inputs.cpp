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
  return item;
}

}  // namespace

bool IsCompanionStem(const std::string& stem) {
  return EndsWith(stem, "_right") || EndsWith(stem, "_depth") || EndsWith(stem, "_scan") || EndsWith(stem, "_cloud");
}

std::vector<InputItem> CollectInputs(const std::vector<fs::path>& paths, const InputOptions& options) {
  const std::vector<std::string>& exts = options.extensions.empty() ? ImageExtensions() : options.extensions;
  std::vector<InputItem> items;
  for (const auto& arg : paths) {
    std::error_code ec;
    if (fs::is_directory(arg, ec)) {
      std::vector<fs::path> found;
      auto consider = [&](const fs::directory_entry& e) {
        std::error_code ec2;
        if (!e.is_regular_file(ec2)) return;
        const std::string ext = Lower(e.path().extension().string());
        if (std::find(exts.begin(), exts.end(), ext) == exts.end()) return;
        if (IsCompanionStem(e.path().stem().string())) return;
        found.push_back(e.path());
      };
      if (options.recursive) {
        for (const auto& e : fs::recursive_directory_iterator(arg, fs::directory_options::skip_permission_denied, ec))
          consider(e);
      } else {
        for (const auto& e : fs::directory_iterator(arg, ec)) consider(e);
      }
      std::sort(found.begin(), found.end());
      for (const auto& p : found) items.push_back(MakeItem(p));
    } else if (fs::exists(arg, ec)) {
      items.push_back(MakeItem(arg));
    } else {
      InputItem bad;
      bad.image = arg;
      bad.stem = arg.stem().string();
      bad.error = "no such file or folder";
      items.push_back(bad);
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
