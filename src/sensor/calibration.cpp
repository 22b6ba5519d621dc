#include "sinsid/sensor/calibration.hpp"

#include <cmath>
#include <tuple>

namespace sinsid::sensor {
namespace {

double BiasUnitToSi(TriadKind k) { return k == TriadKind::kGyro ? kDegPerHToRadPerS : kUgToMps2; }
const char* BiasKey(TriadKind k) { return k == TriadKind::kGyro ? "bias_deg_per_h" : "bias_ug"; }
const char* kAx[3] = {"x", "y", "z"};

Expected<Vec3> ReadVec3(const nlohmann::json& j, const std::string& key, const std::string& where) {
  const auto& v = j.at(key);
  if (!v.is_array() || v.size() != 3) return BadInput(where, 0, key, "expected an array of 3 numbers");
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) return BadInput(where, 0, key, "expected an array of 3 numbers");
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) return BadInput(where, 0, key, "not a finite number");
  }
  return out;
}

// "i_j_arcsec" -> (row i, column j), i != j; false for any other key.
bool MisalignmentIndex(const std::string& key, int* row, int* col) {
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      if (i != k && key == std::string(kAx[i]) + "_" + kAx[k] + "_arcsec") {
        *row = i, *col = k;
        return true;
      }
  return false;
}

}  // namespace

Mat3 TriadCalibration::K(double T) const {
  Vec3 sf = scale_factor;
  double p = 1.0;
  for (const Vec3& d : scale_thermal) {
    p *= (T - reference_temperature_degC);
    sf += d * p;
  }
  Mat3 k = Mat3::Identity() + misalignment;
  k.diagonal() += sf;
  return k;
}

Vec3 TriadCalibration::Bias(double T) const {
  Vec3 b = bias;
  double p = 1.0;
  for (const Vec3& c : bias_thermal) {
    p *= (T - reference_temperature_degC);
    b += c * p;
  }
  return b;
}

Vec3 TriadCalibration::Compensate(const Vec3& y, double T) const {
  return K(T).partialPivLu().solve(y - Bias(T));
}

Vec3 TriadCalibration::Apply(const Vec3& x, double T) const { return K(T) * x + Bias(T); }

nlohmann::json ToJson(const TriadCalibration& c, TriadKind kind) {
  const double bu = BiasUnitToSi(kind);
  nlohmann::json j;
  j[BiasKey(kind)] = {c.bias.x() / bu, c.bias.y() / bu, c.bias.z() / bu};
  j["scale_factor_ppm"] = {c.scale_factor.x() * 1e6, c.scale_factor.y() * 1e6, c.scale_factor.z() * 1e6};
  nlohmann::json m = nlohmann::json::object();
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (i != k) m[std::string(kAx[i]) + "_" + kAx[k] + "_arcsec"] = c.misalignment(i, k) / kArcsecToRad;
    }
  }
  j["misalignment_arcsec"] = m;
  j["reference_temperature_degC"] = c.reference_temperature_degC;
  nlohmann::json bt = nlohmann::json::array(), st = nlohmann::json::array();
  for (const Vec3& v : c.bias_thermal) bt.push_back({v.x() / bu, v.y() / bu, v.z() / bu});
  for (const Vec3& v : c.scale_thermal) st.push_back({v.x() * 1e6, v.y() * 1e6, v.z() * 1e6});
  j[std::string(BiasKey(kind)) + "_thermal_per_degC_k"] = bt;
  j["scale_factor_ppm_thermal_per_degC_k"] = st;
  // Stated uncertainties, only where stated (an element < 0 is written as null).
  auto sig3 = [](const Vec3& v, double unit) {
    nlohmann::json a = nlohmann::json::array();
    for (int i = 0; i < 3; ++i) a.push_back(v[i] >= 0 ? nlohmann::json(v[i] / unit) : nlohmann::json(nullptr));
    return a;
  };
  if ((c.bias_sigma.array() >= 0).any()) j[std::string(BiasKey(kind)) + "_sigma"] = sig3(c.bias_sigma, bu);
  if ((c.scale_factor_sigma.array() >= 0).any()) j["scale_factor_ppm_sigma"] = sig3(c.scale_factor_sigma, 1e-6);
  nlohmann::json ms = nlohmann::json::object();
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (i != k && c.misalignment_sigma(i, k) >= 0) {
        ms[std::string(kAx[i]) + "_" + kAx[k] + "_arcsec"] = c.misalignment_sigma(i, k) / kArcsecToRad;
      }
    }
  }
  if (!ms.empty()) j["misalignment_arcsec_sigma"] = ms;
  return j;
}

nlohmann::json ToJson(const ImuCalibration& c) {
  return {{"gyro", ToJson(c.gyro, TriadKind::kGyro)}, {"accel", ToJson(c.accel, TriadKind::kAccel)}};
}

Expected<TriadCalibration> TriadFromJson(const nlohmann::json& j, TriadKind kind, const std::string& where) {
  TriadCalibration c;
  if (!j.is_object()) return BadInput(where, 0, "", "expected an object");
  const double bu = BiasUnitToSi(kind);
  const std::string bias_key = BiasKey(kind);
  const std::string bt_key = bias_key + "_thermal_per_degC_k";
  for (const auto& [key, val] : j.items()) {
    if (key != bias_key && key != "scale_factor_ppm" && key != "misalignment_arcsec" &&
        key != "reference_temperature_degC" && key != bt_key && key != "scale_factor_ppm_thermal_per_degC_k" &&
        key != bias_key + "_sigma" && key != "scale_factor_ppm_sigma" && key != "misalignment_arcsec_sigma") {
      return BadInput(where, 0, key, "unknown key");
    }
  }
  if (j.contains(bias_key)) {
    auto v = ReadVec3(j, bias_key, where);
    if (!v) return v.error();
    c.bias = *v * bu;
  }
  if (j.contains("scale_factor_ppm")) {
    auto v = ReadVec3(j, "scale_factor_ppm", where);
    if (!v) return v.error();
    c.scale_factor = *v * 1e-6;
  }
  if (j.contains("misalignment_arcsec")) {
    const auto& m = j.at("misalignment_arcsec");
    if (!m.is_object()) return BadInput(where, 0, "misalignment_arcsec", "expected an object of i_j_arcsec keys");
    for (const auto& [key, val] : m.items()) {
      int row = -1, col = -1;
      if (!MisalignmentIndex(key, &row, &col)) {
        return BadInput(where, 0, "misalignment_arcsec." + key, "unknown key (expected e.g. x_y_arcsec)");
      }
      if (!val.is_number()) return BadInput(where, 0, "misalignment_arcsec." + key, "expected a number");
      c.misalignment(row, col) = val.get<double>() * kArcsecToRad;
    }
  }
  // Stated 1-sigma uncertainties: [x, y, z] (null = not stated), must be >= 0.
  for (const auto& [key, unit, out] : {std::tuple<std::string, double, Vec3*>{bias_key + "_sigma", bu, &c.bias_sigma},
                                       std::tuple<std::string, double, Vec3*>{"scale_factor_ppm_sigma", 1e-6,
                                                                              &c.scale_factor_sigma}}) {
    if (!j.contains(key)) continue;
    const auto& v = j.at(key);
    if (!v.is_array() || v.size() != 3) return BadInput(where, 0, key, "expected an array of 3 numbers (or null)");
    for (int i = 0; i < 3; ++i) {
      if (v[i].is_null()) continue;
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()) || v[i].get<double>() < 0) {
        return BadInput(where, 0, key, "expected a finite sigma >= 0 (or null)");
      }
      (*out)[i] = v[i].get<double>() * unit;
    }
  }
  if (j.contains("misalignment_arcsec_sigma")) {
    const auto& m = j.at("misalignment_arcsec_sigma");
    if (!m.is_object()) return BadInput(where, 0, "misalignment_arcsec_sigma", "expected an object of i_j_arcsec keys");
    for (const auto& [key, val] : m.items()) {
      int row = -1, col = -1;
      if (!MisalignmentIndex(key, &row, &col)) {
        return BadInput(where, 0, "misalignment_arcsec_sigma." + key, "unknown key (expected e.g. x_y_arcsec)");
      }
      if (!val.is_number() || !(val.get<double>() >= 0)) {
        return BadInput(where, 0, "misalignment_arcsec_sigma." + key, "expected a sigma >= 0");
      }
      c.misalignment_sigma(row, col) = val.get<double>() * kArcsecToRad;
    }
  }
  if (j.contains("reference_temperature_degC")) {
    if (!j["reference_temperature_degC"].is_number())
      return BadInput(where, 0, "reference_temperature_degC", "expected a number");
    c.reference_temperature_degC = j["reference_temperature_degC"].get<double>();
  }
  for (const auto& [key, scale, out] :
       {std::tuple<std::string, double, std::vector<Vec3>*>{bt_key, bu, &c.bias_thermal},
        std::tuple<std::string, double, std::vector<Vec3>*>{"scale_factor_ppm_thermal_per_degC_k", 1e-6,
                                                            &c.scale_thermal}}) {
    if (!j.contains(key)) continue;
    if (!j[key].is_array()) return BadInput(where, 0, key, "expected an array of [x,y,z] coefficients");
    for (size_t k = 0; k < j[key].size(); ++k) {
      nlohmann::json tmp = {{"v", j[key][k]}};
      auto v = ReadVec3(tmp, "v", where);
      if (!v) return BadInput(where, 0, key + "[" + std::to_string(k) + "]", v.error().message);
      out->push_back(*v * scale);
    }
  }
  return c;
}

Expected<ImuCalibration> ImuCalibrationFromJson(const nlohmann::json& j, const std::string& where) {
  ImuCalibration c;
  if (!j.is_object()) return BadInput(where, 0, "", "expected an object with 'gyro' and/or 'accel'");
  for (const auto& [key, val] : j.items()) {
    if (key != "gyro" && key != "accel") return BadInput(where, 0, key, "unknown key (expected gyro, accel)");
  }
  if (j.contains("gyro")) {
    auto g = TriadFromJson(j["gyro"], TriadKind::kGyro, where + ": gyro");
    if (!g) return g.error();
    c.gyro = *g;
  }
  if (j.contains("accel")) {
    auto a = TriadFromJson(j["accel"], TriadKind::kAccel, where + ": accel");
    if (!a) return a.error();
    c.accel = *a;
  }
  return c;
}

}  // namespace sinsid::sensor
