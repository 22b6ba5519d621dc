#pragma once
// Reference trajectories for scoring a replay (INS minus truth) from other
// generators' truth files. Our own simulator's truth file is converted by the
// CLI (sim::ReadTruth), since the replay stage does not depend on sim.
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/replay/replay.hpp"

namespace sinsid::replay {

/// Truth of a gnss-ins-sim output folder `dir` (github.com/Aceinna/gnss-ins-sim;
/// format in shared/datasets/README.md), on the time base of
/// `sinsid import gnss-ins-sim dir` (io::ImportGnssInsSim): row i of the truth
/// files belongs to the IMU time time.csv[i] (s from 0, t_ns = round(1e9 t)).
/// Files (each `NAME.csv` or `NAME.csv.gz`, in `dir/truth/` or else in `dir/`):
///   ref_pos      lat, lon (deg or rad), alt (m, ellipsoidal)
///   ref_vel      v_N, v_E, v_D (m/s), the NED frame; converted to ENU
///   ref_att_quat q0..q3 scalar first, body(FRD)-to-NED (optional: else
///                ref_att_euler yaw, pitch, roll (deg or rad), Z-Y-X w.r.t. NED,
///                R_ned_b = Rz(yaw) Ry(pitch) Rx(roll), our convention; else no attitude)
/// q_n_b = q_enu_ned * q_ned_b. Errors name file, line and column; the row
/// counts must equal that of time.csv.
Expected<ReferenceTrajectory> LoadGnssInsSimTruth(const std::string& dir);

}  // namespace sinsid::replay
