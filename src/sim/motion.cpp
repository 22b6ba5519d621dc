// Motion profile and truth kinematics, docs/simulator.md sections 2-3.
#include "sinsid/sim/motion.hpp"

#include <algorithm>
#include <cmath>

namespace sinsid::sim {
namespace {

// Pulse of unit height with raised-cosine edges of length T over [0, D]:
// value W, derivative dW/dt, integral I = int_0^tau W. W is C^1.
struct Pulse {
  double W, dW, I;
};
Pulse UnitPulse(double tau, double D, double T) {
  if (tau <= 0.0) return {0.0, 0.0, 0.0};
  if (tau >= D) return {0.0, 0.0, D - T};
  if (tau < T) {
    const double x = kPi * tau / T;
    return {0.5 * (1.0 - std::cos(x)), 0.5 * kPi / T * std::sin(x), 0.5 * (tau - T / kPi * std::sin(x))};
  }
  if (tau <= D - T) return {1.0, 0.0, 0.5 * T + (tau - T)};
  const double s = D - tau;
  const double x = kPi * s / T;
  return {0.5 * (1.0 - std::cos(x)), -0.5 * kPi / T * std::sin(x), (D - T) - 0.5 * (s - T / kPi * std::sin(x))};
}

}  // namespace

Expected<MotionProfile> MotionProfile::Build(const std::vector<Segment>& segments, double heading0_rad,
                                             const std::string& where) {
  MotionProfile p;
  double t = 0.0, u = 0.0, psi = heading0_rad;
  for (size_t i = 0; i < segments.size(); ++i) {
    const Segment& s = segments[i];
    const std::string key = s.key.empty() ? "motion.segments[" + std::to_string(i) + "]" : s.key;
    if (!(s.duration_s > 0.0)) return BadInput(where, 0, key + ".duration_s", "must be > 0");
    Piece pc{};
    pc.t0_s = t;
    pc.D_s = s.duration_s;
    pc.T_s = std::min(s.transition_s, 0.5 * s.duration_s);
    if (!(pc.T_s > 0.0)) return BadInput(where, 0, key + ".transition_s", "must be > 0");
    pc.u0_mps = u;
    pc.psi0_rad = psi;
    const double plateau = pc.D_s - pc.T_s;  // integral of the unit pulse
    switch (s.kind) {
      case SegmentKind::kStatic:
        if (u != 0.0) {
          return BadInput(where, 0, key + ".type",
                          "static segment while moving at " + std::to_string(u) + " m/s (add a stop first)");
        }
        break;
      case SegmentKind::kCruise:
        break;
      case SegmentKind::kAccelerate:
      case SegmentKind::kBrake:
        if (s.target_speed_mps) {
          pc.accel_mps2 = (*s.target_speed_mps - u) / plateau;
        } else {
          pc.accel_mps2 = s.accel_mps2.value_or(0.0);
        }
        if (s.kind == SegmentKind::kAccelerate && pc.accel_mps2 < 0.0)
          return BadInput(where, 0, key + ".target_speed_mps", "accelerate segment would slow down");
        if (s.kind == SegmentKind::kBrake && pc.accel_mps2 > 0.0)
          return BadInput(where, 0, key + ".target_speed_mps", "brake segment would speed up");
        break;
      case SegmentKind::kStop:
        pc.accel_mps2 = -u / plateau;
        pc.force_zero_end_speed = true;
        break;
      case SegmentKind::kTurn:
        if (s.turn_angle_rad) {
          pc.yaw_rate_radps = *s.turn_angle_rad / plateau;
        } else {
          pc.yaw_rate_radps = s.yaw_rate_radps.value_or(0.0);
        }
        pc.roll_amp_rad = s.roll_rad.value_or(0.0);
        break;
      case SegmentKind::kClimb:
        if (s.vertical_rate_mps) {
          if (u < 0.5) return BadInput(where, 0, key + ".vertical_rate_mps", "needs a speed >= 0.5 m/s at entry");
          const double r = *s.vertical_rate_mps / u;
          if (std::abs(r) >= 0.9) return BadInput(where, 0, key + ".vertical_rate_mps", "too steep for the speed");
          pc.pitch_amp_rad = std::asin(r);
        } else {
          pc.pitch_amp_rad = s.pitch_rad.value_or(0.0);
        }
        if (std::abs(pc.pitch_amp_rad) > 60.0 * kDegToRad)
          return BadInput(where, 0, key + ".pitch_deg", "|pitch| must be <= 60 deg");
        break;
      case SegmentKind::kRoll:
        pc.roll_amp_rad = s.roll_rad.value_or(0.0);
        if (std::abs(pc.roll_amp_rad) > 60.0 * kDegToRad)
          return BadInput(where, 0, key + ".roll_deg", "|roll| must be <= 60 deg");
        break;
    }
    u = pc.force_zero_end_speed ? 0.0 : u + pc.accel_mps2 * plateau;
    if (u < -1e-9) return BadInput(where, 0, key, "speed would become negative (" + std::to_string(u) + " m/s)");
    if (u < 0.0) u = 0.0;
    if (u > 100.0) return BadInput(where, 0, key, "speed above 100 m/s");
    psi += pc.yaw_rate_radps * plateau;
    t += pc.D_s;
    p.pieces_.push_back(pc);
  }
  p.end_s_ = t;
  p.end_psi_rad_ = psi;
  p.end_u_mps_ = u;
  return p;
}

MotionSample MotionProfile::Evaluate(double t_s) const {
  MotionSample m;
  if (pieces_.empty()) return m;
  if (t_s >= end_s_) {  // hold the final state
    m.speed_mps = end_u_mps_;
    m.heading_rad = end_psi_rad_;
    return m;
  }
  auto it = std::upper_bound(pieces_.begin(), pieces_.end(), t_s,
                             [](double t, const Piece& pc) { return t < pc.t0_s; });
  const Piece& pc = *(it == pieces_.begin() ? it : it - 1);
  const Pulse w = UnitPulse(t_s - pc.t0_s, pc.D_s, pc.T_s);
  m.speed_mps = pc.u0_mps + pc.accel_mps2 * w.I;
  if (m.speed_mps < 0.0) m.speed_mps = 0.0;  // rounding at the end of a stop
  m.speed_rate_mps2 = pc.accel_mps2 * w.W;
  m.heading_rad = pc.psi0_rad + pc.yaw_rate_radps * w.I;
  m.heading_rate_radps = pc.yaw_rate_radps * w.W;
  m.pitch_rad = pc.pitch_amp_rad * w.W;
  m.pitch_rate_radps = pc.pitch_amp_rad * w.dW;
  m.roll_rad = pc.roll_amp_rad * w.W;
  m.roll_rate_radps = pc.roll_amp_rad * w.dW;
  return m;
}

Vec3 VelocityEnu(const MotionSample& m) {
  const double cp = std::cos(m.pitch_rad), sp = std::sin(m.pitch_rad);
  return m.speed_mps * Vec3(cp * std::sin(m.heading_rad), cp * std::cos(m.heading_rad), sp);
}

Kinematics EvaluateKinematics(const MotionSample& m, double lat_rad, double h_m, const earth::Ellipsoid& ell,
                              const earth::NormalGravityConstants& gc) {
  const double sy = std::sin(m.heading_rad), cy = std::cos(m.heading_rad);
  const double sp = std::sin(m.pitch_rad), cp = std::cos(m.pitch_rad);
  const double sr = std::sin(m.roll_rad), cr = std::cos(m.roll_rad);
  Kinematics k;
  // R_ned_b = Rz(psi) Ry(theta) Rx(phi); R_n_b = R_enu_ned R_ned_b (swap rows E/N, negate Up).
  Mat3 R_ned_b;
  R_ned_b << cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy,  //
      cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy,         //
      -sp, sr * cp, cr * cp;
  k.R_n_b.row(0) = R_ned_b.row(1);
  k.R_n_b.row(1) = R_ned_b.row(0);
  k.R_n_b.row(2) = -R_ned_b.row(2);
  // v_n = u d(psi, theta), d = forward axis in ENU; dv_n/dt by the chain rule.
  const Vec3 d(cp * sy, cp * cy, sp);
  const Vec3 d_psi(cp * cy, -cp * sy, 0.0);
  const Vec3 d_theta(-sp * sy, -sp * cy, cp);
  k.v_n_mps = m.speed_mps * d;
  const Vec3 vdot_n = m.speed_rate_mps2 * d +
                      m.speed_mps * (m.heading_rate_radps * d_psi + m.pitch_rate_radps * d_theta);
  // Euler-rate kinematics (ZYX): omega_nb_b = (phidot - psidot s_theta,
  //   thetadot c_phi + psidot c_theta s_phi, -thetadot s_phi + psidot c_theta c_phi).
  const Vec3 omega_nb_b(m.roll_rate_radps - m.heading_rate_radps * sp,
                        m.pitch_rate_radps * cr + m.heading_rate_radps * cp * sr,
                        -m.pitch_rate_radps * sr + m.heading_rate_radps * cp * cr);
  const double sl = std::sin(lat_rad), cl = std::cos(lat_rad);
  const double w2 = 1.0 - ell.e2 * sl * sl;
  const double RN = ell.a_m / std::sqrt(w2);
  const double RM = RN * (1.0 - ell.e2) / w2;
  const Vec3 v = k.v_n_mps;
  const Vec3 omega_ie_n(0.0, ell.omega_ie_radps * cl, ell.omega_ie_radps * sl);
  const Vec3 omega_en_n(-v.y() / (RM + h_m), v.x() / (RN + h_m), v.x() * sl / cl / (RN + h_m));
  const Vec3 g_n(0.0, 0.0, -earth::NormalGravity_mps2(gc, sl, h_m));
  const Mat3 R_b_n = k.R_n_b.transpose();
  k.omega_eb_b = omega_nb_b + R_b_n * omega_en_n;
  k.omega_ib_b = k.omega_eb_b + R_b_n * omega_ie_n;
  k.f_b = R_b_n * (vdot_n + (2.0 * omega_ie_n + omega_en_n).cross(v) - g_n);
  return k;
}

}  // namespace sinsid::sim
