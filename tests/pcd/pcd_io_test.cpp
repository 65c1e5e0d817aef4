// ajar::pcd: PCD files in and out, and PCL's console level following SetThirdPartyLogLevel.
#include "ajar/pcd/pcd_io.hpp"

#include <gtest/gtest.h>
#include <pcl/console/print.h>

#include <stdexcept>
#include <string>

#include "ajar/core/logging.hpp"
#include "test_util.hpp"

namespace ajar {
namespace {

TEST(PcdIo, RoundTripAndCorruptFile) {
  const auto dir = test::TempDir("pcd");
  Eigen::Matrix3Xd pts(3, 3);
  pts << 0, 1, 2, 0.5, 0.25, -1, 1, 2, 3;
  SavePcd(pts, dir / "c.pcd");
  const Eigen::Matrix3Xd back = LoadPcd(dir / "c.pcd");
  ASSERT_EQ(back.cols(), 3);
  EXPECT_NEAR((back - pts).norm(), 0.0, 1e-6);
  test::WriteFile(dir / "bad.pcd", "VERSION .7\nFIELDS q\nthis is not a pcd\n");
  try {
    LoadPcd(dir / "bad.pcd");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.pcd"), std::string::npos);
  }
}

TEST(PcdIo, PclConsoleFollowsTheThirdPartyLogLevel) {
  const auto dir = test::TempDir("pcd_log");
  Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Zero(3, 1);
  SavePcd(pts, dir / "one.pcd");
  SetThirdPartyLogLevel(LogLevel::kSilent);
  ASSERT_EQ(ThirdPartyLogLevel(), LogLevel::kSilent);
  pcl::console::setVerbosityLevel(pcl::console::L_DEBUG);
  (void)LoadPcd(dir / "one.pcd");  // applies the stored level before calling PCL
  EXPECT_EQ(pcl::console::getVerbosityLevel(), pcl::console::L_ALWAYS);
  SetThirdPartyLogLevel(LogLevel::kWarning);
  (void)LoadPcd(dir / "one.pcd");
  EXPECT_EQ(pcl::console::getVerbosityLevel(), pcl::console::L_WARN);
}

}  // namespace
}  // namespace ajar
