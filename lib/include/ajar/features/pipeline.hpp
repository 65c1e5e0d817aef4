// One frame from boxes to key features and task frames (DESIGN §1, §3.3–3.5, §3.9): keypoints,
// then depth-plane fusion (KMR iiwa §II-D) or laser fusion (Klingbeil Eq. 1), then p1, p2, v1,
// turn and the task frame with covariance, as ajar/1 objects.
#pragma once

#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/core/laser.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/features/depth_plane.hpp"
#include "ajar/features/handle_depth.hpp"
#include "ajar/features/handle_image.hpp"
#include "ajar/features/keypoints.hpp"
#include "ajar/features/laser_fusion.hpp"

namespace ajar::features {

/// Which 3D sensor the features use.
enum class SensorMode {
  kAuto,   ///< depth when there is a depth image, laser when its plane fit fails or there is none
  kDepth,  ///< depth only
  kLaser,  ///< laser only
};
/// Parses "auto" | "depth" | "laser"; throws std::invalid_argument otherwise.
SensorMode ParseSensorMode(const std::string& name);

/// Options of ExtractFeatures().
struct FeatureOptions {
  SensorMode sensor = SensorMode::kAuto;
  DepthPlaneOptions depth;
  LaserFusionOptions laser;
  double box_sigma_px = 1.0;        ///< box corner noise added to the keypoint covariance, pixels
  double gravity_sigma_rad = 0.005; ///< gravity direction uncertainty (task-frame roll)
  /// Use the keypoint model's view-dependent α β γ (from the door plane seen along the box-centre
  /// ray) when it has one; false = the paper's constants.
  bool view_keypoints = true;
  /// A depth plane seen more than this far from its normal along the box ray is rejected as a
  /// wrong surface (cabinet top, wall edge); radians.
  double max_view_angle_rad = 1.31;
  /// Doors, cabinet doors and drawer fronts are vertical: a depth plane whose normal is tilted
  /// more than this out of the horizontal (against rig gravity) is a top surface (worktop, a
  /// pulled-out drawer) and is rejected; radians, ≥ π/2 disables.
  double max_front_tilt_rad = 0.35;
  /// Try the fallback masks below / beside the box when the KMR iiwa mask above it fails or gives
  /// a frame that disagrees with the depth on the handle (extension of KMR iiwa §II-D; eval/).
  bool depth_fallback_masks = true;
  /// A depth frame whose origin lies farther than this (along z) from the median depth measured
  /// inside the handle box is rejected (the plane came from a wrong surface); metres.
  double max_handle_depth_gap_m = 0.15;
  /// Depth: measure p1 / p2 (and the kind, when not given) from the handle's own pixels standing
  /// out of the door plane (MeasureHandleInDepth(); extension of KMR iiwa §II-D), with the box
  /// keypoints (α β γ) as the fallback; false = the box keypoints only (the papers' method).
  bool handle_from_depth = true;
  HandleDepthOptions handle;  ///< options of MeasureHandleInDepth()
  /// Laser: measure p1_img / p2_img (and the kind and lever turn side, when not given) on the
  /// handle's silhouette in the colour image against the laser's door plane
  /// (MeasureHandleInImage(); extension of Klingbeil §III-B), with the box keypoints (α β γ) as
  /// the fallback; false = the box keypoints only (the paper's method).
  bool handle_from_image = true;
  HandleImageOptions image;   ///< options of MeasureHandleInImage()
  /// The silhouette's p1 / p2 are used for levers seen at most this far off the door normal
  /// (|tan| of the horizontal view angle), for knobs at least this far (seen from the front the
  /// rosette hides behind the knob and the view-dependent box keypoints do better); elsewhere the
  /// box keypoints with the silhouette's kind. Chosen on fitting seeds 101–102 (p1_img error by
  /// view angle against the box keypoints).
  double image_lever_max_view_tangent = 0.9;
  /// The kind (when not given) from the silhouette (MeasureHandleInImage) instead of the box's
  /// metric size on the door plane. Off: on fitting seed 102 it turned 10 of 46 knobs into levers
  /// (the metric rule: none; seed 101: even).
  bool kind_from_image = false;
  double image_knob_min_view_tangent = 0.5;
  /// A mask's plane is taken for the handle's door only when at least this fraction of the box
  /// pixels that are not the handle lie on it (the door around the handle); else the next mask.
  double min_on_plane_fraction = 0.3;
  /// The mask's plane is refined (RefineDoorPlane) on its inliers in the handle box grown by this
  /// × max(box w, box h) (at least 40 px) on every side, clipped to the front's box when known,
  /// without the handle box; 0 = the mask's plane as fitted (KMR iiwa).
  double plane_refine_factor = 1.5;
  /// Laser: with the front's box known, fit the door line only on the scan points seen inside
  /// its columns (extension of Klingbeil §III-B.1); false = the window around the ray's first hit.
  bool laser_points_in_front_box = true;
  /// Box keypoints: the kind of a handle (when not given) from its box's metric width on the door
  /// plane less kind_parallax_m × |tan| of the horizontal view angle: wider than lever_min_width_m
  /// → lever on a door (InferHandleKindMetric); kind_parallax_m = 0 = the uncorrected width
  /// with lever_min_width_m 0.10 and width > height.
  double kind_parallax_m = 0.05;
  double lever_min_width_m = 0.085;  ///< see kind_parallax_m
  /// The kind (when not given) from the box's metric width on the door plane against the width a
  /// knob shows in that view (InferHandleKindKnobLine: the knob's width grows with the view's
  /// |tan|); false = the fixed width less kind_parallax_m × |tan| above. On fitting seeds 101–102
  /// and 201–202 (laser door plane, door fronts crossing the scan plane) it typed 0 of 137 knobs
  /// as levers (the fixed rule: 10, all seen > 45° off the normal) and 28 vs 19 of 367 levers as knobs.
  bool kind_knob_line = true;
  KnobWidthLine knob_line;  ///< see kind_knob_line
  /// Laser, doors, kind not given: a lever seen from its free end's side (view tangent, signed
  /// toward the free end, below −kind_image_min_tan) shows the parallax shortening it to a knob's
  /// width; there, when its box is not wider than the knob line + margin, the silhouette's lower
  /// end (HandleImageMeasurement::end_height_*_m) decides: below kind_image_lever_end_m it is a
  /// lever's arm, else a knob (rosette and knob both tall). Chosen on fitting seeds 101–102 and
  /// 201–202 (levers typed as knobs there 28 → 12, knobs as levers 0 → 1); ≤ 0 disables.
  double kind_image_min_tan = 0.6;
  double kind_image_lever_end_m = 0.05;  ///< see kind_image_min_tan
  /// Laser, kind not given: a close kind call — the box width within kind_ambiguity_band_m of the
  /// knob line's margin, or decided by the silhouette's lower end — makes the frame a two-kind
  /// mixture: the position covariance grows by w (1 − w) d dᵀ, d the other kind's p1 minus this
  /// one, w = kind_ambiguity_weight (0 disables). 0.25 / 1 cm chosen on fitting seeds 101–102,
  /// 201–202 (the wrong kinds there carried NEES 15–600 with the measurement noise alone).
  double kind_ambiguity_weight = 0.25;
  double kind_ambiguity_band_m = 0.01;  ///< see kind_ambiguity_weight
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// One handle box to turn into features.
struct HandleInput {
  Detection detection;                   ///< class "handle", score, box
  std::optional<HandleKind> kind;        ///< known kind; else inferred from the box and its front
  std::optional<std::string> hinge_side; ///< "left" | "right" when known (else from the door box)
};

/// Everything one frame offers.
struct FeatureInputs {
  const Rig* rig = nullptr;              ///< required; depth is registered to rig->left
  cv::Mat depth_m;                       ///< CV_32F metres, NaN invalid, registered to rig->left (its size); empty = none
  cv::Mat image_bgr;                     ///< CV_8UC3 colour image of rig->left, its size (the laser path measures the handle on it); empty = none
  std::optional<LaserScan> scan;         ///< needs rig->laser_from_camera
  std::vector<HandleInput> handles;      ///< handle boxes (after detection / context)
  std::vector<Detection> fronts;         ///< door / cabinet_door / refrigerator_door boxes (turn side, kind)
};

/// The features of one frame.
struct FrameFeatures {
  std::vector<ObjectResult> objects;     ///< one per handle input, same order
  std::optional<DoorResult> door;        ///< door plane of the first handle with a measured frame
};

/// Runs keypoints, plane/laser fusion and the task frame for every handle. A handle whose 3D
/// step fails keeps its keypoints and gets status "lost" with a reason, and no p1/p2/v1/frame
/// (DESIGN §5: unknown is null, never made up). Throws std::invalid_argument on bad options,
/// a missing rig, a depth image of the wrong type, or a depth or colour image whose size is not
/// the rig's left camera size.
FrameFeatures ExtractFeatures(const FeatureInputs& inputs, const KeypointModel& model, const FeatureOptions& options = {});

}  // namespace ajar::features
