// The batch loop every image subcommand shares: inputs -> per-item function -> ajar/1 lines,
// progress on stderr, failures recorded as "error" lines, summary and exit code at the end.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "ajar/core/inputs.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/io/video.hpp"
#include "ajar/perception/door_perception.hpp"
#include "commands.hpp"

namespace ajar::cli {

/// Common input options of batch subcommands.
struct BatchArgs {
  std::vector<std::string> inputs;  ///< files and folders
  bool recursive = false;
  std::string out = "-";  ///< JSONL file, "-" = stdout
  bool jsonl = true;      ///< false: no JSON Lines are written (--format yolo / coco: `sink` writes)
  /// Called with every input that did not fail and its line, after `process`.
  std::function<void(const InputItem&, const FrameResult&)> sink;
  /// Frames of a video input (ajar::IsVideoFile) or of --camera: `frames[0]` is the video's frame,
  /// `frames[1]` the same frame of its `<stem>_right<ext>` companion when `video_stereo`. Each frame
  /// is one line (image = the video, frame = its index, t_s = its time). Unset: a video input is an
  /// error line.
  std::function<FrameResult(const InputItem& video, const std::vector<cv::Mat>& frames, const VideoFrame& frame)> video_process;
  bool video_stereo = false;
  std::optional<int> camera;  ///< --camera N: frames from /dev/videoN (after the INPUTs)
  int max_frames = 0;         ///< per video / camera / bag: stop after this many frames; 0 = all (a camera: until it stops)
  /// --topics: which topics of a ROS 1 bag input (`<name>.bag`) carry what (ajar_ros::BagTopics::Parse).
  std::string topics;
  /// Frames of a bag input: `frame` holds the image and what the topics give (right image, depth,
  /// scan; t_s = the image's header stamp), `index` the image message's index. Each frame is one line
  /// (image = the bag, frame = index, t_s). Unset: a bag input is an error line.
  std::function<FrameResult(const InputItem& bag, PerceptionFrame& frame, int index)> bag_process;
};

/// Registers --topics (a bag input's topics).
void AddBagOptions(CLI::App& sub, BatchArgs& args);

/// True for a path ending in ".bag" (a ROS 1 bag input).
bool IsBagFile(const std::filesystem::path& path);

/// Whether this ajar reads ROS 1 bags (built with the ROS adapter, cmake/ajarRos.cmake).
bool HaveRos();

/// The rig from the camera_info topics (--topics camera_info=..., right_camera_info=...) of the
/// first bag among args.inputs, over `base`. Throws std::runtime_error naming the bag when there
/// is none, no camera_info topic, or no ROS support.
Rig RigFromBag(const BatchArgs& args, const Rig& base = {});

/// Registers --camera and --max-frames (detect).
void AddVideoOptions(CLI::App& sub, BatchArgs& args);

/// Where an input's own output file goes under `dir`: its path relative to the input folder it was
/// found in (the file's name when it was given as a file), its extension replaced by `suffix`
/// (".txt", "_000012.txt" for a video's frame) — so outputs mirror
/// the input tree (`-r`) and never clash. Throws std::runtime_error when two inputs map to the same
/// file (`taken` holds the paths handed out so far).
std::filesystem::path MirroredPath(const BatchArgs& args, const InputItem& item, const std::filesystem::path& dir,
                                   const std::string& suffix, std::set<std::filesystem::path>& taken);

/// LoadRig, with its warnings (an implausible stereo baseline) printed to stderr unless --quiet.
Rig LoadRigWarning(const std::filesystem::path& path, const GlobalFlags& flags);

/// Registers INPUT..., --recursive and --out on a subcommand.
void AddBatchOptions(CLI::App& sub, BatchArgs& args);

/// Creates the --draw folder `dir` and checks that a file can be written in it, so that an
/// unwritable folder stops the command before any work instead of losing every picture. Throws
/// std::runtime_error naming the folder.
void PrepareDrawDir(const std::filesystem::path& dir);

/// Writes one picture; when that fails, a warning on `r` ("warnings" on its line) and the batch's
/// exit code becomes 1 (RunBatch). Returns whether it was written.
bool WritePicture(const std::filesystem::path& path, const cv::Mat& picture, FrameResult& r);

/// Runs `process` on every input; a thrown exception becomes that input's "error" line and the
/// batch goes on. Returns the exit code (0, or 1 when any input failed or a picture could not be
/// written). Refuses (std::runtime_error, before opening it) an --out file that is one of the inputs
/// or their companions: opening it for writing would truncate that input. `what` names the items
/// in progress output ("images").
int RunBatch(const BatchArgs& args, const GlobalFlags& flags, const std::string& what,
             const std::function<FrameResult(const InputItem&)>& process);

}  // namespace ajar::cli
