// Force/kinematic task-frame estimates from the hand trajectory and their fusion with the
// vision task frame (ARMAR §III-A, §IV-E). Frames: all poses and points in one frame (the left
// camera, "camera", unless the caller uses another consistently). Units metres, seconds, radians.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"

namespace ajar::fusion {

/// One recorded hand (task-frame) position.
struct TimedPosition {
  double t_s = 0.0;                              ///< timestamp, seconds
  Eigen::Vector3d p = Eigen::Vector3d::Zero();   ///< position, metres
};

/// Reads a hand trajectory: CSV lines `t_s,x,y,z` (a header line and `#` comments are skipped).
/// Throws std::runtime_error "FILE: line N: problem" on a malformed line or a missing file.
std::vector<TimedPosition> LoadTrajectoryCsv(const std::filesystem::path& path);

/// Options of the trajectory estimates.
struct TrajectoryOptions {
  int tangent_window = 8;          ///< last N positions used for the tangent (>= 2)
  double min_travel_m = 0.005;     ///< tangent needs at least this much motion over the window
  int circle_min_points = 6;       ///< circle fit needs this many positions (>= 3)
  double circle_min_arc_rad = 0.05;  ///< and this much arc (else the radius is unobservable)
  int max_iterations = 50;         ///< Ceres iterations of the circle fit
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Pull direction = tangent of the hand trajectory at its last sample (ARMAR §III-A: "aligns the
/// task frame z-axis with the vector tangent to the saved task frame positions"): the velocity
/// of a least-squares line p(t) = a + b t over the last `tangent_window` samples, normalised.
/// std::nullopt with fewer than 2 samples or less than `min_travel_m` of motion.
std::optional<Eigen::Vector3d> TrajectoryTangent(const std::vector<TimedPosition>& history,
                                                 const TrajectoryOptions& options = {});

/// A circle in 3D fitted to the hand trajectory: the hinge axis and the handle's radius.
struct CircleFit {
  bool ok = false;
  std::string reason;                                  ///< why not ok ("5 points, need 6")
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();    ///< a point on the hinge axis (in the circle's plane)
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();     ///< unit hinge direction, oriented against `down`
  double radius_m = 0.0;
  double rms_m = 0.0;                                  ///< RMS distance of the samples from the circle
  double arc_rad = 0.0;                                ///< angle the samples span about the axis
  int iterations = 0;
};

/// Hinge axis and radius by a Ceres circle fit (ARMAR §III-A/§IV-E trajectory estimate;
/// "beyond the paper": the full 3D circle, not only the tangent). Initialised by PCA plane +
/// algebraic (Kåsa) circle, then refined on the geometric residuals (out-of-plane, in-plane
/// radius) with the normal on the unit sphere. `down` (gravity) orients the axis upward.
CircleFit FitCircle(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& down = Eigen::Vector3d(0, 1, 0),
                    const TrajectoryOptions& options = {});

/// The force/kinematic task frame (ARMAR §III-A): origin at the last hand position, z = the pull
/// direction (trajectory tangent), x = up (normal to the floor, against `down`) made orthogonal
/// to z, y = z × x. std::nullopt when no tangent exists.
std::optional<Eigen::Isometry3d> TaskFrameFromTrajectory(const std::vector<TimedPosition>& history,
                                                        const Eigen::Vector3d& down = Eigen::Vector3d(0, 1, 0),
                                                        const TrajectoryOptions& options = {});

/// Options of the vision/force fusion (ARMAR §IV-E).
struct FusionOptions {
  double full_vision_below_m = 0.035;  ///< V_g = 1 while |M_p(vision) − origin(force)| is below this
  double no_vision_above_m = 0.070;    ///< V_g = 0 above this; linear in between
  /// Weight by the two estimates' covariances instead of V_g/F_g (beyond the paper) when both
  /// poses carry one. Recommended when both covariances exist (with the χ² gate below): on the
  /// synthetic development sequences it gave a lower mean position error than V_g and than
  /// either input (eval/sections/30_stereo.md). Off by default: the default is ARMAR's V_g rule.
  bool use_covariance = false;
  /// Covariance mode only: chi-square consistency gate on the position disagreement (beyond the
  /// paper). The vision frame is dropped (fused = force) when the squared Mahalanobis distance
  /// d² = Δpᵀ (Σv,p + Σf,p)⁻¹ Δp of the two origins exceeds this value; the default is the 99 %
  /// quantile of χ² with 3 degrees of freedom (11.345), so a consistent pair is rejected 1 % of the
  /// time. 0 disables the gate.
  double gate_chi2 = kChi2Dof3Quantile99;
  /// The 99 % quantile of the χ² distribution with 3 degrees of freedom.
  static constexpr double kChi2Dof3Quantile99 = 11.3449;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Vision gain V_g (ARMAR §IV-E, Fig. 10): 1 below `full_vision_below_m`, 0 above
/// `no_vision_above_m`, linear between. F_g = 1 − V_g.
double VisionGain(double disagreement_m, const FusionOptions& options = {});

/// The fused task frame and the gains used.
struct FusedFrame {
  PoseWithCovariance pose;      ///< fused, re-orthonormalised; covariance when both inputs had one
  double vision_gain = 1.0;     ///< V_g (covariance mode: the effective weight of vision's position)
  double force_gain = 0.0;      ///< F_g = 1 − V_g
  double disagreement_m = 0.0;  ///< distance between the two origins
  std::string mode;             ///< "gain" | "covariance"
  /// Covariance mode: squared Mahalanobis distance of the origins under Σv,p + Σf,p (the gate's
  /// statistic; χ²₃ when both covariances are honest); −1 in gain mode.
  double mahalanobis_sq = -1.0;
  bool vision_rejected = false;  ///< covariance mode: the gate dropped the vision frame (fused = force)
};

/// Re-orthonormalises a 3×3 matrix to the nearest rotation (polar decomposition via SVD, det +1).
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m);

/// ARMAR §IV-E fusion: the axes and origins of the vision and force frames multiplied by V_g and
/// F_g and added, then re-orthonormalised. With `use_covariance` and both covariances present:
/// positions by inverse-covariance (information) weighting, rotations by the inverse traces of
/// their rotational blocks, the fused covariance (Σv⁻¹ + Σf⁻¹)⁻¹ — unless the χ² gate
/// (`gate_chi2`) finds the origins inconsistent, then the force frame and its covariance alone.
FusedFrame FuseTaskFrames(const PoseWithCovariance& vision, const PoseWithCovariance& force,
                          const FusionOptions& options = {});

}  // namespace ajar::fusion
