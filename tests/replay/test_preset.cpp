// IMU grade presets (issue 13): what a preset sets, that config keys override
// it key by key, and that "navigation" is exactly the defaults.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "sinsid/replay/preset.hpp"

namespace sinsid::replay {
namespace {

TEST(ImuPreset, NavigationIsTheDefaults) {
  const ImuPreset* p = FindImuPreset("navigation");
  ASSERT_NE(p, nullptr);
  ReplayConfig c;
  ApplyImuPreset(*p, &c);
  nlohmann::json a = ToJson(c), b = ToJson(ReplayConfig{});
  EXPECT_EQ(a["preset"], "navigation");
  a.erase("preset");
  EXPECT_EQ(a, b);
}

TEST(ImuPreset, MemsSetsTheNoiseModelAndAlignmentAndConfigKeysOverrideIt) {
  auto c = ReplayConfigFromJson(nlohmann::json::parse(R"({"preset": "mems",
      "filter": {"gyro_arw_deg_per_sqrt_h": [0.9, 0.9, 0.9]}})"), "cfg.json");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->preset, "mems");
  EXPECT_EQ(c->alignment_method, AlignmentMethod::kAuto);
  EXPECT_NEAR(c->filter.gyro_arw_rad_per_sqrt_s.x(), 0.9 * kDegToRad / 60.0, 1e-15);    // the config's
  EXPECT_NEAR(c->filter.gyro_bias.sigma.x(), 360.0 * kDegPerHToRadPerS, 1e-12);        // the preset's
  EXPECT_NEAR(c->filter.accel_bias.sigma.z(), 10000.0 * kUgToMps2, 1e-12);
  EXPECT_NEAR(1.0 / c->filter.accel_bias.alpha_per_s.y(), 1000.0, 1e-9);
  // Round trip: the resolved config names the preset and every value.
  auto back = ReplayConfigFromJson(ToJson(*c), "config.resolved.json");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(ToJson(*back), ToJson(*c));
  // The alignment key overrides the preset's method.
  auto s = ReplayConfigFromJson(nlohmann::json::parse(R"({"preset": "tactical", "alignment": {"method": "static"}})"), "c");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->alignment_method, AlignmentMethod::kStatic);
  auto bad = ReplayConfigFromJson(nlohmann::json::parse(R"({"preset": "consumer"})"), "cfg.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "preset");
  EXPECT_NE(bad.error().message.find("mems"), std::string::npos);
}

}  // namespace
}  // namespace sinsid::replay

namespace sinsid::replay {
namespace {

// The preset an import mapping names (DriveMetadata::imu_preset) is the
// default for a config that names none; drives must agree, names must exist.
TEST(ImuPreset, NamedByTheDrivesImportMappings) {
  io::DriveMetadata a, b, none;
  a.name = "a", b.name = "b", none.name = "n";
  a.imu_preset = "mems";
  b.imu_preset = "mems";
  auto p = PresetNamedByDrives({&a, &none, &b});
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  EXPECT_EQ(*p, "mems");
  p = PresetNamedByDrives({&none});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(*p, "");
  b.imu_preset = "tactical";
  p = PresetNamedByDrives({&a, &b});
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().file, "b");
  EXPECT_NE(p.error().message.find("\"mems\""), std::string::npos) << p.error().ToString();
  b.imu_preset = "fog";
  p = PresetNamedByDrives({&b});
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().field, "meta.imu_preset");
}

}  // namespace
}  // namespace sinsid::replay
