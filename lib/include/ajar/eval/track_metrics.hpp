// Tracker and door-axis errors against synthetic truth (issue 35's `ajar eval track`; the measures
// of eval/stereo_eval.cpp, from ajar/1 files): each line of `ajar track` or `ajar axis` is paired with
// the truth line of the same frame (its `frame`, else its image stem); the tracked handle (the
// line's first handle object with source "stereo") is compared with the truth's target handle:
// M_p error (mm), I_p image error (px), the status on frames where the handle is visible; the
// line's door axis with the truth hinge: direction angle (°) and position, the distance between
// the two axes at the truth hinge point (mm, stereo::LineDistanceAt as in stereo_eval.cpp).
#pragma once

#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/output.hpp"
#include "ajar/eval/feature_metrics.hpp"

namespace ajar {

/// Options of MatchTrack.
struct TrackEvalOptions {
  double visible_min = 0.5;   ///< a truth handle counts as visible above this visible fraction (issue 33)
  double far_error_m = 0.10;  ///< a measured M_p further than this from the truth is a gross error
};

/// One frame: the truth's target handle and what the tracker made of it.
struct TrackMatch {
  std::string image;
  int frame = 0;
  bool has_truth_handle = false;   ///< the truth line has a target handle
  double visible = 0;              ///< its visible fraction
  std::string status;              ///< measured | predicted | lost | "" (no handle object, or an error line)
  std::optional<double> mp_mm;     ///< |M_p - truth mp| of a measured frame
  std::optional<double> ip_img_px; ///< |I_p image - truth ip_img| of a measured frame
  std::optional<double> hinge_deg, hinge_mm;  ///< the line's door axis vs the truth hinge
};

/// Pairs result lines with truth lines (see the file comment). Lines without a truth partner are
/// left out; `unmatched` (when given) receives their count.
std::vector<TrackMatch> MatchTrack(const std::vector<FrameResult>& truth, const std::vector<FrameResult>& results,
                                   const TrackEvalOptions& options = {}, int* unmatched = nullptr);

/// The summary of a sequence: counts, the measured fraction on visible frames and the error stats.
struct TrackEvaluation {
  int frames = 0, visible = 0, visible_measured = 0, measured = 0, predicted = 0, lost = 0;
  double visible_measured_fraction = std::numeric_limits<double>::quiet_NaN();
  ErrorStats mp_mm, ip_img_px, hinge_deg, hinge_mm;
  int mp_gross = 0;  ///< measured frames with M_p error > TrackEvalOptions::far_error_m
  double mp_gross_fraction = std::numeric_limits<double>::quiet_NaN();
  int longest_unmeasured_visible_run = 0;  ///< frames in a row with the handle visible and not measured
};
TrackEvaluation SummariseTrack(const std::vector<TrackMatch>& matches, const TrackEvalOptions& options = {});

/// JSON summary (counts, stats and every frame) and a Markdown table.
nlohmann::ordered_json TrackEvaluationJson(const TrackEvaluation& evaluation, const std::vector<TrackMatch>& matches);
std::string TrackEvaluationMarkdown(const TrackEvaluation& evaluation, const TrackEvalOptions& options = {});

/// M_p error per frame (measured frames; predicted frames' status marked below the axis, grey
/// bands where the handle is not visible), with the gross-error line, on a white picture.
cv::Mat DrawTrackErrors(const std::vector<TrackMatch>& matches, const TrackEvalOptions& options = {}, int width = 900,
                        int height = 420);

}  // namespace ajar
