#!/usr/bin/env bash
# The main job: set up, build the toftracer binary (only it: the tests are
# built by scripts/run_tests.sh), render the corner scene's histogram at pixel
# (50, 50) and plot it to corner_histogram.png / .svg.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh toftracer
mkdir -p output
./build/toftracer --outfile output/corner.txt scenes/corner/corner.pbrt
python3 scripts/tofplot.py output/corner.txt 50 50 output/corner_histogram
echo "wrote output/corner.txt, output/corner_histogram.png and output/corner_histogram.svg"
