// Fleet batches, see include/sinsid/solvers/fleet.hpp and docs/fleet.md.
#include "sinsid/solvers/fleet.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include <chrono>

#include "sinsid/core/atomic_file.hpp"
#include "sinsid/report/report.hpp"
#include "sinsid/solvers/identify_io.hpp"

namespace fs = std::filesystem;

namespace sinsid::solvers {
namespace {

constexpr const char* kManifestCopy = "fleet-manifest.json";
constexpr const char* kUnitStatus = "unit-status.json";

Expected<nlohmann::json> ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return IoError(path, "cannot open");
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) return BadInput(path, 0, "", "not valid JSON");
  return j;
}

// ^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$ (the schema's pattern): a folder name,
// never "..", "/" or hidden.
bool SafeUnitName(const std::string& n) {
  auto alnum = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); };
  if (n.empty() || n.size() > 128 || !alnum(n[0])) return false;
  return std::all_of(n.begin(), n.end(), [&](char c) { return alnum(c) || c == '.' || c == '_' || c == '-'; });
}

std::string Resolve(const fs::path& base, const std::string& p) {
  if (p.empty() || fs::path(p).is_absolute()) return p;
  return (base / p).lexically_normal().string();
}

}  // namespace

Expected<FleetManifest> ReadFleetManifest(const std::string& path, const std::string& out_dir) {
  auto jr = ReadJsonFile(path);
  if (!jr) return jr.error();
  const nlohmann::json& j = *jr;
  auto bad = [&](const std::string& field, const std::string& m) { return BadInput(path, 0, field, m); };
  if (!j.is_object()) return bad("", "a fleet manifest is a JSON object");
  for (const auto& [k, v] : j.items()) {
    if (k != "schema_version" && k != "options" && k != "units") return bad(k, "unknown key (schema_version, options, units)");
  }
  if (!j.contains("schema_version") || j["schema_version"] != 1) return bad("schema_version", "must be 1");
  nlohmann::json options = j.value("options", nlohmann::json::object());
  if (!options.is_object()) return bad("options", "expected an object of `sinsid identify` flag names");
  for (const char* k : {"drives", "holdout", "truth", "config", "output", "force"}) {
    if (options.contains(k)) return bad(std::string("options.") + k, "set per unit (drives, holdout, truth, config) or by the fleet command");
  }
  if (!j.contains("units") || !j["units"].is_array() || j["units"].empty()) {
    return bad("units", "missing or empty: list the units (name, drives, config)");
  }
  const fs::path base = fs::path(path).parent_path();
  FleetManifest m;
  m.path = path;
  m.json = j;
  std::set<std::string> names;
  for (size_t i = 0; i < j["units"].size(); ++i) {
    const nlohmann::json& u = j["units"][i];
    const std::string at = "units[" + std::to_string(i) + "]";
    if (!u.is_object()) return bad(at, "expected an object (name, drives, config)");
    for (const auto& [k, v] : u.items()) {
      if (k != "name" && k != "drives" && k != "truth" && k != "holdout" && k != "config" && k != "options") {
        return bad(at + "." + k, "unknown key (name, drives, truth, holdout, config, options)");
      }
    }
    if (!u.contains("name") || !u["name"].is_string()) return bad(at + ".name", "missing (a unit name)");
    const std::string name = u["name"].get<std::string>();
    if (!SafeUnitName(name)) return bad(at + ".name", "\"" + name + "\": letters, digits, . _ - only (a folder name)");
    if (!names.insert(name).second) return bad(at + ".name", "duplicate unit name \"" + name + "\"");
    if (!u.contains("drives") || !u["drives"].is_array() || u["drives"].empty()) {
      return bad(at + ".drives", "missing or empty: the unit's drive files (.sdrv)");
    }
    nlohmann::json q = options;
    if (u.contains("options")) {
      if (!u["options"].is_object()) return bad(at + ".options", "expected an object");
      for (const auto& [k, v] : u["options"].items()) {
        if (k == "drives" || k == "holdout" || k == "truth" || k == "config" || k == "output" || k == "force") {
          return bad(at + ".options." + k, "set on the unit itself or by the fleet command");
        }
        q[k] = v;
      }
    }
    for (const char* k : {"drives", "truth", "holdout", "config"}) {
      if (u.contains(k)) q[k] = u[k];
    }
    auto req = IdentifyRequestFromJson(q, path + " " + at);
    if (!req) return req.error();
    FleetUnit unit;
    unit.name = name;
    unit.request = std::move(*req);
    for (auto* v : {&unit.request.drives, &unit.request.truth, &unit.request.holdout}) {
      for (auto& p : *v) p = Resolve(base, p);
    }
    for (auto* p : {&unit.request.config, &unit.request.priors, &unit.request.param_config}) *p = Resolve(base, *p);
    unit.request.output = FleetUnitDir(out_dir, name);
    for (size_t d = 0; d < unit.request.drives.size(); ++d) {
      std::error_code ec;
      const auto sz = fs::file_size(unit.request.drives[d], ec);
      if (ec && unit.problem.empty()) {
        unit.problem = path + ": " + at + ".drives[" + std::to_string(d) + "]: " + unit.request.drives[d] + ": cannot read (" +
                       ec.message() + ")";
      }
      if (!ec) unit.cost += static_cast<double>(sz);
    }
    m.units.push_back(std::move(unit));
  }
  return m;
}

std::vector<size_t> FleetRunOrder(const FleetManifest& m) {
  std::vector<size_t> order(m.units.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return m.units[a].cost > m.units[b].cost; });
  return order;
}

std::string FleetUnitDir(const std::string& dir, const std::string& unit) {
  return (fs::path(dir) / "units" / unit).string();
}

Status PrepareFleetDir(const FleetManifest& m, const std::string& dir, bool force) {
  std::error_code ec;
  const fs::path copy = fs::path(dir) / kManifestCopy;
  const std::string text = m.json.dump(2) + "\n";
  if (fs::exists(dir, ec) && !fs::is_empty(dir, ec) && !force) {
    auto old = ReadJsonFile(copy.string());
    if (!old) return Error{ErrorCode::kBadUsage, dir, 0, {}, "exists and is not a fleet batch folder; refusing to write there (use --force)"};
    if (*old != m.json) {
      return Error{ErrorCode::kBadUsage, dir, 0, {}, "holds a batch of another manifest; refusing to mix them (use --force)"};
    }
    return {};  // resume
  }
  fs::create_directories(fs::path(dir) / "units", ec);
  if (ec) return IoError(dir, "cannot create (" + ec.message() + ")");
  if (force) {
    for (const auto& u : m.units) fs::remove(fs::path(FleetUnitDir(dir, u.name)) / kUnitStatus, ec);
  }
  return core::WriteFileAtomic(copy.string(), text, true);
}

nlohmann::json ReadFleetUnitStatus(const std::string& dir, const std::string& unit) {
  auto j = ReadJsonFile((fs::path(FleetUnitDir(dir, unit)) / kUnitStatus).string());
  return j && j->is_object() ? *j : nlohmann::json::object();
}

bool FleetUnitDone(const std::string& dir, const std::string& unit) {
  auto j = ReadJsonFile((fs::path(FleetUnitDir(dir, unit)) / kUnitStatus).string());
  return j && j->is_object() && j->value("status", "") == "ok";
}

Status WriteFleetUnitStatus(const std::string& dir, const std::string& unit, bool ok, const std::string& error,
                            double wall_s) {
  const fs::path ud = FleetUnitDir(dir, unit);
  std::error_code ec;
  fs::create_directories(ud, ec);
  if (ec) return IoError(ud.string(), "cannot create (" + ec.message() + ")");
  nlohmann::json j = {{"unit", unit}, {"status", ok ? "ok" : "failed"}, {"wall_s", wall_s}};
  if (!ok) j["error"] = error;
  return core::WriteFileAtomic((ud / kUnitStatus).string(), j.dump(2) + "\n", true);
}

nlohmann::json FleetSummary(const FleetManifest& m, const std::string& dir) {
  nlohmann::json units = nlohmann::json::array();
  int ok = 0, failed = 0, pending = 0;
  for (const auto& u : m.units) {
    const fs::path ud = FleetUnitDir(dir, u.name);
    nlohmann::json e = {{"name", u.name}, {"folder", (fs::path("units") / u.name).string()}};
    auto st = ReadJsonFile((ud / kUnitStatus).string());
    const std::string status = st && st->is_object() ? st->value("status", "pending") : "pending";
    e["status"] = status;
    if (status == "failed") e["error"] = st->value("error", "");
    if (status == "ok") {
      auto qa = ReadJsonFile((ud / "qa.json").string());
      if (!qa || !qa->contains("parameters")) {
        e["status"] = "failed";
        e["error"] = (ud / "qa.json").string() + ": missing or unreadable";
      } else {
        nlohmann::json ps = nlohmann::json::array();
        int updated = 0, held = 0;
        for (const auto& p : (*qa)["parameters"]) {
          nlohmann::json q = {{"name", p.value("name", "")},       {"unit", p.value("unit", "")},
                              {"factory", p.value("factory", 0.0)}, {"value", p.value("value", 0.0)},
                              {"delta", p.value("delta", 0.0)},     {"sigma", p.contains("sigma") ? p["sigma"] : nlohmann::json()},
                              {"updated", p.value("updated", false)}};
          if (p.contains("drive")) q["drive"] = p["drive"];
          if (p.contains("reason")) q["reason"] = p["reason"];
          ++(q["updated"].get<bool>() ? updated : held);
          ps.push_back(std::move(q));
        }
        const bool interrupted = qa->contains("solver") && (*qa)["solver"].value("interrupted", false);
        e["verdict"] = {{"parameters_updated", updated}, {"parameters_held", held}, {"interrupted", interrupted}};
        if (qa->contains("metrics")) e["metrics"] = (*qa)["metrics"];
        e["parameters"] = ps;
        std::error_code ec;
        if (fs::exists(ud / "report.html", ec)) e["report"] = (fs::path("units") / u.name / "report.html").string();
        e["wall_s"] = st->value("wall_s", 0.0);
      }
    }
    const std::string s = e["status"].get<std::string>();
    ++(s == "ok" ? ok : s == "failed" ? failed : pending);
    units.push_back(std::move(e));
  }
  return {{"schema_version", 1},
          {"manifest", m.path},
          {"counts", {{"units", m.units.size()}, {"ok", ok}, {"failed", failed}, {"pending", pending}}},
          {"units", units}};
}

namespace {
std::string Html(const std::string& s) { return report::HtmlEscape(s); }
std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
}  // namespace

std::string FleetHtml(const nlohmann::json& s) {
  std::string h =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>sinsid fleet</title>\n"
      "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
      "padding:4px 8px;text-align:left;vertical-align:top}.failed{color:#b00}.ok{color:#070}</style></head><body>\n";
  const auto& c = s["counts"];
  h += "<h1>Fleet identification</h1>\n<p>" + Html(s.value("manifest", "")) + ": " + std::to_string(c["units"].get<int>()) +
       " units, " + std::to_string(c["ok"].get<int>()) + " ok, " + std::to_string(c["failed"].get<int>()) + " failed, " +
       std::to_string(c["pending"].get<int>()) + " pending. Summary: <a href=\"fleet-summary.json\">fleet-summary.json</a></p>\n";
  h += "<table><tr><th>unit</th><th>status</th><th>updated parameters (value, delta to factory)</th><th>report</th></tr>\n";
  for (const auto& u : s["units"]) {
    const std::string st = u.value("status", "");
    h += "<tr><td>" + Html(u.value("name", "")) + "</td><td class=\"" + Html(st) + "\">" + Html(st);
    if (u.contains("error")) h += ": " + Html(u["error"].get<std::string>());
    if (u.contains("verdict") && u["verdict"].value("interrupted", false)) h += " (interrupted)";
    h += "</td><td>";
    if (u.contains("parameters")) {
      for (const auto& p : u["parameters"]) {
        if (!p.value("updated", false)) continue;
        h += Html(p.value("name", "")) + " = " + Num(p.value("value", 0.0)) + " " + Html(p.value("unit", "")) + " (" +
             Num(p.value("delta", 0.0)) + ")<br>";
      }
    }
    h += "</td><td>";
    if (u.contains("report")) h += "<a href=\"" + Html(u["report"].get<std::string>()) + "\">report</a>";
    h += "</td></tr>\n";
  }
  h += "</table>\n</body></html>\n";
  return h;
}

Status WriteFleetSummary(const FleetManifest& m, const std::string& dir) {
  const nlohmann::json s = FleetSummary(m, dir);
  if (Status st = core::WriteFileAtomic((fs::path(dir) / "fleet-summary.json").string(), s.dump(2) + "\n", true); !st) return st;
  return core::WriteFileAtomic((fs::path(dir) / "index.html").string(), FleetHtml(s), true);
}

FleetUnitOutcome RunFleetUnit(const FleetManifest& m, const std::string& dir, size_t unit, const FleetBatchHooks& hooks) {
  const FleetUnit& u = m.units[unit];
  const auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  FleetUnitOutcome out;
  out.error = u.problem;
  if (out.error.empty()) {
    IdentifyRequest q = u.request;
    q.force = true;  // the unit folder belongs to this batch; the unit was not finished
    IdentifyJobHooks h;
    h.tool_version = hooks.tool_version;
    h.git_hash = hooks.git_hash;
    if (hooks.now_utc) h.started_utc = hooks.now_utc();
    h.stop = hooks.stop;
    if (hooks.note) h.note = [&](const std::string& s) { hooks.note(u.name, s); };
    if (hooks.progress) h.progress = [&](const std::string& st, const TraceEntry& t) { hooks.progress(u.name, st, t); };
    if (hooks.begin_unit) hooks.begin_unit(unit, &h);
    auto job = RunIdentifyJob(q, h);
    if (hooks.end_unit) hooks.end_unit();
    if (!job) {
      out.error = job.error().ToString();
    } else {
      out.evaluations = job->result.evaluations;
      if (job->result.interrupted) {
        out.interrupted = true;  // not marked done: a resume redoes it
        out.wall_s = wall();
        return out;
      }
      if (hooks.report) {
        report::ReportOptions ropt = RunReportOptions(hooks.tool_version);
        ropt.overwrite = true;
        report::ReportInfo info;
        const std::string ud = FleetUnitDir(dir, u.name);
        const std::string html = (fs::path(ud) / "report.html").string();
        if (Status s = report::WriteReport(ud, html, ropt, &info); !s) out.error = "report: " + s.error().ToString();
      }
    }
  }
  out.wall_s = wall();
  if (Status s = WriteFleetUnitStatus(dir, u.name, out.error.empty(), out.error, out.wall_s); !s) {
    out.status_error = s.error().ToString();
  }
  return out;
}

std::string FleetUnitLine(const FleetUnitOutcome& o) {
  if (o.interrupted) return "interrupted (best point so far written, not marked done)";
  return o.error.empty() ? "ok" : "failed: " + o.error;
}

Expected<FleetBatchResult> RunFleetBatch(const FleetManifest& m, const std::string& dir, bool force,
                                         const FleetBatchHooks& hooks) {
  if (Status s = PrepareFleetDir(m, dir, force); !s) return s.error();
  const auto order = FleetRunOrder(m);
  const auto t_batch = std::chrono::steady_clock::now();
  FleetBatchResult out;
  for (size_t n = 0; n < order.size(); ++n) {
    const FleetUnit& u = m.units[order[n]];
    if (!force && FleetUnitDone(dir, u.name)) {
      ++out.skipped;
      if (hooks.unit_done) hooks.unit_done(n + 1, order.size(), u.name, "done earlier, skipped", 0);
      continue;
    }
    const FleetUnitOutcome o = RunFleetUnit(m, dir, order[n], hooks);
    out.evaluations += o.evaluations;
    if (hooks.unit_done) hooks.unit_done(n + 1, order.size(), u.name, FleetUnitLine(o), o.wall_s);
    if (o.interrupted) {
      out.interrupted = true;
      break;
    }
    if (!o.status_error.empty()) return IoError(dir, o.status_error);
    ++out.ran;
    if (!o.error.empty()) ++out.failed;
    if (Status s = WriteFleetSummary(m, dir); !s) return s.error();
  }
  if (Status s = WriteFleetSummary(m, dir); !s) return s.error();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_batch).count();
  return out;
}

}  // namespace sinsid::solvers
