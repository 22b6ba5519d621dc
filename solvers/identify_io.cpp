// Outputs of the identification workflow: calibration.json, qa.json and
// trace.csv (include/sinsid/solvers/identify_io.hpp). The CLI, a service
// job and a fleet rank all write them through this file.
#include "sinsid/solvers/identify_io.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "sinsid/core/atomic_file.hpp"
#include "sinsid/ident/parameters.hpp"

namespace sinsid::solvers {
namespace {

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
  if (p.shared_part) j["shared_part_of_per_drive"] = true;
  j["joint_sigma"] = Finite(p.joint_sigma);
  j["information_gain"] = Finite(p.information_gain);
  j["model_error_factor"] = Finite(p.model_error_factor);
  j["at_bound"] = p.at_bound;
  if (!p.updated) j["reason"] = p.reason;
  if (!p.prior_source.empty()) j["prior"] = {{"value", p.prior_value}, {"sigma", p.prior_sigma}, {"source", p.prior_source}};
  return j;
}

}  // namespace

nlohmann::json CalibrationJson(const IdentifyResult& r, const IdentifyOptions& o) {
  nlohmann::json j = replay::ToJson(r.unit_config);
  nlohmann::json ps = nlohmann::json::array();
  for (const auto& p : r.parameters) ps.push_back(ParamJson(p));
  j["identification"] = {{"schema_version", 1},
                         {"written_by", "sinsid identify"},
                         {"solver", o.solver},
                         {"note", "values of held parameters are the factory values; per-drive values (drive) are "
                                  "not part of the unit calibration, their shared part is when updated; see qa.json"},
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
    if (!p.shared_part) names.push_back(p.name);  // the correlation rows are the solver coordinates
  }
  j["parameters"] = ps;
  nlohmann::json C = nlohmann::json::array();
  for (int i = 0; i < r.correlation.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (int k = 0; k < r.correlation.cols(); ++k) row.push_back(Finite(r.correlation(i, k)));
    C.push_back(row);
  }
  j["correlation"] = {{"names", names}, {"matrix", C}};
  j["posterior"] = {
      {"information", std::string("Laplace approximation at the written calibration: expected Fisher information of the "
                                  "innovation likelihood (") +
                          ident::ToString(o.differences) + " differences, gate decisions frozen) plus the prior information"},
      {"differences", ident::ToString(o.differences)},
      {"held_parameters", "written at their factory values with their prior sigma; marginalized in the covariance of "
                          "the others (their uncertainty is in the sigma of every parameter they correlate with)"},
      {"rule", "updated when information_gain = prior sigma / posterior sigma >= min_information_gain and the "
               "estimate is not at a bound; otherwise held at the factory value"},
      {"min_information_gain", o.min_information_gain},
      {"passes", r.hold_passes},
      {"restricted_likelihood_step", [&] {
         nlohmann::json st = nlohmann::json::object();
         for (const auto& [name, d] : r.restricted_step) st[name] = d;
         return st;
       }()},
      {"rank", r.rank},
      {"parameters", static_cast<int>(r.correlation.rows())},
      {"condition_number", Finite(r.condition_number)}};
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

report::ReportOptions RunReportOptions(const std::string& tool_version) {
  report::ReportOptions opt;
  opt.tool_version = tool_version;
  opt.solver_to_value = [](const std::string& name, double u, double* value) {
    auto def = ident::LookupParameter(name);
    if (!def) return false;
    ident::Parameter p;
    p.def = *def;
    *value = ident::FromSolver(p, u);
    return true;
  };
  return opt;
}

std::string TraceCsv(const IdentifyResult& r) {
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
  return csv;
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
  auto write = [&](const char* name, const std::string& text) {
    return core::WriteFileAtomic((fs::path(dir) / name).string(), text, overwrite);
  };
  if (Status s = write("calibration.json", CalibrationJson(r, o).dump(2) + "\n"); !s) return s;
  if (Status s = write("qa.json", QaJson(r, o, ctx).dump(2) + "\n"); !s) return s;
  return write("trace.csv", TraceCsv(r));
}

}  // namespace sinsid::solvers
