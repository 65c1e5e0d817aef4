// `ajar eval detect`: an `ajar detect` JSON Lines file scored against YOLO labels with the same code
// and report as eval/ajar_eval_detection (ajar::LoadEvalImages, EvaluateDetections,
// DetectionEvaluationJson / Markdown), plus a precision-recall picture.
#include <iostream>
#include <sstream>

#include "ajar/core/atomic_file.hpp"
#include "ajar/core/json_file.hpp"
#include "ajar/eval/detection_metrics.hpp"
#include "ajar/io/image_files.hpp"
#include "commands.hpp"

namespace ajar::cli {

void AddEvalCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto* eval = app.add_subcommand("eval", "Score results against labels or truth (the figures of eval/, from the tool)");
  eval->require_subcommand(1);
  struct Args {
    std::string detections, labels, json, md, plot;
    std::vector<std::string> classes = {"door", "handle", "cabinet_door", "refrigerator_door"};
    DetectionEvalOptions opt;
  };
  auto a = std::make_shared<Args>();
  auto* det = eval->add_subcommand(
      "detect",
      "Detections (an `ajar detect` JSON Lines file) against YOLO labels (LABELS/<image stem>.txt, 'class cx cy w h'\n"
      "normalised; a missing file = no objects): per-class AP@0.5 (VOC all-point), mAP, the recognition rate\n"
      "(Klingbeil: top handle box IoU > 0.5) and the detection rate (KMR iiwa: best handle box above the\n"
      "operating threshold, IoU >= 0.5). Prints Markdown tables; --json, --md and --plot write them to files.\n\n"
      "Examples:\n"
      "  ajar detect ../shared/datasets/doordetect/test/images --threshold 0.01 --out test.jsonl\n"
      "  ajar eval detect test.jsonl --labels ../shared/datasets/doordetect/test/labels --plot pr.png --json test.json");
  det->add_option("DETECTIONS", a->detections, "ajar/1 JSON Lines from `ajar detect` (use --threshold 0.01 for AP)")
      ->required()
      ->check(CLI::ExistingFile);
  det->add_option("--labels", a->labels, "YOLO label folder")->required()->check(CLI::ExistingDirectory);
  det->add_option("--classes", a->classes, "Class names in label-id order")->delimiter(',')->capture_default_str();
  det->add_option("--iou", a->opt.ap_iou, "IoU of a true positive, 0..1")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  det->add_option("--operating-threshold", a->opt.operating_threshold,
                  "Score from which a handle box counts as reported (detection rate), 0..1")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  det->add_option("--json", a->json, "Write the summary with the PR curves (JSON)");
  det->add_option("--md", a->md, "Write the Markdown tables");
  det->add_option("--plot", a->plot, "Write the precision-recall curves as a picture (.png / .jpg)");
  det->callback([a, &flags, &exit_code] {
    a->opt.Validate();
    const EvalInputs in = LoadEvalImages(a->detections, a->labels, a->classes);
    const DetectionEvaluation ev = EvaluateDetections(in.images, a->classes, a->opt);
    nlohmann::ordered_json j;
    j["detections_file"] = a->detections;
    j["labels"] = a->labels;
    j.update(DetectionEvaluationJson(ev, in, a->opt));
    const std::string md = DetectionEvaluationMarkdown(ev, a->opt);
    if (!a->json.empty()) WriteJsonFile(j, a->json, 1);
    if (!a->md.empty()) WriteFileAtomically(a->md, md);
    if (!a->plot.empty()) WriteImageFile(a->plot, DrawPrCurves(ev));
    if (!flags.quiet)
      std::cerr << "eval detect: " << ev.images << " images (" << in.images_with_label_file << " with a label file, "
                << in.failed_inputs << " failed inputs skipped)\n";
    std::cout << md << std::flush;
    if (!std::cout) throw std::runtime_error("cannot write to stdout");
    exit_code = 0;
  });
}

}  // namespace ajar::cli
