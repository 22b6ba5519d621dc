#!/usr/bin/env bash
# Identification on a simulated MEMS car drive (issue 13): `sinsid identify
# --preset mems` (replay noise model, in-motion alignment, default priors and
# bounds of a MEMS unit) with --params gm,biases,gyro.z.scale_factor_ppm.
# Checked against the simulator's truth: the gyro turn-on biases and the gyro z
# scale factor are updated and within 3 sigma; every updated parameter within
# 3 sigma; the priors are the preset's; held parameters say why.
set -euo pipefail
sinsid=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$sinsid" simulate "$src/tests/ident/mems_car_scenario.json" --seed 3 -o "$work/d.sdrv" --truth-csv "$work/truth.csv" >/dev/null
"$sinsid" identify "$work/d.sdrv" --preset mems --params gm,biases,gyro.z.scale_factor_ppm -q -o "$work/out"
python3 - "$work" <<'PY'
import csv, json, math, sys
w = sys.argv[1]
r0 = next(csv.DictReader(open(f"{w}/truth.csv")))
truth = {"gyro.z.scale_factor_ppm": 3000.0}
for s, u in (("gyro", "deg_per_h"), ("accel", "ug")):
    for a in "xyz":  # the run's constant bias: total minus its Gauss-Markov part
        truth[f"{s}.{a}.turn_on_bias_{u}"] = float(r0[f"{s}_bias_{a}_{u}"]) - float(r0[f"{s}_gm_{a}_{u}"])
truth.update({"gyro.all.drift_tau_s": 300.0, "gyro.all.drift_sigma_deg_per_h": 30.0,
              "accel.all.bias_tau_s": 300.0, "accel.all.bias_sigma_ug": 500.0})
q = json.load(open(f"{w}/out/qa.json"))
by = {p["name"]: p for p in q["parameters"]}
bad = []
for p in q["parameters"]:
    n, t = p["name"], truth[p["name"]]
    if not p["updated"]:
        assert p.get("reason"), n
        print(f"{n:34s} truth {t:9.4g}  held: {p['reason']}")
        continue
    log = n.endswith("_tau_s") or "_sigma_" in n
    z = math.log(p["estimate"] / t) / (p["sigma"] / p["estimate"]) if log else (p["estimate"] - t) / p["sigma"]
    print(f"{n:34s} truth {t:9.4g}  {p['estimate']:9.4g} +- {p['sigma']:<8.4g} z {z:+.2f} gain {p['information_gain']:.3g}")
    if abs(z) > 3: bad.append(n)
for a in "xyz":
    p = by[f"gyro.{a}.turn_on_bias_deg_per_h"]
    assert p["updated"], p
    assert p["prior"]["sigma"] == 1800.0 and p["prior"]["source"] == "default", p["prior"]  # the mems preset's
assert by["gyro.z.scale_factor_ppm"]["updated"] and by["gyro.z.scale_factor_ppm"]["prior"]["sigma"] == 20000.0
assert not bad, f"beyond 3 sigma: {bad}"
print("identify on a MEMS drive with the mems preset: ok")
PY
