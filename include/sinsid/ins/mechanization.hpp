#pragma once
// Strapdown mechanization in the local-level ENU frame or a wander-azimuth
// frame, driven by compensated body-frame increments. Per-sample Update() does
// no heap allocation and no virtual dispatch (fixed-size Eigen types).
// References: Savage, Strapdown Analytics ch. 7 (coning/sculling), Titterton &
// Weston ch. 11.
#include "sinsid/core/conventions.hpp"
#include "sinsid/core/time.hpp"
#include "sinsid/earth/earth.hpp"

namespace sinsid::ins {

enum class IntegrationMethod {
  kFirstOrder,                ///< one increment per step, no coning/sculling terms
  kTwoSampleConingSculling,   ///< two-sample coning + sculling + rotation compensation
};

/// Navigation frame selected by named constructor (conventions: no bools).
class NavFrame {
 public:
  static NavFrame Enu() { return NavFrame(false); }
  /// Wander azimuth ("free in azimuth", the paper's q1 frame): omega_en has no
  /// vertical component; outputs are still converted to ENU.
  static NavFrame WanderAzimuth() { return NavFrame(true); }
  [[nodiscard]] bool is_wander_azimuth() const { return wander_; }

 private:
  explicit NavFrame(bool w) : wander_(w) {}
  bool wander_;
};

/// Navigation state, output always in ENU.
struct NavState {
  TimeNs t_ns = 0;
  Quat q_n_b = Quat::Identity();    ///< rotates body (FRD) vectors into n (ENU)
  Vec3 v_n_mps = Vec3::Zero();      ///< V_E, V_N, V_U of the IMU
  double lat_rad = 0.0;             ///< geodetic latitude of the IMU
  double lon_rad = 0.0;
  double h_m = 0.0;                 ///< ellipsoidal height
};

/// One IMU interval (t_prev, t] in the body frame, sensor errors compensated.
struct ImuIncrement {
  TimeNs t_ns = 0;                  ///< end of the interval
  double dt_s = 0.0;
  Vec3 dtheta_b_rad = Vec3::Zero(); ///< integral of omega_ib_b
  Vec3 dv_b_mps = Vec3::Zero();     ///< integral of f_b
};


/// Strapdown mechanization (docs/mechanization.md). Integrates attitude,
/// velocity and position from body-frame increments in the frame f chosen at
/// construction (f = n = ENU, or f = w = wander azimuth); state() converts to
/// ENU. Update() allocates nothing and makes no virtual call.
///
/// kTwoSampleConingSculling (Savage, Strapdown Analytics sec. 7.1.1, 7.2.2):
///   phi_b   = dtheta_k + dtheta_{k-1} x dtheta_k / 12                 (coning)
///   dv_sf_b = dv_k + 0.5 dtheta_k x dv_k                               (rotation)
///           + (dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k) / 12        (sculling)
///   Earth rate, transport rate, gravity and Coriolis at the interval
///   midpoint, extrapolated from the two previous epochs.
/// kFirstOrder: phi_b = dtheta_k, dv_sf_b = dv_k, Earth terms at the start.
/// The two-sample terms assume equal intervals: when dt changes by more than
/// 1 % (a gap), the previous increment is discarded for that step.
class Mechanization {
 public:
  Mechanization(const earth::Ellipsoid& ellipsoid, IntegrationMethod method, NavFrame frame);

  /// Start from `s` (ENU). In wander-azimuth mode the initial wander angle is
  /// `wander_angle_rad` (angle from East to the w x-axis, counter-clockwise about Up).
  void Reset(const NavState& s, double wander_angle_rad = 0.0);
  /// Advance by one interval ending at inc.t_ns (inc.dt_s > 0).
  void Update(const ImuIncrement& inc);
  /// Current state in ENU. Converted lazily from the internal frame on the
  /// first call after an Update (cached; not safe for concurrent callers).
  [[nodiscard]] const NavState& state() const;
  /// Current wander angle (0 in ENU mode up to rounding).
  [[nodiscard]] double wander_angle_rad() const;

  [[nodiscard]] IntegrationMethod method() const { return method_; }
  [[nodiscard]] NavFrame frame() const { return frame_; }

 private:
  /// Earth-dependent terms at one epoch, resolved in f.
  struct EarthTerms {
    Vec3 omega_in_f = Vec3::Zero();  ///< omega_ie_f + omega_ef_f (rad/s)
    Vec3 a_f = Vec3::Zero();         ///< g_f - (2 omega_ie_f + omega_ef_f) x v_f (m/s^2)
  };
  struct Local {  ///< position-dependent quantities at one epoch
    double sin_lat, cos_lat, cos_alpha, sin_alpha, inv_RM_h, inv_RN_h, inv_W;
    Vec3 omega_ie_f;
  };
  [[nodiscard]] Local LocalAt() const;
  [[nodiscard]] Vec3 TransportRate_f(const Local& l, const Vec3& v_f) const;

  earth::Ellipsoid ell_;
  earth::NormalGravityConstants gravity_;
  IntegrationMethod method_;
  NavFrame frame_;

  TimeNs t_ns_ = 0;
  Quat q_f_b_ = Quat::Identity();  ///< rotates body vectors into f
  Vec3 v_f_ = Vec3::Zero();        ///< velocity w.r.t. Earth, resolved in f
  Quat q_e_f_ = Quat::Identity();  ///< rotates f vectors into ECEF (position + wander angle)
  double h_m_ = 0.0;               ///< ellipsoidal height

  Vec3 dtheta_prev_b_ = Vec3::Zero();
  Vec3 dv_prev_b_ = Vec3::Zero();
  double dt_prev_s_ = 0.0;
  EarthTerms earth_prev_;          ///< at epoch k-2, for midpoint extrapolation
  bool has_prev_ = false;

  mutable NavState out_;
  mutable double out_alpha_rad_ = 0.0;
  mutable bool out_valid_ = false;
};

}  // namespace sinsid::ins
