#pragma once
// Closed-loop error-state Kalman filter (docs/error-state.md sections 3-5):
// the member templates of EskfT<N>. Private to src/filter: eskf_<N>.cpp
// instantiates one state size each, so the four (heavy, fixed-size Eigen)
// instantiations compile in parallel.
#include "sinsid/filter/eskf.hpp"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "sinsid/filter/rts.hpp"

namespace sinsid::filter {

namespace detail {
// C = A B for the small fixed-size blocks of the covariance step, as column
// axpys: C.col(j) = sum_k A.col(k) B(k, j), k ascending. Eigen's general
// product packs and blocks even a 9 x 9 operand; this loop keeps a column
// of C in registers (SSE2 pairs) and was 2-3x faster on the blocks of
// Propagate (docs/replay.md, profile of a 100-Hz replay, second pass). The
// sums are in another order than Eigen's kernel: the last bits differ
// (tests/filter/test_eskf.cpp CovarianceStepMatchesTheDenseProduct).
template <int M, int K, int C, typename DA, typename DB>
inline Eigen::Matrix<double, M, C> Mul(const Eigen::MatrixBase<DA>& A, const Eigen::MatrixBase<DB>& B) {
  static_assert(DA::RowsAtCompileTime == M && DA::ColsAtCompileTime == K && DB::RowsAtCompileTime == K &&
                DB::ColsAtCompileTime == C);
  Eigen::Matrix<double, M, C> out;
  for (int j = 0; j < C; ++j) {
    Eigen::Matrix<double, M, 1> c = A.col(0) * B(0, j);
    for (int k = 1; k < K; ++k) c += A.col(k) * B(k, j);
    out.col(j) = c;
  }
  return out;
}
}  // namespace detail

template <int N>
EskfT<N>::EskfT(const earth::Ellipsoid& ell) : ell_(ell) {
  alpha_sensor_.setZero();
  sigma_sensor_.setOnes();
}

template <int N>
typename EskfT<N>::MatN EskfT<N>::InitialCovariance(const EskfConfig& c) {
  using L = Layout;
  VecN sd = VecN::Zero();
  sd.template segment<3>(L::kPos) = c.initial_pos_sigma_enu_m;
  sd.template segment<3>(L::kVel) = c.initial_vel_sigma_enu_mps;
  sd.template segment<3>(L::kAtt) = c.initial_att_sigma_rad;
  sd.template segment<3>(L::kGyroBias) = c.gyro_bias.sigma;
  sd.template segment<3>(L::kAccelBias) = c.accel_bias.sigma;
  if constexpr (L::kHasScale) {
    sd.template segment<3>(L::kGyroScale) = c.gyro_scale.sigma;
    sd.template segment<3>(L::kAccelScale) = c.accel_scale.sigma;
  }
  if constexpr (L::kHasMisalignment) {
    sd.template segment<6>(L::kGyroMisalignment).setConstant(c.gyro_misalignment_sigma_rad);
    sd.template segment<6>(L::kAccelMisalignment).setConstant(c.accel_misalignment_sigma_rad);
  }
  if constexpr (L::kHasLeverArm) sd.template segment<3>(L::kLeverArm) = c.lever_arm_sigma_m;
  return sd.array().square().matrix().asDiagonal();
}

template <int N>
Status EskfT<N>::Reset(const EskfConfig& cfg, const ins::NavState& nav0, const SensorErrors& sensor0) {
  using L = Layout;
  std::string why;
  if (!cfg.IsValid(&why)) return Error{ErrorCode::kBadUsage, "", 0, "filter", why};
  cfg_ = cfg;
  P0_ = InitialCovariance(cfg);
  P_ = P0_;
  sensor_ = sensor0;
  if (sensor0.lever_arm_b_m.isZero(0.0)) sensor_.lever_arm_b_m = cfg.lever_arm_b_m;
  corrector_.Set(sensor_, cfg_.R_b_s);
  stats_ = FilterStats{};
  rejected_run_[0] = rejected_run_[1] = rejected_run_[2] = 0;
  // Gauss-Markov alpha of every sensor state in layout order (lever arm: constant).
  alpha_sensor_.setZero();
  sigma_sensor_ = P0_.diagonal().template tail<N - 9>().cwiseSqrt();
  alpha_sensor_.template segment<3>(L::kGyroBias - 9) = cfg.gyro_bias.alpha_per_s;
  alpha_sensor_.template segment<3>(L::kAccelBias - 9) = cfg.accel_bias.alpha_per_s;
  if constexpr (L::kHasScale) {
    alpha_sensor_.template segment<3>(L::kGyroScale - 9) = cfg.gyro_scale.alpha_per_s;
    alpha_sensor_.template segment<3>(L::kAccelScale - 9) = cfg.accel_scale.alpha_per_s;
  }
  acc_dt_s_ = 0.0;
  acc_dtheta_b_.setZero();
  acc_dv_b_.setZero();
  acc_dv_n_.setZero();
  acc_R_n_b_dt_.setZero();
  omega_last_b_.setZero();
  t_last_ns_ = nav0.t_ns;
  return {};
}

template <int N>
void EskfT<N>::SetCovariance(const MatN& P) {
  P_ = 0.5 * (P + P.transpose());
  GuardCovariance(t_last_ns_);
}

template <int N>
bool EskfT<N>::Accumulate(const ins::ImuIncrement& inc, const Quat& q_n_b, TimeNs t_ns) {
  // Accumulate the means the linearization needs (docs 3.1): f_b, omega_ib_b,
  // R_n_b and f_n = R_n_b f_b over the covariance interval.
  const Mat3 R_n_b = q_n_b.toRotationMatrix();
  acc_dt_s_ += inc.dt_s;
  acc_dtheta_b_ += inc.dtheta_b_rad;
  acc_dv_b_ += inc.dv_b_mps;
  acc_dv_n_.noalias() += R_n_b * inc.dv_b_mps;
  acc_R_n_b_dt_ += inc.dt_s * R_n_b;
  t_last_ns_ = t_ns;
  // Half an IMU interval of slack so that 10 Hz on 1 kHz data is exactly every 100 samples.
  return acc_dt_s_ >= cfg_.covariance_dt_s - 0.5 * inc.dt_s;
}

template <int N>
void EskfT<N>::Predict(const ins::ImuIncrement& inc, const ins::NavState& nav_after) {
  if (Accumulate(inc, nav_after.q_n_b, nav_after.t_ns)) Propagate(nav_after);
}

template <int N>
void EskfT<N>::Predict(const ins::ImuIncrement& inc, const ins::Mechanization& mech_after) {
  if (Accumulate(inc, mech_after.q_n_b(), mech_after.t_ns())) Propagate(mech_after.state());
}

template <int N>
void EskfT<N>::FlushPropagation(const ins::NavState& nav) {
  if (acc_dt_s_ > 0.0) Propagate(nav);
}

template <int N>
void EskfT<N>::Propagate(const ins::NavState& nav) {
  using L = Layout;
  constexpr int S = N - 9;
  const double T = acc_dt_s_;
  NominalInputs nom;
  nom.lat_rad = nav.lat_rad;
  nom.h_m = nav.h_m;
  nom.v_n_mps = nav.v_n_mps;
  nom.R_n_b = acc_R_n_b_dt_ / T;
  nom.f_b_mps2 = acc_dv_b_ / T;
  nom.f_n_mps2 = acc_dv_n_ / T;
  nom.omega_ib_b_radps = acc_dtheta_b_ / T;
  omega_last_b_ = nom.omega_ib_b_radps;

  // F blocks: nav-nav (9x9), nav-sensor (9xS), sensor diagonal -alpha (docs 2).
  const Eigen::Matrix<double, 9, 9> Fnn = NavErrorF(ell_, nom);
  Eigen::Matrix<double, 9, S> Fns = Eigen::Matrix<double, 9, S>::Zero();
  const Mat3 R_n_s = nom.R_n_b * cfg_.R_b_s;
  Fns.template block<3, 3>(L::kAtt, L::kGyroBias - 9) = -R_n_s;
  Fns.template block<3, 3>(L::kVel, L::kAccelBias - 9) = -R_n_s;
  if constexpr (L::kHasScale) {
    const Eigen::Matrix<double, 3, 12> Sg = TriadErrorSensitivity(cfg_.R_b_s.transpose() * nom.omega_ib_b_radps);
    const Eigen::Matrix<double, 3, 12> Sa = TriadErrorSensitivity(cfg_.R_b_s.transpose() * nom.f_b_mps2);
    Fns.template block<3, 3>(L::kAtt, L::kGyroScale - 9) = -R_n_s * Sg.template block<3, 3>(0, 3);
    Fns.template block<3, 3>(L::kVel, L::kAccelScale - 9) = -R_n_s * Sa.template block<3, 3>(0, 3);
    if constexpr (L::kHasMisalignment) {
      Fns.template block<3, 6>(L::kAtt, L::kGyroMisalignment - 9) = -R_n_s * Sg.template block<3, 6>(0, 6);
      Fns.template block<3, 6>(L::kVel, L::kAccelMisalignment - 9) = -R_n_s * Sa.template block<3, 6>(0, 6);
    }
  }
  // Phi = I + F T + (F T)^2 / 2 on the nav rows; exact exp(-alpha T) on the
  // Gauss-Markov diagonal (docs 3.2).
  using M9 = Eigen::Matrix<double, 9, 9>;
  using M9S = Eigen::Matrix<double, 9, S>;
  using detail::Mul;
  const M9 FnnT = Fnn * T;
  const M9 Phi_nn = M9::Identity() + FnnT + 0.5 * Mul<9, 9, 9>(FnnT, FnnT);
  const Eigen::Matrix<double, S, 1> neg_alpha = -alpha_sensor_;
  const M9S FnsD = Fns * neg_alpha.asDiagonal();
  const M9S Phi_ns = T * Fns + 0.5 * T * T * (Mul<9, 9, S>(Fnn, Fns) + FnsD);
  Eigen::Matrix<double, S, 1> phi_s, q_s;
  for (int i = 0; i < S; ++i) {
    const GaussMarkovDiscrete d = DiscretizeGaussMarkov(sigma_sensor_(i), alpha_sensor_(i), T);
    phi_s(i) = d.phi;
    q_s(i) = d.q;
  }
  if constexpr (L::kHasLeverArm) {
    phi_s.template tail<3>().setOnes();
    q_s.template tail<3>().setZero();
  }

  // P <- Phi P Phi' by blocks (sensor rows of Phi are diagonal).
  const M9 Pnn = P_.template topLeftCorner<9, 9>();
  const M9S Pns = P_.template topRightCorner<9, S>();
  const Eigen::Matrix<double, S, S> Pss = P_.template bottomRightCorner<S, S>();
  const M9 A = Mul<9, 9, 9>(Phi_nn, Pnn) + Mul<9, S, 9>(Phi_ns, Pns.transpose());
  const M9S B = Mul<9, 9, S>(Phi_nn, Pns) + Mul<9, S, S>(Phi_ns, Pss);
  M9 Pnn_new = Mul<9, 9, 9>(A, Phi_nn.transpose()) + Mul<9, S, 9>(B, Phi_ns.transpose());
  M9S Pns_new = B * phi_s.asDiagonal();
  Eigen::Matrix<double, S, S> Pss_new = (phi_s * phi_s.transpose()).cwiseProduct(Pss);

  // Q (docs 3.3): trapezoidal 0.5 (Phi Qc Phi' + Qc) T for ARW/VRW; exact
  // Gauss-Markov variances q_s on the sensor diagonal and their image through Phi_ns.
  M9 Qc = M9::Zero();
  Qc.template block<3, 3>(L::kVel, L::kVel) =
      R_n_s * cfg_.accel_vrw_mps_per_sqrt_s.array().square().matrix().asDiagonal() * R_n_s.transpose();
  Qc.template block<3, 3>(L::kAtt, L::kAtt) =
      R_n_s * cfg_.gyro_arw_rad_per_sqrt_s.array().square().matrix().asDiagonal() * R_n_s.transpose();
  const M9S Phi_ns_q = Phi_ns * q_s.asDiagonal();
  Pnn_new += 0.5 * T * (Mul<9, 9, 9>(Mul<9, 9, 9>(Phi_nn, Qc), Phi_nn.transpose()) + Qc) +
             0.5 * Mul<9, S, 9>(Phi_ns_q, Phi_ns.transpose());
  Pns_new += 0.5 * (Phi_ns * (q_s.cwiseProduct(phi_s)).asDiagonal());
  Pss_new.diagonal() += q_s;

  P_.template topLeftCorner<9, 9>() = Pnn_new;
  P_.template topRightCorner<9, S>() = Pns_new;
  P_.template bottomLeftCorner<S, 9>() = Pns_new.transpose();
  P_.template bottomRightCorner<S, S>() = Pss_new;
  ++stats_.covariance_steps;
  GuardCovariance(nav.t_ns);

  // Closed loop between updates: the estimates follow E[dw/dt] = -alpha w (Eq. 9).
  if (cfg_.decay_sensor_estimates && (alpha_sensor_.array() > 0.0).any()) {
    sensor_.gyro_bias_radps = sensor_.gyro_bias_radps.cwiseProduct(phi_s.template segment<3>(L::kGyroBias - 9));
    sensor_.accel_bias_mps2 = sensor_.accel_bias_mps2.cwiseProduct(phi_s.template segment<3>(L::kAccelBias - 9));
    if constexpr (L::kHasScale) {
      sensor_.gyro_scale = sensor_.gyro_scale.cwiseProduct(phi_s.template segment<3>(L::kGyroScale - 9));
      sensor_.accel_scale = sensor_.accel_scale.cwiseProduct(phi_s.template segment<3>(L::kAccelScale - 9));
    }
    corrector_.Set(sensor_, cfg_.R_b_s);
  }

  if (recorder_ != nullptr) {
    MatN Phi = MatN::Zero();
    Phi.template topLeftCorner<9, 9>() = Phi_nn;
    Phi.template topRightCorner<9, S>() = Phi_ns;
    Phi.template bottomRightCorner<S, S>() = phi_s.asDiagonal();
    recorder_->OnPropagation(nav.t_ns, Phi, P_, nav);
  }

  acc_dt_s_ = 0.0;
  acc_dtheta_b_.setZero();
  acc_dv_b_.setZero();
  acc_dv_n_.setZero();
  acc_R_n_b_dt_.setZero();
}

template <int N>
void EskfT<N>::GuardCovariance(TimeNs t_ns) {
  // Symmetry, finiteness and positive diagonal (docs 5). A non-finite or
  // non-positive variance resets P to the prior and is reported.
  P_ = 0.5 * (P_ + P_.transpose()).eval();
  const bool finite = P_.allFinite();
  const bool positive = (P_.diagonal().array() > 0.0).all();
  if (!finite || !positive) {
    P_ = P0_;
    ++stats_.divergence_resets;
    stats_.last_divergence_t_ns = t_ns;
    return;
  }
  for (int i = 0; i < N; ++i) P_(i, i) = std::max(P_(i, i), cfg_.min_variance);
}

template <int N>
void EskfT<N>::ApplyNavCorrection(const earth::Ellipsoid& ell, const VecN& dx, ins::NavState* nav) {
  using L = Layout;
  const earth::Radii r = earth::RadiiOfCurvature(ell, nav->lat_rad);
  const Vec3 dr = dx.template segment<3>(L::kPos);
  // dr is resolved at the estimate: metric factors before the update.
  const double cos_lat = std::cos(nav->lat_rad);
  nav->lon_rad += dr.x() / ((r.R_prime_vertical_m + nav->h_m) * cos_lat);
  nav->lat_rad += dr.y() / (r.R_meridian_m + nav->h_m);
  nav->h_m += dr.z();
  nav->v_n_mps += dx.template segment<3>(L::kVel);
  // R_n_b_true = Exp(phi) R_n_b_est (state_layout.hpp).
  nav->q_n_b = (QuatFromRotationVector(dx.template segment<3>(L::kAtt)) * nav->q_n_b).normalized();
}

template <int N>
void EskfT<N>::ApplySensorCorrection(const VecN& dx, SensorErrors* s) {
  using L = Layout;
  s->gyro_bias_radps += dx.template segment<3>(L::kGyroBias);
  s->accel_bias_mps2 += dx.template segment<3>(L::kAccelBias);
  if constexpr (L::kHasScale) {
    s->gyro_scale += dx.template segment<3>(L::kGyroScale);
    s->accel_scale += dx.template segment<3>(L::kAccelScale);
  }
  if constexpr (L::kHasMisalignment) {
    for (int k = 0; k < 6; ++k) {
      s->gyro_misalignment(kMisalignmentRow[k], kMisalignmentCol[k]) += dx(L::kGyroMisalignment + k);
      s->accel_misalignment(kMisalignmentRow[k], kMisalignmentCol[k]) += dx(L::kAccelMisalignment + k);
    }
  }
  if constexpr (L::kHasLeverArm) s->lever_arm_b_m += dx.template segment<3>(L::kLeverArm);
}

template <int N>
UpdateReport EskfT<N>::Update3(UpdateKind kind, TimeNs t_ns, const Vec3& nu, const Mat3N& H, const Mat3& R,
                               RobustAction action, double chi2_threshold, ins::NavState* nav) {
  UpdateReport rep;
  rep.kind = kind;
  rep.t_ns = t_ns;
  rep.innovation = nu;
  const Eigen::Matrix<double, N, 3> PHt = P_ * H.transpose();
  Mat3 S = H * PHt + R;
  S = 0.5 * (S + S.transpose()).eval();
  rep.S = S;
  Eigen::LLT<Mat3> llt(S);
  if (!nu.allFinite() || !S.allFinite() || llt.info() != Eigen::Success) {
    rep.outcome = UpdateOutcome::kSkipped;
    ++stats_.singular_innovations;
    ++stats_.updates_skipped;
    return rep;
  }
  const Mat3 Lc = llt.matrixL();
  rep.log_det_S = 2.0 * (Lc.diagonal().array().log().sum());
  rep.d2 = nu.dot(llt.solve(nu));
  double lambda = 1.0;
  int& run = rejected_run_[static_cast<int>(kind)];
  const int forced = forced_[static_cast<int>(kind)];
  forced_[static_cast<int>(kind)] = -1;
  if (forced >= 0) {
    // Frozen gate (ForceNextGate): the decision is given, lambda stays continuous.
    const auto f = static_cast<UpdateOutcome>(forced);
    if (f == UpdateOutcome::kRejected || f == UpdateOutcome::kSkipped) {
      rep.outcome = f;
      ++(f == UpdateOutcome::kRejected ? stats_.updates_rejected : stats_.updates_skipped);
      return rep;
    }
    if (f == UpdateOutcome::kInflated) lambda = std::max(1.0, rep.d2 / chi2_threshold);
  } else if (action != RobustAction::kNone && rep.d2 > chi2_threshold) {
    const int max_run = cfg_.gnss.max_consecutive_rejections;
    const bool recover = action == RobustAction::kReject && kind != UpdateKind::kGeneric && max_run > 0 && run >= max_run;
    if (recover) {
      ++stats_.gate_recoveries;
    } else if (action == RobustAction::kReject) {
      ++run;
      rep.outcome = UpdateOutcome::kRejected;
      ++stats_.updates_rejected;
      if (kind == UpdateKind::kGnssPosition) ++stats_.position_rejected;
      if (kind == UpdateKind::kGnssVelocity) ++stats_.velocity_rejected;
      return rep;
    }
    lambda = rep.d2 / chi2_threshold;  // S_used = lambda S, R_used = R + (lambda - 1) S
  }
  run = 0;
  rep.inflation = lambda;
  const Mat3 R_used = R + (lambda - 1.0) * S;
  // K = P H' S_used^-1 ; Joseph form P = (I - K H) P (I - K H)' + K R_used K'.
  const Eigen::Matrix<double, N, 3> K = (llt.solve(PHt.transpose())).transpose() / lambda;
  const VecN dx = K * nu;
  const MatN IKH = MatN::Identity() - K * H;
  P_ = (IKH * P_ * IKH.transpose() + K * R_used * K.transpose()).eval();
  GuardCovariance(t_ns);
  // Closed-loop feedback, then the error state is zero again (docs 4).
  ApplyNavCorrection(ell_, dx, nav);
  ApplySensorCorrection(dx, &sensor_);
  corrector_.Set(sensor_, cfg_.R_b_s);
  rep.outcome = lambda > 1.0 ? UpdateOutcome::kInflated : UpdateOutcome::kAccepted;
  if (lambda > 1.0) ++stats_.updates_inflated;
  else ++stats_.updates_accepted;
  rep.objective_term = rep.d2 / lambda + rep.log_det_S + 3.0 * std::log(lambda);
  stats_.objective_sum += rep.objective_term;
  stats_.objective_dims += 3;
  if (recorder_ != nullptr) recorder_->OnUpdate(dx, P_, *nav);
  return rep;
}

template <int N>
UpdateReport EskfT<N>::UpdateGeneric(const Vec3& innovation, const Mat3N& H, const Mat3& R, RobustAction action,
                                     double chi2_threshold, ins::NavState* nav) {
  FlushPropagation(*nav);
  return Update3(UpdateKind::kGeneric, nav->t_ns, innovation, H, R, action, chi2_threshold, nav);
}

namespace {
Mat3 SigmaToR(const Vec3& epoch_sigma, bool use_epoch, const Vec3& fallback, double scale) {
  Vec3 s = fallback;
  if (use_epoch && (epoch_sigma.array() > 0.0).all() && epoch_sigma.allFinite()) s = epoch_sigma;
  s *= scale;
  return s.array().square().matrix().asDiagonal();
}
}  // namespace

template <int N>
UpdateReport EskfT<N>::UpdateGnssPosition(const io::GnssEpoch& gnss, ins::NavState* nav) {
  using L = Layout;
  FlushPropagation(*nav);
  if (!cfg_.gnss.use_position) {
    UpdateReport rep;
    rep.kind = UpdateKind::kGnssPosition;
    rep.t_ns = gnss.t_ns;
    ++stats_.updates_skipped;
    return rep;
  }
  // Eq. (7), GNSS minus INS in ENU metres at the INS point; the GNSS fix is
  // carried to the INS time with the INS velocity (the caller keeps |dt| <= one IMU step).
  const earth::Radii r = earth::RadiiOfCurvature(ell_, nav->lat_rad);
  const double dt_s = NsToS(nav->t_ns - gnss.t_ns);
  const Vec3 d_n((gnss.lon_rad - nav->lon_rad) * (r.R_prime_vertical_m + nav->h_m) * std::cos(nav->lat_rad),
                 (gnss.lat_rad - nav->lat_rad) * (r.R_meridian_m + nav->h_m), gnss.h_m - nav->h_m);
  const Mat3 R_n_b = nav->q_n_b.toRotationMatrix();
  const GnssPositionModel m = MakeGnssPositionModel(R_n_b, sensor_.lever_arm_b_m);
  const Vec3 nu = d_n + nav->v_n_mps * dt_s - m.predicted_offset_n_m;
  Mat3N H = Mat3N::Zero();
  H.template block<3, 3>(0, L::kPos) = Mat3::Identity();
  H.template block<3, 3>(0, L::kAtt) = m.H_att;
  if constexpr (L::kHasLeverArm) H.template block<3, 3>(0, L::kLeverArm) = m.H_lever;
  const Mat3 Rm = SigmaToR(gnss.sigma_pos_enu_m, cfg_.gnss.use_epoch_sigmas, cfg_.gnss.pos_sigma_enu_m,
                           cfg_.gnss.sigma_scale);
  return Update3(UpdateKind::kGnssPosition, gnss.t_ns, nu, H, Rm, cfg_.gnss.action, cfg_.gnss.chi2_threshold, nav);
}

template <int N>
UpdateReport EskfT<N>::UpdateGnssVelocity(const io::GnssEpoch& gnss, ins::NavState* nav) {
  using L = Layout;
  FlushPropagation(*nav);
  if (!cfg_.gnss.use_velocity || !gnss.has_velocity) {
    UpdateReport rep;
    rep.kind = UpdateKind::kGnssVelocity;
    rep.t_ns = gnss.t_ns;
    ++stats_.updates_skipped;
    return rep;
  }
  // Eq. (8): INS velocity carried to the antenna vs the GNSS ENU velocity.
  const Mat3 R_n_b = nav->q_n_b.toRotationMatrix();
  // Earth-relative antenna velocity: the lever arm turns with omega_eb (Groves 14.3.2).
  const Vec3 w_ie = earth::EarthRate_n(ell_, nav->lat_rad);
  const GnssVelocityModel m =
      MakeGnssVelocityModel(R_n_b, cfg_.R_b_s, sensor_.lever_arm_b_m, omega_last_b_, w_ie);
  const Vec3 nu = gnss.v_enu_mps - (nav->v_n_mps + m.predicted_lever_velocity_n_mps);
  Mat3N H = Mat3N::Zero();
  H.template block<3, 3>(0, L::kVel) = Mat3::Identity();
  H.template block<3, 3>(0, L::kAtt) = m.H_att;
  const Eigen::Matrix<double, 3, 12> Sg = TriadErrorSensitivity(cfg_.R_b_s.transpose() * omega_last_b_);
  H.template block<3, 3>(0, L::kGyroBias) = m.H_gyro_rate;
  if constexpr (L::kHasScale) H.template block<3, 3>(0, L::kGyroScale) = m.H_gyro_rate * Sg.template block<3, 3>(0, 3);
  if constexpr (L::kHasMisalignment)
    H.template block<3, 6>(0, L::kGyroMisalignment) = m.H_gyro_rate * Sg.template block<3, 6>(0, 6);
  if constexpr (L::kHasLeverArm) H.template block<3, 3>(0, L::kLeverArm) = m.H_lever;
  const Mat3 Rm = SigmaToR(gnss.sigma_vel_enu_mps, cfg_.gnss.use_epoch_sigmas, cfg_.gnss.vel_sigma_enu_mps,
                           cfg_.gnss.sigma_scale);
  return Update3(UpdateKind::kGnssVelocity, gnss.t_ns, nu, H, Rm, cfg_.gnss.action, cfg_.gnss.chi2_threshold, nav);
}

template <int N>
GnssUpdateReport EskfT<N>::UpdateGnss(const io::GnssEpoch& gnss, ins::NavState* nav) {
  GnssUpdateReport r;
  r.position = UpdateGnssPosition(gnss, nav);
  r.velocity = UpdateGnssVelocity(gnss, nav);
  auto applied = [](const UpdateReport& u) {
    return u.outcome == UpdateOutcome::kAccepted || u.outcome == UpdateOutcome::kInflated;
  };
  r.any_applied = applied(r.position) || applied(r.velocity);
  return r;
}

}  // namespace sinsid::filter
