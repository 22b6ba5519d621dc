#!/usr/bin/env bash
# The HTML report in a real browser: simulate a short drive, replay it with an
# outage (--report), then open the report in headless Chromium through
# Selenium (check_report.py) and fail on any console error, any request
# leaving the file, a missing figure or an empty series; print it to PDF
# (Page.printToPDF right after load, as `chromium --headless --print-to-pdf`
# does) and fail if a figure is missing from the printout. The same for an
# identification folder (identify --report) and an Allan folder (allan
# --report of a simulated static record); the plain QA command line
# `chromium --headless --print-to-pdf` on the replay report. Also checks the
# bad-input messages and the no-overwrite rules. Exit 77 (skip) without
# chromium, chromedriver or python3-selenium, or without `npm ci` in web/.
set -euo pipefail
sinsid=$1 src=$2 work=$3
chromium=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$chromium" ]; then echo "SKIP: chromium not installed (apt-get install chromium)"; exit 77; fi
chromedriver=$(command -v chromedriver || { [ -x /usr/bin/chromedriver ] && echo /usr/bin/chromedriver; } || true)
if [ -z "$chromedriver" ]; then echo "SKIP: chromedriver not installed (apt-get install chromium-driver)"; exit 77; fi
# A python3 with Selenium: the one on PATH, else the system one (Debian's
# python3-selenium is installed for /usr/bin/python3, not for a pyenv/venv python).
selenium_py=""
for py in python3 /usr/bin/python3; do
  if command -v "$py" >/dev/null && "$py" -c "import selenium.webdriver" 2>/dev/null; then selenium_py=$(command -v "$py"); break; fi
done
if [ -z "$selenium_py" ]; then echo "SKIP: python3 selenium not installed (apt-get install python3-selenium)"; exit 77; fi
if [ ! -f "$src/web/node_modules/uplot/dist/uPlot.iife.min.js" ]; then
  echo "SKIP: uPlot not installed: run 'npm ci' in $src/web"; exit 77
fi
rm -rf "$work" && mkdir -p "$work"
"$sinsid" simulate "$src/tests/replay/data/small-scenario.json" -o "$work/d.sdrv" --truth "$work/d.truth" 2>/dev/null
# replay --report: the same code path as `sinsid report RUN --drive D --truth T`.
"$sinsid" replay "$work/d.sdrv" --truth "$work/d.truth" --outage 90:20 -o "$work/run" --report 2>"$work/replay.txt"
grep -q "^report: " "$work/replay.txt" || { cat "$work/replay.txt"; echo "replay --report wrote no report"; exit 1; }
html="$work/run/report.html"
[ -s "$html" ] || { echo "no report written"; exit 1; }
# Nothing may be loaded from elsewhere: strict CSP, no external src/href.
grep -q "default-src 'none'" "$html" || { echo "CSP meta tag missing"; exit 1; }
if grep -Eiq "(src|href)[[:space:]]*=[[:space:]]*[\"']?[[:space:]]*(https?:)?//" "$html"; then
  echo "external src/href in the report:"; grep -Eio "(src|href)[[:space:]]*=[[:space:]]*[\"']?[[:space:]]*(https?:)?//[^\"' >]*" "$html" | head; exit 1
fi
# Every figure the data declares must render with non-empty series.
nfig=$(python3 -c "
import json,re,sys
h=open(sys.argv[1]).read()
d=json.loads(re.search(r'<script id=\"sinsid-data\" type=\"application/json\">(.*?)</script>',h,re.S).group(1).replace('<\\\\/','</'))
print(len(d['figures']))" "$html")
[ "$nfig" -ge 20 ] || { echo "only $nfig figures declared (expected >= 20 with drive and truth)"; exit 1; }
cp "$html" "$work/replay.html"  # checked in the browser below (report.html is rewritten by the --force check)
# The QA archive command (docs/report.md), in the background while the steps
# below run; its PDF is checked by check_report.py --check-pdf (every figure
# drawn: the page draws them all in 'beforeprint'). Own profile; --no-sandbox
# because CI runs as root.
"$chromium" --headless --no-sandbox --disable-gpu --user-data-dir="$work/cli-profile" \
  --print-to-pdf="$work/replay-cli.pdf" "file://$work/replay.html" >"$work/cli-print.txt" 2>&1 &
cli_pid=$!
trap 'kill "$cli_pid" 2>/dev/null || true' EXIT

# No overwrite without --force; --force replaces.
if "$sinsid" report "$work/run" 2>"$work/err.txt"; then echo "overwrote without --force"; exit 1; fi
grep -q "refusing to overwrite" "$work/err.txt"
"$sinsid" report "$work/run" --force 2>/dev/null
# Without the drive: the figures that need it are named, not drawn empty.
"$sinsid" report "$work/run" -o "$work/nodrive.html" 2>"$work/err.txt"
grep -q "not shown: path\|not shown: raw_gyro_x" "$work/err.txt"
grep -q "Figures not shown" "$work/run/report.html" || true
# Bad input: not a run folder; a run with a missing file; another drive; no npm install.
mkdir -p "$work/empty"
set +e
"$sinsid" report "$work/empty" 2>"$work/err.txt"; rc=$?
set -e
[ "$rc" -ne 0 ] && grep -q "summary.json" "$work/err.txt" || { echo "empty folder: rc $rc"; cat "$work/err.txt"; exit 1; }
cp -r "$work/run" "$work/broken" && rm "$work/broken/nav.csv" "$work/broken/report.html"
if "$sinsid" report "$work/broken" 2>"$work/err.txt"; then echo "accepted a run without nav.csv"; exit 1; fi
grep -q "nav.csv" "$work/err.txt"
"$sinsid" simulate "$src/tests/replay/data/small-scenario.json" -o "$work/other.sdrv" --seed 99 2>/dev/null
if "$sinsid" report "$work/run" --drive "$work/other.sdrv" -o "$work/x.html" 2>"$work/err.txt"; then echo "accepted another drive"; exit 1; fi
grep -q "content_sha256" "$work/err.txt"
mkdir -p "$work/noweb" && cp "$src/web/report.js" "$src/web/report.css" "$work/noweb/"
if "$sinsid" report "$work/run" --web-dir "$work/noweb" -o "$work/y.html" 2>"$work/err.txt"; then echo "no uPlot but no error"; exit 1; fi
grep -q "npm ci" "$work/err.txt"
# replay --report never replaces a report without --force (checked before the run).
cp -r "$work/run" "$work/run2"
if "$sinsid" replay "$work/d.sdrv" --outage 90:20 -o "$work/run2" --report 2>"$work/err.txt"; then echo "replay --report overwrote"; exit 1; fi
grep -q "report.html.*refusing to overwrite" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }

# Identification folder (identify --report): objective, trajectories, dS per
# outage before/after, factory vs field, correlation heat map, held table.
echo '{"outages": [{"start_s": 75, "length_s": 15}, {"start_s": 100, "length_s": 20}]}' > "$work/outages.json"
"$sinsid" identify "$work/d.sdrv" --truth "$work/d.truth" --config "$work/outages.json" \
  --params gm,gnss.all.sigma_scale,gyro.z.scale_factor_ppm --max-evals 12 --max-iterations 3 --max-rounds 1 -q \
  -o "$work/ident" --report 2>"$work/ident.txt"
grep -q "^report: " "$work/ident.txt" || { cat "$work/ident.txt"; echo "identify --report wrote no report"; exit 1; }
python3 - "$work/ident/report.html" objective_1 objective_2 trajectory_1_1 trajectory_2_1 outage_ds_1 parameters \
  correlation metrics_table <<'PY'
import json, re, sys
h = open(sys.argv[1]).read()
d = json.loads(re.search(r'<script id="sinsid-data" type="application/json">(.*?)</script>', h, re.S).group(1).replace('<\\/', '</'))
ids = {f["id"] for f in d["figures"]}
missing = [i for i in sys.argv[2:] if i not in ids]
assert not missing, f"identify report lacks {missing}; has {sorted(ids)}, omitted {d['omitted']}"
# Trajectories in physical units (the transform of the parameter), not solver coordinates.
# Stage 1 is the deterministic one (the scale factor), stage 2 the stochastic one (gyro tau first).
t = [f for f in d["figures"] if f["id"] == "trajectory_1_1"][0]
assert t["ylabel"].endswith("(ppm)"), t["ylabel"]
t = [f for f in d["figures"] if f["id"] == "trajectory_2_1"][0]
assert t["ylabel"].endswith("(s)"), t["ylabel"]
PY
# Malformed qa.json: file and field named.
cp -r "$work/ident" "$work/ident_bad" && rm "$work/ident_bad/report.html"
python3 -c "import json,sys; p=sys.argv[1]; q=json.load(open(p)); q['parameters'][0]['sigma']='x'; json.dump(q,open(p,'w'))" "$work/ident_bad/qa.json"
if "$sinsid" report "$work/ident_bad" 2>"$work/err.txt"; then echo "accepted a malformed qa.json"; exit 1; fi
grep -q "qa.json: field 'parameters\[0\].sigma'" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }

# Allan folder (allan --report): deviation per axis with bands and fitted terms, log-log.
python3 "$src/tests/report/static_record.py" "$work/static.csv" 60000
"$sinsid" allan "$work/static.csv" --rate-hz 100 -o "$work/allan" --report 2>"$work/allan.txt"
grep -q "^report: " "$work/allan.txt" || { cat "$work/allan.txt"; echo "allan --report wrote no report"; exit 1; }
# All four reports in one browser session (one start-up): replay with drive and
# truth, replay without the drive, identification, Allan; each also printed to
# PDF ($work/pdf/); and the PDF of the QA command line.
wait "$cli_pid" || { cat "$work/cli-print.txt"; echo "chromium --headless --print-to-pdf failed"; exit 1; }
trap - EXIT
[ -s "$work/replay-cli.pdf" ] || { cat "$work/cli-print.txt"; echo "chromium --headless --print-to-pdf wrote no PDF"; exit 1; }
mkdir -p "$work/profile"
"$selenium_py" "$src/tests/report/check_report.py" "$chromium" "$work/profile" "$work/replay.html:$nfig" "$work/nodrive.html" \
  "$work/ident/report.html:8" "$work/allan/report.html:13" --screenshot "$work/report.png" --shot-height 3000 \
  --chromedriver "$chromedriver" --pdf-dir "$work/pdf" --check-pdf "$work/replay-cli.pdf"
[ -s "$work/report.png" ] || { echo "no screenshot"; exit 1; }
[ "$(ls "$work/pdf" | wc -l)" -eq 4 ] || { echo "PDFs missing"; ls -l "$work/pdf"; exit 1; }
rm "$work/allan/allan_gyro_y.csv"
if "$sinsid" report "$work/allan" -o "$work/a.html" 2>"$work/err.txt"; then echo "accepted an allan folder without allan_gyro_y.csv"; exit 1; fi
grep -q "missing allan_gyro_y.csv" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }
echo "report in browser: ok"
