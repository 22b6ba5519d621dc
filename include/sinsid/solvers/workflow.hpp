#pragma once
// The identification workflow behind `sinsid identify` (its outputs:
// sinsid/solvers/identify_io.hpp).
//
// One objective throughout: the posterior, i.e. the innovation likelihood
// -2 ln L plus a proper prior on every parameter (its factory value with the
// stated sigma of the config, --priors / --param-config, or the default of
// its quantity).
//
// Default ("auto"): Ceres on the deterministic parameters (stochastic model
// at factory) -> NLopt on the stochastic ones, max_rounds times, then one
// joint Ceres stage over all parameters, so that the result is a stationary
// point of the joint posterior whatever the alternation did. Single-solver
// modes ("ceres", "nlopt:ALGORITHM") run one stage over all parameters.
//
// Decision and posterior (docs/identification.md section 4): at the
// solution, the Laplace posterior (expected Fisher information of the
// likelihood + prior information). A parameter is updated when its
// information gain, prior sigma / posterior sigma, is at least
// min_information_gain and its estimate is not at a bound; otherwise it is
// held at its factory value, and the posterior is computed again at that
// written calibration (until no further parameter is held). The held ones
// are marginalized there, never conditioned on as if exact: their
// uncertainty is in the sigma of every parameter they correlate with. Every
// sigma reported is of that final posterior, i.e. of the calibration that is
// written.
//
// Per-drive parameters (turn-on biases by default when several drives are
// given) are updated for all drives or none; the shared part (their mean)
// is written into the unit calibration only when its own posterior sigma
// passes the same rule.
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
  /// auto: rounds of (deterministic, stochastic) stages before the joint stage.
  int max_rounds = 1;
  double round_tolerance = 1e-4;  ///< relative change of the likelihood objective between rounds
  bool joint_stage = true;        ///< auto: end with one stage over all parameters
  CeresOptions ceres;
  NloptOptions nlopt;
  /// Outages programmed only to score before/after (when the configs have none).
  double qa_outage_every_period_s = 300.0, qa_outage_every_length_s = 60.0;
  /// A parameter is updated when prior sigma / posterior sigma >= this.
  double min_information_gain = 2.0;
  /// Central-difference step (solver units) of the posterior's Fisher
  /// information: larger than the solvers' step, because a gate decision that
  /// flips between u - h and u + h puts a jump / 2h into dS/du and dnu/du.
  double posterior_step = 1e-2;
  /// Finite differences of the posterior's Fisher information, of the
  /// restricted-likelihood step's bias information and of the Ceres stages'
  /// Jacobians (ident::Differences): forward (default, n replays per
  /// Jacobian, from the evaluation at the point) or central (2n; the scheme
  /// before issue 16). docs/identification.md compares them.
  ident::Differences differences = ident::Differences::kForward;
  /// Sandwich covariance (ident::MakePosterior): sigmas are widened where the
  /// scores' Newey-West covariance, over lags up to hac_lag_epochs GNSS
  /// epochs, exceeds the Fisher information (errors the model does not have).
  bool robust_covariance = true;
  int hac_lag_epochs = 60;
  /// auto: after the joint stage, one restricted-likelihood (Cox-Reid) step
  /// of the stochastic parameters with the turn-on biases integrated out
  /// (solvers/workflow.cpp RestrictedLikelihoodStep); its difference step in
  /// solver units.
  bool restricted_likelihood = true;
  double restricted_likelihood_step = 0.05;
  const std::atomic<bool>* stop = nullptr;
  ProgressFn progress;
};

struct ParameterResult {
  std::string name;   ///< SENSOR.AXIS.QUANTITY (name@drive when per drive)
  std::string unit;
  int drive = -1;
  /// The shared part (mean over the drives) of a per-drive parameter.
  bool shared_part = false;
  double factory = 0, estimate = 0, value = 0;  ///< value = estimate if updated, else factory
  /// 1-sigma of the written value (edge unit): the posterior of the written
  /// calibration when updated, the prior when held; +inf when undetermined.
  double sigma = 0;
  /// 1-sigma the data would give it if every parameter were estimated.
  double joint_sigma = 0;
  double information_gain = 0;  ///< prior sigma / posterior sigma
  /// sqrt(sandwich / Laplace variance); > 1: the residuals show more
  /// uncertainty than the model's Fisher information (sigma widened by it).
  double model_error_factor = 1;
  bool updated = false;
  bool at_bound = false;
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
  int hold_passes = 0;  ///< posteriors computed
  /// The restricted-likelihood step applied after the joint stage (label,
  /// change in the edge unit), empty when none.
  std::vector<std::pair<std::string, double>> restricted_step;
  std::vector<StageResult> stages;
  std::vector<DriveMetrics> before, after;
  std::vector<DriveMetrics> holdout_before, holdout_after;
  std::vector<replay::ReplayConfig> configs;   ///< field config per drive (held parameters at factory)
  /// The unit's field calibration (calibration.json): shared parameters and
  /// the supported shared parts of per-drive ones, with their posterior sigma
  /// stated next to every updated calibration value.
  replay::ReplayConfig unit_config;
  int64_t evaluations = 0;
  double wall_s = 0, replay_s = 0;
  bool interrupted = false;
  int rounds = 0;
};

/// Run the workflow. `drives`: identification drives; `holdout`: optional
/// cross-validation drives (only scored before/after, never fitted).
Expected<IdentifyResult> Identify(const std::vector<ident::DriveCase>& drives, const std::vector<ident::DriveCase>& holdout,
                                  const std::vector<ident::Parameter>& params, const IdentifyOptions& options);

}  // namespace sinsid::solvers
