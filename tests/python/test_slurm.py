"""autogenerate.py --slurm: the sbatch array and merge scripts, the manifest with checksums
and resume, one task per scene or (--split-samples) per sample range with a dependent array of
toftracer merges, first with fake programs (toftracer, sbatch), then end to end on a real
single-node Slurm (munged, slurmctld, slurmd started here on localhost as root).

The real-Slurm test is skipped, saying why, only where those daemons cannot start (not
root, packages missing: scripts/setup.sh installs slurmctld, slurmd, slurm-client, munge).
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, Iterator, List, Optional

import pytest

from toftracer import textio as tofdata
from test_autogenerate import NAME, Batch, _write_exe, batch, real_batch_tools  # noqa: F401  (fixture)

FAKE_SBATCH = r'''#!{python}
"""Fake sbatch: logs its argv and prints a job id."""
import json, os, sys
log = os.environ["FAKE_SBATCH_LOG"]
n = sum(1 for _ in open(log)) if os.path.exists(log) else 0
with open(log, "a") as f:
    f.write(json.dumps(sys.argv[1:]) + "\n")
print(100 + n)
'''


def _slurm_run(batch: Batch, *args: str, env: Optional[Dict[str, str]] = None) -> subprocess.CompletedProcess:
    return batch.run("-p", "--slurm", *args, env=env)


def _task(batch: Batch, index: int, env: Optional[Dict[str, str]] = None) -> subprocess.CompletedProcess:
    manifest = batch.base / "slurm" / "manifest.json"
    e = dict(os.environ, FAKE_LOG=str(batch.log))
    e.update(env or {})
    return subprocess.run([sys.executable, str(batch.script), "--slurm-task", str(manifest), str(index)],
                          capture_output=True, text=True, env=e, timeout=300)


def test_slurm_scripts_manifest_and_resume_with_fakes(batch: Batch, tmp_path: Path) -> None:
    batch.edit_template("# 10", "# 3")
    r = _slurm_run(batch, "--slurm-throttle", "2", "--slurm-modules", "module load pocl/3.1",
                   "--slurm-sbatch-arg=--time=0:10:00")
    assert r.returncode == 0, r.stderr
    assert batch.calls() == []  # nothing rendered here
    sl = batch.base / "slurm"
    array = (sl / "array.sbatch").read_text()
    merge = (sl / "merge.sbatch").read_text()
    # 3 steps x (histogram, image) = 6 tasks, at most 2 at once; per-task logs
    assert "#SBATCH --array=0-5%2\n" in array
    assert f'#SBATCH --output="{sl / "logs"}/task_%A_%a.log"' in array
    assert "#SBATCH --time=0:10:00" in array and "#SBATCH --time=0:10:00" in merge
    assert "\nmodule load pocl/3.1\n" in array and "\nmodule load pocl/3.1\n" in merge
    assert '--slurm-task' in array and '"$SLURM_ARRAY_TASK_ID"' in array
    assert "--slurm-merge" in merge
    m = json.loads((sl / "manifest.json").read_text())
    assert [t["index"] for t in m["tasks"]] == list(range(6))
    kinds = [[c["what"] for c in t["commands"]] for t in m["tasks"]]
    assert kinds.count(["histogram render"]) == 3 and kinds.count(["image render", "EXR to TIFF"]) == 3

    # A task runs its commands and records the checksums; run again, it is skipped.
    r = _task(batch, 1)  # an image task: render, then TIFF
    assert r.returncode == 0, r.stdout + r.stderr
    rec = json.loads((sl / "done" / "task_1.json").read_text())
    outs = [Path(c["output"]) for c in m["tasks"][1]["commands"]]
    assert set(rec["outputs"]) == {str(o) for o in outs}
    assert len(batch.calls()) == 2
    r = _task(batch, 1)
    assert r.returncode == 0 and "skipped" in r.stdout
    assert len(batch.calls()) == 2
    # A changed output (a partial copy, a disk error) fails its checksum: the task reruns.
    outs[1].write_bytes(outs[1].read_bytes()[:-1])
    r = _task(batch, 1)
    assert "does not match its checksum" in r.stdout and len(batch.calls()) == 4
    # A changed scene reruns too.
    scene = Path(m["tasks"][1]["scene"])
    scene.write_text(scene.read_text() + "# edited\n")
    r = _task(batch, 1)
    assert "the scene changed" in r.stdout and len(batch.calls()) == 6
    # A failing render fails the task (exit 1: afterok then holds the merge) and records nothing.
    failing = Path(m["tasks"][0]["scene"])
    r = _task(batch, 0, env={"FAKE_FAIL_ON": failing.parent.parent.name + "/" + failing.name})
    assert r.returncode == 1 and "simulated crash" in r.stderr
    assert not (sl / "done" / "task_0.json").exists()
    assert _task(batch, 9).returncode == 2

    # Submitting: only the tasks not complete go into the array; the merge waits for it.
    for i in (0, 2, 3):
        assert _task(batch, i).returncode == 0
    sbatch = _write_exe(tmp_path / "sbatch", FAKE_SBATCH)
    slog = tmp_path / "sbatch.jsonl"
    r = _slurm_run(batch, "--submit", "--slurm-throttle", "2", "--sbatch", str(sbatch),
                   env={"FAKE_SBATCH_LOG": str(slog)})
    assert r.returncode == 0, r.stderr
    calls = [json.loads(l) for l in slog.read_text().splitlines()]
    # task 1's scene was rewritten unedited by --slurm, so its record no longer matches
    assert calls[0] == ["--parsable", "--array=1,4-5%2", str(sl / "array.sbatch")]
    assert calls[1] == ["--parsable", "--dependency=afterok:100", str(sl / "merge.sbatch")]
    assert "3 of 6 tasks" in r.stdout

    # The merge refuses an incomplete batch, naming what is missing.
    e = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(batch.script), "--slurm-merge", str(sl / "manifest.json")],
                       capture_output=True, text=True, env=e, timeout=300)
    assert r.returncode == 1 and "task 4" in r.stderr and "not run" in r.stderr


def test_slurm_scenes_per_process_with_fakes(batch: Batch) -> None:
    """--slurm --scenes-per-process 3: an array task per run of three scenes of a kind, one
    toftracer process each; its record covers every scene and output of the run."""
    batch.edit_template("# 10", "# 5")
    r = _slurm_run(batch, "--scenes-per-process", "3")
    assert r.returncode == 0, r.stderr
    sl = batch.base / "slurm"
    assert "#SBATCH --array=0-3\n" in (sl / "array.sbatch").read_text()
    m = _manifest(batch)
    assert [len(t["scenes"]) if "scenes" in t else 1 for t in m["tasks"]] == [3, 2, 3, 2]
    hist = m["tasks"][0]
    assert hist["commands"][0]["what"] == "histogram render of 3 scenes"
    assert [Path(s).name for s in hist["scenes"]] == [f"{NAME}_{n}.pbrt" for n in range(3)]
    image = m["tasks"][2]
    assert [c["what"] for c in image["commands"]] == ["image render of 3 scenes"] + ["EXR to TIFF"] * 3

    r = _task(batch, 0)
    assert r.returncode == 0, r.stdout + r.stderr
    tracer = batch.calls("toftracer")
    assert len(tracer) == 3 and len({c["pid"] for c in tracer}) == 1  # three scenes, one process
    rec = json.loads((sl / "done" / "task_0.json").read_text())
    assert set(rec["scenes_sha256"]) == set(hist["scenes"])
    assert set(rec["outputs"]) == {str(batch.base / "histograms" / "output" / f"{NAME}_{n}.txt") for n in range(3)}
    assert "skipped" in _task(batch, 0).stdout and len(batch.calls("toftracer")) == 3
    # Any scene of the run changed: the whole run renders again.
    second = Path(hist["scenes"][1])
    second.write_text(second.read_text() + "# edited\n")
    r = _task(batch, 0)
    assert f"the scene {second.name} changed" in r.stdout and len(batch.calls("toftracer")) == 6
    # Any output of the run missing: the same.
    for i in (1, 2, 3):
        assert _task(batch, i).returncode == 0
    tiff = Path(image["commands"][3]["output"])
    tiff.unlink()
    r = _task(batch, 2)
    assert f"{tiff.name} is missing" in r.stdout and tiff.is_file()
    e = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(batch.script), "--slurm-merge", str(sl / "manifest.json")],
                       capture_output=True, text=True, env=e, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "all 4 tasks complete" in r.stdout


def _manifest(batch: Batch) -> dict:
    return json.loads((batch.base / "slurm" / "manifest.json").read_text())


def test_slurm_split_samples_with_fakes(batch: Batch, tmp_path: Path) -> None:
    """--split-samples 3: each scene a task per sample range, then a dependent array of
    merges; a part counts as complete once its scene's merge is, so resubmitting renders only
    the parts of merges that are missing or corrupted."""
    batch.edit_template("# 10", "# 2")
    batch.edit_template('"integer pixelsamples" [8192]', '"integer pixelsamples" [10]')
    batch.edit_template('"integer pixelsamples" [128]', '"integer pixelsamples" [2]')
    r = _slurm_run(batch, "--split-samples", "3", "--slurm-throttle", "2")
    assert r.returncode == 0, r.stderr
    assert "--dependency=afterok:$job:$pm" in r.stdout  # the by-hand instructions
    sl = batch.base / "slurm"
    m = _manifest(batch)
    tasks = m["tasks"]
    # histograms: 10 spp in 3 ranges; images: 2 spp, so 2 ranges (not 3); per step 3 + 2 parts
    assert [t["kind"] for t in tasks] == ["part"] * 10 + ["merge"] * 4
    assert [t["samples"] for t in tasks[:5]] == [[0, 3], [3, 6], [6, 10], [0, 1], [1, 2]]
    assert [t["parts"] for t in tasks[10:]] == [[0, 1, 2], [3, 4], [5, 6, 7], [8, 9]]
    assert all(tasks[p]["merge"] == t["index"] for t in tasks[10:] for p in t["parts"])
    argv = tasks[1]["commands"][0]["argv"]
    assert argv[argv.index("--samples") + 1] == "3:6" and argv[argv.index("--outfile") + 1].endswith(".tofpart")
    hist0 = batch.base / "histograms" / "output" / f"{NAME}_0.txt"
    merge = tasks[10]["commands"]
    assert merge[0]["argv"][1:5] == ["merge", "--quiet", "-o", str(hist0)]
    assert merge[0]["argv"][5:] == [tasks[i]["commands"][0]["output"] for i in range(3)]
    assert [c["what"] for c in tasks[11]["commands"]] == ["merge of 2 parts", "EXR to TIFF"]
    array = (sl / "array.sbatch").read_text()
    partmerge = (sl / "partmerge.sbatch").read_text()
    assert "#SBATCH --array=0-9%2\n" in array
    assert "#SBATCH --array=10-13%2\n" in partmerge
    assert f'#SBATCH --output="{sl / "logs"}/partmerge_%A_%a.log"' in partmerge
    assert '--slurm-task' in partmerge and '"$SLURM_ARRAY_TASK_ID"' in partmerge

    # A merge before its parts fails (exit 1: afterok holds the final merge), naming them.
    r = _task(batch, 10)
    assert r.returncode == 1 and "part task 0" in r.stderr and "not run" in r.stderr
    assert not hist0.exists()
    for i in (0, 1, 2):
        assert _task(batch, i).returncode == 0
    parts = [Path(tasks[i]["commands"][0]["output"]) for i in range(3)]
    assert all(p.is_file() for p in parts)
    r = _task(batch, 10)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "deleted its 3 parts" in r.stdout and not any(p.exists() for p in parts)
    assert batch.calls()[-1]["merge"] == [[0, 3], [3, 6], [6, 10]]
    # the merged file is what the (fake) unsplit render writes: its histogram at Kd 0.1
    assert tofdata.read_histograms(hist0)[(50, 50)][1][1] == pytest.approx(0.004 * 0.1)
    n_calls = len(batch.calls())
    r = _task(batch, 1)  # its part is gone, but the merge is complete: nothing to do
    assert r.returncode == 0 and f"merged into {hist0.name}" in r.stdout and "skipped" in r.stdout
    assert len(batch.calls()) == n_calls
    for i in (5, 6, 7):  # step 1's histogram parts, not merged yet
        assert _task(batch, i).returncode == 0

    sbatch = _write_exe(tmp_path / "sbatch", FAKE_SBATCH)
    slog = tmp_path / "sbatch.jsonl"

    def submit() -> List[List[str]]:
        slog.unlink(missing_ok=True)
        r = _slurm_run(batch, "--split-samples", "3", "--submit", "--slurm-throttle", "2",
                       "--sbatch", str(sbatch), env={"FAKE_SBATCH_LOG": str(slog)})
        assert r.returncode == 0, r.stderr
        return [json.loads(l) for l in slog.read_text().splitlines()]

    calls = submit()
    assert calls == [["--parsable", "--array=3-4,8-9%2", str(sl / "array.sbatch")],
                     ["--parsable", "--array=11-13%2", "--dependency=afterok:100", str(sl / "partmerge.sbatch")],
                     ["--parsable", "--dependency=afterok:100:101", str(sl / "merge.sbatch")]]
    # A corrupted merged histogram: its merge reruns, and so do its parts (deleted after it).
    hist0.write_bytes(hist0.read_bytes()[:-3])
    calls = submit()
    assert calls[0][1] == "--array=0-4,8-9%2" and calls[1][1] == "--array=10-13%2"
    # The merge job refuses the batch while a merge is missing.
    r = subprocess.run([sys.executable, str(batch.script), "--slurm-merge", str(sl / "manifest.json")],
                       capture_output=True, text=True, env=dict(os.environ, MPLBACKEND="Agg"), timeout=300)
    assert r.returncode == 1 and "task 10" in r.stderr and "does not match its checksum" in r.stderr
    # 1 sample per pixel (--spp, which --check sees too): nothing to split, one task per
    # scene, and no partmerge script is left.
    assert _slurm_run(batch, "--split-samples", "3", "--render-arg=--spp=1").returncode == 0
    assert [t["kind"] for t in _manifest(batch)["tasks"]] == ["render"] * 4
    assert not (sl / "partmerge.sbatch").exists()


def test_split_samples_needs_slurm(batch: Batch) -> None:
    r = batch.run("-p", "--split-samples", "2")
    assert r.returncode == 2 and "--split-samples needs --slurm" in r.stderr
    r = _slurm_run(batch, "--split-samples", "0")
    assert r.returncode == 2 and "at least 1" in r.stderr


# --- a real Slurm -------------------------------------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalSlurm:
    """munged + slurmctld + slurmd on localhost, all state under one folder."""

    def __init__(self, d: Path) -> None:
        self.d = d
        self.conf = d / "slurm.conf"
        self.env = dict(os.environ, SLURM_CONF=str(self.conf))
        self.munge_pid = d / "munge" / "munged.pid"

    def start(self) -> Optional[str]:
        """Starts the daemons; returns why not, or None."""
        d = self.d
        for sub in ("munge", "state", "spool", "logs"):
            (d / sub).mkdir(parents=True, exist_ok=True)
        key = d / "munge" / "munge.key"
        key.write_bytes(os.urandom(128))
        key.chmod(0o600)
        sock = d / "munge" / "munge.socket"
        p = subprocess.run(["munged", "--force", f"--socket={sock}", f"--key-file={key}",
                            f"--pid-file={self.munge_pid}", f"--log-file={d / 'munge' / 'munged.log'}",
                            f"--seed-file={d / 'munge' / 'munged.seed'}"], capture_output=True, text=True)
        if p.returncode != 0:
            return f"munged did not start: {p.stderr.strip()}"
        ncpu = os.cpu_count() or 1
        self.conf.write_text(f"""\
ClusterName=toftest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort={_free_port()}
SlurmdPort={_free_port()}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={sock}
CredType=cred/munge
StateSaveLocation={d / 'state'}
SlurmdSpoolDir={d / 'spool'}
SlurmctldPidFile={d / 'slurmctld.pid'}
SlurmdPidFile={d / 'slurmd.pid'}
SlurmctldLogFile={d / 'slurmctld.log'}
SlurmdLogFile={d / 'slurmd.log'}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SchedulerType=sched/backfill
NodeName=localhost NodeAddr=127.0.0.1 CPUs={ncpu} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
""")
        for argv in (["slurmctld", "-f", str(self.conf), "-c"], ["slurmd", "-f", str(self.conf), "-N", "localhost"]):
            p = subprocess.run(argv, capture_output=True, text=True, env=self.env)
            if p.returncode != 0:
                return f"{argv[0]} did not start: {p.stderr.strip()}"
        for _ in range(60):
            p = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, env=self.env)
            if p.returncode == 0 and p.stdout.strip() in ("idle", "mixed", "allocated"):
                return None
            time.sleep(0.5)
        return f"the node did not come up: sinfo says {p.stdout.strip() or p.stderr.strip()}"

    def wait_idle(self, timeout: float) -> None:
        """Waits until no job is queued or running."""
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            p = subprocess.run(["squeue", "-h"], capture_output=True, text=True, env=self.env)
            if p.returncode == 0 and not p.stdout.strip():
                return
            time.sleep(1)
        raise AssertionError("jobs still queued after %.0f s:\n%s" % (timeout, p.stdout))

    def stop(self) -> None:
        subprocess.run(["scontrol", "shutdown"], capture_output=True, env=self.env)
        time.sleep(1)
        for pidfile in (self.d / "slurmd.pid", self.d / "slurmctld.pid", self.munge_pid):
            try:
                os.kill(int(pidfile.read_text().split()[0]), 15)
            except (OSError, ValueError):
                pass


@pytest.fixture
def local_slurm(tmp_path: Path) -> Iterator[LocalSlurm]:
    missing = [p for p in ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "scontrol")
               if shutil.which(p) is None]
    if missing:
        pytest.skip(f"Slurm daemons cannot start: {', '.join(missing)} not installed "
                    "(scripts/setup.sh installs slurmctld slurmd slurm-client munge)")
    if os.geteuid() != 0:
        pytest.skip("Slurm daemons cannot start: the test runs them as root (SlurmUser=root), "
                    "and this is not root")
    d = Path(f"/tmp/tof_slurm_{os.getpid()}")  # short: munge's socket path has a length limit
    shutil.rmtree(d, ignore_errors=True)
    s = LocalSlurm(d)
    why = s.start()
    if why is not None:
        s.stop()
        pytest.skip(f"Slurm daemons cannot start here: {why}")
    try:
        yield s
    finally:
        s.stop()
        shutil.rmtree(d, ignore_errors=True)


def test_real_slurm_array_job_merge_and_resume(batch: Batch, local_slurm: LocalSlurm) -> None:
    # Two steps, few samples: 4 array tasks (2 histograms, 2 images).
    tracer, converter = real_batch_tools(batch, 256, 1)
    env = dict(local_slurm.env, MPLBACKEND="Agg")

    def submit() -> subprocess.CompletedProcess:
        r = batch.run("-p", "--slurm", "--submit", "--slurm-throttle", "2",
                      "--slurm-modules", "export TOF_SLURM_TEST_MODULES=loaded; echo modules $TOF_SLURM_TEST_MODULES",
                      "--toftracer", tracer, "--exrtotiff", converter, tools=False, env=env)
        assert r.returncode == 0, r.stdout + r.stderr
        return r

    r = submit()
    assert "4 of 4 tasks" in r.stdout and "--array=0-3%2" in r.stdout
    local_slurm.wait_idle(900)
    sl = batch.base / "slurm"
    logs = sorted((sl / "logs").glob("task_*.log"))
    assert len(logs) == 4, [p.name for p in logs]
    assert all("modules loaded" in p.read_text() for p in logs)  # --slurm-modules ran first
    merge_logs = sorted((sl / "logs").glob("merge_*.log"))
    assert len(merge_logs) == 1
    mtext = merge_logs[0].read_text()
    assert "all 4 tasks complete" in mtext and "done in" in mtext, mtext
    for n in range(2):
        h = tofdata.read_histograms(batch.base / "histograms" / "output" / f"{NAME}_{n}.txt")
        d, L = h[(50, 50)]
        assert L.sum() > 0
        assert (batch.base / "images" / "images" / f"{NAME}_{n}.tiff").stat().st_size > 0
        assert (batch.base / "histograms" / "images" / "jpeg" / f"{NAME}_{n}_50_50.jpg").is_file()
    assert all(len(json.loads(p.read_text())["outputs"]) >= 1 for p in (sl / "done").glob("*.json"))
    assert len(list((sl / "done").glob("task_*.json"))) == 4

    # An interrupted batch: one histogram lost, one TIFF truncated. Resubmitting runs
    # exactly those two tasks; the others' outputs are not touched.
    m = json.loads((sl / "manifest.json").read_text())
    hist0 = Path(m["tasks"][0]["commands"][0]["output"])
    tiff1 = Path(m["tasks"][3]["commands"][1]["output"])
    keep = Path(m["tasks"][2]["commands"][0]["output"])
    keep_mtime = keep.stat().st_mtime_ns
    hist0.unlink()
    tiff1.write_bytes(tiff1.read_bytes()[:100])
    r = submit()
    assert "2 of 4 tasks" in r.stdout and "--array=0,3%2" in r.stdout, r.stdout
    local_slurm.wait_idle(900)
    assert hist0.is_file() and tiff1.stat().st_size > 100
    assert keep.stat().st_mtime_ns == keep_mtime
    assert len(sorted((sl / "logs").glob("merge_*.log"))) == 2
    # Every task complete: a third submission renders nothing, only the merge runs.
    r = submit()
    assert "all 4 tasks are complete" in r.stdout
    local_slurm.wait_idle(300)
    assert keep.stat().st_mtime_ns == keep_mtime


def test_real_slurm_split_samples_byte_identical(batch: Batch, local_slurm: LocalSlurm, tmp_path: Path) -> None:
    """--split-samples 2 on a real Slurm: the histogram rendered as two sample ranges and
    merged by the partmerge array job is byte-identical to one unsplit render of the same scene
    and seed, and so is the image (2 samples, 2 parts; its TIFF converted after the merge); a
    corrupted merged histogram is rendered (its parts were deleted) and merged again on
    resubmission, the image is left alone."""
    tracer, converter = real_batch_tools(batch, 256, 2)
    batch.edit_template("# 2\t", "# 1\t")
    env = dict(local_slurm.env, MPLBACKEND="Agg")

    def submit() -> subprocess.CompletedProcess:
        r = batch.run("-p", "--slurm", "--submit", "--split-samples", "2", "--render-arg=--seed=7",
                      "--toftracer", tracer, "--exrtotiff", converter, tools=False, env=env)
        assert r.returncode == 0, r.stdout + r.stderr
        return r

    r = submit()
    # parts: the histogram's (tasks 0, 1), the image's (2, 3); their merges (4, 5)
    assert "6 of 6 tasks" in r.stdout and "(--array=0-3)" in r.stdout, r.stdout
    assert "(--array=4-5 --dependency=afterok:" in r.stdout, r.stdout
    local_slurm.wait_idle(900)
    sl = batch.base / "slurm"
    logs = "\n".join(p.read_text() for p in sorted((sl / "logs").iterdir()))
    singles = {}
    for kind, ext in (("histograms", "txt"), ("images", "exr")):
        single = tmp_path / f"single.{ext}"
        p = subprocess.run([tracer, "--quiet", "--seed=7", "--outfile", str(single),
                            str(batch.base / kind / "scenes" / f"{NAME}_0.pbrt")],
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        merged = batch.base / kind / "output" / f"{NAME}_0.{ext}"
        assert merged.read_bytes() == single.read_bytes(), logs
        singles[kind] = single
    merged, single = batch.base / "histograms" / "output" / f"{NAME}_0.txt", singles["histograms"]
    assert tofdata.read_histograms(merged)[(50, 50)][1].sum() > 0
    assert not list((sl / "parts").iterdir())  # deleted after the verified merge
    pm_logs = list((sl / "logs").glob("partmerge_*.log"))
    assert len(pm_logs) == 2 and all("merge of 2 parts" in p.read_text() for p in pm_logs)
    assert "all 6 tasks complete" in "".join(p.read_text() for p in (sl / "logs").glob("merge_*.log"))
    assert (batch.base / "histograms" / "images" / "jpeg" / f"{NAME}_0_50_50.jpg").is_file()
    tiff = batch.base / "images" / "images" / f"{NAME}_0.tiff"
    tiff_mtime = tiff.stat().st_mtime_ns

    merged.write_bytes(merged.read_bytes()[:-10])
    r = submit()
    assert "3 of 6 tasks" in r.stdout and "(--array=0-1)" in r.stdout, r.stdout
    local_slurm.wait_idle(900)
    assert merged.read_bytes() == single.read_bytes()
    assert tiff.stat().st_mtime_ns == tiff_mtime
    assert not list((sl / "parts").iterdir())


def test_real_slurm_scenes_per_process_byte_identical(batch: Batch, local_slurm: LocalSlurm, tmp_path: Path) -> None:
    """--scenes-per-process 2 on a real Slurm: two array tasks (the two histograms in one
    toftracer process, the two images in another, their TIFFs after), each output
    byte-identical to a render of its scene alone."""
    tracer, converter = real_batch_tools(batch, 256, 2)
    env = dict(local_slurm.env, MPLBACKEND="Agg")
    r = batch.run("-p", "--slurm", "--submit", "--scenes-per-process", "2", "--render-arg=--seed=7",
                  "--toftracer", tracer, "--exrtotiff", converter, tools=False, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 of 2 tasks" in r.stdout and "--array=0-1" in r.stdout, r.stdout
    local_slurm.wait_idle(900)
    sl = batch.base / "slurm"
    logs = "\n".join(p.read_text() for p in sorted((sl / "logs").iterdir()))
    assert "histogram render of 2 scenes" in logs and "image render of 2 scenes" in logs, logs
    assert "all 2 tasks complete" in logs, logs
    for kind, ext in (("histograms", "txt"), ("images", "exr")):
        for n in range(2):
            single = tmp_path / f"single_{n}.{ext}"
            p = subprocess.run([tracer, "--quiet", "--seed=7", "--outfile", str(single),
                                str(batch.base / kind / "scenes" / f"{NAME}_{n}.pbrt")],
                               capture_output=True, text=True, timeout=600)
            assert p.returncode == 0, p.stderr
            assert (batch.base / kind / "output" / f"{NAME}_{n}.{ext}").read_bytes() == single.read_bytes(), logs
    for n in range(2):
        assert (batch.base / "images" / "images" / f"{NAME}_{n}.tiff").stat().st_size > 0
