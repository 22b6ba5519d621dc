// gnss-ins-sim output folders (github.com/Aceinna/gnss-ins-sim; format in
// shared/datasets/README.md): one CSV per signal, one header line
// "name (unit)", rows aligned by index between the files of a stream:
//   IMU : time.csv [s], gyro-0.csv [deg/s, FRD], accel-0.csv [m/s^2, FRD]
//   GNSS: gps_time.csv [s], gps-0.csv [lat deg, lon deg, alt m, vN vE vD m/s],
//         gps_visibility.csv [1/0]; epochs with visibility 0 are outages whose
//         fixes are still written: they are dropped here.
// The IMU samples become increments over [t_k, t_k+1] stamped t_k+1 (the
// simulator's forward integration; see the comment at the conversion).
#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <filesystem>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "io/text_parse.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace internal {
namespace {

struct ColumnSpec {
  const char* name;  ///< header name
  const char* unit;  ///< header unit, "" for "()"
};

/// One parsed file: row-major values, the line of every row, and the first
/// error of each bad row (sparse, sorted by row).
struct Table {
  std::string file;
  size_t cols = 0;
  std::vector<double> v;
  std::vector<int64_t> line;
  std::vector<std::pair<size_t, Error>> bad;
  size_t bad_cursor = 0;
  [[nodiscard]] size_t rows() const { return line.size(); }
  /// Error of row i, if any (rows must be queried in increasing order).
  const Error* ErrorAt(size_t i) {
    while (bad_cursor < bad.size() && bad[bad_cursor].first < i) ++bad_cursor;
    return (bad_cursor < bad.size() && bad[bad_cursor].first == i) ? &bad[bad_cursor].second : nullptr;
  }
};

Status ParseTable(std::string_view text, const std::string& file, const ColumnSpec* spec, size_t cols, Table* t) {
  t->file = file;
  t->cols = cols;
  LineCursor cur(text);
  std::string_view line;
  if (!cur.Next(&line) || IsBlank(line)) {
    return BadInput(file, text.empty() ? 0 : 1, "", text.empty() ? "empty file" : "missing header line");
  }
  // Header: "name (unit),name (unit),..."
  std::string_view hf[16];
  const size_t nh = SplitFields(line, ',', hf, 16);
  std::string expected;
  for (size_t c = 0; c < cols; ++c) {
    if (c) expected += ",";
    expected += std::string(spec[c].name) + " (" + spec[c].unit + ")";
  }
  if (nh != cols) {
    return BadInput(file, 1, "header", "expected " + std::to_string(cols) + " columns '" + expected + "', found " +
                                           std::to_string(nh));
  }
  for (size_t c = 0; c < cols; ++c) {
    const std::string want = std::string(spec[c].name) + " (" + spec[c].unit + ")";
    if (hf[c] != want) {
      return BadInput(file, 1, spec[c].name,
                      "missing or unexpected header column '" + std::string(hf[c].substr(0, 40)) + "', expected '" +
                          want + "'");
    }
  }
  const char* names[16];
  for (size_t c = 0; c < cols; ++c) names[c] = spec[c].name;
  // Rows; trailing blank lines are ignored, inner blank lines are bad rows
  // (they would shift the index alignment between files).
  std::vector<std::string_view> lines;
  std::vector<int64_t> nos;
  std::vector<bool> unterminated;
  while (cur.Next(&line)) {
    lines.push_back(line);
    nos.push_back(cur.line_no());
    unterminated.push_back(cur.unterminated());
  }
  while (!lines.empty() && IsBlank(lines.back())) {
    lines.pop_back();
    nos.pop_back();
  }
  t->v.assign(lines.size() * cols, 0.0);
  t->line = nos;
  std::string_view f[17];
  for (size_t i = 0; i < lines.size(); ++i) {
    const size_t n = SplitFields(lines[i], ',', f, 17);
    Status s;
    if (IsBlank(lines[i])) {
      s = BadInput(file, nos[i], names[0], "empty record");
    } else if (n != cols) {
      s = ColumnCountError(file, nos[i], n, cols, names, unterminated[i]);
    } else {
      s = ParseNumbers(f, cols, names, file, nos[i], &t->v[i * cols]);
    }
    if (!s) t->bad.emplace_back(i, s.error());
  }
  if (t->rows() == 0) return BadInput(file, 1, "", "header only: no records");
  return {};
}

Status SameRows(const Table& a, const Table& b) {
  if (a.rows() == b.rows()) return {};
  const Table& shorter = a.rows() < b.rows() ? a : b;
  const Table& longer = a.rows() < b.rows() ? b : a;
  return BadInput(longer.file, longer.line[shorter.rows()], "record",
                  "row count mismatch: " + std::to_string(longer.rows()) + " records here, " +
                      std::to_string(shorter.rows()) + " in " + shorter.file);
}

/// First error among the tables at row i.
const Error* RowError(std::initializer_list<Table*> ts, size_t i) {
  const Error* e = nullptr;
  for (Table* t : ts) {
    const Error* x = t->ErrorAt(i);
    if (x && !e) e = x;
  }
  return e;
}

Status ReadSigmas(std::string_view json_text, const std::string& file, Vec3* sp_ned, Vec3* sv_ned, bool* found) {
  *found = false;
  nlohmann::json j = nlohmann::json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return BadInput(file, 0, "", "not valid JSON");
  if (!j.contains("gps_err")) return {};
  const auto& ge = j["gps_err"];
  for (const char* key : {"stdp", "stdv"}) {
    if (!ge.is_object() || !ge.contains(key) || !ge[key].is_array() || ge[key].size() != 3) {
      return BadInput(file, 0, std::string("gps_err.") + key, "expected an array of 3 numbers (N, E, D)");
    }
    for (size_t k = 0; k < 3; ++k) {
      const auto& x = ge[key][k];
      if (!x.is_number() || !std::isfinite(x.get<double>()) || x.get<double>() < 0) {
        return BadInput(file, 0, std::string("gps_err.") + key, "expected non-negative numbers");
      }
      (std::string(key) == "stdp" ? *sp_ned : *sv_ned)[static_cast<Eigen::Index>(k)] = x.get<double>();
    }
  }
  *found = true;
  return {};
}

}  // namespace

Status ParseGnssInsSim(const GnssInsSimTexts& in, const LoadOptions& opt, Drive* drive, LoadReport* report) {
  const auto path = [&](const char* f) { return in.folder + "/" + f; };
  static constexpr ColumnSpec kTime[] = {{"time", "sec"}};
  static constexpr ColumnSpec kGyro[] = {{"gyro_x", "deg/s"}, {"gyro_y", "deg/s"}, {"gyro_z", "deg/s"}};
  static constexpr ColumnSpec kAccel[] = {{"accel_x", "m/s^2"}, {"accel_y", "m/s^2"}, {"accel_z", "m/s^2"}};
  static constexpr ColumnSpec kGpsTime[] = {{"gps_time", "sec"}};
  static constexpr ColumnSpec kGps[] = {{"gps_lat", "deg"}, {"gps_lon", "deg"}, {"gps_alt", "m"},
                                        {"gps_vN", "m/s"},  {"gps_vE", "m/s"},  {"gps_vD", "m/s"}};
  static constexpr ColumnSpec kVis[] = {{"gps_visibility", ""}};
  Table tt, tg, ta, gt, gp, gv;
  if (Status s = ParseTable(in.time, path("time.csv"), kTime, 1, &tt); !s) return s;
  if (Status s = ParseTable(in.gyro, path("gyro-0.csv"), kGyro, 3, &tg); !s) return s;
  if (Status s = ParseTable(in.accel, path("accel-0.csv"), kAccel, 3, &ta); !s) return s;
  if (Status s = SameRows(tt, tg); !s) return s;
  if (Status s = SameRows(tt, ta); !s) return s;
  if (Status s = ParseTable(in.gps_time, path("gps_time.csv"), kGpsTime, 1, &gt); !s) return s;
  if (Status s = ParseTable(in.gps, path("gps-0.csv"), kGps, 6, &gp); !s) return s;
  if (Status s = ParseTable(in.visibility, path("gps_visibility.csv"), kVis, 1, &gv); !s) return s;
  if (Status s = SameRows(gt, gp); !s) return s;
  if (Status s = SameRows(gt, gv); !s) return s;

  auto& imu = drive->imu;
  imu.gyro_signal = GyroSignal::kAngularRate_radps;
  imu.accel_signal = AccelSignal::kSpecificForce_mps2;
  imu.records.reserve(tt.rows());
  ImuRecordChecker ic(opt, imu.gyro_signal, imu.accel_signal);
  for (size_t i = 0; i < tt.rows(); ++i) {
    Status s;
    if (const Error* e = RowError({&tt, &tg, &ta}, i)) s = *e;
    ImuRecord r;
    if (s) {
      r.t_ns = SToNs(tt.v[i]);
      for (int k = 0; k < 3; ++k) {
        r.gyro[k] = tg.v[3 * i + k] * kDegToRad;
        r.accel[k] = ta.v[3 * i + k];
      }
      // Name the file of the offending field: time in time.csv, values in
      // gyro-0.csv / accel-0.csv (the checker's field names say which).
      s = ic.Check(r, tt.file, tt.line[i]);
      if (!s && s.error().field != "time") {
        Error e = s.error();
        e.file = e.field.rfind("gyro", 0) == 0 ? tg.file : ta.file;
        e.line = (e.field.rfind("gyro", 0) == 0 ? tg : ta).line[i];
        s = e;
      }
    }
    if (!s) {
      if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
      continue;
    }
    ic.Accept(r);
    imu.records.push_back(r);
  }
  if (imu.records.empty()) return BadInput(tt.file, 0, "", "no valid IMU records");
  // gnss-ins-sim integrates its trajectory forward (pathgen.py: the state at
  // t_k+1 is the state at t_k plus rate_k dt, over-sample ratio 1): sample k is
  // the constant rate over [t_k, t_k+1]. Stored as that interval's increments,
  // stamped at its end, no integration rule can shift it: read as
  // instantaneous samples and integrated by the trapezoid over [t_k-1, t_k],
  // the IMU ran half a sample late (-5.5 +- 0.5 ms identified as a GNSS time
  // offset on the 100 Hz flights). A single record stays a rate sample.
  double half_dt_s = 0.0;  // half the IMU interval (for the GNSS positions below)
  if (imu.records.size() >= 2) {
    half_dt_s = 0.5 * NsToS(imu.records[1].t_ns - imu.records[0].t_ns);
    imu.gyro_signal = GyroSignal::kAngleIncrement_rad;
    imu.accel_signal = AccelSignal::kVelocityIncrement_mps;
    const size_t n = imu.records.size();
    for (size_t i = 0; i < n; ++i) {
      const TimeNs dt_ns = i + 1 < n ? imu.records[i + 1].t_ns - imu.records[i].t_ns
                                     : imu.records[i].t_ns - imu.records[i - 1].t_ns;
      const double dt_s = NsToS(dt_ns);
      ImuRecord& r = imu.records[i];
      const Vec3 dth(r.gyro[0] * dt_s, r.gyro[1] * dt_s, r.gyro[2] * dt_s);
      const Vec3 dv_b(r.accel[0] * dt_s, r.accel[1] * dt_s, r.accel[2] * dt_s);
      for (int k = 0; k < 3; ++k) {
        r.gyro[k] = dth[k];
        r.accel[k] = dv_b[k];
      }
    }
    const TimeNs t_end = 2 * imu.records[n - 1].t_ns - imu.records[n - 2].t_ns;
    for (size_t i = 0; i + 1 < n; ++i) imu.records[i].t_ns = imu.records[i + 1].t_ns;
    imu.records[n - 1].t_ns = t_end;
  }

  Vec3 sp_ned = Vec3::Constant(-1.0), sv_ned = Vec3::Constant(-1.0);
  bool have_sigma = false;
  if (in.meta_json) {
    if (Status s = ReadSigmas(*in.meta_json, path("truth/meta.json"), &sp_ned, &sv_ned, &have_sigma); !s) return s;
  }
  if (!have_sigma) report->notes.push_back("gnss-ins-sim: no truth/meta.json gps_err: GNSS sigmas unknown (-1)");
  // The simulator integrates position forward too, p_k+1 = p_k + v_k dt,
  // while its velocity follows the IMU exactly (v_k+1 = v_k + a_k dt). Against
  // the trapezoidal position of an INS fed those increments its positions lag
  // by (v_k - v_0) dt / 2: 0.3 m along track at 60 m/s and 100 Hz. The fixes
  // are moved forward by that (WGS-84 radii; v_0 is the first epoch's velocity).
  Vec3 v0_ned = Vec3::Zero();
  if (gp.rows() > 0 && gp.cols >= 6) v0_ned = Vec3(gp.v[3], gp.v[4], gp.v[5]);
  GnssEpochChecker gc(opt);
  for (size_t i = 0; i < gt.rows(); ++i) {
    Status s;
    if (const Error* e = RowError({&gt, &gp, &gv}, i)) s = *e;
    if (s) {
      const double vis = gv.v[i];
      if (vis == 0.0) {
        ++report->gnss_epochs_dropped_unavailable;
        continue;
      }
      if (vis != 1.0) s = BadInput(gv.file, gv.line[i], "gps_visibility", "expected 0 or 1");
    }
    GnssEpoch g;
    if (s) {
      const double* x = &gp.v[6 * i];
      g.t_ns = SToNs(gt.v[i]);
      g.lat_rad = x[0] * kDegToRad;
      g.lon_rad = x[1] * kDegToRad;
      g.h_m = x[2];
      g.has_velocity = true;
      g.v_enu_mps = Vec3(x[4], x[3], -x[5]);  // NED -> ENU
      if (half_dt_s > 0 && std::isfinite(x[3] + x[4] + x[5])) {
        constexpr double kA = 6378137.0, kE2 = 6.69437999014e-3;  // WGS-84
        const double s2 = std::sin(g.lat_rad) * std::sin(g.lat_rad), w = std::sqrt(1.0 - kE2 * s2);
        const double R_N = kA / w, R_M = kA * (1.0 - kE2) / (w * w * w);
        const Vec3 d_ned = (Vec3(x[3], x[4], x[5]) - v0_ned) * half_dt_s;
        g.lat_rad += d_ned.x() / (R_M + g.h_m);
        g.lon_rad += d_ned.y() / ((R_N + g.h_m) * std::cos(g.lat_rad));
        g.h_m -= d_ned.z();
      }
      g.sigma_pos_enu_m = Vec3(sp_ned.y(), sp_ned.x(), sp_ned.z());
      g.sigma_vel_enu_mps = Vec3(sv_ned.y(), sv_ned.x(), sv_ned.z());
      g.fix = GnssFix::kSimulated;
      s = gc.Check(g, gp.file, gp.line[i]);
      if (!s && s.error().field == "time") {
        Error e = s.error();
        e.file = gt.file;
        e.line = gt.line[i];
        s = e;
      }
    }
    if (!s) {
      if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
      continue;
    }
    gc.Accept(g);
    drive->gnss.push_back(g);
  }
  return {};
}

}  // namespace internal

Expected<ImportResult> ImportGnssInsSim(const std::string& folder, const LoadOptions& opt) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return IoError(folder, "not a folder (gnss-ins-sim output folder expected)");
  static constexpr const char* kFiles[6][2] = {{"time.csv", "imu_time"},    {"gyro-0.csv", "imu_gyro"},
                                               {"accel-0.csv", "imu_accel"}, {"gps_time.csv", "gnss_time"},
                                               {"gps-0.csv", "gnss"},        {"gps_visibility.csv", "gnss_visibility"}};
  std::string text[6];
  ImportResult r;
  auto& m = r.drive.meta;
  for (int i = 0; i < 6; ++i) {
    const std::string p = folder + "/" + kFiles[i][0];
    auto t = internal::ReadFileBytes(p);
    if (!t) return t.error();
    text[i] = std::move(*t);
    if (Status s = internal::AddSource(&m, p, kFiles[i][1]); !s) return s.error();
  }
  internal::GnssInsSimTexts in;
  in.folder = folder;
  in.time = text[0];
  in.gyro = text[1];
  in.accel = text[2];
  in.gps_time = text[3];
  in.gps = text[4];
  in.visibility = text[5];
  std::string meta_text;
  const std::string meta_path = folder + "/truth/meta.json";
  if (fs::exists(meta_path, ec)) {
    auto t = internal::ReadFileBytes(meta_path);
    if (!t) return t.error();
    meta_text = std::move(*t);
    in.meta_json = meta_text;
    if (Status s = internal::AddSource(&m, meta_path, "truth_meta"); !s) return s.error();
  }
  if (Status s = internal::ParseGnssInsSim(in, opt, &r.drive, &r.report); !s) return s.error();
  m.importer = "gnss-ins-sim";
  m.time_base = "sim";
  m.name = fs::path(folder).lexically_normal().filename().string();
  if (m.name.empty()) m.name = fs::path(folder).lexically_normal().parent_path().filename().string();
  internal::FinishImport(&r, opt);
  return r;
}

}  // namespace sinsid::io
