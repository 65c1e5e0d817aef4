// How loud the libraries under ajar are on stderr (PCL's console, OpenCV's logger). ajar reports
// its own problems in its results ("reason", "error", "warnings"); the third-party lines repeat
// them, thousands of times on degenerate depth (PCL's RANSAC), so a user can turn them down.
#pragma once

#include <optional>

namespace ajar {

/// Levels of ThirdPartyLogLevel, from silent to everything.
enum class LogLevel { kSilent, kError, kWarning, kInfo };

/// Sets OpenCV's log level (cv::utils::logging::setLogLevel) now and PCL's console verbosity
/// (pcl::console::setVerbosityLevel) for the whole process. `ajar` sets kError, and kSilent with
/// --quiet. ajar::core does not link PCL: the modules that call PCL (ajar::features, ajar::pcd)
/// apply the stored level before each call into it, so a process that never loads PCL never
/// pays for it.
/// Thread safety: may be called from any thread (the level is an atomic); the third-party
/// loggers themselves are process-wide.
void SetThirdPartyLogLevel(LogLevel level);

/// The level last given to SetThirdPartyLogLevel; nullopt when it was never called (the
/// third-party defaults are then left alone).
std::optional<LogLevel> ThirdPartyLogLevel();

}  // namespace ajar
