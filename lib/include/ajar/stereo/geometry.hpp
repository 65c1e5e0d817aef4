// Stereo line/plane/point geometry of the ARMAR-IIIa door and handle model (ARMAR §III-B).
// Frames: everything is in the left ("reference") camera optical frame unless a name says
// otherwise; `cam_from_ref` maps reference coordinates into a camera. Units metres, pixels.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <vector>

#include "ajar/core/camera.hpp"
#include "ajar/core/rig.hpp"

namespace ajar::stereo {

/// A 3D line: a point on it and a unit direction (reference frame, metres).
struct Line3d {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  ///< unit
};

/// A viewing ray: camera centre and unit direction, reference frame.
struct Ray3d {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  ///< unit
};

/// The plane Φ spanned by a 2D image line (through pixels `a`, `b`) and its camera centre C_j,
/// in Hessian normal form (n, d): n·x + d = 0, |n| = 1, in the reference frame (ARMAR §III-B).
/// Lens distortion is removed from the two pixels first. The sign of n is arbitrary.
/// Returns std::nullopt when a == b (no line).
std::optional<Eigen::Vector4d> PlaneFromImageLine(const PinholeCamera& camera, const Eigen::Isometry3d& cam_from_ref,
                                                  const Eigen::Vector2d& a, const Eigen::Vector2d& b);

/// Plane ∩ plane (the ARMAR "∧" operator on Hessian planes): a 3D line whose point is the one
/// nearest the origin. Returns std::nullopt when the planes are parallel (sin of the angle
/// between the normals below `min_sin`).
std::optional<Line3d> IntersectPlanes(const Eigen::Vector4d& plane_a, const Eigen::Vector4d& plane_b,
                                      double min_sin = 1e-9);

/// Ray through a pixel of a camera, expressed in the reference frame.
Ray3d PixelRay(const PinholeCamera& camera, const Eigen::Isometry3d& cam_from_ref, const Eigen::Vector2d& pixel);

/// Least-squares intersection of ≥ 2 rays: the point minimising the sum of squared distances
/// to the rays ([18] in ARMAR, "triangulation in a minimal square fashion"). Returns
/// std::nullopt with fewer than 2 rays or (near-)parallel rays.
std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray3d>& rays);

/// Triangulates a left/right pixel correspondence of a stereo rig (left camera frame).
/// Returns std::nullopt when the rig has no right camera, the rays are parallel, or the point
/// lies behind either camera.
std::optional<Eigen::Vector3d> TriangulateStereo(const Rig& rig, const Eigen::Vector2d& left_px,
                                                 const Eigen::Vector2d& right_px);

/// Intersection of two 2D image lines given by two points each (homogeneous cross product).
/// Returns std::nullopt for parallel lines.
std::optional<Eigen::Vector2d> IntersectImageLines(const Eigen::Vector2d& a0, const Eigen::Vector2d& a1,
                                                   const Eigen::Vector2d& b0, const Eigen::Vector2d& b1);

/// Fundamental matrix of a rig (x_rightᵀ F x_left = 0 on undistorted pixels). Throws
/// std::invalid_argument when the rig has no right camera.
Eigen::Matrix3d FundamentalMatrix(const Rig& rig);

/// Distance (pixels) of an undistorted right pixel from the epipolar line of an undistorted left pixel.
double EpipolarDistancePx(const Eigen::Matrix3d& fundamental, const Eigen::Vector2d& left_px,
                          const Eigen::Vector2d& right_px);

/// Door normal at the handle, ARMAR Eq. 4: N_p = ((P_axis − I_p) × D_axis) / ‖(P_axis − I_p) × D_axis‖.
/// The sign of Eq. 4 depends on the hinge side (for an upward D_axis it points away from the
/// camera when the hinge is on the left); with `toward_camera_at` set, N_p is flipped so that it
/// points toward that point (the camera centre, usually the origin): the pull direction and the
/// DESIGN §5 plane convention. Returns std::nullopt when I_p lies on the axis.
std::optional<Eigen::Vector3d> NormalAtHandle(const Line3d& axis, const Eigen::Vector3d& ip,
                                              const std::optional<Eigen::Vector3d>& toward_camera_at = Eigen::Vector3d::Zero());

/// ARMAR task frame T (§III-B): origin M_p, z = N_p, x = the handle direction made orthogonal
/// to z, y = z × x. Returns frame_from_task (reference_from_task) or std::nullopt when the
/// handle direction is parallel to N_p.
std::optional<Eigen::Isometry3d> ArmarTaskFrame(const Eigen::Vector3d& mp, const Eigen::Vector3d& normal_at_handle,
                                                const Eigen::Vector3d& handle_axis);

/// Door aperture angle (ARMAR §III-B "as an aftereffect the door's angle of aperture"): the
/// unsigned angle (radians, [0, π]) between the current door normal and the closed-door normal.
double ApertureAngle(const Eigen::Vector3d& normal, const Eigen::Vector3d& closed_normal);

/// Distance (metres) between two 3D lines measured at the point of `a` nearest to `at`
/// (e.g. the hinge position error at handle height: distance from that point to line `b`).
double LineDistanceAt(const Line3d& a, const Line3d& b, const Eigen::Vector3d& at);

/// Angle (radians, [0, π/2]) between two line directions, sign-free.
double LineAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

/// The axis end of a round bar (radius `radius_m`, flat end) from the image extreme of its end
/// (beyond ARMAR §II-C, whose blob ends are silhouette points). The image extreme along the bar's
/// image direction is a point of the end face's rim in the plane of the viewing ray v (from
/// `viewpoint`) and the bar axis a = (tip_silhouette − other_end)/|…|, on the side that extends
/// the image: toward the viewer when the end points away from it (v·a > 0), away otherwise.
/// Returns tip_silhouette + sign(v·a) · r · (v − (v·a)a)/|…|: an approximation (the exact extreme
/// also depends on the image plane's orientation; seeded test: the residual stays below 1/4 of the
/// uncorrected error r for ends on the optical axis with |v·a| >= 0.3). Chosen over the exact
/// first-order rim point on the development seeds 101, 1, 7, where the bar direction comes from
/// the rosette-side end (≈ 20° off) and the exact form moved M_p more (median 11.8 vs 8.4 mm).
/// Also for a bar across the viewing ray (end face edge-on): each camera of a stereo pair then
/// sees the rim on its own side, and the triangulated end is ≈ r too near. For a stereo
/// point of a near-parallel rig `viewpoint` is the middle of the baseline. Frames: any, all
/// arguments in the same one. Unchanged when r <= 0 or v ∥ a.
/// `side` = +1 / −1 forces sign(v·a) (derivatives of the result near v·a = 0); 0 = from v·a.
Eigen::Vector3d BarAxisEndFromRim(const Eigen::Vector3d& other_end, const Eigen::Vector3d& tip_silhouette, double radius_m,
                                  const Eigen::Vector3d& viewpoint, int side = 0);

}  // namespace ajar::stereo
