// libFuzzer harness (issue 36): detector and re-scorer JSON sidecars (lib/src/detect/model_files.hpp)
#include "fuzz_util.hpp"
#include "detect/model_files.hpp"

#include <nlohmann/json.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;  // not JSON: the file readers report it through ReadJsonFile
  }
  ajar::fuzz::ExpectCleanRead([&] { (void)ajar::detail::ParseModelSidecar(j, "model.json"); }, "model.json");
  ajar::fuzz::ExpectCleanRead([&] { (void)ajar::detail::ParseRescorerSidecar(j, "rescorer.json"); }, "rescorer.json");
  return 0;
}
