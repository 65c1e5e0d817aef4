#include "ajar/features/laser_fusion.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace ajar::features {

void LineRansacOptions::Validate() const {
  if (!(inlier_dist_m > 0)) throw std::invalid_argument("LineRansacOptions.inlier_dist_m must be > 0");
  if (iterations < 1) throw std::invalid_argument("LineRansacOptions.iterations must be >= 1");
  if (min_inliers < 2) throw std::invalid_argument("LineRansacOptions.min_inliers must be >= 2");
}

void LaserFusionOptions::Validate() const {
  if (!(psi_half_width_m > 0)) throw std::invalid_argument("LaserFusionOptions.psi_half_width_m must be > 0");
  if (min_psi_points < 1) throw std::invalid_argument("LaserFusionOptions.min_psi_points must be >= 1");
  if (!(door_window_m > 0)) throw std::invalid_argument("LaserFusionOptions.door_window_m must be > 0");
  if (!(laser_sigma_m > 0)) throw std::invalid_argument("LaserFusionOptions.laser_sigma_m must be > 0");
  if (!(front_border_margin_px >= 0)) throw std::invalid_argument("LaserFusionOptions.front_border_margin_px must be >= 0");
  if (!(unverified_front_sigma_m >= 0 && std::isfinite(unverified_front_sigma_m)))
    throw std::invalid_argument("LaserFusionOptions.unverified_front_sigma_m must be >= 0 and finite");
  line.Validate();
}

namespace {
// Total least squares line through the indexed points; fills point/direction/normal/rms/cov.
bool RefineLine(const std::vector<Eigen::Vector2d>& pts, const std::vector<int>& idx, LineFit2d& f) {
  if (idx.size() < 2) return false;
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (int i : idx) c += pts[static_cast<std::size_t>(i)];
  c /= static_cast<double>(idx.size());
  Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
  for (int i : idx) {
    const Eigen::Vector2d q = pts[static_cast<std::size_t>(i)] - c;
    M += q * q.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(M);
  if (es.info() != Eigen::Success || es.eigenvalues()[1] <= 1e-12) return false;
  f.point = c;
  f.direction = es.eigenvectors().col(1).normalized();
  f.normal = Eigen::Vector2d(-f.direction.y(), f.direction.x());
  double ss = 0, sa2 = 0;
  for (int i : idx) {
    const Eigen::Vector2d q = pts[static_cast<std::size_t>(i)] - c;
    ss += std::pow(f.normal.dot(q), 2);
    sa2 += std::pow(f.direction.dot(q), 2);
  }
  const double n = static_cast<double>(idx.size());
  f.rms_m = std::sqrt(ss / n);
  const double s2 = ss / std::max(1.0, n - 2.0);
  // Residual r_i = n(φ)·(p_i − c) − δρ: ∂r/∂φ = direction·(p_i − c), ∂r/∂ρ = −1 (decoupled at the centroid).
  f.cov = Eigen::Matrix2d::Zero();
  f.cov(0, 0) = sa2 > 0 ? s2 / sa2 : 1.0;
  f.cov(1, 1) = s2 / n;
  return true;
}
}  // namespace

LineFit2d FitLineRansac(const std::vector<Eigen::Vector2d>& pts, const LineRansacOptions& o) {
  o.Validate();
  LineFit2d best;
  const int n = static_cast<int>(pts.size());
  if (n < std::max(2, o.min_inliers)) {
    best.reason = "line fit has " + std::to_string(n) + " points, need " + std::to_string(std::max(2, o.min_inliers));
    return best;
  }
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  int best_count = -1;
  Eigen::Vector2d best_p = Eigen::Vector2d::Zero(), best_n = Eigen::Vector2d::UnitX();
  for (int it = 0; it < o.iterations; ++it) {
    const int a = pick(rng), b = pick(rng);
    if (a == b) continue;
    const Eigen::Vector2d d = pts[static_cast<std::size_t>(b)] - pts[static_cast<std::size_t>(a)];
    if (d.norm() < 1e-6) continue;
    const Eigen::Vector2d nn = Eigen::Vector2d(-d.y(), d.x()).normalized();
    int count = 0;
    for (const auto& p : pts) count += std::abs(nn.dot(p - pts[static_cast<std::size_t>(a)])) <= o.inlier_dist_m;
    if (count > best_count) best_count = count, best_p = pts[static_cast<std::size_t>(a)], best_n = nn;
  }
  if (best_count < o.min_inliers) {
    best.reason = "line has " + std::to_string(std::max(0, best_count)) + " inliers, need " + std::to_string(o.min_inliers);
    return best;
  }
  std::vector<int> idx;
  for (int i = 0; i < n; ++i)
    if (std::abs(best_n.dot(pts[static_cast<std::size_t>(i)] - best_p)) <= o.inlier_dist_m) idx.push_back(i);
  for (int round = 0; round < 2; ++round) {
    if (!RefineLine(pts, idx, best)) {
      best.reason = "line inliers are degenerate";
      return best;
    }
    std::vector<int> next;
    for (int i = 0; i < n; ++i)
      if (std::abs(best.normal.dot(pts[static_cast<std::size_t>(i)] - best.point)) <= o.inlier_dist_m) next.push_back(i);
    if (static_cast<int>(next.size()) < o.min_inliers) break;
    idx = std::move(next);
  }
  RefineLine(pts, idx, best);
  best.inliers = idx;
  best.ok = true;
  return best;
}

namespace {
struct ProjectedRay {
  Eigen::Vector2d origin, dir;  // in the laser plane; dir = T0 v (not unit)
};
ProjectedRay Project(const Eigen::Isometry3d& laser_from_camera, const Eigen::Vector3d& ray) {
  return {laser_from_camera.translation().head<2>(), (laser_from_camera.linear() * ray).head<2>()};
}

// Vertical plane through a laser line, in the camera frame, normal toward the laser origin.
DoorPlane PlaneFromLine(const Eigen::Vector2d& point, const Eigen::Vector2d& normal, const Eigen::Isometry3d& laser_from_camera,
                        const Eigen::Vector3d& gravity) {
  const Eigen::Isometry3d camera_from_laser = laser_from_camera.inverse();
  Eigen::Vector3d n = camera_from_laser.linear() * Eigen::Vector3d(normal.x(), normal.y(), 0.0);
  const Eigen::Vector3d g = gravity.normalized();
  n = (n - n.dot(g) * g).normalized();
  const Eigen::Vector3d p = camera_from_laser * Eigen::Vector3d(point.x(), point.y(), 0.0);
  DoorPlane plane;
  plane.normal_in_cam = n;
  plane.d_m = -n.dot(p);
  return plane;
}
}  // namespace

LaserDoor FitDoorFromScan(const std::vector<Eigen::Vector2d>& pts, const Eigen::Isometry3d& laser_from_camera,
                          const Eigen::Vector3d& ray_in_cam, const Eigen::Vector3d& gravity, const LaserFusionOptions& o,
                          const std::vector<char>& cand) {
  o.Validate();
  if (!cand.empty() && cand.size() != pts.size())
    throw std::invalid_argument("FitDoorFromScan: door_candidates must have one entry per scan point");
  auto allowed = [&](std::size_t i) { return cand.empty() || cand[i] != 0; };
  LaserDoor door;
  const ProjectedRay r = Project(laser_from_camera, ray_in_cam);
  const double len = r.dir.norm();
  if (len < 1e-6) {
    door.reason = "the keypoint ray is perpendicular to the laser plane";
    return door;
  }
  const Eigen::Vector2d u = r.dir / len, un(-u.y(), u.x());
  // First hit: the nearest scan point ahead of the camera within Ψ of the projected ray.
  double s_hit = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!allowed(i)) continue;
    const Eigen::Vector2d q = pts[i] - r.origin;
    if (std::abs(un.dot(q)) <= o.psi_half_width_m && u.dot(q) > 0) s_hit = std::min(s_hit, u.dot(q));
  }
  if (!std::isfinite(s_hit)) {
    door.reason = "no laser points within " + std::to_string(o.psi_half_width_m) + " m of the keypoint ray";
    return door;
  }
  const Eigen::Vector2d hit = r.origin + s_hit * u;
  std::vector<Eigen::Vector2d> window;
  std::vector<int> window_idx;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (allowed(i) && (pts[i] - hit).norm() <= o.door_window_m) window.push_back(pts[i]), window_idx.push_back(static_cast<int>(i));
  LineFit2d line = FitLineRansac(window, o.line);
  if (!line.ok) {
    door.reason = "door line: " + line.reason;
    return door;
  }
  for (int& i : line.inliers) i = window_idx[static_cast<std::size_t>(i)];  // back to scan indices
  if (line.normal.dot(-line.point) < 0) line.normal = -line.normal, line.direction = -line.direction;  // toward the laser
  door.line_in_laser = line;
  door.plane = PlaneFromLine(line.point, line.normal, laser_from_camera, gravity);
  door.plane.inliers = static_cast<int>(line.inliers.size());
  door.plane.rms_m = line.rms_m;
  // Plane covariance from the line's (φ, ρ) covariance by a numerical Jacobian.
  const auto [t1, t2] = door.plane.Tangents();
  Eigen::Matrix<double, 3, 2> J;
  for (int k = 0; k < 2; ++k) {
    const double h = 1e-5;
    Eigen::Vector2d pn = line.normal, pp = line.point;
    if (k == 0) pn = Eigen::Rotation2Dd(h) * pn;
    else pp += h * line.normal;
    const DoorPlane q = PlaneFromLine(pp, pn, laser_from_camera, gravity);
    const Eigen::Vector3d dn = q.normal_in_cam - door.plane.normal_in_cam;
    J.col(k) = Eigen::Vector3d(dn.dot(t1), dn.dot(t2), q.d_m - door.plane.d_m) / h;
  }
  door.plane.cov = J * line.cov * J.transpose();
  door.distance_m = std::abs(line.normal.dot(line.point));
  door.angle_rad = std::atan2(-line.normal.y(), -line.normal.x());
  // Wall line: the best line among the remaining scan points, for the door opening angle.
  std::vector<char> used(pts.size(), 0);
  for (int i : line.inliers) used[static_cast<std::size_t>(i)] = 1;
  std::vector<Eigen::Vector2d> rest;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (!used[i] && (pts[i] - hit).norm() > o.door_window_m) rest.push_back(pts[i]);
  LineRansacOptions wall_opts = o.line;
  wall_opts.min_inliers = std::max(20, o.line.min_inliers);
  if (static_cast<int>(rest.size()) >= wall_opts.min_inliers) {
    const LineFit2d wall = FitLineRansac(rest, wall_opts);
    if (wall.ok) door.opening_angle_rad = std::acos(std::min(1.0, std::abs(wall.normal.dot(line.normal))));
  }
  door.ok = true;
  return door;
}

LaserPoint FuseRayWithScan(const Eigen::Vector3d& ray_in_cam, const std::vector<Eigen::Vector2d>& pts, const LaserDoor& door,
                           const Eigen::Isometry3d& laser_from_camera, double offset_m, const LaserFusionOptions& o) {
  o.Validate();
  LaserPoint out;
  if (!door.ok) {
    out.reason = door.reason.empty() ? "no door line" : door.reason;
    return out;
  }
  const Eigen::Vector3d v = ray_in_cam.normalized();
  const ProjectedRay r = Project(laser_from_camera, v);
  const double len2 = r.dir.squaredNorm();
  if (len2 < 1e-12) {
    out.reason = "the keypoint ray is perpendicular to the laser plane";
    return out;
  }
  const Eigen::Vector2d u = r.dir / std::sqrt(len2), un(-u.y(), u.x());
  const Eigen::Vector2d shift = offset_m * door.line_in_laser.normal;  // toward the robot
  double num = 0;
  int n = 0;
  const LineFit2d& line = door.line_in_laser;
  for (int i : line.inliers) {
    Eigen::Vector2d l = pts[static_cast<std::size_t>(i)];
    if (o.psi_on_line) l -= line.normal.dot(l - line.point) * line.normal;  // onto the fitted door line
    l += shift;
    const Eigen::Vector2d q = l - r.origin;
    if (std::abs(un.dot(q)) > o.psi_half_width_m) continue;
    num += r.dir.dot(q);  // (T0 v)·(l_i + d), with d the camera position in the laser plane
    ++n;
  }
  out.psi_points = n;
  if (n < o.min_psi_points) {
    out.reason = "neighbourhood Psi has " + std::to_string(n) + " door points, need " + std::to_string(o.min_psi_points);
    return out;
  }
  out.t_m = num / (n * len2);
  if (o.psi_on_line) {
    // Points on the line: the least-squares t* of Eq. 1 is the ray's intersection with the shifted
    // line (an average over Ψ would be biased where Ψ is cut by the leaf's edge).
    const double den = line.normal.dot(r.dir);
    if (std::abs(den) < 1e-9) {
      out.reason = "the keypoint ray runs along the door line";
      return out;
    }
    out.t_m = line.normal.dot(line.point + shift - r.origin) / den;
  }
  if (!(out.t_m > 0)) {
    out.reason = "the door lies behind the camera along the keypoint ray";
    return out;
  }
  out.p_in_cam = out.t_m * v;
  // Raw points: the range noise of the |Ψ| points; on the line: the line's offset uncertainty
  // (its angle uncertainty enters through the plane covariance).
  out.sigma_t_m = o.psi_on_line ? std::sqrt(line.cov(1, 1)) / std::sqrt(len2)
                                : o.laser_sigma_m / std::sqrt(static_cast<double>(n) * len2);
  out.ok = true;
  return out;
}

}  // namespace ajar::features
