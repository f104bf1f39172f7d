"""Quality figures of the garments dressed through a proxy, on every shared garment × pose.

The shared garments have 1.8k–8.4k vertices, below ``redress.bind``'s ``proxy_above``
(20,000): ``bench/figures.py`` never sees the proxy. Here each is subdivided (midpoint, as
``make bench``'s scaling series) past it — ``female_sportsuit01`` three times (110,605
vertices), the others twice (34k–134k) — bound with the defaults (so through a proxy of
about 3,000 vertices), dressed once per shared pose, and scored with
:func:`redress.quality.figures_for_vertices` (exact winding-number inside test, the pose's
self-contact mask; stretch against the subdivided garment). About a minute on 2 cores.

    .venv/bin/python bench/proxy_figures.py
    .venv/bin/python bench/proxy_figures.py --options '{"wrap_relax_iterations": 3}'
    .venv/bin/python bench/proxy_figures.py --filter male_casualsuit01 --json out.json

Reads ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``); fails with a message without it.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import cases, figures_main, load  # noqa: E402
from scaling import subdivide  # noqa: E402

FIELDS = ("inside", "crossing_edges", "stretch_p99", "stretch_max", "cusp_share")
#: Rounds of midpoint subdivision per shared garment.
LEVELS = {"female_sportsuit01": 3, "female_casualsuit01": 2, "male_casualsuit01": 2,
          "male_casualsuit03": 2}


def run(options: dict, bind_options: dict, name_filter: str = "") -> list[dict]:
    import redress
    from redress.quality import figures_for_vertices

    shared, _ = cases(False)
    bindings: dict[str, object] = {}
    rows = []
    for c in shared:
        if name_filter and name_filter not in c.name:
            continue
        if c.garment not in bindings:
            gv, gf = subdivide(*load(c.path("garment")), LEVELS[c.garment])
            bindings[c.garment] = redress.bind((gv, gf), load(c.path("rest")), **bind_options)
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
        print(f"{c.name:34s} n {row['vertices']:6d} p99 {row['stretch_p99']:.3f} "
              f"max {row['stretch_max']:.2f} crossing {row['crossing_edges']} "
              f"inside {row['inside']} cusp {100 * row['cusp_share']:.2f}% {ms:.0f} ms",
              flush=True)
    return rows


def summary(rows: list[dict]) -> str:
    p99 = np.array([r["stretch_p99"] for r in rows])
    cross = np.array([r["crossing_edges"] for r in rows])
    smax = np.array([r["stretch_max"] for r in rows])
    cusp = np.array([r["cusp_share"] for r in rows])
    ms = np.array([r["ms"] for r in rows])
    return (f"SUMMARY {len(rows)} cases: stretch p99 mean {p99.mean():.4f} median "
            f"{np.median(p99):.4f}; crossing edges {cross.sum()} in all, cases free "
            f"{(cross == 0).sum()}; inside {sum(r['inside'] for r in rows)}; cusp mean "
            f"{100 * cusp.mean():.2f}%; stretch max median {np.median(smax):.2f}, worst "
            f"{smax.max():.1f}; ms median {np.median(ms):.0f}")


def main(argv: list[str] | None = None) -> int:
    return figures_main(argv, __doc__, "proxy_figures",
                        ("--filter", "", "only cases whose name contains this"), run, summary)


if __name__ == "__main__":
    raise SystemExit(main())
