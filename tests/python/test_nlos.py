"""Camera "nlos" (docs/nlos.md): a hidden square patch against the
small-patch formula, exhaustive against confocal, y-tal's round trip, split
and merge, and the refusals.

The small-patch formula. A laser of power P hits the wall (albedo rho_w) at
p; the spot reflects like a point source of intensity rho_w P cos(theta)/pi.
A patch of area A and albedo rho_p at Q (distance d) receives the irradiance
rho_w P cos(theta_w) cos(theta_p) / (pi d^2) and leaves with radiance
rho_p / pi times that; seen from p it subtends A cos(theta_p) / d^2, so the
wall (BRDF rho_w / pi) sends towards the sensor
    L(p) = rho_w^2 rho_p P A cos^2(theta_w) cos^2(theta_p) / (pi^3 d^4)
at path length 2 d (device legs not counted): the sum of pixel p's bins.
With separate laser and sensor points l, s (exhaustive scans) the same
argument gives rho_w^2 rho_p P A cos(th_wl) cos(th_pl) cos(th_ws) cos(th_ps)
/ (pi^3 d_l^2 d_s^2) at d_l + d_s.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import SOURCE_DIR

h5py = pytest.importorskip("h5py")

BINARY = os.environ.get("TOF_BINARY") or str(SOURCE_DIR / "build" / "toftracer")
pytestmark = pytest.mark.skipif(not Path(BINARY).is_file(), reason="toftracer not built")

RHO_W, RHO_P, POWER = 0.5, 0.7, 2.0
SIDE = 0.05                     # the patch's side (m)
Q = np.array([0.1, 0.05, 0.8])  # its centre
N_P = np.array([0.0, -0.2, -1.0]) / np.sqrt(1.04)  # its normal, towards the wall, tilted
BIN = 0.005
GRID = (-0.4, 0.8)  # the scan rectangle: corner -0.4, side 0.8, in x and y


def patch_points(side: float = SIDE):
    t = np.cross(N_P, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    b = np.cross(N_P, t)
    h = side / 2
    return [Q + sx * h * b + sy * h * t for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]


def scene_text(res: int, camera_extra: str = "", spp: int = 64, maxdepth: int = 2, patch: bool = True,
               side: float = SIDE, range_m: float = 4) -> str:
    pts = patch_points(side)
    p = " ".join(f"{v:.9g}" for pt in pts for v in pt)
    c, s = GRID
    patch_shape = (f'AttributeBegin\n  Material "matte" "spectrum Kd" [400 {RHO_P} 1000 {RHO_P}]\n'
                   f'  Shape "trianglemesh" "integer indices" [0 1 2 0 2 3] "point P" [{p}]\nAttributeEnd\n'
                   if patch else "")
    return f"""Camera "nlos" "point laser" [-1 0.2 1.5] "point sensor" [1 -0.3 1.2] "float power" [{POWER}]
  "point wallcorner" [{c} {c} 0] "vector wallu" [{s} 0 0] "vector wallv" [0 {s} 0] {camera_extra}
Film "histogram" "string filename" ["x.h5"] "integer xresolution" [{res}] "integer yresolution" [{res}]
  "float range" [{range_m}] "float binsize" [{BIN}]
SurfaceIntegrator "tofpath" "integer maxdepth" [{maxdepth}]
Sampler "random" "integer pixelsamples" [{spp}]
WorldBegin
AttributeBegin
  Material "matte" "spectrum Kd" [400 {RHO_W} 1000 {RHO_W}]
  Shape "trianglemesh" "integer indices" [0 1 2 0 2 3] "point P" [-1 -1 0  1 -1 0  1 1 0  -1 1 0]
AttributeEnd
{patch_shape}WorldEnd
"""


def render(tmp: Path, name: str, text: str, *extra: str, expect: int = 0, out_ext: str = ".h5"):
    scene = tmp / f"{name}.pbrt"
    scene.write_text(text)
    out = tmp / f"{name}{out_ext}"
    r = subprocess.run([BINARY, "--quiet", "--seed", "3", *extra, "--outfile", str(out), str(scene)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == expect, r.stderr
    return out, r


def grid_points(res: int):
    c, s = GRID
    u = c + (np.arange(res) + 0.5) / res * s
    return np.stack(list(np.meshgrid(u, u, indexing="ij")) + [np.zeros((res, res))], axis=-1)  # [i, j, xyz]


def pair_formula(pl: np.ndarray, ps: np.ndarray, rho_p: float = RHO_P):
    """Third bounce through the patch for laser point pl, sensor point ps: (L, path length)."""
    area = SIDE * SIDE
    dl, ds = Q - pl, Q - ps
    nl, ns = np.linalg.norm(dl, axis=-1), np.linalg.norm(ds, axis=-1)
    cwl, cws = dl[..., 2] / nl, ds[..., 2] / ns
    cpl, cps = -(dl @ N_P) / nl, -(ds @ N_P) / ns
    L = RHO_W**2 * rho_p * POWER * area * cwl * cpl * cws * cps / (np.pi**3 * nl**2 * ns**2)
    return L, nl + ns


def mean_length(H: np.ndarray) -> np.ndarray:
    centres = (np.arange(H.shape[0]) + 0.5) * BIN
    return np.tensordot(centres, H, axes=(0, 0)) / H.sum(axis=0)


def test_small_patch_formula_and_fields(tmp_path):
    res = 8
    out, _ = render(tmp_path, "confocal", scene_text(res, spp=256))
    with h5py.File(out, "r") as f:
        assert sorted(f.keys()) == sorted([
            "H", "H_format", "sensor_xyz", "laser_xyz", "sensor_grid_xyz", "sensor_grid_normals",
            "sensor_grid_format", "laser_grid_xyz", "laser_grid_normals", "laser_grid_format", "delta_t",
            "t_start", "t_accounts_first_and_last_bounces", "scene_info"])
        H = f["H"][()]
        assert H.dtype == np.float32 and H.shape == (800, res, res)
        assert int(f["H_format"][0]) == 1 and int(f["sensor_grid_format"][0]) == 2
        assert f["delta_t"][()] == np.float32(BIN) and f["t_start"][()] == 0.0
        assert not bool(f["t_accounts_first_and_last_bounces"][()])
        grid = f["sensor_grid_xyz"][()]
        np.testing.assert_allclose(grid, grid_points(res), atol=1e-6)
        np.testing.assert_allclose(f["laser_grid_xyz"][()], grid, atol=0)
        np.testing.assert_allclose(f["sensor_grid_normals"][()], np.broadcast_to([0, 0, 1.0], grid.shape), atol=1e-6)
        np.testing.assert_allclose(f["laser_xyz"][()], [-1, 0.2, 1.5], atol=1e-6)
        np.testing.assert_allclose(f["sensor_xyz"][()], [1, -0.3, 1.2], atol=1e-6)
    p = grid_points(res)
    L, length = pair_formula(p, p)
    total = H.astype(np.float64).sum(axis=0)
    rel = total / L - 1.0
    # 256 spp, half of them on the patch by area (stratified over it): about
    # 0.2 % noise per point, a BSDF sample that reaches the patch adds 1/128
    # of a point's total; the small-patch approximation is good to
    # (side / d)^2 ~ 0.4 %.
    assert np.median(np.abs(rel)) < 0.01, rel
    assert np.max(np.abs(rel)) < 0.03, rel
    # The mean path length: 2 d, to within 0.75 bins (a sample's length spreads
    # over about +-2.5 cm across the patch; the stratified points average it).
    assert np.max(np.abs(mean_length(H.astype(np.float64)) - length)) < 0.75 * BIN, mean_length(H) - length


@pytest.mark.parametrize("share", [0.25, 1.0])
def test_hidden_sampling_share(tmp_path, share):
    """Other shares of hidden-geometry samples at the first bounce: the same
    expectation (the balance heuristic's weights follow the share)."""
    res = 4
    out, _ = render(tmp_path, "share", scene_text(res, f'"float hiddensampling" [{share}]', spp=128))
    with h5py.File(out, "r") as f:
        H = f["H"][()].astype(np.float64)
    g = grid_points(res)
    L, _ = pair_formula(g, g)
    rel = H.sum(axis=0) / L - 1
    assert np.max(np.abs(rel)) < 0.05, rel


def test_wall_and_patch_in_one_shape(tmp_path):
    """A shape holding the relay wall and the patch: the patch's triangles (off
    the wall's plane) are still sampled as hidden geometry."""
    res = 4
    pts = patch_points()
    p = " ".join(f"{v:.9g}" for pt in pts for v in pt)
    text = scene_text(res, spp=64, patch=False).replace(
        '"integer indices" [0 1 2 0 2 3] "point P" [-1 -1 0  1 -1 0  1 1 0  -1 1 0]',
        f'"integer indices" [0 1 2 0 2 3 4 5 6 4 6 7] "point P" [-1 -1 0  1 -1 0  1 1 0  -1 1 0 {p}]')
    out, _ = render(tmp_path, "merged", text)
    with h5py.File(out, "r") as f:
        H = f["H"][()].astype(np.float64)
    g = grid_points(res)
    L, length = pair_formula(g, g, rho_p=RHO_W)
    rel = H.sum(axis=0) / L - 1
    assert np.max(np.abs(rel)) < 0.05, rel  # BSDF sampling alone: about 40 % noise at 64 spp


def test_device_legs_shift_the_lengths(tmp_path):
    res = 2
    out, _ = render(tmp_path, "legs", scene_text(res, '"bool devicelegs" [true]', spp=256, range_m=8))
    with h5py.File(out, "r") as f:
        H = f["H"][()].astype(np.float64)
        assert H.shape[0] == 1600
        assert bool(f["t_accounts_first_and_last_bounces"][()])
    p = grid_points(res)
    L, length = pair_formula(p, p)
    legs = np.linalg.norm(p - [-1, 0.2, 1.5], axis=-1) + np.linalg.norm(p - [1, -0.3, 1.2], axis=-1)
    assert np.max(np.abs(mean_length(H) - (length + legs))) < 1.5 * BIN
    assert np.max(np.abs(H.sum(axis=0) / L - 1)) < 0.08


def test_exhaustive_diagonal_equals_confocal(tmp_path):
    res = 4
    conf, _ = render(tmp_path, "conf", scene_text(res, spp=256))
    exh, _ = render(tmp_path, "exh", scene_text(res, '"string scan" ["exhaustive"]', spp=256))
    with h5py.File(conf, "r") as f:
        Hc = f["H"][()].astype(np.float64)
    with h5py.File(exh, "r") as f:
        He = f["H"][()].astype(np.float64)
        assert He.shape == (800, res, res, res, res) and int(f["H_format"][0]) == 2
        np.testing.assert_allclose(f["laser_grid_xyz"][()], grid_points(res), atol=1e-6)
    diag = np.empty_like(Hc)
    for i in range(res):
        for j in range(res):
            diag[:, i, j] = He[:, i, j, i, j]
    rel = diag.sum(axis=0) / Hc.sum(axis=0) - 1
    assert np.max(np.abs(rel)) < 0.05, rel
    assert np.max(np.abs(mean_length(diag) - mean_length(Hc))) < 1.5 * BIN
    # Every laser-sensor pair against the formula.
    p = grid_points(res)
    L, length = pair_formula(p[:, :, None, None, :], p[None, None, :, :, :])
    rel = He.sum(axis=0) / L - 1
    assert np.median(np.abs(rel)) < 0.03 and np.max(np.abs(rel)) < 0.1, rel
    assert np.max(np.abs(mean_length(He) - length)) < 1.5 * BIN


def test_single_scan(tmp_path):
    res = 4
    spot = np.array([-0.15, 0.25, 0.0])
    out, _ = render(tmp_path, "single", scene_text(res, '"string scan" ["single"] "point laserspot" [-0.15 0.25 0]'))
    with h5py.File(out, "r") as f:
        H = f["H"][()].astype(np.float64)
        assert H.shape == (800, res, res)
        np.testing.assert_allclose(f["laser_grid_xyz"][()], spot.reshape(1, 1, 3), atol=1e-6)
    L, length = pair_formula(spot, grid_points(res))
    rel = H.sum(axis=0) / L - 1
    assert np.median(np.abs(rel)) < 0.03 and np.max(np.abs(rel)) < 0.1, rel


@pytest.mark.parametrize("scan", ["confocal", "exhaustive"])
def test_split_merge_byte_identical(tmp_path, scan):
    scene = tmp_path / "s.pbrt"
    extra = '"string scan" ["exhaustive"] "integer laserxresolution" [2]' if scan == "exhaustive" else ""
    scene.write_text(scene_text(4, extra, spp=16, maxdepth=3))
    npix = 16 if scan == "confocal" else 16 * 2 * 4

    def run(out, *extra):
        r = subprocess.run([BINARY, "--quiet", "--seed", "3", *extra, "--outfile", str(out), str(scene)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr

    full = tmp_path / "full.h5"
    run(full)
    parts = [tmp_path / f"{k}.tofpart" for k in "abc"]
    run(parts[0], "--pixels", "0:5")
    run(parts[1], "--pixels", f"5:{npix}", "--samples", "0:7")
    run(parts[2], "--pixels", f"5:{npix}", "--samples", "7:16")
    merged = tmp_path / "merged.h5"
    r = subprocess.run([BINARY, "merge", "-o", str(merged), *map(str, parts)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert merged.read_bytes() == full.read_bytes()


def test_scan_point_off_the_wall_is_refused(tmp_path):
    text = scene_text(4).replace('"point wallcorner" [-0.4 -0.4 0]', '"point wallcorner" [-0.4 -0.4 0.01]')
    out, r = render(tmp_path, "off", text, expect=r_code_scene())
    assert "lies on no triangle" in r.stderr and "off.pbrt:2:3:" in r.stderr, r.stderr  # at "point wallcorner"
    assert not out.exists()
    text = scene_text(4).replace('"vector wallu" [0.8 0 0]', '"vector wallu" [3 0 0]')
    _, r = render(tmp_path, "outside", text, expect=r_code_scene())
    assert "scan point (" in r.stderr


def test_other_lights_and_films_are_refused(tmp_path):
    _, r = render(tmp_path, "share", scene_text(2, '"float hiddensampling" [1.5]'), expect=r_code_scene())
    assert "hiddensampling" in r.stderr and "share.pbrt:2:" in r.stderr, r.stderr
    text = scene_text(2).replace("WorldBegin\n", 'WorldBegin\nLightSource "point" "point from" [0 0 1]\n')
    _, r = render(tmp_path, "light", text, expect=r_code_scene())
    assert "only light" in r.stderr and "light.pbrt:8:" in r.stderr, r.stderr
    text = scene_text(2).replace('Film "histogram"', 'Film "image"').replace('"float range" [4] "float binsize" [0.005]', "")
    _, r = render(tmp_path, "image", text, expect=r_code_scene(), out_ext=".exr")
    assert "histogram" in r.stderr


def r_code_scene() -> int:
    return 2


def test_ytal_round_trip(tmp_path):
    import importlib.util
    if importlib.util.find_spec("tal") is None:
        pytest.skip("y-tal is not installed (scripts/setup.sh installs it)")
    from toftracer import nlos
    tal = nlos.import_tal()
    out, _ = render(tmp_path, "ytal", scene_text(16, spp=16, side=0.1))
    data = tal.io.read_capture(str(out))
    assert data.H_format == tal.enums.HFormat.T_Sx_Sy and data.is_confocal()
    assert data.H.shape == (800, 16, 16)
    volume, rec = nlos.reconstruct(str(out), depths=np.arange(0.5, 1.1, 0.02))
    peak = volume[np.unravel_index(np.argmax(rec), rec.shape)]
    assert np.linalg.norm(peak - Q) < 0.05, peak


def test_example_scene_v2_and_v3_same_capture(tmp_path):
    """scenes/nlos: the pbrt-v2 and pbrt-v3 files are one capture."""
    H = []
    for name in ("nlos_t.pbrt", "nlos_t_v3.pbrt"):
        out = tmp_path / (name + ".h5")
        r = subprocess.run([BINARY, "--quiet", "--spp", "4", "--outfile", str(out),
                            str(SOURCE_DIR / "scenes" / "nlos" / name)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        with h5py.File(out, "r") as f:
            H.append(f["H"][()])
    assert H[0].shape == (400, 16, 16) and H[0].sum() > 0
    assert np.array_equal(H[0], H[1])


def test_schedules_same_bytes(tmp_path):
    """The wavefront stages (the GPUs' schedule) and the lanes kernel (a CPU's default: 16 paths
    a work-item, each NLOS vertex shade_vertex's) write the fused kernel's bytes: the same
    functions with the same random numbers, and fixed-point bins whose sums do not depend on
    the order."""
    text = scene_text(4, '"string scan" ["exhaustive"] "integer laserxresolution" [2] "integer laseryresolution" [1]',
                      spp=8, maxdepth=3)
    fused, _ = render(tmp_path, "s", text, "--schedule", "fused")
    data = fused.read_bytes()
    out, _ = render(tmp_path, "s", text, "--schedule", "wavefront")
    assert out.read_bytes() == data
    out, r = render(tmp_path, "s", text, "--profile")
    assert "trace_lanes" in r.stdout + r.stderr
    assert out.read_bytes() == data


@pytest.mark.parametrize("scan", ['"string scan" ["exhaustive"] "integer laserxresolution" [2] "integer laseryresolution" [2]',
                                  '"string scan" ["single"] "point laserspot" [0 0 0]'])
def test_ytal_reads_exhaustive_and_single(tmp_path, scan):
    import importlib.util
    if importlib.util.find_spec("tal") is None:
        pytest.skip("y-tal is not installed (scripts/setup.sh installs it)")
    from toftracer import nlos
    tal = nlos.import_tal()
    out, _ = render(tmp_path, "scan", scene_text(8, scan, spp=16, side=0.1))
    data = tal.io.read_capture(str(out))
    exhaustive = "exhaustive" in scan
    assert data.H_format == (tal.enums.HFormat.T_Lx_Ly_Sx_Sy if exhaustive else tal.enums.HFormat.T_Sx_Sy)
    assert data.laser_grid_xyz.shape == ((2, 2, 3) if exhaustive else (1, 1, 3)) and not data.is_confocal()
    volume, rec = nlos.reconstruct(str(out), depths=np.arange(0.5, 1.1, 0.05))
    peak = volume[np.unravel_index(np.argmax(rec), rec.shape)]
    assert np.linalg.norm(peak - Q) < 0.08, peak  # the grid's spacing is 0.1 m


def test_blocked_device_legs_warn(tmp_path):
    """The device legs are not traced: a wall point the laser cannot see is reported."""
    scene = tmp_path / "occ.pbrt"
    scene.write_text(scene_text(4, side=0.5).replace('"point laser" [-1 0.2 1.5]', '"point laser" [0.1 0.05 1.5]'))
    r = subprocess.run([BINARY, "--check", str(scene)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "the laser does not see" in r.stderr and "occ.pbrt:1:" in r.stderr, r.stderr
    assert "the sensor does not see" not in r.stderr
