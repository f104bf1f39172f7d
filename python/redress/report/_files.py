"""Atomic file writes for the report layer.

Uses ``redress.io.atomic.atomic_write`` when present; otherwise writes a temp file in
the target folder and renames it with ``os.replace`` (no partial file on error).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["write_bytes_atomic"]


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; create the folder if needed; return the path."""
    path = Path(path)
    try:
        from redress.io.atomic import atomic_write
    except ImportError:
        atomic_write = None
    if atomic_write is not None:
        with atomic_write(path, "wb") as fh:
            fh.write(data)
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
