"""Atomic file and folder writes: no partial output ever exists at the target path.

A write goes to a temporary sibling of the target (same folder, so the final
``os.replace`` is an atomic rename on the same file system), is flushed and
fsynced, and only then replaces the target. Any exception, ``KeyboardInterrupt``
included, removes the temporary and leaves the target untouched.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_dir", "atomic_write", "commit_temp", "temp_sibling"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temp_sibling(path: str | os.PathLike[str]) -> tuple[int, Path]:
    """Create a hidden temporary file next to ``path``; return ``(fd, temp_path)``.

    The parent folder is created if needed.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    return fd, Path(tmp)


def commit_temp(tmp: Path, path: str | os.PathLike[str]) -> None:
    """Give ``tmp`` ordinary permissions (0666 minus umask) and rename it onto ``path``."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)
    with contextlib.suppress(OSError):  # best effort: persist the rename itself
        dfd = os.open(Path(path).parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open ``path`` for writing atomically.

    Parameters
    ----------
    path
        Final file path. Its folder is created if missing.
    mode
        ``"wb"`` (default) or a text mode such as ``"w"`` (UTF-8, ``\\n`` newlines).

    Yields
    ------
    file object
        Writes go to a temporary file in the same folder; on normal exit it is
        fsynced and renamed onto ``path``; on any exception it is deleted.
    """
    if "w" not in mode:
        raise ValueError(f"atomic_write needs a write mode, got {mode!r}")
    fd, tmp = temp_sibling(path)
    kwargs: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8", "newline": "\n"}
    try:
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        commit_temp(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Build a folder atomically.

    Yields a temporary folder next to ``path``; fill it, and on normal exit it is
    renamed to ``path`` (an existing ``path`` is replaced as a whole). On any
    exception the temporary folder is removed and ``path`` is left as it was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp"))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".old"))
            os.replace(target, old / "x")
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
