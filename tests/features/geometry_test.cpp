// Door plane, depth plane fusion (KMR iiwa §II-D) and laser fusion (Klingbeil Eq. 1): seeded
// property tests on hand-made geometry, and covariance consistency.
#include <gtest/gtest.h>

#include <random>

#include "ajar/features/depth_plane.hpp"
#include "ajar/features/door_plane.hpp"
#include "ajar/features/laser_fusion.hpp"
#include "features_test_util.hpp"

namespace ajar::features {
namespace {

// A random door plane in front of a level camera: distance 0.7–2.5 m, yaw ±40°.
std::pair<Eigen::Vector3d, double> RandomDoor(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(0, 1);
  const double yaw = (U(rng) - 0.5) * 1.4, dist = 0.7 + 1.8 * U(rng);
  const Eigen::Vector3d n(std::sin(yaw), 0, -std::cos(yaw));  // toward the camera
  return {n, dist};                                           // n·p + dist = 0 passes at distance dist
}

TEST(DoorPlane, LeastSquaresPropertyAndCovariance) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> N(0, 1);
  int inside = 0;
  for (int trial = 0; trial < 100; ++trial) {
    auto [n, d] = RandomDoor(rng);
    const DoorPlane truth{n, d};
    const auto [t1, t2] = truth.Tangents();
    Eigen::Matrix3Xd pts(3, 200);
    const Eigen::Vector3d c = -d * n;
    for (int i = 0; i < 200; ++i) pts.col(i) = c + 0.15 * N(rng) * t1 + 0.2 * N(rng) * t2 + 0.003 * N(rng) * n;
    const auto fit = FitPlaneLeastSquares(pts);
    ASSERT_TRUE(fit);
    EXPECT_GT(fit->normal_in_cam.dot(n), std::cos(0.02));
    EXPECT_NEAR(fit->d_m, d, 0.01);
    EXPECT_NEAR(fit->rms_m, 0.003, 0.001);
    // Error in the fit's tangent parameters against its covariance: chi² (3 dof) < 7.81 for ~95 %.
    const auto [f1, f2] = fit->Tangents();
    const Eigen::Vector3d dn = n - fit->normal_in_cam;
    const Eigen::Vector3d e(dn.dot(f1), dn.dot(f2), d - fit->d_m);
    inside += e.dot(fit->cov.inverse() * e) < 7.81;
  }
  EXPECT_GE(inside, 85);
  EXPECT_LE(inside, 100);
  Eigen::Matrix3Xd line(3, 3);
  line << 0, 1, 2, 0, 1, 2, 1, 1, 1;
  EXPECT_FALSE(FitPlaneLeastSquares(line));
}

TEST(DoorPlane, RayIntersectionAndFrame) {
  const DoorPlane p{Eigen::Vector3d(0, 0, -1), 2.0};
  const auto hit = IntersectRayPlane(Eigen::Vector3d(0.1, 0, 1).normalized(), p, 0.05);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->z(), 1.95, 1e-12);
  EXPECT_NEAR(hit->x(), 0.195, 1e-12);
  EXPECT_FALSE(IntersectRayPlane(Eigen::Vector3d(1, 0, 0), p));
  EXPECT_FALSE(IntersectRayPlane(Eigen::Vector3d(0, 0, -1), p));
  const auto R = HandleFrameRotation(p.normal_in_cam, Eigen::Vector3d(0, 1, 0));
  ASSERT_TRUE(R);
  EXPECT_TRUE(R->col(1).isApprox(Eigen::Vector3d(0, -1, 0)));  // y up = −y_cam
  EXPECT_TRUE(R->col(0).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_NEAR(R->determinant(), 1.0, 1e-12);
  EXPECT_FALSE(HandleFrameRotation(Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 1, 0)));
}

TEST(DoorPlane, TaskFrameCovarianceMatchesMonteCarlo) {
  PinholeCamera cam;
  TaskFrameInputs in;
  in.p1_img = {400, 260};
  in.p1_cov_px2 = Eigen::Vector2d(4.0, 2.0).asDiagonal();
  in.plane = DoorPlane{Eigen::Vector3d(0.2, 0, -1).normalized(), 1.5};
  in.plane.cov = Eigen::Vector3d(1e-4, 2e-4, 4e-6).asDiagonal();
  in.offset_m = 0.06;
  in.offset_sigma_m = 0.005;
  const auto pose = ComputeTaskFrame(cam, in);
  ASSERT_TRUE(pose && pose->covariance);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> N(0, 1);
  Eigen::Matrix3d emp = Eigen::Matrix3d::Zero();
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    TaskFrameInputs s = in;
    s.p1_img += Eigen::Vector2d(2.0 * N(rng), std::sqrt(2.0) * N(rng));
    s.plane = in.plane.Perturbed(Eigen::Vector3d(0.01 * N(rng), std::sqrt(2e-4) * N(rng), 0.002 * N(rng)));
    s.offset_m += 0.005 * N(rng);
    s.offset_sigma_m = 0, s.p1_cov_px2.setZero(), s.plane.cov.setZero();
    const auto q = ComputeTaskFrame(cam, s);
    ASSERT_TRUE(q);
    const Eigen::Vector3d e = q->position - pose->position;
    emp += e * e.transpose() / n;
  }
  const Eigen::Matrix3d pred = pose->covariance->topLeftCorner<3, 3>();
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::sqrt(emp(k, k)), std::sqrt(pred(k, k)), 0.1 * std::sqrt(pred(k, k)) + 1e-4);
}

TEST(DepthPlane, MaskGeometry) {
  DepthPlaneOptions o;
  o.min_mask_px = 1;  // the KMR iiwa ratios alone
  const Box2d m = PlaneMaskAboveBox({100, 200, 60, 20}, 640, 480, o);
  EXPECT_DOUBLE_EQ(m.w, 30);
  EXPECT_DOUBLE_EQ(m.h, 40);
  EXPECT_DOUBLE_EQ(m.x, 115);
  EXPECT_DOUBLE_EQ(m.y, 160);
  EXPECT_DOUBLE_EQ(PlaneMaskAboveBox({100, -0.5, 60, 20}, 640, 480).Area(), 0.0);
  // Vertical bar: the mask turns 90° and sits beside the bar, toward the front's centre.
  const Box2d bar{300, 200, 10, 80};
  const Box2d side = PlaneMaskForHandle(bar, Box2d{200, 100, 120, 300}, 640, 480, o);
  EXPECT_LT(side.x + side.w, 300.0);
  EXPECT_DOUBLE_EQ(side.w, 20);
  EXPECT_DOUBLE_EQ(side.h, 40);
  // Clipped to the front box.
  const Box2d clipped = PlaneMaskForHandle({100, 200, 60, 20}, Box2d{90, 180, 100, 100}, 640, 480, o);
  EXPECT_DOUBLE_EQ(PlaneMaskAboveBox({100, 200, 20, 10}, 640, 480).w, 36.0);  // default smallest side
  EXPECT_DOUBLE_EQ(clipped.y, 182);
  EXPECT_DOUBLE_EQ(clipped.h, 18);
}

TEST(DepthPlane, RecoversRandomPlanes) {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> U(0, 1);
  PinholeCamera cam;
  cam.width = 320, cam.height = 240, cam.cx = 159.5, cam.cy = 119.5, cam.fx = cam.fy = 262.5;
  for (int trial = 0; trial < 100; ++trial) {
    auto [n, d] = RandomDoor(rng);
    const cv::Mat depth = test::PlaneDepth(cam, n, d, 1.4e-3, rng);
    const Box2d box{40 + 200 * U(rng), 100 + 100 * U(rng), 30, 10};
    const DepthPlaneFit fit = FitDoorPlaneFromDepth(depth, cam, box);
    ASSERT_TRUE(fit.ok) << fit.reason;
    const double sigma = 1.4e-3 * d * d;
    EXPECT_GT(fit.plane.normal_in_cam.dot(n), std::cos(0.05 + 10 * sigma)) << trial;
    // The plane where it matters: along the ray through the box centre (d itself is far from the mask).
    const Eigen::Vector3d ray = cam.UnprojectToRay(box.Centre());
    const auto hit = IntersectRayPlane(ray, fit.plane), hit_true = IntersectRayPlane(ray, DoorPlane{n, d});
    ASSERT_TRUE(hit && hit_true);
    EXPECT_LT((*hit - *hit_true).norm(), 0.002 + 3 * sigma) << trial;
    EXPECT_GE(fit.plane.inliers, 100);
  }
}

TEST(DepthPlane, RefineOnTheFrontAroundTheHandle) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> U(0, 1);
  const PinholeCamera cam;
  for (int trial = 0; trial < 30; ++trial) {
    auto [n, d] = RandomDoor(rng);
    cv::Mat depth = test::PlaneDepth(cam, n, d, 1.4e-3, rng);
    const Box2d box{200 + 200 * U(rng), 180 + 100 * U(rng), 30, 12};
    // A handle-like bump 6 cm out inside the box must not pull the plane.
    for (int v = static_cast<int>(box.y); v < box.y + box.h; ++v)
      for (int u = static_cast<int>(box.x); u < box.x + box.w; ++u)
        depth.at<float>(v, u) = static_cast<float>(IntersectRayPlane(cam.UnprojectToRay({u, v}), DoorPlane{n, d}, 0.06)->z());
    // Start from the true plane tilted by 0.4° and moved by 1 mm (a small mask's fit, within the
    // inlier threshold near the handle).
    DoorPlane start{n, d};
    start = start.Perturbed(Eigen::Vector3d(0.007, 0.0, 0.001));
    const Box2d region{box.x - 60, box.y - 60, box.w + 120, box.h + 120};
    const auto r = RefineDoorPlane(depth, cam, start, region, Box2d{box.x - 2, box.y - 2, box.w + 4, box.h + 4});
    ASSERT_TRUE(r) << trial;
    const double sigma = 1.4e-3 * d * d;
    EXPECT_GT(r->normal_in_cam.dot(n), std::cos(0.0035 + sigma)) << trial;  // better than the 0.4° start
    const Eigen::Vector3d ray = cam.UnprojectToRay(box.Centre());
    EXPECT_LT((*IntersectRayPlane(ray, *r) - *IntersectRayPlane(ray, DoorPlane{n, d})).norm(), 0.001 + sigma) << trial;
    EXPECT_GT(r->cov(0, 0), 0.0);
  }
  // A region without depth: nothing to refine on.
  std::mt19937_64 rng2(1);
  cv::Mat holes = test::PlaneDepth(cam, Eigen::Vector3d(0, 0, -1), 1.5, 0.0, rng2);
  holes.setTo(std::numeric_limits<float>::quiet_NaN());
  EXPECT_FALSE(RefineDoorPlane(holes, cam, DoorPlane{Eigen::Vector3d(0, 0, -1), 1.5}, Box2d{100, 100, 50, 50}, Box2d{}));
}

TEST(DepthPlane, GlassAndHolesAreReported) {
  std::mt19937_64 rng(2);
  PinholeCamera cam;
  cv::Mat depth = test::PlaneDepth(cam, Eigen::Vector3d(0, 0, -1), 1.5, 1e-3, rng);
  const Box2d box{300, 300, 60, 20};
  depth(cv::Rect(300, 200, 80, 100)).setTo(std::numeric_limits<float>::quiet_NaN());
  const DepthPlaneFit fit = FitDoorPlaneFromDepth(depth, cam, box);
  EXPECT_FALSE(fit.ok);
  EXPECT_NE(fit.reason.find("glass"), std::string::npos) << fit.reason;
  EXPECT_THROW(FitDoorPlaneFromDepth(cv::Mat(480, 640, CV_8UC1), cam, box), std::invalid_argument);
  // Three planes 5 cm apart, interleaved: RANSAC keeps one but it has too few inliers.
  cv::Mat steps = test::PlaneDepth(cam, Eigen::Vector3d(0, 0, -1), 1.5, 0.0, rng);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) steps.at<float>(v, u) += 0.05f * static_cast<float>((u + v) % 3);
  const DepthPlaneFit f2 = FitDoorPlaneFromDepth(steps, cam, box);
  EXPECT_FALSE(f2.ok);
  EXPECT_NE(f2.reason.find("inliers"), std::string::npos) << f2.reason;
}

TEST(LaserLine, RansacRejectsClutter) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> N(0, 0.01);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 60; ++i) pts.emplace_back(1.5 + N(rng), 0.02 * i - 0.6);
  for (int i = 0; i < 30; ++i) pts.emplace_back(1.0 + 0.3 * U(rng), U(rng));
  const LineFit2d f = FitLineRansac(pts);
  ASSERT_TRUE(f.ok);
  EXPECT_GT(std::abs(f.normal.x()), 0.99);
  EXPECT_NEAR(f.point.x(), 1.5, 0.01);
  EXPECT_GE(f.inliers.size(), 55u);
  EXPECT_FALSE(FitLineRansac({{0, 0}, {1, 1}}).ok);
}

TEST(LaserFusion, Eq1RecoversRayDoorIntersection) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> U(0, 1);
  // Laser 0.9 m below and 0.1 m ahead of a level camera; laser axes x fwd, y left, z up.
  Eigen::Isometry3d laser_from_camera = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // camera z → laser x, camera x → −laser y, camera y → −laser z
  laser_from_camera.linear() = R;
  laser_from_camera.translation() = Eigen::Vector3d(-0.1, 0, 0.9);
  const Eigen::Vector3d g(0, 1, 0);
  int within_2cm = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const double yaw = (U(rng) - 0.5) * 1.0, dist = 0.8 + 1.5 * U(rng);
    const Eigen::Vector2d n2(-std::cos(yaw), -std::sin(yaw));  // door normal toward the laser
    std::vector<std::pair<Eigen::Vector2d, double>> lines = {{n2, dist}};
    const LaserScan scan = test::LineScan(lines, 0.01, rng);
    const auto pts = scan.PointsInLaser();
    // The door plane in the camera frame and a handle keypoint ray hitting it (offset 6 cm).
    const Eigen::Isometry3d camera_from_laser = laser_from_camera.inverse();
    DoorPlane truth;
    truth.normal_in_cam = camera_from_laser.linear() * Eigen::Vector3d(n2.x(), n2.y(), 0);
    truth.d_m = -truth.normal_in_cam.dot(camera_from_laser * Eigen::Vector3d(-dist * n2.x(), -dist * n2.y(), 0));
    const Eigen::Vector3d ray = Eigen::Vector3d(0.3 * (U(rng) - 0.5), 0.1 + 0.2 * U(rng), 1).normalized();
    const auto p_true = IntersectRayPlane(ray, truth, 0.06);
    ASSERT_TRUE(p_true);
    const LaserDoor door = FitDoorFromScan(pts, laser_from_camera, ray, g);
    ASSERT_TRUE(door.ok) << door.reason;
    EXPECT_GT(door.plane.normal_in_cam.dot(truth.normal_in_cam), std::cos(0.05));
    EXPECT_NEAR(door.distance_m, dist, 0.02);
    EXPECT_NEAR(door.angle_rad, yaw, 0.05);
    const LaserPoint p = FuseRayWithScan(ray, pts, door, laser_from_camera, 0.06);
    ASSERT_TRUE(p.ok) << p.reason;
    EXPECT_GE(p.psi_points, 3);
    EXPECT_LT((p.p_in_cam - *p_true).norm(), 5 * p.sigma_t_m + 0.01) << trial;
    within_2cm += (p.p_in_cam - *p_true).norm() < 0.02;
  }
  EXPECT_GE(within_2cm, 95);
  // No scan points near the ray.
  const LaserDoor none = FitDoorFromScan({{-1, 5}, {-1, 6}}, laser_from_camera, Eigen::Vector3d(0, 0, 1), g);
  EXPECT_FALSE(none.ok);
  EXPECT_FALSE(none.reason.empty());
}

}  // namespace
}  // namespace ajar::features
