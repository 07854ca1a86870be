#!/usr/bin/env python3
"""Plot the time-of-flight histogram of one pixel (the original's tofplot.m).

    tofplot.py INPUT X Y OUTPUT [--jpeg]

reads INPUT (a HistogramFilm file: text ``# x y d1 L1 d2 L2 ...``, or an
.npy/.h5/.exr cube), plots pixel
(X, Y) -- radiance [W sr^-1 m^-2] against path length [m], with a second x
axis for the time of flight t = d / c in ns -- and writes OUTPUT.png and
OUTPUT.svg (OUTPUT has no extension, as in the manual; the SVG takes the place
of MATLAB's .fig). ``--jpeg`` also writes OUTPUT.jpg, which the batch tool
uses. Files are written atomically (temporary file, then rename), so a reader
never sees half a plot.

Exit codes: 0 ok; 2 bad arguments, unreadable or malformed INPUT, or pixel
not in INPUT; 3 an output could not be written.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import List, Optional, Sequence

import numpy as np

_PKG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
if os.path.isdir(os.path.join(_PKG, "toftracer")):
    sys.path.insert(0, _PKG)  # the source tree's own package before an installed one
import toftracer  # noqa: E402  (pip install -e python/, scripts/setup.sh)
from toftracer import textio as tofdata  # noqa: E402

# The drawing functions (toftracer.plotting), imported when first used: matplotlib's import
# is most of a run's 0.7 s, and a bad input is refused without it.
_PLOTTING = ("_regular_bins", "make_figure", "output_paths", "plot_histogram", "save_figure_atomic")


def __getattr__(name: str):
    if name in _PLOTTING:
        from toftracer import plotting
        return getattr(plotting, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="tofplot.py",
        description="Plot the time-of-flight histogram (radiance against path length, with a "
                    "time-of-flight axis in ns) of one pixel of a HistogramFilm output file.",
        epilog="Example: tofplot.py corner.txt 50 50 corner   (writes corner.png and corner.svg). "
               "Exit codes: 0 ok, 2 bad input or pixel missing, 3 output not writable.")
    p.add_argument("input", help="histogram file written by toftracer (Film \"histogram\")")
    p.add_argument("x", type=int, help="x coordinate of the pixel (0 = left)")
    p.add_argument("y", type=int, help="y coordinate of the pixel (0 = top)")
    p.add_argument("output", help="output path WITHOUT extension; .png and .svg are added")
    p.add_argument("--jpeg", action="store_true", help="also write OUTPUT.jpg")
    p.add_argument("--no-png", action="store_true", help="do not write OUTPUT.png")
    p.add_argument("--no-svg", action="store_true", help="do not write OUTPUT.svg")
    p.add_argument("--dpi", type=int, default=120, help="resolution of PNG/JPEG (default 120)")
    p.add_argument("--binsize", type=float, default=None,
                   help="bin size in m of an .npy input (HDF5 and EXR files record theirs)")
    return p.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    args = _parse_args(argv)
    if args.no_png and args.no_svg and not args.jpeg:
        print("tofplot: error: nothing to write (--no-png and --no-svg without --jpeg)", file=sys.stderr)
        return 2
    try:
        if args.input.lower().endswith((".npy", ".h5", ".hdf5", ".exr")):
            # A cube: the pixel's bins at their lower edges (NPY needs --binsize).
            film = toftracer.read(args.input, binsize=args.binsize) if args.input.lower().endswith(".npy") \
                else toftracer.read(args.input)
            if film.film != "histogram" or film.bin_edges is None:
                print(f"tofplot: error: '{args.input}' is not a histogram with a bin size "
                      "(an .npy file needs --binsize)", file=sys.stderr)
                return 2
            yres, xres = film.data.shape[:2]
            hists = {}
            if 0 <= args.x < xres and 0 <= args.y < yres:
                hists[(args.x, args.y)] = (film.bin_edges[:-1], np.asarray(film.data[args.y, args.x], dtype=np.float64))
        else:
            hists = tofdata.read_histograms(args.input)
    except OSError as e:
        print(f"tofplot: error: cannot read '{args.input}': {e.strerror or e}", file=sys.stderr)
        return 2
    except tofdata.TofDataError as e:
        print(f"tofplot: error: {e}", file=sys.stderr)
        return 2
    key = (args.x, args.y)
    if key not in hists:
        have = ", ".join(f"({x}, {y})" for x, y in sorted(hists)[:10])
        more = " ..." if len(hists) > 10 else ""
        print(f"tofplot: error: pixel ({args.x}, {args.y}) is not in '{args.input}' "
              f"({len(hists)} pixel(s) there: {have or 'none'}{more})", file=sys.stderr)
        return 2
    d, L = hists[key]
    title = f"{os.path.basename(args.input)} \u2014 pixel ({args.x}, {args.y})"
    from toftracer.plotting import output_paths, plot_histogram
    outputs = output_paths(args.output, jpeg=args.jpeg, png=not args.no_png, svg=not args.no_svg)
    try:
        plot_histogram(d, L, title, outputs, dpi=args.dpi)
    except OSError as e:
        print(f"tofplot: error: cannot write plot: {e}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
