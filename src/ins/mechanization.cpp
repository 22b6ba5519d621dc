// Strapdown mechanization, docs/mechanization.md sections 2-5.
#include "sinsid/ins/mechanization.hpp"

#include <cmath>

namespace sinsid::ins {
namespace {

// Quaternions are renormalized every kRenormalizeEvery steps (docs sec. 3.2):
// each step changes |q|^2 by a few ulp, so |q|^2 - 1 stays below ~1e-14.
constexpr int kRenormalizeEvery = 16;

// Hot-loop vector types (docs sec. 5): plain scalar triples and quaternions.
// With Eigen 3-vector expressions GCC mixes packet and scalar accesses to the
// same temporaries, and the failed store-to-load forwarding costs more than
// the arithmetic; these keep every intermediate in registers.
struct V3 {
  double x, y, z;
};
inline V3 operator+(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(double s, const V3& a) { return {s * a.x, s * a.y, s * a.z}; }
inline V3 Cross(const V3& a, const V3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline V3 ToV3(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
inline Vec3 ToVec3(const V3& v) { return Vec3(v.x, v.y, v.z); }

struct Q4 {  ///< Hamilton quaternion, scalar first
  double w, x, y, z;
};
inline Q4 Mul(const Q4& a, const Q4& b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z, a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x, a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
inline Q4 Conj(const Q4& q) { return {q.w, -q.x, -q.y, -q.z}; }
// q v q^*: with u = vec(q), t = 2 u x v: v + w t + u x t.
inline V3 Rotate(const Q4& q, const V3& v) {
  const V3 u{q.x, q.y, q.z};
  const V3 t = 2.0 * Cross(u, v);
  return v + q.w * t + Cross(u, t);
}
inline Q4 ToQ4(const Quat& q) { return {q.w(), q.x(), q.y(), q.z()}; }
inline Quat ToQuat(const Q4& q) { return Quat(q.w, q.x, q.y, q.z); }

// q = exp(u) = [cos|u|, sin|u| u/|u|] for the half rotation vector u = phi/2.
// Truncated Taylor series of cos b and sin(b)/b, b = |u|, each used only where
// the first omitted term is below 2.5e-17, i.e. exact in double precision
// (docs sec. 3.2); sin/cos only above |phi| = 0.063 rad.
inline Q4 ExpHalf(const V3& u) {
  const double b2 = u.x * u.x + u.y * u.y + u.z * u.z;
  double w, k;
  if (b2 < 2.5e-8) {         // |phi| < 3.2e-4 rad: omitted b^4/24 < 2.6e-17
    w = 1.0 - 0.5 * b2;
    k = 1.0 - b2 * (1.0 / 6.0);
  } else if (b2 < 2.5e-5) {  // |phi| < 0.01 rad: omitted b^6/720 < 2.2e-17
    w = 1.0 - b2 * (0.5 - b2 * (1.0 / 24.0));
    k = 1.0 - b2 * (1.0 / 6.0 - b2 * (1.0 / 120.0));
  } else if (b2 < 1e-3) {    // |phi| < 0.063 rad: omitted b^8/40320 < 2.5e-17
    w = 1.0 - b2 * (0.5 - b2 * (1.0 / 24.0 - b2 * (1.0 / 720.0)));
    k = 1.0 - b2 * (1.0 / 6.0 - b2 * (1.0 / 120.0 - b2 * (1.0 / 5040.0)));
  } else {
    const double b = std::sqrt(b2);
    w = std::cos(b);
    k = std::sin(b) / b;
  }
  return {w, k * u.x, k * u.y, k * u.z};
}

// Renormalize a quaternion that is unit to first order: q (3 - |q|^2)/2 is
// one Newton step of 1/sqrt, exact to O((|q|^2-1)^2) without a square root.
// Scalar form: the members were written by scalar stores (store forwarding).
inline void Renormalize(Quat& q) {
  const double s = 0.5 * (3.0 - (q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z()));
  q = Quat(s * q.w(), s * q.x(), s * q.y(), s * q.z());
}

}  // namespace

namespace internal {

EarthConstants MakeEarthConstants(const earth::Ellipsoid& ell) {
  const earth::NormalGravityConstants g = earth::ComputeNormalGravityConstants(ell);
  EarthConstants c;
  c.a_m = ell.a_m;
  c.e2 = ell.e2;
  c.b_m = ell.a_m * (1.0 - ell.e2);
  c.a_e2_m = ell.a_m * ell.e2;
  c.omega_ie_radps = ell.omega_ie_radps;
  // Somigliana + second-order free-air correction (earth.cpp, Groves 2.140):
  // g = gamma_e (1 + k s^2)/W (1 - h1 h + h2 s^2 h + h3 h^2).
  c.gamma_e_mps2 = g.gamma_e_mps2;
  c.gamma_e_k_mps2 = g.gamma_e_mps2 * g.k;
  c.h1_pm = 2.0 / g.a_m * (1.0 + g.f + g.m);
  c.h2_pm = 4.0 * g.f / g.a_m;
  c.h3_pm2 = 3.0 / (g.a_m * g.a_m);
  return c;
}

PositionModel BuildPositionModel(const EarthConstants& c, double s, double h, NavFrame frame) {
  // Derivatives w.r.t. s = sin(lat) and h (docs sec. 3.1). W = sqrt(1 - e^2 s^2),
  // R_N = a/W, R_M = b/W^3, dR_N/ds = a e^2 s/W^3, dR_M/ds = 3 b e^2 s/W^5.
  const double iW = 1.0 / std::sqrt(1.0 - c.e2 * s * s);
  const double iW2 = iW * iW, iW3 = iW2 * iW;
  const double q_N = 1.0 / (c.a_m * iW + h);   // 1/(R_N + h)
  const double q_M = 1.0 / (c.b_m * iW3 + h);  // 1/(R_M + h)
  const double dRN_ds = c.a_e2_m * s * iW3;
  const double dRM_ds = 3.0 * c.b_m * c.e2 * s * iW3 * iW2;
  PositionModel m;
  m.sin_lat_ref = s;
  m.h_ref_m = h;
  const double c2 = 1.0 - s * s;  // cos^2(lat)
  m.max_dh_m = 1.0;
  m.max_dsin = frame.is_wander_azimuth() ? 1e-6 : 1e-6 * c2;
  m.inv_RN_h = {q_N, -q_N * q_N * dRN_ds, -q_N * q_N};
  // delta = (q_M - q_N)/cos^2 = a e^2 q_N q_M / W^3 (regular at the poles).
  const double delta = c.a_e2_m * q_N * q_M * iW3;
  m.delta = {delta, delta * (-q_N * dRN_ds - q_M * dRM_ds + 3.0 * c.e2 * s * iW2), -delta * (q_N + q_M)};
  if (!frame.is_wander_azimuth() && c2 > 0.0) {
    // tan(lat)/(R_N + h) = s q_N / cos(lat); d/ds = q_N/cos^3 + (s/cos) dq_N/ds.
    const double i_c = 1.0 / std::sqrt(c2);
    m.tan_lat_inv_RN_h = {s * i_c * q_N, q_N * i_c * i_c * i_c + s * i_c * m.inv_RN_h.d_ds, s * i_c * m.inv_RN_h.d_dh};
  }
  const double g0 = (c.gamma_e_mps2 + c.gamma_e_k_mps2 * s * s) * iW;
  m.gamma0_mps2 = {g0, 2.0 * c.gamma_e_k_mps2 * s * iW + g0 * c.e2 * s * iW2, 0.0};
  return m;
}

}  // namespace internal

Mechanization::Mechanization(const earth::Ellipsoid& ellipsoid, IntegrationMethod method, NavFrame frame)
    : c_(internal::MakeEarthConstants(ellipsoid)), method_(method), frame_(frame) {}

void Mechanization::Reset(const NavState& s, double wander_angle_rad) {
  const double alpha = frame_.is_wander_azimuth() ? wander_angle_rad : 0.0;
  const Quat q_n_f(Eigen::AngleAxisd(alpha, Vec3::UnitZ()));
  t_ns_ = s.t_ns;
  q_e_f_ = Quat(earth::R_e_n(s.lat_rad, s.lon_rad)) * q_n_f;
  q_e_f_.normalize();
  q_f_b_ = (q_n_f.conjugate() * s.q_n_b).normalized();
  v_f_ = q_n_f.conjugate() * s.v_n_mps;
  h_m_ = s.h_m;
  dtheta_prev12_b_.setZero();
  dv_prev12_b_.setZero();
  dt_prev_s_ = 0.0;
  has_prev_ = false;
  steps_since_renorm_ = 0;
  pm_ = internal::PositionModel{};  // no model: rebuilt at the first Update
  out_valid_ = false;
  att_valid_ = false;
}

// Inlined into Update: returning Local through memory costs more than it computes.
// The expressions are grouped so that the parts that depend only on h and on
// the model are computed in parallel with sin(lat) and r0, r1 from q_e_f: this
// chain q_e_f -> Local -> Coriolis -> v -> q_e_f bounds the time per sample.
[[gnu::always_inline]] inline Mechanization::Local Mechanization::LocalTerms() {
  // Only the third row of C_e_f is needed (docs sec. 3.1):
  // (r0, r1, sin lat) = (cos lat sin alpha, cos lat cos alpha, sin lat).
  const double w = q_e_f_.w(), x = q_e_f_.x(), y = q_e_f_.y(), z = q_e_f_.z();
  const double r0 = 2.0 * (x * z - w * y), r1 = 2.0 * (y * z + w * x);
  const double one_minus_sin_lat = 2.0 * (x * x + y * y);
  const double sin_lat = 1.0 - one_minus_sin_lat;
  Local l;
  // omega_ie_f = C_f_e (0, 0, omega) = omega * (row 2 of C_e_f)^T.
  l.omega_ie_x = c_.omega_ie_radps * r0;
  l.omega_ie_y = c_.omega_ie_radps * r1;
  l.omega_ie_z = c_.omega_ie_radps * sin_lat;
  // Radii and gravity from the first-order model about a nearby reference point,
  // rebuilt (one square root, four divisions) when the position leaves its box.
  double ds = (1.0 - pm_.sin_lat_ref) - one_minus_sin_lat, dh = h_m_ - pm_.h_ref_m;
  if (!pm_.Contains(ds, dh)) [[unlikely]] {
    pm_ = internal::BuildPositionModel(c_, sin_lat, h_m_, frame_);
    ds = 0.0;
    dh = 0.0;
  }
  // Horizontal transport rate in f: omega_ef_f,xy = D (Up x v_f) with
  // D = 1/(R_N+h) I + (1/(R_M+h) - 1/(R_N+h)) e e^T, e = East in f = (cos alpha, -sin alpha),
  // cos^2(lat) e e^T = [r1^2, -r0 r1; -r0 r1, r0^2]: no alpha, no 1/cos(lat), regular at the poles.
  // With q = 1/(R_N+h) and delta from the model: D_xx = q + delta r1^2, D_yy = q + delta r0^2,
  // D_xy = -delta r0 r1, each evaluated as (value at ds = 0) + (slope) ds.
  const internal::PositionModel& m = pm_;
  const double q_h = m.inv_RN_h.v + m.inv_RN_h.d_dh * dh;
  const double delta_h = m.delta.v + m.delta.d_dh * dh;
  const double r1r1 = r1 * r1, r0r0 = r0 * r0, r0r1 = r0 * r1;
  l.D_xx = (q_h + delta_h * r1r1) + (m.inv_RN_h.d_ds + m.delta.d_ds * r1r1) * ds;
  l.D_yy = (q_h + delta_h * r0r0) + (m.inv_RN_h.d_ds + m.delta.d_ds * r0r0) * ds;
  l.D_xy = -(delta_h * r0r1) - (m.delta.d_ds * r0r1) * ds;
  l.tan_lat_inv_RN_h = m.tan_lat_inv_RN_h.At(ds, dh);  // 0 in the wander frame
  l.g_mps2 = m.gamma0_mps2.At(ds, 0.0) * internal::HeightGravityFactor(c_, sin_lat * sin_lat, h_m_);
  return l;
}

namespace {
// omega_ef_f from a velocity (or displacement) in f: D (Up x v_f), Up x v_f = (-v_y, v_x, 0);
// ENU adds rho_U = V_E tan(lat)/(R_N + h) with V_E = v_x (alpha = 0). Linear in v_f.
template <class Local>
inline V3 TransportRate(const Local& l, const V3& v_f) {
  return {-l.D_xx * v_f.y + l.D_xy * v_f.x, -l.D_xy * v_f.y + l.D_yy * v_f.x, l.tan_lat_inv_RN_h * v_f.x};
}
}  // namespace

void Mechanization::Update(const ImuIncrement& inc) {
  const double dt = inc.dt_s;
  const V3 dth = ToV3(inc.dtheta_b_rad);
  const V3 dv = ToV3(inc.dv_b_mps);
  const bool two_sample = method_ == IntegrationMethod::kTwoSampleConingSculling;
  const bool use_prev = two_sample && has_prev_ && std::abs(dt - dt_prev_s_) <= 0.01 * dt;
  const V3 v_prev = ToV3(v_f_);

  // Earth terms at epoch k-1: omega_in_f = omega_ie_f + omega_ef_f,
  // a_f = g_f - (2 omega_ie_f + omega_ef_f) x v_f = g_f - (omega_ie_f + omega_in_f) x v_f.
  const Local l = LocalTerms();
  const V3 omega_ie_f{l.omega_ie_x, l.omega_ie_y, l.omega_ie_z};
  const V3 omega_in_f = omega_ie_f + TransportRate(l, v_prev);
  const V3 a_f = V3{0.0, 0.0, -l.g_mps2} - Cross(omega_ie_f + omega_in_f, v_prev);

  // Half body rotation vector phi_b/2, specific-force increment dv_sf_b in b(k-1),
  // and the Earth terms over the interval: zeta/2 = omega_in_f dt/2, a_f dt.
  V3 half_phi_b = 0.5 * dth;
  V3 dv_sf_b = dv;
  V3 half_zeta, a_dt_f;
  if (use_prev) {
    // Midpoint Earth terms by extrapolation, X(k-1/2) = 1.5 X(k-1) - 0.5 X(k-2),
    // folded into the scaling by dt/2 and dt.
    half_zeta = (0.75 * dt) * omega_in_f - (0.25 * dt) * ToV3(omega_in_prev_f_);
    a_dt_f = (1.5 * dt) * a_f - (0.5 * dt) * ToV3(a_prev_f_);
  } else {
    half_zeta = (0.5 * dt) * omega_in_f;
    a_dt_f = dt * a_f;
  }
  if (two_sample) {
    if (use_prev) {
      // Rotation compensation + sculling merged into two cross products (docs sec. 3):
      // dth x dv/2 + (dth_{k-1} x dv + dv_{k-1} x dth)/12 = (dth/2 + dth_{k-1}/12) x dv + dv_{k-1}/12 x dth.
      const V3 dth12 = ToV3(dtheta_prev12_b_);
      dv_sf_b = dv_sf_b + Cross(half_phi_b + dth12, dv) + Cross(ToV3(dv_prev12_b_), dth);
      half_phi_b = half_phi_b + 0.5 * Cross(dth12, dth);  // coning: dth_{k-1} x dth / 12
    } else {
      dv_sf_b = dv_sf_b + Cross(half_phi_b, dv);  // rotation compensation only
    }
    dtheta_prev12_b_ = ToVec3((1.0 / 12.0) * dth);
    dv_prev12_b_ = ToVec3((1.0 / 12.0) * dv);
    omega_in_prev_f_ = ToVec3(omega_in_f);
    a_prev_f_ = ToVec3(a_f);
  }

  // Velocity: dv_f = (I - [zeta x]/2) R_f_b(k-1) dv_sf_b + a_f dt.
  const Q4 q_f_b = ToQ4(q_f_b_);
  V3 dv_f = Rotate(q_f_b, dv_sf_b);
  if (two_sample) dv_f = dv_f - Cross(half_zeta, dv_f);
  const V3 v_f = v_prev + dv_f + a_dt_f;
  v_f_ = ToVec3(v_f);

  // Attitude: q_f_b(k) = exp(-zeta) q_f_b(k-1) exp(phi_b).
  q_f_b_ = ToQuat(Mul(Conj(ExpHalf(half_zeta)), Mul(q_f_b, ExpHalf(half_phi_b))));

  // Position: f rotates w.r.t. e at omega_ef_f(v_mid), dC_e_f/dt = C_e_f [omega_ef_f x];
  // omega_ef_f is linear in v: omega_ef_f(v_mid) dt/2 = omega_ef_f(v_prev + v_f) dt/4.
  // The scaling by dt/4 goes into D (off the critical chain).
  Local l_dt = l;
  const double dt_4 = 0.25 * dt;
  l_dt.D_xx *= dt_4;
  l_dt.D_xy *= dt_4;
  l_dt.D_yy *= dt_4;
  l_dt.tan_lat_inv_RN_h *= dt_4;
  const V3 v_sum_f = v_prev + v_f;
  q_e_f_ = ToQuat(Mul(ToQ4(q_e_f_), ExpHalf(TransportRate(l_dt, v_sum_f))));
  h_m_ += (0.5 * dt) * v_sum_f.z;

  if (++steps_since_renorm_ >= kRenormalizeEvery) {
    Renormalize(q_f_b_);
    Renormalize(q_e_f_);
    steps_since_renorm_ = 0;
  }

  t_ns_ = inc.t_ns;
  dt_prev_s_ = dt;
  has_prev_ = true;
  out_valid_ = false;
  att_valid_ = false;
}

const Quat& Mechanization::q_n_b() const {
  if (out_valid_ || att_valid_) return out_.q_n_b;
  // The wander angle from row 2 of C_e_f: (r0, r1) = (cos lat sin alpha, cos lat cos alpha).
  const Quat q_e_f = q_e_f_.normalized();
  const double w = q_e_f.w(), x = q_e_f.x(), y = q_e_f.y(), z = q_e_f.z();
  const double r0 = 2.0 * (x * z - w * y), r1 = 2.0 * (y * z + w * x);
  out_alpha_rad_ = std::atan2(r0, r1);
  const Quat q_n_f(Eigen::AngleAxisd(out_alpha_rad_, Vec3::UnitZ()));
  out_.q_n_b = (q_n_f * q_f_b_).normalized();
  att_valid_ = true;
  return out_.q_n_b;
}

const NavState& Mechanization::state() const {
  if (out_valid_) return out_;
  (void)q_n_b();  // wander angle and attitude
  // Between renormalizations |q| - 1 is ~1e-14: normalize the copies used here.
  const Quat q_e_f = q_e_f_.normalized();
  const double w = q_e_f.w(), x = q_e_f.x(), y = q_e_f.y(), z = q_e_f.z();
  // Up = C_e_f column 2.
  const double ux = 2.0 * (x * z + w * y), uy = 2.0 * (y * z - w * x), uz = 1.0 - 2.0 * (x * x + y * y);
  out_.t_ns = t_ns_;
  out_.lat_rad = std::atan2(uz, std::hypot(ux, uy));
  out_.lon_rad = std::atan2(uy, ux);
  out_.h_m = h_m_;
  const Quat q_n_f(Eigen::AngleAxisd(out_alpha_rad_, Vec3::UnitZ()));
  out_.v_n_mps = q_n_f * v_f_;
  out_valid_ = true;
  return out_;
}

double Mechanization::wander_angle_rad() const {
  (void)state();
  return out_alpha_rad_;
}

}  // namespace sinsid::ins
