// Detection metrics on hand-computed cases (DESIGN §6).
#include "ajar/eval/detection_metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "test_util.hpp"

using ajar::Box2d;
using ajar::Detection;
using ajar::EvalImage;
using ajar::GroundTruthBox;

namespace {
Detection Det(const std::string& c, double s, Box2d b) { return Detection{c, s, b}; }
GroundTruthBox Gt(const std::string& c, Box2d b) { return GroundTruthBox{c, b}; }
}  // namespace

TEST(VocAp, AllPointInterpolationByHand) {
  // TP, FP, TP over 2 labels: recall .5 .5 1, precision 1 .5 2/3 -> envelope 1 (r<=.5), 2/3 (r<=1).
  EXPECT_NEAR(ajar::VocAllPointAp({0.5, 0.5, 1.0}, {1.0, 0.5, 2.0 / 3.0}), 0.5 + 0.5 * 2.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(ajar::VocAllPointAp({1.0}, {1.0}), 1.0);
  EXPECT_DOUBLE_EQ(ajar::VocAllPointAp({}, {}), 0.0);
  // FP first, then TP of the only label: precision .5 at recall 1.
  EXPECT_DOUBLE_EQ(ajar::VocAllPointAp({0.0, 1.0}, {0.0, 0.5}), 0.5);
  EXPECT_THROW(ajar::VocAllPointAp({0.5}, {}), std::invalid_argument);
}

TEST(EvaluateClass, RankingDuplicatesAndWrongClasses) {
  EvalImage a{"a", {}, {Gt("handle", {0, 0, 10, 10}), Gt("handle", {50, 50, 10, 10}), Gt("door", {0, 0, 100, 100})}};
  a.detections = {Det("handle", 0.9, {0, 0, 10, 10}),       // TP (label 1)
                  Det("handle", 0.8, {1, 1, 10, 10}),       // duplicate of label 1 -> FP
                  Det("handle", 0.7, {50, 50, 10, 9}),      // TP (label 2), IoU 0.9
                  Det("door", 0.95, {50, 50, 10, 10})};     // other class: ignored for handle
  EvalImage b{"b", {Det("handle", 0.85, {5, 5, 5, 5})}, {}};  // no labels here -> FP
  const auto m = ajar::EvaluateClass({a, b}, "handle");
  EXPECT_EQ(m.num_truth, 2);
  EXPECT_EQ(m.num_detections, 4);
  EXPECT_EQ(m.true_positives, 2);
  // Ranked: .9 TP, .85 FP, .8 FP, .7 TP -> recall .5 .5 .5 1, precision 1 .5 1/3 .5.
  ASSERT_EQ(m.curve.recall.size(), 4u);
  EXPECT_DOUBLE_EQ(m.curve.precision[2], 1.0 / 3.0);
  EXPECT_NEAR(m.ap, 0.5 * 1.0 + 0.5 * 0.5, 1e-12);
  const auto door = ajar::EvaluateClass({a, b}, "door");
  EXPECT_DOUBLE_EQ(door.ap, 0.0);  // its one detection misses (IoU 0.01)
  const auto none = ajar::EvaluateClass({a, b}, "refrigerator_door");
  EXPECT_TRUE(std::isnan(none.ap));
}

TEST(EvaluateClass, IouThresholdIsInclusive) {
  // Detection [0,10]x[0,10] vs label [0,10]x[0,20] -> IoU exactly 0.5.
  EvalImage a{"a", {Det("handle", 0.5, {0, 0, 10, 10})}, {Gt("handle", {0, 0, 10, 20})}};
  EXPECT_DOUBLE_EQ(ajar::EvaluateClass({a}, "handle", 0.5).ap, 1.0);
  EXPECT_DOUBLE_EQ(ajar::EvaluateClass({a}, "handle", 0.51).ap, 0.0);
}

TEST(EvaluateDetections, MapSkipsClassesWithoutLabels) {
  EvalImage a{"a", {Det("door", 0.9, {0, 0, 100, 100}), Det("handle", 0.9, {0, 0, 5, 5})},
              {Gt("door", {0, 0, 100, 100}), Gt("handle", {50, 50, 10, 10})}};
  const auto e = ajar::EvaluateDetections({a}, {"door", "handle", "cabinet_door"});
  ASSERT_EQ(e.classes.size(), 3u);
  EXPECT_DOUBLE_EQ(e.classes[0].ap, 1.0);
  EXPECT_DOUBLE_EQ(e.classes[1].ap, 0.0);
  EXPECT_TRUE(std::isnan(e.classes[2].ap));
  EXPECT_DOUBLE_EQ(e.map, 0.5);
  EXPECT_EQ(e.images, 1);
  ajar::DetectionEvalOptions bad;
  bad.ap_iou = 2;
  EXPECT_THROW(ajar::EvaluateDetections({a}, {"door"}, bad), std::invalid_argument);
}

TEST(TopBoxRates, RecognitionAndHighestConfidenceSelection) {
  const Box2d h{10, 10, 20, 10};
  std::vector<EvalImage> imgs = {
      {"hit", {Det("handle", 0.9, h), Det("handle", 0.2, {60, 60, 5, 5})}, {Gt("handle", h)}},
      {"top_misses", {Det("handle", 0.9, {60, 60, 5, 5}), Det("handle", 0.8, h)}, {Gt("handle", h)}},
      {"no_handle_box", {Det("door", 0.9, h)}, {Gt("handle", h)}},
      {"low_score_hit", {Det("handle", 0.1, h)}, {Gt("handle", h)}},
      {"negative", {Det("handle", 0.3, h)}, {Gt("door", h)}},
      {"negative_clean", {}, {}},
  };
  const auto rec = ajar::RecognitionRate(imgs);
  EXPECT_EQ(rec.images, 4);
  EXPECT_EQ(rec.hits, 2);  // "hit" and "low_score_hit" (no operating threshold for Klingbeil)
  EXPECT_DOUBLE_EQ(rec.rate, 0.5);
  EXPECT_EQ(rec.negative_images, 2);
  EXPECT_EQ(rec.false_alarms, 1);
  const auto det = ajar::DetectionRateHighestConfidence(imgs, "handle", 0.5, 0.25);
  EXPECT_EQ(det.images, 4);
  EXPECT_EQ(det.hits, 1);  // "low_score_hit" is below the operating threshold
  EXPECT_EQ(det.false_alarms, 1);
  // Equal scores: the larger box wins (KMR iiwa secondary criterion).
  std::vector<EvalImage> tie = {{"tie", {Det("handle", 0.6, {12, 12, 4, 4}), Det("handle", 0.6, h)}, {Gt("handle", h)}}};
  EXPECT_EQ(ajar::DetectionRateHighestConfidence(tie).hits, 1);
  EXPECT_TRUE(std::isnan(ajar::RecognitionRate({}).rate));
}

TEST(YoloLabels, ReadsNormalisedBoxesAndRejectsBadLines) {
  const auto dir = ajar::test::TempDir("yolo_labels");
  const std::vector<std::string> names = {"door", "handle"};
  const auto f = ajar::test::WriteFile(dir / "a.txt", "1 0.5 0.25 0.1 0.2\n\n0 0.5 0.5 1 1\n");
  const auto g = ajar::ReadYoloLabels(f, names, 200, 100);
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[0].class_name, "handle");
  EXPECT_DOUBLE_EQ(g[0].box.x, 90.0);
  EXPECT_DOUBLE_EQ(g[0].box.y, 15.0);
  EXPECT_DOUBLE_EQ(g[0].box.w, 20.0);
  EXPECT_DOUBLE_EQ(g[0].box.h, 20.0);
  EXPECT_DOUBLE_EQ(g[1].box.w, 200.0);
  EXPECT_TRUE(ajar::ReadYoloLabels(dir / "missing.txt", names, 10, 10).empty());
  try {
    ajar::ReadYoloLabels(ajar::test::WriteFile(dir / "b.txt", "0 0.5 0.5 0.1 0.1\n7 0.5 0.5 0.1 0.1\n"), names, 10, 10);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("b.txt: line 2: class id 7"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ajar::ReadYoloLabels(ajar::test::WriteFile(dir / "c.txt", "0 0.5 x\n"), names, 10, 10), std::runtime_error);
}

TEST(YoloLabels, WrittenDetectionsReadBackWithinRoundingOnRandomBoxes) {
  // Property: FormatYoloLabels -> ReadYoloLabels returns every box to 6-decimal rounding of the
  // normalised values (<= 0.5e-6 of the image side per coordinate, and the centre's error adds to
  // the corner's), on seeded random boxes and image sizes.
  std::mt19937 rng(20261225);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<std::string> names = {"door", "handle", "cabinet_door", "refrigerator_door"};
  const auto dir = ajar::test::TempDir("yolo_roundtrip");
  for (int trial = 0; trial < 200; ++trial) {
    const int w = 1 + static_cast<int>(u(rng) * 4000), h = 1 + static_cast<int>(u(rng) * 3000);
    std::vector<Detection> dets;
    for (int k = static_cast<int>(u(rng) * 6); k-- > 0;) {
      const double bw = 1 + u(rng) * w, bh = 1 + u(rng) * h;
      dets.push_back(Det(names[static_cast<std::size_t>(u(rng) * 4) % 4], u(rng), Box2d{u(rng) * w - bw / 2, u(rng) * h - bh / 2, bw, bh}));
    }
    const std::string text = ajar::FormatYoloLabels(dets, names, w, h);
    const auto back = ajar::ReadYoloLabels(ajar::test::WriteFile(dir / "l.txt", text), names, w, h);
    ASSERT_EQ(back.size(), dets.size()) << text;
    for (std::size_t i = 0; i < dets.size(); ++i) {
      EXPECT_EQ(back[i].class_name, dets[i].class_name);
      EXPECT_NEAR(back[i].box.x, dets[i].box.x, 1e-6 * w);
      EXPECT_NEAR(back[i].box.y, dets[i].box.y, 1e-6 * h);
      EXPECT_NEAR(back[i].box.w, dets[i].box.w, 0.5e-6 * w + 1e-9);
      EXPECT_NEAR(back[i].box.h, dets[i].box.h, 0.5e-6 * h + 1e-9);
    }
    const auto coco = ajar::CocoResults(trial, "a.png", dets, names);
    ASSERT_EQ(coco.size(), dets.size());
    for (std::size_t i = 0; i < dets.size(); ++i) {
      EXPECT_EQ(names[coco[i]["category_id"].get<int>()], dets[i].class_name);
      EXPECT_EQ(coco[i]["bbox"][2].get<double>(), dets[i].box.w);
      EXPECT_EQ(coco[i]["score"].get<double>(), dets[i].score);
    }
  }
  EXPECT_EQ(ajar::FormatYoloLabels({Det("handle", 0.5, Box2d{10, 20, 30, 40})}, names, 100, 200, false),
            "1 0.250000 0.200000 0.300000 0.200000\n");
  EXPECT_THROW(ajar::FormatYoloLabels({Det("window", 0.5, Box2d{0, 0, 1, 1})}, names, 10, 10), std::invalid_argument);
  EXPECT_THROW(ajar::CocoResults(0, "a", {Det("window", 0.5, Box2d{0, 0, 1, 1})}, names), std::invalid_argument);
}
