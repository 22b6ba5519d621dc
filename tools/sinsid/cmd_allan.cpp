// sinsid allan INPUT... -o DIR: Allan deviation, IEEE / Gauss-Markov fits,
// autocovariance GM fit, priors for `sinsid identify` (docs/noise.md).
#include "commands.hpp"
#include "report_cli.hpp"
#include "sinsid/noise/allan_job.hpp"

namespace sinsid::cli {
namespace {

struct AllanArgs {
  noise::AllanRequest request;
  bool report = false;
};

int Run(const AllanArgs& a) {
  if (a.report) {
    if (Status s = CheckRunReportWritable(a.request.output, a.request.force); !s) return Fail(s.error());
  }
  if (Status s = noise::RunAllanJob(a.request); !s) return Fail(s.error());
  if (a.report) {
    report::ReportOptions opt = BaseReportOptions();
    opt.overwrite = true;  // checked above: absent, or --force
    if (Status s = WriteRunReport(a.request.output, RunReportPath(a.request.output), opt); !s) return Fail(s.error());
  }
  return 0;
}

}  // namespace

void Register_allan(CLI::App& app, CommandRegistry& reg) {
  auto a = std::make_shared<AllanArgs>();
  auto* c = app.add_subcommand("allan", "Allan deviation, noise-model fits and identification priors of a static record");
  c->add_option("inputs", a->request.inputs, "static record(s): .sdrv drive, raw float64 .bin, or (gzip) CSV files")->required();
  c->add_option("-o,--out", a->request.output, "output folder")->required();
  c->add_option("--format", a->request.format, "auto|sdrv|f64|csv");
  c->add_option("--rate-hz", a->request.rate_hz, "sample rate of f64/CSV records");
  c->add_option("--gyro-unit", a->request.gyro_unit, "rad_per_s|deg_per_s|deg_per_h");
  c->add_option("--accel-unit", a->request.accel_unit, "m_per_s2|g|mg|ug");
  c->add_option("--quantity", a->request.quantity, "f64 records: gyro|accel");
  c->add_option("--axis", a->request.axis, "f64 records: x|y|z");
  c->add_option("--points-per-octave", a->request.points_per_octave, "cluster-time spacing (1 = octave)");
  c->add_option("--gm-terms", a->request.gm_terms, "number of Gauss-Markov terms (1..4)");
  c->add_flag("--robust", a->request.robust, "MAD outlier screen + Huber loss");
  c->add_option("--outlier-k", a->request.outlier_k, "robust: replace samples beyond k * 1.4826 MAD");
  c->add_flag("--force", a->request.force, "overwrite existing outputs");
  c->add_flag("--report", a->report, "also write DIR/report.html (as `sinsid report DIR`)");
  c->callback([a, &reg] { reg.action = [a] { return Run(*a); }; });
}

}  // namespace sinsid::cli
