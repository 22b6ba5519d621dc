// F and H against finite differences of the exact nonlinear equations
// (conventions: every analytic Jacobian checked by central differences).
#include <gtest/gtest.h>

#include <random>

#include <unsupported/Eigen/MatrixFunctions>

#include "filter/nav_model.hpp"
#include "sinsid/filter/config.hpp"
#include "sinsid/filter/error_model.hpp"

namespace sinsid::filter {
namespace {

using test::NavX;
constexpr int N = 36;
using L = StateLayout<N>;
using VecN = Eigen::Matrix<double, N, 1>;
using MatN = Eigen::Matrix<double, N, N>;

struct Case {
  NavX nom;
  Vec3 w_b, f_b;
  Mat3 R_b_s;
  Eigen::Matrix<double, N - 9, 1> alpha;
};

Case MakeCase(uint64_t seed, double speed_mps, double lat_deg) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  Case c;
  c.nom.lat = lat_deg * kDegToRad;
  c.nom.lon = 37.0 * kDegToRad;
  c.nom.h = 150.0 + 100 * u(rng);
  c.nom.v = speed_mps * Vec3(u(rng), u(rng), 0.05 * u(rng));
  c.nom.R = R_n_b_FromEuler({.heading_rad = kPi * u(rng), .pitch_rad = 0.1 * u(rng), .roll_rad = 0.1 * u(rng)});
  c.w_b = Vec3(0.02 * u(rng), 0.02 * u(rng), 0.1 * u(rng));
  c.f_b = c.nom.R.transpose() * Vec3(0, 0, earth::NormalGravity_mps2(ell, c.nom.lat, c.nom.h)) +
          Vec3(u(rng), u(rng), 0.3 * u(rng));
  c.R_b_s = QuatFromRotationVector(Vec3(0.02 * u(rng), 0.03 * u(rng), 0.05 * u(rng))).toRotationMatrix();
  for (int i = 0; i < N - 9; ++i) c.alpha(i) = (1.0 + u(rng)) / 500.0;
  return c;
}

// Error state at time dt of a truth started at nom (+) dx0, both integrated
// with the same compensated rates; the truth's rates carry the sensor errors.
VecN ErrorAfter(const earth::Ellipsoid& ell, const Case& c, const VecN& dx0, double dt) {
  const NavX truth0 = test::ApplyNavError(ell, c.nom, dx0.head<9>());
  Eigen::Matrix<double, 12, 1> g_states, a_states;
  g_states << dx0.segment<3>(L::kGyroBias), dx0.segment<3>(L::kGyroScale), dx0.segment<6>(L::kGyroMisalignment);
  a_states << dx0.segment<3>(L::kAccelBias), dx0.segment<3>(L::kAccelScale), dx0.segment<6>(L::kAccelMisalignment);
  // e = compensated - true (s frame) => true_b = comp_b - R_b_s e.
  const Vec3 w_true = c.w_b - c.R_b_s * (TriadErrorSensitivity(c.R_b_s.transpose() * c.w_b) * g_states);
  const Vec3 f_true = c.f_b - c.R_b_s * (TriadErrorSensitivity(c.R_b_s.transpose() * c.f_b) * a_states);
  NavX t = truth0, e = c.nom;
  const int n = 20;
  for (int k = 0; k < n; ++k) {
    t = test::Rk4(ell, t, w_true, f_true, dt / n);
    e = test::Rk4(ell, e, c.w_b, c.f_b, dt / n);
  }
  VecN dx = VecN::Zero();
  dx.head<9>() = test::NavError(ell, t, e);
  for (int i = 9; i < N; ++i) dx(i) = (i >= L::kLeverArm) ? dx0(i) : dx0(i) * std::exp(-c.alpha(i - 9) * dt);
  return dx;
}

VecN Scales() {
  VecN eps;
  eps.segment<3>(L::kPos).setConstant(1000.0);
  eps.segment<3>(L::kVel).setConstant(0.1);
  eps.segment<3>(L::kAtt).setConstant(1e-3);
  eps.segment<3>(L::kGyroBias).setConstant(1e-5);
  eps.segment<3>(L::kAccelBias).setConstant(1e-2);
  eps.segment<3>(L::kGyroScale).setConstant(1e-3);
  eps.segment<3>(L::kAccelScale).setConstant(1e-3);
  eps.segment<6>(L::kGyroMisalignment).setConstant(1e-3);
  eps.segment<6>(L::kAccelMisalignment).setConstant(1e-3);
  eps.segment<3>(L::kLeverArm).setConstant(0.1);
  return eps;
}

// Numerical F by central differences in the perturbation and in time.
MatN CentralF(const earth::Ellipsoid& ell, const Case& c, double dt) {
  const VecN eps = Scales();
  MatN F;
  for (int j = 0; j < N; ++j) {
    VecN d = VecN::Zero();
    d(j) = eps(j);
    const VecN a = ErrorAfter(ell, c, d, dt), b = ErrorAfter(ell, c, d, -dt);
    const VecN a2 = ErrorAfter(ell, c, -d, dt), b2 = ErrorAfter(ell, c, -d, -dt);
    F.col(j) = (a - b - a2 + b2) / (4.0 * dt * eps(j));
  }
  return F;
}

// Richardson extrapolation removes the (F^3 + ...) dt^2 / 6 truncation of the
// central time difference, leaving O(dt^4).
MatN NumericalF(const earth::Ellipsoid& ell, const Case& c, double dt) {
  return (4.0 * CentralF(ell, c, 0.5 * dt) - CentralF(ell, c, dt)) / 3.0;
}

MatN AnalyticF(const earth::Ellipsoid& ell, const Case& c) {
  NominalInputs nom{.lat_rad = c.nom.lat, .h_m = c.nom.h, .v_n_mps = c.nom.v, .R_n_b = c.nom.R,
                    .f_b_mps2 = c.f_b, .f_n_mps2 = c.nom.R * c.f_b, .omega_ib_b_radps = c.w_b};
  return ContinuousF<N>(ell, nom, c.R_b_s, c.alpha);
}

// Largest scaled error |D^-1 (F_num - F) D| relative to max(|F entry scaled|, floor).
double ScaledMismatch(const MatN& Fa, const MatN& Fn, int* worst_i, int* worst_j) {
  const VecN eps = Scales();
  double worst = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const double s = eps(j) / eps(i);
      const double err = std::abs(Fa(i, j) - Fn(i, j)) * s;
      const double ref = std::max(std::abs(Fa(i, j)) * s, 1e-6);
      if (err / ref > worst) { worst = err / ref; *worst_i = i; *worst_j = j; }
    }
  return worst;
}

TEST(ErrorModel, ContinuousFMatchesFiniteDifferencesOfNonlinearEquations) {
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  const struct { uint64_t seed; double speed, lat; } cases[] = {{1, 0.0, 55.0}, {2, 15.0, 55.0}, {3, 30.0, -33.0},
                                                               {4, 25.0, 75.0}, {5, 5.0, 1.0}};
  for (const auto& cs : cases) {
    const Case c = MakeCase(cs.seed, cs.speed, cs.lat);
    const MatN Fa = AnalyticF(ell, c), Fn = NumericalF(ell, c, 0.1);
    int wi = 0, wj = 0;
    const double m = ScaledMismatch(Fa, Fn, &wi, &wj);
    EXPECT_LT(m, 0.02) << "seed " << cs.seed << ": worst F(" << wi << "," << wj << ") analytic " << Fa(wi, wj)
                       << " numeric " << Fn(wi, wj);
  }
}

TEST(ErrorModel, FiniteDifferenceTestDetectsASignError) {
  // The comparison above must be able to fail: flip the tilt coupling -[f_n x].
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  const Case c = MakeCase(2, 15.0, 55.0);
  MatN Fa = AnalyticF(ell, c);
  Fa.block<3, 3>(L::kVel, L::kAtt) *= -1.0;
  int wi = 0, wj = 0;
  EXPECT_GT(ScaledMismatch(Fa, NumericalF(ell, c, 0.1), &wi, &wj), 1.0);
}

TEST(ErrorModel, SecondOrderTransitionMatchesMatrixExponential) {
  // Phi = I + F dt + (F dt)^2/2 at the covariance rate (10 Hz) vs expm(F dt).
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  const Case c = MakeCase(3, 30.0, -33.0);
  const MatN F = AnalyticF(ell, c);
  const double dt = 0.1;
  const MatN Phi2 = MatN::Identity() + F * dt + 0.5 * (F * dt) * (F * dt);
  const MatN Phi = (F * dt).exp();
  const VecN eps = Scales();
  const MatN D = eps.asDiagonal(), Dinv = eps.cwiseInverse().asDiagonal();
  // Third-order remainder (F dt)^3/6, scaled: < 1e-3 of the scaled transition.
  EXPECT_LT((Dinv * (Phi2 - Phi) * D).cwiseAbs().maxCoeff(), 1e-3 * (Dinv * Phi * D).cwiseAbs().maxCoeff());
}

TEST(GaussMarkov, ExactDiscretizationMatchesVarianceOdeAndCorrelation) {
  const double sigma = 2.0, alpha = 1.0 / 720.0, dt = 0.1;
  const GaussMarkovDiscrete d = DiscretizeGaussMarkov(sigma, alpha, dt);
  // Variance ODE dP/dt = -2 alpha P + 2 alpha sigma^2 from P = 0, RK4 fine steps.
  double P = 0.0;
  const int n = 1000;
  const double h = dt / n;
  auto f = [&](double p) { return -2 * alpha * p + 2 * alpha * sigma * sigma; };
  for (int k = 0; k < n; ++k) {
    const double k1 = f(P), k2 = f(P + 0.5 * h * k1), k3 = f(P + 0.5 * h * k2), k4 = f(P + h * k3);
    P += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  EXPECT_NEAR(d.q, P, 1e-12 * sigma * sigma);
  EXPECT_NEAR(d.phi, 1.0 - alpha * dt + 0.5 * alpha * alpha * dt * dt, 1e-12);
  // Monte-Carlo of the discrete process: stationary variance sigma^2 and R(t) = sigma^2 exp(-alpha t) (Eq. 10).
  const GaussMarkovDiscrete d1 = DiscretizeGaussMarkov(sigma, 0.5, 0.1);
  std::mt19937_64 rng(42);
  std::normal_distribution<double> g(0.0, 1.0);
  const int M = 200000, lag = 10;
  std::vector<double> w(M);
  w[0] = sigma * g(rng);
  for (int k = 1; k < M; ++k) w[k] = d1.phi * w[k - 1] + std::sqrt(d1.q) * g(rng);
  double v = 0, c = 0;
  for (int k = 0; k + lag < M; ++k) { v += w[k] * w[k]; c += w[k] * w[k + lag]; }
  v /= (M - lag);
  c /= (M - lag);
  EXPECT_NEAR(v, sigma * sigma, 0.05 * sigma * sigma);
  EXPECT_NEAR(c / v, std::exp(-0.5 * lag * 0.1), 0.03);
  // alpha = 0: random constant.
  const GaussMarkovDiscrete d0 = DiscretizeGaussMarkov(sigma, 0.0, dt);
  EXPECT_EQ(d0.phi, 1.0);
  EXPECT_EQ(d0.q, 0.0);
}

// --- H of Eq. (7) and Eq. (8) with lever arm --------------------------------

struct HCase {
  NavX est;
  Vec3 lever_b, w_b_comp;
  Mat3 R_b_s;
};

// Exact antenna position (via ECEF) and Earth-relative antenna velocity of a
// truth = est (+) dx; innovation formed exactly as the filter does.
Eigen::Matrix<double, 6, 1> Innovations(const earth::Ellipsoid& ell, const HCase& c, const VecN& dx) {
  const NavX t = test::ApplyNavError(ell, c.est, dx.head<9>());
  const Vec3 l_t = c.lever_b + dx.segment<3>(L::kLeverArm);
  Eigen::Matrix<double, 12, 1> g_states;
  g_states << dx.segment<3>(L::kGyroBias), dx.segment<3>(L::kGyroScale), dx.segment<6>(L::kGyroMisalignment);
  const Vec3 w_t = c.w_b_comp - c.R_b_s * (TriadErrorSensitivity(c.R_b_s.transpose() * c.w_b_comp) * g_states);
  const Vec3 r_imu_e = earth::GeodeticToEcef(ell, {t.lat, t.lon, t.h});
  const Vec3 r_ant_e = r_imu_e + earth::R_e_n(t.lat, t.lon) * t.R * l_t;
  const io::GeodeticPosition p = earth::EcefToGeodetic(ell, r_ant_e);
  const Vec3 v_ant = t.v + t.R * w_t.cross(l_t) - earth::EarthRate_n(ell, t.lat).cross(t.R * l_t);
  // Filter's predicted measurement at the estimate.
  const earth::Radii r = earth::RadiiOfCurvature(ell, c.est.lat);
  const Vec3 d_n((p.lon_rad - c.est.lon) * (r.R_prime_vertical_m + c.est.h) * std::cos(c.est.lat),
                 (p.lat_rad - c.est.lat) * (r.R_meridian_m + c.est.h), p.h_m - c.est.h);
  const GnssPositionModel pm = MakeGnssPositionModel(c.est.R, c.lever_b);
  const GnssVelocityModel vm =
      MakeGnssVelocityModel(c.est.R, c.R_b_s, c.lever_b, c.w_b_comp, earth::EarthRate_n(ell, c.est.lat));
  Eigen::Matrix<double, 6, 1> nu;
  nu.head<3>() = d_n - pm.predicted_offset_n_m;
  nu.tail<3>() = v_ant - (c.est.v + vm.predicted_lever_velocity_n_mps);
  return nu;
}

TEST(ErrorModel, GnssJacobiansMatchFiniteDifferencesWithLeverArm) {
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  HCase c;
  c.est.lat = 48.0 * kDegToRad;
  c.est.lon = 11.0 * kDegToRad;
  c.est.h = 520.0;
  c.est.v = Vec3(12.0, -7.0, 0.3);
  c.est.R = R_n_b_FromEuler({.heading_rad = 2.1, .pitch_rad = 0.05, .roll_rad = -0.04});
  c.lever_b = Vec3(1.2, -0.4, -1.5);
  c.w_b_comp = Vec3(0.05, -0.03, 0.3);
  c.R_b_s = QuatFromRotationVector(Vec3(0.01, -0.02, 0.03)).toRotationMatrix();
  const GnssPositionModel pm = MakeGnssPositionModel(c.est.R, c.lever_b);
  const GnssVelocityModel vm =
      MakeGnssVelocityModel(c.est.R, c.R_b_s, c.lever_b, c.w_b_comp, earth::EarthRate_n(ell, c.est.lat));
  Eigen::Matrix<double, 6, N> Ha = Eigen::Matrix<double, 6, N>::Zero();
  Ha.block<3, 3>(0, L::kPos) = Mat3::Identity();
  Ha.block<3, 3>(0, L::kAtt) = pm.H_att;
  Ha.block<3, 3>(0, L::kLeverArm) = pm.H_lever;
  const Eigen::Matrix<double, 3, 12> Sg = TriadErrorSensitivity(c.R_b_s.transpose() * c.w_b_comp);
  Ha.block<3, 3>(3, L::kVel) = Mat3::Identity();
  Ha.block<3, 3>(3, L::kAtt) = vm.H_att;
  Ha.block<3, 3>(3, L::kGyroBias) = vm.H_gyro_rate;
  Ha.block<3, 3>(3, L::kGyroScale) = vm.H_gyro_rate * Sg.block<3, 3>(0, 3);
  Ha.block<3, 6>(3, L::kGyroMisalignment) = vm.H_gyro_rate * Sg.block<3, 6>(0, 6);
  Ha.block<3, 3>(3, L::kLeverArm) = vm.H_lever;
  // Zero-error innovation is zero up to the linearized ENU conversion (< 1 mm).
  EXPECT_LT(Innovations(ell, c, VecN::Zero()).head<3>().norm(), 1e-3);
  EXPECT_LT(Innovations(ell, c, VecN::Zero()).tail<3>().norm(), 1e-9);
  const VecN eps = Scales();
  for (int j = 0; j < N; ++j) {
    VecN d = VecN::Zero();
    d(j) = (j < 3) ? 10.0 : eps(j);  // central differences: 2nd-order terms cancel
    const Eigen::Matrix<double, 6, 1> col = (Innovations(ell, c, d) - Innovations(ell, c, -d)) / (2 * d(j));
    for (int i = 0; i < 6; ++i) {
      // Neglected terms: d(omega_ie)/dr and the curvature of the ENU
      // conversion, both ~ |l| / R ~ 1e-6 relative.
      const double tol = 1e-5 * std::max(1.0, std::abs(Ha(i, j))) + 2e-6;
      EXPECT_NEAR(col(i), Ha(i, j), tol) << "H(" << i << "," << j << ")";
    }
  }
}

}  // namespace
}  // namespace sinsid::filter
