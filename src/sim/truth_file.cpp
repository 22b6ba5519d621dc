// Truth file (docs/simulator.md section 6): JSON header + raw TruthRecord array.
#include <cstring>
#include <filesystem>
#include <fstream>

#include "sinsid/core/hash.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::sim {
namespace {

using nlohmann::json;
constexpr char kMagic[8] = {'S', 'I', 'N', 'S', 'I', 'D', 'T', 'R'};
constexpr uint32_t kTruthVersion = 1;

json V(const Vec3& v, double s = 1.0) { return json::array({v.x() * s, v.y() * s, v.z() * s}); }

const char* kRecordFields =
    "t_ns:int64 ns | lat_rad lon_rad h_m | v_enu_mps[3] | q_n_b[w,x,y,z] | heading_rad pitch_rad roll_rad | "
    "gyro_gm_radps[3] | accel_gm_mps2[3] | gyro_bias_radps[3] (total) | accel_bias_mps2[3] (total) | "
    "temperature_degC; little-endian, 216 bytes per record";

json HeaderJson(const Truth& t) {
  json faults = json::array();
  for (const FaultEvent& f : t.faults) {
    faults.push_back({{"type", FaultKindName(f.kind)},
                      {"sensor", f.sensor == SensorKind::kGyro ? "gyro" : "accel"},
                      {"axis", std::string(1, static_cast<char>('x' + f.axis))},
                      {"t_start_ns", f.t_start_ns},
                      {"t_end_ns", f.t_end_ns},
                      {"samples", f.samples}});
  }
  json outages = json::array();
  for (const TimeWindow& w : t.gnss_outages) outages.push_back({{"start_s", w.start_s}, {"end_s", w.end_s}});
  return {{"format", "sinsid-truth"},
          {"version", kTruthVersion},
          {"rate_hz", t.rate_hz},
          {"seed", t.seed},
          {"record_layout", kRecordFields},
          {"gyro_turn_on_bias_radps", V(t.gyro_turn_on_bias_radps)},
          {"gyro_turn_on_bias_deg_per_h", V(t.gyro_turn_on_bias_radps, 1.0 / kDegPerHToRadPerS)},
          {"accel_turn_on_bias_mps2", V(t.accel_turn_on_bias_mps2)},
          {"accel_turn_on_bias_ug", V(t.accel_turn_on_bias_mps2, 1.0 / kUgToMps2)},
          {"faults", faults},
          {"gnss_outages", outages},
          {"gnss_outlier_t_ns", t.gnss_outlier_t_ns},
          {"scenario", t.scenario_resolved}};
}

Status CheckTarget(const std::string& path, bool overwrite) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !overwrite)
    return IoError(path, "exists; refusing to overwrite (use --force)");
  return {};
}

}  // namespace

Status WriteTruth(const Truth& truth, const std::string& path, bool overwrite) {
  if (Status s = CheckTarget(path, overwrite); !s) return s;
  const std::string header = HeaderJson(truth).dump();
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return IoError(path, "cannot open for writing");
    const uint32_t version = kTruthVersion;
    const uint32_t hbytes = static_cast<uint32_t>(header.size());
    const uint64_t count = truth.records.size();
    const size_t payload = truth.records.size() * sizeof(TruthRecord);
    out.write(kMagic, 8);
    out.write(reinterpret_cast<const char*>(&version), 4);
    out.write(reinterpret_cast<const char*>(&hbytes), 4);
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.write(reinterpret_cast<const char*>(&count), 8);
    out.write(reinterpret_cast<const char*>(truth.records.data()), static_cast<std::streamsize>(payload));
    const std::string digest = Sha256Hex(truth.records.data(), payload);
    out.write(digest.data(), static_cast<std::streamsize>(digest.size()));
    if (!out) return IoError(path, "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return IoError(path, "cannot rename temporary file: " + ec.message());
  return {};
}

Expected<Truth> ReadTruth(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path, "cannot open truth file");
  char magic[8];
  uint32_t version = 0, hbytes = 0;
  in.read(magic, 8);
  in.read(reinterpret_cast<char*>(&version), 4);
  in.read(reinterpret_cast<char*>(&hbytes), 4);
  if (!in || std::memcmp(magic, kMagic, 8) != 0) return BadInput(path, 0, "magic", "not a sinsid truth file");
  if (version != kTruthVersion) return BadInput(path, 0, "version", "unsupported version " + std::to_string(version));
  if (hbytes > (64u << 20)) return BadInput(path, 0, "header", "header too large");
  std::string header(hbytes, '\0');
  in.read(header.data(), hbytes);
  uint64_t count = 0;
  in.read(reinterpret_cast<char*>(&count), 8);
  if (!in) return BadInput(path, 0, "header", "truncated");
  const auto file_size = std::filesystem::file_size(path);
  const uint64_t expected = 8 + 4 + 4 + uint64_t{hbytes} + 8 + count * sizeof(TruthRecord) + 64;
  if (count > file_size / sizeof(TruthRecord) || expected != file_size)
    return BadInput(path, 0, "records", "file size does not match the record count " + std::to_string(count));
  Truth t;
  t.records.resize(count);
  in.read(reinterpret_cast<char*>(t.records.data()), static_cast<std::streamsize>(count * sizeof(TruthRecord)));
  std::string digest(64, '\0');
  in.read(digest.data(), 64);
  if (!in) return BadInput(path, 0, "records", "truncated");
  if (digest != Sha256Hex(t.records.data(), t.records.size() * sizeof(TruthRecord)))
    return BadInput(path, 0, "records", "SHA-256 mismatch (corrupt file)");
  json h;
  try {
    h = json::parse(header);
    t.rate_hz = h.at("rate_hz").get<double>();
    t.seed = h.at("seed").get<uint64_t>();
    for (int i = 0; i < 3; ++i) {
      t.gyro_turn_on_bias_radps[i] = h.at("gyro_turn_on_bias_radps").at(i).get<double>();
      t.accel_turn_on_bias_mps2[i] = h.at("accel_turn_on_bias_mps2").at(i).get<double>();
    }
    for (const json& f : h.at("faults")) {
      FaultEvent e;
      const std::string type = f.at("type").get<std::string>();
      e.kind = type == "spike" ? FaultKind::kSpike
               : type == "stuck" ? FaultKind::kStuck
               : type == "dropout" ? FaultKind::kDropout
                                   : FaultKind::kSaturation;
      e.sensor = f.at("sensor").get<std::string>() == "gyro" ? SensorKind::kGyro : SensorKind::kAccel;
      e.axis = f.at("axis").get<std::string>()[0] - 'x';
      e.t_start_ns = f.at("t_start_ns").get<TimeNs>();
      e.t_end_ns = f.at("t_end_ns").get<TimeNs>();
      e.samples = f.at("samples").get<int64_t>();
      t.faults.push_back(e);
    }
    for (const json& w : h.at("gnss_outages")) t.gnss_outages.push_back({w.at("start_s"), w.at("end_s")});
    t.gnss_outlier_t_ns = h.at("gnss_outlier_t_ns").get<std::vector<TimeNs>>();
    t.scenario_resolved = h.at("scenario");
  } catch (const json::exception& e) {
    return BadInput(path, 0, "header", std::string("bad header JSON: ") + e.what());
  }
  return t;
}

Status WriteTruthCsv(const Truth& truth, const std::string& path, bool overwrite) {
  if (Status s = CheckTarget(path, overwrite); !s) return s;
  std::ofstream out(path, std::ios::trunc);
  if (!out) return IoError(path, "cannot open for writing");
  out << "t_s,lat_deg,lon_deg,h_m,v_e_mps,v_n_mps,v_u_mps,q_w,q_x,q_y,q_z,heading_deg,pitch_deg,roll_deg,"
         "gyro_gm_x_deg_per_h,gyro_gm_y_deg_per_h,gyro_gm_z_deg_per_h,accel_gm_x_ug,accel_gm_y_ug,accel_gm_z_ug,"
         "gyro_bias_x_deg_per_h,gyro_bias_y_deg_per_h,gyro_bias_z_deg_per_h,accel_bias_x_ug,accel_bias_y_ug,"
         "accel_bias_z_ug,temperature_degC\n";
  char buf[1024];
  for (const TruthRecord& r : truth.records) {
    const double g = 1.0 / kDegPerHToRadPerS, a = 1.0 / kUgToMps2;
    std::snprintf(buf, sizeof buf,
                  "%.9f,%.12f,%.12f,%.6f,%.6f,%.6f,%.6f,%.12f,%.12f,%.12f,%.12f,%.8f,%.8f,%.8f,"
                  "%.6f,%.6f,%.6f,%.4f,%.4f,%.4f,%.6f,%.6f,%.6f,%.4f,%.4f,%.4f,%.4f\n",
                  NsToS(r.t_ns), r.lat_rad * kRadToDeg, r.lon_rad * kRadToDeg, r.h_m, r.v_enu_mps[0], r.v_enu_mps[1],
                  r.v_enu_mps[2], r.q_n_b[0], r.q_n_b[1], r.q_n_b[2], r.q_n_b[3], r.heading_rad * kRadToDeg,
                  r.pitch_rad * kRadToDeg, r.roll_rad * kRadToDeg, r.gyro_gm_radps[0] * g, r.gyro_gm_radps[1] * g,
                  r.gyro_gm_radps[2] * g, r.accel_gm_mps2[0] * a, r.accel_gm_mps2[1] * a, r.accel_gm_mps2[2] * a,
                  r.gyro_bias_radps[0] * g, r.gyro_bias_radps[1] * g, r.gyro_bias_radps[2] * g,
                  r.accel_bias_mps2[0] * a, r.accel_bias_mps2[1] * a, r.accel_bias_mps2[2] * a, r.temperature_degC);
    out << buf;
  }
  if (!out) return IoError(path, "write failed");
  return {};
}

}  // namespace sinsid::sim
