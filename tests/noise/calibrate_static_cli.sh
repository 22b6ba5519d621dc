#!/usr/bin/env bash
# calibrate-static on imu_tk's xsens raw counts (../shared/datasets; exit 77 = skipped when absent):
#  * without --gyro-counts-per-si the raw gyro counts are read as rad/s: exit 2, no output, the
#    message names --gyro-counts-per-si and the offending values;
#  * --allow-implausible writes the result, its report lists the error findings with the flag;
#  * imu_tk's nominal 6258 counts/(rad/s) (24 % off the fitted scale): exit 0, the report warns
#    about the scale factor and names --gyro-counts-per-si.
set -euo pipefail
sinsid=$1 data=$2 work=$3
d="$data/imu_tk-xsens-multipos"
[ -f "$d/xsens_acc.mat" ] && [ -f "$d/xsens_gyro.mat" ] || { echo "xsens data absent: skipped"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
in=(--acc "$d/xsens_acc.mat" --gyro "$d/xsens_gyro.mat" --offset-counts 32768)
set +e; "$sinsid" calibrate-static "${in[@]}" -o "$work/raw" 2>"$work/raw.err"; rc=$?; set -e
cat "$work/raw.err"
[ "$rc" -eq 2 ] || { echo "raw gyro counts gave exit $rc, expected 2"; exit 1; }
grep -q "field '--gyro-counts-per-si': implausible calibration" "$work/raw.err"
grep -q "gyro: calibrated rate in static pose" "$work/raw.err"
[ ! -e "$work/raw/calibration.json" ] || { echo "wrote a calibration despite the error"; exit 1; }
"$sinsid" calibrate-static "${in[@]}" --allow-implausible -o "$work/allowed" 2>"$work/allowed.err"
"$sinsid" calibrate-static "${in[@]}" --gyro-counts-per-si 6258 -o "$work/nominal" 2>"$work/nominal.err"
cat "$work/nominal.err"
python3 - "$work" <<'PY'
import json, sys
w = sys.argv[1]
a = json.load(open(w + "/allowed/calibration_report.json"))["plausibility"]
errs = [f for f in a if f["severity"] == "error"]
assert errs and all(f["flag"] == "--gyro-counts-per-si" for f in errs if f["sensor"] == "gyro"), a
assert any(f["quantity"] == "static_rate_rad_per_s" and max(f["values"]) > f["limit"] for f in errs), errs
n = json.load(open(w + "/nominal/calibration_report.json"))["plausibility"]
assert all(f["severity"] == "warning" for f in n), n
sf = [f for f in n if f["sensor"] == "gyro" and f["quantity"] == "scale_factor"]
assert sf and sf[0]["flag"] == "--gyro-counts-per-si" and min(sf[0]["values"]) < -0.2, n
PY
grep -q "warning: gyro scale factors" "$work/nominal.err"
echo "calibrate_static_cli: ok"
