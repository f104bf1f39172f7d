"""Quality figures of the layered pairs on every shared pose, fast (no timing loops).

The tool for trying a change to multi-layer dressing, as ``bench/figures.py`` is for single
garments: the layered pairs of ``bench/layers.py`` bound once, one dress per pose with the
given options, then per pose the outer layer's edges through the inner one outside
self-contact (:func:`layers.crossing_share`) and per layer the figures of
:func:`redress.quality.figures_for_vertices`; a summary line at the end. About 15 seconds.

    .venv/bin/python bench/layer_figures.py
    .venv/bin/python bench/layer_figures.py --options '{"relax_iterations": 0}'
    .venv/bin/python bench/layer_figures.py --bind-options '{"inner_yield": false}'

Reads ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``); fails with a message without it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import SHARED_POSES, figures_main, load  # noqa: E402
from layers import PAIRS, ROOT, crossing_share  # noqa: E402

FIELDS = ("inside", "crossing_edges", "stretch_p99", "stretch_max", "cusp_share")


def run(options: dict, bind_options: dict, poses: list[str]) -> list[dict]:
    from redress.layers import bind_layers
    from redress.quality import figures_for_vertices

    rows = []
    for body, names in PAIRS.items():
        root = ROOT / body
        rest = load(root / "body" / "rest.obj")
        layered = bind_layers([load(root / "garments" / f"{g}.obj") for g in names], rest,
                              **bind_options)
        for pose in poses:
            bv, bf = load(root / "poses" / f"{pose}.obj")
            mask = np.load(root / "poses" / f"{pose}_selfcontact.npy")
            results = layered.dress(bv, **options)
            count, share = crossing_share(results[1], results[:1], bv, bf, mask)
            layers = []
            for r in results:
                q = figures_for_vertices(r.vertices, r.binding, bv, bf, mask, pinched=r.pinched)
                layers.append({k: q[k] for k in FIELDS})
            rows.append({"body": body, "pose": pose, "crossing": count, "share": share,
                         "layers": layers})
            print(f"{body:6s} {pose:10s} through inner {100 * share:.3f}% ({count}) | "
                  + " | ".join(f"p99 {q['stretch_p99']:.3f} max {q['stretch_max']:.2f} "
                               f"cusp {100 * q['cusp_share']:.2f}% body-x {q['crossing_edges']}"
                               for q in layers), flush=True)
    return rows


def summary(rows: list[dict]) -> str:
    share = np.array([r["share"] for r in rows])
    p99 = np.array([[q["stretch_p99"] for q in r["layers"]] for r in rows])
    smax = np.array([[q["stretch_max"] for q in r["layers"]] for r in rows])
    return (f"SUMMARY {len(rows)} poses: through inner mean {100 * share.mean():.3f}% worst "
            f"{100 * share.max():.3f}%, <= 0.1% {(share <= 0.001).sum()}; stretch p99 inner mean "
            f"{p99[:, 0].mean():.3f} outer mean {p99[:, 1].mean():.3f}; stretch max median "
            f"inner {np.median(smax[:, 0]):.2f} outer {np.median(smax[:, 1]):.2f}")


def main(argv: list[str] | None = None) -> int:
    return figures_main(argv, __doc__, "layer_figures",
                        ("--poses", ",".join(SHARED_POSES), "comma-separated poses"),
                        lambda o, b, poses: run(o, b, poses.split(",")), summary)


if __name__ == "__main__":
    raise SystemExit(main())
