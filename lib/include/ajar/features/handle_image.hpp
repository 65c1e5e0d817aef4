// The handle itself in the colour image (extension of Klingbeil et al. §III-B for the laser
// path, DESIGN §3.3/§3.4): the pixels of the handle box whose colour differs from the door face
// around the box are the handle; their silhouette gives the kind (a lever's thin free end against
// its rosette, a knob's round body, a bar's length), the lever's turn side (the rosette end), and
// the Klingbeil Table I key points p1 / p2 in the image, back-projected through the door plane
// (from the laser) at the handle's standoff from the door, instead of the box fractions α β γ.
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

/// Options of MeasureHandleInImage().
struct HandleImageOptions {
  /// The door colour: pixels of a ring around the box, from ring_gap_px outside it, ring_width_px
  /// wide (clipped to the front's box when known), pixels.
  double ring_gap_px = 2.0;
  double ring_width_px = 4.0;
  /// A box pixel is the handle when its CIE Lab distance from the ring's median colour exceeds
  /// max(min_colour_distance, colour_spread_factor × the ring's 90 % distance quantile) (texture).
  double min_colour_distance = 14.0;
  double colour_spread_factor = 1.5;
  /// The handle pixels' bounding box must cover at least this fraction of the box's width and
  /// height (else the handle does not stand out by colour: box keypoints), fraction.
  double min_cover = 0.7;
  int min_points = 12;  ///< fewer handle pixels → not measured
  /// A horizontal handle's end is thin when the silhouette's height there (max over the end
  /// window, `end_window` of its width) is below thin_end_ratio × its 90 % column height: one
  /// thin end and one thick end = a lever's free end and rosette.
  double thin_end_ratio = 0.65;
  double end_window = 0.2;  ///< see thin_end_ratio, fraction of the silhouette's width
  /// Elongated (length on the door plane > this × height) with no thin end: a bar pull; else a knob.
  double elongated_ratio = 2.5;
  /// Vertical on the door plane (height > this × width): a bar pull.
  double vertical_ratio = 1.5;
  /// Lever turn side from the silhouette (the thick end) instead of the side given (the door box).
  /// Off: on fitting seeds 101-102 (truth boxes) it turned 2 levers the door box had right, and
  /// gained none.
  bool turn_side_from_image = false;
  double rosette_standoff_m = 0.008;   ///< the lever rosette's visible face in front of the door, metres
  double push_point_from_tip_m = 0.02; ///< lever push point p2: this far from the free end along the arm, metres
  /// When the handle does not stand out by colour, a bar's midpoint and a knob's centre are
  /// measured on the box as its silhouette (the box's extent is the handle's); levers are not.
  bool box_as_silhouette = true;
  double pixel_sigma_px = 0.7;  ///< silhouette edge noise of p1_img, pixels
  /// Levers: the rosette centre's error along u grows with the view's obliquity (the neck and the
  /// arm cover the rosette): σ_u² += (this × |tan| of the horizontal view angle × the silhouette's
  /// width in pixels)². Fitted on fitting seeds 101–102 and 201–202 (lever p1_img u errors: robust
  /// sd 0.41 / 1.05 / 1.98 px at |tan| < 0.3 / 0.3–0.6 / 0.6–1; 0.7 px alone held 85 % of them
  /// within 1.96 σ, with this term 95 %).
  double lever_view_sigma = 0.05;
  /// Levers seen more than this far off the door normal (|tan| of the horizontal view angle): p1
  /// from the silhouette's axis-side end instead of the rosette centre (the neck and the arm's
  /// parallax hide and stretch the rosette). That end is the arm's start cap (`lever_arm_radius_m`
  /// behind the axis, at the standoff; its front rim when seen from the free end's side) or the
  /// rosette's rim (`lever_rosette_radius_m` from the axis, on the door), whichever lies farther
  /// out in the image: p1 is the candidate nearer the free end. ≤ 0 = always the rosette centre.
  double lever_axis_end_min_view_tangent = 0.9;
  double lever_arm_radius_m = 0.010;      ///< see lever_axis_end_min_view_tangent (synthetic levers: 8–12 mm)
  double lever_rosette_radius_m = 0.024;  ///< see lever_axis_end_min_view_tangent (discs 22–30 mm, plates 18–24 mm half-width)
  /// p1 covariance of the axis-end estimate: along the door (the radii's spread) and in height (the
  /// arm line at the axis; far = seen from the free end's side, where the line is extrapolated along
  /// an arm pointing at the camera). Fitted on fitting seeds 101–102, 201–202 (errors of the levers
  /// seen beyond 42°: along the door sd 4–8 mm, height sd 3.5 mm, 11 mm from the free end's side).
  double lever_axis_end_sigma_m = 0.006;
  double lever_axis_end_sigma_y_m = 0.0035;     ///< see lever_axis_end_sigma_m
  double lever_axis_end_sigma_y_far_m = 0.011;  ///< see lever_axis_end_sigma_m
  /// A bar pull cut by the image border at an end of its long side: p1 = the midpoint of its
  /// visible silhouette on the door plane, with the unknown hidden length in the covariance along
  /// the bar (as HandleDepthOptions::measure_cut_bars: σ = (bar_max_length_m − visible) / (2√3)),
  /// instead of no measurement. false: such a bar is `lost` with a reason.
  bool measure_cut_bars = true;
  double bar_max_length_m = 0.6;  ///< longest bar pull expected, metres (see measure_cut_bars)
  /// A detector box that cuts an end of the handle off: the silhouette is followed past the box's
  /// edge, up to the box grown by `search_grow_fraction` of its width (height) plus
  /// `search_grow_px` on each side (on the front, when its box is known), but only as runs of
  /// handle-coloured pixels continuing outward from one on the box's edge: a surface beside the
  /// box (a speck, the casing beyond a lever's tip) does not join. The door-colour ring lies
  /// around the grown box. 0 / 0 = the box alone. Chosen on development seeds 201–202 (300
  /// frames, laser, within 2 cm of all 275 targets, detector boxes / truth boxes): the box alone
  /// 181 / 201; 2, 3, 4, 6 px: 188 / 201, 189 / 201, 188 / 202, 187 / 199; 10 % + 1 px 188 / 201,
  /// 20 % + 2 px 187 / 200.
  double search_grow_fraction = 0.0;
  double search_grow_px = 3.0;  ///< see search_grow_fraction, pixels
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// What the colour image shows of one handle.
struct HandleImageMeasurement {
  bool ok = false;
  std::string reason;                    ///< empty when ok
  HandleKind kind = HandleKind::kLever;  ///< given, or from the silhouette
  bool kind_from_image = false;          ///< the silhouette decided the kind
  std::optional<TurnSide> side_from_image;  ///< levers: the rosette end
  Eigen::Vector2d p1_img = Eigen::Vector2d::Zero();  ///< Table I p1 in the image, pixels
  std::optional<Eigen::Vector2d> p2_img;             ///< lever push point, pixels
  Eigen::Matrix2d p1_cov_px2 = Eigen::Matrix2d::Identity();  ///< its uncertainty, pixels²
  bool vertical = false;          ///< long side up on the door plane
  bool truncated = false;         ///< not ok because the end that defines p1 lies at the image border
  /// A bar measured although an end of it lies at the image border (HandleImageOptions::measure_cut_bars).
  bool cut_by_border = false;
  bool silhouette_is_box = false; ///< no colour contrast: the box taken as the silhouette (bars, knobs)
  bool lever_from_axis_end = false; ///< lever p1 from the silhouette's axis-side end (oblique view), not the rosette centre
  int handle_px = 0;              ///< pixels taken for the handle
  double colour_threshold = 0.0;  ///< the Lab distance threshold used
  double width_m = 0.0, height_m = 0.0;  ///< silhouette extent on the door plane at the standoff, metres
  /// Shape of the silhouette along u (its column heights over their 90 % quantile): the tallest
  /// column in the left / right end window (`end_window` of its width) and the lowest column in
  /// the middle 60 %. A lever: one thin end; a knob seen from the side: a thin waist (the neck)
  /// between two tall ends (rosette, knob).
  double end_ratio_left = 0.0, end_ratio_right = 0.0, waist_ratio = 0.0;
  /// The same end heights in metres on the door plane (column pixels × the silhouette's height_m
  /// per pixel row).
  double end_height_left_m = 0.0, end_height_right_m = 0.0;
};

/// Segments the handle in the colour image `bgr` (CV_8UC3) inside `box` against the colour of the
/// door face around it, and measures p1_img (p2_img for levers) from the silhouette with the door
/// plane `plane` (handle frame from it and gravity; e.g. the laser's vertical door plane):
/// lever: the rosette's horizontal centre (its pixels above and below the arm) on the door, moved
/// the lever's standoff out along the normal, at the height of the arm's centre line; p2
/// `push_point_from_tip_m` back from the arm's free end (oblique-view end correction); knob: the
/// silhouette's box centre plus half the image displacement δ of a point moved the standoff out
/// from the door (the silhouette is the rosette ∪ the knob, δ apart); bar: the midpoint of its two ends back-projected onto the plane at the
/// standoff. `kind` empty = from the silhouette (one thin end: lever with the axis at the thick
/// end; else elongated: bar; else knob; vertical: bar); when the silhouette cannot tell, `fallback_kind`.
/// `standoff_of` gives the handle's standoff from the door per kind (metres). Failures (no
/// colour contrast, the defining end at the image border: `truncated`) come back with ok = false
/// and a reason. Throws std::invalid_argument on a wrong image type or bad options.
HandleImageMeasurement MeasureHandleInImage(const cv::Mat& bgr, const PinholeCamera& camera, const Box2d& box,
                                            const std::optional<Box2d>& front_box, const DoorPlane& plane,
                                            const Eigen::Vector3d& gravity_in_camera,
                                            const std::optional<HandleKind>& kind, HandleKind fallback_kind,
                                            TurnSide side, const KeypointModel& standoff_of,
                                            const HandleImageOptions& options = {});

}  // namespace ajar::features
