// libFuzzer harness (issue 36): detector_profiles.json, ajar::LoadDetectorProfiles
#include "fuzz_util.hpp"
#include "ajar/detect/detector.hpp"

#include <fstream>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool models_present = [] {
    std::filesystem::create_directories(ajar::fuzz::ScratchDir() / "models");
    for (const char* f : {"m.onnx", "m_int8.onnx", "r.onnx"}) std::ofstream(ajar::fuzz::ScratchDir() / "models" / f) << "x";
    return true;
  }();
  (void)models_present;
  ajar::fuzz::FuzzFile(data, size, "models/detector_profiles.json",
                       [](const auto& p) { (void)ajar::LoadDetectorProfiles(p.parent_path()); });
  return 0;
}
