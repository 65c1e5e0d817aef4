// libFuzzer harness (issue 36): YOLO label files, ajar::ReadYoloLabels and ajar::context::ReadYoloCentres
#include "fuzz_util.hpp"
#include "ajar/context/location_prior.hpp"
#include "ajar/eval/detection_metrics.hpp"

#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::vector<std::string> names = {"door", "handle", "cabinet_door", "refrigerator_door"};
  ajar::fuzz::FuzzFile(data, size, "labels/img.txt", [](const auto& p) {
    (void)ajar::ReadYoloLabels(p, names, 640, 480);
  });
  const auto dir = ajar::fuzz::ScratchDir() / "labels";
  ajar::fuzz::ExpectCleanRead([&] { (void)ajar::context::ReadYoloCentres(dir, 1); }, dir.string());
  std::vector<std::string> errors;
  ajar::fuzz::ExpectCleanRead([&] { (void)ajar::context::ReadYoloCentres(dir, 1, &errors); }, dir.string());
  return 0;
}
