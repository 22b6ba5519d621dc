// PP §5.6 stuck detection: required run length and run-length statistics.
#include "sensor/pp/stuck.hpp"

namespace sinsid::sensor::pp {

StuckParams MakeStuckParams(const PrimaryProcessingConfig& c, const ImuStreamInfo& stream) {
  StuckParams s;
  s.enabled = c.stuck.enabled;
  const double dt_nom_s = 1.0 / stream.raw_rate_hz;
  const bool gyro_inc = stream.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = stream.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  for (size_t ch = 0; ch < kNumChannels; ++ch) {
    const bool gyro = ch < 3;
    // Stuck tolerance is applied to the recorded value (increment or rate).
    s.tol[ch] = (gyro ? c.stuck.gyro_tolerance_radps : c.stuck.accel_tolerance_mps2) *
                ((gyro ? gyro_inc : accel_inc) ? dt_nom_s : 1.0);
  }
  s.min_run = c.stuck.enabled ? c.stuck.min_samples : kNever;
  s.log_pfa = std::log(c.stuck.false_alarm_probability);
  s.run_w = 1.0 / c.stuck.run_length_window_runs;
  s.tail_factor = c.stuck.run_length_tail_factor;
  s.never_changed_run = std::max<int64_t>(s.min_run, 10 * int64_t{c.predictor.warmup_samples});
  return s;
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
int64_t RunNeeded(const StuckState& s, const StuckParams& sp, size_t c) {
  if (!(sp.log_pfa < 0.0)) return sp.min_run;  // test off
  if (!(s.run_deficit[c] < 1.0)) return sp.never_changed_run;
  const double mean_excess = s.run_excess[c] / (1.0 - s.run_deficit[c]);  // mean run length - 1
  const double tail_mean = 1.0 + sp.tail_factor * std::max(0.0, mean_excess);
  const double log_p = std::log1p(-1.0 / tail_mean);  // ln p of the geometric tail, accurate near p = 1
  if (!(log_p < 0.0)) return sp.min_run;              // tail_mean = 1: no repetitions
  const double L = std::ceil(1.0 + sp.log_pfa / log_p);
  if (!(L < 1e15)) return kNever;
  return std::max(sp.min_run, static_cast<int64_t>(L));
}

// A constant run of `length` samples ended on channel c: it updates the mean
// run length. A run declared stuck counts with its required length (a
// censored value: the law's tail reaches at least there), so that one fault
// hardly changes the statistic, while a channel whose long runs were all
// declared stuck still learns them (each raises the next requirement by a
// factor ~ k ln(1/P) / 2, so a false alarm does not repeat).
void EndRun(StuckState& s, const StuckParams& sp, size_t c, int64_t length) {
  if (s.evaluated[c] && length > s.need[c]) length = s.need[c];
  s.run_excess[c] = DecayRunStat(sp, s.run_excess[c]) + sp.run_w * static_cast<double>(length - 1);
  s.run_deficit[c] = DecayRunStat(sp, s.run_deficit[c]);
}

// Writes the run start and predictor snapshot that the fast path left
// implicit (all runs restarted at restart_index; the predictor has not
// changed since). Called before anything reads or updates them.
void MaterializeRestart(StuckState& s, const StuckParams& sp, const PredictorState& pred) {
  s.run.fill(1);
  s.start_index.fill(s.restart_index);
  s.start_t_ns.fill(s.restart_t_ns);
  s.snap_level = pred.level;
  s.snap_slope = pred.slope;
  s.snap_var = pred.var;
  s.need.fill(sp.min_run);
  s.evaluated.fill(false);
  s.restart_lazy = false;
}

}  // namespace sinsid::sensor::pp
