// sinsid info DRIVE [--json]: counts, rates, time span, gaps, outages, metadata.
#include <cstdio>
#include <iostream>

#include "commands.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/summary.hpp"

namespace sinsid::cli {

void Register_info(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("info", "Describe a drive: counts, rates, time span, gaps, outages, metadata");
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  sub->add_option("DRIVE", *path, "binary drive (.sdrv)")->required();
  sub->add_flag("--json", *json, "print JSON instead of text");
  sub->callback([&reg, path, json] {
    reg.action = [path, json]() -> int {
      auto d = io::ReadDriveFile(*path);
      if (!d) return Fail(d.error());
      const io::DriveSummary s = io::Summarize(*d);
      if (*json) {
        std::cout << io::SummaryToJson(*d, s).dump(2) << "\n";
        return 0;
      }
      std::printf("drive        %s (%s, time base %s)\n", d->meta.name.c_str(), path->c_str(), d->meta.time_base.c_str());
      std::printf("time span    %.3f .. %.3f s (%.1f s)\n", NsToS(s.t_first_ns), NsToS(s.t_last_ns),
                  NsToS(s.t_last_ns - s.t_first_ns));
      std::printf("imu          %zu records, %.3f Hz median, %s / %s%s%s\n", s.imu_records, s.imu_rate_hz,
                  d->imu.gyro_signal == io::GyroSignal::kAngularRate_radps ? "angular rate" : "angle increments",
                  d->imu.accel_signal == io::AccelSignal::kSpecificForce_mps2 ? "specific force" : "velocity increments",
                  s.has_temperature ? ", temperatures" : "", s.has_status ? ", status flags" : "");
      std::printf("imu gaps     %zu\n", s.imu_gaps.size());
      for (const auto& g : s.imu_gaps) std::printf("  %.4f .. %.4f s (%.4f s)\n", NsToS(g.t_before_ns), NsToS(g.t_after_ns), g.length_s());
      std::printf("gnss         %zu epochs, %.3f Hz median, %zu with velocity\n", s.gnss_epochs, s.gnss_rate_hz, s.gnss_with_velocity);
      std::printf("gnss outages %zu\n", s.gnss_outages.size());
      for (const auto& g : s.gnss_outages) std::printf("  %.3f .. %.3f s (%.3f s)\n", NsToS(g.t_before_ns), NsToS(g.t_after_ns), g.length_s());
      const auto& m = d->meta;
      if (m.timing.present) {
        std::printf("timing       coarse %.1f s, fine %.1f s, navigation %.1f s\n", NsToS(m.timing.coarse_align_start_ns),
                    NsToS(m.timing.fine_align_start_ns), NsToS(m.timing.navigation_start_ns));
      }
      std::printf("lever arm    %.3f %.3f %.3f m (body FRD)\n", m.lever_arm_b_m.x(), m.lever_arm_b_m.y(), m.lever_arm_b_m.z());
      std::printf("mounting     q_b_s = [%.9f %.9f %.9f %.9f] (w x y z)\n", m.q_b_s.w(), m.q_b_s.x(), m.q_b_s.y(), m.q_b_s.z());
      if (!m.imu_preset.empty()) std::printf("imu preset   %s (named by the import mapping)\n", m.imu_preset.c_str());
      for (const auto& src : m.sources) std::printf("source       %s %s %s\n", src.role.c_str(), src.sha256.c_str(), src.path.c_str());
      return 0;
    };
  });
}

}  // namespace sinsid::cli
