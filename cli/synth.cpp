// Placeholder registration until the synthetic-scene module lands (issue 3); replaced by it.
#include <iostream>

#include "commands.hpp"

namespace ajar::cli {
void AddSynthCommand(CLI::App& /*app*/, const GlobalFlags& /*flags*/, int& /*exit_code*/) {}
}  // namespace ajar::cli
