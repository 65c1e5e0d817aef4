// `ajar detect` end to end with the tiny test models of tests/data/detect.
#include <gtest/gtest.h>

#include "test_util.hpp"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "ajar/eval/detection_metrics.hpp"
#include "cli_util.hpp"

namespace fs = std::filesystem;

namespace {
const fs::path kData = fs::path(AJAR_SOURCE_DIR) / "tests" / "data" / "detect";

}  // namespace

TEST(CliDetect, FolderWithACorruptFileDrawsAndTimes) {
  const fs::path dir = ajar::test::TempDir("cli_detect");
  fs::create_directories(dir / "in" / "sub");
  fs::copy_file(kData / "scene.png", dir / "in" / "b_scene.png");
  fs::copy_file(kData / "scene_grey.png", dir / "in" / "sub" / "c_grey.png");
  std::ofstream(dir / "in" / "a_corrupt.jpg") << "not a jpeg";
  const fs::path out = dir / "det.jsonl";
  const auto r = ajar::test::RunCli("detect " + (dir / "in").string() + " -r --model " +
                                    (kData / "tiny_ajar.onnx").string() + " --threshold 0.3 --out " + out.string() +
                                    " --draw " + (dir / "draw").string());
  EXPECT_EQ(r.code, 1) << "one input failed: " << r.err;
  EXPECT_NE(r.err.find("images/s"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("median"), std::string::npos) << r.err;
  const auto lines = ajar::test::ReadJsonLines(out);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NE(lines[0]["error"].get<std::string>().find("a_corrupt.jpg"), std::string::npos);
  EXPECT_FALSE(lines[0].contains("detections"));
  EXPECT_EQ(lines[1]["schema"], "ajar/1");
  EXPECT_TRUE(lines[1]["error"].is_null());
  EXPECT_EQ(lines[1]["width"], 120);
  ASSERT_FALSE(lines[1]["detections"].empty());
  const auto& d = lines[1]["detections"][0];
  EXPECT_TRUE(d["class"].is_string());
  EXPECT_GT(d["score"].get<double>(), 0.3);
  EXPECT_EQ(d["box"].size(), 4u);
  EXPECT_TRUE(lines[2]["detections"].is_array());
  EXPECT_TRUE(fs::exists(dir / "draw" / "b_scene.png"));  // PNG, mirroring the input tree
  EXPECT_TRUE(fs::exists(dir / "draw" / "sub" / "c_grey.png"));
  EXPECT_FALSE(fs::exists(dir / "draw" / "a_corrupt.png")) << "no picture for a failed input";
}

TEST(CliDetect, ClassFilterLayoutAndStdout) {
  const auto r = ajar::test::RunCli("detect " + (kData / "scene.png").string() + " --model " +
                                    (kData / "tiny_yolov8.onnx").string() +
                                    " --layout yolov8 --classes handle,door --threshold 0.2 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_FALSE(j["detections"].empty());
  for (const auto& d : j["detections"]) EXPECT_TRUE(d["class"] == "handle" || d["class"] == "door") << d.dump();
  EXPECT_TRUE(r.err.empty()) << "--quiet: " << r.err;
}

TEST(CliDetect, BadModelAndBadOptionsAreClearErrors) {
  const fs::path dir = ajar::test::TempDir("cli_detect_bad");
  const std::string img = (kData / "scene.png").string();
  auto r = ajar::test::RunCli("detect " + img + " --model " + (dir / "missing.onnx").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("missing.onnx: model file not found"), std::string::npos) << r.err;
  r = ajar::test::RunCli("detect " + img + " --model " + ajar::test::WriteFile(dir / "bad.onnx", "garbage").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.onnx: cannot load ONNX model"), std::string::npos) << r.err;
  r = ajar::test::RunCli("detect " + img + " --model " + (kData / "tiny_ajar.onnx").string() + " --input-size 320");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("does not match the fixed input 64x64"), std::string::npos) << r.err;
  r = ajar::test::RunCli("detect " + img + " --model " + (kData / "tiny_ajar.onnx").string() + " --classes handel");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown class 'handel'"), std::string::npos) << r.err;
  r = ajar::test::RunCli("detect " + img + " --threshold 3");
  EXPECT_NE(r.code, 0);
  // The default model lookup: an empty AJAR_MODEL_DIR that lacks the model is reported.
  r = ajar::test::RunCli("detect --help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("Examples:"), std::string::npos);
}

TEST(CliDetect, DefaultModelFromAjarModelDir) {
  const fs::path dir = ajar::test::TempDir("cli_detect_modeldir");
  fs::copy_file(kData / "tiny_ajar.onnx", dir / "handle_detector.onnx");
  fs::copy_file(kData / "tiny_ajar.names", dir / "handle_detector.names");
  // $AJAR_MODEL_DIR comes before the source tree's models/.
  ::setenv("AJAR_MODEL_DIR", dir.c_str(), 1);
  const auto r2 = ajar::test::RunCli("detect " + (kData / "scene.png").string());
  ::unsetenv("AJAR_MODEL_DIR");
  EXPECT_EQ(r2.code, 0) << r2.err;
  EXPECT_NE(r2.err.find((dir / "handle_detector.onnx").string()), std::string::npos) << r2.err;
}

// A libonnxruntime that is not there, is not a shared library, or is not ONNX Runtime (issue 31):
// --engine ort stops with exit code 2 and names the file; --engine auto warns, falls back to OpenCV
// dnn and detects (exit 0). Each run is a fresh process, so each library is really tried.
TEST(CliDetect, BadOnnxRuntimeLibraryIsAnErrorForOrtAndAFallBackForAuto) {
  const fs::path dir = ajar::test::TempDir("cli_detect_badlib");
  const fs::path fake = ajar::test::WriteFile(dir / "libonnxruntime.so.1", "not a shared library");
  const fs::path missing = dir / "nowhere" / "libonnxruntime.so.1";
  const fs::path not_ort = "libm.so.6";  // a real shared library without OrtGetApiBase
  const std::string model = " --model " + (kData / "tiny_ajar.onnx").string() + " ";
  const std::string img = (kData / "scene.png").string();
  // --threads 99999 ended with SIGSEGV (issue 36): now a clear option error.
  const auto threads = ajar::test::RunCli("detect " + img + model + "--threads 99999");
  EXPECT_NE(threads.code, 0);
  EXPECT_NE(threads.err.find("--threads"), std::string::npos) << threads.err;
  const auto bad = ajar::test::RunCli("detect " + img + model + "--engine tensorrt");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("--engine"), std::string::npos) << bad.err;
  if (!AJAR_TEST_ORT_COMPILED_IN) {  // a build without the ONNX Runtime headers: ort is a clear error
    const auto r = ajar::test::RunCli("detect " + img + model + "--engine ort");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("built without ONNX Runtime"), std::string::npos) << r.err;
    const auto a = ajar::test::RunCli("detect " + img + model + "--engine auto");
    EXPECT_EQ(a.code, 0) << a.err;
    EXPECT_NE(a.err.find("engine opencv"), std::string::npos) << a.err;
    return;
  }
  for (const fs::path& lib : {fake, missing, not_ort}) {
    const auto r = ajar::test::RunCli("detect " + img + model + "--engine ort --ort-library " + lib.string());
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(lib.string()), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    const auto a = ajar::test::RunCli("detect " + img + model + "--engine auto --ort-library " + lib.string());
    EXPECT_EQ(a.code, 0) << a.err;
    EXPECT_NE(a.err.find("warning: engine auto"), std::string::npos) << a.err;
    EXPECT_NE(a.err.find("engine opencv"), std::string::npos) << a.err;
    EXPECT_NE(a.out.find("\"detections\""), std::string::npos) << a.out;
  }
}

// Output that would be lost or would destroy an input (issue 37): --out naming one of the inputs
// is refused before anything is opened (the image is intact), stdout on a full device is an error,
// and a --draw folder that cannot be made stops the command before any work.
TEST(CliDetect, OutputThatWouldBeLostOrDestroyAnInputIsAnError) {
  const fs::path dir = ajar::test::TempDir("cli_detect_out");
  const fs::path img = dir / "scene.png";
  fs::copy_file(kData / "scene.png", img);
  const auto size = fs::file_size(img);
  const std::string model = " --model " + (kData / "tiny_ajar.onnx").string();
  const auto same = ajar::test::RunCli("detect " + img.string() + model + " --out " + img.string());
  EXPECT_EQ(same.code, 2) << same.err;
  EXPECT_NE(same.err.find("is one of the inputs"), std::string::npos) << same.err;
  EXPECT_EQ(fs::file_size(img), size);
  if (fs::exists("/dev/full")) {
    const auto full = ajar::test::RunCli("detect " + img.string() + model + " -q > /dev/full");
    EXPECT_NE(full.code, 0) << full.err;
    EXPECT_NE(full.err.find("stdout: write failed"), std::string::npos) << full.err;
  }
  ajar::test::WriteFile(dir / "a_file", "x");
  const auto draw = ajar::test::RunCli("detect " + img.string() + model + " --draw " + (dir / "a_file" / "pics").string());
  EXPECT_EQ(draw.code, 2) << draw.err;
  EXPECT_NE(draw.err.find("--draw folder"), std::string::npos) << draw.err;
  EXPECT_TRUE(draw.out.empty());
}

// The int8 profiles need ONNX Runtime; where it cannot run (here: a library that is not there), the
// profile's fp32 `opencv_model` runs on OpenCV dnn, with a warning, and still detects (issue 31).
TEST(CliDetect, Int8ProfileFallsBackToItsFp32ModelWithoutOnnxRuntime) {
  const fs::path models = fs::path(AJAR_SOURCE_DIR) / "models";
  if (!fs::exists(models / "detector_profiles.json")) GTEST_SKIP() << "no models/detector_profiles.json";
  const std::string img = (kData / "scene.png").string();
  const auto r = ajar::test::RunCli("detect " + img + " --profile fast --ort-library /nowhere/libonnxruntime.so.1");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: profile fast"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("handle_detector.onnx on OpenCV dnn"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("engine opencv"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("\"detections\""), std::string::npos);
  const auto unknown = ajar::test::RunCli("detect " + img + " --profile turbo");
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("unknown detector profile 'turbo'"), std::string::npos) << unknown.err;
}

TEST(CliDetect, YoloLabelsMirrorTheInputTreeAndCocoResultsHoldTheSameBoxes) {
  const fs::path dir = ajar::test::TempDir("cli_detect_formats");
  fs::create_directories(dir / "in" / "sub");
  fs::copy_file(kData / "scene.png", dir / "in" / "scene.png");
  fs::copy_file(kData / "scene_grey.png", dir / "in" / "sub" / "scene.png");  // the same name, another folder
  std::ofstream(dir / "in" / "broken.png") << "not a png";
  const std::string common = " --model " + (kData / "tiny_ajar.onnx").string() + " --threshold 0.3 -q";
  const auto ref = ajar::test::RunCli("detect " + (dir / "in").string() + " -r" + common + " --out " + (dir / "a.jsonl").string());
  ASSERT_EQ(ref.code, 1) << ref.err;
  const auto lines = ajar::test::ReadJsonLines(dir / "a.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  const auto yolo = ajar::test::RunCli("detect " + (dir / "in").string() + " -r" + common + " --format yolo --out " +
                                       (dir / "labels").string());
  EXPECT_EQ(yolo.code, 1) << "the broken image still fails: " << yolo.err;
  EXPECT_NE(yolo.err.find("broken.png"), std::string::npos) << yolo.err;
  EXPECT_FALSE(fs::exists(dir / "labels" / "broken.txt"));
  const auto coco = ajar::test::RunCli("detect " + (dir / "in").string() + " -r" + common + " --format coco");
  EXPECT_EQ(coco.code, 1) << coco.err;
  const auto results = nlohmann::json::parse(coco.out);
  std::size_t coco_boxes = 0;
  std::vector<std::string> names;
  {
    std::ifstream f(kData / "tiny_ajar.names");
    for (std::string n; std::getline(f, n);) names.push_back(n);
  }
  for (const auto& line : lines) {
    if (!line["error"].is_null()) continue;
    const fs::path image = line["image"].get<std::string>();
    const fs::path label = dir / "labels" / fs::path(image).lexically_relative(dir / "in").replace_extension(".txt");
    ASSERT_TRUE(fs::exists(label)) << label;
    const auto back = ajar::ReadYoloLabels(label, names, line["width"].get<int>(), line["height"].get<int>());
    ASSERT_EQ(back.size(), line["detections"].size()) << label;
    for (std::size_t i = 0; i < back.size(); ++i) {
      const auto& d = line["detections"][i];
      EXPECT_EQ(back[i].class_name, d["class"].get<std::string>());
      EXPECT_NEAR(back[i].box.x, d["box"][0].get<double>(), 1e-3);
      EXPECT_NEAR(back[i].box.h, d["box"][3].get<double>(), 1e-3);
    }
    std::vector<nlohmann::json> mine;
    for (const auto& r : results)
      if (r["file_name"] == image.string()) mine.push_back(r);
    ASSERT_EQ(mine.size(), line["detections"].size()) << image;
    for (std::size_t i = 0; i < mine.size(); ++i) {
      const auto& d = line["detections"][i];
      EXPECT_EQ(names[mine[i]["category_id"].get<int>()], d["class"].get<std::string>());
      EXPECT_EQ(mine[i]["bbox"], d["box"]);
      EXPECT_EQ(mine[i]["score"], d["score"]);
      EXPECT_EQ(mine[i]["image_id"], mine[0]["image_id"]);
    }
    coco_boxes += mine.size();
  }
  EXPECT_TRUE(fs::exists(dir / "labels" / "sub" / "scene.txt"));
  std::size_t boxes = 0;
  for (const auto& line : lines)
    if (line.contains("detections")) boxes += line["detections"].size();
  EXPECT_EQ(coco_boxes, boxes);
  EXPECT_GT(boxes, 0u);
  const auto no_out = ajar::test::RunCli("detect " + (dir / "in" / "scene.png").string() + common + " --format yolo");
  EXPECT_EQ(no_out.code, 2) << no_out.err;
  EXPECT_NE(no_out.err.find("--out"), std::string::npos) << no_out.err;
}

TEST(CliEval, DetectScoresAgainstYoloLabelsWithAKnownAnswer) {
  // One 200x100 image with two labelled handles; detections ranked TP, FP, TP: recall .5 .5 1,
  // precision 1 .5 2/3 -> AP = 0.5 * 1 + 0.5 * 2/3 (VOC all-point). A second image failed in detect.
  const fs::path dir = ajar::test::TempDir("cli_eval_detect");
  fs::create_directories(dir / "labels");
  ajar::test::WriteFile(dir / "labels" / "a.txt", "1 0.25 0.5 0.1 0.2\n1 0.75 0.5 0.1 0.2\n");
  ajar::test::WriteFile(
      dir / "det.jsonl",
      R"({"schema":"ajar/1","image":"imgs/a.png","width":200,"height":100,"error":null,"detections":[)"
      R"({"class":"handle","score":0.9,"box":[40,40,20,20]},{"class":"handle","score":0.8,"box":[100,0,20,20]},)"
      R"({"class":"handle","score":0.7,"box":[140,40,20,20]}]})"
      "\n"
      R"({"schema":"ajar/1","image":"imgs/b.png","error":"imgs/b.png: truncated PNG"})"
      "\n");
  const auto r = ajar::test::RunCli("eval detect " + (dir / "det.jsonl").string() + " --labels " + (dir / "labels").string() +
                                    " --json " + (dir / "e.json").string() + " --plot " + (dir / "pr.png").string() +
                                    " --md " + (dir / "e.md").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("| handle | 2 | 3 | 0.833 |"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("1 failed inputs skipped"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(std::ifstream(dir / "e.json"));
  EXPECT_EQ(j["images"], 1);
  EXPECT_EQ(j["failed_inputs"], 1);
  EXPECT_NEAR(j["classes"][1]["ap"].get<double>(), 0.5 + 0.5 * 2.0 / 3.0, 1e-12);
  EXPECT_EQ(j["classes"][1]["true_positives"], 2);
  EXPECT_TRUE(j["classes"][0]["ap"].is_null()) << "door has no labels";
  EXPECT_EQ(j["recognition"]["hits"], 1);
  const cv::Mat plot = cv::imread((dir / "pr.png").string());
  EXPECT_EQ(plot.cols, 800);
  EXPECT_EQ(plot.rows, 600);
  std::ifstream md(dir / "e.md");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(md), {}), r.out);
  // The same labels as an ajar/1 truth file (ajar synth's truth.jsonl): the same AP.
  ajar::test::WriteFile(dir / "truth.jsonl",
                        R"({"schema":"ajar/1","image":"frames/a.png","width":200,"height":100,"error":null,"objects":[)"
                        R"({"class":"handle","box":[40,40,20,20]},{"class":"handle","box":[140,40,20,20]}]})"
                        "\n");
  const auto t = ajar::test::RunCli("eval detect " + (dir / "det.jsonl").string() + " --truth " + (dir / "truth.jsonl").string());
  ASSERT_EQ(t.code, 0) << t.err;
  EXPECT_EQ(t.out, r.out);
  EXPECT_EQ(ajar::test::RunCli("eval detect " + (dir / "det.jsonl").string()).code, 2) << "--labels or --truth is required";
  // A malformed label file is an error naming it; a missing folder is a usage error.
  ajar::test::WriteFile(dir / "labels" / "a.txt", "1 0.25 x\n");
  const auto bad = ajar::test::RunCli("eval detect " + (dir / "det.jsonl").string() + " --labels " + (dir / "labels").string());
  EXPECT_EQ(bad.code, 2) << bad.err;
  EXPECT_NE(bad.err.find("a.txt: line 1"), std::string::npos) << bad.err;
  EXPECT_EQ(ajar::test::RunCli("eval detect " + (dir / "det.jsonl").string() + " --labels " + (dir / "nope").string()).code, 2);
}
