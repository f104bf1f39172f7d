"""Coincident garment vertices merged for dressing, results spread back to every copy.

STL files store every triangle with its own three corners, and glTF (and many PLY
exports) split a vertex wherever its UV or normal changes (a seam). Dressed as given, such a
mesh is many loose pieces: nothing holds a seam shut, so it opens (an STL export of the
bundled sportsuit dressed on fight01 came apart by up to 40 mm while its report showed
almost no stretch). :class:`Weld` merges vertices at exactly the same position, so the core
dresses the mesh the cloth is, and spreads every per-vertex result back to all copies, so
the caller keeps the file's own vertex order, count, faces and UVs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Weld"]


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
        """The merge of ``vertices (n, 3)`` at exactly equal positions, ``None`` when no
        two vertices coincide (the common case: nothing to do)."""
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        if len(v) == 0:
            return None
        _, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
        if len(first) == len(v):
            return None
        # Number the merged vertices in the order of their first copies.
        order = np.argsort(first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        inverse = rank[inverse.reshape(-1)]
        return Weld(first=first[order].astype(np.int64), inverse=inverse.astype(np.int64),
                    faces=inverse[np.asarray(faces, dtype=np.int64)])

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
