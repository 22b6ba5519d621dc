#pragma once
// Simulated static records with known noise terms (tests only).
#include <cmath>
#include <random>
#include <vector>

namespace sinsid::test {

struct SimNoise {
  double rate_hz = 100.0;
  double white_N = 0.0;       ///< u*sqrt(s): per-sample sigma N / sqrt(dt)
  double gm_sigma = 0.0;      ///< u
  double gm_tau_s = 1.0;
  double rrw_K = 0.0;         ///< u/sqrt(s): per-sample step K sqrt(dt)
  double quant_step = 0.0;    ///< angle step S (u*s): output = diff of quantized angle / dt
};

/// y_k in u; GM started from its stationary distribution.
inline std::vector<double> Simulate(const SimNoise& s, size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double dt = 1.0 / s.rate_hz;
  const double phi = std::exp(-dt / s.gm_tau_s);
  const double sw = s.gm_sigma * std::sqrt(1.0 - phi * phi);
  double x = s.gm_sigma * nd(rng), b = 0.0, angle = 0.0, q_prev = 0.0;
  std::vector<double> y(n);
  for (size_t k = 0; k < n; ++k) {
    double v = s.white_N / std::sqrt(dt) * nd(rng) + x + b;
    x = phi * x + sw * nd(rng);
    b += s.rrw_K * std::sqrt(dt) * nd(rng);
    if (s.quant_step > 0.0) {  // quantize the integrated angle, output its difference
      angle += v * dt;
      const double q = std::round(angle / s.quant_step) * s.quant_step;
      v = (q - q_prev) / dt;
      q_prev = q;
    }
    y[k] = v;
  }
  return y;
}

}  // namespace sinsid::test
