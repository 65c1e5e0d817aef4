#include "ajar/detect/draw.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "ajar/core/overlay.hpp"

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

void DrawDetections(cv::Mat& bgr, const std::vector<Detection>& detections, const DetectionDrawOptions& options) {
  if (bgr.empty() || bgr.type() != CV_8UC3) throw std::invalid_argument("DrawDetections: expected a CV_8UC3 image");
  const OverlayStyle style = OverlayStyle::For(bgr.size());
  std::vector<std::size_t> order(detections.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return detections[a].score < detections[b].score; });
  auto rect = [](const Box2d& b) {
    return cv::Rect(cv::Point(static_cast<int>(std::lround(b.x)), static_cast<int>(std::lround(b.y))),
                    cv::Point(static_cast<int>(std::lround(b.x + b.w)), static_cast<int>(std::lround(b.y + b.h))));
  };
  for (std::size_t i : order) cv::rectangle(bgr, rect(detections[i].box), ClassColour(detections[i].class_name), style.thickness, cv::LINE_AA);
  LabelLayout layout(bgr.size());
  if (!options.caption.empty()) layout.Reserve(DrawCaption(bgr, options.caption, style));
  // The legend's corner is kept free of labels (its size from the rows it will have).
  std::vector<std::string> classes;
  for (const auto& d : detections)
    if (std::find(classes.begin(), classes.end(), d.class_name) == classes.end()) classes.push_back(d.class_name);
  std::vector<LegendRow> rows;
  for (const auto& c : classes)
    rows.emplace_back(c + " (" + std::to_string(std::count_if(detections.begin(), detections.end(),
                                                              [&](const Detection& d) { return d.class_name == c; })) + ")",
                      ClassColour(c));
  if (options.legend && !rows.empty()) {
    int w = 0;
    for (const auto& r : rows) w = std::max(w, LabelSize(r.first + "  ", style).width);
    const int h = (LabelSize("M", style).height + 3) * (static_cast<int>(rows.size()) + 1) + 3;
    layout.Reserve(cv::Rect(bgr.cols - w - 30, bgr.rows - h - 4, w + 30, h + 4));
  }
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    const auto& d = detections[*it];
    char text[128];
    std::snprintf(text, sizeof(text), "%s %.2f", d.class_name.c_str(), d.score);
    if (const auto at = layout.Place(rect(d.box), LabelSize(text, style))) DrawLabel(bgr, text, *at, ClassColour(d.class_name), style);
  }
  if (options.legend && !rows.empty()) {
    if (layout.dropped() > 0) rows.emplace_back(std::to_string(layout.dropped()) + " labels left out (no room)", cv::Scalar(255, 255, 255));
    DrawLegend(bgr, rows, style);
  }
  if (detections.empty() && options.note_when_empty) DrawNote(bgr, "no detections", style);
}

}  // namespace ajar
