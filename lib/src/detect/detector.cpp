#include "ajar/detect/detector.hpp"

#include "engine.hpp"
#include "model_files.hpp"
#include "ajar/core/json_file.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <utility>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace ajar {

// ---------------------------------------------------------------------------------------------
// Options and layouts

std::string ToString(OutputLayout layout) {
  switch (layout) {
    case OutputLayout::kAuto: return "auto";
    case OutputLayout::kAjar: return "ajar";
    case OutputLayout::kYoloV5: return "yolov5";
    case OutputLayout::kYoloV8: return "yolov8";
  }
  return "?";
}

OutputLayout ParseOutputLayout(const std::string& name) {
  for (auto l : {OutputLayout::kAuto, OutputLayout::kAjar, OutputLayout::kYoloV5, OutputLayout::kYoloV8})
    if (name == ToString(l)) return l;
  throw std::invalid_argument("unknown output layout '" + name + "' (expected auto, ajar, yolov5 or yolov8)");
}

std::string ToString(TileMerge merge) { return merge == TileMerge::kNms ? "nms" : "fusion"; }

TileMerge ParseTileMerge(const std::string& name) {
  for (auto m : {TileMerge::kNms, TileMerge::kBoxFusion})
    if (name == ToString(m)) return m;
  throw std::invalid_argument("unknown tile merge '" + name + "' (expected nms or fusion)");
}

void DetectorOptions::Validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw std::invalid_argument("DetectorOptions." + field + ": " + why);
  };
  if (model_path.empty()) bad("model_path", "empty; give the ONNX model file");
  if (input_size_px < 0 || input_size_px > 8192) bad("input_size_px", std::to_string(input_size_px) + " is not in 0..8192 (0 = from the model)");
  if (input_size_px > 0 && input_size_px < 8) bad("input_size_px", std::to_string(input_size_px) + " is below 8 px");
  if (!(score_threshold >= 0.0 && score_threshold <= 1.0)) bad("score_threshold", std::to_string(score_threshold) + " is not in [0, 1]");
  if (!(nms_iou >= 0.0 && nms_iou <= 1.0)) bad("nms_iou", std::to_string(nms_iou) + " is not in [0, 1]");
  if (max_detections < 1) bad("max_detections", std::to_string(max_detections) + " must be >= 1");
  if (!(raw_score_threshold >= 0.0 && raw_score_threshold <= 1.0))
    bad("raw_score_threshold", std::to_string(raw_score_threshold) + " is not in [0, 1]");
  // 99999 threads crashed OpenCV's thread pool (SIGSEGV); no CPU this runs on has 256 cores to give.
  if (num_threads < 0 || num_threads > 256)
    bad("num_threads", std::to_string(num_threads) + " is not in 0..256 (0 = the engine's default)");
  for (const auto& c : classes)
    if (c.empty()) bad("classes", "contains an empty class name");
  if (tiles_per_side < 1 || tiles_per_side > 8) bad("tiles_per_side", std::to_string(tiles_per_side) + " is not in 1..8 (1 = no tiling)");
  if (!(tile_overlap >= 0.0 && tile_overlap < 1.0)) bad("tile_overlap", std::to_string(tile_overlap) + " is not in [0, 1)");
  if (!(fusion_iou > 0.0 && fusion_iou <= 1.0)) bad("fusion_iou", std::to_string(fusion_iou) + " is not in (0, 1]");
  if (front_crops < 0 || front_crops > 16) bad("front_crops", std::to_string(front_crops) + " is not in 0..16 (0 = off)");
  if (!(front_min_score >= 0.0 && front_min_score <= 1.0)) bad("front_min_score", std::to_string(front_min_score) + " is not in [0, 1]");
  if (!(front_crop_margin >= 0.0 && front_crop_margin <= 2.0)) bad("front_crop_margin", std::to_string(front_crop_margin) + " is not in [0, 2]");
  if (!(front_crop_max_fraction > 0.0 && front_crop_max_fraction <= 1.0))
    bad("front_crop_max_fraction", std::to_string(front_crop_max_fraction) + " is not in (0, 1]");
  if (!(front_crop_min_gain >= 1.0 && front_crop_min_gain < 100.0)) bad("front_crop_min_gain", std::to_string(front_crop_min_gain) + " is not in [1, 100)");
  if (front_crops > 0 && front_classes.empty()) bad("front_classes", "empty with front_crops > 0");
  if (!(rescorer_alpha <= 1.0)) bad("rescorer_alpha", std::to_string(rescorer_alpha) + " is above 1 (or NaN); give [0, 1], or < 0 for the sidecar's");
  if (!rescorer_path.empty() && rescorer_class.empty()) bad("rescorer_class", "empty; name the class to re-score");
}

// ---------------------------------------------------------------------------------------------
// Pre-processing

Letterbox ComputeLetterbox(int width, int height, int input_w, int input_h) {
  if (width < 1 || height < 1 || input_w < 1 || input_h < 1)
    throw std::invalid_argument("ComputeLetterbox: sizes must be positive, got image " + std::to_string(width) + "x" +
                                std::to_string(height) + ", input " + std::to_string(input_w) + "x" + std::to_string(input_h));
  Letterbox lb;
  lb.input_w = input_w;
  lb.input_h = input_h;
  lb.scale = std::min(static_cast<double>(input_w) / width, static_cast<double>(input_h) / height);
  // Python's round() (models/tools/eval_ap.py) rounds half to even; nearbyint does too under the
  // default rounding mode.
  lb.resized_w = std::clamp(static_cast<int>(std::nearbyint(width * lb.scale)), 1, input_w);
  lb.resized_h = std::clamp(static_cast<int>(std::nearbyint(height * lb.scale)), 1, input_h);
  return lb;
}

cv::Mat LetterboxImage(const cv::Mat& bgr8, const Letterbox& lb) {
  if (bgr8.empty() || bgr8.type() != CV_8UC3) throw std::invalid_argument("LetterboxImage: expected a non-empty CV_8UC3 image");
  cv::Mat canvas(lb.input_h, lb.input_w, CV_8UC3, cv::Scalar::all(114));
  cv::Mat roi = canvas(cv::Rect(0, 0, lb.resized_w, lb.resized_h));
  if (bgr8.cols == lb.resized_w && bgr8.rows == lb.resized_h) {
    bgr8.copyTo(roi);
  } else {
    cv::Mat resized;
    cv::resize(bgr8, resized, cv::Size(lb.resized_w, lb.resized_h), 0, 0, cv::INTER_LINEAR);
    resized.copyTo(roi);
  }
  return canvas;
}

cv::Mat LetterboxBlob(const cv::Mat& bgr8, const Letterbox& lb) {
  if (bgr8.empty() || bgr8.type() != CV_8UC3) throw std::invalid_argument("LetterboxBlob: expected a non-empty CV_8UC3 image");
  cv::Mat resized;
  if (bgr8.cols == lb.resized_w && bgr8.rows == lb.resized_h)
    resized = bgr8;
  else
    cv::resize(bgr8, resized, cv::Size(lb.resized_w, lb.resized_h), 0, 0, cv::INTER_LINEAR);
  static const auto lut = [] {
    std::array<float, 256> t{};
    for (int v = 0; v < 256; ++v) t[v] = static_cast<float>(v) / 255.0f;
    return t;
  }();
  const int H = lb.input_h, W = lb.input_w;
  const int shape[] = {1, 3, H, W};
  cv::Mat blob(4, shape, CV_32F);
  float* r_plane = blob.ptr<float>();
  float* g_plane = r_plane + static_cast<std::size_t>(H) * W;
  float* b_plane = g_plane + static_cast<std::size_t>(H) * W;
  const float pad = lut[114];
  for (int y = 0; y < H; ++y) {
    float* r = r_plane + static_cast<std::size_t>(y) * W;
    float* g = g_plane + static_cast<std::size_t>(y) * W;
    float* b = b_plane + static_cast<std::size_t>(y) * W;
    int x = 0;
    if (y < lb.resized_h) {
      const std::uint8_t* src = resized.ptr<std::uint8_t>(y);
      for (; x < lb.resized_w; ++x, src += 3) {
        b[x] = lut[src[0]];
        g[x] = lut[src[1]];
        r[x] = lut[src[2]];
      }
    }
    std::fill(r + x, r + W, pad);
    std::fill(g + x, g + W, pad);
    std::fill(b + x, b + W, pad);
  }
  return blob;
}

cv::Mat ToBgr8(const cv::Mat& image, std::vector<std::string>* notes) {
  if (image.empty()) throw std::invalid_argument("detector: empty image (0x0)");
  cv::Mat img = image;
  auto note = [&](const std::string& s) {
    if (notes) notes->push_back(s);
  };
  switch (img.depth()) {
    case CV_8U: break;
    case CV_16U:
      img.convertTo(img, CV_8U, 1.0 / 257.0);
      note("converted 16-bit to 8-bit (x 1/257)");
      break;
    case CV_32F:
    case CV_64F:
      img.convertTo(img, CV_8U, 255.0);
      note("converted float [0,1] to 8-bit");
      break;
    default:
      img.convertTo(img, CV_8U);
      note("converted depth " + std::to_string(img.depth()) + " to 8-bit (saturating)");
  }
  if (img.channels() == 1) {
    cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
    note("expanded grey to BGR");
  } else if (img.channels() == 4) {
    cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
    note("dropped alpha");
  } else if (img.channels() != 3) {
    throw std::invalid_argument("detector: unsupported image with " + std::to_string(img.channels()) +
                                " channels (expected 1, 3 or 4)");
  }
  return img;
}

// ---------------------------------------------------------------------------------------------
// Second-stage re-scorer

cv::Mat RescorerCrop(const cv::Mat& bgr8, const Box2d& box, const RescorerCropSpec& spec) {
  if (bgr8.empty() || bgr8.type() != CV_8UC3) throw std::invalid_argument("RescorerCrop: expected a non-empty CV_8UC3 image");
  if (spec.size_px < 1 || !(spec.context > 0.0) || !(spec.min_side_px >= 0.0))
    throw std::invalid_argument("RescorerCrop: size_px >= 1, context > 0 and min_side_px >= 0 required");
  const double W = bgr8.cols, H = bgr8.rows;
  const double x1 = std::clamp(box.x, 0.0, W), x2 = std::clamp(box.x + box.w, 0.0, W);
  const double y1 = std::clamp(box.y, 0.0, H), y2 = std::clamp(box.y + box.h, 0.0, H);
  const double cx = 0.5 * (x1 + x2), cy = 0.5 * (y1 + y2);
  const double side = std::max(spec.context * std::max(x2 - x1, y2 - y1), spec.min_side_px);
  if (!(side > 0.0)) throw std::invalid_argument("RescorerCrop: empty crop (zero box and min_side_px 0)");
  const double k = spec.size_px / side;
  const cv::Matx23d m(k, 0, -k * (cx - 0.5 * side), 0, k, -k * (cy - 0.5 * side));
  cv::Mat out;
  cv::warpAffine(bgr8, out, m, cv::Size(spec.size_px, spec.size_px), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                 cv::Scalar::all(114));
  return out;
}

std::optional<Detection> BestDetection(const std::vector<Detection>& detections, const std::string& class_name,
                                       double min_score) {
  const Detection* best = nullptr;
  for (const Detection& d : detections)
    if (d.class_name == class_name && d.score >= min_score && (!best || d.score > best->score)) best = &d;
  if (!best) return std::nullopt;
  return *best;
}

double CombineRescore(double detector_score, double probability, double alpha) {
  const double s = std::max(detector_score, 1e-12), p = std::max(probability, 1e-12);
  return std::pow(s, 1.0 - alpha) * std::pow(p, alpha);
}

// ---------------------------------------------------------------------------------------------
// Decoding and NMS

namespace {

struct OutputView {
  int rows = 0, cols = 0;  // the last two dimensions (A, B)
  const float* data = nullptr;
};

OutputView ViewOf(const cv::Mat& out) {
  if (out.empty() || out.type() != CV_32F) throw std::runtime_error("detector output: expected a non-empty float32 tensor");
  std::vector<int> shape(out.size.p, out.size.p + out.dims);
  if (shape.size() == 3 && shape[0] >= 1) return {shape[1], shape[2], out.ptr<float>()};
  if (shape.size() == 2) return {shape[0], shape[1], out.ptr<float>()};
  std::ostringstream s;
  s << "detector output: expected shape (1, A, B), got (";
  for (std::size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << ")";
  throw std::runtime_error(s.str());
}

std::string ShapeString(const std::vector<int>& shape) {
  std::ostringstream s;
  s << "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << ")";
  return s.str();
}

std::vector<int> ShapeOf(const cv::Mat& m) { return std::vector<int>(m.size.p, m.size.p + m.dims); }

std::pair<int, int> LastTwo(const std::vector<int>& shape) {
  if (shape.size() == 3) return {shape[1], shape[2]};
  if (shape.size() == 2) return {shape[0], shape[1]};
  throw std::runtime_error("detector output: expected shape (1, A, B), got " + ShapeString(shape));
}

}  // namespace

OutputLayout DetectOutputLayout(const std::vector<int>& shape, int num_classes) {
  const auto [a, b] = LastTwo(shape);
  if (num_classes > 0) {
    if (b == 4 + num_classes) return OutputLayout::kAjar;
    if (b == 5 + num_classes) return OutputLayout::kYoloV5;
    if (a == 4 + num_classes) return OutputLayout::kYoloV8;
    throw std::runtime_error("output shape " + ShapeString(shape) + " fits none of the layouts for " +
                             std::to_string(num_classes) + " classes: ajar (1, N, " + std::to_string(4 + num_classes) +
                             "), yolov5 (1, N, " + std::to_string(5 + num_classes) + "), yolov8 (1, " +
                             std::to_string(4 + num_classes) + ", N); check the names file or give the layout");
  }
  if (a > 4 && a < b) return OutputLayout::kYoloV8;
  throw std::runtime_error("output shape " + ShapeString(shape) +
                           " is either ajar (x1 y1 x2 y2 + C) or yolov5 (cx cy w h obj + C); without class names "
                           "they cannot be told apart: give a names file (one class per line) or the layout");
}

int NumClassesOf(const std::vector<int>& shape, OutputLayout layout) {
  const auto [a, b] = LastTwo(shape);
  switch (layout) {
    case OutputLayout::kAjar: return b - 4;
    case OutputLayout::kYoloV5: return b - 5;
    case OutputLayout::kYoloV8: return a - 4;
    case OutputLayout::kAuto: break;
  }
  throw std::invalid_argument("NumClassesOf: layout must be resolved (not auto)");
}

std::vector<DetectionCandidate> DecodeOutput(const cv::Mat& output, OutputLayout layout, double score_threshold,
                                             const std::vector<bool>& class_enabled) {
  const OutputView v = ViewOf(output);
  const int num_classes = NumClassesOf({v.rows, v.cols}, layout);
  if (num_classes < 1)
    throw std::runtime_error("detector output " + ShapeString(ShapeOf(output)) + " has no class columns for layout " +
                             ToString(layout));
  if (!class_enabled.empty() && static_cast<int>(class_enabled.size()) != num_classes)
    throw std::invalid_argument("DecodeOutput: class_enabled has " + std::to_string(class_enabled.size()) +
                                " entries, the output has " + std::to_string(num_classes) + " classes");
  // Element k of anchor n: channels-last (ajar, v5) data[n*B + k]; channels-first (v8) data[k*N + n].
  const bool channels_first = layout == OutputLayout::kYoloV8;
  const int n_anchors = channels_first ? v.cols : v.rows;
  const std::size_t anchor_stride = channels_first ? 1 : static_cast<std::size_t>(v.cols);
  const std::size_t elem_stride = channels_first ? static_cast<std::size_t>(v.cols) : 1;
  auto at = [&](int n, int k) { return v.data[n * anchor_stride + k * elem_stride]; };
  const int cls0 = layout == OutputLayout::kYoloV5 ? 5 : 4;

  std::vector<DetectionCandidate> out;
  for (int c = 0; c < num_classes; ++c) {
    if (!class_enabled.empty() && !class_enabled[c]) continue;
    for (int n = 0; n < n_anchors; ++n) {
      float score = at(n, cls0 + c);
      if (layout == OutputLayout::kYoloV5) score *= at(n, 4);
      if (!(score > score_threshold)) continue;  // also drops NaN
      DetectionCandidate d;
      d.anchor = n;
      d.class_id = c;
      d.score = score;
      const double p0 = at(n, 0), p1 = at(n, 1), p2 = at(n, 2), p3 = at(n, 3);
      if (layout == OutputLayout::kAjar) {
        d.x1 = p0, d.y1 = p1, d.x2 = p2, d.y2 = p3;
      } else {
        d.x1 = p0 - 0.5 * p2, d.y1 = p1 - 0.5 * p3, d.x2 = p0 + 0.5 * p2, d.y2 = p1 + 0.5 * p3;
      }
      out.push_back(d);
    }
  }
  return out;
}

std::vector<int> NonMaximumSuppression(const std::vector<DetectionCandidate>& candidates, double iou_threshold,
                                       bool class_aware, int max_kept, const std::vector<bool>& counts) {
  if (!counts.empty() && counts.size() != candidates.size())
    throw std::invalid_argument("NonMaximumSuppression: counts must be empty or one entry per candidate");
  std::vector<std::vector<int>> groups;
  if (class_aware) {
    int max_class = -1;
    for (const auto& c : candidates) max_class = std::max(max_class, c.class_id);
    groups.resize(max_class + 1);
    for (int i = 0; i < static_cast<int>(candidates.size()); ++i) groups[candidates[i].class_id].push_back(i);
  } else {
    groups.emplace_back(candidates.size());
    std::iota(groups[0].begin(), groups[0].end(), 0);
  }
  auto area = [](const DetectionCandidate& c) { return (c.x2 - c.x1) * (c.y2 - c.y1); };
  std::vector<int> kept, group_kept;
  for (auto& g : groups) {
    // Greedy NMS as cv::dnn::NMSBoxes (stable by decreasing score; suppressed when IoU > threshold
    // with a kept box), stopping once max_kept counting boxes are kept: the final top-K needs no
    // more from one group, and the early stop turns O(n^2) into O(n K) on low thresholds.
    std::stable_sort(g.begin(), g.end(), [&](int a, int b) { return candidates[a].score > candidates[b].score; });
    group_kept.clear();
    int counted = 0;
    for (int i : g) {
      const auto& a = candidates[i];
      const double area_a = area(a);
      bool keep = true;
      for (int k : group_kept) {
        const auto& b = candidates[k];
        const double iw = std::min(a.x2, b.x2) - std::max(a.x1, b.x1);
        const double ih = std::min(a.y2, b.y2) - std::max(a.y1, b.y1);
        if (iw <= 0 || ih <= 0) continue;
        const double inter = iw * ih;
        const double uni = area_a + area(b) - inter;
        if (uni > 0 && inter / uni > iou_threshold) {
          keep = false;
          break;
        }
      }
      if (!keep) continue;
      group_kept.push_back(i);
      if (counts.empty() || counts[i]) ++counted;
      if (max_kept > 0 && counted >= max_kept) break;
    }
    kept.insert(kept.end(), group_kept.begin(), group_kept.end());
  }
  std::stable_sort(kept.begin(), kept.end(), [&](int a, int b) { return candidates[a].score > candidates[b].score; });
  return kept;
}

// Hand-written: neither OpenCV (cv::dnn has NMSBoxes and softNMSBoxes only) nor any other Debian
// library provides weighted boxes fusion.
std::vector<DetectionCandidate> WeightedBoxFusion(const std::vector<DetectionCandidate>& candidates, double iou_threshold,
                                                  const std::vector<bool>& fuse_class) {
  struct Cluster {
    DetectionCandidate fused;                      // current box; score, anchor, class of the first member
    double w = 0, x1 = 0, y1 = 0, x2 = 0, y2 = 0;  // score-weighted corner sums
    std::array<int, 4> cells{};                    // grid cells covered by `fused`: gx0, gy0, gx1, gy1
  };
  std::vector<std::vector<int>> by_class;
  for (int i = 0; i < static_cast<int>(candidates.size()); ++i) {
    const int c = candidates[i].class_id;
    if (c < 0 || c >= static_cast<int>(fuse_class.size()) || !fuse_class[c]) continue;
    if (c >= static_cast<int>(by_class.size())) by_class.resize(c + 1);
    by_class[c].push_back(i);
  }
  // Boxes that overlap at all share a grid cell, so each candidate is compared only with the
  // clusters registered in the cells its box covers: the same result as comparing with every
  // cluster (ties still go to the lowest cluster index), but at an eval threshold of 0.01 (~10^4
  // candidates, ~10^3 clusters per image with tiles) it cut the fusion from ~130 ms to a few ms.
  constexpr double kCell = 32.0;  // px
  auto cell = [](double v) { return v == v ? static_cast<int>(std::floor(std::clamp(v, -1e6, 1e6) / kCell)) : 0; };
  auto cells_of = [&](const DetectionCandidate& b) {
    return std::array<int, 4>{cell(b.x1), cell(b.y1), cell(std::max(b.x1, b.x2)), cell(std::max(b.y1, b.y2))};
  };
  auto key = [](int gx, int gy) { return (static_cast<std::int64_t>(gx) << 32) ^ static_cast<std::uint32_t>(gy); };
  std::unordered_map<std::int64_t, std::vector<int>> grid;
  auto visit = [&](const std::array<int, 4>& c, auto&& f) {
    const std::int64_t n = (static_cast<std::int64_t>(c[2]) - c[0] + 1) * (static_cast<std::int64_t>(c[3]) - c[1] + 1);
    if (n > 4096) return false;  // a huge box: the caller falls back to the linear scan
    for (int gy = c[1]; gy <= c[3]; ++gy)
      for (int gx = c[0]; gx <= c[2]; ++gx) f(grid[key(gx, gy)]);
    return true;
  };
  auto iou = [](const DetectionCandidate& a, const DetectionCandidate& b) {
    const double iw = std::max(0.0, std::min(a.x2, b.x2) - std::max(a.x1, b.x1));
    const double ih = std::max(0.0, std::min(a.y2, b.y2) - std::max(a.y1, b.y1));
    const double inter = iw * ih;
    const double area_a = std::max(0.0, a.x2 - a.x1) * std::max(0.0, a.y2 - a.y1);
    const double area_b = std::max(0.0, b.x2 - b.x1) * std::max(0.0, b.y2 - b.y1);
    return inter / std::max(area_a + area_b - inter, 1e-9);
  };

  std::vector<DetectionCandidate> out;
  std::vector<Cluster> clusters;
  std::vector<int> seen;  // last candidate that looked at each cluster (dedup across cells)
  std::vector<int> huge;  // clusters too large for the grid: always compared
  for (auto& g : by_class) {
    std::stable_sort(g.begin(), g.end(), [&](int a, int b) { return candidates[a].score > candidates[b].score; });
    clusters.clear();
    grid.clear();
    seen.clear();
    huge.clear();
    auto enter = [&](int k) {
      if (!visit(clusters[k].cells, [&](std::vector<int>& v) { v.push_back(k); })) huge.push_back(k);
    };
    auto leave = [&](int k) {
      if (!visit(clusters[k].cells, [&](std::vector<int>& v) { v.erase(std::find(v.begin(), v.end(), k)); }))
        huge.erase(std::find(huge.begin(), huge.end(), k));
    };
    for (int i : g) {
      const DetectionCandidate& a = candidates[i];
      int best = -1;
      double best_iou = -1.0;
      auto consider = [&](int k) {
        if (seen[k] == i) return;
        seen[k] = i;
        const double v = iou(a, clusters[k].fused);
        if (v > best_iou || (v == best_iou && k < best)) best_iou = v, best = k;  // first of equal maxima
      };
      const bool gridded = visit(cells_of(a), [&](std::vector<int>& v) {
        for (int k : v) consider(k);
      });
      if (gridded) {
        for (int k : huge) consider(k);
      } else {
        for (int k = 0; k < static_cast<int>(clusters.size()); ++k) consider(k);
      }
      // A box overlapping no cluster has IoU 0 with all of them, as in the linear scan.
      if (best < 0 && !clusters.empty()) best_iou = 0.0, best = 0;
      const double w = a.score;
      if (best >= 0 && best_iou >= iou_threshold) {
        Cluster& cl = clusters[best];
        cl.w += w;
        cl.x1 += w * a.x1, cl.y1 += w * a.y1, cl.x2 += w * a.x2, cl.y2 += w * a.y2;
        if (cl.w > 0) {  // scores are > score_threshold >= 0, so only a caller's zero scores skip this
          cl.fused.x1 = cl.x1 / cl.w, cl.fused.y1 = cl.y1 / cl.w, cl.fused.x2 = cl.x2 / cl.w, cl.fused.y2 = cl.y2 / cl.w;
          const auto moved = cells_of(cl.fused);
          if (moved != cl.cells) {
            leave(best);
            cl.cells = moved;
            enter(best);
          }
        }
        continue;
      }
      Cluster cl;
      cl.fused = a;
      cl.w = w;
      cl.x1 = w * a.x1, cl.y1 = w * a.y1, cl.x2 = w * a.x2, cl.y2 = w * a.y2;
      cl.cells = cells_of(a);
      clusters.push_back(cl);
      seen.push_back(-1);
      enter(static_cast<int>(clusters.size()) - 1);
    }
    for (const auto& cl : clusters) out.push_back(cl.fused);
  }
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  return out;
}

namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Detector

std::vector<cv::Rect> FrontCropRegions(const std::vector<Detection>& fronts, int width, int height, int input_w, int input_h,
                                       int max_regions, double margin, double max_fraction, double min_gain) {
  std::vector<cv::Rect> regions;
  if (width < 1 || height < 1 || input_w < 1 || input_h < 1 || max_regions < 1) return regions;
  std::vector<const Detection*> order;
  for (const auto& f : fronts) order.push_back(&f);
  std::stable_sort(order.begin(), order.end(), [](const Detection* a, const Detection* b) { return a->score > b->score; });
  const double max_w = max_fraction * width, max_h = max_fraction * height;
  std::vector<cv::Rect2d> grown;
  for (const Detection* f : order) {
    const Box2d& b = f->box;
    if (!(b.w > 0 && b.h > 0) || !std::isfinite(b.x) || !std::isfinite(b.y)) continue;
    const double x1 = std::clamp(b.x - margin * b.w, 0.0, static_cast<double>(width));
    const double y1 = std::clamp(b.y - margin * b.h, 0.0, static_cast<double>(height));
    const double x2 = std::clamp(b.x + b.w * (1 + margin), 0.0, static_cast<double>(width));
    const double y2 = std::clamp(b.y + b.h * (1 + margin), 0.0, static_cast<double>(height));
    if (!(x2 - x1 >= 1 && y2 - y1 >= 1)) continue;
    const cv::Rect2d g(x1, y1, x2 - x1, y2 - y1);
    bool joined = false;
    for (cv::Rect2d& r : grown) {
      const cv::Rect2d u = r | g;
      if (u.width <= max_w && u.height <= max_h) {
        r = u;
        joined = true;
        break;
      }
    }
    if (!joined && static_cast<int>(grown.size()) < max_regions) grown.push_back(g);
  }
  const double full = std::min(static_cast<double>(input_w) / width, static_cast<double>(input_h) / height);
  for (const cv::Rect2d& r : grown) {
    const cv::Rect ri(cv::Point(static_cast<int>(std::floor(r.x)), static_cast<int>(std::floor(r.y))),
                      cv::Point(static_cast<int>(std::ceil(r.x + r.width)), static_cast<int>(std::ceil(r.y + r.height))));
    const cv::Rect clipped = ri & cv::Rect(0, 0, width, height);
    if (clipped.width < 1 || clipped.height < 1) continue;
    const double gain = std::min(static_cast<double>(input_w) / clipped.width, static_cast<double>(input_h) / clipped.height) / full;
    if (gain >= min_gain) regions.push_back(clipped);
  }
  return regions;
}

namespace {
std::string JoinNames(const std::vector<std::string>& names) {
  std::string all;
  for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
  return all;
}

/// Tile k (0..n-1) along a side of `extent` pixels: [k/n − overlap/2, (k+1)/n + overlap/2] · extent,
/// clipped to the image; returns {begin, end}.
std::pair<int, int> TileSpan(int k, int n, double overlap, int extent) {
  const double a = (static_cast<double>(k) / n - 0.5 * overlap) * extent;
  const double b = (static_cast<double>(k + 1) / n + 0.5 * overlap) * extent;
  return {std::max(0, static_cast<int>(std::floor(a))), std::min(extent, static_cast<int>(std::ceil(b)))};
}
}  // namespace

struct Detector::Impl {
  DetectorOptions options;
  std::unique_ptr<detail::Engine> net;
  std::string input_name;
  int input_w = 0, input_h = 0;
  OutputLayout layout = OutputLayout::kAuto;
  std::vector<std::string> names;
  std::vector<bool> class_enabled;
  std::vector<bool> tile_class_enabled;  ///< classes kept from tile passes
  std::vector<bool> front_class;         ///< classes whose boxes open front crop regions
  std::vector<bool> full_pass_enabled;   ///< class_enabled plus the front classes (front crops)
  std::vector<std::string> notes;
  // Second-stage re-scorer (null = off).
  std::unique_ptr<detail::Engine> rescorer;
  RescorerCropSpec crop;
  double alpha = 0.0;
  std::string rescore_class;

  void LoadRescorer(const std::filesystem::path& path, double alpha_option, const std::string& cls);
  void Rescore(const cv::Mat& bgr, DetectionResult& r);

  cv::Mat Forward(const cv::Mat& blob) { return net->Run(blob); }
  /// The engine for `path` as DetectorOptions::engine says; kAuto tries ONNX Runtime, then OpenCV dnn.
  std::unique_ptr<detail::Engine> MakeEngine(const std::filesystem::path& path, const std::string& in_name,
                                             InferenceEngine kind, const std::string& what);
};

std::unique_ptr<detail::Engine> Detector::Impl::MakeEngine(const std::filesystem::path& path, const std::string& in_name,
                                                           InferenceEngine kind, const std::string& what) {
  detail::EngineSettings s;
  s.num_threads = options.num_threads;
  s.ort_library = options.ort_library;
  s.ort_spinning = options.ort_spinning;
  if (kind == InferenceEngine::kOpenCv) return detail::MakeOpenCvEngine(path, in_name, s, what);
  if (kind == InferenceEngine::kOnnxRuntime) return detail::MakeOrtEngine(path, s, what);
  try {
    return detail::MakeOrtEngine(path, s, what);
  } catch (const std::exception& e) {
    const std::string why = detail::FirstLine(e.what());
    // Built without ONNX Runtime: OpenCV dnn is simply the engine (a note, not a warning).
    const bool compiled_in = detail::OrtCompiledIn();
    notes.push_back((compiled_in ? "warning: engine auto: ONNX Runtime not used for the " : "engine auto: OpenCV dnn for the ") +
                    what + " (" + why + ")" + (compiled_in ? "; using OpenCV dnn" : ""));
    try {
      return detail::MakeOpenCvEngine(path, in_name, s, what);
    } catch (const std::runtime_error& cv_error) {
      throw std::runtime_error(std::string(cv_error.what()) + "\n(ONNX Runtime, tried first: " + e.what() + ")");
    }
  }
}

Detector::Detector(DetectorOptions options) : impl_(std::make_unique<Impl>()) {
  options.Validate();
  Impl& m = *impl_;
  m.options = std::move(options);
  const auto& model = m.options.model_path;
  std::error_code ec;
  if (!std::filesystem::exists(model, ec)) throw std::runtime_error(model.string() + ": model file not found");
  if (std::filesystem::is_directory(model, ec)) throw std::runtime_error(model.string() + ": is a directory, not an ONNX model");
  if (std::filesystem::file_size(model, ec) == 0) throw std::runtime_error(model.string() + ": model file is empty");

  // Sidecar <stem>.json (written by models/train.py): input_size, layout, classes.
  detail::ModelSidecar sidecar;
  const auto sidecar_path = std::filesystem::path(model).replace_extension(".json");
  if (std::filesystem::exists(sidecar_path, ec))
    sidecar = detail::ParseModelSidecar(ReadJsonFile(sidecar_path), sidecar_path.string());

  // Class names.
  if (!m.options.names_path.empty()) {
    if (!std::filesystem::exists(m.options.names_path, ec))
      throw std::runtime_error(m.options.names_path.string() + ": class names file not found");
    m.names = detail::ReadNames(m.options.names_path);
    m.notes.push_back("classes: " + m.options.names_path.string());
  } else if (const auto p = std::filesystem::path(model).replace_extension(".names"); std::filesystem::exists(p, ec)) {
    m.names = detail::ReadNames(p);
    m.notes.push_back("classes: " + p.string());
  } else if (!sidecar.classes.empty()) {
    m.names = sidecar.classes;
    m.notes.push_back("classes: " + sidecar_path.string());
  }

  // Network: ONNX Runtime or OpenCV dnn (DetectorOptions::engine).
  const std::optional<detail::OnnxInput> in = detail::ReadOnnxInput(model);
  if (in) m.input_name = in->name;
  m.net = m.MakeEngine(model, m.input_name, m.options.engine, "model");
  m.notes.push_back("engine: " + m.net->description());
  if (m.net->num_outputs() > 1)
    m.notes.push_back("output: '" + m.net->output_name() + "' of " + std::to_string(m.net->num_outputs()) + " outputs");

  // Input size: the model's fixed shape, else the option, else the sidecar, else 640.
  const bool fixed = in && in->dims.size() == 4 && in->dims[2] > 0 && in->dims[3] > 0;
  if (in && in->dims.size() == 4 && in->dims[1] > 0 && in->dims[1] != 3)
    throw std::runtime_error(model.string() + ": the model expects " + std::to_string(in->dims[1]) +
                             "-channel input; the detector feeds RGB (3 channels)");
  const int opt = m.options.input_size_px;
  if (fixed) {
    m.input_h = static_cast<int>(in->dims[2]);
    m.input_w = static_cast<int>(in->dims[3]);
    if (opt > 0 && (opt != m.input_w || opt != m.input_h))
      throw std::invalid_argument("input size " + std::to_string(opt) + " does not match the fixed input " +
                                  std::to_string(m.input_w) + "x" + std::to_string(m.input_h) + " of " +
                                  model.string() + "; leave it at 0 (from the model) or give " +
                                  std::to_string(m.input_w));
    m.notes.push_back("input: " + std::to_string(m.input_w) + "x" + std::to_string(m.input_h) + " (fixed by the model)");
  } else if (opt > 0) {
    m.input_w = m.input_h = opt;
    m.notes.push_back("input: " + std::to_string(opt) + " (option)");
  } else if (sidecar.input_size) {
    m.input_w = m.input_h = *sidecar.input_size;
    m.notes.push_back("input: " + std::to_string(m.input_w) + " (" + sidecar_path.string() + ")");
  } else {
    m.input_w = m.input_h = 640;
    m.notes.push_back("input: 640 (default; the model's input size is symbolic and no sidecar gives it)");
  }

  // Warm-up pass on a grey canvas: resolves the layout from the real output shape and checks it.
  const cv::Mat grey(m.input_h, m.input_w, CV_8UC3, cv::Scalar::all(114));
  cv::Mat out;
  try {
    out = m.Forward(cv::dnn::blobFromImage(grey, 1.0 / 255.0, cv::Size(), cv::Scalar(), true, false, CV_32F));
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(model.string() + ": forward pass at " + std::to_string(m.input_w) + "x" +
                             std::to_string(m.input_h) + " failed (wrong input size for this model?): " + e.what());
  }
  const std::vector<int> shape = ShapeOf(out);
  if (shape.size() != 2 && shape.size() != 3)
    throw std::runtime_error(model.string() + ": output '" + m.net->output_name() + "' has shape " + ShapeString(shape) +
                             "; expected (1, N, 4+C), (1, N, 5+C) or (1, 4+C, N)");
  m.layout = m.options.layout;
  std::string layout_from = "option";
  if (m.layout == OutputLayout::kAuto && sidecar.layout) {
    m.layout = *sidecar.layout;
    layout_from = sidecar_path.string();
  }
  if (m.layout == OutputLayout::kAuto) {
    try {
      m.layout = DetectOutputLayout(shape, m.names.empty() ? -1 : static_cast<int>(m.names.size()));
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(model.string() + ": " + e.what());
    }
    layout_from = "output shape " + ShapeString(shape);
  }
  const int num_classes = NumClassesOf(shape, m.layout);
  if (num_classes < 1)
    throw std::runtime_error(model.string() + ": output shape " + ShapeString(shape) + " has no class columns for layout " +
                             ToString(m.layout));
  m.notes.push_back("layout: " + ToString(m.layout) + " (" + layout_from + "), " + std::to_string(num_classes) + " classes");
  if (m.names.empty()) {
    for (int c = 0; c < num_classes; ++c) m.names.push_back("class" + std::to_string(c));
    m.notes.push_back("classes: none found next to the model; named class0..class" + std::to_string(num_classes - 1));
  } else if (static_cast<int>(m.names.size()) != num_classes) {
    throw std::runtime_error(model.string() + ": " + std::to_string(m.names.size()) + " class names but the output " +
                             ShapeString(shape) + " in layout " + ToString(m.layout) + " holds " +
                             std::to_string(num_classes) + " classes");
  }

  // Class filter.
  m.class_enabled.assign(m.names.size(), m.options.classes.empty());
  for (const auto& c : m.options.classes) {
    const auto it = std::find(m.names.begin(), m.names.end(), c);
    if (it == m.names.end()) {
      throw std::invalid_argument("unknown class '" + c + "'; the model has: " + JoinNames(m.names));
    }
    m.class_enabled[it - m.names.begin()] = true;
  }
  m.tile_class_enabled = m.class_enabled;
  if ((m.options.tiles_per_side > 1 || m.options.front_crops > 0) && !m.options.tile_classes.empty()) {
    m.tile_class_enabled.assign(m.names.size(), false);
    for (const auto& c : m.options.tile_classes) {
      const auto it = std::find(m.names.begin(), m.names.end(), c);
      if (it == m.names.end())
        throw std::invalid_argument("unknown tile class '" + c + "' (DetectorOptions.tile_classes); the model has: " +
                                    JoinNames(m.names));
      m.tile_class_enabled[it - m.names.begin()] = m.class_enabled[it - m.names.begin()];
    }
    if (m.options.tiles_per_side > 1) m.notes.push_back("tiling: " + std::to_string(m.options.tiles_per_side) + "x" + std::to_string(m.options.tiles_per_side) +
                      " tiles + full image, overlap " + std::to_string(m.options.tile_overlap));
  }
  // Front crops: the classes whose boxes open regions (decoded in the full pass even when the class
  // filter leaves them out of the result).
  m.front_class.assign(m.names.size(), false);
  m.full_pass_enabled = m.class_enabled;
  if (m.options.front_crops > 0) {
    int known = 0;
    for (const auto& c : m.options.front_classes) {
      const auto it = std::find(m.names.begin(), m.names.end(), c);
      if (it == m.names.end()) continue;  // a model without fridges still crops its doors
      m.front_class[it - m.names.begin()] = true;
      m.full_pass_enabled[it - m.names.begin()] = true;
      ++known;
    }
    if (known == 0)
      throw std::invalid_argument("front crops: none of the front classes (DetectorOptions.front_classes) is a class of the model; it has: " +
                                  JoinNames(m.names));
    m.notes.push_back("front crops: up to " + std::to_string(m.options.front_crops) + " regions around the fronts found");
  }
  if (!m.options.rescorer_path.empty()) {
    if (std::find(m.names.begin(), m.names.end(), m.options.rescorer_class) == m.names.end())
      throw std::invalid_argument("unknown re-scorer class '" + m.options.rescorer_class +
                                  "' (DetectorOptions.rescorer_class); the model has: " + JoinNames(m.names));
    m.LoadRescorer(m.options.rescorer_path, m.options.rescorer_alpha, m.options.rescorer_class);
  }
}

void Detector::Impl::LoadRescorer(const std::filesystem::path& path, double alpha_option, const std::string& cls) {
  std::error_code ec;
  const std::string f = path.string();
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(f + ": re-scorer model file not found");
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error(f + ": is a directory, not an ONNX re-scorer");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(f + ": re-scorer model file is empty");
  const auto side_path = std::filesystem::path(path).replace_extension(".json");
  const std::string sf = side_path.string();
  if (!std::filesystem::exists(side_path, ec))
    throw std::runtime_error(sf + ": re-scorer sidecar not found (it gives crop_size, context, min_side_px, alpha)");
  const detail::RescorerSidecar side = detail::ParseRescorerSidecar(ReadJsonFile(side_path), sf);
  crop = side.crop;
  if (alpha_option >= 0.0)
    alpha = alpha_option;
  else if (side.alpha)
    alpha = *side.alpha;
  else
    throw std::runtime_error(sf + ": re-scorer sidecar needs a number 'alpha' (or give the option rescorer_alpha)");
  rescore_class = cls;
  // The detector's engine (an auto detector that fell back to OpenCV dnn does not retry ONNX Runtime).
  rescorer = MakeEngine(path, "", net->kind(), "re-scorer");
  // Check pass: one grey crop must give exactly one probability in [0, 1].
  const cv::Mat grey(crop.size_px, crop.size_px, CV_8UC3, cv::Scalar::all(114));
  cv::Mat out;
  try {
    out = rescorer->Run(cv::dnn::blobFromImage(grey, 1.0 / 255.0, cv::Size(), cv::Scalar(), true, false, CV_32F));
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(f + ": re-scorer forward pass on a " + std::to_string(crop.size_px) + " px crop failed: " + e.what());
  }
  if (out.total() != 1 || out.depth() != CV_32F || !(out.ptr<float>()[0] >= 0.0f && out.ptr<float>()[0] <= 1.0f))
    throw std::runtime_error(f + ": re-scorer must output one probability in [0, 1] per crop; got shape " +
                             ShapeString(ShapeOf(out)) + " for a " + std::to_string(crop.size_px) + " px crop");
  notes.push_back("re-scorer: " + f + " (" + std::to_string(crop.size_px) + " px crops, context " +
                  std::to_string(crop.context) + (crop.flip_average ? ", mean with the mirrored crop" : "") + ", alpha " + std::to_string(alpha) + ", class " + cls + ")");
}

void Detector::Impl::Rescore(const cv::Mat& bgr, DetectionResult& r) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> which;
  for (int i = 0; i < static_cast<int>(r.detections.size()); ++i)
    if (r.detections[i].class_name == rescore_class) which.push_back(i);
  if (which.empty()) return;
  const int n = static_cast<int>(which.size()), S = crop.size_px;
  const int views = crop.flip_average ? 2 : 1;  // crop k at k, its mirror at n + k
  const int shape[] = {views * n, 3, S, S};
  cv::Mat blob(4, shape, CV_32F);
  // Each S × S crop (and its mirror) through the detector's own packing (RGB planes, pixel / 255):
  // a letterbox of an S × S image onto S × S is the identity.
  const Letterbox identity = ComputeLetterbox(S, S, S, S);
  const std::size_t per_crop = static_cast<std::size_t>(3) * S * S;
  for (int k = 0; k < n; ++k) {
    cv::Mat c = RescorerCrop(bgr, r.detections[which[k]].box, crop);
    for (int v = 0; v < views; ++v) {
      if (v == 1) cv::flip(c, c, 1);
      const cv::Mat one = LetterboxBlob(c, identity);
      std::copy_n(one.ptr<float>(), per_crop, blob.ptr<float>() + static_cast<std::size_t>(k + v * n) * per_crop);
    }
  }
  cv::Mat out;
  try {
    out = rescorer->Run(blob);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(options.rescorer_path.string() + ": re-scorer forward pass failed: " + e.what());
  }
  if (static_cast<int>(out.total()) != views * n || out.depth() != CV_32F)
    throw std::runtime_error(options.rescorer_path.string() + ": re-scorer gave " + std::to_string(out.total()) +
                             " values for " + std::to_string(views * n) + " crops");
  const float* prob = out.ptr<float>();
  std::vector<bool> drop(r.detections.size(), false);
  int dropped = 0;
  for (int k = 0; k < n; ++k) {
    Detection& d = r.detections[which[k]];
    const double p = views == 2 ? 0.5 * (static_cast<double>(prob[k]) + prob[n + k]) : prob[k];
    d.score = CombineRescore(d.score, p, alpha);
    if (!(d.score > options.score_threshold)) drop[which[k]] = true, ++dropped;
  }
  std::vector<Detection> kept;
  kept.reserve(r.detections.size());
  for (std::size_t i = 0; i < r.detections.size(); ++i)
    if (!drop[i]) kept.push_back(std::move(r.detections[i]));
  std::stable_sort(kept.begin(), kept.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
  r.detections = std::move(kept);
  r.rescored = n;
  if (dropped)
    r.diagnostics.push_back(std::to_string(dropped) + " re-scored " + rescore_class + " boxes fell to the score threshold");
  r.rescore_ms = MsSince(t0);
}

Detector::~Detector() = default;
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;

const DetectorOptions& Detector::options() const { return impl_->options; }
const std::vector<std::string>& Detector::class_names() const { return impl_->names; }
OutputLayout Detector::layout() const { return impl_->layout; }
InferenceEngine Detector::engine() const { return impl_->net->kind(); }
std::string Detector::engine_description() const { return impl_->net->description(); }
int Detector::input_width() const { return impl_->input_w; }
int Detector::input_height() const { return impl_->input_h; }
const std::vector<std::string>& Detector::load_notes() const { return impl_->notes; }

DetectionResult Detector::Detect(const cv::Mat& image) {
  Impl& m = *impl_;
  const DetectorOptions& o = m.options;
  DetectionResult r;
  auto t0 = std::chrono::steady_clock::now();
  const cv::Mat bgr = ToBgr8(image, &r.diagnostics);
  r.image_width = bgr.cols;
  r.image_height = bgr.rows;
  r.letterbox = ComputeLetterbox(bgr.cols, bgr.rows, m.input_w, m.input_h);
  r.engine = m.net->kind();
  r.preprocess_ms = MsSince(t0);

  const double low = o.keep_raw ? std::min(o.score_threshold, o.raw_score_threshold) : o.score_threshold;
  // All candidates of every pass, boxes in original-image pixels.
  std::vector<DetectionCandidate> all;
  auto run_pass = [&](const cv::Mat& view, const Letterbox& lb, int x0, int y0, const std::vector<bool>& enabled) {
    auto t = std::chrono::steady_clock::now();
    const cv::Mat blob = LetterboxBlob(view, lb);
    r.preprocess_ms += MsSince(t);
    t = std::chrono::steady_clock::now();
    cv::Mat out;
    try {
      out = m.Forward(blob);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(o.model_path.string() + ": forward pass failed: " + e.what());
    }
    r.inference_ms += MsSince(t);
    t = std::chrono::steady_clock::now();
    const double inv = 1.0 / lb.scale;
    for (DetectionCandidate c : DecodeOutput(out, m.layout, low, enabled)) {
      c.x1 = c.x1 * inv + x0;
      c.x2 = c.x2 * inv + x0;
      c.y1 = c.y1 * inv + y0;
      c.y2 = c.y2 * inv + y0;
      all.push_back(c);
    }
    r.postprocess_ms += MsSince(t);
  };
  run_pass(bgr, r.letterbox, 0, 0, m.full_pass_enabled);
  const std::size_t full_pass_candidates = all.size();
  const int n = o.tiles_per_side;
  for (int ty = 0; n > 1 && ty < n; ++ty) {
    for (int tx = 0; tx < n; ++tx) {
      const auto [xa, xb] = TileSpan(tx, n, o.tile_overlap, bgr.cols);
      const auto [ya, yb] = TileSpan(ty, n, o.tile_overlap, bgr.rows);
      if (xb - xa < 1 || yb - ya < 1) continue;
      const cv::Mat tile = bgr(cv::Rect(xa, ya, xb - xa, yb - ya));
      run_pass(tile, ComputeLetterbox(tile.cols, tile.rows, m.input_w, m.input_h), xa, ya, m.tile_class_enabled);
      ++r.passes;
    }
  }
  if (o.front_crops > 0) {
    // The full-image pass's fronts (the first candidates in `all`; tiles may find fronts too when
    // tile_classes includes them, but only the whole image sees a whole front), after NMS.
    std::vector<DetectionCandidate> fronts;
    for (std::size_t i = 0; i < full_pass_candidates; ++i)
      if (all[i].score >= o.front_min_score && m.front_class[all[i].class_id]) fronts.push_back(all[i]);
    std::vector<Detection> front_boxes;
    for (int i : NonMaximumSuppression(fronts, o.nms_iou, false)) {
      const auto& c = fronts[i];
      front_boxes.push_back(Detection{m.names[c.class_id], c.score, Box2d{c.x1, c.y1, c.x2 - c.x1, c.y2 - c.y1}});
    }
    for (const cv::Rect& reg : FrontCropRegions(front_boxes, bgr.cols, bgr.rows, m.input_w, m.input_h, o.front_crops,
                                                o.front_crop_margin, o.front_crop_max_fraction, o.front_crop_min_gain)) {
      const cv::Mat crop = bgr(reg);
      run_pass(crop, ComputeLetterbox(crop.cols, crop.rows, m.input_w, m.input_h), reg.x, reg.y, m.tile_class_enabled);
      ++r.passes;
    }
    // Fronts decoded only to open regions leave with them.
    all.erase(std::remove_if(all.begin(), all.end(), [&](const DetectionCandidate& c) { return !m.class_enabled[c.class_id]; }), all.end());
  }

  t0 = std::chrono::steady_clock::now();
  std::vector<DetectionCandidate> cand;
  cand.reserve(all.size());
  for (const auto& c : all)
    if (c.score > o.score_threshold) cand.push_back(c);
  r.candidates = static_cast<int>(cand.size());

  const double W = r.image_width, H = r.image_height;
  auto to_detection = [&](const DetectionCandidate& c, Detection& d) {
    const double x1 = std::clamp(c.x1, 0.0, W), x2 = std::clamp(c.x2, 0.0, W);
    const double y1 = std::clamp(c.y1, 0.0, H), y2 = std::clamp(c.y2, 0.0, H);
    if (!(x2 > x1 && y2 > y1)) return false;  // outside the image, empty, or NaN
    d.class_name = m.names[c.class_id];
    d.score = c.score;
    d.box = Box2d{x1, y1, x2 - x1, y2 - y1};
    return true;
  };
  // A box wholly in the letterbox padding is empty once clipped: it still suppresses in NMS but
  // does not count toward max_detections.
  std::vector<bool> inside(cand.size());
  for (std::size_t i = 0; i < cand.size(); ++i) {
    Detection d;
    inside[i] = to_detection(cand[i], d);
  }
  // Survivors by decreasing score: NMS over all candidates, or, with tiles and box fusion, NMS over
  // the other classes plus the fused boxes of the tile classes.
  std::vector<DetectionCandidate> kept;
  const bool fuse = r.passes > 1 && o.tile_merge == TileMerge::kBoxFusion;
  if (fuse) {
    std::vector<DetectionCandidate> rest;
    std::vector<bool> rest_inside;
    for (std::size_t i = 0; i < cand.size(); ++i) {
      if (m.tile_class_enabled[cand[i].class_id]) continue;
      rest.push_back(cand[i]);
      rest_inside.push_back(inside[i]);
    }
    for (int i : NonMaximumSuppression(rest, o.nms_iou, o.class_aware_nms, o.max_detections, rest_inside)) kept.push_back(rest[i]);
    for (const auto& f : WeightedBoxFusion(cand, o.fusion_iou, m.tile_class_enabled)) kept.push_back(f);
    std::stable_sort(kept.begin(), kept.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  } else {
    for (int i : NonMaximumSuppression(cand, o.nms_iou, o.class_aware_nms, o.max_detections, inside)) kept.push_back(cand[i]);
  }
  int dropped = 0;
  for (const auto& c : kept) {
    Detection d;
    if (!to_detection(c, d)) {
      ++dropped;
      continue;
    }
    r.detections.push_back(std::move(d));
    if (static_cast<int>(r.detections.size()) >= o.max_detections) break;
  }
  if (dropped) r.diagnostics.push_back(std::to_string(dropped) + " boxes empty after clipping to the image were dropped");
  r.postprocess_ms += MsSince(t0);
  if (m.rescorer) m.Rescore(bgr, r);
  t0 = std::chrono::steady_clock::now();
  if (o.keep_raw) {
    std::vector<int> order;
    for (int i = 0; i < static_cast<int>(all.size()); ++i)
      if (all[i].score > o.raw_score_threshold) order.push_back(i);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return all[a].score > all[b].score; });
    r.raw.reserve(order.size());
    for (int i : order) {
      Detection d;
      if (to_detection(all[i], d)) r.raw.push_back(std::move(d));
    }
  }
  r.postprocess_ms += MsSince(t0);
  return r;
}

}  // namespace ajar
