#include "ajar/io/image_files.hpp"

#include "ajar/core/atomic_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "ajar/core/image_io.hpp"

namespace ajar {

namespace {

/// The file's bytes (decoded from memory so that the bytes checked are the bytes decoded).
std::vector<std::uint8_t> ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open for reading (" + std::strerror(errno) + ")");
  std::vector<std::uint8_t> buf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error(path.string() + ": read error");
  return buf;
}

}  // namespace

namespace {

// The bytes of an image file after the checks both readers share: the format's magic bytes (only
// the formats below are decoded) and the header's size against the pixel limit.
std::vector<std::uint8_t> CheckedImageBytes(const std::filesystem::path& path, long long max_pixels,
                                            std::initializer_list<const char*> formats, const char* what) {
  RequireReadableFile(path);
  if (max_pixels <= 0) max_pixels = DefaultMaxImagePixels();
  std::vector<std::uint8_t> bytes = ReadBytes(path);
  const std::string fmt = ImageFormatFromMagic(bytes);
  if (std::find_if(formats.begin(), formats.end(), [&](const char* f) { return fmt == f; }) == formats.end()) {
    std::string names;
    for (const char* f : formats) names += (names.empty() ? "" : ", ") + std::string(f);
    throw std::runtime_error(path.string() + ": cannot decode " + what + ": " +
                             (fmt.empty() ? std::string("not an image file") : "a " + fmt + " file") + " (expected " + names + ")");
  }
  // imdecode hands a file to the first decoder whose signature matches, and OpenCV's DICOM decoder
  // (GDCM; "DICM" at byte 128) comes before TIFF and EXR: on a corrupt file it aborts the process
  // (found by fuzz/fuzz_depth.cpp). No PNG, TIFF or EXR file carries that signature by design.
  if (bytes.size() >= 132 && std::equal(bytes.begin() + 128, bytes.begin() + 132, "DICM"))
    throw std::runtime_error(path.string() + ": cannot decode " + what + ": carries a DICOM signature (not decoded)");
  // Without OPENCV_IO_ENABLE_OPENEXR OpenCV does not decode EXR, and would try other decoders.
  if (fmt == "exr" && !std::getenv("OPENCV_IO_ENABLE_OPENEXR"))
    throw std::runtime_error(path.string() + ": cannot decode " + what + ": an EXR file; set OPENCV_IO_ENABLE_OPENEXR=1 " +
                             "(where OpenCV is built with OpenEXR) or give a 16-bit PNG / 32-bit float TIFF");
  // A 1 MB PNG may declare 20000 x 20000 pixels (1.2 GB decoded): refused from its header.
  if (const auto wh = ImageHeaderSize(bytes)) {
    if (wh->first < 1 || wh->second < 1)
      throw std::runtime_error(path.string() + ": image header declares " + std::to_string(wh->first) + "x" +
                               std::to_string(wh->second) + " pixels");
    if (wh->first > max_pixels / wh->second)  // w * h > max without overflowing (sides reach 2^32)
      throw std::runtime_error(path.string() + ": image of " + std::to_string(wh->first) + "x" + std::to_string(wh->second) +
                               " pixels is above the limit of " + std::to_string(max_pixels) +
                               " pixels (--max-image-pixels or AJAR_MAX_IMAGE_PIXELS raise it)");
  }
  return bytes;
}

}  // namespace

cv::Mat LoadImageBgr(const std::filesystem::path& path, long long max_pixels) {
  cv::Mat img;
  try {
    const std::vector<std::uint8_t> bytes =
        CheckedImageBytes(path, max_pixels, {"png", "jpeg", "bmp", "tiff", "pnm", "webp"}, "image");
    // libjpeg decodes a truncated file as far as it goes and fills the rest with grey, with only a
    // warning on stderr ("Premature end of JPEG file"): a detector then sees a half-grey image.
    if (!JpegIsComplete(bytes))
      throw std::runtime_error(path.string() + ": truncated JPEG (no end-of-image marker after the last scan)");
    img = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path.string() + ": cannot decode image: " + e.msg);
  }
  if (img.empty()) throw std::runtime_error(path.string() + ": cannot decode image (corrupt or unsupported format)");
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257.0);
  else if (img.depth() == CV_32F || img.depth() == CV_64F) img.convertTo(img, CV_8U, 255.0);
  else if (img.depth() != CV_8U) img.convertTo(img, CV_8U);
  if (img.channels() == 1) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  else if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  else if (img.channels() != 3)
    throw std::runtime_error(path.string() + ": unsupported channel count " + std::to_string(img.channels()));
  return img;
}

cv::Mat LoadDepthMetres(const std::filesystem::path& path, const DepthLimits& limits) {
  cv::Mat raw;
  try {
    const std::vector<std::uint8_t> bytes = CheckedImageBytes(path, 0, {"png", "tiff", "exr"}, "depth image");
    // Unchanged, not IMREAD_GRAYSCALE: a colour (e.g. 16-bit RGB) file given as depth is an error,
    // not silently averaged into "depth".
    raw = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path.string() + ": cannot decode depth image: " + e.msg);
  }
  if (raw.empty()) throw std::runtime_error(path.string() + ": cannot decode depth image (corrupt or unsupported format)");
  if (raw.channels() != 1)
    throw std::runtime_error(path.string() + ": depth must be a single-channel image, got " + std::to_string(raw.channels()) +
                             " channels (a colour image given as depth?)");
  if (raw.type() != CV_16UC1 && raw.type() != CV_32FC1)
    throw std::runtime_error(path.string() + ": depth must be 16-bit (mm) or 32-bit float (m), got " +
                             (raw.depth() == CV_8U ? std::string("8-bit") : "type " + std::to_string(raw.type())));
  return DepthToMetres(raw, limits);
}

cv::Mat DepthToMetres(const cv::Mat& raw, const DepthLimits& limits) {
  if (!(limits.min_m >= 0.0 && limits.max_m > limits.min_m))
    throw std::invalid_argument("depth limits must satisfy 0 <= min_m < max_m");
  if (raw.channels() != 1)
    throw std::invalid_argument("depth must have one channel, got " + std::to_string(raw.channels()));
  cv::Mat depth;
  if (raw.depth() == CV_16U) raw.convertTo(depth, CV_32F, 1e-3);
  else if (raw.depth() == CV_32F) depth = raw.clone();
  else if (raw.depth() == CV_64F) raw.convertTo(depth, CV_32F);
  else throw std::invalid_argument("depth must be 16-bit millimetres or float metres, got OpenCV type " + std::to_string(raw.type()));
  // 0, NaN and values outside the sensor's range are invalid (NaN); 65535 mm is a saturated or
  // "no return" code on several sensors, not a surface at 65.5 m.
  const cv::Mat bad = (depth <= static_cast<float>(limits.min_m)) | (depth > static_cast<float>(limits.max_m)) | (depth != depth);
  depth.setTo(std::numeric_limits<float>::quiet_NaN(), bad);
  return depth;
}

void WriteImageFile(const std::filesystem::path& path, const cv::Mat& image, const std::vector<int>& params) {
  std::vector<std::uint8_t> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(path.extension().string(), image, bytes, params);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path.string() + ": cannot encode image: " + e.msg);
  }
  if (!ok) throw std::runtime_error(path.string() + ": cannot encode image");
  WriteFileAtomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

cv::Mat DepthToMillimetres16(const cv::Mat& depth_m) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("DepthToMillimetres16: expected CV_32FC1 metres");
  cv::Mat mm(depth_m.size(), CV_16UC1);
  for (int r = 0; r < depth_m.rows; ++r) {
    const float* s = depth_m.ptr<float>(r);
    auto* d = mm.ptr<std::uint16_t>(r);
    for (int c = 0; c < depth_m.cols; ++c) {
      const float z = s[c];
      d[c] = (std::isfinite(z) && z > 0.0f && z < 65.5349f) ? static_cast<std::uint16_t>(std::lround(z * 1000.0f)) : 0;
    }
  }
  return mm;
}

void SaveDepthPngMm(const cv::Mat& depth_m, const std::filesystem::path& path) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("SaveDepthPngMm: expected CV_32FC1 metres");
  WriteImageFile(path, DepthToMillimetres16(depth_m));
}

}  // namespace ajar
