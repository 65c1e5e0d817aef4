// libFuzzer harness (issue 36): handle location prior JSON, ajar::context::LoadLocationPrior
#include "fuzz_util.hpp"
#include "ajar/context/location_prior.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "prior.json", [](const auto& p) { (void)ajar::context::LoadLocationPrior(p); });
  return 0;
}
