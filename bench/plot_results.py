#!/usr/bin/env python3
"""Draws BENCHMARKS.md's plots from the JSON results in bench/results/. Not a test.

    python3 bench/plot_results.py [--out bench/results]

Writes
  error_vs_time.png   relative L2 error against run time for toftracer, mitransient and the
                      original Time-of-Flight Tracer (its pbrt-v3 port) on the corner frame,
                      the Cornell box and the corner with a rough metal floor (two runs: Blinn on the
                      AVX2 machine, GGX against Mitsuba's roughconductor), one marker
                      shape per machine;
  rays_vs_embree.png  ray throughput of the OpenCL traversal against Embree's.

Which JSON each plot reads is listed in CURRENT below; a file's "provenance" says the
machine, CPU, vector ISA, date and command. Errors are corrected for the reference's own
noise as bench/vs_mitransient.py's report does (its corrected() function).
"""
import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
sys.path.insert(0, HERE)

# The runs BENCHMARKS.md quotes as current.
CURRENT = {
    "xeon": "vs_mitransient_2026-12-22_xeon_0f15f3e.json",     # Xeon Skylake-SP, AVX-512
    "epyc-avx2": "vs_mitransient_2026-12-24_epyc-avx2.json",   # EPYC, AVX2 only (issue 25's figures)
    "epyc-avx512": "vs_mitransient_metal_ref8192.json",        # EPYC, AVX-512: the GGX metal floor
    "rays": "rays_bench_2026-12-13.json",
}
COLOURS = {"toftracer tofpath": "#1f77b4", "toftracer tofpath/sobol": "#2ca02c",
           "toftracer tofbipath": "#9467bd", "toftracer tofpath@fused": "#17becf", "mitransient": "#d62728", "original": "#7f7f7f"}
LABELS = {"toftracer tofpath": "toftracer (random)", "toftracer tofpath/sobol": "toftracer (sobol)",
          "toftracer tofbipath": "toftracer tofbipath",
          "toftracer tofpath@fused": "toftracer (random, scalar fused kernel)", "mitransient": "mitransient 1.3.1",
          "original": "original (pbrt-v3 port)"}
MARKERS = {"xeon": "o", "epyc-avx2": "s", "epyc-avx512": "^"}
MACHINE_LABELS = {"xeon": "Xeon Skylake-SP, AVX-512", "epyc-avx2": "EPYC, AVX2", "epyc-avx512": "EPYC, AVX-512"}


def load(name):
    with open(os.path.join(RESULTS, name)) as f:
        return json.load(f)


def points(machine):
    """(scene, renderer, spp, seconds, error) of a machine's current run; the glossy scene's
    error is relative to mitransient's (its run recorded only efficiency ratios)."""
    d = load(CURRENT[machine])
    if "ref_spp" in d:  # a JSON written by bench/vs_mitransient.py
        import vs_mitransient
        return [(r["scene"], r["renderer"], r["spp"], r["seconds"], r["ec"]) for r in vs_mitransient.corrected(d)]
    out = []
    for r in d["rows"]:
        err = r.get("rel_l2_corrected", r.get("rel_l2_relative_to_mitransient"))
        if r.get("seconds") is not None and err is not None and r.get("note") != "the run beside tofbipath":
            out.append((r["scene"], r["renderer"], r["spp"], r["seconds"], err))
    return out


def plot_error_vs_time(plt, out):
    from matplotlib import ticker
    panels = [("corner", "corner frame (100 × 100, point light)", "relative L2 error"),
              ("cornell", "Cornell box (100 × 100, area light)", "relative L2 error"),
              ("corner, rough metal floor", "corner, rough metal floor (256 spp)",
               "error / mitransient's error"),
              ("cornermetal", "corner, GGX metal floor (α 0.1)", "relative L2 error")]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2), constrained_layout=True)
    seen = set()
    for ax, (scene, title, ylabel) in zip(axes, panels):
        for machine in ("xeon", "epyc-avx2", "epyc-avx512"):
            pts = [p for p in points(machine) if p[0] == scene]
            for who in COLOURS:
                mine = sorted((p for p in pts if p[1] == who), key=lambda p: p[2])
                if not mine:
                    continue
                label = f"{LABELS[who]}, {MACHINE_LABELS[machine]}"
                ax.plot([p[3] for p in mine], [p[4] for p in mine], marker=MARKERS[machine], color=COLOURS[who],
                        linestyle="--" if machine == "epyc-avx2" else "-", label=label if label not in seen else None)
                seen.add(label)
                for p in mine:
                    ax.annotate(f"{p[2]}", (p[3], p[4]), textcoords="offset points", xytext=(4, 3), fontsize=7,
                                color=COLOURS[who])
        ax.set_xscale("log")
        ax.set_yscale("log" if scene != "corner, rough metal floor" else "linear")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(ticker.FuncFormatter(
                lambda v, _: f"{v:g}" if f"{v:.1e}"[0] in "25" else ""))
        ax.set_xlabel("run time [s] (numbers: samples per pixel)")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[2].set_ylim(0.7, 1.1)
    axes[1].text(0.97, 0.03, "no run of the original on this scene", ha="right", va="bottom", transform=axes[1].transAxes, fontsize=8,
                 color=COLOURS["original"])
    fig.legend(loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("Error against run time (lower left is better; a line of slope −1/2 is constant efficiency)",
                 fontsize=11)
    path = os.path.join(out, "error_vs_time.png")
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_rays(plt, out):
    d = load(CURRENT["rays"])
    rows = d["rows"]
    names = [f"{r['scene']}\n{r['rays']}" for r in rows]
    series = [("packet", "toftracer, 16-ray packets", "#1f77b4"), ("single", "toftracer, one ray", "#aec7e8"),
              ("embree1", "Embree rtcIntersect1", "#d62728"), ("embree1m", "Embree rtcIntersect1M", "#ff9896")]
    fig, ax = plt.subplots(figsize=(11, 4), constrained_layout=True)
    w = 0.2
    for k, (key, label, colour) in enumerate(series):
        ax.bar([i + (k - 1.5) * w for i in range(len(rows))], [r[key] for r in rows], w, label=label, color=colour)
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels(names, fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("Mrays/s")
    p = d["provenance"]
    ax.set_title(f"Ray throughput, {p['date']}, {p['isa']} ({p['pocl'].split(';')[0]})", fontsize=10)
    ax.legend(fontsize=8, ncol=4)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    path = os.path.join(out, "rays_vs_embree.png")
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=RESULTS, help="folder for the PNGs (default bench/results)")
    args = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for path in (plot_error_vs_time(plt, args.out), plot_rays(plt, args.out)):
        print(f"wrote {path} ({os.path.getsize(path) // 1024} KB)")


if __name__ == "__main__":
    main()
