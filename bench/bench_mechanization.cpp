// ns per IMU sample of Mechanization::Update (docs/mechanization.md sec. 5).
// Run: sinsid_bench --benchmark_filter=Mechanization
//
// The increments are those of a level vehicle (FRD body) turning at 0.2 rad/s
// at 1 kHz with vibration noise; the state is restored every 4096 samples so
// that millions of iterations stay on a realistic trajectory (an unbounded run
// drifts into a state where libm slow paths dominate and the timing means
// nothing).
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace {

using sinsid::Vec3;
using namespace sinsid::ins;

constexpr size_t kBlock = 4096;  // samples between state restores (4.1 s at 1 kHz)

std::vector<ImuIncrement> MakeIncrements(const NavState& s0, double rate_hz) {
  const sinsid::earth::Ellipsoid ell = sinsid::earth::Ellipsoid::Wgs84();
  const double dt = 1.0 / rate_hz;
  const sinsid::Mat3 R_b_n = s0.q_n_b.toRotationMatrix().transpose();
  // Level body: gravity along body z, Earth rate projected at the start (the
  // 0.2 rad/s yaw turns it slowly; the mismatch is irrelevant for the timing).
  const Vec3 f_b = -(R_b_n * sinsid::earth::Gravity_n(ell, s0.lat_rad, s0.h_m));
  const Vec3 w_b = R_b_n * sinsid::earth::EarthRate_n(ell, s0.lat_rad) + Vec3(0.0, 0.0, 0.2);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> nd;
  std::vector<ImuIncrement> v(kBlock);
  for (size_t k = 0; k < kBlock; ++k) {
    v[k].t_ns = s0.t_ns + static_cast<sinsid::TimeNs>(k + 1) * static_cast<sinsid::TimeNs>(1e9 * dt);
    v[k].dt_s = dt;
    v[k].dtheta_b_rad = w_b * dt + Vec3(1e-6 * nd(rng), 1e-6 * nd(rng), 1e-6 * nd(rng));
    v[k].dv_b_mps = f_b * dt + Vec3(1e-3 * nd(rng), 1e-3 * nd(rng), 1e-3 * nd(rng));
  }
  return v;
}

void Run(benchmark::State& st, IntegrationMethod m, NavFrame f, double rate_hz = 1000.0) {
  NavState s0;
  s0.lat_rad = 0.97;
  s0.lon_rad = 0.65;
  s0.h_m = 150.0;
  s0.q_n_b = sinsid::Quat(sinsid::R_n_b_FromEuler({.heading_rad = 0.3, .pitch_rad = 0.01, .roll_rad = -0.02}));
  s0.v_n_mps = Vec3(10, 5, 0);
  const auto inc = MakeIncrements(s0, rate_hz);
  Mechanization mech0(sinsid::earth::Ellipsoid::Wgs84(), m, f);
  mech0.Reset(s0);
  Mechanization mech = mech0;
  size_t i = 0;
  for (auto _ : st) {
    mech.Update(inc[i]);
    if (++i == kBlock) {
      benchmark::DoNotOptimize(mech.state());
      mech = mech0;
      i = 0;
    }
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
// The replay engine's configuration: first order on 100 Hz navigation-rate increments.
void BM_MechanizationFirstOrderEnu100Hz(benchmark::State& st) {
  Run(st, IntegrationMethod::kFirstOrder, NavFrame::Enu(), 100.0);
}
BENCHMARK(BM_MechanizationTwoSampleEnu);
BENCHMARK(BM_MechanizationTwoSampleWander);
BENCHMARK(BM_MechanizationFirstOrderEnu);
BENCHMARK(BM_MechanizationFirstOrderWander);
BENCHMARK(BM_MechanizationFirstOrderEnu100Hz);

}  // namespace
