// Small helpers shared by the test executables.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "ajar/core/rig.hpp"

namespace ajar::test {

/// A fresh empty folder under the system temp dir (unique per process and name).
inline std::filesystem::path TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("ajar_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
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

}  // namespace ajar::test
