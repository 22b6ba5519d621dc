#!/usr/bin/env bash
# `sinsid identify` on the public gnss-ins-sim drive (../shared/datasets/gnss-ins-sim-public,
# 300 s static + 277 s of driving, IMU 100 Hz, GNSS 1 Hz) against its truth/meta.json:
# identified value +- posterior sigma vs truth, updated or held.
#   scripts/validate-identify-gnss-ins-sim.sh [SINSID_BINARY] [DATA_DIR] [OUT_DIR]
# Defaults: build/release/tools/sinsid, ../shared/datasets/gnss-ins-sim-public,
# results/validation/identify-gnss-ins-sim (replaced on every run).
# Two runs from a factory config that knows nothing of the unit (zero
# calibration, the replay's default GM model 0.2 deg/h / 720 s, 100 ug / 960 s,
# ARW 0.05 deg/sqrt(h), VRW 50 ug/sqrt(Hz)):
#   default  `sinsid identify` without --params (gm, biases, scale_factors)
#   full     every parameter meta.json has a truth for: the GM group, ARW, VRW,
#            turn-on biases (truth 0), scale factors, the 12 misalignments and
#            the GNSS sigma scale (truth 1: the importer takes the sigmas of
#            meta.json gps_err)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sinsid="${1:-$root/build/release/tools/sinsid}"
data="${2:-$root/../shared/datasets/gnss-ins-sim-public}"
out="${3:-$root/results/validation/identify-gnss-ins-sim}"
[[ -x "$sinsid" ]] || { echo "validate-identify-gnss-ins-sim: $sinsid not found (build the 'sinsid' target)" >&2; exit 1; }
[[ -f "$data/truth/meta.json" ]] || { echo "validate-identify-gnss-ins-sim: $data/truth/meta.json not found" >&2; exit 1; }
rm -rf "$out" && mkdir -p "$out"

"$sinsid" import gnss-ins-sim "$data" -o "$out/gis.sdrv"
# Timing of this drive (static for its first 300 s), as scripts/validate-gnss-ins-sim.sh.
cat > "$out/factory.json" <<'JSON'
{"comment": "gnss-ins-sim public drive: no calibration known, replay default noise model",
 "timing": {"coarse_start_s": 0, "fine_start_s": 60, "navigation_start_s": 300}}
JSON
full="gm,gyro.all.arw_deg_per_sqrt_h,accel.all.vrw_ug_per_sqrt_hz,biases,scale_factors,misalignments,gnss.all.sigma_scale"
for run in default full; do
  params=()
  [[ $run == full ]] && params=(--params "$full")
  t0=$SECONDS
  "$sinsid" identify "$out/gis.sdrv" --truth "$data" --config "$out/factory.json" "${params[@]}" -q -o "$out/$run"
  echo "$run $((SECONDS - t0))" >> "$out/wall_s.txt"
done

python3 - "$data" "$out" <<'PY'
import json, math, os, sys
data, out = sys.argv[1], sys.argv[2]
m = json.load(open(os.path.join(data, "truth", "meta.json")))
e = m["imu_err_sim_units"]
RAD2AS = 180 / math.pi * 3600
truth = {}
# Simulator units: deg/h, deg/sqrt(h), m/s/sqrt(h), m/s^2, s; K = I + diag(sf) + M (row sensor axis).
mean = lambda v: sum(v) / len(v)
truth["gyro.all.drift_tau_s"] = mean(e["gyro_b_corr"])
truth["gyro.all.drift_sigma_deg_per_h"] = mean(e["gyro_b_stability"])
truth["accel.all.bias_tau_s"] = mean(e["accel_b_corr"])
truth["accel.all.bias_sigma_ug"] = mean(e["accel_b_stability"]) / 9.80665e-6
truth["gyro.all.arw_deg_per_sqrt_h"] = mean(e["gyro_arw"])
truth["accel.all.vrw_ug_per_sqrt_hz"] = mean(e["accel_vrw"]) / 60.0 / 9.80665e-6
truth["gnss.all.sigma_scale"] = 1.0
for s, K, b in (("gyro", m["K_gyro"], e["gyro_b"]), ("accel", m["K_accel"], e["accel_b"])):
    for i, a in enumerate("xyz"):
        truth[f"{s}.{a}.scale_factor_ppm"] = (K[i][i] - 1) * 1e6
        truth[f"{s}.{a}.turn_on_bias_" + ("deg_per_h" if s == "gyro" else "ug")] = b[i] * (1 if s == "gyro" else 1 / 9.80665e-6)
        for j, c in enumerate("xyz"):
            if i != j: truth[f"{s}.{a}.misalignment_{c}_arcsec"] = K[i][j] * RAD2AS
wall = dict(l.split() for l in open(os.path.join(out, "wall_s.txt")))
for run in ("default", "full"):
    qa = json.load(open(os.path.join(out, run, "qa.json")))
    b, a = qa["metrics"]["before"][0], qa["metrics"]["after"][0]
    n_up = sum(p["updated"] for p in qa["parameters"])
    print(f"\n### {run}: {n_up} of {len(qa['parameters'])} updated, rank {qa['posterior']['rank']}, "
          f"{qa['solver']['evaluations']} replays, {wall[run]} s; normalized innovation RMS "
          f"{b['normalized_innovation_rms']:.3f} -> {a['normalized_innovation_rms']:.3f}")
    print("| parameter | truth | factory | identified +- sigma | (est - truth)/sigma | written |")
    print("|---|---|---|---|---|---|")
    for p in qa["parameters"]:
        t = truth[p["name"]]
        s = p["sigma"]
        z = "-" if s is None else f"{(p['estimate'] - t) / s:+.2f}"
        ss = "inf" if s is None else f"{s:.3g}"
        w = "updated" if p["updated"] else "held at factory " + f"{p['factory']:g}" + (
            " (rank deficient)" if s is None else " (sigma above hold)")
        print(f"| {p['name']} | {t:.4g} | {p['factory']:g} | {p['estimate']:.4g} +- {ss} | {z} | {w} |")
PY
