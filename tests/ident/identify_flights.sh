#!/usr/bin/env bash
# Identification honesty on data sinsid did not make (issue 12): the two
# gnss-ins-sim flights of ../shared/datasets/gnss-ins-sim-flights-public
# (one IMU, 2 x 30 min, IMU 100 Hz, GNSS 1 Hz), `sinsid identify` with its
# default options from a factory config that knows nothing of the unit.
# Checked against truth/meta.json (the truth of a turn-on bias is the
# simulator's constant bias, 0; misalignments in sinsid's body-frame
# convention, docs/identification.md section 1), twice:
#   1. the files as published:
#      - every parameter has a prior and an information gain, every held one
#        says why;
#      - the gyro z and accelerometer z scale factors are updated (the turns
#        excite them) and within 3 sigma;
#      - every updated Gauss-Markov parameter, turn-on bias and scale factor
#        is within 3 sigma. Misalignments are printed, not checked: the
#        simulator's gyro does not integrate to its own reference attitude
#        (forward Euler on Euler angles, up to 6.8 deg/h in roll-ins), and gyro
#        z_x absorbs that (4 sigma off; docs/identification.md section 7.5);
#   2. the same files with only that simulator artifact removed
#      (gnss_ins_sim_exact_gyro.py: the gyro keeps its noise, bias and K, and
#      gets the exact rate between consecutive reference attitudes): the same
#      checks, and every updated parameter, misalignments included, within
#      3 sigma.
#   The tables of all parameters are printed (README, docs/identification.md 7.5).
# Exit 77 (skip) when the data set is absent.
# Body frame fixed by the accelerometer triad: K' = K (I + [theta x]) to first
# order, theta chosen so that K'_accel x_y, x_z, y_z vanish.
set -euo pipefail
sinsid=$1 data=$2 work=$3
fl="$data/gnss-ins-sim-flights-public"
if [[ ! -f "$fl/flight_p1/truth/meta.json" ]]; then echo "SKIP: shared data set absent: $fl"; exit 77; fi
rm -rf "$work" && mkdir -p "$work"
# numpy for the helper (Debian python3-numpy; a pyenv python3 on PATH may lack it)
py=""
for c in python3 /usr/bin/python3; do "$c" -c "import numpy" 2>/dev/null && { py=$c; break; }; done
[[ -n "$py" ]] || { echo "FAIL: no python3 with numpy (Debian python3-numpy, scripts/setup.sh)"; exit 1; }
for f in p1 p2; do
  "$sinsid" import gnss-ins-sim "$fl/flight_$f" -o "$work/$f.sdrv" >/dev/null 2>&1
  "$py" "$(dirname "$0")/gnss_ins_sim_exact_gyro.py" "$fl/flight_$f" "$work/exact_$f"
  "$sinsid" import gnss-ins-sim "$work/exact_$f" -o "$work/exact_$f.sdrv" >/dev/null 2>&1
done
cat > "$work/factory.json" <<'JSON'
{"comment": "gnss-ins-sim flights: no calibration known, the replay's default noise model",
 "timing": {"coarse_start_s": 0, "fine_start_s": 60, "navigation_start_s": 300}}
JSON
check() {  # $1: identify output folder, $2: 1 = misalignments checked too
python3 - "$fl" "$1" "$2" <<'PY'
import json, math, sys
fl, out, strict = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
q = json.load(open(out + "/qa.json"))
m = json.load(open(fl + "/flight_p1/truth/meta.json"))
e = m["imu_err_sim_units"]
truth = {"gyro.all.drift_tau_s": e["gyro_b_corr"][0], "gyro.all.drift_sigma_deg_per_h": e["gyro_b_stability"][0],
         "accel.all.bias_tau_s": e["accel_b_corr"][0], "accel.all.bias_sigma_ug": e["accel_b_stability"][0] / 9.80665e-6}
# Body frame fixed by the accelerometer triad: K' = K (I + [theta x]) to first
# order, theta chosen so that K'_accel x_y, x_z, y_z vanish.
Ka = m["K_accel"]
th = [Ka[1][2], -Ka[0][2], Ka[0][1]]
W = [[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]]
for s, K in (("gyro", m["K_gyro"]), ("accel", m["K_accel"])):
    for i, a in enumerate("xyz"):
        truth[f"{s}.{a}.scale_factor_ppm"] = (K[i][i] - 1) * 1e6
        truth[f"{s}.{a}.turn_on_bias_" + ("deg_per_h" if s == "gyro" else "ug")] = 0.0
        for j, b in enumerate("xyz"):
            if i != j:
                truth[f"{s}.{a}.misalignment_{b}_arcsec"] = (K[i][j] + W[i][j]) * 180 / math.pi * 3600
bad, rows = [], []
by = {}
for p in q["parameters"]:
    n = p["name"].split("@")[0]
    t = truth[n]
    assert p["prior"]["sigma"] > 0 and p["information_gain"] is not None, p
    if p["updated"]:
        log = n.endswith("_tau_s") or "_sigma_" in n
        z = math.log(p["estimate"] / t) / (p["sigma"] / p["estimate"]) if log else (p["estimate"] - t) / p["sigma"]
        rows.append(f"{p['name']:44s} truth {t:10.4g}  {p['estimate']:10.4g} +- {p['sigma']:<9.4g} z {z:+6.2f}  gain {p['information_gain']:.3g}")
        if (strict or "misalignment" not in n) and abs(z) > 3:
            bad.append(p["name"])
    else:
        assert p.get("reason"), f"{p['name']}: held without a reason"
        rows.append(f"{p['name']:44s} truth {t:10.4g}  held: {p['reason']}")
    by[p["name"]] = p
print("\n".join(rows))
for n in ("gyro.z.scale_factor_ppm", "accel.z.scale_factor_ppm"):
    assert by[n]["updated"], f"{n} held: {by[n].get('reason')}"
what = "updated parameters" if strict else "updated GM parameters / turn-on biases / scale factors"
assert not bad, f"{out}: {what} beyond 3 sigma of the truth: {bad}"
print(f"{out}: ok ({what} within 3 sigma)")
PY
}
echo "== 1. the flights as published"
"$sinsid" identify "$work/p1.sdrv" "$work/p2.sdrv" --config "$work/factory.json" -q -o "$work/out"
check "$work/out" 0
echo "== 2. the same flights, the simulator's gyro integration artifact removed"
"$sinsid" identify "$work/exact_p1.sdrv" "$work/exact_p2.sdrv" --config "$work/factory.json" -q -o "$work/out_exact"
check "$work/out_exact" 1
echo "identify on the gnss-ins-sim flights: ok"
