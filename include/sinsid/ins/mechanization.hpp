#pragma once
// Strapdown mechanization in the local-level ENU frame or a wander-azimuth
// frame, driven by compensated body-frame increments. Per-sample Update() does
// no heap allocation, no virtual dispatch and, in normal driving, no square
// root, division or trigonometric call (docs/mechanization.md sec. 3.1, 3.2, 5).
// References: Savage, Strapdown Analytics ch. 7 (coning/sculling), Titterton &
// Weston ch. 11.
#include <cmath>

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

namespace internal {

/// Ellipsoid and normal-gravity constants folded once for the per-sample
/// formulas (docs/mechanization.md sec. 3.1). Internal to the mechanization.
struct EarthConstants {
  double a_m = 0.0, e2 = 0.0;
  double b_m = 0.0;                     ///< a (1 - e^2)
  double a_e2_m = 0.0;                  ///< a e^2
  double omega_ie_radps = 0.0;
  double gamma_e_mps2 = 0.0;            ///< Somigliana gamma_e
  double gamma_e_k_mps2 = 0.0;          ///< gamma_e k
  double h1_pm = 0.0, h2_pm = 0.0;      ///< free-air: 2 (1 + f + m)/a, 4 f/a
  double h3_pm2 = 0.0;                  ///< free-air: 3/a^2
};
EarthConstants MakeEarthConstants(const earth::Ellipsoid& ell);

/// v + d_ds (sin lat - sin lat_ref) + d_dh (h - h_ref).
struct Linear2 {
  double v = 0.0, d_ds = 0.0, d_dh = 0.0;
  [[nodiscard]] double At(double ds, double dh) const { return v + d_ds * ds + d_dh * dh; }
};

/// First-order model of the position-dependent factors of the mechanization
/// about (sin lat_ref, h_ref), valid for |sin lat - sin lat_ref| <= max_dsin and
/// |h - h_ref| <= max_dh_m: second-order remainder < 3e-14 relative (the ENU tan
/// term < 2e-11 of 1/(R_N + h) up to 85 deg)
/// (docs/mechanization.md sec. 3.1). Internal to the mechanization.
struct PositionModel {
  double sin_lat_ref = 0.0, h_ref_m = 0.0;
  double max_dsin = -1.0;  ///< validity half-width in sin(lat); < 0: no model yet
  double max_dh_m = -1.0;
  Linear2 inv_RN_h;          ///< 1/(R_N + h) (1/m)
  Linear2 delta;             ///< (1/(R_M + h) - 1/(R_N + h)) / cos^2(lat) (1/m)
  Linear2 tan_lat_inv_RN_h;  ///< tan(lat)/(R_N + h) (1/m); ENU vertical transport rate
  Linear2 gamma0_mps2;       ///< Somigliana normal gravity on the ellipsoid (d_dh = 0)
  [[nodiscard]] bool Contains(double ds, double dh) const {
    return std::abs(ds) <= max_dsin && std::abs(dh) <= max_dh_m;
  }
};
/// Exact values and first derivatives at (sin_lat, h_m). The box is
/// |d sin lat| <= 1e-6 (times cos^2 lat in ENU, for the tan term) and |dh| <= 1 m.
PositionModel BuildPositionModel(const EarthConstants& c, double sin_lat, double h_m, NavFrame frame);
/// gamma(h)/gamma_0 = 1 - h1 h + h2 sin^2(lat) h + h3 h^2 (Groves 2.140), exact.
inline double HeightGravityFactor(const EarthConstants& c, double sin2_lat, double h_m) {
  return 1.0 + h_m * (c.h3_pm2 * h_m + c.h2_pm * sin2_lat - c.h1_pm);
}

}  // namespace internal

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
  /// The attitude alone, q_n_b of state() (state() calls it: the same
  /// bits), without the latitude / longitude conversion: what the filter's
  /// per-sample accumulation needs (two atan2 and a hypot less per sample).
  [[nodiscard]] const Quat& q_n_b() const;
  [[nodiscard]] TimeNs t_ns() const { return t_ns_; }
  /// Current wander angle (0 in ENU mode up to rounding).
  [[nodiscard]] double wander_angle_rad() const;

  [[nodiscard]] IntegrationMethod method() const { return method_; }
  [[nodiscard]] NavFrame frame() const { return frame_; }

 private:
  /// Position-dependent quantities at one epoch (docs/mechanization.md sec. 3.1).
  struct Local {
    double omega_ie_x, omega_ie_y, omega_ie_z;  ///< omega_ie_f, Earth rate resolved in f (rad/s)
    double D_xx, D_xy, D_yy;  ///< horizontal curvature in f (1/m): omega_ef_f,xy = D (Up x v_f)
    double tan_lat_inv_RN_h;  ///< tan(lat)/(R_N + h) (1/m), ENU vertical transport rate; 0 in w
    double g_mps2;            ///< normal gravity magnitude
  };
  /// Local terms at the current position; rebuilds pm_ when it left its box.
  [[nodiscard]] Local LocalTerms();

  internal::EarthConstants c_;
  IntegrationMethod method_;
  NavFrame frame_;

  TimeNs t_ns_ = 0;
  Quat q_f_b_ = Quat::Identity();  ///< rotates body vectors into f
  Vec3 v_f_ = Vec3::Zero();        ///< velocity w.r.t. Earth, resolved in f
  Quat q_e_f_ = Quat::Identity();  ///< rotates f vectors into ECEF (position + wander angle)
  double h_m_ = 0.0;               ///< ellipsoidal height

  Vec3 dtheta_prev12_b_ = Vec3::Zero();  ///< dtheta_{k-1} / 12 (rad), pre-scaled for coning/sculling
  Vec3 dv_prev12_b_ = Vec3::Zero();      ///< dv_{k-1} / 12 (m/s), pre-scaled for sculling
  double dt_prev_s_ = 0.0;
  Vec3 omega_in_prev_f_ = Vec3::Zero();  ///< omega_in_f at epoch k-2, for midpoint extrapolation
  Vec3 a_prev_f_ = Vec3::Zero();         ///< a_f at epoch k-2 (gravity + Coriolis)
  bool has_prev_ = false;
  int steps_since_renorm_ = 0;     ///< quaternions are renormalized every few steps (docs sec. 3.2)
  internal::PositionModel pm_;     ///< radii and gravity about a nearby reference point

  mutable NavState out_;
  mutable double out_alpha_rad_ = 0.0;
  mutable bool out_valid_ = false;
  mutable bool att_valid_ = false;  ///< out_.q_n_b and out_alpha_rad_ are current (q_n_b())
};

}  // namespace sinsid::ins
