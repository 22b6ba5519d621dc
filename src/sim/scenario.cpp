// Scenario JSON <-> Scenario (docs/simulator.md section 1). Edge units are
// converted once here; every error names the key path.
#include "sinsid/sim/scenario.hpp"

#include <cmath>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string_view>

#include "sinsid/core/hash.hpp"

namespace sinsid::sim {
namespace {

using nlohmann::json;

constexpr double kArwDegPerSqrtHToSi = kDegToRad / 60.0;   // deg/sqrt(h) -> rad/sqrt(s)
constexpr double kMpsPerSqrtHToSi = 1.0 / 60.0;             // (m/s)/sqrt(h) -> (m/s)/sqrt(s)
constexpr double kUgPerSqrtHzToSi = kUgToMps2;              // ug/sqrt(Hz) -> (m/s^2)/sqrt(Hz)

#define SINSID_TRY(expr)              \
  do {                                \
    if (Status s_ = (expr); !s_) {    \
      return s_.error();              \
    }                                 \
  } while (0)

std::string Join(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}

class Parser {
 public:
  explicit Parser(std::string where) : where_(std::move(where)) {}

  Error Bad(const std::string& key, const std::string& msg) const { return BadInput(where_, 0, key, msg); }

  Status Object(const json& j, const std::string& path, std::initializer_list<std::string_view> allowed) const {
    if (!j.is_object()) return Bad(path, "expected an object");
    for (const auto& [k, v] : j.items()) {
      bool ok = false;
      for (std::string_view a : allowed) ok = ok || k == a;
      if (!ok) return Bad(Join(path, k), "unknown key");
    }
    return {};
  }
  /// Optional number (scaled into SI); leaves *out alone when absent.
  Status Num(const json& j, const std::string& path, const char* key, double* out, double scale = 1.0,
             bool required = false) const {
    if (!j.contains(key)) return required ? Status(Bad(Join(path, key), "missing (required)")) : Status();
    const json& v = j.at(key);
    if (!v.is_number()) return Bad(Join(path, key), "expected a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) return Bad(Join(path, key), "not a finite number");
    *out = x * scale;
    return {};
  }
  Status OptNum(const json& j, const std::string& path, const char* key, std::optional<double>* out,
                double scale = 1.0) const {
    if (!j.contains(key)) return {};
    double x = 0.0;
    SINSID_TRY(Num(j, path, key, &x, scale));
    *out = x;
    return {};
  }
  /// Vector: a number (same on all axes) or [x, y, z].
  Status Vec(const json& j, const std::string& path, const char* key, Vec3* out, double scale = 1.0) const {
    if (!j.contains(key)) return {};
    const json& v = j.at(key);
    if (v.is_number()) {
      *out = Vec3::Constant(v.get<double>() * scale);
      return {};
    }
    if (!v.is_array() || v.size() != 3) return Bad(Join(path, key), "expected a number or an array of 3 numbers");
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
        return Bad(Join(path, key) + "[" + std::to_string(i) + "]", "expected a finite number");
      (*out)[i] = v[i].get<double>() * scale;
    }
    return {};
  }
  Status Str(const json& j, const std::string& path, const char* key, std::string* out) const {
    if (!j.contains(key)) return {};
    if (!j.at(key).is_string()) return Bad(Join(path, key), "expected a string");
    *out = j.at(key).get<std::string>();
    return {};
  }
  Status NonNegative(const Vec3& v, const std::string& key) const {
    if ((v.array() < 0.0).any()) return Bad(key, "must be >= 0");
    return {};
  }

 private:
  std::string where_;
};

Status ParseTriad(const Parser& P, const json& j, const std::string& path, SensorKind kind, bool increments,
                  TriadErrorModel* m, const std::string& where) {
  const bool gyro = kind == SensorKind::kGyro;
  if (gyro) {
    SINSID_TRY(P.Object(j, path, {"calibration", "turn_on_bias_sigma_deg_per_h", "gauss_markov",
                                  "angle_random_walk_deg_per_sqrt_h", "quantum_arcsec", "quantum_deg_per_s",
                                  "range_deg_per_s"}));
  } else {
    SINSID_TRY(P.Object(j, path, {"calibration", "turn_on_bias_sigma_ug", "gauss_markov",
                                  "velocity_random_walk_ug_per_sqrt_hz", "velocity_random_walk_mps_per_sqrt_h",
                                  "quantum_mps", "quantum_mps2", "range_g"}));
  }
  if (j.contains("calibration")) {
    auto c = sensor::TriadFromJson(j["calibration"], gyro ? sensor::TriadKind::kGyro : sensor::TriadKind::kAccel,
                                   where + ": " + Join(path, "calibration"));
    if (!c) return c.error();
    m->calibration = *c;
  }
  const double bias_unit = gyro ? kDegPerHToRadPerS : kUgToMps2;
  const char* tob = gyro ? "turn_on_bias_sigma_deg_per_h" : "turn_on_bias_sigma_ug";
  SINSID_TRY(P.Vec(j, path, tob, &m->turn_on_bias_sigma, bias_unit));
  SINSID_TRY(P.NonNegative(m->turn_on_bias_sigma, Join(path, tob)));
  if (j.contains("gauss_markov")) {
    const std::string gp = Join(path, "gauss_markov");
    const char* sk = gyro ? "sigma_deg_per_h" : "sigma_ug";
    SINSID_TRY(P.Object(j["gauss_markov"], gp, {sk, "tau_s"}));
    SINSID_TRY(P.Vec(j["gauss_markov"], gp, sk, &m->gauss_markov.sigma, bias_unit));
    SINSID_TRY(P.NonNegative(m->gauss_markov.sigma, Join(gp, sk)));
    SINSID_TRY(P.Vec(j["gauss_markov"], gp, "tau_s", &m->gauss_markov.tau_s));
    if ((m->gauss_markov.tau_s.array() <= 0.0).any()) return P.Bad(Join(gp, "tau_s"), "must be > 0");
  }
  if (gyro) {
    SINSID_TRY(P.Vec(j, path, "angle_random_walk_deg_per_sqrt_h", &m->white_noise_density, kArwDegPerSqrtHToSi));
    SINSID_TRY(P.NonNegative(m->white_noise_density, Join(path, "angle_random_walk_deg_per_sqrt_h")));
  } else {
    if (j.contains("velocity_random_walk_ug_per_sqrt_hz") && j.contains("velocity_random_walk_mps_per_sqrt_h"))
      return P.Bad(Join(path, "velocity_random_walk_mps_per_sqrt_h"),
                   "give either velocity_random_walk_ug_per_sqrt_hz or _mps_per_sqrt_h, not both");
    SINSID_TRY(P.Vec(j, path, "velocity_random_walk_ug_per_sqrt_hz", &m->white_noise_density, kUgPerSqrtHzToSi));
    SINSID_TRY(P.Vec(j, path, "velocity_random_walk_mps_per_sqrt_h", &m->white_noise_density, kMpsPerSqrtHToSi));
    SINSID_TRY(P.NonNegative(m->white_noise_density, Join(path, "velocity_random_walk")));
  }
  // Quantum: unit depends on the output representation.
  const char* q_inc = gyro ? "quantum_arcsec" : "quantum_mps";
  const char* q_rate = gyro ? "quantum_deg_per_s" : "quantum_mps2";
  if (j.contains(increments ? q_rate : q_inc))
    return P.Bad(Join(path, increments ? q_rate : q_inc),
                 std::string("does not apply to imu.output = ") + (increments ? "increments" : "rates") +
                     " (use " + (increments ? q_inc : q_rate) + ")");
  SINSID_TRY(P.Num(j, path, increments ? q_inc : q_rate, &m->quantum,
                   gyro ? (increments ? kArcsecToRad : kDegToRad) : 1.0));
  if (m->quantum < 0.0) return P.Bad(Join(path, increments ? q_inc : q_rate), "must be >= 0");
  m->range = gyro ? 450.0 * kDegToRad : 20.0 * kStandardGravity_mps2;
  SINSID_TRY(P.Num(j, path, gyro ? "range_deg_per_s" : "range_g", &m->range,
                   gyro ? kDegToRad : kStandardGravity_mps2));
  if (!(m->range > 0.0)) return P.Bad(Join(path, gyro ? "range_deg_per_s" : "range_g"), "must be > 0");
  return {};
}

Status ParseSegments(const Parser& P, const json& arr, const std::string& path, double default_transition_s,
                     int depth, std::vector<Segment>* out) {
  if (!arr.is_array()) return P.Bad(path, "expected an array of segments");
  if (depth > 4) return P.Bad(path, "repeat blocks nested too deeply");
  for (size_t i = 0; i < arr.size(); ++i) {
    const json& s = arr[i];
    const std::string sp = path + "[" + std::to_string(i) + "]";
    if (!s.is_object()) return P.Bad(sp, "expected an object");
    if (s.contains("repeat")) {
      SINSID_TRY(P.Object(s, sp, {"repeat", "segments"}));
      if (!s["repeat"].is_number_integer() || s["repeat"].get<int64_t>() < 1 || s["repeat"].get<int64_t>() > 10000)
        return P.Bad(sp + ".repeat", "expected an integer count 1..10000");
      if (!s.contains("segments")) return P.Bad(sp + ".segments", "missing (required)");
      std::vector<Segment> block;
      SINSID_TRY(ParseSegments(P, s["segments"], sp + ".segments", default_transition_s, depth + 1, &block));
      for (int64_t r = 0; r < s["repeat"].get<int64_t>(); ++r) out->insert(out->end(), block.begin(), block.end());
      continue;
    }
    std::string type;
    SINSID_TRY(P.Str(s, sp, "type", &type));
    Segment seg;
    seg.transition_s = default_transition_s;
    seg.key = sp;
    auto one_of = [&](const char* a, const char* b) -> Status {
      if (s.contains(a) == s.contains(b))
        return P.Bad(sp + "." + a, std::string("give exactly one of ") + a + " and " + b);
      return {};
    };
    if (type == "static" || type == "cruise" || type == "stop") {
      SINSID_TRY(P.Object(s, sp, {"type", "duration_s", "transition_s"}));
      seg.kind = type == "static" ? SegmentKind::kStatic : type == "cruise" ? SegmentKind::kCruise : SegmentKind::kStop;
    } else if (type == "accelerate") {
      SINSID_TRY(P.Object(s, sp, {"type", "duration_s", "transition_s", "accel_mps2", "target_speed_mps"}));
      SINSID_TRY(one_of("accel_mps2", "target_speed_mps"));
      seg.kind = SegmentKind::kAccelerate;
      SINSID_TRY(P.OptNum(s, sp, "accel_mps2", &seg.accel_mps2));
      SINSID_TRY(P.OptNum(s, sp, "target_speed_mps", &seg.target_speed_mps));
      if (seg.accel_mps2 && !(*seg.accel_mps2 > 0.0)) return P.Bad(sp + ".accel_mps2", "must be > 0");
    } else if (type == "brake") {
      SINSID_TRY(P.Object(s, sp, {"type", "duration_s", "transition_s", "decel_mps2", "target_speed_mps"}));
      SINSID_TRY(one_of("decel_mps2", "target_speed_mps"));
      seg.kind = SegmentKind::kBrake;
      SINSID_TRY(P.OptNum(s, sp, "decel_mps2", &seg.accel_mps2, -1.0));
      SINSID_TRY(P.OptNum(s, sp, "target_speed_mps", &seg.target_speed_mps));
      if (seg.accel_mps2 && !(*seg.accel_mps2 < 0.0)) return P.Bad(sp + ".decel_mps2", "must be > 0");
    } else if (type == "turn") {
      SINSID_TRY(P.Object(s, sp, {"type", "duration_s", "transition_s", "yaw_rate_deg_per_s", "angle_deg", "roll_deg"}));
      SINSID_TRY(one_of("yaw_rate_deg_per_s", "angle_deg"));
      seg.kind = SegmentKind::kTurn;
      SINSID_TRY(P.OptNum(s, sp, "yaw_rate_deg_per_s", &seg.yaw_rate_radps, kDegToRad));
      SINSID_TRY(P.OptNum(s, sp, "angle_deg", &seg.turn_angle_rad, kDegToRad));
      SINSID_TRY(P.OptNum(s, sp, "roll_deg", &seg.roll_rad, kDegToRad));
    } else if (type == "climb") {
      SINSID_TRY(P.Object(s, sp, {"type", "duration_s", "transition_s", "pitch_deg", "vertical_rate_mps"}));
      SINSID_TRY(one_of("pitch_deg", "vertical_rate_mps"));
      seg.kind = SegmentKind::kClimb;
      SINSID_TRY(P.OptNum(s, sp, "pitch_deg", &seg.pitch_rad, kDegToRad));
      SINSID_TRY(P.OptNum(s, sp, "vertical_rate_mps", &seg.vertical_rate_mps));
    } else if (type == "roll") {
      SINSID_TRY(P.Object(s, sp, {"type", "duration_s", "transition_s", "roll_deg"}));
      seg.kind = SegmentKind::kRoll;
      SINSID_TRY(P.OptNum(s, sp, "roll_deg", &seg.roll_rad, kDegToRad));
      if (!seg.roll_rad) return P.Bad(sp + ".roll_deg", "missing (required)");
    } else {
      return P.Bad(sp + ".type", "unknown segment type '" + type +
                                     "' (static, cruise, accelerate, brake, stop, turn, climb, roll)");
    }
    SINSID_TRY(P.Num(s, sp, "duration_s", &seg.duration_s, 1.0, true));
    if (!(seg.duration_s > 0.0) || seg.duration_s > 1e6) return P.Bad(sp + ".duration_s", "must be in (0, 1e6] s");
    SINSID_TRY(P.Num(s, sp, "transition_s", &seg.transition_s));
    if (!(seg.transition_s > 0.0)) return P.Bad(sp + ".transition_s", "must be > 0");
    if (seg.target_speed_mps && (*seg.target_speed_mps < 0.0 || *seg.target_speed_mps > 100.0))
      return P.Bad(sp + ".target_speed_mps", "must be in [0, 100] m/s");
    out->push_back(seg);
  }
  return {};
}

Status ParseFaults(const Parser& P, const json& arr, const std::string& path, std::vector<Fault>* out) {
  if (!arr.is_array()) return P.Bad(path, "expected an array");
  for (size_t i = 0; i < arr.size(); ++i) {
    const json& f = arr[i];
    const std::string fp = path + "[" + std::to_string(i) + "]";
    SINSID_TRY(P.Object(f, fp, {"type", "sensor", "axis", "t_s", "duration_s", "magnitude_deg_per_s",
                                "magnitude_mps2", "sign"}));
    Fault flt;
    std::string type, sensor = "gyro", axis = "x";
    SINSID_TRY(P.Str(f, fp, "type", &type));
    if (type == "spike") flt.kind = FaultKind::kSpike;
    else if (type == "stuck") flt.kind = FaultKind::kStuck;
    else if (type == "dropout") flt.kind = FaultKind::kDropout;
    else if (type == "saturation") flt.kind = FaultKind::kSaturation;
    else return P.Bad(fp + ".type", "unknown fault type '" + type + "' (spike, stuck, dropout, saturation)");
    SINSID_TRY(P.Str(f, fp, "sensor", &sensor));
    if (sensor != "gyro" && sensor != "accel") return P.Bad(fp + ".sensor", "expected 'gyro' or 'accel'");
    flt.sensor = sensor == "gyro" ? SensorKind::kGyro : SensorKind::kAccel;
    SINSID_TRY(P.Str(f, fp, "axis", &axis));
    if (axis != "x" && axis != "y" && axis != "z") return P.Bad(fp + ".axis", "expected 'x', 'y' or 'z'");
    flt.axis = axis[0] - 'x';
    SINSID_TRY(P.Num(f, fp, "t_s", &flt.t_s, 1.0, true));
    if (flt.t_s < 0.0) return P.Bad(fp + ".t_s", "must be >= 0");
    SINSID_TRY(P.Num(f, fp, "duration_s", &flt.duration_s));
    if (flt.duration_s < 0.0) return P.Bad(fp + ".duration_s", "must be >= 0");
    if (flt.kind == FaultKind::kSpike) {
      const char* mk = flt.sensor == SensorKind::kGyro ? "magnitude_deg_per_s" : "magnitude_mps2";
      const char* other = flt.sensor == SensorKind::kGyro ? "magnitude_mps2" : "magnitude_deg_per_s";
      if (f.contains(other)) return P.Bad(fp + "." + other, std::string("wrong unit for this sensor (use ") + mk + ")");
      SINSID_TRY(P.Num(f, fp, mk, &flt.magnitude, flt.sensor == SensorKind::kGyro ? kDegToRad : 1.0, true));
    } else if (f.contains("magnitude_deg_per_s") || f.contains("magnitude_mps2")) {
      return P.Bad(fp + ".magnitude", "only spikes take a magnitude");
    }
    SINSID_TRY(P.Num(f, fp, "sign", &flt.sign));
    if (flt.sign != 1.0 && flt.sign != -1.0) return P.Bad(fp + ".sign", "expected 1 or -1");
    out->push_back(flt);
  }
  return {};
}

Status ParseGnss(const Parser& P, const json& j, const std::string& path, GnssModel* g, bool* enabled) {
  SINSID_TRY(P.Object(j, path, {"enabled", "rate_hz", "position_sigma_enu_m", "velocity_sigma_enu_mps", "velocity",
                                "lever_arm_b_m", "outages", "urban", "outliers"}));
  if (j.contains("enabled")) {
    if (!j["enabled"].is_boolean()) return P.Bad(path + ".enabled", "expected true or false");
    *enabled = j["enabled"].get<bool>();
  }
  SINSID_TRY(P.Num(j, path, "rate_hz", &g->rate_hz));
  if (!(g->rate_hz > 0.0 && g->rate_hz <= 100.0)) return P.Bad(path + ".rate_hz", "must be in (0, 100] Hz");
  SINSID_TRY(P.Vec(j, path, "position_sigma_enu_m", &g->sigma_pos_enu_m));
  SINSID_TRY(P.NonNegative(g->sigma_pos_enu_m, path + ".position_sigma_enu_m"));
  SINSID_TRY(P.Vec(j, path, "velocity_sigma_enu_mps", &g->sigma_vel_enu_mps));
  SINSID_TRY(P.NonNegative(g->sigma_vel_enu_mps, path + ".velocity_sigma_enu_mps"));
  if (j.contains("velocity")) {
    if (!j["velocity"].is_boolean()) return P.Bad(path + ".velocity", "expected true or false");
    g->has_velocity = j["velocity"].get<bool>();
  }
  SINSID_TRY(P.Vec(j, path, "lever_arm_b_m", &g->lever_arm_b_m));
  if (g->lever_arm_b_m.norm() > 100.0) return P.Bad(path + ".lever_arm_b_m", "longer than 100 m");
  if (j.contains("outages")) {
    if (!j["outages"].is_array()) return P.Bad(path + ".outages", "expected an array of {start_s, end_s}");
    for (size_t i = 0; i < j["outages"].size(); ++i) {
      const std::string op = path + ".outages[" + std::to_string(i) + "]";
      const json& o = j["outages"][i];
      SINSID_TRY(P.Object(o, op, {"start_s", "end_s"}));
      TimeWindow w;
      SINSID_TRY(P.Num(o, op, "start_s", &w.start_s, 1.0, true));
      SINSID_TRY(P.Num(o, op, "end_s", &w.end_s, 1.0, true));
      if (!(w.end_s > w.start_s)) return P.Bad(op + ".end_s", "must be > start_s");
      g->outages.push_back(w);
    }
  }
  if (j.contains("urban")) {
    const std::string up = path + ".urban";
    const json& u = j["urban"];
    SINSID_TRY(P.Object(u, up, {"start_s", "end_s", "mean_available_s", "mean_outage_s"}));
    g->urban = true;
    SINSID_TRY(P.Num(u, up, "start_s", &g->urban_start_s));
    SINSID_TRY(P.Num(u, up, "end_s", &g->urban_end_s));
    SINSID_TRY(P.Num(u, up, "mean_available_s", &g->urban_mean_available_s, 1.0, true));
    SINSID_TRY(P.Num(u, up, "mean_outage_s", &g->urban_mean_outage_s, 1.0, true));
    if (!(g->urban_mean_available_s > 0.0)) return P.Bad(up + ".mean_available_s", "must be > 0");
    if (!(g->urban_mean_outage_s > 0.0)) return P.Bad(up + ".mean_outage_s", "must be > 0");
  }
  if (j.contains("outliers")) {
    const std::string op = path + ".outliers";
    SINSID_TRY(P.Object(j["outliers"], op, {"probability", "magnitude_m"}));
    SINSID_TRY(P.Num(j["outliers"], op, "probability", &g->outlier_probability, 1.0, true));
    SINSID_TRY(P.Num(j["outliers"], op, "magnitude_m", &g->outlier_magnitude_m, 1.0, true));
    if (g->outlier_probability < 0.0 || g->outlier_probability > 1.0)
      return P.Bad(op + ".probability", "must be in [0, 1]");
    if (g->outlier_magnitude_m < 0.0) return P.Bad(op + ".magnitude_m", "must be >= 0");
  }
  return {};
}

// Is x an integer multiple of y (rates)?
bool IsMultiple(double x, double y) {
  const double r = x / y;
  return std::abs(r - std::round(r)) < 1e-9 * r && std::round(r) >= 1.0;
}

json V(const Vec3& v, double scale = 1.0) { return json::array({v.x() * scale, v.y() * scale, v.z() * scale}); }

}  // namespace

const char* SegmentKindName(SegmentKind k) {
  switch (k) {
    case SegmentKind::kStatic: return "static";
    case SegmentKind::kCruise: return "cruise";
    case SegmentKind::kAccelerate: return "accelerate";
    case SegmentKind::kBrake: return "brake";
    case SegmentKind::kStop: return "stop";
    case SegmentKind::kTurn: return "turn";
    case SegmentKind::kClimb: return "climb";
    case SegmentKind::kRoll: return "roll";
  }
  return "?";
}

const char* FaultKindName(FaultKind k) {
  switch (k) {
    case FaultKind::kSpike: return "spike";
    case FaultKind::kStuck: return "stuck";
    case FaultKind::kDropout: return "dropout";
    case FaultKind::kSaturation: return "saturation";
  }
  return "?";
}

double TemperatureProfile::At(double t_s) const {
  return final_degC + (start_degC - final_degC) * std::exp(-t_s / tau_s) + ramp_degC_per_s * t_s;
}

double Scenario::duration_s() const {
  double d = 0.0;
  for (const Segment& s : segments) d += s.duration_s;
  return d;
}

Expected<Scenario> ParseScenario(const nlohmann::json& j, const std::string& where) {
  const Parser P(where);
  Scenario sc;
  SINSID_TRY(P.Object(j, "", {"$schema", "description", "name", "seed", "start", "imu", "gnss", "timing", "truth",
                              "motion"}));
  SINSID_TRY(P.Str(j, "", "name", &sc.name));
  if (j.contains("seed")) {
    if (!j["seed"].is_number_unsigned()) return P.Bad("seed", "expected a non-negative integer");
    sc.seed = j["seed"].get<uint64_t>();
  }
  if (!j.contains("start")) return P.Bad("start", "missing (required)");
  {
    const json& s = j["start"];
    SINSID_TRY(P.Object(s, "start", {"lat_deg", "lon_deg", "h_m", "heading_deg"}));
    SINSID_TRY(P.Num(s, "start", "lat_deg", &sc.start.lat_rad, kDegToRad, true));
    SINSID_TRY(P.Num(s, "start", "lon_deg", &sc.start.lon_rad, kDegToRad, true));
    SINSID_TRY(P.Num(s, "start", "h_m", &sc.start.h_m));
    SINSID_TRY(P.Num(s, "start", "heading_deg", &sc.start_heading_rad, kDegToRad));
    if (std::abs(sc.start.lat_rad) > 89.0 * kDegToRad) return P.Bad("start.lat_deg", "must be within +-89 deg");
    if (std::abs(sc.start.lon_rad) > kPi) return P.Bad("start.lon_deg", "must be within +-180 deg");
    if (sc.start.h_m < -500.0 || sc.start.h_m > 10000.0) return P.Bad("start.h_m", "must be in [-500, 10000] m");
  }
  if (j.contains("imu")) {
    const json& im = j["imu"];
    SINSID_TRY(P.Object(im, "imu", {"rate_hz", "output", "gyro", "accel", "temperature", "faults"}));
    SINSID_TRY(P.Num(im, "imu", "rate_hz", &sc.imu_rate_hz));
    if (!(sc.imu_rate_hz >= 1.0 && sc.imu_rate_hz <= 2000.0)) return P.Bad("imu.rate_hz", "must be in [1, 2000] Hz");
    std::string output = "increments";
    SINSID_TRY(P.Str(im, "imu", "output", &output));
    if (output != "increments" && output != "rates") return P.Bad("imu.output", "expected 'increments' or 'rates'");
    sc.output_increments = output == "increments";
    if (im.contains("gyro"))
      SINSID_TRY(ParseTriad(P, im["gyro"], "imu.gyro", SensorKind::kGyro, sc.output_increments, &sc.gyro, where));
    else
      sc.gyro.range = 450.0 * kDegToRad;
    if (im.contains("accel"))
      SINSID_TRY(ParseTriad(P, im["accel"], "imu.accel", SensorKind::kAccel, sc.output_increments, &sc.accel, where));
    else
      sc.accel.range = 20.0 * kStandardGravity_mps2;
    if (im.contains("temperature")) {
      const json& t = im["temperature"];
      SINSID_TRY(P.Object(t, "imu.temperature", {"start_degC", "final_degC", "tau_s", "ramp_degC_per_h"}));
      SINSID_TRY(P.Num(t, "imu.temperature", "start_degC", &sc.temperature.start_degC));
      sc.temperature.final_degC = sc.temperature.start_degC;
      SINSID_TRY(P.Num(t, "imu.temperature", "final_degC", &sc.temperature.final_degC));
      SINSID_TRY(P.Num(t, "imu.temperature", "tau_s", &sc.temperature.tau_s));
      SINSID_TRY(P.Num(t, "imu.temperature", "ramp_degC_per_h", &sc.temperature.ramp_degC_per_s, 1.0 / 3600.0));
      if (!(sc.temperature.tau_s > 0.0)) return P.Bad("imu.temperature.tau_s", "must be > 0");
    }
    if (im.contains("faults")) SINSID_TRY(ParseFaults(P, im["faults"], "imu.faults", &sc.faults));
  } else {
    sc.gyro.range = 450.0 * kDegToRad;
    sc.accel.range = 20.0 * kStandardGravity_mps2;
  }
  if (j.contains("gnss")) SINSID_TRY(ParseGnss(P, j["gnss"], "gnss", &sc.gnss, &sc.gnss_enabled));
  if (sc.gnss_enabled && !IsMultiple(sc.imu_rate_hz, sc.gnss.rate_hz))
    return P.Bad("gnss.rate_hz", "imu.rate_hz must be an integer multiple of gnss.rate_hz");
  if (j.contains("timing")) {
    const json& t = j["timing"];
    SINSID_TRY(P.Object(t, "timing", {"coarse_align_start_s", "fine_align_start_s", "navigation_start_s"}));
    double c = 0, f = 0, n = 0;
    SINSID_TRY(P.Num(t, "timing", "coarse_align_start_s", &c, 1.0, true));
    SINSID_TRY(P.Num(t, "timing", "fine_align_start_s", &f, 1.0, true));
    SINSID_TRY(P.Num(t, "timing", "navigation_start_s", &n, 1.0, true));
    if (!(c >= 0.0 && c <= f && f <= n)) return P.Bad("timing", "must satisfy 0 <= coarse <= fine <= navigation");
    sc.timing = io::TimingDiagram{SToNs(c), SToNs(f), SToNs(n), true};
  }
  if (j.contains("truth")) {
    SINSID_TRY(P.Object(j["truth"], "truth", {"rate_hz", "substeps"}));
    SINSID_TRY(P.Num(j["truth"], "truth", "rate_hz", &sc.truth_rate_hz));
    double sub = 0.0;
    SINSID_TRY(P.Num(j["truth"], "truth", "substeps", &sub));
    if (sub < 0.0 || sub > 64.0 || sub != std::floor(sub)) return P.Bad("truth.substeps", "expected an integer 0..64");
    sc.truth_substeps = static_cast<int>(sub);
  }
  if (!IsMultiple(sc.imu_rate_hz, sc.truth_rate_hz))
    return P.Bad("truth.rate_hz", "imu.rate_hz must be an integer multiple of truth.rate_hz");
  if (!j.contains("motion")) return P.Bad("motion", "missing (required)");
  {
    const json& m = j["motion"];
    SINSID_TRY(P.Object(m, "motion", {"transition_s", "segments"}));
    double tr = 1.0;
    SINSID_TRY(P.Num(m, "motion", "transition_s", &tr));
    if (!(tr > 0.0)) return P.Bad("motion.transition_s", "must be > 0");
    if (!m.contains("segments")) return P.Bad("motion.segments", "missing (required)");
    SINSID_TRY(ParseSegments(P, m["segments"], "motion.segments", tr, 0, &sc.segments));
    if (sc.segments.empty()) return P.Bad("motion.segments", "no segments");
  }
  const double dur = sc.duration_s();
  if (dur > 48 * 3600.0) return P.Bad("motion.segments", "total duration above 48 h");
  if (dur * sc.imu_rate_hz > 2e8) return P.Bad("imu.rate_hz", "more than 2e8 IMU samples");
  for (size_t i = 0; i < sc.faults.size(); ++i) {
    if (sc.faults[i].t_s >= dur)
      return P.Bad("imu.faults[" + std::to_string(i) + "].t_s", "after the end of the motion");
  }
  return sc;
}

Expected<Scenario> LoadScenarioFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path, "cannot open scenario file");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return BadInput(path, 0, "", std::string("invalid JSON: ") + e.what());
  }
  auto sc = ParseScenario(j, path);
  if (!sc) return sc.error();
  sc->source_path = path;
  sc->source_sha256 = Sha256Hex(text);
  return sc;
}

nlohmann::json ResolvedScenarioJson(const Scenario& s) {
  auto triad = [](const TriadErrorModel& m, bool gyro, bool inc) {
    const double bu = gyro ? kDegPerHToRadPerS : kUgToMps2;
    const std::string bn = gyro ? "deg_per_h" : "ug";
    const std::string si = gyro ? "radps" : "mps2";
    json t;
    t["calibration"] = sensor::ToJson(m.calibration, gyro ? sensor::TriadKind::kGyro : sensor::TriadKind::kAccel);
    t["calibration_si"] = {{"bias_" + si, V(m.calibration.bias)},
                           {"scale_factor", V(m.calibration.scale_factor)},
                           {"misalignment_rad", {V(m.calibration.misalignment.row(0)), V(m.calibration.misalignment.row(1)),
                                                 V(m.calibration.misalignment.row(2))}}};
    t["turn_on_bias_sigma_" + bn] = V(m.turn_on_bias_sigma, 1.0 / bu);
    t["turn_on_bias_sigma_" + si] = V(m.turn_on_bias_sigma);
    t["gauss_markov"] = {{"sigma_" + bn, V(m.gauss_markov.sigma, 1.0 / bu)},
                         {"sigma_" + si, V(m.gauss_markov.sigma)},
                         {"tau_s", V(m.gauss_markov.tau_s)}};
    if (gyro) {
      t["angle_random_walk_deg_per_sqrt_h"] = V(m.white_noise_density, 60.0 / kDegToRad);
      t["angle_random_walk_rad_per_sqrt_s"] = V(m.white_noise_density);
      t[inc ? "quantum_arcsec" : "quantum_deg_per_s"] = m.quantum / (inc ? kArcsecToRad : kDegToRad);
      t[inc ? "quantum_rad" : "quantum_radps"] = m.quantum;
      t["range_deg_per_s"] = m.range / kDegToRad;
      t["range_radps"] = m.range;
    } else {
      t["velocity_random_walk_ug_per_sqrt_hz"] = V(m.white_noise_density, 1.0 / kUgToMps2);
      t["velocity_random_walk_mps_per_sqrt_h"] = V(m.white_noise_density, 60.0);
      t["velocity_random_walk_mps2_per_sqrt_hz"] = V(m.white_noise_density);
      t[inc ? "quantum_mps" : "quantum_mps2"] = m.quantum;
      t["range_g"] = m.range / kStandardGravity_mps2;
      t["range_mps2"] = m.range;
    }
    return t;
  };
  json j;
  j["name"] = s.name;
  j["seed"] = s.seed;
  j["source"] = {{"path", s.source_path}, {"sha256", s.source_sha256}};
  j["start"] = {{"lat_deg", s.start.lat_rad * kRadToDeg}, {"lon_deg", s.start.lon_rad * kRadToDeg},
                {"lat_rad", s.start.lat_rad}, {"lon_rad", s.start.lon_rad}, {"h_m", s.start.h_m},
                {"heading_deg", s.start_heading_rad * kRadToDeg}, {"heading_rad", s.start_heading_rad}};
  j["earth_model"] = "WGS-84, Somigliana normal gravity with second-order free-air correction";
  json faults = json::array();
  for (const Fault& f : s.faults) {
    json o = {{"type", FaultKindName(f.kind)}, {"t_s", f.t_s}, {"duration_s", f.duration_s}};
    if (f.kind != FaultKind::kDropout) {
      o["sensor"] = f.sensor == SensorKind::kGyro ? "gyro" : "accel";
      o["axis"] = std::string(1, static_cast<char>('x' + f.axis));
    }
    if (f.kind == FaultKind::kSpike) {
      if (f.sensor == SensorKind::kGyro) {
        o["magnitude_deg_per_s"] = f.magnitude / kDegToRad;
        o["magnitude_radps"] = f.magnitude;
      } else {
        o["magnitude_mps2"] = f.magnitude;
      }
    }
    if (f.kind == FaultKind::kSaturation) o["sign"] = f.sign;
    faults.push_back(o);
  }
  j["imu"] = {{"rate_hz", s.imu_rate_hz},
              {"output", s.output_increments ? "increments" : "rates"},
              {"gyro", triad(s.gyro, true, s.output_increments)},
              {"accel", triad(s.accel, false, s.output_increments)},
              {"temperature", {{"start_degC", s.temperature.start_degC}, {"final_degC", s.temperature.final_degC},
                               {"tau_s", s.temperature.tau_s}, {"ramp_degC_per_h", s.temperature.ramp_degC_per_s * 3600.0},
                               {"ramp_degC_per_s", s.temperature.ramp_degC_per_s}}},
              {"faults", faults}};
  json outages = json::array();
  for (const TimeWindow& w : s.gnss.outages) outages.push_back({{"start_s", w.start_s}, {"end_s", w.end_s}});
  j["gnss"] = {{"enabled", s.gnss_enabled},
               {"rate_hz", s.gnss.rate_hz},
               {"position_sigma_enu_m", V(s.gnss.sigma_pos_enu_m)},
               {"velocity_sigma_enu_mps", V(s.gnss.sigma_vel_enu_mps)},
               {"velocity", s.gnss.has_velocity},
               {"lever_arm_b_m", V(s.gnss.lever_arm_b_m)},
               {"outages", outages},
               {"outliers", {{"probability", s.gnss.outlier_probability}, {"magnitude_m", s.gnss.outlier_magnitude_m}}}};
  if (s.gnss.urban) {
    j["gnss"]["urban"] = {{"start_s", s.gnss.urban_start_s}, {"end_s", std::min(s.gnss.urban_end_s, 1e12)},
                          {"mean_available_s", s.gnss.urban_mean_available_s},
                          {"mean_outage_s", s.gnss.urban_mean_outage_s}};
  }
  if (s.timing.present) {
    j["timing"] = {{"coarse_align_start_s", NsToS(s.timing.coarse_align_start_ns)},
                   {"fine_align_start_s", NsToS(s.timing.fine_align_start_ns)},
                   {"navigation_start_s", NsToS(s.timing.navigation_start_ns)}};
  }
  j["truth"] = {{"rate_hz", s.truth_rate_hz}, {"substeps", s.truth_substeps}};
  json segs = json::array();
  for (const Segment& g : s.segments) {
    json o = {{"type", SegmentKindName(g.kind)}, {"duration_s", g.duration_s}, {"transition_s", g.transition_s}};
    if (g.accel_mps2) o["accel_mps2"] = *g.accel_mps2;
    if (g.target_speed_mps) o["target_speed_mps"] = *g.target_speed_mps;
    if (g.yaw_rate_radps) o["yaw_rate_deg_per_s"] = *g.yaw_rate_radps * kRadToDeg, o["yaw_rate_radps"] = *g.yaw_rate_radps;
    if (g.turn_angle_rad) o["angle_deg"] = *g.turn_angle_rad * kRadToDeg, o["angle_rad"] = *g.turn_angle_rad;
    if (g.pitch_rad) o["pitch_deg"] = *g.pitch_rad * kRadToDeg, o["pitch_rad"] = *g.pitch_rad;
    if (g.vertical_rate_mps) o["vertical_rate_mps"] = *g.vertical_rate_mps;
    if (g.roll_rad) o["roll_deg"] = *g.roll_rad * kRadToDeg, o["roll_rad"] = *g.roll_rad;
    segs.push_back(o);
  }
  j["motion"] = {{"segments", segs}, {"duration_s", s.duration_s()}};
  return j;
}

Scenario PerfectScenario(const io::GeodeticPosition& start, double heading_rad, double imu_rate_hz,
                         std::vector<Segment> segments) {
  Scenario s;
  s.name = "perfect";
  s.start = start;
  s.start_heading_rad = heading_rad;
  s.imu_rate_hz = imu_rate_hz;
  s.gyro.range = 450.0 * kDegToRad;
  s.accel.range = 20.0 * kStandardGravity_mps2;
  s.gnss.sigma_pos_enu_m.setZero();
  s.gnss.sigma_vel_enu_mps.setZero();
  s.truth_rate_hz = 1.0;
  s.segments = std::move(segments);
  return s;
}

}  // namespace sinsid::sim
