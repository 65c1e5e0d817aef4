// Keypoints α β γ, turn side, handle kind (Klingbeil §III-B, DESIGN §3.3).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "ajar/features/keypoints.hpp"
#include "test_util.hpp"

namespace ajar::features {
namespace {

KeypointModel Model(double a, double b, double g) {
  KeypointModel m;
  KeypointParams p;
  p.alpha = a, p.beta = b, p.gamma = g, p.sigma_alpha = 0.02, p.sigma_beta = 0.1;
  m.params[HandleKind::kLever] = p;
  return m;
}

TEST(Keypoints, FormulaAndMirror) {
  const KeypointModel m = Model(0.2, 0.4, 0.8);
  const Box2d box{100, 50, 80, 20};
  const Keypoints k = ComputeKeypoints(box, HandleKind::kLever, TurnSide::kAxisLeft, m);
  EXPECT_DOUBLE_EQ(k.p1_img.x(), 116);
  EXPECT_DOUBLE_EQ(k.p1_img.y(), 58);
  ASSERT_TRUE(k.p2_img);
  EXPECT_DOUBLE_EQ(k.p2_img->x(), 164);
  const Keypoints r = ComputeKeypoints(box, HandleKind::kLever, TurnSide::kAxisRight, m);
  EXPECT_DOUBLE_EQ(r.p1_img.x(), 164);  // 1 − α
  EXPECT_DOUBLE_EQ(r.p2_img->x(), 116); // 1 − γ
  EXPECT_NEAR(k.p1_cov_px2(0, 0), std::pow(0.02 * 80, 2), 1e-12);
  const Keypoints kn = ComputeKeypoints(box, HandleKind::kKnob, TurnSide::kAxisLeft, m);  // default 0.5
  EXPECT_FALSE(kn.p2_img);
  EXPECT_DOUBLE_EQ(kn.p1_img.x(), 140);
}

TEST(Keypoints, LeastSquaresFitRecoversConstants) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 0.01);
  std::vector<KeypointSample> s;
  for (int i = 0; i < 400; ++i) {
    KeypointSample k;
    k.kind = i % 4 == 0 ? HandleKind::kKnob : HandleKind::kLever;
    k.box = {U(rng) * 500, U(rng) * 400, 20 + 80 * U(rng), 10 + 30 * U(rng)};
    k.side = U(rng) < 0.5 ? TurnSide::kAxisLeft : TurnSide::kAxisRight;
    const bool mir = k.kind == HandleKind::kLever && k.side == TurnSide::kAxisRight;
    const double a = k.kind == HandleKind::kKnob ? 0.5 : 0.15, g = 0.8;
    k.p1_img = {k.box.x + (mir ? 1 - a : a) * k.box.w + N(rng) * k.box.w, k.box.y + 0.45 * k.box.h};
    if (k.kind == HandleKind::kLever) k.p2_img = Eigen::Vector2d(k.box.x + (mir ? 1 - g : g) * k.box.w, 0);
    k.offset_m = 0.06;
    s.push_back(k);
  }
  const KeypointModel m = FitKeypointModel(s);
  ASSERT_EQ(m.params.count(HandleKind::kBar), 0u);
  const KeypointParams l = m.For(HandleKind::kLever);
  EXPECT_NEAR(l.alpha, 0.15, 0.003);
  EXPECT_NEAR(l.beta, 0.45, 1e-9);
  EXPECT_NEAR(l.gamma, 0.8, 1e-9);
  EXPECT_NEAR(l.sigma_alpha, 0.01, 0.002);
  EXPECT_NEAR(l.offset_m, 0.06, 1e-12);
  EXPECT_EQ(l.samples, 300);
  EXPECT_NEAR(m.For(HandleKind::kKnob).alpha, 0.5, 0.004);

  const auto dir = test::TempDir("kp");
  SaveKeypointModel(m, dir / "k.json");
  const KeypointModel r = LoadKeypointModel(dir / "k.json");
  EXPECT_DOUBLE_EQ(r.For(HandleKind::kLever).alpha, l.alpha);
  EXPECT_EQ(r.For(HandleKind::kLever).samples, 300);
  test::WriteFile(dir / "bad.json", R"({"schema": "ajar/keypoints/1", "kinds": {"spoon": {"alpha": 1, "beta": 1, "gamma": 1}}})");
  EXPECT_THROW(LoadKeypointModel(dir / "bad.json"), std::runtime_error);
}

TEST(Keypoints, ViewModelFitsObliqueViews) {
  // α grows linearly with the horizontal obliquity s: the view model recovers it, constants cannot.
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<KeypointSample> samples;
  for (int i = 0; i < 200; ++i) {
    KeypointSample k;
    k.box = {100, 100, 60, 20};
    k.view = KeypointView{U(rng), 0.3 * U(rng)};
    k.side = i % 2 ? TurnSide::kAxisLeft : TurnSide::kAxisRight;
    const double s = k.side == TurnSide::kAxisRight ? -k.view->s : k.view->s;
    const double a = 0.2 + 0.1 * s;
    k.p1_img = {100 + (k.side == TurnSide::kAxisRight ? 1 - a : a) * 60, 100 + (0.6 + 0.2 * k.view->t) * 20};
    samples.push_back(k);
  }
  const KeypointModel m = FitKeypointModel(samples);
  const KeypointParams p = m.For(HandleKind::kLever);
  ASSERT_EQ(p.alpha_view.size(), 4u);
  EXPECT_NEAR(p.alpha_view[0], 0.2, 1e-9);
  EXPECT_NEAR(p.alpha_view[1], 0.1, 1e-9);
  EXPECT_NEAR(p.beta_view[2], 0.2, 1e-9);
  EXPECT_LT(p.sigma_alpha_view, 1e-6);
  EXPECT_GT(p.sigma_alpha, 0.03);
  const Keypoints k = ComputeKeypoints({100, 100, 60, 20}, HandleKind::kLever, TurnSide::kAxisLeft, m, 0.0, KeypointView{0.5, 0});
  EXPECT_NEAR(k.p1_img.x(), 100 + 0.25 * 60, 1e-9);
  const Keypoints r = ComputeKeypoints({100, 100, 60, 20}, HandleKind::kLever, TurnSide::kAxisRight, m, 0.0, KeypointView{-0.5, 0});
  EXPECT_NEAR(r.p1_img.x(), 100 + 0.75 * 60, 1e-9);
  const auto dir = test::TempDir("kpview");
  SaveKeypointModel(m, dir / "k.json");
  EXPECT_NEAR(LoadKeypointModel(dir / "k.json").For(HandleKind::kLever).alpha_view[1], 0.1, 1e-9);
  // ViewOf: frontal view is (0, 0); a ray to the right of the normal gives s > 0.
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(1, 0, 0), R.col(1) = Eigen::Vector3d(0, -1, 0), R.col(2) = Eigen::Vector3d(0, 0, -1);
  EXPECT_NEAR(ViewOf(Eigen::Vector3d(0, 0, 1), R).s, 0.0, 1e-12);
  EXPECT_NEAR(ViewOf(Eigen::Vector3d(0.5, 0, 1), R).s, 0.5, 1e-12);
  EXPECT_NEAR(ViewOf(Eigen::Vector3d(0, -0.2, 1), R).t, 0.2, 1e-12);
}

TEST(Keypoints, TurnSideAndKind) {
  const Box2d door{100, 0, 300, 470};
  EXPECT_EQ(TurnSideFromDoorBox({350, 200, 40, 15}, door), TurnSide::kAxisRight);
  EXPECT_EQ(TurnSideFromDoorBox({110, 200, 40, 15}, door), TurnSide::kAxisLeft);
  EXPECT_EQ(TurnSideFromHinge("left"), TurnSide::kAxisRight);
  EXPECT_EQ(TurnSideFromHinge("right"), TurnSide::kAxisLeft);
  EXPECT_THROW(TurnSideFromHinge("up"), std::invalid_argument);
  EXPECT_EQ(TurnDirection(TurnSide::kAxisLeft), "clockwise");
  EXPECT_EQ(InferHandleKind({0, 0, 60, 20}, "door"), HandleKind::kLever);
  EXPECT_EQ(InferHandleKind({0, 0, 60, 20}, "cabinet_door"), HandleKind::kBar);
  EXPECT_EQ(InferHandleKind({0, 0, 20, 60}, "door"), HandleKind::kBar);
  EXPECT_EQ(InferHandleKind({0, 0, 22, 20}, "door"), HandleKind::kKnob);
  const std::vector<Detection> fronts = {{"door", 0.9, door}, {"cabinet_door", 0.9, {330, 180, 80, 60}}};
  const auto f = EnclosingFront({350, 200, 40, 15}, fronts);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->class_name, "cabinet_door");  // the smaller enclosing front
  EXPECT_FALSE(EnclosingFront({600, 10, 10, 10}, fronts));
  // A "front" box about the size of the handle is the handle itself: the door is taken.
  const std::vector<Detection> with_self = {{"door", 0.9, door}, {"cabinet_door", 0.3, {349, 199, 42, 17}}};
  const auto g = EnclosingFront({350, 200, 40, 15}, with_self);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->class_name, "door");
  EXPECT_EQ(EnclosingFront({350, 200, 40, 15}, with_self, 0.0)->class_name, "cabinet_door");
  EXPECT_EQ(ParseHandleKind("bar"), HandleKind::kBar);
  EXPECT_THROW(ParseHandleKind("x"), std::invalid_argument);
}

// Seeded property test of the knob-width line: boxes scattered around a knob's width in a view
// stay knobs, boxes beyond the margin are levers on doors and bars on other fronts, tall boxes bars.
TEST(Keypoints, KindFromTheKnobWidthLine) {
  const KnobWidthLine line;
  std::mt19937_64 rng(47);
  std::uniform_real_distribution<double> view(-3.5, 3.5), rel(-1.0, 1.0), extra(0.001, 0.1);
  for (int i = 0; i < 500; ++i) {
    const double s = view(rng);
    const double knob_w = line.At(s) + 0.95 * line.margin_m * rel(rng);
    EXPECT_EQ(InferHandleKindKnobLine(knob_w, 0.8 * knob_w, s, "door"), HandleKind::kKnob) << "s " << s << " w " << knob_w;
    const double wide = line.At(s) + line.margin_m + extra(rng);
    EXPECT_EQ(InferHandleKindKnobLine(wide, 0.06, s, "door"), HandleKind::kLever);
    EXPECT_EQ(InferHandleKindKnobLine(wide, 0.06, s, "cabinet_door"), HandleKind::kBar);
    EXPECT_EQ(InferHandleKindKnobLine(0.03, 0.03 * (1.5 + extra(rng)), s, "door"), HandleKind::kBar);
  }
  // A knob 60 deg off its axis is as wide as a lever seen head-on: the fixed width rule calls it a lever.
  const double s50 = std::tan(60 * M_PI / 180), w50 = line.At(s50);
  EXPECT_EQ(InferHandleKindKnobLine(w50, 0.065, s50, "door"), HandleKind::kKnob);
  EXPECT_EQ(InferHandleKindMetric(w50 - 0.05 * s50, 0.065, "door", 0.085, 0.0), HandleKind::kLever);
  EXPECT_EQ(InferHandleKindKnobLine(w50, 0.065, 0.0, "door"), HandleKind::kLever);
}

// Samples that are no handle are skipped by the fit (issue 37: zero-size or out-of-box labels gave
// alpha = 32 and keypoints 800 px outside a 34 x 9 box), and a model file with such values is refused.
TEST(Keypoints, UnusableSamplesAreSkippedAndAbsurdModelsRefused) {
  KeypointSample ok;
  ok.kind = HandleKind::kBar;
  ok.box = {100, 100, 40, 10};
  ok.p1_img = Eigen::Vector2d(120, 105);
  std::string why;
  EXPECT_TRUE(UsableKeypointSample(ok, &why)) << why;
  auto bad = [&](auto change, const std::string& reason) {
    KeypointSample s = ok;
    change(s);
    std::string w;
    EXPECT_FALSE(UsableKeypointSample(s, &w)) << reason;
    EXPECT_NE(w.find(reason), std::string::npos) << w;
  };
  bad([](KeypointSample& s) { s.box.w = 0; }, "smaller than 1 x 1");
  bad([](KeypointSample& s) { s.box.h = -3; }, "smaller than 1 x 1");
  bad([](KeypointSample& s) { s.box.x = std::nan(""); }, "not finite");
  bad([](KeypointSample& s) { s.p1_img = Eigen::Vector2d(-829, 560); }, "p1_img");
  bad([](KeypointSample& s) { s.p2_img = Eigen::Vector2d(100 + 40 * 1.6, 105); }, "p2_img");
  std::vector<KeypointSample> samples(5, ok);
  KeypointSample absurd = ok;
  absurd.box = {1000, 560, 34, 9};
  absurd.p1_img = Eigen::Vector2d(-829, 560);
  samples.push_back(absurd);
  const KeypointModel m = FitKeypointModel(samples);
  EXPECT_NEAR(m.For(HandleKind::kBar).alpha, 0.5, 1e-12);
  EXPECT_EQ(m.For(HandleKind::kBar).samples, 5);

  const auto dir = test::TempDir("kp_absurd");
  const auto file = test::WriteFile(dir / "kp.json", R"({"schema": "ajar/keypoints/1", "kinds": {"bar": {"alpha": 32, "beta": 0.5, "gamma": 0.5}}})");
  try {
    LoadKeypointModel(file);
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("alpha = 32"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ajar::features
