"""Small mesh helpers shared by the report modules (face normals, edge-face adjacency)."""

from __future__ import annotations

import numpy as np

from redress.errors import InvalidMeshError

__all__ = ["as_mesh", "face_normals", "interior_edge_faces"]


def as_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert a mesh to ``(n, 3) float64`` vertices and ``(m, 3) int64`` faces.

    Raises
    ------
    InvalidMeshError
        Wrong shapes, non-finite coordinates or face indices out of range.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidMeshError(f"vertices must have shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InvalidMeshError(f"faces must have shape (m, 3), got {f.shape}")
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise InvalidMeshError(f"faces must hold integers, got dtype {f.dtype}")
    f = f.astype(np.int64, copy=False)
    if not np.isfinite(v).all():
        raise InvalidMeshError("vertices hold NaN or inf")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise InvalidMeshError(
            f"face indices must lie in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]"
        )
    return v, f


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (right-hand rule on the face winding) and a validity mask.

    Returns
    -------
    normals : (m, 3) float64
        Unit normals; rows of degenerate faces are zero.
    valid : (m,) bool
        False for degenerate (zero-area) faces: ``|cross| <= 1e-12 * (longest edge)^2``.
    """
    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    cross = np.cross(p1 - p0, p2 - p0)
    norm = np.linalg.norm(cross, axis=1)
    longest2 = np.max(
        [((p1 - p0) ** 2).sum(1), ((p2 - p1) ** 2).sum(1), ((p0 - p2) ** 2).sum(1)], axis=0
    )
    valid = norm > 1e-12 * longest2
    normals = np.zeros_like(cross)
    normals[valid] = cross[valid] / norm[valid, None]
    return normals, valid


def unique_pairs(
    pairs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.unique(pairs, axis=0, return_inverse=True, return_counts=True)`` for
    non-negative integer pairs ``(k, 2)``: the same rows in the same (lexicographic) order,
    through one int64 key per row. ``np.unique(axis=0)`` sorts rows as opaque records:
    121 ms for the 80,268 half edges of the female body, against a few ms here.

    Returns
    -------
    unique : (u, 2) int64
    inverse : (k,) int64
    counts : (u,) int64
    """
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    base = int(p.max()) + 1 if len(p) else 1
    if base > 3_000_000_000:  # base² would overflow an int64 key
        u, inv, cnt = np.unique(p, axis=0, return_inverse=True, return_counts=True)
        return u, inv.ravel(), cnt
    keys, inv, cnt = np.unique(p[:, 0] * base + p[:, 1], return_inverse=True,
                               return_counts=True)
    return np.stack([keys // base, keys % base], axis=1), inv.ravel(), cnt


def interior_edge_faces(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interior edges (shared by exactly two faces) and the two faces of each.

    Returns
    -------
    edges : (k, 2) int64
        Sorted vertex pairs, rows in lexicographic order.
    pair : (k, 2) int64
        The indices of the two faces sharing each edge.
    """
    m = len(faces)
    half = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    face_of = np.tile(np.arange(m, dtype=np.int64), 3)
    uniq, inverse, counts = unique_pairs(half)
    order = np.argsort(inverse, kind="stable")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    two = np.flatnonzero(counts == 2)
    pair = np.stack([face_of[order[start[two]]], face_of[order[start[two] + 1]]], axis=1)
    return uniq[two].astype(np.int64), pair
