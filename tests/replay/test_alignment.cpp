// Alignment methods on simulated truth (issue 13): in-motion alignment of a
// MEMS car that is already driving, the auto choice and its reasons, a wide
// initial heading error, and the static heading against its theoretical limit
// eps_E / (Omega_ie cos lat).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "replay_test_util.hpp"

namespace sinsid::replay {
namespace {

// A MEMS unit in a car: gyro turn-on bias 360 deg/h, accel 3 mg; IMU 100 Hz,
// GNSS 5 Hz; antenna 0.8 m ahead of and 1.2 m above the IMU. 5 s at rest,
// then ~280 s of driving (15-25 m/s, four turns), a stop and 15 s at rest.
nlohmann::json MemsCarJson(uint64_t seed, double static_s = 5.0) {
  nlohmann::json segs = nlohmann::json::array({
      {{"type", "static"}, {"duration_s", static_s}},
      {{"type", "accelerate"}, {"duration_s", 10}, {"target_speed_mps", 15}},
      {{"type", "cruise"}, {"duration_s", 20}},
      {{"type", "turn"}, {"duration_s", 10}, {"angle_deg", 90}},
      {{"type", "cruise"}, {"duration_s", 30}},
      {{"type", "accelerate"}, {"duration_s", 10}, {"target_speed_mps", 25}},
      {{"type", "turn"}, {"duration_s", 11}, {"angle_deg", -60}},
      {{"type", "cruise"}, {"duration_s", 40}},
      {{"type", "brake"}, {"duration_s", 10}, {"target_speed_mps", 10}},
      {{"type", "turn"}, {"duration_s", 11}, {"angle_deg", 120}},
      {{"type", "accelerate"}, {"duration_s", 10}, {"target_speed_mps", 20}},
      {{"type", "cruise"}, {"duration_s", 60}},
      {{"type", "turn"}, {"duration_s", 11}, {"angle_deg", -90}},
      {{"type", "cruise"}, {"duration_s", 40}},
      {{"type", "stop"}, {"duration_s", 10}},
      {{"type", "static"}, {"duration_s", 15}},
  });
  return {
      {"name", "mems-car"},
      {"seed", seed},
      {"start", {{"lat_deg", 48.1}, {"lon_deg", 11.6}, {"h_m", 520.0}, {"heading_deg", 70.0}}},
      {"imu",
       {{"rate_hz", 100},
        {"output", "increments"},
        {"gyro",
         {{"turn_on_bias_sigma_deg_per_h", 360},
          {"gauss_markov", {{"sigma_deg_per_h", 30}, {"tau_s", 300}}},
          {"angle_random_walk_deg_per_sqrt_h", 0.3}}},
        {"accel",
         {{"turn_on_bias_sigma_ug", 3000},
          {"gauss_markov", {{"sigma_ug", 500}, {"tau_s", 300}}},
          {"velocity_random_walk_ug_per_sqrt_hz", 150}}}}},
      {"gnss",
       {{"rate_hz", 5},
        {"position_sigma_enu_m", {1.0, 1.0, 2.0}},
        {"velocity_sigma_enu_mps", {0.05, 0.05, 0.1}},
        {"lever_arm_b_m", {0.8, 0.0, -1.2}}}},
      {"truth", {{"rate_hz", 10}}},
      {"motion", {{"transition_s", 1.0}, {"segments", segs}}},
  };
}

ReplayConfig MemsConfig() {
  ReplayConfig c;
  c.filter.gyro_arw_rad_per_sqrt_s = Vec3::Constant(0.3 * kDegToRad / 60.0);
  c.filter.accel_vrw_mps_per_sqrt_s = Vec3::Constant(150e-6 * kStandardGravity_mps2);
  c.filter.gyro_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(360 * kDegPerHToRadPerS), Vec3::Constant(3000));
  c.filter.accel_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(3000 * kUgToMps2), Vec3::Constant(3000));
  return c;
}

const sim::SimulationResult& MemsCar() {
  static const sim::SimulationResult r = test::Simulate(MemsCarJson(1313));
  return r;
}

double Wrap180(double deg) { return std::remainder(deg, 360.0); }

// INS heading minus truth heading (deg) at the nav row nearest t_s.
double HeadingErrorAt(const ReplayResult& r, const sim::Truth& truth, double t_s) {
  size_t best = 0;
  for (size_t k = 0; k < r.nav.size(); ++k) {
    if (std::abs(r.nav[k].t_s - t_s) < std::abs(r.nav[best].t_s - t_s)) best = k;
  }
  const auto& row = r.nav.at(best);
  const auto& tr = truth.records.at(static_cast<size_t>(std::llround(row.t_s * truth.rate_hz)));
  return Wrap180(row.heading_deg - tr.heading_rad * kRadToDeg);
}

TEST(AlignInMotion, MemsCarAlreadyDrivingAlignsFromTheGnssCourse) {
  const auto& s = MemsCar();
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kInMotion;
  c.coarse_start_s = 30.0;  // handed over at 15 m/s
  c.nav_output_rate_hz = 0;
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& a = r->alignment;
  EXPECT_EQ(a.method, "in_motion");
  // Configured; the heading search kept the course (hypothesis 0).
  EXPECT_EQ(a.method_reason.rfind("configured; heading search: 12 hypotheses", 0), 0u) << a.method_reason;
  ASSERT_TRUE(a.heading_search.ran);
  EXPECT_EQ(a.heading_search.chosen, 0);
  EXPECT_GT(a.heading_search.posterior[0], 0.9);
  // The first GNSS window of alignment.window_s (1 s) after the start.
  EXPECT_GE(a.navigation_start_s, 30.9);
  EXPECT_LE(a.navigation_start_s, 31.5);
  // Honest: the errors against truth within 3 of the alignment's own sigmas.
  ASSERT_TRUE(a.has_truth);
  EXPECT_LT(std::abs(a.heading_error_arcmin / 60.0), 3.0 * a.heading_sigma_deg);
  EXPECT_LT(std::abs(a.pitch_error_arcsec / 3600.0), 3.0 * a.pitch_sigma_deg);
  EXPECT_LT(std::abs(a.roll_error_arcsec / 3600.0), 3.0 * a.roll_sigma_deg);
  // Tilt from the specific force with a 3 mg accel prior and 0.05 m/s over 1 s:
  // under a degree; heading dominated by the 2-deg sideslip prior.
  EXPECT_LT(a.pitch_sigma_deg, 1.0);
  EXPECT_GT(a.heading_sigma_deg, 1.9);
  EXPECT_LT(a.heading_sigma_deg, 3.0);
  // Converges: after the first turn the heading is known to a few tenths of a degree.
  EXPECT_LT(std::abs(HeadingErrorAt(*r, s.truth, 120.0)), 0.5);
  EXPECT_LT(std::abs(HeadingErrorAt(*r, s.truth, 280.0)), 0.5);
  EXPECT_LT(r->truth_horizontal_rms_m, 1.0);
  const auto& st = r->filter_stats;
  EXPECT_LT(st.updates_rejected, st.updates_accepted / 100);
  EXPECT_EQ(st.divergence_resets, 0);
}

// The MEMS car with its IMU yawed by mount_deg about body z that the drive
// does not declare (vehicle-frame vectors in the IMU frame: Rz(-mount)).
sim::SimulationResult MemsCarMountedAt(double mount_deg) {
  sim::SimulationResult s = MemsCar();
  const Mat3 R_imu_veh = Eigen::AngleAxisd(-mount_deg * kDegToRad, Vec3::UnitZ()).toRotationMatrix();
  for (auto& rec : s.drive.imu.records) {
    const Vec3 w = R_imu_veh * Vec3(rec.gyro[0], rec.gyro[1], rec.gyro[2]);
    const Vec3 f = R_imu_veh * Vec3(rec.accel[0], rec.accel[1], rec.accel[2]);
    for (int k = 0; k < 3; ++k) rec.gyro[k] = w[k], rec.accel[k] = f[k];
  }
  s.drive.meta.lever_arm_b_m = R_imu_veh * s.drive.meta.lever_arm_b_m;
  return s;
}

// The course can be far off the heading: an IMU mounted 25 deg off the
// vehicle's axis (a crab angle, an unknown mounting yaw) sees the velocity
// 25 deg off its x axis. Stated as a 30-deg sideslip sigma, the heading must
// converge from the GNSS velocity updates to the IMU's own heading (vehicle
// heading + 25 deg): the first-order error model carries that through the
// turns without rejecting the updates that correct it.
TEST(AlignInMotion, WideInitialHeadingErrorConverges) {
  const double mount_deg = 25.0;
  const sim::SimulationResult s = MemsCarMountedAt(mount_deg);
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kInMotion;
  c.coarse_start_s = 30.0;
  c.in_motion_sideslip_sigma_rad = 30.0 * kDegToRad;
  c.nav_output_rate_hz = 0;
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  // In IMU terms (truth heading + 25 deg) the start error is -25 deg (the course
  // is the vehicle's), and the filter must bring it to 0.
  const double e0 = r->alignment.heading_error_arcmin / 60.0 - mount_deg;
  EXPECT_NEAR(e0, -mount_deg, 3.0);
  EXPECT_LT(std::abs(e0), 3.0 * r->alignment.heading_sigma_deg);
  EXPECT_LT(std::abs(Wrap180(HeadingErrorAt(*r, s.truth, 120.0) - mount_deg)), 1.0);
  EXPECT_LT(std::abs(Wrap180(HeadingErrorAt(*r, s.truth, 280.0) - mount_deg)), 0.5);
  EXPECT_EQ(r->filter_stats.divergence_resets, 0);
  EXPECT_LT(r->filter_stats.updates_rejected, r->filter_stats.updates_accepted / 20);
}


// Beyond the small-angle model: IMU mounted 90, 180 (backwards) and -135 deg
// off the vehicle axis, so the course is that far from the IMU's heading.
// The heading search (a Gaussian sum of 12 filters about f_n, replay/
// heading_search.hpp) must pick the hypothesis within half a spacing (15 deg)
// of the truth, and the filter must then converge as in the 25-deg case.
class AlignHeadingSearch : public ::testing::TestWithParam<double> {};

TEST_P(AlignHeadingSearch, PicksTheRightHypothesisAndConverges) {
  const double mount_deg = GetParam();
  const sim::SimulationResult s = MemsCarMountedAt(mount_deg);
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kInMotion;
  c.coarse_start_s = 30.0;
  c.nav_output_rate_hz = 0;
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& hs = r->alignment.heading_search;
  ASSERT_TRUE(hs.ran);
  ASSERT_EQ(hs.posterior.size(), 12u);
  EXPECT_GT(hs.fixes, 250);  // 60 s of 5-Hz fixes
  EXPECT_LE(std::abs(Wrap180(hs.chosen_offset_deg - mount_deg)), 15.0 + 1e-9) << r->alignment.method_reason;
  EXPECT_GT(hs.posterior[hs.chosen], 0.5);
  // The start heading (chosen hypothesis) against the IMU's truth heading
  // (vehicle + mount), within 3 of its own sigma (pi / 12 = 15 deg).
  const double e0 = Wrap180(r->alignment.heading_error_arcmin / 60.0 - mount_deg);
  EXPECT_NEAR(r->alignment.heading_sigma_deg, 15.0, 0.5);
  EXPECT_LT(std::abs(e0), 3.0 * r->alignment.heading_sigma_deg);
  EXPECT_LT(std::abs(Wrap180(HeadingErrorAt(*r, s.truth, 120.0) - mount_deg)), 1.0);
  EXPECT_LT(std::abs(Wrap180(HeadingErrorAt(*r, s.truth, 280.0) - mount_deg)), 0.5);
  EXPECT_LT(r->truth_horizontal_rms_m, 1.5);
  EXPECT_EQ(r->filter_stats.divergence_resets, 0);
  EXPECT_LT(r->filter_stats.updates_rejected, r->filter_stats.updates_accepted / 20);
  std::printf("mount %+.0f deg: chosen %+.0f deg (posterior %.4f), start error %+.2f deg, at 120 s %+.3f, at 280 s %+.3f deg, "
              "horizontal rms %.2f m\n",
              mount_deg, hs.chosen_offset_deg, hs.posterior[hs.chosen], e0,
              Wrap180(HeadingErrorAt(*r, s.truth, 120.0) - mount_deg), Wrap180(HeadingErrorAt(*r, s.truth, 280.0) - mount_deg),
              r->truth_horizontal_rms_m);
}

INSTANTIATE_TEST_SUITE_P(MountYaw, AlignHeadingSearch, ::testing::Values(90.0, 180.0, -135.0));

// Identification holds the search's choice (forced_heading_hypothesis): the
// replay must then be the very same as the search that made it, bit for bit,
// without running the bank.
TEST(AlignHeadingSearch, HeldHypothesisReplaysExactlyAsTheSearchThatChoseIt) {
  const sim::SimulationResult s = MemsCarMountedAt(90.0);
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kInMotion;
  c.coarse_start_s = 30.0;
  c.nav_output_rate_hz = 0;
  c.outages = {{120.0, 20.0}};
  auto searched = Replay(s.drive, c);
  ASSERT_TRUE(searched.ok()) << searched.error().ToString();
  ASSERT_TRUE(searched->alignment.heading_search.ran);
  c.forced_heading_hypothesis = searched->alignment.heading_search.chosen;
  auto held = Replay(s.drive, c);
  ASSERT_TRUE(held.ok()) << held.error().ToString();
  EXPECT_TRUE(held->alignment.heading_search.held);
  EXPECT_TRUE(held->alignment.heading_search.posterior.empty());
  EXPECT_EQ(held->alignment.heading_search.chosen, searched->alignment.heading_search.chosen);
  EXPECT_EQ(held->innovation_objective, searched->innovation_objective);
  ASSERT_EQ(held->nav.size(), searched->nav.size());
  for (size_t k = 0; k < held->nav.size(); ++k) {
    ASSERT_EQ(held->nav[k].lat_deg, searched->nav[k].lat_deg) << k;
    ASSERT_EQ(held->nav[k].heading_deg, searched->nav[k].heading_deg) << k;
  }
  ASSERT_EQ(held->outages.size(), 1u);
  EXPECT_EQ(held->outages[0].end_circular_error_m, searched->outages[0].end_circular_error_m);
  c.forced_heading_hypothesis = 12;  // out of range
  EXPECT_FALSE(Replay(s.drive, c).ok());
}

// Without the search the 90-deg case is outside the small-angle error model:
// the heading does not come back (this is what the search is for).
TEST(AlignHeadingSearch, WithoutItA90DegreeCourseErrorDoesNotConverge) {
  const sim::SimulationResult s = MemsCarMountedAt(90.0);
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kInMotion;
  c.coarse_start_s = 30.0;
  c.nav_output_rate_hz = 0;
  c.heading_search = false;
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_FALSE(r->alignment.heading_search.ran);
  const double e280 = std::abs(Wrap180(HeadingErrorAt(*r, s.truth, 280.0) - 90.0));
  const bool failed = e280 > 5.0 || r->truth_horizontal_rms_m > 10.0 ||
                      r->filter_stats.updates_rejected > r->filter_stats.updates_accepted / 5;
  std::printf("mount 90 deg without the search: heading error at 280 s %.1f deg, horizontal rms %.1f m, %lld of %lld updates rejected\n",
              e280, r->truth_horizontal_rms_m, static_cast<long long>(r->filter_stats.updates_rejected),
              static_cast<long long>(r->filter_stats.updates_accepted + r->filter_stats.updates_rejected));
  EXPECT_TRUE(failed) << "heading error at 280 s " << e280 << " deg, horizontal rms " << r->truth_horizontal_rms_m;
}

TEST(AlignAuto, ChoosesInMotionWhenDrivingAndSaysWhy) {
  const auto& s = MemsCar();
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kAuto;
  c.record_series = false;
  // No timing anywhere: the automatic timing finds 5 s at rest, too short.
  auto r = Replay(s.drive, c);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->alignment.method, "in_motion");
  EXPECT_NE(r->alignment.method_reason.find("no static start"), std::string::npos) << r->alignment.method_reason;
  EXPECT_LT(r->alignment.navigation_start_s, 12.0);  // at 5 m/s, during the first acceleration
  // A stated timing whose coarse window is in motion: the window says so.
  c.coarse_start_s = 0;
  c.fine_start_s = 40;
  c.navigation_start_s = 60;
  auto m = Replay(s.drive, c);
  ASSERT_TRUE(m.ok()) << m.error().ToString();
  EXPECT_EQ(m->alignment.method, "in_motion");
  EXPECT_NE(m->alignment.method_reason.find("not at rest"), std::string::npos) << m->alignment.method_reason;
  EXPECT_GT(m->alignment.navigation_start_s, 40.0);
}

// Automatic timing: a FOG drive whose file states no timing diagram. The 150 s
// at rest are found; coarse over the first 30 s, fine to 1 s before moving.
TEST(AlignAuto, FindsTheStaticStartWhenNoTimingIsGiven) {
  sim::SimulationResult s = test::Simulate(test::ShortScenarioJson(32, 1));
  s.drive.meta.timing.present = false;
  ReplayConfig c = test::ConfigFor();
  c.alignment_method = AlignmentMethod::kAuto;
  c.record_series = false;
  auto r = Replay(s.drive, c);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->alignment.method, "static");
  EXPECT_NE(r->alignment.method_reason.find("automatic timing: 150"), std::string::npos) << r->alignment.method_reason;
  EXPECT_NEAR(r->alignment.navigation_start_s, 149.0, 1.01);
  EXPECT_LT(r->alignment.heading_sigma_deg, 2.0);
}

TEST(AlignAuto, MemsGyrosAtRestCannotGyrocompass) {
  const auto s = test::Simulate(MemsCarJson(1314, 120.0));
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kAuto;
  c.coarse_start_s = 0;
  c.fine_start_s = 30;
  c.navigation_start_s = 110;
  c.record_series = false;
  auto r = Replay(s.drive, c);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->alignment.method, "in_motion");
  EXPECT_NE(r->alignment.method_reason.find("gyrocompassing would give a heading sigma"), std::string::npos)
      << r->alignment.method_reason;
  EXPECT_GT(r->alignment.navigation_start_s, 120.0);  // waits for the speed
}

// Static alignment honesty: at rest the east drift eps_E and the heading error
// are one direction, so the heading cannot be better than
// sigma_drift / (Omega_ie cos lat) (the reported sigma, combined with the
// 2-deg coarse prior, sits just below it), and a real east drift turns the
// heading by eps_E / (Omega_ie cos lat).
TEST(AlignAuto, StaticFogAlignsWithHeadingAtItsTheoreticalLimit) {
  nlohmann::json j = test::ShortScenarioJson(31, 1);
  const double eps_x_dph = 0.3;  // constant x drift the replay does not know
  j["imu"]["gyro"]["calibration"] = {{"bias_deg_per_h", {eps_x_dph, 0.0, 0.0}}};
  j["imu"]["gyro"]["gauss_markov"] = {{"sigma_deg_per_h", 0.002}, {"tau_s", 720}};  // the known drift dominates
  const auto s = test::Simulate(j);
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = test::ConfigFor();
  c.alignment_method = AlignmentMethod::kAuto;
  c.record_series = false;
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& a = r->alignment;
  EXPECT_EQ(a.method, "static");
  EXPECT_NE(a.method_reason.find("static: at rest"), std::string::npos) << a.method_reason;
  const double lat = 55.75 * kDegToRad, psi = 20.0 * kDegToRad;
  const double omega_h_dph = earth::Ellipsoid::Wgs84().omega_ie_radps * std::cos(lat) / kDegPerHToRadPerS;
  // FRD body, level, heading psi: east = (sin psi, cos psi, 0) in body axes.
  const double eps_e_dph = eps_x_dph * std::sin(psi);
  const double limit_deg = 0.2 / omega_h_dph * kRadToDeg;  // drift prior 0.2 deg/h
  EXPECT_LE(a.heading_sigma_deg, limit_deg);
  EXPECT_GT(a.heading_sigma_deg, 0.6 * limit_deg);
  // Expected error: the coarse gyrocompass puts the whole eps_E / (Omega cos lat)
  // into the heading (T&W 10.2.1), and at rest the fine alignment cannot move it
  // (one direction): -41.7 arcmin here (east drift read as a heading to the west).
  const double expected_arcmin = -eps_e_dph / omega_h_dph * kRadToDeg * 60.0;
  EXPECT_NEAR(a.heading_error_arcmin, expected_arcmin, 0.1 * std::abs(expected_arcmin) + 1.0)
      << "heading sigma " << a.heading_sigma_deg << " deg, limit " << limit_deg;
  EXPECT_LT(std::abs(a.heading_error_arcmin / 60.0), 3.0 * a.heading_sigma_deg);
}

// Land-vehicle aiding (off by default): the non-holonomic constraint bounds
// the drift of a MEMS car through a 30-s GNSS outage at 20 m/s, and ZUPT holds
// it still through the final stop.
TEST(LandVehicleAiding, NhcAndZuptBoundTheOutageErrorOfAMemsCar) {
  const auto& s = MemsCar();
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = MemsConfig();
  c.alignment_method = AlignmentMethod::kInMotion;
  c.coarse_start_s = 30.0;
  c.record_series = false;
  c.outages = {{170.0, 30.0}, {276.0, 26.0}};  // cruise at 20 m/s; braking into the final stop, 15 s at rest
  auto plain = Replay(s.drive, c, &ref);
  c.nhc = true;
  auto nhc = Replay(s.drive, c, &ref);
  c.zupt = true;
  auto both = Replay(s.drive, c, &ref);
  ASSERT_TRUE(plain.ok() && nhc.ok() && both.ok());
  EXPECT_EQ(plain->nhc_updates, 0);
  EXPECT_GT(nhc->nhc_updates, 2000);
  EXPECT_EQ(nhc->zupt_updates, 0);
  EXPECT_GE(both->zupt_updates, 5);  // ~10 s at rest, 1-s windows
  const double e_plain = plain->outages[0].truth_end_circular_error_m;
  const double e_nhc = nhc->outages[0].truth_end_circular_error_m;
  EXPECT_LT(e_nhc, 0.5 * e_plain) << "30-s outage end error: " << e_plain << " m plain, " << e_nhc << " m with NHC";
  // The stop: with ZUPT the error at the end of the outage is that of when the car stopped.
  EXPECT_LT(both->outages[1].truth_end_circular_error_m, nhc->outages[1].truth_end_circular_error_m)
      << "stop outage: " << nhc->outages[1].truth_end_circular_error_m << " m NHC only, "
      << both->outages[1].truth_end_circular_error_m << " m with ZUPT";
  std::printf("30-s outage end error %.2f m plain, %.2f m NHC; stop outage %.2f m NHC, %.2f m NHC + ZUPT\n", e_plain,
              e_nhc, nhc->outages[1].truth_end_circular_error_m, both->outages[1].truth_end_circular_error_m);
}

}  // namespace
}  // namespace sinsid::replay
