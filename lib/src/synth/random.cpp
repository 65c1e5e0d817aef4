#include "ajar/synth/random.hpp"

#include <array>
#include <cmath>
#include <vector>

namespace ajar::synth {

namespace {

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Acklam's rational approximation of the inverse normal CDF (relative error < 1.2e-9).
double InverseNormalCdf(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                                 1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                                 6.680131188771972e+01, -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                                 -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                                 3.754408661907416e+00};
  constexpr double kLow = 0.02425;
  if (p < kLow) {
    const double q = std::sqrt(-2.0 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  if (p > 1.0 - kLow) return -InverseNormalCdf(1.0 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
}

// Table of standard normal quantiles at (i + 0.5) / 65536, rescaled to unit variance.
const std::vector<float>& NormalTable() {
  static const std::vector<float> table = [] {
    std::vector<double> v(65536);
    double sum_sq = 0.0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      v[i] = InverseNormalCdf((static_cast<double>(i) + 0.5) / 65536.0);
      sum_sq += v[i] * v[i];
    }
    const double scale = 1.0 / std::sqrt(sum_sq / static_cast<double>(v.size()));
    std::vector<float> f(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) f[i] = static_cast<float>(v[i] * scale);
    return f;
  }();
  return table;
}

}  // namespace

std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream_a, std::uint64_t stream_b) {
  return SplitMix64(SplitMix64(SplitMix64(seed) ^ stream_a) ^ (stream_b * 0x632be59bd9b4e019ULL));
}

SynthRng::SynthRng(std::uint64_t seed, std::uint64_t stream_a, std::uint64_t stream_b)
    : engine_(MixSeed(seed, stream_a, stream_b)) {}

double SynthRng::Uniform(double lo, double hi) {
  const double u = static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}

int SynthRng::UniformInt(int lo, int hi) {
  if (hi <= lo) return lo;
  const std::uint64_t span = static_cast<std::uint64_t>(hi - lo) + 1;
  return lo + static_cast<int>(engine_() % span);
}

double SynthRng::Normal(double mean, double sigma) {
  const double u1 = (static_cast<double>(engine_() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
  const double u2 = static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0);
  return mean + sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

float SynthRng::FastNormal() {
  static const std::vector<float>& table = NormalTable();
  if (bits_left_ == 0) {
    bits_ = engine_();
    bits_left_ = 4;
  }
  const auto index = static_cast<std::size_t>(bits_ & 0xffffu);
  bits_ >>= 16;
  --bits_left_;
  return table[index];
}

}  // namespace ajar::synth
