"""Peers on real data (shared assets): prints quality figures and per-pose times.

Speed is not asserted; only sanity (finite, fewer penetrations than the raw LBS baseline).
Run with ``-s`` to see the figures.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from redress.reference import PaperReference, SkinningTransfer, quality_figures

ASSETS = Path(os.environ.get("REDRESS_SHARED_ASSETS",
                             Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"))
MH = ASSETS / "makehuman"
pytestmark = pytest.mark.skipif(not MH.is_dir(), reason="shared assets absent")


def _load(path):
    m = trimesh.load(path, process=False, maintain_order=True)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def test_peers_female_sportsuit01_run01():
    root = MH / "female"
    bv, bf = _load(root / "body" / "rest.obj")
    gv, gf = _load(root / "garments" / "female_sportsuit01.obj")
    pv, _ = _load(root / "poses" / "run01.obj")
    mask = np.load(root / "poses" / "run01_selfcontact.npy")
    weights = np.load(root / "body" / "skin.npz")["weights"]
    mats = np.load(root / "poses" / "run01.npz")["skin_matrices"]
    assert gv.shape == (1797, 3)

    paper = PaperReference.bind(gv, gf, bv, bf)
    g_paper = paper.dress(pv)
    st = SkinningTransfer.bind(gv, bv, bf, weights)
    t = time.perf_counter()
    g_st = st.pose(mats)
    st_ms = 1e3 * (time.perf_counter() - t)
    t = time.perf_counter()
    q_paper = quality_figures(gv, gf, g_paper, pv, bf, mask)
    q_ms = 1e3 * (time.perf_counter() - t)
    q_st = quality_figures(gv, gf, g_st, pv, bf, mask)
    print(f"\nPaperReference per pose {paper.timings_ms}\n  {q_paper}")
    print(f"SkinningTransfer per pose {st_ms:.3f} ms\n  {q_st}")
    print(f"quality_figures {q_ms:.0f} ms")
    assert q_paper["nan"] == q_st["nan"] == 0
    assert q_paper["inside"] < q_st["inside"]
