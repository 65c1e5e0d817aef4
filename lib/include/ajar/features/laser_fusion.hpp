// Laser fusion (Klingbeil et al. §III-B.1, Eq. 1; KMR iiwa §II-C, §II-E): the door line from a
// RANSAC line fit on a horizontal 2D scan, and the 3D point of an image keypoint from the scan
// points in a neighbourhood Ψ of its ray projected into the laser plane.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ajar/features/door_plane.hpp"

namespace ajar::features {

/// Options of FitLineRansac().
struct LineRansacOptions {
  double inlier_dist_m = 0.025;  ///< inlier distance (laser noise σ ≈ 1 cm → 2.5 σ)
  int iterations = 200;          ///< RANSAC iterations
  int min_inliers = 8;           ///< fewer → failure
  std::uint64_t seed = 1;        ///< RNG seed (deterministic)
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// A 2D line fit: point + unit direction, unit normal, inliers and residual.
struct LineFit2d {
  bool ok = false;
  std::string reason;              ///< why not ok
  Eigen::Vector2d point = Eigen::Vector2d::Zero();      ///< a point on the line (inlier centroid)
  Eigen::Vector2d direction = Eigen::Vector2d::UnitY(); ///< unit direction
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();    ///< unit normal (direction rotated +90°)
  std::vector<int> inliers;        ///< indices into the input points
  double rms_m = 0.0;              ///< rms distance of the inliers
  /// Covariance of (angle of the normal, signed distance along the normal at `point`), from the
  /// linearised least-squares fit of the inliers.
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
};

/// RANSAC line (two-point hypotheses, inlier count) refined by total least squares on the
/// inliers (KMR iiwa §II-C). Written here rather than PCL SACMODEL_LINE: 2D, no cloud copies.
LineFit2d FitLineRansac(const std::vector<Eigen::Vector2d>& points, const LineRansacOptions& options = {});

/// Options of the laser fusion.
struct LaserFusionOptions {
  double psi_half_width_m = 0.05;  ///< Ψ: scan points within this distance of the projected ray (Eq. 1)
  int min_psi_points = 3;          ///< fewer → failure
  double door_window_m = 0.4;      ///< door line fitted on scan points within this distance of the ray's first hit
  double laser_sigma_m = 0.01;     ///< range noise σ of the scan
  /// A front whose box's bottom edge (on the scanned plane, below the handle) lies less than
  /// −this below the scan plane (default: not at least 3 cm below it) does not cross it: no laser
  /// frame, a status and reason instead; metres, NaN disables.
  double max_front_bottom_above_scan_m = -0.03;
  /// A front box ending within this many pixels of the image's bottom row counts as cut by the
  /// border (its bottom edge unknown, so the test above is not made): a detector's door box
  /// often stops a few pixels short of a border the door runs past (dev seed 201: 475 of 480).
  double front_border_margin_px = 10.0;
  /// A cabinet or drawer front (any front class but "door": a room door reaches the floor) whose
  /// bottom edge is cut by the image border cannot be checked against the scan plane: the scan may
  /// show another surface (a lower, closed drawer, the carcass) while this front stands out of it
  /// (pulled out, swung). Its frame's position covariance gets σ² along the viewing ray, scaled by
  /// 1 / |cos| of the ray's angle to the door normal (a plane offset δ moves the point by δ / cos
  /// along the ray; at most 5×), and the object `extra.scan_plane_unverified` = true. σ is the RMS
  /// of the p1 error along the door normal over such fronts on development seeds 201 and 202 (300
  /// frames each, truth boxes: 125 measured, 33 of them more than 2 cm off, RMS 0.086 m; seed 202
  /// alone 0.073 m). Metres; 0 = off. Tried and not kept: the disagreement d of the silhouette's and
  /// the box keypoints' p1 as a mixture term w (1 − w) d dᵀ (w 0.1 / 0.2: on seeds 201 and 202 the
  /// fraction inside the 95 % ellipsoid 93.0 / 96.6 % → 94.3 / 97.0 % and 94.7 / 97.4 %, no nearer 95 %).
  double unverified_front_sigma_m = 0.085;
  /// Eq. 1 on the door line: the points of Ψ projected onto the RANSAC + least-squares door line,
  /// so t* is the ray's intersection with the shifted line (the line's fit averages the 1 cm range
  /// noise of all its inliers, and a Ψ cut by the leaf's edge does not bias it); Ψ must still hold
  /// min_psi_points. false = the raw scan points of Ψ (Klingbeil).
  bool psi_on_line = true;
  LineRansacOptions line;          ///< door line RANSAC
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// The door seen by the laser (KMR iiwa §II-C, §II-E).
struct LaserDoor {
  bool ok = false;
  std::string reason;
  LineFit2d line_in_laser;          ///< door line in the laser x–y plane
  DoorPlane plane;                  ///< the vertical door plane in the camera frame (normal toward the robot)
  double distance_m = 0.0;          ///< laser-to-door-line distance (KMR iiwa l)
  double angle_rad = 0.0;           ///< angle of the door normal against the laser's −x axis (KMR iiwa γ; 0 = facing it squarely)
  std::optional<double> opening_angle_rad;  ///< angle between the door line and the wall line, when a wall line is found
};

/// Fits the door line near the projected ray of `ray_in_cam` (a handle keypoint's ray) and
/// builds the vertical door plane in the camera frame (normal horizontal: ⊥ `gravity_in_camera`).
/// A second RANSAC line on the remaining points far from the door gives the wall and the opening
/// angle. `door_candidates` (same length as the points, or empty = all) marks the points that may
/// belong to the door (e.g. those seen inside the front's image box); the others are used for the
/// wall line only. Failures (no scan points near the ray, too few inliers) come back with ok = false.
LaserDoor FitDoorFromScan(const std::vector<Eigen::Vector2d>& points_in_laser, const Eigen::Isometry3d& laser_from_camera,
                          const Eigen::Vector3d& ray_in_cam, const Eigen::Vector3d& gravity_in_camera,
                          const LaserFusionOptions& options = {}, const std::vector<char>& door_candidates = {});

/// Result of FuseRayWithScan().
struct LaserPoint {
  bool ok = false;
  std::string reason;
  Eigen::Vector3d p_in_cam = Eigen::Vector3d::Zero();  ///< t* v
  double t_m = 0.0;                                    ///< t*, distance along the unit ray
  int psi_points = 0;                                  ///< |Ψ|
  double sigma_t_m = 0.0;                              ///< standard deviation of t* from the laser noise
};

/// Klingbeil Eq. 1: t* = argmin_t Σ_{i∈Ψ} ||T₀(t v) − (l_i + d)||², closed form
/// t* = Σ (T₀v)·(l_i + d) / (|Ψ| ||T₀v||²), with T₀ the projection of camera rays into the laser
/// plane, d the camera position in the laser plane, and the scan points l_i of the door line's
/// inliers moved `offset_m` toward the robot (the handle's offset from the door). Ψ holds those
/// within psi_half_width_m of the projected ray.
LaserPoint FuseRayWithScan(const Eigen::Vector3d& ray_in_cam, const std::vector<Eigen::Vector2d>& points_in_laser,
                           const LaserDoor& door, const Eigen::Isometry3d& laser_from_camera, double offset_m,
                           const LaserFusionOptions& options = {});

}  // namespace ajar::features
