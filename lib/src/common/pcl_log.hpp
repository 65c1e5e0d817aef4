// Private to the modules that call PCL (ajar::features, ajar::pcd): applies the level of
// ajar::SetThirdPartyLogLevel to PCL's console before a call into PCL, since ajar::core, where the
// level is set, does not link PCL.
#pragma once

#include <pcl/console/print.h>

#include "ajar/core/logging.hpp"

namespace ajar::detail {

/// Sets pcl::console's verbosity from ThirdPartyLogLevel(); leaves it alone when never set.
inline void ApplyPclLogLevel() {
  const auto level = ThirdPartyLogLevel();
  if (!level) return;
  pcl::console::VERBOSITY_LEVEL v = pcl::console::L_INFO;
  switch (*level) {
    case LogLevel::kSilent: v = pcl::console::L_ALWAYS; break;
    case LogLevel::kError: v = pcl::console::L_ERROR; break;
    case LogLevel::kWarning: v = pcl::console::L_WARN; break;
    case LogLevel::kInfo: break;
  }
  pcl::console::setVerbosityLevel(v);
}

}  // namespace ajar::detail
