#include "ajar/io/video.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>

#include "ajar/core/image_io.hpp"

namespace ajar {

bool IsVideoFile(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::array<const char*, 10> kExts = {".mp4", ".m4v", ".avi", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".wmv", ".ogv"};
  return std::find(kExts.begin(), kExts.end(), ext) != kExts.end();
}

struct VideoReader::Impl {
  cv::VideoCapture cap;
  std::string name;
  bool camera = false;
  int next_index = 0;
  double last_t_s = -1;
  std::chrono::steady_clock::time_point opened = std::chrono::steady_clock::now();
};

VideoReader::VideoReader(const std::filesystem::path& path) : impl_(std::make_unique<Impl>()) {
  impl_->name = path.string();
  RequireReadableFile(path);  // "FILE: no such file" / "not a regular file" / "permission denied"
  // The file backends only, in this order: CAP_ANY also probes image-sequence patterns (an error
  // printed for every file) and the OpenNI / Intel MFX backends (libusb device lists that leak).
  std::string why;
  for (const int api : {cv::CAP_FFMPEG, cv::CAP_GSTREAMER, cv::CAP_OPENCV_MJPEG}) {
    try {
      if (impl_->cap.open(path.string(), api) && impl_->cap.isOpened()) break;
    } catch (const cv::Exception& e) {
      why = " (" + e.msg + ")";
    }
  }
  if (!impl_->cap.isOpened())
    throw std::runtime_error(impl_->name + ": cannot open video (neither FFmpeg, GStreamer nor OpenCV's MJPEG reader decodes it: "
                             "corrupt, or not a video)" + why);
  const double w = impl_->cap.get(cv::CAP_PROP_FRAME_WIDTH), h = impl_->cap.get(cv::CAP_PROP_FRAME_HEIGHT);
  if (w * h > static_cast<double>(DefaultMaxImagePixels()))
    throw std::runtime_error(impl_->name + ": video frames of " + std::to_string(static_cast<long long>(w)) + "x" +
                             std::to_string(static_cast<long long>(h)) + " px are above the limit of " +
                             std::to_string(DefaultMaxImagePixels()) + " pixels");
}

VideoReader::VideoReader(int camera_index) : impl_(std::make_unique<Impl>()) {
  impl_->name = "camera " + std::to_string(camera_index);
  impl_->camera = true;
  if (camera_index < 0) throw std::invalid_argument(impl_->name + ": the index must be >= 0");
  std::string why;
  for (const int api : {cv::CAP_V4L2, cv::CAP_GSTREAMER}) {
    try {
      if (impl_->cap.open(camera_index, api) && impl_->cap.isOpened()) break;
    } catch (const cv::Exception& e) {
      why = " (" + e.msg + ")";
    }
  }
  if (!impl_->cap.isOpened())
    throw std::runtime_error(impl_->name + ": cannot open (no /dev/video" + std::to_string(camera_index) + ", or it is busy)" + why);
  impl_->opened = std::chrono::steady_clock::now();
}

VideoReader::~VideoReader() = default;
VideoReader::VideoReader(VideoReader&&) noexcept = default;
VideoReader& VideoReader::operator=(VideoReader&&) noexcept = default;

std::optional<VideoFrame> VideoReader::Next() {
  Impl& m = *impl_;
  cv::Mat frame;
  try {
    if (!m.cap.read(frame) || frame.empty()) return std::nullopt;
  } catch (const cv::Exception& e) {
    throw std::runtime_error(m.name + ": frame " + std::to_string(m.next_index) + ": cannot decode (" + e.msg + ")");
  }
  VideoFrame f;
  f.index = m.next_index++;
  if (frame.type() == CV_8UC1) cv::cvtColor(frame, f.bgr, cv::COLOR_GRAY2BGR);
  else if (frame.type() == CV_8UC4) cv::cvtColor(frame, f.bgr, cv::COLOR_BGRA2BGR);
  else if (frame.type() == CV_8UC3) f.bgr = frame;
  else throw std::runtime_error(m.name + ": frame " + std::to_string(f.index) + ": unsupported pixel type " + std::to_string(frame.type()));
  if (m.camera) {
    f.t_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - m.opened).count();
  } else {
    // The container's presentation time of this frame; some backends report 0 or go backwards:
    // then index / fps (and never a time before the previous frame's).
    const double pos_s = m.cap.get(cv::CAP_PROP_POS_MSEC) / 1000.0;
    const double fps = m.cap.get(cv::CAP_PROP_FPS);
    const double by_index = fps > 0 ? f.index / fps : static_cast<double>(f.index);
    f.t_s = (pos_s > m.last_t_s && std::isfinite(pos_s) && (f.index == 0 || pos_s > 0)) ? pos_s : by_index;
    if (f.t_s <= m.last_t_s) f.t_s = by_index > m.last_t_s ? by_index : m.last_t_s + 1e-6;
  }
  m.last_t_s = f.t_s;
  return f;
}

double VideoReader::fps() const {
  const double v = impl_->cap.get(cv::CAP_PROP_FPS);
  return v > 0 && std::isfinite(v) ? v : 0.0;
}

int VideoReader::frame_count() const {
  if (impl_->camera) return -1;
  const double v = impl_->cap.get(cv::CAP_PROP_FRAME_COUNT);
  return v > 0 && v < 1e9 ? static_cast<int>(v) : -1;
}

const std::string& VideoReader::name() const { return impl_->name; }

}  // namespace ajar
