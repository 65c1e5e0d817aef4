// Pictures of detector output: boxes, class and score on the image (for `ajar detect --draw`).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"

namespace ajar {

/// A readable BGR colour per class: fixed for the DoorDetect classes (door blue, handle orange,
/// cabinet_door green, refrigerator_door magenta), a stable hash-derived hue for any other name.
cv::Scalar ClassColour(const std::string& class_name);

/// What DrawDetections adds besides the boxes.
struct DetectionDrawOptions {
  std::string caption;          ///< a top-left caption (e.g. the file or frame); empty = none
  bool legend = true;           ///< a legend: each class drawn with its count, and the labels left out
  bool note_when_empty = true;  ///< "no detections" across the picture when there are none
};

/// Draws each detection's box (original-image pixels, DESIGN §5 box = [x, y, w, h]) onto an 8-bit
/// BGR image, lowest score first so the best box is on top, and a filled "class score" label per
/// box placed without overlap (LabelLayout, best scores first; a label with no free spot is left
/// out and counted in the legend). Sizes follow the image (OverlayStyle). Throws
/// std::invalid_argument unless CV_8UC3.
void DrawDetections(cv::Mat& bgr, const std::vector<Detection>& detections, const DetectionDrawOptions& options = {});

}  // namespace ajar
