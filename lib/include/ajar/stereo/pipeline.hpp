// The ARMAR stereo chain over a sequence (§III-B, Fig. 5 "door recognition" + "handle
// tracking"): the handle tracker on every pair, the door axis from the first pairs (refined
// over a window with Ceres, then kept), N_p (Eq. 4) from the axis and the tracked I_p, the task
// frame and the aperture angle; or, per pair, a fresh axis (`axis_every_frame`).
// Frames: left camera optical frame ("camera").
#pragma once

#include <optional>
#include <opencv2/core.hpp>
#include <vector>

#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/stereo/door_axis.hpp"
#include "ajar/stereo/tracker.hpp"

namespace ajar::stereo {

/// Options of the sequence pipeline.
struct StereoPipelineOptions {
  HandleTrackerOptions tracker;
  DoorAxisOptions axis;
  int axis_window = 5;            ///< stereo pairs whose hinge edges are refined together (Ceres)
  bool axis_every_frame = false;  ///< re-estimate the axis on every pair (`ajar axis`) instead of keeping it
  /// Once N_p is known, take the handle direction as up × N_p (horizontal lever in the door plane)
  /// and recompute M_p along it (beyond the paper; ARMAR's x-axis is "parallel to the handle").
  bool handle_axis_from_normal = true;
  /// With the handle direction known, move the triangulated far end (a point of the end cap's
  /// rim) onto the lever's centre line by its measured radius (beyond the paper). Off: on the
  /// development seeds 101/1/7 it changed the median M_p error 13.9/9.3/11.3 → 15.6/7.5/15.6 mm.
  bool correct_tip_rim = false;
  /// Covariance of the M_p taken along the handle direction from N_p (measured frames):
  /// far_end_covariance + (offset · handle_axis_sigma_rad)² across the direction +
  /// midpoint_model_sigma_m² · I; a colour-gated measurement's axial gate term
  /// (HandleTrack::gated_axial_sigma_m) moves from the tracker's direction onto this one. σ of the direction (N_p and hinge-direction error), radians;
  /// 2° (the direction's median error on the development seeds 101, 1, 7: 1.3–3.4°), fitted with
  /// the tracker's pixel σ (HandleTrackerOptions::pixel_sigma_px) for an honest NEES.
  double handle_axis_sigma_rad = 0.035;
  /// Isotropic model σ of that M_p (the far end's rim model, the lever's shape), metres.
  double midpoint_model_sigma_m = 0.001;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// What the pipeline made of one frame.
struct StereoFrame {
  HandleTrack track;                          ///< tracker output
  std::optional<DoorAxis> axis_step;          ///< the door-axis step of this pair, when it ran
  std::optional<Line3d> axis;                 ///< the axis in use (refined), up, point at handle height
  std::string hinge_side;                     ///< "left" | "right" once known
  std::optional<Eigen::Vector3d> normal_at_handle;  ///< N_p, toward the camera
  /// σ of N_p's direction (per axis perpendicular to it), radians; 0 without N_p. Eq. 4's plane
  /// holds the hinge axis and the handle point q, so N_p tilts by the point's offset along N_p
  /// over its distance r from the axis: σ² = handle_axis_sigma_rad² + N_pᵀ Σ_q N_p / r², Σ_q the
  /// point's covariance (the far end's when measured, else M_p's, which grows while predicted).
  double normal_sigma_rad = 0.0;
  std::optional<Eigen::Isometry3d> camera_from_task;  ///< ARMAR task frame
  std::optional<double> angle_rad;            ///< aperture angle against the first frame's normal (closed door assumed)
};

/// Stateful sequence pipeline (STYLE habit 4).
/// Thread safety: not thread-safe; one pipeline per stereo sequence.
class StereoPipeline {
 public:
  /// Throws std::invalid_argument on bad options or a rig without a right camera.
  explicit StereoPipeline(Rig rig, StereoPipelineOptions options = {});
  /// Starts the tracker from a box (left image) instead of the whole-image search.
  void InitBox(const Box2d& box);
  /// Processes one stereo pair.
  StereoFrame Update(const cv::Mat& left_bgr, const cv::Mat& right_bgr);

 private:
  Rig rig_;
  StereoPipelineOptions options_;
  HandleTracker tracker_;
  std::optional<Box2d> init_box_;
  std::vector<AxisObservation> window_;
  std::optional<Line3d> axis_;
  std::string hinge_side_;
  std::optional<Eigen::Vector3d> closed_normal_;
  bool gamma_fixed_ = false;
};

/// The `ajar/1` object of a pipeline frame (DESIGN §5: ip_img, ip, mp, handle_axis, status,
/// task_frame with a covariance: position = the tracker's, rotation = StereoFrame::normal_sigma_rad²
/// about the task x and y axes (the tilt of z = N_p) and the tracker's handle-direction σ² about z,
/// in camera axes; source "stereo"; extra: frames_unmeasured,
/// and colour_gated, gate_sigma_m, gated_axial_sigma_m on a measurement through the colour gate).
ObjectResult ToObjectResult(const StereoFrame& frame);
/// The `ajar/1` door block of a pipeline frame (hinge_point, hinge_direction, plane, angle_rad,
/// normal_at_handle); std::nullopt until an axis is known.
std::optional<DoorResult> ToDoorResult(const StereoFrame& frame);

}  // namespace ajar::stereo

namespace ajar::stereo {

/// Draws a pipeline frame on a copy of the left image (`--draw`): search circle (yellow), blobs
/// (accepted green, rejected grey, chosen cyan), I_p (magenta ring, ARMAR Fig. 6), the 3D hinge
/// axis re-projected (orange) and the task frame axes x red, y green, z blue (5 cm, longer when
/// that would be shorter than OverlayStyle::min_axis_px), sized to the image; a caption with
/// `caption` (e.g. the file), the status, M_p and the hinge side; a legend.
cv::Mat DrawStereoFrame(const cv::Mat& left_bgr, const PinholeCamera& camera, const StereoFrame& frame,
                        const std::string& caption = "");

/// Adds a fused task frame (`ajar track --hand`, fusion::VisionHandFuser) to a DrawStereoFrame
/// picture: its axes (x red, y green, z blue, 8 cm, thin) from a white ring at the origin, and
/// the line "fused V_g <gain> <mode>" under the status (+ "gated" when the χ² gate dropped
/// vision's position, "z:circle" when the hand's z came from the hinge circle).
void DrawFusedFrame(cv::Mat& bgr, const PinholeCamera& camera, const ObjectResult& fused);

}  // namespace ajar::stereo
