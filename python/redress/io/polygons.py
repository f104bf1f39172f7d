"""Polygon faces (quads, n-gons) and the triangle fans redress works on.

Files store faces of any size; redress dresses triangles. A polygon ``(c0, c1, …, ck)`` is
split into the fan ``(c0, cj, cj+1)``, ``j = 1 … k−1``, in file order, so that the
triangles and each polygon's size give back the polygon exactly: the writers keep a
quad garment's quads (OBJ and USD), and its UVs with them.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidMeshError

__all__ = ["collapsed_corners", "fan_offsets", "polygon_corners", "polygon_edges"]


def fan_offsets(sizes: np.ndarray) -> np.ndarray:
    """The fan triangulation of polygons of ``sizes`` ``(p,)`` (each at least 3).

    Returns ``(m, 3) int64``: for each triangle, the offsets of its corners in the
    polygons' concatenated corner list; ``m = Σ (sizes − 2)``, polygon after polygon.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    ntri = sizes - 2
    start = np.cumsum(sizes) - sizes
    poly = np.repeat(np.arange(len(sizes)), ntri)
    j = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
    a = start[poly]
    return np.stack([a, a + j, a + j + 1], axis=1)


def polygon_corners(triangles: np.ndarray, sizes: np.ndarray, what: str = "mesh") -> np.ndarray:
    """The corners ``(Σ sizes,)`` of the polygons whose fans (:func:`fan_offsets`) are
    ``triangles`` ``(m, 3)``, polygon after polygon: its first triangle's three corners,
    then each further triangle's last one.

    Works on any per-corner array of that shape (vertex or UV indices).

    Raises
    ------
    InvalidMeshError
        When ``sizes`` (each at least 3) do not add up to the ``m`` triangles.
    """
    t = np.asarray(triangles)
    sizes = np.asarray(sizes, dtype=np.int64)
    if t.ndim != 2 or t.shape[1] != 3:
        raise InvalidMeshError(f"{what}: triangles must be (m, 3), got {t.shape}")
    if sizes.ndim != 1 or (sizes < 3).any() or int((sizes - 2).sum()) != len(t):
        raise InvalidMeshError(f"{what}: polygon sizes ({len(sizes)} polygons) do not split "
                               f"into its {len(t)} triangles")
    first = np.cumsum(sizes - 2) - (sizes - 2)  # each polygon's first triangle
    out = np.empty(int(sizes.sum()), dtype=t.dtype)
    start = np.cumsum(sizes) - sizes
    for k in range(3):
        out[start + k] = t[first, k]
    # corners 3 … size−1 of a polygon: the last corners of its triangles 2 … size−2
    rest = np.ones(len(t), dtype=bool)
    rest[first] = False
    poly = np.repeat(np.arange(len(sizes)), sizes - 2)[rest]
    j = np.arange(len(t))[rest] - first[poly]  # 1 … size−3
    out[start[poly] + 2 + j] = t[rest, 2]
    return out


def collapsed_corners(corners: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Which corners ``(Σ sizes,) bool`` of polygons of more than three corners repeat the
    corner before them (cyclically): a triangle stored as a quad ``(a, b, c, c)``, as some
    exporters write them. Dropping them leaves the polygon the file means; a polygon left
    with fewer than three corners keeps them all (it is degenerate, and refused as such).

    Parameters
    ----------
    corners : (Σ sizes,) int
        Vertex index of each corner, polygon after polygon.
    sizes : (p,) int
    """
    c = np.asarray(corners)
    sizes = np.asarray(sizes, dtype=np.int64)
    poly = np.repeat(np.arange(len(sizes)), sizes)
    start = np.cumsum(sizes) - sizes
    local = np.arange(len(c)) - start[poly]
    prev = start[poly] + (local - 1) % sizes[poly]
    drop = (c == c[prev]) & (sizes[poly] > 3)
    left = sizes - np.bincount(poly, drop, len(sizes)).astype(np.int64)
    return drop & (left[poly] >= 3)


def polygon_edges(triangles: np.ndarray, sizes: np.ndarray, what: str = "mesh") -> np.ndarray:
    """The unique edges ``(e, 2) int64`` of the polygons whose fans are ``triangles``
    ``(m, 3)``: each polygon's sides, not the diagonals its fan adds (a quad garment's
    edges are its quads' sides). Rows sorted (``a < b``), in lexicographic order.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    corners = polygon_corners(triangles, sizes, what).astype(np.int64)
    start = np.cumsum(sizes) - sizes
    poly = np.repeat(np.arange(len(sizes)), sizes)
    nxt = start[poly] + (np.arange(len(corners)) - start[poly] + 1) % sizes[poly]
    pairs = np.sort(np.stack([corners, corners[nxt]], axis=1), axis=1)
    # One int64 key per row: np.unique(axis=0) sorts rows as opaque records (the female
    # body's 13,378 quads, 53.5k sides, 26.8k edges: 6-7 ms here, 50 ms that way).
    base = int(pairs.max()) + 1 if len(pairs) else 1
    key = np.unique(pairs[:, 0] * base + pairs[:, 1])
    return np.stack([key // base, key % base], axis=1)
