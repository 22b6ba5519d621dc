// sinsid report RUN_DIR [-o FILE.html] [--drive DRIVE.sdrv] [--truth T] [--force]
// One self-contained HTML report of a run output folder (docs/report.md).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>

#include "commands.hpp"
#include "sinsid/report/report.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::cli {

void Register_report(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("report", "Write a self-contained HTML report (figures, summary table) of a run folder");
  struct Args {
    std::string run_dir, out, drive, truth, web_dir;
    bool force = false, no_raw = false;
  };
  auto a = std::make_shared<Args>();
  sub->add_option("RUN_DIR", a->run_dir, "output folder of `sinsid replay`")->required();
  sub->add_option("-o,--output", a->out, "HTML file (default RUN_DIR/report.html)");
  sub->add_option("--drive", a->drive,
                  "the drive the run was made from (.sdrv): adds GNSS fixes, GNSS velocities, dS over time and the "
                  "raw-rate signals; checked against summary.json");
  sub->add_option("--truth", a->truth, "simulator truth file: adds truth curves");
  sub->add_option("--web-dir", a->web_dir, "front-end folder (report.js, node_modules/uplot); default $SINSID_WEB_DIR or the source tree's web/");
  sub->add_flag("--no-raw", a->no_raw, "leave out the raw-rate signals (Figs. 8-9)");
  sub->add_flag("--force", a->force, "replace an existing HTML file");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      const auto t0 = std::chrono::steady_clock::now();
      report::ReportOptions opt;
      opt.drive_path = a->drive;
      opt.web_dir = a->web_dir;
      opt.overwrite = a->force;
      opt.raw_signals = !a->no_raw;
      opt.tool_version = SINSID_VERSION;
      report::TruthSeries truth;
      if (!a->truth.empty()) {
        auto t = sim::ReadTruth(a->truth);
        if (!t) return Fail(t.error());
        // Display resolution: at most ~10 Hz of truth.
        const size_t k = std::max<size_t>(1, static_cast<size_t>(t->rate_hz / 10.0));
        for (size_t i = 0; i < t->records.size(); i += k) {
          const auto& r = t->records[i];
          truth.t_s.push_back(NsToS(r.t_ns));
          truth.position.push_back({r.lat_rad, r.lon_rad, r.h_m});
          truth.v_enu_mps.emplace_back(r.v_enu_mps[0], r.v_enu_mps[1], r.v_enu_mps[2]);
          truth.euler_deg.emplace_back(r.heading_rad * kRadToDeg, r.pitch_rad * kRadToDeg, r.roll_rad * kRadToDeg);
          Vec3 g, f;
          for (int j = 0; j < 3; ++j) {
            g[j] = (t->gyro_turn_on_bias_radps[j] + r.gyro_gm_radps[j]) / kDegPerHToRadPerS;
            f[j] = (t->accel_turn_on_bias_mps2[j] + r.accel_gm_mps2[j]) / kUgToMps2;
          }
          truth.gyro_drift_deg_per_h.push_back(g);
          truth.accel_bias_ug.push_back(f);
        }
        opt.truth = &truth;
      }
      const std::string out = a->out.empty() ? (std::filesystem::path(a->run_dir) / "report.html").string() : a->out;
      report::ReportInfo info;
      if (Status s = report::WriteReport(a->run_dir, out, opt, &info); !s) return Fail(s.error());
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::cerr << "report: " << info.figures << " figures, " << info.html_bytes / 1e6 << " MB, " << wall << " s -> "
                << out << "\n";
      for (const auto& o : info.omitted) std::cerr << "  not shown: " << o << "\n";
      return 0;
    };
  });
}

}  // namespace sinsid::cli
