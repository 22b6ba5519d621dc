#pragma once
// PP §3.3 predictive chi-square test (spike) and PP §5.5 eq. (5.3): the
// integral withheld by the replacements of a spike run that turns out to be
// the start of a step.
#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

struct SpikeParams {
  bool enabled = false;
  double z2 = 0.0;       // threshold on z^2, PP eq. (3.3)
  double z2_fast = 0.0;  // z2, or inf when off (fast path, PP §9)
  int max_length = 0;    // longer runs of outliers are a step
};
/// lambda: EWMA weight of the noise scale (PP §3.2), which makes z Student t.
SpikeParams MakeSpikeParams(const PrimaryProcessingConfig& c, double lambda);

struct SpikeState {
  alignas(16) A6<int32_t> outlier_run{};
  // Sum of (u - replacement) over the open spike episode: returned with the
  // sample that turns the episode into a step, so the integral is kept (PP §5.5).
  alignas(16) A6<double> withheld{};
};

enum class SpikeVerdict : uint8_t { kNone, kSpike, kStep };

/// Test of the normalized residual z (PP eq. 3.3) on channel c. An outlier
/// is a spike while the run of outliers is at most max_length long; a longer
/// run, or an outlier within the transient of a step (`in_step_transient`),
/// is a step (PP §5.5).
SINSID_PP_INLINE SpikeVerdict TestSpike(SpikeState& s, const SpikeParams& sp, size_t c, double z,
                                        bool in_step_transient) {
  if (z * z > sp.z2) {  // PP eq. (3.3)
    if (in_step_transient) return SpikeVerdict::kStep;  // still in the transient of a step: restart at once (PP §5.5)
    if (++s.outlier_run[c] > sp.max_length) return SpikeVerdict::kStep;
    return SpikeVerdict::kSpike;
  }
  s.outlier_run[c] = 0;
  return SpikeVerdict::kNone;
}

}  // namespace sinsid::sensor::pp
