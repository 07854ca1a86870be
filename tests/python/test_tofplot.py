"""Tests of scripts/tofplot.py and scripts/tofplot_batch.py (run as programs and as modules)."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import tofplot
import tofplot_batch

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"


def run(scripts_dir: Path, tool: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(scripts_dir / tool), *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert 5_000 < len(data) < 5_000_000
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        w, h = im.size
        assert 400 <= w <= 4000 and 200 <= h <= 4000
        # Not a blank canvas: some dark pixels (axes, text, the histogram).
        arr = np.asarray(im.convert("L"))
        assert (arr < 128).mean() > 0.002


def check_svg(path: Path) -> ET.Element:
    root = ET.parse(path).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    return root


def check_jpeg(path: Path) -> None:
    assert path.read_bytes()[:3] == JPEG_MAGIC
    with Image.open(path) as im:
        assert im.format == "JPEG" and im.size[0] >= 400


def synthetic(tmp_path: Path) -> Path:
    """Two pixels; pixel (3, 1) has a gap (bins dropped by minimumL)."""
    d = np.arange(100) * 0.05 + 1.0
    L = np.exp(-((d - 2.0) / 0.1) ** 2)
    keep = (L > 1e-4)
    text = "# 3 1 " + " ".join(f"{a:.9g} {b:.9g}" for a, b in zip(d[keep], L[keep]))
    text += "\n# 0 0 1 0.5 4 0.25\n"
    p = tmp_path / "syn.txt"
    p.write_text(text)
    return p


def test_plot_reference_pixel(tmp_path: Path, corner_txt: Path, scripts_dir: Path) -> None:
    out = tmp_path / "corner"
    r = run(scripts_dir, "tofplot.py", corner_txt, 50, 50, out)
    assert r.returncode == 0, r.stderr
    check_png(tmp_path / "corner.png")
    svg = check_svg(tmp_path / "corner.svg")
    text = ET.tostring(svg, encoding="unicode")
    assert "corner.txt" in text or "corner" in (tmp_path / "corner.svg").read_text()
    assert not (tmp_path / "corner.jpg").exists()
    # nothing but the two plots (no temporary files left behind)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corner.png", "corner.svg"]


def test_plot_jpeg_and_synthetic(tmp_path: Path, scripts_dir: Path) -> None:
    src = synthetic(tmp_path)
    out = tmp_path / "sub" / "plot"
    r = run(scripts_dir, "tofplot.py", src, 3, 1, out, "--jpeg")
    assert r.returncode == 0, r.stderr
    check_png(out.with_suffix(".png"))
    check_svg(out.with_suffix(".svg"))
    check_jpeg(out.with_suffix(".jpg"))
    # a pixel with only two irregular samples still plots
    r = run(scripts_dir, "tofplot.py", src, 0, 0, tmp_path / "raw", "--no-svg")
    assert r.returncode == 0, r.stderr
    check_png(tmp_path / "raw.png")
    assert not (tmp_path / "raw.svg").exists()


def test_svg_title_and_axes(tmp_path: Path) -> None:
    src = synthetic(tmp_path)
    assert tofplot.main([str(src), "3", "1", str(tmp_path / "t")]) == 0
    svg = (tmp_path / "t.svg").read_text()
    # matplotlib draws text as paths and keeps the string in a comment
    for label in ("syn.txt \u2014 pixel (3, 1)", "path length (m)", "time of flight (ns)"):
        assert f"<!-- {label} -->" in svg


def test_time_axis_is_path_length_over_c() -> None:
    d = np.arange(1500) * 0.01
    fig = tofplot.make_figure(d, np.exp(-d), "t")
    try:
        fig.canvas.draw()
        ax = fig.axes[0]
        top = ax.child_axes[0]
        ticks = [t for t in top.get_xticks() if 0 < t < 50]
        assert len(ticks) >= 3
        for t_ns in ticks:
            px = top.transData.transform((t_ns, 0))
            metres = ax.transData.inverted().transform(px)[0]
            assert metres == pytest.approx(t_ns * 1e-9 * 299792458.0, rel=1e-6)
        assert ax.get_xlabel() == "path length (m)"
        assert "sr" in ax.get_ylabel()
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_regular_bins_detects_grid() -> None:
    d = np.round(np.array([5.38, 5.39, 5.41, 5.45, 14.969999]), 6)
    w, idx = tofplot._regular_bins(d)
    assert w == pytest.approx(0.01, rel=1e-4)
    assert list(idx) == [0, 1, 3, 7, 959]
    assert tofplot._regular_bins(np.array([1.0, 1.37, 2.0])) is None   # raw samples
    assert tofplot._regular_bins(np.array([1.0])) is None


@pytest.mark.parametrize("case", ["missing_pixel", "missing_file", "malformed", "directory"])
def test_plot_errors_exit_2(tmp_path: Path, scripts_dir: Path, case: str) -> None:
    src = synthetic(tmp_path)
    if case == "missing_pixel":
        args, fragment = (src, 9, 9), "pixel (9, 9) is not in"
    elif case == "missing_file":
        args, fragment = (tmp_path / "nope.txt", 0, 0), "cannot read"
    elif case == "malformed":
        bad = tmp_path / "bad.txt"
        bad.write_text("# 0 0 1 2\n# 1 1 1 oops\n")
        args, fragment = (bad, 0, 0), "bad.txt:2:9: pixel (1, 1): not a number"
    else:
        args, fragment = (tmp_path, 0, 0), "cannot read"
    r = run(scripts_dir, "tofplot.py", *args, tmp_path / "out")
    assert r.returncode == 2
    assert fragment in r.stderr
    assert "Traceback" not in r.stderr
    assert not list(tmp_path.glob("out*"))


def test_plot_usage(scripts_dir: Path) -> None:
    r = run(scripts_dir, "tofplot.py", "--help")
    assert r.returncode == 0
    for word in ("INPUT".lower(), "output", "--jpeg", "extension"):
        assert word in r.stdout
    r = run(scripts_dir, "tofplot.py", "a.txt", "x", "1", "o")
    assert r.returncode == 2 and "invalid int" in r.stderr


def test_output_overwrite_is_atomic(tmp_path: Path) -> None:
    src = synthetic(tmp_path)
    out = tmp_path / "p"
    (tmp_path / "p.png").write_bytes(b"old")
    assert tofplot.main([str(src), "3", "1", str(out)]) == 0
    assert (tmp_path / "p.png").read_bytes()[:8] == PNG_MAGIC
    assert not list(tmp_path.glob(".*tmp"))


# --- batch plotting -----------------------------------------------------------

TEMPLATE_HEADER = """#==========
# 3          // steps
# 0 1        // var
# 400 1000   // lambda
# 3 0        // x
# 1 0        // y
#==========
LookAt 0 0 0 0 0 1 0 1 0
"""


def make_batch(tmp_path: Path, name: str = "b") -> Path:
    h = tmp_path / name / "histograms"
    (h / "output").mkdir(parents=True)
    (h / f"{name}_template.pbrt").write_text(TEMPLATE_HEADER)
    src = synthetic(tmp_path).read_text()
    for n in range(3):
        (h / "output" / f"{name}_{n}.txt").write_text(src)
    return tmp_path


def test_batch_plots_every_step_and_pixel(tmp_path: Path, scripts_dir: Path) -> None:
    root = make_batch(tmp_path)
    r = run(scripts_dir, "tofplot_batch.py", "b", root)
    assert r.returncode == 0, r.stderr
    jpeg = root / "b" / "histograms" / "images" / "jpeg"
    figs = root / "b" / "histograms" / "images" / "figures"
    want = sorted(f"b_{n}_{x}_{y}" for n in range(3) for x, y in ((3, 1), (0, 0)))
    assert sorted(p.stem for p in jpeg.iterdir()) == want
    assert sorted(p.stem for p in figs.iterdir()) == want
    for p in jpeg.iterdir():
        check_jpeg(p)
    for p in figs.iterdir():
        assert p.suffix == ".svg"
        check_svg(p)
    assert "wrote 12 file(s), 0 problem(s)" in r.stdout


def test_batch_reports_missing_output(tmp_path: Path, scripts_dir: Path) -> None:
    root = make_batch(tmp_path)
    (root / "b" / "histograms" / "output" / "b_1.txt").unlink()
    (root / "b" / "histograms" / "output" / "b_2.txt").write_text("# 3 1 1 2\n")
    res = tofplot_batch.plot_batch("b", root)
    assert len(res.written) == 2 * 3  # step 0: both pixels; step 2: pixel (3, 1)
    assert len(res.errors) == 2
    assert "b_1.txt" in res.errors[0]
    assert "pixel (0, 0) is not in" in res.errors[1]
    one = tofplot_batch.plot_batch("b", root, jobs=1)  # in this process: the same files and problems, in step order
    assert (one.written, one.errors) == (res.written, res.errors)
    assert tofplot_batch.plot_batch("b", root, jobs=3).errors == res.errors  # three processes
    r = run(scripts_dir, "tofplot_batch.py", "b", root, "-q")
    assert r.returncode == 1
    assert "b_1.txt" in r.stderr


def test_batch_without_template_exit_2(tmp_path: Path, scripts_dir: Path) -> None:
    r = run(scripts_dir, "tofplot_batch.py", "none", tmp_path)
    assert r.returncode == 2
    assert "none_template.pbrt" in r.stderr


def test_readme_main_job(tmp_path: Path, scripts_dir: Path) -> None:
    """The README's first command without its setup step (scripts/corner_demo.sh): render the
    shipped corner scene's histogram and plot pixel (50, 50). The direct return of that pixel
    is the first nonzero bin, at 5.38 m (the original's corner.txt), and the plot is drawn."""
    import os
    tracer = os.environ.get("TOF_BINARY")
    if not tracer or not os.access(tracer, os.X_OK):
        pytest.skip("TOF_BINARY is not set")
    scene = scripts_dir.parent / "scenes" / "corner" / "corner.pbrt"
    out = tmp_path / "corner.txt"
    r = subprocess.run([tracer, "--quiet", "--outfile", str(out), str(scene)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    tokens = out.read_text().split()
    assert tokens[:3] == ["#", "50", "50"]
    pairs = np.array(tokens[3:], dtype=float).reshape(-1, 2)
    first = pairs[pairs[:, 1] > 0][0, 0]
    assert first == pytest.approx(5.38, abs=1e-9)
    r = run(scripts_dir, "tofplot.py", out, 50, 50, tmp_path / "corner_histogram")
    assert r.returncode == 0, r.stderr
    check_png(tmp_path / "corner_histogram.png")
    check_svg(tmp_path / "corner_histogram.svg")
