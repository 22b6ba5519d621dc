// Primary processing of sensor signals; equations in docs/primary-processing.md
// (PP §n). This file runs the stages of src/sensor/pp/ (one file each) in the
// order of PP §1. The per-sample path (Push = Clean: FilterChannel /
// FilterFast, then Integrate: compensation, accumulate) uses only fixed-size
// state and never allocates; the stage functions it calls on every sample
// are inline (SINSID_PP_INLINE), so they are part of both clones of Push().
#include "sinsid/sensor/primary_processing.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "sensor/pp/state.hpp"
#include "sinsid/io/validate.hpp"

// PP §9: Push() is compiled twice, for AVX2 and for the baseline x86-64
// target, and the loader picks one (GCC function multi-versioning). AVX2 here
// only means VEX-encoded SSE2 code (three-operand instructions, fewer register
// copies); neither version uses FMA, so both give bit-identical results. Off
// under the sanitizers and for other compilers/architectures. flatten: every
// call inlined, Eigen's helpers included (left out of line once the file
// grew, they cost 13-50 % of Push, PP §9).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_ADDRESS__) && \
    !defined(__SANITIZE_UNDEFINED__)
#define SINSID_PP_HOT_CLONES __attribute__((target_clones("avx2", "default"), flatten))
#else
#define SINSID_PP_HOT_CLONES
#endif

namespace sinsid::sensor {

namespace internal {

PrimaryStatePtr::PrimaryStatePtr() : p_(new PrimaryState()) {}
PrimaryStatePtr::~PrimaryStatePtr() { delete p_; }
PrimaryStatePtr::PrimaryStatePtr(const PrimaryStatePtr& o) : p_(o.p_ != nullptr ? new PrimaryState(*o.p_) : nullptr) {
  // A vector copy has the size, not the capacity: reserve again so that Push() of the copy does not allocate.
  if (p_ != nullptr) p_->log.events.reserve(static_cast<size_t>(std::max<int64_t>(0, p_->log.capacity)));
}
PrimaryStatePtr& PrimaryStatePtr::operator=(const PrimaryStatePtr& o) {
  if (this != &o) {
    PrimaryStatePtr copy(o);
    std::swap(p_, copy.p_);
  }
  return *this;
}
PrimaryStatePtr& PrimaryStatePtr::operator=(PrimaryStatePtr&& o) noexcept {
  if (this != &o) {
    delete p_;
    p_ = o.p_;
    o.p_ = nullptr;
  }
  return *this;
}

}  // namespace internal

namespace {

/// The fields a fault sets, at their no-fault values (after the slow path, PP §9).
SINSID_PP_INLINE void ClearFaultFields(pp::FilterBank& f, RawSampleDiagnostic& diag) {
  diag.fault.fill(-1);
  f.spike.outlier_run.fill(0);
  f.spike.withheld.fill(0.0);
  f.episode.open_type.fill(-1);
  f.episode.open_event.fill(-1);
}

}  // namespace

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
  auto& st = *s_;
  auto& P = st.p;
  const double rate_hz = stream_.raw_rate_hz;
  st.comp.R_b_s = stream_.q_b_s.normalized().toRotationMatrix();
  P.dropout = pp::MakeDropoutParams(c, rate_hz);
  P.predictor = pp::MakePredictorParams(c, rate_hz);
  P.spike = pp::MakeSpikeParams(c, P.predictor.lambda);
  P.gof = pp::MakeGofParams(c);
  P.smoothing = pp::MakeSmoothingParams(c.smoothing);
  P.saturation = pp::MakeSaturationParams(c);
  P.stuck = pp::MakeStuckParams(c, stream_);
  P.quantum = pp::MakeQuantumParams(stream_);
  P.step = pp::MakeStepParams(c, rate_hz);
  st.log.capacity = c.fault_log.capacity;
  st.log.events.reserve(static_cast<size_t>(c.fault_log.capacity));
  Reset();
}

void PrimaryProcessor::Reset() {
  auto& st = *s_;
  st.f = {};
  fast_ready_ = false;
  fast_clean_ = false;
  inv_dt_ns_ = 0;
  inv_dt_ = 0.0;
  u_scale_dt_ns_ = 0;
  has_prev_ = false;
  t_prev_ns_ = 0;
  sample_index_ = 0;
  st.dec.Reset();
  st.log.Clear();
  diag_ = {};
  const float tg = static_cast<float>(calibration_.gyro.reference_temperature_degC);
  const float ta = static_cast<float>(calibration_.accel.reference_temperature_degC);
  const float Tg[3] = {tg, tg, tg}, Ta[3] = {ta, ta, ta};
  pp::UpdateCompensation(st.comp, calibration_, cfg_.calibration, 0, Tg, true);
  pp::UpdateCompensation(st.comp, calibration_, cfg_.calibration, 1, Ta, true);
  pp::UpdateCompensationLanes(st.comp);  // also when a reference temperature is not finite
}

void PrimaryProcessor::SetCalibration(const ImuCalibration& calibration) {
  calibration_ = calibration;
  s_->comp.triad[0].valid = s_->comp.triad[1].valid = false;
  Reset();
}

const std::vector<FaultEvent>& PrimaryProcessor::fault_log() const { return s_->log.events; }
const FaultCounts& PrimaryProcessor::fault_counts() const { return s_->log.counts; }
double PrimaryProcessor::spike_threshold_z2() const { return s_->p.spike.z2; }
double PrimaryProcessor::gof_chi2_threshold() const { return s_->p.gof.chi2_thr; }
double PrimaryProcessor::gof_omega2_threshold() const { return s_->p.gof.omega2_thr; }

// ---------------------------------------------------------------------------
// Robust digital filter of one channel (PP §3, §5): the reference
// implementation of the detectors, in their priority order (PP §5 table).
// y: recorded value, u: its rate equivalent. Returns the cleaned
// rate-equivalent value.

double PrimaryProcessor::FilterChannel(
    int c, double y, double u, bool invalid, bool gap, TimeNs t_ns, int64_t index, double* predicted,
    int8_t* fault_out) {
  auto& st = *s_;
  const auto& P = st.p;
  auto& f = st.f;
  auto& pred = f.predictor;
  auto& ep = f.episode;
  auto& log = st.log;
  const auto cu = static_cast<size_t>(c);
  const auto& cfg = cfg_;
  const bool finite = std::isfinite(u);
  const bool robust = cfg.robust_filter_enabled;
  constexpr auto kDropout = static_cast<int8_t>(FaultType::kDropout);

  if (!pred.init[cu]) {
    *predicted = finite ? u : 0.0;
    if (!finite || (invalid && robust && cfg.dropout.enabled)) {
      // Nothing known yet: the value is unusable and no prediction exists.
      *fault_out = kDropout;
      pp::OpenEpisode(ep, log, c, FaultType::kDropout, FaultAction::kReplacedByPrediction, t_ns, index, 1, 0.0, 0.0);
      return 0.0;
    }
    pp::Start(pred, P.predictor, cu, u);
    pp::StartChannel(f.stuck, P.stuck, cu, y, u, index, t_ns);
    pp::StartChannel(f.quantum, cu);
    pp::StartChannel(f.step, cu);
    pred.init[cu] = true;
    pp::CloseEpisode(ep, cu);
    *fault_out = -1;
    return u;
  }

  if (!robust) {
    // Filter off: only non-finite values are caught (held), so that a NaN
    // never reaches the navigation increments.
    *predicted = pred.last_good[cu];
    if (!finite) {
      *fault_out = kDropout;
      if (ep.open_type[cu] == kDropout) {
        pp::ExtendEpisode(ep, log, cu, kDropout);
      } else {
        pp::OpenEpisode(ep, log, c, FaultType::kDropout, FaultAction::kHeldLastGood, t_ns, index, 1, 0.0, 0.0);
      }
      return pred.last_good[cu];
    }
    pp::CloseEpisode(ep, cu);
    pred.last_good[cu] = u;
    *fault_out = -1;
    return u;
  }

  if (gap && finite && !invalid) {
    // After a time gap the one-step predictor is meaningless: restart its level.
    pp::Restart(pred, cu, u);
  }
  double p = pp::Predict(pred, cu);  // PP eq. (3.1)

  // Dropout, saturation, stuck (PP §5 table, in this priority).
  int8_t fault = -1;
  double stat = 0.0, thr = 0.0;
  if (!finite || (invalid && cfg.dropout.enabled)) {
    fault = kDropout;
  } else if (pp::Saturated(P.saturation, cu, u)) {
    fault = static_cast<int8_t>(FaultType::kSaturation);
    stat = std::fabs(u);
    thr = P.saturation.limit[cu];
  }
  const bool warm = pred.n_accepted[cu] >= P.predictor.warmup;
  bool run_restarted = false;
  double step = 0.0;  // |y - y_ref| when the run restarted: a quantum candidate if the sample is accepted
  if (finite && !invalid) {
    run_restarted = pp::TrackRun(f.stuck, P.stuck, cu, y, index, t_ns, &step);
    if (fault < 0 && P.stuck.enabled && pp::TestStuck(f.stuck, P.stuck, pred, P.predictor, cu, warm, &p, &stat, &thr))
      fault = static_cast<int8_t>(FaultType::kStuck);
  }

  // Spike (PP eq. 3.3); a run of outliers longer than a spike is a step (PP §5.5).
  const double e = finite ? u - p : 0.0;
  double z = e * pred.inv_scale[cu];
  bool reset = false;
  if (fault < 0 && !gap && warm && P.spike.enabled) {
    switch (pp::TestSpike(f.spike, P.spike, cu, z, pp::InTransient(f.step, P.step, cu, index))) {
      case pp::SpikeVerdict::kStep:
        reset = true;
        stat = z * z;
        break;
      case pp::SpikeVerdict::kSpike:
        fault = static_cast<int8_t>(FaultType::kSpike);
        stat = z * z;
        thr = P.spike.z2;
        break;
      case pp::SpikeVerdict::kNone: break;
    }
  }

  *predicted = p;
  *fault_out = fault;
  if (fault >= 0) {
    // Counteraction; the predictor coasts (PP §5).
    pp::Coast(pred, P.predictor, cu, p);
    const auto type = static_cast<FaultType>(fault);
    Counteraction act = pp::ActionFor(cfg, type);
    if (!finite && act == Counteraction::kFlagOnly) act = Counteraction::kReplaceByPrediction;
    double clean = act == Counteraction::kReplaceByPrediction ? p
                   : act == Counteraction::kHoldLastGood     ? pred.last_good[cu]
                                                             : u;
    if (type == FaultType::kSaturation) clean = pp::NotInsideLimit(clean, u);  // PP §5.3
    if (type == FaultType::kSpike) f.spike.withheld[cu] += u - clean;
    if (ep.open_type[cu] == fault) {
      pp::ExtendEpisode(ep, log, cu, fault);
    } else if (type == FaultType::kStuck) {
      pp::OpenEpisode(ep, log, c, type, pp::ActionOf(act), f.stuck.start_t_ns[cu], f.stuck.start_index[cu],
                      f.stuck.run[cu], stat, thr);
    } else {
      pp::OpenEpisode(ep, log, c, type, pp::ActionOf(act), t_ns, index, 1, stat, thr);
    }
    return clean;
  }

  if (reset) {
    // Persistent outliers: a level change larger than the spike threshold.
    // The open spike episode is re-classified as a step; the predictor
    // restarts at the new level and this sample is accepted (PP §5.5).
    pp::LargeStep(f.step, P.step, ep, log, c, t_ns, index, stat, P.spike.z2, P.spike.max_length);
    pp::Restart(pred, cu, u);
    f.spike.outlier_run[cu] = 0;
    pp::ResetCusum(f.step, cu);
    pp::CloseEpisode(ep, cu);
    pred.last_good[cu] = u;
    *predicted = u;
    // The samples replaced while this looked like a spike were the start of
    // the step, i.e. good data: return what was withheld with this sample, so
    // the integrated increment (attitude, velocity) is not shifted by the
    // replacements (a 2-sample onset at 50 Hz in a manoeuvre: ~50 urad).
    const double out = u + f.spike.withheld[cu];
    f.spike.withheld[cu] = 0.0;
    return out;
  }

  // Accepted sample: quantum estimate (PP §5.6), predictor (PP eq. 3.1) and robust scale (PP eq. 3.4).
  if (run_restarted) pp::QuantumStep(f.quantum, P.quantum, P.predictor, pred, cu, step);
  f.spike.withheld[cu] = 0.0;  // a spike episode that ended here was a spike
  pp::CloseEpisode(ep, cu);
  pp::Accept(pred, P.predictor, cu, p, e, u, warm);
  if (run_restarted) pp::Snapshot(f.stuck, pred, cu);

  // Small steps (CUSUM, PP eq. 5.1-5.2) and the windowed goodness of fit (PP §3.4).
  if (warm && P.step.enabled) pp::Cusum(f.step, P.step, log, pred, c, z, t_ns, index);
  if (warm && P.gof.enabled) pp::Accumulate(f.gof, P.gof, f.quantum, P.quantum, pred, log, c, z, t_ns, index);
  return u;
}

void PrimaryProcessor::UpdateFastReady() {
  const bool robust = cfg_.robust_filter_enabled;
  const auto& pred = s_->f.predictor;
  const int64_t min_accepted = s_->p.predictor.fast_min_accepted;
  bool ready = true;
  for (size_t c = 0; c < kNumChannels; ++c) ready = ready && pred.init[c] && (!robust || pred.n_accepted[c] >= min_accepted);
  fast_ready_ = ready;
}

// Fast path with the robust filter off (PP §9): finite values pass unchanged;
// false (nothing changed) when a value is not finite.
__attribute__((always_inline)) inline bool PrimaryProcessor::FilterOffFast(const double* u_in) {
  using pp::CMap6, pp::Map6, pp::Map6U;
  auto& f = s_->f;
  const CMap6 u(u_in);
  if (!std::isfinite(u.sum())) return false;
  Map6 last_good(f.predictor.last_good.data());
  Map6U(diag_.predicted.data()) = last_good;
  Map6U(diag_.z.data()) = (u - last_good) * CMap6(f.predictor.inv_scale.data());
  Map6U(diag_.cleaned.data()) = u;
  last_good = u;
  if (!fast_clean_) {
    ClearFaultFields(f, diag_);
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
// the value FilterChannel would compute, see pp::FastCheck). The arithmetic
// is that of the accepted-sample branch of FilterChannel() (same operations
// in the same order; Eigen's min/max/sqrt/division packets are the IEEE
// operations of std::min/max/sqrt and /), so both paths give bit-identical
// results.
__attribute__((always_inline)) inline bool PrimaryProcessor::FilterFast(const double* y_in, const double* u_in, TimeNs t_ns, int64_t index) {
  using pp::Array6d, pp::CMap6, pp::Map6U;
  auto& st = *s_;
  const auto& P = st.p;
  auto& f = st.f;
  const CMap6 y(y_in), u(u_in);

  const Array6d p = CMap6(f.predictor.level.data()) + CMap6(f.predictor.slope.data());  // PP eq. (3.1)
  const Array6d e = u - p;
  const Array6d z = e * CMap6(f.predictor.inv_scale.data());  // PP eq. (3.3)
  const Array6d z2 = z * z;
  // Non-finite values (and absurd magnitudes whose sum overflows) go to the slow path.
  if (!std::isfinite(u.sum() + z2.sum())) return false;
  Array6d cp, cn;
  pp::FastCandidates(f.step, P.step, z, &cp, &cn);  // PP eq. (5.1)
  // One test for spike, CUSUM and saturation: each "excess" is > 0 exactly
  // when its detector fires (a - b > 0 <=> a > b for finite doubles;
  // |u| >= limit <=> |u| > the largest double below the limit).
  const Array6d sat = u.abs() - CMap6(P.saturation.below.data());
  const Array6d excess = (z2 - P.spike.z2_fast).max(cp - P.step.h_fast).max(cn - P.step.h_fast).max(sat);
  if (excess.maxCoeff() > 0.0 || f.gof.countdown == 0) return false;
  // Stuck: a channel continues its constant run when |y - y_ref| <= tol; the
  // slow path takes over when a run reaches the length of its next test.
  const Array6d dy = (y - CMap6(f.stuck.ref.data())).abs();
  const Array6d d_stuck = dy - CMap6(P.stuck.tol.data());
  const bool all_restart = d_stuck.minCoeff() > 0.0;
  if (!all_restart && !pp::FastCheck(f.stuck, P.stuck, f.predictor, d_stuck)) return false;

  // Accepted on every channel. Quantum estimates first (they raise the
  // variance floor used below, as in FilterChannel), then predictor and
  // robust scale (PP eq. 3.1, 3.2).
  // Some channel has a quantum candidate: tol < dy < search <=> min(dy - tol, search - dy) > 0.
  if (f.quantum.searching && d_stuck.min(CMap6(f.quantum.search.data()) - dy).maxCoeff() > 0.0) {
    for (size_t c = 0; c < kNumChannels; ++c)
      if (d_stuck[static_cast<Eigen::Index>(c)] > 0.0)
        pp::QuantumStep(f.quantum, P.quantum, P.predictor, f.predictor, c, dy[static_cast<Eigen::Index>(c)]);
  }
  pp::AcceptAll(f.predictor, P.predictor, p, e, u);
  Map6U(diag_.predicted.data()) = p;
  Map6U(diag_.cleaned.data()) = u;
  Map6U(diag_.z.data()) = e * CMap6(f.predictor.inv_scale.data());
  if (!fast_clean_) {  // still as the last fast-path sample left them otherwise
    ClearFaultFields(f, diag_);
    fast_clean_ = true;
  }
  pp::FastCommit(f.stuck, P.stuck, f.predictor, y, d_stuck, all_restart, index, t_ns);
  if (P.step.enabled) pp::FastCommit(f.step, cp, cn, index, t_ns);
  if (P.gof.enabled) pp::FastAccumulate(f.gof, P.gof, z, t_ns, index);
  return true;
}

// ---------------------------------------------------------------------------
// Per-sample processing

// First stage (PP §3-5, §4): time checks, robust digital filter, smoother;
// writes every field of *out but nav_in (NavInput()).
__attribute__((always_inline)) inline bool PrimaryProcessor::CleanImpl(const io::ImuRecord& r,
                                                                       const io::ImuTemperature* temperature,
                                                                       uint16_t status, CleanSample* out) {
  using pp::Lanes;
  auto& st = *s_;
  const auto& P = st.p;
  const int64_t index = sample_index_++;
  diag_.t_ns = r.t_ns;
  diag_.sample_index = index;

  TimeNs dt_ns = P.dropout.nominal_dt_ns;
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
      st.log.Log(ev);
      ++st.log.counts.samples[static_cast<size_t>(FaultType::kTimeOrder)];
      diag_.fault.fill(static_cast<int8_t>(FaultType::kTimeOrder));
      fast_clean_ = false;
      return false;
    }
    if (cfg_.robust_filter_enabled && cfg_.dropout.enabled && dt_ns > P.dropout.gap_threshold_ns) [[unlikely]] {
      gap = true;
      pp::LogGap(P.dropout, st.log, t_prev_ns_, dt_ns, index);  // PP §5.4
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

  // Robust digital filter (PP §3, §5): all channels at once, else per channel.
  uint8_t mask = 0;
  const bool fast = fast_ready_ && (cfg_.robust_filter_enabled
                                        ? !gap && !gyro_invalid && !accel_invalid && FilterFast(y, u, r.t_ns, index)
                                        : FilterOffFast(u));
  if (!fast) {
    auto& f = st.f;
    if (f.stuck.restart_lazy) pp::MaterializeRestart(f.stuck, P.stuck, f.predictor);
    fast_clean_ = false;
    for (int c = 0; c < kNumChannels; ++c) {
      const bool g = c < 3;
      const auto cu = static_cast<size_t>(c);
      const double clean = FilterChannel(c, y[cu], u[cu], g ? gyro_invalid : accel_invalid, gap, r.t_ns, index,
                                         &diag_.predicted[cu], &diag_.fault[cu]);
      diag_.cleaned[cu] = clean;
      diag_.z[cu] = std::isfinite(u[cu]) ? (u[cu] - diag_.predicted[cu]) * f.predictor.inv_scale[cu] : 0.0;
      if (diag_.fault[cu] >= 0) mask = static_cast<uint8_t>(mask | (1u << c));
    }
    if (!fast_ready_) UpdateFastReady();
    pp::UpdateSchedule(f.gof, P.gof);
  }
  // Recurrent smoothing (PP §4).
  if (smooth) {
    pp::SmoothAll(st.f.smoother, P.smoothing, diag_.cleaned.data(), diag_.smoothed.data());
  } else {
    diag_.smoothed = diag_.cleaned;
  }
  out->t_ns = r.t_ns;
  out->dt_s = dt_s;
  out->temperature = temperature;
  out->fault_mask = mask;  // != 0 exactly when some channel is faulty
  out->gap = gap;
  out->first = !has_prev_;
  // The fast paths leave every channel as recorded (cleaned = u, no fault;
  // no gap with the filter on, none flagged with it off).
  out->passed_through = fast && !smooth_nav && has_prev_ && !gap;
  has_prev_ = true;
  t_prev_ns_ = r.t_ns;
  return true;
}

// PP §2: the compensation is re-evaluated only when a temperature moved by
// more than the threshold. The first step of the second stage.
__attribute__((always_inline)) inline void PrimaryProcessor::UpdateTemperatureImpl(
    const io::ImuTemperature* temperature) {
  if (temperature == nullptr || !cfg_.calibration.enabled) return;
  auto& comp = s_->comp;
  if (pp::TemperatureMoved(comp, *temperature, cfg_.calibration.temperature_update_threshold_degC)) {
    pp::UpdateCompensation(comp, calibration_, cfg_.calibration, 0, temperature->gyro_degC, false);
    pp::UpdateCompensation(comp, calibration_, cfg_.calibration, 1, temperature->accel_degC, false);
  }
}

// Second stage (PP §2, §6): thermal re-evaluation, calibration and mounting,
// raw-rate integration, decimation, on the navigation input u as three
// (gyro, accel) packets. Its state (comp, dec) is not touched by the first
// stage.
__attribute__((always_inline)) inline bool PrimaryProcessor::IntegrateImpl(const std::array<pp::Lanes, 3>& u,
                                                                           TimeNs t_ns, double dt_s,
                                                                           const io::ImuTemperature* temperature,
                                                                           uint8_t fault_mask, bool gap, bool first,
                                                                           NavIncrement* out) {
  using pp::Lanes;
  auto& st = *s_;
  UpdateTemperatureImpl(temperature);

  // Calibration and mounting (PP eq. 2.2), gyro and accel in the two lanes.
  std::array<Lanes, 3> rate;
  pp::CompensateLanes(st.comp, u, &rate);

  auto& dec = st.dec;
  dec.t_last_ns = t_ns;
  if (first) {
    // First record: its increment covers an unknown interval; it only initializes.
    dec.interval_start_ns = t_ns;
    dec.rate_prev = rate;
    return false;
  }

  // Raw increments, coning and sculling at the raw rate (PP §6.1, eq. 6.3).
  const bool gyro_inc = stream_.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = stream_.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  pp::Integrate(dec, cfg_.decimation, gyro_inc, accel_inc, rate, dt_s);
  ++dec.n_in_interval;
  if (fault_mask != 0) ++dec.faulty_in_interval;
  dec.mask_in_interval = static_cast<uint8_t>(dec.mask_in_interval | fault_mask);
  dec.gap_in_interval = dec.gap_in_interval || gap;

  if (dec.n_in_interval >= static_cast<uint32_t>(rates_.decimation)) {
    pp::EmitInterval(dec, cfg_.decimation.coning_sculling, t_ns, out);  // PP eq. (6.4)
    return true;
  }
  return false;
}

__attribute__((always_inline)) inline bool PrimaryProcessor::IntegrateImpl(const CleanSample& s, NavIncrement* out) {
  return IntegrateImpl(pp::ChannelLanes(s.nav_in), s.t_ns, s.dt_s, s.temperature, s.fault_mask, s.gap, s.first, out);
}

// Push() takes the navigation input straight from the first stage's
// arrays (no copy through CleanSample::nav_in).
SINSID_PP_HOT_CLONES bool PrimaryProcessor::Push(const io::ImuRecord& r, const io::ImuTemperature* temperature,
                                                 uint16_t status, NavIncrement* out) {
  CleanSample s;
  if (!CleanImpl(r, temperature, status, &s)) return false;
  return IntegrateImpl(pp::ChannelLanes(NavInput()), s.t_ns, s.dt_s, s.temperature, s.fault_mask, s.gap, s.first,
                       out);
}

SINSID_PP_HOT_CLONES bool PrimaryProcessor::Clean(const io::ImuRecord& r, const io::ImuTemperature* temperature,
                                                  uint16_t status, CleanSample* out) {
  if (!CleanImpl(r, temperature, status, out)) return false;
  out->nav_in = NavInput();
  return true;
}

SINSID_PP_HOT_CLONES bool PrimaryProcessor::Integrate(const CleanSample& s, NavIncrement* out) {
  return IntegrateImpl(s, out);
}

// What Clean() makes of a record it passes through: dt_s = NsToS(dt_ns) and
// u = y * (1 / dt_s) for increments, else y (one IEEE product per element,
// as Clean's packets), as (gyro, accel) packets.
__attribute__((always_inline)) inline std::array<pp::Lanes, 3> PrimaryProcessor::PassThroughImpl(
    const io::ImuRecord& r, TimeNs t_prev_ns, double* dt_s) const {
  using pp::Lanes;
  *dt_s = NsToS(r.t_ns - t_prev_ns);
  const double inv_dt = 1.0 / *dt_s;
  const Lanes scale(stream_.gyro_signal == io::GyroSignal::kAngleIncrement_rad ? inv_dt : 1.0,
                    stream_.accel_signal == io::AccelSignal::kVelocityIncrement_mps ? inv_dt : 1.0);
  return {Lanes(r.gyro[0], r.accel[0]) * scale, Lanes(r.gyro[1], r.accel[1]) * scale,
          Lanes(r.gyro[2], r.accel[2]) * scale};
}

void PrimaryProcessor::PassThrough(const io::ImuRecord& r, const io::ImuTemperature* temperature, TimeNs t_prev_ns,
                                   CleanSample* out) const {
  const std::array<pp::Lanes, 3> u = PassThroughImpl(r, t_prev_ns, &out->dt_s);
  out->t_ns = r.t_ns;
  for (size_t k = 0; k < 3; ++k) {
    out->nav_in[k] = u[k][0];
    out->nav_in[k + 3] = u[k][1];
  }
  out->temperature = temperature;
  out->fault_mask = 0;
  out->gap = false;
  out->first = false;
  out->passed_through = true;
}

// PassThrough() and Integrate() in one call, the packets kept in registers.
SINSID_PP_HOT_CLONES bool PrimaryProcessor::IntegratePassThrough(const io::ImuRecord& r,
                                                                 const io::ImuTemperature* temperature,
                                                                 TimeNs t_prev_ns, NavIncrement* out) {
  double dt_s = 0.0;
  const std::array<pp::Lanes, 3> u = PassThroughImpl(r, t_prev_ns, &dt_s);
  return IntegrateImpl(u, r.t_ns, dt_s, temperature, 0, false, false, out);
}

bool PrimaryProcessor::Flush(NavIncrement* out) {
  auto& dec = s_->dec;
  if (dec.n_in_interval == 0) return false;
  pp::EmitInterval(dec, cfg_.decimation.coning_sculling, dec.t_last_ns, out);
  return true;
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
