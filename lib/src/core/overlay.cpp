#include "ajar/core/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace ajar {

namespace {
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kPad = 3;
}  // namespace

OverlayStyle OverlayStyle::For(cv::Size image) {
  const double side = std::max(image.width, image.height);
  OverlayStyle s;
  s.thickness = std::max(1, static_cast<int>(std::lround(side / 400.0)));
  s.font_scale = std::max(0.4, side / 1400.0);
  s.marker_px = std::max(4, static_cast<int>(std::lround(side / 100.0)));
  s.min_axis_px = 0.07 * std::hypot(image.width, image.height);
  return s;
}

std::optional<cv::Rect> LabelLayout::Place(const cv::Rect& a, cv::Size t) {
  const cv::Rect image(0, 0, image_.width, image_.height);
  const std::vector<cv::Point> spots = {
      {a.x, a.y - t.height - 1},                       // above
      {a.x, a.y + a.height + 1},                       // below
      {a.x, a.y},                                      // inside, top
      {a.x + a.width + 2, a.y},                        // right
      {a.x - t.width - 2, a.y},                        // left
  };
  for (int step = 0; step < 12; ++step)
    for (const cv::Point& p : spots) {
      cv::Rect r(p.x, p.y + step * t.height, t.width, t.height);
      // Slide into the image horizontally (a box at the border keeps its label).
      r.x = std::clamp(r.x, 0, std::max(0, image_.width - r.width));
      if ((r & image) != r) continue;
      if (std::any_of(taken_.begin(), taken_.end(), [&](const cv::Rect& q) { return (q & r).area() > 0; })) continue;
      taken_.push_back(r);
      return r;
    }
  ++dropped_;
  return std::nullopt;
}

cv::Size LabelSize(const std::string& text, const OverlayStyle& style) {
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, kFont, style.font_scale, 1, &baseline);
  return {s.width + 2 * kPad, s.height + baseline + 2 * kPad};
}

void DrawLabel(cv::Mat& bgr, const std::string& text, const cv::Rect& at, const cv::Scalar& bg, const OverlayStyle& style) {
  cv::rectangle(bgr, at, bg, cv::FILLED);
  int baseline = 0;
  cv::getTextSize(text, kFont, style.font_scale, 1, &baseline);
  const double lum = 0.114 * bg[0] + 0.587 * bg[1] + 0.299 * bg[2];
  cv::putText(bgr, text, cv::Point(at.x + kPad, at.y + at.height - kPad - baseline), kFont, style.font_scale,
              lum > 140 ? cv::Scalar(0, 0, 0) : cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

cv::Rect DrawLegend(cv::Mat& bgr, const std::vector<LegendRow>& rows, const OverlayStyle& style) {
  if (rows.empty()) return {};
  const int swatch = LabelSize("M", style).height;
  int w = 0;
  for (const auto& [text, col] : rows) w = std::max(w, LabelSize(text, style).width);
  w += swatch + 2 * kPad;
  const int row_h = swatch + kPad;
  const int h = row_h * static_cast<int>(rows.size()) + kPad;
  const cv::Rect box(std::max(0, bgr.cols - w - 4), std::max(0, bgr.rows - h - 4), std::min(w, bgr.cols), std::min(h, bgr.rows));
  cv::Mat roi = bgr(box);
  cv::addWeighted(roi, 0.25, cv::Mat(roi.size(), roi.type(), cv::Scalar(255, 255, 255)), 0.75, 0, roi);
  cv::rectangle(bgr, box, cv::Scalar(90, 90, 90), 1);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const int y = box.y + kPad + row_h * static_cast<int>(i);
    const cv::Scalar& col = rows[i].second;
    if (col != cv::Scalar(255, 255, 255))
      cv::rectangle(bgr, cv::Rect(box.x + kPad, y + 2, swatch - 4, swatch - 4), col, cv::FILLED);
    int baseline = 0;
    const cv::Size ts = cv::getTextSize(rows[i].first, kFont, style.font_scale, 1, &baseline);
    cv::putText(bgr, rows[i].first, cv::Point(box.x + swatch + kPad, y + (swatch + ts.height) / 2), kFont, style.font_scale,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  return box;
}

cv::Rect DrawCaption(cv::Mat& bgr, const std::string& text, const OverlayStyle& style) {
  if (text.empty()) return {};
  const cv::Size s = LabelSize(text, style);
  const cv::Rect at(0, 0, std::min(s.width, bgr.cols), std::min(s.height, bgr.rows));
  DrawLabel(bgr, text, at, cv::Scalar(40, 40, 40), style);
  return at;
}

void DrawNote(cv::Mat& bgr, const std::string& text, const OverlayStyle& style) {
  OverlayStyle big = style;
  big.font_scale *= 1.6;
  const cv::Size s = LabelSize(text, big);
  const cv::Rect at(std::max(0, (bgr.cols - s.width) / 2), std::max(0, (bgr.rows - s.height) / 2), std::min(s.width, bgr.cols),
                    std::min(s.height, bgr.rows));
  DrawLabel(bgr, text, at, cv::Scalar(40, 40, 40), big);
}

}  // namespace ajar
