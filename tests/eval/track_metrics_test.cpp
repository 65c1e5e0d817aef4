// ajar eval track (issue 35): the track measures on constructed lines with known errors, and the
// CLI on the bundled sequence against a computation from its own lines.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ajar/eval/track_metrics.hpp"
#include "cli/cli_util.hpp"
#include "test_util.hpp"

namespace {

using ajar::FrameResult;
using ajar::ObjectResult;

FrameResult TruthLine(int k, double visible, const Eigen::Vector3d& mp) {
  FrameResult t;
  t.image = "frames/" + std::to_string(100000 + k).substr(1) + ".png";
  t.frame = k;
  ObjectResult h;
  h.mp = mp;
  h.ip_img = Eigen::Vector2d(100 + k, 50);
  h.visible = visible;
  h.extra["target"] = true;
  ObjectResult other;  // a second, non-target handle listed first: must not be taken
  other.mp = Eigen::Vector3d(9, 9, 9);
  other.extra["target"] = false;
  t.objects = std::vector<ObjectResult>{other, h};
  ajar::DoorResult d;
  d.hinge_point = Eigen::Vector3d(0.5, 0.0, 2.0);
  d.hinge_direction = Eigen::Vector3d(0, -1, 0);
  t.door = d;
  return t;
}

TEST(TrackMetrics, KnownOffsetsGiveKnownStatistics) {
  std::mt19937 rng(33);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<FrameResult> truth, lines;
  std::vector<double> want_mm;
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector3d mp(u(rng), u(rng), 1.5 + u(rng));
    const double vis = k % 10 == 9 ? 0.2 : 1.0;  // frames 9, 19, 29, 39 not visible
    truth.push_back(TruthLine(k, vis, mp));
    FrameResult r;
    r.image = "run/" + truth.back().image.substr(7);  // paired by stem (no frame field)
    ObjectResult o;
    o.source = "stereo";
    o.status = k % 5 == 4 ? "predicted" : "measured";  // 4, 9, 14, ...
    const double err_m = k == 0 ? 0.25 : 0.001 * (k + 1);
    const Eigen::Vector3d dir = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    o.mp = mp + err_m * dir;
    o.ip_img = Eigen::Vector2d(100 + k + 3, 54);  // 5 px off
    ObjectResult fused = o;
    fused.source = "fused";
    fused.mp = mp;  // the fused object must not be taken for the tracker's
    r.objects = std::vector<ObjectResult>{fused, o};
    ajar::DoorResult d;
    const double a = 2.0 * M_PI / 180;  // 2° tilt in x-y, then 30 mm to the side at the hinge point
    d.hinge_direction = Eigen::Vector3d(std::sin(a), -std::cos(a), 0);
    d.hinge_point = Eigen::Vector3d(0.53, 0.0, 2.0);
    r.door = d;
    if (o.status == "measured") want_mm.push_back(1000 * err_m);
    lines.push_back(r);
  }
  FrameResult stray;
  stray.image = "run/999999.png";
  lines.push_back(stray);
  int unmatched = -1;
  const auto m = ajar::MatchTrack(truth, lines, {}, &unmatched);
  EXPECT_EQ(unmatched, 1);
  ASSERT_EQ(m.size(), 40u);
  const ajar::TrackEvaluation ev = ajar::SummariseTrack(m);
  EXPECT_EQ(ev.frames, 40);
  EXPECT_EQ(ev.visible, 36);
  EXPECT_EQ(ev.measured, 32);
  EXPECT_EQ(ev.predicted, 8);
  EXPECT_EQ(ev.visible_measured, 32 - 0);  // the predicted 9, 19, 29, 39 are the invisible ones
  EXPECT_NEAR(ev.visible_measured_fraction, 32.0 / 36, 1e-12);
  EXPECT_EQ(ev.mp_gross, 1);  // frame 0, 250 mm
  EXPECT_EQ(ev.mp_mm.n, 32);
  std::sort(want_mm.begin(), want_mm.end());
  EXPECT_NEAR(ev.mp_mm.worst, 250.0, 1e-9);
  EXPECT_NEAR(ev.mp_mm.median, 0.5 * (want_mm[15] + want_mm[16]), 1e-9);
  EXPECT_NEAR(ev.ip_img_px.median, 5.0, 1e-12);
  EXPECT_NEAR(ev.hinge_deg.median, 2.0, 1e-9);
  EXPECT_NEAR(ev.hinge_mm.median, 30.0 * std::cos(2.0 * M_PI / 180), 1e-9);  // perpendicular to the tilted axis
  EXPECT_EQ(ev.longest_unmeasured_visible_run, 1);
  const auto j = ajar::TrackEvaluationJson(ev, m);
  EXPECT_EQ(j["per_frame"].size(), 40u);
  EXPECT_NE(ajar::TrackEvaluationMarkdown(ev).find("32 (89 %)"), std::string::npos) << ajar::TrackEvaluationMarkdown(ev);
  const cv::Mat pic = ajar::DrawTrackErrors(m);
  EXPECT_EQ(pic.cols, 900);
  EXPECT_THROW(ajar::MatchTrack(truth, lines, ajar::TrackEvalOptions{2.0, 0.1}), std::invalid_argument);
}

// The CLI on the bundled sequence: its M_p errors recomputed here from the lines and the truth.
TEST(TrackMetrics, CliOnTheSequenceSampleMatchesTheLines) {
  const auto dir = ajar::test::TempDir("eval_track");
  const std::string seq = std::string(AJAR_SOURCE_DIR) + "/datasets/samples/sequence";
  ASSERT_EQ(ajar::test::RunCli("-q track " + seq + "/frames -o " + (dir / "t.jsonl").string()).code, 0);
  const auto r = ajar::test::RunCli("-q eval track " + (dir / "t.jsonl").string() + " --truth " + seq + "/truth.jsonl --json " +
                                    (dir / "t.json").string() + " --plot " + (dir / "p.png").string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(std::ifstream(dir / "t.json"));
  const auto lines = ajar::test::ReadJsonLines(dir / "t.jsonl");
  const auto truth = ajar::test::ReadJsonLines(seq + "/truth.jsonl");
  ASSERT_EQ(lines.size(), truth.size());
  std::vector<double> e;
  for (std::size_t k = 0; k < lines.size(); ++k) {
    const auto& o = lines[k]["objects"][0];
    if (o["status"] != "measured") continue;
    for (const auto& t : truth[k]["objects"])
      if (t["class"] == "handle" && t.value("target", false)) {
        double s = 0;
        for (int i = 0; i < 3; ++i) s += std::pow(o["mp"][i].get<double>() - t["mp"][i].get<double>(), 2);
        e.push_back(1000 * std::sqrt(s));
      }
  }
  ASSERT_FALSE(e.empty());
  std::sort(e.begin(), e.end());
  EXPECT_EQ(j["mp_mm"]["n"].get<int>(), static_cast<int>(e.size()));
  EXPECT_NEAR(j["mp_mm"]["worst"].get<double>(), e.back(), 1e-9);
  EXPECT_EQ(j["frames"].get<int>(), 24);
  EXPECT_TRUE(std::filesystem::exists(dir / "p.png"));
}

}  // namespace
