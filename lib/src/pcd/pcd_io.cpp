#include "ajar/pcd/pcd_io.hpp"

#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "ajar/core/image_io.hpp"
#include "../common/pcl_log.hpp"

namespace ajar {

Eigen::Matrix3Xd LoadPcd(const std::filesystem::path& path) {
  RequireReadableFile(path);
  detail::ApplyPclLogLevel();
  // Read the untyped blob first so a file without x/y/z is an error, not a silent cloud of zeros.
  pcl::PCLPointCloud2 blob;
  pcl::PCDReader reader;
  int rc = -1;
  try {
    // The header first: PCL 1.13's read() goes on after a header it could not parse and crashes
    // (SIGSEGV on a text file named .pcd), so read() runs only on a header that parsed, has x y z
    // fields and points.
    Eigen::Vector4f origin;
    Eigen::Quaternionf orientation;
    int version = 0, data_type = 0;
    unsigned int data_idx = 0;
    if (reader.readHeader(path.string(), blob, origin, orientation, version, data_type, data_idx) < 0)
      throw std::runtime_error(path.string() + ": cannot read PCD (not a PCD header)");
    if (blob.fields.empty() || static_cast<std::uint64_t>(blob.width) * blob.height == 0)
      throw std::runtime_error(path.string() + ": PCD header declares no fields or no points");
    blob = pcl::PCLPointCloud2{};
    rc = reader.read(path.string(), blob);
  } catch (const std::runtime_error&) {
    throw;
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": cannot read PCD: " + e.what());
  }
  if (rc < 0) throw std::runtime_error(path.string() + ": cannot read PCD (corrupt header or data)");
  // x, y, z must be single 4-byte floats inside the point record, and the data must hold every
  // point: pcl::fromPCLPointCloud2 copies 4 bytes per axis without checking (a header declaring
  // `SIZE 4 2 4` overflowed the buffer, found by fuzz/fuzz_pcd.cpp).
  for (const char* axis : {"x", "y", "z"}) {
    const auto it = std::find_if(blob.fields.begin(), blob.fields.end(), [&](const pcl::PCLPointField& f) { return f.name == axis; });
    if (it == blob.fields.end()) throw std::runtime_error(path.string() + ": PCD has no '" + axis + "' field");
    if (it->datatype != pcl::PCLPointField::FLOAT32 || it->count != 1)
      throw std::runtime_error(path.string() + ": PCD field '" + axis + "' must be one 4-byte float (SIZE 4, TYPE F, COUNT 1)");
    if (static_cast<std::uint64_t>(it->offset) + 4 > blob.point_step)
      throw std::runtime_error(path.string() + ": PCD field '" + axis + "' lies outside the point record (SIZE entries wrong?)");
  }
  if (blob.data.size() < static_cast<std::uint64_t>(blob.point_step) * blob.width * blob.height)
    throw std::runtime_error(path.string() + ": PCD data holds fewer bytes than WIDTH x HEIGHT points");
  pcl::PointCloud<pcl::PointXYZ> cloud;
  pcl::fromPCLPointCloud2(blob, cloud);
  Eigen::Matrix3Xd pts(3, static_cast<Eigen::Index>(cloud.size()));
  Eigen::Index n = 0;
  for (const auto& p : cloud.points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) pts.col(n++) = Eigen::Vector3d(p.x, p.y, p.z);
  pts.conservativeResize(3, n);
  return pts;
}

void SavePcd(const Eigen::Matrix3Xd& points, const std::filesystem::path& path) {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.reserve(points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    cloud.emplace_back(static_cast<float>(points(0, i)), static_cast<float>(points(1, i)), static_cast<float>(points(2, i)));
  if (pcl::io::savePCDFileBinary(path.string(), cloud) < 0) throw std::runtime_error(path.string() + ": cannot write PCD");
}

}  // namespace ajar
