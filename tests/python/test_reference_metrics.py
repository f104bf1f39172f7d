"""Oracles in redress.reference.metrics / closest against analytic and brute-force answers."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from redress.reference import (
    closest_point_naive,
    closest_point_on_surface,
    quality_figures,
    segments_cross_mesh,
    self_contact_zone,
    winding_number,
)


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=2, radius=1.0)


def test_winding_number_inside_outside(sphere):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    inner = d * rng.uniform(0.0, 0.9, (200, 1))
    outer = d * rng.uniform(1.1, 5.0, (200, 1))
    w = winding_number(sphere.vertices, sphere.faces, np.vstack([inner, outer]), 1000)
    np.testing.assert_allclose(w[:200], 1.0, atol=1e-9)
    np.testing.assert_allclose(w[200:], 0.0, atol=1e-9)


def _box_and_ball():
    box = trimesh.creation.box(extents=(1.0, 2.0, 0.5))
    ball = trimesh.creation.icosphere(1, 0.4).apply_translation((1.5, 0, 0))
    return trimesh.util.concatenate([box, ball])


def test_winding_number_box_and_ball():
    """Analytic answer on two disjoint closed meshes (box exact; the polyhedral ball is only
    trusted away from its facets, r < 0.3 or r > 0.4)."""
    rng = np.random.default_rng(1)
    mesh = _box_and_ball()
    pts = rng.uniform(-1.5, 2.5, (2000, 3))
    r = np.linalg.norm(pts - (1.5, 0, 0), axis=1)
    pts = pts[(r < 0.3) | (r > 0.4)]
    r = np.linalg.norm(pts - (1.5, 0, 0), axis=1)
    in_box = (np.abs(pts) <= (0.5, 1.0, 0.25)).all(axis=1)
    w = winding_number(mesh.vertices, mesh.faces, pts, 3000)
    np.testing.assert_allclose(w, in_box | (r < 0.3), atol=1e-9)


def test_winding_number_matches_trimesh_contains():
    pytest.importorskip("rtree", reason="trimesh.contains needs rtree")
    rng = np.random.default_rng(1)
    mesh = _box_and_ball()
    pts = rng.uniform(-1.5, 2.5, (500, 3))
    inside = winding_number(mesh.vertices, mesh.faces, pts) > 0.5
    np.testing.assert_array_equal(inside, mesh.contains(pts))


def _orient(p, q, r, s):
    return np.dot(np.cross(q - p, r - p), s - p)


def _brute_cross(v, f, a, b):
    """Independent scalar test: end points on opposite sides of the plane, and the line
    through a, b passes inside the three edges (signed volumes)."""
    out = np.zeros(len(a), dtype=bool)
    for i in range(len(a)):
        for t in f:
            p0, p1, p2 = v[t]
            sa, sb = _orient(p0, p1, p2, a[i]), _orient(p0, p1, p2, b[i])
            if sa * sb > 0:
                continue
            e = [_orient(a[i], b[i], p0, p1), _orient(a[i], b[i], p1, p2),
                 _orient(a[i], b[i], p2, p0)]
            if all(x >= 0 for x in e) or all(x <= 0 for x in e):
                out[i] = True
                break
    return out


def test_segments_cross_matches_brute_force():
    rng = np.random.default_rng(2)
    v = rng.uniform(-1, 1, (60, 3))
    f = rng.integers(0, 60, (40, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    a = rng.uniform(-1.2, 1.2, (300, 3))
    b = a + rng.normal(scale=0.3, size=(300, 3))
    got = segments_cross_mesh(v, f, a, b)
    want = _brute_cross(v, f, a, b)
    assert want.sum() > 10
    np.testing.assert_array_equal(got, want)


def _brute_closest(v, f, p):
    """Independent scalar closest point: the plane projection when it falls inside the
    triangle, else the best of the three edge-segment projections."""
    best = (np.inf, None)
    for t in f:
        a, b, c = v[t]
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n)
        x = p - np.dot(p - a, n) * n
        cands = []
        if all(np.dot(np.cross(q - o, x - o), n) >= 0 for o, q in ((a, b), (b, c), (c, a))):
            cands.append(x)
        for o, q in ((a, b), (b, c), (c, a)):
            s = np.clip(np.dot(p - o, q - o) / np.dot(q - o, q - o), 0, 1)
            cands.append(o + s * (q - o))
        for y in cands:
            d = np.linalg.norm(p - y)
            if d < best[0]:
                best = (d, y)
    return best


def test_closest_point_naive_and_candidates(sphere):
    rng = np.random.default_rng(3)
    v = sphere.vertices * rng.uniform(0.9, 1.1, (len(sphere.vertices), 1))
    f = sphere.faces
    pts = rng.normal(size=(40, 3)) * rng.uniform(0.5, 1.5, (40, 1))
    dist, _, cl = closest_point_naive(v, f, pts, pairs_per_chunk=5000)
    for i, p in enumerate(pts):
        d, y = _brute_closest(v, f, p)
        assert abs(dist[i] - d) < 1e-12
        np.testing.assert_allclose(cl[i], y, atol=1e-9)
    d2, tri2, cl2, bary = closest_point_on_surface(v, f, pts, k=16)
    np.testing.assert_allclose(d2, dist, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ijk->ik", bary, v[f[tri2]]), cl2, atol=1e-12)


def test_self_contact_zone():
    faces = np.array([[0, 1, 2], [2, 3, 4], [5, 6, 7]])
    mask = np.zeros(8, dtype=bool)
    mask[3] = True
    np.testing.assert_array_equal(self_contact_zone(faces, mask, np.array([0, 1, 2, 1])),
                                  [False, True, False, True])


def test_quality_figures_sphere_in_sphere():
    body = trimesh.creation.icosphere(3, 1.0)
    garment = trimesh.creation.icosphere(2, 1.05)
    g = garment.vertices.copy()
    q = quality_figures(g, garment.faces, g, body.vertices, body.faces)
    assert q["inside_total"] == q["inside"] == q["crossing_edges"] == q["nan"] == 0
    assert q["stretch_max"] == 0 and q["cusp_share"] == 0
    # shrink the top cap (y > 0.8 on the unit garment) inside the body
    moved = g.copy()
    cap = moved[:, 1] > 0.8 * 1.05
    moved[cap] *= 0.9
    ring = cap[garment.edges_unique].sum(1) == 1  # edges joining cap and rest cross the body
    q = quality_figures(g, garment.faces, moved, body.vertices, body.faces)
    assert q["inside_total"] == q["inside"] == cap.sum()
    assert q["crossing_edges"] == ring.sum()
    assert np.isclose(q["crossing_edge_share"], ring.sum() / len(garment.edges_unique))
    assert q["stretch_max"] > 0
    # masking the body vertices near the top removes the cap from the counts
    mask = body.vertices[:, 1] > 0.6
    q = quality_figures(g, garment.faces, moved, body.vertices, body.faces, mask)
    assert q["inside"] == 0 and q["inside_total"] == cap.sum() and q["crossing_edges"] == 0
    moved[0] = np.nan
    assert quality_figures(g, garment.faces, moved, body.vertices, body.faces)["nan"] == 1
