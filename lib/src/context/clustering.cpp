#include "ajar/context/clustering.hpp"

#include <algorithm>
#include <Eigen/Core>
#include <limits>
#include <stdexcept>

namespace ajar::context {

void KMeansOptions::Validate() const {
  if (max_iterations < 1) throw std::invalid_argument("KMeansOptions.max_iterations must be >= 1");
  if (!(size_weight >= 0.0)) throw std::invalid_argument("KMeansOptions.size_weight must be >= 0");
  if (!(min_member_iou >= 0.0 && min_member_iou <= 1.0))
    throw std::invalid_argument("KMeansOptions.min_member_iou must be in [0, 1]");
}

void BandSearchOptions::Validate() const {
  if (!(band_half_height > 0.0)) throw std::invalid_argument("BandSearchOptions.band_half_height must be > 0");
  if (!(min_weight_ratio >= 0.0 && min_weight_ratio <= 1.0))
    throw std::invalid_argument("BandSearchOptions.min_weight_ratio must be in [0, 1]");
  if (!(max_overlap_iou >= 0.0 && max_overlap_iou <= 1.0))
    throw std::invalid_argument("BandSearchOptions.max_overlap_iou must be in [0, 1]");
  if (max_handles < 1) throw std::invalid_argument("BandSearchOptions.max_handles must be >= 1");
}

namespace {
using Vec4 = Eigen::Vector4d;
Vec4 Feature(const Box2d& b, double sw) { return {b.x + 0.5 * b.w, b.y + 0.5 * b.h, sw * b.w, sw * b.h}; }
Box2d ToBox(const Vec4& f, double sw, const Box2d& fallback) {
  const double w = sw > 0 ? f[2] / sw : fallback.w, h = sw > 0 ? f[3] / sw : fallback.h;
  return {f[0] - 0.5 * w, f[1] - 0.5 * h, w, h};
}
}  // namespace

std::vector<DetectionCluster> ClusterDetections(const std::vector<Detection>& raw, const std::vector<Detection>& seeds,
                                                const KMeansOptions& options) {
  options.Validate();
  const std::size_t k = seeds.size();
  if (k == 0 || raw.empty()) return {};
  const double sw = options.size_weight;
  std::vector<Vec4> centre(k);
  for (std::size_t c = 0; c < k; ++c) centre[c] = Feature(seeds[c].box, sw);
  std::vector<Vec4> x(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) x[i] = Feature(raw[i].box, sw);
  std::vector<int> assign(raw.size(), -2);  // -1 = in no cluster
  for (int it = 0; it < options.max_iterations; ++it) {
    bool changed = false;
    for (std::size_t i = 0; i < raw.size(); ++i) {
      int best = 0;
      double bd = std::numeric_limits<double>::infinity();
      for (std::size_t c = 0; c < k; ++c) {
        const double d = (x[i] - centre[c]).squaredNorm();
        if (d < bd) bd = d, best = static_cast<int>(c);
      }
      if (options.min_member_iou > 0 && IoU(raw[i].box, ToBox(centre[static_cast<std::size_t>(best)], sw, seeds[static_cast<std::size_t>(best)].box)) < options.min_member_iou)
        best = -1;
      if (assign[i] != best) assign[i] = best, changed = true;
    }
    // Confidence-weighted means; an empty cluster keeps its centre.
    std::vector<Vec4> sum(k, Vec4::Zero());
    std::vector<double> wsum(k, 0.0);
    for (std::size_t i = 0; i < raw.size(); ++i) {
      if (assign[i] < 0) continue;
      const double w = std::max(raw[i].score, 1e-9);
      sum[assign[i]] += w * x[i];
      wsum[assign[i]] += w;
    }
    for (std::size_t c = 0; c < k; ++c)
      if (wsum[c] > 0) centre[c] = sum[c] / wsum[c];
    if (!changed && it > 0) break;
  }
  std::vector<DetectionCluster> out(k);
  for (std::size_t i = 0; i < raw.size(); ++i) {
    if (assign[i] < 0) continue;
    out[assign[i]].weight += raw[i].score;
    out[assign[i]].members += 1;
  }
  std::vector<DetectionCluster> kept;
  for (std::size_t c = 0; c < k; ++c) {
    if (out[c].members == 0) continue;
    const Vec4& f = centre[c];
    const double w = sw > 0 ? f[2] / sw : seeds[c].box.w, h = sw > 0 ? f[3] / sw : seeds[c].box.h;
    out[c].box = Box2d{f[0] - 0.5 * w, f[1] - 0.5 * h, w, h};
    out[c].score = out[c].weight / (1.0 + out[c].weight);
    kept.push_back(out[c]);
  }
  std::stable_sort(kept.begin(), kept.end(), [](const auto& a, const auto& b) { return a.weight > b.weight; });
  return kept;
}

std::vector<DetectionCluster> SelectHandlesInBand(const std::vector<DetectionCluster>& clusters,
                                                  const BandSearchOptions& options) {
  options.Validate();
  if (clusters.empty()) return {};
  std::vector<DetectionCluster> sorted = clusters;
  std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.weight > b.weight; });
  std::vector<DetectionCluster> out{sorted.front()};
  const DetectionCluster& first = sorted.front();
  const double cy0 = first.box.y + 0.5 * first.box.h;
  for (std::size_t i = 1; i < sorted.size() && static_cast<int>(out.size()) < options.max_handles; ++i) {
    const DetectionCluster& c = sorted[i];
    const double cy = c.box.y + 0.5 * c.box.h;
    if (std::abs(cy - cy0) > options.band_half_height * first.box.h) continue;
    if (c.weight < options.min_weight_ratio * first.weight) break;  // sorted: no heavier one follows
    bool overlaps = false;
    for (const auto& o : out) overlaps = overlaps || IoU(o.box, c.box) > options.max_overlap_iou;
    if (!overlaps) out.push_back(c);
  }
  return out;
}

std::vector<Detection> NonMaxSuppression(std::vector<Detection> dets, double iou_threshold) {
  std::stable_sort(dets.begin(), dets.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  std::vector<Detection> kept;
  for (const auto& d : dets) {
    bool ok = true;
    for (const auto& k : kept)
      if (k.class_name == d.class_name && IoU(k.box, d.box) > iou_threshold) { ok = false; break; }
    if (ok) kept.push_back(d);
  }
  return kept;
}

std::vector<Detection> ClustersToDetections(const std::vector<DetectionCluster>& clusters, const std::string& class_name) {
  std::vector<Detection> out;
  for (const auto& c : clusters) out.push_back(Detection{class_name, c.score, c.box});
  return out;
}

}  // namespace ajar::context

namespace ajar::context {

void ContextOptions::Validate() const {
  kmeans.Validate();
  band.Validate();
}

std::vector<Detection> ApplyContext(const std::vector<Detection>& nms, const std::vector<Detection>& raw,
                                    const ContextOptions& o, const LocationPrior* prior, const Rig* rig, int width,
                                    int height) {
  o.Validate();
  auto rescore = [&](const std::vector<Detection>& v) {
    if (!o.use_prior) return v;
    if (rig && rig->camera_height_m) return ApplyHeightPrior(v, *rig);
    if (prior) return ApplyLocationPrior(v, *prior, width, height);
    return v;
  };
  std::vector<Detection> seeds = rescore(nms);
  std::vector<Detection> out;
  if (o.use_kmeans && !seeds.empty()) {
    const std::vector<Detection> pool = raw.empty() ? seeds : rescore(raw);
    std::vector<DetectionCluster> clusters = ClusterDetections(pool, seeds, o.kmeans);
    if (o.use_band) clusters = SelectHandlesInBand(clusters, o.band);
    out = ClustersToDetections(clusters, seeds.front().class_name);
  } else {
    out = seeds;
    std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
    if (o.use_band && !out.empty()) {
      // Band search on single detections (weight = score).
      std::vector<DetectionCluster> c;
      for (const auto& d : out) c.push_back({d.box, d.score, d.score, 1});
      std::vector<Detection> sel;
      for (const auto& s : SelectHandlesInBand(c, o.band)) sel.push_back({out.front().class_name, s.score, s.box});
      out = sel;
    }
  }
  return out;
}

}  // namespace ajar::context
