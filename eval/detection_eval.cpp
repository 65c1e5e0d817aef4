// ajar_eval_detection: scores an `ajar/1` detections file against a YOLO label folder (DESIGN §6):
// per-class AP@0.5 (VOC all-point), mAP, Klingbeil's recognition rate and the KMR iiwa detection
// rate with highest-confidence selection. Writes a JSON summary (with PR curves) and a Markdown
// table; eval/plot_pr.py draws the curves, eval/run_detection.sh runs the whole thing.
#include <CLI/CLI.hpp>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "ajar/core/output.hpp"
#include "ajar/eval/detection_metrics.hpp"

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
    // The same loading, metrics and report as `ajar eval detect` (ajar::eval).
    const ajar::EvalInputs in = ajar::LoadEvalImages(detections, labels, classes);
    const ajar::DetectionEvaluation ev = ajar::EvaluateDetections(in.images, classes, opt);
    nlohmann::ordered_json j;
    j["split"] = split;
    j["detections_file"] = detections;
    j["labels"] = labels;
    j.update(ajar::DetectionEvaluationJson(ev, in, opt));
    std::ostringstream md;
    md << ajar::DetectionEvaluationMarkdown(ev, opt);
    const int failed = in.failed_inputs;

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
