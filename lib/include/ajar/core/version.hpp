#pragma once
#include <string>
namespace ajar {
/// Library version "MAJOR.MINOR.PATCH" (the CMake project version).
std::string Version();
}  // namespace ajar
