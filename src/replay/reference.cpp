// gnss-ins-sim truth folder -> ReferenceTrajectory (see reference.hpp for the
// files, frames and time base).
#include "sinsid/replay/reference.hpp"

#include <zlib.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <memory>

#include "io/text_parse.hpp"

namespace sinsid::replay {
namespace {

namespace fs = std::filesystem;
using io::internal::LineCursor;

/// Whole file, gzip or plain (zlib's gzread passes plain files through).
Expected<std::string> ReadMaybeGz(const std::string& path) {
  std::unique_ptr<gzFile_s, int (*)(gzFile)> f(gzopen(path.c_str(), "rb"), &gzclose);
  if (!f) return IoError(path, "cannot open");
  std::string out;
  std::array<char, 1 << 16> buf{};
  for (;;) {
    const int n = gzread(f.get(), buf.data(), static_cast<unsigned>(buf.size()));
    if (n < 0) {
      int errnum = 0;
      const char* msg = gzerror(f.get(), &errnum);
      return IoError(path, std::string("cannot read: ") + (msg ? msg : "gzip error"));
    }
    if (n == 0) break;
    out.append(buf.data(), static_cast<size_t>(n));
  }
  return out;
}

/// `NAME.csv` or `NAME.csv.gz` in dir/truth, then in dir; empty if absent.
std::string FindTruthFile(const std::string& dir, const char* name, bool in_truth_folder) {
  std::vector<fs::path> folders;
  if (in_truth_folder) folders.push_back(fs::path(dir) / "truth");
  folders.push_back(fs::path(dir));
  for (const auto& folder : folders) {
    for (const char* ext : {".csv", ".csv.gz"}) {
      const fs::path p = folder / (std::string(name) + ext);
      std::error_code ec;
      if (fs::is_regular_file(p, ec)) return p.string();
    }
  }
  return {};
}

/// One expected column: header name, accepted units ("" = "()" or none),
/// and the factor to SI for each unit.
struct Column {
  const char* name;
  std::array<const char*, 2> units;
  std::array<double, 2> to_si;
};

/// Reads a gnss-ins-sim CSV with the given columns: one header line
/// `name (unit),...`, then rows of numbers. Values scaled to SI, row-major.
Status ReadTable(const std::string& path, const std::vector<Column>& cols, std::vector<double>* values,
                 std::vector<int64_t>* lines) {
  auto text = ReadMaybeGz(path);
  if (!text) return text.error();
  LineCursor cur(*text);
  std::string_view line;
  if (!cur.Next(&line) || io::internal::IsBlank(line)) return BadInput(path, 1, "", "missing header line");
  std::array<std::string_view, 16> f{};
  const size_t nh = io::internal::SplitFields(line, ',', f.data(), f.size());
  if (nh != cols.size()) {
    return BadInput(path, 1, "", "header has " + std::to_string(nh) + " columns, expected " + std::to_string(cols.size()));
  }
  std::vector<double> scale(cols.size(), 1.0);
  std::vector<const char*> names(cols.size());
  for (size_t c = 0; c < cols.size(); ++c) {
    names[c] = cols[c].name;
    const std::string_view h = f[c];
    const size_t open = h.find(" (");
    const std::string_view name = io::internal::Trim(h.substr(0, open));
    std::string_view unit;
    if (open != std::string_view::npos) {
      if (h.back() != ')') return BadInput(path, 1, std::string(h), "expected `name (unit)`");
      unit = h.substr(open + 2, h.size() - open - 3);
    }
    if (name != cols[c].name) {
      return BadInput(path, 1, std::string(h), std::string("expected column `") + cols[c].name + "`");
    }
    bool ok = false;
    for (size_t u = 0; u < cols[c].units.size() && cols[c].units[u] != nullptr; ++u) {
      if (unit == cols[c].units[u]) {
        scale[c] = cols[c].to_si[u];
        ok = true;
        break;
      }
    }
    if (!ok) {
      std::string want;
      for (const char* u : cols[c].units)
        if (u) want += want.empty() ? std::string("`") + u + "`" : std::string(" or `") + u + "`";
      return BadInput(path, 1, std::string(h), "unit `" + std::string(unit) + "`, expected " + want);
    }
  }
  std::array<double, 16> row{};
  while (cur.Next(&line)) {
    if (io::internal::IsBlank(line)) continue;
    const size_t n = io::internal::SplitFields(line, ',', f.data(), f.size());
    if (n != cols.size()) return io::internal::ColumnCountError(path, cur.line_no(), n, cols.size(), names.data(), cur.unterminated());
    if (Status s = io::internal::ParseNumbers(f.data(), n, names.data(), path, cur.line_no(), row.data()); !s) return s;
    for (size_t c = 0; c < n; ++c) values->push_back(row[c] * scale[c]);
    lines->push_back(cur.line_no());
  }
  return {};
}

}  // namespace

Expected<ReferenceTrajectory> LoadGnssInsSimTruth(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return IoError(dir, "not a gnss-ins-sim output folder");
  const std::string time_path = FindTruthFile(dir, "time", false);
  const std::string pos_path = FindTruthFile(dir, "ref_pos", true);
  const std::string vel_path = FindTruthFile(dir, "ref_vel", true);
  if (time_path.empty()) return IoError((fs::path(dir) / "time.csv").string(), "cannot open (IMU sample times)");
  if (pos_path.empty()) return IoError((fs::path(dir) / "truth" / "ref_pos.csv").string(), "cannot open (nor .csv.gz, nor in the folder itself)");
  if (vel_path.empty()) return IoError((fs::path(dir) / "truth" / "ref_vel.csv").string(), "cannot open (nor .csv.gz, nor in the folder itself)");

  const std::array<const char*, 2> kDegRad = {"deg", "rad"};
  const std::array<double, 2> kDegRadSi = {kDegToRad, 1.0};
  std::vector<double> t, pos, vel, att;
  std::vector<int64_t> t_line, pos_line, vel_line, att_line;
  if (Status s = ReadTable(time_path, {{"time", {"sec", "s"}, {1.0, 1.0}}}, &t, &t_line); !s) return s.error();
  if (Status s = ReadTable(pos_path,
                           {{"ref_pos_lat", kDegRad, kDegRadSi}, {"ref_pos_lon", kDegRad, kDegRadSi},
                            {"ref_pos_alt", {"m", nullptr}, {1.0, 0.0}}},
                           &pos, &pos_line);
      !s)
    return s.error();
  if (Status s = ReadTable(vel_path,
                           {{"ref_vel_x", {"m/s", nullptr}, {1.0, 0.0}}, {"ref_vel_y", {"m/s", nullptr}, {1.0, 0.0}},
                            {"ref_vel_z", {"m/s", nullptr}, {1.0, 0.0}}},
                           &vel, &vel_line);
      !s)
    return s.error();
  // Attitude: the quaternion file (exact), else the Euler angles, else none.
  const std::string quat_path = FindTruthFile(dir, "ref_att_quat", true);
  const std::string euler_path = quat_path.empty() ? FindTruthFile(dir, "ref_att_euler", true) : std::string();
  if (!quat_path.empty()) {
    if (Status s = ReadTable(quat_path,
                             {{"q0", {"", nullptr}, {1.0, 0.0}}, {"q1", {"", nullptr}, {1.0, 0.0}},
                              {"q2", {"", nullptr}, {1.0, 0.0}}, {"q3", {"", nullptr}, {1.0, 0.0}}},
                             &att, &att_line);
        !s)
      return s.error();
  } else if (!euler_path.empty()) {
    if (Status s = ReadTable(euler_path,
                             {{"ref_Yaw", kDegRad, kDegRadSi}, {"ref_Pitch", kDegRad, kDegRadSi},
                              {"ref_Roll", kDegRad, kDegRadSi}},
                             &att, &att_line);
        !s)
      return s.error();
  }
  const size_t n = t_line.size();
  if (n < 2) return BadInput(time_path, 0, "time", "fewer than two samples");
  auto same_rows = [&](const std::string& path, const std::vector<int64_t>& lines) -> Status {
    if (lines.size() == n) return {};
    return BadInput(path, lines.empty() ? 1 : lines.back(), "",
                    std::to_string(lines.size()) + " rows, time.csv has " + std::to_string(n));
  };
  if (Status s = same_rows(pos_path, pos_line); !s) return s.error();
  if (Status s = same_rows(vel_path, vel_line); !s) return s.error();
  if (!att_line.empty()) {
    if (Status s = same_rows(quat_path.empty() ? euler_path : quat_path, att_line); !s) return s.error();
  }

  ReferenceTrajectory ref;
  ref.t_ns.reserve(n);
  ref.position.reserve(n);
  ref.v_enu_mps.reserve(n);
  const Quat q_enu_ned(R_enu_ned());
  for (size_t i = 0; i < n; ++i) {
    // The importer's time base: t_ns = SToNs(time.csv), io/import_gnss_ins_sim.cpp.
    const TimeNs t_ns = SToNs(t[i]);
    if (i > 0 && t_ns <= ref.t_ns.back()) return BadInput(time_path, t_line[i], "time", "not increasing");
    ref.t_ns.push_back(t_ns);
    const double lat = pos[3 * i], lon = pos[3 * i + 1], h = pos[3 * i + 2];
    if (!(std::fabs(lat) <= 0.5 * kPi)) return BadInput(pos_path, pos_line[i], "ref_pos_lat", "outside [-90, 90] deg");
    ref.position.push_back({lat, lon, h});
    // NED -> ENU: (v_E, v_N, v_U) = (v_y, v_x, -v_z).
    ref.v_enu_mps.emplace_back(vel[3 * i + 1], vel[3 * i], -vel[3 * i + 2]);
    if (att_line.empty()) continue;
    Quat q_ned_b;
    if (!quat_path.empty()) {
      q_ned_b = Quat(att[4 * i], att[4 * i + 1], att[4 * i + 2], att[4 * i + 3]);  // scalar first
      const double norm = q_ned_b.norm();
      if (!(std::fabs(norm - 1.0) < 1e-6)) {
        return BadInput(quat_path, att_line[i], "q0", "quaternion norm " + std::to_string(norm) + ", expected 1");
      }
      q_ned_b.normalize();
    } else {
      EulerAngles e;
      e.heading_rad = att[3 * i];
      e.pitch_rad = att[3 * i + 1];
      e.roll_rad = att[3 * i + 2];
      // R_n_b_FromEuler gives R_enu_b = R_enu_ned Rz(yaw) Ry(pitch) Rx(roll).
      q_ned_b = Quat(R_enu_ned() * R_n_b_FromEuler(e));
    }
    ref.q_n_b.push_back((q_enu_ned * q_ned_b).normalized());
  }
  return ref;
}

}  // namespace sinsid::replay
