#pragma once
// Index layout of the error state x (docs/error-state.md section 1).
//
//   x = [ dr_n (3) | dv_n (3) | phi_n (3) | db_g_s (3) | db_a_s (3)      base 15
//       | dk_g_s (3) | dk_a_s (3)                                        +6 scale factors  -> 21
//       | dm_g_s (6) | dm_a_s (6)                                        +12 misalignments -> 33
//       | dl_b (3) ]                                                     +3 lever arm      -> 36
//
// Every component is "truth minus estimate" (x = X_true - X_est), so the
// closed-loop feedback adds it: dr_n are ENU metres, dv_n ENU m/s, phi_n the
// attitude error with R_n_b_true = Exp(phi_n) * R_n_b_est ~ (I + [phi_n x]) R_n_b_est.
// Sensor-error states are resolved in the IMU sensor frame s (= b when the
// mounting q_b_s is the identity) and are the residual triad model of
// sensor/calibration.hpp applied to already compensated data.
namespace sinsid::filter {

template <int N>
struct StateLayout {
  static_assert(N == 15 || N == 21 || N == 33 || N == 36,
                "supported error-state sizes: 15, 21 (+scale), 33 (+misalignment), 36 (+lever arm)");
  static constexpr int kSize = N;
  static constexpr int kNav = 9;          ///< dr, dv, phi
  static constexpr int kSensor = N - 9;   ///< every state after phi
  static constexpr int kPos = 0;          ///< dr_n: E, N, U (m)
  static constexpr int kVel = 3;          ///< dv_n: E, N, U (m/s)
  static constexpr int kAtt = 6;          ///< phi_n (rad)
  static constexpr int kGyroBias = 9;     ///< db_g_s (rad/s), Gauss-Markov Eq. (9)
  static constexpr int kAccelBias = 12;   ///< db_a_s (m/s^2), Gauss-Markov Eq. (9)
  static constexpr bool kHasScale = N >= 21;
  static constexpr bool kHasMisalignment = N >= 33;
  static constexpr bool kHasLeverArm = N == 36;
  static constexpr int kGyroScale = kHasScale ? 15 : -1;        ///< dk_g_s (dimensionless)
  static constexpr int kAccelScale = kHasScale ? 18 : -1;       ///< dk_a_s
  /// Off-diagonal misalignments M(i,j), order (0,1) (0,2) (1,0) (1,2) (2,0) (2,1) (rad).
  static constexpr int kGyroMisalignment = kHasMisalignment ? 21 : -1;
  static constexpr int kAccelMisalignment = kHasMisalignment ? 27 : -1;
  static constexpr int kLeverArm = kHasLeverArm ? 33 : -1;      ///< dl_b (m)
};

/// Row i, column j of the k-th misalignment state (k = 0..5), order above.
inline constexpr int kMisalignmentRow[6] = {0, 0, 1, 1, 2, 2};
inline constexpr int kMisalignmentCol[6] = {1, 2, 0, 2, 0, 1};

}  // namespace sinsid::filter
