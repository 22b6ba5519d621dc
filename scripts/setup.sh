#!/usr/bin/env bash
# Idempotent set-up on Debian 12: installs the missing Debian packages, then
# configures and builds the given CMake preset (default: release).
# Usage: scripts/setup.sh [release|debug|asan]
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"

# Debian packages (see README "Dependencies" for what each is for).
pkgs=(build-essential cmake ninja-build pkg-config git
      libeigen3-dev libceres-dev libnlopt-cxx-dev libcli11-dev nlohmann-json3-dev
      libgtest-dev libgmock-dev libbenchmark-dev
      libssl-dev libxxhash-dev zlib1g-dev libopenmpi-dev openmpi-bin
      libcpp-httplib-dev libsqlite3-dev libsqlitecpp-dev
      python3 python3-jsonschema python3-numpy python3-requests python3-selenium chromium-driver
      chromium)
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Report front end (web/): uPlot from the npm registry, pinned by
# web/package-lock.json. Debian's npm only when there is no npm at all (a
# nodesource nodejs already ships one and conflicts with Debian's).
if ! command -v npm >/dev/null; then
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm >/dev/null
fi
[ -f web/node_modules/uplot/dist/uPlot.iife.min.js ] || (cd web && npm ci --no-audit --no-fund --loglevel=error >/dev/null)

cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
