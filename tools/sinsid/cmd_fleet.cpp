// sinsid fleet identify MANIFEST.json -o DIR [--force] [--no-report] [--mpi-timeout S] [-q]
// One identification per unit (largest first), restartable; under mpirun
// every unit's replays are spread over all ranks (docs/fleet.md).
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>

#include "commands.hpp"
#include "mpi_cli.hpp"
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


struct FleetArgs {
  std::string manifest, out;
  bool force = false, quiet = false, no_report = false;
  double mpi_timeout_s = 600.0;
  int ranks_per_unit = 0;  ///< 0 = auto (MpiCli::FleetGroupSize)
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
  // The library's batch loop (the service's fleet job runs the same),
  // spread over the ranks by MpiCli (every rank on each unit, or rank
  // groups fed by rank 0).
  solvers::FleetBatchHooks h;
  h.tool_version = SINSID_VERSION;
  h.now_utc = UtcNowSeconds;
  h.stop = &g_fleet_stop;
  h.report = !a.no_report;
  if (mpi.worker()) {
    mpi.ServeFleetBatch(*m, a.out, h, a.ranks_per_unit);
    return 0;
  }
  h.note = [&](const std::string& unit, const std::string& s) {
    if (!a.quiet) std::fprintf(stderr, "fleet: %s: %s\n", unit.c_str(), s.c_str());
  };
  h.unit_done = [&](size_t n, size_t of, const std::string& unit, const std::string& what, double s) {
    if (!a.quiet) std::fprintf(stderr, "fleet: [%zu/%zu] %s: %s (%.1f s)\n", n, of, unit.c_str(), what.c_str(), s);
  };
  std::signal(SIGINT, OnFleetSigint);
  if (mpi.active()) {
    const int g = MpiCli::FleetGroupSize(mpi.size(), m->units.size(), a.ranks_per_unit);
    if (!a.quiet) {
      if (g >= mpi.size()) {
        std::fprintf(stderr, "fleet: %d ranks on each unit\n", mpi.size());
      } else {
        std::fprintf(stderr, "fleet: rank 0 dispatches; %d groups of %d rank(s) run the units, largest first\n",
                     (mpi.size() - 1 + g - 1) / g, g);
      }
    }
  }
  auto res = mpi.RunFleetBatch(*m, a.out, a.force, h, a.ranks_per_unit);
  std::signal(SIGINT, SIG_DFL);
  if (!res) return Fail(res.error());
  const size_t units = m->units.size();
  const int ran = res->ran, failed = res->failed, skipped = res->skipped;
  const bool interrupted = res->interrupted;
  std::fprintf(stderr, "fleet: %zu units: %d run (%d failed), %d done earlier, %.1f s%s -> %s\n", units, ran, failed,
               skipped, res->wall_s, interrupted ? " (interrupted: resume with the same command)" : "", a.out.c_str());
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
  sub->add_option("--ranks-per-unit", a->ranks_per_unit,
                  "under mpirun: ranks per unit (default auto: all ranks on one unit, else rank 0 dispatches "
                  "units to groups of ceil((K-1)/units) ranks)")
      ->check(CLI::NonNegativeNumber);
  sub->add_flag("-q,--quiet", a->quiet, "no per-unit lines on stderr");
  sub->callback([&reg, a] { reg.action = [a]() -> int { return RunFleet(*a); }; });
}

}  // namespace sinsid::cli
