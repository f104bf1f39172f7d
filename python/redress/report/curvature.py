"""Curvature map of a triangle mesh and the share of edges that fold into cusps.

The curvature of a vertex is the paper's discrete measure: the largest angle between
the normals of any two (non-degenerate) triangles sharing that vertex. Normals follow
the face winding, so a mesh with inconsistent winding reads 180 deg - angle at the seams.
"""

from __future__ import annotations

import numpy as np

from redress.errors import MeshMismatchError
from redress.report._mesh import as_mesh, face_normals, interior_edge_faces

__all__ = ["curvature_deg", "cusp_share", "normal_angle_deg"]

_PAIR_BUDGET = 4_000_000  # max vertex-pair entries evaluated at once (bounds memory)


def normal_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between unit vectors ``a`` and ``b`` (``(..., 3)``), via atan2.

    ``atan2(|a x b|, a . b)`` stays accurate near 0 and 180 deg where ``arccos`` does not.
    """
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.einsum("...k,...k->...", a, b)))


def curvature_deg(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex curvature: the largest angle between normals of two incident triangles.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions, metres.
    faces : (m, 3) int
        Triangles, 0-based.

    Returns
    -------
    (n,) float64
        Degrees in [0, 180]. 0 for a vertex with fewer than two non-degenerate triangles.
        Flat sheet: 0; triangulated cube corner: 90; regular tetrahedron vertex: 109.47.

    Notes
    -----
    Incident faces are gathered from a vertex-sorted incidence list, padded to the
    largest valence, and all pairs are evaluated at once with a mask (in vertex chunks
    so memory stays bounded on meshes with a few high-valence poles).
    """
    v, f = as_mesh(vertices, faces)
    n = len(v)
    out = np.zeros(n)
    normals, valid = face_normals(v, f)
    f_ids = np.flatnonzero(valid)
    if len(f_ids) < 2:
        return out
    corner_vertex = f[f_ids].ravel()
    corner_face = np.repeat(f_ids, 3)
    order = np.argsort(corner_vertex, kind="stable")
    corner_vertex, corner_face = corner_vertex[order], corner_face[order]
    counts = np.bincount(corner_vertex, minlength=n)
    k = int(counts.max())
    if k < 2:
        return out
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(corner_vertex)) - start[corner_vertex]
    padded = np.full((n, k), -1, dtype=np.int64)
    padded[corner_vertex, slot] = corner_face
    ii, jj = np.triu_indices(k, 1)
    chunk = max(1, _PAIR_BUDGET // len(ii))
    for lo in range(0, n, chunk):
        block = padded[lo : lo + chunk]
        a, b = block[:, ii], block[:, jj]
        angle = normal_angle_deg(normals[a], normals[b])
        angle[(a < 0) | (b < 0)] = 0.0
        out[lo : lo + chunk] = angle.max(axis=1)
    return out


def cusp_share(
    rest_vertices: np.ndarray,
    posed_vertices: np.ndarray,
    faces: np.ndarray,
    threshold_deg: float = 45.0,
) -> float:
    """Share of interior edges whose dihedral angle grew by more than ``threshold_deg``.

    Parameters
    ----------
    rest_vertices, posed_vertices : (n, 3) float64
        The garment at rest and posed (same topology), metres.
    faces : (m, 3) int
        Triangles, 0-based.
    threshold_deg : float
        Growth of the angle between the two face normals (degrees) that counts as a cusp.

    Returns
    -------
    float
        Fraction in [0, 1] of the interior edges (edges with exactly two triangles, both
        non-degenerate at rest and posed). 0.0 when there is no such edge.
    """
    rest, f = as_mesh(rest_vertices, faces)
    posed, _ = as_mesh(posed_vertices, faces)
    if rest.shape != posed.shape:
        raise MeshMismatchError(
            f"rest and posed garments differ in vertex count: {len(rest)} vs {len(posed)}"
        )
    _, pair = interior_edge_faces(f)
    n_rest, ok_rest = face_normals(rest, f)
    n_posed, ok_posed = face_normals(posed, f)
    keep = (ok_rest & ok_posed)[pair].all(axis=1)
    pair = pair[keep]
    if len(pair) == 0:
        return 0.0
    grow = normal_angle_deg(n_posed[pair[:, 0]], n_posed[pair[:, 1]]) - normal_angle_deg(
        n_rest[pair[:, 0]], n_rest[pair[:, 1]]
    )
    return float(np.mean(grow > threshold_deg))
