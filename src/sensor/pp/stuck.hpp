#pragma once
// PP §5.6 stuck detection: runs of equal recorded values, implausible for the
// channel's own run-length statistics; PP §5 rewind of the predictor to the
// start of a stuck run.
#include "sensor/pp/predictor.hpp"

namespace sinsid::sensor::pp {

struct StuckParams {
  bool enabled = false;
  alignas(16) A6<double> tol{};  // |y - y_ref| <= tol counts as equal, in recorded units
  int64_t min_run = 0;           // stuck.min_samples, or kNever when off
  double log_pfa = 0.0;          // ln(stuck.false_alarm_probability)
  double run_w = 0.0;            // EWMA weight of the run-length mean, 1 / run_length_window_runs
  double tail_factor = 0.0;      // stuck.run_length_tail_factor
  int64_t never_changed_run = 0; // required length before any run has ended: 10 warm-up lengths
};
StuckParams MakeStuckParams(const PrimaryProcessingConfig& c, const ImuStreamInfo& stream);

/// Per channel: the current constant run and the run-length statistics.
/// After a sample on which every run restarted (fast path), the run start
/// and the predictor snapshot are brought up to date lazily (restart_lazy,
/// MaterializeRestart; PP §9).
struct StuckState {
  alignas(16) A6<double> snap_level{}, snap_slope{}, snap_var{};  // predictor at the start of a constant run
  alignas(16) A6<double> ref{};
  alignas(16) A6<TimeNs> start_t_ns{};
  alignas(16) A6<int64_t> start_index{}, run{};
  alignas(16) A6<int64_t> need{};  // run length at which the stuck test is next evaluated / declared
  // EWMA (weight w) of (ended run length - 1) and 1 - EWMA of 1 (bias
  // correction): mean run length = 1 + run_excess / (1 - run_deficit). A run
  // of one sample only scales both by (1 - w).
  alignas(16) A6<double> run_excess{}, run_deficit{};
  A6<bool> evaluated{};  // the plausibility of the current run has been evaluated
  bool restart_lazy = false;  // see MaterializeRestart()
  int64_t restart_index = 0;
  TimeNs restart_t_ns = 0;
};

/// Shortest implausible run of equal values on channel c (PP §5.6).
int64_t RunNeeded(const StuckState& s, const StuckParams& sp, size_t c);
/// A constant run of `length` samples ended on channel c.
void EndRun(StuckState& s, const StuckParams& sp, size_t c, int64_t length);
/// Writes the run start and predictor snapshot that the fast path left implicit.
void MaterializeRestart(StuckState& s, const StuckParams& sp, const PredictorState& pred);

/// (1 - w) x of the run statistics, flushed to 0 below 1e-200: a run of
/// one-sample runs (continuous data) would otherwise decay them into
/// subnormal numbers, whose arithmetic is ~100 times slower.
SINSID_PP_INLINE double DecayRunStat(const StuckParams& sp, double x) {
  const double y = (1.0 - sp.run_w) * x;
  return y > 1e-200 ? y : 0.0;
}

/// A new constant run starts at sample `index` with value y.
SINSID_PP_INLINE void StartRun(StuckState& s, const StuckParams& sp, size_t c, double y, int64_t index,
                               TimeNs t_ns) {
  s.ref[c] = y;
  s.run[c] = 1;
  s.start_index[c] = index;
  s.start_t_ns[c] = t_ns;
  s.need[c] = sp.min_run;
  s.evaluated[c] = false;
}

/// First sample of channel c: one run of one sample, no run ended yet.
SINSID_PP_INLINE void StartChannel(StuckState& s, const StuckParams& sp, size_t c, double y, double u,
                                   int64_t index, TimeNs t_ns) {
  StartRun(s, sp, c, y, index, t_ns);
  s.run_excess[c] = 0.0;
  s.run_deficit[c] = 1.0;
  s.snap_level[c] = u;
  s.snap_slope[c] = 0.0;
  s.snap_var[c] = 0.0;
}

/// Valid sample y on channel c: continues or restarts its constant run.
/// True when the run restarted; *step is then |y - y_ref|.
SINSID_PP_INLINE bool TrackRun(StuckState& s, const StuckParams& sp, size_t c, double y, int64_t index, TimeNs t_ns,
                               double* step) {
  const double dy = std::fabs(y - s.ref[c]);
  if (dy <= sp.tol[c]) {
    ++s.run[c];
    return false;
  }
  *step = dy;
  EndRun(s, sp, c, s.run[c]);
  StartRun(s, sp, c, y, index, t_ns);
  return true;
}

/// Stuck test of channel c (no other fault on the sample, detector on). At
/// detection the predictor is rewound to the start of the run and coasts
/// from there, and *p is its new prediction. True when the sample is stuck.
SINSID_PP_INLINE bool TestStuck(StuckState& s, const StuckParams& sp, PredictorState& pred,
                                const PredictorParams& pp, size_t c, bool warm, double* p, double* stat,
                                double* thr) {
  if (s.run[c] >= s.need[c]) {
    // The run reached min_samples: evaluate once (warm, i.e. with a noise
    // scale) how long it must last to be implausible (PP §5.6).
    if (!s.evaluated[c] && warm) {
      s.need[c] = RunNeeded(s, sp, c);
      s.evaluated[c] = true;
    }
  }
  if (!(s.evaluated[c] && s.run[c] >= s.need[c])) return false;
  *stat = static_cast<double>(s.run[c]);
  *thr = static_cast<double>(s.need[c]);
  if (s.run[c] == s.need[c]) {
    // Detection: rewind the predictor to the start of the run and coast
    // from there, so the replacement does not follow the stuck value.
    pred.level[c] = s.snap_level[c];
    pred.slope[c] = s.snap_slope[c];
    pred.var[c] = s.snap_var[c];
    for (int64_t k = 1; k < s.run[c]; ++k) {
      pred.level[c] += pred.slope[c];
      pred.slope[c] *= pp.slope_decay;
    }
    *p = pred.level[c] + pred.slope[c];
  }
  return true;
}

/// An accepted sample restarted the run: the predictor snapshot is the state just updated.
SINSID_PP_INLINE void Snapshot(StuckState& s, const PredictorState& pred, size_t c) {
  s.snap_level[c] = pred.level[c];
  s.snap_slope[c] = pred.slope[c];
  s.snap_var[c] = pred.var[c];
}

/// Fast path (PP §9), before anything is committed: a channel continues its
/// constant run when d_stuck = |y - y_ref| - tol <= 0; false (slow path) when
/// a run reaches the length of its next test.
SINSID_PP_INLINE bool FastCheck(StuckState& s, const StuckParams& sp, const PredictorState& pred,
                                const Array6d& d_stuck) {
  if (s.restart_lazy) MaterializeRestart(s, sp, pred);
  for (size_t c = 0; c < kNumChannels; ++c) {
    if (d_stuck[static_cast<Eigen::Index>(c)] > 0.0 || s.run[c] + 1 < s.need[c]) continue;
    if (s.evaluated[c]) return false;  // the run reaches its required length: FilterChannel declares it
    // First test of this run (PP §5.6): the required length depends only on
    // the run statistics, which this sample does not change, so it is the
    // value FilterChannel would compute; most runs then stay on the fast path.
    s.need[c] = RunNeeded(s, sp, c);
    s.evaluated[c] = true;
    if (s.run[c] + 1 >= s.need[c]) return false;
  }
  return true;
}

/// Fast path commit, after the predictor's (the snapshot is the state just
/// committed). all_restart: d_stuck > 0 on every channel.
SINSID_PP_INLINE void FastCommit(StuckState& s, const StuckParams& sp, const PredictorState& pred, const CMap6& y,
                                 const Array6d& d_stuck, bool all_restart, int64_t index, TimeNs t_ns) {
  if (all_restart) {
    Map6(s.ref.data()) = y;
    // Every run ended: with the lazy restart pending they were all one sample long.
    if (s.restart_lazy) {  // EndRun(c, 1) on every channel
      for (size_t c = 0; c < kNumChannels; ++c) {  // plain loop: the Eigen scalar-product kernel is not inlined here
        s.run_excess[c] = DecayRunStat(sp, s.run_excess[c]);
        s.run_deficit[c] = DecayRunStat(sp, s.run_deficit[c]);
      }
    } else {
      for (size_t c = 0; c < kNumChannels; ++c) EndRun(s, sp, c, s.run[c]);
    }
    // The constant run restarts on every channel: the run start and the
    // predictor snapshot (PP §5) are this sample and the state just
    // committed; they are written only when needed (MaterializeRestart).
    s.restart_lazy = true;
    s.restart_index = index;
    s.restart_t_ns = t_ns;
  } else {
    for (size_t c = 0; c < kNumChannels; ++c) {
      if (d_stuck[static_cast<Eigen::Index>(c)] > 0.0) {
        EndRun(s, sp, c, s.run[c]);
        s.ref[c] = y[static_cast<Eigen::Index>(c)];
        s.run[c] = 1;
        s.need[c] = sp.min_run;
        s.evaluated[c] = false;
        s.start_index[c] = index;
        s.start_t_ns[c] = t_ns;
        Snapshot(s, pred, c);
      } else {
        ++s.run[c];
      }
    }
  }
}

}  // namespace sinsid::sensor::pp
