#pragma once
// One code path for the HTML report: `sinsid report RUN_DIR` and the --report
// flag of `replay`, `identify` and `allan` (docs/report.md).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <string>

#include "commands.hpp"
#include "sinsid/ident/parameters.hpp"
#include "sinsid/report/report.hpp"
#include "sinsid/solvers/identify_io.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::cli {

/// Simulator truth resampled for display (<= ~10 Hz).
inline report::TruthSeries TruthSeriesFromTruth(const sim::Truth& t) {
  report::TruthSeries truth;
  const size_t k = std::max<size_t>(1, static_cast<size_t>(t.rate_hz / 10.0));
  for (size_t i = 0; i < t.records.size(); i += k) {
    const auto& r = t.records[i];
    truth.t_s.push_back(NsToS(r.t_ns));
    truth.position.push_back({r.lat_rad, r.lon_rad, r.h_m});
    truth.v_enu_mps.emplace_back(r.v_enu_mps[0], r.v_enu_mps[1], r.v_enu_mps[2]);
    truth.euler_deg.emplace_back(r.heading_rad * kRadToDeg, r.pitch_rad * kRadToDeg, r.roll_rad * kRadToDeg);
    Vec3 g, f;
    for (int j = 0; j < 3; ++j) {
      g[j] = (t.gyro_turn_on_bias_radps[j] + r.gyro_gm_radps[j]) / kDegPerHToRadPerS;
      f[j] = (t.accel_turn_on_bias_mps2[j] + r.accel_gm_mps2[j]) / kUgToMps2;
    }
    truth.gyro_drift_deg_per_h.push_back(g);
    truth.accel_bias_ug.push_back(f);
  }
  return truth;
}
inline Expected<report::TruthSeries> LoadTruthSeries(const std::string& path) {
  auto t = sim::ReadTruth(path);
  if (!t) return t.error();
  return TruthSeriesFromTruth(*t);
}

/// Report options every command shares: version, and the identification
/// solver transform (trace.csv u -> value in the parameter's unit).
inline report::ReportOptions BaseReportOptions() { return solvers::RunReportOptions(SINSID_VERSION); }

/// Write the report and print one line (and the figures not shown) to stderr.
inline Status WriteRunReport(const std::string& run_dir, const std::string& out_html, const report::ReportOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  report::ReportInfo info;
  if (Status s = report::WriteReport(run_dir, out_html, opt, &info); !s) return s;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cerr << "report: " << info.figures << " figures, " << info.html_bytes / 1e6 << " MB, " << wall << " s -> " << out_html
            << "\n";
  for (const auto& o : info.omitted) std::cerr << "  not shown: " << o << "\n";
  return {};
}

/// --report of replay/identify/allan: RUN_DIR/report.html after the run. An
/// existing report.html is replaced only with the run's --force (the run then
/// replaced the outputs that report described). Checked before the run so a
/// long run does not end in this error.
inline std::string RunReportPath(const std::string& out_dir) {
  return (std::filesystem::path(out_dir) / "report.html").string();
}
inline Status CheckRunReportWritable(const std::string& out_dir, bool force) {
  const std::string p = RunReportPath(out_dir);
  if (std::filesystem::exists(p) && !force) {
    return Error{ErrorCode::kBadUsage, p, 0, "--report", "exists; refusing to overwrite (use --force)"};
  }
  return {};
}

}  // namespace sinsid::cli
