#include "ajar/core/logging.hpp"

#include <pcl/console/print.h>

#include <opencv2/core/utils/logger.hpp>

namespace ajar {

void SetThirdPartyLogLevel(LogLevel level) {
  using pcl::console::VERBOSITY_LEVEL;
  using cv::utils::logging::LogLevel;
  VERBOSITY_LEVEL pcl_level = pcl::console::L_INFO;
  LogLevel cv_level = LogLevel::LOG_LEVEL_INFO;
  switch (level) {
    case ajar::LogLevel::kSilent: pcl_level = pcl::console::L_ALWAYS, cv_level = LogLevel::LOG_LEVEL_SILENT; break;
    case ajar::LogLevel::kError: pcl_level = pcl::console::L_ERROR, cv_level = LogLevel::LOG_LEVEL_ERROR; break;
    case ajar::LogLevel::kWarning: pcl_level = pcl::console::L_WARN, cv_level = LogLevel::LOG_LEVEL_WARNING; break;
    case ajar::LogLevel::kInfo: break;
  }
  pcl::console::setVerbosityLevel(pcl_level);
  cv::utils::logging::setLogLevel(cv_level);
}

}  // namespace ajar
