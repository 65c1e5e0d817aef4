#include "ajar/eval/detection_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace ajar {

void DetectionEvalOptions::Validate() const {
  auto in01 = [](double v, const char* field) {
    if (!(v >= 0.0 && v <= 1.0))
      throw std::invalid_argument(std::string("DetectionEvalOptions.") + field + ": " + std::to_string(v) + " is not in [0, 1]");
  };
  in01(ap_iou, "ap_iou");
  in01(recognition_iou, "recognition_iou");
  in01(detection_iou, "detection_iou");
  in01(operating_threshold, "operating_threshold");
  if (handle_class.empty()) throw std::invalid_argument("DetectionEvalOptions.handle_class: empty");
}

std::vector<GroundTruthBox> ReadYoloLabels(const std::filesystem::path& file, const std::vector<std::string>& class_names,
                                           int width, int height) {
  std::vector<GroundTruthBox> out;
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return out;
  std::ifstream f(file);
  if (!f) throw std::runtime_error(file.string() + ": cannot read label file");
  int line_no = 0;
  for (std::string line; std::getline(f, line);) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream s(line);
    int cls;
    double cx, cy, w, h;
    if (!(s >> cls >> cx >> cy >> w >> h))
      throw std::runtime_error(file.string() + ": line " + std::to_string(line_no) + ": expected 'class cx cy w h', got '" +
                               line + "'");
    if (cls < 0 || cls >= static_cast<int>(class_names.size()))
      throw std::runtime_error(file.string() + ": line " + std::to_string(line_no) + ": class id " + std::to_string(cls) +
                               " out of range (" + std::to_string(class_names.size()) + " classes)");
    GroundTruthBox g;
    g.class_name = class_names[cls];
    g.box = Box2d{(cx - 0.5 * w) * width, (cy - 0.5 * h) * height, w * width, h * height};
    out.push_back(g);
  }
  return out;
}

namespace {

int ClassIndex(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) throw std::invalid_argument("class '" + name + "' is not in the model's class names");
  return static_cast<int>(it - names.begin());
}

}  // namespace

std::string FormatYoloLabels(const std::vector<Detection>& detections, const std::vector<std::string>& class_names,
                             int width, int height, bool with_score) {
  if (width < 1 || height < 1) throw std::invalid_argument("FormatYoloLabels: image size must be at least 1 x 1 px");
  std::string out;
  char line[160];
  for (const Detection& d : detections) {
    const Box2d& b = d.box;
    std::snprintf(line, sizeof(line), "%d %.6f %.6f %.6f %.6f", ClassIndex(class_names, d.class_name),
                  (b.x + 0.5 * b.w) / width, (b.y + 0.5 * b.h) / height, b.w / width, b.h / height);
    out += line;
    if (with_score) {
      std::snprintf(line, sizeof(line), " %.5f", d.score);
      out += line;
    }
    out += "\n";
  }
  return out;
}

nlohmann::ordered_json CocoResults(long long image_id, const std::string& file_name,
                                   const std::vector<Detection>& detections, const std::vector<std::string>& class_names) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (const Detection& d : detections) {
    nlohmann::ordered_json r;
    r["image_id"] = image_id;
    r["category_id"] = ClassIndex(class_names, d.class_name);
    r["bbox"] = {d.box.x, d.box.y, d.box.w, d.box.h};
    r["score"] = d.score;
    r["file_name"] = file_name;
    out.push_back(std::move(r));
  }
  return out;
}

double VocAllPointAp(const std::vector<double>& recall, const std::vector<double>& precision) {
  if (recall.size() != precision.size()) throw std::invalid_argument("VocAllPointAp: recall and precision differ in length");
  std::vector<double> mrec{0.0}, mpre{0.0};
  mrec.insert(mrec.end(), recall.begin(), recall.end());
  mpre.insert(mpre.end(), precision.begin(), precision.end());
  mrec.push_back(1.0);
  mpre.push_back(0.0);
  for (std::size_t i = mpre.size() - 1; i-- > 0;) mpre[i] = std::max(mpre[i], mpre[i + 1]);
  double ap = 0.0;
  for (std::size_t i = 0; i + 1 < mrec.size(); ++i)
    if (mrec[i + 1] != mrec[i]) ap += (mrec[i + 1] - mrec[i]) * mpre[i + 1];
  return ap;
}

ClassMetrics EvaluateClass(const std::vector<EvalImage>& images, const std::string& class_name, double iou) {
  ClassMetrics m;
  m.class_name = class_name;
  struct Ranked {
    double score;
    std::size_t image;
    const Box2d* box;
  };
  std::vector<Ranked> ranked;
  std::vector<std::vector<const Box2d*>> truth(images.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    for (const auto& g : images[i].truth)
      if (g.class_name == class_name) truth[i].push_back(&g.box);
    m.num_truth += static_cast<int>(truth[i].size());
    for (const auto& d : images[i].detections)
      if (d.class_name == class_name) ranked.push_back({d.score, i, &d.box});
  }
  m.num_detections = static_cast<int>(ranked.size());
  std::stable_sort(ranked.begin(), ranked.end(), [](const Ranked& a, const Ranked& b) { return a.score > b.score; });
  std::vector<std::vector<bool>> used(images.size());
  for (std::size_t i = 0; i < images.size(); ++i) used[i].assign(truth[i].size(), false);
  int tp = 0, fp = 0;
  for (const auto& r : ranked) {
    const auto& g = truth[r.image];
    double best = -1.0;
    std::size_t best_j = 0;
    for (std::size_t j = 0; j < g.size(); ++j) {
      const double v = IoU(*r.box, *g[j]);
      if (v > best) best = v, best_j = j;
    }
    if (!g.empty() && best >= iou && !used[r.image][best_j]) {
      used[r.image][best_j] = true;
      ++tp;
    } else {
      ++fp;
    }
    m.curve.score.push_back(r.score);
    m.curve.recall.push_back(m.num_truth > 0 ? static_cast<double>(tp) / m.num_truth : 0.0);
    m.curve.precision.push_back(static_cast<double>(tp) / (tp + fp));
  }
  m.true_positives = tp;
  if (m.num_truth > 0) m.ap = VocAllPointAp(m.curve.recall, m.curve.precision);
  return m;
}

namespace {

double BestIoU(const Box2d& box, const EvalImage& img, const std::string& cls) {
  double best = 0.0;
  for (const auto& g : img.truth)
    if (g.class_name == cls) best = std::max(best, IoU(box, g.box));
  return best;
}

bool HasClass(const EvalImage& img, const std::string& cls) {
  return std::any_of(img.truth.begin(), img.truth.end(), [&](const GroundTruthBox& g) { return g.class_name == cls; });
}

void Finish(TopBoxRate& r) {
  if (r.images > 0) r.rate = static_cast<double>(r.hits) / r.images;
}

}  // namespace

TopBoxRate RecognitionRate(const std::vector<EvalImage>& images, const std::string& handle_class, double iou) {
  TopBoxRate r;
  for (const auto& img : images) {
    const Detection* top = nullptr;
    for (const auto& d : img.detections)
      if (d.class_name == handle_class && (!top || d.score > top->score)) top = &d;
    if (!HasClass(img, handle_class)) {
      ++r.negative_images;
      r.false_alarms += top != nullptr;
      continue;
    }
    ++r.images;
    if (top && BestIoU(top->box, img, handle_class) > iou) ++r.hits;
  }
  Finish(r);
  return r;
}

TopBoxRate DetectionRateHighestConfidence(const std::vector<EvalImage>& images, const std::string& handle_class,
                                          double iou, double operating_threshold) {
  TopBoxRate r;
  for (const auto& img : images) {
    const Detection* sel = nullptr;
    for (const auto& d : img.detections) {
      if (d.class_name != handle_class || d.score < operating_threshold) continue;
      if (!sel || d.score > sel->score || (d.score == sel->score && d.box.Area() > sel->box.Area())) sel = &d;
    }
    if (!HasClass(img, handle_class)) {
      ++r.negative_images;
      r.false_alarms += sel != nullptr;
      continue;
    }
    ++r.images;
    if (sel && BestIoU(sel->box, img, handle_class) >= iou) ++r.hits;
  }
  Finish(r);
  return r;
}

DetectionEvaluation EvaluateDetections(const std::vector<EvalImage>& images, const std::vector<std::string>& class_names,
                                       const DetectionEvalOptions& options) {
  options.Validate();
  DetectionEvaluation e;
  e.images = static_cast<int>(images.size());
  double sum = 0.0;
  int n = 0;
  for (const auto& c : class_names) {
    e.classes.push_back(EvaluateClass(images, c, options.ap_iou));
    if (!std::isnan(e.classes.back().ap)) sum += e.classes.back().ap, ++n;
  }
  if (n > 0) e.map = sum / n;
  e.recognition = RecognitionRate(images, options.handle_class, options.recognition_iou);
  e.detection = DetectionRateHighestConfidence(images, options.handle_class, options.detection_iou,
                                               options.operating_threshold);
  return e;
}

}  // namespace ajar
