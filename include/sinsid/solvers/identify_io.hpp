#pragma once
// The outputs of one identification (IdentifyResult): calibration.json,
// qa.json and trace.csv. Written by `sinsid identify`, a service job and a
// fleet rank alike. Every file is written atomically (core/atomic_file.hpp):
// a reader never sees a half-written output.
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/report/report.hpp"
#include "sinsid/solvers/workflow.hpp"

namespace sinsid::solvers {

struct OutputContext {
  std::string tool_version, git_hash;
  std::vector<std::pair<std::string, std::string>> inputs;  ///< path, SHA-256
  std::string config_sha256;
  std::string started_utc;
};

/// calibration.json: the unit's field config (IdentifyResult::unit_config),
/// plus an "identification" block listing every parameter.
nlohmann::json CalibrationJson(const IdentifyResult& r, const IdentifyOptions& o);
/// qa.json (schemas/identify-qa.schema.json). Everything but the "run" block
/// is a function of the inputs.
nlohmann::json QaJson(const IdentifyResult& r, const IdentifyOptions& o, const OutputContext& ctx);
/// Write calibration.json, qa.json and trace.csv into dir (never replacing
/// files unless overwrite).
Status WriteIdentifyOutputs(const IdentifyResult& r, const IdentifyOptions& o, const OutputContext& ctx,
                            const std::string& dir, bool overwrite);

/// Report options of an identification (or any run) folder: the version
/// shown, and trace.csv's solver coordinates mapped to parameter values
/// (ident::FromSolver). `sinsid ... --report` and a service job share it.
report::ReportOptions RunReportOptions(const std::string& tool_version);

/// trace.csv: one row per solver iteration, the stage's coordinates.
std::string TraceCsv(const IdentifyResult& r);

}  // namespace sinsid::solvers
