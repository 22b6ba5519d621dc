#pragma once
// Test helper: replay a simulated drive (perfect or not) through the
// mechanization and compare with the truth at every truth record.
#include <algorithm>
#include <cmath>

#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::test {

struct ReplayErrors {
  double max_pos_m = 0.0;        ///< horizontal + vertical 3-D position error
  double max_horiz_m = 0.0;
  double max_vel_mps = 0.0;
  double max_att_rad = 0.0;
  double final_pos_m = 0.0;
};

inline ReplayErrors ReplayAgainstTruth(const sim::SimulationResult& r, ins::IntegrationMethod method,
                                       ins::NavFrame frame, double t_start_s = 0.0) {
  const earth::Ellipsoid ell = earth::Ellipsoid::Wgs84();
  ins::Mechanization mech(ell, method, frame);
  const auto& truth = r.truth.records;
  size_t ti = 0;
  while (ti < truth.size() && sinsid::NsToS(truth[ti].t_ns) < t_start_s - 1e-9) ++ti;
  mech.Reset(r.truth.StateAt(ti));
  TimeNs t_prev = truth[ti].t_ns;
  ReplayErrors e;
  const auto& recs = r.drive.imu.records;
  size_t k = static_cast<size_t>(std::lower_bound(recs.begin(), recs.end(), t_prev + 1,
                                                  [](const io::ImuRecord& a, TimeNs t) { return a.t_ns < t; }) -
                                 recs.begin());
  ++ti;
  for (; k < recs.size() && ti < truth.size(); ++k) {
    ins::ImuIncrement inc;
    inc.t_ns = recs[k].t_ns;
    inc.dt_s = NsToS(recs[k].t_ns - t_prev);
    inc.dtheta_b_rad = Vec3(recs[k].gyro[0], recs[k].gyro[1], recs[k].gyro[2]);
    inc.dv_b_mps = Vec3(recs[k].accel[0], recs[k].accel[1], recs[k].accel[2]);
    t_prev = recs[k].t_ns;
    mech.Update(inc);
    if (recs[k].t_ns != truth[ti].t_ns) continue;
    const ins::NavState& s = mech.state();
    const ins::NavState ts = r.truth.StateAt(ti);
    const earth::Radii rr = earth::RadiiOfCurvature(ell, ts.lat_rad);
    const double dn = (s.lat_rad - ts.lat_rad) * (rr.R_meridian_m + ts.h_m);
    const double de = std::remainder(s.lon_rad - ts.lon_rad, 2 * kPi) * (rr.R_prime_vertical_m + ts.h_m) *
                      std::cos(ts.lat_rad);
    const double du = s.h_m - ts.h_m;
    const double horiz = std::hypot(dn, de);
    e.max_horiz_m = std::max(e.max_horiz_m, horiz);
    e.final_pos_m = std::sqrt(horiz * horiz + du * du);
    e.max_pos_m = std::max(e.max_pos_m, e.final_pos_m);
    e.max_vel_mps = std::max(e.max_vel_mps, (s.v_n_mps - ts.v_n_mps).norm());
    e.max_att_rad = std::max(e.max_att_rad, RotationVectorFromQuat(ts.q_n_b.conjugate() * s.q_n_b).norm());
    ++ti;
  }
  return e;
}

}  // namespace sinsid::test
