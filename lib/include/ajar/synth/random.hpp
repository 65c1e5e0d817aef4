// Deterministic random numbers for the synthetic-scene renderer.
// Same seed and stream => the same sequence on every run (no time, no global state). The
// distributions are written out here instead of std::uniform_real_distribution /
// std::normal_distribution, whose algorithms the C++ standard leaves to the library vendor.
#pragma once

#include <cstdint>
#include <random>

namespace ajar::synth {

/// Mixes a seed and a stream number (e.g. frame index, sensor) into one 64-bit seed (SplitMix64).
std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream_a, std::uint64_t stream_b = 0);

/// A std::mt19937_64 with portable distributions. One instance per independent stream.
/// Thread safety: not thread-safe; one instance per thread (MixSeed gives each its stream).
class SynthRng {
 public:
  /// Seeds with MixSeed(seed, stream_a, stream_b).
  explicit SynthRng(std::uint64_t seed, std::uint64_t stream_a = 0, std::uint64_t stream_b = 0);
  /// Next raw 64-bit value.
  std::uint64_t Next() { return engine_(); }
  /// Uniform in [lo, hi) (53-bit resolution).
  double Uniform(double lo, double hi);
  /// Uniform integer in [lo, hi] (inclusive).
  int UniformInt(int lo, int hi);
  /// True with probability p.
  bool Bernoulli(double p) { return Uniform(0.0, 1.0) < p; }
  /// Normal(mean, sigma) by the Box–Muller transform (one value per call, none cached).
  double Normal(double mean, double sigma);
  /// Standard normal from a 65536-entry inverse-CDF table (16 random bits per value): fast, for
  /// per-pixel image and depth noise. Tails are cut at about ±4.3 sigma.
  float FastNormal();

 private:
  std::mt19937_64 engine_;
  std::uint64_t bits_ = 0;
  int bits_left_ = 0;
};

}  // namespace ajar::synth
