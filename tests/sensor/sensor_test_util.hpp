#pragma once
// Small synthetic IMU generator for the primary-processing tests (the
// simulator in src/sim is deliberately not used here).
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "sinsid/io/drive.hpp"
#include "sinsid/sensor/primary_processing.hpp"

namespace sinsid::test {

struct SyntheticImu {
  std::vector<io::ImuRecord> records;
  std::vector<std::array<double, 6>> truth;  ///< noise-free rate-equivalent signal per channel
};

struct SyntheticSpec {
  int64_t n = 100000;
  double rate_hz = 1000.0;
  double sigma_gyro_radps = 1e-3;
  double sigma_accel_mps2 = 1e-2;
  double amp_gyro_radps = 0.05;    ///< slow sinusoid on every channel
  double amp_accel_mps2 = 0.5;
  double freq_hz = 0.5;
  uint64_t seed = 1;
  bool laplace_channel5 = false;   ///< accel z noise Laplace instead of Gaussian (same variance)
};

/// Rates (rad/s) and specific forces (m/s^2): mean + slow sinusoid + white noise.
inline SyntheticImu MakeSynthetic(const SyntheticSpec& s) {
  SyntheticImu out;
  out.records.resize(static_cast<size_t>(s.n));
  out.truth.resize(static_cast<size_t>(s.n));
  std::mt19937_64 rng(s.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::exponential_distribution<double> expo(1.0);
  std::uniform_int_distribution<int> coin(0, 1);
  const double mean[6] = {1e-4, -2e-4, 7.3e-5, 0.1, -0.2, -9.8};
  const double dt_ns = 1e9 / s.rate_hz;
  for (int64_t i = 0; i < s.n; ++i) {
    auto& r = out.records[static_cast<size_t>(i)];
    r.t_ns = static_cast<TimeNs>(std::llround(static_cast<double>(i) * dt_ns));
    const double t = static_cast<double>(i) / s.rate_hz;
    for (int c = 0; c < 6; ++c) {
      const bool g = c < 3;
      const double truth = mean[c] + (g ? s.amp_gyro_radps : s.amp_accel_mps2) *
                                         std::sin(2.0 * kPi * s.freq_hz * t + 0.7 * c);
      double noise = gauss(rng);
      if (c == 5 && s.laplace_channel5) noise = (coin(rng) ? 1.0 : -1.0) * expo(rng) / std::sqrt(2.0);
      const double y = truth + (g ? s.sigma_gyro_radps : s.sigma_accel_mps2) * noise;
      out.truth[static_cast<size_t>(i)][static_cast<size_t>(c)] = truth;
      (g ? r.gyro[c] : r.accel[c - 3]) = y;
    }
  }
  return out;
}

inline double& Value(io::ImuRecord& r, int c) { return c < 3 ? r.gyro[c] : r.accel[c - 3]; }

inline sensor::ImuStreamInfo RateStream(double rate_hz = 1000.0) {
  sensor::ImuStreamInfo s;
  s.raw_rate_hz = rate_hz;
  return s;
}

}  // namespace sinsid::test
