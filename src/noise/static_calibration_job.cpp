// One static calibration job, see include/sinsid/noise/static_calibration_job.hpp.
#include "sinsid/noise/static_calibration_job.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <utility>

#include "sinsid/noise/static_record.hpp"

namespace sinsid::noise {
namespace {

namespace fs = std::filesystem;

// Library option -> the flag of calibrate-static that sets it (errors and the
// report name the flag to fix).
const std::pair<const char*, const char*> kOptionFlags[] = {{"gyro_raw.counts_per_si", "--gyro-counts-per-si"},
                                                            {"acc_raw.counts_per_si", "--acc-counts-per-si"},
                                                            {"offset_counts", "--offset-counts"},
                                                            {"gravity_mps2", "--gravity"}};

// "[gyro_raw.counts_per_si]" -> "[--gyro-counts-per-si]" in a library message.
std::string WithFlags(std::string m) {
  for (auto [o, f] : kOptionFlags)
    for (size_t p; (p = m.find("[" + std::string(o) + "]")) != std::string::npos;)
      m.replace(p, std::string(o).size() + 2, "[" + std::string(f) + "]");
  return m;
}

/// A small text output file; an existing file only with `force` (the
/// messages of the CLI's WriteText).
Status WriteCalibrationFile(const fs::path& p, const std::string& text, bool force) {
  if (fs::exists(p) && !force) return IoError(p.string(), "exists (use --force to overwrite)");
  std::ofstream f(p);
  if (!f || !(f << text)) return IoError(p.string(), "cannot write");
  return {};
}

}  // namespace

std::string StaticCalibrationFlagOf(const std::string& option) {
  for (auto [o, f] : kOptionFlags)
    if (option == o) return f;
  return option;
}

Expected<StaticCalibrationRequest> StaticCalibrationRequestFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) return BadInput(where, 0, "", "calibrate-static request must be a JSON object");
  StaticCalibrationRequest r;
  auto bad = [&](const std::string& k, const std::string& m) { return BadInput(where, 0, k, m); };
  for (const auto& [k, v] : j.items()) {
    auto str = [&](std::string* out) -> Status {
      if (!v.is_string()) return bad(k, "expected a string");
      *out = v.get<std::string>();
      return {};
    };
    auto num = [&](double* out) -> Status {
      if (!v.is_number()) return bad(k, "expected a number");
      *out = v.get<double>();
      return {};
    };
    auto flag = [&](bool* out) -> Status {
      if (!v.is_boolean()) return bad(k, "expected true or false");
      *out = v.get<bool>();
      return {};
    };
    Status s;
    if (k == "acc") s = str(&r.acc);
    else if (k == "gyro") s = str(&r.gyro);
    else if (k == "output") s = str(&r.output);
    else if (k == "gravity") s = num(&r.gravity);
    else if (k == "init-static-s") s = num(&r.init_static_s);
    else if (k == "offset-counts") s = num(&r.offset_counts);
    else if (k == "acc-counts-per-si") s = num(&r.acc_counts_per_si);
    else if (k == "gyro-counts-per-si") s = num(&r.gyro_counts_per_si);
    else if (k == "gyro-cost") s = str(&r.gyro_cost);
    else if (k == "acc-samples") s = str(&r.acc_samples);
    else if (k == "rescale-counts") s = flag(&r.rescale_counts);
    else if (k == "allow-implausible") s = flag(&r.allow_implausible);
    else if (k == "force") s = flag(&r.force);
    else return bad(k, "unknown key (the names of sinsid calibrate-static's flags without --)");
    if (!s) return s.error();
  }
  return r;
}

nlohmann::json ToJson(const StaticCalibrationRequest& r) {
  return {{"acc", r.acc},
          {"gyro", r.gyro},
          {"output", r.output},
          {"gravity", r.gravity},
          {"init-static-s", r.init_static_s},
          {"offset-counts", r.offset_counts},
          {"acc-counts-per-si", r.acc_counts_per_si},
          {"gyro-counts-per-si", r.gyro_counts_per_si},
          {"gyro-cost", r.gyro_cost},
          {"acc-samples", r.acc_samples},
          {"rescale-counts", r.rescale_counts},
          {"allow-implausible", r.allow_implausible},
          {"force", r.force}};
}

Expected<MultiPosResult> RunStaticCalibrationJob(const StaticCalibrationRequest& a,
                                                 const std::function<void(const std::string&)>& finding) {
  if (a.acc.empty()) return Error{ErrorCode::kBadUsage, "calibrate-static", 0, "--acc", "accelerometer file is required"};
  if (a.gyro.empty()) return Error{ErrorCode::kBadUsage, "calibrate-static", 0, "--gyro", "gyro file is required"};
  if (a.output.empty()) return Error{ErrorCode::kBadUsage, "calibrate-static", 0, "--out", "output folder is required"};
  auto acc = ReadImuTkTriad(a.acc);
  if (!acc) return acc.error();
  auto gyr = ReadImuTkTriad(a.gyro);
  if (!gyr) return gyr.error();
  MultiPosOptions o;
  if (a.gyro_cost == "imu_tk") o.gyro_cost = GyroCostDefinition::kImuTk;
  else if (a.gyro_cost == "windows") o.gyro_cost = GyroCostDefinition::kSelectedWindows;
  else return Error{ErrorCode::kBadUsage, "", 0, "--gyro-cost", "expected imu_tk or windows, got '" + a.gyro_cost + "'"};
  if (a.acc_samples == "first") o.acc_selection = PoseSampleSelection::kFirst;
  else if (a.acc_samples == "centred") o.acc_selection = PoseSampleSelection::kCentred;
  else return Error{ErrorCode::kBadUsage, "", 0, "--acc-samples", "expected first or centred, got '" + a.acc_samples + "'"};
  o.gravity_mps2 = a.gravity;
  o.init_static_duration_s = a.init_static_s;
  o.rescale_counts = a.rescale_counts;
  o.acc_raw.offset_counts = o.gyro_raw.offset_counts = Vec3::Constant(a.offset_counts);
  o.acc_raw.counts_per_si = Vec3::Constant(a.acc_counts_per_si);  // 0: ellipsoid start
  o.gyro_raw.counts_per_si = Vec3::Constant(a.gyro_counts_per_si);
  o.fail_on_implausible = !a.allow_implausible;
  auto r = CalibrateMultiPosition(*acc, *gyr, o);
  if (!r) {
    Error e = r.error();
    if (e.message.starts_with("implausible calibration")) {
      e.field = StaticCalibrationFlagOf(e.field);
      e.message = WithFlags(e.message) + " (--allow-implausible writes the result anyway)";
    }
    return e;
  }
  nlohmann::json plaus = nlohmann::json::array();
  for (const PlausibilityFinding& f : r->plausibility) {
    nlohmann::json j = ToJson(f);
    j["flag"] = StaticCalibrationFlagOf(f.option);
    plaus.push_back(j);
    if (finding) finding(std::string(ToString(f.severity)) + ": " + f.message + " [" + StaticCalibrationFlagOf(f.option) + "]");
  }
  std::error_code ec;
  fs::create_directories(a.output, ec);
  if (ec) return IoError(a.output, "cannot create the output folder: " + ec.message());
  if (Status st = WriteCalibrationFile(fs::path(a.output) / "calibration.json", CalibrationFileJson(*r).dump(1), a.force);
      !st) {
    return st.error();
  }
  nlohmann::json rep = {{"format", "sinsid-calibrate-static"}, {"version", 1}, {"acc_file", a.acc}, {"gyro_file", a.gyro},
                        {"gravity_mps2", a.gravity}, {"threshold_multiplier", r->threshold_multiplier},
                        {"acc_cost_mps2_sq", r->acc_cost}, {"gyro_cost", r->gyro_cost},
                        {"gyro_cost_definition", a.gyro_cost}, {"acc_samples", a.acc_samples},
                        {"n_poses", r->selected.size()},
                        {"imu_tk_equivalent", {{"accel", ToJson(r->acc_imutk)}, {"gyro", ToJson(r->gyro_imutk)}}},
                        {"plausibility", plaus}, {"notes", r->notes}};
  for (auto [m, c] : r->cost_per_multiplier) rep["cost_per_multiplier"].push_back({m, c});
  if (Status st = WriteCalibrationFile(fs::path(a.output) / "calibration_report.json", rep.dump(1), a.force); !st) {
    return st.error();
  }
  std::string csv = "pose,t_begin_s,t_end_s,mean_ax_mps2,mean_ay_mps2,mean_az_mps2,acc_rms_mps2,gyro_rx,gyro_ry,gyro_rz\n";
  for (size_t i = 0; i < r->poses.size(); ++i) {
    const auto& p = r->poses[i];
    char line[400];
    std::snprintf(line, sizeof line, "%zu,%.6f,%.6f,%.6f,%.6f,%.6f,%.6g,%.6g,%.6g,%.6g\n", i, p.t_begin_s, p.t_end_s,
                  p.mean_acc_mps2.x(), p.mean_acc_mps2.y(), p.mean_acc_mps2.z(), p.acc_rms_mps2, p.gyro_residual.x(),
                  p.gyro_residual.y(), p.gyro_residual.z());
    csv += line;
  }
  if (Status st = WriteCalibrationFile(fs::path(a.output) / "static_poses.csv", csv, a.force); !st) return st.error();
  return r;
}

}  // namespace sinsid::noise
