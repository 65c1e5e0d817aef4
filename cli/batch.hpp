// The batch loop every image subcommand shares: inputs -> per-item function -> ajar/1 lines,
// progress on stderr, failures recorded as "error" lines, summary and exit code at the end.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "ajar/core/inputs.hpp"
#include "ajar/core/output.hpp"
#include "commands.hpp"

namespace ajar::cli {

/// Common input options of batch subcommands.
struct BatchArgs {
  std::vector<std::string> inputs;  ///< files and folders
  bool recursive = false;
  std::string out = "-";  ///< JSONL file, "-" = stdout
};

/// Registers INPUT..., --recursive and --out on a subcommand.
void AddBatchOptions(CLI::App& sub, BatchArgs& args);

/// Runs `process` on every input; a thrown exception becomes that input's "error" line and the
/// batch goes on. Returns the exit code (0, or 1 when any input failed). `what` names the items
/// in progress output ("images").
int RunBatch(const BatchArgs& args, const GlobalFlags& flags, const std::string& what,
             const std::function<FrameResult(const InputItem&)>& process);

}  // namespace ajar::cli
