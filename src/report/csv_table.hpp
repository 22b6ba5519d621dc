#pragma once
// Minimal reader of the run folders' CSV files (header line, comma separated,
// no quoting). Columns are found by header name so that added columns do not
// break the report; errors name file, line and field.
#include <string>
#include <vector>

#include "sinsid/core/status.hpp"

namespace sinsid::report::internal {

struct CsvTable {
  std::string path;
  std::vector<std::string> header;
  std::vector<std::vector<double>> num;          ///< per column; NaN where the cell is not a number
  std::vector<std::vector<std::string>> text;    ///< per column; filled only for text_columns
  [[nodiscard]] size_t rows() const { return num.empty() ? 0 : num[0].size(); }
  /// Column index by name, or an error naming the file and the field.
  [[nodiscard]] Expected<size_t> Find(const std::string& name) const;
};

/// Read `path`; `text_columns` are kept as strings too (e.g. "kind", "outcome").
/// Every required column must be present (error names the first missing one).
Expected<CsvTable> ReadCsv(const std::string& path, const std::vector<std::string>& required,
                           const std::vector<std::string>& text_columns = {});

}  // namespace sinsid::report::internal
