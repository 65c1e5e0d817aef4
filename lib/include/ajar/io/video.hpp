// Video files and cameras as frame sources (issue 35), OpenCV videoio behind a pimpl so that
// consumers of ajar::io do not include videoio: `ajar detect video.mp4`, `ajar detect --camera 0`,
// `ajar track left.mp4` (with left_right.mp4), and the library user's own loop.
//
//   ajar::VideoReader video("door.mp4");
//   while (auto f = video.Next()) perception.Process({.image = "door.mp4", .left_bgr = f->bgr, .t_s = f->t_s});
#pragma once

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

namespace ajar {

/// True when `path` ends in a video extension ajar reads: .mp4 .m4v .avi .mkv .mov .webm .mpg
/// .mpeg .wmv .ogv (case-insensitive).
bool IsVideoFile(const std::filesystem::path& path);

/// One decoded frame.
struct VideoFrame {
  cv::Mat bgr;      ///< CV_8UC3
  int index = 0;    ///< 0, 1, 2, ... in decoding order
  double t_s = 0;   ///< the frame's time: the container's timestamp (files), else index / fps; cameras: seconds since opening
};

/// Reads frames in order from a video file (cv::VideoCapture with FFmpeg, else GStreamer, else
/// OpenCV's own MJPEG reader) or a camera (V4L2, else GStreamer).
/// Thread safety: not thread-safe; one reader per thread.
class VideoReader {
 public:
  /// Opens a video file. Throws std::runtime_error "FILE: cannot open video (...)" for a missing
  /// file, one no backend decodes, or one whose frames are above DefaultMaxImagePixels().
  explicit VideoReader(const std::filesystem::path& path);
  /// Opens camera `index` (/dev/videoN). Throws std::runtime_error "camera N: cannot open".
  explicit VideoReader(int camera_index);
  ~VideoReader();
  VideoReader(VideoReader&&) noexcept;
  VideoReader& operator=(VideoReader&&) noexcept;

  /// The next frame; std::nullopt at the end of a file (or when a camera stops delivering).
  /// Grey and 4-channel frames are converted to BGR.
  std::optional<VideoFrame> Next();
  /// Frames per second the source declares; 0 when unknown.
  double fps() const;
  /// The number of frames a file declares (containers may be wrong); -1 when unknown (cameras).
  int frame_count() const;
  /// "FILE" or "camera N", for messages.
  const std::string& name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ajar
