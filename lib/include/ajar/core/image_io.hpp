// Reading images, depth images and point clouds with errors a user can act on.
// OpenCV and PCL stay at this edge (STYLE habit 8): depth comes back as cv::Mat, clouds as Eigen.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <utility>
#include <string>
#include <vector>
#include <opencv2/core.hpp>

namespace ajar {

/// Image file extensions treated as inputs (lower case, with the dot).
const std::vector<std::string>& ImageExtensions();

/// Images above this many pixels are refused before decoding (a decompression bomb: a 1 MB PNG can
/// declare 20000 x 20000 pixels). 64 MP = 9238 x 6928; $AJAR_MAX_IMAGE_PIXELS overrides it.
inline constexpr long long kDefaultMaxImagePixels = 64LL * 1000 * 1000;

/// kDefaultMaxImagePixels, or $AJAR_MAX_IMAGE_PIXELS when it is a positive integer.
long long DefaultMaxImagePixels();

/// Width and height declared by a PNG (IHDR), JPEG (first start-of-frame) or BMP header; nullopt
/// for other formats or a header too short to tell.
std::optional<std::pair<long long, long long>> ImageHeaderSize(const std::vector<std::uint8_t>& bytes);

/// Reads a colour or grey image as 8-bit BGR (grey is expanded; 16-bit is scaled to 8 bits;
/// alpha is dropped). Throws std::runtime_error "FILE: problem" for a missing, empty,
/// undecodable or truncated (JPEG without its end marker, JpegIsComplete) file, and for one whose
/// header declares more than `max_pixels` pixels (<= 0: DefaultMaxImagePixels()) or a zero side.
cv::Mat LoadImageBgr(const std::filesystem::path& path, long long max_pixels = 0);

/// False when `bytes` start like a JPEG (FF D8) but hold no end-of-image marker (FF D9) after their
/// last start-of-scan marker: a file cut short, which libjpeg would decode with a grey remainder.
/// True for anything that is not a JPEG.
bool JpegIsComplete(const std::vector<std::uint8_t>& bytes);

/// The depth a depth image may plausibly hold (metres); values outside are invalid.
struct DepthLimits {
  double min_m = 0.0;   ///< at or below: invalid (0 is the "no depth" code)
  double max_m = 20.0;  ///< above: invalid. No RGB-D sensor measures a handle beyond ~10 m; 65.535 m is
                        ///< a 16-bit "no return"/saturation code
};

/// Reads a depth image as CV_32F metres, NaN = invalid. Accepts single-channel 16-bit PNG in
/// millimetres and 32-bit float metres (TIFF; EXR when OpenCV is built with it and
/// OPENCV_IO_ENABLE_OPENEXR=1); values <= limits.min_m, > limits.max_m or NaN become NaN. Throws
/// std::runtime_error naming the file and the problem (several channels, 8-bit or other type,
/// unreadable).
cv::Mat LoadDepthMetres(const std::filesystem::path& path, const DepthLimits& limits = {});

/// Writes a CV_32F metres depth image as 16-bit PNG millimetres (NaN / <=0 / >65.535 m -> 0).
void SaveDepthPngMm(const cv::Mat& depth_m, const std::filesystem::path& path);

/// Throws std::runtime_error "PATH: file not found" / "is a directory, not a file" / "file is
/// empty": the check every reader here runs before decoding.
void RequireReadableFile(const std::filesystem::path& path);

/// Throws std::invalid_argument "WHAT is WxH but EXPECTED is wxh[ (HINT)]" unless `image` is
/// `width` × `height` pixels: the one check behind every "image of the wrong size" error (depth
/// against colour, images against the rig's cameras).
void RequireImageSize(const cv::Mat& image, int width, int height, const std::string& what, const std::string& expected,
                      const std::string& hint = "");

}  // namespace ajar
