// 2D laser scans (sensor_msgs/LaserScan fields) and their reading.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <vector>

namespace ajar {

/// Ranges beyond this are never a return (long-range 2D lidars reach ~300 m): invalid beams.
inline constexpr double kMaxLaserRangeM = 1000.0;

/// One planar laser scan in the laser frame (x forward, y left, z up; angle counter-clockwise
/// from x). Ranges that are not finite, not positive, outside [range_min_m, range_max_m] or beyond
/// kMaxLaserRangeM are invalid.
struct LaserScan {
  double angle_min_rad = 0.0;        ///< angle of ranges_m[0]
  double angle_increment_rad = 0.0;  ///< angle step between consecutive ranges (may be negative)
  double range_min_m = 0.0;          ///< smaller ranges are invalid
  double range_max_m = 1e9;          ///< larger ranges are invalid (e.g. no return)
  std::vector<double> ranges_m;      ///< one range per beam; NaN/inf = no return

  /// Angle of beam i, radians.
  double AngleRad(std::size_t i) const { return angle_min_rad + angle_increment_rad * static_cast<double>(i); }
  /// True when beam i holds a usable range.
  bool Valid(std::size_t i) const;
  /// Valid beams as 2D points (x, y) in the laser frame, metres.
  std::vector<Eigen::Vector2d> PointsInLaser() const;
};

/// Reads a scan from CSV (`angle_rad,range_m` per line; an optional header line; '#' comments;
/// angles must be evenly spaced) or JSON (`{angle_min, angle_increment, ranges[, range_min, range_max]}`,
/// null ranges = no return). Format chosen by extension (.csv / .json). Throws std::runtime_error
/// "FILE: line N: problem" for empty files, non-numeric values, uneven angles, and "FILE: field
/// 'X': problem" for a geometry no scanner has: |angle_min| > 2π, an increment of 0 or above 2π
/// in magnitude, beams spanning more than one turn, range_min < 0, range_max <= range_min.
LaserScan LoadLaserScan(const std::filesystem::path& path);

/// Writes a scan as CSV `angle_rad,range_m` with a header line; invalid beams written as "nan".
void SaveLaserScanCsv(const LaserScan& scan, const std::filesystem::path& path);

}  // namespace ajar
