// Tests of the synthetic-scene renderer (issue 3): the truth is checked against the rendered
// pixels (id buffer, depth image, right image, laser scan), not against itself.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <unistd.h>

#include "ajar/pcd/pcd_io.hpp"
#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/core/laser.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/synth/generator.hpp"
#include "ajar/synth/random.hpp"

namespace {

namespace fs = std::filesystem;
using ajar::synth::HandleTruth;
using ajar::synth::SceneKind;
using ajar::synth::SynthFrame;
using ajar::synth::SynthOptions;
using ajar::synth::SynthRig;
using Eigen::Vector2d;
using Eigen::Vector3d;

SynthOptions Options(SceneKind kind, int frames, std::uint64_t seed, const char* sensors) {
  SynthOptions o;
  o.frames = frames;
  o.seed = seed;
  o.scene.kind = kind;
  o.sensors = ajar::synth::ParseSensors(sensors);
  return o;
}

// The truth object of a scene handle (matched by p1).
const ajar::ObjectResult* ObjectOf(const SynthFrame& f, const HandleTruth& h) {
  const Vector3d p1 = f.camera_from_world * h.p1_world;
  for (const auto& o : *f.truth.objects)
    if (o.class_name == "handle" && o.p1 && (*o.p1 - p1).norm() < 1e-9) return &o;
  return nullptr;
}

// Pixels of a convex polygon (projected face corners) shrunk by `margin` px.
bool InsideShrunk(const std::vector<Vector2d>& poly, const Vector2d& p, double margin) {
  double sign = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vector2d a = poly[i], b = poly[(i + 1) % poly.size()];
    const Vector2d e = b - a;
    const double cross = e.x() * (p.y() - a.y()) - e.y() * (p.x() - a.x());
    const double dist = cross / e.norm();
    if (sign == 0) sign = dist >= 0 ? 1 : -1;
    if (sign * dist < margin) return false;
  }
  return true;
}

std::optional<std::vector<Vector2d>> FacePolygon(const ajar::PinholeCamera& cam, const ajar::ObjectResult& front) {
  std::vector<Vector2d> poly;
  for (const auto& c : front.extra.at("face_corners")) {
    const Vector3d p(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
    const auto uv = cam.Project(p);
    if (!uv) return std::nullopt;
    poly.push_back(*uv);
  }
  return poly;
}

const ajar::ObjectResult& TargetFront(const SynthFrame& f) {
  return (*f.truth.objects)[f.truth.door->extra.at("object").get<int>()];
}

// Rendered once, shared by the tests: mixed single frames with all sensors, noise on.
class SynthFrames : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    options_ = new SynthOptions(Options(SceneKind::kMixed, 24, 2024, "stereo,depth,laser"));
    rig_ = new SynthRig(ajar::synth::MakeSynthRig(*options_));
    frames_ = new std::vector<SynthFrame>();
    for (int i = 0; i < options_->frames; ++i) frames_->push_back(ajar::synth::RenderSynthFrame(*options_, *rig_, i));
  }
  static void TearDownTestSuite() {
    delete frames_;
    delete rig_;
    delete options_;
  }
  static SynthOptions* options_;
  static SynthRig* rig_;
  static std::vector<SynthFrame>* frames_;
};
SynthOptions* SynthFrames::options_ = nullptr;
SynthRig* SynthFrames::rig_ = nullptr;
std::vector<SynthFrame>* SynthFrames::frames_ = nullptr;

TEST(SynthOptionsTest, BadOptionsThrowNamingTheField) {
  auto expect_bad = [](SynthOptions o, const std::string& field) {
    try {
      o.Validate();
      ADD_FAILURE() << "no error for " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  SynthOptions o;
  o.frames = 0;
  expect_bad(o, "frames");
  o = SynthOptions();
  o.rig.width_px = -640;
  expect_bad(o, "width_px");
  o = SynthOptions();
  o.rig.height_px = 0;
  expect_bad(o, "height_px");
  o = SynthOptions();
  o.rig.baseline_m = 0.0;
  expect_bad(o, "baseline_m");
  o = SynthOptions();
  o.render.image_noise_sigma = -1;
  expect_bad(o, "image_noise_sigma");
  o = SynthOptions();
  o.scene.max_distance_m = 0.2;
  expect_bad(o, "max_distance_m");
  o = SynthOptions();
  o.rig.camera_height_m = 0.5;
  o.rig.laser_height_m = 0.6;
  expect_bad(o, "laser_height_m");
  EXPECT_THROW(ajar::synth::ParseSensors("mono,sonar"), std::invalid_argument);
  EXPECT_THROW(ajar::synth::ParseSensors(""), std::invalid_argument);
  EXPECT_THROW(ajar::synth::ParseSensors("mono,,depth"), std::invalid_argument);
  EXPECT_THROW(ajar::synth::ParseSceneKind("garage"), std::invalid_argument);
  const auto s = ajar::synth::ParseSensors("stereo, depth,laser");
  EXPECT_TRUE(s.stereo && s.depth && s.laser && !s.cloud);
}

TEST(SynthRngTest, FastNormalHasUnitVarianceAndSeedsAreStable) {
  ajar::synth::SynthRng a(7, 1), b(7, 1), c(8, 1);
  double sum = 0, sum_sq = 0;
  const int n = 200000;
  bool differs = false;
  for (int i = 0; i < n; ++i) {
    const float x = a.FastNormal();
    EXPECT_EQ(x, b.FastNormal());
    differs |= x != c.FastNormal();
    sum += x;
    sum_sq += x * x;
  }
  EXPECT_TRUE(differs);
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sum_sq / n, 1.0, 0.02);
}

TEST_F(SynthFrames, EveryKindAndHandleTypeOccurs) {
  std::map<std::string, int> kinds, types;
  for (const auto& f : *frames_) {
    kinds[f.truth.extra.at("kind").get<std::string>()]++;
    for (const auto& o : *f.truth.objects)
      if (o.type) types[*o.type]++;
  }
  EXPECT_GT(kinds["door"], 0);
  EXPECT_GT(kinds["cabinet"], 0);
  EXPECT_GT(kinds["drawer"], 0);
  EXPECT_GT(types["lever"] + types["knob"], 0);
  EXPECT_GT(types["bar"], 0);
}

TEST_F(SynthFrames, P1ProjectsOntoAHandlePixelAtTheHandlesDepth) {
  int checked = 0;
  for (const auto& f : *frames_) {
    const HandleTruth& h = f.scene.handles.front();
    const auto* o = ObjectOf(f, h);
    ASSERT_NE(o, nullptr) << "frame " << f.index << ": target handle missing from the truth";
    if (!o->visible || *o->visible < 0.6 || !o->p1_img || !f.scene.events.empty()) continue;
    const int u = static_cast<int>(std::lround(o->p1_img->x())), v = static_cast<int>(std::lround(o->p1_img->y()));
    if (u < 0 || v < 0 || u >= f.left.part_id.cols || v >= f.left.part_id.rows) continue;
    EXPECT_EQ(f.left.part_id.at<int>(v, u), h.part) << "frame " << f.index << " p1_img " << o->p1_img->transpose();
    // The surface seen there lies within the handle's thickness in front of p1.
    const double z = f.left.true_depth_m.at<float>(v, u);
    EXPECT_LT(o->p1->z() - z, 0.035) << "frame " << f.index;
    EXPECT_GT(o->p1->z() - z, -0.002) << "frame " << f.index;
    ++checked;
  }
  EXPECT_GE(checked, 15);
}

TEST_F(SynthFrames, DepthOfFrontPixelsEqualsTheRayPlaneDistance) {
  const auto& cam = rig_->rig.left;
  long total = 0, outliers = 0;
  double sum_err = 0;
  for (const auto& f : *frames_) {
    const auto& front = TargetFront(f);
    const Eigen::Vector4d plane = *f.truth.door->plane;
    EXPECT_GT(plane[3], 0.0) << "plane normal must point toward the camera";
    EXPECT_NEAR(plane.head<3>().norm(), 1.0, 1e-9);
    const auto poly = FacePolygon(cam, front);
    if (!poly) continue;
    const int part = f.scene.fronts.front().part;
    for (int v = 0; v < cam.height; v += 2)
      for (int u = 0; u < cam.width; u += 2) {
        if (f.left.part_id.at<int>(v, u) != part || !InsideShrunk(*poly, Vector2d(u, v), 3.0)) continue;
        const float z = f.left.depth_m.at<float>(v, u);
        if (!std::isfinite(z)) continue;  // glass or dropout
        const Vector3d ray((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
        const double z_plane = -plane[3] / plane.head<3>().dot(ray);
        const double sigma = options_->render.depth_noise_per_m * z_plane * z_plane;
        const double err = z - z_plane;
        sum_err += err;
        ++total;
        if (std::abs(err) > 4.5 * sigma + 1e-4) ++outliers;
      }
  }
  ASSERT_GT(total, 20000);
  EXPECT_LT(static_cast<double>(outliers) / total, 0.01) << outliers << " of " << total;
  EXPECT_NEAR(sum_err / total, 0.0, 5e-4);
}

TEST_F(SynthFrames, BoxEnclosesExactlyTheVisibleHandlePixels) {
  int boxes = 0;
  for (const auto& f : *frames_) {
    for (const HandleTruth& h : f.scene.handles) {
      const auto* o = ObjectOf(f, h);
      int u0 = 1 << 30, v0 = 1 << 30, u1 = -1, v1 = -1, count = 0;
      for (int v = 0; v < f.left.part_id.rows; ++v)
        for (int u = 0; u < f.left.part_id.cols; ++u)
          if (f.left.part_id.at<int>(v, u) == h.part) {
            ++count;
            u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
          }
      if (count == 0) {
        if (o) {
          EXPECT_FALSE(o->box.has_value()) << "frame " << f.index;
        }
        continue;
      }
      ASSERT_NE(o, nullptr) << "frame " << f.index << ": a handle with " << count << " visible pixels has no object";
      ASSERT_TRUE(o->box.has_value());
      EXPECT_DOUBLE_EQ(o->box->x, u0 - 0.5);
      EXPECT_DOUBLE_EQ(o->box->y, v0 - 0.5);
      EXPECT_DOUBLE_EQ(o->box->w, u1 - u0 + 1);
      EXPECT_DOUBLE_EQ(o->box->h, v1 - v0 + 1);
      EXPECT_EQ(o->extra.at("visible_px").get<int>(), count);
      ASSERT_TRUE(o->visible.has_value());
      EXPECT_GT(*o->visible, 0.0);
      EXPECT_LE(*o->visible, 1.0);
      ++boxes;
    }
  }
  EXPECT_GE(boxes, 24);
}

TEST_F(SynthFrames, TaskFramesFollowTheirDefinitions) {
  const Vector3d up = -rig_->rig.gravity_in_camera;
  for (const auto& f : *frames_) {
    const auto& door = *f.truth.door;
    if (door.hinge_direction) {
      EXPECT_LT((*door.hinge_direction - up).norm(), 1e-9);
      // The hinge point lies on the front's plane (the hinge edge of the handle-side face) or
      // on its back face (push doors).
      const double dist = door.plane->head<3>().dot(*door.hinge_point) + (*door.plane)[3];
      EXPECT_LT(std::abs(dist), 0.041) << "frame " << f.index;
    }
    for (const auto& o : *f.truth.objects) {
      if (o.class_name != "handle") continue;
      const Eigen::Isometry3d T = o.task_frame->Isometry();
      const Eigen::Matrix3d R = T.linear();
      EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-9);
      EXPECT_LT((T.translation() - *o.p1).norm(), 1e-9);
      EXPECT_LT((R.col(2) - *o.v1).norm(), 1e-9) << "z = v1 = normal out of the door";
      EXPECT_LT((R.col(1) - up).norm(), 1e-9) << "y = up";
      EXPECT_NEAR(o.v1->norm(), 1.0, 1e-9);
      if (*o.type == "lever") {
        ASSERT_TRUE(o.p2 && o.handle_axis && o.ends && o.turn);
        EXPECT_LT(std::abs(o.handle_axis->dot(*o.v1)), 1e-9);
        const double len = o.extra.at("length_m").get<double>();
        EXPECT_NEAR((*o.p2 - *o.p1).norm(), len - 0.02, 1e-9);
        EXPECT_GE(len, 0.093);
        EXPECT_LE(len, 0.14);
        const double proud = o.extra.at("proud_m").get<double>();
        EXPECT_GE(proud, 0.05);
        EXPECT_LE(proud, 0.07);
      }
    }
  }
}

TEST_F(SynthFrames, StereoDisparityOfFrontPixelsEqualsFocalTimesBaselineOverDepth) {
  // Noise-free re-render of the same frames: block matching along the rows.
  SynthOptions o = *options_;
  o.render.image_noise_sigma = 0;
  const SynthRig rig = ajar::synth::MakeSynthRig(o);
  const auto& cam = rig.rig.left;
  const double fB = cam.fx * rig.rig.BaselineM();
  int patches = 0, good = 0;
  for (int i = 0; i < 8; ++i) {
    const SynthFrame f = ajar::synth::RenderSynthFrame(o, rig, i);
    cv::Mat L, R;
    cv::cvtColor(f.left.bgr, L, cv::COLOR_BGR2GRAY);
    cv::cvtColor(f.right->bgr, R, cv::COLOR_BGR2GRAY);
    L.convertTo(L, CV_32F);
    R.convertTo(R, CV_32F);
    const auto& front = TargetFront(f);
    const auto poly = FacePolygon(cam, front);
    if (!poly) continue;
    const Eigen::Vector4d plane = *f.truth.door->plane;
    const int part = f.scene.fronts.front().part, r = 7;
    for (int v = r + 4; v < cam.height - r - 4; v += 23)
      for (int u = r + 4; u < cam.width - r - 4; u += 23) {
        if (!InsideShrunk(*poly, Vector2d(u, v), r + 2.0)) continue;
        bool all = true;
        for (int dv = -r; dv <= r && all; ++dv)
          for (int du = -r; du <= r && all; ++du)  // the leaf, not its glass pane (no depth there)
            all = f.left.part_id.at<int>(v + dv, u + du) == part && std::isfinite(f.left.depth_m.at<float>(v + dv, u + du));
        if (!all) continue;
        const cv::Mat patch = L(cv::Rect(u - r, v - r, 2 * r + 1, 2 * r + 1));
        cv::Scalar mean, stdev;
        cv::meanStdDev(patch, mean, stdev);
        if (stdev[0] < 2.0) continue;
        const Vector3d ray((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
        const double z = -plane[3] / plane.head<3>().dot(ray);
        const double expected = fB / z;
        std::vector<double> cost;
        const int dmax = std::min(160, u - r);
        for (int d = 0; d <= dmax; ++d) {
          const cv::Mat cand = R(cv::Rect(u - d - r, v - r, 2 * r + 1, 2 * r + 1));
          cost.push_back(cv::norm(patch, cand, cv::NORM_L2SQR));
        }
        const int best = static_cast<int>(std::min_element(cost.begin(), cost.end()) - cost.begin());
        double sub = best;
        if (best > 0 && best + 1 < static_cast<int>(cost.size())) {
          const double a = cost[best - 1], b = cost[best], c = cost[best + 1];
          if (a + c - 2 * b > 0) sub += 0.5 * (a - c) / (a + c - 2 * b);
        }
        ++patches;
        if (std::abs(sub - expected) < 0.5) ++good;
        else if (std::getenv("SYNTH_DEBUG")) std::cerr << "frame " << i << " kind " << f.truth.extra.at("kind") << " tex " << int(f.scene.primitives[f.scene.fronts.front().primitives[0]].material.texture) << " uv " << u << "," << v << " z " << z << " exp " << expected << " got " << sub << " std " << stdev[0] << "\n";
      }
  }
  ASSERT_GE(patches, 30);
  EXPECT_GE(static_cast<double>(good) / patches, 0.9) << good << " of " << patches;
}

TEST(SynthLaserTest, ScanPointsLieOnRenderedSurfaces) {
  SynthOptions o = Options(SceneKind::kMixed, 10, 99, "depth,laser");
  o.rig.camera_height_m = 1.0;
  o.rig.pitch_down_rad = 0.25;  // so that the camera sees the scan plane
  o.render.laser_sigma_m = 0.0;
  o.render.depth_noise_per_m = 0.0;
  o.render.specular_dropout = 0.0;
  o.render.image_noise_sigma = 0.0;
  const SynthRig rig = ajar::synth::MakeSynthRig(o);
  const auto& cam = rig.rig.left;
  const Eigen::Isometry3d camera_from_laser = rig.rig.laser_from_camera->inverse();
  int seen = 0, on_surface = 0, on_plane_checked = 0;
  for (int i = 0; i < o.frames; ++i) {
    const SynthFrame f = ajar::synth::RenderSynthFrame(o, rig, i);
    ASSERT_TRUE(f.scan.has_value());
    EXPECT_EQ(f.scan->ranges_m.size(), 1081u);
    EXPECT_NEAR(f.scan->angle_min_rad, -135.0 * M_PI / 180.0, 1e-9);
    const Eigen::Vector4d plane = *f.truth.door->plane;
    const int part = f.scene.fronts.front().part;
    for (std::size_t k = 0; k < f.scan->ranges_m.size(); ++k) {
      if (!f.scan->Valid(k)) continue;
      const double a = f.scan->AngleRad(k), r = f.scan->ranges_m[k];
      const Vector3d p = camera_from_laser * Vector3d(r * std::cos(a), r * std::sin(a), 0.0);
      const auto uv = cam.Project(p);
      if (!uv || !cam.InImage(*uv)) continue;
      const int u = static_cast<int>(std::lround(uv->x())), v = static_cast<int>(std::lround(uv->y()));
      if (u < 1 || v < 1 || u >= cam.width - 1 || v >= cam.height - 1) continue;
      double best = 1e9;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const float z = f.left.depth_m.at<float>(v + dv, u + du);
          if (std::isfinite(z)) best = std::min(best, std::abs(z - p.z()));
        }
      ++seen;
      if (best < 0.01) ++on_surface;
      if (f.left.part_id.at<int>(v, u) == part && best < 0.01) {
        EXPECT_LT(std::abs(plane.head<3>().dot(p) + plane[3]), 0.005) << "frame " << i;
        ++on_plane_checked;
      }
    }
  }
  ASSERT_GE(seen, 200);
  EXPECT_GE(static_cast<double>(on_surface) / seen, 0.95) << on_surface << " of " << seen;
  EXPECT_GE(on_plane_checked, 10);
}

TEST(SynthSequenceTest, OpensTheDoorWithHandOcclusionCoveredCamerasAndSelfOcclusion) {
  SynthOptions o = Options(SceneKind::kDoor, 40, 5, "mono,depth");
  o.sequence.enabled = true;
  o.rig.width_px = 320;
  o.rig.height_px = 240;
  o.rig.focal_px = 262.5;
  const SynthRig rig = ajar::synth::MakeSynthRig(o);
  double last_angle = -1;
  int hand = 0, covered = 0;
  std::vector<double> visible;
  Vector3d hinge_world = Vector3d::Zero();
  for (int i = 0; i < o.frames; ++i) {
    const SynthFrame f = ajar::synth::RenderSynthFrame(o, rig, i);
    const auto& door = *f.truth.door;
    ASSERT_TRUE(door.angle_rad.has_value());
    EXPECT_GE(*door.angle_rad, last_angle);
    last_angle = *door.angle_rad;
    const Vector3d hw = f.camera_from_world.inverse() * *door.hinge_point;
    if (i == 0) hinge_world = hw;
    EXPECT_LT((hw.head<2>() - hinge_world.head<2>()).norm(), 1e-9) << "the hinge does not move";
    const auto& h = (*f.truth.objects)[0];
    visible.push_back(*h.visible);
    const auto& ev = f.scene.events;
    if (std::find(ev.begin(), ev.end(), "covered") != ev.end()) {
      ++covered;
      EXPECT_EQ(*h.visible, 0.0);
      EXPECT_FALSE(h.box.has_value());
      cv::Scalar mean, stdev;
      cv::meanStdDev(f.left.bgr, mean, stdev);
      EXPECT_LT(stdev[0], 4.0);
      EXPECT_EQ(cv::countNonZero(f.left.depth_m == f.left.depth_m), 0) << "no depth when covered";
    } else if (std::find(ev.begin(), ev.end(), "hand") != ev.end()) {
      ++hand;
      EXPECT_LT(*h.visible, 0.97) << "frame " << i;
    }
  }
  EXPECT_NEAR(last_angle, o.sequence.final_angle_rad, 1e-9);
  EXPECT_GE(hand, 4);
  EXPECT_GE(covered, 4);
  EXPECT_GT(visible.front(), 0.9);
  // At large angles the leaf turns its handle side away: the handle is hidden by the door.
  EXPECT_LT(visible.back(), 0.2);
}

TEST(SynthFilesTest, SameSeedGivesByteIdenticalFiles) {
  const fs::path base = fs::temp_directory_path() / ("ajar_synth_test_" + std::to_string(::getpid()));
  SynthOptions o = Options(SceneKind::kMixed, 3, 42, "stereo,depth,laser,cloud");
  o.rig.width_px = 320;
  o.rig.height_px = 240;
  o.rig.focal_px = 262.5;
  ajar::synth::WriteSynthDataset(o, base / "a");
  ajar::synth::WriteSynthDataset(o, base / "b");
  o.seed = 43;
  ajar::synth::WriteSynthDataset(o, base / "c");
  auto read = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(base / "a")) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), base / "a");
    EXPECT_EQ(read(e.path()), read(base / "b" / rel)) << rel;
    ++files;
  }
  EXPECT_EQ(files, 2 + 3 * 5);  // rig.yaml, truth.jsonl, per frame: left, right, depth, scan, cloud
  EXPECT_NE(read(base / "a" / "truth.jsonl"), read(base / "c" / "truth.jsonl"));
  EXPECT_NE(read(base / "a" / "frames" / "000000.png"), read(base / "c" / "frames" / "000000.png"));
  // Files read back with the core readers.
  const ajar::Rig rig = ajar::LoadRig(base / "a" / "rig.yaml");
  EXPECT_NEAR(rig.BaselineM(), 0.09, 1e-12);
  ASSERT_TRUE(rig.laser_from_camera.has_value());
  const auto truth = ajar::ReadJsonl(base / "a" / "truth.jsonl");
  ASSERT_EQ(truth.size(), 3u);
  EXPECT_EQ(truth[1].image, "frames/000001.png");
  const cv::Mat depth = ajar::LoadDepthMetres(base / "a" / "frames" / "000000_depth.png");
  EXPECT_EQ(depth.cols, 320);
  const ajar::LaserScan scan = ajar::LoadLaserScan(base / "a" / "frames" / "000000_scan.csv");
  EXPECT_EQ(scan.ranges_m.size(), 1081u);
  const Eigen::Matrix3Xd cloud = ajar::LoadPcd(base / "a" / "frames" / "000000_cloud.pcd");
  EXPECT_GT(cloud.cols(), 1000);
  fs::remove_all(base);
}

#ifdef AJAR_CLI
int RunCli(const std::string& args, std::string* err) {
  const fs::path log = fs::temp_directory_path() / ("ajar_synth_cli_" + std::to_string(::getpid()) + ".txt");
  const int rc = std::system((std::string(AJAR_CLI) + " " + args + " > /dev/null 2> " + log.string()).c_str());
  std::ifstream f(log);
  *err = std::string(std::istreambuf_iterator<char>(f), {});
  fs::remove(log);
  return rc;
}

TEST(SynthCliTest, BadOptionsGiveClearErrorsAndNonZeroExit) {
  const fs::path out = fs::temp_directory_path() / ("ajar_synth_cli_out_" + std::to_string(::getpid()));
  const std::string o = " --out " + out.string();
  std::string err;
  EXPECT_NE(RunCli("synth" + o + " --frames 0", &err), 0);
  EXPECT_NE(err.find("frames"), std::string::npos) << err;
  EXPECT_NE(RunCli("synth" + o + " --sensors mono,sonar", &err), 0);
  EXPECT_NE(err.find("sonar"), std::string::npos) << err;
  EXPECT_NE(RunCli("synth" + o + " --baseline-m 0 --sensors stereo", &err), 0);
  EXPECT_NE(err.find("baseline"), std::string::npos) << err;
  EXPECT_NE(RunCli("synth" + o + " --width -5", &err), 0);
  EXPECT_NE(err.find("width"), std::string::npos) << err;
  EXPECT_NE(RunCli("synth" + o + " --kind garage", &err), 0);
  EXPECT_NE(err.find("garage"), std::string::npos) << err;
  ASSERT_EQ(RunCli("synth" + o + " --frames 2 --seed 3 --width 160 --height 120 --focal-px 131 --sensors stereo,depth,laser --quiet", &err), 0) << err;
  EXPECT_TRUE(fs::exists(out / "rig.yaml"));
  EXPECT_TRUE(fs::exists(out / "frames" / "000001_right.png"));
  EXPECT_TRUE(fs::exists(out / "frames" / "000001_depth.png"));
  EXPECT_TRUE(fs::exists(out / "frames" / "000001_scan.csv"));
  EXPECT_EQ(ajar::ReadJsonl(out / "truth.jsonl").size(), 2u);
  fs::remove_all(out);
}
#endif


// Pixel-area integration (RenderOptions::supersample): a vertical edge at a random sub-pixel
// position gives the edge pixel the coverage-weighted mean of the two sides' linear colours
// (within the 1/(2N) quantisation of an N×N grid plus 8-bit rounding); with N = 1 the edge pixel
// is one side or the other, and ids / true depth keep the centre ray for every N.
TEST(SynthRenderTest, SupersamplingIntegratesEdgeCoverage) {
  ajar::synth::SynthRng rng(4242, 0);
  ajar::PinholeCamera cam;
  cam.width = 64;
  cam.height = 16;
  cam.cx = 31.5;
  cam.cy = 7.5;
  const double z = 2.0;
  auto to_linear = [](int level) { return std::pow(level / 255.0, 2.2); };
  for (int trial = 0; trial < 20; ++trial) {
    const double edge_u = rng.Uniform(30.0, 34.0);  // the box covers u > edge_u
    ajar::synth::Scene scene;
    scene.background_rgb = Eigen::Vector3f::Constant(0.01f);
    ajar::synth::Primitive box;
    box.half_extents_m = Vector3d(1.0, 1.0, 1e-4);  // thin: no visible side face
    const double x_edge = (edge_u - cam.cx) / cam.fx * z;
    box.world_from_local = Eigen::Translation3d(x_edge + 1.0, 0.0, z + 1e-4) * Eigen::Isometry3d::Identity();
    box.material.albedo = Eigen::Vector3f::Constant(0.9f);
    box.material.specular = 0.0f;
    scene.primitives.push_back(box);
    scene.parts.resize(1);
    ajar::synth::RenderOptions ro;
    ro.image_noise_sigma = 0.0;
    const auto one = ajar::synth::RenderCamera(scene, cam, Eigen::Isometry3d::Identity(), ro, 1, false);
    const double bg = to_linear(one.bgr.at<cv::Vec3b>(8, 2)[1]);
    const double fg = to_linear(one.bgr.at<cv::Vec3b>(8, 60)[1]);
    ASSERT_GT(fg - bg, 0.05);
    for (int n : {1, 4}) {
      ro.supersample = n;
      for (double edge_levels : {2.0, 0.0}) {
        ro.supersample_edge_levels = edge_levels;
        const auto img = ajar::synth::RenderCamera(scene, cam, Eigen::Isometry3d::Identity(), ro, 1, false);
        // ids and true depth: centre ray, the same for every N.
        EXPECT_EQ(cv::countNonZero(img.part_id != one.part_id), 0);
        for (int u = 0; u < cam.width; ++u) {
          const double cover = std::clamp(u + 0.5 - edge_u, 0.0, 1.0);
          const double seen = (to_linear(img.bgr.at<cv::Vec3b>(8, u)[1]) - bg) / (fg - bg);
          if (n == 1) {
            EXPECT_NEAR(seen, u > edge_u ? 1.0 : 0.0, 0.02) << "u " << u << " edge " << edge_u;
          } else {
            EXPECT_NEAR(seen, cover, 0.5 / n + 0.02) << "u " << u << " edge " << edge_u;
          }
        }
      }
    }
  }
}

}  // namespace

// Property (seeded): a sequence frames its handle at the first frame even when the handle is far
// below a high camera, where the usual 1.2-1.3 m placements cannot see it (the placement then
// stands farther back; before the ninth session such a sequence never showed its handle).
TEST(SynthSequenceTest, TheFirstFrameShowsTheHandleUnderAHighCamera) {
  int framed = 0, seeds = 0;
  for (std::uint64_t seed = 1; seed <= 24; ++seed) {
    SynthOptions o = Options(SceneKind::kDoor, 60, seed, "mono");
    o.sequence.enabled = true;
    o.rig.camera_height_m = 2.1;
    const SynthRig rig = ajar::synth::MakeSynthRig(o);
    const ajar::synth::Scene s = ajar::synth::MakeScene(o.scene, o.sequence, rig, seed, 0, o.frames);
    const Vector3d p = rig.CameraFromWorld(s.world_from_base) * s.handles.front().p1_world;
    ASSERT_GT(p.z(), 0.2) << "seed " << seed;
    const auto uv = rig.rig.left.Project(p);
    ++seeds;
    if (uv && uv->x() > 0 && uv->y() > 0 && uv->x() < rig.rig.left.width - 1 && uv->y() < rig.rig.left.height - 1) ++framed;
    else ADD_FAILURE() << "seed " << seed << ": the handle projects at " << uv.value_or(Eigen::Vector2d(-1, -1)).transpose();
  }
  EXPECT_EQ(framed, seeds);
}
