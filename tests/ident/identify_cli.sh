#!/usr/bin/env bash
# End to end: simulate a small drive, identify two parameters through the CLI,
# validate qa.json and calibration.json against their schemas, load the
# calibration back into `sinsid replay`, check identical reruns, no overwrite,
# exit codes, and that Ctrl-C writes the best point so far.
set -euo pipefail
sinsid=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$sinsid" simulate "$src/tests/replay/data/small-scenario.json" -o "$work/d.sdrv" --truth "$work/d.truth" 2>/dev/null
args=(--params gnss.all.sigma_scale,gyro.z.scale_factor_ppm --max-evals 12 --max-iterations 3 --max-rounds 1 -q)
"$sinsid" identify "$work/d.sdrv" --truth "$work/d.truth" "${args[@]}" -o "$work/a"
"$sinsid" identify --list-params > "$work/names.txt"
python3 - "$src/schemas" "$work/a" "$work/names.txt" <<'PY'
import json, re, sys, jsonschema
sd, run, names = sys.argv[1:4]
qa_s = json.load(open(sd + "/identify-qa.schema.json"))
cal_s = json.load(open(sd + "/identify-calibration.schema.json"))
qa = json.load(open(run + "/qa.json")); cal = json.load(open(run + "/calibration.json"))
jsonschema.validate(qa, qa_s)
jsonschema.validate(cal, cal_s)
jsonschema.validate(cal, json.load(open(sd + "/replay-config.schema.json")))  # a replay config
assert [p["name"] for p in qa["parameters"]] == ["gnss.all.sigma_scale", "gyro.z.scale_factor_ppm"], qa["parameters"]
stages = [(s["stage"], s["solver"]) for s in qa["solver"]["stages"]]
assert len(qa["inputs"]) == 1 and stages[:3] == [("deterministic", "ceres"), ("stochastic", "nlopt"), ("joint", "ceres")], stages
# Every parameter has a prior and an information gain; an updated one's sigma
# is stated next to its value in the calibration (the next run's prior).
for p in qa["parameters"]:
    assert p["prior"]["sigma"] > 0 and p["information_gain"] is not None, p
    assert p["updated"] == (p["information_gain"] >= qa["posterior"]["min_information_gain"] and not p["at_bound"]), p
sf = [p for p in qa["parameters"] if p["name"] == "gyro.z.scale_factor_ppm"][0]
if sf["updated"]:
    assert abs(cal["calibration"]["gyro"]["scale_factor_ppm_sigma"][2] - sf["sigma"]) < 1e-9 * sf["sigma"], cal["calibration"]["gyro"]
# Every parameter name the tool knows is documented by the schema's pattern.
pat = re.compile(qa_s["$defs"]["parameter"]["properties"]["name"]["pattern"])
listed = [l.split()[0] for l in open(names) if l.strip()]
assert len(listed) >= 60, len(listed)
for n in listed:
    assert pat.match(n), n
bad = dict(qa); bad["unexpected"] = 1
try:
    jsonschema.validate(bad, qa_s); sys.exit("qa schema accepted an unknown key")
except jsonschema.ValidationError:
    pass
PY
# The calibration is a replay config.
"$sinsid" replay "$work/d.sdrv" --config "$work/a/calibration.json" -o "$work/r" 2>/dev/null
# Identical reruns (qa.json differs only in its run block).
"$sinsid" identify "$work/d.sdrv" --truth "$work/d.truth" "${args[@]}" --threads 1 -o "$work/b"
cmp "$work/a/calibration.json" "$work/b/calibration.json"
cmp "$work/a/trace.csv" "$work/b/trace.csv"
python3 -c "import json,sys; a,b=(json.load(open(p)) for p in sys.argv[1:3]); a['run']=b['run']={}; sys.exit(a!=b)" "$work/a/qa.json" "$work/b/qa.json"
# No overwrite without --force.
if "$sinsid" identify "$work/d.sdrv" "${args[@]}" -o "$work/a" 2>"$work/err.txt"; then echo "overwrote without --force"; exit 1; fi
grep -q "use --force" "$work/err.txt"
# Unknown parameter: exit 2, the message names it.
set +e; "$sinsid" identify "$work/d.sdrv" --params gyro.q.drift_tau_s -o "$work/c" 2>"$work/err2.txt"; rc=$?; set -e
[ "$rc" -eq 2 ] || { echo "unknown parameter gave exit $rc"; exit 1; }
grep -q "gyro.q.drift_tau_s" "$work/err2.txt"
# Ctrl-C: the best point so far is written, every parameter held, exit 130.
"$sinsid" identify "$work/d.sdrv" --params gm --solver nlopt:GN_ISRES --max-evals 100000000 -q -o "$work/int" &
pid=$!
sleep 3
kill -INT "$pid"
set +e; wait "$pid"; rc=$?; set -e
[ "$rc" -eq 130 ] || { echo "interrupted identify gave exit $rc"; exit 1; }
python3 -c "import json,sys; q=json.load(open(sys.argv[1])); assert q['solver']['interrupted'] and not any(p['updated'] for p in q['parameters'])" "$work/int/qa.json"
echo "identify CLI + schemas: ok"
