// ExtractFeatures(): one frame from boxes to ajar/1 objects (depth, laser, auto, failures).
#include <gtest/gtest.h>

#include <random>

#include "ajar/features/pipeline.hpp"
#include "features_test_util.hpp"

namespace ajar::features {
namespace {

struct Scene {
  Rig rig;
  DoorPlane door{Eigen::Vector3d(0.3, 0, -1).normalized(), 1.6};
  cv::Mat depth;
  LaserScan scan;
  KeypointModel model;
  FeatureInputs in;
};

Scene MakeScene(std::mt19937_64& rng) {
  Scene s;
  s.rig.left = PinholeCamera{};
  Eigen::Isometry3d L = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  L.linear() = R;
  L.translation() = Eigen::Vector3d(-0.1, 0, 0.9);
  s.rig.laser_from_camera = L;
  s.rig.camera_height_m = 1.2;
  s.depth = test::PlaneDepth(s.rig.left, s.door.normal_in_cam, s.door.d_m, 1.4e-3, rng);
  // The same plane in the laser frame: n_L · x + c = 0.
  const Eigen::Vector3d nL = L.linear() * s.door.normal_in_cam;
  const Eigen::Vector3d pL = L * (-s.door.d_m * s.door.normal_in_cam);
  const Eigen::Vector2d n2 = nL.head<2>().normalized();
  s.scan = test::LineScan({{n2, -n2.dot(pL.head<2>())}}, 0.01, rng);
  KeypointParams p;
  p.alpha = 0.15, p.beta = 0.5, p.gamma = 0.8, p.offset_m = 0.06, p.sigma_offset_m = 0.005;
  s.model.params[HandleKind::kLever] = p;
  s.in.rig = &s.rig;
  HandleInput h;
  h.detection = Detection{"handle", 0.9, Box2d{380, 300, 60, 20}};
  s.in.handles = {h};
  s.in.fronts = {Detection{"door", 0.9, Box2d{150, -0.5, 300, 480}}};  // a door reaching below the image
  return s;
}

// A cabinet front cut by the bottom border cannot be checked against the scan plane (the scan
// may show a lower, closed drawer): the laser frame is kept with σ = unverified_front_sigma_m of
// plane offset along the viewing ray (variance σ² / cos² there) and extra.scan_plane_unverified.
// A room door reaching past the border, and the option at 0, keep the laser's own covariance.
TEST(Pipeline, LaserFrameOfAFrontNotCheckedAgainstTheScanPlaneGetsTheOffsetVariance) {
  std::mt19937_64 rng(9);
  Scene s = MakeScene(rng);
  s.in.scan = s.scan;
  FeatureOptions o;
  o.sensor = SensorMode::kLaser;
  auto run = [&](const std::string& front_class, double sigma) {
    FeatureInputs in = s.in;
    in.fronts = {Detection{front_class, 0.9, Box2d{150, 200, 300, 280.5}}};
    FeatureOptions oo = o;
    oo.laser.unverified_front_sigma_m = sigma;
    return ExtractFeatures(in, s.model, oo).objects.at(0);
  };
  const ObjectResult door = run("door", 0.07), door0 = run("door", 0.0), cab = run("cabinet_door", 0.07), off = run("cabinet_door", 0.0);
  for (const ObjectResult* r : {&door, &door0, &cab, &off}) {
    ASSERT_EQ(r->status, "measured") << r->reason.value_or("");
    ASSERT_TRUE(r->task_frame && r->task_frame->covariance);
  }
  EXPECT_TRUE(cab.extra.value("scan_plane_unverified", false));
  EXPECT_FALSE(door.extra.contains("scan_plane_unverified"));
  EXPECT_LT((*cab.p1 - *off.p1).norm(), 1e-12);  // the estimate itself is unchanged
  const Eigen::Vector3d r = cab.p1->normalized();
  const double cos_inc = std::abs(r.dot(*cab.v1));  // the laser's door normal
  auto along = [&](const ObjectResult& x) { return r.dot(x.task_frame->covariance->topLeftCorner<3, 3>() * r); };
  EXPECT_NEAR(along(cab) - along(off), 0.07 * 0.07 / (cos_inc * cos_inc), 1e-9);
  EXPECT_LT((*door.task_frame->covariance - *door0.task_frame->covariance).norm(), 1e-15);
  FeatureOptions bad = o;
  bad.laser.unverified_front_sigma_m = -0.1;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

TEST(Pipeline, DepthLaserAndAuto) {
  std::mt19937_64 rng(8);
  Scene s = MakeScene(rng);
  const Box2d box = s.in.handles[0].detection.box;
  // Handle in the right half of its door: axis at the right end, anticlockwise.
  const Eigen::Vector2d p1_img(box.x + 0.85 * box.w, box.y + 0.5 * box.h);
  const auto expected = IntersectRayPlane(s.rig.left.UnprojectToRay(p1_img), s.door, 0.06);
  ASSERT_TRUE(expected);

  s.in.depth_m = s.depth;
  FeatureOptions o;
  o.sensor = SensorMode::kDepth;
  FrameFeatures f = ExtractFeatures(s.in, s.model, o);
  ASSERT_EQ(f.objects.size(), 1u);
  const ObjectResult& d = f.objects[0];
  ASSERT_EQ(d.status, "measured") << d.reason.value_or("");
  EXPECT_EQ(d.source, "depth");
  EXPECT_EQ(d.turn, "anticlockwise");
  EXPECT_EQ(d.type, "lever");
  EXPECT_NEAR(d.p1_img->x(), p1_img.x(), 1e-9);
  EXPECT_LT((*d.p1 - *expected).norm(), 0.01);
  EXPECT_GT(d.v1->dot(s.door.normal_in_cam), std::cos(0.02));
  ASSERT_TRUE(d.p2);
  ASSERT_TRUE(d.task_frame && d.task_frame->covariance);
  const Eigen::Matrix3d Rf = d.task_frame->orientation.toRotationMatrix();
  EXPECT_GT(Rf.col(1).dot(Eigen::Vector3d(0, -1, 0)), 0.99);  // y up
  EXPECT_GT((*d.task_frame->covariance)(0, 0), 0.0);
  ASSERT_TRUE(f.door && f.door->plane);
  EXPECT_NEAR((*f.door->plane)[3], s.door.d_m, 0.02);

  s.in.depth_m = cv::Mat();
  s.in.scan = s.scan;
  o.sensor = SensorMode::kLaser;
  f = ExtractFeatures(s.in, s.model, o);
  const ObjectResult& l = f.objects[0];
  ASSERT_EQ(l.status, "measured") << l.reason.value_or("");
  EXPECT_EQ(l.source, "laser");
  EXPECT_LT((*l.p1 - *expected).norm(), 0.02);
  ASSERT_TRUE(f.door);
  EXPECT_TRUE(f.door->extra.contains("robot_distance_m"));

  // A front whose bottom edge is seen well above the scan plane (a wall cabinet): the scan shows
  // another surface at the handle's bearing, so no laser frame but a status and reason.
  {
    FeatureInputs wall = s.in;
    wall.fronts = {Detection{"cabinet_door", 0.9, Box2d{300, 150, 200, 180}}};
    const FrameFeatures w = ExtractFeatures(wall, s.model, o);
    EXPECT_EQ(w.objects[0].status, "lost");
    EXPECT_NE(w.objects[0].reason->find("does not reach the scan plane"), std::string::npos) << *w.objects[0].reason;
    EXPECT_FALSE(w.objects[0].p1);
    EXPECT_FALSE(w.objects[0].task_frame);
    // A detector's door box that stops 6 px short of the bottom border: taken as cut by the
    // border (LaserFusionOptions::front_border_margin_px), so the laser measures; without the
    // margin its bottom edge would count as the door's and lie above the scan plane.
    FeatureInputs short_box = s.in;
    short_box.fronts = {Detection{"door", 0.9, Box2d{150, -0.5, 300, 474}}};
    const FrameFeatures sb = ExtractFeatures(short_box, s.model, o);
    EXPECT_EQ(sb.objects[0].status, "measured") << sb.objects[0].reason.value_or("");
    FeatureOptions no_margin = o;
    no_margin.laser.front_border_margin_px = 0;
    const FrameFeatures sb0 = ExtractFeatures(short_box, s.model, no_margin);
    EXPECT_EQ(sb0.objects[0].status, "lost");
    // The same with the depth image: auto uses the depth and measures it.
    wall.depth_m = s.depth;
    FeatureOptions autoo = o;
    autoo.sensor = SensorMode::kAuto;
    const FrameFeatures a = ExtractFeatures(wall, s.model, autoo);
    EXPECT_EQ(a.objects[0].status, "measured") << a.objects[0].reason.value_or("");
    EXPECT_EQ(a.objects[0].source, "depth");
    // Klingbeil's raw Eq. 1 is available and agrees on a clean door line.
    FeatureOptions raw = o;
    raw.laser.psi_on_line = false;
    const FrameFeatures r = ExtractFeatures(s.in, s.model, raw);
    ASSERT_EQ(r.objects[0].status, "measured") << r.objects[0].reason.value_or("");
    EXPECT_LT((*r.objects[0].p1 - *l.p1).norm(), 0.02);
  }
  // A lever whose axis end is cut by the image border has no box p1 either.
  {
    FeatureInputs cut = s.in;
    cut.handles[0].detection.box = Box2d{600, 300, 39.5, 20};  // right end at the border, axis on the right
    const FrameFeatures c = ExtractFeatures(cut, s.model, o);
    EXPECT_EQ(c.objects[0].status, "lost");
    EXPECT_NE(c.objects[0].reason->find("image border"), std::string::npos) << c.objects[0].reason.value_or("");
  }

  // Auto: a hole in the depth mask falls back to the laser.
  s.in.depth_m = s.depth.clone();
  s.in.depth_m(cv::Rect(290, 180, 240, 220)).setTo(std::numeric_limits<float>::quiet_NaN());  // all masks
  o.sensor = SensorMode::kAuto;
  f = ExtractFeatures(s.in, s.model, o);
  EXPECT_EQ(f.objects[0].status, "measured");
  EXPECT_EQ(f.objects[0].source, "laser");
  for (const Box2d& m : PlaneMaskCandidates(box, s.in.fronts[0].box, 640, 480))
    EXPECT_GE(m.x, 290) << m.x << " " << m.y << " " << m.w << " " << m.h;

  // Depth only with the hole: lost, with the reason, and no made-up 3D values.
  o.sensor = SensorMode::kDepth;
  f = ExtractFeatures(s.in, s.model, o);
  EXPECT_EQ(f.objects[0].status, "lost");
  EXPECT_NE(f.objects[0].reason->find("glass"), std::string::npos);
  EXPECT_FALSE(f.objects[0].p1);
  EXPECT_FALSE(f.objects[0].task_frame);
  EXPECT_TRUE(f.objects[0].p1_img);
  EXPECT_FALSE(f.door);

  // A depth image whose handle pixels disagree with the plane above (handle 0.5 m nearer than
  // any plane would put it): no handle on the plane, and with the box keypoints every mask's
  // frame is rejected against the depth on the handle.
  s.in.depth_m = s.depth.clone();
  s.in.depth_m(cv::Rect(380, 300, 60, 20)).setTo(0.8f);
  f = ExtractFeatures(s.in, s.model, o);
  EXPECT_EQ(f.objects[0].status, "lost");
  EXPECT_NE(f.objects[0].reason->find("in front of the door plane"), std::string::npos) << *f.objects[0].reason;
  EXPECT_FALSE(f.objects[0].p1);
  o.handle_from_depth = false;
  f = ExtractFeatures(s.in, s.model, o);
  EXPECT_EQ(f.objects[0].status, "lost");
  EXPECT_NE(f.objects[0].reason->find("depth on the handle"), std::string::npos) << *f.objects[0].reason;
  o.handle_from_depth = true;

  s.in.scan.reset();
  s.in.depth_m = cv::Mat();
  o.sensor = SensorMode::kAuto;
  f = ExtractFeatures(s.in, s.model, o);
  EXPECT_EQ(f.objects[0].status, "lost");
  FeatureInputs none;
  EXPECT_THROW(ExtractFeatures(none, s.model, o), std::invalid_argument);
  EXPECT_THROW(ParseSensorMode("sonar"), std::invalid_argument);
  // A depth or colour image of another size than the rig's left camera is an error, not a lost handle.
  FeatureInputs small = s.in;
  small.depth_m = cv::Mat(240, 320, CV_32FC1, cv::Scalar(1.5f));
  try {
    ExtractFeatures(small, s.model, o);
    ADD_FAILURE() << "a 320x240 depth image with a 640x480 rig must throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("depth image is 320x240 but the rig's left camera is 640x480"), std::string::npos) << e.what();
  }
  small.depth_m = cv::Mat();
  small.image_bgr = cv::Mat(480, 641, CV_8UC3, cv::Scalar::all(100));
  EXPECT_THROW(ExtractFeatures(small, s.model, o), std::invalid_argument);
}

}  // namespace
}  // namespace ajar::features
