// Load benchmark of the binary drive format: 1 h of 1 kHz IMU + 1 Hz GNSS.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "sinsid/io/drive_file.hpp"

namespace {

using namespace sinsid;

const std::string& HourDrivePath() {
  static const std::string path = [] {
    const auto p = std::filesystem::temp_directory_path() / "sinsid_bench_hour.sdrv";
    io::Drive d;
    d.meta.name = "bench_hour";
    d.meta.imu_rate_hz = 1000;
    d.meta.gnss_rate_hz = 1;
    d.imu.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
    d.imu.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
    const size_t n = 3600 * 1000;
    d.imu.records.resize(n);
    d.imu.temperature.resize(n);
    for (size_t i = 0; i < n; ++i) {
      auto& r = d.imu.records[i];
      r.t_ns = static_cast<TimeNs>(i) * 1'000'000;
      for (int k = 0; k < 3; ++k) r.gyro[k] = 1e-6 * static_cast<double>((i * 7 + k) % 13);
      r.accel[2] = -0.0098;
      d.imu.temperature[i] = io::ImuTemperature{{25, 25, 25}, {25, 25, 25}};
    }
    for (int i = 0; i < 3600; ++i) {
      io::GnssEpoch g;
      g.t_ns = i * kNsPerS;
      g.lat_rad = 0.97;
      d.gnss.push_back(g);
    }
    (void)io::WriteDriveFile(d, p.string(), true);
    return p.string();
  }();
  return path;
}

void BM_LoadHourDrive(benchmark::State& state) {
  const std::string& path = HourDrivePath();
  size_t bytes = 0;
  for (auto _ : state) {
    auto d = io::ReadDriveFile(path);
    if (!d) state.SkipWithError(d.error().ToString().c_str());
    bytes = d->imu.records.capacity() * sizeof(io::ImuRecord) +
            d->imu.temperature.capacity() * sizeof(io::ImuTemperature) + d->gnss.capacity() * sizeof(io::GnssEpoch);
    benchmark::DoNotOptimize(d);
  }
  // Raw sample size: t + 6 doubles + 6 float temperatures per IMU sample, + GNSS.
  const double raw = 3600.0 * 1000 * (56 + 24) + 3600.0 * sizeof(io::GnssEpoch);
  state.counters["memory_over_raw"] = static_cast<double>(bytes) / raw;
  state.counters["MB"] = static_cast<double>(std::filesystem::file_size(path)) / 1e6;
}
BENCHMARK(BM_LoadHourDrive)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
