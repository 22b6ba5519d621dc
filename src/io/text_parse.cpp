#include "io/text_parse.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <system_error>

#include "sinsid/core/hash.hpp"

namespace sinsid::io::internal {

Expected<std::string> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path, "cannot open for reading (missing file?)");
  std::string s;
  in.seekg(0, std::ios::end);
  const auto size = in.tellg();
  if (size < 0) return IoError(path, "cannot determine the file size");
  s.resize(static_cast<size_t>(size));
  in.seekg(0, std::ios::beg);
  if (size > 0) in.read(s.data(), static_cast<std::streamsize>(size));
  if (!in) return IoError(path, "read error");
  return s;
}

bool LineCursor::Next(std::string_view* line) {
  if (pos_ >= text_.size()) return false;
  const size_t nl = text_.find('\n', pos_);
  size_t end = nl == std::string_view::npos ? text_.size() : nl;
  unterminated_ = nl == std::string_view::npos;
  std::string_view l = text_.substr(pos_, end - pos_);
  if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
  pos_ = unterminated_ ? text_.size() : nl + 1;
  ++line_no_;
  *line = l;
  return true;
}

namespace {
bool IsBlankChar(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
}  // namespace

bool IsBlank(std::string_view s) {
  for (char c : s) {
    if (!IsBlankChar(c)) return false;
  }
  return true;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsBlankChar(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsBlankChar(s.back())) s.remove_suffix(1);
  return s;
}

size_t SplitFields(std::string_view line, char delim, std::string_view* fields, size_t max_fields) {
  size_t n = 0;
  if (delim == kWhitespace) {
    size_t i = 0;
    while (true) {
      while (i < line.size() && IsBlankChar(line[i])) ++i;
      if (i >= line.size()) break;
      const size_t b = i;
      while (i < line.size() && !IsBlankChar(line[i])) ++i;
      if (n < max_fields) fields[n] = line.substr(b, i - b);
      ++n;
    }
    return n;
  }
  size_t b = 0;
  while (true) {
    const size_t e = line.find(delim, b);
    const std::string_view f = line.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b);
    if (n < max_fields) fields[n] = Trim(f);
    ++n;
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
  return n;
}

NumStatus ParseDouble(std::string_view s, double* v) {
  s = Trim(s);
  if (s.empty()) return NumStatus::kEmpty;
  if (s.front() == '+') {
    s.remove_prefix(1);
    if (s.empty() || s.front() == '-' || s.front() == '+') return NumStatus::kNotNumber;
  }
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *v, std::chars_format::general);
  if (ec == std::errc::result_out_of_range) return NumStatus::kOutOfRange;
  if (ec != std::errc() || ptr != s.data() + s.size()) return NumStatus::kNotNumber;
  if (!std::isfinite(*v)) return NumStatus::kNonFinite;
  return NumStatus::kOk;
}

NumStatus ParseInt64(std::string_view s, int64_t* v) {
  s = Trim(s);
  if (s.empty()) return NumStatus::kEmpty;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  if (ec == std::errc::result_out_of_range) return NumStatus::kOutOfRange;
  if (ec != std::errc() || ptr != s.data() + s.size()) return NumStatus::kNotNumber;
  return NumStatus::kOk;
}

Error NumberError(const std::string& file, int64_t line, const std::string& field, std::string_view text,
                  NumStatus st) {
  std::string shown(text.substr(0, 40));
  switch (st) {
    case NumStatus::kEmpty: return BadInput(file, line, field, "empty field");
    case NumStatus::kNonFinite: return BadInput(file, line, field, "not a finite number: '" + shown + "'");
    case NumStatus::kOutOfRange: return BadInput(file, line, field, "number out of range: '" + shown + "'");
    default: return BadInput(file, line, field, "not a number: '" + shown + "'");
  }
}

Status ParseNumbers(const std::string_view* fields, size_t n, const char* const* names, const std::string& file,
                    int64_t line, double* out) {
  for (size_t i = 0; i < n; ++i) {
    const NumStatus st = ParseDouble(fields[i], &out[i]);
    if (st != NumStatus::kOk) return NumberError(file, line, names[i], fields[i], st);
  }
  return {};
}

Error ColumnCountError(const std::string& file, int64_t line, size_t n_got, size_t n_expected,
                       const char* const* names, bool unterminated) {
  if (n_got < n_expected) {
    std::string msg = "truncated record: " + std::to_string(n_got) + " of " + std::to_string(n_expected) + " fields";
    if (unterminated) msg += " (last line, no newline)";
    return BadInput(file, line, names[n_got], msg);
  }
  return BadInput(file, line, "record",
                  "wrong column count: " + std::to_string(n_got) + " fields, expected " + std::to_string(n_expected));
}

void AppendDouble(std::string* out, double v) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), v);
  if (ec == std::errc()) out->append(buf, ptr);
}

void AppendSecondsNs(std::string* out, TimeNs t_ns) {
  // Exact: integer seconds and 9 decimals of nanoseconds.
  if (t_ns < 0) {
    out->push_back('-');
    t_ns = -t_ns;
  }
  char buf[48];
  const int n = std::snprintf(buf, sizeof(buf), "%lld.%09lld", static_cast<long long>(t_ns / kNsPerS),
                              static_cast<long long>(t_ns % kNsPerS));
  out->append(buf, static_cast<size_t>(n));
}

Status AddSource(DriveMetadata* meta, const std::string& path, const std::string& role) {
  auto h = Sha256File(path);
  if (!h) return h.error();
  meta->sources.push_back(SourceFile{path, *h, role});
  return {};
}

void FinishImport(ImportResult* r, const LoadOptions& opt) {
  auto& d = r->drive;
  if (d.meta.imu_rate_hz <= 0 && d.imu.records.size() >= 2) {
    std::vector<TimeNs> t(d.imu.records.size());
    for (size_t i = 0; i < t.size(); ++i) t[i] = d.imu.records[i].t_ns;
    d.meta.imu_rate_hz = MedianRateHz(t);
  }
  if (d.meta.gnss_rate_hz <= 0 && d.gnss.size() >= 2) {
    std::vector<TimeNs> t(d.gnss.size());
    for (size_t i = 0; i < t.size(); ++i) t[i] = d.gnss[i].t_ns;
    d.meta.gnss_rate_hz = MedianRateHz(t);
  }
  FindGaps(d, opt, &r->report);
}

int64_t DaysFromCivil(int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const int64_t era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<int64_t>(doe) - 719468;
}

}  // namespace sinsid::io::internal
