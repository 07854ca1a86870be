"""Tests of host/tools/exrtotiff: EXRs with known values in, TIFF pixel values checked.

The EXRs are written by tests/python/exrio.py (an independent writer) and the
TIFFs are read both with exrio.read_tiff and with Pillow. The tool is found via
$TOF_EXRTOTIFF (set by ctest), else PATH; without it the tests skip.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from exrio import read_tiff, write_exr


@pytest.fixture(scope="module")
def tool() -> str:
    p = os.environ.get("TOF_EXRTOTIFF") or shutil.which("exrtotiff")
    if not p or not os.access(p, os.X_OK):
        pytest.skip("exrtotiff not built (set TOF_EXRTOTIFF)")
    return p


def run(tool: str, *args) -> subprocess.CompletedProcess:
    return subprocess.run([tool, *map(str, args)], capture_output=True, text=True, timeout=60)


def srgb(v: np.ndarray) -> np.ndarray:
    v = np.clip(v.astype(np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


def expected(rgb: np.ndarray, exposure: float = 0.0, gamma: float = 0.0, bits: int = 8) -> np.ndarray:
    v = rgb.astype(np.float64)
    v = np.where(np.isnan(v), 0.0, v) * 2.0 ** exposure
    v = np.clip(v, 0.0, 1.0)
    enc = np.power(v, 1.0 / gamma) if gamma else srgb(v)
    return np.floor(enc * (2 ** bits - 1) + 0.5).astype(np.int64)


def pattern(h: int = 5, w: int = 7, dtype=np.float32) -> np.ndarray:
    """Known values: a ramp over [0, 1.2] with special values in the corners."""
    rng = np.random.default_rng(7)
    rgb = rng.uniform(0.0, 1.2, size=(h, w, 3))
    special = [(0.0, 0.5, 1.0),
               (0.0031308, 0.18, 0.001),   # the sRGB curve's knee, middle grey
               (-0.5, np.nan, np.inf),     # -> 0, 0, max
               (2.0, 1e-8, 0.75)]
    for i, v in enumerate(special[:w]):
        rgb[0, i] = v
    return rgb.astype(dtype)


def exr_from(path: Path, rgb: np.ndarray, alpha: bool = False, origin=(0, 0)) -> None:
    ch = {"R": rgb[..., 0], "G": rgb[..., 1], "B": rgb[..., 2]}
    if alpha:
        ch["A"] = np.full(rgb.shape[:2], 0.25, dtype=rgb.dtype)
    write_exr(path, ch, origin)


def test_default_srgb_8bit(tool: str, tmp_path: Path) -> None:
    rgb = pattern()
    exr_from(tmp_path / "in.exr", rgb)
    r = run(tool, tmp_path / "in.exr", tmp_path / "out.tiff")
    assert r.returncode == 0, r.stderr
    got, tags = read_tiff(tmp_path / "out.tiff")
    assert got.shape == (5, 7, 3)
    assert tags[258] == (8, 8, 8) and tags[262] == (2,)  # 8-bit, photometric RGB
    want = expected(rgb)
    np.testing.assert_array_equal(got, want)
    assert tuple(got[0, 0]) == (0, 188, 255)   # sRGB(0.5) = 0.7354 -> 188
    assert tuple(got[0, 2]) == (0, 0, 255)
    with Image.open(tmp_path / "out.tiff") as im:
        assert im.mode == "RGB" and im.size == (7, 5)
        np.testing.assert_array_equal(np.asarray(im), want)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.exr", "out.tiff"]


def test_half_rgba_exposure(tool: str, tmp_path: Path) -> None:
    rgb = pattern(3, 4, np.float16)
    exr_from(tmp_path / "in.exr", rgb, alpha=True)
    r = run(tool, "--exposure", "-1.5", tmp_path / "in.exr", tmp_path / "out.tif")
    assert r.returncode == 0, r.stderr
    got, tags = read_tiff(tmp_path / "out.tif")
    assert tags[277] == (3,)  # alpha dropped
    np.testing.assert_array_equal(got, expected(rgb, exposure=-1.5))


def test_gamma_16bit_and_data_window(tool: str, tmp_path: Path) -> None:
    rgb = pattern(4, 6)
    exr_from(tmp_path / "in.exr", rgb, origin=(10, -3))
    r = run(tool, "--16bit", "--gamma", "2.2", "-e", "1", tmp_path / "in.exr", tmp_path / "o.tiff")
    assert r.returncode == 0, r.stderr
    got, tags = read_tiff(tmp_path / "o.tiff")
    assert tags[258] == (16, 16, 16) and got.shape == (4, 6, 3)
    np.testing.assert_array_equal(got, expected(rgb, exposure=1.0, gamma=2.2, bits=16))
    assert got.max() == 65535


def test_zip_compressed_exr(tool: str, tmp_path: Path) -> None:
    rgb = pattern(16, 20)
    rgb[8:] = 0.25  # compressible rows
    write_exr(tmp_path / "z.exr", {"R": rgb[..., 0], "G": rgb[..., 1], "B": rgb[..., 2]},
              zip_compress=True)
    r = run(tool, tmp_path / "z.exr", tmp_path / "z.tiff")
    assert r.returncode == 0, r.stderr
    got, _ = read_tiff(tmp_path / "z.tiff")
    np.testing.assert_array_equal(got, expected(rgb))


def test_luminance_only_exr(tool: str, tmp_path: Path) -> None:
    y = np.array([[0.0, 0.25], [1.0, 0.04]], dtype=np.float32)
    write_exr(tmp_path / "y.exr", {"Y": y})
    r = run(tool, tmp_path / "y.exr", tmp_path / "y.tiff")
    assert r.returncode == 0, r.stderr
    got, _ = read_tiff(tmp_path / "y.tiff")
    for c in range(3):
        np.testing.assert_array_equal(got[..., c], expected(y[..., None].repeat(3, -1))[..., 0])


def test_overwrites_existing_output(tool: str, tmp_path: Path) -> None:
    exr_from(tmp_path / "in.exr", pattern(2, 2))
    (tmp_path / "out.tiff").write_bytes(b"old")
    assert run(tool, tmp_path / "in.exr", tmp_path / "out.tiff").returncode == 0
    assert (tmp_path / "out.tiff").read_bytes()[:4] in (b"II*\0", b"MM\0*")


@pytest.mark.parametrize("case", ["missing", "garbage", "truncated", "args", "gamma", "both"])
def test_bad_input_exit_2(tool: str, tmp_path: Path, case: str) -> None:
    src, out = tmp_path / "in.exr", tmp_path / "out.tiff"
    exr_from(src, pattern(3, 3))
    extra: list = []
    if case == "missing":
        src = tmp_path / "nope.exr"
    elif case == "garbage":
        src.write_bytes(b"this is not an EXR file at all" * 10)
    elif case == "truncated":
        src.write_bytes(src.read_bytes()[:-40])
    elif case == "gamma":
        extra = ["--gamma", "0"]
    elif case == "both":
        extra = ["--gamma", "2", "--srgb"]
    argv = [*extra, src, out] if case != "args" else [src]
    r = run(tool, *argv)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.strip()
    if case in ("missing", "garbage", "truncated"):
        assert "exrtotiff: error:" in r.stderr and str(src) in r.stderr
    assert not out.exists()
    assert not list(tmp_path.glob("out.tiff.tmp*"))


def test_unwritable_output(tool: str, tmp_path: Path) -> None:
    exr_from(tmp_path / "in.exr", pattern(2, 2))
    r = run(tool, tmp_path / "in.exr", tmp_path / "no" / "dir" / "o.tiff")
    assert r.returncode == 3 and "cannot create" in r.stderr


def test_help(tool: str) -> None:
    r = run(tool, "--help")
    assert r.returncode == 0
    for s in ("--exposure", "--gamma", "--srgb", "--16bit", "sRGB"):
        assert s in r.stdout
