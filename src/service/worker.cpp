// The worker process of one job (RunWorker, include/sinsid/service/service.hpp).
//
// Order of a finishing job (docs/service.md "Durability"): outputs are
// written into the job's attempt folder, then stored as artifacts (fsync,
// rename), and only then one transaction marks the job finished and, for
// an identification, inserts the proposed calibration version. A worker
// killed at any point leaves the job running in the database; the server
// sees the worker gone and queues the job again or fails it.
#include <unistd.h>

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
  json drives, holdout;
  int64_t attempts = 0;
};

bool LoadJob(Service& svc, int64_t id, JobRow* row) {
  auto db = svc.store().Connect();
  SQLite::Statement q(*db,
                      "SELECT kind, state, unit, drives_json, holdout_json, options_json, config_json, attempts FROM "
                      "jobs WHERE id = ?");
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

}  // namespace

int RunWorker(const ServiceOptions& options, int64_t id) {
  const auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::signal(SIGTERM, OnTerm);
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
    auto res = solvers::RunIdentifyJob(*r, hooks);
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
  if (want_report) {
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
  for (const auto& e : fs::directory_iterator(work / "out")) {
    if (!e.is_regular_file()) continue;
    const std::string sha = svc->PutArtifactFile(e.path().string(), &err);
    if (sha.empty()) {
      FinishFailed(*svc, id, "storing " + e.path().filename().string() + ": " + err, wall());
      return 1;
    }
    artifacts[e.path().filename().string()] = sha;
  }
  const bool cancelled = g_stop.load() || svc->CancelRequested(id);
  auto db = svc->store().Connect();
  WriteTransaction tx(db);
  json calibration_version = nullptr;
  if (job.kind == "identify" && !cancelled && !interrupted && qa.is_object()) {
    int64_t version = 1;
    {
      SQLite::Statement q(*db, "SELECT COALESCE(MAX(version), 0) + 1 FROM calibrations WHERE unit = ?");
      q.bind(1, job.unit);
      q.executeStep();
      version = q.getColumn(0).getInt64();
    }
    std::string cal_text;
    {
      std::ifstream in(svc->ArtifactPath(artifacts["calibration.json"]));
      cal_text.assign(std::istreambuf_iterator<char>(in), {});
    }
    SQLite::Statement ins(*db,
                          "INSERT INTO calibrations(unit, version, state, job_id, created_utc, qa_json, parameters_json, "
                          "config_json) VALUES(?, ?, 'proposed', ?, ?, ?, ?, ?)");
    ins.bind(1, job.unit);
    ins.bind(2, version);
    ins.bind(3, id);
    ins.bind(4, NowUtc());
    ins.bind(5, QaVerdict(qa, options.qa_holdout_tolerance).dump());
    ins.bind(6, ProposalParameters(*db, job.unit, qa).dump());
    ins.bind(7, cal_text);
    ins.exec();
    calibration_version = version;
  }
  json arts = json::object();
  for (const auto& [k, v] : artifacts) arts[k] = v;
  SQLite::Statement u(*db,
                      "UPDATE jobs SET state = ?, finished_utc = ?, duration_s = ?, artifacts_json = ?, "
                      "calibration_version = ?, imu_samples_replayed = ?, worker_pid = NULL, "
                      "error = COALESCE(NULLIF(?, ''), error) "
                      "WHERE id = ? AND state = 'running'");
  u.bind(1, cancelled ? "cancelled" : "succeeded");
  u.bind(2, NowUtc());
  u.bind(3, wall());
  u.bind(4, arts.dump());
  if (calibration_version.is_null()) {
    u.bind(5);
  } else {
    u.bind(5, calibration_version.get<int64_t>());
  }
  u.bind(6, samples_replayed);
  u.bind(7, cancelled ? std::string("cancelled; the outputs hold the best point so far") : std::string());
  u.bind(8, id);
  u.exec();
  tx.Commit();
  return 0;
}

}  // namespace sinsid::service
