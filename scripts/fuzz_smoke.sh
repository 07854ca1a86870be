#!/usr/bin/env bash
# Builds the libFuzzer target for the scene parser in build-fuzz/ (clang,
# ASan+UBSan) and runs it for a bounded time: scripts/fuzz_smoke.sh [seconds].
# New inputs go to a scratch folder, so the checked-in fuzz/corpus/ only seeds
# the run. Exits non-zero when the fuzzer finds a crash, leak or hang; the
# reproducer lands in build-fuzz/artifacts/.
set -euo pipefail

seconds="${1:-60}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build-fuzz"

# fuzz/ configures on its own, so this needs neither OpenCL nor OpenEXR.
cmake -S "$root/fuzz" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER="${CC:-clang}" -DCMAKE_CXX_COMPILER="${CXX:-clang++}" >/dev/null
cmake --build "$build" --target fuzz_parser -j2

scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$build/artifacts"
# Run from the scratch folder: Includes in fuzz input resolve against the
# current directory, which then holds nothing they could read.
cd "$scratch"
"$build/fuzz_parser" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
  -max_len=4096 -dict="$root/fuzz/pbrt.dict" -artifact_prefix="$build/artifacts/" \
  -print_final_stats=1 "$scratch" "$root/fuzz/corpus"
