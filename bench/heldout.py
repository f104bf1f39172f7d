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
(default 8), ``--seed``, ``--transitions N`` per body (default 3: rest → mixed pose in 24
frames, dressed as a sequence). Transitions are also made, the same way, to the shared
poses that have no sequence in the assets (:data:`SHARED_POSE_TRANSITIONS`).

For every transition it also measures the total slip, the p99 over vertices of |garment
displacement − bound body point displacement| from the first frame to the last, and the
same for a cold dress of the last frame: a vertex that slips ``s`` over the transition
slips at least ``s / (frames − 1)`` on some frame, so the p99 of ``total / (frames − 1)``
is about the least worst-frame temporal measure any sequence that ends at that dress could
reach (the per-frame p99 is over vertices, so it is a guide, not a strict bound).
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
#: Frames of a held-out transition (as the assets' own sequences).
TRANSITION_FRAMES = 24
#: Transitions per body (to its first mixed poses).
TRANSITIONS = 3
#: Shared poses without a sequence in the assets, also reached by a made transition.
SHARED_POSE_TRANSITIONS = ("fight02", "standing02", "fly01")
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
                                                         float, list[np.ndarray]]:
    """``count`` mixed poses of ``body``, their masks, the skinning check error (m) and each
    pose's local joint rotations ``(j, 3, 3)``."""
    root = ROOT / body
    sk = np.load(root / "body" / "skin.npz")
    weights, parents, heads = sk["weights"].astype(np.float64), sk["parents"], sk["joint_heads"]
    rest, faces = load(root / "body" / "rest.obj")
    src = [np.load(root / "poses" / f"{p}.npz") for p in SHARED_POSES]
    check = src[SHARED_POSES.index("fight01")]
    m = skin_matrices(check["local_rotations"], parents, heads, check["root_translation"])
    err = float(np.abs(skin(rest, weights, m) - load(root / "poses" / "fight01.obj")[0]).max())
    rng = np.random.default_rng(seed)
    poses, masks, rotations = [], [], []
    for _ in range(count):
        pick = rng.integers(0, len(src), size=len(parents))
        for j in range(len(parents)):
            if parents[j] >= 0 and rng.random() < KEEP:
                pick[j] = pick[parents[j]]
        local = np.stack([src[pick[j]]["local_rotations"][j] for j in range(len(parents))])
        v = skin(rest, weights, skin_matrices(local, parents, heads, np.zeros(3)))
        poses.append(v)
        masks.append(self_contact(v, faces))
        rotations.append(local)
    return poses, masks, err, rotations


def transition(body: str, local: np.ndarray, frames: int = TRANSITION_FRAMES) -> np.ndarray:
    """Frames ``(frames, nb, 3)`` from the rest pose to the pose of local rotations ``local``
    ``(j, 3, 3)``: each joint's rotation slerped from the identity at ``t = i / (frames - 1)``,
    as the assets' own ``sequences/*_transition.npz`` are made."""
    from scipy.spatial.transform import Rotation

    root = ROOT / body
    sk = np.load(root / "body" / "skin.npz")
    weights, parents, heads = sk["weights"].astype(np.float64), sk["parents"], sk["joint_heads"]
    rest = load(root / "body" / "rest.obj")[0]
    axis_angle = Rotation.from_matrix(local).as_rotvec()
    out = []
    for i in range(frames):
        r = Rotation.from_rotvec(axis_angle * (i / (frames - 1))).as_matrix()
        out.append(skin(rest, weights, skin_matrices(r, parents, heads, np.zeros(3))))
    return np.stack(out)


def run_transitions(body: str, targets: list[tuple[str, np.ndarray]]) -> list[dict]:
    """Every garment of ``body`` over transitions rest → the poses of ``targets`` (label,
    local rotations ``(j, 3, 3)``): the temporal measure of ``bench/sequence.py`` per
    frame, the stretch of each frame, the total slip over the transition, and a cold dress
    of the last frame for comparison."""
    import redress
    from sequence import bound_points

    seqs = [(label, transition(body, r)) for label, r in targets]
    rest = load(ROOT / body / "body" / "rest.obj")
    rows = []
    for g in SHARED_GARMENTS[body]:
        b = redress.bind(load(ROOT / body / "garments" / f"{g}.obj"), rest)
        for label, frames in seqs:
            temporal, p99, prev, slips = [], [], None, []
            first = None
            for i, r in enumerate(b.dress_sequence(frames)):
                bp = bound_points(b, frames[i])
                if prev is not None:
                    # bench/sequence.py's temporal_p99_mm, keeping the per-vertex slips
                    slips.append(np.linalg.norm((r.vertices - prev[0]) - (bp - prev[1]), axis=1))
                    temporal.append(float(1000.0 * np.percentile(slips[-1], 99)))
                else:
                    first = (r.vertices, bp)
                p99.append(float(r.report["stretch_p99"]))
                prev = (r.vertices, bp)
            cold = b.dress(frames[-1])

            def total_slip_mm(last: np.ndarray, first=first, prev=prev) -> float:
                d = (last - first[0]) - (prev[1] - first[1])
                return float(1000.0 * np.percentile(np.linalg.norm(d, axis=1), 99))

            # Where the worst frame's slips are: vertices bound to a body triangle that
            # touches the self-contact mask of that frame (the assets' rule).
            w = int(np.argmax(temporal))
            zone = self_contact(frames[w + 1], rest[1])[rest[1][np.asarray(b.anchors[0])]].any(1)
            slip = slips[w]
            top = slip >= np.percentile(slip, 99)
            row = {"garment": g, "pose": label, "temporal_max_mm": max(temporal),
                   "temporal_worst_frame": 1 + w,
                   "temporal_median_mm": float(np.median(temporal)),
                   "total_slip_mm": total_slip_mm(prev[0]),
                   "cold_total_slip_mm": total_slip_mm(cold.vertices),
                   "stretch_p99_worst": max(p99), "stretch_p99_last": p99[-1],
                   "cold_stretch_p99_last": float(cold.report["stretch_p99"]),
                   "worst_frame_top_share_in_zone": float(zone[top].mean()),
                   "worst_frame_p99_outside_zone_mm": float(1000 * np.percentile(slip[~zone], 99))
                   if (~zone).any() else 0.0}
            rows.append(row)
            print(f"{g} × rest→{label}: temporal max {row['temporal_max_mm']:.2f} mm "
                  f"(frame {row['temporal_worst_frame']}), total slip {row['total_slip_mm']:.0f} "
                  f"mm (cold {row['cold_total_slip_mm']:.0f}), stretch p99 last {p99[-1]:.3f} "
                  f"(cold {row['cold_stretch_p99_last']:.3f})", flush=True)
    return rows


def run_body(body: str, count: int, seed: int) -> tuple[dict, list[np.ndarray]]:
    import redress
    from redress.quality import figures_for_vertices

    poses, masks, err, rotations = make_poses(body, count, seed)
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
    return {"body": body, "skinning_check_m": err, "rows": rows}, rotations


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
    trans = [r for b in data["bodies"] for r in b.get("transitions", [])]
    if trans:
        tmax = np.array([r["temporal_max_mm"] for r in trans])
        lines += [
            "", "## Transitions", "",
            f"Rest → each body's first mixed poses (mix…) and the shared poses without a "
            f"sequence in the assets ({', '.join(SHARED_POSE_TRANSITIONS)}) in "
            f"{TRANSITION_FRAMES} frames "
            "(joint rotations slerped from the identity, as the assets' "
            "`sequences/*_transition.npz`), dressed with `Binding.dress_sequence` (defaults). "
            "Temporal measure of `bench/sequence.py` (p99 over garment vertices of |garment "
            "displacement − bound body point displacement| between frames; target ≤ 5 mm on "
            f"every frame): worst {tmax.max():.2f} mm, median of the per-case worst "
            f"{np.median(tmax):.2f} mm, {int((tmax <= 5.0).sum())}/{len(trans)} cases ≤ 5 mm. "
            "These mixed poses bend joints further than the shared sequences (run01, fight01), "
            "and 24 frames is fast for them; a cold dress of every frame jumps far more. On "
            "the worst frame, the share of the 1% largest slips on vertices bound next to the "
            "frame's self-contact zone (README mask) and the p99 over the vertices bound "
            "elsewhere say how much of it is the creases. Total slip: p99 over vertices of "
            "|garment − bound body point displacement| from the first frame to the last, of "
            "the sequence and of a cold dress of the last frame; spread evenly over the "
            f"{TRANSITION_FRAMES - 1} frame steps it gives the even-slip figure, about the "
            "least worst-frame temporal measure a sequence ending at that dress can reach "
            f"({int(sum(r['cold_total_slip_mm'] / (TRANSITION_FRAMES - 1) > 5.0 for r in trans))}"
            f"/{len(trans)} cases above 5 mm for the cold dress).",
            "",
            "| garment | to pose | temporal worst mm (frame) | temporal median mm | worst frame: "
            "top 1% in self-contact / p99 elsewhere mm | total slip mm: sequence / cold (even "
            "slip mm per frame) | stretch p99 worst frame | stretch p99 last frame | cold "
            "dress of the last frame |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        steps = TRANSITION_FRAMES - 1
        for r in trans:
            lines.append(f"| {r['garment']} | {r['pose']} | {r['temporal_max_mm']:.2f} "
                         f"({r['temporal_worst_frame']}) | {r['temporal_median_mm']:.2f} | "
                         f"{100 * r['worst_frame_top_share_in_zone']:.0f}% / "
                         f"{r['worst_frame_p99_outside_zone_mm']:.2f} | "
                         f"{r['total_slip_mm']:.0f} / {r['cold_total_slip_mm']:.0f} "
                         f"({r['cold_total_slip_mm'] / steps:.1f}) | "
                         f"{r['stretch_p99_worst']:.3f} | {r['stretch_p99_last']:.3f} | "
                         f"{r['cold_stretch_p99_last']:.3f} |")
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=8, help="poses per body (default 8)")
    ap.add_argument("--seed", type=int, default=7, help="random seed (default 7)")
    ap.add_argument("--transitions", type=int, default=TRANSITIONS,
                    help=f"transitions rest → mixed pose per body (default {TRANSITIONS}; the "
                    f"transitions to {', '.join(SHARED_POSE_TRANSITIONS)} always run)")
    ap.add_argument("--out", default=str(REPO / "bench"), help="output folder")
    args = ap.parse_args(argv)
    if not (ROOT / "female" / "body" / "skin.npz").is_file():
        print(f"heldout bench: no shared assets at {ROOT}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    bodies = []
    for body in SHARED_GARMENTS:
        row, rotations = run_body(body, args.poses, args.seed)
        targets = [(f"mix{k}", r) for k, r in enumerate(rotations[:args.transitions])]
        targets += [(p, np.load(ROOT / body / "poses" / f"{p}.npz")["local_rotations"])
                    for p in SHARED_POSE_TRANSITIONS]
        row["transitions"] = run_transitions(body, targets)
        bodies.append(row)
    data = {"machine": machine_line(), "seed": args.seed, "poses": args.poses,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "bodies": bodies, "elapsed_s": time.perf_counter() - t0}
    write_results(Path(args.out), "heldout_results.json", "HELDOUT.md", data, write_markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
