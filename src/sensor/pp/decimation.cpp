// PP §6 decimation: navigation rate (nominal rates) and the compensated
// increment of a navigation interval.
#include "sensor/pp/decimation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sinsid::sensor {

// ---------------------------------------------------------------------------
// Rates

Expected<ImuRateResolution> ResolveImuRates(double measured_hz, const PrimaryProcessingConfig::Decimation& d) {
  if (!(measured_hz > 0.0) || !std::isfinite(measured_hz))
    return BadInput("imu stream", 0, "raw_rate_hz", "raw sample rate must be > 0");
  const double tol = d.nominal_rate_tolerance;
  ImuRateResolution r;
  r.measured_hz = measured_hz;
  r.auto_rate = d.nav_rate_hz == 0.0;
  char buf[400];
  if (r.auto_rate) {
    const double whole_hz = std::round(measured_hz);
    r.nominal_hz = whole_hz >= 1.0 && std::fabs(measured_hz - whole_hz) <= tol * whole_hz ? whole_hz : measured_hz;
    r.decimation = std::max(1, static_cast<int>(std::lround(r.nominal_hz / 100.0)));
  } else {
    const double ratio = measured_hz / d.nav_rate_hz;
    const double n = std::round(ratio);
    if (n < 1.0 || std::fabs(ratio - n) > tol * n) {
      // The nav rates nearest the one asked for that this stream can give.
      const double lo = std::max(1.0, std::floor(ratio)), hi = std::max(1.0, std::ceil(ratio));
      std::snprintf(buf, sizeof buf,
                    "measured IMU rate %.6g Hz is not within %.3g %% of an integer multiple of %.6g Hz; "
                    "use \"auto\" or a rate near %.6g Hz (every %.0f samples) or %.6g Hz (every %.0f)",
                    measured_hz, 100.0 * tol, d.nav_rate_hz, measured_hz / lo, lo, measured_hz / hi, hi);
      return Error{ErrorCode::kBadUsage, "primary processing config", 0, "decimation.nav_rate_hz", buf};
    }
    r.decimation = static_cast<int>(n);
    r.nominal_hz = n * d.nav_rate_hz;
  }
  r.nav_rate_hz = r.nominal_hz / r.decimation;
  return r;
}

namespace pp {

void EmitInterval(DecimationState& s, ConingSculling method, TimeNs t_ns, NavIncrement* out) {
  // PP eq. (6.4): phi = alpha + beta, dv_sf = v + dv_rot + dv_scul.
  const bool cs = method != ConingSculling::kNone;
  const Vec3 alpha(s.sum[0][0], s.sum[1][0], s.sum[2][0]), v(s.sum[0][1], s.sum[1][1], s.sum[2][1]);  // PP §6
  out->increment.t_ns = t_ns;
  out->increment.dt_s = NsToS(t_ns - s.interval_start_ns);
  out->sum_dtheta_b_rad = alpha;
  out->sum_dv_b_mps = v;
  out->coning_b_rad = cs ? s.beta : Vec3::Zero();
  // Rotation compensation to third order: exact for a constant rate and specific force.
  out->rotation_b_mps =
      cs ? Vec3(0.5 * alpha.cross(v) + (1.0 / 6.0) * alpha.cross(alpha.cross(v))) : Vec3::Zero();
  out->sculling_b_mps = cs ? s.scul : Vec3::Zero();
  out->increment.dtheta_b_rad = alpha + out->coning_b_rad;
  out->increment.dv_b_mps = v + out->rotation_b_mps + out->sculling_b_mps;
  out->raw_samples = s.n_in_interval;
  out->faulty_samples = s.faulty_in_interval;
  out->fault_channel_mask = s.mask_in_interval;
  out->contains_gap = s.gap_in_interval;
  for (size_t i = 0; i < 3; ++i) s.sum[i].setZero();
  s.beta.setZero();
  s.scul.setZero();
  s.n_in_interval = 0;
  s.faulty_in_interval = 0;
  s.mask_in_interval = 0;
  s.gap_in_interval = false;
  s.interval_start_ns = t_ns;
}

}  // namespace pp
}  // namespace sinsid::sensor
