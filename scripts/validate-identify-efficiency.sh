#!/usr/bin/env bash
# Monte-Carlo spread of the Gauss-Markov estimates against the posterior
# sigma (= the Cramer-Rao bound evaluated at the estimate, test
# IdentifyEfficiency checks it is within 1.5x the bound at the truth):
# N seeded 30-minute drives (150 s alignment + 1760 s of driving, IMU 50 Hz,
# GNSS 1 Hz), NLopt (LN_BOBYQA) on the four shared GM parameters with the
# innovation likelihood from the paper's mis-tuned model.
#   scripts/validate-identify-efficiency.sh [SINSID_BINARY] [OUT_DIR] [N]
# Defaults: build/release/tools/sinsid, results/validation/identify-efficiency, 20 (about 5 min).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sinsid="${1:-$root/build/release/tools/sinsid}"
out="${2:-$root/results/validation/identify-efficiency}"
n="${3:-20}"
[[ -x "$sinsid" ]] || { echo "validate-identify-efficiency: $sinsid not found (build the 'sinsid' target)" >&2; exit 1; }
rm -rf "$out" && mkdir -p "$out"
python3 - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
# The block of tests/replay/replay_test_util.hpp (110 s), 16 times.
block = [{"type": "accelerate", "duration_s": 10, "target_speed_mps": 12}, {"type": "cruise", "duration_s": 30},
         {"type": "turn", "duration_s": 8, "angle_deg": 90}, {"type": "cruise", "duration_s": 20},
         {"type": "turn", "duration_s": 10, "angle_deg": -60}, {"type": "brake", "duration_s": 8, "target_speed_mps": 0},
         {"type": "static", "duration_s": 10}, {"type": "accelerate", "duration_s": 6, "target_speed_mps": 8},
         {"type": "turn", "duration_s": 8, "angle_deg": 150}]
s = {"name": "efficiency", "seed": 1, "start": {"lat_deg": 55.75, "lon_deg": 37.62, "h_m": 150.0, "heading_deg": 20.0},
     "imu": {"rate_hz": 50, "output": "increments",
             "gyro": {"gauss_markov": {"sigma_deg_per_h": 0.2, "tau_s": 720}, "angle_random_walk_deg_per_sqrt_h": 0.01},
             "accel": {"gauss_markov": {"sigma_ug": 100, "tau_s": 960}, "velocity_random_walk_ug_per_sqrt_hz": 20}},
     "gnss": {"rate_hz": 1, "position_sigma_enu_m": [1.0, 1.0, 2.0], "velocity_sigma_enu_mps": [0.05, 0.05, 0.1]},
     "timing": {"coarse_align_start_s": 0, "fine_align_start_s": 30, "navigation_start_s": 150},
     "truth": {"rate_hz": 10},
     "motion": {"transition_s": 1.0, "segments": [{"type": "static", "duration_s": 150}, {"repeat": 16, "segments": block}]}}
json.dump(s, open(os.path.join(out, "scenario.json"), "w"), indent=1)
json.dump({"primary": {"decimation": {"nav_rate_hz": 50}},
           "filter": {"gyro_bias_tau_s": [3000] * 3, "gyro_bias_sigma_deg_per_h": [0.3] * 3,
                      "accel_bias_tau_s": [120] * 3, "accel_bias_sigma_ug": [150] * 3,
                      "gyro_arw_deg_per_sqrt_h": [0.01] * 3, "accel_vrw_ug_per_sqrt_hz": [20] * 3}},
          open(os.path.join(out, "factory.json"), "w"), indent=1)
PY
for seed in $(seq 1 "$n"); do
  "$sinsid" simulate "$out/scenario.json" --seed $((500 + seed)) -o "$out/d$seed.sdrv" > /dev/null
  "$sinsid" identify "$out/d$seed.sdrv" --config "$out/factory.json" --params gm --solver nlopt:LN_BOBYQA \
    --objective likelihood -q -o "$out/id$seed" 2> /dev/null
  rm -f "$out/d$seed.sdrv"
done
python3 - "$out" "$n" <<'PY'
import json, math, os, sys
out, n = sys.argv[1], int(sys.argv[2])
truth = {"gyro.all.drift_tau_s": 720, "gyro.all.drift_sigma_deg_per_h": 0.2, "accel.all.bias_tau_s": 960,
         "accel.all.bias_sigma_ug": 100}
rows = {k: [] for k in truth}
for s in range(1, n + 1):
    for p in json.load(open(os.path.join(out, f"id{s}", "qa.json")))["parameters"]:
        rows[p["name"]].append((p["estimate"], p["sigma"]))
T = 1760.0
print(f"Monte-Carlo over {n} drives of {T:.0f} s: log errors ln(estimate / truth)")
print("| parameter | truth | mean ln err | empirical std of ln estimate | RMS posterior rel. sigma | ratio | normalized-error RMS | ideal sqrt(2 tau/3T) |")
print("|---|---|---|---|---|---|---|---|")
for k, t in truth.items():
    le = [math.log(e / t) for e, s in rows[k]]
    rel = [s / e for e, s in rows[k] if s is not None]
    m = sum(le) / len(le)
    sd = math.sqrt(sum((x - m) ** 2 for x in le) / (len(le) - 1))
    pr = math.sqrt(sum(r * r for r in rel) / len(rel))
    z = math.sqrt(sum((math.log(e / t) / (s / e)) ** 2 for e, s in rows[k] if s is not None) / len(rel))
    ideal = f"{100 * math.sqrt(2 * t / T / 3):.0f} %" if k.endswith("tau_s") else "-"
    print(f"| {k} | {t:g} | {m:+.3f} | {sd:.3f} | {pr:.3f} | {sd / pr:.2f} | {z:.2f} | {ideal} |")
PY
