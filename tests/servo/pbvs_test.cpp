// PBVS error (t, θu), Romeo Eq. 7–8 (seeded random poses).
#include "ajar/servo/pbvs.hpp"

#include <gtest/gtest.h>

#include <random>

namespace ajar::servo {
namespace {

Eigen::Isometry3d RandomPose(std::mt19937& rng, double max_angle = 3.1) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> a(0.0, max_angle);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(a(rng), Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(g(rng), g(rng), g(rng));
  return T;
}

TEST(Pbvs, ThetaURoundTrips) {
  std::mt19937 rng(21);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Isometry3d T = RandomPose(rng);
    const Eigen::Vector3d tu = ThetaU(T.linear());
    EXPECT_LE(tu.norm(), M_PI + 1e-12);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(tu.norm(), tu.normalized()).toRotationMatrix();
    EXPECT_LT((R - T.linear()).norm(), 1e-9);
  }
  EXPECT_LT(ThetaU(Eigen::Matrix3d::Identity()).norm(), 1e-15);
}

TEST(Pbvs, ErrorIsZeroAtTheDesiredPoseAndMatchesTheRelativePose) {
  std::mt19937 rng(22);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Isometry3d c_M_o = RandomPose(rng), cd_M_o = RandomPose(rng);
    EXPECT_LT(PbvsErrorFromObjectPoses(c_M_o, c_M_o).Stacked().norm(), 1e-9);
    const PbvsError e = PbvsErrorFromObjectPoses(c_M_o, cd_M_o);
    const Eigen::Isometry3d cd_M_c = cd_M_o * c_M_o.inverse();
    EXPECT_LT((e.t - cd_M_c.translation()).norm(), 1e-9);
  }
}

// The classic PBVS law v = -λ L⁻¹ e, integrated, drives e to zero (exponential decrease).
TEST(Pbvs, InteractionMatrixGivesExponentialDecrease) {
  std::mt19937 rng(23);
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::Isometry3d cd_M_c = RandomPose(rng, 2.0);
    const double e0 = PbvsErrorFromRelative(cd_M_c).Stacked().norm();
    const double dt = 0.01, lambda = 1.0;
    for (int k = 0; k < 500; ++k) {
      const Eigen::Matrix<double, 6, 1> e = PbvsErrorFromRelative(cd_M_c).Stacked();
      const Eigen::Matrix<double, 6, 1> v = -lambda * PbvsInteractionMatrix(cd_M_c).inverse() * e;  // twist of c in c
      Eigen::Isometry3d dT = Eigen::Isometry3d::Identity();
      const Eigen::Vector3d w = v.tail<3>() * dt;
      if (w.norm() > 0) dT.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      dT.translation() = v.head<3>() * dt;
      cd_M_c = cd_M_c * dT;
    }
    EXPECT_LT(PbvsErrorFromRelative(cd_M_c).Stacked().norm(), e0 * 0.02);
  }
}

}  // namespace
}  // namespace ajar::servo
