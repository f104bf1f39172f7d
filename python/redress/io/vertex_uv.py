"""One UV per vertex, where a mesh's per-corner UVs allow it (glTF stores UVs per vertex)."""

from __future__ import annotations

import numpy as np

__all__ = ["per_vertex_uv"]


def per_vertex_uv(n_vertices: int, faces: np.ndarray, texcoords: np.ndarray | None,
                  face_texcoords: np.ndarray | None) -> np.ndarray | None:
    """The UV of each vertex ``(n, 2) float64`` when all corners of every vertex carry the
    same UV (an OBJ whose UV seams are split into separate vertices, as most are, or a
    mesh read from glTF or PLY); ``None`` when some vertex has two (a seam through a
    vertex: writing one UV per vertex would need new vertices, and the vertex order is
    kept), or without UVs. A vertex no face uses gets ``(0, 0)``.

    Parameters
    ----------
    n_vertices : int
    faces : (m, 3) int
    texcoords : (k, 2) float or None
    face_texcoords : (m, 3) int or None, each triangle corner's index into ``texcoords``.
    """
    if texcoords is None or face_texcoords is None:
        return None
    f = np.asarray(faces, dtype=np.int64).ravel()
    uv = np.asarray(texcoords, dtype=np.float64)[:, :2][np.asarray(face_texcoords).ravel()]
    out = np.zeros((n_vertices, 2))
    out[f] = uv  # some corner's UV per vertex; the check below says whether all agree
    if not np.array_equal(out[f], uv):
        return None
    return out
