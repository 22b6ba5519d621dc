#pragma once
// Self-contained HTML report of a run output folder (issue #6, docs/report.md).
//
// WriteReport() reads the run folder (replay, identification or Allan output;
// the figure registry is src/report/report_internal.hpp), builds
// the figure specifications and the data they need, and writes ONE html file
// that embeds uPlot (npm, MIT), web/report.js, web/report.css and the data as
// JSON with compressed numeric columns. The page opens from disk with no
// network access (strict Content-Security-Policy).
#include <functional>
#include <string>
#include <vector>

#include "sinsid/core/conventions.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/core/status.hpp"

namespace sinsid::report {

/// Simulator truth resampled for display (filled by the caller, e.g. the CLI
/// from a sim::Truth file; the report stage does not depend on sim).
struct TruthSeries {
  std::vector<double> t_s;                       ///< drive time base
  std::vector<io::GeodeticPosition> position;    ///< IMU position
  std::vector<Vec3> v_enu_mps;                   ///< V_E, V_N, V_U
  std::vector<Vec3> euler_deg;                   ///< heading, pitch, roll (deg, w.r.t. NED)
  /// Realized random sensor errors in sensor axes: turn-on bias + Gauss-Markov
  /// drift (the thermal term is what the factory calibration compensates).
  std::vector<Vec3> gyro_drift_deg_per_h;
  std::vector<Vec3> accel_bias_ug;
  [[nodiscard]] bool empty() const { return t_s.empty(); }
};

struct ReportOptions {
  /// The recorded drive the run was made from (GNSS fixes, raw signals).
  /// Optional: without it the figures that need it are listed as omitted,
  /// with the reason, never drawn empty. Checked against summary.json
  /// drive.content_sha256. `drive` (already loaded) wins over `drive_path`.
  std::string drive_path;
  const io::Drive* drive = nullptr;
  const TruthSeries* truth = nullptr;  ///< optional; adds truth curves
  /// Folder with report.js, report.css and node_modules/uplot (empty: the
  /// SINSID_WEB_DIR environment variable, else <source dir>/web).
  std::string web_dir;
  bool overwrite = false;       ///< replace an existing out_html
  bool raw_signals = true;      ///< Figs. 8-9 (raw vs smoothed at the raw rate) when the drive is given
  std::string tool_version;     ///< shown in the summary table and footer
  /// Identification folders: solver coordinate u of trace.csv -> value in the
  /// parameter's edge unit (ident::FromSolver; the report stage does not
  /// depend on ident). Returns false for an unknown name. Unset: the parameter
  /// trajectories are drawn in solver coordinates (and say so).
  std::function<bool(const std::string& name, double u, double* value)> solver_to_value;
};

struct ReportInfo {
  int64_t html_bytes = 0;
  int figures = 0;
  std::vector<std::string> omitted;  ///< "id: reason" for figures not drawn
  std::string uplot_version;
};

/// The web/ folder to use (checks that npm install was run: names the missing file).
Expected<std::string> FindWebDir(const std::string& override_dir);

/// HTML text escaping (< > & "), for pages that embed names (the fleet index).
std::string HtmlEscape(const std::string& s);

/// Write the report of `run_dir` (a replay, identify or allan output folder)
/// to `out_html`. Errors: not a run folder /
/// missing or malformed files (named, with line and field), drive of another
/// run, missing front-end files, existing out_html without `overwrite`.
Status WriteReport(const std::string& run_dir, const std::string& out_html, const ReportOptions& options,
                   ReportInfo* info = nullptr);

}  // namespace sinsid::report
