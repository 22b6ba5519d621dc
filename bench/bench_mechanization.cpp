// ns per IMU sample of Mechanization::Update (docs/mechanization.md sec. 5).
// Run: sinsid_bench --benchmark_filter=Mechanization
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace {

using sinsid::Vec3;
using namespace sinsid::ins;

// A block of realistic 1 kHz increments (gravity, Earth rate, vibration).
std::vector<ImuIncrement> MakeIncrements(size_t n) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> nd;
  std::vector<ImuIncrement> v(n);
  for (size_t k = 0; k < n; ++k) {
    v[k].t_ns = static_cast<sinsid::TimeNs>(k + 1) * 1'000'000;
    v[k].dt_s = 1e-3;
    v[k].dtheta_b_rad = Vec3(1e-6 * nd(rng), 1e-6 * nd(rng), 2e-4 + 1e-6 * nd(rng));
    v[k].dv_b_mps = Vec3(1e-3 * nd(rng), 1e-3 * nd(rng), -9.81e-3 + 1e-3 * nd(rng));
  }
  return v;
}

void Run(benchmark::State& st, IntegrationMethod m, NavFrame f) {
  const auto inc = MakeIncrements(4096);
  Mechanization mech(sinsid::earth::Ellipsoid::Wgs84(), m, f);
  NavState s0;
  s0.lat_rad = 0.97;
  s0.lon_rad = 0.65;
  s0.v_n_mps = Vec3(10, 5, 0);
  mech.Reset(s0);
  size_t i = 0;
  for (auto _ : st) {
    mech.Update(inc[i]);
    i = (i + 1) & 4095;
  }
  benchmark::DoNotOptimize(mech.state());
  st.SetItemsProcessed(st.iterations());
}

void BM_MechanizationTwoSampleEnu(benchmark::State& st) {
  Run(st, IntegrationMethod::kTwoSampleConingSculling, NavFrame::Enu());
}
void BM_MechanizationTwoSampleWander(benchmark::State& st) {
  Run(st, IntegrationMethod::kTwoSampleConingSculling, NavFrame::WanderAzimuth());
}
void BM_MechanizationFirstOrderEnu(benchmark::State& st) { Run(st, IntegrationMethod::kFirstOrder, NavFrame::Enu()); }
void BM_MechanizationFirstOrderWander(benchmark::State& st) {
  Run(st, IntegrationMethod::kFirstOrder, NavFrame::WanderAzimuth());
}
BENCHMARK(BM_MechanizationTwoSampleEnu);
BENCHMARK(BM_MechanizationTwoSampleWander);
BENCHMARK(BM_MechanizationFirstOrderEnu);
BENCHMARK(BM_MechanizationFirstOrderWander);

}  // namespace
