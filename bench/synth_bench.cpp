// Speed of the synthetic-scene renderer (issue 3 targets, one core): >= 10 frames/s for
// 640x480 RGB + depth, >= 5 frames/s for a stereo pair + depth + laser scan.
// Run: build/bench/ajar_bench --benchmark_filter=Synth --benchmark_repetitions=5
#include <benchmark/benchmark.h>

#include "ajar/synth/generator.hpp"

namespace {

ajar::synth::SynthOptions BenchOptions(const char* sensors) {
  ajar::synth::SynthOptions o;
  o.frames = 16;
  o.seed = 11;
  o.scene.kind = ajar::synth::SceneKind::kMixed;
  o.sensors = ajar::synth::ParseSensors(sensors);
  return o;
}

// One frame per iteration (cycling over 16 different scenes): scene, render, truth; no files.
void RunFrames(benchmark::State& state, const char* sensors) {
  const ajar::synth::SynthOptions o = BenchOptions(sensors);
  const ajar::synth::SynthRig rig = ajar::synth::MakeSynthRig(o);
  int i = 0;
  for (auto _ : state) {
    ajar::synth::SynthFrame f = ajar::synth::RenderSynthFrame(o, rig, i);
    benchmark::DoNotOptimize(f.left.bgr.data);
    i = (i + 1) % o.frames;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_SynthRgbDepth640(benchmark::State& state) { RunFrames(state, "mono,depth"); }
void BM_SynthStereoDepthLaser640(benchmark::State& state) { RunFrames(state, "stereo,depth,laser"); }
void BM_SynthMono640(benchmark::State& state) { RunFrames(state, "mono"); }

}  // namespace

BENCHMARK(BM_SynthRgbDepth640)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_SynthStereoDepthLaser640)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_SynthMono640)->Unit(benchmark::kMillisecond)->MinTime(2.0);
