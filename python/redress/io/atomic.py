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

__all__ = ["FrameFileWriter", "atomic_dir", "atomic_write", "commit_temp", "temp_sibling"]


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


class FrameFileWriter:
    """Frames appended to a temporary file next to ``path``, put in place by :meth:`close`.

    The life cycle of the streamed point-cache writers (PC2, USD): ``_file`` (opened in
    ``mode``, UTF-8 text or binary) and ``_tmp`` are the temporary; a subclass writes
    frames, counts them in ``num_frames`` and defines :meth:`close`. Used as a context
    manager it closes on any exit, so an interrupted run (``KeyboardInterrupt`` included)
    leaves a valid file of the frames appended so far; if no frame was appended when an
    exception occurs, nothing is written.
    """

    def __init__(self, path: str | os.PathLike[str], mode: str) -> None:
        self.path = Path(path)
        self.num_frames = 0
        fd, self._tmp = temp_sibling(self.path)
        kwargs: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8", "newline": "\n"}
        self._file = os.fdopen(fd, mode, **kwargs)

    @property
    def closed(self) -> bool:
        """True once the file was committed or discarded."""
        return self._file.closed

    def close(self) -> None:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def abort(self) -> None:
        """Discard the temporary file; ``path`` is left untouched."""
        self._file.close()
        with contextlib.suppress(OSError):
            self._tmp.unlink()

    def __enter__(self) -> Any:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is not None and self.num_frames == 0:
            self.abort()
        else:
            self.close()

    def __del__(self) -> None:  # never leave a stray temporary behind
        if getattr(self, "_file", None) is not None and not self._file.closed:
            self.abort()
