#include "ajar/core/json_file.hpp"
#include "ajar/core/atomic_file.hpp"

#include <fstream>
#include <stdexcept>

namespace ajar {

nlohmann::json ReadJsonFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
}

void WriteJsonFile(const nlohmann::ordered_json& j, const std::filesystem::path& path, int indent) {
  WriteFileAtomically(path, j.dump(indent) + '\n');
}

}  // namespace ajar
