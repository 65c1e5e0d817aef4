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

/// Reads a hand trajectory: CSV lines `t_s,x,y,z` (one header line before the first sample and
/// `#` comments are skipped). Throws std::runtime_error "FILE: line N: problem" on a malformed
/// line or a time not after the previous sample's, "FILE: ..." on a missing file or no samples.
std::vector<TimedPosition> LoadTrajectoryCsv(const std::filesystem::path& path);

/// Options of the trajectory estimates.
struct TrajectoryOptions {
  int tangent_window = 8;          ///< last N positions used for the tangent (>= 2)
  double min_travel_m = 0.005;     ///< tangent needs at least this much motion over the window
  int circle_min_points = 6;       ///< circle fit needs this many positions (>= 3)
  double circle_min_arc_rad = 0.05;  ///< and this much arc (else the radius is unobservable)
  int max_iterations = 50;         ///< Ceres iterations of the circle fit
  /// Also compute CircleFit::parameter_covariance (a Ceres Covariance after the solve; needed
  /// by HandFrameOptions::pull_from_circle).
  bool circle_covariance = true;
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
  /// Covariance of (centre, axis, radius_m) stacked (7×7, ambient coordinates; the axis block has
  /// rank 2): the Gauss–Newton (JᵀJ)⁻¹ of the fit (Ceres Covariance) times the residual variance
  /// estimate Σr² / (2n − 6). std::nullopt when the fit failed or its Jacobian is rank-deficient.
  std::optional<Eigen::Matrix<double, 7, 7>> parameter_covariance;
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

/// Options of HandTaskFrameAt: the force/kinematic task frame from a recorded hand trajectory.
struct HandFrameOptions {
  TrajectoryOptions trajectory;   ///< tangent window and circle-fit settings
  /// How the origin is made from the last `origin_samples` positions: kLine (default), the
  /// least-squares line p(t) = a + b t through them evaluated at t (no lag while the handle
  /// moves; variance σ² (1/n + (t − t̄)² / Σ(t_i − t̄)²)); kMean, their mean (variance σ²/n, but
  /// it trails a moving handle by about (n − 1)/2 samples, which the variance does not hold).
  enum class Origin { kLine, kMean };
  Origin origin = Origin::kLine;
  int origin_samples = 8;         ///< positions the origin is made from (>= 1; the line needs >= 2, else the last sample)
  double hand_sigma_m = 0.008;    ///< σ of one hand position sample per axis (kinematics), metres (> 0)
  /// The newest sample used must be at most this much older than t, seconds (> 0): past it the line
  /// through the last samples would be extrapolated beyond the recording (a frame time 60 s after
  /// the trajectory's end put the hand 11 m away), so no hand frame is made (HandFrame::reason).
  double max_age_s = 1.0;
  /// Gravity in the frame of the positions (the left camera's "down" when the positions are in
  /// the camera frame, as Rig::gravity_in_camera).
  Eigen::Vector3d down = Eigen::Vector3d(0, 1, 0);
  bool fit_circle = true;         ///< also fit the hinge circle (HandFrame::circle; a Ceres solve per call)
  /// The circle is fitted on at most this many samples, evenly spaced over the history (the first
  /// and the last kept), so a long recording costs a bounded time per call; 0 = every sample.
  int circle_max_points = 0;
  /// Pull direction from the hinge circle (needs `fit_circle`): once the circle fit exists, has a
  /// covariance and spans at least `pull_circle_min_arc_rad`, z = the circle's tangent at the
  /// origin, axis × (origin − centre), oriented along the rotation, instead of the tangent of
  /// the last `trajectory.tangent_window` samples. The circle uses the whole history, so its
  /// tangent is far less noisy than a short window's; like HandFrame::circle it assumes positions
  /// in a frame that stands still relative to the door (a moving camera adds its own motion).
  /// On the 19 development sequences (8 mm hand noise, 15 Hz, doors opening to ~50°) the force z
  /// error's median was 13–22° with the window tangent, 3–8° with the circle and 1.2–4.6° with
  /// the circle turned into the normal (`swing` known); fused with vision's N_p it gave the lowest
  /// z error of the variants tried (eval/sections/30_stereo.md).
  bool pull_from_circle = false;
  double pull_circle_min_arc_rad = 0.15;  ///< arc the circle's samples must span, radians (>= 0)
  /// … and the fitted radius must be at least this (a fit to the noise of a hand that has hardly
  /// moved gives a small circle with a large arc), metres (>= 0).
  double pull_circle_min_radius_m = 0.25;
  /// … and its radius must be determined: σ_r / r at most this (σ_r from
  /// CircleFit::parameter_covariance). A straight pull (a drawer) with 8 mm noise fits a circle
  /// of 1–4 m with σ_r / r 0.45–2.5 over enough arc to pass the checks above; a door leaf after
  /// 0.8 rad, σ_r / r 0.03–0.11 (`ajar track --hand-model circle` on both). (> 0; ∞ = no check.)
  double pull_circle_max_radius_rel_sigma = 0.25;
  /// The circle's tangent is the pull direction; the door normal departs from it by φ = asin(s / r)
  /// for a handle s in front of the leaf (r the radius; s as stereo::DoorAxisOptions::
  /// handle_standoff_m). With a known `swing`, z is turned into the door normal: in the plane
  /// across the axis, n = cos φ t + sin φ r̂ (t the tangent oriented toward the handle's side, r̂
  /// from the axis to the handle), and the variance adds (pull_circle_standoff_sigma_m / r)²;
  /// with kUnknown the tangent stays and the variance adds (s / r)². Metres (>= 0; 0 = no term).
  double pull_circle_standoff_m = 0.06;
  double pull_circle_standoff_sigma_m = 0.01;  ///< σ of that standoff, metres (>= 0)
  /// Which way the door swings relative to the handle's side: kPull, the handle moves toward the
  /// side it stands on (the door opens toward the robot, ARMAR's case); kPush, away from it. Only
  /// used with pull_from_circle. (The camera's side is no hint: a door pulled open far enough
  /// swings past the camera's line of sight, which then looks at the leaf from behind its face.)
  enum class Swing { kUnknown, kPull, kPush };
  Swing swing = Swing::kUnknown;
  /// Origin on the hinge circle (same conditions as pull_from_circle): the line origin moved onto
  /// the fitted circle, c + r û (û its in-plane direction from the centre), so only its position
  /// along the circle comes from the last `origin_samples`; across it (radius, height) the whole
  /// trajectory decides. Covariance: the line origin's along the tangent and the circle's
  /// parameter covariance, propagated (numerical Jacobian). On the 19 development sequences (8 mm
  /// hand noise, 15 Hz; the eval's world-frame samples) the force position error's mean over the
  /// seeds went from 8.53 mm (line) to 6.87 mm and the recommended fused one from 7.69 to 6.08 mm,
  /// lower on every seed.
  bool origin_on_circle = false;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// The force/kinematic task frame at one time, with what it was made from.
struct HandFrame {
  bool ok = false;              ///< a position exists (a sample at or before t, at most max_age_s old)
  std::string reason;           ///< why not ok, or why there is no orientation
  /// Origin: from the last `origin_samples` positions (HandFrameOptions::origin), isotropic
  /// covariance. Orientation (when `has_orientation`): ARMAR §III-A, z = trajectory tangent,
  /// x = up; its variance 12 σ² / (n_w L²) per axis, the slope variance of a least-squares line
  /// through n_w samples spread over the travel L of the tangent window (an approximation that
  /// treats the samples as evenly spread).
  PoseWithCovariance pose;
  bool has_orientation = false;
  int samples = 0;              ///< samples at or before t
  double age_s = 0.0;           ///< t minus the time of the newest sample used
  /// Hinge axis and radius from all samples up to t (FitCircle), when enough arc was travelled.
  /// Meaningful only when the positions are in a frame that stands still relative to the door
  /// (the robot base while it stands, a still camera): a moving camera adds its own motion.
  std::optional<CircleFit> circle;
  /// Why there is no circle (too few samples, too little arc, or fit_circle off).
  std::string circle_reason;
  /// Where the orientation's z came from: "tangent" (the last tangent_window samples), "circle"
  /// (HandFrameOptions::pull_from_circle; its variance then is half the trace of the tangent's
  /// covariance propagated from CircleFit::parameter_covariance and the origin's), or "" (none).
  std::string pull_source;
  /// Where the origin came from: "line", "mean" (HandFrameOptions::origin, or the last sample when
  /// only one exists) or "circle" (HandFrameOptions::origin_on_circle).
  std::string origin_source;
};

/// The force/kinematic task frame at time `t_s` from the samples of `trajectory` with
/// t_s(sample) <= t_s (ARMAR §III-A). `trajectory` must be sorted by time (LoadTrajectoryCsv
/// checks that). Not ok, with a reason, before the first sample.
HandFrame HandTaskFrameAt(const std::vector<TimedPosition>& trajectory, double t_s, const HandFrameOptions& options = {});

/// The force frame's orientation in the vision frame's axis convention, so that the two can be
/// fused axis by axis. ARMAR's force frame has z = pull direction and x = up, its vision frame
/// z = N_p and x along the handle; the two x axes agree for the paper's vertical cupboard handles
/// but not for levers. This keeps the force frame's z (the measured direction), flipped if needed
/// into the vision z's half-space, and takes x from the vision frame (made orthogonal to z): the
/// trajectory does not observe the rotation about the pull direction. Returns the force
/// orientation unchanged when vision's x is parallel to the force z.
Eigen::Quaterniond ForceOrientationInVisionConvention(const Eigen::Quaterniond& force, const Eigen::Quaterniond& vision);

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
  /// What a vision frame the gate rejects loses. true: only its position; the two orientations
  /// are still weighted as for a consistent pair (the gate tests the tracked handle's position,
  /// while vision's z, N_p, comes from the door's lines). false: the whole frame (fused = force).
  /// Decided on 19 development sequences (101, 1, 7, 200–207, 208–213 + 16, 19; 3×3 renders, 120
  /// frames): in each of the three groups the mean z error over the seeds was lower with true for
  /// every vision covariance and force pull direction tried (with N_p's covariance and the circle
  /// turned into the normal: 1.90 / 2.04 / 2.07° against 1.96 / 2.29 / 2.79° with false).
  bool gate_keeps_vision_orientation = true;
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
  /// AdaptiveFuser only: the factor α the vision position covariance was multiplied by (1 = as given).
  double vision_scale = 1.0;
  /// AdaptiveFuser with `estimate_vision_offset` only: the offset b̂ subtracted from the vision
  /// origin before fusing (same frame as the inputs, metres; zero = none estimated yet).
  Eigen::Vector3d vision_offset = Eigen::Vector3d::Zero();
};

/// Re-orthonormalises a 3×3 matrix to the nearest rotation (polar decomposition via SVD, det +1).
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m);

/// ARMAR §IV-E fusion: the axes and origins of the vision and force frames multiplied by V_g and
/// F_g and added, then re-orthonormalised. With `use_covariance` and both covariances present:
/// positions by inverse-covariance (information) weighting, rotations by the inverse variances of
/// their z axes' tilt (the rotational block's trace less its part about the frame's own z; the
/// inverse traces when the blocks are isotropic), the fused covariance (Σv⁻¹ + Σf⁻¹)⁻¹ — unless
/// the χ² gate (`gate_chi2`) finds the origins inconsistent, then the force frame and its
/// covariance alone (with `gate_keeps_vision_orientation`, the force position and the weighted
/// rotations).
FusedFrame FuseTaskFrames(const PoseWithCovariance& vision, const PoseWithCovariance& force,
                          const FusionOptions& options = {});

/// Options of AdaptiveFuser.
struct AdaptiveFusionOptions {
  /// The per-frame fusion; `use_covariance` is forced on (the scale acts on covariances).
  FusionOptions fusion;
  int window = 40;          ///< most recent frames whose origin disagreements estimate α (>= 1)
  int min_samples = 5;      ///< α stays 1 until the window holds this many frames (>= 1)
  double max_scale = 1e4;   ///< upper bound of α (>= 1)
  /// Frames the χ² gate rejected also enter the window (they are evidence that vision's
  /// covariance is too small, but one far-off frame then inflates α for `window` frames);
  /// false (default) keeps only the fused ones. Window and this flag were chosen on ajar's 33
  /// development sequences, where all 10 combinations tried lay within 0.1 mm (eval/sections/30_stereo.md).
  bool include_rejected = false;
  /// Vision offset estimate (beyond the paper; the bias state of a vision/kinematics fusion, as in
  /// online hand–eye offset estimation): the force origin is taken as unbiased and vision as
  /// biased by a constant b (a tracker that takes the lit face of a handle for its axis, a
  /// calibration error). b̂ = (Σ W_k)⁻¹ Σ W_k Δp_k over the window's frames, W_k = (Σv,k + Σf,k)⁻¹,
  /// is subtracted from the vision origin before the gate and the fusion, and its covariance
  /// offset_correlation_frames · (Σ W_k)⁻¹ is added to vision's position covariance; α is then
  /// found on the disagreements less b̂. Off by default.
  bool estimate_vision_offset = false;
  /// Consecutive force estimates share samples (a line through the last 8 hand samples): the
  /// window's disagreements are not independent, so (Σ W_k)⁻¹ is multiplied by this (>= 1).
  double offset_correlation_frames = 8.0;
  /// b̂ is used only when it is significant: b̂ᵀ C⁻¹ b̂ >= this, C = offset_correlation_frames ·
  /// (Σ W_k)⁻¹ (a χ²₃ statistic), else no offset (an unbiased vision then keeps its own origin
  /// instead of one moved by the window's noise). 0 = always. Chosen on ajar's 19 development
  /// sequences (101, 1, 7, 200–213, 16, 19; 20 hand-noise draws each; eval/sections/30_stereo.md),
  /// mean fused error / seeds with the fused error below both inputs' / draws below both: 0:
  /// 7.80 mm / 19 / 368 of 380; 1: 7.67 / 19 / 368; 3 (the χ²₃ mean): 7.62 / 19 / 367; 7.81 (95 %):
  /// 7.62 / 18 / 361; 11.34 (99 %): 7.61 / 18 / 359; the scale alone (no offset) 7.62 / 18 / 358,
  /// the gated fusion alone 7.62 / 18 / 354.
  double offset_min_chi2 = 3.0;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Vision/force fusion with an innovation-based scale of the vision covariance (beyond the paper;
/// covariance matching in the sense of Mehra 1972 and Mohamed & Schwarz 1999, "Adaptive Kalman
/// filtering for INS/GPS"). If both covariances are honest, the disagreement Δp = p_v − p_f of
/// the two origins has E[Δpᵀ (Σv + Σf)⁻¹ Δp] = 3. When vision is over-confident (its covariance
/// too small, as the tracker's M_p covariance is on some sequences), that mean is larger; the
/// fuser finds the α >= 1 for which the mean over the last `window` frames (before the current
/// one) of Δp_kᵀ (α Σv,k + Σf,k)⁻¹ Δp_k equals 3 (bisection; the mean decreases with α) and fuses
/// the current frame by FuseTaskFrames with the vision position covariance multiplied by α
/// (the position rows and columns scaled by √α, so the 6×6 stays positive semi-definite).
/// The force covariance is trusted as given. Frames without a covariance on either side are
/// passed to FuseTaskFrames unchanged and do not enter the window. Meant for a vision source whose
/// covariance is not calibrated: on ajar's own tracker (covariance fitted on development
/// sequences) it changed the mean fused error by less than 0.1 mm (eval/sections/30_stereo.md).
/// Thread safety: stateful (the window), not thread-safe; one per sequence.
class AdaptiveFuser {
 public:
  /// Throws std::invalid_argument on bad options.
  explicit AdaptiveFuser(const AdaptiveFusionOptions& options = {});
  /// Fuses one vision/force pair (both in one frame): FuseTaskFrames(AdjustVision(vision), force),
  /// then Observe.
  FusedFrame Fuse(const PoseWithCovariance& vision, const PoseWithCovariance& force);
  /// The vision frame as the next fusion uses it: position covariance scaled by CurrentScale(),
  /// CurrentOffset() subtracted from the origin and its covariance added. Unchanged without a
  /// covariance. `scale` / `offset`, when given, receive the α and b̂ used (1 and zero without a
  /// covariance).
  PoseWithCovariance AdjustVision(const PoseWithCovariance& vision, double* scale = nullptr, Eigen::Vector3d* offset = nullptr) const;
  /// Adds a fused pair's disagreement (the vision frame as given, not adjusted) to the window,
  /// unless either covariance is missing or the gate rejected vision (see include_rejected).
  void Observe(const PoseWithCovariance& vision, const PoseWithCovariance& force, bool vision_rejected);
  /// α for the next Fuse call, from the current window.
  double CurrentScale() const;
  /// b̂ for the next Fuse call (zero unless `estimate_vision_offset`, the window holds
  /// min_samples frames and b̂ passes offset_min_chi2) and its covariance (before
  /// offset_correlation_frames).
  std::pair<Eigen::Vector3d, Eigen::Matrix3d> CurrentOffset() const;
  /// Forgets the window (a new run).
  void Reset();

 private:
  struct Innovation {
    Eigen::Vector3d dp;
    Eigen::Matrix3d cv, cf;
  };
  /// α for the window's disagreements less `offset` (CurrentScale with CurrentOffset's b̂).
  double ScaleFor(const Eigen::Vector3d& offset) const;
  AdaptiveFusionOptions options_;
  std::vector<Innovation> window_;  // oldest first, at most options_.window
};

/// A fused frame from a vision task frame and a hand frame, either of which may be missing
/// (the vision tracker lost, the hand not yet recorded): both → FuseTaskFrames after the force
/// orientation is put in the vision convention (ForceOrientationInVisionConvention); one → that
/// one, with FusedFrame::mode "vision only" or "hand only" and the gains 1/0. An input without an
/// orientation (vision: no N_p or handle axis yet; hand: no pull direction yet) takes the other's
/// and its rotational covariance is set to π² rad², so it contributes its position only. Without
/// vision, the hand frame's orientation is put in the convention of `reference_orientation` (the
/// last vision frame's) when given, else left in ARMAR's force convention. std::nullopt when
/// neither exists.
std::optional<FusedFrame> FuseVisionAndHand(const std::optional<PoseWithCovariance>& vision, bool vision_has_orientation,
                                            const HandFrame& hand, const FusionOptions& options = {},
                                            const std::optional<Eigen::Quaterniond>& reference_orientation = std::nullopt);

/// Options of VisionHandFuser.
struct VisionHandFusionOptions {
  /// The force/kinematic frame from the trajectory. Default here: the circle on at most 200 evenly
  /// spaced samples, so a long recording costs a bounded time per frame (bench/fusion_bench.cpp,
  /// this machine: 0.54 ms per call with 1200 or 6000 samples against 5.1 / 18.2 ms on all of them).
  HandFrameOptions hand = [] {
    HandFrameOptions h;
    h.circle_max_points = 200;
    return h;
  }();
  /// With hand.pull_from_circle and hand.swing = kUnknown: infer the swing once, at the first
  /// frame whose vision object has v1 (N_p, toward the camera) while the hand is at least
  /// infer_swing_travel_m from its first sample: pull when that displacement points to N_p's side
  /// (the handle comes toward the camera), push otherwise; used from then on. Early in the opening the
  /// camera faces the leaf, so the sign is clear there (later the leaf may swing past the line of
  /// sight; the first decision is kept).
  bool infer_swing = true;
  double infer_swing_travel_m = 0.05;  ///< metres (> 0)
  /// The fusion rule. Default here: covariance mode with the χ² gate (the configuration
  /// eval/sections/30_stereo.md recommends); `use_covariance = false` is ARMAR's V_g rule.
  FusionOptions fusion = [] {
    FusionOptions o;
    o.use_covariance = true;
    return o;
  }();
  /// On top of `fusion` (covariance mode, both covariances present): the vision position
  /// adjusted frame by frame by an AdaptiveFuser with these options (innovation-based scale and
  /// the significant vision offset; their own `fusion` field is not used), the configuration
  /// eval/sections/30_stereo.md recommends. false = `fusion` alone.
  bool adaptive = true;
  AdaptiveFusionOptions adaptive_options = [] {
    AdaptiveFusionOptions o;
    o.estimate_vision_offset = true;
    return o;
  }();
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Per-frame vision/force fusion over a sequence (ARMAR §IV-E with a recorded hand trajectory):
/// each Update takes the vision tracker's object of one frame (its `task_frame`, or only its `mp`
/// while no task frame exists) and the frame's time, builds the hand frame from the trajectory
/// samples up to that time (HandTaskFrameAt) and fuses the two (FuseVisionAndHand, the last
/// vision orientation kept as the convention for hand-only frames). The result is an `ajar/1`
/// object with `source: "fused"`.
/// Thread safety: stateful (trajectory cursor, adaptive window), not thread-safe; one per sequence.
class VisionHandFuser {
 public:
  /// `trajectory` sorted by time (LoadTrajectoryCsv). Throws std::invalid_argument on bad options
  /// or an empty trajectory.
  VisionHandFuser(std::vector<TimedPosition> trajectory, const VisionHandFusionOptions& options = {});
  /// The fused object of one frame at `t_s` (the trajectory's clock). Fields: `mp` and
  /// `task_frame` (fused, with covariance when both inputs had one), `v1` = the fused z axis
  /// (door normal, vision convention), `status` ("measured" when the hand frame exists or vision
  /// measured, "predicted" when only a predicted vision frame exists, else "lost" with a reason),
  /// and in `extra`: fusion_mode, vision_gain, force_gain, disagreement_m, vision_rejected,
  /// mahalanobis_sq (covariance mode), hand_samples, hand_age_s, hand_pull (HandFrame::pull_source:
  /// "tangent" or "circle", when the hand frame has a pull direction), hand_origin
  /// (HandFrame::origin_source), swing ("pull" | "push" when given or inferred) and swing_inferred,
  /// hand_hinge {point, direction,
  /// radius_m, arc_rad, rms_m} when the trajectory's circle fit exists (see HandFrame::circle:
  /// only meaningful for positions in a frame fixed relative to the door).
  ObjectResult Update(double t_s, const ObjectResult& vision);

 private:
  std::vector<TimedPosition> trajectory_;
  VisionHandFusionOptions options_;
  AdaptiveFuser adaptive_;  // VisionHandFusionOptions::adaptive
  std::optional<Eigen::Quaterniond> last_vision_orientation_;
  bool swing_inferred_ = false;  // options_.hand.swing was set by infer_swing
};

}  // namespace ajar::fusion
