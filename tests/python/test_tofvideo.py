"""scripts/tofvideo.py on a cube made here: frame count and order, the
normalisations' closed forms (grey map, no time stamp), GIF and MP4
(ffmpeg) frame counts, bad input exit codes."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conftest import SCRIPTS

import toftracer


def cube(tmp: Path) -> Path:
    # 6 x 8 pixels, 10 bins of 0.1 m; bin t lights pixel (x = t % 8, y = t % 6)
    # with value t + 1, and bins 0 and 9 are empty (frames run 1..8).
    a = np.zeros((6, 8, 10), dtype=np.float32)
    for t in range(1, 9):
        a[t % 6, t % 8, t] = t + 1
    a[0, 0, 4] = 1.0  # a second, dimmer pixel in frame t = 4
    p = tmp / "c.npy"
    np.save(p, a)
    return p


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / "tofvideo.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def frames(d: Path) -> list:
    return [np.asarray(Image.open(p)) for p in sorted(d.glob("frame_*.png"))]


def test_frames_and_normalisations(tmp_path):
    c = cube(tmp_path)
    common = ["--binsize", "0.1", "--cmap", "gray", "--gamma", "1", "--zoom", "1", "--no-timestamp",
              "--percentile", "100"]
    r = run(c, f"{tmp_path}/g/", "--norm", "global", *common)
    assert r.returncode == 0, r.stderr
    g = frames(tmp_path / "g")
    assert len(g) == 8  # bins 1..8: the first to the last nonzero bin
    for i, f in enumerate(g):
        t = i + 1
        assert f.shape == (6, 8, 3)
        assert f[t % 6, t % 8, 0] == round(255 * (t + 1) / 9)  # one scale: the cube's maximum, 9
    assert g[3][0, 0, 0] == round(255 * 1 / 9)
    r = run(c, f"{tmp_path}/f/", "--norm", "frame", *common)
    assert r.returncode == 0, r.stderr
    f = frames(tmp_path / "f")
    for i, fr in enumerate(f):
        t = i + 1
        assert fr[t % 6, t % 8, 0] == 255  # each frame's own maximum is white
    assert f[3][0, 0, 0] == round(255 * 1 / 5)
    r = run(c, f"{tmp_path}/l/", "--norm", "log", *common)
    l = frames(tmp_path / "l")
    # log: 6 decades below the maximum (9) -> value 1 sits at (log10(1/9) + 6) / 6
    assert l[3][0, 0, 0] == round(255 * (np.log10(1 / 9) + 6) / 6)
    # the time stamp is drawn (top-left corner differs)
    r = run(c, f"{tmp_path}/s/", "--binsize", "0.1", "--zoom", "20")
    assert r.returncode == 0
    s = frames(tmp_path / "s")
    assert s[0].shape == (120, 160, 3) and s[0][4:14, 4:60].min() == 0 and s[0][4:14, 4:60].max() > 200  # white text on black


def test_gif_and_mp4(tmp_path):
    c = cube(tmp_path)
    r = run(c, tmp_path / "v.gif", "--binsize", "0.1")
    assert r.returncode == 0, r.stderr
    im = Image.open(tmp_path / "v.gif")
    assert im.n_frames == 8
    if shutil.which("ffmpeg") is None:
        pytest.skip("ffmpeg not installed")
    r = run(c, tmp_path / "v.mp4", "--binsize", "0.1", "--step", "2")
    assert r.returncode == 0, r.stderr
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames,width",
                            "-of", "csv=p=0", str(tmp_path / "v.mp4")], capture_output=True, text=True)
    width, n = probe.stdout.strip().split(",")
    assert int(n) == 4 and int(width) % 2 == 0  # bins 1..8 in steps of 2; even width for yuv420p


def test_bad_input(tmp_path):
    c = cube(tmp_path)
    assert run(c, tmp_path / "v.avi", "--binsize", "0.1").returncode == 2
    r = run(c, tmp_path / "v.gif")  # .npy without --binsize
    assert r.returncode == 2 and "--binsize" in r.stderr
    assert run(tmp_path / "missing.h5", tmp_path / "v.gif").returncode == 2
    assert not (tmp_path / "v.gif").exists()
