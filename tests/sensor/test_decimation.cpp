// Decimation raw rate -> navigation rate with coning and sculling terms formed
// at the raw rate (PP §6): analytic classical coning + an oscillating specific
// force give the true attitude and velocity in closed form.
#include <gtest/gtest.h>

#include <cmath>

#include "sensor/sensor_test_util.hpp"

namespace sinsid::sensor {
namespace {

// Classical coning: q_r_b(t) = [cos(th/2), sin(th/2) cos(W t), sin(th/2) sin(W t), 0]
// (r: non-rotating reference frame), body rate
// omega_b = (-W sin th sin Wt, W sin th cos Wt, -2 W sin^2(th/2)).
struct Coning {
  double theta = 1.0 * kDegToRad;
  double W = 2.0 * kPi * 5.0;
  // Specific force in r: f_r = (B sin(W t + psi), B cos(W t), g0).
  double B = 5.0, psi = 0.3, g0 = 9.8;

  Quat q_r_b(double t) const {
    const double s = std::sin(0.5 * theta);
    return Quat(std::cos(0.5 * theta), s * std::cos(W * t), s * std::sin(W * t), 0.0);
  }
  Vec3 omega_b(double t) const {
    return {-W * std::sin(theta) * std::sin(W * t), W * std::sin(theta) * std::cos(W * t),
            -2.0 * W * std::pow(std::sin(0.5 * theta), 2)};
  }
  Vec3 f_r(double t) const { return {B * std::sin(W * t + psi), B * std::cos(W * t), g0}; }
  Vec3 f_b(double t) const { return q_r_b(t).conjugate() * f_r(t); }
  /// Exact integral of omega_b over [t1, t2].
  Vec3 dtheta(double t1, double t2) const {
    return {std::sin(theta) * (std::cos(W * t2) - std::cos(W * t1)),
            std::sin(theta) * (std::sin(W * t2) - std::sin(W * t1)),
            -2.0 * W * std::pow(std::sin(0.5 * theta), 2) * (t2 - t1)};
  }
  /// Integral of f_b over [t1, t2], 5-point Gauss-Legendre (error ~ (W h)^10).
  Vec3 dv(double t1, double t2) const {
    static constexpr double x[5] = {0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                    0.9061798459386640};
    static constexpr double w[5] = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                    0.2369268850561891, 0.2369268850561891};
    const double m = 0.5 * (t1 + t2), h = 0.5 * (t2 - t1);
    Vec3 s = Vec3::Zero();
    for (int i = 0; i < 5; ++i) s += w[i] * f_b(m + h * x[i]);
    return h * s;
  }
  Vec3 v_r(double T) const {  // integral of f_r over [0, T]
    return {B * (std::cos(psi) - std::cos(W * T + psi)) / W, B * std::sin(W * T) / W, g0 * T};
  }
};

struct Errors {
  double attitude_rad = 0.0;
  double velocity_mps = 0.0;
};

double AngleBetween(const Quat& a, const Quat& b) { return RotationVectorFromQuat(a.conjugate() * b).norm(); }

/// First-order update with the emitted increments: q <- q exp(phi), v <- v + R(q_prev) dv.
Errors IntegrateDecimated(const Coning& cn, ConingSculling method, bool rate_samples, double T_s) {
  PrimaryProcessingConfig c;
  c.robust_filter_enabled = false;  // noise-free analytic data: test the decimation only
  c.decimation.coning_sculling = method;
  ImuStreamInfo s;
  s.raw_rate_hz = 1000.0;
  if (!rate_samples) {
    s.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
    s.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
  }
  auto p = PrimaryProcessor::Create(c, s, {});
  EXPECT_TRUE(p.ok());
  Quat q = cn.q_r_b(0.0);
  Vec3 v = Vec3::Zero();
  const int n = static_cast<int>(std::llround(T_s * 1000.0));
  NavIncrement inc;
  for (int i = 0; i <= n; ++i) {
    io::ImuRecord r;
    r.t_ns = static_cast<TimeNs>(i) * 1'000'000;
    const double t = i * 1e-3;
    const Vec3 w = rate_samples ? cn.omega_b(t) : (i ? cn.dtheta(t - 1e-3, t) : Vec3::Zero());
    const Vec3 f = rate_samples ? cn.f_b(t) : (i ? cn.dv(t - 1e-3, t) : Vec3::Zero());
    for (int k = 0; k < 3; ++k) {
      r.gyro[k] = w(k);
      r.accel[k] = f(k);
    }
    if (p->Push(r, nullptr, 0, &inc)) {
      v += q * inc.increment.dv_b_mps;
      q = (q * QuatFromRotationVector(inc.increment.dtheta_b_rad)).normalized();
    }
  }
  return {AngleBetween(cn.q_r_b(T_s), q), (cn.v_r(T_s) - v).norm()};
}

/// Reference: first-order update at the raw rate with exact raw increments.
Errors IntegrateRaw(const Coning& cn, double T_s) {
  Quat q = cn.q_r_b(0.0);
  Vec3 v = Vec3::Zero();
  const int n = static_cast<int>(std::llround(T_s * 1000.0));
  for (int i = 1; i <= n; ++i) {
    const double t = i * 1e-3;
    const Vec3 dth = cn.dtheta(t - 1e-3, t), dv = cn.dv(t - 1e-3, t);
    v += q * (dv + 0.5 * dth.cross(dv));
    q = (q * QuatFromRotationVector(dth)).normalized();
  }
  return {AngleBetween(cn.q_r_b(T_s), q), (cn.v_r(T_s) - v).norm()};
}

TEST(Decimation, ConingSculling_ReproducesAnalyticMotionFromIncrements) {
  const Coning cn;
  const double T = 20.0;
  const Errors naive = IntegrateDecimated(cn, ConingSculling::kNone, false, T);
  const Errors multi = IntegrateDecimated(cn, ConingSculling::kMultiSample, false, T);
  const Errors savage = IntegrateDecimated(cn, ConingSculling::kMultiSamplePrevious, false, T);
  const Errors raw = IntegrateRaw(cn, T);
  std::cout << "coning 1 deg, 5 Hz, 20 s, 1 kHz -> 100 Hz: attitude error (rad) naive " << naive.attitude_rad
            << ", multi " << multi.attitude_rad << ", multi+1/6 " << savage.attitude_rad << ", raw-rate 1st order "
            << raw.attitude_rad << "\n  velocity error (m/s) naive " << naive.velocity_mps << ", multi "
            << multi.velocity_mps << ", multi+1/6 " << savage.velocity_mps << ", raw-rate " << raw.velocity_mps
            << "\n";
  // The true drift-free motion: naive summing at 100 Hz drifts visibly.
  EXPECT_GT(naive.attitude_rad, 5e-4);
  EXPECT_LT(multi.attitude_rad, naive.attitude_rad / 20.0);
  EXPECT_LT(savage.attitude_rad, naive.attitude_rad / 100.0);
  // Decimated increments keep the raw-rate information: as good as integrating at 1 kHz.
  EXPECT_LT(savage.attitude_rad, 2.0 * raw.attitude_rad + 1e-7);
  EXPECT_LT(savage.attitude_rad, multi.attitude_rad);
  EXPECT_LT(multi.velocity_mps, naive.velocity_mps / 20.0);
  EXPECT_LT(savage.velocity_mps, naive.velocity_mps / 20.0);
  EXPECT_LT(savage.velocity_mps, 2.0 * raw.velocity_mps + 1e-6);
}

TEST(Decimation, ConingFromRateSamplesTrapezoid) {
  const Coning cn;
  const Errors naive = IntegrateDecimated(cn, ConingSculling::kNone, true, 10.0);
  const Errors savage = IntegrateDecimated(cn, ConingSculling::kMultiSamplePrevious, true, 10.0);
  std::cout << "rate samples: attitude error naive " << naive.attitude_rad << ", multi+1/6 " << savage.attitude_rad
            << "; velocity naive " << naive.velocity_mps << ", multi+1/6 " << savage.velocity_mps << "\n";
  EXPECT_LT(savage.attitude_rad, naive.attitude_rad / 5.0);
  EXPECT_LT(savage.velocity_mps, naive.velocity_mps / 5.0);
}

TEST(Decimation, IntervalBookkeepingAndFlush) {
  PrimaryProcessingConfig c;
  ImuStreamInfo s;
  s.raw_rate_hz = 1000.0;
  s.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
  s.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
  auto p = PrimaryProcessor::Create(c, s, {});
  ASSERT_TRUE(p.ok());
  test::SyntheticSpec spec;
  spec.n = 1055;
  auto imu = test::MakeSynthetic(spec);
  Vec3 sum_th = Vec3::Zero(), sum_v = Vec3::Zero();
  for (size_t i = 0; i < imu.records.size(); ++i) {
    auto& r = imu.records[i];
    for (int k = 0; k < 3; ++k) {
      r.gyro[k] *= 1e-3;  // increments of the synthetic rates
      r.accel[k] *= 1e-3;
    }
    if (i > 0) {
      sum_th += Vec3(r.gyro[0], r.gyro[1], r.gyro[2]);
      sum_v += Vec3(r.accel[0], r.accel[1], r.accel[2]);
    }
  }
  std::vector<NavIncrement> out;
  NavIncrement inc;
  for (const auto& r : imu.records)
    if (p->Push(r, nullptr, 0, &inc)) out.push_back(inc);
  ASSERT_EQ(out.size(), 105u);  // 1054 raw intervals -> 105 full + 4 left
  for (size_t m = 0; m < out.size(); ++m) {
    EXPECT_EQ(out[m].increment.t_ns, imu.records[10 * (m + 1)].t_ns);
    EXPECT_NEAR(out[m].increment.dt_s, 0.01, 1e-12);
    EXPECT_EQ(out[m].raw_samples, 10u);
  }
  ASSERT_TRUE(p->Flush(&inc));
  EXPECT_EQ(inc.raw_samples, 4u);
  EXPECT_NEAR(inc.increment.dt_s, 0.004, 1e-12);
  EXPECT_FALSE(p->Flush(&inc));
  out.push_back(inc);
  Vec3 got_th = Vec3::Zero(), got_v = Vec3::Zero();
  for (const auto& o : out) {
    got_th += o.sum_dtheta_b_rad;
    got_v += o.sum_dv_b_mps;
    // The compensated increment is the sum plus the documented terms.
    EXPECT_LT((o.increment.dtheta_b_rad - o.sum_dtheta_b_rad - o.coning_b_rad).norm(), 1e-18);
    EXPECT_LT((o.increment.dv_b_mps - o.sum_dv_b_mps - o.rotation_b_mps - o.sculling_b_mps).norm(), 1e-15);
  }
  EXPECT_LT((got_th - sum_th).norm(), 1e-15);
  EXPECT_LT((got_v - sum_v).norm(), 1e-13);
}

TEST(Decimation, MountingRotationApplied) {
  PrimaryProcessingConfig c;
  c.robust_filter_enabled = false;
  ImuStreamInfo s;
  s.raw_rate_hz = 100.0;
  s.q_b_s = Quat(Eigen::AngleAxisd(0.5 * kPi, Vec3::UnitZ()));  // sensor x -> body y
  c.decimation.nav_rate_hz = 10.0;
  auto p = PrimaryProcessor::Create(c, s, {});
  ASSERT_TRUE(p.ok());
  NavIncrement inc;
  bool got = false;
  for (int i = 0; i <= 10; ++i) {
    io::ImuRecord r;
    r.t_ns = i * 10'000'000LL;
    r.gyro[0] = 0.1;
    r.accel[2] = -9.8;
    r.accel[0] = 1.0;
    got = p->Push(r, nullptr, 0, &inc);
  }
  ASSERT_TRUE(got);
  EXPECT_LT((inc.sum_dtheta_b_rad - Vec3(0.0, 0.01, 0.0)).norm(), 1e-15);
  EXPECT_LT((inc.sum_dv_b_mps - Vec3(0.0, 0.1, -0.98)).norm(), 1e-14);
}

}  // namespace
}  // namespace sinsid::sensor
