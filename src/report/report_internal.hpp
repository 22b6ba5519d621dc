#pragma once
// Figure registry of the report (docs/report.md §5): each run kind (replay,
// identify, allan) has a list of FigureDefs; a FigureDef builds one
// figure spec (JSON read by web/report.js) from the run's data, or says why it
// cannot (the reason is shown in the report, never an empty plot).
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "report/csv_table.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/replay/replay.hpp"
#include "sinsid/report/report.hpp"

namespace sinsid::report::internal {

/// Numeric columns shared by the figures (encoded once, referenced by name).
class ColumnStore {
 public:
  /// Add (or replace) column `name` with display resolution `scale`.
  Status Add(const std::string& name, const std::vector<double>& v, double scale);
  Status AddEncoded(const std::string& name, nlohmann::json encoded);
  [[nodiscard]] bool Has(const std::string& name) const { return cols_.contains(name); }
  [[nodiscard]] size_t Size(const std::string& name) const;
  [[nodiscard]] const nlohmann::json& json() const { return cols_; }

 private:
  nlohmann::json cols_ = nlohmann::json::object();
};

/// Everything a replay figure may use.
struct ReplayRun {
  std::string dir;
  nlohmann::json summary, config;
  replay::ReplayConfig cfg;
  CsvTable nav, est, innov, faults;
  const io::Drive* drive = nullptr;  ///< null: figures that need it are omitted
  const TruthSeries* truth = nullptr;
  std::vector<std::pair<double, double>> outages_s;  ///< [start, end)
  double lat0_rad = 0, lon0_rad = 0, h0_m = 0;      ///< origin of the local E/N plane
  bool raw_signals = true;
};

struct FigureResult {
  std::optional<nlohmann::json> spec;  ///< the figure, or
  std::string omitted_reason;          ///< why not
};

template <class Run>
struct FigureDefT {
  std::string id;
  std::string group;  ///< section heading in the report
  std::string title;
  std::function<Expected<FigureResult>(const Run&, ColumnStore&)> build;
};
using FigureDef = FigureDefT<ReplayRun>;

const std::vector<FigureDef>& ReplayFigures();
/// Summary table rows [[label, value], ...] of a replay run.
nlohmann::json ReplaySummaryTable(const ReplayRun& run, const std::string& tool_version);

/// Shared helpers of the figure builders.
FigureResult Omit(std::string why);
FigureResult Show(nlohmann::json f);
/// A figure spec skeleton (type "time": x/y series over a shared x; other
/// types: "xy", "bars", "heatmap", "table", "params").
nlohmann::json FigureSpec(const std::string& id, const std::string& type, const std::string& title,
                          const std::string& xlabel, const std::string& ylabel, const std::string& note = "");
nlohmann::json SeriesSpec(const std::string& label, const std::string& x, const std::string& y, const std::string& color,
                          bool points = false, bool dashed = false);

// ---- Identification folders (sinsid identify -o DIR) ---------------------------
/// Solver coordinate u -> value in the parameter's edge unit (ident::FromSolver);
/// supplied by the caller (the report stage does not depend on ident). Returns
/// false when the name is unknown.
using SolverToValue = std::function<bool(const std::string& name, double u, double* value)>;

struct IdentifyRun {
  std::string dir;
  nlohmann::json qa, calibration;
  CsvTable trace;
  SolverToValue to_value;
};
/// Read and check calibration.json, qa.json, trace.csv (errors name the file
/// and the field, e.g. "qa.json: parameters[2].sigma: expected a number or null").
Expected<IdentifyRun> ReadIdentifyRun(const std::string& dir);
/// Figure list of this run (stages, trace columns and drives vary).
std::vector<FigureDefT<IdentifyRun>> IdentifyFigures(const IdentifyRun& run);
nlohmann::json IdentifySummaryTable(const IdentifyRun& run, const std::string& tool_version);

// ---- Allan folders (sinsid allan -o DIR) ---------------------------------------
struct AllanChannel {
  nlohmann::json meta;   ///< allan.json channels[i]
  std::string name;      ///< e.g. "gyro_x"
  bool gyro = true;
  CsvTable curve;        ///< allan_<name>.csv
};
struct AllanRun {
  std::string dir;
  nlohmann::json allan;
  double rate_hz = 0;
  std::vector<AllanChannel> channels;
};
Expected<AllanRun> ReadAllanRun(const std::string& dir);
std::vector<FigureDefT<AllanRun>> AllanFigures(const AllanRun& run);
nlohmann::json AllanSummaryTable(const AllanRun& run, const std::string& tool_version);

/// ADEV of one fitted noise term (allan.json terms[k], SI units) at cluster
/// time tau = m tau0: the AVAR forms of docs/noise.md §2 (IEEE Std 952 Annex C;
/// sampled AR(1) for Gauss-Markov). NaN for an unknown kind.
double TermAdev(const nlohmann::json& term, double m, double tau0_s);

}  // namespace sinsid::report::internal
