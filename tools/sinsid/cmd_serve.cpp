// sinsid serve --data DIR [--listen HOST:PORT] [--workers N] [--import-root DIR] ...
// sinsid serve token create|list|revoke --data DIR ...
// sinsid serve routes            (every route the server registers)
// sinsid serve worker --data DIR --job ID   (started by the server)
// The service: docs/service.md.
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "sinsid/service/server.hpp"

#ifndef SINSID_GIT_HASH
#define SINSID_GIT_HASH "unknown"
#endif

namespace sinsid::cli {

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
    reg.action = [a]() -> int { return service::RunWorker(a->o.service, a->job); };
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
