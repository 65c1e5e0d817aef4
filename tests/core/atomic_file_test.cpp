// Whole-file outputs are never seen half-written (issue 36).
#include "ajar/core/atomic_file.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "ajar/core/json_file.hpp"
#include "test_util.hpp"

namespace ajar {
namespace {

std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int FilesIn(const std::filesystem::path& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

TEST(AtomicFile, WritesAndReplacesLeavingNoTemporaryFile) {
  const auto dir = test::TempDir("atomic_ok");
  WriteFileAtomically(dir / "a.txt", "first");
  WriteFileAtomically(dir / "a.txt", "second, longer");
  EXPECT_EQ(Slurp(dir / "a.txt"), "second, longer");
  EXPECT_EQ(FilesIn(dir), 1);
}

TEST(AtomicFile, AFailedWriteLeavesTheOldFileAsItWas) {
  const auto dir = test::TempDir("atomic_fail");
  WriteFileAtomically(dir / "model.json", "{\"old\": true}\n");
  EXPECT_THROW(WriteFileAtomically(dir / "model.json",
                                   [](std::ostream& out) {
                                     out << "{\"new\": ";  // half a file, then the writer fails
                                     throw std::runtime_error("writer failed");
                                   }),
               std::runtime_error);
  EXPECT_EQ(Slurp(dir / "model.json"), "{\"old\": true}\n");
  EXPECT_EQ(FilesIn(dir), 1) << "the temporary file was not removed";
  test::ExpectError([&] { WriteFileAtomically(dir / "no_such_folder" / "x.json", "x"); }, {"no_such_folder/x.json", "cannot write"});
  // WriteJsonFile (models, priors) goes through it.
  WriteJsonFile(nlohmann::ordered_json{{"k", 1}}, dir / "model.json");
  EXPECT_EQ(ReadJsonFile(dir / "model.json")["k"], 1);
  EXPECT_EQ(FilesIn(dir), 1);
}

}  // namespace
}  // namespace ajar
