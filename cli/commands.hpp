// Subcommands of the `ajar` tool. Each lives in its own cli/<name>.cpp, parses its options,
// calls the library and writes results; no algorithm lives in cli/.
#pragma once

#include <CLI/CLI.hpp>

namespace ajar::cli {

/// Shared flags of every subcommand.
struct GlobalFlags {
  bool quiet = false;  ///< --quiet: no progress on stderr
};

/// Each Add*Command registers a subcommand on `app`; its callback sets `exit_code`.
void AddCalibCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);
void AddInputsCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);
void AddSynthCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);
void AddTrackCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);  // ajar track (stereo)
void AddAxisCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);   // ajar axis (stereo)
void AddDetectCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);
void AddFeaturesCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);
void AddPriorCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);
void AddKeypointsCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);

}  // namespace ajar::cli
