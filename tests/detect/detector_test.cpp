// The OpenCV-dnn detector against the independent Python reference (tests/data/detect/reference.py),
// plus layout detection, decoding, letterbox, thresholds, raw candidates and bad inputs.
#include "ajar/detect/detector.hpp"
#include "ajar/core/output.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "test_util.hpp"

namespace fs = std::filesystem;
using ajar::DetectionResult;
using ajar::Detector;
using ajar::DetectorOptions;
using ajar::OutputLayout;

namespace {

const fs::path kData = fs::path(AJAR_SOURCE_DIR) / "tests" / "data" / "detect";

nlohmann::json LoadExpected() {
  std::ifstream f(kData / "expected.json");
  if (!f) return nlohmann::json::object();
  return nlohmann::json::parse(f);
}

const nlohmann::json& Expected() {
  static const nlohmann::json j = LoadExpected();
  return j;
}

std::vector<std::string> CaseNames() {
  std::vector<std::string> names;
  if (Expected().contains("cases"))
    for (const auto& c : Expected()["cases"]) names.push_back(c["name"]);
  return names;
}

const nlohmann::json& Case(const std::string& name) {
  for (const auto& c : Expected()["cases"])
    if (c["name"] == name) return c;
  throw std::runtime_error("no case " + name);
}

DetectorOptions Options(const std::string& model) {
  DetectorOptions o;
  o.model_path = kData / model;
  return o;
}

cv::Mat Scene() { return cv::imread((kData / "scene.png").string(), cv::IMREAD_UNCHANGED); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Against the Python reference

class ReferenceTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ReferenceTest, MatchesPythonReference) {
  const auto& c = Case(GetParam());
  DetectorOptions o = Options(c["model"]);
  o.layout = ajar::ParseOutputLayout(c["layout"]);
  const auto& jo = c["options"];
  o.score_threshold = jo["score_threshold"];
  o.nms_iou = jo["nms_iou"];
  o.class_aware_nms = jo["class_aware"];
  o.max_detections = jo["max_detections"];
  o.classes = jo["classes"].get<std::vector<std::string>>();
  Detector det(o);
  // The image goes in as stored (grey / 16-bit included): Detect converts.
  const cv::Mat img = cv::imread((kData / c["image"].get<std::string>()).string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty());
  const DetectionResult r = det.Detect(img);
  EXPECT_EQ(r.image_width, c["width"]);
  EXPECT_EQ(r.image_height, c["height"]);
  EXPECT_NEAR(r.letterbox.scale, c["scale"].get<double>(), 1e-12);
  EXPECT_EQ(r.candidates, c["candidates"]);
  const auto& exp = c["detections"];
  ASSERT_EQ(r.detections.size(), exp.size());
  // 1e-3 px in the letterboxed input, in original pixels.
  const double tol = 1e-3 / c["scale"].get<double>();
  std::vector<bool> used(r.detections.size(), false);
  for (std::size_t i = 0; i < exp.size(); ++i) {
    const auto& e = exp[i];
    const std::vector<double> box = e["box"];
    bool found = false;
    for (std::size_t k = 0; k < r.detections.size() && !found; ++k) {
      const auto& d = r.detections[k];
      if (used[k] || d.class_name != e["class"] || std::abs(d.score - e["score"].get<double>()) > 1e-5) continue;
      if (std::abs(d.box.x - box[0]) > tol || std::abs(d.box.y - box[1]) > tol || std::abs(d.box.w - box[2]) > tol ||
          std::abs(d.box.h - box[3]) > tol)
        continue;
      used[k] = found = true;
    }
    EXPECT_TRUE(found) << GetParam() << ": expected detection " << i << " " << e.dump() << " not found";
  }
  for (std::size_t k = 1; k < r.detections.size(); ++k)
    EXPECT_GE(r.detections[k - 1].score, r.detections[k].score) << "detections must be sorted by score";
}

INSTANTIATE_TEST_SUITE_P(Cases, ReferenceTest, ::testing::ValuesIn(CaseNames()),
                         [](const auto& info) { return info.param; });

TEST(Reference, FileHasAllLayouts) {
  std::set<std::string> layouts;
  for (const auto& c : Expected()["cases"]) {
    layouts.insert(c["layout"].get<std::string>());
    EXPECT_FALSE(c["detections"].empty()) << c["name"] << ": a reference case without detections tests little";
  }
  EXPECT_EQ(layouts, (std::set<std::string>{"ajar", "yolov5", "yolov8"}));
}

// ---------------------------------------------------------------------------------------------
// Layouts

// BestDetection: the highest score of the asked class at or above the threshold; a tie keeps the
// earlier detection; none of that class (or none high enough) = nullopt.
TEST(BestDetection, HighestScoreOfTheClassAboveTheThreshold) {
  const auto det = [](const std::string& c, double s, double x) { return ajar::Detection{c, s, ajar::Box2d{x, 0, 10, 10}}; };
  const std::vector<ajar::Detection> d = {det("door", 0.95, 0), det("handle", 0.40, 1), det("handle", 0.70, 2),
                                    det("handle", 0.70, 3), det("handle", 0.20, 4)};
  using ajar::BestDetection;
  const auto best = BestDetection(d, "handle");
  ASSERT_TRUE(best);
  EXPECT_DOUBLE_EQ(best->score, 0.70);
  EXPECT_DOUBLE_EQ(best->box.x, 2.0) << "a tie keeps the earlier detection";
  EXPECT_EQ(BestDetection(d, "door")->class_name, "door");
  EXPECT_FALSE(BestDetection(d, "handle", 0.75));
  EXPECT_TRUE(BestDetection(d, "handle", 0.70)) << "the threshold is inclusive";
  EXPECT_FALSE(BestDetection(d, "cabinet_door"));
  EXPECT_FALSE(BestDetection({}, "handle"));
}

TEST(Layout, AutoDetectionFromShape) {
  using ajar::DetectOutputLayout;
  EXPECT_EQ(DetectOutputLayout({1, 3549, 8}, 4), OutputLayout::kAjar);
  EXPECT_EQ(DetectOutputLayout({1, 25200, 85}, 80), OutputLayout::kYoloV5);
  EXPECT_EQ(DetectOutputLayout({1, 84, 8400}, 80), OutputLayout::kYoloV8);
  EXPECT_EQ(DetectOutputLayout({84, 8400}, 80), OutputLayout::kYoloV8);
  EXPECT_EQ(DetectOutputLayout({1, 84, 8400}, -1), OutputLayout::kYoloV8);
  EXPECT_THROW(DetectOutputLayout({1, 25200, 85}, -1), std::runtime_error);  // ajar or v5: ambiguous
  EXPECT_THROW(DetectOutputLayout({1, 100, 7}, 4), std::runtime_error);
  EXPECT_THROW(DetectOutputLayout({1, 2, 3, 4}, 4), std::runtime_error);
  EXPECT_EQ(ajar::ParseOutputLayout("yolov8"), OutputLayout::kYoloV8);
  EXPECT_THROW(ajar::ParseOutputLayout("yolov7"), std::invalid_argument);
}

TEST(Layout, AutoResolvesEachTestModel) {
  for (const auto& [model, layout] : std::vector<std::pair<std::string, OutputLayout>>{
           {"tiny_ajar.onnx", OutputLayout::kAjar},
           {"tiny_yolov5.onnx", OutputLayout::kYoloV5},
           {"tiny_yolov8.onnx", OutputLayout::kYoloV8}}) {
    Detector det(Options(model));
    EXPECT_EQ(det.layout(), layout) << model;
    EXPECT_EQ(det.class_names().size(), 4u);
    EXPECT_EQ(det.class_names()[1], "handle");
    EXPECT_EQ(det.input_width(), 64);
    EXPECT_EQ(det.input_height(), 64);
  }
}

TEST(Layout, WithoutNamesYoloV8IsStillRecognisedButAjarIsAmbiguous) {
  const fs::path dir = ajar::test::TempDir("detect_nonames");
  fs::copy_file(kData / "tiny_yolov8.onnx", dir / "v8.onnx");
  fs::copy_file(kData / "tiny_ajar.onnx", dir / "a.onnx");
  DetectorOptions o;
  o.model_path = dir / "v8.onnx";
  Detector v8(o);
  EXPECT_EQ(v8.layout(), OutputLayout::kYoloV8);
  EXPECT_EQ(v8.class_names(), (std::vector<std::string>{"class0", "class1", "class2", "class3"}));
  o.model_path = dir / "a.onnx";
  try {
    Detector a(o);
    FAIL() << "expected an ambiguity error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot be told apart"), std::string::npos) << e.what();
  }
  o.layout = OutputLayout::kAjar;  // an explicit layout resolves it
  EXPECT_EQ(Detector(o).class_names().size(), 4u);
  // An explicit names file elsewhere.
  o.layout = OutputLayout::kAuto;
  o.names_path = kData / "tiny_ajar.names";
  EXPECT_EQ(Detector(o).layout(), OutputLayout::kAjar);
}

TEST(Decode, YoloV5ScoreIsObjectnessTimesClass) {
  // Two anchors, two classes: (cx cy w h obj c0 c1).
  float data[] = {10, 20, 4, 6, 0.5f, 0.8f, 0.1f,  //
                  30, 40, 2, 2, 0.9f, 0.2f, 0.9f};
  const int shape[] = {1, 2, 7};
  const cv::Mat out(3, shape, CV_32F, data);
  const auto c = ajar::DecodeOutput(out, OutputLayout::kYoloV5, 0.1);
  ASSERT_EQ(c.size(), 3u);  // 0.4 (a0 c0), 0.18 (a1 c0), 0.81 (a1 c1); 0.05 (a0 c1) is below
  EXPECT_EQ(c[0].anchor, 0);
  EXPECT_EQ(c[0].class_id, 0);
  EXPECT_FLOAT_EQ(c[0].score, 0.4f);
  EXPECT_DOUBLE_EQ(c[0].x1, 8.0);
  EXPECT_DOUBLE_EQ(c[0].y1, 17.0);
  EXPECT_DOUBLE_EQ(c[0].x2, 12.0);
  EXPECT_DOUBLE_EQ(c[0].y2, 23.0);
  EXPECT_EQ(c[2].class_id, 1);
  EXPECT_FLOAT_EQ(c[2].score, 0.81f);
  // Class filter.
  const auto only1 = ajar::DecodeOutput(out, OutputLayout::kYoloV5, 0.1, {false, true});
  ASSERT_EQ(only1.size(), 1u);
  EXPECT_EQ(only1[0].anchor, 1);
}

TEST(Decode, YoloV8IsChannelsFirst) {
  // (1, 4+1, 3): rows cx, cy, w, h, c0 over three anchors.
  float data[] = {10, 20, 30,  //
                  1, 2, 3,     //
                  2, 4, 6,     //
                  2, 2, 2,     //
                  0.3f, 0.9f, 0.05f};
  const int shape[] = {1, 5, 3};
  const cv::Mat out(3, shape, CV_32F, data);
  const auto c = ajar::DecodeOutput(out, OutputLayout::kYoloV8, 0.25);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[1].anchor, 1);
  EXPECT_DOUBLE_EQ(c[1].x1, 18.0);
  EXPECT_DOUBLE_EQ(c[1].x2, 22.0);
  EXPECT_DOUBLE_EQ(c[1].y1, 1.0);
  EXPECT_DOUBLE_EQ(c[1].y2, 3.0);
  EXPECT_THROW(ajar::DecodeOutput(out, OutputLayout::kAjar, 0.25), std::runtime_error);  // 3 - 4 < 1 class
}

TEST(Nms, ClassAwareKeepsOverlappingBoxesOfDifferentClasses) {
  std::vector<ajar::DetectionCandidate> c = {
      {0, 0, 0.9f, 0, 0, 10, 10}, {1, 0, 0.8f, 1, 1, 11, 11}, {2, 1, 0.7f, 0, 0, 10, 10}, {3, 0, 0.6f, 50, 50, 60, 60}};
  EXPECT_EQ(ajar::NonMaximumSuppression(c, 0.5, true), (std::vector<int>{0, 2, 3}));
  EXPECT_EQ(ajar::NonMaximumSuppression(c, 0.5, false), (std::vector<int>{0, 3}));
  EXPECT_EQ(ajar::NonMaximumSuppression(c, 0.7, true), (std::vector<int>{0, 1, 2, 3}));  // IoU 81/119 = 0.68
}

TEST(Nms, SameAsOpenCvNmsBoxesAndEarlyStopKeepsTheTopK) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> pos(0, 200), size(5, 80);
  std::uniform_real_distribution<float> score(0.01f, 1.0f);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<ajar::DetectionCandidate> c(400);
    std::vector<cv::Rect2d> rects;
    std::vector<float> scores;
    for (int i = 0; i < 400; ++i) {
      const double x = pos(rng), y = pos(rng);
      c[i] = {i, 0, score(rng), x, y, x + size(rng), y + size(rng)};
      rects.emplace_back(c[i].x1, c[i].y1, c[i].x2 - c[i].x1, c[i].y2 - c[i].y1);
      scores.push_back(c[i].score);
    }
    std::vector<int> cv_idx;
    cv::dnn::NMSBoxes(rects, scores, 0.0f, 0.45f, cv_idx);
    std::stable_sort(cv_idx.begin(), cv_idx.end(), [&](int a, int b) { return scores[a] > scores[b]; });
    const auto ours = ajar::NonMaximumSuppression(c, 0.45, true);
    ASSERT_EQ(ours, cv_idx) << "trial " << trial;
    const auto top = ajar::NonMaximumSuppression(c, 0.45, true, 10);
    ASSERT_EQ(top, std::vector<int>(ours.begin(), ours.begin() + std::min<std::size_t>(10, ours.size())));
  }
}

// ---------------------------------------------------------------------------------------------
// Letterbox

TEST(Letterbox, TopLeftPlacementAndHalfEvenRounding) {
  auto lb = ajar::ComputeLetterbox(120, 80, 64, 64);
  EXPECT_DOUBLE_EQ(lb.scale, 64.0 / 120.0);
  EXPECT_EQ(lb.resized_w, 64);
  EXPECT_EQ(lb.resized_h, 43);  // 42.67
  lb = ajar::ComputeLetterbox(12, 5, 6, 6);  // r = 0.5, 2.5 rounds to 2 like Python's round()
  EXPECT_EQ(lb.resized_h, 2);
  lb = ajar::ComputeLetterbox(1, 1, 416, 416);
  EXPECT_EQ(lb.resized_w, 416);
  lb = ajar::ComputeLetterbox(10000, 1, 416, 416);
  EXPECT_EQ(lb.resized_h, 1);  // never 0
  EXPECT_THROW(ajar::ComputeLetterbox(0, 5, 64, 64), std::invalid_argument);

  cv::Mat img(20, 40, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat canvas = ajar::LetterboxImage(img, ajar::ComputeLetterbox(40, 20, 16, 16));
  ASSERT_EQ(canvas.size(), cv::Size(16, 16));
  EXPECT_EQ(canvas.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(canvas.at<cv::Vec3b>(7, 15), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(canvas.at<cv::Vec3b>(8, 0), cv::Vec3b(114, 114, 114));
  EXPECT_EQ(canvas.at<cv::Vec3b>(15, 15), cv::Vec3b(114, 114, 114));

  // The one-pass blob equals blobFromImage of the canvas (RGB, / 255).
  const cv::Mat scene = Scene();
  const auto lb2 = ajar::ComputeLetterbox(scene.cols, scene.rows, 64, 64);
  const cv::Mat ours = ajar::LetterboxBlob(scene, lb2);
  const cv::Mat ref = cv::dnn::blobFromImage(ajar::LetterboxImage(scene, lb2), 1.0 / 255.0, cv::Size(), cv::Scalar(),
                                             true, false, CV_32F);
  ASSERT_EQ(ours.total(), ref.total());
  EXPECT_EQ(std::vector<int>(ours.size.p, ours.size.p + 4), (std::vector<int>{1, 3, 64, 64}));
  EXPECT_LT(cv::norm(ours.reshape(1, 1), ref.reshape(1, 1), cv::NORM_INF), 1e-6);
}

// ---------------------------------------------------------------------------------------------
// Behaviour

TEST(Detect, ThresholdsFilterAndMaxDetections) {
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.1;
  Detector loose(o);
  const auto all = loose.Detect(Scene()).detections;
  o.score_threshold = 0.9;
  Detector strict(o);
  const auto few = strict.Detect(Scene()).detections;
  EXPECT_LT(few.size(), all.size());
  for (const auto& d : few) EXPECT_GT(d.score, 0.9);
  o.score_threshold = 0.1;
  o.max_detections = 2;
  EXPECT_EQ(Detector(o).Detect(Scene()).detections.size(), 2u);
  o.max_detections = 100;
  o.classes = {"handle", "door"};
  const auto hd = Detector(o).Detect(Scene()).detections;
  ASSERT_FALSE(hd.empty());
  std::set<std::string> classes;
  for (const auto& d : hd) classes.insert(d.class_name);
  EXPECT_EQ(classes, (std::set<std::string>{"handle", "door"}));
}

TEST(Detect, BoxesLieInsideTheImageAndFindTheBlocks) {
  Detector det(Options("tiny_ajar.onnx"));
  const auto r = det.Detect(Scene());
  ASSERT_FALSE(r.detections.empty());
  for (const auto& d : r.detections) {
    EXPECT_GE(d.box.x, 0.0);
    EXPECT_GE(d.box.y, 0.0);
    EXPECT_LE(d.box.x + d.box.w, 120.0 + 1e-9);
    EXPECT_LE(d.box.y + d.box.h, 80.0 + 1e-9);
  }
  // The best "handle" box is centred on the green block (52..70, 30..42) of the scene, give or
  // take one stride-8 cell (15 px here).
  bool handle = false;
  for (const auto& d : r.detections) {
    if (d.class_name != "handle") continue;
    const Eigen::Vector2d c = d.box.Centre();
    EXPECT_NEAR(c.x(), 61.0, 15.0);
    EXPECT_NEAR(c.y(), 36.0, 15.0);
    handle = true;
    break;
  }
  EXPECT_TRUE(handle);
  EXPECT_GT(r.inference_ms, 0.0);
}

TEST(Detect, RawCandidatesForTheContextStage) {
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.keep_raw = true;
  o.raw_score_threshold = 0.01;
  Detector det(o);
  const auto r = det.Detect(Scene());
  o.keep_raw = false;
  o.score_threshold = 0.01;
  const int n_low = Detector(o).Detect(Scene()).candidates;
  // Raw boxes are the low-threshold candidates less those that lie wholly in the letterbox padding.
  EXPECT_LE(static_cast<int>(r.raw.size()), n_low);
  EXPECT_GT(static_cast<int>(r.raw.size()), n_low / 2);
  EXPECT_GT(r.raw.size(), r.detections.size());
  for (std::size_t k = 1; k < r.raw.size(); ++k) EXPECT_GE(r.raw[k - 1].score, r.raw[k].score);
  for (const auto& d : r.detections) {
    bool in_raw = false;
    for (const auto& w : r.raw)
      in_raw |= w.class_name == d.class_name && w.score == d.score && w.box.x == d.box.x && w.box.y == d.box.y;
    EXPECT_TRUE(in_raw) << "every NMS box is one of the raw candidates";
  }
  EXPECT_TRUE(Detector(Options("tiny_ajar.onnx")).Detect(Scene()).raw.empty()) << "raw only with keep_raw";
}

TEST(Detect, ExtremeImageSizesAndTypes) {
  Detector det(Options("tiny_ajar.onnx"));
  EXPECT_NO_THROW(det.Detect(cv::Mat(1, 1, CV_8UC3, cv::Scalar(0, 200, 0))));
  EXPECT_NO_THROW(det.Detect(cv::Mat(1, 5000, CV_8UC1, cv::Scalar(7))));
  {
    cv::Mat big(10000, 10000, CV_8UC1, cv::Scalar(128));
    const auto r = det.Detect(big);
    EXPECT_EQ(r.image_width, 10000);
    EXPECT_DOUBLE_EQ(r.letterbox.scale, 64.0 / 10000.0);
  }
  // 16-bit and float versions of the scene give the 8-bit result.
  const cv::Mat scene = Scene();
  cv::Mat s16, sf, sa;
  scene.convertTo(s16, CV_16U, 257.0);
  scene.convertTo(sf, CV_32F, 1.0 / 255.0);
  cv::cvtColor(scene, sa, cv::COLOR_BGR2BGRA);
  const auto ref = det.Detect(scene).detections;
  for (const cv::Mat& m : {s16, sf, sa}) {
    const auto r = det.Detect(m);
    ASSERT_EQ(r.detections.size(), ref.size());
    for (std::size_t i = 0; i < ref.size(); ++i) EXPECT_NEAR(r.detections[i].score, ref[i].score, 1e-6);
    EXPECT_FALSE(r.diagnostics.empty()) << "a conversion is reported";
  }
  EXPECT_THROW(det.Detect(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(det.Detect(cv::Mat(4, 4, CV_8UC2)), std::invalid_argument);
}

TEST(Detect, InputSizeComesFromTheSidecarForSymbolicModels) {
  Detector det(Options("ajar_dynamic.onnx"));
  EXPECT_EQ(det.input_width(), 64);
  bool from_json = false;
  for (const auto& n : det.load_notes()) from_json |= n.find("ajar_dynamic.json") != std::string::npos;
  EXPECT_TRUE(from_json);
}

// ---------------------------------------------------------------------------------------------
// Bad inputs

TEST(BadInput, MissingCorruptAndEmptyModelsNameTheFile) {
  const fs::path dir = ajar::test::TempDir("detect_bad");
  auto expect_error = [](const fs::path& model, const std::string& what) {
    DetectorOptions o;
    o.model_path = model;
    try {
      Detector d(o);
      ADD_FAILURE() << model << ": expected an error";
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(model.string()), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  expect_error(dir / "nope.onnx", "not found");
  expect_error(ajar::test::WriteFile(dir / "garbage.onnx", std::string(5000, '\x7f') + "not a protobuf"),
               "cannot load ONNX model");
  expect_error(ajar::test::WriteFile(dir / "empty.onnx", ""), "empty");
  // Truncated real model.
  {
    std::ifstream in(kData / "tiny_ajar.onnx", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ajar::test::WriteFile(dir / "truncated.onnx", bytes.substr(0, bytes.size() / 2));
  }
  expect_error(dir / "truncated.onnx", "cannot load ONNX model");
  expect_error(dir, "directory");
}

TEST(BadInput, InputSizeAgainstAFixedModelIsAClearError) {
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.input_size_px = 416;
  try {
    Detector d(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("does not match the fixed input 64x64"), std::string::npos) << e.what();
  }
  o.input_size_px = 64;
  EXPECT_NO_THROW(Detector{o});
  // A symbolic-size model run at a size its constants do not fit fails at load, not per image.
  o = Options("ajar_dynamic.onnx");
  o.input_size_px = 96;
  EXPECT_THROW(Detector{o}, std::runtime_error);
}

TEST(BadInput, NamesClassesAndOptions) {
  const fs::path dir = ajar::test::TempDir("detect_names");
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.names_path = ajar::test::WriteFile(dir / "three.names", "a\nb\nc\n");
  // With 3 names the (1, 80, 8) output reads as yolov5 (5 + 3) under auto; as ajar it is a mismatch.
  EXPECT_EQ(Detector(o).layout(), OutputLayout::kYoloV5);
  o.layout = OutputLayout::kAjar;
  EXPECT_THROW(Detector{o}, std::runtime_error);  // 3 names, 4 classes
  o.layout = OutputLayout::kAuto;
  o.names_path = dir / "missing.names";
  EXPECT_THROW(Detector{o}, std::runtime_error);
  o = Options("tiny_ajar.onnx");
  o.classes = {"handel"};
  try {
    Detector d(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("door, handle, cabinet_door, refrigerator_door"), std::string::npos) << e.what();
  }
  for (auto bad : std::vector<std::function<void(DetectorOptions&)>>{
           [](auto& x) { x.score_threshold = 1.5; }, [](auto& x) { x.nms_iou = -0.1; },
           [](auto& x) { x.max_detections = 0; }, [](auto& x) { x.input_size_px = -3; },
           [](auto& x) { x.model_path.clear(); }, [](auto& x) { x.num_threads = -1; }}) {
    DetectorOptions b = Options("tiny_ajar.onnx");
    bad(b);
    EXPECT_THROW(b.Validate(), std::invalid_argument);
    EXPECT_THROW(Detector{b}, std::invalid_argument);
  }
}

// ---------------------------------------------------------------------------------------------
// The committed model (models/, issue 4), when present

TEST(CommittedModel, LoadsAsOurLayoutWithFourClasses) {
  const fs::path model = fs::path(AJAR_SOURCE_DIR) / "models" / "handle_detector.onnx";
  if (!fs::exists(model)) GTEST_SKIP() << model << " not present (trained by models/train.sh)";
  DetectorOptions o;
  o.model_path = model;
  Detector det(o);
  EXPECT_EQ(det.layout(), OutputLayout::kAjar);
  EXPECT_EQ(det.class_names(), (std::vector<std::string>{"door", "handle", "cabinet_door", "refrigerator_door"}));
  const auto r = det.Detect(Scene());
  for (const auto& d : r.detections) {
    EXPECT_GT(d.score, o.score_threshold);
    EXPECT_TRUE(d.box.w > 0 && d.box.h > 0) << d.class_name;
  }
}

namespace {
// A rendered sample frame (datasets/samples/mixed) with its labelled handle boxes.
struct SampleFrame {
  std::string image;
  cv::Mat bgr;
  std::vector<ajar::Box2d> handles;
};

// The frames of samples/truth.jsonl with at least one labelled handle (at most max_frames).
std::vector<SampleFrame> SampleFramesWithHandles(const fs::path& samples, int max_frames = 1 << 30) {
  std::vector<SampleFrame> out;
  std::ifstream f(samples / "truth.jsonl");
  for (std::string line; std::getline(f, line) && static_cast<int>(out.size()) < max_frames;) {
    if (line.empty()) continue;
    const auto j = nlohmann::json::parse(line);
    SampleFrame s;
    s.image = j["image"].get<std::string>();
    for (const auto& obj : j["objects"])
      if (obj["class"] == "handle") {
        const auto& b = obj["box"];
        s.handles.push_back({b[0].get<double>(), b[1].get<double>(), b[2].get<double>(), b[3].get<double>()});
      }
    if (s.handles.empty()) continue;
    s.bgr = cv::imread((samples / s.image).string());
    out.push_back(std::move(s));
  }
  return out;
}
}  // namespace

// The demo must find the handles in datasets/samples (issue 4): over the rendered frames with
// labelled handles (datasets/samples/mixed/truth.jsonl), some handle box at the CLI's default
// threshold overlaps a labelled handle with IoU >= 0.5 in at least a third of the frames. The floor
// is a regression guard far above chance (a broken model or pre-processing scores 0), fixed before
// the model it guards was trained; it is no accuracy figure (those are in models/README.md).
TEST(CommittedModel, FindsTheHandlesInTheSampleFrames) {
  const fs::path model = fs::path(AJAR_SOURCE_DIR) / "models" / "handle_detector.onnx";
  const fs::path samples = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples" / "mixed";
  if (!fs::exists(model)) GTEST_SKIP() << model << " not present (trained by models/train.sh)";
  if (!fs::exists(samples / "truth.jsonl")) GTEST_SKIP() << samples / "truth.jsonl" << " not present";
  DetectorOptions o;
  o.model_path = model;
  Detector det(o);
  int frames = 0, found = 0;
  for (const SampleFrame& s : SampleFramesWithHandles(samples)) {
    ASSERT_FALSE(s.bgr.empty()) << s.image;
    ++frames;
    bool hit = false;
    for (const auto& d : det.Detect(s.bgr).detections)
      for (const auto& t : s.handles)
        if (d.class_name == "handle" && ajar::IoU(d.box, t) >= 0.5) hit = true;
    found += hit;
  }
  ASSERT_GT(frames, 0) << "no labelled handle in " << samples / "truth.jsonl";
  EXPECT_GE(3 * found, frames) << "handle found in " << found << " of " << frames << " sample frames";
}

// The committed re-scorer (models/handle_rescorer.onnx, the detector-feature network) through the
// C++ path on the sample frames: it loads from its sidecar, classifies every handle box of the tiled
// detector, changes their scores, and the handles are still found (the same floor as above).
TEST(CommittedModel, RescorerReordersTheSampleHandles) {
  const fs::path model = fs::path(AJAR_SOURCE_DIR) / "models" / "handle_detector.onnx";
  const fs::path rescorer = fs::path(AJAR_SOURCE_DIR) / "models" / "handle_rescorer.onnx";
  const fs::path samples = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples" / "mixed";
  if (!fs::exists(model) || !fs::exists(rescorer)) GTEST_SKIP() << model << " or " << rescorer << " not present";
  if (!fs::exists(samples / "truth.jsonl")) GTEST_SKIP() << samples / "truth.jsonl" << " not present";
  DetectorOptions o;
  o.model_path = model;
  o.tiles_per_side = 2;
  Detector plain(o);
  o.rescorer_path = rescorer;
  Detector rescored(o);
  int frames = 0, found = 0, classified = 0, changed = 0;
  for (const SampleFrame& s : SampleFramesWithHandles(samples, 6)) {
    ASSERT_FALSE(s.bgr.empty()) << s.image;
    ++frames;
    const auto a = plain.Detect(s.bgr), r = rescored.Detect(s.bgr);
    int handles = 0;
    for (const auto& d : a.detections) handles += d.class_name == "handle";
    EXPECT_EQ(r.rescored, handles) << s.image;
    classified += r.rescored;
    bool hit = false;
    for (const auto& d : r.detections) {
      if (d.class_name != "handle") continue;
      EXPECT_TRUE(d.score > o.score_threshold && d.score <= 1.0) << d.score;
      for (const auto& t : s.handles) hit |= ajar::IoU(d.box, t) >= 0.5;
      bool same = false;  // the same box without the re-scorer, with an unchanged score
      for (const auto& e : a.detections)
        if (e.class_name == "handle" && ajar::IoU(e.box, d.box) > 0.999 && std::abs(e.score - d.score) < 1e-6) same = true;
      changed += !same;
    }
    found += hit;
  }
  ASSERT_GT(frames, 0);
  EXPECT_GT(classified, 0);
  EXPECT_GT(changed, 0) << "the re-scorer changed no handle score";
  EXPECT_GE(3 * found, frames) << "handle found in " << found << " of " << frames << " sample frames";
}

// ---------------------------------------------------------------------------------------------
// Tiled inference (DetectorOptions::tiles_per_side)

namespace {
// A 256x256 grey image with one 16x16 green "handle" block centred at (centre, centre): in the
// tiny model's 64-px full-image pass the block is 4 px, a quarter of an 8-px cell at most, so no
// cell's mean colour turns green enough; a 3x3 tile (~124 px wide) magnifies it 2x (8 px).
cv::Mat SmallHandleScene(int centre) {
  cv::Mat img(256, 256, CV_8UC3, cv::Scalar::all(128));
  cv::rectangle(img, cv::Rect(centre - 8, centre - 8, 16, 16), cv::Scalar(0, 255, 0), cv::FILLED);
  return img;
}

bool HandleNear(const std::vector<ajar::Detection>& dets, double cx, double cy, double tol) {
  for (const auto& d : dets)
    if (d.class_name == "handle" && std::abs(d.box.Centre().x() - cx) < tol && std::abs(d.box.Centre().y() - cy) < tol)
      return true;
  return false;
}
}  // namespace

TEST(Tiling, TilesFindASmallHandleTheFullPassMissesAtItsPlaceInTheImage) {
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> pos(40, 216);
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.3;
  int missed_full = 0, found_tiled = 0, trials = 12;
  for (int t = 0; t < trials; ++t) {
    const int c = pos(rng);
    const cv::Mat img = SmallHandleScene(c);
    o.tiles_per_side = 1;
    const DetectionResult full = Detector(o).Detect(img);
    EXPECT_EQ(full.passes, 1);
    missed_full += !HandleNear(full.detections, c, c, 12.0);
    o.tiles_per_side = 3;
    const DetectionResult tiled = Detector(o).Detect(img);
    EXPECT_EQ(tiled.passes, 10);
    // boxes from tiles are mapped back into original-image pixels
    found_tiled += HandleNear(tiled.detections, c, c, 12.0);
    for (const auto& d : tiled.detections) {
      EXPECT_GE(d.box.x, 0.0);
      EXPECT_LE(d.box.x + d.box.w, 256.0 + 1e-9);
    }
  }
  EXPECT_EQ(missed_full, trials) << "the full pass alone should not see a 4-px block";
  EXPECT_GE(found_tiled, trials - 2) << "the tiles should find the block at its place";
}

TEST(Tiling, OnlyTileClassesComeFromTheTiles) {
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.3;
  o.tiles_per_side = 3;
  o.tile_classes = {"door"};
  const cv::Mat img = SmallHandleScene(100);
  EXPECT_FALSE(HandleNear(Detector(o).Detect(img).detections, 100, 100, 12.0));
  o.tile_classes = {"handle"};
  EXPECT_TRUE(HandleNear(Detector(o).Detect(img).detections, 100, 100, 12.0));
  o.tile_classes = {"knocker"};
  EXPECT_THROW(Detector{o}, std::invalid_argument);
  o.tile_classes = {"handle"};
  o.tiles_per_side = 0;
  EXPECT_THROW(Detector{o}, std::invalid_argument);
  o.tiles_per_side = 2;
  o.tile_overlap = 1.0;
  EXPECT_THROW(Detector{o}, std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Weighted boxes fusion (DetectorOptions::tile_merge = kBoxFusion)

TEST(BoxFusion, OneObjectsBoxesAverageByScoreAndKeepTheTopScore) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> pos(20, 300), side(12, 60);
  std::normal_distribution<double> jitter(0.0, 1.0);
  std::uniform_real_distribution<float> score(0.05f, 0.95f);
  double fused_err = 0, top_err = 0;
  const int trials = 60;
  for (int t = 0; t < trials; ++t) {
    const double x = pos(rng), y = pos(rng), w = side(rng), h = side(rng);
    const double sd = 0.04 * std::min(w, h);  // small enough that every copy overlaps the mean > 0.45
    std::vector<ajar::DetectionCandidate> c;
    const int copies = 2 + t % 6;
    for (int i = 0; i < copies; ++i)
      c.push_back({i, 1, score(rng), x + sd * jitter(rng), y + sd * jitter(rng), x + w + sd * jitter(rng),
                   y + h + sd * jitter(rng)});
    c.push_back({100, 1, 0.5f, x + 400, y, x + 400 + w, y + h});  // same class, elsewhere
    c.push_back({101, 0, 0.99f, x, y, x + w, y + h});             // a class that is not fused
    const auto fused = ajar::WeightedBoxFusion(c, 0.45, {false, true});
    ASSERT_EQ(fused.size(), 2u) << "trial " << t;
    for (const auto& f : fused) EXPECT_EQ(f.class_id, 1);
    // the object's cluster: the score-weighted mean of its copies, with the highest copy score
    double ws = 0, x1 = 0, y1 = 0, x2 = 0, y2 = 0;
    float top = 0;
    int top_i = 0;
    for (int i = 0; i < copies; ++i) {
      ws += c[i].score, x1 += c[i].score * c[i].x1, y1 += c[i].score * c[i].y1;
      x2 += c[i].score * c[i].x2, y2 += c[i].score * c[i].y2;
      if (c[i].score > top) top = c[i].score, top_i = i;
    }
    const auto& obj = fused[0].x1 < x + 200 ? fused[0] : fused[1];
    EXPECT_FLOAT_EQ(obj.score, top);
    EXPECT_EQ(obj.anchor, top_i);
    EXPECT_NEAR(obj.x1, x1 / ws, 1e-9);
    EXPECT_NEAR(obj.y2, y2 / ws, 1e-9);
    const auto& far = fused[0].x1 < x + 200 ? fused[1] : fused[0];
    EXPECT_DOUBLE_EQ(far.x1, x + 400);  // a lone box is kept as it is
    auto err = [&](double a1, double b1, double a2, double b2) {
      return std::abs(a1 - x) + std::abs(b1 - y) + std::abs(a2 - x - w) + std::abs(b2 - y - h);
    };
    fused_err += err(obj.x1, obj.y1, obj.x2, obj.y2);
    top_err += err(c[top_i].x1, c[top_i].y1, c[top_i].x2, c[top_i].y2);
  }
  // averaging independent corner noise localises better than the top-scoring copy alone
  EXPECT_LT(fused_err, 0.8 * top_err);
}

TEST(BoxFusion, SeparateObjectsStaySeparateAndOrderIsByScore) {
  // Two boxes with IoU 1/3 (< 0.45) stay apart; at a threshold below 1/3 they fuse.
  std::vector<ajar::DetectionCandidate> c = {{0, 0, 0.6f, 0, 0, 20, 10}, {1, 0, 0.8f, 10, 0, 30, 10}};
  auto f = ajar::WeightedBoxFusion(c, 0.45, {true});
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].anchor, 1);  // highest score first
  EXPECT_EQ(f[1].anchor, 0);
  f = ajar::WeightedBoxFusion(c, 0.3, {true});
  ASSERT_EQ(f.size(), 1u);
  EXPECT_FLOAT_EQ(f[0].score, 0.8f);
  EXPECT_NEAR(f[0].x1, (0.8 * 10 + 0.6 * 0) / 1.4, 1e-6);
  EXPECT_TRUE(ajar::WeightedBoxFusion(c, 0.45, {false}).empty());
  EXPECT_TRUE(ajar::WeightedBoxFusion({}, 0.45, {true}).empty());
}

TEST(Tiling, BoxFusionAndNmsBothFindTheBlockAndFusionLeavesNoMoreBoxes) {
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.3;
  o.tiles_per_side = 3;
  std::mt19937 rng(29);
  std::uniform_int_distribution<int> pos(40, 216);
  for (int t = 0; t < 6; ++t) {
    const int centre = pos(rng);
    const cv::Mat img = SmallHandleScene(centre);
    o.tile_merge = ajar::TileMerge::kNms;
    const auto nms = Detector(o).Detect(img).detections;
    o.tile_merge = ajar::TileMerge::kBoxFusion;
    const auto fused = Detector(o).Detect(img).detections;
    EXPECT_TRUE(HandleNear(nms, centre, centre, 12.0)) << centre;
    EXPECT_TRUE(HandleNear(fused, centre, centre, 12.0)) << centre;
    EXPECT_LE(fused.size(), nms.size()) << centre;
    for (std::size_t i = 1; i < fused.size(); ++i) EXPECT_GE(fused[i - 1].score, fused[i].score);
  }
  EXPECT_EQ(ajar::ParseTileMerge("fusion"), ajar::TileMerge::kBoxFusion);
  EXPECT_EQ(ajar::ToString(ajar::TileMerge::kNms), "nms");
  EXPECT_THROW(ajar::ParseTileMerge("wbf"), std::invalid_argument);
  o.fusion_iou = 0.0;
  EXPECT_THROW(Detector{o}, std::invalid_argument);
}

namespace {
// The definition, by brute force: every candidate is compared with every cluster.
std::vector<ajar::DetectionCandidate> LinearFusion(std::vector<ajar::DetectionCandidate> c, double thr) {
  std::stable_sort(c.begin(), c.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  struct Cl {
    ajar::DetectionCandidate f;
    double w, x1, y1, x2, y2;
  };
  std::vector<Cl> cl;
  for (const auto& a : c) {
    int best = -1;
    double bi = -1;
    for (int k = 0; k < static_cast<int>(cl.size()); ++k) {
      const auto& b = cl[k].f;
      const double iw = std::max(0.0, std::min(a.x2, b.x2) - std::max(a.x1, b.x1));
      const double ih = std::max(0.0, std::min(a.y2, b.y2) - std::max(a.y1, b.y1));
      const double in = iw * ih, u = (a.x2 - a.x1) * (a.y2 - a.y1) + (b.x2 - b.x1) * (b.y2 - b.y1) - in;
      if (in / std::max(u, 1e-9) > bi) bi = in / std::max(u, 1e-9), best = k;
    }
    if (best >= 0 && bi >= thr) {
      Cl& k = cl[best];
      k.w += a.score, k.x1 += a.score * a.x1, k.y1 += a.score * a.y1, k.x2 += a.score * a.x2, k.y2 += a.score * a.y2;
      k.f.x1 = k.x1 / k.w, k.f.y1 = k.y1 / k.w, k.f.x2 = k.x2 / k.w, k.f.y2 = k.y2 / k.w;
    } else {
      cl.push_back({a, a.score, a.score * a.x1, a.score * a.y1, a.score * a.x2, a.score * a.y2});
    }
  }
  std::vector<ajar::DetectionCandidate> out;
  for (const auto& k : cl) out.push_back(k.f);
  return out;
}
}  // namespace

TEST(BoxFusion, GridIndexGivesTheSameClustersAsTheLinearScan) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> pos(-50, 700), small(4, 40), large(100, 3000);
  std::uniform_real_distribution<float> score(0.01f, 1.0f);
  std::bernoulli_distribution big(0.05);
  for (int trial = 0; trial < 25; ++trial) {
    std::vector<ajar::DetectionCandidate> c;
    for (int i = 0; i < 600; ++i) {
      const double x = pos(rng), y = pos(rng);
      const double w = big(rng) ? large(rng) : small(rng), h = big(rng) ? large(rng) : small(rng);
      c.push_back({i, 0, score(rng), x, y, x + w, y + h});
      if (i % 7 == 0) c.push_back({i, 0, score(rng), x + 1, y - 1, x + w + 1, y + h});  // near-duplicates
    }
    const double thr = trial % 2 ? 0.45 : 0.3;
    const auto ours = ajar::WeightedBoxFusion(c, thr, {true});
    auto ref = LinearFusion(c, thr);
    std::stable_sort(ref.begin(), ref.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
    ASSERT_EQ(ours.size(), ref.size()) << "trial " << trial;
    for (std::size_t k = 0; k < ref.size(); ++k) {
      ASSERT_EQ(ours[k].anchor, ref[k].anchor) << "trial " << trial << " cluster " << k;
      ASSERT_NEAR(ours[k].x1, ref[k].x1, 1e-9);
      ASSERT_NEAR(ours[k].y2, ref[k].y2, 1e-9);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Second-stage re-scorer (DetectorOptions::rescorer_path). tiny_rescorer.onnx
// (tests/detect/make_tiny_rescorer.py) outputs the mean red value / 255 of its 16 px RGB crop.

namespace {
const fs::path kRescorer = fs::path(AJAR_SOURCE_DIR) / "tests" / "detect" / "data" / "tiny_rescorer.onnx";

// The mean red / 255 of the re-scorer crop, from the crop itself (what the tiny model computes).
double MeanRed(const cv::Mat& bgr, const ajar::Box2d& box) {
  const cv::Mat c = ajar::RescorerCrop(bgr, box, ajar::RescorerCropSpec{16, 2.0, 8.0});
  return cv::mean(c)[2] / 255.0;
}
}  // namespace

TEST(Rescorer, CropIsTheContextSquareAroundTheBoxResampled) {
  // G = x, R = y: the crop's pixel (u, v) must sample image x = x0 + u / k, y = y0 + v / k with
  // x0 = cx - side / 2, k = size / side, side = max(context * longer box side, min side).
  cv::Mat img(200, 256, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(0, static_cast<uchar>(x), static_cast<uchar>(y));
  const ajar::RescorerCropSpec spec{16, 2.0, 8.0};
  const ajar::Box2d box{100, 50, 20, 10};  // centre (110, 55), side 40, k = 0.4
  const cv::Mat c = ajar::RescorerCrop(img, box, spec);
  ASSERT_EQ(c.rows, 16);
  ASSERT_EQ(c.cols, 16);
  ASSERT_EQ(c.type(), CV_8UC3);
  for (int v = 0; v < 16; ++v)
    for (int u = 0; u < 16; ++u) {
      EXPECT_NEAR(c.at<cv::Vec3b>(v, u)[1], 90 + u * 2.5, 1.0) << u << "," << v;
      EXPECT_NEAR(c.at<cv::Vec3b>(v, u)[2], 35 + v * 2.5, 1.0) << u << "," << v;
    }
  // A tiny box gets the minimum side (8 px: k = 2); beyond the image the crop is grey 114.
  const cv::Mat t = ajar::RescorerCrop(img, ajar::Box2d{254, 100, 2, 2}, spec);  // centre 255, x0 = 251
  EXPECT_NEAR(t.at<cv::Vec3b>(0, 0)[1], 251, 1.0);
  EXPECT_NEAR(t.at<cv::Vec3b>(0, 5)[1], 253.5, 1.0);
  EXPECT_EQ(t.at<cv::Vec3b>(8, 15), cv::Vec3b(114, 114, 114)) << "x = 258.5 lies past the last column (255)";
  // The box is clipped to the image before the square is taken.
  const cv::Mat a = ajar::RescorerCrop(img, ajar::Box2d{-40, 50, 60, 10}, spec);  // clipped to x 0..20
  EXPECT_NEAR(a.at<cv::Vec3b>(8, 8)[1], -10 + 8 * 2.5, 1.0);  // side 40 around centre 10: x0 = -10
  EXPECT_THROW(ajar::RescorerCrop(cv::Mat(), box, spec), std::invalid_argument);
}

TEST(Rescorer, CombineIsTheWeightedGeometricMean) {
  EXPECT_DOUBLE_EQ(ajar::CombineRescore(0.4, 0.9, 0.0), 0.4);
  EXPECT_DOUBLE_EQ(ajar::CombineRescore(0.4, 0.9, 1.0), 0.9);
  EXPECT_NEAR(ajar::CombineRescore(0.4, 0.9, 0.5), 0.6, 1e-12);
  EXPECT_NEAR(ajar::CombineRescore(0.5, 0.25, 0.25), std::pow(0.5, 0.75) * std::pow(0.25, 0.25), 1e-12);
  EXPECT_GT(ajar::CombineRescore(0.5, 0.0, 0.5), 0.0) << "clamped, not zero";
}

TEST(Rescorer, HandleScoresChangeAsTheClassifierSaysAndOthersStay) {
  const cv::Mat img = Scene();
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.05;
  const DetectionResult base = Detector(o).Detect(img);
  int base_handles = 0;
  for (const auto& d : base.detections) base_handles += d.class_name == "handle";
  ASSERT_GT(base_handles, 1) << "the scene should give several handle boxes";
  EXPECT_EQ(base.rescored, 0);

  for (double alpha : {-1.0, 0.0, 0.3, 1.0}) {  // -1 = the sidecar's 0.5
    o.rescorer_path = kRescorer;
    o.rescorer_alpha = alpha;
    const DetectionResult r = Detector(o).Detect(img);
    const double a = alpha < 0 ? 0.5 : alpha;
    EXPECT_EQ(r.rescored, base_handles);
    // every base box is found again with its predicted score (or dropped below the threshold)
    int found = 0;
    for (const auto& b : base.detections) {
      double want = b.score;
      if (b.class_name == "handle") want = ajar::CombineRescore(b.score, MeanRed(img, b.box), a);
      const auto it = std::find_if(r.detections.begin(), r.detections.end(), [&](const ajar::Detection& d) {
        return d.class_name == b.class_name && d.box.x == b.box.x && d.box.y == b.box.y && d.box.w == b.box.w;
      });
      if (want <= o.score_threshold) {
        EXPECT_EQ(it, r.detections.end()) << "alpha " << a << ": a box re-scored to " << want << " must go";
        continue;
      }
      ASSERT_NE(it, r.detections.end()) << "alpha " << a << ": " << b.class_name << " box lost";
      EXPECT_NEAR(it->score, want, 1e-5) << "alpha " << a << " " << b.class_name;
      ++found;
    }
    EXPECT_EQ(found, static_cast<int>(r.detections.size())) << "no new boxes";
    for (std::size_t i = 1; i < r.detections.size(); ++i) EXPECT_GE(r.detections[i - 1].score, r.detections[i].score);
    if (a == 0.0) {
      EXPECT_EQ(r.detections.size(), base.detections.size());
    }
  }
  // the red door block: a crop of pure red would score ~220/255, the grey background 128/255,
  // the green handle 40/255 — the combination follows the classifier, whatever the detector said
  o.rescorer_alpha = 1.0;
  for (const auto& d : Detector(o).Detect(img).detections)
    if (d.class_name == "handle") {
      EXPECT_LT(d.score, 128.0 / 255.0 + 0.02);
    }
}

TEST(Rescorer, FlipAverageMeansTheCropAndItsMirror) {
  // tiny_rescorer_ramp.onnx: p(crop) = mean R * x / 15, whose mean with the mirrored crop is mean R / 2;
  // without the mirror (flip_average false) p would weigh the right side of the crop only.
  const cv::Mat img = Scene();
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.05;
  const DetectionResult base = Detector(o).Detect(img);
  o.rescorer_path = fs::path(AJAR_SOURCE_DIR) / "tests" / "detect" / "data" / "tiny_rescorer_ramp.onnx";
  o.rescorer_alpha = 1.0;
  const DetectionResult r = Detector(o).Detect(img);
  int checked = 0;
  for (const auto& b : base.detections) {
    if (b.class_name != "handle") continue;
    const double want = 0.5 * MeanRed(img, b.box);
    const auto it = std::find_if(r.detections.begin(), r.detections.end(), [&](const ajar::Detection& d) {
      return d.class_name == "handle" && d.box.x == b.box.x && d.box.y == b.box.y && d.box.w == b.box.w;
    });
    if (want <= o.score_threshold) continue;
    ASSERT_NE(it, r.detections.end());
    EXPECT_NEAR(it->score, want, 1e-5);
    ++checked;
  }
  EXPECT_GT(checked, 1);
}

TEST(Rescorer, MissingOrCorruptRescorerAndSidecarAreClearErrors) {
  const fs::path dir = ajar::test::TempDir("detect_rescorer_bad");
  const std::string good_side = R"({"crop_size": 16, "context": 2.0, "min_side_px": 8, "alpha": 0.5})";
  // On both engines (the re-scorer runs on the detector's): the same files, the same messages.
  std::vector<ajar::InferenceEngine> engines = {ajar::InferenceEngine::kOpenCv};
  if (ajar::ProbeOnnxRuntime().available) engines.push_back(ajar::InferenceEngine::kOnnxRuntime);
  auto expect_error = [&engines](const fs::path& rescorer, const std::string& file, const std::string& what) {
    for (const auto engine : engines) {
      DetectorOptions o = Options("tiny_ajar.onnx");
      o.rescorer_path = rescorer;
      o.engine = engine;
      try {
        Detector d(o);
        ADD_FAILURE() << rescorer << ": expected an error (engine " << ajar::ToString(engine) << ")";
      } catch (const std::runtime_error& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(file), std::string::npos) << msg;
        EXPECT_NE(msg.find(what), std::string::npos) << msg;
      }
    }
  };
  expect_error(dir / "nope.onnx", (dir / "nope.onnx").string(), "not found");
  ajar::test::WriteFile(dir / "garbage.json", good_side);
  expect_error(ajar::test::WriteFile(dir / "garbage.onnx", std::string(3000, '\x7f') + "not a protobuf"),
               (dir / "garbage.onnx").string(), "cannot load ONNX re-scorer");
  fs::copy_file(kRescorer, dir / "noside.onnx", fs::copy_options::overwrite_existing);
  expect_error(dir / "noside.onnx", (dir / "noside.json").string(), "sidecar not found");
  fs::copy_file(kRescorer, dir / "badalpha.onnx", fs::copy_options::overwrite_existing);
  ajar::test::WriteFile(dir / "badalpha.json", R"({"crop_size": 16, "context": 2.0, "min_side_px": 8, "alpha": 1.5})");
  expect_error(dir / "badalpha.onnx", (dir / "badalpha.json").string(), "'alpha'");
  fs::copy_file(kRescorer, dir / "badjson.onnx", fs::copy_options::overwrite_existing);
  ajar::test::WriteFile(dir / "badjson.json", "{crop_size: ");
  expect_error(dir / "badjson.onnx", (dir / "badjson.json").string(), "not valid JSON");
  fs::copy_file(kRescorer, dir / "badflip.onnx", fs::copy_options::overwrite_existing);
  ajar::test::WriteFile(dir / "badflip.json",
                        R"({"crop_size": 16, "context": 2.0, "min_side_px": 8, "alpha": 0.5, "flip_average": 1})");
  expect_error(dir / "badflip.onnx", (dir / "badflip.json").string(), "'flip_average'");
  // a crop size the model does not take (its pooling is fixed at 16)
  fs::copy_file(kRescorer, dir / "size.onnx", fs::copy_options::overwrite_existing);
  ajar::test::WriteFile(dir / "size.json", R"({"crop_size": 32, "context": 2.0, "min_side_px": 8, "alpha": 0.5})");
  expect_error(dir / "size.onnx", (dir / "size.onnx").string(), "32 px crop");
  // the detector itself as a "re-scorer": wrong input and output
  fs::copy_file(kData / "tiny_ajar.onnx", dir / "det.onnx", fs::copy_options::overwrite_existing);
  ajar::test::WriteFile(dir / "det.json", good_side);
  expect_error(dir / "det.onnx", (dir / "det.onnx").string(), "re-scorer");

  DetectorOptions o = Options("tiny_ajar.onnx");
  o.rescorer_path = kRescorer;
  o.rescorer_alpha = 1.5;
  EXPECT_THROW(Detector{o}, std::invalid_argument);
  o.rescorer_alpha = -1.0;
  o.rescorer_class = "knocker";
  EXPECT_THROW(Detector{o}, std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Front crops (DetectorOptions::front_crops)

TEST(FrontCrops, RegionsHoldTheirFrontsStayInTheImageAndWithinTheBound) {
  std::mt19937 rng(3101);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const int W = 200 + static_cast<int>(800 * u(rng)), H = 200 + static_cast<int>(800 * u(rng));
    std::vector<ajar::Detection> fronts;
    const int n = 1 + static_cast<int>(8 * u(rng));
    for (int i = 0; i < n; ++i) {
      const double w = (0.03 + 0.3 * u(rng)) * W, h = (0.03 + 0.3 * u(rng)) * H;
      fronts.push_back({"cabinet_door", u(rng), ajar::Box2d{u(rng) * (W - w), u(rng) * (H - h), w, h}});
    }
    const int max_regions = 1 + static_cast<int>(4 * u(rng));
    const double margin = 0.15, max_fraction = 0.3 + 0.6 * u(rng);
    const auto regions = ajar::FrontCropRegions(fronts, W, H, 512, 512, max_regions, margin, max_fraction, 1.0);
    ASSERT_LE(static_cast<int>(regions.size()), max_regions);
    ASSERT_FALSE(regions.empty());
    for (const cv::Rect& r : regions) {
      EXPECT_GE(r.x, 0);
      EXPECT_GE(r.y, 0);
      EXPECT_LE(r.x + r.width, W);
      EXPECT_LE(r.y + r.height, H);
      // Within the bound (+1 px of rounding to whole pixels), or one front too large on its own.
      const bool in_bound = r.width <= max_fraction * W + 2 && r.height <= max_fraction * H + 2;
      bool single_large = false;
      for (const auto& f : fronts) single_large |= f.box.w * (1 + 2 * margin) > max_fraction * W || f.box.h * (1 + 2 * margin) > max_fraction * H;
      EXPECT_TRUE(in_bound || single_large) << r;
    }
    // The highest-scoring front always lies in a region (it opens the first).
    const auto best = *std::max_element(fronts.begin(), fronts.end(), [](const auto& a, const auto& b) { return a.score < b.score; });
    bool held = false;
    for (const cv::Rect& r : regions)
      held |= r.x <= best.box.x + 1e-9 && r.y <= best.box.y + 1e-9 && r.x + r.width >= best.box.x + best.box.w - 1e-9 &&
              r.y + r.height >= best.box.y + best.box.h - 1e-9;
    EXPECT_TRUE(held);
  }
  // A front as large as the image gains nothing: no region.
  const std::vector<ajar::Detection> whole{{"door", 0.9, ajar::Box2d{0, 0, 640, 480}}};
  EXPECT_TRUE(ajar::FrontCropRegions(whole, 640, 480, 512, 512, 4, 0.15, 1.0, 1.25).empty());
}

namespace {
// A 256x256 grey image with a 48x48 blue "cabinet door" and a 16x16 green "handle" inside it
// (centre x + 36, y + 24): the handle is 4 px at the tiny model's 64-px input, too small for its
// 8-px cells; the tiny model boxes the cabinet loosely (~110 px), and that region magnifies the
// handle ~2.3x.
cv::Mat HandleOnCabinetScene(int x, int y) {
  cv::Mat img(256, 256, CV_8UC3, cv::Scalar::all(128));
  cv::rectangle(img, cv::Rect(x, y, 48, 48), cv::Scalar(220, 40, 40), cv::FILLED);
  cv::rectangle(img, cv::Rect(x + 28, y + 16, 16, 16), cv::Scalar(0, 255, 0), cv::FILLED);
  return img;
}
}  // namespace

TEST(FrontCrops, AHandleOnACabinetTheFullPassMissesIsFoundInItsRegion) {
  std::mt19937 rng(3102);
  std::uniform_int_distribution<int> pos(10, 180);
  DetectorOptions o = Options("tiny_ajar.onnx");
  o.score_threshold = 0.3;
  o.front_crop_margin = 0.0;  // the tiny model's boxes are loose already
  int missed_full = 0, found = 0;
  const int trials = 10;
  for (int t = 0; t < trials; ++t) {
    const int x = pos(rng), y = pos(rng);
    const cv::Mat img = HandleOnCabinetScene(x, y);
    o.front_crops = 0;
    const DetectionResult full = Detector(o).Detect(img);
    missed_full += !HandleNear(full.detections, x + 36, y + 24, 10.0);
    o.front_crops = 2;
    const DetectionResult crops = Detector(o).Detect(img);
    EXPECT_GE(crops.passes, 2);
    found += HandleNear(crops.detections, x + 36, y + 24, 10.0);
  }
  EXPECT_EQ(missed_full, trials) << "the full pass alone should not see a 4-px block";
  EXPECT_GE(found, trials - 2) << "the cabinet's region should find the handle at its place";
  // Fronts open regions even when the class filter keeps only handles, and do not leave with them.
  o.front_crops = 2;
  o.classes = {"handle"};
  const DetectionResult only = Detector(o).Detect(HandleOnCabinetScene(100, 100));
  EXPECT_GE(only.passes, 2);
  for (const auto& d : only.detections) EXPECT_EQ(d.class_name, "handle");
  EXPECT_TRUE(HandleNear(only.detections, 136, 124, 10.0));
  // Bad options.
  o.front_crops = 17;
  EXPECT_THROW(Detector{o}, std::invalid_argument);
  o.front_crops = 2;
  o.front_classes = {"gate"};
  EXPECT_THROW(Detector{o}, std::invalid_argument);
  o.front_classes = {"cabinet_door"};
  o.front_crop_max_fraction = 0;
  EXPECT_THROW(Detector{o}, std::invalid_argument);
}
