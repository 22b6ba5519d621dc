// sinsid import FORMAT INPUT... -o DRIVE [--gnss FORMAT:FILE] [--tolerant] [--force] [--geoid-offset M]
// Text importers (sinsid/io/importers.hpp) -> binary drive (WriteDriveFile).
// --gnss merges the GNSS of a second import (e.g. rtklib-pos:run.pos) into an
// IMU-only import (e.g. csv with a mapping): io::MergeGnss.
// The load report (counts, skipped records, gaps, notes) goes to stderr.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/importers.hpp"
#include "sinsid/io/merge.hpp"

namespace sinsid::cli {
namespace {

void PrintReport(const io::ImportResult& r, const std::string& format, const std::string& out) {
  const auto& d = r.drive;
  const auto& rep = r.report;
  std::fprintf(stderr, "sinsid import: %s -> %s (time base %s)\n", format.c_str(), out.c_str(),
               d.meta.time_base.c_str());
  std::fprintf(stderr, "  imu   %zu records, %.3f Hz, %s / %s\n", d.imu.records.size(), d.meta.imu_rate_hz,
               d.imu.gyro_signal == io::GyroSignal::kAngularRate_radps ? "angular rate" : "angle increments",
               d.imu.accel_signal == io::AccelSignal::kSpecificForce_mps2 ? "specific force" : "velocity increments");
  std::fprintf(stderr, "  gnss  %zu epochs, %.3f Hz", d.gnss.size(), d.meta.gnss_rate_hz);
  if (rep.gnss_epochs_dropped_unavailable > 0) {
    std::fprintf(stderr, ", %zu unavailable epochs dropped", rep.gnss_epochs_dropped_unavailable);
  }
  std::fprintf(stderr, "\n  skipped %zu records\n", rep.skipped.size());
  constexpr size_t kMaxListed = 20;
  for (size_t i = 0; i < rep.skipped.size() && i < kMaxListed; ++i) {
    const auto& s = rep.skipped[i];
    std::fprintf(stderr, "    %s:%lld: field '%s': %s\n", s.file.c_str(), static_cast<long long>(s.line),
                 s.field.c_str(), s.reason.c_str());
  }
  if (rep.skipped.size() > kMaxListed) std::fprintf(stderr, "    ... and %zu more\n", rep.skipped.size() - kMaxListed);
  for (const auto* gaps : {&rep.imu_gaps, &rep.gnss_gaps}) {
    const char* name = gaps == &rep.imu_gaps ? "imu" : "gnss";
    std::fprintf(stderr, "  %s gaps %zu\n", name, gaps->size());
    for (size_t i = 0; i < gaps->size() && i < kMaxListed; ++i) {
      const auto& g = (*gaps)[i];
      std::fprintf(stderr, "    after index %zu: %.6f .. %.6f s (%.3f s)\n", g.index_after, NsToS(g.t_before_ns),
                   NsToS(g.t_after_ns), g.length_s());
    }
    if (gaps->size() > kMaxListed) std::fprintf(stderr, "    ... and %zu more\n", gaps->size() - kMaxListed);
  }
  for (const auto& n : rep.notes) std::fprintf(stderr, "  note: %s\n", n.c_str());
}

}  // namespace

void Register_import(CLI::App& app, CommandRegistry& reg) {
  struct Args {
    std::string format;
    std::vector<std::string> inputs;
    std::string out;
    bool tolerant = false;
    bool force = false;
    double geoid_offset_m = 0.0;
    std::string gnss;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("import", "Import a recorded drive from a text format into a binary drive (.sdrv)");
  std::string formats;
  for (const auto& f : io::ImportFormats()) formats += (formats.empty() ? "" : ", ") + f;
  sub->add_option("FORMAT", a->format, "input format: " + formats)->required();
  sub->add_option("INPUT", a->inputs,
                  "gnss-ins-sim: FOLDER; kf-gins: IMU [GNSS]; rtklib-pos: POS; csv: MAPPING.json DATA...; "
                  "comma2k19: SEGMENT_FOLDER")
      ->required();
  sub->add_option("-o,--output", a->out, "binary drive to write")->required();
  sub->add_option("--gnss", a->gnss,
                  "GNSS from a second input, FORMAT:FILE (e.g. rtklib-pos:run.pos), merged into an IMU-only "
                  "import on the same time base");
  sub->add_flag("--tolerant", a->tolerant, "skip bad records (listed in the report) instead of failing");
  sub->add_flag("--force", a->force, "replace an existing output file");
  sub->add_option("--geoid-offset", a->geoid_offset_m,
                  "geoid undulation N (m): heights above MSL become h = H + N (rtklib-pos, csv with msl)");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      std::error_code ec;
      if (!a->force && std::filesystem::exists(a->out, ec)) {
        return Fail(Error{ErrorCode::kBadUsage, a->out, 0, "", "exists; refusing to overwrite (use --force)"});
      }
      io::LoadOptions opt;
      opt.tolerant = a->tolerant;
      opt.geoid_offset_m = a->geoid_offset_m;
      auto r = io::Import(a->format, a->inputs, opt);
      if (!r) return Fail(r.error());
      if (!a->gnss.empty()) {
        const auto colon = a->gnss.find(':');
        if (colon == std::string::npos || colon == 0 || colon + 1 == a->gnss.size()) {
          return Fail(Error{ErrorCode::kBadUsage, "--gnss", 0, a->gnss, "expected FORMAT:FILE, e.g. rtklib-pos:run.pos"});
        }
        const std::string file = a->gnss.substr(colon + 1);
        auto g = io::Import(a->gnss.substr(0, colon), {file}, opt);
        if (!g) return Fail(g.error());
        auto m = io::MergeGnss(std::move(*r), std::move(*g), file, opt);
        if (!m) return Fail(m.error());
        r = std::move(m);
      }
      if (const std::string& p = r->drive.meta.imu_preset; !p.empty() && replay::FindImuPreset(p) == nullptr) {
        return Fail(BadInput(a->inputs.front(), 0, "preset", "unknown preset \"" + p + "\" (navigation, tactical, mems)"));
      }
      PrintReport(*r, a->format, a->out);
      if (Status s = io::WriteDriveFile(r->drive, a->out, a->force); !s) return Fail(s.error());
      return 0;
    };
  });
}

}  // namespace sinsid::cli
