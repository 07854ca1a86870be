#!/usr/bin/env python3
"""Reconstruct a Camera "nlos" capture with y-tal (docs/nlos.md).

    nlos_reconstruct.py CAPTURE.h5 -o OUT.png [--wavelength M] [--resolution M]

reads CAPTURE.h5 (toftracer's y-tal capture, tal.io.read_capture), runs
y-tal's filtered backprojection (phasor-field filter + backprojection,
tal.reconstruct.fbp, the confocal camera at t = 0) over a volume in front of
the scan grid, and writes OUT.png: the reconstruction's maximum along the
depth axis (the hidden scene seen from the wall) and the depth of that
maximum. Prints the brightest voxel's position.

Exit codes: 0 ok; 2 bad arguments or an unreadable capture; 3 OUT could not
be written.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

_PKG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
if os.path.isdir(os.path.join(_PKG, "toftracer")):
    sys.path.insert(0, _PKG)  # the source tree's own package before an installed one
from toftracer import nlos  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("capture", help="a toftracer Camera \"nlos\" capture (.h5)")
    ap.add_argument("-o", "--output", required=True, help="the PNG to write")
    ap.add_argument("--wavelength", type=float, default=None,
                    help="phasor-field wavelength in m (default: 4 scan-grid spacings)")
    ap.add_argument("--resolution", type=float, default=None,
                    help="depth step in m (default: the scan grid's spacing)")
    a = ap.parse_args(argv)
    try:
        volume, rec = nlos.reconstruct(a.capture, resolution=a.resolution, wavelength=a.wavelength)
    except (OSError, AssertionError, KeyError, ValueError) as e:
        print(f"nlos_reconstruct.py: cannot reconstruct {a.capture}: {e}", file=sys.stderr)
        return 2
    k = np.unravel_index(np.argmax(rec), rec.shape)
    peak = volume[k]
    print(f"brightest voxel at ({peak[0]:.3f}, {peak[1]:.3f}, {peak[2]:.3f}) m")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    front = rec.max(axis=2)
    depth = volume[..., 2][np.arange(rec.shape[0])[:, None], np.arange(rec.shape[1])[None, :], rec.argmax(axis=2)]
    x = volume[:, 0, 0, 0]
    y = volume[0, :, 0, 1]
    ext = [x[0], x[-1], y[0], y[-1]]
    fig, ax = plt.subplots(1, 2, figsize=(9, 4))
    im = ax[0].imshow(front.T, origin="lower", extent=ext, cmap="inferno")
    ax[0].set_title("|FBP| (max over depth)")
    fig.colorbar(im, ax=ax[0])
    mask = front < 0.25 * front.max()
    im = ax[1].imshow(np.ma.masked_array(depth, mask).T, origin="lower", extent=ext, cmap="viridis")
    ax[1].set_title("depth of the maximum (m)")
    fig.colorbar(im, ax=ax[1])
    for a_ in ax:
        a_.set_xlabel("x (m)")
        a_.set_ylabel("y (m)")
    fig.tight_layout()
    tmp = a.output + ".tmp.png"
    try:
        fig.savefig(tmp, dpi=100)
        os.replace(tmp, a.output)
    except OSError as e:
        print(f"nlos_reconstruct.py: cannot write {a.output}: {e}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
