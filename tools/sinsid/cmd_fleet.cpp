// sinsid fleet identify MANIFEST.json -o DIR [--force] [--no-report] [--mpi-timeout S] [-q]
// One identification per unit (largest first), restartable; under mpirun
// every unit's replays are spread over all ranks (docs/fleet.md).
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "commands.hpp"
#include "mpi_cli.hpp"
#include "report_cli.hpp"
#include "sinsid/solvers/fleet.hpp"

namespace sinsid::cli {
namespace {

// Ctrl-C: the running unit stops and writes its best point so far; the
// batch then stops without marking that unit done (a resume redoes it).
std::atomic<bool> g_fleet_stop{false};
extern "C" void OnFleetSigint(int) {
  g_fleet_stop.store(true);
  std::signal(SIGINT, SIG_DFL);
}

std::string FleetUtcNow() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

struct FleetArgs {
  std::string manifest, out;
  bool force = false, quiet = false, no_report = false;
  double mpi_timeout_s = 600.0;
};

int RunFleet(const FleetArgs& a) {
  MpiCli mpi;
  if (Status s = mpi.Start(a.mpi_timeout_s, &g_fleet_stop); !s) return Fail(s.error());
  if (a.out.empty()) {
    mpi.Forget();
    return mpi.worker() ? 0 : Fail(Error{ErrorCode::kBadUsage, "fleet identify", 0, "--output", "output folder is required"});
  }
  // Every rank reads the same manifest: the same units, requests and order.
  auto m = solvers::ReadFleetManifest(a.manifest, a.out);
  if (!m) {
    mpi.Forget();
    return mpi.worker() ? 0 : Fail(m.error());
  }
  if (mpi.worker()) {
    for (int v; (v = mpi.ReceiveControl()) >= 0;) {
      if (static_cast<size_t>(v) >= m->units.size()) continue;
      solvers::IdentifyRequest q = m->units[static_cast<size_t>(v)].request;
      q.force = true;  // as on rank 0
      mpi.RunWorker(q);
    }
    return 0;
  }
  // Rank 0 from here on; the others wait for a unit index or -1.
  struct Done {
    MpiCli* mpi;
    ~Done() { mpi->SendControl(-1); }
  } done{&mpi};
  if (Status s = solvers::PrepareFleetDir(*m, a.out, a.force); !s) return Fail(s.error());
  const auto order = solvers::FleetRunOrder(*m);
  const auto t_batch = std::chrono::steady_clock::now();
  int ran = 0, failed = 0, skipped = 0;
  bool interrupted = false;
  std::signal(SIGINT, OnFleetSigint);
  for (size_t n = 0; n < order.size(); ++n) {
    const solvers::FleetUnit& u = m->units[order[n]];
    auto say = [&](const std::string& what, double s) {
      if (!a.quiet) std::fprintf(stderr, "fleet: [%zu/%zu] %s: %s (%.1f s)\n", n + 1, order.size(), u.name.c_str(), what.c_str(), s);
    };
    if (!a.force && solvers::FleetUnitDone(a.out, u.name)) {
      ++skipped;
      say("done earlier, skipped", 0);
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    std::string error = u.problem;
    if (error.empty()) {
      mpi.SendControl(static_cast<int>(order[n]));
      solvers::IdentifyRequest q = u.request;
      q.force = true;  // the unit folder belongs to this batch; the unit was not finished
      solvers::IdentifyJobHooks h;
      mpi.SetHooks(&h, q.threads);
      h.tool_version = SINSID_VERSION;
      h.started_utc = FleetUtcNow();
      h.stop = &g_fleet_stop;
      h.note = [&](const std::string& s) {
        if (!a.quiet) std::fprintf(stderr, "fleet: %s: %s\n", u.name.c_str(), s.c_str());
      };
      auto job = solvers::RunIdentifyJob(q, h);
      mpi.EndJob(true);
      if (!job) {
        error = job.error().ToString();
      } else if (job->result.interrupted) {
        interrupted = true;  // not marked done: a resume redoes it
        say("interrupted (best point so far written, not marked done)", wall());
        break;
      } else if (!a.no_report) {
        report::ReportOptions ropt = BaseReportOptions();
        ropt.overwrite = true;
        report::ReportInfo info;
        const std::string ud = solvers::FleetUnitDir(a.out, u.name);
        if (Status s = report::WriteReport(ud, RunReportPath(ud), ropt, &info); !s) error = "report: " + s.error().ToString();
      }
    }
    ++ran;
    if (!error.empty()) ++failed;
    if (Status s = solvers::WriteFleetUnitStatus(a.out, u.name, error.empty(), error, wall()); !s) return Fail(s.error());
    if (Status s = solvers::WriteFleetSummary(*m, a.out); !s) return Fail(s.error());
    say(error.empty() ? "ok" : "failed: " + error, wall());
  }
  std::signal(SIGINT, SIG_DFL);
  if (Status s = solvers::WriteFleetSummary(*m, a.out); !s) return Fail(s.error());
  const double batch_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_batch).count();
  std::fprintf(stderr, "fleet: %zu units: %d run (%d failed), %d done earlier, %.1f s%s -> %s\n", order.size(), ran, failed,
               skipped, batch_s, interrupted ? " (interrupted: resume with the same command)" : "", a.out.c_str());
  const int code = interrupted ? 130 : failed > 0 ? 1 : 0;
  return mpi.Finish(code);
}

}  // namespace

void Register_fleet(CLI::App& app, CommandRegistry& reg) {
  auto* fleet = app.add_subcommand("fleet", "Batches over a fleet of units (one identification per unit)");
  fleet->require_subcommand(1);
  auto* sub = fleet->add_subcommand("identify", "Identify every unit of a fleet manifest (schemas/fleet-manifest.schema.json); "
                                                "restartable; under mpirun the replays use every rank");
  auto a = std::make_shared<FleetArgs>();
  sub->add_option("MANIFEST", a->manifest, "fleet manifest (JSON)")->required();
  sub->add_option("-o,--output", a->out, "batch folder: units/NAME/, fleet-summary.json, index.html")->required();
  sub->add_flag("--force", a->force, "use a folder holding other files or another batch, and redo finished units");
  sub->add_flag("--no-report", a->no_report, "no per-unit report.html");
  sub->add_option("--mpi-timeout", a->mpi_timeout_s, "under mpirun: seconds rank 0 waits for a rank's answer")
      ->capture_default_str();
  sub->add_flag("-q,--quiet", a->quiet, "no per-unit lines on stderr");
  sub->callback([&reg, a] { reg.action = [a]() -> int { return RunFleet(*a); }; });
}

}  // namespace sinsid::cli
