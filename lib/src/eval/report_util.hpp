// Formatting shared by the evaluation reports (detection and feature metrics); internal.
#pragma once

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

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

}  // namespace ajar::detail
