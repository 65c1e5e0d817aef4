// Rendering of synthetic scenes: camera images (Phong shading, procedural textures, noise,
// blur), registered depth with Kinect-like noise, an object-id buffer, 2D laser scans, and the
// visible extent of every part.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "ajar/core/camera.hpp"
#include "ajar/core/laser.hpp"
#include "ajar/core/output.hpp"
#include "ajar/synth/scene.hpp"

namespace ajar::synth {

/// Sensor models. Image levels are 8-bit units; lengths metres; angles radians.
struct RenderOptions {
  double image_noise_sigma = 1.5;        ///< Gaussian noise per channel, 8-bit levels (0 = none)
  double blur_sigma_px = 0.0;            ///< Gaussian blur of the colour images, pixels (0 = none)
  double depth_noise_per_m = 1.4e-3;     ///< Kinect-like depth noise σ = depth_noise_per_m · z² (m)
  double depth_min_m = 0.3;              ///< nearer depth pixels are invalid
  double depth_max_m = 6.0;              ///< farther depth pixels are invalid
  double specular_dropout = 0.6;         ///< probability that a pixel with a strong specular highlight has no depth
  double laser_sigma_m = 0.01;           ///< laser range noise σ
  double laser_min_range_m = 0.02;       ///< laser range_min
  double laser_max_range_m = 5.6;        ///< laser range_max (farther: no return, NaN)
  double laser_fov_rad = 4.71238898038469;        ///< laser field of view (270°), centred on laser x
  double laser_step_rad = 0.004363323129985824;  ///< laser angle increment (0.25°)
  /// Pixel-area integration of the colour images: N > 1 casts N×N rays on a regular sub-pixel
  /// grid (offsets (i + 0.5)/N − 0.5 px) and averages their linear colour before the gamma curve,
  /// as a real sensor integrates light over the pixel; edges then fall at their true sub-pixel
  /// position instead of a pixel boundary. 1 = one ray through the pixel centre (the datasets'
  /// default, byte-identical to renders made before this option). Depth, true depth, part ids
  /// and the specular dropout keep the centre ray. Cost: up to N² rays per pixel.
  int supersample = 1;
  /// With supersample > 1, only pixels whose centre ray hits another primitive than one of its
  /// 4 neighbours', or whose centre colour differs from a neighbour's by more than this many
  /// 8-bit levels, get the N×N rays (adaptive); 0 = every pixel.
  double supersample_edge_levels = 2.0;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// What one camera saw.
struct CameraImage {
  cv::Mat bgr;       ///< CV_8UC3 colour image
  cv::Mat depth_m;   ///< CV_32FC1 depth along the optical axis (z), metres, NaN = invalid; empty unless asked
  cv::Mat part_id;   ///< CV_32SC1 index into Scene::parts of the surface each pixel shows, -1 = none
  /// Noise-free z of each pixel's surface (CV_32FC1, +inf where nothing is hit); glass is seen
  /// through for colour but this holds the glass pane's depth.
  cv::Mat true_depth_m;
};

/// Renders one pinhole camera (distortion ignored: synthetic cameras are ideal). Colour noise and
/// depth noise are drawn from `noise_seed`. Covered scenes give a uniform image and no depth.
CameraImage RenderCamera(const Scene& scene, const PinholeCamera& camera, const Eigen::Isometry3d& camera_from_world,
                         const RenderOptions& options, std::uint64_t noise_seed, bool with_depth);

/// Casts the laser's beams in its x–y plane (angles counter-clockwise from x, centred on x) and
/// returns ranges with Gaussian noise; beams with no surface within range_max give NaN.
LaserScan RenderLaserScan(const Scene& scene, const Eigen::Isometry3d& world_from_laser, const RenderOptions& options,
                          std::uint64_t noise_seed);

/// How much of one part a camera sees.
struct PartCoverage {
  int visible_px = 0;          ///< pixels whose nearest surface belongs to the part
  std::optional<Box2d> box;    ///< tight box of those pixels (pixel edges: [u_min-0.5, v_min-0.5, ...]); null when none
  double visible = 0.0;        ///< visible fraction: visible pixels / pixels the part would cover with no occluder and an unbounded image
  bool truncated = false;      ///< the unoccluded projection reaches past the image border
};

/// Visible extent of parts in a rendered image. For handles (`stride` 1) the unoccluded area is
/// counted exactly by re-casting the part alone over its projected rectangle, also outside the
/// image; for large fronts a `stride` > 1 samples every stride-th pixel both ways. A front's
/// pixels include those of the handles and glass mounted on it.
PartCoverage MeasurePartCoverage(const Scene& scene, const PinholeCamera& camera,
                                 const Eigen::Isometry3d& camera_from_world, const cv::Mat& part_id, int part,
                                 int stride);

}  // namespace ajar::synth
