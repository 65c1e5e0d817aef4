// Small helpers shared by the test executables.
#pragma once

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "ajar/core/rig.hpp"

namespace ajar::test {

namespace detail {
/// The folders made by TempDir, removed when the test executable exits (set AJAR_KEEP_TEST_DIRS=1
/// to keep them for a look).
struct TempDirRegistry {
  std::vector<std::filesystem::path> dirs;
  ~TempDirRegistry() {
    if (std::getenv("AJAR_KEEP_TEST_DIRS")) return;
    for (const auto& d : dirs) {
      std::error_code ec;
      std::filesystem::remove_all(d, ec);
    }
  }
};
inline TempDirRegistry& TempDirs() {
  static TempDirRegistry registry;
  return registry;
}
}  // namespace detail

/// A fresh empty folder under the system temp dir (unique per process and name), removed at exit.
inline std::filesystem::path TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("ajar_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  detail::TempDirs().dirs.push_back(dir);
  return dir;
}

/// Writes text to a file and returns its path.
inline std::filesystem::path WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

/// An ideal stereo rig: two default 640×480 cameras, the right one `baseline_m` to the right.
inline Rig StereoTestRig(double baseline_m = 0.09) {
  Rig rig;
  rig.right = rig.left;
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
  right_from_left.translation() = Eigen::Vector3d(-baseline_m, 0, 0);
  rig.right_from_left = right_from_left;
  return rig;
}

/// The shared data folder (../shared next to the checkout), or empty when absent.
inline std::filesystem::path SharedDir() {
  const std::filesystem::path p = AJAR_SHARED_DIR;
  return std::filesystem::exists(p / "datasets") ? p : std::filesystem::path();
}

/// Expects `f` to throw std::runtime_error whose message holds every fragment.
template <class F>
void ExpectError(F&& f, std::initializer_list<std::string> fragments) {
  try {
    f();
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    for (const auto& frag : fragments) EXPECT_NE(std::string(e.what()).find(frag), std::string::npos) << e.what();
  }
}

/// The JSON objects of a JSON Lines file (empty lines skipped).
inline std::vector<nlohmann::json> ReadJsonLines(const std::filesystem::path& p) {
  std::vector<nlohmann::json> v;
  std::ifstream in(p);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) v.push_back(nlohmann::json::parse(line));
  return v;
}

}  // namespace ajar::test
