// Pinhole camera with ROS plumb_bob / rational_polynomial distortion.
// Conventions (DESIGN §2): optical frame z forward, x right, y down; pixels are double with
// (0,0) the centre of the top-left pixel; units metres.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace ajar {

/// Lens distortion models, named as in ROS `sensor_msgs/CameraInfo`.
enum class DistortionModel {
  kNone,       ///< no distortion (coefficients ignored)
  kPlumbBob,   ///< Brown–Conrady: k1 k2 p1 p2 k3 (OpenCV's 5-coefficient model)
  kRational,   ///< "rational_polynomial": k1 k2 p1 p2 k3 k4 k5 k6 (OpenCV's 8-coefficient model)
};

/// Parses "plumb_bob" / "rational_polynomial" / "none" (also "" and "equidistant" is rejected).
/// Throws std::invalid_argument naming the unknown model.
DistortionModel ParseDistortionModel(const std::string& name);
/// ROS name of a model ("plumb_bob", "rational_polynomial", "none").
std::string DistortionModelName(DistortionModel model);

/// Plausibility limits every loaded camera is checked against (PinholeCamera::Validate): image sides
/// in 1..kMaxImageSidePx px, focal lengths in [kMinFocalPx, kMaxFocalPx] px, the principal point
/// within one image size of the image (cx in [-width, 2 width], cy likewise), distortion
/// coefficients of magnitude at most kMaxDistortionCoefficient.
inline constexpr int kMaxImageSidePx = 32768;
inline constexpr double kMinFocalPx = 1.0;
inline constexpr double kMaxFocalPx = 1e6;
inline constexpr double kMaxDistortionCoefficient = 1e4;

/// A calibrated pinhole camera. The same model as OpenCV's `projectPoints` with the 5- or
/// 8-coefficient distortion vector, so calibrations from `cv::calibrateCamera` and ROS
/// `camera_info` files apply unchanged.
struct PinholeCamera {
  int width = 640;    ///< image width, pixels
  int height = 480;   ///< image height, pixels
  double fx = 525.0;  ///< focal length x, pixels
  double fy = 525.0;  ///< focal length y, pixels
  double cx = 319.5;  ///< principal point x, pixels
  double cy = 239.5;  ///< principal point y, pixels
  DistortionModel model = DistortionModel::kNone;
  /// k1 k2 p1 p2 k3 (plumb_bob) or k1 k2 p1 p2 k3 k4 k5 k6 (rational); missing entries are 0.
  std::vector<double> distortion;
  std::string name = "camera";  ///< camera_name / frame id used in outputs

  /// Throws std::invalid_argument naming the bad field (a size, focal length, principal point or
  /// coefficient outside the limits above, NaN, too many coefficients for the model).
  void Validate() const;

  /// 3×3 intrinsic matrix K.
  Eigen::Matrix3d K() const;

  /// Applies the lens distortion to normalised image coordinates (x/z, y/z).
  Eigen::Vector2d Distort(const Eigen::Vector2d& xy_normalised) const;
  /// Inverts Distort() by fixed-point iteration (as cv::undistortPoints, 20 iterations + a
  /// final Newton check); returns normalised undistorted coordinates.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& xy_distorted_normalised) const;

  /// Projects a point in the camera optical frame to pixels. Returns std::nullopt for points
  /// at or behind the camera (z <= 1e-9 m). Does not check the image bounds (see InImage()).
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& p_in_cam) const;
  /// Projects many points (3×N, camera frame); columns of points behind the camera get NaN.
  Eigen::Matrix2Xd ProjectMany(const Eigen::Matrix3Xd& p_in_cam) const;

  /// Unit ray direction (camera frame) through a pixel, lens distortion removed.
  Eigen::Vector3d UnprojectToRay(const Eigen::Vector2d& pixel) const;
  /// Removes the distortion of a pixel, returning the pixel an ideal pinhole camera with the same
  /// K would have seen (cv::undistortPoints with P = K).
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;

  /// True when the pixel lies inside the image ([-0.5, width-0.5) × [-0.5, height-0.5)).
  bool InImage(const Eigen::Vector2d& pixel) const;
};

}  // namespace ajar
