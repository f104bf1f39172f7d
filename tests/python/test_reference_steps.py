"""StepsReference (redress's per-pose steps in numpy) and its helpers, against brute force."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from redress.reference import (
    StepsReference,
    angle_weighted_normals,
    closest_point_naive,
    closest_point_near_centroids,
    feature_normals,
    winding_number,
)
from redress.reference._mesh import edge_neighbours


def _tube() -> trimesh.Trimesh:
    """A closed straight tube along z, 5 cm radius, 60 cm long."""
    m = trimesh.creation.cylinder(radius=0.05, height=0.6, sections=16)
    return trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(m.vertices, m.faces, 0.06))


def _bent_tube() -> tuple[np.ndarray, np.ndarray]:
    """A closed tube bent by 90° (a concave inner elbow), capped at both ends."""
    m = _tube()
    v = m.vertices.copy()
    bend = np.clip(v[:, 2], 0.0, None)  # the upper half bends about the x axis
    angle = bend / 0.3 * (np.pi / 2)
    r = 0.3 - v[:, 1]
    y, z = 0.3 - r * np.cos(angle), r * np.sin(angle)
    v[:, 1] = np.where(v[:, 2] > 0, y, v[:, 1])
    v[:, 2] = np.where(v[:, 2] > 0, z, v[:, 2])
    return v, np.asarray(m.faces, dtype=np.int64)


def test_edge_neighbours_equals_a_loop() -> None:
    m = trimesh.creation.icosphere(1)
    f = np.asarray(m.faces, dtype=np.int64)
    f = f[:-3]  # open it: three faces gone leave border edges
    nb = edge_neighbours(f)
    for t, face in enumerate(f):
        for k in range(3):
            a, b = face[k], face[(k + 1) % 3]
            other = [u for u, g in enumerate(f) if u != t and any(
                g[j] == b and g[(j + 1) % 3] == a for j in range(3))]
            assert nb[t, k] == (other[0] if other else -1)


def test_closest_point_near_centroids_with_every_triangle_is_exact() -> None:
    rng = np.random.default_rng(3)
    v, f = _bent_tube()
    p = v[rng.integers(0, len(v), 100)] + rng.normal(scale=0.02, size=(100, 3))
    d, tri, q, bary = closest_point_near_centroids(v, f, p, k=len(f))
    d0, _, q0 = closest_point_naive(v, f, p)
    np.testing.assert_allclose(d, d0, atol=1e-12)
    np.testing.assert_allclose(q, q0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ijk->ik", bary, v[f[tri]]), q, atol=1e-12)


def _box() -> tuple[np.ndarray, np.ndarray]:
    """A subdivided box: convex edges and corners, where closest points land on features."""
    m = trimesh.creation.box((0.2, 0.3, 0.1))
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, 0.04)
    return np.asarray(v), np.asarray(f, dtype=np.int64)


def _grooved_box() -> tuple[np.ndarray, np.ndarray]:
    """The box with a groove pressed 4 cm into its top: sharp concave edges and corners, where
    a single face normal takes points inside for outside."""
    v, f = _box()
    top = np.isclose(v[:, 2], v[:, 2].max()) & (np.abs(v[:, 0]) < 0.05) & (np.abs(v[:, 1]) < 0.1)
    v = v.copy()
    v[top, 2] -= 0.04
    return v, f


@pytest.mark.parametrize("mesh", [_box, _bent_tube])
def test_feature_normal_sign_equals_the_winding_number(mesh) -> None:
    """The pseudo-normal side test agrees with the generalized winding number: on a box's
    edges and corners, and in a bent tube's concave inner elbow; the points are pushed off the
    mesh's vertices, edge middles and face centres, inside and out."""
    rng = np.random.default_rng(5)
    v, f = mesh()
    mids = (v[f[:, 0]] + v[f[:, 1]]) / 2
    base = np.concatenate([v, mids, v[f].mean(1)])
    p = base[rng.integers(0, len(base), 1500)] + rng.normal(scale=0.01, size=(1500, 3))
    if mesh is _box:
        # Beyond the corners (closest: a corner vertex) and beyond the edges (closest: on an
        # edge, or a vertex along it), outside the box.
        half = v.max(0)
        corner = half * rng.choice([-1.0, 1.0], size=(200, 3))
        p_corner = corner + np.sign(corner) * rng.uniform(0.001, 0.01, size=(200, 3))
        p_edge = p_corner.copy()
        axis = rng.integers(0, 3, 200)
        p_edge[np.arange(200), axis] = rng.uniform(-1, 1, 200) * half[axis]
        p = np.concatenate([p, p_corner, p_edge])
    d, tri, q, bary = closest_point_near_centroids(v, f, p, k=len(f))
    np.testing.assert_allclose(d, closest_point_naive(v, f, p)[0], atol=1e-12)
    face_n, vertex_n = angle_weighted_normals(v, f)
    n = feature_normals(tri, bary, f, face_n, vertex_n, edge_neighbours(f))
    counts = (bary > 0).sum(1)
    if mesh is _box:  # corners and edges were hit
        assert (counts == 1).sum() > 20 and (counts == 2).sum() > 20
    far = d > 1e-6  # the side of a point on the surface is either
    outside = np.einsum("ij,ij->i", n, p - q) > 0
    inside = winding_number(v, f, p) > 0.5
    assert np.array_equal(outside[far], ~inside[far])


def test_feature_normals_hold_where_face_normals_fail_in_a_groove() -> None:
    """At the groove's concave edges and corners the side of some points is wrong by the face
    normal of the closest triangle (the sample holds such points at both kinds of feature),
    never by the feature's pseudo-normal."""
    rng = np.random.default_rng(5)
    v, f = _grooved_box()
    base = np.concatenate([v, (v[f[:, 0]] + v[f[:, 1]]) / 2])
    p = base[rng.integers(0, len(base), 6000)] + rng.normal(scale=0.005, size=(6000, 3))
    d, tri, q, bary = closest_point_near_centroids(v, f, p, k=len(f))
    face_n, vertex_n = angle_weighted_normals(v, f)
    inside = winding_number(v, f, p) > 0.5
    far = d > 1e-6
    by_face = (np.einsum("ij,ij->i", face_n[tri], p - q) > 0) == inside
    features = (bary > 0).sum(1)
    assert (by_face & far & (features == 1)).any() and (by_face & far & (features == 2)).any()
    n = feature_normals(tri, bary, f, face_n, vertex_n, edge_neighbours(f))
    outside = np.einsum("ij,ij->i", n, p - q) > 0
    assert np.array_equal(outside[far], ~inside[far])


def test_steps_reference_leaves_nothing_inside_a_bent_tube() -> None:
    """A sleeve 1 cm off the straight tube, dressed on the bent one: every vertex ends outside
    with the clearance (the single vertex normal of the paper reference does not hold at the
    inner elbow)."""
    v, f = _bent_tube()
    straight = _tube()
    rest = np.asarray(straight.vertices)
    face_n, vertex_n = angle_weighted_normals(rest, np.asarray(straight.faces, dtype=np.int64))
    sleeve = rest + 0.01 * vertex_n
    ref = StepsReference.bind(sleeve, straight.faces, rest, straight.faces, k=32)
    x = ref.dress(v, pa_iterations=3, recovery_rounds=3, clearance=0.002)
    d = closest_point_naive(v, f, x)[0]
    assert not (winding_number(v, f, x) > 0.5).any()
    assert d.min() >= 0.002 - 1e-9
    assert set(ref.timings_ms) == {"conform", "adjust", "recover", "total"}


@pytest.mark.parametrize("k", [1, 4])
def test_steps_reference_takes_a_candidate_count(k: int) -> None:
    m = trimesh.creation.icosphere(2, 0.3)
    v, f = np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)
    g = v * 1.05
    ref = StepsReference.bind(g, f, v, f, k=k)
    x = ref.dress(v * 0.98)
    assert ref.k == k and np.isfinite(x).all()
