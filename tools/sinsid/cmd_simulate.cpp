// sinsid simulate SCENARIO.json -o OUT.sdrv [--truth TRUTH] [--truth-csv CSV] [--force] [--seed N]
// Truth simulator (docs/simulator.md): writes the drive and, optionally, the truth.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "commands.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/validate.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::cli {

void Register_simulate(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("simulate", "Simulate a drive (truth trajectory, IMU and GNSS with errors) from a scenario");
  struct Opts {
    std::string scenario, out, truth, truth_csv;
    bool force = false;
    std::optional<uint64_t> seed;
  };
  auto o = std::make_shared<Opts>();
  sub->add_option("SCENARIO", o->scenario, "scenario JSON (schemas/scenario.schema.json)")->required();
  sub->add_option("-o,--output", o->out, "output drive (.sdrv)")->required();
  sub->add_option("--truth", o->truth, "also write the truth file (binary, docs/simulator.md)");
  sub->add_option("--truth-csv", o->truth_csv, "also write the truth records as CSV");
  sub->add_flag("--force", o->force, "overwrite existing outputs");
  sub->add_option("--seed", o->seed, "override the scenario's seed");
  sub->callback([&reg, o] {
    reg.action = [o]() -> int {
      for (const std::string* p : {&o->out, &o->truth, &o->truth_csv}) {
        if (!p->empty() && std::filesystem::exists(*p) && !o->force)
          return Fail(IoError(*p, "exists; refusing to overwrite (use --force)"));
      }
      auto sc = sim::LoadScenarioFile(o->scenario);
      if (!sc) return Fail(sc.error());
      if (o->seed) sc->seed = *o->seed;
      const auto t0 = std::chrono::steady_clock::now();
      auto res = sim::Simulate(*sc);
      if (!res) return Fail(res.error());
      const auto t1 = std::chrono::steady_clock::now();
      if (Status s = io::ValidateDrive(res->drive, o->out, io::LoadOptions{}); !s) {
        return Fail(Error{ErrorCode::kInternal, s.error().file, s.error().line, s.error().field,
                          "simulator produced an invalid drive: " + s.error().message});
      }
      if (Status s = io::WriteDriveFile(res->drive, o->out, o->force); !s) return Fail(s.error());
      if (!o->truth.empty()) {
        if (Status s = sim::WriteTruth(res->truth, o->truth, o->force); !s) return Fail(s.error());
      }
      if (!o->truth_csv.empty()) {
        if (Status s = sim::WriteTruthCsv(res->truth, o->truth_csv, o->force); !s) return Fail(s.error());
      }
      std::fprintf(stderr, "simulated %s: %.1f s, %zu IMU records at %.0f Hz, %zu GNSS epochs, %zu faults, seed %llu (%.2f s)\n",
                   sc->name.c_str(), sc->duration_s(), res->drive.imu.records.size(), sc->imu_rate_hz,
                   res->drive.gnss.size(), res->truth.faults.size(), static_cast<unsigned long long>(sc->seed),
                   std::chrono::duration<double>(t1 - t0).count());
      return 0;
    };
  });
}

}  // namespace sinsid::cli
