// Load checks shared by all importers.
#include <gtest/gtest.h>

#include "sinsid/io/validate.hpp"

namespace sinsid::io {
namespace {

ImuRecord Rec(TimeNs t, double g = 0.01, double a = 9.8) {
  ImuRecord r;
  r.t_ns = t;
  r.gyro[0] = g;
  r.accel[2] = a;
  return r;
}

TEST(Validate, ImuCheckerNamesTheProblem) {
  LoadOptions opt;
  ImuRecordChecker c(opt, GyroSignal::kAngularRate_radps, AccelSignal::kSpecificForce_mps2);
  ASSERT_TRUE(c.Check(Rec(0), "f", 1).ok());
  c.Accept(Rec(0));
  auto dup = c.Check(Rec(0), "f", 2);
  ASSERT_FALSE(dup.ok());
  EXPECT_EQ(dup.error().field, "time");
  EXPECT_NE(dup.error().message.find("duplicate"), std::string::npos);
  auto back = c.Check(Rec(-5), "f", 3);
  EXPECT_NE(back.error().message.find("backwards"), std::string::npos);
  auto nan = c.Check(Rec(10, std::nan("")), "f", 4);
  EXPECT_EQ(nan.error().field, "gyro_x");
  EXPECT_EQ(nan.error().line, 4);
  auto absurd = c.Check(Rec(10, 0.0, 1e4), "f", 5);
  EXPECT_EQ(absurd.error().field, "accel_z");
  EXPECT_TRUE(c.Check(Rec(10), "f", 6).ok());
}

TEST(Validate, IncrementsAreJudgedAsRates) {
  ImuRecordChecker c(LoadOptions{}, GyroSignal::kAngleIncrement_rad, AccelSignal::kVelocityIncrement_mps);
  c.Accept(Rec(0, 0, 0));
  // 0.4 rad over 1 ms = 400 rad/s: absurd; 0.004 rad = 4 rad/s: fine.
  EXPECT_FALSE(c.Check(Rec(1'000'000, 0.4, 0.0098), "f", 2).ok());
  EXPECT_TRUE(c.Check(Rec(1'000'000, 0.004, 0.0098), "f", 2).ok());
}

TEST(Validate, RejectIsStrictOrTolerant) {
  LoadReport rep;
  LoadOptions strict;
  EXPECT_FALSE(Reject(BadInput("f", 3, "x", "bad"), strict, &rep).ok());
  EXPECT_TRUE(rep.skipped.empty());
  LoadOptions tol;
  tol.tolerant = true;
  EXPECT_TRUE(Reject(BadInput("f", 3, "x", "bad"), tol, &rep).ok());
  ASSERT_EQ(rep.skipped.size(), 1u);
  EXPECT_EQ(rep.skipped[0].line, 3);
}

TEST(Validate, GnssChecks) {
  GnssEpochChecker c{LoadOptions{}};
  GnssEpoch g;
  g.lat_rad = 1.0;
  EXPECT_TRUE(c.Check(g, "f", 1).ok());
  g.lat_rad = 91 * kDegToRad;
  EXPECT_EQ(c.Check(g, "f", 1).error().field, "latitude");
  g.lat_rad = 1.0;
  g.sigma_pos_enu_m.x() = -3;
  EXPECT_EQ(c.Check(g, "f", 1).error().field, "sigma_pos_e");
}

TEST(Validate, GapsAreFoundNotFilled) {
  Drive d;
  d.meta.imu_rate_hz = 100;
  for (int i = 0; i < 100; ++i) d.imu.records.push_back(Rec((i < 50 ? i : i + 20) * 10'000'000LL));
  for (int i = 0; i < 10; ++i) {
    GnssEpoch g;
    g.t_ns = (i < 5 ? i : i + 30) * kNsPerS;
    d.gnss.push_back(g);
  }
  LoadReport rep;
  FindGaps(d, LoadOptions{}, &rep);
  ASSERT_EQ(rep.imu_gaps.size(), 1u);
  EXPECT_EQ(rep.imu_gaps[0].index_after, 50u);
  EXPECT_NEAR(rep.imu_gaps[0].length_s(), 0.21, 1e-12);
  ASSERT_EQ(rep.gnss_gaps.size(), 1u);  // GNSS rate from the median (1 Hz)
  EXPECT_NEAR(rep.gnss_gaps[0].length_s(), 31.0, 1e-12);
  EXPECT_EQ(d.imu.records.size(), 100u);
}

}  // namespace
}  // namespace sinsid::io
