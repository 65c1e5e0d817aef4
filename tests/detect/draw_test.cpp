// Detector pictures (issue 35): a note when nothing was found, boxes and labels otherwise.
#include "ajar/detect/draw.hpp"

#include <gtest/gtest.h>

namespace ajar {
namespace {

TEST(DrawDetections, AnImageWithoutDetectionsSaysSoAndBoxesAreDrawn) {
  const cv::Mat grey(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  cv::Mat empty = grey.clone();
  DrawDetections(empty, {});
  EXPECT_GT(cv::norm(empty, grey, cv::NORM_L1), 0) << "the 'no detections' note";
  cv::Mat quiet = grey.clone();
  DetectionDrawOptions o;
  o.note_when_empty = false;
  DrawDetections(quiet, {}, o);
  EXPECT_EQ(cv::norm(quiet, grey, cv::NORM_L1), 0);
  cv::Mat boxes = grey.clone();
  std::vector<Detection> d;
  for (int i = 0; i < 30; ++i) d.push_back(Detection{i % 2 ? "handle" : "door", 0.5 + i / 100.0, Box2d{100.0 + i, 80.0 + i, 40, 30}});
  DrawDetections(boxes, d);
  EXPECT_GT(cv::norm(boxes, grey, cv::NORM_L1), cv::norm(empty, grey, cv::NORM_L1));
  cv::Mat wrong(10, 10, CV_8UC1);
  EXPECT_THROW(DrawDetections(wrong, d), std::invalid_argument);
}

}  // namespace
}  // namespace ajar
