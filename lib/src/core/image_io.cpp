#include "ajar/core/image_io.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdint>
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

std::string ImageFormatFromMagic(const std::vector<std::uint8_t>& b) {
  auto starts = [&](std::initializer_list<int> m) {
    if (b.size() < m.size()) return false;
    std::size_t i = 0;
    for (int c : m)
      if (b[i++] != c) return false;
    return true;
  };
  if (starts({0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A})) return "png";
  if (starts({0xFF, 0xD8, 0xFF})) return "jpeg";
  if (starts({'B', 'M'})) return "bmp";
  if (starts({'I', 'I', 0x2A, 0x00}) || starts({'M', 'M', 0x00, 0x2A})) return "tiff";
  if (b.size() >= 3 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6' && std::isspace(b[2])) return "pnm";
  if (b.size() >= 12 && starts({'R', 'I', 'F', 'F'}) && b[8] == 'W' && b[9] == 'E' && b[10] == 'B' && b[11] == 'P') return "webp";
  if (starts({0x76, 0x2F, 0x31, 0x01})) return "exr";
  return "";
}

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

namespace {
std::atomic<long long> g_max_image_pixels{0};
}  // namespace

void SetDefaultMaxImagePixels(long long max_pixels) { g_max_image_pixels.store(max_pixels > 0 ? max_pixels : 0); }

long long DefaultMaxImagePixels() {
  if (const long long set = g_max_image_pixels.load(); set > 0) return set;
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

void RequireImageSize(const cv::Mat& image, int width, int height, const std::string& what, const std::string& expected,
                      const std::string& hint) {
  if (image.cols == width && image.rows == height) return;
  throw std::invalid_argument(what + " is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + " but " +
                              expected + " is " + std::to_string(width) + "x" + std::to_string(height) +
                              (hint.empty() ? "" : " (" + hint + ")"));
}

}  // namespace ajar
