#!/usr/bin/env python3
"""Plot every histogram of a batch (the original's tofplot_batch.m).

    tofplot_batch.py NAME ROOT

reads the parameters of <ROOT>/<NAME>/histograms/<NAME>_template.pbrt (its
``#`` header: n; start end; lambdamin lambdamax; x-coordinates;
y-coordinates) and, for each step n = 0..N-1 and each pixel (x, y), plots
<ROOT>/<NAME>/histograms/output/<NAME>_<n>.txt into

    <ROOT>/<NAME>/histograms/images/jpeg/<NAME>_<n>_<x>_<y>.jpg
    <ROOT>/<NAME>/histograms/images/figures/<NAME>_<n>_<x>_<y>.svg

(the SVG replaces MATLAB's .fig). autogenerate.py calls :func:`plot_batch`
after rendering; the folders are created if missing. A missing or malformed
output file, or a pixel missing from one, is reported and the remaining plots
are still made; the exit code is then 1.

Exit codes: 0 all plots written; 1 some plots failed; 2 bad arguments or
unreadable template.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Sequence

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
_PKG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
if os.path.isdir(os.path.join(_PKG, "toftracer")):
    sys.path.insert(0, _PKG)  # the source tree's own package before an installed one
import toftracer  # noqa: E402  (pip install -e python/, scripts/setup.sh)
from toftracer import textio as tofdata  # noqa: E402
import tofplot  # noqa: E402


@dataclass
class BatchPlotResult:
    """What :func:`plot_batch` did: files written and problems found."""

    written: List[Path] = field(default_factory=list)
    errors: List[str] = field(default_factory=list)


def batch_dirs(root: Path, name: str) -> dict:
    """The histogram folders of batch ``name`` under ``root`` (manual section 4.3)."""
    h = Path(root) / name / "histograms"
    return {
        "template": h / f"{name}_template.pbrt",
        "output": h / "output",
        "jpeg": h / "images" / "jpeg",
        "figures": h / "images" / "figures",
    }


def _plot_step(name: str, n: int, value: float, dirs: dict, pixels: Sequence[tuple]) -> tuple:
    """Step n's plots: (files written, errors, log lines)."""
    written: List[Path] = []
    errors: List[str] = []
    lines: List[str] = []
    src = dirs["output"] / f"{name}_{n}.txt"
    try:
        hists = tofdata.read_histograms(src)
    except OSError as e:
        return written, [f"cannot read '{src}': {e.strerror or e}"], lines
    except tofdata.TofDataError as e:
        return written, [str(e)], lines
    for x, y in pixels:
        if (x, y) not in hists:
            errors.append(f"pixel ({x}, {y}) is not in '{src}'")
            continue
        stem = f"{name}_{n}_{x}_{y}"
        outputs = {"jpg": dirs["jpeg"] / f"{stem}.jpg", "svg": dirs["figures"] / f"{stem}.svg"}
        d, L = hists[(x, y)]
        title = f"{name} step {n} (var = {tofdata.format_number(value)}) \u2014 pixel ({x}, {y})"
        try:
            tofplot.plot_histogram(d, L, title, outputs)
        except OSError as e:
            errors.append(f"cannot write plot {stem}: {e}")
            continue
        written.extend(outputs.values())
        lines.append(f"plotted {src.name} pixel ({x}, {y}) -> {stem}.jpg, {stem}.svg")
    return written, errors, lines


def plot_batch(name: str, root: Path, log=None, jobs: Optional[int] = None) -> BatchPlotResult:
    """Plots all (step, pixel) histograms of a batch; see the module docstring.

    Raises ``OSError`` / :class:`tofdata.TofDataError` when the template
    cannot be read; problems with single output files are collected in the
    result instead. ``log`` (a callable taking a line) reports progress.
    The steps are plotted by ``jobs`` processes (default: one per core), each
    step's files and problems reported in step order.
    """
    dirs = batch_dirs(Path(root), name)
    params = tofdata.read_template_params(dirs["template"])
    dirs["jpeg"].mkdir(parents=True, exist_ok=True)
    dirs["figures"].mkdir(parents=True, exist_ok=True)
    steps = list(enumerate(params.values()))
    workers = max(1, min(jobs or os.cpu_count() or 1, len(steps)))
    result = BatchPlotResult()
    if workers == 1:
        done = (_plot_step(name, n, v, dirs, params.pixels) for n, v in steps)
    else:
        # Forked workers start with matplotlib imported (about 1 s a fresh interpreter).
        import toftracer.plotting  # noqa: F401
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
        done = pool.map(_plot_step, *zip(*((name, n, v, dirs, params.pixels) for n, v in steps)))
    try:
        for written, errors, lines in done:
            result.written.extend(written)
            result.errors.extend(errors)
            for line in lines if log else ():
                log(line)
    finally:
        if workers > 1:
            pool.shutdown()
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(
        prog="tofplot_batch.py",
        description="Plot all histograms of a batch made by autogenerate.py: for each step n and "
                    "each pixel of the template header, <root>/<name>/histograms/output/<name>_<n>.txt "
                    "becomes histograms/images/jpeg/<name>_<n>_<x>_<y>.jpg and "
                    "histograms/images/figures/<name>_<n>_<x>_<y>.svg.",
        epilog="Exit codes: 0 ok, 1 some plots failed, 2 bad arguments or template.")
    p.add_argument("name", help="batch name (as given to autogenerate.py -n)")
    p.add_argument("root", help="batch root directory (as given to autogenerate.py -r)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors and the summary")
    p.add_argument("-j", "--jobs", type=int, default=None, metavar="N",
                   help="plotting processes (default: one per core)")
    args = p.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        p.error("--jobs must be at least 1")
    log = None if args.quiet else print
    try:
        res = plot_batch(args.name, Path(args.root), log=log, jobs=args.jobs)
    except OSError as e:
        print(f"tofplot_batch: error: cannot read template: {e}", file=sys.stderr)
        return 2
    except tofdata.TofDataError as e:
        print(f"tofplot_batch: error: {e}", file=sys.stderr)
        return 2
    for err in res.errors:
        print(f"tofplot_batch: error: {err}", file=sys.stderr)
    print(f"tofplot_batch: wrote {len(res.written)} file(s), {len(res.errors)} problem(s)")
    return 1 if res.errors else 0


if __name__ == "__main__":
    sys.exit(main())
