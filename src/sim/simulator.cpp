// Truth integration, exact IMU increments, sensor and GNSS error models
// (docs/simulator.md sections 3-5).
#include "sinsid/sim/simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "sinsid/earth/earth.hpp"
#include "sinsid/sim/error_models.hpp"
#include "sinsid/sim/motion.hpp"

namespace sinsid::sim {
namespace {

// Geodetic position and its time derivative (lat, lon, h).
using Pos = Eigen::Vector3d;

struct PositionOde {
  const earth::Ellipsoid& ell;
  // d/dt (lat, lon, h) = (V_N/(R_M+h), V_E/((R_N+h) cos lat), V_U).
  Pos operator()(const Pos& p, const Vec3& v_n) const {
    const double sl = std::sin(p.x()), cl = std::cos(p.x());
    const double w2 = 1.0 - ell.e2 * sl * sl;
    const double RN = ell.a_m / std::sqrt(w2);
    const double RM = RN * (1.0 - ell.e2) / w2;
    return Pos(v_n.y() / (RM + p.z()), v_n.x() / ((RN + p.z()) * cl), v_n.z());
  }
};

// Gauss-Legendre 3-point rule on [0, 1] (exact for degree-5 polynomials).
constexpr std::array<double, 3> kGlNode = {0.5 - 0.3872983346207417, 0.5, 0.5 + 0.3872983346207417};
constexpr std::array<double, 3> kGlWeight = {5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0};

// Cubic Hermite interpolation on one substep (s in [0, 1], length h).
Pos Hermite(const Pos& pa, const Pos& da, const Pos& pb, const Pos& db, double s, double h) {
  const double s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * pa + (s3 - 2 * s2 + s) * h * da + (-2 * s3 + 3 * s2) * pb + (s3 - s2) * h * db;
}

struct FaultWindow {
  Fault f;
  int64_t k0 = 0, k1 = -1;   // affected sample indices (inclusive)
  double held[3] = {0, 0, 0};
  bool captured = false;
};

bool InWindows(const std::vector<TimeWindow>& w, double t_s) {
  for (const TimeWindow& x : w)
    if (t_s >= x.start_s && t_s < x.end_s) return true;
  return false;
}

}  // namespace

ins::NavState Truth::StateAt(size_t i) const {
  const TruthRecord& r = records.at(i);
  ins::NavState s;
  s.t_ns = r.t_ns;
  s.lat_rad = r.lat_rad;
  s.lon_rad = r.lon_rad;
  s.h_m = r.h_m;
  s.v_n_mps = Vec3(r.v_enu_mps[0], r.v_enu_mps[1], r.v_enu_mps[2]);
  s.q_n_b = Quat(r.q_n_b[0], r.q_n_b[1], r.q_n_b[2], r.q_n_b[3]);
  return s;
}

Expected<SimulationResult> Simulate(const Scenario& sc) {
  const std::string where = sc.source_path.empty() ? "scenario" : sc.source_path;
  auto profile_or = MotionProfile::Build(sc.segments, sc.start_heading_rad, where);
  if (!profile_or) return profile_or.error();
  const MotionProfile& profile = *profile_or;
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  const earth::NormalGravityConstants gc = earth::ComputeNormalGravityConstants(ell);
  const PositionOde ode{ell};

  const double rate = sc.imu_rate_hz;
  const int64_t n = static_cast<int64_t>(std::llround(profile.duration_s() * rate));
  if (n < 2) return BadInput(where, 0, "motion.segments", "shorter than two IMU samples");
  const double dt_nom = 1.0 / rate;
  const int substeps = sc.truth_substeps > 0 ? sc.truth_substeps
                                             : std::max(1, static_cast<int>(std::ceil(dt_nom / 0.002 - 1e-9)));
  const int64_t truth_decim = std::llround(rate / sc.truth_rate_hz);
  const int64_t gnss_decim = std::llround(rate / sc.gnss.rate_hz);
  auto t_ns_of = [rate](int64_t k) { return static_cast<TimeNs>(std::llround(static_cast<double>(k) * 1e9 / rate)); };

  SimulationResult res;
  io::Drive& drive = res.drive;
  Truth& truth = res.truth;
  truth.rate_hz = sc.truth_rate_hz;
  truth.seed = sc.seed;
  truth.scenario_resolved = ResolvedScenarioJson(sc);

  // --- Drive metadata ---------------------------------------------------------
  drive.meta.name = sc.name;
  drive.meta.time_base = "sim";
  drive.meta.lever_arm_b_m = sc.gnss.lever_arm_b_m;
  drive.meta.imu_rate_hz = rate;
  drive.meta.gnss_rate_hz = sc.gnss_enabled ? sc.gnss.rate_hz : 0.0;
  drive.meta.timing = sc.timing;
  drive.meta.initial_alignment_position = sc.start;
  if (!sc.source_path.empty()) drive.meta.sources.push_back({sc.source_path, sc.source_sha256, "scenario"});
  drive.meta.importer = "sinsid simulate";
  drive.imu.gyro_signal = sc.output_increments ? io::GyroSignal::kAngleIncrement_rad : io::GyroSignal::kAngularRate_radps;
  drive.imu.accel_signal =
      sc.output_increments ? io::AccelSignal::kVelocityIncrement_mps : io::AccelSignal::kSpecificForce_mps2;
  drive.imu.records.reserve(static_cast<size_t>(n));
  drive.imu.temperature.reserve(static_cast<size_t>(n));
  drive.imu.status.reserve(static_cast<size_t>(n));
  truth.records.reserve(static_cast<size_t>(n / truth_decim + 1));

  // --- Random sources: one stream per source and axis --------------------------
  const uint64_t seed = sc.seed;
  for (int i = 0; i < 3; ++i) {
    truth.gyro_turn_on_bias_radps[i] = sc.gyro.turn_on_bias_sigma[i] * RandomStream(StreamSeed(seed, "gyro_turn_on", i)).Normal();
    truth.accel_turn_on_bias_mps2[i] = sc.accel.turn_on_bias_sigma[i] * RandomStream(StreamSeed(seed, "accel_turn_on", i)).Normal();
  }
  std::array<GaussMarkov, 3> gyro_gm = {
      GaussMarkov(sc.gyro.gauss_markov.sigma[0], sc.gyro.gauss_markov.tau_s[0], dt_nom, StreamSeed(seed, "gyro_gm", 0)),
      GaussMarkov(sc.gyro.gauss_markov.sigma[1], sc.gyro.gauss_markov.tau_s[1], dt_nom, StreamSeed(seed, "gyro_gm", 1)),
      GaussMarkov(sc.gyro.gauss_markov.sigma[2], sc.gyro.gauss_markov.tau_s[2], dt_nom, StreamSeed(seed, "gyro_gm", 2))};
  std::array<GaussMarkov, 3> accel_gm = {
      GaussMarkov(sc.accel.gauss_markov.sigma[0], sc.accel.gauss_markov.tau_s[0], dt_nom, StreamSeed(seed, "accel_gm", 0)),
      GaussMarkov(sc.accel.gauss_markov.sigma[1], sc.accel.gauss_markov.tau_s[1], dt_nom, StreamSeed(seed, "accel_gm", 1)),
      GaussMarkov(sc.accel.gauss_markov.sigma[2], sc.accel.gauss_markov.tau_s[2], dt_nom, StreamSeed(seed, "accel_gm", 2))};
  std::array<RandomStream, 3> gyro_white = {RandomStream(StreamSeed(seed, "gyro_white", 0)),
                                            RandomStream(StreamSeed(seed, "gyro_white", 1)),
                                            RandomStream(StreamSeed(seed, "gyro_white", 2))};
  std::array<RandomStream, 3> accel_white = {RandomStream(StreamSeed(seed, "accel_white", 0)),
                                             RandomStream(StreamSeed(seed, "accel_white", 1)),
                                             RandomStream(StreamSeed(seed, "accel_white", 2))};
  std::array<Quantizer, 3> gyro_q = {Quantizer(sc.gyro.quantum), Quantizer(sc.gyro.quantum), Quantizer(sc.gyro.quantum)};
  std::array<Quantizer, 3> accel_q = {Quantizer(sc.accel.quantum), Quantizer(sc.accel.quantum),
                                      Quantizer(sc.accel.quantum)};
  RandomStream gnss_pos_rng(StreamSeed(seed, "gnss_pos", 0));
  RandomStream gnss_vel_rng(StreamSeed(seed, "gnss_vel", 0));
  RandomStream gnss_outlier_rng(StreamSeed(seed, "gnss_outlier", 0));

  // --- GNSS availability: explicit windows + urban pattern ---------------------
  const double duration_s = profile.duration_s();
  truth.gnss_outages = sc.gnss.outages;
  if (sc.gnss_enabled && sc.gnss.urban) {
    RandomStream urban(StreamSeed(seed, "gnss_urban", 0));
    double t = sc.gnss.urban_start_s;
    const double t_end = std::min(sc.gnss.urban_end_s, duration_s);
    while (t < t_end) {
      t += urban.Exponential(sc.gnss.urban_mean_available_s);
      const double len = urban.Exponential(sc.gnss.urban_mean_outage_s);
      if (t >= t_end) break;
      truth.gnss_outages.push_back({t, std::min(t + len, t_end)});
      t += len;
    }
  }
  std::sort(truth.gnss_outages.begin(), truth.gnss_outages.end(),
            [](const TimeWindow& a, const TimeWindow& b) { return a.start_s < b.start_s; });

  // --- Fault windows in sample indices ------------------------------------------
  std::vector<FaultWindow> faults;
  for (const Fault& f : sc.faults) {
    FaultWindow w;
    w.f = f;
    w.k0 = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(f.t_s * rate - 1e-9)));
    const int64_t len = std::max<int64_t>(1, std::llround(f.duration_s * rate));
    w.k1 = std::min(n, w.k0 + len - 1);
    faults.push_back(w);
  }

  // --- Main loop ------------------------------------------------------------------
  Pos p(sc.start.lat_rad, sc.start.lon_rad, sc.start.h_m);
  Pos dp = ode(p, VelocityEnu(profile.Evaluate(0.0)));
  double last_gyro_out[3] = {0, 0, 0}, last_accel_out[3] = {0, 0, 0};
  bool flag_next = false;  // first sample after a dropout carries the fault flag

  auto emit_truth_and_gnss = [&](int64_t k, double t_s, const Kinematics& kin, const MotionSample& m, double T_degC,
                                 const Vec3& b_g, const Vec3& b_a, const Vec3& gm_g, const Vec3& gm_a) {
    const TimeNs t_ns = t_ns_of(k);
    if (k % truth_decim == 0) {
      TruthRecord r;
      r.t_ns = t_ns;
      r.lat_rad = p.x();
      r.lon_rad = p.y();
      r.h_m = p.z();
      for (int i = 0; i < 3; ++i) {
        r.v_enu_mps[i] = kin.v_n_mps[i];
        r.gyro_gm_radps[i] = gm_g[i];
        r.accel_gm_mps2[i] = gm_a[i];
        r.gyro_bias_radps[i] = b_g[i];
        r.accel_bias_mps2[i] = b_a[i];
      }
      Quat q(kin.R_n_b);
      q.normalize();
      if (q.w() < 0) q.coeffs() = -q.coeffs();
      r.q_n_b[0] = q.w(), r.q_n_b[1] = q.x(), r.q_n_b[2] = q.y(), r.q_n_b[3] = q.z();
      r.heading_rad = std::fmod(m.heading_rad, 2.0 * kPi);
      if (r.heading_rad < 0.0) r.heading_rad += 2.0 * kPi;
      r.pitch_rad = m.pitch_rad;
      r.roll_rad = m.roll_rad;
      r.temperature_degC = T_degC;
      truth.records.push_back(r);
    }
    if (!sc.gnss_enabled || k % gnss_decim != 0) return;
    // Noise is drawn for every nominal epoch so that outages do not shift it.
    Vec3 e_pos, e_vel, e_out;
    for (int i = 0; i < 3; ++i) e_pos[i] = sc.gnss.sigma_pos_enu_m[i] * gnss_pos_rng.Normal();
    for (int i = 0; i < 3; ++i) e_vel[i] = sc.gnss.sigma_vel_enu_mps[i] * gnss_vel_rng.Normal();
    const double u_out = gnss_outlier_rng.Uniform();
    for (int i = 0; i < 3; ++i) e_out[i] = gnss_outlier_rng.Normal();
    if (InWindows(truth.gnss_outages, t_s)) return;
    if (u_out < sc.gnss.outlier_probability && e_out.norm() > 0.0) {
      e_pos += sc.gnss.outlier_magnitude_m * e_out.normalized();
      truth.gnss_outlier_t_ns.push_back(t_ns);
    }
    // Antenna = IMU + R_n_b l_b (ECEF), v_ant = v_n + R_n_b (omega_eb_b x l_b).
    const io::GeodeticPosition imu_pos{p.x(), p.y(), p.z()};
    const Vec3 r_ant_e = earth::GeodeticToEcef(ell, imu_pos) +
                         earth::R_e_n(p.x(), p.y()) * (kin.R_n_b * sc.gnss.lever_arm_b_m);
    io::GeodeticPosition ant = earth::EcefToGeodetic(ell, r_ant_e);
    const earth::Radii rr = earth::RadiiOfCurvature(ell, ant.lat_rad);
    io::GnssEpoch g;
    g.t_ns = t_ns;
    g.lat_rad = ant.lat_rad + e_pos.y() / (rr.R_meridian_m + ant.h_m);
    g.lon_rad = ant.lon_rad + e_pos.x() / ((rr.R_prime_vertical_m + ant.h_m) * std::cos(ant.lat_rad));
    g.h_m = ant.h_m + e_pos.z();
    g.v_enu_mps = kin.v_n_mps + kin.R_n_b * kin.omega_eb_b.cross(sc.gnss.lever_arm_b_m) + e_vel;
    g.sigma_pos_enu_m = sc.gnss.sigma_pos_enu_m;
    g.sigma_vel_enu_mps = sc.gnss.sigma_vel_enu_mps;
    g.fix = io::GnssFix::kSimulated;
    g.has_velocity = sc.gnss.has_velocity;
    if (!g.has_velocity) {
      g.v_enu_mps.setZero();
      g.sigma_vel_enu_mps = Vec3::Constant(-1.0);
    }
    drive.gnss.push_back(g);
  };

  {  // t = 0: truth and GNSS before the first IMU interval
    const MotionSample m0 = profile.Evaluate(0.0);
    const Kinematics k0 = EvaluateKinematics(m0, p.x(), p.z(), ell, gc);
    const double T0 = sc.temperature.At(0.0);
    Vec3 gm_g, gm_a;
    for (int i = 0; i < 3; ++i) gm_g[i] = gyro_gm[i].value(), gm_a[i] = accel_gm[i].value();
    const Vec3 b_g = sc.gyro.calibration.Bias(T0) + truth.gyro_turn_on_bias_radps + gm_g;
    const Vec3 b_a = sc.accel.calibration.Bias(T0) + truth.accel_turn_on_bias_mps2 + gm_a;
    emit_truth_and_gnss(0, 0.0, k0, m0, T0, b_g, b_a, gm_g, gm_a);
  }

  for (int64_t k = 1; k <= n; ++k) {
    const TimeNs ta_ns = t_ns_of(k - 1), tb_ns = t_ns_of(k);
    const double ta = NsToS(ta_ns), tb = NsToS(tb_ns);
    const double dt = tb - ta;
    const double h = dt / substeps;
    Vec3 dtheta = Vec3::Zero(), dv = Vec3::Zero();
    for (int j = 0; j < substeps; ++j) {
      const double a = ta + j * h;
      const double b = (j + 1 == substeps) ? tb : a + h;
      const double hs = b - a;
      // RK4 for the position ODE over [a, b] with the analytic velocity.
      const Vec3 v_mid = VelocityEnu(profile.Evaluate(a + 0.5 * hs));
      const Vec3 v_b = VelocityEnu(profile.Evaluate(b));
      const Pos k1 = dp;
      const Pos k2 = ode(p + 0.5 * hs * k1, v_mid);
      const Pos k3 = ode(p + 0.5 * hs * k2, v_mid);
      const Pos k4 = ode(p + hs * k3, v_b);
      const Pos pb = p + hs / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      const Pos dpb = ode(pb, v_b);
      for (int q = 0; q < 3; ++q) {
        const double tq = a + kGlNode[q] * hs;
        const Pos pq = Hermite(p, dp, pb, dpb, kGlNode[q], hs);
        const Kinematics kin = EvaluateKinematics(profile.Evaluate(tq), pq.x(), pq.z(), ell, gc);
        dtheta += (kGlWeight[q] * hs) * kin.omega_ib_b;
        dv += (kGlWeight[q] * hs) * kin.f_b;
      }
      p = pb;
      dp = dpb;
    }

    // Truth at t_k (needed for rate output, truth records and GNSS epochs).
    const bool need_state = !sc.output_increments || k % truth_decim == 0 || (sc.gnss_enabled && k % gnss_decim == 0);
    MotionSample mk;
    Kinematics kin{};
    if (need_state) {
      mk = profile.Evaluate(tb);
      kin = EvaluateKinematics(mk, p.x(), p.z(), ell, gc);
    }

    // --- Sensor model: y = K(T) x + b(T) + turn-on + GM + white; quantize; clip ---
    const double T = sc.temperature.At(tb);
    Vec3 gm_g, gm_a;
    for (int i = 0; i < 3; ++i) gm_g[i] = gyro_gm[i].Step(), gm_a[i] = accel_gm[i].Step();
    const Vec3 x_g = sc.output_increments ? Vec3(dtheta / dt) : kin.omega_ib_b;  // true rate (mean over the interval)
    const Vec3 x_a = sc.output_increments ? Vec3(dv / dt) : kin.f_b;
    const Vec3 y_g = sc.gyro.calibration.Apply(x_g, T) + truth.gyro_turn_on_bias_radps + gm_g;
    const Vec3 y_a = sc.accel.calibration.Apply(x_a, T) + truth.accel_turn_on_bias_mps2 + gm_a;
    io::ImuRecord rec;
    rec.t_ns = tb_ns;
    uint16_t status = flag_next ? io::kImuStatusSimulatedFault : io::kImuStatusOk;
    flag_next = false;
    const double out_scale = sc.output_increments ? dt : 1.0;            // rate -> output units
    const double noise_scale = sc.output_increments ? std::sqrt(dt) : 1.0 / std::sqrt(dt);
    for (int i = 0; i < 3; ++i) {
      double g = y_g[i] * out_scale + sc.gyro.white_noise_density[i] * noise_scale * gyro_white[i].Normal();
      double f = y_a[i] * out_scale + sc.accel.white_noise_density[i] * noise_scale * accel_white[i].Normal();
      if (sc.output_increments) {
        g = gyro_q[i](g);
        f = accel_q[i](f);
      } else {
        if (sc.gyro.quantum > 0) g = sc.gyro.quantum * std::nearbyint(g / sc.gyro.quantum);
        if (sc.accel.quantum > 0) f = sc.accel.quantum * std::nearbyint(f / sc.accel.quantum);
      }
      const double g_lim = sc.gyro.range * out_scale, f_lim = sc.accel.range * out_scale;
      if (std::abs(g) > g_lim) g = std::copysign(g_lim, g), status |= io::kImuStatusSaturated;
      if (std::abs(f) > f_lim) f = std::copysign(f_lim, f), status |= io::kImuStatusSaturated;
      rec.gyro[i] = g;
      rec.accel[i] = f;
    }
    // --- Malfunctions ---
    bool dropped = false;
    for (FaultWindow& w : faults) {
      if (k < w.k0 || k > w.k1) continue;
      double* out = w.f.sensor == SensorKind::kGyro ? rec.gyro : rec.accel;
      const double* last = w.f.sensor == SensorKind::kGyro ? last_gyro_out : last_accel_out;
      const double range = (w.f.sensor == SensorKind::kGyro ? sc.gyro.range : sc.accel.range) * out_scale;
      switch (w.f.kind) {
        case FaultKind::kSpike:
          out[w.f.axis] += w.f.magnitude * out_scale;
          break;
        case FaultKind::kStuck:
          if (!w.captured) {
            for (int i = 0; i < 3; ++i) w.held[i] = last[i];
            w.captured = true;
          }
          out[w.f.axis] = w.held[w.f.axis];
          break;
        case FaultKind::kSaturation:
          out[w.f.axis] = w.f.sign * range;
          status |= io::kImuStatusSaturated;
          break;
        case FaultKind::kDropout:
          dropped = true;
          break;
      }
      status |= io::kImuStatusSimulatedFault;
    }
    const Vec3 b_g = sc.gyro.calibration.Bias(T) + truth.gyro_turn_on_bias_radps + gm_g;
    const Vec3 b_a = sc.accel.calibration.Bias(T) + truth.accel_turn_on_bias_mps2 + gm_a;
    if (dropped) {
      flag_next = true;
    } else {
      for (int i = 0; i < 3; ++i) last_gyro_out[i] = rec.gyro[i], last_accel_out[i] = rec.accel[i];
      drive.imu.records.push_back(rec);
      io::ImuTemperature temp;
      for (int i = 0; i < 3; ++i) temp.gyro_degC[i] = temp.accel_degC[i] = static_cast<float>(T);
      drive.imu.temperature.push_back(temp);
      drive.imu.status.push_back(status);
    }
    if (need_state) emit_truth_and_gnss(k, tb, kin, mk, T, b_g, b_a, gm_g, gm_a);
  }

  // Realized fault events.
  for (const FaultWindow& w : faults) {
    FaultEvent e;
    e.kind = w.f.kind;
    e.sensor = w.f.sensor;
    e.axis = w.f.axis;
    e.t_start_ns = t_ns_of(w.k0);
    e.t_end_ns = t_ns_of(w.k1);
    e.samples = w.k1 - w.k0 + 1;
    truth.faults.push_back(e);
  }
  return res;
}

}  // namespace sinsid::sim
