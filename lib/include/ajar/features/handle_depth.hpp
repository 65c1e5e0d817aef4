// The handle itself in the depth image (extension of KMR iiwa §II-D, DESIGN §3.3/§3.5): the
// pixels of the handle box that stand out of the fitted door plane are the handle; their depth
// gives its standoff from the door and their footprint on the handle's own plane gives the
// Klingbeil Table I key points (lever: rotation axis at the rosette end of the arm, push point;
// knob: centre; bar pull: midpoint of the bar) without the box-fraction model α β γ.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "ajar/core/camera.hpp"
#include "ajar/core/output.hpp"
#include "ajar/features/door_plane.hpp"
#include "ajar/features/keypoints.hpp"

namespace ajar::features {

/// Options of MeasureHandleInDepth().
struct HandleDepthOptions {
  double box_margin_px = 2.0;        ///< the handle box grown by this on every side, pixels
  /// The handle's connected region of standing-out pixels may reach this × max(box w, h) beyond
  /// the grown box (a detector box that cuts the handle); 0 = only the grown box.
  double region_grow_fraction = 0.0;
  /// Lever turn side from the rosette (the axis end shows the rosette above and below the arm, a
  /// few mm out of the door): the box pixels beside the arm within rosette_reach_m of each end of
  /// it; the end whose mean standoff is higher by ≥ rosette_min_contrast standard errors holds the
  /// axis. turn_side_from_depth = use it instead of the side given (when decided).
  bool turn_side_from_depth = true;
  double rosette_reach_m = 0.035;
  double rosette_min_contrast = 4.0;
  /// ... and by at least this much (a rosette stands ≥ 6 mm out and covers part of the window;
  /// close up, a tiny plane tilt alone passes the standard-error test), metres.
  double rosette_min_step_m = 0.002;
  /// When the test is powerful enough ((rosette_min_contrast + 2) standard errors ≤ the step) and
  /// the ends differ by less than the step, there is no rosette: a horizontal handle is a bar pull
  /// even on a "door" (or with no front known). Off: on fitting seed 101 it turned 6 of 51 levers
  /// (rosette hidden or outside the end windows) into bars.
  bool bar_without_rosette = false;
  /// A pixel belongs to the handle when it stands out of the door plane by more than
  /// max(min_standoff_m, noise_sigmas · σ(z)), σ(z) = depth_noise_per_m · z² (Kinect-like noise).
  double min_standoff_m = 0.02;
  double noise_sigmas = 3.0;         ///< see min_standoff_m
  double depth_noise_per_m = 1.4e-3; ///< depth noise model σ(z) = k z², metres per metre²
  double max_standoff_m = 0.13;      ///< pixels farther out than this are not the handle (a hand, clutter), metres
  int min_points = 8;                ///< fewer handle pixels → not measured
  /// The body of the handle: handle pixels within this many σ(z) (at least `min_body_window_m`)
  /// of the mode of their standoff; the mode is found by re-centring the window three times.
  double body_window_sigmas = 2.5;
  double min_body_window_m = 0.008;  ///< see body_window_sigmas, metres
  /// Mean depth of the visible front of the body below its centre line, as a fraction of the
  /// body's half thickness r (measured across its long side in the image): π/4 for a round bar
  /// seen from the front (levers, bar pulls), 2/3 for a sphere. Knobs are flatter than a sphere
  /// along the door normal: 2/3 · q for a knob q times as deep as wide; 0.54 (q ≈ 0.81) fitted on
  /// fitting seeds 101–102, where 2/3 left a −3.2 mm z bias (median over 85 knobs).
  double round_profile = 0.7853981633974483;
  double knob_profile = 0.54;
  /// Uncertainty of that profile (flat bars, flattened knobs), as a fraction of r.
  double profile_sigma = 0.2;
  /// The half thickness r is half this quantile of the runs of handle pixels across the long
  /// side (one run per image column of a horizontal handle, per row of a vertical one), in
  /// metres at the handle's depth. Runs through the neck or the rosette beside the arm are longer
  /// than the arm's own (more of them the more obliquely the handle is seen), so a quantile below
  /// the median keeps r to the arm. 0.25 chosen on development seeds 201–202 (depth, truth
  /// boxes; median 0.5 before): levers seen 66–90° off the normal had their standoff −7.2 mm low
  /// (→ −3.7), within 2 cm 96.1 / 97.0 % → 97.1 / 97.8 %; 0.2 gave the same, 0.15 misjudged knobs.
  double thickness_run_quantile = 0.25;
  /// Lever push point p2: this far from the free end of the arm along it, metres.
  double push_point_from_tip_m = 0.02;
  /// Kind from the handle's extent on the door (when not given): longer than `elongated_ratio` ×
  /// its thickness seen in the image → lever on a door, bar elsewhere (vertical → bar); else a
  /// knob (a sphere's footprint on the plane through its centre stretches by 1/cos of the view
  /// angle, so 2.5 keeps knobs knobs up to 66° off the normal; levers and bars are ≥ 3.5).
  double elongated_ratio = 2.5;
  /// The ends are measured on body pixels no more than max(min_body_window_m / 2, this many σ(z))
  /// below the centre line (a lever's neck seen obliquely lies below it and would extend the arm).
  double extent_below_sigmas = 1.0;
  /// A bar pull cut by the image border at an end of its long side: p1 = the midpoint of its
  /// visible part (a point on the bar, where a gripper can take it) with the unknown hidden length
  /// in the covariance along the bar (HandleDepthMeasurement::cut_by_border), instead of no
  /// measurement. The hidden part is taken as h ~ U[0, bar_max_length_m − visible length]; p1
  /// then lies h/2 short of the true midpoint, so the along-bar σ is the RMS of h/2,
  /// (bar_max_length_m − visible) / (2√3). Beyond the paper (KMR iiwa §II-D, Klingbeil Table I
  /// define the bar's p1 as its midpoint). false: such a bar is `lost` with a reason.
  bool measure_cut_bars = true;
  double bar_max_length_m = 0.6;  ///< longest bar pull expected, metres (see measure_cut_bars)
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// What the depth image shows of one handle.
struct HandleDepthMeasurement {
  bool ok = false;
  std::string reason;                     ///< empty when ok
  HandleKind kind = HandleKind::kLever;   ///< given, or inferred from the body's extent
  Eigen::Vector3d p1_in_cam = Eigen::Vector3d::Zero();  ///< Table I p1 (camera frame, metres)
  std::optional<Eigen::Vector3d> p2_in_cam;             ///< lever push point
  Eigen::Vector2d p1_img = Eigen::Vector2d::Zero();     ///< projection of p1, pixels
  std::optional<Eigen::Vector2d> p2_img;                ///< projection of p2, pixels
  Eigen::Matrix2d p1_cov_px2 = Eigen::Matrix2d::Identity();  ///< in-plane uncertainty of p1, as pixels
  double standoff_m = 0.0;        ///< p1's distance from the door plane toward the camera (body centre line)
  double standoff_sigma_m = 0.0;  ///< its standard deviation (noise of the mean + profile)
  double front_standoff_m = 0.0;  ///< mean standoff of the body's visible front
  double length_m = 0.0;          ///< 10–90 % extent of the measured body points along the long side
  double thickness_m = 0.0;       ///< extent across it
  bool vertical = false;          ///< long side along the handle frame y (up)
  std::optional<TurnSide> side_from_depth;  ///< levers: the turn side the rosette shows (when decided)
  std::optional<double> rosette_contrast;    ///< its test statistic (standard errors, + = axis left)
  std::optional<double> rosette_step_m;      ///< the mean standoff difference itself (left − right end), metres
  bool no_rosette = false;                   ///< the test could have seen a rosette and saw none
  bool truncated = false;         ///< not ok because the end that defines p1 lies at the image border
  /// A bar measured although an end of it lies at the image border (HandleDepthOptions::measure_cut_bars):
  /// p1 is the visible part's midpoint, its covariance holds the unknown hidden length.
  bool cut_by_border = false;
  int handle_px = 0;              ///< pixels standing out of the plane (the connected region)
  int handle_px_in_box = 0;       ///< of those, inside the grown box
  int body_px = 0;                ///< of those, on the body
  int box_px = 0;                 ///< valid depth pixels in the (grown) box
  int front_px = 0;               ///< of those, farther out than max_standoff_m (an occluder)
  int behind_px = 0;              ///< of those, clearly behind the plane (a wrong plane shows many)
  int on_plane_px = 0;            ///< of those, on the plane within the noise (the door around the handle)
  /// on_plane_px / (box_px − handle_px_in_box): near 1 when the plane is the surface the handle is on.
  double OnPlaneFraction() const {
    const int rest = box_px - handle_px_in_box;
    return rest > 0 ? static_cast<double>(on_plane_px) / rest : 0.0;
  }
};

/// Segments the handle in the depth image (CV_32F metres, NaN invalid, registered to `camera`)
/// inside `box` against the door plane `plane` (handle frame rotation from `plane` and gravity),
/// and measures p1 (p2 for levers) from the 3D handle geometry: the body's half thickness r from
/// its pixel runs across the long side at its depth; standoff = mean depth of the body's front
/// minus profile · r along the viewing direction; in-plane position from the footprints of the
/// body pixels on the plane through the centre line (lever: latch-side end of the arm, corrected
/// for the oblique view, + r along it, on the `side` given, p2 `push_point_from_tip_m` from the
/// free end; knob: centre of the extent; bar: midpoint of the extent along its long side). `kind`
/// empty = inferred from the measured 3D points (elongated or not, vertical or not, on a "door"
/// or another front). Failures (no depth in the box, too few handle pixels, the defining end at
/// the image border: `truncated`) come back with ok = false and a reason. Throws
/// std::invalid_argument on a wrong image type or bad options.
HandleDepthMeasurement MeasureHandleInDepth(const cv::Mat& depth_m, const PinholeCamera& camera, const Box2d& box,
                                            const DoorPlane& plane, const Eigen::Vector3d& gravity_in_camera,
                                            const std::optional<HandleKind>& kind, TurnSide side,
                                            const std::string& front_class = "door",
                                            const HandleDepthOptions& options = {});

}  // namespace ajar::features
