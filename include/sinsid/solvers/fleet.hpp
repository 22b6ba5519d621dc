#pragma once
// Fleet batches (docs/fleet.md): one identification per unit of a manifest
// (schemas/fleet-manifest.schema.json), one folder per unit, a summary JSON
// (schemas/fleet-summary.schema.json) and an HTML index. Restartable: a unit
// whose status file says "ok" is not redone. MPI-free: the CLI decides where
// each unit's replays run.
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/solvers/identify_job.hpp"

namespace sinsid::solvers {

struct FleetUnit {
  std::string name;         ///< folder name under DIR/units/
  IdentifyRequest request;  ///< paths resolved against the manifest's folder; output = the unit folder
  double cost = 0;          ///< bytes of its drives (largest units run first)
  /// Not empty: the unit cannot run (e.g. a drive file is missing); it is
  /// marked failed with this reason and the batch goes on.
  std::string problem;
};

struct FleetManifest {
  std::string path;
  nlohmann::json json;            ///< as read (copied into the batch folder)
  std::vector<FleetUnit> units;   ///< manifest order
};

/// Reads and validates a manifest. Structural errors (not JSON, no units,
/// unknown keys, wrong types, duplicate or unsafe unit names) name the file
/// and the field; a missing drive file only fails its unit (FleetUnit::problem).
Expected<FleetManifest> ReadFleetManifest(const std::string& path, const std::string& out_dir);

/// Unit indices in run order: largest cost first, manifest order on ties.
std::vector<size_t> FleetRunOrder(const FleetManifest& m);

/// Prepares DIR: creates it, or accepts it when it holds the same batch
/// (fleet-manifest.json equal to this manifest: a resume). Another batch or
/// other files there need `force` (which also redoes finished units).
Status PrepareFleetDir(const FleetManifest& m, const std::string& dir, bool force);

std::string FleetUnitDir(const std::string& dir, const std::string& unit);
/// True when the unit finished earlier (its status file says "ok").
bool FleetUnitDone(const std::string& dir, const std::string& unit);
/// The unit's status file as JSON ({} when absent or unreadable).
nlohmann::json ReadFleetUnitStatus(const std::string& dir, const std::string& unit);
/// The unit's status file, written atomically after its outputs (the
/// completion marker): "ok", or "failed" with the reason.
Status WriteFleetUnitStatus(const std::string& dir, const std::string& unit, bool ok, const std::string& error,
                            double wall_s);

/// fleet-summary.json from the unit folders (per unit: status, verdicts,
/// updated parameters and their deltas to the factory calibration).
nlohmann::json FleetSummary(const FleetManifest& m, const std::string& dir);
/// index.html: one row per unit, linking its report.html.
std::string FleetHtml(const nlohmann::json& summary);
/// Writes fleet-summary.json and index.html atomically.
Status WriteFleetSummary(const FleetManifest& m, const std::string& dir);

/// How a batch runs its units (the CLI and the service's fleet job call the
/// same loop, RunFleetBatch; the distribution over MPI ranks comes in
/// through the hooks, the loop itself is MPI-free).
struct FleetBatchHooks {
  std::string tool_version, git_hash;
  std::function<std::string()> now_utc;      ///< started_utc of each unit's qa.json
  std::atomic<bool>* stop = nullptr;         ///< set: the running unit writes its best point, the batch stops
  bool report = true;                        ///< per-unit report.html
  /// Before a unit's identification (index into m.units): install the
  /// evaluator of its replays, tell other ranks which unit runs.
  std::function<void(size_t unit, IdentifyJobHooks* hooks)> begin_unit;
  /// After it, whatever the outcome (the other ranks leave that unit).
  std::function<void()> end_unit;
  std::function<void(const std::string& unit, const std::string& line)> note;
  /// Each unit's identification progress (stage, trace entry).
  std::function<void(const std::string& unit, const std::string& stage, const TraceEntry& t)> progress;
  /// After each unit ("ok", "failed: ...", "done earlier, skipped", ...).
  std::function<void(size_t n, size_t of, const std::string& unit, const std::string& what, double wall_s)> unit_done;
  /// Called about every 0.2 s by a dispatcher waiting for rank groups (the
  /// service checks its cancel flag here and sets `stop`).
  std::function<void()> poll;
};

struct FleetBatchResult {
  int ran = 0, failed = 0, skipped = 0;
  bool interrupted = false;  ///< stopped: the unit running then is not marked done
  double wall_s = 0;
  int64_t evaluations = 0;   ///< objective evaluations of the units run
};

struct FleetUnitOutcome {
  std::string error;         ///< "" = ok (or interrupted)
  bool interrupted = false;  ///< stopped: best point written, status not written (a resume redoes it)
  double wall_s = 0;
  int64_t evaluations = 0;
  std::string status_error;  ///< the status file could not be written
};
/// One unit of a batch (m.units[unit]): its identification, its report,
/// then its status file. A rank group's leader runs this for the units the
/// dispatcher hands it (tools/sinsid/mpi_cli.hpp).
FleetUnitOutcome RunFleetUnit(const FleetManifest& m, const std::string& dir, size_t unit, const FleetBatchHooks& hooks);
/// "ok", "failed: ..." or "interrupted (...)": the line of a unit's outcome.
std::string FleetUnitLine(const FleetUnitOutcome& o);

/// Runs every unit not finished earlier (largest first), writes its status
/// and the summary after each: restartable, a failed unit does not stop the
/// batch. Errors only for the batch folder itself.
Expected<FleetBatchResult> RunFleetBatch(const FleetManifest& m, const std::string& dir, bool force,
                                         const FleetBatchHooks& hooks);

}  // namespace sinsid::solvers
