#include "ajar/features/depth_plane.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "../common/pcl_log.hpp"

namespace ajar::features {

void DepthPlaneOptions::Validate() const {
  if (!(mask_width_ratio > 0)) throw std::invalid_argument("DepthPlaneOptions.mask_width_ratio must be > 0");
  if (!(mask_height_ratio > 0)) throw std::invalid_argument("DepthPlaneOptions.mask_height_ratio must be > 0");
  if (!(min_mask_px >= 1)) throw std::invalid_argument("DepthPlaneOptions.min_mask_px must be >= 1");
  if (!(ransac_threshold_m > 0)) throw std::invalid_argument("DepthPlaneOptions.ransac_threshold_m must be > 0");
  if (!(noise_threshold_factor >= 0)) throw std::invalid_argument("DepthPlaneOptions.noise_threshold_factor must be >= 0");
  if (!(depth_noise_per_m >= 0)) throw std::invalid_argument("DepthPlaneOptions.depth_noise_per_m must be >= 0");
  if (ransac_iterations < 1) throw std::invalid_argument("DepthPlaneOptions.ransac_iterations must be >= 1");
  if (max_points < 10) throw std::invalid_argument("DepthPlaneOptions.max_points must be >= 10");
  if (min_valid_points < 3) throw std::invalid_argument("DepthPlaneOptions.min_valid_points must be >= 3");
  if (!(min_valid_fraction >= 0 && min_valid_fraction <= 1))
    throw std::invalid_argument("DepthPlaneOptions.min_valid_fraction must be in [0, 1]");
  if (min_inliers < 3) throw std::invalid_argument("DepthPlaneOptions.min_inliers must be >= 3");
  if (!(min_inlier_fraction >= 0 && min_inlier_fraction <= 1))
    throw std::invalid_argument("DepthPlaneOptions.min_inlier_fraction must be in [0, 1]");
}

Box2d PlaneMaskAboveBox(const Box2d& b, int width, int height, const DepthPlaneOptions& o) {
  const double mw = std::max(o.min_mask_px, o.mask_width_ratio * b.w);
  const double mh = std::max(o.min_mask_px, o.mask_height_ratio * b.h);
  const double cx = b.x + 0.5 * b.w;
  double x0 = cx - 0.5 * mw, x1 = cx + 0.5 * mw, y0 = b.y - mh, y1 = b.y;
  x0 = std::max(x0, -0.5), y0 = std::max(y0, -0.5);
  x1 = std::min(x1, width - 0.5), y1 = std::min(y1, height - 0.5);
  if (x1 <= x0 || y1 <= y0) return Box2d{x0, y0, 0, 0};
  return Box2d{x0, y0, x1 - x0, y1 - y0};
}

namespace {
Box2d Clip(const Box2d& a, double x0, double y0, double x1, double y1) {
  const double ax0 = std::max(a.x, x0), ay0 = std::max(a.y, y0);
  const double ax1 = std::min(a.x + a.w, x1), ay1 = std::min(a.y + a.h, y1);
  return Box2d{ax0, ay0, std::max(0.0, ax1 - ax0), std::max(0.0, ay1 - ay0)};
}
}  // namespace

Box2d PlaneMaskForHandle(const Box2d& b, const std::optional<Box2d>& front, int width, int height,
                         const DepthPlaneOptions& o) {
  Box2d m;
  if (b.h > 1.5 * b.w) {
    const double mw = std::max(o.min_mask_px, o.mask_height_ratio * b.w);
    const double mh = std::max(o.min_mask_px, o.mask_width_ratio * b.h);
    const double toward = front ? front->Centre().x() : 0.5 * width;
    const double gap = 0.5 * b.w;
    const double x0 = toward >= b.Centre().x() ? b.x + b.w + gap : b.x - gap - mw;
    m = Clip(Box2d{x0, b.Centre().y() - 0.5 * mh, mw, mh}, -0.5, -0.5, width - 0.5, height - 0.5);
  } else {
    m = PlaneMaskAboveBox(b, width, height, o);
  }
  if (front && m.Area() > 0) {
    const Box2d c = Clip(m, front->x + 2, front->y + 2, front->x + front->w - 2, front->y + front->h - 2);
    if (c.Area() >= 0.25 * m.Area()) m = c;
  }
  return m;
}

std::vector<Box2d> PlaneMaskCandidates(const Box2d& b, const std::optional<Box2d>& front, int width, int height,
                                       const DepthPlaneOptions& o) {
  std::vector<Box2d> out{PlaneMaskForHandle(b, front, width, height, o)};
  auto clip = [&](Box2d m) {
    m = Clip(m, -0.5, -0.5, width - 0.5, height - 0.5);
    if (front && m.Area() > 0) {
      const Box2d c = Clip(m, front->x + 2, front->y + 2, front->x + front->w - 2, front->y + front->h - 2);
      if (c.Area() >= 0.25 * m.Area()) m = c;
    }
    return m;
  };
  const double mw = std::max(o.min_mask_px, o.mask_width_ratio * b.w), mh = std::max(o.min_mask_px, o.mask_height_ratio * b.h);
  const double cx = b.Centre().x(), cy = b.Centre().y();
  out.push_back(clip(Box2d{cx - 0.5 * mw, b.y + b.h, mw, mh}));                                  // below
  const double sw = std::max(o.min_mask_px, b.w), sh = std::max(o.min_mask_px, 2.0 * b.h);
  out.push_back(clip(Box2d{b.x - 0.25 * b.w - sw, cy - 0.5 * sh, sw, sh}));                      // left
  out.push_back(clip(Box2d{b.x + 1.25 * b.w, cy - 0.5 * sh, sw, sh}));                           // right
  return out;
}

DepthPlaneFit FitDoorPlaneFromDepth(const cv::Mat& depth, const PinholeCamera& cam, const Box2d& box,
                                    const DepthPlaneOptions& o, const std::optional<Box2d>& front) {
  if (depth.empty()) throw std::invalid_argument("FitDoorPlaneFromDepth: depth must be a non-empty CV_32FC1 image in metres");
  return FitDoorPlaneInMask(depth, cam, PlaneMaskForHandle(box, front, depth.cols, depth.rows, o), o);
}

DepthPlaneFit FitDoorPlaneInMask(const cv::Mat& depth, const PinholeCamera& cam, const Box2d& mask,
                                 const DepthPlaneOptions& o) {
  o.Validate();
  if (depth.empty() || depth.type() != CV_32FC1)
    throw std::invalid_argument("FitDoorPlaneFromDepth: depth must be a non-empty CV_32FC1 image in metres");
  DepthPlaneFit fit;
  fit.mask = mask;
  if (fit.mask.Area() <= 0) {
    fit.reason = "plane mask above the box lies outside the image";
    return fit;
  }
  // Pixel centres inside the mask; (0,0) is the centre of the top-left pixel.
  const int u0 = static_cast<int>(std::ceil(fit.mask.x)), u1 = static_cast<int>(std::floor(fit.mask.x + fit.mask.w));
  const int v0 = static_cast<int>(std::ceil(fit.mask.y)), v1 = static_cast<int>(std::floor(fit.mask.y + fit.mask.h));
  const int nu = std::max(0, u1 - u0 + 1), nv = std::max(0, v1 - v0 + 1);
  if (nu * nv < 3) {
    fit.reason = "plane mask above the box has fewer than 3 pixels";
    return fit;
  }
  const int step = std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(nu) * nv / o.max_points))));
  // Undistorted ray per column/row would be exact only without distortion; compute per pixel.
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(static_cast<std::size_t>(o.max_points) + 64);
  double z_sum = 0;
  for (int v = v0; v <= v1 && v < depth.rows; v += step) {
    const float* row = depth.ptr<float>(v);
    for (int u = u0; u <= u1 && u < depth.cols; u += step) {
      ++fit.mask_px;
      const float z = row[u];
      if (!std::isfinite(z) || z <= 0.f) continue;
      const Eigen::Vector3d ray = cam.UnprojectToRay(Eigen::Vector2d(u, v));
      pts.push_back(ray * (static_cast<double>(z) / ray.z()));
      z_sum += z;
    }
  }
  fit.valid_px = static_cast<int>(pts.size());
  if (fit.valid_px < o.min_valid_points || fit.valid_px < o.min_valid_fraction * fit.mask_px) {
    fit.reason = "plane mask has " + std::to_string(fit.valid_px) + " valid depth pixels of " +
                 std::to_string(fit.mask_px) + " (glass or holes)";
    return fit;
  }
  const double z_mean = z_sum / fit.valid_px;
  const double sigma_z = o.depth_noise_per_m * z_mean * z_mean;
  fit.threshold_m = std::max(o.ransac_threshold_m, o.noise_threshold_factor * sigma_z);

  detail::ApplyPclLogLevel();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    (*cloud)[i] = pcl::PointXYZ(static_cast<float>(pts[i].x()), static_cast<float>(pts[i].y()), static_cast<float>(pts[i].z()));
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(false);  // refined below by our own least squares (with covariance)
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(fit.threshold_m);
  seg.setMaxIterations(o.ransac_iterations);
  seg.setInputCloud(cloud);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeffs;
  seg.segment(inliers, coeffs);
  const int n_in = static_cast<int>(inliers.indices.size());
  if (n_in < o.min_inliers || n_in < o.min_inlier_fraction * fit.valid_px) {
    fit.reason = "plane has " + std::to_string(n_in) + " inliers of " + std::to_string(fit.valid_px) + " points, need " +
                 std::to_string(std::max(o.min_inliers, static_cast<int>(std::ceil(o.min_inlier_fraction * fit.valid_px)))) +
                 " (not planar)";
    return fit;
  }
  // Refine on the inliers (least squares), re-select inliers once with the refined plane.
  auto refine = [&](const std::vector<int>& idx) {
    Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(idx.size()));
    for (std::size_t i = 0; i < idx.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = pts[static_cast<std::size_t>(idx[i])];
    return FitPlaneLeastSquares(m, sigma_z);
  };
  auto plane = refine(inliers.indices);
  if (plane) {
    std::vector<int> idx;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (std::abs(plane->normal_in_cam.dot(pts[i]) + plane->d_m) <= fit.threshold_m) idx.push_back(static_cast<int>(i));
    if (static_cast<int>(idx.size()) >= o.min_inliers)
      if (auto p2 = refine(idx)) plane = p2;
  }
  if (!plane) {
    fit.reason = "plane inliers are degenerate (collinear)";
    return fit;
  }
  fit.plane = *plane;
  fit.ok = true;
  return fit;
}

std::optional<DoorPlane> RefineDoorPlane(const cv::Mat& depth, const PinholeCamera& cam, const DoorPlane& start,
                                         const Box2d& region, const Box2d& exclude, const DepthPlaneOptions& o) {
  o.Validate();
  if (depth.empty() || depth.type() != CV_32FC1)
    throw std::invalid_argument("RefineDoorPlane: depth must be a non-empty CV_32FC1 image in metres");
  const int u0 = std::max(0, static_cast<int>(std::ceil(region.x))), u1 = std::min(depth.cols - 1, static_cast<int>(std::floor(region.x + region.w)));
  const int v0 = std::max(0, static_cast<int>(std::ceil(region.y))), v1 = std::min(depth.rows - 1, static_cast<int>(std::floor(region.y + region.h)));
  if (u1 < u0 || v1 < v0) return std::nullopt;
  const double n_px = (u1 - u0 + 1.0) * (v1 - v0 + 1.0);
  const int step = std::max(1, static_cast<int>(std::ceil(std::sqrt(n_px / (4.0 * o.max_points)))));
  std::vector<Eigen::Vector3d> pts;
  for (int v = v0; v <= v1; v += step) {
    const float* row = depth.ptr<float>(v);
    for (int u = u0; u <= u1; u += step) {
      if (u >= exclude.x && u <= exclude.x + exclude.w && v >= exclude.y && v <= exclude.y + exclude.h) continue;
      const float z = row[u];
      if (!std::isfinite(z) || z <= 0.f) continue;
      const Eigen::Vector3d ray = cam.UnprojectToRay(Eigen::Vector2d(u, v));
      pts.push_back(ray * (static_cast<double>(z) / ray.z()));
    }
  }
  std::optional<DoorPlane> plane = start;
  for (int it = 0; it < 2 && plane; ++it) {
    std::vector<const Eigen::Vector3d*> in;
    double z_sum = 0;
    for (const auto& p : pts) {
      const double sig = o.depth_noise_per_m * p.z() * p.z();
      const double thr = std::max(o.ransac_threshold_m, o.noise_threshold_factor * sig);
      if (std::abs(plane->normal_in_cam.dot(p) + plane->d_m) <= thr) in.push_back(&p), z_sum += p.z();
    }
    if (static_cast<int>(in.size()) < o.min_inliers) return std::nullopt;
    Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(in.size()));
    for (std::size_t i = 0; i < in.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = *in[i];
    const double z_mean = z_sum / static_cast<double>(in.size());
    // Subsampled pixels: each stands for step² pixels of the same noise, the fit's covariance is
    // that of the points used (conservative).
    plane = FitPlaneLeastSquares(m, o.depth_noise_per_m * z_mean * z_mean);
  }
  return plane;
}

}  // namespace ajar::features
