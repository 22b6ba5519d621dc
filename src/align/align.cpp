// Coarse and fine alignment; docs/error-state.md section 7.
#include "sinsid/align/align.hpp"

#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "sinsid/filter/config.hpp"

namespace sinsid::align {

Expected<Quat> CoarseAlign(const Vec3& mean_f_b_mps2, const Vec3& mean_omega_ib_b_radps, double lat_rad) {
  const double f = mean_f_b_mps2.norm();
  if (!mean_f_b_mps2.allFinite() || !mean_omega_ib_b_radps.allFinite() || !std::isfinite(lat_rad))
    return Error{ErrorCode::kBadInput, "", 0, "coarse_align", "non-finite input"};
  if (f < 9.0 || f > 10.6)
    return Error{ErrorCode::kBadInput, "", 0, "mean_f_b",
                 "|f| = " + std::to_string(f) + " m/s^2 is not gravity: the vehicle is not at rest"};
  const Vec3 up_b = mean_f_b_mps2 / f;
  const Vec3 east_raw = mean_omega_ib_b_radps.cross(up_b);
  // |omega x up| = Omega cos(lat) for a perfect gyro; require it to be resolvable.
  if (east_raw.norm() < 1e-6)
    return Error{ErrorCode::kBadInput, "", 0, "mean_omega_ib_b",
                 "horizontal Earth rate too small to gyrocompass (|omega x up| = " +
                     std::to_string(east_raw.norm()) + " rad/s)"};
  const Vec3 east_b = east_raw.normalized();
  const Vec3 north_b = up_b.cross(east_b);
  Mat3 R_n_b;
  R_n_b.row(0) = east_b.transpose();
  R_n_b.row(1) = north_b.transpose();
  R_n_b.row(2) = up_b.transpose();
  return Quat(R_n_b).normalized();
}

namespace {
/// Right-handed orthonormal triad of two non-parallel vectors, first exact.
Mat3 Triad(const Vec3& a, const Vec3& b) {
  const Vec3 t1 = a.normalized();
  const Vec3 t2 = a.cross(b).normalized();
  Mat3 T;
  T.col(0) = t1;
  T.col(1) = t2;
  T.col(2) = t1.cross(t2);
  return T;
}
}  // namespace

Expected<InMotionAlignment> AlignInMotion(const earth::Ellipsoid& ell, const InMotionWindow& w,
                                          const InMotionFix& prev, const InMotionFix& cur, double lat_rad,
                                          double h_m, const Vec3& lever_arm_b_m, double accel_bias_sigma_mps2,
                                          double accel_vrw_mps_per_sqrt_s, double sideslip_sigma_rad,
                                          double min_speed_mps) {
  const double T = cur.t_s - prev.t_s;
  if (!(T > 0.02 && T <= 3.0) || !(w.dt_s > 0.5 * T))
    return Error{ErrorCode::kBadInput, "", 0, "in_motion", "GNSS interval not covered by IMU data"};
  const Vec3 v_mean = 0.5 * (prev.v_enu_mps + cur.v_enu_mps);
  const double speed_h = std::hypot(cur.v_enu_mps.x(), cur.v_enu_mps.y());
  if (!(speed_h >= min_speed_mps))
    return Error{ErrorCode::kBadInput, "", 0, "in_motion", "speed below the course threshold"};
  const Vec3 omega_ie_n = earth::EarthRate_n(ell, lat_rad);
  const Vec3 omega_en_n = earth::TransportRate_n(ell, lat_rad, h_m, v_mean);
  const Vec3 g_n = earth::Gravity_n(ell, lat_rad, h_m);
  const Vec3 f_b0 = w.dv_b0_mps / w.dt_s;
  const Vec3 x_b0 = w.C_b0_b.col(0);  // body x at t_k in b0
  // Antenna -> IMU velocity at both ends; needs the attitude: twice.
  Vec3 v_prev = prev.v_enu_mps, v_cur = cur.v_enu_mps, f_n = Vec3::Zero();
  Mat3 R_n_b = Mat3::Identity();
  for (int it = 0; it < 2; ++it) {
    f_n = (v_cur - v_prev) / T + (2.0 * omega_ie_n + omega_en_n).cross(0.5 * (v_prev + v_cur)) - g_n;
    if (f_n.norm() < 1.0 || f_b0.norm() < 1.0)
      return Error{ErrorCode::kBadInput, "", 0, "in_motion", "specific force below 1 m/s^2 (free fall?)"};
    // TRIAD needs the two vectors of each pair apart (not a vertical climb or a
    // nose-up attitude along the specific force).
    if (f_n.normalized().cross(v_cur.normalized()).norm() < 0.05 || f_b0.normalized().cross(x_b0).norm() < 0.05)
      return Error{ErrorCode::kBadInput, "", 0, "in_motion", "velocity (or body x) along the specific force"};
    const Mat3 R_n_b0 = Triad(f_n, v_cur) * Triad(f_b0, x_b0).transpose();
    R_n_b = R_n_b0 * w.C_b0_b;
    const Vec3 w0_nb_b = w.first_omega_ib_b_radps - R_n_b0.transpose() * (omega_ie_n + omega_en_n);
    const Vec3 w1_nb_b = w.last_omega_ib_b_radps - R_n_b.transpose() * (omega_ie_n + omega_en_n);
    v_prev = prev.v_enu_mps - R_n_b0 * w0_nb_b.cross(lever_arm_b_m);
    v_cur = cur.v_enu_mps - R_n_b * w1_nb_b.cross(lever_arm_b_m);
  }
  const Vec3 v_imu = v_cur;
  InMotionAlignment a;
  a.q_n_b = Quat(R_n_b).normalized();
  a.v_enu_mps = v_imu;
  // Tilt: sigma_f / |f|, sigma_f^2 = b_a^2 + 2 sigma_v^2 / T^2 + VRW^2 / T.
  const double sf2 = accel_bias_sigma_mps2 * accel_bias_sigma_mps2 +
                     2.0 * cur.sigma_v_mps * cur.sigma_v_mps / (T * T) +
                     accel_vrw_mps_per_sqrt_s * accel_vrw_mps_per_sqrt_s / w.dt_s;
  const double tilt = std::sqrt(sf2) / f_n.norm();
  // Heading: course noise sigma_v / v_h, the sideslip, and the tilt leaking
  // into the course through a pitched velocity (small).
  const double head = std::sqrt(sideslip_sigma_rad * sideslip_sigma_rad +
                                cur.sigma_v_mps * cur.sigma_v_mps / (speed_h * speed_h) + tilt * tilt);
  a.att_sigma_rad = Vec3(tilt, tilt, head);
  a.f_n_mps2 = f_n;
  return a;
}

namespace {
bool Fail(std::string* why, const char* m) {
  if (why) *why = m;
  return false;
}
bool Pos(const Vec3& v) { return v.allFinite() && (v.array() > 0.0).all(); }
bool NonNeg(const Vec3& v) { return v.allFinite() && (v.array() >= 0.0).all(); }
}  // namespace

bool FineAlignConfig::IsValid(std::string* why) const {
  if (!(step_s > 0.0 && step_s <= 100.0)) return Fail(why, "step_s must be in (0, 100]");
  if (!Pos(gyro_arw_rad_per_sqrt_s)) return Fail(why, "gyro_arw must be > 0");
  if (!Pos(accel_vrw_mps_per_sqrt_s)) return Fail(why, "accel_vrw must be > 0");
  if (!Pos(gyro_bias_sigma_radps)) return Fail(why, "gyro_bias_sigma must be > 0");
  if (!Pos(accel_bias_sigma_mps2)) return Fail(why, "accel_bias_sigma must be > 0");
  if (!NonNeg(gyro_bias_alpha_per_s) || !NonNeg(accel_bias_alpha_per_s)) return Fail(why, "alpha must be >= 0");
  if (!Pos(initial_att_sigma_rad)) return Fail(why, "initial_att_sigma must be > 0");
  if (!(attitude_disturbance_rad_per_sqrt_s >= 0.0) || !(extra_rate_sigma_radps >= 0.0) ||
      !(extra_accel_sigma_mps2 >= 0.0))
    return Fail(why, "disturbance/extra sigmas must be >= 0");
  return true;
}

FineAlign::FineAlign(const earth::Ellipsoid& ell, const FineAlignConfig& cfg) : ell_(ell), cfg_(cfg) {}

Status FineAlign::Reset(const Quat& q_n_b_coarse, double lat_rad, double h_m) {
  std::string why;
  if (!cfg_.IsValid(&why)) return Error{ErrorCode::kBadUsage, "", 0, "fine_align", why};
  q_n_b_ = q_n_b_coarse.normalized();
  b_g_.setZero();
  b_a_.setZero();
  omega_ie_n_ = earth::EarthRate_n(ell_, lat_rad);
  g_n_ = earth::Gravity_n(ell_, lat_rad, h_m);
  Vec9 sd;
  sd << cfg_.initial_att_sigma_rad, cfg_.gyro_bias_sigma_radps, cfg_.accel_bias_sigma_mps2;
  P_ = sd.array().square().matrix().asDiagonal();
  acc_dtheta_b_.setZero();
  acc_dv_b_.setZero();
  acc_dt_s_ = 0.0;
  steps_ = 0;
  sum_d2_ = 0.0;
  return {};
}

void FineAlign::Add(const ins::ImuIncrement& inc) {
  acc_dtheta_b_ += inc.dtheta_b_rad - b_g_ * inc.dt_s;
  acc_dv_b_ += inc.dv_b_mps - b_a_ * inc.dt_s;
  acc_dt_s_ += inc.dt_s;
  if (acc_dt_s_ >= cfg_.step_s - 0.5 * inc.dt_s) Step();
}

void FineAlign::Step() {
  const double dt = acc_dt_s_;
  // Propagation: phi constant (+ disturbance), drifts/biases Gauss-Markov (Eq. 9, exact).
  Vec9 phi = Vec9::Ones(), q = Vec9::Zero();
  q.head<3>().setConstant(cfg_.attitude_disturbance_rad_per_sqrt_s * cfg_.attitude_disturbance_rad_per_sqrt_s * dt);
  for (int i = 0; i < 3; ++i) {
    const auto g = filter::DiscretizeGaussMarkov(cfg_.gyro_bias_sigma_radps(i), cfg_.gyro_bias_alpha_per_s(i), dt);
    const auto a = filter::DiscretizeGaussMarkov(cfg_.accel_bias_sigma_mps2(i), cfg_.accel_bias_alpha_per_s(i), dt);
    phi(kGyroBias + i) = g.phi;
    q(kGyroBias + i) = g.q;
    phi(kAccelBias + i) = a.phi;
    q(kAccelBias + i) = a.q;
  }
  P_ = (phi * phi.transpose()).cwiseProduct(P_);
  P_.diagonal() += q;
  b_g_ = b_g_.cwiseProduct(phi.segment<3>(kGyroBias));
  b_a_ = b_a_.cwiseProduct(phi.segment<3>(kAccelBias));

  // Observations Eq. (4) and Eq. (6), normalized by the step (docs 7.2).
  const Mat3 R = q_n_b_.toRotationMatrix();
  const Vec3 f_n = -g_n_;
  Eigen::Matrix<double, 6, 1> z;
  z.head<3>() = (R * acc_dtheta_b_ - omega_ie_n_ * dt) / dt;
  z.tail<3>() = (R * acc_dv_b_ + g_n_ * dt) / dt;
  Eigen::Matrix<double, 6, 9> H = Eigen::Matrix<double, 6, 9>::Zero();
  H.block<3, 3>(0, kAtt) = Skew(omega_ie_n_);
  H.block<3, 3>(0, kGyroBias) = R;
  H.block<3, 3>(3, kAtt) = Skew(f_n);
  H.block<3, 3>(3, kAccelBias) = R;
  Eigen::Matrix<double, 6, 6> Rm = Eigen::Matrix<double, 6, 6>::Zero();
  const Vec3 arw2 = cfg_.gyro_arw_rad_per_sqrt_s.array().square();
  const Vec3 vrw2 = cfg_.accel_vrw_mps_per_sqrt_s.array().square();
  Rm.block<3, 3>(0, 0) = R * arw2.asDiagonal() * R.transpose() / dt +
                         Mat3::Identity() * cfg_.extra_rate_sigma_radps * cfg_.extra_rate_sigma_radps;
  Rm.block<3, 3>(3, 3) = R * vrw2.asDiagonal() * R.transpose() / dt +
                         Mat3::Identity() * cfg_.extra_accel_sigma_mps2 * cfg_.extra_accel_sigma_mps2;
  const Eigen::Matrix<double, 9, 6> PHt = P_ * H.transpose();
  Eigen::Matrix<double, 6, 6> S = H * PHt + Rm;
  S = 0.5 * (S + S.transpose()).eval();
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(S);
  if (llt.info() == Eigen::Success && z.allFinite()) {
    sum_d2_ += z.dot(llt.solve(z));
    const Eigen::Matrix<double, 9, 6> K = llt.solve(PHt.transpose()).transpose();
    const Vec9 dx = K * z;
    const Mat9 IKH = Mat9::Identity() - K * H;
    P_ = (IKH * P_ * IKH.transpose() + K * Rm * K.transpose()).eval();  // Joseph form
    P_ = 0.5 * (P_ + P_.transpose()).eval();
    // Closed loop: R_true = Exp(phi) R_est; b_true = b_est + db.
    q_n_b_ = (QuatFromRotationVector(dx.segment<3>(kAtt)) * q_n_b_).normalized();
    b_g_ += dx.segment<3>(kGyroBias);
    b_a_ += dx.segment<3>(kAccelBias);
  }
  ++steps_;
  acc_dtheta_b_.setZero();
  acc_dv_b_.setZero();
  acc_dt_s_ = 0.0;
}

}  // namespace sinsid::align
