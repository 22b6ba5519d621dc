#!/usr/bin/env bash
# Real data, starts at speed (issue 13 acceptance): the comma2k19 example
# segment (1 min on I-280, phone IMU at 104.4 Hz, u-blox at 10 Hz; SOURCE.md in
# ../shared/datasets/comma2k19-example1). `sinsid replay` with the mems preset
# (alignment auto -> in motion: the drive never stops) and the phone's own
# gyro bias estimate as the factory calibration, scored against global_pose
# (comma's offline INS/GNSS/vision solution of the camera; IMU, camera and
# antenna are in one device, their offsets taken as 0 - see
# comma2k19_reference.py), aided and with programmed 5-s and 10-s outages.
# Exit 77 (skip) when the data set is absent.
set -euo pipefail
sinsid=$1 src=$2 data=$3 work=$4
seg="$data/comma2k19-example1/b0c9d2329ad1606b_2018-08-02--08-34-47/40"
if [[ ! -d "$seg/processed_log" ]]; then echo "SKIP: shared data set absent: $seg"; exit 77; fi
py=""
for c in python3 /usr/bin/python3; do "$c" -c "import numpy" 2>/dev/null && { py=$c; break; }; done
[[ -n "$py" ]] || { echo "FAIL: no python3 with numpy (Debian python3-numpy, scripts/setup.sh)"; exit 1; }
rm -rf "$work" && mkdir -p "$work"
"$sinsid" import comma2k19 "$seg" -o "$work/c.sdrv" >/dev/null 2>&1
"$py" "$(dirname "$0")/comma2k19_reference.py" "$seg" "$work/ref"
# The phone's own (constant) gyro bias estimate, processed_log/IMU/gyro_bias, as factory calibration.
"$py" - "$seg" "$work/config.json" <<'PY'
import json, sys
import numpy as np
b = np.load(sys.argv[1] + "/processed_log/IMU/gyro_bias/value").mean(0) * 180 / np.pi * 3600
json.dump({"preset": "mems", "comment": "phone gyro bias estimate as the factory calibration",
           "calibration": {"gyro": {"bias_deg_per_h": [float(x) for x in b]}}}, open(sys.argv[2], "w"))
PY
"$sinsid" replay "$work/c.sdrv" --config "$work/config.json" --truth "$work/ref" -o "$work/aided" 2>/dev/null
"$sinsid" replay "$work/c.sdrv" --config "$work/config.json" --truth "$work/ref" --outage-every 15:5 -o "$work/o5" 2>/dev/null
"$sinsid" replay "$work/c.sdrv" --config "$work/config.json" --truth "$work/ref" --outage-every 20:10 -o "$work/o10" 2>/dev/null
python3 - "$work" <<'PY'
import csv, json, math, sys
w = sys.argv[1]
def load(d):
    s = json.load(open(f"{w}/{d}/summary.json"))
    z = [float(r[k]) ** 2 for r in csv.DictReader(open(f"{w}/{d}/innovations.csv")) if r["outcome"] != "rejected"
         for k in ("z_e", "z_n", "z_u")]
    return s, math.sqrt(sum(z) / len(z))
a, nis = load("aided")
al, f = a["alignment"], a["filter"]
assert al["method"] == "in_motion", al
assert "no static start" in al["method_reason"], al["method_reason"]
assert a["imu_rate"]["nominal_hz"] == 104.0 and a["imu_rate"]["decimation"] == 1, a["imu_rate"]
n = f["updates_accepted"] + f["updates_rejected"]
hrms = a["metrics"]["truth_horizontal_rms_m"]
print(f"comma2k19: in-motion alignment at +{al['navigation_start_s'] - 1217261706.299:.1f} s, heading "
      f"{al['heading_deg']:.2f} +- {al['heading_sigma_deg']:.2f} deg; aided horizontal RMS vs global_pose {hrms:.2f} m, "
      f"normalized innovation RMS {nis:.2f}, rejected {f['updates_rejected']} of {n}")
assert f["updates_rejected"] <= 0.01 * n, f
assert f["gate_recoveries"] == 0 and f["divergence_resets"] == 0, f
assert nis <= 1.5, nis
assert hrms < 3.0, hrms
for d, limit in (("o5", 5.0), ("o10", 8.0)):
    s, _ = load(d)
    ends = [o["truth_end_circular_error_m"] for o in s["outages"]]
    print(f"comma2k19: {d[1:]}-s outages, end error vs global_pose: " + ", ".join(f"{e:.2f}" for e in ends) + " m")
    assert len(ends) >= 2 and max(ends) < limit, (d, ends)
PY
# The same real drive with the phone yawed 90 deg about its z axis, and the
# drive not saying so (raw arrays rotated, nothing declared): the GNSS course
# is then 90 deg from the IMU's heading, far outside the small-angle error
# model. The in-motion heading search must find the hypothesis within 15 deg
# of +90 and the aided solution must match global_pose as before.
rot="$work/rot90/40"
mkdir -p "$rot/processed_log/IMU"
for f in "$seg"/* "$seg"/processed_log/*; do
  case "$f" in */processed_log|*/processed_log/IMU) ;; *) ln -s "$f" "$rot/${f#"$seg"/}" ;; esac
done
"$py" - "$seg" "$rot" "$work/config_rot90.json" <<'PY'
import json, os, shutil, sys
import numpy as np
src, dst, cfg = sys.argv[1:4]
a = np.deg2rad(-90.0)  # vehicle-frame vectors in the yawed IMU frame: Rz(-90 deg)
R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
for name in ("accelerometer", "gyro_uncalibrated", "gyro_bias"):
    i, o = f"{src}/processed_log/IMU/{name}", f"{dst}/processed_log/IMU/{name}"
    os.makedirs(o, exist_ok=True)
    shutil.copy(f"{i}/t", f"{o}/t")
    v = np.load(f"{i}/value")
    with open(f"{o}/value", "wb") as fh:
        np.save(fh, (v @ R.T).astype(v.dtype))
b = np.load(f"{dst}/processed_log/IMU/gyro_bias/value").mean(0) * 180 / np.pi * 3600
json.dump({"preset": "mems", "calibration": {"gyro": {"bias_deg_per_h": [float(x) for x in b]}}}, open(cfg, "w"))
PY
"$sinsid" import comma2k19 "$rot" -o "$work/rot90.sdrv" >/dev/null 2>&1
"$sinsid" replay "$work/rot90.sdrv" --config "$work/config_rot90.json" --truth "$work/ref" -o "$work/rot90_aided" 2>/dev/null
"$sinsid" replay "$work/rot90.sdrv" --config "$work/config_rot90.json" --truth "$work/ref" --outage-every 15:5 -o "$work/rot90_o5" 2>/dev/null
python3 - "$work" "$src/schemas/replay-summary.schema.json" <<'PY'
import json, math, sys
import jsonschema
w = sys.argv[1]
base = json.load(open(f"{w}/aided/summary.json"))
s = json.load(open(f"{w}/rot90_aided/summary.json"))
jsonschema.validate(s, json.load(open(sys.argv[2])))  # alignment.heading_search included
hs, f = s["alignment"]["heading_search"], s["filter"]
n = f["updates_accepted"] + f["updates_rejected"]
hrms = s["metrics"]["truth_horizontal_rms_m"]
dh = math.remainder(s["alignment"]["heading_deg"] - base["alignment"]["heading_deg"], 360)
ends = [o["truth_end_circular_error_m"] for o in json.load(open(f"{w}/rot90_o5/summary.json"))["outages"]]
print(f"comma2k19, phone yawed 90 deg (undeclared): heading search chose {hs['chosen_offset_deg']:+.0f} deg "
      f"(posterior {hs['posterior'][hs['chosen']]:.4f}, course {hs['posterior'][0]:.2g}); start heading "
      f"{dh:+.1f} deg from the unrotated run's; aided horizontal RMS vs global_pose {hrms:.2f} m, rejected "
      f"{f['updates_rejected']} of {n}; 5-s outage end errors " + ", ".join(f"{e:.2f}" for e in ends) + " m")
assert abs(math.remainder(hs["chosen_offset_deg"] - 90.0, 360)) <= 15.0 + 1e-9, hs
assert hrms < 3.0, hrms
assert f["updates_rejected"] <= 0.02 * n and f["divergence_resets"] == 0, f
assert len(ends) >= 2 and max(ends) < 5.0, ends
PY
echo "comma2k19 replay with the mems preset: ok"
