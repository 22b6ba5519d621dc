// comma2k19 segments (github.com/commaai/comma2k19; shared/datasets/
// comma2k19-example1/SOURCE.md): NumPy .npy files without extension.
//   processed_log/IMU/accelerometer/{t,value}       m/s^2, [forward, right, down]
//   processed_log/IMU/gyro_uncalibrated/{t,value}   rad/s (raw, Android bias not removed)
//   processed_log/GNSS/live_gnss_ublox/{t,value}    [lat deg, lon deg, speed m/s,
//                                                    UTC ms, altitude m, bearing deg]
//   global_pose/frame_times, frame_gps_times        boot s; [GPS week, tow s]
// Time base: with global_pose the boot clock is mapped to GPS time with the
// constant offset median(tow - frame_times) (time base "gpst"); GNSS epochs
// are then stamped with their own UTC time + (GPS - UTC) leap seconds.
// Without global_pose the drive stays on the boot clock ("boot") and GNSS
// epochs use their log time t.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>

#include "io/text_parse.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace internal {

Expected<NpyArray> ParseNpy(std::string_view b, const std::string& file) {
  static constexpr char kMagic[] = "\x93NUMPY";
  if (b.size() < 10 || b.substr(0, 6) != std::string_view(kMagic, 6)) {
    return BadInput(file, 0, "header", "not a NumPy .npy file (bad magic)");
  }
  const auto major = static_cast<uint8_t>(b[6]);
  size_t hlen = 0, off = 0;
  if (major == 1) {
    uint16_t l = 0;
    std::memcpy(&l, b.data() + 8, 2);
    hlen = l;
    off = 10;
  } else if (major == 2 || major == 3) {
    if (b.size() < 12) return BadInput(file, 0, "header", "truncated .npy header");
    uint32_t l = 0;
    std::memcpy(&l, b.data() + 8, 4);
    hlen = l;
    off = 12;
  } else {
    return BadInput(file, 0, "header", "unsupported .npy version " + std::to_string(major));
  }
  if (b.size() < off + hlen) return BadInput(file, 0, "header", "truncated .npy header");
  const std::string_view h = b.substr(off, hlen);
  auto value_of = [&](std::string_view key) -> std::string_view {
    const size_t p = h.find(key);
    if (p == std::string_view::npos) return {};
    size_t q = h.find(':', p + key.size());
    if (q == std::string_view::npos) return {};
    return Trim(h.substr(q + 1));
  };
  const std::string_view descr = value_of("'descr'");
  if (descr.substr(0, 5) != "'<f8'") {
    return BadInput(file, 0, "descr", "only little-endian float64 ('<f8') arrays are supported");
  }
  const std::string_view fo = value_of("'fortran_order'");
  bool fortran = false;
  if (fo.substr(0, 4) == "True") {
    fortran = true;
  } else if (fo.substr(0, 5) != "False") {
    return BadInput(file, 0, "fortran_order", "missing or invalid");
  }
  std::string_view sh = value_of("'shape'");
  if (sh.empty() || sh.front() != '(' || sh.find(')') == std::string_view::npos) {
    return BadInput(file, 0, "shape", "missing or invalid");
  }
  sh = sh.substr(1, sh.find(')') - 1);
  std::string_view dims[4];
  size_t nd = SplitFields(sh, ',', dims, 4);
  if (nd > 3) return BadInput(file, 0, "shape", "only 1-D and 2-D arrays are supported");
  if (nd > 0 && Trim(dims[nd - 1]).empty()) --nd;  // "(6256,)"
  if (nd < 1 || nd > 2) return BadInput(file, 0, "shape", "only 1-D and 2-D arrays are supported");
  int64_t d[2] = {0, 1};
  for (size_t i = 0; i < nd; ++i) {
    if (ParseInt64(dims[i], &d[i]) != NumStatus::kOk || d[i] < 0 || d[i] > (int64_t{1} << 40)) {
      return BadInput(file, 0, "shape", "invalid dimension");
    }
  }
  NpyArray a;
  a.one_d = nd == 1;
  a.rows = static_cast<size_t>(d[0]);
  a.cols = static_cast<size_t>(d[1]);
  const size_t data_off = off + hlen;
  const size_t n = a.rows * a.cols;
  if (a.cols != 0 && n / a.cols != a.rows) return BadInput(file, 0, "shape", "too large");
  if (b.size() - data_off != n * 8) {
    return BadInput(file, 0, "data", "expected " + std::to_string(n * 8) + " data bytes, file has " +
                                         std::to_string(b.size() - data_off));
  }
  a.data.resize(n);
  if (n == 0) return a;  // empty array: nothing to copy (memcpy from a null pointer is UB)
  if (!fortran || a.cols == 1) {
    std::memcpy(a.data.data(), b.data() + data_off, n * 8);
  } else {
    for (size_t c = 0; c < a.cols; ++c) {
      for (size_t r = 0; r < a.rows; ++r) {
        std::memcpy(&a.data[r * a.cols + c], b.data() + data_off + 8 * (c * a.rows + r), 8);
      }
    }
  }
  return a;
}

}  // namespace internal

namespace {

Expected<internal::NpyArray> LoadNpy(const std::string& path, size_t cols, bool one_d, DriveMetadata* m,
                                     const std::string& role) {
  auto bytes = internal::ReadFileBytes(path);
  if (!bytes) return bytes.error();
  auto a = internal::ParseNpy(*bytes, path);
  if (!a) return a.error();
  if (a->cols != cols || (one_d && !a->one_d)) {
    return BadInput(path, 0, "shape", "expected " + std::string(one_d ? "a 1-D array" : std::to_string(cols) + " columns"));
  }
  if (m != nullptr) {
    if (Status s = internal::AddSource(m, path, role); !s) return s.error();
  }
  return a;
}

/// GPS - UTC (s) at a UTC time (Unix s); IERS Bulletin C. 0 before 2006 (unsupported).
int LeapSecondsGpsMinusUtc(double unix_s) {
  struct L {
    int64_t since_unix_s;
    int leap;
  };
  static constexpr L kTable[] = {{1483228800, 18}, {1435708800, 17}, {1341100800, 16}, {1230768000, 15},
                                 {1136073600, 14}};
  for (const L& l : kTable) {
    if (unix_s >= static_cast<double>(l.since_unix_s)) return l.leap;
  }
  return -1;
}

}  // namespace

Expected<ImportResult> ImportComma2k19(const std::string& folder, const LoadOptions& opt) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(folder + "/processed_log", ec)) {
    return IoError(folder, "not a comma2k19 segment folder (no processed_log/)");
  }
  ImportResult r;
  auto& m = r.drive.meta;
  const std::string imu = folder + "/processed_log/IMU/";
  auto ta = LoadNpy(imu + "accelerometer/t", 1, true, &m, "imu_time");
  if (!ta) return ta.error();
  auto va = LoadNpy(imu + "accelerometer/value", 3, false, &m, "imu_accel");
  if (!va) return va.error();
  auto tg = LoadNpy(imu + "gyro_uncalibrated/t", 1, true, &m, "imu_gyro_time");
  if (!tg) return tg.error();
  auto vg = LoadNpy(imu + "gyro_uncalibrated/value", 3, false, &m, "imu_gyro");
  if (!vg) return vg.error();
  if (va->rows != ta->rows) return BadInput(imu + "accelerometer/value", 0, "shape", "row count differs from t");
  if (vg->rows != tg->rows) return BadInput(imu + "gyro_uncalibrated/value", 0, "shape", "row count differs from t");
  if (tg->data != ta->data) {
    return BadInput(imu + "gyro_uncalibrated/t", 0, "time", "gyro and accelerometer time stamps differ");
  }

  // Boot clock -> GPS time.
  bool gpst = false;
  int64_t week = 0;
  double offset_s = 0.0;
  const std::string gp = folder + "/global_pose/";
  if (fs::exists(gp + "frame_times", ec) && fs::exists(gp + "frame_gps_times", ec)) {
    auto ft = LoadNpy(gp + "frame_times", 1, true, &m, "pose_time");
    if (!ft) return ft.error();
    auto fg = LoadNpy(gp + "frame_gps_times", 2, false, &m, "pose_gps_time");
    if (!fg) return fg.error();
    if (ft->rows != fg->rows || ft->rows == 0) return BadInput(gp + "frame_gps_times", 0, "shape", "row count differs");
    std::vector<double> d(ft->rows);
    for (size_t i = 0; i < ft->rows; ++i) d[i] = fg->at(i, 1) - ft->data[i];
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    offset_s = d[d.size() / 2];
    const double w = fg->at(0, 0);
    if (!std::isfinite(offset_s) || w != std::floor(w) || w < 0 || w > 10000) {
      return BadInput(gp + "frame_gps_times", 1, "week", "invalid GPS week");
    }
    week = static_cast<int64_t>(w);
    gpst = true;
  }
  const TimeNs base_ns = gpst ? week * internal::kSecondsPerWeek * kNsPerS : 0;
  auto boot_to_ns = [&](double t_s) { return base_ns + SToNs(t_s + offset_s); };

  auto& series = r.drive.imu;
  series.gyro_signal = GyroSignal::kAngularRate_radps;
  series.accel_signal = AccelSignal::kSpecificForce_mps2;
  series.records.reserve(ta->rows);
  ImuRecordChecker ic(opt, series.gyro_signal, series.accel_signal);
  const std::string vfile = imu + "accelerometer/value";
  for (size_t i = 0; i < ta->rows; ++i) {
    ImuRecord rec;
    const double t = ta->data[i];
    Status s;
    if (!std::isfinite(t)) {
      s = BadInput(imu + "accelerometer/t", static_cast<int64_t>(i + 1), "time", "not a finite number");
    } else {
      rec.t_ns = boot_to_ns(t);
      for (int k = 0; k < 3; ++k) {
        rec.gyro[k] = vg->at(i, static_cast<size_t>(k));
        rec.accel[k] = va->at(i, static_cast<size_t>(k));
      }
      s = ic.Check(rec, vfile, static_cast<int64_t>(i + 1));
    }
    if (!s) {
      if (Status rs = Reject(s.error(), opt, &r.report); !rs) return rs.error();
      continue;
    }
    ic.Accept(rec);
    series.records.push_back(rec);
  }

  const std::string gn = folder + "/processed_log/GNSS/live_gnss_ublox/";
  if (fs::exists(gn + "value", ec)) {
    auto gt = LoadNpy(gn + "t", 1, true, &m, "gnss_time");
    if (!gt) return gt.error();
    auto gv = LoadNpy(gn + "value", 6, false, &m, "gnss");
    if (!gv) return gv.error();
    if (gv->rows != gt->rows) return BadInput(gn + "value", 0, "shape", "row count differs from t");
    GnssEpochChecker gc(opt);
    for (size_t i = 0; i < gv->rows; ++i) {
      GnssEpoch g;
      Status s;
      const int64_t rec = static_cast<int64_t>(i + 1);
      if (gpst) {
        const double utc_s = gv->at(i, 3) * 1e-3;
        const int leap = std::isfinite(utc_s) ? LeapSecondsGpsMinusUtc(utc_s) : -1;
        if (leap < 0) {
          s = BadInput(gn + "value", rec, "utc_ms", "UTC time stamp invalid or before 2006");
        } else {
          g.t_ns = SToNs(utc_s - static_cast<double>(internal::kGpsEpochUnix_s) + leap);
        }
      } else if (std::isfinite(gt->data[i])) {
        g.t_ns = SToNs(gt->data[i]);
      } else {
        s = BadInput(gn + "t", rec, "time", "not a finite number");
      }
      if (s) {
        g.lat_rad = gv->at(i, 0) * kDegToRad;
        g.lon_rad = gv->at(i, 1) * kDegToRad;
        g.h_m = gv->at(i, 4);
        g.fix = GnssFix::kSingle;
        // Doppler speed over ground and bearing (deg from North): the
        // horizontal velocity; no vertical velocity is logged, so v_U = 0
        // with a 3 m/s sigma (any highway grade at these speeds), and 0.3 m/s
        // horizontally (the receiver reports no accuracy; u-blox Doppler speed
        // ~0.1 m/s, bearing ~0.5 deg at 20 m/s).
        const double speed_mps = gv->at(i, 2), bearing_rad = gv->at(i, 5) * kDegToRad;
        if (std::isfinite(speed_mps) && std::isfinite(bearing_rad) && speed_mps >= 0.0) {
          g.has_velocity = true;
          g.v_enu_mps = Vec3(speed_mps * std::sin(bearing_rad), speed_mps * std::cos(bearing_rad), 0.0);
          g.sigma_vel_enu_mps = Vec3(0.3, 0.3, 3.0);
        }
        s = gc.Check(g, gn + "value", rec);
      }
      if (!s) {
        if (Status rs = Reject(s.error(), opt, &r.report); !rs) return rs.error();
        continue;
      }
      gc.Accept(g);
      r.drive.gnss.push_back(g);
    }
    r.report.notes.push_back(
        "comma2k19: u-blox fixes carry speed and bearing only (no vertical velocity, no accuracy): horizontal "
        "velocity from them (sigma 0.3 m/s), vertical 0 +- 3 m/s; position sigmas unknown; altitude taken as "
        "ellipsoidal");
  }
  r.report.notes.push_back(gpst ? "comma2k19: boot clock mapped to GPS time with global_pose (offset " +
                                      std::to_string(offset_s) + " s); GNSS stamped by their UTC time + leap seconds"
                                : "comma2k19: no global_pose: boot clock time base, GNSS at log time");
  r.report.notes.push_back("comma2k19: gyro = gyro_uncalibrated (raw rates, Android bias not removed)");
  m.importer = "comma2k19";
  m.time_base = gpst ? "gpst" : "boot";
  m.name = fs::path(folder).lexically_normal().filename().string();
  if (m.name.empty()) m.name = fs::path(folder).lexically_normal().parent_path().filename().string();
  internal::FinishImport(&r, opt);
  return r;
}

}  // namespace sinsid::io
