#include "sinsid/noise/static_record.hpp"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>

namespace sinsid::noise {
namespace {

// Line reader over gzip or plain files (gzread passes non-gzip data through).
class LineReader {
 public:
  explicit LineReader(const std::string& path) : path_(path), f_(gzopen(path.c_str(), "rb")) {
    if (f_) gzbuffer(f_, 1 << 17);
  }
  ~LineReader() {
    if (f_) gzclose(f_);
  }
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;
  [[nodiscard]] bool ok() const { return f_ != nullptr; }
  /// Next line without the end-of-line; false at EOF. Lines longer than the
  /// buffer are an error (set *too_long).
  bool Next(std::string* line, bool* too_long) {
    *too_long = false;
    if (!gzgets(f_, buf_, sizeof(buf_))) return false;
    ++line_no_;
    size_t len = std::strlen(buf_);
    if (len == sizeof(buf_) - 1 && buf_[len - 1] != '\n' && !gzeof(f_)) *too_long = true;
    while (len > 0 && (buf_[len - 1] == '\n' || buf_[len - 1] == '\r')) --len;
    line->assign(buf_, len);
    return true;
  }
  [[nodiscard]] int64_t line_no() const { return line_no_; }
  [[nodiscard]] bool error() const {
    int err = 0;
    gzerror(f_, &err);
    return err != Z_OK && err != Z_STREAM_END;
  }

 private:
  std::string path_;
  gzFile f_;
  char buf_[4096];
  int64_t line_no_ = 0;
};

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t a = 0;
  for (;;) {
    const size_t b = s.find(sep, a);
    out.push_back(s.substr(a, b == std::string::npos ? std::string::npos : b - a));
    if (b == std::string::npos) break;
    a = b + 1;
  }
  for (auto& t : out) {
    while (!t.empty() && (t.front() == ' ' || t.front() == '\t')) t.erase(t.begin());
    while (!t.empty() && (t.back() == ' ' || t.back() == '\t')) t.pop_back();
  }
  return out;
}

bool ParseDouble(const char* s, const char** end, double* v) {
  errno = 0;
  char* e = nullptr;
  *v = std::strtod(s, &e);
  if (e == s || errno == ERANGE || !std::isfinite(*v)) return false;
  *end = e;
  return true;
}

}  // namespace

Expected<double> UnitToSi(const std::string& unit) {
  if (unit == "rad_per_s" || unit == "m_per_s2" || unit == "si") return 1.0;
  if (unit == "deg_per_s") return kDegToRad;
  if (unit == "deg_per_h") return kDegPerHToRadPerS;
  if (unit == "g") return kStandardGravity_mps2;
  if (unit == "ug") return kUgToMps2;
  if (unit == "mg") return 1e-3 * kStandardGravity_mps2;
  return Error{ErrorCode::kBadUsage, "", 0, "unit",
               "unknown unit '" + unit + "' (rad_per_s, deg_per_s, deg_per_h, m_per_s2, g, mg, ug)"};
}

Expected<StaticRecord> ReadRawF64(const std::string& path, double rate_hz, SensorKind kind, const std::string& axis,
                                  double to_si) {
  if (!(rate_hz > 0.0)) return Error{ErrorCode::kBadUsage, path, 0, "rate_hz", "a raw record needs --rate-hz > 0"};
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) return IoError(path, "cannot open");
  const std::streamoff bytes = f.tellg();
  if (bytes < 0) return IoError(path, "cannot determine the size");
  if (bytes % 8 != 0)
    return BadInput(path, 0, "size", "raw float64 file size " + std::to_string(bytes) + " is not a multiple of 8");
  f.seekg(0);
  StaticRecord r;
  r.source = path;
  r.rate_hz = rate_hz;
  StaticChannel c;
  c.name = std::string(ToString(kind)) + "_" + axis;
  c.kind = kind;
  c.axis = axis;
  c.y.resize(static_cast<size_t>(bytes / 8));
  static_assert(sizeof(double) == 8);
  if (!f.read(reinterpret_cast<char*>(c.y.data()), bytes)) return IoError(path, "read failed");
  // Little-endian host assumed (x86-64, aarch64-le); checked at compile time.
  static_assert(std::endian::native == std::endian::little, "raw f64 reader assumes a little-endian host");
  for (size_t i = 0; i < c.y.size(); ++i) {
    if (!std::isfinite(c.y[i])) return BadInput(path, static_cast<int64_t>(i), "value", "not a finite number (record index)");
    c.y[i] *= to_si;
  }
  r.channels.push_back(std::move(c));
  return r;
}

Expected<StaticRecord> ReadCsvRecord(const std::vector<std::string>& paths, double rate_hz, double gyro_to_si,
                                     double accel_to_si) {
  if (paths.empty()) return Error{ErrorCode::kBadUsage, "", 0, "input", "no CSV file given"};
  if (!(rate_hz > 0.0)) return Error{ErrorCode::kBadUsage, paths[0], 0, "rate_hz", "a CSV record needs --rate-hz > 0"};
  StaticRecord r;
  r.source = paths[0];
  r.rate_hz = rate_hz;
  std::vector<int> col_channel;  // column -> channel index or -1
  std::vector<std::string> header0;
  for (const std::string& path : paths) {
    LineReader lr(path);
    if (!lr.ok()) return IoError(path, "cannot open");
    std::string line;
    bool too_long = false;
    if (!lr.Next(&line, &too_long)) return BadInput(path, 1, "header", "empty file");
    const auto header = Split(line, ',');
    if (header0.empty()) {
      header0 = header;
      for (const std::string& h : header) {
        std::string lower(h);
        std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char ch) { return std::tolower(ch); });
        const size_t us = lower.rfind('_');
        const std::string pre = us == std::string::npos ? lower : lower.substr(0, us);
        const std::string ax = us == std::string::npos ? "" : lower.substr(us + 1);
        const bool axis_ok = ax == "x" || ax == "y" || ax == "z";
        if (axis_ok && (pre == "gyro" || pre == "acc" || pre == "accel")) {
          StaticChannel c;
          c.kind = pre == "gyro" ? SensorKind::kGyro : SensorKind::kAccel;
          c.axis = ax;
          c.name = std::string(ToString(c.kind)) + "_" + ax;
          col_channel.push_back(static_cast<int>(r.channels.size()));
          r.channels.push_back(std::move(c));
        } else {
          col_channel.push_back(-1);
          r.notes.push_back(path + ": column '" + h + "' ignored (not gyro_<x|y|z> / acc_<x|y|z>)");
        }
      }
      if (r.channels.empty())
        return BadInput(path, 1, "header", "no gyro_<axis> or acc_<axis> column in '" + line + "'");
    } else if (header != header0) {
      return BadInput(path, 1, "header", "header differs from that of " + paths[0]);
    }
    while (lr.Next(&line, &too_long)) {
      if (too_long) return BadInput(path, lr.line_no(), "", "line too long");
      if (line.empty()) continue;
      const char* s = line.c_str();
      for (size_t col = 0; col < col_channel.size(); ++col) {
        double v = 0.0;
        const char* e = nullptr;
        if (!ParseDouble(s, &e, &v))
          return BadInput(path, lr.line_no(), header0[col], "not a finite number");
        if (col_channel[col] >= 0) {
          auto& ch = r.channels[static_cast<size_t>(col_channel[col])];
          ch.y.push_back(v * (ch.kind == SensorKind::kGyro ? gyro_to_si : accel_to_si));
        }
        while (*e == ' ' || *e == '\t') ++e;
        if (col + 1 < col_channel.size()) {
          if (*e != ',') return BadInput(path, lr.line_no(), header0[col], "expected ',' after the value (too few columns?)");
          s = e + 1;
        } else if (*e != '\0') {
          return BadInput(path, lr.line_no(), header0[col], "unexpected text after the last column");
        }
      }
    }
    if (lr.error()) return IoError(path, "decompression/read error");
  }
  if (r.channels[0].y.size() < 2) return BadInput(paths[0], 0, "records", "fewer than 2 data rows");
  return r;
}

Expected<TriadSeries> ReadImuTkTriad(const std::string& path) {
  LineReader lr(path);
  if (!lr.ok()) return IoError(path, "cannot open");
  TriadSeries ts;
  ts.source = path;
  std::string line;
  bool too_long = false;
  static const char* kField[4] = {"t", "x", "y", "z"};
  while (lr.Next(&line, &too_long)) {
    if (too_long) return BadInput(path, lr.line_no(), "", "line too long");
    const char* s = line.c_str();
    while (*s == ' ' || *s == '\t') ++s;
    if (*s == '\0' || *s == '#' || *s == '%') continue;
    double v[4];
    for (int k = 0; k < 4; ++k) {
      const char* e = nullptr;
      if (!ParseDouble(s, &e, &v[k]))
        return BadInput(path, lr.line_no(), kField[k], "expected 4 numbers 't x y z'");
      s = e;
    }
    while (*s == ' ' || *s == '\t') ++s;
    if (*s != '\0') return BadInput(path, lr.line_no(), "", "more than 4 columns");
    if (!ts.t_s.empty() && !(v[0] > ts.t_s.back()))
      return BadInput(path, lr.line_no(), "t", "time not increasing");
    ts.t_s.push_back(v[0]);
    ts.xyz.emplace_back(v[1], v[2], v[3]);
  }
  if (lr.error()) return IoError(path, "decompression/read error");
  if (ts.t_s.size() < 2) return BadInput(path, 0, "records", "fewer than 2 samples");
  return ts;
}

std::vector<StaticInterval> DetectStaticIntervals(const std::vector<Vec3>& x, double threshold, int window) {
  std::vector<StaticInterval> out;
  if (window < 11) window = 11;
  if (window % 2 == 0) ++window;
  const size_t w = static_cast<size_t>(window), h = w / 2, n = x.size();
  if (n <= w) return out;
  // Running sums of the signal relative to the first sample (keeps the sums small).
  const Vec3 ref = x[0];
  Vec3 s1 = Vec3::Zero(), s2 = Vec3::Zero();
  for (size_t k = 0; k < w; ++k) {
    const Vec3 d = x[k] - ref;
    s1 += d;
    s2 += d.cwiseProduct(d);
  }
  const double inv_w = 1.0 / static_cast<double>(w), inv_w1 = 1.0 / static_cast<double>(w - 1);
  bool in = false;
  StaticInterval cur;
  for (size_t i = h; i + h < n; ++i) {
    if (i > h) {  // slide: add i+h, drop i-h-1
      const Vec3 a = x[i + h] - ref, b = x[i - h - 1] - ref;
      s1 += a - b;
      s2 += a.cwiseProduct(a) - b.cwiseProduct(b);
    }
    const Vec3 var = ((s2 - s1.cwiseProduct(s1) * inv_w) * inv_w1).cwiseMax(0.0);  // unbiased window variance
    const bool st = var.norm() < threshold;
    if (st && !in) {
      cur.begin = i;
      in = true;
    } else if (!st && in) {
      cur.end = i;
      out.push_back(cur);
      in = false;
    }
  }
  if (in) {
    cur.end = n - h;
    out.push_back(cur);
  }
  return out;
}

size_t InitialIntervalSize(const std::vector<double>& t_s, double duration_s) {
  if (t_s.empty()) return 0;
  const double t_end = t_s[0] + duration_s;
  if (t_end >= t_s.back()) return t_s.size();
  // First sample at or after t_end, then the nearer of it and its predecessor (ties: the later one).
  const size_t i1 = static_cast<size_t>(std::lower_bound(t_s.begin(), t_s.end(), t_end) - t_s.begin());
  const size_t idx = (i1 > 0 && t_end - t_s[i1 - 1] < t_s[i1] - t_end) ? i1 - 1 : i1;
  return idx + 1;
}

double InitialVarianceNorm(const std::vector<Vec3>& x, const std::vector<double>& t_s, double duration_s) {
  if (x.empty() || t_s.size() != x.size()) return 0.0;
  const size_t n = InitialIntervalSize(t_s, duration_s);
  if (n < 2) return 0.0;
  Vec3 mean = Vec3::Zero();
  for (size_t k = 0; k < n; ++k) mean += x[k];
  mean /= static_cast<double>(n);
  Vec3 var = Vec3::Zero();
  for (size_t k = 0; k < n; ++k) var += (x[k] - mean).cwiseProduct(x[k] - mean);
  return (var / static_cast<double>(n - 1)).norm();
}

Expected<StaticRecord> StaticRecordFromDrive(const io::Drive& drive, const std::string& name,
                                             const DriveStaticOptions& opt) {
  const auto& rec = drive.imu.records;
  if (rec.size() < 16) return BadInput(name, 0, "imu", "drive has fewer than 16 IMU records");
  const size_t n = rec.size();
  std::vector<double> t_s(n);
  std::vector<Vec3> acc(n), gyr(n);
  const bool dv = drive.imu.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  const bool dth = drive.imu.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  for (size_t k = 0; k < n; ++k) {
    t_s[k] = NsToS(rec[k].t_ns - rec[0].t_ns);
    // Increments over (t_prev, t] -> mean rate over the interval.
    const double dt = k > 0 ? NsToS(rec[k].t_ns - rec[k - 1].t_ns) : (n > 1 ? NsToS(rec[1].t_ns - rec[0].t_ns) : 1.0);
    if (!(dt > 0.0)) return BadInput(name, static_cast<int64_t>(k), "t_ns", "IMU time not increasing");
    acc[k] = Vec3(rec[k].accel[0], rec[k].accel[1], rec[k].accel[2]) / (dv ? dt : 1.0);
    gyr[k] = Vec3(rec[k].gyro[0], rec[k].gyro[1], rec[k].gyro[2]) / (dth ? dt : 1.0);
  }
  const double rate_hz = (n - 1) / (t_s.back() - t_s.front());
  const double th = opt.threshold_mps2_sq > 0.0 ? opt.threshold_mps2_sq
                                                : opt.threshold_multiplier * InitialVarianceNorm(acc, t_s, opt.init_duration_s);
  const auto iv = DetectStaticIntervals(acc, th, opt.window);
  if (iv.empty()) return BadInput(name, 0, "imu", "no static interval found (threshold " + std::to_string(th) + " (m/s^2)^2)");
  const StaticInterval best = *std::max_element(iv.begin(), iv.end(), [](auto& a, auto& b) { return a.size() < b.size(); });
  const double dur = static_cast<double>(best.size()) / rate_hz;
  if (dur < opt.min_duration_s)
    return BadInput(name, 0, "imu", "longest static interval is " + std::to_string(dur) + " s, below the minimum " +
                                        std::to_string(opt.min_duration_s) + " s");
  StaticRecord r;
  r.source = name;
  r.rate_hz = rate_hz;
  static const char* kAx[3] = {"x", "y", "z"};
  for (int kind = 0; kind < 2; ++kind) {
    for (int a = 0; a < 3; ++a) {
      StaticChannel c;
      c.kind = kind == 0 ? SensorKind::kGyro : SensorKind::kAccel;
      c.axis = kAx[a];
      c.name = std::string(ToString(c.kind)) + "_" + kAx[a];
      for (size_t k = best.begin; k < best.end; ++k) c.y.push_back(kind == 0 ? gyr[k][a] : acc[k][a]);
      r.channels.push_back(std::move(c));
    }
  }
  r.notes.push_back("static phase of the drive: samples [" + std::to_string(best.begin) + ", " + std::to_string(best.end) +
                    ") = " + std::to_string(t_s[best.begin]) + " .. " + std::to_string(t_s[best.end - 1]) +
                    " s after the first record, the longest of " + std::to_string(iv.size()) +
                    " static intervals (accelerometer window variance < " + std::to_string(th) + " (m/s^2)^2)");
  r.notes.push_back("sensor axes s as stored in the drive (not rotated to the body frame)");
  return r;
}

}  // namespace sinsid::noise
