// Checks on image files and images that need no image codec: the input extensions, the size a
// header declares, truncated JPEGs, readable files, matching sizes. Decoding and writing image
// files is ajar::io (ajar/io/image_files.hpp), so that ajar::core does not load OpenCV's
// imgcodecs (on Debian 12 it pulls GDAL, HDF5 and ~120 more libraries: ~100 ms of CPU at start).
#pragma once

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

/// The pixel limit image readers use when they are given none: the value of
/// SetDefaultMaxImagePixels() when one was set, else $AJAR_MAX_IMAGE_PIXELS when it is a positive
/// integer, else kDefaultMaxImagePixels.
long long DefaultMaxImagePixels();

/// Sets the process-wide pixel limit (`ajar --max-image-pixels`); <= 0 goes back to the
/// environment / built-in default. Thread-safe.
void SetDefaultMaxImagePixels(long long max_pixels);

/// The container a file's first bytes declare: "png", "jpeg", "bmp", "tiff", "pnm" (P1–P6),
/// "webp", "exr", or "" for anything else. The image readers decode only these: OpenCV's imdecode
/// otherwise tries every decoder it was built with, and Debian's includes GDCM (DICOM), which
/// aborts the process on some garbage files (found by fuzz/fuzz_image.cpp).
std::string ImageFormatFromMagic(const std::vector<std::uint8_t>& bytes);

/// Width and height declared by a PNG (IHDR), JPEG (first start-of-frame) or BMP header; nullopt
/// for other formats or a header too short to tell.
std::optional<std::pair<long long, long long>> ImageHeaderSize(const std::vector<std::uint8_t>& bytes);

/// False when `bytes` start like a JPEG (FF D8) but hold no end-of-image marker (FF D9) after their
/// last start-of-scan marker: a file cut short, which libjpeg would decode with a grey remainder.
/// True for anything that is not a JPEG.
bool JpegIsComplete(const std::vector<std::uint8_t>& bytes);

/// Throws std::runtime_error "PATH: file not found" / "is a directory, not a file" / "file is
/// empty": the check every reader here runs before decoding.
void RequireReadableFile(const std::filesystem::path& path);

/// Throws std::invalid_argument "WHAT is WxH but EXPECTED is wxh[ (HINT)]" unless `image` is
/// `width` × `height` pixels: the one check behind every "image of the wrong size" error (depth
/// against colour, images against the rig's cameras).
void RequireImageSize(const cv::Mat& image, int width, int height, const std::string& what, const std::string& expected,
                      const std::string& hint = "");

}  // namespace ajar
