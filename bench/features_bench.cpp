// Everything after detection for one 640×480 frame (target ≤ 10 ms, issue 5): context (prior,
// k-means, band search) and features (keypoints + depth-plane or laser fusion + task frame).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>

#include "ajar/context/clustering.hpp"
#include "ajar/context/location_prior.hpp"
#include "ajar/features/pipeline.hpp"

namespace {

using namespace ajar;  // NOLINT: benchmark translation unit, not a header

struct Frame {
  Rig rig;
  cv::Mat depth;
  cv::Mat image;  // colour: a plain door with a grey lever (rosette at the right end, arm to the left)
  LaserScan scan;
  features::KeypointModel model;
  std::vector<features::HandleInput> handles;
  std::vector<Detection> fronts;
};

const Frame& GetFrame() {
  static const Frame f = [] {
    Frame fr;
    std::mt19937_64 rng(1);
    std::normal_distribution<double> N(0, 1);
    const Eigen::Vector3d n = Eigen::Vector3d(0.3, 0, -1).normalized();
    const double d = 1.6;
    fr.depth = cv::Mat(480, 640, CV_32FC1);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        const Eigen::Vector3d r = fr.rig.left.UnprojectToRay({u, v});
        const double z = -d / n.dot(r) * r.z();
        fr.depth.at<float>(v, u) = static_cast<float>(z + 1.4e-3 * z * z * N(rng));
      }
    // A lever-like handle 6 cm out of the door inside the handle box (rows 304-311, columns
    // 384-435), so the depth benchmark times the handle measurement, not its fallback.
    for (int v = 304; v < 312; ++v)
      for (int u = 384; u < 436; ++u) {
        const Eigen::Vector3d r = fr.rig.left.UnprojectToRay({u, v});
        const double z = -(d - 0.06) / n.dot(r) * r.z();
        fr.depth.at<float>(v, u) = static_cast<float>(z + 1.4e-3 * z * z * N(rng));
      }
    Eigen::Isometry3d L = Eigen::Isometry3d::Identity();
    Eigen::Matrix3d R;
    R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
    L.linear() = R;
    L.translation() = Eigen::Vector3d(-0.1, 0, 0.9);
    fr.rig.laser_from_camera = L;
    fr.rig.camera_height_m = 1.2;
    const Eigen::Vector3d nL = R * n, pL = L * (-d * n);
    const Eigen::Vector2d n2 = nL.head<2>().normalized();
    const double c = -n2.dot(pL.head<2>());
    fr.scan.angle_min_rad = -2.35619449;
    fr.scan.angle_increment_rad = 0.25 * M_PI / 180;
    fr.scan.range_max_m = 5.6;
    for (int i = 0; i < 1081; ++i) {
      const double a = fr.scan.AngleRad(static_cast<std::size_t>(i));
      const double den = n2.dot(Eigen::Vector2d(std::cos(a), std::sin(a)));
      const double t = std::abs(den) > 1e-9 ? -c / den : -1;
      fr.scan.ranges_m.push_back(t > 0 && t < 5.6 ? t + 0.01 * N(rng) : std::numeric_limits<double>::quiet_NaN());
    }
    fr.image = cv::Mat(480, 640, CV_8UC3, cv::Scalar(40, 80, 140));
    cv::circle(fr.image, cv::Point(430, 310), 9, cv::Scalar(180, 180, 185), cv::FILLED);
    cv::rectangle(fr.image, cv::Rect(381, 306, 55, 9), cv::Scalar(180, 180, 185), cv::FILLED);
    features::HandleInput h;
    h.detection = Detection{"handle", 0.9, Box2d{380, 300, 60, 20}};
    fr.handles = {h};
    fr.fronts = {Detection{"door", 0.9, Box2d{150, -0.5, 300, 480}}};  // reaching below the image (and the scan plane)
    return fr;
  }();
  return f;
}

void RunFeatures(benchmark::State& state, features::SensorMode mode) {
  const Frame& f = GetFrame();
  features::FeatureInputs in;
  in.rig = &f.rig;
  if (mode == features::SensorMode::kDepth) in.depth_m = f.depth;
  else in.scan = f.scan, in.image_bgr = f.image;
  in.handles = f.handles;
  in.fronts = f.fronts;
  features::FeatureOptions o;
  o.sensor = mode;
  for (auto _ : state) {
    auto out = features::ExtractFeatures(in, f.model, o);
    if (out.objects.empty() || out.objects[0].status != "measured") state.SkipWithError("not measured");
    else if (mode == features::SensorMode::kDepth && out.objects[0].extra.value("keypoints_from", "") != "handle_depth")
      state.SkipWithError("depth keypoints not measured on the handle");
    else if (mode == features::SensorMode::kLaser && out.objects[0].extra.value("keypoints_from", "") != "handle_image")
      state.SkipWithError("laser keypoints not measured on the handle's silhouette");
    benchmark::DoNotOptimize(out);
  }
}

void BM_FeaturesDepth(benchmark::State& state) { RunFeatures(state, features::SensorMode::kDepth); }
void BM_FeaturesLaser(benchmark::State& state) { RunFeatures(state, features::SensorMode::kLaser); }
BENCHMARK(BM_FeaturesDepth)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FeaturesLaser)->Unit(benchmark::kMillisecond);

// Context on 200 raw detections: prior re-weighting, NMS, k-means, band search.
void BM_Context(benchmark::State& state) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<Detection> raw;
  for (int i = 0; i < 200; ++i) raw.push_back({"handle", U(rng), {U(rng) * 600, U(rng) * 440, 20 + 40 * U(rng), 10 + 20 * U(rng)}});
  const context::LocationPrior prior = context::FitLocationPrior({{0.5, 0.55}, {0.3, 0.6}});
  for (auto _ : state) {
    const auto scored = context::ApplyLocationPrior(raw, prior, 640, 480);
    const auto nms = context::NonMaxSuppression(scored);
    const auto clusters = context::ClusterDetections(scored, nms);
    auto sel = context::SelectHandlesInBand(clusters);
    benchmark::DoNotOptimize(sel);
  }
}
BENCHMARK(BM_Context)->Unit(benchmark::kMillisecond);

}  // namespace
