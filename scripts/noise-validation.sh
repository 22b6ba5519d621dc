#!/usr/bin/env bash
# Noise analysis / static calibration validation (docs/noise.md secs. 5-6):
# builds the noise tests in a Release build folder, runs the unit tests and the
# shared-data tests (label data; they skip when ../shared/datasets is absent)
# and prints the figures the data tests log (GMWM comparison, ADIS fits,
# xsens calibration against imu_tk's printed result).
#   NOISE_BUILD_DIR (default build-noise-validation), JOBS (2),
#   SINSID_SHARED_DATASETS (default ../shared/datasets next to the checkout)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${NOISE_BUILD_DIR:-$root/build-noise-validation}
jobs=${JOBS:-2}
targets="test_noise_allan test_noise_noise_fit test_noise_static_record test_noise_multipos test_noise_noise_data"

cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DSINSID_BUILD_BENCH=OFF > /dev/null
# shellcheck disable=SC2086
cmake --build "$build" -j"$jobs" --target $targets
ctest --test-dir "$build/tests/noise" --output-on-failure -L unit
echo "--- shared-data validation (label data) ---"
"$build/tests/noise/test_noise_noise_data" | grep -vE '^\[ +(RUN|OK) +\]'
