"""Tests of scripts/autogenerate.py, with fake toftracer/exrtotiff programs and with the real ones.

The fakes are small Python programs written into the test's temporary folder.
They log every call (argv, start/end time, which blocks the scene had active,
the substituted Kd value) as JSON lines, check the scene they were given
(no <variables> left, includes absolute and present, Film filename equal to
--outfile) and write plausible outputs.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import pytest

from toftracer import textio as tofdata

# A copy of the manual's corner batch template, used when the reference
# material (TOF_SHARED_DIR) is absent; the real file is preferred.
FALLBACK_TEMPLATE = """#===================================================
# 10\t\t// number of steps (outputs)
# 0.1 1\t// interpolate steps along these values
# 400 1000\t// wavelengths to capture
# 50\t\t// x-coordinates of histogram pixels
# 50\t\t// y-coordinates of histogram pixels
#===================================================

LookAt 2 2 2 0 0.5 1 0 0 1
Camera "perspective" "float fov" [60]

#Renderer "sampler"
#---

#Film "histogram"
#\t"string filename" ["<file>.txt"]
#\t"integer xresolution" [100]
#\t"integer yresolution" [100]
#\t"float minimumL" [0]
#\t"float range" [15]
#\t"float binsize" [0.01]
#---

#Film "image"
#\t"string filename" ["<file>.exr"]
#\t"integer xresolution" [100]
#\t"integer yresolution" [100]
#---

#SurfaceIntegrator "tofpath"
#\t"float lambdamax" [<lambdamax>]
#\t"float lambdamin" [<lambdamin>]
#\t"integer maxdepth" [5]
#---

#SurfaceIntegrator "tofbipath"
#\t"float lambdamax" [<lambdamax>]
#\t"float lambdamin" [<lambdamin>]
#\t"integer maxdepth" [5]
#---

#SurfaceIntegrator "path" "integer maxdepth" [5]
#---

#Sampler "subrange"
#\t"integer pixelsamples" [8192]
#\t"integer xcoordinates" [<xsub>]
#\t"integer ycoordinates" [<ysub>]
#---

#Sampler "lowdiscrepancy" "integer pixelsamples" [128]
#---


WorldBegin

AttributeBegin
\tLightSource "point"
\t\t"point from" [2 2 2]
\t\t"spectrum I" [620 0 630 .5 632 1 634 .5 644 0]
\t\t"spectrum scale" [400 20 1000 20]
AttributeEnd

AttributeBegin
\tMaterial "uber"
\t\t"spectrum Kd" [ 400 <var> 1000 <var> ]
\t\t"spectrum Ks" [ 400 0 1000 0 ]
\t\t"spectrum Kr" [ 400 0 1000 0 ]
\tInclude "geometry/room_geometry.pbrt"
AttributeEnd

WorldEnd
"""
# Without the reference material the shipped corner room stands in for its
# geometry: the real-binary test needs the wall that pixel (50, 50) sees.
def _fallback_geometry() -> str:
    from conftest import SOURCE_DIR
    return (SOURCE_DIR / "scenes" / "corner" / "geometry" / "room_geometry.pbrt").read_text()

# The fakes run as `python -S` (no site-packages: the interpreter starts in half the time)
# and import only the standard library; what they write from numpy or Pillow is made once,
# beside them (_write_exe), and copied.
EXR_MARK = 1234.5  # fake.exr's pixel value, replaced by the fake toftracer

FAKE_TOFTRACER = r'''#!{python} -S
"""Fake toftracer: validates the scene, logs the call, writes a plausible output. Also
--check (the samples-per-pixel line), --samples A:B (a JSON partial film) and merge."""
import json, os, re, sys, time
EXR_MARK = {exr_mark}
t0 = time.time()
args = sys.argv[1:]
if args == ["--version"]:
    print("toftracer (fake) 0.0"); sys.exit(0)

def active_text(scene):
    text = open(scene).read()
    return "\n".join(l for l in text.splitlines() if l.strip() and not l.lstrip().startswith("#"))

def kd_of(active):
    return re.search(r'"spectrum Kd"\s*\[\s*400\s+(\S+)\s+1000\s+(\S+)\s*\]', active)

def film_of(active):
    return dict(re.findall(r'^\s*(Renderer|Film|SurfaceIntegrator|Sampler)\s+"(\w+)"', active, re.M)).get("Film")

def write_output(active, out):
    kd = kd_of(active)
    if film_of(active) == "histogram":
        xs = re.search(r'"integer xcoordinates"\s*\[([^\]]*)\]', active).group(1).split()
        ys = re.search(r'"integer ycoordinates"\s*\[([^\]]*)\]', active).group(1).split()
        k = float(kd.group(1))
        with open(out, "w") as f:
            for x, y in zip(xs, ys):
                f.write("# %s %s 5.37 0 5.38 %.9g 5.39 %.9g 6.1 %.9g\n" % (x, y, 0.004 * k, 0.0045 * k, 0.001 * k))
    else:  # a real 4x3 EXR of value Kd / 2: fake.exr (exrio's, beside this program) with its value set
        import struct
        tmpl = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "fake.exr"), "rb").read()
        mark = struct.pack("<f", EXR_MARK)
        assert tmpl.count(mark) == 36, "fake.exr is not the 4x3 RGB template"
        with open(out, "wb") as f:
            f.write(tmpl.replace(mark, struct.pack("<f", float(kd.group(1)) / 2)))

def log(**rec):
    rec.update(tool=os.path.basename(sys.argv[0]), argv=args, start=t0, end=time.time(), pid=os.getpid())
    fd = os.open(os.environ["FAKE_LOG"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.write(fd, (json.dumps(rec) + "\n").encode()); os.close(fd)

def spp_of(active):
    for i, a in enumerate(args):
        if a.startswith("--spp="):
            return int(a.split("=", 1)[1])
        if a == "--spp":
            return int(args[i + 1])
    return int(re.search(r'"integer pixelsamples"\s*\[\s*(\d+)', active).group(1))

if args[:1] == ["merge"]:  # merge -o OUT PART...: the parts must cover [0, spp) in order
    out = args[args.index("-o") + 1]
    parts = [json.load(open(a)) for a in args[args.index("-o") + 2:]]
    ranges = [tuple(p["samples"]) for p in parts]
    want = [(a, b) for a, b in zip([0] + [r[1] for r in ranges[:-1]], [r[1] for r in ranges])]
    if ranges != want or ranges[-1][1] != parts[0]["spp"] or len({p["scene"] for p in parts}) != 1:
        print("fake toftracer merge: parts do not cover the render:", ranges, file=sys.stderr); sys.exit(2)
    write_output(active_text(parts[0]["scene"]), out)
    log(merge=ranges, film=film_of(active_text(parts[0]["scene"])))
    sys.exit(0)
scene = args[-1]
active = active_text(scene)
if "--check" in args:
    print("pixels      1 sampled of 100x100, %d samples each" % spp_of(active)); sys.exit(0)
samples = args[args.index("--samples") + 1] if "--samples" in args else None
# Several scenes in one process: --outfile once per scene, the scenes last, in that order;
# each scene rendered and logged as a process of its own would be.
outs = [args[i + 1] for i, a in enumerate(args) if a == "--outfile"]
scenes = args[len(args) - len(outs):] if outs else [scene]
if len(scenes) > 1 and any(a.startswith("--outfile") or a.startswith("--") for a in scenes):
    print("fake toftracer: bad several-scene command line", args, file=sys.stderr); sys.exit(2)

def render(scene, out):
    active = active_text(scene)
    blocks = re.findall(r'^\s*(Renderer|Film|SurfaceIntegrator|Sampler)\s+"(\w+)"', active, re.M)
    problems = []
    if re.search(r"<\w+>", active):
        problems.append("unsubstituted variable: " + re.search(r"<\w+>", active).group())
    for inc in re.findall(r'Include\s+"([^"]+)"', active):
        if not os.path.isabs(inc) or not os.path.isfile(inc):
            problems.append("bad include " + inc)
    fn = re.search(r'"string filename"\s*\[\s*"([^"]+)"', active)
    if samples is not None:
        if not out.endswith(".tofpart"):
            problems.append("--samples writes a partial film, not %r" % out)
    elif not fn or fn.group(1) != out:
        problems.append("Film filename %r != --outfile %r" % (fn and fn.group(1), out))
    kd = kd_of(active)
    film = dict(blocks).get("Film")
    fail = os.environ.get("FAKE_FAIL_ON")
    if fail and fail == os.path.basename(os.path.dirname(os.path.dirname(scene))) + "/" + os.path.basename(scene):
        print("fake toftracer: simulated crash while rendering", scene, file=sys.stderr)
        print("second line of the error", file=sys.stderr)
        sys.exit(3)
    time.sleep(float(os.environ.get("FAKE_SLEEP", "0")))
    if problems:
        print("fake toftracer: " + "; ".join(problems), file=sys.stderr); sys.exit(4)
    if os.environ.get("FAKE_NO_OUTPUT") != "1":
        if samples is not None:
            a, b = map(int, samples.split(":"))
            with open(out, "w") as f:
                json.dump({"scene": scene, "samples": [a, b], "spp": spp_of(active)}, f)
        else:
            write_output(active, out)
    log(blocks=blocks, film=film, kd=kd.groups() if kd else None, samples=samples, scene=scene)

for scene, out in zip(scenes, outs):
    render(scene, out)
'''

FAKE_EXRTOTIFF = r'''#!{python} -S
"""Fake exrtotiff: checks its input is the fake EXR, writes a 2x2 TIFF (fake.tiff, beside
this program), logs the call."""
import json, os, sys, time
t0 = time.time()
src, dst = sys.argv[1:]
if open(src, "rb").read(4) != b"\x76\x2f\x31\x01":
    print("fake exrtotiff: not an EXR:", src, file=sys.stderr); sys.exit(2)
if os.environ.get("FAKE_TIFF_FAIL") == "1":
    print("fake exrtotiff: cannot write", dst, file=sys.stderr); sys.exit(3)
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "fake.tiff"), "rb") as f:
    tiff = f.read()
with open(dst, "wb") as f:
    f.write(tiff)
rec = dict(tool=os.path.basename(sys.argv[0]), argv=sys.argv[1:], start=t0, end=time.time(), pid=os.getpid())
fd = os.open(os.environ["FAKE_LOG"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
os.write(fd, (json.dumps(rec) + "\n").encode()); os.close(fd)
'''

NAME = "corner_batch"


def _write_exe(path: Path, text: str) -> Path:
    """Writes the fake program `text` to `path` (executable), and beside it the files the
    fakes copy: fake.exr (4x3, R G B of value EXR_MARK, by exrio) and fake.tiff (2x2 RGB)."""
    d = path.parent
    if not (d / "fake.exr").is_file():
        from exrio import write_exr
        v = np.full((3, 4), EXR_MARK, dtype=np.float32)
        write_exr(d / "fake.exr", {"R": v, "G": v, "B": v})
    if not (d / "fake.tiff").is_file():
        from PIL import Image
        Image.new("RGB", (2, 2), (10, 20, 30)).save(d / "fake.tiff", format="TIFF")
    path.write_text(text.replace("{python}", sys.executable).replace("{exr_mark}", repr(EXR_MARK)))
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return path


class Batch:
    """A temporary batch root with the corner template, geometry and fake tools."""

    def __init__(self, tmp: Path, scripts: Path, corner: Optional[Path]) -> None:
        self.root = tmp / "work root"  # a space in the path on purpose
        (self.root / "geometry").mkdir(parents=True)
        if corner is not None:
            shutil.copyfile(corner / "corner_batch.pbrt", self.root / f"{NAME}.pbrt")
            shutil.copytree(corner / "geometry", self.root / "geometry", dirs_exist_ok=True)
        else:
            (self.root / f"{NAME}.pbrt").write_text(FALLBACK_TEMPLATE)
            (self.root / "geometry" / "room_geometry.pbrt").write_text(_fallback_geometry())
        bindir = tmp / "fakebin"
        bindir.mkdir()
        self.toftracer = _write_exe(bindir / "toftracer", FAKE_TOFTRACER)
        self.exrtotiff = _write_exe(bindir / "exrtotiff", FAKE_EXRTOTIFF)
        self.log = tmp / "calls.jsonl"
        self.script = scripts / "autogenerate.py"
        self.base = self.root / NAME

    @property
    def template(self) -> Path:
        return self.root / f"{NAME}.pbrt"

    def edit_template(self, old: str, new: str, count: int = 1) -> None:
        text = self.template.read_text()
        assert old in text, old
        self.template.write_text(text.replace(old, new, count))

    def run(self, *args: str, env: Optional[Dict[str, str]] = None, tools: bool = True,
            timeout: float = 300) -> subprocess.CompletedProcess:
        e = {k: v for k, v in os.environ.items() if k not in ("TOF_BINARY", "TOF_EXRTOTIFF")}
        e["FAKE_LOG"] = str(self.log)
        e.update(env or {})
        argv = [sys.executable, str(self.script), "-n", NAME, "-r", str(self.root), *args]
        if tools:
            argv += ["--toftracer", str(self.toftracer), "--exrtotiff", str(self.exrtotiff)]
        return subprocess.run(argv, capture_output=True, text=True, env=e, timeout=timeout)

    def calls(self, tool: Optional[str] = None) -> List[dict]:
        if not self.log.exists():
            return []
        recs = [json.loads(l) for l in self.log.read_text().splitlines()]
        return [r for r in recs if tool is None or r["tool"] == tool]


@pytest.fixture
def batch(tmp_path: Path, scripts_dir: Path) -> Batch:
    from conftest import CORNER_DIR
    corner = CORNER_DIR if (CORNER_DIR / "corner_batch.pbrt").is_file() else None
    return Batch(tmp_path, scripts_dir, corner)


def active_lines(text: str) -> List[str]:
    return [l for l in text.splitlines() if l.strip() and not l.lstrip().startswith("#")]


def active_blocks(text: str) -> List[tuple]:
    return re.findall(r'^\s*(Renderer|Film|SurfaceIntegrator|Sampler)\s+"(\w+)"',
                      "\n".join(active_lines(text)), re.M)


def max_concurrency(recs: List[dict]) -> int:
    events = sorted([(r["start"], 1) for r in recs] + [(r["end"], -1) for r in recs])
    cur = best = 0
    for _, delta in events:
        cur += delta
        best = max(best, cur)
    return best


HIST_P = [("Renderer", "sampler"), ("Film", "histogram"), ("SurfaceIntegrator", "tofpath"),
          ("Sampler", "subrange")]
IMAGE = [("Film", "image"), ("SurfaceIntegrator", "path"), ("Sampler", "lowdiscrepancy")]


# --------------------------------------------------------------------------

def test_full_batch_with_fakes(batch: Batch) -> None:
    r = batch.run("-p")
    assert r.returncode == 0, r.stderr
    b = batch.base
    for d in ("images/scenes", "images/output", "images/images", "histograms/scenes",
              "histograms/output", "histograms/images/jpeg", "histograms/images/figures"):
        assert (b / d).is_dir(), d
    tmpl = batch.template.read_text()
    assert (b / f"{NAME}_template.pbrt").read_text() == tmpl
    assert (b / "histograms" / f"{NAME}_template.pbrt").read_text() == tmpl
    assert batch.template.is_file()  # copied, not moved

    expected_var = [0.1 * (n + 1) for n in range(10)]
    geometry = str(batch.root / "geometry" / "room_geometry.pbrt")
    for n, var in enumerate(expected_var):
        for kind, blocks, ext in (("histograms", HIST_P, "txt"), ("images", IMAGE, "exr")):
            text = (b / kind / "scenes" / f"{NAME}_{n}.pbrt").read_text()
            assert active_blocks(text) == blocks
            act = "\n".join(active_lines(text))
            assert "<" not in act
            kd = re.search(r'"spectrum Kd" \[ 400 (\S+) 1000 (\S+) \]', act)
            assert float(kd.group(1)) == pytest.approx(var, abs=1e-12) == float(kd.group(2))
            assert f'Include "{geometry}"' in act
            assert f'"string filename" ["{b / kind / "output" / f"{NAME}_{n}.{ext}"}"]' in act
            if kind == "histograms":
                assert '"float lambdamax" [1000]' in act and '"float lambdamin" [400]' in act
                assert '"integer xcoordinates" [50]' in act and '"integer ycoordinates" [50]' in act
                assert "tofbipath" not in act
            else:
                assert "subrange" not in act and "histogram" not in act
    # the printed values: 0.1 ... 1 exactly as the manual describes
    kds = sorted(float(c["kd"][0]) for c in batch.calls("toftracer") if c["film"] == "histogram")
    np.testing.assert_allclose(kds, expected_var, atol=1e-12)

    tracer = batch.calls("toftracer")
    assert len(tracer) == 20
    for c in tracer:
        assert c["argv"][:2] == ["--quiet", "--outfile"]
        assert len(c["argv"]) == 4
    conv = batch.calls("exrtotiff")
    assert len(conv) == 10
    renders = {c["argv"][2]: c for c in tracer}
    for c in conv:
        src, dst = c["argv"]
        assert Path(dst).parent == b / "images" / "images" and dst.endswith(".tiff")
        assert Path(src).stem == Path(dst).stem
        assert renders[src]["end"] <= c["start"]  # converted after its render finished
    assert max_concurrency(tracer + conv) == 1   # --jobs defaults to 1

    for n in range(10):
        assert (b / "histograms" / "output" / f"{NAME}_{n}.txt").is_file()
        assert (b / "images" / "output" / f"{NAME}_{n}.exr").is_file()
        assert (b / "images" / "images" / f"{NAME}_{n}.tiff").read_bytes()[:2] in (b"II", b"MM")
        jpg = b / "histograms" / "images" / "jpeg" / f"{NAME}_{n}_50_50.jpg"
        svg = b / "histograms" / "images" / "figures" / f"{NAME}_{n}_50_50.svg"
        assert jpg.read_bytes()[:3] == b"\xff\xd8\xff"
        assert b"<svg" in svg.read_bytes()[:2000]
    # the fake's histogram, read back: direct peak scaled by <var>
    h = tofdata.read_histograms(b / "histograms" / "output" / f"{NAME}_4.txt")
    assert h[(50, 50)][1][1] == pytest.approx(0.004 * 0.5)
    assert "10 JPEG plots" in r.stdout and "10 TIFF images" in r.stdout
    assert "0.1, 0.2, 0.3" in r.stdout


def test_bidirectional_by_default(batch: Batch) -> None:
    batch.edit_template("# 10", "# 2")
    r = batch.run()
    assert r.returncode == 0, r.stderr
    text = (batch.base / "histograms" / "scenes" / f"{NAME}_0.pbrt").read_text()
    assert ("SurfaceIntegrator", "tofbipath") in active_blocks(text)
    assert ("SurfaceIntegrator", "tofpath") not in active_blocks(text)


def test_blocks_found_by_name_not_position(batch: Batch) -> None:
    """Reordering the template's blocks (and adding unrelated ones) changes nothing."""
    text = batch.template.read_text()
    head, rest = text.split('#Renderer "sampler"', 1)
    blocks_text, tail = ('#Renderer "sampler"' + rest).split("\n\n\nWorldBegin", 1)
    blocks = [blk for blk in blocks_text.split("#---\n") if blk.strip()]
    blocks = [blk.strip("\n") + "\n#---\n" for blk in blocks][::-1]
    blocks.insert(2, '#Film "signal"\n#\t"float frequencies" [1e6]\n#---\n')
    batch.template.write_text(head + "\n".join(blocks) + "\n\nWorldBegin" + tail)
    r = batch.run("-p", "--dry-run")
    assert r.returncode == 0, r.stderr
    h = (batch.base / "histograms" / "scenes" / f"{NAME}_3.pbrt").read_text()
    i = (batch.base / "images" / "scenes" / f"{NAME}_3.pbrt").read_text()
    assert sorted(active_blocks(h)) == sorted(HIST_P)
    assert sorted(active_blocks(i)) == sorted(IMAGE)


def test_parallel_jobs(batch: Batch) -> None:
    batch.edit_template("# 10", "# 3")
    r = batch.run("-p", "--jobs", "2", env={"FAKE_SLEEP": "0.6"})
    assert r.returncode == 0, r.stderr
    tracer = batch.calls("toftracer")
    assert len(tracer) == 6
    assert max_concurrency(tracer) == 2
    assert max_concurrency(batch.calls()) <= 2
    kds = sorted(float(c["kd"][0]) for c in tracer if c["film"] == "histogram")
    assert kds == [0.1, 0.55, 1.0]


def test_scenes_per_process(batch: Batch) -> None:
    """--scenes-per-process 3: each kind's renders in runs of three scenes, one process each
    (--outfile once per scene, the scenes in order), conversions after their run."""
    batch.edit_template("# 10", "# 5")
    r = batch.run("-p", "--scenes-per-process", "3")
    assert r.returncode == 0, r.stderr
    tracer = batch.calls("toftracer")
    assert len(tracer) == 10  # one record per scene
    procs: Dict[int, List[dict]] = {}
    for c in tracer:
        procs.setdefault(c["pid"], []).append(c)
    sizes = sorted(len(v) for v in procs.values())
    assert sizes == [2, 2, 3, 3]  # 5 histograms and 5 images, runs of 3 and 2
    b = batch.base
    for recs in procs.values():
        argv = recs[0]["argv"]
        k = len(recs)
        assert argv[:1] == ["--quiet"] and argv.count("--outfile") == k
        outs = [argv[i + 1] for i, a in enumerate(argv) if a == "--outfile"]
        scenes = argv[len(argv) - k:]
        assert [Path(o).stem for o in outs] == [Path(sc).stem for sc in scenes]
        assert len({c["film"] for c in recs}) == 1  # one kind per process
    for n in range(5):
        assert (b / "histograms" / "output" / f"{NAME}_{n}.txt").is_file()
        assert (b / "images" / "images" / f"{NAME}_{n}.tiff").is_file()
    ends = {c["scene"]: c["end"] for c in tracer if c["film"] == "image"}
    for c in batch.calls("exrtotiff"):  # converted after its render's process finished
        assert ends[str(b / "images" / "scenes" / (Path(c["argv"][0]).stem + ".pbrt"))] <= c["start"]
    assert "histogram render of 3 scenes" in r.stdout and "10 TIFF images" not in r.stdout
    assert "5 TIFF images" in r.stdout
    # a failing scene names its process's scenes; later runs do not start
    batch.log.unlink()
    f = batch.run("-p", "--scenes-per-process", "3", env={"FAKE_FAIL_ON": f"histograms/{NAME}_1.pbrt"})
    assert f.returncode == 1
    assert str(b / "histograms" / "scenes" / f"{NAME}_1.pbrt") in f.stderr
    assert "simulated crash" in f.stderr and "Traceback" not in f.stderr
    assert len(batch.calls("toftracer")) == 1  # the run's first scene; nothing after
    for bad in (["--scenes-per-process", "0"], ["--scenes-per-process", "2", "--slurm", "--split-samples", "2"]):
        e = batch.run("-p", *bad)
        assert e.returncode == 2 and "--scenes-per-process" in e.stderr


def test_failure_stops_batch(batch: Batch) -> None:
    r = batch.run("-p", env={"FAKE_FAIL_ON": f"histograms/{NAME}_1.pbrt"})
    assert r.returncode == 1
    scene = batch.base / "histograms" / "scenes" / f"{NAME}_1.pbrt"
    assert str(scene) in r.stderr
    assert "exit code 3" in r.stderr
    assert "simulated crash while rendering" in r.stderr and "second line of the error" in r.stderr
    assert "Traceback" not in r.stderr
    # renders after the failure were not started, nothing was plotted
    assert len(batch.calls("toftracer")) < 19
    assert not list((batch.base / "histograms" / "images" / "jpeg").iterdir())
    assert "done" not in r.stdout


def test_failure_with_parallel_jobs(batch: Batch) -> None:
    r = batch.run("-p", "-j", "2", env={"FAKE_FAIL_ON": f"images/{NAME}_1.pbrt", "FAKE_SLEEP": "0.3"})
    assert r.returncode == 1
    assert str(batch.base / "images" / "scenes" / f"{NAME}_1.pbrt") in r.stderr
    # the failure stops the batch: most of the 20 renders never start
    assert len(batch.calls("toftracer")) <= 6
    assert not list((batch.base / "histograms" / "images" / "jpeg").iterdir())


def test_converter_failure(batch: Batch) -> None:
    batch.edit_template("# 10", "# 2")
    r = batch.run("-p", env={"FAKE_TIFF_FAIL": "1"})
    assert r.returncode == 1
    assert "EXR to TIFF" in r.stderr and "fake exrtotiff: cannot write" in r.stderr


def test_child_without_output(batch: Batch) -> None:
    batch.edit_template("# 10", "# 1")
    r = batch.run("-p", env={"FAKE_NO_OUTPUT": "1"})
    assert r.returncode == 1
    assert "exited 0 but did not write" in r.stderr


def test_missing_block(batch: Batch) -> None:
    batch.edit_template('#Sampler "lowdiscrepancy"', '#Sampler "halton"')
    r = batch.run("-p")
    assert r.returncode == 2
    assert '#Sampler "lowdiscrepancy"' in r.stderr and "blocks found" in r.stderr
    assert not batch.base.exists()  # checked before anything is written
    assert batch.calls() == []


def test_unterminated_block(batch: Batch) -> None:
    batch.edit_template('#Sampler "lowdiscrepancy" "integer pixelsamples" [128]\n#---',
                        '#Sampler "lowdiscrepancy" "integer pixelsamples" [128]\nWorldBegin2')
    r = batch.run("-p")
    assert r.returncode == 2 and "not terminated by a '#---' line" in r.stderr


def test_unknown_variable_and_missing_include(batch: Batch) -> None:
    batch.edit_template('"spectrum Ks" [ 400 0', '"spectrum Ks" [ 400 <gloss>')
    r = batch.run("-p")
    assert r.returncode == 2 and "unknown template variable <gloss>" in r.stderr
    batch.edit_template("<gloss>", "0")
    (batch.root / "geometry" / "room_geometry.pbrt").unlink()
    r = batch.run("-p")
    assert r.returncode == 2 and "room_geometry.pbrt" in r.stderr and "does not exist" in r.stderr


def test_bad_header(batch: Batch) -> None:
    batch.edit_template("# 50\t\t// y-coordinates", "# 50 60\t\t// y-coordinates")
    r = batch.run("-p")
    assert r.returncode == 2 and "same count" in r.stderr


def test_missing_template_and_root(batch: Batch, tmp_path: Path) -> None:
    r = batch.run("-p", "-n", "nothing")  # the later -n wins
    assert r.returncode == 2 and "nothing.pbrt" in r.stderr
    e = subprocess.run([sys.executable, str(batch.script), "-n", NAME, "-r", str(tmp_path / "no")],
                       capture_output=True, text=True)
    assert e.returncode == 2 and "does not exist" in e.stderr


def test_executable_lookup(batch: Batch, tmp_path: Path) -> None:
    batch.edit_template("# 10", "# 1")
    # not given anywhere: clear error (PATH without toftracer)
    r = batch.run("-p", tools=False, env={"PATH": "/nonexistent"})
    assert r.returncode == 2 and "cannot find toftracer" in r.stderr and "TOF_BINARY" in r.stderr
    # from the environment
    env = {"TOF_BINARY": str(batch.toftracer), "TOF_EXRTOTIFF": str(batch.exrtotiff)}
    r = batch.run("-p", tools=False, env=env)
    assert r.returncode == 0, r.stderr
    # from PATH
    r = batch.run("-p", tools=False, env={"PATH": f"{batch.toftracer.parent}{os.pathsep}{os.environ['PATH']}"})
    assert r.returncode == 0, r.stderr
    # the option wins over the environment
    other = _write_exe(tmp_path / "other_tracer", FAKE_TOFTRACER)
    batch.log.unlink()
    r = batch.run("-p", "--toftracer", str(other), "--exrtotiff", str(batch.exrtotiff), tools=False, env=env)
    assert r.returncode == 0, r.stderr
    assert {c["tool"] for c in batch.calls()} == {"other_tracer", "exrtotiff"}
    r = batch.run("-p", "--toftracer", str(tmp_path / "missing"), tools=False)
    assert r.returncode == 2 and "is not an executable file" in r.stderr


def test_dry_run_and_render_args(batch: Batch) -> None:
    r = batch.run("-p", "--dry-run", "--render-arg=--spp-scale", "--render-arg", "0.5")
    assert r.returncode == 0, r.stderr
    assert batch.calls() == []
    cmds = [l for l in r.stdout.splitlines() if "--outfile" in l or "exrtotiff" in l]
    assert len(cmds) == 30
    assert "--quiet --spp-scale 0.5 --outfile" in cmds[0]
    assert len(list((batch.base / "histograms" / "scenes").iterdir())) == 10
    assert not list((batch.base / "histograms" / "output").iterdir())
    assert "rendered nothing" in r.stdout


def test_rerun_overwrites(batch: Batch) -> None:
    batch.edit_template("# 10", "# 2")
    assert batch.run("-p").returncode == 0
    batch.edit_template("# 0.1 1", "# 0.25 0.75")
    r = batch.run("-p")
    assert r.returncode == 0, r.stderr
    text = (batch.base / "histograms" / "scenes" / f"{NAME}_1.pbrt").read_text()
    assert '"spectrum Kd" [ 400 0.75 1000 0.75 ]' in text
    assert "0.25" in (batch.base / f"{NAME}_template.pbrt").read_text()


def test_help(batch: Batch) -> None:
    r = subprocess.run([sys.executable, str(batch.script), "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    for s in ("-n NAME", "-r ROOT", "--jobs", "tofpath", "<var>", "images/images/<name>_<n>.tiff"):
        assert s in r.stdout


# --- with the real programs -------------------------------------------------

def test_fake_renderer_real_exrtotiff(batch: Batch) -> None:
    conv = os.environ.get("TOF_EXRTOTIFF")
    if not conv or not os.access(conv, os.X_OK):
        pytest.skip("TOF_EXRTOTIFF is not set")
    batch.edit_template("# 10", "# 3")
    r = batch.run("-p", "--toftracer", str(batch.toftracer), "--exrtotiff", conv, tools=False)
    assert r.returncode == 0, r.stderr
    from PIL import Image
    for n, var in enumerate((0.1, 0.55, 1.0)):
        with Image.open(batch.base / "images" / "images" / f"{NAME}_{n}.tiff") as im:
            assert im.size == (4, 3) and im.mode == "RGB"
            v = var / 2  # the fake's EXR value, sRGB-encoded by exrtotiff
            enc = 1.055 * v ** (1 / 2.4) - 0.055
            assert np.asarray(im)[1, 2, 0] == int(np.floor(enc * 255 + 0.5))


def _real_tool(var: str) -> Optional[str]:
    p = os.environ.get(var)
    if not p or not os.access(p, os.X_OK):
        return None
    try:
        ok = subprocess.run([p, "--version"], capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    return p if ok else None


def real_batch_tools(batch: Batch, histogram_spp: int, image_spp: int) -> Tuple[str, str]:
    """The real toftracer (TOF_BINARY; skips the test without it) and exrtotiff
    (TOF_EXRTOTIFF, else the batch's fake) for a batch cut to two steps of
    `histogram_spp` histogram and `image_spp` image samples."""
    tracer = _real_tool("TOF_BINARY")
    if tracer is None:
        pytest.skip("TOF_BINARY is not set or `toftracer --version` fails")
    exr = os.environ.get("TOF_EXRTOTIFF")
    converter = exr if exr and os.access(exr, os.X_OK) else str(batch.exrtotiff)
    batch.edit_template("# 10", "# 2")
    batch.edit_template('"integer pixelsamples" [8192]', f'"integer pixelsamples" [{histogram_spp}]')
    batch.edit_template('"integer pixelsamples" [128]', f'"integer pixelsamples" [{image_spp}]')
    return tracer, converter


def test_real_toftracer_batch(batch: Batch) -> None:
    # Two steps, few samples: a smoke test of the real pipeline, not of accuracy.
    tracer, converter = real_batch_tools(batch, 1024, 4)
    r = batch.run("-p", "--jobs", "1", "--toftracer", tracer, "--exrtotiff", converter,
                  tools=False, timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    for n in range(2):
        h = tofdata.read_histograms(batch.base / "histograms" / "output" / f"{NAME}_{n}.txt")
        d, L = h[(50, 50)]
        assert L.sum() > 0
        # the direct return of the corner pixel starts at 5.38 m (reference corner.txt)
        assert d[np.flatnonzero(L > 0)[0]] == pytest.approx(5.38, abs=0.02)
        assert (batch.base / "images" / "images" / f"{NAME}_{n}.tiff").stat().st_size > 0
        assert (batch.base / "histograms" / "images" / "jpeg" / f"{NAME}_{n}_50_50.jpg").is_file()
    # Kd scales the direct return linearly: step 0 has <var> 0.1, step 1 has 1
    s0 = tofdata.read_histograms(batch.base / "histograms" / "output" / f"{NAME}_0.txt")[(50, 50)]
    s1 = tofdata.read_histograms(batch.base / "histograms" / "output" / f"{NAME}_1.txt")[(50, 50)]
    direct = lambda d, L: L[(d >= 5.295) & (d < 5.495)].sum()  # noqa: E731
    assert direct(*s1) == pytest.approx(0.008515, rel=0.1)
    assert direct(*s0) == pytest.approx(0.1 * direct(*s1), rel=0.15)


def test_shipped_corner_batch_template(tmp_path: Path, scripts_dir: Path) -> None:
    """scenes/corner_batch (docs/tools.md, "A batch") as the docs run it, with
    few samples: 5 steps of Kd 0.2 ... 1, two histogram pixels each. The
    same seed traces the same first bounces, so the direct return scales
    exactly with Kd (float rounding: 1e-6)."""
    from conftest import SOURCE_DIR
    tracer = _real_tool("TOF_BINARY")
    if tracer is None:
        pytest.skip("TOF_BINARY is not set or `toftracer --version` fails")
    exr = os.environ.get("TOF_EXRTOTIFF")
    if not exr or not os.access(exr, os.X_OK):
        pytest.skip("TOF_EXRTOTIFF is not set")
    root = tmp_path / "work"
    shutil.copytree(SOURCE_DIR / "scenes" / "corner_batch", root, symlinks=False)  # cp -rL
    assert (root / "geometry" / "room_geometry.pbrt").is_file()
    r = subprocess.run([sys.executable, str(scripts_dir / "autogenerate.py"), "-r", str(root), "-n", "corner_batch",
                        "-p", "-q", "--toftracer", tracer, "--exrtotiff", exr, "--render-arg=--spp=16"],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    base = root / "corner_batch"
    direct = []
    for n in range(5):
        h = tofdata.read_histograms(base / "histograms" / "output" / f"corner_batch_{n}.txt")
        assert set(h) == {(50, 50), (30, 70)}
        d, L = h[(50, 50)]
        direct.append(L[(d >= 5.295) & (d < 5.495)].sum())
        assert (base / "images" / "images" / f"corner_batch_{n}.tiff").stat().st_size > 0
        for x, y in ((50, 50), (30, 70)):
            assert (base / "histograms" / "images" / "jpeg" / f"corner_batch_{n}_{x}_{y}.jpg").is_file()
    assert direct[0] > 0
    np.testing.assert_allclose(np.array(direct) / direct[0], [1, 2, 3, 4, 5], rtol=1e-6)
    # The same batch again with all scenes of a kind in one toftracer process: the same bytes
    # (the EXRs name their scene file, so the batch runs in the same folder).
    rels = [f"{k}/output/corner_batch_{n}.{e}" for n in range(5) for k, e in (("histograms", "txt"), ("images", "exr"))]
    first = {rel: (base / rel).read_bytes() for rel in rels}
    r2 = subprocess.run([sys.executable, str(scripts_dir / "autogenerate.py"), "-r", str(root), "-n", "corner_batch",
                         "-p", "--scenes-per-process", "5", "--toftracer", tracer, "--exrtotiff", exr,
                         "--render-arg=--spp=16"], capture_output=True, text=True, timeout=1200)
    assert r2.returncode == 0, r2.stdout + r2.stderr
    assert "histogram render of 5 scenes" in r2.stdout and "image render of 5 scenes" in r2.stdout
    for rel in rels:
        assert (base / rel).read_bytes() == first[rel], rel
