// ARMAR §II-C power image, blobs, features, matching and I_p. See ajar/stereo/power_image.hpp.
#include "ajar/stereo/power_image.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "ajar/stereo/geometry.hpp"

namespace ajar::stereo {

void PowerImageOptions::Validate() const {
  if (exponent_n < 1 || exponent_n > 8) throw std::invalid_argument("PowerImageOptions.exponent_n must be in [1, 8]");
  if (!(threshold_sigma >= 0)) throw std::invalid_argument("PowerImageOptions.threshold_sigma must be >= 0");
  if (!(min_threshold >= 0 && min_threshold < 1)) throw std::invalid_argument("PowerImageOptions.min_threshold must be in [0, 1)");
  if (!(min_peak_power >= 0 && min_peak_power < 1)) throw std::invalid_argument("PowerImageOptions.min_peak_power must be in [0, 1)");
  if (!(robust_k > 0)) throw std::invalid_argument("PowerImageOptions.robust_k must be > 0");
  if (!(min_contrast >= 0 && min_contrast < 442)) throw std::invalid_argument("PowerImageOptions.min_contrast must be in [0, 442) levels");
  if (close_radius_px < 0 || close_radius_px > 10) throw std::invalid_argument("PowerImageOptions.close_radius_px must be in [0, 10]");
  if (!(hysteresis_low_ratio >= 0 && hysteresis_low_ratio < 1))
    throw std::invalid_argument("PowerImageOptions.hysteresis_low_ratio must be in [0, 1)");
}

void BlobRanges::Validate() const {
  if (!(min_area_px >= 1 && max_area_px >= min_area_px)) throw std::invalid_argument("BlobRanges.min_area_px/max_area_px: need 1 <= min <= max");
  if (!(min_energy_density >= 0 && min_energy_density <= 1)) throw std::invalid_argument("BlobRanges.min_energy_density must be in [0, 1]");
  if (!(min_eigen_ratio >= 1 && max_eigen_ratio >= min_eigen_ratio)) throw std::invalid_argument("BlobRanges.min_eigen_ratio/max_eigen_ratio: need 1 <= min <= max");
}

void StereoMatchOptions::Validate() const {
  if (!(k_min >= 0 && k_min <= 1)) throw std::invalid_argument("StereoMatchOptions.k_min must be in [0, 1]");
  if (!(max_epipolar_px > 0)) throw std::invalid_argument("StereoMatchOptions.max_epipolar_px must be > 0");
  if (!(min_depth_m > 0 && max_depth_m > min_depth_m)) throw std::invalid_argument("StereoMatchOptions.min_depth_m/max_depth_m: need 0 < min < max");
  if (!(max_area_ratio >= 1)) throw std::invalid_argument("StereoMatchOptions.max_area_ratio must be >= 1");
}

namespace {
cv::Rect RegionRect(const cv::Mat& img, const SearchRegion& r) {
  const cv::Rect full(0, 0, img.cols, img.rows);
  if (r.radius_px <= 0) return full;
  const int x0 = static_cast<int>(std::floor(r.centre_px.x() - r.radius_px));
  const int y0 = static_cast<int>(std::floor(r.centre_px.y() - r.radius_px));
  const int x1 = static_cast<int>(std::ceil(r.centre_px.x() + r.radius_px)) + 1;
  const int y1 = static_cast<int>(std::ceil(r.centre_px.y() + r.radius_px)) + 1;
  return cv::Rect(cv::Point(x0, y0), cv::Point(x1, y1)) & full;
}

inline float PowN(float s, int n) {
  float p = s;
  for (int i = 1; i < n; ++i) p *= s;
  return p;
}
}  // namespace

Eigen::Vector3d MedianColour(const cv::Mat& bgr, const cv::Rect& roi, int step) {
  int hist[3][256] = {};
  int n = 0;
  for (int y = roi.y; y < roi.y + roi.height; y += step) {
    const uchar* row = bgr.ptr<uchar>(y);
    for (int x = roi.x; x < roi.x + roi.width; x += step) {
      for (int c = 0; c < 3; ++c) ++hist[c][row[3 * x + c]];
      ++n;
    }
  }
  Eigen::Vector3d med = Eigen::Vector3d::Zero();
  for (int c = 0; c < 3; ++c) {
    int acc = 0;
    for (int v = 0; v < 256; ++v) {
      acc += hist[c][v];
      if (2 * acc >= n) {
        med[c] = v;
        break;
      }
    }
  }
  return med;
}

cv::Mat PowerImage(const cv::Mat& bgr, const cv::Rect& roi, int exponent_n, const Eigen::Vector3d& background_bgr) {
  if (bgr.type() != CV_8UC3) throw std::invalid_argument("PowerImage: need a CV_8UC3 image");
  cv::Mat out(roi.height, roi.width, CV_32FC1);
  constexpr float kInv = 1.0f / (3.0f * 255.0f * 255.0f);
  const float mb = static_cast<float>(background_bgr[0]), mg = static_cast<float>(background_bgr[1]),
              mr = static_cast<float>(background_bgr[2]);
  for (int y = 0; y < roi.height; ++y) {
    const uchar* src = bgr.ptr<uchar>(roi.y + y) + 3 * roi.x;
    float* dst = out.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      const float b = src[3 * x] - mb, g = src[3 * x + 1] - mg, r = src[3 * x + 2] - mr;
      dst[x] = PowN((b * b + g * g + r * r) * kInv, exponent_n);
    }
  }
  return out;
}

cv::Rect SearchRegionRect(const cv::Mat& image, const SearchRegion& region) { return RegionRect(image, region); }

std::vector<PowerBlob> FindPowerBlobs(const cv::Mat& bgr, const SearchRegion& region, const PowerImageOptions& power,
                                      const BlobRanges& ranges, const std::optional<Eigen::Vector3d>& background_bgr,
                                      const std::optional<double>& contrast_threshold, double* used_threshold,
                                      const std::optional<ColourGate>& gate) {
  if (bgr.empty() || bgr.type() != CV_8UC3) throw std::invalid_argument("FindPowerBlobs: need a non-empty CV_8UC3 BGR image");
  power.Validate();
  ranges.Validate();
  std::vector<PowerBlob> blobs;
  const cv::Rect roi = RegionRect(bgr, region);
  if (roi.area() <= 0) return blobs;
  const Eigen::Vector3d bg =
      !power.subtract_background ? Eigen::Vector3d::Zero() : background_bgr ? *background_bgr : MedianColour(bgr, roi);
  cv::Mat p = PowerImage(bgr, roi, power.exponent_n, bg);
  const bool circle = region.radius_px > 0;
  const double r2 = region.radius_px * region.radius_px;
  const double rim_r2 = circle ? std::pow(std::max(0.0, region.radius_px - 1.5), 2) : 0.0;
  // Circle mask, peak and statistics in one pass (power, and a histogram of the colour distance).
  constexpr double kBin = 0.25;  // colour-distance histogram bin, 8-bit levels
  constexpr int kBins = 1800;    // up to √3·255 ≈ 442
  std::vector<int> hist(power.threshold == PowerImageOptions::Threshold::kRobust ? kBins : 0, 0);
  const double inv_n = 1.0 / power.exponent_n;
  constexpr double kFull = 3.0 * 255.0 * 255.0;
  auto distance_of = [&](float pw) { return std::sqrt(std::pow(std::max(0.0f, pw), inv_n) * kFull); };
  double peak = 0, sum = 0, sum2 = 0;
  int count = 0;
  const float fb = static_cast<float>(bg[0]), fg = static_cast<float>(bg[1]), fr = static_cast<float>(bg[2]);
  for (int y = 0; y < p.rows; ++y) {
    float* row = p.ptr<float>(y);
    const uchar* src = bgr.ptr<uchar>(roi.y + y) + 3 * roi.x;
    const double dy = roi.y + y - region.centre_px.y();
    for (int x = 0; x < p.cols; ++x) {
      if (circle) {
        const double dx = roi.x + x - region.centre_px.x();
        if (dx * dx + dy * dy > r2) {
          row[x] = 0.0f;
          continue;
        }
      }
      const double v = row[x];
      peak = std::max(peak, v);
      sum += v;
      sum2 += v * v;
      ++count;
      if (!hist.empty()) {
        const float b = src[3 * x] - fb, g = src[3 * x + 1] - fg, r = src[3 * x + 2] - fr;
        ++hist[std::min(kBins - 1, static_cast<int>(std::sqrt(b * b + g * g + r * r) * (1.0f / kBin)))];
      }
    }
  }
  if (count == 0 || peak < power.min_peak_power) return blobs;
  float thr = 0;
  double thr_d = 0;  // the threshold as a colour distance
  if (power.threshold == PowerImageOptions::Threshold::kPeakRelative) {
    // Linear normalisation to the region's peak, adaptive threshold.
    const double mean = sum / count / peak;
    const double sd = std::sqrt(std::max(0.0, sum2 / count / (peak * peak) - mean * mean));
    thr = static_cast<float>(std::max(power.min_threshold, mean + power.threshold_sigma * sd) * peak);
    thr_d = distance_of(thr);
    if (used_threshold) *used_threshold = thr_d;
  } else {
    double td = 0;
    if (contrast_threshold) {
      td = *contrast_threshold;
    } else {
      // Median and MAD of the colour distance, and Otsu's split, from the histogram.
      auto quantile = [&](const std::vector<int>& h, double q) {
        const double target = q * count;
        double acc = 0;
        for (int b = 0; b < kBins; ++b) {
          acc += h[b];
          if (acc >= target) return (b + 0.5) * kBin;
        }
        return kBins * kBin;
      };
      const double med = quantile(hist, 0.5);
      std::vector<int> dev(kBins, 0);
      for (int b = 0; b < kBins; ++b) dev[std::min(kBins - 1, static_cast<int>(std::abs((b + 0.5) * kBin - med) / kBin))] += hist[b];
      const double mad = quantile(dev, 0.5);
      double total_mean = 0;
      for (int b = 0; b < kBins; ++b) total_mean += hist[b] * (b + 0.5) * kBin;
      total_mean /= count;
      double w0 = 0, m0 = 0, best = -1, otsu = kBins * kBin;
      for (int b = 0; b + 1 < kBins; ++b) {
        const double v = (b + 0.5) * kBin;
        w0 += hist[b];
        m0 += hist[b] * v;
        const double w1 = count - w0;
        if (w0 <= 0 || w1 <= 0) continue;
        const double mu0 = m0 / w0, mu1 = (total_mean * count - m0) / w1;
        const double between = w0 * w1 * (mu0 - mu1) * (mu0 - mu1);
        if (between > best) {
          best = between;
          otsu = (b + 1) * kBin;
        }
      }
      td = std::max(power.min_contrast, std::min(otsu, med + power.robust_k * 1.4826 * mad));
      if (gate && gate->contrast_fraction > 0)
        td = std::min(td, std::max(power.min_contrast, gate->contrast_fraction * (gate->bgr - bg).norm()));
    }
    thr_d = td;
    if (used_threshold) *used_threshold = td;
    thr = static_cast<float>(std::pow(td * td / kFull, power.exponent_n));
    if (peak <= thr) return blobs;  // nothing stands out (covered camera, uniform region)
  }
  cv::Mat bin;
  cv::compare(p, thr, bin, cv::CMP_GT);
  if (power.hysteresis_low_ratio > 0) {
    // Weak pixels (above the low threshold) are kept where their 8-connected weak region holds a
    // strong one. Written here because OpenCV's hysteresis lives inside cv::Canny on gradients only.
    const double low_d = power.hysteresis_low_ratio * thr_d;
    const float low = static_cast<float>(std::pow(low_d * low_d / kFull, power.exponent_n));
    cv::Mat weak, weak_labels;
    cv::compare(p, low, weak, cv::CMP_GT);
    const int nw = cv::connectedComponents(weak, weak_labels, 8, CV_32S);
    std::vector<char> strong(static_cast<std::size_t>(nw), 0);
    for (int y = 0; y < bin.rows; ++y) {
      const uchar* b = bin.ptr<uchar>(y);
      const int* l = weak_labels.ptr<int>(y);
      for (int x = 0; x < bin.cols; ++x)
        if (b[x]) strong[static_cast<std::size_t>(l[x])] = 1;
    }
    for (int y = 0; y < bin.rows; ++y) {
      uchar* b = bin.ptr<uchar>(y);
      const int* l = weak_labels.ptr<int>(y);
      for (int x = 0; x < bin.cols; ++x) b[x] = (l[x] > 0 && strong[static_cast<std::size_t>(l[x])]) ? 255 : 0;
    }
  }
  if (gate) {
    const float gb = static_cast<float>(gate->bgr[0]), gg = static_cast<float>(gate->bgr[1]), gr = static_cast<float>(gate->bgr[2]);
    const float g2 = static_cast<float>(gate->max_dist_levels * gate->max_dist_levels);
    const bool chroma = gate->chroma_max > 0 && gb + gg + gr > 0;
    const float gs = std::max(1.0f, gb + gg + gr), cb = gb / gs, cg = gg / gs, cr = gr / gs;  // black gate: chroma off
    const float c2 = static_cast<float>(gate->chroma_max * gate->chroma_max), min_sum = static_cast<float>(gate->chroma_min_sum);
    const bool reject = gate->chroma_reject > 0 && gb + gg + gr >= min_sum;
    const float rj2 = static_cast<float>(gate->chroma_reject * gate->chroma_reject);
    for (int y = 0; y < bin.rows; ++y) {
      uchar* row = bin.ptr<uchar>(y);
      const uchar* src = bgr.ptr<uchar>(roi.y + y) + 3 * roi.x;
      for (int x = 0; x < bin.cols; ++x) {
        if (!row[x]) continue;
        const float b = src[3 * x] - gb, g = src[3 * x + 1] - gg, r = src[3 * x + 2] - gr;
        if (b * b + g * g + r * r <= g2) {
          if (reject) {
            const float s = static_cast<float>(src[3 * x]) + src[3 * x + 1] + src[3 * x + 2];
            const float db = src[3 * x] / std::max(s, 1.0f) - cb, dg = src[3 * x + 1] / std::max(s, 1.0f) - cg, dr = src[3 * x + 2] / std::max(s, 1.0f) - cr;
            if (s >= min_sum && db * db + dg * dg + dr * dr > rj2) row[x] = 0;
          }
          continue;
        }
        if (chroma) {
          const float s = static_cast<float>(src[3 * x]) + src[3 * x + 1] + src[3 * x + 2];
          if (s >= min_sum) {
            const float db = src[3 * x] / s - cb, dg = src[3 * x + 1] / s - cg, dr = src[3 * x + 2] / s - cr;
            if (db * db + dg * dg + dr * dr <= c2) continue;
          }
        }
        row[x] = 0;
      }
    }
  }
  if (power.close_radius_px > 0) {
    const int k = 2 * power.close_radius_px + 1;
    cv::morphologyEx(bin, bin, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
    if (circle)  // closing must not reach outside the circle
      for (int y = 0; y < bin.rows; ++y) {
        uchar* row = bin.ptr<uchar>(y);
        const double dy = roi.y + y - region.centre_px.y();
        for (int x = 0; x < bin.cols; ++x) {
          const double dx = roi.x + x - region.centre_px.x();
          if (dx * dx + dy * dy > r2) row[x] = 0;
        }
      }
  }
  cv::Mat labels;
  const int n = cv::connectedComponents(bin, labels, 8, CV_32S);
  if (n <= 1) return blobs;
  // Sums over the pixels of one end's outer quarter, in main-axis coordinates s (along) and t
  // (across): the local centre line t = α + β·s and the bar's width there come from them.
  struct EndSums {
    double t = 0, t2 = 0, s = 0, s2 = 0, st = 0;  // Σt, Σt², Σs, Σs², Σs·t
    int n = 0;
    void Add(double si, double ti) {
      t += ti;
      t2 += ti * ti;
      s += si;
      s2 += si * si;
      st += si * ti;
      ++n;
    }
  };
  struct Acc {
    double w = 0, wx = 0, wy = 0, wxx = 0, wxy = 0, wyy = 0;
    double pw = 0;  // Σ power
    double dsum = 0;  // Σ colour distance
    int px = 0, rim = 0, circle_rim = 0;
    Eigen::Vector3d bgr = Eigen::Vector3d::Zero();
    double bgr2 = 0;  // Σ |colour|²
    double pmin = 1e300, pmax = -1e300;
    Eigen::Vector2d smin = Eigen::Vector2d::Zero(), smax = Eigen::Vector2d::Zero();
    int nmin = 0, nmax = 0;
    EndSums plus, minus;  // the outer quarters at the + / − ends
  };
  std::vector<Acc> acc(n);
  const float inv_peak = static_cast<float>(1.0 / peak);
  const cv::Rect full(0, 0, bgr.cols, bgr.rows);
  for (int y = 0; y < p.rows; ++y) {
    const int* lr = labels.ptr<int>(y);
    const float* pr = p.ptr<float>(y);
    const uchar* src = bgr.ptr<uchar>(roi.y + y) + 3 * roi.x;
    const double dy = roi.y + y - region.centre_px.y();
    for (int x = 0; x < p.cols; ++x) {
      const int l = lr[x];
      if (l == 0) continue;
      Acc& a = acc[l];
      const double pn = pr[x] * inv_peak;
      const double w = power.uniform_moments ? 1.0 : pn, X = x, Y = y;
      a.w += w;
      a.wx += w * X;
      a.wy += w * Y;
      a.wxx += w * X * X;
      a.wxy += w * X * Y;
      a.wyy += w * Y * Y;
      a.pw += pn;
      a.dsum += distance_of(pr[x]);
      const Eigen::Vector3d c(src[3 * x], src[3 * x + 1], src[3 * x + 2]);
      a.bgr += c;
      a.bgr2 += c.squaredNorm();
      ++a.px;
      const int gx = roi.x + x, gy = roi.y + y;
      bool rim = ranges.image_border_is_rim && (gx == 0 || gy == 0 || gx == full.width - 1 || gy == full.height - 1);
      if (circle) {
        const double dx = gx - region.centre_px.x();
        const bool on_circle = dx * dx + dy * dy > rim_r2;
        rim = rim || on_circle;
        a.circle_rim += on_circle;
      }
      if (rim) ++a.rim;
    }
  }
  std::vector<Eigen::Vector2d> axis(n, Eigen::Vector2d::UnitX()), cen(n, Eigen::Vector2d::Zero());
  std::vector<double> mx_of(n, 0.0), my_of(n, 0.0);
  blobs.reserve(n - 1);
  std::vector<int> blob_of(n, -1);
  for (int l = 1; l < n; ++l) {
    const Acc& a = acc[l];
    if (a.px < 2 || a.w <= 0) continue;
    PowerBlob b;
    const double mx = a.wx / a.w, my = a.wy / a.w;
    Eigen::Matrix2d M;
    M(0, 0) = a.wxx / a.w - mx * mx + 1.0 / 12.0;  // + pixel quantisation variance
    M(1, 1) = a.wyy / a.w - my * my + 1.0 / 12.0;
    M(0, 1) = M(1, 0) = a.wxy / a.w - mx * my;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(M);  // Eq. 2 (symmetric: SVD = eigen)
    const double l1 = std::max(eig.eigenvalues()[1], 1e-12), l2 = std::max(eig.eigenvalues()[0], 1e-12);
    b.centroid = Eigen::Vector2d(mx + roi.x, my + roi.y);
    b.area_px = a.px;
    b.energy_density = a.pw / a.px;
    b.mean_bgr = a.bgr / a.px;
    b.colour_spread = std::sqrt(std::max(0.0, a.bgr2 / a.px - b.mean_bgr.squaredNorm()));
    b.rim_px = a.rim;
    b.circle_rim_px = a.circle_rim;
    b.eigen_ratio = l1 / l2;
    b.main_axis = eig.eigenvectors().col(1).normalized();
    b.sigma1_px = std::sqrt(l1);
    b.sigma2_px = std::sqrt(l2);
    if (b.area_px < ranges.min_area_px || b.area_px > ranges.max_area_px) b.rejected_by = "area";
    else if (b.energy_density < ranges.min_energy_density) b.rejected_by = "energy_density";
    else if (b.eigen_ratio < ranges.min_eigen_ratio || b.eigen_ratio > ranges.max_eigen_ratio) b.rejected_by = "eigen_ratio";
    else if (ranges.max_rim_px_per_sqrt_area > 0 && a.rim > ranges.max_rim_px_per_sqrt_area * std::sqrt(b.area_px))
      b.rejected_by = "border";
    b.accepted = b.rejected_by.empty();
    axis[l] = b.main_axis;
    cen[l] = Eigen::Vector2d(mx, my);
    mx_of[l] = mx;
    my_of[l] = my;
    blob_of[l] = static_cast<int>(blobs.size());
    blobs.push_back(b);
  }
  std::vector<float> plevel(n, 0.0f);
  for (int l = 1; l < n; ++l) {
    if (acc[l].px == 0) continue;
    const double level = 0.5 * (thr_d + acc[l].dsum / acc[l].px);
    plevel[l] = static_cast<float>(std::pow(level * level / kFull, power.exponent_n));
  }
  // Extremes along the main axis (two passes: range, then the pixels within 1 px of each end).
  for (int pass = 0; pass < 2; ++pass) {
    for (int y = 0; y < p.rows; ++y) {
      const int* lr = labels.ptr<int>(y);
      for (int x = 0; x < p.cols; ++x) {
        const int l = lr[x];
        if (l == 0 || blob_of[l] < 0) continue;
        Acc& a = acc[l];
        // Ends at the half-contrast level between the threshold and the blob's mean contrast:
        // partly covered boundary pixels (blur, anti-aliasing) above the threshold but below half
        // contrast do not extend the ends.
        if (p.at<float>(y, x) < plevel[l]) {
          const bool boundary = !power.half_contrast_boundary_only || x == 0 || y == 0 || x + 1 == p.cols ||
                                y + 1 == p.rows || lr[x - 1] != l || lr[x + 1] != l || labels.ptr<int>(y - 1)[x] != l ||
                                labels.ptr<int>(y + 1)[x] != l;
          if (boundary) continue;
        }
        const double s = axis[l].x() * (x - cen[l].x()) + axis[l].y() * (y - cen[l].y());
        if (pass == 0) {
          a.pmin = std::min(a.pmin, s);
          a.pmax = std::max(a.pmax, s);
        } else {
          // Width near each end (the outer quarter of the length): the lever's own thickness.
          const double t = -axis[l].y() * (x - cen[l].x()) + axis[l].x() * (y - cen[l].y());
          const double q = 0.25 * (a.pmax - a.pmin);
          if (s >= a.pmax - q) a.plus.Add(s, t);
          if (s <= a.pmin + q) a.minus.Add(s, t);
          if (s >= a.pmax - 1.0) {
            a.smax.x() += s;
            ++a.nmax;
          }
          if (s <= a.pmin + 1.0) {
            a.smin.x() += s;
            ++a.nmin;
          }
        }
      }
    }
  }
  for (int l = 1; l < n; ++l) {
    if (blob_of[l] < 0) continue;
    const Acc& a = acc[l];
    PowerBlob& b = blobs[blob_of[l]];
    // On the main axis through the centroid (the handle's centre line), at the mean projection
    // of the pixels within 1 px of each extreme; pixel centres lie half a pixel inside the boundary.
    double sp = a.smax.x() / std::max(1, a.nmax) + 0.5, sm = a.smin.x() / std::max(1, a.nmin) - 0.5;
    // Across the axis: the ends lie on the centre line of the blob's own outer quarter at each end
    // (the lever's centre line at its tip), not on the main axis through the whole blob's centroid,
    // which the rosette and neck at the other end pull sideways.
    // The centre line there: least-squares line t = α + β·s through the outer quarter's pixels
    // (the quarter is cut across the tilted main axis, so its mean t is not the line at the end),
    // evaluated at the end; its residual spread is the bar's width (below).
    struct LocalLine {
      double at_end = 0, width = 0;
    };
    auto local_line = [](const EndSums& e, double s_end) {
      const double S = e.s, SS = e.s2, T = e.t, TT = e.t2, ST = e.st;
      const int k = e.n;
      LocalLine r;
      if (k < 3) return r;
      const double den = k * SS - S * S;
      const double beta = std::abs(den) > 1e-9 ? (k * ST - S * T) / den : 0.0, alpha = (T - beta * S) / k;
      r.at_end = alpha + beta * s_end;
      // Residual variance: Σ(t − α − βs)² / k (uniform bar: var = W²/12).
      const double res = (TT - 2 * alpha * T - 2 * beta * ST + k * alpha * alpha + 2 * alpha * beta * S + beta * beta * SS) / k;
      r.width = std::sqrt(std::max(0.0, 12.0 * res));
      return r;
    };
    const LocalLine line_plus = local_line(a.plus, sp);
    const LocalLine line_minus = local_line(a.minus, sm);
    const double lat_plus = power.ends_on_local_centre_line ? line_plus.at_end : 0.0;
    const double lat_minus = power.ends_on_local_centre_line ? line_minus.at_end : 0.0;
    if (b.accepted) {
      // Sub-pixel: where the colour-distance profile along lines parallel to the main axis (within
      // ±σ2 of it) crosses half the blob's mean contrast, searched ±1.5 px around each end
      // (bilinear samples). On anti-aliased or blurred edges this removes the pixel quantisation.
      const double half = 0.5 * a.dsum / a.px;
      const Eigen::Vector2d c(mx_of[l] + roi.x, my_of[l] + roi.y), e = b.main_axis, nrm(-e.y(), e.x());
      auto dist_at = [&](const Eigen::Vector2d& q) {
        const int x0 = static_cast<int>(std::floor(q.x())), y0 = static_cast<int>(std::floor(q.y()));
        if (x0 < 0 || y0 < 0 || x0 + 1 >= bgr.cols || y0 + 1 >= bgr.rows) return -1.0;
        const double fx = q.x() - x0, fy = q.y() - y0;
        double v = 0;
        for (int k = 0; k < 4; ++k) {
          const int xx = x0 + (k & 1), yy = y0 + (k >> 1);
          const uchar* px = bgr.ptr<uchar>(yy) + 3 * xx;
          const double db = px[0] - bg[0], dg = px[1] - bg[1], dr = px[2] - bg[2];
          v += ((k & 1) ? fx : 1 - fx) * ((k >> 1) ? fy : 1 - fy) * std::sqrt(db * db + dg * dg + dr * dr);
        }
        return v;
      };
      auto refine = [&](double s0, double dir, double lateral) {
        double acc_s = 0;
        int cnt = 0;
        const double w = std::max(0.0, std::min(1.0, b.sigma2_px));
        for (double o : {lateral - w, lateral, lateral + w}) {
          double prev = -1, prev_t = 0;
          for (double t = -1.5; t <= 1.5 + 1e-9; t += 0.25) {
            const double v = dist_at(c + (s0 + dir * t) * e + o * nrm);
            if (v < 0) break;
            if (prev >= half && v < half) {  // inside → outside crossing
              acc_s += s0 + dir * (prev_t + 0.25 * (prev - half) / std::max(1e-9, prev - v));
              ++cnt;
              break;
            }
            prev = v;
            prev_t = t;
          }
        }
        return cnt ? acc_s / cnt : s0;
      };
      sp = refine(sp, +1.0, lat_plus);
      sm = refine(sm, -1.0, lat_minus);
    }
    auto width = [](const EndSums& e) {
      if (e.n < 2) return 0.0;
      const double m = e.t / e.n;
      return std::sqrt(std::max(0.0, 12.0 * (e.t2 / e.n - m * m)));  // uniform bar: var = W²/12
    };
    b.width_plus_px = power.ends_on_local_centre_line && a.plus.n >= 3 ? line_plus.width : width(a.plus);
    b.width_minus_px = power.ends_on_local_centre_line && a.minus.n >= 3 ? line_minus.width : width(a.minus);
    const Eigen::Vector2d across(-b.main_axis.y(), b.main_axis.x());
    b.end_plus = b.centroid + sp * b.main_axis + lat_plus * across;
    b.end_minus = b.centroid + sm * b.main_axis + lat_minus * across;
    b.moment_end_plus = b.centroid + std::sqrt(3.0) * b.sigma1_px * b.main_axis;
    b.moment_end_minus = b.centroid - std::sqrt(3.0) * b.sigma1_px * b.main_axis;
  }
  std::sort(blobs.begin(), blobs.end(), [](const PowerBlob& a, const PowerBlob& b) {
    if (a.accepted != b.accepted) return a.accepted;
    return a.area_px * a.energy_density > b.area_px * b.energy_density;
  });
  return blobs;
}

std::vector<BlobMatch> MatchBlobs(const Rig& rig, const std::vector<PowerBlob>& left, const std::vector<PowerBlob>& right,
                                  const StereoMatchOptions& options) {
  options.Validate();
  std::vector<BlobMatch> cands;
  if (!rig.right || !rig.right_from_left) return cands;
  const Eigen::Matrix3d F = FundamentalMatrix(rig);
  for (int i = 0; i < static_cast<int>(left.size()); ++i) {
    if (!left[i].accepted) continue;
    const Eigen::Vector2d lu = rig.left.UndistortPixel(left[i].centroid);
    for (int j = 0; j < static_cast<int>(right.size()); ++j) {
      if (!right[j].accepted) continue;
      const double k = std::abs(left[i].main_axis.dot(right[j].main_axis));
      if (k <= options.k_min && left[i].eigen_ratio >= options.k_min_eigen_ratio && right[j].eigen_ratio >= options.k_min_eigen_ratio) continue;
      const double ratio = std::max(left[i].area_px, right[j].area_px) / std::max(1.0, std::min(left[i].area_px, right[j].area_px));
      if (ratio > options.max_area_ratio) continue;
      const Eigen::Vector2d ru = rig.right->UndistortPixel(right[j].centroid);
      // A blob elongated across the epipolar lines (a vertical bar) may be cut shorter in one view
      // (low contrast, a highlight gap): its centroid then moves along the axis by up to the
      // difference of the half extents across the rows, which the epipolar test allows.
      auto half_rows = [](const PowerBlob& b) { return 0.5 * std::abs(b.end_plus.y() - b.end_minus.y()); };
      const double epi = std::max(0.0, EpipolarDistancePx(F, lu, ru) - std::abs(half_rows(left[i]) - half_rows(right[j])));
      if (epi > options.max_epipolar_px) continue;
      const auto X = TriangulateStereo(rig, left[i].centroid, right[j].centroid);
      if (!X || X->z() < options.min_depth_m || X->z() > options.max_depth_m) continue;
      BlobMatch m;
      m.left = i;
      m.right = j;
      m.k = k;
      m.epipolar_px = epi;
      m.score = epi / options.max_epipolar_px + (1.0 - k) / std::max(1e-6, 1.0 - options.k_min) + std::log(ratio);
      cands.push_back(m);
    }
  }
  std::sort(cands.begin(), cands.end(), [](const BlobMatch& a, const BlobMatch& b) { return a.score < b.score; });
  std::vector<BlobMatch> out;
  std::vector<bool> used_l(left.size(), false), used_r(right.size(), false);
  for (const BlobMatch& m : cands) {
    if (used_l[m.left] || used_r[m.right]) continue;
    used_l[m.left] = used_r[m.right] = true;
    out.push_back(m);
  }
  return out;
}

InterestPoint BlobInterestPoint(const PowerBlob& blob, const Eigen::Vector2d& gamma_r_img, double min_eigen_ratio) {
  InterestPoint ip;
  if (blob.eigen_ratio < min_eigen_ratio) {
    ip.ip_px = ip.other_px = ip.ip_moment_px = ip.other_moment_px = blob.centroid;
    return ip;
  }
  // "Opposed direction": where the scalar product with Γ_R is most negative (ARMAR footnote 1).
  if (blob.main_axis.dot(gamma_r_img) < 0) {
    ip.ip_px = blob.end_plus;
    ip.other_px = blob.end_minus;
    ip.ip_moment_px = blob.moment_end_plus;
    ip.other_moment_px = blob.moment_end_minus;
  } else {
    ip.ip_px = blob.end_minus;
    ip.other_px = blob.end_plus;
    ip.ip_moment_px = blob.moment_end_minus;
    ip.other_moment_px = blob.moment_end_plus;
  }
  return ip;
}

}  // namespace ajar::stereo
