// IMU of one import + GNSS of another (see merge.hpp).
#include "sinsid/io/merge.hpp"

#include <algorithm>
#include <utility>

#include "sinsid/io/validate.hpp"

namespace sinsid::io {

Expected<ImportResult> MergeGnss(ImportResult base, ImportResult gnss, const std::string& gnss_source,
                                 const LoadOptions& opt) {
  auto bad = [&](const std::string& msg) { return Error{ErrorCode::kBadUsage, gnss_source, 0, "", msg}; };
  Drive& d = base.drive;
  const Drive& g = gnss.drive;
  if (d.imu.records.empty()) return bad("the main input has no IMU data to merge GNSS into");
  if (g.gnss.empty()) return bad("holds no GNSS epochs");
  if (d.meta.time_base != g.meta.time_base) {
    // Different clocks cannot be merged without a known offset (never guessed).
    return bad("time base '" + g.meta.time_base + "' differs from the IMU's '" + d.meta.time_base + "'");
  }
  if (!d.gnss.empty()) return bad("the main input already has " + std::to_string(d.gnss.size()) + " GNSS epochs");
  const TimeNs imu0 = d.imu.records.front().t_ns, imu1 = d.imu.records.back().t_ns;
  const TimeNs g0 = g.gnss.front().t_ns, g1 = g.gnss.back().t_ns;
  if (g1 < imu0 || g0 > imu1) {
    return bad("GNSS " + std::to_string(NsToS(g0)) + " .. " + std::to_string(NsToS(g1)) +
               " s does not overlap the IMU " + std::to_string(NsToS(imu0)) + " .. " + std::to_string(NsToS(imu1)) +
               " s (same time base '" + d.meta.time_base + "')");
  }
  const size_t before = static_cast<size_t>(std::count_if(g.gnss.begin(), g.gnss.end(), [&](const GnssEpoch& e) { return e.t_ns < imu0; }));
  const size_t after = static_cast<size_t>(std::count_if(g.gnss.begin(), g.gnss.end(), [&](const GnssEpoch& e) { return e.t_ns > imu1; }));
  d.gnss = std::move(gnss.drive.gnss);
  d.meta.gnss_rate_hz = g.meta.gnss_rate_hz;
  for (const auto& s : g.meta.sources) d.meta.sources.push_back(s);
  auto& rep = base.report;
  for (auto& s : gnss.report.skipped) rep.skipped.push_back(std::move(s));
  rep.gnss_epochs_dropped_unavailable += gnss.report.gnss_epochs_dropped_unavailable;
  for (auto& n : gnss.report.notes) rep.notes.push_back(std::move(n));
  rep.notes.push_back("GNSS merged from " + gnss_source + ": " + std::to_string(d.gnss.size()) + " epochs (" +
                      std::to_string(before) + " before and " + std::to_string(after) + " after the IMU data)");
  rep.imu_gaps.clear();
  rep.gnss_gaps.clear();
  FindGaps(d, opt, &rep);
  if (Status s = ValidateDrive(d, gnss_source, opt); !s) return s.error();
  return base;
}

}  // namespace sinsid::io
