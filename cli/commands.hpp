// Subcommands of the `ajar` tool. Each lives in its own cli/<name>.cpp, parses its options,
// calls the library and writes results; no algorithm lives in cli/.
#pragma once

#include <CLI/CLI.hpp>

namespace ajar::cli {

/// Shared flags of every subcommand.
struct GlobalFlags {
  bool quiet = false;  ///< --quiet: no progress on stderr
  std::string model_dir;  ///< --model-dir: the one folder models are taken from (ajar::ModelSearchPath)
};

/// A model file: `given` when not empty, else `name` in ajar::ModelSearchPath(flags.model_dir);
/// "" when none is found.
std::string FindModelFile(const std::string& given, const std::string& name, const GlobalFlags& flags);

/// A CLI11 check that a number is finite and in [lo, hi]. CLI::Range and CLI::PositiveNumber let
/// NaN through (every comparison with NaN is false), so `--frame-rate nan` passed them.
inline CLI::Validator FiniteRange(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        double v = 0;
        try {
          std::size_t used = 0;
          v = std::stod(s, &used);
          if (used != s.size()) return "'" + s + "' is not a number";
        } catch (const std::exception&) {
          return "'" + s + "' is not a number";
        }
        if (!(v >= lo && v <= hi)) return "'" + s + "' is not a finite number in [" + CLI::detail::to_string(lo) + ", " +
                                          CLI::detail::to_string(hi) + "]";
        return "";
      },
      "FINITE in [" + CLI::detail::to_string(lo) + " - " + CLI::detail::to_string(hi) + "]");
}

/// Adds a check to every floating-point option (CLI11 type name FLOAT) of `app` and its
/// subcommands that refuses NaN and infinities: "'nan' is not a finite number".
void RequireFiniteFloats(CLI::App& app);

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
void AddEvalCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);     // ajar eval detect
void AddBagCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code);      // ajar bag write (ROS 1)

}  // namespace ajar::cli
