"""Small mesh helpers shared by the reference implementations (plain numpy).

Conventions: ``vertices`` (n, 3) float64, ``faces`` (m, 3) int64, 0-based, counter-clockwise
seen from outside.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidMeshError


def as_vertices(vertices: np.ndarray, name: str = "vertices") -> np.ndarray:
    """Return ``vertices`` as a (n, 3) float64 array or raise :class:`InvalidMeshError`."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise InvalidMeshError(f"{name} must be a non-empty (n, 3) array, got shape {v.shape}")
    return v


def as_faces(faces: np.ndarray, n_vertices: int, name: str = "faces") -> np.ndarray:
    """Return ``faces`` as (m, 3) int64 indices into ``n_vertices`` or raise."""
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
        raise InvalidMeshError(f"{name} must be a non-empty (m, 3) integer array, got {f.shape}")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= n_vertices:
        raise InvalidMeshError(f"{name} index out of range [0, {n_vertices})")
    return f


def unique_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (e, 2) int64 of a triangle mesh, each row sorted (i < j)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def interior_edge_faces(faces: np.ndarray) -> np.ndarray:
    """(k, 2) face pairs sharing an edge, for edges used by exactly two faces."""
    m = len(faces)
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    fid = np.tile(np.arange(m), 3)
    key = e[:, 0] * (int(faces.max()) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, fid = key[order], fid[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, len(key)])
    two = starts[counts == 2]
    return np.stack([fid[two], fid[two + 1]], axis=1)


def edge_neighbours(faces: np.ndarray) -> np.ndarray:
    """(m, 3) int64: the face across edge k (corner k to corner k + 1) of each face, -1 where
    no other face has that edge the other way round (a border)."""
    m = len(faces)
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    n = int(faces.max()) + 1
    key = a * n + b
    order = np.argsort(key)
    pos = np.searchsorted(key[order], b * n + a)
    pos = np.minimum(pos, len(key) - 1)
    hit = key[order][pos] == b * n + a
    out = np.where(hit, order[pos] // 3, -1)
    return out.reshape(m, 3)


def face_normals(vertices: np.ndarray, faces: np.ndarray, unit: bool = True) -> np.ndarray:
    """Face normals (m, 3); unit length if ``unit`` (degenerate faces give NaN), else 2·area."""
    t = vertices[faces]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    if unit:
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / np.linalg.norm(n, axis=1, keepdims=True)
    return n


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (n, 3): normalised sum of incident face cross products.

    Vertices without a (non-degenerate) incident face get the zero vector.
    """
    fn = face_normals(vertices, faces, unit=False)
    n = np.zeros_like(vertices)
    for k in range(3):
        for axis in range(3):
            n[:, axis] += np.bincount(faces[:, k], fn[:, axis], minlength=len(vertices))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)
