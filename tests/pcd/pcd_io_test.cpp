// ajar::pcd: PCD files in and out, and PCL's console level following SetThirdPartyLogLevel.
#include "ajar/pcd/pcd_io.hpp"

#include <gtest/gtest.h>
#include <pcl/console/print.h>

#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <limits>
#include <random>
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

// ASCII bodies are read by ajar (PCL 1.13's reader corrupted the heap on a fuzzed body): the
// same points as PCL's binary path on seeded random clouds with extra fields, and clear errors.
TEST(PcdIo, AsciiBodiesReadAsPclWritesThemAndMalformedOnesAreErrors) {
  const auto dir = test::TempDir("pcd_ascii");
  std::mt19937 rng(36);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  for (int trial = 0; trial < 20; ++trial) {
    pcl::PointCloud<pcl::PointXYZRGBNormal> cloud;  // x y z rgb normal_x ... curvature: x y z not first-only
    const int n = 1 + static_cast<int>(rng() % 200);
    for (int i = 0; i < n; ++i) {
      pcl::PointXYZRGBNormal p;
      p.x = static_cast<float>(u(rng)), p.y = static_cast<float>(u(rng)), p.z = static_cast<float>(u(rng));
      if (i % 17 == 3) p.y = std::numeric_limits<float>::quiet_NaN();  // dropped, as in binary files
      p.normal_x = static_cast<float>(u(rng));
      cloud.push_back(p);
    }
    pcl::io::savePCDFileASCII((dir / "a.pcd").string(), cloud);
    pcl::io::savePCDFileBinary((dir / "b.pcd").string(), cloud);
    const Eigen::Matrix3Xd a = LoadPcd(dir / "a.pcd"), b = LoadPcd(dir / "b.pcd");
    ASSERT_EQ(a.cols(), b.cols());
    EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-5) << "PCL writes ASCII floats with 8 digits";
  }
  const std::string head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n";
  test::ExpectError([&] { LoadPcd(test::WriteFile(dir / "short.pcd", head + "1 2 3\n")); }, {"short.pcd", "1 of", "2 points"});
  test::ExpectError([&] { LoadPcd(test::WriteFile(dir / "long.pcd", head + "1 2 3\n4 5 6\n7 8 9\n")); }, {"long.pcd", "line 3", "more points"});
  test::ExpectError([&] { LoadPcd(test::WriteFile(dir / "word.pcd", head + "1 2 3\n4 five 6\n")); }, {"word.pcd", "line 2", "not a number"});
  test::ExpectError([&] { LoadPcd(test::WriteFile(dir / "extra.pcd", head + "1 2 3\n4 5 6 7\n")); }, {"extra.pcd", "line 2", "more than 3"});
  const Eigen::Matrix3Xd huge = LoadPcd(test::WriteFile(dir / "huge.pcd", head + "1e300 2 3\n4 5 6\n"));
  ASSERT_EQ(huge.cols(), 1) << "a value beyond float's range drops its point";
  EXPECT_EQ(huge(0, 0), 4.0);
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
