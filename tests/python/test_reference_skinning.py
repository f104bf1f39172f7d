"""SkinningTransfer (weight transfer + LBS) and the assets' LBS convention."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from redress.errors import MeshMismatchError
from redress.reference import SkinningTransfer

ASSETS = Path(os.environ.get("REDRESS_SHARED_ASSETS",
                             Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"))
MH = ASSETS / "makehuman"
needs_assets = pytest.mark.skipif(not MH.is_dir(), reason="shared assets absent")


def _load(path):
    m = trimesh.load(path, process=False, maintain_order=True)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def test_rigid_bones_on_a_box():
    """Two boxes, one bone each: each garment point follows its own box's bone."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    two = trimesh.util.concatenate([box.copy().apply_translation((-1.0, 0, 0)),
                                    box.copy().apply_translation((1.0, 0, 0))])
    v, f = np.asarray(two.vertices), np.asarray(two.faces)
    w = np.stack([v[:, 0] < 0, v[:, 0] > 0], axis=1).astype(np.float32)
    rng = np.random.default_rng(0)
    g = v * 1.01 + rng.uniform(-0.05, 0.05, v.shape)  # near its own box's surface
    m = np.tile(np.eye(4), (2, 1, 1))
    m[1, :3, 3] = (0.0, 2.0, 0.0)
    st = SkinningTransfer.bind(g, v, f, w)
    assert st.weights.shape == (16, 2)
    want = g + np.where(g[:, :1] > 0, (0.0, 2.0, 0.0), 0.0)
    np.testing.assert_allclose(st.pose(m), want, atol=1e-12)
    with pytest.raises(MeshMismatchError):
        st.pose(m[:1])


@needs_assets
@pytest.mark.parametrize("body,pose", [("female", "run01"), ("male", "fight01")])
def test_lbs_reproduces_posed_body(body, pose):
    v, f = _load(MH / body / "body" / "rest.obj")
    w = np.load(MH / body / "body" / "skin.npz")["weights"]
    m = np.load(MH / body / "poses" / f"{pose}.npz")["skin_matrices"]
    posed, _ = _load(MH / body / "poses" / f"{pose}.obj")
    vh = np.c_[v, np.ones(len(v))]
    got = np.einsum("vj,jab,vb->va", w.astype(np.float64), m[:, :3, :], vh, optimize=True)
    # both OBJs hold 6 decimals (±5e-7 m each), so allow that rounding on both sides
    assert np.abs(got - posed).max() < 1.5e-6
    assert np.abs(got - posed).mean() < 5e-7
    # the body skinned as a "garment" through SkinningTransfer gives the same answer
    st = SkinningTransfer.bind(v, v, f, w)
    assert np.abs(st.pose(m) - posed).max() < 1.5e-6
