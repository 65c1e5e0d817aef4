// libFuzzer harness (issue 36): ajar/1 and truth JSON Lines, ajar::ReadJsonl (strict, and with per-line errors)
#include "fuzz_util.hpp"
#include "ajar/core/output.hpp"

#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ajar::fuzz::FuzzFile(data, size, "frames.jsonl", [](const auto& p) { (void)ajar::ReadJsonl(p); });
  ajar::fuzz::FuzzFile(data, size, "frames.jsonl", [](const auto& p) {
    std::vector<std::string> errors;
    (void)ajar::ReadJsonl(p, &errors);
    for (const auto& e : errors)
      if (e.find(p.string()) == std::string::npos) ajar::fuzz::Violation("line error does not name the file", e);
  });
  return 0;
}
