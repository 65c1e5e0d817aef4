// The `ajar` command-line tool: parse, call the library, write ajar/1 JSON Lines.
#include <iostream>

#include "ajar/core/image_io.hpp"
#include "ajar/core/logging.hpp"
#include "ajar/core/version.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "ajar " + ajar::Version() +
          " - perception for robot door opening.\n"
          "Finds door handles and doors in images, depth, stereo and laser scans and estimates the\n"
          "handle axis point p1, push point p2, door normal v1, hinge axis and a 6-DoF task frame.\n"
          "Writes one ajar/1 JSON object per input (JSON Lines).\n\n"
          "Examples:\n"
          "  ajar calib show datasets/samples/mixed/rig.yaml\n"
          "  ajar inputs datasets/samples/mixed/frames --out out/inputs.jsonl\n"
          "  ajar synth --out /tmp/scenes --frames 20 --seed 7 --sensors stereo,depth,laser\n"
          "  ajar <subcommand> --help",
      "ajar"};
  app.require_subcommand(1);
  app.fallthrough();  // global flags (--quiet) may follow the subcommand
  app.set_version_flag("--version", "ajar " + ajar::Version());
  ajar::cli::GlobalFlags flags;
  // Third-party warnings (PCL's RANSAC on degenerate depth printed thousands of lines) are off;
  // their errors stay, unless --quiet.
  ajar::SetThirdPartyLogLevel(ajar::LogLevel::kError);
  app.add_flag_callback(
         "-q,--quiet",
         [&flags] {
           flags.quiet = true;
           ajar::SetThirdPartyLogLevel(ajar::LogLevel::kSilent);
         },
         "No progress output on stderr (and no PCL / OpenCV log lines)")
      ->trigger_on_parse();
  app.add_option("--model-dir", flags.model_dir,
                 "The folder every model is taken from (detector, profiles, re-scorer, keypoints.json, "
                 "handle_prior.json). Default: $AJAR_MODEL_DIR, else the installed share/ajar/models, else the "
                 "source tree's models/")
      ->check(CLI::ExistingDirectory)
      ->trigger_on_parse();  // set before the subcommand's callback, wherever it is on the line
  app.add_option_function<long long>(
         "--max-image-pixels", [](long long n) { ajar::SetDefaultMaxImagePixels(n); },
         "Images whose header declares more pixels are refused before decoding (a decompression bomb). "
         "Default 64000000, or $AJAR_MAX_IMAGE_PIXELS")
      ->check(CLI::Range(1LL, 1LL << 40))
      ->trigger_on_parse();
  int exit_code = 0;
  ajar::cli::AddCalibCommand(app, flags, exit_code);
  ajar::cli::AddInputsCommand(app, flags, exit_code);
  ajar::cli::AddSynthCommand(app, flags, exit_code);
  ajar::cli::AddTrackCommand(app, flags, exit_code);
  ajar::cli::AddAxisCommand(app, flags, exit_code);
  ajar::cli::AddDetectCommand(app, flags, exit_code);
  ajar::cli::AddFeaturesCommand(app, flags, exit_code);
  ajar::cli::AddPriorCommand(app, flags, exit_code);
  ajar::cli::AddKeypointsCommand(app, flags, exit_code);
  ajar::cli::AddEvalCommand(app, flags, exit_code);
  ajar::cli::AddBagCommand(app, flags, exit_code);
  // No NaN or infinity reaches the library through any floating-point option (CLI::Range and
  // CLI::PositiveNumber let NaN through); the options' own checks give their physical ranges.
  ajar::cli::RequireFiniteFloats(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Exit codes (docs/cli.md): 0 all fine, 1 some inputs failed, 2 usage or fatal error. CLI11's
    // own codes (105 for a failed check, ...) are folded into 2; --help and --version stay 0.
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const std::exception& e) {
    std::cerr << "ajar: error: " << e.what() << '\n';
    return 2;
  }
  return exit_code;
}
