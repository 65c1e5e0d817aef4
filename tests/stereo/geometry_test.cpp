// Property tests of the ARMAR §III-B line-plane geometry (seeded random poses).
#include "ajar/stereo/geometry.hpp"

#include <gtest/gtest.h>

#include "test_util.hpp"

#include <iostream>
#include <random>

namespace ajar::stereo {
namespace {

Eigen::Vector3d RandomPoint(std::mt19937& rng) {
  std::uniform_real_distribution<double> xy(-0.8, 0.8), z(0.8, 3.0);
  return {xy(rng), xy(rng), z(rng)};
}

TEST(Geometry, TriangulateStereoRecoversPoints) {
  std::mt19937 rng(11);
  const Rig rig = test::StereoTestRig();
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d X = RandomPoint(rng);
    const auto l = rig.left.Project(X);
    const auto r = rig.right->Project(*rig.right_from_left * X);
    ASSERT_TRUE(l && r);
    const auto Y = TriangulateStereo(rig, *l, *r);
    ASSERT_TRUE(Y);
    EXPECT_LT((*Y - X).norm(), 1e-9);
  }
}

TEST(Geometry, LinePlanesIntersectToTheTrue3dLine) {
  std::mt19937 rng(12);
  const Rig rig = test::StereoTestRig();
  std::normal_distribution<double> g;
  int tested = 0;
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d A = RandomPoint(rng);
    Eigen::Vector3d d(g(rng), g(rng), 0.3 * g(rng));
    d.normalize();
    if (std::abs(d.x()) > 0.95) continue;  // parallel to the baseline: planes coincide
    const Eigen::Vector3d B = A + 0.4 * d;
    const auto la = rig.left.Project(A), lb = rig.left.Project(B);
    const auto ra = rig.right->Project(*rig.right_from_left * A), rb = rig.right->Project(*rig.right_from_left * B);
    ASSERT_TRUE(la && lb && ra && rb);
    const auto pl = PlaneFromImageLine(rig.left, Eigen::Isometry3d::Identity(), *la, *lb);
    const auto pr = PlaneFromImageLine(*rig.right, *rig.right_from_left, *ra, *rb);
    ASSERT_TRUE(pl && pr);
    // Both planes contain A and B (Hessian form, unit normal).
    EXPECT_NEAR(pl->head<3>().norm(), 1.0, 1e-12);
    EXPECT_NEAR(pl->head<3>().dot(A) + (*pl)[3], 0.0, 1e-9);
    EXPECT_NEAR(pr->head<3>().dot(B) + (*pr)[3], 0.0, 1e-9);
    const auto line = IntersectPlanes(*pl, *pr);
    ASSERT_TRUE(line);
    EXPECT_LT(LineAngle(line->direction, d), 1e-7);
    Line3d truth{A, d};
    EXPECT_LT(LineDistanceAt(*line, truth, A), 1e-7);
    ++tested;
  }
  EXPECT_GT(tested, 50);
}

TEST(Geometry, ParallelPlanesGiveNoLine) {
  EXPECT_FALSE(IntersectPlanes(Eigen::Vector4d(0, 0, 1, 1), Eigen::Vector4d(0, 0, 2, 5)));
}

TEST(Geometry, ImageLineIntersection) {
  const auto x = IntersectImageLines({0, 0}, {2, 2}, {0, 2}, {2, 0});
  ASSERT_TRUE(x);
  EXPECT_NEAR(x->x(), 1.0, 1e-12);
  EXPECT_NEAR(x->y(), 1.0, 1e-12);
  EXPECT_FALSE(IntersectImageLines({0, 0}, {1, 0}, {0, 1}, {1, 1}));
}

TEST(Geometry, EpipolarDistanceIsZeroForTrueMatches) {
  std::mt19937 rng(13);
  Rig rig = test::StereoTestRig();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(-0.1, 0.01, 0.005);
  rig.right_from_left = T;
  const Eigen::Matrix3d F = FundamentalMatrix(rig);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d X = RandomPoint(rng);
    const auto l = rig.left.Project(X);
    const auto r = rig.right->Project(T * X);
    EXPECT_LT(EpipolarDistancePx(F, *l, *r), 1e-6);
    EXPECT_GT(EpipolarDistancePx(F, *l, *r + Eigen::Vector2d(0, 5)), 3.0);
  }
}

// ARMAR Eq. 4 on a closed door: the normal is the door normal, toward the camera.
TEST(Geometry, NormalAtHandleEq4) {
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> ang(-1.2, 1.2), w(0.5, 0.9);
  for (int i = 0; i < 100; ++i) {
    // Door plane through the hinge at x = -0.4, z = 2, rotated by yaw about the vertical axis.
    const double yaw = ang(rng);
    const Eigen::Vector3d up(0, -1, 0);
    const Eigen::Vector3d hinge(-0.4, 0.3, 2.0);
    const Eigen::Vector3d along = Eigen::AngleAxisd(yaw, up) * Eigen::Vector3d(1, 0, 0);
    const Eigen::Vector3d ip = hinge + w(rng) * along + Eigen::Vector3d(0, -0.5, 0);
    Eigen::Vector3d truth = along.cross(up).normalized();
    if (truth.dot(-ip) < 0) truth = -truth;
    const auto np = NormalAtHandle(Line3d{hinge, up}, ip);
    ASSERT_TRUE(np);
    EXPECT_LT((*np - truth).norm(), 1e-9);
    // Raw Eq. 4 (no orientation) equals ± the same vector.
    const auto raw = NormalAtHandle(Line3d{hinge, up}, ip, std::nullopt);
    EXPECT_NEAR(std::abs(raw->dot(truth)), 1.0, 1e-9);
  }
  EXPECT_FALSE(NormalAtHandle(Line3d{Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY()}, Eigen::Vector3d(0, 2, 0)));
}

TEST(Geometry, ArmarTaskFrameIsRightHanded) {
  const auto T = ArmarTaskFrame({0.1, 0.2, 1.0}, {0, 0, -1}, {1, 0.05, 0.1});
  ASSERT_TRUE(T);
  const Eigen::Matrix3d R = T->linear();
  EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_LT((R.col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  EXPECT_GT(R.col(0).x(), 0.99);
  EXPECT_FALSE(ArmarTaskFrame({0, 0, 1}, {0, 0, 1}, {0, 0, 2}));
}

// Seeded property: for random round bars (radius 6–12 mm, 12 cm long, 0.5–2 m away on the optical
// axis, any orientation whose end face reaches along the image direction, |v·a| >= 0.3), the
// silhouette extreme of the end (found by brute force over the end face's rim in the pinhole
// image) is moved toward the axis end: residual below a quarter of the uncorrected error r (the
// formula is an approximation; see its declaration).
TEST(Geometry, BarAxisEndFromRimRecoversTheAxisEnd) {
  std::mt19937 rng(606);
  std::uniform_real_distribution<double> u(-1.0, 1.0), ur(0.006, 0.012), uz(0.5, 2.0);
  const double L = 0.12;
  int tested = 0;
  double worst = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Eigen::Vector3d tip(0.0, 0.0, uz(rng));
    Eigen::Vector3d a(u(rng), u(rng), u(rng));
    if (a.norm() < 0.1) continue;
    a.normalize();
    const Eigen::Vector3d v = tip.normalized();
    if (std::abs(v.dot(a)) > std::cos(20.0 * M_PI / 180.0) || std::abs(v.dot(a)) < 0.3) continue;
    const double r = ur(rng);
    const Eigen::Vector3d other = tip - L * a;
    const Eigen::Vector3d e1 = a.unitOrthogonal(), e2 = a.cross(e1);
    auto proj = [](const Eigen::Vector3d& p) { return Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()); };
    const Eigen::Vector2d dimg = (proj(tip) - proj(other)).normalized();
    Eigen::Vector3d best = tip;
    double best_s = -1e9;
    for (int k = 0; k < 3600; ++k) {
      const double th = 2 * M_PI * k / 3600.0;
      const Eigen::Vector3d p = tip + r * (std::cos(th) * e1 + std::sin(th) * e2);
      const double s = proj(p).dot(dimg);
      if (s > best_s) best_s = s, best = p;
    }
    EXPECT_NEAR((best - tip).norm(), r, 1e-9);  // the silhouette point is on the rim
    const Eigen::Vector3d est = BarAxisEndFromRim(other, best, r, Eigen::Vector3d::Zero());
    const double across = L * std::sqrt(1.0 - v.dot(a) * v.dot(a));
    EXPECT_LT((est - tip).norm(), 0.25 * r) << "trial " << trial << " across " << across;
    worst = std::max(worst, (est - tip).norm() / r);
    ++tested;
  }
  EXPECT_GT(tested, 100);
  std::cout << "BarAxisEndFromRim: " << tested << " bars, worst residual " << worst << " r (uncorrected: r)\n";
  // Across the viewing ray: moved away from the viewer by r; r = 0: unchanged.
  EXPECT_LT((BarAxisEndFromRim(Eigen::Vector3d(0.1, 0, 1), Eigen::Vector3d(0, 0, 1), 0.01, Eigen::Vector3d::Zero()) -
             Eigen::Vector3d(0, 0, 1.01)).norm(), 1e-12);
  EXPECT_EQ(BarAxisEndFromRim(Eigen::Vector3d(0.1, 0, 1.1), Eigen::Vector3d(0, 0, 1), 0.0, Eigen::Vector3d::Zero()),
            Eigen::Vector3d(0, 0, 1));
}

TEST(Geometry, ApertureAngle) {
  EXPECT_NEAR(ApertureAngle({0, 0, -1}, {0, 0, -1}), 0.0, 1e-12);
  EXPECT_NEAR(ApertureAngle({std::sin(0.5), 0, -std::cos(0.5)}, {0, 0, -1}), 0.5, 1e-12);
}

}  // namespace
}  // namespace ajar::stereo
