#!/usr/bin/env python3
"""Time of one histogram plot to JPEG and SVG (python/toftracer/plotting.py), best of three:
BENCHMARKS.md, "Batches: several scenes in one process, plots". Not a test.

    python3 bench/plot_bench.py HISTOGRAM.txt X Y

e.g. a histogram of the shipped corner batch (docs/tools.md, "A batch"), pixel 50 50.
"""
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "python"))
from toftracer import plotting, textio  # noqa: E402

path, x, y = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
d, L = textio.read_histograms(path)[(x, y)]
with tempfile.TemporaryDirectory() as tmp:
    best = 1e9
    for _ in range(3):
        t0 = time.perf_counter()
        plotting.plot_histogram(d, L, "bench", {"jpg": Path(tmp) / "p.jpg", "svg": Path(tmp) / "p.svg"})
        best = min(best, time.perf_counter() - t0)
print(f"{len(d)} bins: jpg + svg {best:.3f} s")
