// Whole-file JSON reading and writing with errors that name the file (model files, sidecars,
// scans). JSON Lines files have their own reader/writer in output.hpp.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>

namespace ajar {

/// Parses a JSON file. Throws std::runtime_error "FILE: cannot open" / "FILE: not valid JSON: why".
nlohmann::json ReadJsonFile(const std::filesystem::path& path);

/// Writes `j` (dumped with `indent`, -1 = one line) and a newline. Throws std::runtime_error
/// "FILE: cannot write" / "FILE: write failed".
void WriteJsonFile(const nlohmann::ordered_json& j, const std::filesystem::path& path, int indent = -1);

}  // namespace ajar
