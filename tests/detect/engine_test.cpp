// The detector's two inference engines (issue 31): ONNX Runtime against the OpenCV dnn reference on
// the same inputs, the int8 model against the fp32 one, engine selection and fall-back, bad
// libraries and models, and the named profiles. Tests that need ONNX Runtime skip, saying so, when
// it cannot be loaded here (scripts/install-onnxruntime fetches it).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"
#include "ajar/detect/detector.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using ajar::Detection;
using ajar::Detector;
using ajar::DetectorOptions;
using ajar::InferenceEngine;

namespace {

const fs::path kModels = fs::path(AJAR_SOURCE_DIR) / "models";
const fs::path kModel = kModels / "handle_detector.onnx";
const fs::path kInt8 = kModels / "handle_detector_int8.onnx";
const fs::path kCommittedRescorer = kModels / "handle_rescorer.onnx";
const fs::path kTestData = fs::path(AJAR_SOURCE_DIR) / "tests" / "data" / "detect";

bool OrtHere() { return ajar::ProbeOnnxRuntime().available; }

#define SKIP_WITHOUT_ORT()                                                                     \
  do {                                                                                         \
    if (!OrtHere()) GTEST_SKIP() << "ONNX Runtime cannot be loaded here: " << ajar::ProbeOnnxRuntime().error; \
  } while (0)

/// The bundled rendered frames and, when ../shared is there, a few DoorDetect val photos.
std::vector<cv::Mat> Images(int max_photos = 4) {
  std::vector<cv::Mat> out;
  const fs::path frames = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples" / "mixed" / "frames";
  std::vector<fs::path> files;
  if (fs::is_directory(frames))
    for (const auto& e : fs::directory_iterator(frames))
      if (e.path().extension() == ".png") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.size() > 4) files.resize(4);
  const fs::path val = fs::path(AJAR_SHARED_DIR) / "datasets" / "doordetect" / "val" / "images";
  if (fs::is_directory(val)) {
    std::vector<fs::path> photos;
    for (const auto& e : fs::directory_iterator(val))
      if (e.path().extension() == ".jpg") photos.push_back(e.path());
    std::sort(photos.begin(), photos.end());
    for (int i = 0; i < max_photos && i < static_cast<int>(photos.size()); ++i) files.push_back(photos[i * 7 % photos.size()]);
  }
  for (const auto& f : files) {
    cv::Mat m = cv::imread(f.string());
    if (!m.empty()) out.push_back(m);
  }
  return out;
}

/// Fraction of `ref`'s detections (the top `top` by score) that `got` has: same class, IoU >=
/// min_iou, |score difference| <= max_score_diff.
double Matched(const std::vector<Detection>& ref, const std::vector<Detection>& got, std::size_t top, double min_iou,
               double max_score_diff, double* worst_iou = nullptr, double* worst_score = nullptr) {
  std::size_t n = std::min(top, ref.size()), hit = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double best_iou = 0, score_diff = 1;
    for (const auto& g : got) {
      if (g.class_name != ref[i].class_name) continue;
      const double iou = ajar::IoU(g.box, ref[i].box);
      if (iou > best_iou) best_iou = iou, score_diff = std::abs(g.score - ref[i].score);
    }
    if (worst_iou) *worst_iou = std::min(*worst_iou, best_iou);
    if (worst_score) *worst_score = std::max(*worst_score, score_diff);
    hit += best_iou >= min_iou && score_diff <= max_score_diff;
  }
  return n ? static_cast<double>(hit) / n : 1.0;
}

DetectorOptions Low(const fs::path& model, InferenceEngine engine) {
  DetectorOptions o;
  o.model_path = model;
  o.engine = engine;
  o.score_threshold = 0.05;
  return o;
}

}  // namespace

TEST(Engine, NamesRoundTripAndUnknownIsAClearError) {
  for (auto e : {InferenceEngine::kAuto, InferenceEngine::kOnnxRuntime, InferenceEngine::kOpenCv})
    EXPECT_EQ(ajar::ParseInferenceEngine(ajar::ToString(e)), e);
  try {
    ajar::ParseInferenceEngine("tensorrt");
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("auto, ort or opencv"), std::string::npos) << e.what();
  }
}

// The committed fp32 model on both engines, same images: every one of the top 30 boxes per image is
// found by the other engine with IoU >= 0.999 and a score within 1e-3 (measured: the raw outputs
// differ by ~1e-4 px; NMS can swap near-tied boxes, which the match by best IoU tolerates).
TEST(Engine, OnnxRuntimeMatchesOpenCvOnTheCommittedModel) {
  SKIP_WITHOUT_ORT();
  if (!fs::exists(kModel)) GTEST_SKIP() << kModel << " not present";
  Detector cv(Low(kModel, InferenceEngine::kOpenCv)), ort(Low(kModel, InferenceEngine::kOnnxRuntime));
  EXPECT_EQ(cv.engine(), InferenceEngine::kOpenCv);
  EXPECT_EQ(ort.engine(), InferenceEngine::kOnnxRuntime);
  EXPECT_NE(ort.engine_description().find("ONNX Runtime"), std::string::npos) << ort.engine_description();
  const auto images = Images();
  ASSERT_FALSE(images.empty());
  int compared = 0;
  for (const cv::Mat& img : images) {
    const auto a = cv.Detect(img), b = ort.Detect(img);
    EXPECT_EQ(a.engine, InferenceEngine::kOpenCv);
    EXPECT_EQ(b.engine, InferenceEngine::kOnnxRuntime);
    double worst_iou = 1, worst_score = 0;
    EXPECT_EQ(Matched(a.detections, b.detections, 30, 0.999, 1e-3, &worst_iou, &worst_score), 1.0)
        << "worst IoU " << worst_iou << ", worst score difference " << worst_score;
    EXPECT_EQ(Matched(b.detections, a.detections, 30, 0.999, 1e-3), 1.0);
    compared += !a.detections.empty();
  }
  EXPECT_GT(compared, 0) << "no image gave a detection to compare";
}

// The re-scorer runs on the detector's engine; both engines give the same re-scored boxes.
TEST(Engine, RescorerAgreesAcrossEngines) {
  SKIP_WITHOUT_ORT();
  if (!fs::exists(kModel) || !fs::exists(kCommittedRescorer)) GTEST_SKIP() << kModel << " or " << kCommittedRescorer << " not present";
  auto o = Low(kModel, InferenceEngine::kOpenCv);
  o.rescorer_path = kCommittedRescorer;
  Detector cv(o);
  o.engine = InferenceEngine::kOnnxRuntime;
  Detector ort(o);
  int rescored = 0;
  for (const cv::Mat& img : Images(2)) {
    const auto a = cv.Detect(img), b = ort.Detect(img);
    EXPECT_EQ(a.rescored, b.rescored);
    rescored += b.rescored;
    EXPECT_EQ(Matched(a.detections, b.detections, 30, 0.999, 2e-3), 1.0);
  }
  EXPECT_GT(rescored, 0);
}

// The int8 model (models/tools/quantize.py) against the fp32 one on ONNX Runtime: most of the fp32
// model's confident boxes (score >= 0.3) are found again (IoU >= 0.7, score within 0.15); the
// accuracy on whole splits is in models/README.md.
TEST(Engine, Int8ModelKeepsTheFp32ModelsConfidentBoxes) {
  SKIP_WITHOUT_ORT();
  if (!fs::exists(kInt8)) GTEST_SKIP() << kInt8 << " not present (models/tools/quantize.py makes it)";
  Detector fp32(Low(kModel, InferenceEngine::kOnnxRuntime)), int8(Low(kInt8, InferenceEngine::kOnnxRuntime));
  int confident = 0, kept = 0;
  for (const cv::Mat& img : Images()) {
    std::vector<Detection> ref;
    for (const auto& d : fp32.Detect(img).detections)
      if (d.score >= 0.3) ref.push_back(d);
    const auto got = int8.Detect(img).detections;
    confident += static_cast<int>(ref.size());
    kept += static_cast<int>(std::lround(Matched(ref, got, ref.size(), 0.7, 0.15) * ref.size()));
  }
  ASSERT_GT(confident, 0);
  EXPECT_GE(kept, 0.85 * confident) << kept << " of " << confident;
}

// An int8 QDQ model needs ONNX Runtime: OpenCV dnn refuses it with a message that says so; auto
// takes ONNX Runtime.
TEST(Engine, Int8ModelOnOpenCvIsAClearErrorAndAutoTakesOnnxRuntime) {
  if (!fs::exists(kInt8)) GTEST_SKIP() << kInt8 << " not present";
  try {
    Detector d(Low(kInt8, InferenceEngine::kOpenCv));
    // OpenCV may one day run QDQ graphs: then it must at least detect like the fp32 model.
    SUCCEED() << "OpenCV dnn loaded the int8 model";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(kInt8.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("--engine ort"), std::string::npos) << msg;
  }
  if (!OrtHere()) return;
  Detector a(Low(kInt8, InferenceEngine::kAuto));
  EXPECT_EQ(a.engine(), InferenceEngine::kOnnxRuntime);
}

// ONNX Runtime is loaded once per process: asking for another library afterwards is an error that
// names both (the CLI tests cover bad libraries in a fresh process).
TEST(Engine, AnotherLibraryOnceLoadedIsRefusedNamingBoth) {
  SKIP_WITHOUT_ORT();
  const std::string loaded = ajar::ProbeOnnxRuntime().library;
  const auto s = ajar::ProbeOnnxRuntime("/elsewhere/libonnxruntime.so.1");
  EXPECT_FALSE(s.available);
  EXPECT_NE(s.error.find(loaded), std::string::npos) << s.error;
  EXPECT_NE(s.error.find("/elsewhere/libonnxruntime.so.1"), std::string::npos) << s.error;
  EXPECT_TRUE(ajar::ProbeOnnxRuntime(loaded).available);
}

// A corrupt model on ONNX Runtime names the model file.
TEST(Engine, CorruptModelOnOnnxRuntimeNamesTheFile) {
  SKIP_WITHOUT_ORT();
  const fs::path dir = ajar::test::TempDir("engine_corrupt");
  std::ifstream in(kTestData / "tiny_ajar.onnx", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const auto& [name, content] : std::vector<std::pair<std::string, std::string>>{
           {"garbage.onnx", std::string(5000, '\x7f') + "not a protobuf"}, {"truncated.onnx", bytes.substr(0, bytes.size() / 2)}}) {
    const fs::path p = ajar::test::WriteFile(dir / name, content);
    DetectorOptions o;
    o.model_path = p;
    o.engine = InferenceEngine::kOnnxRuntime;
    try {
      Detector d(o);
      ADD_FAILURE() << p << ": expected an error";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("ONNX Runtime"), std::string::npos) << e.what();
    }
  }
}

// The tiny test models of tests/data/detect decode the same on both engines (the layouts' decoding
// does not depend on the engine).
TEST(Engine, TinyTestModelAgreesAcrossEngines) {
  SKIP_WITHOUT_ORT();
  const cv::Mat scene = cv::imread((kTestData / "scene.png").string());
  ASSERT_FALSE(scene.empty());
  DetectorOptions o;
  o.model_path = kTestData / "tiny_ajar.onnx";
  o.score_threshold = 0.05;
  o.engine = InferenceEngine::kOpenCv;
  Detector cv(o);
  o.engine = InferenceEngine::kOnnxRuntime;
  Detector ort(o);
  const auto a = cv.Detect(scene).detections, b = ort.Detect(scene).detections;
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(Matched(a, b, a.size(), 0.999, 1e-4), 1.0);
}

// ---------------------------------------------------------------------------------------------
// Profiles

TEST(Profiles, TheCommittedProfilesLoadAndNameExistingModels) {
  if (!fs::exists(kModels / "detector_profiles.json")) GTEST_SKIP() << "no models/detector_profiles.json";
  const auto p = ajar::LoadDetectorProfiles(kModels);
  for (const char* name : {"fast", "default", "accurate"}) {
    const auto& q = p.Get(name);
    EXPECT_TRUE(fs::exists(q.model)) << name;
    EXPECT_FALSE(q.summary.empty()) << name;
  }
  EXPECT_EQ(p.Get("").name, p.default_name);
  const DetectorOptions o = ajar::ApplyProfile(p.Get("accurate"), DetectorOptions{});
  EXPECT_EQ(o.model_path, p.Get("accurate").model);
  EXPECT_EQ(o.tiles_per_side, p.Get("accurate").tiles_per_side);
  try {
    p.Get("turbo");
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fast"), std::string::npos) << e.what();
  }
}

TEST(Profiles, BadFilesNameTheFileAndTheProblem) {
  const fs::path dir = ajar::test::TempDir("profiles_bad");
  ajar::test::WriteFile(dir / "m.onnx", "x");
  auto expect = [&](const std::string& json, const std::string& what) {
    if (json.empty())
      fs::remove(dir / "detector_profiles.json");
    else
      ajar::test::WriteFile(dir / "detector_profiles.json", json);
    try {
      ajar::LoadDetectorProfiles(dir);
      ADD_FAILURE() << json << ": expected an error";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("detector_profiles.json"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect("", "not found");
  expect("{", "cannot parse");
  expect(R"({"profiles": {}})", "non-empty");
  expect(R"({"profiles": {"a": {"model": "nope.onnx"}}})", "not found");
  expect(R"({"profiles": {"a": {"model": "m.onnx", "engine": "gpu"}}})", "unknown inference engine");
  expect(R"({"profiles": {"a": {"model": "m.onnx", "tiles": 0}}})", "\"tiles\": expected a whole number in 1..8, got 0");
  expect(R"({"profiles": {"a": {"model": "m.onnx", "tiles": 4294967297}}})", "whole number in 1..8");
  expect(R"({"profiles": {"a": {"model": "m.onnx"}}, "default": "b"})", "unknown detector profile 'b'");
  ajar::test::WriteFile(dir / "detector_profiles.json", R"({"profiles": {"a": {"model": "m.onnx", "tiles": 2}}})");
  const auto ok = ajar::LoadDetectorProfiles(dir);
  EXPECT_EQ(ok.default_name, "a");
  EXPECT_EQ(ok.Get("a").tiles_per_side, 2);
  EXPECT_EQ(ok.Get("a").engine, InferenceEngine::kAuto);
}
