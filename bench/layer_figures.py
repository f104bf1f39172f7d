"""Quality figures of the layered pairs on every shared pose, fast (no timing loops).

The tool for trying a change to multi-layer dressing, as ``bench/figures.py`` is for single
garments: the layered pairs of ``bench/layers.py`` bound once, one dress per pose with the
given options, then per pose the outer layer's edges through the inner one outside
self-contact (:func:`layers.crossing_share`) and per layer the figures of
:func:`redress.quality.figures_for_vertices`; a summary line at the end. About 15 seconds.

    .venv/bin/python bench/layer_figures.py
    .venv/bin/python bench/layer_figures.py --options '{"relax_iterations": 0}'
    .venv/bin/python bench/layer_figures.py --bind-options '{"inner_yield": false}'
    .venv/bin/python bench/layer_figures.py --poses heldout:16   # 16 mixed poses per body

``--poses heldout:N`` dresses the pairs on ``N`` poses per body mixed from the shared ones
(``bench/heldout.py``'s :func:`heldout.make_poses`, seed :data:`HELDOUT_SEED`, its
self-contact masks): the check that a change is not tuned to the five shared poses. About
40 seconds for 16.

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
#: Seed of the mixed poses of ``--poses heldout:N`` (not ``bench/heldout.py``'s default, 7).
HELDOUT_SEED = 11


def _poses(body: str, poses: str):
    """``(label, posed vertices (nb, 3), self-contact mask (nb,))`` of ``body`` for the
    ``--poses`` value: comma-separated shared poses, or ``heldout:N`` mixed ones."""
    root = ROOT / body
    if poses.startswith("heldout:"):
        import heldout

        vs, masks, _, _ = heldout.make_poses(body, int(poses.split(":", 1)[1]), HELDOUT_SEED)
        return [(f"mix{k}", v, m) for k, (v, m) in enumerate(zip(vs, masks))]
    return [(p, load(root / "poses" / f"{p}.obj")[0],
             np.load(root / "poses" / f"{p}_selfcontact.npy")) for p in poses.split(",")]


def run(options: dict, bind_options: dict, poses: str) -> list[dict]:
    from redress.layers import bind_layers
    from redress.quality import figures_for_vertices

    rows = []
    for body, names in PAIRS.items():
        root = ROOT / body
        rest = load(root / "body" / "rest.obj")
        bf = rest[1]
        layered = bind_layers([load(root / "garments" / f"{g}.obj") for g in names], rest,
                              **bind_options)
        for pose, bv, mask in _poses(body, poses):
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
                        ("--poses", ",".join(SHARED_POSES),
                         "comma-separated poses, or heldout:N mixed poses per body"),
                        run, summary)


if __name__ == "__main__":
    raise SystemExit(main())
