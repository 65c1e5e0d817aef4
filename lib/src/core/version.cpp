#include "ajar/core/version.hpp"
namespace ajar {
std::string Version() { return AJAR_VERSION; }
}  // namespace ajar
