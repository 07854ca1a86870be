#!/usr/bin/env bash
# Byte-identity check between two toftracer binaries (a refactor must not
# change a single output byte): renders a fixed-seed set of small scenes with
# REF_BIN and NEW_BIN and `cmp`s every output. Extra arguments go to NEW_BIN
# only (e.g. --device all, to compare a multi-device render with one device;
# --schedule fused, to compare the scalar kernels when one binary renders the
# corner scenes in lanes, which match the scalar kernels only to rounding).
#
#   scripts/compare_renders.sh REF_BIN NEW_BIN [NEW_ARGS...]
#
# The set: corner histogram (one tile, small tiles by --memory-budget, one
# sample per batch by --batch-paths), Cornell image, tofbipath histogram and
# image, signal, groundtruth, cwtof, gated, raw histograms (tofpath and
# tofbipath), --color rgb image, a textured and alpha-cut scene. Each render
# takes seconds. Exit 0 when every output is identical, 1 otherwise.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 REF_BIN NEW_BIN [NEW_ARGS...]" >&2
  exit 2
fi
REF=$(readlink -f "$1")
NEW=$(readlink -f "$2")
shift 2
NEW_ARGS=("$@")
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d "${TMPDIR:-/tmp}/compare_renders.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
GEOM="$ROOT/scenes/corner/geometry/room_geometry.pbrt"

# corner_scene NAME FILM INTEGRATOR SAMPLER [RES]
corner_scene() {
  local res=${5:-16}
  cat >"$WORK/$1.pbrt" <<EOF
LookAt 2 2 2  0 0.5 1  0 0 1
Camera "perspective" "float fov" [60]
Film $2 "integer xresolution" [$res] "integer yresolution" [$res]
SurfaceIntegrator $3
Sampler $4
WorldBegin
LightSource "point" "point from" [2 2 2] "spectrum I" [620 0 630 10 640 0]
Material "matte" "spectrum Kd" [400 0.8 1000 0.8]
Include "$GEOM"
WorldEnd
EOF
}

HIST='"histogram" "float range" [12] "float binsize" [0.05]'
RAW='"histogram" "float range" [12] "float binsize" [0]'
PATH3='"tofpath" "integer maxdepth" [3]'
BDPT3='"tofbipath" "integer maxdepth" [3]'
RND16='"random" "integer pixelsamples" [16]'
corner_scene corner_hist "$HIST" "$PATH3" "$RND16" 24
corner_scene bdpt_hist "$HIST" "$BDPT3" '"random" "integer pixelsamples" [8]' 12
corner_scene signal '"signal" "float frequencies" [20e6 80e6] "float phases" [0 1.5707963]' "$PATH3" "$RND16"
corner_scene groundtruth '"groundtruth"' '"tofdirect"' "$RND16"
corner_scene cwtof '"cwtof" "float frequencies" [20e6 100e6]' "$PATH3" "$RND16"
corner_scene gated '"gated" "float gatestart" [4 5 6] "float gatewidth" [1 1 4]' "$PATH3" "$RND16"
corner_scene raw "$RAW" "$PATH3" '"random" "integer pixelsamples" [4]' 8
corner_scene bdpt_raw "$RAW" "$BDPT3" '"random" "integer pixelsamples" [4]' 8

# The Cornell box, small: 48 x 48, 8 samples (tofpath: "path"; tofbipath).
sed -e 's/"integer xresolution" \[256\] "integer yresolution" \[256\]/"integer xresolution" [48] "integer yresolution" [48]/' \
    -e 's/"integer pixelsamples" \[64\]/"integer pixelsamples" [8]/' \
    "$ROOT/scenes/cornellbox/cornellbox.pbrt" >"$WORK/cornell.pbrt"
sed -e 's/SurfaceIntegrator "path" "integer maxdepth" \[8\]/SurfaceIntegrator "tofbipath" "integer maxdepth" [4]/' \
    "$WORK/cornell.pbrt" >"$WORK/cornell_bdpt.pbrt"
grep -q 'xresolution" \[48\]' "$WORK/cornell.pbrt" && grep -q tofbipath "$WORK/cornell_bdpt.pbrt" || {
  echo "compare_renders.sh: the Cornell box scene changed; update the sed lines" >&2
  exit 2
}

# Textures (checkerboard through a mix, bilerp) and an alpha cut-out, pbrt-v2.
cat >"$WORK/textured.pbrt" <<'EOF'
LookAt 0 0 3  0 0 0  0 1 0
Camera "perspective" "float fov" [50]
Film "image" "integer xresolution" [32] "integer yresolution" [32]
Sampler "random" "integer pixelsamples" [8]
SurfaceIntegrator "path" "integer maxdepth" [3]
WorldBegin
LightSource "point" "point from" [0.5 0.5 2] "spectrum I" [400 6 1000 6]
Texture "c" "float" "checkerboard" "float uscale" [4] "float vscale" [4] "float tex1" [0.1] "float tex2" [0.9]
Texture "k" "spectrum" "mix" "rgb tex1" [0.8 0.2 0.1] "rgb tex2" [0.1 0.3 0.9] "texture amount" "c"
Texture "b" "float" "bilerp" "float v00" [0] "float v01" [1] "float v10" [1] "float v11" [0]
Texture "a" "float" "checkerboard" "float uscale" [3] "float vscale" [3] "float tex1" [1] "float tex2" [0]
AttributeBegin
  Material "matte" "texture Kd" "k"
  Shape "trianglemesh" "point P" [-1 -1 0  1 -1 0  1 1 0  -1 1 0] "float uv" [0 0 1 0 1 1 0 1]
    "integer indices" [0 1 2 0 2 3]
AttributeEnd
AttributeBegin
  Material "plastic" "texture Kd" "k" "texture roughness" "b"
  Shape "trianglemesh" "point P" [-0.5 -0.5 0.5  0.5 -0.5 0.5  0.5 0.5 0.5  -0.5 0.5 0.5]
    "float uv" [0 0 1 0 1 1 0 1] "integer indices" [0 1 2 0 2 3] "texture alpha" "a"
AttributeEnd
WorldEnd
EOF

fails=0
count=0
# run NAME SCENE OUT_EXT [ARGS...]: renders with both binaries and compares.
run() {
  local name=$1 scene=$2 ext=$3
  shift 3
  local a="$WORK/$name.ref.$ext" b="$WORK/$name.new.$ext" t0 t1 t2
  t0=$(date +%s.%N)
  "$REF" --quiet --seed 11 "$@" --outfile "$a" "$WORK/$scene.pbrt" >"$WORK/$name.ref.log" 2>&1 ||
    { echo "FAIL $name: the reference binary exited $? ($(tail -1 "$WORK/$name.ref.log"))"; fails=$((fails + 1)); return; }
  t1=$(date +%s.%N)
  "$NEW" --quiet --seed 11 "$@" "${NEW_ARGS[@]}" --outfile "$b" "$WORK/$scene.pbrt" >"$WORK/$name.new.log" 2>&1 ||
    { echo "FAIL $name: the new binary exited $? ($(tail -1 "$WORK/$name.new.log"))"; fails=$((fails + 1)); return; }
  t2=$(date +%s.%N)
  count=$((count + 1))
  if cmp -s "$a" "$b"; then
    printf 'same %-22s %9d bytes  (%.1f s / %.1f s)\n' "$name" "$(stat -c %s "$a")" \
      "$(echo "$t1 - $t0" | bc)" "$(echo "$t2 - $t1" | bc)"
  else
    echo "DIFF $name: $(cmp "$a" "$b" 2>&1 | head -1)"
    fails=$((fails + 1))
  fi
}

run corner_hist_1tile      corner_hist  txt
run corner_hist_tiles      corner_hist  txt --memory-budget 0.05
run corner_hist_batches    corner_hist  npy --batch-paths 100
# 0.8 MiB: the EXR writer's buffers (776 KiB: OpenEXR's 16-row block) and tiles of 2 pixels.
run corner_hist_exr        corner_hist  exr --memory-budget 0.8
run cornell_image          cornell      exr
run bdpt_hist              bdpt_hist    txt
run bdpt_hist_tiles        bdpt_hist    npy --memory-budget 0.02
run bdpt_image             cornell_bdpt exr
run signal                 signal       txt --memory-budget 0.002
run groundtruth            groundtruth  txt --memory-budget 0.002
run cwtof                  cwtof        exr
run gated                  gated        npy --memory-budget 0.002
run raw_tofpath            raw          txt --batch-paths 64
run raw_tofbipath          bdpt_raw     txt
run rgb_image              cornell      exr --color rgb
run textured_image         textured     exr
run textured_band_layout   textured     exr --layout band

echo "compare_renders.sh: $count renders compared, $fails failed"
[ "$fails" -eq 0 ]
