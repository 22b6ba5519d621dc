// Primary processing of sensor signals; equations in docs/primary-processing.md
// (PP §n). The per-sample path (Push -> FilterChannel -> accumulate) uses only
// fixed-size state and never allocates.
#include "sinsid/sensor/primary_processing.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sinsid/io/validate.hpp"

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
  const double ratio = stream.raw_rate_hz / config.decimation.nav_rate_hz;
  const double n = std::round(ratio);
  if (n < 1.0 || std::fabs(ratio - n) > 1e-6 * ratio)
    return Error{ErrorCode::kBadUsage, where, 0, "decimation.nav_rate_hz",
                 "raw rate " + std::to_string(stream.raw_rate_hz) +
                     " Hz is not an integer multiple of the navigation rate"};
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
  p.decimation_factor_ = static_cast<int>(n);
  p.Init();
  return p;
}

void PrimaryProcessor::Init() {
  const auto& c = cfg_;
  R_b_s_ = stream_.q_b_s.normalized().toRotationMatrix();
  nominal_dt_ns_ = std::max<TimeNs>(1, static_cast<TimeNs>(std::llround(1e9 / stream_.raw_rate_hz)));
  gap_threshold_ns_ = static_cast<TimeNs>(std::llround(c.dropout.gap_factor * static_cast<double>(nominal_dt_ns_)));
  spike_z2_ = ChiSquareUpperQuantile(c.spike.false_alarm_probability, 1.0);
  lambda_scale_ = std::min(1.0, 1.0 / (c.predictor.noise_scale_time_constant_s * stream_.raw_rate_hz));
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
    const double floor = gyro ? c.predictor.gyro_noise_floor_radps : c.predictor.accel_noise_floor_mps2;
    var_floor_[ch] = floor * floor;
  }
  log_.reserve(static_cast<size_t>(c.fault_log.capacity));
  Reset();
}

void PrimaryProcessor::Reset() {
  ch_ = {};
  has_prev_ = false;
  t_prev_ns_ = 0;
  interval_start_ns_ = 0;
  sample_index_ = 0;
  omega_prev_b_.setZero();
  f_prev_b_.setZero();
  alpha_.setZero();
  v_.setZero();
  beta_.setZero();
  scul_.setZero();
  dalpha_prev_.setZero();
  dv_prev_.setZero();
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
  auto& s = ch_[static_cast<size_t>(c)];
  FaultEvent e;
  e.t_ns = t_ns;
  e.sample_index = index;
  e.duration_samples = duration;
  e.channel = static_cast<uint8_t>(c);
  e.type = type;
  e.action = action;
  e.statistic = statistic;
  e.threshold = threshold;
  s.open_event = LogEvent(e);
  s.open_type = static_cast<int8_t>(type);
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

inline __attribute__((always_inline)) double PrimaryProcessor::FilterChannel(
    int c, double y, double u, bool invalid, bool gap, TimeNs t_ns, int64_t index, double* predicted,
    int8_t* fault_out) {
  auto& s = ch_[static_cast<size_t>(c)];
  const auto& cfg = cfg_;
  const bool finite = std::isfinite(u);
  const bool robust = cfg.robust_filter_enabled;

  if (!s.init) {
    *predicted = finite ? u : 0.0;
    if (!finite || (invalid && robust && cfg.dropout.enabled)) {
      // Nothing known yet: the value is unusable and no prediction exists.
      *fault_out = static_cast<int8_t>(FaultType::kDropout);
      OpenEpisode(c, FaultType::kDropout, FaultAction::kReplacedByPrediction, t_ns, index, 1, 0.0, 0.0);
      return 0.0;
    }
    s.level = u;
    s.slope = 0.0;
    s.last_good = u;
    s.stuck_ref = y;
    s.stuck_run = 1;
    s.stuck_start_index = index;
    s.stuck_start_t_ns = t_ns;
    s.snap_level = u;
    s.snap_slope = 0.0;
    s.snap_var = 0.0;
    s.n_accepted = 1;
    s.init = true;
    s.open_type = -1;
    s.open_event = -1;
    *fault_out = -1;
    return u;
  }

  if (!robust) {
    // Filter off: only non-finite values are caught (held), so that a NaN
    // never reaches the navigation increments.
    *predicted = s.last_good;
    if (!finite) {
      *fault_out = static_cast<int8_t>(FaultType::kDropout);
      if (s.open_type == static_cast<int8_t>(FaultType::kDropout)) {
        if (s.open_event >= 0) ++log_[static_cast<size_t>(s.open_event)].duration_samples;
        ++counts_.samples[static_cast<size_t>(FaultType::kDropout)];
      } else {
        OpenEpisode(c, FaultType::kDropout, FaultAction::kHeldLastGood, t_ns, index, 1, 0.0, 0.0);
      }
      return s.last_good;
    }
    s.open_type = -1;
    s.open_event = -1;
    s.last_good = u;
    *fault_out = -1;
    return u;
  }

  const bool trend = cfg.predictor.model == PredictorModel::kLocalTrend;
  if (gap && finite && !invalid) {
    // After a time gap the one-step predictor is meaningless: restart its level.
    s.level = u;
    s.slope = 0.0;
  }
  double p = s.level + s.slope;  // PP eq. (3.1); slope stays 0 for the local level

  int8_t fault = -1;
  double stat = 0.0, thr = 0.0;
  if (!finite || (invalid && cfg.dropout.enabled)) {
    fault = static_cast<int8_t>(FaultType::kDropout);
  } else if (std::fabs(u) >= sat_limit_[static_cast<size_t>(c)]) {
    fault = static_cast<int8_t>(FaultType::kSaturation);
    stat = std::fabs(u);
    thr = sat_limit_[static_cast<size_t>(c)];
  }
  bool run_restarted = false;
  if (finite && !invalid) {
    if (std::fabs(y - s.stuck_ref) <= stuck_tol_[static_cast<size_t>(c)]) {
      ++s.stuck_run;
    } else {
      s.stuck_ref = y;
      s.stuck_run = 1;
      s.stuck_start_index = index;
      s.stuck_start_t_ns = t_ns;
      run_restarted = true;
    }
    if (fault < 0 && cfg.stuck.enabled && s.stuck_run >= cfg.stuck.min_samples) {
      fault = static_cast<int8_t>(FaultType::kStuck);
      stat = static_cast<double>(s.stuck_run);
      thr = cfg.stuck.min_samples;
      if (s.stuck_run == cfg.stuck.min_samples) {
        // Detection: rewind the predictor to the start of the run and coast
        // from there, so the replacement does not follow the stuck value.
        s.level = s.snap_level;
        s.slope = s.snap_slope;
        s.var = s.snap_var;
        for (int64_t k = 1; k < s.stuck_run; ++k) {
          s.level += s.slope;
          s.slope *= cfg.predictor.slope_decay_during_fault;
        }
        p = s.level + s.slope;
      }
    }
  }

  const double e = finite ? u - p : 0.0;
  double z = e * s.inv_scale;
  const bool warm = s.n_accepted >= cfg.predictor.warmup_samples;
  bool reset = false;
  if (fault < 0 && !gap && warm && cfg.spike.enabled) {
    if (z * z > spike_z2_) {  // PP eq. (3.3)
      if (++s.outlier_run > cfg.spike.max_length_samples) {
        reset = true;
        stat = z * z;
      } else {
        fault = static_cast<int8_t>(FaultType::kSpike);
        stat = z * z;
        thr = spike_z2_;
      }
    } else {
      s.outlier_run = 0;
    }
  }

  *predicted = p;
  *fault_out = fault;
  if (fault >= 0) {
    // Counteraction; the predictor coasts (PP §5).
    s.level = p;
    s.slope *= cfg.predictor.slope_decay_during_fault;
    const auto type = static_cast<FaultType>(fault);
    Counteraction act = ActionFor(cfg, type);
    if (!finite && act == Counteraction::kFlagOnly) act = Counteraction::kReplaceByPrediction;
    double clean = act == Counteraction::kReplaceByPrediction ? p
                   : act == Counteraction::kHoldLastGood     ? s.last_good
                                                             : u;
    if (type == FaultType::kSaturation && !(std::fabs(clean) >= std::fabs(u) && clean * u > 0.0)) {
      // The true value is at least the recorded (limit) value in magnitude (PP §5.3).
      clean = u;
    }
    if (s.open_type == fault) {
      if (s.open_event >= 0) ++log_[static_cast<size_t>(s.open_event)].duration_samples;
      ++counts_.samples[static_cast<size_t>(fault)];
    } else if (type == FaultType::kStuck) {
      OpenEpisode(c, type, ActionOf(act), s.stuck_start_t_ns, s.stuck_start_index, s.stuck_run, stat, thr);
    } else {
      OpenEpisode(c, type, ActionOf(act), t_ns, index, 1, stat, thr);
    }
    return clean;
  }

  if (reset) {
    // Persistent outliers: a level change larger than the spike threshold.
    // The open spike episode is re-classified as a step; the predictor
    // restarts at the new level and this sample is accepted (PP §5.5).
    if (s.open_type == static_cast<int8_t>(FaultType::kSpike)) {
      const auto spike = static_cast<size_t>(FaultType::kSpike), step = static_cast<size_t>(FaultType::kStep);
      int64_t dur = cfg.spike.max_length_samples;
      if (s.open_event >= 0) {
        auto& ev = log_[static_cast<size_t>(s.open_event)];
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
    } else {
      OpenEpisode(c, FaultType::kStep, FaultAction::kPredictorReset, t_ns, index, 0, stat, spike_z2_);
    }
    s.level = u;
    s.slope = 0.0;
    s.outlier_run = 0;
    s.cusum_pos = s.cusum_neg = 0.0;
    s.open_type = -1;
    s.open_event = -1;
    s.last_good = u;
    *predicted = u;
    return u;
  }

  // Accepted sample: update the predictor (PP eq. 3.1) and the robust scale (PP eq. 3.4).
  s.open_type = -1;
  s.open_event = -1;
  s.level = p + cfg.predictor.alpha * e;
  if (trend) s.slope += cfg.predictor.beta * e;
  // Running mean during the first 1/lambda samples, then the EWMA (no division once warm).
  const double lam = static_cast<double>(s.n_accepted) * lambda_scale_ >= 1.0
                         ? lambda_scale_
                         : 1.0 / static_cast<double>(s.n_accepted);
  double e2 = e * e;
  if (warm) e2 = std::min(e2, clip2_ * s.var) * inv_kappa_;
  s.var += lam * (e2 - s.var);
  s.inv_scale = 1.0 / std::sqrt(std::max(s.var, var_floor_[static_cast<size_t>(c)]));
  ++s.n_accepted;
  s.last_good = u;
  if (run_restarted) {
    s.snap_level = s.level;
    s.snap_slope = s.slope;
    s.snap_var = s.var;
  }

  if (warm && cfg.step.enabled) {
    // Two-sided CUSUM on the normalized residual (PP eq. 5.1); the onset
    // estimate is the last sample where the statistic was zero.
    const double k = cfg.step.cusum_drift_sigma, h = cfg.step.cusum_threshold_sigma;
    if (s.cusum_pos <= 0.0) { s.cusum_pos_start = index; s.cusum_pos_t_ns = t_ns; }
    if (s.cusum_neg <= 0.0) { s.cusum_neg_start = index; s.cusum_neg_t_ns = t_ns; }
    s.cusum_pos = std::max(0.0, s.cusum_pos + z - k);
    s.cusum_neg = std::max(0.0, s.cusum_neg - z - k);
    if (s.cusum_pos > h || s.cusum_neg > h) {
      const bool pos = s.cusum_pos > h;
      FaultEvent ev;
      ev.t_ns = pos ? s.cusum_pos_t_ns : s.cusum_neg_t_ns;
      ev.sample_index = pos ? s.cusum_pos_start : s.cusum_neg_start;
      ev.duration_samples = index - ev.sample_index + 1;
      ev.channel = static_cast<uint8_t>(c);
      ev.type = FaultType::kStep;
      ev.action = FaultAction::kPredictorReset;
      ev.statistic = pos ? s.cusum_pos : s.cusum_neg;
      ev.threshold = h;
      LogEvent(ev);
      ++counts_.samples[static_cast<size_t>(FaultType::kStep)];
      // Accept the new level: shift estimate k + g / N (in scale units) since
      // the onset (PP eq. 5.2), so that the alarm does not repeat.
      const double shift = (k + ev.statistic / static_cast<double>(ev.duration_samples)) / s.inv_scale;
      s.level += pos ? shift : -shift;
      s.cusum_pos = s.cusum_neg = 0.0;
    }
  }
  if (warm && cfg.gof.enabled) {
    // Windowed chi2 / omega2 test of the normalized residuals (PP §3.4).
    if (s.gof_n == 0) { s.gof_start_index = index; s.gof_start_t_ns = t_ns; }
    ++s.gof_counts[static_cast<size_t>(binning_.Bin(z))];
    if (++s.gof_n == static_cast<uint32_t>(cfg.gof.window_samples)) {
      const auto st = binning_.Evaluate(std::span<const uint32_t>(s.gof_counts.data(), kMaxGofBins));
      const double r_chi2 = st.chi2 / gof_chi2_thr_, r_omega2 = st.omega2 / gof_omega2_thr_;
      if (r_chi2 > 1.0 || r_omega2 > 1.0) {
        FaultEvent ev;
        ev.t_ns = s.gof_start_t_ns;
        ev.sample_index = s.gof_start_index;
        ev.duration_samples = index - s.gof_start_index + 1;
        ev.channel = static_cast<uint8_t>(c);
        ev.type = FaultType::kGoodnessOfFit;
        ev.action = FaultAction::kFlagged;
        ev.statistic = r_chi2 >= r_omega2 ? st.chi2 : st.omega2;
        ev.threshold = r_chi2 >= r_omega2 ? gof_chi2_thr_ : gof_omega2_thr_;
        LogEvent(ev);
        counts_.samples[static_cast<size_t>(FaultType::kGoodnessOfFit)] += ev.duration_samples;
      }
      s.gof_n = 0;
      s.gof_counts.fill(0);
    }
  }
  return u;
}

// Recurrent smoothing (PP §4).
double PrimaryProcessor::Smooth(int c, double x) {
  auto& s = ch_[static_cast<size_t>(c)];
  if (!s.smoother_init) {
    s.s1 = x;
    s.s2 = cfg_.smoothing.structure == SmootherStructure::kExponential ? x : 0.0;
    s.smoother_init = true;
    return x;
  }
  const auto& sm = cfg_.smoothing;
  if (sm.structure == SmootherStructure::kExponential) {
    s.s1 += smooth_k1_ * (x - s.s1);
    if (sm.order == 1) return s.s1;
    s.s2 += smooth_k1_ * (s.s1 - s.s2);  // Brown: level = 2 s1 - s2
    return 2.0 * s.s1 - s.s2;
  }
  if (sm.order == 1) {
    s.s1 += smooth_k1_ * (x - s.s1);
    return s.s1;
  }
  const double pred = s.s1 + s.s2;  // local linear trend: s1 level, s2 slope
  const double e = x - pred;
  s.s1 = pred + smooth_k1_ * e;
  s.s2 += smooth_k2_ * e;
  return s.s1;
}

// ---------------------------------------------------------------------------
// Per-sample processing

bool PrimaryProcessor::Push(const io::ImuRecord& r, const io::ImuTemperature* temperature, uint16_t status,
                            NavIncrement* out) {
  const int64_t index = sample_index_++;
  diag_.t_ns = r.t_ns;
  diag_.sample_index = index;

  TimeNs dt_ns = nominal_dt_ns_;
  bool gap = false;
  if (has_prev_) {
    dt_ns = r.t_ns - t_prev_ns_;
    if (dt_ns <= 0) {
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
      return false;
    }
    if (cfg_.robust_filter_enabled && cfg_.dropout.enabled && dt_ns > gap_threshold_ns_) {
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
    UpdateCompensation(0, temperature->gyro_degC, false);
    UpdateCompensation(1, temperature->accel_degC, false);
  }

  const double dt_s = NsToS(dt_ns);
  const double inv_dt = 1.0 / dt_s;
  const bool gyro_inc = stream_.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = stream_.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  const bool gyro_invalid = (status & io::kImuStatusGyroInvalid) != 0;
  const bool accel_invalid = (status & io::kImuStatusAccelInvalid) != 0;
  const bool smooth = cfg_.smoothing.enabled;
  const bool smooth_nav = smooth && cfg_.smoothing.apply_to_navigation;

  std::array<double, kNumChannels> nav_in;
  bool any_fault = false;
  uint8_t mask = 0;
  for (int c = 0; c < kNumChannels; ++c) {
    const bool g = c < 3;
    const double y = g ? r.gyro[c] : r.accel[c - 3];
    const double u = (g ? gyro_inc : accel_inc) ? y * inv_dt : y;
    const auto cu = static_cast<size_t>(c);
    diag_.raw[cu] = u;
    const double clean = FilterChannel(c, y, u, g ? gyro_invalid : accel_invalid, gap, r.t_ns, index,
                                       &diag_.predicted[cu], &diag_.fault[cu]);
    diag_.cleaned[cu] = clean;
    diag_.z[cu] = std::isfinite(u) ? (u - diag_.predicted[cu]) * ch_[cu].inv_scale : 0.0;
    const double sm = smooth ? Smooth(c, clean) : clean;
    diag_.smoothed[cu] = sm;
    nav_in[cu] = smooth_nav ? sm : clean;
    if (diag_.fault[cu] >= 0) {
      any_fault = true;
      mask = static_cast<uint8_t>(mask | (1u << c));
    }
  }

  // Calibration and mounting (PP eq. 2.2).
  const auto& cg = comp_[0];
  const auto& ca = comp_[1];
  const Vec3 omega_b = cg.A * (Vec3(nav_in[0], nav_in[1], nav_in[2]) - cg.b);
  const Vec3 f_b = ca.A * (Vec3(nav_in[3], nav_in[4], nav_in[5]) - ca.b);

  if (!has_prev_) {
    // First record: its increment covers an unknown interval; it only initializes.
    has_prev_ = true;
    t_prev_ns_ = r.t_ns;
    interval_start_ns_ = r.t_ns;
    omega_prev_b_ = omega_b;
    f_prev_b_ = f_b;
    return false;
  }

  // Raw-rate increments (PP §6.1).
  const bool trap = cfg_.decimation.rate_integration == RateIntegration::kTrapezoid;
  const Vec3 dth = (gyro_inc || !trap) ? Vec3(omega_b * dt_s) : Vec3(0.5 * dt_s * (omega_prev_b_ + omega_b));
  const Vec3 dv = (accel_inc || !trap) ? Vec3(f_b * dt_s) : Vec3(0.5 * dt_s * (f_prev_b_ + f_b));
  omega_prev_b_ = omega_b;
  f_prev_b_ = f_b;
  t_prev_ns_ = r.t_ns;

  // Coning and sculling at the raw rate (PP eq. 6.3).
  const auto method = cfg_.decimation.coning_sculling;
  if (method != ConingSculling::kNone) {
    Vec3 a_c = alpha_, v_c = v_;
    if (method == ConingSculling::kMultiSamplePrevious) {
      a_c += dalpha_prev_ * (1.0 / 6.0);
      v_c += dv_prev_ * (1.0 / 6.0);
    }
    beta_ += 0.5 * a_c.cross(dth);
    scul_ += 0.5 * (a_c.cross(dv) + v_c.cross(dth));
  }
  alpha_ += dth;
  v_ += dv;
  dalpha_prev_ = dth;
  dv_prev_ = dv;
  ++n_in_interval_;
  if (any_fault) ++faulty_in_interval_;
  mask_in_interval_ = static_cast<uint8_t>(mask_in_interval_ | mask);
  gap_in_interval_ = gap_in_interval_ || gap;

  if (n_in_interval_ >= static_cast<uint32_t>(decimation_factor_)) {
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
  out->increment.t_ns = t_ns;
  out->increment.dt_s = NsToS(t_ns - interval_start_ns_);
  out->sum_dtheta_b_rad = alpha_;
  out->sum_dv_b_mps = v_;
  out->coning_b_rad = cs ? beta_ : Vec3::Zero();
  // Rotation compensation to third order: exact for a constant rate and specific force.
  out->rotation_b_mps =
      cs ? Vec3(0.5 * alpha_.cross(v_) + (1.0 / 6.0) * alpha_.cross(alpha_.cross(v_))) : Vec3::Zero();
  out->sculling_b_mps = cs ? scul_ : Vec3::Zero();
  out->increment.dtheta_b_rad = alpha_ + out->coning_b_rad;
  out->increment.dv_b_mps = v_ + out->rotation_b_mps + out->sculling_b_mps;
  out->raw_samples = n_in_interval_;
  out->faulty_samples = faulty_in_interval_;
  out->fault_channel_mask = mask_in_interval_;
  out->contains_gap = gap_in_interval_;
  alpha_.setZero();
  v_.setZero();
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
  out->reserve(n / static_cast<size_t>(decimation_factor_) + 2);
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
