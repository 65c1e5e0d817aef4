// MeasureHandleInImage() and the laser path's use of it on rendered synthetic frames (seeds
// 311-313 and 321: not the fitting seeds 101-103, not the evaluation seed 5001) and on hand-drawn
// images (a bar and a lever on a plain door, cut by the image border, without colour contrast).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "ajar/features/handle_image.hpp"
#include "ajar/features/pipeline.hpp"
#include "ajar/synth/generator.hpp"

namespace ajar::features {
namespace {

// A model with the standoffs of the synthetic handles' midrange (lever 5-7 cm, knob 5-6.5 cm, bar 3-5.5 cm).
KeypointModel Standoffs() {
  KeypointModel m;
  KeypointParams p;
  p.offset_m = 0.06, p.sigma_offset_m = 0.006;
  m.params[HandleKind::kLever] = p;
  p.offset_m = 0.057, p.sigma_offset_m = 0.005;
  m.params[HandleKind::kKnob] = p;
  p.offset_m = 0.043, p.sigma_offset_m = 0.007;
  m.params[HandleKind::kBar] = p;
  return m;
}

// |tan| of the horizontal angle between the ray to p1 and the door normal.
double ViewTangent(const Eigen::Vector3d& p1, const DoorPlane& plane, const Eigen::Vector3d& g) {
  const auto R = HandleFrameRotation(plane.normal_in_cam, g);
  const Eigen::Vector3d r = p1.normalized();
  return std::abs(r.dot(R->col(0)) / (-r.dot(plane.normal_in_cam)));
}

TEST(HandleImage, RenderedHandlesOnTheTruthPlane) {
  const KeypointModel model = Standoffs();
  std::vector<double> err_bar, err_lever, err_knob;
  int cases = 0, measured = 0;
  for (auto [kind, seed] : {std::pair{synth::SceneKind::kDoor, 311u}, std::pair{synth::SceneKind::kCabinet, 312u},
                            std::pair{synth::SceneKind::kDrawer, 313u}}) {
    synth::SynthOptions o;
    o.frames = 10;
    o.seed = seed;
    o.scene.kind = kind;
    o.sensors = synth::ParseSensors("depth");
    const synth::SynthRig rig = synth::MakeSynthRig(o);
    for (int i = 0; i < o.frames; ++i) {
      const synth::SynthFrame f = synth::RenderSynthFrame(o, rig, i);
      if (!f.truth.objects || !f.truth.door || !f.truth.door->plane) continue;
      for (const ObjectResult& t : *f.truth.objects) {
        if (t.class_name != "handle" || !t.extra.value("target", false) || !t.box || !t.visible || *t.visible < 0.9 ||
            t.extra.value("truncated", true) || !t.p1_img)
          continue;
        const Eigen::Vector4d pl = *f.truth.door->plane;
        DoorPlane plane;
        plane.normal_in_cam = pl.head<3>();
        plane.d_m = pl[3];
        const HandleKind k = ParseHandleKind(*t.type);
        const TurnSide side = t.turn && *t.turn == "anticlockwise" ? TurnSide::kAxisRight : TurnSide::kAxisLeft;
        const double s = ViewTangent(*t.p1, plane, rig.rig.gravity_in_camera);
        // The pipeline's view limits: levers within tan 0.9, knobs beyond tan 0.5 of the normal.
        if ((k == HandleKind::kLever && s > 0.9) || (k == HandleKind::kKnob && s < 0.5)) continue;
        ++cases;
        const HandleImageMeasurement m = MeasureHandleInImage(f.left.bgr, rig.rig.left, *t.box, std::nullopt, plane,
                                                              rig.rig.gravity_in_camera, k, k, side, model);
        if (!m.ok) continue;
        ++measured;
        EXPECT_EQ(m.kind, k);
        const double e = (m.p1_img - *t.p1_img).norm();
        (k == HandleKind::kBar ? err_bar : k == HandleKind::kLever ? err_lever : err_knob).push_back(e);
        EXPECT_LT(e, 6.0) << *t.type << " in frame " << i << " of seed " << seed;
      }
    }
  }
  ASSERT_GE(cases, 15);
  EXPECT_GE(measured, static_cast<int>(0.8 * cases));
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  std::cout << measured << " of " << cases << " measured; p1_img median error: bar " << median(err_bar) << " px ("
            << err_bar.size() << "), lever " << median(err_lever) << " px (" << err_lever.size() << "), knob "
            << median(err_knob) << " px (" << err_knob.size() << ")\n";
  ASSERT_GE(err_bar.size() + err_lever.size(), 8u);
  std::vector<double> all = err_bar;
  all.insert(all.end(), err_lever.begin(), err_lever.end());
  all.insert(all.end(), err_knob.begin(), err_knob.end());
  EXPECT_LT(median(all), 1.5);
}

// A plain door colour with a grey handle drawn on it, the door plane facing the camera.
struct Drawn {
  PinholeCamera cam;
  DoorPlane plane{Eigen::Vector3d(0, 0, -1), 1.5};
  Eigen::Vector3d g{0, 1, 0};
  cv::Mat img;
  Drawn() : img(cam.height, cam.width, CV_8UC3, cv::Scalar(40, 80, 140)) {}
};

TEST(HandleImage, DrawnBarMidpointTruncationAndNoContrast) {
  Drawn d;
  const KeypointModel model = Standoffs();
  const cv::Rect bar(300, 200, 8, 90);
  cv::rectangle(d.img, bar, cv::Scalar(190, 190, 195), cv::FILLED);
  const Box2d box{bar.x - 0.5, bar.y - 0.5, double(bar.width), double(bar.height)};
  const HandleImageMeasurement m =
      MeasureHandleInImage(d.img, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt, HandleKind::kBar, TurnSide::kAxisLeft, model);
  ASSERT_TRUE(m.ok) << m.reason;
  EXPECT_EQ(m.kind, HandleKind::kBar);
  EXPECT_TRUE(m.vertical);
  EXPECT_EQ(m.handle_px, bar.area());
  // The midpoint of the two ends on the plane 4.3 cm out: the rect's centre seen from the front (to
  // within the off-centre perspective of the ends, < 0.3 px here).
  EXPECT_NEAR(m.p1_img.x(), bar.x + 0.5 * (bar.width - 1), 0.3);
  EXPECT_NEAR(m.p1_img.y(), bar.y + 0.5 * (bar.height - 1), 0.3);

  // The same bar running off the top of the image: p1 = the visible part's midpoint, the unknown
  // hidden length as its σ along the bar (HandleImageOptions::measure_cut_bars) ...
  Drawn d2;
  const cv::Rect cut(300, 0, 8, 60);
  cv::rectangle(d2.img, cut, cv::Scalar(190, 190, 195), cv::FILLED);
  const HandleImageMeasurement c = MeasureHandleInImage(d2.img, d2.cam, Box2d{299.5, -0.5, 8, 60}, std::nullopt, d2.plane,
                                                        d2.g, std::nullopt, HandleKind::kBar, TurnSide::kAxisLeft, model);
  ASSERT_TRUE(c.ok) << c.reason;
  EXPECT_TRUE(c.cut_by_border);
  EXPECT_NEAR(c.p1_img.y(), 29.5, 0.5);
  const double visible_m = (*IntersectRayPlane(d2.cam.UnprojectToRay({303.5, 59.5}), d2.plane, 0.043) -
                            *IntersectRayPlane(d2.cam.UnprojectToRay({303.5, -0.5}), d2.plane, 0.043)).norm();
  const double sigma_px = (0.6 - visible_m) / (2.0 * std::sqrt(3.0)) * 60.0 / visible_m;
  EXPECT_NEAR(std::sqrt(c.p1_cov_px2(1, 1)), sigma_px, 0.05 * sigma_px);
  EXPECT_LT(c.p1_cov_px2(0, 0), 4.0);
  // ... or, with that off, no measurement and the reason.
  HandleImageOptions strict;
  strict.measure_cut_bars = false;
  const HandleImageMeasurement t = MeasureHandleInImage(d2.img, d2.cam, Box2d{299.5, -0.5, 8, 60}, std::nullopt, d2.plane,
                                                        d2.g, std::nullopt, HandleKind::kBar, TurnSide::kAxisLeft, model, strict);
  EXPECT_FALSE(t.ok);
  EXPECT_TRUE(t.truncated);
  EXPECT_NE(t.reason.find("truncated"), std::string::npos);

  // No colour contrast: a lever cannot be measured (box keypoints), a bar's box is its silhouette.
  Drawn d3;
  const HandleImageMeasurement lv = MeasureHandleInImage(d3.img, d3.cam, Box2d{299.5, 199.5, 60, 20}, std::nullopt, d3.plane,
                                                         d3.g, HandleKind::kLever, HandleKind::kLever, TurnSide::kAxisLeft, model);
  EXPECT_FALSE(lv.ok);
  EXPECT_FALSE(lv.truncated);
  EXPECT_NE(lv.reason.find("colour"), std::string::npos);
  const HandleImageMeasurement bx = MeasureHandleInImage(d3.img, d3.cam, box, std::nullopt, d3.plane, d3.g, HandleKind::kBar,
                                                         HandleKind::kBar, TurnSide::kAxisLeft, model);
  ASSERT_TRUE(bx.ok) << bx.reason;
  EXPECT_TRUE(bx.silhouette_is_box);
  EXPECT_NEAR(bx.p1_img.y(), bar.y + 0.5 * (bar.height - 1), 0.3);
}

TEST(HandleImage, SearchBeyondABoxThatCutsTheBarsEndsOff) {
  // A detector box a few pixels short of the bar at its ends: the silhouette is searched
  // search_grow_px beyond the box, keeping only what continues the handle past the box's edge (a
  // grey strip just beside the box is not the handle). Seeded bars, cuts and strips; control:
  // without the growth the midpoint moves by half the difference of the cuts.
  const KeypointModel model = Standoffs();
  std::mt19937 rng(4242);
  std::uniform_int_distribution<int> ux(150, 450), uy(100, 250), ul(40, 120), uw(6, 12), ucut(0, 3);
  HandleImageOptions box_only;
  box_only.search_grow_px = 0.0;
  ASSERT_GE(HandleImageOptions{}.search_grow_px, 3.0);
  int control_moved = 0;
  for (int trial = 0; trial < 20; ++trial) {
    Drawn d;
    const cv::Rect bar(ux(rng), uy(rng), uw(rng), ul(rng));
    int cut_top = ucut(rng), cut_bot = ucut(rng);
    if (cut_top == cut_bot) cut_bot = cut_top == 3 ? 1 : cut_top + 1;
    cv::rectangle(d.img, bar, cv::Scalar(190, 190, 195), cv::FILLED);
    const cv::Mat bar_alone = d.img.clone();  // for the control (the strip would sit in its door-colour ring)
    // Another surface 2 px right of the box, not touching the bar (a strip of 0.6 of its height,
    // large enough that the speck filter alone would keep it).
    cv::rectangle(d.img, cv::Rect(bar.x + bar.width + 2, bar.y + bar.height / 5, 3, 3 * bar.height / 5),
                  cv::Scalar(190, 190, 195), cv::FILLED);
    const Box2d box{bar.x - 0.5, bar.y - 0.5 + cut_top, double(bar.width), double(bar.height - cut_top - cut_bot)};
    const HandleImageMeasurement m = MeasureHandleInImage(d.img, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt,
                                                          HandleKind::kBar, TurnSide::kAxisLeft, model);
    ASSERT_TRUE(m.ok) << m.reason;
    EXPECT_EQ(m.kind, HandleKind::kBar);
    EXPECT_EQ(m.handle_px, bar.area()) << "trial " << trial;
    EXPECT_NEAR(m.p1_img.x(), bar.x + 0.5 * (bar.width - 1), 0.3) << "trial " << trial;
    EXPECT_NEAR(m.p1_img.y(), bar.y + 0.5 * (bar.height - 1), 0.3) << "trial " << trial;
    const HandleImageMeasurement c = MeasureHandleInImage(bar_alone, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt,
                                                          HandleKind::kBar, TurnSide::kAxisLeft, model, box_only);
    ASSERT_TRUE(c.ok) << c.reason;
    EXPECT_EQ(c.handle_px, bar.width * (bar.height - cut_top - cut_bot));
    const double shift = 0.5 * (cut_top - cut_bot);
    EXPECT_NEAR(c.p1_img.y() - (bar.y + 0.5 * (bar.height - 1)), shift, 0.3) << "trial " << trial;
    control_moved += std::abs(c.p1_img.y() - m.p1_img.y()) > 0.4;
  }
  EXPECT_EQ(control_moved, 20);
}

TEST(HandleImage, SearchPastTheBoxFollowsTheHandleNotTheCasingBesideIt) {
  // The lever of DrawnLeverRosetteAndSide, its tip (x = 384) touching a piece of casing beyond the
  // door's edge (another colour, x >= 385, rows 228-252, more than twice the arm's height), in a box
  // 2 px short of the tip:
  // past the box only runs continuing the arm join, so the casing adds at most one column of the
  // arm's rows and the free end stays thin (a lever, the rosette end on the left).
  Drawn d;
  const KeypointModel model = Standoffs();
  const cv::Scalar metal(170, 170, 175);
  cv::Mat lever = cv::Mat::zeros(d.img.size(), CV_8U);
  for (cv::Mat* m : {&d.img, &lever}) {
    const cv::Scalar c = m == &lever ? cv::Scalar(255) : metal;
    cv::circle(*m, cv::Point(320, 240), 14, c, cv::FILLED);
    cv::rectangle(*m, cv::Rect(315, 235, 70, 11), c, cv::FILLED);
  }
  cv::rectangle(d.img, cv::Rect(385, 228, 8, 25), cv::Scalar(120, 150, 160), cv::FILLED);
  const Box2d box{305.5, 225.5, 77, 30};  // right edge 382.5
  const HandleImageMeasurement m = MeasureHandleInImage(d.img, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt,
                                                        HandleKind::kLever, TurnSide::kAxisLeft, model);
  ASSERT_TRUE(m.ok) << m.reason;
  const int lever_px = cv::countNonZero(lever);
  EXPECT_GE(m.handle_px, lever_px);
  EXPECT_LE(m.handle_px, lever_px + 11);
  EXPECT_EQ(m.kind, HandleKind::kLever);
  ASSERT_TRUE(m.side_from_image);
  EXPECT_EQ(*m.side_from_image, TurnSide::kAxisLeft);
  EXPECT_NEAR(m.p1_img.x(), 320.0, 1.0);
  EXPECT_NEAR(m.p1_img.y(), 240.0, 0.6);
  // (Were every component reaching into the box kept, the casing's column x = 385 would join with
  // its 25 rows: handle_px = lever_px + 25, and a thick free end.)
}

TEST(HandleImage, DrawnLeverRosetteAndSide) {
  // A lever seen from the front at the image centre: rosette disc at (320, 240), arm to the right.
  Drawn d;
  const KeypointModel model = Standoffs();
  const cv::Scalar metal(170, 170, 175);
  cv::circle(d.img, cv::Point(320, 240), 14, metal, cv::FILLED);
  cv::rectangle(d.img, cv::Rect(315, 235, 70, 11), metal, cv::FILLED);  // arm rows 235-245, centre 240
  const Box2d box{305.5, 225.5, 80, 30};
  const HandleImageMeasurement m = MeasureHandleInImage(d.img, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt,
                                                        HandleKind::kLever, TurnSide::kAxisLeft, model);
  ASSERT_TRUE(m.ok) << m.reason;
  EXPECT_EQ(m.kind, HandleKind::kLever);
  ASSERT_TRUE(m.side_from_image);
  EXPECT_EQ(*m.side_from_image, TurnSide::kAxisLeft);  // the thick end (rosette) on the left
  // Frontal view near the principal point: p1 (6 cm out on the axis) projects onto the rosette
  // centre, at the arm's height.
  EXPECT_NEAR(m.p1_img.x(), 320.0, 1.0);
  EXPECT_NEAR(m.p1_img.y(), 240.0, 0.6);
  // The caller's side wrong (axis right): by default no arm at the left end, so not measured (the
  // pipeline falls back to the box keypoints); with turn_side_from_image the rosette end is used.
  const HandleImageMeasurement w = MeasureHandleInImage(d.img, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt,
                                                        HandleKind::kLever, TurnSide::kAxisRight, model);
  EXPECT_FALSE(w.ok);
  HandleImageOptions o;
  o.turn_side_from_image = true;
  const HandleImageMeasurement s = MeasureHandleInImage(d.img, d.cam, box, std::nullopt, d.plane, d.g, std::nullopt,
                                                        HandleKind::kLever, TurnSide::kAxisRight, model, o);
  ASSERT_TRUE(s.ok) << s.reason;
  EXPECT_NEAR(s.p1_img.x(), m.p1_img.x(), 1e-9);
  ASSERT_TRUE(s.p2_img);
  EXPECT_GT(s.p2_img->x(), 360.0);  // toward the free end (x = 384), 2 cm = 6 px short of it at 1.5 m
  EXPECT_LT(s.p2_img->x(), 384.0);
}

namespace {
// Laser inputs of a rendered frame with its truth boxes: the target handle and the target fronts.
// Returns the target handle's truth (nullptr when the frame has none).
const ObjectResult* TruthBoxInputs(const synth::SynthFrame& f, const synth::SynthRig& rig, FeatureInputs& in) {
  in.rig = &rig.rig;
  in.scan = f.scan;
  in.image_bgr = f.left.bgr;
  const ObjectResult* target = nullptr;
  for (const ObjectResult& t : *f.truth.objects) {
    if (t.class_name == "handle" && t.box && t.extra.value("target", false)) {
      HandleInput h;
      h.detection = Detection{"handle", 1.0, *t.box};
      in.handles.push_back(h);
      target = &t;
    } else if (t.class_name != "handle" && t.box && t.extra.value("target", false)) {
      in.fronts.push_back(Detection{t.class_name, 1.0, *t.box});
    }
  }
  return target;
}
}  // namespace

TEST(HandleImage, LaserPathOnRenderedFramesUsesTheSilhouette) {
  synth::SynthOptions o;
  o.frames = 8;
  o.seed = 321;
  o.scene.kind = synth::SceneKind::kCabinet;
  o.sensors = synth::ParseSensors("depth,laser");
  const synth::SynthRig rig = synth::MakeSynthRig(o);
  const KeypointModel model = Standoffs();
  int from_image = 0, measured = 0;
  std::vector<double> err_on, err_off;
  for (int i = 0; i < o.frames; ++i) {
    const synth::SynthFrame f = synth::RenderSynthFrame(o, rig, i);
    if (!f.truth.objects || !f.scan) continue;
    FeatureInputs in;
    const ObjectResult* target = TruthBoxInputs(f, rig, in);
    if (!target || in.handles.size() != 1) continue;
    FeatureOptions fo;
    fo.sensor = SensorMode::kLaser;
    const FrameFeatures on = ExtractFeatures(in, model, fo);
    fo.handle_from_image = false;
    const FrameFeatures off = ExtractFeatures(in, model, fo);
    const ObjectResult& a = on.objects[0];
    const ObjectResult& b = off.objects[0];
    EXPECT_EQ(a.status == "measured", b.status == "measured") << "frame " << i;
    if (a.status != "measured") continue;
    ++measured;
    from_image += a.extra.value("keypoints_from", "") == "handle_image";
    EXPECT_EQ(b.extra.value("keypoints_from", ""), "box");
    err_on.push_back((*a.p1 - *target->p1).norm());
    if (b.p1) err_off.push_back((*b.p1 - *target->p1).norm());
  }
  ASSERT_GE(measured, 3);
  EXPECT_GE(from_image, 1);
  double mean_on = 0, mean_off = 0;
  for (double e : err_on) mean_on += e / err_on.size();
  for (double e : err_off) mean_off += e / err_off.size();
  std::cout << measured << " laser frames, " << from_image << " from the silhouette: mean p1 error " << 1000 * mean_on
            << " mm (box keypoints " << 1000 * mean_off << " mm)\n";
  EXPECT_LT(mean_on, 0.03);
}

// Kind of door handles on the laser path with the knob-width line and the silhouette's lower end
// against the fixed width rule (rendered door scenes, synth seed 341: not a fitting seed, not
// the evaluation seed 5001).
TEST(HandleImage, LaserKindOfDoorHandles) {
  synth::SynthOptions o;
  o.frames = 30;
  o.seed = 341;
  o.scene.kind = synth::SceneKind::kDoor;
  o.sensors = synth::ParseSensors("depth,laser");
  const synth::SynthRig rig = synth::MakeSynthRig(o);
  const KeypointModel model = Standoffs();
  int n = 0, right_new = 0, right_old = 0, grown = 0;
  for (int i = 0; i < o.frames; ++i) {
    const synth::SynthFrame f = synth::RenderSynthFrame(o, rig, i);
    if (!f.truth.objects || !f.scan) continue;
    FeatureInputs in;
    const ObjectResult* target = TruthBoxInputs(f, rig, in);
    if (!target || in.handles.size() != 1 || target->type == "bar") continue;
    FeatureOptions fo;
    fo.sensor = SensorMode::kLaser;
    const FrameFeatures a = ExtractFeatures(in, model, fo);
    // A close kind call only ever adds the two-kind spread to the position covariance.
    fo.kind_ambiguity_weight = 0;
    const FrameFeatures a0 = ExtractFeatures(in, model, fo);
    if (a.objects[0].task_frame && a0.objects[0].task_frame) {
      const double tr = a.objects[0].task_frame->covariance->topLeftCorner<3, 3>().trace();
      const double tr0 = a0.objects[0].task_frame->covariance->topLeftCorner<3, 3>().trace();
      EXPECT_GE(tr, tr0 - 1e-12);
      grown += tr > tr0 + 1e-12;
      EXPECT_EQ(*a.objects[0].p1, *a0.objects[0].p1);
    }
    fo.kind_knob_line = false;
    fo.kind_image_min_tan = 0;
    const FrameFeatures b = ExtractFeatures(in, model, fo);
    if (a.objects[0].status != "measured" || b.objects[0].status != "measured") continue;
    ++n;
    right_new += a.objects[0].type == target->type;
    right_old += b.objects[0].type == target->type;
  }
  std::cout << n << " door handles measured by the laser: kind right " << right_new << " (fixed width rule " << right_old
            << "), " << grown << " close kind calls with the two-kind covariance\n";
  ASSERT_GE(n, 10);
  EXPECT_GE(right_new, right_old);
  EXPECT_GE(right_new, 0.85 * n);
}

}  // namespace
}  // namespace ajar::features
