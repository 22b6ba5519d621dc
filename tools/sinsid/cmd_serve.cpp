// sinsid serve --data DIR [--listen HOST:PORT] [--workers N] [--import-root DIR] ...
// sinsid serve token create|list|revoke --data DIR ...
// sinsid serve routes            (every route the server registers)
// sinsid serve worker --data DIR --job ID   (started by the server; under
//   --launcher 'mpirun ...' every rank runs it, rank 0 the job)
// The service: docs/service.md.
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "mpi_cli.hpp"
#include "sinsid/service/server.hpp"

#ifndef SINSID_GIT_HASH
#define SINSID_GIT_HASH "unknown"
#endif

namespace sinsid::cli {
namespace {

/// One job's worker process. Under an MPI launcher, rank 0 runs the job
/// (service::RunWorker, the only rank that opens the database) and
/// announces each identification; the other ranks rebuild it from the
/// announcement and serve its replays (the same code as `mpirun sinsid
/// identify` and `mpirun sinsid fleet identify`).
int RunServiceWorker(const service::ServiceOptions& o, int64_t job) {
  MpiCli mpi;
  if (Status s = mpi.Start(o.mpi_timeout_s, &service::WorkerStopFlag()); !s) {
    std::cerr << "sinsid worker: " << s.error().ToString() << "\n";
    return 2;
  }
  if (mpi.worker()) {
    for (;;) {
      const std::string text = mpi.ReceiveText();
      if (text.empty()) return 0;  // rank 0 is done with the job
      const nlohmann::json a = nlohmann::json::parse(text, nullptr, false);
      if (a.contains("identify")) {
        auto q = solvers::IdentifyRequestFromJson(a["identify"], "job " + std::to_string(job));
        if (q) {
          mpi.RunWorker(*q);
        } else {
          mpi.DrainJob();  // rank 0 loaded the same request: it fails there too
        }
      } else if (a.contains("fleet")) {
        const std::string out = a["output"].get<std::string>();
        auto m = solvers::ReadFleetManifest(a["fleet"].get<std::string>(), out);
        if (!m) {  // rank 0 read the same file: it failed there too, before any unit
          std::cerr << "sinsid worker: " << m.error().ToString() << "\n";
          mpi.Abort(2);
        }
        solvers::FleetBatchHooks h;  // a group leader's: the same outputs as rank 0 would write
        h.tool_version = o.tool_version;
        h.git_hash = o.git_hash;
        h.now_utc = [] { return service::NowUtc(); };
        h.report = a.value("report", false);
        h.stop = &service::WorkerStopFlag();
        mpi.ServeFleetBatch(*m, out, h, a.value("ranks_per_unit", 0));
      }
    }
  }
  if (!mpi.active()) return service::RunWorker(o, job);
  service::WorkerDistribution d;
  d.announce = [&](const nlohmann::json& a) { mpi.SendText(a.dump()); };
  d.set_hooks = [&](solvers::IdentifyJobHooks* h, int threads) { mpi.SetHooks(h, threads); };
  d.end_identification = [&] { mpi.EndJob(false); };
  d.run_fleet = [&](const solvers::FleetManifest& m, const std::string& out, const solvers::FleetBatchHooks& h,
                    int ranks_per_unit) {
    const int g = MpiCli::FleetGroupSize(mpi.size(), m.units.size(), ranks_per_unit);
    if (g >= mpi.size()) {
      std::fprintf(stderr, "fleet: %d ranks on each unit\n", mpi.size());
    } else {
      std::fprintf(stderr, "fleet: rank 0 dispatches; %d groups of %d rank(s) run the units, largest first\n",
                   (mpi.size() - 1 + g - 1) / g, g);
    }
    return mpi.RunFleetBatch(m, out, false, h, ranks_per_unit);
  };
  d.failure = [&] { return mpi.failure(); };
  const int rc = service::RunWorker(o, job, &d);
  if (mpi.failure().empty()) mpi.SendText("");  // the other ranks leave
  mpi.Forget();
  return mpi.Finish(rc);
}

}  // namespace

void Register_serve(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("serve", "Run the identification service (HTTP JSON API, job queue, unit registry; "
                                 "docs/service.md)");
  sub->require_subcommand(0, 1);
  struct Args {
    service::ServerOptions o;
    double max_body_mb = 2048;
    std::string token_name, token_role;
    int64_t job = 0;
  };
  auto a = std::make_shared<Args>();
  a->o.service.tool_version = SINSID_VERSION;
  a->o.service.git_hash = SINSID_GIT_HASH;
  auto add_data = [a](CLI::App* s) {
    s->add_option("--data", a->o.service.data_dir, "data folder (sinsid.db, artifacts/)")->required();
  };
  sub->add_option("--data", a->o.service.data_dir, "data folder: sinsid.db (SQLite) and artifacts/ (created)");
  sub->add_option("--listen", a->o.listen, "HOST:PORT (default 127.0.0.1:8480; port 0 = ephemeral, see DATA/serve.json)");
  sub->add_option("--workers", a->o.workers, "concurrent worker processes (default: the number of cores)")
      ->check(CLI::Range(0, 1024));
  sub->add_option("--import-root", a->o.service.import_root, "folder under which POST /v1/drives/register may read");
  sub->add_option("--max-body-mb", a->max_body_mb, "largest request body in MiB (default 2048)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--queue-limit", a->o.service.queue_limit, "queued jobs before submissions get 429 (default 1000)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--max-attempts", a->o.service.max_attempts, "attempts of a job whose worker crashed (default 3)")
      ->check(CLI::Range(1, 100));
  sub->add_option("--qa-tolerance", a->o.service.qa_holdout_tolerance,
                  "approval QA: allowed relative growth of a hold-out drive's outage error (default 0.05)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--cert", a->o.cert_file, "TLS certificate (PEM)");
  sub->add_option("--key", a->o.key_file, "TLS private key (PEM)");
  sub->add_flag("--insecure", a->o.insecure, "allow plain HTTP on a non-loopback address");
  sub->add_option("--launcher", a->o.service.launcher,
                  "run identify and fleet jobs through this MPI launcher, e.g. 'mpirun -n 16 --hostfile H' "
                  "(DATA must be on storage every host sees)");
  sub->add_option("--mpi-timeout", a->o.service.mpi_timeout_s,
                  "launched jobs: seconds rank 0 waits for a rank's answer (default 600)")
      ->check(CLI::PositiveNumber);

  auto* token = sub->add_subcommand("token", "Bearer tokens (shown once, stored as SHA-256)");
  token->require_subcommand(1);
  auto* create = token->add_subcommand("create", "Create a token; prints it (only now)");
  add_data(create);
  create->add_option("--name", a->token_name, "token name (who holds it)")->required();
  create->add_option("--role", a->token_role, "reader | submitter | approver | admin")->required();
  auto* list = token->add_subcommand("list", "List tokens (names, roles; never the tokens)");
  add_data(list);
  auto* revoke = token->add_subcommand("revoke", "Revoke a token");
  add_data(revoke);
  revoke->add_option("--name", a->token_name, "token name")->required();
  auto* routes = sub->add_subcommand("routes", "Print every route: METHOD PATH ROLE");
  auto* worker = sub->add_subcommand("worker", "Run one job (started by the server)");
  add_data(worker);
  worker->add_option("--job", a->job, "job id")->required();
  worker->add_option("--import-root", a->o.service.import_root, "as the server's");
  worker->add_option("--mpi-timeout", a->o.service.mpi_timeout_s, "under a launcher: seconds rank 0 waits for a rank")
      ->check(CLI::PositiveNumber);

  auto open = [a]() -> std::unique_ptr<service::Service> {
    std::string err;
    auto s = service::Service::Open(a->o.service, &err);
    if (!s) std::cerr << "sinsid: error: " << err << "\n";
    return s;
  };
  create->callback([&reg, a, open] {
    reg.action = [a, open]() -> int {
      auto role = service::RoleFromString(a->token_role);
      if (!role) {
        std::cerr << "sinsid: error: --role: reader, submitter, approver or admin\n";
        return 2;
      }
      auto s = open();
      if (!s) return 1;
      auto r = s->CreateToken(a->token_name, *role);
      if (!r.ok()) {
        std::cerr << "sinsid: error: " << r.body["error"]["message"].get<std::string>() << "\n";
        return 2;
      }
      s->AuditLog({"cli", service::Role::kAdmin, "cli"}, "token.create", a->token_name);
      std::cout << r.body["token"].get<std::string>() << "\n";
      return 0;
    };
  });
  list->callback([&reg, a, open] {
    reg.action = [a, open]() -> int {
      auto s = open();
      if (!s) return 1;
      const service::Reply tokens = s->ListTokens();  // kept alive for the loop
      for (const auto& t : tokens.body["tokens"]) std::cout << t.dump() << "\n";
      return 0;
    };
  });
  revoke->callback([&reg, a, open] {
    reg.action = [a, open]() -> int {
      auto s = open();
      if (!s) return 1;
      auto r = s->RevokeToken(a->token_name);
      if (!r.ok()) {
        std::cerr << "sinsid: error: " << r.body["error"]["message"].get<std::string>() << "\n";
        return 2;
      }
      s->AuditLog({"cli", service::Role::kAdmin, "cli"}, "token.revoke", a->token_name);
      return 0;
    };
  });
  routes->callback([&reg] {
    reg.action = []() -> int {
      for (const auto& r : service::Routes()) {
        std::cout << r.method << " " << r.path << " " << (r.authenticated ? service::ToString(r.role) : "none") << "\n";
      }
      return 0;
    };
  });
  worker->callback([&reg, a] {
    reg.action = [a]() -> int { return RunServiceWorker(a->o.service, a->job); };
  });
  sub->callback([&reg, a, sub] {
    if (!sub->get_subcommands().empty()) return;
    reg.action = [a]() -> int {
      if (a->o.service.data_dir.empty()) {
        std::cerr << "sinsid: error: serve: --data DIR is required\n";
        return 2;
      }
      a->o.service.max_body_bytes = static_cast<int64_t>(a->max_body_mb * 1024.0 * 1024.0);
      return service::RunServer(a->o);
    };
  });
}

}  // namespace sinsid::cli
