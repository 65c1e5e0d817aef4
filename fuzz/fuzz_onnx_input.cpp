// libFuzzer harness (issue 36): ONNX graph input shape and class names (lib/src/detect/model_files.hpp)
#include "fuzz_util.hpp"
#include "detect/model_files.hpp"

#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::ExpectCleanRead([&] { (void)ajar::detail::ParseOnnxInput(data, size); }, "");
  ajar::fuzz::ExpectCleanRead(
      [&] { (void)ajar::detail::ParseNames(std::string_view(reinterpret_cast<const char*>(data), size), "m.names"); },
      "m.names");
  return 0;
}
