// Importers on the real shared data sets: counts, rates and units against the
// figures of each data set's SOURCE.md (and datasets/README.md). Skip cleanly
// when /work/shared/datasets is absent.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "common/test_paths.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace {

std::string Ds(const std::string& rel) { return (test::SharedDatasets() / rel).string(); }
std::string Mapping(const std::string& name) { return (test::SourceDir() / "datasets/mappings" / name).string(); }

double MeanRateHz(const ImuSeries& s) {
  return static_cast<double>(s.records.size() - 1) / NsToS(s.records.back().t_ns - s.records.front().t_ns);
}
Vec3 MeanAccel(const ImuSeries& s, size_t n) {
  Vec3 m = Vec3::Zero();
  for (size_t i = 0; i < n; ++i) m += Vec3(s.records[i].accel[0], s.records[i].accel[1], s.records[i].accel[2]);
  return m / static_cast<double>(n);
}

TEST(DatasetGnssInsSim, CountsRatesUnitsAndOutage) {
  SINSID_REQUIRE_DATASET("gnss-ins-sim-public/time.csv");
  auto r = ImportGnssInsSim(Ds("gnss-ins-sim-public"), {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& d = r->drive;
  EXPECT_EQ(d.imu.records.size(), 57700u);  // 577 s at 100 Hz
  EXPECT_NEAR(d.meta.imu_rate_hz, 100.0, 1e-6);
  EXPECT_NEAR(d.meta.gnss_rate_hz, 1.0, 1e-9);
  // Static first 300 s: specific force z ~ -g (FRD, level), rates ~ Earth rate.
  const Vec3 f = MeanAccel(d.imu, 10000) / 0.01;  // velocity increments over 10 ms
  EXPECT_NEAR(f.z(), -9.81, 0.02);
  EXPECT_LT(std::hypot(f.x(), f.y()), 0.05);
  double w_max = 0;
  for (size_t i = 0; i < 10000; ++i) w_max = std::max(w_max, std::abs(d.imu.records[i].gyro[2]) / 0.01);
  EXPECT_LT(w_max, 0.01);  // rad/s: deg/s were converted (the raw column is ~1e-3 deg/s noise)
  // 577 epochs, 30 with visibility 0 (the 30 s outage) dropped.
  EXPECT_EQ(r->report.gnss_epochs_dropped_unavailable, 30u);
  EXPECT_EQ(d.gnss.size(), 547u);
  ASSERT_EQ(r->report.gnss_gaps.size(), 1u);
  EXPECT_NEAR(r->report.gnss_gaps[0].length_s(), 31.0, 1e-9);
  EXPECT_TRUE(r->report.imu_gaps.empty());
  // truth/meta.json gps_err: stdp [1, 1, 2] N E D, stdv [0.03, 0.03, 0.06].
  EXPECT_EQ(d.gnss[0].sigma_pos_enu_m, Vec3(1, 1, 2));
  EXPECT_EQ(d.gnss[0].sigma_vel_enu_mps, Vec3(0.03, 0.03, 0.06));
  EXPECT_NEAR(d.gnss[0].lat_rad * kRadToDeg, 55.75, 1e-3);
  EXPECT_TRUE(r->report.skipped.empty());
}

TEST(DatasetRtklibWalk, PosFile) {
  SINSID_REQUIRE_DATASET("rtklibexplorer-walk0827/gnss_1730_sf.pos");
  LoadOptions opt;
  opt.geoid_offset_m = -16.0;
  auto r = ImportRtklibPos(Ds("rtklibexplorer-walk0827/gnss_1730_sf.pos"), opt);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& g = r->drive.gnss;
  ASSERT_EQ(g.size(), 536u);
  EXPECT_NEAR(r->drive.meta.gnss_rate_hz, 4.0, 1e-9);
  size_t fixed = 0, flt = 0;
  for (const auto& e : g) {
    fixed += e.fix == GnssFix::kRtkFixed;
    flt += e.fix == GnssFix::kRtkFloat;
  }
  EXPECT_EQ(fixed, 349u);
  EXPECT_EQ(flt, 187u);
  EXPECT_TRUE(g[0].has_velocity);
  EXPECT_NEAR(g[0].h_m, 1601.435 - 16.0, 1e-9);
  EXPECT_NEAR(g[0].sigma_pos_enu_m.x(), 0.0098995, 1e-12);
  // 2025/08/28 17:30:39.749 GPST = week 2381, 408639.749 s.
  EXPECT_EQ(g[0].t_ns, (2381LL * 604800 + 408639) * kNsPerS + 749'000'000);
  EXPECT_TRUE(r->report.gnss_gaps.empty());
}

TEST(DatasetRtklibWalk, ImuCsvWithTagToleratesExactlyTheTwoTruncatedLines) {
  SINSID_REQUIRE_DATASET("rtklibexplorer-walk0827/imu_1730.csv");
  const std::string csv = Ds("rtklibexplorer-walk0827/imu_1730.csv");
  LoadOptions tol;
  tol.tolerant = true;
  auto r = ImportCsv(Mapping("rtklibexplorer-imu.json"), {csv}, tol);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->report.skipped.size(), 2u);
  EXPECT_EQ(r->report.skipped[0].line, 1);
  EXPECT_EQ(r->report.skipped[1].line, 20457);  // 20457 lines, the last without newline
  const Drive& d = r->drive;
  EXPECT_EQ(d.imu.records.size(), 20455u);
  // |a| ~ 1.01 g at rest (start of the walk), sensor +z up.
  const Vec3 f = MeanAccel(d.imu, 500);
  EXPECT_NEAR(f.norm() / kStandardGravity_mps2, 1.01, 0.01);
  EXPECT_GT(f.z(), 0.0);
  // Mounting puts it into FRD: body z down.
  EXPECT_LT((d.meta.q_b_s * f).z(), -9.5);
  // The tag maps the ms counter onto GPST: starts at the tag's start time
  // (17:30:40.961 GPST, just after the first .pos epoch 17:30:39.749) and spans
  // last_tick = 134.271 s.
  const TimeNs sow0 = d.imu.records.front().t_ns - 2381LL * 604800 * kNsPerS;
  EXPECT_NEAR(NsToS(sow0), 408640.961, 1e-3);
  EXPECT_NEAR(NsToS(d.imu.records.back().t_ns - d.imu.records.front().t_ns), 134.271, 1e-6);
  EXPECT_EQ(d.meta.time_base, "gpst");
  // Measured (the data, not SOURCE.md's "~100 Hz"): 20455 samples in 134.27 s
  // = 152 Hz mean, median step 6 ms.
  EXPECT_NEAR(MeanRateHz(d.imu), 152.3, 0.5);
  EXPECT_NEAR(d.meta.imu_rate_hz, 1000.0 / 6.0, 1.0);
  // 6958 records repeat their predecessor's values: the sensor updates at
  // ~100 Hz (13497 distinct samples in 134 s), the logger polls faster.
  bool noted = false;
  for (const auto& n : r->report.notes) noted = noted || n.find("6958 of 20455") != std::string::npos;
  EXPECT_TRUE(noted);

  auto strict = ImportCsv(Mapping("rtklibexplorer-imu.json"), {csv}, {});
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.error().line, 1);
  EXPECT_EQ(strict.error().field, "time");
  EXPECT_NE(strict.error().ToString().find("imu_1730.csv:1:"), std::string::npos);
}

TEST(DatasetComma2k19, ImuAndUbloxFixes) {
  const std::string seg = "comma2k19-example1/b0c9d2329ad1606b_2018-08-02--08-34-47/40";
  SINSID_REQUIRE_DATASET(seg + "/processed_log");
  auto r = ImportComma2k19(Ds(seg), {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& d = r->drive;
  EXPECT_EQ(d.imu.records.size(), 6256u);
  EXPECT_NEAR(d.meta.imu_rate_hz, 104.4, 0.2);
  EXPECT_EQ(d.gnss.size(), 579u);
  EXPECT_NEAR(d.meta.gnss_rate_hz, 10.0, 0.2);
  // Specific force mean (-0.57, -0.13, -9.66) m/s^2, mean norm 9.728.
  const Vec3 f = MeanAccel(d.imu, d.imu.records.size());
  EXPECT_NEAR(f.x(), -0.57, 0.01);
  EXPECT_NEAR(f.z(), -9.66, 0.01);
  double norm = 0;
  for (const auto& rec : d.imu.records) norm += Vec3(rec.accel[0], rec.accel[1], rec.accel[2]).norm();
  EXPECT_NEAR(norm / static_cast<double>(d.imu.records.size()), 9.728, 0.005);
  // Span 59.99 s; GPS time via global_pose (week 2012).
  EXPECT_NEAR(NsToS(d.imu.records.back().t_ns - d.imu.records.front().t_ns), 59.992, 0.002);
  EXPECT_EQ(d.meta.time_base, "gpst");
  const double week = std::floor(NsToS(d.imu.records.front().t_ns) / 604800.0);
  EXPECT_EQ(week, 2012.0);
  // Fix UTC stamps + 18 s land ~0.2 s before their log time (SOURCE.md):
  // the first fix lies within the IMU span.
  EXPECT_GT(d.gnss.front().t_ns, d.imu.records.front().t_ns - kNsPerS);
  EXPECT_LT(d.gnss.back().t_ns, d.imu.records.back().t_ns + kNsPerS);
  EXPECT_NEAR(d.gnss[0].lat_rad * kRadToDeg, 37.4, 0.5);
  // Horizontal velocity from the Doppler speed and bearing (7.8-20.1 m/s, SOURCE.md).
  ASSERT_TRUE(d.gnss[0].has_velocity);
  for (const auto& g : d.gnss) {
    const double v_h = std::hypot(g.v_enu_mps.x(), g.v_enu_mps.y());
    EXPECT_GT(v_h, 7.5);
    EXPECT_LT(v_h, 20.5);
    EXPECT_EQ(g.v_enu_mps.z(), 0.0);
    EXPECT_EQ(g.sigma_vel_enu_mps.z(), 3.0);
  }
}

TEST(DatasetImuTkXsens, RawCountsThroughCsvMapping) {
  SINSID_REQUIRE_DATASET("imu_tk-xsens-multipos/xsens_acc.mat");
  auto r = ImportCsv(Mapping("imu_tk-xsens.json"),
                     {Ds("imu_tk-xsens-multipos/xsens_acc.mat"), Ds("imu_tk-xsens-multipos/xsens_gyro.mat")}, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& d = r->drive;
  EXPECT_EQ(d.imu.records.size(), 51175u);
  EXPECT_NEAR(d.meta.imu_rate_hz, 100.0, 0.5);
  EXPECT_NEAR(NsToS(d.imu.records.front().t_ns), 0.02984, 1e-9);
  EXPECT_NEAR(NsToS(d.imu.records.back().t_ns), 511.718, 1e-3);
  // First 50 s static: nominal factory scale gives |f| near g (biases of
  // ~350 counts = ~0.9 m/s^2 per axis remain), |omega| small.
  const Vec3 f = MeanAccel(d.imu, 4000);
  EXPECT_NEAR(f.norm(), 9.8, 1.5);
  double w = 0;
  for (size_t i = 0; i < 4000; ++i) w = std::max(w, std::abs(d.imu.records[i].gyro[0]));
  EXPECT_LT(w, 0.2);
}

}  // namespace
}  // namespace sinsid::io
