// ARMAR §III-B stereo line-plane door axis. See ajar/stereo/door_axis.hpp.
#include "ajar/stereo/door_axis.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace ajar::stereo {

void LineDetectOptions::Validate() const {
  if (!(canny_low > 0 && canny_high >= canny_low)) throw std::invalid_argument("LineDetectOptions.canny_low/canny_high: need 0 < low <= high");
  if (hough_votes < 1) throw std::invalid_argument("LineDetectOptions.hough_votes must be >= 1");
  if (!(min_length_px > 1)) throw std::invalid_argument("LineDetectOptions.min_length_px must be > 1");
  if (!(max_gap_px >= 0)) throw std::invalid_argument("LineDetectOptions.max_gap_px must be >= 0");
  if (!(refine_band_px > 0)) throw std::invalid_argument("LineDetectOptions.refine_band_px must be > 0");
  if (!(merge_angle_rad >= 0 && merge_dist_px >= 0)) throw std::invalid_argument("LineDetectOptions.merge_*: must be >= 0");
}

void LineMatchOptions::Validate() const {
  if (!(max_angle_rad > 0)) throw std::invalid_argument("LineMatchOptions.max_angle_rad must be > 0");
  if (!(min_overlap >= 0 && min_overlap <= 1)) throw std::invalid_argument("LineMatchOptions.min_overlap must be in [0, 1]");
  if (!(min_depth_m > 0 && max_depth_m > min_depth_m)) throw std::invalid_argument("LineMatchOptions.min_depth_m/max_depth_m: need 0 < min < max");
  if (!(min_plane_angle_rad >= 0)) throw std::invalid_argument("LineMatchOptions.min_plane_angle_rad must be >= 0");
  if (!(max_grey_diff > 0)) throw std::invalid_argument("LineMatchOptions.max_grey_diff must be > 0");
}

void DoorAxisOptions::Validate() const {
  lines.Validate();
  match.Validate();
  if (!(max_tilt_rad > 0)) throw std::invalid_argument("DoorAxisOptions.max_tilt_rad must be > 0");
  if (!(min_axis_length_m >= 0)) throw std::invalid_argument("DoorAxisOptions.min_axis_length_m must be >= 0");
  if (!(max_hinge_distance_m > min_hinge_distance_m && min_hinge_distance_m >= 0))
    throw std::invalid_argument("DoorAxisOptions.min_hinge_distance_m/max_hinge_distance_m: need 0 <= min < max");
  if (!(handle_exclusion_px >= 0)) throw std::invalid_argument("DoorAxisOptions.handle_exclusion_px must be >= 0");
  if (!(handle_standoff_m >= 0)) throw std::invalid_argument("DoorAxisOptions.handle_standoff_m must be >= 0");
  if (!(min_hinge_contrast >= 0)) throw std::invalid_argument("DoorAxisOptions.min_hinge_contrast must be >= 0");
  if (!(leaf_search_px >= 0)) throw std::invalid_argument("DoorAxisOptions.leaf_search_px must be >= 0");
  if (!(leaf_search_threshold_scale > 0 && leaf_search_threshold_scale <= 1))
    throw std::invalid_argument("DoorAxisOptions.leaf_search_threshold_scale must be in (0, 1]");
}

HingeSide ParseHingeSide(const std::string& s) {
  if (s == "left") return HingeSide::kLeft;
  if (s == "right") return HingeSide::kRight;
  if (s == "auto") return HingeSide::kAuto;
  throw std::invalid_argument("hinge side '" + s + "': expected left, right or auto");
}

namespace {
struct Fit {
  Eigen::Vector2d c, d;  // centre, unit direction
  double tmin = 0, tmax = 0, rms = 0;
  int n = 0;
  int pol = 0;  // +1: brighter toward (-d.y, d.x); -1: darker; 0: not yet decided
};

// Edge pixel: sub-pixel position and the intensity gradient there (toward brighter).
struct EdgePoint {
  Eigen::Vector2d p, g;
};

// Minimum |cos| between an edge pixel's gradient and the line normal for the pixel to support
// the line (30°): pixels of a crossing or of texture do not pull the fit.
constexpr double kGradientAlignCos = 0.866;

// Total least squares over the edge pixels within `band` of the line (c, d) and in [t0, t1]
// whose gradient is aligned with the line normal and has the line's polarity. A fit with
// pol = 0 first takes the polarity of the pixels within 1 px of the line (summed gradient), so
// the two edges of a thin dark or bright stripe (a door gap) become two lines of opposite
// polarity instead of one line between them.
bool RefineLine(const std::vector<EdgePoint>& pts, Fit& f, double band, double t0, double t1) {
  double sw = 0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  std::vector<Eigen::Vector2d> in;
  const Eigen::Vector2d nrm(-f.d.y(), f.d.x());
  auto near = [&](const EdgePoint& e) {
    const Eigen::Vector2d r = e.p - f.c;
    const double t = r.dot(f.d);
    return t >= t0 && t <= t1 && std::abs(r.dot(nrm)) <= band;
  };
  if (f.pol == 0) {
    // Vote with the pixels on the (Hough) line itself, not the whole band: the opposite edge of a
    // 2 px gap lies inside the band and may be the stronger one.
    double pos = 0, neg = 0;
    for (const EdgePoint& e : pts) {
      if (!near(e) || std::abs((e.p - f.c).dot(nrm)) > 1.0) continue;
      const double gn = e.g.dot(nrm);
      if (std::abs(gn) < kGradientAlignCos * e.g.norm()) continue;
      (gn > 0 ? pos : neg) += std::abs(gn);
    }
    if (pos == 0 && neg == 0) return false;
    f.pol = pos >= neg ? 1 : -1;
  }
  for (const EdgePoint& e : pts) {
    if (!near(e)) continue;
    const double gn = e.g.dot(nrm) * f.pol;
    if (gn < kGradientAlignCos * e.g.norm()) continue;
    const Eigen::Vector2d& q = e.p;
    in.push_back(q);
    m += q;
    sw += 1;
  }
  if (in.size() < 10) return false;
  m /= sw;
  for (const auto& q : in) S += (q - m) * (q - m).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
  Eigen::Vector2d d = eig.eigenvectors().col(1).normalized();
  if (d.dot(f.d) < 0) d = -d;
  f.c = m;
  f.d = d;
  f.tmin = 1e300;
  f.tmax = -1e300;
  double ss = 0;
  const Eigen::Vector2d n2(-d.y(), d.x());
  for (const auto& q : in) {
    const double t = (q - m).dot(d);
    f.tmin = std::min(f.tmin, t);
    f.tmax = std::max(f.tmax, t);
    ss += std::pow((q - m).dot(n2), 2);
  }
  f.n = static_cast<int>(in.size());
  f.rms = std::sqrt(ss / in.size());
  return true;
}
// Edge pixels like Canny (L2 Sobel magnitude, hysteresis between `low` and `high`, 8-connected),
// but the non-maximum suppression compares the signed derivative along the dominant axis, so an
// edge is suppressed only by a stronger neighbour of its own polarity. Canny's suppression on the
// magnitude removes the weaker of two opposite edges 1–3 px apart — the leaf side of the dark or
// bright gap between a door leaf and its frame, which is exactly the hinge edge.
cv::Mat PolarityEdges(const cv::Mat& gx, const cv::Mat& gy, double low, double high) {
  const int rows = gx.rows, cols = gx.cols;
  cv::Mat weak = cv::Mat::zeros(rows, cols, CV_8U), strong = cv::Mat::zeros(rows, cols, CV_8U);
  const float lo2 = static_cast<float>(low * low), hi2 = static_cast<float>(high * high);
  for (int y = 1; y < rows - 1; ++y) {
    const float* ax = gx.ptr<float>(y);
    const float* ay = gy.ptr<float>(y);
    const float* ay_up = gy.ptr<float>(y - 1);
    const float* ay_dn = gy.ptr<float>(y + 1);
    uchar* w = weak.ptr<uchar>(y);
    uchar* st = strong.ptr<uchar>(y);
    for (int x = 1; x < cols - 1; ++x) {
      const float m2 = ax[x] * ax[x] + ay[x] * ay[x];
      if (m2 < lo2) continue;
      const bool horiz = std::abs(ax[x]) >= std::abs(ay[x]);
      const float s = horiz ? ax[x] : ay[x];
      const float sg = s > 0 ? 1.0f : -1.0f;
      const float v = sg * s, prev = sg * (horiz ? ax[x - 1] : ay_up[x]), next = sg * (horiz ? ax[x + 1] : ay_dn[x]);
      if (!(v >= prev && v > next)) continue;
      w[x] = 255;
      if (m2 >= hi2) st[x] = 255;
    }
  }
  // Hysteresis: grow the strong pixels through 8-connected weak ones (as Canny does).
  cv::Mat edges = cv::Mat::zeros(rows, cols, CV_8U);
  std::vector<cv::Point> stack;
  for (int y = 0; y < rows; ++y) {
    const uchar* st = strong.ptr<uchar>(y);
    for (int x = 0; x < cols; ++x)
      if (st[x] && !edges.at<uchar>(y, x)) {
        edges.at<uchar>(y, x) = 255;
        stack.emplace_back(x, y);
        while (!stack.empty()) {
          const cv::Point q = stack.back();
          stack.pop_back();
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int xx = q.x + dx, yy = q.y + dy;
              if (xx < 0 || yy < 0 || xx >= cols || yy >= rows) continue;
              if (weak.at<uchar>(yy, xx) && !edges.at<uchar>(yy, xx)) {
                edges.at<uchar>(yy, xx) = 255;
                stack.emplace_back(xx, yy);
              }
            }
        }
      }
  }
  return edges;
}

// Sub-pixel position of the step edge at Canny pixel p along the image axis x (horiz) or y: the
// centroid of the first differences I(j+1) − I(j), each placed at j + ½, over the run of
// differences of the edge's sign around p (at most kCentroidHalfWindow px either side). For an
// area-sampled step (pixel = coverage-weighted mean, as a camera pixel or a supersampled render)
// the centroid is exactly the crossing of the edge with the pixel row or column, whatever its
// sub-pixel phase, and for a symmetric blur it is unbiased; the run stops at a difference of the
// other sign, so the opposite edge of a thin stripe 1–2 px away (a door gap) does not pull it.
// The parabola through the Sobel magnitude used before depends on the phase (pixel locking,
// ±0.1–0.25 px here) and differs between the left and right views of the same edge — 0.1 px of
// disparity is 10 mm of depth at 2.2 m with a 9 cm baseline. Returns the offset from p.
constexpr int kCentroidHalfWindow = 3;
// sRGB-encoded 8-bit level → linear light (×255). A pixel integrates light linearly; the image
// stores it gamma-encoded, so coverage is linear only after decoding (up to 0.1 px otherwise on
// a high-contrast edge).
const std::array<double, 256>& SrgbToLinearLut() {
  static const std::array<double, 256> lut = [] {
    std::array<double, 256> t{};
    for (int i = 0; i < 256; ++i) {
      const double c = i / 255.0;
      t[i] = 255.0 * (c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
    }
    return t;
  }();
  return lut;
}

std::optional<double> CentroidOffset(const cv::Mat& gray, const cv::Point& p, bool horiz, double grad) {
  const int n = horiz ? gray.cols : gray.rows;
  const int c = horiz ? p.x : p.y;
  if (c - kCentroidHalfWindow < 0 || c + kCentroidHalfWindow >= n || grad == 0) return std::nullopt;
  const std::array<double, 256>& lin = SrgbToLinearLut();
  auto at = [&](int k) { return lin[horiz ? gray.at<uchar>(p.y, k) : gray.at<uchar>(k, p.x)]; };
  const double sgn = grad > 0 ? 1.0 : -1.0;
  // Differences at c − ½ (index c − 1 → c) and c + ½ (c → c + 1), extended outward while of the edge's sign.
  // The run is the single hump of the difference profile: it grows outward while the differences
  // keep the sign and do not increase, so a second step of the same sign a few pixels away (the
  // leaf edge and the casing corner beyond it) starts a new hump and is left out.
  double sw = 0, sx = 0;
  for (int dir : {-1, 1}) {
    double prev = std::numeric_limits<double>::infinity();
    for (int j = dir < 0 ? c - 1 : c; j >= c - kCentroidHalfWindow && j + 1 <= c + kCentroidHalfWindow; j += dir) {
      const double d = sgn * (at(j + 1) - at(j));
      if (d <= 0 || d > prev) break;
      prev = d;
      sw += d;
      sx += d * (j + 0.5 - c);
    }
  }
  if (sw <= 0) return std::nullopt;
  return std::clamp(sx / sw, -1.0, 1.0);
}
}  // namespace

std::vector<LineSegment2d> DetectLineSegments(const cv::Mat& image, const std::vector<ExclusionCircle>& exclude,
                                              const LineDetectOptions& o) {
  o.Validate();
  if (image.empty()) throw std::invalid_argument("DetectLineSegments: empty image");
  cv::Mat gray;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else gray = image;
  cv::Mat gx, gy;
  cv::Sobel(gray, gx, CV_32F, 1, 0, 3);
  cv::Sobel(gray, gy, CV_32F, 0, 1, 3);
  cv::Mat edges = PolarityEdges(gx, gy, o.canny_low, o.canny_high);
  for (const ExclusionCircle& e : exclude)
    cv::circle(edges, cv::Point(cvRound(e.centre_px.x()), cvRound(e.centre_px.y())), static_cast<int>(std::ceil(e.radius_px)),
               cv::Scalar(0), cv::FILLED);
  std::vector<cv::Vec4i> hough;
  cv::HoughLinesP(edges, hough, 1.0, CV_PI / 360.0, o.hough_votes, o.min_length_px, o.max_gap_px);
  std::vector<cv::Point> ipts;
  cv::findNonZero(edges, ipts);
  std::vector<EdgePoint> pts;
  pts.reserve(ipts.size());
  for (const cv::Point& p : ipts) {
    Eigen::Vector2d q(p.x, p.y);
    const Eigen::Vector2d g(gx.at<float>(p), gy.at<float>(p));
    const bool horiz = std::abs(g.x()) >= std::abs(g.y());
    if (const auto off = CentroidOffset(gray, p, horiz, horiz ? g.x() : g.y())) {
      if (horiz) q.x() += *off;
      else q.y() += *off;
    }
    pts.push_back({q, g});
  }
  std::vector<Fit> fits;
  for (const cv::Vec4i& h : hough) {
    const Eigen::Vector2d a(h[0], h[1]), b(h[2], h[3]);
    Fit f;
    f.c = 0.5 * (a + b);
    f.d = (b - a).normalized();
    const double half = 0.5 * (b - a).norm();
    if (!RefineLine(pts, f, o.refine_band_px + 1.0, -half - 2, half + 2)) continue;
    const double t0 = f.tmin - 2, t1 = f.tmax + 2;
    if (!RefineLine(pts, f, o.refine_band_px, t0, t1)) continue;
    if (f.tmax - f.tmin < o.min_length_px) continue;
    fits.push_back(f);
  }
  std::sort(fits.begin(), fits.end(), [](const Fit& a, const Fit& b) { return a.tmax - a.tmin > b.tmax - b.tmin; });
  std::vector<Fit> kept;
  for (const Fit& f : fits) {
    bool dup = false;
    for (Fit& k : kept) {
      if (std::abs(f.d.dot(k.d)) < std::cos(o.merge_angle_rad)) continue;
      if (f.pol * (f.d.dot(k.d) > 0 ? 1 : -1) != k.pol) continue;  // opposite edges of a stripe stay apart
      const Eigen::Vector2d n(-k.d.y(), k.d.x());
      const Eigen::Vector2d fa = f.c + f.tmin * f.d, fb = f.c + f.tmax * f.d;
      if (std::abs((fa - k.c).dot(n)) > o.merge_dist_px || std::abs((fb - k.c).dot(n)) > o.merge_dist_px) continue;
      // Same line: extend the kept extent (refit over the union).
      const double ta = (fa - k.c).dot(k.d), tb = (fb - k.c).dot(k.d);
      Fit u = k;
      if (RefineLine(pts, u, o.refine_band_px, std::min({k.tmin, ta, tb}) - 2, std::max({k.tmax, ta, tb}) + 2)) k = u;
      dup = true;
      break;
    }
    if (!dup) kept.push_back(f);
  }
  std::vector<LineSegment2d> out;
  for (const Fit& f : kept) {
    LineSegment2d s;
    // Orient every segment downward-ish (a above b) so "left/right side" means the same in both images.
    Eigen::Vector2d d = f.d;
    double t0 = f.tmin, t1 = f.tmax;
    if (d.y() < 0 || (d.y() == 0 && d.x() < 0)) {
      d = -d;
      std::swap(t0, t1);
      t0 = -t0;
      t1 = -t1;
    }
    s.a = f.c + t0 * d;
    s.b = f.c + t1 * d;
    const Eigen::Vector2d n(d.y(), -d.x());  // left of a → b in image coordinates (y down)
    double gl = 0, gr = 0;
    int cnt = 0;
    for (int k = 1; k < 20; ++k) {
      const Eigen::Vector2d q = s.a + (s.b - s.a) * (k / 20.0);
      const Eigen::Vector2d ql = q + 3.0 * n, qr = q - 3.0 * n;
      if (ql.x() < 0 || ql.y() < 0 || qr.x() < 0 || qr.y() < 0 || ql.x() >= gray.cols - 1 || qr.x() >= gray.cols - 1 ||
          ql.y() >= gray.rows - 1 || qr.y() >= gray.rows - 1)
        continue;
      gl += gray.at<uchar>(cvRound(ql.y()), cvRound(ql.x()));
      gr += gray.at<uchar>(cvRound(qr.y()), cvRound(qr.x()));
      ++cnt;
    }
    // Fit polarity is relative to (-f.d.y, f.d.x); the segment's "left" normal n is relative to d.
    s.polarity = n.dot(Eigen::Vector2d(-f.d.y(), f.d.x())) > 0 ? f.pol : -f.pol;
    s.grey_left = cnt ? gl / cnt : 0;
    s.grey_right = cnt ? gr / cnt : 0;
    s.support_px = f.n;
    s.rms_px = f.rms;
    out.push_back(s);
  }
  std::sort(out.begin(), out.end(), [](const LineSegment2d& a, const LineSegment2d& b) { return a.Length() > b.Length(); });
  return out;
}

namespace {
// Closest point on `line` to the ray through `pixel` of a camera.
Eigen::Vector3d RayLinePoint(const Ray3d& ray, const Line3d& line) {
  const Eigen::Vector3d w0 = line.point - ray.origin;
  const Eigen::Vector3d u = line.direction, v = ray.direction;
  const double a = u.dot(u), b = u.dot(v), c = v.dot(v), d = u.dot(w0), e = v.dot(w0);
  const double den = a * c - b * b;
  const double s = std::abs(den) < 1e-12 ? 0.0 : (b * e - c * d) / den;
  return line.point + s * u;
}
}  // namespace

std::vector<StereoLine> MatchStereoLines(const Rig& rig, const std::vector<LineSegment2d>& left,
                                         const std::vector<LineSegment2d>& right, const LineMatchOptions& o) {
  o.Validate();
  std::vector<StereoLine> out;
  if (!rig.right || !rig.right_from_left) return out;
  struct Cand {
    int i, j;
    double cost;
    StereoLine sl;
  };
  std::vector<Cand> cands;
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  for (int i = 0; i < static_cast<int>(left.size()); ++i) {
    const LineSegment2d& L = left[i];
    const double ly0 = std::min(L.a.y(), L.b.y()), ly1 = std::max(L.a.y(), L.b.y());
    if (ly1 - ly0 < 0.3 * L.Length()) continue;  // near-horizontal: parallel to the epipolar lines
    const auto pl = PlaneFromImageLine(rig.left, I, L.a, L.b);
    if (!pl) continue;
    for (int j = 0; j < static_cast<int>(right.size()); ++j) {
      const LineSegment2d& R = right[j];
      const double ang = std::acos(std::clamp(std::abs(L.Direction().dot(R.Direction())), 0.0, 1.0));
      if (ang > o.max_angle_rad) continue;
      if (L.polarity != R.polarity) continue;  // the same physical edge has the same contrast sign
      const double grey = std::abs(L.grey_left - R.grey_left) + std::abs(L.grey_right - R.grey_right);
      if (grey > 2 * o.max_grey_diff) continue;
      const double ry0 = std::min(R.a.y(), R.b.y()), ry1 = std::max(R.a.y(), R.b.y());
      const double ov = std::min(ly1, ry1) - std::max(ly0, ry0);
      const double overlap = ov / std::max(1.0, std::min(ly1 - ly0, ry1 - ry0));
      if (overlap < o.min_overlap) continue;
      const auto pr = PlaneFromImageLine(*rig.right, *rig.right_from_left, R.a, R.b);
      if (!pr) continue;
      const double sin_angle = pl->head<3>().cross(pr->head<3>()).norm();
      if (sin_angle < std::sin(o.min_plane_angle_rad)) continue;
      const auto line = IntersectPlanes(*pl, *pr);
      if (!line) continue;
      StereoLine sl;
      sl.left = L;
      sl.right = R;
      sl.line = *line;
      sl.end_a = RayLinePoint(PixelRay(rig.left, I, L.a), *line);
      sl.end_b = RayLinePoint(PixelRay(rig.left, I, L.b), *line);
      const Eigen::Vector3d mid = 0.5 * (sl.end_a + sl.end_b);
      if (mid.z() < o.min_depth_m || mid.z() > o.max_depth_m) continue;
      if (((*rig.right_from_left) * mid).z() <= 0) continue;
      // Ends of a true match coincide along the epipolar direction: penalise end offsets.
      const double end_cost = (std::abs(ly0 - ry0) + std::abs(ly1 - ry1)) / std::max(1.0, ly1 - ly0);
      Cand c{i, j, ang / o.max_angle_rad + (1.0 - overlap) + end_cost + grey / o.max_grey_diff, sl};
      cands.push_back(std::move(c));
    }
  }
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) { return a.cost < b.cost; });
  std::vector<bool> ul(left.size(), false), ur(right.size(), false);
  for (Cand& c : cands) {
    if (ul[c.i] || ur[c.j]) continue;
    ul[c.i] = ur[c.j] = true;
    out.push_back(std::move(c.sl));
  }
  return out;
}

std::vector<Eigen::Vector3d> TriangulateCorners(const Rig& rig, const std::vector<StereoLine>& lines, double min_angle_rad,
                                                double max_extension_px) {
  std::vector<Eigen::Vector3d> out;
  auto near_seg = [&](const LineSegment2d& s, const Eigen::Vector2d& x) {
    const Eigen::Vector2d d = s.Direction();
    const double t = (x - s.a).dot(d);
    return t > -max_extension_px && t < s.Length() + max_extension_px;
  };
  for (size_t i = 0; i < lines.size(); ++i) {
    for (size_t j = i + 1; j < lines.size(); ++j) {
      const double c = std::abs(lines[i].left.Direction().dot(lines[j].left.Direction()));
      if (std::acos(std::clamp(c, 0.0, 1.0)) < min_angle_rad) continue;
      const auto hl = IntersectImageLines(lines[i].left.a, lines[i].left.b, lines[j].left.a, lines[j].left.b);
      const auto hr = IntersectImageLines(lines[i].right.a, lines[i].right.b, lines[j].right.a, lines[j].right.b);
      if (!hl || !hr) continue;
      if (!near_seg(lines[i].left, *hl) || !near_seg(lines[j].left, *hl)) continue;
      if (const auto X = TriangulateStereo(rig, *hl, *hr)) out.push_back(*X);
    }
  }
  return out;
}

DoorAxis EstimateDoorAxis(const Rig& rig, const cv::Mat& left_bgr, const cv::Mat& right_bgr, const HandleObservation& handle,
                          const DoorAxisOptions& options) {
  options.Validate();
  DoorAxis out;
  if (!rig.right || !rig.right_from_left) {
    out.reason = "the rig has no right camera";
    return out;
  }
  if (right_bgr.empty()) {
    out.reason = "no right image";
    return out;
  }
  const double rex = handle.exclusion_radius_px + options.handle_exclusion_px;
  std::vector<ExclusionCircle> exl{{handle.ip_img, rex}}, exr;
  if (const auto pr = rig.right->Project(*rig.right_from_left * handle.ip)) exr.push_back({*pr, rex});
  out.left_segments = DetectLineSegments(left_bgr, exl, options.lines);
  out.right_segments = DetectLineSegments(right_bgr, exr, options.lines);
  LineMatchOptions mo = options.match;
  mo.min_depth_m = std::max(mo.min_depth_m, handle.ip.z() - options.max_hinge_distance_m);
  mo.max_depth_m = std::min(mo.max_depth_m, handle.ip.z() + options.max_hinge_distance_m);
  if (!(mo.max_depth_m > mo.min_depth_m)) {
    out.reason = "handle depth outside the line depth range";
    return out;
  }
  out.lines = MatchStereoLines(rig, out.left_segments, out.right_segments, mo);
  out.corners = TriangulateCorners(rig, out.lines);
  const Eigen::Vector3d up = -rig.gravity_in_camera.normalized();
  Eigen::Vector3d right_dir = Eigen::Vector3d::UnitX() - up.x() * up;
  right_dir.normalize();
  struct Cand {
    int idx;
    double dist, side;  // 3D horizontal distance from I_p, signed side along the camera's right
    double img_dist;    // left image: distance from I_p's pixel to the segment's line
  };
  auto gate = [&](const StereoLine& sl, int k) -> std::optional<Cand> {
    if (LineAngle(sl.line.direction, up) > options.max_tilt_rad) return std::nullopt;
    if ((sl.end_b - sl.end_a).norm() < options.min_axis_length_m) return std::nullopt;
    if (std::abs(sl.left.grey_left - sl.left.grey_right) < options.min_hinge_contrast ||
        std::abs(sl.right.grey_left - sl.right.grey_right) < options.min_hinge_contrast)
      return std::nullopt;
    const Eigen::Vector3d v = sl.line.point - handle.ip;
    const Eigen::Vector3d h = v - v.dot(up) * up;
    const Eigen::Vector2d d2 = sl.left.Direction();
    const double img_dist = std::abs((handle.ip_img - sl.left.a).dot(Eigen::Vector2d(-d2.y(), d2.x())));
    return Cand{k, h.norm(), h.dot(right_dir), img_dist};
  };
  std::vector<Cand> cands;
  for (int k = 0; k < static_cast<int>(out.lines.size()); ++k)
    if (const auto q = gate(out.lines[k], k)) cands.push_back(*q);
  if (cands.empty()) {
    out.reason = "no near-vertical 3D line (" + std::to_string(out.lines.size()) + " stereo lines)";
    return out;
  }
  auto nearest = [&](double sign, double min_dist) -> int {
    int best = -1;
    for (int c = 0; c < static_cast<int>(cands.size()); ++c) {
      if (cands[c].side * sign <= 0 || cands[c].dist < min_dist || cands[c].dist > options.max_hinge_distance_m) continue;
      if (best < 0 || cands[c].dist < cands[best].dist) best = c;
    }
    return best;
  };
  HingeSide side = options.hinge;
  if (side == HingeSide::kAuto) {
    // The handle sits near the latch edge: the hinge is on the side whose nearest vertical edge is farther.
    const int nl = nearest(-1, 0.0), nr = nearest(+1, 0.0);
    if (nl < 0 && nr < 0) side = HingeSide::kLeft;
    else if (nl < 0) side = HingeSide::kRight;
    else if (nr < 0) side = HingeSide::kLeft;
    else side = cands[nl].dist > cands[nr].dist ? HingeSide::kLeft : HingeSide::kRight;
  }
  out.hinge_side = side == HingeSide::kLeft ? "left" : "right";
  // The hinge edge is the leaf's boundary on the hinge side: the first vertical edge met in the
  // left image going from the handle toward the hinge (the leaf is one surface from the handle to
  // that edge). Choosing it by image order rather than by 3D distance matters because the 3D line
  // positions are the least reliable part (ARMAR: "not suitable to compute 3D intersections"):
  // the casing's inner edge lies 5–10 px beyond the leaf edge in the image but only a few mm
  // farther in 3D, so a 3D-nearest rule picks it or the leaf edge by chance, 20–40 mm off the
  // hinge along the door normal. The 3D distances only gate the candidates.
  int c = -1;
  {
    const double sign = side == HingeSide::kLeft ? -1.0 : 1.0;
    for (int k = 0; k < static_cast<int>(cands.size()); ++k) {
      const Cand& q = cands[k];
      if (q.side * sign <= 0 || q.dist < options.min_hinge_distance_m || q.dist > options.max_hinge_distance_m) continue;
      if (c < 0 || q.img_dist < cands[c].img_dist) c = k;
    }
  }
  if (c < 0) {
    out.reason = "no near-vertical 3D edge on the " + out.hinge_side + " between " +
                 std::to_string(options.min_hinge_distance_m) + " and " + std::to_string(options.max_hinge_distance_m) + " m";
    return out;
  }
  // Second pass: the leaf's own edge may be too weak for the first pass (leaf vs the casing's side
  // face: 8–10 levels in the renders) while the casing's front edge a few pixels beyond it is
  // strong, so the first pass may have found only the latter. Search a strip of
  // `leaf_search_px` on the handle side of the chosen edge, in both images, with the edge
  // thresholds scaled by `leaf_search_threshold_scale`; a gated stereo line there that is nearer
  // to the handle (image order, as above) replaces the choice.
  if (options.leaf_search_px > 0) {
    const int ih = left_bgr.rows, iw = left_bgr.cols;
    auto strip = [&](const LineSegment2d& s, const Eigen::Vector2d& handle_px, const cv::Mat& img,
                     const std::vector<ExclusionCircle>& ex) {
      const double xmin = std::min(s.a.x(), s.b.x()), xmax = std::max(s.a.x(), s.b.x());
      const bool handle_right = handle_px.x() > 0.5 * (xmin + xmax);
      const int margin = 4;
      int x0 = static_cast<int>(std::floor(handle_right ? xmin - 2 : xmin - options.leaf_search_px)) - margin;
      int x1 = static_cast<int>(std::ceil(handle_right ? xmax + options.leaf_search_px : xmax + 2)) + margin;
      x0 = std::clamp(x0, 0, iw - 1);
      x1 = std::clamp(x1, x0 + 1, iw);
      std::vector<LineSegment2d> segs;
      if (x1 - x0 < 8) return segs;
      const cv::Rect rect(x0, 0, x1 - x0, ih);
      LineDetectOptions weak = options.lines;
      weak.canny_low *= options.leaf_search_threshold_scale;
      weak.canny_high *= options.leaf_search_threshold_scale;
      std::vector<ExclusionCircle> ex_roi = ex;
      for (ExclusionCircle& e : ex_roi) e.centre_px -= Eigen::Vector2d(x0, 0);
      segs = DetectLineSegments(img(rect), ex_roi, weak);
      for (LineSegment2d& q : segs) {
        q.a += Eigen::Vector2d(x0, 0);
        q.b += Eigen::Vector2d(x0, 0);
      }
      return segs;
    };
    const StereoLine first = out.lines[cands[c].idx];
    // Grey level of the leaf: the band just beyond the strip on the handle side of the first choice.
    auto side_grey = [](const LineSegment2d& sg, const Eigen::Vector2d& toward) {
      const Eigen::Vector2d d = sg.Direction(), n(d.y(), -d.x());  // n: the grey_left side
      return (toward - sg.a).dot(n) > 0 ? std::pair(sg.grey_left, sg.grey_right) : std::pair(sg.grey_right, sg.grey_left);
    };
    cv::Mat gray_l;
    if (left_bgr.channels() == 3) cv::cvtColor(left_bgr, gray_l, cv::COLOR_BGR2GRAY);
    else gray_l = left_bgr;
    double leaf_grey = -1;
    {
      const Eigen::Vector2d d = first.left.Direction();
      Eigen::Vector2d n(d.y(), -d.x());
      if ((handle.ip_img - first.left.a).dot(n) < 0) n = -n;
      std::vector<double> v;
      for (int k = 1; k < 20; ++k)
        for (double off = options.leaf_search_px + 2; off <= options.leaf_search_px + 8; off += 1) {
          const Eigen::Vector2d q = first.left.a + (first.left.b - first.left.a) * (k / 20.0) + off * n;
          if (q.x() < 0 || q.y() < 0 || q.x() > iw - 1 || q.y() > ih - 1) continue;
          if ((q - handle.ip_img).norm() < rex) continue;
          v.push_back(gray_l.at<uchar>(cvRound(q.y()), cvRound(q.x())));
        }
      if (!v.empty()) {
        std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
        leaf_grey = v[v.size() / 2];
      }
    }
    // The first choice bounds the leaf already when its handle side looks like the leaf.
    const bool first_is_leaf = leaf_grey >= 0 && std::abs(side_grey(first.left, handle.ip_img).first - leaf_grey) <
                                                     options.min_hinge_contrast;
    std::optional<Eigen::Vector2d> ip_right;
    if (const auto pr = rig.right->Project(*rig.right_from_left * handle.ip)) ip_right = *pr;
    if (ip_right && leaf_grey >= 0 && !first_is_leaf) {
      const auto sl_left = strip(first.left, handle.ip_img, left_bgr, exl);
      const auto sl_right = strip(first.right, *ip_right, right_bgr, exr);
      const std::vector<StereoLine> weak_lines = MatchStereoLines(rig, sl_left, sl_right, mo);
      const double sign = side == HingeSide::kLeft ? -1.0 : 1.0;
      int best = -1;
      std::optional<Cand> best_c;
      for (int k = 0; k < static_cast<int>(weak_lines.size()); ++k) {
        const auto q = gate(weak_lines[k], k);
        if (!q || q->side * sign <= 0 || q->dist < options.min_hinge_distance_m || q->dist > options.max_hinge_distance_m) continue;
        if (q->img_dist > cands[c].img_dist - 0.5) continue;  // only edges nearer to the handle
        const auto [inner, outer] = side_grey(weak_lines[k].left, handle.ip_img);
        if (std::abs(inner - leaf_grey) >= options.min_hinge_contrast) continue;  // leaf on its handle side …
        if (std::abs(outer - leaf_grey) < options.min_hinge_contrast) continue;   // … and not beyond it
        if (!best_c || q->img_dist < best_c->img_dist) {
          best = k;
          best_c = q;
        }
      }
      if (best >= 0) {
        out.lines.push_back(weak_lines[best]);
        cands.push_back(Cand{static_cast<int>(out.lines.size()) - 1, best_c->dist, best_c->side, best_c->img_dist});
        c = static_cast<int>(cands.size()) - 1;
      }
    }
  }
  const StereoLine& sl = out.lines[cands[c].idx];
  out.axis_line = cands[c].idx;
  out.axis_left = sl.left;
  out.axis_right = sl.right;
  Line3d axis = sl.line;
  if (axis.direction.dot(up) < 0) axis.direction = -axis.direction;  // pointing up (ARMAR)
  axis.point += (handle.ip - axis.point).dot(axis.direction) * axis.direction;  // at handle height
  out.axis = axis;
  out.normal_at_handle = DoorNormalAtHandle(axis, handle.ip, options.handle_standoff_m);
  if (out.normal_at_handle) {
    Eigen::Vector4d plane;
    plane << *out.normal_at_handle, -out.normal_at_handle->dot(axis.point);
    out.plane = plane;
  }
  out.ok = out.normal_at_handle.has_value();
  if (!out.ok) out.reason = "I_p lies on the axis";
  return out;
}

std::optional<Eigen::Vector3d> DoorNormalAtHandle(const Line3d& axis, const Eigen::Vector3d& ip, double standoff_m) {
  std::optional<Eigen::Vector3d> n = NormalAtHandle(axis, ip);
  for (int it = 0; it < 4 && n && standoff_m > 0; ++it) n = NormalAtHandle(axis, ip - standoff_m * (*n));
  return n;
}

namespace {
// Distance of a (undistorted) pixel from the projection of a 3D line into a pinhole camera.
struct LineReprojection {
  LineReprojection(const Eigen::Vector2d& px, double fx, double fy, double cx, double cy, const Eigen::Isometry3d& cam_from_ref)
      : px_(px), fx_(fx), fy_(fy), cx_(cx), cy_(cy), T_(cam_from_ref) {}
  template <typename T>
  bool operator()(const T* point, const T* dir, T* r) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const V3 p(point[0], point[1], point[2]), d(dir[0], dir[1], dir[2]);
    const Eigen::Matrix<T, 3, 3> R = T_.linear().cast<T>();
    const V3 t = T_.translation().cast<T>();
    const V3 a = R * (p - T(0.5) * d) + t, b = R * (p + T(0.5) * d) + t;
    const Eigen::Matrix<T, 3, 1> ha(T(fx_) * a.x() / a.z() + T(cx_), T(fy_) * a.y() / a.z() + T(cy_), T(1));
    const Eigen::Matrix<T, 3, 1> hb(T(fx_) * b.x() / b.z() + T(cx_), T(fy_) * b.y() / b.z() + T(cy_), T(1));
    const Eigen::Matrix<T, 3, 1> l = ha.cross(hb);
    r[0] = (l.x() * T(px_.x()) + l.y() * T(px_.y()) + l.z()) / sqrt(l.x() * l.x() + l.y() * l.y());
    return true;
  }
  Eigen::Vector2d px_;
  double fx_, fy_, cx_, cy_;
  Eigen::Isometry3d T_;
};

struct GaugeAnchor {
  GaugeAnchor(const Eigen::Vector3d& p0, const Eigen::Vector3d& d0) : p0_(p0), d0_(d0) {}
  template <typename T>
  bool operator()(const T* point, T* r) const {
    r[0] = T(1e3) * ((point[0] - T(p0_.x())) * T(d0_.x()) + (point[1] - T(p0_.y())) * T(d0_.y()) +
                     (point[2] - T(p0_.z())) * T(d0_.z()));
    return true;
  }
  Eigen::Vector3d p0_, d0_;
};
}  // namespace

Line3d RefineAxisOverPairs(const Rig& rig, const std::vector<AxisObservation>& observations, const Line3d& initial,
                           int max_iterations) {
  if (!rig.right || !rig.right_from_left || observations.empty()) return initial;
  double p[3] = {initial.point.x(), initial.point.y(), initial.point.z()};
  const Eigen::Vector3d d0 = initial.direction.normalized();
  double d[3] = {d0.x(), d0.y(), d0.z()};
  ceres::Problem problem;
  auto add = [&](const PinholeCamera& cam, const Eigen::Isometry3d& cam_from_ref, const LineSegment2d& s) {
    // Several samples along the segment weight long segments more.
    for (int k = 0; k <= 4; ++k) {
      const Eigen::Vector2d px = cam.UndistortPixel(s.a + (s.b - s.a) * (k / 4.0));
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LineReprojection, 1, 3, 3>(
                                   new LineReprojection(px, cam.fx, cam.fy, cam.cx, cam.cy, cam_from_ref)),
                               new ceres::HuberLoss(1.0), p, d);
    }
  };
  for (const AxisObservation& o : observations) {
    add(rig.left, o.cam_from_ref, o.left);
    add(*rig.right, (*rig.right_from_left) * o.cam_from_ref, o.right);
  }
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GaugeAnchor, 1, 3>(new GaugeAnchor(initial.point, d0)), nullptr, p);
  problem.SetManifold(d, new ceres::SphereManifold<3>());
  ceres::Solver::Options so;
  so.max_num_iterations = max_iterations;
  so.linear_solver_type = ceres::DENSE_QR;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  Line3d out;
  out.point = Eigen::Vector3d(p[0], p[1], p[2]);
  out.direction = Eigen::Vector3d(d[0], d[1], d[2]).normalized();
  if (out.direction.dot(d0) < 0) out.direction = -out.direction;
  return out;
}

}  // namespace ajar::stereo
