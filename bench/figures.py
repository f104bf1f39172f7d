"""Quality figures of redress on every shared garment × pose, fast (no timing loops).

The tool for trying a change: one dress per case with the given options, then the figures
of :func:`redress.quality.figures_for_vertices` (exact winding-number inside test, the
pose's self-contact mask) per case and a summary line. About 15 seconds on 2 cores.

    .venv/bin/python bench/figures.py                         # defaults
    .venv/bin/python bench/figures.py --options '{"relax_iterations": 0}' --filter fly01
    .venv/bin/python bench/figures.py --bind-options '{"clearance": 0.00201}' --json out.json

Reads ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``); fails with a message without it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Case, cases, figures_main, load  # noqa: E402

FIELDS = ("inside", "crossing_edges", "stretch_p99", "stretch_max", "cusp_share")


def run(options: dict, bind_options: dict, name_filter: str = "",
        garment_mesh: Callable[[Case], tuple[np.ndarray, np.ndarray]] | None = None
        ) -> list[dict]:
    """One dress per case (name containing ``name_filter``) and its figures; the garment of
    a case is ``garment_mesh(case)`` when given (then its size is printed too), else the
    case's own."""
    import redress
    from redress.quality import figures_for_vertices

    shared, _ = cases(False)
    bindings: dict[str, object] = {}
    rows = []
    for c in shared:
        if name_filter and name_filter not in c.name:
            continue
        if c.garment not in bindings:
            g = garment_mesh(c) if garment_mesh else load(c.path("garment"))
            bindings[c.garment] = redress.bind(g, load(c.path("rest")), **bind_options)
        b = bindings[c.garment]
        bv, bf = load(c.path("pose"))
        t = time.perf_counter()
        r = b.dress(bv, **options)
        ms = 1e3 * (time.perf_counter() - t)
        q = figures_for_vertices(r.vertices, b, bv, bf, np.load(c.path("mask")),
                                 pinched=r.pinched)
        row = {"case": c.name, "vertices": len(r.vertices), "proxy": b.proxy_vertex_count,
               "ms": ms, **{k: q[k] for k in FIELDS}}
        rows.append(row)
        size = f"n {row['vertices']:6d} " if garment_mesh else ""
        print(f"{c.name:34s} {size}p99 {row['stretch_p99']:.3f} max {row['stretch_max']:.2f} "
              f"crossing {row['crossing_edges']} inside {row['inside']} "
              f"cusp {100 * row['cusp_share']:.2f}% {ms:.0f} ms", flush=True)
    return rows


def summary(rows: list[dict]) -> str:
    p99 = np.array([r["stretch_p99"] for r in rows])
    cusp = np.array([r["cusp_share"] for r in rows])
    cross = np.array([r["crossing_edges"] for r in rows])
    smax = np.array([r["stretch_max"] for r in rows])
    ms = np.array([r["ms"] for r in rows])
    return (f"SUMMARY {len(rows)} cases: stretch p99 mean {p99.mean():.4f} median "
            f"{np.median(p99):.4f}, p99 <= 10% {(p99 <= 0.10).sum()}; crossing edges "
            f"{cross.sum()} in all, cases free {(cross == 0).sum()}; inside "
            f"{sum(r['inside'] for r in rows)}; cusp mean {100 * cusp.mean():.2f}% median "
            f"{100 * np.median(cusp):.2f}%, <= 1% {(cusp <= 0.01).sum()}; stretch max median "
            f"{np.median(smax):.3f}, <= 25% {(smax <= 0.25).sum()}, worst {smax.max():.2f}; ms "
            f"median {np.median(ms):.0f}")


def main(argv: list[str] | None = None) -> int:
    return figures_main(argv, __doc__, "figures",
                        ("--filter", "", "only cases whose name contains this"), run, summary)


if __name__ == "__main__":
    raise SystemExit(main())
