#pragma once
// One identification from its inputs (paths) and its options (the names of
// `sinsid identify`'s flags). `sinsid identify`, a service job (issue 14)
// and a fleet / MPI rank (issue 15) all call RunIdentifyJob, so that they
// load, resolve the config and preset, bind the parameters and write the
// outputs in one way.
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/ident/problem.hpp"
#include "sinsid/solvers/identify_io.hpp"

namespace sinsid::solvers {

struct IdentifyRequest {
  std::vector<std::string> drives;   ///< DRIVE... (.sdrv), parameters shared across them
  std::vector<std::string> holdout;  ///< --holdout: scored before/after, never fitted
  std::vector<std::string> truth;    ///< --truth: one per drive, in order (or none)
  std::string config;                ///< --config: replay config or an earlier calibration.json ("" = defaults)
  std::string preset;                ///< --preset
  std::string params = "gm,biases,scale_factors,misalignments";  ///< --params
  std::string priors, param_config;  ///< --priors, --param-config
  std::string solver = "auto", objective = "likelihood", loss = "none";
  std::string differences = "forward";  ///< --differences: forward | central (ident::Differences)
  int max_rounds = 1, max_iterations = 10, max_evals = 120, threads = 2, starts = 1, restarts = 10;
  double max_time_s = 1e9, min_gain = 2.0;
  std::string output;                ///< -o: folder of calibration.json, qa.json, trace.csv
  bool force = false;                ///< replace existing output files
};

/// Ranges and names of the options (not the files): a flag name in `field`.
/// RunIdentifyJob checks it first; a service checks it at submission.
Status ValidateIdentifyRequest(const IdentifyRequest& r);

/// From a JSON object whose keys are the flag names without "--" ("drives",
/// "holdout", "truth", "config", "preset", "params", "priors", "param-config",
/// "solver", "objective", "loss", "max-rounds", "max-iterations", "max-evals",
/// "threads", "starts", "restarts", "max-time", "min-gain", "differences", "output",
/// "force"). Unknown keys and wrong types are errors naming the key.
Expected<IdentifyRequest> IdentifyRequestFromJson(const nlohmann::json& j, const std::string& where);
nlohmann::json ToJson(const IdentifyRequest& r);

/// The loaded inputs of a job, in the same order on every process that loads
/// the same request: DRIVEs then holdouts, each with its truth (or null).
struct JobInputs {
  std::vector<const io::Drive*> drives;
  std::vector<const replay::ReferenceTrajectory*> references;
};

struct IdentifyJobHooks {
  const std::atomic<bool>* stop = nullptr;  ///< set: stop, write the best point so far
  ProgressFn progress;                      ///< per solver iteration
  std::function<void(const std::string&)> note;  ///< informational lines (e.g. the preset taken)
  std::string tool_version = "unknown", git_hash = "unknown", started_utc;
  /// Distribution (solvers/mpi): called once the inputs are loaded; the
  /// evaluator it returns runs every Problem's per-drive tasks (null: threads).
  std::function<std::shared_ptr<const ident::DriveEvaluator>(const JobInputs&)> make_evaluator;
  /// A worker process: called with the loaded inputs instead of Identify;
  /// the job then returns its (empty) result without writing anything.
  std::function<Status(const JobInputs&)> serve;
};

struct IdentifyJob {
  IdentifyResult result;
  IdentifyOptions options;
  OutputContext context;
};

/// Validates the request, loads the drives (zero-copy), truths and config
/// (preset: the config's, --preset, else the drives' import mappings), binds
/// the parameters with their priors, runs Identify and writes the outputs
/// into request.output (never replacing files unless force).
Expected<IdentifyJob> RunIdentifyJob(const IdentifyRequest& request, const IdentifyJobHooks& hooks = {});

}  // namespace sinsid::solvers
