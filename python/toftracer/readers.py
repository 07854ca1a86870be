"""Readers for every toftracer output: text (the original tool's formats),
NPY, HDF5 and OpenEXR. Each returns a :class:`FilmData`: a numpy array
indexed ``[y, x, ...]`` (pixel (0, 0) top left) with the film's metadata and,
for histograms, the bin edges.

Array shapes (docs/films.md, "Output formats"):

=============  =====================================  ==========================
film           ``data``                               last axes
=============  =====================================  ==========================
histogram      ``(yres, xres, nbins)``                bin i: [i, i+1) * binsize m
signal         ``(yres, xres, nfreq, nphase)``        frequency-major
groundtruth    ``(yres, xres, 4)``                    d (m), L, distance (m), depth (m)
image          ``(yres, xres, 4)``                    R, G, B, L
=============  =====================================  ==========================

HDF5 and EXR files carry their metadata (binsize, range, lambda_range, spp,
seed, scene_file, toftracer_version, frequencies, phases); NPY and text
files carry none, so pass what the scene said (``binsize=``...).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from . import textio

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["FilmData", "read", "read_npy", "read_hdf5", "read_exr", "read_text"]


@dataclass
class FilmData:
    """One output file's array and what is known about it."""

    data: np.ndarray                 #: float array, ``[y, x, ...]``
    film: str                        #: "histogram", "signal", "groundtruth", "image", ...
    meta: Dict[str, Any] = field(default_factory=dict)  #: binsize, range, spp, ...
    channels: Tuple[str, ...] = ()   #: a name per value of the last axis, where it has names
    extra: Dict[str, np.ndarray] = field(default_factory=dict)  #: further datasets / channels

    @property
    def binsize(self) -> Optional[float]:
        b = self.meta.get("binsize")
        return None if b is None else float(b)

    @property
    def bin_edges(self) -> Optional[np.ndarray]:
        """Histogram bin edges in metres (nbins + 1 values), or None without a binsize."""
        if self.film != "histogram" or self.binsize is None:
            return None
        return np.arange(self.data.shape[-1] + 1, dtype=np.float64) * self.binsize

    @property
    def bin_centers(self) -> Optional[np.ndarray]:
        e = self.bin_edges
        return None if e is None else 0.5 * (e[:-1] + e[1:])

    @property
    def times_ns(self) -> Optional[np.ndarray]:
        """Bin edges as times of flight t = d / c in ns."""
        e = self.bin_edges
        return None if e is None else e / textio.SPEED_OF_LIGHT * 1e9


def _film_from_shape(data: np.ndarray, film: Optional[str]) -> str:
    if film:
        return film
    return "signal" if data.ndim == 4 else "histogram"


def read_npy(path: PathLike, film: Optional[str] = None, binsize: Optional[float] = None,
             **meta: Any) -> FilmData:
    """An ``.npy`` output. ``film`` defaults to "histogram" for 3 axes and
    "signal" for 4 (a groundtruth or image file needs ``film=``)."""
    data = np.load(path, mmap_mode="r")
    # toftracer writes float32 arrays [y, x, ...] of 3 or 4 axes.
    if data.ndim not in (3, 4) or not np.issubdtype(data.dtype, np.floating):
        raise textio.TofDataError(
            os.fspath(path), 0, 0,
            f"not a film array: {data.dtype} with shape {tuple(data.shape)}; a film is an array of floats "
            "indexed [y, x, ...] with 3 or 4 axes")
    m = dict(meta)
    if binsize is not None:
        m["binsize"] = float(binsize)
    return FilmData(np.asarray(data), _film_from_shape(data, film), m)


def _attr(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.bytes_):
        return bytes(v).decode("utf-8", "replace")
    if isinstance(v, np.ndarray) and v.size == 1 and v.ndim <= 1:
        return v.item()
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_hdf5(path: PathLike) -> FilmData:
    """An ``.h5`` output (needs h5py): its first dataset (by the film's name)
    with the attributes as metadata; further datasets land in ``extra``."""
    import h5py

    with h5py.File(path, "r") as f:
        names = list(f.keys())
        if not names:
            raise textio.TofDataError(os.fspath(path), 0, 0, "no dataset in the file")
        meta: Dict[str, Any] = {}
        film = None
        for n in names:
            attrs = {k: _attr(v) for k, v in f[n].attrs.items()}
            if film is None and "film" in attrs:
                film = attrs["film"]
                main = n
                meta = attrs
        if film is None:
            main = names[0]
            film = main
        data = f[main][...]
        extra = {n: f[n][...] for n in names if n != main}
    channels = tuple(meta["channels"].split(",")) if isinstance(meta.get("channels"), str) else ()
    return FilmData(data, str(film), meta, channels, extra)


_BIN = re.compile(r"^t(\d+)$")
_CORR = re.compile(r"^corr\.(\d+)\.(\d+)$")


def read_exr(path: PathLike) -> FilmData:
    """An ``.exr`` output (needs the OpenEXR package). Histograms (channels
    t0000, t0001, ...) become ``(yres, xres, nbins)``; signal films (corr.f.p)
    ``(yres, xres, nfreq, nphase)``; other films stack their channels in the
    order of docs/films.md's table (groundtruth d, L, then distance, depth; image R,
    G, B, L) with every channel also in ``extra`` by name."""
    import OpenEXR

    with OpenEXR.File(os.fspath(path), separate_channels=True) as f:
        header = dict(f.header())
        chans = {k: np.asarray(v.pixels, dtype=np.float32) for k, v in f.channels().items()}
    meta = {k: _attr(v) for k, v in header.items()
            if k in ("film", "units", "scene_file", "toftracer_version", "binsize", "range", "lambda_range",
                     "spp", "seed", "frequencies", "phases", "gate_start", "gate_width")}
    for k in ("lambda_range", "frequencies", "phases", "gate_start", "gate_width"):
        if k in meta:
            meta[k] = np.asarray(meta[k], dtype=np.float64)
    film = str(meta.get("film", ""))
    bins = sorted((int(m.group(1)), k) for k in chans if (m := _BIN.match(k)))
    corr = sorted((int(m.group(1)), int(m.group(2)), k) for k in chans if (m := _CORR.match(k)))
    if bins and len(bins) == len(chans):
        names = tuple(k for _, k in bins)
        data = np.stack([chans[k] for k in names], axis=-1)
        return FilmData(data, film or "histogram", meta, names)
    if film == "signal" and corr:
        nf, nph = corr[-1][0] + 1, max(c[1] for c in corr) + 1
        data = np.zeros(chans[corr[0][2]].shape + (nf, nph), dtype=np.float32)
        for fi, pi, k in corr:
            data[..., fi, pi] = chans[k]
        return FilmData(data, film, meta, tuple(k for *_, k in corr))
    order = {"groundtruth": ["d", "L", "distance", "depth"], "image": ["R", "G", "B", "L"],
             "cwtof": ["depth", "intensity", "amplitude", "error"]}.get(film, [])

    def key(k: str):  # phase.<i>, amplitude.<i>, corr.<i>.<j>, gate.<i> in numeric order
        parts = k.split(".")
        group = {"phase": 0, "amplitude": 1, "corr": 2}.get(parts[0], 3)
        return (group, parts[0], [int(p) if p.isdigit() else 0 for p in parts[1:]])
    names = tuple([k for k in order if k in chans] + sorted((k for k in chans if k not in order), key=key))
    data = np.stack([chans[k] for k in names], axis=-1)
    return FilmData(data, film or "image", meta, names, dict(chans))


def read_text(path: PathLike, film: str = "histogram", shape: Optional[Sequence[int]] = None,
              binsize: Optional[float] = None, nbins: Optional[int] = None,
              nfreq: Optional[int] = None, nphase: Optional[int] = None, subset: bool = False) -> FilmData:
    """A text output as an array.

    ``film="histogram"``: bins at d = i * binsize become ``[y, x, i]``;
    ``binsize`` defaults to the smallest step between the distances of a
    pixel, ``nbins`` to the last bin + 1 and ``shape`` (yres, xres) to the
    largest coordinates + 1; pixels not in the file are 0 (a subrange
    sampler's film). A file that holds the first pixels of the film in
    raster order and not the rest is cut short: a :class:`TofDataError`
    unless ``subset=True``. Values must be finite numbers.
    ``film="groundtruth"``: ``[y, x, (d, L)]`` (the text has no distance
    or depth; the array formats do). ``film="signal"`` needs
    ``shape``, ``nfreq`` and ``nphase`` (the file has no header).
    """
    name = os.fspath(path)
    if film == "signal":
        if shape is None or nfreq is None or nphase is None:
            raise ValueError("read_text(film='signal') needs shape=(yres, xres), nfreq and nphase")
        data = textio.read_signal(path, int(shape[1]), int(shape[0]), int(nfreq), int(nphase))
        return FilmData(data, "signal", {})
    hists = textio.read_histograms(path)
    if shape is None:
        shape = (max((y for _, y in hists), default=-1) + 1, max((x for x, _ in hists), default=-1) + 1)
    yres, xres = int(shape[0]), int(shape[1])
    outside = [(x, y) for x, y in hists if x >= xres or y >= yres]
    if outside:
        raise textio.TofDataError(name, 0, 0, f"pixel {outside[0]} is outside the film of shape {(yres, xres)}")
    n = len(hists)
    if not subset and 0 < n < yres * xres and sorted(y * xres + x for x, y in hists) == list(range(n)):
        # The first n pixels in raster order: a whole film's text cut short
        # at the end of a pixel (a subrange sampler's film says subset=True).
        x, y = (n - 1) % xres, (n - 1) // xres
        raise textio.TofDataError(
            name, 0, 0,
            f"holds {n} of the {yres} x {xres} film's pixels, in raster order up to ({x}, {y}): the file is "
            "cut short (pass subset=True for a film whose sampler selects only these pixels)")
    if film == "groundtruth":
        data = np.zeros((yres, xres, 2))
        for (x, y), (d, L) in hists.items():
            if len(d) != 1:
                raise textio.TofDataError(name, 0, 0, f"pixel ({x}, {y}): ground truth needs one d L pair")
            data[y, x] = (d[0], L[0])
        return FilmData(data, "groundtruth", {}, ("d", "L"))
    if binsize is None:
        steps = [np.diff(d) for d, _ in hists.values() if len(d) > 1]
        steps = np.concatenate(steps) if steps else np.array([])
        steps = steps[steps > 0]
        if steps.size == 0:
            raise ValueError(f"{name}: cannot infer the bin size; pass binsize=")
        binsize = float(steps.min())
    idx = {k: np.rint(d / binsize).astype(np.int64) for k, (d, _) in hists.items()}
    if nbins is None:
        nbins = max((int(i.max()) + 1 for i in idx.values() if i.size), default=0)
    data = np.zeros((yres, xres, int(nbins)))
    for (x, y), (_, L) in hists.items():
        i = idx[(x, y)]
        keep = i < nbins
        data[y, x, i[keep]] = L[keep]
    return FilmData(data, "histogram", {"binsize": float(binsize)})


def read(path: PathLike, **kw: Any) -> FilmData:
    """Any output, by its extension: .txt, .npy, .h5/.hdf5, .exr."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".npy":
        return read_npy(path, **kw)
    if ext in (".h5", ".hdf5"):
        return read_hdf5(path)
    if ext == ".exr":
        return read_exr(path)
    if ext == ".txt":
        return read_text(path, **kw)
    raise ValueError(f"{os.fspath(path)}: unknown output extension {ext!r} (.txt, .npy, .h5, .exr)")
