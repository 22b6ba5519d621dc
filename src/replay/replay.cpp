// Replay engine, see include/sinsid/replay/replay.hpp and docs/replay.md.
#include "sinsid/replay/replay.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <optional>
#include <thread>

#include "sinsid/align/align.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/filter/eskf.hpp"
#include "sinsid/filter/rts.hpp"
#include "replay/heading_search.hpp"

namespace sinsid::replay {
namespace {

struct Timing {
  TimeNs coarse_ns, fine_ns, nav_ns;
};

Timing ResolveTiming(const io::Drive& d, const ReplayConfig& c) {
  const TimeNs t0 = d.imu.records.front().t_ns;
  Timing t{t0, t0 + SToNs(c.default_coarse_s), t0 + SToNs(c.default_coarse_s)};
  if (d.meta.timing.present) {
    t = {d.meta.timing.coarse_align_start_ns, d.meta.timing.fine_align_start_ns, d.meta.timing.navigation_start_ns};
  }
  if (c.coarse_start_s >= 0) t.coarse_ns = SToNs(c.coarse_start_s);
  if (c.fine_start_s >= 0) t.fine_ns = SToNs(c.fine_start_s);
  if (c.navigation_start_s >= 0) t.nav_ns = SToNs(c.navigation_start_s);
  if (!c.fine_alignment) t.nav_ns = t.fine_ns;
  return t;
}

/// Automatic timing diagram (alignment.method auto without a timing in the
/// drive or the config): the static prefix of the drive from 1-s blocks of
/// the raw IMU (per-axis standard deviation of f and omega) and the GNSS
/// speed. Long enough (>= 30 s): coarse over its first quarter (at most 30 s),
/// fine to 1 s before it ends, navigation from there; else no static start.
struct AutoTiming {
  bool has_static = false;
  Timing tm{};
  double static_s = 0.0;
};

AutoTiming ScanStaticStart(const io::Drive& d, const ReplayConfig& c) {
  AutoTiming a;
  const auto& recs = d.imu.records;
  const bool inc_g = d.imu.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool inc_a = d.imu.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  const TimeNs t0 = recs.front().t_ns, block_ns = kNsPerS;
  size_t gk = 0, i = 1;
  TimeNs end_ns = t0;
  while (i < recs.size()) {
    Vec3 sf = Vec3::Zero(), sf2 = Vec3::Zero(), sw = Vec3::Zero(), sw2 = Vec3::Zero();
    int n = 0;
    const TimeNs block_end = end_ns + block_ns;
    for (; i < recs.size() && recs[i].t_ns <= block_end; ++i) {
      const double dt = NsToS(recs[i].t_ns - recs[i - 1].t_ns);
      if (!(dt > 0)) continue;
      const Vec3 w = Vec3(recs[i].gyro[0], recs[i].gyro[1], recs[i].gyro[2]) / (inc_g ? dt : 1.0);
      const Vec3 f = Vec3(recs[i].accel[0], recs[i].accel[1], recs[i].accel[2]) / (inc_a ? dt : 1.0);
      sf += f, sf2 += f.cwiseAbs2(), sw += w, sw2 += w.cwiseAbs2(), ++n;
    }
    if (n < 2) break;
    const double f_std = std::sqrt(std::max(0.0, (sf2 / n - (sf / n).cwiseAbs2()).maxCoeff()));
    const double w_std = std::sqrt(std::max(0.0, (sw2 / n - (sw / n).cwiseAbs2()).maxCoeff()));
    bool moving = f_std > c.auto_static_f_std_mps2 || w_std > c.auto_static_omega_std_radps;
    for (; gk < d.gnss.size() && d.gnss[gk].t_ns + SToNs(c.gnss_time_offset_s) <= block_end; ++gk) {
      const auto& g = d.gnss[gk];
      if (g.has_velocity && std::hypot(g.v_enu_mps.x(), g.v_enu_mps.y()) > c.auto_static_speed_mps) moving = true;
    }
    if (moving) break;
    end_ns = block_end;
  }
  a.static_s = NsToS(end_ns - t0);
  if (a.static_s >= 30.0) {
    a.has_static = true;
    const TimeNs coarse_len = std::min<TimeNs>(SToNs(30.0), (end_ns - t0) / 4);
    a.tm = {t0, t0 + coarse_len, end_ns - kNsPerS};
  }
  return a;
}

bool InWindow(const std::vector<OutageWindow>& w, TimeNs t_ns, size_t* idx) {
  const double t = NsToS(t_ns);
  for (size_t i = 0; i < w.size(); ++i) {
    if (t >= w[i].start_s && t < w[i].start_s + w[i].length_s) {
      *idx = i;
      return true;
    }
  }
  return false;
}

NavRow MakeRow(const ins::NavState& s) {
  const EulerAngles e = EulerFrom_R_n_b(s.q_n_b.toRotationMatrix());
  return NavRow{NsToS(s.t_ns), s.lat_rad * kRadToDeg, s.lon_rad * kRadToDeg, s.h_m,
                s.v_n_mps.x(), s.v_n_mps.y(), s.v_n_mps.z(),
                e.heading_rad * kRadToDeg, e.pitch_rad * kRadToDeg, e.roll_rad * kRadToDeg};
}

/// The GNSS fix moved to time t_ns with its own velocity (the fix and the
/// navigation epoch differ by less than one navigation interval).
io::GnssEpoch ShiftFix(const earth::Ellipsoid& ell, const io::GnssEpoch& g, TimeNs t_ns) {
  io::GnssEpoch s = g;
  if (!g.has_velocity || t_ns == g.t_ns) return s;
  const double dt = NsToS(t_ns - g.t_ns);
  const earth::Radii r = earth::RadiiOfCurvature(ell, g.lat_rad);
  s.lat_rad += g.v_enu_mps.y() * dt / (r.R_meridian_m + g.h_m);
  s.lon_rad += g.v_enu_mps.x() * dt / ((r.R_prime_vertical_m + g.h_m) * std::cos(g.lat_rad));
  s.h_m += g.v_enu_mps.z() * dt;
  s.t_ns = t_ns;
  return s;
}

/// Linear interpolation in a reference trajectory with a forward-moving cursor.
class ReferenceCursor {
 public:
  explicit ReferenceCursor(const ReferenceTrajectory* r) : r_(r) {}
  bool At(TimeNs t_ns, io::GeodeticPosition* p) {
    if (r_ == nullptr || r_->t_ns.size() < 2 || t_ns < r_->t_ns.front() || t_ns > r_->t_ns.back()) return false;
    while (i_ + 2 < r_->t_ns.size() && r_->t_ns[i_ + 1] < t_ns) ++i_;
    const double w = static_cast<double>(t_ns - r_->t_ns[i_]) / static_cast<double>(r_->t_ns[i_ + 1] - r_->t_ns[i_]);
    const auto& a = r_->position[i_];
    const auto& b = r_->position[i_ + 1];
    *p = {a.lat_rad + w * (b.lat_rad - a.lat_rad), a.lon_rad + w * (b.lon_rad - a.lon_rad), a.h_m + w * (b.h_m - a.h_m)};
    return true;
  }

 private:
  const ReferenceTrajectory* r_;
  size_t i_ = 0;
};

/// Squared horizontal distance (m^2) of a navigation state from a reference
/// position, local east/north at the reference.
double HorizontalError2_m2(const earth::Ellipsoid& ell, const ins::NavState& st, const io::GeodeticPosition& tp) {
  const earth::Radii r = earth::RadiiOfCurvature(ell, tp.lat_rad);
  const double de = (st.lon_rad - tp.lon_rad) * (r.R_prime_vertical_m + tp.h_m) * std::cos(tp.lat_rad);
  const double dn = (st.lat_rad - tp.lat_rad) * (r.R_meridian_m + tp.h_m);
  return de * de + dn * dn;
}

// Primary processing of a drive, one navigation increment at a time: every
// record through Push, then the Flush of the last partial interval.
class DriveFeed {
 public:
  DriveFeed(sensor::PrimaryProcessor* pp, const io::Drive& d)
      : pp_(pp), d_(d), has_t_(!d.imu.temperature.empty()), has_st_(!d.imu.status.empty()) {}
  bool Next(ins::ImuIncrement* inc) {
    const auto& recs = d_.imu.records;
    while (i_ < recs.size()) {
      const size_t i = i_++;
      if (pp_->Push(recs[i], has_t_ ? &d_.imu.temperature[i] : nullptr, has_st_ ? d_.imu.status[i] : uint16_t{0}, &ni_)) {
        *inc = ni_.increment;
        return true;
      }
    }
    if (flushed_) return false;
    flushed_ = true;
    if (!pp_->Flush(&ni_)) return false;
    *inc = ni_.increment;
    return true;
  }

 private:
  sensor::PrimaryProcessor* pp_;
  const io::Drive& d_;
  const bool has_t_, has_st_;
  sensor::NavIncrement ni_;
  size_t i_ = 0;
  bool flushed_ = false;
};

// Primary processing on two threads (ReplayExecution::primary_thread). The
// worker runs the first stage of Push() (robust filter, smoother:
// PrimaryProcessor::Clean) on every record; this thread runs the second
// (compensation, integration, decimation: Integrate) as it reads them, so the
// two cores share the work (the second stage is about a quarter of it).
// Nearly every record goes through the first stage unchanged, and this
// thread rebuilds those from the drive itself (PassThrough; the mapped drive
// is read-only, shared without cache-line transfers). Only the others cross
// between the cores: a ring of kRing exceptions (dropped, first, gap, faulty
// or smoothed samples), in order, and the worker's progress. Each side
// publishes every kBatch records and sleeps (futex) only when it cannot go
// on, until kWake more. Integrate() sees the samples of Push() in the same
// order: the same increments, bit for bit.
class PrimaryPipeline {
 public:
  static constexpr size_t kRing = 4096, kBatch = 256, kWake = 2048;
  static constexpr size_t kDone = size_t{1} << 63;

  /// Worth a thread only when most records pass through unchanged: with the
  /// smoothed signal fed to navigation every record would cross.
  static bool Suits(const sensor::PrimaryProcessor& pp) {
    const auto& sm = pp.config().smoothing;
    return !(sm.enabled && sm.apply_to_navigation);
  }

  PrimaryPipeline(sensor::PrimaryProcessor* pp, const io::Drive& d)
      : pp_(pp), d_(d), has_t_(!d.imu.temperature.empty()), ring_(kRing) {
    worker_ = std::thread([this] { Produce(); });
  }
  ~PrimaryPipeline() { Join(); }
  PrimaryPipeline(const PrimaryPipeline&) = delete;
  PrimaryPipeline& operator=(const PrimaryPipeline&) = delete;

  /// The next increment; false at the end.
  bool Next(ins::ImuIncrement* inc) {
    const auto& recs = d_.imu.records;
    for (;;) {
      if (i_ >= seen_ && !Wait()) {
        if (flushed_) return false;
        flushed_ = true;
        if (!pp_->Flush(&ni_)) return false;
        *inc = ni_.increment;
        return true;
      }
      const size_t i = i_++;
      bool emitted = false;
      if (e_ < exceptions_seen_ && ring_[e_ % kRing].index == i) {
        const Exception& x = ring_[e_ % kRing];  // ours until released (after Integrate read it)
        ++e_;
        if (x.dropped) continue;
        t_prev_ns_ = x.sample.t_ns;
        emitted = pp_->Integrate(x.sample, &ni_);
        if (e_ - released_ >= kBatch) Release();
      } else {
        emitted = pp_->IntegratePassThrough(recs[i], has_t_ ? &d_.imu.temperature[i] : nullptr, t_prev_ns_, &ni_);
        t_prev_ns_ = recs[i].t_ns;
      }
      if (emitted) {
        *inc = ni_.increment;
        return true;
      }
    }
  }
  /// Stops the producer (early return: it stops within kBatch records) and
  /// waits for it; after this the processor's fault log may be read.
  void Join() {
    consumed_.store(kDone);  // a producer waiting for room wakes and stops
    consumed_.notify_one();
    if (worker_.joinable()) worker_.join();
  }

 private:
  struct Exception {
    size_t index = 0;      // record index
    bool dropped = false;  // Clean() dropped it (time order)
    sensor::CleanSample sample;
  };

  /// Waits until the worker is past record i_; false at the end.
  bool Wait() {
    for (;;) {
      const size_t v = progress_.load();
      seen_ = v & ~kDone;
      exceptions_seen_ = exceptions_.load();  // after progress_: every exception below seen_
      if (i_ < seen_) return true;
      if ((v & kDone) != 0) return false;
      Release();  // all read so far: let the producer refill
      // Sleep until kWake more records (or the end); the worker wakes this
      // side only then. The seq_cst store/load pairs with the worker's, so
      // one of the two sees the other's write (no lost wake-up).
      wanted_.store(i_ + kWake);
      const size_t w = progress_.load();
      if ((w & kDone) != 0 || (w & ~kDone) >= i_ + kWake) continue;
      progress_.wait(w);
    }
  }
  void Release() {
    if (e_ == released_) return;
    released_ = e_;
    consumed_.store(e_);
    if (e_ >= room_wanted_.load()) consumed_.notify_one();
  }
  void Produce() {
    sensor::PrimaryProcessor* const pp = pp_;
    Exception* const ring = ring_.data();  // locals: no cache line shared with the consumer's fields
    const auto& recs = d_.imu.records;
    const auto* temps = has_t_ ? d_.imu.temperature.data() : nullptr;
    const auto* status = d_.imu.status.empty() ? nullptr : d_.imu.status.data();
    size_t e = 0, room_until = kRing;  // exception slots below room_until are free to write
    for (size_t i = 0; i < recs.size(); ++i) {
      while (e >= room_until) {
        const size_t c = consumed_.load();
        if (c == kDone) return;
        room_until = c + kRing;
        if (e < room_until) break;
        Publish(i, e, true);  // everything written so far is visible
        room_wanted_.store(e - kRing + kWake);  // sleep until kWake slots are free
        const size_t c2 = consumed_.load();
        if (c2 == kDone || c2 + kRing >= e + kWake) continue;
        consumed_.wait(c2);
      }
      Exception& x = ring[e % kRing];
      const bool kept = pp->Clean(recs[i], temps != nullptr ? temps + i : nullptr, status != nullptr ? status[i] : 0,
                                  &x.sample);
      if (!kept || !x.sample.passed_through) {
        x.index = i;
        x.dropped = !kept;
        ++e;
      }
      if ((i + 1) % kBatch == 0) {
        Publish(i + 1, e, false);
        if (consumed_.load(std::memory_order_relaxed) == kDone) return;  // Join(): stopped early
      }
    }
    exceptions_.store(e);
    progress_.store(recs.size() | kDone);
    progress_.notify_one();
  }
  void Publish(size_t progress, size_t exceptions, bool wake) {
    exceptions_.store(exceptions);  // before progress_ (read in the other order)
    progress_.store(progress);
    if (wake || progress >= wanted_.load()) progress_.notify_one();
  }

  sensor::PrimaryProcessor* const pp_;
  const io::Drive& d_;
  const bool has_t_;
  std::vector<Exception> ring_;
  // Consumer fields, then the producer's and the consumer's atomics, each on
  // its own cache line (no false sharing).
  size_t i_ = 0, seen_ = 0, e_ = 0, exceptions_seen_ = 0, released_ = 0;
  TimeNs t_prev_ns_ = 0;
  bool flushed_ = false;
  sensor::NavIncrement ni_;
  alignas(64) std::atomic<size_t> progress_{0};  // records the worker is past; kDone: all
  std::atomic<size_t> exceptions_{0};            // exceptions written
  std::atomic<size_t> room_wanted_{0};           // the worker sleeps until consumed_ reaches it
  alignas(64) std::atomic<size_t> consumed_{0};  // exceptions read; kDone: stop
  std::atomic<size_t> wanted_{0};                // the consumer sleeps until progress_ reaches it
  alignas(64) std::thread worker_;
};

template <int N>
Status Run(const io::Drive& d, const ReplayConfig& c, const ReferenceTrajectory* ref, const ReplayExecution& ex,
           ReplayResult* out) {
  using Kf = filter::EskfT<N>;
  using L = typename Kf::Layout;
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  Timing tm = ResolveTiming(d, c);
  const bool timing_given =
      d.meta.timing.present || c.coarse_start_s >= 0 || c.fine_start_s >= 0 || c.navigation_start_s >= 0;
  std::optional<AutoTiming> auto_timing;
  if (c.alignment_method == AlignmentMethod::kAuto && !timing_given) {
    auto_timing = ScanStaticStart(d, c);
    if (auto_timing->has_static) tm = auto_timing->tm;
  }

  auto pp = sensor::PrimaryProcessor::Create(c.primary, sensor::ImuStreamInfo::FromDrive(d), c.calibration);
  if (!pp) return pp.error();
  out->imu_rate = pp->rates();

  // Initial position: the initial-alignment position (PIA), else the first fix.
  io::GeodeticPosition pia;
  if (d.meta.initial_alignment_position) {
    pia = *d.meta.initial_alignment_position;
  } else if (!d.gnss.empty()) {
    pia = {d.gnss.front().lat_rad, d.gnss.front().lon_rad, d.gnss.front().h_m};
  } else {
    return BadInput(d.meta.name, 0, "initial_alignment_position", "drive has neither an alignment position nor GNSS");
  }

  // Outage windows: explicit plus programmed, the programmed ones counted from
  // the start of navigation (known before the loop for a static alignment,
  // found in it for an in-motion one).
  std::vector<OutageWindow> windows;
  auto program_outages = [&](TimeNs nav_start_ns) {
    windows = c.outages;
    if (c.outage_every_period_s > 0 && c.outage_every_length_s > 0) {
      const double t_end = NsToS(d.imu.records.back().t_ns);
      for (double s = NsToS(nav_start_ns) + c.outage_every_period_s; s + c.outage_every_length_s <= t_end;
           s += c.outage_every_period_s) {
        windows.push_back({s, c.outage_every_length_s});
      }
    }
    std::sort(windows.begin(), windows.end(), [](auto& a, auto& b) { return a.start_s < b.start_s; });
    out->outages.assign(windows.size(), OutageResult{});
    for (size_t i = 0; i < windows.size(); ++i) {
      out->outages[i].start_s = windows[i].start_s;
      out->outages[i].length_s = windows[i].length_s;
    }
  };
  ReferenceCursor cursor(ref);
  double truth_h2 = 0.0;
  int64_t truth_n = 0;

  // RTS smoother (ReplayConfig::output_smoothed): the filter records every
  // covariance step from the start of navigation; backward pass at the end.
  filter::RtsRecorderT<N> rts;
  ins::Mechanization mech(ell, ins::IntegrationMethod::kFirstOrder,
                          c.wander_azimuth ? ins::NavFrame::WanderAzimuth() : ins::NavFrame::Enu());
  Kf kf(ell);
  filter::EskfConfig fcfg = c.filter;
  fcfg.R_b_s = d.meta.q_b_s.toRotationMatrix();
  const Vec3 lever_arm_b_m = c.lever_arm_override ? c.lever_arm_b_m : d.meta.lever_arm_b_m;
  fcfg.lever_arm_b_m = lever_arm_b_m;
  const TimeNs gnss_offset_ns = SToNs(c.gnss_time_offset_s);
  // GNSS epoch k on the IMU time base (ReplayConfig::gnss_time_offset_s).
  auto gnss_t_ns = [&](size_t k) { return d.gnss[k].t_ns + gnss_offset_ns; };

  enum class Phase { kCoarse, kFine, kMotion, kSearch, kNav } phase =
      c.alignment_method == AlignmentMethod::kInMotion || (auto_timing && !auto_timing->has_static) ? Phase::kMotion
                                                                                                    : Phase::kCoarse;
  out->alignment.method = phase == Phase::kMotion ? "in_motion" : "static";
  out->alignment.method_reason = c.alignment_method == AlignmentMethod::kAuto ? "" : "configured";
  if (auto_timing && !auto_timing->has_static) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "in_motion: no static start (%.1f s at rest before the first motion, 30 s needed)",
                  auto_timing->static_s);
    out->alignment.method_reason = buf;
  }
  align::InMotionWindow motion_win;
  std::optional<align::InMotionFix> motion_prev;
  TimeNs nav_start_ns = tm.nav_ns;
  align::StaticAccumulator zupt_win;  // ZUPT detection window (navigation)
  TimeNs next_nhc_ns = 0;
  align::StaticAccumulator coarse;
  align::FineAlignConfig fa_cfg;
  fa_cfg.gyro_arw_rad_per_sqrt_s = fcfg.gyro_arw_rad_per_sqrt_s;
  fa_cfg.accel_vrw_mps_per_sqrt_s = fcfg.accel_vrw_mps_per_sqrt_s;
  fa_cfg.gyro_bias_sigma_radps = fcfg.gyro_bias.sigma;
  fa_cfg.accel_bias_sigma_mps2 = fcfg.accel_bias.sigma;
  fa_cfg.gyro_bias_alpha_per_s = fcfg.gyro_bias.alpha_per_s;
  fa_cfg.accel_bias_alpha_per_s = fcfg.accel_bias.alpha_per_s;
  align::FineAlign fine(ell, fa_cfg);
  size_t gi = 0;  // next GNSS epoch
  const TimeNs out_step_ns = c.nav_output_rate_hz > 0 ? SToNs(1.0 / c.nav_output_rate_hz) : 0;
  TimeNs next_out_ns = tm.nav_ns;
  double sum_pos2 = 0, sum_vel2 = 0;
  int64_t n_pos = 0, n_vel = 0;
  ins::NavState nav;
  const auto& recs = d.imu.records;
  if (c.record_series) {
    out->nav.reserve(static_cast<size_t>(std::max(0.0, NsToS(recs.back().t_ns - tm.nav_ns)) *
                                         std::max(c.nav_output_rate_hz, 1.0)) + 16);
  }
  out->innovations.reserve(2 * d.gnss.size());

  auto euler_deg = [](const Quat& q, double* h, double* p, double* r) {
    const EulerAngles e = EulerFrom_R_n_b(q.toRotationMatrix());
    *h = e.heading_rad * kRadToDeg, *p = e.pitch_rad * kRadToDeg, *r = e.roll_rad * kRadToDeg;
  };
  // End of the coarse window: TRIAD leveling + gyrocompassing (align::CoarseAlign).
  // Auto: gyrocompass only at rest and when the gyros resolve Earth rate
  // within the fine window; else wait for motion. Returns true for static.
  auto choose_static = [&](const AutoTiming* at) -> bool {
    char buf[600];
    std::string timing_note;
    if (at) {  // the timing was chosen here: say so, with the static start found
      std::snprintf(buf, sizeof buf, "; automatic timing: %.1f s at rest at the start, coarse %.1f-%.1f s, fine to %.1f s",
                    at->static_s, NsToS(tm.coarse_ns), NsToS(tm.fine_ns), NsToS(tm.nav_ns));
      timing_note = buf;
    }
    double v_max = 0.0;
    int n_fix = 0;
    for (size_t k = 0; k < d.gnss.size(); ++k) {
      const TimeNs tg = gnss_t_ns(k);
      if (tg <= tm.coarse_ns || tg > tm.fine_ns || !d.gnss[k].has_velocity) continue;
      v_max = std::max(v_max, std::hypot(d.gnss[k].v_enu_mps.x(), d.gnss[k].v_enu_mps.y()));
      ++n_fix;
    }
    const double f_std = coarse.f_std_mps2(), w_std = coarse.omega_std_radps();
    const double g_dev = std::abs(coarse.mean_f_b_mps2().norm() - earth::Gravity_n(ell, pia.lat_rad, pia.h_m).norm());
    if ((n_fix > 0 && v_max > c.auto_static_speed_mps) || f_std > c.auto_static_f_std_mps2 ||
        w_std > c.auto_static_omega_std_radps || g_dev > 0.3) {
      std::snprintf(buf, sizeof buf,
                    "in_motion: the coarse window is not at rest (GNSS speed up to %.3g m/s over %d fixes, "
                    "f_b std %.3g m/s^2, omega std %.3g deg/s, |f| - g %.3g m/s^2)",
                    v_max, n_fix, f_std, w_std * kRadToDeg, g_dev);
      out->alignment.method_reason = buf + timing_note;
      return false;
    }
    // Gyrocompassing: heading error = eps_E / (Omega_ie cos lat) (Titterton & Weston 10.2.1).
    const double T_fine_s = std::max(1.0, NsToS(tm.nav_ns - tm.fine_ns));
    const double drift = fcfg.gyro_bias.sigma.maxCoeff(), arw = fcfg.gyro_arw_rad_per_sqrt_s.maxCoeff();
    const double omega_h = ell.omega_ie_radps * std::cos(pia.lat_rad);
    const double sigma_head = std::sqrt(drift * drift + arw * arw / T_fine_s) / std::max(omega_h, 1e-12);
    if (!(sigma_head <= c.auto_max_gyrocompass_heading_sigma_rad)) {
      std::snprintf(buf, sizeof buf,
                    "in_motion: gyrocompassing would give a heading sigma of %.3g deg (drift sigma %.3g deg/h, "
                    "ARW %.3g deg/sqrt(h) over %.0f s, horizontal Earth rate %.3g deg/h) > %.3g deg",
                    sigma_head * kRadToDeg, drift / kDegPerHToRadPerS, arw * kRadToDeg * 60.0, T_fine_s,
                    omega_h / kDegPerHToRadPerS, c.auto_max_gyrocompass_heading_sigma_rad * kRadToDeg);
      out->alignment.method_reason = buf + timing_note;
      return false;
    }
    std::snprintf(buf, sizeof buf,
                  "static: at rest (f_b std %.3g m/s^2, omega std %.3g deg/s%s) and gyrocompassing resolves the "
                  "heading to %.3g deg",
                  f_std, w_std * kRadToDeg, n_fix ? ", GNSS speed below the threshold" : ", no GNSS velocity",
                  sigma_head * kRadToDeg);
    out->alignment.method_reason = buf + timing_note;
    return true;
  };
  auto end_coarse = [&]() -> Status {
    if (coarse.sum_dt_s <= 0) return BadInput(d.meta.name, 0, "timing", "coarse-alignment window holds no IMU data");
    auto q = align::CoarseAlign(coarse.mean_f_b_mps2(), coarse.mean_omega_ib_b_radps(), pia.lat_rad);
    if (!q) return q.error();
    euler_deg(*q, &out->alignment.coarse_heading_deg, &out->alignment.coarse_pitch_deg, &out->alignment.coarse_roll_deg);
    return fine.Reset(*q, pia.lat_rad, pia.h_m);
  };
  // Start of navigation: the fine-alignment attitude, drifts, biases and their
  // covariance initialise the mechanization and the navigation filter.
  // The alignment's own 1-sigma of heading, pitch, roll from the attitude
  // error covariance (E, N, U; small angles): heading = Up, roll / pitch =
  // the tilt about body x / y.
  auto attitude_sigmas = [&](const Mat3& P_att_n, const Quat& q_n_b) {
    const Mat3 R = q_n_b.toRotationMatrix();
    Mat3 P_tilt = P_att_n;
    P_tilt.row(2).setZero();
    P_tilt.col(2).setZero();
    const Mat3 P_b = R.transpose() * P_tilt * R;
    out->alignment.heading_sigma_deg = std::sqrt(std::max(0.0, P_att_n(2, 2))) * kRadToDeg;
    out->alignment.roll_sigma_deg = std::sqrt(std::max(0.0, P_b(0, 0))) * kRadToDeg;
    out->alignment.pitch_sigma_deg = std::sqrt(std::max(0.0, P_b(1, 1))) * kRadToDeg;
  };
  // Navigation starts from the fine alignment (static) or from an in-motion
  // alignment (attitude, velocity, position and their sigmas given).
  struct NavInit {
    bool in_motion = false;
    align::InMotionAlignment a;
    io::GeodeticPosition p;
    Vec3 sigma_pos_enu_m = Vec3::Zero(), sigma_vel_enu_mps = Vec3::Zero();
  };
  auto start_navigation = [&](TimeNs t_ns, const NavInit& init) -> Status {
    nav.t_ns = t_ns;
    if (init.in_motion) {
      nav.q_n_b = init.a.q_n_b;
      nav.v_n_mps = init.a.v_enu_mps;
      nav.lat_rad = init.p.lat_rad;
      nav.lon_rad = init.p.lon_rad;
      nav.h_m = init.p.h_m;
    } else {
      nav.q_n_b = fine.q_n_b();
      nav.v_n_mps.setZero();
      nav.lat_rad = pia.lat_rad;
      nav.lon_rad = pia.lon_rad;
      nav.h_m = pia.h_m;
    }
    nav_start_ns = init.in_motion ? t_ns : tm.nav_ns;
    next_out_ns = nav_start_ns;
    program_outages(nav_start_ns);
    euler_deg(nav.q_n_b, &out->alignment.heading_deg, &out->alignment.pitch_deg, &out->alignment.roll_deg);
    if (ref != nullptr && ref->q_n_b.size() == ref->t_ns.size() && !ref->t_ns.empty()) {
      // Nearest reference sample to the start of navigation.
      const auto it = std::lower_bound(ref->t_ns.begin(), ref->t_ns.end(), t_ns);
      const size_t k = std::min<size_t>(static_cast<size_t>(it - ref->t_ns.begin()), ref->t_ns.size() - 1);
      const EulerAngles e = EulerFrom_R_n_b(ref->q_n_b[k].toRotationMatrix());
      out->alignment.has_truth = true;
      out->alignment.heading_error_arcmin = std::remainder(out->alignment.heading_deg - e.heading_rad * kRadToDeg, 360.0) * 60.0;
      out->alignment.pitch_error_arcsec = (out->alignment.pitch_deg - e.pitch_rad * kRadToDeg) * 3600.0;
      out->alignment.roll_error_arcsec = (out->alignment.roll_deg - e.roll_rad * kRadToDeg) * 3600.0;
    }
    const Mat3 R_s_b = fcfg.R_b_s.transpose();
    filter::SensorErrors s0;
    if (!init.in_motion) {
      s0.gyro_bias_radps = R_s_b * fine.gyro_bias_radps();   // FineAlign works in b, the filter in s
      s0.accel_bias_mps2 = R_s_b * fine.accel_bias_mps2();
    }
    out->alignment.gyro_drift_deg_per_h = s0.gyro_bias_radps / kDegPerHToRadPerS;
    out->alignment.accel_bias_ug = s0.accel_bias_mps2 / kUgToMps2;
    mech.Reset(nav);
    filter::EskfConfig cfg0 = fcfg;
    if (init.in_motion) {  // P0 of attitude, velocity and position from the alignment and the fix
      cfg0.initial_att_sigma_rad = init.a.att_sigma_rad;
      cfg0.initial_vel_sigma_enu_mps = init.sigma_vel_enu_mps;
      cfg0.initial_pos_sigma_enu_m = init.sigma_pos_enu_m;
    }
    if (Status s = kf.Reset(cfg0, nav, s0); !s) return s;
    if (!init.in_motion && c.fine_alignment && fine.steps() > 0) {
      typename Kf::MatN P = kf.P();
      const auto& Pf = fine.P();
      const int idx[3] = {L::kAtt, L::kGyroBias, L::kAccelBias};
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          Mat3 blk = Pf.template block<3, 3>(3 * i, 3 * j);
          if (i > 0) blk = R_s_b * blk;  // sensor-error blocks to s
          if (j > 0) blk = blk * R_s_b.transpose();
          P.template block<3, 3>(idx[i], idx[j]) = blk;
        }
      }
      kf.SetCovariance(P);
    }
    attitude_sigmas(kf.P().template block<3, 3>(L::kAtt, L::kAtt), nav.q_n_b);
    if (c.output_smoothed) {
      // One step per covariance interval (at least one per navigation epoch).
      const double span_s = std::max(0.0, NsToS(recs.back().t_ns - t_ns));
      const size_t steps = static_cast<size_t>(span_s / fcfg.covariance_dt_s * 1.02) + 64;
      const double gib = static_cast<double>(steps) * sizeof(typename filter::RtsRecorderT<N>::Step) / 1073741824.0;
      if (gib > 8.0) {
        return BadInput(d.meta.name, 0, "output.smoothed",
                        "the smoother would need " + std::to_string(gib) + " GiB for " + std::to_string(steps) +
                            " covariance steps; use a larger filter.covariance_dt_s or fewer states");
      }
      rts.Reserve(steps);
      kf.AttachRecorder(&rts);
    }
    return {};
  };
  auto record_estimates = [&](TimeNs t_ns) {
    if (!c.record_series) return;
    const auto& s = kf.sensor_errors();
    const auto& P = kf.P();
    SensorEstimateRow row;
    row.t_s = NsToS(t_ns);
    for (int k = 0; k < 3; ++k) {
      row.gyro_drift_deg_per_h[k] = s.gyro_bias_radps[k] / kDegPerHToRadPerS;
      row.gyro_drift_sigma_deg_per_h[k] = std::sqrt(std::max(0.0, P(L::kGyroBias + k, L::kGyroBias + k))) / kDegPerHToRadPerS;
      row.accel_bias_ug[k] = s.accel_bias_mps2[k] / kUgToMps2;
      row.accel_bias_sigma_ug[k] = std::sqrt(std::max(0.0, P(L::kAccelBias + k, L::kAccelBias + k))) / kUgToMps2;
    }
    out->sensor_estimates.push_back(row);
  };
  auto log_update = [&](const filter::UpdateReport& u, int kind, int epoch) {
    if (u.outcome == filter::UpdateOutcome::kSkipped) return;
    InnovationRow row{NsToS(u.t_ns), kind, static_cast<int>(u.outcome), u.innovation, Vec3::Zero(), u.d2};
    for (int k = 0; k < 3; ++k) row.normalized[k] = u.S(k, k) > 0 ? u.innovation[k] / std::sqrt(u.S(k, k)) : 0.0;
    row.epoch = epoch;
    row.S = u.S;
    row.log_det_S = u.log_det_S;
    // Whitened innovation L^-1 nu (S = L L'): the residual block of the
    // innovation likelihood, |L^-1 nu|^2 = nu' S^-1 nu.
    const Eigen::LLT<Mat3> llt(u.S);
    if (llt.info() == Eigen::Success) row.whitened = llt.matrixL().solve(u.innovation);
    out->innovations.push_back(row);
    if (u.outcome == filter::UpdateOutcome::kRejected) return;
    if (kind == 0) sum_pos2 += u.innovation.squaredNorm(), ++n_pos;
    else sum_vel2 += u.innovation.squaredNorm(), ++n_vel;
  };

  // One navigation step (mechanization, covariance, aiding, GNSS updates,
  // outputs) on a corrected-to-be IMU increment.
  auto nav_step = [&](ins::ImuIncrement inc) {
    const TimeNs t = inc.t_ns;
    kf.corrector().Apply(&inc);
    mech.Update(inc);
    kf.Predict(inc, mech);

    // Land-vehicle aiding (ReplayConfig::zupt, nhc; off by default).
    auto apply_generic = [&](const Vec3& nu, const typename Kf::Mat3N& H, const Mat3& R) -> bool {
      nav = mech.state();
      const filter::UpdateReport u = kf.UpdateGeneric(nu, H, R, fcfg.gnss.action, fcfg.gnss.chi2_threshold, &nav);
      const bool applied = u.outcome != filter::UpdateOutcome::kRejected && u.outcome != filter::UpdateOutcome::kSkipped;
      if (applied) mech.Reset(nav);
      return applied;
    };
    if (c.zupt) {
      zupt_win.Add(inc);
      if (zupt_win.sum_dt_s >= c.zupt_window_s - 0.5 * inc.dt_s) {
        if (zupt_win.f_std_mps2() < c.zupt_f_std_mps2 && zupt_win.omega_std_radps() < c.zupt_omega_std_radps) {
          // Zero velocity: nu = 0 - v_n, H = [0 I 0 ...].
          typename Kf::Mat3N H = Kf::Mat3N::Zero();
          H.template block<3, 3>(0, L::kVel).setIdentity();
          if (apply_generic(-mech.state().v_n_mps, H, Mat3::Identity() * (c.zupt_sigma_mps * c.zupt_sigma_mps))) {
            ++out->zupt_updates;
          }
        }
        zupt_win = align::StaticAccumulator{};
      }
    }
    if (c.nhc && t >= next_nhc_ns) {
      next_nhc_ns = t + SToNs(1.0 / c.nhc_rate_hz);
      const ins::NavState& st = mech.state();
      if (st.v_n_mps.head<2>().norm() >= c.nhc_min_speed_mps) {
        // v_b = R_b_n v_n; truth v_b ~ v_b + R_b_n dv + R_b_n [v_n x] phi (phi: truth minus
        // estimate, R_n_b_true = Exp(phi) R_n_b). Rows y, z measured 0; row x carries nothing.
        const Mat3 R_b_n = st.q_n_b.toRotationMatrix().transpose();
        const Vec3 v_b = R_b_n * st.v_n_mps;
        typename Kf::Mat3N H = Kf::Mat3N::Zero();
        const Mat3 Hv = R_b_n, Hphi = R_b_n * Skew(st.v_n_mps);
        for (int row = 1; row < 3; ++row) {
          H.template block<1, 3>(row, L::kVel) = Hv.row(row);
          H.template block<1, 3>(row, L::kAtt) = Hphi.row(row);
        }
        const Mat3 R = Vec3(1.0, c.nhc_sigma_mps * c.nhc_sigma_mps, c.nhc_sigma_mps * c.nhc_sigma_mps).asDiagonal();
        if (apply_generic(Vec3(0.0, -v_b.y(), -v_b.z()), H, R)) ++out->nhc_updates;
      }
    }

    // Navigation: GNSS epochs up to this navigation epoch.
    while (gi < d.gnss.size() && gnss_t_ns(gi) <= t) {
      io::GnssEpoch stamped = d.gnss[gi];
      stamped.t_ns = gnss_t_ns(gi);
      const io::GnssEpoch fix = ShiftFix(ell, stamped, t);
      const int epoch = static_cast<int>(gi);
      ++gi;
      nav = mech.state();
      size_t w = 0;
      if (InWindow(windows, fix.t_ns, &w)) {
        // Withheld: score INS (at the antenna) against GNSS, paper's dS.
        const Vec3 l_n = nav.q_n_b * lever_arm_b_m;
        const earth::Radii r = earth::RadiiOfCurvature(ell, nav.lat_rad);
        const double lat_ant = nav.lat_rad + l_n.y() / (r.R_meridian_m + nav.h_m);
        const double lon_ant = nav.lon_rad + l_n.x() / ((r.R_prime_vertical_m + nav.h_m) * std::cos(nav.lat_rad));
        const double ds = earth::CircularErrorPaper_m(lat_ant, lon_ant, fix.lat_rad, fix.lon_rad);
        auto& o = out->outages[w];
        o.end_circular_error_m = ds;
        o.max_circular_error_m = std::max(o.max_circular_error_m, ds);
        if (fix.has_velocity) o.end_velocity_error_enu_mps = nav.v_n_mps - fix.v_enu_mps;
        const Vec3 dpos_enu_m((lon_ant - fix.lon_rad) * (r.R_prime_vertical_m + nav.h_m) * std::cos(nav.lat_rad),
                              (lat_ant - fix.lat_rad) * (r.R_meridian_m + nav.h_m), nav.h_m + l_n.z() - fix.h_m);
        o.end_position_error_enu_m = dpos_enu_m;
        out->outage_samples.push_back({static_cast<int>(w), epoch, NsToS(fix.t_ns), dpos_enu_m, fix.has_velocity,
                                       fix.has_velocity ? Vec3(nav.v_n_mps - fix.v_enu_mps) : Vec3::Zero()});
        ++o.gnss_epochs;
        io::GeodeticPosition tp;
        if (cursor.At(fix.t_ns, &tp)) {
          const double dst = earth::CircularErrorPaper_m(nav.lat_rad, nav.lon_rad, tp.lat_rad, tp.lon_rad);
          o.truth_end_circular_error_m = dst;
          o.truth_max_circular_error_m = std::max(o.truth_max_circular_error_m, dst);
        }
        continue;
      }
      if (c.forced_gate && 2 * static_cast<size_t>(epoch) + 1 < c.forced_gate->size()) {
        kf.ForceNextGate((*c.forced_gate)[2 * epoch], (*c.forced_gate)[2 * epoch + 1]);
      }
      const filter::GnssUpdateReport rep = kf.UpdateGnss(fix, &nav);
      log_update(rep.position, 0, epoch);
      log_update(rep.velocity, 1, epoch);
      if (rep.any_applied) mech.Reset(nav);
      record_estimates(t);
    }
    ++out->nav_epochs;
    if (out_step_ns == 0 || t >= next_out_ns) {
      const ins::NavState& st = mech.state();
      if (c.record_series) out->nav.push_back(MakeRow(st));
      next_out_ns += out_step_ns;
      io::GeodeticPosition tp;
      if (cursor.At(t, &tp)) {
        truth_h2 += HorizontalError2_m2(ell, st, tp);
        ++truth_n;
      }
    }
  };

  // In-motion heading search (ReplayConfig::heading_search,
  // replay/heading_search.hpp): the bank runs from the alignment epoch for
  // heading_search_s on the same increments and fixes (withheld ones
  // excluded), which are kept; then navigation starts at the alignment epoch
  // from the most probable hypothesis and replays them.
  std::optional<internal::HeadingBank<N>> search;
  struct SearchStart {
    TimeNs t_ns = 0;
    size_t gi = 0;
    NavInit init;
    std::vector<Quat> q_n_b;
    std::vector<io::GeodeticPosition> p;
  } search_start;
  std::vector<ins::ImuIncrement> search_buf;
  // Navigation start from hypothesis i: the course's own sigma for i = 0,
  // else the heading sigma of one hypothesis, pi / n.
  auto hypothesis_init = [&](int i) {
    NavInit init = search_start.init;
    if (i != 0) {
      init.a.q_n_b = search_start.q_n_b[i];
      init.p = search_start.p[i];
      init.a.att_sigma_rad.z() = kPi / c.heading_hypotheses;
    }
    return init;
  };
  auto start_search = [&](TimeNs t_ns, const NavInit& init, const auto& imu_position) -> Status {
    const int n = c.heading_hypotheses;
    const Vec3 axis = init.a.f_n_mps2.normalized();
    const bool held = c.forced_heading_hypothesis >= 0;
    if (held && c.forced_heading_hypothesis >= n) {
      return BadInput(d.meta.name, 0, "alignment.heading_hypotheses", "held heading hypothesis out of range");
    }
    if (!held) search.emplace(ell, c.wander_azimuth ? ins::NavFrame::WanderAzimuth() : ins::NavFrame::Enu());
    search_start = SearchStart{t_ns, gi, init, {}, {}};
    program_outages(t_ns);
    filter::EskfConfig cfg0 = fcfg;
    cfg0.initial_att_sigma_rad = init.a.att_sigma_rad;
    cfg0.initial_att_sigma_rad.z() = kPi / n;
    cfg0.initial_vel_sigma_enu_mps = init.sigma_vel_enu_mps;
    cfg0.initial_pos_sigma_enu_m = init.sigma_pos_enu_m;
    auto& hs = out->alignment.heading_search;
    hs = {};
    hs.ran = true;
    const double h0 = EulerFrom_R_n_b(init.a.q_n_b.toRotationMatrix()).heading_rad;
    for (int i = 0; i < n; ++i) {
      const double alpha = std::remainder(2.0 * kPi * i / n, 2.0 * kPi);
      const Quat q = (Quat(Eigen::AngleAxisd(alpha, axis)) * init.a.q_n_b).normalized();
      const io::GeodeticPosition p = imu_position(q);
      search_start.q_n_b.push_back(q);
      search_start.p.push_back(p);
      hs.offset_deg.push_back(std::remainder(EulerFrom_R_n_b(q.toRotationMatrix()).heading_rad - h0, 2.0 * kPi) *
                              kRadToDeg);
      if (held) continue;
      ins::NavState s0;
      s0.t_ns = t_ns;
      s0.q_n_b = q;
      s0.v_n_mps = init.a.v_enu_mps;
      s0.lat_rad = p.lat_rad, s0.lon_rad = p.lon_rad, s0.h_m = p.h_m;
      const double prior = i == 0 ? c.heading_course_prior : (1.0 - c.heading_course_prior) / (n - 1);
      if (Status s = search->Add(s0, cfg0, filter::SensorErrors{}, prior); !s) return s;
    }
    if (held) {  // the choice of an earlier search (identification): no bank, same start
      hs.held = true;
      hs.chosen = c.forced_heading_hypothesis;
      hs.chosen_offset_deg = hs.offset_deg[hs.chosen];
      const NavInit start = hypothesis_init(hs.chosen);
      char buf[160];
      std::snprintf(buf, sizeof buf, "; heading hypothesis %d of %d held (%+.1f deg from the course)", hs.chosen, n,
                    hs.chosen_offset_deg);
      out->alignment.method_reason += buf;
      return start_navigation(t_ns, start);
    }
    search_buf.clear();
    search_buf.reserve(static_cast<size_t>(c.heading_search_s * std::max(1.0, pp->rates().nav_rate_hz)) + 16);
    return {};
  };
  auto finish_search = [&]() -> Status {
    auto& hs = out->alignment.heading_search;
    hs.posterior = search->Posterior();
    hs.fixes = search->fixes();
    hs.window_s = search_buf.empty() ? 0.0 : NsToS(search_buf.back().t_ns - search_start.t_ns);
    hs.chosen = static_cast<int>(std::max_element(hs.posterior.begin(), hs.posterior.end()) - hs.posterior.begin());
    hs.chosen_offset_deg = hs.offset_deg[hs.chosen];
    const NavInit init = hypothesis_init(hs.chosen);
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "; heading search: %d hypotheses over %.1f s (%d fixes), chosen %+.1f deg from the course "
                  "(posterior %.4f; course %.4f)",
                  c.heading_hypotheses, hs.window_s, hs.fixes, hs.chosen_offset_deg, hs.posterior[hs.chosen],
                  hs.posterior[0]);
    out->alignment.method_reason += buf;
    search.reset();
    gi = search_start.gi;
    if (Status s = start_navigation(search_start.t_ns, init); !s) return s;
    phase = Phase::kNav;
    for (const ins::ImuIncrement& b : search_buf) nav_step(b);
    search_buf.clear();
    return {};
  };
  auto search_step = [&](const ins::ImuIncrement& inc) -> Status {
    const TimeNs t = inc.t_ns;
    search_buf.push_back(inc);
    search->Step(inc);
    while (gi < d.gnss.size() && gnss_t_ns(gi) <= t) {
      io::GnssEpoch stamped = d.gnss[gi];
      stamped.t_ns = gnss_t_ns(gi);
      ++gi;
      const io::GnssEpoch fix = ShiftFix(ell, stamped, t);
      size_t w = 0;
      if (InWindow(windows, fix.t_ns, &w)) continue;  // withheld: never seen by the filter
      search->Update(fix);
    }
    if (t - search_start.t_ns >= SToNs(c.heading_search_s)) return finish_search();
    return {};
  };

  // The increments of primary processing: given (ReplayExecution::primary_in),
  // from its thread, or inline; recorded when asked (primary_out).
  std::optional<PrimaryPipeline> pipeline;
  const PrimaryOutput* given = ex.primary_in;
  PrimaryOutput* record = given == nullptr ? ex.primary_out : nullptr;
  if (record != nullptr) {
    record->increments.clear();
    record->increments.reserve(recs.size() / static_cast<size_t>(std::max(1, pp->rates().decimation)) + 2);
  }
  if (ex.primary_thread && given == nullptr && PrimaryPipeline::Suits(*pp)) pipeline.emplace(&*pp, d);
  DriveFeed feed(&*pp, d);
  size_t next_given = 0;
  auto produce = [&](ins::ImuIncrement* inc) -> bool {
    if (given != nullptr) {
      if (next_given >= given->increments.size()) return false;
      *inc = given->increments[next_given++];
      return true;
    }
    return pipeline ? pipeline->Next(inc) : feed.Next(inc);
  };
  auto next_increment = [&](ins::ImuIncrement* inc) -> bool {
    if (!produce(inc)) return false;
    if (record != nullptr) record->increments.push_back(*inc);
    return true;
  };
  ins::ImuIncrement inc;
  while (next_increment(&inc)) {
    if (inc.dt_s <= 0) continue;
    const TimeNs t = inc.t_ns;
    if (t <= tm.coarse_ns) continue;  // before the timing diagram starts
    if (phase == Phase::kCoarse) {
      if (t <= tm.fine_ns) {
        coarse.Add(inc);
        continue;
      }
      if (c.alignment_method == AlignmentMethod::kAuto && !choose_static(auto_timing ? &*auto_timing : nullptr)) {
        out->alignment.method = "in_motion";
        phase = Phase::kMotion;
      } else {
        if (Status s = end_coarse(); !s) return s;
        phase = Phase::kFine;
      }
    }
    if (phase == Phase::kMotion) {
      // Each GNSS interval [t_k-1, t_k] with both velocities is a candidate;
      // the first one fast enough aligns, and navigation starts at the end
      // of the last increment inside it (within half an increment of t_k).
      bool started = false;
      while (!started && gi < d.gnss.size() && gnss_t_ns(gi) <= t - SToNs(0.5 * inc.dt_s)) {
        const io::GnssEpoch& g = d.gnss[gi];
        std::optional<align::InMotionFix> fx;
        if (g.has_velocity) {
          const double sv = g.sigma_vel_enu_mps.head<2>().maxCoeff();
          fx = align::InMotionFix{g.v_enu_mps, NsToS(gnss_t_ns(gi)), sv > 0 ? sv : 0.1};
        }
        // A window shorter than alignment.window_s keeps its start fix and grows
        // (the acceleration from the velocity difference is then less noisy).
        if (fx && motion_prev && fx->t_s - motion_prev->t_s < c.in_motion_window_s - 1e-6) {
          ++gi;
          continue;
        }
        if (fx && motion_prev) {
          const Vec3 lever = c.lever_arm_override ? c.lever_arm_b_m : d.meta.lever_arm_b_m;
          auto a = align::AlignInMotion(ell, motion_win, *motion_prev, *fx, g.lat_rad, g.h_m, lever,
                                        fcfg.accel_bias.sigma.maxCoeff(), fcfg.accel_vrw_mps_per_sqrt_s.maxCoeff(),
                                        c.in_motion_sideslip_sigma_rad, c.in_motion_min_speed_mps);
          if (a) {
            NavInit init;
            init.in_motion = true;
            init.a = *a;
            // IMU position = antenna - R_n_b l_b, moved from t_k to the start epoch.
            const double dt_s = NsToS(t - SToNs(inc.dt_s) - gnss_t_ns(gi));
            const earth::Radii r = earth::RadiiOfCurvature(ell, g.lat_rad);
            auto imu_position = [&](const Quat& q_n_b) {
              const Vec3 d_enu = -(q_n_b * lever) + a->v_enu_mps * dt_s;
              return io::GeodeticPosition{g.lat_rad + d_enu.y() / (r.R_meridian_m + g.h_m),
                                          g.lon_rad + d_enu.x() / ((r.R_prime_vertical_m + g.h_m) * std::cos(g.lat_rad)),
                                          g.h_m + d_enu.z()};
            };
            init.p = imu_position(a->q_n_b);
            const double sp = g.sigma_pos_enu_m.maxCoeff() > 0 ? g.sigma_pos_enu_m.maxCoeff() : 5.0;
            init.sigma_pos_enu_m = Vec3::Constant(sp);
            init.sigma_vel_enu_mps = Vec3::Constant(std::max(fx->sigma_v_mps, 0.05));
            ++gi;  // this fix initialized the state: not used again as an update
            if (c.heading_search && c.heading_hypotheses > 1) {
              if (Status s = start_search(t - SToNs(inc.dt_s), init, imu_position); !s) return s;
            } else if (Status s = start_navigation(t - SToNs(inc.dt_s), init); !s) {
              return s;
            }
            started = true;
            break;
          }
        }
        motion_prev = fx;
        motion_win.Clear();
        ++gi;
      }
      if (!started) {
        motion_win.Add(inc);
        continue;
      }
      phase = search ? Phase::kSearch : Phase::kNav;
    }
    if (phase == Phase::kSearch) {
      if (Status s = search_step(inc); !s) return s;
      continue;
    }
    if (phase == Phase::kFine) {
      if (t <= tm.nav_ns) {
        const int64_t steps_before = fine.steps();
        fine.Add(inc);  // Eqs. (4), (6) at 1 Hz
        if (c.record_series && fine.steps() != steps_before) {
          // Figs. 10-13 start in fine alignment: its drift and bias estimates
          // (body axes in FineAlign) in sensor axes with their sigma.
          const Mat3 R_s_b = fcfg.R_b_s.transpose();
          const auto& Pf = fine.P();
          const Mat3 Pg = R_s_b * Mat3(Pf.template block<3, 3>(3, 3)) * R_s_b.transpose();
          const Mat3 Pa = R_s_b * Mat3(Pf.template block<3, 3>(6, 6)) * R_s_b.transpose();
          SensorEstimateRow row;
          row.t_s = NsToS(t);
          row.navigation = 0;
          row.gyro_drift_deg_per_h = R_s_b * fine.gyro_bias_radps() / kDegPerHToRadPerS;
          row.accel_bias_ug = R_s_b * fine.accel_bias_mps2() / kUgToMps2;
          for (int k = 0; k < 3; ++k) {
            row.gyro_drift_sigma_deg_per_h[k] = std::sqrt(std::max(0.0, Pg(k, k))) / kDegPerHToRadPerS;
            row.accel_bias_sigma_ug[k] = std::sqrt(std::max(0.0, Pa(k, k))) / kUgToMps2;
          }
          out->sensor_estimates.push_back(row);
        }
        while (gi < d.gnss.size() && gnss_t_ns(gi) <= t) ++gi;  // GNSS not used while aligning
        continue;
      }
      if (Status s = start_navigation(t - SToNs(inc.dt_s), NavInit{}); !s) return s;
      phase = Phase::kNav;
    }
    nav_step(inc);
  }
  if (pipeline) pipeline->Join();
  if (phase == Phase::kSearch) {  // the drive ended inside the search window
    if (Status s = finish_search(); !s) return s;
  }
  if (phase == Phase::kMotion) {
    int with_v = 0;
    double v_max = 0.0;
    for (const auto& g : d.gnss) {
      if (!g.has_velocity) continue;
      ++with_v;
      v_max = std::max(v_max, std::hypot(g.v_enu_mps.x(), g.v_enu_mps.y()));
    }
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "in-motion alignment (%s) found no GNSS interval of >= %.3g s with velocity at >= %.3g m/s: "
                  "%d of %zu fixes have a velocity, fastest %.3g m/s",
                  out->alignment.method_reason.c_str(), c.in_motion_window_s, c.in_motion_min_speed_mps, with_v,
                  d.gnss.size(), v_max);
    return BadInput(d.meta.name, 0, "alignment", buf);
  }
  if (phase != Phase::kNav) {
    return BadInput(d.meta.name, 0, "timing", "drive ends before the alignment is complete");
  }
  if (c.output_smoothed) {
    typename filter::RtsRecorderT<N>::Smoothed sm;
    if (Status s = rts.Smooth(ell, &sm); !s) return s;
    ReferenceCursor cur(ref);
    double h2 = 0.0;
    int64_t hn = 0;
    TimeNs next_ns = nav_start_ns;
    out->nav_smoothed.reserve(out->nav.size() + 16);
    for (size_t k = 0; k < sm.t_ns.size(); ++k) {
      const ins::NavState& st = sm.nav[k];
      io::GeodeticPosition tp;
      const bool has_tp = cur.At(sm.t_ns[k], &tp);
      double dh2 = 0.0;
      if (has_tp) {
        dh2 = HorizontalError2_m2(ell, st, tp);
        size_t w = 0;
        if (InWindow(windows, sm.t_ns[k], &w)) {
          out->truth_smoothed_outage_max_m = std::max(out->truth_smoothed_outage_max_m, std::sqrt(dh2));
        }
      }
      if (out_step_ns == 0 || sm.t_ns[k] >= next_ns) {
        out->nav_smoothed.push_back(MakeRow(st));
        next_ns += out_step_ns;
        if (has_tp) h2 += dh2, ++hn;
      }
    }
    if (hn > 0) out->truth_smoothed_horizontal_rms_m = std::sqrt(h2 / static_cast<double>(hn));
  }
  out->filter_stats = kf.stats();
  out->innovation_objective = kf.stats().objective_sum;
  out->rms_position_innovation_m = n_pos ? std::sqrt(sum_pos2 / static_cast<double>(n_pos)) : 0.0;
  out->rms_velocity_innovation_mps = n_vel ? std::sqrt(sum_vel2 / static_cast<double>(n_vel)) : 0.0;
  double s2 = 0;
  int n = 0;
  for (const auto& o : out->outages) {
    if (o.gnss_epochs == 0) continue;
    s2 += o.end_circular_error_m * o.end_circular_error_m, ++n;
    out->outage_ds_max_m = std::max(out->outage_ds_max_m, o.max_circular_error_m);
  }
  out->outage_ds_rms_m = n ? std::sqrt(s2 / n) : 0.0;
  if (ref != nullptr) {
    double t2 = 0;
    int tn = 0;
    for (const auto& o : out->outages) {
      if (o.truth_end_circular_error_m < 0) continue;
      t2 += o.truth_end_circular_error_m * o.truth_end_circular_error_m, ++tn;
      out->truth_outage_ds_max_m = std::max(out->truth_outage_ds_max_m, o.truth_max_circular_error_m);
    }
    out->truth_outage_ds_rms_m = tn ? std::sqrt(t2 / tn) : -1.0;
    out->truth_horizontal_rms_m = truth_n ? std::sqrt(truth_h2 / static_cast<double>(truth_n)) : -1.0;
  }
  out->faults = given != nullptr ? given->faults : pp->fault_log();
  out->fault_counts = given != nullptr ? given->fault_counts : pp->fault_counts();
  if (record != nullptr) {
    record->faults = out->faults;
    record->fault_counts = out->fault_counts;
  }
  out->alignment.navigation_start_s = NsToS(nav_start_ns);
  return {};
}

}  // namespace

bool ReplayConfig::IsValid(std::string* why) const {
  auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (states != 15 && states != 21 && states != 33 && states != 36) return fail("states: must be 15, 21, 33 or 36");
  if (default_coarse_s <= 0) return fail("timing.default_coarse_s: must be > 0");
  if (!(in_motion_window_s > 0.0 && in_motion_window_s <= 2.0)) return fail("alignment.window_s: must be in (0, 2]");
  if (!(zupt_sigma_mps > 0.0) || !(zupt_window_s >= 0.05 && zupt_window_s <= 10.0) || !(zupt_f_std_mps2 > 0.0) ||
      !(zupt_omega_std_radps > 0.0))
    return fail("aiding.zupt: sigma, thresholds > 0 and window_s in [0.05, 10]");
  if (!(nhc_sigma_mps > 0.0) || !(nhc_rate_hz > 0.0 && nhc_rate_hz <= 1000.0) || !(nhc_min_speed_mps >= 0.0))
    return fail("aiding.nhc: sigma > 0, rate_hz in (0, 1000], min_speed_mps >= 0");
  if (!(in_motion_min_speed_mps >= 0.5 && in_motion_min_speed_mps <= 300.0))
    return fail("alignment.min_speed_mps: must be in [0.5, 300]");
  if (!(in_motion_sideslip_sigma_rad > 0.0 && in_motion_sideslip_sigma_rad < 0.8))
    return fail("alignment.sideslip_sigma_deg: must be in (0, 45)");
  if (!(heading_hypotheses >= 2 && heading_hypotheses <= 72)) return fail("alignment.heading_hypotheses: must be in [2, 72]");
  if (!(heading_search_s >= 5.0 && heading_search_s <= 600.0)) return fail("alignment.heading_search_s: must be in [5, 600]");
  if (!(heading_course_prior > 0.0 && heading_course_prior < 1.0))
    return fail("alignment.heading_course_prior: must be in (0, 1)");
  if (!(auto_max_gyrocompass_heading_sigma_rad > 0.0) || !(auto_static_speed_mps > 0.0) ||
      !(auto_static_f_std_mps2 > 0.0) || !(auto_static_omega_std_radps > 0.0))
    return fail("alignment: auto thresholds must be > 0");
  if (!std::isfinite(gnss_time_offset_s) || std::abs(gnss_time_offset_s) > 10.0) {
    return fail("timing.gnss_time_offset_s: must be finite, |offset| <= 10 s");
  }
  if (lever_arm_override && !(lever_arm_b_m.allFinite() && lever_arm_b_m.norm() < 100.0)) {
    return fail("gnss_lever_arm_b_m: must be finite, shorter than 100 m");
  }
  for (const auto& o : outages) {
    if (!(o.length_s > 0) || !std::isfinite(o.start_s)) return fail("outages: each needs start_s and length_s > 0");
  }
  if (outage_every_period_s < 0 || outage_every_length_s < 0 ||
      (outage_every_period_s > 0 && outage_every_length_s >= outage_every_period_s)) {
    return fail("outage_every: need 0 < length_s < period_s");
  }
  std::string w;
  if (!filter.IsValid(&w)) return fail("filter." + w);
  if (!primary.IsValid(&w)) return fail("primary." + w);
  return true;
}

Expected<ReplayResult> Replay(const io::Drive& drive, const ReplayConfig& config,
                              const ReferenceTrajectory* reference) {
  return Replay(drive, config, reference, ReplayExecution{});
}

std::string PrimaryKey(const ReplayConfig& config) {
  // The calibration model as its SI doubles, bit for bit (the edge-unit JSON
  // could map two neighbouring doubles to one).
  std::string key;
  auto put = [&key](const double* v, size_t n) { key.append(reinterpret_cast<const char*>(v), n * sizeof(double)); };
  for (const sensor::TriadCalibration* t : {&config.calibration.gyro, &config.calibration.accel}) {
    put(t->bias.data(), 3);
    put(t->scale_factor.data(), 3);
    put(t->misalignment.data(), 9);
    put(&t->reference_temperature_degC, 1);
    const double nb = static_cast<double>(t->bias_thermal.size()), ns = static_cast<double>(t->scale_thermal.size());
    put(&nb, 1);
    for (const Vec3& v : t->bias_thermal) put(v.data(), 3);
    put(&ns, 1);
    for (const Vec3& v : t->scale_thermal) put(v.data(), 3);
  }
  // The options as written to config.resolved.json, plus the raw SI values of
  // those written in other units (deg/s, g), so that the key is exact.
  const auto& pr = config.primary;
  const double si[] = {pr.predictor.gyro_noise_floor_radps, pr.stuck.gyro_tolerance_radps, pr.saturation.gyro_limit_radps,
                       pr.saturation.accel_limit_mps2};
  put(si, std::size(si));
  key += sensor::ToJson(pr).dump();
  return key;
}

Expected<ReplayResult> Replay(const io::Drive& drive, const ReplayConfig& config, const ReferenceTrajectory* reference,
                              const ReplayExecution& execution) {
  std::string why;
  if (!config.IsValid(&why)) return Error{ErrorCode::kBadUsage, "config", 0, why, "invalid value"};
  if (drive.imu.records.size() < 2) return BadInput(drive.meta.name, 0, "imu", "drive has no IMU data");
  ReplayResult r;
  Status s;
  switch (config.states) {
    case 15: s = Run<15>(drive, config, reference, execution, &r); break;
    case 21: s = Run<21>(drive, config, reference, execution, &r); break;
    case 33: s = Run<33>(drive, config, reference, execution, &r); break;
    default: s = Run<36>(drive, config, reference, execution, &r); break;
  }
  if (!s) return s.error();
  return r;
}

}  // namespace sinsid::replay
