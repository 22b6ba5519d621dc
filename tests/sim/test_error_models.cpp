// Statistics of the error sources (fixed seeds, long runs, tolerances ~4 sigma).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sinsid/sim/error_models.hpp"

namespace sinsid::sim {
namespace {

TEST(GaussMarkov, StationaryVarianceAndCorrelationAtTau) {
  const double sigma = 2.0, tau = 50.0, dt = 1.0;
  // Many independent realizations (separate seeds): variance at every step and
  // correlation between x_k and x_{k + tau/dt} (eq. 10: e^-1).
  const int runs = 4000, lag = 50, steps = 120;
  double s_xx0 = 0, s_xxL = 0, s_x0x0 = 0, s_last = 0;
  for (int r = 0; r < runs; ++r) {
    GaussMarkov gm(sigma, tau, dt, StreamSeed(11, "gm_test", r));
    const double x0 = gm.value();  // stationary start
    double x_lag = 0.0, x = x0;
    for (int k = 1; k <= steps; ++k) {
      x = gm.Step();
      if (k == lag) x_lag = x;
    }
    s_x0x0 += x0 * x0;
    s_xx0 += x0 * x_lag;
    s_xxL += x_lag * x_lag;
    s_last += x * x;
  }
  const double var0 = s_x0x0 / runs, varL = s_xxL / runs, var_end = s_last / runs;
  const double rel_tol = 4.0 * std::sqrt(2.0 / runs);  // ~4 sigma of a variance estimate
  EXPECT_NEAR(var0 / (sigma * sigma), 1.0, rel_tol);
  EXPECT_NEAR(varL / (sigma * sigma), 1.0, rel_tol);
  EXPECT_NEAR(var_end / (sigma * sigma), 1.0, rel_tol);
  EXPECT_NEAR(s_xx0 / runs / (sigma * sigma), std::exp(-1.0), 4.0 / std::sqrt(runs));
}

TEST(GaussMarkov, SingleLongRunAutocorrelation) {
  const double sigma = 0.5, tau = 20.0, dt = 0.5;
  GaussMarkov gm(sigma, tau, dt, 99);
  const int n = 400000, lag = static_cast<int>(tau / dt);
  std::vector<double> x(n);
  for (int k = 0; k < n; ++k) x[k] = gm.Step();
  double v = 0, c = 0;
  for (int k = 0; k + lag < n; ++k) v += x[k] * x[k], c += x[k] * x[k + lag];
  EXPECT_NEAR(v / (n - lag), sigma * sigma, 0.03 * sigma * sigma);
  EXPECT_NEAR(c / v, std::exp(-1.0), 0.03);
  // Off: exactly zero.
  GaussMarkov off(0.0, tau, dt, 1);
  EXPECT_EQ(off.Step(), 0.0);
}

TEST(RandomWalk, AngleRandomWalkGrowsAsSqrtTime) {
  // Increment noise N sqrt(dt) w summed over T: variance N^2 T (ARW).
  const double N = 1e-3, dt = 0.01;
  const int runs = 2000, steps = 1000;  // T = 10 s
  double s2 = 0.0, s2_half = 0.0;
  for (int r = 0; r < runs; ++r) {
    RandomStream rng(StreamSeed(5, "arw_test", r));
    double a = 0.0;
    for (int k = 1; k <= steps; ++k) {
      a += N * std::sqrt(dt) * rng.Normal();
      if (k == steps / 2) s2_half += a * a;
    }
    s2 += a * a;
  }
  const double tol = 4.0 * std::sqrt(2.0 / runs);
  EXPECT_NEAR(s2 / runs / (N * N * 10.0), 1.0, tol);
  EXPECT_NEAR(s2_half / runs / (N * N * 5.0), 1.0, tol);
}

TEST(Quantizer, CarriesResidualSoSumsAgree) {
  const double lsb = 1e-3;
  Quantizer q(lsb);
  RandomStream rng(3);
  double in_sum = 0.0, out_sum = 0.0;
  for (int k = 0; k < 100000; ++k) {
    const double x = 2.3e-4 + 1e-4 * rng.Normal();
    const double y = q(x);
    in_sum += x;
    out_sum += y;
    ASSERT_NEAR(y / lsb, std::round(y / lsb), 1e-9);  // multiples of the LSB
    ASSERT_LE(std::abs(q.residual()), 0.5 * lsb + 1e-15);
  }
  EXPECT_NEAR(out_sum, in_sum, 0.5 * lsb + 1e-9);
  // Most outputs are 0 (inputs are a quarter LSB): the carry is what keeps the mean.
  Quantizer off(0.0);
  EXPECT_EQ(off(1.2345), 1.2345);
}

TEST(Streams, IndependentAndStable) {
  EXPECT_NE(StreamSeed(1, "gyro_gm", 0), StreamSeed(1, "gyro_gm", 1));
  EXPECT_NE(StreamSeed(1, "gyro_gm", 0), StreamSeed(2, "gyro_gm", 0));
  EXPECT_NE(StreamSeed(1, "gyro_gm", 0), StreamSeed(1, "accel_gm", 0));
  EXPECT_EQ(StreamSeed(7, "x", 3), StreamSeed(7, "x", 3));
  RandomStream a(StreamSeed(1, "s", 0)), b(StreamSeed(1, "s", 0));
  for (int i = 0; i < 100; ++i) ASSERT_EQ(a.Normal(), b.Normal());
}

}  // namespace
}  // namespace sinsid::sim
