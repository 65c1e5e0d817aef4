// libFuzzer harness (issue 36): rig YAML, ajar::LoadRig (DESIGN §4 rig.yaml)
#include "fuzz_util.hpp"
#include "ajar/core/rig.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "rig.yaml", [](const auto& p) { (void)ajar::LoadRig(p); });
  return 0;
}
