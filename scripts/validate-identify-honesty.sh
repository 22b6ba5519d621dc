#!/usr/bin/env bash
# Monte-Carlo honesty of the default identification workflow (issue 12): SEEDS
# seeded sets of two drives of one unit, a car drive and a flight (sinsid's own
# simulator, IMU 50 Hz, GNSS 1 Hz, stationary Gauss-Markov start, turn-on bias
# 0), each identified by `sinsid identify` with its default parameters (GM,
# per-drive turn-on biases, scale factors, misalignments in the accelerometer
# body-frame convention) from a factory config that knows no calibration.
# Prints, per parameter class, the RMS of the normalized errors
# z = (estimate - truth) / sigma over every updated parameter and seed
# (target 0.7-1.4) and the count beyond 3.
#   [SEEDS=N] [PARAMS=LIST] scripts/validate-identify-honesty.sh [SINSID_BINARY] [OUT_DIR]
# (PARAMS: --params of identify, default the tool's own default).
# Defaults: 6 seeds, build/release/tools/sinsid, results/validation/identify-honesty.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sinsid="${1:-$root/build/release/tools/sinsid}"
out="${2:-$root/results/validation/identify-honesty}"
seeds=${SEEDS:-6}
[[ -x "$sinsid" ]] || { echo "validate-identify-honesty: $sinsid not found" >&2; exit 1; }
rm -rf "$out" && mkdir -p "$out"
python3 - "$out" "$seeds" <<'PY'
import json, os, sys
out, seeds = sys.argv[1], int(sys.argv[2])
car = [{"type": "accelerate", "duration_s": 10, "target_speed_mps": 15}, {"type": "cruise", "duration_s": 20},
       {"type": "turn", "duration_s": 20, "angle_deg": 360, "roll_deg": 3, "transition_s": 2},
       {"type": "climb", "duration_s": 20, "pitch_deg": 4, "transition_s": 4},
       {"type": "turn", "duration_s": 10, "angle_deg": -90, "transition_s": 2},
       {"type": "brake", "duration_s": 6, "target_speed_mps": 5},
       {"type": "turn", "duration_s": 15, "angle_deg": 270, "transition_s": 2},
       {"type": "accelerate", "duration_s": 8, "target_speed_mps": 18},
       {"type": "climb", "duration_s": 20, "pitch_deg": -4, "transition_s": 4},
       {"type": "turn", "duration_s": 12, "angle_deg": -180, "roll_deg": -3, "transition_s": 2},
       {"type": "stop", "duration_s": 10, "transition_s": 3}, {"type": "static", "duration_s": 10}]
flight = [{"type": "cruise", "duration_s": 15},
          {"type": "turn", "duration_s": 60, "angle_deg": 360, "roll_deg": 33, "transition_s": 5},
          {"type": "climb", "duration_s": 25, "pitch_deg": 8, "transition_s": 5},
          {"type": "turn", "duration_s": 30, "angle_deg": -180, "roll_deg": -33, "transition_s": 5},
          {"type": "climb", "duration_s": 25, "pitch_deg": -8, "transition_s": 5},
          {"type": "accelerate", "duration_s": 10, "target_speed_mps": 75},
          {"type": "turn", "duration_s": 55, "angle_deg": 270, "roll_deg": 33, "transition_s": 5},
          {"type": "brake", "duration_s": 10, "target_speed_mps": 60},
          {"type": "turn", "duration_s": 15, "angle_deg": -90, "roll_deg": -33, "transition_s": 4}]
gyro_cal = {"scale_factor_ppm": [300, -250, 400],
            "misalignment_arcsec": {"x_y_arcsec": 25, "x_z_arcsec": -15, "y_x_arcsec": 10,
                                    "y_z_arcsec": 20, "z_x_arcsec": -30, "z_y_arcsec": 12}}
accel_cal = {"scale_factor_ppm": [250, -200, 300],
             "misalignment_arcsec": {"x_y_arcsec": -20, "x_z_arcsec": 15, "y_x_arcsec": 18,
                                     "y_z_arcsec": -12, "z_x_arcsec": 22, "z_y_arcsec": -16}}
for s in range(seeds):
    for k, (kind, motion) in enumerate((("car", [{"repeat": 4, "segments": car}]),
                                        ("flight", [{"type": "accelerate", "duration_s": 30, "target_speed_mps": 60},
                                                    {"repeat": 3, "segments": flight}]))):
        sc = {"name": f"honesty-{s + 1}-{kind}", "seed": 9100 + 10 * s + k,
              "start": {"lat_deg": 55.75, "lon_deg": 37.62, "h_m": 150.0, "heading_deg": (30.0 + 71.0 * s + 137 * k) % 360.0},
              "imu": {"rate_hz": 50, "output": "increments",
                      "gyro": {"calibration": gyro_cal, "gauss_markov": {"sigma_deg_per_h": 0.3, "tau_s": 500},
                               "angle_random_walk_deg_per_sqrt_h": 0.02},
                      "accel": {"calibration": accel_cal, "gauss_markov": {"sigma_ug": 150, "tau_s": 1200},
                                "velocity_random_walk_ug_per_sqrt_hz": 30}},
              "gnss": {"rate_hz": 1, "position_sigma_enu_m": [1.0, 1.0, 2.0], "velocity_sigma_enu_mps": [0.03, 0.03, 0.06]},
              "timing": {"coarse_align_start_s": 0, "fine_align_start_s": 30, "navigation_start_s": 150},
              "truth": {"rate_hz": 10},
              "motion": {"transition_s": 1.0, "segments": [{"type": "static", "duration_s": 150}] + motion}}
        json.dump(sc, open(os.path.join(out, f"s{s + 1}_{kind}.json"), "w"), indent=1)
truth = {"gyro.all.drift_tau_s": 500, "gyro.all.drift_sigma_deg_per_h": 0.3, "accel.all.bias_tau_s": 1200,
         "accel.all.bias_sigma_ug": 150}
as_rad = 3.141592653589793 / 180 / 3600
K = {}
for sensor, cal in (("gyro", gyro_cal), ("accel", accel_cal)):
    K[sensor] = [[cal["misalignment_arcsec"].get(f"{a}_{b}_arcsec", 0) * as_rad for b in "xyz"] for a in "xyz"]
th = [K["accel"][1][2], -K["accel"][0][2], K["accel"][0][1]]  # body frame fixed by the accelerometer triad
W = [[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]]
for sensor, cal in (("gyro", gyro_cal), ("accel", accel_cal)):
    for i, a in enumerate("xyz"):
        truth[f"{sensor}.{a}.scale_factor_ppm"] = cal["scale_factor_ppm"][i]
        truth[f"{sensor}.{a}.turn_on_bias_" + ("deg_per_h" if sensor == "gyro" else "ug")] = 0.0
        for j, b in enumerate("xyz"):
            if i != j:
                truth[f"{sensor}.{a}.misalignment_{b}_arcsec"] = (K[sensor][i][j] + W[i][j]) / as_rad
json.dump(truth, open(os.path.join(out, "truth-parameters.json"), "w"), indent=1)
json.dump({"comment": "factory: no calibration known; GM model 0.2 deg/h / 720 s, 100 ug / 960 s",
           "primary": {"decimation": {"nav_rate_hz": 50}},
           "filter": {"gyro_arw_deg_per_sqrt_h": [0.02] * 3, "accel_vrw_ug_per_sqrt_hz": [30] * 3}},
          open(os.path.join(out, "factory.json"), "w"), indent=1)
PY
for s in $(seq 1 "$seeds"); do
  for k in car flight; do "$sinsid" simulate "$out/s${s}_$k.json" -o "$out/s${s}_$k.sdrv" --truth "$out/s${s}_$k.truth" 2>/dev/null; done
  t0=$SECONDS
  "$sinsid" identify "$out/s${s}_car.sdrv" "$out/s${s}_flight.sdrv" --config "$out/factory.json" -q -o "$out/id$s" \
    ${PARAMS:+--params "$PARAMS"}
  echo "seed $s $((SECONDS - t0)) s" >> "$out/wall_s.txt"
done
python3 - "$out" "$seeds" <<'PY'
import json, math, sys
out, seeds = sys.argv[1], int(sys.argv[2])
truth = json.load(open(out + "/truth-parameters.json"))
cls = lambda n: ("gm" if n.endswith("_tau_s") or "_sigma_" in n else "turn_on_bias" if "turn_on" in n
                 else "scale_factor" if "scale_factor" in n else "misalignment")
z = {}
held = {}
for s in range(1, seeds + 1):
    q = json.load(open(f"{out}/id{s}/qa.json"))
    for p in q["parameters"]:
        n = p["name"].split("@")[0]
        c = cls(n)
        if not p["updated"]:
            held[c] = held.get(c, 0) + 1
            continue
        t = truth[n]
        v = (math.log(p["estimate"] / t) / (p["sigma"] / p["estimate"]) if c == "gm" else (p["estimate"] - t) / p["sigma"])
        z.setdefault(c, []).append((v, f"seed {s} {p['name']}"))
print(f"{'class':14s} {'updated':>8s} {'held':>5s} {'z RMS':>7s} {'|z|>3':>6s}")
for c, v in z.items():
    rms = math.sqrt(sum(a * a for a, _ in v) / len(v))
    print(f"{c:14s} {len(v):8d} {held.get(c, 0):5d} {rms:7.3f} {sum(abs(a) > 3 for a, _ in v):6d}")
    for a, name in v:
        if abs(a) > 3: print(f"    {name}: z {a:+.2f}")
PY
