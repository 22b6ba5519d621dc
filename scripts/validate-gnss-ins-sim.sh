#!/usr/bin/env bash
# Position error of sinsid against the truth of the public gnss-ins-sim drive
# (../shared/datasets/gnss-ins-sim-public), with GNSS and with all GNSS
# withheld after the alignment (one outage over the whole navigation phase).
#   scripts/validate-gnss-ins-sim.sh [SINSID_BINARY] [DATA_DIR] [OUT_DIR]
# Defaults: build/release/tools/sinsid, ../shared/datasets/gnss-ins-sim-public,
# results/gnss-ins-sim (this script's own folder, replaced on every run).
# Prints horizontal RMS and max error vs truth over the navigation phase,
# computed here from nav.csv (10 Hz) and truth/ref_pos (linear interpolation),
# and sinsid's own INS-minus-truth metrics from summary.json.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sinsid="${1:-$root/build/release/tools/sinsid}"
data="${2:-$root/../shared/datasets/gnss-ins-sim-public}"
out="${3:-$root/results/gnss-ins-sim}"
[[ -x "$sinsid" ]] || { echo "validate-gnss-ins-sim: $sinsid not found (build the 'sinsid' target)" >&2; exit 1; }
[[ -d "$data/truth" ]] || { echo "validate-gnss-ins-sim: $data/truth not found" >&2; exit 1; }
rm -rf "$out" && mkdir -p "$out"

"$sinsid" import gnss-ins-sim "$data" -o "$out/gis.sdrv"
# Timing diagram of this drive (motion.csv: static for the first 300 s): coarse
# alignment 0-60 s, fine alignment 60-300 s, navigation from 300 s.
cat > "$out/replay-config.json" <<'JSON'
{"comment": "gnss-ins-sim public drive: alignment over its 300 s static start",
 "timing": {"coarse_start_s": 0, "fine_start_s": 60, "navigation_start_s": 300}}
JSON
"$sinsid" replay "$out/gis.sdrv" --config "$out/replay-config.json" --truth "$data" -o "$out/aided"
nav_start=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["alignment"]["navigation_start_s"])' \
  "$out/aided/summary.json")
# Free inertial: GNSS withheld from the start of navigation to past the end of the drive.
"$sinsid" replay "$out/gis.sdrv" --config "$out/replay-config.json" --truth "$data" --outage "$nav_start:100000" \
  -o "$out/free-inertial"

python3 - "$data" "$out" "$nav_start" <<'PY'
import bisect, csv, gzip, json, math, os, sys
data, out, nav_start = sys.argv[1], sys.argv[2], float(sys.argv[3])

def rows(path):
    op = gzip.open if path.endswith(".gz") else open
    with op(path, "rt") as f:
        r = csv.reader(f); next(r)
        return [[float(x) for x in row] for row in r if row]

def find(name):
    for d in (os.path.join(data, "truth"), data):
        for ext in (".csv", ".csv.gz"):
            p = os.path.join(d, name + ext)
            if os.path.exists(p): return p
    sys.exit(f"missing {name}")

# Truth on the importer's time base: row i at time.csv[i] (s).
t = [r[0] for r in rows(os.path.join(data, "time.csv"))]
pos = rows(find("ref_pos"))  # lat deg, lon deg, alt m (WGS-84)
assert len(pos) == len(t), (len(pos), len(t))
a, e2 = 6378137.0, 6.69437999014e-3

def truth_at(ts):
    i = min(max(bisect.bisect_right(t, ts) - 1, 0), len(t) - 2)
    w = (ts - t[i]) / (t[i + 1] - t[i])
    return [pos[i][k] + w * (pos[i + 1][k] - pos[i][k]) for k in range(3)]

print(f"\ngnss-ins-sim public drive: {t[-1]:.0f} s, navigation from {nav_start:.1f} s (alignment before)")
print(f"  {'run':14s} {'horiz RMS m':>12s} {'horiz max m':>12s} {'final m':>9s} {'sinsid truth RMS m':>19s} {'paper dS end m':>15s}")
for run in ("aided", "free-inertial"):
    err = []
    with open(os.path.join(out, run, "nav.csv")) as f:
        for r in csv.DictReader(f):
            ts = float(r["time_s"])
            if ts < nav_start or ts > t[-1]: continue
            lat, lon, h = truth_at(ts)
            phi = math.radians(lat)
            s2 = math.sin(phi) ** 2
            rm = a * (1 - e2) / (1 - e2 * s2) ** 1.5
            rn = a / math.sqrt(1 - e2 * s2)
            dn = math.radians(float(r["lat_deg"]) - lat) * (rm + h)
            de = math.radians(float(r["lon_deg"]) - lon) * (rn + h) * math.cos(phi)
            err.append(math.hypot(de, dn))
    s = json.load(open(os.path.join(out, run, "summary.json")))
    own = s["metrics"].get("truth_horizontal_rms_m", -1)
    # The paper's circular error dS = R sqrt(dphi^2 + dlambda^2) (no cos(lat) on dlambda).
    ds = s["outages"][0]["truth_end_circular_error_m"] if s["outages"] else float("nan")
    rms = math.sqrt(sum(x * x for x in err) / len(err))
    print(f"  {run:14s} {rms:12.2f} {max(err):12.2f} {err[-1]:9.2f} {own:19.2f} {ds:15.1f}")
a = json.load(open(os.path.join(out, "aided", "summary.json")))["alignment"]
if "truth_heading_error_arcmin" in a:
    print(f"  alignment vs truth at {nav_start:.0f} s: heading {a['truth_heading_error_arcmin']:.1f} arcmin, "
          f"pitch {a['truth_pitch_error_arcsec']:.1f} arcsec, roll {a['truth_roll_error_arcsec']:.1f} arcsec")
PY
