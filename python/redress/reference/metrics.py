"""Numpy oracles for the dressing quality figures.

* :func:`winding_number`: generalized winding number (Jacobson et al. 2013), exact sum of
  solid angles (Van Oosterom & Strackee 1983), chunked over points.
* :func:`segments_cross_mesh`: segment/triangle intersection (Möller & Trumbore 1997) with
  exact candidate pruning (cKDTree over triangle centroids).
* :func:`closest_point_naive`: brute-force closest surface point.
* :func:`self_contact_zone`, :func:`quality_figures`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import MeshMismatchError
from ._mesh import (
    as_faces,
    as_vertices,
    face_normals,
    interior_edge_faces,
    unique_edges,
)
from .closest import closest_point_naive, closest_point_on_surface

__all__ = [
    "closest_point_naive",
    "quality_figures",
    "segments_cross_mesh",
    "self_contact_zone",
    "winding_number",
]


def winding_number(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, pairs_per_chunk: int = 2**18
) -> np.ndarray:
    """Generalized winding number (p,) of each point w.r.t. the triangle mesh.

    ``w = Σ_f Ω_f / 4π`` with ``tan(Ω/2) = det[a b c] / (|a||b||c| + (a·b)|c| + (b·c)|a| +
    (c·a)|b|)``, a, b, c the triangle corners relative to the point. 1 inside and 0 outside a
    closed outward-oriented mesh; inside means ``w > 0.5``. ``pairs_per_chunk`` point/triangle
    pairs are processed at once, as separate x/y/z arrays (about 250 bytes a pair live, so the
    default stays near 64 MB and in cache-friendly blocks). Non-finite points give NaN.
    """
    vertices = as_vertices(vertices)
    faces = as_faces(faces, len(vertices))
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    t = vertices[faces]
    corner = [np.ascontiguousarray(t[:, i, j])[None, :] for i in range(3) for j in range(3)]
    step = max(1, pairs_per_chunk // len(faces))
    w = np.empty(len(points))
    for s in range(0, len(points), step):
        p = points[s : s + step]
        ax, ay, az, bx, by, bz, cx, cy, cz = (
            corner[3 * i + j] - p[:, j, None] for i in range(3) for j in range(3)
        )
        la = np.sqrt(ax * ax + ay * ay + az * az)
        lb = np.sqrt(bx * bx + by * by + bz * bz)
        lc = np.sqrt(cx * cx + cy * cy + cz * cz)
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
               + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
        w[s : s + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return w


def _segment_triangle_hits(a, b, v0, v1, v2) -> np.ndarray:
    """Möller–Trumbore for pairs: segment a→b (closed, t in [0, 1]) meets triangle (k,) bool."""
    d = b - a
    e1, e2 = v1 - v0, v2 - v0
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = det != 0  # exactly parallel / coplanar segments are not counted
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    tv = a - v0
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def segments_cross_mesh(
    vertices: np.ndarray, faces: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Whether each segment a→b (k, 3) intersects any triangle of the mesh; (k,) bool.

    Candidates: triangles whose centroid lies within ``|b - a| / 2 + r`` of the segment midpoint,
    r the largest centroid-to-corner distance of any triangle. Any intersection point X is within
    ``|b - a| / 2`` of the midpoint and within r of its triangle's centroid (convexity), so
    the pruning never loses a hit: the result equals the brute force. Segments touching a
    triangle (t = 0 or 1, on an edge) count as crossing; exactly coplanar ones do not.
    """
    vertices = as_vertices(vertices)
    faces = as_faces(faces, len(vertices))
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    if a.shape != b.shape:
        raise MeshMismatchError(f"a and b differ in shape: {a.shape} vs {b.shape}")
    out = np.zeros(len(a), dtype=bool)
    fin = np.flatnonzero(np.isfinite(a).all(1) & np.isfinite(b).all(1))
    if len(fin) == 0:
        return out
    t = vertices[faces]
    cen = t.mean(axis=1)
    radius = np.sqrt(np.einsum("ijk,ijk->ij", t - cen[:, None], t - cen[:, None]).max())
    mid = 0.5 * (a[fin] + b[fin])
    half = 0.5 * np.linalg.norm(b[fin] - a[fin], axis=1)
    cand = cKDTree(cen).query_ball_point(mid, half + radius * (1 + 1e-9) + 1e-12)
    counts = np.fromiter((len(c) for c in cand), dtype=np.int64, count=len(cand))
    if counts.sum() == 0:
        return out
    seg = np.repeat(np.arange(len(fin)), counts)
    tri = np.concatenate([np.asarray(c, dtype=np.int64) for c in cand if len(c)])
    af, bf = a[fin], b[fin]
    hit = _segment_triangle_hits(af[seg], bf[seg], t[tri, 0], t[tri, 1], t[tri, 2])
    out[fin] = np.bincount(seg[hit], minlength=len(fin)) > 0
    return out


def self_contact_zone(
    body_faces: np.ndarray, selfcontact_mask: np.ndarray, closest_tri: np.ndarray
) -> np.ndarray:
    """(n,) bool: garment vertices whose closest body triangle has a masked (nb,) vertex."""
    mask = np.asarray(selfcontact_mask, dtype=bool)
    return mask[np.asarray(body_faces)[np.asarray(closest_tri)]].any(axis=1)


def _dihedral(vertices: np.ndarray, faces: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Angle (degrees) between the normals of each face pair; 0 for a flat pair."""
    fn = face_normals(vertices, faces)
    c = np.einsum("ij,ij->i", fn[pairs[:, 0]], fn[pairs[:, 1]])
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def quality_figures(
    garment_rest_vertices: np.ndarray,
    garment_faces: np.ndarray,
    garment_vertices: np.ndarray,
    body_vertices: np.ndarray,
    body_faces: np.ndarray,
    selfcontact_mask: np.ndarray | None = None,
) -> dict:
    """Quality figures of a dressed garment on a (posed) body.

    Parameters
    ----------
    garment_rest_vertices : (n, 3) the garment as fitted at rest (reference lengths, angles).
    garment_faces : (m, 3); garment_vertices : (n, 3) the dressed garment.
    body_vertices, body_faces : the body it is dressed on.
    selfcontact_mask : optional (nb,) bool of body self-contact vertices. A garment vertex is
        in the zone when its closest body triangle touches a masked vertex; an edge is outside
        the zone when neither end point is in it.

    Returns
    -------
    dict with ``inside`` (garment vertices with winding number > 0.5, outside the zone),
    ``inside_total`` (all of them), ``in_zone`` (vertices in the zone), ``crossing_edges``
    (unique garment edges crossing the body surface, outside the zone), ``crossing_edge_share``
    (that count / number of unique edges), ``stretch_p99``, ``stretch_max`` (stretch =
    ``max(l / l0 - 1, 0)`` over unique edges), ``nan`` (vertices with a non-finite coordinate),
    ``cusp_share`` (share of interior edges whose dihedral angle grew by more than 45° over
    rest), ``n_vertices``, ``n_edges``.
    """
    g0 = as_vertices(garment_rest_vertices, "garment_rest_vertices")
    g = np.asarray(garment_vertices, dtype=np.float64)
    if g.shape != g0.shape:
        raise MeshMismatchError(f"garment has shape {g.shape}, rest garment {g0.shape}")
    gf = as_faces(garment_faces, len(g0), "garment_faces")
    bv = as_vertices(body_vertices, "body_vertices")
    bf = as_faces(body_faces, len(bv), "body_faces")
    finite = np.isfinite(g).all(axis=1)
    zone = np.zeros(len(g), dtype=bool)
    if selfcontact_mask is not None:
        mask = np.asarray(selfcontact_mask, dtype=bool)
        if mask.shape != (len(bv),):
            raise MeshMismatchError(f"selfcontact_mask has shape {mask.shape}, need ({len(bv)},)")
        if finite.any():
            _, tri, _, _ = closest_point_on_surface(bv, bf, g[finite])
            zone[finite] = self_contact_zone(bf, mask, tri)
    inside = np.zeros(len(g), dtype=bool)
    inside[finite] = winding_number(bv, bf, g[finite]) > 0.5
    edges = unique_edges(gf)
    out_zone = ~zone[edges[:, 0]] & ~zone[edges[:, 1]]
    cross = segments_cross_mesh(bv, bf, g[edges[:, 0]], g[edges[:, 1]]) & out_zone
    l0 = np.linalg.norm(g0[edges[:, 1]] - g0[edges[:, 0]], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        stretch = np.maximum(np.linalg.norm(g[edges[:, 1]] - g[edges[:, 0]], axis=1) / l0 - 1, 0)
    pairs = interior_edge_faces(gf)
    with np.errstate(invalid="ignore"):
        grown = _dihedral(g, gf, pairs) - _dihedral(g0, gf, pairs) > 45.0
    ok = np.isfinite(stretch)
    return {
        "inside": int((inside & ~zone).sum()),
        "inside_total": int(inside.sum()),
        "in_zone": int(zone.sum()),
        "crossing_edges": int(cross.sum()),
        "crossing_edge_share": float(cross.sum() / len(edges)),
        "stretch_p99": float(np.percentile(stretch[ok], 99)) if ok.any() else float("nan"),
        "stretch_max": float(stretch[ok].max()) if ok.any() else float("nan"),
        "nan": int((~finite).sum()),
        "cusp_share": float(grown.sum() / max(len(pairs), 1)),
        "n_vertices": len(g),
        "n_edges": len(edges),
    }
