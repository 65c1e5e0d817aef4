// libFuzzer harness (issue 36): hand trajectory CSV, ajar::fusion::LoadTrajectoryCsv
#include "fuzz_util.hpp"
#include "ajar/fusion/fusion.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "hand.csv", [](const auto& p) { (void)ajar::fusion::LoadTrajectoryCsv(p); });
  return 0;
}
