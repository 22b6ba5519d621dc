// No heap allocation per sample: this executable replaces the global
// operator new/delete with counting versions (kept out of test_sensor so the
// other tests are unaffected) and runs Push() loops with every detector firing.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "sensor/sensor_test_util.hpp"

namespace {
std::atomic<int64_t> g_allocations{0};
}  // namespace

// noinline: once inlined, GCC pairs `new T` with the std::free() inside and
// reports -Wmismatched-new-delete (seen at -O2 -g with the sanitizers).

[[gnu::noinline]] void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void* operator new[](std::size_t n) { return operator new(n); }
[[gnu::noinline]] void* operator new(std::size_t n, std::align_val_t a) {
  ++g_allocations;
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace sinsid::sensor {
namespace {

TEST(PrimaryAllocation, PushLoopDoesNotAllocate) {
  test::SyntheticSpec spec;
  spec.n = 100'000;
  spec.laplace_channel5 = true;  // GoF alarms
  auto imu = test::MakeSynthetic(spec);
  std::vector<uint16_t> status(imu.records.size(), 0);
  std::vector<io::ImuTemperature> temps(imu.records.size());
  for (size_t i = 0; i < imu.records.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      temps[i].gyro_degC[k] = static_cast<float>(20.0 + 1e-4 * static_cast<double>(i));  // re-evaluations
      temps[i].accel_degC[k] = temps[i].gyro_degC[k];
    }
    if (i % 997 == 500) imu.records[i].gyro[i % 3] += 1.0;             // spikes
    if (i % 5003 == 100) status[i] = io::kImuStatusAccelInvalid;       // dropouts
    if (i >= 40'000 && i < 40'100) imu.records[i].accel[0] = 0.25;     // stuck
    if (i >= 60'000) imu.records[i].gyro[2] += 0.05;                   // step
  }
  imu.records.erase(imu.records.begin() + 70'000, imu.records.begin() + 70'005);  // time gap
  status.erase(status.begin() + 70'000, status.begin() + 70'005);
  temps.erase(temps.begin() + 70'000, temps.begin() + 70'005);
  imu.records[80'000].t_ns = imu.records[79'999].t_ns;  // time order

  ImuCalibration cal;
  cal.gyro.bias_thermal = {Vec3(1e-6, 2e-6, 3e-6)};
  cal.accel.scale_thermal = {Vec3(1e-6, 2e-6, 3e-6)};
  PrimaryProcessingConfig c;
  c.saturation.accel_limit_mps2 = 9.9;
  c.smoothing.enabled = true;
  c.smoothing.structure = SmootherStructure::kKalman;
  c.smoothing.order = 2;
  c.calibration.temperature_update_threshold_degC = 0.0;
  c.fault_log.capacity = 100;  // the cap is reached too
  auto p = PrimaryProcessor::Create(c, test::RateStream(), cal);
  ASSERT_TRUE(p.ok());
  NavIncrement inc;
  int64_t emitted = 0;
  const int64_t before = g_allocations.load();
  for (size_t i = 0; i < imu.records.size(); ++i) emitted += p->Push(imu.records[i], &temps[i], status[i], &inc);
  emitted += p->Flush(&inc);
  p->Reset();
  for (size_t i = 0; i < 1000; ++i) emitted += p->Push(imu.records[i], &temps[i], status[i], &inc);
  const int64_t after = g_allocations.load();
  EXPECT_EQ(after - before, 0);
  EXPECT_GT(emitted, 9000);
  // The detectors really ran (a silent no-op loop would pass trivially).
  p->Reset();
  for (size_t i = 0; i < imu.records.size(); ++i) p->Push(imu.records[i], &temps[i], status[i], &inc);
  const auto& n = p->fault_counts().episodes;
  for (FaultType t : {FaultType::kSpike, FaultType::kStuck, FaultType::kDropout, FaultType::kSaturation,
                      FaultType::kStep, FaultType::kGoodnessOfFit, FaultType::kTimeOrder})
    EXPECT_GT(n[static_cast<size_t>(t)], 0) << FaultTypeName(t);
  EXPECT_GT(p->fault_counts().not_logged, 0);
}

}  // namespace
}  // namespace sinsid::sensor
