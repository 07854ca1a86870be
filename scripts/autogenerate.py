#!/usr/bin/env python3
"""Batch data generation (the original's autogenerate.py, manual sections 4.2 and 5.2).

    autogenerate.py -n NAME -r ROOT [-p] [--jobs N] [--scenes-per-process N] [--dry-run]

reads the template <ROOT>/<NAME>.pbrt, whose ``#`` header gives, in order:
the number of steps n; the start and end value of <var> (varied linearly over
the n steps, both ends included); the wavelength range; the histogram pixels'
x- and y-coordinates (``//`` starts a comment). For every step it writes two
scenes, renders them with toftracer and post-processes the results:

* a histogram job: the template's commented blocks ``#Renderer "sampler"``,
  ``#Film "histogram"``, ``#SurfaceIntegrator "tofpath"`` (with -p) or
  ``"tofbipath"`` (without), and ``#Sampler "subrange"`` are uncommented;
  output histograms/output/<NAME>_<n>.txt, plotted into histograms/images/;
* an image job: ``#Film "image"``, ``#SurfaceIntegrator "path"`` and
  ``#Sampler "lowdiscrepancy"``; output images/output/<NAME>_<n>.exr,
  converted with exrtotiff to images/images/<NAME>_<n>.tiff.

A block is a run of commented directive lines ending with a line starting
``#---``; blocks are found by directive and plugin name, not by position.
The variables <lambdamin> <lambdamax> <xsub> <ysub> <file> <var> are
substituted (<file> is the job's output path without extension).

Geometry: relative ``Include``/``Import`` paths of the template are resolved
against ROOT (so ``Include "geometry/room.pbrt"`` means <ROOT>/geometry/room.pbrt,
as in the manual) and written into the generated scenes as absolute paths;
nothing is copied. Files those includes include in turn are resolved by
toftracer itself.

Folder hierarchy, under <ROOT>/<NAME>/: <NAME>_template.pbrt (a copy of the
template), images/{scenes,output,images}/, histograms/{scenes,output}/,
histograms/<NAME>_template.pbrt, histograms/images/{jpeg,figures}/.

Executables: --toftracer / --exrtotiff, else $TOF_BINARY / $TOF_EXRTOTIFF,
else PATH, else <ROOT>/bin/ (the manual's layout).

Slurm (--slurm): instead of running the renders here, writes <ROOT>/<NAME>/slurm/ with
an sbatch array script (one array task per scene: its render, and for images the TIFF
conversion), a merge script (plots and the summary, run after the array with
--dependency=afterok), a manifest of the tasks, and with --submit submits both. A task that
finishes records the SHA-256 of its scene and outputs in slurm/done/; a task whose record
matches the files on disk is complete and is skipped, so submitting again (the same
command) resumes an interrupted batch. With --split-samples N each scene is N array tasks
instead, each rendering a range of its samples per pixel to a partial film (slurm/parts/),
and a second array job (partmerge.sbatch, after the first) runs `toftracer merge` per scene
(the bytes of the single render), its TIFF conversion, and deletes the parts; a part whose
scene's merge is complete counts as complete. With --scenes-per-process N an array task
renders a run of up to N scenes of a kind in one toftracer process instead. The scripts assume a file system shared by the
login and compute nodes (ROOT, the executables, this script); --slurm-modules gives the
environment set-up (`module load ...`) every job runs first. See docs/clusters.md.

Exit codes: 0 ok; 1 a render, conversion or plot failed (the scene and the
child's stderr are shown); 2 bad arguments, template or missing executable.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import hashlib
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from string import Template
from typing import Callable, Dict, List, Optional, Sequence, Tuple

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
_PKG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
if os.path.isdir(os.path.join(_PKG, "toftracer")):
    sys.path.insert(0, _PKG)  # the source tree's own package before an installed one
import toftracer  # noqa: E402  (pip install -e python/, scripts/setup.sh)
from toftracer.atomic import atomic_write  # noqa: E402
from toftracer import textio as tofdata  # noqa: E402

# Directives that take a plugin name; only these start a block.
_DIRECTIVES = {
    "Accelerator", "AreaLightSource", "Camera", "Film", "Integrator", "LightSource",
    "MakeNamedMaterial", "MakeNamedMedium", "Material", "PixelFilter", "Renderer",
    "Sampler", "Shape", "SurfaceIntegrator", "Texture", "VolumeIntegrator", "Volume",
}
_BLOCK_START = re.compile(r'^\s*#\s*([A-Z][A-Za-z]*)\s+"([^"]*)"')
_BLOCK_END = re.compile(r"^\s*#---")
_VARIABLE = re.compile(r"<([A-Za-z_][A-Za-z0-9_]*)>")
_INCLUDE = re.compile(r'\b(Include|Import)(\s+)"([^"]*)"')

VARIABLES = ("lambdamax", "lambdamin", "xsub", "ysub", "file", "var")


class BatchError(Exception):
    """A problem with the arguments or the template (exit code 2)."""


@dataclass(frozen=True)
class Block:
    """A commented directive block of the template: lines [first, last]; last is '#---'."""

    directive: str
    plugin: str
    first: int  # 0-based line index of the directive line
    last: int   # 0-based line index of the '#---' line

    @property
    def key(self) -> Tuple[str, str]:
        return (self.directive, self.plugin)

    def __str__(self) -> str:
        return f'{self.directive} "{self.plugin}" (line {self.first + 1})'


def find_blocks(lines: Sequence[str], name: str = "<template>") -> Dict[Tuple[str, str], Block]:
    """Finds the commented directive blocks; errors on unterminated or duplicate ones."""
    blocks: Dict[Tuple[str, str], Block] = {}
    i = 0
    while i < len(lines):
        m = _BLOCK_START.match(lines[i])
        if not m or m.group(1) not in _DIRECTIVES:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not _BLOCK_END.match(lines[j]):
            s = lines[j].strip()
            if s and not s.startswith("#"):
                raise BatchError(f'{name}:{i + 1}: block {m.group(1)} "{m.group(2)}" is not '
                                 f"terminated by a '#---' line before line {j + 1}")
            j += 1
        if j == len(lines):
            raise BatchError(f'{name}:{i + 1}: block {m.group(1)} "{m.group(2)}" is not '
                             "terminated by a '#---' line")
        b = Block(m.group(1), m.group(2), i, j)
        if b.key in blocks:
            raise BatchError(f"{name}:{i + 1}: block {b.directive} \"{b.plugin}\" appears twice "
                             f"(first at line {blocks[b.key].first + 1})")
        blocks[b.key] = b
        i = j + 1
    return blocks


def histogram_blocks(path_tracing: bool) -> List[Tuple[str, str]]:
    """Blocks uncommented for a histogram job (-p: tofpath, else tofbipath)."""
    return [("Renderer", "sampler"), ("Film", "histogram"),
            ("SurfaceIntegrator", "tofpath" if path_tracing else "tofbipath"),
            ("Sampler", "subrange")]


IMAGE_BLOCKS: List[Tuple[str, str]] = [("Film", "image"), ("SurfaceIntegrator", "path"),
                                       ("Sampler", "lowdiscrepancy")]


def _uncomment(line: str) -> str:
    return re.sub(r"^(\s*)#", r"\1", line, count=1)


def _is_active(line: str) -> bool:
    s = line.strip()
    return bool(s) and not s.startswith("#")


def make_scene(lines: Sequence[str], blocks: Dict[Tuple[str, str], Block],
               wanted: Sequence[Tuple[str, str]], values: Dict[str, str], root: Path,
               name: str = "<template>", banner: str = "") -> str:
    """Builds one scene: uncomments ``wanted`` blocks, substitutes, absolutises includes."""
    missing = [k for k in wanted if k not in blocks]
    if missing:
        have = ", ".join(f'{d} "{p}"' for d, p in blocks) or "none"
        raise BatchError(f"{name}: the template has no commented block "
                         + ", ".join(f'#{d} "{p}"' for d, p in missing)
                         + f" (terminated by '#---'); blocks found: {have}")
    out = list(lines)
    for key in wanted:
        b = blocks[key]
        for i in range(b.first, b.last):  # the '#---' line stays a comment
            out[i] = _uncomment(out[i])
    for i, line in enumerate(out):
        line = _VARIABLE.sub(lambda m: values.get(m.group(1), m.group(0)), line)
        if _is_active(line):
            left = [m.group(0) for m in _VARIABLE.finditer(line) if m.group(1) not in values]
            if left:
                raise BatchError(f"{name}:{i + 1}: unknown template variable {left[0]} "
                                 f"(known: {', '.join('<%s>' % v for v in VARIABLES)})")
            line = _INCLUDE.sub(lambda m: _absolute_include(m, root, name, i + 1), line)
        out[i] = line
    text = "\n".join(out) + "\n"
    return (banner + text) if banner else text


def _absolute_include(m: "re.Match[str]", root: Path, name: str, lineno: int) -> str:
    target = Path(m.group(3))
    if not target.is_absolute():
        target = Path(os.path.abspath(root / target))
    if not target.is_file():
        raise BatchError(f"{name}:{lineno}: {m.group(1)} \"{m.group(3)}\": {target} does not exist "
                         "(relative includes are resolved against the root directory, e.g. "
                         "<root>/geometry/)")
    return f'{m.group(1)}{m.group(2)}"{target}"'


# --------------------------------------------------------------------------
# Folders and files


@dataclass
class Layout:
    """The batch folder hierarchy of manual section 4.2."""

    root: Path
    name: str

    @property
    def base(self) -> Path:
        return self.root / self.name

    def dirs(self) -> List[Path]:
        b = self.base
        return [b / "images" / "scenes", b / "images" / "output", b / "images" / "images",
                b / "histograms" / "scenes", b / "histograms" / "output",
                b / "histograms" / "images" / "jpeg", b / "histograms" / "images" / "figures"]

    def stem(self, n: int) -> str:
        return f"{self.name}_{n}"

    def hist_scene(self, n: int) -> Path:
        return self.base / "histograms" / "scenes" / f"{self.stem(n)}.pbrt"

    def hist_output(self, n: int) -> Path:
        return self.base / "histograms" / "output" / f"{self.stem(n)}.txt"

    def image_scene(self, n: int) -> Path:
        return self.base / "images" / "scenes" / f"{self.stem(n)}.pbrt"

    def image_output(self, n: int) -> Path:
        return self.base / "images" / "output" / f"{self.stem(n)}.exr"

    def tiff(self, n: int) -> Path:
        return self.base / "images" / "images" / f"{self.stem(n)}.tiff"


def _write_atomic(path: Path, text: str) -> None:
    with atomic_write(path, "w", encoding="utf-8") as f:
        f.write(text)


def find_executable(option: Optional[str], env_var: str, program: str, root: Path) -> Optional[str]:
    """The option, else $env_var, else PATH, else <root>/bin/; None if none is usable."""
    for cand in (option, os.environ.get(env_var)):
        if cand:
            found = shutil.which(cand) if os.sep not in cand else (cand if os.access(cand, os.X_OK) else None)
            if not found:
                raise BatchError(f"{program} '{cand}' (from "
                                 f"{'the command line' if cand == option else '$' + env_var}) "
                                 "is not an executable file")
            return os.path.abspath(found) if os.sep in found else found
    found = shutil.which(program)
    if found:
        return found
    local = root / "bin" / program
    if os.access(local, os.X_OK) and local.is_file():
        return str(local)
    return None


# --------------------------------------------------------------------------
# Running


@dataclass
class Command:
    """One child process: its argv, the scene it works on and the file it must write; a
    render of several scenes in one process (--scenes-per-process) lists the others and
    their outputs in ``more``."""

    argv: List[str]
    scene: Path
    output: Path
    what: str  # "histogram render", "image render", "EXR to TIFF"
    more: List[Tuple[Path, Path]] = field(default_factory=list)

    @property
    def outputs(self) -> List[Path]:
        return [self.output] + [o for _, o in self.more]

    @property
    def scenes_text(self) -> str:
        return ", ".join(str(p) for p in [self.scene] + [sc for sc, _ in self.more])


class ChildFailed(Exception):
    def __init__(self, cmd: Command, message: str, stderr: str) -> None:
        super().__init__(message)
        self.cmd = cmd
        self.stderr = stderr


class Runner:
    """Runs command chains on up to ``jobs`` threads; stops everything on the first failure."""

    def __init__(self, jobs: int, log: Callable[[str], None]) -> None:
        self.jobs = jobs
        self.log = log
        self._abort = threading.Event()
        self._lock = threading.Lock()
        self._running: List[subprocess.Popen] = []
        self._done = 0
        self._total = 0

    def _run_one(self, cmd: Command) -> None:
        if self._abort.is_set():
            return
        for out in cmd.outputs:
            try:
                out.unlink()  # never mistake an old file for this run's output
            except FileNotFoundError:
                pass
        t0 = time.monotonic()
        try:
            proc = subprocess.Popen(cmd.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    stdin=subprocess.DEVNULL, text=True, errors="replace")
        except OSError as e:
            raise ChildFailed(cmd, f"cannot start {cmd.argv[0]}: {e}", "") from None
        with self._lock:
            self._running.append(proc)
        if self._abort.is_set():  # stop raced with the start
            proc.terminate()
        try:
            out, err = proc.communicate()
        finally:
            with self._lock:
                self._running.remove(proc)
        if self._abort.is_set():
            return
        if proc.returncode != 0:
            how = (f"killed by signal {-proc.returncode}" if proc.returncode < 0
                   else f"exit code {proc.returncode}")
            raise ChildFailed(cmd, f"{cmd.what} of {cmd.scenes_text} failed ({how})", err or out)
        for o in cmd.outputs:
            if not o.is_file():
                raise ChildFailed(cmd, f"{cmd.what} of {cmd.scenes_text} exited 0 but did not write "
                                       f"{o}", err or out)
        with self._lock:
            self._done += len(cmd.outputs)
            k = self._done
        self.log(f"[{k}/{self._total}] {cmd.what}: {', '.join(o.name for o in cmd.outputs)} "
                 f"({time.monotonic() - t0:.1f} s)")

    def _run_chain(self, chain: Sequence[Command]) -> None:
        for cmd in chain:
            self._run_one(cmd)

    def _stop_children(self) -> None:
        self._abort.set()
        with self._lock:
            procs = list(self._running)
        for p in procs:
            try:
                p.terminate()
            except OSError:
                pass

    def run(self, chains: Sequence[Sequence[Command]]) -> None:
        """Runs all chains (commands within a chain in order); raises ChildFailed."""
        self._total = sum(len(c.outputs) for chain in chains for c in chain)
        pool = cf.ThreadPoolExecutor(max_workers=self.jobs)
        futures = [pool.submit(self._run_chain, c) for c in chains]
        try:
            for fut in cf.as_completed(futures):
                fut.result()
        except BaseException:
            for f in futures:
                f.cancel()
            self._stop_children()
            raise
        finally:
            pool.shutdown(wait=True)


# --------------------------------------------------------------------------


@dataclass
class Plan:
    """Everything a batch run will do, computed before anything runs."""

    layout: Layout
    params: tofdata.TemplateParams
    scenes: Dict[Path, str] = field(default_factory=dict)
    chains: List[List[Command]] = field(default_factory=list)
    toftracer: str = "toftracer"
    render_args: List[str] = field(default_factory=list)


def render_argv(toftracer: str, render_args: Sequence[str], scene: Path, outfile: Path,
                samples: Optional[Tuple[int, int]] = None,
                more: Sequence[Tuple[Path, Path]] = ()) -> List[str]:
    """toftracer's command line for a scene: the whole render, or samples [A, B) to a partial
    film; with ``more`` (scene, output) pairs, those scenes too, in one process (--outfile once
    per scene, in the scenes' order)."""
    split = ["--samples", f"{samples[0]}:{samples[1]}"] if samples else []
    pairs = [(scene, outfile), *more]
    outs = [a for _, o in pairs for a in ("--outfile", str(o))]
    return [toftracer, "--quiet", *render_args, *split, *outs, *(str(sc) for sc, _ in pairs)]


def group_renders(plan: "Plan", per_process: int, jobs: int) -> List[List[Command]]:
    """The plan's chains for a local run with several scenes per toftracer process: the
    renders of one kind (histogram, image) in runs of up to ``per_process`` scenes (fewer where
    that leaves a run for each of ``jobs``), each run one process that starts OpenCL once and
    keeps its kernels (docs/options.md), followed by the runs' conversions."""
    if per_process <= 1:
        return plan.chains
    by_kind: Dict[str, List[List[Command]]] = {}
    for chain in plan.chains:
        by_kind.setdefault(chain[0].what, []).append(chain)
    grouped: List[List[Command]] = []
    for what, chains in by_kind.items():
        size = max(1, min(per_process, -(-len(chains) // jobs)))
        for i in range(0, len(chains), size):
            run = chains[i:i + size]
            first, more = run[0][0], [(c[0].scene, c[0].output) for c in run[1:]]
            argv = render_argv(plan.toftracer, plan.render_args, first.scene, first.output, more=more)
            label = what if not more else f"{what} of {len(run)} scenes"
            grouped.append([Command(argv, first.scene, first.output, label, more)]
                           + [c for chain in run for c in chain[1:]])
    return grouped


def make_plan(name: str, root: Path, path_tracing: bool, toftracer: str, exrtotiff: str,
              render_args: Sequence[str] = ()) -> Plan:
    """Reads and checks the template and builds all scene texts and commands."""
    if not name or name in (".", "..") or "/" in name or os.sep in name:
        raise BatchError(f"invalid batch name {name!r}: it must be a plain file name")
    if '"' in str(root):
        raise BatchError(f"the root path must not contain '\"': {root}")
    template = root / f"{name}.pbrt"
    try:
        text = template.read_text(encoding="utf-8")
    except OSError as e:
        raise BatchError(f"cannot read the template {template}: {e.strerror or e}") from None
    try:
        params = tofdata.parse_template_header(text, str(template))
    except tofdata.TofDataError as e:
        raise BatchError(str(e)) from None
    lines = text.splitlines()
    blocks = find_blocks(lines, str(template))
    layout = Layout(root, name)
    plan = Plan(layout, params, toftracer=toftracer, render_args=list(render_args))
    common = {"lambdamin": tofdata.format_number(params.lambdamin),
              "lambdamax": tofdata.format_number(params.lambdamax),
              "xsub": tofdata.coords_text(params.xs), "ysub": tofdata.coords_text(params.ys)}
    integrator = "tofpath" if path_tracing else "tofbipath"
    for n, value in enumerate(params.values()):
        var = tofdata.format_number(value)
        jobs = (
            ("histogram", histogram_blocks(path_tracing), layout.hist_scene(n), layout.hist_output(n),
             f"histogram job, {integrator}"),
            ("image", IMAGE_BLOCKS, layout.image_scene(n), layout.image_output(n), "image job, path"),
        )
        for kind, wanted, scene, output, label in jobs:
            values = dict(common, var=var, file=str(output.with_suffix("")))
            banner = (f"# Generated by autogenerate.py from {template} -- step {n} of "
                      f"{params.n}, <var> = {var}, {label}. Edit the template, not this file.\n")
            plan.scenes[scene] = make_scene(lines, blocks, wanted, values, root,
                                            str(template), banner)
            render = Command(render_argv(toftracer, render_args, scene, output), scene, output,
                             f"{kind} render")
            chain = [render]
            if kind == "image":
                chain.append(Command([exrtotiff, str(output), str(layout.tiff(n))], scene,
                                     layout.tiff(n), "EXR to TIFF"))
            plan.chains.append(chain)
    return plan


def write_hierarchy(plan: Plan) -> None:
    """Creates the folders, copies the template and writes the scenes."""
    layout = plan.layout
    for d in layout.dirs():
        d.mkdir(parents=True, exist_ok=True)
    template = layout.root / f"{layout.name}.pbrt"
    shutil.copyfile(template, layout.base / f"{layout.name}_template.pbrt")
    shutil.copyfile(template, layout.base / "histograms" / f"{layout.name}_template.pbrt")
    for path, text in plan.scenes.items():
        _write_atomic(path, text)


# --------------------------------------------------------------------------
# Slurm: array jobs, a manifest with checksums, resume


ARRAY_TEMPLATE = """\
#!/bin/bash
# Generated by autogenerate.py for batch '${name}': array task i runs task i of
# ${manifest} (${purpose}); a task already complete by its record in
# ${done} (SHA-256 of scene and outputs) exits at once.
#SBATCH --job-name="tof_${name}${suffix}"
#SBATCH --array=${array}
#SBATCH --output="${logs}/${log}_%A_%a.log"
#SBATCH --ntasks=1
${sbatch_lines}
set -eo pipefail
# Environment set-up (--slurm-modules):
${modules}
exec ${python} ${script} --slurm-task ${manifest} "$$SLURM_ARRAY_TASK_ID"
"""

MERGE_TEMPLATE = """\
#!/bin/bash
# Generated by autogenerate.py for batch '${name}': after the array job(s)
# (--dependency=afterok), checks that every task of ${manifest} is complete, plots the
# histograms and prints the summary.
#SBATCH --job-name="tof_${name}_merge"
#SBATCH --output="${logs}/merge_%j.log"
#SBATCH --ntasks=1
${sbatch_lines}
set -eo pipefail
${modules}
exec ${python} ${script} --slurm-merge ${manifest}
"""


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_json_atomic(path: Path, obj: object) -> None:
    _write_atomic(path, json.dumps(obj, indent=1, sort_keys=True) + "\n")


@dataclass
class SlurmLayout:
    base: Path  # <ROOT>/<NAME>/slurm

    @property
    def manifest(self) -> Path:
        return self.base / "manifest.json"

    @property
    def done(self) -> Path:
        return self.base / "done"

    @property
    def logs(self) -> Path:
        return self.base / "logs"

    @property
    def parts(self) -> Path:
        return self.base / "parts"

    @property
    def array_script(self) -> Path:
        return self.base / "array.sbatch"

    @property
    def partmerge_script(self) -> Path:
        return self.base / "partmerge.sbatch"

    @property
    def merge_script(self) -> Path:
        return self.base / "merge.sbatch"

    def record(self, index: int) -> Path:
        return self.done / f"task_{index}.json"


_SPP_LINE = re.compile(r"^pixels\s.*, (\d+) samples each\s*$", re.M)


def scene_samples(toftracer: str, render_args: Sequence[str], scene: Path) -> int:
    """The samples per pixel toftracer renders the scene with (`toftracer --check`, after --spp)."""
    argv = [toftracer, *render_args, "--check", str(scene)]
    try:
        p = subprocess.run(argv, capture_output=True, text=True, stdin=subprocess.DEVNULL,
                           errors="replace", timeout=600)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise BatchError(f"cannot run {shlex.join(argv)}: {e}") from None
    m = _SPP_LINE.search(p.stdout) if p.returncode == 0 else None
    if not m:
        raise BatchError(f"--split-samples needs the samples per pixel of {scene}, but "
                         f"`{shlex.join(argv)}` "
                         + (f"failed (exit code {p.returncode}):\n{_tail(p.stderr or p.stdout)}"
                            if p.returncode else "printed no 'pixels ..., N samples each' line"))
    return int(m.group(1))


def manifest_tasks(plan: Plan, split: int = 1, parts_dir: Optional[Path] = None,
                   samples_of: Optional[Callable[[Path], int]] = None, per_task: int = 1) -> List[dict]:
    """The tasks in index order. First the renders: a task per chain (its render, then its
    conversion), or with per_task > 1 a task per run of up to per_task scenes of a kind rendered
    by one process (group_renders; "scenes" lists them), or, with split > 1, a "part" task per
    sample range [A, B) of the chain's scene (min(split, spp) ranges of spp // parts or one more
    samples), each writing a partial film; then a "merge" task per split chain: toftracer merge
    of its parts into the chain's output, then the chain's conversion. Parts and merges name
    each other by index."""
    def entry(c: Command) -> dict:
        e = {"argv": c.argv, "output": str(c.output), "what": c.what}
        if c.more:
            e["more"] = [[str(sc), str(o)] for sc, o in c.more]
        return e

    renders: List[dict] = []
    groups: List[Tuple[List[dict], dict]] = []
    for chain in (group_renders(plan, per_task, 1) if split <= 1 else plan.chains):
        render = chain[0]
        spp = samples_of(render.scene) if split > 1 and samples_of else 1
        n = min(split, spp)
        if n <= 1:
            task = {"kind": "render", "scene": str(render.scene), "commands": [entry(c) for c in chain]}
            if render.more:
                task["scenes"] = [str(render.scene)] + [str(sc) for sc, _ in render.more]
            renders.append(task)
            continue
        assert parts_dir is not None
        group = []
        for k in range(n):
            a, b = k * spp // n, (k + 1) * spp // n
            part = parts_dir / f"{render.output.parent.parent.name}_{render.output.stem}_s{a}-{b}.tofpart"
            cmd = Command(render_argv(plan.toftracer, plan.render_args, render.scene, part, (a, b)),
                          render.scene, part, f"{render.what}, samples {a}:{b}")
            group.append({"kind": "part", "scene": str(render.scene), "samples": [a, b],
                          "commands": [entry(cmd)]})
        merge = Command([plan.toftracer, "merge", "--quiet", "-o", str(render.output),
                         *(g["commands"][0]["output"] for g in group)],
                        render.scene, render.output, f"merge of {n} parts")
        renders.extend(group)
        groups.append((group, {"kind": "merge", "scene": str(render.scene),
                               "commands": [entry(merge)] + [entry(c) for c in chain[1:]]}))
    tasks = renders + [m for _, m in groups]
    for i, t in enumerate(tasks):
        t["index"] = i
    for group, m in groups:
        m["parts"] = [g["index"] for g in group]
        for g in group:
            g["merge"] = m["index"]
    return tasks


def task_scenes(task: dict) -> List[str]:
    """The scenes a task renders: one, or a run of them in one process."""
    return task.get("scenes", [task["scene"]])


def command_outputs(c: dict) -> List[str]:
    """The files a manifest command writes: its output and those of its other scenes."""
    return [c["output"]] + [o for _, o in c.get("more", [])]


def task_complete(task: dict, record_path: Path) -> Tuple[bool, str]:
    """Whether the task's record matches its commands, its scenes and its outputs on disk."""
    try:
        rec = json.loads(record_path.read_text())
    except FileNotFoundError:
        return False, "not run"
    except (OSError, ValueError) as e:
        return False, f"unreadable record ({e})"
    if rec.get("commands") != task["commands"]:
        return False, "the commands changed"
    # scenes_sha256; a record written before runs of scenes had scene_sha256 for its one scene
    shas = rec.get("scenes_sha256", {task["scene"]: rec.get("scene_sha256")})
    for name in task_scenes(task):
        scene = Path(name)
        if not scene.is_file() or sha256_file(scene) != shas.get(name):
            return False, "the scene changed" if len(task_scenes(task)) == 1 else f"the scene {scene.name} changed"
    for c in task["commands"]:
        for name in command_outputs(c):
            out = Path(name)
            want = rec.get("outputs", {}).get(name)
            if not out.is_file():
                return False, f"{out.name} is missing"
            if sha256_file(out) != want:
                return False, f"{out.name} does not match its checksum"
    return True, "complete"


class TaskStates:
    """Which tasks of a manifest are complete, each record checked once. A part task is also
    complete when its merge task is (its part film was deleted after the verified merge)."""

    def __init__(self, tasks: Sequence[dict], sl: SlurmLayout) -> None:
        self.tasks = {t["index"]: t for t in tasks}
        self.sl = sl
        self._own: Dict[int, Tuple[bool, str]] = {}

    def own(self, index: int) -> Tuple[bool, str]:
        """The task's own record against the files."""
        if index not in self._own:
            self._own[index] = task_complete(self.tasks[index], self.sl.record(index))
        return self._own[index]

    def state(self, index: int) -> Tuple[bool, str]:
        t = self.tasks[index]
        if t.get("kind") == "part" and self.own(t["merge"])[0]:
            merged = Path(self.tasks[t["merge"]]["commands"][0]["output"]).name
            return True, f"merged into {merged} (task {t['merge']})"
        return self.own(index)


def compress_indices(idx: Sequence[int]) -> str:
    """[0, 1, 2, 5, 7, 8] -> '0-2,5,7-8' (sbatch --array syntax)."""
    parts: List[str] = []
    idx = sorted(idx)
    i = 0
    while i < len(idx):
        j = i
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        parts.append(str(idx[i]) if i == j else f"{idx[i]}-{idx[j]}")
        i = j + 1
    return ",".join(parts)


def array_spec(indices: Sequence[int], throttle: int) -> str:
    return compress_indices(indices) + (f"%{throttle}" if throttle > 0 else "")


def _is_merge(task: dict) -> bool:
    return task.get("kind") == "merge"


def control_character(value: str, allow_lines: bool = False) -> Optional[str]:
    """The first control character of ``value`` (C0, DEL, C1, Unicode line and paragraph
    separators), newlines and tabs aside where ``allow_lines``; None if it has none."""
    for c in value:
        o = ord(c)
        if allow_lines and c in "\n\t":
            continue
        if o < 32 or 127 <= o < 160 or c in "\u2028\u2029":
            return c
    return None


def script_value(what: str, value: str, allow_lines: bool = False, quote_char: str = "") -> str:
    """A value written into a generated sbatch script, checked: a control character
    would end its line (a newline in an #SBATCH line or a comment runs the rest as a
    command) or hide text, and ``quote_char`` would end the quotes around it."""
    c = control_character(value, allow_lines)
    if c is not None:
        raise BatchError(f"{what} {value!r} holds the control character {c!r}, which cannot be written "
                         "into an sbatch script")
    if quote_char and quote_char in value:
        raise BatchError(f"{what} {value!r} holds {quote_char}, which cannot be written into an #SBATCH line")
    return value


def write_slurm(plan: Plan, args: argparse.Namespace, script: Path) -> Tuple[SlurmLayout, List[dict]]:
    """Writes the manifest and the sbatch scripts (array, partmerge with --split-samples, merge).
    Every value written into a script is checked first (script_value); paths and programs on
    the exec lines are shell-quoted, #SBATCH values double-quoted."""
    sl = SlurmLayout(plan.layout.base / "slurm")
    script_value("the batch name", plan.layout.name, quote_char='"')
    for what, v in (("the Slurm folder", str(sl.base)), ("the Slurm log folder", str(sl.logs))):
        script_value(what, v, quote_char='"')
    for a in args.slurm_sbatch_arg:
        script_value("--slurm-sbatch-arg", a)
    script_value("--slurm-modules", args.slurm_modules or "", allow_lines=True)
    script_value("--slurm-python", args.slurm_python or sys.executable)
    script_value("the path of autogenerate.py", str(script))
    split = args.split_samples
    for d in (sl.base, sl.done, sl.logs) + ((sl.parts,) if split > 1 else ()):
        d.mkdir(parents=True, exist_ok=True)
    tasks = manifest_tasks(plan, split, sl.parts,
                           lambda scene: scene_samples(plan.toftracer, plan.render_args, scene),
                           args.scenes_per_process)
    _write_json_atomic(sl.manifest, {
        "version": 2, "name": plan.layout.name, "root": str(plan.layout.root),
        "steps": plan.params.n, "split_samples": split, "tasks": tasks})
    values = {
        "name": plan.layout.name, "manifest": shlex.quote(str(sl.manifest)),
        "done": str(sl.done), "logs": str(sl.logs),
        "sbatch_lines": "\n".join(f"#SBATCH {a}" for a in args.slurm_sbatch_arg),
        "modules": args.slurm_modules or "# (none)",
        "python": shlex.quote(args.slurm_python or sys.executable),
        "script": shlex.quote(str(script)),
    }
    renders = [t["index"] for t in tasks if not _is_merge(t)]
    merges = [t["index"] for t in tasks if _is_merge(t)]
    scripts = [(sl.array_script, ARRAY_TEMPLATE, dict(
                   values, array=array_spec(renders, args.slurm_throttle), suffix="", log="task",
                   purpose="its scene or a sample range of it, then its conversion")),
               (sl.merge_script, MERGE_TEMPLATE, values)]
    if merges:
        scripts.append((sl.partmerge_script, ARRAY_TEMPLATE, dict(
            values, array=array_spec(merges, args.slurm_throttle), suffix="_partmerge",
            log="partmerge", purpose="toftracer merge of a split render's parts, then its "
                                     "conversion; the parts are deleted after the merge")))
    else:
        try:
            sl.partmerge_script.unlink()  # from an earlier --split-samples
        except FileNotFoundError:
            pass
    for path, tmpl, vals in scripts:
        _write_atomic(path, Template(tmpl).substitute(vals))
        path.chmod(path.stat().st_mode | 0o755)
    return sl, tasks


def _sbatch(sbatch: str, argv: Sequence[str]) -> str:
    """Runs sbatch --parsable ...; returns the job id."""
    try:
        p = subprocess.run([sbatch, "--parsable", *argv], capture_output=True, text=True,
                           stdin=subprocess.DEVNULL)
    except OSError as e:
        raise BatchError(f"cannot run {sbatch}: {e}") from None
    if p.returncode != 0:
        raise ChildFailed(Command([sbatch, *argv], Path("-"), Path("-"), "sbatch"),
                          f"sbatch failed (exit code {p.returncode})", p.stderr or p.stdout)
    return p.stdout.strip().split(";")[0]


def _afterok(jobs: Sequence[str]) -> List[str]:
    return [f"--dependency=afterok:{':'.join(jobs)}"] if jobs else []


def submit_slurm(sl: SlurmLayout, args: argparse.Namespace, log: Callable[[str], None]) -> int:
    """Submits the array job for the render tasks not complete, the partmerge array job for
    the merges not complete after it, then the merge job after both."""
    tasks = json.loads(sl.manifest.read_text())["tasks"]
    states = TaskStates(tasks, sl)
    pending: Dict[bool, List[int]] = {False: [], True: []}  # by _is_merge
    for t in tasks:
        ok, why = states.state(t["index"])
        if not ok:
            pending[_is_merge(t)].append(t["index"])
        log(f"  task {t['index']}: {why}")
    sbatch = args.sbatch or "sbatch"
    after: List[str] = []
    said: List[str] = []
    for merges, script, what in ((False, sl.array_script, "array job"),
                                 (True, sl.partmerge_script, "partmerge array job")):
        if pending[merges]:
            spec = array_spec(pending[merges], args.slurm_throttle)
            dep = _afterok(after)
            job = _sbatch(sbatch, [f"--array={spec}", *dep, str(script)])
            said.append(f"{what} {job} (--array={spec}{''.join(' ' + d for d in dep)})")
            after.append(job)
    merge = _sbatch(sbatch, [*_afterok(after), str(sl.merge_script)])
    n = len(pending[False]) + len(pending[True])
    if n:
        print(f"autogenerate: submitted {n} of {len(tasks)} tasks ({len(tasks) - n} complete, "
              f"skipped): {', '.join(said)} and merge job {merge} "
              f"({_afterok(after)[0]}); logs in {sl.logs}")
    else:
        print(f"autogenerate: all {len(tasks)} tasks are complete; submitted merge job {merge}; "
              f"logs in {sl.logs}")
    return 0


def run_slurm_task(manifest_path: Path, index: int) -> int:
    """One array task: skip if complete, else run its commands and record the checksums. A merge
    task first checks its parts against their records and deletes them after the merge."""
    manifest = json.loads(manifest_path.read_text())
    sl = SlurmLayout(manifest_path.parent)
    states = TaskStates(manifest["tasks"], sl)
    if index not in states.tasks:
        print(f"autogenerate: error: task {index} is not in {manifest_path} "
              f"(0..{len(states.tasks) - 1})", file=sys.stderr)
        return 2
    task = states.tasks[index]
    ok, why = states.state(index)
    if ok:
        if why == "complete":
            why = f"complete (scene and outputs match {sl.record(index).name})"
        print(f"task {index}: {why}, skipped")
        return 0
    parts = [Path(states.tasks[p]["commands"][0]["output"]) for p in task.get("parts", [])]
    bad = [f"part task {p} ({parts[k].name}): {states.own(p)[1]}"
           for k, p in enumerate(task.get("parts", [])) if not states.own(p)[0]]
    if bad:
        print(f"autogenerate: error: task {index} cannot merge {len(parts)} parts into "
              f"{Path(task['commands'][0]['output'])}:\n  " + "\n  ".join(bad)
              + "\n  (submit the batch again: it renders the parts that are not complete)",
              file=sys.stderr)
        return 1
    print(f"task {index}: {why}; running {len(task['commands'])} command(s)", flush=True)
    try:
        sl.record(index).unlink()
    except FileNotFoundError:
        pass
    scene_shas = {name: sha256_file(Path(name)) for name in task_scenes(task)}
    chain = [Command(c["argv"], Path(task["scene"]), Path(c["output"]), c["what"],
                     [(Path(sc), Path(o)) for sc, o in c.get("more", [])])
             for c in task["commands"]]
    try:
        Runner(1, lambda m: print(m, flush=True)).run([chain])
    except ChildFailed as e:
        print(f"autogenerate: error: {e}\n  command: {shlex.join(e.cmd.argv)}\n"
              f"  stderr:\n{_tail(e.stderr)}", file=sys.stderr)
        return 1
    outputs = {o: sha256_file(Path(o)) for c in task["commands"] for o in command_outputs(c)}
    _write_json_atomic(sl.record(index), {"commands": task["commands"], "scenes_sha256": scene_shas,
                                          "outputs": outputs, "finished": time.time()})
    print(f"task {index}: done, recorded in {sl.record(index)}")
    for part in parts:  # merged and recorded: the parts are no longer needed
        part.unlink(missing_ok=True)
    if parts:
        print(f"task {index}: deleted its {len(parts)} parts")
    return 0


def run_slurm_merge(manifest_path: Path) -> int:
    """The merge job: every task complete, then the plots and the summary."""
    manifest = json.loads(manifest_path.read_text())
    sl = SlurmLayout(manifest_path.parent)
    states = TaskStates(manifest["tasks"], sl)
    missing = []
    for t in manifest["tasks"]:
        ok, why = states.state(t["index"])
        if not ok:
            missing.append(f"task {t['index']} ({Path(t['scene']).name}): {why}")
    if missing:
        print("autogenerate: error: the batch is not complete:\n  " + "\n  ".join(missing),
              file=sys.stderr)
        return 1
    name, root = manifest["name"], Path(manifest["root"])
    print(f"all {len(manifest['tasks'])} tasks complete")
    return finish_batch(name, root, int(manifest["steps"]), 0.0)


def _tail(text: str, lines: int = 40) -> str:
    rows = text.rstrip().splitlines()
    if len(rows) > lines:
        rows = [f"... ({len(rows) - lines} earlier lines omitted)"] + rows[-lines:]
    return "\n".join("    " + r for r in rows) if rows else "    (no output on stderr)"


def _parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="autogenerate.py",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Batch data generation for toftracer: renders histogram and image scenes\n"
                    "for n values of <var> from the template <root>/<name>.pbrt, converts the\n"
                    "images to TIFF and plots the histograms (manual sections 4.2 and 5.2).",
        epilog="""\
template header (the first '#' lines, '//' starts a comment):
  # n                      number of steps
  # start end              <var> goes linearly from start to end (inclusive)
  # lambdamin lambdamax    wavelength range [nm] -> <lambdamin> <lambdamax>
  # x1 x2 ...              histogram pixels' x -> <xsub>
  # y1 y2 ...              histogram pixels' y -> <ysub>
<file> is the job's output path without extension.

output under <root>/<name>/:
  histograms/scenes/<name>_<n>.pbrt   histograms/output/<name>_<n>.txt
  histograms/images/jpeg/<name>_<n>_<x>_<y>.jpg  .../figures/<name>_<n>_<x>_<y>.svg
  images/scenes/<name>_<n>.pbrt       images/output/<name>_<n>.exr
  images/images/<name>_<n>.tiff

example: autogenerate.py -n corner_batch -r $WORKING -p --jobs 2
exit codes: 0 ok, 1 a child process or plot failed, 2 bad arguments/template/executable""")
    p.add_argument("-n", "--name", required=True, help="batch name; the template is <root>/<name>.pbrt")
    p.add_argument("-r", "--root", required=True, help="working directory holding the template and geometry/")
    p.add_argument("-p", "--path", action="store_true",
                   help='path tracing: use the "tofpath" block (default: bidirectional, "tofbipath")')
    p.add_argument("--toftracer", metavar="PATH", help="toftracer executable (default: $TOF_BINARY, PATH, <root>/bin)")
    p.add_argument("--exrtotiff", metavar="PATH", help="exrtotiff executable (default: $TOF_EXRTOTIFF, PATH, <root>/bin)")
    p.add_argument("-j", "--jobs", type=int, default=1, metavar="N", help="renders to run in parallel (default 1)")
    p.add_argument("--scenes-per-process", type=int, default=1, metavar="N",
                   help="render up to N scenes of a kind in one toftracer process, which starts OpenCL "
                        "once and keeps its kernels (default 1: a process per scene); with --slurm, "
                        "an array task per run of N scenes")
    p.add_argument("--render-arg", action="append", default=[], metavar="ARG",
                   help="extra argument for every toftracer run (repeatable)")
    p.add_argument("--dry-run", action="store_true",
                   help="write the folders and scenes and print the commands, but run nothing")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors and the summary")
    g = p.add_argument_group("Slurm (docs/clusters.md)")
    g.add_argument("--slurm", action="store_true",
                   help="write an sbatch array job (one task per scene) and a merge job under "
                        "<root>/<name>/slurm/ instead of rendering here")
    g.add_argument("--submit", action="store_true",
                   help="with --slurm: submit the tasks not yet complete (by their checksums) "
                        "and the merge job with --dependency=afterok")
    g.add_argument("--split-samples", type=int, default=1, metavar="N",
                   help="with --slurm: render each scene as N array tasks, each a range of its samples "
                        "per pixel written to a partial film (fewer where a scene has fewer than N "
                        "samples), merged per scene by a dependent array job (toftracer merge: the "
                        "same bytes as one render) that deletes the parts (default 1: one task per scene)")
    g.add_argument("--slurm-throttle", type=int, default=0, metavar="N",
                   help="at most N array tasks at once (--array=...%%N; default: no limit)")
    g.add_argument("--slurm-modules", metavar="CMDS", default="",
                   help="shell lines every job runs first, e.g. 'module load pocl' (the template's ${modules})")
    g.add_argument("--slurm-sbatch-arg", action="append", default=[], metavar="ARG",
                   help="an #SBATCH line for both jobs, e.g. --partition=gpu or --time=1:00:00 (repeatable)")
    g.add_argument("--slurm-python", metavar="PATH", help="Python on the compute nodes (default: this one)")
    g.add_argument("--sbatch", metavar="PATH", help="sbatch executable (default: sbatch on PATH)")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error("--jobs must be at least 1")
    if args.scenes_per_process < 1:
        p.error("--scenes-per-process must be at least 1")
    if args.scenes_per_process > 1 and args.split_samples > 1:
        p.error("--scenes-per-process and --split-samples do not combine (a split task renders one scene's samples)")
    if args.submit and not args.slurm:
        p.error("--submit needs --slurm")
    if args.slurm_throttle < 0:
        p.error("--slurm-throttle must be >= 0")
    if args.split_samples < 1:
        p.error("--split-samples must be at least 1")
    if args.split_samples > 1 and not args.slurm:
        p.error("--split-samples needs --slurm (a local batch renders each scene whole)")
    # Values that go into the sbatch scripts (write_slurm checks them all again, with the paths).
    for what, values, lines in (("--slurm-sbatch-arg", args.slurm_sbatch_arg, False),
                                ("--slurm-modules", [args.slurm_modules or ""], True),
                                ("--slurm-python", [args.slurm_python or ""], False)):
        for v in values:
            c = control_character(v, lines)
            if c is not None:
                p.error(f"{what} {v!r} holds the control character {c!r}, which cannot be written into an "
                        "sbatch script")
    return args


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # The jobs' entry points (written into the sbatch scripts): no -n/-r needed.
    if argv[:1] == ["--slurm-task"] and len(argv) == 3 and argv[2].isdigit():
        return run_slurm_task(Path(argv[1]), int(argv[2]))
    if argv[:1] == ["--slurm-merge"] and len(argv) == 2:
        return run_slurm_merge(Path(argv[1]))
    args = _parse_args(argv)
    log: Callable[[str], None] = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    root = Path(os.path.abspath(args.root))
    try:
        if not root.is_dir():
            raise BatchError(f"root directory {root} does not exist")
        tracer = find_executable(args.toftracer, "TOF_BINARY", "toftracer", root)
        converter = find_executable(args.exrtotiff, "TOF_EXRTOTIFF", "exrtotiff", root)
        if not args.dry_run:
            for prog, found, opt, env in (("toftracer", tracer, "--toftracer", "TOF_BINARY"),
                                          ("exrtotiff", converter, "--exrtotiff", "TOF_EXRTOTIFF")):
                if not found:
                    raise BatchError(f"cannot find {prog}: give {opt}, set ${env}, put it on PATH "
                                     f"or into {root / 'bin'}")
        plan = make_plan(args.name, root, args.path, tracer or "toftracer",
                         converter or "exrtotiff", args.render_arg)
        write_hierarchy(plan)
    except BatchError as e:
        print(f"autogenerate: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"autogenerate: error: {e}", file=sys.stderr)
        return 2

    layout, params = plan.layout, plan.params
    log(f"batch '{args.name}': {params.n} step(s), <var> = "
        f"{', '.join(tofdata.format_number(v) for v in params.values())}; "
        f"{len(params.pixels)} histogram pixel(s); {len(plan.scenes)} scenes in {layout.base}")
    if args.slurm:
        try:
            sl, tasks = write_slurm(plan, args, Path(os.path.abspath(__file__)))
            merges = sum(1 for t in tasks if _is_merge(t))
            log(f"Slurm: {len(tasks) - merges} array tasks in {sl.array_script}, "
                + (f"{merges} part merges in {sl.partmerge_script}, " if merges else "")
                + f"merge job {sl.merge_script}, manifest {sl.manifest}")
            if not args.submit:
                q = lambda p: shlex.quote(str(p))  # noqa: E731
                by_hand = (f"  job=$(sbatch --parsable {q(sl.array_script)})\n"
                           + (f"  pm=$(sbatch --parsable --dependency=afterok:$job {q(sl.partmerge_script)})\n"
                              f"  sbatch --dependency=afterok:$job:$pm {q(sl.merge_script)}" if merges else
                              f"  sbatch --dependency=afterok:$job {q(sl.merge_script)}"))
                print(f"autogenerate: wrote the Slurm batch; submit it with the same command and "
                      f"--submit (only tasks not complete are submitted), or by hand:\n{by_hand}")
                return 0
            return submit_slurm(sl, args, log)
        except BatchError as e:
            print(f"autogenerate: error: {e}", file=sys.stderr)
            return 2
        except ChildFailed as e:
            print(f"autogenerate: error: {e}\n  command: {shlex.join(e.cmd.argv)}\n"
                  f"  stderr:\n{_tail(e.stderr)}", file=sys.stderr)
            return 1
    chains = group_renders(plan, args.scenes_per_process, args.jobs)
    if args.dry_run:
        for chain in chains:
            for cmd in chain:
                print(shlex.join(cmd.argv))
        print(f"dry run: wrote {len(plan.scenes)} scenes and the folder hierarchy under "
              f"{layout.base}; rendered nothing")
        return 0

    t0 = time.monotonic()
    try:
        Runner(args.jobs, log).run(chains)
    except ChildFailed as e:
        print(f"autogenerate: error: {e}\n  command: {shlex.join(e.cmd.argv)}\n"
              f"  stderr:\n{_tail(e.stderr)}", file=sys.stderr)
        print("autogenerate: stopped; other renders were cancelled", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("autogenerate: interrupted; renders stopped", file=sys.stderr)
        return 130

    return finish_batch(args.name, root, params.n, time.monotonic() - t0)


def finish_batch(name: str, root: Path, steps: int, seconds: float) -> int:
    """Plots the histograms and prints what the batch wrote (local runs and the Slurm merge)."""
    import tofplot_batch  # matplotlib is loaded only when there is something to plot

    try:
        res = tofplot_batch.plot_batch(name, root, log=None)
    except (OSError, tofdata.TofDataError) as e:
        print(f"autogenerate: error: plotting failed: {e}", file=sys.stderr)
        return 1
    for err in res.errors:
        print(f"autogenerate: error: plot: {err}", file=sys.stderr)

    b = Layout(root, name).base
    jpgs = sum(1 for p in res.written if p.suffix == ".jpg")
    svgs = sum(1 for p in res.written if p.suffix == ".svg")
    print(f"autogenerate: batch '{name}' done in {seconds:.1f} s under {b}:")
    print(f"  {steps:4d} histogram scenes  {b / 'histograms' / 'scenes'}")
    print(f"  {steps:4d} histograms        {b / 'histograms' / 'output'}")
    print(f"  {jpgs:4d} JPEG plots        {b / 'histograms' / 'images' / 'jpeg'}")
    print(f"  {svgs:4d} SVG plots         {b / 'histograms' / 'images' / 'figures'}")
    print(f"  {steps:4d} image scenes      {b / 'images' / 'scenes'}")
    print(f"  {steps:4d} EXR images        {b / 'images' / 'output'}")
    print(f"  {steps:4d} TIFF images       {b / 'images' / 'images'}")
    return 1 if res.errors else 0


if __name__ == "__main__":
    sys.exit(main())
