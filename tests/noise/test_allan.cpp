#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "noise/sim_noise.hpp"
#include "sinsid/noise/allan.hpp"
#include "sinsid/noise/noise_model.hpp"

using namespace sinsid;
using namespace sinsid::noise;

TEST(ChiSquare, QuantilesMatchTables) {
  // Standard table values (Abramowitz & Stegun Table 26.8).
  EXPECT_NEAR(ChiSquareQuantile(0.975, 10.0), 20.483, 2e-3);
  EXPECT_NEAR(ChiSquareQuantile(0.025, 10.0), 3.247, 2e-3);
  EXPECT_NEAR(ChiSquareQuantile(0.95, 1.0), 3.841, 2e-3);
  EXPECT_NEAR(ChiSquareQuantile(0.5, 2.0), 2.0 * std::log(2.0), 1e-9);  // chi2(2) is exponential
  EXPECT_NEAR(ChiSquareQuantile(0.99, 100.0), 135.807, 5e-3);
  // Large nu (Wilson-Hilferty branch) continuous with the exact branch.
  EXPECT_NEAR(ChiSquareQuantile(0.975, 200.0001) / ChiSquareQuantile(0.975, 199.9999), 1.0, 1e-4);
  EXPECT_NEAR(ChiSquareQuantile(0.16, 1e6) / 1e6, 1.0 - std::sqrt(2.0 / 1e6), 1e-5);
  EXPECT_TRUE(std::isnan(ChiSquareQuantile(1.5, 3.0)));
}

TEST(Allan, WhiteNoiseFollowsNOverSqrtTau) {
  test::SimNoise s;
  s.white_N = 1e-3;
  const auto y = test::Simulate(s, 200000, 7);
  auto c = ComputeAllanDeviation(y.data(), y.size(), s.rate_hz, {.points_per_octave = 2});
  ASSERT_TRUE(c.ok());
  int inside = 0, total = 0;
  for (const AllanPoint& p : c->points) {
    const double truth = s.white_N / std::sqrt(p.tau_s);
    EXPECT_LT(p.adev_lo, p.adev);
    EXPECT_GT(p.adev_hi, p.adev);
    EXPECT_NEAR(p.adev / truth, 1.0, 6.0 * (p.adev_hi - p.adev_lo) / (2.0 * p.adev)) << "tau " << p.tau_s;
    inside += (truth >= p.adev_lo && truth <= p.adev_hi);
    ++total;
  }
  EXPECT_GE(inside, total / 2);
  // Octave spacing: first points at m = 1, 2(sqrt 2 rounds to 1 -> dropped), 2, 3, 4 ...
  EXPECT_EQ(c->points[0].m, 1u);
  EXPECT_EQ(c->points[1].m, 2u);
}

TEST(Allan, RejectsBadInput) {
  std::vector<double> y(5, 0.0);
  EXPECT_FALSE(ComputeAllanDeviation(y.data(), y.size(), 100.0).ok());
  y.assign(100, 0.0);
  y[42] = std::nan("");
  auto c = ComputeAllanDeviation(y.data(), y.size(), 100.0);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().line, 43);
  y[42] = 0.0;
  EXPECT_FALSE(ComputeAllanDeviation(y.data(), y.size(), -1.0).ok());
  EXPECT_FALSE(ComputeAllanDeviation(y.data(), y.size(), 100.0, {.points_per_octave = 0}).ok());
}

// The EDF intervals must cover the true ADEV at about the nominal rate
// (Monte Carlo over independent records; white rate noise and random walk).
TEST(Allan, EdfIntervalsCover) {
  for (int kind = 0; kind < 2; ++kind) {
    test::SimNoise s;
    if (kind == 0) s.white_N = 1.0; else s.rrw_K = 1.0;
    const size_t n = 2048;
    const int runs = 300;
    std::vector<int> hit;
    std::vector<double> truth;
    NoiseModel model;
    model.terms.push_back({kind == 0 ? TermKind::kWhite : TermKind::kRateRandomWalk, 1.0});
    for (int r = 0; r < runs; ++r) {
      const auto y = test::Simulate(s, n, 1000 + r + 7919 * kind);
      auto c = ComputeAllanDeviation(y.data(), n, s.rate_hz, {.points_per_octave = 1, .confidence = 0.9});
      ASSERT_TRUE(c.ok());
      std::vector<double> mu(c->points.size(), kind == 0 ? -1.0 : 1.0);  // known slope: EDF of the true type
      UpdateConfidenceIntervals(mu, &*c);
      if (hit.empty()) hit.assign(c->points.size(), 0);
      for (size_t i = 0; i < c->points.size(); ++i) {
        const double t = std::sqrt(model.Avar(static_cast<double>(c->points[i].m), 1.0 / s.rate_hz));
        hit[i] += (t >= c->points[i].adev_lo && t <= c->points[i].adev_hi);
      }
    }
    for (size_t i = 0; i < hit.size(); ++i) {
      const double cover = static_cast<double>(hit[i]) / runs;
      // 90 % nominal; binomial sd 1.7 %; the EDF formulas are approximations -> +-8 %.
      EXPECT_NEAR(cover, 0.90, 0.08) << (kind == 0 ? "white" : "rrw") << " point " << i;
    }
  }
}

// The discrete closed forms (AR(1), sampled random walk) against simulation.
TEST(Allan, DiscreteModelFormulasMatchSimulation) {
  struct Case { test::SimNoise s; NoiseTerm t; };
  std::vector<Case> cases;
  {
    Case c; c.s.gm_sigma = 2.0; c.s.gm_tau_s = 0.05;
    c.t = {TermKind::kGaussMarkov, 2.0, 0, 0.05}; cases.push_back(c);
  }
  {
    Case c; c.s.gm_sigma = 1.0; c.s.gm_tau_s = 3.0;
    c.t = {TermKind::kGaussMarkov, 1.0, 0, 3.0}; cases.push_back(c);
  }
  {
    Case c; c.s.rrw_K = 0.5; c.t = {TermKind::kRateRandomWalk, 0.5}; cases.push_back(c);
  }
  for (size_t ci = 0; ci < cases.size(); ++ci) {
    const auto& cs = cases[ci];
    NoiseModel m;
    m.terms.push_back(cs.t);
    double sum_log = 0.0;
    int npts = 0;
    for (int r = 0; r < 20; ++r) {
      auto y = test::Simulate(cs.s, 20000, 55 + r + 100 * ci);
      auto c = ComputeAllanDeviation(y.data(), y.size(), cs.s.rate_hz, {.points_per_octave = 1, .max_m_fraction = 0.02});
      ASSERT_TRUE(c.ok());
      for (const AllanPoint& p : c->points) {
        sum_log += std::log(p.avar / m.Avar(static_cast<double>(p.m), 1.0 / cs.s.rate_hz));
        ++npts;
      }
    }
    EXPECT_NEAR(sum_log / npts, 0.0, 0.1) << "case " << ci;
  }
}

// Long accelerometer-like records with a large mean (9.80665 m/s^2, white
// noise 1e-3, quantised to 1e-4), without and with a strong ramp (0.5 m/s^2
// over the record: theta then reaches ~6e4): the AVAR must agree with a
// long-double reference computed directly from the raw samples (64-bit
// mantissa: ~1e-9 relative here), i.e. the centring and the running sum cost
// no digits.
TEST(Allan, PrecisionWithLargeMean) {
  const size_t n = 1'000'000;
  for (double ramp : {0.0, 0.5}) {
    std::mt19937_64 rng(99);
    std::normal_distribution<double> nd(0.0, 1e-3);
    std::vector<double> y(n);
    for (size_t k = 0; k < n; ++k)
      y[k] = std::round((9.80665 + ramp * static_cast<double>(k) / n + nd(rng)) / 1e-4) * 1e-4;
    auto c = ComputeAllanDeviation(y.data(), n, 100.0, {.points_per_octave = 1});
    ASSERT_TRUE(c.ok());
    std::vector<long double> S(n + 1, 0.0L);
    for (size_t k = 0; k < n; ++k) S[k + 1] = S[k] + static_cast<long double>(y[k]);
    for (const AllanPoint& p : c->points) {
      if (p.m > 2048) break;
      const size_t m = p.m, L = n + 1 - 2 * m;
      long double ss = 0.0L;
      for (size_t k = 0; k < L; ++k) {
        const long double d = S[k + 2 * m] - 2.0L * S[k + m] + S[k];
        ss += d * d;
      }
      const double ref = static_cast<double>(ss / (2.0L * m * m * L));
      EXPECT_NEAR(p.avar / ref, 1.0, 1e-8) << "ramp " << ramp << " m " << m;
      EXPECT_EQ(p.n_terms, L);
    }
  }
}

// The blocked evaluation (blocks of 8192 terms, 8 lanes) equals the direct sum for
// sizes around the block boundaries and both spacings.
TEST(Allan, BlockedSumMatchesDirect) {
  for (size_t n : {8u, 4095u, 8191u, 8193u, 16390u, 40000u}) {
    std::mt19937_64 rng(n);
    std::normal_distribution<double> nd(0.0, 1.0);
    std::vector<double> y(n);
    for (double& v : y) v = nd(rng);
    for (int ppo : {1, 3}) {
      auto c = ComputeAllanDeviation(y.data(), n, 10.0, {.points_per_octave = ppo, .max_m_fraction = 0.5});
      ASSERT_TRUE(c.ok());
      double mean = 0.0;
      for (double v : y) mean += v;
      mean /= static_cast<double>(n);
      std::vector<double> th(n + 1, 0.0);
      for (size_t k = 0; k < n; ++k) th[k + 1] = th[k] + (y[k] - mean);
      for (const AllanPoint& p : c->points) {
        const size_t m = p.m, L = n + 1 - 2 * m;
        double ss = 0.0;
        for (size_t k = 0; k < L; ++k) ss += std::pow(th[k + 2 * m] - 2.0 * th[k + m] + th[k], 2);
        EXPECT_NEAR(p.avar / (ss / (2.0 * m * m * L)), 1.0, 1e-10) << "n " << n << " m " << m;
        EXPECT_NEAR(p.tau_s, static_cast<double>(m) / 10.0, 1e-12);
      }
      EXPECT_LE(c->points.back().m, n / 2);
    }
  }
}
