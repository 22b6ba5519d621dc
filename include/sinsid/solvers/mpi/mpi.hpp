#pragma once
// Identification over MPI ranks (docs/fleet.md). Rank 0 runs the solver; the
// per-drive tasks of each evaluation batch (drive x point: evaluations,
// Jacobian columns, Fisher-information replays) are split over all ranks,
// rank 0 included, and merged by ident::Problem in fixed order, so the
// outputs are bit-identical to a single process for any rank count.
// MPI is touched only when the process was started by mpirun/srun.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sinsid/core/status.hpp"
#include "sinsid/solvers/identify_job.hpp"

namespace sinsid::solvers::mpi {

/// True when an MPI launcher started this process (OMPI_COMM_WORLD_SIZE,
/// PMIX_RANK or PMI_RANK in the environment).
bool LaunchedByMpi();

struct Stats {
  int64_t batches = 0, tasks = 0, remote_tasks = 0;
  int64_t bytes_sent = 0, bytes_received = 0;
  double pack_s = 0;  ///< serialising tasks and parts on rank 0
  double wait_s = 0;  ///< rank 0 idle after its own share, waiting for the others
  double local_s = 0; ///< rank 0's own share of the replays
  std::vector<int> batch_tasks;  ///< drive tasks of each batch (for the scaling model)
};

/// MPI_Init on construction (only when LaunchedByMpi()), MPI_Finalize on
/// destruction. One per process.
class Session {
 public:
  /// Fails when MPI is absent at run time or MPI_Init fails.
  static Expected<std::unique_ptr<Session>> Init(int* argc, char*** argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }

  /// Rank 0: seconds to wait for a rank's answer before it counts as failed.
  double timeout_s = 600.0;
  /// Rank 0: set when a rank failed (the solver then stops and writes the
  /// best point so far, as on Ctrl-C).
  std::atomic<bool>* stop = nullptr;
  /// Rank 0: set (by the CLI's SIGTERM handler) when the launcher is ending
  /// the job because a rank died: stop waiting at once.
  const std::atomic<bool>* terminated = nullptr;

  /// Rank 0: the evaluator of one job's inputs (hooks.make_evaluator).
  std::shared_ptr<const ident::DriveEvaluator> MakeEvaluator(const JobInputs& inputs, int threads);
  /// Other ranks: answer rank 0's task batches until it ends the job.
  Status Serve(const JobInputs& inputs, int threads);
  /// Other ranks, after their own load of the job failed: answer rank 0's
  /// batches with that failure until it ends the job.
  void DrainJob();
  /// Rank 0: end the current job on every live rank (they return from Serve).
  void EndJob();
  /// Rank 0 -> others: a control integer (fleet: next unit, -1 done); others receive it.
  void SendControl(int value);
  int ReceiveControl();
  /// Rank 0 -> others: a text (the service's worker: the job each rank
  /// rebuilds, "" = no more); others receive it (control values in between
  /// are skipped).
  void SendText(const std::string& text);
  std::string ReceiveText();

  /// Rank groups of a fleet batch (docs/fleet.md): a session over the
  /// members of `color` (collective over this session; color < 0: none,
  /// returns null). Its rank 0 leads the group's identifications; failures
  /// name world ranks. The world session outlives its groups.
  std::unique_ptr<Session> Split(int color);
  /// A group leader -> world rank 0: the `finished` unit (-1: none yet)
  /// and its state (0 ran, 1 interrupted, 2 the group lost a rank: `note`
  /// says which); returns the next unit (-1: no more).
  int RequestUnit(int finished, int state, const std::string& note = "");
  /// World rank 0 (the dispatcher): waits for a leader's request, calling
  /// `poll` every poll_s; returns the leader's rank (-1 when the launcher
  /// is ending the job).
  int NextRequest(int* finished, int* state, std::string* note, double poll_s, const std::function<void()>& poll);
  void Assign(int rank, int unit);
  /// World rank 0 -> a leader: stop the running unit (best point so far);
  /// the leader checks at each solver iteration (latched).
  void SendStop(int rank);
  bool StopRequested();
  int world_rank() const { return world_rank_; }

  /// "" or the failure that stopped the run ("rank R did not answer within T s").
  const std::string& failure() const { return failure_; }
  const Stats& stats() const { return stats_; }
  /// Terminate every rank (after a failure, so nothing waits for the dead one).
  [[noreturn]] void Abort(int code);

 private:
  Session() = default;
  struct Impl;
  std::shared_ptr<Impl> impl_;
  int rank_ = 0, size_ = 1, world_rank_ = 0;
  bool stop_seen_ = false;
  std::string failure_;
  Stats stats_;
  friend struct Impl;
};

}  // namespace sinsid::solvers::mpi
