#pragma once
// Figure registry of the report (docs/report.md): each run kind (replay now;
// identify and allan later) has a list of FigureDefs; a FigureDef builds one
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

struct FigureDef {
  const char* id;
  const char* group;  ///< section heading in the report
  const char* title;
  std::function<Expected<FigureResult>(const ReplayRun&, ColumnStore&)> build;
};

const std::vector<FigureDef>& ReplayFigures();
/// Summary table rows [[label, value], ...] of a replay run.
nlohmann::json ReplaySummaryTable(const ReplayRun& run, const std::string& tool_version);

}  // namespace sinsid::report::internal
