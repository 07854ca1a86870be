#!/usr/bin/env python3
"""GPU portability without a GPU: compiles every kernel program toftracer builds for the
shipped and test scenes with clang's OpenCL C front end for NVIDIA (nvptx64-nvidia-nvcl)
and AMD (amdgcn-amd-amdhsa, gfx90a, -nogpulib), in OpenCL C 1.2, and checks the kernels'
private memory.

    gpu_compile_check.py --toftracer BUILD/toftracer --source-dir REPO [--clang clang]

With --build-log (a TOF_KERNEL_LOG file, which ctest has every test append to), each feature
set the test suite's own scenes built is compiled too, with the GPU layout.

The program and its -D options come from the host itself (`toftracer --kernel-source`,
host/render/kernel_program.cpp), so this script knows nothing of the feature set. For each
distinct (program, options) of the scenes, with the GPU layout (band-major):

  * -fsyntax-only -Werror for both targets with cl_khr_fp64 (and -DTOF_HAS_FP64, as the
    host adds for such devices), and for NVIDIA once more with the extension switched off and
    no TOF_HAS_FP64: a `double` outside the fp64 guard is then an error, a double literal a
    warning (hence an error), on either target alike (the front end's rule);
  * address-space mistakes are errors in OpenCL C 1.2 (no generic address space).

For each program, the union of every scene's features at --nbands 256 (the most the CLI
accepts; private band arrays grow with it) in the GPU layout is compiled to PTX and AMDGPU
code at -O2, and every kernel's private memory is read back: the PTX local depot
(`.local ... __local_depotN[bytes]`) and AMDGPU's `ScratchSize` (external calls, the math
library that -nogpulib leaves out, counted as 0). Each must stay within PRIVATE_LIMIT.

Exit 0 when everything compiles and fits; 1 otherwise (the compiler output is shown);
77 (ctest's skip code) when clang cannot compile for these targets.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

TARGETS = {
    "nvptx": ["-target", "nvptx64-nvidia-nvcl"],
    "amdgcn": ["-target", "amdgcn-amd-amdhsa", "-mcpu=gfx90a", "-nogpulib"],
}
COMMON = ["-x", "cl", "-Xclang", "-finclude-default-header"]
NO_FP64 = ["-Xclang", "-cl-ext=-cl_khr_fp64"]
# The fp64 guard check is the front end's (OpenCL C 1.2 without cl_khr_fp64 has no double on
# any target): one target is enough.
NO_FP64_TARGET = "nvptx"

# Per work-item private memory allowed for any kernel at 256 bands. Hardware limits are
# far above (NVIDIA: 512 KiB of local memory a thread; AMD gfx90a: about 128 KiB of
# scratch a lane), but private memory beyond a few KiB lives in off-chip memory on both and
# every KiB costs bandwidth, so the kernels are held to 32 KiB.
PRIVATE_LIMIT = 32 * 1024

# Scenes whose program is compiled: the shipped ones and the test data, whatever parses.
SCENE_GLOBS = ["scenes/**/*.pbrt", "tests/data/scenes/**/*.pbrt", "tests/data/scenes/**/*.pbrt.gz",
               "tests/data/scenes_v3/**/*.pbrt", "tests/data/gpu_check/*.pbrt"]
# These must give a program (the others may be fragments or error cases).
REQUIRED = ["scenes/corner/corner.pbrt", "scenes/cornellbox/cornellbox.pbrt",
            "tests/data/gpu_check/all_tofpath.pbrt", "tests/data/gpu_check/all_tofbipath.pbrt",
            "tests/data/gpu_check/alpha_tofbipath.pbrt", "tests/data/gpu_check/v3_materials_tofpath.pbrt",
            "tests/data/gpu_check/v3_materials_tofbipath.pbrt"]


def kernel_source(toftracer: str, scene: Path, out: Path, extra: List[str]) -> Tuple[int, str, str, List[str]]:
    """Runs toftracer --kernel-source; returns (rc, stderr, program, options)."""
    p = subprocess.run([toftracer, "--kernel-source", str(out), *extra, str(scene)],
                       capture_output=True, text=True, cwd=scene.parent)
    if p.returncode != 0:
        return p.returncode, p.stderr, "", []
    prog = re.search(r"^program (\S+)$", p.stdout, re.M)
    opts = re.search(r"^options (.*)$", p.stdout, re.M)
    if not prog or not opts:
        return 1, "unexpected --kernel-source output:\n" + p.stdout, "", []
    return 0, p.stderr, prog.group(1), opts.group(1).split()


def clang(cc: str, target: str, args: List[str], src: Path) -> subprocess.CompletedProcess:
    return subprocess.run([cc, *COMMON, *TARGETS[target], *args, str(src)], capture_output=True, text=True)


def private_sizes(target: str, asm: str) -> Dict[str, int]:
    """Private bytes per kernel from PTX or AMDGPU assembly."""
    sizes: Dict[str, int] = {}
    if target == "nvptx":
        # Each .entry (kernel) and .func has its own local depot
        # (`.local .align A .b8 __local_depotK[BYTES]`); a call stacks the callee's frame on
        # the caller's, so a kernel needs its depot plus the deepest chain of calls.
        own: Dict[str, int] = {}
        calls: Dict[str, set] = {}
        kernels: List[str] = []
        name = None
        for line in asm.splitlines():
            m = re.match(r"^\.(?:visible |weak )?\.?(entry|func)\s+(?:\([^)]*\)\s*)?(\w+)", line)
            if m:
                name = m.group(2)
                own.setdefault(name, 0)
                calls.setdefault(name, set())
                if m.group(1) == "entry":
                    kernels.append(name)
                continue
            if name is None:
                continue
            d = re.search(r"__local_depot\d+\[(\d+)\]", line)
            if d:
                own[name] = max(own[name], int(d.group(1)))
            c = re.match(r"^\s*(\w+),?\s*$", line)  # the callee line of a multi-line call
            if c and c.group(1) in own:
                calls[name].add(c.group(1))

        def frame(f: str, seen: frozenset = frozenset()) -> int:
            if f in seen:  # recursion (OpenCL C forbids it): the cycle counts once
                return 0
            return own.get(f, 0) + max((frame(g, seen | {f}) for g in calls.get(f, ())), default=0)

        return {k: frame(k) for k in kernels}
    # AMDGPU: each kernel's metadata block names it before '; ScratchSize: N'.
    current = None
    for line in asm.splitlines():
        m = re.match(r"^\s*\.amdhsa_kernel\s+(\w+)", line)
        if m:
            current = m.group(1)
        m = re.match(r"^; Kernel info:\s*$", line)
        s = re.match(r"^; ScratchSize: (\d+)", line)
        if s and current:
            sizes[current] = int(s.group(1))
        f = re.match(r"^; Function info:", line)
        if f:
            current = None
    return sizes


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--toftracer", required=True)
    ap.add_argument("--source-dir", required=True)
    ap.add_argument("--clang", default="clang")
    ap.add_argument("--keep", help="keep the generated sources and assembly in this folder")
    ap.add_argument("--build-log", help="a TOF_KERNEL_LOG file: the programs the test suite built, also compiled "
                                        "(each feature set once, whatever its band count)")
    args = ap.parse_args()
    src_dir = Path(args.source_dir).resolve()
    toftracer = str(Path(args.toftracer).resolve())
    cc = shutil.which(args.clang)
    if not cc:
        print(f"SKIP: {args.clang} not found (apt-get install clang)")
        return 77
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="tof_gpu_check_"))
    work.mkdir(parents=True, exist_ok=True)
    probe = work / "probe.cl"
    probe.write_text("__kernel void k(__global float* x) { x[get_global_id(0)] = 1.0f; }\n")
    for t in TARGETS:
        p = clang(cc, t, ["-cl-std=CL1.2", "-fsyntax-only"], probe)
        if p.returncode != 0:
            print(f"SKIP: {cc} cannot compile OpenCL C for {t}:\n{p.stderr}")
            return 77

    failures: List[str] = []
    # 1. Every scene's program, with its own options.
    combos: Dict[Tuple[str, Tuple[str, ...]], Tuple[Path, str]] = {}
    skipped: List[str] = []
    scenes = sorted({p for g in SCENE_GLOBS for p in src_dir.glob(g)})
    for i, scene in enumerate(scenes):
        rel = str(scene.relative_to(src_dir))
        out = work / f"scene{i}.cl"
        rc, err, prog, opts = kernel_source(toftracer, scene, out, [])
        if rc != 0:
            if rel in REQUIRED:
                failures.append(f"{rel}: toftracer --kernel-source failed (exit {rc}):\n{err}")
            else:
                skipped.append(f"{rel} (exit {rc}: {err.strip().splitlines()[-1] if err.strip() else ''})")
            continue
        key = (prog, tuple(opts))
        if key not in combos:
            combos[key] = (out, rel)
    print(f"{len(scenes)} scene files, {len(combos)} distinct programs; not scenes (fragments, error cases): "
          f"{len(skipped)}")
    # The test suite's own scenes (mostly written by the C++ tests), as the host built them on
    # the CPU: the same features with the GPU layout, each feature set once. TOF_LANES_OK
    # (and TOF_LANES_SCALAR_LOBES, TOF_LANES_SCALAR_VERTEX) compile the lanes kernel, which only CPUs build
    # (host/render/kernel_program.cpp); -cl-opt-disable is the tests' TOF_KERNEL_OPT=0, not a
    # feature (the GPU compile below is at -O2 either way).
    def features(opts: Sequence[str]) -> Tuple[str, ...]:
        drop = ("-cl-std=", "-DTOF_NBANDS=", "-DTOF_HAS_FP64", "-DTOF_NO_FP64", "-DTOF_BAND_MAJOR", "-DTOF_LANES_OK",
                "-DTOF_LANES_SCALAR_LOBES", "-DTOF_LANES_SCALAR_VERTEX", "-cl-opt-disable")
        return tuple(sorted(o for o in opts if not o.startswith(drop)))
    seen = {(prog, features(opts)) for prog, opts in combos}
    source_of = {prog: src for (prog, _), (src, _) in combos.items()}
    if args.build_log and Path(args.build_log).is_file():
        added = 0
        for line in Path(args.build_log).read_text().splitlines():
            parts = line.split()
            if len(parts) < 2 or parts[0] not in source_of:
                continue  # kernels/tests/ probes, or a program no scene builds
            prog, opts = parts[0], parts[1:]
            key = (prog, features(opts))
            if key in seen:
                continue
            seen.add(key)
            nb = [o for o in opts if o.startswith("-DTOF_NBANDS=")]
            gpu_opts = ["-cl-std=CL1.2", *nb, *key[1], "-DTOF_BAND_MAJOR"]
            combos[(prog, tuple(gpu_opts))] = (source_of[prog], "the test suite")
            added += 1
        print(f"{added} more feature sets from the test suite's builds ({args.build_log})")
    for s in skipped:
        print(f"  skipped {s}")
    n = 0
    # The front-end runs are independent: one per core at a time (this test runs last, alone).
    jobs = [(prog, opts, src, rel, t, fp64, extra)
            for (prog, opts), (src, rel) in sorted(combos.items())
            for t in TARGETS
            for fp64, extra in (("fp64", ["-DTOF_HAS_FP64"]), ("no fp64", NO_FP64))
            if fp64 == "fp64" or t == NO_FP64_TARGET]
    # 2. The union of the features per program at 256 bands: private memory. One union per
    # TOF_RAYS_PER_ITEM of the program (media outside the lanes kernel need 1, the others 16), so both traversals are measured.
    union: Dict[str, Dict[str, str]] = {}
    witness: Dict[str, str] = {}
    for (prog, opts), (src, rel) in combos.items():
        rpi = next((o for o in opts if o.startswith("-DTOF_RAYS_PER_ITEM=")), "")
        key = f"{prog} {rpi.partition('=')[2]} rays/item" if rpi else prog
        u = union.setdefault(key, {})
        witness.setdefault(key, rel)
        for o in opts[1:]:
            name, _, value = o.partition("=")
            if name == "-DTOF_TEX_STACK":
                value = str(max(int(value), int(u.get(name, "0") or 0)))
            u[name] = value
    # The -O2 compiles (seconds each) start first, the front-end runs beside them.
    union_jobs = []
    for prog, u in sorted(union.items()):
        u["-DTOF_NBANDS"] = "256"
        scene = src_dir / witness[prog]
        src = work / f"union_{prog.replace(' ', '_').replace('/', '_')}"
        rc, err, _, _ = kernel_source(toftracer, scene, src, ["--nbands", "256"])
        if rc != 0:
            failures.append(f"{prog}: --kernel-source at 256 bands failed:\n{err}")
            continue
        # The GPU layout (-DTOF_BAND_MAJOR, in the union); path-major measured the same.
        opts = [f"{k}={v}" if v else k for k, v in sorted(u.items())]
        for t in TARGETS:
            extra = ["-mllvm", "-amdgpu-assume-external-call-stack-size=0"] if t == "amdgcn" else []
            asm = work / f"union_{prog.replace(' ', '_').replace('/', '_')}.band.{t}.s"
            union_jobs.append((prog, t, asm,
                               ["-cl-std=CL1.2", *opts, "-DTOF_HAS_FP64", "-O2", "-S", "-o", str(asm), *extra], src))
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        pending = [pool.submit(clang, cc, j[1], j[3], j[4]) for j in union_jobs]
        results = list(pool.map(lambda j: clang(cc, j[4], [*j[1], *j[6], "-fsyntax-only", "-Werror"], j[2]), jobs))
        union_results = [f.result() for f in pending]
    for (prog, opts, src, rel, t, fp64, extra), p in zip(jobs, results):
        n += 1
        status = "ok" if p.returncode == 0 else "FAILED"
        print(f"{status:6s} {t:6s} {fp64:7s} {prog} ({rel}) {' '.join(opts[1:])}")
        if p.returncode != 0:
            failures.append(f"{prog} for {t} ({fp64}), options {' '.join(opts)} (from {rel}):\n"
                            + "\n".join(p.stderr.splitlines()[:60]))

    print(f"\nprivate memory per work-item at 256 bands, all features (limit {PRIVATE_LIMIT} bytes):")
    for (prog, t, asm, _, _), p in zip(union_jobs, union_results):
        if p.returncode != 0:
            failures.append(f"{prog} (band-major) for {t} at -O2:\n" + "\n".join(p.stderr.splitlines()[:60]))
            continue
        sizes = private_sizes(t, asm.read_text())
        if not sizes:
            failures.append(f"{prog} for {t}: no kernels found in {asm}")
        print(f"  {prog:16s} band-major {t:6s} " + ", ".join(f"{k} {v}" for k, v in sorted(sizes.items())))
        for k, v in sizes.items():
            if v > PRIVATE_LIMIT:
                failures.append(f"{prog} (band-major, {t}): kernel {k} needs {v} bytes of private memory "
                                f"per work-item at 256 bands, more than {PRIVATE_LIMIT}")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    if failures:
        print(f"\n{len(failures)} failure(s):")
        for f in failures:
            print("---\n" + f)
        return 1
    print(f"\nall {n} front-end compiles and the private-memory checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
