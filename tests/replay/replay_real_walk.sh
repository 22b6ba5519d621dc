#!/usr/bin/env bash
# Real data (../shared/datasets/rtklibexplorer-walk0827): the IMU CSV (with its
# RTKLIB .tag time mapping) and the RTKLIB .pos solution merged into one drive
# by `sinsid import csv ... --gnss rtklib-pos:FILE`, then replayed to the end
# with programmed GNSS outages scored against the RTK fixes: with the default
# (navigation-grade, static) settings only that it runs and scores (km after
# 5 s: a MEMS gyro cannot gyrocompass); with the mems preset and in-motion
# alignment, the outage errors are bounded. Also: merging
# streams on different time bases, or into a drive that has GNSS, is refused.
set -euo pipefail
sinsid=$1 src=$2 data=$3 work=$4
walk="$data/rtklibexplorer-walk0827"
if [[ ! -f "$walk/imu_1730.csv" ]]; then echo "SKIP: shared data set absent: $walk"; exit 77; fi
rm -rf "$work" && mkdir -p "$work"
"$sinsid" import csv "$src/datasets/mappings/rtklibexplorer-imu.json" "$walk/imu_1730.csv" --tolerant \
  --gnss "rtklib-pos:$walk/gnss_1730_sf.pos" -o "$work/walk.sdrv" 2>"$work/import.txt"
grep -q "GNSS merged from" "$work/import.txt"
"$sinsid" info "$work/walk.sdrv" --json > "$work/info.json"
# The log's rate is irregular (6 and 9 ms steps, median ~166.6 Hz): the
# default "auto" navigation rate decimates by sample count at the nominal rate
# (issue 13), with no rate typed by the user.
"$sinsid" replay "$work/walk.sdrv" --outage-every 30:5 -o "$work/replay" 2>"$work/replay.txt"
python3 - "$work/info.json" "$work/replay/summary.json" <<'PY'
import json, math, sys
info, s = (json.load(open(p)) for p in sys.argv[1:3])
text = json.dumps(info)
# SOURCE.md / README figures: 20 455 IMU records, 536 RTK epochs at 4 Hz.
imu, gnss = info["imu"]["records"], info["gnss"]["epochs"]
assert imu == 20455 and gnss == 536, (imu, gnss)
rate = s["imu_rate"]
assert abs(rate["measured_hz"] - info["imu"]["median_rate_hz"]) < 1e-6 * rate["measured_hz"], rate
assert rate["nav_rate"] == "auto" and rate["decimation"] >= 1, rate
assert abs(rate["nominal_hz"] / rate["measured_hz"] - 1) <= 0.005, rate
out = s["outages"]
assert len(out) >= 2, out
for o in out:
    assert o["gnss_epochs"] >= 15 and math.isfinite(o["end_circular_error_m"]), o
print("walk: %d IMU records (measured %.3f Hz, nominal %g Hz, every %d -> nav %.4g Hz), %d RTK epochs, %d outages of 5 s, end dS vs RTK: %s m" %
      (imu, rate["measured_hz"], rate["nominal_hz"], rate["decimation"], rate["nav_rate_hz"], gnss, len(out),
       ", ".join("%.2f" % o["end_circular_error_m"] for o in out)))
PY
# The same walk as what it is, a MEMS unit that never stands still for 30 s:
# the mems preset (alignment auto -> in motion from the RTK velocity, from
# 1 m/s: a walk), 5-s and 10-s outages scored against the RTK fixes.
echo '{"preset": "mems", "alignment": {"min_speed_mps": 1.0}}' > "$work/mems.json"
for o in 5 10; do
  "$sinsid" replay "$work/walk.sdrv" --config "$work/mems.json" --outage-every "30:$o" -o "$work/mems$o" 2>/dev/null
done
python3 - "$work" <<'PY'
import csv, json, math, sys
w = sys.argv[1]
for o, limit in ((5, 3.0), (10, 8.0)):
    s = json.load(open(f"{w}/mems{o}/summary.json"))
    z = [float(r[k]) ** 2 for r in csv.DictReader(open(f"{w}/mems{o}/innovations.csv")) if r["outcome"] != "rejected"
         for k in ("z_e", "z_n", "z_u")]
    f, al = s["filter"], s["alignment"]
    assert al["method"] == "in_motion", al
    ends = [x["end_circular_error_m"] for x in s["outages"]]
    n = f["updates_accepted"] + f["updates_rejected"]
    print(f"walk, mems preset, in motion (heading {al['heading_deg']:.1f} +- {al['heading_sigma_deg']:.1f} deg): "
          f"{o}-s outages end dS vs RTK " + ", ".join(f"{e:.2f}" for e in ends) +
          f" m; rejected {f['updates_rejected']} of {n}, normalized innovation RMS {math.sqrt(sum(z) / len(z)):.2f}")
    assert len(ends) >= 2 and max(ends) < limit, ends
PY
# Refusals (exit 2, the GNSS file named): a drive that already has GNSS, a time-base mismatch, bad syntax.
# The same unit imported with a mapping that names its preset: replay and
# identify take it when the config names none, and the result is the same.
python3 - "$src/datasets/mappings/rtklibexplorer-imu.json" "$work/mapping_mems.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1])); m["preset"] = "mems"; json.dump(m, open(sys.argv[2], "w"))
PY
"$sinsid" import csv "$work/mapping_mems.json" "$walk/imu_1730.csv" --tolerant \
  --gnss "rtklib-pos:$walk/gnss_1730_sf.pos" -o "$work/walk_mems.sdrv" 2>/dev/null
"$sinsid" info "$work/walk_mems.sdrv" --json | grep -q '"imu_preset": *"mems"' || { echo "imu_preset not in the drive"; exit 1; }
echo '{"alignment": {"min_speed_mps": 1.0}}' > "$work/speed.json"
"$sinsid" replay "$work/walk_mems.sdrv" --config "$work/speed.json" --outage-every 30:5 -o "$work/named5" 2>"$work/named5.txt"
grep -q "preset mems (named by the drive's import mapping)" "$work/named5.txt" || { cat "$work/named5.txt"; exit 1; }
python3 - "$work/mems5/summary.json" "$work/named5/summary.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert a["metrics"] == b["metrics"] and a["outages"] == b["outages"], "preset from the mapping differs from --config preset"
print("walk: preset named by the import mapping gives the same replay as the config's preset")
PY
set +e
"$sinsid" import rtklib-pos "$walk/gnss_1730_sf.pos" --gnss "rtklib-pos:$walk/gnss_1730_sf.pos" -o "$work/x1.sdrv" 2>"$work/e1.txt"; rc1=$?
"$sinsid" import gnss-ins-sim "$data/gnss-ins-sim-public" --gnss "rtklib-pos:$walk/gnss_1730_sf.pos" -o "$work/x2.sdrv" 2>"$work/e2.txt"; rc2=$?
"$sinsid" import csv "$src/datasets/mappings/rtklibexplorer-imu.json" "$walk/imu_1730.csv" --tolerant --gnss "$walk/gnss_1730_sf.pos" -o "$work/x3.sdrv" 2>"$work/e3.txt"; rc3=$?
set -e
[ "$rc1" -eq 2 ] && grep -q "no IMU data\|already has" "$work/e1.txt" || { echo "merge into a GNSS drive: exit $rc1"; cat "$work/e1.txt"; exit 1; }
if [[ -d "$data/gnss-ins-sim-public" ]]; then
  [ "$rc2" -eq 2 ] && grep -q "time base" "$work/e2.txt" || { echo "time-base mismatch: exit $rc2"; cat "$work/e2.txt"; exit 1; }
fi
[ "$rc3" -eq 2 ] && grep -q "FORMAT:FILE" "$work/e3.txt" || { echo "bad --gnss: exit $rc3"; cat "$work/e3.txt"; exit 1; }
for f in x1 x2 x3; do [[ ! -e "$work/$f.sdrv" ]] || { echo "$f.sdrv written on error"; exit 1; }; done
echo "real walk merge + replay: ok"
