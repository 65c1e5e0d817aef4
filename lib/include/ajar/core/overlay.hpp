// Pictures a person can read at a glance (issue 35): marks sized to the image, text labels placed
// without overlapping each other, a legend, a caption strip and a note when there is nothing to
// show. Used by every --draw picture (DrawDetections, DrawFeatures, stereo::DrawStereoFrame).
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace ajar {

/// Line widths, font and marker sizes for an image, so that a 4000 px photo and a 480 px frame read
/// alike: thickness ≈ side / 400 px (≥ 1), font scale ≈ side / 1400 (≥ 0.4), markers ≈ side / 100
/// px (≥ 4), axes at least 7 % of the image diagonal.
struct OverlayStyle {
  int thickness = 1;
  double font_scale = 0.4;
  int marker_px = 4;
  double min_axis_px = 40;
  /// The style for an image of this size.
  static OverlayStyle For(cv::Size image);
};

/// Places text labels next to their boxes without covering each other: each Place() tries, in
/// order, above the box, below it, inside at its top, right of it and left of it, then the same
/// spots moved down in label-height steps, and takes the first that stays in the image and
/// overlaps no label placed before. Place the most important labels first.
class LabelLayout {
 public:
  explicit LabelLayout(cv::Size image) : image_(image) {}
  /// Where a label of `text_size` px goes for `anchor`; std::nullopt when no free spot is found
  /// (the caller then leaves that label out, or lists it in a legend).
  std::optional<cv::Rect> Place(const cv::Rect& anchor, cv::Size text_size);
  /// Marks an area as taken (a legend, a caption).
  void Reserve(const cv::Rect& area) { taken_.push_back(area); }
  /// Labels that found no spot so far.
  int dropped() const { return dropped_; }

 private:
  cv::Size image_;
  std::vector<cv::Rect> taken_;
  int dropped_ = 0;
};

/// The size of `text` in the style's font, padding included (what LabelLayout::Place needs).
cv::Size LabelSize(const std::string& text, const OverlayStyle& style);
/// Draws `text` on a filled `background` rectangle `at` (from LabelLayout), black or white text by
/// the background's luminance.
void DrawLabel(cv::Mat& bgr, const std::string& text, const cv::Rect& at, const cv::Scalar& background, const OverlayStyle& style);

/// One legend row: a colour swatch and its meaning.
using LegendRow = std::pair<std::string, cv::Scalar>;
/// A legend box in the bottom-right corner on white; returns its area (for LabelLayout::Reserve).
/// Rows are drawn with a swatch when their colour is not white.
cv::Rect DrawLegend(cv::Mat& bgr, const std::vector<LegendRow>& rows, const OverlayStyle& style);
/// A caption strip across the top-left (white text on a dark band): frame index, time, status.
/// Returns its area.
cv::Rect DrawCaption(cv::Mat& bgr, const std::string& text, const OverlayStyle& style);
/// A centred note in a box ("no detections"), so that a picture without results is not mistaken for
/// the input image.
void DrawNote(cv::Mat& bgr, const std::string& text, const OverlayStyle& style);

}  // namespace ajar
