// How loud the libraries under ajar are on stderr (PCL's console, OpenCV's logger). ajar reports
// its own problems in its results ("reason", "error", "warnings"); the third-party lines repeat
// them, thousands of times on degenerate depth (PCL's RANSAC), so a user can turn them down.
#pragma once

namespace ajar {

/// Levels of ThirdPartyLogLevel, from silent to everything.
enum class LogLevel { kSilent, kError, kWarning, kInfo };

/// Sets PCL's console verbosity (pcl::console::setVerbosityLevel) and OpenCV's log level
/// (cv::utils::logging::setLogLevel) for the whole process. `ajar` sets kError, and kSilent with
/// --quiet.
void SetThirdPartyLogLevel(LogLevel level);

}  // namespace ajar
