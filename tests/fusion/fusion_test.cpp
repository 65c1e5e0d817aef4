// ARMAR §III-A/§IV-E trajectory estimates and fusion (seeded).
#include "ajar/fusion/fusion.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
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

TEST(Fusion, GateCanKeepVisionsOrientation) {
  // An outlier vision position with an accurate orientation: by default (gate_keeps_vision_orientation)
  // the gate drops only its position, and the rotations are weighted by the inverse variances of
  // their tilt as for a consistent pair; with false it drops the whole frame (fused = force).
  const Eigen::Matrix3d C = Eigen::Matrix3d::Identity() * 1e-4;
  PoseWithCovariance v = WithCov(Eigen::Vector3d(0.5, 0, 1), C), f = WithCov(Eigen::Vector3d(0, 0, 1), C);
  v.covariance->bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * 1e-4;  // vision: 0.01 rad
  f.covariance->bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * 9e-4;  // force: 0.03 rad
  f.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()));
  FusionOptions o;
  o.use_covariance = true;
  o.gate_keeps_vision_orientation = false;
  const FusedFrame whole = FuseTaskFrames(v, f, o);
  ASSERT_TRUE(whole.vision_rejected);
  EXPECT_LT(whole.pose.orientation.angularDistance(f.orientation), 1e-12);
  o.gate_keeps_vision_orientation = true;
  EXPECT_TRUE(FusionOptions{}.gate_keeps_vision_orientation);
  const FusedFrame kept = FuseTaskFrames(v, f, o);
  ASSERT_TRUE(kept.vision_rejected);
  EXPECT_TRUE(kept.pose.position.isApprox(f.position));
  // Weights 0.9 / 0.1: the fused rotation lies between, near vision (0.02 rad from it).
  EXPECT_NEAR(kept.pose.orientation.angularDistance(v.orientation), 0.02, 2e-3);
  ASSERT_TRUE(kept.pose.covariance);
  EXPECT_NEAR((*kept.pose.covariance)(3, 3), 0.81 * 1e-4 + 0.01 * 9e-4, 1e-12);
  EXPECT_NEAR((*kept.pose.covariance)(0, 0), 1e-4, 1e-15);  // the force position's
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

// AdaptiveFuser: vision drawn with `true_factor` × its reported position covariance (1 = honest,
// 16 = σ four times the reported one), force honest; one run of `frames` frames.
struct AdaptiveRun {
  double se_adaptive = 0, se_plain = 0, se_v = 0, se_f = 0;
  std::vector<double> scales;
};
AdaptiveRun RunAdaptive(unsigned seed, double true_factor, int frames) {
  std::mt19937 rng(seed);
  std::srand(seed);
  AdaptiveFuser fuser;
  FusionOptions plain;
  plain.use_covariance = true;
  AdaptiveRun r;
  for (int i = 0; i < frames; ++i) {
    const Eigen::Vector3d truth(0.2, -0.1 + 0.002 * i, 1.1);
    const Eigen::Matrix3d Cv = RandomSpd(rng, 0.002, 0.01), Cf = RandomSpd(rng, 0.002, 0.01);
    const Eigen::Vector3d pv = truth + Draw(rng, true_factor * Cv), pf = truth + Draw(rng, Cf);
    const FusedFrame a = fuser.Fuse(WithCov(pv, Cv), WithCov(pf, Cf));
    r.scales.push_back(a.vision_scale);
    r.se_adaptive += (a.pose.position - truth).squaredNorm();
    r.se_plain += (FuseTaskFrames(WithCov(pv, Cv), WithCov(pf, Cf), plain).pose.position - truth).squaredNorm();
    r.se_v += (pv - truth).squaredNorm();
    r.se_f += (pf - truth).squaredNorm();
  }
  return r;
}

TEST(AdaptiveFusion, HonestCovariancesKeepTheScaleNearOne) {
  for (unsigned seed : {7101u, 7102u, 7103u}) {
    const AdaptiveRun r = RunAdaptive(seed, 1.0, 400);
    std::vector<double> s = r.scales;
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    // Mean d² over 40 frames is χ²(120)/40: above 3 in about half the windows, rarely by much.
    EXPECT_LT(s[s.size() / 2], 1.3) << seed;
    // Nothing lost against the plain (gated) fusion, and below both inputs.
    EXPECT_LT(r.se_adaptive, 1.1 * r.se_plain) << seed;
    EXPECT_LT(r.se_adaptive, r.se_v) << seed;
    EXPECT_LT(r.se_adaptive, r.se_f) << seed;
  }
}

TEST(AdaptiveFusion, OverconfidentVisionIsScaledAndFusedBetter) {
  for (unsigned seed : {7201u, 7202u, 7203u}) {
    const AdaptiveRun r = RunAdaptive(seed, 16.0, 400);
    std::vector<double> s(r.scales.begin() + 40, r.scales.end());
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    // The true factor is 16; a 40-frame window of gated frames is a noisy estimate.
    EXPECT_GT(s[s.size() / 2], 8.0) << seed;
    EXPECT_LT(s[s.size() / 2], 32.0) << seed;
    EXPECT_LT(r.se_adaptive, r.se_plain) << seed;
    EXPECT_LT(r.se_adaptive, r.se_v) << seed;
    EXPECT_LT(r.se_adaptive, r.se_f) << seed;
  }
}

TEST(AdaptiveFusion, ScaleDependsOnTheLastWindowOnly) {
  std::mt19937 rng(7301);
  std::srand(7301);
  AdaptiveFusionOptions o;
  o.window = 12;
  o.include_rejected = true;
  AdaptiveFuser a(o), b(o);
  AdaptiveFusionOptions o_fused_only = o;
  o_fused_only.include_rejected = false;
  AdaptiveFuser c(o_fused_only);
  // Outliers first (a and c only): rejected while α is 1 (the first min_samples frames at least);
  // they inflate a's scale (after which a's gate accepts them), not c's ...
  int rejected = 0;
  for (int i = 0; i < 30; ++i) {
    const Eigen::Matrix3d C = RandomSpd(rng, 0.002, 0.01);
    const Eigen::Vector3d pv = Eigen::Vector3d(0.3, 0, 1) + Draw(rng, 400 * C);
    rejected += a.Fuse(WithCov(pv, C), WithCov(Eigen::Vector3d(0.3, 0, 1), C)).vision_rejected;
    c.Fuse(WithCov(pv, C), WithCov(Eigen::Vector3d(0.3, 0, 1), C));
  }
  EXPECT_GE(rejected, o.min_samples);
  EXPECT_GT(a.CurrentScale(), 20.0);
  EXPECT_LT(c.CurrentScale(), a.CurrentScale());
  // ... and are forgotten after `window` further frames, fed to both.
  for (int i = 0; i < o.window; ++i) {
    const Eigen::Matrix3d Cv = RandomSpd(rng, 0.002, 0.01), Cf = RandomSpd(rng, 0.002, 0.01);
    const Eigen::Vector3d pv = Eigen::Vector3d(0.3, 0, 1) + Draw(rng, 4 * Cv), pf = Eigen::Vector3d(0.3, 0, 1) + Draw(rng, Cf);
    a.Fuse(WithCov(pv, Cv), WithCov(pf, Cf));
    b.Fuse(WithCov(pv, Cv), WithCov(pf, Cf));
  }
  EXPECT_DOUBLE_EQ(a.CurrentScale(), b.CurrentScale());
  EXPECT_GT(b.CurrentScale(), 1.0);  // σ twice the reported one
  b.Reset();
  EXPECT_DOUBLE_EQ(b.CurrentScale(), 1.0);
}

// AdaptiveFusionOptions::estimate_vision_offset: vision with honest noise (σ 2 mm) but a constant
// offset b (2–2.5 × the force's σ of 5 mm, seeded direction), force honest and unbiased: the
// evaluation's case of a lever whose lit face is taken for its axis (seed 9106: 9 mm). With the estimate, b̂
// comes within 30 % of |b| of b and the fused error is below both inputs' and below the adaptive
// scale's without the estimate; the plain gated fusion, trusting the biased vision, is not even
// below the force's.
TEST(AdaptiveFusion, VisionOffsetIsEstimatedAndRemoved) {
  for (unsigned seed : {7401u, 7402u, 7403u}) {
    std::mt19937 rng(seed);
    std::srand(seed);
    AdaptiveFusionOptions with_offset;
    with_offset.estimate_vision_offset = true;
    with_offset.offset_correlation_frames = 1;  // independent draws here
    AdaptiveFuser est(with_offset), scale_only;
    const Eigen::Vector3d dir = Eigen::Vector3d::Random().normalized();
    const double sigma_v = 0.002, sigma_f = 0.005;
    const Eigen::Vector3d b = std::uniform_real_distribution<double>(2.0, 2.5)(rng) * sigma_f * dir;
    double se_est = 0, se_scale = 0, se_plain = 0, se_v = 0, se_f = 0;
    FusionOptions plain;
    plain.use_covariance = true;
    Eigen::Vector3d last_offset = Eigen::Vector3d::Zero();
    for (int i = 0; i < 300; ++i) {
      const Eigen::Vector3d truth(0.2, -0.1 + 0.002 * i, 1.1);
      const Eigen::Matrix3d Cv = sigma_v * sigma_v * Eigen::Matrix3d::Identity(), Cf = sigma_f * sigma_f * Eigen::Matrix3d::Identity();
      const Eigen::Vector3d pv = truth + b + Draw(rng, Cv), pf = truth + Draw(rng, Cf);
      const FusedFrame e = est.Fuse(WithCov(pv, Cv), WithCov(pf, Cf));
      const FusedFrame s0 = scale_only.Fuse(WithCov(pv, Cv), WithCov(pf, Cf));
      EXPECT_TRUE(s0.vision_offset.isZero());
      last_offset = e.vision_offset;
      if (i < 40) continue;  // the window fills
      se_est += (e.pose.position - truth).squaredNorm();
      se_scale += (s0.pose.position - truth).squaredNorm();
      se_plain += (FuseTaskFrames(WithCov(pv, Cv), WithCov(pf, Cf), plain).pose.position - truth).squaredNorm();
      se_v += (pv - truth).squaredNorm();
      se_f += (pf - truth).squaredNorm();
    }
    EXPECT_LT((last_offset - b).norm(), 0.3 * b.norm()) << seed << " b " << b.transpose() << " b^ " << last_offset.transpose();
    EXPECT_LT(se_est, se_v) << seed;
    EXPECT_LT(se_est, se_f) << seed;
    EXPECT_LT(se_est, se_scale) << seed;
    EXPECT_GT(se_plain, se_f) << seed << ": without the estimate the bias should cost (the test would not test it)";
  }
  AdaptiveFusionOptions bad;
  bad.offset_correlation_frames = 0.5;
  EXPECT_THROW(AdaptiveFuser{bad}, std::invalid_argument);
}

TEST(AdaptiveFusion, WithoutCovariancesItIsTheGainRuleAndBadOptionsThrow) {
  AdaptiveFuser f;
  PoseWithCovariance v, g;
  v.position = Eigen::Vector3d(0.05, 0, 1);
  g.position = Eigen::Vector3d(0, 0, 1);
  const FusedFrame out = f.Fuse(v, g);
  EXPECT_EQ(out.mode, "gain");
  EXPECT_DOUBLE_EQ(out.vision_scale, 1.0);
  EXPECT_NEAR(out.vision_gain, VisionGain(0.05), 1e-12);
  using Edit = void (*)(AdaptiveFusionOptions&);
  for (Edit bad : {Edit([](AdaptiveFusionOptions& o) { o.window = 0; }), Edit([](AdaptiveFusionOptions& o) { o.min_samples = 0; }),
                   Edit([](AdaptiveFusionOptions& o) { o.max_scale = 0.5; }),
                   Edit([](AdaptiveFusionOptions& o) { o.fusion.gate_chi2 = -1; })}) {
    AdaptiveFusionOptions o;
    bad(o);
    EXPECT_THROW(AdaptiveFuser{o}, std::invalid_argument);
  }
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
  // Comments before the header (as ajar synth writes hand.csv).
  test::WriteFile(dir / "c.csv", "# simulated\nt_s,x,y,z\n0,1,2,3\n");
  EXPECT_EQ(LoadTrajectoryCsv(dir / "c.csv").size(), 1u);
  test::WriteFile(dir / "bad.csv", "0,1,2,3\n0.1,x\n");
  EXPECT_THROW(LoadTrajectoryCsv(dir / "bad.csv"), std::runtime_error);
  // Each problem is named with the file and the line.
  auto message = [&](const std::string& name, const std::string& text) {
    test::WriteFile(dir / name, text);
    try {
      LoadTrajectoryCsv(dir / name);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string back = message("back.csv", "t_s,x,y,z\n0,1,2,3\n0.2,1,2,3\n0.1,1,2,3\n");
  EXPECT_NE(back.find("back.csv: line 4"), std::string::npos) << back;
  EXPECT_NE(back.find("time order"), std::string::npos) << back;
  const std::string nan = message("nan.csv", "0,1,2,3\n0.1,nan,2,3\n");
  EXPECT_NE(nan.find("nan.csv: line 2: expected t_s,x,y,z"), std::string::npos) << nan;
  const std::string empty = message("empty.csv", "t_s,x,y,z\n# nothing\n");
  EXPECT_NE(empty.find("empty.csv: no samples"), std::string::npos) << empty;
  EXPECT_THROW(LoadTrajectoryCsv(dir / "none.csv"), std::runtime_error);
}

// A hand pulling a lever door open: on a circle about a vertical hinge (camera frame, y down),
// 15 Hz, seeded noise.
std::vector<TimedPosition> PullTrajectory(const Eigen::Vector3d& hinge, double radius, double noise, unsigned seed, int n = 60) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, noise);
  std::vector<TimedPosition> h;
  for (int i = 0; i < n; ++i) {
    const double a = 0.01 * i;  // 0.15 rad/s
    // Door closed along +x from the hinge, opening toward the camera (−z).
    const Eigen::Vector3d p = hinge + radius * Eigen::Vector3d(std::cos(a), 0, -std::sin(a));
    h.push_back({i / 15.0, p + Eigen::Vector3d(g(rng), g(rng), g(rng))});
  }
  return h;
}

TEST(HandFrame, FromTheSamplesUpToTheTime) {
  const Eigen::Vector3d hinge(-0.5, 0.1, 1.6);
  const auto traj = PullTrajectory(hinge, 0.7, 0.001, 8101);
  HandFrameOptions o;
  o.hand_sigma_m = 0.001;
  o.origin = HandFrameOptions::Origin::kMean;
  o.origin_samples = 4;
  const HandFrame before = HandTaskFrameAt(traj, -0.1, o);
  EXPECT_FALSE(before.ok);
  EXPECT_NE(before.reason.find("no hand sample"), std::string::npos);
  const HandFrame one = HandTaskFrameAt(traj, 0.0, o);
  ASSERT_TRUE(one.ok);
  EXPECT_FALSE(one.has_orientation);  // one sample: no pull direction
  EXPECT_EQ(one.samples, 1);
  // t between samples 29 and 30: the samples 0..29 count, origin = mean of 26..29.
  const double t = 29.5 / 15.0;
  const HandFrame h = HandTaskFrameAt(traj, t, o);
  ASSERT_TRUE(h.ok && h.has_orientation) << h.reason;
  EXPECT_EQ(h.samples, 30);
  EXPECT_NEAR(h.age_s, 0.5 / 15.0, 1e-12);
  const Eigen::Vector3d mean = (traj[26].p + traj[27].p + traj[28].p + traj[29].p) / 4.0;
  EXPECT_LT((h.pose.position - mean).norm(), 1e-12);
  ASSERT_TRUE(h.pose.covariance);
  EXPECT_NEAR((*h.pose.covariance)(0, 0), 1e-6 / 4.0, 1e-15);
  // z = tangent of the circle at the window's middle (about a = 0.255 rad), x = up (−y).
  const Eigen::Matrix3d R = h.pose.orientation.toRotationMatrix();
  const double a = 0.01 * 25.5;
  const Eigen::Vector3d tangent = Eigen::Vector3d(-std::sin(a), 0, -std::cos(a));
  EXPECT_LT(std::acos(std::min(1.0, R.col(2).dot(tangent))), 0.03);
  EXPECT_LT((R.col(0) - Eigen::Vector3d(0, -1, 0)).norm(), 0.05);
  // Orientation variance: 12 σ² / (n_w L²) with the travel L of the 8-sample window.
  const double L = (traj[29].p - traj[22].p).norm();
  EXPECT_NEAR((*h.pose.covariance)(3, 3), 12.0 * 1e-6 / (8.0 * L * L), 1e-12);
  // The hinge circle from all 60 samples (0.59 rad of arc).
  const HandFrame all = HandTaskFrameAt(traj, traj.back().t_s, o);
  EXPECT_EQ(all.samples, 60);
  // Long after the last sample (more than max_age_s): no extrapolated hand frame, a reason instead.
  const HandFrame late = HandTaskFrameAt(traj, 100.0, o);
  EXPECT_FALSE(late.ok);
  EXPECT_NE(late.reason.find("max_age_s"), std::string::npos) << late.reason;
  EXPECT_FALSE(HandTaskFrameAt(traj, std::nan(""), o).ok);
  HandFrameOptions long_age = o;
  long_age.max_age_s = 1e3;
  EXPECT_TRUE(HandTaskFrameAt(traj, 100.0, long_age).ok);
  ASSERT_TRUE(all.circle) << all.circle_reason;
  EXPECT_NEAR(all.circle->radius_m, 0.7, 0.02);
  EXPECT_LT(std::acos(std::min(1.0, std::abs(all.circle->axis.dot(Eigen::Vector3d::UnitY())))), 0.05);
  const Eigen::Vector3d q = all.circle->centre - hinge;
  EXPECT_LT((q - q.dot(Eigen::Vector3d::UnitY()) * Eigen::Vector3d::UnitY()).norm(), 0.03);
  o.fit_circle = false;
  EXPECT_FALSE(HandTaskFrameAt(traj, t, o).circle);
  // A cap on the circle's samples (evenly spaced, first and last kept): a noise-free circle
  // gives the same answer from 10 of its 60 samples.
  const auto exact = PullTrajectory(hinge, 0.7, 0.0, 8102);
  HandFrameOptions all_pts, capped;
  capped.circle_max_points = 10;
  const HandFrame fa = HandTaskFrameAt(exact, exact.back().t_s, all_pts), fc = HandTaskFrameAt(exact, exact.back().t_s, capped);
  ASSERT_TRUE(fa.circle && fc.circle);
  EXPECT_NEAR(fa.circle->radius_m, 0.7, 1e-6);
  EXPECT_NEAR(fc.circle->radius_m, 0.7, 1e-6);
  EXPECT_NEAR(fc.circle->arc_rad, fa.circle->arc_rad, 1e-6);  // the end samples are kept
  for (const int bad : {-1, 1, 2}) {
    HandFrameOptions b;
    b.circle_max_points = bad;
    EXPECT_THROW(b.Validate(), std::invalid_argument) << bad;
  }
}

TEST(HandFrame, PullFromTheCircleIsCalibratedAndBeatsTheWindowTangent) {
  // Seeded noisy arcs (8 mm per axis, 0.7 m radius, 0.59 rad): the circle's tangent at the
  // origin against the true tangent there, and its variance: the squared angle over the per-axis
  // variance is χ² with 2 dof when the propagated covariance is honest (mean 2, 95 % below 5.99).
  const Eigen::Vector3d hinge(-0.5, 0.1, 1.6);
  HandFrameOptions tangent, circle;
  tangent.hand_sigma_m = circle.hand_sigma_m = 0.008;
  circle.pull_from_circle = true;
  circle.pull_circle_standoff_m = 0;  // the points lie on the circle itself: no handle standoff
  double sum_t = 0, sum_c = 0, nees = 0;
  int inside = 0, trials = 0;
  for (unsigned seed = 8300; seed < 8400; ++seed) {
    const auto traj = PullTrajectory(hinge, 0.7, 0.008, seed);
    const double t = traj.back().t_s;
    const HandFrame a = HandTaskFrameAt(traj, t, tangent), b = HandTaskFrameAt(traj, t, circle);
    ASSERT_TRUE(a.has_orientation && b.has_orientation);
    EXPECT_EQ(a.pull_source, "tangent");
    ASSERT_EQ(b.pull_source, "circle") << b.circle_reason;
    ASSERT_TRUE(b.circle->parameter_covariance);
    // True tangent at the time of the last sample (the origin line is evaluated there).
    const double ang = 0.01 * 59;
    const Eigen::Vector3d z_true(-std::sin(ang), 0, -std::cos(ang));
    auto err = [&](const HandFrame& h) { return std::acos(std::min(1.0, h.pose.orientation.toRotationMatrix().col(2).dot(z_true))); };
    sum_t += err(a);
    sum_c += err(b);
    const double e2 = err(b) * err(b) / (*b.pose.covariance)(3, 3);
    nees += e2;
    inside += e2 <= 5.991;
    ++trials;
  }
  EXPECT_LT(sum_c, 0.5 * sum_t);  // the whole arc against the last 8 samples
  // The origin on the circle (origin_on_circle): closer to the truth than the line's on average
  // (only the position along the circle is left to the last 8 samples), with an honest covariance
  // (3-dof NEES mean near 3).
  HandFrameOptions on = circle;
  on.origin_on_circle = true;
  double se_line = 0, se_circle = 0, nees_p = 0;
  for (unsigned seed = 8300; seed < 8400; ++seed) {
    const auto traj = PullTrajectory(hinge, 0.7, 0.008, seed);
    const double t = traj.back().t_s, ang = 0.01 * 59;
    const Eigen::Vector3d p_true = hinge + 0.7 * Eigen::Vector3d(std::cos(ang), 0, -std::sin(ang));
    const HandFrame a = HandTaskFrameAt(traj, t, tangent), b = HandTaskFrameAt(traj, t, on);
    ASSERT_EQ(a.origin_source, "line");
    ASSERT_EQ(b.origin_source, "circle");
    se_line += (a.pose.position - p_true).squaredNorm();
    se_circle += (b.pose.position - p_true).squaredNorm();
    const Eigen::Vector3d e = b.pose.position - p_true;
    nees_p += e.dot(b.pose.covariance->topLeftCorner<3, 3>().ldlt().solve(e));
  }
  EXPECT_LT(se_circle, 0.75 * se_line);  // measured 0.64
  EXPECT_GT(nees_p / 100, 1.5);
  EXPECT_LT(nees_p / 100, 5.0);
  EXPECT_GT(nees / trials, 1.0);
  EXPECT_LT(nees / trials, 3.5);
  EXPECT_GE(inside, 85);
  // Too little arc: the window tangent stays.
  const auto traj = PullTrajectory(hinge, 0.7, 0.001, 8400);
  const std::vector<TimedPosition> early(traj.begin(), traj.begin() + 12);  // 0.11 rad
  const HandFrame e = HandTaskFrameAt(early, early.back().t_s, circle);
  EXPECT_EQ(e.pull_source, "tangent");
  // A hand that stands still: the circle fits its noise (a few cm of radius, a large arc) and is
  // not taken for the pull direction.
  std::mt19937 rng(8401);
  std::normal_distribution<double> g(0.0, 0.008);
  std::vector<TimedPosition> still;
  for (int i = 0; i < 40; ++i) still.push_back({i / 15.0, hinge + Eigen::Vector3d(0.7 + g(rng), g(rng), g(rng))});
  const HandFrame s = HandTaskFrameAt(still, still.back().t_s, circle);
  if (s.circle) {
    EXPECT_LT(s.circle->radius_m, circle.pull_circle_min_radius_m);
  }
  EXPECT_NE(s.pull_source, "circle");
  // A straight pull (a drawer, 46 cm, 8 mm noise): a circle of metres with an undetermined radius
  // (σ_r / r above pull_circle_max_radius_rel_sigma) is not taken either.
  std::vector<TimedPosition> drawer;
  for (int i = 0; i < 24; ++i) drawer.push_back({i / 15.0, hinge + Eigen::Vector3d(g(rng), g(rng), -0.02 * i + g(rng))});
  HandFrameOptions dro = circle;
  dro.origin_on_circle = true;
  const HandFrame dr = HandTaskFrameAt(drawer, drawer.back().t_s, dro);
  EXPECT_NE(dr.pull_source, "circle");
  EXPECT_NE(dr.origin_source, "circle");
  HandFrameOptions bad;
  bad.pull_circle_min_arc_rad = -0.1;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
  HandFrameOptions bad_r;
  bad_r.pull_circle_min_radius_m = NAN;
  EXPECT_THROW(bad_r.Validate(), std::invalid_argument);
  HandFrameOptions bad_s;
  bad_s.pull_circle_max_radius_rel_sigma = 0;
  EXPECT_THROW(bad_s.Validate(), std::invalid_argument);
}

TEST(HandFrame, CircleTurnedIntoTheDoorNormalWithAKnownSwing) {
  // A handle 6 cm in front of a leaf 0.7 m from the hinge: its path's tangent is asin(0.06 / r)
  // ≈ 4.9° off the leaf's normal. With the swing known (pull: the handle moves toward its own
  // side; push: the same path backwards) z is the normal; unknown, the tangent.
  const Eigen::Vector3d hinge(-0.5, 0.1, 1.6);
  const double s = 0.06, rd = 0.7;
  auto d = [](double a) { return Eigen::Vector3d(std::cos(a), 0, -std::sin(a)); };
  auto n = [](double a) { return Eigen::Vector3d(-std::sin(a), 0, -std::cos(a)); };  // front side (toward −z when closed)
  for (const bool push : {false, true}) {
    std::vector<TimedPosition> h;
    for (int i = 0; i < 60; ++i) {
      const double a = 0.01 * (push ? 59 - i : i);
      h.push_back({i / 15.0, hinge + rd * d(a) + s * n(a)});
    }
    const double a_end = push ? 0.0 : 0.59;
    HandFrameOptions o;
    o.pull_from_circle = true;
    o.hand_sigma_m = 0.001;
    auto zerr = [&](const HandFrame& f) {
      return std::acos(std::min(1.0, std::abs(f.pose.orientation.toRotationMatrix().col(2).dot(n(a_end)))));
    };
    const HandFrame tangent = HandTaskFrameAt(h, h.back().t_s, o);
    ASSERT_EQ(tangent.pull_source, "circle") << tangent.circle_reason;
    EXPECT_NEAR(zerr(tangent), std::asin(s / std::hypot(rd, s)), 2e-3) << push;
    o.swing = push ? HandFrameOptions::Swing::kPush : HandFrameOptions::Swing::kPull;
    const HandFrame normal = HandTaskFrameAt(h, h.back().t_s, o);
    EXPECT_LT(zerr(normal), 2e-3) << push;
    // The wrong swing turns it the other way: twice the offset.
    o.swing = push ? HandFrameOptions::Swing::kPull : HandFrameOptions::Swing::kPush;
    EXPECT_NEAR(zerr(HandTaskFrameAt(h, h.back().t_s, o)), 2 * std::asin(s / std::hypot(rd, s)), 4e-3) << push;
  }
}

TEST(HandFrame, FuserInfersTheSwingFromVisionsNormal) {
  // The same handle path as above, pulled (toward the camera, the leaf's front) and pushed: with
  // the swing unknown, VisionHandFuser decides it once the hand has moved 5 cm, from the motion
  // against vision's v1 (N_p toward the camera), and reports it.
  const Eigen::Vector3d hinge(-0.5, 0.1, 1.6);
  auto d = [](double a) { return Eigen::Vector3d(std::cos(a), 0, -std::sin(a)); };
  auto n = [](double a) { return Eigen::Vector3d(-std::sin(a), 0, -std::cos(a)); };
  for (const bool push : {false, true}) {
    std::vector<TimedPosition> h;
    for (int i = 0; i < 60; ++i) {
      const double a = 0.01 * (push ? 59 - i : i);
      h.push_back({i / 15.0, hinge + 0.7 * d(a) + 0.06 * n(a)});
    }
    VisionHandFusionOptions o;
    o.hand.pull_from_circle = true;
    VisionHandFuser fuser(h, o);
    nlohmann::json last;
    for (int i = 0; i < 60; ++i) {
      const double a = 0.01 * (push ? 59 - i : i);
      ObjectResult v;
      v.class_name = "handle";
      v.status = "measured";
      v.mp = h[static_cast<size_t>(i)].p;
      v.v1 = n(a);
      last = fuser.Update(h[static_cast<size_t>(i)].t_s, v).extra;
      if (i < 3) EXPECT_FALSE(last.contains("swing")) << i;  // not enough travel yet
    }
    ASSERT_TRUE(last.contains("swing")) << last.dump();
    EXPECT_EQ(last["swing"], push ? "push" : "pull");
    EXPECT_TRUE(last["swing_inferred"].get<bool>());
  }
  VisionHandFusionOptions given;
  given.hand.pull_from_circle = true;
  given.hand.swing = HandFrameOptions::Swing::kPush;
  std::vector<TimedPosition> h = {{0.0, Eigen::Vector3d(0, 0, 1)}, {0.1, Eigen::Vector3d(0, 0, 0.9)}};
  ObjectResult v;
  v.v1 = Eigen::Vector3d(0, 0, -1);
  const nlohmann::json e = VisionHandFuser(h, given).Update(0.1, v).extra;
  EXPECT_EQ(e["swing"], "push");
  EXPECT_FALSE(e["swing_inferred"].get<bool>());
  VisionHandFusionOptions bad;
  bad.infer_swing_travel_m = 0;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// VisionHandFusionOptions::adaptive (default on): a handle pulled along a line, the hand
// recorded with 5 mm noise per sample (seeded), vision with honest 2 mm noise but 10–12 mm off
// (seeded direction) and a task frame whose covariance does not know it. The fuser's vision
// offset comes within 4 mm of the true one, and the fused origin's mean error over the run is
// below the hand's and below the same fuser's without the adjustment (which trusts the biased
// vision and is not below the hand's).
TEST(VisionHandFuser, AdaptiveFusionRemovesAConstantVisionOffset) {
  for (unsigned seed : {8101u, 8102u, 8103u}) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n5(0.0, 0.005), n2(0.0, 0.002);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const Eigen::Vector3d bias = std::uniform_real_distribution<double>(0.010, 0.012)(rng) * Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    auto truth = [](double t) { return Eigen::Vector3d(0.1 + 0.02 * t, 0.05, 1.2 - 0.08 * t); };
    std::vector<TimedPosition> h;
    for (int i = 0; i < 150; ++i) h.push_back({i / 15.0, truth(i / 15.0) + Eigen::Vector3d(n5(rng), n5(rng), n5(rng))});
    VisionHandFusionOptions on;
    on.hand.hand_sigma_m = 0.005;
    VisionHandFusionOptions off = on;
    off.adaptive = false;
    VisionHandFuser with(h, on), without(h, off);
    double e_with = 0, e_without = 0, e_hand = 0;
    nlohmann::json last;
    int n = 0;
    for (int i = 8; i < 150; ++i) {
      const double t = i / 15.0;
      ObjectResult v;
      v.class_name = "handle";
      v.status = "measured";
      PoseWithCovariance tf;
      tf.position = truth(t) + bias + Eigen::Vector3d(n2(rng), n2(rng), n2(rng));
      Eigen::Matrix<double, 6, 6> c = Eigen::Matrix<double, 6, 6>::Zero();
      c.diagonal() << 4e-6, 4e-6, 4e-6, 1e-2, 1e-2, 1e-2;
      tf.covariance = c;
      v.task_frame = tf;
      v.mp = tf.position;
      const ObjectResult a = with.Update(t, v), b = without.Update(t, v);
      ASSERT_TRUE(a.mp && b.mp);
      last = a.extra;
      EXPECT_FALSE(b.extra.contains("vision_offset_m"));
      if (i < 60) continue;  // the windows fill
      e_with += (*a.mp - truth(t)).norm();
      e_without += (*b.mp - truth(t)).norm();
      e_hand += (HandTaskFrameAt(h, t, on.hand).pose.position - truth(t)).norm();
      ++n;
    }
    ASSERT_TRUE(last.contains("vision_offset_m")) << last.dump();
    const Eigen::Vector3d off_est(last["vision_offset_m"][0].get<double>(), last["vision_offset_m"][1].get<double>(), last["vision_offset_m"][2].get<double>());
    EXPECT_LT((off_est - bias).norm(), 0.004) << seed << " bias " << bias.transpose() << " estimate " << off_est.transpose();
    EXPECT_LT(e_with, e_hand) << seed;
    EXPECT_LT(e_with, e_without) << seed;
    EXPECT_GT(e_without, e_hand) << seed << ": without the adjustment the offset should cost (the test would not test it)";
  }
}

TEST(HandFrame, LineOriginHasNoLagOnAMovingHand) {
  // Constant velocity, no noise: the line through the last 8 samples at t is the true position
  // (also between samples and a little after the last), the mean trails by 3.5 samples.
  std::vector<TimedPosition> h;
  const Eigen::Vector3d p0(0.1, 0.0, 1.3), v(0.05, 0.0, -0.2);  // m/s
  for (int i = 0; i < 30; ++i) h.push_back({i / 15.0, p0 + v * (i / 15.0)});
  HandFrameOptions line, mean;
  mean.origin = HandFrameOptions::Origin::kMean;
  for (const double t : {20.0 / 15.0, 20.5 / 15.0, 29.0 / 15.0, 29.5 / 15.0}) {
    const HandFrame a = HandTaskFrameAt(h, t, line);
    EXPECT_LT((a.pose.position - (p0 + v * t)).norm(), 1e-9) << t;
    const HandFrame b = HandTaskFrameAt(h, t, mean);
    const double last = std::floor(t * 15.0 + 1e-9) / 15.0;
    EXPECT_NEAR((b.pose.position - (p0 + v * t)).norm(), v.norm() * (t - last + 3.5 / 15.0), 1e-9) << t;
    // Variances: σ²/n for the mean; σ² (1/n + (t − t̄)²/Σ(tᵢ − t̄)²) for the line.
    const double s2 = line.hand_sigma_m * line.hand_sigma_m, dt = t - (last - 3.5 / 15.0);
    double stt = 0;
    for (int k = 0; k < 8; ++k) stt += std::pow((k - 3.5) / 15.0, 2);
    EXPECT_NEAR((*a.pose.covariance)(0, 0), s2 * (1.0 / 8 + dt * dt / stt), 1e-15) << t;
    EXPECT_NEAR((*b.pose.covariance)(0, 0), s2 / 8, 1e-15) << t;
  }
  // One sample: the sample itself with σ².
  const HandFrame one = HandTaskFrameAt(h, 0.01, line);
  EXPECT_TRUE(one.pose.position.isApprox(h[0].p));
  EXPECT_NEAR((*one.pose.covariance)(0, 0), line.hand_sigma_m * line.hand_sigma_m, 1e-15);
}

TEST(HandFrame, ForceOrientationTakesTheVisionConvention) {
  std::srand(8201);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Quaterniond f = Eigen::Quaterniond::UnitRandom(), v = Eigen::Quaterniond::UnitRandom();
    const Eigen::Matrix3d R = ForceOrientationInVisionConvention(f, v).toRotationMatrix();
    const Eigen::Matrix3d Rf = f.toRotationMatrix(), Rv = v.toRotationMatrix();
    EXPECT_NEAR(std::abs(R.col(2).dot(Rf.col(2))), 1.0, 1e-9) << trial;  // the measured direction kept
    EXPECT_GE(R.col(2).dot(Rv.col(2)), 0.0) << trial;                      // in vision's half-space
    EXPECT_NEAR(R.col(0).dot(R.col(2)), 0.0, 1e-9) << trial;
    // x is vision's x made orthogonal to z: no component of x outside span{vision x, z}.
    const Eigen::Vector3d n = Rv.col(0).cross(R.col(2));
    if (n.norm() > 1e-3) {
      EXPECT_NEAR(R.col(0).dot(n.normalized()), 0.0, 1e-9) << trial;
    }
    EXPECT_GT(R.col(0).dot(Rv.col(0)), 0.0) << trial;
    EXPECT_NEAR(R.determinant(), 1.0, 1e-9) << trial;
  }
}

TEST(HandFrame, FusingALeverFrameKeepsTheHandleAxis) {
  // Vision (ARMAR task frame of a lever): z = door normal toward the camera (−z of the camera),
  // x = along the horizontal lever. Hand (ARMAR force frame): z = pull direction ≈ the same
  // normal, x = up. Fused axis by axis as the paper does, the two x axes (90° apart) average to
  // 45°; in the vision convention the fused x stays along the lever.
  const Eigen::Vector3d truth(0.1, 0.05, 1.2);
  Eigen::Matrix3d Rv;
  Rv.col(2) = Eigen::Vector3d(0, 0, -1);
  Rv.col(0) = Eigen::Vector3d(1, 0, 0);
  Rv.col(1) = Rv.col(2).cross(Rv.col(0));
  PoseWithCovariance vision;
  vision.position = truth + Eigen::Vector3d(0.004, 0, 0);
  vision.orientation = Eigen::Quaterniond(Rv);
  Eigen::Matrix<double, 6, 6> cv = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  cv.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * 1e-3;
  vision.covariance = cv;
  HandFrame hand;
  hand.ok = hand.has_orientation = true;
  Eigen::Matrix3d Rf;
  Rf.col(2) = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()) * Eigen::Vector3d(0, 0, -1);
  Rf.col(0) = Eigen::Vector3d(0, -1, 0);
  Rf.col(1) = Rf.col(2).cross(Rf.col(0));
  hand.pose.position = truth - Eigen::Vector3d(0.004, 0, 0);
  hand.pose.orientation = Eigen::Quaterniond(Rf);
  hand.pose.covariance = cv;
  for (const bool cov : {false, true}) {
    FusionOptions o;
    o.use_covariance = cov;
    const auto fused = FuseVisionAndHand(vision, true, hand, o);
    ASSERT_TRUE(fused);
    const Eigen::Matrix3d R = fused->pose.orientation.toRotationMatrix();
    EXPECT_GT(R.col(0).dot(Rv.col(0)), std::cos(0.05)) << cov;        // along the lever
    EXPECT_GT(R.col(2).dot(Rv.col(2)), std::cos(0.05)) << cov;        // between the two normals
    if (!cov) continue;  // V_g = 1 at 8 mm disagreement: the vision frame itself
    EXPECT_LT((fused->pose.position - truth).norm(), 1e-9);  // equal weights: the midpoint
    // The paper's axis-by-axis sum without the convention step: x 45° off the lever.
    const FusedFrame raw = FuseTaskFrames(vision, hand.pose, o);
    EXPECT_LT(raw.pose.orientation.toRotationMatrix().col(0).dot(Rv.col(0)), std::cos(0.5));
  }
}

TEST(HandFrame, FusionWithOneInputMissing) {
  PoseWithCovariance vision;
  vision.position = Eigen::Vector3d(0, 0, 1);
  HandFrame none;
  EXPECT_FALSE(FuseVisionAndHand(std::nullopt, false, none));
  const auto v_only = FuseVisionAndHand(vision, true, none);
  ASSERT_TRUE(v_only);
  EXPECT_EQ(v_only->mode, "vision only");
  EXPECT_DOUBLE_EQ(v_only->vision_gain, 1.0);
  EXPECT_TRUE(v_only->pose.position.isApprox(vision.position));
  // Hand only: its position; its orientation in the convention of the last vision frame.
  const auto traj = PullTrajectory(Eigen::Vector3d(-0.5, 0.1, 1.6), 0.7, 0.0, 8301);
  const HandFrame h = HandTaskFrameAt(traj, 2.0);
  ASSERT_TRUE(h.has_orientation);
  Eigen::Matrix3d Rv;
  Rv.col(2) = Eigen::Vector3d(0, 0, -1);
  Rv.col(0) = Eigen::Vector3d(1, 0, 0);
  Rv.col(1) = Rv.col(2).cross(Rv.col(0));
  const auto h_only = FuseVisionAndHand(std::nullopt, false, h, {}, Eigen::Quaterniond(Rv));
  ASSERT_TRUE(h_only);
  EXPECT_EQ(h_only->mode, "hand only");
  EXPECT_DOUBLE_EQ(h_only->vision_gain, 0.0);
  EXPECT_TRUE(h_only->pose.position.isApprox(h.pose.position));
  const Eigen::Matrix3d R = h_only->pose.orientation.toRotationMatrix();
  EXPECT_NEAR(std::abs(R.col(2).dot(h.pose.orientation.toRotationMatrix().col(2))), 1.0, 1e-9);
  EXPECT_GT(R.col(0).dot(Rv.col(0)), 0.9);
  // Vision without an orientation (no N_p yet) and a hand frame: positions fused, the hand's z.
  vision.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  FusionOptions o;
  o.use_covariance = true;
  o.gate_chi2 = 0;
  const auto both = FuseVisionAndHand(vision, false, h, o);
  ASSERT_TRUE(both);
  EXPECT_EQ(both->mode, "covariance");
  EXPECT_GT(both->vision_gain, 0.0);
  EXPECT_LT(both->vision_gain, 1.0);
  EXPECT_NEAR(std::abs(both->pose.orientation.toRotationMatrix().col(2).dot(h.pose.orientation.toRotationMatrix().col(2))), 1.0,
              1e-6);
}

}  // namespace
}  // namespace ajar::fusion
