// sinsid export kf-gins DRIVE -o PREFIX [--force]
// Binary drive -> KF-GINS text files PREFIX_imu.txt, PREFIX_gnss.txt
// (conventions in sinsid/io/importers.hpp, ExportKfGins).
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::cli {

void Register_export(CLI::App& app, CommandRegistry& reg) {
  struct Args {
    std::string format;
    std::string drive;
    std::string prefix;
    bool force = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("export", "Export a binary drive to another format (kf-gins)");
  sub->add_option("FORMAT", a->format, "output format: kf-gins")->required()->check(CLI::IsMember({"kf-gins"}));
  sub->add_option("DRIVE", a->drive, "binary drive (.sdrv)")->required();
  sub->add_option("-o,--output", a->prefix, "output prefix: writes PREFIX_imu.txt and PREFIX_gnss.txt")->required();
  sub->add_flag("--force", a->force, "replace existing output files");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      auto d = io::ReadDriveFile(a->drive);
      if (!d) return Fail(d.error());
      if (Status s = io::ExportKfGins(*d, a->prefix, a->force); !s) return Fail(s.error());
      std::fprintf(stderr, "sinsid export: %s -> %s_imu.txt%s\n", a->drive.c_str(), a->prefix.c_str(),
                   d->gnss.empty() ? "" : (" and " + a->prefix + "_gnss.txt").c_str());
      return 0;
    };
  });
}

}  // namespace sinsid::cli
