"""Coincident garment vertices merged for dressing, results spread back to every copy.

STL files store every triangle with its own three corners, and glTF (and many PLY
exports) split a vertex wherever its UV or normal changes (a seam). Dressed as given, such a
mesh is many loose pieces: nothing holds a seam shut, so it opens (an STL export of the
bundled sportsuit dressed on fight01 came apart by up to 40 mm while its report showed
almost no stretch). :class:`Weld` merges vertices at the same position, so the core
dresses the mesh the cloth is, and spreads every per-vertex result back to all copies, so
the caller keeps the file's own vertex order, count, faces and UVs. Copies may differ by
float rounding (an exporter's float32): vertices within :data:`TOLERANCE` count as one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TOLERANCE", "Weld", "exact_copies"]

#: Vertices closer than this share of the mesh's bounding-box diagonal are copies of one
#: (a millionth: 2 µm on a 2 m body, far above float32 rounding of seam copies and far under
#: any mesh edge; the shared MakeHuman garments have no two vertices within 1e-5 of it).
TOLERANCE = 1e-6

#: Mesh sizes (bounding-box diagonals) within which the merge is searched: outside, squared
#: distances at :data:`TOLERANCE` under- or overflow (a 1e-200-scaled mesh merged into one
#: point); such meshes are refused by the core's checks, which name them.
_SMALLEST_SIZE, _LARGEST_SIZE = 1e-100, 1e100


def exact_copies(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows ``(u, k)`` of ``v (n, k)`` (positions, UVs) and each row's among
    them ``(n,)`` (a lexsort: ``np.unique(axis=0)`` cost 140 ms at 110k vertices, this
    20 ms)."""
    order = np.lexsort(v.T[::-1])
    s = v[order]
    new = np.ones(len(v), dtype=bool)
    new[1:] = (s[1:] != s[:-1]).any(axis=1)
    if new.all():
        return v, np.arange(len(v))
    copy_of = np.empty(len(v), dtype=np.int64)
    copy_of[order] = np.cumsum(new) - 1
    return s[new], copy_of


@dataclass(frozen=True)
class Weld:
    """The merge of a mesh's coincident vertices.

    Attributes
    ----------
    first : (w,) int64
        For each merged vertex, its first copy in the mesh (the mesh's order kept).
    inverse : (n,) int64
        For each vertex of the mesh, its merged vertex.
    faces : (m, 3) int64
        The triangles over the merged vertices.
    """

    first: np.ndarray
    inverse: np.ndarray
    faces: np.ndarray

    @staticmethod
    def of(vertices: np.ndarray, faces: np.ndarray) -> Weld | None:
        """The merge of ``vertices (n, 3)`` that lie within :data:`TOLERANCE` of the mesh's
        size of each other without sharing an edge (seam copies never do; a triangle's own
        corners are left apart), ``None`` when there are none (the common case)."""
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(v) < 2 or not np.isfinite(v).all():
            return None  # (non-finite positions are refused, by name, where they are used)
        with np.errstate(over="ignore"):
            size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        if not _SMALLEST_SIZE <= size <= _LARGEST_SIZE:
            return None  # (distances would under- or overflow; the core names the mesh's size)
        # Exact copies first, as groups: a pair search over a mesh piled on one point
        # listed every pair (13,380 body vertices at the origin: 12 s).
        unique, copy_of = exact_copies(v)
        if len(f) and len(unique) < len(v):
            c = copy_of[f]
            if ((c[:, 0] == c[:, 1]) | (c[:, 1] == c[:, 2]) | (c[:, 0] == c[:, 2])).any():
                return None  # a triangle with two corners at one point: the core names it
        m = len(unique)
        if m == len(v) and not _may_have_near_pairs(unique, TOLERANCE * size):
            return None
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        pairs = cKDTree(unique).query_pairs(TOLERANCE * size, output_type="ndarray")
        if len(pairs) and len(f):
            e = np.sort(copy_of[f[:, [0, 1, 1, 2, 2, 0]]].reshape(-1, 2), axis=1)
            joined = np.isin(pairs[:, 0] * m + pairs[:, 1], e[:, 0] * m + e[:, 1])
            pairs = pairs[~joined]
        if len(pairs) == 0 and m == len(v):
            return None
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
        _, label = connected_components(graph, directed=False)
        label = label[copy_of]
        # Number the merged vertices in the order of their first copies.
        first_of = np.full(label.max() + 1, len(v))
        np.minimum.at(first_of, label, np.arange(len(v)))
        order = np.argsort(first_of, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        inverse = rank[label].astype(np.int64)
        return Weld(first=first_of[order].astype(np.int64), inverse=inverse, faces=inverse[f])

    def reduce(self, per_vertex: np.ndarray) -> np.ndarray:
        """Per-vertex values ``(n, ...)`` of the mesh at the merged vertices ``(w, ...)``
        (each merged vertex takes its first copy's)."""
        return np.ascontiguousarray(np.asarray(per_vertex)[self.first])

    def expand(self, per_merged: np.ndarray) -> np.ndarray:
        """Values ``(w, ...)`` at the merged vertices spread to every copy ``(n, ...)``."""
        return np.asarray(per_merged)[self.inverse]

    def connected_faces(self) -> np.ndarray:
        """The mesh's triangles ``(m, 3)`` over the first copies only: the same vertex
        numbering as the mesh, with the seams closed (for edges and dihedral angles)."""
        return self.first[self.faces]


def _may_have_near_pairs(points: np.ndarray, r: float) -> bool:
    """Whether two of ``points (m, 3)`` (all distinct) might lie within ``r`` of each
    other: ``False`` means surely not.

    Two points within ``r`` share a cell of at least one of the eight grids of cells of
    side ``2r`` shifted by 0 or ``r`` along each axis (along one axis, the segment between
    them holds at most one multiple of ``r``, the boundaries of one of the two grids). So
    a mesh whose points keep to their own cells in all eight needs no pair search: the
    common case, where importing ``scipy.spatial`` for it took 350 ms of every bind.
    """
    cell = 2.0 * r * (1.0 + 1e-6)
    base = (points - points.min(axis=0)) / cell
    dims = np.floor(base.max(axis=0)) + 2.0
    if float(np.prod(dims)) >= 2.0**62:
        return True  # cells beyond one int64 key: let the pair search decide
    stride = np.array([dims[1] * dims[2], dims[2], 1.0]).astype(np.int64)
    for shift in np.ndindex(2, 2, 2):
        keys = np.floor(base + 0.5 * np.asarray(shift)).astype(np.int64) @ stride
        keys.sort()
        if (keys[1:] == keys[:-1]).any():
            return True
    return False

