#pragma once
// Closed-loop error-state Kalman filter (docs/error-state.md).
//
// Use per replay (the replay engine owns the mechanization):
//   EskfT<15> kf(ell);  kf.Reset(cfg, nav0);
//   per IMU sample:  kf.corrector().Apply(&inc); mech.Update(inc);
//                    kf.Predict(inc, mech.state());
//   per GNSS epoch:  ins::NavState nav = mech.state();
//                    if (kf.UpdateGnss(epoch, &nav).any_applied) mech.Reset(nav);
// Predict() accumulates the IMU data and propagates the covariance every
// covariance_dt_s (independent of the IMU rate); updates first propagate the
// pending partial interval, then correct `nav` and the sensor-error
// estimates and zero the error state.
//
// Thread safety: an object is used by one thread; distinct objects share
// nothing (no global state). No heap allocation after Reset() (the RTS
// recorder allocates only in its Reserve()).
#include <cstdint>

#include <Eigen/Core>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/filter/config.hpp"
#include "sinsid/filter/error_model.hpp"
#include "sinsid/filter/sensor_errors.hpp"
#include "sinsid/filter/state_layout.hpp"
#include "sinsid/ins/mechanization.hpp"
#include "sinsid/io/drive.hpp"

namespace sinsid::filter {

template <int N>
class RtsRecorderT;

enum class UpdateKind : uint8_t { kGnssPosition, kGnssVelocity, kGeneric };
enum class UpdateOutcome : uint8_t {
  kAccepted,  ///< applied with its own R
  kInflated,  ///< applied with S inflated by the robust gate
  kRejected,  ///< failed the chi-square gate, not applied
  kSkipped,   ///< not applied: disabled, no data, or S not positive definite
};

/// One measurement update (always reported, also when rejected).
struct UpdateReport {
  UpdateKind kind = UpdateKind::kGeneric;
  UpdateOutcome outcome = UpdateOutcome::kSkipped;
  TimeNs t_ns = 0;
  Vec3 innovation = Vec3::Zero();   ///< nu = z - H x_pred (GNSS minus INS), ENU (m or m/s)
  Mat3 S = Mat3::Zero();            ///< innovation covariance H P H' + R before inflation
  double d2 = 0.0;                  ///< nu' S^-1 nu (before inflation)
  double log_det_S = 0.0;           ///< ln det S (before inflation)
  double inflation = 1.0;           ///< lambda applied to S (1 unless kInflated)
  /// Identification objective term of this update: nu' S_used^-1 nu + ln det S_used
  /// (S_used = inflation * S); 0 unless applied. The constant 3 ln(2 pi) is omitted.
  [[nodiscard]] double objective() const { return objective_term; }
  double objective_term = 0.0;
};

/// Result of UpdateGnss (position then velocity, sequentially).
struct GnssUpdateReport {
  UpdateReport position;
  UpdateReport velocity;
  bool any_applied = false;   ///< true: *nav changed, reset the mechanization with it
};

/// Counters of one replay (cheap to copy; the replay copies them into its summary).
struct FilterStats {
  int64_t covariance_steps = 0;
  int64_t updates_accepted = 0;
  int64_t updates_inflated = 0;
  int64_t updates_rejected = 0;
  int64_t updates_skipped = 0;
  int64_t position_rejected = 0;
  int64_t velocity_rejected = 0;
  /// Updates applied with inflation after max_consecutive_rejections rejections.
  int64_t gate_recoveries = 0;
  /// Covariance had a non-finite or non-positive diagonal entry and was reset
  /// to the configured prior (never a silent NaN).
  int64_t divergence_resets = 0;
  TimeNs last_divergence_t_ns = -1;
  /// Innovation covariance S not positive definite (update skipped).
  int64_t singular_innovations = 0;
  /// Sum of UpdateReport::objective_term over applied updates.
  double objective_sum = 0.0;
  int64_t objective_dims = 0;  ///< number of scalar observations in objective_sum
};

template <int N>
class EskfT {
 public:
  using Layout = StateLayout<N>;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  using Mat3N = Eigen::Matrix<double, 3, N>;
  static constexpr int kN = N;

  explicit EskfT(const earth::Ellipsoid& ell);

  /// Start a replay: validates cfg (error on invalid), sets P0 from cfg,
  /// sensor-error estimates to `sensor0` (lever arm from cfg.lever_arm_b_m
  /// unless sensor0 carries one), clears statistics. `nav0` gives the time origin.
  Status Reset(const EskfConfig& cfg, const ins::NavState& nav0, const SensorErrors& sensor0 = {});
  /// Replace the covariance (e.g. with the fine-alignment result); symmetrized.
  void SetCovariance(const MatN& P);
  /// The prior P0 implied by cfg (also the divergence fallback).
  [[nodiscard]] static MatN InitialCovariance(const EskfConfig& cfg);

  /// One corrected IMU interval and the mechanization state at its end.
  void Predict(const ins::ImuIncrement& inc, const ins::NavState& nav_after);
  /// The same from the mechanization after its Update (same bits): reads only
  /// its attitude per sample and its full state at a covariance step.
  void Predict(const ins::ImuIncrement& inc, const ins::Mechanization& mech_after);
  /// Propagate the covariance over the pending accumulated interval now.
  void FlushPropagation(const ins::NavState& nav);

  /// Eq. (7) then Eq. (8), each a 3-vector Joseph update with the robust gate;
  /// corrects *nav (position, velocity, attitude) and the sensor errors.
  GnssUpdateReport UpdateGnss(const io::GnssEpoch& gnss, ins::NavState* nav);
  UpdateReport UpdateGnssPosition(const io::GnssEpoch& gnss, ins::NavState* nav);
  UpdateReport UpdateGnssVelocity(const io::GnssEpoch& gnss, ins::NavState* nav);
  /// Generic 3-vector update nu = H x + v, v ~ N(0, R) (e.g. a zero-velocity or
  /// known-position update: Eq. (5) with the initial-alignment position).
  UpdateReport UpdateGeneric(const Vec3& innovation, const Mat3N& H, const Mat3& R,
                             RobustAction action, double chi2_threshold, ins::NavState* nav);

  /// Freeze the robust gate for the next position / velocity update: the
  /// given UpdateOutcome (as int; -1 = decide as usual) replaces the chi-square
  /// decision (kInflated uses lambda = max(1, d2 / threshold)). Used to
  /// differentiate the replay with the discrete gate decisions held fixed.
  void ForceNextGate(int position_outcome, int velocity_outcome) {
    forced_[static_cast<int>(UpdateKind::kGnssPosition)] = position_outcome;
    forced_[static_cast<int>(UpdateKind::kGnssVelocity)] = velocity_outcome;
  }

  [[nodiscard]] const MatN& P() const { return P_; }
  [[nodiscard]] const SensorErrors& sensor_errors() const { return sensor_; }
  [[nodiscard]] const ImuCorrector& corrector() const { return corrector_; }
  [[nodiscard]] const FilterStats& stats() const { return stats_; }
  [[nodiscard]] const EskfConfig& config() const { return cfg_; }
  /// Mean body rate of the last interval (for the velocity lever-arm term).
  [[nodiscard]] const Vec3& omega_ib_b_radps() const { return omega_last_b_; }

  /// Attach a recorder for the RTS smoother (nullptr detaches). Not owned.
  void AttachRecorder(RtsRecorderT<N>* rec) { recorder_ = rec; }

  /// Apply an error estimate (truth minus estimate) to a navigation state:
  /// p += dr (ENU metres -> rad), v += dv, q_n_b <- Exp(phi) q_n_b.
  static void ApplyNavCorrection(const earth::Ellipsoid& ell, const VecN& dx, ins::NavState* nav);
  /// Apply the sensor part of dx to the sensor-error estimates.
  static void ApplySensorCorrection(const VecN& dx, SensorErrors* s);

 private:
  void Propagate(const ins::NavState& nav);
  bool Accumulate(const ins::ImuIncrement& inc, const Quat& q_n_b, TimeNs t_ns);  ///< true: a covariance step is due
  void GuardCovariance(TimeNs t_ns);
  UpdateReport Update3(UpdateKind kind, TimeNs t_ns, const Vec3& nu, const Mat3N& H, const Mat3& R,
                       RobustAction action, double chi2_threshold, ins::NavState* nav);

  earth::Ellipsoid ell_;
  EskfConfig cfg_;
  MatN P_ = MatN::Identity();
  MatN P0_ = MatN::Identity();
  SensorErrors sensor_;
  ImuCorrector corrector_;
  FilterStats stats_;
  Eigen::Matrix<double, N - 9, 1> alpha_sensor_;
  Eigen::Matrix<double, N - 9, 1> sigma_sensor_;
  // Accumulators over the current covariance interval.
  double acc_dt_s_ = 0.0;
  Vec3 acc_dtheta_b_ = Vec3::Zero();
  Vec3 acc_dv_b_ = Vec3::Zero();
  Vec3 acc_dv_n_ = Vec3::Zero();
  Mat3 acc_R_n_b_dt_ = Mat3::Zero();
  Vec3 omega_last_b_ = Vec3::Zero();
  TimeNs t_last_ns_ = 0;
  int rejected_run_[3] = {0, 0, 0};  ///< consecutive rejections per UpdateKind
  int forced_[3] = {-1, -1, -1};     ///< ForceNextGate, consumed by the next update of the kind
  RtsRecorderT<N>* recorder_ = nullptr;
};

extern template class EskfT<15>;
extern template class EskfT<21>;
extern template class EskfT<33>;
extern template class EskfT<36>;
using Eskf15 = EskfT<15>;
using Eskf21 = EskfT<21>;
using Eskf33 = EskfT<33>;
using Eskf36 = EskfT<36>;

}  // namespace sinsid::filter
