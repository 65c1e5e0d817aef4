// DNN door/handle detector on ONNX Runtime or OpenCV dnn (DESIGN §3.1, issue 31): letterbox pre-processing, decoding of our
// own ONNX output and of the YOLOv5 / YOLOv8 layouts, class-aware NMS, boxes in original pixels.
// Both runtimes stay inside lib/src/detect (pimpl); this header needs only opencv2/core.
#pragma once

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"

namespace ajar {

/// How the network's single output tensor is laid out (DESIGN §3.1).
enum class OutputLayout {
  kAuto,    ///< decided from the output shape, the number of class names and the model's .json sidecar
  kAjar,    ///< ours: (1, N, 4+C) = x1 y1 x2 y2 in letterboxed input pixels, then C class probabilities
  kYoloV5,  ///< (1, N, 5+C) = cx cy w h, objectness, C class probabilities; score = obj · cls
  kYoloV8,  ///< (1, 4+C, N) = cx cy w h, C class probabilities (channels first: transposed before decoding)
};

/// "auto" | "ajar" | "yolov5" | "yolov8".
std::string ToString(OutputLayout layout);
/// Parses the names of ToString(); throws std::invalid_argument listing the valid names.
OutputLayout ParseOutputLayout(const std::string& name);

/// How DetectorOptions::tiles_per_side > 1 merges the candidates of the tile classes.
enum class TileMerge {
  kNms,        ///< class-aware NMS over the candidates of all passes (as without tiling)
  kBoxFusion,  ///< weighted boxes fusion (WeightedBoxFusion): the boxes of one object are averaged
};

/// "nms" | "fusion".
std::string ToString(TileMerge merge);
/// Parses the names of ToString(TileMerge); throws std::invalid_argument listing the valid names.
TileMerge ParseTileMerge(const std::string& name);

/// Which runtime executes the ONNX network (issue 31). Both take the same model files (fp32); an int8
/// QDQ model (models/tools/quantize.py) runs on ONNX Runtime only.
enum class InferenceEngine {
  kAuto,         ///< ONNX Runtime when it loads and accepts the model, else OpenCV dnn (a load note says why)
  kOnnxRuntime,  ///< ONNX Runtime (CPU execution provider, loaded at run time); an error when it cannot be loaded
  kOpenCv,       ///< OpenCV dnn (DNN_BACKEND_OPENCV, CPU): the reference the other engine is tested against
};

/// "auto" | "ort" | "opencv".
std::string ToString(InferenceEngine engine);
/// Parses the names of ToString(InferenceEngine); throws std::invalid_argument listing the valid names.
InferenceEngine ParseInferenceEngine(const std::string& name);

/// Whether the ONNX Runtime engine can run here (ProbeOnnxRuntime).
struct OnnxRuntimeStatus {
  bool compiled_in = false;  ///< libajar was built with the ONNX Runtime headers
  bool available = false;    ///< the library loaded and offers the C API version libajar was built for
  std::string version;       ///< e.g. "1.31.1"
  std::string library;       ///< the file that was loaded
  std::string error;         ///< why not, naming every library file tried
};

/// Loads ONNX Runtime (once per process) from `library`, or, when empty, from $AJAR_ONNXRUNTIME_LIB,
/// the library found at build time, the copy installed beside libajar, then the loader's search
/// path; reports what happened. Never throws.
OnnxRuntimeStatus ProbeOnnxRuntime(const std::filesystem::path& library = {});

/// Options of Detector. Thresholds are probabilities in [0, 1]; sizes are pixels.
struct DetectorOptions {
  std::filesystem::path model_path;  ///< ONNX file (required)
  /// Class names, one per line. Empty = `<model stem>.names` next to the model, else the `classes`
  /// array of `<model stem>.json`, else "class0", "class1", ... When given, the file must exist.
  std::filesystem::path names_path;
  /// Square network input side. 0 = the model's fixed input shape, else the sidecar's
  /// `input_size`, else 640. A value that contradicts a fixed-shape model is an error.
  int input_size_px = 0;
  OutputLayout layout = OutputLayout::kAuto;
  double score_threshold = 0.25;  ///< keep candidates with score > this
  double nms_iou = 0.45;          ///< suppress a box whose IoU with a kept, higher-scoring box is > this
  bool class_aware_nms = true;    ///< NMS within each class (true) or across all classes (false)
  int max_detections = 100;       ///< keep at most this many boxes after NMS, highest scores first
  std::vector<std::string> classes;  ///< keep only these class names; empty = all. Unknown names are an error.
  /// Also return the pre-NMS candidates above raw_score_threshold (for the k-means context stage,
  /// Klingbeil §III-A / DESIGN §3.2) in DetectionResult::raw.
  bool keep_raw = false;
  double raw_score_threshold = 0.01;
  /// Worker threads: ONNX Runtime's intra-op threads of this detector's sessions (0 = every logical
  /// core), or for OpenCV dnn cv::setNumThreads (process-wide; 0 = OpenCV's default).
  int num_threads = 0;
  /// The runtime (detector and re-scorer alike). kAuto: ONNX Runtime where it loads, else OpenCV dnn.
  InferenceEngine engine = InferenceEngine::kAuto;
  /// libonnxruntime.so.1 to load; empty = ProbeOnnxRuntime's search order.
  std::filesystem::path ort_library;
  /// Let ONNX Runtime's worker threads spin between work items (faster on an otherwise idle machine
  /// with spare cores, slower on a shared one; `make bench` measures both).
  bool ort_spinning = false;
  /// Tiled inference for small objects (slicing-aided inference, Akyon et al., ICIP 2022): besides
  /// the full-image pass the image is cut into tiles_per_side × tiles_per_side overlapping tiles,
  /// each letterboxed to the network input and so magnified, and the candidates of `tile_classes`
  /// found in the tiles join the full-image candidates before NMS. DoorDetect handles are ~12×16 px
  /// at a 512 input; 2×2 tiles give them ~1.4× more pixels. 1 = off. Costs 1 + n² forward passes.
  int tiles_per_side = 1;
  /// How far each tile reaches beyond its 1/n share of the image, as a fraction of the image side
  /// (half on each inner edge), so an object on a tile border is whole in one of the tiles.
  double tile_overlap = 0.15;
  /// Classes taken from the tiles (large objects cut by a tile border would give partial boxes);
  /// empty = all enabled classes. Names unknown to the model are an error when tiling is on.
  std::vector<std::string> tile_classes = {"handle"};
  /// With tiling, how the candidates of the tile classes from all passes are merged: weighted boxes
  /// fusion (WeightedBoxFusion) or the same NMS as the other classes. Ignored without tiling.
  TileMerge tile_merge = TileMerge::kBoxFusion;
  /// A candidate joins the fused box it overlaps most when their IoU is >= this (WeightedBoxFusion).
  double fusion_iou = 0.45;
  /// Front crops (issue 31; the location context of Klingbeil et al.: handles live on doors,
  /// cabinet and refrigerator fronts): after the full-image pass, its front boxes (`front_classes`,
  /// score >= front_min_score, NMS) are grown by front_crop_margin and grouped into at most
  /// `front_crops` regions (FrontCropRegions), each letterboxed to the network input and so
  /// magnified — a DoorDetect cabinet front is a median 12 % of the image side — and searched for
  /// `tile_classes`, whose candidates join the others as the tiles' do (tile_merge). 0 = off. Costs
  /// one forward pass per region; can be combined with tiles.
  int front_crops = 0;
  double front_min_score = 0.25;         ///< fronts below this score open no region
  double front_crop_margin = 0.15;       ///< each front box grown by this fraction of its width / height on each side
  /// A region spans at most this fraction of the image width and height (fronts are grouped into a
  /// region while their union stays within it; a larger front is a region of its own). 0.7 was
  /// chosen on DoorDetect val (the default profile's model, 4 regions: handle AP 0.374, 0.390,
  /// 0.415, 0.365 at 0.35, 0.5, 0.7, 1.0; smaller regions magnify more but lose the context).
  double front_crop_max_fraction = 0.7;
  /// A region magnified less than this over the full-image pass is not searched (it would repeat it).
  double front_crop_min_gain = 1.25;
  std::vector<std::string> front_classes = {"door", "cabinet_door", "refrigerator_door"};
  /// Second-stage re-scorer (issue 4): an ONNX binary classifier (models/handle_rescorer.onnx, made
  /// by models/tools/train_rescorer.py) run on a crop around every final detection of
  /// `rescorer_class` (RescorerCrop); its probability p replaces the score s by the weighted
  /// geometric mean CombineRescore(s, p, α) = s^(1−α) · p^α, and a box must still score above
  /// score_threshold. The two-stage "propose, then classify the region" scheme of R-CNN (Girshick et
  /// al., CVPR 2014) with the detector as the proposer. Crop size, context and α come from the
  /// model's `<stem>.json` sidecar. Empty = off.
  std::filesystem::path rescorer_path;
  /// α in [0, 1] of CombineRescore (0 = detector score only, 1 = classifier only); < 0 = the
  /// sidecar's `alpha`.
  double rescorer_alpha = -1.0;
  /// The class re-scored (its other classes pass unchanged). Unknown to the model = an error.
  std::string rescorer_class = "handle";

  /// Throws std::invalid_argument naming the first bad field.
  void Validate() const;
};

/// The letterbox geometry of one image: scaled by `scale`, placed at the top-left corner of an
/// input_w × input_h canvas padded with grey 114 (the same transform as the Python training and
/// evaluation code in models/). Original pixel = letterboxed pixel / scale.
struct Letterbox {
  double scale = 1.0;          ///< r = min(input_w / width, input_h / height)
  int resized_w = 0, resized_h = 0;  ///< max(1, round_half_even(width · r)), likewise height
  int input_w = 0, input_h = 0;
};

/// Computes the top-left letterbox of a width × height image for an input_w × input_h network.
Letterbox ComputeLetterbox(int width, int height, int input_w, int input_h);

/// Makes the letterboxed 8-bit BGR canvas (input_h × input_w, pad 114) of an 8-bit BGR image.
cv::Mat LetterboxImage(const cv::Mat& bgr8, const Letterbox& letterbox);

/// The network input of an 8-bit BGR image in one pass: the letterboxed canvas as a 1×3×H×W
/// CV_32F blob, RGB, values pixel / 255 (pad 114 / 255). Equals
/// cv::dnn::blobFromImage(LetterboxImage(bgr8, lb), 1/255, {}, {}, swapRB = true) to float rounding.
cv::Mat LetterboxBlob(const cv::Mat& bgr8, const Letterbox& letterbox);

/// Converts any image the detector accepts to 8-bit BGR: grey and BGRA are expanded/dropped,
/// 16-bit is scaled by 1/257, float is taken as [0, 1]. Appends what it did to `notes` when given.
/// Throws std::invalid_argument for an empty image or an unsupported channel count.
cv::Mat ToBgr8(const cv::Mat& image, std::vector<std::string>* notes = nullptr);

/// One decoded (anchor, class) candidate, box corners in letterboxed input pixels.
struct DetectionCandidate {
  int anchor = 0;
  int class_id = 0;
  float score = 0.0f;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
};

/// Decides the layout of an output of shape (1, A, B) (or (A, B)) holding `num_classes` classes
/// (-1 = unknown): B = 4+C → ajar, B = 5+C → yolov5, A = 4+C → yolov8; with C unknown only the
/// channels-first yolov8 shape (A < B) can be told apart. Throws std::runtime_error explaining
/// the ambiguity or the mismatch otherwise.
OutputLayout DetectOutputLayout(const std::vector<int>& shape, int num_classes);

/// Number of classes an output of `shape` holds in `layout` (not kAuto).
int NumClassesOf(const std::vector<int>& shape, OutputLayout layout);

/// Decodes a CV_32F output tensor into every (anchor, class) candidate with score > score_threshold
/// whose class is enabled (`class_enabled` empty = all). Candidates come out class-major (all of
/// class 0 in anchor order, then class 1, ...). Throws std::runtime_error on a shape that does not
/// fit the layout.
std::vector<DetectionCandidate> DecodeOutput(const cv::Mat& output, OutputLayout layout, double score_threshold,
                                             const std::vector<bool>& class_enabled = {});

/// Greedy NMS with the semantics of cv::dnn::NMSBoxes (candidates by decreasing score, stable; a
/// candidate is suppressed when its IoU with a kept one is > iou_threshold), within each class or
/// across all. Returns the kept indices by decreasing score (stable for ties). With max_kept > 0
/// each group stops after max_kept kept candidates for which `counts` is true (all when empty);
/// the result's top max_kept counting entries are the same as without the limit.
std::vector<int> NonMaximumSuppression(const std::vector<DetectionCandidate>& candidates, double iou_threshold,
                                       bool class_aware, int max_kept = 0, const std::vector<bool>& counts = {});

/// Weighted boxes fusion (Solovyev, Wang & Gabruseva, "Weighted boxes fusion: ensembling boxes from
/// different object detection models", Image Vis. Comput. 2021), with the cluster confidence taken
/// as the highest member score (the paper's "max" variant), for the candidates of the classes with
/// `fuse_class[class_id]` true. Within each class, candidates are visited by decreasing score
/// (stable); each joins the cluster whose current fused box it overlaps most when that IoU is
/// >= iou_threshold, else it starts a new cluster. A cluster's box is the score-weighted mean of its
/// members' corners; its score is its first (highest) member's. Returns one candidate per cluster
/// (anchor and class of the first member), by decreasing score (stable). The candidates of the other
/// classes are not returned. Why fusion for tiles: a handle is seen by the full pass and by one to
/// four magnified tiles; averaging those boxes localises a 10–30 px handle better than keeping one,
/// which on DoorDetect val raised handle AP@0.5 at 2×2 tiles from 0.348 (NMS) to 0.403.
std::vector<DetectionCandidate> WeightedBoxFusion(const std::vector<DetectionCandidate>& candidates, double iou_threshold,
                                                  const std::vector<bool>& fuse_class);

/// The regions of DetectorOptions::front_crops, in image pixels: the front boxes by decreasing
/// score, each grown by `margin` (a fraction of its width / height per side) and clipped to the
/// width × height image, join the first region whose union with them stays within
/// max_fraction × (width, height), else open a new region while there are fewer than `max_regions`
/// (a front larger than that bound is a region of its own; fronts beyond max_regions are dropped).
/// Regions magnified by less than `min_gain` over the whole image letterboxed to input_w × input_h
/// are left out. Greedy, so the result depends on the score order only.
std::vector<cv::Rect> FrontCropRegions(const std::vector<Detection>& fronts, int width, int height, int input_w, int input_h,
                                       int max_regions, double margin, double max_fraction, double min_gain);

/// Geometry of a re-scorer crop (DetectorOptions::rescorer_path), from the re-scorer's sidecar.
struct RescorerCropSpec {
  int size_px = 48;          ///< the crop is size_px × size_px (the classifier's input)
  double context = 2.0;      ///< crop side = context × the longer side of the box (image px)
  double min_side_px = 16;   ///< but at least this many image px
  /// p = mean of the classifier on the crop and on its left-right mirror (test-time flip; sidecar
  /// `flip_average`, default false). Doubles the classifier's batch.
  bool flip_average = false;
};

/// The re-scorer's input crop of an 8-bit BGR image around `box` (image pixels; clipped to the image
/// first): the square of side max(context · max(w, h), min_side_px) centred on the box, mapped to
/// size_px × size_px by cv::warpAffine (bilinear; outside the image grey 114), as crop() in
/// models/tools/train_rescorer.py. Returns 8-bit BGR.
cv::Mat RescorerCrop(const cv::Mat& bgr8, const Box2d& box, const RescorerCropSpec& spec);

/// The re-scored score s^(1−α) · p^α (weighted geometric mean of the detector score s and the
/// classifier probability p, both clamped to >= 1e-12), α in [0, 1].
double CombineRescore(double detector_score, double probability, double alpha);

/// The highest-scoring detection of class `class_name` with a score >= `min_score` (nullopt when
/// none): the box that starts a tracker on a sequence's first frame (`ajar track --init detect`),
/// the first stage of the pipeline (DESIGN §1) seeding the power-image tracker (§3.6). Ties keep
/// the earlier detection.
std::optional<Detection> BestDetection(const std::vector<Detection>& detections, const std::string& class_name,
                                       double min_score = 0.0);

/// A named detector configuration a user picks (`ajar detect --profile NAME`, issue 31): one row of
/// the AP–time table in eval/report.md. Profiles live in `detector_profiles.json` beside the models:
/// `{"profiles": {"fast": {"model": "handle_detector_int8.onnx", "engine": "ort", "tiles": 1,
/// "rescorer": "", "summary": "..."}, ...}, "default": "default"}`; file names are relative to that
/// folder.
struct DetectorProfile {
  std::string name;
  std::string summary;              ///< one line: what it is for, and its measured AP and ms
  std::filesystem::path model;      ///< absolute path of the detector ONNX
  std::filesystem::path rescorer;   ///< absolute path of the re-scorer ONNX; empty = none
  InferenceEngine engine = InferenceEngine::kAuto;
  int tiles_per_side = 1;
  int front_crops = 0;              ///< DetectorOptions::front_crops (`"front_crops"`, 0..16)
  /// The model used instead when ONNX Runtime cannot run here (`"opencv_model"`: the fp32 model an
  /// int8 profile was made from); empty = none.
  std::filesystem::path opencv_model;
};

/// The profiles of `<model_dir>/detector_profiles.json`, sorted by name, and the name of the default
/// one. Throws std::runtime_error naming the file for a missing or malformed file, an unknown
/// engine, a tile count outside 1..8, or a model file that does not exist.
struct DetectorProfiles {
  std::vector<DetectorProfile> profiles;
  std::string default_name;
  /// The profile called `name` ("" = the default); throws std::invalid_argument listing the names.
  const DetectorProfile& Get(const std::string& name) const;
};
DetectorProfiles LoadDetectorProfiles(const std::filesystem::path& model_dir);

/// `options` with the profile's model, engine, tiles and re-scorer set (the rest unchanged). When the
/// profile needs ONNX Runtime (engine ort, or an int8 model) and ProbeOnnxRuntime(options.ort_library)
/// says it cannot run here, its `opencv_model` on OpenCV dnn is used instead and `note` (when given)
/// says so; without an `opencv_model` the options stay as the profile says (the Detector then fails
/// with the reason).
DetectorOptions ApplyProfile(const DetectorProfile& profile, DetectorOptions options, std::string* note = nullptr);

/// What Detector::Detect found in one image, with timings and diagnostics.
struct DetectionResult {
  std::vector<Detection> detections;  ///< after NMS, highest score first, boxes in original pixels, clipped
  std::vector<Detection> raw;         ///< pre-NMS candidates > raw_score_threshold (only with keep_raw)
  int candidates = 0;                 ///< (anchor, class) pairs above score_threshold before NMS
  int image_width = 0, image_height = 0;
  Letterbox letterbox;
  int passes = 1;                     ///< forward passes run (1 + tiles_per_side² with tiling, + front crop regions)
  InferenceEngine engine = InferenceEngine::kOpenCv;  ///< the engine that ran (never kAuto)
  double preprocess_ms = 0, inference_ms = 0, postprocess_ms = 0;  ///< summed over the passes
  int rescored = 0;        ///< detections the re-scorer classified (0 without one)
  double rescore_ms = 0;   ///< crops + classifier forward pass + combination
  std::vector<std::string> diagnostics;  ///< conversions applied, boxes dropped after clipping
  double TotalMs() const { return preprocess_ms + inference_ms + postprocess_ms + rescore_ms; }
};

/// An ONNX detector loaded into ONNX Runtime or OpenCV dnn (DetectorOptions::engine). State lasts between calls (the network), so it is a
/// class (STYLE habit 4). Thread safety: not thread-safe; use one Detector per thread.
class Detector {
 public:
  /// Loads the model, its class names and sidecar, runs one warm-up pass to resolve the output
  /// layout and check the class count. Throws std::invalid_argument for bad options (including an
  /// input size that contradicts a fixed-shape model, or an unknown class in `classes`) and
  /// std::runtime_error naming the file for a missing or corrupt model / names file.
  explicit Detector(DetectorOptions options);
  ~Detector();
  Detector(Detector&&) noexcept;
  Detector& operator=(Detector&&) noexcept;
  Detector(const Detector&) = delete;
  Detector& operator=(const Detector&) = delete;

  /// Detects in one image (any size ≥ 1×1; grey, BGRA, 16-bit and float are converted, see
  /// ToBgr8). Throws std::invalid_argument for an empty image.
  DetectionResult Detect(const cv::Mat& image);

  const DetectorOptions& options() const;
  const std::vector<std::string>& class_names() const;
  OutputLayout layout() const;  ///< the resolved layout (never kAuto)
  InferenceEngine engine() const;  ///< the resolved engine (never kAuto)
  /// The engine with its version and, for ONNX Runtime, the library file.
  std::string engine_description() const;
  int input_width() const;
  int input_height() const;
  /// Where the input size, names and layout came from (one line each), for logs.
  const std::vector<std::string>& load_notes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ajar
