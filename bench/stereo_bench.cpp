// Stereo benchmarks (issue 6): HandleTracker per 640×480 stereo pair in ROI mode and with a
// whole-image search, the door-axis step per pair, and OpenCV CSRT / KCF updates on the same left
// image in the same process. The pair is a rendered synthetic door scene (seed 9104, frame 2).
#include <benchmark/benchmark.h>

#include <opencv2/tracking.hpp>

#include "ajar/stereo/door_axis.hpp"
#include "ajar/stereo/tracker.hpp"
#include "ajar/synth/generator.hpp"

namespace {

struct Pair {
  ajar::Rig rig;
  cv::Mat left, right;
  ajar::Box2d box;
  Eigen::Vector2d ip_img;
  Eigen::Vector3d ip;
  Eigen::Vector2d gamma;
};

const Pair& GetPair() {
  static const Pair pair = [] {
    ajar::synth::SynthOptions o;
    o.frames = 40;
    o.seed = 9104;
    o.sensors.stereo = true;
    o.sequence.enabled = true;
    o.scene.min_distance_m = 0.7;
    o.scene.max_distance_m = 1.2;
    o.scene.glass_probability = 0;
    const auto srig = ajar::synth::MakeSynthRig(o);
    const auto f = ajar::synth::RenderSynthFrame(o, srig, 2);
    Pair p;
    p.rig = srig.rig;
    p.left = f.left.bgr;
    p.right = f.right->bgr;
    const auto& h = f.truth.objects->front();
    p.box = *h.box;
    p.ip_img = h.ip_img.value_or(p.box.Centre());
    p.ip = h.ip.value_or(Eigen::Vector3d(0, 0, 1));
    p.gamma = Eigen::Vector2d(f.truth.door->extra.value("hinge_side", std::string("left")) == "left" ? -1.0 : 1.0, 0.0);
    return p;
  }();
  return pair;
}

void BM_StereoTrackerRoi(benchmark::State& state) {
  const Pair& p = GetPair();
  ajar::stereo::HandleTrackerOptions o;
  o.gamma_r_img = p.gamma;
  ajar::stereo::HandleTracker tracker(p.rig, o);
  tracker.InitBox(p.box);
  tracker.Update(p.left, p.right);
  int measured = 0;
  for (auto _ : state) {
    const auto t = tracker.Update(p.left, p.right);
    measured += t.status == "measured";
    benchmark::DoNotOptimize(t.ip_img);
  }
  state.counters["measured"] = measured / static_cast<double>(state.iterations());
}
BENCHMARK(BM_StereoTrackerRoi)->Unit(benchmark::kMillisecond);

void BM_StereoTrackerWholeImage(benchmark::State& state) {
  const Pair& p = GetPair();
  ajar::stereo::HandleTrackerOptions o;
  o.gamma_r_img = p.gamma;
  o.full_search_after_frames = 0;  // every frame searches the whole image (re-acquisition cost)
  ajar::stereo::HandleTracker tracker(p.rig, o);
  for (auto _ : state) benchmark::DoNotOptimize(tracker.Update(p.left, p.right).ip_img);
}
BENCHMARK(BM_StereoTrackerWholeImage)->Unit(benchmark::kMillisecond);

// The whole-image search against the grid step (HandleTrackerOptions::tile_step_fraction, the
// argument in per cent of the tile radius; 67 = the default 2/3).
void BM_StereoTrackerWholeImageStep(benchmark::State& state) {
  const Pair& p = GetPair();
  ajar::stereo::HandleTrackerOptions o;
  o.gamma_r_img = p.gamma;
  o.full_search_after_frames = 0;
  o.tile_step_fraction = state.range(0) == 67 ? 2.0 / 3.0 : state.range(0) / 100.0;
  ajar::stereo::HandleTracker tracker(p.rig, o);
  for (auto _ : state) benchmark::DoNotOptimize(tracker.Update(p.left, p.right).ip_img);
}
BENCHMARK(BM_StereoTrackerWholeImageStep)->Arg(67)->Arg(80)->Arg(100)->Unit(benchmark::kMillisecond);

void BM_StereoDoorAxis(benchmark::State& state) {
  const Pair& p = GetPair();
  ajar::stereo::HandleObservation h;
  h.ip_img = p.ip_img;
  h.ip = p.ip;
  for (auto _ : state) benchmark::DoNotOptimize(ajar::stereo::EstimateDoorAxis(p.rig, p.left, p.right, h).ok);
}
BENCHMARK(BM_StereoDoorAxis)->Unit(benchmark::kMillisecond);

template <class Make>
void TrackerBench(benchmark::State& state, Make make) {
  const Pair& p = GetPair();
  cv::Ptr<cv::Tracker> t = make();
  const cv::Rect box(cvRound(p.box.x), cvRound(p.box.y), cvRound(p.box.w), cvRound(p.box.h));
  t->init(p.left, box);
  cv::Rect r;
  for (auto _ : state) benchmark::DoNotOptimize(t->update(p.left, r));
}
void BM_CsrtUpdate(benchmark::State& state) { TrackerBench(state, [] { return cv::TrackerCSRT::create(); }); }
void BM_KcfUpdate(benchmark::State& state) { TrackerBench(state, [] { return cv::TrackerKCF::create(); }); }
BENCHMARK(BM_CsrtUpdate)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_KcfUpdate)->Unit(benchmark::kMillisecond);

}  // namespace
