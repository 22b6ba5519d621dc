#include "sinsid/filter/sensor_errors.hpp"

namespace sinsid::filter {

void ImuCorrector::Set(const SensorErrors& e, const Mat3& R_b_s) {
  // x_s = K^-1 (x_hat_s - b), K = I + diag(k) + M (sensor/calibration.hpp model).
  const Mat3 Kg = Mat3::Identity() + Mat3(e.gyro_scale.asDiagonal()) + e.gyro_misalignment;
  const Mat3 Ka = Mat3::Identity() + Mat3(e.accel_scale.asDiagonal()) + e.accel_misalignment;
  const Mat3 Kg_inv = Kg.inverse();
  const Mat3 Ka_inv = Ka.inverse();
  A_g_ = R_b_s * Kg_inv * R_b_s.transpose();
  A_a_ = R_b_s * Ka_inv * R_b_s.transpose();
  c_g_b_ = R_b_s * (Kg_inv * e.gyro_bias_radps);
  c_a_b_ = R_b_s * (Ka_inv * e.accel_bias_mps2);
}

}  // namespace sinsid::filter
