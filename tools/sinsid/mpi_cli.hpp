#pragma once
// The CLI side of solvers/mpi: start MPI only under mpirun/srun, route rank 0
// through the distributed evaluator and the other ranks into the serving
// loop, report a failed rank and abort so nothing hangs (docs/fleet.md).
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/solvers/identify_job.hpp"
#ifdef SINSID_HAVE_MPI
#include "sinsid/solvers/mpi/mpi.hpp"
#endif

namespace sinsid::cli {

/// World size announced by an MPI launcher (1 when none).
inline int LauncherWorldSize() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE"}) {
    if (const char* s = std::getenv(v); s != nullptr && *s != '\0') return std::max(1, std::atoi(s));
  }
  return 1;
}

#ifdef SINSID_HAVE_MPI
/// Set by SIGTERM on rank 0: mpirun terminates the job after a rank exited.
inline std::atomic<bool> g_mpi_terminated{false};
inline std::atomic<bool>* g_mpi_stop = nullptr;
extern "C" inline void OnMpiSigterm(int) {
  g_mpi_terminated.store(true);
  if (g_mpi_stop != nullptr) g_mpi_stop->store(true);
}
#endif

class MpiCli {
 public:
  MpiCli() = default;
  MpiCli(const MpiCli&) = delete;
  MpiCli& operator=(const MpiCli&) = delete;
  ~MpiCli() {
#ifdef SINSID_HAVE_MPI
    if (!s_) return;
    if (!s_->failure().empty()) s_->Abort(1);  // a dead rank would block MPI_Finalize
    if (s_->rank() == 0 && !ended_) s_->EndJob();
#endif
  }

  /// MPI_Init when launched by mpirun; timeout and stop flag of rank 0.
  Status Start(double timeout_s, std::atomic<bool>* stop) {
#ifdef SINSID_HAVE_MPI
    if (!solvers::mpi::LaunchedByMpi()) return {};
    if (!(timeout_s > 0)) return Error{ErrorCode::kBadUsage, "--mpi-timeout", 0, {}, "must be > 0 seconds"};
    auto s = solvers::mpi::Session::Init(nullptr, nullptr);
    if (!s) return s.error();
    s_ = std::move(*s);
    s_->timeout_s = timeout_s;
    s_->stop = stop;
    if (s_->rank() == 0 && s_->size() > 1) {
      // mpirun sends SIGTERM (SIGKILL odls_base_sigkill_timeout s later)
      // when a rank exits: write the best point so far meanwhile.
      g_mpi_stop = stop;
      s_->terminated = &g_mpi_terminated;
      std::signal(SIGTERM, OnMpiSigterm);
    }
    if (s_->size() == 1) s_.reset();  // one rank: exactly the plain run (MPI finalized)
    ended_ = false;
    return {};
#else
    (void)timeout_s, (void)stop;
    if (LauncherWorldSize() > 1) {
      return Error{ErrorCode::kBadUsage, "mpirun", 0, {},
                   "this sinsid was built without MPI (SINSID_MPI=OFF): every rank would run the whole job"};
    }
    return {};
#endif
  }

  bool active() const { return size() > 1; }
  bool worker() const { return rank() > 0; }
  int rank() const {
#ifdef SINSID_HAVE_MPI
    return s_ ? s_->rank() : 0;
#else
    return 0;
#endif
  }
  int size() const {
#ifdef SINSID_HAVE_MPI
    return s_ ? s_->size() : 1;
#else
    return 1;
#endif
  }

  /// A worker rank's whole part of one job: load its inputs, serve batches.
  int RunWorker(const solvers::IdentifyRequest& q) {
#ifdef SINSID_HAVE_MPI
    solvers::IdentifyJobHooks h;
    const int threads = std::max(1, q.threads);
    h.serve = [this, threads](const solvers::JobInputs& in) { return s_->Serve(in, threads); };
    if (!solvers::RunIdentifyJob(q, h)) s_->DrainJob();  // rank 0 reports the error
#else
    (void)q;
#endif
    return 0;
  }

  /// Rank 0: the distributed evaluator for the job's problems.
  void SetHooks(solvers::IdentifyJobHooks* h, int threads) {
#ifdef SINSID_HAVE_MPI
    if (!s_) return;
    ended_ = false;
    threads = std::max(1, threads);
    h->make_evaluator = [this, threads](const solvers::JobInputs& in) { return s_->MakeEvaluator(in, threads); };
#else
    (void)h, (void)threads;
#endif
  }

  /// Rank 0: the job is over (the other ranks leave their serving loop).
  void EndJob(bool quiet) {
#ifdef SINSID_HAVE_MPI
    if (!s_ || ended_) return;
    s_->EndJob();  // also after a failed job: the others may be serving it
    ended_ = true;
    if (const char* f = std::getenv("SINSID_MPI_STATS"); f != nullptr && *f != '\0') {
      // For scripts/bench-mpi.py (scaling model): rank 0's communication record.
      const auto& st = s_->stats();
      nlohmann::json j = {{"ranks", s_->size()},          {"batches", st.batches},
                          {"tasks", st.tasks},            {"remote_tasks", st.remote_tasks},
                          {"bytes_sent", st.bytes_sent},  {"bytes_received", st.bytes_received},
                          {"pack_s", st.pack_s},          {"wait_s", st.wait_s},
                          {"local_s", st.local_s},        {"batch_tasks", st.batch_tasks}};
      std::ofstream(f) << j.dump() << "\n";
    }
    if (!quiet && s_->stats().batches > 0) {
      const auto& st = s_->stats();
      const double per = st.batches > 0 ? static_cast<double>(st.bytes_sent + st.bytes_received) / static_cast<double>(st.batches) : 0.0;
      std::fprintf(stderr,
                   "mpi: %d ranks, %lld batches, %lld drive tasks (%lld on other ranks), sent %lld B, received %lld B "
                   "(%.0f B per batch), rank 0: replays %.2f s, packing %.3f s, waiting %.3f s\n",
                   s_->size(), static_cast<long long>(st.batches), static_cast<long long>(st.tasks),
                   static_cast<long long>(st.remote_tasks), static_cast<long long>(st.bytes_sent),
                   static_cast<long long>(st.bytes_received), per, st.local_s, st.pack_s, st.wait_s);
    }
#else
    (void)quiet;
#endif
  }

  /// Rank 0 -> others: fleet control (next unit index, -1 = done).
  void SendControl(int v) {
#ifdef SINSID_HAVE_MPI
    if (s_) s_->SendControl(v);
    ended_ = true;  // the others wait for control, not for a job's end
#else
    (void)v;
#endif
  }
  /// Other ranks: the next control value.
  int ReceiveControl() {
#ifdef SINSID_HAVE_MPI
    return s_ ? s_->ReceiveControl() : -1;
#else
    return -1;
#endif
  }
  /// Every rank stops together without a message (e.g. all failed to read the same manifest).
  void Forget() { ended_ = true; }

  /// "" or the failed rank's message.
  std::string failure() const {
#ifdef SINSID_HAVE_MPI
    return s_ ? s_->failure() : std::string();
#else
    return {};
#endif
  }

  /// Rank 0's exit: after a rank failure, the message and MPI_Abort (the
  /// outputs, best point so far, are already written).
  int Finish(int code) {
#ifdef SINSID_HAVE_MPI
    if (s_ && !s_->failure().empty()) {
      std::fprintf(stderr, "sinsid: error: %s; the run stopped and wrote the best point so far (interrupted)\n",
                   s_->failure().c_str());
      s_->Abort(3);
    }
#endif
    return code;
  }

#ifdef SINSID_HAVE_MPI
  solvers::mpi::Session* session() { return s_.get(); }

 private:
  std::unique_ptr<solvers::mpi::Session> s_;
#else
 private:
#endif
  bool ended_ = true;
};

}  // namespace sinsid::cli
