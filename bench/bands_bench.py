#!/usr/bin/env python3
"""Spectral bands benchmark: what the fixed-band choice costs and how exact it is.

toftracer carries spectra as N equal bands over [lambdamin, lambdamax] (--nbands),
each the exact mean of the spectrum over its band, and a ToF film receives the
mean over the bands. Products of spectra along a path (emitter x reflectances)
are then products of band means, which differ from the band mean of the
product: that is the only error bands add, and it shrinks as bands narrow.
There is no spectral noise (hero-wavelength sampling would add some to every
path).

This renders the shipped Cornell box (rgb reflectances and emitter upsampled
with Smits' basis; every spectrum varies) into a one-bin-per-pixel histogram
(the band-mean radiance of each pixel) with `tofpath` maxdepth 2 — Russian
roulette starts at the third vertex, so every band count traces exactly the
same paths with the same seed and differences are the spectral discretization
alone — for N = 1 ... 128 bands against N = 256, over the ToF default band
400-1000 nm. It reports the relative L2 error of all pixels and the render
time the binary states, and writes bench/results/bands_bench.json.

Usage: bench/bands_bench.py [--binary build/toftracer] [--res 64] [--spp 16]
"""
import argparse
import json
import os
import re
import subprocess
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scene_text(res, spp):
    src = open(os.path.join(ROOT, "scenes", "cornellbox", "cornellbox.pbrt")).read()
    world = src[src.index("WorldBegin"):]
    head = f"""Scale -1 1 1
LookAt 278 273 -800  278 273 0  0 1 0
Camera "perspective" "float fov" [39.3]
Film "histogram" "string filename" ["out.txt"] "integer xresolution" [{res}] "integer yresolution" [{res}]
  "float range" [1e6] "float binsize" [1e6]
Sampler "random" "integer pixelsamples" [{spp}]
SurfaceIntegrator "tofpath" "integer maxdepth" [2] "float lambdamin" [400] "float lambdamax" [1000]
"""
    return head + world


def render(binary, scene_path, out, nbands, seed=11):
    cmd = [binary, "--nbands", str(nbands), "--seed", str(seed), "--outfile", out, scene_path]
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    m = re.search(r"toftracer: ([0-9.]+) s \(kernel build ([0-9.]+) s\)", r.stderr)
    values = []
    for block in open(out).read().split("#")[1:]:
        t = block.split()
        values.append(float(t[3]) if len(t) > 3 else 0.0)
    return np.array(values), float(m.group(1)) if m else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default=os.path.join(ROOT, "build", "toftracer"))
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--bands", default="1,2,4,8,16,32,64,128")
    ap.add_argument("--ref-bands", type=int, default=256)
    ap.add_argument("--results", default=os.path.join(ROOT, "bench", "results"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        sp = os.path.join(d, "cornell_bands.pbrt")
        open(sp, "w").write(scene_text(args.res, args.spp))
        out = os.path.join(d, "o.txt")
        render(args.binary, sp, out, args.ref_bands)  # warm the kernel cache
        ref, ref_t = render(args.binary, sp, out, args.ref_bands)
        rows = []
        for nb in [int(b) for b in args.bands.split(",")]:
            render(args.binary, sp, out, nb)  # kernel build for this band count
            v, t = render(args.binary, sp, out, nb)
            err = float(np.linalg.norm(v - ref) / np.linalg.norm(ref))
            worst = float(np.max(np.abs(v - ref) / np.maximum(np.abs(ref), 1e-30)))
            rows.append({"nbands": nb, "render_s": t, "rel_l2": err, "worst_pixel_rel": worst})
            print(f"{nb:4d} bands  render {t:6.2f} s  rel L2 {err:.3e}  worst pixel {worst:.3e}")
        print(f"{args.ref_bands:4d} bands  render {ref_t:6.2f} s  (reference)")
    os.makedirs(args.results, exist_ok=True)
    with open(os.path.join(args.results, "bands_bench.json"), "w") as f:
        json.dump({"res": args.res, "spp": args.spp, "ref_bands": args.ref_bands, "ref_render_s": ref_t,
                   "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
