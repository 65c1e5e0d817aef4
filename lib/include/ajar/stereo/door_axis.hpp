// Stereo line-plane door-axis reconstruction (ARMAR §III-B, Fig. 4): 2D line segments (edges →
// Hough → least-squares refinement) away from the handle, one plane per 2D line and camera
// centre, plane ∩ plane = 3D line, corners, the hinge axis on the hinge side pointing up, the
// door normal at the handle N_p (Eq. 4), the aperture angle, and a Ceres refinement over a
// window of stereo pairs. Frames: left camera optical frame; pixels of the (distorted) images.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/core/rig.hpp"
#include "ajar/stereo/geometry.hpp"

namespace ajar::stereo {

/// A refined 2D line segment (pixels).
struct LineSegment2d {
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();  ///< end points
  int support_px = 0;      ///< edge pixels of the least-squares fit
  double rms_px = 0.0;     ///< RMS distance of those pixels from the line
  /// Mean grey level 3 px to the left / right of the segment (seen along a → b): its appearance
  /// for left/right matching (parallel door, casing and wall edges differ in their two sides).
  double grey_left = 0.0, grey_right = 0.0;
  /// Contrast sign of the edge: +1 when the image is brighter on the `grey_left` side, −1 when
  /// darker, 0 unknown. The segment is fitted only to edge pixels of this polarity, so the two
  /// edges of a thin stripe (the dark gap between a door leaf and its frame) are separate
  /// segments, and left/right matching pairs only segments of equal polarity.
  int polarity = 0;
  double Length() const { return (b - a).norm(); }
  Eigen::Vector2d Direction() const { return (b - a).normalized(); }
};

/// Line detection parameters (ARMAR §III-B "hough transformation coupled with a linear regression").
struct LineDetectOptions {
  /// Edge hysteresis thresholds on the L2 Sobel magnitude (8-bit gradient units), as Canny's; the
  /// non-maximum suppression is per polarity (an edge is suppressed only by a stronger neighbour
  /// of the same contrast sign), so both edges of a 1–3 px door gap survive.
  double canny_low = 30.0, canny_high = 90.0;
  int hough_votes = 50;                        ///< HoughLinesP accumulator threshold
  double min_length_px = 60.0;                 ///< shortest kept segment, pixels
  double max_gap_px = 6.0;                     ///< HoughLinesP maximum gap, pixels
  double refine_band_px = 1.5;                 ///< edge pixels within this distance refine a line
  double merge_angle_rad = 0.02;               ///< collinear segments within this angle …
  double merge_dist_px = 2.0;                  ///< … and this offset are merged
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// A circle of the image whose edges are ignored (the handle: ARMAR avoids "edges pixels close to
/// the handle, because in this region a hough transformation … will fail").
struct ExclusionCircle {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double radius_px = 0.0;
};

/// Line segments of a BGR (or grey) image, edges inside `exclude` removed, least-squares refined
/// and merged; longest first. Edge pixels are placed at the centroid of the first differences
/// across the edge in linear light (sRGB decoded), which is exact for area-sampled steps at any
/// sub-pixel phase; each segment is fitted to pixels of one polarity (LineSegment2d::polarity).
std::vector<LineSegment2d> DetectLineSegments(const cv::Mat& image, const std::vector<ExclusionCircle>& exclude = {},
                                              const LineDetectOptions& options = {});

/// A matched left/right line and its 3D line (plane ∩ plane).
struct StereoLine {
  LineSegment2d left, right;
  Line3d line;                 ///< direction reliable, position less so (ARMAR)
  Eigen::Vector3d end_a = Eigen::Vector3d::Zero(), end_b = Eigen::Vector3d::Zero();  ///< left end points back-projected onto the line
};

/// Options of the line matching.
struct LineMatchOptions {
  double max_angle_rad = 0.05;       ///< image directions of a pair within this angle
  double min_overlap = 0.5;          ///< overlap of the pair along the epipolar (row) direction, fraction
  double min_depth_m = 0.3, max_depth_m = 6.0;  ///< depth of the 3D line's mid point
  double min_plane_angle_rad = 0.02; ///< the two planes must cross at least at this angle
  double max_grey_diff = 40.0;       ///< side grey levels of a pair within this (8-bit levels)
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Matches left/right segments (orientation, overlap along the epipolar lines, positive depth)
/// and intersects their planes (ARMAR Λ_i = Φ_(L,L) ∧ Φ_(μ,R)). Greedy best pairs.
std::vector<StereoLine> MatchStereoLines(const Rig& rig, const std::vector<LineSegment2d>& left,
                                         const std::vector<LineSegment2d>& right, const LineMatchOptions& options = {});

/// Corners H: intersections of pairs of matched lines crossing at more than `min_angle_rad`,
/// inside both images, triangulated from left and right (ARMAR "triangulation in a minimal square fashion").
std::vector<Eigen::Vector3d> TriangulateCorners(const Rig& rig, const std::vector<StereoLine>& lines,
                                                double min_angle_rad = 0.5, double max_extension_px = 30.0);

/// Hinge side of the door seen from the camera.
enum class HingeSide { kLeft, kRight, kAuto };
/// "left" | "right" | "auto"; throws std::invalid_argument otherwise.
HingeSide ParseHingeSide(const std::string& s);

/// Door-axis parameters.
struct DoorAxisOptions {
  LineDetectOptions lines;
  LineMatchOptions match;
  HingeSide hinge = HingeSide::kAuto;
  double max_tilt_rad = 0.12;              ///< hinge candidates within this angle of vertical (gravity)
  double min_axis_length_m = 0.5;          ///< the hinge edge must be at least this long (3D extent)
  double min_hinge_distance_m = 0.35;      ///< horizontal distance from I_p to the hinge edge, lower bound
  double max_hinge_distance_m = 1.3;       ///< upper bound
  double handle_exclusion_px = 25.0;       ///< radius added around the handle blob when ignoring edges
  /// The hinge edge bounds the leaf: its two sides (LineSegment2d::grey_left/right, 3 px off the
  /// line, in both images) must differ by at least this many 8-bit grey levels. A texture line
  /// inside the leaf (wood grain) has the leaf on both sides and would otherwise be taken as the
  /// first edge from the handle.
  double min_hinge_contrast = 6.0;
  /// Second pass for a weak leaf edge next to a strong casing edge: width (px) of the strip on the
  /// handle side of the first choice searched again with the edge thresholds (canny_low/high)
  /// scaled by `leaf_search_threshold_scale`; 0 turns the pass off.
  double leaf_search_px = 12.0;
  double leaf_search_threshold_scale = 1.0 / 3.0;
  /// The handle's standoff from the door face, metres (a model offset like ARMAR's M_p offset):
  /// Eq. 4 is evaluated at I_p moved back onto the face, so N_p is the face normal rather than
  /// the normal of the plane through the axis and the proud I_p. 0 = literal Eq. 4.
  double handle_standoff_m = 0.06;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// The handle as the door-axis step needs it (from the tracker or the truth).
struct HandleObservation {
  Eigen::Vector2d ip_img = Eigen::Vector2d::Zero();   ///< I_p, left pixels
  Eigen::Vector3d ip = Eigen::Vector3d::Zero();       ///< I_p, metres
  double exclusion_radius_px = 60.0;                  ///< radius of the handle's image area around ip_img
};

/// Result of the door-axis step.
struct DoorAxis {
  bool ok = false;
  std::string reason;                      ///< why not ok ("no near-vertical 3D line on the left")
  Line3d axis;                             ///< hinge axis, direction up (against gravity), point at handle height
  std::string hinge_side;                  ///< "left" | "right" (the one used)
  std::optional<Eigen::Vector3d> normal_at_handle;  ///< N_p (Eq. 4), toward the camera
  std::optional<Eigen::Vector4d> plane;    ///< door plane (N_p, −N_p·P_axis)
  int axis_line = -1;                      ///< index into lines of the chosen edge
  LineSegment2d axis_left, axis_right;     ///< its 2D segments (for refinement and drawing)
  std::vector<LineSegment2d> left_segments, right_segments;
  std::vector<StereoLine> lines;
  std::vector<Eigen::Vector3d> corners;
};

/// Door axis from one stereo pair (ARMAR §III-B). `gravity_in_camera` comes from the rig. The
/// hinge is the leaf's own edge on the hinge side: among the gated near-vertical stereo lines
/// (tilt, length, side contrast, 3D distance from I_p), the first met in the left image going
/// from the handle toward the hinge (image order: the 3D line positions are too noisy to tell the
/// leaf edge from the casing edge a few mm behind it), then a second, more sensitive pass in a
/// strip next to it when its handle side does not look like the leaf.
DoorAxis EstimateDoorAxis(const Rig& rig, const cv::Mat& left_bgr, const cv::Mat& right_bgr,
                          const HandleObservation& handle, const DoorAxisOptions& options = {});

/// N_p by ARMAR Eq. 4 at I_p moved `standoff_m` back toward the door face along N_p (a fixed
/// point iteration, 4 steps), oriented toward the camera. standoff_m = 0 is Eq. 4 itself.
std::optional<Eigen::Vector3d> DoorNormalAtHandle(const Line3d& axis, const Eigen::Vector3d& ip, double standoff_m);

/// One observation of the hinge edge for the window refinement.
struct AxisObservation {
  LineSegment2d left, right;                                        ///< the edge's segments
  Eigen::Isometry3d cam_from_ref = Eigen::Isometry3d::Identity();   ///< left camera of this pair from the reference frame
};

/// Refines a 3D line over a window of stereo pairs with Ceres: the reprojection of the line onto
/// every 2D segment (distances of the segment end points to the projected line, both cameras;
/// ARMAR §III-B "refine the axis over several stereo pairs"). Returns the refined line (reference
/// frame, same orientation as `initial`).
Line3d RefineAxisOverPairs(const Rig& rig, const std::vector<AxisObservation>& observations, const Line3d& initial,
                           int max_iterations = 30);

}  // namespace ajar::stereo
