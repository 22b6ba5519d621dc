// Parameter names, units and their place in ReplayConfig
// (include/sinsid/ident/parameters.hpp).
#include "sinsid/ident/parameters.hpp"
#include "sinsid/replay/preset.hpp"

#include <algorithm>
#include <cmath>
#include <set>

namespace sinsid::ident {
namespace {

using replay::ReplayConfig;

enum Q : int {
  kDriftTau,        // gyro.*.drift_tau_s            filter.gyro_bias.alpha = 1/tau
  kDriftSigma,      // gyro.*.drift_sigma_deg_per_h  filter.gyro_bias.sigma
  kBiasTau,         // accel.*.bias_tau_s
  kBiasSigma,       // accel.*.bias_sigma_ug
  kArw,             // gyro.*.arw_deg_per_sqrt_h
  kVrw,             // accel.*.vrw_ug_per_sqrt_hz
  kGyroTurnOn,      // gyro.*.turn_on_bias_deg_per_h  calibration.gyro.bias
  kAccelTurnOn,     // accel.*.turn_on_bias_ug
  kGyroSf,          // gyro.*.scale_factor_ppm
  kAccelSf,         // accel.*.scale_factor_ppm
  kGyroMis,         // gyro.i.misalignment_j_arcsec   calibration.gyro.misalignment(i, j)
  kAccelMis,        // accel.i.misalignment_j_arcsec
  kGyroThermal,     // gyro.*.bias_thermal_deg_per_h_per_degC (first-order coefficient)
  kAccelThermal,    // accel.*.bias_thermal_ug_per_degC
  kGnssSigmaScale,  // gnss.all.sigma_scale
  kLeverArm,        // gnss.*.lever_arm_m (body axes)
  kTimeOffset,      // gnss.all.time_offset_ms
};

struct Row {
  const char* sensor;
  const char* quantity;
  int q;
  const char* unit;
  Transform t;
  ParamClass cls;
  double lower, upper, typical, prior_sigma;
  bool axis_all_only;  // only "all" is meaningful
  const char* description;
};

// Bounds: physical limits for navigation to tactical grade units (a drift
// correlation time below 30 s is white noise, not a drift). prior_sigma: the
// default 1-sigma prior around the factory value when neither the config
// (calibration KEY_sigma) nor --priors / --param-config states one; relative
// (the sigma of ln value) for log parameters. They are wide on purpose: a
// prior must cover every unit it is applied to, or the posterior is biased.
constexpr Transform L = Transform::kLog, N = Transform::kLinear;
constexpr ParamClass S = ParamClass::kStochastic, D = ParamClass::kDeterministic;
const Row kRows[] = {
    {"gyro", "drift_tau_s", kDriftTau, "s", L, S, 30.0, 1e5, 1, 1.5, false,
     "correlation time tau = 1/alpha of the gyro drift Gauss-Markov process, Eq. (9)"},
    {"gyro", "drift_sigma_deg_per_h", kDriftSigma, "deg/h", L, S, 1e-3, 1e3, 1, 1.0, false,
     "stationary standard deviation sigma of the gyro drift, Eq. (9)-(10)"},
    {"accel", "bias_tau_s", kBiasTau, "s", L, S, 30.0, 1e5, 1, 1.5, false,
     "correlation time tau = 1/alpha of the accelerometer bias Gauss-Markov process"},
    {"accel", "bias_sigma_ug", kBiasSigma, "ug", L, S, 0.1, 1e5, 1, 1.0, false,
     "stationary standard deviation sigma of the accelerometer bias"},
    {"gyro", "arw_deg_per_sqrt_h", kArw, "deg/sqrt(h)", L, S, 1e-5, 10.0, 1, 1.0, false, "gyro angle random walk"},
    {"accel", "vrw_ug_per_sqrt_hz", kVrw, "ug/sqrt(Hz)", L, S, 0.01, 1e4, 1, 1.0, false,
     "accelerometer velocity random walk"},
    {"gyro", "turn_on_bias_deg_per_h", kGyroTurnOn, "deg/h", N, D, -3600.0, 3600.0, 1.0, 1.0, false,
     "gyro bias b of the calibration model y = K x + b (this run's turn-on bias)"},
    {"accel", "turn_on_bias_ug", kAccelTurnOn, "ug", N, D, -1e5, 1e5, 100.0, 1000.0, false,
     "accelerometer bias b of the calibration model y = K x + b"},
    {"gyro", "scale_factor_ppm", kGyroSf, "ppm", N, D, -1e5, 1e5, 100.0, 1000.0, false,
     "gyro scale-factor error (diagonal of K - I)"},
    {"accel", "scale_factor_ppm", kAccelSf, "ppm", N, D, -1e5, 1e5, 100.0, 1000.0, false,
     "accelerometer scale-factor error (diagonal of K - I)"},
    {"gyro", "misalignment_J_arcsec", kGyroMis, "arcsec", N, D, -3600.0, 3600.0, 30.0, 300.0, false,
     "gyro axis misalignment: sensitivity of sensor axis AXIS to body axis J, K(AXIS, J)"},
    {"accel", "misalignment_J_arcsec", kAccelMis, "arcsec", N, D, -3600.0, 3600.0, 30.0, 300.0, false,
     "accelerometer axis misalignment: sensitivity of sensor axis AXIS to body axis J, K(AXIS, J)"},
    {"gyro", "bias_thermal_deg_per_h_per_degC", kGyroThermal, "deg/h/degC", N, D, -100.0, 100.0, 0.01, 0.1, false,
     "first-order thermal coefficient c1 of the gyro bias, b(T) = b + c1 (T - T0)"},
    {"accel", "bias_thermal_ug_per_degC", kAccelThermal, "ug/degC", N, D, -1e4, 1e4, 10.0, 50.0, false,
     "first-order thermal coefficient c1 of the accelerometer bias"},
    {"gnss", "sigma_scale", kGnssSigmaScale, "1", L, S, 0.05, 20.0, 1, 1.0, true,
     "factor on the GNSS position and velocity standard deviations"},
    {"gnss", "lever_arm_m", kLeverArm, "m", N, D, -50.0, 50.0, 0.1, 1.0, false,
     "GNSS antenna lever arm from the IMU, body axis AXIS"},
    {"gnss", "time_offset_ms", kTimeOffset, "ms", N, D, -1000.0, 1000.0, 10.0, 100.0, true,
     "IMU-GNSS time offset: a fix stamped t was taken at IMU time t + offset"},
};

const char* kAxes[] = {"x", "y", "z", "all"};

double& Component(Vec3& v, int axis) { return v[axis]; }

// Read a Vec3 field: axis 0..2, or the mean for "all".
double Read(const Vec3& v, int axis) { return axis == 3 ? v.mean() : v[axis]; }
void Write(Vec3* v, int axis, double x) {
  if (axis == 3) {
    v->setConstant(x);
  } else {
    Component(*v, axis) = x;
  }
}

Vec3& Thermal1(std::vector<Vec3>* c) {
  if (c->empty()) c->push_back(Vec3::Zero());
  return (*c)[0];
}

}  // namespace

std::vector<ParameterDef> AllParameterDefs() {
  std::vector<ParameterDef> out;
  for (const Row& r : kRows) {
    for (int a = r.axis_all_only ? 3 : 0; a < 4; ++a) {
      const std::string q = r.quantity;
      const bool mis = r.q == kGyroMis || r.q == kAccelMis;
      if (mis && a == 3) continue;
      for (int j = 0; j < (mis ? 3 : 1); ++j) {
        if (mis && j == a) continue;
        std::string qq = q;
        if (mis) qq = "misalignment_" + std::string(kAxes[j]) + "_arcsec";
        ParameterDef d;
        d.name = std::string(r.sensor) + "." + kAxes[a] + "." + qq;
        d.unit = r.unit;
        d.description = r.description;
        d.transform = r.t;
        d.cls = r.cls;
        d.lower = r.lower;
        d.upper = r.upper;
        d.typical = r.typical;
        d.prior_sigma = r.prior_sigma;
        d.axis = a;
        d.quantity = r.q * 4 + (mis ? j : 0);
        out.push_back(d);
      }
    }
  }
  return out;
}

Expected<ParameterDef> LookupParameter(const std::string& name) {
  for (const ParameterDef& d : AllParameterDefs()) {
    if (d.name == name) return d;
  }
  return Error{ErrorCode::kBadUsage, "parameters", 0, name,
               "unknown parameter (SENSOR.AXIS.QUANTITY, e.g. gyro.all.drift_tau_s, accel.x.bias_sigma_ug, "
               "gyro.y.scale_factor_ppm, accel.z.misalignment_x_arcsec; `sinsid identify --list-params` lists all)"};
}

double GetValue(const ParameterDef& p, const ReplayConfig& c) {
  const int a = p.axis, q = p.quantity / 4, j = p.quantity % 4;
  const auto& f = c.filter;
  const auto& cal = c.calibration;
  auto tau = [&](const Vec3& alpha) {
    if (a == 3) return 1.0 / alpha.mean();
    return 1.0 / alpha[a];
  };
  switch (q) {
    case kDriftTau: return tau(f.gyro_bias.alpha_per_s);
    case kDriftSigma: return Read(f.gyro_bias.sigma, a) / kDegPerHToRadPerS;
    case kBiasTau: return tau(f.accel_bias.alpha_per_s);
    case kBiasSigma: return Read(f.accel_bias.sigma, a) / kUgToMps2;
    case kArw: return Read(f.gyro_arw_rad_per_sqrt_s, a) * kRadToDeg * 60.0;  // rad/sqrt(s) -> deg/sqrt(h)
    case kVrw: return Read(f.accel_vrw_mps_per_sqrt_s, a) / kUgToMps2;        // m/s^2/sqrt(Hz) -> ug/sqrt(Hz)
    case kGyroTurnOn: return Read(cal.gyro.bias, a) / kDegPerHToRadPerS;
    case kAccelTurnOn: return Read(cal.accel.bias, a) / kUgToMps2;
    case kGyroSf: return Read(cal.gyro.scale_factor, a) * 1e6;
    case kAccelSf: return Read(cal.accel.scale_factor, a) * 1e6;
    case kGyroMis: return cal.gyro.misalignment(a, j) / kArcsecToRad;
    case kAccelMis: return cal.accel.misalignment(a, j) / kArcsecToRad;
    case kGyroThermal:
      return (cal.gyro.bias_thermal.empty() ? 0.0 : Read(cal.gyro.bias_thermal[0], a)) / kDegPerHToRadPerS;
    case kAccelThermal:
      return (cal.accel.bias_thermal.empty() ? 0.0 : Read(cal.accel.bias_thermal[0], a)) / kUgToMps2;
    case kGnssSigmaScale: return f.gnss.sigma_scale;
    case kLeverArm: return Read(c.lever_arm_b_m, a);
    case kTimeOffset: return c.gnss_time_offset_s * 1e3;
    default: return 0.0;
  }
}

void SetValue(const ParameterDef& p, double v, ReplayConfig* c) {
  const int a = p.axis, q = p.quantity / 4, j = p.quantity % 4;
  auto& f = c->filter;
  auto& cal = c->calibration;
  switch (q) {
    case kDriftTau: Write(&f.gyro_bias.alpha_per_s, a, 1.0 / v); break;
    case kDriftSigma: Write(&f.gyro_bias.sigma, a, v * kDegPerHToRadPerS); break;
    case kBiasTau: Write(&f.accel_bias.alpha_per_s, a, 1.0 / v); break;
    case kBiasSigma: Write(&f.accel_bias.sigma, a, v * kUgToMps2); break;
    case kArw: Write(&f.gyro_arw_rad_per_sqrt_s, a, v / (kRadToDeg * 60.0)); break;
    case kVrw: Write(&f.accel_vrw_mps_per_sqrt_s, a, v * kUgToMps2); break;
    case kGyroTurnOn: Write(&cal.gyro.bias, a, v * kDegPerHToRadPerS); break;
    case kAccelTurnOn: Write(&cal.accel.bias, a, v * kUgToMps2); break;
    case kGyroSf: Write(&cal.gyro.scale_factor, a, v * 1e-6); break;
    case kAccelSf: Write(&cal.accel.scale_factor, a, v * 1e-6); break;
    case kGyroMis: cal.gyro.misalignment(a, j) = v * kArcsecToRad; break;
    case kAccelMis: cal.accel.misalignment(a, j) = v * kArcsecToRad; break;
    case kGyroThermal: Write(&Thermal1(&cal.gyro.bias_thermal), a, v * kDegPerHToRadPerS); break;
    case kAccelThermal: Write(&Thermal1(&cal.accel.bias_thermal), a, v * kUgToMps2); break;
    case kGnssSigmaScale: f.gnss.sigma_scale = v; break;
    case kLeverArm:
      c->lever_arm_override = true;
      Write(&c->lever_arm_b_m, a, v);
      break;
    case kTimeOffset: c->gnss_time_offset_s = v * 1e-3; break;
    default: break;
  }
}

bool IsTurnOnBias(const ParameterDef& p) {
  const int q = p.quantity / 4;
  return q == kGyroTurnOn || q == kAccelTurnOn;
}

double StatedSigma(const ParameterDef& p, const ReplayConfig& c) {
  const int a = p.axis, q = p.quantity / 4, j = p.quantity % 4;
  const auto& cal = c.calibration;
  // "all": stated only when the three axes state one; then their mean.
  auto read = [a](const Vec3& v, double unit) {
    const double s = a != 3 ? v[a] : ((v.array() >= 0).all() ? v.mean() : -1.0);
    return s >= 0 ? s / unit : -1.0;
  };
  auto mis = [](double s) { return s >= 0 ? s / kArcsecToRad : -1.0; };
  switch (q) {
    case kGyroTurnOn: return read(cal.gyro.bias_sigma, kDegPerHToRadPerS);
    case kAccelTurnOn: return read(cal.accel.bias_sigma, kUgToMps2);
    case kGyroSf: return read(cal.gyro.scale_factor_sigma, 1e-6);
    case kAccelSf: return read(cal.accel.scale_factor_sigma, 1e-6);
    case kGyroMis: return mis(cal.gyro.misalignment_sigma(a, j));
    case kAccelMis: return mis(cal.accel.misalignment_sigma(a, j));
    default: return -1.0;
  }
}

void SetStatedSigma(const ParameterDef& p, double sigma, ReplayConfig* c) {
  const int a = p.axis, q = p.quantity / 4, j = p.quantity % 4;
  auto& cal = c->calibration;
  switch (q) {
    case kGyroTurnOn: Write(&cal.gyro.bias_sigma, a, sigma * kDegPerHToRadPerS); break;
    case kAccelTurnOn: Write(&cal.accel.bias_sigma, a, sigma * kUgToMps2); break;
    case kGyroSf: Write(&cal.gyro.scale_factor_sigma, a, sigma * 1e-6); break;
    case kAccelSf: Write(&cal.accel.scale_factor_sigma, a, sigma * 1e-6); break;
    case kGyroMis: cal.gyro.misalignment_sigma(a, j) = sigma * kArcsecToRad; break;
    case kAccelMis: cal.accel.misalignment_sigma(a, j) = sigma * kArcsecToRad; break;
    default: break;
  }
}

double ToSolver(const Parameter& p, double value) {
  return p.def.transform == Transform::kLog ? std::log(value) : value / p.def.typical;
}
double FromSolver(const Parameter& p, double u) {
  return p.def.transform == Transform::kLog ? std::exp(u) : u * p.def.typical;
}
double ValuePerSolverUnit(const Parameter& p, double u) {
  return p.def.transform == Transform::kLog ? std::exp(u) : p.def.typical;
}

Expected<std::vector<std::string>> ExpandParameterList(const std::string& list) {
  std::vector<std::string> out;
  auto add_axes = [&](const std::string& sensor, const std::string& q, bool all) {
    if (all) {
      out.push_back(sensor + ".all." + q);
    } else {
      for (const char* a : {"x", "y", "z"}) out.push_back(sensor + "." + a + "." + q);
    }
  };
  size_t pos = 0;
  while (pos <= list.size()) {
    const size_t e = std::min(list.find(',', pos), list.size());
    std::string tok = list.substr(pos, e - pos);
    pos = e + 1;
    tok.erase(std::remove_if(tok.begin(), tok.end(), [](char ch) { return ch == ' ' || ch == '\t'; }), tok.end());
    if (tok.empty()) {
      if (e >= list.size()) break;
      continue;
    }
    std::string suffix;
    if (const size_t c = tok.find(':'); c != std::string::npos) {
      suffix = tok.substr(c);
      tok = tok.substr(0, c);
      if (suffix != ":per_drive" && suffix != ":shared") {
        return Error{ErrorCode::kBadUsage, "parameters", 0, tok + suffix, "unknown suffix (:per_drive or :shared)"};
      }
    }
    const size_t before = out.size();
    if (tok == "gm") {
      out.insert(out.end(), {"gyro.all.drift_tau_s", "gyro.all.drift_sigma_deg_per_h", "accel.all.bias_tau_s",
                             "accel.all.bias_sigma_ug"});
    } else if (tok == "stochastic") {
      out.insert(out.end(), {"gyro.all.drift_tau_s", "gyro.all.drift_sigma_deg_per_h", "accel.all.bias_tau_s",
                             "accel.all.bias_sigma_ug", "gyro.all.arw_deg_per_sqrt_h", "accel.all.vrw_ug_per_sqrt_hz"});
    } else if (tok == "biases") {
      add_axes("gyro", "turn_on_bias_deg_per_h", false);
      add_axes("accel", "turn_on_bias_ug", false);
    } else if (tok == "scale_factors") {
      add_axes("gyro", "scale_factor_ppm", false);
      add_axes("accel", "scale_factor_ppm", false);
    } else if (tok == "misalignments") {
      // A common rotation of both triads only turns the body frame (the
      // alignment absorbs it): no drive determines it. The body frame is
      // therefore fixed by the accelerometer triad (x along accel x, y in the
      // accel x-y plane: K_accel upper triangle x_y, x_z, y_z = 0, the
      // convention of Tedaldi et al. 2014 / imu_tk), and the group holds the
      // nine misalignments that remain (docs/identification.md section 1).
      for (const char* s : {"gyro", "accel"}) {
        for (int i = 0; i < 3; ++i) {
          for (int j = 0; j < 3; ++j) {
            if (i == j || (std::string(s) == "accel" && j > i)) continue;
            out.push_back(std::string(s) + "." + kAxes[i] + ".misalignment_" + kAxes[j] + "_arcsec");
          }
        }
      }
    } else {
      auto d = LookupParameter(tok);
      if (!d) return d.error();
      out.push_back(tok);
    }
    for (size_t i = before; i < out.size(); ++i) out[i] += suffix;
    if (e >= list.size()) break;
  }
  // Duplicates and overlaps ("all" together with one axis of the same quantity).
  std::set<std::string> seen;
  for (const std::string& n : out) {
    const std::string base = n.substr(0, n.find(':'));
    if (!seen.insert(base).second) return Error{ErrorCode::kBadUsage, "parameters", 0, base, "listed twice"};
  }
  for (const std::string& n : seen) {
    const size_t d1 = n.find('.'), d2 = n.find('.', d1 + 1);
    const std::string sensor = n.substr(0, d1), axis = n.substr(d1 + 1, d2 - d1 - 1), q = n.substr(d2 + 1);
    if (axis != "all") continue;
    for (const char* a : {"x", "y", "z"}) {
      if (seen.count(sensor + "." + a + "." + q)) {
        return Error{ErrorCode::kBadUsage, "parameters", 0, n,
                     "overlaps " + sensor + "." + a + "." + q + " (a shared value and a per-axis value of one quantity)"};
      }
    }
  }
  if (out.empty()) return Error{ErrorCode::kBadUsage, "parameters", 0, "", "empty parameter list"};
  return out;
}

Expected<std::vector<Parameter>> BindParameters(const std::vector<std::string>& names, const ReplayConfig& start) {
  std::vector<Parameter> out;
  for (const std::string& n : names) {
    const size_t c = n.find(':');
    auto d = LookupParameter(n.substr(0, c));
    if (!d) return d.error();
    Parameter p;
    p.def = *d;
    const std::string suffix = c == std::string::npos ? "" : n.substr(c);
    // One value over all drives unless ":per_drive". Each run's own initial
    // bias is the filter's Gauss-Markov state (initial covariance: the
    // stationary sigma^2 of the model evaluated), which the likelihood
    // marginalizes; a free per-drive turn-on bias would take that level out of
    // every run and bias the GM sigma low (docs/identification.md section 4).
    p.per_drive = suffix == ":per_drive";
    p.factory = GetValue(p.def, start);
    if (!std::isfinite(p.factory) || (p.def.transform == Transform::kLog && !(p.factory > 0))) {
      return Error{ErrorCode::kBadUsage, "parameters", 0, p.def.name,
                   "starting value " + std::to_string(p.factory) + " is not usable (log parameters need a value > 0)"};
    }
    // An IMU preset (ReplayConfig::preset) sets the default priors of the
    // deterministic errors and the GM correlation-time bounds of its grade.
    if (const replay::ImuPreset* g = start.preset.empty() ? nullptr : replay::FindImuPreset(start.preset)) {
      const int q = p.def.quantity / 4;
      if (q == kGyroTurnOn) {
        p.def.prior_sigma = g->prior_gyro_turn_on_deg_per_h;
        p.def.lower = -g->gyro_turn_on_bound_deg_per_h;
        p.def.upper = g->gyro_turn_on_bound_deg_per_h;
      } else if (q == kAccelTurnOn) {
        p.def.prior_sigma = g->prior_accel_turn_on_ug;
      } else if (q == kGyroSf || q == kAccelSf) {
        p.def.prior_sigma = g->prior_scale_factor_ppm;
      } else if (q == kGyroMis || q == kAccelMis) {
        p.def.prior_sigma = g->prior_misalignment_arcsec;
      } else if (q == kDriftTau || q == kBiasTau) {
        p.def.lower = g->tau_lower_s;
        p.def.upper = g->tau_upper_s;
      } else if (q == kDriftSigma) {
        p.def.upper = std::max(p.def.upper, 10.0 * g->gyro_drift_sigma_deg_per_h);
      }
    }
    p.lower = std::min(p.def.lower, p.factory);
    p.upper = std::max(p.def.upper, p.factory);
    // Every parameter has a proper prior around its factory value: the
    // stated sigma of the factory calibration, else the default of its
    // quantity (ApplyParameterOverrides and --priors may replace it).
    if (const double s = StatedSigma(p.def, start); s > 0) {
      p.prior = Prior{p.factory, s, "factory"};
    } else {
      const double s0 = p.def.transform == Transform::kLog ? p.def.prior_sigma * p.factory : p.def.prior_sigma;
      p.prior = Prior{p.factory, s0, "default"};
    }
    out.push_back(p);
  }
  return out;
}

Status ApplyParameterOverrides(const nlohmann::json& j, const std::string& where, std::vector<Parameter>* params) {
  auto find = [&](const std::string& name) -> Parameter* {
    for (auto& p : *params) {
      if (p.def.name == name) return &p;
    }
    return nullptr;
  };
  auto bad = [&](const std::string& key, const std::string& msg) {
    return Status(Error{ErrorCode::kBadUsage, where, 0, key, msg});
  };
  try {
    if (j.contains("priors") && j["priors"].is_array()) {
      // noise-priors.json of `sinsid allan`: names not in the parameter set are ignored.
      for (const auto& e : j["priors"]) {
        Parameter* p = find(e.at("name").get<std::string>());
        if (p == nullptr) continue;
        p->prior = Prior{e.at("value").get<double>(), e.at("sigma").get<double>(), e.value("source", "allan")};
      }
      return {};
    }
    if (!j.is_object()) return bad("", "expected an object of parameter names");
    for (const auto& [name, o] : j.items()) {
      Parameter* p = find(name);
      if (p == nullptr) return bad(name, "not in the identified parameter set");
      for (const auto& [k, v] : o.items()) {
        if (k == "lower") {
          p->lower = v.get<double>();
        } else if (k == "upper") {
          p->upper = v.get<double>();
        } else if (k == "hold_sigma") {
          p->def.hold_sigma = v.get<double>();
          if (!(p->def.hold_sigma > 0)) return bad(name + ".hold_sigma", "must be > 0");
        } else if (k == "per_drive") {
          p->per_drive = v.get<bool>();
        } else if (k == "prior") {
          Prior pr{v.at("value").get<double>(), v.at("sigma").get<double>(), v.value("source", "config")};
          if (!(pr.sigma > 0)) return bad(name + ".prior.sigma", "must be > 0");
          p->prior = pr;
        } else {
          return bad(name + "." + k, "unknown key (lower, upper, per_drive, prior, hold_sigma)");
        }
      }
      if (!(p->lower < p->upper)) return bad(name, "needs lower < upper");
      if (p->def.transform == Transform::kLog && !(p->lower > 0)) return bad(name + ".lower", "must be > 0 (log parameter)");
      if (p->factory < p->lower || p->factory > p->upper) return bad(name, "starting value outside [lower, upper]");
    }
  } catch (const nlohmann::json::exception& e) {
    return bad("", std::string("bad value: ") + e.what());
  }
  return {};
}

}  // namespace sinsid::ident
