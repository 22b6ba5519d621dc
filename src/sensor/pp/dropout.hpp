#pragma once
// PP §5 dropouts: status-invalid or non-finite samples (per channel), and
// PP §5.4 time gaps (the whole IMU), which are bridged, never filled.
#include <algorithm>
#include <cmath>

#include "sensor/pp/fault_log.hpp"

namespace sinsid::sensor::pp {

struct DropoutParams {
  TimeNs nominal_dt_ns = 0;
  TimeNs gap_threshold_ns = 0;  // a time step above this is a gap
};

SINSID_PP_INLINE DropoutParams MakeDropoutParams(const PrimaryProcessingConfig& c, double raw_rate_hz) {
  DropoutParams d;
  d.nominal_dt_ns = std::max<TimeNs>(1, static_cast<TimeNs>(std::llround(1e9 / raw_rate_hz)));
  d.gap_threshold_ns = static_cast<TimeNs>(std::llround(c.dropout.gap_factor * static_cast<double>(d.nominal_dt_ns)));
  return d;
}

/// A time gap of dt_ns after t_prev_ns, detected at sample `index`: logged
/// on the imu channel with the number of missing samples (PP §5.4).
SINSID_PP_INLINE void LogGap(const DropoutParams& dp, FaultLog& log, TimeNs t_prev_ns, TimeNs dt_ns, int64_t index) {
  FaultEvent ev;
  ev.t_ns = t_prev_ns + dp.nominal_dt_ns;  // first missing sample
  ev.sample_index = index;
  ev.duration_samples = std::max<int64_t>(1, (dt_ns + dp.nominal_dt_ns / 2) / dp.nominal_dt_ns - 1);
  ev.channel = kImuChannel;
  ev.type = FaultType::kDropout;
  ev.action = FaultAction::kBridged;
  ev.statistic = NsToS(dt_ns);
  ev.threshold = NsToS(dp.gap_threshold_ns);
  log.Log(ev);
  log.counts.samples[static_cast<size_t>(FaultType::kDropout)] += ev.duration_samples;
}

}  // namespace sinsid::sensor::pp
