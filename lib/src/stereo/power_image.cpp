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
                                      const BlobRanges& ranges, const std::optional<Eigen::Vector3d>& background_bgr) {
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
  // Circle mask, peak and statistics in one pass.
  double peak = 0, sum = 0, sum2 = 0;
  int count = 0;
  for (int y = 0; y < p.rows; ++y) {
    float* row = p.ptr<float>(y);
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
    }
  }
  if (count == 0 || peak < power.min_peak_power) return blobs;
  // Linear normalisation to the region's peak, adaptive threshold.
  const double mean = sum / count / peak;
  const double sd = std::sqrt(std::max(0.0, sum2 / count / (peak * peak) - mean * mean));
  const float thr = static_cast<float>(std::max(power.min_threshold, mean + power.threshold_sigma * sd) * peak);
  cv::Mat bin;
  cv::compare(p, thr, bin, cv::CMP_GT);
  cv::Mat labels;
  const int n = cv::connectedComponents(bin, labels, 8, CV_32S);
  if (n <= 1) return blobs;
  struct Acc {
    double w = 0, wx = 0, wy = 0, wxx = 0, wxy = 0, wyy = 0;
    int px = 0;
    double pmin = 1e300, pmax = -1e300;
    Eigen::Vector2d smin = Eigen::Vector2d::Zero(), smax = Eigen::Vector2d::Zero();
    int nmin = 0, nmax = 0;
  };
  std::vector<Acc> acc(n);
  const float inv_peak = static_cast<float>(1.0 / peak);
  for (int y = 0; y < p.rows; ++y) {
    const int* lr = labels.ptr<int>(y);
    const float* pr = p.ptr<float>(y);
    for (int x = 0; x < p.cols; ++x) {
      const int l = lr[x];
      if (l == 0) continue;
      Acc& a = acc[l];
      const double w = pr[x] * inv_peak, X = x, Y = y;
      a.w += w;
      a.wx += w * X;
      a.wy += w * Y;
      a.wxx += w * X * X;
      a.wxy += w * X * Y;
      a.wyy += w * Y * Y;
      ++a.px;
    }
  }
  std::vector<Eigen::Vector2d> axis(n, Eigen::Vector2d::UnitX()), cen(n, Eigen::Vector2d::Zero());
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
    b.energy_density = a.w / a.px;
    b.eigen_ratio = l1 / l2;
    b.main_axis = eig.eigenvectors().col(1).normalized();
    b.sigma1_px = std::sqrt(l1);
    b.sigma2_px = std::sqrt(l2);
    if (b.area_px < ranges.min_area_px || b.area_px > ranges.max_area_px) b.rejected_by = "area";
    else if (b.energy_density < ranges.min_energy_density) b.rejected_by = "energy_density";
    else if (b.eigen_ratio < ranges.min_eigen_ratio || b.eigen_ratio > ranges.max_eigen_ratio) b.rejected_by = "eigen_ratio";
    b.accepted = b.rejected_by.empty();
    axis[l] = b.main_axis;
    cen[l] = Eigen::Vector2d(mx, my);
    blob_of[l] = static_cast<int>(blobs.size());
    blobs.push_back(b);
  }
  // Extremes along the main axis (two passes: range, then the pixels within 1 px of each end).
  for (int pass = 0; pass < 2; ++pass) {
    for (int y = 0; y < p.rows; ++y) {
      const int* lr = labels.ptr<int>(y);
      for (int x = 0; x < p.cols; ++x) {
        const int l = lr[x];
        if (l == 0 || blob_of[l] < 0) continue;
        Acc& a = acc[l];
        const double s = axis[l].x() * (x - cen[l].x()) + axis[l].y() * (y - cen[l].y());
        if (pass == 0) {
          a.pmin = std::min(a.pmin, s);
          a.pmax = std::max(a.pmax, s);
        } else {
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
    const double sp = a.smax.x() / std::max(1, a.nmax) + 0.5, sm = a.smin.x() / std::max(1, a.nmin) - 0.5;
    b.end_plus = b.centroid + sp * b.main_axis;
    b.end_minus = b.centroid + sm * b.main_axis;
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
      if (k <= options.k_min) continue;
      const double ratio = std::max(left[i].area_px, right[j].area_px) / std::max(1.0, std::min(left[i].area_px, right[j].area_px));
      if (ratio > options.max_area_ratio) continue;
      const Eigen::Vector2d ru = rig.right->UndistortPixel(right[j].centroid);
      const double epi = EpipolarDistancePx(F, lu, ru);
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
