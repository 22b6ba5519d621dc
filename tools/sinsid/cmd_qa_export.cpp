// sinsid qa-export --data DIR [--since TIME]: the service's QA export
// (GET /v1/qa/export) from its data folder, one JSON record per line
// (schemas/qa-export.schema.json).
#include <iostream>

#include "commands.hpp"
#include "sinsid/service/service.hpp"

namespace sinsid::cli {

void Register_qa_export(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("qa-export", "QA records (JSON Lines) of the service's finished identifications");
  struct Args {
    std::string data, since;
  };
  auto a = std::make_shared<Args>();
  sub->add_option("--data", a->data, "the service's data folder")->required();
  sub->add_option("--since", a->since, "only identifications finished at or after TIME (RFC 3339 UTC)");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      service::ServiceOptions o;
      o.data_dir = a->data;
      if (!std::filesystem::exists(std::filesystem::path(a->data) / "sinsid.db")) {
        std::cerr << "sinsid: error: " << a->data << ": no sinsid.db (not a service data folder)\n";
        return 2;
      }
      std::string err;
      auto s = service::Service::Open(o, &err);
      if (!s) {
        std::cerr << "sinsid: error: " << err << "\n";
        return 1;
      }
      auto r = s->QaExport(a->since);
      if (!r.ok()) {
        std::cerr << "sinsid: error: --since: " << r.body["error"]["message"].get<std::string>() << "\n";
        return 2;
      }
      std::cout << r.text;
      return 0;
    };
  });
}

}  // namespace sinsid::cli
