#pragma once
// Configuration of the error-state Kalman filter: a plain struct, cheap to
// copy and modify between replays (optimizers change alpha/sigma per call).
// SI units inside; JSON with edge units (schemas/filter-config.schema.json).
#include <string>

#include <nlohmann/json.hpp>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"

namespace sinsid::filter {

/// First-order Gauss-Markov process per axis, Eq. (9)-(10):
///   dw/dt = -alpha w + sigma sqrt(2 alpha) xi,  R(t) = sigma^2 exp(-alpha |t|).
/// alpha = 1/tau; alpha = 0 is a random constant with prior standard deviation
/// sigma (no driving noise). The stationary sigma is also the prior P0.
struct GaussMarkov3 {
  Vec3 sigma = Vec3::Zero();       ///< stationary standard deviation (SI unit of the state)
  Vec3 alpha_per_s = Vec3::Zero(); ///< 1/tau (1/s), >= 0
  static GaussMarkov3 FromTau(const Vec3& sigma, const Vec3& tau_s);
};

/// Exact discretization of Eq. (9) over dt: w_k+1 = phi w_k + q^(1/2) n,
/// phi = exp(-alpha dt), q = sigma^2 (1 - exp(-2 alpha dt)).
struct GaussMarkovDiscrete {
  double phi;
  double q;
};
GaussMarkovDiscrete DiscretizeGaussMarkov(double sigma, double alpha_per_s, double dt_s);

/// What the robust chi-square innovation gate does with an outlier.
enum class RobustAction {
  kNone,     ///< no gate (the statistic is still computed and reported)
  kReject,   ///< skip the update, count it
  kInflate,  ///< S <- lambda S with lambda = d2 / threshold (R += (lambda-1) S), count it
};

struct GnssUpdateConfig {
  /// Use the epoch's own 1-sigma (GnssEpoch::sigma_*) when present (>= 0).
  bool use_epoch_sigmas = true;
  Vec3 pos_sigma_enu_m = Vec3(1.0, 1.0, 2.0);        ///< fallback / configured 1-sigma
  Vec3 vel_sigma_enu_mps = Vec3(0.05, 0.05, 0.1);    ///< fallback / configured 1-sigma
  /// Multiplies whichever sigma is used (tuning knob for optimizers).
  double sigma_scale = 1.0;
  bool use_position = true;   ///< Eq. (7)
  bool use_velocity = true;   ///< Eq. (8), only on epochs with has_velocity
  RobustAction action = RobustAction::kReject;
  /// Threshold on d2 = nu' S^-1 nu (3 dof); 16.27 = chi2_3 quantile 0.999.
  double chi2_threshold = 16.27;
  /// Divergence protection of the gate: after this many consecutive rejected
  /// updates of one kind (position or velocity), the next one is applied with
  /// inflated S instead (as kInflate) and counted as a gate recovery. Without
  /// it, an INS that drifted beyond the gate during an outage would reject
  /// every later fix and never recover. 0 disables the recovery.
  int max_consecutive_rejections = 5;
};

struct EskfConfig {
  // --- white sensor noise (continuous-time densities) ---
  Vec3 gyro_arw_rad_per_sqrt_s = Vec3::Constant(0.05 * kDegToRad / 60.0);  ///< angle random walk
  Vec3 accel_vrw_mps_per_sqrt_s = Vec3::Constant(50e-6 * kStandardGravity_mps2);  ///< velocity random walk
  // --- Gauss-Markov sensor errors, Eq. (9)-(10), sensor frame s ---
  GaussMarkov3 gyro_bias = GaussMarkov3::FromTau(Vec3::Constant(0.2 * kDegPerHToRadPerS), Vec3::Constant(720.0));
  GaussMarkov3 accel_bias = GaussMarkov3::FromTau(Vec3::Constant(100.0 * kUgToMps2), Vec3::Constant(960.0));
  // --- augmented states (used only by layouts that have them) ---
  GaussMarkov3 gyro_scale{.sigma = Vec3::Constant(300e-6), .alpha_per_s = Vec3::Zero()};
  GaussMarkov3 accel_scale{.sigma = Vec3::Constant(300e-6), .alpha_per_s = Vec3::Zero()};
  /// One sigma/alpha for all six off-diagonal terms of a triad.
  double gyro_misalignment_sigma_rad = 60.0 * kArcsecToRad;
  double accel_misalignment_sigma_rad = 60.0 * kArcsecToRad;
  Vec3 lever_arm_sigma_m = Vec3::Constant(0.1);
  // --- initial uncertainty of the navigation errors ---
  Vec3 initial_pos_sigma_enu_m = Vec3(5.0, 5.0, 5.0);
  Vec3 initial_vel_sigma_enu_mps = Vec3::Constant(0.1);
  Vec3 initial_att_sigma_rad = Vec3(60.0 * kArcsecToRad, 60.0 * kArcsecToRad, 0.5 * kDegToRad);
  // --- geometry ---
  Mat3 R_b_s = Mat3::Identity();             ///< IMU mounting (DriveMetadata::q_b_s)
  Vec3 lever_arm_b_m = Vec3::Zero();         ///< nominal antenna lever arm, body axes
  // --- propagation ---
  /// Covariance propagation interval, independent of the IMU rate. <= the IMU
  /// interval means "every sample".
  double covariance_dt_s = 0.1;
  /// Propagate the sensor-error estimates with E[dw/dt] = -alpha w between
  /// updates (model-consistent closed loop); false holds them constant.
  bool decay_sensor_estimates = true;
  GnssUpdateConfig gnss;
  // --- divergence protection ---
  /// Lower bound of diagonal variances enforced after each step (SI^2).
  double min_variance = 1e-30;

  /// True if usable; otherwise *why (if given) names the offending field.
  bool IsValid(std::string* why = nullptr) const;
};

/// JSON with edge units (deg_per_sqrt_h, deg_per_h, ug, ppm, arcsec, tau_s...).
nlohmann::json ToJson(const EskfConfig& c);
/// Parse; missing keys keep defaults; unknown keys and bad values are errors
/// naming the key, prefixed by `where` (e.g. "config.json: filter").
/// Missing keys keep the values of `base` (the defaults, or an IMU preset's).
Expected<EskfConfig> EskfConfigFromJson(const nlohmann::json& j, const std::string& where,
                                        const EskfConfig& base = EskfConfig{});

}  // namespace sinsid::filter
