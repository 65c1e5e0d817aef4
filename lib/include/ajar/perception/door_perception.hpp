// One call from a frame to task frames (issue 32): DoorPerception holds a rig, the models and the
// state of a sequence, and turns each frame — a colour image with any of a right image, a
// registered depth image, a laser scan, a gravity direction and a time — into the `ajar/1` result
// the `ajar` tool writes for it:
//   mono / RGB-D / laser frames: detector + context (Klingbeil §III-A) → handle boxes → key
//     features p1, p2, v1, turn and the handle task frame with covariance (DESIGN §3.3–3.5, §3.9:
//     masked RANSAC door plane, KMR iiwa §II-D; or the laser's door line, Klingbeil Eq. 1);
//   stereo frames: the power-image handle tracker, started from the detector's best handle box,
//     the door axis and N_p (ARMAR §III-B, Eq. 4) and the ARMAR task frame; optionally fused with a
//     recorded hand trajectory (ARMAR §III-A, fusion::VisionHandFuser).
// Frames: the left (colour) camera's optical frame; metres, radians, pixels.
//
//   const ajar::Rig rig = ajar::LoadRig("rig.yaml");
//   ajar::DoorPerception perception(rig);                    // models: ModelSearchPath()
//   for (const ajar::InputItem& item : ajar::CollectInputs({"frames"}))
//     std::cout << ajar::ToJson(perception.Process(ajar::LoadPerceptionFrame(item)).frame) << "\n";
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ajar/context/clustering.hpp"
#include "ajar/core/inputs.hpp"
#include "ajar/core/laser.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/detect/detector.hpp"
#include "ajar/features/pipeline.hpp"
#include "ajar/fusion/fusion.hpp"
#include "ajar/stereo/pipeline.hpp"

namespace ajar {

/// One frame's data for DoorPerception::Process. Only `left_bgr` is required.
struct PerceptionFrame {
  std::string image;                   ///< written to the result's "image" (e.g. the left file's path)
  cv::Mat left_bgr;                    ///< colour image of rig.left (its size), CV_8UC3
  cv::Mat right_bgr;                   ///< right image of a stereo pair (rig.right's size); empty = not stereo
  cv::Mat depth_m;                     ///< CV_32F metres registered to rig.left, NaN = invalid; empty = none
  std::optional<LaserScan> scan;       ///< 2D scan in the laser frame (needs rig.laser_from_camera)
  /// Unit gravity in the left camera frame for this frame (an IMU); empty = the rig's.
  std::optional<Eigen::Vector3d> gravity_in_camera;
  /// The frame's time on the hand trajectory's clock, seconds; empty = time_offset_s + k /
  /// frame_rate_hz, k = the number of frames processed before.
  std::optional<double> t_s;
  /// Handle boxes given instead of detecting (e.g. truth boxes); empty = the detector's.
  std::optional<std::vector<features::HandleInput>> handles;
  std::vector<Detection> fronts;       ///< door / cabinet_door / refrigerator_door boxes given with `handles`
  /// Problems met loading the frame that did not stop it (LoadPerceptionFrame: a sibling file that
  /// could not be read while the other sensor carries on); copied to the result's "warnings".
  std::vector<std::string> warnings;
};

/// Which path a frame takes.
enum class PerceptionMode {
  kAuto,      ///< stereo when the frame has a right image, else features
  kFeatures,  ///< boxes → key features from depth / laser (a right image is ignored)
  kStereo,    ///< the tracker and door axis on stereo pairs (a frame without a right image fails)
};

/// How the stereo tracker starts.
enum class TrackerStart {
  kAuto,    ///< kDetect when a detector model is found, else kBlob
  kDetect,  ///< the detector's best handle box (score ≥ tracker_start_score), tried on every frame until found
  kBlob,    ///< the tracker's whole-image search (the largest plausible bright blob)
  kBox,     ///< DoorPerceptionOptions::tracker_box
};

/// A recorded hand trajectory to fuse with the stereo task frame (ARMAR §III-A).
struct HandFusionSetup {
  std::vector<fusion::TimedPosition> trajectory;  ///< left camera frame, time order (fusion::LoadTrajectoryCsv)
  fusion::VisionHandFusionOptions options;
};

/// Options of DoorPerception. Every model path left empty is resolved in ModelSearchPath(model_dir).
struct DoorPerceptionOptions {
  std::filesystem::path model_dir;      ///< empty = ModelSearchPath() ($AJAR_MODEL_DIR, installed, source tree)
  PerceptionMode mode = PerceptionMode::kAuto;
  /// false: no detector is loaded and every frame brings its boxes (PerceptionFrame::handles).
  bool load_detector = true;
  /// A profile of detector_profiles.json beside the detector model (fast, default, accurate;
  /// LoadDetectorProfiles), applied to `detector` with ApplyProfile (the profile's fields replace
  /// those in `detector`); empty = `detector` as given. To override a profile's field, apply the
  /// profile yourself and pass the result here with no profile name.
  std::string detector_profile;
  /// The detector's options; model_path empty = the profile's model, else handle_detector.onnx.
  DetectorOptions detector;
  /// The context steps on the detector's handle boxes (Klingbeil §III-A). Default: the prior alone.
  context::ContextOptions context = DefaultContext();
  std::filesystem::path prior_path;     ///< location prior; empty = handle_prior.json (none found: no prior)
  std::filesystem::path keypoints_path; ///< keypoint model; empty = keypoints.json (none found: the paper's constants)
  features::FeatureOptions features;
  stereo::StereoPipelineOptions stereo;
  TrackerStart tracker_start = TrackerStart::kAuto;
  std::optional<Box2d> tracker_box;     ///< the start box for TrackerStart::kBox, left-image pixels
  double tracker_start_score = 0.25;    ///< lowest detector score that starts the tracker
  /// Decide the tracker's handle kind (lever / knob) from the start box's blob
  /// (stereo::HandleKindFromBox) when it starts; false = stereo.tracker as given.
  bool auto_handle_kind = true;
  std::optional<HandFusionSetup> hand;  ///< fuse a hand trajectory on stereo frames
  double frame_rate_hz = 15.0;          ///< PerceptionFrame::t_s default: time_offset_s + k / frame_rate_hz
  double time_offset_s = 0.0;
  /// frame_id of every pose written (the task frames; ROS header.frame_id); empty = the left
  /// camera's camera_name (rig.left.name), "camera" when the calibration has none.
  std::string frame_id;
  bool draw = false;                    ///< also make PerceptionResult::picture

  /// The ContextOptions default here: the height / location prior only (k-means and the band
  /// lost target handles on rendered and DoorDetect images; eval/report.md).
  static context::ContextOptions DefaultContext();
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// What Process made of one frame.
struct PerceptionResult {
  /// The `ajar/1` line (ToJson(frame)); "image" = PerceptionFrame::image, "t_s" = the frame's time
  /// (PerceptionFrame::t_s, else time_offset_s + k / frame_rate_hz), poses in options' frame_id.
  FrameResult frame;
  cv::Mat picture;                 ///< with DoorPerceptionOptions::draw: boxes, keypoints, tracker, task-frame axes
  std::vector<std::string> notes;  ///< events worth a log line (the tracker started, the handle kind chosen)
};

/// Counts over the stereo frames processed so far (the `ajar track` summary line).
struct StereoSummary {
  int frames = 0, measured = 0, predicted = 0, lost = 0;
  int longest_unmeasured_run = 0;   ///< frames
  int fused = 0;                    ///< frames with a fused task frame (hand fusion)
  int offset_frames = 0;            ///< fused frames whose vision origin was moved by a significant offset
  Eigen::Vector3d last_offset_m = Eigen::Vector3d::Zero();
};

/// The whole perception chain behind one call. State lasts between frames (the tracker, the door
/// axis, the fuser, the detector's network), so it is a class (STYLE habit 4).
/// Thread safety: not thread-safe; use one DoorPerception per thread or per sequence.
class DoorPerception {
 public:
  /// Validates the options and the rig, resolves and loads the models the mode can need: the
  /// detector (unless load_detector is false, or mode is kStereo with tracker_start kBlob or kBox),
  /// and for the features path the keypoint model and, with a detector, the location prior. Throws std::invalid_argument for bad
  /// options or a stereo mode without a right camera, std::runtime_error naming the file for a
  /// missing or corrupt model. A missing keypoint model or prior is not an error: notes() says so.
  explicit DoorPerception(Rig rig, DoorPerceptionOptions options = {});
  ~DoorPerception();
  DoorPerception(DoorPerception&&) noexcept;
  DoorPerception& operator=(DoorPerception&&) noexcept;
  DoorPerception(const DoorPerception&) = delete;
  DoorPerception& operator=(const DoorPerception&) = delete;

  /// Processes one frame. Throws std::invalid_argument for a frame that cannot be processed (no
  /// left image, sizes that contradict the rig, kStereo without a right image, no boxes and no
  /// detector) and lets the stages' std::runtime_error through. A frame that fails its checks
  /// leaves the tracker as it was (only the frame count for the default t_s advances), so a batch
  /// can go on with the next.
  PerceptionResult Process(const PerceptionFrame& frame);

  const Rig& rig() const;
  const DoorPerceptionOptions& options() const;
  /// What was loaded from where (detector, profile, keypoint model, prior), one line each.
  const std::vector<std::string>& notes() const;
  /// The detector in use; nullptr when none was loaded.
  const Detector* detector() const;
  StereoSummary stereo_summary() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Which files LoadPerceptionFrame reads beside the image.
struct PerceptionFrameLoad {
  bool right = true;   ///< <stem>_right.*
  bool depth = true;   ///< <stem>_depth.*
  bool scan = true;    ///< <stem>_scan.* (or .csv)
  /// <stem>_gravity.json (LoadGravityJson) into PerceptionFrame::gravity_in_camera: this frame's
  /// vertical instead of the rig's (a pitched or hand-held camera). A bad file is an error.
  bool gravity = true;
  /// With both depth and scan wanted, a sibling that cannot be read becomes a warning on the
  /// frame and the other carries on (both unreadable: an error); false = any unreadable one is an error.
  bool tolerate_one_sensor = true;
  /// The depth image must be registered to the colour image: a different size is an error.
  bool require_registered_depth = true;
};

/// Reads an input (CollectInputs) into a PerceptionFrame: the image (LoadImageBgr) and the siblings
/// asked for. Throws std::runtime_error naming the file and the problem (an InputItem with an error
/// throws that error).
/// Thread safety: reentrant.
PerceptionFrame LoadPerceptionFrame(const InputItem& item, const PerceptionFrameLoad& load = {});

/// Draws the features of a frame on a copy of the colour image (`ajar features --draw`): front
/// boxes grey, handle boxes yellow (measured) or red (not measured), p1 (red ring) and p2 (blue
/// ring) sized to the image, the task frame's axes (x red, y green, z blue; 8 cm, longer when 8 cm
/// would be shorter than OverlayStyle::min_axis_px, the length in the legend), a label
/// "kind turn source" (or the reason it was not measured) per handle placed without overlap, a
/// legend, `caption` at the top (e.g. the file), and "no handle" when there is none.
cv::Mat DrawFeatures(const cv::Mat& bgr, const PinholeCamera& camera, const std::vector<ObjectResult>& objects,
                     const std::vector<Detection>& fronts, const std::string& caption = "");

/// "auto" | "features" | "stereo".
PerceptionMode ParsePerceptionMode(const std::string& name);
/// "auto" | "detect" | "blob" (kBox is given by a box).
TrackerStart ParseTrackerStart(const std::string& name);

}  // namespace ajar
