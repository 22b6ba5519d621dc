// Monte-Carlo honesty of the posterior (issue #4, section 5): over 20 seeded
// simulated drives, the normalized errors (estimate - truth) / sigma of every
// updated parameter have an RMS in [0.7, 1.4] and fewer than 5 % exceed 3.
// Parameters: the GNSS noise scale (stochastic, truth 1: the drive's sigmas
// are the simulated ones) and a gyro z scale factor (deterministic, truth
// 800 ppm, unknown to the factory calibration). Efficiency: the RMS error of
// the estimates over the seeds is compared with the Cramer-Rao bound of each
// drive (inverse Fisher information of the innovation likelihood at the true
// parameters). Label "validation".
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "ident/ident_validation_util.hpp"
#include "replay/replay_test_util.hpp"
#include "sinsid/solvers/workflow.hpp"

namespace sinsid::ident {
namespace {

TEST(IdentifyValidation, PosteriorSigmaIsHonestOverTwentySeeds) {
  constexpr int kSeeds = 20;
  const double truth[2] = {1.0, 800.0};
  std::vector<double> z[2];
  double err2[2] = {0, 0}, crb2[2] = {0, 0};
  int held = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    nlohmann::json j = sinsid::test::ShortScenarioJson(100 + seed, 3, 100.0);
    j["imu"]["gyro"]["calibration"] = {{"scale_factor_ppm", {0.0, 0.0, truth[1]}}};
    const sim::SimulationResult sim = sinsid::test::Simulate(j);
    replay::ReplayConfig c = sinsid::test::ConfigFor();
    c.filter.gnss.sigma_scale = 1.6;  // start away from the truth
    auto p = BindParameters({"gnss.all.sigma_scale", "gyro.z.scale_factor_ppm"}, c);
    ASSERT_TRUE(p.ok());
    DriveCase dc{"seed" + std::to_string(seed), &sim.drive, c, nullptr};
    solvers::IdentifyOptions o;
    o.min_information_gain = 0.0;  // judge every estimate here, held or not
    o.max_rounds = 1;
    o.nlopt.max_evaluations = 30;
    o.nlopt.xtol_rel = 1e-4;
    o.ceres.max_iterations = 6;
    auto r = solvers::Identify({dc}, {}, *p, o);
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    // Cramer-Rao bound of this drive: the Fisher information at the truth.
    replay::ReplayConfig ct = sinsid::test::ConfigFor();
    ct.calibration.gyro.scale_factor[2] = truth[1] * 1e-6;
    auto pt = BindParameters({"gnss.all.sigma_scale", "gyro.z.scale_factor_ppm"}, ct);
    ASSERT_TRUE(pt.ok());
    auto crb_problem = Problem::Create({{dc.name, &sim.drive, ct, nullptr}}, *pt, o.objective_options);
    ASSERT_TRUE(crb_problem.ok());
    const Posterior crb = ident::test::FisherPosteriorAt(&*crb_problem, crb_problem->StartPoint(), o.posterior_step);
    for (int i = 0; i < 2; ++i) {
      err2[i] += std::pow(r->parameters[i].estimate - truth[i], 2);
      crb2[i] += crb.sigma[i] * crb.sigma[i];
    }
    for (int i = 0; i < 2; ++i) {
      const auto& q = r->parameters[i];
      if (!q.updated) {
        ++held;
        continue;
      }
      z[i].push_back((q.estimate - truth[i]) / q.sigma);
      std::printf("seed %2d %-24s estimate %10.4f sigma %8.4f z %+6.2f\n", seed, q.name.c_str(), q.estimate, q.sigma,
                  z[i].back());
    }
  }
  EXPECT_EQ(held, 0);
  for (int i = 0; i < 2; ++i) {
    ASSERT_GE(z[i].size(), 18u);
    double s2 = 0;
    int big = 0;
    for (double v : z[i]) {
      s2 += v * v;
      big += std::abs(v) > 3.0 ? 1 : 0;
    }
    const double rms = std::sqrt(s2 / static_cast<double>(z[i].size()));
    std::printf("parameter %d: normalized-error RMS %.3f, |z| > 3: %d of %zu\n", i, rms, big, z[i].size());
    EXPECT_GT(rms, 0.7);
    EXPECT_LT(rms, 1.4);
    EXPECT_LT(static_cast<double>(big), 0.05 * static_cast<double>(z[i].size()));  // fewer than 5 %
    // Efficiency: the Monte-Carlo RMS error against the RMS Cramer-Rao bound
    // (an efficient estimator has ratio 1; 20 seeds: +-16 % sampling error).
    const double eff = std::sqrt(err2[i] / crb2[i]);
    std::printf("parameter %d: RMS error %.4g, RMS Cramer-Rao bound %.4g, ratio %.3f\n", i, std::sqrt(err2[i] / kSeeds),
                std::sqrt(crb2[i] / kSeeds), eff);
    EXPECT_GT(eff, 0.7);
    EXPECT_LT(eff, 1.4);
  }
}

}  // namespace
}  // namespace sinsid::ident
