// Sensor rig: left (or mono) camera, optional right camera, laser and gravity.
#pragma once

#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "ajar/core/camera.hpp"

namespace ajar {

/// Plausibility limits of a rig (Rig::Validate): a stereo baseline in [kMinBaselineM, kMaxBaselineM]
/// (stereo heads are centimetres to a metre apart; 10 m is a unit mistake), a laser within
/// kMaxSensorOffsetM of the camera, a camera height in (0, kMaxCameraHeightM].
inline constexpr double kMinBaselineM = 1e-6;
inline constexpr double kMaxBaselineM = 10.0;
inline constexpr double kMaxSensorOffsetM = 100.0;
inline constexpr double kMaxCameraHeightM = 100.0;

/// The sensors of one robot head, all expressed relative to the left (reference) camera.
/// Depth images are assumed registered to the left camera (same intrinsics and pixel grid).
struct Rig {
  PinholeCamera left;                         ///< mono / left / RGB-D colour camera (reference frame "camera")
  std::optional<PinholeCamera> right;         ///< right camera of a stereo pair
  /// Maps left-camera coordinates to right-camera coordinates (p_in_right = right_from_left * p_in_left).
  std::optional<Eigen::Isometry3d> right_from_left;
  /// Maps left-camera coordinates to the laser frame (REP-103 body axes: x forward, y left, z up;
  /// the scan lies in the laser's x–y plane, angles counter-clockwise from x).
  std::optional<Eigen::Isometry3d> laser_from_camera;
  /// Height of the left camera's optical centre above the floor, metres (enables the metric height prior).
  std::optional<double> camera_height_m;
  /// Unit gravity direction in the left camera frame (DESIGN §2 default (0,1,0): camera level).
  Eigen::Vector3d gravity_in_camera = Eigen::Vector3d(0.0, 1.0, 0.0);

  /// Stereo baseline |t| of right_from_left, metres; 0 when there is no right camera.
  double BaselineM() const;
  /// Throws std::invalid_argument naming the bad field (the cameras' limits, PinholeCamera::Validate,
  /// and the rig's above).
  void Validate() const;
};

/// Reads a frame's gravity companion (`<stem>_gravity.json`, issue 34: a pitched or rolled camera's
/// vertical from its IMU or pose): `{"gravity_in_camera": [x, y, z]}`, the direction gravity pulls
/// in the camera's optical frame (x right, y down, z forward; a level camera has [0, 1, 0]; an
/// accelerometer at rest reads the opposite direction). Any length (m/s² or unit) is normalised.
/// Throws std::runtime_error "FILE: problem" for a missing or malformed file, a key other than
/// gravity_in_camera (and "t_s", "source" which are ignored), three values that are not finite
/// numbers, or a vector shorter than 1e-6.
Eigen::Vector3d LoadGravityJson(const std::filesystem::path& path);

/// Reads a ROS `camera_info` YAML file (image_width, image_height, camera_name, camera_matrix,
/// distortion_model, distortion_coefficients, rectification_matrix, projection_matrix).
/// Throws std::runtime_error "FILE: field 'X': problem" on missing keys, wrong matrix sizes,
/// non-numeric values or empty files.
PinholeCamera LoadCameraInfo(const std::filesystem::path& path);

/// Reads a rig file (format in README.md "Rig file"): blocks `left` (or `camera`) and optional
/// `right`, each with exactly the ROS camera_info keys, plus optional `right_from_left` and
/// `laser_from_camera` (4×4 {rows, cols, data} matrices), `camera_height_m`, `gravity_in_camera`.
/// Also accepts an OpenCV FileStorage stereo file (M1 D1 M2 D2 R T, or stereo_calib's
/// intrinsics.yml with its extrinsics.yml beside it: LoadOpenCvStereo) or a bare camera_info file.
/// Throws std::runtime_error naming the file and field. `warnings` (when given) receives what is
/// legal but suspicious (an implausible stereo baseline).
Rig LoadRig(const std::filesystem::path& path, std::vector<std::string>* warnings = nullptr);

/// How LoadOpenCvStereo reads OpenCV calibration files.
struct OpenCvStereoOptions {
  /// Image size (width, height) in pixels when the files hold no image_width / image_height
  /// (OpenCV's samples/cpp/stereo_calib writes none); empty = such files are an error.
  std::optional<std::pair<int, int>> image_size;
  /// The file with R and T (stereo_calib's extrinsics.yml) when `path` holds only M1 D1 M2 D2;
  /// empty = `extrinsics.<ext>` beside a file named `intrinsics.<ext>`.
  std::filesystem::path extrinsics;
  /// A baseline |T| outside [min, max] metres is legal but gets a warning: a T in chessboard
  /// squares or millimetres (cv::stereoCalibrate keeps the unit of the board's square size).
  double min_plausible_baseline_m = 0.01;
  double max_plausible_baseline_m = 1.0;
};

/// Reads an OpenCV FileStorage stereo calibration: `M1 D1 M2 D2 R T` in one file (optional
/// `R1 R2 P1 P2 Q`), or stereo_calib's `intrinsics.yml` (M1 D1 M2 D2) + `extrinsics.yml` (R T ...),
/// and `image_width` / `image_height` from either file or options.image_size (neither: an error,
/// never a guessed 640×480). R, T map left to right coordinates (as cv::stereoCalibrate), T in
/// metres expected. Throws std::runtime_error naming the file and field; `warnings` (when given)
/// receives an implausible baseline.
Rig LoadOpenCvStereo(const std::filesystem::path& path, const OpenCvStereoOptions& options = {},
                     std::vector<std::string>* warnings = nullptr);

/// Writes a rig file readable by LoadRig(). Throws std::runtime_error when the file cannot be written.
void SaveRig(const Rig& rig, const std::filesystem::path& path);

}  // namespace ajar
