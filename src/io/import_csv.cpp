// Generic delimited text described by a JSON mapping
// (schemas/csv-mapping.schema.json; examples in datasets/mappings/).
//
// A mapping is one object (one data file = one stream) or an array of them
// (one data file per element, in the order of the inputs). Keys of a stream:
//   "name"            string, optional (drive name)
//   "comment"         any, ignored (documentation)
//   "delimiter"       one character, or "whitespace" (runs of blanks); default ","
//   "skip_lines"      lines skipped before the header/data; default 0
//   "header"          true: the next line holds column names; default false
//   "comment_prefix"  lines starting with it are ignored; default none
//   "columns"         exact number of fields per record (optional; without it
//                     a record needs at least the highest mapped column)
//   "time": {"column": C, "unit": "s"|"ms"|"us"|"ns", "base": "boot"|"gpst"|...,
//            "tag": "auto" | "FILE"}   -- RTKLIB .tag time mapping of a
//            millisecond counter ("auto": DATA.tag; a relative FILE is taken
//            beside the data file); with a tag the time base is "gpst".
//   "imu":  {"gyro":  {"columns": [Cx, Cy, Cz], "unit": U, ...},
//            "accel": {"columns": [...], "unit": U, ...}}   (either or both;
//            two streams with one triad each are merged on equal time stamps)
//            gyro units: rad/s deg/s deg/h mrad/s (rates), rad deg (increments),
//            count; accel units: m/s^2 g mg ug (specific force), m/s
//            (increment), count. "count" needs "scale" (SI per count) and
//            takes "signal": "rate"|"increment" (default rate). "offset"
//            (number or 3 numbers, file units) is subtracted first.
//   "gnss": {"lat": C, "lon": C, "height": C, "angle_unit": "deg"|"rad",
//            "height_reference": "ellipsoid"|"msl" (msl: h = H + geoid_offset_m),
//            "frame": "ned"|"enu"|"neu" (order of the three-column groups below),
//            "velocity": [C,C,C] (m/s), "sigma_pos": [C,C,C] (m),
//            "sigma_vel": [C,C,C] (m/s)}
//   "mounting": exactly one of {"axes": ["-y","-x","-z"]} (body axis k = the
//            signed sensor axis; must be a proper rotation),
//            {"rpy_deg": [r, p, y]} (R_b_s = Rz(y) Ry(p) Rx(r)) or
//            {"q_b_s_wxyz": [w, x, y, z]}. Sets DriveMetadata::q_b_s; the data
//            stay in sensor axes.
//   "preset": "navigation"|"tactical"|"mems" (IMU streams): the unit's grade,
//            stored as DriveMetadata::imu_preset; replay and identify use it
//            when neither the config nor --preset names one.
// A column C is a 0-based index or, with "header": true, a header name.
// Exactly one of "imu" / "gnss" per stream.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "io/text_parse.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {
namespace internal {
namespace {

using nlohmann::json;

/// Columns addressable by a mapping (fields beyond are counted, not stored).
constexpr int64_t kMaxCsvColumns = 1024;

struct MapCtx {
  std::string file;
  std::string prefix;  ///< key path prefix ("[1]." for array elements)
  Error Bad(const std::string& key, const std::string& msg) const {
    return Error{ErrorCode::kBadUsage, file, 0, prefix + key, msg};
  }
};

Status CheckKeys(const json& j, const MapCtx& c, const std::string& where, std::initializer_list<const char*> allowed) {
  if (!j.is_object()) return c.Bad(where, "expected an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = it.key() == "comment";
    for (const char* a : allowed) ok = ok || it.key() == a;
    if (!ok) return c.Bad(where.empty() ? it.key() : where + "." + it.key(), "unknown key");
  }
  return {};
}

Status ParseColumn(const json& j, const MapCtx& c, const std::string& key, bool header, CsvColumn* col) {
  if (j.is_number_integer() && j.get<int64_t>() >= 0 && j.get<int64_t>() < kMaxCsvColumns) {
    col->index = static_cast<int>(j.get<int64_t>());
    return {};
  }
  if (j.is_string() && !j.get<std::string>().empty()) {
    if (!header) return c.Bad(key, "column given by name needs \"header\": true");
    col->name = j.get<std::string>();
    return {};
  }
  return c.Bad(key, "expected a 0-based column index (< " + std::to_string(kMaxCsvColumns) + ") or a header name");
}

Status ParseColumns3(const json& j, const MapCtx& c, const std::string& key, bool header, CsvColumn* cols) {
  if (!j.is_array() || j.size() != 3) return c.Bad(key, "expected 3 columns");
  for (size_t k = 0; k < 3; ++k) {
    if (Status s = ParseColumn(j[k], c, key + "[" + std::to_string(k) + "]", header, &cols[k]); !s) return s;
  }
  return {};
}

Status ParseTriad(const json& j, const MapCtx& c, const std::string& key, bool header, bool gyro, CsvTriad* t) {
  if (Status s = CheckKeys(j, c, key, {"columns", "unit", "scale", "offset", "signal"}); !s) return s;
  if (!j.contains("columns")) return c.Bad(key + ".columns", "missing");
  if (Status s = ParseColumns3(j["columns"], c, key + ".columns", header, t->col); !s) return s;
  if (!j.contains("unit") || !j["unit"].is_string()) return c.Bad(key + ".unit", "missing unit");
  const std::string u = j["unit"].get<std::string>();
  struct U {
    const char* name;
    double scale;
    bool increment;
  };
  static const U kGyro[] = {{"rad/s", 1.0, false},  {"deg/s", kDegToRad, false}, {"deg/h", kDegPerHToRadPerS, false},
                            {"mrad/s", 1e-3, false}, {"rad", 1.0, true},          {"deg", kDegToRad, true}};
  static const U kAccel[] = {{"m/s^2", 1.0, false},
                             {"g", kStandardGravity_mps2, false},
                             {"mg", 1e-3 * kStandardGravity_mps2, false},
                             {"ug", 1e-6 * kStandardGravity_mps2, false},
                             {"m/s", 1.0, true}};
  bool found = false;
  if (u == "count") {
    if (!j.contains("scale") || !j["scale"].is_number() || !(j["scale"].get<double>() != 0.0) ||
        !std::isfinite(j["scale"].get<double>())) {
      return c.Bad(key + ".scale", "unit \"count\" needs a non-zero \"scale\" (SI units per count)");
    }
    t->scale = j["scale"].get<double>();
    t->increment = false;
    if (j.contains("signal")) {
      const auto& s = j["signal"];
      if (s == "increment") {
        t->increment = true;
      } else if (s != "rate") {
        return c.Bad(key + ".signal", "expected \"rate\" or \"increment\"");
      }
    }
    found = true;
  } else {
    if (j.contains("scale")) return c.Bad(key + ".scale", "only with unit \"count\"");
    if (j.contains("signal")) return c.Bad(key + ".signal", "only with unit \"count\" (the unit says it)");
    for (const U& x : gyro ? std::span<const U>(kGyro) : std::span<const U>(kAccel)) {
      if (u == x.name) {
        t->scale = x.scale;
        t->increment = x.increment;
        found = true;
      }
    }
  }
  if (!found) {
    return c.Bad(key + ".unit", "unknown unit '" + u + "' (gyro: rad/s deg/s deg/h mrad/s rad deg count; accel: "
                                                       "m/s^2 g mg ug m/s count)");
  }
  if (j.contains("offset")) {
    const auto& o = j["offset"];
    if (!o.is_number()) return c.Bad(key + ".offset", "expected a number (file units)");
    t->offset = o.get<double>();
  }
  t->present = true;
  return {};
}

Status ParseMounting(const json& j, const MapCtx& c, CsvMapping* m) {
  if (Status s = CheckKeys(j, c, "mounting", {"axes", "rpy_deg", "q_b_s_wxyz"}); !s) return s;
  int n = 0;
  for (const char* k : {"axes", "rpy_deg", "q_b_s_wxyz"}) n += j.contains(k) ? 1 : 0;
  if (n != 1) return c.Bad("mounting", "give exactly one of axes, rpy_deg, q_b_s_wxyz");
  Mat3 R_b_s = Mat3::Zero();
  if (j.contains("axes")) {
    const auto& a = j["axes"];
    if (!a.is_array() || a.size() != 3) return c.Bad("mounting.axes", "expected 3 signed axes like [\"x\",\"-z\",\"y\"]");
    for (size_t k = 0; k < 3; ++k) {
      const std::string s = a[k].is_string() ? a[k].get<std::string>() : "";
      const bool neg = !s.empty() && s[0] == '-';
      const std::string ax = (neg || (!s.empty() && s[0] == '+')) ? s.substr(1) : s;
      if (ax != "x" && ax != "y" && ax != "z") return c.Bad("mounting.axes", "bad axis '" + s + "'");
      R_b_s(static_cast<Eigen::Index>(k), ax[0] - 'x') = neg ? -1.0 : 1.0;
    }
    if (!(R_b_s * R_b_s.transpose()).isIdentity(1e-12) || R_b_s.determinant() < 0) {
      return c.Bad("mounting.axes", "not a proper rotation (repeated axis or a reflection)");
    }
    m->q_b_s = Quat(R_b_s);
  } else if (j.contains("rpy_deg")) {
    const auto& a = j["rpy_deg"];
    if (!a.is_array() || a.size() != 3 || !a[0].is_number() || !a[1].is_number() || !a[2].is_number()) {
      return c.Bad("mounting.rpy_deg", "expected [roll, pitch, yaw] in degrees");
    }
    const double r = a[0].get<double>() * kDegToRad, p = a[1].get<double>() * kDegToRad,
                 y = a[2].get<double>() * kDegToRad;
    // R_b_s = Rz(yaw) * Ry(pitch) * Rx(roll)
    R_b_s = (Eigen::AngleAxisd(y, Vec3::UnitZ()) * Eigen::AngleAxisd(p, Vec3::UnitY()) *
             Eigen::AngleAxisd(r, Vec3::UnitX()))
                .toRotationMatrix();
    m->q_b_s = Quat(R_b_s);
  } else {
    const auto& a = j["q_b_s_wxyz"];
    if (!a.is_array() || a.size() != 4) return c.Bad("mounting.q_b_s_wxyz", "expected [w, x, y, z]");
    double q[4];
    for (size_t k = 0; k < 4; ++k) {
      if (!a[k].is_number()) return c.Bad("mounting.q_b_s_wxyz", "expected numbers");
      q[k] = a[k].get<double>();
    }
    Quat qq(q[0], q[1], q[2], q[3]);
    if (!std::isfinite(qq.norm()) || std::abs(qq.norm() - 1.0) > 1e-6) {
      return c.Bad("mounting.q_b_s_wxyz", "not a unit quaternion");
    }
    m->q_b_s = qq.normalized();
  }
  m->q_b_s.normalize();
  m->has_mounting = true;
  return {};
}

Status ParseStream(const json& j, const MapCtx& c, CsvMapping* m) {
  if (Status s = CheckKeys(j, c, "", {"name", "delimiter", "skip_lines", "header", "comment_prefix", "columns", "time",
                                       "imu", "gnss", "mounting", "preset"});
      !s) {
    return s;
  }
  if (j.contains("name")) {
    if (!j["name"].is_string()) return c.Bad("name", "expected a string");
    m->name = j["name"].get<std::string>();
  }
  if (j.contains("preset")) {
    // The names are the replay's (replay/preset.hpp); the importing tool and
    // the replay check them. Here: a plain lower-case word, on an IMU stream.
    const auto& p = j["preset"];
    if (!p.is_string() || p.get<std::string>().empty() ||
        !std::all_of(p.get_ref<const std::string&>().begin(), p.get_ref<const std::string&>().end(),
                     [](char ch) { return (ch >= 'a' && ch <= 'z') || ch == '_'; })) {
      return c.Bad("preset", "expected a preset name: navigation, tactical or mems");
    }
    if (!j.contains("imu")) return c.Bad("preset", "only an IMU stream names a preset");
    m->preset = p.get<std::string>();
  }
  if (j.contains("delimiter")) {
    const auto& d = j["delimiter"];
    if (!d.is_string()) return c.Bad("delimiter", "expected a string");
    const std::string ds = d.get<std::string>();
    if (ds == "whitespace") {
      m->delimiter = kWhitespace;
    } else if (ds.size() == 1 && ds[0] != '\n' && ds[0] != '\r' && ds[0] != '\0') {
      m->delimiter = ds[0];
    } else {
      return c.Bad("delimiter", "expected one character or \"whitespace\"");
    }
  }
  if (j.contains("skip_lines")) {
    if (!j["skip_lines"].is_number_integer() || j["skip_lines"].get<int64_t>() < 0 ||
        j["skip_lines"].get<int64_t>() > 1000000) {
      return c.Bad("skip_lines", "expected a non-negative integer");
    }
    m->skip_lines = static_cast<int>(j["skip_lines"].get<int64_t>());
  }
  if (j.contains("header")) {
    if (!j["header"].is_boolean()) return c.Bad("header", "expected true or false");
    m->header = j["header"].get<bool>();
  }
  if (j.contains("comment_prefix")) {
    if (!j["comment_prefix"].is_string() || j["comment_prefix"].get<std::string>().empty()) {
      return c.Bad("comment_prefix", "expected a non-empty string");
    }
    m->comment_prefix = j["comment_prefix"].get<std::string>();
  }
  if (j.contains("columns")) {
    if (!j["columns"].is_number_integer() || j["columns"].get<int64_t>() < 1 || j["columns"].get<int64_t>() > 1000) {
      return c.Bad("columns", "expected the number of fields per record (1..1000)");
    }
    m->exact_columns = static_cast<int>(j["columns"].get<int64_t>());
  }
  // time
  if (!j.contains("time")) return c.Bad("time", "missing");
  const auto& t = j["time"];
  if (Status s = CheckKeys(t, c, "time", {"column", "unit", "base", "tag"}); !s) return s;
  if (!t.contains("column")) return c.Bad("time.column", "missing");
  if (Status s = ParseColumn(t["column"], c, "time.column", m->header, &m->time); !s) return s;
  if (!t.contains("unit") || !t["unit"].is_string()) return c.Bad("time.unit", "missing unit (s, ms, us, ns)");
  const std::string tu = t["unit"].get<std::string>();
  if (tu == "s") {
    m->time_scale_ns = 1e9;
  } else if (tu == "ms") {
    m->time_scale_ns = 1e6;
  } else if (tu == "us") {
    m->time_scale_ns = 1e3;
  } else if (tu == "ns") {
    m->time_scale_ns = 1.0;
  } else {
    return c.Bad("time.unit", "unknown unit '" + tu + "' (s, ms, us, ns)");
  }
  if (t.contains("base")) {
    if (!t["base"].is_string() || t["base"].get<std::string>().empty()) return c.Bad("time.base", "expected a string");
    m->time_base = t["base"].get<std::string>();
  }
  if (t.contains("tag")) {
    if (!t["tag"].is_string() || t["tag"].get<std::string>().empty()) {
      return c.Bad("time.tag", "expected \"auto\" or a file name");
    }
    m->use_tag = true;
    const std::string tag = t["tag"].get<std::string>();
    if (tag != "auto") m->tag_path = tag;
    m->time_base = "gpst";
  }
  // channels
  if (j.contains("imu") == j.contains("gnss")) return c.Bad("imu", "give exactly one of \"imu\" and \"gnss\"");
  if (j.contains("imu")) {
    m->is_imu = true;
    const auto& im = j["imu"];
    if (Status s = CheckKeys(im, c, "imu", {"gyro", "accel"}); !s) return s;
    if (im.contains("gyro")) {
      if (Status s = ParseTriad(im["gyro"], c, "imu.gyro", m->header, true, &m->gyro); !s) return s;
    }
    if (im.contains("accel")) {
      if (Status s = ParseTriad(im["accel"], c, "imu.accel", m->header, false, &m->accel); !s) return s;
    }
    if (!m->gyro.present && !m->accel.present) return c.Bad("imu", "needs \"gyro\" and/or \"accel\"");
  } else {
    const auto& g = j["gnss"];
    if (Status s = CheckKeys(g, c, "gnss", {"lat", "lon", "height", "angle_unit", "height_reference", "frame",
                                            "velocity", "sigma_pos", "sigma_vel"});
        !s) {
      return s;
    }
    for (const char* k : {"lat", "lon", "height"}) {
      if (!g.contains(k)) return c.Bad(std::string("gnss.") + k, "missing");
    }
    if (Status s = ParseColumn(g["lat"], c, "gnss.lat", m->header, &m->lat); !s) return s;
    if (Status s = ParseColumn(g["lon"], c, "gnss.lon", m->header, &m->lon); !s) return s;
    if (Status s = ParseColumn(g["height"], c, "gnss.height", m->header, &m->height); !s) return s;
    if (g.contains("angle_unit")) {
      if (g["angle_unit"] == "deg") {
        m->angle_scale = kDegToRad;
      } else if (g["angle_unit"] == "rad") {
        m->angle_scale = 1.0;
      } else {
        return c.Bad("gnss.angle_unit", "unknown unit (deg, rad)");
      }
    }
    if (g.contains("height_reference")) {
      if (g["height_reference"] == "msl") {
        m->height_msl = true;
      } else if (g["height_reference"] != "ellipsoid") {
        return c.Bad("gnss.height_reference", "expected \"ellipsoid\" or \"msl\"");
      }
    }
    if (g.contains("frame")) {
      if (!g["frame"].is_string()) return c.Bad("gnss.frame", "expected ned, enu or neu");
      m->frame = g["frame"].get<std::string>();
      if (m->frame != "ned" && m->frame != "enu" && m->frame != "neu") {
        return c.Bad("gnss.frame", "expected ned, enu or neu");
      }
    }
    struct G {
      const char* key;
      CsvTriad* t;
    };
    for (const G& x : {G{"velocity", &m->vel}, G{"sigma_pos", &m->sigma_pos}, G{"sigma_vel", &m->sigma_vel}}) {
      if (!g.contains(x.key)) continue;
      if (Status s = ParseColumns3(g[x.key], c, std::string("gnss.") + x.key, m->header, x.t->col); !s) return s;
      x.t->present = true;
    }
  }
  if (j.contains("mounting")) {
    if (!m->is_imu) return c.Bad("mounting", "only for an IMU stream");
    if (Status s = ParseMounting(j["mounting"], c, m); !s) return s;
  }
  return {};
}

/// ENU vector from three values given in `frame` order.
Vec3 ToEnu(const std::string& frame, const double* v, bool sigma) {
  if (frame == "ned") return Vec3(v[1], v[0], sigma ? v[2] : -v[2]);
  if (frame == "neu") return Vec3(v[1], v[0], v[2]);
  return Vec3(v[0], v[1], v[2]);
}

}  // namespace

Expected<std::vector<CsvMapping>> ParseCsvMapping(std::string_view json_text, const std::string& file) {
  json j = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Error{ErrorCode::kBadUsage, file, 0, "", "not valid JSON"};
  std::vector<CsvMapping> out;
  if (j.is_array()) {
    if (j.empty()) return Error{ErrorCode::kBadUsage, file, 0, "", "empty mapping array"};
    for (size_t i = 0; i < j.size(); ++i) {
      CsvMapping m;
      MapCtx c{file, "[" + std::to_string(i) + "]."};
      m.where = file + "[" + std::to_string(i) + "]";
      if (Status s = ParseStream(j[i], c, &m); !s) return s.error();
      out.push_back(std::move(m));
    }
  } else {
    CsvMapping m;
    MapCtx c{file, ""};
    m.where = file;
    if (Status s = ParseStream(j, c, &m); !s) return s.error();
    out.push_back(std::move(m));
  }
  return out;
}

Expected<TimeTag> ParseTimeTag(std::string_view bytes, const std::string& file) {
  // stream.c (RTKLIB demo5): 64-byte header = 60 ASCII bytes + u32 tick_f,
  // then u32 time (gtime_t.time, GPST, Unix-style epoch), f64 sec.
  constexpr size_t kHead = 60 + 4 + 4 + 8;
  if (bytes.size() < kHead) {
    return BadInput(file, 0, "header", "truncated time-tag file: " + std::to_string(bytes.size()) + " bytes, header needs " +
                                           std::to_string(kHead));
  }
  static constexpr char kMagic[] = "TIMETAG RTKLIB";
  if (bytes.substr(0, sizeof(kMagic) - 1) != kMagic) {
    return BadInput(file, 0, "header", "not an RTKLIB time-tag file (header does not start with 'TIMETAG RTKLIB')");
  }
  TimeTag t;
  const size_t hl = bytes.substr(0, 60).find('\0');
  t.header = std::string(bytes.substr(0, std::min<size_t>(hl, 60)));
  uint32_t time_s = 0;
  double frac_s = 0;
  std::memcpy(&t.tick_f, bytes.data() + 60, 4);
  std::memcpy(&time_s, bytes.data() + 64, 4);
  std::memcpy(&frac_s, bytes.data() + 68, 8);
  if (!std::isfinite(frac_s) || frac_s < 0 || frac_s >= 1.0) {
    return BadInput(file, 0, "start_fraction_s", "fractional start second not in [0, 1)");
  }
  if (static_cast<int64_t>(time_s) < kGpsEpochUnix_s) {
    return BadInput(file, 0, "start_time", "start time before the GPS epoch");
  }
  const size_t body = bytes.size() - kHead;
  if (body % 8 != 0) {
    return BadInput(file, static_cast<int64_t>(body / 8), "record",
                    "truncated time-tag file: " + std::to_string(body % 8) + " trailing bytes after the last record");
  }
  t.n_records = body / 8;
  if (t.n_records == 0) return BadInput(file, 0, "record", "time-tag file has no records");
  uint32_t prev_tick = 0, prev_pos = 0;
  for (size_t i = 0; i < t.n_records; ++i) {
    uint32_t tick = 0, pos = 0;
    std::memcpy(&tick, bytes.data() + kHead + 8 * i, 4);
    std::memcpy(&pos, bytes.data() + kHead + 8 * i + 4, 4);
    if (i > 0 && (tick < prev_tick || pos < prev_pos)) {
      return BadInput(file, static_cast<int64_t>(i), "record",
                      "time-tag record goes backwards (tick " + std::to_string(tick) + " ms after " +
                          std::to_string(prev_tick) + ")");
    }
    prev_tick = tick;
    prev_pos = pos;
  }
  t.last_tick_ms = prev_tick;
  if (t.last_tick_ms == 0) return BadInput(file, 0, "record", "time-tag file spans no time");
  t.start_gpst_ns = (static_cast<int64_t>(time_s) - kGpsEpochUnix_s) * kNsPerS + SToNs(frac_s);
  return t;
}

Status ParseCsvStream(std::string_view text, const std::string& file, const CsvMapping& m, const TimeTag* tag,
                      const LoadOptions& opt, LoadReport* report, Drive* drive) {
  LineCursor cur(text);
  std::string_view line;
  for (int i = 0; i < m.skip_lines; ++i) {
    if (!cur.Next(&line)) return BadInput(file, cur.line_no(), "", "file ends within the skipped header lines");
  }
  // Column table: time, then channels; names for errors.
  std::vector<CsvColumn> cols;
  std::vector<std::string> names;
  auto add = [&](const CsvColumn& c, const std::string& n) {
    cols.push_back(c);
    names.push_back(n);
  };
  add(m.time, "time");
  static const char* kXyz[3] = {"x", "y", "z"};
  const char* fr = m.frame == "ned" ? "ned" : m.frame == "neu" ? "neu" : "enu";
  if (m.is_imu) {
    for (int k = 0; k < 3; ++k) {
      if (m.gyro.present) add(m.gyro.col[k], std::string("gyro_") + kXyz[k]);
    }
    for (int k = 0; k < 3; ++k) {
      if (m.accel.present) add(m.accel.col[k], std::string("accel_") + kXyz[k]);
    }
  } else {
    add(m.lat, "latitude");
    add(m.lon, "longitude");
    add(m.height, "height");
    for (int k = 0; k < 3; ++k) {
      if (m.vel.present) add(m.vel.col[k], std::string("vel_") + fr[k]);
    }
    for (int k = 0; k < 3; ++k) {
      if (m.sigma_pos.present) add(m.sigma_pos.col[k], std::string("sigma_pos_") + fr[k]);
    }
    for (int k = 0; k < 3; ++k) {
      if (m.sigma_vel.present) add(m.sigma_vel.col[k], std::string("sigma_vel_") + fr[k]);
    }
  }
  std::vector<std::string_view> f(kMaxCsvColumns);
  if (m.header) {
    bool got = false;
    while (cur.Next(&line)) {
      if (IsBlank(line)) continue;
      got = true;
      break;
    }
    if (!got) return BadInput(file, cur.line_no(), "header", "missing header line");
    const size_t n = SplitFields(line, m.delimiter, f.data(), f.size());
    for (size_t c = 0; c < cols.size(); ++c) {
      if (cols[c].name.empty()) continue;
      int found = -1;
      for (size_t i = 0; i < std::min(n, f.size()); ++i) {
        std::string_view h = f[i];
        if (h.size() >= 2 && h.front() == '"' && h.back() == '"') h = h.substr(1, h.size() - 2);
        if (h == cols[c].name) found = static_cast<int>(i);
      }
      if (found < 0) {
        return BadInput(file, cur.line_no(), names[c], "missing column '" + cols[c].name + "' in the header");
      }
      cols[c].index = found;
    }
  }
  size_t need = 0;
  for (const auto& c : cols) need = std::max(need, static_cast<size_t>(c.index) + 1);
  const size_t exact = m.exact_columns > 0 ? static_cast<size_t>(m.exact_columns) : 0;
  if (exact > 0 && exact < need) {
    return Error{ErrorCode::kBadUsage, m.where, 0, "columns", "fewer than the highest mapped column"};
  }
  const size_t n_expected = exact > 0 ? exact : need;
  // Names by field index for column-count errors.
  std::vector<std::string> fnames(n_expected);
  for (size_t i = 0; i < n_expected; ++i) fnames[i] = "column " + std::to_string(i);
  for (size_t c = 0; c < cols.size(); ++c) fnames[static_cast<size_t>(cols[c].index)] = names[c];
  std::vector<const char*> fn;
  for (const auto& s : fnames) fn.push_back(s.c_str());

  const bool is_imu = m.is_imu;
  auto& imu = drive->imu;
  if (is_imu) {
    imu.gyro_signal = m.gyro.increment ? GyroSignal::kAngleIncrement_rad : GyroSignal::kAngularRate_radps;
    imu.accel_signal = m.accel.increment ? AccelSignal::kVelocityIncrement_mps : AccelSignal::kSpecificForce_mps2;
  }
  ImuRecordChecker ic(opt, imu.gyro_signal, imu.accel_signal);
  GnssEpochChecker gc(opt);
  const size_t imu0 = imu.records.size(), gnss0 = drive->gnss.size();
  const double tscale = m.time_scale_ns;
  const bool int_scale = tscale == std::floor(tscale);
  bool any = false;
  std::vector<double> v(cols.size());
  while (cur.Next(&line)) {
    if (IsBlank(line)) continue;
    if (!m.comment_prefix.empty() && Trim(line).substr(0, m.comment_prefix.size()) == m.comment_prefix) continue;
    any = true;
    const int64_t ln = cur.line_no();
    const size_t n = SplitFields(line, m.delimiter, f.data(), f.size());
    Status s;
    TimeNs t_ns = 0;
    if (n < need || (exact > 0 && n != exact)) {
      s = ColumnCountError(file, ln, n, n_expected, fn.data(), cur.unterminated());
    } else {
      // Time: integers exactly, decimals rounded to ns.
      const std::string_view tf = f[static_cast<size_t>(cols[0].index)];
      int64_t ti = 0;
      if (int_scale && ParseInt64(tf, &ti) == NumStatus::kOk &&
          std::abs(static_cast<double>(ti) * tscale) < 9e18) {
        t_ns = ti * static_cast<int64_t>(tscale);
      } else {
        double td = 0;
        const NumStatus st = ParseDouble(tf, &td);
        if (st != NumStatus::kOk) {
          s = NumberError(file, ln, "time", tf, st);
        } else if (!(std::abs(td * tscale) < 9e18)) {
          s = BadInput(file, ln, "time", "time out of range");
        } else {
          t_ns = static_cast<TimeNs>(std::llround(td * tscale));
        }
      }
      for (size_t c = 1; s && c < cols.size(); ++c) {
        const std::string_view x = f[static_cast<size_t>(cols[c].index)];
        const NumStatus st = ParseDouble(x, &v[c]);
        if (st != NumStatus::kOk) s = NumberError(file, ln, names[c], x, st);
      }
    }
    if (is_imu) {
      ImuRecord r;
      if (s) {
        r.t_ns = t_ns;
        size_t c = 1;
        if (m.gyro.present) {
          for (int k = 0; k < 3; ++k) r.gyro[k] = (v[c++] - m.gyro.offset) * m.gyro.scale;
        }
        if (m.accel.present) {
          for (int k = 0; k < 3; ++k) r.accel[k] = (v[c++] - m.accel.offset) * m.accel.scale;
        }
        s = ic.Check(r, file, ln);
      }
      if (!s) {
        if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
        continue;
      }
      ic.Accept(r);
      imu.records.push_back(r);
    } else {
      GnssEpoch g;
      if (s) {
        g.t_ns = t_ns;
        g.lat_rad = v[1] * m.angle_scale;
        g.lon_rad = v[2] * m.angle_scale;
        g.h_m = v[3] + (m.height_msl ? opt.geoid_offset_m : 0.0);
        size_t c = 4;
        if (m.vel.present) {
          g.has_velocity = true;
          g.v_enu_mps = ToEnu(m.frame, &v[c], false);
          c += 3;
        }
        if (m.sigma_pos.present) {
          g.sigma_pos_enu_m = ToEnu(m.frame, &v[c], true);
          c += 3;
        }
        if (m.sigma_vel.present) g.sigma_vel_enu_mps = ToEnu(m.frame, &v[c], true);
        s = gc.Check(g, file, ln);
      }
      if (!s) {
        if (Status rs = Reject(s.error(), opt, report); !rs) return rs;
        continue;
      }
      gc.Accept(g);
      drive->gnss.push_back(g);
    }
  }
  if (!any) return BadInput(file, 0, "", m.header ? "header only: no records" : "empty file: no records");
  const size_t n_new = is_imu ? imu.records.size() - imu0 : drive->gnss.size() - gnss0;
  if (n_new == 0) return BadInput(file, 0, "", "no valid records");
  if (is_imu && n_new >= 2) {
    // Repeated samples (a logger polling faster than the sensor updates) are
    // kept, but reported: they distort noise statistics.
    size_t repeats = 0;
    for (size_t i = imu0 + 1; i < imu.records.size(); ++i) {
      const auto &a = imu.records[i - 1], &b = imu.records[i];
      repeats += std::memcmp(a.gyro, b.gyro, sizeof(a.gyro)) == 0 && std::memcmp(a.accel, b.accel, sizeof(a.accel)) == 0;
    }
    if (repeats > 0) {
      report->notes.push_back("csv: " + file + ": " + std::to_string(repeats) + " of " + std::to_string(n_new) +
                              " IMU records repeat the previous record's values exactly (sensor polled faster "
                              "than it updates?); kept as they are");
    }
  }
  if (tag != nullptr) {
    // Author's mapping (rtklibexplorer convert_imu_file.py): the counter span
    // of the first..last accepted record is stretched onto [start, start +
    // last_tick]: t = start + (c - c_first) * last_tick / (c_last - c_first).
    auto time_at = [&](size_t i) -> TimeNs& { return is_imu ? imu.records[imu0 + i].t_ns : drive->gnss[gnss0 + i].t_ns; };
    const TimeNs c0 = time_at(0), c1 = time_at(n_new - 1);
    if (n_new < 2 || c1 <= c0) return BadInput(file, 0, "time", "time-tag mapping needs at least two records");
    const double span_tag_s = tag->last_tick_ms * 1e-3, span_data_s = NsToS(c1 - c0);
    if (span_tag_s < 0.9 * span_data_s || span_tag_s > 1.1 * span_data_s) {
      char buf[200];
      std::snprintf(buf, sizeof(buf), "time-tag span %.3f s does not match the data span %.3f s (wrong tag file?)",
                    span_tag_s, span_data_s);
      return BadInput(file, 0, "time", buf);
    }
    const __int128 span_ns = static_cast<__int128>(tag->last_tick_ms) * 1'000'000;
    for (size_t i = 0; i < n_new; ++i) {
      const __int128 d = static_cast<__int128>(time_at(i) - c0) * span_ns;
      time_at(i) = tag->start_gpst_ns + static_cast<TimeNs>(d / (c1 - c0));
    }
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "csv: %s time mapped to GPST with the time-tag file (counter span %.3f s stretched to %.3f s)",
                  file.c_str(), span_data_s, span_tag_s);
    report->notes.emplace_back(buf);
  }
  return {};
}

}  // namespace internal

namespace {

/// Merges a gyro-only and an accel-only IMU series on equal time stamps.
Status MergeTriads(ImuSeries* g, const ImuSeries& a, const std::string& gfile, const std::string& afile,
                   const LoadOptions& opt, LoadReport* report) {
  SampleVector<ImuRecord> out;
  out.reserve(std::min(g->records.size(), a.records.size()));
  size_t i = 0, j = 0, unmatched = 0;
  while (i < g->records.size() && j < a.records.size()) {
    const TimeNs tg = g->records[i].t_ns, ta = a.records[j].t_ns;
    if (tg == ta) {
      ImuRecord r = g->records[i];
      for (int k = 0; k < 3; ++k) r.accel[k] = a.records[j].accel[k];
      out.push_back(r);
      ++i;
      ++j;
    } else {
      ++unmatched;
      if (!opt.tolerant) {
        return BadInput(tg < ta ? gfile : afile, 0, "time",
                        "IMU record " + std::to_string(tg < ta ? i : j) +
                            " has no partner with the same time stamp in the other file");
      }
      (tg < ta ? i : j)++;
    }
  }
  unmatched += (g->records.size() - i) + (a.records.size() - j);
  if (unmatched > 0 && !opt.tolerant) {
    return BadInput(gfile, 0, "time", "gyro and accel files have different numbers of records");
  }
  if (unmatched > 0) report->notes.push_back("csv: " + std::to_string(unmatched) + " IMU records without a partner dropped");
  g->records = std::move(out);
  g->accel_signal = a.accel_signal;
  return {};
}

}  // namespace

Expected<ImportResult> ImportCsv(const std::string& mapping_json, const std::vector<std::string>& inputs,
                                 const LoadOptions& opt) {
  namespace fs = std::filesystem;
  auto mtext = internal::ReadFileBytes(mapping_json);
  if (!mtext) return mtext.error();
  auto maps = internal::ParseCsvMapping(*mtext, mapping_json);
  if (!maps) return maps.error();
  if (maps->size() != inputs.size()) {
    return Error{ErrorCode::kBadUsage, mapping_json, 0, "",
                 "mapping describes " + std::to_string(maps->size()) + " stream(s) but " +
                     std::to_string(inputs.size()) + " data file(s) were given"};
  }
  ImportResult r;
  auto& m = r.drive.meta;
  if (Status s = internal::AddSource(&m, mapping_json, "mapping"); !s) return s.error();
  struct Partial {
    ImuSeries imu;
    std::string file;
    bool is_gyro;
  };
  std::vector<Partial> partial;  // one-triad IMU streams
  std::string time_base;
  bool have_gyro = false, have_accel = false, have_gnss = false;
  for (size_t i = 0; i < inputs.size(); ++i) {
    const auto& mp = (*maps)[i];
    const std::string& in = inputs[i];
    auto text = internal::ReadFileBytes(in);
    if (!text) return text.error();
    std::optional<internal::TimeTag> tag;
    if (mp.use_tag) {
      std::string tp = in + ".tag";
      if (!mp.tag_path.empty()) {
        tp = fs::path(mp.tag_path).is_absolute() ? mp.tag_path : (fs::path(in).parent_path() / mp.tag_path).string();
      }
      auto bytes = internal::ReadFileBytes(tp);
      if (!bytes) return bytes.error();
      auto t = internal::ParseTimeTag(*bytes, tp);
      if (!t) return t.error();
      tag = *t;
      if (Status s = internal::AddSource(&m, tp, "time_tag"); !s) return s.error();
    }
    if (!time_base.empty() && time_base != mp.time_base) {
      return Error{ErrorCode::kBadUsage, mp.where, 0, "time.base",
                   "streams on different time bases ('" + time_base + "' and '" + mp.time_base + "')"};
    }
    time_base = mp.time_base;
    Drive part;
    if (Status s = internal::ParseCsvStream(*text, in, mp, tag ? &*tag : nullptr, opt, &r.report, &part); !s) {
      return s.error();
    }
    if (Status s = internal::AddSource(&m, in, mp.is_imu ? "imu" : "gnss"); !s) return s.error();
    if (mp.is_imu) {
      if ((mp.gyro.present && have_gyro) || (mp.accel.present && have_accel)) {
        return Error{ErrorCode::kBadUsage, mp.where, 0, "imu", "a second gyro/accel stream"};
      }
      have_gyro = have_gyro || mp.gyro.present;
      have_accel = have_accel || mp.accel.present;
      if (mp.has_mounting) m.q_b_s = mp.q_b_s;
      if (!mp.preset.empty()) {
        if (!m.imu_preset.empty() && m.imu_preset != mp.preset) {
          return Error{ErrorCode::kBadUsage, mp.where, 0, "preset",
                       "streams name different presets (\"" + m.imu_preset + "\", \"" + mp.preset + "\")"};
        }
        m.imu_preset = mp.preset;
      }
      if (mp.gyro.present && mp.accel.present) {
        r.drive.imu = std::move(part.imu);
      } else {
        partial.push_back(Partial{std::move(part.imu), in, mp.gyro.present});
      }
    } else {
      if (have_gnss) return Error{ErrorCode::kBadUsage, mp.where, 0, "gnss", "a second GNSS stream"};
      have_gnss = true;
      r.drive.gnss = std::move(part.gnss);
      if (mp.height_msl) {
        r.report.notes.push_back("csv: heights above MSL converted h = H + geoid_offset_m (" +
                                 std::to_string(opt.geoid_offset_m) + " m)");
      }
    }
    if (m.name.empty()) m.name = mp.name.empty() ? fs::path(in).filename().string() : mp.name;
  }
  if (partial.size() == 2) {
    Partial& gy = partial[0].is_gyro ? partial[0] : partial[1];
    Partial& ac = partial[0].is_gyro ? partial[1] : partial[0];
    if (Status s = MergeTriads(&gy.imu, ac.imu, gy.file, ac.file, opt, &r.report); !s) return s.error();
    r.drive.imu = std::move(gy.imu);
  } else if (partial.size() == 1) {
    r.drive.imu = std::move(partial[0].imu);
    r.report.notes.push_back(std::string("csv: IMU has only the ") + (have_gyro ? "gyro" : "accel") +
                             " triad; the other is zero");
  }
  m.importer = "csv";
  m.time_base = time_base;
  internal::FinishImport(&r, opt);
  return r;
}

}  // namespace sinsid::io
