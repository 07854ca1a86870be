"""Continuous-wave ToF post-processing, usable on any signal or cwtof file
and on histograms: correlation of path lengths with a modulation waveform,
amplitude and phase per frequency, depth, and multi-frequency unwrapping.

Conventions (docs/films.md "cwtof", the same as the renderer's):

* a return of radiance L at total path length d (camera -> scene -> light)
  correlates as ``L * w(2 pi f d / c + phase)``, w the waveform (``cos`` for
  "sine"; a unit triangle for "square", the correlation of two square waves);
* from the samples ``s_k`` at phases ``phase_k`` the least-squares fit
  ``s_k = o + a cos(phase_k) + b sin(phase_k)`` gives the amplitude
  ``hypot(a, b)`` and the phase ``theta = atan2(-b, a)`` in [0, 2 pi), so one
  return at d has ``theta = 2 pi f d / c`` (mod 2 pi);
* depth is half the path length (a light next to the camera):
  ``depth = theta c / (4 pi f)``, unambiguous up to ``c / (2 f)``;
* :func:`unwrap_depth` searches the wraps of the lowest frequency over the
  combined unambiguous range ``c / (2 gcd(f))`` for the depth whose wrapped
  phases best match every frequency's (least squared phase error), then
  averages the frequencies' unwrapped depths weighted by f^2.
"""
from __future__ import annotations

import math
from functools import reduce
from typing import Optional, Sequence, Tuple

import numpy as np

from .textio import SPEED_OF_LIGHT as C

__all__ = ["waveform", "correlate", "correlate_histogram", "phasor", "amplitude_phase", "wrapped_depth",
           "ambiguity_range", "unwrap_depth", "depth_map"]


def waveform(kind: str = "sine", table: Optional[Sequence[float]] = None):
    """The correlation function w(x), x in radians, period 2 pi."""
    if kind == "sine":
        return np.cos
    if kind == "square":
        def tri(x):
            t = np.mod(np.asarray(x, dtype=np.float64), 2 * np.pi)
            return 1.0 - 2.0 * np.minimum(t, 2 * np.pi - t) / np.pi
        return tri
    if kind == "file":
        tab = np.asarray(table, dtype=np.float64)
        n = tab.size

        def lookup(x):
            u = np.mod(np.asarray(x, dtype=np.float64) / (2 * np.pi), 1.0) * n
            i = np.floor(u).astype(np.int64) % n
            fr = u - np.floor(u)
            return tab[i] * (1 - fr) + tab[(i + 1) % n] * fr
        return lookup
    raise ValueError(f"unknown waveform {kind!r} (sine, square, file)")


def correlate(d: np.ndarray, L: np.ndarray, freqs: Sequence[float], phases: Sequence[float],
              wave=np.cos) -> np.ndarray:
    """``[f, p]`` = sum over the returns (d, L) of L * w(2 pi f d / c + phase_p)."""
    d = np.asarray(d, dtype=np.float64).ravel()
    L = np.asarray(L, dtype=np.float64).ravel()
    x = (2 * np.pi * np.asarray(freqs, dtype=np.float64)[:, None, None] * d[None, None, :] / C
         + np.asarray(phases, dtype=np.float64)[None, :, None])
    return (L * wave(x)).sum(axis=-1)


def correlate_histogram(hist: np.ndarray, binsize: float, freqs: Sequence[float], phases: Sequence[float],
                        wave=np.cos) -> np.ndarray:
    """A histogram cube ``[..., nbins]`` correlated at the bin centres:
    ``[..., nfreq, nphase]`` (exact to O(binsize * f / c))."""
    h = np.asarray(hist, dtype=np.float64)
    d = (np.arange(h.shape[-1]) + 0.5) * binsize
    x = 2 * np.pi * np.asarray(freqs)[:, None, None] * d[None, None, :] / C + np.asarray(phases)[None, :, None]
    return np.einsum("...b,fpb->...fp", h, wave(x))


def phasor(samples: np.ndarray, phases: Sequence[float]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares ``s = o + a cos(phase) + b sin(phase)`` over the last axis:
    returns (o, a, b). Three or more phases fit the offset too; two fit no offset."""
    s = np.asarray(samples, dtype=np.float64)
    ph = np.asarray(phases, dtype=np.float64)
    cols = [np.cos(ph), np.sin(ph)]
    if ph.size >= 3:
        cols.insert(0, np.ones_like(ph))
    A = np.stack(cols, axis=1)
    coef = np.einsum("ij,...j->...i", np.linalg.pinv(A), s)
    if ph.size >= 3:
        return coef[..., 0], coef[..., 1], coef[..., 2]
    return np.zeros(s.shape[:-1]), coef[..., 0], coef[..., 1]


def amplitude_phase(samples: np.ndarray, phases: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
    """Amplitude and phase theta in [0, 2 pi) of ``samples[..., phase]``."""
    _, a, b = phasor(samples, phases)
    return np.hypot(a, b), np.mod(np.arctan2(-b, a), 2 * np.pi)


def wrapped_depth(theta: np.ndarray, freq: float) -> np.ndarray:
    """Depth (half the path length) of phase theta at one frequency, in [0, c / 2f)."""
    return np.asarray(theta) * C / (4 * np.pi * freq)


def ambiguity_range(freqs: Sequence[float]) -> float:
    """Unambiguous depth of a set of frequencies: c / (2 gcd), gcd over whole Hz."""
    g = reduce(math.gcd, [int(round(f)) for f in freqs])
    return C / (2.0 * g)


def unwrap_depth(theta: np.ndarray, freqs: Sequence[float], max_depth: Optional[float] = None) -> np.ndarray:
    """Depth from phases ``theta[..., nfreq]`` (see the module docstring)."""
    th = np.asarray(theta, dtype=np.float64)
    f = np.asarray(freqs, dtype=np.float64)
    rng = ambiguity_range(freqs) if max_depth is None else float(max_depth)
    lam = C / (2 * f)                      # each frequency's unambiguous depth
    r = th / (2 * np.pi) * lam             # wrapped depths
    i0 = int(np.argmin(f))
    n = np.arange(int(math.ceil(rng / lam[i0] - 1e-9)))
    cand = r[..., i0, None] + n * lam[i0]  # [..., ncand]
    cost = np.zeros(cand.shape)
    for j in range(f.size):
        e = np.mod(cand - r[..., j, None] + lam[j] / 2, lam[j]) - lam[j] / 2
        cost += (e / lam[j]) ** 2
    best = np.take_along_axis(cand, np.argmin(cost, axis=-1)[..., None], axis=-1)[..., 0]
    # every frequency's estimate unwrapped next to `best`, weighted by f^2
    est = r + np.round((best[..., None] - r) / lam) * lam
    w = f ** 2
    return (est * w).sum(axis=-1) / w.sum()


def depth_map(signal: np.ndarray, freqs: Sequence[float], phases: Sequence[float]) -> dict:
    """Everything a CW-ToF camera gives from ``signal[y, x, f, p]``:
    amplitude and phase per frequency, wrapped depth per frequency and the
    unwrapped depth."""
    amp, th = amplitude_phase(signal, phases)
    wrapped = np.stack([wrapped_depth(th[..., i], fr) for i, fr in enumerate(freqs)], axis=-1)
    return {"amplitude": amp, "phase": th, "wrapped_depth": wrapped,
            "depth": unwrap_depth(th, freqs), "ambiguity_range": ambiguity_range(freqs)}
