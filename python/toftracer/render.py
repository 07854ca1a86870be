"""Render from Python: a thin wrapper over the ``toftracer`` binary.

    import toftracer
    h = toftracer.render("scenes/corner/corner.pbrt", spp=256, seed=1)
    h.data[50, 50]                      # the histogram of pixel (50, 50), as toftracer.read gives it

``render`` runs the binary once and reads its output with :func:`toftracer.read`,
so it returns the same :class:`~toftracer.readers.FilmData` as reading the file
the command line writes. Keyword options become command-line flags
(``memory_budget=64`` is ``--memory-budget 64``, ``keep_bands=True`` is
``--keep-bands``, ``False``/``None`` leave the flag out). A scene that fails
raises :class:`RenderError` with toftracer's ``file:line:col: error: ...``
message and its exit code.

The binary: the ``binary`` argument, else ``$TOFTRACER_BIN``, else the
``build/toftracer`` of the source tree this package lies in, else
``toftracer`` on ``PATH``.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Callable, List, Optional, Union

from .readers import FilmData, read

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["render", "RenderError", "find_binary", "command_line"]

#: The name a scene given as text has in error messages.
TEXT_SCENE_NAME = "<scene text>"

_LOCATION = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): error: (?P<what>.*)$", re.M)


class RenderError(RuntimeError):
    """toftracer exited with an error.

    ``returncode`` is its exit code (2: bad scene or options, 1: runtime
    failure); ``message`` its error lines; ``file``, ``line`` and ``col`` the
    scene position of a scene error (``None`` otherwise)."""

    def __init__(self, message: str, returncode: int, command: List[str]):
        self.message = message
        self.returncode = returncode
        self.command = command
        m = _LOCATION.search(message)
        self.file: Optional[str] = m.group("file") if m else None
        self.line: Optional[int] = int(m.group("line")) if m else None
        self.col: Optional[int] = int(m.group("col")) if m else None
        super().__init__(f"{message} (toftracer exit code {returncode})")


def find_binary(binary: Optional[PathLike] = None) -> str:
    """The toftracer executable that :func:`render` runs (see the module's text)."""
    if binary is not None:
        return os.fspath(binary)
    env = os.environ.get("TOFTRACER_BIN")
    if env:
        return env
    tree = Path(__file__).resolve().parents[2] / "build" / "toftracer"
    if tree.is_file() and os.access(tree, os.X_OK):
        return str(tree)
    found = shutil.which("toftracer")
    if found:
        return found
    raise FileNotFoundError("toftracer not found: set TOFTRACER_BIN, pass binary=, build it in "
                            f"{tree.parent} or put it on PATH")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def command_line(scene: PathLike, spp: Optional[int] = None, seed: Optional[int] = None,
                 outfile: Optional[PathLike] = None, binary: Optional[PathLike] = None,
                 **options: Any) -> List[str]:
    """The argument list :func:`render` runs for a scene file."""
    cmd = [find_binary(binary)]
    if spp is not None:
        cmd += ["--spp", str(int(spp))]
    if seed is not None:
        cmd += ["--seed", str(int(seed))]
    if outfile is not None:
        cmd += ["--outfile", os.fspath(outfile)]
    for name, value in options.items():
        if value is None or value is False:
            continue
        if value is True:
            cmd.append(_flag(name))
        elif isinstance(value, (list, tuple)):
            cmd += [_flag(name), ",".join(str(v) for v in value)]
        else:
            cmd += [_flag(name), str(value)]
    cmd.append(os.fspath(scene))
    return cmd


def _is_scene_text(scene: Union[PathLike, str]) -> bool:
    if not isinstance(scene, str):
        return False
    if "\n" in scene or "WorldBegin" in scene:
        return True
    return False


def _check(binary: str, scene: str, shown: Optional[str]) -> str:
    """``toftracer --check``'s summary of a scene (raises :class:`RenderError` as a render would)."""
    cmd = [binary, "--check", scene]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        _raise(p.stderr, p.returncode, cmd, shown)
    return p.stdout


def _film_of(summary: str) -> dict:
    """The film's kind, output name and what a text or NPY output needs to be read."""
    out = re.search(r"^output\s+.*->\s*(.+)$", summary, re.M)
    film = re.search(r"^film\s+(\w+)(.*)$", summary, re.M)
    info: dict = {"output": out.group(1).strip() if out else "output.txt", "read": {}}
    if not film:
        return info
    kind, params = film.group(1), film.group(2)

    def values(name: str) -> List[float]:
        q = re.search(r'"(?:float|integer) ' + name + r'" \[([^\]]*)\]', params)
        return [float(v) for v in q.group(1).split()] if q else []

    kw: dict = {"film": kind}
    xres, yres = values("xresolution"), values("yresolution")
    if xres and yres:
        kw["shape"] = (int(yres[0]), int(xres[0]))
    if kind == "histogram":
        b, r = values("binsize"), values("range")
        if b and b[0] > 0:
            kw["binsize"] = b[0]
            if r:
                kw["nbins"] = int(math.ceil(r[0] / b[0] - 1e-9))
    if kind == "signal":
        kw["nfreq"], kw["nphase"] = len(values("frequencies")), len(values("phases"))
    info["read"] = kw
    return info


def _read_args(ext: str, kw: dict) -> dict:
    """The part of the film's description that read() takes for this format."""
    if ext in (".txt", ".dat"):
        return kw
    if ext == ".npy":
        return {k: v for k, v in kw.items() if k in ("film", "binsize")}
    return {}


def _raise(stderr: str, rc: int, cmd: List[str], tmp_scene: Optional[str]) -> None:
    lines = [ln for ln in re.split(r"[\r\n]", stderr) if "error" in ln]
    message = "\n".join(lines).strip() or stderr.strip() or f"toftracer exited with {rc}"
    if tmp_scene is not None:
        message = message.replace(tmp_scene, TEXT_SCENE_NAME)
        cmd = [TEXT_SCENE_NAME if c == tmp_scene else c for c in cmd]
    raise RenderError(message, rc, cmd)


def _pump(stream, sink: Callable[[str], None], keep: List[str]) -> None:
    """Forward toftracer's stderr as it comes (the progress bar redraws with \\r)."""
    buf = ""
    while True:
        chunk = stream.read1(4096) if hasattr(stream, "read1") else stream.read(4096)
        if not chunk:
            break
        text = chunk.decode("utf-8", "replace")
        keep.append(text)
        buf += text
        parts = re.split(r"(\r|\n)", buf)
        buf = parts.pop()  # an unfinished line stays for the next chunk
        for i in range(0, len(parts), 2):
            sink(parts[i] + parts[i + 1])
    if buf:
        sink(buf)


def _to_stderr(text: str) -> None:
    sys.stderr.write(text)
    sys.stderr.flush()


def render(scene: Union[PathLike, str], spp: Optional[int] = None, seed: Optional[int] = None,
           outfile: Optional[PathLike] = None, *, base_dir: Optional[PathLike] = None,
           binary: Optional[PathLike] = None, progress: Optional[Callable[[str], None]] = None,
           read_kw: Optional[dict] = None, **options: Any) -> FilmData:
    """Render a scene and return its film as :func:`toftracer.read` gives it.

    ``scene``: a scene file's path, or the scene's text (a string holding a
    newline or ``WorldBegin``). Text is written to a temporary file in
    ``base_dir`` (so that its relative ``Include``s and texture files resolve
    there; default: a temporary folder, where only absolute paths resolve) and
    removed afterwards; errors in it name it ``<scene text>``.

    ``outfile``: where toftracer writes (its extension picks the format, as
    ``--outfile`` does); ``None`` renders into a temporary folder, in the
    format of the film's own ``filename``, and removes it after reading.

    ``progress``: called with each piece of toftracer's stderr (progress bar
    redraws end in ``\\r``, messages in ``\\n``); default: written to
    ``sys.stderr``. ``quiet=True`` turns the bar off, as ``--quiet`` does.

    ``read_kw``: extra arguments for :func:`toftracer.read` (a text or NPY
    output carries no metadata; by default the film's bin size and resolution
    are taken from ``toftracer --check``).

    Other keywords are toftracer's options: ``schedule="fused"`` is
    ``--schedule fused``, ``keep_bands=True`` is ``--keep-bands``, a list is
    joined with commas (``device=[0, 1]`` is ``--device 0,1``).

    Raises :class:`RenderError` (exit code, ``file:line:col`` message) when
    toftracer fails, ``FileNotFoundError`` for a missing scene file or binary.
    """
    exe = find_binary(binary)
    tmp_scene: Optional[str] = None
    tmp_dir: Optional[str] = None
    try:
        if _is_scene_text(scene):
            if base_dir is not None:
                folder = os.fspath(base_dir)
            else:
                folder = tmp_dir = tempfile.mkdtemp(prefix="toftracer-")
            fd, tmp_scene = tempfile.mkstemp(prefix=".toftracer-scene-", suffix=".pbrt", dir=folder)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(str(scene))
            scene_file = tmp_scene
        else:
            scene_file = os.fspath(scene)
            if not os.path.isfile(scene_file):
                raise FileNotFoundError(f"{scene_file}: no such scene file")

        film: dict = {"read": {}}
        if outfile is None:
            film = _film_of(_check(exe, scene_file, tmp_scene))
            if tmp_dir is None:
                tmp_dir = tempfile.mkdtemp(prefix="toftracer-")
            out = os.path.join(tmp_dir, "film" + (os.path.splitext(film["output"])[1] or ".txt"))
        else:
            out = os.fspath(outfile)
        ext = os.path.splitext(out)[1].lower()
        if read_kw is None and ext in (".txt", ".dat", ".npy") and not film["read"]:
            film = _film_of(_check(exe, scene_file, tmp_scene))
        kw = dict(read_kw) if read_kw is not None else _read_args(ext, film["read"])

        cmd = command_line(scene_file, spp=spp, seed=seed, outfile=out, binary=exe, **options)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        err: List[str] = []
        pump = threading.Thread(target=_pump, args=(proc.stderr, progress or _to_stderr, err),
                                daemon=True)
        pump.start()
        try:
            stdout = proc.stdout.read().decode("utf-8", "replace")
            rc = proc.wait()
        except BaseException:  # KeyboardInterrupt: stop the render (it removes its temporary output)
            proc.terminate()
            proc.wait()
            raise
        pump.join()
        proc.stdout.close()
        proc.stderr.close()
        if stdout:
            sys.stdout.write(stdout)  # --profile's table
        if rc != 0:
            _raise("".join(err), rc, cmd, tmp_scene)
        if ext == ".dat":
            from .readers import read_text
            result = read_text(out, **kw)
        else:
            result = read(out, **kw)
        if tmp_scene is not None and result.meta.get("scene_file") == tmp_scene:
            result.meta["scene_file"] = TEXT_SCENE_NAME
        return result
    finally:
        if tmp_scene is not None and os.path.exists(tmp_scene):
            os.unlink(tmp_scene)
        if tmp_dir is not None:
            shutil.rmtree(tmp_dir, ignore_errors=True)
