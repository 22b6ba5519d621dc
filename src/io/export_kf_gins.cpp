// Export of a drive in the KF-GINS text formats (see importers.hpp for the
// conventions: time, trapezoid increments from rates, rotation into FRD body
// axes by q_b_s, 7/13 GNSS columns, round-trip number formatting).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "io/text_parse.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace {

Status WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return IoError(path, "cannot open for writing");
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) return IoError(path, "write error");
  return {};
}

}  // namespace

Status ExportKfGins(const Drive& drive, const std::string& prefix, bool overwrite) {
  namespace fs = std::filesystem;
  const std::string imu_path = prefix + "_imu.txt";
  const std::string gnss_path = prefix + "_gnss.txt";
  const bool has_gnss = !drive.gnss.empty();
  std::error_code ec;
  for (const std::string& p : {imu_path, gnss_path}) {
    if (p == gnss_path && !has_gnss) continue;
    if (!overwrite && fs::exists(p, ec)) {
      return Error{ErrorCode::kBadUsage, p, 0, "", "exists; refusing to overwrite (use --force)"};
    }
  }
  const auto& recs = drive.imu.records;
  if (recs.size() < 2 && drive.imu.gyro_signal == GyroSignal::kAngularRate_radps) {
    return BadInput(drive.meta.name, 0, "imu", "fewer than 2 IMU samples: no increment can be formed");
  }
  if (recs.empty()) return BadInput(drive.meta.name, 0, "imu", "no IMU records");

  // Time origin: GPS seconds of the week of the first sample for "gpst".
  TimeNs t0_ns = 0;
  if (drive.meta.time_base == "gpst") {
    TimeNs first = recs.front().t_ns;
    if (has_gnss) first = std::min(first, drive.gnss.front().t_ns);
    const TimeNs week_ns = internal::kSecondsPerWeek * kNsPerS;
    t0_ns = (first >= 0 ? first / week_ns : (first - week_ns + 1) / week_ns) * week_ns;
  }

  const Mat3 R_b_s = drive.meta.q_b_s.normalized().toRotationMatrix();
  const bool rotate = !R_b_s.isIdentity(0.0);
  const bool rate_g = drive.imu.gyro_signal == GyroSignal::kAngularRate_radps;
  const bool rate_a = drive.imu.accel_signal == AccelSignal::kSpecificForce_mps2;

  std::string text;
  text.reserve(recs.size() * 120);
  for (size_t k = 0; k < recs.size(); ++k) {
    const ImuRecord& r = recs[k];
    Vec3 dtheta_s(r.gyro[0], r.gyro[1], r.gyro[2]);
    Vec3 dvel_s(r.accel[0], r.accel[1], r.accel[2]);
    if (rate_g || rate_a) {
      if (k == 0) continue;  // no interval before the first sample
      const ImuRecord& p = recs[k - 1];
      const double dt_s = NsToS(r.t_ns - p.t_ns);
      // Trapezoid rule over (t_{k-1}, t_k].
      if (rate_g) dtheta_s = 0.5 * dt_s * (Vec3(p.gyro[0], p.gyro[1], p.gyro[2]) + dtheta_s);
      if (rate_a) dvel_s = 0.5 * dt_s * (Vec3(p.accel[0], p.accel[1], p.accel[2]) + dvel_s);
    }
    const Vec3 dtheta_b = rotate ? Vec3(R_b_s * dtheta_s) : dtheta_s;
    const Vec3 dvel_b = rotate ? Vec3(R_b_s * dvel_s) : dvel_s;
    internal::AppendSecondsNs(&text, r.t_ns - t0_ns);
    for (int i = 0; i < 3; ++i) {
      text.push_back(' ');
      internal::AppendDouble(&text, dtheta_b[i]);
    }
    for (int i = 0; i < 3; ++i) {
      text.push_back(' ');
      internal::AppendDouble(&text, dvel_b[i]);
    }
    text.push_back('\n');
  }

  std::string gtext;
  if (has_gnss) {
    bool full = true;
    for (const auto& g : drive.gnss) {
      full = full && g.has_velocity && (g.sigma_vel_enu_mps.array() >= 0).all();
    }
    gtext.reserve(drive.gnss.size() * (full ? 260 : 140));
    for (size_t k = 0; k < drive.gnss.size(); ++k) {
      const GnssEpoch& g = drive.gnss[k];
      if ((g.sigma_pos_enu_m.array() < 0).any()) {
        return BadInput(drive.meta.name + " [gnss epoch " + std::to_string(k) + "]", 0, "sigma_pos",
                        "position standard deviation unknown; KF-GINS needs it to weight the fix");
      }
      internal::AppendSecondsNs(&gtext, g.t_ns - t0_ns);
      // KF-GINS's column order (gnssfileloader.h): with 13 columns the
      // velocity comes before the standard deviations.
      const double pos_std_ned[3] = {g.sigma_pos_enu_m.y(), g.sigma_pos_enu_m.x(), g.sigma_pos_enu_m.z()};
      const double vals13[13] = {0,
                                 g.lat_rad * kRadToDeg,
                                 g.lon_rad * kRadToDeg,
                                 g.h_m,
                                 g.v_enu_mps.y(),  // ENU -> N, E, D
                                 g.v_enu_mps.x(),
                                 -g.v_enu_mps.z(),
                                 pos_std_ned[0],
                                 pos_std_ned[1],
                                 pos_std_ned[2],
                                 g.sigma_vel_enu_mps.y(),
                                 g.sigma_vel_enu_mps.x(),
                                 g.sigma_vel_enu_mps.z()};
      const double vals7[7] = {0, vals13[1], vals13[2], vals13[3], pos_std_ned[0], pos_std_ned[1], pos_std_ned[2]};
      const double* vals = full ? vals13 : vals7;
      const int n = full ? 13 : 7;
      for (int i = 1; i < n; ++i) {
        gtext.push_back(' ');
        internal::AppendDouble(&gtext, vals[i]);
      }
      gtext.push_back('\n');
    }
  }
  if (Status s = WriteText(imu_path, text); !s) return s;
  if (has_gnss) return WriteText(gnss_path, gtext);
  return {};
}

}  // namespace sinsid::io
