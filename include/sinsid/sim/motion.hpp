#pragma once
// Vehicle motion from scenario segments and the exact inertial quantities of
// that motion (docs/simulator.md section 3). The vehicle moves along its
// forward body axis (non-holonomic car): v_n = u (cos p sin psi, cos p cos psi, sin p).
#include <vector>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/sim/scenario.hpp"

namespace sinsid::sim {

/// Speed along the forward axis, Euler angles w.r.t. local NED and their rates.
struct MotionSample {
  double speed_mps = 0.0, speed_rate_mps2 = 0.0;
  double heading_rad = 0.0, heading_rate_radps = 0.0;
  double pitch_rad = 0.0, pitch_rate_radps = 0.0;
  double roll_rad = 0.0, roll_rate_radps = 0.0;
};

/// Piecewise-smooth motion channels built from the segments.
class MotionProfile {
 public:
  /// Errors (speed would become negative, static while moving, ...) name
  /// the segment as "motion.segments[i]" under `where`.
  static Expected<MotionProfile> Build(const std::vector<Segment>& segments, double heading0_rad,
                                       const std::string& where);
  [[nodiscard]] MotionSample Evaluate(double t_s) const;
  [[nodiscard]] double duration_s() const { return end_s_; }

 private:
  struct Piece {
    double t0_s, D_s, T_s;     ///< start, duration, edge length
    double u0_mps, accel_mps2;  ///< speed at start, plateau acceleration
    double psi0_rad, yaw_rate_radps;
    double pitch_amp_rad, roll_amp_rad;
    bool force_zero_end_speed;
  };
  std::vector<Piece> pieces_;
  double end_s_ = 0.0;
  double end_psi_rad_ = 0.0;
  double end_u_mps_ = 0.0;
};

/// Exact inertial quantities of the motion at one instant.
struct Kinematics {
  Mat3 R_n_b;          ///< body (FRD) to ENU
  Vec3 v_n_mps;        ///< ENU velocity
  Vec3 omega_ib_b;     ///< gyro truth (rad/s)
  Vec3 f_b;            ///< accelerometer truth (m/s^2)
  Vec3 omega_eb_b;     ///< body rate w.r.t. Earth (lever-arm velocity)
};

/// omega_ib_b = omega_nb_b + R_b_n (omega_ie_n + omega_en_n),
/// f_b = R_b_n (dv_n/dt + (2 omega_ie_n + omega_en_n) x v_n - g_n).
Kinematics EvaluateKinematics(const MotionSample& m, double lat_rad, double h_m, const earth::Ellipsoid& ell,
                              const earth::NormalGravityConstants& gc);

/// ENU velocity of the motion (for the position ODE).
Vec3 VelocityEnu(const MotionSample& m);

}  // namespace sinsid::sim
