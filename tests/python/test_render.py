"""toftracer.render, the Python render call: a thin wrapper over the binary.

A 12 x 9 corner at 4 samples (the feature set of test_outputs.py, so the
kernels are built once for both): the wrapper's output is the command line's
byte for byte with the same seed, with the scene given as a file or as text,
its result is the FilmData toftracer.read gives for the CLI's file, options
become flags, progress reaches a callback, temporary files go away, and a bad
scene raises RenderError with its file:line:col and exit code."""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import toftracer
from toftracer.render import TEXT_SCENE_NAME, command_line, find_binary

from conftest import SOURCE_DIR

BINARY = os.environ.get("TOF_BINARY") or str(SOURCE_DIR / "build" / "toftracer")
GEOMETRY_DIR = SOURCE_DIR / "scenes" / "corner"

pytestmark = pytest.mark.skipif(not Path(BINARY).is_file(), reason="toftracer not built")

# Relative include: resolves against the scene file's folder (or render's base_dir).
SCENE = """LookAt 2 2 2  0 0.5 1  0 0 1
Camera "perspective" "float fov" [60]
Film "histogram" "integer xresolution" [12] "integer yresolution" [9]
  "float range" [12] "float binsize" [0.05] "string filename" ["corner_small.txt"]
SurfaceIntegrator "tofpath" "integer maxdepth" [3]
Sampler "random" "integer pixelsamples" [16]
WorldBegin
LightSource "point" "point from" [2 2 2] "spectrum I" [400 5 1000 5]
Material "matte" "spectrum Kd" [400 0.8 1000 0.8]
Include "geometry/room_geometry.pbrt"
WorldEnd
"""


@pytest.fixture(autouse=True)
def binary(monkeypatch):
    monkeypatch.setenv("TOFTRACER_BIN", BINARY)
    return BINARY


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    """The command line's render: the scene file next to the geometry, seed 5, 4 spp."""
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "geometry").symlink_to(GEOMETRY_DIR / "geometry")
    scene = tmp / "small.pbrt"
    scene.write_text(SCENE)
    for ext in ("txt", "h5"):
        r = subprocess.run([BINARY, "--quiet", "--spp", "4", "--seed", "5", "--outfile", str(tmp / f"cli.{ext}"),
                            str(scene)], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    return tmp, scene


def test_file_scene_writes_the_command_lines_bytes(cli, tmp_path):
    tmp, scene = cli
    out = tmp_path / "py.txt"
    f = toftracer.render(scene, spp=4, seed=5, outfile=out, quiet=True)
    assert out.read_bytes() == (tmp / "cli.txt").read_bytes()
    ref = toftracer.read(tmp / "cli.txt", binsize=0.05, shape=(9, 12), nbins=240)
    assert f.film == "histogram" and f.data.shape == (9, 12, 240)
    assert np.array_equal(f.data, ref.data) and f.data.sum() > 0


def test_text_scene_into_a_temporary_folder_equals_the_command_line(cli, tmp_path, monkeypatch):
    tmp, _ = cli
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where render's temporary files go
    work = tmp_path / "base"
    work.mkdir()
    (work / "geometry").symlink_to(GEOMETRY_DIR / "geometry")
    f = toftracer.render(SCENE, spp=4, seed=5, base_dir=work, quiet=True)
    # outfile=None renders in the film's own format (text here) into a temporary folder
    ref = toftracer.read(tmp / "cli.txt", binsize=0.05, shape=(9, 12), nbins=240)
    assert np.array_equal(f.data, ref.data) and f.binsize == 0.05
    # HDF5 carries the metadata: the same FilmData as reading the CLI's .h5
    h = toftracer.render(SCENE, spp=4, seed=5, base_dir=work, outfile=tmp_path / "py.h5", quiet=True)
    ref_h = toftracer.read(tmp / "cli.h5")
    assert np.array_equal(h.data, ref_h.data)
    assert h.meta["seed"] == 5 and h.meta["spp"] == 4 and h.meta["scene_file"] == TEXT_SCENE_NAME
    # nothing left behind: the temporary scene in base_dir, the temporary output folder
    assert sorted(p.name for p in work.iterdir()) == ["geometry"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base", "py.h5"]


def test_a_different_seed_changes_the_render(cli):
    _, scene = cli
    a = toftracer.render(scene, spp=4, seed=5, quiet=True)
    b = toftracer.render(scene, spp=4, seed=6, quiet=True)
    assert not np.array_equal(a.data, b.data)  # the seed reaches the binary
    # two estimates of one image: the totals agree within the noise of 432 samples
    assert a.data.sum() == pytest.approx(b.data.sum(), rel=0.2)


def test_bad_scene_text_raises_with_file_line_col_and_exit_code(tmp_path):
    bad = SCENE.replace('Include "geometry/room_geometry.pbrt"', 'Shape "spherex" "float radius" [1]')
    with pytest.raises(toftracer.RenderError) as e:
        toftracer.render(bad, spp=1, base_dir=tmp_path)
    err = e.value
    assert (err.file, err.line, err.col, err.returncode) == (TEXT_SCENE_NAME, 10, 7, 2)
    assert 'unknown Shape "spherex"' in err.message and f"{TEXT_SCENE_NAME}:10:7: error:" in str(err)
    assert list(tmp_path.iterdir()) == []  # the temporary scene is removed


def test_bad_scene_file_names_the_file(tmp_path):
    p = tmp_path / "bad.pbrt"
    p.write_text('WorldBegin\nShape "sphere" "float radius" [abc]\nWorldEnd\n')
    with pytest.raises(toftracer.RenderError) as e:
        toftracer.render(p, spp=1, outfile=tmp_path / "x.txt")
    assert e.value.file == str(p) and e.value.line == 2 and e.value.returncode == 2
    assert not (tmp_path / "x.txt").exists()
    with pytest.raises(FileNotFoundError):
        toftracer.render(tmp_path / "missing.pbrt")


def test_progress_callback_gets_the_bar_and_the_statistics_line(cli):
    _, scene = cli
    pieces = []
    toftracer.render(scene, spp=4, seed=5, progress=pieces.append)
    text = "".join(pieces)
    assert "Rendering" in text and "samples" in text and "rays" in text
    assert all(p.endswith(("\r", "\n")) for p in pieces[:-1])


def test_options_become_flags():
    cmd = command_line("s.pbrt", spp=8, seed=1, outfile="o.h5", binary="/bin/tof",
                       memory_budget=64, keep_bands=True, trace_past_range=False, device=[0, 2],
                       schedule="fused", nbands=None)
    assert cmd == ["/bin/tof", "--spp", "8", "--seed", "1", "--outfile", "o.h5", "--memory-budget", "64",
                   "--keep-bands", "--device", "0,2", "--schedule", "fused", "s.pbrt"]


def test_binary_lookup(monkeypatch, tmp_path):
    assert find_binary("/x/toftracer") == "/x/toftracer"
    assert find_binary() == BINARY  # TOFTRACER_BIN
    monkeypatch.delenv("TOFTRACER_BIN")
    tree = Path(toftracer.__file__).resolve().parents[2] / "build" / "toftracer"
    if tree.is_file():
        assert find_binary() == str(tree)  # the build folder next to the package comes before PATH
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "toftracer").write_text("#!/bin/sh\n")
    (fake / "toftracer").chmod(0o755)
    module = sys.modules["toftracer.render"]  # (toftracer.render is the function)
    monkeypatch.setattr(module, "__file__", str(tmp_path / "pkg" / "toftracer" / "render.py"))
    monkeypatch.setenv("PATH", str(fake))
    assert find_binary() == str(fake / "toftracer")  # then PATH
    monkeypatch.setenv("PATH", str(tmp_path / "none"))
    with pytest.raises(FileNotFoundError, match="TOFTRACER_BIN"):
        find_binary()
