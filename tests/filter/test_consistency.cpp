// Monte-Carlo consistency of the 15-state closed-loop filter on short
// simulated drives (issue section 9): NEES inside its 95% band, normalized
// innovations white, drift/bias estimates within 3 sigma of the truth.
// Truth and mechanization share the RK4 integrator of filter/nav_model.hpp
// (body rates held over each 100 Hz step), so the only differences are the
// simulated sensor errors, the initial errors and the GNSS noise.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include <Eigen/Cholesky>

#include "filter/nav_model.hpp"
#include "sinsid/filter/eskf.hpp"

namespace sinsid::filter {
namespace {

const earth::Ellipsoid kEll = earth::Ellipsoid::Wgs84();
using L = StateLayout<15>;

struct RunOutput {
  std::vector<double> nees;                 // at each GNSS epoch, after the update
  std::vector<Eigen::Vector3d> white_pos;   // L^-1 nu of Eq. (7)
  std::vector<double> nis_pos;
  Eskf15::VecN final_err;
  Eskf15::VecN final_sigma;
  FilterStats stats;
};

EskfConfig Config() {
  EskfConfig c;
  c.gyro_arw_rad_per_sqrt_s = Vec3::Constant(0.1 * kDegToRad / 60.0);
  c.accel_vrw_mps_per_sqrt_s = Vec3::Constant(100e-6 * kStandardGravity_mps2);
  c.gyro_bias = GaussMarkov3::FromTau(Vec3::Constant(5.0 * kDegPerHToRadPerS), Vec3::Constant(300.0));
  c.accel_bias = GaussMarkov3::FromTau(Vec3::Constant(2e-3 * kStandardGravity_mps2), Vec3::Constant(600.0));
  c.initial_pos_sigma_enu_m = Vec3::Constant(2.0);
  c.initial_vel_sigma_enu_mps = Vec3::Constant(0.05);
  c.initial_att_sigma_rad = Vec3(0.05 * kDegToRad, 0.05 * kDegToRad, 0.5 * kDegToRad);
  c.lever_arm_b_m = Vec3(0.8, -0.3, -1.2);
  c.gnss.use_epoch_sigmas = true;
  c.gnss.action = RobustAction::kNone;  // no outliers simulated: the gate must not bias the statistics
  c.covariance_dt_s = 0.1;
  return c;
}

RunOutput SimulateAndFilter(uint64_t seed, double duration_s) {
  const EskfConfig cfg = Config();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto randn3 = [&] { return Vec3(n01(rng), n01(rng), n01(rng)); };
  const double dt = 0.01;
  const Vec3 sig_p(0.5, 0.5, 1.0), sig_v(0.03, 0.03, 0.05);

  // Truth: rest, then accelerate and S-turns (vehicle-like, level).
  test::NavX truth;
  truth.lat = 55.7 * kDegToRad;
  truth.lon = 37.6 * kDegToRad;
  truth.h = 150.0;
  const double heading0 = std::uniform_real_distribution<double>(0.0, 2 * kPi)(rng);
  truth.R = R_n_b_FromEuler({.heading_rad = heading0, .pitch_rad = 0.01, .roll_rad = -0.005});
  Vec3 b_g = cfg.gyro_bias.sigma.cwiseProduct(randn3());
  Vec3 b_a = cfg.accel_bias.sigma.cwiseProduct(randn3());
  const GaussMarkovDiscrete gg = DiscretizeGaussMarkov(cfg.gyro_bias.sigma.x(), cfg.gyro_bias.alpha_per_s.x(), dt);
  const GaussMarkovDiscrete ga = DiscretizeGaussMarkov(cfg.accel_bias.sigma.x(), cfg.accel_bias.alpha_per_s.x(), dt);

  // Estimate: truth (+) a draw from P0.
  Eigen::Matrix<double, 9, 1> e0;
  e0 << cfg.initial_pos_sigma_enu_m.cwiseProduct(randn3()), cfg.initial_vel_sigma_enu_mps.cwiseProduct(randn3()),
      cfg.initial_att_sigma_rad.cwiseProduct(randn3());
  test::NavX est = test::ApplyNavError(kEll, truth, -e0);  // est = truth - e0 to first order
  Eskf15 kf(kEll);
  EXPECT_TRUE(kf.Reset(cfg, test::ToNavState(est, 0)).ok());

  RunOutput out;
  const int steps = static_cast<int>(duration_s / dt);
  for (int k = 1; k <= steps; ++k) {
    const double t = (k - 1) * dt;
    // Motion commands in the body frame (FRD): forward accel, yaw rate.
    const double speed = truth.v.norm();
    double a_fwd = 0.0, yaw_rate = 0.0;
    if (t > 15.0 && t < 35.0) a_fwd = 0.6;
    if (t >= 40.0) yaw_rate = 0.12 * std::sin(2 * kPi * (t - 40.0) / 30.0);
    if (t >= 40.0) a_fwd = 0.3 * std::sin(2 * kPi * (t - 40.0) / 23.0);
    const Vec3 w_ie = earth::EarthRate_n(kEll, truth.lat);
    const Vec3 w_en = earth::TransportRate_n(kEll, truth.lat, truth.h, truth.v);
    const Vec3 w_ib_b = Vec3(0, 0, yaw_rate) + truth.R.transpose() * (w_ie + w_en);
    const Vec3 a_n = truth.R * Vec3(a_fwd, speed * yaw_rate, 0.0);
    const Vec3 f_b = truth.R.transpose() *
                     (a_n + (2.0 * w_ie + w_en).cross(truth.v) - earth::Gravity_n(kEll, truth.lat, truth.h));
    // Sensor output: truth + Gauss-Markov bias + white noise (rate samples).
    const Vec3 w_meas = w_ib_b + b_g + cfg.gyro_arw_rad_per_sqrt_s.cwiseProduct(randn3()) / std::sqrt(dt);
    const Vec3 f_meas = f_b + b_a + cfg.accel_vrw_mps_per_sqrt_s.cwiseProduct(randn3()) / std::sqrt(dt);
    truth = test::Orthonormalized(test::Rk4(kEll, truth, w_ib_b, f_b, dt));
    b_g = gg.phi * b_g + std::sqrt(gg.q) * randn3();
    b_a = ga.phi * b_a + std::sqrt(ga.q) * randn3();

    const TimeNs t_ns = static_cast<TimeNs>(k) * 10'000'000;
    ins::ImuIncrement inc{.t_ns = t_ns, .dt_s = dt, .dtheta_b_rad = w_meas * dt, .dv_b_mps = f_meas * dt};
    kf.corrector().Apply(&inc);
    est = test::Orthonormalized(test::Rk4(kEll, est, inc.dtheta_b_rad / dt, inc.dv_b_mps / dt, dt));
    ins::NavState nav = test::ToNavState(est, t_ns);
    kf.Predict(inc, nav);

    if (k % 100 == 0) {  // 1 Hz GNSS at the antenna
      const Vec3 l_b = cfg.lever_arm_b_m;
      const Vec3 r_ant_e = earth::GeodeticToEcef(kEll, {truth.lat, truth.lon, truth.h}) +
                           earth::R_e_n(truth.lat, truth.lon) * truth.R * l_b;
      const io::GeodeticPosition p = earth::EcefToGeodetic(kEll, r_ant_e);
      const earth::Radii r = earth::RadiiOfCurvature(kEll, p.lat_rad);
      const Vec3 np = sig_p.cwiseProduct(randn3());
      io::GnssEpoch g;
      g.t_ns = t_ns;
      g.lat_rad = p.lat_rad + np.y() / (r.R_meridian_m + p.h_m);
      g.lon_rad = p.lon_rad + np.x() / ((r.R_prime_vertical_m + p.h_m) * std::cos(p.lat_rad));
      g.h_m = p.h_m + np.z();
      g.v_enu_mps = truth.v + truth.R * w_ib_b.cross(l_b) - earth::EarthRate_n(kEll, truth.lat).cross(truth.R * l_b) +
                    sig_v.cwiseProduct(randn3());
      g.sigma_pos_enu_m = sig_p;
      g.sigma_vel_enu_mps = sig_v;
      g.has_velocity = true;
      const GnssUpdateReport rep = kf.UpdateGnss(g, &nav);
      est = test::FromNavState(nav);
      const Eigen::LLT<Mat3> llt(rep.position.S);
      out.white_pos.push_back(llt.matrixL().solve(rep.position.innovation));
      out.nis_pos.push_back(rep.position.d2);
      Eskf15::VecN err;
      err.head<9>() = test::NavError(kEll, truth, est);
      err.segment<3>(L::kGyroBias) = b_g - kf.sensor_errors().gyro_bias_radps;
      err.segment<3>(L::kAccelBias) = b_a - kf.sensor_errors().accel_bias_mps2;
      out.nees.push_back(err.dot(kf.P().ldlt().solve(err)));
      out.final_err = err;
      out.final_sigma = kf.P().diagonal().cwiseSqrt();
    }
  }
  out.stats = kf.stats();
  return out;
}

TEST(FilterConsistency, MonteCarloNeesInnovationWhitenessAndBiasConvergence) {
  constexpr int kRuns = 20;
  const double duration_s = 180.0;
  std::vector<RunOutput> runs;
  for (int s = 0; s < kRuns; ++s) runs.push_back(SimulateAndFilter(1000 + s, duration_s));
  const size_t K = runs[0].nees.size();
  ASSERT_EQ(K, 180u);

  // (1) NEES: the run-average at each epoch ~ chi2(15 M)/M; 95% two-sided band
  // for 300 dof: [253.9, 349.9] / 20 (Wilson-Hilferty). Time-correlated, so
  // require >= 85% of the epochs after the first 5 s inside, and the grand
  // mean inside the band.
  const double dof = 15.0 * kRuns;
  auto chi2_quantile = [](double k, double z) {  // Wilson-Hilferty
    const double a = 2.0 / (9.0 * k);
    return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
  };
  const double lo = chi2_quantile(dof, -1.96) / kRuns, hi = chi2_quantile(dof, 1.96) / kRuns;
  int inside = 0, counted = 0;
  double grand = 0.0;
  for (size_t k = 5; k < K; ++k) {
    double m = 0.0;
    for (const auto& r : runs) m += r.nees[k];
    m /= kRuns;
    grand += m;
    ++counted;
    if (m >= lo && m <= hi) ++inside;
  }
  grand /= counted;
  EXPECT_GE(inside, static_cast<int>(0.85 * counted)) << "band [" << lo << ", " << hi << "], grand mean " << grand;
  EXPECT_GT(grand, lo);
  EXPECT_LT(grand, hi);

  // (2) Innovations: NIS mean ~ 3 and normalized innovations white (lags 1..5).
  double nis = 0.0;
  size_t n_nis = 0;
  for (const auto& r : runs)
    for (double v : r.nis_pos) { nis += v; ++n_nis; }
  nis /= n_nis;
  EXPECT_NEAR(nis, 3.0, 3.0 * std::sqrt(6.0 / n_nis) + 0.15);
  for (int lag = 1; lag <= 5; ++lag) {
    for (int c = 0; c < 3; ++c) {
      double num = 0.0, den = 0.0;
      size_t cnt = 0;
      for (const auto& r : runs) {
        for (size_t k = 0; k < r.white_pos.size(); ++k) den += r.white_pos[k](c) * r.white_pos[k](c);
        for (size_t k = 0; k + lag < r.white_pos.size(); ++k) {
          num += r.white_pos[k](c) * r.white_pos[k + lag](c);
          ++cnt;
        }
      }
      EXPECT_LT(std::abs(num / den), 3.0 / std::sqrt(static_cast<double>(cnt))) << "lag " << lag << " axis " << c;
    }
  }

  // (3) Drifts and biases: final errors within 3 sigma (120 checks: expect
  // ~0.3 exceedances), and the observable ones have converged (sigma shrunk).
  int outside = 0;
  double sig_acc_up = 0.0, sig_gyro_up = 0.0;
  for (const auto& r : runs) {
    for (int i = L::kGyroBias; i < 15; ++i)
      if (std::abs(r.final_err(i)) > 3.0 * r.final_sigma(i)) ++outside;
    sig_acc_up += r.final_sigma(L::kAccelBias + 2) / kRuns;
    sig_gyro_up += r.final_sigma(L::kGyroBias + 2) / kRuns;
    EXPECT_EQ(r.stats.divergence_resets, 0);
  }
  EXPECT_LE(outside, 3);
  const EskfConfig cfg = Config();
  // Without information the stationary Gauss-Markov sigma would stay at the prior.
  EXPECT_LT(sig_acc_up, 0.25 * cfg.accel_bias.sigma.z());  // vertical accelerometer: directly observed
  EXPECT_LT(sig_gyro_up, 0.85 * cfg.gyro_bias.sigma.z());  // yaw gyro: observed through the turns
}

}  // namespace
}  // namespace sinsid::filter
