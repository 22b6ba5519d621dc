#pragma once
// ============================================================================
// sinsid frame, rotation and unit conventions (stated once, pinned by
// tests/core/test_conventions.cpp).
//
// Frames
//   i  inertial (ECI), e  Earth-fixed (ECEF, WGS-84 unless stated),
//   n  navigation frame: local level East-North-Up (the paper's oENH).
//      The wander-azimuth frame (the paper's q1 frame "free in azimuth") is
//      w; R_n_w is a rotation about Up by the wander angle alpha_w.
//   b  body frame: Forward-Right-Down (aerospace; KF-GINS, gnss-ins-sim and
//      comma2k19 use it too). The IMU sensor frame s is related to b by the
//      drive's mounting rotation R_b_s (DriveMetadata::q_b_s).
//
// Names: target frame first, so adjacent indices cancel:
//   R_n_b * v_b = v_n,   R_n_e * R_e_b = R_n_b,   omega_ib_b = rate of b
//   w.r.t. i, resolved in b.   f_b = specific force in b.
//
// Quaternions: Hamilton (i*j = k), Eigen::Quaterniond. Eigen stores
//   coefficients (x, y, z, w) but its constructor takes (w, x, y, z); all our
//   files and JSON write quaternions scalar first [w, x, y, z].
//   q_n_b rotates a vector from b to n: v_n = q_n_b * v_b (active rotation).
//
// Euler angles (output and scenario input): aerospace Z-Y-X with respect to
//   the local NED frame: R_ned_b = Rz(heading) * Ry(pitch) * Rx(roll);
//   heading is true heading, clockwise from North; pitch positive nose up;
//   roll positive right wing down. R_n_b = R_enu_ned * R_ned_b.
//
// Velocity in outputs: V_E, V_N, V_U (ENU). Position: geodetic latitude,
//   longitude (rad inside, deg in files), ellipsoidal height h (m).
//
// Units: SI inside (rad, rad/s, m/s^2, s). Human units only at the edges
//   with the unit in the key (deg_per_h, ug, ppm, arcsec).
// ============================================================================
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sinsid {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;
inline constexpr double kArcsecToRad = kDegToRad / 3600.0;
inline constexpr double kDegPerHToRadPerS = kDegToRad / 3600.0;
/// Standard gravity for unit conversions (g, ug); not the local gravity.
inline constexpr double kStandardGravity_mps2 = 9.80665;
inline constexpr double kUgToMps2 = 1e-6 * kStandardGravity_mps2;

/// Skew-symmetric (cross-product) matrix: Skew(a) * b = a x b.
inline Mat3 Skew(const Vec3& a) {
  Mat3 m;
  m << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return m;
}

/// R_enu_ned (= R_ned_enu): swaps N/E, flips the vertical.
inline Mat3 R_enu_ned() {
  Mat3 m;
  m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return m;
}

/// Attitude as aerospace Euler angles w.r.t. NED (rad).
struct EulerAngles {
  double heading_rad = 0.0;  ///< true heading, clockwise from North
  double pitch_rad = 0.0;    ///< nose up positive
  double roll_rad = 0.0;     ///< right wing down positive
};

/// R_n_b (n = ENU, b = FRD) from Euler angles.
Mat3 R_n_b_FromEuler(const EulerAngles& e);
/// Euler angles from R_n_b (n = ENU, b = FRD); heading in [0, 2*pi).
EulerAngles EulerFrom_R_n_b(const Mat3& R_n_b);

/// Rotation vector -> quaternion (exact, small-angle safe): q = exp(phi/2).
Quat QuatFromRotationVector(const Vec3& phi_rad);
/// Quaternion -> rotation vector (log map), |result| <= pi.
Vec3 RotationVectorFromQuat(const Quat& q);

}  // namespace sinsid
