#pragma once
// The identification workflow behind `sinsid identify` and its outputs.
//
// Default ("auto"): priors -> NLopt on the stochastic parameters with the
// innovation likelihood -> Ceres on the deterministic parameters with the
// residual least squares -> repeat until the likelihood changes by less than
// round_tolerance (relative) or max_rounds. Single-solver modes ("ceres",
// "nlopt:ALG") run one stage over all parameters with one objective.
//
// Posterior: the expected Fisher information of the innovation likelihood
// over all identified parameters at the solution (its inverse is the
// Cramer-Rao bound), plus priors. A parameter is written as updated only if
// it is determined (not in the null space) and its posterior sigma is below
// its hold threshold (ParameterDef::hold_sigma, or 0.7 x its prior sigma);
// otherwise it is held at the factory value and says why.
#include <atomic>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/ident/problem.hpp"
#include "sinsid/solvers/solvers.hpp"

namespace sinsid::solvers {

struct IdentifyOptions {
  std::string solver = "auto";  ///< "auto", "ceres", or "nlopt:ALGORITHM"
  ident::ObjectiveKind objective = ident::ObjectiveKind::kInnovationLikelihood;  ///< single-solver modes
  ident::ObjectiveOptions objective_options;
  int max_rounds = 2;
  double round_tolerance = 1e-4;  ///< relative change of the likelihood objective between rounds
  CeresOptions ceres;
  NloptOptions nlopt;
  /// Outages programmed only to score before/after (when the configs have none).
  double qa_outage_every_period_s = 300.0, qa_outage_every_length_s = 60.0;
  double hold_prior_ratio = 0.7;
  /// Central-difference step (solver units) of the posterior's Fisher
  /// information: larger than the solvers' step, because a gate decision that
  /// flips between u - h and u + h puts a jump / 2h into dS/du and dnu/du.
  double posterior_step = 1e-2;
  const std::atomic<bool>* stop = nullptr;
  ProgressFn progress;
};

struct ParameterResult {
  std::string name;   ///< SENSOR.AXIS.QUANTITY (name@drive when per drive)
  std::string unit;
  int drive = -1;
  double factory = 0, estimate = 0, value = 0;  ///< value = estimate if updated, else factory
  double sigma = 0;   ///< posterior 1-sigma (edge unit); +inf when undetermined
  bool updated = false;
  std::string reason; ///< why held (empty when updated)
  std::string prior_source;
  double prior_value = 0, prior_sigma = 0;
};

struct DriveMetrics {
  std::string drive;
  double innovation_objective = 0, rms_position_innovation_m = 0, rms_velocity_innovation_mps = 0;
  double outage_ds_rms_m = 0, outage_ds_max_m = 0;
  double outage_velocity_rms_mps = 0;
  double normalized_innovation_rms = 0;   ///< RMS of nu_i / sqrt(S_ii) (1 when consistent)
  double whiteness_lag1 = 0;              ///< lag-1 autocorrelation of the normalized position innovations
  double truth_outage_ds_rms_m = -1;
  int64_t updates_rejected = 0;
  /// Per scored outage (qa.json metrics.*.outages): circular error dS of the
  /// paper at the outage end and its maximum, INS (antenna) minus GNSS; NaN
  /// when the window held no GNSS epoch.
  struct Outage {
    double start_s = 0, length_s = 0, ds_end_m = 0, ds_max_m = 0;
  };
  std::vector<Outage> outages;
};

struct StageResult {
  std::string stage;       ///< "stochastic", "deterministic", "all"
  std::string objective;   ///< ObjectiveKind name
  std::vector<std::string> parameters;
  SolveResult solve;
};

struct IdentifyResult {
  std::vector<ParameterResult> parameters;
  Eigen::MatrixXd correlation;
  int rank = 0;
  double condition_number = 0;
  /// Undetermined directions of the posterior (ident::Posterior): column k
  /// moves parameter i by undetermined_scale[i] * undetermined_directions(i, k)
  /// (edge unit); the columns are orthonormal, i.e. in the Jacobi-scaled
  /// coordinates in which the minimum-norm update removes them. Lets QA
  /// compare an estimate with the part of a known truth the data determine.
  Eigen::MatrixXd undetermined_directions;
  Eigen::VectorXd undetermined_scale;
  std::vector<StageResult> stages;
  std::vector<DriveMetrics> before, after;
  std::vector<DriveMetrics> holdout_before, holdout_after;
  std::vector<replay::ReplayConfig> configs;   ///< field config per drive (held parameters at factory)
  int64_t evaluations = 0;
  double wall_s = 0, replay_s = 0;
  bool interrupted = false;
  int rounds = 0;
};

/// Run the workflow. `drives`: identification drives; `holdout`: optional
/// cross-validation drives (only scored before/after, never fitted).
Expected<IdentifyResult> Identify(const std::vector<ident::DriveCase>& drives, const std::vector<ident::DriveCase>& holdout,
                                  const std::vector<ident::Parameter>& params, const IdentifyOptions& options);

struct OutputContext {
  std::string tool_version, git_hash;
  std::vector<std::pair<std::string, std::string>> inputs;  ///< path, SHA-256
  std::string config_sha256;
  std::string started_utc;
};

/// calibration.json: the replay config of the first drive with the field
/// values, plus an "identification" block listing every parameter.
nlohmann::json CalibrationJson(const IdentifyResult& r, const IdentifyOptions& o);
/// qa.json (schemas/identify-qa.schema.json). Everything but the "run" block
/// is a function of the inputs.
nlohmann::json QaJson(const IdentifyResult& r, const IdentifyOptions& o, const OutputContext& ctx);
/// Write calibration.json, qa.json and trace.csv into dir (never replacing
/// files unless overwrite).
Status WriteIdentifyOutputs(const IdentifyResult& r, const IdentifyOptions& o, const OutputContext& ctx,
                            const std::string& dir, bool overwrite);

}  // namespace sinsid::solvers
