// calibrate-static on the imu_tk xsens data (imu_tk: 0.75 s for both triads).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "sinsid/noise/multipos_calibration.hpp"

static void BM_CalibrateStaticXsens(benchmark::State& state) {
  const char* env = std::getenv("SINSID_SHARED_DATASETS");
  const std::filesystem::path d = std::filesystem::path(env ? env : "../shared/datasets") / "imu_tk-xsens-multipos";
  auto acc = sinsid::noise::ReadImuTkTriad((d / "xsens_acc.mat").string());
  auto gyr = sinsid::noise::ReadImuTkTriad((d / "xsens_gyro.mat").string());
  if (!acc.ok() || !gyr.ok()) {
    state.SkipWithError("xsens data absent (set SINSID_SHARED_DATASETS)");
    return;
  }
  sinsid::noise::MultiPosOptions o;
  o.acc_raw.offset_counts = o.gyro_raw.offset_counts = sinsid::Vec3::Constant(32768.0);
  o.acc_raw.counts_per_si = sinsid::Vec3::Zero();
  o.gyro_raw.counts_per_si = sinsid::Vec3::Constant(6258.0);
  for (auto _ : state) {
    auto r = sinsid::noise::CalibrateMultiPosition(*acc, *gyr, o);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_CalibrateStaticXsens)->Unit(benchmark::kMillisecond)->Iterations(3);
