#pragma once
// Test-side exact continuous navigation equations in ENU (Titterton & Weston
// 3.7): independent of the filter's linearization, used as the nonlinear
// reference for the F/H derivative tests and as the truth/mechanization of
// the Monte-Carlo consistency test. RK4 with body rates held over the step.
#include <cmath>

#include "sinsid/core/conventions.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::test {

struct NavX {
  double lat = 0, lon = 0, h = 0;
  Vec3 v = Vec3::Zero();
  Mat3 R = Mat3::Identity();  // R_n_b
};

struct NavDot {
  double lat, lon, h;
  Vec3 v;
  Mat3 R;
};

inline NavDot NavDerivative(const earth::Ellipsoid& ell, const NavX& x, const Vec3& omega_ib_b, const Vec3& f_b) {
  const earth::Radii r = earth::RadiiOfCurvature(ell, x.lat);
  const double rm = r.R_meridian_m + x.h, rn = r.R_prime_vertical_m + x.h;
  const Vec3 w_ie = earth::EarthRate_n(ell, x.lat);
  const Vec3 w_en = earth::TransportRate_n(ell, x.lat, x.h, x.v);
  NavDot d;
  d.lat = x.v.y() / rm;
  d.lon = x.v.x() / (rn * std::cos(x.lat));
  d.h = x.v.z();
  d.v = x.R * f_b - (2.0 * w_ie + w_en).cross(x.v) + earth::Gravity_n(ell, x.lat, x.h);
  d.R = x.R * Skew(omega_ib_b) - Skew(w_ie + w_en) * x.R;
  return d;
}

inline NavX Axpy(const NavX& x, double a, const NavDot& d) {
  NavX y = x;
  y.lat += a * d.lat;
  y.lon += a * d.lon;
  y.h += a * d.h;
  y.v += a * d.v;
  y.R += a * d.R;
  return y;
}

/// One RK4 step of length dt (may be negative) with constant body rates.
inline NavX Rk4(const earth::Ellipsoid& ell, const NavX& x, const Vec3& w_b, const Vec3& f_b, double dt) {
  const NavDot k1 = NavDerivative(ell, x, w_b, f_b);
  const NavDot k2 = NavDerivative(ell, Axpy(x, 0.5 * dt, k1), w_b, f_b);
  const NavDot k3 = NavDerivative(ell, Axpy(x, 0.5 * dt, k2), w_b, f_b);
  const NavDot k4 = NavDerivative(ell, Axpy(x, dt, k3), w_b, f_b);
  NavX y = x;
  y.lat += dt / 6.0 * (k1.lat + 2 * k2.lat + 2 * k3.lat + k4.lat);
  y.lon += dt / 6.0 * (k1.lon + 2 * k2.lon + 2 * k3.lon + k4.lon);
  y.h += dt / 6.0 * (k1.h + 2 * k2.h + 2 * k3.h + k4.h);
  y.v += dt / 6.0 * (k1.v + 2 * k2.v + 2 * k3.v + k4.v);
  y.R += dt / 6.0 * (k1.R + 2 * k2.R + 2 * k3.R + k4.R);
  return y;
}

inline NavX Orthonormalized(NavX x) {
  x.R = Quat(x.R).normalized().toRotationMatrix();
  return x;
}

/// Navigation error truth minus estimate in the filter's coordinates:
/// dr ENU metres at the estimate, dv, phi with R_true = Exp(phi) R_est.
inline Eigen::Matrix<double, 9, 1> NavError(const earth::Ellipsoid& ell, const NavX& t, const NavX& e) {
  const earth::Radii r = earth::RadiiOfCurvature(ell, e.lat);
  Eigen::Matrix<double, 9, 1> d;
  d.segment<3>(0) = Vec3((t.lon - e.lon) * (r.R_prime_vertical_m + e.h) * std::cos(e.lat),
                         (t.lat - e.lat) * (r.R_meridian_m + e.h), t.h - e.h);
  d.segment<3>(3) = t.v - e.v;
  // Log of the (nearly orthonormal) relative rotation; project first.
  const Mat3 dR = t.R * e.R.transpose();
  d.segment<3>(6) = RotationVectorFromQuat(Quat(dR).normalized());
  return d;
}

/// Apply a nav error (truth = estimate + dx) exactly as the filter does.
inline NavX ApplyNavError(const earth::Ellipsoid& ell, const NavX& e, const Eigen::Matrix<double, 9, 1>& dx) {
  const earth::Radii r = earth::RadiiOfCurvature(ell, e.lat);
  NavX t = e;
  t.lat += dx(1) / (r.R_meridian_m + e.h);
  t.lon += dx(0) / ((r.R_prime_vertical_m + e.h) * std::cos(e.lat));
  t.h += dx(2);
  t.v += dx.segment<3>(3);
  t.R = QuatFromRotationVector(dx.segment<3>(6)).toRotationMatrix() * e.R;
  return t;
}

inline ins::NavState ToNavState(const NavX& x, TimeNs t_ns) {
  ins::NavState s;
  s.t_ns = t_ns;
  s.q_n_b = Quat(x.R).normalized();
  s.v_n_mps = x.v;
  s.lat_rad = x.lat;
  s.lon_rad = x.lon;
  s.h_m = x.h;
  return s;
}
inline NavX FromNavState(const ins::NavState& s) {
  NavX x;
  x.lat = s.lat_rad;
  x.lon = s.lon_rad;
  x.h = s.h_m;
  x.v = s.v_n_mps;
  x.R = s.q_n_b.toRotationMatrix();
  return x;
}

}  // namespace sinsid::test
