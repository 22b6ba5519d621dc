// EskfT behaviour: conventions, guards, robust gate, Joseph form, config.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Eigenvalues>

#include "filter/eskf_impl.hpp"
#include "filter/nav_model.hpp"
#include "sinsid/filter/eskf.hpp"
#include "sinsid/filter/rts.hpp"

namespace sinsid::filter {
namespace {

const earth::Ellipsoid kEll = earth::Ellipsoid::Wgs84();

ins::NavState StaticNav(double heading_rad) {
  ins::NavState s;
  s.lat_rad = 55.75 * kDegToRad;
  s.lon_rad = 37.6 * kDegToRad;
  s.h_m = 200.0;
  s.q_n_b = Quat(R_n_b_FromEuler({.heading_rad = heading_rad, .pitch_rad = 0.02, .roll_rad = -0.01}));
  return s;
}

io::GnssEpoch GnssAt(const ins::NavState& s) {
  io::GnssEpoch g;
  g.t_ns = s.t_ns;
  g.lat_rad = s.lat_rad;
  g.lon_rad = s.lon_rad;
  g.h_m = s.h_m;
  g.v_enu_mps = s.v_n_mps;
  g.has_velocity = true;
  return g;
}

// detail::Mul (the covariance step's block products, issue 16) against
// Eigen's product on every shape Propagate uses: the same matrix up to the
// order of the sums (a few units in the last place of the largest term).
template <int M, int K, int C>
void CheckMul(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix<double, M, K> A;
  Eigen::Matrix<double, C, K> Bt;
  for (int i = 0; i < A.size(); ++i) A.data()[i] = n(rng) * std::pow(10.0, (i % 7) - 3);
  for (int i = 0; i < Bt.size(); ++i) Bt.data()[i] = n(rng);
  const Eigen::Matrix<double, M, C> ref = A * Bt.transpose();
  const Eigen::Matrix<double, M, C> got = detail::Mul<M, K, C>(A, Bt.transpose());
  const Eigen::Matrix<double, M, C> got2 = detail::Mul<M, K, C>(A, Eigen::Matrix<double, K, C>(Bt.transpose()));
  EXPECT_EQ(got, got2);
  // |sum_k a_ik b_kj| error bound: K eps sum_k |a_ik b_kj|.
  const Eigen::Matrix<double, M, C> mag = A.cwiseAbs() * Bt.transpose().cwiseAbs();
  const double eps = std::numeric_limits<double>::epsilon();
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < C; ++j) EXPECT_LE(std::abs(got(i, j) - ref(i, j)), 2.0 * K * eps * mag(i, j)) << M << K << C;
}

TEST(Eskf, CovarianceBlockProductsMatchEigen) {
  std::mt19937 rng(16);
  CheckMul<9, 9, 9>(rng);
  for (int rep = 0; rep < 3; ++rep) {
    CheckMul<9, 9, 6>(rng), CheckMul<9, 6, 9>(rng), CheckMul<9, 6, 6>(rng);
    CheckMul<9, 9, 12>(rng), CheckMul<9, 12, 9>(rng), CheckMul<9, 12, 12>(rng);
    CheckMul<9, 9, 24>(rng), CheckMul<9, 24, 9>(rng), CheckMul<9, 24, 24>(rng);
    CheckMul<9, 27, 27>(rng), CheckMul<9, 9, 27>(rng), CheckMul<9, 27, 9>(rng);
  }
}

TEST(Eskf, ResetRejectsInvalidConfigNamingTheField) {
  Eskf15 kf(kEll);
  EskfConfig c;
  c.gyro_bias.sigma.x() = -1.0;
  const Status s = kf.Reset(c, StaticNav(0.0));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("gyro_bias"), std::string::npos);
  c = EskfConfig{};
  c.covariance_dt_s = 0.0;
  EXPECT_FALSE(kf.Reset(c, StaticNav(0.0)).ok());
  EXPECT_TRUE(kf.Reset(EskfConfig{}, StaticNav(0.0)).ok());
}

TEST(Eskf, AttitudeCorrectionFollowsDocumentedSign) {
  // R_n_b_true = Exp(phi) R_n_b_est: applying phi to the estimate yields the truth.
  ins::NavState est = StaticNav(0.7);
  const Vec3 phi(1e-3, -2e-3, 5e-3);
  const Mat3 R_true = QuatFromRotationVector(phi).toRotationMatrix() * est.q_n_b.toRotationMatrix();
  Eskf15::VecN dx = Eskf15::VecN::Zero();
  dx.segment<3>(StateLayout<15>::kAtt) = phi;
  dx.segment<3>(StateLayout<15>::kPos) = Vec3(10.0, -20.0, 3.0);
  const double lat0 = est.lat_rad, lon0 = est.lon_rad;
  Eskf15::ApplyNavCorrection(kEll, dx, &est);
  EXPECT_LT((est.q_n_b.toRotationMatrix() - R_true).norm(), 1e-12);
  const earth::Radii r = earth::RadiiOfCurvature(kEll, lat0);
  EXPECT_NEAR((est.lat_rad - lat0) * (r.R_meridian_m + 200.0), -20.0, 1e-9);
  EXPECT_NEAR((est.lon_rad - lon0) * (r.R_prime_vertical_m + 200.0) * std::cos(lat0), 10.0, 1e-9);
  EXPECT_NEAR(est.h_m, 203.0, 1e-12);
}

// Static drive with perfect IMU data and a tilted/rotated initial estimate:
// zero-velocity/known-position GNSS updates must remove the tilt (pins the
// sign convention of F, H and the feedback end to end).
TEST(Eskf, ClosedLoopRemovesInitialAttitudeErrorAtRest) {
  const ins::NavState truth = StaticNav(0.4);
  const Mat3 R_true = truth.q_n_b.toRotationMatrix();
  const Vec3 w_b = R_true.transpose() * earth::EarthRate_n(kEll, truth.lat_rad);
  const Vec3 f_b = -R_true.transpose() * earth::Gravity_n(kEll, truth.lat_rad, truth.h_m);
  const Vec3 phi0(3e-3, -2e-3, 0.0);  // 10 and 7 arcmin tilt
  test::NavX est = test::FromNavState(truth);
  est.R = QuatFromRotationVector(-phi0).toRotationMatrix() * R_true;  // R_est = Exp(-phi) R_true
  EskfConfig c;
  c.initial_att_sigma_rad = Vec3(5e-3, 5e-3, 1e-2);
  c.gnss.pos_sigma_enu_m = Vec3::Constant(0.1);
  c.gnss.vel_sigma_enu_mps = Vec3::Constant(0.01);
  Eskf15 kf(kEll);
  ASSERT_TRUE(kf.Reset(c, test::ToNavState(est, 0)).ok());
  const double dt = 0.01;
  TimeNs t = 0;
  for (int k = 1; k <= 6000; ++k) {
    ins::ImuIncrement inc{.t_ns = t + 10'000'000, .dt_s = dt, .dtheta_b_rad = w_b * dt, .dv_b_mps = f_b * dt};
    kf.corrector().Apply(&inc);
    est = test::Rk4(kEll, est, inc.dtheta_b_rad / dt, inc.dv_b_mps / dt, dt);
    t = inc.t_ns;
    ins::NavState nav = test::ToNavState(est, t);
    kf.Predict(inc, nav);
    if (k % 100 == 0) {
      io::GnssEpoch g = GnssAt(truth);
      g.t_ns = t;
      kf.UpdateGnss(g, &nav);
      est = test::FromNavState(nav);
    }
  }
  const Vec3 phi_left = RotationVectorFromQuat(Quat(R_true * est.R.transpose()));
  EXPECT_LT(phi_left.head<2>().norm(), 0.05 * phi0.norm()) << phi_left.transpose();
  EXPECT_EQ(kf.stats().divergence_resets, 0);
  EXPECT_GT(kf.stats().updates_accepted, 100);
}

TEST(Eskf, JosephFormKeepsCovariancePositiveDefiniteUnderIllConditioning) {
  Eskf15 kf(kEll);
  ins::NavState nav = StaticNav(0.0);
  ASSERT_TRUE(kf.Reset(EskfConfig{}, nav).ok());
  // Condition number 1e12 with strong correlations, then near-perfect observations
  // (R 1e-10 against variances up to 1e6).
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  Eskf15::MatN A;
  for (int i = 0; i < 15; ++i)
    for (int j = 0; j < 15; ++j) A(i, j) = g(rng);
  Eskf15::VecN d;
  for (int i = 0; i < 15; ++i) d(i) = std::pow(10.0, 3.0 - 6.0 * i / 14.0);
  const Eskf15::MatN Q = Eigen::HouseholderQR<Eskf15::MatN>(A).householderQ();
  kf.SetCovariance(Q * d.array().square().matrix().asDiagonal() * Q.transpose());
  Eskf15::Mat3N H = Eskf15::Mat3N::Zero();
  for (int k = 0; k < 200; ++k) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 15; ++j) H(i, j) = g(rng);
    const UpdateReport r =
        kf.UpdateGeneric(Vec3(g(rng), g(rng), g(rng)) * 1e-6, H, Mat3::Identity() * 1e-10, RobustAction::kNone, 1.0, &nav);
    ASSERT_NE(r.outcome, UpdateOutcome::kSkipped) << k;
    nav = StaticNav(0.0);
  }
  const Eigen::SelfAdjointEigenSolver<Eskf15::MatN> es(kf.P());
  EXPECT_GT(es.eigenvalues().minCoeff(), -1e-12 * es.eigenvalues().maxCoeff());
  EXPECT_TRUE(kf.P().isApprox(kf.P().transpose(), 0.0));
  EXPECT_EQ(kf.stats().divergence_resets, 0);
}

TEST(Eskf, NonFiniteCovarianceIsResetAndReported) {
  Eskf21 kf(kEll);
  ins::NavState nav = StaticNav(0.0);
  EskfConfig c;
  ASSERT_TRUE(kf.Reset(c, nav).ok());
  Eskf21::MatN P = kf.P();
  P(4, 4) = std::numeric_limits<double>::quiet_NaN();
  kf.SetCovariance(P);
  EXPECT_EQ(kf.stats().divergence_resets, 1);
  EXPECT_TRUE(kf.P().allFinite());
  EXPECT_TRUE(kf.P().isApprox(Eskf21::InitialCovariance(c)));
  P = kf.P();
  P(0, 0) = -1.0;
  kf.SetCovariance(P);
  EXPECT_EQ(kf.stats().divergence_resets, 2);
}

TEST(Eskf, ChiSquareGateRejectsOrInflatesOutliersAndCountsThem) {
  for (RobustAction action : {RobustAction::kReject, RobustAction::kInflate, RobustAction::kNone}) {
    EskfConfig c;
    c.gnss.action = action;
    c.gnss.use_epoch_sigmas = false;
    Eskf15 kf(kEll);
    ins::NavState nav = StaticNav(0.0);
    ASSERT_TRUE(kf.Reset(c, nav).ok());
    io::GnssEpoch g = GnssAt(nav);
    g.has_velocity = false;
    g.lat_rad += 200.0 / 6.36e6;  // 200 m north: d2 ~ 200^2 / (5^2 + 1) >> 16.27
    const ins::NavState before = nav;
    const UpdateReport r = kf.UpdateGnssPosition(g, &nav);
    EXPECT_GT(r.d2, c.gnss.chi2_threshold);
    EXPECT_NEAR(r.innovation.y(), 200.0, 1.0);
    if (action == RobustAction::kReject) {
      EXPECT_EQ(r.outcome, UpdateOutcome::kRejected);
      EXPECT_EQ(kf.stats().position_rejected, 1);
      EXPECT_EQ(nav.lat_rad, before.lat_rad);
      EXPECT_EQ(r.objective(), 0.0);
    } else if (action == RobustAction::kInflate) {
      EXPECT_EQ(r.outcome, UpdateOutcome::kInflated);
      EXPECT_EQ(kf.stats().updates_inflated, 1);
      EXPECT_NEAR(r.d2 / r.inflation, c.gnss.chi2_threshold, 1e-9);
      EXPECT_GT(nav.lat_rad, before.lat_rad);
    } else {
      EXPECT_EQ(r.outcome, UpdateOutcome::kAccepted);
      EXPECT_NEAR(r.objective(), r.d2 + r.log_det_S, 1e-12);
    }
  }
}

TEST(Eskf, CovarianceRateIndependentOfImuRate) {
  // Same static drive, P after 20 s with covariance at 10 Hz vs every sample (100 Hz).
  auto run = [](double cov_dt) {
    const ins::NavState nav0 = StaticNav(1.0);
    const Mat3 R = nav0.q_n_b.toRotationMatrix();
    const Vec3 w_b = R.transpose() * earth::EarthRate_n(kEll, nav0.lat_rad);
    const Vec3 f_b = -R.transpose() * earth::Gravity_n(kEll, nav0.lat_rad, nav0.h_m);
    EskfConfig c;
    c.covariance_dt_s = cov_dt;
    Eskf15 kf(kEll);
    EXPECT_TRUE(kf.Reset(c, nav0).ok());
    ins::NavState nav = nav0;
    for (int k = 1; k <= 2000; ++k) {
      nav.t_ns = k * 10'000'000LL;
      kf.Predict({.t_ns = nav.t_ns, .dt_s = 0.01, .dtheta_b_rad = w_b * 0.01, .dv_b_mps = f_b * 0.01}, nav);
    }
    kf.FlushPropagation(nav);
    return std::make_pair(Eskf15::VecN(kf.P().diagonal()), kf.stats().covariance_steps);
  };
  const auto [p10, n10] = run(0.1);
  const auto [p100, n100] = run(0.001);
  EXPECT_EQ(n10, 200);
  EXPECT_EQ(n100, 2000);
  for (int i = 0; i < 15; ++i) EXPECT_NEAR(p10(i) / p100(i), 1.0, 0.02) << i;
}

// RTS smoother on the static drive above: smoothed covariance never exceeds
// the filtered one, and the early attitude (badly known to the forward
// filter) is recovered to the accuracy of the end of the drive.
TEST(Rts, SmootherImprovesEarlyEstimatesOnStaticDrive) {
  const ins::NavState truth = StaticNav(0.4);
  const Mat3 R_true = truth.q_n_b.toRotationMatrix();
  const Vec3 w_b = R_true.transpose() * earth::EarthRate_n(kEll, truth.lat_rad);
  const Vec3 f_b = -R_true.transpose() * earth::Gravity_n(kEll, truth.lat_rad, truth.h_m);
  test::NavX est = test::FromNavState(truth);
  est.R = QuatFromRotationVector(Vec3(-2e-3, 1e-3, 0.0)).toRotationMatrix() * R_true;
  EskfConfig c;
  c.initial_att_sigma_rad = Vec3(5e-3, 5e-3, 1e-2);
  c.gnss.pos_sigma_enu_m = Vec3::Constant(0.1);
  c.gnss.vel_sigma_enu_mps = Vec3::Constant(0.01);
  Eskf15 kf(kEll);
  RtsRecorderT<15> rec;
  rec.Reserve(1000);
  kf.AttachRecorder(&rec);
  ASSERT_TRUE(kf.Reset(c, test::ToNavState(est, 0)).ok());
  const double dt = 0.01;
  std::vector<Vec3> filtered_tilt_err;
  std::vector<double> filtered_sigma_e;
  for (int k = 1; k <= 3000; ++k) {
    ins::ImuIncrement inc{.t_ns = k * 10'000'000LL, .dt_s = dt, .dtheta_b_rad = w_b * dt, .dv_b_mps = f_b * dt};
    kf.corrector().Apply(&inc);
    est = test::Rk4(kEll, est, inc.dtheta_b_rad / dt, inc.dv_b_mps / dt, dt);
    ins::NavState nav = test::ToNavState(est, inc.t_ns);
    kf.Predict(inc, nav);
    if (k % 100 == 0) {
      io::GnssEpoch g = GnssAt(truth);
      g.t_ns = inc.t_ns;
      kf.UpdateGnss(g, &nav);
      est = test::FromNavState(nav);
    }
    if (k % 10 == 0) {
      filtered_tilt_err.push_back(RotationVectorFromQuat(Quat(R_true * est.R.transpose())));
      filtered_sigma_e.push_back(std::sqrt(kf.P()(6, 6)));
    }
  }
  ASSERT_EQ(rec.size(), 300u);
  RtsRecorderT<15>::Smoothed sm;
  const Status st = rec.Smooth(kEll, &sm);
  ASSERT_TRUE(st.ok()) << st.error().ToString();
  for (size_t k = 0; k < sm.sigma.size(); ++k) EXPECT_LE(sm.sigma[k](6), filtered_sigma_e[k] * (1 + 1e-9)) << k;
  const size_t k5 = 49;  // t = 5 s
  const Vec3 sm_err = RotationVectorFromQuat(Quat(R_true * sm.nav[k5].q_n_b.toRotationMatrix().transpose()));
  EXPECT_LT(sm_err.head<2>().norm(), 0.5 * filtered_tilt_err[k5].head<2>().norm());
  EXPECT_LT(std::abs(sm_err.x()), 3.0 * sm.sigma[k5](6) + 1e-6);
  // Overflow is reported, not silently truncated.
  RtsRecorderT<15> small;
  small.Reserve(10);
  Eskf15 kf2(kEll);
  kf2.AttachRecorder(&small);
  ASSERT_TRUE(kf2.Reset(c, truth).ok());
  for (int k = 1; k <= 20; ++k) {
    ins::NavState nav = truth;
    nav.t_ns = k * 100'000'000LL;
    kf2.Predict({.t_ns = nav.t_ns, .dt_s = 0.1, .dtheta_b_rad = w_b * 0.1, .dv_b_mps = f_b * 0.1}, nav);
  }
  EXPECT_EQ(small.overflow(), 10);
  EXPECT_FALSE(small.Smooth(kEll, &sm).ok());
}

TEST(SensorErrors, CorrectorInvertsTheResidualTriadModel) {
  SensorErrors e;
  e.gyro_bias_radps = Vec3(1e-5, -2e-5, 3e-5);
  e.accel_bias_mps2 = Vec3(1e-3, 2e-3, -1e-3);
  e.gyro_scale = Vec3(100e-6, -200e-6, 50e-6);
  e.accel_scale = Vec3(-300e-6, 100e-6, 20e-6);
  e.gyro_misalignment(0, 1) = 1e-4;
  e.gyro_misalignment(2, 0) = -2e-4;
  e.accel_misalignment(1, 2) = 3e-4;
  const Mat3 R_b_s = QuatFromRotationVector(Vec3(0.1, -0.2, 0.3)).toRotationMatrix();
  ImuCorrector c;
  c.Set(e, R_b_s);
  const Vec3 w_s(0.1, -0.3, 0.2), f_s(0.5, 0.2, 9.8);
  const double dt = 0.005;
  const Mat3 Kg = Mat3::Identity() + Mat3(e.gyro_scale.asDiagonal()) + e.gyro_misalignment;
  const Mat3 Ka = Mat3::Identity() + Mat3(e.accel_scale.asDiagonal()) + e.accel_misalignment;
  ins::ImuIncrement inc{.t_ns = 0, .dt_s = dt, .dtheta_b_rad = R_b_s * (Kg * w_s + e.gyro_bias_radps) * dt,
                        .dv_b_mps = R_b_s * (Ka * f_s + e.accel_bias_mps2) * dt};
  c.Apply(&inc);
  EXPECT_LT((inc.dtheta_b_rad - R_b_s * w_s * dt).norm(), 1e-15);
  EXPECT_LT((inc.dv_b_mps - R_b_s * f_s * dt).norm(), 1e-14);
}

TEST(EskfConfig, JsonRoundTripAndErrors) {
  EskfConfig c;
  c.gyro_bias = GaussMarkov3::FromTau(Vec3(1e-6, 2e-6, 3e-6), Vec3(720.0, 1e30, 100.0));
  c.gyro_bias.alpha_per_s.y() = 0.0;
  c.covariance_dt_s = 0.2;
  c.gnss.action = RobustAction::kInflate;
  const Expected<EskfConfig> back = EskfConfigFromJson(ToJson(c), "cfg.json: filter");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_TRUE(back->gyro_bias.sigma.isApprox(c.gyro_bias.sigma));
  EXPECT_NEAR(back->gyro_bias.alpha_per_s.x(), 1.0 / 720.0, 1e-15);
  EXPECT_EQ(back->gyro_bias.alpha_per_s.y(), 0.0);
  EXPECT_NEAR(back->covariance_dt_s, 0.2, 1e-15);
  EXPECT_EQ(back->gnss.action, RobustAction::kInflate);
  nlohmann::json j = ToJson(c);
  j["gyro_bias_sigma_deg_per_hour"] = 1.0;
  const auto bad = EskfConfigFromJson(j, "cfg.json: filter");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "gyro_bias_sigma_deg_per_hour");
  j = ToJson(c);
  j["gnss"]["robust_action"] = "drop";
  const auto bad2 = EskfConfigFromJson(j, "cfg.json: filter");
  ASSERT_FALSE(bad2.ok());
  EXPECT_EQ(bad2.error().field, "robust_action");
}

}  // namespace
}  // namespace sinsid::filter
