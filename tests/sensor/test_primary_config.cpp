// PrimaryProcessingConfig: defaults, JSON round trip, errors naming the key,
// edge-unit conversion, schema conformance, and Create() stream checks.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/test_paths.hpp"
#include "sinsid/sensor/primary_processing.hpp"

namespace sinsid::sensor {
namespace {

using nlohmann::json;

TEST(PrimaryConfig, DefaultsAreValidAndDocumentedOffSwitches) {
  PrimaryProcessingConfig c;
  std::string why;
  EXPECT_TRUE(c.IsValid(&why)) << why;
  EXPECT_FALSE(c.smoothing.enabled);  // smoothing off by default for navigation
  EXPECT_FALSE(c.smoothing.apply_to_navigation);
  EXPECT_TRUE(c.robust_filter_enabled);
}

TEST(PrimaryConfig, JsonRoundTrip) {
  PrimaryProcessingConfig c;
  c.spike.false_alarm_probability = 1e-5;
  c.spike.action = Counteraction::kHoldLastGood;
  c.predictor.model = PredictorModel::kLocalLevel;
  c.smoothing.structure = SmootherStructure::kKalman;
  c.smoothing.order = 2;
  c.saturation.gyro_limit_radps = 400.0 * kDegToRad;
  c.decimation.coning_sculling = ConingSculling::kNone;
  const json j = ToJson(c);
  auto back = PrimaryProcessingConfigFromJson(j, "test.json");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(ToJson(*back), j);
  EXPECT_NEAR(back->saturation.gyro_limit_radps, 400.0 * kDegToRad, 1e-12);
  EXPECT_EQ(back->spike.action, Counteraction::kHoldLastGood);
}

TEST(PrimaryConfig, EdgeUnitsConvertedOnLoad) {
  const json j = json::parse(R"({"saturation": {"gyro_limit_deg_per_s": 450, "accel_limit_g": 16},
                                 "predictor": {"gyro_noise_floor_deg_per_s": 0.001},
                                 "stuck": {"gyro_tolerance_deg_per_s": 0.01}})");
  auto c = PrimaryProcessingConfigFromJson(j, "cfg.json");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_NEAR(c->saturation.gyro_limit_radps, 450.0 * kPi / 180.0, 1e-12);
  EXPECT_NEAR(c->saturation.accel_limit_mps2, 16.0 * 9.80665, 1e-12);
  EXPECT_NEAR(c->predictor.gyro_noise_floor_radps, 0.001 * kPi / 180.0, 1e-15);
  EXPECT_NEAR(c->stuck.gyro_tolerance_radps, 0.01 * kPi / 180.0, 1e-15);
}

struct BadCase {
  const char* json_text;
  const char* field;
};

TEST(PrimaryConfig, ErrorsNameTheKey) {
  const BadCase cases[] = {
      {R"({"spike": {"false_alarm_prob": 1e-6}})", "spike.false_alarm_prob"},
      {R"({"spike": {"false_alarm_probability": 0.7}})", "spike.false_alarm_probability"},
      {R"({"decimation": {"nav_rate_hz": "fast"}})", "decimation.nav_rate_hz"},
      {R"({"decimation": {"coning_sculling": "magic"}})", "decimation.coning_sculling"},
      {R"({"goodness_of_fit": {"bins": 100}})", "goodness_of_fit.bins"},
      {R"({"goodness_of_fit": {"window_samples": 1.5}})", "goodness_of_fit.window_samples"},
      {R"({"smoothing": {"order": 3}})", "smoothing.order"},
      {R"({"smoothing": []})", "smoothing"},
      {R"({"stuck": {"enabled": 1}})", "stuck.enabled"},
      {R"({"colour": "blue"})", "colour"},
      {R"({"predictor": {"alpha": 0}})", "predictor.alpha"},
  };
  for (const auto& bc : cases) {
    auto r = PrimaryProcessingConfigFromJson(json::parse(bc.json_text), "cfg.json");
    ASSERT_FALSE(r.ok()) << bc.json_text;
    EXPECT_EQ(r.error().field, bc.field) << bc.json_text << " -> " << r.error().ToString();
    EXPECT_EQ(r.error().file, "cfg.json");
    EXPECT_EQ(r.error().ExitStatus(), 2);
  }
}

// Nominal rates (issue 13): recorded clocks run off nominal; the decimation
// counts samples at the nominal rate and never asks for 99.974307 Hz.
TEST(PrimaryConfig, NominalRatesDecimateBySampleCount) {
  PrimaryProcessingConfig::Decimation d;  // nav_rate_hz "auto"
  auto r = ResolveImuRates(99.974307, d);  // a car log after its time-tag stretch
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_DOUBLE_EQ(r->measured_hz, 99.974307);
  EXPECT_DOUBLE_EQ(r->nominal_hz, 100.0);
  EXPECT_EQ(r->decimation, 1);
  EXPECT_DOUBLE_EQ(r->nav_rate_hz, 100.0);
  EXPECT_TRUE(r->auto_rate);
  for (auto [measured, nominal, n] : {std::tuple{1000.31, 1000.0, 10}, {200.2, 200.0, 2}, {50.0, 50.0, 1},
                                      {104.0, 104.0, 1}, {400.0, 400.0, 4}}) {
    auto a = ResolveImuRates(measured, d);
    ASSERT_TRUE(a.ok());
    EXPECT_DOUBLE_EQ(a->nominal_hz, nominal) << measured;
    EXPECT_EQ(a->decimation, n) << measured;
  }
  // Far from any whole-Hz rate (1 % off 13 Hz): used as measured.
  auto far = ResolveImuRates(13.13, d);
  ASSERT_TRUE(far.ok());
  EXPECT_DOUBLE_EQ(far->nominal_hz, 13.13);
  // A stated nav rate: within the tolerance of a multiple it is used...
  d.nav_rate_hz = 100.0;
  auto s = ResolveImuRates(999.1, d);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->decimation, 10);
  EXPECT_DOUBLE_EQ(s->nominal_hz, 1000.0);
  EXPECT_FALSE(s->auto_rate);
  // ...beyond it the error names the measured rate and what would work.
  auto bad = ResolveImuRates(104.0, d);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "decimation.nav_rate_hz");
  EXPECT_NE(bad.error().message.find("104 Hz"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find("auto"), std::string::npos) << bad.error().message;
  d.nominal_rate_tolerance = 0.05;  // 4 % off: accepted with a wider tolerance
  EXPECT_TRUE(ResolveImuRates(104.0, d).ok());
  // JSON: "auto" and a number; 0 and other strings are refused by name.
  auto ja = PrimaryProcessingConfigFromJson(nlohmann::json::parse(R"({"decimation": {"nav_rate_hz": "auto"}})"), "t");
  ASSERT_TRUE(ja.ok());
  EXPECT_EQ(ja->decimation.nav_rate_hz, 0.0);
  EXPECT_EQ(ToJson(*ja)["decimation"]["nav_rate_hz"], "auto");
  auto jz = PrimaryProcessingConfigFromJson(nlohmann::json::parse(R"({"decimation": {"nav_rate_hz": 0}})"), "t");
  ASSERT_FALSE(jz.ok());
  EXPECT_EQ(jz.error().field, "decimation.nav_rate_hz");
}

// The processor decimates the off-nominal stream by count and keeps the
// measured time stamps of every n-th sample.
TEST(PrimaryConfig, OffNominalStreamKeepsMeasuredTimes) {
  PrimaryProcessingConfig c;
  c.robust_filter_enabled = false;
  c.decimation.nav_rate_hz = 100.0;
  ImuStreamInfo s;
  s.raw_rate_hz = 199.9;  // 0.05 % slow clock
  s.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
  s.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
  auto p = PrimaryProcessor::Create(c, s, {});
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  EXPECT_EQ(p->decimation_factor(), 2);
  EXPECT_DOUBLE_EQ(p->rates().measured_hz, 199.9);
  std::vector<io::ImuRecord> in(21);
  const TimeNs dt_ns = static_cast<TimeNs>(std::llround(1e9 / 199.9));
  for (size_t k = 0; k < in.size(); ++k) {
    in[k].t_ns = 1'000'000'000 + static_cast<TimeNs>(k) * dt_ns;
    in[k].accel[2] = 9.8 / 199.9;
  }
  std::vector<NavIncrement> out;
  NavIncrement inc;
  for (const auto& r : in) {
    if (p->Push(r, nullptr, 0, &inc)) out.push_back(inc);
  }
  ASSERT_EQ(out.size(), 10u);  // the first record only initializes
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].increment.t_ns, in[2 * i + 2].t_ns) << i;
    EXPECT_EQ(out[i].raw_samples, 2u);
    EXPECT_NEAR(out[i].increment.dt_s, 2.0 * NsToS(dt_ns), 1e-12);
  }
}

TEST(PrimaryConfig, CreateChecksTheStream) {
  PrimaryProcessingConfig c;
  ImuStreamInfo s;
  s.raw_rate_hz = 1000.0;
  c.decimation.nav_rate_hz = 300.0;
  auto p = PrimaryProcessor::Create(c, s, {});
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().field, "decimation.nav_rate_hz");
  c.decimation.nav_rate_hz = 200.0;
  s.raw_rate_hz = 0.0;
  EXPECT_FALSE(PrimaryProcessor::Create(c, s, {}).ok());
  s.raw_rate_hz = 1000.0;
  auto ok = PrimaryProcessor::Create(c, s, {});
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->decimation_factor(), 5);
  // P_fa 1e-6 for z ~ t_nu, nu = (2 - lambda) / lambda = 1999 (1 s at 1 kHz):
  // t = z + (z^3 + z) / (4 nu) + (5 z^5 + 16 z^3 + 3 z) / (96 nu^2) with
  // z = 4.891638 (A&S 26.7.5) gives t^2 = 24.0780; chi2_1 would be 23.9281.
  EXPECT_NEAR(ok->spike_threshold_z2(), 24.0780, 1e-3);
  ImuCalibration bad;
  bad.gyro.scale_factor = Vec3(-1.0, 0.0, 0.0);  // K singular
  EXPECT_FALSE(PrimaryProcessor::Create(c, s, bad).ok());
}

TEST(PrimaryConfig, EchoValidatesAgainstSchema) {
  if (std::system("python3 -c 'import jsonschema' 2>/dev/null") != 0) GTEST_SKIP() << "python3-jsonschema absent";
  const auto dir = test::ScratchDir("primary_config_schema");
  const auto cfg_path = dir / "config.json";
  std::ofstream(cfg_path) << ToJson(PrimaryProcessingConfig{}).dump(2);
  const auto schema = test::SourceDir() / "schemas" / "primary-processing.schema.json";
  const std::string cmd = "python3 -c 'import json,sys,jsonschema; jsonschema.validate(json.load(open(sys.argv[1])), "
                          "json.load(open(sys.argv[2])))' '" + cfg_path.string() + "' '" + schema.string() + "'";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  // And the schema rejects an unknown key (additionalProperties: false).
  std::ofstream(cfg_path) << R"({"spike": {"treshold": 3}})";
  EXPECT_NE(std::system((cmd + " 2>/dev/null").c_str()), 0);
}

}  // namespace
}  // namespace sinsid::sensor
