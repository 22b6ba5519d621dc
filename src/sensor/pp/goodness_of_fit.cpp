// PP §3.4 windowed goodness-of-fit test: thresholds and the fast-path schedule.
#include "sensor/pp/goodness_of_fit.hpp"

#include <algorithm>

namespace sinsid::sensor::pp {

GofParams MakeGofParams(const PrimaryProcessingConfig& c) {
  GofParams g;
  g.enabled = c.gof.enabled;
  g.binning = NormalBinning(c.gof.bins);
  // Combined test: each statistic at half the window false-alarm probability (PP eq. 3.7).
  g.chi2_thr = ChiSquareUpperQuantile(0.5 * c.gof.false_alarm_probability, c.gof.bins - 1.0);
  g.omega2_thr = CramerVonMisesUpperQuantile(0.5 * c.gof.false_alarm_probability);
  g.window = static_cast<uint32_t>(c.gof.window_samples);
  return g;
}

// GoF bookkeeping of the fast path after a slow-path sample: samples until the
// first channel's window is complete, and whether a window starts next.
void UpdateSchedule(GofState& s, const GofParams& gp) {
  if (!gp.enabled) {
    s.countdown = std::numeric_limits<int64_t>::max();
    s.window_start = false;
    return;
  }
  int64_t due = std::numeric_limits<int64_t>::max();
  bool start = false;
  for (size_t c = 0; c < kNumChannels; ++c) {
    due = std::min<int64_t>(due, static_cast<int64_t>(gp.window) - 1 - s.n[c]);
    start = start || s.n[c] == 0;
  }
  s.countdown = due;
  s.window_start = start;
}

}  // namespace sinsid::sensor::pp
