#pragma once
// PP §5 saturation: |u| at the configured limit; PP §5.3 the replacement is
// never inside the limit.
#include <cmath>

#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

struct SaturationParams {
  alignas(16) A6<double> limit{};  // rate units; inf when off
  alignas(16) A6<double> below{};  // largest double below limit: |u| >= limit <=> |u| > below
};

SINSID_PP_INLINE SaturationParams MakeSaturationParams(const PrimaryProcessingConfig& c) {
  SaturationParams s;
  const double sat_factor = 1.0 - c.saturation.relative_margin;
  for (size_t ch = 0; ch < kNumChannels; ++ch) {
    const double lim = ch < 3 ? c.saturation.gyro_limit_radps : c.saturation.accel_limit_mps2;
    s.limit[ch] = (c.saturation.enabled && lim > 0.0) ? lim * sat_factor : kInf;
    s.below[ch] = std::nextafter(s.limit[ch], 0.0);  // |u| >= limit <=> |u| > below
  }
  return s;
}

SINSID_PP_INLINE bool Saturated(const SaturationParams& sp, size_t c, double u) { return std::fabs(u) >= sp.limit[c]; }

/// PP §5.3: the true value is at least the recorded (limit) value u in
/// magnitude, so a replacement inside it is replaced by u.
SINSID_PP_INLINE double NotInsideLimit(double clean, double u) {
  return !(std::fabs(clean) >= std::fabs(u) && clean * u > 0.0) ? u : clean;
}

}  // namespace sinsid::sensor::pp
