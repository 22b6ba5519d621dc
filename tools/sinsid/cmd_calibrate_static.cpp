// sinsid calibrate-static --acc ACC --gyro GYRO -o DIR: multi-position static
// calibration (Tedaldi et al. 2014 / imu_tk) of imu_tk-format `t x y z` files.
#include <iostream>

#include "commands.hpp"
#include "sinsid/noise/static_calibration_job.hpp"

namespace sinsid::cli {
namespace {

int Run(const noise::StaticCalibrationRequest& a) {
  auto r = noise::RunStaticCalibrationJob(a, [](const std::string& line) { std::cerr << "sinsid: " << line << "\n"; });
  if (!r) return Fail(r.error());
  return 0;
}

}  // namespace

void Register_calibrate_static(CLI::App& app, CommandRegistry& reg) {
  auto a = std::make_shared<noise::StaticCalibrationRequest>();
  auto* c = app.add_subcommand("calibrate-static", "multi-position static calibration (imu_tk procedure)");
  c->add_option("--acc", a->acc, "accelerometer file, imu_tk ASCII 't x y z'")->required();
  c->add_option("--gyro", a->gyro, "gyro file, same time stamps")->required();
  c->add_option("-o,--out", a->output, "output folder")->required();
  c->add_option("--gravity", a->gravity, "local gravity magnitude (m/s^2)");
  c->add_option("--init-static-s", a->init_static_s, "duration of the initial static interval (s)");
  c->add_option("--offset-counts", a->offset_counts, "raw counts: zero offset (e.g. 32768)");
  c->add_option("--acc-counts-per-si", a->acc_counts_per_si, "counts per m/s^2 (0: estimated)");
  c->add_option("--gyro-counts-per-si", a->gyro_counts_per_si, "counts per rad/s of the gyro input (nominal start; default 1: the input is already rad/s)");
  c->add_option("--gyro-cost", a->gyro_cost,
                 "imu_tk: whole-interval gravity directions, motion-only RK4 (default); windows: selected samples, "
                 "trapezoid + exponential between them");
  c->add_option("--acc-samples", a->acc_samples, "samples per interval for the accelerometer fit: first (imu_tk) or centred");
  c->add_flag("--rescale-counts", a->rescale_counts, "re-express with the fitted scale rounded to 3 digits");
  c->add_flag("--allow-implausible", a->allow_implausible,
              "write the result even when it fails the plausibility limits (scale factor, misalignment, bias, static "
              "rate; docs/noise.md sec. 4); the findings stay in calibration_report.json");
  c->add_flag("--force", a->force, "overwrite existing outputs");
  c->callback([a, &reg] { reg.action = [a] { return Run(*a); }; });
}

}  // namespace sinsid::cli
