// PP §2 calibration compensation: evaluation of K(T)^-1 and b(T).
#include "sensor/pp/compensation.hpp"

#include <cmath>

namespace sinsid::sensor::pp {

// PP §2: per-axis rows of K(T_i) and b_i(T_i); A = R_b_s K^-1, so that
// omega_b = A (u - b). Re-evaluated only when a temperature moved.
void UpdateCompensation(Compensation& comp, const ImuCalibration& cal, const PrimaryProcessingConfig::Calibration& cc,
                        int triad, const float* T_degC, bool force) {
  auto& cp = comp.triad[static_cast<size_t>(triad)];
  if (!force && cp.valid) {
    const double thr = cc.temperature_update_threshold_degC;
    bool moved = false;
    for (int i = 0; i < 3; ++i) moved = moved || std::fabs(T_degC[i] - cp.T_degC[static_cast<size_t>(i)]) > thr;
    if (!moved) return;
    // Exactly equal temperatures never trigger (threshold 0 means "on change").
    if (thr == 0.0) {
      bool changed = false;
      for (int i = 0; i < 3; ++i) changed = changed || T_degC[i] != cp.T_degC[static_cast<size_t>(i)];
      if (!changed) return;
    }
  }
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(T_degC[i])) return;  // keep the last valid compensation
  }
  const TriadCalibration& tc = triad == 0 ? cal.gyro : cal.accel;
  if (!cc.enabled) {
    cp.A = comp.R_b_s;
    cp.b.setZero();
  } else {
    Mat3 K;
    Vec3 b;
    for (int i = 0; i < 3; ++i) {
      const double T = T_degC[i];
      K.row(i) = tc.K(T).row(i);
      b(i) = tc.Bias(T)(i);
    }
    const double det = K.determinant();
    if (!(std::fabs(det) > 1e-6) && cp.valid) return;  // absurd thermal model: keep the last one
    cp.A = comp.R_b_s * K.inverse();
    cp.b = b;
  }
  for (int i = 0; i < 3; ++i) cp.T_degC[static_cast<size_t>(i)] = T_degC[i];
  cp.valid = true;
  UpdateCompensationLanes(comp);
}

void UpdateCompensationLanes(Compensation& cp) {
  for (size_t i = 0; i < 3; ++i) {
    for (size_t j = 0; j < 3; ++j)
      cp.A_lanes[i][j] =
          Lanes(cp.triad[0].A(Eigen::Index(i), Eigen::Index(j)), cp.triad[1].A(Eigen::Index(i), Eigen::Index(j)));
    cp.b_lanes[i] = Lanes(cp.triad[0].b[Eigen::Index(i)], cp.triad[1].b[Eigen::Index(i)]);
    cp.T_eval_degC[i] = cp.triad[0].T_degC[i];
    cp.T_eval_degC[i + 3] = cp.triad[1].T_degC[i];
  }
}

}  // namespace sinsid::sensor::pp
