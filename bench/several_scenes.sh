#!/usr/bin/env bash
# Six corner frames (bench/vs_mitransient.py's corner, random, each its own
# output) at SPP samples: as six processes of NEW, as one process of OLD and
# as one process of NEW, interleaved ROUNDS times; prints the wall times.
# Not a test (BENCHMARKS.md, "Batches: several scenes in one process, plots").
#
#   bench/several_scenes.sh NEW_BIN OLD_BIN [ROUNDS] [SPP]
set -euo pipefail
NEW=$(readlink -f "$1")
OLD=$(readlink -f "$2")
ROUNDS=${3:-4}
SPP=${4:-128}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d "${TMPDIR:-/tmp}/several_scenes.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
python3 "$ROOT/bench/vs_mitransient.py" --write-scenes "$WORK" > /dev/null
S=()
for i in 1 2 3 4 5 6; do
  sed "s|\"out.txt\"|\"$WORK/b$i.txt\"|" "$WORK/corner_transient.pbrt" > "$WORK/b$i.pbrt"
  S+=("$WORK/b$i.pbrt")
done
now() { date +%s.%N; }
"$NEW" --quiet --spp 8 "${S[@]}" 2> /dev/null  # kernels cached, not timed
"$OLD" --quiet --spp 8 "${S[@]}" 2> /dev/null
for r in $(seq 1 "$ROUNDS"); do
  t0=$(now)
  for s in "${S[@]}"; do "$NEW" --quiet --spp "$SPP" "$s" 2> /dev/null; done
  t1=$(now)
  "$OLD" --quiet --spp "$SPP" "${S[@]}" 2> /dev/null
  t2=$(now)
  "$NEW" --quiet --spp "$SPP" "${S[@]}" 2> /dev/null
  t3=$(now)
  printf 'six processes %.2f s | one process (old) %.2f s | one process (new) %.2f s\n' \
    "$(echo "$t1 - $t0" | bc)" "$(echo "$t2 - $t1" | bc)" "$(echo "$t3 - $t2" | bc)"
done
