// Replay config JSON and output files.
#include <algorithm>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>
#include <thread>

#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/summary.hpp"
#include "sinsid/replay/replay.hpp"
#include "sinsid/replay/preset.hpp"

namespace sinsid::replay {
namespace {

/// Buffered CSV output: numbers with std::to_chars (fixed, precision p gives
/// the same characters as printf "%.pf": both round the exact binary value
/// to nearest; checked on 3.2 million values including exact ties), written
/// in 64-KiB blocks. printf's format parsing and locale handling were ~12 %
/// of a 100-Hz replay's wall time (perf, docs/replay.md "Profile").
/// Write errors (disk full) are reported by Close().
class CsvFile {
 public:
  Status Open(const std::filesystem::path& p) {
    path_ = p.string();
    f_ = std::fopen(path_.c_str(), "w");
    if (f_ == nullptr) return IoError(path_, "cannot write");
    buf_.reserve(kBlock + 4096);
    return {};
  }
  ~CsvFile() {
    if (f_ != nullptr) std::fclose(f_);
  }
  CsvFile& Text(std::string_view t) {
    buf_.append(t);
    return *this;
  }
  CsvFile& Fixed(double v, int precision) {
    Sep();
    char tmp[400];
    const auto r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::fixed, precision);
    buf_.append(tmp, r.ptr);
    return *this;
  }
  CsvFile& Int(long long v) {
    Sep();
    char tmp[24];
    const auto r = std::to_chars(tmp, tmp + sizeof tmp, v);
    buf_.append(tmp, r.ptr);
    return *this;
  }
  CsvFile& Field(std::string_view t) {
    Sep();
    buf_.append(t);
    return *this;
  }
  CsvFile& EndRow() {
    buf_.push_back('\n');
    first_ = true;
    if (buf_.size() >= kBlock) Flush();
    return *this;
  }
  Status Close() {
    Flush();
    const bool ok = !failed_ && std::fclose(f_) == 0;
    f_ = nullptr;
    if (!ok) return IoError(path_, "write failed (disk full?)");
    return {};
  }

 private:
  static constexpr size_t kBlock = 64 * 1024;
  void Sep() {
    if (!first_) buf_.push_back(',');
    first_ = false;
  }
  void Flush() {
    if (!buf_.empty() && std::fwrite(buf_.data(), 1, buf_.size(), f_) != buf_.size()) failed_ = true;
    buf_.clear();
  }
  std::string path_;
  std::FILE* f_ = nullptr;
  std::string buf_;
  bool first_ = true, failed_ = false;
};


Error KeyError(const std::string& where, const std::string& key, const std::string& msg) {
  return Error{ErrorCode::kBadUsage, where, 0, key, msg};
}

nlohmann::json V3(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

Expected<ReplayConfig> ReplayConfigFromJson(const nlohmann::json& j, const std::string& where) {
  ReplayConfig c;
  if (!j.is_object()) return KeyError(where, "", "config must be a JSON object");
  static const char* kKeys[] = {"preset", "calibration", "primary", "filter", "states", "mechanization", "timing",
                                "outages", "outage_every", "output", "schema", "comment",
                                "gnss_lever_arm_b_m", "identification", "alignment", "aiding"};
  for (const auto& [k, v] : j.items()) {
    if (std::find(std::begin(kKeys), std::end(kKeys), k) == std::end(kKeys)) return KeyError(where, k, "unknown key");
  }
  try {
    // The preset first: every other key overrides what it sets.
    if (j.contains("preset")) {
      const std::string name = j["preset"].get<std::string>();
      const ImuPreset* p = FindImuPreset(name);
      if (p == nullptr) return KeyError(where, "preset", "unknown preset '" + name + "' (navigation, tactical, mems)");
      ApplyImuPreset(*p, &c);
    }
    if (j.contains("calibration")) {
      auto cal = sensor::ImuCalibrationFromJson(j["calibration"], where + ": calibration");
      if (!cal) return cal.error();
      c.calibration = *cal;
    }
    if (j.contains("primary")) {
      auto p = sensor::PrimaryProcessingConfigFromJson(j["primary"], where + ": primary");
      if (!p) return p.error();
      c.primary = *p;
    }
    if (j.contains("filter")) {
      auto f = filter::EskfConfigFromJson(j["filter"], where + ": filter", c.filter);
      if (!f) return f.error();
      c.filter = *f;
    }
    if (j.contains("states")) c.states = j["states"].get<int>();
    if (j.contains("mechanization")) {
      const auto& m = j["mechanization"];
      for (const auto& [k, v] : m.items()) {
        if (k != "frame") return KeyError(where, "mechanization." + k, "unknown key");
      }
      const std::string f = m.value("frame", "enu");
      if (f != "enu" && f != "wander_azimuth") return KeyError(where, "mechanization.frame", "expected enu or wander_azimuth");
      c.wander_azimuth = f == "wander_azimuth";
    }
    if (j.contains("timing")) {
      const auto& t = j["timing"];
      for (const auto& [k, v] : t.items()) {
        if (k == "coarse_start_s") c.coarse_start_s = v.get<double>();
        else if (k == "fine_start_s") c.fine_start_s = v.get<double>();
        else if (k == "navigation_start_s") c.navigation_start_s = v.get<double>();
        else if (k == "default_coarse_s") c.default_coarse_s = v.get<double>();
        else if (k == "fine_alignment") c.fine_alignment = v.get<bool>();
        else if (k == "gnss_time_offset_s") c.gnss_time_offset_s = v.get<double>();
        else return KeyError(where, "timing." + k, "unknown key");
      }
    }
    if (j.contains("alignment")) {
      const auto& a = j["alignment"];
      if (!a.is_object()) return KeyError(where, "alignment", "expected an object");
      for (const auto& [k, v] : a.items()) {
        if (k == "method") {
          const std::string m = v.get<std::string>();
          if (m == "static") c.alignment_method = AlignmentMethod::kStatic;
          else if (m == "in_motion") c.alignment_method = AlignmentMethod::kInMotion;
          else if (m == "auto") c.alignment_method = AlignmentMethod::kAuto;
          else return KeyError(where, "alignment.method", "expected static, in_motion or auto");
        } else if (k == "min_speed_mps") c.in_motion_min_speed_mps = v.get<double>();
        else if (k == "window_s") c.in_motion_window_s = v.get<double>();
        else if (k == "sideslip_sigma_deg") c.in_motion_sideslip_sigma_rad = v.get<double>() * kDegToRad;
        else if (k == "heading_search") c.heading_search = v.get<bool>();
        else if (k == "heading_hypotheses") c.heading_hypotheses = v.get<int>();
        else if (k == "heading_search_s") c.heading_search_s = v.get<double>();
        else if (k == "heading_course_prior") c.heading_course_prior = v.get<double>();
        else if (k == "max_gyrocompass_heading_sigma_deg") c.auto_max_gyrocompass_heading_sigma_rad = v.get<double>() * kDegToRad;
        else if (k == "static_speed_mps") c.auto_static_speed_mps = v.get<double>();
        else if (k == "static_f_std_mps2") c.auto_static_f_std_mps2 = v.get<double>();
        else if (k == "static_omega_std_deg_per_s") c.auto_static_omega_std_radps = v.get<double>() * kDegToRad;
        else return KeyError(where, "alignment." + k, "unknown key");
      }
    }
    if (j.contains("aiding")) {
      for (const auto& [k, v] : j["aiding"].items()) {
        if (k == "zupt") {
          for (const auto& [kk, vv] : v.items()) {
            if (kk == "enabled") c.zupt = vv.get<bool>();
            else if (kk == "sigma_mps") c.zupt_sigma_mps = vv.get<double>();
            else if (kk == "window_s") c.zupt_window_s = vv.get<double>();
            else if (kk == "f_std_mps2") c.zupt_f_std_mps2 = vv.get<double>();
            else if (kk == "omega_std_deg_per_s") c.zupt_omega_std_radps = vv.get<double>() * kDegToRad;
            else return KeyError(where, "aiding.zupt." + kk, "unknown key");
          }
        } else if (k == "nhc") {
          for (const auto& [kk, vv] : v.items()) {
            if (kk == "enabled") c.nhc = vv.get<bool>();
            else if (kk == "sigma_mps") c.nhc_sigma_mps = vv.get<double>();
            else if (kk == "rate_hz") c.nhc_rate_hz = vv.get<double>();
            else if (kk == "min_speed_mps") c.nhc_min_speed_mps = vv.get<double>();
            else return KeyError(where, "aiding.nhc." + kk, "unknown key");
          }
        } else {
          return KeyError(where, "aiding." + k, "unknown key (zupt, nhc)");
        }
      }
    }
    if (j.contains("gnss_lever_arm_b_m")) {
      const auto& l = j["gnss_lever_arm_b_m"];
      if (!l.is_array() || l.size() != 3) return KeyError(where, "gnss_lever_arm_b_m", "expected [x, y, z] in metres, body axes");
      c.lever_arm_override = true;
      c.lever_arm_b_m = Vec3(l[0].get<double>(), l[1].get<double>(), l[2].get<double>());
    }
    // "identification" (written by sinsid identify) records where the values
    // came from; it does not change the replay.
    auto only = [&](const nlohmann::json& o, const std::string& path) -> Status {
      if (!o.is_object()) return KeyError(where, path, "expected an object {start_s|period_s, length_s}");
      for (const auto& [k, v] : o.items()) {
        if (k != "start_s" && k != "length_s" && k != "period_s") return KeyError(where, path + "." + k, "unknown key");
      }
      return {};
    };
    if (j.contains("outages")) {
      for (size_t i = 0; i < j["outages"].size(); ++i) {
        const auto& o = j["outages"][i];
        if (Status s = only(o, "outages[" + std::to_string(i) + "]"); !s) return s.error();
        c.outages.push_back({o.at("start_s").get<double>(), o.at("length_s").get<double>()});
      }
    }
    if (j.contains("outage_every")) {
      if (Status s = only(j["outage_every"], "outage_every"); !s) return s.error();
      c.outage_every_period_s = j["outage_every"].at("period_s").get<double>();
      c.outage_every_length_s = j["outage_every"].at("length_s").get<double>();
    }
    if (j.contains("output")) {
      for (const auto& [k, v] : j["output"].items()) {
        if (k == "nav_rate_hz") c.nav_output_rate_hz = v.get<double>();
        else if (k == "smoothed") c.output_smoothed = v.get<bool>();
        else return KeyError(where, "output." + k, "unknown key");
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return KeyError(where, "", std::string("bad value: ") + e.what());
  }
  std::string why;
  if (!c.IsValid(&why)) return KeyError(where, why.substr(0, why.find(':')), why);
  return c;
}

nlohmann::json ToJson(const ReplayConfig& c) {
  nlohmann::json j;
  if (!c.preset.empty()) j["preset"] = c.preset;  // recorded; every value it set is written below
  j["calibration"] = sensor::ToJson(c.calibration);
  j["primary"] = sensor::ToJson(c.primary);
  j["filter"] = filter::ToJson(c.filter);
  j["states"] = c.states;
  j["mechanization"] = {{"frame", c.wander_azimuth ? "wander_azimuth" : "enu"}};
  j["timing"] = {{"coarse_start_s", c.coarse_start_s}, {"fine_start_s", c.fine_start_s},
                 {"navigation_start_s", c.navigation_start_s}, {"default_coarse_s", c.default_coarse_s},
                 {"fine_alignment", c.fine_alignment}, {"gnss_time_offset_s", c.gnss_time_offset_s}};
  static const char* kMethods[] = {"static", "in_motion", "auto"};
  j["alignment"] = {{"method", kMethods[static_cast<int>(c.alignment_method)]},
                    {"min_speed_mps", c.in_motion_min_speed_mps},
                    {"window_s", c.in_motion_window_s},
                    {"sideslip_sigma_deg", c.in_motion_sideslip_sigma_rad * kRadToDeg},
                    {"heading_search", c.heading_search},
                    {"heading_hypotheses", c.heading_hypotheses},
                    {"heading_search_s", c.heading_search_s},
                    {"heading_course_prior", c.heading_course_prior},
                    {"max_gyrocompass_heading_sigma_deg", c.auto_max_gyrocompass_heading_sigma_rad * kRadToDeg},
                    {"static_speed_mps", c.auto_static_speed_mps},
                    {"static_f_std_mps2", c.auto_static_f_std_mps2},
                    {"static_omega_std_deg_per_s", c.auto_static_omega_std_radps * kRadToDeg}};
  j["aiding"] = {{"zupt", {{"enabled", c.zupt}, {"sigma_mps", c.zupt_sigma_mps}, {"window_s", c.zupt_window_s},
                           {"f_std_mps2", c.zupt_f_std_mps2},
                           {"omega_std_deg_per_s", c.zupt_omega_std_radps * kRadToDeg}}},
                 {"nhc", {{"enabled", c.nhc}, {"sigma_mps", c.nhc_sigma_mps}, {"rate_hz", c.nhc_rate_hz},
                          {"min_speed_mps", c.nhc_min_speed_mps}}}};
  if (c.lever_arm_override) j["gnss_lever_arm_b_m"] = V3(c.lever_arm_b_m);
  nlohmann::json o = nlohmann::json::array();
  for (const auto& w : c.outages) o.push_back({{"start_s", w.start_s}, {"length_s", w.length_s}});
  j["outages"] = o;
  j["outage_every"] = {{"period_s", c.outage_every_period_s}, {"length_s", c.outage_every_length_s}};
  j["output"] = {{"nav_rate_hz", c.nav_output_rate_hz}, {"smoothed", c.output_smoothed}};
  return j;
}

namespace {
Status WriteOtherOutputs(const ReplayResult& r, const ReplayConfig& cfg, const io::Drive& drive, const std::string& dir,
                         double wall_time_s);
}  // namespace

Status WriteReplayOutputs(const ReplayResult& r, const ReplayConfig& cfg, const io::Drive& drive,
                          const std::string& dir, bool overwrite, double wall_time_s) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return IoError(dir, "cannot create output folder: " + ec.message());
  const char* files[] = {"nav.csv", "nav_smoothed.csv", "sensor_estimates.csv", "innovations.csv", "faults.csv",
                         "summary.json", "config.resolved.json"};
  if (!overwrite) {
    for (const char* f : files) {
      if (fs::exists(fs::path(dir) / f)) {
        return Error{ErrorCode::kBadUsage, (fs::path(dir) / f).string(), 0, {}, "exists; refusing to overwrite (use --force)"};
      }
    }
  }
  // nav.csv, and nav_smoothed.csv (same columns) when the smoother ran.
  auto write_nav = [&](const char* name, const std::vector<NavRow>& rows) -> Status {
    CsvFile f;
    if (Status st = f.Open(fs::path(dir) / name); !st) return st;
    f.Text("time_s,lat_deg,lon_deg,h_m,ve_mps,vn_mps,vu_mps,heading_deg,pitch_deg,roll_deg\n");
    for (const auto& n : rows) {
      f.Fixed(n.t_s, 4).Fixed(n.lat_deg, 10).Fixed(n.lon_deg, 10).Fixed(n.h_m, 4).Fixed(n.ve_mps, 5);
      f.Fixed(n.vn_mps, 5).Fixed(n.vu_mps, 5).Fixed(n.heading_deg, 5).Fixed(n.pitch_deg, 6).Fixed(n.roll_deg, 6).EndRow();
    }
    return f.Close();
  };
  // nav.csv (and nav_smoothed.csv), about half of the writing, on a second
  // thread while this one writes the rest; the same bytes, and an error is
  // reported in the serial order (the navigation files first).
  Status nav_status;
  std::jthread nav_writer([&] {  // joined on every way out
    nav_status = write_nav("nav.csv", r.nav);
    if (nav_status && cfg.output_smoothed) nav_status = write_nav("nav_smoothed.csv", r.nav_smoothed);
  });
  const Status rest = WriteOtherOutputs(r, cfg, drive, dir, wall_time_s);
  nav_writer.join();
  if (!nav_status) return nav_status;
  return rest;
}

namespace {

Status WriteOtherOutputs(const ReplayResult& r, const ReplayConfig& cfg, const io::Drive& drive, const std::string& dir,
                         double wall_time_s) {
  namespace fs = std::filesystem;
  {
    CsvFile f;
    if (Status st = f.Open(fs::path(dir) / "sensor_estimates.csv"); !st) return st;
    f.Text("time_s,gyro_drift_x_deg_per_h,gyro_drift_y_deg_per_h,gyro_drift_z_deg_per_h,"
           "gyro_drift_sigma_x_deg_per_h,gyro_drift_sigma_y_deg_per_h,gyro_drift_sigma_z_deg_per_h,"
           "accel_bias_x_ug,accel_bias_y_ug,accel_bias_z_ug,accel_bias_sigma_x_ug,accel_bias_sigma_y_ug,accel_bias_sigma_z_ug,"
           "navigation\n");
    for (const auto& s : r.sensor_estimates) {
      f.Fixed(s.t_s, 3);
      for (int k = 0; k < 3; ++k) f.Fixed(s.gyro_drift_deg_per_h[k], 5);
      for (int k = 0; k < 3; ++k) f.Fixed(s.gyro_drift_sigma_deg_per_h[k], 5);
      for (int k = 0; k < 3; ++k) f.Fixed(s.accel_bias_ug[k], 3);
      for (int k = 0; k < 3; ++k) f.Fixed(s.accel_bias_sigma_ug[k], 3);
      f.Int(s.navigation).EndRow();
    }
    if (Status st = f.Close(); !st) return st;
  }
  {
    CsvFile f;
    if (Status st = f.Open(fs::path(dir) / "innovations.csv"); !st) return st;
    f.Text("time_s,kind,outcome,nu_e,nu_n,nu_u,z_e,z_n,z_u,d2\n");
    static const char* kOutcome[] = {"accepted", "inflated", "rejected", "skipped"};
    for (const auto& s : r.innovations) {
      f.Fixed(s.t_s, 3).Field(s.kind == 0 ? "position" : "velocity").Field(kOutcome[s.outcome]);
      for (int k = 0; k < 3; ++k) f.Fixed(s.nu[k], 5);
      for (int k = 0; k < 3; ++k) f.Fixed(s.normalized[k], 4);
      f.Fixed(s.d2, 4).EndRow();
    }
    if (Status st = f.Close(); !st) return st;
  }
  auto open = [&](const char* name) {
    return std::unique_ptr<std::FILE, int (*)(std::FILE*)>(std::fopen((fs::path(dir) / name).c_str(), "w"), &std::fclose);
  };
  {
    auto f = open("faults.csv");
    if (!f) return IoError(dir, "cannot write faults.csv");
    std::fputs("time_s,sample_index,channel,type,statistic,threshold,action,samples\n", f.get());
    for (const auto& e : r.faults) {
      std::fprintf(f.get(), "%.6f,%lld,%d,%d,%.4g,%.4g,%d,%lld\n", NsToS(e.t_ns), static_cast<long long>(e.sample_index),
                   static_cast<int>(e.channel), static_cast<int>(e.type), e.statistic, e.threshold,
                   static_cast<int>(e.action), static_cast<long long>(e.duration_samples));
    }
  }
  nlohmann::json s;
  s["schema"] = "sinsid-replay-summary/1";
  s["drive"] = {{"name", drive.meta.name}, {"content_sha256", io::DriveContentSha256(drive)},
                {"imu_records", drive.imu.records.size()}, {"gnss_epochs", drive.gnss.size()}};
  s["imu_rate"] = {{"measured_hz", r.imu_rate.measured_hz}, {"nominal_hz", r.imu_rate.nominal_hz},
                   {"decimation", r.imu_rate.decimation}, {"nav_rate_hz", r.imu_rate.nav_rate_hz},
                   {"nav_rate", r.imu_rate.auto_rate ? "auto" : "config"}};
  s["alignment"] = {{"method", r.alignment.method},
                    {"method_reason", r.alignment.method_reason},
                    {"heading_sigma_deg", r.alignment.heading_sigma_deg},
                    {"pitch_sigma_deg", r.alignment.pitch_sigma_deg},
                    {"roll_sigma_deg", r.alignment.roll_sigma_deg},
                    {"coarse_heading_deg", r.alignment.coarse_heading_deg},
                    {"coarse_pitch_deg", r.alignment.coarse_pitch_deg},
                    {"coarse_roll_deg", r.alignment.coarse_roll_deg},
                    {"heading_deg", r.alignment.heading_deg},
                    {"pitch_deg", r.alignment.pitch_deg},
                    {"roll_deg", r.alignment.roll_deg},
                    {"gyro_drift_deg_per_h", V3(r.alignment.gyro_drift_deg_per_h)},
                    {"accel_bias_ug", V3(r.alignment.accel_bias_ug)},
                    {"navigation_start_s", r.alignment.navigation_start_s}};
  if (r.alignment.heading_search.ran) {
    const auto& h = r.alignment.heading_search;
    s["alignment"]["heading_search"] = {{"held", h.held}, {"window_s", h.window_s}, {"fixes", h.fixes}, {"chosen", h.chosen},
                                        {"chosen_offset_deg", h.chosen_offset_deg}, {"offset_deg", h.offset_deg},
                                        {"posterior", h.posterior}};
  }
  if (r.alignment.has_truth) {
    s["alignment"]["truth_heading_error_arcmin"] = r.alignment.heading_error_arcmin;
    s["alignment"]["truth_pitch_error_arcsec"] = r.alignment.pitch_error_arcsec;
    s["alignment"]["truth_roll_error_arcsec"] = r.alignment.roll_error_arcsec;
  }
  nlohmann::json outs = nlohmann::json::array();
  for (const auto& o : r.outages) {
    outs.push_back({{"start_s", o.start_s}, {"length_s", o.length_s},
                    {"end_circular_error_m", o.end_circular_error_m}, {"max_circular_error_m", o.max_circular_error_m},
                    {"end_velocity_error_enu_mps", V3(o.end_velocity_error_enu_mps)}, {"gnss_epochs", o.gnss_epochs}});
    if (o.truth_end_circular_error_m >= 0) {
      outs.back()["truth_end_circular_error_m"] = o.truth_end_circular_error_m;
      outs.back()["truth_max_circular_error_m"] = o.truth_max_circular_error_m;
    }
  }
  s["outages"] = outs;
  const auto& st = r.filter_stats;
  s["filter"] = {{"states", cfg.states}, {"covariance_steps", st.covariance_steps},
                 {"updates_accepted", st.updates_accepted}, {"updates_inflated", st.updates_inflated},
                 {"updates_rejected", st.updates_rejected}, {"position_rejected", st.position_rejected},
                 {"velocity_rejected", st.velocity_rejected}, {"gate_recoveries", st.gate_recoveries},
                 {"divergence_resets", st.divergence_resets},
                 {"singular_innovations", st.singular_innovations},
                 {"zupt_updates", r.zupt_updates}, {"nhc_updates", r.nhc_updates}};
  s["metrics"] = {{"innovation_objective", r.innovation_objective},
                  {"rms_position_innovation_m", r.rms_position_innovation_m},
                  {"rms_velocity_innovation_mps", r.rms_velocity_innovation_mps},
                  {"outage_ds_rms_m", r.outage_ds_rms_m}, {"outage_ds_max_m", r.outage_ds_max_m},
                  {"nav_epochs", r.nav_epochs}};
  if (r.truth_horizontal_rms_m >= 0) {
    s["metrics"]["truth_horizontal_rms_m"] = r.truth_horizontal_rms_m;
    s["metrics"]["truth_outage_ds_rms_m"] = r.truth_outage_ds_rms_m;
    s["metrics"]["truth_outage_ds_max_m"] = r.truth_outage_ds_max_m;
  }
  if (cfg.output_smoothed) {
    s["smoother"] = {{"rows", r.nav_smoothed.size()}};
    if (r.truth_smoothed_horizontal_rms_m >= 0) s["smoother"]["truth_horizontal_rms_m"] = r.truth_smoothed_horizontal_rms_m;
    if (r.truth_smoothed_outage_max_m >= 0) s["smoother"]["truth_outage_max_m"] = r.truth_smoothed_outage_max_m;
  }
  s["faults"] = {{"logged", r.faults.size()}, {"episodes", r.fault_counts.total_episodes()}};
  s["run"] = {{"wall_time_s", wall_time_s}};  // the only field that varies between identical runs
  {
    std::ofstream f(fs::path(dir) / "summary.json");
    f << s.dump(2) << "\n";
    if (!f) return IoError(dir, "cannot write summary.json");
  }
  {
    std::ofstream f(fs::path(dir) / "config.resolved.json");
    f << ToJson(cfg).dump(2) << "\n";
    if (!f) return IoError(dir, "cannot write config.resolved.json");
  }
  return {};
}

}  // namespace
}  // namespace sinsid::replay
