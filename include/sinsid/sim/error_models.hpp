#pragma once
// Random processes of the sensor error model (docs/simulator.md section 4).
// Every error source draws from its own seeded stream, so adding or removing
// one source leaves the realizations of all others unchanged.
#include <cmath>
#include <cstdint>
#include <random>
#include <string_view>

namespace sinsid::sim {

/// Seed of stream (source, index) derived from the scenario seed
/// (FNV-1a of the name mixed with SplitMix64; stable across platforms).
uint64_t StreamSeed(uint64_t scenario_seed, std::string_view source, uint64_t index);

/// One independent random stream: mt19937_64 + libstdc++'s normal distribution.
class RandomStream {
 public:
  explicit RandomStream(uint64_t seed) : engine_(seed) {}
  double Normal() { return normal_(engine_); }
  double Uniform() { return uniform_(engine_); }        ///< [0, 1)
  double Exponential(double mean) { return -mean * std::log1p(-Uniform()); }

 private:
  std::mt19937_64 engine_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

/// First-order Gauss-Markov process (paper eq. 9) in its exact discrete form:
///   x_{k+1} = exp(-dt/tau) x_k + sigma sqrt(1 - exp(-2 dt/tau)) w_k,
/// started from a stationary draw x_0 = sigma w_0, so that
/// E[x_k x_{k+m}] = sigma^2 exp(-m dt/tau) (eq. 10) for all k.
class GaussMarkov {
 public:
  GaussMarkov(double sigma, double tau_s, double dt_s, uint64_t seed)
      : rng_(seed),
        phi_(std::exp(-dt_s / tau_s)),
        q_(sigma * std::sqrt(-std::expm1(-2.0 * dt_s / tau_s))),
        x_(sigma > 0.0 ? sigma * rng_.Normal() : 0.0),
        on_(sigma > 0.0) {}
  [[nodiscard]] double value() const { return x_; }
  /// Advance one step and return the new value.
  double Step() {
    if (on_) x_ = phi_ * x_ + q_ * rng_.Normal();
    return x_;
  }

 private:
  RandomStream rng_;
  double phi_, q_, x_;
  bool on_;
};

/// Quantizer of increments with a carried residual (the sensor's counter):
/// out_k = LSB * round((in_k + r_{k-1}) / LSB), r_k = in_k + r_{k-1} - out_k,
/// so the sum of outputs tracks the sum of inputs within one LSB.
class Quantizer {
 public:
  explicit Quantizer(double lsb) : lsb_(lsb) {}
  double operator()(double in) {
    if (!(lsb_ > 0.0)) return in;
    const double total = in + residual_;
    const double out = lsb_ * std::nearbyint(total / lsb_);
    residual_ = total - out;
    return out;
  }
  [[nodiscard]] double residual() const { return residual_; }

 private:
  double lsb_;
  double residual_ = 0.0;
};

}  // namespace sinsid::sim
