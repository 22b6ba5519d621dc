// Static-record readers (raw f64, gzip CSV, imu_tk ASCII), their error
// messages on malformed input, the static-interval detector on synthetic
// data with known intervals, and the .sdrv path (drive -> static phase ->
// Allan curve).
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "common/test_paths.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/noise/allan.hpp"
#include "sinsid/noise/static_record.hpp"

using namespace sinsid;
using namespace sinsid::noise;

namespace {

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

void WriteGzip(const std::string& path, const std::string& text) {
  gzFile g = gzopen(path.c_str(), "wb");
  ASSERT_NE(g, nullptr);
  ASSERT_EQ(gzwrite(g, text.data(), static_cast<unsigned>(text.size())), static_cast<int>(text.size()));
  gzclose(g);
}

// The error names the file, the line/record and the field.
void ExpectError(const Error& e, const std::string& file, int64_t line, const std::string& field) {
  EXPECT_EQ(e.file, file) << e.ToString();
  EXPECT_EQ(e.line, line) << e.ToString();
  EXPECT_EQ(e.field, field) << e.ToString();
  EXPECT_NE(e.ToString().find(file), std::string::npos) << e.ToString();
  EXPECT_EQ(e.ExitStatus(), 2) << e.ToString();
}

}  // namespace

TEST(StaticRecord, RawF64ReadsAndConverts) {
  const auto dir = test::ScratchDir("noise_raw_f64");
  const std::string path = (dir / "g.bin").string();
  std::vector<double> v(1000);
  for (size_t i = 0; i < v.size(); ++i) v[i] = std::sin(0.1 * static_cast<double>(i)) + 0.25;
  {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(double)));
  }
  auto r = ReadRawF64(path, 200.0, SensorKind::kGyro, "y", kDegToRad);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->channels.size(), 1u);
  EXPECT_EQ(r->channels[0].name, "gyro_y");
  EXPECT_EQ(r->rate_hz, 200.0);
  ASSERT_EQ(r->channels[0].y.size(), v.size());
  for (size_t i = 0; i < v.size(); ++i) EXPECT_DOUBLE_EQ(r->channels[0].y[i], v[i] * kDegToRad);

  // Truncated: 8 samples + 3 bytes.
  const std::string trunc = (dir / "trunc.bin").string();
  {
    std::ofstream f(trunc, std::ios::binary);
    f.write(reinterpret_cast<const char*>(v.data()), 67);
  }
  auto t = ReadRawF64(trunc, 100.0, SensorKind::kGyro, "x", 1.0);
  ASSERT_FALSE(t.ok());
  ExpectError(t.error(), trunc, 0, "size");

  // A NaN at record index 5.
  v[5] = std::nan("");
  const std::string bad = (dir / "nan.bin").string();
  {
    std::ofstream f(bad, std::ios::binary);
    f.write(reinterpret_cast<const char*>(v.data()), 80);
  }
  auto b = ReadRawF64(bad, 100.0, SensorKind::kAccel, "z", 1.0);
  ASSERT_FALSE(b.ok());
  ExpectError(b.error(), bad, 5, "value");

  auto missing = ReadRawF64((dir / "absent.bin").string(), 100.0, SensorKind::kGyro, "x", 1.0);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kIo);
  EXPECT_FALSE(ReadRawF64(path, 0.0, SensorKind::kGyro, "x", 1.0).ok());  // rate required
}

TEST(StaticRecord, GzipCsvReadsConcatenatesAndConverts) {
  const auto dir = test::ScratchDir("noise_csv");
  const std::string p1 = (dir / "a.csv.gz").string(), p2 = (dir / "b.csv").string();
  std::string t1 = "time_s, gyro_x,acc_z,Gyro_Z,temp\r\n", t2 = "time_s, gyro_x,acc_z,Gyro_Z,temp\n";
  for (int i = 0; i < 50; ++i) t1 += std::to_string(i) + "," + std::to_string(0.5 * i) + ",1.0," + std::to_string(-i) + ",20\r\n";
  for (int i = 50; i < 80; ++i) t2 += std::to_string(i) + "," + std::to_string(0.5 * i) + ", 1.0 ," + std::to_string(-i) + ",20\n";
  t2 += "\n";  // trailing empty line is ignored
  WriteGzip(p1, t1);
  WriteText(p2, t2);  // plain text passes through zlib too
  auto r = ReadCsvRecord({p1, p2}, 100.0, kDegToRad, kStandardGravity_mps2);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->channels.size(), 3u);
  EXPECT_EQ(r->channels[0].name, "gyro_x");
  EXPECT_EQ(r->channels[1].name, "accel_z");
  EXPECT_EQ(r->channels[1].kind, SensorKind::kAccel);
  EXPECT_EQ(r->channels[2].name, "gyro_z");
  EXPECT_EQ(r->notes.size(), 2u);  // time_s and temp ignored
  for (const auto& c : r->channels) ASSERT_EQ(c.y.size(), 80u);
  for (int i = 0; i < 80; ++i) {
    EXPECT_DOUBLE_EQ(r->channels[0].y[static_cast<size_t>(i)], 0.5 * i * kDegToRad);
    EXPECT_DOUBLE_EQ(r->channels[1].y[static_cast<size_t>(i)], kStandardGravity_mps2);
    EXPECT_DOUBLE_EQ(r->channels[2].y[static_cast<size_t>(i)], -i * kDegToRad);
  }
}

TEST(StaticRecord, MalformedCsvNamesFileLineAndField) {
  const auto dir = test::ScratchDir("noise_csv_bad");
  const std::string hdr = "t,gyro_x,acc_y\n";
  struct Case {
    std::string body;
    int64_t line;
    std::string field;
  };
  const std::vector<Case> cases = {
      {"0,1,2\n1,1,abc\n", 3, "acc_y"},        // not a number
      {"0,1,2\n1,1\n", 3, "gyro_x"},           // too few columns
      {"0,1,2\n1,,2\n", 3, "gyro_x"},          // empty field
      {"0,1,2,7\n", 2, "acc_y"},               // too many columns
      {"0,1,2\n1,1e999,2\n", 3, "gyro_x"},     // overflow -> not finite
      {"0,nan,2\n", 2, "gyro_x"},              // NaN
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string p = (dir / ("bad" + std::to_string(i) + ".csv.gz")).string();
    WriteGzip(p, hdr + cases[i].body);
    auto r = ReadCsvRecord({p}, 100.0, 1.0, 1.0);
    ASSERT_FALSE(r.ok()) << "case " << i;
    ExpectError(r.error(), p, cases[i].line, cases[i].field);
  }
  // No sensor column; different headers across files; empty file.
  const std::string nocol = (dir / "nocol.csv").string(), other = (dir / "other.csv").string(),
                    good = (dir / "good.csv").string(), empty = (dir / "empty.csv").string();
  WriteText(nocol, "t,temp\n0,1\n");
  WriteText(good, hdr + "0,1,2\n1,1,2\n");
  WriteText(other, "t,gyro_x,acc_z\n0,1,2\n");
  WriteText(empty, "");
  auto a = ReadCsvRecord({nocol}, 100.0, 1.0, 1.0);
  ASSERT_FALSE(a.ok());
  ExpectError(a.error(), nocol, 1, "header");
  auto b = ReadCsvRecord({good, other}, 100.0, 1.0, 1.0);
  ASSERT_FALSE(b.ok());
  ExpectError(b.error(), other, 1, "header");
  auto c = ReadCsvRecord({empty}, 100.0, 1.0, 1.0);
  ASSERT_FALSE(c.ok());
  ExpectError(c.error(), empty, 1, "header");
  // A corrupt gzip stream (valid header, garbage deflate data) is an error, not a crash.
  const std::string corrupt = (dir / "corrupt.csv.gz").string();
  {
    std::string body;
    for (int i = 0; i < 5000; ++i) body += std::to_string(i) + ",1,2\n";
    WriteGzip(corrupt, hdr + body);
    std::fstream f(corrupt, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(12);
    const std::string junk(24, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  EXPECT_FALSE(ReadCsvRecord({corrupt}, 100.0, 1.0, 1.0).ok());
}

TEST(StaticRecord, ImuTkAsciiReadsAndRejects) {
  const auto dir = test::ScratchDir("noise_imutk");
  const std::string p = (dir / "acc.mat").string();
  WriteText(p, "# comment\n0.01 32768 32769 40000\n\n  0.02\t32770 32771 40001  \n0.03 1 2 3\n");
  auto r = ReadImuTkTriad(p);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->t_s.size(), 3u);
  EXPECT_DOUBLE_EQ(r->t_s[1], 0.02);
  EXPECT_EQ(r->xyz[1], Vec3(32770, 32771, 40001));
  struct Case {
    std::string text;
    int64_t line;
    std::string field;
  };
  const std::vector<Case> cases = {
      {"0.01 1 2 3\n0.02 1 2\n", 2, "z"},         // missing column
      {"0.01 1 2 3\n0.02 1 x 3\n", 2, "y"},       // not a number
      {"0.01 1 2 3\n0.01 1 2 3\n", 2, "t"},       // time not increasing
      {"0.01 1 2 3\n0.02 1 2 3 4\n", 2, ""},      // extra column
      {"abc 1 2 3\n", 1, "t"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string q = (dir / ("bad" + std::to_string(i) + ".mat")).string();
    WriteText(q, cases[i].text);
    auto e = ReadImuTkTriad(q);
    ASSERT_FALSE(e.ok()) << "case " << i;
    ExpectError(e.error(), q, cases[i].line, cases[i].field);
  }
  const std::string one = (dir / "one.mat").string();
  WriteText(one, "0.01 1 2 3\n");
  EXPECT_FALSE(ReadImuTkTriad(one).ok());  // fewer than 2 samples
  EXPECT_EQ(ReadImuTkTriad((dir / "absent.mat").string()).error().code, ErrorCode::kIo);
}

// Static segments (white noise sigma on a constant specific force) separated
// by motion segments (large random variation): the detector returns each
// static segment shrunk by the half window h = 50 at the ends next to motion.
TEST(StaticRecord, DetectorFindsKnownIntervals) {
  const size_t n = 6000, h = 50;
  struct Seg {
    size_t begin, end;
    bool is_static;
  };
  const std::vector<Seg> segs = {{0, 1000, true},     {1000, 1300, false}, {1300, 2500, true}, {2500, 2600, false},
                                 {2600, 4000, true},  {4000, 4500, false}, {4500, 6000, true}};
  std::mt19937_64 rng(42);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::vector<Vec3> x(n);
  std::vector<double> t(n);
  Vec3 f(0.0, 0.0, 9.81);
  for (const Seg& s : segs) {
    for (size_t k = s.begin; k < s.end; ++k) {
      t[k] = 0.01 * static_cast<double>(k);
      const Vec3 noise(nd(rng), nd(rng), nd(rng));
      x[k] = s.is_static ? Vec3(f + 0.01 * noise) : Vec3(f + 1.0 * noise);
    }
    if (!s.is_static) f = Eigen::AngleAxisd(0.7, Vec3(1, 2, 0.5).normalized()) * f;  // next pose
  }
  // Initial interval: up to and including the sample nearest to t0 + duration (imu_tk).
  EXPECT_EQ(InitialIntervalSize(t, 0.034), 4u);
  EXPECT_EQ(InitialIntervalSize(t, 0.036), 5u);
  EXPECT_EQ(InitialIntervalSize(t, 1e9), n);
  EXPECT_EQ(InitialIntervalSize({}, 1.0), 0u);
  const double v0 = InitialVarianceNorm(x, t, 5.0);
  EXPECT_NEAR(v0, std::sqrt(3.0) * 1e-4, 0.2e-4);  // |(s^2, s^2, s^2)|
  const auto iv = DetectStaticIntervals(x, 3.0 * v0, 101);
  ASSERT_EQ(iv.size(), 4u);
  const std::vector<StaticInterval> expected = {{h, 1000 - h}, {1300 + h, 2500 - h}, {2600 + h, 4000 - h}, {4500 + h, n - h}};
  for (size_t i = 0; i < iv.size(); ++i) {
    // One motion sample in the window raises the variance by ~1/101 >> threshold;
    // allow 3 samples for motion samples that happen to be small.
    EXPECT_NEAR(static_cast<double>(iv[i].begin), static_cast<double>(expected[i].begin), 3.0) << "interval " << i;
    EXPECT_NEAR(static_cast<double>(iv[i].end), static_cast<double>(expected[i].end), 3.0) << "interval " << i;
  }
  EXPECT_EQ(iv.front().begin, h);      // the scan starts at the first full window
  EXPECT_EQ(iv.back().end, n - h);     // an interval open at the end is closed there
  // A threshold below the noise finds nothing; a huge one finds one interval.
  EXPECT_TRUE(DetectStaticIntervals(x, 0.1 * v0, 101).empty());
  EXPECT_EQ(DetectStaticIntervals(x, 1e6, 101).size(), 1u);
  EXPECT_TRUE(DetectStaticIntervals(std::vector<Vec3>(50, Vec3::Zero()), 1.0, 101).empty());  // shorter than a window
}

// A drive with a static phase (white gyro/accel noise of known density,
// increments at 100 Hz), then motion: written as .sdrv, read back, the static
// phase extracted and its Allan curve checked against N / sqrt(tau).
TEST(StaticRecord, SdrvStaticPhaseToAllan) {
  const auto dir = test::ScratchDir("noise_sdrv");
  const std::string path = (dir / "static.sdrv").string();
  const double rate_hz = 100.0, dt = 1.0 / rate_hz;
  const double N_gyro = 2e-4;   // rad/sqrt(s)
  const double N_acc = 1e-3;    // m/s/sqrt(s)
  const size_t n_static = 30000, n_motion = 3000;
  const Vec3 f_s(0.1, -0.2, -9.8), w_s(1e-5, -2e-5, 5e-5);
  io::Drive d;
  d.meta.name = "static-test";
  d.meta.time_base = "sim";
  d.meta.imu_rate_hz = rate_hz;
  d.meta.importer = "test";
  d.imu.gyro_signal = io::GyroSignal::kAngleIncrement_rad;
  d.imu.accel_signal = io::AccelSignal::kVelocityIncrement_mps;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (size_t k = 0; k < n_static + n_motion; ++k) {
    io::ImuRecord r;
    r.t_ns = static_cast<TimeNs>(k + 1) * 10'000'000;
    const bool moving = k >= n_static;
    const double a = moving ? 2.0 * std::sin(0.05 * static_cast<double>(k - n_static)) : 0.0;
    for (int i = 0; i < 3; ++i) {
      r.gyro[i] = (w_s[i] + (moving ? 0.3 * a : 0.0) + N_gyro / std::sqrt(dt) * nd(rng)) * dt;
      r.accel[i] = (f_s[i] + (moving ? a * (i + 1) : 0.0) + N_acc / std::sqrt(dt) * nd(rng)) * dt;
    }
    d.imu.records.push_back(r);
  }
  ASSERT_TRUE(io::WriteDriveFile(d, path, false).ok());
  auto rd = io::ReadDriveFile(path);
  ASSERT_TRUE(rd.ok()) << rd.error().ToString();
  DriveStaticOptions opt;
  opt.init_duration_s = 30.0;
  auto rec = StaticRecordFromDrive(*rd, path, opt);
  ASSERT_TRUE(rec.ok()) << rec.error().ToString();
  EXPECT_NEAR(rec->rate_hz, rate_hz, 1e-9);
  ASSERT_EQ(rec->channels.size(), 6u);
  // The static phase minus the half windows (the first starts at h = 50).
  const size_t len = rec->channels[0].y.size();
  EXPECT_NEAR(static_cast<double>(len), static_cast<double>(n_static - 100), 5.0);
  for (int a = 0; a < 3; ++a) {
    const auto& g = rec->channels[static_cast<size_t>(a)];
    const auto& f = rec->channels[static_cast<size_t>(3 + a)];
    EXPECT_EQ(g.kind, SensorKind::kGyro);
    EXPECT_EQ(f.kind, SensorKind::kAccel);
    // Increments were divided by dt: the means are the rates.
    double mg = 0, mf = 0;
    for (size_t k = 0; k < len; ++k) mg += g.y[k], mf += f.y[k];
    mg /= static_cast<double>(len);
    mf /= static_cast<double>(len);
    EXPECT_NEAR(mg, w_s[a], 5.0 * N_gyro / std::sqrt(len * dt));
    EXPECT_NEAR(mf, f_s[a], 5.0 * N_acc / std::sqrt(len * dt));
    for (const StaticChannel* ch : {&g, &f}) {
      auto c = ComputeAllanDeviation(ch->y.data(), ch->y.size(), rec->rate_hz, {.points_per_octave = 1});
      ASSERT_TRUE(c.ok());
      const double N = ch->kind == SensorKind::kGyro ? N_gyro : N_acc;
      for (const AllanPoint& p : c->points) {
        if (p.m > 256) break;
        const double truth = N / std::sqrt(p.tau_s);
        // 5 sigma of the EDF interval (half-width ~ 1 sigma at 68.3 %).
        EXPECT_NEAR(p.adev / truth, 1.0, 5.0 * (p.adev_hi - p.adev_lo) / (2.0 * p.adev)) << ch->name << " m " << p.m;
      }
    }
  }
  // No static phase long enough: an error naming the drive.
  DriveStaticOptions strict = opt;
  strict.min_duration_s = 1000.0;
  auto e = StaticRecordFromDrive(*rd, path, strict);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().file, path);
  EXPECT_EQ(e.error().field, "imu");
}
