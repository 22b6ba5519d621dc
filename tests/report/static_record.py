#!/usr/bin/env python3
"""Static IMU record for the Allan report test (stdlib only, seeded): per axis
white noise plus a first-order Gauss-Markov process (tau 50 s), 100 Hz, as a
CSV `sinsid allan --rate-hz 100` reads (gyro rad/s, accelerometer m/s^2).

usage: static_record.py OUT.csv N_SAMPLES"""
import math, random, sys

out, n, dt = sys.argv[1], int(sys.argv[2]), 0.01
rnd = random.Random(7)
phi = math.exp(-dt / 50.0)
drive = math.sqrt(1 - phi * phi)  # stationary AR(1): Var(w) = sigma^2 (1 - phi^2)
sig_w = [2e-4, 2.5e-4, 3e-4, 2e-3, 2.5e-3, 3e-3]
sig_gm = [2e-5, 3e-5, 2.5e-5, 3e-4, 2e-4, 2.5e-4]
mean = [0.0, 0.0, 5.8e-5, 0.0, 0.0, 9.81]
gm = [0.0] * 6
with open(out, "w") as f:
    f.write("gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z\n")
    for _ in range(n):
        row = []
        for c in range(6):
            gm[c] = phi * gm[c] + sig_gm[c] * drive * rnd.gauss(0, 1)
            row.append("%.9g" % (mean[c] + gm[c] + sig_w[c] * rnd.gauss(0, 1)))
        f.write(",".join(row) + "\n")
