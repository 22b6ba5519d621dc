#!/usr/bin/env bash
# Precision of `sinsid identify` where the data suffice (issue #4, section 5):
# a multi-drive simulated set of 10.3 h of navigation, the same unit on every
# drive (shared parameters), 14 seeded runs of 46-47 min (IMU 50 Hz, GNSS 1 Hz,
# 150 s static alignment each), alternating two kinds:
#   car     full circles both ways at 15-18 m/s, accelerations, a stop, +-4 deg
#           climbs, 3-5 deg banks: excites the gyro z scale factor and the GM models;
#   flight  takeoff roll to 60 m/s, then coordinated 33 deg banked turns both
#           ways (1.19 g on the z axis), +-8 deg climbs, 60 <-> 75 m/s, a 10 deg
#           sideslip: adds specific-force excitation (docs/identification.md 7.2).
#   gyro  GM 0.2 deg/h, tau 720 s; scale factors 80/-60/100 ppm; misalignments 10-30 arcsec
#   accel GM 100 ug,   tau 960 s; scale factors 150/120/-90 ppm; misalignments 12-22 arcsec
# Why 10 h: the Cramer-Rao bound of the gyro tau is 38 % on 2 h of car driving
# (docs/identification.md section 7.1), so about 24 % on 5 h, as wide as the 25 %
# tolerance; on 10 h it is about 17 %. DRIVES=7 gives a 5-h set (4 car, 3 flight).
# The factory config knows no scale factor or misalignment and has the paper's
# mis-tuned GM model (tau_gyro 3000 s, tau_accel 120 s) with sigmas 1.5x off.
# Three identifications of the same 22 parameters on the same drives:
#   auto   the default workflow: NLopt (LN_BOBYQA) on the 4 shared GM parameters
#          with the innovation likelihood, Ceres (LM) on the 18 scale factors and
#          misalignments with the residual least squares, alternated;
#   ceres  Ceres (LM) alone on all 22, innovation likelihood;
#   nlopt  NLopt (LN_BOBYQA) alone on all 22, innovation likelihood.
# Criteria (scripts/identify_precision_table.py): tau within 25 %, sigma within
# 15 % of truth; scale factors within 30 ppm, misalignments within 10 arcsec where
# excited (posterior sigma <= half the tolerance), within 3 sigma where updated
# but weakly excited; unexcited ones held.
#   [DRIVES=N] [RUNS="auto ceres nlopt"] scripts/validate-identify-precision.sh [SINSID_BINARY] [OUT_DIR]
# Defaults: build/release/tools/sinsid, results/validation/identify-precision
# (replaced on every run). About 60 min on 2 cores (NLopt alone: 36 min).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sinsid="${1:-$root/build/release/tools/sinsid}"
out="${2:-$root/results/validation/identify-precision}"
[[ -x "$sinsid" ]] || { echo "validate-identify-precision: $sinsid not found (build the 'sinsid' target)" >&2; exit 1; }
rm -rf "$out" && mkdir -p "$out"
drives=${DRIVES:-14} repeats=14 rate=50

python3 - "$out" "$drives" "$repeats" "$rate" <<'PY'
import json, os, sys
out, drives, repeats, rate = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
# One 186 s block: 900 deg of net turning (circles make the gyro z scale factor and
# the x/z, y/z misalignments visible), +-4 deg climbs, +-3 deg banks, a 5 deg roll,
# accelerations to 18 m/s and a stop.
block = [
    {"type": "accelerate", "duration_s": 10, "target_speed_mps": 15},
    {"type": "cruise", "duration_s": 20},
    {"type": "turn", "duration_s": 20, "angle_deg": 360, "roll_deg": 3, "transition_s": 2},
    {"type": "cruise", "duration_s": 15},
    {"type": "climb", "duration_s": 20, "pitch_deg": 4, "transition_s": 4},
    {"type": "turn", "duration_s": 10, "angle_deg": -90, "transition_s": 2},
    {"type": "brake", "duration_s": 6, "target_speed_mps": 5},
    {"type": "turn", "duration_s": 15, "angle_deg": 270, "transition_s": 2},
    {"type": "accelerate", "duration_s": 8, "target_speed_mps": 18},
    {"type": "roll", "duration_s": 10, "roll_deg": 5, "transition_s": 3},
    {"type": "climb", "duration_s": 20, "pitch_deg": -4, "transition_s": 4},
    {"type": "turn", "duration_s": 12, "angle_deg": -180, "roll_deg": -3, "transition_s": 2},
    {"type": "stop", "duration_s": 10, "transition_s": 3},
    {"type": "static", "duration_s": 10},
]
gyro_cal = {"scale_factor_ppm": [80, -60, 100],
            "misalignment_arcsec": {"x_y_arcsec": 25, "x_z_arcsec": -15, "y_x_arcsec": 10,
                                    "y_z_arcsec": 20, "z_x_arcsec": -30, "z_y_arcsec": 12}}
accel_cal = {"scale_factor_ppm": [150, 120, -90],
             "misalignment_arcsec": {"x_y_arcsec": -20, "x_z_arcsec": 15, "y_x_arcsec": 18,
                                     "y_z_arcsec": -12, "z_x_arcsec": 22, "z_y_arcsec": -16}}
# One 265 s flight block at 60-75 m/s: coordinated turns (bank = atan(v omega / g)
# = 33 deg) of 360, -180, 270 and -90 deg, +-8 deg climbs, a 10 deg sideslip.
flight_block = [
    {"type": "cruise", "duration_s": 15},
    {"type": "turn", "duration_s": 60, "angle_deg": 360, "roll_deg": 33, "transition_s": 5},
    {"type": "cruise", "duration_s": 10},
    {"type": "climb", "duration_s": 25, "pitch_deg": 8, "transition_s": 5},
    {"type": "turn", "duration_s": 30, "angle_deg": -180, "roll_deg": -33, "transition_s": 5},
    {"type": "climb", "duration_s": 25, "pitch_deg": -8, "transition_s": 5},
    {"type": "accelerate", "duration_s": 10, "target_speed_mps": 75},
    {"type": "turn", "duration_s": 55, "angle_deg": 270, "roll_deg": 33, "transition_s": 5},
    {"type": "brake", "duration_s": 10, "target_speed_mps": 60},
    {"type": "roll", "duration_s": 10, "roll_deg": 10, "transition_s": 3},
    {"type": "turn", "duration_s": 15, "angle_deg": -90, "roll_deg": -33, "transition_s": 4},
]
for d in range(drives):
    flight = d % 2 == 1
    motion = ([{"type": "accelerate", "duration_s": 30, "target_speed_mps": 60},
               {"repeat": 10, "segments": flight_block}] if flight else [{"repeat": repeats, "segments": block}])
    s = {"name": f"precision-{d + 1}-{'flight' if flight else 'car'}", "seed": 4100 + d,
         "start": {"lat_deg": 55.75, "lon_deg": 37.62, "h_m": 150.0, "heading_deg": (20.0 + 51.0 * d) % 360.0},
         "imu": {"rate_hz": rate, "output": "increments",
                 "gyro": {"calibration": gyro_cal, "gauss_markov": {"sigma_deg_per_h": 0.2, "tau_s": 720},
                          "angle_random_walk_deg_per_sqrt_h": 0.01},
                 "accel": {"calibration": accel_cal, "gauss_markov": {"sigma_ug": 100, "tau_s": 960},
                           "velocity_random_walk_ug_per_sqrt_hz": 20}},
         "gnss": {"rate_hz": 1, "position_sigma_enu_m": [1.0, 1.0, 2.0], "velocity_sigma_enu_mps": [0.05, 0.05, 0.1]},
         "timing": {"coarse_align_start_s": 0, "fine_align_start_s": 30, "navigation_start_s": 150},
         "truth": {"rate_hz": 10},
         "motion": {"transition_s": 1.0, "segments": [{"type": "static", "duration_s": 150}] + motion}}
    json.dump(s, open(os.path.join(out, f"drive{d + 1}.json"), "w"), indent=1)
truth = {"gyro.all.drift_tau_s": 720, "gyro.all.drift_sigma_deg_per_h": 0.2,
         "accel.all.bias_tau_s": 960, "accel.all.bias_sigma_ug": 100}
for sensor, cal in (("gyro", gyro_cal), ("accel", accel_cal)):
    for i, a in enumerate("xyz"):
        truth[f"{sensor}.{a}.scale_factor_ppm"] = cal["scale_factor_ppm"][i]
        for b in "xyz":
            if a != b:
                truth[f"{sensor}.{a}.misalignment_{b}_arcsec"] = cal["misalignment_arcsec"][f"{a}_{b}_arcsec"]
json.dump(truth, open(os.path.join(out, "truth-parameters.json"), "w"), indent=1)
json.dump({"comment": "factory: no scale factor or misalignment known; the paper's mis-tuned GM model, sigmas 1.5x",
           "primary": {"decimation": {"nav_rate_hz": rate}},
           "filter": {"gyro_bias_tau_s": [3000] * 3, "gyro_bias_sigma_deg_per_h": [0.3] * 3,
                      "accel_bias_tau_s": [120] * 3, "accel_bias_sigma_ug": [150] * 3,
                      "gyro_arw_deg_per_sqrt_h": [0.01] * 3, "accel_vrw_ug_per_sqrt_hz": [20] * 3}},
          open(os.path.join(out, "factory.json"), "w"), indent=1)
PY

sdrv=() truths=()
for d in $(seq 1 $drives); do
  "$sinsid" simulate "$out/drive$d.json" -o "$out/drive$d.sdrv" --truth "$out/drive$d.truth"
  sdrv+=("$out/drive$d.sdrv") truths+=(--truth "$out/drive$d.truth")
done
det="scale_factors,misalignments"
run() {  # name, identify options...
  local name=$1; shift
  echo "== identify $name: $*" >&2
  local t0=$SECONDS
  "$sinsid" identify "${sdrv[@]}" "${truths[@]}" --config "$out/factory.json" -q -o "$out/$name" "$@"
  echo "$name $((SECONDS - t0))" >> "$out/wall_s.txt"
}
# Ceres at most 6 iterations per stage (10 by default) to keep the run short.
all="gm,$det"
runs=" ${RUNS:-auto ceres nlopt} "
[[ $runs == *" auto "* ]] && run auto  --params "$all" --solver auto --max-iterations 6
[[ $runs == *" ceres "* ]] && run ceres --params "$all" --solver ceres --objective likelihood --max-iterations 6
[[ $runs == *" nlopt "* ]] && run nlopt --params "$all" --solver nlopt:LN_BOBYQA --objective likelihood --max-evals 1000

python3 "$root/scripts/identify_precision_table.py" "$out"
