// libFuzzer harness (issue 36): OpenCV stereo calibration (cv::FileStorage YAML), ajar::LoadOpenCvStereo
#include "fuzz_util.hpp"
#include "ajar/core/rig.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "stereo.yml", [](const auto& p) { (void)ajar::LoadOpenCvStereo(p); });
  return 0;
}
