// Hand-made geometry for the features tests: depth images of planes, scans of lines.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "ajar/core/camera.hpp"
#include "ajar/core/laser.hpp"

namespace ajar::test {

/// Depth (z) image of the plane n·p + d = 0 seen by `cam`, Gaussian noise σ = k z².
inline cv::Mat PlaneDepth(const PinholeCamera& cam, const Eigen::Vector3d& n, double d, double k, std::mt19937_64& rng) {
  cv::Mat depth(cam.height, cam.width, CV_32FC1);
  std::normal_distribution<double> g(0, 1);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d r = cam.UnprojectToRay({u, v});
      const double den = n.dot(r);
      const double t = std::abs(den) > 1e-9 ? -d / den : -1;
      const double z = t * r.z();
      depth.at<float>(v, u) = t > 0 ? static_cast<float>(z + k * z * z * g(rng)) : std::numeric_limits<float>::quiet_NaN();
    }
  return depth;
}

/// A scan (laser frame) of the vertical planes given as 2D lines n·x + c = 0 (n unit), nearest hit per beam.
inline LaserScan LineScan(const std::vector<std::pair<Eigen::Vector2d, double>>& lines, double sigma, std::mt19937_64& rng) {
  LaserScan s;
  s.angle_min_rad = -2.35619449;
  s.angle_increment_rad = 0.25 * M_PI / 180;
  s.range_max_m = 5.6;
  std::normal_distribution<double> g(0, sigma);
  for (int i = 0; i < 1081; ++i) {
    const double a = s.AngleRad(static_cast<std::size_t>(i));
    const Eigen::Vector2d dir(std::cos(a), std::sin(a));
    double best = std::numeric_limits<double>::quiet_NaN();
    for (const auto& [n, c] : lines) {
      const double den = n.dot(dir);
      if (std::abs(den) < 1e-9) continue;
      const double t = -c / den;
      if (t > 0 && !(t >= best)) best = t;
    }
    s.ranges_m.push_back(std::isfinite(best) && best < s.range_max_m ? best + g(rng) : std::numeric_limits<double>::quiet_NaN());
  }
  return s;
}

}  // namespace ajar::test
