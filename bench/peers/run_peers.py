"""Run the numpy peers (PaperReference, SkinningTransfer) on the shared assets and print
quality figures and per-pose times.

Usage: ``PYTHONPATH=python python bench/peers/run_peers.py [body garment pose ...]``
(triples; default female female_sportsuit01 run01 and male male_casualsuit03 fight01).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from redress.reference import PaperReference, SkinningTransfer, quality_figures

ASSETS = Path(os.environ.get("REDRESS_SHARED_ASSETS",
                             Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"))


def load(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) float64 and faces (m, 3) int64, keeping the OBJ ``v`` order."""
    m = trimesh.load(path, process=False, maintain_order=True)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def best_ms(fn, repeat: int = 5) -> float:
    """Best wall time of ``repeat`` calls, ms."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - t))
    return min(times)


def run(body: str, garment: str, pose: str) -> dict:
    """Figures and times of both peers (and the MakeHuman LBS baseline) for one case."""
    root = ASSETS / "makehuman" / body
    bv, bf = load(root / "body" / "rest.obj")
    gv, gf = load(root / "garments" / f"{garment}.obj")
    pv, _ = load(root / "poses" / f"{pose}.obj")
    mask = np.load(root / "poses" / f"{pose}_selfcontact.npy")
    skin = np.load(root / "body" / "skin.npz")["weights"]
    mats = np.load(root / "poses" / f"{pose}.npz")["skin_matrices"]
    out = {"case": f"{garment} x {pose}"}
    t = time.perf_counter()
    paper = PaperReference.bind(gv, gf, bv, bf)
    bind_paper = 1e3 * (time.perf_counter() - t)
    t = time.perf_counter()
    st = SkinningTransfer.bind(gv, bv, bf, skin)
    bind_st = 1e3 * (time.perf_counter() - t)
    dressed = {"paper": paper.dress(pv), "skinning_transfer": st.pose(mats),
               "makehuman_lbs": load(root / "baseline_makehuman_lbs" / f"{garment}__{pose}.obj")[0]}
    out["paper_stages_ms"] = paper.timings_ms
    out["paper"] = {"bind_ms": bind_paper, "pose_ms": best_ms(lambda: paper.dress(pv))}
    out["skinning_transfer"] = {"bind_ms": bind_st, "pose_ms": best_ms(lambda: st.pose(mats))}
    for name, g in dressed.items():
        t = time.perf_counter()
        q = quality_figures(gv, gf, g, pv, bf, mask)
        q["quality_figures_ms"] = 1e3 * (time.perf_counter() - t)
        out.setdefault(name, {}).update(q)
    return out


if __name__ == "__main__":
    args = sys.argv[1:] or ["female", "female_sportsuit01", "run01",
                            "male", "male_casualsuit03", "fight01"]
    for i in range(0, len(args), 3):
        print(json.dumps(run(*args[i : i + 3]), indent=1))
