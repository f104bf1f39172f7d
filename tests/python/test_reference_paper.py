"""PaperReference (Zhong 2008 in numpy) on synthetic bodies with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from redress.errors import InvalidOptionError, MeshMismatchError
from redress.reference import (
    PaperReference,
    minimal_rotation_apply,
    position_adjustment,
    winding_number,
)
from scipy.spatial.transform import Rotation


@pytest.fixture(scope="module")
def body():
    m = trimesh.creation.icosphere(3, 1.0)
    return m.vertices * (0.3, 0.8, 0.2), m.faces


def _offset_garment(v, f, d=0.01):
    """A garment made by pushing every body vertex d along its area-weighted vertex normal."""
    n = np.zeros_like(v)
    np.add.at(n, f.ravel(), np.repeat(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                      3, axis=0))
    return v + d * n / np.linalg.norm(n, axis=1, keepdims=True)


def test_minimal_rotation():
    rng = np.random.default_rng(0)
    n, n2 = (x / np.linalg.norm(x, axis=1, keepdims=True) for x in rng.normal(size=(2, 50, 3)))
    n2[:5] = -n[:5]  # antiparallel: half turns
    np.testing.assert_allclose(minimal_rotation_apply(n, n2, n), n2, atol=1e-12)
    v = rng.normal(size=(50, 3))
    out = minimal_rotation_apply(n, n2, v)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), np.linalg.norm(v, axis=1))
    axis = np.cross(n[5:], n2[5:])  # the rotation axis is fixed
    np.testing.assert_allclose(minimal_rotation_apply(n[5:], n2[5:], axis), axis, atol=1e-12)


def test_position_adjustment_one_edge():
    x = np.array([[0.0, 0, 0], [1.1, 0, 0], [1.1, 0.5, 0]])
    edges, rest = np.array([[0, 1], [1, 2]]), np.array([1.0, 0.4])
    position_adjustment(x, edges, rest, 0.01, 1)
    # vertex 1 averages its two corrections: -0.045 along x, +0.5 (0.5 - 0.404) along y
    np.testing.assert_allclose(x, [[0.045, 0, 0], [1.1 - 0.0225, 0.024, 0], [1.1, 0.452, 0]])
    x = np.array([[0.0, 0, 0], [1.1, 0, 0]])
    position_adjustment(x, edges[:1], rest[:1], 0.01, 1)
    np.testing.assert_allclose(x, [[0.045, 0, 0], [1.055, 0, 0]])
    x = np.array([[0.0, 0, 0], [0.5, 0, 0]])
    position_adjustment(x, edges[:1], rest[:1], 0.01, 1)
    assert np.isclose(np.linalg.norm(x[1] - x[0]), 0.99)


def test_rigid_motion_moves_garment_rigidly(body):
    v, f = body
    g = _offset_garment(v, f)
    ref = PaperReference.bind(g, f, v, f)
    assert (ref.index == np.arange(len(v))).all()
    rot = Rotation.from_euler("xyz", [40, -70, 125], degrees=True).as_matrix()
    t = np.array([0.3, -1.2, 2.0])
    out = ref.dress(v @ rot.T + t)
    np.testing.assert_allclose(out, g @ rot.T + t, atol=1e-9)
    assert set(ref.timings_ms) == {"conform", "adjust", "recover", "total"}


@pytest.mark.parametrize("closest", ["vertex", "surface"])
def test_rest_pose_is_identity_when_outside(body, closest):
    v, f = body
    rng = np.random.default_rng(1)
    g = _offset_garment(v, f, 0.02)[::7] + rng.uniform(-0.003, 0.003, (len(v[::7]), 3))
    gf = trimesh.convex.convex_hull(g).faces  # any topology; rest lengths hold at rest
    ref = PaperReference.bind(g, gf, v, f, closest=closest)
    np.testing.assert_allclose(ref.dress(v), g, atol=1e-12)


def test_penetration_recovered(body):
    v, f = body
    g = _offset_garment(v, f)
    g[::10] = 0.9 * v[::10]  # pushed inside the body
    ref = PaperReference.bind(g, f, v, f)
    rot = Rotation.from_euler("y", 30, degrees=True).as_matrix()
    out = ref.dress(v @ rot.T)
    assert (winding_number(v @ rot.T, f, out) < 0.5).all()


def test_bad_input(body):
    v, f = body
    with pytest.raises(InvalidOptionError):
        PaperReference.bind(v, f, v, f, closest="nope")
    ref = PaperReference.bind(v, f, v, f)
    with pytest.raises(MeshMismatchError):
        ref.dress(v[:-1])
    with pytest.raises(InvalidOptionError):
        ref.dress(v, threshold=-1)
