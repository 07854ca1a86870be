#!/usr/bin/env bash
# Sets up and builds (scripts/setup.sh), runs a bounded fuzzing run of the
# scene parser (TOF_FUZZ_SECONDS, default 60), then every test with ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export POCL_CACHE_DIR="$PWD/build/pocl-cache" TOF_CACHE_DIR="$PWD/build/kernel-cache"
bash scripts/fuzz_smoke.sh "${TOF_FUZZ_SECONDS:-60}" > build/fuzz_smoke.log 2>&1 || {
  tail -40 build/fuzz_smoke.log
  echo "fuzz smoke run failed (log: build/fuzz_smoke.log)"
  exit 1
}
tail -3 build/fuzz_smoke.log
ctest --test-dir build --output-on-failure -j2 --timeout 900
