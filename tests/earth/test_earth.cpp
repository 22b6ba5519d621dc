// Earth model against published WGS-84 values and internal consistency.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sinsid/earth/earth.hpp"

namespace sinsid::earth {
namespace {

TEST(Earth, Wgs84NormalGravityPublishedValues) {
  const Ellipsoid w = Ellipsoid::Wgs84();
  const NormalGravityConstants c = ComputeNormalGravityConstants(w);
  // NIMA TR8350.2 table 3.4: gamma_e = 9.7803253359, gamma_p = 9.8321849378 m/s^2.
  EXPECT_NEAR(c.gamma_e_mps2, 9.7803253359, 1e-9);
  EXPECT_NEAR(c.gamma_p_mps2, 9.8321849378, 1e-9);
  EXPECT_NEAR(NormalGravity_mps2(w, 0.0, 0.0), 9.7803253359, 1e-9);
  EXPECT_NEAR(NormalGravity_mps2(w, 0.5 * kPi, 0.0), 9.8321849378, 1e-9);
  EXPECT_NEAR(NormalGravity_mps2(w, -0.5 * kPi, 0.0), 9.8321849378, 1e-9);
  // Somigliana at 45 deg with the published k = 0.00193185265241 (TR8350.2 eq. 4-1):
  // 9.7803253359 (1 + k/2) / sqrt(1 - e^2/2) = 9.806197769 m/s^2.
  EXPECT_NEAR(c.k, 0.00193185265241, 1e-13);
  EXPECT_NEAR(NormalGravity_mps2(w, 45.0 * kDegToRad, 0.0), 9.806197769, 2e-9);
}

TEST(Earth, FreeAirGradient) {
  const Ellipsoid w = Ellipsoid::Wgs84();
  // Vertical gradient near the surface ~ -3.086e-6 s^-2 (equator -3.0877e-6).
  const double grad = (NormalGravity_mps2(w, 0.0, 100.0) - NormalGravity_mps2(w, 0.0, -100.0)) / 200.0;
  EXPECT_NEAR(grad, -3.0877e-6, 2e-9);
  EXPECT_LT(NormalGravity_mps2(w, 0.3, 10000.0), NormalGravity_mps2(w, 0.3, 0.0) - 0.03);
  EXPECT_EQ(Gravity_n(w, 0.3, 5.0).head<2>(), Eigen::Vector2d::Zero());
  EXPECT_DOUBLE_EQ(Gravity_n(w, 0.3, 5.0).z(), -NormalGravity_mps2(w, 0.3, 5.0));
}

TEST(Earth, KrasovskyAsPrinted) {
  const Ellipsoid k = Ellipsoid::Krasovsky1940();
  EXPECT_EQ(k.a_m, 6378245.0);
  EXPECT_EQ(k.e2, 0.0066934);
  // a is 108 m larger than WGS-84: the surface gravity is lower by ~2 g da/a = 3.3e-4 m/s^2.
  for (double lat_deg : {0.0, 30.0, 55.75, 89.0}) {
    EXPECT_NEAR(NormalGravity_mps2(k, lat_deg * kDegToRad, 0.0),
                NormalGravity_mps2(Ellipsoid::Wgs84(), lat_deg * kDegToRad, 0.0) - 3.3e-4, 1e-5);
  }
}

TEST(Earth, RadiiOfCurvature) {
  const Ellipsoid w = Ellipsoid::Wgs84();
  const Radii eq = RadiiOfCurvature(w, 0.0);
  EXPECT_NEAR(eq.R_prime_vertical_m, 6378137.0, 1e-6);
  EXPECT_NEAR(eq.R_meridian_m, 6335439.327, 1e-3);
  const Radii pole = RadiiOfCurvature(w, 0.5 * kPi);
  EXPECT_NEAR(pole.R_prime_vertical_m, 6399593.626, 1e-3);
  EXPECT_NEAR(pole.R_meridian_m, 6399593.626, 1e-3);
  // R_M is the meridian arc per radian of latitude: compare with ECEF chord.
  const double lat = 0.9, dl = 1e-6;
  const Vec3 p1 = GeodeticToEcef(w, {lat - dl, 0.2, 0.0});
  const Vec3 p2 = GeodeticToEcef(w, {lat + dl, 0.2, 0.0});
  EXPECT_NEAR((p2 - p1).norm() / (2 * dl), RadiiOfCurvature(w, lat).R_meridian_m, 1e-2);
  const Vec3 q1 = GeodeticToEcef(w, {lat, 0.2 - dl, 0.0});
  const Vec3 q2 = GeodeticToEcef(w, {lat, 0.2 + dl, 0.0});
  EXPECT_NEAR((q2 - q1).norm() / (2 * dl * std::cos(lat)), RadiiOfCurvature(w, lat).R_prime_vertical_m, 1e-2);
}

TEST(Earth, EcefRoundTripAndFrames) {
  const Ellipsoid w = Ellipsoid::Wgs84();
  EXPECT_NEAR((GeodeticToEcef(w, {0, 0, 0}) - Vec3(6378137.0, 0, 0)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(GeodeticToEcef(w, {0.5 * kPi, 0, 0}).z(), 6356752.3142, 1e-4);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> ulat(-0.5 * kPi, 0.5 * kPi), ulon(-kPi, kPi), uh(-1000.0, 30000.0);
  double worst_m = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const io::GeodeticPosition p{ulat(rng), ulon(rng), uh(rng)};
    const Vec3 r = GeodeticToEcef(w, p);
    const io::GeodeticPosition q = EcefToGeodetic(w, r);
    worst_m = std::max(worst_m, (GeodeticToEcef(w, q) - r).norm());
    ASSERT_NEAR(q.lat_rad, p.lat_rad, 1e-11);
    ASSERT_NEAR(q.h_m, p.h_m, 1e-4);
    if (std::abs(p.lat_rad) < 0.5 * kPi - 1e-6) {
      ASSERT_NEAR(std::remainder(q.lon_rad - p.lon_rad, 2 * kPi), 0.0, 1e-11);
    }
  }
  EXPECT_LT(worst_m, 1e-6);
  // Polar axis and centre-adjacent points do not crash.
  const io::GeodeticPosition np = EcefToGeodetic(w, Vec3(0, 0, 6356752.3142 + 10.0));
  EXPECT_NEAR(np.lat_rad, 0.5 * kPi, 1e-12);
  EXPECT_NEAR(np.h_m, 10.0, 1e-4);
  // R_e_n: orthonormal, Up column is the normal (d r / d h).
  const double lat = -0.7, lon = 2.1;
  const Mat3 R = R_e_n(lat, lon);
  EXPECT_NEAR((R.transpose() * R - Mat3::Identity()).norm(), 0.0, 1e-15);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-15);
  const Vec3 up = GeodeticToEcef(w, {lat, lon, 1.0}) - GeodeticToEcef(w, {lat, lon, 0.0});
  EXPECT_NEAR((up - R.col(2)).norm(), 0.0, 1e-8);
  const Vec3 north = GeodeticToEcef(w, {lat + 1e-7, lon, 0.0}) - GeodeticToEcef(w, {lat - 1e-7, lon, 0.0});
  EXPECT_NEAR((north.normalized() - R.col(1)).norm(), 0.0, 1e-8);
}

TEST(Earth, EarthAndTransportRate) {
  const Ellipsoid w = Ellipsoid::Wgs84();
  const double lat = 0.97;
  const Vec3 wie = EarthRate_n(w, lat);
  EXPECT_NEAR(wie.norm(), 7.292115e-5, 1e-18);
  // omega_ie_n = R_n_e * (0, 0, omega)
  EXPECT_NEAR((wie - R_e_n(lat, 0.4).transpose() * Vec3(0, 0, w.omega_ie_radps)).norm(), 0.0, 1e-18);
  // Transport rate equals the rotation rate of ENU when moving: finite differences of R_e_n.
  const Vec3 v_n(12.0, -7.0, 0.5);
  const double h = 150.0, dt = 1e-3, lon = 0.4;
  const Radii r = RadiiOfCurvature(w, lat);
  const double lat2 = lat + v_n.y() / (r.R_meridian_m + h) * dt;
  const double lon2 = lon + v_n.x() / ((r.R_prime_vertical_m + h) * std::cos(lat)) * dt;
  const Mat3 dR = R_e_n(lat, lon).transpose() * R_e_n(lat2, lon2);  // ~ I + [omega_en_n x] dt
  const Vec3 w_fd(dR(2, 1) - dR(1, 2), dR(0, 2) - dR(2, 0), dR(1, 0) - dR(0, 1));
  EXPECT_NEAR((0.5 * w_fd / dt - TransportRate_n(w, lat, h, v_n)).norm(), 0.0, 1e-10);
}

TEST(Earth, CircularErrorAsPrinted) {
  // At the equator R = a: 1 microradian of latitude = 6.378245 m.
  EXPECT_NEAR(CircularErrorPaper_m(1e-6, 0.0, 0.0, 0.0), 6.378245, 1e-9);
  // No cos(lat) on the longitude term (as printed): 3-4-5 triangle at 60 deg.
  const double lat = 60.0 * kDegToRad;
  const double R = 6378245.0 * (1.0 - 0.5 * 0.0066934 * 0.75);
  EXPECT_NEAR(CircularErrorPaper_m(lat + 3e-6, 0.5 + 4e-6, lat, 0.5), 5e-6 * R, 1e-9);
  EXPECT_EQ(CircularErrorPaper_m(lat, 0.5, lat, 0.5), 0.0);
}

}  // namespace
}  // namespace sinsid::earth
