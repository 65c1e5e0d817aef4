// `ajar synth`: datasets of synthetic door scenes with exact 3D truth (issue 3).
// In memory (RenderSynthFrame) or on disk (WriteSynthDataset): rig.yaml, frames/<stem>.png,
// <stem>_right.png, <stem>_depth.png, <stem>_scan.csv, <stem>_cloud.pcd, truth.jsonl.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <opencv2/core.hpp>
#include <string>

#include "ajar/core/laser.hpp"
#include "ajar/core/output.hpp"
#include "ajar/synth/render.hpp"
#include "ajar/synth/scene.hpp"

namespace ajar::synth {

/// Which sensors a dataset has. The left (mono) colour image is always rendered.
struct SensorSet {
  bool stereo = false;  ///< right camera image
  bool depth = false;   ///< depth registered to the left camera (16-bit PNG, mm)
  bool laser = false;   ///< 2D laser scan (CSV)
  bool cloud = false;   ///< point cloud from the depth image (binary PCD, left camera frame)
};
/// Parses a comma list of mono, stereo, depth, laser, cloud (cloud implies depth). Throws
/// std::invalid_argument naming an unknown or empty entry.
SensorSet ParseSensors(const std::string& list);

/// The rig of a dataset; unset values are sampled once per dataset from the seed.
struct RigOptions {
  int width_px = 640;                       ///< image width
  int height_px = 480;                      ///< image height
  double focal_px = 525.0;                  ///< fx = fy, pixels; principal point at the image centre
  double baseline_m = 0.09;                 ///< stereo baseline (right camera at +x of the left)
  std::optional<double> camera_height_m;    ///< left camera above the floor; default uniform in [1.0, 1.6]
  std::optional<double> pitch_down_rad;     ///< fixed downward pitch; default 0 (half the seeds) or uniform in [0, 0.2]
  double laser_height_m = 0.3;              ///< laser scan plane above the floor (below the camera)
  double laser_forward_m = 0.1;             ///< laser ahead of the camera along the base x axis
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Everything `ajar synth` needs.
struct SynthOptions {
  int frames = 10;                 ///< number of frames (>= 1)
  std::uint64_t seed = 1;          ///< same seed => byte-identical output
  SensorSet sensors;               ///< which files / images are produced
  RigOptions rig;                  ///< cameras and laser
  SceneOptions scene;              ///< scene sampling
  SequenceOptions sequence;        ///< --sequence
  RenderOptions render;            ///< sensor noise models
  int png_compression = 6;         ///< zlib level 0-9 of the PNG files
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Builds the dataset's rig from the options and the seed (the same for all frames).
SynthRig MakeSynthRig(const SynthOptions& options);

/// One rendered frame, in memory.
struct SynthFrame {
  int index = 0;             ///< frame index
  std::string stem;          ///< file stem, "000042"
  Scene scene;               ///< the scene with its world-frame truth
  Eigen::Isometry3d camera_from_world = Eigen::Isometry3d::Identity();  ///< left camera
  CameraImage left;          ///< colour (+ depth when sensors.depth) + id buffer
  std::optional<CameraImage> right;   ///< when sensors.stereo (colour + id buffer)
  std::optional<LaserScan> scan;      ///< when sensors.laser
  FrameResult truth;         ///< the `ajar/1` truth line (paths relative to the dataset folder)
};

/// Renders frame `index` of the dataset described by `options`. Deterministic; no files.
SynthFrame RenderSynthFrame(const SynthOptions& options, const SynthRig& rig, int index);

/// Computes the truth line of a rendered frame (called by RenderSynthFrame).
FrameResult MakeTruth(const SynthOptions& options, const SynthRig& rig, const SynthFrame& frame);

/// Writes a whole dataset to `out_dir` (created; existing files of the same names are
/// overwritten). `progress(done, total)` is called after each frame when given. Throws
/// std::invalid_argument on bad options and std::runtime_error when a file cannot be written.
void WriteSynthDataset(const SynthOptions& options, const std::filesystem::path& out_dir,
                       const std::function<void(int, int)>& progress = {});

}  // namespace ajar::synth
