// Detector benchmarks (issue 4 target: median <= 30 ms per image at the model's input size through
// OpenCV dnn). The committed model's cases are skipped with a message when models/ lacks it.
//   BM_Detect_Committed/T     whole Detect(): pre + inference + post (counters give each part);
//                             T = tiles_per_side (1 = one pass, 2 = full image + 2x2 tiles)
//                             (OpenCV dnn, the reference engine)
//   BM_Detect_Engines/M/E/T/S the same Detect() per engine in one process (issue 31): M = model (0 the
//                             fp32 handle_detector.onnx, 1 handle_detector_int8.onnx), E = engine (0
//                             OpenCV dnn, 1 ONNX Runtime), T = tiles_per_side, S = ONNX Runtime
//                             thread spinning (0 off, the default; 1 on). M0/E0 is the baseline.
//   BM_DnnForward_Committed   baseline: bare cv::dnn setInput + forward of the same blob
//   BM_Preprocess_640x480     ToBgr8 + LetterboxBlob at 416 (vs blobFromImage, the baseline below)
//   BM_Postprocess_3549       decode + class-aware NMS of a (1, 3549, 8) output (416 px NanoDet grid)
//   BM_Detect_TinyTestModel   the 64 px test model: fixed per-call overhead
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "ajar/detect/detector.hpp"

namespace fs = std::filesystem;

namespace {

// The committed model, or $AJAR_MODEL_DIR/handle_detector.onnx when set (as `ajar detect`).
const fs::path kModel = [] {
  const char* dir = std::getenv("AJAR_MODEL_DIR");
  return dir && *dir ? fs::path(dir) / "handle_detector.onnx" : fs::path(AJAR_SOURCE_DIR) / "models" / "handle_detector.onnx";
}();

// A real DoorDetect test image when ../shared is there, else a 640x480 noise image.
cv::Mat BenchImage() {
  const fs::path dir = fs::path(AJAR_SOURCE_DIR) / ".." / "shared" / "datasets" / "doordetect" / "test" / "images";
  std::error_code ec;
  if (fs::is_directory(dir, ec)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      cv::Mat img = cv::imread(f.string());
      if (!img.empty()) return img;
    }
  }
  cv::Mat img(480, 640, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  return img;
}

void BM_Detect_Committed(benchmark::State& state) {
  if (!fs::exists(kModel)) {
    state.SkipWithError(("model absent: " + kModel.string() + " (make model)").c_str());
    return;
  }
  ajar::DetectorOptions o;
  o.model_path = kModel;
  o.score_threshold = 0.25;
  o.tiles_per_side = static_cast<int>(state.range(0));
  o.engine = ajar::InferenceEngine::kOpenCv;
  ajar::Detector det(o);
  const cv::Mat img = BenchImage();
  double pre = 0, inf = 0, post = 0;
  for (auto _ : state) {
    const auto r = det.Detect(img);
    benchmark::DoNotOptimize(r.detections.data());
    pre += r.preprocess_ms, inf += r.inference_ms, post += r.postprocess_ms;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["pre_ms"] = pre / n;
  state.counters["inference_ms"] = inf / n;
  state.counters["post_ms"] = post / n;
  state.counters["input_px"] = det.input_width();
  state.counters["passes"] = o.tiles_per_side > 1 ? 1 + o.tiles_per_side * o.tiles_per_side : 1;
}
BENCHMARK(BM_Detect_Committed)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_Detect_Engines(benchmark::State& state) {
  const fs::path model = state.range(0) == 0 ? kModel : kModel.parent_path() / "handle_detector_int8.onnx";
  if (!fs::exists(model)) {
    state.SkipWithError(("model absent: " + model.string()).c_str());
    return;
  }
  const bool ort = state.range(1) == 1;
  if (ort && !ajar::ProbeOnnxRuntime().available) {
    state.SkipWithError(("ONNX Runtime unavailable: " + ajar::ProbeOnnxRuntime().error).c_str());
    return;
  }
  ajar::DetectorOptions o;
  o.model_path = model;
  o.score_threshold = 0.25;
  o.engine = ort ? ajar::InferenceEngine::kOnnxRuntime : ajar::InferenceEngine::kOpenCv;
  o.tiles_per_side = static_cast<int>(state.range(2));
  o.ort_spinning = state.range(3) == 1;
  ajar::Detector det(o);
  const cv::Mat img = BenchImage();
  det.Detect(img);  // warm-up
  double inf = 0;
  for (auto _ : state) {
    const auto r = det.Detect(img);
    benchmark::DoNotOptimize(r.detections.data());
    inf += r.inference_ms;
  }
  state.counters["inference_ms"] = inf / static_cast<double>(state.iterations());
  state.counters["input_px"] = det.input_width();
}
BENCHMARK(BM_Detect_Engines)
    ->ArgNames({"int8", "ort", "tiles", "spin"})
    ->Args({0, 0, 1, 0})
    ->Args({0, 1, 1, 0})
    ->Args({0, 1, 1, 1})
    ->Args({1, 1, 1, 0})
    ->Args({1, 1, 1, 1})
    ->Args({0, 0, 2, 0})
    ->Args({0, 1, 2, 0})
    ->Args({1, 1, 2, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

void BM_DnnForward_Committed(benchmark::State& state) {
  if (!fs::exists(kModel)) {
    state.SkipWithError(("model absent: " + kModel.string() + " (make model)").c_str());
    return;
  }
  ajar::DetectorOptions o;
  o.model_path = kModel;
  const int s = ajar::Detector(o).input_width();
  cv::dnn::Net net = cv::dnn::readNetFromONNX(kModel.string());
  const cv::Mat img = BenchImage();
  const cv::Mat blob = ajar::LetterboxBlob(img, ajar::ComputeLetterbox(img.cols, img.rows, s, s));
  net.setInput(blob);
  net.forward();  // warm-up
  for (auto _ : state) {
    net.setInput(blob);
    cv::Mat out = net.forward();
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["input_px"] = s;
}
BENCHMARK(BM_DnnForward_Committed)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_Preprocess_640x480(benchmark::State& state) {
  const cv::Mat img = BenchImage();
  for (auto _ : state) {
    const cv::Mat bgr = ajar::ToBgr8(img);
    cv::Mat blob = ajar::LetterboxBlob(bgr, ajar::ComputeLetterbox(bgr.cols, bgr.rows, 416, 416));
    benchmark::DoNotOptimize(blob.data);
  }
}
BENCHMARK(BM_Preprocess_640x480)->Unit(benchmark::kMicrosecond)->UseRealTime();

// Baseline: the same through LetterboxImage + cv::dnn::blobFromImage.
void BM_PreprocessBlobFromImage_640x480(benchmark::State& state) {
  const cv::Mat img = BenchImage();
  for (auto _ : state) {
    const cv::Mat bgr = ajar::ToBgr8(img);
    const auto lb = ajar::ComputeLetterbox(bgr.cols, bgr.rows, 416, 416);
    const cv::Mat canvas = ajar::LetterboxImage(bgr, lb);
    cv::Mat blob = cv::dnn::blobFromImage(canvas, 1.0 / 255.0, cv::Size(), cv::Scalar(), true, false, CV_32F);
    benchmark::DoNotOptimize(blob.data);
  }
}
BENCHMARK(BM_PreprocessBlobFromImage_640x480)->Unit(benchmark::kMicrosecond)->UseRealTime();

void BM_Postprocess_3549(benchmark::State& state) {
  // (1, 3549, 4+4): boxes scattered over 416x416, ~3 % of the class scores above 0.25 (typical
  // of a 0.25 threshold on a trained model) and most others small.
  const int n = 3549, k = 8;
  const int shape[] = {1, n, k};
  cv::Mat out(3, shape, CV_32F);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> pos(0.f, 380.f), size(8.f, 120.f), u(0.f, 1.f);
  auto* p = out.ptr<float>();
  for (int i = 0; i < n; ++i) {
    const float x = pos(rng), y = pos(rng);
    p[i * k + 0] = x, p[i * k + 1] = y, p[i * k + 2] = x + size(rng), p[i * k + 3] = y + size(rng);
    for (int c = 0; c < 4; ++c) p[i * k + 4 + c] = u(rng) < 0.03f ? 0.25f + 0.75f * u(rng) : 0.05f * u(rng);
  }
  for (auto _ : state) {
    const auto cand = ajar::DecodeOutput(out, ajar::OutputLayout::kAjar, 0.25);
    auto kept = ajar::NonMaximumSuppression(cand, 0.45, true);
    benchmark::DoNotOptimize(kept.data());
  }
}
BENCHMARK(BM_Postprocess_3549)->Unit(benchmark::kMicrosecond)->UseRealTime();

void BM_Detect_TinyTestModel(benchmark::State& state) {
  ajar::DetectorOptions o;
  o.model_path = fs::path(AJAR_SOURCE_DIR) / "tests" / "data" / "detect" / "tiny_ajar.onnx";
  ajar::Detector det(o);
  const cv::Mat img = BenchImage();
  for (auto _ : state) {
    const auto r = det.Detect(img);
    benchmark::DoNotOptimize(r.detections.data());
  }
}
BENCHMARK(BM_Detect_TinyTestModel)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
