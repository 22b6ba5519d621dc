#pragma once
// Short simulated drives for replay tests (sinsid::sim), with truth.
#include <gtest/gtest.h>

#include <string>

#include "sinsid/replay/replay.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::test {

/// A FOG-grade drive: coarse 0-30 s, fine 30-150 s, then `drive_repeats` x
/// ~110 s of driving with turns and stops, IMU at `imu_rate_hz`, GNSS 1 Hz.
inline nlohmann::json ShortScenarioJson(uint64_t seed, int drive_repeats, double imu_rate_hz = 200.0) {
  nlohmann::json block = nlohmann::json::array({
      {{"type", "accelerate"}, {"duration_s", 10}, {"target_speed_mps", 12}},
      {{"type", "cruise"}, {"duration_s", 30}},
      {{"type", "turn"}, {"duration_s", 8}, {"angle_deg", 90}},
      {{"type", "cruise"}, {"duration_s", 20}},
      {{"type", "turn"}, {"duration_s", 10}, {"angle_deg", -60}},
      {{"type", "brake"}, {"duration_s", 8}, {"target_speed_mps", 0}},
      {{"type", "static"}, {"duration_s", 10}},
      {{"type", "accelerate"}, {"duration_s", 6}, {"target_speed_mps", 8}},
      {{"type", "turn"}, {"duration_s", 8}, {"angle_deg", 150}},
  });
  nlohmann::json segs = nlohmann::json::array({{{"type", "static"}, {"duration_s", 150}}});
  segs.push_back({{"repeat", drive_repeats}, {"segments", block}});
  return {
      {"name", "replay-test"},
      {"seed", seed},
      {"start", {{"lat_deg", 55.75}, {"lon_deg", 37.62}, {"h_m", 150.0}, {"heading_deg", 20.0}}},
      {"imu",
       {{"rate_hz", imu_rate_hz},
        {"output", "increments"},
        {"gyro", {{"gauss_markov", {{"sigma_deg_per_h", 0.2}, {"tau_s", 720}}}, {"angle_random_walk_deg_per_sqrt_h", 0.01}}},
        {"accel", {{"gauss_markov", {{"sigma_ug", 100}, {"tau_s", 960}}}, {"velocity_random_walk_ug_per_sqrt_hz", 20}}}}},
      {"gnss",
       {{"rate_hz", 1},
        {"position_sigma_enu_m", {1.0, 1.0, 2.0}},
        {"velocity_sigma_enu_mps", {0.05, 0.05, 0.1}},
        {"lever_arm_b_m", {0.5, 0.0, -1.0}}}},
      {"timing", {{"coarse_align_start_s", 0}, {"fine_align_start_s", 30}, {"navigation_start_s", 150}}},
      {"truth", {{"rate_hz", 10}}},
      {"motion", {{"transition_s", 1.0}, {"segments", segs}}},
  };
}

inline sim::SimulationResult Simulate(const nlohmann::json& j) {
  auto sc = sim::ParseScenario(j, "test-scenario");
  EXPECT_TRUE(sc.ok()) << (sc.ok() ? "" : sc.error().ToString());
  auto r = sim::Simulate(*sc);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().ToString());
  return std::move(*r);
}

inline replay::ReferenceTrajectory Reference(const sim::Truth& t) {
  replay::ReferenceTrajectory ref;
  for (const auto& r : t.records) {
    ref.t_ns.push_back(r.t_ns);
    ref.position.push_back({r.lat_rad, r.lon_rad, r.h_m});
    ref.v_enu_mps.emplace_back(r.v_enu_mps[0], r.v_enu_mps[1], r.v_enu_mps[2]);
    ref.q_n_b.emplace_back(r.q_n_b[0], r.q_n_b[1], r.q_n_b[2], r.q_n_b[3]);
  }
  return ref;
}

/// Replay configured for the simulated unit (GM model of the scenario).
inline replay::ReplayConfig ConfigFor() {
  replay::ReplayConfig c;
  c.filter.gyro_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(0.2 * kDegPerHToRadPerS), Vec3::Constant(720));
  c.filter.accel_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(100 * kUgToMps2), Vec3::Constant(960));
  c.filter.gyro_arw_rad_per_sqrt_s = Vec3::Constant(0.01 * kDegToRad / 60.0);
  c.filter.accel_vrw_mps_per_sqrt_s = Vec3::Constant(20e-6 * kStandardGravity_mps2);
  return c;
}

}  // namespace sinsid::test
