// Input iteration: sorting, companions by stem, recursion, missing paths.
#include "ajar/core/inputs.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <string>
#include <vector>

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
  EXPECT_EQ(*items[1].error, items[1].image.string() + ": no such file or folder");
  EXPECT_TRUE(IsCompanionStem("x_depth"));
  EXPECT_FALSE(IsCompanionStem("depthmap"));
}

// Nothing under a folder is dropped silently (issue 37): a dangling symbolic link and a FIFO with an
// image extension become error items where they sort (a FIFO given to a reader blocked forever,
// issue 36); so does a FIFO given as an argument; symbolic links to folders are not followed (a
// link loop cannot recurse); a folder that cannot be read is an error item (only checkable when not
// root: root reads every folder).
TEST(Inputs, DanglingLinksFifosAndUnreadableFoldersAreErrorItems) {
  const auto dir = test::TempDir("inputs_special");
  std::filesystem::create_directories(dir / "sub");
  test::WriteFile(dir / "a.png", "x");
  test::WriteFile(dir / "sub" / "c.png", "x");
  std::filesystem::create_symlink(dir / "nowhere.png", dir / "b_dangling.png");
  ASSERT_EQ(::mkfifo((dir / "sub" / "d_fifo.png").c_str(), 0600), 0);
  std::filesystem::create_directory_symlink(dir, dir / "sub" / "loop");
  InputOptions o;
  o.recursive = true;
  const auto items = CollectInputs({dir}, o);
  std::vector<std::string> names, errors;
  for (const auto& i : items) {
    names.push_back(i.image.filename().string());
    errors.push_back(i.error.value_or(""));
  }
  ASSERT_EQ(names, (std::vector<std::string>{"a.png", "b_dangling.png", "c.png", "d_fifo.png"}));
  EXPECT_EQ(errors[0], "");
  EXPECT_NE(errors[1].find("dangling symbolic link"), std::string::npos) << errors[1];
  EXPECT_EQ(errors[2], "");
  EXPECT_NE(errors[3].find("FIFO"), std::string::npos) << errors[3];
  const auto direct = CollectInputs({dir / "sub" / "d_fifo.png"});
  ASSERT_EQ(direct.size(), 1u);
  EXPECT_NE(direct[0].error.value_or("").find("FIFO"), std::string::npos);
  if (::geteuid() != 0) {
    std::filesystem::create_directories(dir / "locked");
    std::filesystem::permissions(dir / "locked", std::filesystem::perms::none);
    bool reported = false;
    for (const auto& i : CollectInputs({dir}, o))
      reported |= i.image.filename() == "locked" && i.error && i.error->find("cannot read folder") != std::string::npos;
    std::filesystem::permissions(dir / "locked", std::filesystem::perms::owner_all);
    EXPECT_TRUE(reported);
  }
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
