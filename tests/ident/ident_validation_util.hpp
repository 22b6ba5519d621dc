#pragma once
// Helpers of the identification validation tests (label "validation"):
// simulated drives whose Gauss-Markov model is the same on the three axes,
// and the Cramer-Rao bound of the innovation likelihood at the true parameters.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "replay/replay_test_util.hpp"
#include "sinsid/ident/problem.hpp"

namespace sinsid::ident::test {

/// The simulated unit's Gauss-Markov model (paper eq. 9; the same on every
/// axis so that the shared "all" parameters have one true value).
struct GmTruth {
  double gyro_tau_s = 720.0, gyro_sigma_deg_per_h = 0.2;
  double accel_tau_s = 960.0, accel_sigma_ug = 100.0;
};

/// The four shared GM parameter names in the order of GmTruth.
inline std::vector<std::string> GmNames() {
  return {"gyro.all.drift_tau_s", "gyro.all.drift_sigma_deg_per_h", "accel.all.bias_tau_s", "accel.all.bias_sigma_ug"};
}
inline std::vector<double> GmValues(const GmTruth& t) {
  return {t.gyro_tau_s, t.gyro_sigma_deg_per_h, t.accel_tau_s, t.accel_sigma_ug};
}

/// Replay config with the given GM model and the simulated white noise; the
/// navigation rate is the IMU rate (no decimation).
inline replay::ReplayConfig ConfigWithGm(const GmTruth& t, double imu_rate_hz = 100.0) {
  replay::ReplayConfig c = sinsid::test::ConfigFor();
  c.primary.decimation.nav_rate_hz = imu_rate_hz;
  c.filter.gyro_bias =
      filter::GaussMarkov3::FromTau(Vec3::Constant(t.gyro_sigma_deg_per_h * kDegPerHToRadPerS), Vec3::Constant(t.gyro_tau_s));
  c.filter.accel_bias =
      filter::GaussMarkov3::FromTau(Vec3::Constant(t.accel_sigma_ug * kUgToMps2), Vec3::Constant(t.accel_tau_s));
  return c;
}

/// Expected Fisher information of the innovation likelihood at u (the true
/// parameters for a Cramer-Rao bound), with the gate decisions of the
/// evaluation at u frozen as the workflow's posterior does; its inverse is
/// the bound. `p` is unfrozen on return.
inline Posterior FisherPosteriorAt(Problem* p, const Eigen::VectorXd& u, double step) {
  const Evaluation at = p->Evaluate(u, true);
  EXPECT_TRUE(at.ok) << at.error;
  p->FreezeGate(at);
  Eigen::MatrixXd J;
  std::vector<Evaluation> plus, minus;
  Eigen::VectorXd h;
  const Status s = p->Jacobian(u, step, &J, &plus, &minus, &h);
  EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().ToString());
  const Eigen::MatrixXd info = LikelihoodFisherInformation(*p, at, plus, minus, h);
  p->Unfreeze();
  return MakePosterior(*p, u, info);
}

/// Idealized bound of the issue: a GM process observed perfectly over T
/// gives sigma_tau / tau >= sqrt(2 tau / T) per axis; n_axes independent axes
/// sharing one tau divide it by sqrt(n_axes).
inline double IdealTauBound(double tau_s, double T_s, int n_axes) {
  return std::sqrt(2.0 * tau_s / T_s / static_cast<double>(n_axes));
}

}  // namespace sinsid::ident::test
