#pragma once
// PP §2 calibration compensation with thermal terms and the mounting
// rotation: omega_b = R_b_s K(T)^-1 (u - b(T)), PP eq. (2.2).
#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

/// Calibration + mounting of one triad, evaluated at the cached temperatures.
struct TriadCompensation {
  Mat3 A = Mat3::Identity();  // R_b_s * K(T)^-1
  Vec3 b = Vec3::Zero();      // b(T) in rate units (sensor frame)
  std::array<double, 3> T_degC{};
  bool valid = false;
};

/// Both triads, and the same with the two triads side by side: per axis i
/// an Eigen::Array2d (gyro, accel), one SSE2 packet (PP §9).
struct Compensation {
  Mat3 R_b_s = Mat3::Identity();
  std::array<TriadCompensation, 2> triad{};
  alignas(16) A6<double> T_eval_degC{};          // triad[0].T_degC, triad[1].T_degC
  std::array<std::array<Lanes, 3>, 3> A_lanes;  // (A_gyro(i, j), A_accel(i, j)), PP eq. (2.2)
  std::array<Lanes, 3> b_lanes;                 // (b_gyro(i), b_accel(i))
};

/// Re-evaluates triad 0 (gyro) or 1 (accel) at T_degC when a temperature
/// moved by more than the threshold (or `force`).
void UpdateCompensation(Compensation& cp, const ImuCalibration& cal, const PrimaryProcessingConfig::Calibration& cc,
                        int triad, const float* T_degC, bool force);
void UpdateCompensationLanes(Compensation& cp);

/// Pre-check of the six axes at once: some |T - T_eval| > thr, or a triad not
/// yet evaluated (then UpdateCompensation decides). A NaN temperature never
/// passes (nor does it in UpdateCompensation()).
SINSID_PP_INLINE bool TemperatureMoved(const Compensation& cp, const io::ImuTemperature& T, double thr) {
  // |T - T_eval| - thr > 0 <=> |T - T_eval| > thr. The packets are built
  // from scalars (no store-to-load forwarding stall).
  const float* Tg = T.gyro_degC;
  const float* Ta = T.accel_degC;
  const Lanes T01(Tg[0], Tg[1]), T23(Tg[2], Ta[0]), T45(Ta[1], Ta[2]);
  const Lanes dT = ((T01 - Eigen::Map<const Lanes, Eigen::Aligned16>(cp.T_eval_degC.data())).abs() - thr)
                       .max((T23 - Eigen::Map<const Lanes, Eigen::Aligned16>(cp.T_eval_degC.data() + 2)).abs() - thr)
                       .max((T45 - Eigen::Map<const Lanes, Eigen::Aligned16>(cp.T_eval_degC.data() + 4)).abs() - thr);
  return dT[0] > 0.0 || dT[1] > 0.0 || !cp.triad[0].valid || !cp.triad[1].valid;
}

/// PP eq. (2.2), gyro and accel in the two lanes (u[j] = (gyro j, accel j)): rate_i = A_i0 d_0 + A_i1
/// d_1 + A_i2 d_2, d = u - b, summed in the order of Eigen's fixed-size 3x3
/// product (rows 0, 1 left to right, row 2 right first), so results are
/// bit-identical to the expression A * (u - b).
SINSID_PP_INLINE void CompensateLanes(const Compensation& cp, const std::array<Lanes, 3>& u,
                                      std::array<Lanes, 3>* rate) {
  std::array<Lanes, 3> d;
  for (size_t j = 0; j < 3; ++j) d[j] = u[j] - cp.b_lanes[j];
  for (size_t i = 0; i < 2; ++i)
    (*rate)[i] = (cp.A_lanes[i][0] * d[0] + cp.A_lanes[i][1] * d[1]) + cp.A_lanes[i][2] * d[2];
  (*rate)[2] = cp.A_lanes[2][0] * d[0] + (cp.A_lanes[2][1] * d[1] + cp.A_lanes[2][2] * d[2]);
}
/// Six channels (gyro x y z, accel x y z) as the three (gyro, accel) packets of CompensateLanes.
SINSID_PP_INLINE std::array<Lanes, 3> ChannelLanes(const std::array<double, kNumChannels>& u) {
  return {Lanes(u[0], u[3]), Lanes(u[1], u[4]), Lanes(u[2], u[5])};
}

}  // namespace sinsid::sensor::pp
