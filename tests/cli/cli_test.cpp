// End-to-end tests of the `ajar` binary on real files.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ajar/core/output.hpp"
#include "cli_util.hpp"

namespace fs = std::filesystem;

TEST(Cli, HelpHasExamplesAndVersionPrints) {
  const auto help = ajar::test::RunCli("--help");
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("Examples:"), std::string::npos);
  EXPECT_NE(help.out.find("calib"), std::string::npos);
  const auto version = ajar::test::RunCli("--version");
  EXPECT_EQ(version.code, 0);
  EXPECT_EQ(version.out.rfind("ajar ", 0), 0u) << version.out;
}

TEST(Cli, UnknownSubcommandFails) { EXPECT_NE(ajar::test::RunCli("nosuchcommand").code, 0); }

TEST(Cli, CalibShowMissingFileNamesIt) {
  const auto r = ajar::test::RunCli("calib show /nonexistent/rig.yaml");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("/nonexistent/rig.yaml: file not found"), std::string::npos) << r.err;
}

TEST(Cli, BatchGoesOnPastCorruptAndEmptyFiles) {
  const fs::path dir = ajar::test::TempDir("cli_batch");
  fs::create_directories(dir / "in");
  cv::Mat good(48, 64, CV_8UC3, cv::Scalar(10, 120, 200));
  ASSERT_TRUE(cv::imwrite((dir / "in" / "b_good.png").string(), good));
  std::ofstream(dir / "in" / "a_corrupt.jpg") << "this is not a jpeg at all";
  std::ofstream(dir / "in" / "c_empty.png");
  // A companion is not an input of its own.
  ASSERT_TRUE(cv::imwrite((dir / "in" / "b_good_right.png").string(), good));
  const fs::path out = dir / "out.jsonl";
  const auto r = ajar::test::RunCli("inputs " + (dir / "in").string() + " --out " + out.string());
  EXPECT_NE(r.code, 0) << "failed inputs must give a non-zero exit code";
  EXPECT_NE(r.err.find("2 of 3 images failed"), std::string::npos) << r.err;

  std::ifstream in(out);
  std::vector<nlohmann::json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0]["schema"], "ajar/1");
  EXPECT_NE(lines[0]["error"].get<std::string>().find("a_corrupt.jpg: cannot decode"), std::string::npos);
  EXPECT_TRUE(lines[1]["error"].is_null());
  EXPECT_EQ(lines[1]["width"], 64);
  EXPECT_EQ(lines[1]["height"], 48);
  EXPECT_NE(lines[1]["companions"]["right"].get<std::string>().find("b_good_right.png"), std::string::npos);
  EXPECT_NE(lines[2]["error"].get<std::string>().find("c_empty.png: file is empty"), std::string::npos);
}

TEST(Cli, MissingInputPathIsAnErrorLineNotACrash) {
  const fs::path dir = ajar::test::TempDir("cli_missing");
  cv::Mat good(8, 8, CV_8UC3, cv::Scalar(1, 2, 3));
  ASSERT_TRUE(cv::imwrite((dir / "ok.png").string(), good));
  const auto r = ajar::test::RunCli("inputs " + (dir / "nope.png").string() + " " + (dir / "ok.png").string() +
                                    " --quiet --out -");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("no such file or folder"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"width\":8"), std::string::npos) << r.out;
}

TEST(Cli, FeaturesContextStepsAreChecked) {
  const auto r = ajar::test::RunCli("features nosuchdir --rig nosuch.yaml --context prior,bogus");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("unknown step 'bogus'"), std::string::npos) << r.err;
  const auto h = ajar::test::RunCli("features --help");
  EXPECT_NE(h.out.find("--context"), std::string::npos) << h.out;
  EXPECT_NE(h.out.find("--detector-rescorer"), std::string::npos) << h.out;
  const auto m = ajar::test::RunCli("features nosuchdir --rig nosuch.yaml --boxes detect --detector-rescorer /nonexistent/r.onnx");
  EXPECT_NE(m.code, 0);
  EXPECT_NE(m.err.find("/nonexistent/r.onnx"), std::string::npos) << m.err;
}

// NaN passed CLI::Range / PositiveNumber checks (every comparison with NaN is false), so
// `--frame-rate nan` reached the fusion and `synth --camera-height-m nan` fell back to the default
// silently (issue 37). Each is now refused naming the option; a frame time far past the hand
// trajectory gets no extrapolated hand frame.
TEST(Cli, NanAndImplausibleNumbersAreRefusedNamingTheOption) {
  const std::string seq = std::string(AJAR_SOURCE_DIR) + "/datasets/samples/sequence";
  const auto dir = ajar::test::TempDir("cli_nan");
  for (const auto& [args, option] : std::vector<std::pair<std::string, std::string>>{
           {"synth --out " + (dir / "s").string() + " --frames 1 --camera-height-m nan", "--camera-height-m"},
           {"synth --out " + (dir / "s").string() + " --frames 1 --pitch-deg inf", "--pitch-deg"},
           {"synth --out " + (dir / "s").string() + " --frames 1 --camera-height-m 40", "--camera-height-m"},
           {"track " + seq + "/frames --rig " + seq + "/rig.yaml --hand " + seq + "/hand.csv --frame-rate nan", "--frame-rate"},
           {"track " + seq + "/frames --rig " + seq + "/rig.yaml --hand " + seq + "/hand.csv --time-offset 1e300", "--time-offset"}}) {
    const auto r = ajar::test::RunCli(args);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_NE(r.err.find(option), std::string::npos) << args << "\n" << r.err;
    EXPECT_TRUE(r.out.empty()) << args;
  }
  if (!std::filesystem::exists(seq + "/hand.csv")) GTEST_SKIP() << seq << "/hand.csv not present";
  const auto late = ajar::test::RunCli("track " + seq + "/frames --rig " + seq + "/rig.yaml --hand " + seq +
                                       "/hand.csv --time-offset 60 -q");
  EXPECT_EQ(late.code, 0) << late.err;
  EXPECT_NE(late.out.find("after the last hand sample used"), std::string::npos);
}

// `ajar inputs` reads every companion it lists (issue 37): a garbage .pcd beside an image was listed
// and never read; now that image gets an error line naming the file.
TEST(Cli, InputsReadsTheCloudCompanion) {
  const auto dir = ajar::test::TempDir("cli_inputs_pcd");
  cv::imwrite((dir / "a.png").string(), cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)));
  cv::imwrite((dir / "b.png").string(), cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)));
  ajar::test::WriteFile(dir / "a.pcd", "garbage, not a PCD file");
  const auto r = ajar::test::RunCli("inputs " + dir.string() + " -q");
  EXPECT_EQ(r.code, 1) << r.err;
  std::istringstream lines(r.out);
  std::string a, b;
  std::getline(lines, a);
  std::getline(lines, b);
  EXPECT_NE(a.find("a.pcd"), std::string::npos) << a;
  EXPECT_NE(a.find("\"error\":\""), std::string::npos) << a;
  EXPECT_NE(b.find("\"error\":null"), std::string::npos) << b;
  // With --quiet, PCL's own console lines ("[pcl::PCDReader::readHeader] ...") are off too.
  EXPECT_EQ(r.err.find("[pcl::"), std::string::npos) << r.err;
}

// Nothing lost (issue 36): a run killed with SIGKILL mid-batch keeps every finished line, each
// complete and valid ajar/1 JSON (each line is flushed as its input finishes).
TEST(CliNothingLost, KillMidBatchKeepsEveryFinishedLine) {
  const auto dir = ajar::test::TempDir("kill_mid_batch");
  const fs::path sample = fs::path(AJAR_SOURCE_DIR) / "datasets/samples/mixed/frames/000000.png";
  constexpr int kImages = 40;
  fs::create_directories(dir / "in");
  for (int i = 0; i < kImages; ++i) fs::copy_file(sample, dir / "in" / ("img_" + std::to_string(100 + i) + ".png"));
  const fs::path out = dir / "out.jsonl";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string in = (dir / "in").string(), o = out.string();
    ::execl(AJAR_CLI, AJAR_CLI, "-q", "detect", in.c_str(), "--out", o.c_str(), "--threads", "1",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  auto lines_now = [&] {
    std::ifstream f(out);
    int n = 0;
    for (std::string l; std::getline(f, l);) n += !l.empty();
    return n;
  };
  const auto t0 = std::chrono::steady_clock::now();
  while (lines_now() < 3 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run ended before it was killed; the test needs a longer batch";
  std::vector<std::string> line_errors;
  const auto frames = ajar::ReadJsonl(out, &line_errors);
  EXPECT_TRUE(line_errors.empty()) << line_errors.front();
  EXPECT_GE(frames.size(), 3u);
  EXPECT_LT(frames.size(), static_cast<std::size_t>(kImages));
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_FALSE(frames[i].error) << *frames[i].error;
    EXPECT_NE(frames[i].image.find("img_" + std::to_string(100 + i)), std::string::npos) << "lines in input order";
  }
}

// The same input and options give the same output, byte for byte (issue 36): detect, features
// (depth and laser, truth boxes) and track, each run twice.
TEST(CliNothingLost, SameInputSameOutput) {
  const std::string mixed = std::string(AJAR_SOURCE_DIR) + "/datasets/samples/mixed";
  const std::string seq = std::string(AJAR_SOURCE_DIR) + "/datasets/samples/sequence";
  const std::vector<std::string> runs = {
      "-q detect " + mixed + "/frames",
      "-q features " + mixed + "/frames --rig " + mixed + "/rig.yaml --boxes truth=" + mixed + "/truth.jsonl --sensor depth",
      "-q features " + mixed + "/frames --rig " + mixed + "/rig.yaml --boxes truth=" + mixed + "/truth.jsonl --sensor laser",
      "-q track " + seq + "/frames --rig " + seq + "/rig.yaml --init blob"};
  for (const auto& args : runs) {
    const auto a = ajar::test::RunCli(args), b = ajar::test::RunCli(args);
    ASSERT_EQ(a.code, 0) << args << "\n" << a.err;
    ASSERT_EQ(b.code, 0) << args << "\n" << b.err;
    EXPECT_GT(std::count(a.out.begin(), a.out.end(), '\n'), 5) << args;
    EXPECT_EQ(a.out, b.out) << args;
  }
}
