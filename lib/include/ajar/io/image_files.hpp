// Reading and writing image files with errors a user can act on (OpenCV imgcodecs): colour images
// as 8-bit BGR, depth images as CV_32F metres. The one module that links opencv_imgcodecs, whose
// Debian 12 build loads GDAL, HDF5 and ~120 more libraries (issue 32: ajar::core and ajar::detect
// start in ~15 ms of CPU without it, ~110 ms with it).
#pragma once

#include <filesystem>
#include <vector>
#include <opencv2/core.hpp>

namespace ajar {

// Thread safety: every function here is reentrant (no shared state).

/// Reads a colour or grey image as 8-bit BGR (grey is expanded; 16-bit is scaled to 8 bits;
/// alpha is dropped). Only PNG, JPEG, BMP, TIFF, PNM and WebP files are decoded (by their magic
/// bytes, ImageFormatFromMagic). Throws std::runtime_error "FILE: problem" for a missing, empty,
/// undecodable, other-format or truncated (JPEG without its end marker, JpegIsComplete) file, and
/// for one whose header declares more than `max_pixels` pixels (<= 0: DefaultMaxImagePixels()) or
/// a zero side.
cv::Mat LoadImageBgr(const std::filesystem::path& path, long long max_pixels = 0);

/// The depth a depth image may plausibly hold (metres); values outside are invalid.
struct DepthLimits {
  /// At or below: invalid (0 is the "no depth" code). No RGB-D sensor measures closer than ~0.1 m
  /// (synthetic depth starts at 0.3 m): values of a few millimetres are metres written as integer
  /// "millimetres" (a unit mistake) or noise.
  double min_m = 0.05;
  double max_m = 20.0;  ///< above: invalid. No RGB-D sensor measures a handle beyond ~10 m; 65.535 m is
                        ///< a 16-bit "no return"/saturation code
};

/// Reads a depth image as CV_32F metres, NaN = invalid. Accepts single-channel 16-bit PNG in
/// millimetres and 32-bit float metres (TIFF; EXR when OpenCV is built with it and
/// OPENCV_IO_ENABLE_OPENEXR=1); values <= limits.min_m, > limits.max_m or NaN become NaN. Throws
/// std::runtime_error naming the file and the problem (another format than PNG / TIFF / EXR,
/// a header above DefaultMaxImagePixels(), several channels, 8-bit or other type, unreadable).
cv::Mat LoadDepthMetres(const std::filesystem::path& path, const DepthLimits& limits = {});

/// The depth conversion of LoadDepthMetres on an image already in memory (a camera driver's frame,
/// a numpy array): CV_16UC1 millimetres or CV_32FC1 / CV_64FC1 metres to CV_32F metres, values
/// <= limits.min_m, > limits.max_m or NaN set to NaN. Throws std::invalid_argument for several
/// channels, another type, or limits that are not 0 <= min_m < max_m.
cv::Mat DepthToMetres(const cv::Mat& depth, const DepthLimits& limits = {});

/// Encodes `image` in the format of `path`'s extension (cv::imencode with `params`) and writes it
/// with WriteFileAtomically (never half-written). Throws std::runtime_error "PATH: cannot encode
/// image" or the write's error.
void WriteImageFile(const std::filesystem::path& path, const cv::Mat& image, const std::vector<int>& params = {});

/// A CV_32F metres depth image as CV_16UC1 millimetres (rounded; NaN / <=0 / >65.535 m -> 0): what
/// SaveDepthPngMm writes, and the 16UC1 depth of a ROS image message. Throws std::invalid_argument
/// for another type.
cv::Mat DepthToMillimetres16(const cv::Mat& depth_m);

/// Writes a CV_32F metres depth image as 16-bit PNG millimetres (DepthToMillimetres16).
void SaveDepthPngMm(const cv::Mat& depth_m, const std::filesystem::path& path);

}  // namespace ajar
