#include "sinsid/noise/multipos_calibration.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "sinsid/core/conventions.hpp"

namespace sinsid::noise {
namespace {

nlohmann::json V3(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
nlohmann::json M3(const Mat3& m) {
  return {{m(0, 0), m(0, 1), m(0, 2)}, {m(1, 0), m(1, 1), m(1, 2)}, {m(2, 0), m(2, 1), m(2, 2)}};
}

double Round3(double v) {
  if (v == 0.0 || !std::isfinite(v)) return v;
  const double e = std::pow(10.0, std::floor(std::log10(std::fabs(v))) - 2.0);
  return std::round(v / e) * e;
}

// Residual g - |A (y - b)|, A upper triangular (imu_tk's accelerometer model in
// compensation form). p: [a01, a02, a12, d0, d1, d2, b0, b1, b2], A = I + diag(d) + upper(a).
struct AccResidual {
  Vec3 y;
  double g;
  template <class T>
  bool operator()(const T* p, T* r) const {
    const T e0 = T(y.x()) - p[6], e1 = T(y.y()) - p[7], e2 = T(y.z()) - p[8];
    const T x0 = (1.0 + p[3]) * e0 + p[0] * e1 + p[1] * e2;
    const T x1 = (1.0 + p[4]) * e1 + p[2] * e2;
    const T x2 = (1.0 + p[5]) * e2;
    using std::sqrt;
    r[0] = T(g) - sqrt(x0 * x0 + x1 * x1 + x2 * x2);
    return true;
  }
};

template <class T>
Eigen::Matrix<T, 3, 3> AccA(const T* p) {
  Eigen::Matrix<T, 3, 3> A;
  A << 1.0 + p[3], p[0], p[1], T(0.0), 1.0 + p[4], p[2], T(0.0), T(0.0), 1.0 + p[5];
  return A;
}

// q_dot = 0.5 q (x) (0, omega) for q = q_b0_bk = (w, x, y, z) and body rates
// (imu_tk's computeOmegaSkew matrix applied to q).
template <class T>
void QuatRate(const Eigen::Matrix<T, 3, 1>& w, const T* q, T* out) {
  out[0] = 0.5 * (-w[0] * q[1] - w[1] * q[2] - w[2] * q[3]);
  out[1] = 0.5 * (w[0] * q[0] + w[2] * q[2] - w[1] * q[3]);
  out[2] = 0.5 * (w[1] * q[0] - w[2] * q[1] + w[0] * q[3]);
  out[3] = 0.5 * (w[2] * q[0] + w[1] * q[1] - w[0] * q[2]);
}

// One classical RK4 step of q_dot = 0.5 q (x) omega with omega linear in time
// (omega0 at the start, their mean at the midpoint, omega1 at the end), then
// renormalised: imu_tk's quatIntegrationStepRK4.
template <class T>
void Rk4Step(const Eigen::Matrix<T, 3, 1>& w0, const Eigen::Matrix<T, 3, 1>& w1, double dt, T* q) {
  const Eigen::Matrix<T, 3, 1> wm = (w0 + w1) * 0.5;
  T k1[4], k2[4], k3[4], k4[4], tmp[4];
  QuatRate(w0, q, k1);
  for (int i = 0; i < 4; ++i) tmp[i] = q[i] + (0.5 * dt) * k1[i];
  QuatRate(wm, tmp, k2);
  for (int i = 0; i < 4; ++i) tmp[i] = q[i] + (0.5 * dt) * k2[i];
  QuatRate(wm, tmp, k3);
  for (int i = 0; i < 4; ++i) tmp[i] = q[i] + dt * k3[i];
  QuatRate(w1, tmp, k4);
  for (int i = 0; i < 4; ++i) q[i] += (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  using std::sqrt;
  const T norm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int i = 0; i < 4; ++i) q[i] /= norm;
}

// Rotate the gravity direction of pose i into pose i+1 with the compensated
// gyro rates omega = G (y - b) integrated over [t_k0, t_k1]: residual
// R_b0_b1^T g_0 - g_1 (imu_tk's residual). Integration: RK4 (imu_tk) or
// trapezoidal rate with the exact exponential per step.
struct GyroResidual {
  const std::vector<Vec3>* y;  ///< gyro, nominal SI, initial bias removed
  const std::vector<double>* t_s;
  size_t k0, k1;
  Vec3 g0, g1;
  bool with_bias;
  bool rk4;
  template <class T>
  bool operator()(const T* p, const T* pb, T* r) const {
    Eigen::Matrix<T, 3, 3> G;
    G << 1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], p[6], p[7], 1.0 + p[8];
    Eigen::Matrix<T, 3, 1> b(T(0.0), T(0.0), T(0.0));
    if (with_bias) b << pb[0], pb[1], pb[2];
    T q[4] = {T(1.0), T(0.0), T(0.0), T(0.0)};
    Eigen::Matrix<T, 3, 1> w_prev = G * ((*y)[k0].template cast<T>() - b);
    for (size_t k = k0; k < k1; ++k) {
      const Eigen::Matrix<T, 3, 1> w_next = G * ((*y)[k + 1].template cast<T>() - b);
      const double dt = (*t_s)[k + 1] - (*t_s)[k];
      if (rk4) {
        Rk4Step(w_prev, w_next, dt, q);
      } else {
        const Eigen::Matrix<T, 3, 1> phi = (w_prev + w_next) * (0.5 * dt);
        T dq[4], qn[4];
        ceres::AngleAxisToQuaternion(phi.data(), dq);
        ceres::QuaternionProduct(q, dq, qn);  // q_b0_bk+1 = q_b0_bk (x) exp(phi)
        for (int i = 0; i < 4; ++i) q[i] = qn[i];
      }
      w_prev = w_next;
    }
    const T qc[4] = {q[0], -q[1], -q[2], -q[3]};
    const T g0t[3] = {T(g0.x()), T(g0.y()), T(g0.z())};
    T g1p[3];
    ceres::QuaternionRotatePoint(qc, g0t, g1p);  // g in b1 = R_b1_b0 g_b0
    for (int i = 0; i < 3; ++i) r[i] = g1p[i] - T(g1[i]);
    return true;
  }
};

// The intervals with at least n samples, and the n samples taken from each.
std::vector<StaticInterval> SelectWindows(const std::vector<StaticInterval>& iv, int n, PoseSampleSelection sel) {
  std::vector<StaticInterval> out;
  const size_t ns = static_cast<size_t>(n);
  for (const StaticInterval& s : iv) {
    if (s.size() < ns) continue;
    const size_t b = sel == PoseSampleSelection::kCentred ? s.begin + (s.size() - ns) / 2 : s.begin;
    out.push_back({b, b + ns});
  }
  return out;
}

// Pose pairs of the gyro cost (GyroCostDefinition).
std::vector<GyroPair> MakeGyroPairs(const std::vector<StaticInterval>& intervals, const std::vector<StaticInterval>& selected,
                                    int n_min, GyroCostDefinition def) {
  std::vector<StaticInterval> dirs;
  if (def == GyroCostDefinition::kImuTk) {
    for (const StaticInterval& s : intervals)
      if (s.size() >= static_cast<size_t>(n_min)) dirs.push_back(s);
  } else {
    dirs = selected;
  }
  std::vector<GyroPair> out;
  for (size_t i = 0; i + 1 < dirs.size(); ++i) {
    GyroPair p;
    p.dir0 = dirs[i];
    p.dir1 = dirs[i + 1];
    p.k0 = dirs[i].end - 1;
    // imu_tk: up to the last sample before interval i+1 (its gyro_idx1).
    p.k1 = def == GyroCostDefinition::kImuTk ? dirs[i + 1].begin - 1 : dirs[i + 1].begin;
    out.push_back(p);
  }
  return out;
}

ceres::Solver::Options CalOptions() {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = 100;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.function_tolerance = 1e-10;
  o.parameter_tolerance = 1e-10;
  return o;
}

// Axis-aligned ellipsoid through the interval means (linear least squares):
// sum a_i u_i^2 + d_i u_i = 1 (u: centred, scaled counts; the centroid is
// inside, so the constant is non-zero and fixes the scale), i.e.
// sum a_i (X_i - B_i)^2 = g^2  ->  counts_per_si_i = 1 / (g sqrt(a_i / h)), offset B.
bool EllipsoidInit(const std::vector<Vec3>& means, double g, Vec3* B, Vec3* counts_per_si) {
  if (means.size() < 7) return false;
  Vec3 mu = Vec3::Zero();
  for (const Vec3& m : means) mu += m;
  mu /= static_cast<double>(means.size());
  double sc = 0.0;
  for (const Vec3& m : means) sc = std::max(sc, (m - mu).cwiseAbs().maxCoeff());
  if (!(sc > 0.0)) return false;
  Eigen::MatrixXd A(static_cast<Eigen::Index>(means.size()), 6);
  Eigen::VectorXd rhs = Eigen::VectorXd::Ones(static_cast<Eigen::Index>(means.size()));
  for (size_t k = 0; k < means.size(); ++k) {
    const Vec3 u = (means[k] - mu) / sc;
    A.row(static_cast<Eigen::Index>(k)) << u.x() * u.x(), u.y() * u.y(), u.z() * u.z(), u.x(), u.y(), u.z();
  }
  const Eigen::VectorXd p = A.colPivHouseholderQr().solve(rhs);
  const Vec3 a = p.head<3>(), d = p.segment<3>(3);
  if ((a.array() <= 0.0).any()) return false;
  const Vec3 Bu = -d.cwiseQuotient(2.0 * a);
  const double h = 1.0 + (a.cwiseProduct(Bu.cwiseProduct(Bu))).sum();
  if (!(h > 0.0)) return false;
  *B = mu + sc * Bu;
  for (int i = 0; i < 3; ++i) (*counts_per_si)[i] = sc / (g * std::sqrt(a[i] / h));
  return true;
}

std::string Fmt3(const std::vector<double>& v, const char* fmt = "%.3g") {
  std::string out;
  for (double x : v) {
    char b[32];
    std::snprintf(b, sizeof b, fmt, x);
    out += (out.empty() ? "" : ", ") + std::string(b);
  }
  return out;
}

using Finding = PlausibilityFinding;

// Scale factor, misalignment and bias of one triad against the limits
// (docs/noise.md sec. 4), in the raw conversion `raw` the fit used.
void CheckTriad(const char* sensor, const sensor::TriadCalibration& c, const RawCountsConversion& raw, bool cps_given,
                double g_mps2, const PlausibilityLimits& lim, std::vector<Finding>* out) {
  const bool gyro = std::string(sensor) == "gyro";
  const std::string cps_opt = gyro ? "gyro_raw.counts_per_si" : "acc_raw.counts_per_si";
  const std::string per = gyro ? "counts per rad/s" : "counts per m/s^2";
  const std::vector<double> cps = {raw.counts_per_si.x(), raw.counts_per_si.y(), raw.counts_per_si.z()};
  // Scale factor relative to the given raw conversion: y = (1 + sf) x.
  {
    const std::vector<double> sf = {c.scale_factor.x(), c.scale_factor.y(), c.scale_factor.z()};
    const double worst = c.scale_factor.cwiseAbs().maxCoeff();
    const bool err = !(worst <= lim.scale_factor_error);
    if (err || worst > lim.scale_factor_warn) {
      Finding f{err ? Finding::Severity::kError : Finding::Severity::kWarning, sensor, "scale_factor", cps_opt, sf,
                err ? lim.scale_factor_error : lim.scale_factor_warn, ""};
      f.message = std::string(sensor) + " scale factors " + Fmt3(sf) + " relative to counts_per_si " + Fmt3(cps, "%.6g") +
                  (cps_given ? "" : " (estimated)") + " exceed +-" + Fmt3({f.limit}) +
                  (err ? ": the raw conversion is wrong (raw counts taken as SI, or the wrong unit); give the " + per
                       : ": the nominal conversion is off by more than a datasheet tolerance; check the " + per +
                             " (or re-express with the fitted scale)");
      out->push_back(f);
    }
  }
  // Misalignment angles atan(K_ij / K_ii): row i of K is the sensitive axis i (y_i = K_i. x).
  {
    const Mat3 K = c.K(c.reference_temperature_degC);
    std::vector<double> ang;
    double worst = 0.0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (i != j) {
          const double a = std::atan2(K(i, j), K(i, i));
          ang.push_back(a);
          worst = std::max(worst, std::isfinite(a) ? std::fabs(a) : kPi);
        }
    const bool err = worst > lim.misalignment_error_rad;
    if (err || worst > lim.misalignment_warn_rad) {
      Finding f{err ? Finding::Severity::kError : Finding::Severity::kWarning, sensor, "misalignment_rad", cps_opt, ang,
                err ? lim.misalignment_error_rad : lim.misalignment_warn_rad, ""};
      char b[160];
      std::snprintf(b, sizeof b, " (largest %.2f deg) exceed %.2f deg", worst * kRadToDeg, f.limit * kRadToDeg);
      f.message = std::string(sensor) + " misalignment angles [rad, K01 K02 K10 K12 K20 K21] " + Fmt3(ang) + b +
                  (err ? ": no triad is built this badly; the fit absorbed a wrong raw conversion; give the " + per
                       : ": possible for a triad expressed in the accelerometer frame; check the mounting and the " + per);
      out->push_back(f);
    }
  }
  // Bias.
  {
    const std::vector<double> b = {c.bias.x(), c.bias.y(), c.bias.z()};
    const double worst = c.bias.cwiseAbs().maxCoeff();
    const double warn = gyro ? std::numeric_limits<double>::infinity() : lim.acc_bias_warn_g * g_mps2;
    const double error = gyro ? lim.gyro_bias_error_rad_per_s : lim.acc_bias_error_g * g_mps2;
    const bool err = !(worst <= error);
    if (err || worst > warn) {
      // Gyro: only an error, from rates not in rad/s; accelerometer: the nominal zero offset first.
      Finding f{err ? Finding::Severity::kError : Finding::Severity::kWarning, sensor, "bias", gyro ? cps_opt : "offset_counts",
                b, err ? error : warn, ""};
      f.message = std::string(sensor) + " biases " + Fmt3(b) + (gyro ? " rad/s" : " m/s^2") + " exceed " + Fmt3({f.limit}) +
                  (gyro ? " rad/s (57 deg/s, beyond any gyro's zero-rate offset): raw counts taken as rad/s? give the " +
                              per + " and the offset_counts"
                        : " m/s^2: check the offset_counts and the " + per);
      out->push_back(f);
    }
  }
}

}  // namespace

const char* ToString(PlausibilityFinding::Severity s) {
  return s == PlausibilityFinding::Severity::kError ? "error" : "warning";
}

nlohmann::json ToJson(const PlausibilityFinding& f) {
  return {{"severity", ToString(f.severity)}, {"sensor", f.sensor}, {"quantity", f.quantity}, {"option", f.option},
          {"values", f.values}, {"limit", f.limit}, {"message", f.message}};
}

nlohmann::json ToJson(const RawCountsConversion& r) {
  return {{"counts_per_si", V3(r.counts_per_si)}, {"offset_counts", V3(r.offset_counts)},
          {"model", "y_si = (X_counts - offset_counts) / counts_per_si, per axis, before the calibration"}};
}

nlohmann::json ToJson(const ImuTkTriad& t) {
  return {{"T", M3(t.T)}, {"K", V3(t.K)}, {"B_counts", V3(t.B)}, {"model", "X' = T * diag(K) * (X - B) (imu_tk)"}};
}

ImuTkTriad ToImuTk(const sensor::TriadCalibration& c, const RawCountsConversion& raw) {
  // X = s .* (K x + b) + o  =>  x = (diag(s) K)^-1 (X - B), B = s .* b + o.
  const Mat3 F = raw.counts_per_si.asDiagonal() * c.K(c.reference_temperature_degC);
  const Mat3 A = F.inverse();
  ImuTkTriad t;
  t.K = A.diagonal();
  t.T = A * t.K.cwiseInverse().asDiagonal();
  t.B = raw.counts_per_si.cwiseProduct(c.bias) + raw.offset_counts;
  return t;
}

sensor::TriadCalibration FromImuTk(const ImuTkTriad& t, const RawCountsConversion& raw) {
  const Mat3 A = t.T * t.K.asDiagonal();
  const Mat3 K = raw.counts_per_si.cwiseInverse().asDiagonal() * A.inverse();
  sensor::TriadCalibration c;
  c.scale_factor = K.diagonal() - Vec3::Ones();
  c.misalignment = K;
  c.misalignment.diagonal().setZero();
  c.bias = (t.B - raw.offset_counts).cwiseQuotient(raw.counts_per_si);
  return c;
}

bool MultiPosOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(gravity_mps2 > 0.0)) return fail("gravity must be positive");
  if (!(init_static_duration_s > 0.0)) return fail("init_static_duration_s must be positive");
  if (interval_n_samples < 2) return fail("interval_n_samples must be >= 2");
  if (threshold_multiplier_min < 1 || threshold_multiplier_max < threshold_multiplier_min)
    return fail("bad threshold multiplier range");
  if ((gyro_raw.counts_per_si.array() <= 0.0).any()) return fail("gyro counts_per_si must be positive");
  return true;
}

Expected<MultiPosResult> CalibrateMultiPosition(const TriadSeries& acc, const TriadSeries& gyro,
                                                const MultiPosOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) return Error{ErrorCode::kBadUsage, "", 0, "calibrate-static", why};
  const size_t n = acc.xyz.size();
  if (gyro.xyz.size() != n)
    return BadInput(gyro.source, 0, "records", "gyro has " + std::to_string(gyro.xyz.size()) + " samples, accelerometer " +
                                                   std::to_string(n) + ": the series must share the time stamps");
  for (size_t k = 0; k < n; ++k)
    if (std::fabs(gyro.t_s[k] - acc.t_s[k]) > 1e-6)
      return BadInput(gyro.source, static_cast<int64_t>(k + 1), "t", "time differs from the accelerometer file's");
  MultiPosResult res;
  const double g = opt.gravity_mps2;
  const double th0 = InitialVarianceNorm(acc.xyz, acc.t_s, opt.init_static_duration_s);
  if (!(th0 > 0.0)) return BadInput(acc.source, 0, "t", "initial static interval too short or constant");

  // Raw conversions of the fit.
  res.acc_raw = opt.acc_raw;
  if ((opt.acc_raw.counts_per_si.array() <= 0.0).any()) {
    const auto iv = DetectStaticIntervals(acc.xyz, 6.0 * th0, opt.window);
    std::vector<Vec3> means;
    for (const StaticInterval& s : SelectWindows(iv, opt.interval_n_samples, opt.acc_selection)) {
      Vec3 m = Vec3::Zero();
      for (size_t k = s.begin; k < s.end; ++k) m += acc.xyz[k];
      means.push_back(m / static_cast<double>(s.size()));
    }
    Vec3 B, cps;
    if (!EllipsoidInit(means, g, &B, &cps))
      return BadInput(acc.source, 0, "poses", "too few or too similar static poses for the accelerometer scale start");
    for (int i = 0; i < 3; ++i)
      if (!(opt.acc_raw.counts_per_si[i] > 0.0)) res.acc_raw.counts_per_si[i] = cps[i];
    res.notes.push_back("accelerometer counts_per_si started from an axis-aligned ellipsoid fit of the pose means");
  }
  res.gyro_raw = opt.gyro_raw;
  std::vector<Vec3> ya(n), yg(n);
  for (size_t k = 0; k < n; ++k) ya[k] = res.acc_raw.ToSi(acc.xyz[k]), yg[k] = res.gyro_raw.ToSi(gyro.xyz[k]);
  Vec3 b0 = Vec3::Zero();
  if ((opt.acc_raw.counts_per_si.array() <= 0.0).any()) {
    // The ellipsoid centre is the bias start.
  }

  // 1-2. Accelerometer, over threshold multipliers (imu_tk: least final cost).
  double best_cost = std::numeric_limits<double>::infinity();
  std::array<double, 9> best_p{};
  for (int mult = opt.threshold_multiplier_min; mult <= opt.threshold_multiplier_max; ++mult) {
    const auto iv = DetectStaticIntervals(acc.xyz, mult * th0, opt.window);
    const auto sel = SelectWindows(iv, opt.interval_n_samples, opt.acc_selection);
    if (static_cast<int>(sel.size()) < opt.min_num_intervals) continue;
    std::array<double, 9> p{};
    // Bias start: centre of the ellipsoid through the pose means in nominal SI.
    {
      std::vector<Vec3> means;
      for (const StaticInterval& s : sel) {
        Vec3 m = Vec3::Zero();
        for (size_t k = s.begin; k < s.end; ++k) m += ya[k];
        means.push_back(m / static_cast<double>(s.size()));
      }
      Vec3 B, cps;
      if (EllipsoidInit(means, g, &B, &cps)) b0 = B;
      for (int i = 0; i < 3; ++i) p[6 + i] = b0[i];
    }
    ceres::Problem problem;
    for (const StaticInterval& s : sel) {
      if (opt.acc_use_means) {
        Vec3 m = Vec3::Zero();
        for (size_t k = s.begin; k < s.end; ++k) m += ya[k];
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<AccResidual, 1, 9>(
                                     new AccResidual{m / static_cast<double>(s.size()), g}),
                                 nullptr, p.data());
      } else {
        for (size_t k = s.begin; k < s.end; ++k)
          problem.AddResidualBlock(new ceres::AutoDiffCostFunction<AccResidual, 1, 9>(new AccResidual{ya[k], g}),
                                   nullptr, p.data());
      }
    }
    ceres::Solver::Summary sum;
    ceres::Solve(CalOptions(), &problem, &sum);
    res.cost_per_multiplier.emplace_back(mult, sum.final_cost);
    if (sum.IsSolutionUsable() && sum.final_cost < best_cost) {
      best_cost = sum.final_cost;
      best_p = p;
      res.threshold_multiplier = mult;
      res.intervals = iv;
      res.selected = sel;
    }
  }
  if (res.selected.empty())
    return BadInput(acc.source, 0, "poses",
                    "fewer than " + std::to_string(opt.min_num_intervals) + " static intervals of " +
                        std::to_string(opt.interval_n_samples) + " samples at every threshold multiplier");
  res.acc_cost = best_cost;
  const Mat3 A = AccA(best_p.data());
  sensor::TriadCalibration& ca = res.calibration.accel;
  {
    const Mat3 K = A.inverse();
    ca.scale_factor = K.diagonal() - Vec3::Ones();
    ca.misalignment = K;
    ca.misalignment.diagonal().setZero();
    ca.bias = Vec3(best_p[6], best_p[7], best_p[8]);
  }

  // 3. Gyro: bias from the initial static interval, then the rotation residuals.
  const size_t n_init = InitialIntervalSize(gyro.t_s, opt.init_static_duration_s);
  Vec3 bg = Vec3::Zero();
  for (size_t k = 0; k < n_init; ++k) bg += yg[k];
  bg /= static_cast<double>(std::max<size_t>(n_init, 1));
  std::vector<Vec3> yg0(n);
  for (size_t k = 0; k < n; ++k) yg0[k] = yg[k] - bg;
  res.gyro_cost_definition = opt.gyro_cost;
  res.gyro_pairs = MakeGyroPairs(res.intervals, res.selected, opt.interval_n_samples, opt.gyro_cost);
  const bool rk4 = opt.gyro_cost == GyroCostDefinition::kImuTk;
  auto direction = [&](const StaticInterval& s) {
    Vec3 m = Vec3::Zero();
    for (size_t k = s.begin; k < s.end; ++k) m += A * (ya[k] - ca.bias);
    return Vec3(m.normalized());
  };
  std::vector<GyroResidual> gres;
  for (const GyroPair& pr : res.gyro_pairs)
    gres.push_back({&yg0, &gyro.t_s, pr.k0, pr.k1, direction(pr.dir0), direction(pr.dir1), opt.optimize_gyro_bias, rk4});
  std::array<double, 9> pg{};
  std::array<double, 3> pb{};
  ceres::Problem gp;
  for (const GyroResidual& f : gres)
    gp.AddResidualBlock(new ceres::AutoDiffCostFunction<GyroResidual, 3, 9, 3>(new GyroResidual(f)), nullptr, pg.data(),
                        pb.data());
  if (!opt.optimize_gyro_bias) gp.SetParameterBlockConstant(pb.data());
  ceres::Solver::Summary gsum;
  ceres::Solve(CalOptions(), &gp, &gsum);
  if (!gsum.IsSolutionUsable()) return Error{ErrorCode::kNumerical, gyro.source, 0, "gyro", "gyro calibration failed: " + gsum.message};
  res.gyro_cost = gsum.final_cost;
  Mat3 G;
  G << 1.0 + pg[0], pg[1], pg[2], pg[3], 1.0 + pg[4], pg[5], pg[6], pg[7], 1.0 + pg[8];
  sensor::TriadCalibration& cg = res.calibration.gyro;
  {
    const Mat3 K = G.inverse();
    cg.scale_factor = K.diagonal() - Vec3::Ones();
    cg.misalignment = K;
    cg.misalignment.diagonal().setZero();
    cg.bias = bg + Vec3(pb[0], pb[1], pb[2]);
  }
  res.notes.push_back("gyro bias = mean over the first " + std::to_string(opt.init_static_duration_s) +
                      " s (includes the Earth rate projection, <= 7.3e-5 rad/s)");
  res.notes.push_back(opt.gyro_cost == GyroCostDefinition::kImuTk
                          ? "gyro cost (imu_tk): gravity directions over whole static intervals, RK4 over the motion only"
                          : "gyro cost (windows): gravity directions over the selected samples, trapezoid + exponential "
                            "between the selected windows");

  // Per-pose residuals (before any re-expression: the physics does not change).
  for (size_t i = 0; i < res.selected.size(); ++i) {
    PoseResidual pr;
    pr.begin = res.selected[i].begin;
    pr.end = res.selected[i].end;
    pr.t_begin_s = acc.t_s[pr.begin];
    pr.t_end_s = acc.t_s[pr.end - 1];
    double ss = 0.0;
    Vec3 m = Vec3::Zero();
    for (size_t k = pr.begin; k < pr.end; ++k) {
      const Vec3 x = A * (ya[k] - ca.bias);
      m += x;
      ss += (g - x.norm()) * (g - x.norm());
    }
    pr.mean_acc_mps2 = m / static_cast<double>(pr.end - pr.begin);
    pr.acc_rms_mps2 = std::sqrt(ss / static_cast<double>(pr.end - pr.begin));
    if (i < gres.size()) {
      double r[3];
      gres[i](pg.data(), pb.data(), r);
      pr.gyro_residual = Vec3(r[0], r[1], r[2]);
    }
    res.poses.push_back(pr);
  }

  // Plausibility (docs/noise.md sec. 4), in the given raw conversions.
  {
    const PlausibilityLimits& lim = opt.limits;
    auto& fs = res.plausibility;
    CheckTriad("accel", ca, res.acc_raw, (opt.acc_raw.counts_per_si.array() > 0.0).all(), g, lim, &fs);
    CheckTriad("gyro", cg, res.gyro_raw, true, g, lim, &fs);
    // Static poses: the calibrated, bias-compensated gyro must read about the
    // Earth rate (7.3e-5 rad/s); the calibrated accelerometer about g.
    std::vector<double> rate(res.selected.size()), norm_dev(res.selected.size());
    for (size_t i = 0; i < res.selected.size(); ++i) {
      Vec3 m = Vec3::Zero();
      for (size_t k = res.selected[i].begin; k < res.selected[i].end; ++k) m += yg[k];
      m /= static_cast<double>(res.selected[i].size());
      rate[i] = (G * (m - cg.bias)).norm();
      norm_dev[i] = (res.poses[i].mean_acc_mps2.norm() - g) / g;
    }
    const size_t iw = static_cast<size_t>(std::max_element(rate.begin(), rate.end()) - rate.begin());
    const double worst_rate = rate.empty() ? 0.0 : rate[iw];
    const bool rate_err = !(worst_rate <= lim.gyro_static_rate_error_rad_per_s);
    if (rate_err || worst_rate > lim.gyro_static_rate_warn_rad_per_s) {
      Finding f{rate_err ? Finding::Severity::kError : Finding::Severity::kWarning, "gyro", "static_rate_rad_per_s",
                "gyro_raw.counts_per_si", rate,
                rate_err ? lim.gyro_static_rate_error_rad_per_s : lim.gyro_static_rate_warn_rad_per_s, ""};
      char b[240];
      std::snprintf(b, sizeof b,
                    "gyro: calibrated rate in static pose %zu (t = %.1f s) is %.3g rad/s, limit %.3g rad/s (Earth rate "
                    "7.3e-5 rad/s)",
                    iw, res.poses[iw].t_begin_s, worst_rate, f.limit);
      f.message = std::string(b) + (rate_err ? ": the rates are not in rad/s (raw counts?); give the counts per rad/s"
                                             : ": large bias change since the initial interval, or the counts per rad/s "
                                               "are off");
      fs.push_back(f);
    }
    double worst_dev = 0.0;
    for (double d : norm_dev) worst_dev = std::max(worst_dev, std::fabs(d));
    if (worst_dev > lim.acc_static_norm_warn) {
      Finding f{Finding::Severity::kWarning, "accel", "static_norm", "gravity_mps2", norm_dev, lim.acc_static_norm_warn, ""};
      char b[240];
      std::snprintf(b, sizeof b,
                    "accel: calibrated static specific force differs from the gravity %.5g m/s^2 by up to %.2g %%: "
                    "poses not static, or the local gravity or the accelerometer conversion wrong",
                    g, 100.0 * worst_dev);
      f.message = b;
      fs.push_back(f);
    }
    std::string errors, first_option;
    for (const Finding& f : fs) {
      res.notes.push_back(std::string(ToString(f.severity)) + ": " + f.message);
      if (f.severity != Finding::Severity::kError) continue;
      if (first_option.empty()) first_option = f.option;
      errors += (errors.empty() ? "" : "; ") + f.message + " [" + f.option + "]";
    }
    if (!errors.empty() && opt.fail_on_implausible)
      return BadInput(first_option.rfind("gyro", 0) == 0 ? gyro.source : acc.source, 0, first_option,
                      "implausible calibration: " + errors);
  }

  // Optional re-expression with rounded count scales: y' = D y, D = s / s'.
  if (opt.rescale_counts) {
    for (auto [cal, raw] : {std::pair{&ca, &res.acc_raw}, std::pair{&cg, &res.gyro_raw}}) {
      const Mat3 K = cal->K(cal->reference_temperature_degC);
      Vec3 s_new;
      for (int i = 0; i < 3; ++i) s_new[i] = Round3(raw->counts_per_si[i] * K(i, i));
      const Vec3 D = raw->counts_per_si.cwiseQuotient(s_new);
      const Mat3 Kn = D.asDiagonal() * K;
      cal->scale_factor = Kn.diagonal() - Vec3::Ones();
      cal->misalignment = Kn;
      cal->misalignment.diagonal().setZero();
      cal->bias = D.cwiseProduct(cal->bias);
      raw->counts_per_si = s_new;
    }
  }
  res.acc_imutk = ToImuTk(ca, res.acc_raw);
  res.gyro_imutk = ToImuTk(cg, res.gyro_raw);
  return res;
}

double AccCostImuTk(const TriadSeries& acc, const MultiPosResult& sel, const ImuTkTriad& c, double g) {
  const Mat3 A = c.T * c.K.asDiagonal();
  double cost = 0.0;
  for (const StaticInterval& s : sel.selected)
    for (size_t k = s.begin; k < s.end; ++k) {
      const double r = g - (A * (acc.xyz[k] - c.B)).norm();
      cost += 0.5 * r * r;
    }
  return cost;
}

double GyroCostImuTk(const TriadSeries& acc, const TriadSeries& gyro, const MultiPosResult& sel,
                     const ImuTkTriad& ac, const ImuTkTriad& gc) {
  const Mat3 A = ac.T * ac.K.asDiagonal();
  const Mat3 Ag = gc.T * gc.K.asDiagonal();
  std::vector<Vec3> w(gyro.xyz.size());
  for (size_t k = 0; k < w.size(); ++k) w[k] = Ag * (gyro.xyz[k] - gc.B);  // calibrated rad/s
  auto direction = [&](const StaticInterval& s) {
    Vec3 m = Vec3::Zero();
    for (size_t k = s.begin; k < s.end; ++k) m += A * (acc.xyz[k] - ac.B);
    return Vec3(m.normalized());
  };
  const double p_id[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  const double pb[3] = {0, 0, 0};
  const bool rk4 = sel.gyro_cost_definition == GyroCostDefinition::kImuTk;
  double cost = 0.0;
  for (const GyroPair& pr : sel.gyro_pairs) {
    const GyroResidual f{&w, &gyro.t_s, pr.k0, pr.k1, direction(pr.dir0), direction(pr.dir1), false, rk4};
    double r[3];
    f(p_id, pb, r);
    cost += 0.5 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  }
  return cost;
}

nlohmann::json CalibrationFileJson(const MultiPosResult& r) {
  return {{"calibration", sensor::ToJson(r.calibration)},
          {"raw_counts", {{"gyro", ToJson(r.gyro_raw)}, {"accel", ToJson(r.acc_raw)}}}};
}

}  // namespace sinsid::noise
