// Pins the conventions stated in include/sinsid/core/conventions.hpp.
#include <gtest/gtest.h>

#include "sinsid/core/conventions.hpp"

namespace sinsid {

TEST(Conventions, LevelNorthFacingBodyAxes) {
  // Heading 0, level: forward -> North, right -> East, down -> -Up.
  const Mat3 R_n_b = R_n_b_FromEuler({0, 0, 0});
  EXPECT_TRUE((R_n_b * Vec3::UnitX()).isApprox(Vec3(0, 1, 0)));
  EXPECT_TRUE((R_n_b * Vec3::UnitY()).isApprox(Vec3(1, 0, 0)));
  EXPECT_TRUE((R_n_b * Vec3::UnitZ()).isApprox(Vec3(0, 0, -1)));
  EXPECT_NEAR(R_n_b.determinant(), 1.0, 1e-15);
}

TEST(Conventions, HeadingClockwiseFromNorth) {
  // Heading 90 deg: forward points East.
  const Mat3 R_n_b = R_n_b_FromEuler({90 * kDegToRad, 0, 0});
  EXPECT_TRUE((R_n_b * Vec3::UnitX()).isApprox(Vec3(1, 0, 0), 1e-12));
}

TEST(Conventions, PitchNoseUpRollRightWingDown) {
  const Mat3 Rp = R_n_b_FromEuler({0, 10 * kDegToRad, 0});
  EXPECT_GT((Rp * Vec3::UnitX()).z(), 0.0);  // forward axis climbs
  const Mat3 Rr = R_n_b_FromEuler({0, 0, 10 * kDegToRad});
  EXPECT_LT((Rr * Vec3::UnitY()).z(), 0.0);  // right axis dips
}

TEST(Conventions, EulerRoundTrip) {
  for (double h : {0.1, 1.0, 3.0, 5.9}) {
    for (double p : {-1.2, -0.3, 0.0, 0.7}) {
      for (double r : {-2.5, 0.0, 0.4, 3.0}) {
        const EulerAngles e = EulerFrom_R_n_b(R_n_b_FromEuler({h, p, r}));
        EXPECT_NEAR(e.heading_rad, h, 1e-12);
        EXPECT_NEAR(e.pitch_rad, p, 1e-12);
        EXPECT_NEAR(e.roll_rad, r, 1e-12);
      }
    }
  }
}

TEST(Conventions, QuaternionIsHamiltonAndActive) {
  // q for +90 deg about z maps x to y (active rotation, v_n = q_n_b * v_b).
  const Quat q = QuatFromRotationVector(Vec3(0, 0, kPi / 2));
  EXPECT_TRUE((q * Vec3::UnitX()).isApprox(Vec3::UnitY(), 1e-15));
  // Hamilton: i * j = k.
  const Quat i(0, 1, 0, 0), j(0, 0, 1, 0);
  const Quat k = i * j;
  EXPECT_DOUBLE_EQ(k.z(), 1.0);
  EXPECT_DOUBLE_EQ(k.w(), 0.0);
  // Eigen constructor order is (w, x, y, z).
  EXPECT_DOUBLE_EQ(Quat(0.5, 0.1, 0.2, 0.3).w(), 0.5);
}

TEST(Conventions, RotationVectorExpLogRoundTrip) {
  for (const Vec3& phi : {Vec3(1e-9, -2e-9, 3e-9), Vec3(1e-6, 0, 0), Vec3(0.3, -0.2, 0.1),
                          Vec3(0, 0, kPi - 1e-6), Vec3(2.0, 1.0, -0.5)}) {
    EXPECT_TRUE(RotationVectorFromQuat(QuatFromRotationVector(phi)).isApprox(phi, 1e-9))
        << phi.transpose();
  }
  // Small-angle branch agrees with the exact formula near the switch.
  const Vec3 phi(0.99e-5, 0, 0), phi2(1.01e-5, 0, 0);
  EXPECT_NEAR(QuatFromRotationVector(phi).x(), std::sin(0.5 * phi.x()), 1e-18);
  EXPECT_NEAR(QuatFromRotationVector(phi2).x(), std::sin(0.5 * phi2.x()), 1e-18);
}

}  // namespace sinsid
