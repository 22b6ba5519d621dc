#!/usr/bin/env bash
# Build the demo drive (datasets/demo/scenario.json) into datasets/cache/ if it
# is absent, and check its SHA-256 against datasets/demo/demo.sha256.
#   scripts/demo-drive.sh [SINSID_BINARY]      (default: build/tools/sinsid)
# Environment: SINSID_DEMO_FORCE=1 regenerates even if the drive exists;
#              SINSID_DEMO_UPDATE_SHA=1 writes the new hash (only when the
#              generator or the scenario changed on purpose).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
sinsid="${1:-build/tools/sinsid}"
drive="datasets/cache/demo.sdrv"
truth="datasets/cache/demo.truth"
scenario="datasets/demo/scenario.json"   # relative path: recorded in the drive metadata
sha_file="datasets/demo/demo.sha256"

mkdir -p datasets/cache
if [[ ! -f "$drive" || ! -f "$truth" || "${SINSID_DEMO_FORCE:-0}" == 1 ]]; then
  [[ -x "$sinsid" ]] || { echo "demo-drive: $sinsid not found (build the 'sinsid' target first)" >&2; exit 1; }
  start=$(date +%s%N)
  "$sinsid" simulate "$scenario" -o "$drive" --truth "$truth" --force
  end=$(date +%s%N)
  printf 'demo-drive: generated %s in %d ms\n' "$drive" "$(( (end - start) / 1000000 ))"
fi

actual="$(sha256sum "$drive" | cut -d' ' -f1)"
if [[ "${SINSID_DEMO_UPDATE_SHA:-0}" == 1 ]]; then
  echo "$actual  demo.sdrv" > "$sha_file"
  echo "demo-drive: wrote $sha_file"
  exit 0
fi
if [[ ! -s "$sha_file" ]]; then
  echo "demo-drive: $sha_file missing; run with SINSID_DEMO_UPDATE_SHA=1 to record $actual" >&2
  exit 1
fi
expected="$(cut -d' ' -f1 "$sha_file")"
if [[ "$actual" != "$expected" ]]; then
  echo "demo-drive: SHA-256 mismatch for $drive: $actual, expected $expected" >&2
  echo "  (regenerate with SINSID_DEMO_FORCE=1; if the generator changed on purpose, SINSID_DEMO_UPDATE_SHA=1)" >&2
  exit 1
fi
echo "demo-drive: $drive OK ($actual)"
