"""autogenerate.py --slurm writes no value into an sbatch script that could end its line:
a control character in an #SBATCH argument, the Python path, the modules, the batch name or
the folders is refused (exit 2) before any script is written. A newline in
--slurm-sbatch-arg was written verbatim into array.sbatch and merge.sbatch, so the text after
it ran as a shell command on the compute node."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from test_autogenerate import NAME, Batch, batch  # noqa: F401  (fixture)

INJECTED = "touch /tmp/tof_injected"


def slurm(batch: Batch, *args: str) -> subprocess.CompletedProcess:
    return batch.run("-p", "--slurm", *args)


def scripts(batch: Batch) -> list:
    sl = batch.base / "slurm"
    return [p for p in (sl / "array.sbatch", sl / "merge.sbatch", sl / "partmerge.sbatch") if p.exists()]


@pytest.mark.parametrize("args, what", [
    (["--slurm-sbatch-arg", "--time=1:00:00\n" + INJECTED], "--slurm-sbatch-arg"),
    (["--slurm-sbatch-arg=--partition=gpu\r" + INJECTED], "--slurm-sbatch-arg"),
    (["--slurm-sbatch-arg=--comment=a\x1b[2Kb"], "--slurm-sbatch-arg"),
    (["--slurm-sbatch-arg=--comment=a\u2028b"], "--slurm-sbatch-arg"),
    (["--slurm-python", "/usr/bin/python3\n" + INJECTED], "--slurm-python"),
    (["--slurm-modules", "module load pocl\r" + INJECTED], "--slurm-modules"),
    (["--slurm-modules", "module load pocl\x01"], "--slurm-modules"),
])
def test_control_characters_in_options_are_refused(batch: Batch, args: list, what: str) -> None:
    r = slurm(batch, *args)
    assert r.returncode == 2, r.stdout + r.stderr
    assert what in r.stderr and "holds the control character" in r.stderr
    assert "which cannot be written into an sbatch script" in r.stderr
    assert scripts(batch) == []


def test_modules_are_shell_lines(batch: Batch) -> None:
    # --slurm-modules is shell code by design ("shell lines every job runs first"): its
    # newlines separate commands.
    batch.edit_template("# 10", "# 2")
    r = slurm(batch, "--slurm-modules", "module load pocl\nmodule load python", "--slurm-sbatch-arg=--time=0:10:00")
    assert r.returncode == 0, r.stderr
    for p in scripts(batch):
        text = p.read_text()
        assert "\nmodule load pocl\nmodule load python\n" in text
        assert "#SBATCH --time=0:10:00\n" in text
        assert '#SBATCH --job-name="tof_' + NAME in text
        assert subprocess.run(["bash", "-n", str(p)]).returncode == 0


def _batch_at(batch: Batch, tmp_path: Path, root_name: str, name: str = NAME) -> subprocess.CompletedProcess:
    root = tmp_path / root_name
    shutil.copytree(batch.root, root)
    if name != NAME:
        (root / f"{NAME}.pbrt").rename(root / f"{name}.pbrt")
    (root / f"{name}.pbrt").write_text((root / f"{name}.pbrt").read_text().replace("# 10", "# 2", 1))
    argv = [sys.executable, str(batch.script), "-n", name, "-r", str(root), "-p", "--slurm",
            "--toftracer", str(batch.toftracer), "--exrtotiff", str(batch.exrtotiff)]
    env = dict(os.environ, FAKE_LOG=str(batch.log))
    return subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)


def test_control_characters_in_paths_and_names_are_refused(batch: Batch, tmp_path: Path) -> None:
    r = _batch_at(batch, tmp_path, "root\n" + INJECTED)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "the Slurm folder" in r.stderr and "holds the control character '\\n'" in r.stderr
    assert not list((tmp_path / ("root\n" + INJECTED)).rglob("*.sbatch"))
    r = _batch_at(batch, tmp_path, "root2", name='my"batch')
    assert r.returncode == 2, r.stdout + r.stderr
    assert "the batch name 'my\"batch' holds \"" in r.stderr
    assert not list((tmp_path / "root2").rglob("*.sbatch"))


def test_a_root_with_spaces_and_quotes_is_quoted(batch: Batch, tmp_path: Path) -> None:
    # Spaces, a single quote and a dollar sign in the path: the exec lines shell-quote it.
    r = _batch_at(batch, tmp_path, "it's a $HOME root")
    assert r.returncode == 0, r.stdout + r.stderr
    sl = tmp_path / "it's a $HOME root" / NAME / "slurm"
    for p in (sl / "array.sbatch", sl / "merge.sbatch"):
        text = p.read_text()
        exec_line = [line for line in text.splitlines() if line.startswith("exec ")][0]
        words = subprocess.run(["bash", "-c", 'printf "%s\\n" ' + exec_line[len("exec "):]],
                               capture_output=True, text=True, env={"SLURM_ARRAY_TASK_ID": "3", "PATH": "/usr/bin:/bin"}
                               ).stdout.splitlines()
        assert str(sl / "manifest.json") in words
