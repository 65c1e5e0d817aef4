// The `ajar/1` output schema (DESIGN §5): value types, JSON conversion, JSON Lines files.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace ajar {

inline constexpr const char* kSchema = "ajar/1";

/// Axis-aligned image box: top-left corner and size, pixels of the original image.
struct Box2d {
  double x = 0.0, y = 0.0, w = 0.0, h = 0.0;
  double Area() const { return w > 0 && h > 0 ? w * h : 0.0; }
  Eigen::Vector2d Centre() const { return {x + 0.5 * w, y + 0.5 * h}; }
};
/// Intersection over union of two boxes (0 when either is empty).
double IoU(const Box2d& a, const Box2d& b);

/// A 6-DoF pose with covariance, as geometry_msgs/PoseWithCovarianceStamped.
struct PoseWithCovariance {
  std::string frame_id = "camera";
  Eigen::Vector3d position = Eigen::Vector3d::Zero();                  ///< metres, in frame_id
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();     ///< frame_id_from_object rotation
  /// Row-major 6×6 over (x y z roll pitch yaw); std::nullopt = unknown (written as null).
  std::optional<Eigen::Matrix<double, 6, 6>> covariance;
  /// The pose as an isometry frame_id_from_object.
  Eigen::Isometry3d Isometry() const;
  /// Builds from an isometry.
  static PoseWithCovariance FromIsometry(const Eigen::Isometry3d& frame_from_object, std::string frame_id = "camera");
};

/// One detector box after NMS (DESIGN §5 `detections`).
struct Detection {
  std::string class_name;
  double score = 0.0;
  Box2d box;
};

/// One object of `objects` (DESIGN §5). Fields a stage did not compute stay std::nullopt and are
/// left out of the JSON; `extra` carries any additional fields verbatim (e.g. truth-only keys).
struct ObjectResult {
  std::string class_name = "handle";
  std::optional<double> score;
  std::optional<Box2d> box;
  std::optional<Eigen::Vector2d> p1_img, p2_img, ip_img;
  std::optional<std::string> turn;  ///< "clockwise" | "anticlockwise"; written null when set to ""
  std::optional<Eigen::Vector3d> p1, p2, v1, ip, mp, handle_axis;
  std::optional<std::string> source;  ///< depth | laser | stereo | tracker | fused
  std::optional<std::string> status;  ///< measured | predicted | lost
  std::optional<std::string> reason;  ///< why a status is not "measured" (diagnostic)
  std::optional<PoseWithCovariance> task_frame;
  // Synthetic-truth fields (DESIGN §5).
  std::optional<std::array<Eigen::Vector3d, 2>> ends;
  std::optional<std::string> type;  ///< lever | knob | bar
  std::optional<double> visible;    ///< visible fraction 0..1
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
};

/// The door (DESIGN §5 `door`).
struct DoorResult {
  std::optional<Eigen::Vector3d> hinge_point, hinge_direction, normal_at_handle;
  std::optional<Eigen::Vector4d> plane;  ///< a b c d with a x + b y + c z + d = 0, unit normal toward the camera
  std::optional<double> angle_rad;
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
};

/// One line of an `ajar/1` file: the results for one input image or frame.
struct FrameResult {
  std::string image;                     ///< path as given
  std::optional<int> frame;              ///< frame index (sequences, truth)
  std::optional<int> width, height;      ///< image size, pixels
  std::optional<std::string> error;      ///< why the input failed; null when it did not
  std::optional<std::vector<Detection>> detections;
  std::optional<std::vector<ObjectResult>> objects;
  std::optional<DoorResult> door;
  std::optional<Eigen::Isometry3d> camera_from_world;  ///< truth only
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
};

nlohmann::ordered_json ToJson(const Box2d& box);
nlohmann::ordered_json ToJson(const PoseWithCovariance& pose);
nlohmann::ordered_json ToJson(const Detection& det);
nlohmann::ordered_json ToJson(const ObjectResult& obj);
nlohmann::ordered_json ToJson(const DoorResult& door);
/// Full `ajar/1` object for one input (always has "schema", "image", "error").
nlohmann::ordered_json ToJson(const FrameResult& frame);

/// Parses one `ajar/1` object. Throws std::runtime_error naming the field on a wrong schema or type.
FrameResult FrameFromJson(const nlohmann::ordered_json& j);

/// Appends `ajar/1` lines to a file (or stdout for "-"), flushing after each line so a crashed
/// batch keeps what it wrote.
/// Thread safety: not thread-safe; one writer per file, written from one thread.
class JsonlWriter {
 public:
  /// Opens (truncates) the file; "-" writes to stdout. Throws std::runtime_error when it cannot.
  explicit JsonlWriter(const std::filesystem::path& path);
  /// Writes one line and flushes it (a killed run keeps every finished line). A string that is not
  /// valid UTF-8 (a file name in another encoding) keeps its bytes: each invalid byte b is written as
  /// the escape \udcXX (XX = b; Python: json.loads then os.fsencode gives the bytes back), which
  /// ReadJsonl() reads back to the same bytes. Throws std::runtime_error naming the file (or
  /// "stdout") when the write fails.
  void Write(const FrameResult& frame);
  /// Writes a raw JSON object as one line.
  void WriteJson(const nlohmann::ordered_json& j);

 private:
  std::ofstream file_;
  std::filesystem::path path_;
  bool to_stdout_ = false;
};

/// Reads every line of an `ajar/1` JSON Lines file (DESIGN §5). Throws std::runtime_error
/// "FILE: cannot open" when the file cannot be read. A malformed line throws
/// "FILE: line N: ..." unless `line_errors` is given: then that message is appended to it, the
/// line is left out and reading goes on with the next one (for batch readers that must not lose
/// the good lines of a file over one bad line).
std::vector<FrameResult> ReadJsonl(const std::filesystem::path& path, std::vector<std::string>* line_errors = nullptr);

}  // namespace ajar
