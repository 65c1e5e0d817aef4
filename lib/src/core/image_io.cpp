#include "ajar/core/image_io.hpp"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <algorithm>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <utility>

namespace ajar {

const std::vector<std::string>& ImageExtensions() {
  static const std::vector<std::string> ext = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp"};
  return ext;
}

void RequireReadableFile(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(path.string() + ": file not found");
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error(path.string() + ": is a directory, not a file");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(path.string() + ": file is empty");
}

namespace {

/// The file's bytes (decoded from memory so that the bytes checked are the bytes decoded).
std::vector<std::uint8_t> ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open for reading");
  std::vector<std::uint8_t> buf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error(path.string() + ": read error");
  return buf;
}

}  // namespace

std::optional<std::pair<long long, long long>> ImageHeaderSize(const std::vector<std::uint8_t>& b) {
  auto be16 = [&](std::size_t i) { return (static_cast<long long>(b[i]) << 8) | b[i + 1]; };
  auto be32 = [&](std::size_t i) { return (be16(i) << 16) | be16(i + 2); };
  auto le32 = [&](std::size_t i) {
    return static_cast<long long>(static_cast<std::int32_t>(b[i] | (b[i + 1] << 8) | (b[i + 2] << 16) |
                                                            (static_cast<std::uint32_t>(b[i + 3]) << 24)));
  };
  static const std::uint8_t png[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  if (b.size() >= 24 && std::equal(png, png + 8, b.begin()) && b[12] == 'I' && b[13] == 'H' && b[14] == 'D' && b[15] == 'R')
    return std::make_pair(be32(16), be32(20));
  if (b.size() >= 26 && b[0] == 'B' && b[1] == 'M') return std::make_pair(std::llabs(le32(18)), std::llabs(le32(22)));
  if (b.size() >= 4 && b[0] == 0xFF && b[1] == 0xD8) {
    // Markers up to the first start-of-frame (SOF0..SOF15 except DHT C4, JPG C8, DAC CC).
    std::size_t i = 2;
    while (i + 9 < b.size()) {
      if (b[i] != 0xFF) return std::nullopt;
      const std::uint8_t m = b[i + 1];
      if (m == 0xFF) { ++i; continue; }
      if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) return std::make_pair(be16(i + 7), be16(i + 5));
      if (m == 0xD8 || (m >= 0xD0 && m <= 0xD7)) { i += 2; continue; }
      i += 2 + static_cast<std::size_t>(be16(i + 2));
    }
  }
  return std::nullopt;
}

long long DefaultMaxImagePixels() {
  if (const char* env = std::getenv("AJAR_MAX_IMAGE_PIXELS"); env && *env) {
    char* end = nullptr;
    const long long v = std::strtoll(env, &end, 10);
    if (end && *end == '\0' && v > 0) return v;
  }
  return kDefaultMaxImagePixels;
}

bool JpegIsComplete(const std::vector<std::uint8_t>& bytes) {
  if (bytes.size() < 4 || bytes[0] != 0xFF || bytes[1] != 0xD8) return true;  // not a JPEG: not ours to judge
  // The last start-of-scan marker (FF DA); a complete file has the end-of-image marker (FF D9) after
  // it. Inside entropy-coded data 0xFF is always followed by 00 or a restart marker D0-D7, so FF D9
  // there is the real end; an EXIF thumbnail's own FF D9 comes before the main scan's FF DA.
  std::size_t last_sos = std::string::npos;
  for (std::size_t i = 0; i + 1 < bytes.size(); ++i)
    if (bytes[i] == 0xFF && bytes[i + 1] == 0xDA) last_sos = i;
  if (last_sos == std::string::npos) return false;
  for (std::size_t i = last_sos + 2; i + 1 < bytes.size(); ++i)
    if (bytes[i] == 0xFF && bytes[i + 1] == 0xD9) return true;
  return false;
}

cv::Mat LoadImageBgr(const std::filesystem::path& path, long long max_pixels) {
  RequireReadableFile(path);
  if (max_pixels <= 0) max_pixels = DefaultMaxImagePixels();
  cv::Mat img;
  try {
    const std::vector<std::uint8_t> bytes = ReadBytes(path);
    // A 1 MB PNG may declare 20000 x 20000 pixels (1.2 GB decoded): refused from its header.
    if (const auto wh = ImageHeaderSize(bytes)) {
      if (wh->first < 1 || wh->second < 1)
        throw std::runtime_error(path.string() + ": image header declares " + std::to_string(wh->first) + "x" +
                                 std::to_string(wh->second) + " pixels");
      if (wh->first * wh->second > max_pixels)
        throw std::runtime_error(path.string() + ": image of " + std::to_string(wh->first) + "x" + std::to_string(wh->second) +
                                 " pixels is above the limit of " + std::to_string(max_pixels) +
                                 " pixels (AJAR_MAX_IMAGE_PIXELS raises it)");
    }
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
  RequireReadableFile(path);
  cv::Mat raw;
  try {
    // Unchanged, not IMREAD_GRAYSCALE: a colour (e.g. 16-bit RGB) file given as depth is an error,
    // not silently averaged into "depth".
    raw = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path.string() + ": cannot decode depth image: " + e.msg);
  }
  if (raw.empty()) throw std::runtime_error(path.string() + ": cannot decode depth image (corrupt or unsupported format)");
  if (raw.channels() != 1)
    throw std::runtime_error(path.string() + ": depth must be a single-channel image, got " + std::to_string(raw.channels()) +
                             " channels (a colour image given as depth?)");
  if (!(limits.min_m >= 0.0 && limits.max_m > limits.min_m))
    throw std::invalid_argument("LoadDepthMetres: limits must satisfy 0 <= min_m < max_m");
  cv::Mat depth;
  if (raw.type() == CV_16UC1) {
    raw.convertTo(depth, CV_32F, 1e-3);
  } else if (raw.type() == CV_32FC1) {
    depth = raw.clone();
  } else {
    throw std::runtime_error(path.string() + ": depth must be 16-bit (mm) or 32-bit float (m), got " +
                             (raw.depth() == CV_8U ? std::string("8-bit") : "type " + std::to_string(raw.type())));
  }
  // 0, NaN and values outside the sensor's range are invalid (NaN); 65535 mm is a saturated or
  // "no return" code on several sensors, not a surface at 65.5 m.
  const cv::Mat bad = (depth <= static_cast<float>(limits.min_m)) | (depth > static_cast<float>(limits.max_m)) | (depth != depth);
  depth.setTo(std::numeric_limits<float>::quiet_NaN(), bad);
  return depth;
}

void SaveDepthPngMm(const cv::Mat& depth_m, const std::filesystem::path& path) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("SaveDepthPngMm: expected CV_32FC1 metres");
  cv::Mat mm(depth_m.size(), CV_16UC1);
  for (int r = 0; r < depth_m.rows; ++r) {
    const float* s = depth_m.ptr<float>(r);
    auto* d = mm.ptr<std::uint16_t>(r);
    for (int c = 0; c < depth_m.cols; ++c) {
      const float z = s[c];
      d[c] = (std::isfinite(z) && z > 0.0f && z < 65.5349f) ? static_cast<std::uint16_t>(std::lround(z * 1000.0f)) : 0;
    }
  }
  if (!cv::imwrite(path.string(), mm)) throw std::runtime_error(path.string() + ": cannot write depth PNG");
}

void RequireImageSize(const cv::Mat& image, int width, int height, const std::string& what, const std::string& expected,
                      const std::string& hint) {
  if (image.cols == width && image.rows == height) return;
  throw std::invalid_argument(what + " is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + " but " +
                              expected + " is " + std::to_string(width) + "x" + std::to_string(height) +
                              (hint.empty() ? "" : " (" + hint + ")"));
}

}  // namespace ajar
