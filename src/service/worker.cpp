// The worker process of one job (RunWorker, include/sinsid/service/service.hpp).
//
// Order of a finishing job (docs/service.md "Durability"): outputs are
// written into the job's attempt folder, then stored as artifacts (fsync,
// rename), and only then one transaction marks the job finished and, for
// an identification, inserts the proposed calibration version. A worker
// killed at any point leaves the job running in the database; the server
// sees the worker gone and queues the job again or fails it.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>

#include "sinsid/core/atomic_file.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/noise/allan_job.hpp"
#include "sinsid/noise/static_calibration_job.hpp"
#include "sinsid/replay/preset.hpp"
#include "sinsid/replay/replay.hpp"
#include "sinsid/service/service.hpp"
#include "sinsid/solvers/fleet.hpp"
#include "sinsid/solvers/identify_io.hpp"
#include "sinsid/solvers/identify_job.hpp"
#include "store.hpp"

namespace sinsid::service {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// SIGTERM (cancel) of this worker process: the solver stops at its next
// iteration and the best point so far is written, as Ctrl-C in the CLI.
std::atomic<bool> g_stop{false};
extern "C" void OnTerm(int) { g_stop.store(true); }

struct JobRow {
  std::string kind, state, unit, options, config;
  json drives, holdout, units;
  int64_t attempts = 0;
};

bool LoadJob(Service& svc, int64_t id, JobRow* row) {
  auto db = svc.store().Connect();
  SQLite::Statement q(*db,
                      "SELECT kind, state, unit, drives_json, holdout_json, options_json, config_json, attempts, units_json "
                      "FROM jobs WHERE id = ?");
  q.bind(1, id);
  if (!q.executeStep()) return false;
  row->kind = q.getColumn(0).getString();
  row->state = q.getColumn(1).getString();
  row->unit = q.getColumn(2).getString();
  row->drives = json::parse(q.getColumn(3).getString());
  row->holdout = json::parse(q.getColumn(4).getString());
  row->options = q.getColumn(5).getString();
  row->config = q.getColumn(6).getString();
  row->attempts = q.getColumn(7).getInt64();
  row->units = json::parse(q.getColumn(8).getString());
  return true;
}

void FinishFailed(Service& svc, int64_t id, const std::string& error, double wall_s) {
  auto db = svc.store().Connect();
  SQLite::Statement q(*db,
                      "UPDATE jobs SET state = 'failed', error = ?, finished_utc = ?, duration_s = ?, worker_pid = NULL "
                      "WHERE id = ? AND state = 'running'");
  q.bind(1, error);
  q.bind(2, NowUtc());
  q.bind(3, wall_s);
  q.bind(4, id);
  q.exec();
}

/// Per parameter of a proposal: factory, previous field value (the current
/// approved version's, else the factory), new value, sigma, updated/held
/// with the reason, delta to the previous value.
json ProposalParameters(SQLite::Database& db, const std::string& unit, const json& qa) {
  std::map<std::string, double> previous;
  {
    SQLite::Statement q(db, "SELECT parameters_json FROM calibrations WHERE unit = ? AND state = 'approved'");
    q.bind(1, unit);
    if (q.executeStep()) {
      json prev = json::parse(q.getColumn(0).getString(), nullptr, false);
      if (prev.is_array()) {
        for (const auto& p : prev) previous[p.value("name", "")] = p.value("value", 0.0);
      }
    }
  }
  json out = json::array();
  if (!qa.contains("parameters")) return out;
  for (const auto& p : qa["parameters"]) {
    const std::string name = p.value("name", "");
    const double factory = p.value("factory", 0.0);
    const double prev = previous.count(name) ? previous[name] : factory;
    const double value = p.value("value", 0.0);
    out.push_back({{"name", name},
                   {"unit", p.value("unit", "")},
                   {"factory", factory},
                   {"previous", prev},
                   {"value", value},
                   {"sigma", p.contains("sigma") ? p["sigma"] : json(nullptr)},
                   {"updated", p.value("updated", false)},
                   {"reason", p.value("reason", "")},
                   {"delta", value - prev}});
  }
  return out;
}

/// Inserts the proposed version of `unit` from a finished identification
/// (its qa.json and calibration.json); returns the version.
int64_t InsertProposal(SQLite::Database& db, const ServiceOptions& options, const std::string& unit, int64_t job,
                       const json& qa, const std::string& calibration_text) {
  int64_t version = 1;
  {
    SQLite::Statement q(db, "SELECT COALESCE(MAX(version), 0) + 1 FROM calibrations WHERE unit = ?");
    q.bind(1, unit);
    q.executeStep();
    version = q.getColumn(0).getInt64();
  }
  SQLite::Statement ins(db,
                        "INSERT INTO calibrations(unit, version, state, job_id, created_utc, qa_json, parameters_json, "
                        "config_json) VALUES(?, ?, 'proposed', ?, ?, ?, ?, ?)");
  ins.bind(1, unit);
  ins.bind(2, version);
  ins.bind(3, job);
  ins.bind(4, NowUtc());
  ins.bind(5, QaVerdict(qa, options.qa_holdout_tolerance).dump());
  ins.bind(6, ProposalParameters(db, unit, qa).dump());
  ins.bind(7, calibration_text);
  ins.exec();
  return version;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

std::atomic<bool>& WorkerStopFlag() { return g_stop; }

int RunWorker(const ServiceOptions& options, int64_t id) { return RunWorker(options, id, nullptr); }

int RunWorker(const ServiceOptions& options, int64_t id, const WorkerDistribution* dist) {
  const auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  // SIGTERM stops the solver; the MPI layer may have installed its own
  // handler (which also stops waiting for a failed rank): keep that one.
  {
    struct sigaction old{};
    sigaction(SIGTERM, nullptr, &old);
    if (old.sa_handler == SIG_DFL) std::signal(SIGTERM, OnTerm);
  }
  std::string err;
  auto svc = Service::Open(options, &err);
  if (!svc) {
    std::fprintf(stderr, "sinsid worker: %s\n", err.c_str());
    return 1;
  }
  JobRow job;
  if (!LoadJob(*svc, id, &job) || job.state != "running") {
    std::fprintf(stderr, "sinsid worker: job %lld is not running\n", static_cast<long long>(id));
    return 0;
  }
  const fs::path work = fs::path(options.data_dir) / "jobs" / std::to_string(id) / ("attempt-" + std::to_string(job.attempts));
  std::error_code ec;
  fs::remove_all(work, ec);
  fs::create_directories(work / "out", ec);
  const std::string config_path = (work / "config.json").string();
  if (Status s = core::WriteFileAtomic(config_path, job.config); !s) {
    FinishFailed(*svc, id, s.error().ToString(), wall());
    return 1;
  }
  auto paths = [&](const json& ids) {
    json a = json::array();
    for (const auto& d : ids) a.push_back(svc->ArtifactPath(d));
    return a;
  };
  const json opts = json::parse(job.options);
  std::map<std::string, std::string> artifacts;
  int64_t samples_replayed = 0;
  bool interrupted = false;
  json qa;
  const bool want_report = opts.value("report", false);
  std::optional<io::Drive> report_drive;
  if (job.kind == "identify") {
    json req = opts;
    req.erase("report");
    req["drives"] = paths(job.drives);
    if (!job.holdout.empty()) req["holdout"] = paths(job.holdout);
    req["config"] = config_path;
    req["output"] = (work / "out").string();
    auto r = solvers::IdentifyRequestFromJson(req, "job " + std::to_string(id));
    if (!r) {
      FinishFailed(*svc, id, r.error().ToString(), wall());
      return 2;
    }
    solvers::IdentifyJobHooks hooks;
    hooks.stop = &g_stop;
    hooks.tool_version = options.tool_version;
    hooks.git_hash = options.git_hash;
    hooks.started_utc = NowUtc();
    auto last = std::chrono::steady_clock::now() - std::chrono::seconds(1);
    std::string stage_now;
    int64_t stage_first_eval = 0;
    double stage_t0 = 0;
    hooks.progress = [&](const std::string& stage, const solvers::TraceEntry& t) {
      const double elapsed = wall();
      if (stage != stage_now) {
        stage_now = stage;
        stage_first_eval = t.evaluations;
        stage_t0 = elapsed;
      }
      // At most 5 writes per second: progress is for people, not for replay.
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::milliseconds(200)) return;
      last = now;
      // ETA when known: an NLopt stage is bounded by max-evals evaluations
      // (the time of the stage's evaluations so far, extrapolated); Ceres
      // stages have no evaluation budget.
      json eta = nullptr;
      const int64_t done = t.evaluations - stage_first_eval;
      if (stage.find("nlopt") != std::string::npos && r->max_evals > 0 && done > 0) {
        eta = (elapsed - stage_t0) / static_cast<double>(done) * static_cast<double>(std::max<int64_t>(0, r->max_evals - done));
      }
      svc->SetProgress(id, {{"stage", stage},
                            {"iteration", t.iteration},
                            {"objective", std::isfinite(t.objective) ? json(t.objective) : json(nullptr)},
                            {"evaluations", t.evaluations},
                            {"elapsed_s", elapsed},
                            {"eta_s", eta}});
      if (svc->CancelRequested(id)) g_stop.store(true);
    };
    hooks.note = [](const std::string& n) { std::fprintf(stderr, "%s\n", n.c_str()); };
    if (dist) {
      dist->announce({{"identify", req}});
      dist->set_hooks(&hooks, r->threads);
    }
    auto res = solvers::RunIdentifyJob(*r, hooks);
    if (dist) dist->end_identification();
    if (!res) {
      FinishFailed(*svc, id, res.error().ToString(), wall());
      return res.error().ExitStatus();
    }
    interrupted = res->result.interrupted;
    int64_t per_eval = 0;
    for (const auto& d : job.drives) {
      auto drive = svc->GetDrive(d);
      if (drive.ok()) per_eval += drive.body["imu_samples"].get<int64_t>();
    }
    samples_replayed = per_eval * res->result.evaluations;
    std::ifstream in(work / "out" / "qa.json");
    qa = json::parse(in, nullptr, false);
  } else if (job.kind == "fleet") {
    // `sinsid fleet identify MANIFEST -o OUT` on the service's registry: the
    // manifest is written here (each unit's drives as artifact paths, its
    // calibration at submission beside it), then the library's batch loop.
    json units = json::array();
    fs::create_directories(work / "configs", ec);
    for (const auto& u : job.units) {
      const std::string serial = u["unit"];
      const std::string cfg = (work / "configs" / (serial + ".json")).string();
      if (Status s = core::WriteFileAtomic(cfg, u.value("config", std::string())); !s) {
        FinishFailed(*svc, id, s.error().ToString(), wall());
        return 1;
      }
      json mu = {{"name", serial}, {"drives", paths(u["drives"])}, {"config", cfg}};
      if (!u["holdout"].empty()) mu["holdout"] = paths(u["holdout"]);
      units.push_back(mu);
    }
    json mopts = opts;
    mopts.erase("report");
    mopts.erase("ranks-per-unit");  // how the batch is spread, not an identify option
    const int ranks_per_unit = opts.value("ranks-per-unit", 0);
    const std::string manifest_path = (work / "fleet-manifest.json").string();
    const std::string out = (work / "out").string();
    if (Status s = core::WriteFileAtomic(manifest_path, json{{"schema_version", 1}, {"options", mopts}, {"units", units}}.dump(2) + "\n");
        !s) {
      FinishFailed(*svc, id, s.error().ToString(), wall());
      return 1;
    }
    auto m = solvers::ReadFleetManifest(manifest_path, out);
    if (!m) {
      FinishFailed(*svc, id, m.error().ToString(), wall());
      return 2;
    }
    if (dist) {
      dist->announce({{"fleet", manifest_path}, {"output", out}, {"ranks_per_unit", ranks_per_unit}, {"report", want_report}});
    }
    solvers::FleetBatchHooks fh;
    fh.tool_version = options.tool_version;
    fh.git_hash = options.git_hash;
    fh.now_utc = [] { return NowUtc(); };
    fh.stop = &g_stop;
    fh.report = want_report;
    fh.note = [](const std::string& unit, const std::string& n) { std::fprintf(stderr, "%s: %s\n", unit.c_str(), n.c_str()); };
    size_t units_done = 0;
    auto last = std::chrono::steady_clock::now() - std::chrono::seconds(1);
    fh.progress = [&](const std::string& unit, const std::string& stage, const solvers::TraceEntry& t) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::milliseconds(200)) return;
      last = now;
      svc->SetProgress(id, {{"stage", unit + ": " + stage},
                            {"unit", unit},
                            {"units_done", units_done},
                            {"units", job.units.size()},
                            {"iteration", t.iteration},
                            {"objective", std::isfinite(t.objective) ? json(t.objective) : json(nullptr)},
                            {"evaluations", t.evaluations},
                            {"elapsed_s", wall()},
                            {"eta_s", nullptr}});
      if (svc->CancelRequested(id)) g_stop.store(true);
    };
    fh.unit_done = [&](size_t n, size_t of, const std::string& unit, const std::string& what, double s) {
      ++units_done;
      std::fprintf(stderr, "fleet: [%zu/%zu] %s: %s (%.1f s)\n", n, of, unit.c_str(), what.c_str(), s);
      svc->SetProgress(id, {{"stage", unit + ": " + what}, {"unit", unit}, {"units_done", units_done},
                            {"units", job.units.size()}, {"elapsed_s", wall()}, {"eta_s", nullptr}});
    };
    // Rank groups (a launched job): rank 0 only dispatches, so the cancel
    // flag is polled here; the running units finish, no new one starts.
    auto last_poll = std::chrono::steady_clock::now();
    fh.poll = [&] {
      const auto now = std::chrono::steady_clock::now();
      if (now - last_poll < std::chrono::milliseconds(500)) return;
      last_poll = now;
      if (svc->CancelRequested(id)) g_stop.store(true);
    };
    auto res = dist ? dist->run_fleet(*m, out, fh, ranks_per_unit) : solvers::RunFleetBatch(*m, out, false, fh);
    if (!res) {
      FinishFailed(*svc, id, res.error().ToString(), wall());
      return res.error().ExitStatus();
    }
    interrupted = res->interrupted;
  } else if (job.kind == "allan") {
    // `sinsid allan DRIVE.sdrv... -o OUT`: the same library call.
    json req = opts;
    req.erase("report");
    req["inputs"] = paths(job.drives);
    req["format"] = "sdrv";
    req["output"] = (work / "out").string();
    auto r = noise::AllanRequestFromJson(req, "job " + std::to_string(id));
    if (!r) {
      FinishFailed(*svc, id, r.error().ToString(), wall());
      return 2;
    }
    if (Status s = noise::RunAllanJob(*r); !s) {
      FinishFailed(*svc, id, s.error().ToString(), wall());
      return s.error().ExitStatus();
    }
  } else if (job.kind == "calibrate-static") {
    // `sinsid calibrate-static --acc A --gyro G -o OUT`, A and G under the
    // import root (checked again: the root may have changed since submission).
    json req = opts;
    for (const char* k : {"acc", "gyro"}) {
      std::string full;
      if (auto e = svc->ImportPath(req[k].get<std::string>(), std::string("options.") + k, &full)) {
        FinishFailed(*svc, id, (*e).body["error"]["message"].get<std::string>() + " (options." + k + ")", wall());
        return 2;
      }
      req[k] = full;
    }
    req["output"] = (work / "out").string();
    auto r = noise::StaticCalibrationRequestFromJson(req, "job " + std::to_string(id));
    if (!r) {
      FinishFailed(*svc, id, r.error().ToString(), wall());
      return 2;
    }
    auto res = noise::RunStaticCalibrationJob(*r, [](const std::string& f) { std::fprintf(stderr, "%s\n", f.c_str()); });
    if (!res) {
      FinishFailed(*svc, id, res.error().ToString(), wall());
      return res.error().ExitStatus();
    }
  } else if (job.kind == "report") {
    // The report of a finished job: its artifacts laid out as its run
    // folder, then the same report code as `sinsid report RUN --drive D`.
    const int64_t source = opts["job"].get<int64_t>();
    auto src = svc->JobJson(source, nullptr);
    if (!src) {
      FinishFailed(*svc, id, "job " + std::to_string(source) + " is gone", wall());
      return 1;
    }
    const fs::path run = work / "run";
    fs::create_directories(run, ec);
    for (const auto& [name, sha] : (*src)["artifacts"].items()) {
      if (name == "report.html") continue;
      fs::create_hard_link(svc->ArtifactPath(sha), run / name, ec);
      if (ec) fs::copy_file(svc->ArtifactPath(sha), run / name, ec);
      if (ec) {
        FinishFailed(*svc, id, "cannot lay out artifact " + name + ": " + ec.message(), wall());
        return 1;
      }
    }
    report::ReportOptions ropt = solvers::RunReportOptions(options.tool_version);
    if ((*src)["kind"] == "replay") {
      auto d = io::ReadDriveFile(svc->ArtifactPath((*src)["drives"][0]));
      if (d) report_drive = std::move(*d);
    }
    if (report_drive) ropt.drive = &*report_drive;
    report::ReportInfo info;
    if (Status s = report::WriteReport(run.string(), (work / "out" / "report.html").string(), ropt, &info); !s) {
      FinishFailed(*svc, id, "report: " + s.error().ToString(), wall());
      return 1;
    }
  } else {
    // kind "replay": the drive through the unit's calibration, as `sinsid replay`.
    const std::string drive_path = svc->ArtifactPath(job.drives[0]);
    auto d = io::ReadDriveFile(drive_path);
    if (!d) {
      FinishFailed(*svc, id, d.error().ToString(), wall());
      return 1;
    }
    json cj = json::parse(job.config, nullptr, false);
    std::string note;
    if (Status s = replay::ResolveConfigPreset(opts.value("preset", std::string()), config_path, {&d->meta}, &cj, &note);
        !s) {
      FinishFailed(*svc, id, s.error().ToString(), wall());
      return 2;
    }
    replay::ReplayConfig cfg;
    if (!cj.empty()) {
      auto c = replay::ReplayConfigFromJson(cj, config_path);
      if (!c) {
        FinishFailed(*svc, id, c.error().ToString(), wall());
        return 2;
      }
      cfg = *c;
    }
    auto pair = [](const std::string& s, double* a, double* b) {
      const auto p = s.find(':');
      if (p == std::string::npos) return false;
      char* e1 = nullptr;
      char* e2 = nullptr;
      const std::string x = s.substr(0, p), y = s.substr(p + 1);
      *a = std::strtod(x.c_str(), &e1);
      *b = std::strtod(y.c_str(), &e2);
      return !x.empty() && !y.empty() && *e1 == 0 && *e2 == 0;
    };
    if (opts.contains("outage")) {
      for (const auto& o : opts["outage"]) {
        replay::OutageWindow w;
        if (!pair(o.get<std::string>(), &w.start_s, &w.length_s) || w.length_s <= 0) {
          FinishFailed(*svc, id, "options.outage: expected START_S:LENGTH_S with LENGTH_S > 0", wall());
          return 2;
        }
        cfg.outages.push_back(w);
      }
    }
    if (opts.contains("outage-every") &&
        !pair(opts["outage-every"].get<std::string>(), &cfg.outage_every_period_s, &cfg.outage_every_length_s)) {
      FinishFailed(*svc, id, "options.outage-every: expected PERIOD_S:LENGTH_S", wall());
      return 2;
    }
    if (opts.value("smooth", false)) cfg.output_smoothed = true;
    std::string why;
    if (!cfg.IsValid(&why)) {
      FinishFailed(*svc, id, "config: " + why, wall());
      return 2;
    }
    auto r = replay::Replay(*d, cfg, nullptr);
    if (!r) {
      FinishFailed(*svc, id, r.error().ToString(), wall());
      return 1;
    }
    if (Status s = replay::WriteReplayOutputs(*r, cfg, *d, (work / "out").string(), false, wall()); !s) {
      FinishFailed(*svc, id, s.error().ToString(), wall());
      return 1;
    }
    samples_replayed = static_cast<int64_t>(d->imu.records.size());
    report_drive = std::move(*d);
  }
  if (want_report && job.kind != "fleet") {
    // As `--report` of the CLI commands: DIR/report.html of the outputs.
    report::ReportOptions ropt = solvers::RunReportOptions(options.tool_version);
    if (report_drive) ropt.drive = &*report_drive;
    report::ReportInfo info;
    const std::string out = (work / "out").string();
    if (Status s = report::WriteReport(out, (work / "out" / "report.html").string(), ropt, &info); !s) {
      FinishFailed(*svc, id, "report: " + s.error().ToString(), wall());
      return 1;
    }
  }
  // A fleet's unit files before they move (their proposals are made from them).
  std::map<std::string, std::pair<json, std::string>> fleet_results;  // unit -> (qa, calibration text)
  json fleet_units = job.units;
  if (job.kind == "fleet") {
    for (auto& u : fleet_units) {
      u.erase("config");
      const std::string serial = u["unit"];
      const fs::path ud = solvers::FleetUnitDir((work / "out").string(), serial);
      const json st = solvers::ReadFleetUnitStatus((work / "out").string(), serial);
      u["status"] = st.value("status", "not run");
      if (st.contains("error")) u["error"] = st["error"];
      if (u["status"] == "ok") {
        fleet_results[u["unit"]] = {json::parse(ReadText((ud / "qa.json").string()), nullptr, false),
                                    ReadText((ud / "calibration.json").string())};
      }
    }
  }
  std::vector<fs::path> files;  // listed first: storing moves them
  for (const auto& e : fs::recursive_directory_iterator(work / "out")) {
    if (e.is_regular_file()) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    const std::string name = fs::relative(f, work / "out").generic_string();
    const std::string sha = svc->PutArtifactFile(f.string(), &err);
    if (sha.empty()) {
      FinishFailed(*svc, id, "storing " + name + ": " + err, wall());
      return 1;
    }
    artifacts[name] = sha;
  }
  // A rank of a launched job that died or stopped answering: the outputs
  // (best point so far) are kept as artifacts, the job failed, no proposal.
  // (The MPI layer stops the solver through the same flag as a cancel.)
  const std::string rank_failure = dist && dist->failure ? dist->failure() : std::string();
  const bool cancelled = svc->CancelRequested(id) || (g_stop.load() && rank_failure.empty());
  auto db = svc->store().Connect();
  WriteTransaction tx(db);
  {
    // Still ours? (A job requeued after this worker was presumed lost, or
    // failed meanwhile, is not finished twice and gets no proposal.)
    SQLite::Statement q(*db, "SELECT state FROM jobs WHERE id = ?");
    q.bind(1, id);
    if (!q.executeStep() || q.getColumn(0).getString() != "running") {
      std::fprintf(stderr, "sinsid worker: job %lld is no longer running; its outputs are not recorded\n",
                   static_cast<long long>(id));
      return 0;
    }
  }
  json calibration_version = nullptr;
  const bool proposing = !cancelled && !interrupted && rank_failure.empty();
  if (job.kind == "identify" && proposing && qa.is_object()) {
    calibration_version = InsertProposal(*db, options, job.unit, id, qa, ReadText(svc->ArtifactPath(artifacts["calibration.json"])));
  }
  std::string fleet_error;
  if (job.kind == "fleet") {
    // One proposal per unit that finished; a failed unit is listed with its reason.
    int ok = 0;
    for (auto& u : fleet_units) {
      const std::string serial = u["unit"];
      auto it = fleet_results.find(serial);
      if (proposing && it != fleet_results.end() && it->second.first.is_object()) {
        u["calibration_version"] = InsertProposal(*db, options, serial, id, it->second.first, it->second.second);
        ++ok;
      } else if (u["status"] != "ok") {
        fleet_error += (fleet_error.empty() ? "" : "; ") + serial + ": " + u.value("error", u["status"].get<std::string>());
      }
    }
    if (ok == 0 && proposing) fleet_error = "no unit finished: " + fleet_error;
    SQLite::Statement uu(*db, "UPDATE jobs SET units_json = ? WHERE id = ?");
    uu.bind(1, fleet_units.dump());
    uu.bind(2, id);
    uu.exec();
  }
  const bool fleet_failed = job.kind == "fleet" && proposing && fleet_error.rfind("no unit finished", 0) == 0;
  json arts = json::object();
  for (const auto& [k, v] : artifacts) arts[k] = v;
  SQLite::Statement u(*db,
                      "UPDATE jobs SET state = ?, finished_utc = ?, duration_s = ?, artifacts_json = ?, "
                      "calibration_version = ?, imu_samples_replayed = ?, worker_pid = NULL, "
                      "error = COALESCE(NULLIF(?, ''), error) "
                      "WHERE id = ? AND state = 'running'");
  u.bind(1, cancelled ? "cancelled" : (!rank_failure.empty() || fleet_failed) ? "failed" : "succeeded");
  u.bind(2, NowUtc());
  u.bind(3, wall());
  u.bind(4, arts.dump());
  if (calibration_version.is_null()) {
    u.bind(5);
  } else {
    u.bind(5, calibration_version.get<int64_t>());
  }
  u.bind(6, samples_replayed);
  u.bind(7, cancelled                ? std::string("cancelled; the outputs hold the best point so far")
           : !rank_failure.empty() ? rank_failure + "; the outputs hold the best point so far"
                                   : fleet_error);
  u.bind(8, id);
  u.exec();
  tx.Commit();
  return 0;
}

}  // namespace sinsid::service
