// Ceres adapter: the replay residuals r(u) as Ceres residual blocks.
//
// One replay gives every residual of the problem, but a robust loss acts per
// residual block, so each observation (3 rows) is its own block. All blocks
// share one evaluation cache keyed by the exact parameter bits: Ceres
// evaluates every block at the same point, the first block to ask runs the
// replay (and, when Jacobians are requested, the 2n central-difference
// replays in parallel, Problem::Jacobian), the others read the cache.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>

#include <ceres/ceres.h>

#include "sinsid/solvers/solvers.hpp"

namespace sinsid::solvers {
namespace {

using ident::Problem;

class SharedEvaluation {
 public:
  SharedEvaluation(const Problem& p, double step, ident::Differences differences)
      : p_(p), step_(step), differences_(differences) {}

  /// Residuals (and the Jacobian if want_J) at u; false if the replay failed.
  bool Get(const double* u, bool want_J, const Eigen::VectorXd** r, const Eigen::MatrixXd** J) {
    std::lock_guard<std::mutex> lock(mu_);
    const int n = p_.num_parameters();
    const Eigen::Map<const Eigen::VectorXd> um(u, n);
    const bool same = has_r_ && u_.size() == n && std::memcmp(u_.data(), u, sizeof(double) * n) == 0;
    if (!same) {
      u_ = um;
      has_r_ = has_J_ = false;
      base_ = p_.Evaluate(u_);
      ok_ = base_.ok;
      has_r_ = true;
      if (ok_ && base_.objective < best_objective_) best_objective_ = base_.objective, best_u_ = u_;
    }
    if (ok_ && want_J && !has_J_) {
      ok_ = static_cast<bool>(p_.Differentiate(differences_, u_, step_, base_, &J_));
      has_J_ = ok_;
    }
    *r = &base_.residuals;
    *J = has_J_ ? &J_ : nullptr;
    return ok_;
  }
  double best_objective() const { return best_objective_; }
  const Eigen::VectorXd& best_u() const { return best_u_; }

 private:
  const Problem& p_;
  const double step_;
  const ident::Differences differences_;
  std::mutex mu_;
  ident::Evaluation base_;  // at u_
  Eigen::VectorXd u_, best_u_;
  Eigen::MatrixXd J_;
  bool has_r_ = false, has_J_ = false, ok_ = false;
  double best_objective_ = std::numeric_limits<double>::infinity();
};

class ReplayBlock final : public ceres::CostFunction {
 public:
  ReplayBlock(SharedEvaluation* shared, int first_row, int rows, int n) : shared_(shared), first_(first_row) {
    set_num_residuals(rows);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const Eigen::VectorXd* r = nullptr;
    const Eigen::MatrixXd* J = nullptr;
    const bool want_J = jacobians != nullptr && jacobians[0] != nullptr;
    if (!shared_->Get(parameters[0], want_J, &r, &J)) return false;  // Ceres shrinks the step
    const int m = num_residuals(), n = parameter_block_sizes()[0];
    for (int i = 0; i < m; ++i) residuals[i] = (*r)[first_ + i];
    if (want_J) {
      // Row-major m x n block of dr/du.
      for (int i = 0; i < m; ++i) {
        for (int j = 0; j < n; ++j) jacobians[0][i * n + j] = (*J)(first_ + i, j);
      }
    }
    return true;
  }

 private:
  SharedEvaluation* shared_;
  int first_;
};

class Progress final : public ceres::IterationCallback {
 public:
  Progress(const Problem& p, const CeresOptions& o, const double* x, SolveResult* res,
           std::chrono::steady_clock::time_point t0)
      : p_(p), o_(o), x_(x), res_(res), t0_(t0) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    TraceEntry t;
    t.iteration = s.iteration;
    t.evaluations = p_.evaluations();
    t.objective = 2.0 * s.cost;  // Ceres cost = 1/2 sum rho(|r|^2)
    best_ = std::min(best_, t.objective);
    t.best = best_;
    t.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    t.u = Eigen::Map<const Eigen::VectorXd>(x_, p_.num_parameters());
    res_->trace.push_back(t);
    if (o_.progress) o_.progress("ceres", t);
    if (o_.stop != nullptr && o_.stop->load()) {
      res_->interrupted = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  const Problem& p_;
  const CeresOptions& o_;
  const double* x_;
  SolveResult* res_;
  std::chrono::steady_clock::time_point t0_;
  double best_ = std::numeric_limits<double>::infinity();
};

}  // namespace

Expected<SolveResult> SolveWithCeres(const Problem& problem, const Eigen::VectorXd& u0, const CeresOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t evals0 = problem.evaluations();
  const int n = problem.num_parameters();
  if (opt.strategy != "levenberg_marquardt" && opt.strategy != "dogleg") {
    return Error{ErrorCode::kBadUsage, "ceres", 0, "strategy", "expected levenberg_marquardt or dogleg"};
  }
  if (opt.loss != "none" && opt.loss != "huber" && opt.loss != "cauchy") {
    return Error{ErrorCode::kBadUsage, "ceres", 0, "loss", "expected none, huber or cauchy"};
  }
  SolveResult res;
  res.solver = "ceres";
  res.algorithm = opt.strategy;
  res.options = {{"strategy", opt.strategy},          {"loss", opt.loss},
                 {"loss_scale", opt.loss_scale},      {"max_iterations", opt.max_iterations},
                 {"function_tolerance", opt.function_tolerance}, {"function_tolerance_abs", opt.function_tolerance_abs},
                 {"parameter_tolerance", opt.parameter_tolerance},
                 {"gradient_tolerance", opt.gradient_tolerance}, {"jacobian", opt.differences == ident::Differences::kForward ? "forward_differences_parallel"
                                                                                                   : "central_differences_parallel"},
                 {"jacobian_step", opt.jacobian_step}, {"differences", ident::ToString(opt.differences)},
                 {"max_time_s", opt.max_time_s}};

  Eigen::VectorXd x = u0;
  SharedEvaluation shared(problem, opt.jacobian_step, opt.differences);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem cp(po);
  for (const auto& g : problem.ActiveResidualGroups()) {
    ceres::LossFunction* loss = nullptr;
    if (g.robust && opt.loss == "huber") loss = new ceres::HuberLoss(opt.loss_scale);
    if (g.robust && opt.loss == "cauchy") loss = new ceres::CauchyLoss(opt.loss_scale);
    cp.AddResidualBlock(new ReplayBlock(&shared, g.first_row, g.size, n), loss, x.data());
  }
  const Eigen::VectorXd lo = problem.LowerBounds(), hi = problem.UpperBounds();
  for (int i = 0; i < n; ++i) {
    cp.SetParameterLowerBound(x.data(), i, lo[i]);
    cp.SetParameterUpperBound(x.data(), i, hi[i]);
  }
  {
    const ident::Evaluation e0 = problem.Evaluate(x);
    if (!e0.ok) return Error{ErrorCode::kNumerical, "ceres", 0, "start", "replay failed at the start point: " + e0.error};
    res.initial_objective = e0.objective;
  }

  ceres::Solver::Options so;
  so.trust_region_strategy_type = opt.strategy == "dogleg" ? ceres::DOGLEG : ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opt.max_iterations;
  // |d cost| / cost < tol (Ceres' test), tightened to an absolute change of
  // function_tolerance_abs in the objective (cost = objective / 2).
  so.function_tolerance =
      std::min(opt.function_tolerance, opt.function_tolerance_abs / std::max(1.0, std::abs(res.initial_objective)));
  so.parameter_tolerance = opt.parameter_tolerance;
  so.gradient_tolerance = opt.gradient_tolerance;
  so.max_solver_time_in_seconds = opt.max_time_s;
  so.num_threads = 1;  // parallelism is inside Problem::Jacobian
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.update_state_every_iteration = true;
  Progress cb(problem, opt, x.data(), &res, t0);
  so.callbacks.push_back(&cb);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &cp, &summary);

  res.iterations = static_cast<int>(summary.iterations.size()) - 1;
  res.termination = ceres::TerminationTypeToString(summary.termination_type) + std::string(": ") + summary.message;
  res.converged = summary.termination_type == ceres::CONVERGENCE;
  res.u = x;
  // The returned point is Ceres' last accepted iterate; report its true
  // (non-robustified) objective.
  const ident::Evaluation ef = problem.Evaluate(res.u);
  if (!ef.ok) return Error{ErrorCode::kNumerical, "ceres", 0, "solution", "replay failed at the solution: " + ef.error};
  res.final_objective = ef.objective;

  if (opt.covariance && !res.interrupted) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;  // drop singular values below min_reciprocal_condition_number
    co.min_reciprocal_condition_number = 1e-12;
    co.apply_loss_function = true;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{x.data(), x.data()}};
    if (cov.Compute(blocks, &cp)) {
      res.ceres_covariance_u.resize(n, n);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> C(n, n);
      cov.GetCovarianceBlock(x.data(), x.data(), C.data());
      // Ceres' cost is 1/2 |r|^2, its covariance is (J'J)^-1: the covariance
      // of u for residuals whitened to unit variance.
      res.ceres_covariance_u = C;
    } else {
      res.ceres_rank_deficient = true;
    }
  }
  res.evaluations = problem.evaluations() - evals0;
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace sinsid::solvers
