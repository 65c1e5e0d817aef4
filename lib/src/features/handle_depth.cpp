#include "ajar/features/handle_depth.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace ajar::features {

void HandleDepthOptions::Validate() const {
  if (!(box_margin_px >= 0)) throw std::invalid_argument("HandleDepthOptions.box_margin_px must be >= 0");
  if (!(region_grow_fraction >= 0)) throw std::invalid_argument("HandleDepthOptions.region_grow_fraction must be >= 0");
  if (!(min_standoff_m > 0)) throw std::invalid_argument("HandleDepthOptions.min_standoff_m must be > 0");
  if (!(noise_sigmas >= 0)) throw std::invalid_argument("HandleDepthOptions.noise_sigmas must be >= 0");
  if (!(depth_noise_per_m >= 0)) throw std::invalid_argument("HandleDepthOptions.depth_noise_per_m must be >= 0");
  if (!(thickness_run_quantile > 0 && thickness_run_quantile <= 1))
    throw std::invalid_argument("HandleDepthOptions.thickness_run_quantile must be in (0, 1]");
  if (!(max_standoff_m > min_standoff_m))
    throw std::invalid_argument("HandleDepthOptions.max_standoff_m must be > min_standoff_m");
  if (min_points < 3) throw std::invalid_argument("HandleDepthOptions.min_points must be >= 3");
  if (!(bar_max_length_m > 0 && std::isfinite(bar_max_length_m))) throw std::invalid_argument("HandleDepthOptions.bar_max_length_m must be > 0");
  if (!(body_window_sigmas > 0)) throw std::invalid_argument("HandleDepthOptions.body_window_sigmas must be > 0");
  if (!(min_body_window_m > 0)) throw std::invalid_argument("HandleDepthOptions.min_body_window_m must be > 0");
  if (!(round_profile >= 0 && round_profile <= 1)) throw std::invalid_argument("HandleDepthOptions.round_profile must be in [0, 1]");
  if (!(knob_profile >= 0 && knob_profile <= 1)) throw std::invalid_argument("HandleDepthOptions.knob_profile must be in [0, 1]");
  if (!(profile_sigma >= 0)) throw std::invalid_argument("HandleDepthOptions.profile_sigma must be >= 0");
  if (!(push_point_from_tip_m >= 0)) throw std::invalid_argument("HandleDepthOptions.push_point_from_tip_m must be >= 0");
  if (!(extent_below_sigmas >= 0)) throw std::invalid_argument("HandleDepthOptions.extent_below_sigmas must be >= 0");
  if (!(elongated_ratio >= 1)) throw std::invalid_argument("HandleDepthOptions.elongated_ratio must be >= 1");
}

namespace {

struct HandlePx {
  int u, v;
  double h;  // standoff from the door plane, toward the camera
  double z;
  double a3, b3;  // the measured 3D point in the handle frame's x, y
};

// The q-quantile of v (0 ≤ q ≤ 1), by partial sort.
double Quantile(std::vector<double> v, double q) {
  const auto k = v.begin() + static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), k, v.end());
  return *k;
}

double Median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// The grown box (the pixels counted) and, around it, the window the handle's connected region
/// may reach; pixels inclusive.
struct DepthWindow {
  int u0 = 0, u1 = -1, v0 = 0, v1 = -1;      ///< box grown by box_margin_px
  int wu0 = 0, wu1 = -1, wv0 = 0, wv1 = -1;  ///< + region_grow_fraction × the box's longer side
  double grow = 0;                            ///< that growth, pixels
  bool Inner(int u, int v) const { return u >= u0 && u <= u1 && v >= v0 && v <= v1; }
};

DepthWindow MakeWindow(const cv::Mat& depth, const Box2d& box, const HandleDepthOptions& o) {
  DepthWindow w;
  w.u0 = std::max(0, static_cast<int>(std::ceil(box.x - o.box_margin_px)));
  w.u1 = std::min(depth.cols - 1, static_cast<int>(std::floor(box.x + box.w + o.box_margin_px)));
  w.v0 = std::max(0, static_cast<int>(std::ceil(box.y - o.box_margin_px)));
  w.v1 = std::min(depth.rows - 1, static_cast<int>(std::floor(box.y + box.h + o.box_margin_px)));
  w.grow = o.region_grow_fraction * std::max(box.w, box.h);
  w.wu0 = std::max(0, static_cast<int>(std::ceil(box.x - o.box_margin_px - w.grow)));
  w.wu1 = std::min(depth.cols - 1, static_cast<int>(std::floor(box.x + box.w + o.box_margin_px + w.grow)));
  w.wv0 = std::max(0, static_cast<int>(std::ceil(box.y - o.box_margin_px - w.grow)));
  w.wv1 = std::min(depth.rows - 1, static_cast<int>(std::floor(box.y + box.h + o.box_margin_px + w.grow)));
  return w;
}

/// The handle frame on the door plane: normal n, in-plane axes ex (horizontal) and ey, offset d.
struct PlaneFrame {
  const PinholeCamera& cam;
  Eigen::Vector3d n, ex, ey;
  double d;
  /// The footprint of the ray through (u, v) on the plane `hc` in front of the door, in (x, y) of
  /// the handle frame; false when the ray runs parallel to it or meets it behind the camera.
  bool Footprint(double u, double v, double hc, Eigen::Vector2d& ab) const {
    const Eigen::Vector3d r = cam.UnprojectToRay(Eigen::Vector2d(u, v));
    const double den = n.dot(r);
    if (std::abs(den) < 1e-9) return false;
    const double t = -(d - hc) / den;
    if (!(t > 0)) return false;
    const Eigen::Vector3d P = t * r;
    ab = {ex.dot(P), ey.dot(P)};
    return true;
  }
};

/// Step 1: every valid depth pixel of the window as the door plane sees it — standing out (the
/// handle's candidates, `px`), far in front (an occluder), behind, or on the plane (`rest`: door
/// and rosette, inside the grown box); the counts go to `m`.
struct ClassifiedPixels {
  std::vector<HandlePx> px, rest;
  double tau_max = 0;  ///< the largest standout threshold inside the grown box, metres
};

ClassifiedPixels ClassifyPixels(const cv::Mat& depth, const PlaneFrame& f, const DepthWindow& w, const HandleDepthOptions& o,
                                HandleDepthMeasurement& m) {
  ClassifiedPixels c;
  c.tau_max = o.min_standoff_m;
  for (int v = w.wv0; v <= w.wv1; ++v) {
    const float* row = depth.ptr<float>(v);
    for (int u = w.wu0; u <= w.wu1; ++u) {
      const bool inner = w.Inner(u, v);
      const float zf = row[u];
      if (!std::isfinite(zf) || zf <= 0.f) continue;
      const double z = zf;
      const Eigen::Vector3d r = f.cam.UnprojectToRay(Eigen::Vector2d(u, v));
      const double h = f.n.dot(r * (z / r.z())) + f.d;
      const double sig = o.depth_noise_per_m * z * z;
      const double tau = std::max(o.min_standoff_m, o.noise_sigmas * sig);
      if (inner) c.tau_max = std::max(c.tau_max, tau), ++m.box_px;
      if (h >= o.max_standoff_m) {
        if (inner) ++m.front_px;
      } else if (h > tau) {
        const Eigen::Vector3d X = r * (z / r.z());
        c.px.push_back({u, v, h, z, f.ex.dot(X), f.ey.dot(X)});
      } else if (inner && h < -std::max(0.005, o.noise_sigmas * sig)) {
        ++m.behind_px;
      } else if (inner) {
        if (std::abs(h) <= std::max(0.005, o.noise_sigmas * sig)) ++m.on_plane_px;
        const Eigen::Vector3d X = r * (z / r.z());
        c.rest.push_back({u, v, h, z, f.ex.dot(X), f.ey.dot(X)});
      }
    }
  }
  return c;
}

/// Step 2: the connected regions (8-neighbours, after closing 1-px gaps such as specular
/// dropouts) of standing-out pixels that reach into the grown box: a detector box that cuts the
/// handle still gets all of it, a neighbouring handle outside the box is left out.
void KeepConnectedToBox(std::vector<HandlePx>& px, const DepthWindow& w) {
  std::vector<HandlePx> kept;
  if (w.grow > 0 && !px.empty()) {
    cv::Mat mask = cv::Mat::zeros(w.wv1 - w.wv0 + 1, w.wu1 - w.wu0 + 1, CV_8U);
    for (const auto& p : px) mask.at<unsigned char>(p.v - w.wv0, p.u - w.wu0) = 255;
    cv::Mat closed, labels;
    cv::morphologyEx(mask, closed, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    cv::connectedComponents(closed, labels, 8, CV_32S);
    std::vector<char> keep(static_cast<std::size_t>(labels.rows) * labels.cols + 1, 0);
    for (const auto& p : px)
      if (w.Inner(p.u, p.v)) keep[static_cast<std::size_t>(labels.at<int>(p.v - w.wv0, p.u - w.wu0))] = 1;
    for (const auto& p : px)
      if (keep[static_cast<std::size_t>(labels.at<int>(p.v - w.wv0, p.u - w.wu0))]) kept.push_back(p);
  } else {
    for (const auto& p : px)
      if (w.Inner(p.u, p.v)) kept.push_back(p);
  }
  px.swap(kept);
}

/// The footprints of a pixel set on the plane `hc`: their corners' extent, their centres, and
/// their pixel extent.
struct Extent {
  double a0 = 1e9, a1 = -1e9, b0 = 1e9, b1 = -1e9;
  int u0 = 1 << 30, u1 = -(1 << 30), v0 = 1 << 30, v1 = -(1 << 30);
  std::vector<double> a, b;  // centres
};

Extent ExtentOf(const PlaneFrame& f, const std::vector<const HandlePx*>& set, double hc) {
  Extent e;
  Eigen::Vector2d ab;
  for (const HandlePx* p : set) {
    for (int k = 0; k < 4; ++k)
      if (f.Footprint(p->u + ((k & 1) ? 0.5 : -0.5), p->v + ((k & 2) ? 0.5 : -0.5), hc, ab)) {
        e.a0 = std::min(e.a0, ab.x()), e.a1 = std::max(e.a1, ab.x());
        e.b0 = std::min(e.b0, ab.y()), e.b1 = std::max(e.b1, ab.y());
      }
    if (f.Footprint(p->u, p->v, hc, ab)) e.a.push_back(ab.x()), e.b.push_back(ab.y());
    e.u0 = std::min(e.u0, p->u), e.u1 = std::max(e.u1, p->u), e.v0 = std::min(e.v0, p->v), e.v1 = std::max(e.v1, p->v);
  }
  return e;
}

/// Mean standoff inside a window re-centred three times (the mode of the body's visible front).
double StandoffMode(const std::vector<HandlePx>& px, double start, double win, int& count) {
  double mode = start;
  for (int it = 0; it < 3; ++it) {
    double s = 0;
    count = 0;
    for (const auto& p : px)
      if (std::abs(p.h - mode) < win) s += p.h, ++count;
    if (count == 0) break;
    mode = s / count;
  }
  return mode;
}

/// Runs of handle pixels across the long side (one per column of a horizontal handle, per row of
/// a vertical one), in pixels.
std::vector<double> CrossRuns(const std::vector<HandlePx>& px, bool vertical) {
  std::map<int, std::pair<int, int>> runs;
  for (const auto& p : px) {
    const int key = vertical ? p.v : p.u, val = vertical ? p.u : p.v;
    auto [it, fresh] = runs.try_emplace(key, val, val);
    if (!fresh) it->second.first = std::min(it->second.first, val), it->second.second = std::max(it->second.second, val);
  }
  std::vector<double> out;
  for (const auto& [k, r] : runs) out.push_back(r.second - r.first + 1.0);
  return out;
}

/// Step 5: the turn side of a horizontal elongated handle from the rosette — at the axis end the
/// box holds the rosette above and below the arm, standing a few mm out of the door; at the free
/// end only the door is there. Sets rosette_contrast, rosette_step_m, side_from_depth, no_rosette.
void RosetteSide(const std::vector<HandlePx>& rest, const Extent& e, double r, double sig_z, const HandleDepthOptions& o,
                 HandleDepthMeasurement& m) {
  const double b_mid = Median(e.b);
  double s0 = 0, s1 = 0;
  int n0 = 0, n1 = 0;
  for (const auto& p : rest) {
    if (std::abs(p.b3 - b_mid) < 1.5 * r) continue;  // the arm's rows
    if (p.a3 > e.a0 - o.rosette_reach_m && p.a3 < e.a0 + o.rosette_reach_m) s0 += p.h, ++n0;
    else if (p.a3 > e.a1 - o.rosette_reach_m && p.a3 < e.a1 + o.rosette_reach_m) s1 += p.h, ++n1;
  }
  if (n0 < 5 || n1 < 5) return;
  const double diff = s0 / n0 - s1 / n1;
  const double sd = sig_z * std::sqrt(1.0 / n0 + 1.0 / n1);
  m.rosette_contrast = diff / std::max(1e-9, sd);
  m.rosette_step_m = diff;
  if (std::abs(*m.rosette_contrast) >= o.rosette_min_contrast && std::abs(diff) >= o.rosette_min_step_m)
    m.side_from_depth = diff > 0 ? TurnSide::kAxisLeft : TurnSide::kAxisRight;
  // Close up the test has the power to see a rosette: none seen means a bar pull.
  else if (std::abs(diff) < o.rosette_min_step_m && (o.rosette_min_contrast + 2.0) * sd <= o.rosette_min_step_m)
    m.no_rosette = true;
}

/// Step 6: p1 (and a lever's p2) in the handle frame by kind, with the model σ along x / y; false
/// (reason set) for a handle the image border cuts where its point is.
struct InPlanePoint {
  double a1 = 0, b1 = 0;       ///< p1 in handle-frame x, y
  std::optional<double> a2;    ///< a lever's p2 along x
  double sigma_a_model = 0, sigma_b_model = 0;
};

bool PlacePoints(const Extent& e, const cv::Mat& depth, const PlaneFrame& f, const Eigen::Vector3d& ray, double r, TurnSide side,
                 const HandleDepthOptions& o, InPlanePoint& q, HandleDepthMeasurement& m) {
  const bool cut_u0 = e.u0 <= 0, cut_u1 = e.u1 >= depth.cols - 1, cut_v0 = e.v0 <= 0, cut_v1 = e.v1 >= depth.rows - 1;
  q.a1 = 0.5 * (e.a0 + e.a1), q.b1 = 0.5 * (e.b0 + e.b1);
  const std::string cut_reason = "handle truncated by the image border (";
  switch (m.kind) {
    case HandleKind::kKnob:
      if (cut_u0 || cut_u1 || cut_v0 || cut_v1) {
        m.truncated = true;
        m.reason = cut_reason + "knob centre not determined)";
        return false;
      }
      break;
    case HandleKind::kBar:
      if (m.vertical ? (cut_v0 || cut_v1) : (cut_u0 || cut_u1)) {
        if (!o.measure_cut_bars) {
          m.truncated = true;
          m.reason = cut_reason + "an end of the bar is outside the image, so its midpoint is unknown)";
          return false;
        }
        // The visible part's midpoint; the hidden length enters the σ along the bar (see
        // HandleDepthOptions::measure_cut_bars).
        m.cut_by_border = true;
        const double visible = m.vertical ? e.b1 - e.b0 : e.a1 - e.a0;
        (m.vertical ? q.sigma_b_model : q.sigma_a_model) = CutBarMidpointSigma(o.bar_max_length_m, visible);
      }
      if (m.vertical) q.a1 = Median(e.a);
      else q.b1 = Median(e.b);
      break;
    case HandleKind::kLever: {
      const double dir = side == TurnSide::kAxisLeft ? 1.0 : -1.0;  // from the axis toward the free end (handle x)
      if (dir > 0 ? cut_u0 : cut_u1) {
        m.truncated = true;
        m.reason = cut_reason + "the lever's axis end is outside the image)";
        return false;
      }
      // The arm's end seen obliquely: the extreme ray grazes an end corner r in front of or behind
      // the centre line, so the end's footprint on the centre plane lies r |tan φ| beyond the end
      // (φ the horizontal angle between the ray and the door normal).
      const double slant = r * std::abs(ray.dot(f.ex)) / std::max(1e-3, -ray.dot(f.n));
      const double latch = (dir > 0 ? e.a0 : e.a1) + dir * slant, tip = (dir > 0 ? e.a1 : e.a0) - dir * slant;
      q.a1 = latch + dir * r;
      if (!(dir > 0 ? cut_u1 : cut_u0)) q.a2 = tip - dir * o.push_point_from_tip_m;
      q.b1 = Median(e.b);
      q.sigma_a_model = o.profile_sigma * r;
      break;
    }
  }
  return true;
}

}  // namespace

HandleDepthMeasurement MeasureHandleInDepth(const cv::Mat& depth, const PinholeCamera& cam, const Box2d& box,
                                            const DoorPlane& plane, const Eigen::Vector3d& gravity_in_camera,
                                            const std::optional<HandleKind>& kind, TurnSide side,
                                            const std::string& front_class, const HandleDepthOptions& o) {
  o.Validate();
  if (depth.empty() || depth.type() != CV_32FC1)
    throw std::invalid_argument("MeasureHandleInDepth: depth must be a non-empty CV_32FC1 image in metres");
  HandleDepthMeasurement m;
  const auto R = HandleFrameRotation(plane.normal_in_cam, gravity_in_camera);
  if (!R) {
    m.reason = "the door plane is horizontal (no handle frame)";
    return m;
  }
  const PlaneFrame f{cam, plane.normal_in_cam, R->col(0), R->col(1), plane.d_m};
  const Eigen::Vector3d& n = f.n;
  const double d = f.d;
  const DepthWindow w = MakeWindow(depth, box, o);
  ClassifiedPixels c = ClassifyPixels(depth, f, w, o, m);
  std::vector<HandlePx>& px = c.px;
  KeepConnectedToBox(px, w);
  m.handle_px = static_cast<int>(px.size());
  m.handle_px_in_box = 0;
  for (const auto& p : px) m.handle_px_in_box += w.Inner(p.u, p.v);
  if (m.handle_px < o.min_points) {
    m.reason = std::to_string(m.handle_px) + " pixels of the box stand out of the door plane by more than " +
               std::to_string(static_cast<int>(std::lround(c.tau_max * 1000))) + " mm (need " +
               std::to_string(o.min_points) + "; handle too far, specular or not in depth)";
    if (m.front_px > 0)
      m.reason += "; " + std::to_string(m.front_px) + " pixels lie more than " +
                  std::to_string(static_cast<int>(std::lround(o.max_standoff_m * 1000))) +
                  " mm in front of the door plane (an occluder, or the plane is not the handle's door)";
    return m;
  }
  // Step 3: the standoff of the body's visible front, and the long side (handle frame x or y)
  // from the footprints of all handle pixels on that front.
  std::vector<double> zs, hs;
  for (const auto& p : px) zs.push_back(p.z), hs.push_back(p.h);
  const double z_med = Median(zs);
  const double sig_z = o.depth_noise_per_m * z_med * z_med;
  const double noise_win = std::max(o.min_body_window_m, o.body_window_sigmas * sig_z);
  int count = 0;
  double mode = StandoffMode(px, Median(hs), noise_win, count);
  std::vector<const HandlePx*> all;
  for (const auto& p : px) all.push_back(&p);
  Extent e = ExtentOf(f, all, mode);
  if (e.a.size() < 3) {
    m.reason = "the handle pixels do not meet the plane in front of the door";
    return m;
  }
  m.vertical = (e.b1 - e.b0) > (e.a1 - e.a0);
  // Step 4: thickness and kind. The runs across the long side at the handle's depth: the kind
  // test uses their median, r (the profile correction) the lower quantile
  // HandleDepthOptions::thickness_run_quantile. The kind (when not given) from the measured 3D
  // points (not the footprints, which stretch for a round knob seen obliquely): elongated → lever
  // (horizontal, on a door) or bar.
  const std::vector<double> runs_px = CrossRuns(px, m.vertical);
  const double run_median = Median(runs_px);
  const double run_q = o.thickness_run_quantile == 0.5 ? run_median : Quantile(runs_px, o.thickness_run_quantile);
  const double px_m = z_med / cam.fx;
  const double ext_u = e.u1 - e.u0 + 1.0, ext_v = e.v1 - e.v0 + 1.0;
  {
    std::vector<double> along;
    for (const auto& p : px)
      if (std::abs(p.h - mode) < noise_win) along.push_back(m.vertical ? p.b3 : p.a3);
    if (along.size() < 3)
      for (const auto& p : px) along.push_back(m.vertical ? p.b3 : p.a3);
    m.length_m = Quantile(along, 0.9) - Quantile(along, 0.1);
  }
  const double run_thickness_m = px_m * run_median;
  if (kind) {
    m.kind = *kind;
  } else if (m.length_m > o.elongated_ratio * run_thickness_m) {
    m.kind = (!m.vertical && front_class == "door") ? HandleKind::kLever : HandleKind::kBar;
  } else {
    m.kind = HandleKind::kKnob;
  }
  const double r_px = m.kind == HandleKind::kKnob ? 0.5 * std::min(ext_u, ext_v) : 0.5 * run_q;
  const double r = r_px * px_m;
  m.thickness_m = 2 * r;
  // The body: handle pixels within noise + r of the mode (the visible half of a round body
  // spans r in depth).
  const double win = noise_win + r;
  mode = StandoffMode(px, mode, win, count);
  std::vector<const HandlePx*> body;
  Eigen::Vector2d uv_sum = Eigen::Vector2d::Zero();
  for (const auto& p : px)
    if (std::abs(p.h - mode) < win) body.push_back(&p), uv_sum += Eigen::Vector2d(p.u, p.v);
  m.body_px = static_cast<int>(body.size());
  if (m.body_px < o.min_points) {
    m.reason = "the handle body has " + std::to_string(m.body_px) + " pixels (need " + std::to_string(o.min_points) + ")";
    return m;
  }
  m.front_standoff_m = mode;
  // The visible front lies `profile` r in front of the centre line along the viewing direction
  // (across the long side for a bar or lever, along the ray for a knob).
  const Eigen::Vector3d ray = cam.UnprojectToRay(uv_sum / m.body_px).normalized();
  Eigen::Vector3d wdir = ray;
  if (m.kind != HandleKind::kKnob) {
    const Eigen::Vector3d axis = m.vertical ? f.ey : f.ex;
    wdir = ray - ray.dot(axis) * axis;
    if (wdir.norm() > 1e-6) wdir.normalize();
    else wdir = ray;
  }
  const double cos_w = std::max(0.0, -n.dot(wdir));
  const double profile = m.kind == HandleKind::kKnob ? o.knob_profile : o.round_profile;
  const double hc = std::max(0.0, mode - profile * r * cos_w);
  m.standoff_m = hc;
  m.standoff_sigma_m = std::sqrt(sig_z * sig_z / m.body_px + std::pow(o.profile_sigma * r, 2));
  // Extents from the body pixels at or above the centre line (within the noise): pixels well
  // below it (a lever's neck seen obliquely) would land beyond the ends on the centre plane.
  std::vector<const HandlePx*> upper;
  const double low = hc - std::max(0.5 * o.min_body_window_m, o.extent_below_sigmas * sig_z);
  for (const HandlePx* p : body)
    if (p->h >= low) upper.push_back(p);
  e = ExtentOf(f, upper.size() >= 3 ? upper : body, hc);
  if (e.a.size() < 3) {
    m.reason = "the handle pixels do not meet the plane through its centre line";
    return m;
  }
  if (!m.vertical && m.kind != HandleKind::kKnob) RosetteSide(c.rest, e, r, sig_z, o, m);
  // A rosette at one end makes it a lever whatever the front (a bar pull stands on two feet).
  if (!kind && m.side_from_depth && !m.vertical && m.kind == HandleKind::kBar) m.kind = HandleKind::kLever;
  if (!kind && m.no_rosette && o.bar_without_rosette && m.kind == HandleKind::kLever) m.kind = HandleKind::kBar;
  if (m.kind == HandleKind::kLever && o.turn_side_from_depth && m.side_from_depth) side = *m.side_from_depth;
  InPlanePoint q;
  if (!PlacePoints(e, depth, f, ray, r, side, o, q, m)) return m;
  const Eigen::Vector3d origin = -(d - hc) * n;
  m.p1_in_cam = origin + q.a1 * f.ex + q.b1 * f.ey;
  const auto p1i = cam.Project(m.p1_in_cam);
  if (!p1i) {
    m.reason = "the measured p1 lies behind the camera";
    return m;
  }
  m.p1_img = *p1i;
  if (q.a2) {
    m.p2_in_cam = origin + *q.a2 * f.ex + q.b1 * f.ey;
    m.p2_img = cam.Project(*m.p2_in_cam);
  }
  // In-plane uncertainty: half a pixel footprint at each extent (quantisation) plus the lever's
  // axis model, mapped to pixels by the local projection Jacobian.
  const double sa = std::hypot(0.5 * px_m, q.sigma_a_model), sb = std::hypot(0.5 * px_m, q.sigma_b_model);
  Eigen::Matrix2d J;
  const auto pa = cam.Project(m.p1_in_cam + 1e-3 * f.ex), pb = cam.Project(m.p1_in_cam + 1e-3 * f.ey);
  if (!pa || !pb) {
    m.reason = "degenerate projection at p1";
    return m;
  }
  J.col(0) = (*pa - m.p1_img) / 1e-3;
  J.col(1) = (*pb - m.p1_img) / 1e-3;
  m.p1_cov_px2 = J * Eigen::Vector2d(sa * sa, sb * sb).asDiagonal() * J.transpose();
  m.ok = true;
  return m;
}

}  // namespace ajar::features
