// libFuzzer harness (issue 36): laser scan JSON, ajar::LoadLaserScan
#include "fuzz_util.hpp"
#include "ajar/core/laser.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "scan.json", [](const auto& p) {
    const ajar::LaserScan scan = ajar::LoadLaserScan(p);
    (void)scan.PointsInLaser();
  });
  return 0;
}
