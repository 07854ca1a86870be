"""Film "gated": each gate's image equals the sum of the histogram bins
inside it (the same render: same seed and samples), in metres and in ns,
and the PNG series is the sRGB of each gate."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import toftracer

from test_outputs import BINARY, XRES, YRES, scene

C = 299792458.0
pytestmark = pytest.mark.skipif(not Path(BINARY).is_file(), reason="toftracer not built")
SAMPLER = 'Sampler "random" "integer pixelsamples" [16]'


def render(s: Path, out: Path):
    r = subprocess.run([BINARY, "--quiet", "--seed", "4", "--outfile", str(out), str(s)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr


def test_gates_are_sums_of_histogram_bins(tmp_path):
    h = scene(tmp_path, "h", '"histogram" "float range" [12] "float binsize" [0.05]', SAMPLER)
    render(h, tmp_path / "h.npy")
    cube = np.load(tmp_path / "h.npy").astype(np.float64)
    starts, widths = [4.0, 5.0, 5.5, 6.5], [1.0, 0.5, 1.0, 5.0]  # bins 80-99, 100-109, 110-129, 130-229
    g = scene(tmp_path, "g", '"gated" "float gatestart" [4 5 5.5 6.5] "float gatewidth" [1 0.5 1 5]', SAMPLER)
    render(g, tmp_path / "g.h5")
    f = toftracer.read(tmp_path / "g.h5")
    assert f.film == "gated" and f.data.shape == (YRES, XRES, 4)
    np.testing.assert_allclose(f.meta["gate_start"], starts)
    total = cube.sum(axis=-1)
    for i, (a, w) in enumerate(zip(starts, widths)):
        lo, hi = round(a / 0.05), round((a + w) / 0.05)
        want = cube[..., lo:hi].sum(axis=-1)
        assert want.max() > 0
        np.testing.assert_allclose(f.data[..., i], want, rtol=0, atol=1e-6 * total.max())
    # The same gates in ns (d / c): the same images.
    ns = " ".join(f"{v / C * 1e9:.12g}" for v in starts)
    wns = " ".join(f"{v / C * 1e9:.12g}" for v in widths)
    gn = scene(tmp_path, "gn", f'"gated" "string gateunit" "ns" "float gatestart" [{ns}] "float gatewidth" [{wns}]',
               SAMPLER)
    render(gn, tmp_path / "gn.exr")
    e = toftracer.read(tmp_path / "gn.exr")
    assert e.channels == ("gate.0000", "gate.0001", "gate.0002", "gate.0003")
    np.testing.assert_allclose(e.data, f.data, rtol=0, atol=1e-6 * total.max())


def test_gated_png_writes_one_image_per_gate(tmp_path):
    from PIL import Image
    g = scene(tmp_path, "g", '"gated" "float gatestart" [5 6] "float gatewidth" [1] "float scale" [20]', SAMPLER)
    render(g, tmp_path / "g.npy")
    render(g, tmp_path / "g.png")
    a = np.load(tmp_path / "g.npy").astype(np.float64)
    for i in range(2):
        im = np.asarray(Image.open(tmp_path / f"g.gate.{i:04d}.png"), dtype=np.float64)
        lin = np.clip(a[..., i] * 20, 0, 1)
        enc = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
        assert im.shape == (YRES, XRES)
        assert np.abs(im - np.round(enc * 255)).max() <= 1
    assert not (tmp_path / "g.png").exists()
