#pragma once
// PP §6 decimation from the raw rate to the navigation rate with coning and
// sculling terms formed at the raw rate: raw increments (PP §6.1), the
// multi-sample sums of PP eq. (6.3), the compensated increment of eq. (6.4).
#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

/// Accumulators with the two triads side by side: per axis one Lanes
/// (gyro, accel) packet (PP §9).
struct DecimationState {
  std::array<Lanes, 3> rate_prev;  // (omega_b, f_b) of the previous record
  std::array<Lanes, 3> sum;        // (alpha, v): plain sums
  std::array<Lanes, 3> d_prev;     // (dalpha, dv) of the previous sub-interval
  Vec3 beta = Vec3::Zero(), scul = Vec3::Zero();
  uint32_t n_in_interval = 0, faulty_in_interval = 0;
  uint8_t mask_in_interval = 0;
  bool gap_in_interval = false;
  TimeNs interval_start_ns = 0;
  TimeNs t_last_ns = 0;  // the last record integrated (Flush)

  void Reset() {
    for (size_t i = 0; i < 3; ++i) {
      rate_prev[i].setZero();
      sum[i].setZero();
      d_prev[i].setZero();
    }
    beta.setZero();
    scul.setZero();
    n_in_interval = 0;
    faulty_in_interval = 0;
    mask_in_interval = 0;
    gap_in_interval = false;
    interval_start_ns = 0;
    t_last_ns = 0;
  }
};

/// One raw sub-interval of dt_s ending at the body-frame rates `rate`
/// (omega_b, f_b per axis): its increments (PP §6.1, trapezoid or
/// rectangular; increment data are always rectangular), the coning and
/// sculling sums (PP eq. 6.3) and the plain sums.
SINSID_PP_INLINE void Integrate(DecimationState& s, const PrimaryProcessingConfig::Decimation& dc, bool gyro_inc,
                                bool accel_inc, const std::array<Lanes, 3>& rate, double dt_s) {
  // Raw-rate increments (PP §6.1): (dalpha, dv) per axis.
  const bool trap = dc.rate_integration == RateIntegration::kTrapezoid;
  const bool gyro_trap = trap && !gyro_inc, accel_trap = trap && !accel_inc;
  const double half_dt_s = 0.5 * dt_s;
  std::array<Lanes, 3> dq;
  for (size_t i = 0; i < 3; ++i) {
    if (gyro_trap && accel_trap) {
      dq[i] = half_dt_s * (s.rate_prev[i] + rate[i]);
    } else if (!gyro_trap && !accel_trap) {
      dq[i] = rate[i] * dt_s;
    } else {
      const Lanes tr = half_dt_s * (s.rate_prev[i] + rate[i]), rect = rate[i] * dt_s;
      dq[i] = Lanes(gyro_trap ? tr[0] : rect[0], accel_trap ? tr[1] : rect[1]);
    }
  }
  s.rate_prev = rate;

  // Coning and sculling at the raw rate (PP eq. 6.3). With P = (alpha_c, v_c),
  // Q = (dalpha, dv) and Qs = (dv, dalpha) per axis, lane 0 of P x Q is
  // alpha_c x dalpha and the lanes of P x Qs are alpha_c x dv and v_c x dalpha.
  const auto method = dc.coning_sculling;
  if (method != ConingSculling::kNone) {
    std::array<Lanes, 3> P, Qs;
    for (size_t i = 0; i < 3; ++i) {
      P[i] = method == ConingSculling::kMultiSamplePrevious ? Lanes(s.sum[i] + s.d_prev[i] * (1.0 / 6.0)) : s.sum[i];
      Qs[i] = dq[i].reverse();
    }
    for (size_t i = 0; i < 3; ++i) {
      const size_t j = (i + 1) % 3, k = (i + 2) % 3;  // (a x b)_i = a_j b_k - a_k b_j
      const Lanes c = P[j] * dq[k] - P[k] * dq[j];
      const Lanes cs = P[j] * Qs[k] - P[k] * Qs[j];
      s.beta[Eigen::Index(i)] += 0.5 * c[0];
      s.scul[Eigen::Index(i)] += 0.5 * (cs[0] + cs[1]);
    }
  }
  for (size_t i = 0; i < 3; ++i) {
    s.sum[i] += dq[i];
    s.d_prev[i] = dq[i];
  }
}

/// The interval (interval_start_ns, t_ns] as a NavIncrement (PP eq. 6.4); the accumulators restart.
void EmitInterval(DecimationState& s, ConingSculling method, TimeNs t_ns, NavIncrement* out);

}  // namespace sinsid::sensor::pp
