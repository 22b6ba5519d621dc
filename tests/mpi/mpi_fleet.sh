#!/usr/bin/env bash
# The fleet batch under mpirun -n 3 gives the units of the plain batch,
# bit-identically, and the same summary, in each way of spreading it:
# auto (rank 0 dispatches units to 2 groups of 1 rank), --ranks-per-unit 2
# (one group of 2 fed by rank 0) and --ranks-per-unit 3 (every rank on each unit).
set -euo pipefail
sinsid=$1 src=$2 work=$3 mpirun=$4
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
  {"name": "imu-missing", "drives": ["no-such-drive.sdrv"]},
  {"name": "imu-b", "drives": ["d1.sdrv", "d0.sdrv"]}
 ]}
JSON
set +e
"$sinsid" fleet identify "$work/fleet.json" -o "$work/plain" --no-report -q 2>/dev/null; rc1=$?
timeout 120 "$mpirun" -n 3 "$sinsid" fleet identify "$work/fleet.json" -o "$work/mpi" --no-report 2>"$work/mpi.err"; rc2=$?
timeout 120 "$mpirun" -n 3 "$sinsid" fleet identify "$work/fleet.json" -o "$work/mpi2" --no-report --ranks-per-unit 2 2>"$work/mpi2.err"; rc3=$?
timeout 120 "$mpirun" -n 3 "$sinsid" fleet identify "$work/fleet.json" -o "$work/mpi3" --no-report --ranks-per-unit 3 2>"$work/mpi3.err"; rc4=$?
set -e
[ "$rc1" -eq 1 ] && [ "$rc2" -eq 1 ] && [ "$rc3" -eq 1 ] && [ "$rc4" -eq 1 ] || {
  echo "exit codes $rc1 $rc2 $rc3 $rc4"; cat "$work"/mpi*.err; exit 1; }
grep -q "rank 0 dispatches; 2 groups of 1 rank" "$work/mpi.err" || { cat "$work/mpi.err"; exit 1; }
grep -q "rank 0 dispatches; 1 groups of 2 rank" "$work/mpi2.err" || { cat "$work/mpi2.err"; exit 1; }
grep -q "3 ranks on each unit" "$work/mpi3.err" || { cat "$work/mpi3.err"; exit 1; }
for d in mpi mpi2 mpi3; do
  for u in imu-a imu-b; do same_outputs "$work/plain/units/$u" "$work/$d/units/$u"; done
done
python3 - "$work" <<'PY'
import json, sys
w = sys.argv[1]
a = json.load(open(f"{w}/plain/fleet-summary.json"))
for d in ("mpi", "mpi2", "mpi3"):
    b = json.load(open(f"{w}/{d}/fleet-summary.json"))
    for s in (a, b):
        for u in s["units"]: u.pop("wall_s", None)
    assert a == b, d
PY
echo "mpi_fleet: ok"
