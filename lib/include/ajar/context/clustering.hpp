// Clustering of raw detections and the two-handle band search (Klingbeil et al. §III-A,
// DESIGN §3.2.2–3).
#pragma once

#include <string>
#include <vector>

#include "ajar/context/location_prior.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"

namespace ajar::context {

/// Options of ClusterDetections().
struct KMeansOptions {
  int max_iterations = 20;     ///< Lloyd iterations (stops earlier when assignments settle)
  double size_weight = 0.5;    ///< weight of (w, h) against the centre (cx, cy) in the distance
  /// A raw detection joins its nearest cluster only when it overlaps the cluster's box by at least
  /// this IoU (0 = always, plain k-means); keeps low-score clutter elsewhere in the image from
  /// dragging the box.
  double min_member_iou = 0.3;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// One k-means cluster of raw detections.
struct DetectionCluster {
  Box2d box;              ///< confidence-weighted mean box of the members, pixels
  double weight = 0.0;    ///< sum of the members' confidences (Klingbeil: cluster weight)
  double score = 0.0;     ///< weight / (1 + weight): in [0, 1), ranks clusters exactly as the weight
  int members = 0;        ///< raw detections assigned
};

/// k-means over raw (pre-NMS, low threshold) detections in (cx, cy, w, h) space with k = the
/// number of NMS boxes, initialised at the NMS boxes (Klingbeil §III-A). Each cluster's weight
/// is the sum of its members' confidences and its box the confidence-weighted mean. Clusters
/// come back sorted by weight, heaviest first; empty clusters are dropped. Empty `seeds` gives
/// no clusters. Throws std::invalid_argument on bad options.
std::vector<DetectionCluster> ClusterDetections(const std::vector<Detection>& raw, const std::vector<Detection>& seeds,
                                                const KMeansOptions& options = {});

/// Options of SelectHandlesInBand().
struct BandSearchOptions {
  double band_half_height = 0.5;   ///< band: |cy − cy₀| ≤ band_half_height · h₀ (h₀ = heaviest box height)
  double min_weight_ratio = 0.3;   ///< a second handle needs weight ≥ ratio · heaviest weight
  double max_overlap_iou = 0.1;    ///< and must not overlap the first more than this IoU
  int max_handles = 2;             ///< Klingbeil: at most two handles (double doors)
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Two-handle band search (Klingbeil §III-A): the heaviest cluster, plus the heaviest other
/// cluster in the horizontal band at its height when its weight is high enough. Returns 0, 1 or
/// 2 clusters (heaviest first). Throws std::invalid_argument on bad options.
std::vector<DetectionCluster> SelectHandlesInBand(const std::vector<DetectionCluster>& clusters,
                                                  const BandSearchOptions& options = {});

/// Greedy non-maximum suppression of one class (boxes overlapping a kept, higher-scored box by
/// more than `iou_threshold` are dropped). Returns the kept detections sorted by score.
std::vector<Detection> NonMaxSuppression(std::vector<Detection> detections, double iou_threshold = 0.45);

/// Converts clusters to detections of `class_name` (score = cluster score, box = cluster box).
std::vector<Detection> ClustersToDetections(const std::vector<DetectionCluster>& clusters,
                                            const std::string& class_name = "handle");

}  // namespace ajar::context

namespace ajar::context {

/// Which context steps ApplyContext() runs (Klingbeil §III-A), for use and for the ablation.
/// Defaults: the prior re-weighting only. Measured with ajar's detector (eval/report.md, features
/// and context-ablation sections): k-means widens thin bar boxes (the weighted mean takes in
/// the larger raw candidates) and the band search drops every handle beyond two at one height
/// (cabinets with several fronts), so on rendered development frames (seeds 201, 202; depth)
/// the full recipe put 77.9 / 82.3 % of the target handles within 2 cm against 86.8 / 89.7 %
/// with the prior alone, and on DoorDetect test it lowers handle AP@0.5 from 0.279 to 0.083
/// (seventh-session detector; 0.270 to 0.079 with the eighth-session one).
/// Set use_kmeans and use_band for Klingbeil's full recipe (one door, at most two handles).
struct ContextOptions {
  bool use_prior = true;    ///< re-weight scores: height prior when the rig knows its height, else the location prior
  bool use_kmeans = false;  ///< k-means over the raw candidates seeded at the NMS boxes
  bool use_band = false;    ///< at most two handles, the second in the band of the first
  KMeansOptions kmeans;
  BandSearchOptions band;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// The context stage on one image's handle detections: `nms` (after NMS) and `raw` (pre-NMS
/// candidates; empty = use `nms`). `prior` and `rig` may be null (no re-weighting then). Returns
/// the handles sorted by score, highest first.
std::vector<Detection> ApplyContext(const std::vector<Detection>& nms, const std::vector<Detection>& raw,
                                    const ContextOptions& options, const LocationPrior* prior, const Rig* rig,
                                    int width, int height);

}  // namespace ajar::context
