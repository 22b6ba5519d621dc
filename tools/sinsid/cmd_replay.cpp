// sinsid replay DRIVE [--config FILE] [--outage START_S:LENGTH_S]...
//               [--outage-every PERIOD_S:LENGTH_S] [--truth T] [--smooth] -o DIR [--force] [--report]
// T: our simulator's truth file, or a gnss-ins-sim output folder.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "sinsid/replay/reference_loader.hpp"
#include "report_cli.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/replay/reference.hpp"
#include "sinsid/replay/replay.hpp"

namespace sinsid::cli {
namespace {

bool ParsePair(const std::string& s, double* a, double* b) {
  const auto p = s.find(':');
  if (p == std::string::npos) return false;
  try {
    size_t n1 = 0, n2 = 0;
    *a = std::stod(s.substr(0, p), &n1);
    *b = std::stod(s.substr(p + 1), &n2);
    return n1 == p && n2 == s.size() - p - 1;
  } catch (...) {
    return false;
  }
}

}  // namespace

void Register_replay(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("replay", "Replay a drive through primary processing, alignment, mechanization and the Kalman filter");
  struct Args {
    std::string drive, config, out, preset;
    std::vector<std::string> outages;
    std::string every;
    std::string truth;
    bool force = false, report = false, smooth = false;
  };
  auto a = std::make_shared<Args>();
  sub->add_option("DRIVE", a->drive, "binary drive (.sdrv)")->required();
  sub->add_option("--config", a->config, "replay config JSON (see schemas/replay-config.schema.json)");
  sub->add_option("--preset", a->preset, "IMU grade preset navigation | tactical | mems (noise model, alignment "
                  "method; the config's keys override it; docs/replay.md)");
  sub->add_option("--outage", a->outages, "programmed GNSS outage START_S:LENGTH_S (repeatable)");
  sub->add_option("--outage-every", a->every, "periodic outages PERIOD_S:LENGTH_S after navigation starts");
  sub->add_option("-o,--output", a->out, "output folder")->required();
  sub->add_option("--truth", a->truth, "truth: a simulator truth file (sinsid simulate --truth) or a gnss-ins-sim output folder "
                  "(truth/ref_pos, ref_vel, ref_att_quat); adds INS-minus-truth scores (does not affect the solution)");
  sub->add_flag("--smooth", a->smooth, "also write DIR/nav_smoothed.csv: the Rauch-Tung-Striebel smoothed solution "
                "(config output.smoothed)");
  sub->add_flag("--force", a->force, "replace existing output files");
  sub->add_flag("--report", a->report, "also write DIR/report.html (as `sinsid report DIR --drive DRIVE [--truth T]`)");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      const auto t0 = std::chrono::steady_clock::now();
      if (a->report) {
        if (Status s = CheckRunReportWritable(a->out, a->force); !s) return Fail(s.error());
      }
      io::LoadOptions load;
      load.check_threads = 2;  // the same checks, on both cores
      auto d = io::ReadDriveFile(a->drive, load);
      if (!d) return Fail(d.error());
      replay::ReplayConfig cfg;
      nlohmann::json j = nlohmann::json::object();
      if (!a->config.empty()) {
        std::ifstream in(a->config);
        if (!in) return Fail(IoError(a->config, "cannot open config"));
        j = nlohmann::json::parse(in, nullptr, false);
        if (j.is_discarded()) return Fail(BadInput(a->config, 0, "", "not valid JSON"));
      }
      if (Status s = ResolvePresetCli(a->preset, a->config, {&d->meta}, &j); !s) return Fail(s.error());
      if (!j.empty()) {
        // A calibration.json written by `sinsid identify` wraps the config.
        auto c = replay::ReplayConfigFromJson(j, a->config.empty() ? "--preset" : a->config);
        if (!c) return Fail(c.error());
        cfg = *c;
      }
      for (const auto& o : a->outages) {
        replay::OutageWindow w;
        if (!ParsePair(o, &w.start_s, &w.length_s) || w.length_s <= 0) {
          return Fail(Error{ErrorCode::kBadUsage, "--outage", 0, o, "expected START_S:LENGTH_S with LENGTH_S > 0"});
        }
        cfg.outages.push_back(w);
      }
      if (!a->every.empty() && !ParsePair(a->every, &cfg.outage_every_period_s, &cfg.outage_every_length_s)) {
        return Fail(Error{ErrorCode::kBadUsage, "--outage-every", 0, a->every, "expected PERIOD_S:LENGTH_S"});
      }
      if (a->smooth) cfg.output_smoothed = true;
      std::string why;
      if (!cfg.IsValid(&why)) return Fail(Error{ErrorCode::kBadUsage, "config", 0, "", why});
      replay::ReferenceTrajectory ref;
      sim::Truth sim_truth;  // kept for the report curves (simulator truth files only)
      if (!a->truth.empty()) {
        auto t = replay::LoadReference(a->truth, a->report ? &sim_truth : nullptr);
        if (!t) return Fail(t.error());
        ref = std::move(*t);
      }
      // One replay: primary processing on the second core (same result).
      auto r = replay::Replay(*d, cfg, a->truth.empty() ? nullptr : &ref, replay::ReplayExecution{.primary_thread = true});
      if (!r) return Fail(r.error());
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (Status s = replay::WriteReplayOutputs(*r, cfg, *d, a->out, a->force, wall); !s) return Fail(s.error());
      std::cerr << "replay: " << r->nav_epochs << " navigation epochs, " << r->outages.size() << " outages";
      if (!r->outages.empty()) std::cerr << ", outage dS rms " << r->outage_ds_rms_m << " m, max " << r->outage_ds_max_m << " m";
      if (r->truth_outage_ds_rms_m >= 0) {
        std::cerr << " (vs truth: rms " << r->truth_outage_ds_rms_m << " m, max " << r->truth_outage_ds_max_m << " m)";
      }
      if (r->truth_smoothed_outage_max_m >= 0) {
        std::cerr << ", smoothed vs truth: max in outages " << r->truth_smoothed_outage_max_m << " m";
      }
      std::cerr << ", " << wall << " s -> " << a->out << "\n";
      // Which alignment ran and why; the IMU rate the decimation used.
      std::fprintf(stderr, "  alignment %s at %.3f s (%s); heading %.3f +- %.3g deg\n",
                   r->alignment.method.c_str(), r->alignment.navigation_start_s, r->alignment.method_reason.c_str(),
                   r->alignment.heading_deg, r->alignment.heading_sigma_deg);
      std::fprintf(stderr, "  imu rate measured %.6g Hz, nominal %.6g Hz, every %d -> nav %.6g Hz\n",
                   r->imu_rate.measured_hz, r->imu_rate.nominal_hz, r->imu_rate.decimation, r->imu_rate.nav_rate_hz);
      if (a->report) {
        // The drive just replayed (GNSS and raw-rate figures); truth curves from
        // a simulator truth file (a gnss-ins-sim folder has no sensor errors).
        report::ReportOptions opt = BaseReportOptions();
        opt.drive = &*d;
        opt.overwrite = true;  // checked above: absent, or --force
        report::TruthSeries truth;
        if (!sim_truth.records.empty()) {
          truth = TruthSeriesFromTruth(sim_truth);
          opt.truth = &truth;
        }
        if (Status s = WriteRunReport(a->out, RunReportPath(a->out), opt); !s) return Fail(s.error());
      }
      return 0;
    };
  });
}

}  // namespace sinsid::cli
