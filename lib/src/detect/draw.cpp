#include "ajar/detect/draw.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace ajar {

cv::Scalar ClassColour(const std::string& class_name) {
  if (class_name == "door") return {220, 120, 30};
  if (class_name == "handle") return {0, 140, 255};
  if (class_name == "cabinet_door") return {60, 190, 40};
  if (class_name == "refrigerator_door") return {200, 40, 200};
  // Any other class: a saturated colour from a hash of the name (stable across runs).
  const std::size_t h = std::hash<std::string>{}(class_name);
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<double>(h % 180), 220, 230)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const auto c = bgr.at<cv::Vec3b>(0, 0);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

void DrawDetections(cv::Mat& bgr, const std::vector<Detection>& detections) {
  if (bgr.empty() || bgr.type() != CV_8UC3) throw std::invalid_argument("DrawDetections: expected a CV_8UC3 image");
  const double side = std::max(bgr.cols, bgr.rows);
  const int thickness = std::max(1, static_cast<int>(std::lround(side / 400.0)));
  const double font = std::max(0.35, side / 1600.0);
  std::vector<std::size_t> order(detections.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return detections[a].score < detections[b].score; });
  for (std::size_t i : order) {
    const auto& d = detections[i];
    const cv::Scalar colour = ClassColour(d.class_name);
    const cv::Point p1(static_cast<int>(std::lround(d.box.x)), static_cast<int>(std::lround(d.box.y)));
    const cv::Point p2(static_cast<int>(std::lround(d.box.x + d.box.w)), static_cast<int>(std::lround(d.box.y + d.box.h)));
    cv::rectangle(bgr, p1, p2, colour, thickness, cv::LINE_AA);
    char text[128];
    std::snprintf(text, sizeof(text), "%s %.2f", d.class_name.c_str(), d.score);
    int baseline = 0;
    const cv::Size ts = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, font, 1, &baseline);
    // Label above the box, or inside it at the top when there is no room above.
    int ty = p1.y - 2 >= ts.height + baseline ? p1.y - 2 : p1.y + ts.height + 2;
    const int tx = std::clamp(p1.x, 0, std::max(0, bgr.cols - ts.width));
    cv::rectangle(bgr, cv::Point(tx, ty - ts.height - 2), cv::Point(tx + ts.width + 2, ty + baseline - 1), colour,
                  cv::FILLED);
    const double lum = 0.114 * colour[0] + 0.587 * colour[1] + 0.299 * colour[2];
    cv::putText(bgr, text, cv::Point(tx + 1, ty - 1), cv::FONT_HERSHEY_SIMPLEX, font,
                lum > 140 ? cv::Scalar(0, 0, 0) : cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
}

}  // namespace ajar
