// `ajar keypoints fit`: α, β, γ and the door offset per handle kind from synthetic truth
// (Klingbeil §III-B, DESIGN §3.3).
#include <iostream>

#include <filesystem>

#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/features/keypoints.hpp"
#include "commands.hpp"

namespace ajar::cli {

void AddKeypointsCommand(CLI::App& app, const GlobalFlags& /*flags*/, int& exit_code) {
  auto* kp = app.add_subcommand("keypoints", "Bounding-box keypoint model (alpha, beta, gamma; Klingbeil et al. III-B)");
  kp->require_subcommand(1);
  struct Args {
    std::vector<std::string> truth;
    std::string out = "models/keypoints.json";
    double min_visible = 0.9;
  };
  auto a = std::make_shared<Args>();
  auto* fit = kp->add_subcommand(
      "fit",
      "Least-squares fit of p1_img = (x + alpha w, y + beta h), p2_img = (x + gamma w, y + beta h) per handle type "
      "(lever, knob, bar) from truth.jsonl files (boxes, p1_img, p2_img, turn, proud_m, task_frame; the camera from rig.yaml beside each file), levers mirrored to one turn side; also a view-dependent model (1, s, t, |s|).\n\n"
      "Example:\n  ajar keypoints fit /tmp/fit/truth.jsonl --out models/keypoints.json");
  fit->add_option("TRUTH", a->truth, "truth.jsonl files of synthetic datasets")->required();
  fit->add_option("-o,--out", a->out, "Output JSON file")->capture_default_str();
  fit->add_option("--min-visible", a->min_visible, "Use handles at least this visible (fraction 0..1) and not truncated")
      ->capture_default_str()
      ->check(FiniteRange(0.0, 1.0));
  fit->callback([a, &exit_code] {
    std::vector<features::KeypointSample> samples;
    // A malformed line or an unreadable file is named and left out; the fit goes on with the
    // rest and the command exits with 1 (a batch loses nothing over one bad input).
    std::vector<std::string> errors;
    int skipped = 0;  // handles whose box or keypoints are no handle (UsableKeypointSample)
    for (const auto& file : a->truth) {
      // The dataset's camera (rig.yaml beside truth.jsonl), for the rays of the view model.
      const std::filesystem::path rig_file = std::filesystem::path(file).parent_path() / "rig.yaml";
      PinholeCamera cam;
      std::vector<FrameResult> frames;
      try {
        if (std::filesystem::exists(rig_file)) cam = LoadRig(rig_file).left;
        frames = ReadJsonl(file, &errors);
      } catch (const std::exception& e) {
        errors.push_back(e.what());
        continue;
      }
      for (const FrameResult& f : frames) {
        if (!f.objects) continue;
        for (const ObjectResult& o : *f.objects) {
          if (o.class_name != "handle" || !o.box || !o.p1_img || !o.type) continue;
          if (o.visible && *o.visible < a->min_visible) continue;
          if (o.extra.value("truncated", false)) continue;
          features::KeypointSample s;
          s.kind = features::ParseHandleKind(*o.type);
          s.box = *o.box;
          s.p1_img = *o.p1_img;
          s.p2_img = o.p2_img;
          s.side = o.turn && *o.turn == "anticlockwise" ? features::TurnSide::kAxisRight : features::TurnSide::kAxisLeft;
          if (o.extra.contains("proud_m") && o.extra["proud_m"].is_number()) s.offset_m = o.extra["proud_m"].get<double>();
          if (o.task_frame)  // truth view: the box-centre ray against the truth handle frame
            s.view = features::ViewOf(cam.UnprojectToRay(o.box->Centre()), o.task_frame->orientation.toRotationMatrix());
          std::string why;
          if (!features::UsableKeypointSample(s, &why)) {
            ++skipped;
            if (skipped <= 5) std::cerr << "error: " << file << ": " << f.image << ": handle left out: " << why << '\n';
            continue;
          }
          samples.push_back(s);
        }
      }
    }
    for (const auto& e : errors) std::cerr << "error: " << e << '\n';
    if (skipped > 5) std::cerr << "error: ... and " << skipped - 5 << " more handle(s) left out\n";
    if (samples.empty()) {
      std::cerr << "keypoints: no usable handle in " << a->truth.size() << " file(s); nothing written\n";
      exit_code = 1;
      return;
    }
    features::KeypointModel m = features::FitKeypointModel(samples);
    std::string from;
    for (const auto& t : a->truth) from += (from.empty() ? "" : ", ") + t;
    m.fitted_from = from;
    features::SaveKeypointModel(m, a->out);
    for (const auto& [kind, p] : m.params)
      std::cerr << features::HandleKindName(kind) << ": alpha " << p.alpha << " beta " << p.beta << " gamma " << p.gamma
                << " offset " << p.offset_m << " m (" << p.samples << " handles)\n";
    std::cerr << "keypoints: " << samples.size() << " handles -> " << a->out;
    if (!errors.empty()) std::cerr << " (" << errors.size() << " bad line(s) or file(s) left out, listed above)";
    if (skipped) std::cerr << " (" << skipped << " handle(s) with an unusable box or keypoint left out)";
    std::cerr << '\n';
    exit_code = errors.empty() && skipped == 0 ? 0 : 1;
  });
}

}  // namespace ajar::cli
