// The detector's small model-file readers (internal to ajar::detect; the fuzz harnesses in fuzz/
// call them directly): the ONNX graph input shape, the class names file, the detector's and the
// re-scorer's JSON sidecars. Each parser works on bytes and names `file` in its errors.
#pragma once

#include "ajar/detect/detector.hpp"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace ajar::detail {

/// The graph's first real input (not an initializer) of an ONNX ModelProto.
struct OnnxInput {
  std::string name;
  std::vector<std::int64_t> dims;  ///< -1 = symbolic / unknown
};

/// ModelProto.graph.input[*].type.tensor_type.shape from serialized protobuf bytes; nullopt when the
/// bytes do not parse or no input has a shape. Hand-written because it is the only protobuf read
/// in ajar (libprotobuf + the ONNX schema would be a dependency for ~60 lines; OpenCV's importer
/// does not expose the declared input shape).
std::optional<OnnxInput> ParseOnnxInput(const std::uint8_t* bytes, std::size_t size);
/// ParseOnnxInput on a file's bytes.
std::optional<OnnxInput> ReadOnnxInput(const std::filesystem::path& path);

/// One class name per non-empty line (trimmed). Throws std::runtime_error naming `file` when there
/// is none, or when a name holds a NUL or control byte.
std::vector<std::string> ParseNames(std::string_view text, const std::string& file);
/// ParseNames on a file; throws when it cannot be read.
std::vector<std::string> ReadNames(const std::filesystem::path& path);

/// Largest network input side a sidecar or option may give (px; DetectorOptions::input_size_px has
/// the same bound): 8192² × 3 floats = 805 MB.
inline constexpr int kMaxInputSidePx = 8192;

/// What a detector's `<stem>.json` sidecar (models/train.py) says; absent keys stay empty.
struct ModelSidecar {
  std::optional<int> input_size;      ///< "input_size": integer in [8, kMaxInputSidePx]
  std::vector<std::string> classes;   ///< "classes": array of non-empty strings
  std::optional<OutputLayout> layout; ///< "layout": auto | ajar | yolov5 | yolov8
};

/// Checks a detector sidecar (parsed JSON); throws std::runtime_error naming `file` and the key on a
/// non-object, or a key of the wrong type or range.
ModelSidecar ParseModelSidecar(const nlohmann::json& sidecar, const std::string& file);

/// What a re-scorer's sidecar (models/tools/train_rescorer.py) says.
struct RescorerSidecar {
  RescorerCropSpec crop;
  std::optional<double> alpha;  ///< "alpha" in [0, 1]; may be absent (then the option must give it)
};

/// Checks a re-scorer sidecar (parsed JSON): numbers crop_size (integer, 4–1024), context (0.1–100),
/// min_side_px (0–1e5), optional alpha (0–1) and boolean flip_average. Throws std::runtime_error naming
/// `file` and the key.
RescorerSidecar ParseRescorerSidecar(const nlohmann::json& sidecar, const std::string& file);

}  // namespace ajar::detail
