// `ajar synth`: renders synthetic door scenes with exact 3D truth (issue 3). Parses options,
// calls ajar::synth::WriteSynthDataset, reports progress; no rendering code lives here.
#include <cmath>
#include <iostream>
#include <memory>

#include "ajar/synth/generator.hpp"
#include "commands.hpp"

namespace ajar::cli {

namespace {

struct SynthArgs {
  std::string out;
  int frames = 10;
  std::uint64_t seed = 1;
  std::string sensors = "mono";
  bool sequence = false;
  std::string kind = "door";
  int width = 640, height = 480;
  double focal_px = 525.0;
  double baseline_m = 0.09;
  double noise = 1.5;
  double blur = 0.0;
  int supersample = 1;
  double depth_noise = 1.4e-3;
  double glass = 0.15;
  double hand = 0.0;
  double laser_height_m = 0.3;
  double camera_height_m = std::nan("");
  double pitch_deg = std::nan("");
  double min_distance_m = 0.5, max_distance_m = 2.5;
  double max_open_deg = 60.0;
  double final_angle_deg = 83.0;
  double frame_rate_hz = synth::SequenceOptions{}.frame_rate_hz;
  double camera_motion = synth::SequenceOptions{}.camera_motion_probability;
  double hand_sigma_m = synth::SequenceOptions{}.hand_sigma_m;
  bool no_events = false;
  int png_compression = 6;
};

}  // namespace

void AddSynthCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto a = std::make_shared<SynthArgs>();
  auto* cmd = app.add_subcommand(
      "synth",
      "Render synthetic door / cabinet / drawer scenes with exact 3D truth.\n"
      "Writes DIR/rig.yaml, DIR/frames/<stem>.png (left or mono), <stem>_right.png, <stem>_depth.png\n"
      "(16-bit mm), <stem>_scan.csv, <stem>_cloud.pcd and DIR/truth.jsonl (one ajar/1 line per frame).\n"
      "Same seed => byte-identical files. Scene model and truth definitions: datasets/README.md.");
  cmd->footer(
      "Examples:\n"
      "  ajar synth --out /tmp/doors --frames 20 --seed 7\n"
      "  ajar synth --out /tmp/rgbd --frames 100 --seed 3 --sensors stereo,depth,laser --kind mixed\n"
      "  ajar synth --out /tmp/seq --frames 40 --seed 5 --sequence --sensors stereo,depth\n"
      "  ajar synth --out /tmp/glass --frames 10 --seed 9 --glass 1 --noise 3 --blur 0.8");
  cmd->add_option("--out", a->out, "Output folder (created)")->required();
  cmd->add_option("--frames", a->frames, "Number of frames (>= 1)")->capture_default_str();
  cmd->add_option("--seed", a->seed, "Random seed (same seed => same files), >= 0")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);  // an unsigned option: "-5" would wrap to 2^64 - 5
  cmd->add_option("--sensors", a->sensors, "Comma list of mono, stereo, depth, laser, cloud")->capture_default_str();
  cmd->add_flag("--sequence", a->sequence,
                "One scene over all frames: the target door/drawer opens; hand occlusion and covered-camera events; "
                "also writes hand.csv, a simulated hand trajectory for ajar track --hand");
  cmd->add_option("--kind", a->kind, "door | cabinet | drawer | mixed")->capture_default_str();
  cmd->add_option("--width", a->width, "Image width, px")->capture_default_str();
  cmd->add_option("--height", a->height, "Image height, px")->capture_default_str();
  cmd->add_option("--focal-px", a->focal_px, "Focal length fx = fy, px, 1..1e6")->capture_default_str()->check(FiniteRange(1.0, 1e6));
  cmd->add_option("--baseline-m", a->baseline_m, "Stereo baseline, m")->capture_default_str();
  cmd->add_option("--noise", a->noise, "Image noise sigma, 8-bit levels (0 = none)")->capture_default_str();
  cmd->add_option("--blur", a->blur, "Gaussian blur sigma of the colour images, px (0 = none)")->capture_default_str();
  cmd->add_option("--supersample", a->supersample,
                  "Colour images: N x N rays per pixel averaged (pixel-area integration; 1 = centre ray only)")
      ->capture_default_str();
  cmd->add_option("--depth-noise", a->depth_noise, "Depth noise: sigma = this * z^2 (m), 0 = exact")->capture_default_str();
  cmd->add_option("--glass", a->glass, "Probability that a door leaf has a glass pane (depth holes)")->capture_default_str();
  cmd->add_option("--hand", a->hand, "Single frames: probability of a hand-like occluder on the handle")->capture_default_str();
  cmd->add_option("--laser-height-m", a->laser_height_m, "Laser scan plane above the floor, m")->capture_default_str();
  // NaN was the "not given" value and a given NaN silently fell back to the sampled default:
  // FiniteRange refuses it (and heights / pitches no rig has).
  cmd->add_option("--camera-height-m", a->camera_height_m,
                  "Camera height above the floor, m, 0.05..5 (default: sampled in [1.0, 1.6] per dataset)")
      ->check(FiniteRange(0.05, 5.0));
  cmd->add_option("--pitch-deg", a->pitch_deg,
                  "Downward camera pitch, degrees, -80..80 (default: 0 or sampled in [0, 11.5] per dataset)")
      ->check(FiniteRange(-80.0, 80.0));
  cmd->add_option("--min-distance-m", a->min_distance_m, "Camera-to-handle distance, lower bound, m")->capture_default_str();
  cmd->add_option("--max-distance-m", a->max_distance_m, "Camera-to-handle distance, upper bound, m")->capture_default_str();
  cmd->add_option("--max-open-deg", a->max_open_deg, "Single frames: door opening angle in [0, this], degrees")->capture_default_str();
  cmd->add_option("--final-angle-deg", a->final_angle_deg, "--sequence: door angle at the last frame, degrees")->capture_default_str();
  cmd->add_flag("--no-events", a->no_events, "--sequence: no hand occlusion / covered cameras");
  cmd->add_option("--camera-motion", a->camera_motion,
                  "--sequence: probability that the camera drifts slowly over the sequence (else it stands still; 0 = still)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--frame-rate", a->frame_rate_hz, "--sequence: frames per second (the times in hand.csv), 0.1..1000")
      ->capture_default_str()
      ->check(FiniteRange(0.1, 1000.0));
  cmd->add_option("--hand-sigma", a->hand_sigma_m, "--sequence: noise of the simulated hand positions in hand.csv, m per axis, 0..1")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 1.0));
  cmd->add_option("--png-compression", a->png_compression, "PNG zlib level 0-9")->capture_default_str();
  cmd->callback([a, &flags, &exit_code] {
    try {
      synth::SynthOptions o;
      o.frames = a->frames;
      o.seed = a->seed;
      o.sensors = synth::ParseSensors(a->sensors);
      o.rig.width_px = a->width;
      o.rig.height_px = a->height;
      o.rig.focal_px = a->focal_px;
      o.rig.baseline_m = a->baseline_m;
      o.rig.laser_height_m = a->laser_height_m;
      if (std::isfinite(a->camera_height_m)) o.rig.camera_height_m = a->camera_height_m;
      if (std::isfinite(a->pitch_deg)) o.rig.pitch_down_rad = a->pitch_deg * M_PI / 180.0;
      o.scene.kind = synth::ParseSceneKind(a->kind);
      o.scene.glass_probability = a->glass;
      o.scene.hand_probability = a->hand;
      o.scene.min_distance_m = a->min_distance_m;
      o.scene.max_distance_m = a->max_distance_m;
      o.scene.max_open_angle_rad = a->max_open_deg * M_PI / 180.0;
      o.sequence.enabled = a->sequence;
      o.sequence.final_angle_rad = a->final_angle_deg * M_PI / 180.0;
      o.sequence.events = !a->no_events;
      o.sequence.frame_rate_hz = a->frame_rate_hz;
      o.sequence.camera_motion_probability = a->camera_motion;
      o.sequence.hand_sigma_m = a->hand_sigma_m;
      o.render.image_noise_sigma = a->noise;
      o.render.blur_sigma_px = a->blur;
      o.render.depth_noise_per_m = a->depth_noise;
      o.render.supersample = a->supersample;
      o.png_compression = a->png_compression;
      o.Validate();
      const bool quiet = flags.quiet;
      synth::WriteSynthDataset(o, a->out, [quiet](int done, int total) {
        if (!quiet) std::cerr << "\rsynth: " << done << "/" << total << " frames" << (done == total ? "\n" : "") << std::flush;
      });
      if (!quiet) std::cerr << "synth: wrote " << a->out << "/truth.jsonl, rig.yaml, frames/\n";
      exit_code = 0;
    } catch (const std::exception& e) {
      std::cerr << "ajar synth: error: " << e.what() << '\n';
      exit_code = 2;
    }
  });
}

}  // namespace ajar::cli
