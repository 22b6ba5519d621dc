#pragma once
// Time is int64 nanoseconds on the drive's own time base (conventions: basalt).
// Double seconds are formed locally, only where a formula needs dt_s.
#include <cmath>
#include <cstdint>

namespace sinsid {

using TimeNs = int64_t;
inline constexpr TimeNs kNsPerS = 1'000'000'000;

constexpr double NsToS(TimeNs t_ns) { return static_cast<double>(t_ns) * 1e-9; }
/// Seconds to nanoseconds, rounded to nearest (the text formats carry
/// microseconds at best, so rounding makes the import exact).
inline TimeNs SToNs(double t_s) { return static_cast<TimeNs>(std::llround(t_s * 1e9)); }

}  // namespace sinsid
