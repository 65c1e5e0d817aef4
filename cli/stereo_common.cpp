// The stereo sequence subcommands' shared code (cli/stereo_common.hpp), compiled once.
#include "stereo_common.hpp"

#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "ajar/core/image_io.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/perception/door_perception.hpp"

namespace ajar::cli {

/// Parses "x,y,w,h" (pixels) or one of the modes auto | detect | blob (std::nullopt); throws
/// std::invalid_argument otherwise.
std::optional<Box2d> ParseInitBox(const std::string& s) {
  if (s == "auto" || s == "detect" || s == "blob") return std::nullopt;
  std::string t = s;
  for (char& c : t)
    if (c == ',') c = ' ';
  std::istringstream in(t);
  Box2d b;
  if (!(in >> b.x >> b.y >> b.w >> b.h) || b.w <= 0 || b.h <= 0)
    throw std::invalid_argument("--init '" + s + "': expected auto, detect, blob or x,y,w,h in pixels");
  return b;
}

/// Runs ajar::DoorPerception (stereo mode) over a folder of stereo frames (`<stem>.png` +
/// `<stem>_right.png`): options in, ajar/1 lines and pictures out.
int RunStereoSequence(const StereoArgs& a, const GlobalFlags& flags, bool axis_every_frame) {
  std::filesystem::path rig_path = a.rig;
  BatchArgs batch;
  batch.inputs = {a.frames_dir};
  batch.out = a.out;
  batch.topics = a.topics;
  // A bag without --rig: the cameras of its camera_info topics.
  const bool rig_from_bag = rig_path.empty() && IsBagFile(a.frames_dir) && !a.topics.empty();
  if (rig_path.empty() && !rig_from_bag) {
    rig_path = std::filesystem::path(a.frames_dir).parent_path() / "rig.yaml";
    if (!std::filesystem::exists(rig_path)) throw std::invalid_argument("--rig is required (no rig.yaml beside " + a.frames_dir + ")");
  }
  if (rig_from_bag) rig_path = a.frames_dir + " (camera_info)";
  const Rig rig = rig_from_bag ? RigFromBag(batch) : LoadRigWarning(rig_path, flags);
  if (!rig.right)
    throw std::runtime_error(rig_path.string() + ": a mono rig; track and axis need a stereo rig (blocks 'right' and "
                             "'right_from_left', or an OpenCV stereo file)");
  DoorPerceptionOptions po;
  po.model_dir = flags.model_dir;
  po.mode = PerceptionMode::kStereo;
  stereo::StereoPipelineOptions& o = po.stereo;
  o.axis.hinge = stereo::ParseHingeSide(a.hinge);
  o.axis_every_frame = axis_every_frame;
  o.tracker.roi_radius_px = a.roi_radius_px;
  o.tracker.lost_after_frames = a.lost_after;
  o.tracker.predicted_gate = a.prediction_gate;
  o.tracker.motion_gate_radius_m = a.motion_bound_m;
  o.tracker.motion_gate_speed_m_per_frame = a.motion_speed_m;
  o.tracker.hinge_prediction = a.hinge_prediction;
  // Eq. 3 eigenvalue-ratio range per handle kind: levers and bars are elongated, knobs round;
  // auto: decided from the start box's blob (stereo::HandleKindFromBox) when the tracker starts.
  po.auto_handle_kind = a.handle == "auto";
  try {
    stereo::SetHandleKind(o.tracker, po.auto_handle_kind ? "lever" : a.handle);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("--handle: " + std::string(e.what()) + " (or auto)");
  }
  if (const std::optional<Box2d> box = ParseInitBox(a.init)) {
    po.tracker_start = TrackerStart::kBox;
    po.tracker_box = box;
  } else {
    po.tracker_start = ParseTrackerStart(a.init);
  }
  po.detector.model_path = a.model;
  po.tracker_start_score = a.init_score;
  po.frame_rate_hz = a.frame_rate_hz;
  po.time_offset_s = a.time_offset_s;
  po.frame_id = a.frame_id;
  po.draw = !a.draw.empty();
  // --hand: the fused frame of each pair from the hand trajectory up to the pair's time.
  if (!a.hand.empty()) {
    if (a.fusion != "adaptive" && a.fusion != "covariance" && a.fusion != "gain")
      throw std::invalid_argument("--fusion '" + a.fusion + "': expected adaptive, covariance or gain");
    HandFusionSetup hand;
    fusion::VisionHandFusionOptions& fo = hand.options;
    fo.hand.hand_sigma_m = a.hand_sigma_m;
    fo.hand.max_age_s = a.hand_max_age_s;
    fo.hand.origin_samples = a.hand_samples;
    fo.hand.origin = a.hand_origin == "mean" ? fusion::HandFrameOptions::Origin::kMean : fusion::HandFrameOptions::Origin::kLine;
    fo.hand.down = rig.gravity_in_camera;
    fo.hand.pull_from_circle = fo.hand.origin_on_circle = a.hand_model == "circle";
    fo.hand.swing = a.swing == "pull"   ? fusion::HandFrameOptions::Swing::kPull
                    : a.swing == "push" ? fusion::HandFrameOptions::Swing::kPush
                                        : fusion::HandFrameOptions::Swing::kUnknown;
    fo.infer_swing = a.swing == "auto";
    fo.fusion.use_covariance = a.fusion != "gain";
    fo.adaptive = a.fusion == "adaptive";
    hand.trajectory = fusion::LoadTrajectoryCsv(a.hand);  // throws "FILE: line N: ..."
    if (!flags.quiet)
      std::cerr << "--hand " << a.hand << ": " << hand.trajectory.size() << " samples, " << hand.trajectory.front().t_s << "–"
                << hand.trajectory.back().t_s << " s; frame k at " << a.time_offset_s << " + k / " << a.frame_rate_hz
                << " s; fusion " << a.fusion << "\n";
    po.hand = std::move(hand);
  }
  DoorPerception perception(rig, po);  // bad options and a missing model fail here, before any frame
  if (!flags.quiet)
    for (const auto& n : perception.notes()) std::cerr << n << "\n";
  if (!a.draw.empty()) PrepareDrawDir(a.draw);
  int frame_index = -1;
  PerceptionFrameLoad load;
  load.depth = load.scan = false;
  // A stereo video pair (FRAMES_DIR = left.mp4 with left_right.mp4 beside it): frame k at
  // --time-offset + the video's own time of the frame.
  batch.video_stereo = true;
  batch.video_process = [&](const InputItem& item, const std::vector<cv::Mat>& frames, const VideoFrame& vf) {
    ++frame_index;
    PerceptionFrame frame;
    frame.image = item.image.string();
    frame.left_bgr = frames[0];
    frame.right_bgr = frames[1];
    frame.t_s = a.time_offset_s + vf.t_s;
    PerceptionResult pr = perception.Process(frame);
    if (!flags.quiet)
      for (const auto& n : pr.notes) std::cerr << n << "\n";
    if (!a.draw.empty() && !pr.picture.empty()) {
      char idx[16];
      std::snprintf(idx, sizeof(idx), "_%06d", vf.index);
      WritePicture(std::filesystem::path(a.draw) / (item.stem + idx + ".png"), pr.picture, pr.frame);
    }
    return pr.frame;
  };
  // A ROS 1 bag (--topics image=...,right=...): each frame's time is its image's header stamp.
  batch.bag_process = [&](const InputItem&, PerceptionFrame& frame, int k) {
    ++frame_index;
    if (frame.right_bgr.empty()) throw std::runtime_error("no right image (--topics right=/topic)");
    PerceptionResult pr = perception.Process(frame);
    if (!flags.quiet)
      for (const auto& n : pr.notes) std::cerr << n << "\n";
    if (!a.draw.empty() && !pr.picture.empty()) {
      char idx[16];
      std::snprintf(idx, sizeof(idx), "_%06d", k);
      WritePicture(std::filesystem::path(a.draw) / (std::filesystem::path(a.frames_dir).stem().string() + idx + ".png"), pr.picture, pr.frame);
    }
    return pr.frame;
  };
  const int code = RunBatch(batch, flags, "stereo pairs", [&](const InputItem& item) {
    ++frame_index;  // counted before anything can fail, so the times stay with the frames
    const double t_s = a.time_offset_s + frame_index / a.frame_rate_hz;
    if (!item.right) throw std::runtime_error(item.image.string() + ": no right image (" + item.stem + "_right.*)");
    PerceptionFrame frame = LoadPerceptionFrame(item, load);
    // Checked here too (the pipeline checks as well) so that the error names the file.
    RequireImageSize(frame.left_bgr, rig.left.width, rig.left.height, item.image.string() + ": image", "the rig's left camera");
    if (rig.right)
      RequireImageSize(frame.right_bgr, rig.right->width, rig.right->height, item.right->string() + ": image",
                       "the rig's right camera");
    frame.t_s = t_s;
    PerceptionResult pr = perception.Process(frame);
    if (!flags.quiet)
      for (const auto& n : pr.notes) std::cerr << n << "\n";
    if (!a.draw.empty() && !pr.picture.empty())
      WritePicture(std::filesystem::path(a.draw) / (item.stem + ".png"), pr.picture, pr.frame);
    return pr.frame;
  });
  const StereoSummary s = perception.stereo_summary();
  if (!flags.quiet)
    std::cerr << "handle: " << s.measured << " measured, " << s.predicted << " predicted, " << s.lost
              << " lost; longest run without a measurement " << s.longest_unmeasured_run << " frames";
  if (!flags.quiet && po.hand) {
    std::cerr << "; fused task frame on " << s.fused << " of " << frame_index + 1 << " frames (--hand)";
    if (s.offset_frames > 0)
      std::cerr << "; vision offset removed on " << s.offset_frames << " frames (last " << std::fixed << std::setprecision(1)
                << 1000 * s.last_offset_m.x() << ", " << 1000 * s.last_offset_m.y() << ", " << 1000 * s.last_offset_m.z()
                << " mm)" << std::defaultfloat;
  }
  if (!flags.quiet) std::cerr << "\n";
  return code;
}

/// Registers the options shared by track and axis.
void AddStereoOptions(CLI::App& sub, StereoArgs& a) {
  sub.add_option("FRAMES_DIR", a.frames_dir,
                 "Folder of stereo frames (<stem>.png and <stem>_right.png), a stereo video pair: left.mp4 with "
                 "left_right.mp4 beside it, or a ROS 1 bag with --topics")
      ->required();
  sub.add_option("--topics", a.topics,
                 "FRAMES_DIR a ROS 1 bag: image=/left/topic,right=/right/topic[,camera_info=...,right_camera_info=...] "
                 "(without --rig the rig comes from the two camera_info topics); t_s = the left image's stamp")
      ->type_name("SPEC");
  sub.add_option("--rig", a.rig, "Rig file with the right camera (default: rig.yaml beside FRAMES_DIR)");
  sub.add_option("--init", a.init,
                 "How the tracker starts: auto (detect when a detector model is found, else blob) | detect (the "
                 "handle detector's best handle box, tried on each frame until one is found; frames before it are "
                 "lost) | blob (the tracker's whole-image search: the largest plausible bright blob) | a box "
                 "x,y,w,h in left-image pixels")
      ->capture_default_str();
  sub.add_option("--model", a.model, "Detector ONNX model for --init auto|detect (default models/handle_detector.onnx)");
  sub.add_option("--init-score", a.init_score, "Lowest detector score of the handle box that starts the tracker")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  sub.add_option("--hinge", a.hinge, "Hinge side seen from the camera: left | right | auto (Γ_R)")->capture_default_str();
  sub.add_option("-o,--out", a.out, "ajar/1 JSON Lines output (- = stdout)")->capture_default_str();
  sub.add_option("--draw", a.draw, "Folder for pictures: blobs, I_p, re-projected axis, task frame");
  sub.add_option("--roi-radius", a.roi_radius_px, "Tracker search radius around the prediction, pixels, 1..10000")
      ->capture_default_str()
      ->check(FiniteRange(1.0, 1e4));
  sub.add_option("--lost-after", a.lost_after, "Unmeasured frames before status lost, 0..1000000")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000000));
  sub.add_option("--prediction-gate", a.prediction_gate,
                 "Re-acquire with looser appearance gates when the candidate agrees with the prediction (chi2 on the "
                 "predicted M_p): true | false")
      ->capture_default_str();
  sub.add_option("--motion-bound", a.motion_bound_m,
                 "A blob pair farther than this + --motion-speed x frames from the last measured handle (3D) is not "
                 "the handle, metres, 0..100; 0 = no bound")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 100.0))
      ->check(CLI::NonNegativeNumber);
  sub.add_option("--motion-speed", a.motion_speed_m,
                 "Fastest handle motion relative to the camera for --motion-bound, metres per frame, 0..10")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 10.0));
  sub.add_option("--hinge-prediction", a.hinge_prediction,
                 "Predict an unmeasured handle by turning it about the door axis at the fitted angular rate (else "
                 "the damped linear velocity): true | false")
      ->capture_default_str();
  sub.add_option("--handle", a.handle,
                 "Handle kind: lever or bar (elongated blobs, sigma1/sigma2 >= 1.5; give bar for a bar pull: a "
                 "blob across the image rows then keeps one depth for both ends instead of the row-wise disparity "
                 "line a lever seen end-on needs), knob (round-ish with its "
                 "rosette, sigma1/sigma2 <= 5; mp = the knob's centre, not the lever model along the door face), any, "
                 "or auto (knob when the blob in the start box - given or detected - has sigma1/sigma2 < 3, else "
                 "lever; lever without a start box)")
      ->capture_default_str();
  sub.add_option("--hand", a.hand,
                 "Hand trajectory CSV (t_s,x,y,z per line, metres, left camera frame, time order; a header line and # "
                 "comments are skipped): adds a second object per frame with source \"fused\", the vision task frame "
                 "fused with the force/kinematic frame (ARMAR §III-A: origin = the hand's position at the frame's time from "
                 "a line through its last samples, z = pull direction, put in the vision frame's axis convention) and "
                 "hand_hinge from a circle fit (meaningful when the camera stands still relative to the door)");
  // CLI::Range lets NaN through (its comparisons are false): FiniteRange does not.
  sub.add_option("--frame-rate", a.frame_rate_hz,
                 "Frames per second of the sequence: frame k is at time-offset + k / rate (each line's t_s; the "
                 "time on --hand's clock), 0.001..10000")
      ->capture_default_str()
      ->check(FiniteRange(1e-3, 1e4));
  sub.add_option("--frame-id", a.frame_id,
                 "frame_id of the poses written (ROS header.frame_id); default: the left camera's camera_name in the rig");
  sub.add_option("--time-offset", a.time_offset_s,
                 "Time of the first frame (t_s), on --hand's trajectory clock, seconds (finite; a frame more than "
                 "--hand-max-age after the last sample gets no hand frame)")
      ->capture_default_str()
      ->check(FiniteRange(-1e9, 1e9));
  sub.add_option("--hand-max-age", a.hand_max_age_s,
                 "--hand: the newest hand sample must be at most this old at a frame's time, seconds (past it the "
                 "trajectory is not extrapolated)")
      ->capture_default_str()
      ->check(FiniteRange(1e-6, 1e6));
  sub.add_option("--hand-sigma", a.hand_sigma_m, "--hand: position noise of one hand sample per axis, metres, 1e-6..1")
      ->capture_default_str()
      ->check(FiniteRange(1e-6, 1.0));
  sub.add_option("--hand-samples", a.hand_samples, "--hand: the force frame's origin is made from the last N samples, 1..10000")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  sub.add_option("--hand-origin", a.hand_origin,
                 "--hand: line (least-squares line through the last N samples at the frame's time: no lag) | mean (their "
                 "mean: less noise, but it trails a moving handle)")
      ->capture_default_str()
      ->check(CLI::IsMember({"line", "mean"}));
  sub.add_option("--hand-model", a.hand_model,
                 "--hand: how the force frame is made. line (ARMAR): origin and pull direction (z) from the last samples "
                 "(--hand-samples; z from the last 8). circle: once the hinge circle fitted to the whole trajectory spans "
                 "0.15 rad with a radius of at least 0.25 m known to 25 %, the origin is moved onto it and z is its tangent: far less "
                 "noisy, but only for positions in a frame that stands still relative to the door (a still camera, the "
                 "robot base)")
      ->capture_default_str()
      ->check(CLI::IsMember({"line", "circle"}));
  sub.add_option("--swing", a.swing,
                 "--hand-model circle: pull (the door opens toward the handle's side, the robot's) | push | auto (decided "
                 "once, when the hand has moved 5 cm: toward vision's N_p = pull) | unknown. Known, the circle's tangent "
                 "is turned into the door normal (the handle stands ~6 cm in front of the leaf, so the tangent is "
                 "asin(0.06 / radius) off it); unknown, it stays the pull direction with that offset in its variance")
      ->capture_default_str()
      ->check(CLI::IsMember({"pull", "push", "auto", "unknown"}));
  sub.add_option("--fusion", a.fusion,
                 "--hand: adaptive (recommended, eval/report.md: covariance, with vision's position covariance scaled and a "
                 "constant vision offset removed as the last 40 frames' disagreements with the hand show; the output's "
                 "vision_scale, vision_offset_m) | covariance (information-weighted; vision's position dropped when the chi2 "
                 "gate finds the origins inconsistent) | gain (ARMAR's V_g: 1 below 35 mm disagreement, 0 above 70 mm)")
      ->capture_default_str()
      ->check(CLI::IsMember({"adaptive", "covariance", "gain"}));
}

}  // namespace ajar::cli
