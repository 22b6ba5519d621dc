// EskfConfig: validation and JSON with edge units.
#include <cmath>
#include <set>

#include "sinsid/filter/config.hpp"

namespace sinsid::filter {

GaussMarkov3 GaussMarkov3::FromTau(const Vec3& sigma, const Vec3& tau_s) {
  GaussMarkov3 g;
  g.sigma = sigma;
  for (int i = 0; i < 3; ++i) g.alpha_per_s(i) = (std::isfinite(tau_s(i)) && tau_s(i) > 0.0) ? 1.0 / tau_s(i) : 0.0;
  return g;
}

GaussMarkovDiscrete DiscretizeGaussMarkov(double sigma, double alpha_per_s, double dt_s) {
  // Exact solution of Eq. (9) over dt: phi = e^{-alpha dt}, q = sigma^2 (1 - e^{-2 alpha dt}).
  const double phi = std::exp(-alpha_per_s * dt_s);
  return {.phi = phi, .q = sigma * sigma * (-std::expm1(-2.0 * alpha_per_s * dt_s))};
}

namespace {

bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}
bool PositiveFinite(const Vec3& v) { return v.allFinite() && (v.array() > 0.0).all(); }
bool NonNegativeFinite(const Vec3& v) { return v.allFinite() && (v.array() >= 0.0).all(); }

}  // namespace

bool EskfConfig::IsValid(std::string* why) const {
  if (!NonNegativeFinite(gyro_arw_rad_per_sqrt_s)) return Fail(why, "gyro_arw must be finite and >= 0");
  if (!NonNegativeFinite(accel_vrw_mps_per_sqrt_s)) return Fail(why, "accel_vrw must be finite and >= 0");
  const std::pair<const char*, const GaussMarkov3*> gms[] = {
      {"gyro_bias", &gyro_bias}, {"accel_bias", &accel_bias}, {"gyro_scale", &gyro_scale}, {"accel_scale", &accel_scale}};
  for (const auto& [name, gm] : gms) {
    if (!PositiveFinite(gm->sigma)) return Fail(why, std::string(name) + ".sigma must be finite and > 0");
    if (!NonNegativeFinite(gm->alpha_per_s)) return Fail(why, std::string(name) + ".alpha must be finite and >= 0");
  }
  if (!(gyro_misalignment_sigma_rad > 0.0 && std::isfinite(gyro_misalignment_sigma_rad)))
    return Fail(why, "gyro_misalignment_sigma must be finite and > 0");
  if (!(accel_misalignment_sigma_rad > 0.0 && std::isfinite(accel_misalignment_sigma_rad)))
    return Fail(why, "accel_misalignment_sigma must be finite and > 0");
  if (!PositiveFinite(lever_arm_sigma_m)) return Fail(why, "lever_arm_sigma must be finite and > 0");
  if (!PositiveFinite(initial_pos_sigma_enu_m)) return Fail(why, "initial_pos_sigma must be finite and > 0");
  if (!PositiveFinite(initial_vel_sigma_enu_mps)) return Fail(why, "initial_vel_sigma must be finite and > 0");
  if (!PositiveFinite(initial_att_sigma_rad)) return Fail(why, "initial_att_sigma must be finite and > 0");
  if (!R_b_s.allFinite() || !(R_b_s * R_b_s.transpose()).isApprox(Mat3::Identity(), 1e-9) || R_b_s.determinant() < 0.0)
    return Fail(why, "R_b_s must be a rotation matrix");
  if (!lever_arm_b_m.allFinite() || lever_arm_b_m.norm() > 100.0) return Fail(why, "lever_arm_b_m must be finite, |l| <= 100 m");
  if (!(covariance_dt_s > 0.0 && covariance_dt_s <= 10.0)) return Fail(why, "covariance_dt_s must be in (0, 10] s");
  if (!PositiveFinite(gnss.pos_sigma_enu_m)) return Fail(why, "gnss.pos_sigma must be finite and > 0");
  if (!PositiveFinite(gnss.vel_sigma_enu_mps)) return Fail(why, "gnss.vel_sigma must be finite and > 0");
  if (!(gnss.sigma_scale > 0.0 && std::isfinite(gnss.sigma_scale))) return Fail(why, "gnss.sigma_scale must be > 0");
  if (!(gnss.chi2_threshold > 0.0 && std::isfinite(gnss.chi2_threshold)))
    return Fail(why, "gnss.chi2_threshold must be finite and > 0");
  if (!(min_variance > 0.0 && min_variance < 1e-6)) return Fail(why, "min_variance must be in (0, 1e-6)");
  return true;
}

// ---------------------------------------------------------------- JSON ----
namespace {

constexpr double kArwUnit = kDegToRad / 60.0;  // deg/sqrt(h) -> rad/sqrt(s)
constexpr double kVrwUnit = kUgToMps2;         // ug/sqrt(Hz) -> m/s^2/sqrt(Hz) = m/s/sqrt(s)

nlohmann::json V(const Vec3& v, double unit) { return {v.x() / unit, v.y() / unit, v.z() / unit}; }
nlohmann::json Tau(const Vec3& alpha) {
  nlohmann::json j = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    if (alpha(i) > 0.0) j.push_back(1.0 / alpha(i));
    else j.push_back(nullptr);  // random constant
  }
  return j;
}

const char* ActionName(RobustAction a) {
  switch (a) {
    case RobustAction::kNone: return "none";
    case RobustAction::kReject: return "reject";
    case RobustAction::kInflate: return "inflate";
  }
  return "reject";
}

class Reader {
 public:
  Reader(const nlohmann::json& j, std::string where) : j_(j), where_(std::move(where)) {}
  Status Keys(const std::set<std::string>& allowed) const {
    if (!j_.is_object()) return BadInput(where_, 0, "", "expected a JSON object");
    for (const auto& [k, v] : j_.items())
      if (!allowed.count(k)) return BadInput(where_, 0, k, "unknown key");
    return {};
  }
  // Vec3 from a number (all axes) or a 3-array; scaled by unit.
  Status Vec(const char* key, double unit, Vec3* out) const {
    if (!j_.contains(key)) return {};
    const auto& v = j_.at(key);
    if (v.is_number()) { *out = Vec3::Constant(v.get<double>() * unit); return {}; }
    if (!v.is_array() || v.size() != 3) return BadInput(where_, 0, key, "expected a number or an array of 3 numbers");
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number()) return BadInput(where_, 0, key, "expected numbers");
      (*out)(i) = v[i].get<double>() * unit;
    }
    return {};
  }
  // tau_s per axis: number, null (random constant) or 3-array of those -> alpha.
  Status TauAlpha(const char* key, Vec3* alpha) const {
    if (!j_.contains(key)) return {};
    const auto& v = j_.at(key);
    auto one = [&](const nlohmann::json& x, double* a) -> Status {
      if (x.is_null()) { *a = 0.0; return {}; }
      if (!x.is_number() || !(x.get<double>() > 0.0)) return BadInput(where_, 0, key, "tau_s must be > 0 or null");
      *a = 1.0 / x.get<double>();
      return {};
    };
    if (v.is_array()) {
      if (v.size() != 3) return BadInput(where_, 0, key, "expected 3 values");
      for (int i = 0; i < 3; ++i)
        if (Status s = one(v[i], &(*alpha)(i)); !s) return s;
      return {};
    }
    double a = 0.0;
    if (Status s = one(v, &a); !s) return s;
    *alpha = Vec3::Constant(a);
    return {};
  }
  Status Num(const char* key, double unit, double* out) const {
    if (!j_.contains(key)) return {};
    if (!j_.at(key).is_number()) return BadInput(where_, 0, key, "expected a number");
    *out = j_.at(key).get<double>() * unit;
    return {};
  }
  Status Bool(const char* key, bool* out) const {
    if (!j_.contains(key)) return {};
    if (!j_.at(key).is_boolean()) return BadInput(where_, 0, key, "expected true/false");
    *out = j_.at(key).get<bool>();
    return {};
  }
  const std::string& where() const { return where_; }

 private:
  const nlohmann::json& j_;
  std::string where_;
};

#define SINSID_TRY(expr)          \
  do {                            \
    if (Status s_ = (expr); !s_)  \
      return s_.error();          \
  } while (0)

}  // namespace

nlohmann::json ToJson(const EskfConfig& c) {
  nlohmann::json j;
  j["gyro_arw_deg_per_sqrt_h"] = V(c.gyro_arw_rad_per_sqrt_s, kArwUnit);
  j["accel_vrw_ug_per_sqrt_hz"] = V(c.accel_vrw_mps_per_sqrt_s, kVrwUnit);
  j["gyro_bias_sigma_deg_per_h"] = V(c.gyro_bias.sigma, kDegPerHToRadPerS);
  j["gyro_bias_tau_s"] = Tau(c.gyro_bias.alpha_per_s);
  j["accel_bias_sigma_ug"] = V(c.accel_bias.sigma, kUgToMps2);
  j["accel_bias_tau_s"] = Tau(c.accel_bias.alpha_per_s);
  j["gyro_scale_sigma_ppm"] = V(c.gyro_scale.sigma, 1e-6);
  j["gyro_scale_tau_s"] = Tau(c.gyro_scale.alpha_per_s);
  j["accel_scale_sigma_ppm"] = V(c.accel_scale.sigma, 1e-6);
  j["accel_scale_tau_s"] = Tau(c.accel_scale.alpha_per_s);
  j["gyro_misalignment_sigma_arcsec"] = c.gyro_misalignment_sigma_rad / kArcsecToRad;
  j["accel_misalignment_sigma_arcsec"] = c.accel_misalignment_sigma_rad / kArcsecToRad;
  j["lever_arm_sigma_m"] = V(c.lever_arm_sigma_m, 1.0);
  j["initial_pos_sigma_enu_m"] = V(c.initial_pos_sigma_enu_m, 1.0);
  j["initial_vel_sigma_enu_mps"] = V(c.initial_vel_sigma_enu_mps, 1.0);
  j["initial_att_sigma_deg"] = V(c.initial_att_sigma_rad, kDegToRad);
  j["lever_arm_b_m"] = V(c.lever_arm_b_m, 1.0);
  j["covariance_rate_hz"] = 1.0 / c.covariance_dt_s;
  j["decay_sensor_estimates"] = c.decay_sensor_estimates;
  j["min_variance"] = c.min_variance;
  nlohmann::json g;
  g["use_epoch_sigmas"] = c.gnss.use_epoch_sigmas;
  g["pos_sigma_enu_m"] = V(c.gnss.pos_sigma_enu_m, 1.0);
  g["vel_sigma_enu_mps"] = V(c.gnss.vel_sigma_enu_mps, 1.0);
  g["sigma_scale"] = c.gnss.sigma_scale;
  g["use_position"] = c.gnss.use_position;
  g["use_velocity"] = c.gnss.use_velocity;
  g["robust_action"] = ActionName(c.gnss.action);
  g["chi2_threshold"] = c.gnss.chi2_threshold;
  g["max_consecutive_rejections"] = c.gnss.max_consecutive_rejections;
  j["gnss"] = g;
  return j;
}

Expected<EskfConfig> EskfConfigFromJson(const nlohmann::json& j, const std::string& where, const EskfConfig& base) {
  EskfConfig c = base;
  const Reader r(j, where);
  SINSID_TRY(r.Keys({"gyro_arw_deg_per_sqrt_h", "accel_vrw_ug_per_sqrt_hz", "gyro_bias_sigma_deg_per_h",
                     "gyro_bias_tau_s", "accel_bias_sigma_ug", "accel_bias_tau_s", "gyro_scale_sigma_ppm",
                     "gyro_scale_tau_s", "accel_scale_sigma_ppm", "accel_scale_tau_s",
                     "gyro_misalignment_sigma_arcsec", "accel_misalignment_sigma_arcsec", "lever_arm_sigma_m",
                     "initial_pos_sigma_enu_m", "initial_vel_sigma_enu_mps", "initial_att_sigma_deg",
                     "lever_arm_b_m", "covariance_rate_hz", "decay_sensor_estimates", "min_variance", "gnss"}));
  SINSID_TRY(r.Vec("gyro_arw_deg_per_sqrt_h", kArwUnit, &c.gyro_arw_rad_per_sqrt_s));
  SINSID_TRY(r.Vec("accel_vrw_ug_per_sqrt_hz", kVrwUnit, &c.accel_vrw_mps_per_sqrt_s));
  SINSID_TRY(r.Vec("gyro_bias_sigma_deg_per_h", kDegPerHToRadPerS, &c.gyro_bias.sigma));
  SINSID_TRY(r.TauAlpha("gyro_bias_tau_s", &c.gyro_bias.alpha_per_s));
  SINSID_TRY(r.Vec("accel_bias_sigma_ug", kUgToMps2, &c.accel_bias.sigma));
  SINSID_TRY(r.TauAlpha("accel_bias_tau_s", &c.accel_bias.alpha_per_s));
  SINSID_TRY(r.Vec("gyro_scale_sigma_ppm", 1e-6, &c.gyro_scale.sigma));
  SINSID_TRY(r.TauAlpha("gyro_scale_tau_s", &c.gyro_scale.alpha_per_s));
  SINSID_TRY(r.Vec("accel_scale_sigma_ppm", 1e-6, &c.accel_scale.sigma));
  SINSID_TRY(r.TauAlpha("accel_scale_tau_s", &c.accel_scale.alpha_per_s));
  SINSID_TRY(r.Num("gyro_misalignment_sigma_arcsec", kArcsecToRad, &c.gyro_misalignment_sigma_rad));
  SINSID_TRY(r.Num("accel_misalignment_sigma_arcsec", kArcsecToRad, &c.accel_misalignment_sigma_rad));
  SINSID_TRY(r.Vec("lever_arm_sigma_m", 1.0, &c.lever_arm_sigma_m));
  SINSID_TRY(r.Vec("initial_pos_sigma_enu_m", 1.0, &c.initial_pos_sigma_enu_m));
  SINSID_TRY(r.Vec("initial_vel_sigma_enu_mps", 1.0, &c.initial_vel_sigma_enu_mps));
  SINSID_TRY(r.Vec("initial_att_sigma_deg", kDegToRad, &c.initial_att_sigma_rad));
  SINSID_TRY(r.Vec("lever_arm_b_m", 1.0, &c.lever_arm_b_m));
  double rate_hz = 1.0 / c.covariance_dt_s;
  SINSID_TRY(r.Num("covariance_rate_hz", 1.0, &rate_hz));
  if (!(rate_hz > 0.0 && std::isfinite(rate_hz))) return BadInput(where, 0, "covariance_rate_hz", "must be > 0");
  c.covariance_dt_s = 1.0 / rate_hz;
  SINSID_TRY(r.Bool("decay_sensor_estimates", &c.decay_sensor_estimates));
  SINSID_TRY(r.Num("min_variance", 1.0, &c.min_variance));
  if (j.contains("gnss")) {
    const Reader g(j.at("gnss"), where + ".gnss");
    SINSID_TRY(g.Keys({"use_epoch_sigmas", "pos_sigma_enu_m", "vel_sigma_enu_mps", "sigma_scale", "use_position",
                       "use_velocity", "robust_action", "chi2_threshold", "max_consecutive_rejections"}));
    SINSID_TRY(g.Bool("use_epoch_sigmas", &c.gnss.use_epoch_sigmas));
    SINSID_TRY(g.Vec("pos_sigma_enu_m", 1.0, &c.gnss.pos_sigma_enu_m));
    SINSID_TRY(g.Vec("vel_sigma_enu_mps", 1.0, &c.gnss.vel_sigma_enu_mps));
    SINSID_TRY(g.Num("sigma_scale", 1.0, &c.gnss.sigma_scale));
    SINSID_TRY(g.Bool("use_position", &c.gnss.use_position));
    SINSID_TRY(g.Bool("use_velocity", &c.gnss.use_velocity));
    SINSID_TRY(g.Num("chi2_threshold", 1.0, &c.gnss.chi2_threshold));
    if (j.at("gnss").contains("max_consecutive_rejections")) {
      const auto& m = j.at("gnss").at("max_consecutive_rejections");
      if (!m.is_number_integer() || m.get<int>() < 0) {
        return BadInput(where + ".gnss", 0, "max_consecutive_rejections", "expected an integer >= 0");
      }
      c.gnss.max_consecutive_rejections = m.get<int>();
    }
    if (j.at("gnss").contains("robust_action")) {
      const auto& a = j.at("gnss").at("robust_action");
      const std::string s = a.is_string() ? a.get<std::string>() : "";
      if (s == "none") c.gnss.action = RobustAction::kNone;
      else if (s == "reject") c.gnss.action = RobustAction::kReject;
      else if (s == "inflate") c.gnss.action = RobustAction::kInflate;
      else return BadInput(where + ".gnss", 0, "robust_action", "expected \"none\", \"reject\" or \"inflate\"");
    }
  }
  std::string why;
  if (!c.IsValid(&why)) return BadInput(where, 0, "", why);
  return c;
}

}  // namespace sinsid::filter
