"""Closest points on a triangle mesh, vectorised numpy.

* :func:`closest_point_on_triangles`: Ericson's closest point on a triangle ("Real-Time
  Collision Detection", 5.1.5), vectorised over many point/triangle pairs.
* :func:`closest_point_on_surface`: fast candidate search: the triangles incident to the ``k``
  nearest mesh vertices (scipy cKDTree) are tested exactly. Not guaranteed exact (a closer
  triangle may have no vertex among the ``k`` nearest), but in practice it matches the brute
  force on well-shaped meshes.
* :func:`closest_point_naive`: brute force over all triangles, chunked (tests, oracle).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ._mesh import as_faces, as_vertices

__all__ = ["closest_point_naive", "closest_point_near_centroids", "closest_point_on_surface",
           "closest_point_on_triangles"]


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


def closest_point_on_triangles(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of triangle (a, b, c) to p, for (k, 3) arrays of pairs.

    Returns
    -------
    closest : (k, 3) float64
    bary : (k, 3) float64, barycentric weights (u, v, w), ``closest = u a + v b + w c``.
    """
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2, d3, d4, d5, d6 = _dot(ab, ap), _dot(ac, ap), _dot(ab, bp), _dot(ac, bp), _dot(
        ab, cp
    ), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    bary = np.empty(p.shape[:-1] + (3,))
    with np.errstate(invalid="ignore", divide="ignore"):
        # interior first; the Voronoi regions below override it in reverse priority order,
        # so the first matching region of Ericson's sequential test wins.
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        bary[:] = np.stack([1 - v - w, v, w], -1)
        tw = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        bary[m] = np.stack([np.zeros_like(tw), 1 - tw, tw], -1)[m]
        tw = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        bary[m] = np.stack([1 - tw, np.zeros_like(tw), tw], -1)[m]
        m = (d6 >= 0) & (d5 <= d6)
        bary[m] = (0.0, 0.0, 1.0)
        tv = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        bary[m] = np.stack([1 - tv, tv, np.zeros_like(tv)], -1)[m]
        m = (d3 >= 0) & (d4 <= d3)
        bary[m] = (0.0, 1.0, 0.0)
        m = (d1 <= 0) & (d2 <= 0)
        bary[m] = (1.0, 0.0, 0.0)
    bad = ~np.isfinite(bary).all(-1)  # degenerate (zero-area) triangle: take the nearest vertex
    if bad.any():
        dv = np.stack([_dot(ap, ap), _dot(bp, bp), _dot(cp, cp)], -1)[bad]
        bary[bad] = np.eye(3)[np.argmin(dv, axis=-1)]
    closest = bary[..., :1] * a + bary[..., 1:2] * b + bary[..., 2:] * c
    return closest, bary


def _vertex_triangles(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR incidence vertex -> triangles: (ptr (n+1,), tri (3m,))."""
    flat = faces.ravel()
    order = np.argsort(flat, kind="stable")
    ptr = np.zeros(n_vertices + 1, dtype=np.int64)
    ptr[1:] = np.cumsum(np.bincount(flat, minlength=n_vertices))
    return ptr, order // 3


def closest_point_on_surface(
    vertices: np.ndarray,
    faces: np.ndarray,
    points: np.ndarray,
    k: int = 16,
    tree: cKDTree | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest surface point per query point, among triangles incident to the k nearest vertices.

    Parameters
    ----------
    vertices, faces : the mesh, (nv, 3) float64 and (m, 3) int64.
    points : (p, 3) float64 query points (finite).
    k : number of nearest mesh vertices whose incident triangles are candidates.
    tree : optional prebuilt ``cKDTree(vertices)``.

    Returns
    -------
    dist : (p,) distance; tri : (p,) int64 triangle index; closest : (p, 3); bary : (p, 3).
    """
    vertices = as_vertices(vertices)
    faces = as_faces(faces, len(vertices))
    points = as_vertices(points, "points")
    tree = cKDTree(vertices) if tree is None else tree
    k = min(k, len(vertices))
    _, nn = tree.query(points, k=k)
    nn = nn.reshape(len(points), k)
    ptr, inc = _vertex_triangles(faces, len(vertices))
    counts = (ptr[nn + 1] - ptr[nn]).ravel()
    total = int(counts.sum())
    pid = np.repeat(np.arange(len(points)), counts.reshape(len(points), k).sum(1))
    within = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    tri = inc[np.repeat(ptr[nn.ravel()], counts) + within]
    t = vertices[faces[tri]]
    cl, bary = closest_point_on_triangles(points[pid], t[:, 0], t[:, 1], t[:, 2])
    d2 = _dot(points[pid] - cl, points[pid] - cl)
    order = np.lexsort((d2, pid))
    first = order[np.r_[0, np.flatnonzero(np.diff(pid[order])) + 1]]
    if len(first) != len(points):
        raise ValueError("some query points have no candidate triangle (isolated vertices)")
    return np.sqrt(d2[first]), tri[first], cl[first], bary[first]


def closest_point_near_centroids(
    vertices: np.ndarray,
    faces: np.ndarray,
    points: np.ndarray,
    k: int = 16,
    tree: cKDTree | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest surface point per query point, among the ``k`` triangles whose centroids are
    nearest (scipy cKDTree). Not guaranteed exact (a large triangle's centroid can be far from
    its closest point); about twice as fast as :func:`closest_point_on_surface` at the same
    exactness on the shared bodies (measured in ``bench/peers/compare.py`` ``steps_k``).

    Parameters
    ----------
    vertices, faces : the mesh, (nv, 3) float64 and (m, 3) int64 (not validated: the caller's).
    points : (p, 3) float64 query points (finite).
    k : number of nearest triangle centroids whose triangles are candidates.
    tree : optional prebuilt ``cKDTree`` of the triangle centroids ``vertices[faces].mean(1)``.

    Returns
    -------
    dist : (p,) distance; tri : (p,) int64 triangle index; closest : (p, 3); bary : (p, 3).
    """
    t = vertices[faces]
    tree = cKDTree(t.mean(axis=1)) if tree is None else tree
    k = min(k, len(faces))
    _, nn = tree.query(points, k=k)
    nn = nn.reshape(len(points), k)
    c = t[nn.ravel()]
    q = np.repeat(points, k, axis=0)
    cl, bary = closest_point_on_triangles(q, c[:, 0], c[:, 1], c[:, 2])
    d2 = _dot(q - cl, q - cl).reshape(len(points), k)
    j = np.argmin(d2, axis=1)
    pick = np.arange(len(points)) * k + j
    return np.sqrt(d2[np.arange(len(points)), j]), nn[np.arange(len(points)), j], cl[pick], \
        bary[pick]


def closest_point_naive(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, pairs_per_chunk: int = 2**21
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact closest surface point by brute force over all triangles, chunked over points.

    Returns
    -------
    dist : (p,) float64; tri : (p,) int64; closest : (p, 3) float64.
    """
    vertices = as_vertices(vertices)
    faces = as_faces(faces, len(vertices))
    points = as_vertices(points, "points")
    t = vertices[faces]
    m = len(faces)
    step = max(1, pairs_per_chunk // m)
    dist = np.empty(len(points))
    tri = np.empty(len(points), dtype=np.int64)
    closest = np.empty_like(points)
    for s in range(0, len(points), step):
        p = points[s : s + step, None, :]
        cl, _ = closest_point_on_triangles(np.broadcast_to(p, (len(p), m, 3)), t[:, 0], t[:, 1],
                                           t[:, 2])
        d2 = _dot(p - cl, p - cl)
        j = np.argmin(d2, axis=1)
        r = np.arange(len(p))
        dist[s : s + step], tri[s : s + step] = np.sqrt(d2[r, j]), j
        closest[s : s + step] = cl[r, j]
    return dist, tri, closest
