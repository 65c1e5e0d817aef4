// Numbers in error messages (internal): std::to_string(1e300) is a 300-digit string and
// std::to_string(1e-300) is "0.000000", so a message about a bad value showed neither.
#pragma once

#include <cstdio>
#include <string>

namespace ajar::detail {

/// `v` with 6 significant digits ("%.6g": 525, 0.09, 1e+300, 1e-300, nan).
inline std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace ajar::detail
