// NLopt adapter: F(u) = |r(u)|^2 of the replay, derivative-free local and
// global algorithms within the bounds, evaluation/time budgets, multi-start.
#include <chrono>
#include <cmath>
#include <limits>

#include <nlopt.hpp>

#include "sinsid/solvers/solvers.hpp"

namespace sinsid::solvers {
namespace {

struct Algo {
  const char* name;
  nlopt::algorithm a;
  bool global;
};
const Algo kAlgos[] = {
    {"LN_BOBYQA", nlopt::LN_BOBYQA, false},     {"LN_COBYLA", nlopt::LN_COBYLA, false},
    {"LN_SBPLX", nlopt::LN_SBPLX, false},       {"LN_NELDERMEAD", nlopt::LN_NELDERMEAD, false},
    {"GN_DIRECT_L", nlopt::GN_DIRECT_L, true},  {"GN_CRS2_LM", nlopt::GN_CRS2_LM, true},
    {"GN_ISRES", nlopt::GN_ISRES, true},        {"G_MLSL_LDS", nlopt::G_MLSL_LDS, true},
};

const Algo* FindAlgo(const std::string& n) {
  for (const Algo& a : kAlgos) {
    if (n == a.name) return &a;
  }
  return nullptr;
}

/// Radical-inverse (Halton) point k in [0,1)^n: deterministic multi-start.
double Halton(int k, int base) {
  double f = 1.0, r = 0.0;
  for (int i = k; i > 0; i /= base) {
    f /= base;
    r += f * (i % base);
  }
  return r;
}
constexpr int kPrimes[] = {2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97};

struct Context {
  const ident::Problem* p = nullptr;
  const NloptOptions* o = nullptr;
  SolveResult* res = nullptr;
  std::chrono::steady_clock::time_point t0;
  nlopt::opt* opt = nullptr;
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_u;
  int calls = 0;
};

double Objective(const std::vector<double>& x, std::vector<double>& grad, void* data) {
  auto* c = static_cast<Context*>(data);
  (void)grad;  // derivative-free algorithms only
  const Eigen::Map<const Eigen::VectorXd> u(x.data(), static_cast<Eigen::Index>(x.size()));
  const ident::Evaluation e = c->p->Evaluate(u);
  // A failed replay is a very bad point, not an error: the optimizer moves away.
  const double f = e.ok ? e.objective : 1e300;
  ++c->calls;
  if (f < c->best) {
    c->best = f;
    c->best_u = u;
  }
  TraceEntry t;
  t.iteration = c->calls;
  t.evaluations = c->p->evaluations();
  t.objective = f;
  t.best = c->best;
  t.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - c->t0).count();
  t.u = u;
  c->res->trace.push_back(t);
  if (c->o->progress) c->o->progress("nlopt", t);
  if (c->o->stop != nullptr && c->o->stop->load()) {
    c->res->interrupted = true;
    c->opt->force_stop();
  }
  return f;
}

const char* ResultName(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval_reached";
    case nlopt::FTOL_REACHED: return "ftol_reached";
    case nlopt::XTOL_REACHED: return "xtol_reached";
    case nlopt::MAXEVAL_REACHED: return "maxeval_reached";
    case nlopt::MAXTIME_REACHED: return "maxtime_reached";
    case nlopt::FORCED_STOP: return "forced_stop";
    case nlopt::ROUNDOFF_LIMITED: return "roundoff_limited";
    case nlopt::OUT_OF_MEMORY: return "out_of_memory";
    case nlopt::INVALID_ARGS: return "invalid_args";
    default: return "failure";
  }
}

}  // namespace

std::vector<std::string> NloptAlgorithms() {
  std::vector<std::string> v;
  for (const Algo& a : kAlgos) v.emplace_back(a.name);
  return v;
}

Expected<SolveResult> SolveWithNlopt(const ident::Problem& problem, const Eigen::VectorXd& u0, const NloptOptions& o) {
  const Algo* algo = FindAlgo(o.algorithm);
  if (algo == nullptr) {
    std::string all;
    for (const auto& n : NloptAlgorithms()) all += (all.empty() ? "" : ", ") + n;
    return Error{ErrorCode::kBadUsage, "nlopt", 0, o.algorithm, "unknown algorithm (" + all + ")"};
  }
  const Algo* local = FindAlgo(o.local_algorithm);
  if (local == nullptr || local->global) {
    return Error{ErrorCode::kBadUsage, "nlopt", 0, o.local_algorithm, "local algorithm must be one of the LN_ ones"};
  }
  if (o.starts < 1 || o.max_evaluations < 1) {
    return Error{ErrorCode::kBadUsage, "nlopt", 0, "starts", "starts and max_evaluations must be >= 1"};
  }
  if (o.max_restarts < 0 || !(o.restart_min_improvement >= 0)) {
    return Error{ErrorCode::kBadUsage, "nlopt", 0, "restarts", "max_restarts and restart_min_improvement must be >= 0"};
  }
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t evals0 = problem.evaluations();
  const int n = problem.num_parameters();
  SolveResult res;
  res.solver = "nlopt";
  res.algorithm = o.algorithm;
  res.options = {{"algorithm", o.algorithm},   {"local_algorithm", o.local_algorithm},
                 {"max_evaluations", o.max_evaluations}, {"max_time_s", o.max_time_s},
                 {"xtol_rel", o.xtol_rel},     {"ftol_abs", o.ftol_abs},
                 {"initial_step", o.initial_step}, {"starts", o.starts}, {"seed", o.seed},
                 {"max_restarts", o.max_restarts}, {"restart_min_improvement", o.restart_min_improvement}};
  const Eigen::VectorXd lo = problem.LowerBounds(), hi = problem.UpperBounds();
  {
    const ident::Evaluation e0 = problem.Evaluate(u0);
    if (!e0.ok) return Error{ErrorCode::kNumerical, "nlopt", 0, "start", "replay failed at the start point: " + e0.error};
    res.initial_objective = e0.objective;
  }
  Context ctx;
  ctx.p = &problem;
  ctx.o = &o;
  ctx.res = &res;
  ctx.t0 = t0;
  ctx.opt = nullptr;
  ctx.best = res.initial_objective;
  ctx.best_u = u0;
  std::string reasons;
  bool any_converged = false;
  for (int s = 0; s < o.starts && !res.interrupted; ++s) {
    Eigen::VectorXd start = u0;
    if (s > 0) {
      for (int i = 0; i < n; ++i) start[i] = lo[i] + (hi[i] - lo[i]) * Halton(s, kPrimes[i % 25]);
    }
    std::vector<double> x(start.data(), start.data() + n);
    std::vector<double> vlo(lo.data(), lo.data() + n), vhi(hi.data(), hi.data() + n);
    for (int i = 0; i < n; ++i) x[i] = std::clamp(x[i], vlo[i], vhi[i]);
    int budget = o.max_evaluations;
    // Objective where the current run began (unknown for Halton starts).
    double f_run_start = s == 0 ? res.initial_objective : std::numeric_limits<double>::infinity();
    std::string start_reason;
    int restarts = 0;
    for (;;) {
      // Stochastic algorithms (CRS, ISRES, MLSL) draw from NLopt's generator:
      // seeding it before each start makes every run repeatable.
      nlopt::srand(o.seed + static_cast<unsigned>(s));
      nlopt::opt opt(algo->a, static_cast<unsigned>(n));
      ctx.opt = &opt;
      opt.set_lower_bounds(vlo);
      opt.set_upper_bounds(vhi);
      opt.set_min_objective(Objective, &ctx);
      opt.set_maxeval(budget);
      const double left = o.max_time_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (left <= 0) break;
      opt.set_maxtime(left);
      opt.set_xtol_rel(o.xtol_rel);
      opt.set_ftol_abs(o.ftol_abs);
      if (!algo->global) {
        std::vector<double> step(n);
        for (int i = 0; i < n; ++i) step[i] = std::min(o.initial_step, 0.25 * (hi[i] - lo[i]));
        opt.set_initial_step(step);
      }
      if (o.algorithm == "G_MLSL_LDS") {
        nlopt::opt loc(local->a, static_cast<unsigned>(n));
        loc.set_xtol_rel(o.xtol_rel);
        loc.set_ftol_abs(o.ftol_abs);
        loc.set_maxeval(std::max(10, o.max_evaluations / 5));
        opt.set_local_optimizer(loc);
      }
      double f = 0;
      nlopt::result r = nlopt::FAILURE;
      try {
        r = opt.optimize(x, f);  // x: the run's best point on return
      } catch (const nlopt::forced_stop&) {
        r = nlopt::FORCED_STOP;
      } catch (const nlopt::roundoff_limited&) {
        r = nlopt::ROUNDOFF_LIMITED;
      } catch (const std::exception& e) {
        return Error{ErrorCode::kNumerical, "nlopt", 0, o.algorithm, std::string("NLopt failed: ") + e.what()};
      }
      const int used = static_cast<int>(opt.get_numevals());
      res.iterations += used;
      budget -= used;
      start_reason = ResultName(r);
      const bool converged = r == nlopt::SUCCESS || r == nlopt::FTOL_REACHED || r == nlopt::XTOL_REACHED;
      any_converged = any_converged || converged;
      const bool improved = !(f_run_start - f <= o.restart_min_improvement);
      if (algo->global || !converged || !improved || restarts >= o.max_restarts || budget < 2 * n + 2 ||
          res.interrupted) {
        break;
      }
      f_run_start = f;
      ++restarts;
    }
    reasons += (reasons.empty() ? "" : "; ") + std::string("start ") + std::to_string(s) + ": " + start_reason;
    if (restarts > 0) reasons += " after " + std::to_string(restarts) + " restart" + (restarts > 1 ? "s" : "");
  }
  res.u = ctx.best_u;
  res.final_objective = ctx.best;
  res.termination = reasons;
  res.converged = any_converged;
  res.evaluations = problem.evaluations() - evals0;
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace sinsid::solvers
