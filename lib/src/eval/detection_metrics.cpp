#include "ajar/eval/detection_metrics.hpp"

#include "report_util.hpp"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <cmath>
#include <cstdio>
#include <map>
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

namespace ajar {

namespace {

using Json = nlohmann::ordered_json;

Json Num(double v) { return detail::JsonNumber(v); }

// At most ~max_points of a curve, always with the last point (the final recall).
Json Curve(const PrCurve& c, std::size_t max_points = 800) {
  Json j = {{"recall", Json::array()}, {"precision", Json::array()}, {"score", Json::array()}};
  const std::size_t n = c.recall.size();
  const std::size_t step = n > max_points ? (n + max_points - 1) / max_points : 1;
  for (std::size_t i = 0; i < n; i += step) {
    j["recall"].push_back(c.recall[i]);
    j["precision"].push_back(c.precision[i]);
    j["score"].push_back(c.score[i]);
  }
  if (n && (n - 1) % step) {
    j["recall"].push_back(c.recall.back());
    j["precision"].push_back(c.precision.back());
    j["score"].push_back(c.score.back());
  }
  return j;
}

Json RateJson(const TopBoxRate& r) {
  return {{"rate", Num(r.rate)}, {"hits", r.hits}, {"images", r.images}, {"negative_images", r.negative_images},
          {"false_alarms", r.false_alarms}};
}

std::string Fixed(double v, int digits = 3) { return detail::Fixed(v, digits); }

std::string Pct(double v) { return std::isfinite(v) ? Fixed(100.0 * v, 1) : "–"; }

double MaxRecall(const ClassMetrics& c) { return c.curve.recall.empty() ? 0.0 : c.curve.recall.back(); }

}  // namespace

EvalInputs LoadEvalImages(const std::filesystem::path& detections_jsonl, const std::filesystem::path& labels_dir,
                          const std::vector<std::string>& class_names) {
  EvalInputs out;
  std::error_code ec;
  if (!std::filesystem::is_directory(labels_dir, ec)) throw std::runtime_error(labels_dir.string() + ": not a label folder");
  for (const FrameResult& f : ReadJsonl(detections_jsonl)) {
    if (f.error || !f.detections) {
      ++out.failed_inputs;
      continue;
    }
    if (!f.width || !f.height)
      throw std::runtime_error(detections_jsonl.string() + ": " + f.image + ": no width/height in the line");
    EvalImage e;
    e.image = f.image;
    e.detections = *f.detections;
    const auto label_file = labels_dir / (std::filesystem::path(f.image).stem().string() + ".txt");
    out.images_with_label_file += std::filesystem::exists(label_file, ec);
    e.truth = ReadYoloLabels(label_file, class_names, *f.width, *f.height);
    out.images.push_back(std::move(e));
  }
  if (out.images.empty()) throw std::runtime_error(detections_jsonl.string() + ": no successfully processed images");
  return out;
}

EvalInputs LoadEvalImagesFromTruth(const std::filesystem::path& detections_jsonl, const std::filesystem::path& truth_jsonl,
                                   const std::vector<std::string>& class_names) {
  std::map<std::string, std::vector<GroundTruthBox>> truth;
  for (const FrameResult& t : ReadJsonl(truth_jsonl)) {
    auto& boxes = truth[std::filesystem::path(t.image).stem().string()];
    if (!t.objects) continue;
    for (const ObjectResult& o : *t.objects)
      if (o.box && std::find(class_names.begin(), class_names.end(), o.class_name) != class_names.end())
        boxes.push_back(GroundTruthBox{o.class_name, *o.box});
  }
  EvalInputs out;
  for (const FrameResult& f : ReadJsonl(detections_jsonl)) {
    if (f.error || !f.detections) {
      ++out.failed_inputs;
      continue;
    }
    EvalImage e;
    e.image = f.image;
    e.detections = *f.detections;
    const auto it = truth.find(std::filesystem::path(f.image).stem().string());
    if (it != truth.end()) {
      e.truth = it->second;
      ++out.images_with_label_file;
    }
    out.images.push_back(std::move(e));
  }
  if (out.images.empty()) throw std::runtime_error(detections_jsonl.string() + ": no successfully processed images");
  return out;
}

nlohmann::ordered_json DetectionEvaluationJson(const DetectionEvaluation& ev, const EvalInputs& inputs,
                                               const DetectionEvalOptions& opt) {
  Json j;
  j["images"] = ev.images;
  j["images_with_label_file"] = inputs.images_with_label_file;
  j["failed_inputs"] = inputs.failed_inputs;
  j["ap_iou"] = opt.ap_iou;
  j["map"] = Num(ev.map);
  j["classes"] = Json::array();
  for (const auto& c : ev.classes)
    j["classes"].push_back({{"class", c.class_name}, {"ap", Num(c.ap)}, {"num_truth", c.num_truth},
                            {"num_detections", c.num_detections}, {"true_positives", c.true_positives},
                            {"max_recall", MaxRecall(c)}, {"curve", Curve(c.curve)}});
  j["recognition"] = RateJson(ev.recognition);
  j["recognition"]["definition"] = "Klingbeil: top-scoring handle box IoU > " + Fixed(opt.recognition_iou, 2);
  j["detection"] = RateJson(ev.detection);
  j["detection"]["definition"] = "KMR iiwa: highest-confidence handle box with score >= " +
                                 Fixed(opt.operating_threshold, 2) + " (ties: larger area), IoU >= " +
                                 Fixed(opt.detection_iou, 2);
  j["detection"]["operating_threshold"] = opt.operating_threshold;
  return j;
}

std::string DetectionEvaluationMarkdown(const DetectionEvaluation& ev, const DetectionEvalOptions& opt) {
  std::ostringstream md;
  md << "| class | labels | detections | AP@0.5 | max recall |\n|---|---:|---:|---:|---:|\n";
  for (const auto& c : ev.classes)
    md << "| " << c.class_name << " | " << c.num_truth << " | " << c.num_detections << " | " << Fixed(c.ap) << " | "
       << Fixed(MaxRecall(c)) << " |\n";
  md << "| **mAP** | | | **" << Fixed(ev.map) << "** | |\n\n";
  md << "| rate | value | hits / images with a handle | false alarms / images without |\n|---|---:|---:|---:|\n";
  md << "| recognition (Klingbeil: top handle box IoU > " << Fixed(opt.recognition_iou, 1) << ") | "
     << Pct(ev.recognition.rate) << " % | " << ev.recognition.hits << " / " << ev.recognition.images << " | "
     << ev.recognition.false_alarms << " / " << ev.recognition.negative_images << " |\n";
  md << "| detection (KMR iiwa: best handle box, score >= " << Fixed(opt.operating_threshold, 2) << ") | "
     << Pct(ev.detection.rate) << " % | " << ev.detection.hits << " / " << ev.detection.images << " | "
     << ev.detection.false_alarms << " / " << ev.detection.negative_images << " |\n";
  return md.str();
}

// Hand-drawn with cv::line / cv::putText rather than a plotting library: the library's only drawing
// dependency is OpenCV's imgproc, and these are four step curves on a fixed unit square.
cv::Mat DrawPrCurves(const DetectionEvaluation& ev, int width, int height) {
  if (width < 200 || height < 150) throw std::invalid_argument("DrawPrCurves: the picture must be at least 200 x 150 px");
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 40, bottom = 55;
  const int pw = width - left - right, ph = height - top - bottom;
  auto px = [&](double recall, double precision) {
    return cv::Point(left + static_cast<int>(std::lround(recall * pw)), top + static_cast<int>(std::lround((1.0 - precision) * ph)));
  };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  for (int k = 0; k <= 10; ++k) {  // grid and tick labels every 0.1
    const double v = k / 10.0;
    cv::line(img, px(v, 0), px(v, 1), cv::Scalar(225, 225, 225), 1);
    cv::line(img, px(0, v), px(1, v), cv::Scalar(225, 225, 225), 1);
    if (k % 2 == 0) {
      cv::putText(img, Fixed(v, 1), px(v, 0) + cv::Point(-10, 20), font, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
      cv::putText(img, Fixed(v, 1), px(0, v) + cv::Point(-38, 5), font, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    }
  }
  cv::rectangle(img, px(0, 1), px(1, 0), cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "recall", cv::Point(left + pw / 2 - 25, height - 12), font, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "precision", cv::Point(6, top - 14), font, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "AP@0.5 (VOC all-point), " + std::to_string(ev.images) + " images, mAP " + Fixed(ev.map),
              cv::Point(left + 80, top - 14), font, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  // Distinct colours (BGR) for up to 8 classes: Okabe–Ito, readable by colour-blind viewers.
  const cv::Scalar colours[] = {{178, 114, 0}, {0, 94, 213}, {115, 158, 0}, {167, 121, 204},
                                {233, 180, 86}, {66, 228, 240}, {0, 159, 230}, {0, 0, 0}};
  std::vector<std::pair<std::string, cv::Scalar>> legend;
  for (std::size_t i = 0; i < ev.classes.size(); ++i) {
    const ClassMetrics& c = ev.classes[i];
    if (c.num_truth == 0) continue;
    const cv::Scalar col = colours[i % 8];
    // The precision envelope (what AP integrates), as a step curve.
    const auto& r = c.curve.recall;
    std::vector<double> env(c.curve.precision);
    for (std::size_t k = env.size(); k-- > 1;) env[k - 1] = std::max(env[k - 1], env[k]);
    cv::Point prev = px(0, env.empty() ? 0 : env[0]);
    for (std::size_t k = 0; k < r.size(); ++k) {
      const cv::Point a = px(r[k], env[k]);
      cv::line(img, prev, cv::Point(a.x, prev.y), col, 2, cv::LINE_AA);
      cv::line(img, cv::Point(a.x, prev.y), a, col, 2, cv::LINE_AA);
      prev = a;
    }
    legend.emplace_back(c.class_name + "  AP " + Fixed(c.ap) + "  (" + std::to_string(c.num_truth) + " labels)", col);
  }
  // The legend in the lower-left corner (low recall and low precision: where PR curves never run),
  // on white, sized to its text.
  int text_w = 0;
  for (const auto& [text, col] : legend) text_w = std::max(text_w, cv::getTextSize(text, font, 0.5, 1, nullptr).width);
  const int row_h = 22, box_w = text_w + 50, box_h = row_h * static_cast<int>(legend.size()) + 10;
  const cv::Point box_tl(left + 8, top + ph - 8 - box_h);
  if (!legend.empty()) {
    cv::rectangle(img, box_tl, box_tl + cv::Point(box_w, box_h), cv::Scalar(255, 255, 255), cv::FILLED);
    cv::rectangle(img, box_tl, box_tl + cv::Point(box_w, box_h), cv::Scalar(160, 160, 160), 1);
  }
  for (std::size_t k = 0; k < legend.size(); ++k) {
    const cv::Point at = box_tl + cv::Point(8, 20 + row_h * static_cast<int>(k));
    cv::line(img, at + cv::Point(0, -5), at + cv::Point(28, -5), legend[k].second, 3, cv::LINE_AA);
    cv::putText(img, legend[k].first, at + cv::Point(36, 0), font, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  if (legend.empty())
    cv::putText(img, "no labelled objects", px(0.35, 0.5), font, 0.8, cv::Scalar(0, 0, 200), 2, cv::LINE_AA);
  return img;
}

}  // namespace ajar
