// Binary drive format: round trip, refusal to overwrite, corruption detection.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>

#include "common/test_paths.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/summary.hpp"

namespace sinsid::io {
namespace {

Drive SmallDrive(size_t n_imu, size_t n_gnss) {
  Drive d;
  d.meta.name = "unit";
  d.meta.time_base = "sim";
  d.meta.imu_rate_hz = 100;
  d.meta.gnss_rate_hz = 1;
  d.meta.q_b_s = Quat(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()));
  d.meta.lever_arm_b_m = Vec3(0.1, -0.2, -1.0);
  d.meta.timing = {0, 100 * kNsPerS, 600 * kNsPerS, true};
  d.meta.initial_alignment_position = GeodeticPosition{0.97, 0.65, 150.0};
  d.meta.sources.push_back({"scenario.json", std::string(64, 'a'), "scenario"});
  d.meta.importer = "test";
  d.imu.gyro_signal = GyroSignal::kAngleIncrement_rad;
  d.imu.accel_signal = AccelSignal::kVelocityIncrement_mps;
  for (size_t i = 0; i < n_imu; ++i) {
    ImuRecord r;
    r.t_ns = static_cast<TimeNs>(i) * 10'000'000;
    for (int k = 0; k < 3; ++k) {
      r.gyro[k] = 1e-5 * std::sin(0.01 * static_cast<double>(i) + k);
      r.accel[k] = 0.098 * std::cos(0.02 * static_cast<double>(i) + k);
    }
    d.imu.records.push_back(r);
    d.imu.temperature.push_back(ImuTemperature{{20, 21, 22}, {23, 24, 25.5f}});
    d.imu.status.push_back(static_cast<uint16_t>(i % 3 == 0 ? kImuStatusSimulatedFault : 0));
  }
  for (size_t i = 0; i < n_gnss; ++i) {
    GnssEpoch g;
    g.t_ns = static_cast<TimeNs>(i) * kNsPerS;
    g.lat_rad = 0.97 + 1e-7 * static_cast<double>(i);
    g.lon_rad = 0.65;
    g.h_m = 150;
    g.v_enu_mps = Vec3(1, 2, 0.1);
    g.sigma_pos_enu_m = Vec3(1, 1, 2);
    g.sigma_vel_enu_mps = Vec3(0.03, 0.03, 0.06);
    g.has_velocity = true;
    g.fix = GnssFix::kRtkFixed;
    g.num_sats = 12;
    d.gnss.push_back(g);
  }
  return d;
}

TEST(DriveFile, RoundTripIsExact) {
  const auto dir = test::ScratchDir("drive_file_roundtrip");
  const std::string path = (dir / "d.sdrv").string();
  const Drive d = SmallDrive(1000, 10);
  ASSERT_TRUE(WriteDriveFile(d, path, false).ok());
  auto r = ReadDriveFile(path);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const Drive& e = *r;
  ASSERT_EQ(e.imu.records.size(), d.imu.records.size());
  EXPECT_EQ(0, std::memcmp(e.imu.records.data(), d.imu.records.data(), d.imu.records.size() * sizeof(ImuRecord)));
  EXPECT_EQ(0, std::memcmp(e.imu.temperature.data(), d.imu.temperature.data(),
                           d.imu.temperature.size() * sizeof(ImuTemperature)));
  EXPECT_EQ(e.imu.status, d.imu.status);
  EXPECT_EQ(e.imu.gyro_signal, GyroSignal::kAngleIncrement_rad);
  EXPECT_EQ(e.imu.accel_signal, AccelSignal::kVelocityIncrement_mps);
  ASSERT_EQ(e.gnss.size(), 10u);
  EXPECT_EQ(e.gnss[3].lat_rad, d.gnss[3].lat_rad);
  EXPECT_EQ(e.gnss[3].v_enu_mps, d.gnss[3].v_enu_mps);
  EXPECT_EQ(e.gnss[3].fix, GnssFix::kRtkFixed);
  EXPECT_EQ(e.gnss[3].num_sats, 12);
  EXPECT_TRUE(e.meta.q_b_s.coeffs().isApprox(d.meta.q_b_s.coeffs(), 1e-15));
  EXPECT_EQ(e.meta.lever_arm_b_m, d.meta.lever_arm_b_m);
  EXPECT_EQ(e.meta.timing.fine_align_start_ns, 100 * kNsPerS);
  ASSERT_TRUE(e.meta.initial_alignment_position.has_value());
  EXPECT_NEAR(e.meta.initial_alignment_position->lat_rad, 0.97, 1e-15);
  EXPECT_EQ(e.meta.sources.at(0).role, "scenario");
}

// The header stores the content digest (issue 16: a replay's summary reads it
// instead of hashing the samples again); it equals the computed one.
TEST(DriveFile, StoresTheContentDigest) {
  const auto dir = test::ScratchDir("drive_file_digest");
  const std::string path = (dir / "d.sdrv").string();
  const Drive d = SmallDrive(1000, 10);
  EXPECT_TRUE(d.content_sha256.empty());
  const std::string computed = ComputeDriveContentSha256(d);
  EXPECT_EQ(DriveContentSha256(d), computed);
  ASSERT_TRUE(WriteDriveFile(d, path, false).ok());
  auto r = ReadDriveFile(path);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->content_sha256, computed);
  EXPECT_EQ(ComputeDriveContentSha256(*r), computed);
  // Another content, another digest: the stored one is not a constant.
  Drive other = SmallDrive(1000, 10);
  other.imu.records[500].gyro[1] += 1e-9;
  EXPECT_NE(ComputeDriveContentSha256(other), computed);
  EXPECT_TRUE(VerifyContentSha256(*r, "d.sdrv").ok());
  Drive forged = std::move(*r);
  forged.content_sha256[0] = forged.content_sha256[0] == '0' ? '1' : '0';
  const Status v = VerifyContentSha256(forged, "d.sdrv");
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.error().field, "content_sha256");
  // The header keeps the alignment position in degrees: the stored digest is
  // that of the drive as read back, whatever the radians round trip does.
  for (int k = 0; k < 40; ++k) {
    Drive p = SmallDrive(50, 2);
    p.meta.initial_alignment_position = GeodeticPosition{0.1 + 0.0137 * k, -2.9 + 0.071 * k, 150.0};
    const std::string pk = (dir / ("p" + std::to_string(k) + ".sdrv")).string();
    ASSERT_TRUE(WriteDriveFile(p, pk, false).ok());
    auto back = ReadDriveFile(pk);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(back->content_sha256, ComputeDriveContentSha256(*back)) << k;
  }
  // Editing the stored digest in the file breaks the trailer checksum.
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const size_t at = bytes.find(computed);
  ASSERT_NE(at, std::string::npos);
  bytes[at] = bytes[at] == '0' ? '1' : '0';
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  auto bad = ReadDriveFile(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().ToString().find("checksum"), std::string::npos) << bad.error().ToString();
}

TEST(DriveFile, RefusesToOverwriteUnlessAsked) {
  const auto dir = test::ScratchDir("drive_file_overwrite");
  const std::string path = (dir / "d.sdrv").string();
  ASSERT_TRUE(WriteDriveFile(SmallDrive(10, 2), path, false).ok());
  const Status s = WriteDriveFile(SmallDrive(20, 2), path, false);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("refusing to overwrite"), std::string::npos);
  EXPECT_EQ(ReadDriveFile(path)->imu.records.size(), 10u);  // untouched
  ASSERT_TRUE(WriteDriveFile(SmallDrive(20, 2), path, true).ok());
  EXPECT_EQ(ReadDriveFile(path)->imu.records.size(), 20u);
}

TEST(DriveFile, DetectsCorruptionAndTruncation) {
  const auto dir = test::ScratchDir("drive_file_corrupt");
  const std::string path = (dir / "d.sdrv").string();
  ASSERT_TRUE(WriteDriveFile(SmallDrive(500, 5), path, false).ok());
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto write = [&](const std::string& b) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(b.data(), static_cast<std::streamsize>(b.size()));
  };
  // A flipped bit in the IMU payload.
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  write(flipped);
  auto r = ReadDriveFile(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().ToString().find("checksum mismatch"), std::string::npos) << r.error().ToString();
  // Truncated at every tenth of the file: always a clean error, never a crash.
  for (int k = 0; k < 10; ++k) {
    write(bytes.substr(0, bytes.size() * static_cast<size_t>(k) / 10));
    auto t = ReadDriveFile(path);
    ASSERT_FALSE(t.ok()) << k;
    EXPECT_EQ(t.error().ExitStatus(), 2) << t.error().ToString();
  }
  write("definitely not a drive");
  EXPECT_NE(ReadDriveFile(path).error().ToString().find("not a sinsid drive file"), std::string::npos);
  EXPECT_EQ(ReadDriveFile((dir / "absent.sdrv").string()).error().ExitStatus(), 1);
}

// LoadOptions::check_threads = 2 (the CLI replay): the IMU sections are
// hashed on a second thread. The same drive, and the same error for a
// corrupt file, as the serial checks.
TEST(DriveFile, ThreadedChecksGiveTheSameDriveAndErrors) {
  const auto dir = test::ScratchDir("drive_file_threads");
  const std::string path = (dir / "d.sdrv").string();
  const Drive d = SmallDrive(200'000, 100);  // 11 MB of records: above the threshold of the threaded hash
  ASSERT_TRUE(WriteDriveFile(d, path, false).ok());
  LoadOptions two;
  two.check_threads = 2;
  auto a = ReadDriveFile(path);
  auto b = ReadDriveFile(path, two);
  ASSERT_TRUE(a.ok() && b.ok()) << (b.ok() ? "" : b.error().ToString());
  ASSERT_EQ(a->imu.records.size(), b->imu.records.size());
  EXPECT_EQ(0, std::memcmp(a->imu.records.data(), b->imu.records.data(), a->imu.records.size() * sizeof(ImuRecord)));
  EXPECT_EQ(a->content_sha256, b->content_sha256);
  EXPECT_EQ(a->gnss.size(), b->gnss.size());
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  // A flipped bit early in the records, late in the records (temperatures
  // follow), and in the last section.
  for (size_t at : {bytes.size() / 10, bytes.size() * 6 / 10, bytes.size() - 200}) {
    std::string flipped = bytes;
    flipped[at] ^= 0x10;
    {
      std::ofstream out(path, std::ios::binary | std::ios::trunc);
      out.write(flipped.data(), static_cast<std::streamsize>(flipped.size()));
    }
    auto x = ReadDriveFile(path);
    auto y = ReadDriveFile(path, two);
    ASSERT_FALSE(x.ok() || y.ok()) << at;
    EXPECT_EQ(x.error().ToString(), y.error().ToString());
    EXPECT_NE(y.error().ToString().find("checksum mismatch"), std::string::npos) << y.error().ToString();
  }
}

TEST(DriveFile, WriterRejectsInvalidDrive) {
  const auto dir = test::ScratchDir("drive_file_invalid");
  Drive d = SmallDrive(10, 2);
  d.imu.records[5].t_ns = d.imu.records[4].t_ns;  // duplicate stamp
  const Status s = WriteDriveFile(d, (dir / "d.sdrv").string(), false);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().ToString().find("imu record 5"), std::string::npos) << s.error().ToString();
  EXPECT_NE(s.error().ToString().find("duplicate"), std::string::npos);
}

}  // namespace
}  // namespace sinsid::io
