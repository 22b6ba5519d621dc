// The optimized mechanization against (1) the exact Earth model for its
// first-order position model and (2) a direct, unoptimized implementation of
// the same equations (reference_mechanization.hpp) on demanding motion.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "ins/reference_mechanization.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::ins {
namespace {

const earth::Ellipsoid kWgs = earth::Ellipsoid::Wgs84();

// Within its validity box the model reproduces earth::RadiiOfCurvature and
// earth::NormalGravity_mps2 to the stated second-order remainder
// (docs/mechanization.md sec. 3.1), and the first-order terms are needed.
TEST(PositionModel, MatchesEarthModelInsideItsBox) {
  const internal::EarthConstants c = internal::MakeEarthConstants(kWgs);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst_q = 0, worst_delta = 0, worst_tan = 0, worst_g = 0, worst_q_const = 0;
  for (NavFrame frame : {NavFrame::Enu(), NavFrame::WanderAzimuth()}) {
    for (double lat_deg : {-80.0, -33.0, 0.0, 10.0, 55.75, 70.0, 80.0}) {
      for (double h : {-300.0, 0.0, 180.0, 11000.0}) {
        const double s0 = std::sin(lat_deg * kDegToRad);
        const internal::PositionModel m = internal::BuildPositionModel(c, s0, h, frame);
        ASSERT_GT(m.max_dsin, 0.0);
        ASSERT_GT(m.max_dh_m, 0.0);
        for (int i = 0; i < 40; ++i) {
          // Corners of the box first, then random points inside it.
          const double ds = i < 4 ? ((i & 1) ? 1 : -1) * m.max_dsin : u(rng) * m.max_dsin;
          const double dh = i < 4 ? ((i & 2) ? 1 : -1) * m.max_dh_m : u(rng) * m.max_dh_m;
          ASSERT_TRUE(m.Contains(ds, dh));
          const double lat = std::asin(s0 + ds), hh = h + dh;
          const earth::Radii r = earth::RadiiOfCurvature(kWgs, lat);
          const double q = 1.0 / (r.R_prime_vertical_m + hh);
          const double q_M = 1.0 / (r.R_meridian_m + hh);
          const double cos2 = std::cos(lat) * std::cos(lat);
          worst_q = std::max(worst_q, std::abs(m.inv_RN_h.At(ds, dh) - q) / q);
          worst_q_const = std::max(worst_q_const, std::abs(m.inv_RN_h.v - q) / q);
          worst_delta = std::max(worst_delta, std::abs(m.delta.At(ds, dh) * cos2 - (q_M - q)) / q);
          if (!frame.is_wander_azimuth()) {
            worst_tan = std::max(worst_tan, std::abs(m.tan_lat_inv_RN_h.At(ds, dh) - std::tan(lat) * q) / q);
          } else {
            EXPECT_EQ(m.tan_lat_inv_RN_h.At(ds, dh), 0.0);
          }
          const double g = m.gamma0_mps2.At(ds, 0.0) * internal::HeightGravityFactor(c, (s0 + ds) * (s0 + ds), hh);
          const double g_ref = earth::NormalGravity_mps2(kWgs, lat, hh);
          worst_g = std::max(worst_g, std::abs(g - g_ref) / g_ref);
        }
      }
    }
  }
  std::printf("position model max relative error: 1/(R_N+h) %.2g, delta %.2g, tan %.2g, g %.2g "
              "(zeroth order alone: %.2g)\n",
              worst_q, worst_delta, worst_tan, worst_g, worst_q_const);
  // The remainder bounds of docs sec. 3.1 (< 3e-14, tan < 1e-11 up to 80 deg), plus rounding
  // of the reference functions (asin, sqrt: a few 1e-16).
  EXPECT_LT(worst_q, 5e-14);
  EXPECT_LT(worst_delta, 5e-15);
  EXPECT_LT(worst_tan, 2e-11);
  EXPECT_LT(worst_g, 1e-14);
  EXPECT_GT(worst_q_const, 1e3 * worst_q);  // the first-order terms matter
}

struct Diff {
  double pos_m = 0, vel_mps = 0, att_rad = 0;
};
Diff Compare(const NavState& a, const NavState& b) {
  const earth::Radii r = earth::RadiiOfCurvature(kWgs, b.lat_rad);
  const double dn = (a.lat_rad - b.lat_rad) * (r.R_meridian_m + b.h_m);
  const double de = std::remainder(a.lon_rad - b.lon_rad, 2 * kPi) * (r.R_prime_vertical_m + b.h_m) *
                    std::cos(b.lat_rad);
  Diff d;
  d.pos_m = std::sqrt(dn * dn + de * de + (a.h_m - b.h_m) * (a.h_m - b.h_m));
  d.vel_mps = (a.v_n_mps - b.v_n_mps).norm();
  d.att_rad = RotationVectorFromQuat(a.q_n_b.conjugate() * b.q_n_b).norm();
  return d;
}

// Aircraft-like motion at 100 Hz for 5 minutes: 150 m/s, climbing at 20 m/s,
// body rates from 1e-4 to 12 rad/s (all series tiers and the sin/cos path),
// gaps in the sampling, at 10, 55.75 and 75 deg latitude, both frames, both
// methods. The optimized and the reference mechanization must agree to rounding.
TEST(Mechanization, OptimizedUpdateMatchesDirectImplementation) {
  Diff worst;
  for (double lat_deg : {10.0, 55.75, 75.0}) {
    for (IntegrationMethod method : {IntegrationMethod::kFirstOrder, IntegrationMethod::kTwoSampleConingSculling}) {
      for (NavFrame frame : {NavFrame::Enu(), NavFrame::WanderAzimuth()}) {
        const Quat q0(R_n_b_FromEuler({.heading_rad = 0.8, .pitch_rad = 0.13, .roll_rad = 0.05}));
        NavState s0;
        s0.lat_rad = lat_deg * kDegToRad;
        s0.lon_rad = 37.6 * kDegToRad;
        s0.h_m = 500.0;
        s0.q_n_b = q0;
        s0.v_n_mps = Vec3(150.0 * std::sin(0.8), 150.0 * std::cos(0.8), 20.0);
        Mechanization opt(kWgs, method, frame);
        test::ReferenceMechanization ref(kWgs, method, frame);
        const double alpha0 = frame.is_wander_azimuth() ? 0.4 : 0.0;
        opt.Reset(s0, alpha0);
        ref.Reset(s0, alpha0);
        std::mt19937_64 rng(11);
        std::normal_distribution<double> nd;
        const Mat3 R_b_n = q0.toRotationMatrix().transpose();
        TimeNs t_ns = 0;
        for (int k = 1; k <= 30000; ++k) {
          ImuIncrement inc;
          inc.dt_s = (k % 5000 == 0) ? 0.05 : 0.01;  // occasional gap
          t_ns += static_cast<TimeNs>(std::llround(inc.dt_s * 1e9));
          inc.t_ns = t_ns;
          // Rotation per step from 1e-6 to 0.12 rad, sweeping all exp() branches.
          const double rate = std::pow(10.0, -4.0 + 5.1 * (0.5 + 0.5 * std::sin(k * 2e-3)));
          inc.dtheta_b_rad = Vec3(rate * 0.3 + 1e-5 * nd(rng), 1e-4 * nd(rng), rate) * inc.dt_s;
          // Thrust roughly balancing gravity plus manoeuvre noise, so the trajectory stays sane.
          inc.dv_b_mps = (-(R_b_n * earth::Gravity_n(kWgs, s0.lat_rad, 0.0)) + Vec3(0.5 * nd(rng), 0.5 * nd(rng), 0.0)) *
                         inc.dt_s;
          opt.Update(inc);
          ref.Update(inc);
          if (k % 1000 == 0) {
            const Diff d = Compare(opt.state(), ref.State());
            worst.pos_m = std::max(worst.pos_m, d.pos_m);
            worst.vel_mps = std::max(worst.vel_mps, d.vel_mps);
            worst.att_rad = std::max(worst.att_rad, d.att_rad);
          }
        }
        EXPECT_GT(std::abs(opt.state().h_m - s0.h_m), 1000.0);  // it climbed (and drifted)
      }
    }
  }
  std::printf("optimized vs reference over 5 min at 150 m/s: max pos %.3g m, vel %.3g m/s, att %.3g rad\n",
              worst.pos_m, worst.vel_mps, worst.att_rad);
  EXPECT_LT(worst.pos_m, 1e-5);
  EXPECT_LT(worst.vel_mps, 1e-7);
  EXPECT_LT(worst.att_rad, 1e-11);
}

}  // namespace
}  // namespace sinsid::ins
