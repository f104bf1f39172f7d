"""What a dress costs at 100k garment vertices, through the proxy and without it.

The speed issue asks for the full dress with drape in at most 150 ms at 100k garment
vertices with all cores. This bench dresses the 100k-vertex garment of ``make bench``'s
scaling series (three rounds of midpoint subdivision of ``female_sportsuit01``, 110,605
vertices, pose ``run01``) bound two ways — with the defaults, which dress a garment this
large through a proxy of about 3,000 vertices and wrap it onto it (``redress.bind``'s
``proxy_above``), and with ``proxy_above=0``, the garment dressed itself — with budgets cut
down stage by stage, beside the skinning-transfer peer's pose of the same garment (one LBS
evaluation: the field's floor):

- ``default``: ``Binding.dress`` with its defaults;
- ``+ wrap relaxation 3``: through the proxy, the wrapped garment relaxed 3 iterations;
- ``one recovery``: conform, one position-adjustment pass and one vertex recovery (no
  edge recovery, drape, relaxation, untangling, cusp smoothing or stretch cap; through the
  proxy these cut the proxy's dress, the garment's own recovery stays);
- ``+ one drape step``: the same with a single drape step (the default has 5);
- ``+ edge recovery``: the same with the edge pushes too.

Each row: best of ``RUNS`` dresses, with one thread and with every core, per stage
(``DressResult.timings_ms``), and the core's stretch p99 of the last one. Writes
``bench/FLOOR.md`` and ``bench/floor_results.json``.

    .venv/bin/python bench/floor.py            # about 2 minutes on 2 cores

Reads ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``); fails with a message without it.
"""

from __future__ import annotations

import datetime
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import SHARED, load, machine_line, page_head, write_results  # noqa: E402
from scaling import subdivide  # noqa: E402

HERE = Path(__file__).resolve().parent
RUNS = 3
TARGET_MS = 150.0
MINIMAL = {"rounds": 1, "adjust_passes": 1, "drape_steps": 0, "relax_iterations": 0,
           "untangle_iterations": 0, "cusp_steps": 0, "stretch_cap": 0.0,
           "edge_recovery": False}
ROWS = [
    ("proxy", "default", {}),
    ("proxy", "+ wrap relaxation 3", {"wrap_relax_iterations": 3}),
    ("proxy", "one recovery", MINIMAL),
    ("itself", "one recovery", MINIMAL),
    ("itself", "+ one drape step", {**MINIMAL, "drape_steps": 1}),
    ("itself", "+ edge recovery", {**MINIMAL, "drape_steps": 1, "edge_recovery": True}),
    ("itself", "default", {}),
]
STAGES = ["refit", "conform", "position_adjust", "recovery", "drape", "relax", "wrap"]


def best_timings(binding, pose: np.ndarray, options: dict, threads: int) -> dict:
    best = None
    for _ in range(RUNS):
        r = binding.dress(pose, threads=threads, **options)
        t = r.timings_ms
        if best is None or t["total"] < best["total"]:
            best = dict(t)
    best["stretch_p99"] = float(r.report["stretch_p99"])
    best["inside"] = int(r.report["inside"])
    return best


def run() -> dict:
    import redress
    from redress.reference import SkinningTransfer

    base = SHARED / "makehuman" / "female"
    if not base.is_dir():
        sys.exit(f"bench/floor.py needs the shared assets ({SHARED}; REDRESS_SHARED_ASSETS)")
    gv, gf = load(base / "garments" / "female_sportsuit01.obj")
    bv, bf = load(base / "body" / "rest.obj")
    pv, _ = load(base / "poses" / "run01.obj")
    sv, sf = subdivide(gv, gf, 3)
    skin = np.load(base / "body" / "skin.npz")["weights"]
    mats = np.load(base / "poses" / "run01.npz")["skin_matrices"]
    st = SkinningTransfer.bind(sv, bv, bf, skin)
    skin_ms = []
    for _ in range(5):
        t = time.perf_counter()
        st.pose(mats)
        skin_ms.append(1e3 * (time.perf_counter() - t))
    bindings, bind_ms = {}, {}
    for how, opts in (("proxy", {}), ("itself", {"proxy_above": 0})):
        t = time.perf_counter()
        bindings[how] = redress.bind((sv, sf), (bv, bf), **opts)
        bind_ms[how] = 1e3 * (time.perf_counter() - t)
    rows = []
    for how, name, options in ROWS:
        row = {"binding": how, "name": name, "options": options}
        for threads in (1, 0):
            row["1" if threads == 1 else "all"] = best_timings(bindings[how], pv, options,
                                                               threads)
        print(f"{how:6s} {name:20s} 1 thread {row['1']['total']:8.1f} ms, all cores "
              f"{row['all']['total']:8.1f} ms, stretch p99 {row['all']['stretch_p99']:.3f}",
              flush=True)
        rows.append(row)
    return {"garment_vertices": int(len(sv)), "body_triangles": int(len(bf)),
            "proxy_vertices": int(bindings["proxy"].proxy_vertex_count),
            "bind_ms": bind_ms, "skinning_ms": float(min(skin_ms)), "rows": rows}


def render(path: Path, res: dict) -> None:
    from redress.io.atomic import atomic_write

    lines = page_head("What a dress costs at 100k garment vertices: through a proxy, and dressed "
                      "itself", "floor.py",
                      "floor_results.json", res)
    lines += [f"- Garment: `female_sportsuit01` after three rounds of midpoint subdivision, "
             f"{res['garment_vertices']} vertices, on the female body "
             f"({res['body_triangles']} triangles), pose `run01`; bound through a proxy of "
             f"{res['proxy_vertices']} vertices (the default) in {res['bind_ms']['proxy']:.0f} "
             f"ms, dressed itself (`proxy_above=0`) in {res['bind_ms']['itself']:.0f} ms.",
             f"- Best of {RUNS} dresses per row and thread setting; stage times are "
             "`DressResult.timings_ms`, ms.", "",
             f"The speed issue's target: the full dress with drape in at most {TARGET_MS:.0f} ms "
             "with all cores. The skinning-transfer peer poses this garment in "
             f"{res['skinning_ms']:.1f} ms.", "",
             "| garment | budget | threads | " + " | ".join(STAGES)
             + " | in no stage | total | stretch p99 | inside |",
             "| --- | --- | --- | " + " | ".join("---" for _ in STAGES) + " | --- | --- | --- | --- |"]
    for row in res["rows"]:
        for key in ("1", "all"):
            t = row[key]
            rest = t["total"] - sum(t.get(s, 0.0) for s in STAGES)
            lines.append(f"| {row['binding']} | {row['name']} | {key} | "
                         + " | ".join(f"{t.get(s, 0.0):.1f}" for s in STAGES)
                         + f" | {rest:.1f} | {t['total']:.1f} | {t['stretch_p99']:.3f} | "
                         f"{t['inside']} |")
    by = {(r["binding"], r["name"]): r["all"] for r in res["rows"]}
    proxy, itself = by[("proxy", "default")], by[("itself", "default")]
    one = by[("itself", "+ one drape step")]
    lines += ["", f"Through the proxy the default dress takes {proxy['total']:.0f} ms with all "
              f"cores ({proxy['total'] / TARGET_MS:.2f}× the target), stretch p99 "
              f"{proxy['stretch_p99']:.3f}; dressed itself {itself['total']:.0f} ms, "
              f"{itself['stretch_p99']:.3f}. Dressed itself, one drape step alone takes "
              f"{one['drape']:.0f} ms with all cores ({one['drape'] / TARGET_MS:.1f}× the whole "
              f"target). Stretch p99 is the core's count (`DressResult.report`), against the "
              "garment as given.", ""]
    with atomic_write(path, "w") as fh:
        fh.write("\n".join(lines))


def main() -> None:
    t0 = time.perf_counter()
    res = run()
    res["machine"] = machine_line()
    res["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    res["elapsed_s"] = time.perf_counter() - t0
    write_results(HERE, "floor_results.json", "FLOOR.md", res, render)


if __name__ == "__main__":
    main()
