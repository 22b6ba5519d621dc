#include "sinsid/io/validate.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace sinsid::io {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

const char* kAxis[3] = {"x", "y", "z"};

}  // namespace

Status Reject(Error e, const LoadOptions& opt, LoadReport* report) {
  if (!opt.tolerant) return e;
  if (report != nullptr) {
    report->skipped.push_back(SkippedRecord{e.file, e.line, e.field, e.message});
  }
  return {};
}

Status ImuRecordChecker::Check(const ImuRecord& r, const std::string& file, int64_t line) const {
  if (has_last_) {
    if (r.t_ns == last_t_ns_) {
      return BadInput(file, line, "time", "duplicate time stamp " + Num(NsToS(r.t_ns)) + " s");
    }
    if (r.t_ns < last_t_ns_) {
      return BadInput(file, line, "time",
                      "time goes backwards: " + Num(NsToS(r.t_ns)) + " s after " +
                          Num(NsToS(last_t_ns_)) + " s");
    }
  }
  // Increments are judged as rates over the step to the previous sample;
  // for the first increment no step is known, so only finiteness is checked.
  const double dt_s = has_last_ ? NsToS(r.t_ns - last_t_ns_) : 0.0;
  for (int k = 0; k < 3; ++k) {
    const double g = r.gyro[k];
    if (!std::isfinite(g)) return BadInput(file, line, std::string("gyro_") + kAxis[k], "not a finite number");
    double rate = g;
    if (gs_ == GyroSignal::kAngleIncrement_rad) rate = dt_s > 0 ? g / dt_s : 0.0;
    if (std::abs(rate) > opt_.max_abs_rate_radps) {
      return BadInput(file, line, std::string("gyro_") + kAxis[k],
                      "absurd angular rate " + Num(rate) + " rad/s (limit " +
                          Num(opt_.max_abs_rate_radps) + ")");
    }
    const double a = r.accel[k];
    if (!std::isfinite(a)) return BadInput(file, line, std::string("accel_") + kAxis[k], "not a finite number");
    double f = a;
    if (as_ == AccelSignal::kVelocityIncrement_mps) f = dt_s > 0 ? a / dt_s : 0.0;
    if (std::abs(f) > opt_.max_abs_specific_force_mps2) {
      return BadInput(file, line, std::string("accel_") + kAxis[k],
                      "absurd specific force " + Num(f) + " m/s^2 (limit " +
                          Num(opt_.max_abs_specific_force_mps2) + ")");
    }
  }
  return {};
}

Status ImuRecordChecker::CheckTemperature(const ImuTemperature& t, const std::string& file,
                                          int64_t line) const {
  for (int k = 0; k < 3; ++k) {
    for (int s = 0; s < 2; ++s) {
      const float v = s == 0 ? t.gyro_degC[k] : t.accel_degC[k];
      if (std::isfinite(v) && v >= opt_.min_temperature_degC && v <= opt_.max_temperature_degC) continue;
      const std::string field = std::string(s == 0 ? "gyro_temp_" : "accel_temp_") + kAxis[k];
      if (!std::isfinite(v)) return BadInput(file, line, field, "not a finite number");
      return BadInput(file, line, field, "absurd temperature " + Num(v) + " degC");
    }
  }
  return {};
}

Status GnssEpochChecker::Check(const GnssEpoch& g, const std::string& file, int64_t line) const {
  if (has_last_) {
    if (g.t_ns == last_t_ns_) return BadInput(file, line, "time", "duplicate time stamp " + Num(NsToS(g.t_ns)) + " s");
    if (g.t_ns < last_t_ns_) {
      return BadInput(file, line, "time",
                      "time goes backwards: " + Num(NsToS(g.t_ns)) + " s after " + Num(NsToS(last_t_ns_)) + " s");
    }
  }
  if (!std::isfinite(g.lat_rad) || std::abs(g.lat_rad) > 0.5 * kPi) {
    return BadInput(file, line, "latitude", "not a latitude: " + Num(g.lat_rad * kRadToDeg) + " deg");
  }
  if (!std::isfinite(g.lon_rad) || g.lon_rad < -kPi - 1e-12 || g.lon_rad > 2 * kPi + 1e-12) {
    return BadInput(file, line, "longitude", "not a longitude: " + Num(g.lon_rad * kRadToDeg) + " deg");
  }
  if (!std::isfinite(g.h_m) || g.h_m < opt_.min_height_m || g.h_m > opt_.max_height_m) {
    return BadInput(file, line, "height", "absurd height " + Num(g.h_m) + " m");
  }
  static const char* kEnu[3] = {"e", "n", "u"};
  for (int k = 0; k < 3; ++k) {
    if (g.has_velocity) {
      const double v = g.v_enu_mps[k];
      if (!std::isfinite(v) || std::abs(v) > opt_.max_abs_velocity_mps) {
        return BadInput(file, line, std::string("velocity_") + kEnu[k], "absurd velocity " + Num(v) + " m/s");
      }
    }
    const double sp = g.sigma_pos_enu_m[k];
    if (!std::isfinite(sp) || (sp < 0 && sp != -1.0)) {
      return BadInput(file, line, std::string("sigma_pos_") + kEnu[k], "invalid standard deviation " + Num(sp));
    }
    const double sv = g.sigma_vel_enu_mps[k];
    if (!std::isfinite(sv) || (sv < 0 && sv != -1.0)) {
      return BadInput(file, line, std::string("sigma_vel_") + kEnu[k], "invalid standard deviation " + Num(sv));
    }
  }
  return {};
}

double MedianRateHz(const std::vector<TimeNs>& t_ns) {
  if (t_ns.size() < 2) return 0.0;
  std::vector<TimeNs> dt(t_ns.size() - 1);
  for (size_t i = 1; i < t_ns.size(); ++i) dt[i - 1] = t_ns[i] - t_ns[i - 1];
  auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
  std::nth_element(dt.begin(), mid, dt.end());
  return *mid > 0 ? 1e9 / static_cast<double>(*mid) : 0.0;
}

namespace {

void GapsOf(const std::vector<TimeNs>& t, double rate_hz, double factor, const char* stream,
            std::vector<TimeGap>* out) {
  if (t.size() < 2) return;
  if (rate_hz <= 0) rate_hz = MedianRateHz(t);
  if (rate_hz <= 0) return;
  const double limit_ns = factor * 1e9 / rate_hz;
  for (size_t i = 1; i < t.size(); ++i) {
    if (static_cast<double>(t[i] - t[i - 1]) > limit_ns) {
      out->push_back(TimeGap{stream, i, t[i - 1], t[i]});
    }
  }
}

}  // namespace

void FindGaps(const Drive& drive, const LoadOptions& opt, LoadReport* report) {
  std::vector<TimeNs> t(drive.imu.records.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = drive.imu.records[i].t_ns;
  report->imu_gaps.clear();
  GapsOf(t, drive.meta.imu_rate_hz, opt.gap_factor, "imu", &report->imu_gaps);
  t.resize(drive.gnss.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = drive.gnss[i].t_ns;
  report->gnss_gaps.clear();
  GapsOf(t, drive.meta.gnss_rate_hz, opt.gap_factor, "gnss", &report->gnss_gaps);
}

namespace {

/// The first record i >= 1 of the fast pre-scan that is not strictly later
/// than its predecessor, or not finite and within the limits (for
/// increments: the limit times the step), else n. One instantiation per
/// signal type, so that rate data skip the step.
template <bool kGyroInc, bool kAccelInc>
size_t FirstSuspicious(const ImuRecord* recs, size_t n, double wmax, double fmax) {
  for (size_t i = 1; i < n; ++i) {
    const ImuRecord& r = recs[i];
    const TimeNs t_prev_ns = recs[i - 1].t_ns;
    double gl = wmax, al = fmax;
    if constexpr (kGyroInc || kAccelInc) {
      const double dt = NsToS(r.t_ns - t_prev_ns);
      if constexpr (kGyroInc) gl = wmax * dt;
      if constexpr (kAccelInc) al = fmax * dt;
    }
    // Written so that NaN fails the comparisons.
    const bool ok = (r.t_ns > t_prev_ns) & (std::abs(r.gyro[0]) <= gl) & (std::abs(r.gyro[1]) <= gl) &
                    (std::abs(r.gyro[2]) <= gl) & (std::abs(r.accel[0]) <= al) & (std::abs(r.accel[1]) <= al) &
                    (std::abs(r.accel[2]) <= al);
    if (!ok) return i;
  }
  return n;
}

}  // namespace

Status ValidateDrive(const Drive& drive, const std::string& file, const LoadOptions& opt) {
  const auto& imu = drive.imu;
  const size_t n = imu.records.size();
  if (!imu.temperature.empty() && imu.temperature.size() != n) {
    return BadInput(file, 0, "imu.temperature", "has " + std::to_string(imu.temperature.size()) +
                                                    " entries for " + std::to_string(n) + " IMU records");
  }
  if (!imu.status.empty() && imu.status.size() != n) {
    return BadInput(file, 0, "imu.status", "has " + std::to_string(imu.status.size()) +
                                               " entries for " + std::to_string(n) + " IMU records");
  }
  // Locations are formed only on error (no per-record string work on the hot path).
  auto at = [&file](Status s, const char* what, size_t i) -> Status {
    Error e = s.error();
    e.file = file + " [" + what + " " + std::to_string(i) + "]";
    e.line = 0;
    return e;
  };
  // Fast pre-scan: all records strictly increasing in time, finite and within
  // the limits (rates for increments judged against the step). The detailed
  // per-record checks below run only from the first suspicious record on.
  const bool gi = imu.gyro_signal == GyroSignal::kAngleIncrement_rad;
  const bool ai = imu.accel_signal == AccelSignal::kVelocityIncrement_mps;
  const double wmax = opt.max_abs_rate_radps, fmax = opt.max_abs_specific_force_mps2;
  const ImuRecord* recs = imu.records.data();
  size_t first_bad = n;
  if (n > 0) {
    // The first increment is only checked for finiteness (its interval is unknown).
    const ImuRecord& r = recs[0];
    bool ok = true;
    for (int k = 0; k < 3; ++k) {  // written so that NaN fails the comparison
      ok &= gi ? std::isfinite(r.gyro[k]) : std::abs(r.gyro[k]) <= wmax;
      ok &= ai ? std::isfinite(r.accel[k]) : std::abs(r.accel[k]) <= fmax;
    }
    first_bad = ok ? (gi ? (ai ? FirstSuspicious<true, true>(recs, n, wmax, fmax)
                            : FirstSuspicious<true, false>(recs, n, wmax, fmax))
                         : (ai ? FirstSuspicious<false, true>(recs, n, wmax, fmax)
                               : FirstSuspicious<false, false>(recs, n, wmax, fmax)))
                   : 0;
  }
  ImuRecordChecker ic(opt, imu.gyro_signal, imu.accel_signal);
  if (first_bad > 0 && first_bad < n) ic.Accept(imu.records[first_bad - 1]);
  for (size_t i = first_bad; i < n; ++i) {
    if (Status s = ic.Check(imu.records[i], file, 0); !s) return at(s, "imu record", i);
    ic.Accept(imu.records[i]);
  }
  const ImuTemperature* temps = imu.temperature.data();
  const double t_min = opt.min_temperature_degC, t_max = opt.max_temperature_degC;
  for (size_t i = 0; i < imu.temperature.size(); ++i) {
    const ImuTemperature& t = temps[i];
    bool ok = true;
    for (int k = 0; k < 3; ++k) {  // NaN fails
      ok &= (t.gyro_degC[k] >= t_min) & (t.gyro_degC[k] <= t_max) & (t.accel_degC[k] >= t_min) &
            (t.accel_degC[k] <= t_max);
    }
    if (ok) continue;
    if (Status s = ic.CheckTemperature(t, file, 0); !s) return at(s, "imu record", i);
  }
  GnssEpochChecker gc(opt);
  for (size_t i = 0; i < drive.gnss.size(); ++i) {
    if (Status s = gc.Check(drive.gnss[i], file, 0); !s) return at(s, "gnss epoch", i);
    gc.Accept(drive.gnss[i]);
  }
  const auto& m = drive.meta;
  if (std::abs(m.q_b_s.norm() - 1.0) > 1e-6) {
    return BadInput(file, 0, "meta.q_b_s", "mounting quaternion is not unit norm");
  }
  if (!m.lever_arm_b_m.allFinite() || m.lever_arm_b_m.norm() > 100.0) {
    return BadInput(file, 0, "meta.lever_arm_b_m", "absurd lever arm");
  }
  if (m.timing.present && !(m.timing.coarse_align_start_ns <= m.timing.fine_align_start_ns &&
                            m.timing.fine_align_start_ns <= m.timing.navigation_start_ns)) {
    return BadInput(file, 0, "meta.timing", "timing diagram is not ordered coarse <= fine <= navigation");
  }
  return {};
}

}  // namespace sinsid::io
