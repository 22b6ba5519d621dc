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

}  // namespace sinsid::ins
