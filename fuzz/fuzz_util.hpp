// Shared helpers of the libFuzzer harnesses (issue 36): each harness hands the fuzzer's bytes to
// one ajar reader as a file and checks the reader's contract — it returns, or throws
// std::runtime_error / std::invalid_argument whose message names the file. Any other exception
// (a third-party exception leaking, std::bad_alloc, cv::Exception) or a message that does not name
// the file aborts, which libFuzzer reports as a crash; ASan + UBSan report the rest.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unistd.h>

namespace ajar::fuzz {

/// A per-process scratch folder on tmpfs (/dev/shm when present, else the temp directory).
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path base = std::filesystem::exists("/dev/shm") ? std::filesystem::path("/dev/shm")
                                                                      : std::filesystem::temp_directory_path();
    auto d = base / ("ajar_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(ScratchDir(), ec);
    });
    return d;
  }();
  return dir;
}

/// Writes the input to ScratchDir()/name and returns the path.
inline std::filesystem::path WriteInput(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const auto path = ScratchDir() / name;
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

[[noreturn]] inline void Violation(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz: reader contract broken: %s: %s\n", what, detail.c_str());
  std::abort();
}

/// Runs `read`; a std::runtime_error / std::invalid_argument must name `must_name` (empty: any
/// message); anything else thrown is a contract violation.
template <class F>
void ExpectCleanRead(F&& read, const std::string& must_name) {
  try {
    read();
  } catch (const std::runtime_error& e) {
    if (!must_name.empty() && std::string_view(e.what()).find(must_name) == std::string_view::npos)
      Violation("error does not name the file", e.what());
  } catch (const std::invalid_argument& e) {
    if (!must_name.empty() && std::string_view(e.what()).find(must_name) == std::string_view::npos)
      Violation("error does not name the file", e.what());
  } catch (const std::exception& e) {
    Violation("unexpected exception type", e.what());
  } catch (...) {
    Violation("unexpected exception", "not a std::exception");
  }
}

/// Reader on a file: writes the input as `name` and checks ExpectCleanRead with its path.
template <class F>
void FuzzFile(const std::uint8_t* data, std::size_t size, const std::string& name, F&& read) {
  const auto path = WriteInput(data, size, name);
  ExpectCleanRead([&] { read(path); }, path.string());
}

}  // namespace ajar::fuzz
