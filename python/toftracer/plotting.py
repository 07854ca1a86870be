"""Plots of toftracer's outputs, shared by tofplot.py, tofplot_batch.py and
tofvideo.py: one pixel's histogram (radiance against path length, time of
flight on a second axis), frames of a transient cube, atomic saving.
Matplotlib runs with the Agg backend (no display needed).
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .atomic import atomic_write  # noqa: E402
from .textio import SPEED_OF_LIGHT  # noqa: E402

__all__ = ["make_figure", "plot_histogram", "output_paths", "save_figure_atomic", "cube_frames", "frame_label"]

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
        # The step outline and the area under it as a line and a polygon
        # collection, whose data limits come from their arrays (stairs' and
        # fill's patches walk every segment in Python: 0.2 s a plot of 1500 bins).
        xs, ys = np.repeat(edges, 2), np.concatenate(([0.0], np.repeat(dense, 2), [0.0]))
        ax.fill_between(xs, ys, color="tab:blue", alpha=0.35, linewidth=0)
        ax.plot(xs, ys, color="tab:blue", linewidth=0.9)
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
    ns_per_m = 1e9 / SPEED_OF_LIGHT  # t = d / c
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
        for k, (fmt, path) in enumerate(outputs.items()):
            save_figure_atomic(fig, Path(path), fmt, dpi)
            if k == 0:
                # The layout is the same for every format: keep the one the
                # first file computed (constrained layout measures every text).
                fig.set_layout_engine("none")
    finally:
        plt.close(fig)


def save_figure_atomic(fig: "plt.Figure", path: Path, fmt: str, dpi: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs = {}
    if fmt in ("svg", "png"):
        kwargs["metadata"] = {"Date": None} if fmt == "svg" else {"Software": "toftracer tofplot"}
    if fmt in ("jpg", "jpeg"):
        kwargs["pil_kwargs"] = {"quality": 92}
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format=fmt, dpi=dpi, **kwargs)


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


def frame_label(t_index: int, binsize: float) -> str:
    """The time stamp of frame t: the bin's path length and time of flight."""
    d = t_index * binsize
    return f"{d:7.3f} m  {d / SPEED_OF_LIGHT * 1e9:7.3f} ns"


def cube_frames(cube: np.ndarray, norm: str = "global", percentile: float = 99.5,
                gamma: float = 2.2, cmap: Optional[str] = "inferno") -> np.ndarray:
    """8-bit frames ``[t, y, x, 3]`` of a transient cube ``[y, x, t]``.

    norm "global": one scale for the whole cube (its ``percentile`` of the
    nonzero values maps to 1), so brightness is comparable over time;
    "frame": each frame scaled by its own percentile (the light front stays
    visible as it dims); "log": log10 over 6 decades below the global
    maximum. Then v^(1/gamma) and the colour map (None: grey).
    """
    c = np.asarray(cube, dtype=np.float64)
    v = np.moveaxis(c, -1, 0)  # [t, y, x]
    if norm == "log":
        top = v.max() if v.size and v.max() > 0 else 1.0
        out = np.clip((np.log10(np.maximum(v, top * 1e-6)) - np.log10(top * 1e-6)) / 6.0, 0, 1)
    else:
        def scale(a):
            nz = a[a > 0]
            return float(np.percentile(nz, percentile)) if nz.size else 1.0
        if norm == "global":
            out = v / scale(v)
        elif norm == "frame":
            out = np.stack([f / scale(f) for f in v]) if v.size else v
        else:
            raise ValueError(f"unknown normalisation {norm!r} (global, frame, log)")
        out = np.clip(out, 0, 1) ** (1.0 / gamma)
    if cmap is None:
        rgb = np.repeat(out[..., None], 3, axis=-1)
    else:
        rgb = matplotlib.colormaps[cmap](out)[..., :3]
    return np.round(rgb * 255).astype(np.uint8)
