#!/usr/bin/env python3
"""A confocal NLOS capture: toftracer's Camera "nlos" (one render of the whole
scan) against mitransient's nlos_capture_meter (a render of a 1 x 1 film per
scan point, the laser refocused in between: mitransient's documented way, and
y-tal's `tal render` for confocal scans).

The scene (the numbers of tests/python/test_nlos.py): a relay wall
[-0.4, 0.4]^2 at z = 0 (albedo 0.5), a 5 cm square patch (albedo 0.7) at
(0.1, 0.05, 0.8) tilted towards the wall, laser at (-1, 0.2, 1.5), sensor at
(1, -0.3, 1.2), a RES x RES confocal scan, 5 mm bins to 4 m. Error: the RMS
over scan points of total / ref - 1, the totals over path lengths below 2.8 m
(the third bounce; the fifth starts past 3.2 m), ref each renderer's own
high-sample render of the same points (REF_SPP). Efficiency: 1 / (time *
err^2); the ratio toftracer / mitransient. Also printed: each reference's
RMS deviation from the shape of the small-patch formula
rho_w^2 rho_p P A cos^2 cos^2 / (pi^3 d^4) (a scale fitted: mitransient's
projector laser has its own units).

toftracer: tofpath maxdepth 2 (the third bounce), random sampler, the wall
time of the whole process with cached kernels; the camera's hiddensampling
0.5 (the default) and 1 (every first bounce samples the hidden geometry, as
mitransient's; exact here, where no first bounce can reach the wall). mitransient:
transient_nlos_path with laser sampling and hidden-geometry sampling (relay
wall excluded), its defaults otherwise; the scene loaded once, the time of
the per-point render calls after an untimed one (Dr.Jit's kernels compiled;
every point takes the same seed, as `tal render` does, or Dr.Jit compiles a
kernel per point: 0.5 s each); the error from a second pass with a seed per
point (untimed),
over every STRIDE-th point in x and y, times the number of points per
measured point (the per-point cost does not depend on the point).

Set-up: libllvm19 (apt; Dr.Jit's LLVM backend fails with Debian's LLVM 14/15)
and a venv with mitransient (pip), as bench/vs_mitransient.py --setup makes.

Usage:
  python3 bench/nlos_vs_mitransient.py --binary build/toftracer [--res 32] [--tof-spp 16,64]
      [--mt-spp 64] [--stride 4] [--venv DIR] [--json OUT]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_VENV = os.path.expanduser("~/.cache/toftracer-bench/mitransient-venv")
LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
RHO_W, RHO_P, SIDE = 0.5, 0.7, 0.05
Q = np.array([0.1, 0.05, 0.8])
N_P = np.array([0.0, -0.2, -1.0]) / np.sqrt(1.04)
LASER, SENSOR = [-1.0, 0.2, 1.5], [1.0, -0.3, 1.2]
BIN, NBINS, CUT = 0.005, 800, 2.8


def patch_points():
    t = np.cross(N_P, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    b = np.cross(N_P, t)
    h = SIDE / 2
    return [Q + sx * h * b + sy * h * t for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]


def formula(p):
    d = Q - p
    n = np.linalg.norm(d, axis=-1)
    cw, cp = d[..., 2] / n, -(d @ N_P) / n
    return RHO_W**2 * RHO_P * SIDE**2 * cw**2 * cp**2 / (np.pi**3 * n**4)


def grid(res):
    u = -0.4 + (np.arange(res) + 0.5) / res * 0.8
    g = np.stack(list(np.meshgrid(u, u, indexing="ij")) + [np.zeros((res, res))], axis=-1)
    return g  # [i, j, xyz]


def shape_error(totals, points):
    r = totals / formula(points)
    r = r / r.mean()
    return float(np.sqrt(np.mean((r - 1.0) ** 2)))


def error(totals, ref):
    return float(np.sqrt(np.mean((totals / ref - 1.0) ** 2)))


def pbrt_scene(res, spp, share=0.5):
    p = " ".join(f"{v:.9g}" for pt in patch_points() for v in pt)
    return f"""Camera "nlos" "point laser" [{LASER[0]} {LASER[1]} {LASER[2]}] "point sensor" [{SENSOR[0]} {SENSOR[1]} {SENSOR[2]}]
  "point wallcorner" [-0.4 -0.4 0] "vector wallu" [0.8 0 0] "vector wallv" [0 0.8 0] "float hiddensampling" [{share}]
Film "histogram" "string filename" ["x.npy"] "integer xresolution" [{res}] "integer yresolution" [{res}]
  "float range" [{NBINS * BIN}] "float binsize" [{BIN}]
SurfaceIntegrator "tofpath" "integer maxdepth" [2]
Sampler "random" "integer pixelsamples" [{spp}]
WorldBegin
Material "matte" "spectrum Kd" [400 {RHO_W} 1000 {RHO_W}]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3] "point P" [-0.4 -0.4 0  0.4 -0.4 0  0.4 0.4 0  -0.4 0.4 0]
Material "matte" "spectrum Kd" [400 {RHO_P} 1000 {RHO_P}]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3] "point P" [{p}]
WorldEnd
"""


def run_toftracer(binary, res, spp, tmp, seed=0, share=0.5):
    scene = os.path.join(tmp, f"nlos_{res}_{spp}_{share}.pbrt")
    with open(scene, "w") as f:
        f.write(pbrt_scene(res, spp, share))
    out = os.path.join(tmp, f"nlos_{res}_{spp}.npy")
    subprocess.run([binary, "--quiet", "--spp", "1", "--outfile", out, scene], check=True)  # kernels cached
    t = time.perf_counter()
    subprocess.run([binary, "--quiet", "--seed", str(seed), "--outfile", out, scene], check=True)
    dt = time.perf_counter() - t
    h = np.load(out).astype(np.float64)  # [j, i, bin]
    totals = h[:, :, : int(CUT / BIN)].sum(axis=-1).T  # [i, j]
    return dt, totals


def worker(res, spp, stride, ref_spp):
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    import mitransient as mitr
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "transient_nlos_path", "nlos_laser_sampling": True,
                       "nlos_hidden_geometry_sampling": True,
                       "nlos_hidden_geometry_sampling_includes_relay_wall": False, "temporal_filter": "box"},
        "laser": {"type": "projector", "id": "laser", "to_world": T().translate(LASER),
                  "irradiance": {"type": "rgb", "value": 1.0}, "fov": 0.2},
        "relay_wall": {"type": "rectangle", "id": "relay_wall", "to_world": T().scale([0.4, 0.4, 1]),
                       "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": RHO_W}},
                       "nlos_sensor": {"type": "nlos_capture_meter",
                                       "sampler": {"type": "independent", "sample_count": spp},
                                       "original_film_width": res, "original_film_height": res,
                                       "sensor_origin": SENSOR,
                                       "film": {"type": "transient_hdr_film", "width": 1, "height": 1,
                                                "temporal_bins": NBINS, "bin_width_opl": BIN, "start_opl": 0,
                                                "rfilter": {"type": "box"}}}},
        "patch": {"type": "rectangle",
                  "to_world": T().look_at(origin=list(Q), target=list(Q + N_P), up=[1, 0, 0]) @ T().scale(SIDE / 2),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": RHO_P}}},
    })
    integ = scene.integrator()
    wall = [s for s in scene.shapes() if s.id() == "relay_wall"][0]
    laser = [e for e in scene.emitters() if e.id() == "laser"][0]
    params = mi.traverse(wall.sensor())

    def render(i, j, seed):
        nonlocal spp
        mitr.nlos.focus_emitter_at_relay_wall_pixel(mi.Point2f(i + 0.5, j + 0.5), wall, laser)
        _, tr = integ.render(scene, spp=spp, seed=seed)
        h = np.array(tr)  # (1, 1, bins, 3)
        return float(h[0, 0, : int(CUT / BIN), :].sum(axis=-1).mean() / 1.0), np.array(params["laser_target"]).ravel()

    render(0, 0, 1)  # Dr.Jit compiles its kernels
    todo = [(i, j) for i in range(0, res, stride) for j in range(0, res, stride)]
    # The time: every point with the same seed (one kernel, compiled above).
    t = time.perf_counter()
    for i, j in todo:
        render(i, j, 1)
    dt = time.perf_counter() - t
    n = len(todo)
    # The error: a seed per point (seeds far apart), against the reference's own seeds.
    pts, totals, refs = [], [], []
    for k, (i, j) in enumerate(todo):
        v, p = render(i, j, 1000003 * (k + 1))
        totals.append(v)
        pts.append(p.tolist())
    spp = ref_spp
    refs = [render(i, j, 7777777 + 1000003 * (k + 1))[0] for k, (i, j) in enumerate(todo)]
    json.dump({"time_measured": dt, "points_measured": n, "points": pts, "totals": totals, "refs": refs},
              sys.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--binary", default=os.path.join(ROOT, "build", "toftracer"))
    ap.add_argument("--res", type=int, default=32)
    ap.add_argument("--tof-spp", default="16,64,256")
    ap.add_argument("--mt-spp", type=int, default=32)
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--tof-ref-spp", type=int, default=4096)
    ap.add_argument("--tof-share", default="0.5,1", help="the camera's hiddensampling values to run")
    ap.add_argument("--mt-ref-spp", type=int, default=8192)
    ap.add_argument("--venv", default=DEFAULT_VENV)
    ap.add_argument("--json")
    ap.add_argument("--worker", nargs=4, type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(*a.worker)
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        _, ref = run_toftracer(a.binary, a.res, a.tof_ref_spp, tmp, seed=99)
        tof_shape = shape_error(ref, grid(a.res))
        for share in map(float, a.tof_share.split(",")):
            for spp in map(int, a.tof_spp.split(",")):
                dt, totals = run_toftracer(a.binary, a.res, spp, tmp, share=share)
                e = error(totals, ref)
                rows.append(dict(renderer=f"toftracer {share:g}", spp=spp, time=dt, err=e, eff=1.0 / (dt * e * e)))
    py = os.path.join(a.venv, "bin", "python")
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=LIBLLVM)
    r = subprocess.run([py, os.path.abspath(__file__), "--worker", str(a.res), str(a.mt_spp), str(a.stride),
                        str(a.mt_ref_spp)],
                       capture_output=True, text=True, env=env, check=True)
    m = json.loads(r.stdout.strip().splitlines()[-1])
    pts = np.array(m["points"])
    e = error(np.array(m["totals"]), np.array(m["refs"]))
    mt_shape = shape_error(np.array(m["refs"]), pts)
    # mitransient's projector is a point source of given irradiance at unit distance: the spot's
    # irradiance falls as cos(theta_l) / d_l^2, where Camera "nlos" delivers `power` to the spot.
    dl = np.array(LASER) - pts
    nl = np.linalg.norm(dl, axis=1)
    mt_shape_laser = shape_error(np.array(m["refs"]) / (dl[:, 2] / nl**3), pts)
    t_all = m["time_measured"] * a.res * a.res / m["points_measured"]
    rows.append(dict(renderer="mitransient", spp=a.mt_spp, time=t_all, err=e, eff=1.0 / (t_all * e * e),
                     time_measured=m["time_measured"], points_measured=m["points_measured"]))
    mt = rows[-1]["eff"]
    print(f"confocal {a.res}x{a.res}, small patch; error = RMS of total/ref - 1 over the scan points "
          f"(mitransient: {m['points_measured']} of them)")
    print(f"references against the small-patch formula's shape: toftracer {tof_shape:.4f}, mitransient {mt_shape:.4f}, "
          f"mitransient over its spot irradiance cos(theta_l)/d_l^2 {mt_shape_laser:.4f}")
    print(f"{'renderer':15s} {'spp':>5s} {'time s':>9s} {'error':>8s} {'eff':>10s} {'vs mitr':>8s}")
    for row in rows:
        print(f"{row['renderer']:15s} {row['spp']:5d} {row['time']:9.2f} {row['err']:8.4f} {row['eff']:10.3g} "
              f"{row['eff'] / mt:8.1f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "shape_error": {"toftracer": tof_shape, "mitransient": mt_shape,
                                                     "mitransient_over_cos_l_dl2": mt_shape_laser},
                       "mitransient_points": m["points"], "mitransient_refs": m["refs"]}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
