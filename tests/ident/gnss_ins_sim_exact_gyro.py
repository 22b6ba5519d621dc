#!/usr/bin/env python3
"""Copy a gnss-ins-sim folder with its gyro made consistent with its own reference attitude.

Test helper only (it reads truth/, which sinsid itself never does).

Why: gnss-ins-sim (command type 1) integrates Euler angles forward with piecewise-constant
Euler-angle rates, and writes as gyro sample k the body rate of those Euler rates at the angles
of step k. The rotation from q_n_b(t_k) to q_n_b(t_k+1) of its reference is not the rotation of
that constant body rate: when roll and yaw rates act together (every roll-in and roll-out) they
differ at second order, up to 6.8 deg/h about body y and 3.7 deg/h about body z on the flights.
An exact strapdown integration of the file's gyro therefore leaves the reference attitude by
20-30 arcsec of tilt per turn, while the accelerometers and GNSS follow the reference.

What: sample k keeps its white noise and Gauss-Markov bias and gets the exact rate
    omega_ib_b,k = rotvec(q_n_b,k^-1 q_n_b,k+1) / dt + C_b_n,k omega_in_n,k
in place of the simulator's Euler-rate one:
    gyro'_k = gyro_k + K_gyro (omega_exact_k - omega_sim_k).
omega_sim_k is rebuilt from ref_att_euler (forward differences, body rate of Z-Y-X Euler rates);
the check printed (noise after removing K omega_sim + b_GM: rms ~ ARW / sqrt(dt), no correlation
with the rates) shows that the rebuild is the simulator's.

Usage: gnss_ins_sim_exact_gyro.py SRC_FOLDER DST_FOLDER
"""
import json
import os
import shutil
import sys

import numpy as np

WGS84_A_M, WGS84_E2 = 6378137.0, 6.69437999014e-3
OMEGA_IE_RAD_S = 7.292115e-5


def load(path):
    return np.loadtxt(path, delimiter=",", skiprows=1)


def quat_mul(a, b):  # Hamilton, scalar first
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], 1)


def R_n_b(q):  # DCM body -> NED of q_n_b (scalar first)
    w, x, y, z = q.T
    R = np.empty((len(w), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z); R[:, 0, 1] = 2 * (x * y - w * z); R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z); R[:, 1, 1] = 1 - 2 * (x * x + z * z); R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y); R[:, 2, 1] = 2 * (y * z + w * x); R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def main(src, dst):
    truth = os.path.join(src, "truth")
    q_n_b = load(os.path.join(truth, "ref_att_quat.csv.gz"))
    euler_rad = np.radians(load(os.path.join(truth, "ref_att_euler.csv.gz")))  # yaw, pitch, roll
    llh = load(os.path.join(truth, "ref_pos.csv.gz"))
    v_ned_mps = load(os.path.join(truth, "ref_vel.csv.gz"))
    gyro_rad_s = np.radians(load(os.path.join(src, "gyro-0.csv")))
    t_s = load(os.path.join(src, "time.csv"))
    meta = json.load(open(os.path.join(truth, "meta.json")))
    K_gyro = np.array(meta["K_gyro"])
    dt_s = float(np.median(np.diff(t_s)))
    n = len(gyro_rad_s)
    assert len(q_n_b) == n == len(euler_rad), "reference and gyro rows differ"

    # Exact body rate over [t_k, t_k+1] from the reference quaternions.
    dq = quat_mul(q_n_b[:-1] * np.array([1, -1, -1, -1]), q_n_b[1:])
    dq *= np.sign(dq[:, :1])
    s = np.linalg.norm(dq[:, 1:], axis=1)
    angle = 2 * np.arctan2(s, dq[:, 0])
    omega_nb_exact = dq[:, 1:] * (angle / np.maximum(s, 1e-300))[:, None] / dt_s
    # The simulator's: Z-Y-X Euler rates (forward differences) at the angles of step k.
    de = np.diff(euler_rad, axis=0)
    de = (de + np.pi) % (2 * np.pi) - np.pi
    yaw_dot, pitch_dot, roll_dot = (de / dt_s).T
    _, pitch, roll = euler_rad[:-1].T
    omega_nb_sim = np.stack([roll_dot - yaw_dot * np.sin(pitch),
                             pitch_dot * np.cos(roll) + yaw_dot * np.sin(roll) * np.cos(pitch),
                             -pitch_dot * np.sin(roll) + yaw_dot * np.cos(roll) * np.cos(pitch)], 1)

    # omega_in_n (Earth rate + transport rate), rotated to the body: common to both, for the check.
    lat = np.radians(llh[:, 0]); h = llh[:, 2]
    w = np.sqrt(1 - WGS84_E2 * np.sin(lat) ** 2)
    R_N, R_M = WGS84_A_M / w, WGS84_A_M * (1 - WGS84_E2) / w ** 3
    vn, ve, _ = v_ned_mps.T
    omega_in_n = np.stack([OMEGA_IE_RAD_S * np.cos(lat) + ve / (R_N + h), -vn / (R_M + h),
                           -OMEGA_IE_RAD_S * np.sin(lat) - ve * np.tan(lat) / (R_N + h)], 1)
    omega_in_b = np.einsum("kji,kj->ki", R_n_b(q_n_b[:-1]), omega_in_n[:-1])
    gm_rad_s = np.radians(load(os.path.join(truth, "bias_truth.csv.gz"))[:-1, 4:7] / 3600.0)
    noise = gyro_rad_s[:-1] - (omega_nb_sim + omega_in_b) @ K_gyro.T - gm_rad_s
    coef = np.linalg.lstsq(np.column_stack([omega_nb_sim, np.ones(n - 1)]), noise, rcond=None)[0]
    DPH = np.degrees(1.0) * 3600.0
    print(f"{src}: white noise left {np.round(noise.std(0) * DPH, 2)} deg/h, its regression on the rates "
          f"{np.round(coef[:3].ravel() * 206264.8, 1)} arcsec (both should be noise only)")
    artifact = omega_nb_sim - omega_nb_exact
    print(f"{src}: simulator gyro minus exact rate: rms {np.round(artifact.std(0) * DPH, 2)} deg/h, "
          f"max {np.round(np.abs(artifact).max(0) * DPH, 2)} deg/h")

    if os.path.exists(dst):
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    out = gyro_rad_s.copy()
    out[:-1] += (omega_nb_exact - omega_nb_sim) @ K_gyro.T
    np.savetxt(os.path.join(dst, "gyro-0.csv"), np.degrees(out), delimiter=",", fmt="%.18e",
               header="gyro_x (deg/s),gyro_y (deg/s),gyro_z (deg/s)", comments="")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
