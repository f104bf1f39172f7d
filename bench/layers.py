"""Multi-layer benchmark: layered garments and the pieces of one mesh on the shared poses.

Reads ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``) and fails with a message when it is
absent. For the layered pairs of the layers issue (``female_sportsuit01`` under
``female_casualsuit01``, ``male_casualsuit03`` under ``male_casualsuit01``) in every shared
pose it measures

(a) the share of the outer layer's edges that cross the inner layer's triangles outside the
    body's self-contact zones (an edge is in the zone when either end's closest posed body
    triangle touches a ``<pose>_selfcontact.npy`` vertex, as in :mod:`redress.quality`);
    target at most 0.1%;
(b) per layer, the single-garment figures (:func:`redress.quality.figures_for_vertices`,
    exact winding-number inside test): inside count and body-crossing edges outside
    self-contact, stretch p99 and max, cusp share;
(c) the median total time of the layered dress against the sum of the medians of the two
    garments dressed alone (each bound on its own; the three dresses called in turn, round
    after round, so that load changes hit them alike): the issue's "no more than about N
    times one layer", checked as a ratio of at most ``COST_TARGET``;
(d) the rest repair of each layer (vertices moved, largest move, inside after).

For every shared garment with several connected pieces (:func:`redress.layers.bind_pieces`)
it measures (a) between each piece and the pieces under it.

For the same pairs on every shared transition sequence (``sequences/<pose>_transition.npz``,
24 frames from the rest pose) it runs :meth:`redress.layers.LayeredBinding.dress_sequence`
and measures per frame (a) (the last frame with the pose's self-contact mask, the others
unmasked, as ``bench/sequence.py``), each layer's temporal measure (p99 over its vertices of
|displacement − displacement of its rest body point|, :func:`redress.layers.body_anchors`),
frame 0 against each layer's repaired rest fit, and the warm frames' median time against a
cold layered dress of the same frame.

Writes ``bench/layers_results.json`` and ``bench/LAYERS.md``; ``--quick``: one pair, one pose.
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

from common import SHARED, SHARED_POSES, load, machine_line, write_results  # noqa: E402

ROOT = SHARED / "makehuman"
PAIRS = {"female": ("female_sportsuit01", "female_casualsuit01"),
         "male": ("male_casualsuit03", "male_casualsuit01")}
CROSSING_TARGET = 0.001
#: "About N times one layer": the layered dress within this factor of the N single dresses.
COST_TARGET = 1.2
RUNS = 7


def _zone_edges(x: np.ndarray, edges: np.ndarray, bv: np.ndarray, bf: np.ndarray,
                mask: np.ndarray) -> np.ndarray:
    from redress.quality import signed_distance

    _, tri, _ = signed_distance(bv, bf, x)
    zone = mask[bf[tri]].any(axis=1)
    return zone[edges[:, 0]] | zone[edges[:, 1]]


def crossing_share(outer, inners, bv, bf, mask) -> tuple[int, float]:
    """Edges of ``outer`` (a DressResult) through any of ``inners`` outside self-contact."""
    from redress import _core

    x, e = outer.vertices, outer.binding.edges
    a, b = np.ascontiguousarray(x[e[:, 0]]), np.ascontiguousarray(x[e[:, 1]])
    cross = np.zeros(len(e), dtype=bool)
    for r in inners:
        cross |= np.asarray(_core.segments_cross(r.vertices, r.faces, a, b))
    cross &= ~_zone_edges(x, e, bv, bf, mask)
    return int(cross.sum()), float(cross.sum() / max(len(e), 1))


def _interleaved_median_ms(fns) -> list[float]:
    """Median ms of each of ``fns`` over ``RUNS`` rounds that call each once in turn, so a
    change of machine load between them (this machine is shared) hits all alike."""
    ts: list[list[float]] = [[] for _ in fns]
    for _ in range(RUNS):
        for t, fn in zip(ts, fns):
            t0 = time.perf_counter()
            fn()
            t.append(1e3 * (time.perf_counter() - t0))
    return [float(np.median(t)) for t in ts]


def run_pair(body: str, poses: list[str]) -> dict:
    import redress
    from redress.layers import bind_layers
    from redress.quality import figures_for_vertices

    root = ROOT / body
    rest = load(root / "body" / "rest.obj")
    names = PAIRS[body]
    garments = [load(root / "garments" / f"{g}.obj") for g in names]
    layered = bind_layers(garments, rest)
    singles = [redress.bind(g, rest) for g in garments]
    rows = []
    for pose in poses:
        bv, bf = load(root / "poses" / f"{pose}.obj")
        mask = np.load(root / "poses" / f"{pose}_selfcontact.npy")
        results = layered.dress(bv)
        count, share = crossing_share(results[1], results[:1], bv, bf, mask)
        per_layer = []
        for name, r in zip(names, results):
            q = figures_for_vertices(r.vertices, r.binding, bv, bf, mask, pinched=r.pinched)
            per_layer.append({"garment": name, **{k: q[k] for k in (
                "inside", "crossing_edges", "stretch_p99", "stretch_max", "cusp_share")}})
        t_layered, *t_single = _interleaved_median_ms(
            [lambda bv=bv: layered.dress(bv)] + [lambda b=b, bv=bv: b.dress(bv) for b in singles])
        rows.append({
            "pose": pose, "crossing_edges": count, "crossing_share": share,
            "met": share <= CROSSING_TARGET, "layers": per_layer,
            "layered_ms": t_layered, "single_ms": t_single,
            "ratio_to_singles": t_layered / sum(t_single),
        })
        print(f"{body} x {pose}: outer edges through the inner {100 * share:.3f}% "
              f"({count}), layered {t_layered:.0f} ms vs singles {sum(t_single):.0f} ms",
              flush=True)
    bound_p99 = []
    for b in layered.bindings:
        e = np.asarray(b.edges)
        rest_len = np.linalg.norm(b.rest_vertices[e[:, 1]] - b.rest_vertices[e[:, 0]], axis=1)
        bound_len = np.linalg.norm(b.bound_vertices[e[:, 1]] - b.bound_vertices[e[:, 0]], axis=1)
        bound_p99.append(float(np.percentile(np.maximum(bound_len / rest_len - 1.0, 0.0), 99)))
    return {"body": body, "garments": list(names), "rest_repair": layered.repair_reports,
            "inner_yield": layered.yield_reports, "bound_stretch_p99": bound_p99,
            "poses": rows}


def run_pieces(poses: list[str]) -> list[dict]:
    import redress
    from redress.layers import bind_pieces, connected_pieces

    out = []
    for body in PAIRS:
        root = ROOT / body
        rest = load(root / "body" / "rest.obj")
        for path in sorted((root / "garments").glob("*.obj")):
            mesh = redress.read_mesh(path)
            n_pieces = int(connected_pieces(mesh.faces, len(mesh.vertices)).max()) + 1
            if n_pieces < 2:
                continue
            pieces = bind_pieces(mesh, rest)
            rows = []
            for pose in poses:
                bv, bf = load(root / "poses" / f"{pose}.obj")
                mask = np.load(root / "poses" / f"{pose}_selfcontact.npy")
                rs = pieces.layers.dress(bv)
                counts = [crossing_share(rs[k], rs[:k], bv, bf, mask)[0] for k in range(1, len(rs))]
                edges = sum(len(r.binding.edges) for r in rs[1:])
                share = sum(counts) / max(edges, 1)
                rows.append({"pose": pose, "crossing_edges": int(sum(counts)),
                             "crossing_share": share, "met": share <= CROSSING_TARGET})
            print(f"{path.stem} ({n_pieces} pieces): worst "
                  f"{100 * max(r['crossing_share'] for r in rows):.3f}%", flush=True)
            out.append({"garment": path.stem, "pieces": n_pieces, "order": [int(k) for k in pieces.order],
                        "poses": rows})
    return out


def _yield_lines(p: dict) -> list[str]:
    """The rest fit's inner yield and bound stretch of a pair, as Markdown lines."""
    y = (p.get("inner_yield") or [{}])[0]
    lines = []
    if y:
        lines.append(f"Inner layer pressed under the outer at rest (`layer_yield`): "
                     f"{y['pressed']} vertices, largest move {1000 * y['max_move']:.1f} mm, "
                     f"{y['above_after']} left above it for the outer's repair to push out.")
    if p.get("bound_stretch_p99"):
        lines.append("Bound (repaired rest) stretch p99 against the garments as modelled: "
                     + ", ".join(f"{g} {s:.3f}" for g, s in zip(p["garments"],
                                                                p["bound_stretch_p99"])) + ".")
    return [*lines, ""] if lines else []


SEQUENCES = ("run01", "fight01")
TEMPORAL_TARGET_MM = 5.0


def run_sequences(body: str, sequences: tuple[str, ...] = SEQUENCES) -> list[dict]:
    """The layered pair of ``body`` over each transition sequence (see the module text)."""
    from redress.io.mesh import MeshData
    from redress.layers import bind_layers, body_anchors

    root = ROOT / body
    rest = load(root / "body" / "rest.obj")
    garments = [load(root / "garments" / f"{g}.obj") for g in PAIRS[body]]
    layered = bind_layers(garments, rest)
    # The cold dresses get their own binding: a dress keeps closest-triangle hints in its
    # binding, which would otherwise pass from the cold dress to the next warm frame.
    cold_layered = bind_layers(garments, rest)
    anchors = [body_anchors(b.bound_vertices, MeshData(*rest)) for b in layered.bindings]
    out = []
    for seq in sequences:
        frames = np.load(root / "sequences" / f"{seq}_transition.npz")["vertices"]
        last_mask = np.load(root / "poses" / f"{seq}_selfcontact.npy")
        none = np.zeros(len(rest[0]), dtype=bool)
        shares, counts, temporal, warm_ms, cold_ms, p99 = [], [], [[], []], [], [], [[], []]
        frame0, prev = [], None
        for k, results in enumerate(layered.dress_sequence(frames)):
            mask = last_mask if k == len(frames) - 1 else none
            count, share = crossing_share(results[1], results[:1], frames[k], rest[1], mask)
            counts.append(count)
            shares.append(share)
            points = [np.einsum("nk,nkd->nd", bary, frames[k][rest[1][tri]])
                      for tri, bary in anchors]
            for i, r in enumerate(results):
                p99[i].append(float(r.report["stretch_p99"]))
                if prev is not None:
                    slip = (r.vertices - prev[i][0]) - (points[i] - prev[i][1])
                    temporal[i].append(float(1e3 * np.percentile(np.linalg.norm(slip, axis=1),
                                                                 99)))
            if k == 0:
                frame0 = [float(1e3 * np.linalg.norm(r.vertices - r.binding.bound_vertices,
                                                     axis=1).max())
                          for r in results]
            else:
                warm_ms.append(sum(r.timings_ms["total"] for r in results))
                cold = cold_layered.dress(frames[k])
                cold_ms.append(sum(r.timings_ms["total"] for r in cold))
            prev = [(r.vertices, pt) for r, pt in zip(results, points)]
        row = {"body": body, "sequence": seq, "garments": list(PAIRS[body]),
               "crossing_share_max": max(shares), "crossing_edges_max": max(counts),
               "crossing_share_mean": float(np.mean(shares)),
               "temporal_p99_mm_max": [max(t) for t in temporal],
               "frame0_max_mm": frame0, "stretch_p99_max": [max(v) for v in p99],
               "warm_median_ms": float(np.median(warm_ms)),
               "cold_median_ms": float(np.median(cold_ms))}
        row["speedup"] = row["cold_median_ms"] / row["warm_median_ms"]
        out.append(row)
        print(f"{body} x {seq} (layered sequence): outer through the inner max "
              f"{100 * row['crossing_share_max']:.3f}%, temporal max "
              f"{', '.join(f'{t:.2f}' for t in row['temporal_p99_mm_max'])} mm, frame 0 "
              f"{', '.join(f'{t:.2f}' for t in frame0)} mm, warm {row['warm_median_ms']:.0f} "
              f"vs cold {row['cold_median_ms']:.0f} ms", flush=True)
    return out


def _sequence_lines(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["## Layered sequences (`LayeredBinding.dress_sequence`)", "",
             "Each layer warm-started from its own previous frame with the budget of "
             "`Binding.dress_sequence`, over the layers beneath in the same frame. Outer edges "
             "through the inner: worst frame (the last frame masked by the pose's self-contact "
             "zone, the others unmasked). Temporal: worst frame, per layer (inner, outer), "
             f"target ≤ {TEMPORAL_TARGET_MM:g} mm. Frame 0 (the rest pose): largest move from "
             "each layer's repaired rest fit. Time: median over frames 1–23 of the layered "
             "warm frame against a cold layered dress of the same frame.", "",
             "| pair | sequence | outer edges through the inner, worst frame (mean) | "
             "temporal p99 mm inner / outer | frame 0 mm inner / outer | stretch p99 worst "
             "inner / outer | warm / cold ms |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        t = r["temporal_p99_mm_max"]
        lines.append(
            f"| {r['garments'][0]} under {r['garments'][1]} | {r['sequence']} | "
            f"{100 * r['crossing_share_max']:.3f}% ({r['crossing_edges_max']}; mean "
            f"{100 * r['crossing_share_mean']:.3f}%) | {t[0]:.2f} / {t[1]:.2f} | "
            f"{r['frame0_max_mm'][0]:.2f} / {r['frame0_max_mm'][1]:.2f} | "
            f"{r['stretch_p99_max'][0]:.3f} / {r['stretch_p99_max'][1]:.3f} | "
            f"{r['warm_median_ms']:.0f} / {r['cold_median_ms']:.0f} ({r['speedup']:.2f}×) |")
    return lines + [""]


def write_markdown(path: Path, data: dict) -> None:
    from redress.io.atomic import atomic_write

    pairs, pieces = data["pairs"], data["pieces"]
    rows = [r for p in pairs for r in p["poses"]] + [r for g in pieces for r in g["poses"]]
    met = sum(r["met"] for r in rows)
    pair_rows = [r for p in pairs for r in p["poses"]]
    mean = float(np.mean([r["crossing_share"] for r in pair_rows])) if pair_rows else 0.0
    ratios = [r["ratio_to_singles"] for r in pair_rows]
    lines = [
        "# redress multi-layer benchmark", "",
        "Generated by `bench/layers.py`; do not edit by hand. Raw figures in",
        "[`layers_results.json`](layers_results.json).", "",
        f"- Machine: {data['machine']}",
        f"- Date: {data['date']}; {RUNS} timed runs per dress (median)", "",
        "## Acceptance targets", "",
        "| target | measured | met |", "| --- | --- | --- |",
        f"| outer-layer edges crossing an inner layer outside self-contact ≤ 0.1% (pairs and "
        f"pieces, every pose) | {met}/{len(rows)} poses; pairs mean {100 * mean:.3f}%, worst "
        f"{100 * max((r['crossing_share'] for r in rows), default=0):.3f}% | "
        f"{'yes' if met == len(rows) else '**no**'} |",
        f"| N layers cost about N times one layer (layered ≤ {COST_TARGET:.1f} × the sum of "
        f"the single dresses, every pose) | ratio {min(ratios, default=0):.2f}–"
        f"{max(ratios, default=0):.2f}, median {float(np.median(ratios)) if ratios else 0:.2f} | "
        f"{'yes' if all(r <= COST_TARGET for r in ratios) else '**no**'} |",
        "", "## Layered pairs", "",
    ]
    for p in pairs:
        inner, outer = p["garments"]
        lines += [f"### {inner} under {outer} ({p['body']})", "",
                  "Rest repair: " + "; ".join(
                      f"{g}: {r.get('moved', 0)} vertices moved, largest "
                      f"{1000 * r.get('max_move', 0.0):.1f} mm, {r.get('inside_after', 0)} "
                      "inside after" for g, r in zip(p["garments"], p["rest_repair"])), "",
                  *_yield_lines(p),
                  "| pose | outer edges through the inner | layer | inside | body-crossing "
                  "edges | stretch p99 | stretch max | cusp share | layered ms | singles ms "
                  "| ratio |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
                  "| --- |"]
        for r in p["poses"]:
            for k, q in enumerate(r["layers"]):
                head = (f"| {r['pose']} | {100 * r['crossing_share']:.3f}% "
                        f"({r['crossing_edges']}) " if k == 0 else "| ″ | ″ ")
                tail = (f"| {r['layered_ms']:.0f} | {sum(r['single_ms']):.0f} | "
                        f"{r['ratio_to_singles']:.2f} |" if k == 0 else "| ″ | ″ | ″ |")
                lines.append(f"{head}| {q['garment']} | {q['inside']} | {q['crossing_edges']} "
                             f"| {q['stretch_p99']:.3f} | {q['stretch_max']:.2f} | "
                             f"{100 * q['cusp_share']:.2f}% {tail}")
        lines.append("")
    lines += ["## Pieces of one mesh (`bind_pieces`)", "",
              "| garment | pieces | order (inner → outer) | "
              + " | ".join(SHARED_POSES) + " |",
              "| --- | --- | --- | " + " | ".join("---" for _ in SHARED_POSES) + " |"]
    for g in pieces:
        by_pose = {r["pose"]: r for r in g["poses"]}
        cells = [f"{100 * by_pose[p]['crossing_share']:.3f}%" if p in by_pose else "–"
                 for p in SHARED_POSES]
        lines.append(f"| {g['garment']} | {g['pieces']} | {g['order']} | " + " | ".join(cells)
                     + " |")
    lines.append("")
    lines += _sequence_lines(data.get("sequences", []))
    with atomic_write(path, "w") as fh:
        fh.write("\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one pair in one pose, no pieces")
    ap.add_argument("--out", default=str(REPO / "bench"), help="output folder")
    args = ap.parse_args(argv)
    if not ROOT.is_dir():
        print(f"layers bench: no shared assets at {ROOT}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    poses = SHARED_POSES[:1] if args.quick else SHARED_POSES
    bodies = list(PAIRS)[:1] if args.quick else list(PAIRS)
    pairs = [run_pair(b, poses) for b in bodies]
    pieces = [] if args.quick else run_pieces(poses)
    sequences = [] if args.quick else [r for b in bodies for r in run_sequences(b)]
    machine = machine_line()
    data = {"quick": args.quick, "machine": machine,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "target_crossing_share": CROSSING_TARGET, "pairs": pairs, "pieces": pieces,
            "sequences": sequences,
            "elapsed_s": time.perf_counter() - t0}
    write_results(Path(args.out), "layers_results.json", "LAYERS.md", data, write_markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
