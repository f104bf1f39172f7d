"""Edge strain of a deformed mesh relative to its rest shape."""

from __future__ import annotations

import numpy as np

from redress.errors import InvalidMeshError, MeshMismatchError
from redress.report._mesh import unique_pairs

__all__ = ["edge_stretch", "edges", "stretch_summary", "vertex_stretch"]


def edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int

    Returns
    -------
    (e, 2) int64
        Each row sorted (``a < b``), rows in lexicographic order (deterministic).
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    half = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return unique_pairs(np.sort(half, axis=1))[0]


def edge_stretch(
    rest_vertices: np.ndarray, vertices: np.ndarray, edges: np.ndarray
) -> np.ndarray:
    """Signed stretch ``l / l0 - 1`` per edge (0.05 = 5 % longer than at rest).

    Parameters
    ----------
    rest_vertices, vertices : (n, 3) float64
        Rest and deformed positions, metres.
    edges : (e, 2) int
        Vertex pairs, e.g. from :func:`edges`.

    Raises
    ------
    InvalidMeshError
        An edge has zero rest length (stretch undefined).
    """
    rest = np.asarray(rest_vertices, dtype=np.float64)
    cur = np.asarray(vertices, dtype=np.float64)
    if rest.shape != cur.shape:
        raise MeshMismatchError(f"rest {rest.shape} and deformed {cur.shape} vertices differ")
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    l0 = np.linalg.norm(rest[e[:, 1]] - rest[e[:, 0]], axis=1)
    if (l0 <= 0).any():
        raise InvalidMeshError(f"{int((l0 <= 0).sum())} edges have zero rest length")
    return np.linalg.norm(cur[e[:, 1]] - cur[e[:, 0]], axis=1) / l0 - 1.0


def vertex_stretch(edge_values: np.ndarray, edges: np.ndarray, n_vertices: int) -> np.ndarray:
    """Per-vertex stretch: the signed value of largest magnitude over the incident edges.

    Keeping the sign (instead of the plain maximum) lets a vertex whose worst edge is
    compressed read negative, so the map shows compression as well as stretch. Ties in
    magnitude resolve to the positive value. Vertices with no edge read 0.

    Parameters
    ----------
    edge_values : (e,) float64
        Per-edge signed stretch from :func:`edge_stretch`.
    edges : (e, 2) int
    n_vertices : int

    Returns
    -------
    (n_vertices,) float64
    """
    s = np.asarray(edge_values, dtype=np.float64).ravel()
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if len(s) != len(e):
        raise MeshMismatchError(f"{len(s)} edge values for {len(e)} edges")
    vert = e.T.ravel()
    val = np.concatenate([s, s])
    order = np.lexsort((val, np.abs(val), vert))  # last per vertex = largest |s|, then +s
    vert, val = vert[order], val[order]
    last = np.r_[vert[1:] != vert[:-1], True] if len(vert) else np.zeros(0, bool)
    out = np.zeros(int(n_vertices))
    out[vert[last]] = val[last]
    return out


def stretch_summary(stretch: np.ndarray) -> dict[str, float]:
    """Median, 99th percentile and maximum of the positive part ``max(s, 0)``.

    Values are fractions (0.05 = 5 %); all zero for an empty input.
    """
    s = np.maximum(np.asarray(stretch, dtype=np.float64).ravel(), 0.0)
    if s.size == 0:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0}
    p50, p99 = np.percentile(s, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(s.max())}
