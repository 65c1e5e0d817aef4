// Tests of the context module (Klingbeil §III-A): location prior, height prior, k-means, band search.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ajar/context/clustering.hpp"
#include "ajar/context/location_prior.hpp"
#include "test_util.hpp"

namespace ajar::context {
namespace {

TEST(LocationPrior, LaplaceSmoothedMaximumLikelihood) {
  LocationPriorOptions o;
  o.grid_cols = 4;
  o.grid_rows = 2;
  const std::vector<Eigen::Vector2d> c = {{0.1, 0.1}, {0.1, 0.2}, {0.9, 0.9}};
  const LocationPrior p = FitLocationPrior(c, o);
  ASSERT_EQ(p.p.size(), 8u);
  EXPECT_NEAR(p.CellProbability(0.1, 0.1), 3.0 / 11.0, 1e-12);  // (2 + 1) / (3 + 8)
  EXPECT_NEAR(p.CellProbability(0.9, 0.9), 2.0 / 11.0, 1e-12);
  EXPECT_NEAR(p.CellProbability(0.5, 0.2), 1.0 / 11.0, 1e-12);
  double sum = 0;
  for (double x : p.p) sum += x;
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_NEAR(p.DensityRatio(0.1, 0.1), 24.0 / 11.0, 1e-12);
  EXPECT_NEAR(p.CellProbability(-3, 7), p.CellProbability(0, 0.99), 1e-12);  // clamped
}

TEST(LocationPrior, NoSamplesIsUniformAndBadOptionsThrow) {
  const LocationPrior p = FitLocationPrior({});
  EXPECT_NEAR(p.DensityRatio(0.3, 0.7), 1.0, 1e-12);
  LocationPriorOptions o;
  o.grid_cols = 0;
  EXPECT_THROW(FitLocationPrior({}, o), std::invalid_argument);
  o = {};
  o.laplace_pseudocount = 0;
  EXPECT_THROW(FitLocationPrior({}, o), std::invalid_argument);
}

TEST(LocationPrior, SaveLoadRoundTripAndErrors) {
  const auto dir = test::TempDir("prior");
  const LocationPrior p = FitLocationPrior({{0.5, 0.6}, {0.52, 0.61}});
  SaveLocationPrior(p, dir / "p.json");
  const LocationPrior q = LoadLocationPrior(dir / "p.json");
  EXPECT_EQ(q.cols, 32);
  EXPECT_EQ(q.samples, 2);
  for (std::size_t i = 0; i < p.p.size(); ++i) ASSERT_NEAR(p.p[i], q.p[i], 1e-15);
  test::WriteFile(dir / "bad.json", R"({"schema": "ajar/handle_prior/1", "cols": 2, "rows": 2, "p": [0.5, 0.5]})");
  EXPECT_THROW(LoadLocationPrior(dir / "bad.json"), std::runtime_error);
  EXPECT_THROW(LoadLocationPrior(dir / "missing.json"), std::runtime_error);
}

TEST(LocationPrior, ReadsYoloLabels) {
  const auto dir = test::TempDir("yolo");
  test::WriteFile(dir / "a.txt", "1 0.5 0.6 0.1 0.1\n0 0.5 0.5 0.5 0.9\n\n");
  test::WriteFile(dir / "b.txt", "1 0.25 0.75 0.1 0.1\n");
  const auto c = ReadYoloCentres(dir, 1);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_DOUBLE_EQ(c[0].x(), 0.5);
  EXPECT_DOUBLE_EQ(c[1].y(), 0.75);
  test::WriteFile(dir / "c.txt", "1 0.2 oops\n");
  EXPECT_THROW(ReadYoloCentres(dir, 1), std::runtime_error);
  EXPECT_THROW(ReadYoloCentres(dir / "nope", 1), std::runtime_error);
  // With a list for the errors, bad files are named there and left out whole; the rest is read.
  test::WriteFile(dir / "d.txt", "1 0.3 0.3 0.1 0.1\n1 1.5 0.5 0.1 0.1\n");  // a centre outside the image
  test::WriteFile(dir / "e.txt", "1 0.3 0.3 0.0 0.1\n");                      // an empty box
  std::vector<std::string> errors;
  const auto ok = ReadYoloCentres(dir, 1, &errors);
  EXPECT_EQ(ok.size(), 2u) << "a.txt and b.txt";
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_NE(errors[0].find("c.txt: line 1: expected 'class cx cy w h'"), std::string::npos) << errors[0];
  EXPECT_NE(errors[1].find("d.txt: line 2: centre (cx, cy) must be in [0, 1]"), std::string::npos) << errors[1];
  EXPECT_NE(errors[2].find("e.txt: line 1: w and h must be > 0"), std::string::npos) << errors[2];
}

TEST(LocationPrior, DoorDetectTrainLabels) {
  const auto shared = test::SharedDir();
  if (shared.empty()) GTEST_SKIP() << "../shared/datasets absent: DoorDetect labels not available";
  const auto labels = shared / "datasets/doordetect/train/labels";
  if (!std::filesystem::exists(labels)) GTEST_SKIP() << labels << " absent";
  const auto c = ReadYoloCentres(labels, 1);
  ASSERT_GT(c.size(), 100u);
  const LocationPrior p = FitLocationPrior(c);
  // Handles are likelier mid-image than in the top row.
  EXPECT_GT(p.DensityRatio(0.5, 0.55), p.DensityRatio(0.5, 0.02));
}

TEST(Reweight, BayesPosterior) {
  EXPECT_NEAR(ReweightScore(0.7, 1.0), 0.7, 1e-12);
  EXPECT_GT(ReweightScore(0.5, 3.0), 0.5);
  EXPECT_LT(ReweightScore(0.5, 0.2), 0.5);
  EXPECT_NEAR(ReweightScore(0.5, 3.0), 0.75, 1e-12);
  EXPECT_DOUBLE_EQ(ReweightScore(0.0, 5.0), 0.0);
  EXPECT_DOUBLE_EQ(ReweightScore(1.0, 0.1), 1.0);
}

TEST(HeightPrior, BandFromCameraHeightAndGravity) {
  Rig rig;
  EXPECT_FALSE(HeightPriorRatio(rig, {320, 240}).has_value());
  rig.camera_height_m = 1.4;  // level camera: the centre ray stays at 1.4 m, above the band
  HeightPriorOptions o;
  EXPECT_NEAR(*HeightPriorRatio(rig, {319.5, 239.5}, o), o.floor_ratio, 1e-12);
  // A ray pointing 20° down passes the band 0.8..1.2 m between t = 0.58 and 1.75 m.
  const double v = 239.5 + 525.0 * std::tan(20.0 * M_PI / 180.0);
  const double r = *HeightPriorRatio(rig, {319.5, v}, o);
  EXPECT_GT(r, 0.3);
  EXPECT_LT(r, 0.4);
  // Known range: inside / outside the band.
  EXPECT_DOUBLE_EQ(*HeightPriorRatio(rig, {319.5, v}, o, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(*HeightPriorRatio(rig, {319.5, v}, o, 3.0), o.floor_ratio);
  const std::vector<Detection> dets = {{"handle", 0.5, {300, 229, 40, 20}}, {"handle", 0.5, {300, v - 10, 40, 20}}};
  const auto out = ApplyHeightPrior(dets, rig, o);
  EXPECT_LT(out[0].score, out[1].score);
}

std::vector<Detection> Jitter(const Box2d& b, int n, double score, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 2.0);
  std::vector<Detection> out;
  for (int i = 0; i < n; ++i) out.push_back({"handle", score, {b.x + g(rng), b.y + g(rng), b.w + g(rng), b.h + g(rng)}});
  return out;
}

TEST(KMeans, WeightsAreSummedConfidenceAndBoxesWeightedMeans) {
  std::mt19937_64 rng(3);
  auto raw = Jitter({100, 200, 60, 20}, 8, 0.6, rng);
  const auto b = Jitter({400, 210, 60, 20}, 3, 0.3, rng);
  raw.insert(raw.end(), b.begin(), b.end());
  const std::vector<Detection> seeds = {raw[0], raw[9]};
  const auto c = ClusterDetections(raw, seeds);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_NEAR(c[0].weight, 8 * 0.6, 1e-9);
  EXPECT_NEAR(c[1].weight, 3 * 0.3, 1e-9);
  EXPECT_EQ(c[0].members, 8);
  EXPECT_NEAR(c[0].box.x, 100, 2.5);
  EXPECT_NEAR(c[1].box.Centre().x(), 430, 3.0);
  EXPECT_LT(c[0].score, 1.0);
  EXPECT_GT(c[0].score, c[1].score);
  EXPECT_TRUE(ClusterDetections(raw, {}).empty());
}

TEST(KMeans, ExactMeanOfTwoBoxes) {
  const std::vector<Detection> raw = {{"handle", 0.75, {0, 0, 10, 10}}, {"handle", 0.25, {4, 8, 10, 10}}};
  KMeansOptions plain;
  plain.min_member_iou = 0.0;  // plain k-means: every raw box joins its nearest cluster
  const auto c = ClusterDetections(raw, {raw[0]}, plain);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_NEAR(c[0].box.x, 1.0, 1e-9);
  EXPECT_NEAR(c[0].box.y, 2.0, 1e-9);
  EXPECT_NEAR(c[0].weight, 1.0, 1e-12);
  // With the IoU gate (default) the far box stays out of the cluster.
  const auto g = ClusterDetections(raw, {raw[0]});
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].members, 1);
  EXPECT_NEAR(g[0].box.x, 0.0, 1e-9);
}

TEST(BandSearch, AtMostTwoHandlesAtTheSameHeight) {
  std::vector<DetectionCluster> c(4);
  c[0].box = {100, 200, 40, 20}, c[0].weight = 5;
  c[1].box = {300, 420, 40, 20}, c[1].weight = 4;   // heavy but lower: not in the band
  c[2].box = {400, 205, 40, 20}, c[2].weight = 2;   // in the band
  c[3].box = {500, 198, 40, 20}, c[3].weight = 1.9; // in the band too, but only two are returned
  const auto s = SelectHandlesInBand(c);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_DOUBLE_EQ(s[0].weight, 5);
  EXPECT_DOUBLE_EQ(s[1].weight, 2);
  c[2].weight = c[3].weight = 0.5;  // weak: only the first
  EXPECT_EQ(SelectHandlesInBand(c).size(), 1u);
  EXPECT_TRUE(SelectHandlesInBand({}).empty());
  BandSearchOptions bad;
  bad.max_handles = 0;
  EXPECT_THROW(SelectHandlesInBand(c, bad), std::invalid_argument);
}

TEST(Nms, KeepsBestOfOverlappingBoxes) {
  const std::vector<Detection> d = {{"handle", 0.5, {0, 0, 10, 10}}, {"handle", 0.9, {1, 1, 10, 10}},
                                    {"handle", 0.4, {50, 50, 10, 10}}, {"door", 0.3, {1, 1, 10, 10}}};
  const auto k = NonMaxSuppression(d);
  ASSERT_EQ(k.size(), 3u);
  EXPECT_DOUBLE_EQ(k[0].score, 0.9);
}

}  // namespace
}  // namespace ajar::context
