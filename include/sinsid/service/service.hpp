#pragma once
// sinsid serve: the identification service's library (docs/service.md).
//
// Service owns a data folder: DIR/sinsid.db (SQLite, WAL, foreign keys,
// versioned migrations) and DIR/artifacts/ (content-addressed by SHA-256).
// Every operation of the HTTP API is a method here returning a Reply (status,
// JSON body or text); src/service/http_server.cpp only maps routes, tokens
// and bytes onto them, so another transport changes only that file. Jobs are
// run by worker processes (RunWorker), never by the process that serves.
//
// Thread-safe: every method takes a connection from a pool; SQLite
// serializes writers (BEGIN IMMEDIATE, busy timeout), several processes
// (server, workers, the CLI) share the database.
#include <cstdint>
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/solvers/fleet.hpp"
#include "sinsid/solvers/identify_job.hpp"

namespace sinsid::service {

inline constexpr int kSchemaVersion = 2;

/// Roles, ordered: a role may do everything the ones below it may.
enum class Role { kReader = 0, kSubmitter = 1, kApprover = 2, kAdmin = 3 };
const char* ToString(Role r);
std::optional<Role> RoleFromString(const std::string& s);

/// The caller of an operation (for authorization and the audit table).
struct Caller {
  std::string token_name;
  Role role = Role::kReader;
  std::string address;  ///< remote address ("cli" for the command line)
};

/// The answer of an operation. Errors: status >= 400 and body
/// {"error": {"code", "message", "field"}}.
struct Reply {
  int status = 200;
  nlohmann::json body;
  std::string text;          ///< non-JSON body (metrics, NDJSON) when content_type is set
  std::string content_type;  ///< "" = application/json (body)
  int retry_after_s = 0;     ///< 429
  bool ok() const { return status < 400; }
};
Reply ErrorReply(int status, std::string code, std::string message, std::string field = "");

struct ServiceOptions {
  std::string data_dir;
  std::string import_root;        ///< "" = POST /v1/drives/register refused
  int queue_limit = 1000;         ///< queued jobs; beyond: 429
  int max_attempts = 3;           ///< a job whose worker crashed is retried up to this
  int64_t max_body_bytes = 2LL << 30;
  std::string tool_version = "unknown", git_hash = "unknown";
  /// QA policy of approval: a hold-out drive's outage error may grow by at
  /// most this fraction, and so may an identification drive's innovation
  /// objective (docs/service.md "QA verdict").
  double qa_holdout_tolerance = 0.05;
  /// `sinsid serve --launcher 'mpirun -n 16 --hostfile H'`: identify and
  /// fleet jobs run as LAUNCHER sinsid serve worker ... ("" = plain worker
  /// processes). Their cancel is cooperative (the worker polls the flag at
  /// each solver iteration; a signal to the launcher would end every rank
  /// before rank 0 writes its best point).
  std::string launcher;
  double mpi_timeout_s = 600;  ///< launched workers: rank 0 waits this long for a rank's answer
};

/// Job kinds run through the launcher (when one is configured).
bool LaunchedKind(const std::string& kind);

class Store;  // SQLite connection pool (src/service/store.hpp)

class Service {
 public:
  /// Opens (creating and migrating) DIR/sinsid.db and DIR/artifacts/.
  static std::unique_ptr<Service> Open(const ServiceOptions& options, std::string* error);
  ~Service();
  const ServiceOptions& options() const { return options_; }

  // Tokens (the CLI `sinsid serve token ...`; never over HTTP).
  /// A new 256-bit random token; only its SHA-256 is stored. Returns it.
  Reply CreateToken(const std::string& name, Role role);
  Reply ListTokens();
  Reply RevokeToken(const std::string& name);
  /// The caller of a bearer token, or nullopt (unknown or revoked).
  std::optional<Caller> Authenticate(const std::string& token, const std::string& address);

  // Units and calibrations.
  Reply CreateUnit(const Caller& c, const nlohmann::json& body);
  Reply ListUnits();
  Reply GetUnit(const std::string& serial);
  Reply ListCalibrations(const std::string& serial);
  Reply GetCalibration(const std::string& serial, const std::string& version);
  /// The current approved calibration as a replay config (factory when none).
  Reply CurrentCalibration(const std::string& serial);
  Reply DecideCalibration(const Caller& c, const std::string& serial, const std::string& version, bool approve,
                          const nlohmann::json& body);

  // Drives. AddDriveFile takes a file already streamed to disk under
  // TempDir() (it is moved into the artifacts or removed).
  std::string TempDir() const;
  Reply AddDriveFile(const Caller& c, const std::string& tmp_path, const std::string& serial, const std::string& kind,
                     const std::string& date, const std::string& tags, const std::string& filename);
  /// An uploaded file in an import format (`sinsid import FORMAT`): kf-gins
  /// (IMU), rtklib-pos, csv (with `mapping`, a path under the import root).
  Reply AddUploadedImport(const Caller& c, const std::string& tmp_path, const std::string& format,
                          const std::string& mapping, const std::string& serial, const std::string& kind,
                          const std::string& date, const std::string& tags, const std::string& filename);
  Reply RegisterDrive(const Caller& c, const nlohmann::json& body);
  /// A path relative to --import-root, resolved (through links) and kept
  /// under it; the error reply names `field`.
  std::optional<Reply> ImportPath(const std::string& rel, const std::string& field, std::string* out) const;
  Reply ListDrives(const std::string& serial, const std::string& kind, const std::string& tag);
  Reply GetDrive(const std::string& id);

  // Jobs.
  Reply SubmitJob(const Caller& c, const nlohmann::json& body);
  Reply ListJobs(const std::string& state, const std::string& unit, const std::string& kind);
  Reply GetJob(const std::string& id);
  Reply CancelJob(const Caller& c, const std::string& id);
  /// The job's JSON and whether it is finished (for the event stream).
  std::optional<nlohmann::json> JobJson(int64_t id, bool* finished);

  // QA, artifacts, operations.
  Reply QaExport(const std::string& since);
  std::string ArtifactPath(const std::string& sha256) const;  ///< "" when absent or not a hash
  Reply Metrics();
  Reply Audit();
  Reply Health();

  // Scheduling (the server's scheduler and the workers).
  /// Claims the next queued job (priority, then FIFO) as running; 0 = none.
  int64_t ClaimNextJob();
  void SetWorkerPid(int64_t job, int pid);
  /// A running job whose worker ended without finishing it: queued again
  /// (attempt < max) or failed, with `why` in its error.
  void WorkerLost(int64_t job, const std::string& why);
  /// Running jobs and their worker pids (recovery after a restart).
  std::vector<std::pair<int64_t, int>> RunningJobs();
  int64_t CountJobs(const std::string& state);
  bool CancelRequested(int64_t job);
  /// Appends to the audit table.
  void AuditLog(const Caller& c, const std::string& action, const std::string& target);

  // Workers (RunWorker): progress, outputs, the end of a job.
  void SetProgress(int64_t job, const nlohmann::json& progress);
  /// Moves a file (under DIR) into the artifacts (fsync, rename); its
  /// SHA-256, "" on error. The file is gone afterwards in both cases of
  /// success (stored, or already there).
  std::string PutArtifactFile(const std::string& path, std::string* error);
  std::string PutArtifactBytes(const std::string& bytes, std::string* error);
  Store& store() { return *store_; }

 private:
  Service() = default;
  ServiceOptions options_;
  std::unique_ptr<Store> store_;
};

/// RFC 3339 UTC with milliseconds ("2026-12-17T14:50:00.123Z").
std::string NowUtc();

/// The worker process of one job (`sinsid serve worker --data DIR --job ID`):
/// runs it with the same library code as the CLI command, stores the outputs
/// as artifacts, then finishes the job (and proposes a calibration) in one
/// transaction. Returns the process exit status.
int RunWorker(const ServiceOptions& options, int64_t job);

/// A worker's distribution over MPI ranks (the CLI's `serve worker` under a
/// launcher, tools/sinsid/mpi_cli.hpp). Only rank 0 runs RunWorker and
/// touches the database; before each identification it announces what the
/// other ranks must load to serve its replays (a JSON text: {"identify":
/// request} or {"fleet": manifest path, "output": dir}), and the hooks
/// install the distributed evaluator. Files named in an announcement are
/// under DATA (shared storage on a cluster).
struct WorkerDistribution {
  std::function<void(const nlohmann::json& announce)> announce;
  std::function<void(solvers::IdentifyJobHooks* hooks, int threads)> set_hooks;
  std::function<void()> end_identification;   ///< after each identification
  /// fleet: runs the batch over the ranks (every rank on each unit, or rank
  /// groups fed by rank 0); the other ranks got the announcement first.
  std::function<Expected<solvers::FleetBatchResult>(const solvers::FleetManifest&, const std::string& out,
                                                    const solvers::FleetBatchHooks&, int ranks_per_unit)>
      run_fleet;
  std::function<std::string()> failure;         ///< "" or the failed rank's message
};
int RunWorker(const ServiceOptions& options, int64_t job, const WorkerDistribution* distribution);

/// The flag a worker's SIGTERM sets (the solver stops at its next iteration
/// and writes its best point so far); the MPI layer sets it too when a rank fails.
std::atomic<bool>& WorkerStopFlag();

/// QA verdict of a finished identification (qa.json) under the service's
/// policy: {"pass", "reasons", "checks": [{"name","pass","value","limit"}]}.
nlohmann::json QaVerdict(const nlohmann::json& qa, double holdout_tolerance);

}  // namespace sinsid::service
