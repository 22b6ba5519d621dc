#pragma once
// Test-only reference mechanization: the equations of docs/mechanization.md
// sec. 3 written directly, with no performance shortcuts: radii, gravity,
// Earth and transport rate from sinsid::earth at every step, the wander angle
// from C_e_f, exact exp() via QuatFromRotationVector (sin/cos), quaternions
// normalized every step. Used to check that the optimized Mechanization::Update
// (first-order position model, truncated series, deferred renormalization,
// merged cross products) computes the same thing.
#include <cmath>

#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::ins::test {

class ReferenceMechanization {
 public:
  ReferenceMechanization(const earth::Ellipsoid& ell, IntegrationMethod m, NavFrame f)
      : ell_(ell), two_sample_(m == IntegrationMethod::kTwoSampleConingSculling), wander_(f.is_wander_azimuth()) {}

  void Reset(const NavState& s, double wander_angle_rad) {
    const Quat q_n_f(Eigen::AngleAxisd(wander_ ? wander_angle_rad : 0.0, Vec3::UnitZ()));
    q_e_f_ = (Quat(earth::R_e_n(s.lat_rad, s.lon_rad)) * q_n_f).normalized();
    q_f_b_ = (q_n_f.conjugate() * s.q_n_b).normalized();
    v_f_ = q_n_f.conjugate() * s.v_n_mps;
    h_m_ = s.h_m;
    has_prev_ = false;
  }

  void Update(const ImuIncrement& inc) {
    const double dt = inc.dt_s;
    const Vec3& dth = inc.dtheta_b_rad;
    const Vec3& dv = inc.dv_b_mps;
    const bool use_prev = two_sample_ && has_prev_ && std::abs(dt - dt_prev_) <= 0.01 * dt;
    const Terms e = TermsAt(v_f_);
    Terms mid = e;
    if (use_prev) {
      mid.omega_in_f = 1.5 * e.omega_in_f - 0.5 * prev_.omega_in_f;
      mid.a_f = 1.5 * e.a_f - 0.5 * prev_.a_f;
    }
    Vec3 phi_b = dth, dv_sf_b = dv;
    if (two_sample_) {
      dv_sf_b += 0.5 * dth.cross(dv);
      if (use_prev) {
        phi_b += dth_prev_.cross(dth) / 12.0;
        dv_sf_b += (dth_prev_.cross(dv) + dv_prev_.cross(dth)) / 12.0;
      }
    }
    const Vec3 zeta = mid.omega_in_f * dt;
    Vec3 dv_f = q_f_b_ * dv_sf_b;
    if (two_sample_) dv_f -= 0.5 * zeta.cross(dv_f);
    const Vec3 v_prev = v_f_;
    v_f_ += dv_f + mid.a_f * dt;
    q_f_b_ = (QuatFromRotationVector(-zeta) * q_f_b_ * QuatFromRotationVector(phi_b)).normalized();
    const Vec3 v_mid = 0.5 * (v_prev + v_f_);
    q_e_f_ = (q_e_f_ * QuatFromRotationVector(TermsAt(v_mid).omega_ef_f * dt)).normalized();
    h_m_ += v_mid.z() * dt;
    prev_ = e;
    dth_prev_ = dth;
    dv_prev_ = dv;
    dt_prev_ = dt;
    has_prev_ = true;
  }

  /// ENU output, converted as in Mechanization::state().
  [[nodiscard]] NavState State() const {
    const Mat3 C_e_f = q_e_f_.toRotationMatrix();
    NavState s;
    s.lat_rad = std::atan2(C_e_f(2, 2), std::hypot(C_e_f(0, 2), C_e_f(1, 2)));
    s.lon_rad = std::atan2(C_e_f(1, 2), C_e_f(0, 2));
    s.h_m = h_m_;
    const Mat3 R_n_f = earth::R_e_n(s.lat_rad, s.lon_rad).transpose() * C_e_f;
    const Quat q_n_f(Eigen::AngleAxisd(std::atan2(R_n_f(1, 0), R_n_f(0, 0)), Vec3::UnitZ()));
    s.q_n_b = (q_n_f * q_f_b_).normalized();
    s.v_n_mps = q_n_f * v_f_;
    return s;
  }

 private:
  struct Terms {
    Vec3 omega_in_f, a_f, omega_ef_f;
  };
  // Earth terms at the current position for velocity v_f (earth.hpp formulas).
  [[nodiscard]] Terms TermsAt(const Vec3& v_f) const {
    const Mat3 C_e_f = q_e_f_.toRotationMatrix();
    const double lat = std::atan2(C_e_f(2, 2), std::hypot(C_e_f(0, 2), C_e_f(1, 2)));
    const double lon = std::atan2(C_e_f(1, 2), C_e_f(0, 2));
    const Mat3 R_n_f = earth::R_e_n(lat, lon).transpose() * C_e_f;  // Rz(alpha)
    const Vec3 v_n = R_n_f * v_f;
    Vec3 rho_n = earth::TransportRate_n(ell_, lat, h_m_, v_n);
    if (wander_) rho_n.z() = 0.0;  // the wander frame does not follow North
    Terms t;
    t.omega_ef_f = R_n_f.transpose() * rho_n;
    const Vec3 omega_ie_f = R_n_f.transpose() * earth::EarthRate_n(ell_, lat);
    t.omega_in_f = omega_ie_f + t.omega_ef_f;
    t.a_f = R_n_f.transpose() * earth::Gravity_n(ell_, lat, h_m_) - (2.0 * omega_ie_f + t.omega_ef_f).cross(v_f);
    return t;
  }

  earth::Ellipsoid ell_;
  bool two_sample_, wander_;
  Quat q_e_f_ = Quat::Identity(), q_f_b_ = Quat::Identity();
  Vec3 v_f_ = Vec3::Zero();
  double h_m_ = 0.0;
  Terms prev_{};
  Vec3 dth_prev_ = Vec3::Zero(), dv_prev_ = Vec3::Zero();
  double dt_prev_ = 0.0;
  bool has_prev_ = false;
};

}  // namespace sinsid::ins::test
