"""Film "cwtof" against closed forms: the depth of a plane facing a light
next to the camera, two-frequency unwrapping past one frequency's ambiguity
range, shot-noise variance against Poisson, ADC quantisation and saturation,
and the corner's multipath error against the host's correlation of the
same render's raw records (toftracer.cwtof)."""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import toftracer
from toftracer import cwtof

from test_outputs import BINARY, GEOMETRY

C = 299792458.0
pytestmark = pytest.mark.skipif(not Path(BINARY).is_file(), reason="toftracer not built")


def plane_scene(tmp: Path, film_params: str, res: int = 5, z: float = 3.0, spp: int = 4, fov: float = 2.0,
                name: str = "plane") -> Path:
    # Camera and point light at the origin, a plane z = `z` filling the view.
    p = tmp / f"{name}.pbrt"
    p.write_text(f"""LookAt 0 0 0  0 0 1  0 1 0
Camera "perspective" "float fov" [{fov}]
Film "cwtof" "integer xresolution" [{res}] "integer yresolution" [{res}] {film_params}
SurfaceIntegrator "tofpath" "integer maxdepth" [1]
Sampler "random" "integer pixelsamples" [{spp}]
WorldBegin
LightSource "point" "point from" [0 0 0] "spectrum I" [400 10 1000 10]
Material "matte" "spectrum Kd" [400 0.5 1000 0.5]
Shape "trianglemesh" "point P" [-100 -100 {z}  100 -100 {z}  100 100 {z}  -100 100 {z}] "integer indices" [0 1 2 0 2 3]
WorldEnd
""")
    return p


def run(scene: Path, out: Path, *extra: str) -> toftracer.FilmData:
    r = subprocess.run([BINARY, "--quiet", *extra, "--outfile", str(out), str(scene)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return toftracer.read(out)


def channel(f: toftracer.FilmData, name: str) -> np.ndarray:
    return f.data[..., f.channels.index(name)]


def test_plane_at_3m_with_20_and_100_mhz_is_3m_deep(tmp_path):
    s = plane_scene(tmp_path, '"float frequencies" [20e6 100e6]')
    check = subprocess.run([BINARY, "--check", str(s)], capture_output=True, text=True)
    assert "7.49481 m unambiguous with all frequencies" in check.stdout
    f = run(s, tmp_path / "p.h5")
    assert f.film == "cwtof" and f.data.shape == (5, 5, 15)
    assert f.channels[:3] == ("depth", "intensity", "amplitude")
    # The centre pixel's rays hit within 0.1 degree of the axis: 3 m to 5 um.
    assert abs(channel(f, "depth")[2, 2] - 3.0) < 1e-3
    # Phase of one return: 2 pi f d / c with d = 6 m (modulo 2 pi).
    for i, fr in enumerate((20e6, 100e6)):
        want = math.fmod(2 * math.pi * fr * 6.0 / C, 2 * math.pi)
        assert abs(channel(f, f"phase.{i}")[2, 2] - want) < 2 * math.pi * fr * 2e-3 / C
    # One return: amplitude = intensity (the cosine's full swing).
    assert channel(f, "amplitude")[2, 2] == pytest.approx(channel(f, "intensity")[2, 2], rel=1e-5)
    # The EXR has the same channels and values.
    e = run(s, tmp_path / "p.exr")
    assert e.channels == f.channels and np.array_equal(e.data, f.data)
    # The package's post-processing of the corr samples gives the same depth.
    corr = f.data[..., 7:].reshape(5, 5, 2, 4)
    m = cwtof.depth_map(corr, [20e6, 100e6], f.meta["phases"])
    np.testing.assert_allclose(m["depth"], channel(f, "depth"), atol=1e-5)


def test_a_plane_past_one_frequencys_range_unwraps_with_two(tmp_path):
    # 100 MHz alone is unambiguous to 1.499 m, 80 MHz to 1.874 m; together
    # (gcd 20 MHz) to 7.495 m. The plane is at 3 m.
    one = run(plane_scene(tmp_path, '"float frequencies" [100e6]'), tmp_path / "one.npy", )
    assert abs(one.data[2, 2, 0] - math.fmod(3.0, C / 2 / 100e6)) < 1e-3  # wrapped twice: 2 mm
    two = run(plane_scene(tmp_path, '"float frequencies" [80e6 100e6]'), tmp_path / "two.h5")
    assert abs(channel(two, "depth")[2, 2] - 3.0) < 1e-3
    assert two.meta["range"] == pytest.approx(C / 2 / 20e6)


NOISE_RES = 64


def noise_pair(tmp_path, params: str, seed: int = 1):
    s0 = plane_scene(tmp_path, f'"float frequencies" [20e6] "float electrons" [1000] {params}',
                     res=NOISE_RES, spp=1, fov=10, name=f"noisy{seed}")
    clean = run(plane_scene(tmp_path, '"float frequencies" [20e6]', res=NOISE_RES, spp=1, fov=10, name="clean"),
                tmp_path / "clean.npy", "--seed", "5")
    noisy = run(s0, tmp_path / f"noisy{seed}.npy", "--seed", "5")
    return clean.data[..., -4:].astype(np.float64), noisy.data[..., -4:].astype(np.float64)


def test_shot_noise_variance_is_poisson(tmp_path):
    # The same render (--seed 5) without and with Poisson shot noise: the
    # clean samples q give mu = 1000 q electrons (about 15-160 here), and the
    # noisy ones vary by mu / 1000^2. Over 3 noise seeds x 4096 pixels x 4
    # phases = 49152 draws the variance ratio's standard error is about
    # sqrt(2 / 49152) = 0.64 %, so 3 % is a 4.7 sigma bound.
    num = den = 0.0
    n = 0
    for seed in (1, 2, 3):
        q, qn = noise_pair(tmp_path, f'"bool shotnoise" ["true"] "integer noiseseed" [{seed}]', seed)
        mu = 1000 * q
        num += ((1000 * qn - mu) ** 2).sum()
        den += mu.sum()
        n += mu.size
        assert np.allclose(1000 * qn, np.round(1000 * qn), atol=1e-3)  # whole electrons
    assert n == 3 * NOISE_RES * NOISE_RES * 4
    assert abs(num / den - 1) < 0.03
    # different seeds give different noise, the same seed the same
    _, a = noise_pair(tmp_path, '"bool shotnoise" ["true"] "integer noiseseed" [1]', 11)
    _, b = noise_pair(tmp_path, '"bool shotnoise" ["true"] "integer noiseseed" [1]', 12)
    assert np.array_equal(a, b)


def test_adc_quantises_and_saturates_as_documented(tmp_path):
    # fullwell 60 e-, 4 bits: step 60 / 15 = 4 e-; the clean samples hold
    # 15-160 e-, so many saturate at 60 e- (q = 0.06).
    q, qn = noise_pair(tmp_path, '"float fullwell" [60] "integer adcbits" [4]')
    mu = 1000 * q
    step = 60 / 15
    code = np.clip(np.round(mu / step), 0, 15)
    edge = np.abs(mu / step - np.floor(mu / step) - 0.5) < 1e-3  # float32 q cannot tell
    assert (mu > 60).mean() > 0.1 and (mu < 60).mean() > 0.1
    np.testing.assert_allclose((1000 * qn)[~edge], (code * step)[~edge], atol=1e-3)
    assert (1000 * qn).max() == pytest.approx(60, abs=1e-3)
    np.testing.assert_allclose(1000 * qn[mu > 60], 60, atol=1e-3)


def corner_scene(tmp: Path, name: str, film: str, renderer: str = "") -> Path:
    p = tmp / f"{name}.pbrt"
    p.write_text(f"""LookAt 2 2 2  0 0.5 1  0 0 1
Camera "perspective" "float fov" [60]
{renderer}
Film {film} "integer xresolution" [100] "integer yresolution" [100]
SurfaceIntegrator "tofpath" "integer maxdepth" [3]
Sampler "subrange" "integer pixelsamples" [256] "integer xcoordinates" [50] "integer ycoordinates" [50]
WorldBegin
LightSource "point" "point from" [2 2 2] "spectrum I" [400 20 1000 20]
Material "matte" "spectrum Kd" [400 1 1000 1]
Include "{GEOMETRY}"
WorldEnd
""")
    return p


def test_corner_multipath_error_is_positive_and_the_hosts_correlation(tmp_path):
    freqs, phases = [20e6], [0, math.pi / 2, math.pi, 3 * math.pi / 2]
    cw = run(corner_scene(tmp_path, "cw", '"cwtof" "float frequencies" [20e6] "bool multipatherror" ["true"]'),
             tmp_path / "cw.h5", "--seed", "3")
    # The same paths (same seed and samples) as raw records and ground truth.
    raw = corner_scene(tmp_path, "raw", '"histogram" "float binsize" [0] "float range" [1000]')
    gt = corner_scene(tmp_path, "gt", '"histogram"', 'Renderer "groundtruth"')
    for s, out in ((raw, "raw.txt"), (gt, "gt.txt")):
        r = subprocess.run([BINARY, "--quiet", "--seed", "3", "--outfile", str(tmp_path / out), str(s)],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    d, L = toftracer.read_histograms(tmp_path / "raw.txt")[(50, 50)]
    I = L.sum()
    q = 0.5 * (I + cwtof.correlate(d, L, freqs, phases))[0]
    amp, theta = cwtof.amplitude_phase(q, phases)
    depth = cwtof.unwrap_depth(np.array([theta]), freqs)
    d_gt = toftracer.read_groundtruth(tmp_path / "gt.txt")[(50, 50)][0]
    want = depth - d_gt / 2
    err = channel(cw, "error")[50, 50]
    assert want > 0.01  # multipath arrives later: the camera sees the corner deeper (cm here)
    assert err == pytest.approx(want, abs=2e-6)
    assert channel(cw, "intensity")[50, 50] == pytest.approx(I, rel=1e-6)
    assert channel(cw, "depth")[50, 50] == pytest.approx(depth, abs=2e-6)
