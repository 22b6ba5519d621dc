// Scenario parsing (errors name the key), determinism, error injection on data.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "common/test_paths.hpp"
#include "sinsid/sim/motion.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::sim {
namespace {

using nlohmann::json;

json Minimal() {
  return json::parse(R"({
    "name": "t", "seed": 5,
    "start": {"lat_deg": 55.75, "lon_deg": 37.6, "h_m": 150, "heading_deg": 45},
    "imu": {"rate_hz": 100,
      "gyro": {"gauss_markov": {"sigma_deg_per_h": 0.2, "tau_s": 720}, "angle_random_walk_deg_per_sqrt_h": 0.01,
               "turn_on_bias_sigma_deg_per_h": 0.1,
               "calibration": {"scale_factor_ppm": [100, -50, 30], "misalignment_arcsec": {"x_y_arcsec": 20}}},
      "accel": {"gauss_markov": {"sigma_ug": 100, "tau_s": 960}, "velocity_random_walk_ug_per_sqrt_hz": 20},
      "temperature": {"start_degC": 20, "final_degC": 35, "tau_s": 600},
      "faults": [{"type": "spike", "sensor": "gyro", "axis": "z", "t_s": 5.0, "magnitude_deg_per_s": 3},
                 {"type": "dropout", "t_s": 8.0, "duration_s": 0.05}]},
    "gnss": {"rate_hz": 1, "lever_arm_b_m": [1.0, 0.2, -1.5], "outages": [{"start_s": 20, "end_s": 25}],
             "urban": {"start_s": 30, "mean_available_s": 10, "mean_outage_s": 3},
             "outliers": {"probability": 0.1, "magnitude_m": 30}},
    "timing": {"coarse_align_start_s": 0, "fine_align_start_s": 2, "navigation_start_s": 10},
    "truth": {"rate_hz": 10},
    "motion": {"transition_s": 1.0, "segments": [
      {"type": "static", "duration_s": 10},
      {"type": "accelerate", "duration_s": 5, "target_speed_mps": 10},
      {"repeat": 2, "segments": [{"type": "turn", "duration_s": 6, "angle_deg": 90},
                                 {"type": "cruise", "duration_s": 20}]},
      {"type": "climb", "duration_s": 10, "vertical_rate_mps": 0.5},
      {"type": "stop", "duration_s": 6},
      {"type": "static", "duration_s": 10}]}
  })");
}

TEST(Scenario, ParsesAndResolvesUnits) {
  auto s = ParseScenario(Minimal(), "t.json");
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->segments.size(), 9u);  // repeat expanded
  EXPECT_NEAR(s->gyro.gauss_markov.sigma.x(), 0.2 * kDegToRad / 3600.0, 1e-18);
  EXPECT_NEAR(s->gyro.white_noise_density.y(), 0.01 * kDegToRad / 60.0, 1e-18);
  EXPECT_NEAR(s->accel.white_noise_density.z(), 20e-6 * 9.80665, 1e-15);
  EXPECT_NEAR(s->gyro.calibration.misalignment(0, 1), 20.0 * kArcsecToRad, 1e-18);
  EXPECT_NEAR(s->duration_s(), 10 + 5 + 52 + 10 + 6 + 10, 1e-12);
  const json r = ResolvedScenarioJson(*s);
  EXPECT_NEAR(r["imu"]["gyro"]["gauss_markov"]["sigma_deg_per_h"][0].get<double>(), 0.2, 1e-12);
  EXPECT_NEAR(r["imu"]["gyro"]["gauss_markov"]["sigma_radps"][0].get<double>(), 0.2 * kDegPerHToRadPerS, 1e-18);
}

void ExpectErrorNames(json j, const std::string& field) {
  auto s = ParseScenario(j, "bad.json");
  ASSERT_FALSE(s.ok()) << "expected an error naming " << field;
  EXPECT_EQ(s.error().field, field) << s.error().ToString();
  EXPECT_EQ(s.error().file.rfind("bad.json", 0), 0u) << s.error().file;
  EXPECT_EQ(s.error().ExitStatus(), 2);
}

TEST(Scenario, ErrorsNameTheKey) {
  json j = Minimal();
  j["imu"]["gyro"]["gauss_markov"]["tau_s"] = -1;
  ExpectErrorNames(j, "imu.gyro.gauss_markov.tau_s");
  j = Minimal();
  j["motion"]["segments"][1]["duration"] = 3;  // typo
  ExpectErrorNames(j, "motion.segments[1].duration");
  j = Minimal();
  j["motion"]["segments"][2]["segments"][0].erase("angle_deg");
  ExpectErrorNames(j, "motion.segments[2].segments[0].yaw_rate_deg_per_s");
  j = Minimal();
  j["motion"]["segments"][0]["type"] = "hover";
  ExpectErrorNames(j, "motion.segments[0].type");
  j = Minimal();
  j["start"].erase("lat_deg");
  ExpectErrorNames(j, "start.lat_deg");
  j = Minimal();
  j["gnss"]["rate_hz"] = 3;  // 100 Hz is not a multiple of 3 Hz
  ExpectErrorNames(j, "gnss.rate_hz");
  j = Minimal();
  j["imu"]["gyro"]["quantum_deg_per_s"] = 0.01;  // rate quantum with increment output
  ExpectErrorNames(j, "imu.gyro.quantum_deg_per_s");
  j = Minimal();
  j["imu"]["faults"][0]["axis"] = "w";
  ExpectErrorNames(j, "imu.faults[0].axis");
  j = Minimal();
  j["imu"]["gyro"]["calibration"]["bias_ug"] = {1, 2, 3};  // accel key in the gyro calibration
  ExpectErrorNames(j, "bias_ug");
  j = Minimal();
  j["gnss"]["outages"][0]["end_s"] = 10;
  ExpectErrorNames(j, "gnss.outages[0].end_s");
  // Semantic error found when building the motion: static while moving.
  j = Minimal();
  ASSERT_EQ(j["motion"]["segments"][4]["type"], "stop");
  j["motion"]["segments"].erase(j["motion"]["segments"].begin() + 4);  // remove the stop
  auto s = ParseScenario(j, "bad.json");
  ASSERT_TRUE(s.ok());
  auto r = Simulate(*s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "motion.segments[4].type");  // JSON path, not the expanded index
}

std::string DriveBytes(const SimulationResult& r) {
  std::string b(reinterpret_cast<const char*>(r.drive.imu.records.data()),
                r.drive.imu.records.size() * sizeof(io::ImuRecord));
  for (const auto& g : r.drive.gnss) {
    b.append(reinterpret_cast<const char*>(&g.t_ns), 8);
    b.append(reinterpret_cast<const char*>(&g.lat_rad), 24);
  }
  b.append(reinterpret_cast<const char*>(r.truth.records.data()), r.truth.records.size() * sizeof(TruthRecord));
  return b;
}

TEST(Simulator, DeterministicPerSeedAndStreamsIndependent) {
  auto s = ParseScenario(Minimal(), "t.json");
  ASSERT_TRUE(s.ok());
  auto a = Simulate(*s), b = Simulate(*s);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  ASSERT_TRUE(b.ok()) << b.error().ToString();
  EXPECT_EQ(DriveBytes(*a), DriveBytes(*b));
  Scenario s2 = *s;
  s2.seed = 6;
  auto c = Simulate(s2);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(DriveBytes(*a), DriveBytes(*c));
  // Switching the accelerometer noise off leaves the gyro realization unchanged.
  Scenario s3 = *s;
  s3.accel.white_noise_density.setZero();
  auto d = Simulate(s3);
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->drive.imu.records.size(), a->drive.imu.records.size());
  bool accel_differs = false;
  for (size_t i = 0; i < a->drive.imu.records.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(a->drive.imu.records[i].gyro[k], d->drive.imu.records[i].gyro[k]);
      accel_differs |= a->drive.imu.records[i].accel[k] != d->drive.imu.records[i].accel[k];
    }
  }
  EXPECT_TRUE(accel_differs);
}

TEST(Simulator, FaultsOutagesAndLeverArmOnData) {
  auto s = ParseScenario(Minimal(), "t.json");
  ASSERT_TRUE(s.ok());
  auto r = Simulate(*s);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& imu = r->drive.imu;
  ASSERT_EQ(imu.status.size(), imu.records.size());
  ASSERT_EQ(imu.temperature.size(), imu.records.size());
  // Dropout of 0.05 s at 100 Hz: 5 samples missing, a time gap of 60 ms.
  const size_t n_expected = static_cast<size_t>(std::llround(s->duration_s() * 100.0)) - 5;
  EXPECT_EQ(imu.records.size(), n_expected);
  int gaps = 0, flagged = 0;
  for (size_t i = 1; i < imu.records.size(); ++i) {
    if (imu.records[i].t_ns - imu.records[i - 1].t_ns > 10'000'001) {
      ++gaps;
      EXPECT_EQ(imu.records[i].t_ns - imu.records[i - 1].t_ns, 60'000'000);
      EXPECT_TRUE(imu.status[i] & io::kImuStatusSimulatedFault);
    }
    if (imu.status[i] & io::kImuStatusSimulatedFault) ++flagged;
  }
  EXPECT_EQ(gaps, 1);
  EXPECT_EQ(flagged, 2);  // the spike sample and the first sample after the dropout
  // The spike: +3 deg/s on z at t = 5 s, visible against its neighbours.
  for (size_t i = 1; i + 1 < imu.records.size(); ++i) {
    if (imu.records[i].t_ns == 5 * kNsPerS) {
      EXPECT_TRUE(imu.status[i] & io::kImuStatusSimulatedFault);
      const double jump = imu.records[i].gyro[2] - 0.5 * (imu.records[i - 1].gyro[2] + imu.records[i + 1].gyro[2]);
      EXPECT_NEAR(jump, 3.0 * kDegToRad * 0.01, 1e-6);
    }
  }
  // Temperature follows the warm-up profile.
  EXPECT_NEAR(imu.temperature.back().gyro_degC[0], s->temperature.At(NsToS(imu.records.back().t_ns)), 1e-4);
  // GNSS: no epochs inside the explicit outage; antenna offset by the lever arm.
  for (const auto& g : r->drive.gnss) EXPECT_FALSE(NsToS(g.t_ns) >= 20.0 && NsToS(g.t_ns) < 25.0);
  EXPECT_GT(r->truth.gnss_outages.size(), 1u);  // explicit + urban
  EXPECT_FALSE(r->truth.gnss_outlier_t_ns.empty());
  // Metadata from the scenario.
  EXPECT_TRUE(r->drive.meta.timing.present);
  EXPECT_EQ(r->drive.meta.timing.navigation_start_ns, 10 * kNsPerS);
  ASSERT_TRUE(r->drive.meta.initial_alignment_position.has_value());
  EXPECT_EQ(r->drive.meta.initial_alignment_position->lat_rad, s->start.lat_rad);
  EXPECT_EQ(r->drive.meta.lever_arm_b_m, Vec3(1.0, 0.2, -1.5));
  // Truth records at 10 Hz from t = 0, realized errors recorded.
  EXPECT_EQ(r->truth.records[1].t_ns, 100'000'000);
  EXPECT_NE(r->truth.records[5].gyro_gm_radps[0], 0.0);
  EXPECT_NE(r->truth.gyro_turn_on_bias_radps.x(), 0.0);
}

TEST(Simulator, PerfectGnssAntennaIsImuPlusLeverArm) {
  std::vector<Segment> segs(2);
  segs[0].kind = SegmentKind::kAccelerate, segs[0].duration_s = 10, segs[0].accel_mps2 = 1.0;
  segs[1].kind = SegmentKind::kTurn, segs[1].duration_s = 10, segs[1].yaw_rate_radps = 0.2;
  Scenario s = PerfectScenario({0.5, 0.3, 10.0}, 0.0, 100.0, segs);
  s.gnss.lever_arm_b_m = Vec3(2.0, -1.0, -1.5);
  auto r = Simulate(s);
  ASSERT_TRUE(r.ok());
  const earth::Ellipsoid w = earth::Ellipsoid::Wgs84();
  ASSERT_EQ(r->drive.gnss.size(), r->truth.records.size());  // 1 Hz both
  for (size_t i = 0; i < r->drive.gnss.size(); ++i) {
    const auto& g = r->drive.gnss[i];
    const auto& t = r->truth.records[i];
    const ins::NavState ts = r->truth.StateAt(i);
    const Vec3 d_e = earth::GeodeticToEcef(w, {g.lat_rad, g.lon_rad, g.h_m}) -
                     earth::GeodeticToEcef(w, {t.lat_rad, t.lon_rad, t.h_m});
    const Vec3 d_n = earth::R_e_n(t.lat_rad, t.lon_rad).transpose() * d_e;
    EXPECT_NEAR((d_n - ts.q_n_b * s.gnss.lever_arm_b_m).norm(), 0.0, 1e-6);
  }
}

TEST(TruthFile, RoundTripAndNoOverwrite) {
  auto s = ParseScenario(Minimal(), "t.json");
  ASSERT_TRUE(s.ok());
  auto r = Simulate(*s);
  ASSERT_TRUE(r.ok());
  const auto dir = test::ScratchDir("truth_file");
  const std::string path = (dir / "t.truth").string();
  ASSERT_TRUE(WriteTruth(r->truth, path, false).ok());
  EXPECT_FALSE(WriteTruth(r->truth, path, false).ok());  // exists
  EXPECT_TRUE(WriteTruth(r->truth, path, true).ok());
  auto t = ReadTruth(path);
  ASSERT_TRUE(t.ok()) << t.error().ToString();
  ASSERT_EQ(t->records.size(), r->truth.records.size());
  EXPECT_EQ(std::memcmp(t->records.data(), r->truth.records.data(), t->records.size() * sizeof(TruthRecord)), 0);
  EXPECT_EQ(t->faults.size(), 2u);
  EXPECT_EQ(t->gyro_turn_on_bias_radps, r->truth.gyro_turn_on_bias_radps);
  EXPECT_EQ(t->scenario_resolved, r->truth.scenario_resolved);
  // Corruption is detected.
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-100, std::ios::end);
    f.put('\x7f');
  }
  EXPECT_FALSE(ReadTruth(path).ok());
  EXPECT_TRUE(WriteTruthCsv(r->truth, (dir / "t.csv").string(), false).ok());
}

}  // namespace
}  // namespace sinsid::sim

namespace sinsid::sim {
namespace {

TEST(DemoScenario, ParsesAndFollowsThePaperTimingDiagram) {
  auto s = LoadScenarioFile((test::SourceDir() / "datasets/demo/scenario.json").string());
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  EXPECT_EQ(s->imu_rate_hz, 1000.0);
  EXPECT_EQ(s->gnss.rate_hz, 1.0);
  EXPECT_EQ(s->timing.fine_align_start_ns, 100 * kNsPerS);
  EXPECT_EQ(s->timing.navigation_start_ns, 600 * kNsPerS);
  EXPECT_GE(s->duration_s() - 600.0, 30 * 60.0);  // at least 30 minutes of navigation
  EXPECT_EQ(s->segments.front().kind, SegmentKind::kStatic);
  EXPECT_GE(s->segments.front().duration_s, 600.0);  // static through both alignment stages
  EXPECT_NEAR(s->gyro.gauss_markov.tau_s.x(), 720.0, 0);
  EXPECT_NEAR(s->accel.gauss_markov.tau_s.x(), 960.0, 0);
  EXPECT_EQ(s->source_sha256.size(), 64u);
  EXPECT_TRUE(MotionProfile::Build(s->segments, s->start_heading_rad, "demo").ok());
}

}  // namespace
}  // namespace sinsid::sim
