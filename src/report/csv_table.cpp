#include "report/csv_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>

namespace sinsid::report::internal {
namespace {
void Split(const std::string& line, std::vector<std::string>* out) {
  out->clear();
  size_t a = 0;
  while (true) {
    const size_t b = line.find(',', a);
    out->push_back(line.substr(a, b == std::string::npos ? std::string::npos : b - a));
    if (b == std::string::npos) break;
    a = b + 1;
  }
  if (!out->empty() && !out->back().empty() && out->back().back() == '\r') out->back().pop_back();
}
}  // namespace

Expected<size_t> CsvTable::Find(const std::string& name) const {
  const auto it = std::find(header.begin(), header.end(), name);
  if (it == header.end()) return BadInput(path, 1, name, "column missing from the header");
  return static_cast<size_t>(it - header.begin());
}

Expected<CsvTable> ReadCsv(const std::string& path, const std::vector<std::string>& required,
                           const std::vector<std::string>& text_columns) {
  std::ifstream in(path);
  if (!in) return IoError(path, "missing or unreadable (expected in the run output folder)");
  CsvTable t;
  t.path = path;
  std::string line;
  if (!std::getline(in, line)) return BadInput(path, 1, "", "empty file (no header line)");
  Split(line, &t.header);
  for (const auto& r : required) {
    if (auto c = t.Find(r); !c) return c.error();
  }
  const size_t nc = t.header.size();
  t.num.resize(nc);
  t.text.resize(nc);
  std::vector<bool> keep(nc, false);
  for (size_t c = 0; c < nc; ++c) {
    keep[c] = std::find(text_columns.begin(), text_columns.end(), t.header[c]) != text_columns.end();
  }
  std::vector<std::string> f;
  int64_t ln = 1;
  while (std::getline(in, line)) {
    ++ln;
    if (line.empty() || line == "\r") continue;
    Split(line, &f);
    if (f.size() != nc) {
      return BadInput(path, ln, "", "expected " + std::to_string(nc) + " fields, found " + std::to_string(f.size()));
    }
    for (size_t c = 0; c < nc; ++c) {
      char* end = nullptr;
      const double v = std::strtod(f[c].c_str(), &end);
      const bool ok = !f[c].empty() && end == f[c].c_str() + f[c].size();
      t.num[c].push_back(ok ? v : std::numeric_limits<double>::quiet_NaN());
      if (keep[c]) t.text[c].push_back(f[c]);
    }
  }
  return t;
}

}  // namespace sinsid::report::internal
