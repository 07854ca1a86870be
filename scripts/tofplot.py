#!/usr/bin/env python3
"""Plot the time-of-flight histogram of one pixel (the original's tofplot.m).

    tofplot.py INPUT X Y OUTPUT [--jpeg]

reads INPUT (a HistogramFilm file, ``# x y d1 L1 d2 L2 ...``), plots pixel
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
import tempfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import matplotlib  # noqa: E402

matplotlib.use("Agg")  # never open a window; works without a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import tofdata  # noqa: E402

RADIANCE_LABEL = r"radiance (W$\cdot$sr$^{-1}\cdot$m$^{-2}$)"
# Dense histograms longer than this are drawn as sample lines instead.
_MAX_DENSE_BINS = 2_000_000


def _regular_bins(d: np.ndarray) -> Optional[Tuple[float, np.ndarray]]:
    """(bin width, bin index per sample) if d lies on a regular grid, else None.

    HistogramFilm output is a regular grid of bin lower edges, with gaps where
    'minimumL' dropped bins; binsize 0 gives raw, irregular samples.
    """
    if d.size < 2:
        return None
    steps = np.diff(d)
    if np.any(steps <= 0):
        return None
    # Each step is a whole number of bins; count them step by step (robust to
    # the 1e-6 rounding of %f output), then fit the width over the whole range.
    approx = float(steps.min())
    counts = np.rint(steps / approx)
    idx = np.concatenate(([0.0], np.cumsum(counts)))
    width = float((d[-1] - d[0]) / idx[-1])
    if not np.allclose(d[0] + idx * width, d, rtol=0, atol=0.1 * width):
        return None
    if idx[-1] + 1 > _MAX_DENSE_BINS:
        return None
    return width, idx.astype(np.int64)


def make_figure(distances: np.ndarray, radiances: np.ndarray, title: str) -> "plt.Figure":
    """Draws one histogram: radiance against path length, time of flight on top.

    Regular bins (HistogramFilm output, gaps from 'minimumL' filled with 0)
    are drawn as a filled step plot; irregular raw samples (binsize 0) as
    vertical lines. The caller closes the figure.
    """
    d = np.asarray(distances, dtype=np.float64)
    L = np.asarray(radiances, dtype=np.float64)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    grid = _regular_bins(d)
    if grid is not None:
        width, idx = grid
        dense = np.zeros(int(idx[-1]) + 1)
        dense[idx] = L
        edges = d[0] + width * np.arange(dense.size + 1)
        ax.stairs(dense, edges, fill=True, color="tab:blue", alpha=0.35, linewidth=0)
        ax.stairs(dense, edges, color="tab:blue", linewidth=0.9)
    elif d.size:
        ax.vlines(d, 0, L, color="tab:blue", linewidth=0.9)
        ax.plot(d, L, ".", color="tab:blue", markersize=2)
    else:
        ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center", va="center")
    ax.set_xlabel("path length (m)")
    ax.set_ylabel(RADIANCE_LABEL)
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ns_per_m = 1e9 / tofdata.SPEED_OF_LIGHT  # t = d / c
    top = ax.secondary_xaxis("top", functions=(lambda m: m * ns_per_m, lambda t: t / ns_per_m))
    top.set_xlabel("time of flight (ns)")
    return fig


def plot_histogram(distances: np.ndarray, radiances: np.ndarray, title: str,
                   outputs: Dict[str, Path], dpi: int = 120) -> None:
    """Draws one histogram (see :func:`make_figure`) and writes it once per
    {format: path} in ``outputs``; formats are matplotlib's ("png", "svg",
    "jpg"). Each file is written to a temporary name in its directory and
    renamed into place.
    """
    fig = make_figure(distances, radiances, title)
    try:
        for fmt, path in outputs.items():
            _save_atomic(fig, Path(path), fmt, dpi)
    finally:
        plt.close(fig)


def _file_mode() -> int:
    """Permissions a plainly created file would get (mkstemp uses 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _save_atomic(fig: "plt.Figure", path: Path, fmt: str, dpi: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            kwargs = {}
            if fmt in ("svg", "png"):
                kwargs["metadata"] = {"Date": None} if fmt == "svg" else {"Software": "toftracer tofplot"}
            if fmt in ("jpg", "jpeg"):
                kwargs["pil_kwargs"] = {"quality": 92}
            fig.savefig(f, format=fmt, dpi=dpi, **kwargs)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def output_paths(output: str, jpeg: bool = False, png: bool = True, svg: bool = True) -> Dict[str, Path]:
    """OUTPUT (no extension) -> {format: OUTPUT.ext} for the requested formats."""
    out: Dict[str, Path] = {}
    if png:
        out["png"] = Path(output + ".png")
    if svg:
        out["svg"] = Path(output + ".svg")
    if jpeg:
        out["jpg"] = Path(output + ".jpg")
    return out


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
    return p.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    args = _parse_args(argv)
    outputs = output_paths(args.output, jpeg=args.jpeg, png=not args.no_png, svg=not args.no_svg)
    if not outputs:
        print("tofplot: error: nothing to write (--no-png and --no-svg without --jpeg)", file=sys.stderr)
        return 2
    try:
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
    try:
        plot_histogram(d, L, title, outputs, dpi=args.dpi)
    except OSError as e:
        print(f"tofplot: error: cannot write plot: {e}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
