// Calibration compensation inside the primary processing: round trip of the
// lead's forward model (bias, scale factor, full misalignment, thermal
// polynomials) with temperatures varying along the run, per-axis
// temperatures, the update threshold, and the off switch.
#include <gtest/gtest.h>

#include <cmath>

#include "sensor/sensor_test_util.hpp"

namespace sinsid::sensor {
namespace {

ImuCalibration TestCalibration() {
  ImuCalibration c;
  auto& g = c.gyro;
  g.bias = Vec3(10.0, -5.0, 3.0) * kDegPerHToRadPerS;
  g.scale_factor = Vec3(300e-6, -150e-6, 80e-6);
  g.misalignment << 0, 40, -25, 15, 0, 30, -60, 10, 0;
  g.misalignment *= kArcsecToRad;
  g.reference_temperature_degC = 25.0;
  g.bias_thermal = {Vec3(0.05, -0.02, 0.01) * kDegPerHToRadPerS, Vec3(1e-3, 2e-3, -1e-3) * kDegPerHToRadPerS};
  g.scale_thermal = {Vec3(2e-6, -1e-6, 3e-6)};
  auto& a = c.accel;
  a.bias = Vec3(500.0, -300.0, 1000.0) * kUgToMps2;
  a.scale_factor = Vec3(-200e-6, 100e-6, 400e-6);
  a.misalignment << 0, -20, 35, 50, 0, -15, 5, 25, 0;
  a.misalignment *= kArcsecToRad;
  a.reference_temperature_degC = 20.0;
  a.bias_thermal = {Vec3(5.0, -3.0, 2.0) * kUgToMps2};
  a.scale_thermal = {Vec3(-1e-6, 2e-6, 1e-6), Vec3(1e-8, 0.0, -2e-8)};
  return c;
}

struct Truth {
  std::vector<Vec3> omega_s, f_s;
};

// Rate data, rectangular integration: the plain sums are sums of A (y - b) dt,
// so compensation can be checked to rounding.
void RunRoundTrip(const ImuCalibration& cal, double threshold_degC, bool per_axis_T, double* max_err_th,
                  double* max_err_v) {
  const int n = 20001;
  const Quat q_b_s(Eigen::AngleAxisd(0.3, Vec3(1.0, 2.0, -0.5).normalized()));
  std::vector<io::ImuRecord> recs(n);
  std::vector<io::ImuTemperature> temps(n);
  Truth truth;
  for (int i = 0; i < n; ++i) {
    const double t = i * 1e-3;
    const Vec3 w(0.2 * std::sin(1.3 * t), -0.1 + 0.05 * std::cos(0.7 * t), 0.3 * std::sin(0.4 * t + 1.0));
    const Vec3 f(1.0 * std::sin(0.9 * t), -0.5 * std::cos(1.1 * t), -9.8 + 0.3 * std::sin(2.0 * t));
    truth.omega_s.push_back(w);
    truth.f_s.push_back(f);
    auto& tp = temps[i];
    for (int k = 0; k < 3; ++k) {
      // 10 -> 40 degC ramp over the run; per-axis offsets optionally.
      const double T = 10.0 + 30.0 * t / 20.0 + (per_axis_T ? 2.0 * k : 0.0);
      tp.gyro_degC[k] = static_cast<float>(T);
      tp.accel_degC[k] = static_cast<float>(T + 1.0);
    }
    // Forward model per axis row i at its own temperature T_i (PP §2).
    Vec3 yg, ya;
    for (int k = 0; k < 3; ++k) {
      yg(k) = cal.gyro.Apply(w, tp.gyro_degC[k])(k);
      ya(k) = cal.accel.Apply(f, tp.accel_degC[k])(k);
    }
    recs[i].t_ns = static_cast<TimeNs>(i) * 1'000'000;
    for (int k = 0; k < 3; ++k) {
      recs[i].gyro[k] = yg(k);
      recs[i].accel[k] = ya(k);
    }
  }
  PrimaryProcessingConfig c;
  c.robust_filter_enabled = false;
  c.decimation.rate_integration = RateIntegration::kRectangular;
  c.calibration.temperature_update_threshold_degC = threshold_degC;
  ImuStreamInfo s;
  s.raw_rate_hz = 1000.0;
  s.q_b_s = q_b_s;
  auto p = PrimaryProcessor::Create(c, s, cal);
  ASSERT_TRUE(p.ok());
  NavIncrement inc;
  Vec3 th_true = Vec3::Zero(), v_true = Vec3::Zero();
  *max_err_th = *max_err_v = 0.0;
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      th_true += q_b_s * truth.omega_s[i] * 1e-3;
      v_true += q_b_s * truth.f_s[i] * 1e-3;
    }
    if (p->Push(recs[i], &temps[i], 0, &inc)) {
      *max_err_th = std::max(*max_err_th, (inc.sum_dtheta_b_rad - th_true).norm());
      *max_err_v = std::max(*max_err_v, (inc.sum_dv_b_mps - v_true).norm());
      th_true.setZero();
      v_true.setZero();
    }
  }
}

TEST(Compensation, RoundTripWithThermalTermsIsExact) {
  double eth, ev;
  RunRoundTrip(TestCalibration(), 0.0, false, &eth, &ev);
  EXPECT_LT(eth, 1e-15);  // per 10 ms interval, ~3e-3 rad
  EXPECT_LT(ev, 1e-14);
  RunRoundTrip(TestCalibration(), 0.0, true, &eth, &ev);
  EXPECT_LT(eth, 1e-15);
  EXPECT_LT(ev, 1e-14);
}

TEST(Compensation, TemperatureThresholdBoundsTheError) {
  const auto cal = TestCalibration();
  double eth, ev;
  RunRoundTrip(cal, 0.5, true, &eth, &ev);
  // Bound: |db/dT| dT + |dsf/dT| dT |x|, over one 10 ms interval.
  const double dT = 0.5 + 0.002;  // + float rounding of the stored temperature
  const double dbg = (0.05 + 2 * 1e-3 * 25.0) * kDegPerHToRadPerS, dsfg = 3e-6;
  const double dba = 5.0 * kUgToMps2, dsfa = 2e-6 + 2 * 2e-8 * 25.0;
  EXPECT_LT(eth, 1e-2 * std::sqrt(3.0) * dT * (dbg + dsfg * 0.4));
  EXPECT_LT(ev, 1e-2 * std::sqrt(3.0) * dT * (dba + dsfa * 11.0));
  EXPECT_GT(eth, 1e-16);  // the approximation is really there
  double eth0, ev0;
  RunRoundTrip(cal, 0.0, true, &eth0, &ev0);
  EXPECT_LT(eth0, eth);
}

TEST(Compensation, DisabledPassesRotatedMeasurements) {
  const auto cal = TestCalibration();
  PrimaryProcessingConfig c;
  c.robust_filter_enabled = false;
  c.calibration.enabled = false;
  c.decimation.rate_integration = RateIntegration::kRectangular;
  ImuStreamInfo s;
  s.raw_rate_hz = 1000.0;
  auto p = PrimaryProcessor::Create(c, s, cal);
  ASSERT_TRUE(p.ok());
  NavIncrement inc;
  bool got = false;
  for (int i = 0; i <= 10; ++i) {
    io::ImuRecord r;
    r.t_ns = i * 1'000'000LL;
    r.gyro[1] = 0.2;
    got = p->Push(r, nullptr, 0, &inc);
  }
  ASSERT_TRUE(got);
  EXPECT_LT((inc.sum_dtheta_b_rad - Vec3(0.0, 0.002, 0.0)).norm(), 1e-16);
  // Enabled: the measured 0.2 rad/s on y is compensated (bias and K^-1).
  c.calibration.enabled = true;
  auto q = PrimaryProcessor::Create(c, s, cal);
  for (int i = 0; i <= 10; ++i) {
    io::ImuRecord r;
    r.t_ns = i * 1'000'000LL;
    r.gyro[1] = 0.2;
    got = q->Push(r, nullptr, 0, &inc);
  }
  const Vec3 expect = cal.gyro.Compensate(Vec3(0.0, 0.2, 0.0), 25.0) * 0.01;
  EXPECT_LT((inc.sum_dtheta_b_rad - expect).norm(), 1e-15);
}

}  // namespace
}  // namespace sinsid::sensor
