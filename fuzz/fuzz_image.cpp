// libFuzzer harness (issue 36): colour image with the header checks, ajar::LoadImageBgr
#include "fuzz_util.hpp"
#include "ajar/io/image_files.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "image.jpg", [](const auto& p) { (void)ajar::LoadImageBgr(p); });
  return 0;
}
