#!/usr/bin/env bash
# sinsid allan on the SMAC cont.imu1 gyro X record (../shared/datasets; exit 77 = skipped when absent):
# allan.json and noise-priors.json validate against their schemas, and the autocovariance GM fit
# states honest sigmas: null (unavailable) or at least 0.1 % of the value, never ~1e-17 s.
set -euo pipefail
sinsid=$1 src=$2 data=$3 work=$4
f="$data/smac-imudata-static/derived/cont_imu1_gyroX_f64le.bin"
[ -f "$f" ] || { echo "SMAC cont.imu1 absent: skipped"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
"$sinsid" allan "$f" --rate-hz 100 -o "$work/a"
python3 - "$src/schemas" "$work/a" <<'PY'
import json, sys, jsonschema
sd, run = sys.argv[1:3]
out = json.load(open(run + "/allan.json"))
jsonschema.validate(out, json.load(open(sd + "/allan.schema.json")))
jsonschema.validate(json.load(open(run + "/noise-priors.json")), json.load(open(sd + "/noise-priors.schema.json")))
acf = out["channels"][0]["acf_gm_fit"]
assert acf and acf["sigma_method"] == "bartlett_sandwich" and acf["notes"], acf
for t in acf["terms"]:
    for k in ("tau_s", "sigma_rad_per_s"):
        v, s = t[k]["value"], t[k]["sigma"]
        assert s is None or s >= 1e-3 * v, (k, v, s)
        print("acf GM %s = %.4g +- %s" % (k, v, "n/a" if s is None else "%.3g" % s))
PY
echo "allan_cli: ok"
