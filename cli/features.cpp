// `ajar features`: handle boxes (detector or truth file) + depth / laser -> key features p1, p2,
// v1, turn and the KMR iiwa handle task frame with covariance (DESIGN §3.3–3.5, §3.9).
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <memory>
#include <sstream>

#include "ajar/core/models.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/detect/detector.hpp"
#include "ajar/perception/door_perception.hpp"
#include "batch.hpp"

namespace ajar::cli {

namespace fs = std::filesystem;

namespace {

struct FeaturesArgs {
  BatchArgs batch;
  std::string rig;
  std::string boxes = "detect";
  std::string sensor = "auto";
  std::string keypoints;
  std::string prior;
  std::string draw;
  std::string model;
  double score_threshold = 0.25;
  int detector_tiles = 1;
  std::string detector_rescorer;
  std::string detector_profile;
  bool no_context = false;
  std::string context = "prior";
  bool constant_keypoints = false;
  bool kmr_mask_only = false;
  bool box_keypoints = false;
  bool laser_raw_psi = false;
  double laser_unverified_sigma_m = features::LaserFusionOptions{}.unverified_front_sigma_m;
  bool no_cut_bars = false;
  double kind_parallax_m = 0.05;
  double frame_rate_hz = 15.0, time_offset_s = 0.0;  // each line's t_s = time_offset + k / frame_rate
  std::string frame_id;                              // empty: the rig's camera_name
  double image_search_grow = features::HandleImageOptions{}.search_grow_fraction;
  double image_search_grow_px = features::HandleImageOptions{}.search_grow_px;
};

// Truth boxes by image stem: handle inputs and front boxes of one frame.
struct TruthBoxes {
  std::vector<features::HandleInput> handles;
  std::vector<Detection> fronts;
  std::optional<std::string> error;  ///< a box of this image is no box: the image fails with this
};

std::map<std::string, TruthBoxes> LoadTruthBoxes(const fs::path& file) {
  std::map<std::string, TruthBoxes> out;
  for (const FrameResult& f : ReadJsonl(file)) {
    TruthBoxes tb;
    if (f.objects)
      for (const ObjectResult& o : *f.objects) {
        if (!o.box) continue;
        const Box2d& b = *o.box;
        if (!(std::isfinite(b.x) && std::isfinite(b.y) && std::isfinite(b.w) && std::isfinite(b.h) && b.w >= 1 && b.h >= 1)) {
          // A box that is no box: this image gets an error line (the others go on).
          tb.error = file.string() + ": " + f.image + ": " + o.class_name + " box [" + std::to_string(b.x) + ", " +
                     std::to_string(b.y) + ", " + std::to_string(b.w) + ", " + std::to_string(b.h) +
                     "] is not finite or smaller than 1 x 1 px";
          continue;
        }
        if (f.width && f.height && (b.x >= *f.width || b.y >= *f.height || b.x + b.w <= 0 || b.y + b.h <= 0)) {
          tb.error = file.string() + ": " + f.image + ": " + o.class_name + " box [" + std::to_string(b.x) + ", " +
                     std::to_string(b.y) + ", " + std::to_string(b.w) + ", " + std::to_string(b.h) +
                     "] lies outside the " + std::to_string(*f.width) + "x" + std::to_string(*f.height) + " image";
          continue;
        }
        if (o.class_name == "handle") {
          features::HandleInput h;
          h.detection = Detection{"handle", 1.0, *o.box};
          tb.handles.push_back(h);
        } else {
          tb.fronts.push_back(Detection{o.class_name, 1.0, *o.box});
        }
      }
    out[fs::path(f.image).stem().string()] = std::move(tb);
  }
  return out;
}

}  // namespace

void AddFeaturesCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto a = std::make_shared<FeaturesArgs>();
  auto* sub = app.add_subcommand(
      "features",
      "Turn handle boxes into 3D key features (p1 axis point, p2 push point, v1 door normal, turn) and the handle "
      "task frame with its 6x6 covariance, from the depth image (masked RANSAC door plane, KMR iiwa) or the laser "
      "scan (Klingbeil Eq. 1) found beside each image by stem. Writes ajar/1 objects.\n\n"
      "Examples:\n  ajar features datasets/samples/mixed/frames --rig datasets/samples/mixed/rig.yaml "
      "--boxes truth=datasets/samples/mixed/truth.jsonl --draw out/features\n"
      "  ajar features frames/ --rig rig.yaml --sensor laser --out features.jsonl\n"
      "  ajar features recording.bag --topics image=/camera/color/image_raw,depth=/camera/aligned_depth_to_color/image_raw,"
      "camera_info=/camera/color/camera_info   (ROS 1 bag; the rig from camera_info)");
  AddBatchOptions(*sub, a->batch);
  sub->add_option("--rig", a->rig, "Rig file (cameras, laser_from_camera, gravity); a ROS bag input without one: the "
                                   "cameras of its --topics camera_info");
  sub->add_option("--boxes", a->boxes, "Where the handle boxes come from: 'detect' (the DNN detector + context) or "
                                       "'truth=FILE' (boxes of an ajar/1 truth file, matched by image stem)")
      ->capture_default_str();
  sub->add_option("--sensor", a->sensor, "3D source: depth, laser or auto (depth, else laser)")->capture_default_str();
  sub->add_option("--keypoints", a->keypoints, "Keypoint model (default models/keypoints.json)");
  sub->add_option("--prior", a->prior, "Location prior for --boxes detect (default models/handle_prior.json)");
  sub->add_option("--model", a->model, "Detector ONNX model for --boxes detect (default models/handle_detector.onnx)");
  sub->add_option("--score-threshold", a->score_threshold, "Detector score threshold after NMS, 0..1")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 1.0));
  sub->add_option("--detector-tiles", a->detector_tiles,
                  "With --boxes detect: also detect handles in NxN magnified tiles (ajar detect --tiles; 1 = off)")
      ->capture_default_str()
      ->check(CLI::Range(1, 8));
  sub->add_option("--detector-profile", a->detector_profile,
                  "With --boxes detect: a detector profile of detector_profiles.json beside the models (fast, default, "
                  "accurate: ajar detect --profile; --model, --detector-tiles and --detector-rescorer given as well "
                  "override it). Without it, the detector is models/handle_detector.onnx alone, as the features "
                  "figures in eval/report.md were measured");
  sub->add_option("--detector-rescorer", a->detector_rescorer,
                  "With --boxes detect: re-score the handle boxes with this second-stage ONNX (ajar detect --rescorer, "
                  "e.g. models/handle_rescorer.onnx; its .json sidecar beside it). Trained mostly on DoorDetect photos: "
                  "on ajar's rendered frames it lowered the detection recall (dev seed 201, 2x2 tiles: 97.5 -> 96.8 %)")
      ->check(CLI::ExistingFile);
  sub->add_option("--context", a->context,
                  "With --boxes detect: the context steps to run (Klingbeil III-A), a comma list of prior (height "
                  "prior when the rig knows its height, else the image location prior), kmeans, band "
                  "(at most two handles at one height); 'none' = the detector's NMS boxes as they are. Default: the prior "
                  "alone (k-means and the band lost target handles on rendered and DoorDetect images; eval/report.md); "
                  "prior,kmeans,band = Klingbeil's full recipe")
      ->capture_default_str();
  sub->add_flag("--no-context", a->no_context, "With --boxes detect: no context step at all (= --context none)");
  sub->add_flag("--constant-keypoints", a->constant_keypoints,
                "Use the paper's constant alpha, beta, gamma (no view-dependent keypoint model)");
  sub->add_flag("--kmr-mask-only", a->kmr_mask_only,
                "Depth: only the KMR iiwa mask above the box (no fallback masks below / beside it)");
  sub->add_flag("--box-keypoints", a->box_keypoints,
                "p1 / p2 from the box keypoints (alpha, beta, gamma) only, not measured on the handle's own "
                "depth pixels (depth) or its silhouette in the colour image (laser)");
  sub->add_flag("--laser-raw-psi", a->laser_raw_psi,
                "Laser: Klingbeil's Eq. 1 on the raw scan points of the neighbourhood Psi (not on the fitted door line)");
  sub->add_option("--laser-unverified-sigma", a->laser_unverified_sigma_m,
                  "Laser: metres of plane offset (sigma, along the viewing ray) added to the covariance of a cabinet or "
                  "drawer front whose bottom edge the image border cuts, so its crossing of the scan plane cannot be "
                  "checked (scan_plane_unverified: true); 0 = off")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  sub->add_flag("--no-cut-bars", a->no_cut_bars,
                "A bar pull cut by the image border gets status lost (default: p1 = its visible part's midpoint, "
                "with the unknown hidden length in the covariance along the bar; cut_by_image_border: true)");
  sub->add_option("--image-search-grow", a->image_search_grow,
                  "Laser: the handle's silhouette is followed past its box (a detector box that cuts an end off) up to "
                  "this fraction of the box's width (height) plus --image-search-grow-px on each side, only where it "
                  "crosses the box's edge")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  sub->add_option("--image-search-grow-px", a->image_search_grow_px, "Pixels added to --image-search-grow on each side (0 and 0: the box alone)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  sub->add_option("--kind-parallax", a->kind_parallax_m,
                 "Box keypoints: metres per unit view tangent taken off the box width before the lever/knob decision "
                 "(0 = the width as is, with the 10 cm / wider-than-high rule), 0..1")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 1.0));
  sub->add_option("--frame-id", a->frame_id,
                  "frame_id of the task frames (ROS header.frame_id); default: the left camera's camera_name in the rig");
  sub->add_option("--frame-rate", a->frame_rate_hz, "Input k is at time --time-offset + k / rate (each line's t_s), 0.001..10000")
      ->capture_default_str()
      ->check(FiniteRange(1e-3, 1e4));
  sub->add_option("--time-offset", a->time_offset_s, "Time of the first input (t_s), seconds")
      ->capture_default_str()
      ->check(FiniteRange(-1e9, 1e9));
  sub->add_option("--draw", a->draw, "Folder for pictures with keypoints and task-frame axes (<stem>.png)");
  AddBagOptions(*sub, a->batch);
  sub->callback([a, sub, &flags, &exit_code] {
    DoorPerceptionOptions po;
    po.model_dir = flags.model_dir;
    po.mode = PerceptionMode::kFeatures;
    context::ContextOptions& copt = po.context;
    copt.use_prior = copt.use_kmeans = copt.use_band = false;
    if (!a->no_context && a->context != "none") {
      std::stringstream ss(a->context);
      for (std::string step; std::getline(ss, step, ',');) {
        if (step == "prior") copt.use_prior = true;
        else if (step == "kmeans") copt.use_kmeans = true;
        else if (step == "band") copt.use_band = true;
        else throw CLI::ValidationError("--context", "unknown step '" + step + "' (expected prior, kmeans, band or none)");
      }
    }
    features::FeatureOptions& opts = po.features;
    opts.sensor = features::ParseSensorMode(a->sensor);
    opts.view_keypoints = !a->constant_keypoints;
    opts.depth_fallback_masks = !a->kmr_mask_only;
    opts.handle_from_depth = !a->box_keypoints;
    opts.handle_from_image = !a->box_keypoints;
    opts.laser.psi_on_line = !a->laser_raw_psi;
    opts.laser.unverified_front_sigma_m = a->laser_unverified_sigma_m;
    opts.handle.measure_cut_bars = opts.image.measure_cut_bars = !a->no_cut_bars;
    opts.kind_parallax_m = a->kind_parallax_m;
    opts.image.search_grow_fraction = a->image_search_grow;
    opts.image.search_grow_px = a->image_search_grow_px;
    if (!(a->kind_parallax_m > 0)) opts.lever_min_width_m = 0.10;
    po.keypoints_path = a->keypoints;
    po.prior_path = a->prior;
    std::map<std::string, TruthBoxes> truth;
    if (a->boxes.rfind("truth=", 0) == 0) {
      truth = LoadTruthBoxes(a->boxes.substr(6));
      po.load_detector = false;
    } else if (a->boxes != "detect") {
      throw CLI::ValidationError("--boxes", "expected 'detect' or 'truth=FILE', got '" + a->boxes + "'");
    }
    if (po.load_detector) {
      DetectorOptions& dopt = po.detector;
      dopt.model_path = a->model;
      dopt.score_threshold = a->score_threshold;
      dopt.tiles_per_side = a->detector_tiles;
      dopt.rescorer_path = a->detector_rescorer;
      if (!a->detector_profile.empty()) {
        // The profile, then what was given on the command line over it.
        const fs::path dir = RequireModel("detector_profiles.json", flags.model_dir).parent_path();
        std::string note;
        const DetectorOptions given = dopt;
        dopt = ApplyProfile(LoadDetectorProfiles(dir).Get(a->detector_profile), dopt, &note);
        if (!note.empty() && !flags.quiet) std::cerr << note << "\n";
        if (!a->model.empty()) dopt.model_path = given.model_path;
        if (sub->count("--detector-tiles")) dopt.tiles_per_side = given.tiles_per_side;
        if (sub->count("--detector-rescorer")) dopt.rescorer_path = given.rescorer_path;
        if (!flags.quiet) std::cerr << "features: detector profile " << a->detector_profile << ", model " << dopt.model_path.string() << "\n";
      }
    }
    po.draw = !a->draw.empty();
    po.frame_rate_hz = a->frame_rate_hz;
    po.time_offset_s = a->time_offset_s;
    po.frame_id = a->frame_id;
    if (a->rig.empty() && a->batch.topics.empty()) throw CLI::RequiredError("--rig");
    const Rig rig = a->rig.empty() ? RigFromBag(a->batch) : LoadRigWarning(a->rig, flags);
    DoorPerception perception(rig, po);
    if (!flags.quiet)
      for (const auto& n : perception.notes())
        if (n.rfind("detector ", 0) != 0) std::cerr << "ajar features: " << n << "\n";
    if (!a->draw.empty()) PrepareDrawDir(a->draw);
    PerceptionFrameLoad load;
    load.right = false;
    load.depth = opts.sensor != features::SensorMode::kLaser;  // only the siblings the sensor uses are read
    load.scan = opts.sensor != features::SensorMode::kDepth;
    // With --sensor auto, a sibling that cannot be read is a warning on the line and the other
    // sensor carries on; both unreadable fail the input.
    load.tolerate_one_sensor = opts.sensor == features::SensorMode::kAuto;
    int index = -1;
    std::set<fs::path> pictures;
    // A bag's frames: the topics give the image, depth and scan; t_s is the image's stamp.
    a->batch.bag_process = [&](const InputItem& bag, PerceptionFrame& frame, int k) {
      if (!po.load_detector) throw std::runtime_error("--boxes truth=FILE names images by stem: not with a bag input");
      if (opts.sensor == features::SensorMode::kDepth) frame.scan.reset();
      if (opts.sensor == features::SensorMode::kLaser) frame.depth_m = cv::Mat();
      if (frame.depth_m.empty() && !frame.scan)
        throw std::runtime_error("no depth image and no scan for --sensor " + a->sensor + " (--topics depth=/topic or scan=/topic)");
      PerceptionResult pr = perception.Process(frame);
      if (!a->draw.empty()) {
        char idx[16];
        std::snprintf(idx, sizeof(idx), "_%06d.png", k);
        WritePicture(MirroredPath(a->batch, bag, a->draw, idx, pictures), pr.picture, pr.frame);
      }
      return pr.frame;
    };
    exit_code = RunBatch(a->batch, flags, "images", [&](const InputItem& item) {
      const double t_s = a->time_offset_s + ++index / a->frame_rate_hz;  // counted before anything can fail
      PerceptionFrame frame = LoadPerceptionFrame(item, load);
      frame.t_s = t_s;
      if (!flags.quiet)
        for (const auto& w : frame.warnings) std::cerr << "warning: " << w << " (the other sensor is used)\n";
      if (!po.load_detector) {
        auto it = truth.find(item.stem);
        if (it == truth.end()) throw std::runtime_error("no truth boxes for image stem '" + item.stem + "'");
        if (it->second.error) throw std::runtime_error(*it->second.error);
        frame.handles = it->second.handles;
        frame.fronts = it->second.fronts;
      }
      PerceptionResult pr = perception.Process(frame);
      if (!a->draw.empty()) WritePicture(MirroredPath(a->batch, item, a->draw, ".png", pictures), pr.picture, pr.frame);
      return pr.frame;
    });
  });
}

}  // namespace ajar::cli
