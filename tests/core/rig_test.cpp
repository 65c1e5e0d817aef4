// Rig, camera_info and OpenCV stereo readers on valid and malformed files.
#include "ajar/core/rig.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include <opencv2/core.hpp>

#include "test_util.hpp"

namespace ajar {
namespace {

using test::TempDir;
using test::WriteFile;

const char* kCameraInfo = R"(image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [525.5, 0, 319.5, 0, 524.9, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.1, 0.02, 0.001, -0.001, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [525.5, 0, 319.5, 0, 0, 524.9, 239.5, 0, 0, 0, 1, 0]
)";

// Expects LoadRig/LoadCameraInfo to throw a runtime_error whose message contains every fragment.

TEST(CameraInfo, ReadsRosFile) {
  const auto dir = TempDir("caminfo");
  const PinholeCamera c = LoadCameraInfo(WriteFile(dir / "cam.yaml", kCameraInfo));
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_EQ(c.name, "narrow_stereo");
  EXPECT_DOUBLE_EQ(c.fx, 525.5);
  EXPECT_DOUBLE_EQ(c.fy, 524.9);
  EXPECT_DOUBLE_EQ(c.cy, 239.5);
  EXPECT_EQ(c.model, DistortionModel::kPlumbBob);
  ASSERT_EQ(c.distortion.size(), 5u);
  EXPECT_DOUBLE_EQ(c.distortion[0], -0.1);
  // A bare camera_info file is also a (mono) rig.
  EXPECT_DOUBLE_EQ(LoadRig(dir / "cam.yaml").left.fx, 525.5);
}

struct Malformed {
  const char* name;
  std::string from, to;                 // replace `from` with `to` in kCameraInfo
  std::vector<std::string> fragments;   // expected in the message (besides the file name)
  friend void PrintTo(const Malformed& m, std::ostream* os) { *os << m.name; }
};

class CameraInfoMalformedTest : public ::testing::TestWithParam<Malformed> {};

TEST_P(CameraInfoMalformedTest, NamesFileAndField) {
  std::string text = kCameraInfo;
  const auto pos = text.find(GetParam().from);
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, GetParam().from.size(), GetParam().to);
  const auto dir = TempDir(std::string("malformed_") + GetParam().name);
  const auto path = WriteFile(dir / "cam.yaml", text);
  std::vector<std::string> frags = GetParam().fragments;
  frags.push_back(path.string());
  try {
    LoadCameraInfo(path);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    for (const auto& f : frags) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, CameraInfoMalformedTest,
    ::testing::Values(Malformed{"missing_width", "image_width: 640\n", "", {"image_width", "missing"}},
                      Malformed{"missing_matrix", "camera_matrix:", "camera_matrixx:", {"camera_matrix", "missing"}},
                      Malformed{"wrong_size", "  rows: 3\n  cols: 3\n  data: [525.5, 0, 319.5, 0, 524.9, 239.5, 0, 0, 1]",
                                "  rows: 2\n  cols: 3\n  data: [525.5, 0, 319.5, 0, 524.9, 239.5]",
                                {"camera_matrix", "wrong matrix size 2x3"}},
                      Malformed{"count_mismatch", "data: [-0.1, 0.02, 0.001, -0.001, 0]", "data: [-0.1, 0.02]",
                                {"distortion_coefficients.data", "has 2 values"}},
                      Malformed{"non_numeric", "525.5, 0, 319.5", "525.5, abc, 319.5", {"camera_matrix.data[1]", "not a number"}},
                      Malformed{"bad_width", "image_width: 640", "image_width: wide", {"image_width", "not a valid value"}},
                      Malformed{"negative_focal", "[525.5, 0, 319.5", "[-525.5, 0, 319.5", {"fx"}},
                      Malformed{"unknown_model", "plumb_bob", "fisheye9", {"distortion_model", "fisheye9"}},
                      Malformed{"bad_projection", "  rows: 3\n  cols: 4", "  rows: 4\n  cols: 4", {"projection_matrix"}}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(CameraInfo, EmptyAndMissingFiles) {
  const auto dir = TempDir("empty");
  test::ExpectError([&] { LoadCameraInfo(WriteFile(dir / "empty.yaml", "")); }, {"empty.yaml", "file is empty"});
  test::ExpectError([&] { LoadCameraInfo(WriteFile(dir / "blank.yaml", "\n\n")); }, {"blank.yaml", "empty"});
  test::ExpectError([&] { LoadCameraInfo(dir / "nope.yaml"); }, {"nope.yaml", "not found"});
  test::ExpectError([&] { LoadCameraInfo(WriteFile(dir / "list.yaml", "- 1\n- 2\n")); }, {"list.yaml", "map"});
  test::ExpectError([&] { LoadCameraInfo(WriteFile(dir / "bad.yaml", "a: [1, 2\nb: }")); }, {"bad.yaml", "not valid YAML"});
}

Rig StereoRig() {
  Rig rig;
  rig.left.name = "left";
  rig.left.model = DistortionModel::kPlumbBob;
  rig.left.distortion = {0.01, -0.002, 0.0, 0.0, 0.0};
  PinholeCamera right = rig.left;
  right.name = "right";
  right.cx = 322.0;
  rig.right = right;
  Eigen::Isometry3d rfl = Eigen::Isometry3d::Identity();
  rfl.linear() = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()).toRotationMatrix();
  rfl.translation() = Eigen::Vector3d(-0.09, 0.0005, 0.0);
  rig.right_from_left = rfl;
  Eigen::Isometry3d lfc = Eigen::Isometry3d::Identity();
  lfc.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // camera optical -> laser body axes
  lfc.translation() = Eigen::Vector3d(0.05, 0.0, -1.0);
  rig.laser_from_camera = lfc;
  rig.camera_height_m = 1.3;
  rig.gravity_in_camera = Eigen::Vector3d(0.0, 0.98, 0.2).normalized();
  return rig;
}

TEST(RigFile, SaveLoadRoundTrip) {
  const auto dir = TempDir("rig_rt");
  const Rig rig = StereoRig();
  SaveRig(rig, dir / "rig.yaml");
  const Rig back = LoadRig(dir / "rig.yaml");
  ASSERT_TRUE(back.right && back.right_from_left && back.laser_from_camera && back.camera_height_m);
  EXPECT_DOUBLE_EQ(back.right->cx, 322.0);
  EXPECT_NEAR((back.right_from_left->matrix() - rig.right_from_left->matrix()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((back.laser_from_camera->matrix() - rig.laser_from_camera->matrix()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(back.BaselineM(), rig.BaselineM(), 1e-12);
  EXPECT_DOUBLE_EQ(*back.camera_height_m, 1.3);
  EXPECT_NEAR((back.gravity_in_camera - rig.gravity_in_camera).norm(), 0.0, 1e-12);
  EXPECT_EQ(back.left.distortion.size(), 5u);
}

TEST(RigFile, MalformedRigsNameTheField) {
  const auto dir = TempDir("rig_bad");
  std::string cam = kCameraInfo;
  std::string indented;
  for (std::size_t s = 0, e; s < cam.size(); s = e + 1) {
    e = cam.find('\n', s);
    indented += "  " + cam.substr(s, e - s) + "\n";
  }
  const std::string ok_t = "right_from_left:\n  rows: 4\n  cols: 4\n  data: [1,0,0,-0.09, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n";
  test::ExpectError([&] { LoadRig(WriteFile(dir / "r1.yaml", "left:\n" + indented + "right:\n" + indented)); },
              {"r1.yaml", "right_from_left", "missing"});
  test::ExpectError([&] { LoadRig(WriteFile(dir / "r2.yaml", "left:\n" + indented + ok_t)); }, {"r2.yaml", "'right'", "missing"});
  test::ExpectError(
      [&] {
        LoadRig(WriteFile(dir / "r3.yaml", "left:\n" + indented + "right:\n" + indented +
                                               "right_from_left:\n  rows: 3\n  cols: 3\n  data: [1,0,0,0,1,0,0,0,1]\n"));
      },
      {"r3.yaml", "right_from_left", "wrong matrix size 3x3"});
  test::ExpectError(
      [&] {
        LoadRig(WriteFile(dir / "r4.yaml", "left:\n" + indented +
                                               "laser_from_camera:\n  rows: 4\n  cols: 4\n  data: [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n"));
      },
      {"r4.yaml", "laser_from_camera", "not a rotation"});
  test::ExpectError([&] { LoadRig(WriteFile(dir / "r5.yaml", "left:\n" + indented + "gravity_in_camera: [0, 1]\n")); },
              {"r5.yaml", "gravity_in_camera"});
  test::ExpectError([&] { LoadRig(WriteFile(dir / "r6.yaml", "left:\n" + indented + "camera_height_m: tall\n")); },
              {"r6.yaml", "camera_height_m"});
  test::ExpectError([&] { LoadRig(WriteFile(dir / "r7.yaml", "foo: 1\n")); }, {"r7.yaml", "left", "missing"});
  test::ExpectError(
      [&] {
        LoadRig(WriteFile(dir / "r8.yaml",
                          "left:\n" + indented + "right:\n" + indented +
                              "right_from_left:\n  rows: 4\n  cols: 4\n  data: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n"));
      },
      {"r8.yaml", "baseline is 0"});
}

TEST(OpenCvStereo, ReadsFileStorage) {
  const auto dir = TempDir("cvstereo");
  const auto path = dir / "stereo.yml";
  {
    cv::FileStorage fs(path.string(), cv::FileStorage::WRITE);
    fs << "image_width" << 800 << "image_height" << 600;
    fs << "M1" << (cv::Mat_<double>(3, 3) << 700, 0, 400, 0, 701, 300, 0, 0, 1);
    fs << "D1" << (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
    fs << "M2" << (cv::Mat_<double>(3, 3) << 702, 0, 401, 0, 703, 299, 0, 0, 1);
    fs << "D2" << (cv::Mat_<double>(1, 5) << -0.11, 0.012, 0, 0, 0);
    fs << "R" << cv::Mat::eye(3, 3, CV_64F);
    fs << "T" << (cv::Mat_<double>(3, 1) << -0.12, 0, 0);
  }
  const Rig rig = LoadRig(path);
  EXPECT_EQ(rig.left.width, 800);
  EXPECT_DOUBLE_EQ(rig.left.fx, 700);
  ASSERT_TRUE(rig.right.has_value());
  EXPECT_DOUBLE_EQ(rig.right->cx, 401);
  EXPECT_NEAR(rig.BaselineM(), 0.12, 1e-12);
  EXPECT_DOUBLE_EQ(rig.right->distortion[0], -0.11);

  const auto bad = dir / "bad.yml";
  {
    cv::FileStorage fs(bad.string(), cv::FileStorage::WRITE);
    fs << "M1" << cv::Mat::eye(3, 3, CV_64F) << "D1" << cv::Mat::zeros(1, 5, CV_64F);
    fs << "M2" << cv::Mat::eye(2, 2, CV_64F);
  }
  test::ExpectError([&] { LoadRig(bad); }, {"bad.yml", "M2", "wrong matrix size 2x2"});
  const auto missing = dir / "missing.yml";
  {
    cv::FileStorage fs(missing.string(), cv::FileStorage::WRITE);
    fs << "M1" << cv::Mat::eye(3, 3, CV_64F);
  }
  test::ExpectError([&] { LoadRig(missing); }, {"missing.yml", "D1", "missing"});
}

// Files that OpenCV reads but that are no calibration (issue 37): each is an error naming the file,
// the key and the problem, where they used to become a rig (T = NaN gave "baseline -nan m"; a
// reflection became the identity) or an 80 GiB allocation (a corrupt rows: under D1).
TEST(OpenCvStereo, ImplausibleFilesAreClearErrors) {
  const auto dir = TempDir("cvstereo_bad");
  auto file = [&](const std::string& name, const std::map<std::string, std::string>& change, const std::string& extra = "") {
    std::map<std::string, std::string> m = {
        {"M1", "[700., 0., 320., 0., 700., 240., 0., 0., 1.]"}, {"D1", "[0., 0., 0., 0., 0.]"},
        {"M2", "[700., 0., 320., 0., 700., 240., 0., 0., 1.]"}, {"D2", "[0., 0., 0., 0., 0.]"},
        {"R", "[1., 0., 0., 0., 1., 0., 0., 0., 1.]"}, {"T", "[-0.1, 0., 0.]"}};
    for (const auto& [k, v] : change) m[k] = v;
    std::string text = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n";
    for (const auto& [k, v] : m) {
      const int n = static_cast<int>(std::count(v.begin(), v.end(), ',')) + 1;
      const std::string shape = k == "T" ? "rows: 3\n   cols: 1" : (k[0] == 'D' ? "rows: 1\n   cols: " + std::to_string(n) : "rows: 3\n   cols: 3");
      text += k + ": !!opencv-matrix\n   " + shape + "\n   dt: d\n   data: " + v + "\n";
    }
    return WriteFile(dir / name, text + extra);
  };
  EXPECT_NEAR(LoadRig(file("ok.yml", {})).BaselineM(), 0.1, 1e-12);
  test::ExpectError([&] { LoadRig(file("nan.yml", {{"T", "[.nan, 0., 0.]"}})); }, {"nan.yml", "T", "not finite"});
  test::ExpectError([&] { LoadRig(file("reflect.yml", {{"R", "[-1., 0., 0., 0., 1., 0., 0., 0., 1.]"}})); },
              {"reflect.yml", "R", "reflection"});
  test::ExpectError([&] { LoadRig(file("row.yml", {{"M1", "[700., 0., 320., 0., 700., 240., 0., 1., 1.]"}})); },
              {"row.yml", "M1", "bottom row"});
  test::ExpectError([&] { LoadRig(file("tiny_f.yml", {{"M2", "[1e-300, 0., 320., 0., 700., 240., 0., 0., 1.]"}})); },
              {"tiny_f.yml", "fx", "not in [1, 1e6] px"});
  test::ExpectError([&] { LoadRig(file("dup.yml", {}, "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [-3., 0., 0.]\n")); },
              {"dup.yml", "T", "given twice"});
  // A corrupt rows: under D1 (found by fuzzing): refused from the header, before any allocation.
  {
    const std::string text = "%YAML:1.0\n---\nD1: !!opencv-matrix\n   rows: 2000000000\n   cols: 40\n   dt: d\n   data: [0.]\n";
    const auto big = WriteFile(dir / "rows.yml", text);
    std::string full = text;
    for (const char* k : {"M1", "M2", "R"}) full += std::string(k) + ": !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [1., 0., 0., 0., 1., 0., 0., 0., 1.]\n";
    WriteFile(big, full);
    test::ExpectError([&] { LoadRig(big); }, {"rows.yml", "D1", "1..16 rows and cols"});
  }
}

// The same plausibility limits for a ROS camera_info / rig YAML: a focal length of 1e-300 px, an
// image side of 65536 px (the int overflow found by UBSan), a 65536 x 65536 matrix header.
TEST(RigFile, ImplausibleCamerasAreClearErrors) {
  const auto dir = TempDir("rig_implausible");
  auto cam = [&](const std::string& name, int w, int h, const std::string& k, const std::string& krows = "3") {
    return WriteFile(dir / name, "image_width: " + std::to_string(w) + "\nimage_height: " + std::to_string(h) +
                                     "\ncamera_matrix:\n  rows: " + krows + "\n  cols: " + krows + "\n  data: " + k +
                                     "\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
                                     "  data: [0, 0, 0, 0, 0]\n");
  };
  const std::string k = "[500, 0, 320, 0, 500, 240, 0, 0, 1]";
  EXPECT_DOUBLE_EQ(LoadCameraInfo(cam("ok.yaml", 640, 480, k)).fx, 500);
  test::ExpectError([&] { LoadCameraInfo(cam("f.yaml", 640, 480, "[1e-300, 0, 320, 0, 500, 240, 0, 0, 1]")); },
              {"f.yaml", "fx", "not in [1, 1e6] px"});
  test::ExpectError([&] { LoadCameraInfo(cam("w.yaml", 65536, 65536, k)); }, {"w.yaml", "image_width", "1..32768"});
  test::ExpectError([&] { LoadCameraInfo(cam("m.yaml", 640, 480, k, "65536")); }, {"m.yaml", "camera_matrix", "1..16 rows and cols"});
}


// OpenCV's samples/cpp/stereo_calib writes intrinsics.yml (M1 D1 M2 D2) and extrinsics.yml (R T R1
// R2 P1 P2 Q), without the image size and with T in the unit of the board's squares (issue 35).
TEST(OpenCvStereo, StereoCalibsTwoFilesNeedTheImageSizeAndAnImplausibleBaselineWarns) {
  const auto dir = TempDir("stereo_calib");
  auto write_pair = [&](const std::string& prefix, double tx) {
    {
      cv::FileStorage fs((dir / (prefix + "intrinsics.yml")).string(), cv::FileStorage::WRITE);
      fs << "M1" << (cv::Mat_<double>(3, 3) << 700, 0, 320, 0, 701, 240, 0, 0, 1);
      fs << "D1" << (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
      fs << "M2" << (cv::Mat_<double>(3, 3) << 702, 0, 321, 0, 703, 239, 0, 0, 1);
      fs << "D2" << (cv::Mat_<double>(1, 5) << -0.11, 0.012, 0, 0, 0);
    }
    cv::FileStorage fs((dir / (prefix + "extrinsics.yml")).string(), cv::FileStorage::WRITE);
    fs << "R" << cv::Mat::eye(3, 3, CV_64F) << "T" << (cv::Mat_<double>(3, 1) << tx, 0, 0);
    fs << "R1" << cv::Mat::eye(3, 3, CV_64F) << "R2" << cv::Mat::eye(3, 3, CV_64F);
    return dir / (prefix + "intrinsics.yml");
  };
  const auto metres = write_pair("", -0.06);
  // No image size anywhere: an error naming the file and the way out, never a guessed 640x480.
  test::ExpectError([&] { LoadRig(metres); }, {"intrinsics.yml", "image_width", "missing", "--image-size"});
  OpenCvStereoOptions o;
  o.image_size = std::make_pair(640, 480);
  std::vector<std::string> warnings;
  const Rig rig = LoadOpenCvStereo(metres, o, &warnings);  // extrinsics.yml found beside it
  EXPECT_EQ(rig.left.width, 640);
  EXPECT_EQ(rig.right->height, 480);
  EXPECT_DOUBLE_EQ(rig.right->fx, 702);
  EXPECT_NEAR(rig.BaselineM(), 0.06, 1e-12);
  EXPECT_TRUE(warnings.empty()) << warnings.front();
  // T in squares of 3.33 (or in mm): loaded, with a warning naming the file and the unit.
  const auto squares = write_pair("sq_", -3.33);
  const Rig big = LoadOpenCvStereo(squares, o, &warnings);
  EXPECT_NEAR(big.BaselineM(), 3.33, 1e-12);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("sq_extrinsics.yml"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("3.33 m"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("chessboard"), std::string::npos) << warnings[0];
  // An extrinsics file named explicitly; without one R and T are missing from intrinsics.yml.
  std::filesystem::rename(dir / "sq_extrinsics.yml", dir / "other.yml");
  test::ExpectError([&] { LoadOpenCvStereo(squares, o); }, {"sq_intrinsics.yml", "'R'", "missing"});
  o.extrinsics = dir / "other.yml";
  EXPECT_NEAR(LoadOpenCvStereo(squares, o).BaselineM(), 3.33, 1e-12);
  // The size in the file wins over the option; a rig.yaml with a 3.33 m baseline warns too.
  SaveRig(big, dir / "rig.yaml");
  warnings.clear();
  EXPECT_EQ(LoadRig(dir / "rig.yaml", &warnings).left.width, 640);
  EXPECT_EQ(warnings.size(), 1u);
}

}  // namespace
}  // namespace ajar
