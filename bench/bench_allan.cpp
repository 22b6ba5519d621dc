// Allan deviation of 10^7 samples (one axis): octave and quarter-octave spacing.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "sinsid/noise/allan.hpp"

static void BM_Allan1e7(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> nd(0.0, 1e-3);
  std::vector<double> y(10'000'000);
  for (double& v : y) v = nd(rng);
  const int ppo = static_cast<int>(state.range(0));
  for (auto _ : state) {
    auto c = sinsid::noise::ComputeAllanDeviation(y.data(), y.size(), 100.0, {.points_per_octave = ppo});
    benchmark::DoNotOptimize(c);
  }
  state.SetLabel("points_per_octave=" + std::to_string(ppo));
}
BENCHMARK(BM_Allan1e7)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond)->Iterations(3);
