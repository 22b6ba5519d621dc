#pragma once
// Initial alignment per the paper's timing diagram (section 3): coarse
// (analytic levelling + gyrocompassing) then fine (Kalman filter on the
// observations Eq. (4) and Eq. (6) at rest). docs/error-state.md section 7.
#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::align {

/// Coarse alignment (Titterton & Weston 10.2.1, Groves 14.2.1): at rest
/// f_b = R_b_n (0, 0, g) and omega_ib_b = R_b_n omega_ie_n, so (TRIAD)
///   u_b = f_b/|f_b| (Up),  e_b = (omega_ib_b x f_b)/|.| (East),  n_b = u_b x e_b (North),
///   R_n_b = [e_b n_b u_b]'.
/// Errors: tilt ~ b_a/g, heading ~ eps_E/(Omega cos lat) (eps_E: east gyro drift).
/// Returns an error for |f| far from g or an angular rate too small to
/// define East (near the poles or a broken gyro channel).
Expected<Quat> CoarseAlign(const Vec3& mean_f_b_mps2, const Vec3& mean_omega_ib_b_radps, double lat_rad);

/// Incremental means for CoarseAlign over the coarse-alignment window.
struct StaticAccumulator {
  Vec3 sum_dtheta_b_rad = Vec3::Zero();
  Vec3 sum_dv_b_mps = Vec3::Zero();
  double sum_dt_s = 0.0;
  /// sum (dv/dt)^2 dt and (dtheta/dt)^2 dt per axis: the window's variance
  /// at the navigation rate (static detection).
  Vec3 sum_f2_dt = Vec3::Zero(), sum_w2_dt = Vec3::Zero();
  void Add(const ins::ImuIncrement& inc) {
    sum_dtheta_b_rad += inc.dtheta_b_rad;
    sum_dv_b_mps += inc.dv_b_mps;
    sum_dt_s += inc.dt_s;
    if (inc.dt_s > 0) {
      sum_f2_dt += inc.dv_b_mps.cwiseAbs2() / inc.dt_s;
      sum_w2_dt += inc.dtheta_b_rad.cwiseAbs2() / inc.dt_s;
    }
  }
  [[nodiscard]] Vec3 mean_omega_ib_b_radps() const { return sum_dtheta_b_rad / sum_dt_s; }
  [[nodiscard]] Vec3 mean_f_b_mps2() const { return sum_dv_b_mps / sum_dt_s; }
  /// Largest per-axis standard deviation of f_b and omega_ib_b at the nav rate.
  [[nodiscard]] double f_std_mps2() const {
    return std::sqrt(std::max(0.0, (sum_f2_dt / sum_dt_s - mean_f_b_mps2().cwiseAbs2()).maxCoeff()));
  }
  [[nodiscard]] double omega_std_radps() const {
    return std::sqrt(std::max(0.0, (sum_w2_dt / sum_dt_s - mean_omega_ib_b_radps().cwiseAbs2()).maxCoeff()));
  }
};

/// In-motion alignment from one GNSS interval [t_k-1, t_k] (Groves 14.2.3,
/// "transfer" from GNSS velocity): the IMU increments of the interval are
/// resolved in the body frame b0 at its start, dv_b0 = sum C_b0_b dv_b with
/// C_b0_b from the gyros, so that sum R_n_b f_b dt = R_n_b0 dv_b0. Pairs:
///   primary   f_n = (v_k - v_k-1)/T + (2 omega_ie_n + omega_en_n) x v - g_n  <->  dv_b0 / T
///   secondary v_n (the velocity at t_k)                                    <->  C_b0_b(t_k) x_b
/// (the vehicle moves along its body x: no sideslip, no crab, no reversing),
/// TRIAD with the specific force exact: tilt from f, heading from the course.
/// Both GNSS velocities are moved from the antenna to the IMU first,
/// v = v_ant - R_n_b (omega_nb_b x l_b), at the attitudes of their own ends (the
/// antenna's extra acceleration omega x (omega x l) in a turn is not a tilt).
struct InMotionWindow {
  Mat3 C_b0_b = Mat3::Identity();    ///< body at t to body at the window start
  Vec3 dv_b0_mps = Vec3::Zero();     ///< specific-force velocity increment in b0
  Vec3 first_omega_ib_b_radps = Vec3::Zero(), last_omega_ib_b_radps = Vec3::Zero();
  double dt_s = 0.0;
  void Add(const ins::ImuIncrement& inc) {
    dv_b0_mps += C_b0_b * inc.dv_b_mps;  // first order in the increment's rotation
    C_b0_b = C_b0_b * QuatFromRotationVector(inc.dtheta_b_rad).toRotationMatrix();
    if (inc.dt_s > 0) last_omega_ib_b_radps = inc.dtheta_b_rad / inc.dt_s;
    if (dt_s == 0.0) first_omega_ib_b_radps = last_omega_ib_b_radps;
    dt_s += inc.dt_s;
  }
  void Clear() { *this = InMotionWindow(); }
};

struct InMotionFix {
  Vec3 v_enu_mps = Vec3::Zero();  ///< GNSS (antenna) velocity
  double t_s = 0.0;               ///< its time
  double sigma_v_mps = 0.1;       ///< 1-sigma per axis of the velocity
};

struct InMotionAlignment {
  Quat q_n_b = Quat::Identity();  ///< body attitude at the end of the window
  Vec3 v_enu_mps = Vec3::Zero();  ///< IMU velocity at the end (lever arm removed)
  /// 1-sigma of the attitude error (E, N tilt; Up heading), rad: tilt from the
  /// specific-force error (accel bias prior, GNSS velocity noise over T, VRW),
  /// heading from the course (velocity noise over the speed) and the assumed
  /// sideslip.
  Vec3 att_sigma_rad = Vec3::Zero();
  /// Mean specific force over the window, n frame (m/s^2): R_n_b f_b = f_n
  /// holds for q_n_b rotated about f_n by any angle (the heading family).
  Vec3 f_n_mps2 = Vec3::Zero();
};

/// Errors when the window is too short, the speed too low for a course or the
/// specific force degenerate (|f| far from g would still work: the primary
/// vector is f itself; only |f| < 1 m/s^2, free fall, is refused).
Expected<InMotionAlignment> AlignInMotion(const earth::Ellipsoid& ell, const InMotionWindow& w,
                                          const InMotionFix& prev, const InMotionFix& cur, double lat_rad,
                                          double h_m, const Vec3& lever_arm_b_m, double accel_bias_sigma_mps2,
                                          double accel_vrw_mps_per_sqrt_s, double sideslip_sigma_rad,
                                          double min_speed_mps);

struct FineAlignConfig {
  /// Observation step Delta t_i of Eqs. (4), (6) (the paper: 1 Hz).
  double step_s = 1.0;
  Vec3 gyro_arw_rad_per_sqrt_s = Vec3::Constant(0.05 * kDegToRad / 60.0);
  Vec3 accel_vrw_mps_per_sqrt_s = Vec3::Constant(50e-6 * kStandardGravity_mps2);
  /// Prior 1-sigma of the residual drifts/biases (sensor frame = body here).
  Vec3 gyro_bias_sigma_radps = Vec3::Constant(0.2 * kDegPerHToRadPerS);
  Vec3 accel_bias_sigma_mps2 = Vec3::Constant(100.0 * kUgToMps2);
  /// Gauss-Markov alpha = 1/tau of drift and bias (Eq. 9); 0 = constant.
  Vec3 gyro_bias_alpha_per_s = Vec3::Zero();
  Vec3 accel_bias_alpha_per_s = Vec3::Zero();
  /// Prior attitude error of the coarse solution (E, N tilt; Up heading).
  Vec3 initial_att_sigma_rad = Vec3(0.1 * kDegToRad, 0.1 * kDegToRad, 2.0 * kDegToRad);
  /// Attitude random walk from disturbances at rest (engine, wind, people).
  double attitude_disturbance_rad_per_sqrt_s = 0.0;
  /// Observation noise beyond white sensor noise (vibration): added to R.
  double extra_rate_sigma_radps = 0.0;
  double extra_accel_sigma_mps2 = 0.0;
  bool IsValid(std::string* why = nullptr) const;
};

/// Fine alignment at rest: error state x = [phi_n (3) | db_g_b (3) | db_a_b (3)]
/// (truth minus estimate; R_n_b_true = Exp(phi) R_n_b_est), attitude held
/// fixed between observations (the vehicle does not move). Per step:
///   Eq. (4): z_w = (R_n_b sum dtheta_b - omega_ie_n dt)/dt = omega_ie_n x phi + R_n_b db_g + noise
///   Eq. (6): z_v = (R_n_b sum dv_b + g_n dt)/dt           =  f_n x phi     + R_n_b db_a + noise
/// (z_v is the velocity increment of the at-rest SINS over the step; Eq. (5)
/// is not used: with the attitude held and no position reckoned it carries
/// no information beyond Eq. (6); the replay can apply it through
/// EskfT::UpdateGeneric during a mechanized alignment). Closed loop: after
/// each update the attitude, drift and bias estimates absorb x.
class FineAlign {
 public:
  using Vec9 = Eigen::Matrix<double, 9, 1>;
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  static constexpr int kAtt = 0, kGyroBias = 3, kAccelBias = 6;

  FineAlign(const earth::Ellipsoid& ell, const FineAlignConfig& cfg);
  /// Start from a coarse attitude at a known position (the paper's PIA).
  Status Reset(const Quat& q_n_b_coarse, double lat_rad, double h_m);
  /// Feed one raw (calibrated, not drift-corrected) IMU increment; runs an
  /// update every step_s. Increments are corrected internally with the
  /// current drift/bias estimates.
  void Add(const ins::ImuIncrement& inc);

  [[nodiscard]] const Quat& q_n_b() const { return q_n_b_; }
  [[nodiscard]] const Vec3& gyro_bias_radps() const { return b_g_; }   ///< estimated drift, body
  [[nodiscard]] const Vec3& accel_bias_mps2() const { return b_a_; }   ///< estimated bias, body
  [[nodiscard]] const Mat9& P() const { return P_; }                   ///< covariance of x
  [[nodiscard]] int64_t steps() const { return steps_; }
  /// Sum of nu' S^-1 nu over all (6-dof) observations, for consistency checks.
  [[nodiscard]] double sum_d2() const { return sum_d2_; }

 private:
  void Step();

  earth::Ellipsoid ell_;
  FineAlignConfig cfg_;
  Quat q_n_b_ = Quat::Identity();
  Vec3 b_g_ = Vec3::Zero(), b_a_ = Vec3::Zero();
  Mat9 P_ = Mat9::Identity();
  Vec3 omega_ie_n_ = Vec3::Zero(), g_n_ = Vec3::Zero();
  Vec3 acc_dtheta_b_ = Vec3::Zero(), acc_dv_b_ = Vec3::Zero();
  double acc_dt_s_ = 0.0;
  int64_t steps_ = 0;
  double sum_d2_ = 0.0;
};

}  // namespace sinsid::align
