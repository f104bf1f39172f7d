"""Per-stage timings of redress: bind once per garment, dress every pose ``runs`` times with
one thread and with all cores; median and spread of each stage."""

from __future__ import annotations

import numpy as np
from common import Case, load, summary, timed_ms
from redress.api import bind

STAGES = ("conform", "position_adjust", "recovery", "drape", "relax", "total")
THREADS = {"1": 1, "all": 0}


def time_garment(group: list[Case], runs: int, bind_runs: int) -> tuple[dict, object, dict]:
    """Time bind and dress for one garment's cases (same garment and body, several poses).

    Returns ``(figures, binding, last results per pose)``: figures has ``bind`` (summary, ms)
    and per pose ``{threads: {stage: summary}}``; the last result of each pose (all cores) is
    kept for the quality figures.
    """
    c0 = group[0]
    gv, gf = load(c0.path("garment"))
    bv, bf = load(c0.path("rest"))
    bind_ms = []
    binding = None
    for _ in range(max(bind_runs, 1)):
        ms, binding = timed_ms(lambda: bind((gv, gf), (bv, bf)))
        bind_ms.append(ms)
    out = {"garment": c0.garment, "body": c0.body, "garment_vertices": len(gv),
           "garment_triangles": len(gf), "body_triangles": len(bf), "bind_ms": summary(bind_ms),
           "poses": {}}
    results = {}
    for case in group:
        pv, _ = load(case.path("pose"))
        per = {}
        for label, threads in THREADS.items():
            binding.dress(pv, threads=threads)  # warm-up (page faults, thread pool)
            samples = {s: [] for s in STAGES}
            wall = []
            for _ in range(runs):
                ms, r = timed_ms(lambda pv=pv, th=threads: binding.dress(pv, threads=th))
                wall.append(ms)
                for s in STAGES:
                    samples[s].append(float(r.timings_ms.get(s, np.nan)))
            per[label] = {s: summary(v) for s, v in samples.items()}
            per[label]["python_wall"] = summary(wall)
            results[case.pose] = r
        per["speedup"] = {s: per["1"][s]["median"] / per["all"][s]["median"]
                          if per["all"][s]["median"] > 0 else float("nan") for s in STAGES}
        out["poses"][case.pose] = per
    return out, binding, results
