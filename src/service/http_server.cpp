// HTTP layer of `sinsid serve` (include/sinsid/service/server.hpp): routes,
// bearer tokens and roles onto Service methods, and the scheduler that runs
// queued jobs in worker processes (docs/service.md).
#include "sinsid/service/server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <iomanip>
#include <sstream>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <thread>

#include <httplib.h>

#include "sinsid/core/atomic_file.hpp"

extern char** environ;

namespace sinsid::service {
extern const char* const kOpenApiDocument;  // openapi_embed.cpp, from schemas/openapi.json

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// --- scheduler -----------------------------------------------------------------

std::string SignalName(int sig) {
  switch (sig) {
    case SIGKILL: return "SIGKILL";
    case SIGSEGV: return "SIGSEGV";
    case SIGABRT: return "SIGABRT";
    case SIGTERM: return "SIGTERM";
    case SIGBUS: return "SIGBUS";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGINT: return "SIGINT";
    default: return "signal " + std::to_string(sig);
  }
}

/// Is `pid` the live worker of `job`? (/proc: the command line names the
/// job, and the process is not a zombie.) A recycled pid is not.
bool IsWorkerOf(int pid, int64_t job) {
  if (pid <= 0) return false;
  std::ifstream cmd("/proc/" + std::to_string(pid) + "/cmdline", std::ios::binary);
  if (!cmd) return false;
  std::string line((std::istreambuf_iterator<char>(cmd)), {});
  if (line.find(std::string("worker") + '\0') == std::string::npos) return false;
  if (line.find(std::string("--job") + '\0' + std::to_string(job) + '\0') == std::string::npos) return false;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(stat)), {});
  const auto close = s.rfind(')');
  return close != std::string::npos && close + 2 < s.size() && s[close + 2] != 'Z';
}

class Scheduler {
 public:
  Scheduler(Service& svc, const ServerOptions& o) : svc_(svc), o_(o) {
    workers_ = o.workers > 0 ? o.workers : std::max(1u, std::thread::hardware_concurrency());
    exe_ = o.worker_exe.empty() ? fs::read_symlink("/proc/self/exe").string() : o.worker_exe;
    launcher_ = SplitLauncher(o.service.launcher);
  }

  /// `--launcher 'mpirun -n 16 --hostfile H'` as argv: words split at
  /// blanks, "double quoted" words kept whole (no shell is involved).
  static std::vector<std::string> SplitLauncher(const std::string& s) {
    std::vector<std::string> out;
    std::istringstream in(s);
    for (std::string w; in >> std::quoted(w);) out.push_back(w);
    return out;
  }
  void Start() {
    // Recovery: running jobs whose worker is gone are queued again (attempt
    // + 1) or failed; live workers of an earlier server are adopted.
    for (const auto& [job, pid] : svc_.RunningJobs()) {
      if (IsWorkerOf(pid, job)) {
        adopted_[job] = pid;
      } else {
        svc_.WorkerLost(job, pid > 0 ? "worker process " + std::to_string(pid) + " gone (found at server start)"
                                     : "no worker had started (found at server start)");
      }
    }
    thread_ = std::thread([this] { Loop(); });
  }
  void Stop() {
    {
      std::lock_guard<std::mutex> l(m_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  void Wake() { cv_.notify_all(); }

 private:
  void Loop() {
    while (true) {
      Reap();
      while (static_cast<int>(children_.size() + adopted_.size()) < workers_) {
        const int64_t job = svc_.ClaimNextJob();
        if (job == 0) break;
        Spawn(job);
      }
      std::unique_lock<std::mutex> l(m_);
      if (stop_) return;
      cv_.wait_for(l, std::chrono::milliseconds(100));
      if (stop_) return;
    }
  }

  void Reap() {
    int status = 0;
    pid_t pid;
    while ((pid = ::waitpid(-1, &status, WNOHANG)) > 0) {
      auto it = children_.find(pid);
      if (it == children_.end()) continue;
      const int64_t job = it->second;
      children_.erase(it);
      std::string why;
      if (WIFSIGNALED(status)) {
        why = "worker killed by " + SignalName(WTERMSIG(status));
      } else if (WIFEXITED(status)) {
        why = "worker exited with status " + std::to_string(WEXITSTATUS(status)) + " without finishing the job";
      } else {
        why = "worker ended";
      }
      svc_.WorkerLost(job, why);  // a no-op when the worker finished the job itself
    }
    for (auto it = adopted_.begin(); it != adopted_.end();) {
      if (!IsWorkerOf(it->second, it->first)) {
        svc_.WorkerLost(it->first, "worker process " + std::to_string(it->second) + " ended while the server was away");
        it = adopted_.erase(it);
      } else {
        ++it;
      }
    }
  }

  void Spawn(int64_t job) {
    const fs::path dir = fs::path(o_.service.data_dir) / "jobs" / std::to_string(job);
    std::error_code ec;
    fs::create_directories(dir, ec);
    const std::string log = (dir / "worker.log").string();
    const std::string id = std::to_string(job);
    // Identify and fleet jobs through the launcher (mpirun ... sinsid serve
    // worker ...: every rank runs the worker, rank 0 the job), the others
    // as one plain process.
    bool launched = false;
    if (!launcher_.empty()) {
      auto j = svc_.JobJson(job, nullptr);
      launched = j && LaunchedKind((*j)["kind"].get<std::string>());
    }
    std::vector<std::string> args;
    if (launched) args = launcher_;
    for (const std::string& a : {exe_, std::string("serve"), std::string("worker"), std::string("--data"),
                                 o_.service.data_dir, std::string("--job"), id}) {
      args.push_back(a);
    }
    if (!o_.service.import_root.empty()) {
      args.push_back("--import-root");
      args.push_back(o_.service.import_root);
    }
    if (launched) {
      std::ostringstream t;
      t << o_.service.mpi_timeout_s;
      args.push_back("--mpi-timeout");
      args.push_back(t.str());
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    posix_spawnattr_t at;
    posix_spawnattr_init(&at);
    // Own process group (a Ctrl-C or kill of the server's group does not
    // reach running jobs); default signal dispositions and an empty mask
    // (the server blocks SIGTERM for sigwait).
    sigset_t none, deflt;
    sigemptyset(&none);
    sigemptyset(&deflt);
    for (int s : {SIGTERM, SIGINT, SIGPIPE, SIGHUP}) sigaddset(&deflt, s);
    posix_spawnattr_setsigmask(&at, &none);
    posix_spawnattr_setsigdefault(&at, &deflt);
    posix_spawnattr_setpgroup(&at, 0);
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETPGROUP);
    pid_t pid = 0;
    // The launcher is looked up on PATH (posix_spawnp), the worker is this binary.
    const int rc = launched ? posix_spawnp(&pid, args[0].c_str(), &fa, &at, argv.data(), environ)
                            : posix_spawn(&pid, exe_.c_str(), &fa, &at, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&at);
    if (rc != 0) {
      svc_.WorkerLost(job, std::string("cannot start the worker: ") + std::strerror(rc));
      return;
    }
    children_[pid] = job;
    svc_.SetWorkerPid(job, pid);
  }

  Service& svc_;
  const ServerOptions& o_;
  int workers_ = 1;
  std::string exe_;
  std::vector<std::string> launcher_;
  std::map<pid_t, int64_t> children_;
  std::map<int64_t, int> adopted_;
  std::thread thread_;
  std::mutex m_;
  std::condition_variable cv_;
  bool stop_ = false;
};

// --- routes --------------------------------------------------------------------

struct Ctx {
  const httplib::Request& req;
  httplib::Response& res;
  const Caller& caller;
  const std::vector<std::string>& params;  // path parameters in order
  const httplib::ContentReader* reader;    // streamed bodies (upload)
};
using Handler = std::function<Reply(Ctx&)>;
struct Route {
  RouteInfo info;
  Handler handler;
  bool stream_body = false;  // the handler reads the body itself
  bool raw = false;          // the handler wrote the response itself
};

void Send(httplib::Response& res, const Reply& r) {
  res.status = r.status;
  if (r.retry_after_s > 0) res.set_header("Retry-After", std::to_string(r.retry_after_s));
  if (r.status == 413) res.set_header("Connection", "close");  // the body was not read to its end
  if (!r.content_type.empty()) {
    res.set_content(r.text, r.content_type.c_str());
  } else {
    res.set_content(r.body.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
  }
}

std::string Query(const httplib::Request& req, const char* k) {
  return req.has_param(k) ? req.get_param_value(k) : std::string();
}

/// The JSON body ({} when empty); nullopt with the error reply when malformed.
std::optional<json> Body(const httplib::Request& req, Reply* err) {
  if (req.body.empty()) return json::object();
  json j = json::parse(req.body, nullptr, false);
  if (j.is_discarded()) {
    *err = ErrorReply(400, "malformed_json", "the body is not valid JSON (UTF-8)", "");
    return std::nullopt;
  }
  return j;
}

template <class F>
Handler WithBody(F f) {
  return [f](Ctx& c) -> Reply {
    Reply err;
    auto b = Body(c.req, &err);
    if (!b) return err;
    return f(c, *b);
  };
}

std::vector<Route> MakeRoutes(Service* svc, Scheduler* sched) {
  using R = Role;
  std::vector<Route> r;
  auto add = [&](const char* m, const char* p, R role, Handler h, bool auth = true) {
    r.push_back(Route{RouteInfo{m, p, role, auth}, std::move(h)});
  };
  add("GET", "/v1/health", R::kReader, [svc](Ctx&) { return svc->Health(); }, false);
  add("GET", "/v1/openapi.json", R::kReader, [](Ctx&) {
    Reply rep;
    rep.content_type = "application/json";
    rep.text = kOpenApiDocument;
    return rep;
  });
  add("GET", "/v1/metrics", R::kReader, [svc](Ctx&) { return svc->Metrics(); });
  add("POST", "/v1/units", R::kSubmitter, WithBody([svc](Ctx& c, const json& b) { return svc->CreateUnit(c.caller, b); }));
  add("GET", "/v1/units", R::kReader, [svc](Ctx&) { return svc->ListUnits(); });
  add("GET", "/v1/units/{serial}", R::kReader, [svc](Ctx& c) { return svc->GetUnit(c.params[0]); });
  add("GET", "/v1/units/{serial}/calibrations", R::kReader, [svc](Ctx& c) { return svc->ListCalibrations(c.params[0]); });
  add("GET", "/v1/units/{serial}/calibrations/{version}", R::kReader,
      [svc](Ctx& c) { return svc->GetCalibration(c.params[0], c.params[1]); });
  add("GET", "/v1/units/{serial}/calibration", R::kReader, [svc](Ctx& c) { return svc->CurrentCalibration(c.params[0]); });
  add("POST", "/v1/units/{serial}/calibrations/{version}/approve", R::kApprover, WithBody([svc](Ctx& c, const json& b) {
        return svc->DecideCalibration(c.caller, c.params[0], c.params[1], true, b);
      }));
  add("POST", "/v1/units/{serial}/calibrations/{version}/reject", R::kApprover, WithBody([svc](Ctx& c, const json& b) {
        return svc->DecideCalibration(c.caller, c.params[0], c.params[1], false, b);
      }));
  // Upload: the body is streamed into a temporary file, never held in memory.
  r.push_back(Route{RouteInfo{"POST", "/v1/drives", R::kSubmitter, true},
                    [svc](Ctx& c) -> Reply {
                      // cpp-httplib refuses a declared length beyond the limit without
                      // reading it: say so, rather than "empty body".
                      if (c.req.has_header("Content-Length")) {
                        const std::string cl = c.req.get_header_value("Content-Length");
                        char* end = nullptr;
                        const unsigned long long n = std::strtoull(cl.c_str(), &end, 10);
                        if (end && *end == 0 && n > static_cast<unsigned long long>(svc->options().max_body_bytes)) {
                          return ErrorReply(413, "too_large", "the body exceeds --max-body-mb", "body");
                        }
                      }
                      static std::atomic<unsigned long> n{0};
                      const std::string tmp = (fs::path(svc->TempDir()) /
                                               ("upload." + std::to_string(::getpid()) + "." + std::to_string(n++)))
                                                  .string();
                      FILE* f = std::fopen(tmp.c_str(), "wb");
                      if (!f) return ErrorReply(500, "storage", "cannot create a temporary file");
                      int64_t size = 0;
                      bool too_big = false, write_error = false;
                      const int64_t limit = svc->options().max_body_bytes;
                      (*c.reader)([&](const char* data, size_t len) {
                        size += static_cast<int64_t>(len);
                        if (size > limit) {
                          too_big = true;
                          return false;
                        }
                        if (std::fwrite(data, 1, len, f) != len) {
                          write_error = true;
                          return false;
                        }
                        return true;
                      });
                      const bool ok = std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
                      std::fclose(f);
                      if (too_big || write_error || !ok) {
                        std::error_code ec;
                        fs::remove(tmp, ec);
                        if (too_big) return ErrorReply(413, "too_large", "the body exceeds --max-body-mb", "body");
                        return ErrorReply(500, "storage", "cannot write the upload (disk full?)");
                      }
                      if (size == 0) {
                        std::error_code ec;
                        fs::remove(tmp, ec);
                        return ErrorReply(400, "missing_body", "the body must be a .sdrv drive file", "body");
                      }
                      const std::string format = Query(c.req, "format");
                      if (!format.empty() && format != "sdrv") {
                        return svc->AddUploadedImport(c.caller, tmp, format, Query(c.req, "mapping"),
                                                      Query(c.req, "serial"), Query(c.req, "kind"), Query(c.req, "date"),
                                                      Query(c.req, "tags"), Query(c.req, "filename"));
                      }
                      if (c.req.has_param("mapping")) {
                        std::error_code ec;
                        fs::remove(tmp, ec);
                        return ErrorReply(400, "unknown_field", "mapping is for format csv only", "mapping");
                      }
                      return svc->AddDriveFile(c.caller, tmp, Query(c.req, "serial"), Query(c.req, "kind"),
                                               Query(c.req, "date"), Query(c.req, "tags"), Query(c.req, "filename"));
                    },
                    true});
  add("POST", "/v1/drives/register", R::kSubmitter,
      WithBody([svc](Ctx& c, const json& b) { return svc->RegisterDrive(c.caller, b); }));
  add("GET", "/v1/drives", R::kReader, [svc](Ctx& c) {
    return svc->ListDrives(Query(c.req, "serial"), Query(c.req, "kind"), Query(c.req, "tag"));
  });
  add("GET", "/v1/drives/{id}", R::kReader, [svc](Ctx& c) { return svc->GetDrive(c.params[0]); });
  add("POST", "/v1/jobs", R::kSubmitter, WithBody([svc, sched](Ctx& c, const json& b) {
        Reply rep = svc->SubmitJob(c.caller, b);
        if (rep.status == 201) sched->Wake();
        return rep;
      }));
  add("GET", "/v1/jobs", R::kReader, [svc](Ctx& c) {
    return svc->ListJobs(Query(c.req, "state"), Query(c.req, "unit"), Query(c.req, "kind"));
  });
  add("GET", "/v1/jobs/{id}", R::kReader, [svc](Ctx& c) { return svc->GetJob(c.params[0]); });
  add("POST", "/v1/jobs/{id}/cancel", R::kSubmitter, [svc](Ctx& c) { return svc->CancelJob(c.caller, c.params[0]); });
  r.push_back(Route{RouteInfo{"GET", "/v1/jobs/{id}/events", R::kReader, true},
                    [svc](Ctx& c) -> Reply {
                      Reply first = svc->GetJob(c.params[0]);
                      if (!first.ok()) return first;
                      const int64_t id = first.body["id"].get<int64_t>();
                      auto last = std::make_shared<std::string>();
                      auto quiet = std::make_shared<int>(0);
                      c.res.status = 200;
                      c.res.set_header("Cache-Control", "no-cache");
                      c.res.set_chunked_content_provider(
                          "text/event-stream", [svc, id, last, quiet](size_t, httplib::DataSink& sink) {
                            bool finished = false;
                            auto j = svc->JobJson(id, &finished);
                            if (!j) return false;
                            const std::string s = j->dump();
                            if (s != *last) {
                              const std::string ev = "event: progress\ndata: " + s + "\n\n";
                              if (!sink.write(ev.data(), ev.size())) return false;
                              *last = s;
                              *quiet = 0;
                            } else if (++*quiet >= 100) {  // a comment every ~10 s keeps proxies open
                              const std::string ka = ": keep-alive\n\n";
                              if (!sink.write(ka.data(), ka.size())) return false;
                              *quiet = 0;
                            }
                            if (finished) {
                              const std::string ev = "event: end\ndata: " + s + "\n\n";
                              sink.write(ev.data(), ev.size());
                              sink.done();
                              return true;
                            }
                            std::this_thread::sleep_for(std::chrono::milliseconds(100));
                            return true;
                          });
                      Reply raw;
                      raw.status = -1;
                      return raw;
                    }});
  add("GET", "/v1/qa/export", R::kReader, [svc](Ctx& c) { return svc->QaExport(Query(c.req, "since")); });
  r.push_back(Route{RouteInfo{"GET", "/v1/artifacts/{sha256}", R::kReader, true},
                    [svc](Ctx& c) -> Reply {
                      const std::string sha = c.params[0];
                      const std::string path = svc->ArtifactPath(sha);
                      if (path.empty()) return ErrorReply(404, "not_found", "no artifact with this SHA-256", "sha256");
                      const std::string etag = "\"" + sha + "\"";
                      c.res.set_header("ETag", etag);
                      c.res.set_header("Cache-Control", "public, max-age=31536000, immutable");
                      if (c.req.get_header_value("If-None-Match") == etag) {
                        c.res.status = 304;
                        Reply raw;
                        raw.status = -1;
                        return raw;
                      }
                      std::error_code ec;
                      const size_t size = static_cast<size_t>(fs::file_size(path, ec));
                      auto in = std::make_shared<std::ifstream>(path, std::ios::binary);
                      c.res.status = 200;
                      c.res.set_content_provider(size, "application/octet-stream",
                                                 [in](size_t offset, size_t length, httplib::DataSink& sink) {
                                                   char buf[1 << 16];
                                                   in->seekg(static_cast<std::streamoff>(offset));
                                                   const size_t n = std::min(length, sizeof buf);
                                                   in->read(buf, static_cast<std::streamsize>(n));
                                                   const auto got = static_cast<size_t>(in->gcount());
                                                   return got > 0 && sink.write(buf, got);
                                                 });
                      Reply raw;
                      raw.status = -1;
                      return raw;
                    }});
  add("GET", "/v1/audit", R::kAdmin, [svc](Ctx&) { return svc->Audit(); });
  return r;
}

std::string PathRegex(const std::string& p) {
  static const std::regex param("\\{[A-Za-z0-9_]+\\}");
  return std::regex_replace(p, param, "([^/]+)");
}

bool IsLoopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

void Install(httplib::Server& svr, Service* svc, std::vector<Route>* routes) {
  for (Route& route : *routes) {
    const Route* rt = &route;
    auto dispatch = [svc, rt](const httplib::Request& req, httplib::Response& res,
                              const httplib::ContentReader* reader) {
      std::vector<std::string> params;
      for (size_t i = 1; i < req.matches.size(); ++i) params.push_back(req.matches[i].str());
      Caller caller{"", Role::kReader, req.remote_addr};
      if (rt->info.authenticated) {
        const std::string h = req.get_header_value("Authorization");
        std::optional<Caller> who;
        if (h.rfind("Bearer ", 0) == 0) who = svc->Authenticate(h.substr(7), req.remote_addr);
        if (!who) {
          res.set_header("WWW-Authenticate", "Bearer");
          Send(res, ErrorReply(401, "unauthorized", "a valid bearer token is required", "Authorization"));
          return;
        }
        if (static_cast<int>(who->role) < static_cast<int>(rt->info.role)) {
          Send(res, ErrorReply(403, "forbidden",
                               std::string("this needs the role ") + ToString(rt->info.role) + " (token has " +
                                   ToString(who->role) + ")",
                               "Authorization"));
          return;
        }
        caller = *who;
      }
      Ctx ctx{req, res, caller, params, reader};
      Reply rep = rt->handler(ctx);
      if (rep.status >= 0) Send(res, rep);
    };
    const std::string re = PathRegex(route.info.path);
    if (route.info.method == "GET") {
      svr.Get(re, [dispatch](const httplib::Request& q, httplib::Response& s) { dispatch(q, s, nullptr); });
    } else if (route.stream_body) {
      svr.Post(re, [dispatch](const httplib::Request& q, httplib::Response& s, const httplib::ContentReader& rd) {
        dispatch(q, s, &rd);
      });
    } else {
      svr.Post(re, [dispatch](const httplib::Request& q, httplib::Response& s) { dispatch(q, s, nullptr); });
    }
  }
  svr.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    std::string code = "error", msg = "HTTP " + std::to_string(res.status);
    if (res.status == 404) code = "not_found", msg = "no such route";
    if (res.status == 413) {
      // The unread rest of the body must not be parsed as the next request.
      code = "too_large", msg = "the body exceeds --max-body-mb";
      res.set_header("Connection", "close");
    }
    if (res.status == 400) code = "bad_request";
    if (res.status == 405) code = "method_not_allowed";
    Send(res, ErrorReply(res.status, code, msg, ""));
  });
  svr.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "internal error";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    // Storage trouble (busy database, full disk): the request may be retried.
    Reply r = ErrorReply(503, "unavailable", what, "");
    r.retry_after_s = 1;
    Send(res, r);
  });
}

/// cpp-httplib 0.11 (Debian 12) listens with a backlog of 5, so a burst of
/// new connections (32 clients starting at once) overflows the accept queue.
/// Linux lets listen() be called again on a listening socket to change the
/// backlog: find ours (bound to `port`, accepting) among this process's fds.
void RaiseListenBacklog(int port) {
  for (int fd = 3; fd < 4096; ++fd) {
    int accepting = 0;
    socklen_t len = sizeof accepting;
    if (::getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &accepting, &len) != 0 || !accepting) continue;
    sockaddr_storage addr{};
    socklen_t alen = sizeof addr;
    if (::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &alen) != 0) continue;
    int p = -1;
    if (addr.ss_family == AF_INET) p = ntohs(reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
    if (addr.ss_family == AF_INET6) p = ntohs(reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port);
    if (p == port) ::listen(fd, 1024);
  }
}

}  // namespace

std::vector<RouteInfo> Routes() {
  std::vector<RouteInfo> out;
  for (const auto& r : MakeRoutes(nullptr, nullptr)) out.push_back(r.info);
  return out;
}

int RunServer(const ServerOptions& o) {
  const auto colon = o.listen.rfind(':');
  if (colon == std::string::npos) {
    std::fprintf(stderr, "sinsid serve: --listen: expected HOST:PORT, got '%s'\n", o.listen.c_str());
    return 2;
  }
  const std::string host = o.listen.substr(0, colon);
  int port = -1;
  try {
    port = std::stoi(o.listen.substr(colon + 1));
  } catch (...) {
  }
  if (port < 0 || port > 65535) {
    std::fprintf(stderr, "sinsid serve: --listen: bad port in '%s'\n", o.listen.c_str());
    return 2;
  }
  const bool tls = !o.cert_file.empty() || !o.key_file.empty();
  if (tls && (o.cert_file.empty() || o.key_file.empty())) {
    std::fprintf(stderr, "sinsid serve: TLS needs both --cert and --key\n");
    return 2;
  }
  if (!tls && !IsLoopback(host) && !o.insecure) {
    std::fprintf(stderr,
                 "sinsid serve: refusing to listen on %s without TLS (give --cert and --key, or --insecure)\n",
                 host.c_str());
    return 2;
  }
  std::string err;
  auto svc = Service::Open(o.service, &err);
  if (!svc) {
    std::fprintf(stderr, "sinsid serve: %s\n", err.c_str());
    return 1;
  }
  // SIGTERM / SIGINT are taken by sigwait below; every thread blocks them.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  std::unique_ptr<httplib::Server> svr;
  if (tls) {
    auto s = std::make_unique<httplib::SSLServer>(o.cert_file.c_str(), o.key_file.c_str());
    if (!s->is_valid()) {
      std::fprintf(stderr, "sinsid serve: cannot load the TLS certificate or key (%s, %s)\n", o.cert_file.c_str(),
                   o.key_file.c_str());
      return 1;
    }
    svr = std::move(s);
  } else {
    svr = std::make_unique<httplib::Server>();
  }
  svr->new_task_queue = [] { return new httplib::ThreadPool(128); };
  svr->set_payload_max_length(static_cast<size_t>(o.service.max_body_bytes));
  // Few new connections: cpp-httplib 0.11 listens with a backlog of 5, and a
  // connection the server closes after its 5th request races the client's
  // next request on it (ECONNRESET under 32 concurrent clients).
  svr->set_keep_alive_max_count(100000);
  svr->set_keep_alive_timeout(5);  // also bounds how long a SIGTERM waits for idle connections
  svr->set_read_timeout(30, 0);
  svr->set_write_timeout(30, 0);
  Scheduler sched(*svc, o);
  auto routes = MakeRoutes(svc.get(), &sched);
  Install(*svr, svc.get(), &routes);
  if (port == 0) {
    port = svr->bind_to_any_port(host.c_str());
  } else if (!svr->bind_to_port(host.c_str(), port)) {
    port = -1;
  }
  if (port <= 0) {
    std::fprintf(stderr, "sinsid serve: cannot listen on %s\n", o.listen.c_str());
    return 1;
  }
  RaiseListenBacklog(port);
  sched.Start();
  std::thread http([&] { svr->listen_after_bind(); });
  const std::string url = std::string(tls ? "https" : "http") + "://" + host + ":" + std::to_string(port);
  const std::string info = json{{"url", url}, {"pid", ::getpid()}}.dump() + "\n";
  if (Status s = core::WriteFileAtomic((fs::path(o.service.data_dir) / "serve.json").string(), info); !s) {
    std::fprintf(stderr, "sinsid serve: %s\n", s.error().ToString().c_str());
  }
  std::fprintf(stderr, "sinsid serve: listening on %s (data %s)\n", url.c_str(), o.service.data_dir.c_str());
  int sig = 0;
  sigwait(&set, &sig);
  std::fprintf(stderr, "sinsid serve: %s, stopping (running jobs keep running in their workers)\n",
               sig == SIGTERM ? "SIGTERM" : "SIGINT");
  svr->stop();
  http.join();
  sched.Stop();
  return 0;
}

}  // namespace sinsid::service
