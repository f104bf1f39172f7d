"""USD point caches: an animated garment as one ``Mesh`` prim with time-sampled points.

Written as USD ASCII (``.usda``; ``.usd`` holds the same text, which every USD reader
accepts) without any USD library: the layer's ``startTimeCode`` 0, ``endTimeCode``
``frames − 1``, ``timeCodesPerSecond`` the sequence's rate, ``upAxis`` Y and
``metersPerUnit`` the meshes' unit; the prim keeps the garment's triangles, its UVs as the
face-varying primvar ``st`` (OBJ ``vt`` kept as given), and a per-frame ``extent``.
Blender (File > Import > Universal Scene Description), Houdini, Maya, Omniverse and
``usdview`` play it. Frames stream to a temporary file, so memory does not grow with the
sequence; :meth:`UsdaWriter.close` writes the layer atomically, and a run stopped early
leaves a valid file of the frames written.

Reading (:func:`read_usd_frames`, body frames for ``redress sequence`` and ``batch``;
:func:`read_usd_mesh`, a garment or a body) needs Pixar's ``usd-core`` package (``pip
install usd-core``): USD's binary crate format has no reader here.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from pathlib import Path

import numpy as np

from ..errors import InvalidMeshError, InvalidOptionError, MeshFormatError, MeshMismatchError
from .atomic import FrameFileWriter, atomic_write
from .polygons import collapsed_corners, fan_offsets, polygon_corners

__all__ = ["USD_SUFFIXES", "UsdaWriter", "read_usd_frames", "read_usd_mesh", "usd_identifier",
           "write_usda"]

#: Suffixes read as USD layers (``.usda`` and ``.usd`` are also written).
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def usd_identifier(name: str) -> str:
    """``name`` as a valid USD prim name (letters, digits, ``_``; not starting with a digit)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", name) or "garment"
    return f"_{s}" if s[0].isdigit() else s


def _tuples(a: np.ndarray) -> str:
    """``(k, d)`` values as USD tuples ``[(x, y, z), ...]`` at float32 precision (``%.9g``
    reads back to the same float32)."""
    rows = a.astype(np.float32).astype(np.float64)
    fmt = "(" + ", ".join(["%.9g"] * rows.shape[1]) + ")"
    # One formatting call for the whole array: 3x faster than one per row (12 against
    # 36 ms for an 8.4k-vertex frame), the same text.
    return "[" + ", ".join([fmt] * len(rows)) % tuple(rows.ravel().tolist()) + "]"


def _ints(a: np.ndarray) -> str:
    return "[" + ", ".join(map(str, np.asarray(a, dtype=np.int64).ravel().tolist())) + "]"


class UsdaWriter(FrameFileWriter):
    """Append garment frames ``(n, 3)`` to a USD ASCII layer, one at a time.

    Parameters
    ----------
    path
        Output ``.usda`` / ``.usd`` file.
    faces : (m, 3) int
        Triangles (0-based vertex indices).
    fps
        Frames per second (``timeCodesPerSecond``); frame ``k`` is time code ``k``.
    meters_per_unit
        Metres per unit of the positions (the layer's ``metersPerUnit``).
    texcoords, face_texcoords : (k, 2) float, (m, 3) int, optional
        UVs and each triangle corner's index into them (written as ``primvars:st``).
    name
        Prim name (made a valid USD identifier).
    polygon_sizes : (p,) int, optional
        The faces are the fans of polygons of these sizes
        (:attr:`redress.io.mesh.MeshData.polygon_sizes`): the polygons are written.

    Frames go to a temporary file next to ``path``; :meth:`close` writes the layer
    atomically (nothing if no frame was appended), :meth:`abort` leaves ``path`` alone.
    """

    def __init__(self, path: str | os.PathLike[str], faces: np.ndarray, fps: float = 24.0,
                 meters_per_unit: float = 1.0, texcoords: np.ndarray | None = None,
                 face_texcoords: np.ndarray | None = None, name: str = "garment",
                 polygon_sizes: np.ndarray | None = None) -> None:
        self.path = Path(path)
        self.faces = np.asarray(faces, dtype=np.int64)
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise MeshMismatchError(f"{self.path}: faces must be (m, 3), got {self.faces.shape}")
        self.sizes = np.full(len(self.faces), 3, dtype=np.int64)
        self.corners = self.faces.ravel()
        if polygon_sizes is not None:
            self.sizes = np.asarray(polygon_sizes, dtype=np.int64)
            self.corners = polygon_corners(self.faces, self.sizes, str(self.path))
        if not (np.isfinite(fps) and fps > 0 and np.isfinite(meters_per_unit)
                and meters_per_unit > 0):
            raise InvalidOptionError(f"fps and meters_per_unit must be positive, got {fps}, "
                                     f"{meters_per_unit}")
        self.fps = float(fps)
        self.meters_per_unit = float(meters_per_unit)
        self.uv = None
        if texcoords is not None and face_texcoords is not None:
            uv = np.asarray(face_texcoords, dtype=np.int64)
            self.uv = (np.asarray(texcoords, dtype=np.float64),
                       uv.ravel() if polygon_sizes is None else
                       polygon_corners(uv, self.sizes, str(self.path)))
        self.name = usd_identifier(name)
        self.num_points: int | None = None
        self._extents: list[np.ndarray] = []
        super().__init__(path, "w")

    def append(self, frame: np.ndarray) -> None:
        """Append one frame of positions ``(n, 3)`` (float32 precision in the file)."""
        if self.closed:
            raise ValueError(f"UsdaWriter for {self.path} is closed")
        v = np.asarray(frame, dtype=np.float64)
        n = self.num_points if self.num_points is not None else len(v)
        if v.shape != (n, 3) or (self.faces.size and int(self.faces.max()) >= n):
            raise MeshMismatchError(f"{self.path}: frame {self.num_frames} has shape {v.shape}, "
                                    f"expected ({n}, 3) for the faces given")
        if not np.isfinite(v).all():
            raise InvalidMeshError(f"{self.path}: frame {self.num_frames} is not finite")
        v32 = v.astype(np.float32)
        self.num_points = n
        self._file.write(f"            {self.num_frames}: {_tuples(v32)},\n")
        self._extents.append(np.stack([v32.min(axis=0), v32.max(axis=0)]))
        self.num_frames += 1

    def _layer_head(self) -> str:
        last = max(self.num_frames - 1, 0)
        return (
            "#usda 1.0\n(\n"
            f'    defaultPrim = "{self.name}"\n'
            '    doc = "Written by redress: points sampled once per frame"\n'
            f"    endTimeCode = {last}\n"
            f"    metersPerUnit = {self.meters_per_unit:.17g}\n"
            "    startTimeCode = 0\n"
            f"    timeCodesPerSecond = {self.fps:.17g}\n"
            '    upAxis = "Y"\n)\n\n'
            f'def Mesh "{self.name}"\n{{\n'
            "    float3[] extent.timeSamples = {\n"
            + "".join(f"        {k}: {_tuples(e)},\n" for k, e in enumerate(self._extents))
            + "    }\n"
            f"    int[] faceVertexCounts = {_ints(self.sizes)}\n"
            f"    int[] faceVertexIndices = {_ints(self.corners)}\n"
            '    uniform token orientation = "rightHanded"\n'
            "    point3f[] points.timeSamples = {\n"
        )

    def _layer_tail(self) -> str:
        tail = "    }\n"
        if self.uv is not None:
            st, idx = self.uv
            tail += (f"    texCoord2f[] primvars:st = {_tuples(st)} (\n"
                     '        interpolation = "faceVarying"\n    )\n'
                     f"    int[] primvars:st:indices = {_ints(idx)}\n")
        return tail + '    uniform token subdivisionScheme = "none"\n}\n'

    def close(self) -> None:
        """Write the layer atomically (idempotent; nothing if no frame was appended)."""
        if self.closed:
            return
        try:
            self._file.close()
            if self.num_frames:
                with atomic_write(self.path, "w") as out, open(self._tmp, encoding="utf-8") as f:
                    out.write(self._layer_head())
                    shutil.copyfileobj(f, out)
                    out.write(self._layer_tail())
        finally:
            with contextlib.suppress(OSError):
                self._tmp.unlink()


def write_usda(path: str | os.PathLike[str], frames: np.ndarray, faces: np.ndarray,
               fps: float = 24.0, meters_per_unit: float = 1.0,
               texcoords: np.ndarray | None = None, face_texcoords: np.ndarray | None = None,
               name: str = "garment", polygon_sizes: np.ndarray | None = None) -> None:
    """Write ``frames`` ``(f, n, 3)`` (or one ``(n, 3)`` mesh) as a USD ASCII layer
    (``polygon_sizes``: as :class:`UsdaWriter`)."""
    a = np.asarray(frames, dtype=np.float64)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[0] == 0:
        raise MeshMismatchError(f"{path}: frames must be (f, n, 3) with f > 0, got {a.shape}")
    w = UsdaWriter(path, faces, fps, meters_per_unit, texcoords, face_texcoords, name,
                   polygon_sizes)
    try:
        for v in a:
            w.append(v)
    except BaseException:
        w.abort()
        raise
    w.close()


def _world(mesh, points, time) -> np.ndarray:
    """``points`` of ``mesh`` at ``time`` in world space ``(n, 3)`` float64 (the transforms
    of the prim and its parents applied, as a viewer shows them)."""
    from pxr import UsdGeom

    v = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    m = np.asarray(UsdGeom.Xformable(mesh.GetPrim()).ComputeLocalToWorldTransform(time))
    if not np.array_equal(m, np.eye(4)):  # row vectors: p' = [p 1] M
        v = v @ m[:3, :3] + m[3, :3]
    return v


def _open_stage(p: Path, skinned: bool):
    """The USD stage of ``p``; with ``skinned``, every UsdSkel-skinned mesh gets its skinning
    baked into time-sampled points first (in the session layer: the file is not touched)."""
    if not p.is_file():
        raise MeshFormatError(f"USD file not found: {p}")
    try:
        from pxr import Usd, UsdSkel
    except ImportError:
        raise MeshFormatError(f"{p}: reading USD needs Pixar's usd-core package "
                              "(pip install usd-core)") from None
    try:
        stage = Usd.Stage.Open(str(p))
    except Exception as exc:  # pxr raises Tf.ErrorException, a plain Exception subclass
        raise MeshFormatError(f"{p}: not a USD layer USD can open ({exc})".strip()) from None
    if skinned and any(q.IsA(UsdSkel.Root) for q in stage.Traverse()):
        stage.SetEditTarget(stage.GetSessionLayer())
        if not UsdSkel.BakeSkinning(stage.Traverse()):
            raise MeshFormatError(f"{p}: its UsdSkel skinning could not be evaluated")
    return stage


def _pick_mesh(stage, p: Path, n_points: int | None = None):
    """The mesh of ``stage`` with ``n_points`` points (the first such), else the one with
    the most points (the body of an avatar with eyes and teeth beside it)."""
    from pxr import Usd, UsdGeom

    meshes = []
    for q in stage.Traverse():
        if q.IsA(UsdGeom.Mesh):
            m = UsdGeom.Mesh(q)
            pts = m.GetPointsAttr().Get(Usd.TimeCode.EarliestTime())
            meshes.append((m, 0 if pts is None else len(pts)))
    if not meshes:
        raise MeshFormatError(f"{p}: no Mesh prim in the layer")
    if n_points is not None:
        for m, k in meshes:
            if k == n_points:
                return m
    return max(meshes, key=lambda mk: mk[1])[0]


def read_usd_frames(path: str | os.PathLike[str], n_points: int | None = None) -> np.ndarray:
    """Every time sample of a USD mesh's points ``(f, n, 3)``, float64, in world space and
    the layer's own unit (one frame if the points are not animated). A mesh skinned with
    UsdSkel (an animated avatar) is posed by its skeleton's animation at each time code.

    The mesh: the first with ``n_points`` points when given (the rest body's count), else
    the one with the most points.

    Raises
    ------
    MeshFormatError
        Without the ``usd-core`` package, for a file USD cannot open, without a mesh, or
        with a point count that changes over time.
    """
    return usd_frames(path, n_points)[0]


def usd_frames(path: str | os.PathLike[str],
               n_points: int | None = None) -> tuple[np.ndarray, float]:
    """:func:`read_usd_frames` and the layer's ``timeCodesPerSecond``, from one opening."""
    p = Path(path)
    stage = _open_stage(p, skinned=True)
    from pxr import Usd

    mesh = _pick_mesh(stage, p, n_points)
    attr = mesh.GetPointsAttr()
    times = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
    frames = [_world(mesh, attr.Get(t), t) for t in times]
    counts = {f.shape for f in frames}
    if len(counts) != 1 or frames[0].ndim != 2 or frames[0].shape[1] != 3:
        raise MeshFormatError(f"{p}: {mesh.GetPath()} points have shapes {sorted(counts)} "
                              "over its time samples (one (n, 3) shape expected)")
    return np.stack(frames), float(stage.GetTimeCodesPerSecond())


def read_usd_mesh(path: str | os.PathLike[str]):
    """The ``Mesh`` of a USD layer with the most points as a
    :class:`redress.io.mesh.MeshData`: its points in world space (the default value, else
    the first time sample; a skinned mesh in its bind pose), its polygons split into
    triangles (fans from each polygon's first corner, in order) and a ``st`` / ``uv``
    primvar as UVs.

    Raises
    ------
    MeshFormatError
        Without ``usd-core``, for a file USD cannot open, or without a usable mesh.
    """
    from .mesh import MeshData, validate_mesh

    p = Path(path)
    if not p.is_file():
        raise MeshFormatError(f"mesh file not found: {p}")
    stage = _open_stage(p, skinned=False)
    from pxr import Usd, UsdGeom

    mesh = _pick_mesh(stage, p)
    attr = mesh.GetPointsAttr()
    samples = attr.GetTimeSamples()
    points = attr.Get(Usd.TimeCode.Default() if not samples else samples[0])
    counts = mesh.GetFaceVertexCountsAttr().Get()
    indices = mesh.GetFaceVertexIndicesAttr().Get()
    if points is None or counts is None or indices is None:
        raise MeshFormatError(f"{p}: {mesh.GetPath()} has no points or faces")
    v = _world(mesh, points, Usd.TimeCode.Default() if not samples else samples[0])
    counts = np.asarray(counts, dtype=np.int64)
    corners = np.asarray(indices, dtype=np.int64)
    if (counts < 3).any() or counts.sum() != len(corners):
        raise MeshFormatError(f"{p}: {mesh.GetPath()} face counts do not match its "
                              f"{len(corners)} face vertex indices")
    # A polygon's corner that repeats the one before it is dropped (a triangle as a quad).
    keep = ~collapsed_corners(corners, counts)
    counts = counts - np.bincount(np.repeat(np.arange(len(counts)), counts), ~keep,
                                  len(counts)).astype(np.int64)
    n_stored = len(corners)
    corners = corners[keep]
    # Corner positions of each triangle of the fans, as offsets into `corners`.
    tri = fan_offsets(counts)
    faces = corners[tri]
    out = MeshData(v, faces, path=p,
                   polygon_sizes=counts if len(counts) and int(counts.max()) > 3 else None)
    api = UsdGeom.PrimvarsAPI(mesh)
    pv = next((api.GetPrimvar(n) for n in ("st", "uv") if api.HasPrimvar(n)), None)
    if pv is not None and pv.Get() is not None:
        st = np.asarray(pv.Get(), dtype=np.float64).reshape(-1, 2)
        idx = np.asarray(pv.GetIndices(), dtype=np.int64) if pv.IsIndexed() else None
        interp = pv.GetInterpolation()
        if interp == "faceVarying":
            per_corner = idx if idx is not None else np.arange(n_stored)
            if len(per_corner) == n_stored:
                out.texcoords, out.face_texcoords = st, per_corner[keep][tri]
        elif interp in ("vertex", "varying"):
            per_vertex = idx if idx is not None else np.arange(len(v))
            if len(per_vertex) == len(v):
                out.texcoords, out.face_texcoords = st, per_vertex[faces]
    validate_mesh(out.vertices, out.faces, str(p))
    return out
