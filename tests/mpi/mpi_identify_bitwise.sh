#!/usr/bin/env bash
# mpirun -n K sinsid identify: calibration.json, trace.csv and qa.json (but
# its run block) bit-identical to the plain single-process run, K = 1, 2, 3.
set -euo pipefail
sinsid=$1 src=$2 work=$3 mpirun=$4
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/common.sh"
make_drives "$sinsid" "$src" "$work"
args=("$work/d0.sdrv" "$work/d1.sdrv" --truth "$work/d0.truth" --truth "$work/d1.truth"
      --params gnss.all.sigma_scale,gyro.z.scale_factor_ppm,accel.all.bias_sigma_ug --max-evals 12 --max-iterations 3)
"$sinsid" identify "${args[@]}" -q -o "$work/plain"
for k in 1 2 3; do
  # --threads differs too: results depend on neither.
  "$mpirun" -n $k "$sinsid" identify "${args[@]}" -q --threads $((k % 2 + 1)) -o "$work/k$k" 2>"$work/k$k.err" ||
    { cat "$work/k$k.err"; exit 1; }
  same_outputs "$work/plain" "$work/k$k"
done
# The distributed path ran (rank 0's statistics line), and a second run of
# the same folder still refuses to overwrite, from every rank at once.
"$mpirun" -n 2 "$sinsid" identify "${args[@]}" -o "$work/stats" 2>"$work/stats.err"
grep -q "mpi: 2 ranks, .* drive tasks ([1-9][0-9]* on other ranks)" "$work/stats.err" || { cat "$work/stats.err"; exit 1; }
same_outputs "$work/plain" "$work/stats"
set +e
"$mpirun" -n 2 "$sinsid" identify "${args[@]}" -q -o "$work/k2" 2>"$work/again.err"; rc=$?
set -e
[ "$rc" -ne 0 ] && grep -q "use --force" "$work/again.err" || { echo "overwrote under mpirun (rc $rc)"; cat "$work/again.err"; exit 1; }
echo "mpi_identify_bitwise: ok"
