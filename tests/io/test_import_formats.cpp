// Importers and the KF-GINS exporter on small synthetic files: values, unit and
// frame conversions, strict/tolerant behaviour, round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "common/test_paths.hpp"
#include "io/text_parse.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace {

namespace fs = std::filesystem;

std::string Write(const fs::path& dir, const std::string& name, const std::string& text) {
  const fs::path p = dir / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}

LoadOptions Tolerant() {
  LoadOptions o;
  o.tolerant = true;
  return o;
}

// ------------------------------------------------------------------ KF-GINS

TEST(ImportKfGins, ReadsIncrementsAndConvertsGnssToEnu) {
  const auto dir = test::ScratchDir("kfgins_basic");
  const auto imu = Write(dir, "imu.txt",
                         "100.000 1e-5 2e-5 3e-5 0.01 0.02 -0.098\n"
                         "100.005 1.1e-5 2e-5 3e-5 0.01 0.02 -0.098\n"
                         "100.010 1.2e-5 2e-5 3e-5 0.01 0.02 -0.098\n");
  const auto gnss = Write(dir, "gnss.txt",
                          "100.0 30.5 114.25 20.0 0.1 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03\n"
                          "101.0 30.5 114.25 20.0 0.1 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03\n");
  auto r = ImportKfGins(imu, gnss, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& d = r->drive;
  ASSERT_EQ(d.imu.records.size(), 3u);
  EXPECT_EQ(d.imu.gyro_signal, GyroSignal::kAngleIncrement_rad);
  EXPECT_EQ(d.imu.accel_signal, AccelSignal::kVelocityIncrement_mps);
  EXPECT_EQ(d.imu.records[1].t_ns, 100'005'000'000);
  EXPECT_DOUBLE_EQ(d.imu.records[1].gyro[0], 1.1e-5);
  EXPECT_DOUBLE_EQ(d.imu.records[2].accel[2], -0.098);
  EXPECT_NEAR(d.meta.imu_rate_hz, 200.0, 1e-9);
  ASSERT_EQ(d.gnss.size(), 2u);
  const GnssEpoch& g = d.gnss[0];
  EXPECT_DOUBLE_EQ(g.lat_rad, 30.5 * kDegToRad);
  EXPECT_TRUE(g.has_velocity);
  // 13 columns in KF-GINS's order: velocity (cols 5-7) before the std (8-10).
  EXPECT_EQ(g.v_enu_mps, Vec3(0.2, 0.1, -0.3));             // NED -> ENU
  EXPECT_EQ(g.sigma_pos_enu_m, Vec3(2.0, 1.0, 3.0));        // std N E D -> E N U
  EXPECT_EQ(g.sigma_vel_enu_mps, Vec3(0.02, 0.01, 0.03));
  EXPECT_EQ(d.meta.time_base, "gpst_sow");
  EXPECT_EQ(d.meta.importer, "kf-gins");
  ASSERT_EQ(d.meta.sources.size(), 2u);
  EXPECT_EQ(d.meta.sources[0].role, "imu");
  EXPECT_EQ(d.meta.sources[0].sha256.size(), 64u);
}

// KF-GINS's reader (src/fileio/gnssfileloader.h) takes the position std from
// columns 8-10 of a 13-column file and from 5-7 of a 7-column one. The fixture
// is written in that order (an RTK fix at 10 m/s: std of cm, velocity of m/s),
// so a reader with the std before the velocity sees 10 m "std" and cm/s speeds.
TEST(ImportKfGins, ThirteenColumnFileInKfGinsOrder) {
  const auto dir = test::ScratchDir("kfgins_13col_order");
  const auto imu = Write(dir, "imu.txt", "1000.00 0 0 0 0 0 -0.098\n1000.01 0 0 0 0 0 -0.098\n");
  // t lat lon h | vN vE vD | std_N std_E std_D | std_vN std_vE std_vD
  const auto gnss13 = Write(dir, "gnss13.txt",
                            "1000.0 30.4446 114.4718 21.3 7.071 -7.071 0.05 0.012 0.011 0.025 0.021 0.022 0.041\n");
  // The same fix in 7 columns: t lat lon h | std_N std_E std_D
  const auto gnss7 = Write(dir, "gnss7.txt", "1000.0 30.4446 114.4718 21.3 0.012 0.011 0.025\n");
  auto r13 = ImportKfGins(imu, gnss13, {});
  auto r7 = ImportKfGins(imu, gnss7, {});
  ASSERT_TRUE(r13.ok()) << r13.error().ToString();
  ASSERT_TRUE(r7.ok()) << r7.error().ToString();
  const GnssEpoch &a = r13->drive.gnss.at(0), &b = r7->drive.gnss.at(0);
  EXPECT_EQ(a.sigma_pos_enu_m, Vec3(0.011, 0.012, 0.025));
  EXPECT_EQ(a.sigma_pos_enu_m, b.sigma_pos_enu_m);  // both readers of KF-GINS agree
  EXPECT_EQ(a.v_enu_mps, Vec3(-7.071, 7.071, -0.05));
  EXPECT_EQ(a.sigma_vel_enu_mps, Vec3(0.022, 0.021, 0.041));
  EXPECT_FALSE(b.has_velocity);
  // Exported again with velocity: the file has KF-GINS's column order.
  Drive d = r13->drive;
  const std::string prefix = (dir / "again").string();
  ASSERT_TRUE(ExportKfGins(d, prefix, false).ok());
  std::ifstream in(prefix + "_gnss.txt");
  std::vector<double> cols;
  for (double x; in >> x;) cols.push_back(x);
  ASSERT_EQ(cols.size(), 13u);
  EXPECT_DOUBLE_EQ(cols[4], 7.071);   // vN
  EXPECT_DOUBLE_EQ(cols[6], 0.05);    // vD
  EXPECT_DOUBLE_EQ(cols[7], 0.012);   // std_N
  EXPECT_DOUBLE_EQ(cols[9], 0.025);   // std_D
  EXPECT_DOUBLE_EQ(cols[12], 0.041);  // std_vD
}

TEST(ImportKfGins, StrictFailsAtFirstBadRecordTolerantSkipsIt) {
  const auto dir = test::ScratchDir("kfgins_bad");
  const auto imu = Write(dir, "imu.txt",
                         "1.00 0 0 0 0 0 0\n"
                         "1.01 0 0 0 0 0\n"      // truncated
                         "1.02 0 0 x 0 0 0\n"    // text
                         "1.03 0 0 0 0 0 0\n"
                         "1.04 0 0 0 0 0 0\n"
                         "1.05 0 0 0 0 0 0\n");
  auto strict = ImportKfGins(imu, "", {});
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.error().line, 2);
  EXPECT_EQ(strict.error().field, "dvel_z");
  EXPECT_EQ(strict.error().ExitStatus(), 2);
  auto tol = ImportKfGins(imu, "", Tolerant());
  ASSERT_TRUE(tol.ok()) << tol.error().ToString();
  EXPECT_EQ(tol->drive.imu.records.size(), 4u);
  ASSERT_EQ(tol->report.skipped.size(), 2u);
  EXPECT_EQ(tol->report.skipped[1].line, 3);
  EXPECT_EQ(tol->report.skipped[1].field, "dtheta_z");
  // The skipped records leave a gap of 3 nominal steps, reported, not filled.
  ASSERT_EQ(tol->report.imu_gaps.size(), 1u);
  EXPECT_EQ(tol->report.imu_gaps[0].index_after, 1u);
}

Drive RandomIncrementDrive(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Drive d;
  d.meta.name = "rt";
  d.meta.time_base = "gpst_sow";
  d.imu.gyro_signal = GyroSignal::kAngleIncrement_rad;
  d.imu.accel_signal = AccelSignal::kVelocityIncrement_mps;
  for (int k = 0; k < 200; ++k) {
    ImuRecord r;
    r.t_ns = 345'600'000'000'000 + k * 5'000'000 + (k % 3);  // ns-level irregularity survives
    for (int i = 0; i < 3; ++i) {
      r.gyro[i] = 1e-4 * u(rng);
      r.accel[i] = 0.05 * u(rng);
    }
    d.imu.records.push_back(r);
  }
  for (int k = 0; k < 5; ++k) {
    GnssEpoch g;
    g.t_ns = 345'600'000'000'000 + k * kNsPerS;
    g.lat_rad = 0.5 + 1e-6 * u(rng);
    g.lon_rad = 1.9 + 1e-6 * u(rng);
    g.h_m = 100 + u(rng);
    g.has_velocity = true;
    g.v_enu_mps = Vec3(u(rng), u(rng), 0.1 * u(rng));
    g.sigma_pos_enu_m = Vec3(0.02, 0.03, 0.05);
    g.sigma_vel_enu_mps = Vec3(0.01, 0.012, 0.02);
    d.gnss.push_back(g);
  }
  return d;
}

double Rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

TEST(ExportKfGins, RoundTripReproducesEveryValue) {
  const auto dir = test::ScratchDir("kfgins_roundtrip");
  const Drive d = RandomIncrementDrive(42);
  const std::string prefix = (dir / "out").string();
  ASSERT_TRUE(ExportKfGins(d, prefix, false).ok());
  auto r = ImportKfGins(prefix + "_imu.txt", prefix + "_gnss.txt", {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& e = r->drive;
  ASSERT_EQ(e.imu.records.size(), d.imu.records.size());
  for (size_t k = 0; k < d.imu.records.size(); ++k) {
    EXPECT_EQ(e.imu.records[k].t_ns, d.imu.records[k].t_ns);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(e.imu.records[k].gyro[i], d.imu.records[k].gyro[i]);
      EXPECT_EQ(e.imu.records[k].accel[i], d.imu.records[k].accel[i]);
    }
  }
  ASSERT_EQ(e.gnss.size(), d.gnss.size());
  for (size_t k = 0; k < d.gnss.size(); ++k) {
    const auto &a = e.gnss[k], &b = d.gnss[k];
    EXPECT_EQ(a.t_ns, b.t_ns);
    EXPECT_LT(Rel(a.lat_rad, b.lat_rad), 1e-15);
    EXPECT_LT(Rel(a.lon_rad, b.lon_rad), 1e-15);
    EXPECT_EQ(a.h_m, b.h_m);
    EXPECT_EQ(a.v_enu_mps, b.v_enu_mps);
    EXPECT_EQ(a.sigma_pos_enu_m, b.sigma_pos_enu_m);
    EXPECT_EQ(a.sigma_vel_enu_mps, b.sigma_vel_enu_mps);
  }
  // Nothing the user wrote is overwritten without being asked.
  const Status again = ExportKfGins(d, prefix, false);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().ExitStatus(), 2);
  EXPECT_TRUE(ExportKfGins(d, prefix, true).ok());
}

TEST(ExportKfGins, RatesBecomeTrapezoidIncrementsRotatedIntoBody) {
  const auto dir = test::ScratchDir("kfgins_rates");
  Drive d;
  d.meta.time_base = "gpst";  // seconds since 1980: written as seconds of week
  d.imu.gyro_signal = GyroSignal::kAngularRate_radps;
  d.imu.accel_signal = AccelSignal::kSpecificForce_mps2;
  const TimeNs t0 = 2381LL * 604800 * kNsPerS + 1000 * kNsPerS;
  for (int k = 0; k < 4; ++k) {
    ImuRecord r;
    r.t_ns = t0 + k * 10'000'000;
    r.gyro[0] = 0.1 * k;  // linear in time: trapezoid is exact
    r.gyro[1] = 0.2;
    r.accel[2] = 9.8;
    d.imu.records.push_back(r);
  }
  // Sensor z up: body (FRD) z = -sensor z, body y = -sensor y.
  d.meta.q_b_s = Quat(Eigen::AngleAxisd(kPi, Vec3::UnitX()));
  const std::string prefix = (dir / "r").string();
  ASSERT_TRUE(ExportKfGins(d, prefix, false).ok());
  auto r = ImportKfGins(prefix + "_imu.txt", "", {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const auto& e = r->drive.imu.records;
  ASSERT_EQ(e.size(), 3u);  // the first sample has no interval
  EXPECT_EQ(e[0].t_ns, 1000 * kNsPerS + 10'000'000);
  for (int k = 1; k < 4; ++k) {
    const auto& x = e[static_cast<size_t>(k - 1)];
    EXPECT_NEAR(x.gyro[0], 0.5 * (0.1 * (k - 1) + 0.1 * k) * 0.01, 1e-15);
    EXPECT_NEAR(x.gyro[1], -0.2 * 0.01, 1e-15);
    EXPECT_NEAR(x.accel[2], -9.8 * 0.01, 1e-14);
  }
}

TEST(ExportKfGins, UnknownGnssSigmaIsAnError) {
  const auto dir = test::ScratchDir("kfgins_nosigma");
  Drive d = RandomIncrementDrive(1);
  d.gnss[2].sigma_pos_enu_m = Vec3::Constant(-1);
  const Status s = ExportKfGins(d, (dir / "x").string(), false);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().field, "sigma_pos");
  EXPECT_NE(s.error().file.find("gnss epoch 2"), std::string::npos);
}

// --------------------------------------------------------------- RTKLIB .pos

constexpr const char* kPosHeader =
    "% program   : RTKLIB\n"
    "%  GPST            latitude(deg) longitude(deg) height(m) Q  ns sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) "
    "age(s) ratio vn(m/s) ve(m/s) vu(m/s) sdvn sdve sdvu sdvne sdveu sdvun\n";

TEST(ImportRtklibPos, GpstTimeFixVelocityAndGeoidOffset) {
  const auto dir = test::ScratchDir("pos_basic");
  const auto pos = Write(dir, "a.pos",
                         std::string(kPosHeader) +
                             "2025/08/28 17:30:39.749 40.0966916 -105.1471665 1601.4350 1 25 0.0099 0.0098 0.0100 0 0 0 0 "
                             "0 0.001 -0.002 0.027 0.0494 0.0495 0.0496 0 0 0\n"
                             "2025/08/28 17:30:39.999 40.0966916 -105.1471665 1601.4350 0 25 0.0099 0.0098 0.0100 0 0 0 0 "
                             "0 0.001 -0.002 0.027 0.0494 0.0495 0.0496 0 0 0\n"
                             "2025/08/28 17:30:40.249 40.0966916 -105.1471665 1601.4310 2 24 0.0099 0.0098 0.0100 0 0 0 0 "
                             "0 0.005 0.000 0.022 0.0494 0.0495 0.0496 0 0 0\n");
  LoadOptions opt;
  opt.geoid_offset_m = -17.5;
  auto r = ImportRtklibPos(pos, opt);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->drive.gnss.size(), 2u);
  EXPECT_EQ(r->report.gnss_epochs_dropped_unavailable, 1u);  // Q = 0
  const GnssEpoch& g = r->drive.gnss[0];
  // 2025-08-28 is GPS week 2381, Thursday: sow = 4 * 86400 + 17:30:39.749.
  EXPECT_EQ(g.t_ns, (2381LL * 604800 + 4 * 86400 + 17 * 3600 + 30 * 60 + 39) * kNsPerS + 749'000'000);
  EXPECT_EQ(g.fix, GnssFix::kRtkFixed);
  EXPECT_EQ(r->drive.gnss[1].fix, GnssFix::kRtkFloat);
  EXPECT_EQ(g.num_sats, 25);
  EXPECT_DOUBLE_EQ(g.h_m, 1601.4350 - 17.5);
  EXPECT_EQ(g.v_enu_mps, Vec3(-0.002, 0.001, 0.027));  // NEU -> ENU
  EXPECT_EQ(g.sigma_pos_enu_m, Vec3(0.0098, 0.0099, 0.0100));
  EXPECT_EQ(g.sigma_vel_enu_mps, Vec3(0.0495, 0.0494, 0.0496));
  EXPECT_EQ(r->drive.meta.time_base, "gpst");
  bool noted = false;
  for (const auto& n : r->report.notes) noted = noted || n.find("geoid_offset_m") != std::string::npos;
  EXPECT_TRUE(noted);
}

TEST(ImportRtklibPos, VariantWithoutVelocityAndWeekTow) {
  const auto dir = test::ScratchDir("pos_novel");
  const auto pos = Write(dir, "b.pos",
                         "%  GPST          latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  "
                         "sdne(m)  sdeu(m)  sdun(m) age(s)  ratio\n"
                         "2381 408639.750 40.1 -105.1 1600.0 5 9 1.2 1.1 2.5 0 0 0 0 0\n"
                         "2381 408640.750 40.1 -105.1 1600.0 5 9 1.2 1.1 2.5 0 0 0 0 0\n");
  auto r = ImportRtklibPos(pos, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->drive.gnss.size(), 2u);
  EXPECT_FALSE(r->drive.gnss[0].has_velocity);
  EXPECT_EQ(r->drive.gnss[0].t_ns, 2381LL * 604800 * kNsPerS + 408639'750'000'000);
  EXPECT_EQ(r->drive.gnss[0].fix, GnssFix::kSingle);
  EXPECT_NEAR(r->drive.meta.gnss_rate_hz, 1.0, 1e-12);
}

// ------------------------------------------------------------- gnss-ins-sim

void WriteSimFolder(const fs::path& d, bool with_meta) {
  Write(d, "time.csv", "time (sec)\n0.00\n0.01\n0.02\n0.03\n");
  Write(d, "gyro-0.csv", "gyro_x (deg/s),gyro_y (deg/s),gyro_z (deg/s)\n1,0,0\n2,0,0\n3,0,0\n4,0,0\n");
  Write(d, "accel-0.csv", "accel_x (m/s^2),accel_y (m/s^2),accel_z (m/s^2)\n0,0,-9.8\n0,0,-9.8\n0,0,-9.8\n0,0,-9.8\n");
  Write(d, "gps_time.csv", "gps_time (sec)\n0\n1\n2\n3\n4\n5\n");
  std::string gps = "gps_lat (deg),gps_lon (deg),gps_alt (m),gps_vN (m/s),gps_vE (m/s),gps_vD (m/s)\n";
  for (int i = 0; i < 6; ++i) gps += "55.75,37.62,150,1,2,3\n";
  Write(d, "gps-0.csv", gps);
  Write(d, "gps_visibility.csv", "gps_visibility ()\n1\n1\n0\n0\n1\n1\n");
  if (with_meta) Write(d, "truth/meta.json", R"({"gps_err": {"stdp": [1.0, 1.5, 2.0], "stdv": [0.03, 0.04, 0.06]}})");
}

TEST(ImportGnssInsSim, DropsInvisibleEpochsAndReadsSigmas) {
  const auto dir = test::ScratchDir("gis_basic");
  WriteSimFolder(dir, true);
  auto r = ImportGnssInsSim(dir.string(), {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& d = r->drive;
  ASSERT_EQ(d.imu.records.size(), 4u);
  // The simulator integrates forward: sample k is the increment over
  // [t_k, t_k+1], stored as such and stamped at the interval's end.
  EXPECT_EQ(d.imu.gyro_signal, GyroSignal::kAngleIncrement_rad);
  EXPECT_EQ(d.imu.accel_signal, AccelSignal::kVelocityIncrement_mps);
  EXPECT_NEAR(d.imu.records[1].gyro[0], 2 * kDegToRad * 0.01, 1e-15);
  EXPECT_NEAR(d.imu.records[1].accel[2], -9.8 * 0.01, 1e-15);
  EXPECT_EQ(d.imu.records[0].t_ns, 10'000'000);
  EXPECT_EQ(d.imu.records[3].t_ns, 40'000'000);
  ASSERT_EQ(d.gnss.size(), 4u);
  EXPECT_EQ(r->report.gnss_epochs_dropped_unavailable, 2u);
  EXPECT_EQ(d.gnss[2].t_ns, 4 * kNsPerS);
  EXPECT_EQ(d.gnss[0].v_enu_mps, Vec3(2, 1, -3));
  EXPECT_EQ(d.gnss[0].sigma_pos_enu_m, Vec3(1.5, 1.0, 2.0));
  EXPECT_EQ(d.gnss[0].sigma_vel_enu_mps, Vec3(0.04, 0.03, 0.06));
  EXPECT_EQ(d.gnss[0].fix, GnssFix::kSimulated);
  // The outage appears as a GNSS gap against the 1 Hz median rate.
  EXPECT_NEAR(d.meta.gnss_rate_hz, 1.0, 1e-12);
  ASSERT_EQ(r->report.gnss_gaps.size(), 1u);
  EXPECT_EQ(r->report.gnss_gaps[0].t_before_ns, 1 * kNsPerS);
  EXPECT_EQ(r->report.gnss_gaps[0].t_after_ns, 4 * kNsPerS);
  EXPECT_EQ(d.meta.time_base, "sim");
  EXPECT_EQ(d.meta.sources.size(), 7u);
}

TEST(ImportGnssInsSim, WithoutMetaSigmasAreUnknown) {
  const auto dir = test::ScratchDir("gis_nometa");
  WriteSimFolder(dir, false);
  auto r = ImportGnssInsSim(dir.string(), {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->drive.gnss[0].sigma_pos_enu_m, Vec3::Constant(-1));
}

TEST(ImportGnssInsSim, BadValueNamesTheFileOfTheField) {
  const auto dir = test::ScratchDir("gis_absurd");
  WriteSimFolder(dir, false);
  Write(dir, "gyro-0.csv", "gyro_x (deg/s),gyro_y (deg/s),gyro_z (deg/s)\n1,0,0\n2,0,0\n9000,0,0\n4,0,0\n");
  auto r = ImportGnssInsSim(dir.string(), {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().file.find("gyro-0.csv"), std::string::npos);
  EXPECT_EQ(r.error().line, 4);
  EXPECT_EQ(r.error().field, "gyro_x");
  auto t = ImportGnssInsSim(dir.string(), Tolerant());
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->drive.imu.records.size(), 3u);
}

// ------------------------------------------------------------- time tags, CSV

std::string TagBytes(uint32_t start_s, double frac, const std::vector<std::pair<uint32_t, uint32_t>>& recs) {
  std::string b(60, '\0');
  std::memcpy(b.data(), "TIMETAG RTKLIB demo5", 20);
  auto put = [&](const void* p, size_t n) { b.append(static_cast<const char*>(p), n); };
  const uint32_t tick_f = 12345;
  put(&tick_f, 4);
  put(&start_s, 4);
  put(&frac, 8);
  for (const auto& [t, o] : recs) {
    put(&t, 4);
    put(&o, 4);
  }
  return b;
}

TEST(TimeTag, ParsesHeaderAndValidates) {
  const std::string b = TagBytes(1756402240, 0.961, {{0, 0}, {500, 100}, {1000, 200}});
  auto t = internal::ParseTimeTag(b, "x.tag");
  ASSERT_TRUE(t.ok()) << t.error().ToString();
  EXPECT_EQ(t->tick_f, 12345u);
  EXPECT_EQ(t->last_tick_ms, 1000u);
  EXPECT_EQ(t->n_records, 3u);
  EXPECT_EQ(t->start_gpst_ns, (1756402240LL - 315964800) * kNsPerS + 961'000'000);
  EXPECT_FALSE(internal::ParseTimeTag(b.substr(0, b.size() - 3), "x.tag").ok());
  EXPECT_FALSE(internal::ParseTimeTag(b.substr(0, 50), "x.tag").ok());
  std::string bad = b;
  bad[0] = 'X';
  auto e = internal::ParseTimeTag(bad, "x.tag");
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().field, "header");
  EXPECT_FALSE(internal::ParseTimeTag(TagBytes(1756402240, 0.5, {{500, 0}, {400, 10}}), "x.tag").ok());
}

TEST(ImportCsv, HeaderNamesUnitsMountingAndTag) {
  const auto dir = test::ScratchDir("csv_tag");
  Write(dir, "m.json", R"({
    "delimiter": ";", "header": true, "comment_prefix": "#",
    "time": {"column": "ms", "unit": "ms", "tag": "auto"},
    "imu": {"accel": {"columns": ["ax", "ay", "az"], "unit": "g"},
            "gyro": {"columns": ["gx", "gy", "gz"], "unit": "deg/s"}},
    "mounting": {"axes": ["-y", "-x", "-z"]}})");
  const auto data = Write(dir, "d.csv",
                          "ms;gx;gy;gz;ax;ay;az\n# a comment\n"
                          "1000;1;2;3;0;0;1\n1010;1;2;3;0;0;1\n1020;1;2;3;0;0;1\n");
  // 20 ms of counter stretched onto the tag's span, last_tick = 21 ms.
  std::ofstream(data + ".tag", std::ios::binary) << TagBytes(1756402240, 0.25, {{0, 0}, {21, 10}});
  auto r = ImportCsv((dir / "m.json").string(), {data}, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& d = r->drive;
  ASSERT_EQ(d.imu.records.size(), 3u);
  const TimeNs start = (1756402240LL - 315964800) * kNsPerS + 250'000'000;
  EXPECT_EQ(d.imu.records[0].t_ns, start);
  EXPECT_EQ(d.imu.records[1].t_ns, start + 10'500'000);
  EXPECT_EQ(d.imu.records[2].t_ns, start + 21'000'000);
  EXPECT_DOUBLE_EQ(d.imu.records[0].accel[2], kStandardGravity_mps2);
  EXPECT_DOUBLE_EQ(d.imu.records[0].gyro[1], 2 * kDegToRad);
  EXPECT_EQ(d.meta.time_base, "gpst");
  // The data stay in sensor axes; q_b_s maps them into FRD.
  const Vec3 f_b = d.meta.q_b_s * Vec3(0, 0, 1);
  EXPECT_NEAR((f_b - Vec3(0, 0, -1)).norm(), 0, 1e-15);
  const Vec3 x_b = d.meta.q_b_s * Vec3(0, 1, 0);  // sensor y -> body -x
  EXPECT_NEAR((x_b - Vec3(-1, 0, 0)).norm(), 0, 1e-15);
  EXPECT_EQ(d.meta.sources.size(), 3u);  // mapping, tag, data
}

TEST(ImportCsv, TwoSingleTriadStreamsMergeOnTime) {
  const auto dir = test::ScratchDir("csv_merge");
  Write(dir, "m.json", R"([
    {"delimiter": "whitespace", "columns": 4, "time": {"column": 0, "unit": "s", "base": "device"},
     "imu": {"accel": {"columns": [1, 2, 3], "unit": "count", "scale": 0.01, "offset": 100}}},
    {"delimiter": "whitespace", "columns": 4, "time": {"column": 0, "unit": "s", "base": "device"},
     "imu": {"gyro": {"columns": [1, 2, 3], "unit": "count", "scale": 0.001, "offset": 0}}}])");
  const auto a = Write(dir, "a.txt", "0.00 100 200 1081\n0.01 100 200 1081\n");
  const auto g = Write(dir, "g.txt", "0.00 1 2 3\n0.01 1 2 3\n");
  auto r = ImportCsv((dir / "m.json").string(), {a, g}, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->drive.imu.records.size(), 2u);
  EXPECT_DOUBLE_EQ(r->drive.imu.records[1].accel[1], 1.0);
  EXPECT_DOUBLE_EQ(r->drive.imu.records[1].accel[2], 9.81);
  EXPECT_DOUBLE_EQ(r->drive.imu.records[1].gyro[2], 0.003);
  EXPECT_EQ(r->drive.meta.time_base, "device");
  const auto g2 = Write(dir, "g2.txt", "0.00 1 2 3\n0.02 1 2 3\n");
  EXPECT_FALSE(ImportCsv((dir / "m.json").string(), {a, g2}, {}).ok());
}

// A mapping names the unit's IMU grade preset: it lands in the drive's
// metadata and survives the binary drive file (replay and identify use it
// when the config names none: tests/replay/test_preset.cpp, replay_real_walk).
TEST(ImportCsv, MappingNamesTheImuPresetAndTheDriveFileKeepsIt) {
  const auto dir = test::ScratchDir("csv_preset");
  Write(dir, "m.json", R"([
    {"delimiter": "whitespace", "columns": 4, "time": {"column": 0, "unit": "s", "base": "device"}, "preset": "mems",
     "imu": {"accel": {"columns": [1, 2, 3], "unit": "m/s^2"}}},
    {"delimiter": "whitespace", "columns": 4, "time": {"column": 0, "unit": "s", "base": "device"},
     "imu": {"gyro": {"columns": [1, 2, 3], "unit": "rad/s"}}}])");
  const auto a = Write(dir, "a.txt", "0.00 0 0 9.8\n0.01 0 0 9.8\n0.02 0 0 9.8\n");
  const auto g = Write(dir, "g.txt", "0.00 0 0 0\n0.01 0 0 0\n0.02 0 0 0\n");
  auto r = ImportCsv((dir / "m.json").string(), {a, g}, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->drive.meta.imu_preset, "mems");
  const std::string path = (dir / "p.sdrv").string();
  ASSERT_TRUE(WriteDriveFile(r->drive, path, true).ok());
  auto d = ReadDriveFile(path);
  ASSERT_TRUE(d.ok()) << d.error().ToString();
  EXPECT_EQ(d->meta.imu_preset, "mems");
  // Without a preset the metadata has none (and older files, without the key, read as none).
  EXPECT_FALSE(MetadataToJson(DriveMetadata{}).contains("imu_preset"));
  // Two streams naming different presets: which one?
  Write(dir, "m2.json", R"([
    {"delimiter": "whitespace", "columns": 4, "time": {"column": 0, "unit": "s", "base": "device"}, "preset": "mems",
     "imu": {"accel": {"columns": [1, 2, 3], "unit": "m/s^2"}}},
    {"delimiter": "whitespace", "columns": 4, "time": {"column": 0, "unit": "s", "base": "device"}, "preset": "tactical",
     "imu": {"gyro": {"columns": [1, 2, 3], "unit": "rad/s"}}}])");
  auto bad = ImportCsv((dir / "m2.json").string(), {a, g}, {});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "preset");
}

TEST(ImportCsv, GnssOnlyStreamWithMslHeight) {
  const auto dir = test::ScratchDir("csv_gnss");
  Write(dir, "m.json", R"({"time": {"column": 0, "unit": "s", "base": "gpst"},
    "gnss": {"lat": 1, "lon": 2, "height": 3, "height_reference": "msl", "frame": "neu",
             "velocity": [4, 5, 6], "sigma_pos": [7, 8, 9]}})");
  const auto d = Write(dir, "g.csv", "100,10,20,30,1,2,3,0.1,0.2,0.3\n101,10,20,30,1,2,3,0.1,0.2,0.3\n");
  LoadOptions opt;
  opt.geoid_offset_m = 5;
  auto r = ImportCsv((dir / "m.json").string(), {d}, opt);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->drive.gnss.size(), 2u);
  EXPECT_EQ(r->drive.gnss[0].h_m, 35.0);
  EXPECT_EQ(r->drive.gnss[0].v_enu_mps, Vec3(2, 1, 3));
  EXPECT_EQ(r->drive.gnss[0].sigma_pos_enu_m, Vec3(0.2, 0.1, 0.3));
}

TEST(ImportCsv, ShippedGnssExampleMapping) {
  const auto dir = test::ScratchDir("csv_gnss_example");
  const auto d = Write(dir, "g.csv",
                       "time,lat,lon,height,vn,ve,vd,sn,se,sd\n"
                       "1440437440.0,40.1,-105.1,1600,1,2,-0.5,0.5,0.6,1.2\n"
                       "1440437441.0,40.1,-105.1,1600,1,2,-0.5,0.5,0.6,1.2\n");
  auto r = ImportCsv((test::SourceDir() / "datasets/mappings/gnss-csv-example.json").string(), {d}, {});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->drive.gnss.size(), 2u);
  EXPECT_EQ(r->drive.gnss[1].t_ns, 1440437441LL * kNsPerS);
  EXPECT_EQ(r->drive.gnss[0].v_enu_mps, Vec3(2, 1, 0.5));  // NED -> ENU
  EXPECT_EQ(r->drive.gnss[0].sigma_pos_enu_m, Vec3(0.6, 0.5, 1.2));
  EXPECT_EQ(r->drive.meta.time_base, "gpst");
  EXPECT_TRUE(r->drive.imu.records.empty());
}

TEST(ImportCsv, MappingErrorsNameTheKey) {
  struct Case {
    const char* json;
    const char* key;
  };
  const Case cases[] = {
      {R"({"time": {"column": 0, "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "furlong/s"}}})",
       "imu.gyro.unit"},
      {R"({"tiem": {}, "time": {"column": 0, "unit": "s"}, "imu": {}})", "tiem"},
      {R"({"time": {"column": 0, "unit": "h"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "rad/s"}}})",
       "time.unit"},
      {R"({"time": {"column": "t", "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "rad/s"}}})",
       "time.column"},
      {R"({"time": {"column": 5000, "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "rad/s"}}})",
       "time.column"},
      {R"({"time": {"column": 0, "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "count"}}})",
       "imu.gyro.scale"},
      {R"({"time": {"column": 0, "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "rad/s"}},
          "mounting": {"axes": ["x", "y", "-z"]}})",
       "mounting.axes"},
      {R"([{"time": {"column": 0, "unit": "s"}, "gnss": {"lat": 1, "lon": 2}}])", "[0].gnss.height"},
      {R"({"time": {"column": 0, "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "rad/s"}}, "preset": 3})",
       "preset"},
      {R"({"time": {"column": 0, "unit": "s"}, "imu": {"gyro": {"columns": [1,2,3], "unit": "rad/s"}}, "preset": "MEMS!"})",
       "preset"},
      {R"({"time": {"column": 0, "unit": "s"}, "gnss": {"lat": 1, "lon": 2, "height": 3}, "preset": "mems"})", "preset"},
  };
  for (const Case& c : cases) {
    auto m = internal::ParseCsvMapping(c.json, "m.json");
    ASSERT_FALSE(m.ok()) << c.json;
    EXPECT_EQ(m.error().field, c.key) << m.error().ToString();
    EXPECT_EQ(m.error().ExitStatus(), 2);
  }
  EXPECT_FALSE(internal::ParseCsvMapping("{not json", "m.json").ok());
}

// --------------------------------------------------------------------- .npy

std::string Npy(const std::string& dict, const std::vector<double>& data) {
  std::string h = dict;
  while ((10 + h.size() + 1) % 64 != 0) h += ' ';
  h += '\n';
  std::string b = "\x93NUMPY";
  b += '\x01';
  b += '\x00';
  const uint16_t n = static_cast<uint16_t>(h.size());
  b.append(reinterpret_cast<const char*>(&n), 2);
  b += h;
  b.append(reinterpret_cast<const char*>(data.data()), data.size() * 8);
  return b;
}

TEST(Npy, COrderAndFortranOrderGiveTheSameArray) {
  auto c = internal::ParseNpy(Npy("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", {1, 2, 3, 4, 5, 6}),
                              "c.npy");
  auto f = internal::ParseNpy(Npy("{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }", {1, 4, 2, 5, 3, 6}),
                              "f.npy");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  ASSERT_TRUE(f.ok()) << f.error().ToString();
  EXPECT_EQ(c->rows, 2u);
  EXPECT_EQ(c->cols, 3u);
  EXPECT_EQ(c->data, f->data);
  EXPECT_EQ(c->at(1, 0), 4.0);
  auto v = internal::ParseNpy(Npy("{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }", {7, 8, 9}), "v.npy");
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->one_d);
  EXPECT_EQ(v->at(2, 0), 9.0);
  EXPECT_FALSE(internal::ParseNpy(Npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", {1}), "x").ok());
  EXPECT_FALSE(internal::ParseNpy(Npy("{'descr': '<f8', 'fortran_order': False, 'shape': (4,), }", {1, 2, 3}), "x").ok());
}

TEST(Npy, FuzzFoundShapeOverflowIsAnError) {
  // fuzz_npy found a stack overflow on "(4, <garbage>}...(4, 3)" shapes.
  auto bytes = internal::ReadFileBytes((test::SourceDir() / "tests/data/malformed/npy_fuzz_crash_shape.npy").string());
  ASSERT_TRUE(bytes.ok());
  auto a = internal::ParseNpy(*bytes, "crash.npy");
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.error().field, "shape");
}

TEST(Import, DispatchRejectsUnknownFormatAndBadArity) {
  auto r = Import("nmea", {"x"}, {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().ExitStatus(), 2);
  EXPECT_FALSE(Import("kf-gins", {}, {}).ok());
  EXPECT_FALSE(Import("csv", {"m.json"}, {}).ok());
}

}  // namespace
}  // namespace sinsid::io
