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
echo "mpi_rank_failure: ok"
