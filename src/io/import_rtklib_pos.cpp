// RTKLIB solution files (.pos, "llh" output, lat/lon in degrees):
//   % header lines; the last one names the columns, e.g.
//   %  GPST  latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m)
//      sdne(m) sdeu(m) sdun(m) age(s) ratio [vn(m/s) ve(m/s) vu(m/s) sdvn sdve
//      sdvu sdvne sdveu sdvun]
//   data: the time takes two fields, "yyyy/mm/dd hh:mm:ss.sss" or "week tow".
// Columns are found by their header names, so the variant without velocity
// columns (and other column subsets) reads the same way. Velocity is N, E, U.
#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include "io/text_parse.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace internal {
namespace {

enum Col { kLat, kLon, kHeight, kQ, kNs, kSdn, kSde, kSdu, kVn, kVe, kVu, kSdvn, kSdve, kSdvu, kNumCols };
constexpr const char* kColHeader[kNumCols] = {"latitude(deg)", "longitude(deg)", "height(m)", "Q",  "ns",
                                              "sdn(m)",        "sde(m)",         "sdu(m)",    "vn(m/s)", "ve(m/s)",
                                              "vu(m/s)",       "sdvn",           "sdve",      "sdvu"};

/// Parses "yyyy/mm/dd" "hh:mm:ss.sss" (GPST) to ns since the GPS epoch.
Status ParseDateTime(std::string_view date, std::string_view time, const std::string& file, int64_t line,
                     TimeNs* t_ns) {
  std::string_view d[4], h[4];
  if (SplitFields(date, '/', d, 4) != 3 || SplitFields(time, ':', h, 4) != 3) {
    return BadInput(file, line, "time", "expected 'yyyy/mm/dd hh:mm:ss.sss', got '" +
                                            std::string(date.substr(0, 12)) + " " + std::string(time.substr(0, 16)) + "'");
  }
  int64_t y = 0, mo = 0, dd = 0, hh = 0, mm = 0;
  double ss = 0;
  if (ParseInt64(d[0], &y) != NumStatus::kOk || ParseInt64(d[1], &mo) != NumStatus::kOk ||
      ParseInt64(d[2], &dd) != NumStatus::kOk || ParseInt64(h[0], &hh) != NumStatus::kOk ||
      ParseInt64(h[1], &mm) != NumStatus::kOk || ParseDouble(h[2], &ss) != NumStatus::kOk || y < 1980 ||
      y > 2200 || mo < 1 || mo > 12 || dd < 1 || dd > 31 || hh < 0 || hh > 23 || mm < 0 || mm > 59 || ss < 0 ||
      ss >= 61) {
    return BadInput(file, line, "time", "invalid date/time '" + std::string(date.substr(0, 12)) + " " +
                                            std::string(time.substr(0, 16)) + "'");
  }
  const int64_t days = DaysFromCivil(y, static_cast<unsigned>(mo), static_cast<unsigned>(dd)) -
                       DaysFromCivil(1980, 1, 6);
  *t_ns = ((days * 86400 + hh * 3600 + mm * 60) * kNsPerS) + SToNs(ss);
  if (*t_ns < 0) return BadInput(file, line, "time", "before the GPS epoch 1980-01-06");
  return {};
}

Status ParseWeekTow(std::string_view week, std::string_view tow, const std::string& file, int64_t line,
                    TimeNs* t_ns) {
  int64_t w = 0;
  double s = 0;
  if (ParseInt64(week, &w) != NumStatus::kOk || w < 0 || w > 10000) {
    return BadInput(file, line, "time", "invalid GPS week '" + std::string(week.substr(0, 12)) + "'");
  }
  if (const NumStatus st = ParseDouble(tow, &s); st != NumStatus::kOk || s < 0 || s >= kSecondsPerWeek) {
    return st != NumStatus::kOk ? NumberError(file, line, "time", tow, st)
                                : BadInput(file, line, "time", "time of week out of range");
  }
  *t_ns = w * kSecondsPerWeek * kNsPerS + SToNs(s);
  return {};
}

}  // namespace

Status ParseRtklibPos(std::string_view text, const std::string& file, const LoadOptions& opt,
                      LoadReport* report, std::vector<GnssEpoch>* gnss) {
  LineCursor cur(text);
  std::string_view line;
  // Header: the last '%' line before the data naming the columns.
  std::array<int, kNumCols> idx;  // data field index of each column, -1: absent
  idx.fill(-1);
  size_t n_fields = 0;            // data fields per line
  std::vector<std::string> names; // field names for errors, per data field
  bool have_header = false, any_line = false;
  GnssEpochChecker checker(opt);
  std::vector<std::string_view> f(80);  // > 64 header columns + 1
  std::vector<const char*> cnames;
  size_t n_accepted = 0;
  while (cur.Next(&line)) {
    const int64_t ln = cur.line_no();
    if (IsBlank(line)) continue;
    any_line = true;
    if (Trim(line).front() == '%') {
      std::string_view body = Trim(line);
      body.remove_prefix(1);
      std::string_view h[64];
      const size_t nh = SplitFields(body, kWhitespace, h, 64);
      if (nh < 4 || nh > 64 || (h[0] != "GPST" && h[0] != "UTC" && h[0] != "JST")) continue;  // not the column line
      if (h[0] != "GPST") {
        return BadInput(file, ln, "time", "time system " + std::string(h[0]) +
                                              " not supported: output the solution in GPST");
      }
      if (h[1].rfind("x-ecef", 0) == 0 || h[1].rfind("e-baseline", 0) == 0) {
        return BadInput(file, ln, std::string(h[1]), "ECEF/ENU solutions not supported: output lat/lon/height");
      }
      if (h[1] != "latitude(deg)") {
        return BadInput(file, ln, std::string(h[1]),
                        "expected column 'latitude(deg)' (lat/lon in degrees, not d'\")");
      }
      idx.fill(-1);
      names.assign(nh + 1, "");
      names[0] = "time";
      names[1] = "time";
      for (size_t i = 1; i < nh; ++i) {
        std::string hn(h[i]);
        const size_t p = hn.find('(');
        names[i + 1] = p == std::string::npos ? hn : hn.substr(0, p);
        for (int c = 0; c < kNumCols; ++c) {
          if (h[i] == kColHeader[c]) idx[static_cast<size_t>(c)] = static_cast<int>(i + 1);
        }
      }
      for (int c : {kLat, kLon, kHeight, kQ}) {
        if (idx[static_cast<size_t>(c)] < 0) {
          return BadInput(file, ln, kColHeader[c], "missing column in the header line");
        }
      }
      n_fields = nh + 1;
      cnames.clear();
      for (const auto& s : names) cnames.push_back(s.c_str());
      have_header = true;
      continue;
    }
    if (!have_header) {
      return BadInput(file, ln, "header",
                      "missing header: expected a '%  GPST  latitude(deg) longitude(deg) height(m) Q ...' line "
                      "before the data");
    }
    const size_t n = SplitFields(line, kWhitespace, f.data(), f.size());
    Status s;
    GnssEpoch g;
    bool drop = false;
    if (n != n_fields) {
      s = ColumnCountError(file, ln, n, n_fields, cnames.data(), cur.unterminated());
    } else {
      s = f[0].find('/') != std::string_view::npos ? ParseDateTime(f[0], f[1], file, ln, &g.t_ns)
                                                    : ParseWeekTow(f[0], f[1], file, ln, &g.t_ns);
    }
    double v[kNumCols] = {};
    for (int c = 0; s && c < kNumCols; ++c) {
      const int i = idx[static_cast<size_t>(c)];
      v[c] = -1.0;
      if (i < 0) continue;
      const NumStatus st = ParseDouble(f[static_cast<size_t>(i)], &v[c]);
      if (st != NumStatus::kOk) s = NumberError(file, ln, names[static_cast<size_t>(i)], f[static_cast<size_t>(i)], st);
    }
    if (s) {
      const double q = v[kQ];
      if (q != std::floor(q) || q < 0 || q > 6) {
        s = BadInput(file, ln, "Q", "solution quality must be an integer 0..6");
      } else if (q == 0) {
        drop = true;  // no solution
      } else {
        g.fix = static_cast<GnssFix>(static_cast<int>(q));
      }
      if (s && idx[kNs] >= 0) {
        if (v[kNs] != std::floor(v[kNs]) || v[kNs] < 0 || v[kNs] > 255) {
          s = BadInput(file, ln, "ns", "number of satellites must be an integer 0..255");
        } else {
          g.num_sats = static_cast<uint8_t>(v[kNs]);
        }
      }
    }
    if (s && drop) {
      ++report->gnss_epochs_dropped_unavailable;
      continue;
    }
    if (s) {
      g.lat_rad = v[kLat] * kDegToRad;
      g.lon_rad = v[kLon] * kDegToRad;
      g.h_m = v[kHeight] + opt.geoid_offset_m;  // h = H + N
      if (idx[kSdn] >= 0 && idx[kSde] >= 0 && idx[kSdu] >= 0) g.sigma_pos_enu_m = Vec3(v[kSde], v[kSdn], v[kSdu]);
      if (idx[kVn] >= 0 && idx[kVe] >= 0 && idx[kVu] >= 0) {
        g.has_velocity = true;
        g.v_enu_mps = Vec3(v[kVe], v[kVn], v[kVu]);  // NEU -> ENU
        if (idx[kSdvn] >= 0 && idx[kSdve] >= 0 && idx[kSdvu] >= 0) {
          g.sigma_vel_enu_mps = Vec3(v[kSdve], v[kSdvn], v[kSdvu]);
        }
      }
      s = checker.Check(g, file, ln);
    }
    if (!s) {
      if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
      continue;
    }
    checker.Accept(g);
    gnss->push_back(g);
    ++n_accepted;
  }
  if (!any_line) return BadInput(file, 0, "", "empty file");
  if (!have_header) return BadInput(file, 0, "header", "missing header: no column line");
  if (n_accepted == 0 && report->gnss_epochs_dropped_unavailable == 0) {
    return BadInput(file, 0, "", "no valid solution epochs");
  }
  return {};
}

}  // namespace internal

Expected<ImportResult> ImportRtklibPos(const std::string& pos_file, const LoadOptions& opt) {
  ImportResult r;
  auto& m = r.drive.meta;
  auto text = internal::ReadFileBytes(pos_file);
  if (!text) return text.error();
  if (Status s = internal::ParseRtklibPos(*text, pos_file, opt, &r.report, &r.drive.gnss); !s) return s.error();
  if (r.drive.gnss.empty()) return BadInput(pos_file, 0, "", "no epoch with a solution (all Q = 0)");
  if (Status s = internal::AddSource(&m, pos_file, "gnss"); !s) return s.error();
  m.importer = "rtklib-pos";
  m.time_base = "gpst";
  const size_t slash = pos_file.find_last_of('/');
  m.name = slash == std::string::npos ? pos_file : pos_file.substr(slash + 1);
  char buf[160];
  std::snprintf(buf, sizeof(buf),
                "rtklib-pos: heights taken as above MSL and converted h = H + geoid_offset_m (%.3f m); time "
                "GPST, t = GPS seconds since 1980-01-06",
                opt.geoid_offset_m);
  r.report.notes.emplace_back(buf);
  internal::FinishImport(&r, opt);
  return r;
}

}  // namespace sinsid::io
