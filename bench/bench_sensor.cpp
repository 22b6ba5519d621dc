// Primary processing throughput: ns per raw sample, 1 kHz -> 100 Hz, six
// channels. The replay budget is 0.5 s per hour of 1-kHz data (~140 ns per
// raw sample) in total, <= 60 ns of it for the primary processing with the
// robust filter on (docs/primary-processing.md §9).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "sinsid/sensor/primary_processing.hpp"

namespace {

using namespace sinsid;

struct Input {
  std::vector<io::ImuRecord> records;
  std::vector<io::ImuTemperature> temps;
};

const Input& MakeInput() {
  static const Input in = [] {
    Input d;
    const int n = 200'000;
    d.records.resize(n);
    d.temps.resize(n);
    std::mt19937_64 rng(42);
    std::normal_distribution<double> g(0.0, 1.0);
    for (int i = 0; i < n; ++i) {
      auto& r = d.records[i];
      r.t_ns = static_cast<TimeNs>(i) * 1'000'000;
      const double t = i * 1e-3;
      for (int k = 0; k < 3; ++k) {
        r.gyro[k] = 0.1 * std::sin(0.5 * t + k) + 1e-3 * g(rng);
        r.accel[k] = (k == 2 ? -9.8 : 0.0) + 0.5 * std::sin(0.3 * t + k) + 1e-2 * g(rng);
        d.temps[i].gyro_degC[k] = static_cast<float>(20.0 + 10.0 * t / 200.0);  // slow drift
        d.temps[i].accel_degC[k] = d.temps[i].gyro_degC[k];
      }
      if (i % 1000 == 500) r.gyro[i % 3] += 0.1;  // a spike per second
    }
    return d;
  }();
  return in;
}

void RunPrimary(benchmark::State& state, const sensor::PrimaryProcessingConfig& c, bool with_temperature) {
  const Input& in = MakeInput();
  sensor::ImuStreamInfo s;
  s.raw_rate_hz = 1000.0;
  s.q_b_s = Quat(Eigen::AngleAxisd(0.1, Vec3::UnitZ()));
  sensor::ImuCalibration cal;
  cal.gyro.bias_thermal = {Vec3(1e-7, 2e-7, 3e-7)};
  cal.gyro.scale_factor = Vec3(1e-4, -1e-4, 2e-4);
  auto p = sensor::PrimaryProcessor::Create(c, s, cal);
  if (!p.ok()) {
    state.SkipWithError(p.error().ToString().c_str());
    return;
  }
  sensor::NavIncrement inc;
  double sink = 0.0;
  for (auto _ : state) {
    p->Reset();
    for (size_t i = 0; i < in.records.size(); ++i) {
      if (p->Push(in.records[i], with_temperature ? &in.temps[i] : nullptr, 0, &inc)) sink += inc.increment.dt_s;
    }
    benchmark::DoNotOptimize(sink);
  }
  const double samples = static_cast<double>(state.iterations()) * static_cast<double>(in.records.size());
  state.SetItemsProcessed(static_cast<int64_t>(samples));
  state.counters["ns_per_sample"] =
      benchmark::Counter(samples * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_Primary_FullRobustFilter(benchmark::State& state) {
  RunPrimary(state, sensor::PrimaryProcessingConfig{}, true);
}
void BM_Primary_FullRobustFilterNoTemperature(benchmark::State& state) {
  RunPrimary(state, sensor::PrimaryProcessingConfig{}, false);
}
void BM_Primary_FilterAndSmoothing(benchmark::State& state) {
  sensor::PrimaryProcessingConfig c;
  c.smoothing.enabled = true;
  c.smoothing.structure = sensor::SmootherStructure::kKalman;
  c.smoothing.order = 2;
  RunPrimary(state, c, true);
}
void BM_Primary_CalibrationAndDecimationOnly(benchmark::State& state) {
  sensor::PrimaryProcessingConfig c;
  c.robust_filter_enabled = false;
  RunPrimary(state, c, true);
}

BENCHMARK(BM_Primary_FullRobustFilter)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Primary_FullRobustFilterNoTemperature)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Primary_FilterAndSmoothing)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Primary_CalibrationAndDecimationOnly)->Unit(benchmark::kMillisecond);

}  // namespace
