#!/usr/bin/env python3
"""toftracer against mitransient (Mitsuba 3's transient renderer), interleaved in one run.

Renders the same scenes with both, alternating run by run, and reports for each
renderer, integrator and sample count the time, the relative L2 error of all
bins of all pixels against that renderer's own high-sample reference, and the
efficiency 1 / (time * err^2) with its ratio to mitransient's.

Scenes (generated here, the pbrt file and the Mitsuba dict from the same numbers):
  corner   the shipped corner frame: 100x100, point light, three 6 m walls
           with reflectance 1, tofpath maxdepth 5, 0.1 m bins to 20 m;
  cornell  a Cornell box transient: 100x100, a 2 m box with grey walls of flat
           reflectance (0.75, left 0.6, right 0.4) and two blocks, a one-sided
           area light under the ceiling, same integrator and bins;
  cornermetal  the corner with a rough metal floor, in pbrt-v3 syntax: the floor
           (z = 0, the wall under the camera's up vector z) pbrt-v3's
           Trowbridge-Reitz metal, alpha 0.1 (remaproughness false), constant
           eta 0.2 and k 3.0 (FrConductor's normal-incidence reflectance
           ((eta-1)^2 + k^2) / ((eta+1)^2 + k^2) = 0.9234 at every wavelength);
           Mitsuba's roughconductor, ggx, alpha 0.1, the same eta and k (its
           exact complex conductor Fresnel, like FrConductor). The other two
           walls are matte with reflectance 1, light, camera and bins as in the
           corner. One difference remains: pbrt-v3's masking-shadowing is the
           height-correlated 1 / (1 + Lambda(wo) + Lambda(wi)), Mitsuba's the
           separable G1(wo) G1(wi); they differ by Lambda(wo) Lambda(wi), under
           1e-3 of the floor's radiance at alpha 0.1 up to 80 degrees.
Spectra are flat, so both renderers compute the same thing (toftracer traces one
band; Mitsuba's RGB channels are equal); the script checks that the two
references agree.

toftracer runs as tofpath with the random sampler (the same estimator as
mitransient's transient_path with its independent sampler), tofpath with the
sobol sampler (padded Owen-scrambled Sobol' over every dimension) and
tofbipath; all against toftracer's tofpath reference (the same expectation).
A configuration's "@schedule" tail (tofpath@fused) renders it with
--schedule fused (the per-path scalar kernel) instead of the default
(auto: the lanes kernel on CPUs for the three scenes); the profile's kernel
line of each configuration is kept in the JSON ("kernels").

Matching conventions (issue 8): mitransient starts camera rays on the near
plane, so near_clip = 1e-6; pbrt is left-handed, so the sensor's look_at is
followed by scale(-1, 1, 1); pbrt's maxdepth 5 is Mitsuba's max_depth 6; box
pixel filter, box temporal filter. mitransient's time is the render call of a
warm scene (its JIT kernels compiled by an untimed call at the same spp),
toftracer's the wall time of the whole process with cached kernels (start-up,
output file and all); the last column leaves toftracer's start-up (process
start to its first kernel launch, from --profile) out, as mitransient's timing
leaves out its scene load and JIT. The efficiency ratio is the whole process's. References: toftracer 4096 spp; mitransient 8 passes of
512 spp with different seeds. Each renderer's time is its fastest rep's and its
error the RMS over all reps (a seed each), not the fastest rep's own error (the
Cornell box's error varies 0.042-0.048 by seed). Errors are corrected for the
reference's own noise (err * sqrt(N_ref / (N + N_ref))).

Set-up (--setup, or automatically when the venv is missing): apt-get install
libllvm19 (Dr.Jit's LLVM backend crashes with Debian's LLVM 14/15: "Cannot
select fminimum"), a venv at ~/.cache/toftracer-bench/mitransient-venv (or
--venv) and pip install mitransient there. Nothing of it enters the product
or CI.

Usage:
  python3 bench/vs_mitransient.py --binary build/toftracer [--spp 256,1024] [--reps 2]
      [--scenes corner,cornell] [--integrators tofpath,tofpath/sobol,tofbipath] [--ref-spp 4096]
  python3 bench/vs_mitransient.py --write-scenes DIR   # the pbrt files, for looking at them
  python3 bench/vs_mitransient.py --report bench/results/vs_mitransient.json   # the table again
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_VENV = os.path.expanduser("~/.cache/toftracer-bench/mitransient-venv")
LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
RES = 100
NBINS = 200
BINSIZE = 0.1

# ----------------------------------------------------------------- scenes

CORNER_WALLS = [
    ([6, 0, 0, 6, 6, 0, 0, 6, 0, 0, 0, 0], [0, 1, 2, 0, 2, 3]),
    ([0, 0, 6, 0, 0, 0, 0, 6, 0, 0, 6, 6], [0, 1, 2, 0, 2, 3]),
    ([6, 0, 6, 6, 0, 0, 0, 0, 0, 0, 0, 6], [0, 1, 2, 0, 2, 3]),
]


def quad(p0, p1, p2, p3):
    return (list(p0) + list(p1) + list(p2) + list(p3), [0, 1, 2, 0, 2, 3])


def box(lo, hi):
    """A closed axis-aligned box as one mesh (outward normals)."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0), (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (3, 7, 6, 2), (0, 4, 7, 3), (1, 2, 6, 5)]
    idx = []
    for a, b, c, d in faces:
        idx += [a, b, c, a, c, d]
    return ([c for p in v for c in p], idx)


def cornell_geometry():
    """(name, points, indices, reflectance) of the Cornell box; the light separately."""
    L, H = 1.0, 2.0
    meshes = [
        ("floor", quad((-L, 0, -L), (-L, 0, L), (L, 0, L), (L, 0, -L)), 0.75),
        ("ceiling", quad((-L, H, -L), (L, H, -L), (L, H, L), (-L, H, L)), 0.75),
        ("back", quad((-L, 0, -L), (L, 0, -L), (L, H, -L), (-L, H, -L)), 0.75),
        ("left", quad((-L, 0, -L), (-L, H, -L), (-L, H, L), (-L, 0, L)), 0.6),
        ("right", quad((L, 0, -L), (L, 0, L), (L, H, L), (L, H, -L)), 0.4),
        ("short", box((0.05, 0.0, 0.0), (0.65, 0.6, 0.6)), 0.75),
        ("tall", box((-0.7, 0.0, -0.6), (-0.1, 1.2, 0.0)), 0.75),
    ]
    a, h = 0.25, 1.99
    light = quad((-a, h, -a), (a, h, -a), (a, h, a), (-a, h, a))  # normal -y (down)
    return meshes, light


CORNER_CAM = dict(origin=(2, 2, 2), target=(0, 0.5, 1), up=(0, 0, 1), fov=60)
CORNELL_CAM = dict(origin=(0, 1, 3.9), target=(0, 1, 0), up=(0, 1, 0), fov=40)
METAL_ETA, METAL_K, METAL_ALPHA = 0.2, 3.0, 0.1
CORNER_I = 8.0 / 600.0 * 20.0  # band mean of the corner's I (620-644 nm triangle, area 8) x scale 20
CORNELL_L = 10.0


def pbrt_mesh(pts, idx):
    return ('Shape "trianglemesh" "point P" [' + " ".join(f"{v:g}" for v in pts) + '] "integer indices" [' +
            " ".join(str(i) for i in idx) + "]\n")


def pbrt_scene(name, config):
    """config: integrator, or integrator/sampler (tofpath/sobol), maybe with an
    @schedule tail (toftracer's command line, not the scene)."""
    integrator, _, sampler = config.split("@")[0].partition("/")
    sampler = sampler or "random"
    v3 = name == "cornermetal"  # pbrt-v3 syntax: pbrt-v3's Trowbridge-Reitz metal
    cam = CORNELL_CAM if name == "cornell" else CORNER_CAM
    o, t, u = cam["origin"], cam["target"], cam["up"]
    s = f"LookAt {o[0]} {o[1]} {o[2]} {t[0]} {t[1]} {t[2]} {u[0]} {u[1]} {u[2]}\n"
    s += f'Camera "perspective" "float fov" [{cam["fov"]}]\n'
    s += (f'Film "histogram" "string filename" ["out.txt"] "integer xresolution" [{RES}] "integer yresolution" [{RES}]\n'
          f'  "float minimumL" [0] "float range" [{NBINS * BINSIZE:g}] "float binsize" [{BINSIZE:g}]\n')
    if v3:  # pbrt-v3's names of the same integrators
        integrator = {"tofpath": "pathtof", "tofdirect": "directtof", "tofbipath": "bdpttof"}.get(integrator, integrator)
    s += f'{"Integrator" if v3 else "SurfaceIntegrator"} "{integrator}" "float lambdamax" [1000] "float lambdamin" [400] "integer maxdepth" [5]\n'
    s += f'Sampler "{sampler}" "integer pixelsamples" [16]\nWorldBegin\n'
    if name == "corner":
        s += ('LightSource "point" "point from" [2 2 2]\n'
              '  "spectrum I" [620 0 630 .5 632 1 634 .5 644 0] "spectrum scale" [400 20 1000 20]\n'
              'Material "uber" "spectrum Kd" [400 1 1000 1] "spectrum Ks" [400 0 1000 0] "spectrum Kr" [400 0 1000 0]\n')
        for pts, idx in CORNER_WALLS:
            s += pbrt_mesh(pts, idx)
    elif name == "cornermetal":
        s += ('LightSource "point" "point3 from" [2 2 2]\n'
              '  "spectrum I" [620 0 630 .5 632 1 634 .5 644 0] "spectrum scale" [400 20 1000 20]\n')
        for k, (pts, idx) in enumerate(CORNER_WALLS):
            if k == 0:  # the floor, z = 0, normal +z
                mat = (f'Material "metal" "bool remaproughness" "false" "float roughness" [{METAL_ALPHA:g}]\n'
                       f'  "spectrum eta" [400 {METAL_ETA:g} 1000 {METAL_ETA:g}] "spectrum k" [400 {METAL_K:g} 1000 {METAL_K:g}]\n')
            else:
                mat = 'Material "matte" "spectrum Kd" [400 1 1000 1]\n'
            s += "AttributeBegin\n" + mat + pbrt_mesh(pts, idx).replace('"point P"', '"point3 P"') + "AttributeEnd\n"
    else:
        meshes, light = cornell_geometry()
        for _, (pts, idx), kd in meshes:
            s += f'AttributeBegin\nMaterial "matte" "spectrum Kd" [400 {kd} 1000 {kd}]\n' + pbrt_mesh(pts, idx) + "AttributeEnd\n"
        s += (f'AttributeBegin\nAreaLightSource "diffuse" "spectrum L" [400 {CORNELL_L} 1000 {CORNELL_L}]\n'
              'Material "matte" "spectrum Kd" [400 0 1000 0]\n' + pbrt_mesh(*light) + "AttributeEnd\n")
    s += "WorldEnd\n"
    return s


def write_obj(path, pts, idx):
    with open(path, "w") as f:
        for k in range(0, len(pts), 3):
            f.write(f"v {pts[k]:g} {pts[k + 1]:g} {pts[k + 2]:g}\n")
        for k in range(0, len(idx), 3):
            f.write(f"f {idx[k] + 1} {idx[k + 1] + 1} {idx[k + 2] + 1}\n")


# ----------------------------------------------------------------- code generation for another vector ISA

# --isa avx2 runs both renderers' code generated for AVX2 on a machine that also
# has AVX-512 (the same cores, another instruction set): PoCL builds toftracer's
# kernels with its AVX2 kernel library for -target-cpu haswell (POCL_KERNELLIB_NAME,
# POCL_LLVM_CPU_NAME; the device then reports "pthread-haswell", and toftracer keeps
# those binaries in their own cache), and the mitransient worker sets Dr.Jit's LLVM
# target to haswell, 8 lanes, without AVX-512 (jit_llvm_set_target, before its first
# kernel). An AVX2-only CPU (Zen 2/3, Haswell..Skylake client) has its own speeds:
# this measures the two renderers' code for that ISA, on this machine's cores.
ISA_CHOICES = ("native", "avx2")
AVX2_FEATURES = ("+avx,+avx2,+fma,+f16c,+bmi,+bmi2,+lzcnt,+popcnt,+movbe,+sse4.2,+sse4.1,+ssse3,+sse3,+sse2,"
                 "+sse,+cx16,-avx512f,-avx512dq,-avx512bw,-avx512vl,-avx512cd")


def apply_isa(isa, cache_root):
    """Sets the environment both renderers inherit for --isa (TOF_BENCH_ISA tells the
    mitransient worker); returns the ISA label for the results' provenance."""
    if isa == "native":
        return None
    os.environ.update(POCL_KERNELLIB_NAME="avx2", POCL_LLVM_CPU_NAME="haswell", TOF_BENCH_ISA="avx2",
                      TOF_CACHE_DIR=os.path.join(cache_root, "toftracer-avx2-kernels"))
    return "AVX2 (code generated for haswell on this CPU)"


def worker_isa():
    """In the mitransient worker, after mi.set_variant: Dr.Jit's LLVM target for TOF_BENCH_ISA."""
    if os.environ.get("TOF_BENCH_ISA") != "avx2":
        return
    import ctypes
    import drjit as dr
    lib = ctypes.CDLL(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so"))
    set_target = lib._Z19jit_llvm_set_targetPKcS0_j  # jit_llvm_set_target(const char*, const char*, uint32_t)
    set_target.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint]
    set_target(b"haswell", AVX2_FEATURES.encode(), 8)
    cpu = lib._Z19jit_llvm_target_cpuv
    cpu.restype = ctypes.c_char_p
    if cpu() != b"haswell":
        sys.exit("could not set Dr.Jit's LLVM target to haswell")


# ----------------------------------------------------------------- the mitransient worker (runs in the venv)

def worker():
    """Reads JSON requests on stdin: {"scene", "spp", "seed", "out"} -> renders, saves
    the (RES*RES, NBINS) transient (channel mean) as .npy, answers {"seconds"}."""
    import numpy as np
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    worker_isa()
    import mitransient  # noqa: F401  (registers the plugins)
    tmp = tempfile.mkdtemp(prefix="vs_mitr_")
    T = mi.ScalarTransform4f

    def sensor(cam):
        return {"type": "perspective", "fov": cam["fov"], "fov_axis": "smaller", "near_clip": 1e-6,
                "to_world": T().look_at(origin=list(cam["origin"]), target=list(cam["target"]), up=list(cam["up"]))
                @ T().scale([-1, 1, 1]),
                "film": {"type": "transient_hdr_film", "width": RES, "height": RES, "temporal_bins": NBINS,
                         "bin_width_opl": BINSIZE, "start_opl": 0.0, "rfilter": {"type": "box"}},
                "sampler": {"type": "independent", "sample_count": 1}}

    def diffuse(r):
        return {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": r}}}

    scenes = {}

    def load(name):
        if name in scenes:
            return scenes[name]
        d = {"type": "scene", "integrator": {"type": "transient_path", "max_depth": 6, "temporal_filter": "box"}}
        if name in ("corner", "cornermetal"):
            d["sensor"] = sensor(CORNER_CAM)
            d["light"] = {"type": "point", "position": [2.0, 2.0, 2.0], "intensity": {"type": "rgb", "value": CORNER_I}}
            for k, (pts, idx) in enumerate(CORNER_WALLS):
                p = os.path.join(tmp, f"corner{k}.obj")
                write_obj(p, pts, idx)
                bsdf = diffuse(1.0)
                if name == "cornermetal" and k == 0:  # the floor: pbrt-v3's metal (see the docstring)
                    bsdf = {"type": "twosided", "bsdf": {"type": "roughconductor", "distribution": "ggx",
                                                         "alpha": METAL_ALPHA, "eta": METAL_ETA, "k": METAL_K}}
                d[f"wall{k}"] = {"type": "obj", "filename": p, "face_normals": True, "bsdf": bsdf}
        else:
            d["sensor"] = sensor(CORNELL_CAM)
            meshes, light = cornell_geometry()
            for mname, (pts, idx), kd in meshes:
                p = os.path.join(tmp, f"cornell_{mname}.obj")
                write_obj(p, pts, idx)
                d[mname] = {"type": "obj", "filename": p, "face_normals": True, "bsdf": diffuse(kd)}
            p = os.path.join(tmp, "cornell_light.obj")
            write_obj(p, *light)
            d["light"] = {"type": "obj", "filename": p, "face_normals": True, "bsdf": diffuse(0.0),
                          "emitter": {"type": "area", "radiance": {"type": "rgb", "value": CORNELL_L}}}
        scenes[name] = mi.load_dict(d)
        return scenes[name]

    for line in sys.stdin:
        req = json.loads(line)
        scene = load(req["scene"])
        integ = scene.integrator()
        t0 = time.perf_counter()
        _, transient = integ.render(scene, seed=int(req["seed"]), spp=int(req["spp"]))
        arr = np.array(transient)  # forces evaluation: (height, width, bins, channels)
        secs = time.perf_counter() - t0
        h = arr[..., :3].mean(axis=-1).reshape(RES * RES, NBINS)
        np.save(req["out"], h)
        print(json.dumps({"seconds": secs, "shape": list(arr.shape)}), flush=True)


class Mitransient:
    def __init__(self, venv):
        env = dict(os.environ, DRJIT_LIBLLVM_PATH=LIBLLVM)
        self.p = subprocess.Popen([os.path.join(venv, "bin", "python"), os.path.abspath(__file__), "--worker"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)

    def render(self, scene, spp, seed, out):
        self.p.stdin.write(json.dumps({"scene": scene, "spp": spp, "seed": seed, "out": out}) + "\n")
        self.p.stdin.flush()
        line = self.p.stdout.readline()
        if not line:
            sys.exit("the mitransient worker died")
        return json.loads(line)["seconds"]

    def close(self):
        self.p.stdin.close()
        self.p.wait()


# ----------------------------------------------------------------- set-up

def setup(venv):
    if not os.path.exists(LIBLLVM):
        if os.geteuid() != 0:
            sys.exit(f"{LIBLLVM} is missing: install Debian's libllvm19 (apt-get install libllvm19) as root")
        subprocess.run(["apt-get", "update", "-qq"], check=True)
        subprocess.run(["apt-get", "install", "-y", "-qq", "libllvm19"], check=True)
    if not os.path.exists(os.path.join(venv, "bin", "python")):
        os.makedirs(os.path.dirname(venv), exist_ok=True)
        subprocess.run([sys.executable, "-m", "venv", venv], check=True)
    r = subprocess.run([os.path.join(venv, "bin", "python"), "-c", "import mitransient"], capture_output=True)
    if r.returncode != 0:
        subprocess.run([os.path.join(venv, "bin", "pip"), "install", "-q", "mitransient"], check=True)


# ----------------------------------------------------------------- toftracer side

def read_histogram(path):
    """All bins of all pixels as a (RES * RES, NBINS) array, rows in raster order."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
    import toftracer  # the source tree's package (not in the mitransient venv: imported here)
    return toftracer.read_text(path, shape=(RES, RES), binsize=BINSIZE, nbins=NBINS).data.reshape(RES * RES, NBINS)


def run_tof(binary, scene, out, spp, seed, profile=False, config=""):
    """config's @schedule tail, if any, becomes --schedule."""
    cmd = [binary, "--quiet", "--spp", str(spp), "--seed", str(seed), "--outfile", out, scene]
    if "@" in config:
        cmd[1:1] = ["--schedule", config.split("@", 1)[1]]
    if profile:
        cmd.insert(1, "--profile")
    # A fresh output, as a batch writes (autogenerate.py removes the old one first): on this
    # host's file system (mounted with discard) replacing the last run's 21 MB text freed its
    # blocks inside the rename, 13-18 ms a run.
    if os.path.exists(out):
        os.unlink(out)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    return wall, p.stdout


def corrected(results):
    """Each row of a results JSON with its error corrected for the reference's
    noise ("ec"), its efficiency 1 / (t ec^2) ("eff"), the same without
    toftracer's start-up ("eff_run", None where it was not measured) and its
    efficiency over mitransient's in the same scene and spp ("ratio").
    toftracer's reference noise is subtracted as a variance estimated from
    its random-sampler tofpath run at the same spp (err^2 = c/N + c/N_ref, so
    the reference's share is err^2 N / (N + N_ref)); this also holds for
    sobol and tofbipath runs, whose own variance is not c/N. mitransient's
    runs are independent samples against its own reference:
    err * sqrt(N_ref / (N + N_ref))."""
    nref = results["ref_spp"]
    rows = results["rows"]
    out = []
    keys = sorted({(r["scene"], r["spp"]) for r in rows}, key=lambda k: (k[0] != "corner", k[1]))
    for sc, spp in keys:
        group = [r for r in rows if r["scene"] == sc and r["spp"] == spp]
        base = [r for r in group if r["renderer"] == "toftracer tofpath"]
        ref_var = base[0]["rel_l2"] ** 2 * spp / (spp + nref) if base else 0.0
        done = []
        for r in group:
            if r["renderer"] == "mitransient":
                ec = r["rel_l2"] * (nref / (spp + nref)) ** 0.5
            else:
                ec = max(r["rel_l2"] ** 2 - ref_var, 1e-12) ** 0.5
            t_run = r["seconds"] - r.get("startup_seconds", 0.0)  # the like-for-like time
            done.append(dict(r, ec=ec, eff=1.0 / (r["seconds"] * ec * ec),
                             eff_run=1.0 / (t_run * ec * ec) if "startup_seconds" in r else None))
        em = [d for d in done if d["renderer"] == "mitransient"][0]
        for d in done:
            d["ratio"] = d["eff"] / em["eff"]
            d["ratio_run"] = d["eff_run"] / em["eff"] if d["eff_run"] is not None else None
        out += done
    return out


def report(results):
    """Markdown table of a results JSON (errors corrected as corrected() says)."""
    lines = ["| scene | spp | renderer | time [s] | rel. L2 | corrected | efficiency 1/(t err^2) | x mitransient "
             "| x mitransient, start-up left out |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for d in corrected(results):
        like = f"{d['ratio_run']:.2f}" if d["ratio_run"] is not None else "–"
        lines.append(f"| {d['scene']} | {d['spp']} | {d['renderer']} | {d['seconds']:.2f} | {d['rel_l2']:.4f} | "
                     f"{d['ec']:.4f} | {d['eff']:.1f} | {d['ratio']:.2f} | {like} |")
    return "\n".join(lines)


def main():
    if "--report" in sys.argv:
        with open(sys.argv[sys.argv.index("--report") + 1]) as f:
            print(report(json.load(f)))
        return
    if "--worker" in sys.argv:
        worker()
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default=os.path.join(ROOT, "build", "toftracer"))
    ap.add_argument("--venv", default=DEFAULT_VENV)
    ap.add_argument("--setup", action="store_true", help="only set up libllvm19 and the venv")
    ap.add_argument("--scenes", default="corner,cornell")
    ap.add_argument("--integrators", default="tofpath,tofpath/sobol,tofbipath",
                    help="toftracer configurations: integrator[/sampler] (default sampler random)")
    ap.add_argument("--spp", default="256,1024")
    ap.add_argument("--cornell-spp", default=None, help="sample counts for the Cornell box (default: --spp)")
    ap.add_argument("--reps", type=int, default=2, help="interleaved repetitions of each timed run, each its own seed (the fastest time counts, with the RMS of the reps' errors)")
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--write-scenes", metavar="DIR", help="write the pbrt scenes to DIR and stop")
    ap.add_argument("--isa", choices=ISA_CHOICES, default="native",
                    help="avx2: both renderers' code generated for AVX2 on this CPU (apply_isa)")
    ap.add_argument("--json", default=os.path.join(ROOT, "bench", "results", "vs_mitransient.json"))
    args = ap.parse_args()
    if args.write_scenes:
        os.makedirs(args.write_scenes, exist_ok=True)
        for sc in ("corner", "cornell", "cornermetal"):
            with open(os.path.join(args.write_scenes, f"{sc}_transient.pbrt"), "w") as f:
                f.write(pbrt_scene(sc, "tofpath"))
        return
    setup(args.venv)
    if args.setup:
        return
    isa_label = apply_isa(args.isa, tempfile.gettempdir())
    import numpy as np
    spps = [int(s) for s in args.spp.split(",")]
    scenes = args.scenes.split(",")
    integrators = args.integrators.split(",")
    mt = Mitransient(args.venv)
    def sh(*cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT).stdout.strip()
        except OSError:
            return None
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), None)
    flags = next((l.split(":", 1)[1].split() for l in open("/proc/cpuinfo") if l.startswith("flags")), [])
    provenance = {"command": " ".join(["python3"] + sys.argv), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                  "commit": sh("git", "rev-parse", "--short", "HEAD"), "dirty": bool(sh("git", "status", "--porcelain", "--untracked-files=no")),
                  "binary": os.path.abspath(args.binary), "cpu": cpu, "vcpus": os.cpu_count(),
                  "isa": isa_label or ("AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "other"),
                  "mitransient": sh(os.path.join(args.venv, "bin", "python"), "-c",
                                    "import importlib.metadata as m; print('mitransient', m.version('mitransient'), 'mitsuba', m.version('mitsuba'))")}
    results = {"provenance": provenance, "kernels": {}, "spp": spps, "cornell_spp": args.cornell_spp, "reps": args.reps, "load_start": os.getloadavg()[0], "ref_spp": args.ref_spp, "rows": [], "refs": {}}
    with tempfile.TemporaryDirectory(prefix="vs_mitr_") as tmp:
        files = {}
        for sc in scenes:
            for it in set(integrators) | {"tofpath"}:
                p = os.path.join(tmp, f"{sc}_{it.replace('/', '_').replace('@', '_')}.pbrt")
                with open(p, "w") as f:
                    f.write(pbrt_scene(sc, it))
                files[(sc, it)] = p
        out = os.path.join(tmp, "out.txt")
        npy = os.path.join(tmp, "out.npy")
        # The OpenCL device, from toftracer's summary line ("on DEVICE").
        p = subprocess.run([args.binary, "--spp", "1", "--outfile", out, files[(scenes[0], "tofpath")]],
                           capture_output=True, text=True)
        m = re.search(r" on (.+?), \d+ samples", p.stdout + p.stderr)
        provenance["opencl_device"] = m.group(1) if m else None
        refs = {}
        for sc in scenes:
            for it in integrators:
                # Warm the kernel caches, not timed: at 64 spp, since PoCL compiles
                # another variant of each kernel for the large grids of full batches
                # (a 1-spp warm-up left 3-5 s of compilation in the first timed run).
                _, prof = run_tof(args.binary, files[(sc, it)], out, 64, 1, profile=True, config=it)
                # The profile's kernel rows: between start-up and the kernels' sum.
                rows = prof.splitlines()
                first = next((i for i, l in enumerate(rows) if l.startswith("start-up")), len(rows))
                kline = [" ".join(l.split()) for l in rows[first + 1:] if l.strip() and not l.startswith("kernels (sum)")]
                kline = kline[:next((i for i, l in enumerate(kline) if l.startswith("host ") or l.startswith("outside")), len(kline))]
                results["kernels"][f"{sc} {it}"] = kline[:3]
                print(f"{sc} {it}: {kline[:1]}", flush=True)
            t_ref, _ = run_tof(args.binary, files[(sc, "tofpath")], out, args.ref_spp, 999)
            ref_tof = read_histogram(out)
            passes = max(1, args.ref_spp // 512)
            mref = np.zeros_like(ref_tof)
            t_mref = 0.0
            mpasses = []
            for k in range(passes):
                t_mref += mt.render(sc, min(512, args.ref_spp), 5000 + k, npy)
                mpasses.append(np.load(npy))
                mref += mpasses[-1]
            mref /= passes

            def pass_noise(f):
                """The relative L2 noise of mitransient's reference (the passes' mean),
                from the spread of its passes, of f(image)."""
                if passes < 2:
                    return None
                m = f(mref)
                return float(np.sqrt(sum(np.sum((f(q) - m) ** 2) for q in mpasses) / (passes * (passes - 1))) /
                             np.linalg.norm(m))
            cross = float(np.linalg.norm(ref_tof - mref) / np.linalg.norm(mref))
            # The time-integrated (steady-state) images: far less noise per
            # pixel than the bins, so a bias shows here first.
            st, sm = ref_tof.sum(axis=1), mref.sum(axis=1)
            cross_steady = float(np.linalg.norm(st - sm) / np.linalg.norm(sm))
            # Two references of equal noise (the same estimator, the same spp)
            # differ by sqrt(2) times either's noise where they agree in mean.
            noise_bins, noise_steady = pass_noise(lambda a: a), pass_noise(lambda a: a.sum(axis=1))
            refs[sc] = (ref_tof, mref)
            results["refs"][sc] = {"toftracer_s": t_ref, "mitransient_s": t_mref, "sum_toftracer": float(ref_tof.sum()),
                                   "sum_mitransient": float(mref.sum()), "rel_l2_between_refs": cross,
                                   "rel_l2_steady_between_refs": cross_steady,
                                   "mitransient_ref_noise": noise_bins, "mitransient_ref_noise_steady": noise_steady}
            print(f"{sc}: references {args.ref_spp} spp: toftracer {t_ref:.1f} s (sum {ref_tof.sum():.6g}), "
                  f"mitransient {t_mref:.1f} s (sum {mref.sum():.6g}); rel. L2 between them {cross:.4f} "
                  f"(time-integrated images {cross_steady:.4f}); "
                  f"mitransient's reference noise from its passes x sqrt(2): {noise_bins * 2 ** .5 if noise_bins else 0:.4f} "
                  f"({noise_steady * 2 ** .5 if noise_steady else 0:.4f})", flush=True)
        for sc in scenes:
            ref_tof, mref = refs[sc]
            for spp in (spps if sc != "cornell" or not args.cornell_spp else [int(v) for v in args.cornell_spp.split(",")]):
                mt.render(sc, spp, 1, npy)  # JIT compile at this spp; not timed
                # Each renderer's time is its fastest rep's; its error the RMS over
                # all reps (each rep its own seed). The fastest rep's own error
                # paired with its time moved the Cornell box's ratio from 1.90 to
                # 3.12 between two runs (its error varies 0.042-0.048 by seed).
                best, errs = {}, {}
                for rep in range(args.reps):
                    seed = 100 + rep
                    for it in integrators:
                        # --profile for its start-up row (process start to the first
                        # launch): the like-for-like column leaves it out, as
                        # mitransient's timing leaves out its scene load and JIT.
                        wall, prof = run_tof(args.binary, files[(sc, it)], out, spp, seed, profile=True, config=it)
                        m = re.search(r"^start-up\s+([0-9.]+) s", prof, re.M)
                        startup = float(m.group(1)) if m else 0.0
                        h = read_histogram(out)
                        e = float(np.linalg.norm(h - ref_tof) / np.linalg.norm(ref_tof))
                        key = "toftracer " + it
                        errs.setdefault(key, []).append(e)
                        if key not in best or wall < best[key][0]:
                            best[key] = (wall, e, startup)
                        print(f"  {sc} {spp} spp rep {rep} {key}: {wall:.2f} s (start-up {startup:.2f} s), err {e:.4f}",
                              flush=True)
                    secs = mt.render(sc, spp, seed, npy)
                    e = float(np.linalg.norm(np.load(npy) - mref) / np.linalg.norm(mref))
                    errs.setdefault("mitransient", []).append(e)
                    if "mitransient" not in best or secs < best["mitransient"][0]:
                        best["mitransient"] = (secs, e, 0.0)
                    print(f"  {sc} {spp} spp rep {rep} mitransient: {secs:.2f} s, err {e:.4f}", flush=True)
                for who in best:
                    t, _, startup = best[who]
                    best[who] = (t, float(np.sqrt(np.mean(np.square(errs[who])))), startup)
                corr = np.sqrt(args.ref_spp / (spp + args.ref_spp))
                eff_m = 1.0 / (best["mitransient"][0] * (best["mitransient"][1] * corr) ** 2)
                for who, (t, e, startup) in best.items():
                    ec = e * corr
                    eff = 1.0 / (t * ec * ec)
                    row = {"scene": sc, "spp": spp, "renderer": who, "seconds": t, "rel_l2": e, "rel_l2_corrected": ec,
                           "rel_l2_reps": errs[who], "efficiency": eff, "ratio_to_mitransient": eff / eff_m,
                           "startup_seconds": startup}
                    results["rows"].append(row)
                    print(f"{sc:8s} {spp:5d} spp  {who:22s} {t:7.2f} s  err {ec:.4f}  efficiency {eff:9.2f}  "
                          f"x{eff / eff_m:.2f} of mitransient", flush=True)
        # The 128-spp corner's profile: time outside the kernels.
        if "corner" in scenes:
            _, prof = run_tof(args.binary, files[("corner", "tofpath")], out, 128, 7, profile=True)
            results["corner_128spp_profile"] = prof
            print(prof)
    mt.close()
    results["load_end"] = os.getloadavg()[0]
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(results, f, indent=2)
    print(report(results))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
