#include "sinsid/core/conventions.hpp"

#include <algorithm>
#include <cmath>

namespace sinsid {

Mat3 R_n_b_FromEuler(const EulerAngles& e) {
  const Mat3 R_ned_b = (Eigen::AngleAxisd(e.heading_rad, Vec3::UnitZ()) *
                        Eigen::AngleAxisd(e.pitch_rad, Vec3::UnitY()) *
                        Eigen::AngleAxisd(e.roll_rad, Vec3::UnitX()))
                           .toRotationMatrix();
  return R_enu_ned() * R_ned_b;
}

EulerAngles EulerFrom_R_n_b(const Mat3& R_n_b) {
  const Mat3 R = R_enu_ned() * R_n_b;  // R_ned_b
  EulerAngles e;
  // R_ned_b(2,0) = -sin(pitch); clamp guards |.| slightly above 1 from rounding.
  const double s = std::clamp(-R(2, 0), -1.0, 1.0);
  e.pitch_rad = std::asin(s);
  e.roll_rad = std::atan2(R(2, 1), R(2, 2));
  e.heading_rad = std::atan2(R(1, 0), R(0, 0));
  if (e.heading_rad < 0.0) e.heading_rad += 2.0 * kPi;
  return e;
}

Quat QuatFromRotationVector(const Vec3& phi_rad) {
  const double a2 = phi_rad.squaredNorm();
  const double a = std::sqrt(a2);
  double w, k;  // q = [cos(a/2), sin(a/2)/a * phi]
  if (a < 1e-5) {
    // Taylor series: accurate to double precision for a < 1e-5.
    w = 1.0 - a2 / 8.0;
    k = 0.5 - a2 / 48.0;
  } else {
    w = std::cos(0.5 * a);
    k = std::sin(0.5 * a) / a;
  }
  return Quat(w, k * phi_rad.x(), k * phi_rad.y(), k * phi_rad.z());
}

Vec3 RotationVectorFromQuat(const Quat& q_in) {
  Quat q = q_in;
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // shortest rotation
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-8) return 2.0 * v / q.w();  // 2*atan(s/w)/s -> 2/w
  const double a = 2.0 * std::atan2(s, q.w());
  return (a / s) * v;
}

}  // namespace sinsid
