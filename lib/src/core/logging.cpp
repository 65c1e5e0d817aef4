#include "ajar/core/logging.hpp"

#include <atomic>
#include <opencv2/core/utils/logger.hpp>

namespace ajar {

namespace {
// -1 = never set; otherwise a LogLevel value.
std::atomic<int> g_level{-1};
}  // namespace

void SetThirdPartyLogLevel(LogLevel level) {
  using cv::utils::logging::LogLevel;
  LogLevel cv_level = LogLevel::LOG_LEVEL_INFO;
  switch (level) {
    case ajar::LogLevel::kSilent: cv_level = LogLevel::LOG_LEVEL_SILENT; break;
    case ajar::LogLevel::kError: cv_level = LogLevel::LOG_LEVEL_ERROR; break;
    case ajar::LogLevel::kWarning: cv_level = LogLevel::LOG_LEVEL_WARNING; break;
    case ajar::LogLevel::kInfo: break;
  }
  cv::utils::logging::setLogLevel(cv_level);
  g_level.store(static_cast<int>(level));
}

std::optional<LogLevel> ThirdPartyLogLevel() {
  const int v = g_level.load();
  if (v < 0) return std::nullopt;
  return static_cast<LogLevel>(v);
}

}  // namespace ajar
