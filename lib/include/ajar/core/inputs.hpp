// Input iteration for batch runs: files and folders, companions by stem, progress, failures.
#pragma once

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace ajar {

/// How CollectInputs() walks its arguments.
struct InputOptions {
  bool recursive = false;  ///< descend into sub-folders of folder arguments
  /// Extensions (lower case, with dot) of image inputs inside folders; files given by name are
  /// always inputs whatever their extension. Empty = ImageExtensions().
  std::vector<std::string> extensions;
};

/// One input image with its companions, found by stem in the same folder (DESIGN §5):
/// `<stem>_right.*` (right camera), `<stem>_depth.*` (depth), `<stem>_scan.csv|json` (laser),
/// `<stem>.pcd` / `<stem>_cloud.pcd` (point cloud). Companions are never inputs themselves.
struct InputItem {
  std::filesystem::path image;  ///< the (left / mono) image, as given or found
  std::string stem;             ///< file stem, e.g. "000012"
  std::optional<std::filesystem::path> right, depth, scan, cloud;
  std::optional<std::filesystem::path> gravity;  ///< <stem>_gravity.json (LoadGravityJson)
  /// Set when the argument itself is unusable (missing path); the batch records it as an error line.
  std::optional<std::string> error;
};

/// True when a file stem names a companion (ends in _right, _depth, _scan, _cloud or _gravity).
bool IsCompanionStem(const std::string& stem);

/// Expands files and folders into a sorted list of inputs (folders sorted by name, arguments in
/// the order given). A missing argument gives an item with `error` set instead of throwing, so a
/// batch goes on.
std::vector<InputItem> CollectInputs(const std::vector<std::filesystem::path>& paths, const InputOptions& options = {});

/// Progress on stderr: a redrawn bar on a terminal, a line every `line_every_s` seconds (and at
/// the end) otherwise; silent when disabled (--quiet).
/// Thread safety: not thread-safe; tick it from the thread that runs the batch.
class Progress {
 public:
  /// `total` items labelled `what` ("images", "frames").
  Progress(std::size_t total, std::string what, bool enabled, double line_every_s = 5.0);
  /// Marks one item done (failed or not).
  void Tick(bool failed = false);
  /// Prints the final line (count, failures, items/s). Called by the destructor if not before.
  void Finish();
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  /// Items per second so far.
  double Rate() const;

 private:
  void Draw(bool final_line);
  std::size_t total_, done_ = 0, failed_ = 0;
  std::string what_;
  bool enabled_, tty_, finished_ = false;
  double line_every_s_;
  std::chrono::steady_clock::time_point start_, last_;
};

/// Failures of a batch, for the summary at the end.
struct BatchReport {
  std::size_t processed = 0;                                    ///< inputs attempted
  std::vector<std::pair<std::string, std::string>> failures;    ///< (input, reason)
  /// Records an outcome.
  void Add(const std::string& input, const std::optional<std::string>& error);
  /// Prints "N inputs, M failed" and the failed inputs to stderr; returns the process exit code
  /// (0 when nothing failed, 1 otherwise).
  int Summarise(const std::string& what) const;
};

}  // namespace ajar
