// libFuzzer harness (issue 36): point cloud, ajar::LoadPcd (header pre-check, then PCL)
#include "fuzz_util.hpp"
#include "ajar/pcd/pcd_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "cloud.pcd", [](const auto& p) { (void)ajar::LoadPcd(p); });
  return 0;
}
