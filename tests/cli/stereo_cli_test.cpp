// End-to-end tests of `ajar track` and `ajar axis` on a small rendered stereo sequence
// (`ajar synth --sequence`, seed 101 = a development seed of the stereo module): statuses
// against the truth visibility and events, M_p and hinge errors within bounds.
#include <gtest/gtest.h>

#include "test_util.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"
#include "cli_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {


Eigen::Vector3d V(const json& j) { return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>()); }

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v[v.size() / 2];
}

// One rendered sequence shared by the tests (24 frames: hand 2–6, covered 9–12).
const fs::path& Sequence() {
  static const fs::path dir = [] {
    const fs::path d = ajar::test::TempDir("cli_stereo_seq");
    const auto r = ajar::test::RunCli("synth --out " + d.string() +
                                      " --frames 24 --seed 101 --kind door --sequence --sensors stereo --min-distance-m 0.7 "
                                      "--max-distance-m 1.0 --glass 0 --final-angle-deg 30 --quiet");
    EXPECT_EQ(r.code, 0) << r.err;
    return d;
  }();
  return dir;
}

}  // namespace

TEST(StereoCli, TrackStatusesFollowVisibilityAndMpIsNearTheTruth) {
  const fs::path d = Sequence();
  const auto truth = ajar::test::ReadJsonLines(d / "truth.jsonl");
  ASSERT_EQ(truth.size(), 24u);
  const json& box = truth[0]["objects"][0]["box"];
  const std::string init = std::to_string(box[0].get<double>()) + "," + std::to_string(box[1].get<double>()) + "," +
                           std::to_string(box[2].get<double>()) + "," + std::to_string(box[3].get<double>());
  const std::string hinge = truth[0]["door"]["hinge_side"].get<std::string>();
  const fs::path out = d / "track.jsonl";
  const auto r = ajar::test::RunCli("track " + (d / "frames").string() + " --rig " + (d / "rig.yaml").string() + " --init " +
                                    init + " --hinge " + hinge + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto lines = ajar::test::ReadJsonLines(out);
  ASSERT_EQ(lines.size(), truth.size());
  int in_view = 0, in_view_measured = 0, reacquired_after = -1, covered_end = -1;
  std::vector<double> mp_err;
  for (size_t f = 0; f < lines.size(); ++f) {
    EXPECT_EQ(lines[f]["schema"], "ajar/1");
    ASSERT_EQ(lines[f]["objects"].size(), 1u);
    const json& o = lines[f]["objects"][0];
    const std::string status = o["status"];
    EXPECT_TRUE(status == "measured" || status == "predicted" || status == "lost") << status;
    const bool covered = truth[f]["cameras_covered"].get<bool>();
    const json& t = truth[f]["objects"][0];
    const double visible = t["visible"].get<double>();
    if (covered) {
      EXPECT_NE(status, "measured") << "frame " << f << ": cameras covered";
      covered_end = static_cast<int>(f) + 1;
    }
    if (status != "measured") EXPECT_TRUE(o.contains("reason")) << f;
    const bool event = !truth[f]["events"].empty();
    if (!event && visible > 0.9) {
      ++in_view;
      if (status == "measured") {
        ++in_view_measured;
        ASSERT_TRUE(o.contains("mp") && !o["mp"].is_null()) << f;
        mp_err.push_back((V(o["mp"]) - V(t["mp"])).norm());
        EXPECT_TRUE(o.contains("ip_img"));
      }
    }
    if (covered_end > 0 && static_cast<int>(f) >= covered_end && reacquired_after < 0 && status == "measured")
      reacquired_after = static_cast<int>(f) - covered_end;
  }
  // The summary on stderr counts the statuses of the written lines.
  int n[3] = {0, 0, 0};
  for (const json& l : lines) {
    const std::string st = l["objects"][0]["status"];
    ++n[st == "measured" ? 0 : st == "predicted" ? 1 : 2];
  }
  const std::string summary = "handle: " + std::to_string(n[0]) + " measured, " + std::to_string(n[1]) + " predicted, " +
                              std::to_string(n[2]) + " lost";
  EXPECT_NE(r.err.find(summary), std::string::npos) << summary << " in: " << r.err;
  // Fully visible, no event: measured (at least 90 % of those frames).
  EXPECT_GE(in_view_measured, static_cast<int>(std::ceil(0.9 * in_view))) << in_view_measured << " of " << in_view;
  // Re-acquired within 2 frames after the cameras are uncovered.
  EXPECT_GE(reacquired_after, 0);
  EXPECT_LE(reacquired_after, 2);
  // No model offset on the CLI (learned from the blob): a loose bound on the median M_p error.
  EXPECT_LT(Median(mp_err), 0.04) << "median M_p error " << Median(mp_err);
}

static ajar::Box2d BoxOf(const json& b) { return ajar::Box2d{b[0], b[1], b[2], b[3]}; }

// --init detect: the committed handle detector's best box on frame 0 starts the tracker (no box
// given); it is the truth handle's, and the tracker then measures the in-view frames as it does
// from the truth box.
TEST(StereoCli, TrackStartsFromTheDetectedHandle) {
  const fs::path d = Sequence();
  const auto truth = ajar::test::ReadJsonLines(d / "truth.jsonl");
  const fs::path out = d / "track_detect.jsonl";
  const auto r = ajar::test::RunCli("track " + (d / "frames").string() + " --rig " + (d / "rig.yaml").string() +
                                    " --init detect --hinge " + truth[0]["door"]["hinge_side"].get<std::string>() +
                                    " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("tracker started from the detected handle box"), std::string::npos) << r.err;
  const auto lines = ajar::test::ReadJsonLines(out);
  ASSERT_EQ(lines.size(), truth.size());
  ASSERT_TRUE(lines[0].contains("init_detection")) << lines[0].dump();
  EXPECT_EQ(lines[0]["init_detection"]["class"], "handle");
  EXPECT_GT(ajar::IoU(BoxOf(lines[0]["init_detection"]["box"]), BoxOf(truth[0]["objects"][0]["box"])), 0.5);
  int in_view = 0, in_view_measured = 0;
  for (size_t f = 0; f < lines.size(); ++f) {
    const json& t = truth[f]["objects"][0];
    if (!truth[f]["events"].empty() || t["visible"].get<double>() <= 0.9) continue;
    ++in_view;
    in_view_measured += lines[f]["objects"][0]["status"] == "measured";
  }
  EXPECT_GE(in_view_measured, static_cast<int>(std::ceil(0.9 * in_view))) << in_view_measured << " of " << in_view;
  // A missing model is an error naming it; --init blob needs none.
  const auto bad = ajar::test::RunCli("track " + (d / "frames").string() + " --init detect --model /nonexistent/m.onnx --out " +
                                      (d / "x.jsonl").string());
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("/nonexistent/m.onnx"), std::string::npos) << bad.err;
  const auto blob = ajar::test::RunCli("track " + (d / "frames").string() + " --init blob --out " + (d / "blob.jsonl").string());
  EXPECT_EQ(blob.code, 0) << blob.err;
  EXPECT_EQ(blob.err.find("detected handle box"), std::string::npos) << blob.err;
}

// --handle auto (the default): on a knob door (seed 9 renders a knob) the blob in the detected
// start box is round, so the knob model is used; its M_p is far nearer the truth than with the
// lever model (`--handle lever`). On the lever sequence above it picks the lever.
TEST(StereoCli, HandleAutoPicksTheKnobModelForAKnob) {
  const fs::path d = ajar::test::TempDir("cli_stereo_knob");
  const auto synth = ajar::test::RunCli("synth --out " + d.string() +
                                        " --frames 8 --seed 9 --kind door --sequence --no-events --sensors stereo --width 480 "
                                        "--height 360 --focal-px 393.75 --min-distance-m 1.0 --max-distance-m 1.2 "
                                        "--final-angle-deg 8 --quiet");
  ASSERT_EQ(synth.code, 0) << synth.err;
  const auto truth = ajar::test::ReadJsonLines(d / "truth.jsonl");
  ASSERT_EQ(truth[0]["objects"][0]["type"], "knob") << "the test needs a knob scene";
  auto median_mp_error = [&](const std::string& handle, std::string* kind) {
    const fs::path out = d / ("track_" + handle + ".jsonl");
    const auto r = ajar::test::RunCli("track " + (d / "frames").string() + " --handle " + handle + " --out " + out.string());
    EXPECT_EQ(r.code, 0) << r.err;
    const auto lines = ajar::test::ReadJsonLines(out);
    std::vector<double> e;
    for (size_t f = 0; f < lines.size() && f < truth.size(); ++f) {
      const json& o = lines[f]["objects"][0];
      if (o["status"] == "measured") e.push_back((V(o["mp"]) - V(truth[f]["objects"][0]["mp"])).norm());
    }
    if (kind && !lines.empty() && lines[0].contains("handle_kind")) *kind = lines[0]["handle_kind"];
    EXPECT_GE(e.size(), lines.size() / 2) << handle;
    return Median(e);
  };
  std::string kind;
  const double e_auto = median_mp_error("auto", &kind), e_lever = median_mp_error("lever", nullptr);
  EXPECT_EQ(kind, "knob");
  EXPECT_LT(e_auto, 0.02) << e_auto;
  EXPECT_GT(e_lever, 1.5 * e_auto) << "auto " << e_auto << " lever " << e_lever << " (the lever model should be worse on a knob)";
  // The lever sequence of the other tests: auto picks the lever.
  const fs::path l = Sequence();
  const auto r = ajar::test::RunCli("track " + (l / "frames").string() + " --out " + (l / "auto_kind.jsonl").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("handle kind lever"), std::string::npos) << r.err;
}

TEST(StereoCli, AxisGivesTheHingeSideAndDirection) {
  const fs::path d = Sequence();
  const auto truth = ajar::test::ReadJsonLines(d / "truth.jsonl");
  const fs::path out = d / "axis.jsonl";
  const auto r = ajar::test::RunCli("axis " + (d / "frames").string() + " --rig " + (d / "rig.yaml").string() +
                                    " --hinge auto --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto lines = ajar::test::ReadJsonLines(out);
  ASSERT_EQ(lines.size(), truth.size());
  std::vector<double> dir_err_deg;
  int with_door = 0;
  for (size_t f = 0; f < lines.size(); ++f) {
    if (!lines[f].contains("door") || lines[f]["door"].is_null()) continue;
    const json& dr = lines[f]["door"];
    ++with_door;
    for (const char* k : {"hinge_point", "hinge_direction", "plane", "angle_rad", "normal_at_handle"})
      EXPECT_TRUE(dr.contains(k)) << k;
    EXPECT_EQ(dr["hinge_side"], truth[f]["door"]["hinge_side"]) << f;
    const double c = std::clamp(V(dr["hinge_direction"]).dot(V(truth[f]["door"]["hinge_direction"])), -1.0, 1.0);
    dir_err_deg.push_back(std::acos(c) * 180.0 / M_PI);
  }
  EXPECT_GE(with_door, 12);
  EXPECT_LT(Median(dir_err_deg), 2.0) << Median(dir_err_deg);
}

// --hand: the sequence's simulated hand trajectory (hand.csv from ajar synth --sequence: the true
// M_p + 8 mm noise per axis) fused with the tracker's frames. Every line gets a second object
// with source "fused"; it stays measured while vision is only predicted (the hand still holds the
// handle), and the trajectory's circle gives the hinge.
TEST(StereoCli, TrackWithAHandTrajectoryAddsTheFusedFrame) {
  const fs::path d = Sequence();
  ASSERT_TRUE(fs::exists(d / "hand.csv"));
  const auto truth = ajar::test::ReadJsonLines(d / "truth.jsonl");
  const json& box = truth[0]["objects"][0]["box"];
  const std::string init = std::to_string(box[0].get<double>()) + "," + std::to_string(box[1].get<double>()) + "," +
                           std::to_string(box[2].get<double>()) + "," + std::to_string(box[3].get<double>());
  const fs::path out = d / "track_hand.jsonl";
  const auto r = ajar::test::RunCli("track " + (d / "frames").string() + " --init " + init + " --hinge " +
                                    truth[0]["door"]["hinge_side"].get<std::string>() + " --hand " + (d / "hand.csv").string() +
                                    " --out " + out.string() + " --draw " + (d / "draw_hand").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("fused task frame on 24 of 24 frames"), std::string::npos) << r.err;
  const auto lines = ajar::test::ReadJsonLines(out);
  ASSERT_EQ(lines.size(), truth.size());
  std::vector<double> fused_err, vision_err_predicted, fused_err_predicted;
  int adapted = 0;  // fused objects with the adaptive fusion's diagnostics (--fusion adaptive, the default)
  for (size_t f = 0; f < lines.size(); ++f) {
    ASSERT_EQ(lines[f]["objects"].size(), 2u) << f;
    const json& v = lines[f]["objects"][0];
    const json& o = lines[f]["objects"][1];
    EXPECT_EQ(o["source"], "fused");
    if (o.contains("vision_scale")) {
      ++adapted;
      EXPECT_GE(o["vision_scale"].get<double>(), 1.0) << f;
      EXPECT_EQ(o["vision_offset_m"].size(), 3u) << f;
    }
    EXPECT_EQ(o["status"], "measured") << f;  // a hand sample exists at every frame
    ASSERT_TRUE(o.contains("task_frame") && o.contains("mp")) << f;
    EXPECT_EQ(o["task_frame"]["covariance"].size(), 36u);
    EXPECT_NEAR(lines[f]["t_s"].get<double>(), f / 15.0, 1e-9);
    const double g = o["vision_gain"].get<double>();
    EXPECT_GE(g, 0.0);
    EXPECT_LE(g, 1.0);
    const Eigen::Vector3d mp = V(truth[f]["objects"][0]["mp"]);
    fused_err.push_back((V(o["mp"]) - mp).norm());
    if (v["status"] == "predicted" && v.contains("mp")) {
      vision_err_predicted.push_back((V(v["mp"]) - mp).norm());
      fused_err_predicted.push_back(fused_err.back());
    }
  }
  // The hand samples are within 8 mm per axis of M_p; the fused origin is a weighted mean of
  // them and of vision: a loose bound on its median error.
  EXPECT_LT(Median(fused_err), 0.02) << Median(fused_err);
  // While vision only predicts (hand over the handle, cameras covered), the fused frame follows
  // the hand.
  ASSERT_FALSE(fused_err_predicted.empty());
  EXPECT_LT(Median(fused_err_predicted), Median(vision_err_predicted));
  EXPECT_TRUE(fs::exists(d / "draw_hand" / "000000.png"));
  EXPECT_GT(adapted, 0);
  // --fusion covariance: the gated covariance fusion alone, without those diagnostics.
  const fs::path out_cov = d / "track_hand_cov.jsonl";
  const auto rcov = ajar::test::RunCli("track " + (d / "frames").string() + " --init " + init + " --hinge " +
                                       truth[0]["door"]["hinge_side"].get<std::string>() + " --hand " + (d / "hand.csv").string() +
                                       " --fusion covariance --out " + out_cov.string());
  ASSERT_EQ(rcov.code, 0) << rcov.err;
  for (const json& l : ajar::test::ReadJsonLines(out_cov)) EXPECT_FALSE(l["objects"][1].contains("vision_scale"));
  // The hinge from the trajectory's circle, on a sequence with a still camera (this one's camera
  // drifts, which bends the hand's path in the camera frame): the truth hinge direction within
  // 10°, the radius within 25 % (60° of arc, 8 mm noise per sample; a sanity bound).
  const fs::path still = ajar::test::TempDir("cli_stereo_still");
  const auto rs = ajar::test::RunCli("synth --out " + still.string() +
                                     " --frames 24 --seed 101 --kind door --sequence --sensors stereo --min-distance-m 0.7 "
                                     "--max-distance-m 1.0 --glass 0 --final-angle-deg 60 --camera-motion 0 --quiet");
  ASSERT_EQ(rs.code, 0) << rs.err;
  const auto st = ajar::test::ReadJsonLines(still / "truth.jsonl");
  EXPECT_LT((V(st.front()["camera_in_world"]) - V(st.back()["camera_in_world"])).norm(), 1e-9);
  const auto rh = ajar::test::RunCli("track " + (still / "frames").string() + " --init blob --hand " + (still / "hand.csv").string() +
                                     " --out " + (still / "t.jsonl").string());
  ASSERT_EQ(rh.code, 0) << rh.err;
  const json last = ajar::test::ReadJsonLines(still / "t.jsonl").back()["objects"][1];
  ASSERT_TRUE(last.contains("hand_hinge")) << last.dump();
  const Eigen::Vector3d axis = V(last["hand_hinge"]["direction"]), hd = V(st.back()["door"]["hinge_direction"]).normalized();
  EXPECT_GT(std::abs(axis.dot(hd)), std::cos(10.0 * M_PI / 180.0));
  const Eigen::Vector3d q = V(st.back()["objects"][0]["mp"]) - V(st.back()["door"]["hinge_point"]);
  const double radius = (q - q.dot(hd) * hd).norm();
  EXPECT_NEAR(last["hand_hinge"]["radius_m"].get<double>(), radius, 0.25 * radius);
  EXPECT_EQ(last["hand_pull"], "tangent");
  // --hand-model circle: origin and pull direction from that circle once it spans enough arc; the
  // fused z (v1) then near the true door normal at the end (a sanity bound: 10°).
  const auto rc = ajar::test::RunCli("track " + (still / "frames").string() + " --init blob --hand " + (still / "hand.csv").string() +
                                     " --hand-model circle --out " + (still / "tc.jsonl").string());
  ASSERT_EQ(rc.code, 0) << rc.err;
  const json lc = ajar::test::ReadJsonLines(still / "tc.jsonl").back()["objects"][1];
  EXPECT_EQ(lc["hand_pull"], "circle") << lc.dump();
  EXPECT_EQ(lc["hand_origin"], "circle") << lc.dump();
  EXPECT_EQ(lc["swing"], "pull") << lc.dump();  // --swing auto: the hand comes toward vision's N_p
  EXPECT_TRUE(lc["swing_inferred"].get<bool>());
  ASSERT_TRUE(lc.contains("v1") && st.back()["objects"][0].contains("v1")) << lc.dump();
  EXPECT_GT(std::abs(V(lc["v1"]).normalized().dot(V(st.back()["objects"][0]["v1"]).normalized())), std::cos(10.0 * M_PI / 180.0));
  const auto pull = ajar::test::RunCli("track " + (still / "frames").string() + " --hand " + (still / "hand.csv").string() + " --hand-model arc");
  EXPECT_NE(pull.code, 0);
  EXPECT_NE(pull.err.find("--hand-model"), std::string::npos) << pull.err;
  // Bad trajectories: the file and the line are named; nothing is written for the frames.
  const auto missing = ajar::test::RunCli("track " + (d / "frames").string() + " --hand /nonexistent/hand.csv");
  EXPECT_NE(missing.code, 0);
  EXPECT_NE(missing.err.find("/nonexistent/hand.csv"), std::string::npos) << missing.err;
  const fs::path bad = ajar::test::WriteFile(d / "bad_hand.csv", "t_s,x,y,z\n0,0,0,1\n0.2,0,0,1\n0.1,0,0,1\n");
  const auto back = ajar::test::RunCli("track " + (d / "frames").string() + " --hand " + bad.string());
  EXPECT_NE(back.code, 0);
  EXPECT_NE(back.err.find("bad_hand.csv: line 4"), std::string::npos) << back.err;
  const auto mode = ajar::test::RunCli("track " + (d / "frames").string() + " --hand " + (d / "hand.csv").string() + " --fusion best");
  EXPECT_NE(mode.code, 0);
  EXPECT_NE(mode.err.find("--fusion"), std::string::npos) << mode.err;
}

TEST(StereoCli, TrackBadInputsFailWithClearMessages) {
  const auto r = ajar::test::RunCli("track /nonexistent/frames --rig /nonexistent/rig.yaml");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("/nonexistent/rig.yaml"), std::string::npos) << r.err;
  const auto b = ajar::test::RunCli("track " + Sequence().string() + "/frames --init 1,2,x");
  EXPECT_NE(b.code, 0);
  EXPECT_NE(b.err.find("--init"), std::string::npos) << b.err;
  const auto g = ajar::test::RunCli("track " + Sequence().string() + "/frames --prediction-gate maybe");
  EXPECT_NE(g.code, 0);
  EXPECT_NE(g.err.find("Could not convert"), std::string::npos) << g.err;  // the option exists, the value is bad
  const auto hp = ajar::test::RunCli("track " + Sequence().string() + "/frames --hinge-prediction sometimes");
  EXPECT_NE(hp.code, 0);
  EXPECT_NE(hp.err.find("Could not convert"), std::string::npos) << hp.err;
  const auto mb = ajar::test::RunCli("track " + Sequence().string() + "/frames --motion-bound -1");
  EXPECT_NE(mb.code, 0);
  EXPECT_NE(mb.err.find("--motion-bound"), std::string::npos) << mb.err;
}

// A stereo pair whose images do not have the rig's sizes fails with a line naming the file (it is
// not a "covered camera"), a missing or corrupt right image likewise, and the other pairs go on.
TEST(StereoCli, TrackPairsOfTheWrongSizeAreErrorsNamingTheFile) {
  const fs::path src = Sequence();
  const fs::path d = ajar::test::TempDir("cli_stereo_bad");
  fs::create_directories(d / "frames");
  for (int i = 0; i < 6; ++i)
    for (const char* side : {"", "_right"}) {
      char name[32];
      std::snprintf(name, sizeof(name), "%06d%s.png", i, side);
      fs::copy_file(src / "frames" / name, d / "frames" / name, fs::copy_options::overwrite_existing);
    }
  const cv::Mat tiny(1, 1, CV_8UC3, cv::Scalar::all(90));
  ASSERT_TRUE(cv::imwrite((d / "frames/000002.png").string(), tiny));
  ASSERT_TRUE(cv::imwrite((d / "frames/000003_right.png").string(), cv::Mat(100, 100, CV_8UC3, cv::Scalar::all(90))));
  std::ofstream(d / "frames/000004_right.png") << "not a png";
  const auto out = d / "track.jsonl";
  const auto r = ajar::test::RunCli("track " + (d / "frames").string() + " --rig " + (src / "rig.yaml").string() +
                                    " --quiet --out " + out.string());
  EXPECT_NE(r.code, 0);
  const auto lines = ajar::test::ReadJsonLines(out);
  ASSERT_EQ(lines.size(), 6u);
  auto error = [&](int i) { return lines[i]["error"].is_string() ? lines[i]["error"].get<std::string>() : std::string(); };
  EXPECT_NE(error(2).find("000002.png: image is 1x1 but the rig's left camera is"), std::string::npos) << error(2);
  EXPECT_NE(error(3).find("000003_right.png: image is 100x100 but the rig's right camera is"), std::string::npos) << error(3);
  EXPECT_NE(error(4).find("000004_right.png: cannot decode"), std::string::npos) << error(4);
  for (int i : {0, 1, 5}) {
    EXPECT_TRUE(lines[i]["error"].is_null()) << lines[i].dump();
    EXPECT_EQ(lines[i]["objects"].size(), 1u);
  }
}

namespace {
/// The bundled stereo sequence as an MJPEG AVI pair (OpenCV's own encoder: no FFmpeg needed).
int WriteSequenceVideos(const fs::path& left, const fs::path& right) {
  const fs::path frames = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples" / "sequence" / "frames";
  cv::VideoWriter l(left.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 15, cv::Size(480, 360));
  cv::VideoWriter r(right.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 15, cv::Size(480, 360));
  int n = 0;
  for (char name[32]; std::snprintf(name, sizeof(name), "%06d", n), fs::exists(frames / (std::string(name) + ".png")); ++n) {
    l.write(cv::imread((frames / (std::string(name) + ".png")).string()));
    r.write(cv::imread((frames / (std::string(name) + "_right.png")).string()));
  }
  return n;
}
}  // namespace

TEST(StereoCli, TrackReadsAStereoVideoPairAndDetectReadsVideos) {
  const fs::path dir = ajar::test::TempDir("cli_video");
  const int n = WriteSequenceVideos(dir / "door.avi", dir / "door_right.avi");
  ASSERT_GT(n, 10);
  const fs::path rig = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples" / "sequence" / "rig.yaml";
  const auto r = ajar::test::RunCli("track " + (dir / "door.avi").string() + " --rig " + rig.string() + " -q --out " +
                                    (dir / "t.jsonl").string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto lines = ajar::test::ReadJsonLines(dir / "t.jsonl");
  ASSERT_EQ(static_cast<int>(lines.size()), n);
  int measured = 0;
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(lines[k]["image"], (dir / "door.avi").string());
    EXPECT_EQ(lines[k]["frame"], k);
    EXPECT_NEAR(lines[k]["t_s"].get<double>(), k / 15.0, 1e-3) << "the video's time of frame " << k;
    measured += lines[k]["objects"][0]["status"] == "measured";
  }
  EXPECT_GT(measured, n / 3);
  // detect: one line per frame; a corrupt video is an error line and the other input goes on.
  ajar::test::WriteFile(dir / "broken.mp4", "not a video at all");
  const auto d = ajar::test::RunCli("detect " + (dir / "broken.mp4").string() + " " + (dir / "door.avi").string() +
                                    " --max-frames 5 -q");
  EXPECT_EQ(d.code, 1) << d.err;
  std::vector<nlohmann::json> det;
  std::istringstream ss(d.out);
  for (std::string l; std::getline(ss, l);) det.push_back(nlohmann::json::parse(l));
  ASSERT_EQ(det.size(), 6u) << d.out;
  EXPECT_NE(det[0]["error"].get<std::string>().find("broken.mp4: cannot open video"), std::string::npos) << det[0];
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(det[k + 1]["frame"], k);
    EXPECT_TRUE(det[k + 1]["error"].is_null());
    EXPECT_EQ(det[k + 1]["width"], 480);
  }
  // A stereo video without its right companion; a camera that is not there.
  fs::rename(dir / "door_right.avi", dir / "other.avi");
  const auto no_right = ajar::test::RunCli("track " + (dir / "door.avi").string() + " --rig " + rig.string() + " -q");
  EXPECT_EQ(no_right.code, 1);
  EXPECT_NE(no_right.out.find("no right video"), std::string::npos) << no_right.out;
  const auto cam = ajar::test::RunCli("detect --camera 999 -q");
  EXPECT_EQ(cam.code, 1) << cam.err;
  EXPECT_NE(cam.out.find("camera 999: cannot open"), std::string::npos) << cam.out;
}
