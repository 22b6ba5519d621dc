// sinsid report RUN_DIR [-o FILE.html] [--drive DRIVE.sdrv] [--truth T] [--force]
// One self-contained HTML report of a run output folder: replay, identify or
// allan (docs/report.md).
#include <filesystem>

#include "commands.hpp"
#include "report_cli.hpp"

namespace sinsid::cli {

void Register_report(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("report", "Write a self-contained HTML report (figures, summary table) of a run folder");
  struct Args {
    std::string run_dir, out, drive, truth, web_dir;
    bool force = false, no_raw = false;
  };
  auto a = std::make_shared<Args>();
  sub->add_option("RUN_DIR", a->run_dir, "output folder of `sinsid replay`, `sinsid identify` or `sinsid allan`")->required();
  sub->add_option("-o,--output", a->out, "HTML file (default RUN_DIR/report.html)");
  sub->add_option("--drive", a->drive,
                  "replay folders: the drive the run was made from (.sdrv): adds GNSS fixes, GNSS velocities, dS over "
                  "time and the raw-rate signals; checked against summary.json");
  sub->add_option("--truth", a->truth, "replay folders: simulator truth file: adds truth curves");
  sub->add_option("--web-dir", a->web_dir, "front-end folder (report.js, node_modules/uplot); default $SINSID_WEB_DIR or the source tree's web/");
  sub->add_flag("--no-raw", a->no_raw, "leave out the raw-rate signals (Figs. 8-9)");
  sub->add_flag("--force", a->force, "replace an existing HTML file");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      report::ReportOptions opt = BaseReportOptions();
      opt.drive_path = a->drive;
      opt.web_dir = a->web_dir;
      opt.overwrite = a->force;
      opt.raw_signals = !a->no_raw;
      report::TruthSeries truth;
      if (!a->truth.empty()) {
        auto t = LoadTruthSeries(a->truth);
        if (!t) return Fail(t.error());
        truth = std::move(*t);
        opt.truth = &truth;
      }
      const std::string out = a->out.empty() ? (std::filesystem::path(a->run_dir) / "report.html").string() : a->out;
      if (Status s = WriteRunReport(a->run_dir, out, opt); !s) return Fail(s.error());
      return 0;
    };
  });
}

}  // namespace sinsid::cli
