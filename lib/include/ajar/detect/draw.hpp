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

/// Draws each detection's box (original-image pixels, DESIGN §5 box = [x, y, w, h]) with a filled
/// "class score" label onto an 8-bit BGR image, lowest score first so the best box is on top.
/// Line width and font scale grow with the image size. Throws std::invalid_argument unless CV_8UC3.
void DrawDetections(cv::Mat& bgr, const std::vector<Detection>& detections);

}  // namespace ajar
