// Stuck detector on quantized data (PP §5.6): runs of equal samples that the
// channel's noise scale and quantum make plausible are not faults; real stuck
// sensors are still found, on quantized and on continuous data.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sensor/sensor_test_util.hpp"

namespace sinsid::sensor {
namespace {

enum class Quantizer { kRound, kCarry };

struct QuantizedSpec {
  int64_t n = 300'000;
  double rate_hz = 1000.0;
  bool increments = true;
  Quantizer quantizer = Quantizer::kCarry;
  // Per channel: mean rate (rad/s, m/s^2), white noise sigma per sample of the
  // rate, quantum of the recorded value (increment or rate units).
  std::array<double, 6> mean{};
  std::array<double, 6> sigma{};
  std::array<double, 6> quantum{};
  std::array<double, 6> amp{};  ///< slow sinusoid on the rate (motion), 0 at rest
  double freq_hz = 0.3;
  uint64_t seed = 11;
};

// The demo unit at rest (datasets/demo/scenario.json): FOG, gyro ARW 0.01 deg/sqrt(h),
// quantum 0.1 arcsec; accelerometer VRW 20 ug/sqrt(Hz), quantum 5e-5 m/s; 1 kHz
// increments with the quantization residual carried to the next sample (as the
// simulator and most digital IMUs do).
QuantizedSpec DemoAtRest() {
  QuantizedSpec s;
  const double fs = s.rate_hz;
  const double arw = 0.01 * kDegToRad / 60.0;  // rad/sqrt(s)
  const double vrw = 20e-6 * 9.80665;          // m/s^2/sqrt(Hz)
  const double omega_ie = 7.292115e-5, lat = 56.0 * kDegToRad;
  s.mean = {omega_ie * std::cos(lat) * 0.85, omega_ie * std::cos(lat) * 0.53, -omega_ie * std::sin(lat),
            1.2e-3, -0.8e-3, -9.815};
  for (int c = 0; c < 6; ++c) {
    s.sigma[static_cast<size_t>(c)] = (c < 3 ? arw : vrw) * std::sqrt(fs);
    s.quantum[static_cast<size_t>(c)] = c < 3 ? 0.1 * kArcsecToRad : 5e-5;
  }
  return s;
}

std::vector<io::ImuRecord> MakeQuantized(const QuantizedSpec& s) {
  std::vector<io::ImuRecord> recs(static_cast<size_t>(s.n));
  std::mt19937_64 rng(s.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::array<double, 6> residual{};
  const double dt = 1.0 / s.rate_hz;
  for (int64_t i = 0; i < s.n; ++i) {
    auto& r = recs[static_cast<size_t>(i)];
    r.t_ns = static_cast<TimeNs>(std::llround(static_cast<double>(i) * 1e9 * dt));
    const double t = static_cast<double>(i) * dt;
    for (size_t c = 0; c < 6; ++c) {
      const double rate = s.mean[c] + s.amp[c] * std::sin(2.0 * kPi * s.freq_hz * t + 0.9 * static_cast<double>(c)) +
                          s.sigma[c] * gauss(rng);
      double y = s.increments ? rate * dt : rate;
      const double q = s.quantum[c];
      if (s.quantizer == Quantizer::kCarry) {
        const double total = y + residual[c];
        y = q * std::nearbyint(total / q);
        residual[c] = total - y;
      } else {
        y = q * std::nearbyint(y / q);
      }
      test::Value(r, static_cast<int>(c)) = y;
    }
  }
  return recs;
}

ImuStreamInfo Stream(const QuantizedSpec& s) {
  ImuStreamInfo st = test::RateStream(s.rate_hz);
  if (s.increments) {
    st.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
    st.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
  }
  return st;
}

struct StuckRun {
  std::vector<FaultEvent> stuck;
  int64_t episodes = 0;
  std::array<int64_t, 6> by_channel{};
};

StuckRun RunStuck(const QuantizedSpec& s, const std::vector<io::ImuRecord>& recs, const PrimaryProcessingConfig& c) {
  auto p = PrimaryProcessor::Create(c, Stream(s), {});
  EXPECT_TRUE(p.ok()) << (p.ok() ? "" : p.error().ToString());
  NavIncrement inc;
  for (const auto& r : recs) p->Push(r, nullptr, 0, &inc);
  StuckRun out;
  for (const auto& e : p->fault_log())
    if (e.type == FaultType::kStuck) out.stuck.push_back(e);
  out.episodes = p->fault_counts().episodes[static_cast<size_t>(FaultType::kStuck)];
  for (size_t ch = 0; ch < 6; ++ch)
    out.by_channel[ch] = p->fault_counts().episodes_by_channel[ch][static_cast<size_t>(FaultType::kStuck)];
  return out;
}

void HoldChannel(std::vector<io::ImuRecord>* recs, int ch, int64_t start, int64_t len) {
  const double v = test::Value((*recs)[static_cast<size_t>(start - 1)], ch);  // the last good output is held
  for (int64_t i = start; i < start + len; ++i) test::Value((*recs)[static_cast<size_t>(i)], ch) = v;
}

TEST(StuckDetector, NoFalseAlarmsOnQuantizedNoiseAtRest) {
  const QuantizedSpec s = DemoAtRest();
  const auto recs = MakeQuantized(s);
  // The data do hold long exact repetitions (what the old fixed-length test flagged).
  int64_t runs_over_min = 0, run = 1;
  for (size_t i = 1; i < recs.size(); ++i) {
    run = recs[i].accel[0] == recs[i - 1].accel[0] ? run + 1 : 1;
    if (run == 20) ++runs_over_min;
  }
  ASSERT_GT(runs_over_min, 100);
  PrimaryProcessingConfig c;
  const auto r = RunStuck(s, recs, c);
  EXPECT_EQ(r.episodes, 0);
  // The plausibility test is what removes them: switched off, the fixed
  // min_samples test raises the old false alarms.
  PrimaryProcessingConfig off = c;
  off.stuck.false_alarm_probability = 1.0;
  const auto r_off = RunStuck(s, recs, off);
  EXPECT_GT(r_off.by_channel[3], 100);
  std::cout << "quantized at rest, " << s.n << " samples: stuck " << r.episodes << " (fixed-length test: "
            << r_off.episodes << ")\n";
}

TEST(StuckDetector, NoFalseAlarmsOverNoiseToQuantumRatios) {
  // Plain rounding of rates (no carried residual) and increments with carry,
  // sigma / quantum from 0.05 to 2: mean runs from ~1000 samples to ~1.5.
  // (Rounding below sigma / q ~ 0.1 gives a constant output: no detector can
  // tell it from a stuck sensor, and it is not tested.)
  for (const Quantizer qz : {Quantizer::kRound, Quantizer::kCarry}) {
    for (const double ratio : {0.05, 0.15, 0.3, 0.6, 1.0, 2.0}) {
      if (qz == Quantizer::kRound && ratio < 0.1) continue;
      QuantizedSpec s;
      s.n = 200'000;
      s.increments = qz == Quantizer::kCarry;
      s.quantizer = qz;
      s.seed = 100 + static_cast<uint64_t>(ratio * 100);
      for (size_t c = 0; c < 6; ++c) {
        s.sigma[c] = c < 3 ? 1e-3 : 1e-2;                                    // rate units
        const double sigma_y = s.increments ? s.sigma[c] / s.rate_hz : s.sigma[c];  // recorded units
        s.quantum[c] = sigma_y / ratio;
        // Mean near a level (long runs when rounding) or between levels.
        s.mean[c] = (c % 2 == 0 ? 0.1 : 0.37) * s.quantum[c] * (s.increments ? s.rate_hz : 1.0);
      }
      const auto recs = MakeQuantized(s);
      const auto r = RunStuck(s, recs, PrimaryProcessingConfig{});
      EXPECT_EQ(r.episodes, 0) << (qz == Quantizer::kRound ? "round" : "carry") << " sigma/q " << ratio;
    }
  }
}

TEST(StuckDetector, RealStuckFoundOnQuantizedData) {
  // At rest (sigma/q ~ 0.1-0.2 on the accelerometers): a hold of 3 s is far
  // longer than any plausible run and must be found at its first sample.
  QuantizedSpec s = DemoAtRest();
  s.n = 120'000;
  auto recs = MakeQuantized(s);
  const int ch = 3;
  const int64_t start = 60'000, len = 3000;
  HoldChannel(&recs, ch, start, len);
  const auto r = RunStuck(s, recs, PrimaryProcessingConfig{});
  ASSERT_EQ(r.episodes, 1);
  EXPECT_EQ(r.stuck[0].channel, ch);
  // The held value is the last good one: the constant run starts where it first appeared.
  EXPECT_LE(r.stuck[0].sample_index, start);
  EXPECT_GT(r.stuck[0].sample_index, start - 200);
  const int64_t end = r.stuck[0].sample_index + r.stuck[0].duration_samples;  // the run may go on by chance
  EXPECT_GE(end, start + len);
  EXPECT_LT(end, start + len + 200);
  EXPECT_GE(r.stuck[0].statistic, r.stuck[0].threshold);
  EXPECT_LT(r.stuck[0].threshold, len);  // detected within the hold (logged: run length / required length)

  // In motion (gyro increments moving several quanta per sample) a short
  // hold is found after min_samples, as on continuous data.
  QuantizedSpec m = DemoAtRest();
  m.n = 60'000;
  m.amp = {1.0, 1.0, 1.0, 1.0, 1.0, 1.0};
  m.freq_hz = 1.0;
  auto recs_m = MakeQuantized(m);
  const int chm = 1;
  const int64_t start_m = 40'000, len_m = 50;  // the demo's 50 ms gyro hold
  HoldChannel(&recs_m, chm, start_m, len_m);
  PrimaryProcessingConfig c;
  const auto rm = RunStuck(m, recs_m, c);
  ASSERT_EQ(rm.by_channel[static_cast<size_t>(chm)], 1);
  ASSERT_EQ(rm.episodes, 1);
  EXPECT_EQ(rm.stuck[0].channel, chm);
  EXPECT_EQ(rm.stuck[0].sample_index, start_m - 1);  // the held value is that of sample start - 1
  EXPECT_EQ(rm.stuck[0].duration_samples, len_m + 1);
  EXPECT_EQ(rm.stuck[0].threshold, c.stuck.min_samples);
}

TEST(StuckDetector, ContinuousDataNeedOnlyMinSamples) {
  test::SyntheticSpec spec;
  spec.n = 30'000;
  auto imu = test::MakeSynthetic(spec);
  const int ch = 2;
  const int64_t start = 20'000, len = 25;
  const double v = test::Value(imu.records[start], ch);
  for (int64_t i = start; i < start + len; ++i) test::Value(imu.records[static_cast<size_t>(i)], ch) = v;
  PrimaryProcessingConfig c;
  auto p = PrimaryProcessor::Create(c, test::RateStream(), {});
  ASSERT_TRUE(p.ok());
  NavIncrement inc;
  for (const auto& r : imu.records) p->Push(r, nullptr, 0, &inc);
  ASSERT_EQ(p->fault_counts().episodes[static_cast<size_t>(FaultType::kStuck)], 1);
  for (const auto& e : p->fault_log()) {
    if (e.type != FaultType::kStuck) continue;
    EXPECT_EQ(e.sample_index, start);
    EXPECT_EQ(e.duration_samples, len);
    EXPECT_EQ(e.threshold, c.stuck.min_samples);
  }
}

TEST(StuckDetector, ConfigKeyParsedAndValidated) {
  auto c = PrimaryProcessingConfigFromJson(nlohmann::json::parse(R"({"stuck": {"false_alarm_probability": 1e-9}})"),
                                           "test");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->stuck.false_alarm_probability, 1e-9);
  EXPECT_EQ(ToJson(*c)["stuck"]["false_alarm_probability"].get<double>(), 1e-9);
  for (const char* bad : {R"({"stuck": {"false_alarm_probability": 0}})", R"({"stuck": {"false_alarm_probability": 1.5}})"}) {
    auto e = PrimaryProcessingConfigFromJson(nlohmann::json::parse(bad), "test");
    ASSERT_FALSE(e.ok());
    EXPECT_NE(e.error().ToString().find("stuck.false_alarm_probability"), std::string::npos) << e.error().ToString();
  }
}

}  // namespace
}  // namespace sinsid::sensor
