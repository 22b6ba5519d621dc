// Efficiency of identification against the Cramer-Rao bound (issue #4,
// section 5): on one simulated 2-hour drive, the posterior sigma that
// identification reports for the four shared Gauss-Markov parameters (tau and
// sigma of the gyro drift and of the accelerometer bias) is within 1.5x the
// Cramer-Rao bound of the same drive, i.e. the inverse expected Fisher
// information of the innovation likelihood at the TRUE parameters
// (docs/identification.md section 4 and 7). Label "validation".
//
// Both are compared as relative sigmas (sigma / value: the standard deviation
// of ln tau, ln sigma, which is what the log transform makes the solver see),
// so that an estimate away from the truth does not scale its sigma by
// estimate/truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "ident/ident_validation_util.hpp"
#include "sinsid/solvers/workflow.hpp"

namespace sinsid::ident {
namespace {

// 150 s alignment + 64 x 110 s = 7040 s (1 h 57 min) of driving, IMU 50 Hz.
// (On a 30-minute drive the gyro tau is not identifiable, CRB ~100 %: the
// estimate wanders along the sigma^2/tau ridge of the likelihood and the
// Fisher information at the estimate differs from that at the truth by 2x;
// docs/identification.md section 7.)
constexpr int kRepeats = 64;
constexpr double kRateHz = 50.0;
constexpr double kNavigationS = 110.0 * kRepeats;

TEST(IdentifyEfficiency, PosteriorSigmaOfGaussMarkovParametersIsWithinOneAndAHalfCramerRao) {
  const sim::SimulationResult sim = sinsid::test::Simulate(sinsid::test::ShortScenarioJson(7, kRepeats, kRateHz));
  const test::GmTruth truth;
  const std::vector<double> tv = test::GmValues(truth);

  // Cramer-Rao bound: Fisher information at the true model.
  auto tp = BindParameters(test::GmNames(), test::ConfigWithGm(truth, kRateHz));
  ASSERT_TRUE(tp.ok());
  auto crb_problem = Problem::Create({{"sim", &sim.drive, test::ConfigWithGm(truth, kRateHz), nullptr}}, *tp, ObjectiveOptions{});
  ASSERT_TRUE(crb_problem.ok()) << crb_problem.error().ToString();
  const Eigen::VectorXd u_true = crb_problem->StartPoint();
  const Posterior crb = test::FisherPosteriorAt(&*crb_problem, u_true, 1e-2);
  ASSERT_EQ(crb.rank, 4);
  // The bound must not depend on the difference step (smooth model, gate frozen).
  const Posterior crb_fine = test::FisherPosteriorAt(&*crb_problem, u_true, 3e-3);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(crb_fine.sigma[i] / crb.sigma[i], 1.0, 0.05) << i;

  // Identification from the paper's mis-tuned model (tau_gyro 3000 s,
  // tau_accel 120 s), sigmas 1.5x off: the default workflow (NLopt BOBYQA on
  // the stochastic parameters with the likelihood, then the posterior).
  test::GmTruth start{.gyro_tau_s = 3000.0, .gyro_sigma_deg_per_h = 0.3, .accel_tau_s = 120.0, .accel_sigma_ug = 150.0};
  auto sp = BindParameters(test::GmNames(), test::ConfigWithGm(start, kRateHz));
  ASSERT_TRUE(sp.ok());
  solvers::IdentifyOptions o;
  o.nlopt.max_evaluations = 80;
  auto r = solvers::Identify({{"sim", &sim.drive, test::ConfigWithGm(start, kRateHz), nullptr}}, {}, *sp, o);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->parameters.size(), 4u);

  std::printf("%-32s %9s %9s %12s %10s %10s %7s %10s %10s\n", "parameter", "truth", "estimate", "post. sigma", "post. rel",
              "CRB rel", "ratio", "ideal/axis", "ideal/3ax");
  for (int i = 0; i < 4; ++i) {
    const auto& q = r->parameters[i];
    ASSERT_TRUE(std::isfinite(q.sigma)) << q.name;
    const double post_rel = q.sigma / q.estimate;
    const double crb_rel = crb.sigma[i] / tv[i];
    const double ratio = post_rel / crb_rel;
    const bool is_tau = i == 0 || i == 2;
    std::printf("%-32s %9.4g %9.4g %12.4g %9.1f%% %9.1f%% %7.3f", q.name.c_str(), tv[i], q.estimate, q.sigma,
                100 * post_rel, 100 * crb_rel, ratio);
    if (is_tau) {
      std::printf(" %9.1f%% %9.1f%%", 100 * test::IdealTauBound(tv[i], kNavigationS, 1),
                  100 * test::IdealTauBound(tv[i], kNavigationS, 3));
    }
    std::printf("\n");
    EXPECT_LT(ratio, 1.5) << q.name << ": posterior sigma more than 1.5x the Cramer-Rao bound";
    EXPECT_GT(ratio, 1.0 / 1.5) << q.name << ": posterior sigma more than 1.5x below the Cramer-Rao bound (over-confident)";
    // The estimate is consistent with the bound (3 sigma in ln value).
    EXPECT_LT(std::abs(std::log(q.estimate / tv[i])), 3.0 * crb_rel) << q.name;
    // A perfectly observed process is never beaten: CRB >= the idealized
    // sqrt(2 tau / T) over the three axes (the bound of the issue).
    if (is_tau) {
      EXPECT_GT(crb_rel, 0.9 * test::IdealTauBound(tv[i], kNavigationS, 3)) << q.name;
    }
  }
}

}  // namespace
}  // namespace sinsid::ident
