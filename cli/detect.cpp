// `ajar detect`: the DNN handle/door detector (DESIGN §3.1) over a batch of images, writing
// `ajar/1` lines with `detections` and, with --draw, pictures of the boxes.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/core/models.hpp"
#include "ajar/detect/detector.hpp"
#include "ajar/detect/draw.hpp"
#include "ajar/core/atomic_file.hpp"
#include "ajar/core/json_file.hpp"
#include "ajar/eval/detection_metrics.hpp"
#include "batch.hpp"

namespace ajar::cli {

namespace {

constexpr const char* kModelFile = "handle_detector.onnx";

/// The committed model in ajar::ModelSearchPath (--model-dir, $AJAR_MODEL_DIR, installed, source tree).
std::filesystem::path FindDefaultModel(const std::string& model_dir = "") {
  try {
    return RequireModel(kModelFile, model_dir);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(std::string(e.what()) + "\ngive --model FILE.onnx (make model trains " + kModelFile + ")");
  }
}

/// "  fast      summary" lines of the committed profiles, for --help; empty when none are found.
std::string ProfileHelp() {
  try {
    const auto p = LoadDetectorProfiles(FindDefaultModel().parent_path());
    std::string out;
    for (const auto& q : p.profiles)
      out += "\n  " + q.name + (q.name == p.default_name ? " (default)" : "") + ": " + q.summary;
    return out;
  } catch (const std::exception&) {
    return "";
  }
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct DetectArgs {
  BatchArgs batch;
  std::string model, names, layout = "auto", draw, format = "ajar";
  std::vector<std::string> classes;
  double threshold = 0.25, nms_iou = 0.45;
  int max_detections = 100, input_size = 0, threads = 0, tiles = 1;
  double tile_overlap = 0.15;
  int front_crops = 0;
  double front_min_score = DetectorOptions{}.front_min_score, front_crop_max_fraction = DetectorOptions{}.front_crop_max_fraction;
  std::vector<std::string> tile_classes = {"handle"};
  std::string tile_merge = "fusion";
  double fusion_iou = 0.45;
  std::string rescorer;
  double rescorer_alpha = -1.0;
  bool agnostic = false;
  std::string engine = "auto", ort_library, profile;
  bool ort_spinning = false;
};

}  // namespace

void AddDetectCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto a = std::make_shared<DetectArgs>();
  auto* sub = app.add_subcommand(
      "detect",
      "Detect doors and handles with the DNN detector (ONNX, on ONNX Runtime or OpenCV dnn) and write one ajar/1\n"
      "line per image\n"
      "with \"detections\": [{class, score, box: [x, y, w, h] in original pixels}] after class-aware NMS.\n"
      "Decodes our model's output and YOLOv5 (1,N,5+C) / YOLOv8 (1,4+C,N) outputs, so you can bring your own\n"
      "network (class names: <model>.names next to it, one per line). Unreadable images become \"error\"\n"
      "lines; the exit code is 1 when any failed. images/s and the median ms per image go to stderr.\n\n"
      "Models: --model-dir, else $AJAR_MODEL_DIR, else the installed share/ajar/models/, else the source tree's models/; without\n"
      "--model the 'default' profile of detector_profiles.json there is used (--profile fast|default|accurate).\n\n"
      "Examples:\n"
      "  ajar detect datasets/samples -r --out out/detections.jsonl --draw out/detect\n"
      "  ajar detect photo.jpg --classes handle --threshold 0.4\n"
      "  ajar detect photo.jpg --profile accurate   # slower, finds more of the small handles\n"
      "  ajar detect photo.jpg --tiles 2      # + 2x2 magnified tiles for small handles (5 passes)\n"
      "  ajar detect photo.jpg --engine opencv   # the OpenCV dnn reference engine instead of ONNX Runtime\n"
      "  ajar detect imgs/ --model yolov8n.onnx --names coco.names --layout yolov8 --input-size 640\n"
      "  ajar detect ../shared/datasets/doordetect/test/images --threshold 0.01 --out test.jsonl\n"
      "  ajar detect imgs/ -r --format yolo --out labels/     # labels/<same sub-folders>/<stem>.txt\n"
      "  ajar detect imgs/ --format coco --out results.json  # COCO detection results (pycocotools loadRes)");
  AddBatchOptions(*sub, a->batch);
  AddVideoOptions(*sub, a->batch);
  AddBagOptions(*sub, a->batch);
  sub->add_option("-p,--profile", a->profile,
                  "Detector profile: model, engine, tiles and re-scorer in one name, from detector_profiles.json beside "
                  "the models (used when no --model is given; --model, --engine, --tiles and --rescorer given as well "
                  "override it). Measured on DoorDetect, see eval/report.md:" + ProfileHelp());
  sub->add_option("-m,--model", a->model, "ONNX model (default: the profile's model)");
  sub->add_option("--names", a->names, "Class names file, one per line (default: <model>.names)");
  sub->add_option("-c,--classes", a->classes, "Keep only these classes, comma-separated (e.g. handle,door)")
      ->delimiter(',');
  sub->add_option("-t,--threshold", a->threshold, "Score threshold (0..1)")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  sub->add_option("--nms-iou", a->nms_iou, "NMS IoU threshold (0..1)")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  sub->add_flag("--agnostic-nms", a->agnostic, "NMS across classes instead of within each class");
  sub->add_option("--max-detections", a->max_detections, "At most this many boxes per image, 1..100000")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  sub->add_option("--layout", a->layout, "Output layout of the model")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "ajar", "yolov5", "yolov8"}));
  sub->add_option("--input-size", a->input_size, "Network input side in px (0 = from the model), 0..8192")
      ->capture_default_str()
      ->check(CLI::Range(0, 8192));
  sub->add_option("--threads", a->threads, "Inference threads, 0..256 (0 = the engine's default)")
      ->capture_default_str()
      ->check(CLI::Range(0, 256));
  sub->add_option("--engine", a->engine,
                  "Inference engine: ort (ONNX Runtime, 2-5x faster; runs int8 models), opencv (OpenCV dnn, the "
                  "reference) or auto (ort where it loads, else opencv with a warning)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "ort", "opencv"}));
  sub->add_option("--ort-library", a->ort_library,
                  "libonnxruntime.so.1 to load (default: $AJAR_ONNXRUNTIME_LIB, the one found at build time, the "
                  "installed copy, then the loader's path)");
  sub->add_flag("--ort-spinning", a->ort_spinning, "Let ONNX Runtime's threads spin between work items (idle machines)");
  sub->add_option("--format", a->format,
                  "Output: ajar (ajar/1 JSON Lines to --out), yolo (a label file per image, 'class cx cy w h score' "
                  "normalised, under the --out folder mirroring the input folders; class = line of the names file) "
                  "or coco (COCO detection results to --out: [{image_id, category_id, bbox, score, file_name}])")
      ->check(CLI::IsMember({"ajar", "yolo", "coco"}))
      ->capture_default_str();
  sub->add_option("--draw", a->draw, "Write each image with its boxes drawn to this folder (<stem>.png, mirroring the input folders)");
  sub->add_option("--tiles", a->tiles,
                  "Also run the network on NxN overlapping tiles and keep their --tile-classes boxes "
                  "(small handles; 1 + N^2 passes; 1 = off)")
      ->capture_default_str()
      ->check(CLI::Range(1, 8));
  sub->add_option("--tile-overlap", a->tile_overlap, "Tile overlap as a fraction of the image side")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.9));
  sub->add_option("--tile-classes", a->tile_classes, "Classes taken from the tiles, comma-separated")
      ->capture_default_str()
      ->delimiter(',');
  sub->add_option("--tile-merge", a->tile_merge,
                  "How the tile classes' boxes of all passes are merged: fusion (weighted boxes fusion, "
                  "averages the boxes of one object) or nms")
      ->capture_default_str()
      ->check(CLI::IsMember({"fusion", "nms"}));
  sub->add_option("--fusion-iou", a->fusion_iou, "IoU at which a box joins a fused box (--tile-merge fusion)")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 1.0));

  sub->add_option("--front-crops", a->front_crops,
                  "Also search up to N regions around the door, cabinet and fridge fronts the full pass found, each "
                  "magnified to the network input, for --tile-classes boxes (handles live on fronts); 0 = off")
      ->capture_default_str()
      ->check(CLI::Range(0, 16));
  sub->add_option("--front-min-score", a->front_min_score, "Fronts below this score open no --front-crops region")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--front-crop-max", a->front_crop_max_fraction,
                  "A --front-crops region spans at most this fraction of the image width and height (nearby fronts share one)")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 1.0));
  sub->add_option("--rescorer", a->rescorer,
                  "Second-stage handle re-scorer: ONNX classifier on a crop around each handle box, score =\n"
                  "det^(1-alpha) * p^alpha (e.g. models/handle_rescorer.onnx; crop and alpha from its .json)");
  sub->add_option("--rescorer-alpha", a->rescorer_alpha, "Exponent alpha in [0, 1] (< 0 = the re-scorer's sidecar)")
      ->capture_default_str()
      ->check(CLI::Range(-1.0, 1.0));

  sub->callback([a, sub, &flags, &exit_code] {
    DetectorOptions o;
    o.model_path = a->model.empty() ? FindDefaultModel(flags.model_dir) : std::filesystem::path(a->model);
    std::string profile_name;
    o.names_path = a->names;
    o.input_size_px = a->input_size;
    o.layout = ParseOutputLayout(a->layout);
    o.score_threshold = a->threshold;
    o.nms_iou = a->nms_iou;
    o.class_aware_nms = !a->agnostic;
    o.max_detections = a->max_detections;
    o.classes = a->classes;
    o.num_threads = a->threads;
    o.engine = ParseInferenceEngine(a->engine);
    o.ort_library = a->ort_library;
    o.ort_spinning = a->ort_spinning;
    o.tiles_per_side = a->tiles;
    o.tile_overlap = a->tile_overlap;
    o.tile_classes = a->tile_classes;
    o.tile_merge = ParseTileMerge(a->tile_merge);
    o.fusion_iou = a->fusion_iou;
    o.front_crops = a->front_crops;
    o.front_min_score = a->front_min_score;
    o.front_crop_max_fraction = a->front_crop_max_fraction;
    o.rescorer_path = a->rescorer;
    o.rescorer_alpha = a->rescorer_alpha;
    if (!a->profile.empty() || a->model.empty()) {
      // The profile's model, engine, tiles and re-scorer, unless given on the command line. Without
      // --profile and without a profiles file beside the default model, the model alone as before.
      const std::filesystem::path dir = FindDefaultModel(flags.model_dir).parent_path();
      std::error_code ec;
      if (!a->profile.empty() || std::filesystem::exists(dir / "detector_profiles.json", ec)) {
        const DetectorProfiles profiles = LoadDetectorProfiles(dir);
        const DetectorProfile& p = profiles.Get(a->profile);
        profile_name = p.name;
        const DetectorOptions given = o;
        std::string note;
        o = ApplyProfile(p, o, &note);
        if (!note.empty() && !flags.quiet) std::cerr << note << "\n";
        if (!a->model.empty()) o.model_path = given.model_path, o.names_path = given.names_path;
        if (sub->count("--names")) o.names_path = given.names_path;
        if (sub->count("--input-size")) o.input_size_px = given.input_size_px;
        if (sub->count("--engine")) o.engine = given.engine;
        if (sub->count("--tiles")) o.tiles_per_side = given.tiles_per_side;
        if (sub->count("--front-crops")) o.front_crops = given.front_crops;
        if (sub->count("--rescorer")) o.rescorer_path = given.rescorer_path;
      }
    }
    Detector detector(o);  // throws with the file named; main() prints it and exits 2
    if (!flags.quiet) {
      std::cerr << "detect: " << (profile_name.empty() ? "" : "profile " + profile_name + ", ") << "model "
                << o.model_path.string() << "\n";
      for (const auto& n : detector.load_notes()) std::cerr << "  " << n << "\n";
    }
    if (!a->draw.empty()) PrepareDrawDir(a->draw);
    // --format yolo / coco: the batch writes no JSON Lines; the sink writes each image's labels
    // (yolo) or collects the results written at the end (coco).
    BatchArgs batch = a->batch;
    std::set<std::filesystem::path> label_files;
    nlohmann::ordered_json coco = nlohmann::ordered_json::array();
    long long coco_id = 0;
    if (a->format == "yolo") {
      if (batch.out == "-") throw CLI::ValidationError("--format yolo", "needs --out FOLDER for the label files");
      PrepareDrawDir(batch.out);
      batch.jsonl = false;
      batch.sink = [&](const InputItem& item, const FrameResult& f) {
        // A video's frames: <video stem>_<frame>.txt (the frame lines carry "frame").
        char idx[16] = "";
        if (f.frame) std::snprintf(idx, sizeof(idx), "_%06d", *f.frame);
        const auto path = MirroredPath(batch, item, batch.out, std::string(idx) + ".txt", label_files);
        std::filesystem::create_directories(path.parent_path());
        WriteFileAtomically(path, FormatYoloLabels(*f.detections, detector.class_names(), *f.width, *f.height));
      };
    } else if (a->format == "coco") {
      batch.jsonl = false;
      batch.sink = [&](const InputItem& item, const FrameResult& f) {
        for (auto& r : CocoResults(coco_id++, item.image.string(), *f.detections, detector.class_names())) coco.push_back(std::move(r));
      };
    }

    std::vector<double> total_ms, pre_ms, inf_ms, post_ms, rescore_ms;
    long long passes = 0;
    const auto t0 = std::chrono::steady_clock::now();
    // One image or video frame: detect, time, draw. Pictures mirror the input tree (MirroredPath),
    // PNG like every --draw picture; a video's frames are <video stem>_<frame>.png.
    std::set<std::filesystem::path> pictures;
    auto detect_one = [&](const cv::Mat& img, const InputItem& item, const std::string& suffix, const std::string& caption) {
      DetectionResult r = detector.Detect(img);
      total_ms.push_back(r.TotalMs());
      pre_ms.push_back(r.preprocess_ms);
      inf_ms.push_back(r.inference_ms);
      post_ms.push_back(r.postprocess_ms);
      rescore_ms.push_back(r.rescore_ms);
      passes += r.passes;
      FrameResult f;
      f.width = img.cols;
      f.height = img.rows;
      if (!a->draw.empty()) {
        cv::Mat pic = img.clone();
        DetectionDrawOptions d;
        d.caption = caption;
        DrawDetections(pic, r.detections, d);
        WritePicture(MirroredPath(batch, item, a->draw, suffix + ".png", pictures), pic, f);
      }
      f.detections = std::move(r.detections);
      return f;
    };
    batch.video_process = [&](const InputItem& video, const std::vector<cv::Mat>& frames, const VideoFrame& vf) {
      char idx[16], cap[64];
      std::snprintf(idx, sizeof(idx), "_%06d", vf.index);
      std::snprintf(cap, sizeof(cap), " frame %d  t %.3f s", vf.index, vf.t_s);
      return detect_one(frames[0], video, idx, video.image.filename().string() + cap);
    };
    batch.bag_process = [&](const InputItem& bag, PerceptionFrame& frame, int k) {
      char idx[16], cap[64];
      std::snprintf(idx, sizeof(idx), "_%06d", k);
      std::snprintf(cap, sizeof(cap), " frame %d  t %.3f s", k, frame.t_s.value_or(0.0));
      return detect_one(frame.left_bgr, bag, idx, bag.image.filename().string() + cap);
    };
    exit_code = RunBatch(batch, flags, "images", [&](const InputItem& item) {
      return detect_one(LoadImageBgr(item.image), item, "", item.image.filename().string());
    });
    if (a->format == "coco") {
      if (batch.out == "-") std::cout << coco.dump() << std::endl;
      else WriteJsonFile(coco, batch.out);
      if (!std::cout) throw std::runtime_error("cannot write the COCO results to stdout");
    }
    const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!flags.quiet && !total_ms.empty()) {
      char line[384];
      char rescore[64] = "";
      if (!o.rescorer_path.empty()) std::snprintf(rescore, sizeof(rescore), ", re-score %.1f", Median(rescore_ms));
      std::snprintf(line, sizeof(line),
                    "detect: %zu images in %.2f s = %.1f images/s; median %.1f ms per image "
                    "(pre %.1f, inference %.1f, post %.1f%s ms) at %dx%d x %.2f passes (mean), layout %s, engine %s\n",
                    total_ms.size(), wall_s, total_ms.size() / std::max(wall_s, 1e-9), Median(total_ms),
                    Median(pre_ms), Median(inf_ms), Median(post_ms), rescore, detector.input_width(),
                    detector.input_height(), static_cast<double>(passes) / static_cast<double>(total_ms.size()),
                    ToString(detector.layout()).c_str(), ToString(detector.engine()).c_str());
      std::cerr << line;
    }
  });
}

}  // namespace ajar::cli
