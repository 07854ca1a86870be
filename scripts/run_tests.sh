#!/usr/bin/env bash
# scripts/run_tests.sh [--fast]
#
# Sets up and builds (scripts/setup.sh), then
#   default: a bounded fuzzing run of the scene parser (TOF_FUZZ_SECONDS,
#            default 30, alongside the sanitizer build), the unit tests built
#            with AddressSanitizer and UndefinedBehaviorSanitizer
#            (build-sanitize/, TOF_SANITIZE), and every test with ctest
#            (labels unit, render, slow); docs/testing.md says what each
#            part runs and costs;
#   --fast:  builds the unit tests only and runs `ctest -L unit` (seconds).
# .ci/run calls it without options.
set -euo pipefail
cd "$(dirname "$0")/.."
fast=0
for a in "$@"; do
  case "$a" in
    --fast) fast=1 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "run_tests.sh: unknown option $a (use --fast)" >&2; exit 2 ;;
  esac
done
jobs="$(nproc)"
# Cold kernel builds: the suite keeps PoCL builds in PoCL's cache only (README "Kernel cache").
export POCL_CACHE_DIR="$PWD/build/pocl-cache" TOF_CACHE_DIR="$PWD/build/kernel-cache" TOF_KERNEL_CACHE_MODE=source

# The targets of the tests with a given label (and without label $3), from
# ctest's own listing.
label_targets() {
  ctest --test-dir "$1" -N -L "$2" ${3:+-LE "$3"} | sed -n 's/^ *Test *#[0-9]*: \([a-z0-9_]*_test\)$/\1/p'
}

if [ "$fast" = 1 ]; then
  bash scripts/setup.sh toftracer
  mapfile -t unit < <(label_targets build unit)
  targets=()
  for t in "${unit[@]}"; do targets+=(--target "$t"); done
  cmake --build build -j"$jobs" "${targets[@]}"
  ctest --test-dir build --output-on-failure -j"$jobs" -L unit
  exit 0
fi

bash scripts/setup.sh
# The fuzzer is one process that runs for a fixed time: it runs in the
# background while the sanitizer build below keeps the other core busy, and
# is waited for before ctest (docs/testing.md: why 30 s).
bash scripts/fuzz_smoke.sh "${TOF_FUZZ_SECONDS:-30}" > build/fuzz_smoke.log 2>&1 &
fuzz_pid=$!
trap 'kill "$fuzz_pid" 2>/dev/null || true' EXIT  # a failed build below: the fuzzer ends within its time anyway

# The unit tests under ASan + UBSan (the ones that run OpenCL kernels
# in-process are left out: PoCL's LLVM and its thread pool are not built with
# the sanitizers and report their own allocations).
san="${TOF_SANITIZE:-address,undefined}"
# ccache keys paths relative to the checkout, so clones in other folders share its cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
# Unity batches for toflib (CMakeLists.txt: which files are compiled alone);
# only the unit tests' targets are built: not the binary, which they do not run.
cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=Debug -DTOF_SANITIZE="$san" -DCMAKE_UNITY_BUILD=ON "${launcher[@]}" >/dev/null
mapfile -t unit < <(label_targets build-sanitize unit opencl)  # only those that run below
targets=()
for t in "${unit[@]}"; do targets+=(--target "$t"); done
cmake --build build-sanitize -j"$jobs" "${targets[@]}"
ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}" UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1}" \
  ctest --test-dir build-sanitize --output-on-failure -j"$jobs" -L unit -LE opencl

fuzz_rc=0
wait "$fuzz_pid" || fuzz_rc=$?
trap - EXIT  # the pid is free now
if [ "$fuzz_rc" != 0 ]; then
  tail -40 build/fuzz_smoke.log
  echo "fuzz smoke run failed (log: build/fuzz_smoke.log)"
  exit 1
fi
tail -3 build/fuzz_smoke.log

# One slot more than the cores: slurm_tests, started first, mostly waits for its daemons.
ctest --test-dir build --output-on-failure -j"$((jobs + 1))" --timeout 900
