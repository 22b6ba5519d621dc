// The paper's tuning experiment (section 3, Figs. 14-18) on simulated drives:
// with the correct Gauss-Markov model (tau_a = 960 s, tau_g = 720 s) the
// outage circular error is smaller than with the wrong one (120 s, 3000 s).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <vector>

#include "replay_test_util.hpp"

namespace sinsid::replay {
namespace {

TEST(ReplayValidation, CorrectGaussMarkovModelGivesSmallerOutageError) {
  double sum_right = 0, sum_wrong = 0;
  // The effect is an expectation over bias realizations: Monte-Carlo over seeds.
  const std::vector<uint64_t> seeds = {11, 12, 13, 14, 15, 16};
  for (uint64_t seed : seeds) {
    const auto s = test::Simulate(test::ShortScenarioJson(seed, 10));
    const ReferenceTrajectory ref = test::Reference(s.truth);
    ReplayConfig right = test::ConfigFor();
    right.outage_every_period_s = 300;
    right.outage_every_length_s = 150;
    ReplayConfig wrong = right;
    wrong.filter.gyro_bias = filter::GaussMarkov3::FromTau(right.filter.gyro_bias.sigma, Vec3::Constant(3000));
    wrong.filter.accel_bias = filter::GaussMarkov3::FromTau(right.filter.accel_bias.sigma, Vec3::Constant(120));
    auto a = Replay(s.drive, right, &ref);
    auto b = Replay(s.drive, wrong, &ref);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_GE(a->outages.size(), 3u);
    std::printf("seed %llu: outage dS vs truth rms right %.3f m, wrong %.3f m\n",
                static_cast<unsigned long long>(seed), a->truth_outage_ds_rms_m, b->truth_outage_ds_rms_m);
    sum_right += a->truth_outage_ds_rms_m * a->truth_outage_ds_rms_m;
    sum_wrong += b->truth_outage_ds_rms_m * b->truth_outage_ds_rms_m;
  }
  const double rms_right = std::sqrt(sum_right / static_cast<double>(seeds.size()));
  const double rms_wrong = std::sqrt(sum_wrong / static_cast<double>(seeds.size()));
  std::printf("Monte-Carlo outage dS vs truth: right %.3f m, wrong %.3f m\n", rms_right, rms_wrong);
  RecordProperty("outage_ds_right_m", std::to_string(rms_right));
  RecordProperty("outage_ds_wrong_m", std::to_string(rms_wrong));
  // On short drives with few heading changes the horizontal accelerometer
  // biases stay entangled with tilt, whatever the tuning: the expected gain is
  // small (measured ~5 %), so only "not worse" is asserted here; the demo
  // drive below shows the paper's effect.
  EXPECT_LT(rms_right, rms_wrong);
}

TEST(ReplayValidation, PaperTuningExperimentOnTheDemoDrive) {
  auto sc = sim::LoadScenarioFile(std::string(SINSID_SOURCE_DIR) + "/datasets/demo/scenario.json");
  ASSERT_TRUE(sc.ok()) << sc.error().ToString();
  auto sim = sim::Simulate(*sc);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const ReferenceTrajectory ref = test::Reference(sim->truth);
  ReplayConfig right;
  // Factory calibration = the deterministic sensor errors of the scenario.
  std::ifstream in(std::string(SINSID_SOURCE_DIR) + "/datasets/demo/replay-config.json");
  ASSERT_TRUE(in.good());
  auto cfg = ReplayConfigFromJson(nlohmann::json::parse(in), "replay-config.json");
  ASSERT_TRUE(cfg.ok()) << cfg.error().ToString();
  right = *cfg;
  right.outage_every_period_s = 400;
  right.outage_every_length_s = 180;
  ReplayConfig wrong = right;
  wrong.filter.gyro_bias = filter::GaussMarkov3::FromTau(right.filter.gyro_bias.sigma, Vec3::Constant(3000));
  wrong.filter.accel_bias = filter::GaussMarkov3::FromTau(right.filter.accel_bias.sigma, Vec3::Constant(120));
  auto a = Replay(sim->drive, right, &ref);
  auto b = Replay(sim->drive, wrong, &ref);
  ASSERT_TRUE(a.ok() && b.ok());
  std::printf("demo drive, 180 s outages every 400 s: dS vs truth rms right %.2f m (max %.2f), wrong %.2f m (max %.2f)\n",
              a->truth_outage_ds_rms_m, a->truth_outage_ds_max_m, b->truth_outage_ds_rms_m, b->truth_outage_ds_max_m);
  RecordProperty("demo_outage_ds_right_m", std::to_string(a->truth_outage_ds_rms_m));
  RecordProperty("demo_outage_ds_wrong_m", std::to_string(b->truth_outage_ds_rms_m));
  EXPECT_LT(a->truth_outage_ds_rms_m, 0.85 * b->truth_outage_ds_rms_m);
  EXPECT_LT(a->truth_outage_ds_max_m, b->truth_outage_ds_max_m);
}

}  // namespace
}  // namespace sinsid::replay
