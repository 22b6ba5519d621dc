#pragma once
// Earth model: reference ellipsoids, radii of curvature, normal gravity,
// Earth rate and transport rate, geodetic <-> ECEF. Navigation frame n = ENU
// (see sinsid/core/conventions.hpp). References: Titterton & Weston ch. 3,
// Groves ch. 2.
#include "sinsid/core/conventions.hpp"
#include "sinsid/io/drive.hpp"

namespace sinsid::earth {

struct Ellipsoid {
  double a_m;               ///< semi-major axis
  double e2;                ///< first eccentricity squared
  double omega_ie_radps;    ///< Earth rotation rate
  double gm_m3ps2;          ///< gravitational constant GM
  /// WGS-84 (a = 6378137 m, f = 1/298.257223563).
  static Ellipsoid Wgs84();
  /// Krasovsky 1940 (a = 6378245 m, e^2 = 0.0066934 as in the paper's dS formula).
  static Ellipsoid Krasovsky1940();
};

/// Radii of curvature (m) at latitude lat_rad.
struct Radii {
  double R_meridian_m;        ///< R_M (north-south), a(1-e^2)/(1-e^2 sin^2)^(3/2)
  double R_prime_vertical_m;  ///< R_N (east-west),  a/(1-e^2 sin^2)^(1/2)
};
Radii RadiiOfCurvature(const Ellipsoid& ell, double lat_rad);

/// Constants of the Somigliana normal-gravity formula of an ellipsoid,
/// computed once in closed form from (a, e^2, omega, GM) (Moritz, GRS80);
/// for WGS-84 they reproduce gamma_e = 9.7803253359, gamma_p = 9.8321849378.
struct NormalGravityConstants {
  double gamma_e_mps2 = 0.0;  ///< normal gravity at the equator
  double gamma_p_mps2 = 0.0;  ///< normal gravity at the poles
  double k = 0.0;             ///< b gamma_p / (a gamma_e) - 1
  double m = 0.0;             ///< omega^2 a^2 b / GM
  double f = 0.0;             ///< flattening
  double e2 = 0.0;
  double a_m = 0.0;
};
NormalGravityConstants ComputeNormalGravityConstants(const Ellipsoid& ell);
/// Hot-loop form: normal gravity (m/s^2) from precomputed constants and sin(lat).
double NormalGravity_mps2(const NormalGravityConstants& c, double sin_lat, double h_m);

/// Normal gravity magnitude (Somigliana on the ellipsoid, with the second-order
/// free-air height correction), m/s^2.
double NormalGravity_mps2(const Ellipsoid& ell, double lat_rad, double h_m);
/// Gravity vector in n (ENU): (0, 0, -g).
Vec3 Gravity_n(const Ellipsoid& ell, double lat_rad, double h_m);
/// omega_ie_n = (0, w cos(lat), w sin(lat)) in ENU.
Vec3 EarthRate_n(const Ellipsoid& ell, double lat_rad);
/// omega_en_n = (-V_N/(R_M+h), V_E/(R_N+h), V_E tan(lat)/(R_N+h)) in ENU.
Vec3 TransportRate_n(const Ellipsoid& ell, double lat_rad, double h_m, const Vec3& v_n_mps);

/// R_e_n: rotates ENU vectors at (lat, lon) into ECEF.
Mat3 R_e_n(double lat_rad, double lon_rad);
Vec3 GeodeticToEcef(const Ellipsoid& ell, const io::GeodeticPosition& p);
io::GeodeticPosition EcefToGeodetic(const Ellipsoid& ell, const Vec3& r_e_m);

/// The paper's circular error (section 3): dS = sqrt(dphi^2 + dlambda^2) with
/// dphi = (phi_sins - phi_ref) R, dlambda = (lambda_sins - lambda_ref) R,
/// R = a (1 - 0.5 e^2 sin^2 phi), a = 6378245 m, e^2 = 0.0066934 (Krasovsky),
/// phi = phi_ref. Implemented exactly as printed (no cos(phi) on dlambda).
double CircularErrorPaper_m(double lat_ins_rad, double lon_ins_rad, double lat_ref_rad,
                            double lon_ref_rad);

}  // namespace sinsid::earth
