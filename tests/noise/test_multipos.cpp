// Multi-position static calibration on simulated data with a known truth:
// a sensor with known accelerometer K_a (upper triangular: imu_tk's frame
// convention), b_a and gyro K_g (general), b_g is rotated through 16 static
// attitudes (15 rotations about random body axes at up to ~2.9 rad/s), the
// model y = K x + b + white noise is applied and the result is quantised to
// 16-bit-style counts. CalibrateMultiPosition must recover the truth within
// tolerances derived from the noise level: 5 sigma of the Cramer-Rao bound
// sigma^2 (J^T J)^-1 of the same cost (J computed here from the noise-free
// truth with an independent integrator), plus the known systematic term
// (the gyro bias is taken from the initial static interval).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "sinsid/noise/multipos_calibration.hpp"

using namespace sinsid;
using namespace sinsid::noise;

namespace {

constexpr double kG = 9.81744;         // MultiPosOptions default gravity
constexpr double kSigmaAcc = 0.01;     // m/s^2 per sample
constexpr double kSigmaGyro = 0.003;   // rad/s per sample
constexpr double kOffset = 32768.0;    // counts
constexpr double kInitBias_s = 9.0;    // initial static interval used for the gyro bias (of 10 s)

// Samples the gyro bias is averaged over (the library's rule, imu_tk's).
size_t NumBiasSamples(const std::vector<double>& t_s) { return InitialIntervalSize(t_s, kInitBias_s); }

struct Truth {
  Mat3 Ka, Kg;  // y = K x + b (SI)
  Vec3 ba, bg;
  Vec3 cps_a, cps_g;  // counts per SI
};

Truth MakeTruth() {
  Truth t;
  t.Ka << 1.004, 0.003, -0.009, 0.0, 0.994, 0.020, 0.0, 0.0, 1.003;
  t.Kg << 1.010, 0.006, 0.001, 0.008, 0.995, -0.050, 0.025, -0.0025, 1.008;
  t.ba = Vec3(0.30, -0.20, 0.50);
  t.bg = Vec3(0.002, -0.06, -0.05);
  t.cps_a = Vec3(414.5, 412.0, 414.6);
  t.cps_g = Vec3(4778.0, 4764.0, 4774.0);
  return t;
}

struct Sim {
  TriadSeries acc, gyr;
  std::vector<Vec3> f_b, w_b;    // true specific force / rate per sample (body = sensor frame)
  std::vector<double> angle_rad; // rotation angle of each motion
  double dt_s = 0.01, init_s = 10.0;
};

// 10 s static, then 15 x (1.5 s rotation about a fixed body axis with the
// rate profile theta (1 - cos(2 pi tau / T)) / T, 3 s static), 100 Hz with
// +-0.4 ms time-stamp jitter.
Sim Simulate(const Truth& tr, uint64_t seed) {
  Sim s;
  const double T_m = 1.5, T_s = 3.0;
  const int n_motion = 15;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  std::vector<Vec3> axis;
  std::vector<Mat3> R_w_b{Mat3::Identity()};  // pose attitudes
  for (int j = 0; j < n_motion; ++j) {
    axis.push_back(Vec3(nd(rng), nd(rng), nd(rng)).normalized());
    s.angle_rad.push_back(1.2 + 1.0 * ud(rng));
    R_w_b.push_back(R_w_b.back() * Eigen::AngleAxisd(s.angle_rad.back(), axis.back()).toRotationMatrix());
  }
  const double t_end = s.init_s + n_motion * (T_m + T_s);
  const Vec3 f_w(0.0, 0.0, kG);  // specific force at rest, world z up
  for (size_t k = 0;; ++k) {
    const double t = 0.02 + s.dt_s * static_cast<double>(k) + 0.0004 * (2.0 * ud(rng) - 1.0);
    if (t > t_end) break;
    Mat3 R = R_w_b[0];
    Vec3 w = Vec3::Zero();
    if (t >= s.init_s) {
      const int j = static_cast<int>((t - s.init_s) / (T_m + T_s));
      const double tau = t - s.init_s - j * (T_m + T_s);
      R = R_w_b[static_cast<size_t>(j)];
      if (tau < T_m) {
        const double th = s.angle_rad[static_cast<size_t>(j)], c = 2.0 * kPi / T_m;
        const double frac = tau / T_m - std::sin(c * tau) / (2.0 * kPi);
        R = R * Eigen::AngleAxisd(th * frac, axis[static_cast<size_t>(j)]).toRotationMatrix();
        w = axis[static_cast<size_t>(j)] * (th * (1.0 - std::cos(c * tau)) / T_m);
      } else {
        R = R_w_b[static_cast<size_t>(j) + 1];
      }
    }
    const Vec3 f = R.transpose() * f_w;
    const Vec3 ya = tr.Ka * f + tr.ba + kSigmaAcc * Vec3(nd(rng), nd(rng), nd(rng));
    const Vec3 yg = tr.Kg * w + tr.bg + kSigmaGyro * Vec3(nd(rng), nd(rng), nd(rng));
    s.f_b.push_back(f);
    s.w_b.push_back(w);
    s.acc.t_s.push_back(t);
    s.gyr.t_s.push_back(t);
    s.acc.xyz.push_back((tr.cps_a.cwiseProduct(ya) + Vec3::Constant(kOffset)).array().round().matrix());
    s.gyr.xyz.push_back((tr.cps_g.cwiseProduct(yg) + Vec3::Constant(kOffset)).array().round().matrix());
  }
  s.acc.source = "sim_acc";
  s.gyr.source = "sim_gyro";
  return s;
}

MultiPosOptions Options(GyroCostDefinition def, PoseSampleSelection sel) {
  MultiPosOptions o;
  o.init_static_duration_s = kInitBias_s;
  o.acc_raw.offset_counts = Vec3::Constant(kOffset);
  o.acc_raw.counts_per_si = Vec3::Zero();             // ellipsoid start
  o.gyro_raw.offset_counts = Vec3::Constant(kOffset);
  o.gyro_raw.counts_per_si = Vec3::Constant(4700.0);  // nominal, 1.3-1.6 % off
  o.gyro_cost = def;
  o.acc_selection = sel;
  return o;
}

// A triad result re-expressed in the truth's raw conversion (cps_true, kOffset):
// y_t = D y_used + c with D = diag(cps_used / cps_true), c = (o_used - o_true) / cps_true.
void ToTruthConversion(const sensor::TriadCalibration& c, const RawCountsConversion& used, const Vec3& cps_true,
                       Mat3* K, Vec3* b) {
  const Vec3 D = used.counts_per_si.cwiseQuotient(cps_true);
  *K = D.asDiagonal() * c.K(c.reference_temperature_degC);
  *b = D.cwiseProduct(c.bias) + (used.offset_counts - Vec3::Constant(kOffset)).cwiseQuotient(cps_true);
}

// Rotation over [k0, k1] from rates w (trapezoid + exact exponential; the
// library's imu_tk mode uses RK4, so this is an independent integrator).
Mat3 Integrate(const std::vector<Vec3>& w, const std::vector<double>& t, size_t k0, size_t k1) {
  Mat3 R = Mat3::Identity();
  for (size_t k = k0; k < k1; ++k) {
    const Vec3 phi = 0.5 * (w[k] + w[k + 1]) * (t[k + 1] - t[k]);
    if (phi.norm() > 0.0) R = R * Eigen::AngleAxisd(phi.norm(), phi.normalized()).toRotationMatrix();
  }
  return R;
}

struct Bounds {
  Eigen::Matrix<double, 9, 1> sd_acc;   // A00 A01 A02 A11 A12 A22 b0 b1 b2 (compensation A = K^-1)
  Eigen::Matrix<double, 9, 1> sd_gyro;  // G row-major (G = K^-1)
  double expected_acc_cost = 0.0, expected_gyro_cost = 0.0;
  double gyro_systematic = 0.0;         // bias-error rotation / rotation angle
};

// Cramer-Rao bounds of the two costs at the truth, for the samples and
// pairs the calibration actually used.
Bounds Crb(const Sim& s, const Truth& tr, const MultiPosResult& r) {
  Bounds out;
  const double sig_a2 = kSigmaAcc * kSigmaAcc + 1.0 / (12.0 * tr.cps_a.squaredNorm() / 3.0);
  const double sig_g2 = kSigmaGyro * kSigmaGyro + 1.0 / (12.0 * tr.cps_g.squaredNorm() / 3.0);
  // Accelerometer: r = g - |A (y - b)|, y - b = K_a f.
  const Mat3 A = tr.Ka.inverse();
  Eigen::Matrix<double, 9, 9> F = Eigen::Matrix<double, 9, 9>::Zero();
  size_t n_acc = 0;
  for (const StaticInterval& iv : r.selected)
    for (size_t k = iv.begin; k < iv.end; ++k, ++n_acc) {
      const Vec3 x = tr.Ka * s.f_b[k], u = (A * x).normalized();
      Eigen::Matrix<double, 9, 1> j;
      j << -u[0] * x[0], -u[0] * x[1], -u[0] * x[2], -u[1] * x[1], -u[1] * x[2], -u[2] * x[2], (u.transpose() * A).transpose();
      F += j * j.transpose();
    }
  out.sd_acc = (sig_a2 * F.inverse()).diagonal().cwiseSqrt();
  out.expected_acc_cost = 0.5 * sig_a2 * static_cast<double>(n_acc - 9);
  // Gyro: r = R(G)^T g_i - g_{i+1}; J by central differences in G.
  std::vector<Vec3> y0(s.w_b.size());
  for (size_t k = 0; k < y0.size(); ++k) y0[k] = tr.Kg * s.w_b[k];  // noise-free, bias removed
  const Mat3 G0 = tr.Kg.inverse();
  Eigen::Matrix<double, 9, 9> Fg = Eigen::Matrix<double, 9, 9>::Zero();
  double span_sum = 0.0, angle_sum = 0.0;
  for (const GyroPair& p : r.gyro_pairs) {
    const Vec3 g0 = s.f_b[(p.dir0.begin + p.dir0.end) / 2].normalized(), g1 = s.f_b[(p.dir1.begin + p.dir1.end) / 2].normalized();
    auto residual = [&](const Mat3& G) {
      std::vector<Vec3> w(p.k1 + 1);
      for (size_t k = p.k0; k <= p.k1; ++k) w[k] = G * y0[k];
      return Vec3(Integrate(w, s.gyr.t_s, p.k0, p.k1).transpose() * g0 - g1);
    };
    Eigen::Matrix<double, 3, 9> J;
    for (int e = 0; e < 9; ++e) {
      Mat3 Gp = G0, Gm = G0;
      Gp(e / 3, e % 3) += 1e-6;
      Gm(e / 3, e % 3) -= 1e-6;
      J.col(e) = (residual(Gp) - residual(Gm)) / 2e-6;
    }
    const double span = s.gyr.t_s[p.k1] - s.gyr.t_s[p.k0];
    // Integrated white rate noise + noise of the two mean directions.
    const double s2 = sig_g2 * s.dt_s * span +
                      sig_a2 / (kG * kG) * (1.0 / static_cast<double>(p.dir0.size()) + 1.0 / static_cast<double>(p.dir1.size()));
    Fg += J.transpose() * J / s2;
    out.expected_gyro_cost += 0.5 * 2.0 * s2;  // two components perpendicular to g
    span_sum += span;
    angle_sum += std::acos(std::clamp(g0.dot(g1), -1.0, 1.0)) + 1e-9;
  }
  out.sd_gyro = Fg.inverse().diagonal().cwiseSqrt();
  // Bias error of the initial mean times the integration span, over the rotation.
  const double n_pairs = static_cast<double>(r.gyro_pairs.size());
  out.gyro_systematic = std::sqrt(sig_g2 / static_cast<double>(NumBiasSamples(s.gyr.t_s))) * (span_sum / n_pairs) /
                        (angle_sum / n_pairs);
  return out;
}

void CheckRecovers(const Sim& s, const Truth& tr, const MultiPosResult& r, const char* label) {
  const Bounds bd = Crb(s, tr, r);
  Mat3 Ka, Kg;
  Vec3 ba, bg;
  ToTruthConversion(r.calibration.accel, r.acc_raw, tr.cps_a, &Ka, &ba);
  ToTruthConversion(r.calibration.gyro, r.gyro_raw, tr.cps_g, &Kg, &bg);
  // Accelerometer (upper triangular by construction).
  EXPECT_EQ(Ka(1, 0), 0.0);
  EXPECT_EQ(Ka(2, 0), 0.0);
  EXPECT_EQ(Ka(2, 1), 0.0);
  const Mat3 A = Ka.inverse(), A0 = tr.Ka.inverse();
  double worst_acc = 0.0, worst_gyro = 0.0;  // |error| / sd, for the log
  const int ij[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
  for (int e = 0; e < 6; ++e) {
    const int i = ij[e][0], j = ij[e][1];
    EXPECT_NEAR(A(i, j), A0(i, j), 5.0 * bd.sd_acc[e]) << label << " acc A(" << i << "," << j << ")";
    worst_acc = std::max(worst_acc, std::fabs(A(i, j) - A0(i, j)) / bd.sd_acc[e]);
  }
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(ba[i], tr.ba[i], 5.0 * bd.sd_acc[6 + i]) << label << " acc bias " << i;
  // Gyro.
  const Mat3 G = Kg.inverse(), G0 = tr.Kg.inverse();
  for (int e = 0; e < 9; ++e) {
    EXPECT_NEAR(G(e / 3, e % 3), G0(e / 3, e % 3), 5.0 * bd.sd_gyro[e] + 3.0 * bd.gyro_systematic)
        << label << " gyro G(" << e / 3 << "," << e % 3 << ")";
    worst_gyro = std::max(worst_gyro, std::fabs(G(e / 3, e % 3) - G0(e / 3, e % 3)) / bd.sd_gyro[e]);
  }
  const double n_bias = static_cast<double>(NumBiasSamples(s.gyr.t_s));
  const double sd_bg = std::sqrt((kSigmaGyro * kSigmaGyro + 1.0 / (12.0 * 4700.0 * 4700.0)) / n_bias);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(bg[i], tr.bg[i], 5.0 * sd_bg) << label << " gyro bias " << i;
  // The minimised costs match the noise level (chi-square with many dof for
  // the accelerometer; the gyro noise model is approximate: wide band).
  EXPECT_NEAR(r.acc_cost / bd.expected_acc_cost, 1.0, 0.15) << label;
  EXPECT_GT(r.gyro_cost / bd.expected_gyro_cost, 0.2) << label;
  EXPECT_LT(r.gyro_cost / bd.expected_gyro_cost, 2.5) << label;
  // The tolerances are meaningful: tighter than the errors being estimated.
  EXPECT_LT(5.0 * bd.sd_acc[4], 0.2 * std::fabs(A0(1, 2))) << label;
  EXPECT_LT(5.0 * bd.sd_gyro[5] + 3.0 * bd.gyro_systematic, 0.2 * std::fabs(G0(1, 2))) << label;
  std::printf("%s: %zu poses, multiplier %d, acc cost %.5g (expected %.5g), gyro cost %.5g (expected %.5g); "
              "5 sd: A12 %.2e, G12 %.2e; worst |error|/sd: acc %.2f, gyro %.2f\n",
              label, r.selected.size(), r.threshold_multiplier, r.acc_cost, bd.expected_acc_cost, r.gyro_cost,
              bd.expected_gyro_cost, 5.0 * bd.sd_acc[4], 5.0 * bd.sd_gyro[5] + 3.0 * bd.gyro_systematic, worst_acc, worst_gyro);
}

}  // namespace

TEST(MultiPos, RecoversKnownCalibrationImuTkCost) {
  const Truth tr = MakeTruth();
  const Sim s = Simulate(tr, 2024);
  auto r = CalibrateMultiPosition(s.acc, s.gyr, Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst));
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->selected.size(), 16u);  // initial interval + 15 poses
  EXPECT_EQ(r->gyro_pairs.size(), 15u);
  for (size_t i = 0; i < r->selected.size(); ++i) {
    EXPECT_EQ(r->selected[i].size(), 100u);
    // imu_tk takes the first samples of each interval.
    const StaticInterval& whole = i < r->gyro_pairs.size() ? r->gyro_pairs[i].dir0 : r->gyro_pairs.back().dir1;
    EXPECT_EQ(r->selected[i].begin, whole.begin);
  }
  // imu_tk's gyro pairs: whole intervals, integration over the motion only.
  for (const GyroPair& p : r->gyro_pairs) {
    EXPECT_EQ(p.k0 + 1, p.dir0.end);
    EXPECT_EQ(p.k1 + 1, p.dir1.begin);
    EXPECT_GT(p.dir0.size(), 100u);
  }
  CheckRecovers(s, tr, *r, "imu_tk cost");
  // The imu_tk-form helpers reproduce the costs of our own result (the
  // ToImuTk mapping and the cost definitions agree).
  EXPECT_NEAR(AccCostImuTk(s.acc, *r, r->acc_imutk, kG) / r->acc_cost, 1.0, 1e-6);
  EXPECT_NEAR(GyroCostImuTk(s.acc, s.gyr, *r, r->acc_imutk, r->gyro_imutk) / r->gyro_cost, 1.0, 1e-6);
}

TEST(MultiPos, RecoversKnownCalibrationSelectedWindowCost) {
  const Truth tr = MakeTruth();
  const Sim s = Simulate(tr, 77);
  auto r = CalibrateMultiPosition(s.acc, s.gyr,
                                  Options(GyroCostDefinition::kSelectedWindows, PoseSampleSelection::kCentred));
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->selected.size(), 16u);
  for (size_t i = 0; i + 1 < r->selected.size(); ++i) {
    EXPECT_EQ(r->gyro_pairs[i].dir0.begin, r->selected[i].begin);
    EXPECT_EQ(r->gyro_pairs[i].k0 + 1, r->selected[i].end);
    EXPECT_EQ(r->gyro_pairs[i].k1, r->selected[i + 1].begin);
  }
  CheckRecovers(s, tr, *r, "selected windows");
  // Same data, imu_tk's definition: shorter spans, less integrated noise.
  auto ri = CalibrateMultiPosition(s.acc, s.gyr, Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kCentred));
  ASSERT_TRUE(ri.ok());
  EXPECT_LT(ri->gyro_cost, r->gyro_cost);
}

TEST(MultiPos, ImuTkFormRoundTripAndBadInput) {
  sensor::TriadCalibration c;
  c.scale_factor = Vec3(0.01, -0.02, 0.003);
  c.misalignment << 0, 0.004, -0.001, 0.002, 0, 0.03, -0.01, 0.005, 0;
  c.bias = Vec3(0.1, -0.2, 0.3);
  RawCountsConversion raw;
  raw.counts_per_si = Vec3(414, 412, 415);
  raw.offset_counts = Vec3::Constant(kOffset);
  const ImuTkTriad t = ToImuTk(c, raw);
  // X' = T K (X - B) inverts X = s .* (K x + b) + o.
  const Vec3 x(1.0, -2.0, 9.0);
  const Vec3 X = raw.counts_per_si.cwiseProduct(c.Apply(x, 25.0)) + raw.offset_counts;
  EXPECT_LT((t.T * t.K.asDiagonal() * (X - t.B) - x).norm(), 1e-12);
  EXPECT_EQ(t.T(0, 0), 1.0);
  const auto back = FromImuTk(t, raw);
  EXPECT_LT((back.K(25.0) - c.K(25.0)).norm(), 1e-12);
  EXPECT_LT((back.bias - c.bias).norm(), 1e-12);

  // Too few poses; mismatched series; bad options.
  const Truth tr = MakeTruth();
  Sim s = Simulate(tr, 3);
  MultiPosOptions o = Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst);
  o.min_num_intervals = 40;
  auto few = CalibrateMultiPosition(s.acc, s.gyr, o);
  ASSERT_FALSE(few.ok());
  EXPECT_EQ(few.error().field, "poses");
  TriadSeries g2 = s.gyr;
  g2.t_s.pop_back();
  g2.xyz.pop_back();
  auto mism = CalibrateMultiPosition(s.acc, g2, Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst));
  ASSERT_FALSE(mism.ok());
  EXPECT_EQ(mism.error().file, "sim_gyro");
  g2 = s.gyr;
  g2.t_s[100] += 0.001;
  auto tdiff = CalibrateMultiPosition(s.acc, g2, Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst));
  ASSERT_FALSE(tdiff.ok());
  EXPECT_EQ(tdiff.error().line, 101);
  MultiPosOptions bad = Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst);
  bad.gyro_raw.counts_per_si = Vec3::Zero();
  EXPECT_EQ(CalibrateMultiPosition(s.acc, s.gyr, bad).error().code, ErrorCode::kBadUsage);
}

namespace {

bool HasFinding(const MultiPosResult& r, PlausibilityFinding::Severity sev, const std::string& sensor,
                const std::string& quantity) {
  for (const PlausibilityFinding& f : r.plausibility)
    if (f.severity == sev && f.sensor == sensor && f.quantity == quantity) return true;
  return false;
}

}  // namespace

// Raw gyro counts read as rad/s (gyro counts_per_si = 1, the CLI's default
// without --gyro-counts-per-si): the fit still returns a "calibration", which
// the plausibility checks reject, naming the raw conversion and the values.
TEST(MultiPos, RawGyroCountsWithoutScaleAreRejected) {
  const Truth tr = MakeTruth();
  const Sim s = Simulate(tr, 2024);
  MultiPosOptions o = Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst);
  o.gyro_raw.counts_per_si = Vec3::Ones();
  auto r = CalibrateMultiPosition(s.acc, s.gyr, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kBadInput);
  EXPECT_EQ(r.error().field, "gyro_raw.counts_per_si");
  EXPECT_EQ(r.error().file, "sim_gyro");
  EXPECT_NE(r.error().message.find("implausible calibration"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("[gyro_raw.counts_per_si]"), std::string::npos) << r.error().message;
  std::printf("raw gyro counts, counts_per_si 1: %s\n", r.error().message.c_str());
  // Kept as findings when failing is switched off: the static-pose rate (counts,
  // not rad/s) and the bias are far beyond any gyro.
  o.fail_on_implausible = false;
  auto k = CalibrateMultiPosition(s.acc, s.gyr, o);
  ASSERT_TRUE(k.ok()) << k.error().ToString();
  EXPECT_TRUE(HasFinding(*k, PlausibilityFinding::Severity::kError, "gyro", "static_rate_rad_per_s"));
  EXPECT_TRUE(HasFinding(*k, PlausibilityFinding::Severity::kError, "gyro", "bias"));
  for (const PlausibilityFinding& f : k->plausibility) {
    EXPECT_EQ(f.sensor, "gyro") << f.message;  // the accelerometer is fine
    std::printf("  %s %s %s: %s\n", ToString(f.severity), f.sensor.c_str(), f.quantity.c_str(), f.message.c_str());
  }
  const nlohmann::json j = ToJson(k->plausibility[0]);
  EXPECT_EQ(j["option"], k->plausibility[0].option);
  EXPECT_EQ(j["values"].size(), k->plausibility[0].values.size());
}

// Accelerometer counts per g passed as counts per m/s^2: scale factors of
// 1/9.8 - 1 = -0.9, rejected naming the accelerometer conversion.
TEST(MultiPos, AccelCountsPerGRejected) {
  const Truth tr = MakeTruth();
  const Sim s = Simulate(tr, 2024);
  MultiPosOptions o = Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst);
  o.acc_raw.counts_per_si = tr.cps_a * 9.80665;
  auto r = CalibrateMultiPosition(s.acc, s.gyr, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "acc_raw.counts_per_si") << r.error().message;
  EXPECT_EQ(r.error().file, "sim_acc");
  EXPECT_NE(r.error().message.find("accel scale factors -0.89"), std::string::npos) << r.error().message;
}

// A plausible calibration passes; limits a real unit may exceed only warn.
TEST(MultiPos, PlausibleCalibrationPassesAndWarnings) {
  const Truth tr = MakeTruth();
  const Sim s = Simulate(tr, 2024);
  auto r = CalibrateMultiPosition(s.acc, s.gyr, Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst));
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  for (const PlausibilityFinding& f : r->plausibility) {
    EXPECT_EQ(f.severity, PlausibilityFinding::Severity::kWarning) << f.message;
    std::printf("nominal: %s: %s\n", ToString(f.severity), f.message.c_str());
  }
  // Truth: gyro K_12 = -0.05 (2.9 deg): above the 2 deg warning limit, below the error limit.
  EXPECT_TRUE(HasFinding(*r, PlausibilityFinding::Severity::kWarning, "gyro", "misalignment_rad"));
  // Nominal 4700 counts/(rad/s) with the truth's sf: fitted sf up to 2.7 %, below the 3 % warning.
  EXPECT_FALSE(HasFinding(*r, PlausibilityFinding::Severity::kWarning, "gyro", "scale_factor"));
  EXPECT_FALSE(HasFinding(*r, PlausibilityFinding::Severity::kWarning, "gyro", "static_rate_rad_per_s"));
  EXPECT_FALSE(HasFinding(*r, PlausibilityFinding::Severity::kWarning, "accel", "static_norm"));
  // A nominal gyro scale 8 % off: a warning naming the conversion, the result stands.
  MultiPosOptions o = Options(GyroCostDefinition::kImuTk, PoseSampleSelection::kFirst);
  o.gyro_raw.counts_per_si = Vec3::Constant(4400.0);
  auto w = CalibrateMultiPosition(s.acc, s.gyr, o);
  ASSERT_TRUE(w.ok()) << w.error().ToString();
  EXPECT_TRUE(HasFinding(*w, PlausibilityFinding::Severity::kWarning, "gyro", "scale_factor"));
  for (const PlausibilityFinding& f : w->plausibility) {
    if (f.quantity == "scale_factor") {
      EXPECT_EQ(f.option, "gyro_raw.counts_per_si");
    }
  }
  // Tightened limits turn the same result into an error (the limits are used).
  o.limits.scale_factor_error = 0.05;
  auto e = CalibrateMultiPosition(s.acc, s.gyr, o);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().field, "gyro_raw.counts_per_si");
}
