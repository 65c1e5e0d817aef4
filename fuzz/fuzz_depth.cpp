// libFuzzer harness (issue 36): depth image, ajar::LoadDepthMetres
#include "fuzz_util.hpp"
#include "ajar/io/image_files.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "depth.png", [](const auto& p) { (void)ajar::LoadDepthMetres(p); });
  return 0;
}
