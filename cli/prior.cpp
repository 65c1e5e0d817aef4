// `ajar prior fit`: the handle location prior (Klingbeil §III-A) from YOLO label folders.
#include <iostream>

#include "ajar/context/clustering.hpp"
#include "ajar/context/location_prior.hpp"
#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/detect/detector.hpp"
#include "batch.hpp"

namespace ajar::cli {


namespace {
nlohmann::ordered_json DetJson(const std::vector<Detection>& v) {
  nlohmann::ordered_json a = nlohmann::ordered_json::array();
  for (const auto& d : v) a.push_back(ToJson(d));
  return a;
}
}  // namespace

void AddPriorCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto* prior = app.add_subcommand("prior", "Context priors for the handle detector (Klingbeil et al. III-A)");
  prior->require_subcommand(1);
  struct Args {
    std::vector<std::string> dirs;
    std::string out = "models/handle_prior.json";
    int class_id = 1;
    int grid = 32;
    double laplace = 1.0;
  };
  auto a = std::make_shared<Args>();
  auto* fit = prior->add_subcommand(
      "fit",
      "Fit the location prior P(handle centre in cell) on a grid over normalised image coordinates, maximum likelihood "
      "with Laplace smoothing, from YOLO label files (class cx cy w h).\n\n"
      "Example:\n  ajar prior fit ../shared/datasets/doordetect/train/labels --out models/handle_prior.json");
  fit->add_option("LABELDIR", a->dirs, "Folders of YOLO .txt label files")->required();
  fit->add_option("-o,--out", a->out, "Output JSON file")->capture_default_str();
  fit->add_option("--class", a->class_id, "Handle class id in the labels, 0..999999")
      ->capture_default_str()
      ->check(CLI::Range(0, 999999));
  fit->add_option("--grid", a->grid, "Grid cells per side, 1..1000")->capture_default_str()->check(CLI::Range(1, 1000));
  fit->add_option("--laplace", a->laplace, "Laplace pseudocount per cell, 0..1e6")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 1e6));
  fit->callback([a, &exit_code] {
    // A malformed label file is reported and left out; the fit goes on with the others and the
    // exit code says that some failed.
    std::vector<Eigen::Vector2d> centres;
    std::vector<std::string> failed;
    for (const auto& d : a->dirs) {
      const auto c = context::ReadYoloCentres(d, a->class_id, &failed);
      centres.insert(centres.end(), c.begin(), c.end());
    }
    context::LocationPriorOptions o;
    o.grid_cols = o.grid_rows = a->grid;
    o.laplace_pseudocount = a->laplace;
    const context::LocationPrior p = context::FitLocationPrior(centres, o);
    context::SaveLocationPrior(p, a->out);
    std::cerr << "prior: " << centres.size() << " handle centres -> " << a->out << " (" << a->grid << "x" << a->grid << ")\n";
    if (!failed.empty()) {
      std::cerr << failed.size() << " label file" << (failed.size() == 1 ? "" : "s") << " left out:\n";
      for (const auto& e : failed) std::cerr << "  " << e << "\n";
    }
    exit_code = centres.empty() || !failed.empty() ? 1 : 0;
  });

  struct AblateArgs {
    BatchArgs batch;
    std::string model, prior;
    double score_threshold = 0.05;
  };
  auto b = std::make_shared<AblateArgs>();
  auto* ablate = prior->add_subcommand(
      "ablate",
      "Context ablation (Klingbeil III-A): runs the detector on each image and writes its handle boxes four ways in "
      "\"context_variants\": detector (NMS), + prior, + k-means (raw candidates seeded at the NMS boxes), + two-handle "
      "band. Score them with eval/context_ablation.py.\n\n"
      "Example:\n  ajar prior ablate ../shared/datasets/doordetect/test/images --out out/ablation.jsonl");
  AddBatchOptions(*ablate, b->batch);
  ablate->add_option("--model", b->model, "Detector ONNX model (default models/handle_detector.onnx)");
  ablate->add_option("--prior", b->prior, "Location prior (default models/handle_prior.json)");
  ablate->add_option("--score-threshold", b->score_threshold, "Detector threshold for the NMS boxes, 0..1")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 1.0));
  ablate->callback([b, &flags, &exit_code] {
    DetectorOptions dopt;
    dopt.model_path = FindModelFile(b->model, "handle_detector.onnx", flags);
    if (dopt.model_path.empty()) throw std::runtime_error("no detector model (models/handle_detector.onnx); give --model");
    dopt.score_threshold = b->score_threshold;
    dopt.keep_raw = true;
    Detector det(dopt);
    const std::string prior_file = FindModelFile(b->prior, "handle_prior.json", flags);
    if (prior_file.empty()) throw std::runtime_error("no location prior (models/handle_prior.json); give --prior");
    const context::LocationPrior lp = context::LoadLocationPrior(prior_file);
    exit_code = RunBatch(b->batch, flags, "images", [&](const InputItem& item) {
      const cv::Mat img = LoadImageBgr(item.image);
      const DetectionResult res = det.Detect(img);
      std::vector<Detection> nms, raw;
      for (const auto& d : res.detections)
        if (d.class_name == "handle") nms.push_back(d);
      for (const auto& d : res.raw)
        if (d.class_name == "handle") raw.push_back(d);
      FrameResult r;
      r.width = img.cols;
      r.height = img.rows;
      nlohmann::ordered_json v;
      v["detector"] = DetJson(nms);
      context::ContextOptions o;
      o.use_kmeans = o.use_band = false;
      v["prior"] = DetJson(context::ApplyContext(nms, raw, o, &lp, nullptr, img.cols, img.rows));
      o.use_kmeans = true;
      v["kmeans"] = DetJson(context::ApplyContext(nms, raw, o, &lp, nullptr, img.cols, img.rows));
      o.use_band = true;
      v["band"] = DetJson(context::ApplyContext(nms, raw, o, &lp, nullptr, img.cols, img.rows));
      r.extra["context_variants"] = v;
      return r;
    });
  });
}

}  // namespace ajar::cli
