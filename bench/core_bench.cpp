// Core benchmarks: camera projection of 1e6 points (ours vs cv::projectPoints as the baseline).
#include <benchmark/benchmark.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "ajar/core/camera.hpp"

namespace {

Eigen::Matrix3Xd RandomPoints(int n) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> xy(-1.0, 1.0), z(0.5, 5.0);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) {
    const double d = z(rng);
    p.col(i) << xy(rng) * d * 0.5, xy(rng) * d * 0.4, d;
  }
  return p;
}

ajar::PinholeCamera Camera(bool distorted) {
  ajar::PinholeCamera c;
  if (distorted) {
    c.model = ajar::DistortionModel::kPlumbBob;
    c.distortion = {-0.28, 0.07, 0.0008, -0.0005, 0.0};
  }
  return c;
}

void BM_ProjectMany_1e6(benchmark::State& state) {
  const auto cam = Camera(state.range(0) != 0);
  const Eigen::Matrix3Xd p = RandomPoints(1'000'000);
  for (auto _ : state) {
    Eigen::Matrix2Xd px = cam.ProjectMany(p);
    benchmark::DoNotOptimize(px.data());
  }
  state.SetItemsProcessed(state.iterations() * p.cols());
}
BENCHMARK(BM_ProjectMany_1e6)->Arg(0)->Arg(1)->ArgName("distorted")->Unit(benchmark::kMillisecond)->UseRealTime();

// Baseline in the same process: OpenCV's projectPoints on the same points.
void BM_CvProjectPoints_1e6(benchmark::State& state) {
  const auto cam = Camera(state.range(0) != 0);
  const Eigen::Matrix3Xd p = RandomPoints(1'000'000);
  std::vector<cv::Point3d> pts(p.cols());
  for (Eigen::Index i = 0; i < p.cols(); ++i) pts[i] = {p(0, i), p(1, i), p(2, i)};
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Mat D(cam.distortion.empty() ? cv::Mat() : cv::Mat(cam.distortion).clone());
  std::vector<cv::Point2d> out;
  for (auto _ : state) {
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * p.cols());
}
BENCHMARK(BM_CvProjectPoints_1e6)->Arg(0)->Arg(1)->ArgName("distorted")->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_UnprojectToRay_1e5(benchmark::State& state) {
  const auto cam = Camera(true);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0, 639), v(0, 479);
  std::vector<Eigen::Vector2d> px(100'000);
  for (auto& q : px) q = {u(rng), v(rng)};
  for (auto _ : state) {
    for (const auto& q : px) benchmark::DoNotOptimize(cam.UnprojectToRay(q));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(px.size()));
}
BENCHMARK(BM_UnprojectToRay_1e5)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
