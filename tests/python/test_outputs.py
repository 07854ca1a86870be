"""Output formats by extension (.txt, .npy, .h5, .exr, .png): every format of
a film holds the same numbers as its text output, read back with independent
readers (numpy, h5py, OpenImageIO, OpenEXR), and the toftracer package reads
them all the same. Small corner renders (12 x 9 pixels, 16 samples): the
comparisons are between files of one deterministic render, so they are exact
up to float32 rounding whatever the noise."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import toftracer
from toftracer import cwtof

from conftest import SOURCE_DIR

BINARY = os.environ.get("TOF_BINARY") or str(SOURCE_DIR / "build" / "toftracer")
EXRTOTIFF = os.environ.get("TOF_EXRTOTIFF") or str(SOURCE_DIR / "build" / "exrtotiff")
GEOMETRY = SOURCE_DIR / "scenes" / "corner" / "geometry" / "room_geometry.pbrt"
XRES, YRES = 12, 9

pytestmark = pytest.mark.skipif(not Path(BINARY).is_file(), reason="toftracer not built")


def scene(tmp: Path, name: str, film: str, sampler: str = 'Sampler "random" "integer pixelsamples" [16]',
          integrator: str = 'SurfaceIntegrator "tofpath" "integer maxdepth" [3]', renderer: str = "") -> Path:
    p = tmp / f"{name}.pbrt"
    p.write_text(f"""LookAt 2 2 2  0 0.5 1  0 0 1
Camera "perspective" "float fov" [60]
{renderer}
Film {film} "integer xresolution" [{XRES}] "integer yresolution" [{YRES}]
{integrator}
{sampler}
WorldBegin
LightSource "point" "point from" [2 2 2] "spectrum I" [400 5 1000 5]
Material "matte" "spectrum Kd" [400 0.8 1000 0.8]
Include "{GEOMETRY}"
WorldEnd
""")
    return p


def render(scene_path: Path, out: Path, *extra: str, expect: int = 0) -> subprocess.CompletedProcess:
    r = subprocess.run([BINARY, "--quiet", "--seed", "7", *extra, "--outfile", str(out), str(scene_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == expect, r.stderr
    return r


HIST = '"histogram" "float range" [12] "float binsize" [0.05]'
SUBRANGE = ('Sampler "subrange" "integer pixelsamples" [16] '
            '"integer xcoordinates" [2 5 11 0] "integer ycoordinates" [3 6 8 0]')


@pytest.fixture(scope="module")
def hist(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hist")
    s = scene(tmp, "h", HIST, SUBRANGE)
    for ext in ("txt", "npy", "h5", "exr"):
        render(s, tmp / f"h.{ext}")
    return tmp, s


def test_histogram_npy_matches_text_and_is_streamed_header_first(hist):
    tmp, s = hist
    a = np.load(tmp / "h.npy")
    assert a.dtype == np.float32 and a.shape == (YRES, XRES, 240)  # 12 m / 5 cm
    ref = toftracer.read_text(tmp / "h.txt", shape=(YRES, XRES), binsize=0.05, nbins=240).data
    np.testing.assert_allclose(a, ref, rtol=2e-7, atol=0)
    sampled = {(3, 2), (6, 5), (8, 11), (0, 0)}
    for y in range(YRES):
        for x in range(XRES):
            if (y, x) not in sampled:
                assert not a[y, x].any()  # unsampled pixels are 0
    assert a[6, 5].sum() > 0
    # The header is numpy's version 1.0, padded to 64 bytes, then the data.
    with open(tmp / "h.npy", "rb") as f:
        assert np.lib.format.read_magic(f) == (1, 0)
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        assert (shape, fortran, dtype) == ((YRES, XRES, 240), False, np.dtype("<f4"))
        assert f.tell() % 64 == 0
        assert os.path.getsize(tmp / "h.npy") == f.tell() + a.size * 4


def test_histogram_tiles_write_the_same_file_as_one_tile(hist, tmp_path):
    tmp, s = hist
    r = subprocess.run([BINARY, "--seed", "7", "--memory-budget", "0.02", "--outfile", str(tmp_path / "t.npy"),
                        str(s)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # 20 KiB budget: one pixel of 241 exact accumulators (240 bins and the energy past the range,
    # 16 bytes each on the device and in three host tiles: 15 KiB) per tile, one tile per sampled pixel,
    # besides the .npy writer's 4.7 KiB (a pixel's values, zeros and floats).
    assert "4 tiles" in r.stderr
    assert (tmp_path / "t.npy").read_bytes() == (tmp / "h.npy").read_bytes()
    # HDF5 holds rows and chunks (48.8 KiB here): 70 KiB leaves one pixel a tile.
    render(s, tmp_path / "t.h5", "--memory-budget", "0.07")
    import h5py
    with h5py.File(tmp_path / "t.h5") as f, h5py.File(tmp / "h.h5") as g:
        assert np.array_equal(f["histogram"][...], g["histogram"][...])


def test_histogram_hdf5_round_trip_with_h5py(hist):
    import h5py
    tmp, s = hist
    a = np.load(tmp / "h.npy")
    with h5py.File(tmp / "h.h5", "r") as f:
        d = f["histogram"]
        assert d.dtype == np.float32 and d.shape == a.shape
        assert d.chunks is not None and d.compression == "gzip" and d.compression_opts == 1 and d.shuffle
        assert np.array_equal(d[...], a)
        at = d.attrs
        assert at["binsize"] == pytest.approx(0.05) and at["range"] == pytest.approx(12)
        assert list(at["lambda_range"]) == [400, 1000]
        assert at["spp"] == 16 and at["seed"] == 7
        assert at["scene_file"].decode() == str(s)
        assert at["toftracer_version"].decode() == "0.1.0"
        assert at["film"].decode() == "histogram" and "W sr^-1 m^-2" in at["units"].decode()
    h = toftracer.read(tmp / "h.h5")
    assert h.film == "histogram" and np.array_equal(h.data, a)
    np.testing.assert_allclose(h.bin_edges, np.arange(241) * 0.05)
    np.testing.assert_allclose(h.times_ns[1], 0.05 / 299792458 * 1e9)


def test_histogram_exr_has_one_channel_per_bin(hist):
    import OpenImageIO as oiio
    tmp, s = hist
    a = np.load(tmp / "h.npy")
    inp = oiio.ImageInput.open(str(tmp / "h.exr"))
    assert inp, oiio.geterror()
    spec = inp.spec()
    names = list(spec.channelnames)
    assert sorted(names) == [f"t{i:04d}" for i in range(240)]
    px = inp.read_image(oiio.FLOAT)
    inp.close()
    cube = px[:, :, [names.index(f"t{i:04d}") for i in range(240)]]
    assert np.array_equal(cube, a)
    assert spec.getattribute("binsize") == pytest.approx(0.05)
    assert spec.getattribute("film") == "histogram"
    e = toftracer.read(tmp / "h.exr")  # the OpenEXR package
    assert np.array_equal(e.data, a) and e.binsize == pytest.approx(0.05)
    assert e.meta["spp"] == 16


def test_signal_and_groundtruth_formats(tmp_path):
    import h5py
    s = scene(tmp_path, "s", '"signal" "float frequencies" [1e7 3e7] "float phases" [0 1.57 3.14]', SUBRANGE)
    for ext in ("txt", "npy", "h5", "exr"):
        render(s, tmp_path / f"s.{ext}")
    ref = toftracer.read_signal(tmp_path / "s.txt", XRES, YRES, 2, 3)
    a = np.load(tmp_path / "s.npy")
    assert a.shape == (YRES, XRES, 2, 3)
    np.testing.assert_allclose(a, ref, rtol=2e-7, atol=0)
    with h5py.File(tmp_path / "s.h5") as f:
        assert np.array_equal(f["signal"][...], a)
        np.testing.assert_allclose(f["signal"].attrs["frequencies"], [1e7, 3e7])
        np.testing.assert_allclose(f["signal"].attrs["phases"], [0, 1.57, 3.14])
    e = toftracer.read(tmp_path / "s.exr")
    assert e.film == "signal" and np.array_equal(e.data, a)

    g = scene(tmp_path, "g", '"histogram"', 'Sampler "random" "integer pixelsamples" [16]',
              'SurfaceIntegrator "tofdirect"', 'Renderer "groundtruth"')
    for ext in ("txt", "npy", "h5", "exr"):
        render(g, tmp_path / f"g.{ext}")
    ref = toftracer.read_text(tmp_path / "g.txt", film="groundtruth", shape=(YRES, XRES)).data
    a = np.load(tmp_path / "g.npy")
    assert a.shape == (YRES, XRES, 4)  # d, L, distance, depth
    np.testing.assert_allclose(a[..., :2], ref, rtol=2e-7, atol=0)
    assert (a[..., 0] > 2).all()  # every pixel sees the corner: d > 2 m
    # The light is at the camera: d = 2 distance sample by sample; depth <= distance.
    np.testing.assert_allclose(a[..., 0], 2 * a[..., 2], rtol=2e-6)
    assert (a[..., 3] <= a[..., 2] * (1 + 1e-6)).all() and (a[..., 3] > 0.5 * a[..., 2]).all()
    e = toftracer.read(tmp_path / "g.exr")
    assert e.channels == ("d", "L", "distance", "depth")
    assert np.array_equal(e.data, a)
    with h5py.File(tmp_path / "g.h5") as f:
        assert np.array_equal(f["groundtruth"][...], a)
    assert toftracer.read(tmp_path / "g.h5").channels == ("d", "L", "distance", "depth")


def test_image_png_is_the_exr_through_the_srgb_curve(tmp_path):
    from PIL import Image
    s = scene(tmp_path, "i", '"image"', 'Sampler "random" "integer pixelsamples" [16]',
              'SurfaceIntegrator "path" "integer maxdepth" [3]')
    for ext in ("exr", "png", "npy"):
        render(s, tmp_path / f"i.{ext}")
    e = toftracer.read(tmp_path / "i.exr")
    rgb = e.data[..., :3].astype(np.float64)
    lin = np.clip(rgb, 0, 1)
    enc = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    want = np.round(enc * 255)
    im = Image.open(tmp_path / "i.png")
    assert im.mode == "RGB" and im.size == (XRES, YRES)
    got = np.asarray(im, dtype=np.float64)
    assert np.abs(got - want).max() <= 1  # a value on a rounding edge may go either way
    assert (got == want).mean() > 0.99
    assert 0 < got.mean() < 255
    a = np.load(tmp_path / "i.npy")
    assert a.shape == (YRES, XRES, 4) and np.array_equal(a, e.data)


@pytest.mark.parametrize("film,ext,why", [
    (HIST, "foo", 'unknown output extension ".foo"'),
    (HIST, "png", "this film cannot write .png"),
    ('"histogram" "float binsize" [0]', "npy", "binsize 0"),
    ('"image"', "txt", "this film cannot write .txt"),
    (HIST, "", "no extension"),
])
def test_bad_extension_is_an_error_before_rendering(tmp_path, film, ext, why):
    s = scene(tmp_path, "b", film)
    out = tmp_path / (f"out.{ext}" if ext else "out")
    r = subprocess.run([BINARY, "--outfile", str(out), str(s)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert why in r.stderr and "Rendering" not in r.stderr
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["b.pbrt"]


def test_exrtotiff_refuses_a_png_name(tmp_path):
    s = scene(tmp_path, "i", '"image"', 'Sampler "random" "integer pixelsamples" [1]',
              'SurfaceIntegrator "path" "integer maxdepth" [1]')
    render(s, tmp_path / "i.exr")
    r = subprocess.run([EXRTOTIFF, str(tmp_path / "i.exr"), str(tmp_path / "y.png")], capture_output=True, text=True)
    assert r.returncode == 2 and ".tif or .tiff" in r.stderr
    assert not (tmp_path / "y.png").exists()


def test_progress_bar_elapsed_eta_write_and_cold_build_message(tmp_path):
    import re
    s = scene(tmp_path, "p", HIST, 'Sampler "random" "integer pixelsamples" [64]')
    env = dict(os.environ, TOF_CACHE_DIR=str(tmp_path / "cold-cache"))  # toftracer's own cache empty
    cmd = [BINARY, "--batch-paths", "864", "--outfile", str(tmp_path / "p.npy"), str(s)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    msg = "building kernels for this scene's features (first run, cached afterwards)…"
    assert r.stderr.startswith(msg)
    assert re.search(r"Rendering: \[\+* *\] +\d+% \d\d:\d\d, ETA (\d\d:\d\d|--:--)", r.stderr)
    assert re.search(r"Writing  : \[\++\] 100% \d\d:\d\d", r.stderr)  # the write is on the bar
    # 12 x 9 pixels x 64 samples in batches of 864 paths (8 samples): 8 steps at least
    percents = sorted({int(m) for m in re.findall(r"\] +(\d+)%", r.stderr)})
    assert len(percents) >= 8 and percents[-1] == 100
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)  # now cached
    assert r.returncode == 0 and msg not in r.stderr
    r = subprocess.run([BINARY, "--quiet", *cmd[1:]], capture_output=True, text=True, timeout=600,
                       env=dict(env, TOF_CACHE_DIR=str(tmp_path / "cold2")))
    assert r.returncode == 0 and msg not in r.stderr and "Rendering" not in r.stderr  # --quiet


def test_tofplot_reads_cubes(hist, tmp_path):
    import sys
    from conftest import SCRIPTS
    tmp, s = hist
    for src, extra in ((tmp / "h.h5", []), (tmp / "h.exr", []), (tmp / "h.npy", ["--binsize", "0.05"])):
        out = tmp_path / src.suffix[1:]
        r = subprocess.run([sys.executable, str(SCRIPTS / "tofplot.py"), str(src), "5", "6", str(out), "--no-svg",
                            *extra], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert (tmp_path / f"{src.suffix[1:]}.png").stat().st_size > 1000
    r = subprocess.run([sys.executable, str(SCRIPTS / "tofplot.py"), str(tmp / "h.npy"), "5", "6", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--binsize" in r.stderr
    r = subprocess.run([sys.executable, str(SCRIPTS / "tofplot.py"), str(tmp / "h.h5"), "50", "6", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "not in" in r.stderr
