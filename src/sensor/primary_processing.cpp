// Primary processing of sensor signals; equations in docs/primary-processing.md
// (PP §n). The per-sample path (Push -> FilterChannel -> accumulate) uses only
// fixed-size state and never allocates.
#include "sinsid/sensor/primary_processing.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "sinsid/io/validate.hpp"

// PP §9: Push() is compiled twice, for AVX2 and for the baseline x86-64
// target, and the loader picks one (GCC function multi-versioning). AVX2 here
// only means VEX-encoded SSE2 code (three-operand instructions, fewer register
// copies); neither version uses FMA, so both give bit-identical results. Off
// under the sanitizers and for other compilers/architectures.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_ADDRESS__) && \
    !defined(__SANITIZE_UNDEFINED__)
#define SINSID_PP_HOT_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SINSID_PP_HOT_CLONES
#endif

namespace sinsid::sensor {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// E[min(z^2, c^2)] for z ~ N(0,1): consistency factor of the clipped variance (PP eq. 3.4).
double ClippedSecondMoment(double c) {
  const double tail = 2.0 * (1.0 - NormalCdf(c));               // P(|z| > c)
  const double phi_c = std::exp(-0.5 * c * c) / std::sqrt(2.0 * kPi);
  return (1.0 - tail - 2.0 * c * phi_c) + c * c * tail;
}

/// Steady-state Kalman gains of the local linear trend model (PP §4):
/// x = [level, slope], F = [[1,1],[0,1]], H = [1,0], Q = diag(ql, qs) R, R = 1.
void LocalTrendGains(double ql, double qs, double* k1, double* k2) {
  double p00 = 1.0, p01 = 0.0, p11 = 1.0;
  double g1 = 0.0, g2 = 0.0;
  for (int it = 0; it < 1000000; ++it) {
    // Predict: F P F' + Q.
    const double m00 = p00 + 2.0 * p01 + p11 + ql, m01 = p01 + p11, m11 = p11 + qs;
    const double s = m00 + 1.0;
    const double n1 = m00 / s, n2 = m01 / s;
    // Update: (I - K H) M.
    p00 = (1.0 - n1) * m00;
    p01 = (1.0 - n1) * m01;
    p11 = m11 - n2 * m01;
    const bool done = std::fabs(n1 - g1) < 1e-15 && std::fabs(n2 - g2) < 1e-15;
    g1 = n1;
    g2 = n2;
    if (done) break;
  }
  *k1 = g1;
  *k2 = g2;
}

Counteraction ActionFor(const PrimaryProcessingConfig& c, FaultType t) {
  switch (t) {
    case FaultType::kSpike: return c.spike.action;
    case FaultType::kStuck: return c.stuck.action;
    case FaultType::kDropout: return c.dropout.action;
    case FaultType::kSaturation: return c.saturation.action;
    default: return Counteraction::kFlagOnly;
  }
}

}  // namespace

const char* ChannelName(int channel) {
  static constexpr const char* kNames[] = {"gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "imu"};
  return (channel >= 0 && channel <= kNumChannels) ? kNames[channel] : "?";
}

const char* FaultTypeName(FaultType t) {
  switch (t) {
    case FaultType::kSpike: return "spike";
    case FaultType::kStuck: return "stuck";
    case FaultType::kDropout: return "dropout";
    case FaultType::kSaturation: return "saturation";
    case FaultType::kStep: return "step";
    case FaultType::kGoodnessOfFit: return "goodness_of_fit";
    case FaultType::kTimeOrder: return "time_order";
  }
  return "?";
}

const char* FaultActionName(FaultAction a) {
  switch (a) {
    case FaultAction::kFlagged: return "flagged";
    case FaultAction::kReplacedByPrediction: return "replaced_by_prediction";
    case FaultAction::kHeldLastGood: return "held_last_good";
    case FaultAction::kPredictorReset: return "predictor_reset";
    case FaultAction::kSampleDropped: return "sample_dropped";
    case FaultAction::kBridged: return "bridged";
  }
  return "?";
}

int64_t FaultCounts::total_episodes() const {
  int64_t n = 0;
  for (int64_t e : episodes) n += e;
  return n;
}

ImuStreamInfo ImuStreamInfo::FromDrive(const io::Drive& drive) {
  ImuStreamInfo s;
  s.gyro_signal = drive.imu.gyro_signal;
  s.accel_signal = drive.imu.accel_signal;
  s.q_b_s = drive.meta.q_b_s;
  s.raw_rate_hz = drive.meta.imu_rate_hz;
  if (!(s.raw_rate_hz > 0.0)) {
    std::vector<TimeNs> t;
    t.reserve(drive.imu.records.size());
    for (const auto& r : drive.imu.records) t.push_back(r.t_ns);
    s.raw_rate_hz = io::MedianRateHz(t);
  }
  return s;
}

// ---------------------------------------------------------------------------
// Rates

Expected<ImuRateResolution> ResolveImuRates(double measured_hz, const PrimaryProcessingConfig::Decimation& d) {
  if (!(measured_hz > 0.0) || !std::isfinite(measured_hz))
    return BadInput("imu stream", 0, "raw_rate_hz", "raw sample rate must be > 0");
  const double tol = d.nominal_rate_tolerance;
  ImuRateResolution r;
  r.measured_hz = measured_hz;
  r.auto_rate = d.nav_rate_hz == 0.0;
  char buf[400];
  if (r.auto_rate) {
    const double whole_hz = std::round(measured_hz);
    r.nominal_hz = whole_hz >= 1.0 && std::fabs(measured_hz - whole_hz) <= tol * whole_hz ? whole_hz : measured_hz;
    r.decimation = std::max(1, static_cast<int>(std::lround(r.nominal_hz / 100.0)));
  } else {
    const double ratio = measured_hz / d.nav_rate_hz;
    const double n = std::round(ratio);
    if (n < 1.0 || std::fabs(ratio - n) > tol * n) {
      // The nav rates nearest the one asked for that this stream can give.
      const double lo = std::max(1.0, std::floor(ratio)), hi = std::max(1.0, std::ceil(ratio));
      std::snprintf(buf, sizeof buf,
                    "measured IMU rate %.6g Hz is not within %.3g %% of an integer multiple of %.6g Hz; "
                    "use \"auto\" or a rate near %.6g Hz (every %.0f samples) or %.6g Hz (every %.0f)",
                    measured_hz, 100.0 * tol, d.nav_rate_hz, measured_hz / lo, lo, measured_hz / hi, hi);
      return Error{ErrorCode::kBadUsage, "primary processing config", 0, "decimation.nav_rate_hz", buf};
    }
    r.decimation = static_cast<int>(n);
    r.nominal_hz = n * d.nav_rate_hz;
  }
  r.nav_rate_hz = r.nominal_hz / r.decimation;
  return r;
}

// ---------------------------------------------------------------------------
// Construction

Expected<PrimaryProcessor> PrimaryProcessor::Create(const PrimaryProcessingConfig& config,
                                                    const ImuStreamInfo& stream,
                                                    const ImuCalibration& calibration) {
  const std::string where = "primary processing config";
  std::string why;
  if (!config.IsValid(&why)) {
    const auto colon = why.find(':');
    return Error{ErrorCode::kBadUsage, where, 0, why.substr(0, colon),
                 colon == std::string::npos ? why : why.substr(colon + 2)};
  }
  if (!(stream.raw_rate_hz > 0.0) || !std::isfinite(stream.raw_rate_hz))
    return BadInput("imu stream", 0, "raw_rate_hz", "raw sample rate must be > 0");
  auto rates = ResolveImuRates(stream.raw_rate_hz, config.decimation);
  if (!rates) return rates.error();
  for (const auto* tc : {&calibration.gyro, &calibration.accel}) {
    const double det = tc->K(tc->reference_temperature_degC).determinant();
    if (!(std::fabs(det) > 1e-6))
      return BadInput("calibration", 0, tc == &calibration.gyro ? "gyro" : "accel",
                      "K = I + diag(sf) + M is singular");
  }
  PrimaryProcessor p;
  p.cfg_ = config;
  p.stream_ = stream;
  p.calibration_ = calibration;
  p.rates_ = *rates;
  p.Init();
  return p;
}

void PrimaryProcessor::Init() {
  const auto& c = cfg_;
  R_b_s_ = stream_.q_b_s.normalized().toRotationMatrix();
  nominal_dt_ns_ = std::max<TimeNs>(1, static_cast<TimeNs>(std::llround(1e9 / stream_.raw_rate_hz)));
  gap_threshold_ns_ = static_cast<TimeNs>(std::llround(c.dropout.gap_factor * static_cast<double>(nominal_dt_ns_)));
  lambda_scale_ = std::min(1.0, 1.0 / (c.predictor.noise_scale_time_constant_s * stream_.raw_rate_hz));
  // z = e / sigma with sigma2 the EWMA (3.2): sigma2 / var(e) is about
  // chi2_nu / nu with nu = (2 - lambda) / lambda (the EWMA's variance 2 lambda /
  // (2 - lambda) of a Gaussian second moment), so z is Student t_nu, not N(0, 1):
  // PP eq. (3.3). At 50 Hz and 1 s, nu = 99 and the threshold (P_fa 1e-6) 27.2, not 23.9.
  const double nu_scale = (2.0 - lambda_scale_) / lambda_scale_;
  spike_z2_ = StudentTSquaredUpperQuantile(c.spike.false_alarm_probability, nu_scale);
  const double clip = c.predictor.noise_scale_clip_sigma;
  clip2_ = clip * clip;
  inv_kappa_ = 1.0 / ClippedSecondMoment(clip);
  binning_ = NormalBinning(c.gof.bins);
  // Combined test: each statistic at half the window false-alarm probability (PP eq. 3.7).
  gof_chi2_thr_ = ChiSquareUpperQuantile(0.5 * c.gof.false_alarm_probability, c.gof.bins - 1.0);
  gof_omega2_thr_ = CramerVonMisesUpperQuantile(0.5 * c.gof.false_alarm_probability);

  const auto& sm = c.smoothing;
  if (sm.structure == SmootherStructure::kExponential) {
    smooth_k1_ = sm.alpha;
    smooth_k2_ = 0.0;
  } else if (sm.order == 1) {
    const double q = sm.q_over_r_level;  // steady-state local-level gain (PP eq. 4.2)
    smooth_k1_ = 0.5 * (-q + std::sqrt(q * q + 4.0 * q));
    smooth_k2_ = 0.0;
  } else {
    LocalTrendGains(sm.q_over_r_level, sm.q_over_r_slope, &smooth_k1_, &smooth_k2_);
  }

  const double dt_nom_s = 1.0 / stream_.raw_rate_hz;
  const bool gyro_inc = stream_.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = stream_.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  const double sat_factor = 1.0 - c.saturation.relative_margin;
  for (int ch = 0; ch < kNumChannels; ++ch) {
    const bool gyro = ch < 3;
    // Stuck tolerance is applied to the recorded value (increment or rate).
    stuck_tol_[ch] = (gyro ? c.stuck.gyro_tolerance_radps : c.stuck.accel_tolerance_mps2) *
                     ((gyro ? gyro_inc : accel_inc) ? dt_nom_s : 1.0);
    const double lim = gyro ? c.saturation.gyro_limit_radps : c.saturation.accel_limit_mps2;
    sat_limit_[ch] = (c.saturation.enabled && lim > 0.0) ? lim * sat_factor : kInf;
    sat_below_[ch] = std::nextafter(sat_limit_[ch], 0.0);  // |u| >= limit <=> |u| > sat_below_
    const double floor = gyro ? c.predictor.gyro_noise_floor_radps : c.predictor.accel_noise_floor_mps2;
    var_floor_[ch] = floor * floor;
  }
  // Fast path (PP §9): the first sample count at which the noise-scale EWMA
  // weight is lambda (n lambda >= 1, the exact test of FilterChannel) and the
  // tests are on; disabled detectors get thresholds that never fire.
  constexpr int64_t kNever = std::numeric_limits<int64_t>::max();
  const double n_est = 1.0 / lambda_scale_;
  int64_t n_ewma = kNever;  // absurd time constants: slow path only
  if (n_est < 1e15) {
    n_ewma = std::max<int64_t>(1, static_cast<int64_t>(n_est) - 2);
    while (static_cast<double>(n_ewma) * lambda_scale_ < 1.0) ++n_ewma;
  }
  fast_min_accepted_ = std::max<int64_t>(n_ewma, c.predictor.warmup_samples);
  stuck_min_run_ = c.stuck.enabled ? c.stuck.min_samples : kNever;
  stuck_log_pfa_ = std::log(c.stuck.false_alarm_probability);
  run_w_ = 1.0 / c.stuck.run_length_window_runs;
  step_merge_samples_ = static_cast<int64_t>(std::llround(c.step.merge_window_s * stream_.raw_rate_hz));
  for (int ch = 0; ch < kNumChannels; ++ch)
    u_nominal_[static_cast<size_t>(ch)] = (ch < 3 ? gyro_inc : accel_inc) ? stream_.raw_rate_hz : 1.0;
  spike_z2_fast_ = c.spike.enabled ? spike_z2_ : kInf;
  cusum_h_fast_ = c.step.enabled ? c.step.cusum_threshold_sigma : kInf;
  gof_window_fast_ = c.gof.enabled ? static_cast<uint32_t>(c.gof.window_samples) : std::numeric_limits<uint32_t>::max();
  log_.reserve(static_cast<size_t>(c.fault_log.capacity));
  Reset();
}

void PrimaryProcessor::Reset() {
  f_ = {};
  fast_ready_ = false;
  smoother_ready_ = false;
  gof_countdown_ = 0;
  gof_window_start_ = true;
  fast_clean_ = false;
  stuck_restart_lazy_ = false;
  quantum_search_ = true;
  inv_dt_ns_ = 0;
  inv_dt_ = 0.0;
  u_scale_dt_ns_ = 0;
  has_prev_ = false;
  t_prev_ns_ = 0;
  interval_start_ns_ = 0;
  sample_index_ = 0;
  for (size_t i = 0; i < 3; ++i) {
    rate_prev_[i].setZero();
    sum_[i].setZero();
    d_prev_[i].setZero();
  }
  beta_.setZero();
  scul_.setZero();
  n_in_interval_ = 0;
  faulty_in_interval_ = 0;
  mask_in_interval_ = 0;
  gap_in_interval_ = false;
  log_.clear();
  counts_ = {};
  diag_ = {};
  const float tg = static_cast<float>(calibration_.gyro.reference_temperature_degC);
  const float ta = static_cast<float>(calibration_.accel.reference_temperature_degC);
  const float Tg[3] = {tg, tg, tg}, Ta[3] = {ta, ta, ta};
  UpdateCompensation(0, Tg, true);
  UpdateCompensation(1, Ta, true);
  UpdateCompensationLanes();  // also when a reference temperature is not finite
}

void PrimaryProcessor::SetCalibration(const ImuCalibration& calibration) {
  calibration_ = calibration;
  comp_[0].valid = comp_[1].valid = false;
  Reset();
}

// PP §2: per-axis rows of K(T_i) and b_i(T_i); A = R_b_s K^-1, so that
// omega_b = A (u - b). Re-evaluated only when a temperature moved.
void PrimaryProcessor::UpdateCompensation(int triad, const float* T_degC, bool force) {
  auto& cp = comp_[static_cast<size_t>(triad)];
  if (!force && cp.valid) {
    const double thr = cfg_.calibration.temperature_update_threshold_degC;
    bool moved = false;
    for (int i = 0; i < 3; ++i) moved = moved || std::fabs(T_degC[i] - cp.T_degC[static_cast<size_t>(i)]) > thr;
    if (!moved) return;
    // Exactly equal temperatures never trigger (threshold 0 means "on change").
    if (thr == 0.0) {
      bool changed = false;
      for (int i = 0; i < 3; ++i) changed = changed || T_degC[i] != cp.T_degC[static_cast<size_t>(i)];
      if (!changed) return;
    }
  }
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(T_degC[i])) return;  // keep the last valid compensation
  }
  const TriadCalibration& tc = triad == 0 ? calibration_.gyro : calibration_.accel;
  if (!cfg_.calibration.enabled) {
    cp.A = R_b_s_;
    cp.b.setZero();
  } else {
    Mat3 K;
    Vec3 b;
    for (int i = 0; i < 3; ++i) {
      const double T = T_degC[i];
      K.row(i) = tc.K(T).row(i);
      b(i) = tc.Bias(T)(i);
    }
    const double det = K.determinant();
    if (!(std::fabs(det) > 1e-6) && cp.valid) return;  // absurd thermal model: keep the last one
    cp.A = R_b_s_ * K.inverse();
    cp.b = b;
  }
  for (int i = 0; i < 3; ++i) cp.T_degC[static_cast<size_t>(i)] = T_degC[i];
  cp.valid = true;
  UpdateCompensationLanes();
}

void PrimaryProcessor::UpdateCompensationLanes() {
  for (size_t i = 0; i < 3; ++i) {
    for (size_t j = 0; j < 3; ++j) A_lanes_[i][j] = Lanes(comp_[0].A(Eigen::Index(i), Eigen::Index(j)), comp_[1].A(Eigen::Index(i), Eigen::Index(j)));
    b_lanes_[i] = Lanes(comp_[0].b[Eigen::Index(i)], comp_[1].b[Eigen::Index(i)]);
    T_eval_degC_[i] = comp_[0].T_degC[i];
    T_eval_degC_[i + 3] = comp_[1].T_degC[i];
  }
}

// ---------------------------------------------------------------------------
// Fault log

int64_t PrimaryProcessor::LogEvent(const FaultEvent& e) {
  const auto t = static_cast<size_t>(e.type);
  ++counts_.episodes[t];
  ++counts_.episodes_by_channel[e.channel][t];
  if (static_cast<int64_t>(log_.size()) < cfg_.fault_log.capacity) {
    log_.push_back(e);  // capacity reserved at construction: no allocation
    return static_cast<int64_t>(log_.size()) - 1;
  }
  ++counts_.not_logged;
  return -1;
}

void PrimaryProcessor::OpenEpisode(int c, FaultType type, FaultAction action, TimeNs t_ns, int64_t index,
                                   int64_t duration, double statistic, double threshold) {
  auto& f = f_;
  const auto cu = static_cast<size_t>(c);
  FaultEvent e;
  e.t_ns = t_ns;
  e.sample_index = index;
  e.duration_samples = duration;
  e.channel = static_cast<uint8_t>(c);
  e.type = type;
  e.action = action;
  e.statistic = statistic;
  e.threshold = threshold;
  f.open_event[cu] = LogEvent(e);
  f.open_type[cu] = static_cast<int8_t>(type);
  counts_.samples[static_cast<size_t>(type)] += duration;
}

FaultAction PrimaryProcessor::ActionOf(Counteraction a) const {
  switch (a) {
    case Counteraction::kReplaceByPrediction: return FaultAction::kReplacedByPrediction;
    case Counteraction::kHoldLastGood: return FaultAction::kHeldLastGood;
    case Counteraction::kFlagOnly: return FaultAction::kFlagged;
  }
  return FaultAction::kFlagged;
}

// ---------------------------------------------------------------------------
// Robust digital filter of one channel (PP §3, §5). y: recorded value, u: its
// rate equivalent. Returns the cleaned rate-equivalent value.

double PrimaryProcessor::FilterChannel(
    int c, double y, double u, bool invalid, bool gap, TimeNs t_ns, int64_t index, double* predicted,
    int8_t* fault_out) {
  auto& f = f_;
  const auto cu = static_cast<size_t>(c);
  const auto& cfg = cfg_;
  const bool finite = std::isfinite(u);
  const bool robust = cfg.robust_filter_enabled;

  if (!f.init[cu]) {
    *predicted = finite ? u : 0.0;
    if (!finite || (invalid && robust && cfg.dropout.enabled)) {
      // Nothing known yet: the value is unusable and no prediction exists.
      *fault_out = static_cast<int8_t>(FaultType::kDropout);
      OpenEpisode(c, FaultType::kDropout, FaultAction::kReplacedByPrediction, t_ns, index, 1, 0.0, 0.0);
      return 0.0;
    }
    f.level[cu] = u;
    f.slope[cu] = 0.0;
    f.last_good[cu] = u;
    f.stuck_ref[cu] = y;
    f.stuck_run[cu] = 1;
    f.stuck_start_index[cu] = index;
    f.stuck_start_t_ns[cu] = t_ns;
    f.stuck_need[cu] = stuck_min_run_;
    f.stuck_evaluated[cu] = false;
    f.quantum[cu] = f.q_search[cu] = kInf;
    f.q_cand[cu] = 0.0;
    f.q_cand_n[cu] = f.q_misses[cu] = 0;
    f.var_floor[cu] = var_floor_[cu];
    f.run_excess[cu] = 0.0;
    f.run_deficit[cu] = 1.0;
    f.step_event[cu] = f.step_until[cu] = -1;
    f.snap_level[cu] = u;
    f.snap_slope[cu] = 0.0;
    f.snap_var[cu] = 0.0;
    f.n_accepted[cu] = 1;
    f.init[cu] = true;
    f.open_type[cu] = -1;
    f.open_event[cu] = -1;
    *fault_out = -1;
    return u;
  }

  if (!robust) {
    // Filter off: only non-finite values are caught (held), so that a NaN
    // never reaches the navigation increments.
    *predicted = f.last_good[cu];
    if (!finite) {
      *fault_out = static_cast<int8_t>(FaultType::kDropout);
      if (f.open_type[cu] == static_cast<int8_t>(FaultType::kDropout)) {
        if (f.open_event[cu] >= 0) ++log_[static_cast<size_t>(f.open_event[cu])].duration_samples;
        ++counts_.samples[static_cast<size_t>(FaultType::kDropout)];
      } else {
        OpenEpisode(c, FaultType::kDropout, FaultAction::kHeldLastGood, t_ns, index, 1, 0.0, 0.0);
      }
      return f.last_good[cu];
    }
    f.open_type[cu] = -1;
    f.open_event[cu] = -1;
    f.last_good[cu] = u;
    *fault_out = -1;
    return u;
  }

  const bool trend = cfg.predictor.model == PredictorModel::kLocalTrend;
  if (gap && finite && !invalid) {
    // After a time gap the one-step predictor is meaningless: restart its level.
    f.level[cu] = u;
    f.slope[cu] = 0.0;
  }
  double p = f.level[cu] + f.slope[cu];  // PP eq. (3.1); slope stays 0 for the local level

  int8_t fault = -1;
  double stat = 0.0, thr = 0.0;
  if (!finite || (invalid && cfg.dropout.enabled)) {
    fault = static_cast<int8_t>(FaultType::kDropout);
  } else if (std::fabs(u) >= sat_limit_[static_cast<size_t>(c)]) {
    fault = static_cast<int8_t>(FaultType::kSaturation);
    stat = std::fabs(u);
    thr = sat_limit_[static_cast<size_t>(c)];
  }
  const bool warm = f.n_accepted[cu] >= cfg.predictor.warmup_samples;
  bool run_restarted = false;
  double step = 0.0;  // |y - y_ref| when the run restarted: a quantum candidate if the sample is accepted
  if (finite && !invalid) {
    const double dy = std::fabs(y - f.stuck_ref[cu]);
    if (dy <= stuck_tol_[cu]) {
      ++f.stuck_run[cu];
    } else {
      step = dy;
      EndRun(cu, f.stuck_run[cu]);
      f.stuck_ref[cu] = y;
      f.stuck_run[cu] = 1;
      f.stuck_start_index[cu] = index;
      f.stuck_start_t_ns[cu] = t_ns;
      f.stuck_need[cu] = stuck_min_run_;
      f.stuck_evaluated[cu] = false;
      run_restarted = true;
    }
    if (fault < 0 && cfg.stuck.enabled && f.stuck_run[cu] >= f.stuck_need[cu]) {
      // The run reached min_samples: evaluate once (warm, i.e. with a noise
      // scale) how long it must last to be implausible (PP §5.6).
      if (!f.stuck_evaluated[cu] && warm) {
        f.stuck_need[cu] = StuckRunNeeded(c);
        f.stuck_evaluated[cu] = true;
      }
    }
    if (fault < 0 && cfg.stuck.enabled && f.stuck_evaluated[cu] && f.stuck_run[cu] >= f.stuck_need[cu]) {
      fault = static_cast<int8_t>(FaultType::kStuck);
      stat = static_cast<double>(f.stuck_run[cu]);
      thr = static_cast<double>(f.stuck_need[cu]);
      if (f.stuck_run[cu] == f.stuck_need[cu]) {
        // Detection: rewind the predictor to the start of the run and coast
        // from there, so the replacement does not follow the stuck value.
        f.level[cu] = f.snap_level[cu];
        f.slope[cu] = f.snap_slope[cu];
        f.var[cu] = f.snap_var[cu];
        for (int64_t k = 1; k < f.stuck_run[cu]; ++k) {
          f.level[cu] += f.slope[cu];
          f.slope[cu] *= cfg.predictor.slope_decay_during_fault;
        }
        p = f.level[cu] + f.slope[cu];
      }
    }
  }

  const double e = finite ? u - p : 0.0;
  double z = e * f.inv_scale[cu];
  bool reset = false;
  if (fault < 0 && !gap && warm && cfg.spike.enabled) {
    if (z * z > spike_z2_) {  // PP eq. (3.3)
      if (index <= f.step_until[cu] && cfg.step.enabled) {
        reset = true;  // still in the transient of a step: restart at once (PP §5.5)
        stat = z * z;
      } else if (++f.outlier_run[cu] > cfg.spike.max_length_samples) {
        reset = true;
        stat = z * z;
      } else {
        fault = static_cast<int8_t>(FaultType::kSpike);
        stat = z * z;
        thr = spike_z2_;
      }
    } else {
      f.outlier_run[cu] = 0;
    }
  }

  *predicted = p;
  *fault_out = fault;
  if (fault >= 0) {
    // Counteraction; the predictor coasts (PP §5).
    f.level[cu] = p;
    f.slope[cu] *= cfg.predictor.slope_decay_during_fault;
    const auto type = static_cast<FaultType>(fault);
    Counteraction act = ActionFor(cfg, type);
    if (!finite && act == Counteraction::kFlagOnly) act = Counteraction::kReplaceByPrediction;
    double clean = act == Counteraction::kReplaceByPrediction ? p
                   : act == Counteraction::kHoldLastGood     ? f.last_good[cu]
                                                             : u;
    if (type == FaultType::kSaturation && !(std::fabs(clean) >= std::fabs(u) && clean * u > 0.0)) {
      // The true value is at least the recorded (limit) value in magnitude (PP §5.3).
      clean = u;
    }
    if (type == FaultType::kSpike) f.withheld[cu] += u - clean;
    if (f.open_type[cu] == fault) {
      if (f.open_event[cu] >= 0) ++log_[static_cast<size_t>(f.open_event[cu])].duration_samples;
      ++counts_.samples[static_cast<size_t>(fault)];
    } else if (type == FaultType::kStuck) {
      OpenEpisode(c, type, ActionOf(act), f.stuck_start_t_ns[cu], f.stuck_start_index[cu], f.stuck_run[cu], stat, thr);
    } else {
      OpenEpisode(c, type, ActionOf(act), t_ns, index, 1, stat, thr);
    }
    return clean;
  }

  if (reset) {
    // Persistent outliers: a level change larger than the spike threshold.
    // The open spike episode is re-classified as a step; the predictor
    // restarts at the new level and this sample is accepted (PP §5.5).
    if (f.open_type[cu] != static_cast<int8_t>(FaultType::kSpike) && ContinueStep(cu, index)) {
      // Same episode as the last step (PP §5.5): nothing new in the log.
    } else if (f.open_type[cu] == static_cast<int8_t>(FaultType::kSpike)) {
      const auto spike = static_cast<size_t>(FaultType::kSpike), step = static_cast<size_t>(FaultType::kStep);
      int64_t dur = cfg.spike.max_length_samples;
      if (f.open_event[cu] >= 0) {
        auto& ev = log_[static_cast<size_t>(f.open_event[cu])];
        ev.type = FaultType::kStep;
        ev.action = FaultAction::kPredictorReset;
        dur = ev.duration_samples;
      }
      --counts_.episodes[spike];
      ++counts_.episodes[step];
      --counts_.episodes_by_channel[static_cast<size_t>(c)][spike];
      ++counts_.episodes_by_channel[static_cast<size_t>(c)][step];
      counts_.samples[spike] -= dur;
      counts_.samples[step] += dur;
      f.step_event[cu] = f.open_event[cu];
      f.step_until[cu] = index + step_merge_samples_;
    } else {
      OpenEpisode(c, FaultType::kStep, FaultAction::kPredictorReset, t_ns, index, 0, stat, spike_z2_);
      f.step_event[cu] = f.open_event[cu];
      f.step_until[cu] = index + step_merge_samples_;
    }
    f.level[cu] = u;
    f.slope[cu] = 0.0;
    f.outlier_run[cu] = 0;
    f.cusum_pos[cu] = f.cusum_neg[cu] = 0.0;
    f.open_type[cu] = -1;
    f.open_event[cu] = -1;
    f.last_good[cu] = u;
    *predicted = u;
    // The samples replaced while this looked like a spike were the start of
    // the step, i.e. good data: return what was withheld with this sample, so
    // the integrated increment (attitude, velocity) is not shifted by the
    // replacements (a 2-sample onset at 50 Hz in a manoeuvre: ~50 urad).
    const double out = u + f.withheld[cu];
    f.withheld[cu] = 0.0;
    return out;
  }

  // Accepted sample: quantum estimate (PP §5.6), predictor (PP eq. 3.1) and robust scale (PP eq. 3.4).
  if (run_restarted) QuantumStep(cu, step);
  f.withheld[cu] = 0.0;  // a spike episode that ended here was a spike
  f.open_type[cu] = -1;
  f.open_event[cu] = -1;
  f.level[cu] = p + cfg.predictor.alpha * e;
  if (trend) f.slope[cu] += cfg.predictor.beta * e;
  // Running mean during the first 1/lambda samples, then the EWMA (no division once warm).
  const double lam = static_cast<double>(f.n_accepted[cu]) * lambda_scale_ >= 1.0
                         ? lambda_scale_
                         : 1.0 / static_cast<double>(f.n_accepted[cu]);
  double e2 = e * e;
  if (warm) e2 = std::min(e2, clip2_ * f.var[cu]) * inv_kappa_;
  f.var[cu] += lam * (e2 - f.var[cu]);
  f.inv_scale[cu] = 1.0 / std::sqrt(std::max(f.var[cu], f.var_floor[cu]));
  ++f.n_accepted[cu];
  f.last_good[cu] = u;
  if (run_restarted) {
    f.snap_level[cu] = f.level[cu];
    f.snap_slope[cu] = f.slope[cu];
    f.snap_var[cu] = f.var[cu];
  }

  if (warm && cfg.step.enabled) {
    // Two-sided CUSUM on the normalized residual (PP eq. 5.1); the onset
    // estimate is the last sample where the statistic was zero.
    const double k = cfg.step.cusum_drift_sigma, h = cfg.step.cusum_threshold_sigma;
    if (f.cusum_pos[cu] <= 0.0) { f.cusum_pos_start[cu] = index; f.cusum_pos_t_ns[cu] = t_ns; }
    if (f.cusum_neg[cu] <= 0.0) { f.cusum_neg_start[cu] = index; f.cusum_neg_t_ns[cu] = t_ns; }
    f.cusum_pos[cu] = std::max(0.0, f.cusum_pos[cu] + z - k);
    f.cusum_neg[cu] = std::max(0.0, f.cusum_neg[cu] - z - k);
    if ((f.cusum_pos[cu] > h || f.cusum_neg[cu] > h) && ContinueStep(cu, index)) {
      // The tail of a recent step (same episode, PP §5.5): accept the level, no new event.
      const bool pos = f.cusum_pos[cu] > h;
      const double g = pos ? f.cusum_pos[cu] : f.cusum_neg[cu];
      const int64_t n = index - (pos ? f.cusum_pos_start[cu] : f.cusum_neg_start[cu]) + 1;
      const double shift = (k + g / static_cast<double>(n)) / f.inv_scale[cu];
      f.level[cu] += pos ? shift : -shift;
      f.cusum_pos[cu] = f.cusum_neg[cu] = 0.0;
    } else if (f.cusum_pos[cu] > h || f.cusum_neg[cu] > h) {
      const bool pos = f.cusum_pos[cu] > h;
      FaultEvent ev;
      ev.t_ns = pos ? f.cusum_pos_t_ns[cu] : f.cusum_neg_t_ns[cu];
      ev.sample_index = pos ? f.cusum_pos_start[cu] : f.cusum_neg_start[cu];
      ev.duration_samples = index - ev.sample_index + 1;
      ev.channel = static_cast<uint8_t>(c);
      ev.type = FaultType::kStep;
      ev.action = FaultAction::kPredictorReset;
      ev.statistic = pos ? f.cusum_pos[cu] : f.cusum_neg[cu];
      ev.threshold = h;
      f.step_event[cu] = LogEvent(ev);
      f.step_until[cu] = index + step_merge_samples_;
      ++counts_.samples[static_cast<size_t>(FaultType::kStep)];
      // Accept the new level: shift estimate k + g / N (in scale units) since
      // the onset (PP eq. 5.2), so that the alarm does not repeat.
      const double shift = (k + ev.statistic / static_cast<double>(ev.duration_samples)) / f.inv_scale[cu];
      f.level[cu] += pos ? shift : -shift;
      f.cusum_pos[cu] = f.cusum_neg[cu] = 0.0;
    }
  }
  if (warm && cfg.gof.enabled) {
    // Windowed chi2 / omega2 test of the normalized residuals (PP §3.4).
    if (f.gof_n[cu] == 0) { f.gof_start_index[cu] = index; f.gof_start_t_ns[cu] = t_ns; }
    ++f.gof_counts[cu][static_cast<size_t>(binning_.Bin(z))];
    if (++f.gof_n[cu] == static_cast<uint32_t>(cfg.gof.window_samples)) {
      const auto st = binning_.Evaluate(std::span<const uint32_t>(f.gof_counts[cu].data(), kMaxGofBins));
      const double r_chi2 = st.chi2 / gof_chi2_thr_, r_omega2 = st.omega2 / gof_omega2_thr_;
      // A residual scale below one quantum: z takes a few discrete values and
      // a Gaussian goodness of fit says nothing about the sensor (PP §5.6).
      const double q_u = f.quantum[cu] * u_nominal_[cu];
      const bool quantization_dominated = std::isfinite(q_u) && q_u * q_u > f.var[cu];
      if ((r_chi2 > 1.0 || r_omega2 > 1.0) && !quantization_dominated) {
        FaultEvent ev;
        ev.t_ns = f.gof_start_t_ns[cu];
        ev.sample_index = f.gof_start_index[cu];
        ev.duration_samples = index - f.gof_start_index[cu] + 1;
        ev.channel = static_cast<uint8_t>(c);
        ev.type = FaultType::kGoodnessOfFit;
        ev.action = FaultAction::kFlagged;
        ev.statistic = r_chi2 >= r_omega2 ? st.chi2 : st.omega2;
        ev.threshold = r_chi2 >= r_omega2 ? gof_chi2_thr_ : gof_omega2_thr_;
        LogEvent(ev);
        counts_.samples[static_cast<size_t>(FaultType::kGoodnessOfFit)] += ev.duration_samples;
      }
      f.gof_n[cu] = 0;
      f.gof_counts[cu].fill(0);
    }
  }
  return u;
}

// Recurrent smoothing (PP §4).
double PrimaryProcessor::Smooth(int c, double x) {
  auto& f = f_;
  const auto cu = static_cast<size_t>(c);
  if (!f.smoother_init[cu]) {
    f.s1[cu] = x;
    f.s2[cu] = cfg_.smoothing.structure == SmootherStructure::kExponential ? x : 0.0;
    f.smoother_init[cu] = true;
    return x;
  }
  const auto& sm = cfg_.smoothing;
  if (sm.structure == SmootherStructure::kExponential) {
    f.s1[cu] += smooth_k1_ * (x - f.s1[cu]);
    if (sm.order == 1) return f.s1[cu];
    f.s2[cu] += smooth_k1_ * (f.s1[cu] - f.s2[cu]);  // Brown: level = 2 s1 - s2
    return 2.0 * f.s1[cu] - f.s2[cu];
  }
  if (sm.order == 1) {
    f.s1[cu] += smooth_k1_ * (x - f.s1[cu]);
    return f.s1[cu];
  }
  const double pred = f.s1[cu] + f.s2[cu];  // local linear trend: s1 level, s2 slope
  const double e = x - pred;
  f.s1[cu] = pred + smooth_k1_ * e;
  f.s2[cu] += smooth_k2_ * e;
  return f.s1[cu];
}

void PrimaryProcessor::UpdateFastReady() {
  const bool robust = cfg_.robust_filter_enabled;
  bool ready = true;
  for (size_t c = 0; c < kNumChannels; ++c) ready = ready && f_.init[c] && (!robust || f_.n_accepted[c] >= fast_min_accepted_);
  fast_ready_ = ready;
}

// Fast path with the robust filter off (PP §9): finite values pass unchanged;
// false (nothing changed) when a value is not finite.
__attribute__((always_inline)) inline bool PrimaryProcessor::FilterOffFast(const double* u_in) {
  using Array6d = Eigen::Array<double, kNumChannels, 1>;
  using CMap6 = Eigen::Map<const Array6d, Eigen::Aligned16>;
  using Map6 = Eigen::Map<Array6d, Eigen::Aligned16>;
  using Map6U = Eigen::Map<Array6d>;
  const CMap6 u(u_in);
  if (!std::isfinite(u.sum())) return false;
  Map6 last_good(f_.last_good.data());
  Map6U(diag_.predicted.data()) = last_good;
  Map6U(diag_.z.data()) = (u - last_good) * CMap6(f_.inv_scale.data());
  Map6U(diag_.cleaned.data()) = u;
  last_good = u;
  if (!fast_clean_) {
    diag_.fault.fill(-1);
    f_.outlier_run.fill(0);
    f_.withheld.fill(0.0);
    f_.open_type.fill(-1);
    f_.open_event.fill(-1);
    fast_clean_ = true;
  }
  return true;
}

// Fast path of the robust filter (PP §9): the common sample on which every
// channel is accepted and no detector or periodic task is due. All candidate
// updates are computed first, the six channels together as Eigen arrays
// (three SSE2 packets each); they are committed only when no channel trips,
// otherwise nothing is changed and Push() runs FilterChannel() per channel
// (except the required length of a stuck run, evaluated once per run: it is
// the value FilterChannel would compute, see below). The arithmetic is that
// of the accepted-sample branch of FilterChannel() (same operations in the
// same order; Eigen's min/max/sqrt/division packets are the IEEE operations
// of std::min/max/sqrt and /), so both paths give bit-identical results.
__attribute__((always_inline)) inline bool PrimaryProcessor::FilterFast(const double* y_in, const double* u_in, TimeNs t_ns, int64_t index) {
  using Array6d = Eigen::Array<double, kNumChannels, 1>;
  using Map6 = Eigen::Map<Array6d, Eigen::Aligned16>;
  using CMap6 = Eigen::Map<const Array6d, Eigen::Aligned16>;
  using Map6U = Eigen::Map<Array6d>;  // the diagnostic arrays need not be 16-byte aligned
  auto& f = f_;
  const auto& pc = cfg_.predictor;
  const CMap6 y(y_in), u(u_in);
  Map6 level(f.level.data()), slope(f.slope.data()), var(f.var.data()), inv_scale(f.inv_scale.data());
  Map6 cusum_pos(f.cusum_pos.data()), cusum_neg(f.cusum_neg.data());

  const Array6d p = level + slope;  // PP eq. (3.1)
  const Array6d e = u - p;
  const Array6d z = e * inv_scale;  // PP eq. (3.3)
  const Array6d z2 = z * z;
  // Non-finite values (and absurd magnitudes whose sum overflows) go to the slow path.
  if (!std::isfinite(u.sum() + z2.sum())) return false;
  const Array6d cp = Array6d::Zero().max(cusum_pos + z - cfg_.step.cusum_drift_sigma);  // PP eq. (5.1)
  const Array6d cn = Array6d::Zero().max(cusum_neg - z - cfg_.step.cusum_drift_sigma);
  // One test for spike, CUSUM and saturation: each "excess" is > 0 exactly
  // when its detector fires (a - b > 0 <=> a > b for finite doubles;
  // |u| >= limit <=> |u| > the largest double below the limit).
  const Array6d sat = u.abs() - CMap6(sat_below_.data());
  const Array6d excess = (z2 - spike_z2_fast_).max(cp - cusum_h_fast_).max(cn - cusum_h_fast_).max(sat);
  if (excess.maxCoeff() > 0.0 || gof_countdown_ == 0) return false;
  // Stuck: a channel continues its constant run when |y - y_ref| <= tol; the
  // slow path takes over when a run reaches the length of its next test.
  const Array6d dy = (y - CMap6(f.stuck_ref.data())).abs();
  const Array6d d_stuck = dy - CMap6(stuck_tol_.data());
  const bool all_restart = d_stuck.minCoeff() > 0.0;
  if (!all_restart) {
    if (stuck_restart_lazy_) MaterializeStuckRestart();
    for (size_t c = 0; c < kNumChannels; ++c) {
      if (d_stuck[static_cast<Eigen::Index>(c)] > 0.0 || f.stuck_run[c] + 1 < f.stuck_need[c]) continue;
      if (f.stuck_evaluated[c]) return false;  // the run reaches its required length: FilterChannel declares it
      // First test of this run (PP §5.6): the required length depends only on
      // the run statistics, which this sample does not change, so it is the
      // value FilterChannel would compute; most runs then stay on the fast path.
      f.stuck_need[c] = StuckRunNeeded(static_cast<int>(c));
      f.stuck_evaluated[c] = true;
      if (f.stuck_run[c] + 1 >= f.stuck_need[c]) return false;
    }
  }

  // Accepted on every channel. Quantum estimates first (they raise the
  // variance floor used below, as in FilterChannel), then predictor and
  // robust scale (PP eq. 3.1, 3.2).
  // Some channel has a quantum candidate: tol < dy < q_search <=> min(dy - tol, q_search - dy) > 0.
  if (quantum_search_ && d_stuck.min(CMap6(f.q_search.data()) - dy).maxCoeff() > 0.0) {
    for (size_t c = 0; c < kNumChannels; ++c)
      if (d_stuck[static_cast<Eigen::Index>(c)] > 0.0) QuantumStep(c, dy[static_cast<Eigen::Index>(c)]);
  }
  const Array6d e2 = (e * e).min(clip2_ * var) * inv_kappa_;
  level = p + pc.alpha * e;
  if (pc.model == PredictorModel::kLocalTrend) slope += pc.beta * e;
  var += lambda_scale_ * (e2 - var);
  inv_scale = var.max(CMap6(f.var_floor.data())).sqrt().inverse();
  Map6(f.last_good.data()) = u;
  Map6U(diag_.predicted.data()) = p;
  Map6U(diag_.cleaned.data()) = u;
  Map6U(diag_.z.data()) = e * inv_scale;
  if (!fast_clean_) {  // still as the last fast-path sample left them otherwise
    diag_.fault.fill(-1);
    f.outlier_run.fill(0);
    f.withheld.fill(0.0);
    f.open_type.fill(-1);
    f.open_event.fill(-1);
    fast_clean_ = true;
  }
  // f.n_accepted is not counted here: it is compared only with thresholds
  // <= fast_min_accepted_, which every channel has passed.
  if (all_restart) {
    Map6(f.stuck_ref.data()) = y;
    // Every run ended: with the lazy restart pending they were all one sample long.
    if (stuck_restart_lazy_) {  // EndRun(c, 1) on every channel
      for (size_t c = 0; c < kNumChannels; ++c) {  // plain loop: the Eigen scalar-product kernel is not inlined here
        f.run_excess[c] = DecayRunStat(f.run_excess[c]);
        f.run_deficit[c] = DecayRunStat(f.run_deficit[c]);
      }
    } else {
      for (size_t c = 0; c < kNumChannels; ++c) EndRun(c, f.stuck_run[c]);
    }
    // The constant run restarts on every channel: the run start and the
    // predictor snapshot (PP §5) are this sample and the state just
    // committed; they are written only when needed (MaterializeStuckRestart).
    stuck_restart_lazy_ = true;
    stuck_restart_index_ = index;
    stuck_restart_t_ns_ = t_ns;
  } else {
    for (size_t c = 0; c < kNumChannels; ++c) {
      if (d_stuck[static_cast<Eigen::Index>(c)] > 0.0) {
        EndRun(c, f.stuck_run[c]);
        f.stuck_ref[c] = y[static_cast<Eigen::Index>(c)];
        f.stuck_run[c] = 1;
        f.stuck_need[c] = stuck_min_run_;
        f.stuck_evaluated[c] = false;
        f.stuck_start_index[c] = index;
        f.stuck_start_t_ns[c] = t_ns;
        f.snap_level[c] = f.level[c];
        f.snap_slope[c] = f.slope[c];
        f.snap_var[c] = f.var[c];
      } else {
        ++f.stuck_run[c];
      }
    }
  }
  if (cfg_.step.enabled) {
    for (size_t c = 0; c < kNumChannels; ++c) {  // onset estimates: last sample with g = 0 (branch-free selects)
      const bool pos0 = f.cusum_pos[c] <= 0.0, neg0 = f.cusum_neg[c] <= 0.0;
      f.cusum_pos_start[c] = pos0 ? index : f.cusum_pos_start[c];
      f.cusum_pos_t_ns[c] = pos0 ? t_ns : f.cusum_pos_t_ns[c];
      f.cusum_neg_start[c] = neg0 ? index : f.cusum_neg_start[c];
      f.cusum_neg_t_ns[c] = neg0 ? t_ns : f.cusum_neg_t_ns[c];
    }
    cusum_pos = cp;
    cusum_neg = cn;
  }
  if (cfg_.gof.enabled) {
    // Cell of the 1/512-sigma grid (NormalBinning::Cell, branch-free clamp), then its bin (PP §3.4).
    const Array6d cell = ((z + NormalBinning::kHalfRange) * NormalBinning::kCellsPerSigma)
                             .max(0.0)
                             .min(static_cast<double>(NormalBinning::kCells - 1));
    if (gof_window_start_) {  // a window starts on some channel
      for (size_t c = 0; c < kNumChannels; ++c) {
        if (f.gof_n[c] == 0) {
          f.gof_start_index[c] = index;
          f.gof_start_t_ns[c] = t_ns;
        }
      }
      gof_window_start_ = false;
    }
    for (size_t c = 0; c < kNumChannels; ++c) {
      ++f.gof_counts[c][static_cast<size_t>(binning_.BinOfCell(static_cast<int>(cell[static_cast<Eigen::Index>(c)])))];
      ++f.gof_n[c];
    }
    --gof_countdown_;
  }
  return true;
}

// Writes the run start and predictor snapshot that the fast path left
// implicit (all runs restarted at stuck_restart_index_; the predictor has not
// changed since). Called before anything reads or updates them.
void PrimaryProcessor::MaterializeStuckRestart() {
  auto& f = f_;
  f.stuck_run.fill(1);
  f.stuck_start_index.fill(stuck_restart_index_);
  f.stuck_start_t_ns.fill(stuck_restart_t_ns_);
  f.snap_level = f.level;
  f.snap_slope = f.slope;
  f.snap_var = f.var;
  f.stuck_need.fill(stuck_min_run_);
  f.stuck_evaluated.fill(false);
  stuck_restart_lazy_ = false;
}

// PP §5.6: shortest implausible run of equal values on channel c. The runs
// of a quantized noisy signal have a roughly geometric tail whose scale grows
// with quantum / noise; it is measured rather than modelled, from the
// channel's own mean run length m (bias-corrected EWMA; runs declared stuck
// count with their required length, see EndRun), so that it holds for any quantizer (rounding, residual carried
// to the next sample as in integrating digital IMUs) and noise law. The
// longest runs of such data are longer than m suggests (they start from the
// cell centre, and the stickiest level dominates), hence the tail factor k:
// excess mean k (m - 1), p = 1 - 1/(1 + k (m - 1)), stuck when
// p^(L-1) < false_alarm_probability. Continuous data (m = 1): min_samples.
// Before any run has ended the channel has not changed since its first
// sample and nothing is known of its law: it is stuck after ten warm-up
// lengths.
int64_t PrimaryProcessor::StuckRunNeeded(int c) const {
  constexpr int64_t kNever = std::numeric_limits<int64_t>::max();
  const auto cu = static_cast<size_t>(c);
  if (!(stuck_log_pfa_ < 0.0)) return stuck_min_run_;  // test off
  if (!(f_.run_deficit[cu] < 1.0)) return std::max<int64_t>(stuck_min_run_, 10 * int64_t{cfg_.predictor.warmup_samples});
  const double mean_excess = f_.run_excess[cu] / (1.0 - f_.run_deficit[cu]);  // mean run length - 1
  const double tail_mean = 1.0 + cfg_.stuck.run_length_tail_factor * std::max(0.0, mean_excess);
  const double log_p = std::log1p(-1.0 / tail_mean);  // ln p of the geometric tail, accurate near p = 1
  if (!(log_p < 0.0)) return stuck_min_run_;          // tail_mean = 1: no repetitions
  const double L = std::ceil(1.0 + stuck_log_pfa_ / log_p);
  if (!(L < 1e15)) return kNever;
  return std::max(stuck_min_run_, static_cast<int64_t>(L));
}

// PP §5.5: a step at sample `index` within step.merge_window_s of the last
// one on channel c continues that episode (a manoeuvre onset with its
// transient, or a sensor step, is one event): the logged event is extended
// to this sample and its merge window renewed. False when it is a new step.
bool PrimaryProcessor::ContinueStep(size_t c, int64_t index) {
  auto& f = f_;
  if (!(index <= f.step_until[c])) return false;
  if (f.step_event[c] >= 0) {
    auto& ev = log_[static_cast<size_t>(f.step_event[c])];
    counts_.samples[static_cast<size_t>(FaultType::kStep)] += std::max<int64_t>(0, index - ev.sample_index + 1 - ev.duration_samples);
    ev.duration_samples = std::max(ev.duration_samples, index - ev.sample_index + 1);
  }
  f.step_until[c] = index + step_merge_samples_;
  return true;
}

// A constant run of `length` samples ended on channel c: it updates the mean
// run length. A run declared stuck counts with its required length (a
// censored value: the law's tail reaches at least there), so that one fault
// hardly changes the statistic, while a channel whose long runs were all
// declared stuck still learns them (each raises the next requirement by a
// factor ~ k ln(1/P) / 2, so a false alarm does not repeat).
void PrimaryProcessor::EndRun(size_t c, int64_t length) {
  auto& f = f_;
  if (f.stuck_evaluated[c] && length > f.stuck_need[c]) length = f.stuck_need[c];
  f.run_excess[c] = DecayRunStat(f.run_excess[c]) + run_w_ * static_cast<double>(length - 1);
  f.run_deficit[c] = DecayRunStat(f.run_deficit[c]);
}

// Quantum estimate of channel c (PP §5.6) from a step between accepted
// samples: a step smaller than the current quantum becomes the quantum once
// three such steps in succession are equal (to 1e-6, for quanta held as
// decimal multiples),
// so isolated odd values (a saturated sample, a time-jittered increment)
// do not count; continuous data never repeat a step and the search stops
// after kQuantumMisses candidates. Quantization noise has variance q^2 / 12
// (uniform error), so the residual scale is floored there: a one-quantum
// step of a quiet quantized channel (|z| <= sqrt(12)) is never a spike.
void PrimaryProcessor::QuantumStep(size_t c, double step) {
  constexpr int32_t kQuantumConfirmations = 3, kQuantumMisses = 4096;
  auto& f = f_;
  if (!(step < f.q_search[c])) return;
  if (std::fabs(step - f.q_cand[c]) <= 1e-6 * step) {
    if (++f.q_cand_n[c] < kQuantumConfirmations) return;
    f.quantum[c] = f.q_search[c] = f.q_cand[c];
    f.q_cand_n[c] = 0;
    const double q_u = f.quantum[c] * u_nominal_[c];
    f.var_floor[c] = std::max(var_floor_[c], q_u * q_u / 12.0);
    return;
  }
  f.q_cand[c] = step;
  f.q_cand_n[c] = 1;
  if (++f.q_misses[c] > kQuantumMisses) {
    f.q_search[c] = 0.0;
    quantum_search_ = false;
    for (size_t k = 0; k < kNumChannels; ++k) quantum_search_ = quantum_search_ || f.q_search[k] > 0.0;
  }
}

// GoF bookkeeping of the fast path after a slow-path sample: samples until the
// first channel's window is complete, and whether a window starts next.
void PrimaryProcessor::UpdateGofSchedule() {
  if (!cfg_.gof.enabled) {
    gof_countdown_ = std::numeric_limits<int64_t>::max();
    gof_window_start_ = false;
    return;
  }
  int64_t due = std::numeric_limits<int64_t>::max();
  bool start = false;
  for (size_t c = 0; c < kNumChannels; ++c) {
    due = std::min<int64_t>(due, static_cast<int64_t>(cfg_.gof.window_samples) - 1 - f_.gof_n[c]);
    start = start || f_.gof_n[c] == 0;
  }
  gof_countdown_ = due;
  gof_window_start_ = start;
}

// Recurrent smoothing of all channels (PP §4), the structure switch hoisted
// out of the channel loop.
void PrimaryProcessor::SmoothAll(const double* x, double* out) {
  if (!smoother_ready_) {
    bool ready = true;
    for (int c = 0; c < kNumChannels; ++c) {
      out[c] = Smooth(c, x[c]);
      ready = ready && f_.smoother_init[static_cast<size_t>(c)];
    }
    smoother_ready_ = ready;
    return;
  }
  auto& f = f_;
  const auto& sm = cfg_.smoothing;
  const double k1 = smooth_k1_, k2 = smooth_k2_;
  if (sm.order == 1) {  // exponential and local-level Kalman share the recursion
    for (size_t c = 0; c < kNumChannels; ++c) {
      f.s1[c] += k1 * (x[c] - f.s1[c]);
      out[c] = f.s1[c];
    }
  } else if (sm.structure == SmootherStructure::kExponential) {
    for (size_t c = 0; c < kNumChannels; ++c) {
      f.s1[c] += k1 * (x[c] - f.s1[c]);
      f.s2[c] += k1 * (f.s1[c] - f.s2[c]);  // Brown: level = 2 s1 - s2
      out[c] = 2.0 * f.s1[c] - f.s2[c];
    }
  } else {
    for (size_t c = 0; c < kNumChannels; ++c) {
      const double pred = f.s1[c] + f.s2[c];  // local linear trend: s1 level, s2 slope
      const double e = x[c] - pred;
      f.s1[c] = pred + k1 * e;
      f.s2[c] += k2 * e;
      out[c] = f.s1[c];
    }
  }
}

// ---------------------------------------------------------------------------
// Per-sample processing

SINSID_PP_HOT_CLONES bool PrimaryProcessor::Push(const io::ImuRecord& r, const io::ImuTemperature* temperature,
                                                 uint16_t status, NavIncrement* out) {
  const int64_t index = sample_index_++;
  diag_.t_ns = r.t_ns;
  diag_.sample_index = index;

  TimeNs dt_ns = nominal_dt_ns_;
  bool gap = false;
  if (has_prev_) {
    dt_ns = r.t_ns - t_prev_ns_;
    if (dt_ns <= 0) [[unlikely]] {
      FaultEvent ev;
      ev.t_ns = r.t_ns;
      ev.sample_index = index;
      ev.channel = kImuChannel;
      ev.type = FaultType::kTimeOrder;
      ev.action = FaultAction::kSampleDropped;
      ev.statistic = NsToS(dt_ns);
      LogEvent(ev);
      ++counts_.samples[static_cast<size_t>(FaultType::kTimeOrder)];
      diag_.fault.fill(static_cast<int8_t>(FaultType::kTimeOrder));
      fast_clean_ = false;
      return false;
    }
    if (cfg_.robust_filter_enabled && cfg_.dropout.enabled && dt_ns > gap_threshold_ns_) [[unlikely]] {
      gap = true;
      FaultEvent ev;
      ev.t_ns = t_prev_ns_ + nominal_dt_ns_;  // first missing sample
      ev.sample_index = index;
      ev.duration_samples = std::max<int64_t>(1, (dt_ns + nominal_dt_ns_ / 2) / nominal_dt_ns_ - 1);
      ev.channel = kImuChannel;
      ev.type = FaultType::kDropout;
      ev.action = FaultAction::kBridged;
      ev.statistic = NsToS(dt_ns);
      ev.threshold = NsToS(gap_threshold_ns_);
      LogEvent(ev);
      counts_.samples[static_cast<size_t>(FaultType::kDropout)] += ev.duration_samples;
    }
  }
  if (temperature != nullptr && cfg_.calibration.enabled) {
    // PP §2: re-evaluated only when a temperature moved by more than the threshold.
    // Pre-check of the six axes at once: |T - T_eval| - thr > 0 <=> |T - T_eval| > thr.
    // A NaN temperature never passes (nor does it in UpdateCompensation()).
    // The packets are built from scalars (no store-to-load forwarding stall).
    const float* Tg = temperature->gyro_degC;
    const float* Ta = temperature->accel_degC;
    const double thr = cfg_.calibration.temperature_update_threshold_degC;
    const Lanes T01(Tg[0], Tg[1]), T23(Tg[2], Ta[0]), T45(Ta[1], Ta[2]);
    const Lanes dT = ((T01 - Eigen::Map<const Lanes, Eigen::Aligned16>(T_eval_degC_.data())).abs() - thr)
                         .max((T23 - Eigen::Map<const Lanes, Eigen::Aligned16>(T_eval_degC_.data() + 2)).abs() - thr)
                         .max((T45 - Eigen::Map<const Lanes, Eigen::Aligned16>(T_eval_degC_.data() + 4)).abs() - thr);
    if (dT[0] > 0.0 || dT[1] > 0.0 || !comp_[0].valid || !comp_[1].valid) {
      UpdateCompensation(0, temperature->gyro_degC, false);
      UpdateCompensation(1, temperature->accel_degC, false);
    }
  }

  const double dt_s = NsToS(dt_ns);
  if (dt_ns != inv_dt_ns_) {  // 1/dt cached: the time step is nearly always the same
    inv_dt_ns_ = dt_ns;
    inv_dt_ = 1.0 / dt_s;
  }
  const bool gyro_inc = stream_.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = stream_.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  const bool gyro_invalid = (status & io::kImuStatusGyroInvalid) != 0;
  const bool accel_invalid = (status & io::kImuStatusAccelInvalid) != 0;
  const bool smooth = cfg_.smoothing.enabled;
  const bool smooth_nav = smooth && cfg_.smoothing.apply_to_navigation;

  // Recorded values y and their rate equivalents u (y * 1.0 == y exactly), as
  // three packets (gyro x, y | gyro z, accel x | accel y, z).
  if (dt_ns != u_scale_dt_ns_) {
    u_scale_dt_ns_ = dt_ns;
    const double gs = gyro_inc ? inv_dt_ : 1.0, as = accel_inc ? inv_dt_ : 1.0;
    u_scale_ = {gs, gs, gs, as, as, as};
  }
  alignas(16) double y[kNumChannels], u[kNumChannels];
  {
    using CMapL = Eigen::Map<const Lanes>;
    using MapL = Eigen::Map<Lanes, Eigen::Aligned16>;
    MapL y01(y), y23(y + 2), y45(y + 4);
    y01 = CMapL(r.gyro);
    y23 = Lanes(r.gyro[2], r.accel[0]);
    y45 = CMapL(r.accel + 1);
    for (int k = 0; k < kNumChannels; k += 2) {
      MapL uk(u + k);
      uk = MapL(y + k) * Eigen::Map<const Lanes, Eigen::Aligned16>(u_scale_.data() + k);
      Eigen::Map<Lanes>(diag_.raw.data() + k) = uk;
    }
  }

  bool any_fault = false;
  uint8_t mask = 0;
  const bool fast = fast_ready_ && (cfg_.robust_filter_enabled
                                        ? !gap && !gyro_invalid && !accel_invalid && FilterFast(y, u, r.t_ns, index)
                                        : FilterOffFast(u));
  if (!fast) {
    if (stuck_restart_lazy_) MaterializeStuckRestart();
    fast_clean_ = false;
    for (int c = 0; c < kNumChannels; ++c) {
      const bool g = c < 3;
      const auto cu = static_cast<size_t>(c);
      const double clean = FilterChannel(c, y[cu], u[cu], g ? gyro_invalid : accel_invalid, gap, r.t_ns, index,
                                         &diag_.predicted[cu], &diag_.fault[cu]);
      diag_.cleaned[cu] = clean;
      diag_.z[cu] = std::isfinite(u[cu]) ? (u[cu] - diag_.predicted[cu]) * f_.inv_scale[cu] : 0.0;
      if (diag_.fault[cu] >= 0) {
        any_fault = true;
        mask = static_cast<uint8_t>(mask | (1u << c));
      }
    }
    if (!fast_ready_) UpdateFastReady();
    UpdateGofSchedule();
  }
  if (smooth) {
    SmoothAll(diag_.cleaned.data(), diag_.smoothed.data());
  } else {
    diag_.smoothed = diag_.cleaned;
  }
  const auto& nav_in = smooth_nav ? diag_.smoothed : diag_.cleaned;

  // Calibration and mounting (PP eq. 2.2), gyro and accel in the two lanes:
  // rate_i = A_i0 d_0 + A_i1 d_1 + A_i2 d_2, d = u - b, summed in the order of
  // Eigen's fixed-size 3x3 product (rows 0, 1 left to right, row 2 right
  // first), so results are bit-identical to the expression A * (u - b).
  std::array<Lanes, 3> d, rate;
  for (size_t j = 0; j < 3; ++j) d[j] = Lanes(nav_in[j], nav_in[j + 3]) - b_lanes_[j];
  for (size_t i = 0; i < 2; ++i) rate[i] = (A_lanes_[i][0] * d[0] + A_lanes_[i][1] * d[1]) + A_lanes_[i][2] * d[2];
  rate[2] = A_lanes_[2][0] * d[0] + (A_lanes_[2][1] * d[1] + A_lanes_[2][2] * d[2]);

  if (!has_prev_) {
    // First record: its increment covers an unknown interval; it only initializes.
    has_prev_ = true;
    t_prev_ns_ = r.t_ns;
    interval_start_ns_ = r.t_ns;
    rate_prev_ = rate;
    return false;
  }

  // Raw-rate increments (PP §6.1): (dalpha, dv) per axis.
  const bool trap = cfg_.decimation.rate_integration == RateIntegration::kTrapezoid;
  const bool gyro_trap = trap && !gyro_inc, accel_trap = trap && !accel_inc;
  const double half_dt_s = 0.5 * dt_s;
  std::array<Lanes, 3> dq;
  for (size_t i = 0; i < 3; ++i) {
    if (gyro_trap && accel_trap) {
      dq[i] = half_dt_s * (rate_prev_[i] + rate[i]);
    } else if (!gyro_trap && !accel_trap) {
      dq[i] = rate[i] * dt_s;
    } else {
      const Lanes tr = half_dt_s * (rate_prev_[i] + rate[i]), rect = rate[i] * dt_s;
      dq[i] = Lanes(gyro_trap ? tr[0] : rect[0], accel_trap ? tr[1] : rect[1]);
    }
  }
  rate_prev_ = rate;
  t_prev_ns_ = r.t_ns;

  // Coning and sculling at the raw rate (PP eq. 6.3). With P = (alpha_c, v_c),
  // Q = (dalpha, dv) and Qs = (dv, dalpha) per axis, lane 0 of P x Q is
  // alpha_c x dalpha and the lanes of P x Qs are alpha_c x dv and v_c x dalpha.
  const auto method = cfg_.decimation.coning_sculling;
  if (method != ConingSculling::kNone) {
    std::array<Lanes, 3> P, Qs;
    for (size_t i = 0; i < 3; ++i) {
      P[i] = method == ConingSculling::kMultiSamplePrevious ? Lanes(sum_[i] + d_prev_[i] * (1.0 / 6.0)) : sum_[i];
      Qs[i] = dq[i].reverse();
    }
    for (size_t i = 0; i < 3; ++i) {
      const size_t j = (i + 1) % 3, k = (i + 2) % 3;  // (a x b)_i = a_j b_k - a_k b_j
      const Lanes c = P[j] * dq[k] - P[k] * dq[j];
      const Lanes cs = P[j] * Qs[k] - P[k] * Qs[j];
      beta_[Eigen::Index(i)] += 0.5 * c[0];
      scul_[Eigen::Index(i)] += 0.5 * (cs[0] + cs[1]);
    }
  }
  for (size_t i = 0; i < 3; ++i) {
    sum_[i] += dq[i];
    d_prev_[i] = dq[i];
  }
  ++n_in_interval_;
  if (any_fault) ++faulty_in_interval_;
  mask_in_interval_ = static_cast<uint8_t>(mask_in_interval_ | mask);
  gap_in_interval_ = gap_in_interval_ || gap;

  if (n_in_interval_ >= static_cast<uint32_t>(rates_.decimation)) {
    EmitInterval(r.t_ns, out);
    return true;
  }
  return false;
}

bool PrimaryProcessor::Flush(NavIncrement* out) {
  if (n_in_interval_ == 0) return false;
  EmitInterval(t_prev_ns_, out);
  return true;
}

void PrimaryProcessor::EmitInterval(TimeNs t_ns, NavIncrement* out) {
  // PP eq. (6.4): phi = alpha + beta, dv_sf = v + dv_rot + dv_scul.
  const bool cs = cfg_.decimation.coning_sculling != ConingSculling::kNone;
  const Vec3 alpha(sum_[0][0], sum_[1][0], sum_[2][0]), v(sum_[0][1], sum_[1][1], sum_[2][1]);  // PP §6
  out->increment.t_ns = t_ns;
  out->increment.dt_s = NsToS(t_ns - interval_start_ns_);
  out->sum_dtheta_b_rad = alpha;
  out->sum_dv_b_mps = v;
  out->coning_b_rad = cs ? beta_ : Vec3::Zero();
  // Rotation compensation to third order: exact for a constant rate and specific force.
  out->rotation_b_mps =
      cs ? Vec3(0.5 * alpha.cross(v) + (1.0 / 6.0) * alpha.cross(alpha.cross(v))) : Vec3::Zero();
  out->sculling_b_mps = cs ? scul_ : Vec3::Zero();
  out->increment.dtheta_b_rad = alpha + out->coning_b_rad;
  out->increment.dv_b_mps = v + out->rotation_b_mps + out->sculling_b_mps;
  out->raw_samples = n_in_interval_;
  out->faulty_samples = faulty_in_interval_;
  out->fault_channel_mask = mask_in_interval_;
  out->contains_gap = gap_in_interval_;
  for (size_t i = 0; i < 3; ++i) sum_[i].setZero();
  beta_.setZero();
  scul_.setZero();
  n_in_interval_ = 0;
  faulty_in_interval_ = 0;
  mask_in_interval_ = 0;
  gap_in_interval_ = false;
  interval_start_ns_ = t_ns;
}

Status PrimaryProcessor::ProcessSeries(const io::ImuSeries& series, std::vector<NavIncrement>* out) {
  const size_t n = series.records.size();
  if (!series.temperature.empty() && series.temperature.size() != n)
    return BadInput("imu series", 0, "temperature", "size differs from the number of records");
  if (!series.status.empty() && series.status.size() != n)
    return BadInput("imu series", 0, "status", "size differs from the number of records");
  if (series.gyro_signal != stream_.gyro_signal || series.accel_signal != stream_.accel_signal)
    return BadInput("imu series", 0, "gyro_signal/accel_signal", "differ from the stream the processor was built for");
  Reset();
  out->clear();
  out->reserve(n / static_cast<size_t>(rates_.decimation) + 2);
  NavIncrement inc;
  const bool has_t = !series.temperature.empty(), has_s = !series.status.empty();
  for (size_t i = 0; i < n; ++i) {
    if (Push(series.records[i], has_t ? &series.temperature[i] : nullptr, has_s ? series.status[i] : 0, &inc))
      out->push_back(inc);
  }
  if (Flush(&inc)) out->push_back(inc);
  return Status();
}

}  // namespace sinsid::sensor
