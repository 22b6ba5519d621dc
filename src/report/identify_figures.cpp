// Figures of an identification output folder (`sinsid identify -o DIR`:
// calibration.json, qa.json, trace.csv; docs/identification.md, schema
// schemas/identify-qa.schema.json): objective per iteration, parameter
// trajectories, before/after dS per outage, factory vs field values with
// sigma, the correlation matrix and the held parameters (docs/report.md §3).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <set>

#include "report/json_check.hpp"
#include "report/report_internal.hpp"

namespace sinsid::report::internal {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* kBefore = "#9ecae1";
const char* kBeforeDark = "#1f77b4";
const char* kAfter = "#fcae91";
const char* kAfterDark = "#d62728";

std::string Fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
double Num(const json& j, double fallback = kNaN) { return j.is_number() ? j.get<double>() : fallback; }

// ---- Reader -------------------------------------------------------------------
Status CheckMetrics(const JsonFile& q, const json& arr, const std::string& at) {
  for (size_t d = 0; d < arr.size(); ++d) {
    const std::string a = at + "[" + std::to_string(d) + "]";
    const json& m = arr[d];
    if (!m.is_object()) return BadInput(q.path, 0, a, "expected an object");
    if (Status s = q.Need(m, a, "drive", JType::kString); !s) return s;
    for (const char* k : {"innovation_objective"}) {
      if (Status s = q.Need(m, a, k, JType::kNumberOrNull); !s) return s;
    }
    for (const char* k : {"rms_position_innovation_m", "rms_velocity_innovation_mps", "outage_ds_rms_m", "outage_ds_max_m",
                          "normalized_innovation_rms", "whiteness_lag1"}) {
      if (Status s = q.Need(m, a, k, JType::kNumber); !s) return s;
    }
    if (Status s = q.May(m, a, "outages", JType::kArray); !s) return s;
    if (m.contains("outages")) {
      for (size_t k = 0; k < m["outages"].size(); ++k) {
        const std::string o = a + ".outages[" + std::to_string(k) + "]";
        for (const char* f : {"start_s", "length_s"}) {
          if (Status s = q.Need(m["outages"][k], o, f, JType::kNumber); !s) return s;
        }
        for (const char* f : {"ds_end_m", "ds_max_m"}) {
          if (Status s = q.Need(m["outages"][k], o, f, JType::kNumberOrNull); !s) return s;
        }
      }
    }
  }
  return {};
}

Status CheckQa(const JsonFile& q) {
  const json& r = q.root;
  if (Status s = q.Need(r, "", "schema_version", JType::kInteger); !s) return s;
  if (r["schema_version"] != 1) return BadInput(q.path, 0, "schema_version", "unsupported version (this report reads 1)");
  if (Status s = q.Need(r, "", "tool", JType::kObject); !s) return s;
  for (const char* k : {"version", "git_hash"}) {
    if (Status s = q.Need(r["tool"], "tool", k, JType::kString); !s) return s;
  }
  if (Status s = q.Need(r, "", "inputs", JType::kArray); !s) return s;
  for (size_t i = 0; i < r["inputs"].size(); ++i) {
    for (const char* k : {"path", "sha256"}) {
      if (Status s = q.Need(r["inputs"][i], "inputs[" + std::to_string(i) + "]", k, JType::kString); !s) return s;
    }
  }
  if (Status s = q.Need(r, "", "solver", JType::kObject); !s) return s;
  const json& sv = r["solver"];
  if (Status s = q.Need(sv, "solver", "workflow", JType::kString); !s) return s;
  if (Status s = q.Need(sv, "solver", "evaluations", JType::kInteger); !s) return s;
  if (Status s = q.Need(sv, "solver", "interrupted", JType::kBool); !s) return s;
  if (Status s = q.Need(sv, "solver", "stages", JType::kArray); !s) return s;
  for (size_t i = 0; i < sv["stages"].size(); ++i) {
    const std::string a = "solver.stages[" + std::to_string(i) + "]";
    const json& st = sv["stages"][i];
    for (const char* k : {"stage", "objective", "solver", "algorithm", "termination"}) {
      if (Status s = q.Need(st, a, k, JType::kString); !s) return s;
    }
    for (const char* k : {"iterations", "evaluations"}) {
      if (Status s = q.Need(st, a, k, JType::kInteger); !s) return s;
    }
    if (Status s = q.Need(st, a, "converged", JType::kBool); !s) return s;
    if (Status s = q.Need(st, a, "parameters", JType::kArray); !s) return s;
    for (const char* k : {"initial_objective", "final_objective"}) {
      if (Status s = q.Need(st, a, k, JType::kNumberOrNull); !s) return s;
    }
  }
  if (Status s = q.Need(r, "", "parameters", JType::kArray); !s) return s;
  for (size_t i = 0; i < r["parameters"].size(); ++i) {
    const std::string a = "parameters[" + std::to_string(i) + "]";
    const json& p = r["parameters"][i];
    for (const char* k : {"name", "unit"}) {
      if (Status s = q.Need(p, a, k, JType::kString); !s) return s;
    }
    for (const char* k : {"value", "factory"}) {
      if (Status s = q.Need(p, a, k, JType::kNumber); !s) return s;
    }
    if (Status s = q.May(p, a, "estimate", JType::kNumber); !s) return s;
    if (Status s = q.Need(p, a, "sigma", JType::kNumberOrNull); !s) return s;
    if (Status s = q.Need(p, a, "updated", JType::kBool); !s) return s;
    if (!p["updated"].get<bool>()) {
      if (Status s = q.Need(p, a, "reason", JType::kString); !s) return s;
    }
    if (Status s = q.May(p, a, "prior", JType::kObject); !s) return s;
    if (p.contains("prior")) {
      for (const char* k : {"value", "sigma"}) {
        if (Status s = q.Need(p["prior"], a + ".prior", k, JType::kNumber); !s) return s;
      }
      if (Status s = q.Need(p["prior"], a + ".prior", "source", JType::kString); !s) return s;
    }
  }
  if (Status s = q.Need(r, "", "correlation", JType::kObject); !s) return s;
  const json& c = r["correlation"];
  if (Status s = q.Need(c, "correlation", "names", JType::kArray); !s) return s;
  if (Status s = q.Need(c, "correlation", "matrix", JType::kArray); !s) return s;
  const size_t n = c["names"].size();
  if (c["matrix"].size() != n) {
    return BadInput(q.path, 0, "correlation.matrix", std::to_string(c["matrix"].size()) + " rows for " + std::to_string(n) + " names");
  }
  for (size_t i = 0; i < n; ++i) {
    const std::string a = "correlation.matrix[" + std::to_string(i) + "]";
    if (!c["matrix"][i].is_array() || c["matrix"][i].size() != n) {
      return BadInput(q.path, 0, a, "expected an array of " + std::to_string(n) + " values");
    }
    for (size_t k = 0; k < n; ++k) {
      if (!IsType(c["matrix"][i][k], JType::kNumberOrNull)) {
        return BadInput(q.path, 0, a + "[" + std::to_string(k) + "]", "expected a number or null");
      }
    }
    if (!c["names"][i].is_string()) return BadInput(q.path, 0, "correlation.names[" + std::to_string(i) + "]", "expected a string");
  }
  if (Status s = q.Need(r, "", "posterior", JType::kObject); !s) return s;
  if (Status s = q.Need(r, "", "metrics", JType::kObject); !s) return s;
  for (const char* k : {"before", "after"}) {
    if (Status s = q.Need(r["metrics"], "metrics", k, JType::kArray); !s) return s;
    if (Status s = CheckMetrics(q, r["metrics"][k], std::string("metrics.") + k); !s) return s;
  }
  if (r["metrics"]["before"].size() != r["metrics"]["after"].size()) {
    return BadInput(q.path, 0, "metrics.after", "not one entry per drive of metrics.before");
  }
  if (Status s = q.May(r, "", "cross_validation", JType::kObject); !s) return s;
  if (r.contains("cross_validation")) {
    for (const char* k : {"before", "after"}) {
      if (Status s = q.Need(r["cross_validation"], "cross_validation", k, JType::kArray); !s) return s;
      if (Status s = CheckMetrics(q, r["cross_validation"][k], std::string("cross_validation.") + k); !s) return s;
    }
  }
  if (Status s = q.Need(r, "", "run", JType::kObject); !s) return s;
  if (Status s = q.Need(r["run"], "run", "wall_s", JType::kNumber); !s) return s;
  return {};
}

// The stage blocks of trace.csv (rows in file order).
struct StageRows {
  std::string stage;
  std::vector<size_t> rows;
};
std::vector<StageRows> Stages(const CsvTable& t) {
  std::vector<StageRows> out;
  const size_t sc = *t.Find("stage");
  for (size_t i = 0; i < t.rows(); ++i) {
    const std::string& s = t.text[sc][i];
    if (out.empty() || out.back().stage != s) out.push_back({s, {}});
    out.back().rows.push_back(i);
  }
  return out;
}

const json* ParamByName(const IdentifyRun& r, const std::string& name) {
  for (const auto& p : r.qa["parameters"]) {
    if (p["name"] == name) return &p;
  }
  return nullptr;
}

// ---- Objective per iteration --------------------------------------------------
FigureDefT<IdentifyRun> ObjectiveDef(size_t stage_index) {
  const std::string id = "objective_" + std::to_string(stage_index + 1);
  return {id, "Solver", "Objective per iteration, stage " + std::to_string(stage_index + 1),
          [stage_index, id](const IdentifyRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            const auto stages = Stages(r.trace);
            if (stage_index >= stages.size()) return Omit("trace.csv has no rows for this stage");
            const auto& st = stages[stage_index];
            const size_t ic = *r.trace.Find("iteration"), oc = *r.trace.Find("objective"), bc = *r.trace.Find("best");
            std::vector<double> it, obj, best;
            bool ascending = true;
            for (size_t k = 0; k < st.rows.size(); ++k) {
              const double x = r.trace.num[ic][st.rows[k]];
              if (!std::isfinite(x) || (!it.empty() && !(x > it.back()))) ascending = false;
              it.push_back(x);
              obj.push_back(r.trace.num[oc][st.rows[k]]);
              best.push_back(r.trace.num[bc][st.rows[k]]);
            }
            // Multi-start solvers restart their iteration count: use the trace row then.
            if (!ascending) {
              for (size_t k = 0; k < it.size(); ++k) it[k] = static_cast<double>(k + 1);
            }
            const std::string p = "trace." + std::to_string(stage_index + 1) + ".";
            if (Status s = cs.Add(p + "it", it, 1.0); !s) return s.error();
            if (Status s = cs.Add(p + "obj", obj, 1e-6); !s) return s.error();
            if (Status s = cs.Add(p + "best", best, 1e-6); !s) return s.error();
            std::string note, objective_kind = "objective";
            const json& stages_qa = r.qa["solver"]["stages"];
            if (stage_index < stages_qa.size()) {
              const json& sq = stages_qa[stage_index];
              objective_kind = sq["objective"].get<std::string>();
              note = "Stage '" + st.stage + "': " + sq["solver"].get<std::string>() + " " + sq["algorithm"].get<std::string>() +
                     " on " + std::to_string(sq["parameters"].size()) + " parameter(s), objective " + objective_kind +
                     "; termination: " + sq["termination"].get<std::string>() + ". One point per solver iteration " +
                     "(trace.csv); 'best' is the lowest objective so far.";
            }
            json f = FigureSpec(id, "time", "Objective per iteration, stage '" + st.stage + "' (" + objective_kind + ")",
                                ascending ? "iteration" : "trace row (iteration count restarts)", objective_kind + " (-)", note);
            f["sync"] = "iter-" + st.stage;
            f["series"].push_back(SeriesSpec("objective", p + "it", p + "obj", kBeforeDark, true));
            f["series"].push_back(SeriesSpec("best so far", p + "it", p + "best", kAfterDark));
            return Show(f);
          }};
}

// ---- Parameter trajectories ---------------------------------------------------
FigureDefT<IdentifyRun> TrajectoryDef(size_t stage_index, size_t coord, std::string column) {
  const std::string id = "trajectory_" + std::to_string(stage_index + 1) + "_" + std::to_string(coord + 1);
  std::string name = column.substr(column.find(':', 2) + 1);  // u:STAGE:NAME
  return {id, "Parameter trajectories", "Trajectory of " + name,
          [stage_index, id, column, name](const IdentifyRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            const auto stages = Stages(r.trace);
            if (stage_index >= stages.size()) return Omit("trace.csv has no rows for this stage");
            const auto& st = stages[stage_index];
            const size_t uc = *r.trace.Find(column);
            const size_t ic = *r.trace.Find("iteration");
            // Column label: NAME, or NAME@DRIVE for a per-drive coordinate (as in qa.json).
            const std::string pname = name.substr(0, name.find('@'));
            const json* qp = ParamByName(r, name);
            std::vector<double> it, v;
            bool physical = static_cast<bool>(r.to_value), ascending = true;
            for (size_t k = 0; k < st.rows.size(); ++k) {
              const double u = r.trace.num[uc][st.rows[k]], x = r.trace.num[ic][st.rows[k]];
              if (!std::isfinite(x) || (!it.empty() && !(x > it.back()))) ascending = false;
              it.push_back(x);
              double val = u;
              if (physical && std::isfinite(u) && !r.to_value(pname, u, &val)) physical = false;
              v.push_back(val);
            }
            if (!physical) {  // unknown name (or no transform given): the solver coordinate itself
              for (size_t k = 0; k < st.rows.size(); ++k) v[k] = r.trace.num[uc][st.rows[k]];
            }
            if (!ascending) {
              for (size_t k = 0; k < it.size(); ++k) it[k] = static_cast<double>(k + 1);
            }
            const std::string unit = qp ? (*qp)["unit"].get<std::string>() : "?";
            const std::string p = "traj." + std::to_string(stage_index + 1) + "." + column;
            if (Status s = cs.Add("trace." + std::to_string(stage_index + 1) + ".it", it, 1.0); !s) return s.error();
            if (Status s = cs.Add(p, v, 1e-9); !s) return s.error();
            std::string note = physical ? "Value in its unit at each solver iteration (trace.csv solver coordinate u mapped "
                                          "back: u = ln(value) for log parameters, u = value / typical for linear ones)."
                                        : "Solver coordinate u as written in trace.csv (no transform known for this name).";
            json f = FigureSpec(id, "time", name + ": value per iteration, stage '" + st.stage + "'",
                                ascending ? "iteration" : "trace row", physical ? pname + " (" + unit + ")" : "solver coordinate u",
                                note);
            f["sync"] = "iter-" + st.stage;
            f["height"] = 200;
            f["series"].push_back(SeriesSpec("value", "trace." + std::to_string(stage_index + 1) + ".it", p, kBeforeDark, true));
            if (physical && qp) {
              json h = json::array();
              h.push_back({{"y", (*qp)["factory"]}, {"label", "factory " + Fmt("%.6g", (*qp)["factory"].get<double>())}});
              if ((*qp)["updated"].get<bool>()) {
                h.push_back({{"y", (*qp)["value"]},
                             {"label", "field value " + Fmt("%.6g", (*qp)["value"].get<double>())},
                             {"color", kAfterDark}});
              }
              f["hlines"] = h;
            }
            return Show(f);
          }};
}

// ---- Before/after dS per outage -----------------------------------------------
FigureDefT<IdentifyRun> OutageDef(bool holdout, size_t drive) {
  const std::string id = std::string(holdout ? "holdout_ds_" : "outage_ds_") + std::to_string(drive + 1);
  return {id, "Before / after", std::string(holdout ? "Hold-out drive " : "Drive ") + std::to_string(drive + 1) + ": dS per outage",
          [holdout, drive, id](const IdentifyRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            const json& blk = holdout ? r.qa["cross_validation"] : r.qa["metrics"];
            const json& b = blk["before"][drive];
            const json& a = blk["after"][drive];
            if (!b.contains("outages") || !a.contains("outages")) {
              return Omit("qa.json has no per-outage metrics (metrics.before[].outages: written by sinsid identify since "
                          "per-outage scoring; rerun the identification)");
            }
            const json &bo = b["outages"], &ao = a["outages"];
            if (bo.empty()) return Omit("no outage was scored on this drive (metrics outages is empty)");
            std::vector<double> idx, be, bm, ae, am;
            std::string windows;
            for (size_t k = 0; k < bo.size(); ++k) {
              idx.push_back(static_cast<double>(k + 1));
              be.push_back(Num(bo[k]["ds_end_m"]));
              bm.push_back(Num(bo[k]["ds_max_m"]));
              // The same windows before and after (same config outages): matched by index.
              ae.push_back(k < ao.size() ? Num(ao[k]["ds_end_m"]) : kNaN);
              am.push_back(k < ao.size() ? Num(ao[k]["ds_max_m"]) : kNaN);
              windows += (k ? "; " : "") + std::to_string(k + 1) + ": " + Fmt("%.0f", bo[k]["start_s"].get<double>()) + " s + " +
                         Fmt("%.0f", bo[k]["length_s"].get<double>()) + " s";
            }
            const std::string p = id + ".";
            for (const auto& [n, v] : {std::pair{"i", &idx}, {"be", &be}, {"bm", &bm}, {"ae", &ae}, {"am", &am}}) {
              if (Status s = cs.Add(p + n, *v, n[0] == 'i' ? 1.0 : 1e-3); !s) return s.error();
            }
            char head[256];
            std::snprintf(head, sizeof head, "End-of-outage dS RMS %.2f m -> %.2f m, max %.2f m -> %.2f m. ",
                          b["outage_ds_rms_m"].get<double>(), a["outage_ds_rms_m"].get<double>(),
                          b["outage_ds_max_m"].get<double>(), a["outage_ds_max_m"].get<double>());
            json f = FigureSpec(id, "bars",
                                std::string(holdout ? "Hold-out drive " : "Drive ") + std::to_string(drive + 1) + " (" +
                                    fs::path(b["drive"].get<std::string>()).filename().string() +
                                    "): circular error dS per outage, factory vs field calibration",
                                "outage", "dS (m)",
                                std::string(head) + "dS of the paper (INS at the antenna vs GNSS) replayed with the starting "
                                "(factory) and the field calibration. Windows: " + windows + ".");
            f["paper"] = "Fig. 19";
            f["series"].push_back(SeriesSpec("end, factory", p + "i", p + "be", kBeforeDark));
            f["series"].push_back(SeriesSpec("end, field", p + "i", p + "ae", kAfterDark));
            f["series"].push_back(SeriesSpec("max, factory", p + "i", p + "bm", kBefore));
            f["series"].push_back(SeriesSpec("max, field", p + "i", p + "am", kAfter));
            return Show(f);
          }};
}

Expected<FigureResult> MetricsTable(const IdentifyRun& r, ColumnStore&) {
  json f = FigureSpec("metrics_table", "table", "Replay metrics before (factory) and after (field calibration)", "", "",
                      "Scored by replaying each drive with the starting and the field configs (qa.json metrics; "
                      "cross_validation for hold-out drives).");
  f["header"] = {"drive", "metric", "factory", "field", "change"};
  json rows = json::array();
  const struct { const char* key; const char* label; const char* fmt; } kM[] = {
      {"outage_ds_rms_m", "outage dS RMS (m)", "%.3f"},
      {"outage_ds_max_m", "outage dS max (m)", "%.3f"},
      {"truth_outage_ds_rms_m", "outage dS RMS vs truth (m)", "%.3f"},
      {"outage_velocity_rms_mps", "outage-end velocity error RMS (m/s)", "%.4f"},
      {"rms_position_innovation_m", "position innovation RMS (m)", "%.3f"},
      {"rms_velocity_innovation_mps", "velocity innovation RMS (m/s)", "%.4f"},
      {"normalized_innovation_rms", "normalized innovation RMS (1 = consistent)", "%.4f"},
      {"whiteness_lag1", "lag-1 autocorrelation of normalized innovations", "%.4f"},
      {"innovation_objective", "innovation objective", "%.2f"},
      {"updates_rejected", "updates rejected", "%.0f"}};
  auto block = [&](const json& blk, const std::string& tag) {
    for (size_t d = 0; d < blk["before"].size(); ++d) {
      const json &b = blk["before"][d], &a = blk["after"][d];
      const std::string drive = tag + fs::path(b["drive"].get<std::string>()).filename().string();
      for (const auto& m : kM) {
        const double vb = b.contains(m.key) ? Num(b[m.key]) : kNaN, va = a.contains(m.key) ? Num(a[m.key]) : kNaN;
        if (std::string(m.key) == "truth_outage_ds_rms_m" && (vb < 0 || va < 0)) continue;  // -1: no truth
        if (!std::isfinite(vb) && !std::isfinite(va)) continue;
        rows.push_back({drive, m.label, Fmt(m.fmt, vb), Fmt(m.fmt, va), Fmt("%+.4g", va - vb)});
      }
    }
  };
  block(r.qa["metrics"], "");
  if (r.qa.contains("cross_validation")) block(r.qa["cross_validation"], "hold-out: ");
  f["rows"] = rows;
  f["series"].push_back({{"label", "rows"}, {"n", rows.size()}});
  return Show(f);
}

// ---- Factory vs field values with sigma --------------------------------------------
Expected<FigureResult> ParamsFigure(const IdentifyRun& r, ColumnStore&) {
  json f = FigureSpec("parameters", "params", "Factory vs field values with +-1 sigma, per parameter", "", "",
                      "Per row its own scale. Black tick: factory (starting) value; dot with bar: the estimate +-1 posterior "
                      "sigma (inverse Fisher information), blue when updated into the field calibration, grey when held at the "
                      "factory value; orange band: prior +-1 sigma.");
  json rows = json::array();
  for (const auto& p : r.qa["parameters"]) {
    json row = {{"name", p["name"]},
                {"unit", p["unit"]},
                {"factory", p["factory"]},
                {"value", p["value"]},
                {"estimate", p.contains("estimate") ? p["estimate"] : p["value"]},
                {"sigma", p["sigma"]},
                {"updated", p["updated"]}};
    if (p.contains("prior")) row["prior"] = p["prior"];
    rows.push_back(row);
  }
  if (rows.empty()) return Omit("qa.json lists no parameters");
  f["rows"] = rows;
  f["series"].push_back({{"label", "parameters"}, {"n", rows.size()}});
  return Show(f);
}

Expected<FigureResult> CorrelationFigure(const IdentifyRun& r, ColumnStore&) {
  const json& c = r.qa["correlation"];
  size_t finite = 0;
  for (const auto& row : c["matrix"]) {
    for (const auto& v : row) finite += v.is_number() ? 1 : 0;
  }
  if (c["names"].empty()) return Omit("qa.json correlation matrix is empty");
  const json& post = r.qa["posterior"];
  std::string note = "Posterior correlation of the parameters (from the Fisher information of the innovation likelihood). ";
  if (post.contains("rank") && post.contains("parameters")) {
    note += "Information rank " + std::to_string(post.value("rank", 0)) + " of " + std::to_string(post.value("parameters", 0));
    if (post.contains("condition_number") && post["condition_number"].is_number()) {
      note += ", condition number " + Fmt("%.3g", post["condition_number"].get<double>());
    }
    note += ". ";
  }
  note += "|rho| near 1: the drives cannot separate the two parameters. Blank cells: undetermined.";
  json f = FigureSpec("correlation", "heatmap", "Correlation matrix of the identified parameters", "", "", note);
  f["names"] = c["names"];
  f["matrix"] = c["matrix"];
  f["series"].push_back({{"label", "correlation"}, {"n", finite}});
  return Show(f);
}

Expected<FigureResult> HeldTable(const IdentifyRun& r, ColumnStore&) {
  json rows = json::array();
  for (const auto& p : r.qa["parameters"]) {
    if (p["updated"].get<bool>()) continue;
    rows.push_back({p["name"], p["unit"], Fmt("%.6g", p.contains("estimate") ? Num(p["estimate"]) : Num(p["value"])),
                    p["sigma"].is_number() ? Fmt("%.4g", p["sigma"].get<double>()) : std::string("undetermined"),
                    Fmt("%.6g", p["factory"].get<double>()), p["reason"]});
  }
  if (rows.empty()) return Omit("no parameter was held: every estimate went into the field calibration");
  json f = FigureSpec("held", "table", "Parameters held at their factory value, and why", "", "",
                      "Held: the posterior sigma is above the hold threshold (hold_sigma, or a fraction of the prior sigma), "
                      "the direction is unobservable, or the run was interrupted (docs/identification.md).");
  f["header"] = {"parameter", "unit", "estimate", "sigma", "factory (kept)", "reason"};
  f["rows"] = rows;
  f["series"].push_back({{"label", "held"}, {"n", rows.size()}});
  return Show(f);
}

}  // namespace

Expected<IdentifyRun> ReadIdentifyRun(const std::string& dir) {
  const fs::path d(dir);
  std::string missing;
  for (const char* f : {"calibration.json", "qa.json", "trace.csv"}) {
    if (!fs::exists(d / f)) missing += std::string(missing.empty() ? "" : ", ") + f;
  }
  if (!missing.empty()) return IoError(dir, "incomplete identify output folder: missing " + missing);
  IdentifyRun r;
  r.dir = dir;
  auto q = ReadJsonFile((d / "qa.json").string());
  if (!q) return q.error();
  if (Status s = CheckQa(*q); !s) return s.error();
  r.qa = std::move(q->root);
  auto c = ReadJsonFile((d / "calibration.json").string());
  if (!c) return c.error();
  if (Status s = c->Need(c->root, "", "identification", JType::kObject); !s) return s.error();
  r.calibration = std::move(c->root);
  auto t = ReadCsv((d / "trace.csv").string(), {"stage", "iteration", "evaluations", "objective", "best"}, {"stage"});
  if (!t) return t.error();
  r.trace = std::move(*t);
  // Every stage of trace.csv must be one of qa.json's, in the same order.
  const auto stages = Stages(r.trace);
  const json& sq = r.qa["solver"]["stages"];
  for (size_t i = 0; i < stages.size(); ++i) {
    if (i >= sq.size() || sq[i]["stage"] != stages[i].stage) {
      return BadInput(r.trace.path, static_cast<int64_t>(stages[i].rows.front()) + 2, "stage",
                      "'" + stages[i].stage + "' is not stage " + std::to_string(i + 1) + " of qa.json solver.stages");
    }
  }
  return r;
}

// The list depends on the run: one objective figure per stage, one trajectory
// per trace column, one dS figure per drive.
std::vector<FigureDefT<IdentifyRun>> IdentifyFigures(const IdentifyRun& r) {
  std::vector<FigureDefT<IdentifyRun>> d;
  d.push_back({"parameters", "Parameters", "Factory vs field values", ParamsFigure});
  d.push_back({"held", "Parameters", "Held parameters", HeldTable});
  d.push_back({"correlation", "Parameters", "Correlation matrix", CorrelationFigure});
  for (size_t i = 0; i < r.qa["metrics"]["before"].size(); ++i) d.push_back(OutageDef(false, i));
  if (r.qa.contains("cross_validation")) {
    for (size_t i = 0; i < r.qa["cross_validation"]["before"].size(); ++i) d.push_back(OutageDef(true, i));
  }
  d.push_back({"metrics_table", "Before / after", "Replay metrics", MetricsTable});
  const auto stages = Stages(r.trace);
  for (size_t i = 0; i < stages.size(); ++i) d.push_back(ObjectiveDef(i));
  for (size_t i = 0; i < stages.size(); ++i) {
    const std::string prefix = "u:" + stages[i].stage + ":";
    size_t k = 0;
    for (const auto& h : r.trace.header) {
      if (h.rfind(prefix, 0) != 0) continue;
      d.push_back(TrajectoryDef(i, k, h));
      ++k;
    }
  }
  return d;
}

nlohmann::json IdentifySummaryTable(const IdentifyRun& r, const std::string& tool_version) {
  const json& q = r.qa;
  json rows = json::array();
  auto add = [&](const std::string& k, const std::string& v) { rows.push_back({k, v}); };
  std::string drives;
  for (const auto& m : q["metrics"]["before"]) drives += (drives.empty() ? "" : "; ") + m["drive"].get<std::string>();
  add("Drives", drives);
  if (q.contains("cross_validation")) {
    std::string h;
    for (const auto& m : q["cross_validation"]["before"]) h += (h.empty() ? "" : "; ") + m["drive"].get<std::string>();
    add("Hold-out drives", h);
  }
  const json& sv = q["solver"];
  char buf[512];
  std::snprintf(buf, sizeof buf, "%s; %d round(s); %lld replays in total%s", sv["workflow"].get<std::string>().c_str(),
                sv.value("rounds", 1), sv["evaluations"].get<long long>(), sv["interrupted"].get<bool>() ? "; INTERRUPTED" : "");
  add("Solver workflow", buf);
  for (size_t i = 0; i < sv["stages"].size(); ++i) {
    const json& s = sv["stages"][i];
    std::snprintf(buf, sizeof buf, "%s %s, %zu parameter(s), objective %s: %lld iterations, %lld evaluations, %.6g -> %.6g; "
                                   "termination: %s%s",
                  s["solver"].get<std::string>().c_str(), s["algorithm"].get<std::string>().c_str(), s["parameters"].size(),
                  s["objective"].get<std::string>().c_str(), s["iterations"].get<long long>(),
                  s["evaluations"].get<long long>(), Num(s["initial_objective"]), Num(s["final_objective"]),
                  s["termination"].get<std::string>().c_str(), s["converged"].get<bool>() ? " (converged)" : " (not converged)");
    add("Stage " + std::to_string(i + 1) + " '" + s["stage"].get<std::string>() + "'", buf);
  }
  int updated = 0;
  for (const auto& p : q["parameters"]) updated += p["updated"].get<bool>() ? 1 : 0;
  const json& post = q["posterior"];
  std::snprintf(buf, sizeof buf, "%d of %zu updated, %zu held; information rank %d of %d, condition number %.3g", updated,
                q["parameters"].size(), q["parameters"].size() - static_cast<size_t>(updated), post.value("rank", 0),
                post.value("parameters", 0), post.contains("condition_number") ? Num(post["condition_number"]) : kNaN);
  add("Parameters", buf);
  for (size_t d = 0; d < q["metrics"]["before"].size(); ++d) {
    const json &b = q["metrics"]["before"][d], &a = q["metrics"]["after"][d];
    std::snprintf(buf, sizeof buf, "outage dS RMS %.2f m -> %.2f m, max %.2f m -> %.2f m; normalized innovation RMS %.3f -> %.3f",
                  b["outage_ds_rms_m"].get<double>(), a["outage_ds_rms_m"].get<double>(), b["outage_ds_max_m"].get<double>(),
                  a["outage_ds_max_m"].get<double>(), b["normalized_innovation_rms"].get<double>(),
                  a["normalized_innovation_rms"].get<double>());
    add("Drive " + std::to_string(d + 1) + " factory -> field", buf);
  }
  const json& run = q["run"];
  std::snprintf(buf, sizeof buf, "%.1f s wall (%.1f s inside replays, summed over threads); started %s", run["wall_s"].get<double>(),
                run.contains("replay_s") ? Num(run["replay_s"]) : kNaN, run.value("started_utc", std::string("?")).c_str());
  add("Wall time", buf);
  add("Identification tool", "sinsid " + q["tool"]["version"].get<std::string>() + ", git " + q["tool"]["git_hash"].get<std::string>());
  add("Starting config SHA-256", q.value("config_sha256", std::string("?")));
  for (const auto& in : q["inputs"]) add("Input " + in["path"].get<std::string>(), "SHA-256 " + in["sha256"].get<std::string>());
  add("Report tool", "sinsid " + tool_version);
  return rows;
}

}  // namespace sinsid::report::internal
