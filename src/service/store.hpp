#pragma once
// SQLite connection pool of the service (private to src/service).
// Every connection: WAL journal, foreign keys on, 10 s busy timeout,
// synchronous=FULL (a committed row survives kill -9 and power loss).
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <SQLiteCpp/SQLiteCpp.h>

namespace sinsid::service {

/// The SQL of migration k (user_version k -> k + 1), for the migration tests.
const char* MigrationSql(int k);

class Store {
 public:
  /// Opens the database, creating it and applying the migrations up to
  /// kSchemaVersion (PRAGMA user_version).
  static std::unique_ptr<Store> Open(const std::string& path, std::string* error);

  /// A pooled connection, returned on destruction.
  class Lease {
   public:
    Lease(Store* s, std::unique_ptr<SQLite::Database> db) : store_(s), db_(std::move(db)) {}
    Lease(Lease&&) = default;
    ~Lease();
    SQLite::Database& operator*() { return *db_; }
    SQLite::Database* operator->() { return db_.get(); }
    Store* store() const { return store_; }

   private:
    Store* store_;
    std::unique_ptr<SQLite::Database> db_;
  };
  Lease Connect();
  const std::string& path() const { return path_; }
  std::mutex& write_mutex() { return write_mutex_; }

 private:
  std::unique_ptr<SQLite::Database> NewConnection();
  std::string path_;
  std::mutex mutex_;        // the pool
  std::mutex write_mutex_;  // this process's writers, in turn
  std::vector<std::unique_ptr<SQLite::Database>> idle_;
};

/// BEGIN IMMEDIATE ... COMMIT (rollback on destruction unless committed):
/// the write lock is taken at the start, so two writers never deadlock on
/// a lock upgrade. Writers of one process also queue on the store's mutex
/// first: SQLite's busy handler sleeps in growing steps (up to 100 ms), a
/// mutex hands the lock over at once (p99 of a submission under 32 clients).
class WriteTransaction {
 public:
  explicit WriteTransaction(Store::Lease& db) : lock_(db.store()->write_mutex()), db_(*db) { db_.exec("BEGIN IMMEDIATE"); }
  ~WriteTransaction() {
    if (!done_) {
      try {
        db_.exec("ROLLBACK");
      } catch (...) {
      }
    }
  }
  void Commit() {
    db_.exec("COMMIT");
    done_ = true;
  }

 private:
  std::lock_guard<std::mutex> lock_;
  SQLite::Database& db_;
  bool done_ = false;
};

}  // namespace sinsid::service
