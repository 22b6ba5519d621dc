#!/usr/bin/env bash
# Set up (dependencies, build) and run the whole test suite.
# Usage: scripts/test.sh [release|asan] [extra ctest arguments, e.g. -L unit]
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
shift || true
bash scripts/setup.sh "$preset"
ctest --preset "$preset" "$@"
