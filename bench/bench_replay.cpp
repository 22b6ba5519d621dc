// Full replay cost (primary processing + alignment + mechanization + KF) on
// the demo drive (2702 s of 1 kHz IMU, 1 Hz GNSS), reported per hour of data.
#include <benchmark/benchmark.h>

#include <map>
#include <stdexcept>

#include "sinsid/replay/replay.hpp"
#include "sinsid/sim/simulator.hpp"

#ifndef SINSID_SOURCE_DIR
#define SINSID_SOURCE_DIR "."
#endif

namespace {

using namespace sinsid;

const io::Drive& DemoDrive(double imu_rate_hz) {
  static std::map<double, io::Drive> cache;
  auto it = cache.find(imu_rate_hz);
  if (it != cache.end()) return it->second;
  auto sc = sim::LoadScenarioFile(std::string(SINSID_SOURCE_DIR) + "/datasets/demo/scenario.json");
  if (!sc) throw std::runtime_error(sc.error().ToString());
  sc->imu_rate_hz = imu_rate_hz;
  sc->faults.clear();  // fault times may not sit on the lower-rate grid
  auto r = sim::Simulate(*sc);
  if (!r) throw std::runtime_error(r.error().ToString());
  return cache.emplace(imu_rate_hz, std::move(r->drive)).first->second;
}

void Run(benchmark::State& state, double imu_rate_hz, int states, double cov_rate_hz, int decimation_hz) {
  const io::Drive& d = DemoDrive(imu_rate_hz);
  replay::ReplayConfig c;
  c.states = states;
  c.filter.covariance_dt_s = 1.0 / cov_rate_hz;
  c.primary.decimation.nav_rate_hz = decimation_hz;
  c.nav_output_rate_hz = 1.0;
  for (auto _ : state) {
    auto r = replay::Replay(d, c);
    if (!r) {
      state.SkipWithError(r.error().ToString().c_str());
      break;
    }
    benchmark::DoNotOptimize(r->innovation_objective);
  }
  const double hours = NsToS(d.imu.records.back().t_ns - d.imu.records.front().t_ns) / 3600.0;
  state.counters["s_per_hour"] = benchmark::Counter(hours, benchmark::Counter::kIsIterationInvariantRate |
                                                               benchmark::Counter::kInvert);
  state.counters["ns_per_imu_sample"] = benchmark::Counter(
      static_cast<double>(d.imu.records.size()) * 1e-9,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

// The targets: 1 h of 1 kHz IMU, covariance at 10 Hz: 15 states <= 0.5 s,
// + scale factors and misalignments (33 states) <= 1.0 s.
void BM_Replay1kHz_15states_cov10Hz(benchmark::State& s) { Run(s, 1000, 15, 10, 100); }
void BM_Replay1kHz_33states_cov10Hz(benchmark::State& s) { Run(s, 1000, 33, 10, 100); }
// KF-GINS style: 200 Hz IMU, mechanization and covariance every sample.
void BM_Replay200Hz_15states_covEverySample(benchmark::State& s) { Run(s, 200, 15, 200, 200); }
BENCHMARK(BM_Replay1kHz_15states_cov10Hz)->Unit(benchmark::kMillisecond)->MinTime(3.0);
BENCHMARK(BM_Replay1kHz_33states_cov10Hz)->Unit(benchmark::kMillisecond)->MinTime(3.0);
BENCHMARK(BM_Replay200Hz_15states_covEverySample)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace
