"""The readers refuse damaged film data: histogram text cut short (at a pair
boundary or at the end of a pixel), NaN or infinite values, and .npy arrays
that are not films (1-D, integers). Each was read as a smaller film or as
numbers without a word."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import toftracer
from toftracer import textio

XRES = YRES = 16
NBINS = 300
BINSIZE = 0.05


def film_text() -> str:
    """A 16 x 16 x 300-bin histogram as toftracer writes it: a line per pixel
    in raster order, "# x y d0 L0 d1 L1 ...", every bin."""
    rng = np.random.default_rng(7)
    lines = []
    for y in range(YRES):
        for x in range(XRES):
            L = rng.random(NBINS) * (rng.random(NBINS) < 0.2)
            pairs = " ".join(f"{i * BINSIZE:.9g} {v:.9g}" for i, v in enumerate(L))
            lines.append(f"# {x} {y} {pairs}\n")
    return "".join(lines)


@pytest.fixture(scope="module")
def text() -> str:
    return film_text()


def write(tmp_path: Path, text: str, name: str = "h.txt") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_whole_film_reads(tmp_path: Path, text: str) -> None:
    f = toftracer.read(write(tmp_path, text))
    assert f.data.shape == (YRES, XRES, NBINS)
    assert f.binsize == pytest.approx(BINSIZE)


@pytest.mark.parametrize("pairs", [0, 1, 40, 299])
def test_cut_at_a_pair_boundary_is_refused(tmp_path: Path, text: str, pairs: int) -> None:
    # Pixel (3, 6) keeps `pairs` of its 300 pairs: read() gave (7, 16, 300)
    # (a 16 x 16 film cut after pixel 99 came back as (6, 16, 300)).
    lines = text.splitlines(keepends=True)
    i = 6 * XRES + 3
    tokens = lines[i].split()
    cut = "".join(lines[:i]) + " ".join(tokens[:3 + 2 * pairs])
    p = write(tmp_path, cut)
    for read in (toftracer.read, textio.read_histograms, toftracer.read_histograms):
        with pytest.raises(textio.TofDataError, match=rf"pixel \(3, 6\), the last in the file, has {pairs} "
                           r"distance/radiance pairs where every other pixel has 300 on the same bins: the file is "
                           r"cut short"):
            read(p)
    # python -m toftracer.textio, this tree's (an installed toftracer may be another's)
    r = subprocess.run([sys.executable, str(Path(textio.__file__)), str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "the file is cut short" in r.stderr


def test_cut_at_the_end_of_a_pixel_is_refused(tmp_path: Path, text: str) -> None:
    lines = text.splitlines(keepends=True)
    p = write(tmp_path, "".join(lines[:99]))
    with pytest.raises(textio.TofDataError, match=r"holds 99 of the 7 x 16 film's pixels, in raster order up to "
                       r"\(2, 6\): the file is cut short"):
        toftracer.read(p)
    with pytest.raises(textio.TofDataError, match=r"holds 99 of the 16 x 16 film's pixels"):
        toftracer.read(p, shape=(YRES, XRES))
    # Whole rows missing at the end, with the film's shape given.
    p2 = write(tmp_path, "".join(lines[:6 * XRES]), "rows.txt")
    with pytest.raises(textio.TofDataError, match=r"holds 96 of the 16 x 16 film's pixels"):
        toftracer.read(p2, shape=(YRES, XRES))
    # A film whose sampler selects these pixels only says so.
    assert toftracer.read(p, subset=True).data.shape == (7, XRES, NBINS)


def test_a_subrange_films_pixels_still_read(tmp_path: Path) -> None:
    # Pixels (1, 2) and (2, 3) of a 4 x 4 film, as a subrange sampler writes.
    p = write(tmp_path, "# 1 2 0 0 0.5 0.25\n# 2 3 0 0 0.5 0.125\n")
    f = toftracer.read(p, shape=(4, 4))
    assert f.data.shape == (4, 4, 2)
    assert f.data[2, 1, 1] == 0.25 and f.data[3, 2, 1] == 0.125 and f.data.sum() == 0.375
    # Raw records (binsize 0) differ in count from pixel to pixel: no cut.
    raw = write(tmp_path, "# 0 0 1.5 1 2.5 1 3.5 1\n# 1 0 1.25 2\n", "raw.txt")
    assert [len(d) for d, _ in textio.read_histograms(raw).values()] == [3, 1]


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-inf", "Infinity"])
def test_non_finite_values_are_refused(tmp_path: Path, bad: str) -> None:
    p = write(tmp_path, "# 0 0 0 0.5 0.05 0.25\n# 1 0 0 0.125 0.05 " + bad + "\n")
    with pytest.raises(textio.TofDataError, match=rf"h.txt:2:20: pixel \(1, 0\): not a finite number: '{bad}'"):
        toftracer.read(p)
    sig = write(tmp_path, "1 2 3 " + bad + "\n", "s.txt")
    with pytest.raises(textio.TofDataError, match=r"s.txt:1:7: signal file: not a finite number"):
        textio.read_signal(sig, 1, 1, 2, 2)


@pytest.mark.parametrize("array", [np.zeros(10), np.zeros((4, 4), dtype=np.float32),
                                   np.zeros((2, 2, 3), dtype=np.int8), np.zeros((2, 2, 3), dtype=np.int64),
                                   np.zeros((1, 1, 1, 1, 1), dtype=np.float32)])
def test_npy_arrays_that_are_not_films_are_refused(tmp_path: Path, array: np.ndarray) -> None:
    p = tmp_path / "a.npy"
    np.save(p, array)
    with pytest.raises(textio.TofDataError, match=r"not a film array: .* a film is an array of floats indexed "
                       r"\[y, x, \.\.\.\] with 3 or 4 axes"):
        toftracer.read(p)


def test_npy_films_read(tmp_path: Path) -> None:
    for shape in ((2, 3, 5), (2, 3, 4, 2)):
        p = tmp_path / "f.npy"
        np.save(p, np.ones(shape, dtype=np.float32))
        assert toftracer.read(p).data.shape == shape
