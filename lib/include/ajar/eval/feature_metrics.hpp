// Key-feature errors against synthetic truth (DESIGN §6, issue 5's protocol; the numbers of
// eval/features_eval.py, now from the library so that `ajar eval features` gives them too): every
// truth handle (the frame's target by default) is matched to the result object of highest box IoU
// >= 0.5 in the line of the same image stem; a measured match has p1 / p2 errors (mm), the p1 error
// per axis of the truth task frame (KMR iiwa Table I), the v1 angle and the position NEES against
// its reported covariance.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"

namespace ajar {

/// Options of MatchFeatures.
struct FeatureEvalOptions {
  bool all_handles = false;  ///< every truth handle with a box, not only the frame's target (truth `target`)
  double match_iou = 0.5;    ///< a result object matches a truth handle at box IoU >= this
};

/// One truth handle and what the results made of it.
struct FeatureMatch {
  std::string image;                 ///< the truth line's image
  std::optional<int> frame;
  std::string type;                  ///< truth handle type (lever, knob, bar)
  double distance_m = 0;             ///< |p1| of the truth, camera frame
  bool matched = false, measured = false;
  bool truncated = false;            ///< truth: cut by the image border
  double visible = 1.0;              ///< truth visible fraction
  std::optional<std::string> reason;            ///< the match's reason when not measured
  std::optional<bool> type_ok, turn_ok;         ///< type; turn side of levers with a truth turn
  std::optional<double> p1_img_px;              ///< |p1_img error| of a match, pixels
  std::optional<double> p1_mm, p2_mm, v1_deg;   ///< measured matches
  std::optional<Eigen::Vector3d> p1_axis_mm;    ///< |p1 error| per axis of the truth task frame
  std::optional<double> nees;                   ///< e^T Σ^-1 e of p1 with the reported 3×3 position covariance
};

/// Matches truth handles to result objects (see the file comment). Lines are paired by image stem.
std::vector<FeatureMatch> MatchFeatures(const std::vector<FrameResult>& truth, const std::vector<FrameResult>& results,
                                        const FeatureEvalOptions& options = {});

/// Median, mean, 90th / 95th percentile (linear interpolation, as numpy.percentile) and worst of
/// a sample; NaN when empty.
struct ErrorStats {
  int n = 0;
  double median = std::numeric_limits<double>::quiet_NaN(), mean = median, p90 = median, p95 = median, worst = median;
};
ErrorStats Stats(std::vector<double> values);

/// The summary of eval/features_eval.py's table.
struct FeatureEvaluation {
  int targets = 0, matched = 0, measured = 0;
  ErrorStats p1_mm, p2_mm, v1_deg, p1_img_px, nees;
  Eigen::Vector3d p1_axis_mae_mm = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double within_2cm = std::numeric_limits<double>::quiet_NaN();           ///< p1 < 20 mm over all targets (lost = failure)
  double within_2cm_measured = std::numeric_limits<double>::quiet_NaN();  ///< over measured targets
  double nees_in95 = std::numeric_limits<double>::quiet_NaN();            ///< fraction with NEES < χ²₃(0.95) = 7.81
  double turn_accuracy = std::numeric_limits<double>::quiet_NaN(), type_accuracy = turn_accuracy;
  int turn_n = 0;
};
FeatureEvaluation SummariseFeatures(const std::vector<FeatureMatch>& matches);

/// JSON summary (counts, stats, rates, and every match) and a Markdown table.
nlohmann::ordered_json FeatureEvaluationJson(const FeatureEvaluation& evaluation, const std::vector<FeatureMatch>& matches);
std::string FeatureEvaluationMarkdown(const FeatureEvaluation& evaluation);

/// The cumulative distribution of the p1 error (measured targets; the curve ends at the measured
/// fraction of all targets, so lost handles show as the gap to 1), with the 2 cm line, on a white
/// width × height picture.
cv::Mat DrawP1ErrorCdf(const std::vector<FeatureMatch>& matches, int width = 800, int height = 600);

}  // namespace ajar
