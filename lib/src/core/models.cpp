#include "ajar/core/models.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <stdexcept>
#include <system_error>

namespace ajar {

namespace fs = std::filesystem;

namespace {

/// <prefix>/share/ajar/models for the file this function was loaded from (libajar_core.so, or the
/// executable when linked statically): <prefix>/lib[/<arch>]/libajar_core.so → <prefix>.
std::vector<fs::path> InstalledModelDirs() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&InstalledModelDirs), &info) == 0 || info.dli_fname == nullptr) return {};
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::path(info.dli_fname), ec);
  if (ec) return {};
  std::vector<fs::path> out;
  // lib/libajar_core.so, lib/x86_64-linux-gnu/libajar_core.so, bin/ajar (static).
  for (fs::path dir = p.parent_path(); out.size() < 2 && dir.has_parent_path() && dir != dir.root_path();
       dir = dir.parent_path())
    out.push_back(dir.parent_path() / "share" / "ajar" / "models");
  return out;
}

bool IsDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

}  // namespace

std::vector<fs::path> ModelSearchPath(const fs::path& model_dir) {
  if (!model_dir.empty()) return {model_dir};
  std::vector<fs::path> out;
  auto add = [&](const fs::path& p) {
    if (!IsDir(p)) return;
    for (const auto& q : out)
      if (std::error_code ec; fs::equivalent(p, q, ec)) return;
    out.push_back(p);
  };
  if (const char* env = std::getenv("AJAR_MODEL_DIR"); env && *env) out.push_back(env);  // kept even when absent: named in errors
  for (const auto& p : InstalledModelDirs()) add(p);
#ifdef AJAR_SOURCE_DIR
  add(fs::path(AJAR_SOURCE_DIR) / "models");
#endif
  return out;
}

std::optional<fs::path> FindModel(const std::string& name, const fs::path& model_dir) {
  for (const auto& dir : ModelSearchPath(model_dir)) {
    std::error_code ec;
    const fs::path p = dir / name;
    if (fs::is_regular_file(p, ec)) return p;
  }
  return std::nullopt;
}

fs::path RequireModel(const std::string& name, const fs::path& model_dir) {
  if (auto p = FindModel(name, model_dir)) return *p;
  std::string list;
  for (const auto& dir : ModelSearchPath(model_dir)) list += "\n  " + dir.string();
  if (list.empty()) list = "\n  (no model folder: no AJAR_MODEL_DIR, no installed share/ajar/models, no source tree)";
  throw std::runtime_error("no " + name + " found; looked in" + list +
                           (model_dir.empty() ? "\nset AJAR_MODEL_DIR (or --model-dir) to the folder holding it"
                                              : "\n(the given model folder)"));
}

}  // namespace ajar
