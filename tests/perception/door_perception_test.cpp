// ajar::perception: DoorPerception on the bundled samples (RGB-D and stereo, real files, the
// committed models), its option and frame checks, LoadPerceptionFrame and the model resolver.
#include "ajar/perception/door_perception.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <map>
#include <set>
#include <tuple>
#include <stdexcept>
#include <string>

#include "ajar/core/image_io.hpp"
#include "ajar/core/models.hpp"
#include "ajar/features/keypoints.hpp"
#include "test_util.hpp"

namespace ajar {
namespace {

namespace fs = std::filesystem;

const fs::path kSamples = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples";

std::vector<InputItem> MixedInputs() { return CollectInputs({kSamples / "mixed" / "frames"}); }

DoorPerceptionOptions FeatureModeOptions() {
  DoorPerceptionOptions o;
  o.model_dir = fs::path(AJAR_SOURCE_DIR) / "models";
  o.mode = PerceptionMode::kFeatures;
  return o;
}

/// Restores an environment variable at scope exit.
struct EnvGuard {
  std::string name;
  std::optional<std::string> old;
  explicit EnvGuard(std::string n) : name(std::move(n)) {
    if (const char* v = std::getenv(name.c_str())) old = v;
  }
  ~EnvGuard() {
    if (old) ::setenv(name.c_str(), old->c_str(), 1);
    else ::unsetenv(name.c_str());
  }
};

TEST(DoorPerception, RgbdSampleGivesMeasuredTaskFramesThroughTheDetector) {
  const Rig rig = LoadRig(kSamples / "mixed" / "rig.yaml");
  DoorPerceptionOptions o = FeatureModeOptions();
  o.draw = true;
  DoorPerception perception(rig, o);
  ASSERT_NE(perception.detector(), nullptr);
  int frames = 0, measured = 0;
  for (const InputItem& item : MixedInputs()) {
    PerceptionFrame f = LoadPerceptionFrame(item);
    ASSERT_FALSE(f.depth_m.empty()) << item.image;
    const PerceptionResult r = perception.Process(f);
    ++frames;
    EXPECT_EQ(r.frame.image, item.image.string());
    EXPECT_EQ(*r.frame.width, rig.left.width);
    ASSERT_TRUE(r.frame.detections.has_value());
    ASSERT_TRUE(r.frame.objects.has_value());
    EXPECT_EQ(r.picture.size(), f.left_bgr.size());
    for (const ObjectResult& ob : *r.frame.objects) {
      if (ob.status != "measured") continue;
      ++measured;
      ASSERT_TRUE(ob.task_frame && ob.task_frame->covariance);
      EXPECT_TRUE(ob.task_frame->position.allFinite());
      EXPECT_GT(ob.task_frame->position.z(), 0.0);  // in front of the camera
    }
    const auto j = ToJson(r.frame);
    EXPECT_EQ(j["schema"], "ajar/1");
  }
  EXPECT_GT(frames, 0);
  EXPECT_GT(measured, 0) << "no handle of the RGB-D sample was measured";
}

TEST(DoorPerception, GivenBoxesMatchExtractFeaturesCalledDirectly) {
  const Rig rig = LoadRig(kSamples / "mixed" / "rig.yaml");
  DoorPerceptionOptions o = FeatureModeOptions();
  o.load_detector = false;
  DoorPerception perception(rig, o);
  EXPECT_EQ(perception.detector(), nullptr);
  const InputItem item = MixedInputs().front();
  PerceptionFrame f = LoadPerceptionFrame(item);
  features::HandleInput h;
  h.detection = Detection{"handle", 1.0, Box2d{300, 220, 60, 20}};
  f.handles = std::vector<features::HandleInput>{h};
  const PerceptionResult r = perception.Process(f);
  features::FeatureInputs in;
  in.rig = &rig;
  in.image_bgr = f.left_bgr;
  in.depth_m = f.depth_m;
  in.scan = f.scan;
  in.handles = *f.handles;
  const features::FrameFeatures direct =
      features::ExtractFeatures(in, features::LoadKeypointModel(fs::path(AJAR_SOURCE_DIR) / "models" / "keypoints.json"), o.features);
  ASSERT_EQ(r.frame.objects->size(), direct.objects.size());
  EXPECT_EQ(ToJson(r.frame.objects->front()).dump(), ToJson(direct.objects.front()).dump());
  ASSERT_EQ(r.frame.detections->size(), 1u);
}

TEST(DoorPerception, PosesCarryTheCameraNameOrTheGivenFrameIdAndEveryLineItsTime) {
  Rig rig = LoadRig(kSamples / "mixed" / "rig.yaml");
  rig.left.name = "head_camera_optical";  // camera_name of the calibration
  DoorPerceptionOptions o = FeatureModeOptions();
  o.frame_rate_hz = 4.0;
  o.time_offset_s = 100.0;
  DoorPerception by_name(rig, o);
  o.frame_id = "base_link_optical";
  DoorPerception given(rig, o);
  const std::vector<InputItem> items = MixedInputs();
  int poses = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    PerceptionFrame f = LoadPerceptionFrame(items[k]);
    const PerceptionResult a = by_name.Process(f);
    EXPECT_DOUBLE_EQ(a.frame.extra.at("t_s").get<double>(), 100.0 + 0.25 * static_cast<double>(k));
    f.t_s = 7.5;  // a stamp given with the frame (a bag, a video) wins
    const PerceptionResult b = given.Process(f);
    EXPECT_DOUBLE_EQ(b.frame.extra.at("t_s").get<double>(), 7.5);
    ASSERT_TRUE(a.frame.objects && b.frame.objects);
    ASSERT_EQ(a.frame.objects->size(), b.frame.objects->size());
    for (std::size_t i = 0; i < a.frame.objects->size(); ++i) {
      const auto& ta = (*a.frame.objects)[i].task_frame;
      const auto& tb = (*b.frame.objects)[i].task_frame;
      ASSERT_EQ(ta.has_value(), tb.has_value());
      if (!ta) continue;
      ++poses;
      EXPECT_EQ(ta->frame_id, "head_camera_optical");
      EXPECT_EQ(tb->frame_id, "base_link_optical");
      EXPECT_EQ(ta->position, tb->position);  // the name changes nothing else
    }
  }
  EXPECT_GT(poses, 0);
}

TEST(DoorPerception, ADetectorProfileChoosesItsModel) {
  const Rig rig = LoadRig(kSamples / "mixed" / "rig.yaml");
  DoorPerceptionOptions o = FeatureModeOptions();
  o.detector_profile = "fast";
  DoorPerception perception(rig, o);
  ASSERT_NE(perception.detector(), nullptr);
  // The profile's int8 model on ONNX Runtime, or its fp32 opencv_model where that cannot run.
  const DetectorProfiles profiles = LoadDetectorProfiles(o.model_dir);
  const DetectorProfile& fast = profiles.Get("fast");
  const std::string used = perception.detector()->options().model_path.filename().string();
  EXPECT_TRUE(used == fs::path(fast.model).filename().string() || used == fs::path(fast.opencv_model).filename().string())
      << used;
  o.detector_profile = "no_such_profile";
  EXPECT_THROW(DoorPerception(rig, o), std::invalid_argument);
}

TEST(DoorPerception, GravityOfTheFrameReplacesTheRigs) {
  const Rig rig = LoadRig(kSamples / "mixed" / "rig.yaml");
  DoorPerceptionOptions o = FeatureModeOptions();
  DoorPerception perception(rig, o);
  // The first measured handle of the sample, then the same frame with gravity tilted 10° about z.
  for (const InputItem& item : MixedInputs()) {
    PerceptionFrame f = LoadPerceptionFrame(item);
    const PerceptionResult a = perception.Process(f);
    const ObjectResult* ma = nullptr;
    for (const auto& ob : *a.frame.objects)
      if (ob.status == "measured" && ob.task_frame) ma = &ob;
    if (!ma) continue;
    const double tilt = 10.0 * M_PI / 180.0;
    f.gravity_in_camera = Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitZ()) * rig.gravity_in_camera;
    ASSERT_TRUE(ma->box.has_value());
    features::HandleInput h;
    h.detection = Detection{"handle", 1.0, *ma->box};
    f.handles = std::vector<features::HandleInput>{h};
    const PerceptionResult b = perception.Process(f);
    const ObjectResult& mb = b.frame.objects->front();
    ASSERT_TRUE(mb.task_frame.has_value());
    const Eigen::Matrix3d Ra = ma->task_frame->Isometry().linear(), Rb = mb.task_frame->Isometry().linear();
    const double angle = Eigen::AngleAxisd(Ra.transpose() * Rb).angle();
    EXPECT_GT(angle, 0.5 * tilt) << "the task frame did not follow the frame's gravity";
    f.gravity_in_camera = Eigen::Vector3d::Zero();
    EXPECT_THROW(perception.Process(f), std::invalid_argument);
    return;
  }
  GTEST_SKIP() << "no measured handle in the RGB-D sample";
}

TEST(DoorPerception, StereoSequenceTracksFromTheBlobSearch) {
  const Rig rig = LoadRig(kSamples / "sequence" / "rig.yaml");
  DoorPerceptionOptions o;
  o.mode = PerceptionMode::kStereo;
  o.tracker_start = TrackerStart::kBlob;
  o.draw = true;
  DoorPerception perception(rig, o);
  EXPECT_EQ(perception.detector(), nullptr);  // the blob search needs none
  PerceptionFrameLoad load;
  load.depth = load.scan = false;
  int n = 0;
  for (const InputItem& item : CollectInputs({kSamples / "sequence" / "frames"})) {
    const PerceptionResult r = perception.Process(LoadPerceptionFrame(item, load));
    ASSERT_EQ(r.frame.objects->size(), 1u);
    EXPECT_FALSE(r.picture.empty());
    ++n;
  }
  ASSERT_EQ(n, 24);
  const StereoSummary s = perception.stereo_summary();
  EXPECT_EQ(s.frames, n);
  EXPECT_EQ(s.measured + s.predicted + s.lost, n);
  // The handle is in view throughout; the tracker measures about half of such frames (docs/limits.md).
  EXPECT_GE(s.measured, n / 2) << "the tracker measured the sample's handle on few frames";
}

TEST(DoorPerception, BadOptionsAndFramesAreClearErrors) {
  const Rig mono = LoadRig(kSamples / "mixed" / "rig.yaml");
  Rig no_right = mono;
  no_right.right.reset();
  no_right.right_from_left.reset();
  DoorPerceptionOptions stereo;
  stereo.mode = PerceptionMode::kStereo;
  stereo.tracker_start = TrackerStart::kBlob;
  EXPECT_THROW(DoorPerception(no_right, stereo), std::invalid_argument);
  DoorPerceptionOptions box;
  box.tracker_start = TrackerStart::kBox;  // no box
  EXPECT_THROW(DoorPerception(mono, box), std::invalid_argument);
  box.tracker_box = Box2d{0, 0, -1, 4};
  EXPECT_THROW(DoorPerception(mono, box), std::invalid_argument);
  DoorPerceptionOptions rate;
  rate.frame_rate_hz = std::nan("");
  EXPECT_THROW(DoorPerception(mono, rate), std::invalid_argument);

  DoorPerceptionOptions given = FeatureModeOptions();
  given.load_detector = false;
  DoorPerception p(mono, given);
  PerceptionFrame empty;
  empty.image = "x.png";
  EXPECT_THROW(p.Process(empty), std::invalid_argument);
  PerceptionFrame no_boxes = LoadPerceptionFrame(MixedInputs().front());
  try {
    p.Process(no_boxes);
    ADD_FAILURE() << "a frame without boxes and no detector was processed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(no_boxes.image), std::string::npos) << e.what();
  }
  // A stereo frame on a rig without a right camera (auto mode takes the stereo path).
  DoorPerception q(no_right, given);
  no_boxes.right_bgr = no_boxes.left_bgr;
  EXPECT_THROW(q.Process(no_boxes), std::invalid_argument);
  // A missing model folder names what was looked for.
  DoorPerceptionOptions missing = FeatureModeOptions();
  missing.model_dir = test::TempDir("no_models");
  try {
    DoorPerception(mono, missing);
    ADD_FAILURE() << "no detector model, yet it loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("handle_detector.onnx"), std::string::npos) << e.what();
  }
}

TEST(LoadPerceptionFrame, OneUnreadableSensorIsAWarningBothAnError) {
  const auto dir = test::TempDir("perception_load");
  const InputItem src = MixedInputs().front();
  fs::copy_file(src.image, dir / "f.png");
  fs::copy_file(*src.scan, dir / "f_scan.csv");
  test::WriteFile(dir / "f_depth.png", "not a png");
  InputItem item = CollectInputs({dir / "f.png"}).front();
  ASSERT_TRUE(item.depth && item.scan);
  const PerceptionFrame f = LoadPerceptionFrame(item);
  EXPECT_TRUE(f.depth_m.empty());
  EXPECT_TRUE(f.scan.has_value());
  ASSERT_EQ(f.warnings.size(), 1u);
  EXPECT_NE(f.warnings.front().find("f_depth.png"), std::string::npos);
  PerceptionFrameLoad strict;
  strict.tolerate_one_sensor = false;
  EXPECT_THROW(LoadPerceptionFrame(item, strict), std::runtime_error);
  test::WriteFile(dir / "f_scan.csv", "angle,range\nx,y\n");
  try {
    LoadPerceptionFrame(item);
    ADD_FAILURE() << "both sensors unreadable, yet the frame loaded";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("f_depth.png"), std::string::npos) << what;
    EXPECT_NE(what.find("f_scan.csv"), std::string::npos) << what;
  }
  InputItem bad;
  bad.image = dir / "gone.png";
  bad.error = "gone.png: file not found";
  EXPECT_THROW(LoadPerceptionFrame(bad), std::runtime_error);
}

TEST(Models, SearchPathOrderAndErrors) {
  EnvGuard guard("AJAR_MODEL_DIR");
  const auto dir = test::TempDir("model_dir");
  test::WriteFile(dir / "keypoints.json", "{}");
  ::setenv("AJAR_MODEL_DIR", dir.c_str(), 1);
  const auto path = ModelSearchPath();
  ASSERT_FALSE(path.empty());
  EXPECT_EQ(path.front(), dir);
  EXPECT_EQ(*FindModel("keypoints.json"), dir / "keypoints.json");
  // Not in the environment's folder: the source tree's (a build that was not installed).
  const auto det = FindModel("handle_detector.onnx");
  ASSERT_TRUE(det.has_value());
  EXPECT_TRUE(fs::equivalent(*det, fs::path(AJAR_SOURCE_DIR) / "models" / "handle_detector.onnx"));
  // A given folder is the only one.
  EXPECT_EQ(ModelSearchPath(dir), std::vector<fs::path>{dir});
  EXPECT_FALSE(FindModel("handle_detector.onnx", dir).has_value());
  try {
    RequireModel("handle_detector.onnx", dir);
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.string()), std::string::npos) << e.what();
  }
  ::unsetenv("AJAR_MODEL_DIR");
  EXPECT_FALSE(FindModel("keypoints.json").value_or(dir) == dir / "keypoints.json");
}

TEST(Parse, PerceptionModeAndTrackerStart) {
  EXPECT_EQ(ParsePerceptionMode("stereo"), PerceptionMode::kStereo);
  EXPECT_EQ(ParseTrackerStart("blob"), TrackerStart::kBlob);
  EXPECT_THROW(ParsePerceptionMode("mono"), std::invalid_argument);
  EXPECT_THROW(ParseTrackerStart("box"), std::invalid_argument);
}

}  // namespace
}  // namespace ajar

namespace ajar {
namespace {

// Issue 34, point 1: a camera pitched 40° down reads a door as a "top surface" with the rig's level
// gravity; each frame's `<stem>_gravity.json` (here from the renderer's camera pose) fixes it.
TEST(DoorPerception, APitchedCameraMeasuresTheDoorWithItsGravityCompanion) {
  const fs::path dir = test::TempDir("pitched_gravity");
  const std::string cmd = std::string(AJAR_CLI) + " -q synth --out " + dir.string() +
                          " --frames 12 --seed 3401 --sensors depth --pitch-deg 40 --kind door";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  Rig level = LoadRig(dir / "rig.yaml");
  ASSERT_GT(std::acos(level.gravity_in_camera.normalized().y()), 0.5);  // the renderer's rig knows the pitch
  level.gravity_in_camera = Eigen::Vector3d(0, 1, 0);                   // a rig that does not
  std::map<std::string, FrameResult> truth;
  for (const FrameResult& t : ReadJsonl(dir / "truth.jsonl")) {
    ASSERT_TRUE(t.camera_from_world.has_value());
    const Eigen::Vector3d g = t.camera_from_world->linear() * Eigen::Vector3d(0, 0, -1);  // world z up
    const std::string stem = fs::path(t.image).stem().string();
    test::WriteFile(dir / "frames" / (stem + "_gravity.json"),
                    "{\"gravity_in_camera\": [" + std::to_string(9.81 * g.x()) + ", " + std::to_string(9.81 * g.y()) + ", " +
                        std::to_string(9.81 * g.z()) + "], \"source\": \"test\"}");
    truth[stem] = t;
  }
  DoorPerceptionOptions o = FeatureModeOptions();
  o.load_detector = false;
  o.features.sensor = features::SensorMode::kDepth;
  int with = 0, without = 0, targets = 0;
  for (const bool use : {true, false}) {
    DoorPerception perception(level, o);
    PerceptionFrameLoad load;
    load.gravity = use;
    for (const InputItem& item : CollectInputs({dir / "frames"})) {
      ASSERT_TRUE(item.gravity.has_value()) << item.image;
      PerceptionFrame f = LoadPerceptionFrame(item, load);
      EXPECT_EQ(f.gravity_in_camera.has_value(), use);
      std::vector<features::HandleInput> handles;
      for (const ObjectResult& t : *truth.at(item.stem).objects)
        if (t.class_name == "handle" && t.box && t.extra.value("target", false)) {
          features::HandleInput h;
          h.detection = Detection{"handle", 1.0, *t.box};
          handles.push_back(h);
        }
      if (handles.empty()) continue;
      targets += use;
      f.handles = handles;
      const PerceptionResult r = perception.Process(f);
      for (const ObjectResult& ob : *r.frame.objects) (use ? with : without) += ob.status == "measured";
    }
  }
  ASSERT_GE(targets, 8);
  EXPECT_GE(with, targets - 1) << "with each frame's gravity the doors are measured";
  EXPECT_LE(without, targets / 3) << "with the level rig gravity a 40° pitch reads the door as a top surface";
}

TEST(DoorPerception, BadGravityCompanionsAreClearErrors) {
  const fs::path dir = test::TempDir("bad_gravity");
  EXPECT_NEAR(LoadGravityJson(test::WriteFile(dir / "ok.json", "{\"gravity_in_camera\": [0, 9.81, 0]}")).y(), 1.0, 1e-12);
  for (const auto& [name, text, fragment] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"zero", "{\"gravity_in_camera\": [0, 0, 0]}", "nearly) zero"},
           {"two", "{\"gravity_in_camera\": [0, 1]}", "array of 3"},
           {"text", "{\"gravity_in_camera\": [0, \"down\", 0]}", "not a finite number"},
           {"key", "{\"gravity\": [0, 1, 0]}", "unknown key 'gravity'"},
           {"list", "[0, 1, 0]", "expected an object"},
           {"broken", "{\"gravity_in_camera\": [0, 1,", "not valid JSON"}}) {
    const fs::path p = test::WriteFile(dir / (name + ".json"), text);
    test::ExpectError([&] { LoadGravityJson(p); }, {p.string(), fragment});
  }
  test::ExpectError([&] { LoadGravityJson(dir / "none.json"); }, {"none.json"});
}

}  // namespace
}  // namespace ajar
