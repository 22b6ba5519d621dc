// Strapdown mechanization, docs/mechanization.md sections 2-4.
#include "sinsid/ins/mechanization.hpp"

#include <cmath>

namespace sinsid::ins {
namespace {

// q = exp(phi/2) as a unit quaternion. Below 0.02 rad a Taylor series of
// cos(a/2) and sin(a/2)/a is exact to double precision (next term < 3e-21),
// which avoids trigonometric calls at every sample.
inline Quat ExpQ(const Vec3& phi) {
  const double a2 = phi.squaredNorm();
  double w, k;
  if (a2 < 4e-4) {
    w = 1.0 - a2 * (1.0 / 8.0 - a2 * (1.0 / 384.0 - a2 * (1.0 / 46080.0)));
    k = 0.5 - a2 * (1.0 / 48.0 - a2 * (1.0 / 3840.0 - a2 * (1.0 / 645120.0)));
  } else {
    const double a = std::sqrt(a2);
    w = std::cos(0.5 * a);
    k = std::sin(0.5 * a) / a;
  }
  return Quat(w, k * phi.x(), k * phi.y(), k * phi.z());
}

// Renormalize a quaternion that is unit to first order: q (3 - |q|^2)/2 is
// one Newton step of 1/sqrt, exact to O((|q|^2-1)^2) without a square root.
inline void Renormalize(Quat& q) { q.coeffs() *= 0.5 * (3.0 - q.squaredNorm()); }

}  // namespace

Mechanization::Mechanization(const earth::Ellipsoid& ellipsoid, IntegrationMethod method, NavFrame frame)
    : ell_(ellipsoid), gravity_(earth::ComputeNormalGravityConstants(ellipsoid)), method_(method), frame_(frame) {}

void Mechanization::Reset(const NavState& s, double wander_angle_rad) {
  const double alpha = frame_.is_wander_azimuth() ? wander_angle_rad : 0.0;
  const Quat q_n_f(Eigen::AngleAxisd(alpha, Vec3::UnitZ()));
  t_ns_ = s.t_ns;
  q_e_f_ = Quat(earth::R_e_n(s.lat_rad, s.lon_rad)) * q_n_f;
  q_e_f_.normalize();
  q_f_b_ = (q_n_f.conjugate() * s.q_n_b).normalized();
  v_f_ = q_n_f.conjugate() * s.v_n_mps;
  h_m_ = s.h_m;
  dtheta_prev_b_.setZero();
  dv_prev_b_.setZero();
  dt_prev_s_ = 0.0;
  has_prev_ = false;
  out_valid_ = false;
}

Mechanization::Local Mechanization::LocalAt() const {
  // Only the Up column (col 2), the third row and, for the wander frame, the
  // x column of C_e_f are needed: formed from the quaternion directly.
  const double w = q_e_f_.w(), x = q_e_f_.x(), y = q_e_f_.y(), z = q_e_f_.z();
  const double ux = 2.0 * (x * z + w * y), uy = 2.0 * (y * z - w * x), uz = 1.0 - 2.0 * (x * x + y * y);
  Local l;
  l.sin_lat = uz;
  l.cos_lat = std::sqrt(ux * ux + uy * uy);
  // omega_ie_f = C_f_e (0, 0, omega) = omega * (row 2 of C_e_f)^T.
  l.omega_ie_f = ell_.omega_ie_radps * Vec3(2.0 * (x * z - w * y), 2.0 * (y * z + w * x), uz);
  if (frame_.is_wander_azimuth() && l.cos_lat > 1e-12) {
    // x_w = cos(alpha) East + sin(alpha) North; East = z_e x Up / cos(lat).
    const double x0 = 1.0 - 2.0 * (y * y + z * z), x1 = 2.0 * (x * y + w * z), x2 = 2.0 * (x * z - w * y);
    const double inv_cl = 1.0 / l.cos_lat;
    l.cos_alpha = (-uy * x0 + ux * x1) * inv_cl;
    l.sin_alpha = -uz * (ux * x0 + uy * x1) * inv_cl + l.cos_lat * x2;
  } else {
    l.cos_alpha = 1.0;  // ENU, or at the pole where R_M = R_N and alpha does not matter
    l.sin_alpha = 0.0;
  }
  // W = sqrt(1 - e^2 sin^2): R_N = a/W, R_M = a(1 - e^2)/W^3 (earth.hpp).
  const double W = std::sqrt(1.0 - ell_.e2 * l.sin_lat * l.sin_lat);
  const double W3 = W * W * W;
  l.inv_RN_h = W / (ell_.a_m + h_m_ * W);
  l.inv_RM_h = W3 / (ell_.a_m * (1.0 - ell_.e2) + h_m_ * W3);
  l.inv_W = 1.0 / W;
  return l;
}

Vec3 Mechanization::TransportRate_f(const Local& l, const Vec3& v_f) const {
  // Horizontal transport rate in ENU (earth.hpp), rotated into f by alpha:
  // v_n = R_n_f v_f, omega_ef_f = R_f_n omega_en_n (horizontal part).
  const double c = l.cos_alpha, s = l.sin_alpha;
  const double vE = c * v_f.x() - s * v_f.y();
  const double vN = s * v_f.x() + c * v_f.y();
  const double wE = -vN * l.inv_RM_h;
  const double wN = vE * l.inv_RN_h;
  // ENU keeps its azimuth: rho_U = V_E tan(lat)/(R_N + h); wander azimuth: 0.
  const double wU = frame_.is_wander_azimuth() ? 0.0 : vE * l.sin_lat / l.cos_lat * l.inv_RN_h;
  return Vec3(c * wE + s * wN, -s * wE + c * wN, wU);
}

void Mechanization::Update(const ImuIncrement& inc) {
  const double dt = inc.dt_s;
  const Vec3& dth = inc.dtheta_b_rad;
  const Vec3& dv = inc.dv_b_mps;
  const bool two_sample = method_ == IntegrationMethod::kTwoSampleConingSculling;
  const bool use_prev = two_sample && has_prev_ && std::abs(dt - dt_prev_s_) <= 0.01 * dt;

  // Earth terms at epoch k-1; for the two-sample method extrapolated to the
  // interval midpoint: X(k-1/2) = 1.5 X(k-1) - 0.5 X(k-2).
  const Local l = LocalAt();
  EarthTerms e;
  const Vec3 omega_ef_f = TransportRate_f(l, v_f_);
  e.omega_in_f = l.omega_ie_f + omega_ef_f;
  // Somigliana + free-air correction (earth.cpp), reusing 1/W from LocalAt.
  const double s2 = l.sin_lat * l.sin_lat;
  const double g = gravity_.gamma_e_mps2 * (1.0 + gravity_.k * s2) * l.inv_W *
                   (1.0 - 2.0 / gravity_.a_m * (1.0 + gravity_.f + gravity_.m - 2.0 * gravity_.f * s2) * h_m_ +
                    3.0 / (gravity_.a_m * gravity_.a_m) * h_m_ * h_m_);
  e.a_f = Vec3(0.0, 0.0, -g) -
          (2.0 * l.omega_ie_f + omega_ef_f).cross(v_f_);
  EarthTerms mid = e;
  if (use_prev) {
    mid.omega_in_f = 1.5 * e.omega_in_f - 0.5 * earth_prev_.omega_in_f;
    mid.a_f = 1.5 * e.a_f - 0.5 * earth_prev_.a_f;
  }

  // Body rotation vector and specific-force velocity increment in b(k-1).
  Vec3 phi_b = dth;
  Vec3 dv_sf_b = dv;
  if (two_sample) {
    dv_sf_b += 0.5 * dth.cross(dv);  // rotation compensation
    if (use_prev) {
      phi_b += dtheta_prev_b_.cross(dth) * (1.0 / 12.0);                                  // coning
      dv_sf_b += (dtheta_prev_b_.cross(dv) + dv_prev_b_.cross(dth)) * (1.0 / 12.0);        // sculling
    }
  }

  // Velocity: dv_f = (I - 0.5 [zeta x]) R_f_b(k-1) dv_sf_b + a_f dt, zeta = omega_in_f dt.
  const Vec3 zeta = mid.omega_in_f * dt;
  Vec3 dv_f = q_f_b_ * dv_sf_b;
  if (two_sample) dv_f -= 0.5 * zeta.cross(dv_f);
  const Vec3 v_prev = v_f_;
  v_f_ += dv_f + mid.a_f * dt;

  // Attitude: q_f_b(k) = exp(-zeta) q_f_b(k-1) exp(phi_b).
  q_f_b_ = ExpQ(-zeta) * q_f_b_ * ExpQ(phi_b);
  Renormalize(q_f_b_);

  // Position: f rotates w.r.t. e at omega_ef_f(v mid); dC_e_f/dt = C_e_f [omega_ef_f x].
  const Vec3 v_mid = 0.5 * (v_prev + v_f_);
  q_e_f_ = q_e_f_ * ExpQ(TransportRate_f(l, v_mid) * dt);
  Renormalize(q_e_f_);
  h_m_ += v_mid.z() * dt;

  t_ns_ = inc.t_ns;
  earth_prev_ = e;
  dtheta_prev_b_ = dth;
  dv_prev_b_ = dv;
  dt_prev_s_ = dt;
  has_prev_ = true;
  out_valid_ = false;
}

const NavState& Mechanization::state() const {
  if (out_valid_) return out_;
  const Mat3 C_e_f = q_e_f_.toRotationMatrix();
  const Vec3 up = C_e_f.col(2);
  out_.t_ns = t_ns_;
  out_.lat_rad = std::atan2(up.z(), std::hypot(up.x(), up.y()));
  out_.lon_rad = std::atan2(up.y(), up.x());
  out_.h_m = h_m_;
  // alpha from R_n_f = R_n_e C_e_f (rotation about Up).
  const Mat3 R_n_f = earth::R_e_n(out_.lat_rad, out_.lon_rad).transpose() * C_e_f;
  out_alpha_rad_ = std::atan2(R_n_f(1, 0), R_n_f(0, 0));
  const Quat q_n_f(Eigen::AngleAxisd(out_alpha_rad_, Vec3::UnitZ()));
  out_.q_n_b = (q_n_f * q_f_b_).normalized();
  out_.v_n_mps = q_n_f * v_f_;
  out_valid_ = true;
  return out_;
}

double Mechanization::wander_angle_rad() const {
  (void)state();
  return out_alpha_rad_;
}

}  // namespace sinsid::ins
