// The service library (include/sinsid/service/service.hpp) on a temporary
// data folder, without HTTP: what the HTTP suite cannot see from outside.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "replay/replay_test_util.hpp"
#include "sinsid/core/atomic_file.hpp"
#include "sinsid/core/hash.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/noise/allan_job.hpp"
#include "sinsid/noise/static_calibration_job.hpp"
#include "sinsid/solvers/fleet.hpp"
#include "sinsid/solvers/identify_job.hpp"
#include "sinsid/service/service.hpp"
#include "../src/service/store.hpp"

namespace sinsid::service {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

class ServiceLib : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(SINSID_BINARY_DIR) / "test_scratch" /
           ("service_lib_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    opt_.data_dir = dir_.string();
    opt_.max_attempts = 2;
    std::string err;
    svc_ = Service::Open(opt_, &err);
    ASSERT_TRUE(svc_) << err;
    admin_ = {"t", Role::kAdmin, "test"};
  }
  /// A unit with one short simulated drive; returns the drive id.
  std::string UnitWithDrive(const std::string& serial, int seed = 7) {
    EXPECT_EQ(svc_->CreateUnit(admin_, {{"serial", serial}, {"model", "m"}, {"factory_calibration", json::object()}}).status, 201);
    auto sim = test::Simulate(test::ShortScenarioJson(seed, 1, 50.0));
    const std::string tmp = (fs::path(svc_->TempDir()) / ("d-" + serial)).string();
    EXPECT_TRUE(io::WriteDriveFile(sim.drive, tmp, true).ok());
    Reply r = svc_->AddDriveFile(admin_, tmp, serial, "car", "2026-12-01", "a,b", "d.sdrv");
    EXPECT_EQ(r.status, 201) << r.body.dump();
    return r.body.value("id", "");
  }
  fs::path dir_;
  ServiceOptions opt_;
  std::unique_ptr<Service> svc_;
  Caller admin_;
};

TEST_F(ServiceLib, MigrationsRunOnceAndANewerDatabaseIsRefused) {
  EXPECT_EQ(svc_->CreateUnit(admin_, {{"serial", "U1"}, {"model", "m"}, {"factory_calibration", json::object()}}).status, 201);
  svc_.reset();
  std::string err;
  svc_ = Service::Open(opt_, &err);  // reopen: no migration runs again, data kept
  ASSERT_TRUE(svc_) << err;
  EXPECT_EQ(svc_->GetUnit("U1").status, 200);
  {
    auto db = svc_->store().Connect();
    EXPECT_EQ(db->execAndGet("PRAGMA user_version").getInt(), kSchemaVersion);
    EXPECT_EQ(db->execAndGet("PRAGMA journal_mode").getString(), "wal");
    EXPECT_EQ(db->execAndGet("PRAGMA foreign_keys").getInt(), 1);
    db->exec("PRAGMA user_version=99");
  }
  svc_.reset();
  EXPECT_FALSE(Service::Open(opt_, &err));
  EXPECT_NE(err.find("newer"), std::string::npos) << err;
}

TEST_F(ServiceLib, TokensAreStoredOnlyAsHashesAndRevocable) {
  Reply r = svc_->CreateToken("alice", Role::kApprover);
  ASSERT_EQ(r.status, 201);
  const std::string token = r.body["token"];
  EXPECT_EQ(token.size(), 71u);  // "sinsid_" + 64 hex digits = 256 bits
  EXPECT_NE(svc_->CreateToken("bob", Role::kReader).body["token"], token);
  EXPECT_EQ(svc_->CreateToken("alice", Role::kReader).status, 409);
  {
    auto db = svc_->store().Connect();
    SQLite::Statement q(*db, "SELECT sha256 FROM tokens WHERE name = 'alice'");
    ASSERT_TRUE(q.executeStep());
    EXPECT_EQ(q.getColumn(0).getString(), Sha256Hex(token));
  }
  std::ifstream f(dir_ / "sinsid.db", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(f)), {});
  EXPECT_EQ(bytes.find(token.substr(7)), std::string::npos);
  auto who = svc_->Authenticate(token, "1.2.3.4");
  ASSERT_TRUE(who);
  EXPECT_EQ(who->token_name, "alice");
  EXPECT_EQ(who->role, Role::kApprover);
  std::string wrong = token;  // one hex digit changed (always to another digit: the token is random)
  wrong.back() = wrong.back() == '0' ? '1' : '0';
  EXPECT_FALSE(svc_->Authenticate(wrong, "x"));
  EXPECT_FALSE(svc_->Authenticate("", "x"));
  EXPECT_EQ(svc_->RevokeToken("alice").status, 200);
  EXPECT_FALSE(svc_->Authenticate(token, "x"));
  EXPECT_EQ(svc_->RevokeToken("nobody").status, 404);
}

TEST_F(ServiceLib, UnitInputIsCheckedAndNamed) {
  auto bad = svc_->CreateUnit(admin_, {{"serial", "../x"}, {"model", "m"}, {"factory_calibration", json::object()}});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.body["error"]["field"], "serial");
  bad = svc_->CreateUnit(admin_, {{"serial", "U1"}, {"model", 3}, {"factory_calibration", json::object()}});
  EXPECT_EQ(bad.body["error"]["field"], "model");
  bad = svc_->CreateUnit(admin_, {{"serial", "U1"}, {"model", "m"}, {"factory_calibration", {{"no_such_key", 1}}}});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.body["error"]["field"].get<std::string>().rfind("factory_calibration", 0), 0u) << bad.body.dump();
  bad = svc_->CreateUnit(admin_, {{"serial", "U1"}, {"model", "m"}, {"factory_calibration", json::object()}, {"x", 1}});
  EXPECT_EQ(bad.body["error"]["field"], "x");
  EXPECT_EQ(svc_->CreateUnit(admin_, {{"serial", "U1"}, {"model", "m"}, {"factory_calibration", json::object()}}).status, 201);
  EXPECT_EQ(svc_->CreateUnit(admin_, {{"serial", "U1"}, {"model", "m"}, {"factory_calibration", json::object()}}).status, 409);
}

TEST_F(ServiceLib, DrivesAreContentAddressedAndIdempotent) {
  const std::string id = UnitWithDrive("U1");
  ASSERT_EQ(id.size(), 64u);
  const std::string path = svc_->ArtifactPath(id);
  ASSERT_FALSE(path.empty());
  EXPECT_EQ(*Sha256File(path), id);
  // Same bytes again: the same drive (200), to another unit: 409.
  const std::string tmp = (fs::path(svc_->TempDir()) / "again").string();
  fs::copy_file(path, tmp);
  EXPECT_EQ(svc_->AddDriveFile(admin_, tmp, "U1", "car", "", "", "").status, 200);
  EXPECT_FALSE(fs::exists(tmp));
  EXPECT_EQ(svc_->CreateUnit(admin_, {{"serial", "U2"}, {"model", "m"}, {"factory_calibration", json::object()}}).status, 201);
  fs::copy_file(path, tmp);
  EXPECT_EQ(svc_->AddDriveFile(admin_, tmp, "U2", "car", "", "", "").status, 409);
  // A truncated drive is refused, naming the problem, and leaves nothing.
  {
    std::ifstream in(path, std::ios::binary);
    std::string b((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(tmp, std::ios::binary) << b.substr(0, b.size() / 2);
  }
  Reply r = svc_->AddDriveFile(admin_, tmp, "U1", "car", "", "", "cut.sdrv");
  EXPECT_EQ(r.status, 400);
  EXPECT_NE(r.body["error"]["message"].get<std::string>().find("cut.sdrv"), std::string::npos) << r.body.dump();
  EXPECT_FALSE(fs::exists(tmp));
  EXPECT_EQ(svc_->ListDrives("U1", "", "b").body["drives"].size(), 1u);
  EXPECT_EQ(svc_->ListDrives("U1", "", "zzz").body["drives"].size(), 0u);
}

TEST_F(ServiceLib, QueueOrderIsPriorityThenFifoAndCrashedWorkersAreRetriedThenFailed) {
  const std::string d = UnitWithDrive("U1");
  auto submit = [&](int prio) {
    Reply r = svc_->SubmitJob(admin_, {{"kind", "replay"}, {"unit", "U1"}, {"drives", {d}}, {"priority", prio}});
    EXPECT_EQ(r.status, 201) << r.body.dump();
    return r.body["id"].get<int64_t>();
  };
  const int64_t a = submit(0), b = submit(5), c = submit(0);
  EXPECT_EQ(svc_->ClaimNextJob(), b);
  EXPECT_EQ(svc_->ClaimNextJob(), a);
  EXPECT_EQ(svc_->ClaimNextJob(), c);
  EXPECT_EQ(svc_->ClaimNextJob(), 0);
  // max_attempts 2: the first crash queues it again, the second fails it.
  svc_->WorkerLost(b, "worker killed by SIGKILL");
  json j = svc_->GetJob(std::to_string(b)).body;
  EXPECT_EQ(j["state"], "queued");
  EXPECT_NE(j["error"].get<std::string>().find("SIGKILL"), std::string::npos);
  EXPECT_EQ(svc_->ClaimNextJob(), b);
  svc_->WorkerLost(b, "worker killed by SIGSEGV");
  j = svc_->GetJob(std::to_string(b)).body;
  EXPECT_EQ(j["state"], "failed");
  EXPECT_EQ(j["attempts"], 2);
  EXPECT_NE(j["error"].get<std::string>().find("SIGSEGV"), std::string::npos);
  // Finished jobs cannot be cancelled; queued ones at once.
  EXPECT_EQ(svc_->CancelJob(admin_, std::to_string(b)).status, 409);
  const int64_t e = submit(0);
  EXPECT_EQ(svc_->CancelJob(admin_, std::to_string(e)).body["state"], "cancelled");
  EXPECT_EQ(svc_->CountJobs("running"), 2);
}

TEST_F(ServiceLib, IdempotencyKeysAndTheQueueLimit) {
  const std::string d = UnitWithDrive("U1");
  json body = {{"kind", "replay"}, {"unit", "U1"}, {"drives", {d}}, {"idempotency_key", "k1"}};
  Reply first = svc_->SubmitJob(admin_, body);
  ASSERT_EQ(first.status, 201);
  Reply again = svc_->SubmitJob(admin_, body);
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(again.body["id"], first.body["id"]);
  body["priority"] = 3;
  EXPECT_EQ(svc_->SubmitJob(admin_, body).status, 422);
  svc_.reset();
  opt_.queue_limit = 1;
  std::string err;
  svc_ = Service::Open(opt_, &err);
  Reply full = svc_->SubmitJob(admin_, {{"kind", "replay"}, {"unit", "U1"}, {"drives", {d}}});
  EXPECT_EQ(full.status, 429);
  EXPECT_GT(full.retry_after_s, 0);
  // Options are checked as the CLI checks its flags.
  Reply bad = svc_->SubmitJob(admin_, {{"kind", "identify"}, {"unit", "U1"}, {"drives", {d}}, {"options", {{"max-evals", "x"}}}});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.body["error"]["field"], "options.max-evals") << bad.body.dump();
  bad = svc_->SubmitJob(admin_, {{"kind", "identify"}, {"unit", "U1"}, {"drives", {d}}, {"options", {{"output", "/etc"}}}});
  EXPECT_EQ(bad.body["error"]["field"], "options.output");
}

TEST_F(ServiceLib, OneApprovedVersionAndApprovalNeedsAPassingVerdict) {
  UnitWithDrive("U1");
  {
    // Two proposals as a worker writes them, one failing its QA verdict.
    auto db = svc_->store().Connect();
    for (int v : {1, 2}) {
      SQLite::Statement q(*db,
                          "INSERT INTO calibrations(unit, version, state, created_utc, qa_json, config_json) "
                          "VALUES('U1', ?, 'proposed', 'now', ?, '{}')");
      q.bind(1, v);
      q.bind(2, json{{"pass", v == 1}, {"reasons", v == 1 ? json::array() : json::array({"hold-out worse"})}}.dump());
      q.exec();
    }
  }
  Reply refused = svc_->DecideCalibration(admin_, "U1", "2", true, json::object());
  EXPECT_EQ(refused.status, 409);
  EXPECT_EQ(refused.body["error"]["code"], "qa_failed");
  EXPECT_NE(refused.body["error"]["message"].get<std::string>().find("hold-out worse"), std::string::npos);
  EXPECT_EQ(svc_->DecideCalibration(admin_, "U1", "1", true, {{"comment", "ok"}}).body["state"], "approved");
  EXPECT_EQ(svc_->GetUnit("U1").body["current_version"], 1);
  EXPECT_EQ(svc_->DecideCalibration(admin_, "U1", "1", false, json::object()).status, 409);  // no longer proposed
  EXPECT_EQ(svc_->DecideCalibration(admin_, "U1", "2", false, {{"comment", "no"}}).body["state"], "rejected");
  // The database itself holds "one approved version per unit".
  auto db = svc_->store().Connect();
  EXPECT_THROW(db->exec("UPDATE calibrations SET state = 'approved' WHERE unit = 'U1' AND version = 2"), SQLite::Exception);
}

std::string ReadFile(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

/// A job through RunWorker (the worker process's function, in process here)
/// gives the bytes of the direct library call with the same request.
TEST_F(ServiceLib, WorkerJobsAreTheLibraryCallsByteForByte) {
  const std::string d = UnitWithDrive("U1");
  const json opts = {{"params", "gnss.all.sigma_scale,gyro.z.scale_factor_ppm"}, {"max-evals", 12},
                     {"max-iterations", 3}, {"max-rounds", 1}};
  Reply sub = svc_->SubmitJob(admin_, {{"kind", "identify"}, {"unit", "U1"}, {"drives", {d}}, {"options", opts}});
  ASSERT_EQ(sub.status, 201) << sub.body.dump();
  const int64_t id = sub.body["id"];
  ASSERT_EQ(svc_->ClaimNextJob(), id);
  ASSERT_EQ(RunWorker(opt_, id), 0);
  json job = svc_->GetJob(std::to_string(id)).body;
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  EXPECT_EQ(job["calibration_version"], 1);
  EXPECT_GT(svc_->GetJob(std::to_string(id)).body["progress"].size(), 0u);
  // The direct call, config = the unit's (factory) calibration as a file.
  const std::string cfg = (dir_ / "factory.json").string();
  ASSERT_TRUE(core::WriteFileAtomic(cfg, "{}").ok());
  json rq = opts;
  rq["drives"] = {svc_->ArtifactPath(d)};
  rq["config"] = cfg;
  rq["output"] = (dir_ / "direct").string();
  auto req = solvers::IdentifyRequestFromJson(rq, "test");
  ASSERT_TRUE(req.ok());
  ASSERT_TRUE(solvers::RunIdentifyJob(*req).ok());
  for (const char* f : {"calibration.json", "trace.csv"}) {
    EXPECT_EQ(ReadFile(svc_->ArtifactPath(job["artifacts"][f])), ReadFile((dir_ / "direct" / f).string())) << f;
  }
  // The proposal is that calibration, with a row per parameter.
  json cal = svc_->GetCalibration("U1", "1").body;
  EXPECT_EQ(cal["state"], "proposed");
  EXPECT_EQ(cal["config"].dump(), json::parse(ReadFile((dir_ / "direct" / "calibration.json").string())).dump());
  ASSERT_EQ(cal["parameters"].size(), 2u);
  for (const auto& p : cal["parameters"]) {
    EXPECT_DOUBLE_EQ(p["delta"].get<double>(), p["value"].get<double>() - p["previous"].get<double>()) << p.dump();
  }

  // allan of a drive, as `sinsid allan DRIVE --format sdrv`.
  sub = svc_->SubmitJob(admin_, {{"kind", "allan"}, {"unit", "U1"}, {"drives", {d}}, {"options", {{"gm-terms", 1}}}});
  ASSERT_EQ(sub.status, 201) << sub.body.dump();
  ASSERT_EQ(svc_->ClaimNextJob(), sub.body["id"].get<int64_t>());
  ASSERT_EQ(RunWorker(opt_, sub.body["id"]), 0);
  job = svc_->GetJob(std::to_string(sub.body["id"].get<int64_t>())).body;
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  auto areq = noise::AllanRequestFromJson({{"inputs", {svc_->ArtifactPath(d)}}, {"format", "sdrv"}, {"gm-terms", 1},
                                           {"output", (dir_ / "allan").string()}}, "test");
  ASSERT_TRUE(areq.ok());
  ASSERT_TRUE(noise::RunAllanJob(*areq).ok());
  EXPECT_EQ(ReadFile(svc_->ArtifactPath(job["artifacts"]["noise-priors.json"])),
            ReadFile((dir_ / "allan" / "noise-priors.json").string()));
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "allan"}, {"unit", "U1"}, {"drives", {d}}, {"options", {{"gm-terms", "x"}}}})
                .body["error"]["field"], "options.gm-terms");

  // A report job on the identification's artifacts.
  sub = svc_->SubmitJob(admin_, {{"kind", "report"}, {"unit", "U1"}, {"options", {{"job", id}}}});
  ASSERT_EQ(sub.status, 201) << sub.body.dump();
  ASSERT_EQ(svc_->ClaimNextJob(), sub.body["id"].get<int64_t>());
  if (RunWorker(opt_, sub.body["id"]) == 0) {
    job = svc_->GetJob(std::to_string(sub.body["id"].get<int64_t>())).body;
    EXPECT_EQ(job["state"], "succeeded") << job.dump();
    EXPECT_GT(ReadFile(svc_->ArtifactPath(job["artifacts"]["report.html"])).size(), 10000u);
  } else {
    // Only without `npm ci` in web/ (no uPlot): then the error says so.
    job = svc_->GetJob(std::to_string(sub.body["id"].get<int64_t>())).body;
    EXPECT_NE(job["error"].get<std::string>().find("npm"), std::string::npos) << job.dump();
  }
}

TEST_F(ServiceLib, FleetJobIsTheFleetBatchByteForByteAndProposesPerUnit) {
  const std::string d1 = UnitWithDrive("U1");
  const std::string d2 = UnitWithDrive("U2", 8);
  ASSERT_EQ(svc_->CreateUnit(admin_, {{"serial", "U3"}, {"model", "m"}, {"factory_calibration", json::object()}}).status, 201);
  const json opts = {{"params", "gnss.all.sigma_scale,gyro.z.scale_factor_ppm"}, {"max-evals", 12},
                     {"max-iterations", 3}, {"max-rounds", 1}};
  // Submission checks: units are listed with their own drives; no single unit.
  const json units = json::array({{{"unit", "U1"}, {"drives", {d1}}}, {{"unit", "U2"}, {"drives", {d2}}}});
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "fleet"}, {"unit", "U1"}, {"units", units}}).body["error"]["field"], "unit");
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "fleet"}}).body["error"]["field"], "units");
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "fleet"}, {"units", {{{"unit", "U1"}, {"drives", {d2}}}}}}).body["error"]["field"],
            "units[0].drives[0]");  // U2's drive
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "fleet"}, {"units", {{{"unit", "U3"}, {"drives", json::array()}}}}}).body["error"]["field"],
            "units[0].drives");
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "fleet"}, {"units", units}, {"options", {{"outage", {"1:2"}}}}}).body["error"]["field"],
            "options.outage");
  EXPECT_EQ(svc_->SubmitJob(admin_, {{"kind", "identify"}, {"units", units}}).body["error"]["field"], "units");
  Reply sub = svc_->SubmitJob(admin_, {{"kind", "fleet"}, {"units", units}, {"options", opts}});
  ASSERT_EQ(sub.status, 201) << sub.body.dump();
  const int64_t id = sub.body["id"];
  EXPECT_TRUE(sub.body["unit"].is_null());
  EXPECT_EQ(sub.body["drives"], json::array());  // a fleet's drives are per unit
  ASSERT_EQ(sub.body["units"].size(), 2u);
  EXPECT_EQ(sub.body["units"][0]["config_version"], 0);
  EXPECT_EQ(svc_->ListJobs("", "U2", "fleet").body["jobs"].size(), 1u);  // listed under each of its units
  EXPECT_EQ(svc_->ListJobs("", "U3", "").body["jobs"].size(), 0u);
  ASSERT_EQ(svc_->ClaimNextJob(), id);
  ASSERT_EQ(RunWorker(opt_, id), 0);
  json job = svc_->GetJob(std::to_string(id)).body;
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  for (const auto& u : job["units"]) {
    EXPECT_EQ(u["status"], "ok") << u.dump();
    EXPECT_EQ(u["calibration_version"], 1) << u.dump();
  }
  // The same batch through the library with a manifest of the same files.
  json mu = json::array();
  for (const auto& [serial, d] : {std::pair{"U1", d1}, std::pair{"U2", d2}}) {
    const std::string cfg = (dir_ / (std::string(serial) + ".json")).string();
    ASSERT_TRUE(core::WriteFileAtomic(cfg, "{}").ok());
    mu.push_back({{"name", serial}, {"drives", {svc_->ArtifactPath(d)}}, {"config", cfg}});
  }
  const std::string mp = (dir_ / "manifest.json").string();
  ASSERT_TRUE(core::WriteFileAtomic(mp, json{{"schema_version", 1}, {"options", opts}, {"units", mu}}.dump()).ok());
  const std::string out = (dir_ / "fleet").string();
  auto m = solvers::ReadFleetManifest(mp, out);
  ASSERT_TRUE(m.ok()) << m.error().ToString();
  solvers::FleetBatchHooks h;
  h.report = false;
  auto res = solvers::RunFleetBatch(*m, out, false, h);
  ASSERT_TRUE(res.ok()) << res.error().ToString();
  EXPECT_EQ(res->ran, 2);
  EXPECT_EQ(res->failed, 0);
  for (const char* serial : {"U1", "U2"}) {
    for (const char* f : {"calibration.json", "trace.csv"}) {
      const std::string name = std::string("units/") + serial + "/" + f;
      ASSERT_TRUE(job["artifacts"].contains(name)) << name << " " << job["artifacts"].dump();
      EXPECT_EQ(ReadFile(svc_->ArtifactPath(job["artifacts"][name])), ReadFile((fs::path(out) / "units" / serial / f).string()))
          << name;
    }
    json cal = svc_->GetCalibration(serial, "1").body;
    EXPECT_EQ(cal["state"], "proposed");
    EXPECT_EQ(cal["job_id"], id);
    EXPECT_EQ(cal["config"].dump(), json::parse(ReadFile((fs::path(out) / "units" / serial / "calibration.json").string())).dump());
  }
  EXPECT_TRUE(job["artifacts"].contains("fleet-summary.json"));
  EXPECT_TRUE(job["artifacts"].contains("index.html"));
  // A report job of a fleet job is refused (its reports are its artifacts).
  Reply rep = svc_->SubmitJob(admin_, {{"kind", "report"}, {"unit", "U1"}, {"options", {{"job", id}}}});
  EXPECT_EQ(rep.status, 400);
  EXPECT_EQ(rep.body["error"]["code"], "bad_option") << rep.body.dump();
  // A unit whose drive cannot be read fails alone; with no unit finished the job fails, naming it.
  sub = svc_->SubmitJob(admin_, {{"kind", "fleet"}, {"units", {{{"unit", "U1"}, {"drives", {d1}}}}}, {"options", opts}});
  ASSERT_EQ(sub.status, 201) << sub.body.dump();
  fs::remove(svc_->ArtifactPath(d1));
  ASSERT_EQ(svc_->ClaimNextJob(), sub.body["id"].get<int64_t>());
  EXPECT_EQ(RunWorker(opt_, sub.body["id"]), 0);
  job = svc_->GetJob(std::to_string(sub.body["id"].get<int64_t>())).body;
  EXPECT_EQ(job["state"], "failed") << job.dump();
  EXPECT_EQ(job["units"][0]["status"], "failed") << job.dump();
  EXPECT_NE(job["error"].get<std::string>().find("no unit finished: U1: "), std::string::npos) << job.dump();
  EXPECT_EQ(svc_->GetCalibration("U1", "2").status, 404);  // no proposal
}

TEST_F(ServiceLib, SchemaVersion1MigratesKeepingJobsAndCalibrations) {
  svc_.reset();
  fs::remove_all(dir_);
  fs::create_directories(dir_);
  {
    // A version-1 database, as the first release wrote it.
    SQLite::Database db((dir_ / "sinsid.db").string(), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    db.exec("PRAGMA foreign_keys=ON");
    db.exec(MigrationSql(0));
    db.exec("PRAGMA user_version=1");
    db.exec("INSERT INTO units VALUES('U1', 'm', '2026-12-01T00:00:00.000Z')");
    db.exec("INSERT INTO jobs(kind, state, unit, drives_json, holdout_json, options_json, config_json, config_version, "
            "max_attempts, created_utc, request_sha256, submitted_by, calibration_version) VALUES('identify', 'succeeded', "
            "'U1', '[]', '[]', '{}', '{}', 0, 3, '2026-12-01T00:00:00.000Z', 'x', 't', 1)");
    db.exec("INSERT INTO calibrations(unit, version, state, job_id, created_utc, config_json) "
            "VALUES('U1', 0, 'factory', NULL, 'c', '{}'), ('U1', 1, 'proposed', 1, 'c', '{}')");
  }
  std::string err;
  svc_ = Service::Open(opt_, &err);
  ASSERT_TRUE(svc_) << err;
  json job = svc_->GetJob("1").body;
  EXPECT_EQ(job["state"], "succeeded") << job.dump();
  EXPECT_EQ(job["unit"], "U1");
  EXPECT_EQ(job["units"], json::array());
  EXPECT_EQ(svc_->GetCalibration("U1", "1").body["job_id"], 1);
  auto db = svc_->store().Connect();
  EXPECT_EQ(db->execAndGet("PRAGMA user_version").getInt(), kSchemaVersion);
  {
    SQLite::Statement fk(*db, "PRAGMA foreign_key_check");
    EXPECT_FALSE(fk.executeStep());  // no dangling reference
  }
  EXPECT_EQ(db->execAndGet("PRAGMA integrity_check").getString(), "ok");
  EXPECT_EQ(db->execAndGet("SELECT COUNT(*) FROM sqlite_master WHERE type = 'index' AND name = 'jobs_queue'").getInt(), 1);
  EXPECT_EQ(db->execAndGet("SELECT COUNT(*) FROM sqlite_master WHERE name = 'jobs_v2'").getInt(), 0);
  // The rebuilt table keeps its constraints: a fleet job has no single unit.
  EXPECT_THROW(db->exec("INSERT INTO jobs(kind, state, unit, drives_json, holdout_json, options_json, config_json, "
                        "config_version, max_attempts, created_utc, request_sha256, submitted_by) VALUES('fleet', "
                        "'queued', 'U1', '[]', '[]', '{}', '', 0, 3, 'c', 'y', 't')"),
               SQLite::Exception);
  EXPECT_THROW(db->exec("INSERT INTO jobs(kind, state, unit, drives_json, holdout_json, options_json, config_json, "
                        "config_version, max_attempts, created_utc, request_sha256, submitted_by) VALUES('identify', "
                        "'queued', 'NOPE', '[]', '[]', '{}', '', 0, 3, 'c', 'z', 't')"),
               SQLite::Exception);
}

TEST_F(ServiceLib, CalibrateStaticReadsOnlyUnderTheImportRoot) {
  // Canonical: the service records the resolved input paths.
  const fs::path data = fs::weakly_canonical(fs::path(SINSID_SHARED_DATASETS) / "imu_tk-xsens-multipos");
  if (!fs::exists(data / "xsens_acc.mat")) GTEST_SKIP() << "shared xsens data absent";
  svc_.reset();
  opt_.import_root = data.string();
  std::string err;
  svc_ = Service::Open(opt_, &err);
  ASSERT_EQ(svc_->CreateUnit(admin_, {{"serial", "X1"}, {"model", "xsens"}, {"factory_calibration", json::object()}}).status, 201);
  const json opts = {{"acc", "xsens_acc.mat"}, {"gyro", "xsens_gyro.mat"}, {"offset-counts", 32768}, {"gyro-counts-per-si", 6258}};
  Reply bad = svc_->SubmitJob(admin_, {{"kind", "calibrate-static"}, {"unit", "X1"}, {"options", {{"acc", "../x"}, {"gyro", "g"}}}});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.body["error"]["field"], "options.acc");
  Reply sub = svc_->SubmitJob(admin_, {{"kind", "calibrate-static"}, {"unit", "X1"}, {"options", opts}});
  ASSERT_EQ(sub.status, 201) << sub.body.dump();
  ASSERT_EQ(svc_->ClaimNextJob(), sub.body["id"].get<int64_t>());
  ASSERT_EQ(RunWorker(opt_, sub.body["id"]), 0);
  json job = svc_->GetJob(std::to_string(sub.body["id"].get<int64_t>())).body;
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  json rq = opts;
  rq["acc"] = (data / "xsens_acc.mat").string();
  rq["gyro"] = (data / "xsens_gyro.mat").string();
  rq["output"] = (dir_ / "direct").string();
  auto req = noise::StaticCalibrationRequestFromJson(rq, "test");
  ASSERT_TRUE(req.ok());
  ASSERT_TRUE(noise::RunStaticCalibrationJob(*req).ok());
  for (const auto& e : fs::directory_iterator(dir_ / "direct")) {
    const std::string name = e.path().filename().string();
    ASSERT_TRUE(job["artifacts"].contains(name)) << name;
    EXPECT_EQ(ReadFile(svc_->ArtifactPath(job["artifacts"][name])), ReadFile(e.path().string())) << name;
  }
}

TEST(QaVerdict, HoldoutThatGotWorseFailsAndNamesTheDrive) {
  json qa = {{"solver", {{"interrupted", false}}},
             {"metrics", {{"before", {{{"drive", "a"}, {"innovation_objective", -100.0}}}},
                          {"after", {{{"drive", "a"}, {"innovation_objective", -120.0}}}}}},
             {"cross_validation", {{"before", {{{"drive", "h"}, {"outage_ds_rms_m", 10.0}}}},
                                   {"after", {{{"drive", "h"}, {"outage_ds_rms_m", 10.4}}}}}}};
  EXPECT_TRUE(QaVerdict(qa, 0.05)["pass"]);
  qa["cross_validation"]["after"][0]["outage_ds_rms_m"] = 10.6;
  json v = QaVerdict(qa, 0.05);
  EXPECT_FALSE(v["pass"]);
  ASSERT_EQ(v["reasons"].size(), 1u);
  EXPECT_NE(v["reasons"][0].get<std::string>().find("hold-out drive h"), std::string::npos);
  qa["solver"]["interrupted"] = true;
  EXPECT_EQ(QaVerdict(qa, 0.05)["reasons"].size(), 2u);
  // A negative log-likelihood objective that grew (got worse) fails too.
  json q2 = {{"metrics", {{"before", {{{"innovation_objective", -100.0}}}}, {"after", {{{"innovation_objective", -90.0}}}}}}};
  EXPECT_FALSE(QaVerdict(q2, 0.05)["pass"]);
}

TEST(AtomicFile, ReplacesWholeAndRefusesWithoutOverwrite) {
  const fs::path dir = fs::path(SINSID_BINARY_DIR) / "test_scratch" / "atomic_file";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string p = (dir / "a.txt").string();
  ASSERT_TRUE(core::WriteFileAtomic(p, "one", false).ok());
  EXPECT_FALSE(core::WriteFileAtomic(p, "two", false).ok());
  ASSERT_TRUE(core::WriteFileAtomic(p, "three", true).ok());
  std::ifstream in(p);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(in)), {}), "three");
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(n, 1);  // no temporary file left
  EXPECT_FALSE(core::WriteFileAtomic((dir / "no" / "such" / "x").string(), "x").ok());
}

}  // namespace
}  // namespace sinsid::service
