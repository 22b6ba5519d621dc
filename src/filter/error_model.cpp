// Error dynamics and GNSS Jacobians; derivation in docs/error-state.md.
#include "sinsid/filter/error_model.hpp"

#include <cmath>

namespace sinsid::filter {

Eigen::Matrix<double, 9, 9> NavErrorF(const earth::Ellipsoid& ell, const NominalInputs& nom) {
  using M9 = Eigen::Matrix<double, 9, 9>;
  const double L = nom.lat_rad, h = nom.h_m;
  const earth::Radii radii = earth::RadiiOfCurvature(ell, L);
  const double rm = radii.R_meridian_m + h;       // R_M + h
  const double rn = radii.R_prime_vertical_m + h; // R_N + h
  const double sL = std::sin(L), cL = std::cos(L), tL = sL / cL;
  const double W = ell.omega_ie_radps;
  const double vE = nom.v_n_mps.x(), vN = nom.v_n_mps.y(), vU = nom.v_n_mps.z();
  const Vec3 w_ie(0.0, W * cL, W * sL);
  const Vec3 w_en(-vN / rm, vE / rn, vE * tL / rn);
  const Vec3 w_in = w_ie + w_en;

  // Perturbations of the rates (docs/error-state.md 2.2), dlat = dr_N / (R_M+h), dh = dr_U.
  Mat3 Wie_r = Mat3::Zero();  // d(omega_ie_n)/d(dr)
  Wie_r(1, 1) = -W * sL / rm;
  Wie_r(2, 1) = W * cL / rm;
  Mat3 Wen_r = Mat3::Zero();  // d(omega_en_n)/d(dr)
  Wen_r(0, 2) = vN / (rm * rm);
  Wen_r(1, 2) = -vE / (rn * rn);
  Wen_r(2, 1) = vE / (cL * cL * rn * rm);
  Wen_r(2, 2) = -vE * tL / (rn * rn);
  Mat3 Wen_v = Mat3::Zero();  // d(omega_en_n)/d(dv)
  Wen_v(0, 1) = -1.0 / rm;
  Wen_v(1, 0) = 1.0 / rn;
  Wen_v(2, 0) = tL / rn;

  M9 F = M9::Zero();
  // Position (ENU metres): d(dr)/dt = dv + F_rr dr.
  Mat3 Frr = Mat3::Zero();
  Frr(0, 0) = vU / rn - vN * tL / rm;
  Frr(0, 1) = vE * tL / rm;
  Frr(0, 2) = -vE / rn;
  Frr(1, 1) = vU / rm;
  Frr(1, 2) = -vN / rm;
  F.block<3, 3>(0, 0) = Frr;
  F.block<3, 3>(0, 3) = Mat3::Identity();
  // Velocity: d(dv)/dt = -[f_n x] phi - (2w_ie + w_en) x dv + v x (2 dw_ie + dw_en) + dg - R_n_s e_a.
  const Mat3 Sv = Skew(nom.v_n_mps);
  Mat3 Fvr = Sv * (2.0 * Wie_r + Wen_r);
  const double g = earth::NormalGravity_mps2(ell, L, h);
  // Normal gravity g_U = -gamma(lat, h): free-air gradient d(-gamma)/dh ~ 2 gamma / R and the
  // latitude term of Somigliana gamma ~ gamma_e (1 + k s^2)/sqrt(1 - e^2 s^2):
  // d(gamma)/d(lat) ~ gamma (2 k s c / (1 + k s^2) + e^2 s c / (1 - e^2 s^2)).
  Fvr(2, 2) += 2.0 * g / (std::sqrt(radii.R_meridian_m * radii.R_prime_vertical_m) + h);
  const double k = earth::ComputeNormalGravityConstants(ell).k;
  const double dgamma_dlat = g * (2.0 * k * sL * cL / (1.0 + k * sL * sL) + ell.e2 * sL * cL / (1.0 - ell.e2 * sL * sL));
  Fvr(2, 1) += -dgamma_dlat / rm;
  F.block<3, 3>(3, 0) = Fvr;
  F.block<3, 3>(3, 3) = -Skew(2.0 * w_ie + w_en) + Sv * Wen_v;
  F.block<3, 3>(3, 6) = -Skew(nom.f_n_mps2);
  // Attitude: d(phi)/dt = -w_in x phi - dw_in - R_n_s e_g.
  F.block<3, 3>(6, 0) = -(Wie_r + Wen_r);
  F.block<3, 3>(6, 3) = -Wen_v;
  F.block<3, 3>(6, 6) = -Skew(w_in);
  return F;
}

Eigen::Matrix<double, 3, 12> TriadErrorSensitivity(const Vec3& x_s) {
  Eigen::Matrix<double, 3, 12> S = Eigen::Matrix<double, 3, 12>::Zero();
  S.block<3, 3>(0, 0) = Mat3::Identity();
  S.block<3, 3>(0, 3) = x_s.asDiagonal();
  for (int k = 0; k < 6; ++k) S(kMisalignmentRow[k], 6 + k) = x_s(kMisalignmentCol[k]);
  return S;
}

template <int N>
Eigen::Matrix<double, N, N> ContinuousF(const earth::Ellipsoid& ell, const NominalInputs& nom,
                                        const Mat3& R_b_s,
                                        const Eigen::Matrix<double, N - 9, 1>& alpha_sensor) {
  using L = StateLayout<N>;
  Eigen::Matrix<double, N, N> F = Eigen::Matrix<double, N, N>::Zero();
  F.template topLeftCorner<9, 9>() = NavErrorF(ell, nom);
  const Mat3 R_n_s = nom.R_n_b * R_b_s;
  const Eigen::Matrix<double, 3, 12> Sg = TriadErrorSensitivity(R_b_s.transpose() * nom.omega_ib_b_radps);
  const Eigen::Matrix<double, 3, 12> Sa = TriadErrorSensitivity(R_b_s.transpose() * nom.f_b_mps2);
  F.template block<3, 3>(L::kAtt, L::kGyroBias) = -R_n_s;
  F.template block<3, 3>(L::kVel, L::kAccelBias) = -R_n_s;
  if constexpr (L::kHasScale) {
    F.template block<3, 3>(L::kAtt, L::kGyroScale) = -R_n_s * Sg.template block<3, 3>(0, 3);
    F.template block<3, 3>(L::kVel, L::kAccelScale) = -R_n_s * Sa.template block<3, 3>(0, 3);
  }
  if constexpr (L::kHasMisalignment) {
    F.template block<3, 6>(L::kAtt, L::kGyroMisalignment) = -R_n_s * Sg.template block<3, 6>(0, 6);
    F.template block<3, 6>(L::kVel, L::kAccelMisalignment) = -R_n_s * Sa.template block<3, 6>(0, 6);
  }
  for (int i = 9; i < N; ++i) {
    if constexpr (L::kHasLeverArm) {
      if (i >= L::kLeverArm) continue;  // random constant
    }
    F(i, i) = -alpha_sensor(i - 9);  // Eq. (9)
  }
  return F;
}

template Eigen::Matrix<double, 15, 15> ContinuousF<15>(const earth::Ellipsoid&, const NominalInputs&, const Mat3&,
                                                       const Eigen::Matrix<double, 6, 1>&);
template Eigen::Matrix<double, 21, 21> ContinuousF<21>(const earth::Ellipsoid&, const NominalInputs&, const Mat3&,
                                                       const Eigen::Matrix<double, 12, 1>&);
template Eigen::Matrix<double, 33, 33> ContinuousF<33>(const earth::Ellipsoid&, const NominalInputs&, const Mat3&,
                                                       const Eigen::Matrix<double, 24, 1>&);
template Eigen::Matrix<double, 36, 36> ContinuousF<36>(const earth::Ellipsoid&, const NominalInputs&, const Mat3&,
                                                       const Eigen::Matrix<double, 27, 1>&);

GnssPositionModel MakeGnssPositionModel(const Mat3& R_n_b, const Vec3& lever_arm_b_m) {
  GnssPositionModel m;
  m.predicted_offset_n_m = R_n_b * lever_arm_b_m;
  m.H_att = -Skew(m.predicted_offset_n_m);
  m.H_lever = R_n_b;
  return m;
}

GnssVelocityModel MakeGnssVelocityModel(const Mat3& R_n_b, const Mat3& R_b_s, const Vec3& lever_arm_b_m,
                                        const Vec3& omega_ib_b_radps, const Vec3& omega_ie_n_radps) {
  GnssVelocityModel m;
  const Vec3 l_n = R_n_b * lever_arm_b_m;
  const Vec3 rot_n = R_n_b * omega_ib_b_radps.cross(lever_arm_b_m);
  m.predicted_lever_velocity_n_mps = rot_n - omega_ie_n_radps.cross(l_n);
  m.H_att = -Skew(rot_n) + Skew(omega_ie_n_radps) * Skew(l_n);
  m.H_gyro_rate = R_n_b * Skew(lever_arm_b_m) * R_b_s;
  m.H_lever = R_n_b * Skew(omega_ib_b_radps) - Skew(omega_ie_n_radps) * R_n_b;
  return m;
}

}  // namespace sinsid::filter
