#!/usr/bin/env python3
"""Interleaved --profile medians of several toftracer binaries or settings.

Runs each configuration in turn, REPS rounds after one untimed warm-up round,
and prints the median of each --profile row, of the process's CPU time (user +
system) and of its whole wall time to exit ("process"), one column a
configuration, then the same rows' minimum over the reps. Only figures from one run of
this script compare: the host's speed moves between runs (BENCHMARKS.md).

  python3 bench/interleave.py SPP REPS SCENE "label|binary[|extra args[|ENV=v,ENV2=v]]" ...

For example, two binaries on the corner frame of bench/vs_mitransient.py
(--write-scenes DIR writes it):
  python3 bench/interleave.py 1024 5 DIR/corner_transient.pbrt "old|/tmp/old_toftracer" "new|build/toftracer"
"""
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def main():
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    spp, reps, scene = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    cfgs = [c.split("|") for c in sys.argv[4:]]
    res = {c[0]: {} for c in cfgs}
    with tempfile.TemporaryDirectory(prefix="interleave_") as tmp:
        for r in range(reps + 1):
            for c in cfgs:
                label, binary = c[0], c[1]
                args = c[2].split() if len(c) > 2 and c[2] else []
                env = dict(os.environ)
                if len(c) > 3 and c[3]:
                    for kv in c[3].split(","):
                        k, v = kv.split("=", 1)
                        env[k] = v
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                out = subprocess.run([binary, scene, "--spp", spp, "--outfile", os.path.join(tmp, label + ".txt"),
                                      "--quiet", "--profile"] + args, capture_output=True, text=True, env=env)
                t1 = time.perf_counter()
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                if out.returncode:
                    sys.exit(out.stderr)
                if r == 0:
                    continue  # warm-up: kernel caches
                cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
                res[label].setdefault("cpu", []).append(cpu)
                res[label].setdefault("process", []).append(t1 - t0)
                for line in (out.stdout + out.stderr).splitlines():
                    m = re.match(r"(\S.*?)\s{2,}([0-9.]+) s", line)
                    if m:
                        res[label].setdefault(m.group(1), []).append(float(m.group(2)))
    rows = [k for k in res[cfgs[0][0]] if k not in ("cpu", "process")] + ["cpu", "process"]
    print("%-18s" % "", "".join("%14s" % c[0] for c in cfgs))
    for row in rows:
        print("%-18s" % row, "".join("%14.4f" % statistics.median(res[c[0]].get(row, [0])) for c in cfgs))
    # The fastest rep of each: a busy host only adds time, so where its speed
    # drifts within the run the minimum is the steadier figure.
    print("minimum over the reps")
    for row in rows:
        print("%-18s" % row, "".join("%14.4f" % min(res[c[0]].get(row, [0])) for c in cfgs))


if __name__ == "__main__":
    main()
