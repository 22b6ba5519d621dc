// The service's operations (include/sinsid/service/service.hpp): units,
// calibration versions, drives, jobs, QA export, tokens, audit, metrics.
// State machines and schema: docs/service.md.
#include "sinsid/service/service.hpp"

#include <fcntl.h>
#include <openssl/rand.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <fstream>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <regex>
#include <set>

#include "sinsid/core/atomic_file.hpp"
#include "sinsid/core/hash.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/summary.hpp"
#include "sinsid/io/importers.hpp"
#include "sinsid/noise/allan_job.hpp"
#include "sinsid/noise/static_calibration_job.hpp"
#include "sinsid/replay/preset.hpp"
#include "sinsid/replay/replay.hpp"
#include "sinsid/solvers/identify_job.hpp"
#include <sqlite3.h>

#include "store.hpp"

namespace sinsid::service {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr size_t kMaxListItems = 1000;  // drives / holdout / tags per request
constexpr size_t kMaxString = 4096;

const std::regex& SerialPattern() {
  static const std::regex r("^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$");
  return r;
}
const std::regex& NamePattern() {  // tags, file names, idempotency keys
  static const std::regex r("^[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$");
  return r;
}
bool IsSha256(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}
/// YYYY-MM-DD of a real calendar day (Gregorian).
bool ValidCalendarDate(const std::string& d) {
  static const std::regex r("^([0-9]{4})-([0-9]{2})-([0-9]{2})$");
  std::smatch m;
  if (!std::regex_match(d, m, r)) return false;
  const int y = std::stoi(m[1]), mo = std::stoi(m[2]), day = std::stoi(m[3]);
  static const int days[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (mo < 1 || mo > 12 || day < 1) return false;
  const bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
  return day <= days[mo - 1] + (mo == 2 && leap ? 1 : 0);
}
bool ValidDate(const std::string& d) { return d.empty() || ValidCalendarDate(d); }
/// RFC 3339 UTC as the API writes it (date, or date and time with Z).
bool ValidTime(const std::string& t) {
  static const std::regex r("^([0-9]{4}-[0-9]{2}-[0-9]{2})(T([0-9]{2}):([0-9]{2}):([0-9]{2})(\\.[0-9]{1,3})?Z)?$");
  std::smatch m;
  if (!std::regex_match(t, m, r) || !ValidCalendarDate(m[1])) return false;
  if (!m[2].matched) return true;
  return std::stoi(m[3]) < 24 && std::stoi(m[4]) < 60 && std::stoi(m[5]) < 61;
}
bool ValidPair(const std::string& s) {  // START_S:LENGTH_S / PERIOD_S:LENGTH_S
  static const std::regex r("^[0-9]+(\\.[0-9]*)?:[0-9]+(\\.[0-9]*)?$");
  if (!std::regex_match(s, r)) return false;
  return std::stod(s.substr(s.find(':') + 1)) > 0;
}
const std::set<std::string>& DriveKinds() {
  static const std::set<std::string> k = {"flight", "car", "static", "walk", "other"};
  return k;
}

/// Unknown, missing and mistyped keys of a request body: the first one, as
/// a 400 naming the field.
std::optional<Reply> CheckObject(const json& body, const std::set<std::string>& allowed,
                                 const std::set<std::string>& required) {
  if (!body.is_object()) return ErrorReply(400, "bad_request", "the body must be a JSON object", "");
  for (auto it = body.begin(); it != body.end(); ++it) {
    if (!allowed.count(it.key())) return ErrorReply(400, "unknown_field", "unknown field", it.key());
  }
  for (const auto& k : required) {
    if (!body.contains(k)) return ErrorReply(400, "missing_field", "required field is missing", k);
  }
  return std::nullopt;
}
std::optional<Reply> CheckString(const json& body, const std::string& key, bool required = false) {
  if (!body.contains(key)) {
    if (required) return ErrorReply(400, "missing_field", "required field is missing", key);
    return std::nullopt;
  }
  if (!body[key].is_string()) return ErrorReply(400, "wrong_type", "must be a string", key);
  if (body[key].get_ref<const std::string&>().size() > kMaxString) {
    return ErrorReply(400, "too_long", "longer than 4096 bytes", key);
  }
  return std::nullopt;
}

std::string Str(SQLite::Statement& q, int i) { return q.getColumn(i).isNull() ? "" : q.getColumn(i).getString(); }
json ParseStored(const std::string& s) {
  json j = json::parse(s, nullptr, false);
  return j.is_discarded() ? json() : j;
}
json NullOr(SQLite::Statement& q, int i) {
  return q.getColumn(i).isNull() ? json(nullptr) : json(q.getColumn(i).getInt64());
}

bool UnitExists(SQLite::Database& db, const std::string& serial) {
  SQLite::Statement q(db, "SELECT 1 FROM units WHERE serial = ?");
  q.bind(1, serial);
  return q.executeStep();
}

int64_t CurrentVersion(SQLite::Database& db, const std::string& serial);

json UnitJson(SQLite::Database& db, const std::string& serial) {
  SQLite::Statement q(db,
                      "SELECT u.serial, u.model, u.created_utc, c.config_json FROM units u JOIN calibrations c "
                      "ON c.unit = u.serial AND c.version = 0 WHERE u.serial = ?");
  q.bind(1, serial);
  if (!q.executeStep()) return json();
  return {{"serial", Str(q, 0)},
          {"model", Str(q, 1)},
          {"created_utc", Str(q, 2)},
          {"factory_calibration", ParseStored(Str(q, 3))},
          {"current_version", CurrentVersion(db, serial)}};
}

constexpr const char* kCalibrationColumns =
    "unit, version, state, job_id, created_utc, decided_by, decided_utc, comment, qa_json, parameters_json, "
    "config_json";
json CalibrationJsonRow(SQLite::Statement& q) {
  return {{"unit", Str(q, 0)},
          {"version", q.getColumn(1).getInt64()},
          {"state", Str(q, 2)},
          {"job_id", NullOr(q, 3)},
          {"created_utc", Str(q, 4)},
          {"decided_by", Str(q, 5)},
          {"decided_utc", Str(q, 6)},
          {"comment", Str(q, 7)},
          {"qa", ParseStored(Str(q, 8))},
          {"parameters", ParseStored(Str(q, 9))},
          {"config", ParseStored(Str(q, 10))}};
}

/// Current approved version of a unit (the factory version 0 when none).
int64_t CurrentVersion(SQLite::Database& db, const std::string& serial) {
  SQLite::Statement q(db, "SELECT version FROM calibrations WHERE unit = ? AND state = 'approved'");
  q.bind(1, serial);
  return q.executeStep() ? q.getColumn(0).getInt64() : 0;
}

constexpr const char* kDriveColumns =
    "id, unit, kind, date, tags_json, filename, size_bytes, imu_samples, duration_s, created_utc";
json DriveJsonRow(SQLite::Statement& q) {
  return {{"id", Str(q, 0)},          {"sha256", Str(q, 0)},
          {"serial", Str(q, 1)},      {"kind", Str(q, 2)},
          {"date", Str(q, 3)},        {"tags", ParseStored(Str(q, 4))},
          {"filename", Str(q, 5)},    {"size_bytes", q.getColumn(6).getInt64()},
          {"imu_samples", q.getColumn(7).getInt64()}, {"duration_s", q.getColumn(8).getDouble()},
          {"created_utc", Str(q, 9)}};
}

constexpr const char* kJobColumns =
    "id, kind, state, unit, drives_json, holdout_json, options_json, priority, attempts, max_attempts, created_utc, "
    "started_utc, finished_utc, progress_json, error, artifacts_json, calibration_version, worker_pid, "
    "config_version, idempotency_key, units_json";
json JobJsonRow(SQLite::Statement& q) {
  // A fleet job's units: serial, drives, holdout, the calibration version
  // it started from and, once done, the status and proposed version of each.
  json units = ParseStored(Str(q, 20));
  for (auto& u : units) u.erase("config");
  return {{"id", q.getColumn(0).getInt64()},
          {"kind", Str(q, 1)},
          {"state", Str(q, 2)},
          {"unit", q.getColumn(3).isNull() ? json(nullptr) : json(Str(q, 3))},
          {"units", units},
          {"drives", ParseStored(Str(q, 4))},
          {"holdout", ParseStored(Str(q, 5))},
          {"options", ParseStored(Str(q, 6))},
          {"priority", q.getColumn(7).getInt64()},
          {"attempts", q.getColumn(8).getInt64()},
          {"max_attempts", q.getColumn(9).getInt64()},
          {"created_utc", Str(q, 10)},
          {"started_utc", q.getColumn(11).isNull() ? json(nullptr) : json(Str(q, 11))},
          {"finished_utc", q.getColumn(12).isNull() ? json(nullptr) : json(Str(q, 12))},
          {"progress", ParseStored(Str(q, 13))},
          {"error", Str(q, 14)},
          {"artifacts", ParseStored(Str(q, 15))},
          {"calibration_version", NullOr(q, 16)},
          {"worker_pid", NullOr(q, 17)},
          {"config_version", q.getColumn(18).getInt64()},
          {"idempotency_key", q.getColumn(19).isNull() ? json(nullptr) : json(Str(q, 19))}};
}

std::optional<int64_t> ParseId(const std::string& s) {
  if (s.empty() || s.size() > 18) return std::nullopt;
  for (char c : s) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  return std::stoll(s);
}

bool IsFinished(const std::string& state) { return state == "succeeded" || state == "failed" || state == "cancelled"; }

/// Options a job may carry (the CLI flag names); the server supplies drives,
/// holdout, config and output itself.
const std::set<std::string>& IdentifyOptionKeys() {
  static const std::set<std::string> k = {"params", "priors", "param-config", "solver", "objective", "loss",
                                          "max-rounds", "max-iterations", "max-evals", "threads", "starts",
                                          "restarts", "max-time", "min-gain", "differences", "preset", "report"};
  return k;
}
const std::set<std::string>& JobKinds() {
  static const std::set<std::string> k = {"identify", "replay", "report", "allan", "calibrate-static", "fleet"};
  return k;
}
std::string JoinKinds() { return "identify, fleet, replay, report, allan or calibrate-static"; }
/// A fleet job's options: the fleet manifest's (schemas/fleet-manifest.schema.json),
/// report, and ranks-per-unit (under a launcher; `fleet identify --ranks-per-unit`).
const std::set<std::string>& FleetOptionKeys() {
  static const std::set<std::string> k = {"params", "priors", "param-config", "solver", "objective", "loss",
                                          "max-rounds", "max-iterations", "max-evals", "threads", "starts",
                                          "restarts", "max-time", "min-gain", "differences", "preset", "report", "ranks-per-unit"};
  return k;
}
/// allan of static drives (the .sdrv inputs are the job's drives).
const std::set<std::string>& AllanOptionKeys() {
  static const std::set<std::string> k = {"points-per-octave", "gm-terms", "robust", "outlier-k", "report"};
  return k;
}
/// calibrate-static: the imu_tk-format files are paths under the import root.
const std::set<std::string>& StaticCalibrationOptionKeys() {
  static const std::set<std::string> k = {"acc", "gyro", "gravity", "init-static-s", "offset-counts",
                                          "acc-counts-per-si", "gyro-counts-per-si", "gyro-cost", "acc-samples",
                                          "rescale-counts", "allow-implausible"};
  return k;
}
const std::set<std::string>& ReportOptionKeys() {
  static const std::set<std::string> k = {"job"};
  return k;
}
const std::set<std::string>& ReplayOptionKeys() {
  static const std::set<std::string> k = {"preset", "outage-every", "outage", "smooth", "report"};
  return k;
}

}  // namespace

const char* ToString(Role r) {
  switch (r) {
    case Role::kReader: return "reader";
    case Role::kSubmitter: return "submitter";
    case Role::kApprover: return "approver";
    case Role::kAdmin: return "admin";
  }
  return "reader";
}
std::optional<Role> RoleFromString(const std::string& s) {
  for (Role r : {Role::kReader, Role::kSubmitter, Role::kApprover, Role::kAdmin}) {
    if (s == ToString(r)) return r;
  }
  return std::nullopt;
}

Reply ErrorReply(int status, std::string code, std::string message, std::string field) {
  Reply r;
  r.status = status;
  r.body = {{"error", {{"code", std::move(code)}, {"message", std::move(message)}, {"field", std::move(field)}}}};
  return r;
}

std::string NowUtc() {
  const auto now = std::chrono::system_clock::now();
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count();
  const std::time_t t = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms % 1000));
  return buf;
}

Service::~Service() = default;

std::unique_ptr<Service> Service::Open(const ServiceOptions& options, std::string* error) {
  std::error_code ec;
  fs::create_directories(fs::path(options.data_dir) / "artifacts", ec);
  fs::create_directories(fs::path(options.data_dir) / "tmp", ec);
  fs::create_directories(fs::path(options.data_dir) / "jobs", ec);
  if (ec) {
    *error = options.data_dir + ": cannot create the data folder: " + ec.message();
    return nullptr;
  }
  auto s = std::unique_ptr<Service>(new Service());
  s->options_ = options;
  s->store_ = Store::Open((fs::path(options.data_dir) / "sinsid.db").string(), error);
  if (!s->store_) return nullptr;
  return s;
}

std::string Service::TempDir() const { return (fs::path(options_.data_dir) / "tmp").string(); }

// --- tokens ------------------------------------------------------------------

Reply Service::CreateToken(const std::string& name, Role role) {
  if (!std::regex_match(name, NamePattern())) return ErrorReply(400, "bad_name", "token name: [A-Za-z0-9._:-], 1-128", "name");
  unsigned char raw[32];
  if (RAND_bytes(raw, sizeof raw) != 1) return ErrorReply(500, "internal", "no random bytes (OpenSSL RAND_bytes)");
  static const char* hex = "0123456789abcdef";
  std::string token = "sinsid_";
  for (unsigned char b : raw) {
    token += hex[b >> 4];
    token += hex[b & 15];
  }
  auto db = store_->Connect();
  try {
    SQLite::Statement q(*db, "INSERT INTO tokens(name, role, sha256, created_utc) VALUES(?,?,?,?)");
    q.bind(1, name);
    q.bind(2, ToString(role));
    q.bind(3, Sha256Hex(token));
    q.bind(4, NowUtc());
    q.exec();
  } catch (const SQLite::Exception& e) {
    if (e.getExtendedErrorCode() == SQLITE_CONSTRAINT_PRIMARYKEY || e.getErrorCode() == SQLITE_CONSTRAINT) {
      return ErrorReply(409, "duplicate", "a token with this name exists", "name");
    }
    throw;
  }
  Reply r;
  r.status = 201;
  r.body = {{"name", name}, {"role", ToString(role)}, {"token", token}};
  return r;
}

Reply Service::ListTokens() {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "SELECT name, role, created_utc, revoked FROM tokens ORDER BY name");
  json a = json::array();
  while (q.executeStep()) {
    a.push_back({{"name", Str(q, 0)}, {"role", Str(q, 1)}, {"created_utc", Str(q, 2)},
                 {"revoked", q.getColumn(3).getInt() != 0}});
  }
  Reply r;
  r.body = {{"tokens", a}};
  return r;
}

Reply Service::RevokeToken(const std::string& name) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "UPDATE tokens SET revoked = 1 WHERE name = ?");
  q.bind(1, name);
  if (q.exec() == 0) return ErrorReply(404, "not_found", "no token with this name", "name");
  Reply r;
  r.body = {{"name", name}, {"revoked", true}};
  return r;
}

std::optional<Caller> Service::Authenticate(const std::string& token, const std::string& address) {
  if (token.size() != 71 || token.rfind("sinsid_", 0) != 0) return std::nullopt;
  auto db = store_->Connect();
  SQLite::Statement q(*db, "SELECT name, role FROM tokens WHERE sha256 = ? AND revoked = 0");
  q.bind(1, Sha256Hex(token));
  if (!q.executeStep()) return std::nullopt;
  auto role = RoleFromString(Str(q, 1));
  if (!role) return std::nullopt;
  return Caller{Str(q, 0), *role, address};
}

void Service::AuditLog(const Caller& c, const std::string& action, const std::string& target) {
  auto db = store_->Connect();
  SQLite::Statement q(*db,
                      "INSERT INTO audit(time_utc, token_name, role, action, target, address) VALUES(?,?,?,?,?,?)");
  q.bind(1, NowUtc());
  q.bind(2, c.token_name);
  q.bind(3, ToString(c.role));
  q.bind(4, action);
  q.bind(5, target);
  q.bind(6, c.address);
  q.exec();
}

Reply Service::Audit() {
  auto db = store_->Connect();
  SQLite::Statement q(*db,
                      "SELECT id, time_utc, token_name, role, action, target, address FROM audit ORDER BY id DESC "
                      "LIMIT 10000");
  json a = json::array();
  while (q.executeStep()) {
    a.push_back({{"id", q.getColumn(0).getInt64()}, {"time_utc", Str(q, 1)}, {"token_name", Str(q, 2)},
                 {"role", Str(q, 3)}, {"action", Str(q, 4)}, {"target", Str(q, 5)}, {"address", Str(q, 6)}});
  }
  Reply r;
  r.body = {{"audit", a}};
  return r;
}

// --- units and calibrations --------------------------------------------------

Reply Service::CreateUnit(const Caller& c, const json& body) {
  if (auto e = CheckObject(body, {"serial", "model", "factory_calibration"}, {"serial", "model", "factory_calibration"})) {
    return *e;
  }
  if (auto e = CheckString(body, "serial", true)) return *e;
  if (auto e = CheckString(body, "model", true)) return *e;
  const std::string serial = body["serial"];
  if (!std::regex_match(serial, SerialPattern())) {
    return ErrorReply(400, "bad_serial", "serial: 1-64 of [A-Za-z0-9._-], starting with a letter or digit", "serial");
  }
  const json& cal = body["factory_calibration"];
  if (!cal.is_object()) return ErrorReply(400, "wrong_type", "must be a replay config object", "factory_calibration");
  {
    // The same preset resolution and parser as `sinsid replay --config`.
    json j = cal;
    std::string note;
    if (Status s = replay::ResolveConfigPreset("", "factory_calibration", {}, &j, &note); !s) {
      return ErrorReply(400, "bad_config", s.error().ToString(), "factory_calibration");
    }
    if (!j.empty()) {
      auto parsed = replay::ReplayConfigFromJson(j, "factory_calibration");
      if (!parsed) return ErrorReply(400, "bad_config", parsed.error().ToString(), "factory_calibration." + parsed.error().field);
      std::string why;
      if (!parsed->IsValid(&why)) return ErrorReply(400, "bad_config", why, "factory_calibration");
    }
  }
  auto db = store_->Connect();
  WriteTransaction tx(db);
  if (UnitExists(*db, serial)) return ErrorReply(409, "duplicate", "a unit with this serial exists", "serial");
  const std::string now = NowUtc();
  {
    SQLite::Statement q(*db, "INSERT INTO units(serial, model, created_utc) VALUES(?,?,?)");
    q.bind(1, serial);
    q.bind(2, body["model"].get<std::string>());
    q.bind(3, now);
    q.exec();
  }
  {
    SQLite::Statement q(*db,
                        "INSERT INTO calibrations(unit, version, state, created_utc, decided_by, decided_utc, comment, "
                        "qa_json, config_json) VALUES(?, 0, 'factory', ?, ?, ?, 'factory calibration', "
                        "'{\"pass\":true,\"reasons\":[],\"checks\":[]}', ?)");
    q.bind(1, serial);
    q.bind(2, now);
    q.bind(3, c.token_name);
    q.bind(4, now);
    q.bind(5, cal.dump());
    q.exec();
  }
  tx.Commit();
  AuditLog(c, "unit.create", serial);
  Reply r;
  r.status = 201;
  r.body = UnitJson(*db, serial);
  return r;
}

Reply Service::ListUnits() {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "SELECT serial FROM units ORDER BY serial");
  std::vector<std::string> serials;
  while (q.executeStep()) serials.push_back(Str(q, 0));
  json a = json::array();
  for (const auto& s : serials) a.push_back(UnitJson(*db, s));
  Reply r;
  r.body = {{"units", a}};
  return r;
}

Reply Service::GetUnit(const std::string& serial) {
  auto db = store_->Connect();
  json u = UnitJson(*db, serial);
  if (u.is_null()) return ErrorReply(404, "not_found", "no unit with this serial", "serial");
  Reply r;
  r.body = u;
  return r;
}

Reply Service::ListCalibrations(const std::string& serial) {
  auto db = store_->Connect();
  if (!UnitExists(*db, serial)) return ErrorReply(404, "not_found", "no unit with this serial", "serial");
  SQLite::Statement q(*db, std::string("SELECT ") + kCalibrationColumns + " FROM calibrations WHERE unit = ? ORDER BY version");
  q.bind(1, serial);
  json a = json::array();
  while (q.executeStep()) a.push_back(CalibrationJsonRow(q));
  Reply r;
  r.body = {{"calibrations", a}};
  return r;
}

Reply Service::GetCalibration(const std::string& serial, const std::string& version) {
  auto v = ParseId(version);
  auto db = store_->Connect();
  if (!UnitExists(*db, serial)) return ErrorReply(404, "not_found", "no unit with this serial", "serial");
  if (!v) return ErrorReply(404, "not_found", "no such calibration version", "version");
  SQLite::Statement q(*db,
                      std::string("SELECT ") + kCalibrationColumns + " FROM calibrations WHERE unit = ? AND version = ?");
  q.bind(1, serial);
  q.bind(2, *v);
  if (!q.executeStep()) return ErrorReply(404, "not_found", "no such calibration version", "version");
  Reply r;
  r.body = CalibrationJsonRow(q);
  return r;
}

Reply Service::CurrentCalibration(const std::string& serial) {
  auto db = store_->Connect();
  if (!UnitExists(*db, serial)) return ErrorReply(404, "not_found", "no unit with this serial", "serial");
  SQLite::Statement q(*db, "SELECT config_json FROM calibrations WHERE unit = ? AND version = ?");
  q.bind(1, serial);
  q.bind(2, CurrentVersion(*db, serial));
  if (!q.executeStep()) return ErrorReply(404, "not_found", "no calibration", "serial");
  Reply r;
  r.body = ParseStored(Str(q, 0));
  return r;
}

Reply Service::DecideCalibration(const Caller& c, const std::string& serial, const std::string& version, bool approve,
                                 const json& body) {
  if (auto e = CheckObject(body, {"comment"}, {})) return *e;
  if (auto e = CheckString(body, "comment")) return *e;
  auto v = ParseId(version);
  auto db = store_->Connect();
  if (!UnitExists(*db, serial)) return ErrorReply(404, "not_found", "no unit with this serial", "serial");
  if (!v) return ErrorReply(404, "not_found", "no such calibration version", "version");
  WriteTransaction tx(db);
  SQLite::Statement q(*db, "SELECT state, qa_json FROM calibrations WHERE unit = ? AND version = ?");
  q.bind(1, serial);
  q.bind(2, *v);
  if (!q.executeStep()) return ErrorReply(404, "not_found", "no such calibration version", "version");
  const std::string state = Str(q, 0);
  const json qa = ParseStored(Str(q, 1));
  q.reset();
  if (state != "proposed") {
    return ErrorReply(409, "not_proposed", "version " + version + " is " + state + ", not proposed", "version");
  }
  if (approve && !(qa.is_object() && qa.value("pass", false))) {
    std::string why = "QA verdict failed";
    if (qa.is_object() && qa.contains("reasons")) {
      for (const auto& r : qa["reasons"]) why += "; " + r.get<std::string>();
    }
    return ErrorReply(409, "qa_failed", why, "version");
  }
  const std::string now = NowUtc();
  const std::string comment = body.value("comment", std::string());
  if (approve) {
    SQLite::Statement sup(*db, "UPDATE calibrations SET state = 'superseded' WHERE unit = ? AND state = 'approved'");
    sup.bind(1, serial);
    sup.exec();
  }
  SQLite::Statement u(*db,
                      "UPDATE calibrations SET state = ?, decided_by = ?, decided_utc = ?, comment = ? WHERE unit = ? "
                      "AND version = ?");
  u.bind(1, approve ? "approved" : "rejected");
  u.bind(2, c.token_name);
  u.bind(3, now);
  u.bind(4, comment);
  u.bind(5, serial);
  u.bind(6, *v);
  u.exec();
  tx.Commit();
  AuditLog(c, approve ? "calibration.approve" : "calibration.reject", serial + "/" + version);
  return GetCalibration(serial, version);
}

// --- drives ------------------------------------------------------------------

Reply Service::AddDriveFile(const Caller& c, const std::string& tmp_path, const std::string& serial,
                            const std::string& kind, const std::string& date, const std::string& tags,
                            const std::string& filename) {
  struct Cleanup {
    std::string p;
    ~Cleanup() {
      std::error_code ec;
      if (!p.empty()) fs::remove(p, ec);
    }
  } cleanup{tmp_path};
  if (serial.empty()) return ErrorReply(400, "missing_field", "query parameter serial is required", "serial");
  if (!std::regex_match(serial, SerialPattern())) return ErrorReply(400, "bad_serial", "not a valid serial", "serial");
  const std::string k = kind.empty() ? "other" : kind;
  if (!DriveKinds().count(k)) return ErrorReply(400, "bad_kind", "kind: flight, car, static, walk or other", "kind");
  if (!ValidDate(date)) return ErrorReply(400, "bad_date", "date: YYYY-MM-DD", "date");
  json tag_list = json::array();
  if (!tags.empty()) {
    size_t start = 0;
    while (start <= tags.size()) {
      const size_t comma = tags.find(',', start);
      const std::string t = tags.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      if (!std::regex_match(t, NamePattern())) return ErrorReply(400, "bad_tag", "tag: 1-128 of [A-Za-z0-9._:-]", "tags");
      tag_list.push_back(t);
      if (tag_list.size() > kMaxListItems) return ErrorReply(400, "too_many", "at most 1000 tags", "tags");
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  }
  if (!filename.empty() && !std::regex_match(filename, NamePattern())) {
    return ErrorReply(400, "bad_filename", "file name: 1-128 of [A-Za-z0-9._:-], no folders", "filename");
  }
  {
    auto db = store_->Connect();
    if (!UnitExists(*db, serial)) return ErrorReply(404, "not_found", "no unit with this serial", "serial");
  }
  // The same reader as every command: format, checksums, monotonic time.
  auto drive = io::ReadDriveFile(tmp_path);
  if (!drive) {
    Error e = drive.error();
    e.file = filename.empty() ? "upload" : filename;
    return ErrorReply(400, "bad_drive", e.ToString(), "body");
  }
  // The header's content digest is covered only by a checksum: an upload's is
  // checked against its samples once, here (replays then trust it).
  if (Status s = io::VerifyContentSha256(*drive, filename.empty() ? "upload" : filename); !s) {
    return ErrorReply(400, "bad_drive", s.error().ToString(), "body");
  }
  const int64_t samples = static_cast<int64_t>(drive->imu.records.size());
  const double duration = samples > 1 ? static_cast<double>(drive->imu.records[samples - 1].t_ns -
                                                            drive->imu.records[0].t_ns) * 1e-9
                                      : 0.0;
  std::error_code ec;
  const int64_t size = static_cast<int64_t>(fs::file_size(tmp_path, ec));
  std::string err;
  const std::string sha = PutArtifactFile(tmp_path, &err);
  if (sha.empty()) return ErrorReply(500, "storage", err);
  cleanup.p.clear();
  auto db = store_->Connect();
  WriteTransaction tx(db);
  {
    SQLite::Statement q(*db, std::string("SELECT ") + kDriveColumns + " FROM drives WHERE id = ?");
    q.bind(1, sha);
    if (q.executeStep()) {
      if (Str(q, 1) != serial) {
        return ErrorReply(409, "other_unit", "this drive is registered to unit " + Str(q, 1), "serial");
      }
      Reply r;
      r.status = 200;
      r.body = DriveJsonRow(q);
      return r;
    }
  }
  SQLite::Statement ins(*db,
                        "INSERT INTO drives(id, unit, kind, date, tags_json, filename, size_bytes, imu_samples, "
                        "duration_s, created_utc) VALUES(?,?,?,?,?,?,?,?,?,?)");
  ins.bind(1, sha);
  ins.bind(2, serial);
  ins.bind(3, k);
  ins.bind(4, date);
  ins.bind(5, tag_list.dump());
  ins.bind(6, filename.empty() ? sha.substr(0, 12) + ".sdrv" : filename);
  ins.bind(7, size);
  ins.bind(8, samples);
  ins.bind(9, duration);
  ins.bind(10, NowUtc());
  ins.exec();
  tx.Commit();
  AuditLog(c, "drive.add", sha);
  Reply r = GetDrive(sha);
  r.status = 201;
  return r;
}

std::optional<Reply> Service::ImportPath(const std::string& rel, const std::string& field, std::string* out) const {
  if (options_.import_root.empty()) return ErrorReply(403, "no_import_root", "this server has no --import-root", field);
  // Paths stay under the import root, also through symbolic links.
  const fs::path p(rel);
  if (rel.empty() || p.is_absolute()) return ErrorReply(400, "bad_path", "a path relative to the import root", field);
  for (const auto& part : p) {
    if (part == "..") return ErrorReply(400, "bad_path", "'..' is not allowed", field);
  }
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(options_.import_root, ec);
  const fs::path full = fs::weakly_canonical(root / p, ec);
  const std::string fr = full.string(), rr = root.string();
  if (ec || fr.compare(0, rr.size(), rr) != 0 || (fr.size() > rr.size() && fr[rr.size()] != '/')) {
    return ErrorReply(400, "bad_path", "outside the import root", field);
  }
  if (!fs::exists(full, ec)) return ErrorReply(404, "not_found", "no such file under the import root", field);
  *out = full.string();
  return std::nullopt;
}

Reply Service::RegisterDrive(const Caller& c, const json& body) {
  if (options_.import_root.empty()) {
    return ErrorReply(403, "no_import_root", "this server has no --import-root", "path");
  }
  if (auto e = CheckObject(body, {"path", "format", "mapping", "serial", "kind", "date", "tags"}, {"path", "serial"})) {
    return *e;
  }
  for (const char* k : {"path", "format", "mapping", "serial", "kind", "date"}) {
    if (auto e = CheckString(body, k)) return *e;
  }
  if (body.contains("tags") && !body["tags"].is_array()) return ErrorReply(400, "wrong_type", "must be an array", "tags");
  std::string data_path;
  if (auto e = ImportPath(body["path"], "path", &data_path)) return *e;
  const fs::path data(data_path);
  std::vector<std::string> inputs;
  const std::string format = body.value("format", std::string("sdrv"));
  if (body.contains("mapping")) {
    std::string m;
    if (auto e = ImportPath(body["mapping"], "mapping", &m)) return *e;
    inputs.push_back(m);
  }
  inputs.push_back(data.string());
  std::string tags;
  if (body.contains("tags")) {
    if (body["tags"].size() > kMaxListItems) return ErrorReply(400, "too_many", "at most 1000 tags", "tags");
    for (size_t i = 0; i < body["tags"].size(); ++i) {
      if (!body["tags"][i].is_string()) return ErrorReply(400, "wrong_type", "must be a string", "tags[" + std::to_string(i) + "]");
      tags += (i ? "," : "") + body["tags"][i].get<std::string>();
    }
  }
  const std::string tmp = (fs::path(TempDir()) / ("register." + std::to_string(::getpid()) + "." +
                                                  std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()) +
                                                  ".sdrv")).string();
  if (format == "sdrv") {
    std::error_code ec;
    fs::copy_file(data, tmp, ec);
    if (ec) return ErrorReply(400, "bad_path", "cannot read: " + ec.message(), "path");
  } else {
    auto formats = io::ImportFormats();
    if (std::find(formats.begin(), formats.end(), format) == formats.end()) {
      return ErrorReply(400, "bad_format", "unknown import format", "format");
    }
    auto imported = io::Import(format, inputs, {});
    if (!imported) return ErrorReply(400, "import_failed", imported.error().ToString(), "path");
    if (Status s = io::WriteDriveFile(imported->drive, tmp, false); !s) {
      return ErrorReply(500, "storage", s.error().ToString());
    }
  }
  return AddDriveFile(c, tmp, body["serial"], body.value("kind", std::string()), body.value("date", std::string()),
                      tags, data.filename().string());
}

Reply Service::AddUploadedImport(const Caller& c, const std::string& tmp_path, const std::string& format,
                                 const std::string& mapping, const std::string& serial, const std::string& kind,
                                 const std::string& date, const std::string& tags, const std::string& filename) {
  struct Cleanup {
    std::vector<std::string> p;
    ~Cleanup() {
      std::error_code ec;
      for (const auto& f : p) fs::remove(f, ec);
    }
  } cleanup{{tmp_path}};
  if (format == "gnss-ins-sim" || format == "comma2k19") {
    return ErrorReply(400, "bad_format", format + " is a folder: register it under --import-root (POST /v1/drives/register)",
                      "format");
  }
  auto formats = io::ImportFormats();
  if (std::find(formats.begin(), formats.end(), format) == formats.end()) {
    return ErrorReply(400, "bad_format", "unknown import format (sdrv, kf-gins, rtklib-pos, csv)", "format");
  }
  if (!filename.empty() && !std::regex_match(filename, NamePattern())) {
    return ErrorReply(400, "bad_filename", "file name: 1-128 of [A-Za-z0-9._:-], no folders", "filename");
  }
  std::vector<std::string> inputs;
  if (format == "csv") {
    // The mapping is a file the operator put under the import root (or one
    // of datasets/mappings copied there): never a path from the request body.
    if (mapping.empty()) return ErrorReply(400, "missing_field", "a csv upload needs mapping=PATH under --import-root", "mapping");
    std::string m;
    if (auto e = ImportPath(mapping, "mapping", &m)) return *e;
    inputs.push_back(m);
  } else if (!mapping.empty()) {
    return ErrorReply(400, "unknown_field", "mapping is for format csv only", "mapping");
  }
  // Importers may read the file name's extension (.gz): keep the client's.
  const std::string named = tmp_path + "-" + (filename.empty() ? std::string("upload") : filename);
  std::error_code ec;
  fs::rename(tmp_path, named, ec);
  if (ec) return ErrorReply(500, "storage", "cannot rename the upload: " + ec.message());
  cleanup.p = {named};
  inputs.push_back(named);
  auto imported = io::Import(format, inputs, {});
  if (!imported) {
    Error e = imported.error();
    if (e.file == named) e.file = filename.empty() ? "upload" : filename;
    return ErrorReply(400, "import_failed", e.ToString(), "body");
  }
  const std::string sdrv = named + ".sdrv";
  if (Status s = io::WriteDriveFile(imported->drive, sdrv, true); !s) return ErrorReply(500, "storage", s.error().ToString());
  return AddDriveFile(c, sdrv, serial, kind, date, tags, filename);
}

Reply Service::ListDrives(const std::string& serial, const std::string& kind, const std::string& tag) {
  if (!serial.empty() && !std::regex_match(serial, SerialPattern())) return ErrorReply(400, "bad_serial", "not a valid serial", "serial");
  if (!kind.empty() && !DriveKinds().count(kind)) return ErrorReply(400, "bad_kind", "kind: flight, car, static, walk or other", "kind");
  if (!tag.empty() && !std::regex_match(tag, NamePattern())) return ErrorReply(400, "bad_tag", "tag: 1-128 of [A-Za-z0-9._:-]", "tag");
  auto db = store_->Connect();
  SQLite::Statement q(*db, std::string("SELECT ") + kDriveColumns +
                               " FROM drives WHERE (?1 = '' OR unit = ?1) AND (?2 = '' OR kind = ?2) ORDER BY created_utc, id");
  q.bind(1, serial);
  q.bind(2, kind);
  json a = json::array();
  while (q.executeStep()) {
    json d = DriveJsonRow(q);
    if (!tag.empty()) {
      bool has = false;
      for (const auto& t : d["tags"]) has = has || t == tag;
      if (!has) continue;
    }
    a.push_back(d);
  }
  Reply r;
  r.body = {{"drives", a}};
  return r;
}

Reply Service::GetDrive(const std::string& id) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, std::string("SELECT ") + kDriveColumns + " FROM drives WHERE id = ?");
  q.bind(1, id);
  if (!q.executeStep()) return ErrorReply(404, "not_found", "no drive with this id", "id");
  Reply r;
  r.body = DriveJsonRow(q);
  return r;
}

// --- jobs --------------------------------------------------------------------

Reply Service::SubmitJob(const Caller& c, const json& body) {
  if (auto e = CheckObject(body, {"kind", "unit", "units", "drives", "holdout", "options", "priority", "idempotency_key"},
                           {"kind"})) {
    return *e;
  }
  if (auto e = CheckString(body, "kind", true)) return *e;
  if (auto e = CheckString(body, "idempotency_key")) return *e;
  const std::string kind = body["kind"];
  if (!JobKinds().count(kind)) return ErrorReply(400, "bad_kind", "kind: " + JoinKinds(), "kind");
  // A fleet job (sinsid fleet identify) names several units, each with its
  // drives; every other kind names one unit.
  const bool fleet = kind == "fleet";
  std::string unit;
  if (fleet) {
    for (const char* k : {"unit", "drives", "holdout"}) {
      if (body.contains(k)) {
        return ErrorReply(400, "unknown_field", "a fleet job lists units[] (unit, drives, holdout)", k);
      }
    }
    if (!body.contains("units")) return ErrorReply(400, "missing_field", "required field is missing", "units");
    if (!body["units"].is_array()) return ErrorReply(400, "wrong_type", "must be an array of {unit, drives, holdout}", "units");
    if (body["units"].empty() || body["units"].size() > kMaxListItems) {
      return ErrorReply(400, "out_of_range", "1 to 1000 units", "units");
    }
  } else {
    if (body.contains("units")) return ErrorReply(400, "unknown_field", "only fleet jobs list units", "units");
    if (!body.contains("unit")) return ErrorReply(400, "missing_field", "required field is missing", "unit");
    if (auto e = CheckString(body, "unit", true)) return *e;
    unit = body["unit"];
    if (kind != "report" && kind != "calibrate-static" && !body.contains("drives")) {
      return ErrorReply(400, "missing_field", "required field is missing", "drives");
    }
    if (!std::regex_match(unit, SerialPattern())) return ErrorReply(400, "bad_serial", "not a valid serial", "unit");
  }
  json options = body.value("options", json::object());
  if (!options.is_object()) return ErrorReply(400, "wrong_type", "must be an object", "options");
  const auto& allowed = kind == "identify"           ? IdentifyOptionKeys()
                        : kind == "fleet"            ? FleetOptionKeys()
                        : kind == "replay"           ? ReplayOptionKeys()
                        : kind == "allan"            ? AllanOptionKeys()
                        : kind == "calibrate-static" ? StaticCalibrationOptionKeys()
                                                     : ReportOptionKeys();
  for (auto it = options.begin(); it != options.end(); ++it) {
    if (!allowed.count(it.key())) return ErrorReply(400, "unknown_field", "not an option of " + kind + " jobs", "options." + it.key());
  }
  if (kind == "identify" || kind == "fleet") {
    // Types and values exactly as the CLI's request parser checks them.
    json probe = options;
    if (probe.contains("report") && !probe["report"].is_boolean()) {
      return ErrorReply(400, "wrong_type", "must be a boolean", "options.report");
    }
    probe.erase("report");
    if (probe.contains("ranks-per-unit")) {
      const json& g = probe["ranks-per-unit"];
      if (!g.is_number_integer() || g.get<int64_t>() < 0 || g.get<int64_t>() > 100000) {
        return ErrorReply(400, "bad_option", "an integer 0 (auto) to 100000", "options.ranks-per-unit");
      }
      probe.erase("ranks-per-unit");
    }
    probe["drives"] = json::array({"x"});
    probe["output"] = "x";
    auto req = solvers::IdentifyRequestFromJson(probe, "options");
    if (!req) return ErrorReply(400, "bad_option", req.error().message, "options." + req.error().field);
    if (Status v = solvers::ValidateIdentifyRequest(*req); !v) {
      return ErrorReply(400, "bad_option", v.error().message, "options." + v.error().field);
    }
  } else if (kind == "allan") {
    json probe = options;
    if (probe.contains("report") && !probe["report"].is_boolean()) {
      return ErrorReply(400, "wrong_type", "must be a boolean", "options.report");
    }
    probe.erase("report");
    probe["inputs"] = json::array({"x"});
    probe["output"] = "x";
    auto req = noise::AllanRequestFromJson(probe, "options");
    if (!req) return ErrorReply(400, "bad_option", req.error().message, "options." + req.error().field);
  } else if (kind == "calibrate-static") {
    if (body.contains("drives") || body.contains("holdout")) {
      return ErrorReply(400, "unknown_field", "calibrate-static reads options.acc and options.gyro (imu_tk files)", "drives");
    }
    json probe = options;
    for (const char* k : {"acc", "gyro"}) {
      if (!probe.contains(k) || !probe[k].is_string()) {
        return ErrorReply(400, "missing_field", "a path under --import-root", std::string("options.") + k);
      }
      std::string full;
      if (auto e = ImportPath(probe[k], std::string("options.") + k, &full)) return *e;
    }
    probe["output"] = "x";
    auto req = noise::StaticCalibrationRequestFromJson(probe, "options");
    if (!req) return ErrorReply(400, "bad_option", req.error().message, "options." + req.error().field);
  } else if (kind == "report") {
    if (!options.contains("job") || !options["job"].is_number_integer()) {
      return ErrorReply(400, "missing_field", "a report job names the finished job to report on: options.job (an id)",
                        "options.job");
    }
    if (body.contains("drives") || body.contains("holdout")) {
      return ErrorReply(400, "unknown_field", "a report job takes the drives of options.job", "drives");
    }
  } else {
    if (options.contains("preset") && options["preset"].is_string() &&
        !replay::FindImuPreset(options["preset"].get<std::string>())) {
      return ErrorReply(400, "bad_option", "expected navigation, tactical or mems", "options.preset");
    }
    if (options.contains("outage-every") && options["outage-every"].is_string() &&
        !ValidPair(options["outage-every"])) {
      return ErrorReply(400, "bad_option", "expected PERIOD_S:LENGTH_S, LENGTH_S > 0", "options.outage-every");
    }
    if (options.contains("preset") && !options["preset"].is_string()) return ErrorReply(400, "wrong_type", "must be a string", "options.preset");
    if (options.contains("outage-every") && !options["outage-every"].is_string()) {
      return ErrorReply(400, "wrong_type", "must be a string PERIOD_S:LENGTH_S", "options.outage-every");
    }
    if (options.contains("report") && !options["report"].is_boolean()) return ErrorReply(400, "wrong_type", "must be a boolean", "options.report");
    if (options.contains("smooth") && !options["smooth"].is_boolean()) return ErrorReply(400, "wrong_type", "must be a boolean", "options.smooth");
    if (options.contains("outage")) {
      if (!options["outage"].is_array() || options["outage"].size() > kMaxListItems) {
        return ErrorReply(400, "wrong_type", "must be an array of START_S:LENGTH_S strings", "options.outage");
      }
      for (const auto& o : options["outage"]) {
        if (!o.is_string()) return ErrorReply(400, "wrong_type", "must be an array of strings", "options.outage");
        if (!ValidPair(o)) return ErrorReply(400, "bad_option", "expected START_S:LENGTH_S, LENGTH_S > 0", "options.outage");
      }
    }
  }
  int64_t priority = 0;
  if (body.contains("priority")) {
    if (!body["priority"].is_number_integer()) return ErrorReply(400, "wrong_type", "must be an integer", "priority");
    priority = body["priority"].get<int64_t>();
    if (priority < -1000 || priority > 1000) return ErrorReply(400, "out_of_range", "-1000 to 1000", "priority");
  }
  std::string key;
  if (body.contains("idempotency_key")) {
    key = body["idempotency_key"];
    if (!std::regex_match(key, NamePattern())) return ErrorReply(400, "bad_key", "1-128 of [A-Za-z0-9._:-]", "idempotency_key");
  }
  auto db = store_->Connect();
  if (!fleet && !UnitExists(*db, unit)) return ErrorReply(404, "not_found", "no unit with this serial", "unit");
  auto check_drives_of = [&](const json& holder, const std::string& field, const std::string& unit,
                             json* out) -> std::optional<Reply> {
    *out = json::array();
    const std::string key = field.substr(field.rfind('.') + 1);
    if (!holder.contains(key)) return std::nullopt;
    const json& a = holder[key];
    if (!a.is_array()) return ErrorReply(400, "wrong_type", "must be an array of drive ids", field);
    if (a.size() > kMaxListItems) return ErrorReply(400, "too_many", "at most 1000 drives", field);
    std::set<std::string> seen;
    for (size_t i = 0; i < a.size(); ++i) {
      const std::string f = field + "[" + std::to_string(i) + "]";
      if (!a[i].is_string()) return ErrorReply(400, "wrong_type", "must be a drive id (SHA-256)", f);
      const std::string id = a[i];
      if (!IsSha256(id)) return ErrorReply(400, "bad_id", "not a drive id (64 hex digits)", f);
      if (!seen.insert(id).second) return ErrorReply(400, "duplicate", "drive listed twice", f);
      SQLite::Statement q(*db, "SELECT unit FROM drives WHERE id = ?");
      q.bind(1, id);
      if (!q.executeStep()) return ErrorReply(404, "not_found", "no drive with this id", f);
      if (Str(q, 0) != unit) return ErrorReply(400, "other_unit", "drive of unit " + Str(q, 0), f);
      out->push_back(id);
    }
    return std::nullopt;
  };
  auto check_drives = [&](const char* field, json* out) { return check_drives_of(body, field, unit, out); };
  auto check_holdout = [](const json& drives, const json& holdout) -> std::optional<Reply> {
    for (const auto& h : holdout) {
      for (const auto& d : drives) {
        if (h == d) return ErrorReply(400, "duplicate", "a drive cannot be fitted and held out", "holdout");
      }
    }
    return std::nullopt;
  };
  json drives = json::array(), holdout = json::array();
  json units = json::array();  // fleet: per unit its drives and its calibration at submission
  if (fleet) {
    std::set<std::string> serials;
    for (size_t i = 0; i < body["units"].size(); ++i) {
      const json& u = body["units"][i];
      const std::string at = "units[" + std::to_string(i) + "]";
      if (!u.is_object()) return ErrorReply(400, "wrong_type", "must be an object {unit, drives, holdout}", at);
      for (auto it = u.begin(); it != u.end(); ++it) {
        if (it.key() != "unit" && it.key() != "drives" && it.key() != "holdout") {
          return ErrorReply(400, "unknown_field", "a fleet unit has unit, drives and holdout", at + "." + it.key());
        }
      }
      if (!u.contains("unit") || !u["unit"].is_string()) return ErrorReply(400, "missing_field", "a unit serial", at + ".unit");
      const std::string serial = u["unit"];
      if (!std::regex_match(serial, SerialPattern())) return ErrorReply(400, "bad_serial", "not a valid serial", at + ".unit");
      if (!serials.insert(serial).second) return ErrorReply(400, "duplicate", "unit listed twice", at + ".unit");
      if (!UnitExists(*db, serial)) return ErrorReply(404, "not_found", "no unit with this serial", at + ".unit");
      json d, h;
      if (auto e = check_drives_of(u, at + ".drives", serial, &d)) return *e;
      if (auto e = check_drives_of(u, at + ".holdout", serial, &h)) return *e;
      if (d.empty()) return ErrorReply(400, "missing_field", "at least one drive", at + ".drives");
      if (auto e = check_holdout(d, h)) return *e;
      units.push_back({{"unit", serial}, {"drives", d}, {"holdout", h}});
    }
  } else {
    if (auto e = check_drives("drives", &drives)) return *e;
    if (auto e = check_drives("holdout", &holdout)) return *e;
  }
  if (kind == "report") {
    // The drives of the job reported on (provenance; the report shows the
    // replayed drive's GNSS and raw signals).
    SQLite::Statement q(*db, "SELECT unit, state, drives_json, kind FROM jobs WHERE id = ?");
    q.bind(1, options["job"].get<int64_t>());
    if (!q.executeStep()) return ErrorReply(404, "not_found", "no job with this id", "options.job");
    if (Str(q, 3) == "fleet") {
      return ErrorReply(400, "bad_option", "a fleet job's per-unit reports are among its artifacts (options.report)",
                        "options.job");
    }
    if (Str(q, 0) != unit) return ErrorReply(400, "other_unit", "job of unit " + Str(q, 0), "options.job");
    if (Str(q, 1) != "succeeded" && Str(q, 1) != "cancelled") {
      return ErrorReply(409, "not_finished", "the job is " + Str(q, 1) + ": nothing to report yet", "options.job");
    }
    if (Str(q, 3) == "report") return ErrorReply(400, "bad_option", "a report job cannot report on a report job", "options.job");
    drives = ParseStored(Str(q, 2));
  }
  if (drives.empty() && kind != "calibrate-static" && !fleet) return ErrorReply(400, "missing_field", "at least one drive", "drives");
  if (kind == "replay" && (drives.size() != 1 || !holdout.empty())) {
    return ErrorReply(400, "bad_request", "a replay job has exactly one drive and no holdout", "drives");
  }
  if (auto e = check_holdout(drives, holdout)) return *e;
  json canonical = body;
  canonical.erase("idempotency_key");
  const std::string request_sha = Sha256Hex(canonical.dump());
  WriteTransaction tx(db);
  if (!key.empty()) {
    SQLite::Statement q(*db, "SELECT id, request_sha256 FROM jobs WHERE idempotency_key = ?");
    q.bind(1, key);
    if (q.executeStep()) {
      if (Str(q, 1) != request_sha) {
        return ErrorReply(422, "idempotency_mismatch", "this idempotency key was used with a different body",
                          "idempotency_key");
      }
      Reply r = GetJob(std::to_string(q.getColumn(0).getInt64()));
      r.status = 200;
      return r;
    }
  }
  {
    SQLite::Statement q(*db, "SELECT COUNT(*) FROM jobs WHERE state = 'queued'");
    q.executeStep();
    if (q.getColumn(0).getInt64() >= options_.queue_limit) {
      Reply r = ErrorReply(429, "queue_full", "the queue holds " + std::to_string(options_.queue_limit) + " jobs", "");
      r.retry_after_s = 30;
      return r;
    }
  }
  // The job runs with the unit's current calibration at submission (a
  // fleet job: each unit's).
  auto current = [&](const std::string& serial, int64_t* version) {
    *version = CurrentVersion(*db, serial);
    SQLite::Statement q(*db, "SELECT config_json FROM calibrations WHERE unit = ? AND version = ?");
    q.bind(1, serial);
    q.bind(2, *version);
    return q.executeStep() ? Str(q, 0) : std::string();
  };
  int64_t version = 0;
  std::string config;
  if (fleet) {
    for (auto& u : units) {
      int64_t v = 0;
      u["config"] = current(u["unit"], &v);
      u["config_version"] = v;
    }
  } else {
    config = current(unit, &version);
  }
  SQLite::Statement ins(*db,
                        "INSERT INTO jobs(kind, state, unit, drives_json, holdout_json, options_json, config_json, "
                        "config_version, priority, max_attempts, created_utc, idempotency_key, request_sha256, "
                        "submitted_by, units_json) VALUES(?, 'queued', ?,?,?,?,?,?,?,?,?,?,?,?,?)");
  ins.bind(1, kind);
  if (fleet) {
    ins.bind(2);
  } else {
    ins.bind(2, unit);
  }
  ins.bind(14, units.dump());
  ins.bind(3, drives.dump());
  ins.bind(4, holdout.dump());
  ins.bind(5, options.dump());
  ins.bind(6, config);
  ins.bind(7, version);
  ins.bind(8, priority);
  ins.bind(9, options_.max_attempts);
  ins.bind(10, NowUtc());
  if (key.empty()) {
    ins.bind(11);
  } else {
    ins.bind(11, key);
  }
  ins.bind(12, request_sha);
  ins.bind(13, c.token_name);
  ins.exec();
  const int64_t id = db->getLastInsertRowid();
  {
    SQLite::Statement a(*db,
                        "INSERT INTO audit(time_utc, token_name, role, action, target, address) VALUES(?,?,?,?,?,?)");
    a.bind(1, NowUtc());
    a.bind(2, c.token_name);
    a.bind(3, ToString(c.role));
    a.bind(4, "job.submit");
    a.bind(5, std::to_string(id));
    a.bind(6, c.address);
    a.exec();
  }
  tx.Commit();  // the 201 is sent only after this: an accepted job is durable
  Reply r = GetJob(std::to_string(id));
  r.status = 201;
  return r;
}

Reply Service::ListJobs(const std::string& state, const std::string& unit, const std::string& kind) {
  static const std::set<std::string> states = {"queued", "running", "succeeded", "failed", "cancelled"};
  if (!state.empty() && !states.count(state)) {
    return ErrorReply(400, "bad_state", "state: queued, running, succeeded, failed or cancelled", "state");
  }
  if (!unit.empty() && !std::regex_match(unit, SerialPattern())) return ErrorReply(400, "bad_serial", "not a valid serial", "unit");
  if (!kind.empty() && !JobKinds().count(kind)) return ErrorReply(400, "bad_kind", "kind: " + JoinKinds(), "kind");
  auto db = store_->Connect();
  SQLite::Statement q(*db, std::string("SELECT ") + kJobColumns +
                               " FROM jobs WHERE (?1 = '' OR state = ?1) AND (?2 = '' OR unit = ?2 OR "
                               "EXISTS(SELECT 1 FROM json_each(jobs.units_json) WHERE json_extract(value, '$.unit') = ?2)) AND "
                               "(?3 = '' OR kind = ?3) ORDER BY id DESC LIMIT 10000");
  q.bind(1, state);
  q.bind(2, unit);
  q.bind(3, kind);
  json a = json::array();
  while (q.executeStep()) a.push_back(JobJsonRow(q));
  Reply r;
  r.body = {{"jobs", a}};
  return r;
}

std::optional<json> Service::JobJson(int64_t id, bool* finished) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?");
  q.bind(1, id);
  if (!q.executeStep()) return std::nullopt;
  json j = JobJsonRow(q);
  if (finished) *finished = IsFinished(j["state"]);
  return j;
}

Reply Service::GetJob(const std::string& id) {
  auto n = ParseId(id);
  std::optional<json> j;
  if (n) j = JobJson(*n, nullptr);
  if (!j) return ErrorReply(404, "not_found", "no job with this id", "id");
  Reply r;
  r.body = *j;
  return r;
}

Reply Service::CancelJob(const Caller& c, const std::string& id) {
  auto n = ParseId(id);
  if (!n) return ErrorReply(404, "not_found", "no job with this id", "id");
  int pid = 0;
  {
    auto db = store_->Connect();
    WriteTransaction tx(db);
    SQLite::Statement q(*db, "SELECT state, worker_pid, kind FROM jobs WHERE id = ?");
    q.bind(1, *n);
    if (!q.executeStep()) return ErrorReply(404, "not_found", "no job with this id", "id");
    const std::string state = Str(q, 0);
    pid = q.getColumn(1).isNull() ? 0 : q.getColumn(1).getInt();
    // A launched job (mpirun ...) cancels cooperatively: its rank 0 sees
    // the flag at the next solver iteration and writes its best point.
    if (!options_.launcher.empty() && LaunchedKind(Str(q, 2))) pid = 0;
    q.reset();
    if (IsFinished(state)) return ErrorReply(409, "finished", "the job is " + state, "id");
    if (state == "queued") {
      SQLite::Statement u(*db,
                          "UPDATE jobs SET state = 'cancelled', finished_utc = ?, error = 'cancelled before it ran', "
                          "cancel_requested = 1 WHERE id = ?");
      u.bind(1, NowUtc());
      u.bind(2, *n);
      u.exec();
      pid = 0;
    } else {
      SQLite::Statement u(*db, "UPDATE jobs SET cancel_requested = 1 WHERE id = ?");
      u.bind(1, *n);
      u.exec();
    }
    tx.Commit();
  }
  // A running worker stops at its next solver iteration and writes its best
  // point so far (as Ctrl-C does in the CLI).
  if (pid > 0) ::kill(pid, SIGTERM);
  AuditLog(c, "job.cancel", id);
  return GetJob(id);
}

bool LaunchedKind(const std::string& kind) { return kind == "identify" || kind == "fleet"; }

bool Service::CancelRequested(int64_t job) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "SELECT cancel_requested FROM jobs WHERE id = ?");
  q.bind(1, job);
  return q.executeStep() && q.getColumn(0).getInt() != 0;
}

int64_t Service::ClaimNextJob() {
  auto db = store_->Connect();
  SQLite::Statement q(*db,
                      "UPDATE jobs SET state = 'running', attempts = attempts + 1, started_utc = ?, worker_pid = NULL "
                      "WHERE id = (SELECT id FROM jobs WHERE state = 'queued' ORDER BY priority DESC, id LIMIT 1) "
                      "RETURNING id");
  q.bind(1, NowUtc());
  return q.executeStep() ? q.getColumn(0).getInt64() : 0;
}

void Service::SetWorkerPid(int64_t job, int pid) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "UPDATE jobs SET worker_pid = ? WHERE id = ? AND state = 'running'");
  q.bind(1, pid);
  q.bind(2, job);
  q.exec();
}

void Service::WorkerLost(int64_t job, const std::string& why) {
  auto db = store_->Connect();
  WriteTransaction tx(db);
  SQLite::Statement q(*db, "SELECT state, attempts, max_attempts, cancel_requested FROM jobs WHERE id = ?");
  q.bind(1, job);
  if (!q.executeStep() || Str(q, 0) != "running") return;  // the worker finished it itself
  const int64_t attempts = q.getColumn(1).getInt64(), max_attempts = q.getColumn(2).getInt64();
  const bool cancel = q.getColumn(3).getInt() != 0;
  q.reset();
  const std::string msg = "attempt " + std::to_string(attempts) + ": " + why;
  if (!cancel && attempts < max_attempts) {
    SQLite::Statement u(*db, "UPDATE jobs SET state = 'queued', worker_pid = NULL, error = ? WHERE id = ?");
    u.bind(1, msg + "; queued again");
    u.bind(2, job);
    u.exec();
  } else {
    SQLite::Statement u(*db,
                        "UPDATE jobs SET state = ?, worker_pid = NULL, error = ?, finished_utc = ? WHERE id = ?");
    u.bind(1, cancel ? "cancelled" : "failed");
    u.bind(2, cancel ? msg + "; cancelled" : msg + "; no attempts left");
    u.bind(3, NowUtc());
    u.bind(4, job);
    u.exec();
  }
  tx.Commit();
}

std::vector<std::pair<int64_t, int>> Service::RunningJobs() {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "SELECT id, worker_pid FROM jobs WHERE state = 'running' ORDER BY id");
  std::vector<std::pair<int64_t, int>> out;
  while (q.executeStep()) out.emplace_back(q.getColumn(0).getInt64(), q.getColumn(1).isNull() ? 0 : q.getColumn(1).getInt());
  return out;
}

int64_t Service::CountJobs(const std::string& state) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "SELECT COUNT(*) FROM jobs WHERE state = ?");
  q.bind(1, state);
  q.executeStep();
  return q.getColumn(0).getInt64();
}

void Service::SetProgress(int64_t job, const json& progress) {
  auto db = store_->Connect();
  SQLite::Statement q(*db, "UPDATE jobs SET progress_json = ? WHERE id = ? AND state = 'running'");
  q.bind(1, progress.dump());
  q.bind(2, job);
  q.exec();
}

// --- artifacts ---------------------------------------------------------------

std::string Service::ArtifactPath(const std::string& sha) const {
  if (!IsSha256(sha)) return "";
  const fs::path p = fs::path(options_.data_dir) / "artifacts" / sha.substr(0, 2) / sha;
  std::error_code ec;
  return fs::exists(p, ec) ? p.string() : "";
}

std::string Service::PutArtifactFile(const std::string& path, std::string* error) {
  auto sha = Sha256File(path);
  if (!sha) {
    *error = sha.error().ToString();
    return "";
  }
  const fs::path dir = fs::path(options_.data_dir) / "artifacts" / sha->substr(0, 2);
  std::error_code ec;
  fs::create_directories(dir, ec);
  const fs::path target = dir / *sha;
  if (fs::exists(target, ec)) {  // content-addressed: already stored
    fs::remove(path, ec);
    return *sha;
  }
  // The file's data is made durable, then it is renamed into the store (the
  // same file system: DIR/tmp and DIR/jobs): the name appears only with the
  // whole content behind it, and nothing is copied or held in memory.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 || ::fsync(fd) != 0) {
    if (fd >= 0) ::close(fd);
    *error = path + ": cannot fsync";
    return "";
  }
  ::close(fd);
  fs::rename(path, target, ec);
  if (ec) {
    *error = target.string() + ": cannot rename into the store: " + ec.message();
    return "";
  }
  if (Status s = core::SyncFolderOf(target.string()); !s) {
    *error = s.error().ToString();
    return "";
  }
  return *sha;
}

std::string Service::PutArtifactBytes(const std::string& bytes, std::string* error) {
  const std::string sha = Sha256Hex(bytes);
  const fs::path dir = fs::path(options_.data_dir) / "artifacts" / sha.substr(0, 2);
  std::error_code ec;
  fs::create_directories(dir, ec);
  const fs::path target = dir / sha;
  if (fs::exists(target, ec)) return sha;
  if (Status s = core::WriteFileAtomic(target.string(), bytes, true); !s) {
    *error = s.error().ToString();
    return "";
  }
  return sha;
}

// --- QA ----------------------------------------------------------------------

json QaVerdict(const json& qa, double tol) {
  json checks = json::array(), reasons = json::array();
  bool pass = true;
  auto add = [&](const std::string& name, bool ok, double value, double limit, const std::string& why) {
    checks.push_back({{"name", name}, {"pass", ok}, {"value", value}, {"limit", limit}});
    if (!ok) {
      pass = false;
      reasons.push_back(why);
    }
  };
  const bool interrupted = qa.contains("solver") && qa["solver"].value("interrupted", false);
  add("not_interrupted", !interrupted, interrupted ? 1.0 : 0.0, 0.0, "the identification was interrupted");
  auto metric = [](const json& m, const char* k) {
    return m.contains(k) && m[k].is_number() ? m[k].get<double>() : std::nan("");
  };
  if (qa.contains("metrics")) {
    const json& b = qa["metrics"]["before"];
    const json& a = qa["metrics"]["after"];
    for (size_t i = 0; i < std::min(b.size(), a.size()); ++i) {
      const double jb = metric(b[i], "innovation_objective"), ja = metric(a[i], "innovation_objective");
      if (std::isfinite(jb) && std::isfinite(ja)) {
        const double limit = jb + tol * std::abs(jb);
        add("drive[" + std::to_string(i) + "].innovation_objective", ja <= limit, ja, limit,
            "drive " + b[i].value("drive", std::to_string(i)) + ": innovation objective grew from " +
                std::to_string(jb) + " to " + std::to_string(ja));
      }
    }
  }
  if (qa.contains("cross_validation")) {
    const json& b = qa["cross_validation"]["before"];
    const json& a = qa["cross_validation"]["after"];
    for (size_t i = 0; i < std::min(b.size(), a.size()); ++i) {
      const double db = metric(b[i], "outage_ds_rms_m"), da = metric(a[i], "outage_ds_rms_m");
      if (std::isfinite(db) && std::isfinite(da)) {
        const double limit = db * (1.0 + tol);
        add("holdout[" + std::to_string(i) + "].outage_ds_rms_m", da <= limit, da, limit,
            "hold-out drive " + b[i].value("drive", std::to_string(i)) + " got worse: outage dS RMS " +
                std::to_string(db) + " -> " + std::to_string(da) + " m");
      }
    }
  }
  return {{"pass", pass}, {"reasons", reasons}, {"checks", checks}, {"holdout_tolerance", tol}};
}

Reply Service::QaExport(const std::string& since) {
  if (!since.empty() && !ValidTime(since)) {
    return ErrorReply(400, "bad_time", "since: RFC 3339 UTC, e.g. 2026-12-17T00:00:00Z", "since");
  }
  auto db = store_->Connect();
  SQLite::Statement q(*db, std::string("SELECT ") + kJobColumns +
                               " FROM jobs WHERE kind = 'identify' AND state IN ('succeeded','cancelled','failed') "
                               "AND finished_utc >= ? ORDER BY finished_utc, id");
  q.bind(1, since);
  std::vector<json> jobs;
  while (q.executeStep()) jobs.push_back(JobJsonRow(q));
  std::string out;
  for (const json& j : jobs) {
    json qa;
    if (j["artifacts"].contains("qa.json")) {
      const std::string p = ArtifactPath(j["artifacts"]["qa.json"]);
      if (!p.empty()) {
        std::ifstream in(p);
        qa = json::parse(in, nullptr, false);
        if (qa.is_discarded()) qa = json();
      }
    }
    auto drives_of = [&](const json& ids) {
      json a = json::array();
      for (const auto& id : ids) {
        Reply d = GetDrive(id);
        a.push_back({{"id", id}, {"sha256", id}, {"filename", d.ok() ? d.body["filename"] : json("")}});
      }
      return a;
    };
    json cal = {{"version", j["calibration_version"]}, {"state", ""}, {"decided_by", ""}, {"decided_utc", ""},
                {"comment", ""}};
    json verdicts = {{"pass", false}, {"reasons", json::array({"job " + j["state"].get<std::string>()})},
                     {"checks", json::array()}};
    if (j["calibration_version"].is_number()) {
      Reply c = GetCalibration(j["unit"], std::to_string(j["calibration_version"].get<int64_t>()));
      if (c.ok()) {
        for (const char* k : {"state", "decided_by", "decided_utc", "comment"}) cal[k] = c.body[k];
        verdicts = c.body["qa"];
      }
    } else if (qa.is_object()) {
      verdicts = QaVerdict(qa, options_.qa_holdout_tolerance);
    }
    json rec = {{"schema_version", 1},
                {"unit", j["unit"]},
                {"job_id", j["id"]},
                {"state", j["state"]},
                {"finished_utc", j["finished_utc"]},
                {"drives", drives_of(j["drives"])},
                {"holdout", drives_of(j["holdout"])},
                {"tool", qa.is_object() && qa.contains("tool") ? qa["tool"]
                                                               : json{{"name", "sinsid"},
                                                                      {"version", options_.tool_version},
                                                                      {"git_hash", options_.git_hash}}},
                {"config_sha256", qa.is_object() ? qa.value("config_sha256", std::string()) : std::string()},
                {"config_version", j["config_version"]},
                {"options", j["options"]},
                {"parameters", qa.is_object() && qa.contains("parameters") ? qa["parameters"] : json::array()},
                {"verdicts", verdicts},
                {"metrics", qa.is_object() && qa.contains("metrics")
                                ? json{{"before", qa["metrics"]["before"]}, {"after", qa["metrics"]["after"]}}
                                : json{{"before", json::array()}, {"after", json::array()}}},
                {"calibration", cal},
                {"artifacts", j["artifacts"]}};
    if (qa.is_object() && qa.contains("cross_validation")) rec["cross_validation"] = qa["cross_validation"];
    out += rec.dump() + "\n";
  }
  Reply r;
  r.content_type = "application/x-ndjson";
  r.text = std::move(out);
  return r;
}

// --- operations --------------------------------------------------------------

Reply Service::Health() {
  Reply r;
  r.body = {{"status", "ok"}, {"schema_version", kSchemaVersion}, {"version", options_.tool_version}};
  return r;
}

Reply Service::Metrics() {
  auto db = store_->Connect();
  std::string t;
  auto line = [&](const std::string& s) { t += s + "\n"; };
  std::map<std::string, int64_t> by_state;
  {
    SQLite::Statement q(*db, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    while (q.executeStep()) by_state[Str(q, 0)] = q.getColumn(1).getInt64();
  }
  line("# HELP sinsid_queue_length Jobs waiting for a worker.");
  line("# TYPE sinsid_queue_length gauge");
  line("sinsid_queue_length " + std::to_string(by_state["queued"]));
  line("# HELP sinsid_jobs_running Jobs a worker is running.");
  line("# TYPE sinsid_jobs_running gauge");
  line("sinsid_jobs_running " + std::to_string(by_state["running"]));
  line("# HELP sinsid_jobs_finished_total Finished jobs by final state.");
  line("# TYPE sinsid_jobs_finished_total counter");
  for (const char* s : {"succeeded", "failed", "cancelled"}) {
    line(std::string("sinsid_jobs_finished_total{state=\"") + s + "\"} " + std::to_string(by_state[s]));
  }
  const double bounds[] = {1, 5, 15, 60, 300, 900, 3600};
  int64_t counts[8] = {0};
  double sum = 0;
  int64_t n = 0, samples = 0;
  double replay_time = 0;
  {
    SQLite::Statement q(*db, "SELECT duration_s, imu_samples_replayed FROM jobs WHERE duration_s IS NOT NULL");
    while (q.executeStep()) {
      const double d = q.getColumn(0).getDouble();
      for (int b = 0; b < 7; ++b) {
        if (d <= bounds[b]) ++counts[b];
      }
      ++counts[7];
      sum += d;
      ++n;
      const int64_t s = q.getColumn(1).getInt64();
      if (s > 0) {
        samples += s;
        replay_time += d;
      }
    }
  }
  line("# HELP sinsid_job_duration_seconds Wall time of finished jobs (worker start to end).");
  line("# TYPE sinsid_job_duration_seconds histogram");
  char buf[96];
  for (int b = 0; b < 7; ++b) {
    std::snprintf(buf, sizeof buf, "sinsid_job_duration_seconds_bucket{le=\"%g\"} %lld", bounds[b],
                  static_cast<long long>(counts[b]));
    line(buf);
  }
  line("sinsid_job_duration_seconds_bucket{le=\"+Inf\"} " + std::to_string(counts[7]));
  std::snprintf(buf, sizeof buf, "sinsid_job_duration_seconds_sum %.6f", sum);
  line(buf);
  line("sinsid_job_duration_seconds_count " + std::to_string(n));
  line("# HELP sinsid_replayed_imu_samples_total IMU samples replayed by finished jobs.");
  line("# TYPE sinsid_replayed_imu_samples_total counter");
  line("sinsid_replayed_imu_samples_total " + std::to_string(samples));
  line("# HELP sinsid_replayed_imu_samples_per_second IMU samples replayed per second of job wall time.");
  line("# TYPE sinsid_replayed_imu_samples_per_second gauge");
  std::snprintf(buf, sizeof buf, "sinsid_replayed_imu_samples_per_second %.6g",
                replay_time > 0 ? static_cast<double>(samples) / replay_time : 0.0);
  line(buf);
  Reply r;
  r.content_type = "text/plain; version=0.0.4";
  r.text = std::move(t);
  return r;
}

}  // namespace sinsid::service
