// Fusion benchmarks (issue 6): the force/kinematic task frame from a recorded hand trajectory
// (fusion::HandTaskFrameAt: the origin line, the pull-direction tangent and the Ceres circle fit
// for the hinge, with or without its covariance, and the pull direction from it) per call, against
// the trajectory length, with the circle fitted on every sample and on at most
// HandFrameOptions::circle_max_points of them; and one VisionHandFuser::Update
// (what `ajar track --hand` adds per stereo pair), with and without the adaptive scale and vision
// offset (VisionHandFusionOptions::adaptive: its 40-frame window is full after the first calls).
// Trajectory: a hand on a 0.7 m circle about a vertical hinge, 0.6 rad of arc, 8 mm noise per
// sample (seeded).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "ajar/fusion/fusion.hpp"

namespace {

std::vector<ajar::fusion::TimedPosition> Trajectory(int n) {
  std::mt19937 rng(77);
  std::normal_distribution<double> g(0.0, 0.008);
  std::vector<ajar::fusion::TimedPosition> h;
  for (int i = 0; i < n; ++i) {
    const double a = 0.6 * i / (n - 1);
    const Eigen::Vector3d p = Eigen::Vector3d(-0.5, 0.1, 1.6) + 0.7 * Eigen::Vector3d(std::cos(a), 0, -std::sin(a));
    h.push_back({10.0 * i / (n - 1), p + Eigen::Vector3d(g(rng), g(rng), g(rng))});
  }
  return h;
}

// Args: samples, circle_max_points (0 = every sample), pull (0: the circle fit without its
// covariance, the tangent pull direction; 1: the default, with the covariance; 2: the pull
// direction from the circle, HandFrameOptions::pull_from_circle).
void BM_HandTaskFrameAt(benchmark::State& state) {
  const auto h = Trajectory(static_cast<int>(state.range(0)));
  ajar::fusion::HandFrameOptions o;
  o.circle_max_points = static_cast<int>(state.range(1));
  o.trajectory.circle_covariance = state.range(2) > 0;
  o.pull_from_circle = state.range(2) == 2;
  double radius = 0;
  for (auto _ : state) {
    const ajar::fusion::HandFrame f = ajar::fusion::HandTaskFrameAt(h, 10.0, o);
    radius = f.circle ? f.circle->radius_m : 0.0;
    benchmark::DoNotOptimize(radius);
  }
  state.counters["radius_mm"] = 1000 * radius;  // the fit's answer (0.7 m true), to compare the cap's effect
}
BENCHMARK(BM_HandTaskFrameAt)
    ->Args({120, 0, 1})->Args({1200, 0, 1})->Args({6000, 0, 1})->Args({1200, 200, 1})->Args({6000, 200, 1})
    ->Args({1200, 200, 0})->Args({1200, 200, 2})->Args({6000, 0, 0})
    ->ArgNames({"samples", "circle_max", "pull"})
    ->Unit(benchmark::kMillisecond);

// Args: samples, adaptive (0/1).
void BM_VisionHandFuserUpdate(benchmark::State& state) {
  const auto h = Trajectory(static_cast<int>(state.range(0)));
  ajar::fusion::VisionHandFusionOptions o;
  o.adaptive = state.range(1) != 0;
  ajar::fusion::VisionHandFuser fuser(h, o);
  ajar::ObjectResult vision;
  vision.status = "measured";
  ajar::PoseWithCovariance p;
  p.position = h.back().p + Eigen::Vector3d(0.005, 0, 0);
  p.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  vision.task_frame = p;
  for (auto _ : state) benchmark::DoNotOptimize(fuser.Update(10.0, vision));
}
BENCHMARK(BM_VisionHandFuserUpdate)
    ->Args({120, 0})->Args({120, 1})->Args({1200, 0})->Args({1200, 1})
    ->ArgNames({"samples", "adaptive"})
    ->Unit(benchmark::kMillisecond);

}  // namespace
