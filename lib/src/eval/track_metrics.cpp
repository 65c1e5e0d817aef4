// Tracker and door-axis errors against synthetic truth (ajar/eval/track_metrics.hpp).
#include "ajar/eval/track_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "ajar/stereo/geometry.hpp"
#include "report_util.hpp"

namespace ajar {

namespace {

const auto& Stem = detail::ImageStem;

const ObjectResult* TruthTarget(const FrameResult& t) {
  if (!t.objects) return nullptr;
  const ObjectResult* first = nullptr;
  for (const ObjectResult& o : *t.objects) {
    if (o.class_name != "handle") continue;
    if (!first) first = &o;
    if (detail::TruthFlag(o, "target")) return &o;
  }
  return first;
}

const ObjectResult* Tracked(const FrameResult& r) {
  if (!r.objects) return nullptr;
  for (const ObjectResult& o : *r.objects)
    if (o.class_name == "handle" && o.source.value_or("stereo") == "stereo") return &o;
  return nullptr;
}

}  // namespace

std::vector<TrackMatch> MatchTrack(const std::vector<FrameResult>& truth, const std::vector<FrameResult>& results,
                                   const TrackEvalOptions& options, int* unmatched) {
  if (!(options.visible_min >= 0 && options.visible_min <= 1) || !(options.far_error_m > 0))
    throw std::invalid_argument("TrackEvalOptions: visible_min must be in [0, 1] and far_error_m > 0");
  std::map<int, const FrameResult*> by_frame;
  std::map<std::string, const FrameResult*> by_stem;
  for (const FrameResult& t : truth) {
    if (t.frame) by_frame[*t.frame] = &t;
    by_stem[Stem(t.image)] = &t;
  }
  std::vector<TrackMatch> out;
  int missing = 0;
  for (std::size_t k = 0; k < results.size(); ++k) {
    const FrameResult& r = results[k];
    // A video's or bag's lines carry their frame index; a folder's lines are paired by file stem.
    const FrameResult* t = nullptr;
    if (r.frame) {
      auto it = by_frame.find(*r.frame);
      if (it != by_frame.end()) t = it->second;
    }
    if (!t) {
      auto it = by_stem.find(Stem(r.image));
      if (it != by_stem.end()) t = it->second;
    }
    if (!t) {
      ++missing;
      continue;
    }
    TrackMatch m;
    m.image = t->image;
    m.frame = t->frame.value_or(static_cast<int>(k));
    const ObjectResult* th = TruthTarget(*t);
    m.has_truth_handle = th != nullptr;
    m.visible = th ? th->visible.value_or(1.0) : 0.0;
    const ObjectResult* o = r.error ? nullptr : Tracked(r);
    if (o) m.status = o->status.value_or("measured");
    if (o && th && m.status == "measured") {
      if (o->mp && th->mp) m.mp_mm = 1000 * (*o->mp - *th->mp).norm();
      if (o->ip_img && th->ip_img) m.ip_img_px = (*o->ip_img - *th->ip_img).norm();
    }
    if (!r.error && r.door && r.door->hinge_point && r.door->hinge_direction && t->door && t->door->hinge_point &&
        t->door->hinge_direction) {
      const stereo::Line3d truth_line{*t->door->hinge_point, t->door->hinge_direction->normalized()};
      const stereo::Line3d line{*r.door->hinge_point, r.door->hinge_direction->normalized()};
      m.hinge_deg = stereo::LineAngle(truth_line.direction, line.direction) * 180.0 / M_PI;
      m.hinge_mm = 1000 * stereo::LineDistanceAt(truth_line, line, truth_line.point);
    }
    out.push_back(std::move(m));
  }
  if (unmatched) *unmatched = missing;
  return out;
}

TrackEvaluation SummariseTrack(const std::vector<TrackMatch>& matches, const TrackEvalOptions& options) {
  TrackEvaluation ev;
  ev.frames = static_cast<int>(matches.size());
  std::vector<double> mp, ip, hd, hm;
  int run = 0;
  for (const TrackMatch& m : matches) {
    ev.measured += m.status == "measured";
    ev.predicted += m.status == "predicted";
    ev.lost += m.status == "lost" || m.status.empty();
    const bool visible = m.has_truth_handle && m.visible > options.visible_min;
    if (visible) {
      ++ev.visible;
      ev.visible_measured += m.status == "measured";
      run = m.status == "measured" ? 0 : run + 1;
      ev.longest_unmeasured_visible_run = std::max(ev.longest_unmeasured_visible_run, run);
    } else {
      run = 0;
    }
    if (m.mp_mm) {
      mp.push_back(*m.mp_mm);
      ev.mp_gross += *m.mp_mm > 1000 * options.far_error_m;
    }
    if (m.ip_img_px) ip.push_back(*m.ip_img_px);
    if (m.hinge_deg) hd.push_back(*m.hinge_deg);
    if (m.hinge_mm) hm.push_back(*m.hinge_mm);
  }
  if (ev.visible > 0) ev.visible_measured_fraction = static_cast<double>(ev.visible_measured) / ev.visible;
  if (!mp.empty()) ev.mp_gross_fraction = static_cast<double>(ev.mp_gross) / static_cast<double>(mp.size());
  ev.mp_mm = Stats(mp);
  ev.ip_img_px = Stats(ip);
  ev.hinge_deg = Stats(hd);
  ev.hinge_mm = Stats(hm);
  return ev;
}

nlohmann::ordered_json TrackEvaluationJson(const TrackEvaluation& ev, const std::vector<TrackMatch>& matches) {
  nlohmann::ordered_json j;
  j["frames"] = ev.frames;
  j["visible"] = ev.visible;
  j["visible_measured"] = ev.visible_measured;
  j["visible_measured_fraction"] = detail::JsonNumber(ev.visible_measured_fraction);
  j["measured"] = ev.measured;
  j["predicted"] = ev.predicted;
  j["lost"] = ev.lost;
  j["longest_unmeasured_visible_run"] = ev.longest_unmeasured_visible_run;
  j["mp_mm"] = detail::StatsJson(ev.mp_mm);
  j["mp_gross"] = ev.mp_gross;
  j["mp_gross_fraction"] = detail::JsonNumber(ev.mp_gross_fraction);
  j["ip_img_px"] = detail::StatsJson(ev.ip_img_px);
  j["hinge_direction_deg"] = detail::StatsJson(ev.hinge_deg);
  j["hinge_position_mm"] = detail::StatsJson(ev.hinge_mm);
  nlohmann::ordered_json fr = nlohmann::ordered_json::array();
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::ordered_json(*v) : nlohmann::ordered_json(nullptr); };
  for (const TrackMatch& m : matches)
    fr.push_back({{"image", m.image}, {"frame", m.frame}, {"visible", m.visible}, {"status", m.status},
                  {"mp_mm", opt(m.mp_mm)}, {"ip_img_px", opt(m.ip_img_px)}, {"hinge_deg", opt(m.hinge_deg)},
                  {"hinge_mm", opt(m.hinge_mm)}});
  j["per_frame"] = fr;
  return j;
}

std::string TrackEvaluationMarkdown(const TrackEvaluation& ev, const TrackEvalOptions& options) {
  using detail::Fixed;
  std::ostringstream md;
  md << "| frames | visible (> " << Fixed(options.visible_min, 2) << ") | measured on those | measured / predicted / lost | "
     << "M_p error mm (median / p90 / worst) | > " << Fixed(1000 * options.far_error_m, 0) << " mm | I_p px (median / p90) | "
     << "hinge direction ° (median / p90) | hinge position mm (median / p90) |\n|---|---|---|---|---|---|---|---|---|\n";
  md << "| " << ev.frames << " | " << ev.visible << " | " << ev.visible_measured << " (" << Fixed(100 * ev.visible_measured_fraction, 0)
     << " %) | " << ev.measured << " / " << ev.predicted << " / " << ev.lost << " | " << Fixed(ev.mp_mm.median, 1) << " / "
     << Fixed(ev.mp_mm.p90, 1) << " / " << Fixed(ev.mp_mm.worst, 1) << " | " << ev.mp_gross << " (" << Fixed(100 * ev.mp_gross_fraction, 1)
     << " %) | " << Fixed(ev.ip_img_px.median, 1) << " / " << Fixed(ev.ip_img_px.p90, 1) << " | " << Fixed(ev.hinge_deg.median, 2)
     << " / " << Fixed(ev.hinge_deg.p90, 2) << " | " << Fixed(ev.hinge_mm.median, 1) << " / " << Fixed(ev.hinge_mm.p90, 1) << " |\n";
  return md.str();
}

cv::Mat DrawTrackErrors(const std::vector<TrackMatch>& matches, const TrackEvalOptions& options, int width, int height) {
  if (width < 300 || height < 200) throw std::invalid_argument("DrawTrackErrors: the picture must be at least 300 x 200 px");
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 45, bottom = 70, pw = width - left - right, ph = height - top - bottom;
  double y_max = 1000 * options.far_error_m * 1.5;
  for (const auto& m : matches)
    if (m.mp_mm) y_max = std::max(y_max, std::min(*m.mp_mm * 1.1, 500.0));
  const int n = std::max<int>(1, static_cast<int>(matches.size()) - 1);
  auto px = [&](double k, double mm) {
    return cv::Point(left + static_cast<int>(std::lround(k / n * pw)), top + static_cast<int>(std::lround((1.0 - std::min(mm, y_max) / y_max) * ph)));
  };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  // Grey bands: the handle not visible (truth visible fraction <= visible_min).
  for (std::size_t k = 0; k < matches.size(); ++k)
    if (!(matches[k].has_truth_handle && matches[k].visible > options.visible_min))
      cv::rectangle(img, px(std::max(0.0, k - 0.5), y_max), px(std::min<double>(n, k + 0.5), 0), cv::Scalar(232, 232, 232), cv::FILLED);
  for (int g = 0; g <= 5; ++g) {
    const double mm = y_max * g / 5;
    cv::line(img, px(0, mm), px(n, mm), cv::Scalar(215, 215, 215), 1);
    cv::putText(img, detail::Fixed(mm, 0), px(0, mm) + cv::Point(-45, 5), font, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  }
  for (int g = 0; g <= 4; ++g)
    cv::putText(img, std::to_string(matches.empty() ? 0 : matches[static_cast<std::size_t>(g * n / 4)].frame),
                px(g * n / 4.0, 0) + cv::Point(-8, 18), font, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  cv::rectangle(img, px(0, y_max), px(n, 0), cv::Scalar(0, 0, 0), 1);
  const double gross = 1000 * options.far_error_m;
  cv::line(img, px(0, gross), px(n, gross), cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
  cv::putText(img, detail::Fixed(gross, 0) + " mm", px(n, gross) + cv::Point(-70, -6), font, 0.45, cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
  // Measured frames: the M_p error, a line between neighbouring measured frames; status ticks below.
  std::optional<cv::Point> prev;
  for (std::size_t k = 0; k < matches.size(); ++k) {
    const TrackMatch& m = matches[k];
    const cv::Point tick = px(static_cast<double>(k), 0) + cv::Point(0, 30);
    const cv::Scalar c = m.status == "measured" ? cv::Scalar(190, 90, 0) : m.status == "predicted" ? cv::Scalar(0, 150, 230) : cv::Scalar(60, 60, 200);
    cv::line(img, tick, tick + cv::Point(0, 8), c, 2);
    if (!m.mp_mm) {
      prev.reset();
      continue;
    }
    const cv::Point p = px(static_cast<double>(k), *m.mp_mm);
    if (prev) cv::line(img, *prev, p, cv::Scalar(190, 90, 0), 2, cv::LINE_AA);
    cv::circle(img, p, 3, cv::Scalar(190, 90, 0), cv::FILLED, cv::LINE_AA);
    prev = p;
  }
  cv::putText(img, "M_p error, mm (measured frames)", cv::Point(8, top - 18), font, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "frame", cv::Point(left + pw / 2 - 20, height - 8), font, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  // Legend, top right inside the frame.
  const cv::Point lg(width - right - 250, top + 6);
  cv::rectangle(img, lg, lg + cv::Point(240, 50), cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(img, lg, lg + cv::Point(240, 50), cv::Scalar(120, 120, 120), 1);
  const std::pair<const char*, cv::Scalar> keys[] = {{"measured", cv::Scalar(190, 90, 0)}, {"predicted", cv::Scalar(0, 150, 230)},
                                                     {"lost", cv::Scalar(60, 60, 200)}};
  for (int i = 0; i < 3; ++i) {
    const cv::Point at = lg + cv::Point(10 + 78 * i, 18);
    cv::line(img, at, at + cv::Point(0, 10), keys[i].second, 2);
    cv::putText(img, keys[i].first, at + cv::Point(6, 10), font, 0.42, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::rectangle(img, lg + cv::Point(10, 34), lg + cv::Point(22, 44), cv::Scalar(232, 232, 232), cv::FILLED);
  cv::putText(img, "handle not visible", lg + cv::Point(28, 44), font, 0.42, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return img;
}

}  // namespace ajar
