// MeasureHandleInDepth() and the depth path of ExtractFeatures() on rendered synthetic frames
// (seeds 301-303: not the fitting seeds 101-103, not the evaluation seed 5001) and on hand-made
// depth images (a flat bar standing out of a plane, cut by the image border; a worktop).
#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "ajar/features/handle_depth.hpp"
#include "ajar/features/pipeline.hpp"
#include "ajar/synth/generator.hpp"
#include "features_test_util.hpp"

namespace ajar::features {
namespace {

struct Case {
  HandleKind kind;
  Eigen::Vector3d p1;
  std::optional<Eigen::Vector3d> p2;
  double error_m = 0;
  double p2_error_m = 0;
  bool kind_ok = false;
  bool ok = false;
};

HandleKind KindOf(const std::string& t) { return ParseHandleKind(t); }

// Target handles of rendered frames (visible ≥ 0.9, not truncated), measured on the truth door plane.
std::vector<Case> RenderedCases(synth::SceneKind kind, std::uint64_t seed, int frames) {
  synth::SynthOptions o;
  o.frames = frames;
  o.seed = seed;
  o.scene.kind = kind;
  o.sensors = synth::ParseSensors("depth");
  const synth::SynthRig rig = synth::MakeSynthRig(o);
  std::vector<Case> out;
  for (int i = 0; i < frames; ++i) {
    const synth::SynthFrame f = synth::RenderSynthFrame(o, rig, i);
    if (!f.truth.objects || !f.truth.door || !f.truth.door->plane) continue;
    for (const ObjectResult& t : *f.truth.objects) {
      if (t.class_name != "handle" || !t.extra.value("target", false) || !t.box || !t.visible || *t.visible < 0.9 ||
          t.extra.value("truncated", true))
        continue;
      const Eigen::Vector4d pl = *f.truth.door->plane;
      DoorPlane plane;
      plane.normal_in_cam = pl.head<3>();
      plane.d_m = pl[3];
      const TurnSide side = t.turn && *t.turn == "anticlockwise" ? TurnSide::kAxisRight : TurnSide::kAxisLeft;
      const std::string front = kind == synth::SceneKind::kDoor ? "door" : "cabinet_door";
      const HandleDepthMeasurement m =
          MeasureHandleInDepth(f.left.depth_m, rig.rig.left, *t.box, plane, rig.rig.gravity_in_camera, std::nullopt, side, front);
      Case c;
      c.kind = KindOf(*t.type);
      c.p1 = *t.p1;
      c.ok = m.ok;
      if (m.ok) {
        c.error_m = (m.p1_in_cam - *t.p1).norm();
        c.kind_ok = m.kind == c.kind;
        if (t.p2 && m.p2_in_cam) c.p2 = *t.p2, c.p2_error_m = (*m.p2_in_cam - *t.p2).norm();
      }
      out.push_back(c);
    }
  }
  return out;
}

TEST(HandleDepth, RecoversRenderedHandlesOnTheTruthPlane) {
  std::vector<Case> all;
  for (auto [kind, seed] : {std::pair{synth::SceneKind::kDoor, 301u}, std::pair{synth::SceneKind::kCabinet, 302u},
                            std::pair{synth::SceneKind::kDrawer, 303u}}) {
    const auto c = RenderedCases(kind, seed, 10);
    all.insert(all.end(), c.begin(), c.end());
  }
  ASSERT_GE(all.size(), 20u);
  std::vector<double> err;
  int kinds_ok = 0, n_ok = 0;
  for (const Case& c : all) {
    if (!c.ok) continue;
    ++n_ok;
    err.push_back(c.error_m);
    kinds_ok += c.kind_ok;
    EXPECT_LT(c.error_m, 0.02) << HandleKindName(c.kind) << " at " << c.p1.transpose();
    if (c.p2) {
      EXPECT_LT(c.p2_error_m, 0.03);
    }
  }
  EXPECT_GE(n_ok, static_cast<int>(0.9 * all.size()));
  std::sort(err.begin(), err.end());
  std::cout << n_ok << " of " << all.size() << " handles measured, median p1 error " << 1000 * err[err.size() / 2]
            << " mm, max " << 1000 * err.back() << " mm, kind right " << kinds_ok << "\n";
  EXPECT_LT(err[err.size() / 2], 0.006);  // median p1 error
  EXPECT_GE(kinds_ok, static_cast<int>(0.9 * n_ok));
}

// Depth image of the plane with a box-shaped handle `rect` (pixels) `standoff` in front of it.
cv::Mat PlaneWithBar(const PinholeCamera& cam, const DoorPlane& plane, const cv::Rect& rect, double standoff,
                     std::mt19937_64& rng) {
  cv::Mat depth = test::PlaneDepth(cam, plane.normal_in_cam, plane.d_m, 0.0, rng);
  for (int v = rect.y; v < rect.y + rect.height; ++v)
    for (int u = rect.x; u < rect.x + rect.width; ++u) {
      if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
      const auto p = IntersectRayPlane(cam.UnprojectToRay({u, v}), plane, standoff);
      depth.at<float>(v, u) = static_cast<float>(p->z());
    }
  return depth;
}

TEST(HandleDepth, FlatBarOnAPlaneAndTruncation) {
  std::mt19937_64 rng(11);
  const PinholeCamera cam;
  DoorPlane plane{Eigen::Vector3d(0.2, 0, -1).normalized(), 1.2};
  const Eigen::Vector3d g(0, 1, 0);
  const cv::Rect rect(300, 180, 6, 100);  // a vertical bar 6 px wide, 100 px high
  const cv::Mat depth = PlaneWithBar(cam, plane, rect, 0.04, rng);
  const Box2d box{rect.x - 0.5, rect.y - 0.5, static_cast<double>(rect.width), static_cast<double>(rect.height)};
  const HandleDepthMeasurement m = MeasureHandleInDepth(depth, cam, box, plane, g, std::nullopt, TurnSide::kAxisLeft, "door");
  ASSERT_TRUE(m.ok) << m.reason;
  EXPECT_EQ(m.kind, HandleKind::kBar);
  EXPECT_TRUE(m.vertical);
  EXPECT_NEAR(m.front_standoff_m, 0.04, 1e-3);
  // A flat front: the profile model puts the centre line r · π/4 · cos behind it (r = half width).
  EXPECT_LT(m.standoff_m, 0.04);
  EXPECT_GT(m.standoff_m, 0.04 - 0.01);
  EXPECT_NEAR(m.p1_img.y(), rect.y + 0.5 * (rect.height - 1), 1.0);
  EXPECT_NEAR(m.p1_img.x(), rect.x + 0.5 * (rect.width - 1), 1.0);
  EXPECT_GT(m.OnPlaneFraction(), 0.9);
  EXPECT_GT(m.p1_cov_px2(0, 0), 0.0);

  // The same bar cut by the bottom of the image: p1 = the visible part's midpoint, with the unknown
  // hidden length as its σ along the bar (HandleDepthOptions::measure_cut_bars) ...
  const cv::Rect cut(300, 420, 6, 100);
  const cv::Mat depth2 = PlaneWithBar(cam, plane, cut, 0.04, rng);
  const Box2d box2{cut.x - 0.5, cut.y - 0.5, 6.0, 480 - cut.y + 0.0};
  const HandleDepthMeasurement c = MeasureHandleInDepth(depth2, cam, box2, plane, g, std::nullopt, TurnSide::kAxisLeft, "door");
  ASSERT_TRUE(c.ok) << c.reason;
  EXPECT_TRUE(c.cut_by_border);
  EXPECT_FALSE(c.truncated);
  EXPECT_NEAR(c.p1_img.y(), 0.5 * (cut.y + 479), 1.0);  // rows 420..479
  // σ along the bar = (0.6 m − visible length) / (2√3), in pixels at the bar's depth; across it unchanged.
  const double visible_m = (*IntersectRayPlane(cam.UnprojectToRay({303, 479.5}), plane, 0.04) -
                            *IntersectRayPlane(cam.UnprojectToRay({303, 419.5}), plane, 0.04)).norm();
  const double sigma_px = (0.6 - visible_m) / (2.0 * std::sqrt(3.0)) * 60.0 / visible_m;
  EXPECT_NEAR(std::sqrt(c.p1_cov_px2(1, 1)), sigma_px, 0.15 * sigma_px);
  EXPECT_LT(c.p1_cov_px2(0, 0), 1.0);
  // ... or, with that off, no measurement and the reason.
  HandleDepthOptions strict;
  strict.measure_cut_bars = false;
  const HandleDepthMeasurement t =
      MeasureHandleInDepth(depth2, cam, box2, plane, g, std::nullopt, TurnSide::kAxisLeft, "door", strict);
  EXPECT_FALSE(t.ok);
  EXPECT_TRUE(t.truncated);
  EXPECT_NE(t.reason.find("image border"), std::string::npos) << t.reason;

  // No handle in depth (a specular handle with no returns): a reason, not a made-up point.
  cv::Mat holes = depth.clone();
  holes(rect).setTo(std::numeric_limits<float>::quiet_NaN());
  const HandleDepthMeasurement h = MeasureHandleInDepth(holes, cam, box, plane, g, std::nullopt, TurnSide::kAxisLeft, "door");
  EXPECT_FALSE(h.ok);
  EXPECT_FALSE(h.truncated);
  EXPECT_NE(h.reason.find("stand out of the door plane"), std::string::npos) << h.reason;

  HandleDepthOptions bad;
  bad.max_standoff_m = 0.01;
  EXPECT_THROW(MeasureHandleInDepth(depth, cam, box, plane, g, std::nullopt, TurnSide::kAxisLeft, "door", bad),
               std::invalid_argument);
  EXPECT_THROW(MeasureHandleInDepth(cv::Mat(), cam, box, plane, g, std::nullopt, TurnSide::kAxisLeft, "door"),
               std::invalid_argument);
}

TEST(HandleDepth, RosetteGivesTurnSideAndLever) {
  std::mt19937_64 rng(13);
  const PinholeCamera cam;
  const DoorPlane plane{Eigen::Vector3d(0.1, 0, -1).normalized(), 1.0};
  const Eigen::Vector3d g(0, 1, 0);
  for (const bool axis_right : {false, true}) {
    // An arm 60 px long, 8 px high, 6 cm out; a rosette 24 px across, 8 mm out, at the axis end.
    const int x0 = 300, y0 = 236;
    const int axis_u = axis_right ? x0 + 54 : x0 + 6;
    cv::Mat depth = PlaneWithBar(cam, plane, cv::Rect(axis_u - 12, y0 - 8, 24, 24), 0.008, rng);
    for (int v = y0; v < y0 + 8; ++v)
      for (int u = x0; u < x0 + 60; ++u)
        depth.at<float>(v, u) = static_cast<float>(IntersectRayPlane(cam.UnprojectToRay({u, v}), plane, 0.06)->z());
    const Box2d box{x0 - 0.5, y0 - 8.5, 60.0, 24.0};
    // On a cabinet door an elongated handle would be a bar pull; the rosette makes it a lever.
    const HandleDepthMeasurement m =
        MeasureHandleInDepth(depth, cam, box, plane, g, std::nullopt, TurnSide::kAxisLeft, "cabinet_door");
    ASSERT_TRUE(m.ok) << m.reason;
    ASSERT_TRUE(m.side_from_depth);
    EXPECT_EQ(*m.side_from_depth, axis_right ? TurnSide::kAxisRight : TurnSide::kAxisLeft);
    EXPECT_EQ(m.kind, HandleKind::kLever);
    // p1 on the axis end of the arm (the given side was overridden by the rosette).
    EXPECT_NEAR(m.p1_img.x(), axis_right ? x0 + 60 - 0.5 - 4 : x0 - 0.5 + 4, 2.5);
    // No rosette (a bar pull on its feet, or a flat arm): undecided, the front decides.
    cv::Mat bare = PlaneWithBar(cam, plane, cv::Rect(x0, y0, 60, 8), 0.06, rng);
    const HandleDepthMeasurement b =
        MeasureHandleInDepth(bare, cam, box, plane, g, std::nullopt, TurnSide::kAxisLeft, "cabinet_door");
    ASSERT_TRUE(b.ok) << b.reason;
    EXPECT_FALSE(b.side_from_depth);
    EXPECT_EQ(b.kind, HandleKind::kBar);
  }
}

TEST(HandleDepth, PipelineMeasuresTheBarAndRejectsTopSurfaces) {
  std::mt19937_64 rng(12);
  Rig rig;
  rig.left = PinholeCamera{};
  DoorPlane plane{Eigen::Vector3d(-0.15, 0, -1).normalized(), 1.5};
  const cv::Rect rect(340, 200, 6, 90);
  FeatureInputs in;
  in.rig = &rig;
  in.depth_m = PlaneWithBar(rig.left, plane, rect, 0.045, rng);
  HandleInput h;
  h.detection = Detection{"handle", 0.9, Box2d{rect.x - 0.5, rect.y - 0.5, 6.0, 90.0}};
  in.handles = {h};
  FeatureOptions o;
  o.sensor = SensorMode::kDepth;
  FrameFeatures f = ExtractFeatures(in, KeypointModel{}, o);
  ASSERT_EQ(f.objects[0].status, "measured") << f.objects[0].reason.value_or("");
  EXPECT_EQ(f.objects[0].type, "bar");
  EXPECT_EQ(f.objects[0].extra.value("keypoints_from", ""), "handle_depth");
  EXPECT_GT(f.objects[0].v1->dot(plane.normal_in_cam), std::cos(0.005));
  // p1 lies on the bar's centre line, between the door and the bar's front.
  const double s = plane.normal_in_cam.dot(*f.objects[0].p1) + plane.d_m;
  EXPECT_GT(s, 0.035);
  EXPECT_LT(s, 0.045);

  // The same handle box on a horizontal surface (a worktop seen from above, normal along −gravity):
  // not a front, so no frame.
  DoorPlane top{Eigen::Vector3d(0, -1, -0.35).normalized(), 0.5};
  in.depth_m = PlaneWithBar(rig.left, top, rect, 0.045, rng);
  f = ExtractFeatures(in, KeypointModel{}, o);
  EXPECT_EQ(f.objects[0].status, "lost");
  EXPECT_NE(f.objects[0].reason->find("out of the vertical"), std::string::npos) << *f.objects[0].reason;
  o.max_front_tilt_rad = 2.0;  // check disabled: the worktop is taken (the papers' behaviour)
  f = ExtractFeatures(in, KeypointModel{}, o);
  EXPECT_EQ(f.objects[0].status, "measured") << f.objects[0].reason.value_or("");
}

}  // namespace
}  // namespace ajar::features

namespace ajar::features {
namespace {

// Knobs are flattened ellipsoids in the synthetic scenes (and flatter than spheres in general): the
// profile 0.54 (fitted on fitting seeds 101-102) leaves no z bias on other seeds, the sphere's 2/3 one
// of about -3 mm (p1 too close to the door).
// Calls fn(frame, truth handle, truth door plane) for each target handle of `type` (visible in
// full, not truncated, with a task frame) in `frames` rendered depth frames of `kind`, `seed`.
template <class Fn>
void ForEachTargetHandle(synth::SceneKind kind, std::uint64_t seed, int frames, const std::string& type, Fn fn) {
  synth::SynthOptions o;
  o.frames = frames;
  o.seed = seed;
  o.scene.kind = kind;
  o.sensors = synth::ParseSensors("depth");
  const synth::SynthRig rig = synth::MakeSynthRig(o);
  for (int i = 0; i < o.frames; ++i) {
    const synth::SynthFrame f = synth::RenderSynthFrame(o, rig, i);
    if (!f.truth.objects || !f.truth.door || !f.truth.door->plane) continue;
    for (const ObjectResult& t : *f.truth.objects) {
      if (t.class_name != "handle" || !t.extra.value("target", false) || !t.box || !t.type || *t.type != type ||
          t.extra.value("truncated", true) || !t.task_frame)
        continue;
      const Eigen::Vector4d pl = *f.truth.door->plane;
      DoorPlane plane;
      plane.normal_in_cam = pl.head<3>();
      plane.d_m = pl[3];
      fn(f, rig, t, plane);
    }
  }
}

TEST(HandleDepth, KnobStandoffWithoutBias) {
  HandleDepthOptions sphere;
  sphere.knob_profile = 2.0 / 3.0;
  double sum = 0, sum_sphere = 0;
  int n = 0;
  ForEachTargetHandle(synth::SceneKind::kCabinet, 331, 16, "knob",
                      [&](const synth::SynthFrame& f, const synth::SynthRig& rig, const ObjectResult& t, const DoorPlane& plane) {
    const auto a = MeasureHandleInDepth(f.left.depth_m, rig.rig.left, *t.box, plane, rig.rig.gravity_in_camera,
                                        HandleKind::kKnob, TurnSide::kAxisLeft, "cabinet_door");
    const auto b = MeasureHandleInDepth(f.left.depth_m, rig.rig.left, *t.box, plane, rig.rig.gravity_in_camera,
                                        HandleKind::kKnob, TurnSide::kAxisLeft, "cabinet_door", sphere);
    if (!a.ok || !b.ok) return;
    const Eigen::Vector3d z = t.task_frame->orientation.toRotationMatrix().col(2);
    sum += z.dot(a.p1_in_cam - *t.p1), sum_sphere += z.dot(b.p1_in_cam - *t.p1), ++n;
  });
  ASSERT_GE(n, 5);
  std::cout << n << " knobs: mean z error " << 1000 * sum / n << " mm (sphere profile " << 1000 * sum_sphere / n << " mm)\n";
  EXPECT_LT(std::abs(sum / n), 0.0015);
  EXPECT_LT(sum_sphere / n, sum / n);
}


// Levers: r from the lower quartile of the arm's column runs (HandleDepthOptions::
// thickness_run_quantile) instead of the median, whose columns through the neck and the rosette
// made r too large and the standoff too small, the more so the more obliquely the door is seen.
TEST(HandleDepth, LeverStandoffFromTheArmRuns) {
  HandleDepthOptions median_runs;
  median_runs.thickness_run_quantile = 0.5;
  double sum = 0, sum_median = 0;
  int n = 0;
  ForEachTargetHandle(synth::SceneKind::kDoor, 332, 24, "lever",
                      [&](const synth::SynthFrame& f, const synth::SynthRig& rig, const ObjectResult& t, const DoorPlane& plane) {
    if (!t.turn) return;
    const TurnSide side = *t.turn == "anticlockwise" ? TurnSide::kAxisRight : TurnSide::kAxisLeft;
    const auto a = MeasureHandleInDepth(f.left.depth_m, rig.rig.left, *t.box, plane, rig.rig.gravity_in_camera,
                                        HandleKind::kLever, side, "door");
    const auto b = MeasureHandleInDepth(f.left.depth_m, rig.rig.left, *t.box, plane, rig.rig.gravity_in_camera,
                                        HandleKind::kLever, side, "door", median_runs);
    if (!a.ok || !b.ok) return;
    const Eigen::Vector3d normal = plane.normal_in_cam;
    sum += normal.dot(a.p1_in_cam - *t.p1), sum_median += normal.dot(b.p1_in_cam - *t.p1), ++n;
  });
  ASSERT_GE(n, 8);
  std::cout << n << " levers: mean error along the door normal " << 1000 * sum / n << " mm (median runs "
            << 1000 * sum_median / n << " mm)\n";
  EXPECT_LT(std::abs(sum / n), std::abs(sum_median / n));
  EXPECT_LT(std::abs(sum / n), 0.0025);
  HandleDepthOptions bad;
  bad.thickness_run_quantile = 0.0;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ajar::features
