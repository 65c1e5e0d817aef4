// ARMAR §III-A/§IV-E trajectory estimates and fusion (seeded).
#include "ajar/fusion/fusion.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <fstream>
#include <random>

#include "test_util.hpp"

namespace ajar::fusion {
namespace {

TEST(Fusion, VisionGainIsArmarFig10) {
  EXPECT_DOUBLE_EQ(VisionGain(0.0), 1.0);
  EXPECT_DOUBLE_EQ(VisionGain(0.035), 1.0);
  EXPECT_NEAR(VisionGain(0.0525), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(VisionGain(0.07), 0.0);
  EXPECT_DOUBLE_EQ(VisionGain(0.5), 0.0);
  FusionOptions bad;
  bad.no_vision_above_m = 0.01;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

TEST(Fusion, TangentOfALine) {
  std::vector<TimedPosition> h;
  for (int i = 0; i < 10; ++i) h.push_back({0.1 * i, Eigen::Vector3d(0.01 * i, 0, -0.02 * i)});
  const auto t = TrajectoryTangent(h);
  ASSERT_TRUE(t);
  EXPECT_LT((*t - Eigen::Vector3d(1, 0, -2).normalized()).norm(), 1e-9);
  EXPECT_FALSE(TrajectoryTangent({h[0]}));
  std::vector<TimedPosition> still(5, TimedPosition{0, Eigen::Vector3d::Ones()});
  for (int i = 0; i < 5; ++i) still[i].t_s = i;
  EXPECT_FALSE(TrajectoryTangent(still));
}

class CircleFitTest : public ::testing::TestWithParam<double> {};

TEST_P(CircleFitTest, RecoversHingeAxisAndRadius) {
  const double noise = GetParam();
  std::mt19937 rng(31);
  std::normal_distribution<double> g(0.0, noise);
  const Eigen::Vector3d hinge(-0.4, 0.2, 1.5), up = Eigen::Vector3d(0.02, -1, 0.01).normalized();
  const Eigen::Vector3d u0 = up.unitOrthogonal();
  const double radius = 0.7;
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 40; ++i) {
    const double a = 0.8 * i / 39.0;
    const Eigen::Vector3d p = hinge + radius * (Eigen::AngleAxisd(a, up) * u0);
    pts.push_back(p + Eigen::Vector3d(g(rng), g(rng), g(rng)));
  }
  const CircleFit fit = FitCircle(pts);
  ASSERT_TRUE(fit.ok) << fit.reason;
  EXPECT_LT(std::acos(std::min(1.0, fit.axis.dot(up))), 0.02 + 10 * noise);
  EXPECT_NEAR(fit.radius_m, radius, 0.002 + 5 * noise);
  const Eigen::Vector3d q = fit.centre - hinge;
  EXPECT_LT((q - q.dot(up) * up).norm(), 0.002 + 5 * noise);
  EXPECT_NEAR(fit.arc_rad, 0.8, 0.05);
}
INSTANTIATE_TEST_SUITE_P(Noise, CircleFitTest, ::testing::Values(0.0, 0.001, 0.003));

TEST(Fusion, CircleFitReportsTooFewPoints) {
  const CircleFit fit = FitCircle({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()});
  EXPECT_FALSE(fit.ok);
  EXPECT_NE(fit.reason.find("need"), std::string::npos);
}

TEST(Fusion, GainFusionBlendsAndReorthonormalises) {
  PoseWithCovariance v, f;
  v.position = Eigen::Vector3d(0, 0, 1);
  f.position = Eigen::Vector3d(0.0525, 0, 1);
  f.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()));
  const FusedFrame out = FuseTaskFrames(v, f);
  EXPECT_NEAR(out.vision_gain, 0.5, 1e-9);
  EXPECT_NEAR(out.pose.position.x(), 0.02625, 1e-9);
  const Eigen::Matrix3d R = out.pose.orientation.toRotationMatrix();
  EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-9);
  EXPECT_NEAR(Eigen::AngleAxisd(R).angle(), 0.2, 1e-6);  // halfway for equal gains
  // Close estimates: vision only.
  f.position = Eigen::Vector3d(0.01, 0, 1);
  EXPECT_DOUBLE_EQ(FuseTaskFrames(v, f).vision_gain, 1.0);
}

TEST(Fusion, CovarianceFusionIsInformationWeighted) {
  PoseWithCovariance v, f;
  v.position = Eigen::Vector3d(0, 0, 1);
  f.position = Eigen::Vector3d(0.1, 0, 1);
  v.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  f.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 3e-4;
  FusionOptions o;
  o.use_covariance = true;
  o.gate_chi2 = 0;  // 10 cm apart at σ 1–1.7 cm is inconsistent (d² = 25): this tests the weighting alone
  const FusedFrame out = FuseTaskFrames(v, f, o);
  EXPECT_EQ(out.mode, "covariance");
  EXPECT_FALSE(out.vision_rejected);
  EXPECT_NEAR(out.mahalanobis_sq, 25.0, 1e-9);
  EXPECT_NEAR(out.pose.position.x(), 0.025, 1e-9);
  EXPECT_NEAR((*out.pose.covariance)(0, 0), 0.75e-4, 1e-12);
}

// Seeded: random poses, anisotropic random covariances, vision drawn from the truth with its own
// covariance (consistent) or displaced by 10 σ of the summed covariance (outlier).
Eigen::Matrix3d RandomSpd(std::mt19937& rng, double sigma_min, double sigma_max) {
  std::uniform_real_distribution<double> us(sigma_min, sigma_max);
  const Eigen::Matrix3d R = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
  const Eigen::Vector3d s(us(rng), us(rng), us(rng));
  return R * s.cwiseAbs2().asDiagonal() * R.transpose();
}
Eigen::Vector3d Draw(std::mt19937& rng, const Eigen::Matrix3d& cov) {
  std::normal_distribution<double> n(0, 1);
  const Eigen::Matrix3d L = cov.llt().matrixL();
  return L * Eigen::Vector3d(n(rng), n(rng), n(rng));
}
PoseWithCovariance WithCov(const Eigen::Vector3d& p, const Eigen::Matrix3d& pos_cov) {
  PoseWithCovariance x;
  x.position = p;
  Eigen::Matrix<double, 6, 6> c = Eigen::Matrix<double, 6, 6>::Identity() * 1e-2;
  c.topLeftCorner<3, 3>() = pos_cov;
  x.covariance = c;
  return x;
}

TEST(Fusion, ChiSquareGateRejectsAnOutlierVisionFrame) {
  std::mt19937 rng(6061);
  std::srand(6061);  // Eigen's UnitRandom
  FusionOptions o;
  o.use_covariance = true;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d truth(0.1 * trial, -0.2, 1.0);
    const Eigen::Matrix3d Cv = RandomSpd(rng, 0.002, 0.01), Cf = RandomSpd(rng, 0.002, 0.01);
    const Eigen::Vector3d pf = truth + Draw(rng, Cf);
    // 10 σ along a random direction of the summed covariance: d² = 100 > 11.34.
    const Eigen::Vector3d u = Eigen::Vector3d::Random().normalized();
    const Eigen::Matrix3d L = Eigen::Matrix3d((Cv + Cf).llt().matrixL());
    const Eigen::Vector3d pv = pf + 10.0 * L * u;
    const FusedFrame out = FuseTaskFrames(WithCov(pv, Cv), WithCov(pf, Cf), o);
    EXPECT_TRUE(out.vision_rejected) << trial;
    EXPECT_NEAR(out.mahalanobis_sq, 100.0, 1e-6) << trial;
    EXPECT_TRUE(out.pose.position.isApprox(pf)) << trial;
    EXPECT_DOUBLE_EQ(out.vision_gain, 0.0);
    // Without the gate the outlier pulls the fused origin away from the force estimate.
    FusionOptions off = o;
    off.gate_chi2 = 0;
    EXPECT_GT((FuseTaskFrames(WithCov(pv, Cv), WithCov(pf, Cf), off).pose.position - pf).norm(), 1e-3) << trial;
  }
}

TEST(Fusion, ChiSquareGateFusesConsistentFramesAndShrinksTheCovariance) {
  std::mt19937 rng(6062);
  std::srand(6062);
  FusionOptions o;
  o.use_covariance = true;
  const int trials = 400;
  int rejected = 0;
  double se_fused = 0, se_v = 0, se_f = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const Eigen::Vector3d truth(0.3, 0.01 * trial, 1.2);
    const Eigen::Matrix3d Cv = RandomSpd(rng, 0.002, 0.01), Cf = RandomSpd(rng, 0.002, 0.01);
    const Eigen::Vector3d pv = truth + Draw(rng, Cv), pf = truth + Draw(rng, Cf);
    const FusedFrame out = FuseTaskFrames(WithCov(pv, Cv), WithCov(pf, Cf), o);
    if (out.vision_rejected) {
      ++rejected;
      continue;
    }
    ASSERT_TRUE(out.pose.covariance);
    const Eigen::Matrix3d Cx = out.pose.covariance->topLeftCorner<3, 3>();
    // Smaller than both in the Loewner order: Cv − Cx and Cf − Cx positive semi-definite.
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(Cv - Cx).eigenvalues().minCoeff(), 0.0) << trial;
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(Cf - Cx).eigenvalues().minCoeff(), 0.0) << trial;
    EXPECT_GT(out.vision_gain, 0.0);
    se_fused += (out.pose.position - truth).squaredNorm();
    se_v += (pv - truth).squaredNorm();
    se_f += (pf - truth).squaredNorm();
  }
  // 99 % gate on consistent pairs: about 1 % rejected (4 of 400; binomial p ≈ 0.99 for <= 12).
  EXPECT_LE(rejected, 12);
  // Over the run the fused error is below both inputs'.
  EXPECT_LT(se_fused, se_v);
  EXPECT_LT(se_fused, se_f);
}

TEST(Fusion, ForceFrameFromTrajectory) {
  std::vector<TimedPosition> h;
  for (int i = 0; i < 10; ++i) h.push_back({0.1 * i, Eigen::Vector3d(0, 0, 1.0 - 0.01 * i)});
  const auto T = TaskFrameFromTrajectory(h);
  ASSERT_TRUE(T);
  EXPECT_LT((T->linear().col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-9);
  EXPECT_LT((T->linear().col(0) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-9);
  EXPECT_NEAR(T->linear().determinant(), 1.0, 1e-12);
}

TEST(Fusion, LoadsTrajectoryCsv) {
  const auto dir = test::TempDir("fusion");
  test::WriteFile(dir / "t.csv", "t_s,x,y,z\n0,1,2,3\n# c\n0.1,1.5,2,3\n");
  const auto h = LoadTrajectoryCsv(dir / "t.csv");
  ASSERT_EQ(h.size(), 2u);
  EXPECT_DOUBLE_EQ(h[1].p.x(), 1.5);
  test::WriteFile(dir / "bad.csv", "0,1,2,3\n0.1,x\n");
  EXPECT_THROW(LoadTrajectoryCsv(dir / "bad.csv"), std::runtime_error);
}

}  // namespace
}  // namespace ajar::fusion
