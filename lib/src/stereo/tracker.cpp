// ARMAR §III-B power-image handle tracker. See ajar/stereo/tracker.hpp.
#include "ajar/stereo/tracker.hpp"

#include "ajar/core/image_io.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include "ajar/stereo/geometry.hpp"

namespace ajar::stereo {

void HandleTrackerOptions::Validate() const {
  power.Validate();
  ranges.Validate();
  match.Validate();
  if (!(roi_radius_px > 0)) throw std::invalid_argument("HandleTrackerOptions.roi_radius_px must be > 0");
  if (!(roi_radius_m >= 0 && roi_growth_m_per_frame >= 0)) throw std::invalid_argument("HandleTrackerOptions.roi_radius_m/roi_growth_m_per_frame must be >= 0");
  if (!(roi_growth_px_per_frame >= 0)) throw std::invalid_argument("HandleTrackerOptions.roi_growth_px_per_frame must be >= 0");
  if (!(vertical_bar_max_tilt_rad >= 0 && vertical_bar_max_tilt_rad < 1.5)) throw std::invalid_argument("HandleTrackerOptions.vertical_bar_max_tilt_rad must be in [0, 1.5)");
  if (!(hinge_gate_height_m >= 0)) throw std::invalid_argument("HandleTrackerOptions.hinge_gate_height_m must be >= 0");
  if (!(motion_gate_radius_m >= 0 && motion_gate_speed_m_per_frame >= 0))
    throw std::invalid_argument("HandleTrackerOptions.motion_gate_radius_m/motion_gate_speed_m_per_frame must be >= 0");
  if (!(max_handle_length_m > 0 && max_handle_width_m > 0)) throw std::invalid_argument("HandleTrackerOptions.max_handle_length_m/_width_m must be > 0");
  if (!(round_below_eigen_ratio >= 1)) throw std::invalid_argument("HandleTrackerOptions.round_below_eigen_ratio must be >= 1");
  if (!(tile_radius_px >= 20)) throw std::invalid_argument("HandleTrackerOptions.tile_radius_px must be >= 20");
  if (full_search_after_frames < 0) throw std::invalid_argument("HandleTrackerOptions.full_search_after_frames must be >= 0");
  if (!(tile_step_fraction > 0 && tile_step_fraction <= 2)) throw std::invalid_argument("HandleTrackerOptions.tile_step_fraction must be in (0, 2]");
  if (lost_after_frames < 1) throw std::invalid_argument("HandleTrackerOptions.lost_after_frames must be >= 1");
  if (!(velocity_damping >= 0 && velocity_damping <= 1)) throw std::invalid_argument("HandleTrackerOptions.velocity_damping must be in [0, 1]");
  if (hinge_rate_window_frames < 2) throw std::invalid_argument("HandleTrackerOptions.hinge_rate_window_frames must be >= 2");
  if (hinge_rate_max_span_frames < 0) throw std::invalid_argument("HandleTrackerOptions.hinge_rate_max_span_frames must be >= 0");
  if (hinge_min_measurements < 2) throw std::invalid_argument("HandleTrackerOptions.hinge_min_measurements must be >= 2");
  if (!(hinge_max_fit_residual_m > 0 && std::isfinite(hinge_max_fit_residual_m)))
    throw std::invalid_argument("HandleTrackerOptions.hinge_max_fit_residual_m must be > 0");
  if (!(hinge_max_radius_change_m > 0 && std::isfinite(hinge_max_radius_change_m)))
    throw std::invalid_argument("HandleTrackerOptions.hinge_max_radius_change_m must be > 0");
  if (!(hinge_max_rate_rad_per_frame > 0 && std::isfinite(hinge_max_rate_rad_per_frame)))
    throw std::invalid_argument("HandleTrackerOptions.hinge_max_rate_rad_per_frame must be > 0");
  if (!(gamma_r_img.norm() > 0)) throw std::invalid_argument("HandleTrackerOptions.gamma_r_img must be non-zero");
  if (midpoint_offset_m && !(*midpoint_offset_m >= 0)) throw std::invalid_argument("HandleTrackerOptions.midpoint_offset_m must be >= 0");
  if (learn_frames < 1) throw std::invalid_argument("HandleTrackerOptions.learn_frames must be >= 1");
  if (!(measured_sigma_m > 0 && measured_sigma_rad > 0)) throw std::invalid_argument("HandleTrackerOptions.measured_sigma_m/_rad must be > 0");
  if (!(pixel_sigma_px >= 0 && std::isfinite(pixel_sigma_px))) throw std::invalid_argument("HandleTrackerOptions.pixel_sigma_px must be >= 0");
  if (!(sigma_growth_m_per_frame >= 0 && sigma_growth_rad_per_frame >= 0)) throw std::invalid_argument("HandleTrackerOptions.sigma_growth_* must be >= 0");
  if (!(reacquire_area_factor == 0 || reacquire_area_factor >= 1)) throw std::invalid_argument("HandleTrackerOptions.reacquire_area_factor must be 0 or >= 1");
  if (!(reacquire_colour_dist >= 0)) throw std::invalid_argument("HandleTrackerOptions.reacquire_colour_dist must be >= 0");
  if (!(learn_area_factor == 0 || learn_area_factor >= 1)) throw std::invalid_argument("HandleTrackerOptions.learn_area_factor must be 0 or >= 1");
  if (!(learn_colour_dist >= 0)) throw std::invalid_argument("HandleTrackerOptions.learn_colour_dist must be >= 0");
  if (!(max_image_axis_change_rad >= 0 && image_axis_growth_rad_per_frame >= 0 && image_axis_min_eigen_ratio >= 1))
    throw std::invalid_argument(
        "HandleTrackerOptions.max_image_axis_change_rad and image_axis_growth_rad_per_frame must be >= 0, image_axis_min_eigen_ratio >= 1");
  if (!(pair_retry_threshold_factor >= 1 && std::isfinite(pair_retry_threshold_factor)) || pair_retry_steps < 0)
    throw std::invalid_argument("HandleTrackerOptions.pair_retry_threshold_factor must be >= 1 and pair_retry_steps >= 0");
  if (vertical_row_disparity_min_rows < 3 || !(vertical_row_disparity_min_t >= 0) || !(vertical_row_disparity_min_change_px >= 0))
    throw std::invalid_argument(
        "HandleTrackerOptions.vertical_row_disparity_min_rows must be >= 3, vertical_row_disparity_min_t and _min_change_px >= 0");
  if (learn_relearn_frames < 0) throw std::invalid_argument("HandleTrackerOptions.learn_relearn_frames must be >= 0");
  if (!(shape_sigma_factor >= 0 && std::isfinite(shape_sigma_factor))) throw std::invalid_argument("HandleTrackerOptions.shape_sigma_factor must be >= 0");
  if (!(reacquire_gate_max_axis_change_rad >= 0)) throw std::invalid_argument("HandleTrackerOptions.reacquire_gate_max_axis_change_rad must be >= 0");
  if (!(gated_axial_length_fraction >= 0 && std::isfinite(gated_axial_length_fraction) && gated_sigma_m >= 0 && std::isfinite(gated_sigma_m)))
    throw std::invalid_argument("HandleTrackerOptions.gated_axial_length_fraction and gated_sigma_m must be >= 0");
  if (!(reacquire_gate_max_length_change >= 0)) throw std::invalid_argument("HandleTrackerOptions.reacquire_gate_max_length_change must be >= 0");
  if (!(predicted_gate_chi2 > 0 && std::isfinite(predicted_gate_chi2))) throw std::invalid_argument("HandleTrackerOptions.predicted_gate_chi2 must be > 0");
  if (!(predicted_gate_sigma_m >= 0 && std::isfinite(predicted_gate_sigma_m))) throw std::invalid_argument("HandleTrackerOptions.predicted_gate_sigma_m must be >= 0");
  if (!(predicted_gate_max_sigma_m >= 0 && std::isfinite(predicted_gate_max_sigma_m))) throw std::invalid_argument("HandleTrackerOptions.predicted_gate_max_sigma_m must be >= 0");
  if (!(predicted_gate_area_factor == 0 || predicted_gate_area_factor >= 1)) throw std::invalid_argument("HandleTrackerOptions.predicted_gate_area_factor must be 0 or >= 1");
  if (!(predicted_gate_tile_radius_px == 0 || predicted_gate_tile_radius_px >= 20)) throw std::invalid_argument("HandleTrackerOptions.predicted_gate_tile_radius_px must be 0 or >= 20");
  if (!(reacquire_chroma_dist >= 0 && chroma_min_sum >= 0)) throw std::invalid_argument("HandleTrackerOptions.reacquire_chroma_dist and chroma_min_sum must be >= 0");
  if (!(predicted_gate_colour_dist >= 0)) throw std::invalid_argument("HandleTrackerOptions.predicted_gate_colour_dist must be >= 0");
  if (!(reacquire_gate_chroma >= 0)) throw std::invalid_argument("HandleTrackerOptions.reacquire_gate_chroma must be >= 0");
  if (!(reacquire_gate_chroma_reject >= 0)) throw std::invalid_argument("HandleTrackerOptions.reacquire_gate_chroma_reject must be >= 0");
  if (!(max_length_factor == 0 || max_length_factor >= 1)) throw std::invalid_argument("HandleTrackerOptions.max_length_factor must be 0 or >= 1");
  if (!(reacquire_gate_contrast_fraction >= 0 && reacquire_gate_contrast_fraction <= 1))
    throw std::invalid_argument("HandleTrackerOptions.reacquire_gate_contrast_fraction must be in [0, 1]");
  if (!(reacquire_gate_spread_factor >= 0 && reacquire_gate_min_levels > 0))
    throw std::invalid_argument("HandleTrackerOptions.reacquire_gate_spread_factor must be >= 0 and reacquire_gate_min_levels > 0");
  if (!(area_disparity_range_px >= 1 && area_disparity_range_px <= 200))
    throw std::invalid_argument("HandleTrackerOptions.area_disparity_range_px must be in [1, 200]");
}

Eigen::Matrix<double, 6, 6> HandleTrack::Covariance() const {
  Eigen::Matrix<double, 6, 6> c = Eigen::Matrix<double, 6, 6>::Zero();
  c.diagonal() << sigma_m * sigma_m, sigma_m * sigma_m, sigma_m * sigma_m, sigma_rad * sigma_rad, sigma_rad * sigma_rad,
      sigma_rad * sigma_rad;
  if (position_covariance.trace() > 0) c.topLeftCorner<3, 3>() = position_covariance;
  return c;
}

namespace {
// SAD matching of an 11×11 grey patch around `left_px` along the (horizontal) row of `guess_px`
// in the right image, ±8 px around the guess; sub-pixel by a parabola through the minimum.
std::optional<Eigen::Vector2d> MatchAlongEpipolar(const cv::Mat& left, const cv::Mat& right, const Eigen::Vector2d& left_px,
                                                  const Eigen::Vector2d& guess_px) {
  constexpr int r = 5, range = 8;
  const int lx = cvRound(left_px.x()), ly = cvRound(left_px.y());
  const int gx = cvRound(guess_px.x()), gy = cvRound(guess_px.y());
  if (lx - r < 0 || ly - r < 0 || lx + r >= left.cols || ly + r >= left.rows) return std::nullopt;
  if (gy - r < 0 || gy + r >= right.rows || gx - range - r < 0 || gx + range + r >= right.cols) return std::nullopt;
  auto grey = [](const cv::Mat& m, int x, int y) {
    const uchar* p = m.ptr<uchar>(y) + 3 * x;
    return static_cast<int>(p[0]) + p[1] + p[2];
  };
  std::vector<double> cost(2 * range + 1);
  for (int k = -range; k <= range; ++k) {
    double c = 0;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) c += std::abs(grey(left, lx + dx, ly + dy) - grey(right, gx + k + dx, gy + dy));
    cost[k + range] = c;
  }
  const int best = static_cast<int>(std::min_element(cost.begin(), cost.end()) - cost.begin());
  if (best == 0 || best == 2 * range) return std::nullopt;  // minimum at the border: no match
  const double a = cost[best - 1], b = cost[best], c = cost[best + 1];
  const double den = a - 2 * b + c;
  const double off = den > 0 ? 0.5 * (a - c) / den : 0.0;
  // Keep the left pixel's fractional offset relative to the patch centre.
  return Eigen::Vector2d(gx + (best - range) + off + (left_px.x() - lx), left_px.y() + (gy - ly) * 0.0 + (guess_px.y() - left_px.y()));
}

/// Calls f(x, y, s) for each pixel of `im` within `half_width` of the line through a–b whose
/// projection s on it (pixels from a) lies in [s0, s1] and whose colour distance from `background`
/// is above `threshold`: the blob's segmentation (FindPowerBlobs, kRobust) re-read along its axis.
/// Nothing when a and b coincide.
template <typename F>
void ForEachSegmentedPixelNear(const cv::Mat& im, const Eigen::Vector2d& a, const Eigen::Vector2d& b, double half_width, double s0,
                               double s1, const Eigen::Vector3d& background, double threshold, const F& f) {
  const double len = (b - a).norm();
  if (len < 1e-6) return;
  const Eigen::Vector2d e = (b - a) / len;
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - half_width)));
  const int x1 = std::min(im.cols - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + half_width)));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - half_width)));
  const int y1 = std::min(im.rows - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + half_width)));
  const double thr2 = threshold * threshold;
  for (int y = y0; y <= y1; ++y) {
    const uchar* p = im.ptr<uchar>(y);
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector2d q = Eigen::Vector2d(x, y) - a;
      const double s = q.dot(e);
      if (s < s0 || s > s1 || std::abs(q.x() * e.y() - q.y() * e.x()) > half_width) continue;
      const double db = p[3 * x] - background.x(), dg = p[3 * x + 1] - background.y(), dr = p[3 * x + 2] - background.z();
      if (db * db + dg * dg + dr * dr <= thr2) continue;
      f(x, y, s);
    }
  }
}

/// Area disparity of one part of the left blob (HandleTrackerOptions::area_disparity): the pixels
/// within `half_width` of the segment a–b (pixels), whose colour distance from `background` is
/// above `threshold` and whose projection on the segment lies in [s0, s1] (pixels from a), are
/// compared (mean absolute grey difference) with the right image shifted along the rows by
/// dy (rounded) and by each integer disparity in guess ± range; sub-pixel by a parabola through
/// the minimum. `left` may be either view and `right` the other (then the shift is right→left).
/// Returns (disparity, mean projection s of the pixels used, pixel count, the minimum mean
/// absolute difference), nullopt with fewer than 8 pixels or a minimum at the border of the range.
std::optional<std::array<double, 4>> PartDisparity(const cv::Mat& left, const cv::Mat& right, const Eigen::Vector2d& a,
                                                      const Eigen::Vector2d& b, double half_width, const Eigen::Vector3d& background,
                                                      double threshold, double s0, double s1, double guess, double dy, int range) {
  std::vector<cv::Point> px;
  double s_sum = 0;
  ForEachSegmentedPixelNear(left, a, b, half_width, s0, s1, background, threshold, [&](int x, int y, double s) {
    px.emplace_back(x, y);
    s_sum += s;
  });
  if (px.size() < 8) return std::nullopt;
  const int g = cvRound(guess), iy = cvRound(dy);
  std::vector<double> cost(2 * range + 1, std::numeric_limits<double>::infinity());
  for (int k = -range; k <= range; ++k) {
    double c = 0;
    int n = 0;
    for (const cv::Point& q : px) {
      const int rx = q.x + g + k, ry = q.y + iy;
      if (rx < 0 || ry < 0 || rx >= right.cols || ry >= right.rows) continue;
      const uchar* l = left.ptr<uchar>(q.y) + 3 * q.x;
      const uchar* r = right.ptr<uchar>(ry) + 3 * rx;
      c += std::abs((static_cast<int>(l[0]) + l[1] + l[2]) - (static_cast<int>(r[0]) + r[1] + r[2]));
      ++n;
    }
    if (n >= static_cast<int>(px.size()) / 2) cost[k + range] = c / n;
  }
  const int best = static_cast<int>(std::min_element(cost.begin(), cost.end()) - cost.begin());
  if (best == 0 || best == 2 * range || !std::isfinite(cost[best - 1]) || !std::isfinite(cost[best + 1])) return std::nullopt;
  const double ca = cost[best - 1], cb = cost[best], cc = cost[best + 1];
  const double den = ca - 2 * cb + cc;
  const double off = den > 0 ? 0.5 * (ca - cc) / den : 0.0;
  return std::array<double, 4>{g + (best - range) + off, s_sum / px.size(), static_cast<double>(px.size()), cb};
}

/// Row-wise disparity of a blob across the rows (HandleTrackerOptions::vertical_row_disparity):
/// in each image row crossed by both the left segment la–lb and the right segment ra–rb, the mean
/// column of the pixels within `half_width` of the segment whose colour distance from
/// `background` is above `threshold` (the same segmentation in both views), and the right-minus-
/// left difference of the two means; least squares δ(y) = c0 + c1·y over the rows (inverse depth
/// is affine along the image of a 3D line, so is the disparity; a row-aligned rig). Returns
/// (c0, c1, the standard error of c1 from the residuals), nullopt with fewer than `min_rows` rows
/// holding pixels in both views.
std::optional<Eigen::Vector3d> RowDisparityLine(const cv::Mat& left, const cv::Mat& right, const Eigen::Vector2d& la,
                                                const Eigen::Vector2d& lb, const Eigen::Vector2d& ra, const Eigen::Vector2d& rb,
                                                double half_width, const Eigen::Vector3d& background, double threshold, int min_rows) {
  // Per row y0..y1: the mean column of the segmented pixels near the segment a–b, NaN where none.
  auto row_means = [&](const cv::Mat& im, const Eigen::Vector2d& a, const Eigen::Vector2d& b, int y0, int y1) {
    std::vector<double> sum(y1 - y0 + 1, 0.0), n(y1 - y0 + 1, 0.0);
    ForEachSegmentedPixelNear(im, a, b, half_width, -half_width, (b - a).norm() + half_width, background, threshold,
                              [&](int x, int y, double) {
                                if (y < y0 || y > y1) return;
                                sum[y - y0] += x;
                                n[y - y0] += 1;
                              });
    std::vector<double> mean(y1 - y0 + 1, std::numeric_limits<double>::quiet_NaN());
    for (size_t k = 0; k < mean.size(); ++k)
      if (n[k] > 0) mean[k] = sum[k] / n[k];
    return mean;
  };
  const int y0 = static_cast<int>(std::ceil(std::max(std::min(la.y(), lb.y()), std::min(ra.y(), rb.y()))));
  const int y1 = static_cast<int>(std::floor(std::min(std::max(la.y(), lb.y()), std::max(ra.y(), rb.y()))));
  if (y1 - y0 + 1 < min_rows) return std::nullopt;
  const std::vector<double> ml = row_means(left, la, lb, y0, y1), mr = row_means(right, ra, rb, y0, y1);
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector2d> obs;  // (row, right − left)
  for (int y = y0; y <= y1; ++y) {
    const double l = ml[y - y0], r = mr[y - y0];
    if (!std::isfinite(l) || !std::isfinite(r)) continue;
    const Eigen::Vector2d h(1.0, y);
    A += h * h.transpose();
    rhs += h * (r - l);
    obs.emplace_back(y, r - l);
  }
  const int rows = static_cast<int>(obs.size());
  if (rows < std::max(3, min_rows) || std::abs(A.determinant()) < 1e-9) return std::nullopt;
  const Eigen::Vector2d c = A.ldlt().solve(rhs);
  double ss = 0;
  for (const Eigen::Vector2d& o : obs) ss += std::pow(o.y() - c(0) - c(1) * o.x(), 2);
  const double var_c1 = ss / (rows - 2) * A.inverse()(1, 1);  // least-squares standard error
  return Eigen::Vector3d(c(0), c(1), std::sqrt(std::max(0.0, var_c1)));
}

/// Σ_k J_k J_kᵀ over the first `n` of the four end pixels (both coordinates each), J_k the central
/// difference (step 0.25 px) of the 3D point `f` makes of them; nullopt when `f` fails at a step.
/// Times σ_px², it is the first-order covariance of f for independent pixel noise.
template <typename F>
std::optional<Eigen::Matrix3d> PixelJacobianOuter(const std::array<Eigen::Vector2d, 4>& px, int n, const F& f) {
  const double h = 0.25;  // px, central differences
  Eigen::Matrix3d jjt = Eigen::Matrix3d::Zero();
  for (int k = 0; k < n; ++k) {
    for (int c = 0; c < 2; ++c) {
      std::array<Eigen::Vector2d, 4> a = px, b = px;
      a[k][c] += h;
      b[k][c] -= h;
      const auto pa = f(a), pb = f(b);
      if (!pa || !pb) return std::nullopt;
      const Eigen::Vector3d j = (*pa - *pb) / (2 * h);
      jjt += j * j.transpose();
    }
  }
  return jjt;
}
// The upper median (element size/2 after a partial sort) of a non-empty sample.
double UpperMedian(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The per-channel upper median of the `colour` members of a non-empty sample.
template <class T>
Eigen::Vector3d ColourMedian(const std::vector<T>& items) {
  Eigen::Vector3d med;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> v;
    v.reserve(items.size());
    for (const T& q : items) v.push_back(q.colour[c]);
    med[c] = UpperMedian(std::move(v));
  }
  return med;
}

// Whether point p lies on blob q: within half its length along its main axis and 2 σ2 + 2 px across.
bool BlobHolds(const PowerBlob& q, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - q.centroid;
  return std::abs(d.dot(q.main_axis)) <= 0.5 * (q.end_plus - q.end_minus).norm() &&
         std::abs(d.dot(Eigen::Vector2d(-q.main_axis.y(), q.main_axis.x()))) <= 2.0 * q.sigma2_px + 2.0;
}

// The circle a tracker started at `box` searches first (HandleTracker::InitBox).
SearchRegion StartRegion(const Box2d& box, double roi_radius_px) {
  return SearchRegion{box.Centre(), 0.5 * std::hypot(box.w, box.h) + roi_radius_px};
}

}  // namespace

struct HandleTracker::Measurement {
  Eigen::Vector2d ip_img, other_img, centre_img;
  double half_length_px = 0, area_px = 0;
  Eigen::Vector3d colour = Eigen::Vector3d::Zero();
  double colour_spread = 0;
  Eigen::Vector2d main_axis_img = Eigen::Vector2d::UnitX();  // the blob's image main axis (unit, sign arbitrary)
  double eigen_ratio = 1;                                     // the blob's σ1/σ2
  bool gated = false;  // from the colour-gated segmentation
  bool loose = false;  // from the prediction-gated pass
  double d2 = -1;      // squared Mahalanobis distance of the pair's centroid from the prediction (-1: not computed)
  std::optional<Eigen::Vector3d> centre3d;  // triangulated blob-pair centroid
  std::optional<Eigen::Vector2d> ip_img_right, other_img_right;
  std::optional<Eigen::Vector3d> ip, other;
  double other_radius_m = 0, other_radius_px = 0;
  bool rim_corrected = false;  // m.other moved from the silhouette end onto the bar's axis
  double rim_radius_m = 0;     // the radius used for it
  int rim_side = 0;            // sign(v·a) of it, kept for the covariance's derivatives
  double length_raw_m = 0;     // |far end − I_p| of the silhouette ends (before the rim correction)

  /// The left-image fields from the chosen blob and its interest point (mono and stereo paths).
  void SetLeftImage(const PowerBlob& blob, const InterestPoint& ip_left) {
    ip_img = ip_left.ip_px;
    other_img = ip_left.other_px;
    centre_img = blob.centroid;
    half_length_px = 0.5 * (ip_left.other_px - ip_left.ip_px).norm();
    area_px = blob.area_px;
    colour = blob.mean_bgr;
    colour_spread = blob.colour_spread;
    main_axis_img = blob.main_axis;
    eigen_ratio = blob.eigen_ratio;
  }
};

void SetHandleKind(HandleTrackerOptions& options, const std::string& kind) {
  if (kind != "lever" && kind != "bar" && kind != "knob" && kind != "any")
    throw std::invalid_argument("handle kind '" + kind + "': expected lever, bar, knob or any");
  const BlobRanges defaults;
  options.knob = kind == "knob";
  // A bar pull lies along the door face: it does not point at the camera, and a hand over part
  // of it tilts the row-wise disparity line (vertical_row_disparity).
  options.vertical_row_disparity = kind != "bar";
  if (kind == "lever" || kind == "bar") {
    options.ranges.min_eigen_ratio = defaults.min_eigen_ratio;
    options.ranges.max_eigen_ratio = defaults.max_eigen_ratio;
  } else if (kind == "knob") {
    options.ranges.min_eigen_ratio = 1.0;
    options.ranges.max_eigen_ratio = 5.0;
  } else {  // any
    options.ranges.min_eigen_ratio = 1.0;
    options.ranges.max_eigen_ratio = defaults.max_eigen_ratio;
  }
}

std::optional<std::string> HandleKindFromBox(const cv::Mat& left_bgr, const Box2d& box, const HandleTrackerOptions& options,
                                             double knob_max_eigen_ratio) {
  if (left_bgr.type() != CV_8UC3) throw std::invalid_argument("HandleKindFromBox: the image must be CV_8UC3");
  HandleTrackerOptions any = options;
  SetHandleKind(any, "any");
  const SearchRegion region = StartRegion(box, options.roi_radius_px);
  const Eigen::Vector3d bg = MedianColour(left_bgr, SearchRegionRect(left_bgr, region));
  const PowerBlob* best = nullptr;
  const std::vector<PowerBlob> blobs = FindPowerBlobs(left_bgr, region, any.power, any.ranges, bg);
  for (const PowerBlob& b : blobs)
    if (b.accepted && (!best || (b.centroid - region.centre_px).norm() < (best->centroid - region.centre_px).norm())) best = &b;
  if (!best) return std::nullopt;
  return best->eigen_ratio < knob_max_eigen_ratio ? "knob" : "lever";
}

HandleTracker::HandleTracker(Rig rig, HandleTrackerOptions options) : rig_(std::move(rig)), options_(std::move(options)) {
  options_.Validate();
  rig_.Validate();
  options_.gamma_r_img.normalize();
  stereo_ = rig_.right.has_value() && rig_.right_from_left.has_value();
  if (options_.midpoint_offset_m) learned_offset_m_ = options_.midpoint_offset_m;
}

void HandleTracker::InitAt(const Eigen::Vector2d& ip_img) {
  Reset();
  init_region_ = SearchRegion{ip_img, options_.roi_radius_px * 2.5};
}

void HandleTracker::InitBox(const Box2d& box) {
  Reset();
  init_region_ = StartRegion(box, options_.roi_radius_px);
}

void HandleTracker::Reset() {
  initialised_ = false;
  init_region_.reset();
  vel_img_.setZero();
  vel_3d_.setZero();
  vel_3d_valid_ = false;
  cov_mp_.setZero();
  centre_offset_.reset();
  last_centre3d_.reset();
  ip_.reset();
  mp_.reset();
  axis_.reset();
  unmeasured_ = 0;
  hinge_axis_.reset();
  hinge_this_frame_.reset();
  frame_ = 0;
  measured_mps_.clear();
  last_.reset();
  lengths_m_.clear();
  raw_lengths_m_.clear();
  radii_m_.clear();
  learned_length_m_.reset();
  learned_radius_m_.reset();
  window_.clear();
  learned_offset_m_ = options_.midpoint_offset_m;
  learned_area_px_ = 0;
  learned_colour_.reset();
  last_axis_img_.reset();
  axis_img_frame_ = 0;
  last_not_fragment_ = true;
  learned_spread_ = 0;
  unlike_run_.clear();
}

void HandleTracker::SetGammaR(const Eigen::Vector2d& gamma_r_img) {
  if (!(gamma_r_img.norm() > 0)) throw std::invalid_argument("HandleTracker::SetGammaR: Γ_R must be non-zero");
  options_.gamma_r_img = gamma_r_img.normalized();
}

std::optional<double> HandleTracker::midpoint_offset_m() const { return learned_offset_m_; }

void HandleTracker::SetHingeAxis(const Line3d& axis) {
  if (!axis.point.allFinite() || !axis.direction.allFinite() || !(axis.direction.norm() > 1e-9))
    throw std::invalid_argument("HandleTracker::SetHingeAxis: the axis needs a finite point and a non-zero direction");
  hinge_axis_ = Line3d{axis.point, axis.direction.normalized()};
}

std::optional<Eigen::Isometry3d> HandleTracker::HingeMotion(int frames_ahead) const {
  if (!options_.hinge_prediction || !hinge_axis_ || !last_ || !last_->mp || measured_mps_.size() < 2) return std::nullopt;
  const Eigen::Vector3d p = hinge_axis_->point, d = hinge_axis_->direction;
  // A basis of the plane normal to the axis; angles about the axis in it.
  const Eigen::Vector3d u = d.unitOrthogonal(), w = d.cross(u);
  const int last_frame = measured_mps_.back().first;
  std::vector<double> f, th;
  double rmin = std::numeric_limits<double>::infinity(), rmax = -rmin;
  // The window's measurements; after a gap, at least hinge_min_measurements of the recent ones
  // (within hinge_rate_max_span_frames), so a single measurement after a cover keeps the turn.
  int from_frame = last_frame - options_.hinge_rate_window_frames;
  const int in_window = static_cast<int>(std::count_if(measured_mps_.begin(), measured_mps_.end(), [&](const auto& e) { return e.first >= from_frame; }));
  if (in_window < options_.hinge_min_measurements && static_cast<int>(measured_mps_.size()) >= options_.hinge_min_measurements) {
    const int kth = measured_mps_[measured_mps_.size() - options_.hinge_min_measurements].first;
    if (kth >= last_frame - options_.hinge_rate_max_span_frames) from_frame = std::min(from_frame, kth);
  }
  for (const auto& [frame, mp] : measured_mps_) {
    if (frame < from_frame) continue;
    const Eigen::Vector3d r = (mp - p) - (mp - p).dot(d) * d;
    const double rn = r.norm();
    if (!(rn > 1e-3)) return std::nullopt;  // on the axis: no angle
    rmin = std::min(rmin, rn);
    rmax = std::max(rmax, rn);
    double a = std::atan2(r.dot(w), r.dot(u));
    if (!th.empty()) a = th.back() + std::remainder(a - th.back(), 2.0 * M_PI);  // unwrap
    f.push_back(frame);
    th.push_back(a);
  }
  if (static_cast<int>(f.size()) < options_.hinge_min_measurements || rmax - rmin > options_.hinge_max_radius_change_m)
    return std::nullopt;
  // Least-squares slope of angle over frame number.
  double fm = 0, tm = 0;
  for (size_t i = 0; i < f.size(); ++i) fm += f[i], tm += th[i];
  fm /= f.size();
  tm /= f.size();
  double sff = 0, sft = 0;
  for (size_t i = 0; i < f.size(); ++i) sff += (f[i] - fm) * (f[i] - fm), sft += (f[i] - fm) * (th[i] - tm);
  if (!(sff > 0)) return std::nullopt;
  // Not a steady turn (a wrong measurement in the window, a jerk): the linear prediction instead.
  const double slope = sft / sff;
  double ss = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const double e = th[i] - (tm + slope * (f[i] - fm));
    ss += e * e;
  }
  if (std::sqrt(ss / f.size()) * 0.5 * (rmin + rmax) > options_.hinge_max_fit_residual_m) return std::nullopt;
  const double lim = options_.hinge_max_rate_rad_per_frame;
  const double omega = std::clamp(slope, -lim, lim);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(omega * frames_ahead, d).toRotationMatrix();
  T.translation() = p - T.linear() * p;
  return T;
}

Eigen::Vector2d HandleTracker::ImageShift(const Eigen::Isometry3d& motion, const Eigen::Vector3d& point) const {
  const auto a = rig_.left.Project(point);
  const auto b = rig_.left.Project(motion * point);
  return a && b ? Eigen::Vector2d(*b - *a) : Eigen::Vector2d::Zero();
}

Eigen::Vector3d HandleTracker::MidpointFromEnds(const Eigen::Vector3d& ip, const Eigen::Vector3d& other, double offset_m,
                                                bool* vertical, double other_radius_m) const {
  const Eigen::Vector3d axis = (other - ip).normalized();
  const Eigen::Vector3d up = -rig_.gravity_in_camera.normalized();
  const bool v = std::abs(axis.dot(up)) > std::cos(options_.vertical_bar_max_tilt_rad);
  if (vertical) *vertical = v;
  // A vertical bar pull: M_p is the midpoint of its two ends (no I_p, no Γ_R end).
  const Eigen::Vector3d mp = v ? Eigen::Vector3d(0.5 * (ip + other))
                           : options_.midpoint_from_far_end ? Eigen::Vector3d(other - offset_m * axis)
                                                            : Eigen::Vector3d(ip + offset_m * axis);
  if (options_.knob && options_.knob_centre_model && other_radius_m > 0 && other.norm() > 1e-6) {
    // The knob's centre (HandleTrackerOptions::knob_centre_model): on the ray through the point r
    // back from the silhouette's extreme across the viewing ray, at the range of `mp`.
    const Eigen::Vector3d ray = other.normalized();
    const Eigen::Vector3d u = axis - axis.dot(ray) * ray;
    if (u.norm() > 1e-6) {
      const Eigen::Vector3d dir = (other - other_radius_m * u.normalized()).normalized();
      return mp.dot(dir) * dir;
    }
  }
  return mp;
}

Eigen::Vector3d HandleTracker::MidBaseline() const {
  if (!rig_.right_from_left) return Eigen::Vector3d::Zero();
  return 0.5 * (rig_.right_from_left->inverse().translation());  // left centre = origin
}

std::optional<double> HandleTracker::PredictionD2(const Eigen::Vector3d& centroid, bool centroid_offset) const {
  if (!stereo_ || !initialised_ || !mp_ || !centre_offset_ || !(cov_mp_.trace() > 0)) return std::nullopt;
  // This frame's prediction (as the predict step of Update makes it): damped velocity, covariance
  // grown over the frames since the last measurement, capped (predicted_gate_max_sigma_m).
  Eigen::Vector3d pred;
  if (hinge_this_frame_) {
    pred = *hinge_this_frame_ * *last_->mp;
    if (centroid_offset) pred += hinge_this_frame_->linear() * *centre_offset_;
  } else {
    pred = *mp_ + options_.velocity_damping * vel_3d_;
    if (centroid_offset) pred += *centre_offset_;
  }
  const double g = options_.sigma_growth_m_per_frame * (unmeasured_ + 1), sc = options_.predicted_gate_sigma_m;
  Eigen::Matrix3d P = cov_mp_ + g * g * Eigen::Matrix3d::Identity();
  if (const double smax = options_.predicted_gate_max_sigma_m; smax > 0) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(P);
    const Eigen::Vector3d ev = es.eigenvalues().cwiseMin(smax * smax);
    P = es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
  }
  P += sc * sc * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d e = centroid - pred;
  return e.dot(P.ldlt().solve(e));
}

std::optional<HandleTracker::Measurement> HandleTracker::Measure(const cv::Mat& left, const cv::Mat& right,
                                                                 const SearchRegion& region, bool whole_image,
                                                                 HandleTrack& out, const std::optional<ColourGate>& gate,
                                                                 bool loose) {
  out.searched = whole_image ? SearchRegion{} : region;
  BlobRanges ranges = options_.ranges;
  if (loose && options_.predicted_gate_image_border) ranges.image_border_is_rim = false;
  const double area_factor = loose ? options_.predicted_gate_area_factor : options_.reacquire_area_factor;
  const double colour_dist = loose ? options_.predicted_gate_colour_dist : options_.reacquire_colour_dist;
  const bool check_prediction = options_.predicted_gate && (loose || options_.predicted_gate_all_passes);
  bool inconsistent = false;  // a pair was dropped by the prediction gate
  bool too_far = false;       // a pair was dropped by the motion bound
  // Motion bound (HandleTrackerOptions::motion_gate_radius_m): frames since the last measurement = unmeasured_ + 1.
  const double motion_bound_m = options_.motion_gate_radius_m + options_.motion_gate_speed_m_per_frame * (unmeasured_ + 1);
  const bool check_motion = options_.motion_gate_radius_m > 0 && initialised_ && last_centre3d_.has_value();
  // Hinge height gate (HandleTrackerOptions::hinge_gate_height_m): heights along the door axis.
  const bool check_height = options_.hinge_gate_height_m > 0 && hinge_axis_ && initialised_ && last_centre3d_.has_value();
  auto height = [&](const Eigen::Vector3d& x) { return (x - hinge_axis_->point).dot(hinge_axis_->direction); };
  const double last_height = check_height ? height(*last_centre3d_) : 0.0;
  bool off_height = false;  // a pair was dropped by the height gate
  // Candidate left blobs, each with the region it was segmented in (its background colour and
  // threshold are reused for the right image, so both views are segmented alike).
  struct Cand {
    int blob;  // index into out.left_blobs
    SearchRegion region;
    Eigen::Vector3d background;
    double threshold;
  };
  std::vector<Cand> cands;
  const size_t first_blob = out.left_blobs.size();
  // Once the handle's appearance is learned, a candidate must resemble it in area and mean colour
  // (a door edge or the escutcheon must not take over after an occlusion).
  int unlike_area = 0, unlike_colour = 0, unlike_axis = 0;  // blobs within the ranges but unlike the learned appearance
  // Image-axis continuity (HandleTrackerOptions::max_image_axis_change_rad): off once the bound reaches 90°.
  // The frames since the reference axis's measurement (= unmeasured_ when every measurement sets it).
  const int axis_age = options_.fragment_keeps_references ? std::max(0, frame_ - axis_img_frame_ - 1) : unmeasured_;
  const double axis_bound_rad = options_.max_image_axis_change_rad + options_.image_axis_growth_rad_per_frame * axis_age;
  const double min_axis_cos = axis_bound_rad < 0.5 * M_PI ? std::cos(axis_bound_rad) : 0.0;
  // Why a blob is not a candidate (kNone: it is one); `plausible` counts the appearance reasons.
  enum class Unlike { kNone, kRanges, kAxis, kArea, kColour };
  auto unlike = [&](const PowerBlob& b) {
    if (!b.accepted) return Unlike::kRanges;
    if (initialised_ && last_axis_img_ && options_.max_image_axis_change_rad > 0 && b.eigen_ratio >= options_.image_axis_min_eigen_ratio &&
        std::abs(b.main_axis.dot(*last_axis_img_)) < min_axis_cos) {
      return Unlike::kAxis;
    }
    if (initialised_ && learned_area_px_ > 0 && area_factor > 0) {
      const double r = std::max(b.area_px, learned_area_px_) / std::max(1.0, std::min(b.area_px, learned_area_px_));
      if (r > area_factor) {
        return Unlike::kArea;
      }
    }
    const bool chroma_gated = gate && gate->chroma_max > 0;  // shading-invariant pass: chromaticity only
    if (initialised_ && learned_colour_ && colour_dist > 0 && !chroma_gated && (b.mean_bgr - *learned_colour_).norm() > colour_dist) {
      return Unlike::kColour;
    }
    if (initialised_ && learned_colour_ && options_.reacquire_chroma_dist > 0) {
      const double sb = b.mean_bgr.sum(), sl = learned_colour_->sum();
      if (sb >= options_.chroma_min_sum && sl >= options_.chroma_min_sum &&
          (b.mean_bgr / sb - *learned_colour_ / sl).norm() > options_.reacquire_chroma_dist) {
        return Unlike::kColour;
      }
    }
    return Unlike::kNone;
  };
  auto plausible = [&](const PowerBlob& b) {
    const Unlike why = unlike(b);
    unlike_axis += why == Unlike::kAxis;
    unlike_area += why == Unlike::kArea;
    unlike_colour += why == Unlike::kColour;
    return why == Unlike::kNone;
  };
  // A blob cut by its searched circle, segmented again around its own centroid with the same
  // background and threshold (HandleTrackerOptions::recentre_cut_blobs): the whole blob there, or
  // the cut one when that is cut too (or gone).
  auto recentre = [&](const cv::Mat& img, const PowerBlob& b, const SearchRegion& r, const Eigen::Vector3d& bg,
                      double thr) -> std::pair<PowerBlob, SearchRegion> {
    if (!options_.recentre_cut_blobs || !b.accepted || b.circle_rim_px <= 0 || !(r.radius_px > 0)) return {b, r};
    const SearchRegion r2{b.centroid, std::max(r.radius_px, 1.3 * (half_length_px_ + 10.0))};
    const PowerBlob* whole = nullptr;
    const std::vector<PowerBlob> again = FindPowerBlobs(img, r2, options_.power, ranges, bg, thr, nullptr, gate);
    for (const PowerBlob& q : again)
      if (q.accepted && q.circle_rim_px == 0 && q.area_px >= b.area_px && BlobHolds(q, b.centroid) && (!whole || q.area_px > whole->area_px))
        whole = &q;
    if (!whole) return {b, r};
    return {*whole, r2};
  };
  auto search = [&](const SearchRegion& r) {
    const Eigen::Vector3d bg = MedianColour(left, SearchRegionRect(left, r));
    double thr = 0;
    const std::vector<PowerBlob> found = FindPowerBlobs(left, r, options_.power, ranges, bg, std::nullopt, &thr, gate);
    for (const PowerBlob& b0 : found) {
      // In the whole-image search the overlapping tiles already hold a cut blob whole.
      const auto [b, rb] = whole_image ? std::pair<PowerBlob, SearchRegion>{b0, r} : recentre(left, b0, r, bg, thr);
      // Overlapping tiles find the same blob: keep the first (of this attempt).
      bool dup = false;
      for (size_t qi = first_blob; qi < out.left_blobs.size(); ++qi)
        if (const PowerBlob& q = out.left_blobs[qi]; q.accepted && (q.centroid - b.centroid).norm() < 3.0 && std::abs(q.area_px - b.area_px) < 0.3 * b.area_px) dup = true;
      if (dup || (whole_image && !b.accepted)) continue;  // whole image: keep the accepted blobs only
      out.left_blobs.push_back(b);
      if (plausible(b)) cands.push_back({static_cast<int>(out.left_blobs.size()) - 1, rb, bg, thr});
    }
  };
  if (!whole_image) {
    search(region);
  } else {
    // Whole image: overlapping circles on a grid, each with its own background and threshold (a
    // single image-wide median colour and threshold would not separate the handle from its door).
    const double R = std::max(loose && options_.predicted_gate_tile_radius_px > 0 ? options_.predicted_gate_tile_radius_px : options_.tile_radius_px,
                              1.3 * (half_length_px_ + 10.0));
    const double step = options_.tile_step_fraction * R;
    for (double y = 0.5 * step; y < left.rows + 0.5 * step; y += step)
      for (double x = 0.5 * step; x < left.cols + 0.5 * step; x += step)
        search(SearchRegion{Eigen::Vector2d(std::min(x, left.cols - 1.0), std::min(y, left.rows - 1.0)), R});
  }
  // Prefer blobs near the prediction; first acquisition: the largest. Whole image: a candidate
  // cut by its tile's circle is tried right after the same blob whole in an overlapping tile
  // (HandleTrackerOptions::recentre_cut_blobs), whose ends are the handle's.
  auto distance = [&](const PowerBlob& b) { return (b.centroid - region.centre_px).norm(); };
  auto cost = [&](const Cand& c) {
    const PowerBlob& b = out.left_blobs[c.blob];
    if (!initialised_ && !init_region_) return -b.area_px;
    if (whole_image && options_.recentre_cut_blobs && b.circle_rim_px > 0)
      for (const Cand& o : cands)
        if (const PowerBlob& q = out.left_blobs[o.blob]; q.circle_rim_px == 0 && q.area_px >= b.area_px && BlobHolds(q, b.centroid))
          return std::max(distance(b), distance(q) + 1e-3);
    return distance(b);
  };
  if (cands.empty()) {
    out.reason = out.left_blobs.empty()                ? "no bright region (covered or occluded)"
                 : unlike_area + unlike_colour + unlike_axis == 0 ? "no blob passes the rejection ranges"
                                                                  : "no blob within the rejection ranges has the learned appearance (" +
                                                                        std::to_string(unlike_area) + " by area, " + std::to_string(unlike_colour) +
                                                                        " by colour, " + std::to_string(unlike_axis) + " by image direction)";
    return std::nullopt;
  }
  // Costs first: cost() reads the whole candidate list, which the sort permutes.
  std::vector<std::pair<double, Cand>> costed;
  for (const Cand& c : cands) costed.emplace_back(cost(c), c);
  std::stable_sort(costed.begin(), costed.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t i = 0; i < cands.size(); ++i) cands[i] = costed[i].second;
  std::vector<int> order;
  for (const Cand& c : cands) order.push_back(c.blob);

  Measurement m;
  if (!stereo_ || right.empty()) {
    const PowerBlob& b = out.left_blobs[order.front()];
    out.left_blob = order.front();
    m.SetLeftImage(b, BlobInterestPoint(b, options_.gamma_r_img, options_.round_below_eigen_ratio));
    m.gated = gate.has_value();
    return m;
  }
  // Right search region: the candidate's region moved along the epipolar direction over the depth range.
  const double fx = rig_.right->fx, B = rig_.BaselineM();
  const double dmax = fx * B / options_.match.min_depth_m, dmin = fx * B / options_.match.max_depth_m;
  const Eigen::Vector3d t = rig_.right_from_left->translation();
  const double sign = t.x() < 0 ? -1.0 : 1.0;
  double d = 0.5 * (dmin + dmax), span = 0.5 * (dmax - dmin);
  if (ip_ && ip_->z() > 0 && !whole_image) {  // expected disparity from the last depth
    d = fx * B / ip_->z();
    span = std::max(15.0, 0.3 * d);
  }
  const BlobMatch* best = nullptr;
  std::vector<BlobMatch> matches;
  std::vector<PowerBlob> lcands;
  const Cand* chosen = nullptr;
  Cand retried;  // a candidate re-segmented at a raised threshold (pair_retry_threshold_factor)
  for (size_t k = 0; k < cands.size() && k < 16 && !best; ++k) {
    const Cand* cp = &cands[k];
    PowerBlob b = out.left_blobs[cp->blob];
    SearchRegion rregion;
    rregion.centre_px = (whole_image ? b.centroid : cp->region.centre_px) + Eigen::Vector2d(sign * d, 0.0);
    rregion.radius_px = (whole_image ? 0.5 * (b.end_plus - b.end_minus).norm() + 20.0 : cp->region.radius_px) + span;
    std::vector<PowerBlob> rb = FindPowerBlobs(right, rregion, options_.power, ranges, cp->background, cp->threshold, nullptr, gate);
    lcands = {b};
    matches = MatchBlobs(rig_, lcands, rb, options_.match);
    // No partner: both views again at a raised threshold (the handle merged with a bright
    // background in one view only), the left blob under the candidate's centroid; only in the
    // passes that check the pair against the prediction.
    // Both views segmented again (threshold `thr`, colour gate `g`), the left blob under the
    // candidate's centroid paired again; a pair found replaces the candidate. -1: the candidate
    // does not survive the new segmentation, 0: no pair, 1: paired.
    auto retry = [&](double thr, const std::optional<ColourGate>& g) {
      const std::vector<PowerBlob> lb = FindPowerBlobs(left, cp->region, options_.power, ranges, cp->background, thr, nullptr, g);
      const PowerBlob* core = nullptr;
      for (const PowerBlob& q : lb)
        if (BlobHolds(b, q.centroid) && unlike(q) == Unlike::kNone && (!core || q.area_px > core->area_px)) core = &q;
      if (!core) return -1;
      std::vector<PowerBlob> rb2 = FindPowerBlobs(right, rregion, options_.power, ranges, cp->background, thr, nullptr, g);
      std::vector<PowerBlob> l2 = {*core};
      std::vector<BlobMatch> m2 = MatchBlobs(rig_, l2, rb2, options_.match);
      if (m2.empty()) return 0;
      out.left_blobs.push_back(*core);
      retried = {static_cast<int>(out.left_blobs.size()) - 1, cp->region, cp->background, thr};
      cp = &retried;
      b = *core;
      lcands = std::move(l2);
      rb = std::move(rb2);
      matches = std::move(m2);
      return 1;
    };
    double thr = cp->threshold;
    for (int step = 0; check_prediction && matches.empty() && step < options_.pair_retry_steps && options_.pair_retry_threshold_factor > 1; ++step) {
      thr *= options_.pair_retry_threshold_factor;
      if (retry(thr, gate) < 0) break;  // the candidate does not survive the higher threshold
    }
    // Still no partner: both views once more with a colour gate at the left candidate's own
    // colour (HandleTrackerOptions::pair_retry_colour).
    if (check_prediction && matches.empty() && !gate && options_.pair_retry_colour)
      retry(cp->threshold, ColourGate{b.mean_bgr, std::max(options_.reacquire_gate_min_levels, options_.reacquire_gate_spread_factor * b.colour_spread),
                                      0.0, options_.reacquire_gate_chroma, options_.chroma_min_sum, options_.reacquire_gate_chroma_reject});
    const Cand& c = *cp;
    if (!matches.empty()) {
      // Metric size of the pair (depth of the centroids): a handle, not a door edge or a casing.
      const auto X = TriangulateStereo(rig_, b.centroid, rb[matches.front().right].centroid);
      bool drop = false;  // the pair is not the handle: try the next candidate
      if (X && X->z() > 0) {
        const double px_to_m = X->z() / rig_.left.fx;
        const double length_m = (b.end_plus - b.end_minus).norm() * px_to_m, width_m = 4.0 * b.sigma2_px * px_to_m;
        drop = length_m > options_.max_handle_length_m || width_m > options_.max_handle_width_m;
      }
      // Motion bound: the pair's centroid within reach of the last measured one.
      if (!drop && check_motion && X && (*X - *last_centre3d_).norm() > motion_bound_m) drop = too_far = true;
      // Height along the door axis: kept by any turn of the leaf.
      if (!drop && check_height && X && std::abs(height(*X) - last_height) > options_.hinge_gate_height_m) drop = off_height = true;
      if (!drop) {
        // Prediction gate: the pair's centroid within χ² of the predicted one (the looser pass
        // must have a prediction to be checked against).
        m.d2 = -1;
        m.centre3d.reset();
        if (X) {
          m.centre3d = *X;
          if (const auto d2 = PredictionD2(*X)) m.d2 = *d2;
        }
        if (check_prediction && (m.d2 < 0 ? loose : m.d2 > options_.predicted_gate_chi2)) drop = inconsistent = true;
      }
      if (drop) {
        matches.clear();
        if (k == 0) out.right_blobs = std::move(rb);
        continue;
      }
      best = &matches.front();
      chosen = &c;
      out.right_blobs = std::move(rb);
    } else if (k == 0) {
      out.right_blobs = std::move(rb);
    }
  }
  if (!best) {
    out.reason = inconsistent ? "no blob pair consistent with the prediction (Mahalanobis gate)"
                 : too_far ? "no blob pair within the motion bound of the last measurement"
                 : off_height ? "no blob pair at the handle's height along the door axis (hinge height gate)"
                 : out.right_blobs.empty() ? "no blob in the right image" : "no left/right blob pair (K_min, epipolar)";
    return std::nullopt;
  }
  std::vector<int> lidx{chosen->blob};
  const PowerBlob& bl = lcands[best->left];
  const PowerBlob& br = out.right_blobs[best->right];
  out.left_blob = lidx[best->left];
  out.right_blob = best->right;
  const InterestPoint il = BlobInterestPoint(bl, options_.gamma_r_img, options_.round_below_eigen_ratio);
  // Same Γ_R in the right image (near-parallel cameras); make the right axis agree with the left.
  const InterestPoint ir = BlobInterestPoint(br, options_.gamma_r_img, options_.round_below_eigen_ratio);
  m.SetLeftImage(bl, il);
  // Right-image positions of the two ends: grey-patch matching along the epipolar line around
  // the blob pair's centroid disparity (sub-pixel by a parabola), falling back to the moment ends.
  const Eigen::Vector2d d0 = br.centroid - bl.centroid;
  Eigen::Vector2d ip_right = il.ip_px + (ir.ip_moment_px - il.ip_moment_px);
  Eigen::Vector2d other_right = il.other_px + (ir.other_moment_px - il.other_moment_px);
  if (options_.right_ends_by_patch) {
    if (auto q = MatchAlongEpipolar(left, right, il.ip_px, il.ip_px + d0)) ip_right = *q;
    if (auto q = MatchAlongEpipolar(left, right, il.other_px, il.other_px + d0)) other_right = *q;
  } else {
    // Both views are segmented with the same background colour and threshold, so the blobs' own
    // ends correspond (the same silhouette point); a patch around an end straddles the door
    // behind the proud lever, whose disparity differs.
    const bool same = br.main_axis.dot(bl.main_axis) >= 0;
    const Eigen::Vector2d r_ip = il.ip_px == bl.end_plus ? (same ? br.end_plus : br.end_minus) : (same ? br.end_minus : br.end_plus);
    const Eigen::Vector2d r_other = il.ip_px == bl.end_plus ? (same ? br.end_minus : br.end_plus) : (same ? br.end_plus : br.end_minus);
    if (bl.eigen_ratio >= options_.round_below_eigen_ratio && il.ip_px != il.other_px) {
      ip_right = r_ip;
      other_right = r_other;
    } else {
      ip_right = other_right = br.centroid;  // round blob: the centroids correspond
    }
  }
  if (std::abs(bl.main_axis.y()) > options_.vertical_blob_axis_y && !options_.right_ends_by_patch) {
    // A blob across the rows (vertical bar): its ends need not correspond between the views (a
    // highlight or low contrast cuts one shorter) but its columns do: the ends at the centroid
    // disparity along the rows, or at the row-wise disparity line (a lever pointing at the
    // camera also crosses the rows, with its depth changing along them).
    const Eigen::Vector2d dx(br.centroid.x() - bl.centroid.x(), 0.0);
    ip_right = il.ip_px + dx;
    other_right = il.other_px + dx;
    if (options_.vertical_row_disparity && std::abs(t.y()) <= 0.1 * std::abs(t.x())) {
      const double hw = 0.5 * std::max({bl.width_plus_px, bl.width_minus_px, 4.0 * bl.sigma2_px}) + 1.0;
      const auto line = RowDisparityLine(left, right, bl.end_minus, bl.end_plus, br.end_minus, br.end_plus, hw, chosen->background,
                                         chosen->threshold, options_.vertical_row_disparity_min_rows);
      // Only a significant change along the blob: the slope at least min_t standard errors
      // (row noise alone stays within them) and min_change_px between the ends.
      if (line && std::abs((*line)(1)) >= options_.vertical_row_disparity_min_t * (*line)(2) &&
          std::abs((*line)(1) * (il.other_px.y() - il.ip_px.y())) >= options_.vertical_row_disparity_min_change_px) {
        ip_right = il.ip_px + Eigen::Vector2d((*line)(0) + (*line)(1) * il.ip_px.y(), 0.0);
        other_right = il.other_px + Eigen::Vector2d((*line)(0) + (*line)(1) * il.other_px.y(), 0.0);
      }
    }
  }
  const Eigen::Vector3d tr = rig_.right_from_left->translation();
  if (options_.area_disparity && !options_.right_ends_by_patch && il.ip_px != il.other_px &&
      std::abs(bl.main_axis.y()) <= options_.vertical_blob_axis_y && std::abs(tr.y()) <= 0.1 * std::abs(tr.x())) {
    // Column disparity of the ends from the two halves' area disparities (affine along the bar).
    const double len = (il.other_px - il.ip_px).norm();
    const double hw = 0.5 * std::max({bl.width_plus_px, bl.width_minus_px, 4.0 * bl.sigma2_px}) + 1.0;
    const int range = static_cast<int>(std::ceil(options_.area_disparity_range_px));
    const double pad = 2.0;  // pixels beyond the ends (the silhouette ends are sub-pixel)
    // Each half is matched both ways (left pixels into the right image, right pixels into the
    // left) and the direction with the lower residual is kept: where a part is hidden (leaf,
    // image border) in one view, that view's pixels all have their correspondence in the other
    // (low residual), while the other view's set has pixels without one (they bias the SAD).
    // Rows of the right image on the epipolar line (x_rightᵀ F x_left = 0) at a column.
    const Eigen::Matrix3d F = FundamentalMatrix(rig_);
    auto epi_y = [&](const Eigen::Vector2d& lp, double xr) {
      const Eigen::Vector3d l = F * lp.homogeneous();
      return std::abs(l.y()) > 1e-12 ? -(l.x() * xr + l.z()) / l.y() : lp.y();
    };
    const Eigen::Vector2d mid = 0.5 * (il.ip_px + il.other_px);
    const double dy = epi_y(mid, mid.x() + d0.x()) - mid.y();
    auto half = [&](double s0, double s1) -> std::optional<std::array<double, 2>> {
      const Eigen::Vector2d dv(d0.x(), dy);
      const Eigen::Vector2d ar = il.ip_px + dv, brr = il.other_px + dv;  // the segment in the right image
      const auto ql = PartDisparity(left, right, il.ip_px, il.other_px, hw, chosen->background, chosen->threshold, s0, s1, d0.x(), dy, range);
      const auto q = PartDisparity(right, left, ar, brr, hw, chosen->background, chosen->threshold, s0, s1, -d0.x(), -dy, range);
      if (q && (!ql || (*q)[3] < (*ql)[3])) {
        const double d = -(*q)[0];
        const Eigen::Vector2d e = (il.other_px - il.ip_px) / len;
        return std::array<double, 2>{d, (*q)[1] + (d0.x() - d) * e.x()};  // s of the matched pixels in the left image
      }
      if (!ql) return std::nullopt;
      return std::array<double, 2>{(*ql)[0], (*ql)[1]};
    };
    const auto h0 = half(-pad, 0.5 * len), h1 = half(0.5 * len, len + pad);
    auto at = [&](double s) {
      if (h0 && h1 && (*h1)[1] - (*h0)[1] > 1.0) return (*h0)[0] + ((*h1)[0] - (*h0)[0]) * (s - (*h0)[1]) / ((*h1)[1] - (*h0)[1]);
      return h0 ? (*h0)[0] : (*h1)[0];
    };
    if (h0 || h1) {
      ip_right.x() = il.ip_px.x() + at(0.0);
      other_right.x() = il.other_px.x() + at(len);
      ip_right.y() = epi_y(il.ip_px, ip_right.x());
      other_right.y() = epi_y(il.other_px, other_right.x());
    }
  }
  m.ip_img_right = ip_right;
  m.other_img_right = other_right;
  m.ip = TriangulateStereo(rig_, il.ip_px, ip_right);
  m.other = TriangulateStereo(rig_, il.other_px, other_right);
  if (m.other && m.other->z() > 0)
    m.other_radius_m = 0.5 * (il.other_px == bl.end_plus ? bl.width_plus_px : bl.width_minus_px) * m.other->z() / rig_.left.fx;
  m.other_radius_px = 0.5 * (il.other_px == bl.end_plus ? bl.width_plus_px : bl.width_minus_px);
  // Not for blobs across the rows (vertical bars: M_p is the midpoint of both ends).
  m.rim_corrected = options_.tip_rim_correction && m.ip && m.other && m.other_radius_m > 0 && il.ip_px != il.other_px &&
                    std::abs(bl.main_axis.y()) <= options_.vertical_blob_axis_y;
  if (m.ip && m.other) m.length_raw_m = (*m.other - *m.ip).norm();
  // The bar's radius: the median of the first measurements once learned (a cylinder's image width
  // does not change with the view; a wider tip means the blob took in the neck or a shadow).
  m.rim_radius_m = learned_radius_m_.value_or(m.other_radius_m);
  if (m.rim_corrected) {
    m.rim_side = (*m.other - MidBaseline()).dot(*m.other - *m.ip) >= 0 ? 1 : -1;
    m.other = BarAxisEndFromRim(*m.ip, *m.other, m.rim_radius_m, MidBaseline(), m.rim_side);
  }
  if (!m.ip) {
    out.reason = "triangulation failed";
    return std::nullopt;
  }
  if (options_.require_far_end && !m.other && il.ip_px != il.other_px) {  // HandleTrackerOptions::require_far_end
    out.reason = "the elongated blob's far end does not triangulate (mismatched ends)";
    return std::nullopt;
  }
  // Self-consistency of the pair: both triangulated ends lie on the handle, so within
  // max_handle_length_m of each other and of the pair's triangulated centroid. Mismatched end
  // correspondences (another blob's silhouette, a cut end) can put an end metres away along its
  // ray while the centroids agree.
  if (m.centre3d && ((*m.ip - *m.centre3d).norm() > options_.max_handle_length_m ||
                     (m.other && ((*m.other - *m.centre3d).norm() > options_.max_handle_length_m ||
                                  (*m.other - *m.ip).norm() > options_.max_handle_length_m)))) {
    out.reason = "blob pair's ends triangulate off the handle (mismatched ends)";
    return std::nullopt;
  }
  // Against the learned length, in every pass (HandleTrackerOptions::max_length_factor).
  if (learned_length_m_ && options_.max_length_factor > 0 && m.length_raw_m > options_.max_length_factor * *learned_length_m_) {
    out.reason = "blob pair's ends lie farther apart than the learned handle length allows (mismatched ends)";
    return std::nullopt;
  }
  if (gate && learned_length_m_ && options_.reacquire_gate_max_length_change > 0 &&
      std::abs(m.length_raw_m - *learned_length_m_) > options_.reacquire_gate_max_length_change * *learned_length_m_) {
    out.reason = "colour-gated blob is not the learned length";
    return std::nullopt;
  }
  if (loose) {
    // The gate once more on the triangulated ends (their midpoint, near the centroid; I_p alone
    // when the far end did not triangulate): a pair whose centroids agree with the prediction may
    // still have mismatched ends (a depth far off).
    const auto d2 = PredictionD2(m.other ? Eigen::Vector3d(0.5 * (*m.ip + *m.other)) : *m.ip);
    if (!d2 || *d2 > options_.predicted_gate_chi2) {
      out.reason = "prediction-gated blob's ends are not consistent with the prediction (Mahalanobis gate)";
      return std::nullopt;
    }
    m.d2 = std::max(m.d2, *d2);
    if (options_.predicted_gate_check_midpoint) {
      // The M_p this measurement would report (HandleTrack::mp), against the predicted M_p.
      const bool has_axis = m.other && (*m.other - *m.ip).norm() > 1e-3;
      const Eigen::Vector3d mp =
          has_axis ? MidpointFromEnds(*m.ip, *m.other, learned_offset_m_.value_or(0.5 * (*m.other - *m.ip).norm()), nullptr, m.other_radius_m) : *m.ip;
      const auto d2m = PredictionD2(mp, false);
      if (!d2m || *d2m > options_.predicted_gate_chi2) {
        out.reason = "prediction-gated blob's M_p is not consistent with the predicted M_p (Mahalanobis gate)";
        return std::nullopt;
      }
      m.d2 = std::max(m.d2, *d2m);
    }
  }
  if (loose && learned_length_m_ && options_.reacquire_gate_max_length_change > 0 &&
      m.length_raw_m > (1.0 + options_.reacquire_gate_max_length_change) * *learned_length_m_) {
    out.reason = "prediction-gated blob is longer than the learned length";
    return std::nullopt;
  }
  if ((gate || loose) && axis_ && m.other && options_.reacquire_gate_max_axis_change_rad > 0 && (*m.other - *m.ip).norm() > 1e-3 &&
      (*m.other - *m.ip).normalized().dot(*axis_) < std::cos(options_.reacquire_gate_max_axis_change_rad)) {
    out.reason = gate ? "colour-gated blob is not along the last handle direction" : "prediction-gated blob is not along the last handle direction";
    return std::nullopt;
  }
  m.gated = gate.has_value();
  m.loose = loose;
  return m;
}

Eigen::Matrix3d HandleTracker::MidpointCovariance(const Measurement& m, const HandleTrack& out) const {
  if (!out.mp || !m.ip || !m.ip_img_right) return Eigen::Matrix3d::Zero();
  // M_p as a function of the eight end coordinates (I_p left/right, far end left/right), with the
  // same branch (knob / vertical bar / offset along the handle) and offset as the measurement.
  const bool has_axis = out.handle_axis.has_value() && m.other && m.other_img_right;
  const double off = learned_offset_m_.value_or(has_axis ? 0.5 * (*m.other - *m.ip).norm() : 0.0);
  auto mp_of = [&](const std::array<Eigen::Vector2d, 4>& px) -> std::optional<Eigen::Vector3d> {
    const auto ip = TriangulateStereo(rig_, px[0], px[1]);
    if (!ip || !has_axis) return ip;
    auto ot = TriangulateStereo(rig_, px[2], px[3]);
    if (!ot || (*ot - *ip).norm() < 1e-6) return std::nullopt;
    if (m.rim_corrected && ot->z() > 0)
      ot = BarAxisEndFromRim(*ip, *ot, m.rim_radius_m, MidBaseline(), m.rim_side);
    if (options_.knob && options_.knob_centre_model) return MidpointFromEnds(*ip, *ot, off, nullptr, m.other_radius_m);
    if (out.vertical_bar) return Eigen::Vector3d(0.5 * (*ip + *ot));
    const Eigen::Vector3d axis = (*ot - *ip).normalized();
    return options_.midpoint_from_far_end ? Eigen::Vector3d(*ot - off * axis) : Eigen::Vector3d(*ip + off * axis);
  };
  std::array<Eigen::Vector2d, 4> px = {m.ip_img, *m.ip_img_right, has_axis ? m.other_img : m.ip_img,
                                       has_axis ? *m.other_img_right : *m.ip_img_right};
  const auto jjt = PixelJacobianOuter(px, has_axis ? 4 : 2, mp_of);
  if (!jjt) return Eigen::Matrix3d::Zero();  // M_p undefined at a perturbed pixel
  const double s = options_.pixel_sigma_px, f = options_.measured_sigma_m;
  return s * s * *jjt + f * f * Eigen::Matrix3d::Identity();
}

Eigen::Matrix3d HandleTracker::FarEndCovariance(const Measurement& m) const {
  if (!m.ip || !m.other || !m.ip_img_right || !m.other_img_right) return Eigen::Matrix3d::Zero();
  auto far_of = [&](const std::array<Eigen::Vector2d, 4>& px) -> std::optional<Eigen::Vector3d> {
    auto ot = TriangulateStereo(rig_, px[2], px[3]);
    if (!ot) return std::nullopt;
    if (m.rim_corrected && ot->z() > 0) {
      const auto ip = TriangulateStereo(rig_, px[0], px[1]);
      if (!ip || (*ot - *ip).norm() < 1e-6) return std::nullopt;
      ot = BarAxisEndFromRim(*ip, *ot, m.rim_radius_m, MidBaseline(), m.rim_side);
    }
    return ot;
  };
  const std::array<Eigen::Vector2d, 4> px = {m.ip_img, *m.ip_img_right, m.other_img, *m.other_img_right};
  const auto jjt = PixelJacobianOuter(px, 4, far_of);
  return jjt ? Eigen::Matrix3d(options_.pixel_sigma_px * options_.pixel_sigma_px * *jjt) : Eigen::Matrix3d::Zero();
}

void HandleTracker::LearnAppearance() {
  if (window_.empty()) return;
  std::vector<double> areas, spreads;
  for (const Appearance& a : window_) {
    areas.push_back(a.area_px);
    spreads.push_back(a.spread);
  }
  learned_spread_ = UpperMedian(std::move(spreads));
  learned_area_px_ = UpperMedian(std::move(areas));
  learned_colour_ = ColourMedian(window_);
}

bool HandleTracker::LikeLearned(double area_px, const Eigen::Vector3d& colour) const {
  if (learned_area_px_ > 0 &&
      std::max(area_px, learned_area_px_) > options_.learn_area_factor * std::max(1.0, std::min(area_px, learned_area_px_)))
    return false;
  if (learned_colour_ && options_.learn_colour_dist > 0 && (colour - *learned_colour_).norm() > options_.learn_colour_dist) return false;
  return true;
}

void HandleTracker::RefineLastMidpoint(const Eigen::Vector3d& mp, const Eigen::Matrix3d& covariance) {
  if (unmeasured_ != 0 || !mp_) return;
  if (vel_3d_valid_) vel_3d_ += mp - *mp_;  // the velocity was taken from the unrefined M_p of this frame
  if (centre_offset_) *centre_offset_ += *mp_ - mp;  // centroid − M_p for the refined M_p
  if (!measured_mps_.empty() && measured_mps_.back().first == frame_) measured_mps_.back().second = mp;
  if (last_) last_->mp = mp;
  mp_ = mp;
  cov_mp_ = covariance;
}

void HandleTracker::AdvancePrediction() {
  ++unmeasured_;
  vel_img_ *= options_.velocity_damping;
  vel_3d_ *= options_.velocity_damping;
  if (const auto& T = hinge_this_frame_) {  // = HingeMotion(unmeasured_), the frames since the measurement
    // The last measurement turned about the hinge (HandleTrackerOptions::hinge_prediction).
    mp_ = *T * *last_->mp;
    if (last_->ip) ip_ = *T * *last_->ip;
    if (last_->axis) axis_ = T->linear() * *last_->axis;
    ip_img_ = last_->ip_img + ImageShift(*T, last_->ip.value_or(*last_->mp));
    centre_img_ = last_->centre_img + ImageShift(*T, last_->centre3d.value_or(*last_->mp));
    return;
  }
  ip_img_ += vel_img_;
  centre_img_ += vel_img_;
  if (ip_) ip_ = *ip_ + vel_3d_;
  if (mp_) mp_ = *mp_ + vel_3d_;
}

HandleTrack HandleTracker::Update(const cv::Mat& left_bgr, const cv::Mat& right_bgr) {
  if (left_bgr.type() != CV_8UC3) throw std::invalid_argument("HandleTracker::Update: the left image must be CV_8UC3");
  if (!right_bgr.empty() && right_bgr.type() != CV_8UC3)
    throw std::invalid_argument("HandleTracker::Update: the right image must be CV_8UC3");
  RequireImageSize(left_bgr, rig_.left.width, rig_.left.height, "HandleTracker::Update: the left image", "the rig's left camera");
  if (stereo_ && !right_bgr.empty())
    RequireImageSize(right_bgr, rig_.right->width, rig_.right->height, "HandleTracker::Update: the right image",
                     "the rig's right camera");
  HandleTrack out;
  ++frame_;
  // This frame's hinge motion, fitted once (the search circle, the prediction gate and the
  // prediction step all use it; HandleTrackerOptions::hinge_prediction).
  hinge_this_frame_ = initialised_ ? HingeMotion(unmeasured_ + 1) : std::nullopt;
  const cv::Mat right = stereo_ ? right_bgr : cv::Mat();
  // Prediction: previous + velocity (ARMAR: "the predicted trajectory, only to limit the search
  // region"), or the hinge motion (HandleTrackerOptions::hinge_prediction).
  SearchRegion region{};
  bool whole = false;
  if (initialised_) {
    Eigen::Vector2d pred_centre = centre_img_ + vel_img_;
    if (hinge_this_frame_)
      pred_centre = last_->centre_img + ImageShift(*hinge_this_frame_, last_->centre3d.value_or(*last_->mp));
    double radius_px = options_.roi_radius_px, growth_px = options_.roi_growth_px_per_frame;
    if (mp_ && mp_->z() > 0.05) {  // range-aware: the metric radius at the predicted depth
      const double px_per_m = rig_.left.fx / mp_->z();
      radius_px = std::max(radius_px, options_.roi_radius_m * px_per_m);
      growth_px = std::max(growth_px, options_.roi_growth_m_per_frame * px_per_m);
    }
    region = SearchRegion{pred_centre, radius_px + half_length_px_ + growth_px * unmeasured_};
    whole = unmeasured_ >= options_.full_search_after_frames && options_.full_search_after_frames >= 0 &&
            unmeasured_ > 0;
    if (options_.full_search_after_frames == 0) whole = true;
  } else if (init_region_) {
    region = *init_region_;
  } else {
    whole = true;
  }
  std::optional<Measurement> m = Measure(left_bgr, right, region, whole, out, std::nullopt);
  if (!m && initialised_ && options_.reacquire_by_colour && learned_colour_) {
    // Re-segment with the learned colour (a handle merged with an adjacent region of another colour).
    const std::string first_reason = out.reason;
    const ColourGate g{*learned_colour_,
                       std::max(options_.reacquire_gate_min_levels, options_.reacquire_gate_spread_factor * learned_spread_),
                       options_.reacquire_gate_contrast_fraction, options_.reacquire_gate_chroma, options_.chroma_min_sum,
                       options_.reacquire_gate_chroma_reject};
    m = Measure(left_bgr, right, region, whole, out, g);
    if (!m) out.reason = first_reason + "; with the colour gate: " + out.reason;
  }
  if (!m && initialised_ && options_.predicted_gate && stereo_ && !right.empty() && mp_ && centre_offset_ && cov_mp_.trace() > 0) {
    // Looser appearance gates, checked against the prediction (HandleTrackerOptions::predicted_gate).
    const std::string before = out.reason;
    m = Measure(left_bgr, right, region, whole, out, std::nullopt, true);
    if (!m) out.reason = before + "; prediction-gated: " + out.reason;
  }
  if (m) {
    const bool had = initialised_;
    const Eigen::Vector2d prev_ip = ip_img_;
    const std::optional<Eigen::Vector3d> prev_mp = mp_;
    out.status = "measured";
    out.initialised = true;
    out.ip_img = m->ip_img;
    out.other_end_img = m->other_img;
    out.ip_img_right = m->ip_img_right;
    if (m->ip) {
      out.ip = m->ip;
      std::optional<Eigen::Vector3d> axis;
      double length = 0;
      if (m->other && (*m->other - *m->ip).norm() > 1e-3) {
        axis = (*m->other - *m->ip).normalized();
        length = (*m->other - *m->ip).norm();
      }
      if (axis) {
        if (!options_.midpoint_offset_m && static_cast<int>(lengths_m_.size()) < options_.learn_frames) {
          lengths_m_.push_back(length);
          learned_offset_m_ = 0.5 * UpperMedian(lengths_m_);
        }
        out.handle_axis = axis;
        out.far_end = m->other;
        out.far_end_radius_m = m->other_radius_m;
        const double off = learned_offset_m_.value_or(0.5 * length);
        bool vertical = false;
        out.mp = MidpointFromEnds(*m->ip, *m->other, off, &vertical, m->other_radius_m);
        out.vertical_bar = vertical;
      } else {
        out.mp = m->ip;  // round blob (knob): I_p = M_p
      }
    }
    if (!m->gated && !m->loose) {
      // Appearance over the last `learn_frames` measurements (not from a colour-gated segmentation,
      // whose blob has the learned colour by construction: a hand or a shadow merged with part of the
      // handle would move the model toward itself). It changes as the door swings. Once the window
      // is full, only blobs that look like the model join it (HandleTrackerOptions::learn_area_factor);
      // a run of measurements that agree with each other but not with the model replaces it.
      const bool gating = options_.learn_area_factor > 0;
      if (!gating && unmeasured_ > options_.full_search_after_frames) window_.clear();
      auto take = [&](const Appearance& a) {
        window_.push_back(a);
        if (static_cast<int>(window_.size()) > options_.learn_frames) window_.erase(window_.begin());
      };
      const Appearance look{m->area_px, m->colour_spread, m->colour};
      if (!gating || static_cast<int>(window_.size()) < options_.learn_frames || LikeLearned(look.area_px, look.colour)) {
        unlike_run_.clear();
        take(look);
      } else {
        unlike_run_.push_back(look);
        if (options_.learn_relearn_frames > 0 && static_cast<int>(unlike_run_.size()) >= options_.learn_relearn_frames) {
          // Do they agree with each other? Areas within the factor, colours near their median.
          double amin = unlike_run_.front().area_px, amax = amin;
          const Eigen::Vector3d med = ColourMedian(unlike_run_);
          bool agree = true;
          for (const Appearance& q : unlike_run_) {
            amin = std::min(amin, q.area_px);
            amax = std::max(amax, q.area_px);
            if (options_.learn_colour_dist > 0 && (q.colour - med).norm() > options_.learn_colour_dist) agree = false;
          }
          if (agree && amax <= options_.learn_area_factor * std::max(1.0, amin)) {
            window_.clear();
            for (const Appearance& q : unlike_run_) take(q);
            unlike_run_.clear();
          } else {
            unlike_run_.erase(unlike_run_.begin());
          }
        }
      }
      LearnAppearance();
    }
    // Is the blob a fragment of the learned handle, smaller by more than learn_area_factor
    // (HandleTrackerOptions::fragment_keeps_references)? Tested against the model after learning.
    const bool not_fragment = !options_.fragment_keeps_references || !had || options_.learn_area_factor <= 0 ||
                            !(learned_area_px_ > options_.learn_area_factor * std::max(1.0, m->area_px));
    // Velocities only from consecutive measurements (and neither a fragment).
    const bool vel_ok = had && unmeasured_ == 0 && not_fragment && last_not_fragment_;
    vel_img_ = vel_ok ? Eigen::Vector2d(m->ip_img - prev_ip) : Eigen::Vector2d::Zero();
    vel_3d_valid_ = vel_ok && prev_mp && out.mp;
    vel_3d_ = vel_3d_valid_ ? Eigen::Vector3d(*out.mp - *prev_mp) : Eigen::Vector3d::Zero();
    last_not_fragment_ = not_fragment;
    ip_img_ = m->ip_img;
    centre_img_ = m->centre_img;
    if (not_fragment) {  // the image-axis reference
      axis_img_frame_ = frame_;
      if (m->eigen_ratio >= options_.image_axis_min_eigen_ratio)
        last_axis_img_ = m->main_axis_img;
      else
        last_axis_img_.reset();  // a round blob (end-on, a knob): no direction to keep
    }
    half_length_px_ = m->half_length_px;
    ip_ = out.ip;
    mp_ = out.mp;
    axis_ = out.handle_axis;
    vertical_bar_ = out.vertical_bar;
    initialised_ = true;
    init_region_.reset();
    unmeasured_ = 0;
    // The handle's shape, learned over the first measurements: the silhouette length (I_p to far
    // end) and the far end's radius. A measurement that departs from it has lost or gained part
    // of the handle (an occluding leaf edge, a merged shadow or neck): its ends moved by about the
    // departure, which enters the covariance (HandleTrackerOptions::shape_sigma_factor).
    double shape_sigma = 0;
    if (m->ip && m->other && m->length_raw_m > 0 && m->other_radius_m > 0) {
      if (static_cast<int>(raw_lengths_m_.size()) < options_.learn_frames) {
        raw_lengths_m_.push_back(m->length_raw_m);
        radii_m_.push_back(m->other_radius_m);
      }
      if (static_cast<int>(raw_lengths_m_.size()) >= std::min(3, options_.learn_frames)) {
        learned_length_m_ = UpperMedian(raw_lengths_m_);
        learned_radius_m_ = UpperMedian(radii_m_);
        const double dl = m->length_raw_m - *learned_length_m_, dr = 2.0 * (m->other_radius_m - *learned_radius_m_);
        shape_sigma = options_.shape_sigma_factor * std::sqrt(dl * dl + dr * dr);
        out.length_change_m = dl;
      }
    }
    out.position_covariance = MidpointCovariance(*m, out);
    out.far_end_covariance = FarEndCovariance(*m);
    out.shape_sigma_m = shape_sigma;
    if (shape_sigma > 0) {
      out.position_covariance += shape_sigma * shape_sigma * Eigen::Matrix3d::Identity();
      if (out.far_end_covariance.trace() > 0) out.far_end_covariance += shape_sigma * shape_sigma * Eigen::Matrix3d::Identity();
    }
    out.colour_gated = m->gated;
    out.prediction_gated = m->loose;
    out.prediction_d2 = m->d2;
    if (m->gated) {
      // The gate's own uncertainty: a fragment's far end may lie anywhere along the handle (a
      // fraction of the learned length, along it), plus a fitted isotropic part.
      Eigen::Matrix3d g = options_.gated_sigma_m * options_.gated_sigma_m * Eigen::Matrix3d::Identity();
      out.gate_sigma_m = options_.gated_sigma_m;
      if (out.handle_axis && learned_length_m_) {
        out.gated_axial_sigma_m = options_.gated_axial_length_fraction * *learned_length_m_;
        g += out.gated_axial_sigma_m * out.gated_axial_sigma_m * (*out.handle_axis) * out.handle_axis->transpose();
      }
      if (out.position_covariance.trace() > 0) out.position_covariance += g;
      if (out.far_end_covariance.trace() > 0) out.far_end_covariance += g;
    }
    cov_mp_ = out.position_covariance;
    centre_offset_.reset();
    if (m->centre3d && out.mp) centre_offset_ = *m->centre3d - *out.mp;
    last_centre3d_ = m->centre3d;
    last_ = LastMeasurement{ip_img_, centre_img_, ip_, mp_, axis_, m->centre3d};
    if (out.mp && stereo_) {
      measured_mps_.emplace_back(frame_, *out.mp);
      const int keep_from = frame_ - std::max(options_.hinge_rate_window_frames, options_.hinge_rate_max_span_frames);
      measured_mps_.erase(std::remove_if(measured_mps_.begin(), measured_mps_.end(),
                                         [&](const auto& e) { return e.first < keep_from; }),
                          measured_mps_.end());
    }
    out.sigma_m = out.position_covariance.trace() > 0 ? std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(out.position_covariance).eigenvalues().maxCoeff())
                                                      : options_.measured_sigma_m;
    out.sigma_rad = options_.measured_sigma_rad;
    out.frames_unmeasured = 0;
    return out;
  }
  // No measurement: predict with growing uncertainty, then lost.
  if (!initialised_) {
    out.status = "lost";
    if (out.reason.empty()) out.reason = "not acquired yet";
    return out;
  }
  AdvancePrediction();
  out.initialised = true;
  out.frames_unmeasured = unmeasured_;
  out.status = unmeasured_ > options_.lost_after_frames ? "lost" : "predicted";
  out.ip_img = ip_img_;
  out.ip = ip_;
  out.mp = mp_;
  out.handle_axis = axis_;
  out.vertical_bar = vertical_bar_;
  if (cov_mp_.trace() > 0) {
    const double g = options_.sigma_growth_m_per_frame * unmeasured_;
    out.position_covariance = cov_mp_ + g * g * Eigen::Matrix3d::Identity();
    out.sigma_m = std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(out.position_covariance).eigenvalues().maxCoeff());
  } else {
    out.sigma_m = options_.measured_sigma_m + options_.sigma_growth_m_per_frame * unmeasured_;
  }
  out.sigma_rad = options_.measured_sigma_rad + options_.sigma_growth_rad_per_frame * unmeasured_;
  return out;
}

}  // namespace ajar::stereo
