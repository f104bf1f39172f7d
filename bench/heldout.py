"""Held-out poses: new poses mixed from the shared mocap poses, for the general case.

The shared assets have five poses per body. To see how redress does on poses it was never
tuned on, this benchmark makes new ones (seeded): each joint takes its local rotation from
one of the five poses, picked per joint, a child keeping its parent's pick with probability
``KEEP``, so that whole limbs come from one pose and limbs from different poses meet; the
body is skinned with its own weights (``body/skin.npz``, the formula of the assets' README,
checked against ``poses/fight01.obj`` first), and each pose gets the README's self-contact
mask (the point 2 mm out along the area-weighted vertex normal inside the posed body,
generalized winding number > 0.5). Every shared garment is dressed on its body's poses and
scored with :func:`redress.quality.figures_for_vertices` (exact winding-number inside test).

Writes ``bench/heldout_results.json`` and ``bench/HELDOUT.md``; reads ``../shared/assets``
(or ``REDRESS_SHARED_ASSETS``) and fails with a message without it. ``--poses N`` per body
(default 8), ``--seed``.
"""

from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))

from common import SHARED, SHARED_GARMENTS, SHARED_POSES, load, machine_line, write_results  # noqa: E402,I001

ROOT = SHARED / "makehuman"
#: Probability that a joint takes its parent's pose.
KEEP = 0.85
FIELDS = ("inside", "crossing_edges", "crossing_edge_share", "stretch_p99", "stretch_max",
          "cusp_share", "nan", "pinched")


def skin_matrices(local: np.ndarray, parents: np.ndarray, heads: np.ndarray,
                  root_translation: np.ndarray) -> np.ndarray:
    """(j, 4, 4) skinning matrices from local rotations (j, 3, 3) in world-aligned frames."""
    n = len(parents)
    world = np.zeros((n, 3, 3))
    joint = np.zeros((n, 3))
    for j in range(n):
        p = parents[j]
        if p < 0:
            world[j], joint[j] = local[j], heads[j] + root_translation
        else:
            world[j] = world[p] @ local[j]
            joint[j] = joint[p] + world[p] @ (heads[j] - heads[p])
    m = np.zeros((n, 4, 4))
    m[:, :3, :3] = world
    m[:, :3, 3] = joint - np.einsum("nij,nj->ni", world, heads)
    m[:, 3, 3] = 1.0
    return m


def skin(rest: np.ndarray, weights: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Linear blend skinning: (n, 3) posed positions."""
    h = np.c_[rest, np.ones(len(rest))]
    return np.einsum("vj,jab,vb->va", weights, m[:, :3, :], h, optimize=True)


def self_contact(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The assets' mask: 2 mm out along the area-weighted vertex normal is inside."""
    from redress import _core

    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
    return np.asarray(_core.winding_number(v, f, v + 0.002 * vn)) > 0.5


def make_poses(body: str, count: int, seed: int) -> tuple[list[np.ndarray], list[np.ndarray],
                                                         float]:
    """``count`` mixed poses of ``body``, their masks, and the skinning check error (m)."""
    root = ROOT / body
    sk = np.load(root / "body" / "skin.npz")
    weights, parents, heads = sk["weights"].astype(np.float64), sk["parents"], sk["joint_heads"]
    rest, faces = load(root / "body" / "rest.obj")
    src = [np.load(root / "poses" / f"{p}.npz") for p in SHARED_POSES]
    check = src[SHARED_POSES.index("fight01")]
    m = skin_matrices(check["local_rotations"], parents, heads, check["root_translation"])
    err = float(np.abs(skin(rest, weights, m) - load(root / "poses" / "fight01.obj")[0]).max())
    rng = np.random.default_rng(seed)
    poses, masks = [], []
    for _ in range(count):
        pick = rng.integers(0, len(src), size=len(parents))
        for j in range(len(parents)):
            if parents[j] >= 0 and rng.random() < KEEP:
                pick[j] = pick[parents[j]]
        local = np.stack([src[pick[j]]["local_rotations"][j] for j in range(len(parents))])
        v = skin(rest, weights, skin_matrices(local, parents, heads, np.zeros(3)))
        poses.append(v)
        masks.append(self_contact(v, faces))
    return poses, masks, err


def run_body(body: str, count: int, seed: int) -> dict:
    import redress
    from redress.quality import figures_for_vertices

    poses, masks, err = make_poses(body, count, seed)
    rest = load(ROOT / body / "body" / "rest.obj")
    rows = []
    for g in SHARED_GARMENTS[body]:
        b = redress.bind(load(ROOT / body / "garments" / f"{g}.obj"), rest)
        for k, (v, mask) in enumerate(zip(poses, masks)):
            r = b.dress(v)
            f = figures_for_vertices(r.vertices, b, v, rest[1], mask, pinched=r.pinched)
            row = {"garment": g, "pose": k, "ms": float(r.timings_ms["total"]),
                   "mask_vertices": int(mask.sum()), **{key: f[key] for key in FIELDS}}
            rows.append(row)
            print(f"{g} × mix{k}: inside {row['inside']}, crossing {row['crossing_edges']}, "
                  f"p99 {row['stretch_p99']:.3f}, cusp {100 * row['cusp_share']:.2f}%",
                  flush=True)
    return {"body": body, "skinning_check_m": err, "rows": rows}


def write_markdown(path: Path, data: dict) -> None:
    from redress.io.atomic import atomic_write

    rows = [r for b in data["bodies"] for r in b["rows"]]
    p99 = np.array([r["stretch_p99"] for r in rows])
    smax = np.array([r["stretch_max"] for r in rows])
    cusp = np.array([r["cusp_share"] for r in rows])
    share = np.array([r["crossing_edge_share"] for r in rows])
    lines = [
        "# redress on held-out poses", "",
        "Generated by `bench/heldout.py` (`make bench-heldout`); do not edit by hand. Raw "
        "figures: [`heldout_results.json`](heldout_results.json).", "",
        f"- Machine: {data['machine']}; date {data['date']}; seed {data['seed']}",
        f"- {data['poses']} poses per body mixed joint by joint from the five shared mocap "
        f"poses (a child keeps its parent's pose with probability {KEEP}), skinned with the "
        "body's own weights (checked against `poses/fight01.obj`: "
        + ", ".join(f"{b['body']} {1e6 * b['skinning_check_m']:.1f} µm" for b in data["bodies"])
        + "), self-contact masks as the assets' README defines them; figures "
        "`redress.quality.figures_for_vertices` (exact inside test), outside self-contact.",
        "", "## Summary", "",
        "| figure | target (issue) | result |", "| --- | --- | --- |",
        f"| vertices inside the body | 0 (foundation, drape) | "
        f"{int(sum(r['inside'] for r in rows))} in all, {sum(r['inside'] == 0 for r in rows)}/"
        f"{len(rows)} cases at 0 |",
        f"| NaN | none | {int(sum(r['nan'] for r in rows))} |",
        f"| edges crossing the body | ≤ 0.5% / ≤ 0.2% | worst {100 * share.max():.3f}%; "
        f"{int((share == 0).sum())}/{len(rows)} cases with none |",
        f"| stretch p99 | ≤ 10% / ≤ 3% | median {np.median(p99):.3f}, worst "
        f"{p99.max():.3f}; {int((p99 <= 0.10).sum())}/{len(rows)} ≤ 10% |",
        f"| stretch max | ≤ 25% | median {np.median(smax):.2f}; {int((smax <= 0.25).sum())}/"
        f"{len(rows)} |",
        f"| cusp share | ≤ 1% | median {100 * np.median(cusp):.2f}%, worst "
        f"{100 * cusp.max():.2f}%; {int((cusp <= 0.01).sum())}/{len(rows)} |",
        "", "## Per case", "",
        "| garment | pose | self-contact vertices | inside | crossing edges | stretch p99 | "
        "stretch max | cusp share | ms |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(f"| {r['garment']} | mix{r['pose']} | {r['mask_vertices']} | {r['inside']} | "
                     f"{r['crossing_edges']} ({100 * r['crossing_edge_share']:.3f}%) | "
                     f"{r['stretch_p99']:.3f} | {r['stretch_max']:.2f} | "
                     f"{100 * r['cusp_share']:.2f}% | {r['ms']:.0f} |")
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=8, help="poses per body (default 8)")
    ap.add_argument("--seed", type=int, default=7, help="random seed (default 7)")
    ap.add_argument("--out", default=str(REPO / "bench"), help="output folder")
    args = ap.parse_args(argv)
    if not (ROOT / "female" / "body" / "skin.npz").is_file():
        print(f"heldout bench: no shared assets at {ROOT}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    bodies = [run_body(b, args.poses, args.seed) for b in SHARED_GARMENTS]
    data = {"machine": machine_line(), "seed": args.seed, "poses": args.poses,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "bodies": bodies, "elapsed_s": time.perf_counter() - t0}
    write_results(Path(args.out), "heldout_results.json", "HELDOUT.md", data, write_markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
