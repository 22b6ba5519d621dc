#pragma once
// Residual sensor-error estimates fed back by the filter, and the per-sample
// correction of already compensated IMU increments with them.
//
// Residual model (the triad model of sensor/calibration.hpp, applied to the
// output x_hat of primary processing, sensor frame s):
//   x_hat_s = (I + diag(k) + M) x_s + b          =>   x_s = (I + diag(k) + M)^-1 (x_hat_s - b)
#include "sinsid/core/conventions.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::filter {

struct SensorErrors {
  Vec3 gyro_bias_radps = Vec3::Zero();     ///< b_g, sensor frame s
  Vec3 accel_bias_mps2 = Vec3::Zero();     ///< b_a, sensor frame s
  Vec3 gyro_scale = Vec3::Zero();          ///< k_g (1 ppm = 1e-6)
  Vec3 accel_scale = Vec3::Zero();         ///< k_a
  Mat3 gyro_misalignment = Mat3::Zero();   ///< M_g, off-diagonal (rad)
  Mat3 accel_misalignment = Mat3::Zero();  ///< M_a, off-diagonal (rad)
  Vec3 lever_arm_b_m = Vec3::Zero();       ///< GNSS antenna w.r.t. IMU, body axes
};

/// Applies SensorErrors to compensated body-frame increments:
///   dtheta_b <- R_b_s K_g^-1 (R_s_b dtheta_b - b_g dt), same for dv_b.
/// Precomputes the matrices in Set(); Apply() is 2 mat-vec products.
class ImuCorrector {
 public:
  void Set(const SensorErrors& e, const Mat3& R_b_s);
  void Apply(ins::ImuIncrement* inc) const {
    inc->dtheta_b_rad = A_g_ * inc->dtheta_b_rad - c_g_b_ * inc->dt_s;
    inc->dv_b_mps = A_a_ * inc->dv_b_mps - c_a_b_ * inc->dt_s;
  }

 private:
  Mat3 A_g_ = Mat3::Identity(), A_a_ = Mat3::Identity();
  Vec3 c_g_b_ = Vec3::Zero(), c_a_b_ = Vec3::Zero();
};

}  // namespace sinsid::filter
