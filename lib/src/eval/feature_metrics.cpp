#include "ajar/eval/feature_metrics.hpp"

#include "report_util.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace ajar {

namespace {

constexpr double kChi2_3_95 = 7.814727903251178;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

using detail::TruthFlag;
const auto& Stem = detail::ImageStem;

double Mean(const std::vector<double>& v) {
  return v.empty() ? kNaN : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

// numpy.percentile's default (linear interpolation between the closest ranks).
double Percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const double pos = q / 100.0 * static_cast<double>(sorted.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

nlohmann::ordered_json Num(double v) { return detail::JsonNumber(v); }

std::string Fmt(double v, int digits = 1) { return detail::Fixed(v, digits); }

}  // namespace

std::vector<FeatureMatch> MatchFeatures(const std::vector<FrameResult>& truth, const std::vector<FrameResult>& results,
                                        const FeatureEvalOptions& options) {
  std::map<std::string, const FrameResult*> by_stem;
  for (const FrameResult& r : results) by_stem[Stem(r.image)] = &r;  // the last line of a stem wins
  std::vector<FeatureMatch> out;
  for (const FrameResult& t : truth) {
    const auto it = by_stem.find(Stem(t.image));
    static const std::vector<ObjectResult> kNone;
    const std::vector<ObjectResult>& objs = it != by_stem.end() && it->second->objects ? *it->second->objects : kNone;
    if (!t.objects) continue;
    for (const ObjectResult& o : *t.objects) {
      if (o.class_name != "handle" || !o.box) continue;
      if (!options.all_handles && !TruthFlag(o, "target")) continue;
      const ObjectResult* best = nullptr;
      double best_iou = options.match_iou;
      for (const ObjectResult& q : objs) {
        if (!q.box) continue;
        const double v = IoU(*o.box, *q.box);
        if (v >= best_iou) best = &q, best_iou = v;
      }
      FeatureMatch m;
      m.image = t.image;
      m.frame = t.frame;
      m.type = o.type.value_or("");
      m.distance_m = o.p1 ? o.p1->norm() : kNaN;
      m.matched = best != nullptr;
      m.measured = best && best->status == "measured";
      m.visible = o.visible.value_or(1.0);
      m.truncated = TruthFlag(o, "truncated");
      if (best) {
        m.reason = best->reason;
        m.type_ok = best->type == o.type;
        if (o.type == "lever" && o.turn && !o.turn->empty()) m.turn_ok = best->turn == o.turn;
        if (o.p1_img && best->p1_img) m.p1_img_px = (*best->p1_img - *o.p1_img).norm();
      }
      if (m.measured && best->p1 && o.p1) {
        const Eigen::Vector3d e = *best->p1 - *o.p1;
        m.p1_mm = 1000.0 * e.norm();
        if (o.task_frame) m.p1_axis_mm = 1000.0 * (o.task_frame->orientation.toRotationMatrix().transpose() * e).cwiseAbs();
        if (o.p2 && best->p2) m.p2_mm = 1000.0 * (*best->p2 - *o.p2).norm();
        if (o.v1 && best->v1 && best->v1->norm() > 0)
          m.v1_deg = std::acos(std::clamp(o.v1->dot(*best->v1) / best->v1->norm(), -1.0, 1.0)) * 180.0 / M_PI;
        if (best->task_frame && best->task_frame->covariance) {
          Eigen::Matrix3d C = best->task_frame->covariance->topLeftCorner<3, 3>();
          C = 0.5 * (C + C.transpose()).eval();
          const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
          const Eigen::Vector3d w = es.eigenvalues().cwiseMax(1e-12);
          m.nees = (es.eigenvectors().transpose() * e).cwiseAbs2().cwiseQuotient(w).sum();
        }
      }
      out.push_back(std::move(m));
    }
  }
  return out;
}

ErrorStats Stats(std::vector<double> v) {
  ErrorStats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median = Percentile(v, 50);
  s.mean = Mean(v);
  s.p90 = Percentile(v, 90);
  s.p95 = Percentile(v, 95);
  s.worst = v.back();
  return s;
}

FeatureEvaluation SummariseFeatures(const std::vector<FeatureMatch>& matches) {
  FeatureEvaluation ev;
  ev.targets = static_cast<int>(matches.size());
  std::vector<double> p1, p2, v1, px, nees, turn, type;
  Eigen::Vector3d axis_sum = Eigen::Vector3d::Zero();
  int axis_n = 0;
  for (const FeatureMatch& m : matches) {
    ev.matched += m.matched;
    if (m.turn_ok) turn.push_back(*m.turn_ok);
    if (m.type_ok) type.push_back(*m.type_ok);
    if (m.p1_img_px) px.push_back(*m.p1_img_px);
    if (!m.measured) continue;
    ++ev.measured;
    if (m.p1_mm) p1.push_back(*m.p1_mm);
    if (m.p2_mm) p2.push_back(*m.p2_mm);
    if (m.v1_deg) v1.push_back(*m.v1_deg);
    if (m.nees) nees.push_back(*m.nees);
    if (m.p1_axis_mm) axis_sum += *m.p1_axis_mm, ++axis_n;
  }
  ev.p1_mm = Stats(p1);
  ev.p2_mm = Stats(p2);
  ev.v1_deg = Stats(v1);
  ev.p1_img_px = Stats(px);
  ev.nees = Stats(nees);
  if (axis_n) ev.p1_axis_mae_mm = axis_sum / axis_n;
  const auto within = static_cast<double>(std::count_if(p1.begin(), p1.end(), [](double e) { return e < 20.0; }));
  if (ev.targets) ev.within_2cm = within / ev.targets;
  if (!p1.empty()) ev.within_2cm_measured = within / static_cast<double>(p1.size());
  if (!nees.empty())
    ev.nees_in95 = static_cast<double>(std::count_if(nees.begin(), nees.end(), [](double e) { return e < kChi2_3_95; })) /
                   static_cast<double>(nees.size());
  ev.turn_accuracy = Mean(turn);
  ev.turn_n = static_cast<int>(turn.size());
  ev.type_accuracy = Mean(type);
  return ev;
}

nlohmann::ordered_json FeatureEvaluationJson(const FeatureEvaluation& ev, const std::vector<FeatureMatch>& matches) {
  nlohmann::ordered_json j;
  j["targets"] = ev.targets;
  j["matched"] = ev.matched;
  j["measured"] = ev.measured;
  j["p1_mm"] = detail::StatsJson(ev.p1_mm);
  j["p2_mm"] = detail::StatsJson(ev.p2_mm);
  j["p1_axis_mae_mm"] = {Num(ev.p1_axis_mae_mm.x()), Num(ev.p1_axis_mae_mm.y()), Num(ev.p1_axis_mae_mm.z())};
  j["v1_deg"] = detail::StatsJson(ev.v1_deg);
  j["within_2cm"] = Num(ev.within_2cm);
  j["within_2cm_measured"] = Num(ev.within_2cm_measured);
  j["nees"] = detail::StatsJson(ev.nees);
  j["nees_in95"] = Num(ev.nees_in95);
  j["turn_accuracy"] = Num(ev.turn_accuracy);
  j["turn_n"] = ev.turn_n;
  j["type_accuracy"] = Num(ev.type_accuracy);
  j["p1_img_px"] = detail::StatsJson(ev.p1_img_px);
  j["matches"] = nlohmann::ordered_json::array();
  for (const FeatureMatch& m : matches) {
    nlohmann::ordered_json r;
    r["image"] = m.image;
    r["frame"] = m.frame ? nlohmann::ordered_json(*m.frame) : nlohmann::ordered_json(nullptr);
    r["type"] = m.type;
    r["distance_m"] = Num(m.distance_m);
    r["matched"] = m.matched;
    r["measured"] = m.measured;
    r["p1_mm"] = m.p1_mm ? Num(*m.p1_mm) : nullptr;
    r["v1_deg"] = m.v1_deg ? Num(*m.v1_deg) : nullptr;
    r["nees"] = m.nees ? Num(*m.nees) : nullptr;
    r["reason"] = m.reason ? nlohmann::ordered_json(*m.reason) : nlohmann::ordered_json(nullptr);
    j["matches"].push_back(std::move(r));
  }
  return j;
}

std::string FeatureEvaluationMarkdown(const FeatureEvaluation& ev) {
  std::ostringstream md;
  md << "| targets | matched | measured | p1 mm median / p90 / worst | within 2 cm (all / measured) | p2 mm median | "
        "x y z MAE mm | v1 deg median | NEES mean / < 7.81 | turn | type |\n"
     << "|---:|---:|---:|---|---|---:|---|---:|---|---:|---:|\n";
  md << "| " << ev.targets << " | " << ev.matched << " | " << ev.measured << " | " << Fmt(ev.p1_mm.median) << " / "
     << Fmt(ev.p1_mm.p90) << " / " << Fmt(ev.p1_mm.worst) << " | " << Fmt(100 * ev.within_2cm) << " % / "
     << Fmt(100 * ev.within_2cm_measured) << " % | " << Fmt(ev.p2_mm.median) << " | " << Fmt(ev.p1_axis_mae_mm.x()) << " "
     << Fmt(ev.p1_axis_mae_mm.y()) << " " << Fmt(ev.p1_axis_mae_mm.z()) << " | " << Fmt(ev.v1_deg.median, 2) << " | "
     << Fmt(ev.nees.mean, 2) << " / " << Fmt(100 * ev.nees_in95) << " % | " << Fmt(100 * ev.turn_accuracy) << " % ("
     << ev.turn_n << ") | " << Fmt(100 * ev.type_accuracy) << " % |\n";
  return md.str();
}

// Hand-drawn with cv::line / cv::putText for the reason given at DrawPrCurves.
cv::Mat DrawP1ErrorCdf(const std::vector<FeatureMatch>& matches, int width, int height) {
  if (width < 200 || height < 150) throw std::invalid_argument("DrawP1ErrorCdf: the picture must be at least 200 x 150 px");
  std::vector<double> e;
  for (const auto& m : matches)
    if (m.measured && m.p1_mm) e.push_back(*m.p1_mm);
  std::sort(e.begin(), e.end());
  const double x_max = std::max(50.0, e.empty() ? 50.0 : std::min(200.0, Percentile(e, 95) * 1.2));
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 40, bottom = 55, pw = width - left - right, ph = height - top - bottom;
  auto px = [&](double x_mm, double frac) {
    return cv::Point(left + static_cast<int>(std::lround(std::min(x_mm, x_max) / x_max * pw)),
                     top + static_cast<int>(std::lround((1.0 - frac) * ph)));
  };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  for (int k = 0; k <= 10; ++k) {
    cv::line(img, px(x_max * k / 10, 0), px(x_max * k / 10, 1), cv::Scalar(225, 225, 225), 1);
    cv::line(img, px(0, k / 10.0), px(x_max, k / 10.0), cv::Scalar(225, 225, 225), 1);
    if (k % 2 == 0) {
      cv::putText(img, Fmt(x_max * k / 10, 0), px(x_max * k / 10, 0) + cv::Point(-10, 20), font, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
      cv::putText(img, Fmt(k / 10.0, 1), px(0, k / 10.0) + cv::Point(-38, 5), font, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    }
  }
  cv::rectangle(img, px(0, 1), px(x_max, 0), cv::Scalar(0, 0, 0), 1);
  cv::line(img, px(20, 0), px(20, 1), cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
  cv::putText(img, "2 cm", px(20, 1) + cv::Point(4, 16), font, 0.45, cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
  cv::putText(img, "p1 error, mm", cv::Point(left + pw / 2 - 50, height - 12), font, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "fraction of targets", cv::Point(6, top - 14), font, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  const double n = static_cast<double>(matches.size());
  cv::putText(img, std::to_string(e.size()) + " of " + std::to_string(matches.size()) + " targets measured", cv::Point(left + 190, top - 14),
              font, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::Point prev = px(0, 0);
  for (std::size_t i = 0; i < e.size(); ++i) {
    const cv::Point a = px(e[i], static_cast<double>(i + 1) / n);
    cv::line(img, prev, cv::Point(a.x, prev.y), cv::Scalar(178, 114, 0), 2, cv::LINE_AA);
    cv::line(img, cv::Point(a.x, prev.y), a, cv::Scalar(178, 114, 0), 2, cv::LINE_AA);
    prev = a;
  }
  if (!e.empty()) cv::line(img, prev, cv::Point(px(x_max, 0).x, prev.y), cv::Scalar(178, 114, 0), 2, cv::LINE_AA);
  if (matches.empty()) cv::putText(img, "no targets", px(x_max * 0.35, 0.5), font, 0.8, cv::Scalar(0, 0, 200), 2, cv::LINE_AA);
  return img;
}

}  // namespace ajar
