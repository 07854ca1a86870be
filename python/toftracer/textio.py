"""Readers for the text files toftracer writes, and for batch template headers
(``toftracer.textio``; the functions are also on the package itself).

The formats are the ones of the original Time-of-Flight Tracer (manual section
4.1), so the same code reads files from the original tool (numbers printed with
``%f``) and from toftracer (``%.9g``):

* HistogramFilm: ``# x y d1 L1 d2 L2 ... # x y ...`` -- ``#`` starts a pixel,
  then its integer coordinates, then (path length [m], radiance
  [W sr^-1 m^-2]) pairs. Any whitespace (newlines included) separates numbers.
* GroundTruthRenderer output: the same format with one pair per pixel.
* SignalFilm: whitespace-separated values in raster order (x fastest), each
  pixel holding its frequency x phase matrix, frequency-major.

It also parses the ``#`` parameter header of a batch template (manual section
4.2), which both ``autogenerate.py`` and ``tofplot_batch.py`` need.

Every parse error is a :class:`TofDataError` naming the file, line and column,
so a broken render output is found quickly. Only numpy is required.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

PathLike = Union[str, "os.PathLike[str]"]
Histogram = Tuple[np.ndarray, np.ndarray]

#: Speed of light in vacuum [m/s]; path length d [m] is time d / C.
SPEED_OF_LIGHT = 299792458.0

__all__ = [
    "SPEED_OF_LIGHT",
    "TofDataError",
    "TemplateParams",
    "read_histograms",
    "parse_histograms",
    "read_groundtruth",
    "read_signal",
    "parse_template_header",
    "read_template_params",
    "format_number",
    "coords_text",
]


class TofDataError(ValueError):
    """A malformed input file; ``str()`` is ``"path:line:col: message"``."""

    def __init__(self, path: str, line: int, col: int, message: str) -> None:
        self.path = path
        self.line = line
        self.col = col
        self.message = message
        where = f"{path}:{line}:{col}" if line > 0 else path
        super().__init__(f"{where}: {message}")


def _line_col(text: str, offset: int) -> Tuple[int, int]:
    """1-based line and column of character ``offset`` in ``text``."""
    line = text.count("\n", 0, offset) + 1
    col = offset - (text.rfind("\n", 0, offset) + 1) + 1
    return line, col


def _read_text(path: PathLike) -> str:
    # errors="replace": a stray byte becomes a bad token with a position
    # instead of a UnicodeDecodeError without one.
    with open(path, "r", encoding="utf-8", errors="replace") as f:
        return f.read()


def _bad_token(text: str, start: int, segment: str, name: str, what: str) -> TofDataError:
    """Locates the first token of ``segment`` that is not a float."""
    for m in re.finditer(r"\S+", segment):
        try:
            float(m.group())
        except ValueError:
            line, col = _line_col(text, start + m.start())
            return TofDataError(name, line, col, f"{what}: not a number: {m.group()[:40]!r}")
    line, col = _line_col(text, start)
    return TofDataError(name, line, col, f"{what}: cannot parse numbers")


def parse_histograms(text: str, name: str = "<string>") -> Dict[Tuple[int, int], Histogram]:
    """Parses HistogramFilm text; see :func:`read_histograms`."""
    result: Dict[Tuple[int, int], Histogram] = {}
    where: Dict[Tuple[int, int], int] = {}
    pieces = text.split("#")
    if pieces[0].strip():
        m = re.search(r"\S", pieces[0])
        assert m is not None
        line, col = _line_col(text, m.start())
        raise TofDataError(name, line, col, "data before the first '#' (not a histogram file?)")
    offset = len(pieces[0]) + 1  # start of pieces[1] in text
    for seg in pieces[1:]:
        start = offset
        offset += len(seg) + 1

        def error(message: str) -> TofDataError:
            # Positions are computed only on error: _line_col is O(offset).
            line, col = _line_col(text, start - 1)
            return TofDataError(name, line, col, message)

        tokens = seg.split()
        if len(tokens) < 2:
            raise error("pixel record needs 'x y' coordinates after '#'")
        try:
            x, y = int(tokens[0]), int(tokens[1])
        except ValueError:
            raise error(f"pixel coordinates must be integers, got "
                        f"{tokens[0][:20]!r} {tokens[1][:20]!r}") from None
        if x < 0 or y < 0:
            raise error(f"negative pixel coordinates ({x}, {y})")
        rest = tokens[2:]
        if len(rest) % 2:
            raise error(f"pixel ({x}, {y}): odd number of values ({len(rest)}); "
                        "expected distance/radiance pairs")
        if (x, y) in where:
            first_line = _line_col(text, where[(x, y)])[0]
            raise error(f"pixel ({x}, {y}) appears twice (first at line {first_line})")
        where[(x, y)] = start - 1
        try:
            # float() per token is ~20x faster than numpy's string conversion
            values = np.fromiter(map(float, rest), dtype=np.float64, count=len(rest))
        except ValueError:
            raise _bad_token(text, start, seg, name, f"pixel ({x}, {y})") from None
        if not np.all(np.isfinite(values)):
            # float() reads "nan" and "inf"; no film holds them (toftracer
            # stops with an error before it writes one).
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            m = list(re.finditer(r"\S+", seg))[2 + bad]
            line, col = _line_col(text, start + m.start())
            raise TofDataError(name, line, col, f"pixel ({x}, {y}): not a finite number: {m.group()[:40]!r}")
        values = values.reshape(-1, 2)
        result[(x, y)] = (values[:, 0].copy(), values[:, 1].copy())
    _check_last_pixel(result, text, name)
    return result


def _check_last_pixel(result: Dict[Tuple[int, int], Histogram], text: str, name: str) -> None:
    """A file cut short at a pair boundary: its last pixel holds fewer pairs
    than every other one, on the bins they all share (a binned histogram
    writes every bin of every pixel; raw records and ground truth differ from
    pixel to pixel, so two pixels before the last must agree)."""
    if len(result) < 3:
        return
    pixels = list(result)
    *first, last = pixels
    grid = result[first[0]][0]
    n, k = len(grid), len(result[last][0])
    if k >= n or any(len(result[p][0]) != n for p in first):
        return
    if not (np.array_equal(result[first[-1]][0], grid) and np.array_equal(result[last][0], grid[:k])):
        return
    line, col = _line_col(text, len(text))
    raise TofDataError(name, line, col,
                       f"pixel {last}, the last in the file, has {k} distance/radiance pairs where every other "
                       f"pixel has {n} on the same bins: the file is cut short")


def read_histograms(path: PathLike) -> Dict[Tuple[int, int], Histogram]:
    """Reads a HistogramFilm output file.

    Returns ``{(x, y): (distances, radiances)}``: two float64 arrays of equal
    length per pixel, in file order (distances are the bins' lower edges in
    metres, radiances in W sr^-1 m^-2). An empty file gives ``{}``; a pixel
    with no pairs gives two empty arrays.

    Raises :class:`TofDataError` (a ``ValueError``) with the position of the
    problem on malformed input and ``OSError`` when the file cannot be read.
    """
    return parse_histograms(_read_text(path), os.fspath(path))


def read_groundtruth(path: PathLike) -> Dict[Tuple[int, int], Tuple[float, float]]:
    """Reads a GroundTruthRenderer output: ``{(x, y): (distance, radiance)}``.

    Same format as the histogram file with exactly one pair per pixel; a pixel
    with zero or several pairs is a :class:`TofDataError`.
    """
    name = os.fspath(path)
    text = _read_text(path)
    hists = parse_histograms(text, name)
    out: Dict[Tuple[int, int], Tuple[float, float]] = {}
    for (x, y), (d, L) in hists.items():
        if len(d) != 1:
            # Find the record again to report its position.
            m = re.search(rf"#\s*{x}\s+{y}(?=\s|#|$)", text)
            line, col = _line_col(text, m.start()) if m else (0, 0)
            raise TofDataError(name, line, col,
                               f"pixel ({x}, {y}): ground truth needs exactly one "
                               f"distance/radiance pair, found {len(d)}")
        out[(x, y)] = (float(d[0]), float(L[0]))
    return out


def read_signal(path: PathLike, xres: int, yres: int, nfreq: int, nphase: int) -> np.ndarray:
    """Reads a SignalFilm output as a float64 array indexed ``[y, x, f, p]``.

    The file holds ``xres * yres * nfreq * nphase`` whitespace-separated values
    in raster order (x fastest, from (0, 0)); each pixel's values are its
    frequency x phase matrix, frequency-major. A wrong count is an error.
    """
    for label, v in (("xres", xres), ("yres", yres), ("nfreq", nfreq), ("nphase", nphase)):
        if int(v) != v or v <= 0:
            raise ValueError(f"read_signal: {label} must be a positive integer, got {v!r}")
    name = os.fspath(path)
    text = _read_text(path)
    tokens = text.split()
    try:
        values = np.fromiter(map(float, tokens), dtype=np.float64, count=len(tokens))
    except ValueError:
        raise _bad_token(text, 0, text, name, "signal file") from None
    if not np.all(np.isfinite(values)):
        m = list(re.finditer(r"\S+", text))[int(np.flatnonzero(~np.isfinite(values))[0])]
        line, col = _line_col(text, m.start())
        raise TofDataError(name, line, col, f"signal file: not a finite number: {m.group()[:40]!r}")
    expected = xres * yres * nfreq * nphase
    if values.size != expected:
        raise TofDataError(name, 0, 0,
                           f"expected {expected} values ({xres} x {yres} pixels x {nfreq} "
                           f"frequencies x {nphase} phases), found {values.size}")
    return values.reshape(yres, xres, nfreq, nphase)


# --------------------------------------------------------------------------
# Batch template header (manual section 4.2, "Template Input File Format")


@dataclass(frozen=True)
class TemplateParams:
    """The five ``#`` parameters at the top of a batch template."""

    n: int                   #: number of outputs (steps) per subprocess
    start: float             #: value of <var> at step 0
    end: float               #: value of <var> at step n-1
    lambdamin: float         #: wavelength range [nm]
    lambdamax: float
    xs: Tuple[int, ...]      #: histogram pixels, paired with ys
    ys: Tuple[int, ...]

    def values(self) -> List[float]:
        """<var> for each step: start..end linearly, inclusive (n=1: start)."""
        if self.n == 1:
            return [self.start]
        return [self.start + (self.end - self.start) * i / (self.n - 1) for i in range(self.n)]

    @property
    def pixels(self) -> List[Tuple[int, int]]:
        """The (x, y) pixels histograms are made for."""
        return list(zip(self.xs, self.ys))


_SEPARATOR = re.compile(r"^[=\-*_~\s]*$")
_PARAM_NAMES = ("number of outputs", "start and end value", "wavelength range (lambdamin lambdamax)",
                "x-coordinates", "y-coordinates")


def parse_template_header(text: str, name: str = "<template>") -> TemplateParams:
    """Parses the ``#`` parameter lines at the top of a batch template.

    The header is the leading run of lines that start with ``#`` (blank lines
    allowed). Within it ``//`` starts a comment and lines made only of ``=``
    or ``-`` are separators. The first five remaining lines are, in order:
    n; start end; lambdamin lambdamax; x-coordinates; y-coordinates.
    """
    found: List[Tuple[int, List[str]]] = []
    last_line = 0
    for lineno, raw in enumerate(text.splitlines(), 1):
        last_line = lineno
        s = raw.strip()
        if not s:
            continue
        if not s.startswith("#"):
            break
        body = s[1:].split("//", 1)[0].strip()
        if _SEPARATOR.match(body):
            continue
        found.append((lineno, body.split()))
        if len(found) == 5:
            break
    if len(found) < 5:
        what = _PARAM_NAMES[len(found)]
        raise TofDataError(name, last_line, 1,
                           f"template header ends before parameter {len(found) + 1} ({what}); "
                           "expected 5 '#' lines: n; start end; lambdamin lambdamax; "
                           "x-coordinates; y-coordinates")

    def numbers(i: int, kind: type, count: Optional[int]) -> List:
        lineno, toks = found[i]
        try:
            vals = [kind(t) for t in toks]
        except ValueError:
            raise TofDataError(name, lineno, 1,
                               f"{_PARAM_NAMES[i]}: expected {kind.__name__} values, got "
                               f"{' '.join(toks)[:60]!r}") from None
        if count is not None and len(vals) != count:
            raise TofDataError(name, lineno, 1,
                               f"{_PARAM_NAMES[i]}: expected {count} value(s), got {len(vals)}")
        if not vals:
            raise TofDataError(name, lineno, 1, f"{_PARAM_NAMES[i]}: no values")
        return vals

    (n,) = numbers(0, int, 1)
    if n < 1:
        raise TofDataError(name, found[0][0], 1, f"number of outputs must be >= 1, got {n}")
    start, end = numbers(1, float, 2)
    lmin, lmax = numbers(2, float, 2)
    if not lmin < lmax:
        raise TofDataError(name, found[2][0], 1,
                           f"wavelength range: lambdamin ({lmin:g}) must be below lambdamax ({lmax:g})")
    xs = numbers(3, int, None)
    ys = numbers(4, int, None)
    if len(xs) != len(ys):
        raise TofDataError(name, found[4][0], 1,
                           f"{len(xs)} x-coordinates but {len(ys)} y-coordinates; "
                           "they are paired and must have the same count")
    if any(v < 0 for v in xs + ys):
        raise TofDataError(name, found[3][0], 1, "pixel coordinates must be >= 0")
    return TemplateParams(n, start, end, lmin, lmax, tuple(xs), tuple(ys))


def read_template_params(path: PathLike) -> TemplateParams:
    """Reads a batch template file and parses its header (see :func:`parse_template_header`)."""
    return parse_template_header(_read_text(path), os.fspath(path))


def format_number(v: float) -> str:
    """Short, exact-enough text for a number in a scene file: 0.1, 1, 1e-05."""
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.10g}"


def coords_text(values: Sequence[int]) -> str:
    """Space-separated integers, as pbrt array contents."""
    return " ".join(str(int(v)) for v in values)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python3 -m toftracer.textio FILE...``: checks histogram or groundtruth files and
    prints a summary line per file (pixels, pairs, total radiance). Exit 0 if
    every file reads, 2 on a malformed file or no argument, 1 if one cannot
    be opened."""
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print("usage: python3 -m toftracer.textio FILE...  (a histogram or groundtruth file; "
              "import toftracer for the readers)", file=sys.stderr)
        return 0 if args else 2
    rc = 0
    for path in args:
        try:
            hists = read_histograms(path)
        except TofDataError as e:
            print(f"toftracer.textio: error: {e}", file=sys.stderr)
            rc = max(rc, 2)
            continue
        except OSError as e:
            print(f"toftracer.textio: error: {path}: {e.strerror or e}", file=sys.stderr)
            rc = max(rc, 1)
            continue
        pairs = sum(len(d) for d, _ in hists.values())
        total = sum(float(np.sum(v)) for _, v in hists.values())
        print(f"{path}: {len(hists)} pixels, {pairs} (d, L) pairs, total radiance {total:.9g}")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
