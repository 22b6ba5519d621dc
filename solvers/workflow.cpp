// Identification workflow and its outputs (include/sinsid/solvers/workflow.hpp).
#include "sinsid/solvers/workflow.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "sinsid/core/hash.hpp"

namespace sinsid::solvers {
namespace {

using ident::DriveCase;
using ident::ObjectiveKind;
using ident::Parameter;
using ident::Problem;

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

nlohmann::json Finite(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json MetricsJson(const DriveMetrics& m) {
  nlohmann::json outages = nlohmann::json::array();
  for (const auto& o : m.outages) {
    outages.push_back({{"start_s", o.start_s}, {"length_s", o.length_s}, {"ds_end_m", Finite(o.ds_end_m)},
                       {"ds_max_m", Finite(o.ds_max_m)}});
  }
  return {{"drive", m.drive},
          {"innovation_objective", m.innovation_objective},
          {"rms_position_innovation_m", m.rms_position_innovation_m},
          {"rms_velocity_innovation_mps", m.rms_velocity_innovation_mps},
          {"outage_ds_rms_m", m.outage_ds_rms_m},
          {"outage_ds_max_m", m.outage_ds_max_m},
          {"outage_velocity_rms_mps", m.outage_velocity_rms_mps},
          {"normalized_innovation_rms", m.normalized_innovation_rms},
          {"whiteness_lag1", m.whiteness_lag1},
          {"truth_outage_ds_rms_m", m.truth_outage_ds_rms_m},
          {"updates_rejected", m.updates_rejected},
          {"outages", outages}};
}

nlohmann::json ParamJson(const ParameterResult& p) {
  nlohmann::json j = {{"name", p.name},     {"unit", p.unit},         {"value", p.value},
                      {"estimate", p.estimate}, {"sigma", Finite(p.sigma)}, {"factory", p.factory},
                      {"delta", p.value - p.factory}, {"updated", p.updated}};
  if (p.drive >= 0) j["drive"] = p.drive;
  if (!p.updated) j["reason"] = p.reason;
  if (!p.prior_source.empty()) j["prior"] = {{"value", p.prior_value}, {"sigma", p.prior_sigma}, {"source", p.prior_source}};
  return j;
}

}  // namespace

Expected<IdentifyResult> Identify(const std::vector<DriveCase>& drives, const std::vector<DriveCase>& holdout,
                                  const std::vector<Parameter>& params, const IdentifyOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  IdentifyResult res;
  std::vector<DriveCase> cases = drives;  // configs move with the stages
  const bool auto_mode = o.solver == "auto";
  if (!auto_mode && o.solver != "ceres" && o.solver.rfind("nlopt:", 0) != 0) {
    return Error{ErrorCode::kBadUsage, "identify", 0, "--solver", "expected auto, ceres or nlopt:ALGORITHM"};
  }
  for (const auto& c : cases) res.before.push_back(Score(c, c.config, o));
  for (const auto& c : holdout) res.holdout_before.push_back(Score(c, c.config, o));

  ident::ObjectiveOptions likelihood = o.objective_options;
  likelihood.kind = ObjectiveKind::kInnovationLikelihood;
  double previous = std::numeric_limits<double>::infinity();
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
  const int rounds = auto_mode ? std::max(1, o.max_rounds) : 1;
  for (int round = 0; round < rounds && !res.interrupted; ++round) {
    std::vector<Plan> plan;
    if (auto_mode) {
      if (!S.empty()) plan.push_back({"stochastic", "nlopt:" + o.nlopt.algorithm, S, ObjectiveKind::kInnovationLikelihood});
      if (!D.empty()) plan.push_back({"deterministic", "ceres", D, ObjectiveKind::kResidualLeastSquares});
    } else {
      plan.push_back({"all", o.solver, params, o.objective});
    }
    for (const Plan& st : plan) {
      if (res.interrupted) break;
      if (Status s = run(st); !s) return s.error();
    }
    res.rounds = round + 1;
    if (!auto_mode || res.interrupted) break;
    // Convergence of the alternation: the likelihood of all parameters.
    auto full = Problem::Create(cases, params, likelihood);
    if (!full) return full.error();
    const ident::Evaluation e = full->Evaluate(full->StartPoint());
    evals += 1;
    if (!e.ok) return Error{ErrorCode::kNumerical, "identify", 0, "round", e.error};
    const double change = std::abs(previous - e.objective) / std::max(1.0, std::abs(e.objective));
    previous = e.objective;
    if (change < o.round_tolerance) break;
  }
  // Posterior over every parameter: Fisher information of the likelihood.
  auto full = Problem::Create(cases, params, likelihood);
  if (!full) return full.error();
  const Eigen::VectorXd u = full->StartPoint();
  const ident::Evaluation at = full->Evaluate(u, true);
  if (!at.ok) return Error{ErrorCode::kNumerical, "identify", 0, "posterior", at.error};
  ident::Posterior post;
  if (!res.interrupted) {
    Eigen::MatrixXd J;
    std::vector<ident::Evaluation> plus, minus;
    Eigen::VectorXd h;
    full->FreezeGate(at);  // derivatives of the smooth model: gate decisions held fixed
    if (Status s = full->Jacobian(u, o.posterior_step, &J, &plus, &minus, &h); !s) return s.error();
    const Eigen::MatrixXd info = ident::LikelihoodFisherInformation(*full, at, plus, minus, h);
    post = ident::MakePosterior(*full, u, info);
  } else {  // interrupted: write the best point so far, every parameter held
    const int n = full->num_parameters();
    post.sigma = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
    post.correlation = Eigen::MatrixXd::Identity(n, n);
    post.in_null_space.assign(n, false);
  }
  // Estimates: the components along undetermined directions stay at the
  // factory value (minimum-norm update, docs/identification.md section 4);
  // otherwise a parameter that only partly lies in such a direction would
  // carry the solver's arbitrary excursion along it with a finite sigma.
  Eigen::VectorXd u_est = u;
  if (!res.interrupted) {
    auto factory = Problem::Create(drives, params, likelihood);
    if (!factory) return factory.error();
    u_est = ident::RemoveUndetermined(*full, post, u, factory->StartPoint());
  }
  evals += full->evaluations();
  replay_s += full->replay_seconds();
  res.correlation = post.correlation;
  res.rank = post.rank;
  res.condition_number = post.condition_number;
  res.undetermined_directions.resize(full->num_parameters(), 0);
  res.undetermined_scale.resize(full->num_parameters());
  if (!res.interrupted) {
    res.undetermined_directions = post.null_scale.cwiseInverse().asDiagonal() * post.null_directions_u;
    for (int i = 0; i < full->num_parameters(); ++i) {
      const Parameter& q = full->parameters()[full->coordinates()[i].parameter];
      res.undetermined_scale[i] = post.null_scale[i] * ident::ValuePerSolverUnit(q, u_est[i]);
    }
  } else {
    res.undetermined_scale.setZero();
  }

  // Field configs: updated parameters at their estimate, held ones at factory.
  res.configs.clear();
  for (const auto& d : drives) res.configs.push_back(d.config);
  for (int i = 0; i < full->num_parameters(); ++i) {
    const auto& co = full->coordinates()[i];
    const Parameter& q = full->parameters()[co.parameter];
    ParameterResult pr;
    pr.name = co.label;
    pr.unit = q.def.unit;
    pr.drive = co.drive;
    pr.factory = q.factory;
    pr.estimate = full->Value(u_est, i);
    pr.sigma = post.sigma[i];
    if (q.prior) {
      pr.prior_source = q.prior->source;
      pr.prior_value = q.prior->value;
      pr.prior_sigma = q.prior->sigma;
    }
    const double limit = q.prior ? o.hold_prior_ratio * q.prior->sigma
                                 : (q.def.transform == ident::Transform::kLog ? q.def.hold_sigma * pr.estimate
                                                                              : q.def.hold_sigma);
    if (res.interrupted) {
      pr.reason = "identification interrupted before convergence (no posterior computed)";
    } else if (post.in_null_space[i] || !std::isfinite(pr.sigma)) {
      pr.reason = "not observable on these drives (information matrix rank deficient in this direction)";
    } else if (pr.sigma > limit) {
      pr.reason = "posterior sigma " + std::to_string(pr.sigma) + " " + q.def.unit + " above the hold threshold " +
                  std::to_string(limit) + " " + q.def.unit + (q.prior ? " (fraction of the prior sigma)" : "");
    } else {
      pr.updated = true;
    }
    pr.value = pr.updated ? pr.estimate : pr.factory;
    for (size_t d = 0; d < res.configs.size(); ++d) {
      if (co.drive < 0 || co.drive == static_cast<int>(d)) ident::SetValue(q.def, pr.value, &res.configs[d]);
    }
    res.parameters.push_back(pr);
  }
  for (size_t d = 0; d < drives.size(); ++d) res.after.push_back(Score(drives[d], res.configs[d], o));
  for (const auto& c : holdout) {
    replay::ReplayConfig cfg = c.config;
    for (const auto& pr : res.parameters) {
      if (pr.drive >= 0 || !pr.updated) continue;  // per-drive values do not transfer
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

nlohmann::json CalibrationJson(const IdentifyResult& r, const IdentifyOptions& o) {
  nlohmann::json j = replay::ToJson(r.configs.front());
  nlohmann::json ps = nlohmann::json::array();
  for (const auto& p : r.parameters) ps.push_back(ParamJson(p));
  j["identification"] = {{"schema_version", 1},
                         {"written_by", "sinsid identify"},
                         {"solver", o.solver},
                         {"note", "values of held parameters are the factory values; see qa.json"},
                         {"parameters", ps}};
  return j;
}

nlohmann::json QaJson(const IdentifyResult& r, const IdentifyOptions& o, const OutputContext& ctx) {
  nlohmann::json j;
  j["schema_version"] = 1;
  j["tool"] = {{"name", "sinsid"}, {"version", ctx.tool_version}, {"git_hash", ctx.git_hash}};
  nlohmann::json in = nlohmann::json::array();
  for (const auto& [path, sha] : ctx.inputs) in.push_back({{"path", path}, {"sha256", sha}});
  j["inputs"] = in;
  j["config_sha256"] = ctx.config_sha256;
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& s : r.stages) {
    nlohmann::json trace = nlohmann::json::array();
    for (const auto& t : s.solve.trace) {
      trace.push_back({{"iteration", t.iteration}, {"evaluations", t.evaluations}, {"objective", Finite(t.objective)},
                       {"best", Finite(t.best)}});
    }
    stages.push_back({{"stage", s.stage},
                      {"objective", s.objective},
                      {"parameters", s.parameters},
                      {"solver", s.solve.solver},
                      {"algorithm", s.solve.algorithm},
                      {"options", s.solve.options},
                      {"termination", s.solve.termination},
                      {"converged", s.solve.converged},
                      {"interrupted", s.solve.interrupted},
                      {"iterations", s.solve.iterations},
                      {"evaluations", s.solve.evaluations},
                      {"initial_objective", Finite(s.solve.initial_objective)},
                      {"final_objective", Finite(s.solve.final_objective)},
                      {"trace", trace}});
  }
  j["solver"] = {{"workflow", o.solver}, {"rounds", r.rounds}, {"interrupted", r.interrupted},
                 {"evaluations", r.evaluations}, {"stages", stages}};
  nlohmann::json ps = nlohmann::json::array();
  std::vector<std::string> names;
  for (const auto& p : r.parameters) {
    ps.push_back(ParamJson(p));
    names.push_back(p.name);
  }
  j["parameters"] = ps;
  nlohmann::json C = nlohmann::json::array();
  for (int i = 0; i < r.correlation.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (int k = 0; k < r.correlation.cols(); ++k) row.push_back(Finite(r.correlation(i, k)));
    C.push_back(row);
  }
  j["correlation"] = {{"names", names}, {"matrix", C}};
  j["posterior"] = {{"information", "expected Fisher information of the innovation likelihood (central differences)"},
                    {"rank", r.rank},
                    {"parameters", static_cast<int>(r.parameters.size())},
                    {"condition_number", Finite(r.condition_number)}};
  {
    nlohmann::json dirs = nlohmann::json::array(), scale = nlohmann::json::array();
    for (Eigen::Index k = 0; k < r.undetermined_directions.cols(); ++k) {
      nlohmann::json col = nlohmann::json::array();
      for (Eigen::Index i = 0; i < r.undetermined_directions.rows(); ++i) col.push_back(r.undetermined_directions(i, k));
      dirs.push_back(col);
    }
    for (Eigen::Index i = 0; i < r.undetermined_scale.size(); ++i) scale.push_back(Finite(r.undetermined_scale[i]));
    j["posterior"]["undetermined"] = {
        {"note", "direction k moves parameter i by scale[i] * directions[k][i] (edge unit); directions are "
                 "orthonormal; the estimates have no component along them (minimum-norm update)"},
        {"scale", scale},
        {"directions", dirs}};
  }
  nlohmann::json before = nlohmann::json::array(), after = nlohmann::json::array();
  for (const auto& m : r.before) before.push_back(MetricsJson(m));
  for (const auto& m : r.after) after.push_back(MetricsJson(m));
  j["metrics"] = {{"before", before}, {"after", after},
                  {"scoring_outages", {{"period_s", o.qa_outage_every_period_s}, {"length_s", o.qa_outage_every_length_s},
                                       {"note", "used only when a drive's config has no outages"}}}};
  if (!r.holdout_before.empty()) {
    nlohmann::json hb = nlohmann::json::array(), ha = nlohmann::json::array();
    for (const auto& m : r.holdout_before) hb.push_back(MetricsJson(m));
    for (const auto& m : r.holdout_after) ha.push_back(MetricsJson(m));
    j["cross_validation"] = {{"before", hb}, {"after", ha}};
  }
  // The only non-reproducible block: when and how long.
  nlohmann::json stage_wall = nlohmann::json::array();
  for (const auto& s : r.stages) stage_wall.push_back(s.solve.wall_s);
  j["run"] = {{"started_utc", ctx.started_utc},
              {"wall_s", r.wall_s},
              {"replay_s", r.replay_s},
              {"stage_wall_s", stage_wall},
              {"evaluations_per_s", r.wall_s > 0 ? r.evaluations / r.wall_s : 0.0}};
  return j;
}

Status WriteIdentifyOutputs(const IdentifyResult& r, const IdentifyOptions& o, const OutputContext& ctx,
                            const std::string& dir, bool overwrite) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return IoError(dir, "cannot create output folder: " + ec.message());
  const char* files[] = {"calibration.json", "qa.json", "trace.csv"};
  if (!overwrite) {
    for (const char* f : files) {
      if (fs::exists(fs::path(dir) / f)) return IoError((fs::path(dir) / f).string(), "exists (use --force to replace)");
    }
  }
  auto write = [&](const char* name, const std::string& text) -> Status {
    const fs::path p = fs::path(dir) / name;
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) return IoError(p.string(), "cannot write");
    return {};
  };
  if (Status s = write("calibration.json", CalibrationJson(r, o).dump(2) + "\n"); !s) return s;
  if (Status s = write("qa.json", QaJson(r, o, ctx).dump(2) + "\n"); !s) return s;
  std::string csv = "stage,iteration,evaluations,objective,best";
  for (const auto& s : r.stages) {
    for (const auto& p : s.parameters) csv += ",u:" + s.stage + ":" + p;
  }
  csv += "\n";
  // One block of rows per stage; the solver coordinates of that stage only.
  char buf[64];
  for (const auto& s : r.stages) {
    for (const auto& t : s.solve.trace) {
      csv += s.stage;
      for (double v : {static_cast<double>(t.iteration), static_cast<double>(t.evaluations), t.objective, t.best}) {
        std::snprintf(buf, sizeof buf, ",%.12g", v);
        csv += buf;
      }
      for (const auto& s2 : r.stages) {
        for (int i = 0; i < static_cast<int>(s2.parameters.size()); ++i) {
          if (&s2 == &s && i < t.u.size()) {
            std::snprintf(buf, sizeof buf, ",%.12g", t.u[i]);
            csv += buf;
          } else {
            csv += ",";
          }
        }
      }
      csv += "\n";
    }
  }
  return write("trace.csv", csv);
}

}  // namespace sinsid::solvers
