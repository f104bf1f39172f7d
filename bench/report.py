"""Markdown tables of ``bench/results.json`` for ``bench/README.md``."""

from __future__ import annotations

import math

STAGES = ("conform", "position_adjust", "recovery", "drape", "relax", "total")
METHODS = ("redress", "skinning_transfer", "makehuman_lbs", "paper_reference",
           "steps_reference", "redress_paper_steps")


def _f(x, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, int):
        return str(x)
    return f"{x:.{digits}f}"


def _spread(s: dict) -> str:
    return f"{_f(s['median'], 2)} ({_f(s['p10'], 2)}–{_f(s['p90'], 2)})"


def stage_table(res: dict) -> str:
    head = ("| garment × pose | threads | bind | " + " | ".join(STAGES) + " |\n|"
            + " --- |" * (3 + len(STAGES)) + "\n")
    rows = []
    for g in res["garments"]:
        for pose, per in g["poses"].items():
            for label in ("1", "all"):
                b = _spread(g["bind_ms"]) if label == "1" else "″"
                cells = " | ".join(_spread(per[label][s]) for s in STAGES)
                rows.append(f"| {g['garment']} × {pose} | {label} | {b} | {cells} |")
    return head + "\n".join(rows) + "\n"


def speedup_table(res: dict) -> str:
    head = "| garment × pose | " + " | ".join(STAGES) + " |\n|" + " --- |" * (1 + len(STAGES))
    rows = [head]
    for g in res["garments"]:
        for pose, per in g["poses"].items():
            rows.append(f"| {g['garment']} × {pose} | "
                        + " | ".join(f"{per['speedup'][s]:.2f}×" for s in STAGES) + " |")
    gm = res["threads_speedup_geomean"]
    rows.append("| **geometric mean** | " + " | ".join(f"**{gm[s]:.2f}×**" for s in STAGES)
                + " |")
    return "\n".join(rows) + "\n"


def peer_table(res: dict) -> str:
    head = ("| garment × pose | method | ms / pose (median) | × skinning | inside (outside "
            "self-contact) | crossing edges | stretch p99 | stretch max | clearance error mm | "
            "cusp share |\n|" + " --- |" * 10)
    rows = [head]
    for g in res["garments"]:
        for pose, row in res["peers"][g["garment"]].items():
            st = row.get("skinning_transfer", {}).get("pose_ms")
            for m in METHODS:
                if m not in row:
                    continue
                q = row[m]["quality"]
                if m == "redress":
                    ms = g["poses"][pose]["1"]["total"]["median"]
                    ms_all = g["poses"][pose]["all"]["total"]["median"]
                    t = f"{_f(ms, 1)} (1 thr) / {_f(ms_all, 1)} (all)"
                    ratio = f"{ms / st['median']:.0f}× / {ms_all / st['median']:.0f}×" if st \
                        else "–"
                else:
                    pm = row[m].get("pose_ms")
                    t = _f(pm["median"], 2) if pm else "quality only"
                    ratio = f"{pm['median'] / st['median']:.1f}×" if pm and st else "–"
                clear = q.get("clearance_error_mm")
                label = f"{m} (k={row[m]['k']})" if "k" in row[m] else m
                rows.append(f"| {g['garment']} × {pose} | {label} | {t} | {ratio} | "
                            f"{_f(q.get('inside'))} | {_f(q.get('crossing_edges'))} | "
                            f"{_f(q.get('stretch_p99'), 3)} | {_f(q.get('stretch_max'), 3)} | "
                            f"{_f(clear, 3) if clear is not None else '–'} | "
                            f"{_f(q.get('cusp_share'), 4)} |")
    return "\n".join(rows) + "\n"


def scaling_table(res: dict) -> str:
    sc = res["scaling"]
    st = ("bind",) + tuple(s for s in STAGES if s != "total") + ("wrap", "total")
    head = ("| series | garment vertices | proxy vertices | body triangles | runs | "
            + " | ".join(st) + " | stretch p99 | peak RSS MB | peak − before bind MB |\n|"
            + " --- |" * (8 + len(st)))
    rows = [head]
    for key, label in (("garment_series", "garment"), ("body_series", "body")):
        for r in sc[key]:
            if "error" in r:
                rows.append(f"| {label} L{r['level']} | error: {r['error'][:80]} |")
                continue
            rows.append(f"| {label} L{r['level']} | {r['garment_vertices']} | "
                        f"{r.get('proxy_vertices', 0) or '–'} | "
                        f"{r['body_triangles']} | {r['runs']} | "
                        + " | ".join(_f(r["stages_ms"].get(s, {}).get("median", 0.0), 1)
                                     for s in st)
                        + f" | {_f(r.get('stretch_p99', float('nan')), 3)}"
                        + f" | {_f(r['peak_rss_mb'], 0)} | {_f(r['peak_delta_mb'], 0)} |")
    ex = sc["exponents"]
    rows.append("")
    rows.append("Fitted exponent of time vs garment vertices (least squares on log–log): "
                + ", ".join(f"{s} {ex[s]:.2f}" for s in st if s in ex) + ".")
    if sc.get("body_exponents"):
        bx = sc["body_exponents"]
        rows.append("")
        rows.append("Exponent vs body triangles (garment fixed): "
                    + ", ".join(f"{s} {bx[s]:.2f}" for s in st if s in bx) + ".")
    return "\n".join(rows) + "\n"


def acceptance_table(res: dict) -> str:
    rows = ["| target | measured | met |", "| --- | --- | --- |"]
    for a in res["acceptance"]:
        met = {True: "yes", False: "**no**", None: "not measured"}[a["met"]]
        rows.append(f"| {a['target']} | {a['measured']} | {met} |")
    return "\n".join(rows) + "\n"


def readme(res: dict) -> str:
    m = res["machine"]
    notes = "\n".join(f"- {n}" for n in res["notes"])
    dirty = " (working tree modified)" if m["git_dirty"] else ""
    return f"""# redress benchmarks

Generated by `make bench` (`bench/run.py`{' --quick' if res['quick'] else ''}); do not edit by
hand. All figures come from one process run on one machine so ratios are fair; the raw
figures are in [`results.json`](results.json).

- Machine: {m['cpu_model']}, {m['cores']} cores; {m['platform']}; Python {m['python']},
  numpy {m['numpy']}; load average at start {m.get('load_average_at_start', '?')} (well above 0:
  other processes shared the cores during the run and inflate the times)
- Date: {m['date']}; git commit `{m['git_commit']}`{dirty}
- Data: {res['data']} ({len(res['cases'])} garment × pose cases); {res['runs']} timed runs per
  case and thread setting (after one warm-up); peers {res['peer_runs']} runs per pose.
- Quality figures: `{res['quality_backend']}`.

## Acceptance targets

{acceptance_table(res)}
## Per-stage times (ms): median (p10–p90)

`threads=1` is one core, `all` is `threads=0` (every core). `bind` has no thread option
(it runs on the default pool) and is timed once per garment, {res['bind_runs']} runs.
Stage times are redress's own in-process timers (`DressResult.timings_ms`).

{stage_table(res)}
## Thread speed-up (median 1 thread / median all cores)

{speedup_table(res)}
## Peers on the same inputs

Time per pose: redress = full dress (conform, position adjustment, recovery, drape);
SkinningTransfer = one LBS evaluation after the one-off weight transfer; PaperReference = plain
numpy/scipy reading of Zhong 2008 (nearest body vertex and its normal); StepsReference = the
same pipeline with the steps redress runs (closest points on the body surface, the side from
angle-weighted pseudo-normals; `redress.reference.steps`), its candidate search at the cheapest
count of nearest vertices that still finds the exact closest points of this garment
(`bench/peers/compare.py` `steps_k`); redress_paper_steps = `Binding.dress` running the
references' per-pose steps (`PAPER_STEPS`: conform, then 4 × (3 adjustment passes, vertex
recovery), one thread), timed interleaved with both (five of its samples a round, one of
each reference's: its 20 ms samples are the ones a burst of load moves): the like-for-like
speed ratio is StepsReference's median time over its median; MakeHuman LBS is read from the
shared assets (quality only). "× skinning" is the method's time over the skinning peer's.
Inside counts garment vertices inside the posed body (winding number > 0.5) outside the
self-contact zone; crossing edges are garment edges crossing the body surface outside that
zone.

{peer_table(res)}
## Scaling

Midpoint subdivision of `{res['scaling']['garment']}` (pose `{res['scaling']['pose']}`), all
cores; the body series subdivides the rest and the posed body alike (the garment at its own
size). Each size runs in its own subprocess; peak memory is that process's `VmHWM`. Garments
of more than 20,000 vertices are dressed through a proxy of about 3,000 (`redress.bind`'s
`proxy_above` and `proxy_vertices`): the proxy gets the whole pipeline, the garment is wrapped
onto it and recovered (`wrap`: the transfer; its recovery is in `recovery`). Stretch p99 is
the core's count of the last run.

{scaling_table(res)}
![scaling](scaling.png)

## Notes

{notes}

## Sequences and layers

Animation sequences (warm frames against cold dresses, temporal coherence, memory over 24
vs 240 frames): [`SEQUENCE.md`](SEQUENCE.md), `make bench-sequence`. Layered garments and the
pieces of one mesh (crossing of inner layers, per-layer figures, cost against single
dresses): [`LAYERS.md`](LAYERS.md), `make bench-layers`. Both need the shared assets and
are not run by `make bench`.

## Criterion benches of the hot loops

`cargo bench -p redress-core --bench hot_loops` (procedural UV spheres and cylinders): BVH
build, closest point (with and without a hint), position adjustment (3 and 40 passes), one
implicit drape step. Not run by `make bench`.
"""
