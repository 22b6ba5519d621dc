#pragma once
// Fleet batches (docs/fleet.md): one identification per unit of a manifest
// (schemas/fleet-manifest.schema.json), one folder per unit, a summary JSON
// (schemas/fleet-summary.schema.json) and an HTML index. Restartable: a unit
// whose status file says "ok" is not redone. MPI-free: the CLI decides where
// each unit's replays run.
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

}  // namespace sinsid::solvers
