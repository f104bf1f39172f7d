"""Sequences of vertex positions: reading body frames and writing garment frames.

:func:`read_frames` opens posed-body sequences lazily (one frame in memory at a
time where the format allows); :func:`open_frame_sink` picks a writer for dressed
garment frames from the output path.
"""

from __future__ import annotations

import contextlib
import os
import re
import struct
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Self

import numpy as np

from ..errors import (
    InvalidMeshError,
    InvalidOptionError,
    MeshFormatError,
    MeshMismatchError,
)
from .atomic import atomic_write
from .glb import GlbMesh, write_glb
from .gltf_skin import SkinnedAnimation, gltf_has_skin
from .mesh import MESH_SUFFIXES, MeshData, check_same_triangles, read_mesh, write_mesh
from .pc2 import Pc2Writer, read_pc2
from .usd import USD_SUFFIXES, UsdaWriter, usd_frames
from .vertex_uv import seam_split

__all__ = [
    "FRAME_FOLDER_SUFFIXES",
    "FrameSequence",
    "FrameSink",
    "natural_key",
    "open_frame_sink",
    "read_frames",
]

#: Mesh suffixes picked up from a folder of numbered frames.
FRAME_FOLDER_SUFFIXES = (".obj", ".ply")


def natural_key(name: str) -> list[object]:
    """Sort key that orders embedded numbers numerically (``frame_2`` < ``frame_10``)."""
    return [(0, int(t), "") if t.isdigit() else (1, 0, t.lower())
            for t in re.split(r"(\d+)", name) if t]


class FrameSequence:
    """Lazily read frames of ``(n, 3)`` float64 positions.

    Supports ``len()``, integer indexing (negative too) and iteration; each access
    reads and checks one frame.

    Attributes
    ----------
    path : Path
    n_vertices : int
        Vertices per frame.
    """

    def __init__(self, path: Path, count: int, n_vertices: int,
                 get: Callable[[int], np.ndarray],
                 stream: Callable[[], Iterator[np.ndarray]] | None = None,
                 names: list[str] | None = None) -> None:
        self.path = path
        self.n_vertices = n_vertices
        #: The source's frame rate where the format records one (USD, glTF), else None.
        self.fps: float | None = None
        self._count = count
        self._get = get
        self._stream = stream
        self._names = names

    def __len__(self) -> int:
        return self._count

    @property
    def names(self) -> list[str]:
        """One name per frame: the file names of a folder, else ``frame_<i>``."""
        return list(self._names) if self._names else [f"frame_{i}" for i in range(self._count)]

    def _label(self, i: int) -> str:
        return f"{self.path}: frame {i}" + (f" ({self._names[i]})" if self._names else "")

    def _check(self, i: int, a: np.ndarray) -> np.ndarray:
        a = np.asarray(a)
        if a.shape != (self.n_vertices, 3):
            raise MeshMismatchError(
                f"{self._label(i)} has shape {a.shape}, expected ({self.n_vertices}, 3)")
        out = np.array(a, dtype=np.float64)  # always a private float64 copy
        bad = ~np.isfinite(out).all(axis=1)
        if bad.any():
            raise InvalidMeshError(f"{self._label(i)}: vertex {int(np.argmax(bad))} is not finite")
        return out

    def __getitem__(self, i: int) -> np.ndarray:
        i = int(i)
        if i < 0:
            i += self._count
        if not 0 <= i < self._count:
            raise IndexError(f"frame {i} out of range for {self._count} frames")
        return self._check(i, self._get(i))

    def __iter__(self) -> Iterator[np.ndarray]:
        if self._stream is not None:
            for i, a in enumerate(self._stream()):
                yield self._check(i, a)
        else:
            for i in range(self._count):
                yield self[i]

    def __repr__(self) -> str:
        return f"FrameSequence({str(self.path)!r}, frames={self._count}, n={self.n_vertices})"


def _check_count(path: Path, n: int, n_vertices: int | None, what: str = "frame 0") -> None:
    if n_vertices is not None and n != n_vertices:
        raise MeshMismatchError(f"{path}: {what} has {n} vertices, expected {n_vertices}")


def _from_array(path: Path, arr: np.ndarray, n_vertices: int | None) -> FrameSequence:
    if arr.ndim == 2:  # a single frame
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise MeshMismatchError(f"{path}: vertices have shape {arr.shape}, expected "
                                "(frames, n, 3)")
    _check_count(path, arr.shape[1], n_vertices)
    return FrameSequence(path, arr.shape[0], arr.shape[1], lambda i: arr[i])


def _npz_frames(path: Path, n_vertices: int | None, key: str = "vertices") -> FrameSequence:
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise MeshFormatError(f"cannot read {path}: {exc}") from None
    with zf:
        member = key + ".npy"
        if member not in zf.namelist():
            key = _only_positions(zf, path, key)
            member = key + ".npy"
        info = zf.getinfo(member)
        with zf.open(info) as f:
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            shape, fortran, dtype = read_header(f)
            header_len = f.tell()
        with open(path, "rb") as raw:  # local file header -> start of the member's bytes
            raw.seek(info.header_offset)
            local = raw.read(30)
        name_len, extra_len = struct.unpack("<HH", local[26:30])
        data_at = info.header_offset + 30 + name_len + extra_len + header_len
    shape = tuple(shape)
    if len(shape) == 2:
        shape = (1, *shape)
    if len(shape) != 3 or shape[2] != 3:
        raise MeshMismatchError(f"{path}: {key!r} has shape {shape}, expected (frames, n, 3)")
    _check_count(path, shape[1], n_vertices)
    if dtype.hasobject or fortran:
        return _from_array(path, np.load(path)[key], n_vertices)
    if info.compress_type == zipfile.ZIP_STORED:
        mm = np.memmap(path, dtype=dtype, mode="r", offset=data_at, shape=shape)
        return FrameSequence(path, shape[0], shape[1], lambda i: mm[i])
    # compressed: stream frames sequentially; random access loads the array once
    frame_bytes = shape[1] * 3 * dtype.itemsize
    cache: list[np.ndarray] = []

    def get(i: int) -> np.ndarray:
        if not cache:
            with np.load(path) as z:
                cache.append(z[key].reshape(shape))
        return cache[0][i]

    def stream() -> Iterator[np.ndarray]:
        with zipfile.ZipFile(path) as z, z.open(member) as f:
            f.seek(header_len)
            for _ in range(shape[0]):
                yield np.frombuffer(f.read(frame_bytes), dtype=dtype).reshape(shape[1], 3)

    return FrameSequence(path, shape[0], shape[1], get, stream)


def _npy_shape(zf: zipfile.ZipFile, member: str) -> tuple[int, ...] | None:
    """The shape in the header of the ``.npy`` member ``member`` (``None`` if unreadable)."""
    try:
        with zf.open(member) as f:
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            return tuple(read_header(f)[0])
    except (OSError, ValueError, zipfile.BadZipFile):
        return None


def _only_positions(zf: zipfile.ZipFile, path: Path, key: str) -> str:
    """Without a ``key`` array, the name of the one array shaped like positions
    (``(frames, n, 3)`` or one frame ``(n, 3)``); else an error naming the arrays there."""
    keys = [m[:-4] for m in zf.namelist() if m.endswith(".npy")]
    shapes = {k: _npy_shape(zf, k + ".npy") for k in keys}
    like = [k for k, sh in shapes.items()
            if sh is not None and len(sh) in (2, 3) and sh[-1] == 3]
    if len(like) == 1:
        return like[0]  # its vertex count is checked by the caller like the key's
    what = f"several arrays shaped (frames, n, 3): {like}" if like else f"it holds {keys}"
    raise MeshFormatError(f"{path}: no {key!r} array ({what}); store the frames as {key!r}")


def _mesh_frame(path: Path, faces: np.ndarray | None, n_vertices: int | None,
                what: str) -> np.ndarray:
    """The positions of one mesh frame, its triangles checked against ``faces`` (when its
    vertex count is the expected one: a wrong count is named by the count check)."""
    m = read_mesh(path)
    if faces is not None and n_vertices in (None, len(m.vertices)):
        check_same_triangles(m.faces, faces, what)
    return m.vertices


def _folder_frames(path: Path, n_vertices: int | None,
                   faces: np.ndarray | None) -> FrameSequence:
    files = sorted((p for p in path.iterdir() if p.suffix.lower() in FRAME_FOLDER_SUFFIXES
                    and not p.name.startswith(".")), key=lambda p: natural_key(p.name))
    if not files:
        raise MeshFormatError(f"{path}: folder holds no {'/'.join(FRAME_FOLDER_SUFFIXES)} frames")

    def frame(i: int) -> np.ndarray:
        return _mesh_frame(files[i], faces, n_vertices, f"frame {i} ({files[i]})")

    first = frame(0)
    _check_count(path, len(first), n_vertices, f"frame 0 ({files[0].name})")
    return FrameSequence(path, len(files), len(first),
                         lambda i: first if i == 0 else frame(i),
                         names=[p.name for p in files])


def read_frames(path: str | os.PathLike[str], n_vertices: int | None = None,
                faces: np.ndarray | None = None, animation: int | str = 0) -> FrameSequence:
    """Open a sequence of posed positions.

    Parameters
    ----------
    path
        ``.npz`` with key ``vertices`` (frames, n, 3), or without it the one array
        shaped ``(frames, n, 3)`` or ``(n, 3)`` (memory-mapped when stored
        uncompressed, streamed when compressed), ``.npy`` (frames, n, 3) (memory
        mapped), ``.pc2`` (memory mapped), a USD layer (``.usd``/``.usda``/``.usdc``/
        ``.usdz``: the time samples of the points of its mesh with ``n_vertices`` points,
        a UsdSkel avatar posed by its animation; read with Pixar's ``usd-core`` package),
        a skinned glTF avatar (``.glb``/``.gltf``: its skinned mesh posed by
        ``animation`` at its key times, or at 30 fps where the keys are sparse:
        :class:`redress.io.gltf_skin.SkinnedAnimation`; ``fps`` set to the rate),
        a folder of numbered ``.obj``/``.ply``
        files (natural numeric order: ``frame_2`` before ``frame_10``), or a single
        mesh file (one frame).
    n_vertices
        Expected vertices per frame (e.g. the rest body's count).
    faces : (m, 3) int, optional
        The rest body's triangles: a mesh frame (a folder's file, a single mesh) with the
        expected vertex count must have the same ones (see
        :func:`redress.io.mesh.check_same_triangles`).

    animation
        A glTF avatar's animation: its index or name (default the first).
    Returns
    -------
    FrameSequence
        ``len()``-able, indexable, iterable; yields (n, 3) float64.

    Raises
    ------
    MeshFormatError
        Missing or unreadable path, unknown format, neither a ``vertices`` key nor a
        single array shaped like positions, no frames.
    MeshMismatchError
        Wrong array shape, or a frame whose vertex count or triangles differ (frame named).
    InvalidMeshError
        A frame with non-finite positions (raised when that frame is read).
    """
    seq = _open_frames(Path(path), n_vertices, faces, animation)
    if len(seq) == 0:
        raise MeshFormatError(f"{path}: holds no frames")
    return seq


def _open_frames(p: Path, n_vertices: int | None, faces: np.ndarray | None,
                 animation: int | str = 0) -> FrameSequence:
    if p.is_dir():
        return _folder_frames(p, n_vertices, faces)
    if not p.is_file():
        raise MeshFormatError(f"frames not found: {p}")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        return _npz_frames(p, n_vertices)
    if suffix == ".npy":
        try:
            arr = np.load(p, mmap_mode="r")
        except (OSError, ValueError) as exc:
            raise MeshFormatError(f"cannot read {p}: {exc}") from None
        return _from_array(p, arr, n_vertices)
    if suffix == ".pc2":
        return _from_array(p, read_pc2(p, mmap=True), n_vertices)
    if suffix in USD_SUFFIXES:
        frames, fps = usd_frames(p, n_vertices)
        seq = _from_array(p, frames, n_vertices)
        seq.fps = fps
        return seq
    if suffix in (".glb", ".gltf") and gltf_has_skin(p):
        anim = SkinnedAnimation(p, n_vertices, animation)
        _check_count(p, anim.n_vertices, n_vertices)
        seq = FrameSequence(p, len(anim), anim.n_vertices, anim.frame)
        seq.fps = anim.fps
        return seq
    if suffix in MESH_SUFFIXES:
        return _from_array(p, _mesh_frame(p, faces, n_vertices, f"frames {p}"), n_vertices)
    raise MeshFormatError(f"unsupported frames format {suffix!r} for {p} "
                          "(use .npz, .npy, .pc2, .usd, a mesh file or a folder of meshes)")


# ----------------------------------------------------------------------------- sinks


class FrameSink:
    """Writes garment frames one at a time; subclasses pick the format.

    Use as a context manager: on normal exit, or on an exception /
    ``KeyboardInterrupt`` inside the ``with`` block, it closes and leaves a valid
    output of the frames appended so far (nothing is written if no frame was).

    Attributes
    ----------
    path : Path
    n_frames : int
        Frames appended so far.
    """

    def __init__(self, path: Path, faces: np.ndarray, template: MeshData | None,
                 fps: float) -> None:
        self.path = path
        self.faces = np.asarray(faces, dtype=np.int64)
        self.template = template
        self.fps = float(fps)
        self.n_frames = 0
        self.n_vertices = None if template is None else len(template.vertices)
        self.closed = False

    def append(self, vertices: np.ndarray) -> None:
        """Append one frame of garment positions, (n, 3)."""
        if self.closed:
            raise ValueError(f"frame sink for {self.path} is closed")
        v = np.asarray(vertices, dtype=np.float64)
        n = self.n_vertices if self.n_vertices is not None else len(v)
        if v.shape != (n, 3) or (self.faces.size and self.faces.max() >= n):
            raise MeshMismatchError(f"{self.path}: frame {self.n_frames} has shape {v.shape}, "
                                    f"expected ({n}, 3)")
        if not np.isfinite(v).all():
            raise InvalidMeshError(f"{self.path}: frame {self.n_frames} is not finite")
        self.n_vertices = n
        self._append(v)
        self.n_frames += 1

    def close(self) -> None:
        """Finish the output (idempotent)."""
        if not self.closed:
            self.closed = True
            if self.n_frames:
                self._commit()
            self._discard()

    def abort(self) -> None:
        """Stop without writing anything further."""
        self.closed = True
        self._discard()

    def _append(self, v: np.ndarray) -> None:
        raise NotImplementedError

    def _commit(self) -> None:
        pass

    def _discard(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        self.close()


class _CollectSink(FrameSink):
    """Keeps float32 frames in memory and writes them at close (npz / glb)."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.frames: list[np.ndarray] = []

    def _append(self, v: np.ndarray) -> None:
        self.frames.append(v.astype(np.float32))


class _NpzSink(_CollectSink):
    def _commit(self) -> None:
        frames = np.stack(self.frames)
        with atomic_write(self.path, "wb") as f:  # uncompressed: read_frames memory-maps it
            np.savez(f, vertices=frames, faces=self.faces,
                     t=(np.arange(len(frames)) / self.fps).astype(np.float32))


class _GlbSink(_CollectSink):
    def _commit(self) -> None:
        frames = np.stack(self.frames)
        t, faces, uv = self.template, self.faces, None
        if t is not None and t.has_uv and np.array_equal(self.faces, t.faces):
            # glTF keeps one UV per vertex: seam vertices get copies after the garment's own.
            split = seam_split(frames.shape[1], self.faces, t.texcoords, t.face_texcoords)
            frames, faces, uv = frames[:, split.source], split.faces, split.uv
        write_glb(self.path, [GlbMesh("garment", frames[0], faces, morph_frames=frames,
                                      frame_times=np.arange(len(frames)) / self.fps, uv=uv)])


class _Pc2Sink(FrameSink):
    writer: Pc2Writer | None = None

    def _append(self, v: np.ndarray) -> None:
        if self.writer is None:
            self.writer = Pc2Writer(self.path, len(v))
        self.writer.append(v)

    def _commit(self) -> None:
        if self.writer is not None:
            self.writer.close()

    def _discard(self) -> None:
        if self.writer is not None and not self.writer.closed:
            self.writer.abort()


class _UsdSink(FrameSink):
    """Time-sampled points of one USD mesh, streamed by :class:`UsdaWriter`."""

    def __init__(self, *args: object, meters_per_unit: float = 1.0) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        t = self.template
        uv = (t.texcoords, t.face_texcoords) if t is not None and t.has_uv else (None, None)
        same = t is not None and np.array_equal(self.faces, t.faces)
        self.writer = UsdaWriter(self.path, self.faces, self.fps, meters_per_unit, *uv,
                                 name=self.path.stem,
                                 polygon_sizes=t.polygon_sizes if same else None)

    def _append(self, v: np.ndarray) -> None:
        self.writer.append(v)

    def _commit(self) -> None:
        self.writer.close()

    def _discard(self) -> None:
        if not self.writer.closed:
            self.writer.abort()


class _FolderSink(FrameSink):
    """``frame_0000.obj``, ``frame_0001.obj``, ... each written atomically as it comes.

    :meth:`abort` removes the frames it wrote, and the folder if it made it: a sequence
    stopped by bad input leaves no partial output (a run stopped by Ctrl-C closes instead
    and keeps its frames)."""

    def __init__(self, *args: object, created: bool = False) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.created = created
        self.written: list[Path] = []

    def _append(self, v: np.ndarray) -> None:
        path = self.path / f"frame_{self.n_frames:04d}.obj"
        write_mesh(path, v, faces=None if self.template is not None else self.faces,
                   template=self.template)
        self.written.append(path)

    def abort(self) -> None:
        super().abort()
        for path in self.written:
            path.unlink(missing_ok=True)
        self.written.clear()
        if self.created:
            with contextlib.suppress(OSError):  # not empty: something else was put there
                self.path.rmdir()


def open_frame_sink(path: str | os.PathLike[str], faces: np.ndarray,
                    template: MeshData | None = None, fps: float = 24.0,
                    meters_per_unit: float = 1.0) -> FrameSink:
    """Open a writer for (frames, n, 3) garment positions, chosen by ``path``.

    Parameters
    ----------
    path
        ``.npz`` (keys ``vertices`` (f, n, 3) float32, ``faces``, ``t``), ``.pc2``
        (streamed with :class:`Pc2Writer`), ``.glb`` (morph-target animation at
        ``fps``), ``.usda`` / ``.usd`` (a USD mesh with time-sampled points at ``fps``,
        UVs from ``template``: :class:`redress.io.usd.UsdaWriter`), or a folder (no
        suffix, trailing ``/`` or an existing folder): numbered ``frame_0000.obj`` ...
        written with ``template`` so UVs survive.
    faces : (m, 3) int
        Garment triangles.
    template
        Rest garment whose vertex count, faces and UVs the output keeps.
    fps
        Frames per second (glb animation timing, npz ``t``, USD time codes).
    meters_per_unit
        Metres per unit of the positions (USD ``metersPerUnit``).

    Returns
    -------
    FrameSink
        Call ``append(vertices)`` per frame and ``close()`` (or use ``with``).
    """
    text = os.fspath(path)
    p = Path(text)
    if fps <= 0:
        raise InvalidOptionError(f"fps must be positive, got {fps}")
    if text.endswith(("/", os.sep)) or p.suffix == "" or p.is_dir():
        created = not p.exists()
        p.mkdir(parents=True, exist_ok=True)
        return _FolderSink(p, faces, template, fps, created=created)
    if p.suffix.lower() in (".usda", ".usd"):
        if not (np.isfinite(meters_per_unit) and meters_per_unit > 0):
            raise InvalidOptionError(f"meters_per_unit must be positive, got {meters_per_unit}")
        return _UsdSink(p, faces, template, fps, meters_per_unit=meters_per_unit)
    kinds = {".npz": _NpzSink, ".pc2": _Pc2Sink, ".glb": _GlbSink}
    cls = kinds.get(p.suffix.lower())
    if cls is None:
        raise InvalidOptionError(f"unsupported output format {p.suffix!r} for {p} "
                                 "(use .npz, .pc2, .glb, .usda or a folder)")
    return cls(p, faces, template, fps)
