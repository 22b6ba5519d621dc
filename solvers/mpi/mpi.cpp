// Identification over MPI ranks, see include/sinsid/solvers/mpi/mpi.hpp.
#include "sinsid/solvers/mpi/mpi.hpp"

#include <mpi.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>
#include <type_traits>
#include <unordered_map>

#include "sinsid/replay/replay.hpp"

namespace sinsid::solvers::mpi {
namespace {

constexpr int kTagTasks = 11, kTagParts = 12, kTagEnd = 13, kTagControl = 14, kTagText = 15;
// Fleet dispatcher (world communicator): a group leader asks for a unit, world rank 0 assigns one.
constexpr int kTagReady = 16, kTagAssign = 17, kTagStop = 18;
// WorkerLoop's return when a text message arrived (control values are >= -1).
constexpr int kTextArrived = INT_MIN + 1;

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Raw-byte serialisation: doubles travel as their bits, so every rank sees
// exactly the values rank 0 has.
struct Writer {
  std::vector<char> b;
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const char* p = reinterpret_cast<const char*>(&v);
    b.insert(b.end(), p, p + sizeof(T));
  }
  void bytes(const void* p, size_t n) {
    put<int64_t>(static_cast<int64_t>(n));
    b.insert(b.end(), static_cast<const char*>(p), static_cast<const char*>(p) + n);
  }
  void str(const std::string& s) { bytes(s.data(), s.size()); }
};

struct Reader {
  const char* p;
  const char* end;
  bool ok = true;
  template <class T>
  T get() {
    T v{};
    if (end - p < static_cast<std::ptrdiff_t>(sizeof(T))) {
      ok = false;
      return v;
    }
    std::memcpy(&v, p, sizeof(T));
    p += sizeof(T);
    return v;
  }
  std::string str() {
    const auto n = get<int64_t>();
    if (!ok || n < 0 || end - p < n) {
      ok = false;
      return {};
    }
    std::string s(p, p + n);
    p += n;
    return s;
  }
};

void PutOptions(Writer& w, const ident::ObjectiveOptions& o) {
  w.put<int32_t>(static_cast<int32_t>(o.kind));
  w.put(o.outage_position_sigma_m);
  w.put(o.outage_velocity_sigma_mps);
  w.put<uint8_t>(o.use_velocity ? 1 : 0);
  w.put(o.outlier_d2_cap);
}

ident::ObjectiveOptions GetOptions(Reader& r, int threads) {
  ident::ObjectiveOptions o;
  o.kind = static_cast<ident::ObjectiveKind>(r.get<int32_t>());
  o.outage_position_sigma_m = r.get<double>();
  o.outage_velocity_sigma_mps = r.get<double>();
  o.use_velocity = r.get<uint8_t>() != 0;
  o.outlier_d2_cap = r.get<double>();
  o.threads = threads;
  return o;
}

void PutPart(Writer& w, const ident::DrivePart& p) {
  w.put<uint8_t>(p.ok ? 1 : 0);
  w.str(p.error);
  w.bytes(p.rows.data(), sizeof(double) * static_cast<size_t>(p.rows.size()));
  w.put<int64_t>(static_cast<int64_t>(p.slots.size()));
  for (const auto& s : p.slots) {
    w.put<uint8_t>(s.present ? 1 : 0);
    w.put<int8_t>(s.outcome);
    for (int k = 0; k < 3; ++k) w.put(s.nu[k]);
    for (int k = 0; k < 9; ++k) w.put(s.S.data()[k]);
  }
  for (double v : {p.innovation_objective, p.outage_ds_rms_m, p.outage_ds_max_m, p.rms_position_innovation_m,
                   p.rms_velocity_innovation_mps, p.truth_outage_ds_rms_m, p.replay_seconds}) {
    w.put(v);
  }
  w.put(p.updates_rejected);
  w.put(p.updates_applied);
}

ident::DrivePart GetPart(Reader& r) {
  ident::DrivePart p;
  p.ok = r.get<uint8_t>() != 0;
  p.error = r.str();
  const auto nb = r.get<int64_t>();
  if (!r.ok || nb < 0 || nb % 8 != 0 || r.end - r.p < nb) {
    r.ok = false;
    return p;
  }
  p.rows.resize(nb / 8);
  std::memcpy(p.rows.data(), r.p, static_cast<size_t>(nb));
  r.p += nb;
  const auto ns = r.get<int64_t>();
  if (!r.ok || ns < 0 || ns > (r.end - r.p)) {
    r.ok = false;
    return p;
  }
  p.slots.resize(static_cast<size_t>(ns));
  for (auto& s : p.slots) {
    s.present = r.get<uint8_t>() != 0;
    s.outcome = r.get<int8_t>();
    for (int k = 0; k < 3; ++k) s.nu[k] = r.get<double>();
    for (int k = 0; k < 9; ++k) s.S.data()[k] = r.get<double>();
  }
  for (double* v : {&p.innovation_objective, &p.outage_ds_rms_m, &p.outage_ds_max_m, &p.rms_position_innovation_m,
                    &p.rms_velocity_innovation_mps, &p.truth_outage_ds_rms_m, &p.replay_seconds}) {
    *v = r.get<double>();
  }
  p.updates_rejected = r.get<int64_t>();
  p.updates_applied = r.get<int64_t>();
  return p;
}

// One task: the drive by its index in the job's inputs (every rank loaded
// the same request), the config as JSON plus its non-JSON fields.
void PutTask(Writer& w, int input_index, const ident::DriveTask& t) {
  w.put<int32_t>(input_index);
  w.put<uint8_t>(t.reference != nullptr ? 1 : 0);
  w.put<uint8_t>(t.with_slots ? 1 : 0);
  w.put<int32_t>(t.config.forced_heading_hypothesis);
  w.str(replay::ToJson(t.config).dump());
  w.put<uint8_t>(t.config.forced_gate ? 1 : 0);
  if (t.config.forced_gate) w.bytes(t.config.forced_gate->data(), t.config.forced_gate->size());
}

ident::DrivePart Failed(const std::string& why) {
  ident::DrivePart p;
  p.error = why;
  return p;
}

std::vector<char> ReceiveFrom(MPI_Comm comm, int source, int tag, MPI_Status* st) {
  int n = 0;
  MPI_Get_count(st, MPI_CHAR, &n);
  std::vector<char> buf(static_cast<size_t>(std::max(n, 0)));
  MPI_Recv(buf.data(), n, MPI_CHAR, source, tag, comm, MPI_STATUS_IGNORE);
  return buf;
}

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::atoi(v) : fallback;
}

}  // namespace

struct Session::Impl {
  std::mutex mu;                 // one batch at a time (MPI is used by one thread)
  MPI_Comm comm = MPI_COMM_WORLD;  // the world, or a rank group's (Split)
  bool owner = true;               // the world session: MPI_Finalize at the end
  std::vector<int> world;          // world rank of each member (messages name world ranks)
  std::vector<bool> alive;       // rank 0 only
  std::vector<std::vector<char>> abandoned;  // send buffers of failed ranks (never freed while MPI may read them)
};

bool LaunchedByMpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"}) {
    if (std::getenv(v) != nullptr) return true;
  }
  return false;
}

Expected<std::unique_ptr<Session>> Session::Init(int* argc, char*** argv) {
  int provided = 0;
  if (MPI_Init_thread(argc, argv, MPI_THREAD_SERIALIZED, &provided) != MPI_SUCCESS) {
    return Error{ErrorCode::kIo, "mpi", 0, {}, "MPI_Init failed"};
  }
  std::unique_ptr<Session> s(new Session());
  s->impl_ = std::make_shared<Impl>();
  MPI_Comm_rank(MPI_COMM_WORLD, &s->rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &s->size_);
  s->impl_->alive.assign(static_cast<size_t>(s->size_), true);
  for (int r = 0; r < s->size_; ++r) s->impl_->world.push_back(r);
  s->world_rank_ = s->rank_;
  // Errors come back as codes (a failed rank must not abort rank 0 silently).
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  return s;
}

Session::~Session() {
  if (!impl_ || !impl_->owner) return;  // a rank group: MPI ends with the world session
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

void Session::Abort(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
  MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);
}

std::shared_ptr<const ident::DriveEvaluator> Session::MakeEvaluator(const JobInputs& inputs, int threads) {
  std::unordered_map<const io::Drive*, int> index;
  for (size_t i = 0; i < inputs.drives.size(); ++i) index.emplace(inputs.drives[i], static_cast<int>(i));
  return std::make_shared<const ident::DriveEvaluator>(
      [this, inputs, index, threads](const std::vector<ident::DriveTask>& tasks, const ident::ObjectiveOptions& opt) {
        Impl& im = *impl_;
        std::lock_guard<std::mutex> lock(im.mu);
        auto t_pack = Clock::now();
        ++stats_.batches;
        stats_.tasks += static_cast<int64_t>(tasks.size());
        stats_.batch_tasks.push_back(static_cast<int>(tasks.size()));
        // Longest drives first onto the least-loaded live rank (rank 0
        // included); which rank computes a task does not change its part.
        std::vector<size_t> order(tasks.size());
        for (size_t k = 0; k < tasks.size(); ++k) order[k] = k;
        auto cost = [&](size_t k) { return static_cast<double>(tasks[k].data->imu.records.size()) + 1.0; };
        std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return cost(a) > cost(b); });
        std::vector<double> load(static_cast<size_t>(size_), 0.0);
        std::vector<int> owner(tasks.size(), 0), input_of(tasks.size(), -1);
        for (size_t k : order) {
          auto it = index.find(tasks[k].data);
          if (it != index.end() && tasks[k].reference == inputs.references[static_cast<size_t>(it->second)]) {
            input_of[k] = it->second;
          }
          int best = 0;
          if (input_of[k] >= 0) {  // else only rank 0 has the drive
            for (int r = 1; r < size_; ++r) {
              if (im.alive[static_cast<size_t>(r)] && load[static_cast<size_t>(r)] < load[static_cast<size_t>(best)]) best = r;
            }
          }
          owner[k] = best;
          load[static_cast<size_t>(best)] += cost(k);
        }
        struct Pending {
          int rank;
          std::vector<size_t> tasks;
          std::vector<char> buf;
          MPI_Request req = MPI_REQUEST_NULL;
          bool done = false;
        };
        std::vector<Pending> pending;
        std::vector<ident::DriveTask> mine;
        std::vector<size_t> mine_index;
        for (size_t k = 0; k < tasks.size(); ++k) {
          if (owner[k] == 0) {
            mine.push_back(tasks[k]);
            mine_index.push_back(k);
          }
        }
        for (int r = 1; r < size_; ++r) {
          Pending p;
          p.rank = r;
          for (size_t k = 0; k < tasks.size(); ++k) {
            if (owner[k] == r) p.tasks.push_back(k);
          }
          if (p.tasks.empty()) continue;
          Writer w;
          PutOptions(w, opt);
          w.put<int32_t>(static_cast<int32_t>(p.tasks.size()));
          for (size_t k : p.tasks) PutTask(w, input_of[k], tasks[k]);
          p.buf = std::move(w.b);
          stats_.bytes_sent += static_cast<int64_t>(p.buf.size());
          stats_.remote_tasks += static_cast<int64_t>(p.tasks.size());
          MPI_Isend(p.buf.data(), static_cast<int>(p.buf.size()), MPI_CHAR, r, kTagTasks, im.comm, &p.req);
          pending.push_back(std::move(p));
        }
        stats_.pack_s += Since(t_pack);
        std::vector<ident::DrivePart> parts(tasks.size());
        {
          const auto t_local = Clock::now();
          ident::ObjectiveOptions lo = opt;
          lo.threads = threads;
          std::vector<ident::DrivePart> own = ident::EvaluateDrives(mine, lo);
          for (size_t j = 0; j < own.size(); ++j) parts[mine_index[j]] = std::move(own[j]);
          stats_.local_s += Since(t_local);
        }
        // Collect with a deadline: a rank that does not answer in time is
        // dropped, its tasks computed here, and the run told to stop.
        const auto t_wait = Clock::now();
        size_t open = pending.size();
        while (open > 0) {
          bool progressed = false;
          for (Pending& p : pending) {
            if (p.done) continue;
            int flag = 0;
            MPI_Status st;
            MPI_Iprobe(p.rank, kTagParts, im.comm, &flag, &st);
            if (!flag) continue;
            std::vector<char> buf = ReceiveFrom(im.comm, p.rank, kTagParts, &st);
            MPI_Wait(&p.req, MPI_STATUS_IGNORE);
            stats_.bytes_received += static_cast<int64_t>(buf.size());
            const auto t_un = Clock::now();
            Reader rd{buf.data(), buf.data() + buf.size()};
            const auto n = rd.get<int32_t>();
            if (n != static_cast<int32_t>(p.tasks.size())) rd.ok = false;
            for (size_t j = 0; j < p.tasks.size() && rd.ok; ++j) parts[p.tasks[j]] = GetPart(rd);
            if (!rd.ok) {
              for (size_t k : p.tasks) parts[k] = Failed("rank " + std::to_string(p.rank) + " sent a malformed answer");
            }
            stats_.pack_s += Since(t_un);
            p.done = true;
            --open;
            progressed = true;
          }
          if (open == 0) break;
          const bool killed = terminated != nullptr && terminated->load();
          if (killed || Since(t_wait) > timeout_s) {
            for (Pending& p : pending) {
              if (p.done) continue;
              im.alive[static_cast<size_t>(p.rank)] = false;
              if (failure_.empty()) {
                char msg[200];
                if (killed) {
                  std::snprintf(msg, sizeof msg, "MPI rank %d did not answer: the launcher is ending the job (a rank exited)",
                                im.world[static_cast<size_t>(p.rank)]);
                } else {
                  std::snprintf(msg, sizeof msg, "MPI rank %d did not answer within %g s",
                                im.world[static_cast<size_t>(p.rank)], timeout_s);
                }
                failure_ = msg;
              }
              // The request may never complete: keep its buffer, forget it.
              MPI_Request_free(&p.req);
              im.abandoned.push_back(std::move(p.buf));
              std::vector<ident::DriveTask> redo;
              for (size_t k : p.tasks) redo.push_back(tasks[k]);
              ident::ObjectiveOptions lo = opt;
              lo.threads = threads;
              std::vector<ident::DrivePart> own = ident::EvaluateDrives(redo, lo);
              for (size_t j = 0; j < own.size(); ++j) parts[p.tasks[j]] = std::move(own[j]);
              p.done = true;
              --open;
            }
            if (stop != nullptr) stop->store(true);
            break;
          }
          // Yield the core (2-core machines run a worker beside rank 0).
          if (!progressed) std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
        stats_.wait_s += Since(t_wait);
        return parts;
      });
}

namespace {

// Answer one batch (worker side).
std::vector<char> AnswerBatch(const std::vector<char>& buf, const JobInputs* inputs, int threads, int rank) {
  Reader rd{buf.data(), buf.data() + buf.size()};
  const ident::ObjectiveOptions o = GetOptions(rd, threads);
  const auto n = rd.get<int32_t>();
  std::vector<ident::DriveTask> tasks;
  std::vector<ident::DrivePart> parts;
  std::vector<int> bad;  // task j could not be decoded: its error
  std::vector<std::string> why;
  std::vector<int> slot;
  for (int32_t j = 0; j < n && rd.ok; ++j) {
    const auto idx = rd.get<int32_t>();
    const bool ref = rd.get<uint8_t>() != 0;
    const bool ws = rd.get<uint8_t>() != 0;
    const auto hyp = rd.get<int32_t>();
    const std::string cj = rd.str();
    const bool has_gate = rd.get<uint8_t>() != 0;
    std::shared_ptr<const std::vector<int8_t>> gate;
    if (has_gate) {
      const std::string g = rd.str();
      gate = std::make_shared<const std::vector<int8_t>>(g.begin(), g.end());
    }
    if (!rd.ok) break;
    std::string err;
    ident::DriveTask t;
    if (inputs == nullptr) {
      err = "rank " + std::to_string(rank) + " could not load this job's inputs";
    } else if (idx < 0 || static_cast<size_t>(idx) >= inputs->drives.size()) {
      err = "rank " + std::to_string(rank) + ": drive index out of range";
    } else {
      nlohmann::json j = nlohmann::json::parse(cj, nullptr, false);
      auto c = replay::ReplayConfigFromJson(j, "mpi task");
      if (!c) {
        err = c.error().ToString();
      } else {
        t.config = std::move(*c);
        t.config.forced_heading_hypothesis = hyp;
        t.config.forced_gate = gate;
        t.config.record_series = false;
        t.drive = idx;
        t.data = inputs->drives[static_cast<size_t>(idx)];
        t.reference = ref ? inputs->references[static_cast<size_t>(idx)] : nullptr;
        t.with_slots = ws;
      }
    }
    slot.push_back(err.empty() ? static_cast<int>(tasks.size()) : -1);
    why.push_back(err);
    if (err.empty()) tasks.push_back(std::move(t));
  }
  Writer w;
  if (!rd.ok) {
    w.put<int32_t>(-1);  // rank 0 reports a malformed answer
    return std::move(w.b);
  }
  parts = ident::EvaluateDrives(tasks, o);
  w.put<int32_t>(n);
  for (size_t j = 0; j < slot.size(); ++j) PutPart(w, slot[j] >= 0 ? parts[static_cast<size_t>(slot[j])] : Failed(why[j]));
  return std::move(w.b);
}

// Worker loop: answers batches until the job ends (returns INT_MIN) or a
// control integer arrives (returns it, when accept_control), or a text
// (returns kTextArrived with the text, when `text` is given).
// `rank` is the world rank (the test hooks below name world ranks).
int WorkerLoop(MPI_Comm comm, const JobInputs* inputs, int threads, int rank, bool accept_control,
               std::string* text = nullptr) {
  const int hang_rank = EnvInt("SINSID_MPI_DEBUG_HANG_RANK", -1);
  const int exit_rank = EnvInt("SINSID_MPI_DEBUG_EXIT_RANK", -1);
  const int after = EnvInt("SINSID_MPI_DEBUG_AFTER_BATCHES", 0);
  static_assert(INT_MIN < 0);
  int served = 0;
  for (;;) {
    MPI_Status st;
    if (MPI_Probe(0, MPI_ANY_TAG, comm, &st) != MPI_SUCCESS) return INT_MIN;
    std::vector<char> buf = ReceiveFrom(comm, 0, st.MPI_TAG, &st);
    if (st.MPI_TAG == kTagEnd) {
      if (!accept_control) return INT_MIN;
      continue;  // a job this rank was not serving (it failed to load it too)
    }
    if (st.MPI_TAG == kTagControl) {
      int v = INT_MIN;
      if (buf.size() == sizeof(int)) std::memcpy(&v, buf.data(), sizeof v);
      if (accept_control) return v;
      continue;
    }
    if (st.MPI_TAG == kTagText) {
      if (text == nullptr) continue;
      text->assign(buf.begin(), buf.end());
      return kTextArrived;
    }
    if (st.MPI_TAG != kTagTasks) continue;
    // Test hooks (tests/mpi): a rank that stops answering, or dies.
    if (served >= after && rank == hang_rank) {
      for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
    }
    if (served >= after && rank == exit_rank) std::_Exit(9);
    ++served;
    std::vector<char> out = AnswerBatch(buf, inputs, threads, rank);
    MPI_Send(out.data(), static_cast<int>(out.size()), MPI_CHAR, 0, kTagParts, comm);
  }
}

}  // namespace

Status Session::Serve(const JobInputs& inputs, int threads) {
  WorkerLoop(impl_->comm, &inputs, threads, world_rank_, false);
  return {};
}

int Session::ReceiveControl() {
  for (;;) {
    const int v = WorkerLoop(impl_->comm, nullptr, 1, world_rank_, true);
    if (v != INT_MIN) return v;
  }
}

std::string Session::ReceiveText() {
  std::string t;
  for (;;) {
    if (WorkerLoop(impl_->comm, nullptr, 1, world_rank_, true, &t) == kTextArrived) return t;
  }
}

void Session::SendText(const std::string& text) {
  for (int r = 1; r < size_; ++r) {
    if (!impl_->alive[static_cast<size_t>(r)]) continue;
    MPI_Send(text.data(), static_cast<int>(text.size()), MPI_CHAR, r, kTagText, impl_->comm);
  }
}

void Session::DrainJob() { WorkerLoop(impl_->comm, nullptr, 1, world_rank_, false); }

void Session::EndJob() {
  for (int r = 1; r < size_; ++r) {
    if (!impl_->alive[static_cast<size_t>(r)]) continue;
    MPI_Send(nullptr, 0, MPI_CHAR, r, kTagEnd, impl_->comm);
  }
}

void Session::SendControl(int value) {
  for (int r = 1; r < size_; ++r) {
    if (!impl_->alive[static_cast<size_t>(r)]) continue;
    MPI_Send(&value, sizeof value, MPI_CHAR, r, kTagControl, impl_->comm);
  }
}

std::unique_ptr<Session> Session::Split(int color) {
  MPI_Comm sub = MPI_COMM_NULL;
  MPI_Comm_split(impl_->comm, color < 0 ? MPI_UNDEFINED : color, rank_, &sub);
  if (sub == MPI_COMM_NULL) return nullptr;
  MPI_Comm_set_errhandler(sub, MPI_ERRORS_RETURN);
  std::unique_ptr<Session> g(new Session());
  g->impl_ = std::make_shared<Impl>();
  g->impl_->comm = sub;
  g->impl_->owner = false;
  MPI_Comm_rank(sub, &g->rank_);
  MPI_Comm_size(sub, &g->size_);
  g->world_rank_ = world_rank_;
  g->impl_->alive.assign(static_cast<size_t>(g->size_), true);
  // Member r's world rank, for the messages that name a failed rank.
  MPI_Group wg = MPI_GROUP_NULL, sg = MPI_GROUP_NULL;
  MPI_Comm_group(MPI_COMM_WORLD, &wg);
  MPI_Comm_group(sub, &sg);
  std::vector<int> mine(static_cast<size_t>(g->size_)), theirs(static_cast<size_t>(g->size_));
  for (int r = 0; r < g->size_; ++r) mine[static_cast<size_t>(r)] = r;
  MPI_Group_translate_ranks(sg, g->size_, mine.data(), wg, theirs.data());
  g->impl_->world = theirs;
  MPI_Group_free(&sg);
  MPI_Group_free(&wg);
  g->timeout_s = timeout_s;
  g->stop = stop;
  g->terminated = terminated;
  return g;
}

int Session::RequestUnit(int finished, int state, const std::string& note) {
  std::vector<char> msg(2 * sizeof(int32_t) + note.size());
  const int32_t head[2] = {finished, state};
  std::memcpy(msg.data(), head, sizeof head);
  if (!note.empty()) std::memcpy(msg.data() + sizeof head, note.data(), note.size());
  MPI_Send(msg.data(), static_cast<int>(msg.size()), MPI_CHAR, 0, kTagReady, impl_->comm);
  int32_t unit = -1;
  MPI_Recv(&unit, sizeof unit, MPI_CHAR, 0, kTagAssign, impl_->comm, MPI_STATUS_IGNORE);
  return unit;
}

int Session::NextRequest(int* finished, int* state, std::string* note, double poll_s, const std::function<void()>& poll) {
  for (;;) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, kTagReady, impl_->comm, &flag, &st);
    if (flag) {
      std::vector<char> buf = ReceiveFrom(impl_->comm, st.MPI_SOURCE, kTagReady, &st);
      int32_t head[2] = {-1, 0};
      if (buf.size() >= sizeof head) std::memcpy(head, buf.data(), sizeof head);
      *finished = head[0];
      *state = head[1];
      note->assign(buf.begin() + static_cast<std::ptrdiff_t>(std::min(buf.size(), sizeof head)), buf.end());
      return st.MPI_SOURCE;
    }
    if (poll) poll();
    if (terminated != nullptr && terminated->load()) return -1;  // the launcher is ending the job
    std::this_thread::sleep_for(std::chrono::duration<double>(poll_s));
  }
}

void Session::Assign(int rank, int unit) {
  const int32_t u = unit;
  MPI_Send(&u, sizeof u, MPI_CHAR, rank, kTagAssign, impl_->comm);
}

void Session::SendStop(int rank) { MPI_Send(nullptr, 0, MPI_CHAR, rank, kTagStop, impl_->comm); }

bool Session::StopRequested() {
  int flag = 0;
  MPI_Status st;
  MPI_Iprobe(0, kTagStop, impl_->comm, &flag, &st);
  if (flag) {
    MPI_Recv(nullptr, 0, MPI_CHAR, 0, kTagStop, impl_->comm, MPI_STATUS_IGNORE);
    stop_seen_ = true;
  }
  return stop_seen_;
}

}  // namespace sinsid::solvers::mpi
