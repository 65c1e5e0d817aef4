// Where ajar's models are found (issue 32): one resolver for the library and every `ajar`
// subcommand, so a model directory given once (--model-dir, AJAR_MODEL_DIR) holds for all of
// the detector, its profiles and re-scorer, the keypoint model and the location prior.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace ajar {

/// The folders searched for a model, in order: `model_dir` when given (then only it), else
/// $AJAR_MODEL_DIR when set, the installed share/ajar/models beside the library (found from the
/// loaded libajar_core, so a relocated install works), and the source tree's models/ (a build that
/// has not been installed). Folders that do not exist are left out.
/// Thread safety: reentrant (reads the environment).
std::vector<std::filesystem::path> ModelSearchPath(const std::filesystem::path& model_dir = {});

/// The first regular file `name` (e.g. "keypoints.json") in ModelSearchPath(model_dir);
/// std::nullopt when there is none.
std::optional<std::filesystem::path> FindModel(const std::string& name, const std::filesystem::path& model_dir = {});

/// FindModel, or std::runtime_error "no NAME found; looked in\n  DIR\n  ...\n<hint>" listing
/// every folder tried (and that AJAR_MODEL_DIR / --model-dir choose one).
std::filesystem::path RequireModel(const std::string& name, const std::filesystem::path& model_dir = {});

}  // namespace ajar
