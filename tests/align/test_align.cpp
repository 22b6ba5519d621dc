// Coarse alignment accuracy vs theory and fine-alignment convergence on
// synthetic static data generated analytically:
//   f_b = -R_b_n g_n,  omega_ib_b = R_b_n omega_ie_n  (+ biases, white noise).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sinsid/align/align.hpp"

namespace sinsid::align {
namespace {

const earth::Ellipsoid kEll = earth::Ellipsoid::Wgs84();
constexpr double kLat = 55.75 * kDegToRad;

struct Static {
  Mat3 R_n_b;
  Vec3 f_b, w_b;
};
Static MakeStatic(double heading, double pitch, double roll) {
  Static s;
  s.R_n_b = R_n_b_FromEuler({.heading_rad = heading, .pitch_rad = pitch, .roll_rad = roll});
  s.f_b = -s.R_n_b.transpose() * earth::Gravity_n(kEll, kLat, 150.0);
  s.w_b = s.R_n_b.transpose() * earth::EarthRate_n(kEll, kLat);
  return s;
}
// phi with R_true = Exp(phi) R_est.
Vec3 AttError(const Mat3& R_true, const Quat& q_est) {
  return RotationVectorFromQuat(Quat(R_true * q_est.toRotationMatrix().transpose()));
}

TEST(CoarseAlign, ExactOnPerfectDataAtManyAttitudes) {
  for (double h : {0.1, 1.7, 3.0, 4.4, 6.0}) {
    const Static s = MakeStatic(h, 0.05 * std::sin(3 * h), -0.08 * std::cos(h));
    const Expected<Quat> q = CoarseAlign(s.f_b, s.w_b, kLat);
    ASSERT_TRUE(q.ok()) << q.error().ToString();
    EXPECT_LT(AttError(s.R_n_b, *q).norm(), 1e-9) << "heading " << h;
  }
}

TEST(CoarseAlign, ErrorsFollowTheory) {
  const Static s = MakeStatic(0.9, 0.03, -0.02);
  const double g = s.f_b.norm();
  const double W = kEll.omega_ie_radps;
  // Accelerometer bias: phi_N = a_E/g, phi_E = -a_N/g, a = R_n_b b_a.
  const Vec3 b_a(3e-3, -2e-3, 1e-3);
  const Vec3 a_n = s.R_n_b * b_a;
  const Vec3 phi_a = AttError(s.R_n_b, *CoarseAlign(s.f_b + b_a, s.w_b, kLat));
  EXPECT_NEAR(phi_a.x(), -a_n.y() / g, 0.02 * a_n.norm() / g);
  EXPECT_NEAR(phi_a.y(), a_n.x() / g, 0.02 * a_n.norm() / g);
  // Gyro drift: heading error phi_U = -eps_E / (Omega cos lat), eps = R_n_b drift.
  const Vec3 drift = Vec3(0.05, -0.03, 0.02) * kDegPerHToRadPerS;
  const Vec3 eps_n = s.R_n_b * drift;
  const Vec3 phi_g = AttError(s.R_n_b, *CoarseAlign(s.f_b, s.w_b + drift, kLat));
  const double expected_psi = -eps_n.x() / (W * std::cos(kLat));
  EXPECT_NEAR(phi_g.z(), expected_psi, 0.05 * std::abs(expected_psi));
  EXPECT_LT(phi_g.head<2>().norm(), 1e-9);  // drift does not tilt
}

TEST(CoarseAlign, RejectsMovingOrDegenerateInput) {
  const Static s = MakeStatic(0.3, 0.0, 0.0);
  EXPECT_FALSE(CoarseAlign(2.0 * s.f_b, s.w_b, kLat).ok());
  EXPECT_FALSE(CoarseAlign(s.f_b, Vec3::Zero(), kLat).ok());
  EXPECT_FALSE(CoarseAlign(s.f_b, Vec3::Constant(std::nan("")), kLat).ok());
}

// Coarse (0-100 s) then fine (100-600 s) on noisy static data with drifts and
// biases: converges to the truth within 3 sigma, tilt to arcsec level.
// In-motion TRIAD on exact synthetic data: a level car, heading h, pitch 0,
// accelerating along body x at 1.5 m/s^2 while turning at 5 deg/s about body z.
// One 1-s GNSS interval; the increments come from the exact kinematics (first
// order in 10-ms steps). Tilt and heading recovered to the discretization
// error; the lever arm's rotation velocity is removed.
TEST(AlignInMotion, RecoversAttitudeOfAnAcceleratingTurningCar) {
  for (double h0 : {0.3, 2.0, 4.5}) {
    const double v0 = 12.0, a = 1.5, r = 5.0 * kDegToRad, T = 1.0, dt = 0.01;
    const Vec3 lever_b(1.0, 0.3, -1.2);
    const Vec3 g_n = earth::Gravity_n(kEll, kLat, 100.0);
    auto R_at = [&](double t) { return R_n_b_FromEuler({.heading_rad = h0 + r * t, .pitch_rad = 0, .roll_rad = 0}); };
    auto v_at = [&](double t) { return Vec3(R_at(t) * Vec3((v0 + a * t), 0, 0)); };  // along body x (FRD -> ENU)
    InMotionWindow w;
    for (int k = 1; k <= static_cast<int>(T / dt); ++k) {
      const double tm = (k - 0.5) * dt;
      // f_b = R_b_n (dv/dt - g) (Earth rate and transport ignored here and in the check).
      const Vec3 dvdt = (v_at(k * dt) - v_at((k - 1) * dt)) / dt;
      ins::ImuIncrement inc;
      inc.dt_s = dt;
      inc.dv_b_mps = R_at(tm).transpose() * (dvdt - g_n) * dt;
      inc.dtheta_b_rad = Vec3(0, 0, r * dt);  // FRD z down: heading rate about +z
      w.Add(inc);
    }
    const Vec3 omega_b(0, 0, r);
    const InMotionFix prev{v_at(0) + R_at(0) * omega_b.cross(lever_b), 0.0, 0.05};
    const InMotionFix cur{v_at(T) + R_at(T) * omega_b.cross(lever_b), T, 0.05};
    auto al = AlignInMotion(kEll, w, prev, cur, kLat, 100.0, lever_b, 100e-6 * 9.8, 50e-6 * 9.8, 2.0 * kDegToRad, 5.0);
    ASSERT_TRUE(al.ok()) << al.error().ToString();
    // Earth rate, transport rate and Coriolis (~1e-3 m/s^2) are left out of the
    // synthetic data: they limit the check to ~1e-4 rad (measured 9e-5; without the
    // antenna-to-IMU velocity at both ends it was 8.5e-4: omega x (omega x l) in the turn).
    EXPECT_LT(AttError(R_at(T), al->q_n_b).norm(), 2e-4) << "heading " << h0 << " error " << AttError(R_at(T), al->q_n_b).transpose();
    EXPECT_LT((al->v_enu_mps - v_at(T)).norm(), 1e-3);
    // Honest sigma: tilt from a 100-ug bias prior and 0.05 m/s over 1 s, heading ~ the 2-deg sideslip.
    EXPECT_NEAR(al->att_sigma_rad.x(), std::sqrt(std::pow(100e-6 * 9.8, 2) + 2 * 0.05 * 0.05 + std::pow(50e-6 * 9.8, 2)) /
                                            (cur.v_enu_mps - prev.v_enu_mps - g_n).norm(), 2e-4);
    EXPECT_GT(al->att_sigma_rad.z(), 2.0 * kDegToRad);
  }
}

TEST(AlignInMotion, RefusesWhatItCannotUse) {
  InMotionWindow w;
  ins::ImuIncrement inc;
  inc.dt_s = 0.01;
  inc.dv_b_mps = Vec3(0, 0, -9.8 * 0.01);
  for (int k = 0; k < 100; ++k) w.Add(inc);
  const InMotionFix slow0{Vec3(2, 0, 0), 0.0, 0.05}, slow1{Vec3(2, 0, 0), 1.0, 0.05};
  EXPECT_FALSE(AlignInMotion(kEll, w, slow0, slow1, kLat, 0, Vec3::Zero(), 1e-3, 1e-4, 0.03, 5.0).ok());  // below 5 m/s
  const InMotionFix f0{Vec3(10, 0, 0), 0.0, 0.05}, f1{Vec3(10, 0, 0), 5.0, 0.05};
  EXPECT_FALSE(AlignInMotion(kEll, w, f0, f1, kLat, 0, Vec3::Zero(), 1e-3, 1e-4, 0.03, 5.0).ok());  // 5 s: not covered
  const InMotionFix up0{Vec3(0, 0, 10), 0.0, 0.05}, up1{Vec3(0, 0, 10), 1.0, 0.05};
  EXPECT_FALSE(AlignInMotion(kEll, w, up0, up1, kLat, 0, Vec3::Zero(), 1e-3, 1e-4, 0.03, 0.5).ok());  // vertical
}

TEST(FineAlign, ConvergesOnSyntheticStaticData) {
  const Static s = MakeStatic(2.3, 0.02, -0.015);
  const double dt = 0.01;
  FineAlignConfig cfg;
  cfg.gyro_arw_rad_per_sqrt_s = Vec3::Constant(0.01 * kDegToRad / 60.0);
  cfg.accel_vrw_mps_per_sqrt_s = Vec3::Constant(20e-6 * kStandardGravity_mps2);
  cfg.gyro_bias_sigma_radps = Vec3::Constant(0.2 * kDegPerHToRadPerS);
  cfg.accel_bias_sigma_mps2 = Vec3::Constant(100.0 * kUgToMps2);
  cfg.initial_att_sigma_rad = Vec3(0.2 * kDegToRad, 0.2 * kDegToRad, 5.0 * kDegToRad);
  int outside = 0;
  double tilt_err_max = 0.0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01;
    auto randn3 = [&] { return Vec3(n01(rng), n01(rng), n01(rng)); };
    const Vec3 b_g = cfg.gyro_bias_sigma_radps.cwiseProduct(randn3());
    const Vec3 b_a = cfg.accel_bias_sigma_mps2.cwiseProduct(randn3());
    auto sample = [&](TimeNs t_ns) {
      return ins::ImuIncrement{
          .t_ns = t_ns, .dt_s = dt,
          .dtheta_b_rad = (s.w_b + b_g) * dt + cfg.gyro_arw_rad_per_sqrt_s.cwiseProduct(randn3()) * std::sqrt(dt),
          .dv_b_mps = (s.f_b + b_a) * dt + cfg.accel_vrw_mps_per_sqrt_s.cwiseProduct(randn3()) * std::sqrt(dt)};
    };
    StaticAccumulator acc;
    int k = 0;
    for (; k < 10000; ++k) acc.Add(sample(k * 10'000'000LL));
    const Expected<Quat> q0 = CoarseAlign(acc.mean_f_b_mps2(), acc.mean_omega_ib_b_radps(), kLat);
    ASSERT_TRUE(q0.ok());
    FineAlign fine(kEll, cfg);
    ASSERT_TRUE(fine.Reset(*q0, kLat, 150.0).ok());
    for (; k < 60000; ++k) fine.Add(sample(k * 10'000'000LL));
    EXPECT_EQ(fine.steps(), 500);
    const Vec3 phi = AttError(s.R_n_b, fine.q_n_b());
    Eigen::Matrix<double, 9, 1> err;
    err << phi, b_g - fine.gyro_bias_radps(), b_a - fine.accel_bias_mps2();
    const Eigen::Matrix<double, 9, 1> sd = fine.P().diagonal().cwiseSqrt();
    for (int i = 0; i < 9; ++i)
      if (std::abs(err(i)) > 3.0 * sd(i)) ++outside;
    tilt_err_max = std::max(tilt_err_max, phi.head<2>().cwiseAbs().maxCoeff());
    // Theory: tilt limited by horizontal accelerometer bias (~b_a/g ~ 20 arcsec),
    // heading by the east drift (~eps/(Omega cos lat) ~ 1.3 deg for 0.2 deg/h).
    EXPECT_LT(sd(0), 1.5 * cfg.accel_bias_sigma_mps2.x() / 9.8);
    EXPECT_LT(sd(2), 1.5 * cfg.gyro_bias_sigma_radps.x() / (kEll.omega_ie_radps * std::cos(kLat)));
    // Directly observed: vertical accelerometer bias.
    EXPECT_LT(sd(6 + 2), 0.05 * cfg.accel_bias_sigma_mps2.z());
    // Normalized innovations: mean nu'S^-1nu per 6-dof step ~ 6.
    EXPECT_NEAR(fine.sum_d2() / fine.steps(), 6.0, 1.0);
  }
  EXPECT_LE(outside, 1);  // 45 checks at 3 sigma
  EXPECT_LT(tilt_err_max, 60.0 * kArcsecToRad);
}

}  // namespace
}  // namespace sinsid::align
