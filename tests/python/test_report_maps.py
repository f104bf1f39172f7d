"""Curvature, cusp share, strain and colour scales of redress.report against hand answers."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from redress.errors import InvalidMeshError, InvalidOptionError
from redress.report import (
    clearance_colors,
    curvature_deg,
    cusp_share,
    edge_stretch,
    edges,
    mark_pinched,
    strain_colors,
    strain_scale,
    stretch_summary,
    vertex_stretch,
)

ASSETS = Path(
    os.environ.get(
        "REDRESS_SHARED_ASSETS", Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"
    )
)


def grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat sheet in z = 0, x in [-(nx-1)/2, (nx-1)/2], consistent winding."""
    xs, ys = np.meshgrid(np.arange(nx) - (nx - 1) / 2, np.arange(ny), indexing="ij")
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def brute_curvature(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    out = np.zeros(len(v))
    normals = {}
    for k, (i, j, m) in enumerate(f):
        c = np.cross(v[j] - v[i], v[m] - v[i])
        if np.linalg.norm(c) > 0:
            normals[k] = c / np.linalg.norm(c)
    incident: list[list[int]] = [[] for _ in range(len(v))]
    for k, face in enumerate(f):
        for vi in set(face.tolist()):
            if k in normals:
                incident[vi].append(k)
    for vi, inc in enumerate(incident):
        for p in range(len(inc)):
            for q in range(p + 1, len(inc)):
                d = float(np.dot(normals[inc[p]], normals[inc[q]]))
                c = float(np.linalg.norm(np.cross(normals[inc[p]], normals[inc[q]])))
                out[vi] = max(out[vi], math.degrees(math.atan2(c, d)))
    return out


def test_flat_sheet_is_zero_even_with_degenerate_face():
    v, f = grid(5, 4)
    f = np.vstack([f, [[0, 1, 1]]])  # zero-area face is skipped
    assert np.array_equal(curvature_deg(v, f), np.zeros(len(v)))


def test_single_triangle_and_isolated_vertex_are_zero():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5.0]])
    assert np.array_equal(curvature_deg(v, [[0, 1, 2]]), np.zeros(4))


def test_cube_corners_are_90_degrees():
    box = trimesh.creation.box()
    np.testing.assert_allclose(curvature_deg(box.vertices, box.faces), 90.0, atol=1e-9)


def test_regular_tetrahedron_is_109_47_degrees():
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1.0]])
    f = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    assert trimesh.Trimesh(v, f, process=False).is_winding_consistent
    expected = 180.0 - math.degrees(math.acos(1 / 3))
    np.testing.assert_allclose(curvature_deg(v, f), expected, atol=1e-9)
    assert abs(expected - 109.4712206) < 1e-6


def test_random_mesh_matches_brute_force():
    rng = np.random.default_rng(7)
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v = sphere.vertices + rng.normal(scale=0.05, size=sphere.vertices.shape)
    f = np.vstack([sphere.faces, rng.integers(0, len(v), size=(40, 3))])  # high-valence extras
    np.testing.assert_allclose(curvature_deg(v, f), brute_curvature(v, f), atol=1e-9, rtol=0)


def test_curvature_rejects_bad_faces():
    with pytest.raises(InvalidMeshError):
        curvature_deg(np.zeros((3, 3)), [[0, 1, 3]])


@pytest.mark.skipif(not (ASSETS / "makehuman").is_dir(), reason="shared assets absent")
def test_real_garment_matches_brute_force():
    path = ASSETS / "makehuman/female/garments/female_sportsuit01.obj"
    mesh = trimesh.load(path, process=False, maintain_order=True)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    got = curvature_deg(v, f)
    np.testing.assert_allclose(got, brute_curvature(v, f), atol=1e-9, rtol=0)
    assert 0 < np.median(got) < 90


def folded(angle_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rest, f = grid(5, 2)  # 8 triangles; interior edges: 4 diagonals + 3 inner verticals
    phi = math.radians(angle_deg)
    posed = rest.copy()
    right = rest[:, 0] > 0
    posed[right, 0] = rest[right, 0] * math.cos(phi)
    posed[right, 2] = rest[right, 0] * math.sin(phi)
    return rest, posed, f


def test_cusp_share_folded_sheet():
    rest, posed, f = folded(90.0)
    assert cusp_share(rest, posed, f) == pytest.approx(1 / 7)  # only the fold edge at x = 0
    assert cusp_share(rest, posed, f, threshold_deg=95.0) == 0.0
    assert cusp_share(*folded(30.0)) == 0.0
    assert cusp_share(rest, rest, f) == 0.0


def test_edges_sorted_unique():
    got = edges([[0, 1, 2], [2, 1, 3]])
    assert got.tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]


def test_strain_hand_computation():
    rest = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    cur = rest * [1.1, 0.9, 1.0]
    e = edges([[0, 1, 2], [2, 1, 3]])  # (0,1) (0,2) (1,2) (1,3) (2,3)
    s = edge_stretch(rest, cur, e)
    diag = math.hypot(1.1, 0.9) / math.sqrt(2) - 1
    np.testing.assert_allclose(s, [0.1, -0.1, diag, -0.1, 0.1], atol=1e-12)
    # vertex 0: +0.1 and -0.1 tie -> positive; vertex 1: (0,1) +0.1, (1,2) diag, (1,3) -0.1
    vs = vertex_stretch(s, e, 5)
    np.testing.assert_allclose(vs, [0.1, 0.1, 0.1, 0.1, 0.0], atol=1e-12)
    vs = vertex_stretch(np.array([0.02, -0.3, 0.0, 0.1, 0.05]), e, 4)
    np.testing.assert_allclose(vs, [-0.3, 0.1, -0.3, 0.1])


def test_zero_rest_edge_is_an_error():
    with pytest.raises(InvalidMeshError):
        edge_stretch(np.zeros((2, 3)), np.ones((2, 3)), [[0, 1]])


def test_stretch_summary_positive_part():
    got = stretch_summary(np.array([-0.2, 0.0, 0.1, 0.3]))
    assert got == pytest.approx({"p50": 0.05, "p99": 0.1 + 0.97 * 0.2, "max": 0.3})
    assert stretch_summary(np.array([])) == {"p50": 0.0, "p99": 0.0, "max": 0.0}


def test_strain_colors_are_banded():
    scale = strain_scale(1.2)
    assert (scale.vmin, scale.vmax) == (100.0, 120.0)
    c = strain_colors(np.array([-0.1, 0.0, 0.01, 0.049, 0.051, 0.12, 0.19, 0.5]), 1.2)
    assert (c[0] == c[1]).all() and (c[1] == c[3]).all()  # compression = first band
    assert not (c[3] == c[4]).all()  # next band at 105 %
    assert (c[6] == c[7]).all()  # over the maximum = last band
    assert len({tuple(x) for x in c}) == 4
    with pytest.raises(InvalidOptionError):
        strain_scale(1.22)


def test_clearance_colors_diverge_at_zero():
    c = clearance_colors(np.array([-0.010, 0.0, 0.030, np.nan])).astype(int)
    assert c[0, 0] > c[0, 2] + 50  # inside: red
    assert c[2, 2] > c[2, 0] + 50  # outside: blue
    assert c[1].min() > 230  # zero: near white
    assert c[3].tolist() == [128, 128, 128]
    marked = mark_pinched(c.astype(np.uint8), [True, False, False, False])
    assert marked[0].tolist() == [255, 0, 255] and (marked[1:] == c[1:]).all()


def test_unique_pairs_is_numpys_unique_of_rows() -> None:
    from redress.report._mesh import unique_pairs

    rng = np.random.default_rng(11)
    for n, hi in ((1, 3), (60, 8), (5000, 400), (2000, 2**40)):
        p = rng.integers(0, hi, (n, 2))
        got = unique_pairs(p)
        want = np.unique(p, axis=0, return_inverse=True, return_counts=True)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, np.asarray(w).reshape(g.shape))


def test_every_name_of_the_report_package_resolves() -> None:
    """`redress.report` loads its names lazily: each one in `__all__` must reach its module."""
    import redress.report as report

    for name in report.__all__:
        assert getattr(report, name) is not None, name
    assert sorted(report.__all__) == sorted(report._MODULE_OF)
