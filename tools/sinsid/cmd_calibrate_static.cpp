// sinsid calibrate-static --acc ACC --gyro GYRO -o DIR: multi-position static
// calibration (Tedaldi et al. 2014 / imu_tk) of imu_tk-format `t x y z` files.
#include <filesystem>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "sinsid/noise/multipos_calibration.hpp"

namespace sinsid::cli {
namespace {

struct CalArgs {
  std::string acc, gyro, out_dir, gyro_cost = "imu_tk", acc_samples = "first";
  double gravity = 9.81744, init_s = 50.0, offset = 0.0, gyro_cps = 1.0, acc_cps = 0.0;
  bool raw_counts = false, force = false, rescale = false, allow_implausible = false;
};

// Library option -> the flag of this command that sets it (errors and the
// report name the flag to fix).
const std::pair<const char*, const char*> kOptionFlags[] = {{"gyro_raw.counts_per_si", "--gyro-counts-per-si"},
                                                            {"acc_raw.counts_per_si", "--acc-counts-per-si"},
                                                            {"offset_counts", "--offset-counts"},
                                                            {"gravity_mps2", "--gravity"}};

std::string FlagOf(const std::string& option) {
  for (auto [o, f] : kOptionFlags)
    if (option == o) return f;
  return option;
}

// "[gyro_raw.counts_per_si]" -> "[--gyro-counts-per-si]" in a library message.
std::string WithFlags(std::string m) {
  for (auto [o, f] : kOptionFlags)
    for (size_t p; (p = m.find("[" + std::string(o) + "]")) != std::string::npos;)
      m.replace(p, std::string(o).size() + 2, "[" + std::string(f) + "]");
  return m;
}

int Run(const CalArgs& a) {
  namespace fs = std::filesystem;
  using namespace noise;
  auto acc = ReadImuTkTriad(a.acc);
  if (!acc) return Fail(acc.error());
  auto gyr = ReadImuTkTriad(a.gyro);
  if (!gyr) return Fail(gyr.error());
  MultiPosOptions o;
  if (a.gyro_cost == "imu_tk") o.gyro_cost = GyroCostDefinition::kImuTk;
  else if (a.gyro_cost == "windows") o.gyro_cost = GyroCostDefinition::kSelectedWindows;
  else return Fail(Error{ErrorCode::kBadUsage, "", 0, "--gyro-cost", "expected imu_tk or windows, got '" + a.gyro_cost + "'"});
  if (a.acc_samples == "first") o.acc_selection = PoseSampleSelection::kFirst;
  else if (a.acc_samples == "centred") o.acc_selection = PoseSampleSelection::kCentred;
  else return Fail(Error{ErrorCode::kBadUsage, "", 0, "--acc-samples", "expected first or centred, got '" + a.acc_samples + "'"});
  o.gravity_mps2 = a.gravity;
  o.init_static_duration_s = a.init_s;
  o.rescale_counts = a.rescale;
  o.acc_raw.offset_counts = o.gyro_raw.offset_counts = Vec3::Constant(a.offset);
  o.acc_raw.counts_per_si = Vec3::Constant(a.acc_cps);  // 0: ellipsoid start
  o.gyro_raw.counts_per_si = Vec3::Constant(a.gyro_cps);
  o.fail_on_implausible = !a.allow_implausible;
  auto r = CalibrateMultiPosition(*acc, *gyr, o);
  if (!r) {
    Error e = r.error();
    if (e.message.starts_with("implausible calibration")) {
      e.field = FlagOf(e.field);
      e.message = WithFlags(e.message) + " (--allow-implausible writes the result anyway)";
    }
    return Fail(e);
  }
  nlohmann::json plaus = nlohmann::json::array();
  for (const PlausibilityFinding& f : r->plausibility) {
    nlohmann::json j = ToJson(f);
    j["flag"] = FlagOf(f.option);
    plaus.push_back(j);
    std::cerr << "sinsid: " << ToString(f.severity) << ": " << f.message << " [" << FlagOf(f.option) << "]\n";
  }
  fs::create_directories(a.out_dir);
  if (auto st = WriteText(fs::path(a.out_dir) / "calibration.json", CalibrationFileJson(*r).dump(1), a.force); !st)
    return Fail(st.error());
  nlohmann::json rep = {{"format", "sinsid-calibrate-static"}, {"version", 1}, {"acc_file", a.acc}, {"gyro_file", a.gyro},
                        {"gravity_mps2", a.gravity}, {"threshold_multiplier", r->threshold_multiplier},
                        {"acc_cost_mps2_sq", r->acc_cost}, {"gyro_cost", r->gyro_cost},
                        {"gyro_cost_definition", a.gyro_cost}, {"acc_samples", a.acc_samples},
                        {"n_poses", r->selected.size()},
                        {"imu_tk_equivalent", {{"accel", ToJson(r->acc_imutk)}, {"gyro", ToJson(r->gyro_imutk)}}},
                        {"plausibility", plaus}, {"notes", r->notes}};
  for (auto [m, c] : r->cost_per_multiplier) rep["cost_per_multiplier"].push_back({m, c});
  if (auto st = WriteText(fs::path(a.out_dir) / "calibration_report.json", rep.dump(1), a.force); !st) return Fail(st.error());
  std::string csv = "pose,t_begin_s,t_end_s,mean_ax_mps2,mean_ay_mps2,mean_az_mps2,acc_rms_mps2,gyro_rx,gyro_ry,gyro_rz\n";
  for (size_t i = 0; i < r->poses.size(); ++i) {
    const auto& p = r->poses[i];
    char line[400];
    std::snprintf(line, sizeof line, "%zu,%.6f,%.6f,%.6f,%.6f,%.6f,%.6g,%.6g,%.6g,%.6g\n", i, p.t_begin_s, p.t_end_s,
                  p.mean_acc_mps2.x(), p.mean_acc_mps2.y(), p.mean_acc_mps2.z(), p.acc_rms_mps2, p.gyro_residual.x(),
                  p.gyro_residual.y(), p.gyro_residual.z());
    csv += line;
  }
  if (auto st = WriteText(fs::path(a.out_dir) / "static_poses.csv", csv, a.force); !st) return Fail(st.error());
  return 0;
}

}  // namespace

void Register_calibrate_static(CLI::App& app, CommandRegistry& reg) {
  auto a = std::make_shared<CalArgs>();
  auto* c = app.add_subcommand("calibrate-static", "multi-position static calibration (imu_tk procedure)");
  c->add_option("--acc", a->acc, "accelerometer file, imu_tk ASCII 't x y z'")->required();
  c->add_option("--gyro", a->gyro, "gyro file, same time stamps")->required();
  c->add_option("-o,--out", a->out_dir, "output folder")->required();
  c->add_option("--gravity", a->gravity, "local gravity magnitude (m/s^2)");
  c->add_option("--init-static-s", a->init_s, "duration of the initial static interval (s)");
  c->add_option("--offset-counts", a->offset, "raw counts: zero offset (e.g. 32768)");
  c->add_option("--acc-counts-per-si", a->acc_cps, "counts per m/s^2 (0: estimated)");
  c->add_option("--gyro-counts-per-si", a->gyro_cps, "counts per rad/s of the gyro input (nominal start; default 1: the input is already rad/s)");
  c->add_option("--gyro-cost", a->gyro_cost,
                 "imu_tk: whole-interval gravity directions, motion-only RK4 (default); windows: selected samples, "
                 "trapezoid + exponential between them");
  c->add_option("--acc-samples", a->acc_samples, "samples per interval for the accelerometer fit: first (imu_tk) or centred");
  c->add_flag("--rescale-counts", a->rescale, "re-express with the fitted scale rounded to 3 digits");
  c->add_flag("--allow-implausible", a->allow_implausible,
              "write the result even when it fails the plausibility limits (scale factor, misalignment, bias, static "
              "rate; docs/noise.md sec. 4); the findings stay in calibration_report.json");
  c->add_flag("--force", a->force, "overwrite existing outputs");
  c->callback([a, &reg] { reg.action = [a] { return Run(*a); }; });
}

}  // namespace sinsid::cli
