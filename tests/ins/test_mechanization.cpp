// Mechanization: stationary hold, coning/sculling (sign and order), wander
// azimuth vs ENU agreement, lazy output conversion.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::ins {
namespace {

const earth::Ellipsoid kWgs = earth::Ellipsoid::Wgs84();

NavState Start(double lat_deg, double h_m, const Quat& q_n_b) {
  NavState s;
  s.lat_rad = lat_deg * kDegToRad;
  s.lon_rad = 37.6 * kDegToRad;
  s.h_m = h_m;
  s.q_n_b = q_n_b;
  return s;
}

double PosErr_m(const NavState& a, const NavState& b) {
  const earth::Radii r = earth::RadiiOfCurvature(kWgs, b.lat_rad);
  const double dn = (a.lat_rad - b.lat_rad) * (r.R_meridian_m + b.h_m);
  const double de = (a.lon_rad - b.lon_rad) * (r.R_prime_vertical_m + b.h_m) * std::cos(b.lat_rad);
  return std::sqrt(dn * dn + de * de + (a.h_m - b.h_m) * (a.h_m - b.h_m));
}
double AttErr_rad(const NavState& a, const NavState& b) {
  return RotationVectorFromQuat(a.q_n_b.conjugate() * b.q_n_b).norm();
}

// Exact increments of a stationary IMU: omega_ib_b = R_b_n omega_ie_n, f_b = -R_b_n g_n.
TEST(Mechanization, StationaryPerfectImuStaysPutForAnHour) {
  const Quat q_n_b = Quat(R_n_b_FromEuler({.heading_rad = 1.1, .pitch_rad = 0.02, .roll_rad = -0.03}));
  const NavState s0 = Start(55.75, 200.0, q_n_b);
  const double dt = 0.01;
  const Mat3 R_b_n = q_n_b.toRotationMatrix().transpose();
  ImuIncrement inc;
  inc.dt_s = dt;
  inc.dtheta_b_rad = R_b_n * earth::EarthRate_n(kWgs, s0.lat_rad) * dt;
  inc.dv_b_mps = -(R_b_n * earth::Gravity_n(kWgs, s0.lat_rad, s0.h_m)) * dt;
  for (IntegrationMethod m : {IntegrationMethod::kFirstOrder, IntegrationMethod::kTwoSampleConingSculling}) {
    for (NavFrame f : {NavFrame::Enu(), NavFrame::WanderAzimuth()}) {
      Mechanization mech(kWgs, m, f);
      mech.Reset(s0);
      double worst = 0.0;
      for (int k = 1; k <= 360000; ++k) {
        inc.t_ns = k * 10'000'000LL;
        mech.Update(inc);
        if (k % 1000 == 0) worst = std::max(worst, PosErr_m(mech.state(), s0));
      }
      EXPECT_LT(worst, 1e-3) << "method " << static_cast<int>(m) << " wander " << f.is_wander_azimuth();
      EXPECT_LT(mech.state().v_n_mps.norm(), 1e-6);
      EXPECT_LT(AttErr_rad(mech.state(), s0), 1e-9);
      EXPECT_EQ(mech.state().t_ns, 3600LL * kNsPerS);
    }
  }
}

// Classical coning on a stationary base: q_n_b(t) = q0 * qc(t),
// qc = [cos(a/2), 0, sin(a/2) cos(W t), sin(a/2) sin(W t)], omega_nb_b = 2 vec(qc^-1 dqc/dt).
struct Coning {
  Quat q0;
  double a, W;
  Quat qc(double t) const {
    return Quat(std::cos(a / 2), 0.0, std::sin(a / 2) * std::cos(W * t), std::sin(a / 2) * std::sin(W * t));
  }
  Quat q_n_b(double t) const { return q0 * qc(t); }
  Vec3 omega_nb_b(double t) const {
    const Quat d(0.0, 0.0, -std::sin(a / 2) * W * std::sin(W * t), std::sin(a / 2) * W * std::cos(W * t));
    return 2.0 * (qc(t).conjugate() * d).vec();
  }
};

TEST(Mechanization, TwoSampleConingAndScullingBeatFirstOrder) {
  const Coning c{Quat(Eigen::AngleAxisd(0.4, Vec3::UnitZ())), 1.0 * kDegToRad, 2.0 * kPi * 2.0};
  NavState s0 = Start(45.0, 0.0, c.q_n_b(0.0));
  const Vec3 w_ie_n = earth::EarthRate_n(kWgs, s0.lat_rad);
  const Vec3 g_n = earth::Gravity_n(kWgs, s0.lat_rad, s0.h_m);
  const double rate = 200.0, dt = 1.0 / rate;
  const int n = 2000;  // 10 s
  double err[2][2] = {{0, 0}, {0, 0}};  // [method][att, vel]
  for (int mi = 0; mi < 2; ++mi) {
    const auto method = mi == 0 ? IntegrationMethod::kFirstOrder : IntegrationMethod::kTwoSampleConingSculling;
    Mechanization mech(kWgs, method, NavFrame::Enu());
    mech.Reset(s0);
    for (int k = 1; k <= n; ++k) {
      ImuIncrement inc;
      inc.t_ns = k * 5'000'000LL;
      inc.dt_s = dt;
      // Increments by 3-point Gauss-Legendre on 16 substeps (exact to ~1e-16).
      const double gx[3] = {0.5 - 0.3872983346207417, 0.5, 0.5 + 0.3872983346207417};
      const double gw[3] = {5.0 / 18, 8.0 / 18, 5.0 / 18};
      for (int j = 0; j < 16; ++j) {
        for (int q = 0; q < 3; ++q) {
          const double t = (k - 1) * dt + (j + gx[q]) * dt / 16;
          const Mat3 R_b_n = c.q_n_b(t).toRotationMatrix().transpose();
          inc.dtheta_b_rad += gw[q] * dt / 16 * (c.omega_nb_b(t) + R_b_n * w_ie_n);
          inc.dv_b_mps += gw[q] * dt / 16 * (-(R_b_n * g_n));
        }
      }
      mech.Update(inc);
    }
    NavState truth = s0;
    truth.q_n_b = c.q_n_b(n * dt);
    err[mi][0] = AttErr_rad(mech.state(), truth);
    err[mi][1] = mech.state().v_n_mps.norm();
  }
  // First order drifts at ~ W a^2 (W h)^2 / 12 (uncompensated coning, 1.3e-5 rad
  // in 10 s); the two-sample correction removes it to third order. With the
  // wrong sign of the correction the error would double instead.
  EXPECT_GT(err[0][0], 5e-6);
  EXPECT_LT(err[1][0], 2e-3 * err[0][0]);
  std::printf("coning: attitude error first-order %.3g rad, two-sample %.3g rad; velocity %.3g vs %.3g m/s\n",
              err[0][0], err[1][0], err[0][1], err[1][1]);
  EXPECT_LT(err[1][1], 1e-2 * err[0][1]);
  EXPECT_LT(err[1][1], 1e-3);
  RecordProperty("two_sample_att_err_rad", std::to_string(err[1][0]));
}

// Same noisy, moving data through ENU and wander azimuth (including a nonzero
// initial wander angle): the ENU outputs must agree closely.
TEST(Mechanization, WanderAzimuthAgreesWithEnu) {
  for (double lat_deg : {10.0, 55.75, 80.0}) {
    const Quat q0(R_n_b_FromEuler({.heading_rad = 0.3, .pitch_rad = 0.01, .roll_rad = 0.0}));
    NavState s0 = Start(lat_deg, 100.0, q0);
    s0.v_n_mps = q0 * Vec3(20.0, 0.0, 0.0);
    Mechanization enu(kWgs, IntegrationMethod::kTwoSampleConingSculling, NavFrame::Enu());
    Mechanization wan(kWgs, IntegrationMethod::kTwoSampleConingSculling, NavFrame::WanderAzimuth());
    Mechanization wan2(kWgs, IntegrationMethod::kTwoSampleConingSculling, NavFrame::WanderAzimuth());
    enu.Reset(s0);
    wan.Reset(s0);
    wan2.Reset(s0, 0.7);
    std::mt19937_64 rng(7);
    std::normal_distribution<double> nd;
    const double dt = 0.01;
    const Mat3 R_b_n = q0.toRotationMatrix().transpose();
    for (int k = 1; k <= 60000; ++k) {  // 10 min
      ImuIncrement inc;
      inc.t_ns = k * 10'000'000LL;
      inc.dt_s = dt;
      inc.dtheta_b_rad = Vec3(1e-5 * nd(rng), 1e-5 * nd(rng), 0.02 * std::sin(k * 1e-3) * dt);
      inc.dv_b_mps = -(R_b_n * earth::Gravity_n(kWgs, s0.lat_rad, 0.0)) * dt + Vec3(0.3 * nd(rng), 0.0, 0.0) * dt;
      enu.Update(inc);
      wan.Update(inc);
      wan2.Update(inc);
    }
    const NavState &a = enu.state(), &b = wan.state(), &c = wan2.state();
    EXPECT_GT(PosErr_m(a, s0), 1000.0);  // it moved (and drifted)
    EXPECT_LT(PosErr_m(a, b), 5e-5) << lat_deg;
    EXPECT_LT(PosErr_m(a, c), 5e-5) << lat_deg;
    EXPECT_LT((a.v_n_mps - b.v_n_mps).norm(), 1e-8) << lat_deg;
    EXPECT_LT((a.v_n_mps - c.v_n_mps).norm(), 1e-8) << lat_deg;
    EXPECT_LT(AttErr_rad(a, b), 3e-10) << lat_deg;
    EXPECT_LT(AttErr_rad(a, c), 3e-10) << lat_deg;
    EXPECT_NEAR(enu.wander_angle_rad(), 0.0, 1e-9);
    EXPECT_GT(std::abs(wan.wander_angle_rad()), 1e-6);  // the wander frame did not follow North
  }
}

TEST(Mechanization, ResetReproducesStateAndConvention) {
  const Quat q(R_n_b_FromEuler({.heading_rad = 2.0, .pitch_rad = 0.1, .roll_rad = 0.2}));
  NavState s0 = Start(-33.0, 50.0, q);
  s0.v_n_mps = Vec3(1, 2, 3);
  s0.t_ns = 123;
  Mechanization m(kWgs, IntegrationMethod::kTwoSampleConingSculling, NavFrame::WanderAzimuth());
  m.Reset(s0, -1.3);
  EXPECT_NEAR(m.wander_angle_rad(), -1.3, 1e-12);
  EXPECT_EQ(m.state().t_ns, 123);
  EXPECT_LT(PosErr_m(m.state(), s0), 1e-6);
  EXPECT_LT((m.state().v_n_mps - s0.v_n_mps).norm(), 1e-12);
  EXPECT_LT(AttErr_rad(m.state(), s0), 1e-12);
}

// q_n_b() (the filter's per-sample read) is state().q_n_b bit for bit, in ENU
// and in wander azimuth, before and after state() was read, and follows Update.
TEST(Mechanization, AttitudeAccessorIsTheStatesAttitudeBitForBit) {
  const Quat q0(R_n_b_FromEuler({.heading_rad = 1.1, .pitch_rad = 0.05, .roll_rad = -0.02}));
  NavState s0 = Start(48.0, 300.0, q0);
  s0.v_n_mps = q0 * Vec3(15.0, 0.0, 0.0);
  for (NavFrame frame : {NavFrame::Enu(), NavFrame::WanderAzimuth()}) {
    Mechanization a(kWgs, IntegrationMethod::kTwoSampleConingSculling, frame);
    Mechanization b = a;
    a.Reset(s0, 0.4);
    b.Reset(s0, 0.4);
    std::mt19937_64 rng(3);
    std::normal_distribution<double> nd;
    for (int k = 1; k <= 2000; ++k) {
      ImuIncrement inc;
      inc.t_ns = k * 10'000'000LL;
      inc.dt_s = 0.01;
      inc.dtheta_b_rad = Vec3(1e-4 * nd(rng), 1e-4 * nd(rng), 3e-3 * nd(rng));
      inc.dv_b_mps = Vec3(0.01 * nd(rng), 0.01 * nd(rng), -0.0981);
      a.Update(inc);
      b.Update(inc);
      const Quat qa = a.q_n_b();        // attitude alone first
      const Quat qb = b.state().q_n_b;  // the full conversion
      ASSERT_EQ(qa.coeffs(), qb.coeffs()) << k;
      ASSERT_EQ(a.state().q_n_b.coeffs(), qb.coeffs()) << k;  // state() after q_n_b()
      ASSERT_EQ(a.state().lat_rad, b.state().lat_rad) << k;
      ASSERT_EQ(a.t_ns(), inc.t_ns);
    }
  }
}

}  // namespace
}  // namespace sinsid::ins
