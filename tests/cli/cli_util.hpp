// Helpers for tests that run the real `ajar` binary.
#pragma once

#include <array>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "test_util.hpp"
#include <sys/wait.h>
#include <unistd.h>

namespace ajar::test {

struct CliResult {
  int code = -1;
  std::string out, err;
};

/// Runs `ajar ARGS`, capturing stdout and stderr (stderr via a temp file).
inline CliResult RunCli(const std::string& args) {
  const auto err_file = std::filesystem::temp_directory_path() / ("ajar_cli_err_" + std::to_string(::getpid()));
  const std::string cmd = std::string(AJAR_CLI) + " " + args + " 2>" + err_file.string();
  CliResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (FILE* e = std::fopen(err_file.c_str(), "r")) {
    while ((n = std::fread(buf.data(), 1, buf.size(), e)) > 0) r.err.append(buf.data(), n);
    std::fclose(e);
  }
  std::filesystem::remove(err_file);
  return r;
}

}  // namespace ajar::test
