// ajar_eval_detection: scores an `ajar/1` detections file against a YOLO label folder (DESIGN §6):
// per-class AP@0.5 (VOC all-point), mAP, Klingbeil's recognition rate and the KMR iiwa detection
// rate with highest-confidence selection. Writes a JSON summary (with PR curves) and a Markdown
// table; eval/plot_pr.py draws the curves, eval/run_detection.sh runs the whole thing.
#include <CLI/CLI.hpp>
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "ajar/core/output.hpp"
#include "ajar/eval/detection_metrics.hpp"

namespace {

using Json = nlohmann::ordered_json;

Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

// At most ~max_points of a curve, always with the last point (the final recall).
Json Curve(const ajar::PrCurve& c, std::size_t max_points = 800) {
  Json j = {{"recall", Json::array()}, {"precision", Json::array()}, {"score", Json::array()}};
  const std::size_t n = c.recall.size();
  const std::size_t step = n > max_points ? (n + max_points - 1) / max_points : 1;
  for (std::size_t i = 0; i < n; i += step) {
    j["recall"].push_back(c.recall[i]);
    j["precision"].push_back(c.precision[i]);
    j["score"].push_back(c.score[i]);
  }
  if (n && (n - 1) % step) {
    j["recall"].push_back(c.recall.back());
    j["precision"].push_back(c.precision.back());
    j["score"].push_back(c.score.back());
  }
  return j;
}

Json RateJson(const ajar::TopBoxRate& r) {
  return {{"rate", Num(r.rate)}, {"hits", r.hits}, {"images", r.images}, {"negative_images", r.negative_images},
          {"false_alarms", r.false_alarms}};
}

std::string Pct(double v) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << 100.0 * v;
  return s.str();
}

std::string Fixed(double v, int digits = 3) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Detection evaluation (DESIGN §6): per-class AP@0.5 (VOC all-point), mAP, recognition rate (Klingbeil:\n"
      "top-scoring handle box IoU > 0.5) and detection rate (KMR iiwa: highest-confidence handle box above the\n"
      "operating threshold, IoU >= 0.5) of an ajar/1 JSONL against YOLO labels (<labels>/<image stem>.txt).\n\n"
      "Example:\n"
      "  ajar detect ../shared/datasets/doordetect/test/images --threshold 0.01 --nms-iou 0.5 --out test.jsonl\n"
      "  ajar_eval_detection --detections test.jsonl --labels ../shared/datasets/doordetect/test/labels \\\n"
      "      --json test_metrics.json --md test_metrics.md",
      "ajar_eval_detection"};
  std::string detections, labels, json_out, md_out, split = "";
  std::vector<std::string> classes = {"door", "handle", "cabinet_door", "refrigerator_door"};
  ajar::DetectionEvalOptions opt;
  app.add_option("--detections", detections, "ajar/1 JSON Lines from `ajar detect`")->required();
  app.add_option("--labels", labels, "YOLO label folder (class cx cy w h, normalised)")->required();
  app.add_option("--classes", classes, "Class names in label-id order")->delimiter(',')->capture_default_str();
  app.add_option("--iou", opt.ap_iou, "IoU for a true positive in AP")->capture_default_str();
  app.add_option("--operating-threshold", opt.operating_threshold,
                 "Score above which a handle box counts as reported (detection rate)")
      ->capture_default_str();
  app.add_option("--split", split, "Name of the split, for the output");
  app.add_option("--json", json_out, "Write the summary (metrics + PR curves) here");
  app.add_option("--md", md_out, "Write a Markdown table here");
  CLI11_PARSE(app, argc, argv);

  try {
    const std::vector<ajar::FrameResult> frames = ajar::ReadJsonl(detections);
    std::vector<ajar::EvalImage> images;
    int failed = 0, labelled = 0;
    for (const auto& f : frames) {
      if (f.error || !f.detections) {
        ++failed;
        continue;
      }
      if (!f.width || !f.height) throw std::runtime_error(detections + ": " + f.image + ": no width/height in the line");
      ajar::EvalImage e;
      e.image = f.image;
      e.detections = *f.detections;
      const auto label_file = std::filesystem::path(labels) / (std::filesystem::path(f.image).stem().string() + ".txt");
      labelled += std::filesystem::exists(label_file);
      e.truth = ajar::ReadYoloLabels(label_file, classes, *f.width, *f.height);
      images.push_back(std::move(e));
    }
    if (images.empty()) throw std::runtime_error(detections + ": no successfully processed images");
    const ajar::DetectionEvaluation ev = ajar::EvaluateDetections(images, classes, opt);

    Json j;
    j["split"] = split;
    j["detections_file"] = detections;
    j["labels"] = labels;
    j["images"] = ev.images;
    j["images_with_label_file"] = labelled;
    j["failed_inputs"] = failed;
    j["ap_iou"] = opt.ap_iou;
    j["map"] = Num(ev.map);
    j["classes"] = Json::array();
    for (const auto& c : ev.classes)
      j["classes"].push_back({{"class", c.class_name}, {"ap", Num(c.ap)}, {"num_truth", c.num_truth},
                              {"num_detections", c.num_detections}, {"true_positives", c.true_positives},
                              {"max_recall", c.curve.recall.empty() ? 0.0 : c.curve.recall.back()},
                              {"curve", Curve(c.curve)}});
    j["recognition"] = RateJson(ev.recognition);
    j["recognition"]["definition"] = "Klingbeil: top-scoring handle box IoU > " + Fixed(opt.recognition_iou, 2);
    j["detection"] = RateJson(ev.detection);
    j["detection"]["definition"] = "KMR iiwa: highest-confidence handle box with score >= " +
                                   Fixed(opt.operating_threshold, 2) + " (ties: larger area), IoU >= " +
                                   Fixed(opt.detection_iou, 2);
    j["detection"]["operating_threshold"] = opt.operating_threshold;

    std::ostringstream md;
    md << "| class | labels | detections | AP@0.5 | max recall |\n|---|---:|---:|---:|---:|\n";
    for (const auto& c : ev.classes)
      md << "| " << c.class_name << " | " << c.num_truth << " | " << c.num_detections << " | " << Fixed(c.ap) << " | "
         << Fixed(c.curve.recall.empty() ? 0.0 : c.curve.recall.back()) << " |\n";
    md << "| **mAP** | | | **" << Fixed(ev.map) << "** | |\n\n";
    md << "| rate | value | hits / images with a handle | false alarms / images without |\n|---|---:|---:|---:|\n";
    md << "| recognition (Klingbeil: top handle box IoU > " << Fixed(opt.recognition_iou, 1) << ") | "
       << Pct(ev.recognition.rate) << " % | " << ev.recognition.hits << " / " << ev.recognition.images << " | "
       << ev.recognition.false_alarms << " / " << ev.recognition.negative_images << " |\n";
    md << "| detection (KMR iiwa: best handle box, score >= " << Fixed(opt.operating_threshold, 2) << ") | "
       << Pct(ev.detection.rate) << " % | " << ev.detection.hits << " / " << ev.detection.images << " | "
       << ev.detection.false_alarms << " / " << ev.detection.negative_images << " |\n";

    if (!json_out.empty()) {
      std::ofstream f(json_out);
      if (!f) throw std::runtime_error(json_out + ": cannot write");
      f << j.dump(1) << "\n";
    }
    if (!md_out.empty()) {
      std::ofstream f(md_out);
      if (!f) throw std::runtime_error(md_out + ": cannot write");
      f << md.str();
    }
    std::cout << (split.empty() ? "" : split + ": ") << ev.images << " images (" << failed << " failed inputs skipped)\n"
              << md.str();
  } catch (const std::exception& e) {
    std::cerr << "ajar_eval_detection: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
