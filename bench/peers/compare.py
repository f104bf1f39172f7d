"""Peers on the same inputs as redress: SkinningTransfer (numpy skin-weight transfer + LBS,
shared assets only), MakeHuman's own LBS posing (quality only, shared assets only), the
plain numpy/scipy PaperReference (Zhong 2008 as written) and StepsReference (the same
pipeline with redress's closest surface points and pseudo-normal signs). Time per pose and
quality figures."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common import Case, load, quality, summary, timed_ms  # noqa: E402
from redress.reference import PaperReference, SkinningTransfer, StepsReference  # noqa: E402
from redress.reference.closest import closest_point_near_centroids  # noqa: E402

#: ``Binding.dress`` options that make redress run the per-pose steps PaperReference runs
#: (conform; 3 position-adjustment passes and a vertex recovery, 4 times; no edge recovery,
#: untangling, drape, relaxation, cusp smoothing or stretch cap), for the like-for-like
#: speed comparison of the foundation issue ("at least 10x faster than a plain numpy/scipy
#: implementation of the same per-pose steps"). One thread, as the reference has.
PAPER_STEPS = {"rounds": 4, "adjust_passes": 3, "edge_recovery": False, "untangle_iterations": 0,
               "drape_steps": 0, "relax_iterations": 0, "cusp_steps": 0, "stretch_cap": 0.0,
               "threads": 1}

#: Samples of redress's paper-steps dress per round (the references get one): its ~20 ms
#: samples, five in all, let two slow ones (a burst of another process on this shared
#: machine) set the median — session 18: male_casualsuit03 × fight01 at 33.4 ms against a
#: steady 23.6 ms the run before, while the 270 ms reference samples moved by 2%.
STEPS_SAMPLES_PER_ROUND = 5

#: Candidate counts tried for StepsReference's closest-point search, cheapest first.
STEPS_K = (4, 8, 16, 32, 64)


def steps_k(binding, bv: np.ndarray, bf: np.ndarray, poses: list[np.ndarray]) -> int:
    """The cheapest of :data:`STEPS_K` at which StepsReference's candidate search finds the
    exact closest surface points (redress's BVH search: the same distance to 1e-12 m) of the
    garment as conformed and as dressed with :data:`PAPER_STEPS` in every pose of ``poses``,
    so that the reference is timed at its fastest while still as exact as redress."""
    from redress import _core

    checks = []
    for pv in poses:
        res = binding.dress(pv, **PAPER_STEPS)
        for x in (res.conformed, res.vertices):
            x = np.ascontiguousarray(x, dtype=np.float64)
            exact = np.abs(np.asarray(_core.signed_distance(pv, bf, x)[0]))
            checks.append((pv, x, exact))
    for k in STEPS_K:
        if all(np.allclose(closest_point_near_centroids(pv, bf, x, k)[0], d, rtol=0, atol=1e-12)
               for pv, x, d in checks):
            return k
    return STEPS_K[-1]


def compare_garment(group: list[Case], binding, dressed: dict, runs: int) -> dict:
    """Peers for one garment's cases; ``dressed`` maps pose -> redress DressResult.

    Returns ``{pose: {method: {"pose_ms": summary | None, "bind_ms": float | None,
    "quality": dict}}}``.
    """
    c0 = group[0]
    gv, gf = load(c0.path("garment"))
    bv, bf = load(c0.path("rest"))
    bind_paper, paper = timed_ms(lambda: PaperReference.bind(gv, gf, bv, bf))
    k = steps_k(binding, bv, bf, [load(c.path("pose"))[0] for c in group])
    bind_steps, steps_ref = timed_ms(lambda: StepsReference.bind(gv, gf, bv, bf, k=k))
    st = None
    if c0.shared:
        skin = np.load(c0.path("skin"))["weights"]
        bind_st, st = timed_ms(lambda: SkinningTransfer.bind(gv, bv, bf, skin))
    out = {}
    for case in group:
        pv, _ = load(case.path("pose"))
        mask = np.load(case.path("mask"))
        res = dressed[case.pose]
        row = {"redress": {"quality": quality(res.vertices, binding, pv, bf, mask,
                                              res.pinched)}}
        t, t_steps, t_ref, x, xs, steps = [], [], [], None, None, None
        binding.dress(pv, **PAPER_STEPS)  # warm-up
        for _ in range(runs):  # the three interleaved, so all see the same machine load
            ms, x = timed_ms(lambda pv=pv: paper.dress(pv))
            t.append(ms)
            ms, xs = timed_ms(lambda pv=pv: steps_ref.dress(pv))
            t_ref.append(ms)
            for _ in range(STEPS_SAMPLES_PER_ROUND):
                ms, steps = timed_ms(lambda pv=pv: binding.dress(pv, **PAPER_STEPS))
                t_steps.append(ms)
        row["paper_reference"] = {"bind_ms": bind_paper, "pose_ms": summary(t),
                                  "stages_ms": dict(paper.timings_ms),
                                  "quality": quality(x, binding, pv, bf, mask)}
        row["steps_reference"] = {"bind_ms": bind_steps, "pose_ms": summary(t_ref),
                                  "stages_ms": dict(steps_ref.timings_ms), "k": k,
                                  "quality": quality(xs, binding, pv, bf, mask)}
        row["redress_paper_steps"] = {"bind_ms": None, "pose_ms": summary(t_steps),
                                      "stages_ms": dict(steps.timings_ms),
                                      "options": dict(PAPER_STEPS),
                                      "quality": quality(steps.vertices, binding, pv, bf, mask,
                                                         steps.pinched)}
        if st is not None:
            mats = np.load(case.path("matrices"))["skin_matrices"]
            t = []
            for _ in range(runs):
                ms, x = timed_ms(lambda mats=mats: st.pose(mats))
                t.append(ms)
            row["skinning_transfer"] = {"bind_ms": bind_st, "pose_ms": summary(t),
                                        "quality": quality(x, binding, pv, bf, mask)}
            lbs, _ = load(case.path("lbs"))
            row["makehuman_lbs"] = {"bind_ms": None, "pose_ms": None,
                                    "quality": quality(lbs, binding, pv, bf, mask)}
        out[case.pose] = row
    return out
