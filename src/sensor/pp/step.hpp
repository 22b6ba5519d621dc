#pragma once
// PP §5.1 two-sided CUSUM on the normalized residual, PP §5.2 level shift
// after an alarm, PP §5.5 large steps (persistent outliers) and the merge of
// the steps of one episode.
#include <algorithm>

#include "sensor/pp/fault_log.hpp"
#include "sensor/pp/predictor.hpp"

namespace sinsid::sensor::pp {

struct StepParams {
  bool enabled = false;
  double k = 0.0, h = 0.0;   // CUSUM drift and threshold (sigma)
  double h_fast = 0.0;       // h, or inf when off (fast path, PP §9)
  int64_t merge_samples = 0; // step.merge_window_s at the nominal rate
};
StepParams MakeStepParams(const PrimaryProcessingConfig& c, double raw_rate_hz);

struct StepState {
  alignas(16) A6<double> cusum_pos{}, cusum_neg{};
  alignas(16) A6<int64_t> cusum_pos_start{}, cusum_neg_start{};  // onset estimates (last zero)
  alignas(16) A6<TimeNs> cusum_pos_t_ns{}, cusum_neg_t_ns{};
  alignas(16) A6<int64_t> event{}, until{};  // last step episode (log index, -1 none) and its merge limit (sample index)
};

SINSID_PP_INLINE void StartChannel(StepState& s, size_t c) { s.event[c] = s.until[c] = -1; }

/// Sample `index` is within the merge window of the last step of channel c.
SINSID_PP_INLINE bool InTransient(const StepState& s, const StepParams& sp, size_t c, int64_t index) {
  return index <= s.until[c] && sp.enabled;
}

/// PP §5.5: a step at `index` within the merge window of the last one on
/// channel c continues that episode. False when it is a new step.
bool ContinueStep(StepState& s, const StepParams& sp, FaultLog& log, size_t c, int64_t index);

/// PP §5.5: a run of outliers longer than a spike (statistic z^2 = stat) is a
/// level change: the open spike episode is re-classified as a step, or the
/// step continues the last one, or a new step is logged. The caller restarts
/// the predictor at the new level.
SINSID_PP_INLINE void LargeStep(StepState& s, const StepParams& sp, EpisodeState& ep, FaultLog& log, int c,
                                TimeNs t_ns, int64_t index, double stat, double spike_z2, int spike_max_length) {
  const auto cu = static_cast<size_t>(c);
  if (ep.open_type[cu] != static_cast<int8_t>(FaultType::kSpike) && ContinueStep(s, sp, log, cu, index)) {
    // Same episode as the last step (PP §5.5): nothing new in the log.
  } else if (ep.open_type[cu] == static_cast<int8_t>(FaultType::kSpike)) {
    const auto spike = static_cast<size_t>(FaultType::kSpike), step = static_cast<size_t>(FaultType::kStep);
    int64_t dur = spike_max_length;
    if (ep.open_event[cu] >= 0) {
      auto& ev = log.events[static_cast<size_t>(ep.open_event[cu])];
      ev.type = FaultType::kStep;
      ev.action = FaultAction::kPredictorReset;
      dur = ev.duration_samples;
    }
    auto& counts = log.counts;
    --counts.episodes[spike];
    ++counts.episodes[step];
    --counts.episodes_by_channel[cu][spike];
    ++counts.episodes_by_channel[cu][step];
    counts.samples[spike] -= dur;
    counts.samples[step] += dur;
    s.event[cu] = ep.open_event[cu];
    s.until[cu] = index + sp.merge_samples;
  } else {
    OpenEpisode(ep, log, c, FaultType::kStep, FaultAction::kPredictorReset, t_ns, index, 0, stat, spike_z2);
    s.event[cu] = ep.open_event[cu];
    s.until[cu] = index + sp.merge_samples;
  }
}

/// The CUSUM statistics restart (after a level change).
SINSID_PP_INLINE void ResetCusum(StepState& s, size_t c) { s.cusum_pos[c] = s.cusum_neg[c] = 0.0; }

/// Two-sided CUSUM on the normalized residual z of an accepted, warm sample
/// (PP eq. 5.1); the onset estimate is the last sample where the statistic
/// was zero. An alarm shifts the predictor level (PP eq. 5.2).
SINSID_PP_INLINE void Cusum(StepState& s, const StepParams& sp, FaultLog& log, PredictorState& pred, int c, double z,
                            TimeNs t_ns, int64_t index) {
  const auto cu = static_cast<size_t>(c);
  const double k = sp.k, h = sp.h;
  if (s.cusum_pos[cu] <= 0.0) { s.cusum_pos_start[cu] = index; s.cusum_pos_t_ns[cu] = t_ns; }
  if (s.cusum_neg[cu] <= 0.0) { s.cusum_neg_start[cu] = index; s.cusum_neg_t_ns[cu] = t_ns; }
  s.cusum_pos[cu] = std::max(0.0, s.cusum_pos[cu] + z - k);
  s.cusum_neg[cu] = std::max(0.0, s.cusum_neg[cu] - z - k);
  if ((s.cusum_pos[cu] > h || s.cusum_neg[cu] > h) && ContinueStep(s, sp, log, cu, index)) {
    // The tail of a recent step (same episode, PP §5.5): accept the level, no new event.
    const bool pos = s.cusum_pos[cu] > h;
    const double g = pos ? s.cusum_pos[cu] : s.cusum_neg[cu];
    const int64_t n = index - (pos ? s.cusum_pos_start[cu] : s.cusum_neg_start[cu]) + 1;
    const double shift = (k + g / static_cast<double>(n)) / pred.inv_scale[cu];
    pred.level[cu] += pos ? shift : -shift;
    ResetCusum(s, cu);
  } else if (s.cusum_pos[cu] > h || s.cusum_neg[cu] > h) {
    const bool pos = s.cusum_pos[cu] > h;
    FaultEvent ev;
    ev.t_ns = pos ? s.cusum_pos_t_ns[cu] : s.cusum_neg_t_ns[cu];
    ev.sample_index = pos ? s.cusum_pos_start[cu] : s.cusum_neg_start[cu];
    ev.duration_samples = index - ev.sample_index + 1;
    ev.channel = static_cast<uint8_t>(c);
    ev.type = FaultType::kStep;
    ev.action = FaultAction::kPredictorReset;
    ev.statistic = pos ? s.cusum_pos[cu] : s.cusum_neg[cu];
    ev.threshold = h;
    s.event[cu] = log.Log(ev);
    s.until[cu] = index + sp.merge_samples;
    ++log.counts.samples[static_cast<size_t>(FaultType::kStep)];
    // Accept the new level: shift estimate k + g / N (in scale units) since
    // the onset (PP eq. 5.2), so that the alarm does not repeat.
    const double shift = (k + ev.statistic / static_cast<double>(ev.duration_samples)) / pred.inv_scale[cu];
    pred.level[cu] += pos ? shift : -shift;
    ResetCusum(s, cu);
  }
}

/// Fast path (PP §9): the candidate CUSUM statistics of all channels (PP eq. 5.1).
SINSID_PP_INLINE void FastCandidates(const StepState& s, const StepParams& sp, const Array6d& z, Array6d* cp,
                                     Array6d* cn) {
  *cp = Array6d::Zero().max(CMap6(s.cusum_pos.data()) + z - sp.k);
  *cn = Array6d::Zero().max(CMap6(s.cusum_neg.data()) - z - sp.k);
}

/// Fast path commit: onset estimates, then the candidates.
SINSID_PP_INLINE void FastCommit(StepState& s, const Array6d& cp, const Array6d& cn, int64_t index, TimeNs t_ns) {
  for (size_t c = 0; c < kNumChannels; ++c) {  // onset estimates: last sample with g = 0 (branch-free selects)
    const bool pos0 = s.cusum_pos[c] <= 0.0, neg0 = s.cusum_neg[c] <= 0.0;
    s.cusum_pos_start[c] = pos0 ? index : s.cusum_pos_start[c];
    s.cusum_pos_t_ns[c] = pos0 ? t_ns : s.cusum_pos_t_ns[c];
    s.cusum_neg_start[c] = neg0 ? index : s.cusum_neg_start[c];
    s.cusum_neg_t_ns[c] = neg0 ? t_ns : s.cusum_neg_t_ns[c];
  }
  Map6(s.cusum_pos.data()) = cp;
  Map6(s.cusum_neg.data()) = cn;
}

}  // namespace sinsid::sensor::pp
