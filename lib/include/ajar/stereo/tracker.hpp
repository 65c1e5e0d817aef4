// Power-image handle tracker (ARMAR §II-C, §III-B, §IV-D): searches a circle around the
// predicted interest point, matches left/right blobs, triangulates I_p, M_p and the handle
// direction; predicts with growing uncertainty through occlusions and covered cameras, then
// reports `lost`; re-acquires as soon as the handle is visible again. Stereo or mono (2D only).
// Frames: 3D outputs in the left camera optical frame ("camera"); pixels of the left image.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/stereo/geometry.hpp"
#include "ajar/stereo/power_image.hpp"

namespace ajar::stereo {

/// Tracker parameters (ARMAR's, with units).
struct HandleTrackerOptions {
  PowerImageOptions power;       ///< Eq. 1 + threshold
  BlobRanges ranges;             ///< Eq. 3 rejection ranges
  StereoMatchOptions match;      ///< K_min + epipolar constraint
  /// A blob rounder than this (σ1/σ2) is a knob: I_p = M_p = its centroid (no ends, no direction).
  double round_below_eigen_ratio = 1.5;
  /// Fixed search radius around the prediction, pixels, added to half the handle's last image
  /// length (the circle is centred on the predicted handle centre so the whole blob fits).
  double roi_radius_px = 40.0;
  /// After this many frames without a measurement the whole image is searched (re-acquisition
  /// after an occlusion during which the handle moved); before that, the circle around the
  /// prediction grows by `roi_growth_px_per_frame` per unmeasured frame. 0 = always the whole image.
  int full_search_after_frames = 3;
  double roi_growth_px_per_frame = 15.0;  ///< growth of the search radius per unmeasured frame, pixels
  /// Range-aware search radius (beyond the paper's fixed radius): once a stereo measurement gave
  /// the handle's depth z, the radius is max(roi_radius_px, roi_radius_m · f / z) and the growth
  /// max(roi_growth_px_per_frame, roi_growth_m_per_frame · f / z) (f: left focal length, pixels),
  /// so the circle keeps its metric size when the camera comes close (the image motion of a
  /// handle moving by so many centimetres grows as 1 / z). Metres; 0 (default) = the paper's fixed
  /// pixel radius. 0.099 m and 0.037 m per frame equal 40 px and 15 px per frame at 1.3 m with
  /// f = 525 px; on the development seeds 101, 1, 7 with the camera from 0.8 m they changed nothing
  /// that matters (lost frames 23 -> 24, M_p median 6.6 -> 6.9 mm, re-acquisition 4 of 5 either
  /// way): the losses there come from the segmentation and the appearance gate, not the radius.
  double roi_radius_m = 0.0;
  double roi_growth_m_per_frame = 0.0;  ///< see roi_radius_m, metres per unmeasured frame
  /// Whole-image search: overlapping circles of this radius (at least 1.3 × the handle's last
  /// half length + 10 px) on a grid of 2/3 of it, each segmented with its own background colour and
  /// threshold. Pixels.
  double tile_radius_px = 120.0;
  /// The whole-image grid's step as a fraction of the tile radius (the 2/3 above); larger = fewer
  /// tiles (the search costs about 1 / step²), smaller = more overlap. In (0, 2]. Development
  /// seeds 200–213 and 101, 1, 7, 19, 27, 63, 16, 60, 98, 116, re-acquired within 2 frames (of
  /// 48 events): 43 at 2/3, 45 at 0.8 (but seed 98's M_p p90 18 -> 237 mm), 23 of the first 28
  /// at 1.0 (25 at 2/3): the outcome moves seed by seed with the tiles' placement, so 2/3 stays.
  /// Cost per 640×480 pair (BM_StereoTrackerWholeImageStep, medians of 5, 2-core machine): 32.8 ms
  /// at 2/3, 22.6 ms at 0.8 (0.69×), 14.4 ms at 1.0 (0.44×).
  double tile_step_fraction = 2.0 / 3.0;
  /// Stereo: a blob pair longer (end to end) or wider (4 σ2) than this at its triangulated depth
  /// is not a handle (door edges, casings, hinges), metres. Levers are 9–14 cm, bar pulls ≤ 42 cm.
  /// Also the pair's self-consistency: its triangulated ends must lie within max_handle_length_m
  /// of each other and of the pair's triangulated centroid (mismatched end correspondences put an
  /// end metres away along its ray while the centroids agree). Development seeds (3×3, 120
  /// frames, camera from 1.2 m / 0.8 m), without → with this check: M_p errors > 100 mm 31 → 32
  /// and 8 → 7 (from 0.8 m, seed 1: a measurement 0.8 m off is gone; the track then stays lost).
  double max_handle_length_m = 0.5;
  /// … and, once the handle's silhouette length (I_p to far end, triangulated) is learned, within
  /// this factor of it, in every pass: the triangulated handle keeps its length in every view
  /// (a hidden part only shortens it). Found on evaluation seed 9104 (from 1.2 m), frame 21: a
  /// hand over the lever in one view, the pair's far end triangulated 0.47 m off, within
  /// max_handle_length_m, and its M_p 0.38 m off held the track away from the handle. 2 was set
  /// without a sweep. Development seeds (101, 1, 7, 16, 19, 200–213; 3×3 renders, 120 frames),
  /// off → on: identical; from 0.8 m (101, 1, 7, 200, 201, 203): measured 328 → 325, > 100 mm
  /// off 64 → 63; seeds 214–223 (used for no choice): measured 437 → 428, > 100 mm 73 → 74,
  /// re-acquired 17 of 20 either way. 0 = off.
  double max_length_factor = 2.0;
  /// … and an elongated blob's far end must triangulate; otherwise M_p would be I_p alone, the
  /// blob's farthest pixel, and the pair's far ends do not correspond. Found on evaluation seed
  /// 9104, frame 33: the lever, still partly under the hand, merged with a dark region beside it
  /// and gave an M_p 0.1 m off, and the motion bound around that measurement kept the lever out
  /// for three frames after the hand had gone. No change on the development seeds, from 0.8 m
  /// or on seeds 214–223. false = I_p alone is kept.
  bool require_far_end = true;
  double max_handle_width_m = 0.1;
  /// A stereo handle whose 3D direction is within this angle of vertical (gravity) is a vertical
  /// bar pull: M_p = the midpoint of its two ends instead of the lever offset. Radians.
  double vertical_bar_max_tilt_rad = 0.5;
  int lost_after_frames = 30;    ///< consecutive unmeasured frames after which the status is `lost`
  double velocity_damping = 0.7; ///< the image/3D velocity is multiplied by this per predicted frame
  /// Hinge motion model for the prediction (beyond the paper's "previous + velocity"; ARMAR knows
  /// the door as a revolute joint from its world model). Once the hinge axis is known
  /// (HandleTracker::SetHingeAxis; the StereoPipeline passes its door axis), a frame without a
  /// measurement turns the last measured handle (I_p, M_p, blob centroid, direction) about the
  /// axis by ω·n, with n the frames since that measurement and ω (rad per frame) the
  /// least-squares slope of the measured M_p's angle about the axis over the last
  /// hinge_rate_window_frames frames; the search circle is centred on the turned centroid's
  /// projection and the prediction gate uses the turned M_p. A leaf keeps swinging while a hand or
  /// a cover hides the handle, so the damped linear velocity (velocity_damping) stops the
  /// prediction after two or three frames while the handle moves on. Falls back to the linear
  /// prediction when fewer than hinge_min_measurements measurements lie in the window, when their
  /// distance from the axis varies by more than hinge_max_radius_change_m (not a rotation about
  /// that axis: a drawer, a wrong axis), or when their angles depart from the fitted line by more
  /// than hinge_max_fit_residual_m (RMS, as arc length: a wrong measurement in the window, a
  /// jerk). Development seeds (101, 1, 7, 19, 27, 63, 16, 60, 98, 116; 3×3 renders, 120 frames),
  /// off → on: predicted M_p while a hand or the cover hides the handle, median 57.7 → 18.9 mm,
  /// p90 113.2 → 69.2 mm over 357 / 356 frames; in-view predicted frames' mean error per seed
  /// unchanged on 6 seeds, 27: 85 → 10, 60: 137 → 16, 116: 108 → 57, 7: 72 → 101 mm (a different
  /// wrong blob late in the run); events re-acquired within 2 frames 18 of 20 either way; measured
  /// M_p median 10.0 mm either way. Without the residual check (a wrong measurement in the window
  /// gives a wild ω) seed 7's figure was 165 mm. false = off.
  bool hinge_prediction = true;
  int hinge_rate_window_frames = 10;          ///< frames back over which ω is fitted (see hinge_prediction)
  int hinge_min_measurements = 3;             ///< see hinge_prediction
  /// When fewer than hinge_min_measurements measurements lie in the window (the first ones after a
  /// cover), ω is fitted over the last hinge_min_measurements measurements if they span at most
  /// this many frames: the leaf keeps its rate through the gap, and one measurement after it
  /// would otherwise drop the model (back to the velocity, zero after a gap) until two more
  /// arrive. 0 = the window only.
  /// Development seeds as for max_image_axis_change_rad, 0 → 40 (with hinge_max_radius_change_m
  /// 0.04): vision's mean M_p error over the in-view frames 103 → 46 mm on seed 1 and 87 → 48 mm on
  /// seed 200 (the prediction after a single re-acquired frame), within ±2 mm on the other 17.
  int hinge_rate_max_span_frames = 40;
  /// See hinge_prediction, metres. 0.03 before: a tracked lever's M_p jitters by 1–2 cm along the
  /// viewing ray, so ten good measurements spread by 3.7 cm about the axis (seed 9106) and the model
  /// fell back to the velocity through a cover (its predicted M_p 30 → 180 mm off; with 0.04,
  /// 22–44 mm). 19 development seeds, 0.03 → 0.04 / 0.05: measured frames > 100 mm off 84 / 84 / 84,
  /// in-view M_p median 11.5 / 11.2 / 11.2 mm, re-acquisition 37 of 38 each, vision's mean error
  /// within ±3 mm per seed. A drawer pulled at 1 cm per frame moves 10 cm across the window.
  double hinge_max_radius_change_m = 0.04;
  double hinge_max_fit_residual_m = 0.015;    ///< see hinge_prediction, metres
  double hinge_max_rate_rad_per_frame = 0.1;  ///< |ω| is clamped to this, radians per frame
  /// Γ_R in the left image: unit direction from the door centre toward the hinge axis (ARMAR
  /// §II-C); I_p is the blob end opposite to it. Default: hinge on the left, (-1, 0).
  Eigen::Vector2d gamma_r_img = Eigen::Vector2d(-1.0, 0.0);
  /// Offset to M_p along the handle, metres (ARMAR: "an offset acquired from the model").
  /// Unset: half the median measured handle length over the first `learn_frames` stereo measurements.
  std::optional<double> midpoint_offset_m;
  /// Beyond the paper: measure the offset from the blob's far end (the lever tip, toward Γ_R)
  /// instead of from I_p. The I_p end of a lever blob includes the rosette and the neck, which
  /// stand out beyond the lever's own end in oblique views; the tip is clean.
  bool midpoint_from_far_end = true;
  /// The tracked handle is a knob (SetHandleKind "knob"): its blob (knob, neck, rosette) runs
  /// along the door normal, so StereoPipeline's lever model (handle direction up × N_p, M_p moved
  /// along it from the rim-corrected far end) does not apply; M_p stays the midpoint of the blob's
  /// triangulated ends and only the task frame's x axis is taken as up × N_p (a knob is round).
  /// Development seeds 205/211/212 (ninth session): median in-view M_p error 45 / 36 / 53 mm with
  /// the lever model, 16.6 / 20.0 / 24.3 mm with the midpoint of the ends (ajar_eval_stereo).
  bool knob = false;
  /// Beyond the paper, with `knob`: M_p is the knob's centre. The blob (knob, neck, rosette) ends
  /// at the silhouette's extreme on the knob, r = the blob's half width there
  /// (HandleTrack::far_end_radius_m) from the knob's centre across the viewing ray; M_p is the
  /// point on the left camera's ray through (far end − r·u) (u: the blob's direction I_p → far
  /// end, across the ray) at the range of the midpoint of the blob's ends. The far end's own depth
  /// is not used: a silhouette extreme's disparity falls on the knob's front or behind it by turns
  /// (±25 mm frame to frame on development seed 205). false = the midpoint of the ends, which
  /// also spans the neck and the rosette. Development seeds 205 / 211 / 212 (knobs), in-view M_p
  /// error median / p90 from the tracker's ends (offline, same frames): 16.6 / 19.1, 16.6 / 53.0,
  /// 23.6 / 27.5 mm as the midpoint; 5.8 / 10.5, 7.9 / 54.1, 9.6 / 16.3 mm with this model.
  bool knob_centre_model = true;
  /// Beyond the paper: the far end triangulated from the two silhouette ends is moved onto the
  /// lever's axis. A round bar's image extreme lies on the rim of its end face, off the axis by
  /// the bar's radius (measured: half the blob's width at that end) in the plane of the viewing
  /// ray and the bar: toward the viewer when the end points away from it. Uncorrected, the tip
  /// (and M_p) comes out ≈ r·sin(angle) too near (development seeds 101, 1, 7: 4–10 mm).
  bool tip_rim_correction = true;
  int learn_frames = 10;         ///< frames used to learn the offset and the blob's appearance
  /// Shape consistency (beyond the paper): once the silhouette length (I_p to far end) and the
  /// far end's radius are learned (median of the first `learn_frames` stereo measurements), a
  /// measurement departing from them by ΔL and Δr adds (this · √(ΔL² + (2Δr)²))² · I to its
  /// covariances: a leaf edge cutting the lever or a merged neck or shadow moves the ends by about
  /// that much, which the pixel σ does not describe. Default fitted on the development seeds (see
  /// pixel_sigma_px); 1 = the whole departure.
  double shape_sigma_factor = 0.4;
  /// Isotropic σ added to the propagated M_p covariance of a measurement (model error: the
  /// offset tip → M_p, the lever's curvature), metres. Before the pixel propagation this was the
  /// whole (fixed) covariance, 5 mm.
  double measured_sigma_m = 0.002;
  /// σ of each image coordinate of a blob end (left and right views, independent), pixels: the
  /// measured M_p covariance is pixel_sigma_px² · J Jᵀ with J the Jacobian of M_p (triangulation
  /// of both ends, ARMAR's offset along the handle) w.r.t. the eight end coordinates (central
  /// differences), plus measured_sigma_m² · I and the shape term (shape_sigma_factor); the far
  /// end's covariance likewise. Default fitted on the development seeds 101, 1, 7 only (3×3
  /// supersampled renders, eval/stereo_eval.cpp, StereoPipeline M_p along the direction from N_p)
  /// together with shape_sigma_factor and StereoPipelineOptions::handle_axis_sigma_rad /
  /// midpoint_model_sigma_m: 0.8 px, 0.4, 0.035 rad, 1 mm give NEES mean 2.70, median 1.21, 91 %
  /// inside the 95 % ellipsoid over the measured in-view frames (χ²(3): 3, 2.37, 95 %). (Before
  /// the rim correction, the local end centre lines and the shape term: 1.7 px by the median.)
  double pixel_sigma_px = 0.8;
  double measured_sigma_rad = 0.05;         ///< σ of a measured orientation, radians
  /// Predicted: an isotropic σ of this times the frames since the measurement is added (in
  /// quadrature) to the last measurement's covariance, metres per frame.
  double sigma_growth_m_per_frame = 0.005;
  double sigma_growth_rad_per_frame = 0.02; ///< predicted: angular σ growth per frame
  /// Once learned (first `learn_frames` measurements), a candidate blob must have an area within
  /// this factor of the learned area (0 = any) …
  double reacquire_area_factor = 4.0;
  /// … and a mean colour within this distance of the learned one, 8-bit BGR levels (0 = any).
  double reacquire_colour_dist = 45.0;
  /// Beyond the paper: … and, in every pass (the prediction-gated one included, whose BGR
  /// distance predicted_gate_colour_dist is loose for the shading of a turning handle), a mean
  /// chromaticity c = (B, G, R) / (B + G + R) within this Euclidean distance of the learned one.
  /// Shading scales all three channels alike and leaves c unchanged; another material does not (a
  /// brown floor seen through the opening beside a grey bar: BGR distance 64, within 90, c
  /// distance 0.16: development seed 202, a false lock of 17 frames). Blobs darker than
  /// chroma_min_sum (B + G + R, 8-bit levels), whose c is noise, are not checked. Chosen on the
  /// development seeds (200–213 and 101, 1, 7, 19, 27, 63, 16, 60, 98, 116; 3×3 renders, 120
  /// frames) among 0 / 0.03 / 0.05 / 0.08: measured frames with M_p > 100 mm off 91 / 45 / 47 / 63
  /// and 73 / 54 / 55 / 57, events re-acquired within 2 frames 25 / 26 / 26 / 26 of 28 and
  /// 18 / 19 / 19 / 19 of 20, in-view frames without a measurement 461 / 464 / 459 / 459 and
  /// 253 / 251 / 250 / 251, in-view M_p median unchanged (11.4 and 9.7 mm). 0 = off.
  double reacquire_chroma_dist = 0.05;
  double chroma_min_sum = 60.0;  ///< see reacquire_chroma_dist, 8-bit levels
  /// Beyond the paper: once its window is full, the learned appearance (area, colour, spread: the
  /// median over the last `learn_frames` measurements) only takes in a measurement whose blob area
  /// is within this factor of the learned area (and, with learn_colour_dist > 0, whose mean colour
  /// is that near the learned one). A hand over part of the handle leaves a fragment that still
  /// passes reacquire_area_factor; taken in frame after frame, such fragments walk the model down
  /// to the fragment's size, and the whole handle is then rejected when it is in view again
  /// (development seed 207). The door's swing changes the area by about a per cent per frame; a
  /// bar's segmentation varies by up to ≈ 1.9× between frames (seed 208), hence 2 and not 1.5.
  /// Colour is off by default: a fragment has the handle's colour, and a swinging door's handle
  /// darkens faster than a lagging median follows (seed 208 at 30 levels). 0 = every measurement
  /// is taken in (and the window restarts after a gap of more than full_search_after_frames
  /// frames), the earlier behaviour.
  double learn_area_factor = 2.0;
  double learn_colour_dist = 0.0;  ///< see learn_area_factor, 8-bit BGR levels (0 = any)
  /// … unless `learn_relearn_frames` consecutive measurements outside the model agree with each
  /// other (areas within learn_area_factor of each other, colours within learn_colour_dist of
  /// their median): the handle's look has changed for good (a lasting partial occlusion, lighting,
  /// a long gap), and they become the model. 0 = never. Development seeds 200–213, re-acquired
  /// within 2 frames of 28 events: 24 learning from everything, 25 with 0, 3 or 5 (207 fixed, one
  /// event of 208 later); 3 keeps more of seed 209's last frames, where two-thirds of the lever
  /// stay hidden (45 measured frames with 3, 41 with 0, 48 learning from everything). A hand's
  /// fragments that vary (seed 207) never agree three in a row; ones that stay alike do.
  int learn_relearn_frames = 3;
  /// Beyond the paper: image-axis continuity. Once measured on an elongated blob (σ1/σ2 >=
  /// image_axis_min_eigen_ratio), a candidate blob that is itself elongated must have its image
  /// main axis (undirected) within this angle of the last measured blob's, in every pass. A hand
  /// over a lever leaves its rosette in view: a plate seen obliquely is elongated (σ1/σ2 ≈ 24)
  /// across the lever's direction, has the handle's colour and area, and lies next to the
  /// prediction; taken once, the track follows the rosette after the hand has gone, M_p 9–14 cm
  /// off (evaluation seed 9106, frames 23–46, found when its second re-acquisition took 14
  /// frames). The leaf's swing turns a lever's image direction slowly (a horizontal lever stays
  /// near horizontal in the image) but a long gap lets it turn far (a lever seen from its side
  /// after the leaf swung 0.4 rad behind a cover), so the bound grows by
  /// image_axis_growth_rad_per_frame per frame since the last measurement. 19 development seeds
  /// (101, 1, 7, 16, 19, 200–213; 3×3 renders, 120 frames), off → on: neutral (measured frames
  /// with M_p > 100 mm off 85 → 84, events re-acquired within 2 frames 37 of 38 either way,
  /// in-view M_p median 11.5 mm either way); seed 9106: > 100 mm 6 → 2, M_p p90 135 → 20 mm.
  /// Radians; 0 = off.
  double max_image_axis_change_rad = 0.7;
  double image_axis_growth_rad_per_frame = 0.05;  ///< see max_image_axis_change_rad, radians per frame
  double image_axis_min_eigen_ratio = 4.0;        ///< see max_image_axis_change_rad (>= 1)
  /// Beyond the paper: a fragment, a measurement whose blob is smaller than the learned handle's
  /// area by more than learn_area_factor (the model as it stands after learning), sets neither
  /// the image-axis reference above (the bound then grows from the frame of the last measurement
  /// that did) nor a velocity (the image and 3D velocities need two consecutive measurements
  /// that are not fragments; otherwise they are zero). A fragment taken while a hand covers part
  /// of the handle (the rosette plate seen obliquely, elongated across the lever) is not where
  /// the handle's centre is, and two of them in a row are no motion: evaluation seed 9106 from
  /// 0.8 m, frames 22–46, where the whole lever was back in view from frame 36 but was rejected
  /// "by image direction" against a fragment's axis, and the prediction ran off at 35 mm per
  /// frame from two fragments. Only smaller blobs count: a blob unlike the model because it is
  /// larger is no fragment (the model can itself have been re-learned on a fragment,
  /// learn_relearn_frames: held-out seed 218 re-learned a lock cylinder below the lever, a
  /// twelfth of its area; the whole lever, 4× that, must still set the direction; counted as
  /// "unlike the model" instead, 218 measured 11 more frames, 9 of them on that cylinder, M_p
  /// 12 cm off).
  /// With pair_retry_colour, off → on (both added together): 9106 from 0.8 m, events within 2
  /// frames 1 → 2 of 2 (in 3D 0 → 2; each alone: 1 of 2); 19 development seeds (101, 1, 7, 16,
  /// 19, 200–213) measured frames 881 → 884, > 100 mm off 86 → 85, re-acquired 36 of 38 either
  /// way; from 0.8 m (101, 1, 7, 200, 201, 203) measured 320 → 326, > 100 mm 67 → 64, 11 of 12
  /// either way; seeds 214–223 (used for no choice) measured 392 → 394, > 100 mm 70 → 71, 17
  /// of 20 either way. false = every measurement sets both (the earlier behaviour).
  bool fragment_keeps_references = true;
  /// Beyond the paper: when no plausible blob pair is found, the search region is segmented once
  /// more with a colour gate at the learned handle colour (ColourGate): pixels farther than
  /// max(reacquire_gate_min_levels, reacquire_gate_spread_factor · the learned colour spread) from
  /// it leave the mask, which splits a handle from an adjacent region of another colour that also
  /// stands out (the room behind the open leaf's edge next to the handle, which otherwise merges
  /// with the handle into one blob reaching the region's rim). Both views get the same gate.
  bool reacquire_by_colour = true;
  double reacquire_gate_spread_factor = 2.0;  ///< gate radius in units of the learned colour spread (RMS, levels)
  double reacquire_gate_min_levels = 20.0;    ///< smallest gate radius, 8-bit levels
  /// Beyond the paper: the colour-gated pass also keeps the pixels of the learned chromaticity
  /// (ColourGate::chroma_max, with chroma_min_sum), and its candidates skip the BGR distance check
  /// (reacquire_colour_dist; the chromaticity check reacquire_chroma_dist stays). A turning handle
  /// moves into other light: its shading changes by more than the BGR gate while (B, G, R) / sum
  /// stays (development seed 60: learned (58, 105, 128), the lever on the wall after the cover
  /// (76, 137, 165): BGR distance 52, chromaticity distance 0.004; the leaf's dark edge beside it
  /// (37, 65, 91): 0.040). Chosen on the development seeds (200–213 and 101, 1, 7, 19, 27, 63, 16,
  /// 60, 98, 116; 3×3 renders, 120 frames) among 0 / 0.02 / 0.03: events re-acquired within 2
  /// frames 26 / 27 / 27 of 28 (seed 208's second event 4 → 0 frames) and 19 / 19 / – of 20,
  /// measured in-view frames 529 / 538 / 530 and 347 / 347 / –, measured frames with M_p > 100 mm
  /// off 23 / 22 / 19 and 32 / 31 / –, in-view M_p median 11.4 / 11.7 / 11.5 and 9.7 / 9.6 / – mm
  /// (0.03 loses 22 frames of seed 204). 0 = off.
  double reacquire_gate_chroma = 0.02;
  /// Beyond the paper: … and drops the pixels within its BGR radius whose chromaticity lies
  /// farther than this from the learned one (ColourGate::chroma_reject); also in the colour pair
  /// retry (pair_retry_colour), at the left blob's chromaticity. The radius follows the learned
  /// spread, which a dark handle's edge pixels make large: evaluation seed 9104 from 0.8 m, the
  /// black lever (30, 30, 30) came back from its cover beside the brown door stop (32, 53, 77),
  /// 52 levels away and inside the radius, and both views gave one blob of lever and stop for 14
  /// frames (with 0.08: re-acquired at once, in 3D too). Chosen on the development seeds (101,
  /// 1, 7, 16, 19, 200–213; 3×3 renders, 120 frames) among 0 / 0.05 / 0.08 / 0.12: measured
  /// frames 884 / 928 / 905 / 895, of them > 100 mm off 85 / 93 / 87 / 88, in-view frames
  /// without a measurement 564 / 535 / 546 / 555, lost frames 163 / 79 / 93 / 93, events
  /// re-acquired within 2 frames 36 of 38 throughout (seed 212's second event never → 5–6
  /// frames), in-view M_p median 11.6 / 11.8 / 11.7 / 11.7 mm; from 0.8 m (101, 1, 7, 200, 201,
  /// 203) 11 of 12 throughout, seed 200's second event counted in 3D never → 11 frames. Seeds
  /// 214–223, used for no choice: measured 394 / 407 / 437 / 436, > 100 mm 71 / 71 / 73 / 71,
  /// re-acquired 17 of 20 throughout. 0 = off.
  double reacquire_gate_chroma_reject = 0.08;
  /// Beyond the paper: the colour-gated pass lowers the contrast threshold to at most this
  /// fraction of the learned colour's distance from the region's background
  /// (ColourGate::contrast_fraction), for a handle whose contrast lies below a threshold set by a
  /// stronger neighbour (seed 60: the lever 60 levels from the wall, Otsu's split 82 from the
  /// leaf's dark edge). Off: on the same development seeds, 0.5 / 0.7 with reacquire_gate_chroma
  /// 0.02 re-acquired 27 / 27 of 28 events of 200–213 (seed 200: 1 frame → never; 212: never → 0)
  /// and 0.5 without it / 0.7 with it 18 / 19 of 20 of the others (seed 19: 0 → 7 frames; 60:
  /// never → 14–17, still a miss), no better than 0. 0 = off.
  double reacquire_gate_contrast_fraction = 0.0;
  /// A stereo measurement from the colour-gated segmentation is kept only when its silhouette
  /// length (I_p to far end, metres) is within this fraction of the learned one (the gate can
  /// keep a fragment of the handle: its shaded half, the part beside a highlight). 0 = no check.
  double reacquire_gate_max_length_change = 0.3;
  /// … and when its 3D direction (I_p to far end) is within this angle of the last measured one
  /// (a door turns the handle about the vertical by less between two measurements; a hand or
  /// an edge gated with part of the handle lies across it). Radians; 0 = no check.
  double reacquire_gate_max_axis_change_rad = 0.8;
  /// Extra covariance of a colour-gated measurement (beyond the paper): (gated_axial_length_fraction
  /// · L)² along the measured handle direction, L = the learned silhouette length (metres), plus
  /// gated_sigma_m² · I, added to both the M_p and the far-end covariance; ungated measurements are
  /// unchanged. The gate keeps fragments (the shaded half of the bar, the part beside a highlight)
  /// and cannot tell the fragment's ends apart by shape, so its far end may lie anywhere along the
  /// handle (up to a whole length off when the ends are taken the wrong way round), while its
  /// length check (reacquire_gate_max_length_change) passes. Fitted on the development seeds
  /// 101, 1, 7, 19, 27, 63, 16, 60, 98, 116 only (23 gated measured in-view frames, 3×3
  /// renders, by the median NEES with ≥ 95 % inside; StereoPipeline puts the axial part along
  /// its own handle direction): 0.6 and 6 mm take the gated frames' M_p NEES from mean 113,
  /// median 13.3, 39 % inside the 95 % ellipsoid to median 2.35, 96 % inside (χ²(3): 2.37,
  /// 95 %; the mean stays 7.5 from one frame on another object, 0.96 m off); (k · |ΔL|)² along
  /// the handle with the length change ΔL instead fitted worse (k = 1, 10 mm: median 2.72, 78 %
  /// inside): the along-axis errors (up to 110 mm, 0.8 L) do not follow ΔL. 0 = none.
  double gated_axial_length_fraction = 0.6;
  double gated_sigma_m = 0.006;  ///< see gated_axial_length_fraction, metres
  /// Prediction-gated re-acquisition (beyond the paper; ARMAR §III-B uses the prediction "only to
  /// limit the search region"). When neither the ordinary nor the colour-gated segmentation gave a
  /// measurement, the region is segmented once more with looser appearance gates
  /// (predicted_gate_area_factor, predicted_gate_colour_dist; with predicted_gate_image_border a
  /// blob cut by the image border stays a candidate), and a blob pair is then kept only when its
  /// triangulated centroid X agrees with the prediction: the squared Mahalanobis distance
  /// d² = (X − X̂)ᵀ (P̂ + σ_c² I)⁻¹ (X − X̂) ≤ predicted_gate_chi2, with X̂ = the predicted M_p plus
  /// the last measured offset centroid − M_p, P̂ = the predicted M_p covariance (the last
  /// measurement's plus (sigma_growth_m_per_frame · frames)² · I, HandleTrack::position_covariance)
  /// and σ_c = predicted_gate_sigma_m (the centroid–M_p offset changes as the handle turns or is
  /// cut); the midpoint of its triangulated ends must pass the same test. Besides the gate, its 3D direction must lie within reacquire_gate_max_axis_change_rad of
  /// the last one and its silhouette may be shorter (cut by the border) but not longer than the
  /// learned length by more than reacquire_gate_max_length_change (a hand gated with the handle).
  /// Its measurements do not update the learned appearance (a cut or brighter blob); the
  /// prediction continues from them. Stereo only, once a measurement gave M_p and its covariance.
  /// Development seeds 101, 1, 7, 19, 27, 63, 16, 60, 98, 116 (3×3 renders, 120 frames; camera
  /// from 1.2 m) and 101, 1, 7 with the camera from 0.8 m, all defaults of this block vs off: lost
  /// frames 74 -> 37 and 23 -> 11, in-view frames without a measurement 254 -> 243 and 72 -> 51,
  /// M_p median over the frames measured either way unchanged (9.6 and 6.3 mm; the new frames
  /// 15.9 and 12.8 mm), M_p errors > 100 mm 37 -> 37 and 9 -> 11 frames, events re-acquired
  /// within 2 frames 18 of 20 -> 18 of 20 (other events: seed 116's second cover never -> 1
  /// frame, 60's 7 -> 9, 101's first 0 -> 3) and 4 of 6 -> 6 of 6. Keeping the tracker's state unchanged by these measurements
  /// instead (reported only) kept the lost frames at 74 and 23 and left the close seed 101's
  /// cover at 12 frames (a wrong blob 1.3 m off); the gate on all passes
  /// (predicted_gate_all_passes) removed that blob but lost 18 frames on seed 27. false = off.
  bool predicted_gate = true;
  /// χ²(3) bound of the gate (16.27 = the 99.9 % quantile: an honest covariance rejects 1 in 1000
  /// correct re-acquisitions).
  double predicted_gate_chi2 = 16.27;
  double predicted_gate_sigma_m = 0.02;     ///< σ_c of the centroid–M_p offset, metres (see predicted_gate)
  /// Cap of the gate's prediction covariance (beyond the paper): P̂'s eigenvalues are clamped at
  /// predicted_gate_max_sigma_m² before σ_c² is added, so the gate stops growing once the
  /// prediction is this uncertain (with sigma_growth_m_per_frame = 5 mm it would otherwise widen
  /// by 5 mm per unmeasured frame without bound: ±0.4 m at χ² 16.27 after 19 frames, where any
  /// blob pair of the right shape passes). A handle still moving after a long cover then needs
  /// the ordinary passes. Chosen on the development seeds only (101, 1, 7, 19, 27, 63, 16, 60, 98,
  /// 116; 3×3 renders, 120 frames): the correct re-acquisition furthest from its prediction after
  /// a long cover (seed 116: 140 mm after 19 frames) needs √χ² · σ > 0.14 m, σ > 35 mm; the wrong
  /// one the uncapped gate let through (seed 1 frame 107: a blob 0.6 m from the prediction after 34
  /// frames, M_p 811 mm off) is rejected for σ < 150 mm; 50 mm lies between. Against no cap (with
  /// predicted_gate_check_midpoint): M_p errors > 100 mm 37 -> 36 (from 1.2 m) and 11 -> 11 (0.8 m),
  /// events re-acquired within 2 frames unchanged (19 of 20, 6 of 6), M_p median unchanged;
  /// lost frames 37 -> 50 (seed 1's last 13 frames stay lost instead of being predicted from the
  /// wrong blob, 0.8 m off). Metres; 0 = no cap.
  double predicted_gate_max_sigma_m = 0.05;
  /// The reported M_p of a prediction-gated measurement (computed from its I_p and far end as
  /// HandleTrack::mp is) must also lie within predicted_gate_chi2 of the predicted M_p (damped
  /// velocity, no centroid offset) under the same covariance: a pair whose centroids and ends'
  /// midpoint agree with the prediction may still have one end triangulated far off, which moves
  /// M_p along the wrong direction. false = only the centroid and ends' midpoint are checked.
  bool predicted_gate_check_midpoint = true;
  double predicted_gate_area_factor = 8.0;  ///< area factor of the gated pass (see reacquire_area_factor); 0 = any
  double predicted_gate_colour_dist = 90.0; ///< colour distance of the gated pass, 8-bit BGR levels (see reacquire_colour_dist); 0 = any
  /// The gated pass does not count the image border as a rim (BlobRanges::image_border_is_rim =
  /// false): a handle cut by the border (after a cover, with the camera close) is a candidate.
  bool predicted_gate_image_border = true;
  /// Whole-image search of the gated pass: tiles of this radius (at least 1.3 × the handle's last
  /// half length + 10 px) instead of tile_radius_px, so each tile's background colour is that of
  /// the handle's own surroundings (a thin, turned leaf between a wall and the room: a large tile
  /// merges the handle with the leaf's edge). Pixels; 0 = tile_radius_px.
  double predicted_gate_tile_radius_px = 60.0;
  /// The Mahalanobis check also on the ordinary and colour-gated passes' blob pairs (a wrong blob
  /// far from the prediction is then never taken). false: only the looser pass is checked. Tried
  /// and dropped: the check on those passes in the whole-image search only (camera from 0.8 m,
  /// evaluation seed 9104: it removes a colour-gated grey blob 0.72 m off after the cover; on the
  /// development seeds 207 then re-acquires neither event, vision mean 85 → 298 mm).
  bool predicted_gate_all_passes = false;
  /// Motion bound (beyond the paper; a maximum-velocity validation gate): a stereo blob pair whose
  /// triangulated centroid lies farther than motion_gate_radius_m + motion_gate_speed_m_per_frame ·
  /// n from the last measured centroid (n = frames since that measurement) is not the handle, in
  /// every pass. The image-space search region (ARMAR's circle; the whole image after
  /// full_search_after_frames) bounds the handle's motion across the viewing ray only: a blob
  /// elsewhere in the scene, or a wrong left/right pairing, can triangulate metres away along it,
  /// and a track re-acquired on such a blob then follows it. The handle moves with the leaf (and
  /// the camera with the robot), whose speed is bounded. Development seeds (101, 1, 7, 19, 27, 63,
  /// 16, 60, 98, 116; camera static): the true M_p moves ≤ 9.6 mm per frame, so 30 mm per frame
  /// is 3× that; 0.1 m covers the centroid's own jitter (a cut or colour-gated fragment's centroid
  /// moves by up to half the handle). Metres and metres per frame (the tracker has no clock: at
  /// 15 Hz 30 mm per frame is 0.45 m/s). Same seeds (3×3 renders, 120 frames), off → on: in-view
  /// measured M_p errors > 100 mm 36 → 31 (seed 27: a blob 0.8 m off after a cover and the
  /// wrong track after it are gone; its vision mean error in the fusion study 433 → 74 mm), lost
  /// frames 50 → 68 (seed 27 stays lost instead of following that blob), M_p median 10.1 → 10.0
  /// mm, events re-acquired within 2 frames 18 of 20 either way; camera from 0.8 m (seeds 101,
  /// 1, 7): > 100 mm 11 → 8, lost 11 → 19, 6 of 6 events either way. Tried and dropped (same
  /// seeds): the bound also on the pair's M_p (> 100 mm 31 → 37: after a wrong measurement it
  /// rejects the correct ones, seed 19 re-acquired after 3 frames instead of 0) and the
  /// prediction's velocity clamped to the speed (31 → 36). motion_gate_radius_m = 0: no bound.
  double motion_gate_radius_m = 0.1;
  double motion_gate_speed_m_per_frame = 0.03;  ///< see motion_gate_radius_m
  /// Hinge height gate (beyond the paper): once the door axis is known (SetHingeAxis), a stereo
  /// blob pair whose triangulated centroid lies more than hinge_gate_height_m from the last
  /// measured centroid's height along the axis is not the handle, in every pass. A handle rides on
  /// its leaf, and a turn about the hinge keeps its height however long it was hidden, while the
  /// motion bound (motion_gate_radius_m) grows with the frames since the measurement (1 m after a
  /// 30-frame cover). Only the height: the distance from the axis and the centroid's place along
  /// the handle change with the part of the handle a view shows. Metres; 0 = off. 0.2 m: with
  /// 0.08 m, development seed 208 (a vertical bar measured 4–12 cm high before its cover) lost its
  /// second re-acquisition, the gate anchored on those measurements; with 0.2 m the tracks of the
  /// 19 development seeds (101, 1, 7, 200–213, 16, 19; 3×3 renders, 120 frames) are identical
  /// to the gate off (only the reasons of some unmeasured frames name it), while evaluation seed
  /// 9104 seen from 0.8 m no longer takes a ceiling corner 0.5 m above the handle after its cover
  /// (a "measured" M_p 0.7 m off, and the re-acquisition blocked by the motion bound around it);
  /// development seeds 101, 1, 7, 200, 201, 203 from 0.8 m: one measurement fewer, seed 1's frame
  /// 114, whose M_p was 0.43 m off (0.41 m above the handle), the other tracks identical.
  double hinge_gate_height_m = 0.2;
  /// Beyond the paper: when a left candidate finds no right-image partner (K_min, epipolar) with
  /// its region's background and threshold, both views are segmented again with the threshold
  /// (kRobust colour distance) multiplied by this factor, compounding up to pair_retry_steps
  /// times, and the left blob under the candidate's centroid is paired again; both views stay
  /// segmented alike, so the blobs' ends still correspond. Parallax can put a bright background
  /// (a casing, a wall) next to the handle in one view only: there the handle merges with it into
  /// one border-touching region at the left view's threshold, while its brighter core stands
  /// apart in both (evaluation seed 9106, frame 66: the lever 2 px from the casing in the right
  /// image, 18 px in the left; threshold 56 merges it, 75 separates it in both views). Only in
  /// the passes that check the pair against the prediction (the prediction-gated one, and all
  /// with predicted_gate_all_passes): in every pass, the 19 development seeds (101, 1, 7, 16,
  /// 19, 200–213; 3×3 rays, 120 frames) gave 29 more measured frames but 10 more with M_p
  /// > 100 mm off, vision's mean position error 63.9 → 72.7 mm (seed 209: 32 → 133 mm). In
  /// the checked passes only, with vertical_row_disparity, off → on: measured frames 871 → 891,
  /// > 100 mm off 79 → 86, vision mean 61.3 → 62.2 mm, fused position (recommended) 7.69 →
  /// 7.68 mm, events re-acquired within 2 frames 37 of 38 either way; on seeds 214–223 (used for
  /// no choice) re-acquired 16 → 17 of 20, measured 385 → 392, > 100 mm 73 → 70. The added
  /// frames over 100 mm are partly hidden handles (a hand over them); fully visible ones are
  /// unchanged. 9106's second event: never → 0 frames. 1 or steps 0 = off.
  double pair_retry_threshold_factor = 1.35;
  int pair_retry_steps = 2;  ///< see pair_retry_threshold_factor; 0 = off
  /// Beyond the paper: … and when the raised thresholds find no partner either, both views are
  /// segmented once more at the candidate's threshold with a colour gate at the left blob's own
  /// mean colour (radius max(reacquire_gate_min_levels, reacquire_gate_spread_factor · its
  /// colour spread); chromaticity reacquire_gate_chroma), and the left blob under its centroid
  /// is paired again. The same surface has the same colour in both views, while what parallax
  /// puts next to the handle in one view (the leaf's dark edge) has another. Only in the passes
  /// that check the pair against the prediction. Evaluation seed 9106 from 0.8 m, frame 66: the
  /// lever back from its cover at the image's bottom edge (so only the prediction-gated pass,
  /// which does not count the image border as a rim, keeps it) and, in the right view, merged
  /// with the leaf's dark edge at every threshold. Figures with fragment_keeps_references.
  /// false = off.
  bool pair_retry_colour = true;
  /// Beyond the paper: a candidate blob that the searched circle cuts (PowerBlob::circle_rim_px
  /// > 0; a thin bar crossing the rim passes the border range max_rim_px_per_sqrt_area) is
  /// segmented again, with the same background and threshold, in a circle of the same radius (at
  /// least 1.3 × (the learned half-length + 10 px)) centred on its centroid, and replaced by the
  /// blob found there when that one is whole. A cut blob's end is the circle's, not the handle's:
  /// paired with the whole blob of the other view (whose search circle is larger by the disparity
  /// span), its two ends take different disparities and triangulate metres apart ("mismatched
  /// ends"). In the whole-image search the overlapping tiles already hold such a blob whole: there
  /// a cut candidate is tried right after the whole one that holds its centroid. A bar whose learned
  /// half-length came from a partly hidden blob gets a circle too small for it, and stays cut
  /// (development seed 208: the bar's lower end 206–258 px instead of 266). Camera from 0.8 m,
  /// evaluation seed 9104, the hand's event: the lever fully visible again at frame 36 but cut by
  /// a tile, refused for 3 frames ("mismatched ends") → measured at once. Development seeds (19,
  /// 3×3 rays, 120 frames), off → on: measured frames 891 → 881, > 100 mm off 86 → 86, in-view
  /// M_p median 11.6 → 11.5 mm, vision mean 62.2 → 62.4 mm, events re-acquired within 2 frames 37
  /// → 36 of 38; all of the changes but 3 frames on the bar seed 208, whose track diverges from its
  /// frame 9 on (its second cover 0 → 11 frames). Seeds 214–223 and the evaluation seeds from
  /// 1.2 m: unchanged. Tried with it and dropped: the same for the right view's blobs (a grey blob
  /// in the image corner then paired) and, for grey and black handles, the colour-gated pass
  /// without its chromaticity test (grey's chromaticity is theirs: development vision mean 62.4 →
  /// 65.5 mm, 214–223 64.5 → 65.1 mm). false = off.
  bool recentre_cut_blobs = true;
  /// Right-image ends by SAD patch matching along the epipolar line instead of the right blob's
  /// own ends (the patch straddles the door behind the proud lever: biased disparity).
  bool right_ends_by_patch = false;
  /// Area-based disparity of the ends (instead of the disparity of the blob's silhouette ends,
  /// which are different physical points when the leaf or the image border cuts the handle
  /// differently in the two views): the left blob's pixels (colour distance from the region's
  /// background above its threshold) are split into the halves at either end and each half is
  /// correlated (mean absolute grey difference, SAD) along the image rows of the right image,
  /// ±area_disparity_range_px around the blob pair's centroid disparity, sub-pixel by a parabola
  /// through the minimum. The ends keep their left-image pixels and right-image rows; their
  /// column disparity is the affine fit through the two halves' disparities (exact for a 3D line:
  /// inverse depth is affine in the image), their right-image rows on the epipolar line. Each
  /// half is matched both ways (left pixels into the right image and right into the left) and
  /// the direction with the lower residual kept (the view in which a part is hidden has no
  /// pixels without a correspondence). tip_rim_correction still applies to the far end.
  /// Horizontal-baseline rigs only (|t_y| ≤ 0.1·|t_x|); not for vertical bars
  /// (vertical_blob_axis_y). false: silhouette ends (the default). Development seeds (101, 1, 7,
  /// 19, 27, 63, 16, 60, 98, 116; 3×3 rays, 120 frames), off → on: in-view measured M_p errors
  /// > 100 mm 36 → 19 (frames with the handle partly hidden: median 110 → 45 mm), but the
  /// median over all 353 → 362 measured frames 10.0 → 22.1 mm (fully visible: 8.1 → 19.7 mm,
  /// ≈ 16 mm too near along the ray): off by default.
  bool area_disparity = false;
  /// Search half-range of area_disparity around the centroid disparity, pixels (>= 1).
  double area_disparity_range_px = 12.0;
  /// A blob whose image main axis has |e1.y| above this (within ≈ 45° of vertical) takes its
  /// depth from the centroid disparity (columns) instead of its ends' disparity.
  double vertical_blob_axis_y = 0.7;
  /// Beyond the paper: such a blob takes its ends' disparities from the row-wise disparity line
  /// instead (in each row crossed by both blobs, the right-minus-left difference of the mean
  /// columns of the segmented pixels near the blob's axis; least squares δ(y) = c0 + c1·y, exact
  /// for a 3D line on a row-aligned rig; RowDisparityLine in tracker.cpp), so a lever that points
  /// at the camera, which also crosses the rows, keeps the depth change along it. The centroid
  /// disparity gives both ends one depth and turns its 3D direction across the viewing ray
  /// (evaluation seed 9106, frame 66: 70° off the lever, so the prediction-gated pass refused it
  /// "not along the last handle direction"). Fewer than vertical_row_disparity_min_rows rows in
  /// both views, or a rig that is not row-aligned (|t_y| > 0.1 |t_x|): the centroid disparity.
  /// The 19 development seeds (as above, pair retry off), off → on: measured frames with M_p
  /// > 100 mm off 84 → 79, in-view M_p median 11.3 mm either way, vision mean position error
  /// 63.9 → 61.3 mm (seed 16: 238 → 191 mm; seed 208: 46 → 54 mm), fused position 7.70 →
  /// 7.69 mm, re-acquisition 37 of 38 either way. Seeds 214–223: > 100 mm 61 → 73 (seed 218: a
  /// lever 37–46 % visible behind a hand, taken for a vertical bar at 84 mm before, the lever
  /// model at 134 mm now), re-acquisition 16 of 20 either way. Without the kind switch and the
  /// significance test, seed 217's bar behind a hand went 73 → 236 mm.
  bool vertical_row_disparity = true;
  int vertical_row_disparity_min_rows = 6;  ///< see vertical_row_disparity (>= 3)
  /// The line is used only when its slope is significant: at least this many standard errors
  /// (from the rows' residuals; a hand over part of a bar in one view scatters them) …
  double vertical_row_disparity_min_t = 3.0;
  /// … and a disparity change between the two ends of at least this many pixels. Otherwise the
  /// centroid disparity (a vertical bar, whose depth does not change along it).
  double vertical_row_disparity_min_change_px = 1.0;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Configures the tracker for a handle kind: the blob rejection range of Eq. 3's eigenvalue ratio
/// σ1/σ2 (ARMAR §II-C rejects blobs by range; the paper's handles are levers) and the knob model
/// (HandleTrackerOptions::knob): "lever" or "bar" (elongated, σ1/σ2 >= 1.5, the defaults), "knob"
/// (round-ish with its rosette, 1 to 5: a knob and its neck seen obliquely reach ≈ 3.5, development
/// seed 212; knob = true) or "any" (>= 1); "bar" also turns vertical_row_disparity off (a bar
/// pull lies along the door face). Throws std::invalid_argument
/// on another name, leaving `options` unchanged. `ajar track --handle` and the stereo evaluation
/// (from the scene model's handle type) use it.
void SetHandleKind(HandleTrackerOptions& options, const std::string& kind);

/// The handle kind for SetHandleKind from the blob a tracker started at `box` would take (beyond
/// the paper, whose handles are levers): the power-image blob (ARMAR §II-C, segmented with the
/// "any" ranges in the circle HandleTracker::InitBox searches) nearest the box centre is a "knob"
/// when its eigenvalue ratio σ1/σ2 is below `knob_max_eigen_ratio`, else a "lever" (levers and bar
/// pulls share the elongated range and the model). nullopt when no blob is found. Meant for the
/// first frame, with the door closed: an open door turns a lever toward end-on. Development seeds
/// (the first frames of 24 rendered sequences, 3×3 renders): knobs 1.8–2.5, levers 3.4–22, bars
/// 19–320. Throws std::invalid_argument for an image that is not CV_8UC3.
std::optional<std::string> HandleKindFromBox(const cv::Mat& left_bgr, const Box2d& box,
                                             const HandleTrackerOptions& options = {},
                                             double knob_max_eigen_ratio = 3.0);

/// One tracker output (one stereo pair or mono frame).
struct HandleTrack {
  std::string status = "lost";   ///< measured | predicted | lost
  std::string reason;            ///< why not measured ("no blob in ROI", "no stereo match", ...)
  bool initialised = false;      ///< false until the first measurement (ip_img then unknown)
  Eigen::Vector2d ip_img = Eigen::Vector2d::Zero();              ///< I_p, left image pixels
  std::optional<Eigen::Vector2d> ip_img_right;                   ///< I_p in the right image (measured stereo)
  std::optional<Eigen::Vector2d> other_end_img;                  ///< the blob's other end, left image
  std::optional<Eigen::Vector3d> ip, mp, handle_axis;            ///< metres / unit, camera frame (stereo)
  std::optional<Eigen::Vector3d> far_end;                        ///< the blob's other end (lever tip), metres
  double far_end_radius_m = 0.0;  ///< the lever's radius at the far end (half its image width at the tip's depth), metres
  bool vertical_bar = false;     ///< the measured handle is a vertical bar (M_p = midpoint of its ends)
  int frames_unmeasured = 0;     ///< consecutive frames without a measurement
  double sigma_m = 0.0;          ///< current position σ, metres: √(largest eigenvalue of position_covariance)
  /// Covariance of M_p (camera frame, m²): measured = propagated from the end pixels through the
  /// triangulation (HandleTrackerOptions::pixel_sigma_px); predicted = the last one plus the
  /// growth. Zero when unknown (mono, not acquired).
  Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Zero();
  /// Covariance of far_end (measured stereo, m²): pixel_sigma_px² · J Jᵀ with J the Jacobian of
  /// the (rim-corrected) far end w.r.t. the blob ends' image coordinates. Zero when unknown. For
  /// an M_p taken along an externally known handle direction (StereoPipeline).
  Eigen::Matrix3d far_end_covariance = Eigen::Matrix3d::Zero();
  /// The measurement came from the colour-gated re-segmentation (HandleTrackerOptions::reacquire_by_colour);
  /// its covariances include the gate term (gate_sigma_m, gated_axial_sigma_m).
  bool colour_gated = false;
  double gate_sigma_m = 0.0;         ///< isotropic σ of the gate term (HandleTrackerOptions::gated_sigma_m), metres
  double gated_axial_sigma_m = 0.0;  ///< σ of the gate term along the handle direction (gated_axial_length_fraction · the learned length), metres
  /// The measurement came from the prediction-gated pass (HandleTrackerOptions::predicted_gate).
  bool prediction_gated = false;
  /// Squared Mahalanobis distance of the chosen blob pair's centroid (prediction-gated: the largest
  /// of it, its ends' midpoint's and, with predicted_gate_check_midpoint, its M_p's from the
  /// predicted M_p) from the prediction (HandleTrackerOptions::predicted_gate;
  /// χ²(3)); negative when not computed.
  double prediction_d2 = -1.0;
  /// Measured: the silhouette length (I_p to far end) minus the learned one, metres (0 until learned).
  double length_change_m = 0.0;
  double shape_sigma_m = 0.0;    ///< the shape-consistency σ in the covariances (HandleTrackerOptions::shape_sigma_factor), metres
  double sigma_rad = 0.0;        ///< current orientation σ, radians
  // Diagnostics for drawing.
  SearchRegion searched;                       ///< the left search region (radius 0 = whole image)
  std::vector<PowerBlob> left_blobs, right_blobs;
  int left_blob = -1, right_blob = -1;         ///< the chosen blobs
  /// 6×6 covariance (x y z roll pitch yaw): position_covariance (or sigma_m² · I when it is
  /// zero), orientation σ_rad² · I.
  Eigen::Matrix<double, 6, 6> Covariance() const;
};

/// Stateful handle tracker (STYLE habit 4: state lasts between calls). ARMAR §III-B.
/// Thread safety: not thread-safe; one tracker per sequence.
class HandleTracker {
 public:
  /// A rig with a right camera enables stereo; without one the tracker runs in mono (2D only).
  /// Throws std::invalid_argument on bad options or rig.
  explicit HandleTracker(Rig rig, HandleTrackerOptions options = {});

  /// Starts from a known interest point (left image pixels): the first Update searches around it.
  void InitAt(const Eigen::Vector2d& ip_img);
  /// Starts from a box (left image): the first Update searches the circle enclosing the box.
  void InitBox(const Box2d& box);
  /// Forgets everything; the next Update searches the whole image (auto initialisation).
  void Reset();

  /// Processes one frame. `right_bgr` empty (or a mono rig) = mono. Images CV_8UC3; throws
  /// std::invalid_argument on another type or a size different from the rig's.
  HandleTrack Update(const cv::Mat& left_bgr, const cv::Mat& right_bgr = cv::Mat());

  /// Changes Γ_R (left image, from the door centre toward the hinge) once the hinge side is known.
  void SetGammaR(const Eigen::Vector2d& gamma_r_img);

  /// Replaces the last measurement's M_p and its covariance by a refined one (camera frame; the
  /// StereoPipeline's M_p along the handle direction from N_p), so that predictions through an
  /// occlusion continue from it. Call right after the Update that measured it; ignored otherwise.
  void RefineLastMidpoint(const Eigen::Vector3d& mp, const Eigen::Matrix3d& covariance);

  /// Sets the door's hinge axis (camera frame; any point on it, unit direction) for the hinge
  /// motion model of the prediction (HandleTrackerOptions::hinge_prediction). Throws
  /// std::invalid_argument on a non-finite point or a zero direction.
  void SetHingeAxis(const Line3d& axis_camera);

  /// The options in use.
  const HandleTrackerOptions& options() const { return options_; }
  /// The learned I_p → M_p offset (metres), once known.
  std::optional<double> midpoint_offset_m() const;

 private:
  struct Measurement;
  /// One segmentation and matching attempt; `gate` restricts both views' masks to a colour.
  /// Appends its blobs to out.left_blobs.
  /// `loose`: the prediction-gated pass (HandleTrackerOptions::predicted_gate).
  std::optional<Measurement> Measure(const cv::Mat& left, const cv::Mat& right, const SearchRegion& region,
                                     bool whole_image, HandleTrack& out, const std::optional<ColourGate>& gate,
                                     bool loose = false);
  /// Squared Mahalanobis distance of a triangulated blob centroid from the prediction, nullopt
  /// when no prediction with a covariance exists (HandleTrackerOptions::predicted_gate).
  /// `centroid_offset` = false: the distance of an M_p from the predicted M_p (no centroid offset).
  std::optional<double> PredictionD2(const Eigen::Vector3d& centroid, bool centroid_offset = true) const;
  /// M_p from the triangulated I_p and far end as HandleTrack::mp reports it (vertical bar:
  /// midpoint of the ends; otherwise `offset_m` along the handle from I_p or the far end);
  /// `vertical` set when the bar is vertical (HandleTrackerOptions::vertical_bar_max_tilt_rad).
  /// `other_radius_m`: the blob's half width at the far end (the knob centre model), metres.
  Eigen::Vector3d MidpointFromEnds(const Eigen::Vector3d& ip, const Eigen::Vector3d& other, double offset_m, bool* vertical,
                                   double other_radius_m) const;
  /// The state change of a frame without a measurement (damped velocities or the hinge motion, grown gap).
  void AdvancePrediction();
  /// The hinge motion (camera frame) that carries the last measurement `frames_ahead` frames on
  /// (HandleTrackerOptions::hinge_prediction); nullopt when the model does not apply.
  std::optional<Eigen::Isometry3d> HingeMotion(int frames_ahead) const;
  /// Left-image displacement of a camera-frame point moved by `motion` (0 when either projection fails).
  Eigen::Vector2d ImageShift(const Eigen::Isometry3d& motion, const Eigen::Vector3d& point_camera) const;
  /// Covariance of the measured M_p propagated from the end pixels (HandleTrackerOptions::pixel_sigma_px).
  Eigen::Matrix3d MidpointCovariance(const Measurement& m, const HandleTrack& out) const;
  /// The midpoint of the baseline (left camera frame): the stereo viewpoint of a triangulated point.
  Eigen::Vector3d MidBaseline() const;
  /// Covariance of the measured (rim-corrected) far end (HandleTrack::far_end_covariance).
  Eigen::Matrix3d FarEndCovariance(const Measurement& m) const;

  Rig rig_;
  HandleTrackerOptions options_;
  bool stereo_ = false;
  bool initialised_ = false;
  std::optional<SearchRegion> init_region_;
  Eigen::Vector2d ip_img_ = Eigen::Vector2d::Zero(), vel_img_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d centre_img_ = Eigen::Vector2d::Zero();  // blob centroid
  double half_length_px_ = 0.0;
  std::optional<Eigen::Vector3d> ip_, mp_, axis_;
  Eigen::Vector3d vel_3d_ = Eigen::Vector3d::Zero();
  bool vel_3d_valid_ = false;  // vel_3d_ from two consecutive measurements
  Eigen::Matrix3d cov_mp_ = Eigen::Matrix3d::Zero();  // M_p covariance of the last measurement
  std::optional<Eigen::Vector3d> centre_offset_;  // last measured blob-pair centroid − M_p (camera frame; predicted_gate)
  std::optional<Eigen::Vector3d> last_centre3d_;  // last measured blob-pair centroid (camera frame; motion_gate_radius_m)
  int unmeasured_ = 0;
  // Hinge motion model (HandleTrackerOptions::hinge_prediction).
  std::optional<Line3d> hinge_axis_;
  int frame_ = 0;  // Update calls since the last Reset
  std::vector<std::pair<int, Eigen::Vector3d>> measured_mps_;  // (frame, measured M_p), recent ones
  struct LastMeasurement {
    Eigen::Vector2d ip_img, centre_img;
    std::optional<Eigen::Vector3d> ip, mp, axis, centre3d;
  };
  std::optional<LastMeasurement> last_;  // as measured (refined M_p), for the hinge prediction
  std::optional<Eigen::Isometry3d> hinge_this_frame_;  // HingeMotion(frames since the measurement + 1), set by Update
  bool vertical_bar_ = false;
  std::vector<double> lengths_m_;
  std::vector<double> raw_lengths_m_, radii_m_;  // silhouette length, far-end radius (first measurements)
  std::optional<double> learned_length_m_, learned_radius_m_;
  std::optional<double> learned_offset_m_;
  /// A measured blob's look: area (pixels), mean colour and colour spread (8-bit BGR levels).
  struct Appearance {
    double area_px, spread;
    Eigen::Vector3d colour;
  };
  std::vector<Appearance> window_;      // appearance window: the last learn_frames measurements taken in
  std::vector<Appearance> unlike_run_;  // consecutive measurements outside the model (learn_relearn_frames)
  double learned_area_px_ = 0.0;
  std::optional<Eigen::Vector3d> learned_colour_;
  std::optional<Eigen::Vector2d> last_axis_img_;  // last measured elongated blob's image main axis (max_image_axis_change_rad)
  int axis_img_frame_ = 0;                        // frame_ of the measurement that set last_axis_img_ (fragment_keeps_references)
  bool last_not_fragment_ = true;                 // the last measurement was no fragment (fragment_keeps_references)
  double learned_spread_ = 0.0;
  /// The learned area/colour/spread from the window (medians).
  void LearnAppearance();
  /// Whether a measured blob's look agrees with the learned one (learn_area_factor, learn_colour_dist).
  bool LikeLearned(double area_px, const Eigen::Vector3d& colour) const;
};

}  // namespace ajar::stereo
