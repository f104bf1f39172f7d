"""What a dress costs at 100k garment vertices when most of its work is taken away.

The speed issue asks for the full dress with drape in at most 150 ms at 100k garment
vertices with all cores. This bench dresses the 100k-vertex garment of ``make bench``'s
scaling series (three rounds of midpoint subdivision of ``female_sportsuit01``, 110,605
vertices, pose ``run01``) with budgets cut down stage by stage, to show where that target
stands against the cost of the smallest pieces of the pipeline on this machine (and beside
the skinning-transfer peer's pose of the same garment, one LBS evaluation: the field's floor):

- ``one recovery``: conform, one position-adjustment pass and one vertex recovery (no
  edge recovery, drape, relaxation, untangling, cusp smoothing or stretch cap);
- ``+ one drape step``: the same with a single drape step (the default has 5);
- ``+ edge recovery``: the same with the edge pushes too;
- ``default``: ``Binding.dress`` with its defaults.

Each row: best of ``RUNS`` dresses, with one thread and with every core, per stage
(``DressResult.timings_ms``). Writes ``bench/FLOOR.md`` and ``bench/floor_results.json``.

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
    ("one recovery", MINIMAL),
    ("+ one drape step", {**MINIMAL, "drape_steps": 1}),
    ("+ edge recovery", {**MINIMAL, "drape_steps": 1, "edge_recovery": True}),
    ("default", {}),
]
STAGES = ["refit", "conform", "position_adjust", "recovery", "drape", "relax"]


def best_timings(binding, pose: np.ndarray, options: dict, threads: int) -> dict:
    best = None
    for _ in range(RUNS):
        t = binding.dress(pose, threads=threads, **options).timings_ms
        if best is None or t["total"] < best["total"]:
            best = dict(t)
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
    t = time.perf_counter()
    binding = redress.bind((sv, sf), (bv, bf))
    bind_ms = 1e3 * (time.perf_counter() - t)
    rows = []
    for name, options in ROWS:
        row = {"name": name, "options": options}
        for threads in (1, 0):
            row["1" if threads == 1 else "all"] = best_timings(binding, pv, options, threads)
        print(f"{name:18s} 1 thread {row['1']['total']:8.1f} ms, all cores "
              f"{row['all']['total']:8.1f} ms", flush=True)
        rows.append(row)
    return {"garment_vertices": int(len(sv)), "body_triangles": int(len(bf)),
            "bind_ms": bind_ms, "skinning_ms": float(min(skin_ms)), "rows": rows}


def render(path: Path, res: dict) -> None:
    from redress.io.atomic import atomic_write

    lines = page_head("What a dress costs at 100k garment vertices, stage by stage", "floor.py",
                      "floor_results.json", res)
    lines += [f"- Garment: `female_sportsuit01` after three rounds of midpoint subdivision, "
             f"{res['garment_vertices']} vertices, on the female body "
             f"({res['body_triangles']} triangles), pose `run01`; bind {res['bind_ms']:.0f} ms.",
             f"- Best of {RUNS} dresses per row and thread setting; stage times are "
             "`DressResult.timings_ms`, ms.", "",
             f"The speed issue's target: the full dress with drape in at most {TARGET_MS:.0f} ms "
             "with all cores. The skinning-transfer peer poses this garment in "
             f"{res['skinning_ms']:.1f} ms.", "",
             "| budget | threads | " + " | ".join(STAGES) + " | in no stage | total |",
             "| --- | --- | " + " | ".join("---" for _ in STAGES) + " | --- | --- |"]
    for row in res["rows"]:
        for key in ("1", "all"):
            t = row[key]
            rest = t["total"] - sum(t.get(s, 0.0) for s in STAGES)
            lines.append(f"| {row['name']} | {key} | "
                         + " | ".join(f"{t.get(s, 0.0):.1f}" for s in STAGES)
                         + f" | {rest:.1f} | {t['total']:.1f} |")
    one = next(r for r in res["rows"] if r["name"] == "+ one drape step")["all"]
    lines += ["", f"One drape step alone takes {one['drape']:.0f} ms with all cores "
              f"({one['drape'] / TARGET_MS:.1f}× the whole target); the smallest pipeline "
              f"that still drapes, {one['total']:.0f} ms.", ""]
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
