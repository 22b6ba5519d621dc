// Robust digital filter: false alarms on clean noise, detection, localization
// to channel and type, counteraction, fault log, smoothing, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <set>

#include "sensor/sensor_test_util.hpp"

namespace sinsid::sensor {
namespace {

using test::MakeSynthetic;
using test::SyntheticSpec;

PrimaryProcessor Make(const PrimaryProcessingConfig& c, double rate_hz = 1000.0) {
  auto p = PrimaryProcessor::Create(c, test::RateStream(rate_hz), {});
  EXPECT_TRUE(p.ok()) << (p.ok() ? "" : p.error().ToString());
  return std::move(p.value());
}

struct RunResult {
  std::vector<NavIncrement> nav;
  std::vector<std::array<double, 6>> cleaned, smoothed;
};

RunResult RunProcessor(PrimaryProcessor& p, const std::vector<io::ImuRecord>& recs, const std::vector<uint16_t>* status = nullptr,
              bool keep_samples = true) {
  RunResult r;
  NavIncrement inc;
  if (keep_samples) {
    r.cleaned.reserve(recs.size());
    r.smoothed.reserve(recs.size());
  }
  for (size_t i = 0; i < recs.size(); ++i) {
    if (p.Push(recs[i], nullptr, status ? (*status)[i] : 0, &inc)) r.nav.push_back(inc);
    if (keep_samples) {
      r.cleaned.push_back(p.last_sample().cleaned);
      r.smoothed.push_back(p.last_sample().smoothed);
    }
  }
  return r;
}

int CountType(const PrimaryProcessor& p, FaultType t) {
  return static_cast<int>(p.fault_counts().episodes[static_cast<size_t>(t)]);
}

TEST(RobustFilter, FewFalseAlarmsOnCleanNoiseAtOneInAMillion) {
  SyntheticSpec spec;
  spec.n = 1'000'000;
  const auto imu = MakeSynthetic(spec);
  PrimaryProcessingConfig c;  // spike test at 1e-6 per sample
  auto p = Make(c);
  RunProcessor(p, imu.records, nullptr, false);
  // 6e6 channel-samples at 1e-6: ~6 expected; Poisson P(N > 20) < 1e-5.
  EXPECT_LE(CountType(p, FaultType::kSpike), 20);
  EXPECT_EQ(CountType(p, FaultType::kStuck), 0);
  EXPECT_EQ(CountType(p, FaultType::kDropout), 0);
  EXPECT_EQ(CountType(p, FaultType::kSaturation), 0);
  EXPECT_LE(CountType(p, FaultType::kStep), 2);
  // ~6000 windows at 1e-4.
  EXPECT_LE(CountType(p, FaultType::kGoodnessOfFit), 6);
  std::cout << "clean 1e6 samples x 6 channels: spikes " << CountType(p, FaultType::kSpike) << ", steps "
            << CountType(p, FaultType::kStep) << ", gof " << CountType(p, FaultType::kGoodnessOfFit) << "\n";
}

TEST(RobustFilter, SpikeTestHasItsNominalFalseAlarmRate) {
  SyntheticSpec spec;
  spec.n = 200'000;
  const auto imu = MakeSynthetic(spec);
  PrimaryProcessingConfig c;
  c.spike.false_alarm_probability = 1e-3;
  c.step.enabled = false;
  auto p = Make(c);
  RunProcessor(p, imu.records, nullptr, false);
  const double tests = 6.0 * (spec.n - c.predictor.warmup_samples);
  const double rate = p.fault_counts().samples[static_cast<size_t>(FaultType::kSpike)] / tests;
  std::cout << "spike false-alarm rate at nominal 1e-3: " << rate << "\n";
  EXPECT_GT(rate, 0.7e-3);
  EXPECT_LT(rate, 1.4e-3);
}

TEST(RobustFilter, SpikesDetectedLocalizedAndReplaced) {
  SyntheticSpec spec;
  spec.n = 200'000;
  auto imu = MakeSynthetic(spec);
  const auto clean = imu.records;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> mag(8.0, 40.0);
  std::set<std::pair<int64_t, int>> injected;
  for (int k = 0; k < 600; ++k) {
    const int64_t i = 1000 + k * 331;  // isolated, all channels in turn
    const int c = k % 6;
    const double sigma = c < 3 ? spec.sigma_gyro_radps : spec.sigma_accel_mps2;
    test::Value(imu.records[static_cast<size_t>(i)], c) += (k % 2 ? 1.0 : -1.0) * mag(rng) * sigma;
    injected.insert({i, c});
  }
  PrimaryProcessingConfig c;
  auto p = Make(c);
  const auto r = RunProcessor(p, imu.records);
  int found = 0, wrong = 0;
  for (const auto& e : p.fault_log()) {
    if (e.type != FaultType::kSpike) continue;
    if (injected.count({e.sample_index, e.channel})) {
      ++found;
      EXPECT_EQ(e.action, FaultAction::kReplacedByPrediction);
      EXPECT_GT(e.statistic, e.threshold);
    } else {
      ++wrong;
    }
  }
  EXPECT_GE(found, 594) << "detection rate below 99%";
  EXPECT_LE(wrong, 3);
  // The replacement is close to the noise-free signal.
  for (const auto& [i, ch] : injected) {
    const double sigma = ch < 3 ? spec.sigma_gyro_radps : spec.sigma_accel_mps2;
    EXPECT_LT(std::fabs(r.cleaned[static_cast<size_t>(i)][static_cast<size_t>(ch)] -
                        imu.truth[static_cast<size_t>(i)][static_cast<size_t>(ch)]),
              2.0 * sigma);
  }
  // Counteraction restores the navigation increments: compare with the run on clean data.
  auto p_clean = Make(c);
  const auto rc = RunProcessor(p_clean, clean, nullptr, false);
  PrimaryProcessingConfig flag = c;
  flag.spike.action = Counteraction::kFlagOnly;
  auto p_flag = Make(flag);
  const auto rf = RunProcessor(p_flag, imu.records, nullptr, false);
  ASSERT_EQ(r.nav.size(), rc.nav.size());
  double err_fix = 0.0, err_flag = 0.0;
  for (size_t m = 0; m < rc.nav.size(); ++m) {
    err_fix += (r.nav[m].sum_dtheta_b_rad - rc.nav[m].sum_dtheta_b_rad).squaredNorm() +
               1e-2 * (r.nav[m].sum_dv_b_mps - rc.nav[m].sum_dv_b_mps).squaredNorm();
    err_flag += (rf.nav[m].sum_dtheta_b_rad - rc.nav[m].sum_dtheta_b_rad).squaredNorm() +
                1e-2 * (rf.nav[m].sum_dv_b_mps - rc.nav[m].sum_dv_b_mps).squaredNorm();
  }
  EXPECT_LT(err_fix, 0.01 * err_flag);
  EXPECT_GT(r.nav[3].raw_samples, 0u);
}

TEST(RobustFilter, StuckSensorLocalizedAndBridged) {
  SyntheticSpec spec;
  spec.n = 60'000;
  auto imu = MakeSynthetic(spec);
  const int ch = 4;
  const int64_t start = 50'000, len = 300;
  const double stuck_value = test::Value(imu.records[start], ch);
  for (int64_t i = start; i < start + len; ++i) test::Value(imu.records[static_cast<size_t>(i)], ch) = stuck_value;
  PrimaryProcessingConfig c;
  c.predictor.slope_decay_during_fault = 1.0;  // linear extrapolation over the fault
  auto p = Make(c);
  const auto r = RunProcessor(p, imu.records);
  ASSERT_EQ(CountType(p, FaultType::kStuck), 1);
  const FaultEvent* ev = nullptr;
  for (const auto& e : p.fault_log())
    if (e.type == FaultType::kStuck) ev = &e;
  ASSERT_NE(ev, nullptr);
  EXPECT_EQ(ev->channel, ch);
  EXPECT_EQ(ev->sample_index, start);
  EXPECT_EQ(ev->duration_samples, len);
  EXPECT_EQ(ev->t_ns, imu.records[start].t_ns);
  // After detection the output is the predictor started before the fault
  // (rewound to the start of the constant run), not the stuck value.
  double err_fix = 0.0, err_stuck = 0.0;
  for (int64_t i = start + c.stuck.min_samples; i < start + len; ++i) {
    const auto k = static_cast<size_t>(i);
    err_fix += std::pow(r.cleaned[k][ch] - imu.truth[k][ch], 2);
    err_stuck += std::pow(stuck_value - imu.truth[k][ch], 2);
  }
  EXPECT_LT(err_fix, 0.5 * err_stuck);
  EXPECT_EQ(p.fault_counts().episodes_by_channel[ch][static_cast<size_t>(FaultType::kStuck)], 1);
}

TEST(RobustFilter, SaturationLocalizedAndReplacedByPrediction) {
  SyntheticSpec spec;
  spec.n = 20'000;
  auto truth_imu = MakeSynthetic(spec);
  // Short manoeuvres on gyro z: Gaussian bumps of 0.6 rad/s, 10 ms wide, every second.
  for (int64_t i = 0; i < spec.n; ++i) {
    const double tb = std::fmod(i * 1e-3, 1.0) - 0.5;
    const double bump = 0.6 * std::exp(-0.5 * std::pow(tb / 0.01, 2));
    truth_imu.records[static_cast<size_t>(i)].gyro[2] += bump;
    truth_imu.truth[static_cast<size_t>(i)][2] += bump;
  }
  auto imu = truth_imu;
  const double limit = 0.5;
  int clipped = 0;
  for (auto& r : imu.records) {
    if (std::fabs(r.gyro[2]) >= limit) {
      r.gyro[2] = std::copysign(limit, r.gyro[2]);
      ++clipped;
    }
  }
  ASSERT_GT(clipped, 100);
  PrimaryProcessingConfig c;
  c.saturation.gyro_limit_radps = limit;
  auto p = Make(c);
  const auto r = RunProcessor(p, imu.records);
  EXPECT_EQ(p.fault_counts().samples[static_cast<size_t>(FaultType::kSaturation)], clipped);
  EXPECT_EQ(p.fault_counts().episodes_by_channel[2][static_cast<size_t>(FaultType::kSaturation)], 20);
  for (int ch = 0; ch < 6; ++ch) {
    if (ch != 2) {
      EXPECT_EQ(p.fault_counts().episodes_by_channel[ch][static_cast<size_t>(FaultType::kSaturation)], 0);
    }
  }
  double err_fix = 0.0, err_clip = 0.0;
  for (size_t i = 0; i < imu.records.size(); ++i) {
    if (std::fabs(imu.records[i].gyro[2]) < limit) continue;
    EXPECT_GE(std::fabs(r.cleaned[i][2]), limit * (1.0 - 1e-6));  // never inside the limit
    err_fix += std::pow(r.cleaned[i][2] - imu.truth[i][2], 2);
    err_clip += std::pow(imu.records[i].gyro[2] - imu.truth[i][2], 2);
  }
  std::cout << "saturation: rms error replaced " << std::sqrt(err_fix / clipped) << ", clipped "
            << std::sqrt(err_clip / clipped) << " rad/s\n";
  // Fast manoeuvres: the predictor cannot extrapolate beyond the limit, the
  // replacement is then the limit itself (never worse than the clipped value).
  EXPECT_LE(err_fix, err_clip);
}

TEST(RobustFilter, DropoutsFromStatusAndTimeGaps) {
  SyntheticSpec spec;
  spec.n = 20'000;
  auto imu = MakeSynthetic(spec);
  std::vector<uint16_t> status(imu.records.size(), 0);
  for (int i = 1000; i < 1010; ++i) status[i] = io::kImuStatusGyroInvalid;
  imu.records[3000].accel[1] = std::nan("");
  // Time gap: drop records 5003..5007 (5 missing samples).
  std::vector<io::ImuRecord> recs;
  std::vector<uint16_t> st;
  for (size_t i = 0; i < imu.records.size(); ++i) {
    if (i >= 5003 && i < 5008) continue;
    recs.push_back(imu.records[i]);
    st.push_back(status[i]);
  }
  PrimaryProcessingConfig c;
  auto p = Make(c);
  const auto r = RunProcessor(p, recs, &st);
  const auto& cnt = p.fault_counts();
  const auto d = static_cast<size_t>(FaultType::kDropout);
  for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(cnt.episodes_by_channel[ch][d], 1) << ch;
  EXPECT_EQ(cnt.episodes_by_channel[3][d], 0);
  EXPECT_EQ(cnt.episodes_by_channel[4][d], 1);  // the NaN
  EXPECT_EQ(cnt.episodes_by_channel[5][d], 0);
  EXPECT_EQ(cnt.episodes_by_channel[kImuChannel][d], 1);
  bool saw_gap_event = false;
  for (const auto& e : p.fault_log()) {
    if (e.type == FaultType::kDropout && e.channel == 0) {
      EXPECT_EQ(e.sample_index, 1000);
      EXPECT_EQ(e.duration_samples, 10);
    }
    if (e.channel == kImuChannel) {
      saw_gap_event = true;
      EXPECT_EQ(e.duration_samples, 5);
      EXPECT_EQ(e.action, FaultAction::kBridged);
      EXPECT_NEAR(e.statistic, 0.006, 1e-12);
    }
  }
  EXPECT_TRUE(saw_gap_event);
  // Every increment is finite; the one containing the gap spans it.
  int gaps = 0;
  for (const auto& n : r.nav) {
    EXPECT_TRUE(n.increment.dtheta_b_rad.allFinite() && n.increment.dv_b_mps.allFinite());
    if (n.contains_gap) {
      ++gaps;
      EXPECT_NEAR(n.increment.dt_s, 0.015, 1e-12);
      EXPECT_EQ(n.raw_samples, 10u);
    }
  }
  EXPECT_EQ(gaps, 1);
  // Replaced gyro samples stay near the signal.
  for (int i = 1000; i < 1010; ++i) EXPECT_LT(std::fabs(r.cleaned[i][0] - imu.truth[i][0]), 5e-3);
}

TEST(RobustFilter, StepsSmallByCusumLargeByPersistentOutliers) {
  // Static phase (alignment): constant signals + noise; a slow local-level
  // predictor keeps a small step in its residuals long enough for the CUSUM.
  SyntheticSpec spec;
  spec.n = 300'000;
  spec.amp_gyro_radps = spec.amp_accel_mps2 = 0.0;
  auto imu = MakeSynthetic(spec);
  const int64_t small_at = 100'000, big_at = 200'000;
  for (int64_t i = small_at; i < spec.n; ++i) imu.records[static_cast<size_t>(i)].accel[0] += 3.0 * spec.sigma_accel_mps2;
  for (int64_t i = big_at; i < spec.n; ++i) imu.records[static_cast<size_t>(i)].gyro[1] += 50.0 * spec.sigma_gyro_radps;
  PrimaryProcessingConfig c;
  c.predictor.model = PredictorModel::kLocalLevel;
  c.predictor.alpha = 0.01;
  auto p = Make(c);
  const auto r = RunProcessor(p, imu.records);
  const FaultEvent* cusum = nullptr;
  const FaultEvent* reset = nullptr;
  for (const auto& e : p.fault_log()) {
    if (e.type == FaultType::kStep && e.channel == 3 && !cusum) cusum = &e;
    if (e.type == FaultType::kStep && e.channel == 1 && e.action == FaultAction::kPredictorReset) reset = &e;
  }
  ASSERT_NE(cusum, nullptr) << "3-sigma step not detected";
  EXPECT_NEAR(static_cast<double>(cusum->sample_index), static_cast<double>(small_at), 30.0);
  EXPECT_LT(cusum->sample_index + cusum->duration_samples - small_at, 200);
  ASSERT_NE(reset, nullptr) << "50-sigma step not detected";
  EXPECT_EQ(reset->sample_index, big_at);
  // No spike left over at the big step; after the reset the output is the raw signal.
  for (const auto& e : p.fault_log())
    if (e.channel == 1) {
      EXPECT_NE(e.type, FaultType::kSpike) << e.sample_index;
    }
  // The first max_length samples were replaced while the step looked like a
  // spike; the reset sample returns what they withheld, so the integral over
  // the onset is the raw one, and after it the output is the raw signal.
  double sum_clean = 0.0, sum_raw = 0.0;
  for (int64_t i = big_at; i <= big_at + c.spike.max_length_samples; ++i) {
    sum_clean += r.cleaned[static_cast<size_t>(i)][1];
    sum_raw += imu.records[static_cast<size_t>(i)].gyro[1];
  }
  EXPECT_NEAR(sum_clean, sum_raw, 1e-12 * std::abs(sum_raw));
  EXPECT_NE(r.cleaned[static_cast<size_t>(big_at)][1], imu.records[static_cast<size_t>(big_at)].gyro[1]);
  for (int64_t i = big_at + c.spike.max_length_samples + 1; i < big_at + 100; ++i)
    EXPECT_EQ(r.cleaned[static_cast<size_t>(i)][1], imu.records[static_cast<size_t>(i)].gyro[1]);
  EXPECT_LE(CountType(p, FaultType::kStep), 4);
}

TEST(RobustFilter, GoodnessOfFitFlagsNonGaussianChannel) {
  SyntheticSpec spec;
  spec.n = 200'000;
  spec.laplace_channel5 = true;
  const auto imu = MakeSynthetic(spec);
  PrimaryProcessingConfig c;
  auto p = Make(c);
  RunProcessor(p, imu.records, nullptr, false);
  const auto g = static_cast<size_t>(FaultType::kGoodnessOfFit);
  const auto& cnt = p.fault_counts();
  const int windows = static_cast<int>((spec.n - c.predictor.warmup_samples) / c.gof.window_samples);
  EXPECT_GT(cnt.episodes_by_channel[5][g], windows / 2);
  for (int ch = 0; ch < 5; ++ch) EXPECT_LE(cnt.episodes_by_channel[ch][g], 2) << ch;
  for (const auto& e : p.fault_log()) {
    if (e.type != FaultType::kGoodnessOfFit) continue;
    EXPECT_GE(e.duration_samples, c.gof.window_samples);  // + excluded outliers in the window
    EXPECT_LT(e.duration_samples, c.gof.window_samples + 50);
    EXPECT_GT(e.statistic, e.threshold);
  }
}

TEST(RobustFilter, FaultLogCapCountsEverything) {
  SyntheticSpec spec;
  spec.n = 20'000;
  auto imu = MakeSynthetic(spec);
  for (int k = 0; k < 40; ++k) imu.records[static_cast<size_t>(1000 + 400 * k)].gyro[0] += 1.0;
  PrimaryProcessingConfig c;
  c.fault_log.capacity = 5;
  auto p = Make(c);
  RunProcessor(p, imu.records, nullptr, false);
  EXPECT_EQ(p.fault_log().size(), 5u);
  EXPECT_EQ(CountType(p, FaultType::kSpike), 40);
  EXPECT_EQ(p.fault_counts().not_logged, p.fault_counts().total_episodes() - 5);
}

TEST(RobustFilter, HoldLastGoodAndFilterOff) {
  SyntheticSpec spec;
  spec.n = 5000;
  auto imu = MakeSynthetic(spec);
  imu.records[3000].gyro[2] += 1.0;
  PrimaryProcessingConfig c;
  c.spike.action = Counteraction::kHoldLastGood;
  auto p = Make(c);
  auto r = RunProcessor(p, imu.records);
  EXPECT_EQ(r.cleaned[3000][2], imu.records[2999].gyro[2]);
  // Robust filter off: values pass unchanged, nothing is logged except non-finite values.
  c.robust_filter_enabled = false;
  imu.records[4000].gyro[0] = std::nan("");
  auto q = Make(c);
  r = RunProcessor(q, imu.records);
  EXPECT_EQ(r.cleaned[3000][2], imu.records[3000].gyro[2]);
  EXPECT_EQ(r.cleaned[4000][0], imu.records[3999].gyro[0]);
  EXPECT_EQ(q.fault_counts().total_episodes(), 1);
  for (const auto& n : r.nav) EXPECT_TRUE(n.increment.dtheta_b_rad.allFinite());
}

TEST(RobustFilter, NonIncreasingTimeIsDroppedAndLogged) {
  SyntheticSpec spec;
  spec.n = 3000;
  auto imu = MakeSynthetic(spec);
  imu.records[2000].t_ns = imu.records[1999].t_ns;  // duplicate stamp
  auto p = Make(PrimaryProcessingConfig{});
  const auto r = RunProcessor(p, imu.records, nullptr, false);
  EXPECT_EQ(CountType(p, FaultType::kTimeOrder), 1);
  for (const auto& n : r.nav) EXPECT_GT(n.increment.dt_s, 0.0);
}

TEST(Smoothing, StructuresReduceNoiseAndOrderTwoFollowsRamps) {
  // White noise on a ramp, smoothing on the diagnostic output only.
  const int n = 20000;
  std::vector<io::ImuRecord> recs(n);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0.0, 1.0);
  const double sigma = 0.01, slope_per_sample = 1e-5;
  for (int i = 0; i < n; ++i) {
    recs[i].t_ns = static_cast<TimeNs>(i) * 1'000'000;
    recs[i].gyro[0] = slope_per_sample * i + sigma * g(rng);
  }
  struct Case {
    SmootherStructure s;
    int order;
  };
  for (const Case cs : {Case{SmootherStructure::kExponential, 1}, Case{SmootherStructure::kExponential, 2},
                        Case{SmootherStructure::kKalman, 1}, Case{SmootherStructure::kKalman, 2}}) {
    PrimaryProcessingConfig c;
    c.robust_filter_enabled = false;
    c.smoothing.enabled = true;
    c.smoothing.structure = cs.s;
    c.smoothing.order = cs.order;
    c.smoothing.alpha = 0.05;
    c.smoothing.q_over_r_level = 2.6e-3;  // steady-state gain ~0.05
    c.smoothing.q_over_r_slope = 1e-7;
    auto p = Make(c);
    const auto r = RunProcessor(p, recs);
    double mean = 0.0, var = 0.0;
    const int from = 2000;
    for (int i = from; i < n; ++i) {
      const double e = r.smoothed[i][0] - slope_per_sample * i;
      mean += e / (n - from);
      var += e * e / (n - from);
    }
    var -= mean * mean;
    const double lag = mean / slope_per_sample;  // samples of delay
    std::cout << "smoother structure " << static_cast<int>(cs.s) << " order " << cs.order << ": noise ratio "
              << std::sqrt(var) / sigma << ", lag " << -lag << " samples\n";
    EXPECT_LT(std::sqrt(var), 0.45 * sigma);
    if (cs.order == 1) {
      EXPECT_GT(-lag, 10.0);  // order 1 lags a ramp by ~(1-a)/a = 19 samples
    } else {
      EXPECT_LT(std::fabs(lag), 3.0);  // order 2 follows the ramp
    }
    if (cs.s == SmootherStructure::kExponential && cs.order == 1) {
      EXPECT_NEAR(var / (sigma * sigma), 0.05 / 1.95, 0.2 * 0.05 / 1.95);  // EMA variance a/(2-a)
    }
  }
}

TEST(Smoothing, DiagnosticOnlyByDefaultLeavesNavigationUntouched) {
  SyntheticSpec spec;
  spec.n = 5000;
  const auto imu = MakeSynthetic(spec);
  PrimaryProcessingConfig c;
  auto a = Make(c);
  const auto ra = RunProcessor(a, imu.records, nullptr, false);
  c.smoothing.enabled = true;
  auto b = Make(c);
  const auto rb = RunProcessor(b, imu.records, nullptr, false);
  ASSERT_EQ(ra.nav.size(), rb.nav.size());
  for (size_t m = 0; m < ra.nav.size(); ++m) {
    EXPECT_EQ(ra.nav[m].increment.dtheta_b_rad, rb.nav[m].increment.dtheta_b_rad);
    EXPECT_EQ(ra.nav[m].increment.dv_b_mps, rb.nav[m].increment.dv_b_mps);
  }
  c.smoothing.apply_to_navigation = true;
  auto d = Make(c);
  const auto rd = RunProcessor(d, imu.records, nullptr, false);
  EXPECT_NE(ra.nav[100].increment.dtheta_b_rad, rd.nav[100].increment.dtheta_b_rad);
}

TEST(PrimaryProcessor, DeterministicAndResettable) {
  SyntheticSpec spec;
  spec.n = 30'000;
  auto imu = MakeSynthetic(spec);
  for (int k = 0; k < 20; ++k) imu.records[static_cast<size_t>(500 + 1000 * k)].accel[2] += 2.0;
  auto p = Make(PrimaryProcessingConfig{});
  const auto r1 = RunProcessor(p, imu.records, nullptr, false);
  const auto log1 = p.fault_log();
  p.Reset();
  const auto r2 = RunProcessor(p, imu.records, nullptr, false);
  ASSERT_EQ(r1.nav.size(), r2.nav.size());
  for (size_t m = 0; m < r1.nav.size(); ++m) {
    EXPECT_EQ(r1.nav[m].increment.dtheta_b_rad, r2.nav[m].increment.dtheta_b_rad);
    EXPECT_EQ(r1.nav[m].increment.dv_b_mps, r2.nav[m].increment.dv_b_mps);
  }
  ASSERT_EQ(log1.size(), p.fault_log().size());
  for (size_t k = 0; k < log1.size(); ++k) EXPECT_EQ(log1[k].sample_index, p.fault_log()[k].sample_index);
  // ProcessSeries gives the same increments (plus the flushed partial interval).
  io::ImuSeries s;
  s.records.assign(imu.records.begin(), imu.records.end());
  std::vector<NavIncrement> out;
  ASSERT_TRUE(p.ProcessSeries(s, &out).ok());
  ASSERT_GE(out.size(), r1.nav.size());
  EXPECT_EQ(out[r1.nav.size() - 1].increment.dv_b_mps, r1.nav.back().increment.dv_b_mps);
  s.status.resize(3);
  EXPECT_FALSE(p.ProcessSeries(s, &out).ok());
}

// Push() in its two stages (the replay's primary thread): Clean() then
// Integrate() gives Push()'s bits, and every record Clean() reports as passed
// through is rebuilt bit for bit from the record alone (PassThrough, also
// through IntegratePassThrough), on a series with every kind of exception:
// spikes, a stuck stretch, a gap, a record back in time, NaN, invalid
// status; for rate and increment data, with temperatures.
TEST(PrimaryProcessor, TwoStagesGivePushBitsAndPassThroughRebuildsTheSamples) {
  SyntheticSpec spec;
  spec.n = 40'000;
  auto imu = MakeSynthetic(spec);
  auto& r = imu.records;
  for (int k = 0; k < 30; ++k) r[static_cast<size_t>(700 + 1000 * k)].gyro[k % 3] += 0.2;          // spikes
  for (size_t i = 9000; i < 9400; ++i) r[i].accel[1] = r[9000].accel[1];                               // stuck
  for (size_t i = 15000; i < r.size(); ++i) r[i].t_ns += 40'000'000;                                   // a 40 ms gap
  r[20000].t_ns = r[19999].t_ns;                                                                       // back in time
  r[25000].gyro[2] = std::nan("");                                                                     // not finite
  std::vector<uint16_t> status(r.size(), 0);
  for (size_t i = 30000; i < 30050; ++i) status[i] = io::kImuStatusAccelInvalid;
  std::vector<io::ImuTemperature> temps(r.size());
  for (size_t i = 0; i < r.size(); ++i)
    for (int k = 0; k < 3; ++k) temps[i].gyro_degC[k] = temps[i].accel_degC[k] = static_cast<float>(20.0 + 1e-3 * i);
  ImuCalibration cal;
  cal.gyro.bias_thermal = {Vec3(1e-6, -2e-6, 3e-6)};
  cal.accel.scale_factor = Vec3(1e-4, 2e-4, -3e-4);
  for (bool increments : {false, true}) {
    auto recs = r;
    ImuStreamInfo st = test::RateStream();
    if (increments) {
      st.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
      st.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
      for (auto& x : recs)
        for (int k = 0; k < 3; ++k) x.gyro[k] *= 1e-3, x.accel[k] *= 1e-3;
    }
    auto a = PrimaryProcessor::Create(PrimaryProcessingConfig{}, st, cal);
    auto b = PrimaryProcessor::Create(PrimaryProcessingConfig{}, st, cal);
    auto c = PrimaryProcessor::Create(PrimaryProcessingConfig{}, st, cal);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    NavIncrement ia, ib, ic;
    CleanSample cs, rebuilt;
    TimeNs t_prev = 0;
    size_t passed = 0, emitted = 0, dropped = 0;
    for (size_t i = 0; i < recs.size(); ++i) {
      const bool ea = a->Push(recs[i], &temps[i], status[i], &ia);
      const bool kept = b->Clean(recs[i], &temps[i], status[i], &cs);
      bool eb = false, ec = false;
      if (!kept) {
        ++dropped;
      } else if (cs.passed_through) {
        ASSERT_FALSE(cs.first || cs.gap || cs.fault_mask != 0) << i;
        ++passed;
        b->PassThrough(recs[i], &temps[i], t_prev, &rebuilt);
        ASSERT_EQ(0, std::memcmp(&cs.nav_in, &rebuilt.nav_in, sizeof cs.nav_in)) << i;
        ASSERT_EQ(cs.t_ns, rebuilt.t_ns);
        ASSERT_EQ(0, std::memcmp(&cs.dt_s, &rebuilt.dt_s, sizeof(double))) << i;
        ASSERT_EQ(cs.temperature, rebuilt.temperature);
        eb = b->Integrate(cs, &ib);
        ec = c->IntegratePassThrough(recs[i], &temps[i], t_prev, &ic);
      } else {
        eb = b->Integrate(cs, &ib);
        ec = c->Integrate(cs, &ic);
      }
      if (kept) t_prev = cs.t_ns;
      ASSERT_EQ(ea, eb) << i;
      ASSERT_EQ(ea, ec) << i;
      if (!ea) continue;
      ++emitted;
      for (const NavIncrement* x : {&ib, &ic}) {
        ASSERT_EQ(0, std::memcmp(ia.increment.dtheta_b_rad.data(), x->increment.dtheta_b_rad.data(), sizeof(Vec3))) << i;
        ASSERT_EQ(0, std::memcmp(ia.increment.dv_b_mps.data(), x->increment.dv_b_mps.data(), sizeof(Vec3))) << i;
        ASSERT_EQ(ia.increment.t_ns, x->increment.t_ns);
        ASSERT_EQ(ia.faulty_samples, x->faulty_samples);
        ASSERT_EQ(ia.fault_channel_mask, x->fault_channel_mask);
        ASSERT_EQ(ia.contains_gap, x->contains_gap);
      }
    }
    ASSERT_EQ(a->Flush(&ia), b->Flush(&ib));
    EXPECT_EQ(ia.increment.dv_b_mps, ib.increment.dv_b_mps);
    EXPECT_EQ(a->fault_log().size(), b->fault_log().size());
    EXPECT_GT(a->fault_log().size(), 30u);
    EXPECT_EQ(dropped, 1u);
    EXPECT_GT(emitted, 3900u);
    // Nearly every record passes through: the pipeline ships only the rest.
    EXPECT_GT(passed, recs.size() * 95 / 100) << increments;
    EXPECT_LT(passed, recs.size() - 100) << increments;
  }
}

}  // namespace
}  // namespace sinsid::sensor
