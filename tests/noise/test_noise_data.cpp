// Shared-data validation (skips when ../shared/datasets is absent):
//  * smac cont.imu1 (Xsens MTi-G gyro X, 100 Hz, 5000 s): two-GM fits vs the
//    published GMWM fits (SOURCE.md), robust and classical;
//  * ADIS16405 static record: the full fit runs and is self-consistent;
//  * imu_tk xsens multi-position data: our calibration vs imu_tk's printed one.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "common/test_paths.hpp"
#include "sinsid/noise/allan.hpp"
#include "sinsid/noise/multipos_calibration.hpp"
#include "sinsid/noise/noise_model.hpp"
#include "sinsid/noise/static_record.hpp"

using namespace sinsid;
using namespace sinsid::noise;

namespace {

// GMWM AR1 (phi, SIGMA2) at dt = 0.01 s -> (tau, sigma) as SOURCE.md does.
struct Gm { double tau_s, sigma; };
Gm FromAr1(double phi, double sigma2) { return {-0.01 / std::log(phi), std::sqrt(sigma2 / (1.0 - phi * phi))}; }

Gm SlowTerm(const NoiseModel& m) {
  const auto gm = m.GaussMarkovTerms();
  return {gm.back().tau_s, gm.back().value};
}

}  // namespace

TEST(NoiseData, SmacContImu1TwoGaussMarkovVsGmwm) {
  SINSID_REQUIRE_DATASET("smac-imudata-static/derived/cont_imu1_gyroX_f64le.bin");
  const auto path = test::SharedDatasets() / "smac-imudata-static/derived/cont_imu1_gyroX_f64le.bin";
  // Units are not stated in the repository; taken as rad/s (SOURCE.md: consistent magnitudes).
  auto rec = ReadRawF64(path.string(), 100.0, SensorKind::kGyro, "x", 1.0);
  ASSERT_TRUE(rec.ok()) << rec.error().ToString();
  ASSERT_EQ(rec->channels[0].y.size(), 500000u);
  const Gm gmwm_robust = FromAr1(9.946183e-01, 1.214890e-09);    // tau 1.85 s, sigma 3.36e-4
  const Gm gmwm_classic = FromAr1(9.939795e-01, 1.176002e-09);   // tau 1.66 s, sigma 3.13e-4
  EXPECT_NEAR(gmwm_robust.tau_s, 1.85, 0.01);
  EXPECT_NEAR(gmwm_robust.sigma, 3.36e-4, 0.01e-4);

  for (int robust = 0; robust < 2; ++robust) {
    std::vector<double> y = rec->channels[0].y;
    OutlierReport orep;
    if (robust) orep = ReplaceOutliersMad(&y, 10.0);
    auto c = ComputeAllanDeviation(y.data(), y.size(), 100.0, {.points_per_octave = 4});
    ASSERT_TRUE(c.ok());
    // GMWM's model: 2 x AR1, no separate white term (the fast AR1 is the white part).
    AllanFitOptions o = AllanFitOptions::GaussMarkov(2, /*with_white=*/false);
    o.huber = robust;
    auto f = FitAllan(*c, o);
    ASSERT_TRUE(f.ok()) << f.error().ToString();
    const Gm ours = SlowTerm(f->model);
    const Gm ref = robust ? gmwm_robust : gmwm_classic;
    const double ft = ours.tau_s / ref.tau_s, fs = ours.sigma / ref.sigma;
    std::printf("cont.imu1 %s (%zu samples replaced): slow GM tau %.3f s sigma %.3e  | GMWM tau %.3f sigma %.3e | "
                "factors tau %.3f sigma %.3f | fast GM tau %.4f s sigma %.3e | chi2/dof %.2f\n",
                robust ? "robust" : "classical", orep.n_replaced, ours.tau_s, ours.sigma, ref.tau_s, ref.sigma, ft, fs,
                f->model.GaussMarkovTerms()[0].tau_s, f->model.GaussMarkovTerms()[0].value, f->summary.chi2_per_dof);
    // Stated tolerance (docs/noise.md sec. 5): Allan fit vs GMWM, slow term.
    // Robust: tau within x1.7; classical (outliers left in, GMWM classical is
    // also outlier-affected): within x2.2. sigma within 30 % for both.
    EXPECT_LT(std::fabs(std::log(ft)), std::log(robust ? 1.7 : 2.2));
    EXPECT_LT(std::fabs(fs - 1.0), 0.30);
    if (robust) {
      EXPECT_GT(orep.n_replaced, 0u);
      EXPECT_LT(orep.n_replaced, 2000u);
    }
  }
}

// The autocovariance GM fit of cont.imu1 as `sinsid allan` runs it (2 GM
// terms seeded by the Allan fit): the slow term's sigmas are honest (before:
// tau 1.81 s +- 6.5e-17 s), the fast term's tau_c on its bound has none.
TEST(NoiseData, SmacContImu1AutocovarianceSigmas) {
  SINSID_REQUIRE_DATASET("smac-imudata-static/derived/cont_imu1_gyroX_f64le.bin");
  const auto path = test::SharedDatasets() / "smac-imudata-static/derived/cont_imu1_gyroX_f64le.bin";
  auto rec = ReadRawF64(path.string(), 100.0, SensorKind::kGyro, "x", 1.0);
  ASSERT_TRUE(rec.ok()) << rec.error().ToString();
  const std::vector<double>& y = rec->channels[0].y;
  auto c = ComputeAllanDeviation(y.data(), y.size(), 100.0, {.points_per_octave = 4});
  ASSERT_TRUE(c.ok());
  auto gm = FitAllan(*c, AllanFitOptions::GaussMarkov(2));
  ASSERT_TRUE(gm.ok());
  auto acf = ComputeAutocovariance(y.data(), y.size(), 100.0, y.size() / 20);
  ASSERT_TRUE(acf.ok());
  auto af = FitAutocovariance(*acf, {.n_gauss_markov = 2}, &gm->model);
  ASSERT_TRUE(af.ok()) << af.error().ToString();
  const auto terms = af->model.GaussMarkovTerms();
  const NoiseTerm& slow = terms.back();
  std::printf("cont.imu1 ACF fit: slow tau %.3f +- %.3g s, sigma %.3e +- %.2e; fast tau %.4f s (at bound %d) +- %g\n",
              slow.tau_s, slow.tau_sd_s, slow.value, slow.value_sd, terms[0].tau_s, terms[0].at_bound, terms[0].tau_sd_s);
  ASSERT_FALSE(slow.at_bound);
  // Per-lag SNR sigma^2 sqrt(N) / R(0) ~ 1.6 for the slow term: tau_c is resolved to tens of percent, not 1e-17.
  EXPECT_GT(slow.tau_sd_s / slow.tau_s, 0.05);
  EXPECT_LT(slow.tau_sd_s / slow.tau_s, 2.0);
  EXPECT_GT(slow.value_sd / slow.value, 0.01);
  // GMWM's slow AR1 (tau 1.66-1.85 s) lies within 2 sigma of the estimate.
  EXPECT_LT(std::fabs(slow.tau_s - 1.75), 2.0 * slow.tau_sd_s);
  if (terms[0].at_bound) {
    EXPECT_TRUE(std::isnan(terms[0].tau_sd_s));
  }
}

TEST(NoiseData, AdisStaticRecordFits) {
  SINSID_REQUIRE_DATASET("smac-imudata-static/derived/adis_16405_imu1_part1_rows0-499999.csv.gz");
  const auto d = test::SharedDatasets() / "smac-imudata-static/derived";
  // Units (SOURCE.md inference): deg/s and g.
  auto rec = ReadCsvRecord({(d / "adis_16405_imu1_part1_rows0-499999.csv.gz").string(),
                            (d / "adis_16405_imu1_part2_rows500000-999999.csv.gz").string()},
                           100.0, kDegToRad, kStandardGravity_mps2);
  ASSERT_TRUE(rec.ok()) << rec.error().ToString();
  ASSERT_EQ(rec->channels.size(), 6u);
  ASSERT_EQ(rec->channels[0].y.size(), 1000000u);
  for (const StaticChannel& ch : rec->channels) {
    auto c = ComputeAllanDeviation(ch.y.data(), ch.y.size(), 100.0, {.points_per_octave = 4});
    ASSERT_TRUE(c.ok());
    auto ieee = FitAllan(*c, AllanFitOptions::Ieee());
    auto gm = FitAllan(*c, AllanFitOptions::GaussMarkov(1));
    ASSERT_TRUE(ieee.ok() && gm.ok());
    const double N = ieee->model.Find(TermKind::kWhite)->value;
    // White noise dominates at tau0 for this MEMS: N / sqrt(tau0) close to the sample sd.
    double m = 0, v = 0;
    for (double x : ch.y) m += x;
    m /= ch.y.size();
    for (double x : ch.y) v += (x - m) * (x - m);
    const double sd = std::sqrt(v / ch.y.size());
    std::printf("ADIS %s: N %.3e (%s) sd*sqrt(dt) %.3e; GM sigma %.3e tau %.1f s; IEEE chi2/dof %.2f, GM chi2/dof %.2f\n",
                ch.name.c_str(), N, ch.kind == SensorKind::kGyro ? "rad/sqrt(s)" : "m/s/sqrt(s)", sd * 0.1,
                gm->model.GaussMarkovTerms()[0].value, gm->model.GaussMarkovTerms()[0].tau_s,
                ieee->summary.chi2_per_dof, gm->summary.chi2_per_dof);
    // Quantised (0.05 deg/s, 0.0033 g) MEMS data: white noise dominates at tau0.
    EXPECT_NEAR(N / (sd * 0.1), 1.0, 0.5);
  }
}

TEST(NoiseData, XsensMultiPositionVsImuTk) {
  SINSID_REQUIRE_DATASET("imu_tk-xsens-multipos/xsens_acc.mat");
  const auto d = test::SharedDatasets() / "imu_tk-xsens-multipos";
  auto acc = ReadImuTkTriad((d / "xsens_acc.mat").string());
  auto gyr = ReadImuTkTriad((d / "xsens_gyro.mat").string());
  ASSERT_TRUE(acc.ok() && gyr.ok());
  // imu_tk's printed result (datasets/README.md).
  ImuTkTriad ia, ig;
  ia.T << 1, -0.0033593, -0.00890639, 0, 1, -0.0213341, 0, 0, 1;
  ia.K = Vec3(0.00241278, 0.00242712, 0.00241168);
  ia.B = Vec3(33124.2, 33275.2, 32364.4);
  ig.T << 1, 0.00593634, 0.00111101, 0.00808812, 1, -0.0535569, 0.0253067, -0.0025513, 1;
  ig.K = Vec3(0.000209295, 0.000209899, 0.000209483);
  ig.B = Vec3(32777.1, 32459.8, 32511.8);
  const double kImuTkAccCost = 0.120131, kImuTkGyroCost = 0.00150696;  // imu_tk's console output
  struct Variant {
    const char* name;
    PoseSampleSelection sel;
    GyroCostDefinition gyro;
  };
  for (const Variant& v : {Variant{"imu_tk definitions (first 100 samples, motion-only RK4)", PoseSampleSelection::kFirst,
                                   GyroCostDefinition::kImuTk},
                           Variant{"centred 100 samples, selected-window gyro cost", PoseSampleSelection::kCentred,
                                   GyroCostDefinition::kSelectedWindows}}) {
    MultiPosOptions o;  // imu_tk's example settings
    o.acc_raw.offset_counts = Vec3::Constant(32768.0);
    o.acc_raw.counts_per_si = Vec3::Zero();  // ellipsoid start
    o.gyro_raw.offset_counts = Vec3::Constant(32768.0);
    o.gyro_raw.counts_per_si = Vec3::Constant(6258.0);
    o.acc_selection = v.sel;
    o.gyro_cost = v.gyro;
    const auto t0 = std::chrono::steady_clock::now();
    auto r = CalibrateMultiPosition(*acc, *gyr, o);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    const double acc_theirs = AccCostImuTk(*acc, *r, ia, o.gravity_mps2);
    const double gyr_theirs_printed = GyroCostImuTk(*acc, *gyr, *r, ia, ig);
    // The gyro bias is not fitted (mean of the initial interval) and the
    // gravity directions come from the accelerometer calibration; the .calib
    // files round both (B to 0.1 count moves the cost by 0.2 %): compare
    // imu_tk's gyro T, K with the bias and the directions held equal to ours.
    ImuTkTriad ig_b = ig;
    ig_b.B = r->gyro_imutk.B;
    const double gyr_theirs = GyroCostImuTk(*acc, *gyr, *r, r->acc_imutk, ig_b);
    std::printf("xsens [%s]: %zu poses, multiplier %d, %.1f ms\n", v.name, r->selected.size(), r->threshold_multiplier, ms);
    std::printf("  acc cost ours %.6f, imu_tk calib on our samples %.6f (imu_tk printed %.6f)\n", r->acc_cost, acc_theirs,
                kImuTkAccCost);
    std::printf("  gyro cost ours %.8f, imu_tk calib on our pose pairs %.8f (with its rounded B %.8f; imu_tk printed "
                "%.8f)\n", r->gyro_cost, gyr_theirs, gyr_theirs_printed, kImuTkGyroCost);
    std::printf("  acc K %.8f %.8f %.8f B %.1f %.1f %.1f T01 %.6f T02 %.6f T12 %.6f\n", r->acc_imutk.K.x(),
                r->acc_imutk.K.y(), r->acc_imutk.K.z(), r->acc_imutk.B.x(), r->acc_imutk.B.y(), r->acc_imutk.B.z(),
                r->acc_imutk.T(0, 1), r->acc_imutk.T(0, 2), r->acc_imutk.T(1, 2));
    std::printf("  gyro K %.9f %.9f %.9f T %s\n", r->gyro_imutk.K.x(), r->gyro_imutk.K.y(), r->gyro_imutk.K.z(),
                nlohmann::json(ToJson(r->gyro_imutk)["T"]).dump().c_str());
    // Same samples, same cost: our minimiser must not be worse than imu_tk's result.
    EXPECT_LE(r->acc_cost, acc_theirs * 1.0001);
    EXPECT_LE(r->gyro_cost, gyr_theirs * 1.0001);
    if (v.gyro == GyroCostDefinition::kImuTk) {
      // imu_tk's own definitions reproduce its printed selection and costs.
      EXPECT_EQ(r->threshold_multiplier, 6);
      EXPECT_NEAR(r->acc_cost / kImuTkAccCost, 1.0, 1e-3);
      EXPECT_NEAR(r->gyro_cost / kImuTkGyroCost, 1.0, 1e-4);
    } else {
      EXPECT_LE(r->acc_cost, kImuTkAccCost * 1.05);
    }
    // The parameters agree with imu_tk's.
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(r->acc_imutk.K[i] / ia.K[i], 1.0, 2e-3);
      EXPECT_NEAR(r->acc_imutk.B[i], ia.B[i], 5.0);
      EXPECT_NEAR(r->gyro_imutk.K[i] / ig.K[i], 1.0, 5e-3);
    }
    EXPECT_NEAR(r->acc_imutk.T(1, 2), ia.T(1, 2), 2e-3);
    EXPECT_NEAR(r->gyro_imutk.T(1, 2), ig.T(1, 2), 3e-3);
  }
}
