// ROS 1 bags as ajar input and output (issue 35): BagReader turns the messages of a bag into
// ajar::PerceptionFrame's (colour / left image, depth or right image, laser scan, camera_info),
// matched by header stamp, for `ajar detect|features|track --topics ... FILE.bag`; BagWriter makes a
// bag from frames (`ajar bag write`, the ROS node's tests). Free of ROS headers (pimpl), so the
// command-line tool includes it without the ROS include tree.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/rig.hpp"
#include "ajar/perception/door_perception.hpp"

namespace ajar_ros {

/// Which topic carries what. Every name is a full topic name ("/camera/color/image_raw").
struct BagTopics {
  std::string image;              ///< colour (RGB-D, mono) or left (stereo) image: sensor_msgs/Image; required
  std::string depth;              ///< registered depth: sensor_msgs/Image 16UC1 mm or 32FC1 m; empty = none
  std::string right;              ///< right image of a stereo pair: sensor_msgs/Image; empty = none
  std::string camera_info;        ///< sensor_msgs/CameraInfo of `image`; empty = none (the rig comes from a file)
  std::string right_camera_info;  ///< sensor_msgs/CameraInfo of `right`; empty = none
  std::string scan;               ///< sensor_msgs/LaserScan; empty = none

  /// Parses "image=/a,depth=/b,camera_info=/c" (keys image, depth, right, camera_info,
  /// right_camera_info, scan; whitespace ignored). Throws std::invalid_argument naming an unknown
  /// key, a repeated key, an entry without '=', a name that does not start with '/', or no image.
  static BagTopics Parse(const std::string& spec);
  /// The defaults BagWriter uses: /camera/image_raw, /camera/camera_info, /camera/depth/image_raw,
  /// /camera/right/image_raw, /camera/right/camera_info, /scan.
  static BagTopics Defaults();
  /// Back to the "key=/name,..." form (set keys only).
  std::string ToString() const;
};

/// How BagReader matches the other topics to each image.
struct BagReaderOptions {
  /// A depth, right image or scan message belongs to an image when their header stamps differ by at
  /// most this, seconds (the nearest one; 0 = identical stamps only). Default 10 ms: RGB-D drivers
  /// stamp registered depth with the colour frame's stamp or within a few ms; at 30 Hz the next
  /// frame is 33 ms away.
  double sync_tolerance_s = 0.010;
  /// A scan is matched within this, seconds (lasers run at their own 10–40 Hz clock).
  double scan_tolerance_s = 0.05;
};

/// One image of a bag with what belongs to it.
struct BagFrame {
  int index = 0;                      ///< 0, 1, 2, ... over the image topic's messages in header-stamp order (ties: record order)
  double t_s = 0;                     ///< the image's header stamp, seconds
  std::string frame_id;               ///< the image's header.frame_id
  ajar::PerceptionFrame frame;        ///< left_bgr, right_bgr / depth_m / scan as the topics give; t_s set
  std::optional<ajar::PinholeCamera> camera;        ///< the latest camera_info at or before the image (else the first)
  std::optional<ajar::PinholeCamera> right_camera;  ///< the same for right_camera_info
  std::optional<std::string> error;   ///< why this frame cannot be used (a message that does not decode,
                                      ///< no depth / right message within the tolerance); the others go on
};

/// Reads the frames of a ROS 1 bag in stamp order.
/// Thread safety: not thread-safe; one reader per thread.
class BagReader {
 public:
  /// Opens the bag and indexes the topics. Throws std::runtime_error "FILE: problem" for a file that
  /// is not a readable bag, a topic in `topics` that the bag does not have (the message lists the
  /// bag's image, camera_info and scan topics), or a topic of the wrong message type.
  BagReader(const std::filesystem::path& path, BagTopics topics, BagReaderOptions options = {});
  ~BagReader();
  BagReader(BagReader&&) noexcept;
  BagReader& operator=(BagReader&&) noexcept;

  /// The next frame, std::nullopt at the end. A frame that cannot be used has `error` set.
  std::optional<BagFrame> Next();
  /// Number of image messages (frames) in the bag.
  int frame_count() const;
  /// The rig from the bag's first camera_info (and right_camera_info) message: ajar_ros::RigFromInfo
  /// over `base` (gravity, camera height, laser extrinsics). Throws std::runtime_error when the bag
  /// has no camera_info topic or message.
  ajar::Rig RigFromCameraInfo(const ajar::Rig& base = {}) const;
  const std::filesystem::path& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// BagReader::RigFromCameraInfo without indexing the bag's image topics: opens `path` and reads only
/// the first camera_info (and right_camera_info) message. Throws std::runtime_error naming the file
/// for a bag that cannot be read, a missing topic or message, or a topic of another type.
ajar::Rig ReadBagRig(const std::filesystem::path& path, const BagTopics& topics, const ajar::Rig& base = {});

/// Writes frames to a new ROS 1 bag (uncompressed): per frame the image (bgr8), and as the frame
/// has them the depth (16UC1 mm), right image, laser scan, and the camera_info of each camera, all
/// with the same header stamp t_s and header.frame_id = the rig cameras' names (the scan's: "laser").
/// Thread safety: not thread-safe.
class BagWriter {
 public:
  /// Creates (truncates) the bag. Throws std::runtime_error naming the file when it cannot.
  BagWriter(const std::filesystem::path& path, ajar::Rig rig, BagTopics topics = BagTopics::Defaults());
  ~BagWriter();
  BagWriter(BagWriter&&) noexcept;
  BagWriter& operator=(BagWriter&&) noexcept;
  /// Writes one frame at `t_s` (> 0; ROS time cannot be 0 in a bag). Throws std::invalid_argument
  /// for a frame whose images do not match the rig's sizes, or a time not after the last one.
  void Write(const ajar::PerceptionFrame& frame, double t_s);
  /// Closes the file (also done by the destructor); returns the number of messages written.
  int Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ajar_ros
