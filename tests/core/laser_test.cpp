// Laser scan readers (CSV, JSON) on valid and malformed files.
#include "ajar/core/laser.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "test_util.hpp"

namespace ajar {
namespace {

using test::TempDir;
using test::WriteFile;


TEST(LaserScan, CsvRoundTripAndPoints) {
  const auto dir = TempDir("laser_csv");
  LaserScan scan;
  scan.angle_min_rad = -2.356194490192345;
  scan.angle_increment_rad = 0.004363323129985824;
  for (int i = 0; i < 1081; ++i) scan.ranges_m.push_back(i % 97 == 0 ? std::nan("") : 1.0 + 0.001 * i);
  SaveLaserScanCsv(scan, dir / "s_scan.csv");
  const LaserScan back = LoadLaserScan(dir / "s_scan.csv");
  ASSERT_EQ(back.ranges_m.size(), 1081u);
  EXPECT_NEAR(back.angle_min_rad, scan.angle_min_rad, 1e-8);
  EXPECT_NEAR(back.angle_increment_rad, scan.angle_increment_rad, 1e-9);
  EXPECT_FALSE(back.Valid(0));
  EXPECT_TRUE(back.Valid(1));
  const auto pts = back.PointsInLaser();
  EXPECT_EQ(pts.size(), 1081u - 12u);
  // Beam 540 points straight ahead (angle ~0).
  EXPECT_NEAR(back.AngleRad(540), 0.0, 1e-6);
}

TEST(LaserScan, JsonLikeSensorMsgs) {
  const auto dir = TempDir("laser_json");
  const auto p = WriteFile(dir / "a_scan.json",
                           R"({"angle_min": -1.0, "angle_increment": 0.5, "range_min": 0.1, "range_max": 5.6,
                               "ranges": [1.0, null, 2.0, 9.0, 0.05]})");
  const LaserScan s = LoadLaserScan(p);
  ASSERT_EQ(s.ranges_m.size(), 5u);
  EXPECT_TRUE(s.Valid(0));
  EXPECT_FALSE(s.Valid(1));  // null
  EXPECT_FALSE(s.Valid(3));  // beyond range_max
  EXPECT_FALSE(s.Valid(4));  // below range_min
  const auto pts = s.PointsInLaser();
  ASSERT_EQ(pts.size(), 2u);
  EXPECT_NEAR(pts[0].x(), std::cos(-1.0), 1e-12);
  EXPECT_NEAR(pts[1].y(), 0.0, 1e-12);
}

TEST(LaserScan, MalformedFilesNameTheProblem) {
  const auto dir = TempDir("laser_bad");
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "e.csv", "")); }, {"e.csv", "empty"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "h.csv", "angle_rad,range_m\n")); }, {"h.csv", "empty scan"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "n.csv", "0.0,1.0\n0.1,abc\n")); }, {"n.csv", "line 2", "range_m", "abc"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "c.csv", "0.0 1.0\n")); }, {"c.csv", "line 1", "angle_rad,range_m"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "u.csv", "0.0,1\n0.1,1\n0.5,1\n")); }, {"u.csv", "evenly spaced"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "m.json", R"({"angle_min": 0, "ranges": [1]})")); },
              {"m.json", "angle_increment", "missing"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "t.json", R"({"angle_min": 0, "angle_increment": 0.1, "ranges": ["x"]})")); },
              {"t.json", "ranges[0]", "not a number"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "z.json", R"({"angle_min": 0, "angle_increment": 0.1, "ranges": []})")); },
              {"z.json", "empty scan"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "j.json", "{not json")); }, {"j.json", "not valid JSON"});
  test::ExpectError([&] { LoadLaserScan(WriteFile(dir / "x.bin", "1")); }, {"x.bin", "unknown scan format"});
}

}  // namespace
}  // namespace ajar
