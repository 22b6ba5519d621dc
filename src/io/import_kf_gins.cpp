// KF-GINS text formats (github.com/i2Nav-WHU/KF-GINS, README "Datasets"):
//   IMU : t [GPS s of week]  dtheta_x,y,z [rad]  dvel_x,y,z [m/s]      (FRD)
//   GNSS, 7 columns : t  lat [deg]  lon [deg]  h [m]  std_N,E,D [m]
//   GNSS, 13 columns: t  lat [deg]  lon [deg]  h [m]  vN,vE,vD [m/s]
//                     std_N,E,D [m]  std_vN,vE,vD [m/s]
//   (the 13-column order is KF-GINS's own reader's, src/fileio/gnssfileloader.h:
//   position std from columns 8-10 when there are 13, velocity first)
// Whitespace separated, no header.
#include <string>

#include "io/text_parse.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace internal {
namespace {

constexpr const char* kImuNames[7] = {"time", "dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z"};
constexpr const char* kGnssNames7[7] = {"time", "latitude", "longitude", "height", "std_n", "std_e", "std_d"};
constexpr const char* kGnssNames13[13] = {"time",  "latitude", "longitude", "height", "vel_n",  "vel_e", "vel_d",
                                          "std_n", "std_e",    "std_d",     "std_vn", "std_ve", "std_vd"};

}  // namespace

Status ParseKfGinsImu(std::string_view text, const std::string& file, const LoadOptions& opt,
                      LoadReport* report, ImuSeries* imu) {
  imu->gyro_signal = GyroSignal::kAngleIncrement_rad;
  imu->accel_signal = AccelSignal::kVelocityIncrement_mps;
  ImuRecordChecker checker(opt, imu->gyro_signal, imu->accel_signal);
  LineCursor cur(text);
  std::string_view line;
  std::string_view f[8];
  double v[7];
  bool any_line = false;
  while (cur.Next(&line)) {
    if (IsBlank(line)) continue;
    any_line = true;
    const int64_t ln = cur.line_no();
    const size_t n = SplitFields(line, kWhitespace, f, 8);
    Status s;
    if (n != 7) {
      s = ColumnCountError(file, ln, n, 7, kImuNames, cur.unterminated());
    } else {
      s = ParseNumbers(f, 7, kImuNames, file, ln, v);
    }
    ImuRecord r;
    if (s) {
      r.t_ns = SToNs(v[0]);
      for (int k = 0; k < 3; ++k) {
        r.gyro[k] = v[1 + k];
        r.accel[k] = v[4 + k];
      }
      s = checker.Check(r, file, ln);
    }
    if (!s) {
      if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
      continue;
    }
    checker.Accept(r);
    imu->records.push_back(r);
  }
  if (!any_line) return BadInput(file, 0, "", "empty file: no IMU records");
  if (imu->records.empty()) return BadInput(file, 0, "", "no valid IMU records");
  return {};
}

Status ParseKfGinsGnss(std::string_view text, const std::string& file, const LoadOptions& opt,
                       LoadReport* report, std::vector<GnssEpoch>* gnss) {
  GnssEpochChecker checker(opt);
  LineCursor cur(text);
  std::string_view line;
  std::string_view f[14];
  double v[13];
  size_t n_cols = 0;  // decided by the first data line: 7 or 13
  bool any_line = false;
  while (cur.Next(&line)) {
    if (IsBlank(line)) continue;
    any_line = true;
    const int64_t ln = cur.line_no();
    const size_t n = SplitFields(line, kWhitespace, f, 14);
    if (n_cols == 0) n_cols = (n >= 13) ? 13 : 7;
    const char* const* names = n_cols == 13 ? kGnssNames13 : kGnssNames7;
    Status s;
    if (n != n_cols) {
      s = ColumnCountError(file, ln, n, n_cols, names, cur.unterminated());
    } else {
      s = ParseNumbers(f, n, names, file, ln, v);
    }
    GnssEpoch g;
    if (s) {
      g.t_ns = SToNs(v[0]);
      g.lat_rad = v[1] * kDegToRad;
      g.lon_rad = v[2] * kDegToRad;
      g.h_m = v[3];
      if (n_cols == 13) {
        g.has_velocity = true;
        g.v_enu_mps = Vec3(v[5], v[4], -v[6]);        // NED -> ENU
        g.sigma_pos_enu_m = Vec3(v[8], v[7], v[9]);   // std N, E, D -> E, N, U
        g.sigma_vel_enu_mps = Vec3(v[11], v[10], v[12]);
      } else {
        g.sigma_pos_enu_m = Vec3(v[5], v[4], v[6]);
      }
      s = checker.Check(g, file, ln);
    }
    if (!s) {
      if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
      continue;
    }
    checker.Accept(g);
    gnss->push_back(g);
  }
  if (!any_line) return BadInput(file, 0, "", "empty file: no GNSS records");
  if (gnss->empty()) return BadInput(file, 0, "", "no valid GNSS records");
  return {};
}

}  // namespace internal

Expected<ImportResult> ImportKfGins(const std::string& imu_file, const std::string& gnss_file,
                                    const LoadOptions& opt) {
  ImportResult r;
  auto& m = r.drive.meta;
  m.importer = "kf-gins";
  m.time_base = "gpst_sow";
  {
    auto text = internal::ReadFileBytes(imu_file);
    if (!text) return text.error();
    if (Status s = internal::ParseKfGinsImu(*text, imu_file, opt, &r.report, &r.drive.imu); !s) return s.error();
    if (Status s = internal::AddSource(&m, imu_file, "imu"); !s) return s.error();
  }
  if (!gnss_file.empty()) {
    auto text = internal::ReadFileBytes(gnss_file);
    if (!text) return text.error();
    if (Status s = internal::ParseKfGinsGnss(*text, gnss_file, opt, &r.report, &r.drive.gnss); !s) return s.error();
    if (Status s = internal::AddSource(&m, gnss_file, "gnss"); !s) return s.error();
  }
  const size_t slash = imu_file.find_last_of('/');
  m.name = slash == std::string::npos ? imu_file : imu_file.substr(slash + 1);
  r.report.notes.push_back("kf-gins: time is GPS seconds of week (no week number; a week rollover "
                           "inside the file shows as time going backwards)");
  internal::FinishImport(&r, opt);
  return r;
}

}  // namespace sinsid::io
