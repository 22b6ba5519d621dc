// PP §5.5 steps: parameters and the merge of the steps of one episode.
#include "sensor/pp/step.hpp"

#include <cmath>

namespace sinsid::sensor::pp {

StepParams MakeStepParams(const PrimaryProcessingConfig& c, double raw_rate_hz) {
  StepParams s;
  s.enabled = c.step.enabled;
  s.k = c.step.cusum_drift_sigma;
  s.h = c.step.cusum_threshold_sigma;
  s.h_fast = c.step.enabled ? c.step.cusum_threshold_sigma : kInf;
  s.merge_samples = static_cast<int64_t>(std::llround(c.step.merge_window_s * raw_rate_hz));
  return s;
}

// PP §5.5: a step at sample `index` within step.merge_window_s of the last
// one on channel c continues that episode (a manoeuvre onset with its
// transient, or a sensor step, is one event): the logged event is extended
// to this sample and its merge window renewed. False when it is a new step.
bool ContinueStep(StepState& s, const StepParams& sp, FaultLog& log, size_t c, int64_t index) {
  if (!(index <= s.until[c])) return false;
  if (s.event[c] >= 0) {
    auto& ev = log.events[static_cast<size_t>(s.event[c])];
    log.counts.samples[static_cast<size_t>(FaultType::kStep)] +=
        std::max<int64_t>(0, index - ev.sample_index + 1 - ev.duration_samples);
    ev.duration_samples = std::max(ev.duration_samples, index - ev.sample_index + 1);
  }
  s.until[c] = index + sp.merge_samples;
  return true;
}

}  // namespace sinsid::sensor::pp
