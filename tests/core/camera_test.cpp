// Camera model: seeded property tests (projection <-> unprojection, distortion round trips) and
// agreement with OpenCV's projectPoints / undistortPoints.
#include "ajar/core/camera.hpp"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

namespace ajar {
namespace {

struct CameraCase {
  const char* name;
  DistortionModel model;
  std::vector<double> d;
  friend void PrintTo(const CameraCase& c, std::ostream* os) { *os << c.name; }
};

class CameraModelTest : public ::testing::TestWithParam<CameraCase> {
 protected:
  PinholeCamera Cam() const {
    PinholeCamera c;
    c.width = 640;
    c.height = 480;
    c.fx = 530.2;
    c.fy = 528.7;
    c.cx = 321.3;
    c.cy = 243.9;
    c.model = GetParam().model;
    c.distortion = GetParam().d;
    return c;
  }
};

TEST_P(CameraModelTest, ProjectThenUnprojectReturnsTheRay) {
  const PinholeCamera cam = Cam();
  std::mt19937 rng(1234);
  std::uniform_real_distribution<double> u(0.0, cam.width - 1.0), v(0.0, cam.height - 1.0), depth(0.3, 8.0);
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector2d px(u(rng), v(rng));
    const Eigen::Vector3d ray = cam.UnprojectToRay(px);
    EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
    const Eigen::Vector3d X = ray * depth(rng);
    const auto back = cam.Project(X);
    ASSERT_TRUE(back.has_value());
    EXPECT_NEAR((*back - px).norm(), 0.0, 1e-6) << "pixel " << px.transpose();
  }
}

TEST_P(CameraModelTest, UnprojectThenProjectReturnsThePoint) {
  const PinholeCamera cam = Cam();
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> xy(-0.45, 0.45), z(0.2, 10.0);
  for (int i = 0; i < 500; ++i) {
    const double d = z(rng);
    const Eigen::Vector3d X(xy(rng) * d, xy(rng) * d * 0.75, d);
    const auto px = cam.Project(X);
    ASSERT_TRUE(px.has_value());
    const Eigen::Vector3d ray = cam.UnprojectToRay(*px);
    EXPECT_NEAR((ray - X.normalized()).norm(), 0.0, 1e-9);
  }
}

TEST_P(CameraModelTest, DistortUndistortRoundTrip) {
  const PinholeCamera cam = Cam();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-0.6, 0.6);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d x(xy(rng), xy(rng) * 0.75);
    EXPECT_NEAR((cam.Undistort(cam.Distort(x)) - x).norm(), 0.0, 1e-10);
  }
}

TEST_P(CameraModelTest, MatchesOpenCvProjectPoints) {
  const PinholeCamera cam = Cam();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> xy(-0.5, 0.5), z(0.5, 6.0);
  std::vector<cv::Point3d> pts;
  Eigen::Matrix3Xd P(3, 200);
  for (int i = 0; i < 200; ++i) {
    const double d = z(rng);
    P.col(i) << xy(rng) * d, xy(rng) * d * 0.75, d;
    pts.emplace_back(P(0, i), P(1, i), P(2, i));
  }
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  std::vector<double> d = cam.distortion;
  cv::Mat D = d.empty() ? cv::Mat() : cv::Mat(d);
  std::vector<cv::Point2d> cv_px;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, cv_px);
  const Eigen::Matrix2Xd ours = cam.ProjectMany(P);
  for (int i = 0; i < 200; ++i) {
    EXPECT_NEAR(ours(0, i), cv_px[i].x, 1e-8);
    EXPECT_NEAR(ours(1, i), cv_px[i].y, 1e-8);
  }
  // OpenCV's default 5 iterations stop short near the corners; run it to convergence.
  std::vector<cv::Point2d> und;
  cv::undistortPoints(cv_px, und, K, D, cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-14));
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d mine = cam.UndistortPixel({cv_px[i].x, cv_px[i].y});
    EXPECT_NEAR(mine.x(), und[i].x, 1e-6);
    EXPECT_NEAR(mine.y(), und[i].y, 1e-6);
  }
}

INSTANTIATE_TEST_SUITE_P(Models, CameraModelTest,
                         ::testing::Values(CameraCase{"none", DistortionModel::kNone, {}},
                                           CameraCase{"plumb_bob", DistortionModel::kPlumbBob, {-0.28, 0.07, 0.0008, -0.0005, 0.01}},
                                           CameraCase{"rational", DistortionModel::kRational,
                                                      {0.12, -0.05, 0.0003, 0.0002, 0.01, 0.45, -0.02, 0.03}}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Camera, BehindTheCameraDoesNotProject) {
  PinholeCamera cam;
  EXPECT_FALSE(cam.Project({0.0, 0.0, -1.0}).has_value());
  EXPECT_FALSE(cam.Project({0.1, 0.0, 0.0}).has_value());
  const Eigen::Matrix2Xd px = cam.ProjectMany(Eigen::Vector3d(0, 0, -2));
  EXPECT_TRUE(std::isnan(px(0, 0)));
}

TEST(Camera, PrincipalPointIsTheOpticalAxis) {
  PinholeCamera cam;
  const Eigen::Vector3d ray = cam.UnprojectToRay({cam.cx, cam.cy});
  EXPECT_NEAR((ray - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_TRUE(cam.InImage({0.0, 0.0}));
  EXPECT_FALSE(cam.InImage({640.0, 10.0}));
}

TEST(Camera, ValidateNamesTheBadField) {
  PinholeCamera cam;
  cam.fx = -1;
  try {
    cam.Validate();
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("camera_matrix"), std::string::npos);
  }
  PinholeCamera c2;
  c2.model = DistortionModel::kPlumbBob;
  c2.distortion = std::vector<double>(8, 0.0);
  EXPECT_THROW(c2.Validate(), std::invalid_argument);
  EXPECT_THROW(ParseDistortionModel("fisheye_magic"), std::invalid_argument);
}

}  // namespace
}  // namespace ajar
