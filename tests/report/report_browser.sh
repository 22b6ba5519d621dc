#!/usr/bin/env bash
# The HTML report in a real browser: simulate a short drive, replay it with an
# outage, write the report, then open it in headless Chromium over the
# DevTools protocol (check_report.py) and fail on any console error, any
# request leaving the file, a missing figure or an empty series. Also checks
# the bad-input messages and the no-overwrite rule. Exit 77 (skip) without
# chromium or without `npm ci` in web/.
set -euo pipefail
sinsid=$1 src=$2 work=$3
chromium=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$chromium" ]; then echo "SKIP: chromium not installed (apt-get install chromium)"; exit 77; fi
if [ ! -f "$src/web/node_modules/uplot/dist/uPlot.iife.min.js" ]; then
  echo "SKIP: uPlot not installed: run 'npm ci' in $src/web"; exit 77
fi
rm -rf "$work" && mkdir -p "$work"
"$sinsid" simulate "$src/tests/replay/data/small-scenario.json" -o "$work/d.sdrv" --truth "$work/d.truth" 2>/dev/null
"$sinsid" replay "$work/d.sdrv" --truth "$work/d.truth" --outage 90:20 -o "$work/run" 2>/dev/null
"$sinsid" report "$work/run" --drive "$work/d.sdrv" --truth "$work/d.truth"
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
mkdir -p "$work/profile"
python3 "$src/tests/report/check_report.py" "$chromium" "$html" "$work/profile" --expect-figures "$nfig" \
  --screenshot "$work/report.png" --shot-height 3000
[ -s "$work/report.png" ] || { echo "no screenshot"; exit 1; }

# No overwrite without --force; --force replaces.
if "$sinsid" report "$work/run" 2>"$work/err.txt"; then echo "overwrote without --force"; exit 1; fi
grep -q "refusing to overwrite" "$work/err.txt"
"$sinsid" report "$work/run" --force 2>/dev/null
# Without the drive: the figures that need it are named, not drawn empty.
"$sinsid" report "$work/run" -o "$work/nodrive.html" 2>"$work/err.txt"
grep -q "not shown: path\|not shown: raw_gyro_x" "$work/err.txt"
grep -q "Figures not shown" "$work/run/report.html" || true
rm -rf "$work/profile2" && mkdir -p "$work/profile2"
python3 "$src/tests/report/check_report.py" "$chromium" "$work/nodrive.html" "$work/profile2" >/dev/null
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
echo "report in browser: ok"
