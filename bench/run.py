"""redress benchmark suite: per-stage times (1 thread and all cores), peers on the same
inputs, scaling with size (time, peak memory, fitted exponent) and thread speed-ups.

Writes ``bench/results.json``, ``bench/README.md`` and ``bench/scaling.png``.

Usage: ``python bench/run.py [--quick] [--runs N] [--out DIR]``. ``--quick`` uses the bundled
data, 3 runs and two scaling sizes (under a minute).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from itertools import groupby
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import cases, machine, quality_backend  # noqa: E402
from peers.compare import compare_garment  # noqa: E402
from redress.io.atomic import atomic_write  # noqa: E402
from report import readme  # noqa: E402
from scaling import plot, scaling  # noqa: E402
from stages import STAGES, time_garment  # noqa: E402


def _geomean(values: list[float]) -> float:
    v = [x for x in values if x > 0 and math.isfinite(x)]
    return float(math.exp(sum(math.log(x) for x in v) / len(v))) if v else float("nan")


def acceptance(res: dict) -> list[dict]:
    """The project's performance and quality targets against what was measured."""
    out = []
    paper = [g for g in res["garments"] if g["garment"] == "female_sportsuit01"]
    if paper:
        g = paper[0]
        meds = {p: v["1"]["total"]["median"] for p, v in g["poses"].items()}
        worst = max(meds.values())
        out.append({"target": "full dress with drape ≤ 5 ms on one core at the paper's scale "
                              f"({g['garment']}: {g['garment_triangles']} garment triangles, "
                              f"{g['body_triangles']} body triangles)",
                    "measured": "median total " + ", ".join(f"{p} {m:.1f} ms"
                                                            for p, m in meds.items()),
                    "met": worst <= 5.0})
    for ref, what in (("steps_reference", "a plain numpy/scipy implementation of the same "
                       "per-pose steps (closest surface points, pseudo-normal signs: "
                       "StepsReference)"),
                      ("paper_reference", "the plain numpy/scipy reading of the paper "
                       "(nearest body vertex and its normal: PaperReference), for scale")):
        ratios = [row[ref]["pose_ms"]["median"] / row["redress_paper_steps"]["pose_ms"]["median"]
                  for rows in res["peers"].values() for row in rows.values()
                  if "redress_paper_steps" in row and ref in row]
        if ratios:
            out.append({"target": f"Binding.dress ≥ 10× faster than {what}, one thread",
                        "measured": f"{min(ratios):.1f}–{max(ratios):.1f}× (median "
                                    f"{sorted(ratios)[len(ratios) // 2]:.1f}×, "
                                    f"{len(ratios)} cases)",
                        "met": min(ratios) >= 10.0})
    sc = res["scaling"]
    near = [r for r in sc["garment_series"] if "error" not in r
            and 50_000 <= r["garment_vertices"] <= 200_000]
    if near:
        r = near[0]
        t = r["stages_ms"]["total"]["median"]
        out.append({"target": "full dress ≤ 150 ms at 100k garment vertices, all cores",
                    "measured": f"{t:.0f} ms at {r['garment_vertices']} vertices "
                                f"({r['runs']} runs)", "met": t <= 150.0})
    else:
        out.append({"target": "full dress ≤ 150 ms at 100k garment vertices, all cores",
                    "measured": "not in this run (quick mode)", "met": None})
    ex = sc["exponents"].get("total", float("nan"))
    sizes = [r["garment_vertices"] for r in sc["garment_series"] if "error" not in r]
    span = f"{min(sizes)}–{max(sizes)} vertices" if sizes else "no sizes"
    out.append({"target": "time grows no faster than size^1.15 from 10k to 400k",
                "measured": f"exponent {ex:.2f} (total, {span})",
                "met": bool(ex <= 1.15) if math.isfinite(ex) else None})
    pen, lower, pen_peer, n = 0, 0, 0, 0
    for rows in res["peers"].values():
        for row in rows.values():
            q = row["redress"]["quality"]
            others = [row[m]["quality"] for m in ("skinning_transfer", "makehuman_lbs",
                                                  "paper_reference", "steps_reference")
                      if m in row]
            n += 1
            pen += q.get("inside", 1) == 0 and q.get("crossing_edges", 1) == 0
            pen_peer += any(o.get("inside", 0) > 0 or o.get("crossing_edges", 0) > 0
                            for o in others)
            lower += all(q["stretch_p99"] < o["stretch_p99"] for o in others)
    out.append({"target": "redress penetration-free (no inside vertex, no crossing edge "
                          "outside self-contact) where the peers are not",
                "measured": f"redress penetration-free in {pen}/{n} cases; some peer "
                            f"penetrates in {pen_peer}/{n}", "met": pen == n})
    out.append({"target": "redress has lower stretch p99 than every peer",
                "measured": f"lower in {lower}/{n} cases", "met": lower == n})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="bundled data, 3 runs, 2 sizes")
    ap.add_argument("--runs", type=int, default=None, help="timed runs per case (20)")
    ap.add_argument("--scaling-runs", type=int, default=None,
                    help="runs per scaling size up to ~50k (5; quick 3)")
    ap.add_argument("--big-runs", type=int, default=3, help="runs at the largest size (3)")
    ap.add_argument("--out", type=Path, default=HERE)
    a = ap.parse_args(argv)
    runs = a.runs or (3 if a.quick else 20)
    peer_runs = 2 if a.quick else 5
    bind_runs = 2 if a.quick else 5
    t0 = time.perf_counter()
    all_cases, data = cases(a.quick)
    res = {"quick": a.quick, "data": data, "runs": runs, "peer_runs": peer_runs,
           "bind_runs": bind_runs, "machine": machine(), "quality_backend": quality_backend(),
           "cases": [c.name for c in all_cases], "garments": [], "peers": {}, "notes": []}
    print(f"redress bench: {len(all_cases)} cases from {data} data, {runs} runs", flush=True)
    for _, grp in groupby(all_cases, key=lambda c: c.garment):
        grp = list(grp)
        print(f"- {grp[0].garment}: stages", flush=True)
        figs, binding, dressed = time_garment(grp, runs, bind_runs)
        res["garments"].append(figs)
        print(f"- {grp[0].garment}: peers", flush=True)
        res["peers"][grp[0].garment] = compare_garment(grp, binding, dressed, peer_runs)
    res["threads_speedup_geomean"] = {
        s: _geomean([p["speedup"][s] for g in res["garments"] for p in g["poses"].values()])
        for s in STAGES}
    print("- scaling", flush=True)
    sr = a.scaling_runs or (3 if a.quick else 5)
    res["scaling"] = scaling(a.quick, runs=sr, big_runs=a.big_runs if not a.quick else sr,
                             log=lambda m: print(m, flush=True))
    res["scaling"]["runs_note"] = (f"{sr} runs per size; {a.big_runs} at the largest "
                                   "(level 4 garment, level 2 body)")
    a.out.mkdir(parents=True, exist_ok=True)
    plot(res["scaling"], a.out / "scaling.png")
    res["acceptance"] = acceptance(res)
    if data != "shared":
        res["notes"].append("Shared assets not used (quick mode or absent): SkinningTransfer "
                            "and MakeHuman LBS peers need body/skin.npz and the baselines, so "
                            "only PaperReference is compared.")
    res["notes"].append(f"Scaling: {res['scaling']['runs_note']}; sizes come from whole "
                        "midpoint subdivisions, so they are approximately, not exactly, "
                        "10k/50k/100k/400k vertices.")
    res["notes"].append("Per-case stage spreads are p10–p90 over the timed runs; the ratio "
                        "to the skinning peer uses medians.")
    res["notes"].append("bind has no thread option; it runs on rayon's default pool (all "
                        "cores).")
    res["elapsed_s"] = time.perf_counter() - t0
    res["notes"].append(f"This run took {res['elapsed_s']:.0f} s.")
    with atomic_write(a.out / "results.json", "w") as f:
        json.dump(res, f, indent=1)
    with atomic_write(a.out / "README.md", "w") as f:
        f.write(readme(res))
    print(f"wrote {a.out / 'results.json'}, {a.out / 'README.md'}, {a.out / 'scaling.png'} "
          f"in {res['elapsed_s']:.0f} s", flush=True)
    for row in res["acceptance"]:
        print(f"  [{'ok' if row['met'] else 'NO' if row['met'] is False else '--'}] "
              f"{row['target']}: {row['measured']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
