// End to end through the `ajar` tool: prior fit, keypoints fit, features on a hand-made RGB-D frame.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "ajar/context/location_prior.hpp"
#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/features/keypoints.hpp"
#include "features_test_util.hpp"
#include "test_util.hpp"
#include "cli/cli_util.hpp"

namespace ajar {
namespace {

int RunAjar(const std::string& args) { return std::system((std::string(AJAR_CLI) + " " + args + " -q").c_str()); }

TEST(Cli, PriorAndKeypointsFit) {
  const auto dir = test::TempDir("cli_fit");
  std::filesystem::create_directories(dir / "labels");
  test::WriteFile(dir / "labels/a.txt", "1 0.5 0.6 0.1 0.05\n1 0.52 0.58 0.1 0.05\n0 0.5 0.5 0.4 0.9\n");
  ASSERT_EQ(RunAjar("prior fit " + (dir / "labels").string() + " --out " + (dir / "prior.json").string()), 0);
  EXPECT_EQ(context::LoadLocationPrior(dir / "prior.json").samples, 2);

  std::ofstream truth(dir / "truth.jsonl");
  for (int i = 0; i < 12; ++i) {
    FrameResult f;
    f.image = "frames/" + std::to_string(i) + ".png";
    ObjectResult o;
    o.box = Box2d{100.0 + i, 200, 60, 20};
    o.p1_img = Eigen::Vector2d(100.0 + i + (i % 2 ? 0.8 : 0.2) * 60, 212);
    o.p2_img = Eigen::Vector2d(100.0 + i + (i % 2 ? 0.1 : 0.9) * 60, 212);
    o.turn = i % 2 ? "anticlockwise" : "clockwise";
    o.type = "lever";
    o.extra["proud_m"] = 0.06;
    f.objects = std::vector<ObjectResult>{o};
    truth << ToJson(f).dump() << '\n';
  }
  truth.close();
  ASSERT_EQ(RunAjar("keypoints fit " + (dir / "truth.jsonl").string() + " --out " + (dir / "kp.json").string()), 0);
  const auto m = features::LoadKeypointModel(dir / "kp.json");
  EXPECT_NEAR(m.For(features::HandleKind::kLever).alpha, 0.2, 1e-9);
  EXPECT_NEAR(m.For(features::HandleKind::kLever).beta, 0.6, 1e-9);
  EXPECT_NEAR(m.For(features::HandleKind::kLever).gamma, 0.9, 1e-9);
  EXPECT_NE(RunAjar("keypoints fit " + (dir / "missing.jsonl").string() + " --out " + (dir / "x.json").string()), 0);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.json"));

  // A malformed line and a missing file are named and left out; the good lines are still fitted.
  {
    std::ifstream in(dir / "truth.jsonl");
    std::ofstream bad(dir / "bad.jsonl");
    std::string line;
    for (int i = 0; std::getline(in, line); ++i) bad << (i == 3 ? "{\"schema\": \"ajar/1\", \"image\": " : line) << '\n';
  }
  const auto r = test::RunCli("keypoints fit " + (dir / "bad.jsonl").string() + " " + (dir / "missing.jsonl").string() +
                              " --out " + (dir / "kp2.json").string());
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("bad.jsonl: line 4"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("missing.jsonl: cannot open"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("11 handles"), std::string::npos) << r.err;
  const auto m2 = features::LoadKeypointModel(dir / "kp2.json");
  EXPECT_NEAR(m2.For(features::HandleKind::kLever).alpha, 0.2, 1e-9);
  EXPECT_EQ(m2.For(features::HandleKind::kLever).samples, 11);
}

// A 640x480 RGB-D frame (frames/000000.png + _depth.png: a plane 1.5 m away with normal n), a door
// box and a handle box in truth.jsonl, and rig.yaml; returns n.
Eigen::Vector3d WriteRgbdFrame(const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir / "frames");
  Rig rig;
  rig.camera_height_m = 1.3;
  SaveRig(rig, dir / "rig.yaml");
  std::mt19937_64 rng(1);
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, 0, -1).normalized();
  SaveDepthPngMm(test::PlaneDepth(rig.left, n, 1.5, 1e-3, rng), dir / "frames/000000_depth.png");
  cv::imwrite((dir / "frames/000000.png").string(), cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 120, 150)));
  FrameResult f;
  f.image = "frames/000000.png";
  ObjectResult h;
  h.box = Box2d{380, 300, 60, 20};
  ObjectResult door;
  door.class_name = "door";
  door.box = Box2d{150, 0, 300, 470};
  f.objects = std::vector<ObjectResult>{h, door};
  std::ofstream(dir / "truth.jsonl") << ToJson(f).dump() << '\n';
  return n;
}

TEST(Cli, FeaturesOnAnRgbdFrame) {
  const auto dir = test::TempDir("cli_features");
  const Eigen::Vector3d n = WriteRgbdFrame(dir);
  const auto out = dir / "features.jsonl";
  ASSERT_EQ(RunAjar("features " + (dir / "frames").string() + " --rig " + (dir / "rig.yaml").string() + " --boxes truth=" +
                (dir / "truth.jsonl").string() + " --sensor depth --out " + out.string() + " --draw " + (dir / "draw").string()),
            0);
  const auto lines = ReadJsonl(out);
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_TRUE(lines[0].objects);
  ASSERT_EQ(lines[0].objects->size(), 1u);
  const ObjectResult& o = lines[0].objects->front();
  EXPECT_EQ(o.status, "measured") << o.reason.value_or("");
  EXPECT_EQ(o.source, "depth");
  ASSERT_TRUE(o.task_frame && o.task_frame->covariance && o.p1 && o.v1);
  EXPECT_GT(o.v1->dot(n), 0.99);
  EXPECT_TRUE(std::filesystem::exists(dir / "draw/000000.png"));
  ASSERT_TRUE(lines[0].door && lines[0].door->plane);
  // Bad --boxes value and a stem without truth fail with an error line / non-zero exit.
  EXPECT_NE(RunAjar("features " + (dir / "frames").string() + " --rig " + (dir / "rig.yaml").string() + " --boxes nonsense"), 0);
  // A negative offset sigma is refused by the option's range check (the same run without it succeeds above).
  EXPECT_NE(RunAjar("features " + (dir / "frames").string() + " --rig " + (dir / "rig.yaml").string() + " --boxes truth=" +
                    (dir / "truth.jsonl").string() + " --sensor depth --laser-unverified-sigma -0.1"),
            0);
}

// Only the siblings the sensor uses are read: a corrupt scan does not stop --sensor depth, fails
// --sensor laser naming the file, and is a warning with --sensor auto (the depth carries on); a
// depth image of the wrong size is an error naming it and both sizes.
TEST(Cli, FeaturesReadsOnlyTheSiblingsItsSensorUses) {
  const auto dir = test::TempDir("cli_features_siblings");
  WriteRgbdFrame(dir);
  test::WriteFile(dir / "frames/000000_scan.csv", "angle_rad,range_m\n0.1,abc\n");
  const std::string base = "features " + (dir / "frames").string() + " --rig " + (dir / "rig.yaml").string() +
                           " --boxes truth=" + (dir / "truth.jsonl").string();
  auto run = [&](const std::string& sensor) {
    const auto out = dir / ("out_" + sensor + ".jsonl");
    const int code = RunAjar(base + " --sensor " + sensor + " --out " + out.string());
    std::ifstream in(out);
    std::string line;
    std::getline(in, line);
    return std::make_pair(code, nlohmann::json::parse(line));
  };
  {
    const auto [code, j] = run("depth");
    EXPECT_EQ(code, 0);
    EXPECT_TRUE(j["error"].is_null()) << j.dump();
    EXPECT_EQ(j["objects"][0]["status"], "measured") << j.dump();
    EXPECT_FALSE(j.contains("warnings"));
  }
  {
    const auto [code, j] = run("laser");
    EXPECT_NE(code, 0);
    ASSERT_TRUE(j["error"].is_string()) << j.dump();
    EXPECT_NE(j["error"].get<std::string>().find("000000_scan.csv: line 2: range_m is not a number"), std::string::npos) << j.dump();
  }
  {
    const auto [code, j] = run("auto");
    EXPECT_EQ(code, 0);
    EXPECT_EQ(j["objects"][0]["status"], "measured") << j.dump();
    EXPECT_EQ(j["objects"][0]["source"], "depth");
    ASSERT_TRUE(j.contains("warnings") && j["warnings"].size() == 1u) << j.dump();
    EXPECT_NE(j["warnings"][0].get<std::string>().find("000000_scan.csv"), std::string::npos);
  }
  cv::imwrite((dir / "frames/000000_depth.png").string(), cv::Mat(24, 32, CV_16UC1, cv::Scalar(1500)));
  {
    const auto [code, j] = run("depth");
    EXPECT_NE(code, 0);
    ASSERT_TRUE(j["error"].is_string()) << j.dump();
    EXPECT_NE(j["error"].get<std::string>().find("000000_depth.png: depth image is 32x24 but the colour image is 640x480"),
              std::string::npos)
        << j.dump();
  }
  {
    const auto [code, j] = run("auto");  // both siblings unreadable: the input fails, both named
    EXPECT_NE(code, 0);
    ASSERT_TRUE(j["error"].is_string()) << j.dump();
    const std::string e = j["error"].get<std::string>();
    EXPECT_NE(e.find("000000_depth.png"), std::string::npos) << e;
    EXPECT_NE(e.find("000000_scan.csv"), std::string::npos) << e;
  }
}

// Truth boxes that are no box (w or h <= 0, NaN) were measured (issue 37): now the image that holds
// one gets an error line naming the file, the image and the box; the other images are measured.
TEST(Cli, FeaturesWithADegenerateTruthBoxFailThatImageOnly) {
  const std::string samples = std::string(AJAR_SOURCE_DIR) + "/datasets/samples/mixed";
  if (!std::filesystem::exists(samples + "/truth.jsonl")) GTEST_SKIP() << samples << "/truth.jsonl not present";
  const auto dir = test::TempDir("cli_features_badbox");
  std::ifstream in(samples + "/truth.jsonl");
  std::ofstream out(dir / "truth.jsonl");
  std::string first_image;
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    auto j = nlohmann::json::parse(line);
    if (first_image.empty())
      for (auto& o : j["objects"])
        if (o["class"] == "handle") {
          o["box"][2] = 0.0;
          first_image = j["image"];
          break;
        }
    out << j.dump() << "\n";
  }
  out.close();
  ASSERT_FALSE(first_image.empty());
  const auto r = test::RunCli("features " + samples + "/frames --rig " + samples + "/rig.yaml --boxes truth=" +
                              (dir / "truth.jsonl").string() + " -q");
  EXPECT_EQ(r.code, 1) << r.err;
  int errors = 0, lines = 0;
  std::istringstream ls(r.out);
  for (std::string line; std::getline(ls, line);) {
    const auto j = nlohmann::json::parse(line);
    ++lines;
    if (j.contains("error") && !j["error"].is_null()) {
      ++errors;
      EXPECT_NE(j["error"].get<std::string>().find("smaller than 1 x 1 px"), std::string::npos) << j["error"];
      EXPECT_NE(j["image"].get<std::string>().find(std::filesystem::path(first_image).filename().string()), std::string::npos);
    }
  }
  EXPECT_EQ(errors, 1);
  EXPECT_GT(lines, 1);
}

// `features --boxes detect --detector-profile NAME` takes the detector of a profile (issue 31): it
// says which model it used, measures the sample frames, and an unknown name lists the profiles.
TEST(Cli, FeaturesWithADetectorProfile) {
  const std::string samples = std::string(AJAR_SOURCE_DIR) + "/datasets/samples/mixed";
  const std::string models = std::string(AJAR_SOURCE_DIR) + "/models";
  if (!std::filesystem::exists(samples + "/truth.jsonl") || !std::filesystem::exists(models + "/detector_profiles.json"))
    GTEST_SKIP() << "sample frames or models/detector_profiles.json not present";
  const std::string base = "features " + samples + "/frames --rig " + samples + "/rig.yaml --boxes detect";
  const auto r = test::RunCli(base + " --detector-profile fast");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("detector profile fast, model"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("handle_detector_int8.onnx"), std::string::npos) << r.err;
  int lines = 0, measured = 0;
  std::istringstream ls(r.out);
  for (std::string line; std::getline(ls, line);) {
    ++lines;
    measured += line.find("\"status\":\"measured\"") != std::string::npos;
  }
  EXPECT_GT(lines, 1);
  EXPECT_GT(measured, 0);
  const auto bad = test::RunCli(base + " --detector-profile turbo");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("the profiles are"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace ajar
