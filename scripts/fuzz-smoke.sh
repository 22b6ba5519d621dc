#!/usr/bin/env bash
# Exploratory fuzzing (developers; CI replays the corpus instead, see
# fuzz/CMakeLists.txt): builds the libFuzzer targets (fuzz/) with clang++ and runs
# each for FUZZ_SECONDS (default 10) seeded with the malformed-file corpus
# tests/data/malformed/ (read only: new inputs go to a scratch folder).
# Exit status 0 when no target crashed; crash inputs are kept in
# $FUZZ_BUILD_DIR/fuzz-artifacts/; copy them into fuzz/corpus/<target>/ with
# the fix so the ctest corpus replay keeps them fixed.
#   FUZZ_BUILD_DIR (default build-fuzz), FUZZ_SECONDS (10), JOBS (2), FUZZ_TARGETS
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${FUZZ_BUILD_DIR:-$root/build-fuzz}
secs=${FUZZ_SECONDS:-10}
jobs=${JOBS:-2}
targets=${FUZZ_TARGETS:-"kf_gins gnss_ins_sim rtklib_pos csv tag npy drive_file"}
seeds=$root/tests/data/malformed

# clang + libFuzzer are developer tools, not part of scripts/setup.sh.
if ! command -v clang++ >/dev/null || ! dpkg-query -W -f='${Status}' libfuzzer-14-dev 2>/dev/null | grep -q "ok installed"; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends clang libfuzzer-14-dev >/dev/null
fi
cmake -S "$root" -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DSINSID_BUILD_FUZZ=ON -DBUILD_TESTING=OFF -DSINSID_BUILD_BENCH=OFF > /dev/null
cmake --build "$build" -j"$jobs" --target sinsid_fuzz

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$build/fuzz-artifacts"
fail=0
for t in $targets; do
  mkdir -p "$work/$t"
  log=$work/$t.log
  if UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
     "$build/fuzz/fuzz_$t" -max_total_time="$secs" -rss_limit_mb=2048 -max_len=65536 -timeout=10 \
       -artifact_prefix="$build/fuzz-artifacts/$t-" -print_final_stats=1 "$work/$t" "$seeds" \
       $( [ -d "$root/fuzz/corpus/$t" ] && echo "$root/fuzz/corpus/$t" ) > "$log" 2>&1; then
    runs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo "?")
    cov=$(grep -Eo 'cov: [0-9]+' "$log" | tail -1 || true)
    echo "fuzz_$t: ok, $runs runs in ${secs}s ($cov)"
  else
    echo "fuzz_$t: FAILED (artifacts in $build/fuzz-artifacts/)"
    tail -40 "$log"
    fail=1
  fi
done
exit $fail
