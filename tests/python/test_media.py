"""Participating media against closed forms, in pbrt-v3's own scene syntax.

Every scene is written here as pbrt-v3 text (MakeNamedMedium, MediumInterface,
Material "", the camera's medium the outside medium current at Camera), so the
checks do not depend on how the renderer stores media. The derivations are in
docs/media-tests.md; in short:

1. absorption only: a wall seen through a purely absorbing slab of thickness d
   (crossed by the camera ray and by the light's shadow ray): its return is
   exp(-sigma_a 2 d) of the slab-free one, in the same bin, nothing elsewhere;
2. single scattering: camera and point light at one point inside an infinite
   homogeneous medium, maxdepth 1: bin [a, b) of path length holds
   sigma_s p_HG(180 deg) I int_{a/2}^{b/2} exp(-2 sigma_t r) / r^2 dr,
   the same in every direction (so every pixel estimates the same value);
3. furnace: inside a closed sphere with an emitting wall (radiance Le,
   reflectance rho) the radiance is Le / (1 - rho) everywhere and in every
   direction, with or without an albedo-1 medium in it (a ball, or filling
   it); under a
   uniform sky, an albedo-1 medium ball (camera outside or inside) sees 1;
4. a constant-density grid medium equals the homogeneous medium;
5. camera and light inside media (an absorbing medium everywhere; a bounded
   fog box around them);
6. a medium with sigma_a = sigma_s = 0 equals no medium;
7. tofbipath against tofpath in fog (a fog box before a wall; the camera inside fog);
   tofbipath also runs 1, 3 (a filled black emitting sphere) and 5;
8. the lanes kernel against the fused kernel in the scenes of 7, and in the fog box with
   plastic, metal and glass surfaces and an area light (MIS at the medium vertices, the
   vertices shade_vertex shades lane by lane): the same estimate to rounding;
and pbrt-v3's presets and defaults, a pbrt-v2 Volume slab, and every film
reducing the same records in a medium.

Noise: the scenes are built so that every pixel of the (small) image is an
independent estimate of the same expectation (a 0.5 degree field of view onto
a plane, or an isotropic situation), so the spread over the pixels gives the
standard error of their mean from the render itself, whatever estimator the
renderer uses (exact transmittance, delta or ratio tracking). Tolerances are
Z (4.5) standard errors plus float rounding; each check also requires the
standard error to be small enough that the expected failures (a wrong sign of
g, a transmittance counted once, a missing medium) lie far outside it.
"""
from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import toftracer

from conftest import SOURCE_DIR

BINARY = os.environ.get("TOF_BINARY") or str(SOURCE_DIR / "build" / "toftracer")
pytestmark = pytest.mark.skipif(not Path(BINARY).is_file(), reason="toftracer not built")

Z = 4.5          # standard errors allowed (about 1e-5 two-sided per comparison)
FLOAT_REL = 2e-5  # float rounding of the single-precision device arithmetic

# A camera at the origin looking down -z (pbrt's LookAt; up +y).
CAMERA = "LookAt 0 0 0  0 0 -1  0 1 0\n"
FLAT = "[400 {v:.9g} 1000 {v:.9g}]"  # a flat spectrum: the band mean is exact


def flat(v: float) -> str:
    return FLAT.format(v=v)


@pytest.fixture(autouse=True)
def binary(monkeypatch):
    monkeypatch.setenv("TOFTRACER_BIN", BINARY)
    return BINARY


@pytest.fixture(scope="module", autouse=True)
def media_supported(tmp_path_factory):
    """Skips the module while the binary refuses media (its clear error)."""
    p = tmp_path_factory.mktemp("probe") / "probe.pbrt"
    p.write_text(f'MakeNamedMedium "m" "string type" "homogeneous"\n{CAMERA}Camera "perspective"\n'
                 'Film "histogram" "integer xresolution" [1] "integer yresolution" [1]\n'
                 'Integrator "pathtof"\nWorldBegin\nWorldEnd\n')
    r = subprocess.run([BINARY, "--check", str(p)], capture_output=True, text=True, timeout=120)
    if "participating media are not supported" in r.stderr:
        pytest.skip("this toftracer refuses participating media")


def quad(a, b, c, d) -> str:
    """A planar quad a b c d (counter-clockwise seen from the side its normal points to)."""
    pts = " ".join(f"{v:.9g}" for p in (a, b, c, d) for v in p)
    return f'Shape "trianglemesh" "point P" [{pts}] "integer indices" [0 1 2 0 2 3]\n'


def box(lo, hi, inward=False) -> str:
    """A closed axis-aligned box as one mesh, its normals outward (pbrt's inside is the
    side opposite the normal: the box's interior) or inward."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0), (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (3, 7, 6, 2), (0, 4, 7, 3), (1, 2, 6, 5)]
    idx = []
    for a, b, c, d in faces:
        tri = [a, b, c, a, c, d]
        idx += tri[::-1] if inward else tri
    pts = " ".join(f"{c:.9g}" for p in v for c in p)
    return f'Shape "trianglemesh" "point P" [{pts}] "integer indices" [{" ".join(map(str, idx))}]\n'


def wall(z: float, h: float = 6.0) -> str:
    """The plane z (a 2h square), its normal +z, towards the camera."""
    return quad((-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z))


def homogeneous(name: str, sigma_a: float, sigma_s: float, g: float = 0.0, extra: str = "") -> str:
    return (f'MakeNamedMedium "{name}" "string type" "homogeneous" "spectrum sigma_a" {flat(sigma_a)} '
            f'"spectrum sigma_s" {flat(sigma_s)} "float g" [{g:.9g}] {extra}\n')


def scene(world: str, *, before_camera: str = "", camera: str = CAMERA, res: int = 8, fov: float = 0.5, maxdepth: int = 1,
          rng: float = 10.0, binsize: float = 0.05, spp: int = 64, integrator: str = "pathtof") -> str:
    return (before_camera + camera + f'Camera "perspective" "float fov" [{fov:.9g}]\n'
            f'Film "histogram" "string filename" ["o.txt"] "integer xresolution" [{res}] '
            f'"integer yresolution" [{res}] "float maxpathlength" [{rng:.9g}] "float binsize" [{binsize:.9g}]\n'
            f'Integrator "{integrator}" "integer maxdepth" [{maxdepth}]\n'
            f'Sampler "random" "integer pixelsamples" [{spp}]\n'
            f"WorldBegin\n{world}WorldEnd\n")


def render(text: str, tmp_path: Path, name: str, seed: int = 1) -> np.ndarray:
    """The film as (pixels, bins)."""
    out = tmp_path / f"{name}.txt"
    f = toftracer.render(text, seed=seed, outfile=out, base_dir=tmp_path, quiet=True)
    d = np.asarray(f.data, dtype=np.float64)
    assert np.all(np.isfinite(d)) and np.all(d >= 0), name
    return d.reshape(-1, d.shape[-1])


def mean_se(x: np.ndarray):
    """Mean over pixels (axis 0) and its standard error from their spread."""
    n = x.shape[0]
    return x.mean(axis=0), x.std(axis=0, ddof=1) / math.sqrt(n)


# ----------------------------------------------------------------- the wall scenes (1, 5, 6)

D = 2.0125        # camera-wall distance: 2D = 4.025 m, mid-bin of 5 cm bins (bin 80)
KD, I = 0.5, 10.0
PEAK = int(2 * D / 0.05)
LIGHT = f'LightSource "point" "point from" [0 0 0] "spectrum I" {flat(I)}\n'
WALL = f'Material "matte" "spectrum Kd" {flat(KD)}\n' + wall(-D)
SLAB = ((-3, -3, -1.5), (3, 3, -1.0))  # crossed over d = 0.5 m by the camera ray and the shadow ray
SLAB_D = 0.5


def slab(sigma_a: float, sigma_s: float = 0.0, extra: str = "") -> str:
    return ("AttributeBegin\n" + homogeneous("slab", sigma_a, sigma_s, extra=extra) +
            'MediumInterface "slab" ""\nMaterial ""\n' + box(*SLAB) + "AttributeEnd\n")


@pytest.fixture(scope="module")
def bare_wall(tmp_path_factory):
    """The wall without media, direct light only (maxdepth 1): one bin per pixel, Kd I / (pi D^2)."""
    tmp = tmp_path_factory.mktemp("bare")
    return render(scene(LIGHT + WALL, spp=64), tmp, "bare")


def test_bare_wall_is_one_bin(bare_wall):
    # Over the 0.5 degree field the value varies by 2e-5 relative (cos^3): every pixel the
    # same closed form, all in bin 80.
    expected = KD / math.pi * I / D**2
    assert np.all(np.delete(bare_wall, PEAK, axis=1) == 0)
    assert np.allclose(bare_wall[:, PEAK], expected, rtol=1e-4)


def attenuation_check(h: np.ndarray, bare: np.ndarray, expected: float, max_se: float):
    """Per pixel the peak bin over the bare wall's; their mean against expected."""
    ratio = h[:, PEAK] / bare[:, PEAK]
    m, se = mean_se(ratio)
    assert se <= max_se * expected, (m, se)  # the check has power
    assert abs(m - expected) <= Z * se + FLOAT_REL * expected, (m, se, expected)
    print(f"attenuation {m:.5f} +- {se:.5f}, expected {expected:.5f}")
    return m, se


@pytest.mark.parametrize("integrator", ["pathtof", "bdpttof"])
def test_absorbing_slab_attenuates_the_wall_by_exp_minus_sigma_a_2d(tmp_path, bare_wall, integrator):
    # sigma_a = 0.08 x scale 10 = 0.8 /m (pbrt-v3's "scale" multiplies both coefficients),
    # sigma_s = 0: the return is the bare wall's times exp(-0.8 * 2 * 0.5) = 0.449, in the
    # same bin (a pure interface does not bend or lengthen the path), and no other bin
    # holds anything (nothing scatters). If the camera segment's transmittance is sampled
    # (a free flight that ends in the slab ends the path), each of the 4096 samples
    # survives with p = exp(-0.4): relative sd sqrt((1-p)/(p N)) = 0.9 %; an exact
    # transmittance gives a spread of zero. Counting the slab once would give 0.670.
    # bdpttof: the camera subpath's free flight through the slab and the s = 1 connection's
    # transmittance (segment_transmittance through the two interfaces), the same numbers.
    sigma_a = 0.8
    h = render(scene(LIGHT + WALL + slab(0.08, extra='"float scale" [10]'), spp=64, integrator=integrator), tmp_path,
               "slab")
    assert np.all(np.delete(h, PEAK, axis=1) == 0)
    attenuation_check(h, bare_wall, math.exp(-sigma_a * 2 * SLAB_D), max_se=0.015)


def test_a_medium_without_extinction_equals_no_medium(tmp_path, bare_wall):
    # sigma_a = sigma_s = 0 (6): the slab is an index-matched interface in a medium that does
    # nothing. Every sample's value is deterministic here (a point light, a Lambertian wall,
    # transmittance exp(0) = 1), so each pixel equals the bare wall's to float rounding (the
    # length is summed over three segments instead of one); the bytes need not be equal,
    # since crossing the interfaces may use random numbers (free-flight samples).
    h = render(scene(LIGHT + WALL + slab(0.0), spp=64), tmp_path, "slab0")
    assert np.allclose(h, bare_wall, rtol=FLOAT_REL, atol=0)
    # The same with the camera and the light inside an unbounded medium of zero extinction.
    world = 'MediumInterface "void" "void"\n' + LIGHT + WALL
    h = render(scene(world, before_camera=homogeneous("void", 0, 0) + 'MediumInterface "void" "void"\n', spp=64),
               tmp_path, "void")
    assert np.allclose(h, bare_wall, rtol=FLOAT_REL, atol=0)


@pytest.mark.parametrize("integrator", ["pathtof", "bdpttof"])
def test_camera_and_light_inside_an_absorbing_medium(tmp_path, bare_wall, integrator):
    # (5) The camera and the light in an unbounded absorbing medium (its name current at
    # Camera and at LightSource; the wall takes the ray's medium): the wall's return is
    # exp(-sigma_a 2 D) = exp(-0.3 * 4.025) = 0.299 of the bare one, nothing elsewhere.
    # Sampled camera-segment transmittance: p = exp(-0.604), sd 1.3 % of the value.
    sigma_a = 0.3
    pre = homogeneous("ink", sigma_a, 0.0) + 'MediumInterface "ink" "ink"\n'
    h = render(scene('MediumInterface "ink" "ink"\n' + LIGHT + WALL, before_camera=pre, spp=64, integrator=integrator),
               tmp_path, "ink")
    assert np.all(np.delete(h, PEAK, axis=1) == 0)
    attenuation_check(h, bare_wall, math.exp(-sigma_a * 2 * D), max_se=0.02)


# ----------------------------------------------------------------- single scattering (2, 5)

def single_scatter_bins(sigma_s, sigma_a, g, intensity, binsize, nbins, r_max=math.inf):
    """Expected single-scattering histogram, camera and point light at one point.

    A camera ray scatters at distance r with density sigma_s (times the transmittance
    exp(-sigma_t r) to there); the light at the camera point is seen back along the ray
    (wo = wi in pbrt's convention, the scattering angle 180 degrees) with phase
    p = (1 - g^2) / (4 pi (1 + g^2 + 2 g)^1.5) = (1 - g) / (4 pi (1 + g)^2), intensity
    I / r^2 and transmittance exp(-sigma_t r); the path length is 2 r. Bin [a, b) holds
    sigma_s p I int_{a/2}^{b/2} exp(-2 sigma_t r) / r^2 dr (r <= r_max: the medium's extent
    along the ray), by Simpson's rule on 2000 intervals a bin (relative error < 1e-9)."""
    st = sigma_s + sigma_a
    p = (1 - g * g) / (4 * math.pi * (1 + g * g + 2 * g) ** 1.5)
    out = np.zeros(nbins)
    for k in range(1, nbins):  # bin 0 holds an infinite value (r -> 0)
        a, b = k * binsize / 2, min((k + 1) * binsize / 2, r_max)
        if b <= a:
            break
        r = np.linspace(a, b, 2001)
        f = np.exp(-2 * st * r) / r**2
        w = np.ones_like(r)
        w[1:-1:2], w[2:-1:2] = 4, 2
        out[k] = sigma_s * p * intensity * (b - a) / 6000 * np.dot(w, f)
    return out


def check_bins(h, expected, lo_bin, hi_bin, binsize, max_se_total):
    """Each bin of [lo_bin, hi_bin), each 1 m window and their sum, within Z standard errors."""
    m, se = mean_se(h)
    for k in range(lo_bin, hi_bin):
        assert abs(m[k] - expected[k]) <= Z * se[k] + FLOAT_REL * expected[k], (k, m[k], se[k], expected[k])
    per_m = int(round(1 / binsize))
    for w in range(lo_bin, hi_bin, per_m):
        e = min(w + per_m, hi_bin)
        mw, sw = mean_se(h[:, w:e].sum(axis=1))
        assert abs(mw - expected[w:e].sum()) <= Z * sw + FLOAT_REL * mw, (w, mw, sw, expected[w:e].sum())
    mt, st = mean_se(h[:, lo_bin:hi_bin].sum(axis=1))
    et = expected[lo_bin:hi_bin].sum()
    assert st <= max_se_total * et, (mt, st, et)
    assert abs(mt - et) <= Z * st + FLOAT_REL * et, (mt, st, et)
    print(f"bins {lo_bin}-{hi_bin}: total {mt:.6g} +- {st:.3g}, expected {et:.6g}")
    return mt, st, et


SS = dict(sigma_s=0.5, sigma_a=0.1, g=0.3)


@pytest.mark.parametrize("integrator", ["pathtof", "directtof"])
def test_single_scattering_return_in_an_infinite_medium(tmp_path, integrator):
    # Camera and light at the origin, both in the unbounded medium "fog" (sigma_s 0.5,
    # sigma_a 0.1 /m, g 0.3), no surfaces. maxdepth 1: medium vertices count as bounces (as
    # pbrt-v3's volpath), so only the first vertex's light sample is a record: single
    # scattering alone. Bins of 0.25 m to 10 m; the paths past 10 m are dropped. The bins
    # of [1, 8) m are compared one by one, in 1 m windows and in total; the medium is
    # isotropic about the camera, so each of the 16 x 16 pixels (fov 30) is an estimate
    # of the same histogram. A flipped g (backscatter (1 + g) / (1 - g)^2) is 6.4 times the
    # value, one exp(-sigma_t r) instead of two 2.2-11 times. directtof samples the light at
    # the first vertex only, which here is the medium vertex: the same histogram (bdpttof
    # passes it too). A wall 60 m away (every path that meets it is longer than 120 m, past
    # the range) gives the scene the wall scenes' kernel features (triangles), so it builds
    # no program of its own.
    binsize, rng = 0.25, 10.0
    nb = int(rng / binsize)
    pre = homogeneous("fog", SS["sigma_a"], SS["sigma_s"], SS["g"]) + 'MediumInterface "fog" "fog"\n'
    text = scene('MediumInterface "fog" "fog"\n' + LIGHT + WALL.replace(wall(-D), wall(-60.0, h=40.0)),
                 before_camera=pre, res=16, fov=30, rng=rng,
                 binsize=binsize, spp=64, integrator=integrator)
    h = render(text, tmp_path, "ss")
    assert h.shape[1] == nb
    expected = single_scatter_bins(intensity=I, binsize=binsize, nbins=nb, **SS)
    check_bins(h, expected, 4, 32, binsize, max_se_total=0.02)


@pytest.mark.parametrize("integrator", ["pathtof", "bdpttof"])
def test_camera_and_light_inside_a_fog_box(tmp_path, bare_wall, integrator):
    # (5) The camera and the light at the centre of a 2 m fog box (pbrt-v3: the outside
    # medium at Camera and at LightSource is "fog"; the box's inside is fog, its outside
    # vacuum; Material "" makes it a pure interface), the wall at D = 2.0125 m beyond it.
    # maxdepth 1: single scattering inside the box (r < 1 m: path lengths below 2 m, the
    # closed form of test 2 cut at r = 1), nothing in [2, 4) m (vacuum between the box and
    # the wall), and the wall's return attenuated by exp(-sigma_t * 2 * 1 m) = 0.301 (one
    # metre of fog on the way out, one on the way back). The graphics state carries the
    # MediumInterface current at Camera into the world, as pbrt-v3's does: the wall gets
    # MediumInterface "" "" (with "" "fog" its light sample would leave it in fog, 0.164).
    st = SS["sigma_s"] + SS["sigma_a"]
    pre = homogeneous("fog", SS["sigma_a"], SS["sigma_s"], SS["g"]) + 'MediumInterface "" "fog"\n'
    world = ('AttributeBegin\nMediumInterface "" "fog"\n' + LIGHT + "AttributeEnd\n" +
             'AttributeBegin\nMediumInterface "fog" ""\nMaterial ""\n' + box((-1, -1, -1), (1, 1, 1)) +
             'AttributeEnd\nMediumInterface "" ""\n' + WALL)
    h = render(scene(world, before_camera=pre, spp=256, integrator=integrator), tmp_path, "fogbox")
    nb = h.shape[1]
    assert np.all(h[:, 40:PEAK] == 0) and np.all(h[:, PEAK + 1:] == 0)
    attenuation_check(h, bare_wall, math.exp(-st * 2.0), max_se=0.02)
    # The single scattering of [0.5, 2) m in 5 cm bins, summed in 0.25 m windows against
    # the closed form (all 64 pixels look the same way within 0.5 degree, and the medium
    # is isotropic about the camera inside r < 1).
    expected = single_scatter_bins(intensity=I, binsize=0.05, nbins=nb, r_max=1.0, **SS)
    win = 5
    hw = h[:, 10:40].reshape(h.shape[0], -1, win).sum(axis=2)
    ew = expected[10:40].reshape(-1, win).sum(axis=1)
    check_bins(hw, ew, 0, hw.shape[1], 0.25, max_se_total=0.02)


# ----------------------------------------------------------------- furnace (3)

def furnace(rho: float, medium: str):
    """A closed sphere (radius 1 m) whose wall emits Le = 1 inwards (a one-sided area light,
    ReverseOrientation) and reflects rho (Lambertian), holding the camera and an albedo-1
    medium (sigma_s 1 /m, g 0.5): medium "" none, "ball" a 0.8 m ball behind a pure
    interface, "filled" the whole sphere (the emitting wall is the medium's boundary; with
    the normals inward the interior is the normals' side, pbrt's "outside"). A sphere rather
    than a box: at a box's edges the light sample's geometry term is unbounded (a firefly of
    5x the pixel mean in 8192 samples), between two points of a sphere it is 1 / (4 R^2).
    Where the medium touches the emitting wall, a medium vertex's light sample alone carries
    an unbounded cos / r^2; combined with the phase-sampled ray (MIS) it is bounded."""
    pre = ""
    world = ""
    wall_mi = ""
    if medium:
        pre = homogeneous("haze", 0.0, 1.0, 0.5) + 'MediumInterface "" "haze"\n'
    if medium == "ball":
        world = ('AttributeBegin\nMediumInterface "haze" ""\nMaterial ""\nShape "sphere" "float radius" [0.8]\n'
                 'AttributeEnd\n')
        wall_mi = 'MediumInterface "" ""\n'
    elif medium == "filled":
        wall_mi = 'MediumInterface "" "haze"\n'
    world += (f'AttributeBegin\n{wall_mi}ReverseOrientation\nAreaLightSource "diffuse" "spectrum L" {flat(1.0)}\n'
              f'Material "matte" "spectrum Kd" {flat(rho)}\nShape "sphere" "float radius" [1]\nAttributeEnd\n')
    return pre, world


OFF_CENTRE = "LookAt 0.1 0.2 -0.15  1 0.7 0.3  0 0 1\n"


def check_uniform(h: np.ndarray, expected: float, max_se: float):
    m, se = mean_se(h.sum(axis=1))
    assert se <= max_se * expected, (m, se)
    assert abs(m - expected) <= Z * se + FLOAT_REL * expected, (m, se, expected)
    print(f"radiance {m:.5f} +- {se:.5f}, expected {expected:.5f}")
    return m, se


@pytest.mark.parametrize("rho,medium,integrator", [(0.5, "", "pathtof"), (0.5, "ball", "pathtof"), (0.0, "ball", "pathtof"),
                                                  (0.5, "filled", "pathtof"), (0.0, "filled", "pathtof"),
                                                  (0.0, "filled", "bdpttof")])
def test_furnace_closed_emitting_sphere_with_albedo_one_medium(tmp_path, rho, medium, integrator):
    # The furnace balance: L = Le + rho L on the wall and, in an albedo-1 medium,
    # in-scattering equals extinction for an isotropic uniform field, so L = Le / (1 - rho)
    # at every point in every direction, with or without the medium (2 for rho 0.5; 1 for
    # a black emitting wall, where every path ends at the first wall point it meets). The
    # camera (off-centre, fov 90, 8 x 8 pixels: all pixels see the same L) sums the
    # histogram up to 200 m (paths longer than that carry < 1e-12 of it: rho^k over k
    # crossings of 1.33 m mean chord). maxdepth 100 and Russian roulette: medium vertices
    # count, about 2.3 a crossing, so truncation leaves out ~ rho^43. A medium that absorbed
    # (or a phase function that did not integrate to 1) would lower L by its loss per vertex.
    # Without the medium: 2.006 +- 0.005 at 128 spp.
    # bdpttof (the filled black sphere): long chains of medium vertices ending on the emitting
    # wall, every strategy (s = 0: the wall hit; s = 1; s >= 2 from light subpaths that start
    # in the medium the wall emits into) weighted by MIS over phase densities; a weight that
    # did not sum to 1 over the strategies would move L off 1. Its per-sample sd is 0.33
    # (L = 1): 256 spp give a standard error of 0.26 %.
    pre, world = furnace(rho, medium)
    # The medium's vertices add noise (a per-sample sd of 0.3-1.9 against 0.43): 1024 spp.
    spp = (256 if integrator == "bdpttof" else 1024) if medium else 128
    text = scene(world, before_camera=pre, camera=OFF_CENTRE, res=8, fov=90, maxdepth=100, rng=200.0, binsize=1.0,
                 spp=spp, integrator=integrator)
    check_uniform(render(text, tmp_path, "furnace"), 1.0 / (1.0 - rho), max_se=0.01)


@pytest.mark.parametrize("inside", [False, True])
def test_white_furnace_medium_ball_under_a_uniform_sky(tmp_path, inside):
    # The medium white furnace: a 1 m ball of albedo-1 medium (sigma_s 2 /m, g -0.3) behind
    # a pure interface under a uniform infinite light Le = 1: nothing absorbs, so every
    # direction at every point sees L = 1, whether the ray crosses the ball (seen from 3 m
    # away, fov 40: most pixels through it) or starts inside it (the camera's medium from
    # the outside medium current at Camera). An infinite light adds no segment, so the
    # lengths are the paths' in-ball and camera segments: < 60 m for all but e^-40 of it.
    pre = homogeneous("milk", 0.0, 2.0, -0.3)
    world = (f'LightSource "infinite" "spectrum L" {flat(1.0)}\n'
             'AttributeBegin\nMediumInterface "milk" ""\nMaterial ""\nShape "sphere" "float radius" [1]\nAttributeEnd\n')
    if inside:
        pre += 'MediumInterface "" "milk"\n'
        camera, fov = OFF_CENTRE, 90
    else:
        camera, fov = "LookAt 3 0.2 0.1  0 0 0  0 0 1\n", 40
    text = scene(world, before_camera=pre, camera=camera, res=8, fov=fov, maxdepth=100, rng=60.0, binsize=1.0, spp=256)
    h = render(text, tmp_path, "sky")
    check_uniform(h, 1.0, max_se=0.01)
    # Unscattered light ends where the ray leaves the ball: within 1.27 m of the camera
    # inside, within 4 m outside; only scattered light arrives later (the medium was there).
    late = h[:, 2:] if inside else h[:, 4:]
    assert late.sum() > 0.05 * h.sum(), late.sum() / h.sum()


# ----------------------------------------------------------------- grid against homogeneous (4)

FOG_BOX = ((-1, -1, -2.5), (1, 1, -0.5))


def fog_box_scene(medium: str) -> str:
    """The 2 m box of `medium` (named "box") between the camera and a wall, maxdepth 4."""
    world = (LIGHT + "AttributeBegin\n" + medium + 'MediumInterface "box" ""\nMaterial ""\n' + box(*FOG_BOX) +
             "AttributeEnd\n" + f'Material "matte" "spectrum Kd" {flat(KD)}\n' + wall(-3.0125))
    return scene(world, res=16, fov=0.5, maxdepth=4, rng=12.0, binsize=0.25, spp=64)


def test_constant_density_grid_equals_the_homogeneous_medium(tmp_path):
    # A 2 x 2 x 2 m fog box (sigma_s 0.6, sigma_a 0.15 /m, g 0.5) between the camera and a
    # wall, maxdepth 4. The grid: 4^3 densities of 1 over bounds 0.5 m larger than the box
    # on every side, so that the box lies where pbrt-v3's trilinear lookup (zero outside
    # the sample points) is 1 too (half a cell from the bounds, 0.375 m); the medium is
    # bounded by the box's interface either way. Compared per 1 m window and in total;
    # two independent renders, their difference within Z combined standard errors.
    s_a, s_s, g = 0.15, 0.6, 0.5
    hom = ('MakeNamedMedium "box" "string type" "homogeneous" '
           f'"spectrum sigma_a" {flat(s_a)} "spectrum sigma_s" {flat(s_s)} "float g" [{g}]\n')
    grid = ('MakeNamedMedium "box" "string type" "heterogeneous" '
            f'"spectrum sigma_a" {flat(s_a)} "spectrum sigma_s" {flat(s_s)} "float g" [{g}] '
            '"point p0" [-1.5 -1.5 -3] "point p1" [1.5 1.5 0] "integer nx" [4] "integer ny" [4] "integer nz" [4] '
            '"float density" [' + " ".join(["1"] * 64) + "]\n")
    a = render(fog_box_scene(hom), tmp_path, "hom", seed=1)
    b = render(fog_box_scene(grid), tmp_path, "grid", seed=2)
    ma, sa = mean_se(a.sum(axis=1))
    mb, sb = mean_se(b.sum(axis=1))
    assert sa <= 0.02 * ma and sb <= 0.02 * mb, (ma, sa, mb, sb)
    assert abs(ma - mb) <= Z * math.hypot(sa, sb), (ma, sa, mb, sb)
    print(f"homogeneous {ma:.6g} +- {sa:.3g}, grid {mb:.6g} +- {sb:.3g}")
    for w in range(0, a.shape[1], 4):
        ma, sa = mean_se(a[:, w:w + 4].sum(axis=1))
        mb, sb = mean_se(b[:, w:w + 4].sum(axis=1))
        assert abs(ma - mb) <= Z * math.hypot(sa, sb) + FLOAT_REL * ma, (w, ma, sa, mb, sb)


# ----------------------------------------------------------------- tofbipath against tofpath (7)

LIGHT_BEHIND = f'LightSource "point" "point from" [0 0 2] "spectrum I" {flat(40.0)}\n'


def bdpt_fog_scene(kind: str, integrator: str, spp: int) -> str:
    """Three fog scenes, maxdepth 4, 16 x 16 pixels of 0.5 degree (every pixel the same
    expectation): "box", the fog box of test 4 (homogeneous, sigma_s 0.6, sigma_a 0.15 /m,
    g 0.5) between the camera (and the light at it, in vacuum) and the wall at 3.0125 m;
    "camera_in_fog", the camera at the centre of a 2 m fog box (sigma_s 0.5, sigma_a 0.1 /m,
    g 0.3; the outside medium at Camera), a point light 1 m behind the box in vacuum and the
    wall of test 1 at 2.0125 m, 1 m past the box; "grid", the box of "box" holding a pbrt-v3
    grid of 2 x 2 x 2 densities from 0.2 to 2 over the box (trilinear: free flights by delta
    tracking, connections by ratio tracking)."""
    if kind in ("box", "grid"):
        medium = homogeneous("box", 0.15, 0.6, 0.5) if kind == "box" else (
            'MakeNamedMedium "box" "string type" "heterogeneous" '
            f'"spectrum sigma_a" {flat(0.15)} "spectrum sigma_s" {flat(0.6)} "float g" [0.5] '
            '"point p0" [-1 -1 -2.5] "point p1" [1 1 -0.5] "integer nx" [2] "integer ny" [2] "integer nz" [2] '
            '"float density" [0.2 1 0.5 1.5 1 0.3 2 0.7]\n')
        world = (LIGHT + "AttributeBegin\n" + medium + 'MediumInterface "box" ""\n'
                 'Material ""\n' + box(*FOG_BOX) + "AttributeEnd\n" + f'Material "matte" "spectrum Kd" {flat(KD)}\n' +
                 wall(-3.0125))
        return scene(world, res=16, fov=0.5, maxdepth=4, rng=12.0, binsize=0.25, spp=spp, integrator=integrator)
    pre = homogeneous("fog", 0.1, 0.5, 0.3) + 'MediumInterface "" "fog"\n'
    world = ('AttributeBegin\nMediumInterface "" ""\n' + LIGHT_BEHIND + "AttributeEnd\n" +
             'AttributeBegin\nMediumInterface "fog" ""\nMaterial ""\n' + box((-1, -1, -1), (1, 1, 1)) +
             'AttributeEnd\nMediumInterface "" ""\n' + WALL)
    return scene(world, before_camera=pre, res=16, fov=0.5, maxdepth=4, rng=12.0, binsize=0.25, spp=spp,
                 integrator=integrator)


@pytest.mark.parametrize("kind", ["box", "camera_in_fog", "grid"])
def test_tofbipath_agrees_with_tofpath_in_fog(tmp_path, kind):
    # (7) The same expectation by two estimators: tofpath (free flights, light samples at
    # every vertex, MIS with phase sampling) and tofbipath (camera and light subpaths with
    # medium vertices, every (s, t) connection through the ratio-tracked transmittance, MIS
    # over phase and BSDF densities). Multiple scattering up to 4 vertices, in and out of
    # the fog, the wall's return behind it; in "grid" the free flights are delta tracking and
    # the connections ratio tracking through a varying density. Their totals and every 1 m window of the
    # histogram agree within Z combined standard errors, each from its render's spread over
    # the 256 pixels (docs/media-tests.md: the spread over 8 seeds matches it). The check has
    # power: the total's combined standard error is below 0.6 %, the wall window's below 1 %;
    # a connection without its transmittance, or MIS weights that forgot the medium vertices
    # (cosines at points in the fog, a surface's density conversion), move them by far more.
    spp = 1024
    a = render(bdpt_fog_scene(kind, "pathtof", spp), tmp_path, "path", seed=1)
    b = render(bdpt_fog_scene(kind, "bdpttof", spp), tmp_path, "bdpt", seed=2)
    ma, sa = mean_se(a.sum(axis=1))
    mb, sb = mean_se(b.sum(axis=1))
    assert math.hypot(sa, sb) <= 0.006 * ma, (ma, sa, mb, sb)
    assert abs(ma - mb) <= Z * math.hypot(sa, sb) + FLOAT_REL * ma, (ma, sa, mb, sb)
    print(f"{kind}: tofpath {ma:.6g} +- {sa:.3g}, tofbipath {mb:.6g} +- {sb:.3g}")
    wall_window = 6  # the wall's direct return: 2 x 3.0125 m (box), 2.0125 + 4.0125 m (camera_in_fog)
    for w in range(0, a.shape[1], 4):
        wa, swa = mean_se(a[:, w:w + 4].sum(axis=1))
        wb, swb = mean_se(b[:, w:w + 4].sum(axis=1))
        if w // 4 == wall_window:
            assert math.hypot(swa, swb) <= 0.01 * wa, (w, wa, swa, wb, swb)
        assert abs(wa - wb) <= Z * math.hypot(swa, swb) + FLOAT_REL * wa, (w, wa, swa, wb, swb)


def test_preset_and_defaults_are_pbrt_v3s_whole_milk(tmp_path):
    # pbrt-v3's homogeneous medium defaults to sigma_a = RGB (.0011, .0024, .014) and sigma_s
    # = RGB (2.55, 3.21, 3.77) /mm, its table's "Wholemilk"; "preset" sets both from the
    # table, "scale" multiplies them (0.1 here, for a scene in metres). The same coefficients
    # give the same bytes with one seed; "Skimmilk" (sigma_s (0.70, 1.22, 1.90)) differs.
    def fog(params: str) -> str:
        return f'MakeNamedMedium "box" "string type" "homogeneous" "float scale" [0.1] {params}\n'

    ref = render(fog_box_scene(fog('"rgb sigma_a" [.0011 .0024 .014] "rgb sigma_s" [2.55 3.21 3.77]')), tmp_path, "rgb")
    assert np.array_equal(render(fog_box_scene(fog('')), tmp_path, "default"), ref)
    assert np.array_equal(render(fog_box_scene(fog('"string preset" "Wholemilk"')), tmp_path, "preset"), ref)
    skim = render(fog_box_scene(fog('"string preset" "Skimmilk"')), tmp_path, "skim")
    assert not np.array_equal(skim, ref) and np.all(np.isfinite(skim))


# ----------------------------------------------------------------- pbrt-v2 volumes (the manual's language)

def test_pbrt_v2_homogeneous_volume_slab_attenuates_by_exp_minus_sigma_a_2d(tmp_path, bare_wall):
    # The slab of test 1 as a pbrt-v2 volume region (Volume "homogeneous" between p0 and p1,
    # no interface surfaces), VolumeIntegrator "single", the same wall, light and camera in
    # pbrt-v2 syntax: pbrt-v2 attenuates the surface's radiance along the camera ray and the
    # light sample by the volume's transmittance, so the return is exp(-0.8 * 2 * 0.5) of the
    # bare wall's in the same bin, and with sigma_s = 0 nothing else is recorded.
    lo, hi = SLAB
    text = (CAMERA + 'Camera "perspective" "float fov" [0.5]\n'
            'Film "histogram" "string filename" ["o.txt"] "integer xresolution" [8] "integer yresolution" [8] '
            '"float range" [10] "float binsize" [0.05]\n'
            'SurfaceIntegrator "tofpath" "integer maxdepth" [1]\nVolumeIntegrator "single" "float stepsize" [0.05]\n'
            'Sampler "random" "integer pixelsamples" [64]\nWorldBegin\n' + LIGHT + WALL +
            f'Volume "homogeneous" "spectrum sigma_a" {flat(0.8)} "spectrum sigma_s" {flat(0.0)} '
            f'"point p0" [{lo[0]} {lo[1]} {lo[2]}] "point p1" [{hi[0]} {hi[1]} {hi[2]}]\nWorldEnd\n')
    h = render(text, tmp_path, "v2slab")
    assert np.all(np.delete(h, PEAK, axis=1) == 0)
    attenuation_check(h, bare_wall, math.exp(-0.8 * 2 * SLAB_D), max_se=0.015)


# ----------------------------------------------------------------- every film with a medium

C_LIGHT = 299792458.0


def test_every_film_records_the_histograms_paths_in_a_medium(tmp_path):
    # The fog box of test 4 (homogeneous, maxdepth 4; a range of 100 m holds every path), one
    # seed: every random number depends on the seed, the pixel and the sample, so each film
    # reduces the same records. image L, the cwtof intensity and the raw records' sum equal
    # the histogram's total per pixel, gates its bin sums, the signal film
    # sum L cos(2 pi f d / c + phi) over the raw records; groundtruth is finite.
    hom = homogeneous("box", 0.15, 0.6, 0.5)
    world = (LIGHT + "AttributeBegin\n" + hom + 'MediumInterface "box" ""\nMaterial ""\n' + box(*FOG_BOX) +
             "AttributeEnd\n" + f'Material "matte" "spectrum Kd" {flat(KD)}\n' + wall(-3.0125))

    def run(film: str, out: str):
        text = (CAMERA + 'Camera "perspective" "float fov" [20]\n' + f'Film {film} "integer xresolution" [8] '
                '"integer yresolution" [8]\nIntegrator "pathtof" "integer maxdepth" [4]\n'
                'Sampler "random" "integer pixelsamples" [16]\nWorldBegin\n' + world + "WorldEnd\n")
        p = tmp_path / (out + ".pbrt")
        p.write_text(text)
        r = subprocess.run([BINARY, "--quiet", "--seed", "3", "--outfile", str(tmp_path / out), str(p)],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        return tmp_path / out

    hist = np.load(run('"histogram" "float maxpathlength" [100] "float binsize" [0.25]', "h.npy")).astype(np.float64)
    total = hist.sum(axis=-1)
    assert np.all(np.isfinite(hist)) and total.min() > 0
    atol = 1e-5 * total.max()
    img = np.load(run('"image"', "i.npy")).astype(np.float64)
    np.testing.assert_allclose(img[..., 3], total, rtol=0, atol=atol)
    gated = np.load(run('"gated" "float gatestart" [0 3 6] "float gatewidth" [3 3 94]', "g.npy")).astype(np.float64)
    for i, (lo, hi) in enumerate([(0, 12), (12, 24), (24, 400)]):
        np.testing.assert_allclose(gated[..., i], hist[..., lo:hi].sum(axis=-1), rtol=0, atol=atol)
    cw = np.load(run('"cwtof" "float frequencies" [2e7]', "c.npy")).astype(np.float64)
    np.testing.assert_allclose(cw[..., 1], total, rtol=0, atol=atol)
    sig = np.load(run('"signal" "float frequencies" [2e7] "float phases" [0 1.5707963267948966]', "s.npy"))
    raw = toftracer.textio.read_histograms(run('"histogram" "float maxpathlength" [100] "float binsize" [0]', "r.txt"))
    assert len(raw) == 64
    for (x, y), (d, L) in raw.items():
        assert abs(L.sum() - total[y, x]) <= atol
        for k, phi in enumerate((0.0, math.pi / 2)):
            want = float(np.sum(L * np.cos(2 * math.pi * 2e7 * d / C_LIGHT + phi)))
            assert abs(float(sig[y, x, 0, k]) - want) <= 1e-4 * total[y, x], (x, y, k)
    gt = np.load(run('"groundtruth"', "t.npy")).astype(np.float64)
    assert gt.shape == (8, 8, 4) and np.all(np.isfinite(gt)) and np.all(gt[..., 1] >= 0)


# ----------------------------------------------------------------- lanes against the fused kernel

def lanes_fog_scene(kind: str) -> str:
    """The fog box of bdpt_fog_scene's "box" (16 x 16 pixels of 2 degrees, maxdepth 5) with
    other surfaces: "plastic", a plastic wall (a glossy lobe; with the point light no MIS);
    "plastic_area", "metal_area", "glass_area", a 0.4 m emitting square in the fog above the
    axis too (MIS at glossy and medium vertices: phase-sampled rays that find the emitter),
    the wall plastic or metal, or a glass ball (0.3 m, vacuum inside) in the fog on the axis
    (specular vertices that change the medium, the optical path length inside the glass);
    "spot_two_media", a spot light at the camera over two boxes of different homogeneous
    media one behind the other, the far one's sigma_s varying over the bands (the lanes'
    free flights and medium vertices in vectors: a band picked per lane, packets whose lanes
    lie in different media, the spot's cone and falloff)."""
    if kind == "spot_two_media":
        near = homogeneous("near", 0.15, 0.6, 0.5)
        far = ('MakeNamedMedium "far" "string type" "homogeneous" "spectrum sigma_a" ' + flat(0.05) +
               ' "spectrum sigma_s" [400 0.4 700 0.9 1000 1.4] "float g" [-0.3]\n')
        spot = ('LightSource "spot" "point from" [0 0 0] "point to" [0 0 -1] "float coneangle" [1.2] '
                f'"float conedelta" [0.5] "spectrum I" {flat(I)}\n')
        world = (spot + "AttributeBegin\n" + near + far + 'MediumInterface "near" ""\nMaterial ""\n' +
                 box((-1, -1, -1.4), (1, 1, -0.5)) + 'MediumInterface "far" ""\n' + box((-1, -1, -2.5), (1, 1, -1.5)) +
                 "AttributeEnd\n" + f'Material "matte" "spectrum Kd" {flat(KD)}\n' + wall(-3.0125))
        return scene(world, res=16, fov=2.0, maxdepth=5, rng=12.0, binsize=0.25, spp=64)
    fog = ("AttributeBegin\n" + homogeneous("box", 0.15, 0.6, 0.5) + 'MediumInterface "box" ""\nMaterial ""\n' +
           box(*FOG_BOX) + "AttributeEnd\n")
    wall_m = f'Material "matte" "spectrum Kd" {flat(KD)}\n'
    if kind.startswith("plastic"):
        wall_m = (f'Material "plastic" "spectrum Kd" {flat(0.4)} "spectrum Ks" {flat(0.3)} '
                  '"float roughness" [0.05]\n')
    elif kind == "metal_area":
        wall_m = 'Material "metal" "float roughness" [0.02]\n'
    extra = ""
    if kind == "glass_area":
        extra = ('AttributeBegin\nMediumInterface "" "box"\nMaterial "glass"\nTranslate 0 0 -1.5\n'
                 'Shape "sphere" "float radius" [0.3]\nAttributeEnd\n')
    if kind.endswith("_area"):
        extra += (f'AttributeBegin\nAreaLightSource "diffuse" "spectrum L" {flat(3.0)}\n' +
                  quad((-0.2, 0.6, -1.7), (-0.2, 0.6, -1.3), (0.2, 0.6, -1.3), (0.2, 0.6, -1.7)) + "AttributeEnd\n")
    world = (LIGHT + fog + extra + 'AttributeBegin\nMediumInterface "" ""\n' + wall_m + wall(-3.0125) +
             "AttributeEnd\n")
    return scene(world, res=16, fov=2.0, maxdepth=5, rng=12.0, binsize=0.25, spp=64)


@pytest.mark.parametrize("kind", ["box", "camera_in_fog", "grid", "plastic", "plastic_area", "metal_area", "glass_area",
                                  "spot_two_media"])
def test_lanes_agree_with_the_fused_kernel_in_fog(tmp_path, monkeypatch, kind):
    # trace_lanes (16 paths a work-item) runs the fused kernel's media functions (media_segment,
    # medium_scatter, segment_transmittance) with the same random numbers, in vectors where it
    # can (homogeneous flights, interfaces at flat triangles, medium vertices under a lone
    # point or spot light, shadow rays in packets) and lane by lane elsewhere: the same
    # estimate to float rounding, not only in expectation. The scenes of test 7
    # (a homogeneous fog box, the camera inside fog, a grid by delta and ratio tracking),
    # multiple scattering up to 4 vertices. Rounding (the lanes' vector dot and normalize)
    # moves a pixel's total by ~1e-6; a path whose free flight or bin lands within rounding
    # of a decision may diverge, which the looser bounds allow (schedule_test's lanes check:
    # 1e-5 on the totals, 1e-3 RMS on the bins). A wrong transmittance, a missed interface or
    # medium vertex, or different numbers move them by percents (measured: bins RMS 1e-8,
    # every pixel within 1e-5). The other scenes (lanes_fog_scene) measured bins RMS 4e-8 to
    # 1.4e-7; in their variants with the point light alone or a matte wall, a glass
    # ball's lanes keeping the fog inside it gave RMS 0.58, medium vertices' rays without their
    # MIS density RMS 0.01.
    text = bdpt_fog_scene(kind, "pathtof", 64) if kind in ("box", "camera_in_fog", "grid") else lanes_fog_scene(kind)
    if kind not in ("box", "camera_in_fog", "grid"):
        # Programs no other test builds: unoptimised kernels build in half the CPU time and
        # write the same bytes (docs/testing.md, "Unoptimised kernel builds"): 31 -> 14 CPU-s
        # for these four scenes, cold.
        monkeypatch.setenv("TOF_KERNEL_OPT", "0")
    f = np.asarray(toftracer.render(text, seed=5, outfile=tmp_path / "f.txt", base_dir=tmp_path, quiet=True,
                                    schedule="fused").data, dtype=np.float64).reshape(256, -1)
    l = np.asarray(toftracer.render(text, seed=5, outfile=tmp_path / "l.txt", base_dir=tmp_path, quiet=True,
                                    schedule="lanes").data, dtype=np.float64).reshape(256, -1)
    tf, tl = f.sum(axis=1), l.sum(axis=1)
    assert tf.min() > 0
    close = np.abs(tl - tf) <= 1e-5 * tf
    assert close.mean() >= 0.99, (kind, np.sort(np.abs(tl - tf) / tf)[-8:])
    assert abs(tl.sum() - tf.sum()) <= 1e-3 * tf.sum(), (kind, tl.sum(), tf.sum())
    rms = math.sqrt(float(np.sum((l - f) ** 2)) / float(np.sum(f ** 2)))
    print(f"{kind}: lanes/fused total {tl.sum() / tf.sum():.9f}, bins RMS {rms:.3g}, pixels to 1e-5 {close.mean():.3f}")
    assert rms < 1e-3, (kind, rms)
