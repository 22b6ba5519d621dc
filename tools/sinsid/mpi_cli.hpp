#pragma once
// The CLI side of solvers/mpi: start MPI only under mpirun/srun, route rank 0
// through the distributed evaluator and the other ranks into the serving
// loop, report a failed rank and abort so nothing hangs (docs/fleet.md).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/solvers/fleet.hpp"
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
    if (!failure().empty()) s_->Abort(1);  // a dead rank would block MPI_Finalize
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
  /// Rank 0 -> others: a text (see Session::SendText); "" when not under MPI.
  void SendText(const std::string& t) {
#ifdef SINSID_HAVE_MPI
    if (s_) s_->SendText(t);
#else
    (void)t;
#endif
  }
  std::string ReceiveText() {
#ifdef SINSID_HAVE_MPI
    return s_ ? s_->ReceiveText() : std::string();
#else
    return {};
#endif
  }
  /// Other ranks whose own load of a job failed: answer its batches with
  /// that failure until rank 0 ends it.
  void DrainJob() {
#ifdef SINSID_HAVE_MPI
    if (s_) s_->DrainJob();
#endif
  }
  /// Other ranks of a fleet batch: serve the unit rank 0 names until -1.
  void ServeFleet(const solvers::FleetManifest& m) {
    for (int v; (v = ReceiveControl()) >= 0;) {
      if (static_cast<size_t>(v) >= m.units.size()) continue;
      solvers::IdentifyRequest q = m.units[static_cast<size_t>(v)].request;
      q.force = true;  // as on rank 0 (RunFleetBatch)
      RunWorker(q);
    }
  }

  /// Ranks per unit of a fleet batch over `ranks` ranks (docs/fleet.md).
  /// ranks_per_unit > 0: that many (at most all). Auto (0): all ranks on
  /// each unit for one unit or at most 2 ranks; else rank 0 dispatches and
  /// the others form as many groups as there are units, ceil((K-1)/units)
  /// ranks each. A result >= ranks means one group: every rank on every unit.
  static int FleetGroupSize(int ranks, size_t units, int ranks_per_unit) {
    if (ranks_per_unit > 0) return std::min(ranks_per_unit, ranks);
    if (units <= 1 || ranks <= 2) return ranks;
    const int n = static_cast<int>(std::min<size_t>(units, 1 << 20));
    return std::max(1, (ranks - 1 + n - 1) / n);
  }

  /// Rank 0: a fleet batch (the CLI's fleet identify and the service's fleet
  /// job). One group: solvers::RunFleetBatch with every rank on each unit.
  /// Groups: rank 0 hands the units, largest first, to the group leaders as
  /// they become free (dynamic load balancing) and rewrites the summary
  /// after each; the leaders run solvers::RunFleetUnit. Unit outputs are
  /// the same bytes either way (a unit's evaluations are bit-identical for
  /// any rank count).
  Expected<solvers::FleetBatchResult> RunFleetBatch(const solvers::FleetManifest& m, const std::string& dir, bool force,
                                                    solvers::FleetBatchHooks h, int ranks_per_unit) {
    const int g = FleetGroupSize(size(), m.units.size(), ranks_per_unit);
    if (!active() || g >= size()) {
      h.begin_unit = [this, &m](size_t unit, solvers::IdentifyJobHooks* jh) {
        SendControl(static_cast<int>(unit));
        SetHooks(jh, m.units[unit].request.threads);
      };
      h.end_unit = [this] { EndJob(true); };
      auto r = solvers::RunFleetBatch(m, dir, force, h);
      SendControl(-1);
      return r;
    }
#ifdef SINSID_HAVE_MPI
    ended_ = true;  // the world has no job of its own: the groups end theirs
    s_->Split(-1);  // collective: rank 0 is in no group
    const int groups = (size() - 1 + g - 1) / g;
    const auto t_batch = std::chrono::steady_clock::now();
    solvers::FleetBatchResult out;
    const Status prepared = solvers::PrepareFleetDir(m, dir, force);
    const auto order = solvers::FleetRunOrder(m);
    std::vector<size_t> position(m.units.size(), 0);
    for (size_t n = 0; n < order.size(); ++n) position[order[n]] = n;
    size_t next = 0;
    int released = 0;
    bool stopping = !prepared, stop_sent = false;
    std::vector<int> running(static_cast<size_t>(size()), -1);  // unit of each leader, -1 idle
    // A stop (Ctrl-C, a service cancel): no new unit, and every running unit
    // is told to stop at its next solver iteration (best point so far).
    auto poll = [&] {
      if (h.poll) h.poll();
      if (stop_sent || h.stop == nullptr || !h.stop->load()) return;
      stop_sent = stopping = out.interrupted = true;
      for (int r = 1; r < size(); ++r) {
        if (running[static_cast<size_t>(r)] >= 0) s_->SendStop(r);
      }
    };
    while (released < groups) {
      int fin = -1, state = 0;
      std::string note;
      const int r = s_->NextRequest(&fin, &state, &note, 0.2, poll);
      if (r < 0) {  // the launcher is ending the job (a rank died)
        out.interrupted = true;
        batch_failure_ = "an MPI rank of the fleet batch ended: the launcher is ending the job";
        break;
      }
      running[static_cast<size_t>(r)] = -1;
      if (fin >= 0 && static_cast<size_t>(fin) < m.units.size()) {
        const solvers::FleetUnit& u = m.units[static_cast<size_t>(fin)];
        if (state == 1 || state == 2) {
          out.interrupted = true;
          stopping = true;
          if (state == 2 && batch_failure_.empty()) batch_failure_ = note;  // the group lost a rank
          if (h.unit_done) {
            h.unit_done(position[fin] + 1, order.size(), u.name,
                        state == 2 ? "stopped: " + note : "interrupted (best point so far written, not marked done)", 0);
          }
        } else {
          ++out.ran;
          const nlohmann::json st = solvers::ReadFleetUnitStatus(dir, u.name);
          const bool ok = st.value("status", "") == "ok";
          if (!ok) ++out.failed;
          if (h.unit_done) {
            h.unit_done(position[fin] + 1, order.size(), u.name, ok ? "ok" : "failed: " + st.value("error", std::string("?")),
                        st.value("wall_s", 0.0));
          }
          (void)solvers::WriteFleetSummary(m, dir);  // rewritten at the end too
        }
      }
      poll();
      while (!stopping && next < order.size() && !force && solvers::FleetUnitDone(dir, m.units[order[next]].name)) {
        ++out.skipped;
        if (h.unit_done) h.unit_done(next + 1, order.size(), m.units[order[next]].name, "done earlier, skipped", 0);
        ++next;
      }
      if (stopping || next >= order.size()) {
        s_->Assign(r, -1);
        ++released;
      } else {
        running[static_cast<size_t>(r)] = static_cast<int>(order[next]);
        s_->Assign(r, static_cast<int>(order[next++]));
      }
    }
    if (!prepared) return prepared.error();
    if (Status s = solvers::WriteFleetSummary(m, dir); !s) return s.error();
    out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_batch).count();
    return out;
#else
    return solvers::RunFleetBatch(m, dir, force, h);
#endif
  }

  /// The other ranks of a fleet batch (the same manifest and rank split as
  /// rank 0's RunFleetBatch): serve every unit, or lead / serve a group.
  void ServeFleetBatch(const solvers::FleetManifest& m, const std::string& dir, solvers::FleetBatchHooks h,
                       int ranks_per_unit) {
    const int g = FleetGroupSize(size(), m.units.size(), ranks_per_unit);
    if (g >= size()) {
      ServeFleet(m);
      return;
    }
#ifdef SINSID_HAVE_MPI
    ended_ = true;
    std::unique_ptr<solvers::mpi::Session> grp = s_->Split((rank() - 1) / g);
    grp->timeout_s = s_->timeout_s;
    if (grp->rank() > 0) {
      for (int v; (v = grp->ReceiveControl()) >= 0;) {  // a member: the leader's units
        if (static_cast<size_t>(v) >= m.units.size()) continue;
        solvers::IdentifyRequest q = m.units[static_cast<size_t>(v)].request;
        q.force = true;
        solvers::IdentifyJobHooks jh;
        const int threads = std::max(1, q.threads);
        jh.serve = [&grp, threads](const solvers::JobInputs& in) { return grp->Serve(in, threads); };
        if (!solvers::RunIdentifyJob(q, jh)) grp->DrainJob();
      }
      return;
    }
    // The leader. Its members learn each unit in begin_unit, so a unit that
    // cannot run (a missing drive: no identification) never involves them.
    if (h.stop == nullptr) h.stop = &leader_stop_;
    h.begin_unit = [&grp, &m](size_t unit, solvers::IdentifyJobHooks* jh) {
      if (grp->size() < 2) return;
      grp->SendControl(static_cast<int>(unit));
      const int threads = std::max(1, m.units[unit].request.threads);
      solvers::mpi::Session* gp = grp.get();
      jh->make_evaluator = [gp, threads](const solvers::JobInputs& in) { return gp->MakeEvaluator(in, threads); };
    };
    h.end_unit = [&grp] {
      if (grp->size() >= 2) grp->EndJob();
    };
    // Rank 0's stop reaches the running unit at its next solver iteration.
    auto progress = h.progress;
    std::atomic<bool>* stop = h.stop;
    h.progress = [this, progress, stop](const std::string& unit, const std::string& stage, const solvers::TraceEntry& t) {
      if (s_->StopRequested()) stop->store(true);
      if (progress) progress(unit, stage, t);
    };
    int fin = -1, state = 0;
    std::string note;
    for (int u; (u = s_->RequestUnit(fin, state, note)) >= 0;) {
      if (static_cast<size_t>(u) >= m.units.size()) break;
      if (s_->StopRequested()) stop->store(true);
      const solvers::FleetUnitOutcome o = solvers::RunFleetUnit(m, dir, static_cast<size_t>(u), h);
      fin = u;
      state = o.interrupted ? 1 : 0;
      if (!grp->failure().empty()) {
        // A member of this group failed: rank 0 records it, stops the batch
        // and ends every rank after its outputs are written.
        state = 2;
        note = "unit " + m.units[static_cast<size_t>(u)].name + ": " + grp->failure();
        std::fprintf(stderr, "sinsid: error: %s; the batch stops (resume with the same command)\n", note.c_str());
      }
    }
    if (grp->size() >= 2) grp->SendControl(-1);
#else
    (void)dir, (void)h;
#endif
  }

  /// Terminate every rank (a worker that cannot go on alone).
  [[noreturn]] void Abort(int code) {
#ifdef SINSID_HAVE_MPI
    if (s_) s_->Abort(code);
#endif
    std::fflush(stderr);
    std::_Exit(code);
  }

  /// Every rank stops together without a message (e.g. all failed to read the same manifest).
  void Forget() { ended_ = true; }

  /// "" or the failed rank's message.
  std::string failure() const {
#ifdef SINSID_HAVE_MPI
    if (s_ && !s_->failure().empty()) return s_->failure();
    if (batch_failure_.empty() && s_ && s_->rank() == 0 && g_mpi_terminated.load()) {
      return "an MPI rank ended: the launcher is ending the job";  // rank 0 was not waiting for it
    }
#endif
    return batch_failure_;
  }

  /// Rank 0's exit: after a rank failure, the message and MPI_Abort (the
  /// outputs, best point so far, are already written).
  int Finish(int code) {
#ifdef SINSID_HAVE_MPI
    if (s_ && !failure().empty()) {
      std::fprintf(stderr, "sinsid: error: %s; the run stopped and wrote the best point so far (interrupted)\n",
                   failure().c_str());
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
  std::string batch_failure_;  ///< rank 0 of a fleet batch in rank groups: a group lost a rank
  std::atomic<bool> leader_stop_{false};
};

}  // namespace sinsid::cli
