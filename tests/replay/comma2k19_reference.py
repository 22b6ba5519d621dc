#!/usr/bin/env python3
"""comma2k19 global_pose -> a reference folder that `sinsid replay --truth` reads.

global_pose holds the camera's pose from comma's offline INS/GNSS/vision optimiser
(SOURCE.md): frame_gps_times [GPS week, tow s], frame_positions / frame_velocities (ECEF,
camera). The IMU, the camera and the u-blox antenna are in the same device (comma EON);
their offsets (a few cm, not published) are taken as 0: scores below ~0.1 m are not
meaningful. Writes DST/time.csv (GPS seconds, the drive's "gpst" time base),
DST/truth/ref_pos.csv (lat deg, lon deg, h m), DST/truth/ref_vel.csv (N, E, D m/s).

Usage: comma2k19_reference.py SEGMENT_FOLDER DST
"""
import os
import sys

import numpy as np

A_M, E2 = 6378137.0, 6.69437999014e-3


def ecef_to_geodetic(x, y, z):
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1 - E2))
    for _ in range(8):  # Bowring-style fixed point, converges to < 1e-12 rad
        n = A_M / np.sqrt(1 - E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1 - E2 * n / (n + h)))
    n = A_M / np.sqrt(1 - E2 * np.sin(lat) ** 2)
    return lat, lon, p / np.cos(lat) - n


def main(seg, dst):
    gp = os.path.join(seg, "global_pose")
    t = np.load(os.path.join(gp, "frame_gps_times"))
    pos = np.load(os.path.join(gp, "frame_positions"))
    vel = np.load(os.path.join(gp, "frame_velocities"))
    lat, lon, h = ecef_to_geodetic(pos[:, 0], pos[:, 1], pos[:, 2])
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    vn = -sl * co * vel[:, 0] - sl * so * vel[:, 1] + cl * vel[:, 2]
    ve = -so * vel[:, 0] + co * vel[:, 1]
    vd = -cl * co * vel[:, 0] - cl * so * vel[:, 1] - sl * vel[:, 2]
    os.makedirs(os.path.join(dst, "truth"), exist_ok=True)
    gps_s = t[:, 0] * 604800.0 + t[:, 1]
    np.savetxt(os.path.join(dst, "time.csv"), gps_s, fmt="%.6f", header="time (sec)", comments="")
    np.savetxt(os.path.join(dst, "truth", "ref_pos.csv"), np.column_stack([np.degrees(lat), np.degrees(lon), h]),
               delimiter=",", fmt="%.10f", header="ref_pos_lat (deg),ref_pos_lon (deg),ref_pos_alt (m)", comments="")
    np.savetxt(os.path.join(dst, "truth", "ref_vel.csv"), np.column_stack([vn, ve, vd]), delimiter=",", fmt="%.6f",
               header="ref_vel_x (m/s),ref_vel_y (m/s),ref_vel_z (m/s)", comments="")
    print(f"reference: {len(gps_s)} camera poses, {gps_s[0]:.3f} .. {gps_s[-1]:.3f} s (GPS), "
          f"speed {np.hypot(vn, ve).min():.1f}-{np.hypot(vn, ve).max():.1f} m/s")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
