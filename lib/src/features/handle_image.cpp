#include "ajar/features/handle_image.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace ajar::features {

void HandleImageOptions::Validate() const {
  if (!(ring_gap_px >= 0)) throw std::invalid_argument("HandleImageOptions.ring_gap_px must be >= 0");
  if (!(ring_width_px >= 1)) throw std::invalid_argument("HandleImageOptions.ring_width_px must be >= 1");
  if (!(bar_max_length_m > 0 && std::isfinite(bar_max_length_m))) throw std::invalid_argument("HandleImageOptions.bar_max_length_m must be > 0");
  if (!(min_colour_distance > 0)) throw std::invalid_argument("HandleImageOptions.min_colour_distance must be > 0");
  if (!(colour_spread_factor >= 0)) throw std::invalid_argument("HandleImageOptions.colour_spread_factor must be >= 0");
  if (!(min_cover >= 0 && min_cover <= 1)) throw std::invalid_argument("HandleImageOptions.min_cover must be in [0, 1]");
  if (min_points < 3) throw std::invalid_argument("HandleImageOptions.min_points must be >= 3");
  if (!(thin_end_ratio > 0 && thin_end_ratio < 1))
    throw std::invalid_argument("HandleImageOptions.thin_end_ratio must be in (0, 1)");
  if (!(end_window > 0 && end_window <= 0.5)) throw std::invalid_argument("HandleImageOptions.end_window must be in (0, 0.5]");
  if (!(elongated_ratio >= 1)) throw std::invalid_argument("HandleImageOptions.elongated_ratio must be >= 1");
  if (!(vertical_ratio >= 1)) throw std::invalid_argument("HandleImageOptions.vertical_ratio must be >= 1");
  if (!(rosette_standoff_m >= 0)) throw std::invalid_argument("HandleImageOptions.rosette_standoff_m must be >= 0");
  if (!(push_point_from_tip_m >= 0)) throw std::invalid_argument("HandleImageOptions.push_point_from_tip_m must be >= 0");
  if (!(pixel_sigma_px > 0)) throw std::invalid_argument("HandleImageOptions.pixel_sigma_px must be > 0");
  if (!(lever_view_sigma >= 0)) throw std::invalid_argument("HandleImageOptions.lever_view_sigma must be >= 0");
  if (!(search_grow_fraction >= 0 && search_grow_fraction <= 1 && search_grow_px >= 0 && std::isfinite(search_grow_px)))
    throw std::invalid_argument("HandleImageOptions.search_grow_fraction must be in [0, 1] and search_grow_px >= 0");
  if (!(lever_arm_radius_m >= 0 && lever_rosette_radius_m >= 0 && lever_axis_end_sigma_m >= 0))
    throw std::invalid_argument("HandleImageOptions lever radii and lever_axis_end_sigma_m must be >= 0");
}

namespace {

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const auto k = v.begin() + static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), k, v.end());
  return *k;
}

// Least-squares line y = c0 + c1 x (c1 = 0 with fewer than 2 distinct x).
std::pair<double, double> FitLine(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  if (x.empty()) return {0.0, 0.0};
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) sx += x[i], sy += y[i], sxx += x[i] * x[i], sxy += x[i] * y[i];
  const double den = n * sxx - sx * sx;
  if (x.size() < 2 || std::abs(den) < 1e-9) return {sy / n, 0.0};
  const double c1 = (n * sxy - sx * sy) / den;
  return {(sy - c1 * sx) / n, c1};
}

/// A pixel of the silhouette.
struct Px {
  int u, v;
};

/// Step 1: the search box (the box grown by search_grow_*) and the colour crop in CIE Lab: it and
/// the ring around it where the door colour is taken.
struct SearchCrop {
  Box2d sbox;
  double reach = 0;      ///< ring_gap_px + ring_width_px
  int cu0 = 0, cu1 = -1, cv0 = 0, cv1 = -1;  ///< crop, image pixels (inclusive)
  cv::Mat lab;           ///< CV_32FC3 Lab of the crop
  const cv::Vec3f& Lab(int u, int v) const { return lab.at<cv::Vec3f>(v - cv0, u - cu0); }
  /// Chessboard distance of (u, v) outside the search box (0 inside).
  double OutDist(int u, int v) const {
    const double dx = std::max({sbox.x - u, u - (sbox.x + sbox.w), 0.0}), dy = std::max({sbox.y - v, v - (sbox.y + sbox.h), 0.0});
    return std::max(dx, dy);
  }
};

bool InsideOf(const Box2d& b, int u, int v) { return u >= b.x && u <= b.x + b.w && v >= b.y && v <= b.y + b.h; }

/// Inside the front's box (1 px margin); true without a front box.
bool InFront(const std::optional<Box2d>& front_box, int u, int v) {
  return !front_box || (u > front_box->x + 1 && u < front_box->x + front_box->w - 1 && v > front_box->y + 1 &&
                        v < front_box->y + front_box->h - 1);
}

std::optional<SearchCrop> CropAround(const cv::Mat& bgr, const Box2d& box, const HandleImageOptions& o) {
  SearchCrop c;
  const double gx = o.search_grow_fraction * box.w + o.search_grow_px, gy = o.search_grow_fraction * box.h + o.search_grow_px;
  c.sbox = Box2d{box.x - gx, box.y - gy, box.w + 2 * gx, box.h + 2 * gy};
  c.reach = o.ring_gap_px + o.ring_width_px;
  c.cu0 = std::max(0, static_cast<int>(std::floor(c.sbox.x - c.reach)));
  c.cu1 = std::min(bgr.cols - 1, static_cast<int>(std::ceil(c.sbox.x + c.sbox.w + c.reach)));
  c.cv0 = std::max(0, static_cast<int>(std::floor(c.sbox.y - c.reach)));
  c.cv1 = std::min(bgr.rows - 1, static_cast<int>(std::ceil(c.sbox.y + c.sbox.h + c.reach)));
  if (c.cu1 < c.cu0 || c.cv1 < c.cv0) return std::nullopt;
  bgr(cv::Rect(c.cu0, c.cv0, c.cu1 - c.cu0 + 1, c.cv1 - c.cv0 + 1)).convertTo(c.lab, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(c.lab, c.lab, cv::COLOR_BGR2Lab);
  return c;
}

/// Step 2: the door colour — per-channel median of the ring (on the front when that leaves enough
/// of it) — and the colour distance τ past which a pixel is not the door.
struct DoorColour {
  cv::Vec3f lab;
  double tau = 0;
};

std::optional<DoorColour> EstimateDoorColour(const SearchCrop& c, const std::optional<Box2d>& front_box,
                                             const HandleImageOptions& o) {
  std::vector<cv::Vec3f> ring, ring_all;
  for (int v = c.cv0; v <= c.cv1; ++v)
    for (int u = c.cu0; u <= c.cu1; ++u) {
      const double dd = c.OutDist(u, v);
      if (dd < o.ring_gap_px || dd > c.reach) continue;
      ring_all.push_back(c.Lab(u, v));
      if (InFront(front_box, u, v)) ring.push_back(c.Lab(u, v));
    }
  if (ring.size() < 10) ring = ring_all;
  if (ring.size() < 10) return std::nullopt;
  DoorColour d;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> ch;
    for (const auto& col : ring) ch.push_back(col[k]);
    d.lab[k] = static_cast<float>(Quantile(ch, 0.5));
  }
  std::vector<double> ring_d;
  for (const auto& col : ring) ring_d.push_back(cv::norm(col - d.lab));
  d.tau = std::max(o.min_colour_distance, o.colour_spread_factor * Quantile(ring_d, 0.9));
  return d;
}

/// Step 3: the silhouette — the pixels in the box far from the door colour; past the box (up to
/// the search box, on the front) only as a run of such pixels continuing outward from one on the
/// box's edge, so it goes on where it crosses the edge and nothing beside the box joins it. Small
/// specks (texture) dropped.
struct Silhouette {
  std::vector<Px> px;
  int iu0 = 0, iu1 = -1, iv0 = 0, iv1 = -1;  ///< the box's pixels (inclusive)
  int u0 = 1 << 30, u1 = -(1 << 30), v0 = 1 << 30, v1 = -(1 << 30);  ///< the silhouette's extent
};

std::optional<Silhouette> Segment(const cv::Mat& bgr, const Box2d& box, const SearchCrop& c, const DoorColour& door,
                                  const std::optional<Box2d>& front_box) {
  Silhouette s;
  auto clip_u = [&](double a, double b) { return std::pair{std::max(0, static_cast<int>(std::ceil(a))), std::min(bgr.cols - 1, static_cast<int>(std::floor(b)))}; };
  auto clip_v = [&](double a, double b) { return std::pair{std::max(0, static_cast<int>(std::ceil(a))), std::min(bgr.rows - 1, static_cast<int>(std::floor(b)))}; };
  std::tie(s.iu0, s.iu1) = clip_u(box.x, box.x + box.w);
  std::tie(s.iv0, s.iv1) = clip_v(box.y, box.y + box.h);
  if (s.iu1 < s.iu0 || s.iv1 < s.iv0) return std::nullopt;
  const int iu0 = s.iu0, iu1 = s.iu1, iv0 = s.iv0, iv1 = s.iv1;
  // Plain ints, not structured bindings: clang 14 (the fuzz build) cannot capture those in lambdas.
  int bu0, bu1, bv0, bv1;
  std::tie(bu0, bu1) = clip_u(c.sbox.x, c.sbox.x + c.sbox.w);
  std::tie(bv0, bv1) = clip_v(c.sbox.y, c.sbox.y + c.sbox.h);
  auto differs = [&](int u, int v) { return cv::norm(c.Lab(u, v) - door.lab) > door.tau; };
  cv::Mat mask = cv::Mat::zeros(bv1 - bv0 + 1, bu1 - bu0 + 1, CV_8U);
  auto at = [&](int u, int v) -> unsigned char& { return mask.at<unsigned char>(v - bv0, u - bu0); };
  for (int v = iv0; v <= iv1; ++v)
    for (int u = iu0; u <= iu1; ++u)
      if (differs(u, v)) at(u, v) = 255;  // [iu0, iu1] x [iv0, iv1] lies inside the box
  // Rings of growing (chessboard) distance d from the box: a pixel joins when the pixel one step
  // back toward the box (distance d - 1) did.
  const int grow_max = std::max(iu0 - bu0, std::max(bu1 - iu1, std::max(iv0 - bv0, bv1 - iv1)));
  for (int d = 1; d <= grow_max; ++d)
    for (int v = std::max(bv0, iv0 - d); v <= std::min(bv1, iv1 + d); ++v)
      for (int u = std::max(bu0, iu0 - d); u <= std::min(bu1, iu1 + d); ++u) {
        const int su = u < iu0 ? 1 : u > iu1 ? -1 : 0, sv = v < iv0 ? 1 : v > iv1 ? -1 : 0;
        const int du = u < iu0 ? iu0 - u : u > iu1 ? u - iu1 : 0, dv = v < iv0 ? iv0 - v : v > iv1 ? v - iv1 : 0;
        if (std::max(du, dv) != d || !InsideOf(c.sbox, u, v) || !InFront(front_box, u, v) || !differs(u, v)) continue;
        if (at(u + su, v + sv)) at(u, v) = 255;
      }
  cv::Mat labels, stats, centroids;
  const int nl = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int largest = 0;
  for (int l = 1; l < nl; ++l) largest = std::max(largest, stats.at<int>(l, cv::CC_STAT_AREA));
  std::vector<char> keep(static_cast<std::size_t>(nl), 0);
  for (int l = 1; l < nl; ++l) keep[static_cast<std::size_t>(l)] = stats.at<int>(l, cv::CC_STAT_AREA) >= std::max(3.0, 0.08 * largest);
  for (int v = bv0; v <= bv1; ++v)
    for (int u = bu0; u <= bu1; ++u)
      if (keep[static_cast<std::size_t>(labels.at<int>(v - bv0, u - bu0))]) s.px.push_back({u, v});
  for (const auto& p : s.px) s.u0 = std::min(s.u0, p.u), s.u1 = std::max(s.u1, p.u), s.v0 = std::min(s.v0, p.v), s.v1 = std::max(s.v1, p.v);
  return s;
}

/// Step 4: the silhouette's column extents (top, bottom) and row extents (left, right), and the
/// geometry the per-kind steps share: the handle frame axes and rays onto the door plane.
struct SilhouetteShape {
  const PinholeCamera& cam;
  const DoorPlane& plane;
  const Silhouette& sil;
  Eigen::Vector3d n, ex, ey;  ///< door normal, handle-frame x (along the door, horizontal) and y
  int W = 0, H = 0;           ///< silhouette width and height, pixels
  std::vector<int> top, bot, left, right;
  double h90 = 0;             ///< 90 % quantile of the column extents
  bool at_u0 = false, at_u1 = false, at_v0 = false, at_v1 = false;  ///< touches the image border

  SilhouetteShape(const PinholeCamera& c, const DoorPlane& p, const Silhouette& s, const Eigen::Matrix3d& R, const cv::Mat& bgr)
      : cam(c), plane(p), sil(s), n(p.normal_in_cam), ex(R.col(0)), ey(R.col(1)) {
    W = s.u1 - s.u0 + 1, H = s.v1 - s.v0 + 1;
    top.assign(W, 1 << 30), bot.assign(W, -(1 << 30)), left.assign(H, 1 << 30), right.assign(H, -(1 << 30));
    for (const auto& q : s.px) {
      const int i = q.u - s.u0, j = q.v - s.v0;
      top[i] = std::min(top[i], q.v), bot[i] = std::max(bot[i], q.v);
      left[j] = std::min(left[j], q.u), right[j] = std::max(right[j], q.u);
    }
    std::vector<double> exts;
    for (int i = 0; i < W; ++i)
      if (ColExt(i) > 0) exts.push_back(ColExt(i));
    h90 = Quantile(exts, 0.9);
    at_u0 = s.u0 <= 0, at_u1 = s.u1 >= bgr.cols - 1, at_v0 = s.v0 <= 0, at_v1 = s.v1 >= bgr.rows - 1;
  }
  double ColExt(int i) const { return bot[i] >= top[i] ? bot[i] - top[i] + 1.0 : 0.0; }
  /// The ray through pixel (u, v) on the door plane at standoff h.
  std::optional<Eigen::Vector3d> OnPlane(double u, double v, double h) const {
    return IntersectRayPlane(cam.UnprojectToRay({u, v}), plane, h);
  }
};

/// The silhouette's metric width and height on the door plane at the generic standoff; false when
/// its pixels do not meet the plane in front of the camera.
bool MeasureSize(const SilhouetteShape& g, double standoff_m, HandleImageMeasurement& m) {
  double a0 = 1e9, a1 = -1e9, b0 = 1e9, b1 = -1e9;
  for (const auto& p : g.sil.px)
    for (int k = 0; k < 4; ++k)
      if (const auto X = g.OnPlane(p.u + ((k & 1) ? 0.5 : -0.5), p.v + ((k & 2) ? 0.5 : -0.5), standoff_m)) {
        a0 = std::min(a0, g.ex.dot(*X)), a1 = std::max(a1, g.ex.dot(*X)), b0 = std::min(b0, g.ey.dot(*X)), b1 = std::max(b1, g.ey.dot(*X));
      }
  if (!(a1 > a0 && b1 > b0)) {
    m.reason = "the handle pixels do not meet the door plane in front of the camera";
    return false;
  }
  m.width_m = a1 - a0, m.height_m = b1 - b0;
  return true;
}

/// Step 5: kind and turn side from the silhouette — a thin free end against a thick rosette end is
/// a lever; vertical is a bar; round with no thin end a knob.
void KindAndSide(const SilhouetteShape& g, const std::optional<HandleKind>& kind, HandleKind fallback_kind,
                 const HandleImageOptions& o, TurnSide& side, HandleImageMeasurement& m) {
  m.vertical = m.height_m > o.vertical_ratio * m.width_m;
  const int W = g.W;
  const int nw = std::max(2, static_cast<int>(std::lround(o.end_window * W)));
  double e0 = 0, e1 = 0;
  for (int i = 0; i < std::min(nw, W); ++i) e0 = std::max(e0, g.ColExt(i)), e1 = std::max(e1, g.ColExt(W - 1 - i));
  const bool thin0 = e0 < o.thin_end_ratio * g.h90, thin1 = e1 < o.thin_end_ratio * g.h90;
  double waist = g.h90;
  for (int i = static_cast<int>(0.2 * W); i <= static_cast<int>(0.8 * W) && i < W; ++i) waist = std::min(waist, g.ColExt(i));
  if (g.h90 > 0) m.end_ratio_left = e0 / g.h90, m.end_ratio_right = e1 / g.h90, m.waist_ratio = waist / g.h90;
  const double m_per_row = m.height_m / std::max(1, g.H);
  m.end_height_left_m = e0 * m_per_row, m.end_height_right_m = e1 * m_per_row;
  if (!kind && !m.silhouette_is_box) {
    m.kind_from_image = true;
    if (m.vertical) {
      m.kind = HandleKind::kBar;
    } else if (thin0 != thin1 && fallback_kind != HandleKind::kBar) {
      m.kind = HandleKind::kLever;
    } else if (!thin0 && !thin1 && m.width_m <= o.elongated_ratio * m.height_m) {
      m.kind = HandleKind::kKnob;
    } else {
      m.kind = fallback_kind == HandleKind::kKnob ? HandleKind::kBar : fallback_kind;
      m.kind_from_image = false;
    }
  }
  if (m.kind == HandleKind::kLever && !m.vertical && thin0 != thin1) {
    m.side_from_image = thin1 ? TurnSide::kAxisLeft : TurnSide::kAxisRight;
    if (o.turn_side_from_image) side = *m.side_from_image;
  }
}

const char* const kCut = "handle truncated by the image border (";

/// The per-kind p1 (and lever p2) and the model parts of the p1_img uncertainty.
struct P1Estimate {
  Eigen::Vector3d p1 = Eigen::Vector3d::Zero();
  double extra_sigma_px = 0.0;                          ///< along u, pixels
  Eigen::Matrix2d extra_cov = Eigen::Matrix2d::Zero();  ///< further parts, pixels²
};

/// Bar: the centre line over the middle 60 % (the feet stand near the ends), ends at the
/// silhouette's extremes, p1 their midpoint; a bar cut by the border: the visible part's midpoint
/// with the hidden length as a σ along the bar (HandleImageOptions::measure_cut_bars).
bool BarP1(const SilhouetteShape& g, double so, const HandleImageOptions& o, P1Estimate& e, HandleImageMeasurement& m) {
  const bool bar_cut = m.vertical ? (g.at_v0 || g.at_v1) : (g.at_u0 || g.at_u1);
  if (bar_cut && !o.measure_cut_bars) {
    m.truncated = true;
    m.reason = std::string(kCut) + "an end of the bar is outside the image, so its midpoint is unknown)";
    return false;
  }
  std::vector<double> s, c;
  const int len = m.vertical ? g.H : g.W;
  for (int k = static_cast<int>(0.2 * len); k <= static_cast<int>(0.8 * len); ++k) {
    if (m.vertical ? g.right[k] < g.left[k] : g.bot[k] < g.top[k]) continue;
    s.push_back(k);
    c.push_back(m.vertical ? 0.5 * (g.left[k] + g.right[k]) : 0.5 * (g.top[k] + g.bot[k]));
  }
  if (s.empty()) {
    m.reason = "the bar's silhouette has no middle";
    return false;
  }
  const auto [c0, c1] = FitLine(s, c);
  const double k0 = -0.5, k1 = len - 0.5;
  const int u0 = g.sil.u0, v0 = g.sil.v0;
  const Eigen::Vector2d e0 = m.vertical ? Eigen::Vector2d(c0 + c1 * k0, v0 + k0) : Eigen::Vector2d(u0 + k0, c0 + c1 * k0);
  const Eigen::Vector2d e1 = m.vertical ? Eigen::Vector2d(c0 + c1 * k1, v0 + k1) : Eigen::Vector2d(u0 + k1, c0 + c1 * k1);
  const auto E0 = g.OnPlane(e0.x(), e0.y(), so), E1 = g.OnPlane(e1.x(), e1.y(), so);
  if (!E0 || !E1) {
    m.reason = "the bar's ends do not meet the door plane";
    return false;
  }
  e.p1 = 0.5 * (*E0 + *E1);
  if (bar_cut) {
    m.cut_by_border = true;
    const double visible_m = (*E1 - *E0).norm(), visible_px = (e1 - e0).norm();
    if (visible_px > 1.0 && visible_m > 0) {
      const double sigma_px = CutBarMidpointSigma(o.bar_max_length_m, visible_m) * visible_px / visible_m;
      const Eigen::Vector2d d = (e1 - e0) / visible_px;
      e.extra_cov += sigma_px * sigma_px * d * d.transpose();
    }
  }
  return true;
}

/// Knob: the silhouette is the union of the rosette (on the door) and the knob displaced from it
/// by the view's δ; with their radii alike, its bounding box spans both centres ± r, so the knob
/// centre is the box centre + δ / 2 (a rosette hidden behind a larger knob: off by ≤ |δ| / 2).
bool KnobP1(const SilhouetteShape& g, const Box2d& box, double so, const HandleImageOptions& o, P1Estimate& e,
            HandleImageMeasurement& m) {
  if (g.at_u0 || g.at_u1 || g.at_v0 || g.at_v1) {
    m.truncated = true;
    m.reason = std::string(kCut) + "knob centre not determined)";
    return false;
  }
  const auto A = g.OnPlane(box.Centre().x(), box.Centre().y(), 0.0);
  if (!A) {
    m.reason = "the box centre does not meet the door plane";
    return false;
  }
  const auto pa = g.cam.Project(*A), pc = g.cam.Project(*A + (so - o.rosette_standoff_m) * g.n);
  Eigen::Vector2d c(0.5 * (g.sil.u0 + g.sil.u1), 0.5 * (g.sil.v0 + g.sil.v1));
  if (pa && pc) {
    const Eigen::Vector2d delta = *pc - *pa;
    c += 0.5 * delta;
    e.extra_sigma_px = 0.25 * delta.norm();
  }
  const auto C = g.OnPlane(c.x(), c.y(), so);
  if (!C) {
    m.reason = "the knob centre does not meet the door plane";
    return false;
  }
  e.p1 = *C;
  return true;
}

/// Lever seen obliquely: p1 from the axis-side end of the silhouette — the arm's start cap or the
/// rosette's rim, whichever reaches farther toward the free end — at the height of the arm's centre
/// line (see HandleImageOptions::lever_axis_end_min_view_tangent). `s_free` gets the view tangent
/// signed toward the free end (> 0: the camera on the axis side).
std::optional<Eigen::Vector3d> LeverAxisEnd(const SilhouetteShape& g, double dir, double c0, double c1, double so,
                                            const HandleImageOptions& o, double& s_free) {
  const double ue = dir > 0 ? g.sil.u0 - 0.5 : g.sil.u1 + 0.5, ve = c0 + c1 * ue;
  const Eigen::Vector3d r = g.cam.UnprojectToRay({ue, ve}).normalized();
  s_free = dir * r.dot(g.ex) / std::max(1e-3, -r.dot(g.n));
  if (!(o.lever_axis_end_min_view_tangent > 0 && std::abs(s_free) > o.lever_axis_end_min_view_tangent)) return std::nullopt;
  const double ra = o.lever_arm_radius_m, rr = o.lever_rosette_radius_m;
  // The arm's start cap: its front rim seen from the free end's side, its centre line else.
  const double ha = s_free < 0 ? so + ra : so;
  const auto XA = g.OnPlane(ue, ve, ha);
  // The rosette's rim: its front face seen from the free end's side, at the door else.
  const double hb = s_free < 0 ? o.rosette_standoff_m : 0.0;
  const auto XB = g.OnPlane(ue, ve, hb);
  if (!XA || !XB) return std::nullopt;
  const Eigen::Vector3d e = dir * g.ex;
  const Eigen::Vector3d pa = *XA + ra * e - (ha - so) * g.n, pb = *XB + rr * e + (so - hb) * g.n;
  std::optional<Eigen::Vector3d> p1_end = e.dot(pa) >= e.dot(pb) ? pa : pb;
  // At the height of the arm's centre line where it passes the axis (the rim's own row is off by
  // the vertical parallax between the door and the standoff).
  for (int it = 0; it < 2 && p1_end; ++it) {
    const auto q = g.cam.Project(*p1_end);
    const auto P = q ? g.OnPlane(q->x(), c0 + c1 * q->x(), so) : std::nullopt;
    if (!P) p1_end.reset();
    else p1_end = *P + (e.dot(*p1_end) - e.dot(*P)) * e;
  }
  return p1_end;
}

/// Lever: the arm (from the free end, the columns no taller than its thickness there + 1.5 px) and
/// its centre line; p1 on the axis from the rosette's horizontal centre (or the axis-side end in an
/// oblique view) at the arm line's height; p2 the free end corrected for the view, moved back by
/// push_point_from_tip_m.
bool LeverP1(const SilhouetteShape& g, TurnSide side, double so, const HandleImageOptions& o, P1Estimate& e,
             HandleImageMeasurement& m) {
  const double dir = side == TurnSide::kAxisLeft ? 1.0 : -1.0;  // from the axis toward the free end (+u)
  if (dir > 0 ? g.at_u0 : g.at_u1) {
    m.truncated = true;
    m.reason = std::string(kCut) + "the lever's axis end is outside the image)";
    return false;
  }
  const int W = g.W, u0 = g.sil.u0, u1 = g.sil.u1;
  const int nw = std::max(2, static_cast<int>(std::lround(o.end_window * W)));
  std::vector<double> tip_ext;
  for (int k = 0; k < std::min(nw, W); ++k)
    if (const double ext = g.ColExt(dir > 0 ? W - 1 - k : k); ext > 0) tip_ext.push_back(ext);
  const double arm_th = Quantile(tip_ext, 0.5);
  std::vector<double> s, c, th;
  for (int k = 0; k < W; ++k) {
    const int i = dir > 0 ? W - 1 - k : k;
    if (g.ColExt(i) <= 0) continue;
    if (g.ColExt(i) > arm_th + 1.5) break;
    s.push_back(u0 + i), c.push_back(0.5 * (g.top[i] + g.bot[i])), th.push_back(g.ColExt(i));
  }
  if (s.size() < 2 || !(arm_th < o.thin_end_ratio * g.h90)) {
    m.reason = "no lever arm in the silhouette (no thin end)";
    return false;
  }
  const auto [c0, c1] = FitLine(s, c);
  const double arm_half = 0.5 * Quantile(th, 0.5);
  double axis_end_s_free = 0.0;
  const std::optional<Eigen::Vector3d> p1_end = LeverAxisEnd(g, dir, c0, c1, so, o, axis_end_s_free);
  if (p1_end) {
    e.p1 = *p1_end;
    m.lever_from_axis_end = true;
    e.extra_sigma_px = 0.0;
    // The radii's spread along the door, and the arm line's height at the axis (from the free
    // end's side the arm points toward the camera and its line is extrapolated far).
    const double sy = axis_end_s_free < 0 ? o.lever_axis_end_sigma_y_far_m : o.lever_axis_end_sigma_y_m;
    for (const auto& [dir3, sg] : {std::pair<Eigen::Vector3d, double>{g.ex, o.lever_axis_end_sigma_m}, {g.ey, sy}})
      if (const auto q = g.cam.Project(e.p1 + sg * dir3), q0 = g.cam.Project(e.p1); q && q0) {
        const Eigen::Vector2d dq = *q - *q0;
        e.extra_cov += dq * dq.transpose();
      }
  }
  // The rosette: the pixels above and below the arm's band; its horizontal centre (the arm, in
  // front of it, hides part of its lower or upper half, so not its vertical centre).
  int ru0 = 1 << 30, ru1 = -(1 << 30), nr = 0;
  for (const auto& p : g.sil.px) {
    if (std::abs(p.v - (c0 + c1 * p.u)) <= arm_half + 1.0) continue;
    ru0 = std::min(ru0, p.u), ru1 = std::max(ru1, p.u), ++nr;
  }
  if (nr < 4 && !p1_end) {
    m.reason = "no rosette above or below the lever arm";
    return false;
  }
  const double rcu = 0.5 * (ru0 + ru1);
  if (!p1_end) {
    const Eigen::Vector3d r = g.cam.UnprojectToRay({rcu, c0 + c1 * rcu}).normalized();
    const double tan_view = std::abs(r.dot(g.ex)) / std::max(1e-3, -r.dot(g.n));
    e.extra_sigma_px = o.lever_view_sigma * std::min(tan_view, 3.0) * W;
  }
  const auto A = g.OnPlane(rcu, c0 + c1 * rcu, o.rosette_standoff_m);
  if (!A && !p1_end) {
    m.reason = "the rosette does not meet the door plane";
    return false;
  }
  // p1 on the axis at the standoff, at the height of the arm's centre line in the image.
  if (!p1_end) {
    const auto q = g.cam.Project(*A + (so - o.rosette_standoff_m) * g.n);
    if (!q) {
      m.reason = "the lever axis projects behind the camera";
      return false;
    }
    const auto P = g.OnPlane(q->x(), c0 + c1 * q->x(), so);
    if (!P) {
      m.reason = "the lever axis does not meet the door plane";
      return false;
    }
    e.p1 = *P;
  }
  // p2: the free end on the arm's line, corrected for the oblique view (the extreme ray grazes an
  // end corner r in front of or behind the centre line), push_point_from_tip_m back along x.
  if (!(dir > 0 ? g.at_u1 : g.at_u0)) {
    const double ut = dir > 0 ? u1 + 0.5 : u0 - 0.5;
    if (const auto T = g.OnPlane(ut, c0 + c1 * ut, so)) {
      const Eigen::Vector3d ray = T->normalized();
      const double r_m = arm_half * T->z() / g.cam.fx;
      const double slant = r_m * std::abs(ray.dot(g.ex)) / std::max(1e-3, -ray.dot(g.n));
      const double along = g.ex.dot(*T) - g.ex.dot(e.p1) - dir * slant - dir * o.push_point_from_tip_m;
      if (along * dir > 0) m.p2_img = g.cam.Project(e.p1 + along * g.ex);
    }
  }
  return true;
}

}  // namespace

HandleImageMeasurement MeasureHandleInImage(const cv::Mat& bgr, const PinholeCamera& cam, const Box2d& box,
                                            const std::optional<Box2d>& front_box, const DoorPlane& plane,
                                            const Eigen::Vector3d& gravity_in_camera,
                                            const std::optional<HandleKind>& kind, HandleKind fallback_kind,
                                            TurnSide side, const KeypointModel& model, const HandleImageOptions& o) {
  o.Validate();
  if (bgr.empty() || bgr.type() != CV_8UC3)
    throw std::invalid_argument("MeasureHandleInImage: the image must be a non-empty 8-bit BGR image");
  HandleImageMeasurement m;
  m.kind = kind ? *kind : fallback_kind;
  const auto R = HandleFrameRotation(plane.normal_in_cam, gravity_in_camera);
  if (!R) {
    m.reason = "the door plane is horizontal (no handle frame)";
    return m;
  }
  const std::optional<SearchCrop> crop = CropAround(bgr, box, o);
  if (!crop) {
    m.reason = "the box lies outside the image";
    return m;
  }
  const std::optional<DoorColour> door = EstimateDoorColour(*crop, front_box, o);
  if (!door) {
    m.reason = "no door face around the box (image border)";
    return m;
  }
  m.colour_threshold = door->tau;
  std::optional<Silhouette> sil = Segment(bgr, box, *crop, *door, front_box);
  if (!sil) {
    m.reason = "the box holds no pixel";
    return m;
  }
  m.handle_px = static_cast<int>(sil->px.size());
  const bool few = m.handle_px < o.min_points;
  if (few || sil->u1 - sil->u0 + 1 < o.min_cover * box.w || sil->v1 - sil->v0 + 1 < o.min_cover * box.h) {
    // No silhouette by colour. A bar's midpoint and a knob's centre need only its extent: the box
    // itself (with box_as_silhouette); a lever needs its shape.
    const HandleKind k = kind ? *kind : fallback_kind;
    if (!o.box_as_silhouette || k == HandleKind::kLever) {
      m.reason = few ? std::to_string(m.handle_px) + " pixels of the box differ from the door colour (need " +
                           std::to_string(o.min_points) + "): the handle does not stand out from the door by colour"
                     : "the handle does not stand out from the door by colour (its pixels cover " +
                           std::to_string(static_cast<int>(std::lround(100.0 * (sil->u1 - sil->u0 + 1) / std::max(1.0, box.w)))) +
                           " % x " +
                           std::to_string(static_cast<int>(std::lround(100.0 * (sil->v1 - sil->v0 + 1) / std::max(1.0, box.h)))) +
                           " % of the box)";
      return m;
    }
    sil->px.clear();
    for (int v = sil->iv0; v <= sil->iv1; ++v)
      for (int u = sil->iu0; u <= sil->iu1; ++u) sil->px.push_back({u, v});
    sil->u0 = sil->iu0, sil->u1 = sil->iu1, sil->v0 = sil->iv0, sil->v1 = sil->iv1;
    m.silhouette_is_box = true;
  }
  const SilhouetteShape g(cam, plane, *sil, *R, bgr);
  if (!MeasureSize(g, model.For(m.kind).offset_m, m)) return m;
  KindAndSide(g, kind, fallback_kind, o, side, m);
  const KeypointParams kp = model.For(m.kind);
  const double so = kp.offset_m;
  P1Estimate e;
  const bool ok = m.kind == HandleKind::kBar    ? BarP1(g, so, o, e, m)
                  : m.kind == HandleKind::kKnob ? KnobP1(g, box, so, o, e, m)
                                                : LeverP1(g, side, so, o, e, m);
  if (!ok) return m;
  const auto p1i = cam.Project(e.p1);
  if (!p1i) {
    m.reason = "the measured p1 lies behind the camera";
    return m;
  }
  m.p1_img = *p1i;
  // Uncertainty: the silhouette edges, the knob's radius model, and the standoff's spread (which
  // moves the projected p1 in an oblique view).
  m.p1_cov_px2 = Eigen::Matrix2d::Identity() * o.pixel_sigma_px * o.pixel_sigma_px;
  m.p1_cov_px2(0, 0) += e.extra_sigma_px * e.extra_sigma_px;
  m.p1_cov_px2 += e.extra_cov;
  if (const auto q = cam.Project(e.p1 + kp.sigma_offset_m * g.n)) {
    const Eigen::Vector2d dq = *q - m.p1_img;
    m.p1_cov_px2 += dq * dq.transpose();
  }
  m.ok = true;
  return m;
}

}  // namespace ajar::features
