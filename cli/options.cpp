// Checks every subcommand's options share (cli/commands.hpp).
#include <cmath>
#include <string>

#include "commands.hpp"

namespace ajar::cli {

namespace {

CLI::Validator FiniteNumber() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        try {
          std::size_t used = 0;
          const double v = std::stod(s, &used);
          if (used == s.size() && !std::isfinite(v)) return "'" + s + "' is not a finite number";
        } catch (const std::out_of_range&) {
          return "'" + s + "' is out of the floating-point range";
        } catch (const std::exception&) {
          // Not a number at all: CLI11's own conversion says so, naming the option.
        }
        return "";
      },
      "" /* no text in --help: the option's type already says FLOAT */);
}

void AddFiniteChecks(CLI::App& app) {
  for (CLI::Option* o : app.get_options())
    if (o->get_type_name().rfind("FLOAT", 0) == 0) o->check(FiniteNumber());
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) AddFiniteChecks(*sub);
}

}  // namespace

void RequireFiniteFloats(CLI::App& app) { AddFiniteChecks(app); }

}  // namespace ajar::cli
