#!/usr/bin/env bash
# End to end: simulate a small drive, replay it with an outage through the CLI,
# validate summary.json against schemas/replay-summary.schema.json, check that
# config.resolved.json loads back (with output.smoothed from --smooth), that a
# second run gives identical outputs,
# and that existing outputs are not overwritten without --force.
set -euo pipefail
sinsid=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$sinsid" simulate "$src/tests/replay/data/small-scenario.json" -o "$work/d.sdrv" --truth "$work/d.truth"
"$sinsid" replay "$work/d.sdrv" --truth "$work/d.truth" --outage 90:20 --smooth -o "$work/a"
python3 - "$src/schemas/replay-summary.schema.json" "$work/a/summary.json" <<'PY'
import json, sys, jsonschema
schema, doc = (json.load(open(p)) for p in sys.argv[1:3])
jsonschema.validate(doc, schema)
assert len(doc["outages"]) == 1 and doc["outages"][0]["gnss_epochs"] >= 19, doc["outages"]
sm = doc["smoother"]  # --smooth: nav_smoothed.csv, scored against the truth
assert sm["rows"] > 0 and sm["truth_outage_max_m"] < doc["outages"][0]["truth_max_circular_error_m"], (sm, doc["outages"])
bad = dict(doc); bad["unexpected"] = 1
try:
    jsonschema.validate(bad, schema); sys.exit("schema accepted an unknown key")
except jsonschema.ValidationError:
    pass
PY
"$sinsid" replay "$work/d.sdrv" --config "$work/a/config.resolved.json" --truth "$work/d.truth" -o "$work/b"
for f in nav.csv nav_smoothed.csv sensor_estimates.csv innovations.csv faults.csv config.resolved.json; do
  cmp "$work/a/$f" "$work/b/$f"
done
# summary.json differs only in run.wall_time_s
python3 -c "import json,sys; a,b=(json.load(open(p)) for p in sys.argv[1:3]); a['run']=b['run']={}; sys.exit(a!=b)" "$work/a/summary.json" "$work/b/summary.json"
if "$sinsid" replay "$work/d.sdrv" -o "$work/a" 2>"$work/err.txt"; then echo "overwrote without --force"; exit 1; fi
grep -q "refusing to overwrite" "$work/err.txt"
set +e; "$sinsid" replay "$work/d.sdrv" --outage 10 -o "$work/c" 2>/dev/null; rc=$?; set -e
[ "$rc" -eq 2 ] || { echo "bad --outage gave exit $rc"; exit 1; }
echo "replay CLI + schema: ok"
