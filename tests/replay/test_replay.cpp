// Replay engine: runs on simulated data, determinism across runs and threads,
// no per-sample heap allocation, outage scoring, config errors.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <thread>

#include "replay_test_util.hpp"

// Allocation counter for this test executable (counts only while enabled).
// GCC cannot see that these replacements pair malloc with free.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
static std::atomic<bool> g_count{false};
static std::atomic<int64_t> g_allocs{0};
void* operator new(std::size_t n) {
  if (g_count.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace sinsid::replay {
namespace {

const sim::SimulationResult& Sim2() {
  static const sim::SimulationResult r = test::Simulate(test::ShortScenarioJson(7, 2));
  return r;
}

bool SameNav(const ReplayResult& a, const ReplayResult& b) {
  return a.nav.size() == b.nav.size() &&
         std::memcmp(a.nav.data(), b.nav.data(), a.nav.size() * sizeof(NavRow)) == 0 &&
         a.innovation_objective == b.innovation_objective;
}

TEST(Replay, SensorEstimatesStartInFineAlignment) {
  // Figs. 10-13: drift/bias estimates with sigma from the fine alignment
  // (30-150 s, 1 Hz) on, then at every GNSS epoch of navigation.
  auto r = Replay(Sim2().drive, test::ConfigFor());
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& e = r->sensor_estimates;
  ASSERT_GT(e.size(), 200u);
  size_t n_fine = 0;
  while (n_fine < e.size() && e[n_fine].navigation == 0) ++n_fine;
  EXPECT_GE(n_fine, 100u);
  EXPECT_LE(n_fine, 121u);
  EXPECT_GT(e.front().t_s, 30.0);
  EXPECT_LE(e[n_fine - 1].t_s, 150.0 + 1e-9);
  for (size_t i = n_fine; i < e.size(); ++i) EXPECT_EQ(e[i].navigation, 1);
  // Leveling makes the horizontal accelerometer biases unobservable at rest
  // but the vertical one and the horizontal gyro drifts converge: their sigma
  // shrinks during fine alignment.
  EXPECT_LT(e[n_fine - 1].accel_bias_sigma_ug.z(), 0.5 * e.front().accel_bias_sigma_ug.z());
  EXPECT_LT(e[n_fine - 1].gyro_drift_sigma_deg_per_h.x(), e.front().gyro_drift_sigma_deg_per_h.x());
}

TEST(Replay, NavigatesASimulatedDriveCloseToTruth) {
  const auto& s = Sim2();
  const ReferenceTrajectory ref = test::Reference(s.truth);
  auto r = Replay(s.drive, test::ConfigFor(), &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_GT(r->nav.size(), 1000u);
  // Aided navigation with 1 m GNSS: a few metres at most.
  EXPECT_LT(r->truth_horizontal_rms_m, 3.0);
  EXPECT_GT(r->truth_horizontal_rms_m, 0.0);
  EXPECT_EQ(r->filter_stats.divergence_resets, 0);
  // Alignment: tilt to a few arcmin, heading to a degree (short fine window).
  const auto& t0 = s.truth.records.at(static_cast<size_t>(150 * s.truth.rate_hz));
  EXPECT_NEAR(r->alignment.pitch_deg, t0.pitch_rad * kRadToDeg, 0.05);
  EXPECT_NEAR(r->alignment.roll_deg, t0.roll_rad * kRadToDeg, 0.05);
  double dh = r->alignment.heading_deg - t0.heading_rad * kRadToDeg;
  dh = std::remainder(dh, 360.0);
  EXPECT_LT(std::abs(dh), 1.0);
  EXPECT_GT(r->filter_stats.updates_accepted, 100);
}

TEST(Replay, IdenticalAcrossRunsAndThreads) {
  const auto& s = Sim2();
  const ReplayConfig c = test::ConfigFor();
  auto a = Replay(s.drive, c);
  auto b = Replay(s.drive, c);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(SameNav(*a, *b));
  // Two concurrent replays of the same (shared, const) drive.
  Expected<ReplayResult> t1 = Error{}, t2 = Error{};
  std::thread th1([&] { t1 = Replay(s.drive, c); });
  std::thread th2([&] { t2 = Replay(s.drive, c); });
  th1.join();
  th2.join();
  ASSERT_TRUE(t1.ok() && t2.ok());
  EXPECT_TRUE(SameNav(*a, *t1));
  EXPECT_TRUE(SameNav(*a, *t2));
}

// ReplayExecution::primary_thread changes how, never what: primary processing
// on its own thread (ring of increments) gives the same bits as inline, for
// every state count, with faults and outages, also when run concurrently.
TEST(Replay, PrimaryThreadGivesTheSameBits) {
  const auto& s = Sim2();
  for (int states : {15, 21, 33}) {
    ReplayConfig c = test::ConfigFor();
    c.states = states;
    c.outage_every_period_s = 60, c.outage_every_length_s = 20;
    auto inline_r = Replay(s.drive, c);
    auto piped = Replay(s.drive, c, nullptr, ReplayExecution{.primary_thread = true});
    ASSERT_TRUE(inline_r.ok() && piped.ok()) << states;
    EXPECT_TRUE(SameNav(*inline_r, *piped)) << states;
    ASSERT_EQ(inline_r->innovations.size(), piped->innovations.size());
    for (size_t k = 0; k < inline_r->innovations.size(); ++k) {
      EXPECT_EQ(0, std::memcmp(inline_r->innovations[k].nu.data(), piped->innovations[k].nu.data(), sizeof(Vec3)));
    }
    ASSERT_EQ(inline_r->sensor_estimates.size(), piped->sensor_estimates.size());
    EXPECT_EQ(inline_r->faults.size(), piped->faults.size());
    EXPECT_EQ(inline_r->outage_ds_rms_m, piped->outage_ds_rms_m);
    EXPECT_EQ(inline_r->nav_epochs, piped->nav_epochs);
  }
  // Two piped replays at once (four threads on the shared const drive).
  const ReplayConfig c = test::ConfigFor();
  auto a = Replay(s.drive, c);
  Expected<ReplayResult> t1 = Error{}, t2 = Error{};
  std::thread th1([&] { t1 = Replay(s.drive, c, nullptr, ReplayExecution{.primary_thread = true}); });
  std::thread th2([&] { t2 = Replay(s.drive, c, nullptr, ReplayExecution{.primary_thread = true}); });
  th1.join();
  th2.join();
  ASSERT_TRUE(a.ok() && t1.ok() && t2.ok());
  EXPECT_TRUE(SameNav(*a, *t1));
  EXPECT_TRUE(SameNav(*a, *t2));
  // A drive with exceptions for the ring between the threads: spikes, a
  // record back in time (dropped), NaN, and an invalid stretch longer than
  // the ring (every record of it crosses; the worker waits for room).
  {
    io::Drive bad = s.drive;
    auto& r = bad.imu.records;
    const size_t n = r.size();
    for (size_t i = 5000; i < n; i += 3001) r[i].gyro[i % 3] += 0.05;
    r[n / 2].t_ns = r[n / 2 - 1].t_ns;
    r[n / 3].accel[1] = std::nan("");
    bad.imu.status.clear();
    bad.imu.status.resize(n, 0);
    for (size_t i = n / 4; i < n / 4 + 3 * 4096; ++i) bad.imu.status[i] = io::kImuStatusGyroInvalid;
    auto x = Replay(bad, c);
    auto y = Replay(bad, c, nullptr, ReplayExecution{.primary_thread = true});
    ASSERT_TRUE(x.ok() && y.ok());
    EXPECT_TRUE(SameNav(*x, *y));
    ASSERT_EQ(x->faults.size(), y->faults.size());
    EXPECT_GT(x->faults.size(), 10u);
    for (size_t k = 0; k < x->faults.size(); ++k) {
      EXPECT_EQ(x->faults[k].sample_index, y->faults[k].sample_index);
      EXPECT_EQ(x->faults[k].duration_samples, y->faults[k].duration_samples);
    }
    ASSERT_EQ(x->innovations.size(), y->innovations.size());
    for (size_t k = 0; k < x->innovations.size(); ++k) {
      EXPECT_EQ(0, std::memcmp(x->innovations[k].nu.data(), y->innovations[k].nu.data(), sizeof(Vec3)));
    }
  }
  // An error after the pipeline started (the drive ends inside the
  // alignment) returns cleanly: the producer is stopped and joined.
  io::Drive cut = s.drive;
  cut.imu.records.resize(cut.imu.records.size() / 20);
  if (!cut.imu.temperature.empty()) cut.imu.temperature.resize(cut.imu.records.size());
  if (!cut.imu.status.empty()) cut.imu.status.resize(cut.imu.records.size());
  auto early = Replay(cut, c, nullptr, ReplayExecution{.primary_thread = true});
  auto early_inline = Replay(cut, c);
  EXPECT_FALSE(early.ok());
  ASSERT_FALSE(early_inline.ok());
  EXPECT_EQ(early.error().ToString(), early_inline.error().ToString());
}

// ReplayExecution::primary_in / primary_out (the identification's
// PrimaryCache): a replay that starts from recorded increments gives the bits
// of a full replay, for a config that differs downstream of primary
// processing; PrimaryKey tells the configs apart bit for bit.
TEST(Replay, PrimaryOutputReplaysGiveTheSameBits) {
  const auto& s = Sim2();
  ReplayConfig c = test::ConfigFor();
  c.calibration.gyro.scale_factor.z() = 300e-6;
  PrimaryOutput recorded;
  auto first = Replay(s.drive, c, nullptr, ReplayExecution{.primary_out = &recorded});
  ASSERT_TRUE(first.ok()) << first.error().ToString();
  EXPECT_GT(recorded.increments.size(), 1000u);
  EXPECT_EQ(recorded.faults.size(), first->faults.size());
  ReplayConfig c2 = c;  // another noise model: same primary output
  c2.filter.gyro_bias.sigma *= 3.0;
  c2.filter.accel_vrw_mps_per_sqrt_s *= 0.5;
  EXPECT_EQ(PrimaryKey(c), PrimaryKey(c2));
  auto full = Replay(s.drive, c2);
  auto reused = Replay(s.drive, c2, nullptr, ReplayExecution{.primary_in = &recorded});
  ASSERT_TRUE(full.ok() && reused.ok());
  EXPECT_TRUE(SameNav(*full, *reused));
  EXPECT_FALSE(SameNav(*first, *reused));  // the filter change does change the solution
  EXPECT_EQ(full->faults.size(), reused->faults.size());
  EXPECT_EQ(full->innovations.size(), reused->innovations.size());
  // Keys differ for a one-ulp change of a calibration value, and for a
  // primary-processing option.
  ReplayConfig c3 = c;
  c3.calibration.gyro.scale_factor.z() = std::nextafter(c.calibration.gyro.scale_factor.z(), 1.0);
  EXPECT_NE(PrimaryKey(c), PrimaryKey(c3));
  ReplayConfig c4 = c;
  c4.calibration.accel.bias_thermal.push_back(Vec3(1e-6, 0, 0));
  EXPECT_NE(PrimaryKey(c), PrimaryKey(c4));
  ReplayConfig c5 = c;
  c5.primary.spike.enabled = !c5.primary.spike.enabled;
  EXPECT_NE(PrimaryKey(c), PrimaryKey(c5));
}

TEST(Replay, NoHeapAllocationPerSample) {
  // Allocations must not grow with the number of IMU samples: compare a drive
  // with 2x the driving at the same rate (output vectors grow geometrically).
  const auto s4 = test::Simulate(test::ShortScenarioJson(7, 4));
  ReplayConfig c = test::ConfigFor();
  c.nav_output_rate_hz = 1.0;
  auto count = [&](const io::Drive& d) {
    g_allocs = 0;
    g_count = true;
    auto r = Replay(d, c);
    g_count = false;
    EXPECT_TRUE(r.ok());
    return g_allocs.load();
  };
  const int64_t n2 = count(Sim2().drive), n4 = count(s4.drive);
  const double samples2 = static_cast<double>(Sim2().drive.imu.records.size());
  const double samples4 = static_cast<double>(s4.drive.imu.records.size());
  RecordProperty("allocs_2", std::to_string(n2));
  RecordProperty("allocs_4", std::to_string(n4));
  EXPECT_LT(static_cast<double>(n4 - n2), 1e-3 * (samples4 - samples2)) << n2 << " vs " << n4;
  EXPECT_LT(n4 - n2, 64) << n2 << " vs " << n4;
}

TEST(Replay, OutagesAreScoredAgainstGnssAndTruth) {
  const auto& s = Sim2();
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = test::ConfigFor();
  c.outages = {{200.0, 10.0}, {300.0, 40.0}};
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->outages.size(), 2u);
  for (const auto& o : r->outages) {
    EXPECT_GE(o.gnss_epochs, static_cast<int>(o.length_s) - 1);
    EXPECT_GT(o.truth_end_circular_error_m, 0.0);
    EXPECT_GE(o.max_circular_error_m, o.end_circular_error_m);
  }
  // Free inertial error grows with outage length.
  EXPECT_GT(r->outages[1].truth_max_circular_error_m, r->outages[0].truth_max_circular_error_m);
  // Programmed outages: one every 100 s after navigation starts.
  c.outages.clear();
  c.outage_every_period_s = 100;
  c.outage_every_length_s = 20;
  auto p = Replay(s.drive, c);
  ASSERT_TRUE(p.ok());
  ASSERT_GE(p->outages.size(), 2u);
  EXPECT_DOUBLE_EQ(p->outages[0].start_s, 250.0);
  EXPECT_DOUBLE_EQ(p->outages[1].start_s, 350.0);
}

// The RTS smoother (output_smoothed) over the same drive: inside a 40 s
// outage the smoothed solution is tied to the fixes on both sides, so its
// largest error against truth is far below the filter's free-inertial one.
TEST(Replay, RtsSmootherBridgesAnOutage) {
  const auto& s = Sim2();
  const ReferenceTrajectory ref = test::Reference(s.truth);
  ReplayConfig c = test::ConfigFor();
  c.outages = {{300.0, 40.0}};
  c.output_smoothed = true;
  auto r = Replay(s.drive, c, &ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->outages.size(), 1u);
  EXPECT_NEAR(static_cast<double>(r->nav_smoothed.size()), static_cast<double>(r->nav.size()), 2.0);
  const double filtered_max = r->outages[0].truth_max_circular_error_m;
  std::printf("outage max vs truth: filtered %.3f m, smoothed %.3f m; horizontal RMS %.3f -> %.3f m\n", filtered_max,
              r->truth_smoothed_outage_max_m, r->truth_horizontal_rms_m, r->truth_smoothed_horizontal_rms_m);
  EXPECT_GT(r->truth_smoothed_outage_max_m, 0.0);
  EXPECT_LT(r->truth_smoothed_outage_max_m, 0.5 * filtered_max);
  EXPECT_LT(r->truth_smoothed_horizontal_rms_m, r->truth_horizontal_rms_m);
  // The forward solution does not depend on whether the smoother ran.
  c.output_smoothed = false;
  auto f = Replay(s.drive, c, &ref);
  ASSERT_TRUE(f.ok());
  EXPECT_TRUE(SameNav(*r, *f));
  EXPECT_TRUE(f->nav_smoothed.empty());
}

TEST(Replay, BadConfigNamesTheKey) {
  auto c = ReplayConfigFromJson(nlohmann::json::parse(R"({"states": 16})"), "cfg.json");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().field, "states");
  auto u = ReplayConfigFromJson(nlohmann::json::parse(R"({"filtre": {}})"), "cfg.json");
  ASSERT_FALSE(u.ok());
  EXPECT_EQ(u.error().field, "filtre");
  EXPECT_EQ(u.error().ExitStatus(), 2);
  auto f = ReplayConfigFromJson(nlohmann::json::parse(R"({"filter": {"gyro_bias_tau_s": "x"}})"), "cfg.json");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().ToString().find("gyro_bias_tau_s"), std::string::npos) << f.error().ToString();
}

TEST(Replay, ResolvedConfigLoadsBack) {
  ReplayConfig c = test::ConfigFor();
  c.states = 21;
  c.outages = {{10, 5}};
  auto back = ReplayConfigFromJson(ToJson(c), "resolved");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(back->states, 21);
  EXPECT_EQ(ToJson(*back).dump(), ToJson(c).dump());
}

}  // namespace
}  // namespace sinsid::replay
