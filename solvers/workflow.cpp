// Identification workflow (include/sinsid/solvers/workflow.hpp); its outputs
// are solvers/identify_io.cpp.
#include "sinsid/solvers/workflow.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>

#include "sinsid/core/hash.hpp"

namespace sinsid::solvers {
namespace {

using ident::DriveCase;
using ident::ObjectiveKind;
using ident::Parameter;
using ident::Problem;

// In-motion heading search (replay.hpp heading_search): one search per drive
// at the start configuration, its choice held for every later replay, so that
// the objective cannot jump when a parameter step would flip the hypothesis,
// and the evaluations skip the bank (12 filters over 60 s).
void HoldHeadingHypothesis(DriveCase* c) {
  replay::ReplayConfig cfg = c->config;
  if (!cfg.heading_search || cfg.alignment_method == replay::AlignmentMethod::kStatic ||
      cfg.forced_heading_hypothesis >= 0) {
    return;
  }
  cfg.record_series = false;
  auto r = replay::Replay(*c->drive, cfg, nullptr);
  if (r && r->alignment.heading_search.ran) c->config.forced_heading_hypothesis = r->alignment.heading_search.chosen;
}

DriveMetrics Score(const DriveCase& c, replay::ReplayConfig cfg, const IdentifyOptions& o) {
  DriveMetrics m;
  m.drive = c.name;
  cfg.record_series = false;
  if (cfg.outages.empty() && cfg.outage_every_period_s <= 0 && o.qa_outage_every_period_s > 0) {
    cfg.outage_every_period_s = o.qa_outage_every_period_s;
    cfg.outage_every_length_s = o.qa_outage_every_length_s;
  }
  auto r = replay::Replay(*c.drive, cfg, c.reference);
  if (!r) {
    m.innovation_objective = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  m.innovation_objective = r->innovation_objective;
  m.rms_position_innovation_m = r->rms_position_innovation_m;
  m.rms_velocity_innovation_mps = r->rms_velocity_innovation_mps;
  m.outage_ds_rms_m = r->outage_ds_rms_m;
  m.outage_ds_max_m = r->outage_ds_max_m;
  m.truth_outage_ds_rms_m = r->truth_outage_ds_rms_m;
  m.updates_rejected = r->filter_stats.updates_rejected;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (const auto& oc : r->outages) {
    const bool scored = oc.gnss_epochs > 0;
    m.outages.push_back({oc.start_s, oc.length_s, scored ? oc.end_circular_error_m : kNaN,
                         scored ? oc.max_circular_error_m : kNaN});
  }
  double v2 = 0;
  int nv = 0;
  for (const auto& oc : r->outages) {
    if (oc.gnss_epochs == 0) continue;
    v2 += oc.end_velocity_error_enu_mps.head<2>().squaredNorm();
    ++nv;
  }
  m.outage_velocity_rms_mps = nv ? std::sqrt(v2 / nv) : 0.0;
  // Normalized innovations: RMS (1 if the filter's S is right) and lag-1
  // autocorrelation of the position ones (0 if white).
  double s2 = 0, num = 0, den = 0;
  int n = 0;
  const replay::InnovationRow* prev = nullptr;
  for (const auto& row : r->innovations) {
    if (row.outcome == static_cast<int>(filter::UpdateOutcome::kRejected)) continue;
    s2 += row.normalized.squaredNorm();
    n += 3;
    if (row.kind != 0) continue;
    den += row.normalized.squaredNorm();
    if (prev != nullptr && row.epoch == prev->epoch + 1) num += row.normalized.dot(prev->normalized);
    prev = &row;
  }
  m.normalized_innovation_rms = n ? std::sqrt(s2 / n) : 0.0;
  m.whiteness_lag1 = den > 0 ? num / den : 0.0;
  return m;
}

std::vector<Parameter> Subset(const std::vector<Parameter>& p, ident::ParamClass cls) {
  std::vector<Parameter> out;
  for (const auto& q : p) {
    if (q.def.cls == cls) out.push_back(q);
  }
  return out;
}

Expected<SolveResult> RunStage(const Problem& p, const std::string& solver, const IdentifyOptions& o,
                               const std::string& stage) {
  const Eigen::VectorXd u0 = p.StartPoint();
  if (solver == "ceres") {
    CeresOptions c = o.ceres;
    c.covariance = false;  // the workflow's posterior replaces it
    c.differences = o.differences;
    c.stop = o.stop;
    if (o.progress) c.progress = [&](const std::string&, const TraceEntry& t) { o.progress(stage + "/ceres", t); };
    return SolveWithCeres(p, u0, c);
  }
  NloptOptions n = o.nlopt;
  if (solver.rfind("nlopt:", 0) == 0) n.algorithm = solver.substr(6);
  n.stop = o.stop;
  if (o.progress) n.progress = [&](const std::string&, const TraceEntry& t) { o.progress(stage + "/nlopt", t); };
  return SolveWithNlopt(p, u0, n);
}

// Restricted (marginal) likelihood of the stochastic parameters theta. The
// joint maximum over theta and the deterministic parameters beta profiles
// beta out, and a profiled variance is biased low: the turn-on biases take
// each run's nearly constant Gauss-Markov level out of the data (docs
// section 4, 7.6). Integrating them out (Laplace) adds ln det A_bb(theta)
// to -2 ln L (Cox & Reid 1987: the adjusted profile likelihood; for linear
// nuisance parameters it is REML, Patterson & Thompson 1971), with A_bb the
// information of the turn-on biases b. One Newton step from the joint
// solution, on the profile of F = -2 ln L (Hessian 2 A_prof):
//   g_j = d ln det A_bb / d theta_j   (central differences, 2 h per theta_j)
//   dtheta = -A_prof^-1 g / 2,  A_prof = A_tt - A_tB A_BB^-1 A_Bt
//   dbeta = -A_BB^-1 A_Bt dtheta      (beta re-fitted to the new theta)
// with B all deterministic coordinates. The step is limited to 2 posterior
// sigmas per coordinate.
Status RestrictedLikelihoodStep(const Problem& full, const Eigen::VectorXd& u, const Eigen::MatrixXd& info,
                                const ident::Posterior& post, const IdentifyOptions& o, Eigen::VectorXd* du,
                                int64_t* sub_evals) {
  const int n = full.num_parameters();
  std::vector<int> T, B, b;
  std::vector<Parameter> bias_params;
  for (int i = 0; i < n; ++i) {
    const Parameter& q = full.parameters()[full.coordinates()[i].parameter];
    if (q.def.cls == ident::ParamClass::kStochastic) {
      T.push_back(i);
    } else {
      B.push_back(i);
      if (ident::IsTurnOnBias(q.def)) b.push_back(i);
    }
  }
  du->resize(0);
  if (T.empty() || b.empty()) return {};
  for (size_t k = 0; k < full.parameters().size(); ++k) {
    if (ident::IsTurnOnBias(full.parameters()[k].def)) bias_params.push_back(full.parameters()[k]);
  }
  ident::ObjectiveOptions oo = full.options();
  oo.kind = ObjectiveKind::kInnovationLikelihood;
  // ln det of the turn-on biases' information (with their priors) at a point.
  auto log_det_bias_info = [&](const Eigen::VectorXd& at_u, double* out) -> Status {
    std::vector<DriveCase> cs = full.drives();
    for (size_t d = 0; d < cs.size(); ++d) cs[d].config = full.ConfigAt(at_u, static_cast<int>(d));
    auto sp = Problem::Create(cs, bias_params, oo);
    if (!sp) return sp.error();
    const Eigen::VectorXd ub = sp->StartPoint();
    const ident::Evaluation at = sp->Evaluate(ub, true);
    if (!at.ok) return Error{ErrorCode::kNumerical, "identify", 0, "restricted likelihood", at.error};
    sp->FreezeGate(at);
    Eigen::MatrixXd J;
    std::vector<ident::Evaluation> plus, minus;  // minus stays empty for forward differences
    Eigen::VectorXd h;
    if (Status s = sp->Differentiate(o.differences, ub, o.posterior_step, at, &J, &plus, &minus, &h); !s) return s;
    const Eigen::MatrixXd Ib = ident::LikelihoodFisherInformation(*sp, at, plus, minus, h);
    *sub_evals += sp->evaluations();
    const Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (Ib + Ib.transpose()));
    if (llt.info() != Eigen::Success) return Error{ErrorCode::kNumerical, "identify", 0, "restricted likelihood",
                                                   "turn-on bias information not positive definite"};
    *out = 2.0 * llt.matrixLLT().diagonal().array().log().sum();
    return {};
  };
  const double step = o.restricted_likelihood_step;
  Eigen::VectorXd g(T.size());
  for (size_t a = 0; a < T.size(); ++a) {
    Eigen::VectorXd up = u, dn = u;
    up[T[a]] += step;
    dn[T[a]] -= step;
    double lp = 0, lm = 0;
    if (Status s = log_det_bias_info(up, &lp); !s) return s;
    if (Status s = log_det_bias_info(dn, &lm); !s) return s;
    g[static_cast<Eigen::Index>(a)] = (lp - lm) / (2.0 * step);
  }
  auto block = [&](const std::vector<int>& r, const std::vector<int>& c) {
    Eigen::MatrixXd M(r.size(), c.size());
    for (size_t i = 0; i < r.size(); ++i)
      for (size_t j = 0; j < c.size(); ++j) M(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = info(r[i], c[j]);
    return M;
  };
  const Eigen::MatrixXd Att = block(T, T), AtB = block(T, B), ABB = block(B, B);
  const Eigen::LDLT<Eigen::MatrixXd> lBB(ABB);
  const Eigen::MatrixXd Aprof = Att - AtB * lBB.solve(AtB.transpose());
  const Eigen::VectorXd dth = -0.5 * Aprof.ldlt().solve(g);
  const Eigen::VectorXd dbe = -lBB.solve(AtB.transpose() * dth);
  Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
  for (size_t a = 0; a < T.size(); ++a) d[T[a]] = dth[static_cast<Eigen::Index>(a)];
  for (size_t a = 0; a < B.size(); ++a) d[B[a]] = dbe[static_cast<Eigen::Index>(a)];
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const double s = std::sqrt(std::max(0.0, post.joint_covariance_u(i, i)));
    if (s > 0) worst = std::max(worst, std::abs(d[i]) / s);
  }
  if (worst > 2.0) d *= 2.0 / worst;
  *du = d;
  return {};
}

}  // namespace

Expected<IdentifyResult> Identify(const std::vector<DriveCase>& drives, const std::vector<DriveCase>& holdout,
                                  const std::vector<Parameter>& params, const IdentifyOptions& options) {
  // One primary-processing cache for every stage's problems (ident::PrimaryCache:
  // points that move only noise-model parameters skip primary processing).
  IdentifyOptions o = options;
  if (!o.objective_options.primary_cache) o.objective_options.primary_cache = std::make_shared<ident::PrimaryCache>();
  const auto t0 = std::chrono::steady_clock::now();
  IdentifyResult res;
  std::vector<DriveCase> cases = drives;  // configs move with the stages
  std::vector<DriveCase> held_out = holdout;
  for (auto& c : cases) HoldHeadingHypothesis(&c);
  for (auto& c : held_out) HoldHeadingHypothesis(&c);
  const bool auto_mode = o.solver == "auto";
  if (!auto_mode && o.solver != "ceres" && o.solver.rfind("nlopt:", 0) != 0) {
    return Error{ErrorCode::kBadUsage, "identify", 0, "--solver", "expected auto, ceres or nlopt:ALGORITHM"};
  }
  for (const auto& c : cases) res.before.push_back(Score(c, c.config, o));
  for (const auto& c : held_out) res.holdout_before.push_back(Score(c, c.config, o));

  ident::ObjectiveOptions likelihood = o.objective_options;
  likelihood.kind = ObjectiveKind::kInnovationLikelihood;
  int64_t evals = 0;
  double replay_s = 0;
  struct Plan {
    std::string stage, solver;
    std::vector<Parameter> params;
    ObjectiveKind kind;
  };
  // One stage: solve, move the drives' configs to the solution, record it.
  auto run = [&](const Plan& st) -> Status {
    ident::ObjectiveOptions oo = o.objective_options;
    oo.kind = st.kind;
    auto p = Problem::Create(cases, st.params, oo);
    if (!p) return p.error();
    auto s = RunStage(*p, st.solver, o, st.stage);
    if (!s) return s.error();
    p->Rebase(s->u);
    cases = p->drives();
    evals += p->evaluations();
    replay_s += p->replay_seconds();
    res.interrupted = res.interrupted || s->interrupted;
    // One label per solver coordinate (NAME, or NAME@DRIVE for a per-drive
    // parameter), so trace.csv has one column per coordinate.
    std::vector<std::string> labels;
    for (const auto& c : p->coordinates()) labels.push_back(c.label);
    res.stages.push_back({st.stage, ident::ToString(st.kind), std::move(labels), std::move(*s)});
    return {};
  };
  const auto S = Subset(params, ident::ParamClass::kStochastic);
  const auto D = Subset(params, ident::ParamClass::kDeterministic);
  if (auto_mode) {
    // Deterministic first: with the factory noise model the scale factors and
    // biases take up what they explain, so that the stochastic stage does not
    // turn unmodelled deterministic errors into drift (or drift into nothing).
    double previous = std::numeric_limits<double>::infinity();
    for (int round = 0; round < std::max(0, o.max_rounds) && !res.interrupted; ++round) {
      if (!D.empty()) {
        if (Status s = run({"deterministic", "ceres", D, ObjectiveKind::kInnovationLikelihood}); !s) return s.error();
      }
      if (!S.empty() && !res.interrupted) {
        if (Status s = run({"stochastic", "nlopt:" + o.nlopt.algorithm, S, ObjectiveKind::kInnovationLikelihood}); !s) {
          return s.error();
        }
      }
      res.rounds = round + 1;
      const double obj = res.stages.back().solve.final_objective;
      const double change = std::abs(previous - obj) / std::max(1.0, std::abs(obj));
      previous = obj;
      if (change < o.round_tolerance) break;
    }
    // The joint stage: the written point is a stationary point of the one
    // posterior over every parameter, not of one block given the others.
    const bool both = !S.empty() && !D.empty();
    if ((both || res.stages.empty()) && o.joint_stage && !res.interrupted) {
      if (Status s = run({"joint", "ceres", params, ObjectiveKind::kInnovationLikelihood}); !s) return s.error();
    }
  } else {
    if (Status s = run({"all", o.solver, params, o.objective}); !s) return s.error();
    res.rounds = 1;
  }

  // Posterior and the hold decisions, repeated at the written calibration
  // until no further parameter is held (each pass but the last holds at
  // least one more, so at most params.size() + 1 passes).
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<bool> held(params.size(), false);
  std::vector<std::string> reason(params.size());
  std::vector<bool> at_bound(params.size(), false);
  std::vector<double> estimate_when_held;  // per coordinate
  // What the pass that held a parameter saw (the numbers its reason quotes):
  // written to qa.json for it, so that the fields and the reason agree.
  std::vector<double> gain_when_held, sigma_when_held;  // per coordinate
  std::optional<Problem> full;
  ident::Posterior post;
  Eigen::VectorXd u;
  bool adjusted = !(o.restricted_likelihood && auto_mode);
  for (size_t pass = 0; pass <= params.size() + 1; ++pass) {
    full.reset();
    auto fp = Problem::Create(cases, params, likelihood);
    if (!fp) return fp.error();
    full.emplace(std::move(*fp));
    u = full->StartPoint();
    if (estimate_when_held.empty()) {
      estimate_when_held.assign(full->num_parameters(), 0.0);
      gain_when_held.assign(full->num_parameters(), 0.0);
      sigma_when_held.assign(full->num_parameters(), kInf);
    }
    if (res.interrupted) break;
    const ident::Evaluation at = full->Evaluate(u, true);
    if (!at.ok) return Error{ErrorCode::kNumerical, "identify", 0, "posterior", at.error};
    Eigen::MatrixXd J;
    std::vector<ident::Evaluation> plus, minus;  // minus stays empty for forward differences
    Eigen::VectorXd h;
    full->FreezeGate(at);  // derivatives of the smooth model: gate decisions held fixed
    if (Status s = full->Differentiate(o.differences, u, o.posterior_step, at, &J, &plus, &minus, &h); !s) {
      return s.error();
    }
    Eigen::MatrixXd scores;
    const Eigen::MatrixXd info = ident::LikelihoodFisherInformation(*full, at, plus, minus, h, o.hac_lag_epochs,
                                                                    o.robust_covariance ? &scores : nullptr);
    std::vector<bool> held_u(full->num_parameters());
    for (int i = 0; i < full->num_parameters(); ++i) held_u[i] = held[full->coordinates()[i].parameter];
    post = ident::MakePosterior(*full, u, info, held_u, 1e-12, o.robust_covariance ? &scores : nullptr);
    full->Unfreeze();
    evals += full->evaluations();
    replay_s += full->replay_seconds();
    res.hold_passes = static_cast<int>(pass) + 1;
    if (!adjusted) {
      // Once, at the joint solution: the restricted-likelihood step of the
      // stochastic parameters (RestrictedLikelihoodStep), then the posterior
      // again at the adjusted point.
      adjusted = true;
      Eigen::VectorXd du;
      int64_t sub_evals = 0;
      if (Status s = RestrictedLikelihoodStep(*full, u, info, post, o, &du, &sub_evals); !s) return s.error();
      evals += sub_evals;
      if (du.size() > 0 && du.squaredNorm() > 0) {
        const Eigen::VectorXd u2 = (u + du).cwiseMax(full->LowerBounds()).cwiseMin(full->UpperBounds());
        for (int i = 0; i < full->num_parameters(); ++i) {
          if (std::abs(du[i]) > 0) res.restricted_step.emplace_back(full->coordinates()[i].label, full->Value(u2, i) - full->Value(u, i));
        }
        full->Rebase(u2);
        cases = full->drives();
        continue;
      }
    }
    // Decide for every parameter still estimated (a per-drive parameter as a
    // whole: estimated for all drives or none).
    const Eigen::VectorXd lo = full->LowerBounds(), hi = full->UpperBounds();
    bool newly_held = false;
    for (size_t j = 0; j < params.size(); ++j) {
      if (held[j]) continue;
      const Parameter& q = params[j];
      std::string why;
      for (int i = 0; i < full->num_parameters() && why.empty(); ++i) {
        if (full->coordinates()[i].parameter != static_cast<int>(j)) continue;
        const std::string& label = full->coordinates()[i].label;
        const double tol = 1e-9 * std::max(1.0, std::abs(u[i]));
        const double value = full->Value(u, i);
        const double sig = post.sigma[i], gain = post.information_gain[i];
        const double hold_limit = q.def.hold_sigma > 0
                                      ? (q.def.transform == ident::Transform::kLog ? q.def.hold_sigma * value : q.def.hold_sigma)
                                      : kInf;
        char buf[320];
        if (u[i] <= lo[i] + tol || u[i] >= hi[i] - tol) {
          std::snprintf(buf, sizeof buf, "estimate %.6g %s of %s at its %s bound", value, q.def.unit.c_str(),
                        label.c_str(), u[i] <= lo[i] + tol ? "lower" : "upper");
          why = buf;
        } else if (!post.determined[i]) {
          why = "not determined by these drives (" + label + " has no prior and lies in a singular direction)";
        } else if (gain < o.min_information_gain) {
          std::snprintf(buf, sizeof buf,
                        "information gain %.3g < %.3g: posterior sigma %.4g %s of %s against prior sigma %.4g (%s)",
                        gain, o.min_information_gain, sig, q.def.unit.c_str(), label.c_str(),
                        q.prior ? q.prior->sigma : kInf, q.prior ? q.prior->source.c_str() : "none");
          why = buf;
        } else if (sig > hold_limit) {
          std::snprintf(buf, sizeof buf, "posterior sigma %.4g %s of %s above its hold_sigma %.4g", sig,
                        q.def.unit.c_str(), label.c_str(), hold_limit);
          why = buf;
        }
      }
      if (why.empty()) continue;
      held[j] = true;
      at_bound[j] = why.find(" bound") != std::string::npos && why.rfind("estimate ", 0) == 0;
      reason[j] = why;
      newly_held = true;
      for (int i = 0; i < full->num_parameters(); ++i) {
        if (full->coordinates()[i].parameter != static_cast<int>(j)) continue;
        estimate_when_held[i] = full->Value(u, i);
        gain_when_held[i] = post.information_gain[i];
        sigma_when_held[i] = post.sigma[i];
      }
    }
    if (!newly_held) break;
    // Held parameters go back to their factory values (the written
    // calibration); the next pass computes the posterior there. The others
    // keep the joint estimate: their sigma marginalizes the held ones, so
    // nothing is solved again conditionally on a held value as if it were exact.
    for (size_t j = 0; j < params.size(); ++j) {
      if (!held[j]) continue;
      for (size_t d = 0; d < cases.size(); ++d) {
        ident::SetValue(params[j].def, ident::GetValue(params[j].def, drives[d].config), &cases[d].config);
      }
    }
  }
  if (res.interrupted) {  // write the best point so far, every parameter held
    const int n = full->num_parameters();
    post.sigma = post.joint_sigma = Eigen::VectorXd::Constant(n, kInf);
    post.information_gain = Eigen::VectorXd::Zero(n);
    post.correlation = Eigen::MatrixXd::Identity(n, n);
    post.covariance_u = Eigen::MatrixXd::Identity(n, n);
    for (size_t j = 0; j < params.size(); ++j) {
      if (!held[j]) reason[j] = "identification interrupted before convergence (no posterior computed)";
      held[j] = true;
    }
    for (int i = 0; i < n; ++i) estimate_when_held[i] = full->Value(u, i);
  }
  res.correlation = post.correlation;
  res.rank = post.rank;
  res.condition_number = post.condition_number;

  // Results per coordinate; field configs per drive and for the unit.
  res.configs.clear();
  for (const auto& d : drives) res.configs.push_back(d.config);
  res.unit_config = drives.front().config;
  for (int i = 0; i < full->num_parameters(); ++i) {
    const auto& co = full->coordinates()[i];
    const Parameter& q = full->parameters()[co.parameter];
    ParameterResult pr;
    pr.name = co.label;
    pr.unit = q.def.unit;
    pr.drive = co.drive;
    pr.factory = q.factory;
    pr.updated = !held[co.parameter];
    pr.estimate = pr.updated ? full->Value(u, i) : estimate_when_held[i];
    pr.sigma = post.sigma[i];
    pr.joint_sigma = pr.updated ? post.joint_sigma[i] : sigma_when_held[i];
    pr.information_gain = pr.updated ? post.information_gain[i] : gain_when_held[i];
    pr.model_error_factor = post.model_error_factor.size() ? post.model_error_factor[i] : 1.0;
    pr.at_bound = at_bound[co.parameter];
    if (q.prior) {
      pr.prior_source = q.prior->source;
      pr.prior_value = q.prior->value;
      pr.prior_sigma = q.prior->sigma;
    }
    pr.reason = pr.updated ? std::string() : reason[co.parameter];
    pr.value = pr.updated ? pr.estimate : pr.factory;
    for (size_t d = 0; d < res.configs.size(); ++d) {
      if (co.drive < 0 || co.drive == static_cast<int>(d)) ident::SetValue(q.def, pr.value, &res.configs[d]);
    }
    if (co.drive < 0 && pr.updated) {
      ident::SetValue(q.def, pr.value, &res.unit_config);
      ident::SetStatedSigma(q.def, pr.sigma, &res.unit_config);
    }
    res.parameters.push_back(pr);
  }
  // Shared parts of per-drive parameters: the mean over the drives, with the
  // sigma of the mean from the covariance of the written calibration (which
  // holds each run's confounding with its own initial Gauss-Markov state).
  for (size_t j = 0; j < params.size() && !res.interrupted; ++j) {
    std::vector<int> idx;
    for (int i = 0; i < full->num_parameters(); ++i) {
      if (full->coordinates()[i].parameter == static_cast<int>(j) && full->coordinates()[i].drive >= 0) idx.push_back(i);
    }
    if (idx.empty() || held[j]) continue;
    const Parameter& q = params[j];
    const double m = static_cast<double>(idx.size());
    double mean = 0, var = 0;
    for (int a : idx) mean += full->Value(u, a) / m;
    for (int a : idx) {
      for (int b : idx) {
        var += post.covariance_u(a, b) * ident::ValuePerSolverUnit(q, u[a]) * ident::ValuePerSolverUnit(q, u[b]) / (m * m);
      }
    }
    ParameterResult pr;
    pr.name = q.def.name;
    pr.unit = q.def.unit;
    pr.shared_part = true;
    pr.factory = q.factory;
    pr.estimate = mean;
    pr.sigma = pr.joint_sigma = std::sqrt(std::max(0.0, var));
    if (q.prior) {
      pr.prior_source = q.prior->source;
      pr.prior_value = q.prior->value;
      pr.prior_sigma = q.prior->sigma;
    }
    pr.information_gain = q.prior && pr.sigma > 0 ? q.prior->sigma / pr.sigma : 0.0;
    pr.updated = pr.information_gain >= o.min_information_gain;
    if (!pr.updated) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "shared part of the per-drive values: sigma of their mean %.4g %s, information gain %.3g < %.3g "
                    "against the prior sigma %.4g",
                    pr.sigma, q.def.unit.c_str(), pr.information_gain, o.min_information_gain, pr.prior_sigma);
      pr.reason = buf;
      pr.sigma = pr.prior_sigma;
    }
    pr.value = pr.updated ? pr.estimate : pr.factory;
    if (pr.updated) {
      ident::SetValue(q.def, pr.value, &res.unit_config);
      ident::SetStatedSigma(q.def, pr.sigma, &res.unit_config);
    }
    res.parameters.push_back(pr);
  }
  for (size_t d = 0; d < drives.size(); ++d) res.after.push_back(Score(drives[d], res.configs[d], o));
  for (const auto& c : held_out) {
    replay::ReplayConfig cfg = c.config;
    for (const auto& pr : res.parameters) {
      if (pr.drive >= 0 || !pr.updated) continue;  // per-drive values do not transfer; shared parts do
      auto def = ident::LookupParameter(pr.name);
      if (def) ident::SetValue(*def, pr.value, &cfg);
    }
    res.holdout_after.push_back(Score(c, cfg, o));
  }
  res.evaluations = evals;
  res.replay_s = replay_s;
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace sinsid::solvers
