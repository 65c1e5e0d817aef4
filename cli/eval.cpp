// `ajar eval detect` and `ajar eval features`: an `ajar detect` JSON Lines file scored against YOLO labels with the same code
// and report as eval/ajar_eval_detection (ajar::LoadEvalImages, EvaluateDetections,
// DetectionEvaluationJson / Markdown), plus a precision-recall picture.
#include <iostream>
#include <sstream>

#include "ajar/core/atomic_file.hpp"
#include "ajar/core/json_file.hpp"
#include "ajar/eval/detection_metrics.hpp"
#include "ajar/eval/feature_metrics.hpp"
#include "ajar/eval/track_metrics.hpp"
#include "ajar/io/image_files.hpp"
#include "commands.hpp"

namespace ajar::cli {

void AddEvalCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto* eval = app.add_subcommand("eval", "Score results against labels or truth (the figures of eval/, from the tool)");
  eval->require_subcommand(1);
  struct Args {
    std::string detections, labels, truth, json, md, plot;
    std::vector<std::string> classes = {"door", "handle", "cabinet_door", "refrigerator_door"};
    DetectionEvalOptions opt;
  };
  auto a = std::make_shared<Args>();
  auto* det = eval->add_subcommand(
      "detect",
      "Detections (an `ajar detect` JSON Lines file) against YOLO labels (LABELS/<image stem>.txt, 'class cx cy w h'\n"
      "normalised; a missing file = no objects): per-class AP@0.5 (VOC all-point), mAP, the recognition rate\n"
      "(Klingbeil: top handle box IoU > 0.5) and the detection rate (KMR iiwa: best handle box above the\n"
      "operating threshold, IoU >= 0.5). Prints Markdown tables; --json, --md and --plot write them to files.\n"
      "The labels may also come from an ajar/1 truth file (--truth: ajar synth's truth.jsonl).\n\n"
      "Examples:\n"
      "  ajar detect ../shared/datasets/doordetect/test/images --threshold 0.01 --out test.jsonl\n"
      "  ajar eval detect test.jsonl --labels ../shared/datasets/doordetect/test/labels --plot pr.png --json test.json\n"
      "  ajar eval detect det.jsonl --truth /tmp/scenes/truth.jsonl --classes door,handle");
  det->add_option("DETECTIONS", a->detections, "ajar/1 JSON Lines from `ajar detect` (use --threshold 0.01 for AP)")
      ->required()
      ->check(CLI::ExistingFile);
  auto* labels = det->add_option("--labels", a->labels, "YOLO label folder")->check(CLI::ExistingDirectory);
  auto* truth = det->add_option("--truth", a->truth, "Or: an ajar/1 truth file (ajar synth's truth.jsonl) holding the labelled boxes")
                    ->check(CLI::ExistingFile);
  labels->excludes(truth);
  truth->excludes(labels);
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
    if (a->labels.empty() == a->truth.empty()) throw CLI::RequiredError("--labels DIR or --truth FILE");
    const EvalInputs in = a->labels.empty() ? LoadEvalImagesFromTruth(a->detections, a->truth, a->classes)
                                            : LoadEvalImages(a->detections, a->labels, a->classes);
    const DetectionEvaluation ev = EvaluateDetections(in.images, a->classes, a->opt);
    nlohmann::ordered_json j;
    j["detections_file"] = a->detections;
    j["labels"] = a->labels.empty() ? a->truth : a->labels;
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

  struct FeatureArgs {
    std::string results, truth, json, md, plot;
    FeatureEvalOptions opt;
  };
  auto f = std::make_shared<FeatureArgs>();
  auto* feat = eval->add_subcommand(
      "features",
      "Key features (an `ajar features` JSON Lines file) against synthetic truth (`ajar synth`'s\n"
      "truth.jsonl): each target handle is matched to the result object of highest box IoU >= 0.5 in the line of\n"
      "the same image stem; p1 / p2 error (mm: median, p90, worst), the p1 error per axis of the truth task frame,\n"
      "the v1 angle, the fraction within 2 cm (lost handles count as failures), the position NEES against the\n"
      "reported covariance, turn-side and type accuracy - the numbers of eval/features_eval.py.\n\n"
      "Examples:\n"
      "  ajar synth --out /tmp/s --frames 20 --seed 5 --sensors depth,laser\n"
      "  ajar features /tmp/s/frames --rig /tmp/s/rig.yaml --out /tmp/f.jsonl\n"
      "  ajar eval features /tmp/f.jsonl --truth /tmp/s/truth.jsonl --plot p1_cdf.png --json f.json");
  feat->add_option("RESULTS", f->results, "ajar/1 JSON Lines of `ajar features`")->required()->check(CLI::ExistingFile);
  feat->add_option("--truth", f->truth, "Truth JSON Lines (ajar synth's truth.jsonl)")->required()->check(CLI::ExistingFile);
  feat->add_flag("--all-handles", f->opt.all_handles, "Every truth handle with a box, not only each frame's target");
  feat->add_option("--json", f->json, "Write the summary and every match (JSON)");
  feat->add_option("--md", f->md, "Write the Markdown table");
  feat->add_option("--plot", f->plot, "Write the p1 error's cumulative distribution as a picture");
  feat->callback([f, &flags, &exit_code] {
    std::vector<std::string> errors;
    const std::vector<FrameResult> results = ReadJsonl(f->results, &errors);
    for (const auto& e : errors) std::cerr << "warning: " << e << " (line skipped)\n";
    const std::vector<FeatureMatch> matches = MatchFeatures(ReadJsonl(f->truth), results, f->opt);
    if (matches.empty()) throw std::runtime_error(f->truth + ": no target handles with a box (--all-handles for every handle)");
    const FeatureEvaluation ev = SummariseFeatures(matches);
    nlohmann::ordered_json j;
    j["results_file"] = f->results;
    j["truth"] = f->truth;
    j.update(FeatureEvaluationJson(ev, matches));
    const std::string md = FeatureEvaluationMarkdown(ev);
    if (!f->json.empty()) WriteJsonFile(j, f->json, 1);
    if (!f->md.empty()) WriteFileAtomically(f->md, md);
    if (!f->plot.empty()) WriteImageFile(f->plot, DrawP1ErrorCdf(matches));
    if (!flags.quiet)
      std::cerr << "eval features: " << ev.targets << " target handles, " << ev.matched << " matched, " << ev.measured << " measured\n";
    std::cout << md << std::flush;
    if (!std::cout) throw std::runtime_error("cannot write to stdout");
    exit_code = 0;
  });

  struct TrackArgs {
    std::string results, truth, json, md, plot;
    TrackEvalOptions opt;
  };
  auto t = std::make_shared<TrackArgs>();
  auto* track = eval->add_subcommand(
      "track",
      "Tracker and door axis (an `ajar track` or `ajar axis` JSON Lines file) against synthetic truth (`ajar synth\n"
      "--sequence`'s truth.jsonl): lines paired by frame index, else image stem; the tracked handle (source stereo) vs\n"
      "the truth's target handle: the fraction of frames with the handle visible that are measured, M_p error (mm:\n"
      "median, p90, worst; gross errors beyond --far), the I_p image error, the door axis's direction (°) and position\n"
      "(mm, at the truth hinge point) - the measures of eval/stereo_eval.cpp.\n\n"
      "Examples:\n"
      "  ajar synth --out /tmp/q --frames 60 --sensors stereo --sequence --seed 9\n"
      "  ajar track /tmp/q/frames --out /tmp/t.jsonl\n"
      "  ajar eval track /tmp/t.jsonl --truth /tmp/q/truth.jsonl --plot mp_error.png --json t.json");
  track->add_option("RESULTS", t->results, "ajar/1 JSON Lines of `ajar track` or `ajar axis`")->required()->check(CLI::ExistingFile);
  track->add_option("--truth", t->truth, "Truth JSON Lines (ajar synth's truth.jsonl)")->required()->check(CLI::ExistingFile);
  track->add_option("--visible", t->opt.visible_min, "A handle counts as visible above this visible fraction")
      ->check(FiniteRange(0, 1))
      ->capture_default_str();
  track->add_option("--far", t->opt.far_error_m, "A measured M_p further than this from the truth is a gross error, m")
      ->check(FiniteRange(1e-4, 10))
      ->capture_default_str();
  track->add_option("--json", t->json, "Write the summary and every frame (JSON)");
  track->add_option("--md", t->md, "Write the Markdown table");
  track->add_option("--plot", t->plot, "Write the M_p error per frame as a picture");
  track->callback([t, &flags, &exit_code] {
    std::vector<std::string> errors;
    const std::vector<FrameResult> results = ReadJsonl(t->results, &errors);
    for (const auto& e : errors) std::cerr << "warning: " << e << " (line skipped)\n";
    int unmatched = 0;
    const std::vector<TrackMatch> matches = MatchTrack(ReadJsonl(t->truth), results, t->opt, &unmatched);
    if (matches.empty()) throw std::runtime_error(t->results + ": no line pairs with a frame of " + t->truth);
    const TrackEvaluation ev = SummariseTrack(matches, t->opt);
    nlohmann::ordered_json j;
    j["results_file"] = t->results;
    j["truth"] = t->truth;
    j.update(TrackEvaluationJson(ev, matches));
    const std::string md = TrackEvaluationMarkdown(ev, t->opt);
    if (!t->json.empty()) WriteJsonFile(j, t->json, 1);
    if (!t->md.empty()) WriteFileAtomically(t->md, md);
    if (!t->plot.empty()) WriteImageFile(t->plot, DrawTrackErrors(matches, t->opt));
    if (!flags.quiet)
      std::cerr << "eval track: " << ev.frames << " frames paired with the truth" << (unmatched ? ", " + std::to_string(unmatched) + " lines without a truth frame" : "")
                << "\n";
    std::cout << md << std::flush;
    if (!std::cout) throw std::runtime_error("cannot write to stdout");
    exit_code = 0;
  });
}

}  // namespace ajar::cli
