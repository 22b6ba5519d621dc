// Validation: a perfect IMU simulated from the truth and replayed through the
// project's own mechanization reproduces the truth (docs/mechanization.md sec. 6).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "sim/replay_helper.hpp"
#include "sinsid/sim/scenario.hpp"

namespace sinsid::sim {
namespace {

using ins::IntegrationMethod;
using ins::NavFrame;

Segment Seg(SegmentKind k, double d) {
  Segment s;
  s.kind = k;
  s.duration_s = d;
  return s;
}

// An urban-like 30-minute drive: static start, accelerations, turns, stops, a
// climb and a roll, repeated blocks (the demo drive's manoeuvres).
std::vector<Segment> UrbanDrive30min() {
  std::vector<Segment> v;
  v.push_back(Seg(SegmentKind::kStatic, 60.0));
  for (int block = 0; block < 6; ++block) {
    Segment a = Seg(SegmentKind::kAccelerate, 10.0);
    a.accel_mps2 = 1.5;
    a.transition_s = 2.0;
    v.push_back(a);
    v.push_back(Seg(SegmentKind::kCruise, 40.0));
    Segment t = Seg(SegmentKind::kTurn, 8.0);
    t.turn_angle_rad = (block % 2 ? -90.0 : 90.0) * kDegToRad;
    t.transition_s = 2.0;
    t.roll_rad = 2.0 * kDegToRad;
    v.push_back(t);
    Segment c = Seg(SegmentKind::kClimb, 30.0);
    c.pitch_rad = 4.0 * kDegToRad;
    c.transition_s = 3.0;
    v.push_back(c);
    Segment b = Seg(SegmentKind::kBrake, 5.0);
    b.accel_mps2 = -1.0;
    b.transition_s = 1.0;
    v.push_back(b);
    Segment r = Seg(SegmentKind::kRoll, 10.0);
    r.roll_rad = 3.0 * kDegToRad;
    r.transition_s = 2.0;
    v.push_back(r);
    Segment t2 = Seg(SegmentKind::kTurn, 20.0);
    t2.yaw_rate_radps = 6.0 * kDegToRad;
    t2.transition_s = 3.0;
    v.push_back(t2);
    v.push_back(Seg(SegmentKind::kCruise, 90.0));
    Segment s = Seg(SegmentKind::kStop, 12.0);
    s.transition_s = 3.0;
    v.push_back(s);
    v.push_back(Seg(SegmentKind::kStatic, 45.0));
  }
  return v;  // 60 + 6 * 270 = 1680 s; padded below to 1800 s
}

SimulationResult RunPerfect(double rate_hz, std::vector<Segment> segs, double truth_rate_hz) {
  Scenario sc = PerfectScenario({55.75 * kDegToRad, 37.62 * kDegToRad, 180.0}, 30.0 * kDegToRad, rate_hz, segs);
  sc.truth_rate_hz = truth_rate_hz;
  sc.gnss_enabled = false;
  auto r = Simulate(sc);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().ToString());
  return std::move(r).value();
}

TEST(PerfectImu, ThirtyMinuteDriveAt200HzTwoSample) {
  auto segs = UrbanDrive30min();
  segs.push_back(Seg(SegmentKind::kStatic, 120.0));
  const auto t0 = std::chrono::steady_clock::now();
  const SimulationResult r = RunPerfect(200.0, segs, 1.0);
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_NEAR(NsToS(r.truth.records.back().t_ns), 1800.0, 1e-9);
  for (NavFrame frame : {NavFrame::Enu(), NavFrame::WanderAzimuth()}) {
    const test::ReplayErrors e =
        test::ReplayAgainstTruth(r, IntegrationMethod::kTwoSampleConingSculling, frame);
    std::printf("[perfect 200 Hz 30 min %s] max pos %.4g m (horiz %.4g), vel %.3g m/s, att %.3g urad; sim %.2f s\n",
                frame.is_wander_azimuth() ? "wander" : "ENU", e.max_pos_m, e.max_horiz_m, e.max_vel_mps,
                e.max_att_rad * 1e6, std::chrono::duration<double>(t1 - t0).count());
    EXPECT_LT(e.max_pos_m, 0.05);
    EXPECT_LT(e.max_vel_mps, 1e-4);
    EXPECT_LT(e.max_att_rad, 1e-7);
  }
  // The first-order method is visibly worse on the same data (it is first order).
  const test::ReplayErrors e1 = test::ReplayAgainstTruth(r, IntegrationMethod::kFirstOrder, NavFrame::Enu());
  std::printf("[perfect 200 Hz 30 min first-order] max pos %.4g m, vel %.3g m/s, att %.3g urad\n", e1.max_pos_m,
              e1.max_vel_mps, e1.max_att_rad * 1e6);
  EXPECT_GT(e1.max_pos_m, 10.0 * test::ReplayAgainstTruth(r, IntegrationMethod::kTwoSampleConingSculling,
                                                          NavFrame::Enu()).max_pos_m);
}

TEST(PerfectImu, ShortDriveAt1kHz) {
  auto segs = UrbanDrive30min();
  segs.resize(11);  // static + the first block (330 s)
  const SimulationResult r = RunPerfect(1000.0, segs, 10.0);
  const test::ReplayErrors e =
      test::ReplayAgainstTruth(r, IntegrationMethod::kTwoSampleConingSculling, NavFrame::Enu());
  std::printf("[perfect 1 kHz %.0f s] max pos %.4g m, vel %.3g m/s, att %.3g urad\n",
              NsToS(r.truth.records.back().t_ns), e.max_pos_m, e.max_vel_mps, e.max_att_rad * 1e6);
  EXPECT_LT(e.max_pos_m, 0.01);
  EXPECT_LT(e.max_vel_mps, 2e-5);
  EXPECT_LT(e.max_att_rad, 2e-8);
}

}  // namespace
}  // namespace sinsid::sim
