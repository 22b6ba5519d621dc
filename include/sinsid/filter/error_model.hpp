#pragma once
// Continuous-time error dynamics dx/dt = F x + G w and GNSS measurement
// Jacobians (docs/error-state.md sections 2-4). Exposed for the filter, the
// alignment, the identification code and the numerical-derivative tests.
#include <Eigen/Core>

#include "sinsid/core/conventions.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/filter/state_layout.hpp"

namespace sinsid::filter {

/// Nominal (estimated) quantities the linearization needs, averaged over the
/// covariance interval by the filter.
struct NominalInputs {
  double lat_rad = 0.0;
  double h_m = 0.0;
  Vec3 v_n_mps = Vec3::Zero();          ///< V_E, V_N, V_U
  Mat3 R_n_b = Mat3::Identity();        ///< body (FRD) -> n (ENU)
  Vec3 f_b_mps2 = Vec3::Zero();         ///< compensated specific force, body (scale/misalignment terms)
  Vec3 f_n_mps2 = Vec3::Zero();         ///< mean of R_n_b f_b over the interval (tilt coupling -[f_n x])
  Vec3 omega_ib_b_radps = Vec3::Zero(); ///< compensated angular rate, body
};

/// The 9x9 navigation block F_nn = d(d[dr dv phi]/dt)/d[dr dv phi]
/// (Titterton & Weston 12.2, Groves 14.2, ENU phi-model, x = truth - estimate).
Eigen::Matrix<double, 9, 9> NavErrorF(const earth::Ellipsoid& ell, const NominalInputs& nom);

/// Sensitivity of the angular-rate error (compensated minus true, s frame) to
/// the gyro states [db (3) | dk (3) | dm (6)]: e = db + diag(w) dk + Mw(w) dm.
Eigen::Matrix<double, 3, 12> TriadErrorSensitivity(const Vec3& x_s);

/// Full F (N x N) for a layout; alpha_sensor holds the Gauss-Markov alpha of
/// every sensor state (index i - 9 for state i; lever arm alpha is ignored).
template <int N>
Eigen::Matrix<double, N, N> ContinuousF(const earth::Ellipsoid& ell, const NominalInputs& nom,
                                        const Mat3& R_b_s,
                                        const Eigen::Matrix<double, N - 9, 1>& alpha_sensor);

/// GNSS position observation, Eq. (7) (sign: GNSS minus INS, in ENU metres):
///   nu = M (p_gnss - p_ins) - R_n_b l_b,  M = diag((R_N+h) cos lat, R_M+h, 1) on (dlon, dlat, dh)
///   H: dr -> I, phi -> -[(R_n_b l_b) x], dl_b -> R_n_b.
struct GnssPositionModel {
  Vec3 predicted_offset_n_m;  ///< R_n_b l_b
  Mat3 H_att;                 ///< -[(R_n_b l_b) x]
  Mat3 H_lever;               ///< R_n_b
};
GnssPositionModel MakeGnssPositionModel(const Mat3& R_n_b, const Vec3& lever_arm_b_m);

/// GNSS velocity observation, Eq. (8) (GNSS minus INS at the antenna):
///   v_ant = v_n + R_n_b (omega_ib_b x l_b) - omega_ie_n x (R_n_b l_b)
///   H: dv -> I, phi -> -[(R_n_b (omega_ib_b x l_b)) x] + [omega_ie_n x][(R_n_b l_b) x],
///      gyro states -> R_n_b [l_b x] R_b_s S_g,
///      dl_b -> R_n_b [omega_ib_b x] - [omega_ie_n x] R_n_b (dr terms neglected: ~v/R).
struct GnssVelocityModel {
  Vec3 predicted_lever_velocity_n_mps;  ///< v_ant - v_n
  Mat3 H_att;
  Mat3 H_gyro_rate;  ///< d(nu)/d(e_g_s): multiply by TriadErrorSensitivity columns
  Mat3 H_lever;
};
GnssVelocityModel MakeGnssVelocityModel(const Mat3& R_n_b, const Mat3& R_b_s, const Vec3& lever_arm_b_m,
                                        const Vec3& omega_ib_b_radps, const Vec3& omega_ie_n_radps);

}  // namespace sinsid::filter
