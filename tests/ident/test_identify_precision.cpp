// Precision of identification where the data suffice, the CI version of
// scripts/validate-identify-precision.sh (issue #4, section 5): two seeded
// simulated drives (150 s alignment + 8 x 186 s of driving with full circles,
// climbs, banks, rolls, accelerations and stops; IMU 50 Hz, GNSS 1 Hz), one
// unit, shared parameters: the four GM parameters, the gyro z scale factor
// (excited by 900 deg of turning per block), the gyro x misalignment to body z
// (yaw rate leaking into the x gyro: tilt error in every turn) and the
// accelerometer z scale factor (on a level car it only multiplies gravity,
// which a z bias does as well, separable only through the two drives). Start:
// the paper's mis-tuned GM model and a factory calibration that knows no
// scale factor or misalignment. Tolerances come from the posterior: every
// updated parameter within 3 posterior sigma of the truth; the excited ones
// updated.
// Label "validation".
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "ident/ident_validation_util.hpp"
#include "sinsid/solvers/workflow.hpp"

namespace sinsid::ident {
namespace {

constexpr double kRateHz = 50.0;
constexpr double kGyroZScalePpm = 100.0, kGyroXzArcsec = -15.0, kAccelZScalePpm = -90.0;

nlohmann::json Scenario(uint64_t seed, double heading_deg) {
  nlohmann::json block = nlohmann::json::array({
      {{"type", "accelerate"}, {"duration_s", 10}, {"target_speed_mps", 15}},
      {{"type", "cruise"}, {"duration_s", 20}},
      {{"type", "turn"}, {"duration_s", 20}, {"angle_deg", 360}, {"roll_deg", 3}, {"transition_s", 2}},
      {{"type", "cruise"}, {"duration_s", 15}},
      {{"type", "climb"}, {"duration_s", 20}, {"pitch_deg", 4}, {"transition_s", 4}},
      {{"type", "turn"}, {"duration_s", 10}, {"angle_deg", -90}, {"transition_s", 2}},
      {{"type", "brake"}, {"duration_s", 6}, {"target_speed_mps", 5}},
      {{"type", "turn"}, {"duration_s", 15}, {"angle_deg", 270}, {"transition_s", 2}},
      {{"type", "accelerate"}, {"duration_s", 8}, {"target_speed_mps", 18}},
      {{"type", "roll"}, {"duration_s", 10}, {"roll_deg", 5}, {"transition_s", 3}},
      {{"type", "climb"}, {"duration_s", 20}, {"pitch_deg", -4}, {"transition_s", 4}},
      {{"type", "turn"}, {"duration_s", 12}, {"angle_deg", -180}, {"roll_deg", -3}, {"transition_s", 2}},
      {{"type", "stop"}, {"duration_s", 10}, {"transition_s", 3}},
      {{"type", "static"}, {"duration_s", 10}},
  });
  nlohmann::json j = sinsid::test::ShortScenarioJson(seed, 1, kRateHz);
  j["start"]["heading_deg"] = heading_deg;
  j["gnss"]["lever_arm_b_m"] = {0.0, 0.0, 0.0};
  j["imu"]["gyro"]["calibration"] = {{"scale_factor_ppm", {0.0, 0.0, kGyroZScalePpm}},
                                     {"misalignment_arcsec", {{"x_z_arcsec", kGyroXzArcsec}}}};
  j["imu"]["accel"]["calibration"] = {{"scale_factor_ppm", {0.0, 0.0, kAccelZScalePpm}}};
  j["motion"]["segments"] = nlohmann::json::array({{{"type", "static"}, {"duration_s", 150}}});
  j["motion"]["segments"].push_back({{"repeat", 8}, {"segments", block}});
  return j;
}

void Print(const solvers::IdentifyResult& r, const std::vector<double>& tv) {
  for (const auto& st : r.stages) {
    std::printf("stage %-13s %s:%s %d iterations, %lld replays, objective %.8g -> %.8g (%s)\n", st.stage.c_str(),
                st.solve.solver.c_str(), st.solve.algorithm.c_str(), st.solve.iterations,
                static_cast<long long>(st.solve.evaluations), st.solve.initial_objective, st.solve.final_objective,
                st.solve.termination.c_str());
  }
  for (size_t i = 0; i < r.parameters.size(); ++i) {
    const auto& q = r.parameters[i];
    std::printf("%-32s truth %9.4g estimate %9.4g sigma %9.4g z %+6.2f %s\n", q.name.c_str(), tv[i], q.estimate, q.sigma,
                (q.estimate - tv[i]) / q.sigma, q.updated ? "updated" : ("held: " + q.reason).c_str());
  }
}

// Tolerances from the posterior: every updated estimate within 3 sigma of its truth.
void ExpectUpdatedWithinThreeSigma(const solvers::IdentifyResult& r, const std::vector<double>& truth) {
  for (size_t i = 0; i < truth.size(); ++i) {
    const auto& q = r.parameters[i];
    if (q.updated) {
      EXPECT_LT(std::abs(q.estimate - truth[i]), 3.0 * q.sigma) << q.name;
    }
  }
}

// Each solver alone on its natural objective, deterministic first: Ceres (LM)
// on the three calibration parameters with the residual least squares under
// the factory GM model, then NLopt (BOBYQA) on the four GM parameters with
// the innovation likelihood from the Ceres field config.
TEST(IdentifyPrecision, TwoDrivesCeresThenNloptWithinThreePosteriorSigma) {
  const sim::SimulationResult d1 = sinsid::test::Simulate(Scenario(31, 20.0));
  const sim::SimulationResult d2 = sinsid::test::Simulate(Scenario(32, 200.0));
  const test::GmTruth truth;
  const test::GmTruth start{.gyro_tau_s = 3000.0, .gyro_sigma_deg_per_h = 0.3, .accel_tau_s = 120.0, .accel_sigma_ug = 150.0};
  const replay::ReplayConfig c = test::ConfigWithGm(start, kRateHz);
  const std::vector<std::string> det = {"gyro.z.scale_factor_ppm", "gyro.x.misalignment_z_arcsec", "accel.z.scale_factor_ppm"};
  const std::vector<double> det_truth = {kGyroZScalePpm, kGyroXzArcsec, kAccelZScalePpm};
  auto pd = BindParameters(det, c);
  ASSERT_TRUE(pd.ok()) << pd.error().ToString();
  solvers::IdentifyOptions o;
  o.solver = "ceres";
  o.objective = ObjectiveKind::kResidualLeastSquares;
  o.ceres.max_iterations = 6;
  auto rd = solvers::Identify({{"d1", &d1.drive, c, nullptr}, {"d2", &d2.drive, c, nullptr}}, {}, *pd, o);
  ASSERT_TRUE(rd.ok()) << rd.error().ToString();
  Print(*rd, det_truth);
  // Stochastic stage from the field config of the deterministic one.
  const replay::ReplayConfig c2 = rd->configs[0];
  auto ps = BindParameters(test::GmNames(), c2);
  ASSERT_TRUE(ps.ok());
  o.solver = "nlopt:LN_BOBYQA";
  o.objective = ObjectiveKind::kInnovationLikelihood;
  o.nlopt.max_evaluations = 80;
  auto rs = solvers::Identify({{"d1", &d1.drive, c2, nullptr}, {"d2", &d2.drive, c2, nullptr}}, {}, *ps, o);
  ASSERT_TRUE(rs.ok()) << rs.error().ToString();
  const std::vector<double> gm_truth = test::GmValues(truth);
  Print(*rs, gm_truth);

  ExpectUpdatedWithinThreeSigma(*rd, det_truth);
  ExpectUpdatedWithinThreeSigma(*rs, gm_truth);
  // Excited by these drives: the gyro z scale factor (900 deg of turning per
  // block) and the gyro x sensitivity to yaw rate; the two GM sigmas.
  EXPECT_TRUE(rd->parameters[0].updated) << "gyro z scale factor";
  EXPECT_TRUE(rd->parameters[1].updated) << "gyro x misalignment to body z";
  EXPECT_TRUE(rs->parameters[1].updated) << "gyro drift sigma";
  EXPECT_TRUE(rs->parameters[3].updated) << "accel bias sigma";
}

// The default workflow on the same drives and the same seven parameters:
// NLopt on the GM parameters, Ceres on the three calibration parameters,
// alternated.
TEST(IdentifyPrecision, TwoDrivesDefaultWorkflowWithinThreePosteriorSigma) {
  const sim::SimulationResult d1 = sinsid::test::Simulate(Scenario(31, 20.0));
  const sim::SimulationResult d2 = sinsid::test::Simulate(Scenario(32, 200.0));
  const test::GmTruth truth;
  const test::GmTruth start{.gyro_tau_s = 3000.0, .gyro_sigma_deg_per_h = 0.3, .accel_tau_s = 120.0, .accel_sigma_ug = 150.0};
  const replay::ReplayConfig c = test::ConfigWithGm(start, kRateHz);
  std::vector<std::string> names = test::GmNames();
  std::vector<double> tv = test::GmValues(truth);
  for (const char* n : {"gyro.z.scale_factor_ppm", "gyro.x.misalignment_z_arcsec", "accel.z.scale_factor_ppm"}) names.push_back(n);
  for (double v : {kGyroZScalePpm, kGyroXzArcsec, kAccelZScalePpm}) tv.push_back(v);
  auto pp = BindParameters(names, c);
  ASSERT_TRUE(pp.ok()) << pp.error().ToString();
  solvers::IdentifyOptions o;  // solver "auto"
  o.ceres.max_iterations = 6;
  o.nlopt.max_evaluations = 80;
  auto r = solvers::Identify({{"d1", &d1.drive, c, nullptr}, {"d2", &d2.drive, c, nullptr}}, {}, *pp, o);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  Print(*r, tv);
  ExpectUpdatedWithinThreeSigma(*r, tv);
  EXPECT_TRUE(r->parameters[1].updated) << "gyro drift sigma";
  EXPECT_TRUE(r->parameters[3].updated) << "accel bias sigma";
  EXPECT_TRUE(r->parameters[4].updated) << "gyro z scale factor";
  EXPECT_TRUE(r->parameters[5].updated) << "gyro x misalignment to body z";
}

}  // namespace
}  // namespace sinsid::ident
