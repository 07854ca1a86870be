"""Atomic output files for the Python tools (the renderer's rule: nothing
half-written). ``with atomic_write(path, "w") as f: ...`` writes a temporary
file in the same folder, gives it the permissions a plainly created file
would get (mkstemp's are 0600) and renames it onto ``path``; on any error the
temporary file is removed and ``path`` is untouched."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator, Union

__all__ = ["atomic_write", "plain_file_mode"]


def plain_file_mode() -> int:
    """Permissions a plainly created file would get under the current umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_write(path: Union[str, "os.PathLike[str]"], mode: str = "w", **open_kw) -> Iterator[IO]:
    """Opens a temporary file next to ``path`` (``mode`` "w" or "wb"), renamed
    onto ``path`` when the block completes."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **open_kw) as f:
            yield f
        os.chmod(tmp, plain_file_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
