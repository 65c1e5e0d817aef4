// Formatting shared by the evaluation reports (detection, feature and track metrics); internal.
#pragma once

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "ajar/eval/feature_metrics.hpp"

namespace ajar::detail {

/// A finite number as JSON, anything else as null (nlohmann would write NaN as null anyway; this
/// says so where the reports are built).
inline nlohmann::ordered_json JsonNumber(double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr); }

/// `v` with `digits` decimals for a Markdown table; "–" when not finite.
inline std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

/// The file stem of an ajar/1 line's image: how result lines are paired with truth lines.
inline std::string ImageStem(const std::string& image) { return std::filesystem::path(image).stem().string(); }

/// A truth-only boolean of an object (`target`, `truncated`): true only when present and true.
inline bool TruthFlag(const ObjectResult& o, const char* key) {
  const auto it = o.extra.find(key);
  return it != o.extra.end() && it->is_boolean() && it->get<bool>();
}

/// Error statistics as JSON: n, median, mean, p90, p95, worst (null where not finite).
inline nlohmann::ordered_json StatsJson(const ErrorStats& s) {
  return {{"n", s.n}, {"median", JsonNumber(s.median)}, {"mean", JsonNumber(s.mean)}, {"p90", JsonNumber(s.p90)},
          {"p95", JsonNumber(s.p95)}, {"worst", JsonNumber(s.worst)}};
}

}  // namespace ajar::detail
