#!/usr/bin/env bash
# A rank that stops answering (or exits) makes the run fail cleanly: no hang,
# a message naming the rank, a non-zero exit, and the best point so far
# written and marked interrupted (as on Ctrl-C).
set -euo pipefail
sinsid=$1 src=$2 work=$3 mpirun=$4
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/common.sh"
make_drives "$sinsid" "$src" "$work"
long=("$work/d0.sdrv" "$work/d1.sdrv" --params gm --solver nlopt:GN_ISRES --max-evals 100000000 -q)
check() {  # check NAME RC MESSAGE
  [ "$2" -ne 0 ] || { echo "$1: exit 0"; exit 1; }
  grep -q "$3" "$work/$1.err" || { echo "$1: message missing"; cat "$work/$1.err"; exit 1; }
  python3 - "$src/schemas" "$work/$1" <<'PY'
import json, sys, jsonschema
sd, run = sys.argv[1:3]
qa = json.load(open(run + "/qa.json"))
jsonschema.validate(qa, json.load(open(sd + "/identify-qa.schema.json")))
jsonschema.validate(json.load(open(run + "/calibration.json")), json.load(open(sd + "/identify-calibration.schema.json")))
assert qa["solver"]["interrupted"] is True, qa["solver"]
PY
}
# Rank 1 stops answering after 5 batches: rank 0 waits --mpi-timeout 2 s.
set +e
SINSID_MPI_DEBUG_HANG_RANK=1 SINSID_MPI_DEBUG_AFTER_BATCHES=5 timeout 120 "$mpirun" -x SINSID_MPI_DEBUG_HANG_RANK \
  -x SINSID_MPI_DEBUG_AFTER_BATCHES -n 2 "$sinsid" identify "${long[@]}" --mpi-timeout 2 -o "$work/hang" 2>"$work/hang.err"
rc=$?
set -e
[ "$rc" -ne 124 ] || { echo "hang: timed out (hung)"; exit 1; }
check hang "$rc" "MPI rank 1 did not answer within 2 s"
# Rank 1 exits: mpirun ends the job (SIGTERM); rank 0 writes before the
# SIGKILL that follows (mpirun waits odls_base_sigkill_timeout s before each).
set +e
SINSID_MPI_DEBUG_EXIT_RANK=1 SINSID_MPI_DEBUG_AFTER_BATCHES=5 timeout 120 "$mpirun" --mca odls_base_sigkill_timeout 3 \
  -x SINSID_MPI_DEBUG_EXIT_RANK -x SINSID_MPI_DEBUG_AFTER_BATCHES -n 2 "$sinsid" identify "${long[@]}" -o "$work/exit" \
  2>"$work/exit.err"
rc=$?
set -e
[ "$rc" -ne 124 ] || { echo "exit: timed out (hung)"; exit 1; }
check exit "$rc" "MPI rank 1 did not answer: the launcher is ending the job"
grep -q "Process name: \[\[[0-9]*,1\],1\]" "$work/exit.err" || { echo "exit: mpirun did not name rank 1"; cat "$work/exit.err"; exit 1; }
# A fleet batch in rank groups (rank 0 dispatches, one group of ranks 1-2):
# group member 2 stops answering; its leader stops the unit and reports it,
# rank 0 dispatches no more units, writes the summary and ends every rank.
cat > "$work/fleet.json" <<'JSON'
{"schema_version": 1,
 "options": {"params": "gm", "solver": "nlopt:GN_ISRES", "max-evals": 100000000, "threads": 1},
 "units": [{"name": "u-long", "drives": ["d0.sdrv", "d1.sdrv"]}, {"name": "u-next", "drives": ["d0.sdrv"]}]}
JSON
set +e
SINSID_MPI_DEBUG_HANG_RANK=2 SINSID_MPI_DEBUG_AFTER_BATCHES=5 timeout 120 "$mpirun" -x SINSID_MPI_DEBUG_HANG_RANK \
  -x SINSID_MPI_DEBUG_AFTER_BATCHES -n 3 "$sinsid" fleet identify "$work/fleet.json" --ranks-per-unit 2 --mpi-timeout 2 \
  --no-report -o "$work/fleet" 2>"$work/fleet.err"
rc=$?
set -e
[ "$rc" -ne 124 ] || { echo "fleet: timed out (hung)"; cat "$work/fleet.err"; exit 1; }
[ "$rc" -ne 0 ] || { echo "fleet: exit 0"; exit 1; }
grep -q "unit u-long: MPI rank 2 did not answer within 2 s" "$work/fleet.err" || { echo "fleet: message"; cat "$work/fleet.err"; exit 1; }
python3 - "$work/fleet" <<'PY'
import json, sys
s = json.load(open(sys.argv[1] + "/fleet-summary.json"))
st = {u["name"]: u["status"] for u in s["units"]}
assert st == {"u-long": "pending", "u-next": "pending"}, st  # stopped, not marked done: a resume redoes it
qa = json.load(open(sys.argv[1] + "/units/u-long/qa.json"))
assert qa["solver"]["interrupted"] is True, qa["solver"]
PY
echo "mpi_rank_failure: ok"
