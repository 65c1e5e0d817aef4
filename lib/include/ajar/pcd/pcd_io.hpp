// PCD point-cloud files (PCL's format) in and out: the one module that links pcl_io, so that a
// consumer of the other modules does not load PCL (issue 32).
#pragma once

#include <Eigen/Core>
#include <filesystem>

namespace ajar {

/// Reads a PCD file (any PCL point type with x y z) into a 3×N matrix in the file's frame, metres,
/// dropping non-finite points. Throws std::runtime_error naming the file and the problem (missing,
/// empty, not a PCD header, no points, no x/y/z field, corrupt data).
/// Thread safety: reentrant (no shared state).
Eigen::Matrix3Xd LoadPcd(const std::filesystem::path& path);

/// Writes a 3×N cloud (metres) as binary PCD (pcl::PointXYZ, float32). Throws std::runtime_error
/// naming the file when it cannot be written.
/// Thread safety: reentrant.
void SavePcd(const Eigen::Matrix3Xd& points, const std::filesystem::path& path);

}  // namespace ajar
