#!/usr/bin/env bash
# schemas/replay-config.schema.json against the configs the parser reads:
# the demo configs, and a config.resolved.json freshly written by `sinsid
# replay` (it echoes every key of every stage, so a key added to a ToJson()
# without the schema fails here). Configs with a misspelt key at each level
# must fail the schema AND the parser (exit 2, the key named).
set -euo pipefail
sinsid=$1 src=$2 work=$3
schema="$src/schemas/replay-config.schema.json"
rm -rf "$work" && mkdir -p "$work"
"$sinsid" simulate "$src/tests/replay/data/small-scenario.json" -o "$work/d.sdrv" >/dev/null
"$sinsid" replay "$work/d.sdrv" --config "$src/datasets/demo/replay-config.json" --outage 90:20 -o "$work/a" 2>/dev/null
python3 - "$schema" "$src/datasets/demo/replay-config.json" "$src/datasets/demo/replay-config-mistuned.json" \
    "$work/a/config.resolved.json" <<'PY'
import json, sys, jsonschema
schema = json.load(open(sys.argv[1]))
jsonschema.Draft202012Validator.check_schema(schema)
for path in sys.argv[2:]:
    jsonschema.validate(json.load(open(path)), schema)
    print("valid:", path)
PY
# One wrong key per nesting level; each must be rejected by both.
i=0
for bad in '{"filtr": {}}' \
           '{"timing": {"coarse_s": 10}}' \
           '{"primary": {"spike": {"treshold": 3}}}' \
           '{"primary": {"stuck": {"false_alarm_probabilty": 1e-6}}}' \
           '{"filter": {"gnss": {"chi2": 10}}}' \
           '{"filter": {"gyro_bias_sigma_deg_h": 0.1}}' \
           '{"calibration": {"gyro": {"bias_deg_per_hour": [0, 0, 0]}}}' \
           '{"mechanization": {"frame": "ned"}}' \
           '{"states": 16}'; do
  i=$((i + 1))
  echo "$bad" > "$work/bad$i.json"
  if python3 -c 'import json,sys,jsonschema; jsonschema.validate(json.load(open(sys.argv[1])), json.load(open(sys.argv[2])))' \
       "$work/bad$i.json" "$schema" 2>/dev/null; then
    echo "schema accepted $bad"; exit 1
  fi
  set +e; "$sinsid" replay "$work/d.sdrv" --config "$work/bad$i.json" -o "$work/bad$i" 2>"$work/bad$i.err"; rc=$?; set -e
  [ "$rc" -eq 2 ] || { echo "parser gave exit $rc for $bad"; cat "$work/bad$i.err"; exit 1; }
done
echo "replay config schema: ok ($i wrong configs rejected by schema and parser)"
