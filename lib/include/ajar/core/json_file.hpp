// Whole-file JSON reading and writing with errors that name the file (model files, sidecars,
// scans). JSON Lines files have their own reader/writer in output.hpp.
#pragma once

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace ajar {

/// Parses a JSON file. Throws std::runtime_error "FILE: cannot open" / "FILE: not valid JSON: why".
nlohmann::json ReadJsonFile(const std::filesystem::path& path);

/// Writes `j` (dumped with `indent`, -1 = one line) and a newline. Throws std::runtime_error
/// "FILE: cannot write" / "FILE: write failed".
void WriteJsonFile(const nlohmann::ordered_json& j, const std::filesystem::path& path, int indent = -1);

/// `j` as an int when it is a whole number in [lo, hi] (written 3 or 3.0); else throws
/// std::runtime_error "`what`: expected a whole number in lo..hi, got ...". nlohmann's get<int>() of
/// a number outside int's range (e.g. 3.2e66, found by fuzz/fuzz_location_prior.cpp) is undefined
/// behaviour, and of 2.7 silently 2.
template <class Json>
int JsonInt(const Json& j, const std::string& what, int lo, int hi) {
  const double v = j.is_number() ? j.template get<double>() : std::nan("");
  if (!(v >= lo && v <= hi && v == std::floor(v)))
    throw std::runtime_error(what + ": expected a whole number in " + std::to_string(lo) + ".." + std::to_string(hi) +
                             ", got " + j.dump());
  return static_cast<int>(v);
}

}  // namespace ajar
