// Stereo line-plane door axis (ARMAR §III-B): matching, refinement, N_p with standoff (seeded).
#include "ajar/stereo/door_axis.hpp"

#include <gtest/gtest.h>

#include "test_util.hpp"

#include <opencv2/imgproc.hpp>
#include <random>

namespace ajar::stereo {
namespace {

LineSegment2d Project(const PinholeCamera& cam, const Eigen::Isometry3d& T, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  LineSegment2d s;
  s.a = *cam.Project(T * a);
  s.b = *cam.Project(T * b);
  return s;
}

TEST(DoorAxis, RefinementOverPairsReducesNoise) {
  std::mt19937 rng(41);
  std::normal_distribution<double> px(0.0, 0.3);
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d up(0, -1, 0);
  const Eigen::Vector3d P(-0.4, 0.0, 1.5);
  std::vector<AxisObservation> obs;
  double single_err = 0;
  for (int k = 0; k < 8; ++k) {
    AxisObservation o;
    o.left = Project(rig.left, Eigen::Isometry3d::Identity(), P - 0.8 * up, P + 0.6 * up);
    o.right = Project(*rig.right, *rig.right_from_left, P - 0.8 * up, P + 0.6 * up);
    for (auto* s : {&o.left, &o.right}) {
      s->a += Eigen::Vector2d(px(rng), px(rng));
      s->b += Eigen::Vector2d(px(rng), px(rng));
    }
    const auto pl = PlaneFromImageLine(rig.left, Eigen::Isometry3d::Identity(), o.left.a, o.left.b);
    const auto pr = PlaneFromImageLine(*rig.right, *rig.right_from_left, o.right.a, o.right.b);
    const auto l = IntersectPlanes(*pl, *pr);
    single_err += LineDistanceAt(*l, Line3d{P, up}, P) / 8;
    obs.push_back(o);
  }
  const auto pl = PlaneFromImageLine(rig.left, Eigen::Isometry3d::Identity(), obs[0].left.a, obs[0].left.b);
  const auto pr = PlaneFromImageLine(*rig.right, *rig.right_from_left, obs[0].right.a, obs[0].right.b);
  const Line3d init = *IntersectPlanes(*pl, *pr);
  const Line3d refined = RefineAxisOverPairs(rig, obs, init);
  EXPECT_LT(LineAngle(refined.direction, up), 0.01);
  EXPECT_LT(LineDistanceAt(refined, Line3d{P, up}, P), single_err);
  EXPECT_LT(LineDistanceAt(refined, Line3d{P, up}, P), 0.01);
}

TEST(DoorAxis, StandoffCorrectedNormalIsTheFaceNormal) {
  // Closed door in the plane z = 2, hinge at x = -0.5; the handle 6 cm proud toward the camera.
  const Line3d axis{Eigen::Vector3d(-0.5, 0, 2.0), Eigen::Vector3d(0, -1, 0)};
  const Eigen::Vector3d ip(0.3, 0.1, 2.0 - 0.06);
  const auto raw = DoorNormalAtHandle(axis, ip, 0.0);
  const auto fixed = DoorNormalAtHandle(axis, ip, 0.06);
  ASSERT_TRUE(raw && fixed);
  EXPECT_GT(std::acos(-raw->z()), 0.05);  // Eq. 4 at the proud I_p tilts by atan(0.06/0.8)
  EXPECT_LT(std::acos(std::min(1.0, -fixed->z())), 1e-3);
}

TEST(DoorAxis, FindsTheHingeEdgeInDrawnStereoImages) {
  const Rig rig = test::StereoTestRig();
  // A door leaf (light) on a darker wall: hinge edge at x = -0.45 m, latch edge at +0.35 m, z = 1.5 m.
  auto draw = [&](const PinholeCamera& cam, const Eigen::Isometry3d& T) {
    cv::Mat img(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
    std::vector<cv::Point> poly;
    for (const Eigen::Vector3d& X : {Eigen::Vector3d(-0.45, -1.0, 1.5), Eigen::Vector3d(0.35, -1.0, 1.5),
                                     Eigen::Vector3d(0.35, 1.0, 1.5), Eigen::Vector3d(-0.45, 1.0, 1.5)}) {
      const Eigen::Vector2d p = *cam.Project(T * X);
      poly.emplace_back(cvRound(p.x() * 16), cvRound(p.y() * 16));
    }
    cv::fillConvexPoly(img, poly, cv::Scalar(200, 210, 220), cv::LINE_AA, 4);
    return img;
  };
  const cv::Mat l = draw(rig.left, Eigen::Isometry3d::Identity()), r = draw(*rig.right, *rig.right_from_left);
  HandleObservation h;
  h.ip = Eigen::Vector3d(0.28, 0.1, 1.44);
  h.ip_img = *rig.left.Project(h.ip);
  h.exclusion_radius_px = 20;
  DoorAxisOptions o;
  o.hinge = HingeSide::kAuto;
  const DoorAxis a = EstimateDoorAxis(rig, l, r, h, o);
  ASSERT_TRUE(a.ok) << a.reason;
  EXPECT_EQ(a.hinge_side, "left");
  EXPECT_LT(LineAngle(a.axis.direction, Eigen::Vector3d(0, -1, 0)), 0.0175);
  EXPECT_GT(a.axis.direction.dot(Eigen::Vector3d(0, -1, 0)), 0.0);  // up
  EXPECT_LT(LineDistanceAt(a.axis, Line3d{Eigen::Vector3d(-0.45, 0, 1.5), Eigen::Vector3d(0, 1, 0)}, a.axis.point), 0.02);
  ASSERT_TRUE(a.normal_at_handle);
  EXPECT_LT(std::acos(std::min(1.0, -a.normal_at_handle->z())), 0.03);
  EXPECT_THROW(ParseHingeSide("up"), std::invalid_argument);
}

}  // namespace
}  // namespace ajar::stereo
