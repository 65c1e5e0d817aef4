// Bounding-box keypoints and turn side (Klingbeil et al. §III-B, DESIGN §3.3; KMR iiwa §II-D):
// p1_img = (x + αw, y + βh), p2_img = (x + γw, y + βh), mirrored (1 − α, 1 − γ) for the other side.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"

namespace ajar::features {

/// Handle kinds with their 3D features (Klingbeil Table I): lever (p1 rotation axis, p2 push
/// point, v1 door normal), knob (p1 centre, v1 axis), bar pull / drawer handle (p1 midpoint,
/// v1 pull direction).
enum class HandleKind { kLever, kKnob, kBar };
/// "lever" | "knob" | "bar".
std::string HandleKindName(HandleKind kind);
/// σ along the bar of a bar pull's p1 taken as the midpoint of its visible part when the image
/// border hides one end (HandleDepthOptions::measure_cut_bars, HandleImageOptions::measure_cut_bars):
/// the hidden length h ~ U[0, bar_max_length_m − visible_m] puts p1 h/2 short of the true
/// midpoint, so σ = RMS(h/2) = (bar_max_length_m − visible_m) / (2√3), 0 when the visible part is
/// already that long. Metres. Beyond the paper (Klingbeil Table I: the bar's p1 is its midpoint).
double CutBarMidpointSigma(double bar_max_length_m, double visible_m);
/// Parses "lever" | "knob" | "bar"; throws std::invalid_argument otherwise.
HandleKind ParseHandleKind(const std::string& name);

/// Which end of a lever's box holds the rotation axis. The canonical side of the fitted model is
/// kAxisLeft (lever pointing right, toward a hinge on the right; it turns clockwise when pushed
/// down, seen from the robot).
enum class TurnSide { kAxisLeft, kAxisRight };
/// "clockwise" for kAxisLeft, "anticlockwise" for kAxisRight (seen from the robot).
std::string TurnDirection(TurnSide side);

/// Fitted keypoint constants of one handle kind, in box-relative units (canonical side).
struct KeypointParams {
  double alpha = 0.5;          ///< p1 x = x + α w
  double beta = 0.5;           ///< p1/p2 y = y + β h
  double gamma = 0.5;          ///< p2 x = x + γ w (levers)
  double sigma_alpha = 0.05;   ///< rms residual of α (box-relative), for the pixel covariance
  double sigma_beta = 0.05;    ///< rms residual of β
  double sigma_gamma = 0.05;   ///< rms residual of γ
  /// View-dependent refinement (beyond the paper, fitted by the same least squares): α, β, γ as
  /// c₀ + c₁ s + c₂ t + c₃ |s| with s, t the tangents of the horizontal / vertical angle between
  /// the box-centre ray and the door normal (see KeypointView). Empty = constants only.
  std::vector<double> alpha_view, beta_view, gamma_view;
  double sigma_alpha_view = 0.05;  ///< rms residual of the view model of α
  double sigma_beta_view = 0.05;   ///< rms residual of the view model of β
  double sigma_gamma_view = 0.05;  ///< rms residual of the view model of γ
  double offset_m = 0.05;      ///< distance of p1 from the door surface, toward the robot (Klingbeil: ≈ 4 cm)
  double sigma_offset_m = 0.01;///< spread of that distance
  int samples = 0;             ///< handles the constants were fitted on (0 = defaults)
};

/// α, β, γ and the door offset per handle kind (Klingbeil §III-B; fitted, not typed in).
struct KeypointModel {
  std::map<HandleKind, KeypointParams> params;  ///< missing kinds use the defaults of KeypointParams
  std::string fitted_from;                      ///< provenance (truth file, seeds)
  /// Parameters of a kind (defaults when the model lacks it).
  KeypointParams For(HandleKind kind) const;
};

/// How the handle is seen: s = (r·x)/(−r·z), t = (r·y)/(−r·z) for the unit box-centre ray r and the
/// handle frame axes x, y, z (z the door normal toward the camera, y up). s flips sign with the
/// mirrored turn side. Frontal view: s = t = 0.
struct KeypointView {
  double s = 0.0;  ///< horizontal obliquity (tangent)
  double t = 0.0;  ///< vertical obliquity (tangent)
};
/// KeypointView of a box-centre ray against a handle frame rotation camera_from_handle.
KeypointView ViewOf(const Eigen::Vector3d& ray_in_cam, const Eigen::Matrix3d& camera_from_handle);

/// One training sample: a truth box with its truth keypoints.
struct KeypointSample {
  HandleKind kind = HandleKind::kLever;
  Box2d box;                             ///< handle box, pixels
  Eigen::Vector2d p1_img;                ///< truth p1 projection, pixels
  std::optional<Eigen::Vector2d> p2_img; ///< truth p2 projection (levers)
  TurnSide side = TurnSide::kAxisLeft;   ///< levers: which end holds the axis
  std::optional<double> offset_m;        ///< truth distance of p1 from the door surface
  std::optional<KeypointView> view;      ///< truth view (for the view-dependent model)
};

/// Box-relative keypoint coordinates (α, β, γ) outside [-kKeypointRelMargin, 1 + kKeypointRelMargin]
/// are no handle keypoint: a keypoint half a box or more outside its box is a labelling error.
inline constexpr double kKeypointRelMargin = 0.5;

/// Whether a sample can be fitted: a finite box at least 1 × 1 px, p1 (finite) within
/// kKeypointRelMargin box sizes of it, and p2's x (the only coordinate of p2 that is fitted) too.
/// Sets `why` when not.
bool UsableKeypointSample(const KeypointSample& sample, std::string* why = nullptr);

/// Least-squares fit of α, β, γ (and the mean offset) per kind: α = mean((u1 − x)/w) after
/// mirroring samples with the axis on the right, etc. (the least-squares solution of
/// p1_img = x + α w in box-relative residuals), and of the view-dependent model where samples
/// carry a view (≥ 8 of them). Kinds without samples are left out; samples that are not
/// UsableKeypointSample are skipped.
KeypointModel FitKeypointModel(const std::vector<KeypointSample>& samples);

/// Writes the model as JSON (`{"schema": "ajar/keypoints/1", "kinds": {lever: {...}, ...}}`).
void SaveKeypointModel(const KeypointModel& model, const std::filesystem::path& path);
/// Reads a model written by SaveKeypointModel(). Throws std::runtime_error naming the file and field.
KeypointModel LoadKeypointModel(const std::filesystem::path& path);

/// Keypoints of one box.
struct Keypoints {
  Eigen::Vector2d p1_img;                 ///< pixels
  std::optional<Eigen::Vector2d> p2_img;  ///< pixels, levers only
  Eigen::Matrix2d p1_cov_px2 = Eigen::Matrix2d::Identity();  ///< pixel covariance of p1_img
  Eigen::Matrix2d p2_cov_px2 = Eigen::Matrix2d::Identity();  ///< pixel covariance of p2_img
};

/// p1_img = (x + αw, y + βh), p2_img = (x + γw, y + βh) (Klingbeil §III-B), with α → 1 − α and
/// γ → 1 − γ for TurnSide::kAxisRight. The covariance is (σ_α w)², (σ_β h)² plus
/// `box_sigma_px`² (box corner noise, e.g. of a detector).
/// With `view` given and a fitted view model, α β γ come from the view model (and its residuals).
Keypoints ComputeKeypoints(const Box2d& box, HandleKind kind, TurnSide side, const KeypointModel& model,
                           double box_sigma_px = 0.0, const std::optional<KeypointView>& view = std::nullopt);

/// Turn side from the handle's place inside its door box (DESIGN §3.3): a lever sits near the
/// latch edge with its axis at the latch-side end, so a handle in the right half of the door has
/// its axis on the right.
TurnSide TurnSideFromDoorBox(const Box2d& handle_box, const Box2d& door_box);
/// Turn side from a known hinge side ("left" | "right" seen from the robot): hinge on the left
/// puts the latch, and so the axis, on the right. Throws std::invalid_argument otherwise.
TurnSide TurnSideFromHinge(const std::string& hinge_side);

/// Kind of a handle from its box shape and the class of the front it is on (detectors give
/// only "handle"): clearly vertical → bar, near square → knob, wide → lever on a "door",
/// bar on cabinet doors and drawers.
HandleKind InferHandleKind(const Box2d& handle_box, const std::string& front_class);

/// Kind of a handle from its metric size on the door plane (the box back-projected onto it): taller
/// than 1.5 × its width → bar; wider than `lever_min_width_m` and `lever_min_aspect` × its height →
/// lever on a "door", bar elsewhere (defaults chosen on the fitting seeds 101–103: 93 % of door
/// levers/knobs right with the truth plane);
/// else knob. Unlike InferHandleKind() it is not fooled by oblique views of levers.
HandleKind InferHandleKindMetric(double width_m, double height_m, const std::string& front_class,
                                 double lever_min_width_m = 0.10, double lever_min_aspect = 1.0);

/// The width a knob's box shows on the door plane in a view (its silhouette is the rosette on the
/// door and the knob ~5 cm out, so the parallax widens it with the view's |tan|), and the margin
/// above it from which a box is taken for a lever (doors) or a bar (other fronts).
struct KnobWidthLine {
  double width_m = 0.053;          ///< knob box width on the door plane (at 3 cm standoff) seen frontally, metres
  double width_per_tan_m = 0.070;  ///< its growth per unit |tan| of the horizontal view angle, metres
  double max_tan = 3.0;            ///< |tan| clamped here (beyond, the box is too foreshortened to tell)
  double margin_m = 0.02;          ///< wider than the line by more than this: lever / bar, metres
  /// The expected knob width at horizontal view tangent `s`, metres.
  double At(double s) const;
};

/// Kind of a handle from its box's metric size on the door plane and the view (extension of
/// DESIGN §3.3): taller than 1.5 × its width → bar; wider than the knob line
/// `line.At(s) + line.margin_m` → lever on a "door", bar elsewhere; else knob. Unlike
/// InferHandleKindMetric() (a fixed width less a parallax term) it follows a knob's width as the
/// view turns oblique (a knob seen 50° off its axis is as wide on the door as a lever head-on).
/// The line's constants were fitted on synthetic fitting seeds 101–102 and 201–202 (knob boxes on
/// the laser door plane: residual sd 5 mm).
HandleKind InferHandleKindKnobLine(double width_m, double height_m, double view_tan, const std::string& front_class,
                                   const KnobWidthLine& line = {});

/// The front (door, cabinet_door, refrigerator_door) box that contains most of the handle box,
/// or std::nullopt when none covers at least half of it. Fronts smaller than `min_area_ratio` ×
/// the handle box are passed over: such a box is the detector calling the handle itself a front
/// (dev seed 201: a 21×113 px "cabinet_door" on a 23×119 px bar pull); real fronts are ≥ 25× their
/// handle on the rendered and DoorDetect images.
std::optional<Detection> EnclosingFront(const Box2d& handle_box, const std::vector<Detection>& fronts,
                                        double min_area_ratio = 3.0);

}  // namespace ajar::features
