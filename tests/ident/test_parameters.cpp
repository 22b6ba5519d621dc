// Parameter names, units, transforms and their place in ReplayConfig.
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <set>

#include "sinsid/ident/parameters.hpp"
#include "sinsid/sensor/calibration.hpp"

namespace sinsid::ident {
namespace {

TEST(Parameters, EveryNameRoundTripsThroughTheConfig) {
  const auto defs = AllParameterDefs();
  ASSERT_GE(defs.size(), 60u);
  std::set<std::string> names;
  for (const ParameterDef& d : defs) {
    EXPECT_TRUE(names.insert(d.name).second) << d.name;
    auto again = LookupParameter(d.name);
    ASSERT_TRUE(again.ok()) << d.name;
    replay::ReplayConfig c;
    const double v = d.transform == Transform::kLog ? 0.37 * (d.lower + d.upper) / 2 : 0.123 * d.upper;
    SetValue(d, v, &c);
    EXPECT_NEAR(GetValue(d, c), v, 1e-12 * std::abs(v)) << d.name;
    EXPECT_FALSE(d.unit.empty()) << d.name;
  }
}

TEST(Parameters, EdgeUnitsMapToSiFields) {
  replay::ReplayConfig c;
  SetValue(*LookupParameter("gyro.y.drift_sigma_deg_per_h"), 0.5, &c);
  EXPECT_NEAR(c.filter.gyro_bias.sigma.y(), 0.5 * kDegToRad / 3600.0, 1e-18);
  SetValue(*LookupParameter("accel.all.bias_tau_s"), 960.0, &c);
  EXPECT_DOUBLE_EQ(c.filter.accel_bias.alpha_per_s.x(), 1.0 / 960.0);
  EXPECT_DOUBLE_EQ(c.filter.accel_bias.alpha_per_s.z(), 1.0 / 960.0);
  SetValue(*LookupParameter("accel.z.turn_on_bias_ug"), 250.0, &c);
  EXPECT_NEAR(c.calibration.accel.bias.z(), 250e-6 * kStandardGravity_mps2, 1e-15);
  SetValue(*LookupParameter("gyro.x.misalignment_z_arcsec"), 20.0, &c);
  EXPECT_NEAR(c.calibration.gyro.misalignment(0, 2), 20.0 * kArcsecToRad, 1e-18);  // sensor x sees body z
  EXPECT_EQ(c.calibration.gyro.misalignment(2, 0), 0.0);
  SetValue(*LookupParameter("gyro.all.arw_deg_per_sqrt_h"), 0.06, &c);
  EXPECT_NEAR(c.filter.gyro_arw_rad_per_sqrt_s.x(), 0.06 * kDegToRad / 60.0, 1e-18);  // sqrt(h) = 60 sqrt(s)
  SetValue(*LookupParameter("gnss.all.time_offset_ms"), -20.0, &c);
  EXPECT_DOUBLE_EQ(c.gnss_time_offset_s, -0.02);
  SetValue(*LookupParameter("gnss.y.lever_arm_m"), 0.4, &c);
  EXPECT_TRUE(c.lever_arm_override);
  EXPECT_DOUBLE_EQ(c.lever_arm_b_m.y(), 0.4);
}

TEST(Parameters, SolverTransformAndItsDerivative) {
  for (const char* n : {"gyro.all.drift_tau_s", "accel.x.scale_factor_ppm"}) {
    Parameter p;
    p.def = *LookupParameter(n);
    for (double v : {3.0, 720.0, 5000.0}) {
      const double u = ToSolver(p, v);
      EXPECT_NEAR(FromSolver(p, u), v, 1e-9 * v);
      const double h = 1e-6;
      const double num = (FromSolver(p, u + h) - FromSolver(p, u - h)) / (2 * h);
      EXPECT_NEAR(ValuePerSolverUnit(p, u), num, 1e-6 * std::abs(num)) << n;
    }
  }
}

TEST(Parameters, ListsExpandAndRejectOverlaps) {
  auto l = ExpandParameterList("gm, biases,gnss.all.sigma_scale");
  ASSERT_TRUE(l.ok());
  EXPECT_EQ(l->size(), 4u + 6u + 1u);
  auto m = ExpandParameterList("misalignments");
  ASSERT_TRUE(m.ok());
  // Body frame fixed by the accelerometer triad: accel x_y, x_z, y_z are not in the group.
  ASSERT_EQ(m->size(), 9u);
  for (const char* n : {"accel.x.misalignment_y_arcsec", "accel.x.misalignment_z_arcsec", "accel.y.misalignment_z_arcsec"}) {
    EXPECT_EQ(std::count(m->begin(), m->end(), n), 0) << n;
  }
  EXPECT_EQ(std::count(m->begin(), m->end(), "accel.z.misalignment_y_arcsec"), 1);
  EXPECT_FALSE(ExpandParameterList("gyro.all.drift_tau_s,gyro.x.drift_tau_s").ok());
  EXPECT_FALSE(ExpandParameterList("gm,gyro.all.drift_tau_s").ok());
  auto bad = ExpandParameterList("gyro.w.drift_tau_s");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "gyro.w.drift_tau_s");
  EXPECT_FALSE(ExpandParameterList("accel.x.turn_on_bias_ug:per_flight").ok());
  auto pd = ExpandParameterList("biases:per_drive");
  ASSERT_TRUE(pd.ok());
  EXPECT_EQ(pd->front(), "gyro.x.turn_on_bias_deg_per_h:per_drive");
}

// Several drives: one value unless ":per_drive" (":shared" says so explicitly); every
// parameter has a prior, the stated sigma of the factory calibration where
// there is one (source "factory"), else its quantity's default.
TEST(Parameters, PerDriveOnlyWhenAskedAndEveryParameterHasAPrior) {
  replay::ReplayConfig c;
  c.calibration.gyro.scale_factor_sigma = Vec3(-1.0, -1.0, 40e-6);
  auto l = ExpandParameterList("gyro.x.turn_on_bias_deg_per_h:per_drive,accel.y.turn_on_bias_ug:shared,"
                               "gyro.z.scale_factor_ppm,gyro.x.scale_factor_ppm,gm");
  ASSERT_TRUE(l.ok());
  auto one = BindParameters(*l, c);
  auto two = BindParameters(*l, c);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_TRUE((*one)[0].per_drive);  // one coordinate on a single drive (Problem::Create)
  EXPECT_TRUE((*two)[0].per_drive);
  EXPECT_FALSE((*two)[1].per_drive);
  EXPECT_FALSE((*two)[2].per_drive);
  for (const auto& p : *two) ASSERT_TRUE(p.prior.has_value()) << p.def.name;
  EXPECT_EQ((*two)[2].prior->source, "factory");
  EXPECT_NEAR((*two)[2].prior->sigma, 40.0, 1e-9);
  EXPECT_EQ((*two)[3].prior->source, "default");
  EXPECT_EQ((*two)[3].prior->sigma, 1000.0);
  // Log parameters: the default prior is relative (sigma of ln value).
  EXPECT_NEAR((*two)[4].prior->sigma / (*two)[4].prior->value, 1.5, 1e-12);  // gyro.all.drift_tau_s
  EXPECT_EQ((*two)[4].lower, 30.0);  // a 1-s "drift" is white noise
}

// An IMU preset sets the default priors and bounds of its grade (issue 13):
// the hold decisions (information gain = prior sigma / posterior sigma) follow it.
TEST(Parameters, PresetSetsDefaultPriorsAndBounds) {
  auto l = ExpandParameterList("gyro.z.turn_on_bias_deg_per_h,accel.x.turn_on_bias_ug,gyro.z.scale_factor_ppm,"
                               "gyro.z.misalignment_x_arcsec,gyro.all.drift_tau_s");
  ASSERT_TRUE(l.ok());
  replay::ReplayConfig nav, mems;
  mems.preset = "mems";
  auto a = BindParameters(*l, nav), b = BindParameters(*l, mems);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ((*a)[0].prior->sigma, 1.0);
  EXPECT_EQ((*b)[0].prior->sigma, 1800.0);
  EXPECT_EQ((*b)[0].upper, 36000.0);
  EXPECT_EQ((*b)[1].prior->sigma, 20000.0);
  EXPECT_EQ((*b)[2].prior->sigma, 20000.0);
  EXPECT_EQ((*b)[3].prior->sigma, 3600.0);
  EXPECT_EQ((*a)[4].lower, 30.0);
  EXPECT_EQ((*b)[4].lower, 5.0);
  // A factory sigma stated in the config still wins over the preset.
  mems.calibration.gyro.scale_factor_sigma = Vec3(-1.0, -1.0, 500e-6);
  auto c = BindParameters(*l, mems);
  ASSERT_TRUE(c.ok());
  EXPECT_NEAR((*c)[2].prior->sigma, 500.0, 1e-9);
  EXPECT_EQ((*c)[2].prior->source, "factory");
}

// The stated sigmas round-trip through the config JSON.
TEST(Parameters, FactorySigmasRoundTripThroughTheCalibrationJson) {
  nlohmann::json j = {{"gyro", {{"scale_factor_ppm", {1, 2, 3}}, {"scale_factor_ppm_sigma", {nullptr, 20, 30}},
                                {"bias_deg_per_h_sigma", {0.1, 0.1, 0.2}}}},
                      {"accel", {{"misalignment_arcsec_sigma", {{"z_x_arcsec", 15}}}}}};
  auto cal = sensor::ImuCalibrationFromJson(j, "test");
  ASSERT_TRUE(cal.ok()) << cal.error().ToString();
  EXPECT_LT(cal->gyro.scale_factor_sigma.x(), 0);
  EXPECT_NEAR(cal->gyro.scale_factor_sigma.y(), 20e-6, 1e-18);
  EXPECT_NEAR(cal->accel.misalignment_sigma(2, 0), 15 * kArcsecToRad, 1e-15);
  auto back = sensor::ImuCalibrationFromJson(sensor::ToJson(*cal), "test");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->gyro.scale_factor_sigma, cal->gyro.scale_factor_sigma);
  EXPECT_EQ(back->gyro.bias_sigma, cal->gyro.bias_sigma);
  EXPECT_EQ(back->accel.misalignment_sigma, cal->accel.misalignment_sigma);
  nlohmann::json neg = {{"gyro", {{"scale_factor_ppm_sigma", {-1, 2, 3}}}}};
  auto bad = sensor::ImuCalibrationFromJson(neg, "test");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "scale_factor_ppm_sigma");
}

TEST(Parameters, BindTakesFactoryValuesAndOverridesAreChecked) {
  replay::ReplayConfig c;
  c.filter.accel_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(80 * kUgToMps2), Vec3::Constant(120.0));
  auto p = BindParameters({"accel.all.bias_tau_s", "accel.y.bias_sigma_ug", "gyro.z.scale_factor_ppm:per_drive"}, c);
  ASSERT_TRUE(p.ok());
  EXPECT_NEAR((*p)[0].factory, 120.0, 1e-9);
  EXPECT_NEAR((*p)[1].factory, 80.0, 1e-9);
  EXPECT_TRUE((*p)[2].per_drive);
  nlohmann::json ov = {{"accel.all.bias_tau_s", {{"lower", 10}, {"upper", 5000}, {"prior", {{"value", 900}, {"sigma", 300}}}}}};
  ASSERT_TRUE(ApplyParameterOverrides(ov, "p.json", &*p).ok());
  EXPECT_EQ((*p)[0].lower, 10);
  ASSERT_TRUE((*p)[0].prior.has_value());
  EXPECT_EQ((*p)[0].prior->sigma, 300);
  nlohmann::json typo = {{"accel.all.bias_tau_s", {{"lowr", 10}}}};
  auto s = ApplyParameterOverrides(typo, "p.json", &*p);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().field, "accel.all.bias_tau_s.lowr");
  nlohmann::json outside = {{"accel.all.bias_tau_s", {{"lower", 200}}}};
  EXPECT_FALSE(ApplyParameterOverrides(outside, "p.json", &*p).ok());
  // noise-priors.json of `sinsid allan`.
  nlohmann::json allan = {{"format", "sinsid-noise-priors"},
                          {"priors", {{{"name", "accel.y.bias_sigma_ug"}, {"unit", "ug"}, {"value", 95}, {"sigma", 10}},
                                      {{"name", "gyro.x.arw_deg_per_sqrt_h"}, {"unit", "deg/sqrt(h)"}, {"value", 0.01}, {"sigma", 0.001}}}}};
  ASSERT_TRUE(ApplyParameterOverrides(allan, "noise-priors.json", &*p).ok());
  ASSERT_TRUE((*p)[1].prior.has_value());
  EXPECT_EQ((*p)[1].prior->value, 95);
  EXPECT_EQ((*p)[1].prior->source, "allan");
  // A log parameter needs a positive start.
  replay::ReplayConfig z;
  z.filter.gnss.sigma_scale = 0.0;
  EXPECT_FALSE(BindParameters({"gnss.all.sigma_scale"}, z).ok());
}

}  // namespace
}  // namespace sinsid::ident
