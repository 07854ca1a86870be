"""Shared fixtures for the Python tool tests.

Environment (set by ctest, all optional when running pytest by hand):
TOF_SOURCE_DIR (the repository), TOF_SHARED_DIR (reference material, tests
that need it skip without it), TOF_BINARY (toftracer), TOF_EXRTOTIFF.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# Keep the source tree free of __pycache__ folders from importing scripts/.
sys.dont_write_bytecode = True

SOURCE_DIR = Path(os.environ.get("TOF_SOURCE_DIR") or Path(__file__).resolve().parents[2])
SCRIPTS = SOURCE_DIR / "scripts"
SHARED_DIR = Path(os.environ.get("TOF_SHARED_DIR") or SOURCE_DIR.parent / "shared")
CORNER_DIR = SHARED_DIR / "reference" / "corner"

# The source tree's package first (an installed toftracer may be another tree's).
for _p in (SCRIPTS, SOURCE_DIR / "python"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))
HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)


@pytest.fixture
def corner_dir() -> Path:
    """The original tool's corner example (skips when the reference is absent)."""
    if not (CORNER_DIR / "corner.txt").is_file():
        pytest.skip(f"reference material not found in {CORNER_DIR} (set TOF_SHARED_DIR)")
    return CORNER_DIR


@pytest.fixture
def corner_txt(corner_dir: Path) -> Path:
    return corner_dir / "corner.txt"


@pytest.fixture
def scripts_dir() -> Path:
    return SCRIPTS
