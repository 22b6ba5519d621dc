#include <gtest/gtest.h>

#include <cmath>

#include "noise/sim_noise.hpp"
#include "sinsid/core/conventions.hpp"
#include "sinsid/noise/allan.hpp"
#include "sinsid/noise/noise_model.hpp"

using namespace sinsid;
using namespace sinsid::noise;

namespace {
const NoiseTerm& Get(const NoiseModel& m, TermKind k) {
  const NoiseTerm* t = m.Find(k);
  EXPECT_NE(t, nullptr) << ToString(k);
  static NoiseTerm none;
  return t ? *t : none;
}
}  // namespace

// White + quantization + GM + rate random walk, 10^4 s at 100 Hz: each term
// is recovered within the stated tolerance (about 3 sigma of its spread over seeds).
TEST(NoiseFit, RecoversSimulatedTerms) {
  test::SimNoise s;
  s.white_N = 1e-3;
  s.quant_step = 2e-4;
  s.gm_sigma = 2e-4;
  s.gm_tau_s = 20.0;
  s.rrw_K = 2e-6;
  const auto y = test::Simulate(s, 1'000'000, 2024);
  auto c = ComputeAllanDeviation(y.data(), y.size(), s.rate_hz, {.points_per_octave = 4});
  ASSERT_TRUE(c.ok());
  AllanFitOptions o;
  o.quantization = true;
  o.rate_random_walk = true;
  o.n_gauss_markov = 1;
  auto f = FitAllan(*c, o);
  ASSERT_TRUE(f.ok()) << f.error().ToString();
  const NoiseModel& m = f->model;
  EXPECT_NEAR(Get(m, TermKind::kWhite).value / s.white_N, 1.0, 0.05);
  EXPECT_NEAR(Get(m, TermKind::kQuantization).value / (s.quant_step / std::sqrt(12.0)), 1.0, 0.3);
  const auto gm = m.GaussMarkovTerms();
  ASSERT_EQ(gm.size(), 1u);
  EXPECT_NEAR(gm[0].value / s.gm_sigma, 1.0, 0.3);
  // Single realisation, 500 correlation times: tau_c scatters by ~30 % over seeds.
  EXPECT_NEAR(std::log(gm[0].tau_s / s.gm_tau_s), 0.0, std::log(2.0));
  EXPECT_LT(std::fabs(gm[0].tau_s - s.gm_tau_s), 3.0 * gm[0].tau_sd_s);
  EXPECT_NEAR(Get(m, TermKind::kRateRandomWalk).value / s.rrw_K, 1.0, 0.6);
  EXPECT_LT(f->summary.chi2_per_dof, 3.0);
  EXPECT_GT(gm[0].value_sd, 0.0);
  // Wrong model (white only) fits much worse: the test can fail.
  auto w = FitAllan(*c, AllanFitOptions{});
  ASSERT_TRUE(w.ok());
  EXPECT_GT(w->summary.chi2_per_dof, 10.0 * f->summary.chi2_per_dof);
}

TEST(NoiseFit, TwoGaussMarkovTermsAndAutocovariance) {
  // Two GM terms (0.5 s and 30 s) + white, as in the filter model.
  const double rate = 100.0;
  test::SimNoise a, b;
  a.white_N = 5e-4;
  a.gm_sigma = 1e-3;
  a.gm_tau_s = 0.5;
  b.gm_sigma = 3e-4;
  b.gm_tau_s = 30.0;
  auto y = test::Simulate(a, 600'000, 11);
  const auto y2 = test::Simulate(b, 600'000, 12);
  for (size_t k = 0; k < y.size(); ++k) y[k] += y2[k];
  auto c = ComputeAllanDeviation(y.data(), y.size(), rate, {.points_per_octave = 4});
  ASSERT_TRUE(c.ok());
  auto f = FitAllan(*c, AllanFitOptions::GaussMarkov(2));
  ASSERT_TRUE(f.ok());
  const auto gm = f->model.GaussMarkovTerms();
  ASSERT_EQ(gm.size(), 2u);
  EXPECT_NEAR(std::log(gm[0].tau_s / 0.5), 0.0, std::log(1.4));
  EXPECT_NEAR(gm[0].value / 1e-3, 1.0, 0.2);
  EXPECT_NEAR(std::log(gm[1].tau_s / 30.0), 0.0, std::log(1.6));
  EXPECT_NEAR(gm[1].value / 3e-4, 1.0, 0.3);
  EXPECT_NEAR(f->model.Find(TermKind::kWhite)->value / 5e-4, 1.0, 0.05);

  auto acf = ComputeAutocovariance(y.data(), y.size(), rate, 20000);
  ASSERT_TRUE(acf.ok());
  AcfFitOptions ao;
  ao.n_gauss_markov = 2;
  auto af = FitAutocovariance(*acf, ao, &f->model);
  ASSERT_TRUE(af.ok());
  const auto ag = af->model.GaussMarkovTerms();
  EXPECT_NEAR(std::log(ag[0].tau_s / 0.5), 0.0, std::log(1.3));
  EXPECT_NEAR(ag[0].value / 1e-3, 1.0, 0.15);
  EXPECT_NEAR(std::log(ag[1].tau_s / 30.0), 0.0, std::log(2.0));
  EXPECT_NEAR(ag[1].value / 3e-4, 1.0, 0.4);
}

// The autocovariance fit's sigmas are honest: over 24 simulated records with a
// known GM (tau_c 2 s, sigma 1e-3) plus white noise, the normalised errors
// (estimate - truth) / reported sigma of tau_c and sigma have an RMS near 1
// (accepted 0.5-2), and the reported sigma of tau_c matches the spread of the
// estimates over seeds. Treating the strongly correlated lags as independent
// gave sigmas orders of magnitude too small (RMS z >> 2).
TEST(NoiseFit, AutocovarianceSigmasMatchMonteCarlo) {
  test::SimNoise s;
  s.rate_hz = 100.0;
  s.white_N = 5e-4;
  s.gm_sigma = 1e-3;
  s.gm_tau_s = 2.0;
  const size_t n = 200'000;  // 2000 s = 1000 correlation times
  const int n_seeds = 24;
  double z2_tau = 0.0, z2_sigma = 0.0, sum_tau = 0.0, sum_tau2 = 0.0, sum_sd_tau = 0.0;
  for (int seed = 0; seed < n_seeds; ++seed) {
    const auto y = test::Simulate(s, n, 1000 + static_cast<uint64_t>(seed));
    auto acf = ComputeAutocovariance(y.data(), y.size(), s.rate_hz, n / 20);  // as `sinsid allan`
    ASSERT_TRUE(acf.ok());
    auto f = FitAutocovariance(*acf, {.n_gauss_markov = 1}, nullptr);
    ASSERT_TRUE(f.ok()) << f.error().ToString();
    const NoiseTerm& t = f->model.terms[0];
    ASSERT_FALSE(t.at_bound);
    ASSERT_TRUE(std::isfinite(t.tau_sd_s) && std::isfinite(t.value_sd));
    // Not absurdly small: a 1000-correlation-time record resolves tau_c to a few percent at best.
    EXPECT_GT(t.tau_sd_s / t.tau_s, 5e-3);
    EXPECT_TRUE(std::isfinite(f->offset_sd));
    const double z_tau = (t.tau_s - s.gm_tau_s) / t.tau_sd_s, z_sigma = (t.value - s.gm_sigma) / t.value_sd;
    z2_tau += z_tau * z_tau;
    z2_sigma += z_sigma * z_sigma;
    sum_tau += t.tau_s;
    sum_tau2 += t.tau_s * t.tau_s;
    sum_sd_tau += t.tau_sd_s;
  }
  const double rms_tau = std::sqrt(z2_tau / n_seeds), rms_sigma = std::sqrt(z2_sigma / n_seeds);
  const double mean_tau = sum_tau / n_seeds;
  const double spread_tau = std::sqrt((sum_tau2 - n_seeds * mean_tau * mean_tau) / (n_seeds - 1));
  std::printf("ACF fit, %d seeds: RMS z tau %.2f, sigma %.2f; tau mean %.4f s, spread %.4f s, mean reported sd %.4f s\n",
              n_seeds, rms_tau, rms_sigma, mean_tau, spread_tau, sum_sd_tau / n_seeds);
  EXPECT_GT(rms_tau, 0.5);
  EXPECT_LT(rms_tau, 2.0);
  EXPECT_GT(rms_sigma, 0.5);
  EXPECT_LT(rms_sigma, 2.0);
  EXPECT_NEAR(std::log(spread_tau / (sum_sd_tau / n_seeds)), 0.0, std::log(2.0));
}

// A parameter the lags cannot determine gets no sigma (NaN, JSON null), not a
// tiny one. Exact autocovariance of a GM with tau_c = 10^6 s seen over lags up
// to 5 s: without the constant offset the fit's tau_c ends on its upper bound
// (4 x the largest lag).
TEST(NoiseFit, AutocovarianceSigmaUnavailableOnBound) {
  Autocovariance acf;
  acf.rate_hz = 100.0;
  acf.n_samples = 100'000;
  acf.variance = 2e-6;  // GM sigma^2 = 1e-6 plus white 1e-6
  for (int j = 0; j <= 8 * 9; ++j) {
    const size_t l = static_cast<size_t>(std::round(std::pow(2.0, j / 8.0)));
    if (!acf.lag.empty() && acf.lag.back() == l) continue;
    acf.lag.push_back(l);
    acf.lag_s.push_back(static_cast<double>(l) / acf.rate_hz);
    acf.value.push_back(1e-6 * std::exp(-acf.lag_s.back() / 1e6));
  }
  auto f = FitAutocovariance(acf, {.n_gauss_markov = 1, .constant_offset = false}, nullptr);
  ASSERT_TRUE(f.ok()) << f.error().ToString();
  const NoiseTerm& t = f->model.terms[0];
  ASSERT_TRUE(t.at_bound) << "tau " << t.tau_s;
  EXPECT_NEAR(t.tau_s, 4.0 * acf.lag_s.back(), 1e-3 * t.tau_s);
  EXPECT_TRUE(std::isnan(t.tau_sd_s));
  bool noted = false;
  for (const std::string& n : f->notes) noted = noted || n.find("unavailable") != std::string::npos;
  EXPECT_TRUE(noted);
  // JSON: null, not a number.
  const nlohmann::json j = nlohmann::json::parse(NoiseModelToJson(f->model, SensorKind::kGyro, acf.rate_hz).dump());
  EXPECT_TRUE(j[0]["tau_s"]["sigma"].is_null());
}

TEST(NoiseFit, MadScreenRemovesOutliers) {
  test::SimNoise s;
  s.white_N = 1e-3;
  s.gm_sigma = 1e-4;
  s.gm_tau_s = 2.0;
  auto y = test::Simulate(s, 200'000, 5);
  auto clean = y;
  for (size_t k = 1000; k < y.size(); k += 1999) y[k] += (k % 2 ? 1.0 : -1.0) * 0.5;  // 100 spikes of 50 sigma
  auto raw = y;
  const auto rep = ReplaceOutliersMad(&y, 6.0);
  EXPECT_GE(rep.n_replaced, 100u);
  EXPECT_LT(rep.n_replaced, 110u);  // Gaussian tails beyond 6 sigma: ~0
  EXPECT_NEAR(rep.robust_sigma / (s.white_N * 10.0), 1.0, 0.05);
  auto cr = ComputeAllanDeviation(raw.data(), raw.size(), 100.0);
  auto cc = ComputeAllanDeviation(y.data(), y.size(), 100.0);
  auto c0 = ComputeAllanDeviation(clean.data(), clean.size(), 100.0);
  ASSERT_TRUE(cr.ok() && cc.ok() && c0.ok());
  EXPECT_GT(cr->points[0].adev / c0->points[0].adev, 1.2);       // outliers inflate the short-tau ADEV
  EXPECT_NEAR(cc->points[0].adev / c0->points[0].adev, 1.0, 0.01);
}

TEST(NoiseFit, PriorsCarryExactUnitConversions) {
  NoiseModel m;
  m.terms.push_back({TermKind::kWhite, 1e-3, 1e-5});
  m.terms.push_back({TermKind::kGaussMarkov, 5e-6, 1e-7, 300.0, 30.0});
  m.terms.push_back({TermKind::kGaussMarkov, 1e-5, 0, 1.0, 0});
  auto pri = MakePriors(SensorKind::kGyro, "x", m, nullptr);
  auto find = [&](const std::string& n) {
    for (const auto& p : pri)
      if (p.name == n) return p;
    ADD_FAILURE() << "missing " << n;
    return Prior{};
  };
  // The slowest GM term is the drift.
  EXPECT_DOUBLE_EQ(find("gyro.x.drift_tau_s").value, 300.0);
  EXPECT_NEAR(find("gyro.x.drift_sigma_deg_per_h").value, 5e-6 * 180.0 / kPi * 3600.0, 1e-12);
  EXPECT_NEAR(find("gyro.x.arw_deg_per_sqrt_h").value, 1e-3 * 180.0 / kPi * 60.0, 1e-12);
  EXPECT_NEAR(find("gyro.x.arw_psd_rad2_per_s").value, 1e-6, 1e-18);
  EXPECT_EQ(find("gyro.x.gm1_tau_s").value, 1.0);
  auto pa = MakePriors(SensorKind::kAccel, "z", m, nullptr);
  bool has_vrw = false;
  for (const auto& p : pa)
    if (p.name == "accel.z.vrw_ug_per_sqrt_hz") {
      has_vrw = true;
      EXPECT_NEAR(p.value, 1e-3 / (1e-6 * 9.80665), 1e-9);
      EXPECT_EQ(p.source, "allan");
    }
  EXPECT_TRUE(has_vrw);
  // The GM AVAR of the filter model equals its white equivalent at long tau: N^2 = 2 sigma^2 tau.
  NoiseModel g;
  g.terms.push_back({TermKind::kGaussMarkov, 1.0, 0, 0.1});
  const double m_long = 1e5;
  EXPECT_NEAR(g.Avar(m_long, 0.01) * (m_long * 0.01) / (2.0 * 1.0 * 0.1), 1.0, 1e-3);
  // ... and its RRW equivalent at short tau: K^2 = 2 sigma^2 / tau_c.
  NoiseModel h;
  h.terms.push_back({TermKind::kGaussMarkov, 1.0, 0, 1e4});
  EXPECT_NEAR(h.Avar(100, 0.01) / (2.0 / 1e4 * 1.0 / 3.0), 1.0, 1e-3);
}
