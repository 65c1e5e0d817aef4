// The door plane and the handle task frame built on it (KMR iiwa §II-D, DESIGN §3.5, §3.9),
// shared by the depth and the laser fusion, with first-order covariance propagation.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>

#include "ajar/core/camera.hpp"
#include "ajar/core/output.hpp"

namespace ajar::features {

/// A door plane n·p + d = 0 in the camera frame, unit normal pointing out of the door toward
/// the camera (so d > 0 for a plane in front of the camera), with the covariance of a small
/// perturbation (δθ₁, δθ₂, δd): the normal tilted by δθ₁ about t₁ and δθ₂ about t₂ (t₁, t₂ an
/// orthonormal tangent basis, see Tangents()), and the offset moved by δd metres.
struct DoorPlane {
  Eigen::Vector3d normal_in_cam = Eigen::Vector3d(0, 0, -1);  ///< unit, toward the camera
  double d_m = 1.0;                                           ///< n·p + d = 0
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();              ///< of (δθ₁ rad, δθ₂ rad, δd m)
  int inliers = 0;                                            ///< points supporting the plane
  double rms_m = 0.0;                                         ///< rms point-to-plane residual of the inliers
  /// An orthonormal basis (t₁, t₂) of the plane, t₁ = normalise(n × e) for the camera axis e least parallel to n.
  std::pair<Eigen::Vector3d, Eigen::Vector3d> Tangents() const;
  /// The plane perturbed by (δθ₁, δθ₂, δd).
  DoorPlane Perturbed(const Eigen::Vector3d& delta) const;
  /// (a, b, c, d) as in the ajar/1 `door.plane` field.
  Eigen::Vector4d Coefficients() const { return {normal_in_cam.x(), normal_in_cam.y(), normal_in_cam.z(), d_m}; }
};

/// Least-squares plane through 3D points (PCA) with the (δθ₁, δθ₂, δd) covariance of the
/// linearised fit, σ² (JᵀJ)⁻¹ with σ² the residual variance (or `noise_sigma_m`² when larger).
/// The normal is oriented toward the camera origin. Needs ≥ 3 non-collinear points; returns
/// std::nullopt otherwise.
std::optional<DoorPlane> FitPlaneLeastSquares(const Eigen::Matrix3Xd& points_in_cam, double noise_sigma_m = 0.0);

/// Intersection of the camera ray through the origin with direction `ray_in_cam` and the plane
/// moved `offset_m` toward the camera (n·p + d − offset = 0). std::nullopt when the ray is
/// parallel to the plane or the hit lies behind the camera.
std::optional<Eigen::Vector3d> IntersectRayPlane(const Eigen::Vector3d& ray_in_cam, const DoorPlane& plane,
                                                 double offset_m = 0.0);

/// KMR iiwa handle frame rotation camera_from_handle: z = the plane normal (toward the camera),
/// y = up (−gravity) projected into the plane, x = y × z. std::nullopt when gravity is parallel
/// to the normal (a horizontal "door").
std::optional<Eigen::Matrix3d> HandleFrameRotation(const Eigen::Vector3d& normal_in_cam,
                                                   const Eigen::Vector3d& gravity_in_camera);

/// Inputs of the handle task frame and their uncertainties.
struct TaskFrameInputs {
  Eigen::Vector2d p1_img;                                   ///< keypoint, pixels
  Eigen::Matrix2d p1_cov_px2 = Eigen::Matrix2d::Identity(); ///< its covariance
  DoorPlane plane;                                          ///< door plane (with covariance)
  double offset_m = 0.0;                                    ///< handle offset from the door toward the camera
  double offset_sigma_m = 0.0;                              ///< its standard deviation
  Eigen::Vector3d gravity_in_camera = Eigen::Vector3d(0, 1, 0);  ///< unit
  double gravity_sigma_rad = 0.0;                           ///< gravity direction uncertainty (roll about z)
};

/// The handle task frame: origin p1 = ray(p1_img) ∩ (plane + offset), rotation from
/// HandleFrameRotation(), and its 6×6 covariance over (x y z, then small rotations about the
/// camera-frame x y z axes: R = exp([δ]×) R̂), propagated to first order with a numerical
/// Jacobian from the pixel, plane, offset and gravity uncertainties (DESIGN §3.9).
/// std::nullopt when the ray misses the plane or the frame is degenerate.
std::optional<PoseWithCovariance> ComputeTaskFrame(const PinholeCamera& camera, const TaskFrameInputs& in);

}  // namespace ajar::features
