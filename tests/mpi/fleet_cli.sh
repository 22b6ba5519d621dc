#!/usr/bin/env bash
# sinsid fleet identify: 3 units (one with a corrupt drive: failed, the batch
# goes on), summary and manifest against their schemas, restart skips
# finished units and redoes an unfinished one bit-identically, manifest
# errors name the file and field (exit 2), no writing into foreign folders.
set -euo pipefail
sinsid=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/common.sh"
make_drives "$sinsid" "$src" "$work"
head -c 2000 "$work/d0.sdrv" > "$work/broken.sdrv"
cat > "$work/fleet.json" <<'JSON'
{"schema_version": 1,
 "options": {"params": "gnss.all.sigma_scale,gyro.z.scale_factor_ppm", "max-evals": 12, "max-iterations": 3, "threads": 1},
 "units": [
  {"name": "imu-a", "drives": ["d0.sdrv"], "truth": ["d0.truth"]},
  {"name": "imu-broken", "drives": ["broken.sdrv"]},
  {"name": "imu-b", "drives": ["d1.sdrv", "d0.sdrv"], "options": {"max-evals": 10}}
 ]}
JSON
set +e; "$sinsid" fleet identify "$work/fleet.json" -o "$work/batch" 2>"$work/run1.err"; rc=$?; set -e
[ "$rc" -eq 1 ] || { echo "a failed unit should give exit 1, got $rc"; cat "$work/run1.err"; exit 1; }
grep -q "imu-broken: failed: .*broken.sdrv" "$work/run1.err"
# Largest unit first.
head -1 "$work/run1.err" | grep -q "\[1/3\] imu-b: ok"
python3 - "$src/schemas" "$work" <<'PY'
import json, sys, jsonschema
sd, w = sys.argv[1:3]
jsonschema.validate(json.load(open(w + "/fleet.json")), json.load(open(sd + "/fleet-manifest.schema.json")))
s = json.load(open(w + "/batch/fleet-summary.json"))
jsonschema.validate(s, json.load(open(sd + "/fleet-summary.schema.json")))
assert s["counts"] == {"units": 3, "ok": 2, "failed": 1, "pending": 0}, s["counts"]
u = {x["name"]: x for x in s["units"]}
assert "broken.sdrv" in u["imu-broken"]["error"], u["imu-broken"]
for n in ("imu-a", "imu-b"):
    qa = json.load(open(w + "/batch/units/" + n + "/qa.json"))
    assert [p["name"] for p in u[n]["parameters"]] == [p["name"] for p in qa["parameters"]]
    for p, q in zip(u[n]["parameters"], qa["parameters"]):
        assert p["value"] == q["value"] and p["delta"] == q["value"] - q["factory"], (p, q)
    assert u[n]["report"] == "units/" + n + "/report.html"
html = open(w + "/batch/index.html").read()
assert 'href="units/imu-a/report.html"' in html and 'href="units/imu-b/report.html"' in html and "imu-broken" in html
PY
# A unit of the batch equals the same identification run alone.
"$sinsid" identify "$work/d0.sdrv" --truth "$work/d0.truth" --params gnss.all.sigma_scale,gyro.z.scale_factor_ppm \
  --max-evals 12 --max-iterations 3 --threads 1 -q -o "$work/alone"
cmp "$work/alone/calibration.json" "$work/batch/units/imu-a/calibration.json"
cmp "$work/alone/trace.csv" "$work/batch/units/imu-a/trace.csv"
# Resume: finished units are not redone (files untouched); a unit killed
# before its status marker (simulated: marker removed) is redone, identically.
cp "$work/batch/units/imu-b/calibration.json" "$work/b-cal.json"
cp "$work/batch/units/imu-b/trace.csv" "$work/b-trace.csv"
stamp=$(stat -c %Y.%N "$work/batch/units/imu-a/calibration.json")
rm "$work/batch/units/imu-b/unit-status.json"
set +e; "$sinsid" fleet identify "$work/fleet.json" -o "$work/batch" 2>"$work/run2.err"; rc=$?; set -e
[ "$rc" -eq 1 ] || { echo "resume: exit $rc"; cat "$work/run2.err"; exit 1; }
grep -q "imu-a: done earlier, skipped" "$work/run2.err"
grep -q "imu-b: ok" "$work/run2.err"
[ "$(stat -c %Y.%N "$work/batch/units/imu-a/calibration.json")" = "$stamp" ] || { echo "finished unit rewritten"; exit 1; }
cmp "$work/b-cal.json" "$work/batch/units/imu-b/calibration.json"
cmp "$work/b-trace.csv" "$work/batch/units/imu-b/trace.csv"
# Another manifest into the same folder, or a foreign folder: refused (exit 2).
sed 's/imu-a/imu-c/' "$work/fleet.json" > "$work/other.json"
set +e; "$sinsid" fleet identify "$work/other.json" -o "$work/batch" 2>"$work/other.err"; rc=$?; set -e
[ "$rc" -eq 2 ] && grep -q "another manifest" "$work/other.err" || { echo "mixed batches (rc $rc)"; exit 1; }
mkdir -p "$work/foreign" && echo keep > "$work/foreign/notes.txt"
set +e; "$sinsid" fleet identify "$work/fleet.json" -o "$work/foreign" 2>"$work/foreign.err"; rc=$?; set -e
[ "$rc" -eq 2 ] && grep -q "use --force" "$work/foreign.err" || { echo "wrote into a foreign folder (rc $rc)"; exit 1; }
# Bad manifests: exit 2, the message names the file and the field.
bad() {  # bad NAME JSON EXPECTED
  echo "$2" > "$work/$1.json"
  set +e; "$sinsid" fleet identify "$work/$1.json" -o "$work/out-$1" 2>"$work/$1.err"; local rc=$?; set -e
  [ "$rc" -eq 2 ] || { echo "$1: exit $rc"; cat "$work/$1.err"; exit 1; }
  grep -q "$1.json" "$work/$1.err" && grep -q -- "$3" "$work/$1.err" || { echo "$1: message"; cat "$work/$1.err"; exit 1; }
  [ ! -e "$work/out-$1" ] || { echo "$1: wrote output"; exit 1; }
}
bad no-units '{"schema_version": 1}' "units"
bad empty-units '{"schema_version": 1, "units": []}' "units"
bad unknown-key '{"schema_version": 1, "unit": [], "units": [{"name": "a", "drives": ["d0.sdrv"]}]}' "unit.*unknown key"
bad unit-key '{"schema_version": 1, "units": [{"name": "a", "drives": ["d0.sdrv"], "drive": "x"}]}' "units\[0\].drive.*unknown key"
bad option-key '{"schema_version": 1, "options": {"max-evalz": 3}, "units": [{"name": "a", "drives": ["d0.sdrv"]}]}' "max-evalz"
bad duplicate '{"schema_version": 1, "units": [{"name": "a", "drives": ["d0.sdrv"]}, {"name": "a", "drives": ["d1.sdrv"]}]}' "units\[1\].name.*duplicate"
bad bad-name '{"schema_version": 1, "units": [{"name": "../x", "drives": ["d0.sdrv"]}]}' "units\[0\].name"
bad not-json '{"schema_version": 1,' "not valid JSON"
# A missing drive file fails its unit (named with its manifest field); the others run.
cat > "$work/missing.json" <<'JSON'
{"schema_version": 1, "options": {"params": "gnss.all.sigma_scale", "max-evals": 6, "max-iterations": 2, "threads": 1},
 "units": [{"name": "gone", "drives": ["nowhere.sdrv"]}, {"name": "here", "drives": ["d0.sdrv"]}]}
JSON
set +e; "$sinsid" fleet identify "$work/missing.json" -o "$work/missing" --no-report 2>"$work/missing.err"; rc=$?; set -e
[ "$rc" -eq 1 ] || { echo "missing drive: exit $rc"; exit 1; }
grep -q "gone: failed: .*missing.json: units\[0\].drives\[0\]: .*nowhere.sdrv" "$work/missing.err"
grep -q "here: ok" "$work/missing.err"
echo "fleet_cli: ok"
