#!/usr/bin/env python3
"""Time-of-flight benchmark: error of the full-frame corner histogram against run time.

Renders the corner scene (the reference corner's camera, point light and three
6 m walls; uber Kd = 1) on the full 100x100 film with `tofpath` maxdepth 5 into
0.1 m bins up to 20 m, at 16 ... 1024 samples per pixel and once at a high
sample count as the reference, each with its own seed. For every run it
measures the wall time of the toftracer process and the relative L2 error of
all bins of all pixels against the reference,

    err = ||h_N - h_ref||_2 / ||h_ref||_2,

fits the slope of log(err) against log(time) (Monte Carlo noise predicts -0.5
once fixed costs are small), plots err against time (log-log) into
bench/results/tof_error_vs_time.png, writes bench/results/tof_bench.json and
replaces the "Error against run time" section of
BENCHMARKS.md (other sections are left as they are).

The reference has its own noise: with independent seeds
E[err^2] = c (1/N + 1/N_ref), so the table also gives the error corrected
for it, err * sqrt(N_ref / (N + N_ref)).

Usage: bench/tof_bench.py [--binary build-tof/toftracer] [--ref-spp 8192]
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import toftracer  # noqa: E402  (the source tree's package)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCENE = """LookAt 2 2 2 0 0.5 1 0 0 1
Camera "perspective" "float fov" [60]
Film "histogram" "string filename" ["out.txt"]
  "integer xresolution" [100] "integer yresolution" [100]
  "float minimumL" [0] "float range" [20] "float binsize" [0.1]
SurfaceIntegrator "tofpath" "float lambdamax" [1000] "float lambdamin" [400] "integer maxdepth" [5]
Sampler "{sampler}" "integer pixelsamples" [16]
WorldBegin
LightSource "point" "point from" [2 2 2]
  "spectrum I" [620 0 630 .5 632 1 634 .5 644 0] "spectrum scale" [400 20 1000 20]
Material "uber" "spectrum Kd" [400 1 1000 1] "spectrum Ks" [400 0 1000 0] "spectrum Kr" [400 0 1000 0]
Shape "trianglemesh" "point P" [6 0 0 6 6 0 0 6 0 0 0 0] "integer indices" [0 1 2 0 2 3]
Shape "trianglemesh" "point P" [0 0 6 0 0 0 0 6 0 0 6 6] "integer indices" [0 1 2 0 2 3]
Shape "trianglemesh" "point P" [6 0 6 6 0 0 0 0 0 0 0 6] "integer indices" [0 1 2 0 2 3]
WorldEnd
"""

NBINS = 200
NPIX = 100 * 100


def read_histogram(path):
    """All bins of all pixels as an (NPIX, NBINS) array, rows in raster order."""
    return toftracer.read_text(path, shape=(100, 100), binsize=0.1, nbins=NBINS).data.reshape(NPIX, NBINS)


def render(binary, scene, out, spp, seed):
    cmd = [binary, "--spp", str(spp), "--seed", str(seed), "--outfile", out, scene]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    m = re.search(r"toftracer: ([0-9.]+) s \(kernel build ([0-9.]+) s\)", p.stderr)
    inner = float(m.group(1)) if m else float("nan")
    return wall, inner


def write_section(md_path, section):
    title = "## Error against run time"
    text = open(md_path).read() if os.path.exists(md_path) else "# Benchmarks\n"
    start = text.find(title)
    if start < 0:
        text = text.rstrip("\n") + "\n\n" + section
    else:
        nxt = text.find("\n## ", start + len(title))
        text = text[:start] + section + (text[nxt + 1:] if nxt >= 0 else "")
    with open(md_path, "w") as f:
        f.write(text if text.endswith("\n") else text + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default=os.path.join(ROOT, "build-tof", "toftracer"))
    ap.add_argument("--spp", default="16,32,64,128,256,512,1024")
    ap.add_argument("--ref-spp", type=int, default=8192)
    ap.add_argument("--sampler", default="random", choices=["random", "lowdiscrepancy"])
    ap.add_argument("--results", default=os.path.join(ROOT, "bench", "results"))
    ap.add_argument("--markdown", default=os.path.join(ROOT, "BENCHMARKS.md"))
    ap.add_argument("--no-markdown", action="store_true")
    ap.add_argument("--integrator", default="tofpath", choices=["tofpath", "tofbipath"],
                    help="integrator of the timed series (the reference is always tofpath: same expectation)")
    args = ap.parse_args()
    spps = [int(s) for s in args.spp.split(",")]
    os.makedirs(args.results, exist_ok=True)

    with tempfile.TemporaryDirectory(prefix="tof_bench_") as tmp:
        scene = os.path.join(tmp, "corner_full.pbrt")
        with open(scene, "w") as f:
            f.write(SCENE.format(sampler=args.sampler))
        series = os.path.join(tmp, "corner_series.pbrt")
        with open(series, "w") as f:
            f.write(SCENE.format(sampler=args.sampler).replace('"tofpath"', '"' + args.integrator + '"'))
        out = os.path.join(tmp, "out.txt")
        render(args.binary, scene, out, 1, 1)  # warm the kernel caches; not timed
        render(args.binary, series, out, 1, 1)
        ref_wall, ref_inner = render(args.binary, scene, out, args.ref_spp, 999)
        ref = read_histogram(out)
        ref_norm = np.linalg.norm(ref)
        print(f"reference: {args.ref_spp} spp, {ref_wall:.1f} s, total radiance {ref.sum():.6g}", flush=True)
        rows = []
        for i, spp in enumerate(spps):
            wall, inner = render(args.binary, series, out, spp, 1000 + i)
            h = read_histogram(out)
            err = float(np.linalg.norm(h - ref) / ref_norm)
            corr = err * np.sqrt(args.ref_spp / (spp + args.ref_spp))
            rows.append({"spp": spp, "wall_s": wall, "render_s": inner, "rel_l2": err, "rel_l2_corrected": float(corr)})
            print(f"{spp:6d} spp  {wall:7.2f} s  (render {inner:6.2f} s)  rel L2 {err:.4g}  corrected {corr:.4g}", flush=True)

    t = np.array([r["wall_s"] for r in rows])
    e = np.array([r["rel_l2"] for r in rows])
    ec = np.array([r["rel_l2_corrected"] for r in rows])
    n = np.array([r["spp"] for r in rows], dtype=float)
    slope_t = float(np.polyfit(np.log(t), np.log(e), 1)[0])
    slope_tc = float(np.polyfit(np.log(t), np.log(ec), 1)[0])
    big = n >= 128
    slope_t_big = float(np.polyfit(np.log(t[big]), np.log(ec[big]), 1)[0]) if big.sum() >= 2 else float("nan")
    slope_n = float(np.polyfit(np.log(n), np.log(ec), 1)[0])
    # Fixed cost per run: intercept of wall time against spp.
    per_spp, fixed = np.polyfit(n, t, 1)
    summary = {"ref_spp": args.ref_spp, "ref_wall_s": ref_wall, "sampler": args.sampler, "rows": rows,
               "slope_err_vs_wall": slope_t, "slope_corrected_err_vs_wall": slope_tc,
               "slope_corrected_err_vs_wall_spp_ge_128": slope_t_big, "slope_corrected_err_vs_spp": slope_n,
               "fixed_cost_s": float(fixed), "s_per_spp": float(per_spp)}
    suffix = "" if args.integrator == "tofpath" else "_" + args.integrator
    with open(os.path.join(args.results, f"tof_bench{suffix}.json"), "w") as f:
        json.dump(summary, f, indent=2)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.loglog(t, e, "o-", label="relative L2 error")
    ax.loglog(t, ec, "s--", label="corrected for reference noise")
    ax.loglog(t, ec[-1] * (t / t[-1]) ** -0.5, ":", color="gray", label="slope -1/2")
    for r in rows:
        ax.annotate(str(r["spp"]), (r["wall_s"], r["rel_l2"]), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel("wall time of the run [s]")
    ax.set_ylabel("||h - h_ref|| / ||h_ref||")
    ax.set_title(f"corner 100x100, {args.integrator} maxdepth 5, 0.1 m bins to 20 m\nreference {args.ref_spp} spp ({args.sampler} sampler)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    png = os.path.join(args.results, f"tof_error_vs_time{suffix}.png")
    fig.savefig(png, dpi=120)
    print(f"slope of log error vs log wall time: {slope_t:.3f} (corrected {slope_tc:.3f}, spp >= 128: {slope_t_big:.3f}); "
          f"vs log spp: {slope_n:.3f}; fixed cost {fixed:.2f} s + {per_spp * 1000:.2f} ms/spp")

    if args.no_markdown:
        return
    rel_png = os.path.relpath(png, os.path.dirname(os.path.abspath(args.markdown)))
    lines = [
        "## Error against run time",
        "",
        "The full-frame corner histogram (100x100 pixels, the reference corner's camera, point light and walls, "
        f"`tofpath` maxdepth 5, 0.1 m bins to 20 m, `{args.sampler}` sampler) at increasing samples per pixel, "
        f"against a {args.ref_spp}-spp reference with another seed ({ref_wall:.0f} s). Error: relative L2 norm of all "
        "bins of all pixels, `||h - h_ref|| / ||h_ref||`; \"corrected\" removes the reference's own noise "
        "(`err * sqrt(N_ref / (N + N_ref))`). Time: wall time of the `toftracer` process (kernel binaries already "
        "cached); \"render\" is the time toftracer reports.",
        "",
        "| spp | wall [s] | render [s] | rel. L2 error | corrected |",
        "|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['spp']} | {r['wall_s']:.2f} | {r['render_s']:.2f} | {r['rel_l2']:.4f} | {r['rel_l2_corrected']:.4f} |")
    lines += [
        "",
        f"Slope of log(error) against log(wall time): **{slope_t:.2f}** ({slope_tc:.2f} corrected; "
        f"{slope_t_big:.2f} corrected over 128-1024 spp); against log(spp): {slope_n:.2f}. A fixed cost of "
        f"{fixed:.1f} s per run (+{per_spp * 1000:.1f} ms per spp) flattens the low-spp end; Monte Carlo noise "
        "alone gives -0.5.",
        "",
        f"Plot: `{rel_png}`",
        "",
        "Command (from the repository root, after building `build-tof`):",
        "",
        "```",
        f"python3 bench/tof_bench.py --binary build-tof/toftracer --ref-spp {args.ref_spp} --sampler {args.sampler}",
        "```",
        "",
    ]
    write_section(args.markdown, "\n".join(lines))
    print(f"wrote {png} and the section in {args.markdown}")


if __name__ == "__main__":
    main()
