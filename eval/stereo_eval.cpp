// Stereo evaluation (issue 6, DESIGN §6): tracker vs OpenCV CSRT/KCF and ViSP vpDot2 on synthetic
// stereo sequences with hand occlusion and covered cameras; door axis vs image noise; vision/force
// task-frame fusion with a simulated noisy hand trajectory. Writes a markdown fragment, CSVs and
// PNG plots. Built and run by eval/run_stereo.sh.
//   ajar_eval_stereo OUT_DIR [options]   (--help lists them, with examples)
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/tracking.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>
#include <visp3/blob/vpDot2.h>
#include <visp3/core/vpImage.h>

#include "ajar/core/overlay.hpp"
#include "ajar/detect/detector.hpp"
#include "ajar/fusion/fusion.hpp"
#include "ajar/stereo/door_axis.hpp"
#include "ajar/stereo/pipeline.hpp"
#include "ajar/stereo/tracker.hpp"
#include "ajar/synth/generator.hpp"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using ajar::stereo::Line3d;

namespace {

// Re-acquisition counted in 3D as well: the first measurement on the handle with M_p within this
// distance of the truth (metres).
constexpr double kReacquire3dM = 0.05;
constexpr int kNeverReacquired = std::numeric_limits<int>::max();  // an event after which the handle was in view but never measured
// "0, 3, never": frames to re-acquire per event ("–" without events).
std::string ReacquireCell(const std::vector<int>& frames) {
  std::string s;
  for (int x : frames) s += (s.empty() ? "" : ", ") + (x == kNeverReacquired ? std::string("never") : std::to_string(x));
  return s.empty() ? "–" : s;
}
// "k of n": the events re-acquired within 2 frames.
std::string WithinTwoFrames(const std::vector<int>& frames) {
  int ok = 0;
  for (int x : frames) ok += x <= 2;
  return std::to_string(ok) + " of " + std::to_string(frames.size());
}
double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }
double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double Mean(const std::vector<double>& v) { return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }
double P90(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(0.9 * v.size()))];
}
std::string F(double x, int p = 2) {
  if (!std::isfinite(x)) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(p) << x;
  return s.str();
}
double Deg(double r) { return r * 180.0 / M_PI; }

struct Truth {
  bool has = false;     // the handle has a box (in the image)
  bool has_ip = false;  // and a truth I_p (levers and knobs; a bar pull has none: ARMAR's I_p is a lever's)
  Eigen::Vector2d ip_img, box_centre;
  ajar::Box2d box;
  Eigen::Vector3d mp, ip, axis;
  double visible = 0;
  bool hand = false, covered = false;
  Eigen::Vector3d hinge_point, hinge_dir, normal;
  std::string hinge_side;
  std::string type;  // lever | knob | bar
};

// The left camera's pose in the world (camera_from_world) of a frame: from the truth line (the
// evaluation cache keeps no Scene), else the rendered frame's.
Eigen::Isometry3d CameraFromWorld(const ajar::synth::SynthFrame& f) {
  return f.truth.camera_from_world ? *f.truth.camera_from_world : f.camera_from_world;
}

Truth GetTruth(const ajar::synth::SynthFrame& f) {
  Truth t;
  const auto& objs = *f.truth.objects;
  const ajar::ObjectResult& o = objs.front();
  t.visible = o.visible.value_or(0);
  t.has = o.box.has_value();
  t.has_ip = t.has && o.ip_img.has_value();
  if (o.ip_img) t.ip_img = *o.ip_img;
  t.type = o.type.value_or("lever");
  if (o.box) {
    t.box = *o.box;
    t.box_centre = o.box->Centre();
  }
  t.mp = o.mp.value_or(Eigen::Vector3d::Zero());
  t.ip = o.ip.value_or(t.mp);
  t.axis = o.handle_axis.value_or(Eigen::Vector3d::UnitX());
  for (const auto& e : f.scene.events) {
    if (e == "hand") t.hand = true;
    if (e == "covered") t.covered = true;
  }
  const ajar::DoorResult& d = *f.truth.door;
  t.hinge_point = d.hinge_point.value_or(Eigen::Vector3d::Zero());
  t.hinge_dir = d.hinge_direction.value_or(Eigen::Vector3d(0, -1, 0));
  t.normal = d.normal_at_handle.value_or(Eigen::Vector3d(0, 0, -1));
  t.hinge_side = d.extra.value("hinge_side", std::string("left"));
  return t;
}

ajar::synth::SynthOptions SeqOptions(int frames, std::uint64_t seed, double dmin, double dmax, double noise, bool events,
                                     int supersample) {
  ajar::synth::SynthOptions o;
  o.frames = frames;
  o.seed = seed;
  o.sensors.stereo = true;
  o.sequence.enabled = true;
  o.sequence.events = events;
  o.sequence.final_angle_rad = 0.9;  // keep the handle in view most of the run
  o.scene.kind = ajar::synth::SceneKind::kDoor;
  o.scene.min_distance_m = dmin;
  o.scene.max_distance_m = dmax;
  o.scene.glass_probability = 0.0;
  o.render.image_noise_sigma = noise;
  o.render.supersample = supersample;  // pixel-area integration of the colour images (1 = centre ray)
  return o;
}

// A simple line plot (OpenCV): series of (x, y), NaN = gap.
void Plot(const fs::path& path, const std::string& title, const std::string& ylabel,
          const std::vector<std::pair<std::string, std::vector<double>>>& series, double ymax) {
  const int W = 900, H = 440, L = 70, R = 20, T = 40, B = 70;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  size_t n = 0;
  for (const auto& s : series) n = std::max(n, s.second.size());
  const cv::Scalar cols[] = {cv::Scalar(200, 60, 0), cv::Scalar(0, 140, 255), cv::Scalar(0, 160, 0), cv::Scalar(180, 0, 180),
                             cv::Scalar(0, 0, 200)};
  cv::rectangle(img, cv::Point(L, T), cv::Point(W - R, H - B), cv::Scalar(0, 0, 0));
  for (int k = 0; k <= 4; ++k) {
    const int y = H - B - k * (H - B - T) / 4;
    cv::putText(img, F(ymax * k / 4, 1), cv::Point(8, y + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0));
    cv::line(img, cv::Point(L, y), cv::Point(W - R, y), cv::Scalar(220, 220, 220));
  }
  auto X = [&](size_t i) { return L + static_cast<int>((W - L - R) * (n > 1 ? i / double(n - 1) : 0)); };
  auto Y = [&](double v) { return H - B - static_cast<int>((H - B - T) * std::min(1.0, v / ymax)); };
  std::vector<ajar::LegendRow> legend;
  for (size_t s = 0; s < series.size(); ++s) {
    const auto& v = series[s].second;
    for (size_t i = 1; i < v.size(); ++i)
      if (std::isfinite(v[i - 1]) && std::isfinite(v[i]))
        cv::line(img, cv::Point(X(i - 1), Y(v[i - 1])), cv::Point(X(i), Y(v[i])), cols[s % 5], 2, cv::LINE_AA);
    legend.emplace_back(series[s].first, cols[s % 5]);
  }
  for (int k = 0; k <= 4 && n > 1; ++k) {  // frame ticks under the x axis
    const size_t i = (n - 1) * k / 4;
    cv::putText(img, std::to_string(i), cv::Point(X(i) - 6, H - B + 18), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0));
  }
  // The legend inside the plot's top-right corner (it was written along the x axis).
  cv::Mat plot = img(cv::Rect(L + 1, T + 1, W - R - L - 2, (H - B - T) / 2));
  ajar::DrawLegend(plot, legend, ajar::OverlayStyle::For(cv::Size(640, 480)));
  cv::putText(img, title, cv::Point(L + (W - L - R) / 2 - 60, H - 25), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  cv::putText(img, ylabel, cv::Point(8, T - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0));
  cv::imwrite(path.string(), img);
}

struct BaselineStats {
  std::vector<double> err_px, ms;
  std::vector<double> ms_ok;         // update() reported success (the tracker still follows a target)
  std::vector<double> area_px;       // reported box area on those frames (CSRT's cost grows with it)
  std::vector<double> pair_ours_px;  // in-view frames where both this tracker and ajar report a position:
  std::vector<double> pair_base_px;  //   ajar's and this tracker's 2D centre error on the same frames
  std::vector<double> pair_ours_ext_px;  // ajar's blob extent centre on the same frames
  int lost = 0, frames = 0;
};


// The evaluation's options: set once by ParseArgs, read by every step below.
std::string out_str;
int frames = 120, axis_frames = 8;
int supersample = 3, compare_ss = 1;  // main renders N×N rays per pixel; the comparison rows (0 = none)
double pixel_sigma = -1;              // < 0: the tracker's default (HandleTrackerOptions::pixel_sigma_px)
bool skip_axis = false;
bool reacquire_by_colour = ajar::stereo::HandleTrackerOptions{}.reacquire_by_colour;  // before/after comparisons on dev seeds
double gate_spread_factor = ajar::stereo::HandleTrackerOptions{}.reacquire_gate_spread_factor;
double gated_sigma_m = ajar::stereo::HandleTrackerOptions{}.gated_sigma_m;
double gated_axial_fraction = ajar::stereo::HandleTrackerOptions{}.gated_axial_length_fraction;
bool half_contrast_boundary_only = ajar::stereo::PowerImageOptions{}.half_contrast_boundary_only;
double hysteresis_low_ratio = ajar::stereo::PowerImageOptions{}.hysteresis_low_ratio;
double roi_radius_m = -1;  // < 0: the tracker's default (HandleTrackerOptions::roi_radius_m); 0 = fixed pixel radius
double motion_gate_radius_m = ajar::stereo::HandleTrackerOptions{}.motion_gate_radius_m;  // 0 = no motion bound
double reacquire_colour_dist = ajar::stereo::HandleTrackerOptions{}.reacquire_colour_dist;
double reacquire_area_factor = ajar::stereo::HandleTrackerOptions{}.reacquire_area_factor;
double learn_area_factor = ajar::stereo::HandleTrackerOptions{}.learn_area_factor;
double learn_colour_dist = ajar::stereo::HandleTrackerOptions{}.learn_colour_dist;
int learn_relearn_frames = ajar::stereo::HandleTrackerOptions{}.learn_relearn_frames;
bool hinge_prediction = ajar::stereo::HandleTrackerOptions{}.hinge_prediction;
bool knob_centre_model = ajar::stereo::HandleTrackerOptions{}.knob_centre_model;
double tile_step_fraction = ajar::stereo::HandleTrackerOptions{}.tile_step_fraction;
double reacquire_chroma_dist = ajar::stereo::HandleTrackerOptions{}.reacquire_chroma_dist;
double max_image_axis_change = ajar::stereo::HandleTrackerOptions{}.max_image_axis_change_rad;
double image_axis_growth = ajar::stereo::HandleTrackerOptions{}.image_axis_growth_rad_per_frame;
double hinge_max_radius_change = ajar::stereo::HandleTrackerOptions{}.hinge_max_radius_change_m;
int hinge_rate_span = ajar::stereo::HandleTrackerOptions{}.hinge_rate_max_span_frames;
double pair_retry_factor = ajar::stereo::HandleTrackerOptions{}.pair_retry_threshold_factor;
int pair_retry_steps = ajar::stereo::HandleTrackerOptions{}.pair_retry_steps;
double vertical_blob_axis_y = ajar::stereo::HandleTrackerOptions{}.vertical_blob_axis_y;
bool vertical_row_disparity = ajar::stereo::HandleTrackerOptions{}.vertical_row_disparity;
bool recentre_cut_blobs = ajar::stereo::HandleTrackerOptions{}.recentre_cut_blobs;
bool fragment_keeps_references = ajar::stereo::HandleTrackerOptions{}.fragment_keeps_references;
bool pair_retry_colour = ajar::stereo::HandleTrackerOptions{}.pair_retry_colour;
double gate_chroma_reject = ajar::stereo::HandleTrackerOptions{}.reacquire_gate_chroma_reject;
double max_length_factor = ajar::stereo::HandleTrackerOptions{}.max_length_factor;
bool require_far_end = ajar::stereo::HandleTrackerOptions{}.require_far_end;
double offset_min_chi2 = ajar::fusion::AdaptiveFusionOptions{}.offset_min_chi2;
double offset_correlation = ajar::fusion::AdaptiveFusionOptions{}.offset_correlation_frames;
double predicted_gate_area_factor = ajar::stereo::HandleTrackerOptions{}.predicted_gate_area_factor;
double gate_contrast_fraction = ajar::stereo::HandleTrackerOptions{}.reacquire_gate_contrast_fraction;
double gate_chroma = ajar::stereo::HandleTrackerOptions{}.reacquire_gate_chroma;
int fusion_draws = 20;
std::string init_mode = "truth";  // how ajar's tracker starts: truth box | detect | blob
std::string init_model = "models/handle_detector.onnx";
double midpoint_model_sigma_m = ajar::stereo::StereoPipelineOptions{}.midpoint_model_sigma_m;
double seq_min_distance = 1.2;  // SequenceOptions::min_camera_distance_m of the tracker sequences (development: closer cameras)
std::vector<std::uint64_t> seeds = {9104, 9106, 9110};

/// One tracker sequence's frames: rendered, or read from $STEREO_EVAL_CACHE (development only:
/// rendered images + truth lines kept on disk so a rerun skips the renderer; the same frames as
/// RenderSynthFrame: lossless PNG, ajar/1 truth).
std::vector<ajar::synth::SynthFrame> RenderSequence(const ajar::synth::SynthOptions& opt, const ajar::synth::SynthRig& srig,
                                                    std::uint64_t seed, int ss) {
  std::vector<ajar::synth::SynthFrame> seq;
  seq.reserve(frames);
  // STEREO_EVAL_CACHE=DIR (development only): rendered images + truth lines kept on disk so a
  // rerun skips the renderer; the same frames as RenderSynthFrame (lossless PNG, ajar/1 truth).
  const char* cache_env = std::getenv("STEREO_EVAL_CACHE");
  for (int f = 0; f < frames; ++f) {
    if (!cache_env) {
      seq.push_back(ajar::synth::RenderSynthFrame(opt, srig, f));
      continue;
    }
    const fs::path base = fs::path(cache_env) / (std::to_string(seed) + "_" + std::to_string(ss) + "_" + std::to_string(frames) +
                                                         (seq_min_distance != 1.2 ? "_d" + std::to_string(seq_min_distance) : "")) /
                        std::to_string(f);
    if (fs::exists(base.string() + "_truth.json")) {
      ajar::synth::SynthFrame fr;
      fr.index = f;
      fr.left.bgr = cv::imread(base.string() + "_l.png", cv::IMREAD_COLOR);
      fr.right.emplace();
      fr.right->bgr = cv::imread(base.string() + "_r.png", cv::IMREAD_COLOR);
      std::ifstream in(base.string() + "_truth.json");
      const nlohmann::ordered_json j = nlohmann::ordered_json::parse(in);
      fr.truth = ajar::FrameFromJson(j.at("truth"));
      for (const auto& e : j.at("events")) fr.scene.events.push_back(e.get<std::string>());
      seq.push_back(std::move(fr));
      continue;
    }
    seq.push_back(ajar::synth::RenderSynthFrame(opt, srig, f));
    fs::create_directories(base.parent_path());
    cv::imwrite(base.string() + "_l.png", seq.back().left.bgr);
    cv::imwrite(base.string() + "_r.png", seq.back().right->bgr);
    nlohmann::ordered_json j;
    j["truth"] = ajar::ToJson(seq.back().truth);
    j["events"] = seq.back().scene.events;
    std::ofstream(base.string() + "_truth.json") << j.dump();
  }
  return seq;
}

/// The pipeline options of one sequence: the tracker options given on the command line, the
/// handle kind and hinge side from the scene model (as a user gives `ajar track --handle`,
/// `--hinge`), and the model offset tip → M_p (ARMAR takes it from the world model).
ajar::stereo::StereoPipelineOptions EvalPipelineOptions(const Truth& t0, const ajar::synth::SynthFrame& first) {
  ajar::stereo::StereoPipelineOptions po;
  if (pixel_sigma >= 0) po.tracker.pixel_sigma_px = pixel_sigma;
  po.tracker.reacquire_by_colour = reacquire_by_colour;
  po.tracker.reacquire_gate_spread_factor = gate_spread_factor;
  po.tracker.gated_sigma_m = gated_sigma_m;
  po.tracker.gated_axial_length_fraction = gated_axial_fraction;
  po.tracker.power.half_contrast_boundary_only = half_contrast_boundary_only;
  po.tracker.power.hysteresis_low_ratio = hysteresis_low_ratio;
  po.tracker.motion_gate_radius_m = motion_gate_radius_m;
  po.tracker.reacquire_colour_dist = reacquire_colour_dist;
  po.tracker.reacquire_area_factor = reacquire_area_factor;
  po.tracker.learn_area_factor = learn_area_factor;
  po.tracker.learn_colour_dist = learn_colour_dist;
  po.tracker.learn_relearn_frames = learn_relearn_frames;
  po.tracker.hinge_prediction = hinge_prediction;
  po.tracker.knob_centre_model = knob_centre_model;
  po.tracker.tile_step_fraction = tile_step_fraction;
  po.tracker.reacquire_chroma_dist = reacquire_chroma_dist;
  po.tracker.max_image_axis_change_rad = max_image_axis_change;
  po.tracker.image_axis_growth_rad_per_frame = image_axis_growth;
  po.tracker.hinge_max_radius_change_m = hinge_max_radius_change;
  po.tracker.hinge_rate_max_span_frames = hinge_rate_span;
  po.tracker.pair_retry_threshold_factor = pair_retry_factor;
  po.tracker.pair_retry_steps = pair_retry_steps;
  po.tracker.recentre_cut_blobs = recentre_cut_blobs;
  po.tracker.fragment_keeps_references = fragment_keeps_references;
  po.tracker.pair_retry_colour = pair_retry_colour;
  po.tracker.reacquire_gate_chroma_reject = gate_chroma_reject;
  po.tracker.max_length_factor = max_length_factor;
  po.tracker.require_far_end = require_far_end;
  po.tracker.predicted_gate_area_factor = predicted_gate_area_factor;
  po.tracker.vertical_blob_axis_y = vertical_blob_axis_y;
  po.tracker.reacquire_gate_contrast_fraction = gate_contrast_fraction;
  po.tracker.reacquire_gate_chroma = gate_chroma;
  po.midpoint_model_sigma_m = midpoint_model_sigma_m;
  if (roi_radius_m >= 0) {  // growth in proportion (40 px : 15 px per frame)
    po.tracker.roi_radius_m = roi_radius_m;
    po.tracker.roi_growth_m_per_frame = roi_radius_m * 15.0 / 40.0;
  }
  // The handle kind from the scene model, as a user gives `ajar track --handle` (the blob
  // rejection range of Eq. 3; before the ninth session every sequence ran with the lever range).
  ajar::stereo::SetHandleKind(po.tracker, t0.type);
  if (!vertical_row_disparity) po.tracker.vertical_row_disparity = false;  // --vertical-row-disparity 0 (after the kind's choice)
  po.axis.hinge = t0.hinge_side == "left" ? ajar::stereo::HingeSide::kLeft : ajar::stereo::HingeSide::kRight;
  // The model offset tip → M_p (ARMAR takes it from the world model; here from the scene model).
  const auto& tobj = first.truth.objects->front();
  if (tobj.ends && tobj.mp) po.tracker.midpoint_offset_m = ((*tobj.ends)[1] - *tobj.mp).norm();
  return po;
}

/// One sequence's tracker results (a row of the tracker table).
struct SeqRow {
  std::uint64_t seed;
  int ss = 1;
  std::vector<double> nees_measured, nees_predicted, nees_gated;  // gated: measured in view through the colour gate
  int n, measured = 0, predicted = 0, lost = 0;
  std::vector<double> ip_err, centre_err, mp_err, ms_roi, ms_all, tip_err;
  std::vector<double> extent_err;  // blob extent centre (midpoint of the ends) vs the truth box centre, px
  std::vector<double> mp_err_near;          // in-view measured frames with the handle ≤ 1.2 m from the camera
  std::vector<double> mp_err_hidden;        // predicted frames while a hand or a cover hides the handle, mm
  std::vector<Eigen::Vector3d> mp_ray_lat;  // (along the viewing ray, lateral horizontal, lateral vertical) error, mm
  // In-view frames: the true handle direction's angle to the viewing ray at M_p (degrees; 0 =
  // seen end-on) and the M_p error (mm; NaN when the frame is not measured).
  std::vector<std::pair<double, double>> view_angle_err;
  double dist_min = 1e9, dist_max = 0;      // camera–M_p distance over the frames, m
  std::string type;                         // handle type (scene truth)
  std::vector<int> reacq;
  std::vector<int> reacq3d;  // the same events, re-acquired with M_p within kReacquire3dM of the truth
  BaselineStats csrt, kcf, dot;
};

/// One sequence's fusion inputs and outputs (the fusion tables).
struct FusionRun {
  std::vector<double> vis, force, fused, gain, cov_plain, cov_gate, cov_adapt;
  std::vector<double> cov_offset, cov_offset_on_circle;  // the recommended fusion (adaptive scale + vision offset)
  std::vector<double> force_mean4, cov_gate_mean4;  // the previous force definition (mean of the last 4 samples)
  // The force origin on the hinge circle (HandFrameOptions::origin_on_circle, world-frame samples)
  // and the recommended fusion with it; frames whose origin came from the circle.
  std::vector<double> force_on_circle;
  int on_circle_frames = 0;
  std::vector<double> z_vis, z_force, z_fused;       // task-frame z against the true door normal, degrees
  // The force z from the hinge circle (HandFrameOptions::pull_from_circle) and the frames it came from the circle.
  std::vector<double> z_force_circle, z_force_normal;  // ... and turned into the door normal (front_point)
  int z_circle_frames = 0;
  // Fusion variants, keyed "vision covariance / force pull / gate" (see the orientation table).
  std::map<std::string, std::vector<double>> z_variant;
  std::vector<double> z_nees_np;  // vision z error² / normal_sigma_rad² (χ² with 2 dof when honest)
  // Hinge from the hand trajectory (FitCircle on world-frame hand samples up to a frame).
  struct CircleRow {
    int frame = 0, samples = 0;
    bool ok = false;
    std::string reason;
    double arc_deg = 0, dir_deg = 0, pos_mm = 0, radius_mm = 0, rms_mm = 0;
  };
  std::vector<CircleRow> circle;
  int rejected = 0;  // by the gate, recommended configuration (the vision frame as adjusted)
  // Repeated hand-noise draws (--fusion-draws): per draw, the run's summed force and recommended
  // fused errors (mm) over the same frames; the vision input is the same in every draw.
  std::vector<double> draw_force_sum, draw_fused_sum;
  std::vector<double> draw_adapt_sum, circle_adapt_sum;  // the adaptive vision scale (variant), same draws
  std::vector<double> draw_offset_sum, circle_offset_sum;  // the same + the vision offset estimate (variant)
  int draw_frames = 0;
  // The same draws for the still-frame model (world-frame samples, `--hand-model circle --swing
  // pull`): position sums over draw_frames; z sums over circle_z_frames[k].
  std::vector<double> circle_force_sum, circle_fused_sum, circle_zv_sum, circle_zf_sum, circle_zu_sum;
  std::vector<int> circle_z_frames;
};

/// What the steps share: the output folder, the report being written, the per-frame CSV, and the
/// tracker runs the tracker and fusion sections summarise.
struct EvalState {
  fs::path out;
  std::ostringstream md;
  std::ofstream csv;
  std::vector<int> ss_list;
  std::vector<SeqRow> rows;
  std::vector<double> plot_ours, plot_csrt, plot_kcf, plot_dot;
  std::vector<std::pair<std::uint64_t, FusionRun>> fusion_runs;
};

/// Step 1: the command line into the options above. Returns the exit code when the program should
/// stop (--help, a bad option), else -1.
int ParseArgs(int argc, char** argv) {
  CLI::App app{
      "Stereo evaluation (issue 6, DESIGN §6): the power-image handle tracker vs OpenCV CSRT/KCF and ViSP vpDot2\n"
      "on synthetic stereo door sequences with hand occlusion and covered cameras; the line-plane door axis vs\n"
      "image noise; vision/force task-frame fusion with a simulated noisy hand trajectory. Writes OUT_DIR/\n"
      "stereo_eval.md (the report section), track_frames.csv (one row per frame) and PNG plots.\n\n"
      "Examples:\n"
      "  ajar_eval_stereo out/eval/stereo                      # the evaluation seeds (as eval/run_stereo.sh)\n"
      "  ajar_eval_stereo /tmp/dev --seeds 101,1,7 --compare-supersample 0 --skip-axis 1   # development\n"
      "  ajar_eval_stereo /tmp/near --seq-min-distance 0.8      # cameras from 0.8 m\n"
      "Rendered sequences are cached in $STEREO_EVAL_CACHE when it is set.",
      "ajar_eval_stereo"};
  app.add_option("OUT_DIR", out_str, "Output folder (created)")->required();
  app.add_option("--frames", frames, "Frames per tracker sequence")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--seeds", seeds, "Sequence seeds (never the development seeds for reported figures)")
      ->delimiter(',')->capture_default_str();
  app.add_option("--axis-frames", axis_frames, "Frames per seed in the door-axis noise study")->capture_default_str();
  app.add_option("--supersample", supersample, "Rays per pixel side of the main rows (pixel-area integration)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--compare-supersample", compare_ss, "Rays per pixel side of the comparison rows (0 = none)")
      ->capture_default_str();
  app.add_option("--pixel-sigma", pixel_sigma, "Tracker pixel sigma, px (< 0: the tracker's default)")->capture_default_str();
  app.add_option("--skip-axis", skip_axis, "1: skip the door-axis noise study")->capture_default_str();
  app.add_option("--seq-min-distance", seq_min_distance, "Closest camera placement of the tracker sequences, m")
      ->capture_default_str();
  app.add_option("--reacquire-by-colour", reacquire_by_colour, "HandleTrackerOptions::reacquire_by_colour")
      ->capture_default_str();
  app.add_option("--gate-spread-factor", gate_spread_factor, "HandleTrackerOptions::reacquire_gate_spread_factor")
      ->capture_default_str();
  app.add_option("--gated-sigma-m", gated_sigma_m, "HandleTrackerOptions::gated_sigma_m, m")->capture_default_str();
  app.add_option("--gated-axial-fraction", gated_axial_fraction, "HandleTrackerOptions::gated_axial_length_fraction")
      ->capture_default_str();
  app.add_option("--half-contrast-boundary-only", half_contrast_boundary_only,
                 "PowerImageOptions::half_contrast_boundary_only")
      ->capture_default_str();
  app.add_option("--hysteresis-low-ratio", hysteresis_low_ratio, "PowerImageOptions::hysteresis_low_ratio (0 = off)")
      ->capture_default_str();
  app.add_option("--roi-radius-m", roi_radius_m, "ROI radius, m (< 0: the tracker's default; 0 = fixed pixel radius)")
      ->capture_default_str();
  app.add_option("--motion-gate-radius-m", motion_gate_radius_m, "HandleTrackerOptions::motion_gate_radius_m, m (0 = no motion bound)")
      ->capture_default_str();
  app.add_option("--reacquire-colour-dist", reacquire_colour_dist, "HandleTrackerOptions::reacquire_colour_dist, 8-bit levels")
      ->capture_default_str();
  app.add_option("--reacquire-area-factor", reacquire_area_factor, "HandleTrackerOptions::reacquire_area_factor")
      ->capture_default_str();
  app.add_option("--learn-area-factor", learn_area_factor, "HandleTrackerOptions::learn_area_factor (0 = learn from every measurement)")
      ->capture_default_str();
  app.add_option("--learn-colour-dist", learn_colour_dist, "HandleTrackerOptions::learn_colour_dist, 8-bit levels")
      ->capture_default_str();
  app.add_option("--learn-relearn-frames", learn_relearn_frames, "HandleTrackerOptions::learn_relearn_frames (0 = never)")
      ->capture_default_str();
  app.add_option("--tile-step-fraction", tile_step_fraction, "HandleTrackerOptions::tile_step_fraction")
      ->capture_default_str();
  app.add_option("--gate-contrast-fraction", gate_contrast_fraction, "HandleTrackerOptions::reacquire_gate_contrast_fraction (0 = off)")
      ->capture_default_str();
  app.add_option("--fusion-draws", fusion_draws, "Further hand-noise draws of the fusion study (expected errors; 0 = none)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--gate-chroma", gate_chroma, "HandleTrackerOptions::reacquire_gate_chroma (0 = off)")->capture_default_str();
  app.add_option("--reacquire-chroma-dist", reacquire_chroma_dist, "HandleTrackerOptions::reacquire_chroma_dist (0 = off)")
      ->capture_default_str();
  app.add_option("--max-image-axis-change", max_image_axis_change, "HandleTrackerOptions::max_image_axis_change_rad, radians (0 = off)")
      ->capture_default_str();
  app.add_option("--image-axis-growth", image_axis_growth, "HandleTrackerOptions::image_axis_growth_rad_per_frame, radians per frame")
      ->capture_default_str();
  app.add_option("--hinge-max-radius-change", hinge_max_radius_change, "HandleTrackerOptions::hinge_max_radius_change_m, m")
      ->capture_default_str();
  app.add_option("--hinge-rate-span", hinge_rate_span, "HandleTrackerOptions::hinge_rate_max_span_frames, frames (0 = the window only)")
      ->capture_default_str();
  app.add_option("--pair-retry-factor", pair_retry_factor, "HandleTrackerOptions::pair_retry_threshold_factor (>= 1)")->check(CLI::Range(1.0, 10.0));
  app.add_option("--pair-retry-steps", pair_retry_steps, "HandleTrackerOptions::pair_retry_steps (0 = off)")->check(CLI::Range(0, 10));
  app.add_option("--vertical-row-disparity", vertical_row_disparity, "HandleTrackerOptions::vertical_row_disparity (0 = off for every kind; 1 = SetHandleKind's choice: off for bars)")->capture_default_str();
  app.add_option("--predicted-gate-area-factor", predicted_gate_area_factor, "HandleTrackerOptions::predicted_gate_area_factor (0 = any)")
      ->check(CLI::Range(0.0, 100.0))->capture_default_str();
  app.add_option("--recentre-cut-blobs", recentre_cut_blobs, "HandleTrackerOptions::recentre_cut_blobs (0 = off)")->capture_default_str();
  app.add_option("--fragment-keeps-references", fragment_keeps_references, "HandleTrackerOptions::fragment_keeps_references (0 = off)")->capture_default_str();
  app.add_option("--pair-retry-colour", pair_retry_colour, "HandleTrackerOptions::pair_retry_colour (0 = off)")->capture_default_str();
  app.add_option("--gate-chroma-reject", gate_chroma_reject, "HandleTrackerOptions::reacquire_gate_chroma_reject (0 = off)")->capture_default_str();
  app.add_option("--max-length-factor", max_length_factor, "HandleTrackerOptions::max_length_factor (0 = off)")->capture_default_str();
  app.add_option("--require-far-end", require_far_end, "HandleTrackerOptions::require_far_end (0 = off)")->capture_default_str();
  app.add_option("--offset-min-chi2", offset_min_chi2, "AdaptiveFusionOptions::offset_min_chi2 of the vision-offset variant")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--offset-correlation", offset_correlation, "AdaptiveFusionOptions::offset_correlation_frames of the vision-offset variant")
      ->capture_default_str()->check(CLI::Range(1.0, 1e6));
  app.add_option("--vertical-blob-axis-y", vertical_blob_axis_y, "HandleTrackerOptions::vertical_blob_axis_y (> 1 = off)")->check(CLI::Range(0.0, 2.0));
  app.add_option("--init", init_mode,
                 "How ajar's tracker starts (the baselines always get the truth box): truth (frame 0's truth box) | "
                 "detect (the detector's best handle box on frame 0, as ajar track --init detect; blob when none) | "
                 "blob (the tracker's whole-image search)")
      ->check(CLI::IsMember({"truth", "detect", "blob"}))
      ->capture_default_str();
  app.add_option("--init-model", init_model, "Detector model for --init detect")->capture_default_str();
  app.add_option("--knob-centre-model", knob_centre_model, "HandleTrackerOptions::knob_centre_model (true | false)")
      ->capture_default_str();
  app.add_option("--hinge-prediction", hinge_prediction, "HandleTrackerOptions::hinge_prediction (true | false)")
      ->capture_default_str();
  app.add_option("--midpoint-model-sigma-m", midpoint_model_sigma_m, "StereoPipelineOptions::midpoint_model_sigma_m, m")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return -1;
}

/// Step 2: every tracker sequence (rays per pixel × seed): render (or read the cache), run ajar's
/// pipeline, its tracker alone for timing, CSRT, KCF and vpDot2, the fusion variants; one row each.
void RunTrackerSequences(EvalState& s) {
  // The shared state under the names the step used when it was part of main.
  fs::path& out = s.out;
  std::ostringstream& md = s.md;
  std::ofstream& csv = s.csv;
  std::vector<int>& ss_list = s.ss_list;
  std::vector<SeqRow>& rows = s.rows;
  std::vector<double> &plot_ours = s.plot_ours, &plot_csrt = s.plot_csrt, &plot_kcf = s.plot_kcf, &plot_dot = s.plot_dot;
  std::vector<std::pair<std::uint64_t, FusionRun>>& fusion_runs = s.fusion_runs;
  // ---------------------------------------------------------------- tracking
  md << "### Handle tracker (ARMAR power image) vs CSRT, KCF, vpDot2\n\n";
  md << "Synthetic door sequences (`--sequence`, stereo 640×480, f = 525 px, baseline 9 cm, camera placed 1.2–1.3 m (horizontally) from the "
        "closed handle by the sequence generator (it clamps `--min/max-distance` to ≥ 1.2 m), door opening to 52°, hand occluder over 12–30 % and both cameras covered over 40–55 % of the frames), "
        << frames << " frames each, seeds ";
  for (size_t i = 0; i < seeds.size(); ++i) md << (i ? ", " : "") << seeds[i];
  md << " (development used 101, 1, 7). All trackers start from the truth box / I_p of frame 0 on the same left images. "
        "ajar runs the StereoPipeline (tracker + door axis from the first 5 pairs, N_p, task frame; an unmeasured handle is predicted by turning it about that axis, HandleTrackerOptions::hinge_prediction) with the hinge side (Γ_R) "
        "and the model offset tip → M_p taken from the scene model (ARMAR takes both from its world model); its times are "
        "per stereo pair (both images) on the frames without the axis step, the baselines' per left image.\n\n";
  ss_list = {supersample};
  if (compare_ss > 0 && compare_ss != supersample) ss_list.push_back(compare_ss);
  for (int ss : ss_list)
  for (std::uint64_t seed : seeds) {
    const bool main_ss = ss == supersample;
    auto opt = SeqOptions(frames, seed, 0.7, 1.2, 1.5, true, ss);
    opt.sequence.min_camera_distance_m = seq_min_distance;
    const auto srig = ajar::synth::MakeSynthRig(opt);
    const std::vector<ajar::synth::SynthFrame> seq = RenderSequence(opt, srig, seed, ss);
    std::cerr << "seed " << seed << " (supersample " << ss << "): rendered " << frames << " frames\n";
    SeqRow row;
    row.seed = seed;
    row.ss = ss;
    row.n = frames;
    const Truth t0 = GetTruth(seq[0]);
    const ajar::stereo::StereoPipelineOptions po = EvalPipelineOptions(t0, seq[0]);
    const auto& tobj = seq[0].truth.objects->front();
    ajar::stereo::StereoPipeline pipeline(srig.rig, po);
    std::optional<ajar::Box2d> init_box;
    if (init_mode == "truth") {
      init_box = t0.box;
    } else if (init_mode == "detect") {
      ajar::DetectorOptions dopt;
      dopt.model_path = init_model;
      dopt.classes = {"handle"};
      ajar::Detector det(dopt);
      if (const auto best = ajar::BestDetection(det.Detect(seq[0].left.bgr).detections, "handle", 0.25)) init_box = best->box;
      std::cerr << "seed " << seed << ": init " << (init_box ? "from the detected box" : "blob (no handle detected on frame 0)") << "\n";
    }
    if (init_box) pipeline.InitBox(*init_box);
    // The same tracker alone, for its time per pair (the pipeline adds the axis step on some pairs).
    ajar::stereo::HandleTrackerOptions tto = po.tracker;
    tto.gamma_r_img = Eigen::Vector2d(t0.hinge_side == "left" ? -1.0 : 1.0, 0.0);
    ajar::stereo::HandleTracker timing_tracker(srig.rig, tto);
    if (init_box) timing_tracker.InitBox(*init_box);
    // Baselines.
    cv::Ptr<cv::Tracker> csrt = cv::TrackerCSRT::create(), kcf = cv::TrackerKCF::create();
    const cv::Rect box0(cvRound(t0.box.x), cvRound(t0.box.y), std::max(4, cvRound(t0.box.w)), std::max(4, cvRound(t0.box.h)));
    csrt->init(seq[0].left.bgr, box0);
    kcf->init(seq[0].left.bgr, box0);
    vpDot2 dot;
    dot.setGraphics(false);
    bool dot_ok = false;
    auto to_visp = [](const cv::Mat& bgr) {
      cv::Mat g;
      cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
      vpImage<unsigned char> I(g.rows, g.cols);
      std::memcpy(I.bitmap, g.data, g.total());
      return I;
    };
    {
      vpImage<unsigned char> I = to_visp(seq[0].left.bgr);
      // vpDot2 needs a seed pixel inside the blob: the darkest pixel of the truth box.
      cv::Mat g;
      cv::cvtColor(seq[0].left.bgr(box0 & cv::Rect(0, 0, 640, 480)), g, cv::COLOR_BGR2GRAY);
      cv::Point mn;
      cv::minMaxLoc(g, nullptr, nullptr, &mn, nullptr);
      try {
        dot.initTracking(I, vpImagePoint(box0.y + mn.y, box0.x + mn.x));
        dot_ok = true;
      } catch (...) {
        dot_ok = false;
      }
    }
    std::optional<int> event_end, event_end3d;
    bool visible_after_event = false;  // the handle was in view (visible > 0.5) since event_end
    bool prev_event = false;
    std::vector<ajar::fusion::TimedPosition> hand;
    std::mt19937 rng(static_cast<unsigned>(seed));
    ajar::fusion::AdaptiveFuser adaptive_fuser;  // the gated fusion + the innovation-based vision scale (variant)
    // The recommended fusion (ajar track --hand: VisionHandFusionOptions::adaptive_options): the
    // scale and the significant vision offset; one fuser per force model.
    // --offset-min-chi2 / --offset-correlation change every recommended fuser of the run.
    ajar::fusion::AdaptiveFusionOptions offset_options = ajar::fusion::VisionHandFusionOptions{}.adaptive_options;
    offset_options.offset_min_chi2 = offset_min_chi2;
    offset_options.offset_correlation_frames = offset_correlation;
    ajar::fusion::AdaptiveFuser offset_fuser(offset_options), offset_fuser_circle(offset_options);
    // Force/kinematic estimate (fusion::HandTaskFrameAt, the defaults of `ajar track --hand`): the
    // least-squares line through the last 8 hand samples at the frame's time, σ² (1/n + ...);
    // and the previous definition, the mean of the last 4 samples, σ²/n (it trails the moving
    // handle). The recommended fusion: covariances + χ² gate. One definition for the main draw
    // and the further draws.
    constexpr double kHandSigma = 0.008;
    auto hand_options = [] {  // the simulated hand's σ; no circle (only the hinge rows below fit it)
      ajar::fusion::HandFrameOptions ho;
      ho.hand_sigma_m = kHandSigma;
      ho.fit_circle = false;
      return ho;
    };
    auto force_estimate = [&](const std::vector<ajar::fusion::TimedPosition>& h) {
      return ajar::fusion::HandTaskFrameAt(h, h.back().t_s, hand_options()).pose;
    };
    auto force_estimate_mean4 = [&](const std::vector<ajar::fusion::TimedPosition>& h) {
      ajar::fusion::HandFrameOptions ho = hand_options();
      ho.origin = ajar::fusion::HandFrameOptions::Origin::kMean;
      ho.origin_samples = 4;
      return ajar::fusion::HandTaskFrameAt(h, h.back().t_s, ho).pose;
    };
    // World-frame hand samples (HandTaskFrameAt) for the frame seen by camera C = camera_from_world:
    // the options with gravity in the world frame; the still-frame model (`ajar track --hand-model
    // circle`: origin on the hinge circle, z from its tangent, turned into the normal when the
    // swing is given); and a hand frame moved into the camera (position, orientation and the
    // position covariance; the rotation block is isotropic, so it stays).
    auto world_hand_options = [&](const Eigen::Isometry3d& C) {
      ajar::fusion::HandFrameOptions ho = hand_options();
      ho.down = C.linear().transpose() * srig.rig.gravity_in_camera;
      return ho;
    };
    auto still_hand_options = [&](const Eigen::Isometry3d& C, ajar::fusion::HandFrameOptions::Swing swing) {
      ajar::fusion::HandFrameOptions ho = world_hand_options(C);
      ho.fit_circle = true;
      ho.circle_max_points = 200;
      ho.origin_on_circle = ho.pull_from_circle = true;
      ho.swing = swing;
      return ho;
    };
    auto to_camera = [](ajar::fusion::HandFrame h, const Eigen::Isometry3d& C) {
      h.pose.position = C * h.pose.position;
      h.pose.orientation = Eigen::Quaterniond(C.linear() * h.pose.orientation.toRotationMatrix());
      if (h.pose.covariance)
        h.pose.covariance->topLeftCorner<3, 3>() = C.linear() * h.pose.covariance->topLeftCorner<3, 3>() * C.linear().transpose();
      return h;
    };
    using Swing = ajar::fusion::HandFrameOptions::Swing;
    auto fuse_recommended = [](const ajar::PoseWithCovariance& v, const ajar::PoseWithCovariance& f) {
      ajar::fusion::FusionOptions fo;
      fo.use_covariance = true;
      fo.gate_chi2 = ajar::fusion::FusionOptions::kChi2Dof3Quantile99;
      return ajar::fusion::FuseTaskFrames(v, f, fo);
    };
    // Further hand-noise draws of the same run (their own generators, seeded from the seed).
    std::vector<std::vector<ajar::fusion::TimedPosition>> draw_hand(static_cast<size_t>(fusion_draws));
    std::vector<std::mt19937> draw_rng;
    std::vector<std::normal_distribution<double>> draw_n(static_cast<size_t>(fusion_draws), std::normal_distribution<double>(0.0, 0.008));
    for (int k = 0; k < fusion_draws; ++k) draw_rng.emplace_back(static_cast<unsigned>(seed * 1000 + k + 1));
    std::vector<std::vector<ajar::fusion::TimedPosition>> draw_hand_world(static_cast<size_t>(fusion_draws));
    std::vector<std::mt19937> draw_rng_world;
    std::vector<std::normal_distribution<double>> draw_n_world(static_cast<size_t>(fusion_draws), std::normal_distribution<double>(0.0, 0.008));
    for (int k = 0; k < fusion_draws; ++k) draw_rng_world.emplace_back(static_cast<unsigned>(seed * 1000 + 500 + k + 1));
    // One adaptive fuser per draw (it keeps a window of the run's disagreements).
    std::vector<ajar::fusion::AdaptiveFuser> draw_adapt(static_cast<size_t>(fusion_draws)), circle_adapt(static_cast<size_t>(fusion_draws));
    std::vector<ajar::fusion::AdaptiveFuser> draw_offset(static_cast<size_t>(fusion_draws), ajar::fusion::AdaptiveFuser(offset_options)),
        circle_offset(static_cast<size_t>(fusion_draws), ajar::fusion::AdaptiveFuser(offset_options));
    std::normal_distribution<double> hn(0.0, 0.008);
    // The same simulated hand in the world frame (a robot's kinematics gives base-frame positions;
    // the camera may drift over a sequence), its own generator: the hinge circle is fitted there.
    std::vector<ajar::fusion::TimedPosition> hand_world;
    std::mt19937 rng_world(static_cast<unsigned>(seed * 7 + 3));
    std::normal_distribution<double> hn_world(0.0, 0.008);  // its own: a distribution caches values between calls
    auto in_view_now = [&](int f) {
      const Truth t = GetTruth(seq[f]);
      return t.has && t.visible > 0.5 && !t.hand && !t.covered;
    };
    for (int f = 0; f < frames; ++f) {
      const Truth t = GetTruth(seq[f]);
      const bool event = t.hand || t.covered;
      if (prev_event && !event) {
        if (event_end && visible_after_event) row.reacq.push_back(kNeverReacquired);  // the previous one was never re-acquired
        if (event_end3d && visible_after_event) row.reacq3d.push_back(kNeverReacquired);
        event_end = f;
        event_end3d = f;
        visible_after_event = false;
      }
      prev_event = event;
      const auto a = Clock::now();
      const ajar::stereo::StereoFrame sf = pipeline.Update(seq[f].left.bgr, seq[f].right->bgr);
      const double ms = Ms(a, Clock::now());
      const ajar::stereo::HandleTrack& tr = sf.track;
      (void)ms;
      {
        const auto b = Clock::now();
        const ajar::stereo::HandleTrack tt = timing_tracker.Update(seq[f].left.bgr, seq[f].right->bgr);
        const double tms = Ms(b, Clock::now());
        row.ms_all.push_back(tms);
        if (tt.searched.radius_px > 0 && tt.status == "measured") row.ms_roi.push_back(tms);
      }
      if (std::getenv("STEREO_EVAL_DEBUG")) std::cerr << "F" << f << " " << tr.status << " " << tr.reason << " mp_err " << (tr.mp ? 1000 * (*tr.mp - t.mp).norm() : -1.0) << " vis " << t.visible << (sf.axis ? " axis" : "") << " tip3d_err " << (tr.far_end && seq[f].truth.objects->front().ends ? 1000 * (*tr.far_end - (*seq[f].truth.objects->front().ends)[1]).norm() : -1.0) << " ip3d_err " << (tr.ip ? 1000 * (*tr.ip - t.ip).norm() : -1.0) << " ax_err_deg " << (tr.handle_axis ? Deg(std::acos(std::clamp(tr.handle_axis->dot(t.axis), -1.0, 1.0))) : -1.0) << " r " << tr.searched.radius_px << " blobs";
      if (std::getenv("STEREO_EVAL_DEBUG")) {
        std::vector<ajar::stereo::PowerBlob> bs = tr.left_blobs;
        std::sort(bs.begin(), bs.end(), [&](const auto& a, const auto& b) { return (a.centroid - t.box_centre).norm() < (b.centroid - t.box_centre).norm(); });
        for (size_t k = 0; k < std::min<size_t>(3, bs.size()); ++k)
          std::cerr << " [" << bs[k].area_px << " " << bs[k].eigen_ratio << " " << bs[k].rejected_by << " c " << bs[k].centroid.transpose() << " col " << bs[k].mean_bgr.transpose() << "]";
        std::cerr << " truth " << t.box_centre.transpose();
        if (tr.left_blob >= 0 && tr.left_blob < static_cast<int>(tr.left_blobs.size())) {
          const auto& cb = tr.left_blobs[tr.left_blob];
          std::cerr << " chosen [" << cb.area_px << " " << cb.eigen_ratio << " c " << cb.centroid.transpose() << " ends " << cb.end_minus.transpose()
                    << " / " << cb.end_plus.transpose() << " col " << cb.mean_bgr.transpose() << "]";
        }
        if (const auto& te = seq[f].truth.objects->front().ends) {
          const auto a = srig.rig.left.Project((*te)[0]), b2 = srig.rig.left.Project((*te)[1]);
          if (a && b2) std::cerr << " truth ends " << a->transpose() << " / " << b2->transpose();
        }
        std::cerr << "\n";
        if (std::getenv("STEREO_EVAL_DEBUG_BLOBS")) {
          const ajar::stereo::SearchRegion rr{t.box_centre, std::atof(std::getenv("STEREO_EVAL_DEBUG_BLOBS"))};
          const auto bg = ajar::stereo::MedianColour(seq[f].left.bgr, ajar::stereo::SearchRegionRect(seq[f].left.bgr, rr));
          for (const auto& b : ajar::stereo::FindPowerBlobs(seq[f].left.bgr, rr, po.tracker.power, po.tracker.ranges, bg))
            if (b.area_px > 30) std::cerr << "   blob " << b.area_px << " ratio " << b.eigen_ratio << " rim " << b.rim_px << " '" << b.rejected_by << "' c " << b.centroid.transpose() << " col " << b.mean_bgr.transpose() << "\n";
        }
      }
      if (std::getenv("STEREO_EVAL_DEBUG") && f < 4 && tr.other_end_img && tr.far_end && tr.mp) {
        const auto& to2 = seq[f].truth.objects->front();
        std::cerr << "f" << f << " tip_img " << tr.other_end_img->transpose() << " truth " << srig.rig.left.Project((*to2.ends)[1])->transpose()
                  << " far3d " << tr.far_end->transpose() << " truth " << (*to2.ends)[1].transpose() << " mp " << tr.mp->transpose()
                  << " truth " << to2.mp->transpose() << " axis " << tr.handle_axis->transpose() << " truth " << to2.handle_axis->transpose()
                  << " np " << sf.normal_at_handle.value_or(Eigen::Vector3d::Zero()).transpose() << "\n";
      }
      if (tr.status == "measured" && in_view_now(f) && tr.other_end_img && tobj.ends) {
        if (const auto tip = srig.rig.left.Project((*seq[f].truth.objects->front().ends)[1]))
          row.tip_err.push_back((*tr.other_end_img - *tip).norm());
      }
      {
        const auto& to = seq[f].truth.objects->front();
        auto v3 = [&](const std::optional<Eigen::Vector3d>& v) {
          std::ostringstream o;
          if (v) o << std::setprecision(6) << v->x() << "," << v->y() << "," << v->z();
          else o << ",,";
          return o.str();
        };
        const Eigen::Matrix3d& C = tr.position_covariance;
        csv << ss << "," << seed << "," << f << "," << tr.status << "," << (t.has && t.visible > 0.5 && !(t.hand || t.covered)) << ","
            << t.visible << "," << to.type.value_or("") << "," << v3(to.mp) << "," << v3(tr.mp) << "," << std::setprecision(6)
            << C(0, 0) << "," << C(0, 1) << "," << C(0, 2) << "," << C(1, 1) << "," << C(1, 2) << "," << C(2, 2) << ","
            << v3(to.ends ? std::optional<Eigen::Vector3d>((*to.ends)[1]) : std::nullopt) << ","
            << v3(to.ends ? std::optional<Eigen::Vector3d>((*to.ends)[0]) : std::nullopt) << "," << v3(tr.far_end) << ","
            << v3(tr.ip) << "," << tr.vertical_bar << "," << tr.frames_unmeasured << ",\"" << tr.reason << "\",";
        auto v2 = [&](const std::optional<Eigen::Vector2d>& v) {
          std::ostringstream o;
          if (v) o << std::setprecision(7) << v->x() << "," << v->y();
          else o << ",";
          return o.str();
        };
        std::optional<Eigen::Vector2d> ttip, ttip_r, tip_r;
        if (to.ends) {
          ttip = srig.rig.left.Project((*to.ends)[1]);
          ttip_r = srig.rig.right->Project(*srig.rig.right_from_left * (*to.ends)[1]);
        }
        if (tr.far_end) tip_r = srig.rig.right->Project(*srig.rig.right_from_left * *tr.far_end);
        csv << v2(tr.other_end_img) << "," << v2(ttip) << "," << v2(tr.ip_img) << "," << v2(tip_r) << "," << v2(ttip_r) << ","
            << tr.far_end_radius_m << "," << v3(tr.handle_axis) << "," << v3(to.handle_axis);
        const Eigen::Matrix3d& FC = tr.far_end_covariance;
        csv << "," << FC(0, 0) << "," << FC(0, 1) << "," << FC(0, 2) << "," << FC(1, 1) << "," << FC(1, 2) << "," << FC(2, 2) << "," << tr.shape_sigma_m << ","
            << (to.mp ? to.mp->norm() : NAN) << "," << tr.colour_gated << "," << tr.length_change_m << "," << tr.gated_axial_sigma_m
            << "," << tr.gate_sigma_m;
        // The left blob nearest the truth box centre (diagnosis of frames where the handle is in view
        // but not measured: which rejection range, or none, kept it out).
        // The blob of `blobs` nearest `p` and its distance (nullptr when there is none).
        auto nearest = [](const std::vector<ajar::stereo::PowerBlob>& blobs, const std::optional<Eigen::Vector2d>& p) {
          std::pair<const ajar::stereo::PowerBlob*, double> best{nullptr, 1e9};
          if (p)
            for (const auto& b : blobs)
              if (const double dist = (b.centroid - *p).norm(); dist < best.second) best = {&b, dist};
          return best;
        };
        const auto [nb, nb_d] = nearest(tr.left_blobs, t.has ? std::optional<Eigen::Vector2d>(t.box_centre) : std::nullopt);
        csv << "," << tr.left_blobs.size();
        if (nb) csv << "," << nb_d << "," << nb->area_px << "," << nb->eigen_ratio << "," << nb->rim_px << "," << nb->accepted << "," << nb->rejected_by;
        else csv << ",,,,,,";
        // The right blob nearest the truth M_p projected into the right image (left/right pairing):
        // its row offset from the left one and the pair's area ratio.
        const auto [rb, rb_d] =
            nearest(tr.right_blobs, t.has ? srig.rig.right->Project(*srig.rig.right_from_left * t.mp) : std::nullopt);
        csv << "," << tr.right_blobs.size();
        if (rb) {
          csv << "," << rb_d << "," << rb->area_px << "," << rb->eigen_ratio << "," << rb->accepted << "," << rb->rejected_by << ",";
          if (nb) csv << rb->centroid.y() - nb->centroid.y() << "," << std::max(rb->area_px, nb->area_px) / std::max(1.0, std::min(rb->area_px, nb->area_px));
          else csv << ",";
        } else {
          csv << ",,,,,,,";
        }
        csv << "\n";
      }
      row.dist_min = std::min(row.dist_min, t.mp.norm());
      row.dist_max = std::max(row.dist_max, t.mp.norm());
      if (f == 0) row.type = seq[f].truth.objects->front().type.value_or("?");
      if (tr.status == "measured") ++row.measured;
      else if (tr.status == "predicted") ++row.predicted;
      else ++row.lost;
      if (event_end && !event && t.has && t.visible > 0.5) visible_after_event = true;
      // Re-acquired = measured on the handle: the tracked blob's extent centre (midpoint of its two
      // ends) inside the truth box grown by 10 px (a measurement on another blob does not count).
      const Eigen::Vector2d ext_c = tr.other_end_img ? Eigen::Vector2d(0.5 * (tr.ip_img + *tr.other_end_img)) : tr.ip_img;
      const bool on_handle = t.has && ext_c.x() >= t.box.x - 10 && ext_c.x() <= t.box.x + t.box.w + 10 &&
                             ext_c.y() >= t.box.y - 10 && ext_c.y() <= t.box.y + t.box.h + 10;
      if (event_end && tr.status == "measured" && t.visible > 0.5 && on_handle) {
        row.reacq.push_back(f - *event_end);
        event_end.reset();
      }
      if (event_end3d && tr.status == "measured" && t.visible > 0.5 && on_handle && tr.mp && (*tr.mp - t.mp).norm() < kReacquire3dM) {
        row.reacq3d.push_back(f - *event_end3d);
        event_end3d.reset();
      }
      if (f == frames - 1 && event_end && visible_after_event) row.reacq.push_back(kNeverReacquired);
      if (f == frames - 1 && event_end3d && visible_after_event) row.reacq3d.push_back(kNeverReacquired);
      const bool in_view = t.has && t.visible > 0.5 && !event;
      if (event && tr.status == "predicted" && tr.mp && t.mp.norm() > 0) row.mp_err_hidden.push_back(1000 * (*tr.mp - t.mp).norm());
      double e_ours = NAN, e_ours_ext = NAN;
      if (in_view && t.mp.norm() > 0 && t.axis.norm() > 0) {
        const double c = std::abs(t.axis.normalized().dot(t.mp.normalized()));
        row.view_angle_err.emplace_back(Deg(std::acos(std::min(1.0, c))),
                                        tr.status == "measured" && tr.mp ? 1000 * (*tr.mp - t.mp).norm() : NAN);
      }
      if (in_view && tr.status == "measured") {
        if (t.has_ip) row.ip_err.push_back((tr.ip_img - t.ip_img).norm());
        if (tr.left_blob >= 0) {
          const auto& lb = tr.left_blobs[tr.left_blob];
          e_ours = (lb.centroid - t.box_centre).norm();
          row.centre_err.push_back(e_ours);
          // The centre of the blob's extent along its main axis (midpoint of its two ends): the same
          // kind of point as a box centre (the power-weighted centroid of a lever + rosette is not).
          e_ours_ext = (0.5 * (lb.end_plus + lb.end_minus) - t.box_centre).norm();
          row.extent_err.push_back(e_ours_ext);
        }
        if (tr.mp) {
          row.mp_err.push_back(1000 * (*tr.mp - t.mp).norm());
          if (t.mp.norm() <= 1.2) row.mp_err_near.push_back(row.mp_err.back());
          // Components: along the viewing ray (depth from disparity) and across it (which point
          // of the handle is taken), the lateral one split into horizontal (camera x) and the rest.
          const Eigen::Vector3d e = 1000 * (*tr.mp - t.mp), u = t.mp.normalized();
          const Eigen::Vector3d h = (Eigen::Vector3d::UnitX() - u.x() * u).normalized(), w = u.cross(h);
          row.mp_ray_lat.push_back(Eigen::Vector3d(e.dot(u), e.dot(h), e.dot(w)));
        }
      }
      // Covariance consistency: NEES = eᵀ Σ⁻¹ e of M_p (χ²(3): mean 3, 95 % below 7.81).
      if (tr.mp && tr.position_covariance.trace() > 0 && t.has && t.visible > 0.0) {
        const Eigen::Vector3d e = *tr.mp - t.mp;
        const double nees = e.dot(tr.position_covariance.ldlt().solve(e));
        if (tr.status == "measured" && in_view) row.nees_measured.push_back(nees);
        if (tr.status == "measured" && in_view && tr.colour_gated) row.nees_gated.push_back(nees);
        else if (tr.status == "predicted") row.nees_predicted.push_back(nees);
      }
      if (main_ss) plot_ours.push_back(e_ours);
      // Baselines (frame 0 is the init frame).
      auto run_cv = [&](cv::Ptr<cv::Tracker>& trk, BaselineStats& st, std::vector<double>* plot) {
        if (f == 0) return;
        cv::Rect r;
        const auto b = Clock::now();
        const bool ok = trk->update(seq[f].left.bgr, r);
        st.ms.push_back(Ms(b, Clock::now()));
        ++st.frames;
        double e = NAN;
        if (!ok) ++st.lost;
        else {
          st.ms_ok.push_back(st.ms.back());
          st.area_px.push_back(static_cast<double>(r.area()));
        }
        if (ok && in_view) {
          e = (Eigen::Vector2d(r.x + 0.5 * r.width - 0.5, r.y + 0.5 * r.height - 0.5) - t.box_centre).norm();
          st.err_px.push_back(e);
          if (std::isfinite(e_ours)) {
            st.pair_ours_px.push_back(e_ours);
            st.pair_ours_ext_px.push_back(e_ours_ext);
            st.pair_base_px.push_back(e);
          }
        }
        if (plot && main_ss) plot->push_back(e);
      };
      if (f == 0 && main_ss) {
        plot_csrt.push_back(NAN);
        plot_kcf.push_back(NAN);
        plot_dot.push_back(NAN);
      }
      run_cv(csrt, row.csrt, &plot_csrt);
      run_cv(kcf, row.kcf, &plot_kcf);
      if (f > 0) {
        vpImage<unsigned char> I = to_visp(seq[f].left.bgr);
        double e = NAN;
        ++row.dot.frames;
        const auto b = Clock::now();
        bool ok = dot_ok;
        if (dot_ok) {
          try {
            dot.track(I);
          } catch (...) {
            ok = false;
          }
        }
        row.dot.ms.push_back(Ms(b, Clock::now()));
        if (ok) row.dot.ms_ok.push_back(row.dot.ms.back());
        if (!ok) ++row.dot.lost;
        else if (in_view) {
          e = (Eigen::Vector2d(dot.getCog().get_u(), dot.getCog().get_v()) - t.box_centre).norm();
          row.dot.err_px.push_back(e);
          if (std::isfinite(e_ours)) {
            row.dot.pair_ours_px.push_back(e_ours);
            row.dot.pair_ours_ext_px.push_back(e_ours_ext);
            row.dot.pair_base_px.push_back(e);
          }
        }
        if (main_ss) plot_dot.push_back(e);
      }
      // Fusion inputs: vision = tracker M_p; force = a noisy hand trajectory at the truth M_p.
      if (main_ss) {
        if (fusion_runs.empty() || fusion_runs.back().first != seed) fusion_runs.push_back({seed, FusionRun{}});
        FusionRun& fr = fusion_runs.back().second;
        const double ts = f / 15.0;
        hand.push_back({ts, t.mp + Eigen::Vector3d(hn(rng), hn(rng), hn(rng))});
        {
          const double wx = hn_world(rng_world), wy = hn_world(rng_world), wz = hn_world(rng_world);  // in this order
          hand_world.push_back({ts, CameraFromWorld(seq[f]).inverse() * t.mp + Eigen::Vector3d(wx, wy, wz)});
        }
        const ajar::PoseWithCovariance force = force_estimate(hand);
        ajar::PoseWithCovariance vision;
        if (tr.mp && t.visible > 0.0) {
          vision.position = *tr.mp;
          const auto fused = ajar::fusion::FuseTaskFrames(vision, force);
          // Covariance mode: vision's from the tracker (σ grows while predicted), force's from
          // HandTaskFrameAt.
          ajar::PoseWithCovariance vc = vision;
          vc.covariance = tr.Covariance();
          ajar::fusion::FusionOptions fo;
          fo.use_covariance = true;
          fo.gate_chi2 = 0;
          const auto f_plain = ajar::fusion::FuseTaskFrames(vc, force, fo);
          const auto f_gate = fuse_recommended(vc, force);
          const ajar::PoseWithCovariance force4 = force_estimate_mean4(hand);
          const auto f_gate4 = fuse_recommended(vc, force4);
          const auto f_offset = offset_fuser.Fuse(vc, force);
          if (f_offset.vision_rejected) ++fr.rejected;
          fr.cov_offset.push_back(1000 * (f_offset.pose.position - t.mp).norm());
          fr.force_mean4.push_back(1000 * (force4.position - t.mp).norm());
          fr.cov_gate_mean4.push_back(1000 * (f_gate4.pose.position - t.mp).norm());
          fr.cov_adapt.push_back(1000 * (adaptive_fuser.Fuse(vc, force).pose.position - t.mp).norm());
          fr.cov_plain.push_back(1000 * (f_plain.pose.position - t.mp).norm());
          fr.cov_gate.push_back(1000 * (f_gate.pose.position - t.mp).norm());
          // The still-frame model from the world-frame samples, in the camera (its position also
          // serves the orientation rows below: the swing changes only z).
          const Eigen::Isometry3d C = CameraFromWorld(seq[f]);
          const ajar::fusion::HandFrame hn = to_camera(ajar::fusion::HandTaskFrameAt(hand_world, ts, still_hand_options(C, Swing::kPull)), C);
          {
            // Position: the origin on the hinge circle, with the line force's rotation block.
            ajar::PoseWithCovariance fc = force;
            fc.position = hn.pose.position;
            fc.covariance->topLeftCorner<3, 3>() = hn.pose.covariance->topLeftCorner<3, 3>();
            fr.on_circle_frames += hn.origin_source == "circle";
            fr.force_on_circle.push_back(1000 * (fc.position - t.mp).norm());
            fr.cov_offset_on_circle.push_back(1000 * (offset_fuser_circle.Fuse(vc, fc).pose.position - t.mp).norm());
          }
          fr.vis.push_back(1000 * (vision.position - t.mp).norm());
          fr.force.push_back(1000 * (force.position - t.mp).norm());
          fr.fused.push_back(1000 * (fused.pose.position - t.mp).norm());
          fr.gain.push_back(fused.vision_gain);
          // Orientation: the task frame's z (vision: N_p; force: the pull direction, which for a door
          // is the leaf's normal at the handle; fused: FuseVisionAndHand with the recommended options)
          // against the true door normal at the handle, sign-free (degrees).
          if (sf.camera_from_task) {
            // The pull direction from the world-frame samples (a robot's kinematics gives it in its
            // base frame; in the camera frame a drifting camera would add its own motion), rotated
            // into the current camera frame.
            const ajar::fusion::HandFrame hf = to_camera(ajar::fusion::HandTaskFrameAt(hand_world, ts, world_hand_options(C)), C);
            ajar::PoseWithCovariance vt = ajar::PoseWithCovariance::FromIsometry(*sf.camera_from_task);
            vt.covariance = tr.Covariance();  // the tracker's isotropic σ (before the N_p covariance)
            ajar::PoseWithCovariance vn = *ajar::stereo::ToObjectResult(sf).task_frame;  // N_p covariance (StereoFrame::normal_sigma_rad)
            ajar::fusion::FusionOptions fro;
            fro.use_covariance = true;
            auto zerr = [&](const Eigen::Quaterniond& q) {
              return Deg(std::acos(std::min(1.0, std::abs(q.toRotationMatrix().col(2).dot(t.normal.normalized())))));
            };
            if (hf.has_orientation) {
              fr.z_vis.push_back(zerr(vt.orientation));
              fr.z_force.push_back(zerr(hf.pose.orientation));
              if (sf.normal_sigma_rad > 0) fr.z_nees_np.push_back(std::pow(zerr(vt.orientation) * M_PI / 180.0 / sf.normal_sigma_rad, 2));
              // The circle's tangent as it is (swing unknown), and turned into the door normal (hn:
              // HandFrameOptions::swing, these sequences' doors are pulled, as the robot that opens
              // them would know).
              const ajar::fusion::HandFrame hc = to_camera(ajar::fusion::HandTaskFrameAt(hand_world, ts, still_hand_options(C, Swing::kUnknown)), C);
              fr.z_circle_frames += hc.pull_source == "circle";
              fr.z_force_circle.push_back(zerr(hc.pose.orientation));
              fr.z_force_normal.push_back(zerr(hn.pose.orientation));
              for (const bool np_cov : {false, true})
                for (const int pull : {0, 1, 2})
                  for (const bool keep : {false, true}) {
                    ajar::fusion::FusionOptions fk = fro;
                    fk.gate_keeps_vision_orientation = keep;
                    const auto v = ajar::fusion::FuseVisionAndHand(np_cov ? vn : vt, true, pull == 0 ? hf : pull == 1 ? hc : hn, fk);
                    fr.z_variant[std::string(np_cov ? "N_p" : "tracker") + " / " +
                                 (pull == 0 ? "tangent" : pull == 1 ? "circle" : "circle → normal") + " / " +
                                 (keep ? "keeps orientation" : "drops frame")]
                        .push_back(zerr(v->pose.orientation));
                  }
              // Recommended: N_p's covariance, the circle turned into the normal, the gate keeping
              // vision's orientation (FusionOptions default).
              fr.z_fused.push_back(fr.z_variant.at("N_p / circle → normal / keeps orientation").back());
            }
          }
        }
        if (fr.draw_force_sum.size() != static_cast<size_t>(fusion_draws)) {
          const size_t nd = static_cast<size_t>(fusion_draws);
          fr.draw_force_sum.assign(nd, 0.0);
          fr.draw_fused_sum.assign(nd, 0.0);
          fr.draw_adapt_sum.assign(nd, 0.0);
          fr.circle_adapt_sum.assign(nd, 0.0);
          fr.draw_offset_sum.assign(nd, 0.0);
          fr.circle_offset_sum.assign(nd, 0.0);
          for (auto* v : {&fr.circle_force_sum, &fr.circle_fused_sum, &fr.circle_zv_sum, &fr.circle_zf_sum, &fr.circle_zu_sum}) v->assign(nd, 0.0);
          fr.circle_z_frames.assign(nd, 0);
        }
        const bool fusion_frame = tr.mp && t.visible > 0.0;
        for (int k = 0; k < fusion_draws; ++k) {
          auto& hk = draw_hand[static_cast<size_t>(k)];
          auto& gk = draw_rng[static_cast<size_t>(k)];
          auto& nk = draw_n[static_cast<size_t>(k)];
          const double nx = nk(gk), ny = nk(gk), nz = nk(gk);  // in this order (argument order is unspecified)
          hk.push_back({ts, t.mp + Eigen::Vector3d(nx, ny, nz)});
          if (!fusion_frame) continue;
          const ajar::PoseWithCovariance fk = force_estimate(hk);
          ajar::PoseWithCovariance vk;
          vk.position = *tr.mp;
          vk.covariance = tr.Covariance();
          const auto fg = fuse_recommended(vk, fk);
          fr.draw_force_sum[static_cast<size_t>(k)] += 1000 * (fk.position - t.mp).norm();
          fr.draw_fused_sum[static_cast<size_t>(k)] += 1000 * (fg.pose.position - t.mp).norm();
          fr.draw_adapt_sum[static_cast<size_t>(k)] += 1000 * (draw_adapt[static_cast<size_t>(k)].Fuse(vk, fk).pose.position - t.mp).norm();
          fr.draw_offset_sum[static_cast<size_t>(k)] += 1000 * (draw_offset[static_cast<size_t>(k)].Fuse(vk, fk).pose.position - t.mp).norm();
        }
        {
          // The still-frame model on world-frame draws (samples pushed on every frame, as above).
          const Eigen::Isometry3d C = CameraFromWorld(seq[f]);
          const ajar::fusion::HandFrameOptions hoc = still_hand_options(C, Swing::kPull);
          for (int k = 0; k < fusion_draws; ++k) {
            const size_t kk = static_cast<size_t>(k);
            auto& gk = draw_rng_world[kk];
            auto& nk = draw_n_world[kk];
            const double nx = nk(gk), ny = nk(gk), nz = nk(gk);
            draw_hand_world[kk].push_back({ts, C.inverse() * t.mp + Eigen::Vector3d(nx, ny, nz)});
            if (!fusion_frame) continue;
            const ajar::fusion::HandFrame hk = to_camera(ajar::fusion::HandTaskFrameAt(draw_hand_world[kk], ts, hoc), C);
            ajar::PoseWithCovariance vk;
            vk.position = *tr.mp;
            vk.covariance = tr.Covariance();
            fr.circle_force_sum[kk] += 1000 * (hk.pose.position - t.mp).norm();
            fr.circle_fused_sum[kk] += 1000 * (fuse_recommended(vk, hk.pose).pose.position - t.mp).norm();
            fr.circle_adapt_sum[kk] += 1000 * (circle_adapt[kk].Fuse(vk, hk.pose).pose.position - t.mp).norm();
            fr.circle_offset_sum[kk] += 1000 * (circle_offset[kk].Fuse(vk, hk.pose).pose.position - t.mp).norm();
            if (sf.camera_from_task && hk.has_orientation) {
              const ajar::PoseWithCovariance vn = *ajar::stereo::ToObjectResult(sf).task_frame;
              ajar::fusion::FusionOptions fro;
              fro.use_covariance = true;
              const auto fz = ajar::fusion::FuseVisionAndHand(vn, true, hk, fro);
              auto zerr = [&](const Eigen::Quaterniond& q) {
                return Deg(std::acos(std::min(1.0, std::abs(q.toRotationMatrix().col(2).dot(t.normal.normalized())))));
              };
              fr.circle_zv_sum[kk] += zerr(vn.orientation);
              fr.circle_zf_sum[kk] += zerr(hk.pose.orientation);
              fr.circle_zu_sum[kk] += zerr(fz->pose.orientation);
              ++fr.circle_z_frames[kk];
            }
          }
        }
        if (fusion_frame && fusion_draws > 0) ++fr.draw_frames;
      }
    }
    if (main_ss && !fusion_runs.empty() && fusion_runs.back().first == seed) {
      // Hinge from the trajectory after a third, two thirds and all of the sequence, against the
      // truth hinge (world frame; the hinge does not move).
      FusionRun& fr = fusion_runs.back().second;
      for (const int k : {frames / 3 - 1, 2 * frames / 3 - 1, frames - 1}) {
        ajar::fusion::HandFrameOptions ho = hand_options();
        ho.fit_circle = true;
        const Eigen::Isometry3d W = CameraFromWorld(seq[k]).inverse();
        ho.down = W.linear() * srig.rig.gravity_in_camera;
        const ajar::fusion::HandFrame h = ajar::fusion::HandTaskFrameAt(hand_world, k / 15.0, ho);
        FusionRun::CircleRow c;
        c.frame = k;
        c.samples = h.samples;
        const Truth tk = GetTruth(seq[k]);
        const ajar::stereo::Line3d truth_hinge{W * tk.hinge_point, (W.linear() * tk.hinge_dir).normalized()};
        if (h.circle) {
          c.ok = true;
          c.arc_deg = h.circle->arc_rad * 180.0 / M_PI;
          c.dir_deg = Deg(std::acos(std::min(1.0, std::abs(h.circle->axis.dot(truth_hinge.direction)))));
          const Eigen::Vector3d mp_w = W * tk.mp;
          c.pos_mm = 1000 * ajar::stereo::LineDistanceAt(truth_hinge, ajar::stereo::Line3d{h.circle->centre, h.circle->axis}, mp_w);
          const Eigen::Vector3d q = mp_w - truth_hinge.point;
          c.radius_mm = 1000 * (h.circle->radius_m - (q - q.dot(truth_hinge.direction) * truth_hinge.direction).norm());
          c.rms_mm = 1000 * h.circle->rms_m;
        } else {
          c.reason = h.circle_reason;
        }
        fr.circle.push_back(c);
      }
    }
    rows.push_back(std::move(row));
  }
}

/// Step 3: the tracker section of the report from the rows: the table, the M_p diagnosis, the
/// side-by-side comparison, the targets and the error plot.
void WriteTrackerSection(EvalState& s) {
  // The shared state under the names the step used when it was part of main.
  fs::path& out = s.out;
  std::ostringstream& md = s.md;
  std::vector<SeqRow>& rows = s.rows;
  std::vector<double> &plot_ours = s.plot_ours, &plot_csrt = s.plot_csrt, &plot_kcf = s.plot_kcf, &plot_dot = s.plot_dot;
  md << "| seed | rays/pixel | frames | measured / predicted / lost | I_p err px (median, p90) | far-end (tip) err px (median) | blob-centre err px (median) | "
        "M_p err mm (median, p90) | re-acquired after (frames) | ms/pair ROI (median) | ms/pair all (median) | M_p NEES measured (mean, median; in 95 %) | NEES predicted (mean, median; in 95 %) |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  auto nees_cell = [](const std::vector<double>& v) {
    if (v.empty()) return std::string("–");
    int in = 0;
    for (double x : v) in += x <= 7.815;
    return F(Mean(v), 2) + ", " + F(Median(v), 2) + "; " + F(100.0 * in / v.size(), 0) + " %";
  };
  std::vector<double> all_nm, all_np, all_ng;
  std::map<int, std::vector<double>> mp_by_ss;
  std::map<int, std::vector<int>> reacq_by_ss;
  std::vector<double> all_ip, all_c, all_mp, all_roi, all_csrt_e, all_kcf_e, all_dot_e, all_csrt_ms, all_kcf_ms, all_dot_ms;
  std::vector<double> all_ext;
  std::vector<int> all_reacq, all_reacq3d;
  std::string reacq3d_cells;
  int csrt_lost = 0, kcf_lost = 0, dot_lost = 0, base_frames = 0;
  BaselineStats agg_csrt, agg_kcf, agg_dot;  // the main rows' ms_ok / area / paired errors, all seeds
  auto append = [](BaselineStats& a, const BaselineStats& b) {
    a.ms_ok.insert(a.ms_ok.end(), b.ms_ok.begin(), b.ms_ok.end());
    a.area_px.insert(a.area_px.end(), b.area_px.begin(), b.area_px.end());
    a.pair_ours_px.insert(a.pair_ours_px.end(), b.pair_ours_px.begin(), b.pair_ours_px.end());
    a.pair_base_px.insert(a.pair_base_px.end(), b.pair_base_px.begin(), b.pair_base_px.end());
    a.pair_ours_ext_px.insert(a.pair_ours_ext_px.end(), b.pair_ours_ext_px.begin(), b.pair_ours_ext_px.end());
  };
  for (const auto& r : rows) {
    mp_by_ss[r.ss].insert(mp_by_ss[r.ss].end(), r.mp_err.begin(), r.mp_err.end());
    reacq_by_ss[r.ss].insert(reacq_by_ss[r.ss].end(), r.reacq.begin(), r.reacq.end());
    md << "| " << r.seed << " | " << r.ss << "×" << r.ss << " | " << r.n << " | " << r.measured << " / " << r.predicted << " / " << r.lost << " | "
       << F(Median(r.ip_err), 1) << ", " << F(P90(r.ip_err), 1) << " | " << F(Median(r.tip_err), 1) << " | " << F(Median(r.centre_err), 1) << " | "
       << F(Median(r.mp_err), 1) << ", " << F(P90(r.mp_err), 1) << " | " << ReacquireCell(r.reacq) << " | "
       << F(Median(r.ms_roi), 3) << " | " << F(Median(r.ms_all), 3) << " | " << nees_cell(r.nees_measured) << " | "
       << nees_cell(r.nees_predicted) << " |\n";
    if (r.ss != supersample) continue;  // the aggregates below: main rows only
    all_nm.insert(all_nm.end(), r.nees_measured.begin(), r.nees_measured.end());
    all_np.insert(all_np.end(), r.nees_predicted.begin(), r.nees_predicted.end());
    all_ng.insert(all_ng.end(), r.nees_gated.begin(), r.nees_gated.end());
    all_ip.insert(all_ip.end(), r.ip_err.begin(), r.ip_err.end());
    all_c.insert(all_c.end(), r.centre_err.begin(), r.centre_err.end());
    all_ext.insert(all_ext.end(), r.extent_err.begin(), r.extent_err.end());
    all_mp.insert(all_mp.end(), r.mp_err.begin(), r.mp_err.end());
    all_roi.insert(all_roi.end(), r.ms_roi.begin(), r.ms_roi.end());
    all_reacq.insert(all_reacq.end(), r.reacq.begin(), r.reacq.end());
    all_reacq3d.insert(all_reacq3d.end(), r.reacq3d.begin(), r.reacq3d.end());
    reacq3d_cells += (reacq3d_cells.empty() ? "" : "; ") + std::to_string(r.seed) + ": " + ReacquireCell(r.reacq3d);
    all_csrt_e.insert(all_csrt_e.end(), r.csrt.err_px.begin(), r.csrt.err_px.end());
    all_kcf_e.insert(all_kcf_e.end(), r.kcf.err_px.begin(), r.kcf.err_px.end());
    all_dot_e.insert(all_dot_e.end(), r.dot.err_px.begin(), r.dot.err_px.end());
    all_csrt_ms.insert(all_csrt_ms.end(), r.csrt.ms.begin(), r.csrt.ms.end());
    all_kcf_ms.insert(all_kcf_ms.end(), r.kcf.ms.begin(), r.kcf.ms.end());
    all_dot_ms.insert(all_dot_ms.end(), r.dot.ms.begin(), r.dot.ms.end());
    append(agg_csrt, r.csrt);
    append(agg_kcf, r.kcf);
    append(agg_dot, r.dot);
    csrt_lost += r.csrt.lost;
    kcf_lost += r.kcf.lost;
    dot_lost += r.dot.lost;
    base_frames += r.csrt.frames;
  }
  md << "\nRe-acquired after: frames from the end of each occlusion or cover to the first measurement on the handle "
        "(the tracked blob's extent centre inside the truth box grown by 10 px) with the handle visible (> 50 %); never = the handle was in view again but not measured before the next event or the end of the "
        "sequence (counted as a miss in the target line). The same events counted in 3D (the first such measurement with M_p "
        "within " << F(100 * kReacquire3dM, 0) << " cm of the truth; main rows): " << reacq3d_cells << "; within 2 frames: "
     << WithinTwoFrames(all_reacq3d) << ".\n";
  md << "\nRows with " << supersample << "×" << supersample << " rays per pixel are the main result (pixel-area "
        "integration, `--supersample " << supersample << "`); ";
  for (const auto& [k, v] : mp_by_ss) md << k << "×" << k << ": M_p median " << F(Median(v), 1) << " mm; ";
  {
    const ajar::stereo::StereoPipelineOptions dpo;
    md << "aggregates and baselines below use the main rows. M_p covariance (M_p = far end − offset · handle direction "
          "from N_p: the far end's, pixel σ "
       << (pixel_sigma >= 0 ? pixel_sigma : dpo.tracker.pixel_sigma_px)
       << " px per end coordinate propagated through the triangulation and the rim correction, + the shape term ("
       << dpo.tracker.shape_sigma_factor << " × the departure from the learned length and radius), + (offset · "
       << dpo.handle_axis_sigma_rad << " rad)² across the direction, + " << 1000 * dpo.midpoint_model_sigma_m
       << " mm isotropic; constants fitted on development seeds 101, 1, 7 only; predicted: + "
       << 1000 * dpo.tracker.sigma_growth_m_per_frame << " mm per frame): ";
  }
  const ajar::stereo::StereoPipelineOptions dpo_gate;
  md << ""
        "NEES over measured in-view frames mean " << F(Mean(all_nm), 2) << ", median " << F(Median(all_nm), 2) << " (χ²(3): 3, 2.37), " << nees_cell(all_nm).substr(nees_cell(all_nm).find("; ") + 2)
     << " inside the 95 % ellipsoid (χ²(3) ≤ 7.81); over predicted frames mean " << F(Mean(all_np), 2) << ", "
     << (all_np.empty() ? std::string("–") : nees_cell(all_np).substr(nees_cell(all_np).find("; ") + 2)) << " inside "
        "(consistent: mean 3, 95 %). Of the measured in-view frames, " << all_ng.size() << " came through the colour gate "
        "(HandleTrack::colour_gated; their covariance adds (" << dpo_gate.tracker.gated_axial_length_fraction << " × the learned length)² along the "
        "handle and (" << 1000 * dpo_gate.tracker.gated_sigma_m << " mm)² isotropic, fitted on development seeds only; this run "
     << gated_axial_fraction << " and " << 1000 * gated_sigma_m << " mm): NEES "
     << (all_ng.empty() ? std::string("–") : "mean " + F(Mean(all_ng), 2) + ", median " + F(Median(all_ng), 2) + ", " +
                                                 nees_cell(all_ng).substr(nees_cell(all_ng).find("; ") + 2) + " inside") << ".\n";
  // M_p diagnosis: bias vs noise per component, per seed (and handle type), and the frames ≤ 1.2 m.
  md << "\nM_p error on the measured in-view frames by component (mm; along the viewing ray = depth from disparity; "
        "across it = which point of the handle is taken, horizontal and vertical): mean (bias) ± standard deviation, "
        "and the median |error|; the target counts the frames with the handle ≤ 1.2 m from the camera:\n\n";
  md << "| seed | rays/pixel | handle | camera–M_p distance over the run (m) | frames | along the ray | across, horizontal | "
        "across, vertical | median |error| | frames ≤ 1.2 m | median |error| ≤ 1.2 m |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::map<int, std::vector<double>> near_by_ss;
  for (const auto& r : rows) {
    near_by_ss[r.ss].insert(near_by_ss[r.ss].end(), r.mp_err_near.begin(), r.mp_err_near.end());
    auto comp = [&](int k) {
      std::vector<double> v;
      for (const auto& q : r.mp_ray_lat) v.push_back(q[k]);
      const double m = Mean(v);
      double ss = 0;
      for (double x : v) ss += (x - m) * (x - m);
      return F(m, 1) + " ± " + F(v.size() > 1 ? std::sqrt(ss / (v.size() - 1)) : NAN, 1);
    };
    md << "| " << r.seed << " | " << r.ss << "×" << r.ss << " | " << r.type << " | " << F(r.dist_min, 2) << "–" << F(r.dist_max, 2)
       << " | " << r.mp_err.size() << " | " << comp(0) << " | " << comp(1) << " | " << comp(2) << " | " << F(Median(r.mp_err), 1)
       << " | " << r.mp_err_near.size() << " | " << F(Median(r.mp_err_near), 1) << " |\n";
  }
  md << "\nAll main rows: median " << F(Median(all_mp), 1) << " mm over " << all_mp.size() << " frames; ≤ 1.2 m: "
     << F(Median(near_by_ss[supersample]), 1) << " mm over " << near_by_ss[supersample].size() << " frames.\n";
  {
    // By view: a lever or bar seen end-on (its direction near the viewing ray, as a lever is once the
    // door has opened far enough) shows neither its length nor its far end's depth.
    md << "\nBy the handle's angle to the viewing ray (the true handle direction against the ray to M_p; 0° = seen "
          "end-on; main rows, in-view frames):\n\n| angle | in-view frames | measured | M_p error median / p90 (mm) | "
          "measured with M_p > 100 mm off |\n|---|---|---|---|---|\n";
    for (int b = 0; b < 90; b += 15) {
      int n = 0;
      std::vector<double> e;
      for (const auto& r : rows) {
        if (r.ss != supersample) continue;
        for (const auto& [a, err] : r.view_angle_err) {
          if (a < b || a >= b + 15) continue;
          ++n;
          if (std::isfinite(err)) e.push_back(err);
        }
      }
      if (n == 0) continue;
      md << "| " << b << "–" << b + 15 << "° | " << n << " | " << e.size() << " (" << F(100.0 * e.size() / n, 0) << " %) | "
         << (e.empty() ? std::string("–") : F(Median(e), 1) + " / " + F(P90(e), 1)) << " | "
         << std::count_if(e.begin(), e.end(), [](double x) { return x > 100; }) << " |\n";
    }
  }
  {
    // The prediction through the events (HandleTrackerOptions::hinge_prediction): its error where
    // nothing can be measured, per seed of the main rows.
    std::vector<double> hid;
    std::string per_seed;
    for (const auto& r : rows) {
      if (r.ss != supersample) continue;
      hid.insert(hid.end(), r.mp_err_hidden.begin(), r.mp_err_hidden.end());
      per_seed += (per_seed.empty() ? "" : ", ") + std::to_string(r.seed) + ": " + F(Median(r.mp_err_hidden), 1) + " / " +
                  F(P90(r.mp_err_hidden), 1) + " (" + std::to_string(r.mp_err_hidden.size()) + ")";
    }
    md << "\nPredicted M_p while a hand or the cover hides the handle (`predicted` frames during the events; hinge "
          "prediction " << (hinge_prediction ? "on" : "off") << ", HandleTrackerOptions::hinge_prediction): median "
       << F(Median(hid), 1) << " mm, p90 " << F(P90(hid), 1) << " mm over " << hid.size()
       << " frames; per seed median / p90 (frames): " << per_seed << ".\n";
  }
  md << "\nSide by side (all sequences; 2D centre error = tracked centre vs the truth box centre on in-view frames "
        "without an event; ajar: the chosen blob's power-weighted centroid, or the centre of its extent (midpoint of its two "
        "ends along the main axis: the same kind of point as a box centre), from a stereo pair). Each tracker's own median is over the frames "
        "it reports a position on, so a tracker that drops the hard frames looks better there; the paired column compares "
        "ajar and the baseline on the same frames (in-view, both report a position). Time: all frames, and only the frames "
        "where the baseline's update() still succeeds (a CSRT that has drifted onto a small patch gets cheaper):\n\n";
  md << "| tracker | 2D centre err px, own frames (median, p90) | in-view frames with a position | paired frames: ajar centroid / ajar extent centre / baseline 2D err px (median) | "
        "frames reported lost / failed | ms per frame, all (median) | ms per frame while update() succeeds (median) | box area px² (median) |\n"
        "|---|---|---|---|---|---|---|---|\n";
  const int in_view_ours = static_cast<int>(all_c.size());
  md << "| ajar HandleTracker (ROI, stereo pair) | " << F(Median(all_c), 1) << ", " << F(P90(all_c), 1) << " | " << in_view_ours << " | – | "
     << [&] { int l = 0; for (auto& r : rows) l += r.lost; return l; }() << " lost (predicted: "
     << [&] { int l = 0; for (auto& r : rows) l += r.predicted; return l; }() << ") | " << F(Median(all_roi), 3) << " | – | – |\n";
  md << "| ajar HandleTracker, blob extent centre | " << F(Median(all_ext), 1) << ", " << F(P90(all_ext), 1) << " | " << all_ext.size()
     << " | – | (same run) | – | – | – |\n";
  auto base_row = [&](const char* name, const std::vector<double>& e, const BaselineStats& a, int lost, const std::vector<double>& ms) {
    md << "| " << name << " | " << F(Median(e), 1) << ", " << F(P90(e), 1) << " | " << e.size() << " | " << F(Median(a.pair_ours_px), 1)
       << " / " << F(Median(a.pair_ours_ext_px), 1) << " / " << F(Median(a.pair_base_px), 1) << " (" << a.pair_base_px.size() << " frames) | " << lost << " / " << base_frames << " | "
       << F(Median(ms), 3) << " | " << F(Median(a.ms_ok), 3) << " | " << (a.area_px.empty() ? std::string("–") : F(Median(a.area_px), 0)) << " |\n";
  };
  base_row("OpenCV CSRT (left image)", all_csrt_e, agg_csrt, csrt_lost, all_csrt_ms);
  base_row("OpenCV KCF (left image)", all_kcf_e, agg_kcf, kcf_lost, all_kcf_ms);
  base_row("ViSP vpDot2 (left image)", all_dot_e, agg_dot, dot_lost, all_dot_ms);
  md << "\n";
  const double speedup = Median(all_csrt_ms) / Median(all_roi);
  const double speedup_ok = Median(agg_csrt.ms_ok) / Median(all_roi);
  const bool err_ok = Median(agg_csrt.pair_ours_ext_px) <= Median(agg_csrt.pair_base_px);
  md << "Targets: median ≤ 1 ms per pair in ROI mode: **" << F(Median(all_roi), 3) << " ms** ("
     << (Median(all_roi) <= 1.0 ? "met" : "missed") << "); ≥ 10× faster than CSRT: **" << F(speedup_ok, 1)
     << "×** over the frames CSRT still tracks (" << (speedup_ok >= 10 ? "met" : "missed") << "; over all frames " << F(speedup, 1)
     << "×, with the frames where CSRT's update() fails, which returns early once it has lost the target: " << csrt_lost << " of "
     << base_frames << " frames; the Google Benchmark below times both on one fixed tracked input), with "
     << (err_ok ? "lower or equal" : "higher") << " 2D error on the same frames (box-centre-like points: ajar's extent centre "
     << F(Median(agg_csrt.pair_ours_ext_px), 1) << " vs CSRT's box centre " << F(Median(agg_csrt.pair_base_px), 1)
     << " px; ajar's centroid " << F(Median(agg_csrt.pair_ours_px), 1) << " px; own frames: extent centre " << F(Median(all_ext), 1)
     << ", centroid " << F(Median(all_c), 1) << " vs " << F(Median(all_csrt_e), 1) << " px); re-acquired within 2 frames: **" << WithinTwoFrames(all_reacq)
     << "** events (in 3D, M_p within " << F(100 * kReacquire3dM, 0) << " cm: " << WithinTwoFrames(all_reacq3d) << "); in-view M_p error ≤ 10 mm at ≤ 1.2 m: median **" << F(Median(near_by_ss[supersample]), 1) << " mm** over "
     << near_by_ss[supersample].size() << " frames ≤ 1.2 m ("
     << (near_by_ss[supersample].empty() ? "not evaluable on these sequences: no measured in-view frame ≤ 1.2 m"
                                          : (Median(near_by_ss[supersample]) <= 10 ? "met" : "missed"))
     << "; all in-view frames, " << [&] {
          double lo = 1e9, hi = 0;
          for (const auto& r : rows) lo = std::min(lo, r.dist_min), hi = std::max(hi, r.dist_max);
          return F(lo, 2) + "–" + F(hi, 2);
        }() << " m: "
     << F(Median(all_mp), 1) << " mm). I_p error vs truth median " << F(Median(all_ip), 1)
     << " px: the truth I_p is the lever's latch-side end, while ARMAR's I_p is the blob's farthest pixel, which "
        "includes the rosette (larger than the lever) — a definitional offset of about the rosette-minus-lever radius.\n\n";
  Plot(out / "tracking_error.png", "frame (seed " + std::to_string(seeds.front()) + ")", "2D centre error px",
       {{"ajar", std::vector<double>(plot_ours.begin(), plot_ours.begin() + frames)},
        {"CSRT", std::vector<double>(plot_csrt.begin(), plot_csrt.begin() + frames)},
        {"KCF", std::vector<double>(plot_kcf.begin(), plot_kcf.begin() + frames)},
        {"vpDot2", std::vector<double>(plot_dot.begin(), plot_dot.begin() + frames)}},
       40.0);
  md << "![tracking error](figures/stereo_tracking_error.png)\n\n";

}

/// Step 4: the door-axis noise study (line planes vs image noise) and its section.
void RunAxisStudy(EvalState& s) {
  // The shared state under the names the step used when it was part of main.
  std::ostringstream& md = s.md;
  std::vector<int>& ss_list = s.ss_list;
  std::vector<SeqRow>& rows = s.rows;
  // ---------------------------------------------------------------- axis
  md << "### Door axis (line planes) vs image noise\n\n";
  md << "Door sequences without events, camera 1.4–1.6 m from the handle, first " << axis_frames
     << " frames of each of the seeds above (door 0–" << "few degrees open), EstimateDoorAxis on each pair with the handle "
        "(I_p = M_p, image area) from the truth and the hinge side auto, so the axis step is measured alone. Errors: hinge direction (°), hinge position = distance between the estimated and the true "
        "axis at handle height (mm), N_p vs the door's face normal (°), time of EstimateDoorAxis per pair.\n\n";
  md << "| image noise σ (levels) | rays/pixel | pairs | axis found (hinge side correct) | direction err ° (median, p90) | position err mm (median, p90) | "
        "N_p err ° (median, p90) | ms/pair (median) |\n|---|---|---|---|---|---|---|---|\n";
  for (int ss : ss_list)
  for (double noise : {0.5, 1.5, 3.0, 5.0}) {
    if (skip_axis) break;
    if (ss != supersample && noise != 1.5) continue;  // the comparison: the default noise only
    std::vector<double> de, pe, ne, ms;
    int pairs = 0, found = 0, sides = 0;
    for (std::uint64_t seed : seeds) {
      const auto opt = SeqOptions(std::max(axis_frames, 10) * 10, seed, 1.4, 1.6, noise, false, ss);
      const auto srig = ajar::synth::MakeSynthRig(opt);
      for (int f = 0; f < axis_frames; ++f) {
        const auto fr = ajar::synth::RenderSynthFrame(opt, srig, f);
        const Truth t = GetTruth(fr);
        // The handle from the truth (I_p and its image area), so this measures the axis step alone.
        ajar::stereo::HandleObservation h;
        h.ip_img = t.box_centre;
        h.ip = t.mp;
        h.exclusion_radius_px = 0.5 * std::hypot(t.box.w, t.box.h);
        const auto a = Clock::now();
        const ajar::stereo::DoorAxis ax = ajar::stereo::EstimateDoorAxis(srig.rig, fr.left.bgr, fr.right->bgr, h);
        ms.push_back(Ms(a, Clock::now()));
        ++pairs;
        if (!ax.ok) {
          std::cerr << "axis seed " << seed << " frame " << f << ": " << ax.reason << "\n";
          continue;
        }
        ++found;
        de.push_back(Deg(ajar::stereo::LineAngle(ax.axis.direction, t.hinge_dir)));
        pe.push_back(1000 * ajar::stereo::LineDistanceAt(Line3d{t.hinge_point, t.hinge_dir}, ax.axis, t.hinge_point));
        if (ax.normal_at_handle) ne.push_back(Deg(std::acos(std::clamp(ax.normal_at_handle->dot(t.normal), -1.0, 1.0))));
        sides += (ax.hinge_side == t.hinge_side);
      }
    }
    md << "| " << F(noise, 1) << " | " << ss << "×" << ss << " | " << pairs << " | " << found << " (" << sides << ") | " << F(Median(de), 2) << ", " << F(P90(de), 2) << " | "
       << F(Median(pe), 1) << ", " << F(P90(pe), 1) << " | " << F(Median(ne), 2) << ", " << F(P90(ne), 2) << " | "
       << F(Median(ms), 1) << " |\n";
    std::cerr << "axis noise " << noise << " supersample " << ss << " done\n";
  }
  md << "\n(ms: EstimateDoorAxis = line detection in both images + matching + planes + selection + N_p.) "
        "Targets at the default noise 1.5: direction ≤ 1°, position ≤ 10 mm at 1.5 m, N_p ≤ 1.5°, ≤ 50 ms per pair.\n\n"
        "Position: the hinge lies 2.0–2.2 m from the camera here (the handle at 1.5 m), where one pixel of disparity is "
        "≈ 0.1 m of depth. With one ray per pixel (rows 1×1) a vertical edge is a step at a pixel boundary (x.5) in both "
        "views, whatever its true sub-pixel position (development seed 101, frame 0: disparity error 0.65 px, 62 mm); "
        "the main rows render with pixel-area integration (" << supersample << "×" << supersample << " rays per pixel, "
        "adaptive on edges; `RenderOptions::supersample`), so the edge pixels hold the coverage.\n\n";

}

/// Step 5: the vision/force fusion section from the runs of step 2: position and orientation
/// errors, the variants, the hinge from the hand trajectory, and the plots.
void WriteFusionSection(EvalState& s) {
  // The shared state under the names the step used when it was part of main.
  fs::path& out = s.out;
  std::ostringstream& md = s.md;
  std::vector<SeqRow>& rows = s.rows;
  std::vector<std::pair<std::uint64_t, FusionRun>>& fusion_runs = s.fusion_runs;
  // ---------------------------------------------------------------- fusion
  md << "### Vision/force task-frame fusion (ARMAR §IV-E)\n\n";
  md << "Each seed: vision = the tracker's M_p (measured or predicted); force = a simulated hand "
        "trajectory (truth M_p + 8 mm Gaussian noise per sample, 15 Hz) made into a force frame by `fusion::HandTaskFrameAt` "
        "(the least-squares line through the last 8 samples at the frame's time, as `ajar track --hand`); fused with V_g "
        "(ARMAR: 1 below 35 mm disagreement, 0 above 70 mm) or by covariances (option). Position errors vs the truth M_p "
        "over the frames where the handle is at least partly visible, mm (mean / median / p90):\n\n";
  md << "| seed | frames | vision | force (trajectory) | fused V_g (ARMAR) | covariance, no gate | covariance + χ² gate | "
        "covariance + gate + adaptive vision scale | **covariance + gate + adaptive scale + vision offset (recommended)** | "
        "vision rejected by the gate (recommended) | recommended below both inputs (mean) | "
        "previous force definition (mean of the last 4 samples): force / covariance + χ² gate | force origin on the hinge circle: "
        "force / recommended (frames from the circle) | on the circle: recommended below both |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  auto mmp = [](const std::vector<double>& v) {
    return F(Mean(v), 1) + " / " + F(Median(v), 1) + " / " + F(P90(v), 1);
  };
  for (const auto& [sd, fr] : fusion_runs) {
    const bool below = Mean(fr.cov_offset) < Mean(fr.vis) && Mean(fr.cov_offset) < Mean(fr.force);
    md << "| " << sd << " | " << fr.vis.size() << " | " << mmp(fr.vis) << " | " << mmp(fr.force) << " | " << mmp(fr.fused)
       << " | " << mmp(fr.cov_plain) << " | " << mmp(fr.cov_gate) << " | " << mmp(fr.cov_adapt) << " | " << mmp(fr.cov_offset) << " | " << fr.rejected
       << " | " << (below ? "yes" : "no") << " | " << F(Mean(fr.force_mean4), 1) << " / " << F(Mean(fr.cov_gate_mean4), 1) << " | "
       << F(Mean(fr.force_on_circle), 1) << " / " << F(Mean(fr.cov_offset_on_circle), 1) << " (" << fr.on_circle_frames << ") | "
       << (Mean(fr.cov_offset_on_circle) < Mean(fr.vis) && Mean(fr.cov_offset_on_circle) < Mean(fr.force_on_circle) ? "yes" : "no") << " |\n";
  }
  if (fusion_draws > 0) {
    // Mean over the draws (min–max).
    auto mm = [](const std::vector<double>& v, int d) {
      return v.empty() ? std::string("–")
                       : F(Mean(v), d) + " (" + F(*std::min_element(v.begin(), v.end()), d) + "–" + F(*std::max_element(v.begin(), v.end()), d) + ")";
    };
    md << "\nThe same runs with " << fusion_draws << " further draws of the hand noise (the vision input unchanged; "
          "the table above is one draw): mean error over the run, averaged over the draws, and the draws in which the "
          "fused frame is below both inputs (mean), for the covariance + χ² gate, that + the adaptive vision scale, and the "
          "recommended fusion (the scale and the significant vision offset; `fusion::AdaptiveFuser`, one per draw):\n\n";
    md << "| seed | frames | vision | force, mean over draws (min–max) | covariance + χ² gate, mean over draws (min–max) | draws below both inputs | "
          "adaptive scale, mean over draws (min–max) | draws below both inputs | **recommended (adaptive scale + vision offset), mean over draws (min–max)** | draws below both inputs |\n";
    md << "|---|---|---|---|---|---|---|---|---|---|\n";
    int seeds_below = 0, seeds_below_adapt = 0, seeds_below_offset = 0;
    for (const auto& [sd, fr] : fusion_runs) {
      if (fr.draw_frames == 0) continue;
      std::vector<double> fm, um, am, om;
      int below = 0, below_adapt = 0, below_offset = 0;
      for (size_t k = 0; k < fr.draw_force_sum.size(); ++k) {
        fm.push_back(fr.draw_force_sum[k] / fr.draw_frames);
        um.push_back(fr.draw_fused_sum[k] / fr.draw_frames);
        am.push_back(fr.draw_adapt_sum[k] / fr.draw_frames);
        om.push_back(fr.draw_offset_sum[k] / fr.draw_frames);
        below_offset += om.back() < fm.back() && om.back() < Mean(fr.vis);
        below += um.back() < fm.back() && um.back() < Mean(fr.vis);
        below_adapt += am.back() < fm.back() && am.back() < Mean(fr.vis);
      }
      seeds_below += Mean(um) < Mean(fm) && Mean(um) < Mean(fr.vis);
      seeds_below_adapt += Mean(am) < Mean(fm) && Mean(am) < Mean(fr.vis);
      seeds_below_offset += Mean(om) < Mean(fm) && Mean(om) < Mean(fr.vis);
      md << "| " << sd << " | " << fr.draw_frames << " | " << F(Mean(fr.vis), 1) << " | " << mm(fm, 1) << " | " << mm(um, 1) << " | "
         << below << " of " << fm.size() << " | " << mm(am, 1) << " | " << below_adapt << " of " << am.size() << " | " << mm(om, 1)
         << " | " << below_offset << " of " << om.size() << " |\n";
    }
    md << "\nRecommended below both inputs in the mean over the draws: " << seeds_below_offset << " of " << fusion_runs.size()
       << " seeds (covariance + χ² gate: " << seeds_below << "; + adaptive scale: " << seeds_below_adapt << ").\n";
    md << "\nThe still-frame model (`ajar track --hand-model circle --swing pull`: the force origin moved onto the hinge "
          "circle and z from its tangent turned into the door normal; world-frame samples, their own " << fusion_draws
       << " draws; vision with N_p's covariance for the orientation): mean over the draws (min–max), and the draws in "
          "which the fused frame is below both inputs (mean over the run):\n\n";
    md << "| seed | position: force mm | position: covariance + χ² gate mm | draws below both | position: + adaptive scale mm | draws below both | "
          "position: **recommended** mm | draws below both | z: vision ° | z: force ° | z: **fused** ° | draws below both |\n";
    md << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    int pos_seeds = 0, pos_seeds_adapt = 0, pos_seeds_offset = 0, z_seeds = 0;
    for (const auto& [sd, fr] : fusion_runs) {
      if (fr.draw_frames == 0) continue;
      std::vector<double> pf, pu, pa, po, zv, zf, zu;
      int pb = 0, pab = 0, pob = 0, zb = 0;
      for (size_t k = 0; k < fr.circle_force_sum.size(); ++k) {
        pf.push_back(fr.circle_force_sum[k] / fr.draw_frames);
        pu.push_back(fr.circle_fused_sum[k] / fr.draw_frames);
        pa.push_back(fr.circle_adapt_sum[k] / fr.draw_frames);
        pb += pu.back() < pf.back() && pu.back() < Mean(fr.vis);
        pab += pa.back() < pf.back() && pa.back() < Mean(fr.vis);
        po.push_back(fr.circle_offset_sum[k] / fr.draw_frames);
        pob += po.back() < pf.back() && po.back() < Mean(fr.vis);
        if (fr.circle_z_frames[k] == 0) continue;
        zv.push_back(fr.circle_zv_sum[k] / fr.circle_z_frames[k]);
        zf.push_back(fr.circle_zf_sum[k] / fr.circle_z_frames[k]);
        zu.push_back(fr.circle_zu_sum[k] / fr.circle_z_frames[k]);
        zb += zu.back() < zf.back() && zu.back() < zv.back();
      }
      pos_seeds += Mean(pu) < Mean(pf) && Mean(pu) < Mean(fr.vis);
      pos_seeds_adapt += Mean(pa) < Mean(pf) && Mean(pa) < Mean(fr.vis);
      pos_seeds_offset += Mean(po) < Mean(pf) && Mean(po) < Mean(fr.vis);
      z_seeds += !zu.empty() && Mean(zu) < Mean(zf) && Mean(zu) < Mean(zv);
      md << "| " << sd << " | " << mm(pf, 1) << " | " << mm(pu, 1) << " | " << pb << " of " << pf.size() << " | " << mm(pa, 1) << " | " << pab << " of " << pa.size() << " | " << mm(po, 1) << " | " << pob << " of " << po.size() << " | " << mm(zv, 2) << " | "
         << mm(zf, 2) << " | " << mm(zu, 2) << " | " << zb << " of " << zu.size() << " |\n";
    }
    md << "\nStill-frame model below both inputs in the mean over the draws: position " << pos_seeds_offset << " (covariance + χ² gate: "
       << pos_seeds << "; + adaptive scale: " << pos_seeds_adapt << "), orientation " << z_seeds << " of " << fusion_runs.size() << " seeds.\n";
  }
  md << "\n(Covariance mode: vision = the pipeline's M_p covariance (as in the tracker section above; "
        "+ 5 mm per predicted frame in quadrature); force = `HandTaskFrameAt`'s σ² (1/n + (t − t̄)² / Σ(tᵢ − t̄)²), isotropic "
        "(σ = 8 mm, n = 8). Gate: the vision frame is dropped when the squared Mahalanobis distance of the two origins under "
        "the summed position covariances exceeds the 99 % χ²₃ quantile, 11.34 — `FusionOptions::gate_chi2`; decided on "
        "development seeds 101, 1, 7 (`ajar_eval_stereo OUT --seeds 101,1,7 --compare-supersample 0 --skip-axis 1`), where it "
        "lowered the covariance-mode mean error on all three. The force estimate was decided on 33 development seeds "
        "(101, 1, 7, 16, 19, 27, 60, 63, 116, 200–223; one hand draw each, recommended fusion), not on these: the mean of the "
        "last 4 samples (the definition before) gave force 9.86 mm / fused 9.25 mm averaged over the seeds, fused below force "
        "on 30 of 33; the least-squares line through the last 4 / 6 / 8 / 12 / 16 samples gave force 10.68 / 9.41 / 8.44 / "
        "7.31 / 6.94 mm, fused 9.58 / 8.48 / 7.65 / 6.64 / 6.31 mm, fused below force on 32 of 33 with each. The mean trails "
        "the moving handle by (n − 1)/2 samples, a bias its σ²/n does not hold (an earlier variant that added (|v| τ)² along "
        "the hand velocity raised the error on seeds 101, 1, 7); the line has no such lag. 8 samples (0.53 s at 15 Hz) is the "
        "default: longer windows average this simulated hand's white noise better but follow a change of the hand's motion "
        "more slowly, and a real hand's errors are not white. Adaptive vision scale (`fusion::AdaptiveFuser`, "
        "innovation-based covariance matching): the vision position covariance multiplied by the α >= 1 that makes the mean "
        "squared Mahalanobis disagreement over the previous 40 fused frames equal 3; window and the treatment of gated frames "
        "decided on the same 33 development seeds with the mean-of-4 force (ten combinations, 5–80 frames, all within "
        "9.23–9.31 mm against 9.25 mm for the recommended configuration); with the line force, the same mean over the seeds as the gated fusion (7.65 mm; lower on 2 seeds, higher on 1). "
        "Recommended (since the twenty-first session; `ajar track --hand`, VisionHandFusionOptions::adaptive): the scale with the "
        "vision offset (`AdaptiveFusionOptions::estimate_vision_offset`). The force origin is unbiased, so a constant offset of "
        "the vision origin (a tracker that takes the lit face of a lever for its axis) shows in the window's disagreements: "
        "b̂ = their information-weighted mean, subtracted from the vision origin (its covariance added) when b̂ᵀC⁻¹b̂ >= 3, "
        "C = 8 × that covariance (consecutive force estimates share 7 of their 8 samples). Chosen on the 19 development seeds "
        "101, 1, 7, 200–213, 16, 19 with 20 hand-noise draws each, by the target's own test (fused below both inputs, mean over "
        "the run): gated fusion 18 of 19 seeds and 354 of 380 draws, mean 7.62 mm; + scale 18 / 358, 7.62 mm; + offset with the "
        "test at 0 (always) / 1 / 3 / 7.81 / 11.34: 19 / 368, 7.80 mm; 19 / 368, 7.67; 19 / 367, 7.62; 18 / 361, 7.62; 18 / "
        "359, 7.61. The evaluation seeds' result with the gated fusion (9106 below both inputs in 8 of 20 draws, its vision "
        "9 mm off vertically with a covariance that does not hold it) prompted the work; the choice was made on the "
        "development seeds alone, and seeds 214–223, used for no choice, give 7.63 mm for the gated and 7.64 mm for the "
        "recommended fusion, 10 of 10 seeds and 200 of 200 draws below both inputs with either.)\n\n";
  md << "**Orientation** (the task frame's z axis against the true door normal at the handle, degrees, sign-free; "
        "frames where the pipeline has a task frame and the hand's last 8 samples a pull direction), mean / median / p90. "
        "Vision = N_p (ARMAR Eq. 4) with its covariance (`StereoFrame::normal_sigma_rad`: σ² = handle_axis_sigma_rad² + "
        "N_pᵀ Σ_q N_p / r², the handle point's offset along N_p over its distance from the axis; the NEES column: z error² / "
        "σ², χ² with 2 dof, mean 2 when honest). Force = ARMAR's pull direction from the world-frame hand samples (a "
        "robot's kinematics gives them in its base frame), rotated into the camera: the tangent of the last 8 samples "
        "(ARMAR), the tangent of the hinge circle fitted to all samples so far (`HandFrameOptions::pull_from_circle`, "
        "once it spans 0.15 rad with a radius ≥ 0.25 m known to 25 %; its variance propagated from the fit's covariance), or that "
        "tangent turned into the door normal (`HandFrameOptions::swing` = pull, as the robot that pulls the door knows: "
        "n = cos φ t + sin φ r̂, sin φ = 0.06 m / radius, the handle's standoff in front of the leaf, as the vision "
        "side's DoorAxisOptions::handle_standoff_m). Recommended fusion = `FuseVisionAndHand` in covariance mode with "
        "the χ² gate, rotations weighted by the inverse variances of their z axes' tilt, the gate dropping only vision's "
        "position (`FusionOptions::gate_keeps_vision_orientation`), vision with N_p's covariance, force from the circle "
        "turned into the normal, the origin on the circle (`ajar track --hand H --hand-model circle`; its default `--swing auto` "
        "decides pull on these doors from the hand's first 5 cm against N_p):\n\n";
  md << "| seed | frames | vision z err ° | force z err ° (tangent) | force z err ° (circle) | force z err ° (circle → normal) | "
        "frames with z from the circle | **fused z err ° (recommended)** | vision NEES of N_p (mean; 2 dof) |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  int z_below = 0;
  for (const auto& [sd, fr] : fusion_runs) {
    auto c = [](const std::vector<double>& v) { return v.empty() ? std::string("–") : F(Mean(v), 2) + " / " + F(Median(v), 2) + " / " + F(P90(v), 2); };
    md << "| " << sd << " | " << fr.z_vis.size() << " | " << c(fr.z_vis) << " | " << c(fr.z_force) << " | " << c(fr.z_force_circle) << " | "
       << c(fr.z_force_normal) << " | " << fr.z_circle_frames << " | " << c(fr.z_fused) << " | " << (fr.z_nees_np.empty() ? std::string("–") : F(Mean(fr.z_nees_np), 2)) << " |\n";
    if (!fr.z_fused.empty()) z_below += Mean(fr.z_fused) < Mean(fr.z_vis) && Mean(fr.z_fused) < Mean(fr.z_force_normal);
  }
  // Variants: mean z error per seed, the mean over the seeds, and the seeds where the variant is
  // below vision and below the force input it used.
  md << "\nFusion variants (vision covariance: the tracker's isotropic σ_rad, or N_p's (StereoFrame::normal_sigma_rad) / force "
        "pull direction: tangent of the last 8 samples or the hinge circle / what the position gate drops): mean z error °\n\n| variant |";
  for (const auto& [sd, fr] : fusion_runs) md << " " << sd << " |";
  md << " mean over seeds | below vision and its force input |\n|---|";
  for (size_t k = 0; k < fusion_runs.size(); ++k) md << "---|";
  md << "---|---|\n";
  if (!fusion_runs.empty()) {
    for (const auto& [name, unused] : fusion_runs.front().second.z_variant) {
      md << "| " << name << " |";
      double sum = 0;
      int k = 0, below = 0;
      for (const auto& [sd, fr] : fusion_runs) {
        const auto it = fr.z_variant.find(name);
        if (it == fr.z_variant.end() || it->second.empty()) {
          md << " – |";
          continue;
        }
        const double m = Mean(it->second);
        md << " " << F(m, 2) << " |";
        sum += m;
        ++k;
        const double force_mean = Mean(name.find("normal") != std::string::npos   ? fr.z_force_normal
                                       : name.find("circle") != std::string::npos ? fr.z_force_circle
                                                                                  : fr.z_force);
        below += m < Mean(fr.z_vis) && m < force_mean;
      }
      md << " " << (k ? F(sum / k, 2) : std::string("–")) << " | " << below << " of " << k << " |\n";
    }
  }
  md << "\nRecommended fused z below both inputs (mean; force = the circle turned into the normal): " << z_below << " of "
     << fusion_runs.size()
     << " seeds. The configuration was chosen on development seeds (101, 1, 7, 200–213, 16, 19; the same table there) "
        "before these seeds were run with it. The 8-sample tangent is noisy at 8 mm per sample (σ ≈ σ_hand √(12/n) / L: "
        "about 14° for 40 mm of travel; ARMAR found it too inaccurate to pull along as well, §IV-C); the circle uses the "
        "whole trajectory but is the path of the handle, which stands in front of the leaf, so its tangent is "
        "asin(standoff / radius) ≈ 4° off the normal unless the swing is known. Early in a run, before the circle spans "
        "enough arc, the force z is the window tangent (the p90 column) and the weights leave the fused z near vision's.\n\n";
  md << "**Hinge from the hand trajectory** (ARMAR §III-A/§IV-E trajectory estimate; `fusion::HandTaskFrameAt` → "
        "`FitCircle`, the Ceres circle fit, as `ajar track --hand` reports in `hand_hinge`): the same simulated hand (8 mm "
        "noise per sample, 15 Hz, its own draw) in the world frame, as a robot's kinematics gives it (these sequences' "
        "cameras may drift, which would bend the path in the camera frame), fitted on the samples up to a frame; errors "
        "against the true hinge: direction (°), position (distance between the two axes at the handle, mm), radius "
        "(fitted − true distance of M_p from the hinge, mm):\n\n";
  md << "| seed | up to frame | samples | arc ° | direction err ° | position err mm | radius err mm | fit RMS mm |\n";
  md << "|---|---|---|---|---|---|---|---|\n";
  for (const auto& [sd, fr] : fusion_runs)
    for (const auto& c : fr.circle) {
      md << "| " << sd << " | " << c.frame << " | " << c.samples << " | ";
      if (c.ok)
        md << F(c.arc_deg, 1) << " | " << F(c.dir_deg, 2) << " | " << F(c.pos_mm, 1) << " | " << F(c.radius_mm, 1) << " | " << F(c.rms_mm, 1) << " |\n";
      else
        md << "– | no fit: " << c.reason << " | | | |\n";
    }
  md << "\nThe circle needs arc: compare the rows after a third of each sequence (little of the opening done) with those at "
        "its end. The vision axis (section above) gives the hinge before the door moves; the trajectory's circle is the "
        "estimate that improves as the door opens (ARMAR uses only the tangent).\n\n";
  FusionRun plot_run;
  if (!fusion_runs.empty()) plot_run = fusion_runs.front().second;
  std::vector<double> g100;
  for (double g : plot_run.gain) g100.push_back(100 * g);
  Plot(out / "fusion_error.png", "seed " + std::to_string(fusion_runs.empty() ? 0 : fusion_runs.front().first) + ": frame",
       "position error mm (V_g x100 purple)",
       {{"vision", plot_run.vis}, {"force", plot_run.force}, {"fused V_g", plot_run.fused}, {"V_g*100", g100},
        {"fused cov+gate", plot_run.cov_gate}}, 100.0);
  md << "![fusion error](figures/stereo_fusion_error.png)\n\n";
  Plot(out / "fusion_orientation.png",
       "seed " + std::to_string(fusion_runs.empty() ? 0 : fusion_runs.front().first) + ": frame with a hand pull direction",
       "task-frame z error deg",
       {{"vision N_p", plot_run.z_vis}, {"tangent", plot_run.z_force}, {"circle->n", plot_run.z_force_normal},
        {"fused", plot_run.z_fused}},
       30.0);
  md << "![fusion orientation](figures/stereo_fusion_orientation.png)\n\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (const int rc = ParseArgs(argc, argv); rc >= 0) return rc;
  EvalState s;
  s.out = out_str;
  fs::create_directories(s.out);
  // Per-frame tracker record (diagnosis: bias vs noise, ray vs lateral, per handle type).
  s.csv.open(s.out / "track_frames.csv");
  s.csv << "ss,seed,frame,status,in_view,visible,type,tmp_x,tmp_y,tmp_z,mp_x,mp_y,mp_z,c_xx,c_xy,c_xz,c_yy,c_yz,c_zz,"
         "tip_x,tip_y,tip_z,start_x,start_y,start_z,far_x,far_y,far_z,ip_x,ip_y,ip_z,vbar,frames_unmeasured,reason,"
         "tipimg_u,tipimg_v,ttipimg_u,ttipimg_v,ipimg_u,ipimg_v,tipimg_ru,tipimg_rv,ttipimg_ru,ttipimg_rv,far_radius_m,"
         "ax_x,ax_y,ax_z,tax_x,tax_y,tax_z,f_xx,f_xy,f_xz,f_yy,f_yz,f_zz,shape_sigma,dist,gated,length_change,gated_axial_sigma,gate_sigma,"
         "n_left_blobs,nb_dist_px,nb_area,nb_eigen_ratio,nb_rim_px,nb_accepted,nb_rejected_by,"
         "n_right_blobs,rb_dist_px,rb_area,rb_eigen_ratio,rb_accepted,rb_rejected_by,rb_dy_px,rb_area_ratio\n";

  RunTrackerSequences(s);
  WriteTrackerSection(s);
  RunAxisStudy(s);
  WriteFusionSection(s);
  std::ofstream(s.out / "stereo_eval.md") << s.md.str();
  std::cout << s.md.str();
  return 0;
}