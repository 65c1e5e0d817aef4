// libFuzzer harness (issue 36): keypoint model JSON, ajar::features::LoadKeypointModel
#include "fuzz_util.hpp"
#include "ajar/features/keypoints.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "keypoints.json", [](const auto& p) { (void)ajar::features::LoadKeypointModel(p); });
  return 0;
}
