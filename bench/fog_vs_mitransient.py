#!/usr/bin/env python3
"""The corner in fog: toftracer against mitransient's transient_prbvolpath, interleaved in one run.

The scene is scenes/fog's: the shipped corner (100x100, point light at the camera,
three 6 m walls of reflectance 1, maxdepth 5, 0.1 m bins to 20 m as in
bench/vs_mitransient.py) with the homogeneous fog box of scenes/fog/media/fog_box.pbrt
(its sigma_a, sigma_s, g and box corners are read from that file, so both renderers
get the same numbers). toftracer reads the pbrt-v3 text (Include of that file);
Mitsuba gets a `cube` with a `null` BSDF and the box's homogeneous medium as its
interior (albedo sigma_s / sigma_t, HG phase g), transient_prbvolpath with
max_depth 6 (pbrt's maxdepth 5; both count medium vertices as bounces), box
temporal filter. The camera and light are outside the fog (mitransient cannot put
the sensor in a medium). The conventions that make the two frames equal
(near_clip, the handedness flip, box filters, the band mean of the light) are
bench/vs_mitransient.py's, whose helpers this script uses.

Reported (and written to --json with the command, the CPU model, the vector ISA,
the OpenCL device and the versions):
  agreement of the two references (toftracer --ref-spp, mitransient passes of 512
  spp adding up to --ref-spp): total energy (target within 1 %), each 1 m window
  of path length summed over the frame (target within 3 %; windows holding under
  0.5 % of the energy are listed but not held to it), 10x10-pixel blocks summed
  over all bins (target 3 % RMS), with each reference's own noise estimated from
  two half references;
  efficiency: for each --spp, --reps interleaved runs of each toftracer
  configuration and mitransient (a seed each), time, relative L2 error over all
  bins against that renderer's own reference (corrected for the reference's noise
  as bench/vs_mitransient.py does) and 1 / (t err^2), with its ratio to mitransient's.

Usage (the venv and libllvm19 are set up as bench/vs_mitransient.py does):
  python3 bench/fog_vs_mitransient.py --binary build/toftracer [--venv /tmp/mtv]
      [--spp 64,256] [--reps 2] [--ref-spp 2048] [--integrators tofpath,tofpath/sobol]
  python3 bench/fog_vs_mitransient.py --write-scene DIR      # the pbrt file toftracer renders
  python3 bench/fog_vs_mitransient.py --report bench/results/fog_vs_mitransient.json
"""
import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import vs_mitransient as vm  # noqa: E402  (the corner, its conventions, the set-up and the toftracer runner)

FOG_BOX = os.path.join(ROOT, "scenes", "fog", "media", "fog_box.pbrt")
WINDOW_M = 1.0
BLOCK = 10
MIN_WINDOW_SHARE = 0.005


def fog_parameters(path=FOG_BOX):
    """sigma_a, sigma_s (flat spectra), g and the box's corners from the scene file."""
    text = open(path).read()

    def flat(name):
        m = re.search(r'"spectrum %s"\s*\[\s*400\s+([0-9.eE+-]+)\s+1000\s+([0-9.eE+-]+)\s*\]' % name, text)
        if not m or m.group(1) != m.group(2):
            sys.exit(f"{path}: {name} is not a flat 400-1000 nm spectrum")
        return float(m.group(1))

    g = float(re.search(r'"float g"\s*\[\s*([0-9.eE+-]+)\s*\]', text).group(1))
    pts = [float(v) for v in re.search(r'"point P"\s*\[([^\]]*)\]', text).group(1).split()]
    xyz = [pts[k::3] for k in range(3)]
    return {"sigma_a": flat("sigma_a"), "sigma_s": flat("sigma_s"), "g": g,
            "lo": [min(c) for c in xyz], "hi": [max(c) for c in xyz]}


def pbrt_scene(config):
    """The fog corner in pbrt-v3 syntax; config: integrator[/sampler] as bench/vs_mitransient.py."""
    integrator, _, sampler = config.partition("/")
    v3 = {"tofpath": "pathtof", "tofbipath": "bdpttof", "tofdirect": "directtof"}.get(integrator, integrator)
    o, t, u = vm.CORNER_CAM["origin"], vm.CORNER_CAM["target"], vm.CORNER_CAM["up"]
    s = f"LookAt {o[0]} {o[1]} {o[2]} {t[0]} {t[1]} {t[2]} {u[0]} {u[1]} {u[2]}\n"
    s += f'Camera "perspective" "float fov" [{vm.CORNER_CAM["fov"]}]\n'
    s += (f'Film "histogram" "string filename" ["out.txt"] "integer xresolution" [{vm.RES}] '
          f'"integer yresolution" [{vm.RES}]\n  "float minL" [0] "float maxpathlength" [{vm.NBINS * vm.BINSIZE:g}] '
          f'"float binsize" [{vm.BINSIZE:g}]\n')
    s += f'Integrator "{v3}" "float lambdamax" [1000] "float lambdamin" [400] "integer maxdepth" [5]\n'
    s += f'Sampler "{sampler or "random"}" "integer pixelsamples" [16]\nWorldBegin\n'
    s += ('AttributeBegin\nLightSource "point" "point from" [2 2 2]\n'
          '  "spectrum I" [620 0 630 .5 632 1 634 .5 644 0] "spectrum scale" [400 20 1000 20]\nAttributeEnd\n')
    s += f'Include "{FOG_BOX}"\n'
    s += 'AttributeBegin\nMaterial "matte" "spectrum Kd" [400 1 1000 1]\n'
    for pts, idx in vm.CORNER_WALLS:
        s += vm.pbrt_mesh(pts, idx)
    s += "AttributeEnd\nWorldEnd\n"
    return s


# ----------------------------------------------------------------- the mitransient worker (runs in the venv)

def worker():
    """Reads JSON requests on stdin: {"spp", "seed", "out"} -> renders the fog corner, saves the
    (RES*RES, NBINS) transient (channel mean) as .npy, answers {"seconds"}; {"versions": 1}
    answers the versions."""
    import numpy as np
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    vm.worker_isa()
    import mitransient
    tmp = tempfile.mkdtemp(prefix="fog_mitr_")
    T = mi.ScalarTransform4f
    fog = fog_parameters()
    cam = vm.CORNER_CAM
    sigma_t = fog["sigma_a"] + fog["sigma_s"]
    centre = [(a + b) / 2 for a, b in zip(fog["lo"], fog["hi"])]
    half = [(b - a) / 2 for a, b in zip(fog["lo"], fog["hi"])]
    d = {"type": "scene",
         "integrator": {"type": "transient_prbvolpath", "max_depth": 6, "temporal_filter": "box"},
         "sensor": {"type": "perspective", "fov": cam["fov"], "fov_axis": "smaller", "near_clip": 1e-6,
                    "to_world": T().look_at(origin=list(cam["origin"]), target=list(cam["target"]),
                                            up=list(cam["up"])) @ T().scale([-1, 1, 1]),
                    "film": {"type": "transient_hdr_film", "width": vm.RES, "height": vm.RES,
                             "temporal_bins": vm.NBINS, "bin_width_opl": vm.BINSIZE, "start_opl": 0.0,
                             "rfilter": {"type": "box"}},
                    "sampler": {"type": "independent", "sample_count": 1}},
         "light": {"type": "point", "position": list(cam["origin"]),
                   "intensity": {"type": "rgb", "value": vm.CORNER_I}},
         "fog": {"type": "cube", "to_world": T().translate(centre) @ T().scale(half), "bsdf": {"type": "null"},
                 "interior": {"type": "homogeneous", "sigma_t": sigma_t,
                              "albedo": {"type": "rgb", "value": fog["sigma_s"] / sigma_t},
                              "phase": {"type": "hg", "g": fog["g"]}}}}
    for k, (pts, idx) in enumerate(vm.CORNER_WALLS):
        p = os.path.join(tmp, f"corner{k}.obj")
        vm.write_obj(p, pts, idx)
        d[f"wall{k}"] = {"type": "obj", "filename": p, "face_normals": True,
                         "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse",
                                                                 "reflectance": {"type": "rgb", "value": 1.0}}}}
    scene = mi.load_dict(d)
    for line in sys.stdin:
        req = json.loads(line)
        if "versions" in req:
            print(json.dumps({"mitsuba": mi.__version__, "mitransient": getattr(mitransient, "__version__", "?"),
                              "drjit": __import__("drjit").__version__}), flush=True)
            continue
        integ = scene.integrator()
        t0 = time.perf_counter()
        _, transient = integ.render(scene, seed=int(req["seed"]), spp=int(req["spp"]))
        arr = np.array(transient)  # forces evaluation: (height, width, bins, channels)
        secs = time.perf_counter() - t0
        np.save(req["out"], arr[..., :3].mean(axis=-1).reshape(vm.RES * vm.RES, vm.NBINS))
        print(json.dumps({"seconds": secs}), flush=True)


class Mitransient(vm.Mitransient):
    def __init__(self, venv):
        env = dict(os.environ, DRJIT_LIBLLVM_PATH=vm.LIBLLVM)
        self.p = subprocess.Popen([os.path.join(venv, "bin", "python"), os.path.abspath(__file__), "--worker"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)

    def versions(self):
        self.p.stdin.write(json.dumps({"versions": 1}) + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())


# ----------------------------------------------------------------- the comparison

def agreement(a, b, noise_a=None, noise_b=None):
    """a (toftracer) against b (mitransient), both (RES*RES, NBINS): energy, 1 m windows,
    10x10 blocks; noise_*: the same quantities' relative noise of each reference."""
    import numpy as np
    per = int(round(WINDOW_M / vm.BINSIZE))
    ea, eb = float(a.sum()), float(b.sum())
    wa = a.sum(axis=0).reshape(-1, per).sum(axis=1)
    wb = b.sum(axis=0).reshape(-1, per).sum(axis=1)
    n = vm.RES // BLOCK

    def blocks(x):
        return x.sum(axis=1).reshape(n, BLOCK, n, BLOCK).sum(axis=(1, 3)).ravel()

    ba, bb = blocks(a), blocks(b)
    lit = bb > 0
    rel_blocks = (ba[lit] - bb[lit]) / bb[lit]
    windows = []
    for k in range(len(wb)):
        share = float(wb[k] / eb) if eb else 0.0
        rel = float((wa[k] - wb[k]) / wb[k]) if wb[k] > 0 else None
        windows.append({"from_m": k * WINDOW_M, "to_m": (k + 1) * WINDOW_M, "share": share, "rel": rel})
    held = [w for w in windows if w["share"] >= MIN_WINDOW_SHARE]
    out = {"energy_toftracer": ea, "energy_mitransient": eb, "energy_rel": (ea - eb) / eb,
           "windows": windows, "windows_max_abs_rel": max(abs(w["rel"]) for w in held),
           "blocks_rms_rel": float(np.sqrt(np.mean(rel_blocks ** 2))), "blocks_max_abs_rel": float(np.abs(rel_blocks).max()),
           "blocks_lit": int(lit.sum()), "rel_l2_between_refs": float(np.linalg.norm(a - b) / np.linalg.norm(b))}
    out["pass"] = {"energy_1pct": abs(out["energy_rel"]) <= 0.01, "windows_3pct": out["windows_max_abs_rel"] <= 0.03,
                   "blocks_3pct_rms": out["blocks_rms_rel"] <= 0.03}
    return out


def half_noise(h1, h2):
    """Relative noise of the mean of two half references, per metric (energy, max window,
    block RMS): the half difference over the sum (the mean's error is |h1 - h2| / 2)."""
    import numpy as np
    m = (h1 + h2) / 2
    per = int(round(WINDOW_M / vm.BINSIZE))
    e = abs(float(h1.sum() - h2.sum())) / 2 / float(m.sum())
    w1, w2, wm = (x.sum(axis=0).reshape(-1, per).sum(axis=1) for x in (h1, h2, m))
    held = wm >= MIN_WINDOW_SHARE * wm.sum()
    n = vm.RES // BLOCK
    b1, b2, bm = (x.sum(axis=1).reshape(n, BLOCK, n, BLOCK).sum(axis=(1, 3)).ravel() for x in (h1, h2, m))
    lit = bm > 0
    return {"energy_rel": e, "windows_max_abs_rel": float(np.max(np.abs(w1 - w2)[held] / 2 / wm[held])),
            "blocks_rms_rel": float(np.sqrt(np.mean(((b1 - b2)[lit] / 2 / bm[lit]) ** 2)))}


def provenance(binary, command):
    cpu = "?"
    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name") and cpu == "?":
                    cpu = line.split(":", 1)[1].strip()
                if line.startswith("flags") and not flags:
                    flags = line
    except OSError:
        pass
    isa = "AVX-512" if " avx512f" in flags else "AVX2" if " avx2" in flags else "SSE/other"
    try:
        commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True).stdout.strip())
    except OSError:
        commit, dirty = "?", None
    return {"command": command, "cpu": cpu, "cores": os.cpu_count(), "isa": isa, "machine": platform.node(),
            "commit": commit, "dirty": dirty, "binary": os.path.abspath(binary),
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def main():
    if "--report" in sys.argv:
        with open(sys.argv[sys.argv.index("--report") + 1]) as f:
            res = json.load(f)
        print(json.dumps({k: res["agreement"][k] for k in ("energy_rel", "windows_max_abs_rel", "blocks_rms_rel",
                                                            "pass")}, indent=1))
        print(vm.report(res))
        return
    if "--worker" in sys.argv:
        worker()
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default=os.path.join(ROOT, "build", "toftracer"))
    ap.add_argument("--venv", default=vm.DEFAULT_VENV)
    ap.add_argument("--integrators", default="tofpath,tofpath/sobol")
    ap.add_argument("--spp", default="64,256")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--ref-spp", type=int, default=2048, help="each reference's samples (a multiple of 1024)")
    ap.add_argument("--write-scene", metavar="DIR")
    ap.add_argument("--isa", choices=vm.ISA_CHOICES, default="native",
                    help="avx2: both renderers' code generated for AVX2 on this CPU (vs_mitransient.apply_isa)")
    ap.add_argument("--json", default=os.path.join(ROOT, "bench", "results", "fog_vs_mitransient.json"))
    args = ap.parse_args()
    if args.write_scene:
        os.makedirs(args.write_scene, exist_ok=True)
        with open(os.path.join(args.write_scene, "fog_transient.pbrt"), "w") as f:
            f.write(pbrt_scene("tofpath"))
        return
    vm.setup(args.venv)
    isa_label = vm.apply_isa(args.isa, tempfile.gettempdir())
    import numpy as np
    spps = [int(s) for s in args.spp.split(",")]
    integrators = args.integrators.split(",")
    mt = Mitransient(args.venv)
    results = {"provenance": provenance(args.binary, " ".join([sys.executable] + sys.argv)), "fog": fog_parameters(),
               "spp": spps, "reps": args.reps, "ref_spp": args.ref_spp, "load_start": os.getloadavg()[0],
               "rows": [], "refs": {}}
    results["provenance"]["versions"] = mt.versions()
    if isa_label:
        results["provenance"]["isa"] = isa_label
    with tempfile.TemporaryDirectory(prefix="fog_mitr_") as tmp:
        files = {}
        for it in set(integrators) | {"tofpath"}:
            files[it] = os.path.join(tmp, f"fog_{it.replace('/', '_')}.pbrt")
            with open(files[it], "w") as f:
                f.write(pbrt_scene(it))
        out = os.path.join(tmp, "out.txt")
        npy = os.path.join(tmp, "out.npy")
        # The OpenCL device and kernel build, from one untimed run's statistics line.
        p = subprocess.run([args.binary, "--spp", "1", "--outfile", out, files["tofpath"]], capture_output=True, text=True)
        m = re.search(r" on (\S.*?), \d+ samples", p.stderr)
        results["provenance"]["device"] = m.group(1) if m else p.stderr.strip().splitlines()[-1:]
        for it in integrators:
            vm.run_tof(args.binary, files[it], out, 64, 1)  # warm the kernel caches (not timed)
        # References: two halves each (their difference is the reference's own noise).
        half = args.ref_spp // 2
        t_ref, halves_t = 0.0, []
        for k in range(2):
            t, _ = vm.run_tof(args.binary, files["tofpath"], out, half, 900 + k)
            t_ref += t
            halves_t.append(vm.read_histogram(out))
        passes = max(1, half // 512)
        t_mref, halves_m = 0.0, []
        for k in range(2):
            acc = np.zeros_like(halves_t[0])
            for j in range(passes):
                t_mref += mt.render("fog", min(512, half), 5000 + 100 * k + j, npy)
                acc += np.load(npy)
            halves_m.append(acc / passes)
        ref_tof = (halves_t[0] + halves_t[1]) / 2
        mref = (halves_m[0] + halves_m[1]) / 2
        agree = agreement(ref_tof, mref)
        agree["noise_toftracer_ref"] = half_noise(*halves_t)
        agree["noise_mitransient_ref"] = half_noise(*halves_m)
        results["agreement"] = agree
        results["refs"]["fog"] = {"toftracer_s": t_ref, "mitransient_s": t_mref, "sum_toftracer": float(ref_tof.sum()),
                                  "sum_mitransient": float(mref.sum()), "rel_l2_between_refs": agree["rel_l2_between_refs"]}
        print(f"references {args.ref_spp} spp: toftracer {t_ref:.1f} s, mitransient {t_mref:.1f} s; energy "
              f"{agree['energy_rel'] * 100:+.2f} %, worst 1 m window {agree['windows_max_abs_rel'] * 100:.2f} %, "
              f"10x10 blocks {agree['blocks_rms_rel'] * 100:.2f} % RMS (max {agree['blocks_max_abs_rel'] * 100:.2f} %); "
              f"reference noise (toftracer, mitransient): energy {agree['noise_toftracer_ref']['energy_rel'] * 100:.2f}, "
              f"{agree['noise_mitransient_ref']['energy_rel'] * 100:.2f} %, blocks "
              f"{agree['noise_toftracer_ref']['blocks_rms_rel'] * 100:.2f}, "
              f"{agree['noise_mitransient_ref']['blocks_rms_rel'] * 100:.2f} % RMS; pass {agree['pass']}", flush=True)
        for w in agree["windows"]:
            if w["share"] > 0:
                print(f"  window [{w['from_m']:4.1f}, {w['to_m']:4.1f}) m: {w['share'] * 100:6.2f} % of the energy, "
                      f"toftracer/mitransient - 1 = {w['rel'] * 100:+.2f} %", flush=True)
        for spp in spps:
            mt.render("fog", spp, 1, npy)  # JIT at this spp, not timed
            best, errs = {}, {}
            for rep in range(args.reps):
                seed = 100 + rep
                for it in integrators:
                    wall, prof = vm.run_tof(args.binary, files[it], out, spp, seed, profile=True)
                    m = re.search(r"^start-up\s+([0-9.]+) s", prof, re.M)
                    e = float(np.linalg.norm(vm.read_histogram(out) - ref_tof) / np.linalg.norm(ref_tof))
                    key = "toftracer " + it
                    errs.setdefault(key, []).append(e)
                    if key not in best or wall < best[key][0]:
                        best[key] = (wall, float(m.group(1)) if m else 0.0)
                    print(f"  {spp} spp rep {rep} {key}: {wall:.2f} s, err {e:.4f}", flush=True)
                secs = mt.render("fog", spp, seed, npy)
                e = float(np.linalg.norm(np.load(npy) - mref) / np.linalg.norm(mref))
                errs.setdefault("mitransient", []).append(e)
                if "mitransient" not in best or secs < best["mitransient"][0]:
                    best["mitransient"] = (secs, 0.0)
                print(f"  {spp} spp rep {rep} mitransient: {secs:.2f} s, err {e:.4f}", flush=True)
            for who, (t, startup) in best.items():
                e = float(np.sqrt(np.mean(np.square(errs[who]))))
                results["rows"].append({"scene": "fog", "spp": spp, "renderer": who, "seconds": t, "rel_l2": e,
                                        "rel_l2_reps": errs[who], "startup_seconds": startup})
    mt.close()
    results["load_end"] = os.getloadavg()[0]
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    tmp_json = args.json + ".tmp"
    with open(tmp_json, "w") as f:
        json.dump(results, f, indent=2)
    os.replace(tmp_json, args.json)
    print(vm.report(results))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
