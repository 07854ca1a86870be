#!/usr/bin/env bash
# Sets up and builds (scripts/setup.sh), then runs every test with ctest and a
# bounded fuzzing run of the scene parser.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export POCL_CACHE_DIR="$PWD/build/pocl-cache" TOF_CACHE_DIR="$PWD/build/kernel-cache"
ctest --test-dir build --output-on-failure -j2 --timeout 900
if [ -x scripts/fuzz_smoke.sh ] || [ -f scripts/fuzz_smoke.sh ]; then
  bash scripts/fuzz_smoke.sh "${TOF_FUZZ_SECONDS:-60}"
fi
