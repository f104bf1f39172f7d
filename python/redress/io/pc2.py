"""Blender Mesh Cache point caches (``.pc2``).

Layout (little endian): 12-byte magic ``b"POINTCACHE2\\0"``, int32 version (1),
int32 num_points, float32 start_frame, float32 sample_rate, int32 num_samples,
then ``num_samples * num_points`` float32 ``xyz`` triples, frame after frame.
Load in Blender with a *Mesh Cache* modifier (format PC2) on a mesh with the same
vertex order.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InvalidMeshError, MeshFormatError, MeshMismatchError
from .atomic import FrameFileWriter, atomic_write, commit_temp

__all__ = ["PC2_MAGIC", "Pc2Header", "Pc2Writer", "read_pc2", "read_pc2_header", "write_pc2"]

PC2_MAGIC = b"POINTCACHE2\0"
_HEADER = struct.Struct("<12siiffi")  # 32 bytes
_COUNT_OFFSET = 28  # byte offset of num_samples


class Pc2Header(NamedTuple):
    """Header fields of a ``.pc2`` file."""

    num_points: int
    start: float
    sample_rate: float
    num_samples: int


def read_pc2_header(path: str | os.PathLike[str]) -> Pc2Header:
    """Read and check a ``.pc2`` header (magic, version, file size).

    Raises
    ------
    MeshFormatError
        Missing file, wrong magic/version, or a size that does not match the header.
    """
    p = Path(path)
    if not p.is_file():
        raise MeshFormatError(f"point cache not found: {p}")
    with open(p, "rb") as f:
        raw = f.read(_HEADER.size)
    if len(raw) < _HEADER.size:
        raise MeshFormatError(f"{p}: too short for a PC2 header ({len(raw)} bytes)")
    magic, version, n, start, rate, k = _HEADER.unpack(raw)
    if magic != PC2_MAGIC or version != 1:
        raise MeshFormatError(f"{p}: not a PC2 file (magic {magic!r}, version {version})")
    expected = _HEADER.size + 12 * n * k
    size = p.stat().st_size
    if n < 0 or k < 0 or size != expected:
        raise MeshFormatError(
            f"{p}: header says {k} frames of {n} points ({expected} bytes), file has {size}"
        )
    return Pc2Header(n, start, rate, k)


def read_pc2(path: str | os.PathLike[str], mmap: bool = False) -> np.ndarray:
    """Read all frames of a ``.pc2`` file.

    Returns
    -------
    (f, n, 3) float32
        Positions per frame (a read-only memory map when ``mmap`` is true).
    """
    h = read_pc2_header(path)
    shape = (h.num_samples, h.num_points, 3)
    if mmap and h.num_samples * h.num_points:
        return np.memmap(path, dtype="<f4", mode="r", offset=_HEADER.size, shape=shape)
    return np.fromfile(path, dtype="<f4", offset=_HEADER.size).reshape(shape).astype(np.float32)


def _frames_f4(frames: np.ndarray, n: int | None, first: int, where: object) -> np.ndarray:
    a = np.asarray(frames)
    if a.ndim != 3 or a.shape[2] != 3 or (n is not None and a.shape[1] != n):
        raise MeshMismatchError(
            f"{where}: frame {first} has shape {a.shape[1:] if a.ndim == 3 else a.shape}, "
            f"expected ({n if n is not None else 'n'}, 3)"
        )
    bad = ~np.isfinite(a).all(axis=(1, 2))
    if bad.any():
        raise InvalidMeshError(f"{where}: frame {first + int(np.argmax(bad))} is not finite")
    return np.ascontiguousarray(a, dtype="<f4")


def write_pc2(
    path: str | os.PathLike[str], frames: np.ndarray, start: float = 0.0, sample_rate: float = 1.0
) -> None:
    """Write ``frames`` (f, n, 3) to a ``.pc2`` file atomically (float32 positions)."""
    a = _frames_f4(frames, None, 0, path)
    with atomic_write(path, "wb") as f:
        f.write(_HEADER.pack(PC2_MAGIC, 1, a.shape[1], start, sample_rate, a.shape[0]))
        f.write(a.tobytes())


class Pc2Writer(FrameFileWriter):
    """Append frames to a ``.pc2`` file one at a time.

    Frames go to a temporary file next to ``path``; :meth:`close` patches the frame
    count into the header, fsyncs and renames it onto ``path``. Used as a context
    manager it closes on any exit, so an interrupted run (``KeyboardInterrupt``
    included) leaves a valid file of the frames appended so far; if no frame was
    appended when an exception occurs, nothing is written.

    Parameters
    ----------
    path
        Output file.
    num_points
        Vertices per frame; taken from the first frame when None.
    start, sample_rate
        Header fields (Blender: first frame and frames per sample).
    """

    def __init__(self, path: str | os.PathLike[str], num_points: int | None = None,
                 start: float = 0.0, sample_rate: float = 1.0) -> None:
        super().__init__(path, "wb")
        self.num_points = num_points
        self.start = float(start)
        self.sample_rate = float(sample_rate)
        self._file.write(_HEADER.pack(PC2_MAGIC, 1, num_points or 0, self.start,
                                      self.sample_rate, 0))

    def append(self, frame: np.ndarray) -> None:
        """Append one frame of positions, shape ``(num_points, 3)``."""
        if self.closed:
            raise ValueError(f"Pc2Writer for {self.path} is closed")
        a = _frames_f4(np.asarray(frame)[None], self.num_points, self.num_frames, self.path)
        if self.num_points is None:
            self.num_points = a.shape[1]
        self._file.write(a.tobytes())
        self.num_frames += 1

    def close(self) -> None:
        """Patch the header, fsync and move the file into place (idempotent)."""
        if self.closed:
            return
        try:
            self._file.seek(12 + 4)
            self._file.write(struct.pack("<i", self.num_points or 0))
            self._file.seek(_COUNT_OFFSET)
            self._file.write(struct.pack("<i", self.num_frames))
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            commit_temp(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
