"""Minimal, independent OpenEXR writer and TIFF reader for the exrtotiff tests.

write_exr() writes a single-part scanline EXR (HALF or FLOAT channels,
uncompressed or ZIPS) following the OpenEXR file layout document, so the tests do not
need the OpenEXR Python bindings. read_tiff() reads the baseline RGB TIFFs
exrtotiff writes (8/16 bit, contiguous, no or deflate compression), which
Pillow cannot do for 16 bits per sample.
"""
from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Dict, Tuple

import numpy as np

_PIXEL_TYPE = {np.dtype(np.float16): 1, np.dtype(np.float32): 2}


def _attr(name: str, type_name: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + type_name.encode() + b"\0" + struct.pack("<i", len(value)) + value


def _zip_block(data: bytes) -> bytes:
    """ZIPS/ZIP compression of one block: byte interleave, delta predictor, zlib."""
    raw = np.frombuffer(data, dtype=np.uint8)
    t = np.concatenate((raw[0::2], raw[1::2])).astype(np.int32)
    pred = t.copy()
    pred[1:] = (t[1:] - t[:-1] + 128 + 256) & 0xFF
    packed = zlib.compress(pred.astype(np.uint8).tobytes(), 9)
    return packed if len(packed) < len(data) else data  # stored raw if it does not shrink


def write_exr(path: Path, channels: Dict[str, np.ndarray], origin: Tuple[int, int] = (0, 0),
              zip_compress: bool = False) -> None:
    """Writes ``channels`` ({"R": array[h, w], ...}, float16 or float32) to ``path``.

    ``origin`` is the data window's (xmin, ymin); the display window equals it.
    ``zip_compress`` uses ZIPS compression (one scanline per block) instead of none.
    """
    names = sorted(channels)  # EXR requires alphabetical channel order
    arrays = [np.ascontiguousarray(channels[n]) for n in names]
    h, w = arrays[0].shape
    assert all(a.shape == (h, w) for a in arrays)
    chlist = b""
    for n, a in zip(names, arrays):
        chlist += n.encode() + b"\0" + struct.pack("<iB3xii", _PIXEL_TYPE[a.dtype], 0, 1, 1)
    chlist += b"\0"
    x0, y0 = origin
    box = struct.pack("<iiii", x0, y0, x0 + w - 1, y0 + h - 1)
    header = (
        _attr("channels", "chlist", chlist)
        + _attr("compression", "compression", b"\2" if zip_compress else b"\0")
        + _attr("dataWindow", "box2i", box)
        + _attr("displayWindow", "box2i", box)
        + _attr("lineOrder", "lineOrder", b"\0")
        + _attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
        + _attr("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
        + _attr("screenWindowWidth", "float", struct.pack("<f", 1.0))
        + b"\0"
    )
    prefix = struct.pack("<iI", 20000630, 2) + header
    lines = []
    for y in range(h):
        data = b"".join(a[y].astype(a.dtype.newbyteorder("<")).tobytes() for a in arrays)
        if zip_compress:
            data = _zip_block(data)
        lines.append(struct.pack("<ii", y0 + y, len(data)) + data)
    offset = len(prefix) + 8 * h
    table = b""
    for line in lines:
        table += struct.pack("<Q", offset)
        offset += len(line)
    Path(path).write_bytes(prefix + table + b"".join(lines))


def read_tiff(path: Path) -> Tuple[np.ndarray, Dict[int, tuple]]:
    """Reads an RGB TIFF written by exrtotiff: (array[h, w, 3], {tag: values})."""
    data = Path(path).read_bytes()
    bo = {b"II": "<", b"MM": ">"}[data[:2]]
    magic, ifd = struct.unpack(bo + "HI", data[2:8])
    assert magic == 42
    (count,) = struct.unpack(bo + "H", data[ifd:ifd + 2])
    sizes = {1: "B", 2: "c", 3: "H", 4: "I", 16: "Q"}
    tags: Dict[int, tuple] = {}
    for i in range(count):
        e = data[ifd + 2 + 12 * i: ifd + 14 + 12 * i]
        tag, typ, n = struct.unpack(bo + "HHI", e[:8])
        if typ not in sizes:
            continue
        fmt = bo + sizes[typ] * n
        size = struct.calcsize(fmt)
        raw = e[8:8 + size] if size <= 4 else data[struct.unpack(bo + "I", e[8:])[0]:][:size]
        tags[tag] = struct.unpack(fmt, raw)
    w, h = tags[256][0], tags[257][0]
    bits = tags[258]
    spp = tags[277][0]
    comp = tags.get(259, (1,))[0]
    assert tags.get(284, (1,))[0] == 1, "planar configuration must be contiguous"
    raw = b""
    for off, size in zip(tags[273], tags[279]):
        strip = data[off:off + size]
        raw += zlib.decompress(strip) if comp in (8, 32946) else strip
        assert comp in (1, 8, 32946), f"compression {comp}"
    dtype = np.dtype(bo + ("u1" if bits[0] == 8 else "u2"))
    return np.frombuffer(raw, dtype=dtype, count=w * h * spp).reshape(h, w, spp), tags
