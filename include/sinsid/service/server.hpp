#pragma once
// The HTTP layer of `sinsid serve` (cpp-httplib) and its scheduler of
// worker processes. The operations themselves are Service methods
// (service.hpp); this layer maps routes, bearer tokens, roles and bytes
// onto them.
#include <string>
#include <vector>

#include "sinsid/service/service.hpp"

namespace sinsid::service {

struct ServerOptions {
  ServiceOptions service;
  std::string listen = "127.0.0.1:8480";  ///< HOST:PORT (PORT 0 = ephemeral)
  int workers = 0;                        ///< concurrent worker processes (0 = the number of cores)
  std::string cert_file, key_file;        ///< TLS (both or neither)
  bool insecure = false;                  ///< allow plain HTTP beyond loopback
  std::string worker_exe;                 ///< the sinsid binary workers run (default /proc/self/exe)
};

struct RouteInfo {
  std::string method, path;  ///< path with {name} parameters, as in schemas/openapi.json
  Role role;
  bool authenticated;
};
/// Every route the server registers (`sinsid serve routes`).
std::vector<RouteInfo> Routes();

/// Serves until SIGTERM / SIGINT. Writes DATA/serve.json {"url", "pid"}
/// once listening. Returns the process exit status.
int RunServer(const ServerOptions& options);

}  // namespace sinsid::service
