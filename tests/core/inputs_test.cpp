// Input iteration: sorting, companions by stem, recursion, missing paths.
#include "ajar/core/inputs.hpp"

#include <gtest/gtest.h>

#include "test_util.hpp"

namespace ajar {
namespace {

namespace fs = std::filesystem;

TEST(Inputs, FoldersSortedCompanionsFound) {
  const auto dir = test::TempDir("inputs");
  fs::create_directories(dir / "sub");
  for (const char* f : {"b.png", "a.jpg", "a_right.jpg", "a_depth.png", "a_scan.csv", "b_scan.json", "notes.txt",
                        "sub/c.png", "C.PNG"})
    test::WriteFile(dir / f, "x");
  const auto items = CollectInputs({dir});
  ASSERT_EQ(items.size(), 3u);
  EXPECT_EQ(items[0].image.filename(), "C.PNG");  // byte order: upper case first
  EXPECT_EQ(items[1].image.filename(), "a.jpg");
  EXPECT_EQ(items[2].image.filename(), "b.png");
  ASSERT_TRUE(items[1].right && items[1].depth && items[1].scan);
  EXPECT_EQ(items[1].right->filename(), "a_right.jpg");
  EXPECT_EQ(items[1].depth->filename(), "a_depth.png");
  EXPECT_EQ(items[2].scan->filename(), "b_scan.json");
  EXPECT_FALSE(items[2].depth.has_value());

  InputOptions rec;
  rec.recursive = true;
  EXPECT_EQ(CollectInputs({dir}, rec).size(), 4u);
}

TEST(Inputs, FilesAsGivenAndMissingPaths) {
  const auto dir = test::TempDir("inputs2");
  test::WriteFile(dir / "z.png", "x");
  const auto items = CollectInputs({dir / "z.png", dir / "missing.png"});
  ASSERT_EQ(items.size(), 2u);
  EXPECT_FALSE(items[0].error.has_value());
  ASSERT_TRUE(items[1].error.has_value());
  EXPECT_EQ(*items[1].error, "no such file or folder");
  EXPECT_TRUE(IsCompanionStem("x_depth"));
  EXPECT_FALSE(IsCompanionStem("depthmap"));
}

TEST(Inputs, BatchReportExitCode) {
  BatchReport ok;
  ok.Add("a", std::nullopt);
  EXPECT_EQ(ok.Summarise("images"), 0);
  BatchReport bad;
  bad.Add("a", std::nullopt);
  bad.Add("b", std::string("b: broken"));
  EXPECT_EQ(bad.Summarise("images"), 1);
  EXPECT_EQ(bad.failures.size(), 1u);
}

}  // namespace
}  // namespace ajar
