"""Plain numpy/scipy implementation of redress's own per-pose steps (speed baseline, oracle).

:class:`PaperReference` reads Zhong 2008 as written: nearest body *vertex*, its normal's side.
The foundation issue asks for more (closest points on the body *surface*, a sign that holds
in concave places: angle-weighted pseudo-normals), and :meth:`redress.Binding.dress` does
that. :class:`StepsReference` is the same pipeline with those steps, as a numpy user would
write them:

1. **Bind**: closest surface point per garment vertex (triangle + barycentric weights), the
   offset and the blended vertex normal there (``closest="surface"`` of the paper reference).
2. **Conform**: the same point and normal on the posed body, the minimal rotation between the
   normals applied to the offset.
3. **Position adjustment**: Provot's length resetting, vectorised Jacobi (as the paper
   reference).
4. **Recovery**: closest point on the posed body surface (candidates: the ``k`` triangles with
   the nearest centroids, scipy ``cKDTree`` built once per pose; twice as fast as the triangles
   around the nearest vertices at the same exactness), the side from the angle-weighted
   pseudo-normal of the closest feature (face, edge or vertex; Bærentzen & Aanæs 2005), and every
   vertex closer than ``clearance`` (or inside) put at the closest point plus ``clearance``
   along it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ._mesh import edge_neighbours, face_normals
from .closest import closest_point_near_centroids
from .paper import PaperReference

__all__ = ["StepsReference", "angle_weighted_normals", "feature_normals"]


def angle_weighted_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """Unit face normals ``(m, 3)`` and angle-weighted unit vertex normals ``(n, 3)``."""
    fn = face_normals(vertices, faces)
    t = vertices[faces]
    vn = np.zeros_like(vertices)
    for k in range(3):
        a = t[:, (k + 1) % 3] - t[:, k]
        b = t[:, (k + 2) % 3] - t[:, k]
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        w = np.arccos(np.clip(cos, -1.0, 1.0))
        for axis in range(3):
            vn[:, axis] += np.bincount(faces[:, k], fn[:, axis] * w, minlength=len(vertices))
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    return fn, vn


def feature_normals(tri: np.ndarray, bary: np.ndarray, faces: np.ndarray, face_n: np.ndarray,
                    vertex_n: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """The pseudo-normal ``(p, 3)`` of the feature each closest point ``(tri (p,), bary (p, 3))``
    lies on: the face's normal inside it, the mean of the two face normals on an edge (the
    face's own on a border, ``neighbours`` ``(m, 3)`` from :func:`edge_neighbours`), the
    angle-weighted vertex normal at a corner."""
    nonzero = bary > 0.0
    count = nonzero.sum(1)
    n = face_n[tri].copy()
    corner = count == 1
    n[corner] = vertex_n[faces[tri[corner], np.argmax(bary[corner], axis=1)]]
    edge = count == 2
    # The zero weight is the corner opposite the edge: edge k joins corners k and k + 1.
    k = (np.argmin(bary[edge], axis=1) + 1) % 3
    other = neighbours[tri[edge], k]
    en = n[edge] + np.where((other >= 0)[:, None], face_n[np.maximum(other, 0)], n[edge])
    n[edge] = en / np.linalg.norm(en, axis=1, keepdims=True)
    return n


class StepsReference(PaperReference):
    """redress's per-pose steps in plain numpy/scipy. Build with :meth:`bind`.

    ``k`` is the number of triangles (nearest centroids) each recovery's closest-point search
    tries; bind searches as :class:`PaperReference` with ``closest="surface"`` (the
    triangles around the 16 nearest vertices).
    """

    @classmethod
    def bind(cls, garment_vertices: np.ndarray, garment_faces: np.ndarray,
             body_rest_vertices: np.ndarray, body_faces: np.ndarray, closest: str = "surface",
             k: int = 16) -> StepsReference:
        """The rest-pose distance map on the body surface (see the module docstring)."""
        self = super().bind(garment_vertices, garment_faces, body_rest_vertices, body_faces,
                            "surface")
        self.k = k
        self.neighbours = edge_neighbours(self.body_faces)
        return self

    def _recover(self, x: np.ndarray, b: np.ndarray, normals: np.ndarray,
                 clearance: float) -> None:
        """Step 4 in place on ``x`` (n, 3), as the module docstring says."""
        if self._posed is None:
            tree = cKDTree(b[self.body_faces].mean(axis=1))
            self._posed = (tree, *angle_weighted_normals(b, self.body_faces))
        tree, face_n, vertex_n = self._posed
        d, tri, q, bary = closest_point_near_centroids(b, self.body_faces, x, self.k, tree)
        n = feature_normals(tri, bary, self.body_faces, face_n, vertex_n, self.neighbours)
        signed = np.where(np.einsum("ij,ij->i", n, x - q) < 0.0, -d, d)
        move = signed < clearance
        x[move] = q[move] + n[move] * clearance
