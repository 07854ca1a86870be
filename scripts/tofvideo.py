#!/usr/bin/env python3
"""Light in flight: a video of a transient cube (a histogram film's output)
over time.

    tofvideo.py CUBE OUT.mp4|OUT.gif|DIR/ [--norm global|frame|log] ...

CUBE is an .h5, .exr or .npy histogram cube (.npy needs --binsize; .txt
works too, read with toftracer.read_text). Frame t shows bin t (or the sum of
--step bins from it) of every pixel, normalised over the whole cube
(``global``, brightness comparable over time), per frame (``frame``, the
light front stays visible as it dims) or on a log scale (``log``, 6
decades), through v^(1/gamma) and a colour map, with a time stamp (path
length in m and time of flight in ns) in the corner. OUT ending in .mp4 is
encoded by ffmpeg (H.264, yuv420p), .gif by Pillow, and a folder (an
existing one, or a name ending in /) gets frame_0000.png, ... Every file is
written to a temporary name and renamed into place.

Exit codes: 0 ok; 2 bad arguments or input; 3 the output could not be
written (ffmpeg missing or failing included).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

_PKG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
if os.path.isdir(os.path.join(_PKG, "toftracer")):
    sys.path.insert(0, _PKG)  # the source tree's own package before an installed one
import toftracer  # noqa: E402  (pip install -e python/, scripts/setup.sh)


def _parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="tofvideo.py", description=__doc__.split("\n\n")[0],
                                epilog="Example: tofvideo.py corner_cube.h5 corner.gif --norm frame")
    p.add_argument("cube", help="histogram cube: .h5, .exr, .npy (with --binsize) or .txt")
    p.add_argument("out", help="OUT.mp4, OUT.gif, or a folder for PNG frames")
    p.add_argument("--binsize", type=float, default=None, help="bin size (m) of an .npy/.txt cube")
    p.add_argument("--norm", choices=("global", "frame", "log"), default="global",
                   help="normalisation: global (default), frame, log")
    p.add_argument("--percentile", type=float, default=99.5,
                   help="percentile of the nonzero values that maps to full brightness (default 99.5)")
    p.add_argument("--gamma", type=float, default=2.2, help="display gamma (default 2.2)")
    p.add_argument("--cmap", default="inferno", help="matplotlib colour map, or 'gray' (default inferno)")
    p.add_argument("--start", type=float, default=None, help="first path length (m); default: the first nonzero bin")
    p.add_argument("--end", type=float, default=None, help="last path length (m); default: the last nonzero bin")
    p.add_argument("--step", type=int, default=1, help="bins summed into one frame (default 1)")
    p.add_argument("--fps", type=float, default=24, help="frames per second (default 24)")
    p.add_argument("--zoom", type=int, default=0, help="pixel repetition (default: to at least 256 pixels high)")
    p.add_argument("--no-timestamp", action="store_true", help="no time stamp")
    return p.parse_args(argv)


def _stamp(frames: np.ndarray, labels: List[str]) -> np.ndarray:
    from PIL import Image, ImageDraw
    out = []
    for f, text in zip(frames, labels):
        im = Image.fromarray(f)
        d = ImageDraw.Draw(im)
        w, h = im.size
        x0, y0, x1, y1 = d.textbbox((4, 4), text)
        d.rectangle((x0 - 2, y0 - 2, x1 + 2, y1 + 2), fill=(0, 0, 0))
        d.text((4, 4), text, fill=(255, 255, 255))
        out.append(np.asarray(im))
    return np.stack(out)


def make_frames(film: "toftracer.FilmData", args: argparse.Namespace) -> np.ndarray:
    cube = np.asarray(film.data, dtype=np.float64)
    bs = film.binsize
    nz = np.nonzero(cube.reshape(-1, cube.shape[-1]).any(axis=0))[0]
    first = int(nz[0]) if nz.size else 0
    last = int(nz[-1]) if nz.size else cube.shape[-1] - 1
    if args.start is not None:
        first = max(0, int(np.floor(args.start / bs)))
    if args.end is not None:
        last = min(cube.shape[-1] - 1, int(np.floor(args.end / bs)))
    if last < first:
        raise ValueError(f"no bins between {first * bs:g} and {last * bs:g} m")
    step = max(1, args.step)
    idx = list(range(first, last + 1, step))
    sub = np.stack([cube[..., i:i + step].sum(axis=-1) for i in idx], axis=-1)
    from toftracer.plotting import cube_frames, frame_label  # matplotlib: imported once the input is read
    frames = cube_frames(sub, norm=args.norm, percentile=args.percentile, gamma=args.gamma,
                         cmap=None if args.cmap == "gray" else args.cmap)
    zoom = args.zoom or max(1, int(np.ceil(256 / frames.shape[1])))
    frames = frames.repeat(zoom, axis=1).repeat(zoom, axis=2)
    if not args.no_timestamp:
        frames = _stamp(frames, [frame_label(i, bs) for i in idx])
    return frames


def _tmp_beside(path: Path, suffix: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)  # what a plainly created file gets (mkstemp: 0600)
    return Path(tmp)


def write_video(frames: np.ndarray, out: str, fps: float) -> List[Path]:
    """Writes the frames; returns the files written."""
    from PIL import Image
    is_dir = out.endswith(os.sep) or out.endswith("/") or os.path.isdir(out)
    if is_dir:
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        written = []
        for i, f in enumerate(frames):
            dst = d / f"frame_{i:04d}.png"
            tmp = _tmp_beside(dst, ".png")
            Image.fromarray(f).save(tmp, format="PNG")
            os.replace(tmp, dst)
            written.append(dst)
        return written
    dst = Path(out)
    ext = dst.suffix.lower()
    tmp = _tmp_beside(dst, ext)
    try:
        if ext == ".gif":
            ims = [Image.fromarray(f) for f in frames]
            ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:],
                        duration=max(20, int(round(1000 / fps))), loop=0)
        elif ext == ".mp4":
            ffmpeg = shutil.which("ffmpeg")
            if not ffmpeg:
                raise OSError("ffmpeg not found (Debian: apt-get install ffmpeg; scripts/setup.sh installs it)")
            h, w = frames.shape[1], frames.shape[2]
            pad = np.zeros((frames.shape[0], h + h % 2, w + w % 2, 3), dtype=np.uint8)
            pad[:, :h, :w] = frames  # yuv420p wants even sizes
            cmd = [ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
                   "-s", f"{pad.shape[2]}x{pad.shape[1]}", "-r", f"{fps:g}", "-i", "-",
                   "-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", "mp4", str(tmp)]
            r = subprocess.run(cmd, input=pad.tobytes(), capture_output=True)
            if r.returncode != 0:
                raise OSError(f"ffmpeg failed: {r.stderr.decode(errors='replace').strip()[-400:]}")
        else:
            raise ValueError(f"unknown output {out!r}: use .mp4, .gif or a folder")
        os.replace(tmp, dst)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return [dst]


def main(argv: Optional[List[str]] = None) -> int:
    args = _parse_args(argv)
    if not (args.out.endswith("/") or os.path.isdir(args.out) or args.out.lower().endswith((".mp4", ".gif"))):
        print(f"tofvideo: error: '{args.out}': use OUT.mp4, OUT.gif or a folder (ending in /)", file=sys.stderr)
        return 2
    try:
        kw = {"binsize": args.binsize} if args.cube.lower().endswith((".npy", ".txt")) else {}
        film = toftracer.read(args.cube, **kw)
        if film.film != "histogram" or film.binsize is None:
            raise ValueError(f"'{args.cube}' is not a histogram cube with a bin size"
                             " (an .npy or .txt cube needs --binsize)")
        frames = make_frames(film, args)
    except (OSError, ValueError) as e:
        print(f"tofvideo: error: {e}", file=sys.stderr)
        return 2
    try:
        written = write_video(frames, args.out, args.fps)
    except OSError as e:
        print(f"tofvideo: error: cannot write '{args.out}': {e}", file=sys.stderr)
        return 3
    print(f"tofvideo: {len(frames)} frames of {frames.shape[2]}x{frames.shape[1]} -> "
          f"{written[0] if len(written) == 1 else str(Path(args.out)) + '/'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
