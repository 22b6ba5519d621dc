#pragma once
// Sensor calibration model of one triad (gyro or accelerometer), the forward
// model of the sensor error in the sensor frame s:
//
//   y_s = K(T) * x_s + b(T)                       (measurement from truth)
//   K(T) = I + diag(sf + sf_T(T)) + M             (M: off-diagonal only)
//   b(T) = b0 + sum_k c_k * (T - T0)^(k+1)        (thermal polynomial)
//   sf_T(T) = sum_k d_k * (T - T0)^(k+1)
//
// M(i, j), i != j, is the sensitivity of sensor axis i to body axis j (rad),
// the convention of gnss-ins-sim and of the parameter names
// misalignment_<j>_arcsec. Compensation inverts the model:
//   x_s = K(T)^-1 * (y_s - b(T)).
// SI units inside: bias in rad/s (gyro) or m/s^2 (accel), scale factors and
// misalignments dimensionless/rad. JSON uses edge units (deg_per_h, ug, ppm,
// arcsec, per_degC) with the unit in every key; KEY_sigma next to a value
// states its 1-sigma uncertainty (e.g. scale_factor_ppm_sigma).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"

namespace sinsid::sensor {

enum class TriadKind { kGyro, kAccel };

struct TriadCalibration {
  Vec3 bias = Vec3::Zero();           ///< b0, rad/s or m/s^2
  Vec3 scale_factor = Vec3::Zero();   ///< sf, dimensionless (1 ppm = 1e-6)
  Mat3 misalignment = Mat3::Zero();   ///< M, off-diagonal, rad; diagonal must be 0
  double reference_temperature_degC = 25.0;  ///< T0
  std::vector<Vec3> bias_thermal;     ///< c_k (SI per degC^(k+1))
  std::vector<Vec3> scale_thermal;    ///< d_k (1 per degC^(k+1))
  /// Stated 1-sigma uncertainty of b0, sf and M (same SI units as the values;
  /// negative = not stated). Identification takes them as the prior of the
  /// factory value (docs/identification.md section 4); a field calibration
  /// written by `sinsid identify` states the posterior sigma of what it updated.
  Vec3 bias_sigma = Vec3::Constant(-1.0);
  Vec3 scale_factor_sigma = Vec3::Constant(-1.0);
  Mat3 misalignment_sigma = Mat3::Constant(-1.0);

  /// K(T) = I + diag(sf + sf_T(T)) + M.
  [[nodiscard]] Mat3 K(double temperature_degC) const;
  /// b(T).
  [[nodiscard]] Vec3 Bias(double temperature_degC) const;
  /// x = K^-1 (y - b): true quantity from a measured one.
  [[nodiscard]] Vec3 Compensate(const Vec3& y, double temperature_degC) const;
  /// y = K x + b: measurement from a true quantity (simulator, tests).
  [[nodiscard]] Vec3 Apply(const Vec3& x, double temperature_degC) const;
  [[nodiscard]] bool HasThermal() const { return !bias_thermal.empty() || !scale_thermal.empty(); }
};

struct ImuCalibration {
  TriadCalibration gyro;
  TriadCalibration accel;
};

/// JSON with edge units; see schemas/calibration.schema.json.
nlohmann::json ToJson(const TriadCalibration& c, TriadKind kind);
nlohmann::json ToJson(const ImuCalibration& c);
/// Parse; errors name the key (`where` prefixes it, e.g. "config.json: calibration.gyro").
Expected<TriadCalibration> TriadFromJson(const nlohmann::json& j, TriadKind kind, const std::string& where);
Expected<ImuCalibration> ImuCalibrationFromJson(const nlohmann::json& j, const std::string& where);

}  // namespace sinsid::sensor
