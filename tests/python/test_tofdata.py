"""Tests of toftracer.textio (formerly scripts/tofdata.py): histogram, ground-truth, signal and template readers."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toftracer import textio as tofdata


def write(tmp_path: Path, text: str, name: str = "h.txt") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def window_sum(d: np.ndarray, L: np.ndarray, lo: float, hi: float) -> float:
    """Sum of bins whose lower edge is in [lo, hi) (half a bin of slack for %f rounding)."""
    return float(L[(d >= lo - 0.005) & (d < hi - 0.005)].sum())


# --- the original tool's output --------------------------------------------

def test_corner_reference_values(corner_txt: Path) -> None:
    hists = tofdata.read_histograms(corner_txt)
    assert list(hists) == [(50, 50)]
    d, L = hists[(50, 50)]
    assert d.shape == L.shape == (1500,)
    assert d.dtype == np.float64
    np.testing.assert_allclose(d, np.arange(1500) * 0.01, atol=2e-6)
    first = np.flatnonzero(L)[0]
    assert d[first] == pytest.approx(5.38, abs=1e-9)
    assert window_sum(d, L, 5.30, 5.50) == pytest.approx(0.008514, abs=1e-6)
    assert window_sum(d, L, 5.50, 15.0) == pytest.approx(0.013575, abs=1e-6)
    assert L.sum() == pytest.approx(0.022089, abs=1e-5)
    assert np.all(L >= 0)


# --- format variants ----------------------------------------------------------

def test_multiple_pixels_any_whitespace(tmp_path: Path) -> None:
    text = ("# 0 0 0.5 1.25 1.5 2.5\n"
            "#1 0\t0.5\n 3e-2\n\n"
            "# 2 7\n"
            "# 3 4 1e1 -0 12.000000000 4.2949673e+09")
    h = tofdata.read_histograms(write(tmp_path, text))
    assert sorted(h) == [(0, 0), (1, 0), (2, 7), (3, 4)]
    np.testing.assert_array_equal(h[(0, 0)][0], [0.5, 1.5])
    np.testing.assert_array_equal(h[(0, 0)][1], [1.25, 2.5])
    np.testing.assert_array_equal(h[(1, 0)][1], [0.03])
    assert h[(2, 7)][0].size == 0 and h[(2, 7)][1].size == 0
    np.testing.assert_array_equal(h[(3, 4)][0], [10.0, 12.0])
    assert h[(3, 4)][1][1] == pytest.approx(4294967300.0)


def test_percent_g_and_percent_f_agree(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    d = np.arange(20) * 0.01 + 5.0
    L = rng.random(20) * 1e-3
    f = "# 5 6 " + " ".join(f"{a:f} {b:f}" for a, b in zip(d, L))
    g = "# 5 6 " + " ".join(f"{a:.9g} {b:.9g}" for a, b in zip(d, L))
    hf = tofdata.read_histograms(write(tmp_path, f, "f.txt"))[(5, 6)]
    hg = tofdata.read_histograms(write(tmp_path, g, "g.txt"))[(5, 6)]
    np.testing.assert_allclose(hf[0], hg[0], atol=1e-6)
    np.testing.assert_allclose(hf[1], hg[1], atol=1e-6)
    np.testing.assert_allclose(hg[1], L, rtol=1e-8)


def test_empty_file_has_no_pixels(tmp_path: Path) -> None:
    assert tofdata.read_histograms(write(tmp_path, "")) == {}
    assert tofdata.read_histograms(write(tmp_path, " \n\t\n")) == {}


def test_pathlike_and_str(tmp_path: Path) -> None:
    p = write(tmp_path, "# 1 2 3 4")
    assert tofdata.read_histograms(str(p)).keys() == tofdata.read_histograms(p).keys()


# --- errors carry a position ------------------------------------------------

@pytest.mark.parametrize("text, line, col, fragment", [
    ("# 0 0 1 2\n# 1 1 1 2 3\n", 2, 1, "odd number of values"),
    ("# 0 0 1 2\n# 1 1 1 x2\n", 2, 9, "not a number: 'x2'"),
    ("# 0 0 1 2\n\n  # 1 1 1 2\n  # 0 0 5 6\n", 4, 3, "appears twice (first at line 1)"),
    ("0 0 1 2", 1, 1, "data before the first '#'"),
    ("# 0 0 1 2 #", 1, 11, "needs 'x y'"),
    ("# 0\n", 1, 1, "needs 'x y'"),
    ("# 0.5 1 2 3", 1, 1, "must be integers"),
    ("# -1 1 2 3", 1, 1, "negative"),
])
def test_malformed_histograms(tmp_path: Path, text: str, line: int, col: int, fragment: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(tofdata.TofDataError) as ei:
        tofdata.read_histograms(p)
    e = ei.value
    assert (e.line, e.col) == (line, col)
    assert fragment in str(e)
    assert str(e).startswith(f"{p}:{line}:{col}: ")
    assert isinstance(e, ValueError)


def test_missing_file_is_oserror(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        tofdata.read_histograms(tmp_path / "nope.txt")


# --- ground truth -------------------------------------------------------------

def test_groundtruth(tmp_path: Path) -> None:
    gt = tofdata.read_groundtruth(write(tmp_path, "# 0 0 5.38 0.0085 # 1 0 6.000000 0.25\n"))
    assert gt == {(0, 0): (5.38, 0.0085), (1, 0): (6.0, 0.25)}


@pytest.mark.parametrize("text, found", [("# 0 0 1 2\n# 3 4 1 2 5 6\n", 2), ("# 0 0 1 2 # 3 4", 0)])
def test_groundtruth_needs_one_pair(tmp_path: Path, text: str, found: int) -> None:
    with pytest.raises(tofdata.TofDataError) as ei:
        tofdata.read_groundtruth(write(tmp_path, text))
    assert f"pixel (3, 4)" in str(ei.value) and f"found {found}" in str(ei.value)
    assert ei.value.line == (2 if found == 2 else 1)


# --- signal -------------------------------------------------------------------

def test_signal_order(tmp_path: Path) -> None:
    xres, yres, nf, npz = 3, 2, 2, 3
    # value = 1000*y + 100*x + 10*f + p, written in raster order, frequency-major
    vals = [1000 * y + 100 * x + 10 * f + p
            for y in range(yres) for x in range(xres) for f in range(nf) for p in range(npz)]
    text = "\n".join(" ".join(f"{v:f}" for v in vals[i:i + 5]) for i in range(0, len(vals), 5))
    s = tofdata.read_signal(write(tmp_path, text), xres, yres, nf, npz)
    assert s.shape == (yres, xres, nf, npz)
    assert s[1, 2, 1, 0] == 1210.0
    assert s[0, 1, 0, 2] == 102.0
    y, x, f, p = np.indices(s.shape)
    np.testing.assert_array_equal(s, 1000 * y + 100 * x + 10 * f + p)


def test_signal_errors(tmp_path: Path) -> None:
    with pytest.raises(tofdata.TofDataError, match=r"expected 8 values .* found 7"):
        tofdata.read_signal(write(tmp_path, "1 2 3 4 5 6 7"), 2, 2, 1, 2)
    with pytest.raises(tofdata.TofDataError) as ei:
        tofdata.read_signal(write(tmp_path, "1 2\n3 four"), 2, 1, 1, 2)
    assert (ei.value.line, ei.value.col) == (2, 3)
    with pytest.raises(ValueError, match="nphase"):
        tofdata.read_signal(write(tmp_path, "1"), 1, 1, 1, 0)


# --- template header ----------------------------------------------------------

def test_reference_template_header(corner_dir: Path) -> None:
    p = tofdata.read_template_params(corner_dir / "corner_batch.pbrt")
    assert p.n == 10
    assert (p.start, p.end) == (0.1, 1.0)
    assert (p.lambdamin, p.lambdamax) == (400.0, 1000.0)
    assert p.pixels == [(50, 50)]
    assert [tofdata.format_number(v) for v in p.values()] == [
        "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8", "0.9", "1"]


def test_template_values_manual_example() -> None:
    # Manual 4.2: n = 11 with 0 1 gives 0.0, 0.1, ... 1.0; n = 1 gives the start.
    p = tofdata.parse_template_header("# 11\n# 0 1\n# 400 1000\n# 1 2\n# 3 4 // c\n")
    np.testing.assert_allclose(p.values(), np.linspace(0, 1, 11), atol=1e-12)
    assert p.pixels == [(1, 3), (2, 4)]
    one = tofdata.parse_template_header("#1\n#2.5 7\n#400 1000\n#0\n#0\nLookAt 0 0 0 0 0 1 0 1 0")
    assert one.values() == [2.5]


@pytest.mark.parametrize("text, fragment", [
    ("# 10\n# 0 1\n# 400 1000\n# 50\nLookAt", "ends before parameter 5"),
    ("# ten\n# 0 1\n# 400 1000\n# 5\n# 5\n", "expected int"),
    ("# 0\n# 0 1\n# 400 1000\n# 5\n# 5\n", ">= 1"),
    ("# 3\n# 0\n# 400 1000\n# 5\n# 5\n", "expected 2 value(s)"),
    ("# 3\n# 0 1\n# 1000 400\n# 5\n# 5\n", "lambdamin"),
    ("# 3\n# 0 1\n# 400 1000\n# 5 6\n# 5\n", "same count"),
])
def test_template_header_errors(text: str, fragment: str) -> None:
    with pytest.raises(tofdata.TofDataError) as ei:
        tofdata.parse_template_header(text, "t.pbrt")
    assert fragment in str(ei.value)
    assert str(ei.value).startswith("t.pbrt:")


def test_format_number() -> None:
    assert [tofdata.format_number(v) for v in (0.30000000000000004, 1.0, 400.0, 1e-5, -2.5)] == [
        "0.3", "1", "400", "1e-05", "-2.5"]
    assert tofdata.coords_text([1, 20, 300]) == "1 20 300"


# --- the command line (issue 13: it printed nothing and exited 0) ------------

def test_command_line_summarises_or_fails(tmp_path: Path) -> None:
    import subprocess
    import sys
    script = Path(tofdata.__file__)
    good = write(tmp_path, "# 1 2 0 0.5 0.1 0.25\n# 3 4\n")
    r = subprocess.run([sys.executable, str(script), str(good)], capture_output=True, text=True)
    assert r.returncode == 0
    assert "2 pixels, 2 (d, L) pairs, total radiance 0.75" in r.stdout
    bad = write(tmp_path, "# 1 2 0 zz\n", "bad.txt")
    r = subprocess.run([sys.executable, str(script), str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "bad.txt:1:" in r.stderr
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "missing.txt")], capture_output=True, text=True)
    assert r.returncode == 1 and "missing.txt" in r.stderr
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert r.returncode == 2 and "usage" in r.stderr
