// Earth model (docs/mechanization.md section 1). References: Moritz, "Geodetic
// Reference System 1980" (closed-form Somigliana constants), NIMA TR8350.2
// (WGS-84), Groves 2nd ed. eqs. (2.105), (2.134)-(2.140).
#include "sinsid/earth/earth.hpp"

#include <cmath>

namespace sinsid::earth {

Ellipsoid Ellipsoid::Wgs84() {
  const double f = 1.0 / 298.257223563;
  return Ellipsoid{.a_m = 6378137.0, .e2 = f * (2.0 - f), .omega_ie_radps = 7.292115e-5,
                   .gm_m3ps2 = 3.986004418e14};
}

Ellipsoid Ellipsoid::Krasovsky1940() {
  // a and e^2 exactly as the paper prints them (section 3). The 1940 ellipsoid
  // defines no GM or rotation rate; the PZ-90 values are used for those.
  return Ellipsoid{.a_m = 6378245.0, .e2 = 0.0066934, .omega_ie_radps = 7.292115e-5,
                   .gm_m3ps2 = 3.986004418e14};
}

Radii RadiiOfCurvature(const Ellipsoid& ell, double lat_rad) {
  const double s = std::sin(lat_rad);
  const double w2 = 1.0 - ell.e2 * s * s;
  const double w = std::sqrt(w2);
  return Radii{.R_meridian_m = ell.a_m * (1.0 - ell.e2) / (w2 * w), .R_prime_vertical_m = ell.a_m / w};
}

NormalGravityConstants ComputeNormalGravityConstants(const Ellipsoid& ell) {
  // Moritz (GRS80) closed form of the level-ellipsoid gravity at equator/pole:
  //   m = w^2 a^2 b / GM, e' = sqrt(a^2 - b^2)/b,
  //   q0 = 0.5[(1 + 3/e'^2) atan e' - 3/e'],  q0' = 3(1 + 1/e'^2)(1 - atan(e')/e') - 1,
  //   g_e = GM/(a b) (1 - m - m e' q0'/(6 q0)),  g_p = GM/a^2 (1 + m e' q0'/(3 q0)).
  const double a = ell.a_m;
  const double b = a * std::sqrt(1.0 - ell.e2);
  const double ep = std::sqrt(a * a - b * b) / b;
  const double w = ell.omega_ie_radps;
  const double m = w * w * a * a * b / ell.gm_m3ps2;
  const double at = std::atan(ep);
  const double q0 = 0.5 * ((1.0 + 3.0 / (ep * ep)) * at - 3.0 / ep);
  const double q0p = 3.0 * (1.0 + 1.0 / (ep * ep)) * (1.0 - at / ep) - 1.0;
  NormalGravityConstants c;
  c.gamma_e_mps2 = ell.gm_m3ps2 / (a * b) * (1.0 - m - m * ep * q0p / (6.0 * q0));
  c.gamma_p_mps2 = ell.gm_m3ps2 / (a * a) * (1.0 + m * ep * q0p / (3.0 * q0));
  c.k = b * c.gamma_p_mps2 / (a * c.gamma_e_mps2) - 1.0;
  c.m = w * w * a * a * b / ell.gm_m3ps2;
  c.f = 1.0 - b / a;
  c.e2 = ell.e2;
  c.a_m = a;
  return c;
}

double NormalGravity_mps2(const NormalGravityConstants& c, double sin_lat, double h_m) {
  const double s2 = sin_lat * sin_lat;
  // Somigliana: gamma_0 = g_e (1 + k sin^2) / sqrt(1 - e^2 sin^2).
  const double g0 = c.gamma_e_mps2 * (1.0 + c.k * s2) / std::sqrt(1.0 - c.e2 * s2);
  // Second-order free-air correction (Groves eq. 2.140, TR8350.2 eq. 4-3).
  return g0 * (1.0 - 2.0 / c.a_m * (1.0 + c.f + c.m - 2.0 * c.f * s2) * h_m + 3.0 / (c.a_m * c.a_m) * h_m * h_m);
}

double NormalGravity_mps2(const Ellipsoid& ell, double lat_rad, double h_m) {
  return NormalGravity_mps2(ComputeNormalGravityConstants(ell), std::sin(lat_rad), h_m);
}

Vec3 Gravity_n(const Ellipsoid& ell, double lat_rad, double h_m) {
  return Vec3(0.0, 0.0, -NormalGravity_mps2(ell, lat_rad, h_m));
}

Vec3 EarthRate_n(const Ellipsoid& ell, double lat_rad) {
  return Vec3(0.0, ell.omega_ie_radps * std::cos(lat_rad), ell.omega_ie_radps * std::sin(lat_rad));
}

Vec3 TransportRate_n(const Ellipsoid& ell, double lat_rad, double h_m, const Vec3& v_n_mps) {
  const Radii r = RadiiOfCurvature(ell, lat_rad);
  const double rn = r.R_prime_vertical_m + h_m;
  return Vec3(-v_n_mps.y() / (r.R_meridian_m + h_m), v_n_mps.x() / rn, v_n_mps.x() * std::tan(lat_rad) / rn);
}

Mat3 R_e_n(double lat_rad, double lon_rad) {
  const double sl = std::sin(lat_rad), cl = std::cos(lat_rad);
  const double so = std::sin(lon_rad), co = std::cos(lon_rad);
  Mat3 R;  // columns: East, North, Up resolved in ECEF
  R << -so, -sl * co, cl * co,  //
      co, -sl * so, cl * so,    //
      0.0, cl, sl;
  return R;
}

Vec3 GeodeticToEcef(const Ellipsoid& ell, const io::GeodeticPosition& p) {
  const double sl = std::sin(p.lat_rad), cl = std::cos(p.lat_rad);
  const double rn = ell.a_m / std::sqrt(1.0 - ell.e2 * sl * sl);
  return Vec3((rn + p.h_m) * cl * std::cos(p.lon_rad), (rn + p.h_m) * cl * std::sin(p.lon_rad),
              (rn * (1.0 - ell.e2) + p.h_m) * sl);
}

io::GeodeticPosition EcefToGeodetic(const Ellipsoid& ell, const Vec3& r_e_m) {
  // Bowring's parametric-latitude start, refined by Newton-like fixed-point
  // iterations on tan(lat) until the change is below 1e-15 rad (~6 nm).
  const double a = ell.a_m, e2 = ell.e2;
  const double b = a * std::sqrt(1.0 - e2);
  const double ep2 = (a * a - b * b) / (b * b);
  const double p = std::hypot(r_e_m.x(), r_e_m.y());
  const double z = r_e_m.z();
  io::GeodeticPosition out;
  out.lon_rad = std::atan2(r_e_m.y(), r_e_m.x());
  if (p < 1e-9) {  // on the polar axis
    out.lat_rad = z >= 0.0 ? 0.5 * kPi : -0.5 * kPi;
    out.h_m = std::abs(z) - b;
    return out;
  }
  const double beta = std::atan2(z * a, p * b);
  double lat = std::atan2(z + ep2 * b * std::pow(std::sin(beta), 3), p - e2 * a * std::pow(std::cos(beta), 3));
  for (int it = 0; it < 5; ++it) {
    const double sl = std::sin(lat);
    const double rn = a / std::sqrt(1.0 - e2 * sl * sl);
    const double next = std::atan2(z + e2 * rn * sl, p);
    const bool done = std::abs(next - lat) < 1e-15;
    lat = next;
    if (done) break;
  }
  const double sl = std::sin(lat), cl = std::cos(lat);
  const double rn = a / std::sqrt(1.0 - e2 * sl * sl);
  // Height form well conditioned at all latitudes: h = p cos + z sin - a^2/rn.
  out.h_m = p * cl + z * sl - a * a / rn;
  out.lat_rad = lat;
  return out;
}

double CircularErrorPaper_m(double lat_ins_rad, double lon_ins_rad, double lat_ref_rad, double lon_ref_rad) {
  constexpr double a = 6378245.0, e2 = 0.0066934;
  const double s = std::sin(lat_ref_rad);
  const double R = a * (1.0 - 0.5 * e2 * s * s);
  const double dphi = (lat_ins_rad - lat_ref_rad) * R;
  const double dlambda = (lon_ins_rad - lon_ref_rad) * R;
  return std::sqrt(dphi * dphi + dlambda * dlambda);
}

}  // namespace sinsid::earth
