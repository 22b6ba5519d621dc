// Error-state filter costs (issue section 8): covariance propagation step and
// GNSS update for N = 15, 21, 33, 36, per-sample accumulation, and the
// extrapolated filter share of a 1 h replay (1 kHz IMU, 1 Hz GNSS, covariance
// at 10 Hz; and 200 Hz IMU with covariance every sample, KF-GINS style).
#include <benchmark/benchmark.h>

#include "sinsid/filter/eskf.hpp"

namespace {

using namespace sinsid;

ins::NavState BenchNav() {
  ins::NavState s;
  s.lat_rad = 0.97;
  s.lon_rad = 0.65;
  s.h_m = 150.0;
  s.v_n_mps = Vec3(10.0, 3.0, 0.1);
  s.q_n_b = Quat(R_n_b_FromEuler({.heading_rad = 0.4, .pitch_rad = 0.02, .roll_rad = -0.01}));
  return s;
}

ins::ImuIncrement BenchInc(double dt) {
  return {.t_ns = 0, .dt_s = dt, .dtheta_b_rad = Vec3(1e-4, -2e-4, 3e-3) * dt * 100,
          .dv_b_mps = Vec3(0.3, -0.1, -9.81) * dt};
}

// One covariance step (Predict with covariance_dt equal to the IMU step).
template <int N>
void BM_CovarianceStep(benchmark::State& st) {
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  filter::EskfConfig c;
  c.covariance_dt_s = 0.1;
  filter::EskfT<N> kf(ell);
  ins::NavState nav = BenchNav();
  if (!kf.Reset(c, nav).ok()) st.SkipWithError("reset");
  const ins::ImuIncrement inc = BenchInc(0.1);
  for (auto _ : st) {
    nav.t_ns += 100'000'000;
    kf.Predict(inc, nav);
    benchmark::DoNotOptimize(kf.P().data());
  }
  st.counters["steps"] = static_cast<double>(kf.stats().covariance_steps);
  // 1 h at 10 Hz = 36000 steps: extrapolated seconds.
  st.counters["s_per_hour_at_10Hz"] =
      benchmark::Counter(st.iterations() / 36000.0, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["s_per_hour_at_200Hz"] =
      benchmark::Counter(st.iterations() / 720000.0, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// Per IMU sample accumulation between covariance steps (1 kHz, no propagation).
template <int N>
void BM_PredictAccumulate(benchmark::State& st) {
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  filter::EskfConfig c;
  c.covariance_dt_s = 10.0;  // never reached inside the loop body
  filter::EskfT<N> kf(ell);
  ins::NavState nav = BenchNav();
  if (!kf.Reset(c, nav).ok()) st.SkipWithError("reset");
  ins::ImuIncrement inc = BenchInc(1e-9);  // tiny dt: accumulation only
  for (auto _ : st) {
    kf.corrector().Apply(&inc);
    kf.Predict(inc, nav);
    benchmark::DoNotOptimize(inc.dv_b_mps.data());
  }
  st.counters["s_per_hour_at_1kHz"] =
      benchmark::Counter(st.iterations() / 3.6e6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// GNSS position + velocity update (two 3-vector Joseph updates with feedback).
template <int N>
void BM_GnssUpdate(benchmark::State& st) {
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  filter::EskfConfig c;
  c.lever_arm_b_m = Vec3(0.5, 0.2, -1.0);
  c.gnss.action = filter::RobustAction::kNone;
  filter::EskfT<N> kf(ell);
  const ins::NavState nav0 = BenchNav();
  if (!kf.Reset(c, nav0).ok()) st.SkipWithError("reset");
  io::GnssEpoch g;
  g.lat_rad = nav0.lat_rad + 1e-7;
  g.lon_rad = nav0.lon_rad;
  g.h_m = nav0.h_m;
  g.v_enu_mps = nav0.v_n_mps;
  g.has_velocity = true;
  for (auto _ : st) {
    ins::NavState nav = nav0;
    const filter::GnssUpdateReport r = kf.UpdateGnss(g, &nav);
    benchmark::DoNotOptimize(r.position.d2);
    // Keep P from collapsing over millions of iterations.
    if (kf.stats().updates_accepted % 1000 == 0) kf.SetCovariance(filter::EskfT<N>::InitialCovariance(c));
  }
  st.counters["s_per_hour_at_1Hz"] =
      benchmark::Counter(st.iterations() / 3600.0, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

BENCHMARK(BM_CovarianceStep<15>);
BENCHMARK(BM_CovarianceStep<21>);
BENCHMARK(BM_CovarianceStep<33>);
BENCHMARK(BM_CovarianceStep<36>);
BENCHMARK(BM_PredictAccumulate<15>);
BENCHMARK(BM_PredictAccumulate<33>);
BENCHMARK(BM_GnssUpdate<15>);
BENCHMARK(BM_GnssUpdate<21>);
BENCHMARK(BM_GnssUpdate<33>);
BENCHMARK(BM_GnssUpdate<36>);

}  // namespace
