#pragma once
// Solver adapters over ident::Problem (sources in solvers/ceres, solvers/nlopt).
// Both minimize F(u) = |r(u)|^2 in solver coordinates within the bounds, stop
// cleanly on request (*stop becomes true, e.g. Ctrl-C) with the best point so
// far, and report a convergence trace.
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/ident/problem.hpp"

namespace sinsid::solvers {

struct TraceEntry {
  int iteration = 0;
  int64_t evaluations = 0;   ///< replay evaluations so far (Problem counter, whole run)
  double objective = 0;      ///< at this iterate
  double best = 0;           ///< best so far
  double elapsed_s = 0;
  Eigen::VectorXd u;         ///< iterate (solver coordinates)
};
using ProgressFn = std::function<void(const std::string& stage, const TraceEntry&)>;

struct SolveResult {
  std::string solver;        ///< "ceres" or "nlopt"
  std::string algorithm;     ///< e.g. "levenberg_marquardt", "LN_BOBYQA"
  nlohmann::json options;    ///< as used
  Eigen::VectorXd u;         ///< best point
  double initial_objective = 0, final_objective = 0;
  int iterations = 0;
  int64_t evaluations = 0;   ///< replay evaluations by this solve
  std::string termination;   ///< solver's reason
  bool converged = false;
  bool interrupted = false;
  double wall_s = 0;
  std::vector<TraceEntry> trace;
  /// Ceres only: covariance of u from ceres::Covariance (empty if unavailable),
  /// and whether it reported rank deficiency.
  Eigen::MatrixXd ceres_covariance_u;
  bool ceres_rank_deficient = false;
};

struct CeresOptions {
  std::string strategy = "levenberg_marquardt";  ///< or "dogleg"
  std::string loss = "none";                     ///< "none", "huber", "cauchy"
  double loss_scale = 3.0;                       ///< in whitened units (sigma)
  int max_iterations = 15;
  double function_tolerance = 1e-5;
  /// ...and at most this absolute change of the objective (Ceres' criterion is
  /// relative: on a likelihood of ~1e6, with its ln det S offset, 1e-5 would
  /// stop at changes of ~10 in -2 ln L, where 1 is already significant).
  double function_tolerance_abs = 0.05;
  double parameter_tolerance = 1e-6;
  double gradient_tolerance = 1e-8;
  double jacobian_step = 1e-3;  ///< difference step in solver units (relative above 1)
  /// Jacobians of the iterations: forward differences reuse the residuals
  /// Ceres already has at the point (n replays), central take 2n.
  ident::Differences differences = ident::Differences::kForward;
  double max_time_s = 1e9;
  bool covariance = true;       ///< run ceres::Covariance at the solution
  const std::atomic<bool>* stop = nullptr;
  ProgressFn progress;
};
Expected<SolveResult> SolveWithCeres(const ident::Problem& problem, const Eigen::VectorXd& u0, const CeresOptions& opt);

struct NloptOptions {
  /// NLopt algorithm name: LN_BOBYQA, LN_COBYLA, LN_SBPLX, LN_NELDERMEAD,
  /// GN_DIRECT_L, GN_CRS2_LM, GN_ISRES, G_MLSL_LDS.
  std::string algorithm = "LN_BOBYQA";
  std::string local_algorithm = "LN_BOBYQA";  ///< for G_MLSL_LDS
  int max_evaluations = 200;     ///< per start
  double max_time_s = 1e9;       ///< whole solve
  double xtol_rel = 1e-3, ftol_abs = 1e-3;
  double initial_step = 0.3;     ///< solver units (about 35 % on log parameters)
  int starts = 1;                ///< multi-start: the start point plus starts-1 Halton points
  /// Local (LN_) algorithms: restart from the best point while a run ended by
  /// ftol/xtol improved the objective by more than restart_min_improvement
  /// (objective units, like CeresOptions::function_tolerance_abs) and the
  /// start's evaluation budget still holds a new model (2n+2 evaluations).
  /// A restart resets BOBYQA's trust region / the simplex, which can have
  /// collapsed to a crawl along a curved valley: on the 22-parameter 10-h
  /// precision set one BOBYQA run stopped 79 units of -2 ln L above the
  /// optimum while still gaining 0.02-0.03 per evaluation.
  int max_restarts = 10;
  double restart_min_improvement = 0.05;
  unsigned seed = 1;             ///< NLopt's stochastic algorithms
  const std::atomic<bool>* stop = nullptr;
  ProgressFn progress;
};
Expected<SolveResult> SolveWithNlopt(const ident::Problem& problem, const Eigen::VectorXd& u0, const NloptOptions& opt);
/// Algorithm names accepted by NloptOptions::algorithm.
std::vector<std::string> NloptAlgorithms();

}  // namespace sinsid::solvers
