// SQLite connection pool and schema migrations (src/service/store.hpp;
// the schema is docs/service.md "Database").
#include "store.hpp"

#include "sinsid/service/service.hpp"

namespace sinsid::service {
namespace {

// Migration k takes the database from user_version k to k + 1. Never edit
// a released migration: add one.
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE units(
  serial TEXT PRIMARY KEY,
  model TEXT NOT NULL,
  created_utc TEXT NOT NULL);
CREATE TABLE jobs(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  kind TEXT NOT NULL CHECK(kind IN ('identify','replay','report','allan','calibrate-static')),
  state TEXT NOT NULL CHECK(state IN ('queued','running','succeeded','failed','cancelled')),
  unit TEXT NOT NULL REFERENCES units(serial),
  drives_json TEXT NOT NULL,
  holdout_json TEXT NOT NULL,
  options_json TEXT NOT NULL,
  config_json TEXT NOT NULL,
  config_version INTEGER NOT NULL,
  priority INTEGER NOT NULL DEFAULT 0,
  attempts INTEGER NOT NULL DEFAULT 0,
  max_attempts INTEGER NOT NULL,
  created_utc TEXT NOT NULL,
  started_utc TEXT,
  finished_utc TEXT,
  duration_s REAL,
  progress_json TEXT NOT NULL DEFAULT '{}',
  error TEXT NOT NULL DEFAULT '',
  artifacts_json TEXT NOT NULL DEFAULT '{}',
  calibration_version INTEGER,
  worker_pid INTEGER,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  idempotency_key TEXT UNIQUE,
  request_sha256 TEXT NOT NULL,
  submitted_by TEXT NOT NULL,
  imu_samples_replayed INTEGER NOT NULL DEFAULT 0);
CREATE INDEX jobs_queue ON jobs(state, priority DESC, id);
CREATE TABLE calibrations(
  unit TEXT NOT NULL REFERENCES units(serial),
  version INTEGER NOT NULL,
  state TEXT NOT NULL CHECK(state IN ('factory','proposed','approved','rejected','superseded')),
  job_id INTEGER REFERENCES jobs(id),
  created_utc TEXT NOT NULL,
  decided_by TEXT NOT NULL DEFAULT '',
  decided_utc TEXT NOT NULL DEFAULT '',
  comment TEXT NOT NULL DEFAULT '',
  qa_json TEXT NOT NULL DEFAULT '{}',
  parameters_json TEXT NOT NULL DEFAULT '[]',
  config_json TEXT NOT NULL,
  PRIMARY KEY(unit, version));
CREATE UNIQUE INDEX one_approved ON calibrations(unit) WHERE state = 'approved';
CREATE TABLE drives(
  id TEXT PRIMARY KEY,
  unit TEXT NOT NULL REFERENCES units(serial),
  kind TEXT NOT NULL,
  date TEXT NOT NULL,
  tags_json TEXT NOT NULL,
  filename TEXT NOT NULL,
  size_bytes INTEGER NOT NULL,
  imu_samples INTEGER NOT NULL,
  duration_s REAL NOT NULL,
  created_utc TEXT NOT NULL);
CREATE TABLE tokens(
  name TEXT PRIMARY KEY,
  role TEXT NOT NULL,
  sha256 TEXT NOT NULL UNIQUE,
  created_utc TEXT NOT NULL,
  revoked INTEGER NOT NULL DEFAULT 0);
CREATE TABLE audit(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  time_utc TEXT NOT NULL,
  token_name TEXT NOT NULL,
  role TEXT NOT NULL,
  action TEXT NOT NULL,
  target TEXT NOT NULL,
  address TEXT NOT NULL);
)sql",
    // 2: fleet jobs (kind 'fleet', several units in units_json, no single
    // unit). SQLite cannot alter a CHECK: the table is rebuilt the
    // documented 12-step way (https://sqlite.org/lang_altertable.html),
    // foreign keys off meanwhile and checked before COMMIT (Store::Open).
    R"sql(
CREATE TABLE jobs_v2(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  kind TEXT NOT NULL CHECK(kind IN ('identify','replay','report','allan','calibrate-static','fleet')),
  state TEXT NOT NULL CHECK(state IN ('queued','running','succeeded','failed','cancelled')),
  unit TEXT REFERENCES units(serial) CHECK((kind = 'fleet') = (unit IS NULL)),
  units_json TEXT NOT NULL DEFAULT '[]',
  drives_json TEXT NOT NULL,
  holdout_json TEXT NOT NULL,
  options_json TEXT NOT NULL,
  config_json TEXT NOT NULL,
  config_version INTEGER NOT NULL,
  priority INTEGER NOT NULL DEFAULT 0,
  attempts INTEGER NOT NULL DEFAULT 0,
  max_attempts INTEGER NOT NULL,
  created_utc TEXT NOT NULL,
  started_utc TEXT,
  finished_utc TEXT,
  duration_s REAL,
  progress_json TEXT NOT NULL DEFAULT '{}',
  error TEXT NOT NULL DEFAULT '',
  artifacts_json TEXT NOT NULL DEFAULT '{}',
  calibration_version INTEGER,
  worker_pid INTEGER,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  idempotency_key TEXT UNIQUE,
  request_sha256 TEXT NOT NULL,
  submitted_by TEXT NOT NULL,
  imu_samples_replayed INTEGER NOT NULL DEFAULT 0);
INSERT INTO jobs_v2(id, kind, state, unit, drives_json, holdout_json, options_json, config_json, config_version,
  priority, attempts, max_attempts, created_utc, started_utc, finished_utc, duration_s, progress_json, error,
  artifacts_json, calibration_version, worker_pid, cancel_requested, idempotency_key, request_sha256, submitted_by,
  imu_samples_replayed)
SELECT id, kind, state, unit, drives_json, holdout_json, options_json, config_json, config_version,
  priority, attempts, max_attempts, created_utc, started_utc, finished_utc, duration_s, progress_json, error,
  artifacts_json, calibration_version, worker_pid, cancel_requested, idempotency_key, request_sha256, submitted_by,
  imu_samples_replayed FROM jobs;
DROP TABLE jobs;
ALTER TABLE jobs_v2 RENAME TO jobs;
CREATE INDEX jobs_queue ON jobs(state, priority DESC, id);
)sql",
};
static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) == kSchemaVersion);

}  // namespace

const char* MigrationSql(int k) { return k >= 0 && k < kSchemaVersion ? kMigrations[k] : ""; }

Store::Lease::~Lease() {
  if (!db_ || !store_) return;
  std::lock_guard<std::mutex> lock(store_->mutex_);
  if (store_->idle_.size() < 64) store_->idle_.push_back(std::move(db_));
}

std::unique_ptr<SQLite::Database> Store::NewConnection() {
  auto db = std::make_unique<SQLite::Database>(path_, SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE | SQLite::OPEN_FULLMUTEX,
                                               10000);
  db->exec("PRAGMA journal_mode=WAL");
  db->exec("PRAGMA foreign_keys=ON");
  db->exec("PRAGMA synchronous=FULL");
  return db;
}

std::unique_ptr<Store> Store::Open(const std::string& path, std::string* error) {
  auto s = std::unique_ptr<Store>(new Store());
  s->path_ = path;
  try {
    Lease db(s.get(), s->NewConnection());
    // A migration may rebuild a table that others reference: foreign keys
    // are off for it (the pragma is a no-op inside a transaction, so it is
    // set before) and checked as a whole before the COMMIT.
    db->exec("PRAGMA foreign_keys=OFF");
    struct FkOn {
      Lease& db;
      ~FkOn() {
        try {
          db->exec("PRAGMA foreign_keys=ON");
        } catch (...) {  // the connection is then unusable and reported by its next use
        }
      }
    } fk_on{db};
    WriteTransaction tx(db);
    const int have = db->execAndGet("PRAGMA user_version").getInt();
    if (have > kSchemaVersion) {
      *error = path + ": database schema version " + std::to_string(have) + " is newer than this sinsid (" +
               std::to_string(kSchemaVersion) + ")";
      return nullptr;
    }
    for (int v = have; v < kSchemaVersion; ++v) {
      db->exec(kMigrations[v]);
      db->exec("PRAGMA user_version=" + std::to_string(v + 1));
    }
    if (have < kSchemaVersion) {
      SQLite::Statement fk(*db, "PRAGMA foreign_key_check");
      if (fk.executeStep()) {
        *error = path + ": migration left a dangling reference in table " + fk.getColumn(0).getString();
        return nullptr;
      }
    }
    tx.Commit();
  } catch (const std::exception& e) {
    *error = path + ": " + e.what();
    return nullptr;
  }
  return s;
}

Store::Lease Store::Connect() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!idle_.empty()) {
      auto db = std::move(idle_.back());
      idle_.pop_back();
      return Lease(this, std::move(db));
    }
  }
  return Lease(this, NewConnection());
}

}  // namespace sinsid::service
