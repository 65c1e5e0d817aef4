// Shared parsing and output of `ajar track` and `ajar axis` (stereo sequences): they only parse,
// call ajar::DoorPerception (stereo mode) and write ajar/1 lines.
#pragma once

#include <optional>
#include <string>

#include "ajar/core/output.hpp"
#include "ajar/fusion/fusion.hpp"
#include "ajar/stereo/pipeline.hpp"
#include "batch.hpp"

namespace ajar::cli {

/// Arguments of the stereo sequence subcommands.
struct StereoArgs {
  std::string frames_dir, rig, init = "auto", hinge = "auto", out = "-", draw, handle = "auto";
  std::string model;          // detector for --init auto|detect (default models/handle_detector.onnx)
  double init_score = 0.25;   // lowest detector score that starts the tracker
  double roi_radius_px = 40.0;
  int lost_after = 30;
  bool prediction_gate = stereo::HandleTrackerOptions{}.predicted_gate;  // HandleTrackerOptions::predicted_gate
  double motion_bound_m = stereo::HandleTrackerOptions{}.motion_gate_radius_m;             // HandleTrackerOptions::motion_gate_radius_m
  double motion_speed_m = stereo::HandleTrackerOptions{}.motion_gate_speed_m_per_frame;    // ... ::motion_gate_speed_m_per_frame
  bool hinge_prediction = stereo::HandleTrackerOptions{}.hinge_prediction;                 // HandleTrackerOptions::hinge_prediction
  // Vision/force fusion with a recorded hand trajectory (fusion::VisionHandFuser).
  std::string hand;                // CSV t_s,x,y,z in the left camera frame; empty = no fusion
  double frame_rate_hz = 15.0;     // frame k is at time time_offset_s + k / frame_rate_hz
  double time_offset_s = 0.0;
  std::string frame_id;            // empty: the rig's camera_name
  std::string topics;              // FRAMES_DIR a ROS 1 bag: --topics image=...,right=...[,camera_info=...,right_camera_info=...]
  double hand_max_age_s = 1.0;    // HandFrameOptions::max_age_s
  double hand_sigma_m = fusion::HandFrameOptions{}.hand_sigma_m;
  int hand_samples = fusion::HandFrameOptions{}.origin_samples;
  std::string hand_origin = "line";  // line | mean (fusion::HandFrameOptions::origin)
  std::string hand_model = "line";    // line | circle (fusion::HandFrameOptions::origin_on_circle, pull_from_circle)
  std::string swing = "auto";         // pull | push | auto | unknown (fusion::HandFrameOptions::swing, VisionHandFusionOptions::infer_swing)
  std::string fusion = "adaptive";  // adaptive (covariance + χ² gate + VisionHandFusionOptions::adaptive) | covariance | gain (ARMAR V_g)
};

/// Parses "x,y,w,h" (pixels) or one of the modes auto | detect | blob (std::nullopt); throws
/// std::invalid_argument otherwise.
std::optional<Box2d> ParseInitBox(const std::string& s);

/// Runs ajar::DoorPerception (stereo mode) over a folder of stereo frames (`<stem>.png` +
/// `<stem>_right.png`): options in, ajar/1 lines and pictures out. Returns the exit code.
int RunStereoSequence(const StereoArgs& a, const GlobalFlags& flags, bool axis_every_frame);

/// Registers the options shared by track and axis.
void AddStereoOptions(CLI::App& sub, StereoArgs& a);

}  // namespace ajar::cli
