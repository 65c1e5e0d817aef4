// Detection metrics of the evaluation protocol (DESIGN §6): per-class AP@0.5 with VOC all-point
// interpolation, mAP, Klingbeil's recognition rate and the KMR iiwa detection rate with
// highest-confidence selection; YOLO label files.
#pragma once

#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"

namespace ajar {

/// One labelled (ground-truth) box, pixels of the original image.
struct GroundTruthBox {
  std::string class_name;
  Box2d box;
};

/// One evaluated image: what the detector reported and what is labelled.
struct EvalImage {
  std::string image;
  std::vector<Detection> detections;
  std::vector<GroundTruthBox> truth;
};

/// Reads a YOLO label file (`class cx cy w h` per line, normalised to [0, 1]) into pixel boxes of
/// a width × height image; class ids index `class_names`. A missing file means "no objects"
/// (YOLO convention) and gives an empty list; blank lines are skipped. Throws std::runtime_error
/// "FILE: line N: ..." for a malformed line or a class id out of range.
std::vector<GroundTruthBox> ReadYoloLabels(const std::filesystem::path& file, const std::vector<std::string>& class_names,
                                           int width, int height);

/// Detections as the lines of a YOLO label file for a width × height image, the format of
/// `yolo predict --save-txt --save-conf`: `class cx cy w h score` per box, class = the box's index
/// in `class_names`, centre and size normalised to [0, 1] (6 decimals), the score last (5 decimals;
/// left out with `with_score` false, which gives training labels). ReadYoloLabels reads them back
/// (the score column is ignored there). Throws std::invalid_argument for a class not in
/// `class_names` or a size below 1 px.
std::string FormatYoloLabels(const std::vector<Detection>& detections, const std::vector<std::string>& class_names,
                             int width, int height, bool with_score = true);

/// Detections of one image as COCO detection results (the list `pycocotools` COCO.loadRes reads):
/// one `{"image_id", "category_id", "bbox": [x, y, w, h] px, "score", "file_name"}` per box,
/// category_id = the class's index in `class_names` (0-based, as in the YOLO labels); file_name is
/// an extra key COCO readers ignore. Throws std::invalid_argument for a class not in `class_names`.
nlohmann::ordered_json CocoResults(long long image_id, const std::string& file_name,
                                   const std::vector<Detection>& detections, const std::vector<std::string>& class_names);

/// VOC all-point interpolated average precision (PASCAL VOC 2010+ devkit `VOCap`): the area
/// under the precision envelope p_interp(r) = max_{r' >= r} p(r'), with sentinels (0, 0) and
/// (1, 0). `recall` is non-decreasing; both have one entry per ranked detection.
double VocAllPointAp(const std::vector<double>& recall, const std::vector<double>& precision);

/// A precision–recall curve over detections ranked by decreasing score.
struct PrCurve {
  std::vector<double> score, recall, precision;  ///< one entry per ranked detection
};

/// AP of one class.
struct ClassMetrics {
  std::string class_name;
  int num_truth = 0;        ///< labelled boxes of the class
  int num_detections = 0;   ///< reported boxes of the class
  int true_positives = 0;   ///< over all ranks
  double ap = std::numeric_limits<double>::quiet_NaN();  ///< NaN when the class has no labels
  PrCurve curve;
};

/// Options of EvaluateDetections.
struct DetectionEvalOptions {
  double ap_iou = 0.5;             ///< a detection is a true positive at IoU >= this (AP@0.5)
  std::string handle_class = "handle";
  double recognition_iou = 0.5;    ///< Klingbeil: correct when IoU > this ("overlap exceeds 50 %")
  double detection_iou = 0.5;      ///< KMR iiwa: correct when IoU >= this (mAP@0.5IoU convention)
  double operating_threshold = 0.25;  ///< KMR iiwa: handle boxes below this score are not reported
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// A top-box rate over the images that have at least one labelled handle.
struct TopBoxRate {
  int images = 0;  ///< images with >= 1 labelled handle
  int hits = 0;    ///< of those, images whose selected box matches a labelled handle
  double rate = std::numeric_limits<double>::quiet_NaN();  ///< hits / images (NaN when images = 0)
  int negative_images = 0;  ///< images without a labelled handle
  int false_alarms = 0;     ///< of those, images where a handle box is selected anyway
};

/// Everything DESIGN §6 asks of a detection run.
struct DetectionEvaluation {
  std::vector<ClassMetrics> classes;  ///< in the order of the class names given
  double map = std::numeric_limits<double>::quiet_NaN();  ///< mean AP over classes that have labels
  int images = 0;
  TopBoxRate recognition;  ///< Klingbeil et al. (STAIR) Table II
  TopBoxRate detection;    ///< KMR iiwa §II-B
};

/// AP of one class, PASCAL VOC devkit matching: detections of the class over all images ranked
/// by decreasing score (stable); each is matched to the labelled box of its class in its image
/// with the highest IoU; a true positive when that IoU >= iou and the box was not matched
/// before, else a false positive.
ClassMetrics EvaluateClass(const std::vector<EvalImage>& images, const std::string& class_name, double iou = 0.5);

/// Klingbeil et al. recognition rate: over images with >= 1 labelled handle, the fraction whose
/// top-scoring handle detection has IoU > iou with some labelled handle. No handle detection = miss.
/// A negative image is a false alarm when it has any handle detection.
TopBoxRate RecognitionRate(const std::vector<EvalImage>& images, const std::string& handle_class = "handle",
                           double iou = 0.5);

/// KMR iiwa detection rate: among the handle detections with score >= operating_threshold, select
/// the highest score, ties broken by the larger area; correct when the selected box has
/// IoU >= iou with some labelled handle. Over images with >= 1 labelled handle; a negative image
/// is a false alarm when a box is selected.
TopBoxRate DetectionRateHighestConfidence(const std::vector<EvalImage>& images, const std::string& handle_class = "handle",
                                          double iou = 0.5, double operating_threshold = 0.25);

/// All of the above for `class_names`.
DetectionEvaluation EvaluateDetections(const std::vector<EvalImage>& images, const std::vector<std::string>& class_names,
                                       const DetectionEvalOptions& options = {});

/// What LoadEvalImages found.
struct EvalInputs {
  std::vector<EvalImage> images;   ///< the lines that were processed (error null, with detections)
  int failed_inputs = 0;           ///< lines with an error (or without detections): skipped
  int images_with_label_file = 0;  ///< of `images`, those with a <stem>.txt (the others are negatives)
};

/// Pairs the lines of an `ajar detect` JSON Lines file with the YOLO label files
/// `labels_dir/<image stem>.txt` (ReadYoloLabels; class ids index `class_names`; a missing file =
/// no objects). Throws std::runtime_error naming the file for a malformed line or label file, a
/// line without width / height, or a file without a processed image.
EvalInputs LoadEvalImages(const std::filesystem::path& detections_jsonl, const std::filesystem::path& labels_dir,
                          const std::vector<std::string>& class_names);

/// As LoadEvalImages with the labelled boxes from an `ajar/1` truth file instead (`ajar synth`'s
/// truth.jsonl: every object with a box whose class is in `class_names`), paired by image stem; an
/// image without a truth line has no objects.
EvalInputs LoadEvalImagesFromTruth(const std::filesystem::path& detections_jsonl, const std::filesystem::path& truth_jsonl,
                                   const std::vector<std::string>& class_names);

/// The summary `ajar eval detect` and eval/ajar_eval_detection write: images, mAP, per class AP,
/// counts and the PR curve (at most ~800 points), the two top-box rates with their definitions.
nlohmann::ordered_json DetectionEvaluationJson(const DetectionEvaluation& evaluation, const EvalInputs& inputs,
                                               const DetectionEvalOptions& options);

/// The same as two Markdown tables (per class: labels, detections, AP@0.5, max recall; the rates).
std::string DetectionEvaluationMarkdown(const DetectionEvaluation& evaluation, const DetectionEvalOptions& options);

/// Precision–recall curves of every class with labels, one colour each, AP in the legend, on a
/// white width × height BGR picture with axes and grid (the plot `ajar eval detect --plot` writes).
cv::Mat DrawPrCurves(const DetectionEvaluation& evaluation, int width = 800, int height = 600);

}  // namespace ajar
