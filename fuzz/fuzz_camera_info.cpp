// libFuzzer harness (issue 36): ROS camera_info YAML, ajar::LoadCameraInfo
#include "fuzz_util.hpp"
#include "ajar/core/rig.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "camera_info.yaml", [](const auto& p) { (void)ajar::LoadCameraInfo(p); });
  return 0;
}
