"""Animation-sequence benchmark: ``Binding.dress_sequence`` on the MakeHuman transition sequences.

For every body, garment and transition sequence
(``<body>/sequences/{run01,fight01}_transition.npz``, key ``vertices`` ``(24, nb, 3)``, frame 0
= rest body, frame 23 = the pose) it measures

(a) per-frame quality figures (:func:`redress.quality.figures`, ``exact=False``) of the warm
    sequence and of a cold :meth:`Binding.dress` of the same frame (the last frame with the
    pose's self-contact mask, the others unmasked);
(b) the temporal measure: per frame ``k >= 1`` the p99 over garment vertices of
    ``|garment displacement - displacement of its bound body point|`` in mm;
(c) median ``timings_ms['total']`` of the warm frames after the first vs cold dresses;
(d) frame 0 vs ``binding.bound_vertices`` (max and p99 distance, mm);
(e) peak RSS of 24 vs 240 frames (the sequence played 10 times, generated lazily), each in
    its own subprocess.

Writes ``bench/sequence_results.json`` and ``bench/SEQUENCE.md``. ``--quick``: one garment
on one sequence.
"""

from __future__ import annotations

import argparse
import datetime
import json
import resource
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))

from common import SHARED, load, machine_line, page_head, write_results  # noqa: E402

ROOT = SHARED / "makehuman"
GARMENTS = {
    "female": ["female_sportsuit01", "female_casualsuit01"],
    "male": ["male_casualsuit01", "male_casualsuit03"],
}
SEQUENCES = ["run01", "fight01"]
#: Cases whose peak memory is measured over 24 and 240 frames (full run).
MEMORY_CASES = [("female", "female_sportsuit01", "run01"), ("male", "male_casualsuit01", "run01")]
FIGURES = ["inside", "crossing_edge_share", "stretch_p99", "stretch_max", "cusp_share"]
#: The drape issue's single-pose figures (stretch is checked against the rest garment;
#: crossing and cusp are shares of edges): a warm frame meets one when it is at or under it.
DRAPE_FIGURES = {
    "inside": 0.0,
    "crossing_edge_share": 0.002,
    "stretch_p99": 0.03,
    "stretch_max": 0.25,
    "cusp_share": 0.01,
}
#: Where the cold dress of the same frame misses a figure too (the LBS bodies stretch their
#: own skin past what the garment can follow, so stretch p99 <= 3% is out of reach after
#: the first frames), the warm frame meets it when it is at most the cold figure times
#: (1 + REL) plus ABS (inside: no more than cold, exactly).
TOLERANCE = {
    "inside": (0.0, 0.0),
    "crossing_edge_share": (0.10, 5e-4),
    "stretch_p99": (0.10, 5e-3),
    "stretch_max": (0.10, 2e-2),
    "cusp_share": (0.10, 5e-4),
}
TEMPORAL_TARGET_MM = 5.0
FRAME0_TARGET_MM = 1.0
SPEEDUP_TARGET = 2.0


def sequence_path(body: str, seq: str) -> Path:
    return ROOT / body / "sequences" / f"{seq}_transition.npz"


def load_sequence(body: str, seq: str) -> np.ndarray:
    """Frames ``(f, nb, 3)`` float64, metres."""
    with np.load(sequence_path(body, seq)) as z:
        return np.asarray(z["vertices"], dtype=np.float64)


def bound_points(binding, body: np.ndarray) -> np.ndarray:
    """Body points ``(n, 3)`` the garment vertices are bound to (barycentric on triangles)."""
    tri, bary, _ = binding.anchors
    faces = binding.body_rest.faces
    return np.einsum("nk,nkd->nd", np.asarray(bary), body[faces[np.asarray(tri)]])


def temporal_p99_mm(prev_g: np.ndarray, g: np.ndarray, prev_b: np.ndarray, b: np.ndarray) -> float:
    d = (g - prev_g) - (b - prev_b)
    return float(1000.0 * np.percentile(np.linalg.norm(d, axis=1), 99))


def _figures(result, mask) -> dict:
    from redress import quality

    f = quality.figures(result, selfcontact_mask=mask, exact=False)
    return {k: f[k] for k in FIGURES + ["crossing_edges", "min_distance_mm", "in_zone"]}


def _within_cold(warm: dict, cold: dict, k: str) -> bool:
    rel, abs_ = TOLERANCE[k]
    return bool(warm[k] <= cold[k] * (1.0 + rel) + abs_ + 1e-12)


def _meets(warm: dict, cold: dict) -> dict[str, bool]:
    """Per figure: the warm frame is within the drape issue's figure, or the cold dress of
    the frame misses it too and the warm one is within :data:`TOLERANCE` of the cold one."""
    out = {}
    for k, bound in DRAPE_FIGURES.items():
        ok = warm[k] <= bound + 1e-12
        out[k] = bool(ok or (cold[k] > bound + 1e-12 and _within_cold(warm, cold, k)))
    return out


def _meets_cold(warm: dict, cold: dict) -> dict[str, bool]:
    """The stricter reading, for the record: every figure within tolerance of the cold one."""
    return {k: _within_cold(warm, cold, k) for k in TOLERANCE}


def _walk(binding, results: Iterator, frames: np.ndarray, mask, mask_frame: int) -> list[dict]:
    """Per-frame figures, temporal measure and timings of a stream of results."""
    rows = []
    prev = None
    for k, r in enumerate(results):
        bound = bound_points(binding, frames[k])
        rows.append({
            "frame": k,
            "total_ms": float(r.timings_ms["total"]),
            "timings_ms": {s: float(v) for s, v in r.timings_ms.items()},
            "adjust_passes": int(r.report["adjust_passes"]),
            "rounds": int(r.report["rounds"]),
            "figures": _figures(r, mask if k == mask_frame else None),
            "masked": k == mask_frame,
            "temporal_p99_mm": None if prev is None else temporal_p99_mm(
                prev[0], r.vertices, prev[1], bound),
        })
        if k == 0:
            d = np.linalg.norm(r.vertices - binding.bound_vertices, axis=1) * 1000.0
            rows[0]["frame0_max_mm"] = float(d.max())
            rows[0]["frame0_p99_mm"] = float(np.percentile(d, 99))
        prev = (r.vertices, bound)
    return rows


def skinning_frame_ms(body: str, gpath: Path, rest: Path, seq: str, runs: int = 20) -> float:
    """The skinning-transfer peer's time per frame of the sequence (ms, median over frames
    1–23 of the median of ``runs``): weights transferred once, one LBS evaluation with
    the frame's own skin matrices (the sequence file's ``skin_matrices``)."""
    from redress.reference import SkinningTransfer

    gv, _ = load(gpath)
    bv, bf = load(rest)
    skin = np.load(ROOT / body / "body" / "skin.npz")["weights"]
    st = SkinningTransfer.bind(gv, bv, bf, skin)
    with np.load(sequence_path(body, seq)) as z:
        mats = np.asarray(z["skin_matrices"], dtype=np.float64)
    per_frame = []
    for m in mats[1:]:
        t = []
        for _ in range(runs):
            t0 = time.perf_counter()
            st.pose(m)
            t.append(1e3 * (time.perf_counter() - t0))
        per_frame.append(float(np.median(t)))
    return float(np.median(per_frame))


def run_case(body: str, garment: str, seq: str, options: dict) -> dict:
    import redress

    rest = ROOT / body / "body" / "rest.obj"
    gpath = ROOT / body / "garments" / f"{garment}.obj"
    frames = load_sequence(body, seq)
    mask = np.load(ROOT / body / "poses" / f"{seq}_selfcontact.npy").astype(bool)
    last = len(frames) - 1

    b_warm = redress.bind(gpath, rest)
    b_cold = redress.bind(gpath, rest)
    # Each frame's cold dress right after its warm one: the machine's load drifts over
    # seconds (±25% here), and the warm/cold ratio is only fair under the same load.
    cold_results = []

    def warm_then_cold() -> Iterator:
        for k, r in enumerate(b_warm.dress_sequence(frames, **options)):
            cold_results.append(b_cold.dress(frames[k]))
            yield r

    warm = _walk(b_warm, warm_then_cold(), frames, mask, last)
    wall_warm = sum(r["total_ms"] for r in warm) / 1000.0
    cold = _walk(b_cold, iter(cold_results), frames, mask, last)

    skin_ms = skinning_frame_ms(body, gpath, rest, seq)
    for w, c in zip(warm, cold):
        w["meets"] = _meets(w["figures"], c["figures"])
        w["within_cold"] = _meets_cold(w["figures"], c["figures"])
    warm_ms = float(np.median([r["total_ms"] for r in warm[1:]]))
    cold_ms = float(np.median([r["total_ms"] for r in cold[1:]]))
    temporal = [r["temporal_p99_mm"] for r in warm[1:]]
    temporal_cold = [r["temporal_p99_mm"] for r in cold[1:]]
    worst = {k: float(max(r["figures"][k] for r in warm)) for k in FIGURES}
    worst_cold = {k: float(max(r["figures"][k] for r in cold)) for k in FIGURES}
    failing = {k: [r["frame"] for r in warm if not r["meets"][k]] for k in FIGURES}
    over_cold = {k: [r["frame"] for r in warm if not r["within_cold"][k]] for k in FIGURES}
    summary = {
        "n_vertices": int(len(b_warm.rest_vertices)),
        "frames": len(frames),
        "temporal_p99_mm_max": float(max(temporal)),
        "temporal_p99_mm_median": float(np.median(temporal)),
        "temporal_cold_p99_mm_max": float(max(temporal_cold)),
        "warm_median_ms": warm_ms,
        "cold_median_ms": cold_ms,
        "speedup": cold_ms / warm_ms,
        "skinning_frame_ms": skin_ms,
        "warm_over_skinning": warm_ms / skin_ms,
        "warm_adjust_passes_median": float(np.median([r["adjust_passes"] for r in warm[1:]])),
        "cold_adjust_passes_median": float(np.median([r["adjust_passes"] for r in cold[1:]])),
        "frame0_max_mm": warm[0]["frame0_max_mm"],
        "frame0_p99_mm": warm[0]["frame0_p99_mm"],
        "worst_warm": worst,
        "worst_cold": worst_cold,
        "frames_failing": failing,
        "frames_over_cold": over_cold,
        "wall_warm_s": wall_warm,
    }
    summary["met"] = {
        "quality": not any(failing.values()),
        "temporal": summary["temporal_p99_mm_max"] <= TEMPORAL_TARGET_MM,
        "speed": summary["speedup"] >= SPEEDUP_TARGET,
        "frame0": summary["frame0_max_mm"] <= FRAME0_TARGET_MM,
    }
    return {"body": body, "garment": garment, "sequence": seq, "summary": summary,
            "warm": warm, "cold": cold}


# ----------------------------------------------------------------------------- memory


def _peak_rss_mb() -> dict:
    out = {"ru_maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                out["vmhwm_mb"] = int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return out


def memory_child(body: str, garment: str, seq: str, n_frames: int, options: dict) -> dict:
    """Dress ``n_frames`` frames (the sequence looped, generated lazily); report peak RSS."""
    import redress

    base = load_sequence(body, seq)
    binding = redress.bind(ROOT / body / "garments" / f"{garment}.obj", ROOT / body / "body" / "rest.obj")
    before = _peak_rss_mb()

    def frames() -> Iterator[np.ndarray]:
        for k in range(n_frames):
            yield base[k % len(base)].copy()

    t0 = time.perf_counter()
    done = 0
    prev = None
    temporal_max = 0.0
    for k, r in enumerate(binding.dress_sequence(frames(), **options)):
        bound = bound_points(binding, r.body_vertices)
        # A loop restart (frame 23 -> 0) is a jump, not motion: skip it in the measure.
        if prev is not None and k % len(base) != 0:
            temporal_max = max(temporal_max, temporal_p99_mm(prev[0], r.vertices, prev[1], bound))
        prev = (r.vertices, bound)
        done += 1
    return {"frames": done, "seconds": time.perf_counter() - t0, "before_dress": before,
            "peak": _peak_rss_mb(), "temporal_p99_mm_max": temporal_max}


def run_memory(body: str, garment: str, seq: str, options: dict) -> dict:
    out = {"body": body, "garment": garment, "sequence": seq}
    for n in (24, 240):
        cmd = [sys.executable, str(Path(__file__).resolve()), "--memory-child",
               f"{body},{garment},{seq},{n}", "--options", json.dumps(options)]
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        out[str(n)] = json.loads(res.stdout.strip().splitlines()[-1])
    a, b = out["24"]["peak"]["vmhwm_mb"], out["240"]["peak"]["vmhwm_mb"]
    out["growth_mb"] = b - a
    out["met"] = bool(b - a <= max(0.02 * a, 5.0))
    return out


# ----------------------------------------------------------------------------- report


def _f(x: float, d: int = 2) -> str:
    return f"{x:.{d}f}"


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"


def write_markdown(path: Path, data: dict) -> None:
    from redress.api import SequencePlan
    from redress.io.atomic import atomic_write

    later = SequencePlan({}, {}).later
    budget = ", ".join(f"`sequence_{k}={later[k]}`" for k in
                       ("rounds", "adjust_passes", "drape_steps", "relax_iterations", "inertia"))
    lines = page_head("redress animation sequences", "sequence.py", "sequence_results.json", data)
    lines += [
         f"- Options: `{json.dumps(data['options'])}` (sequence budget defaults of "
         f"`Binding.dress_sequence` unless given: {budget}; "
         "frame 0 is a full dress)",
         "- Data: `makehuman/<body>/sequences/<pose>_transition.npz` (24 frames, frame 0 = "
         "rest, frame 23 = pose); figures `redress.quality.figures(exact=False)`, the last "
         "frame with `poses/<pose>_selfcontact.npy`, the others unmasked.",
         "- Cold = a fresh `binding.dress(frame)` per frame (its own binding); warm = "
         "`binding.dress_sequence(frames)`, each frame's cold dress run right after its "
         "warm one (so both see the same machine load). Times are `timings_ms['total']`, "
         "median over frames 1–23. Skinning = the skinning-transfer peer of `make bench` "
         "(weights transferred once, one LBS evaluation per frame with the sequence's own "
         "`skin_matrices`), timed per frame the same way: the speed floor of the field.", "",
         "## Acceptance", "",
         "| garment × sequence | max temporal p99 mm (≤ 5) | warm / cold median ms (≤ ½) | "
         "warm frame × skinning | frame-0 max / p99 mm (≤ 1) | every frame meets single-pose "
         "figures |",
         "| --- | --- | --- | --- | --- | --- |"]
    for c in data["cases"]:
        s, m = c["summary"], c["summary"]["met"]
        fails = {k: v for k, v in s["frames_failing"].items() if v}
        lines.append(
            f"| {c['garment']} × {c['sequence']} | {_f(s['temporal_p99_mm_max'])} "
            f"{_yes(m['temporal'])} | {_f(s['warm_median_ms'], 1)} / {_f(s['cold_median_ms'], 1)}"
            f" ({_f(s['speedup'])}×) {_yes(m['speed'])} | "
            f"{_f(s['warm_over_skinning'], 0)}× ({_f(s['skinning_frame_ms'], 3)} ms) | "
            f"{_f(s['frame0_max_mm'], 3)} / "
            f"{_f(s['frame0_p99_mm'], 3)} {_yes(m['frame0'])} | {_yes(m['quality'])}"
            + ("" if not fails else " (" + "; ".join(f"{k}: frames {v}" for k, v in fails.items())
               + ")") + " |")
    rel = ", ".join(f"{k} ≤ cold·(1+{r:g}) + {a:g}" for k, (r, a) in TOLERANCE.items())
    fig = ", ".join(f"{k} ≤ {v:g}" for k, v in DRAPE_FIGURES.items())
    over = sum(len(v) for c in data["cases"] for v in c["summary"]["frames_over_cold"].values())
    lines += ["", f"A warm frame meets a single-pose figure of the drape issue ({fig}) when it "
          "is within it, or when the cold dress of the same frame misses it too and the warm "
          f"frame is within tolerance of the cold one ({rel}). The stricter reading, every "
          f"figure within that tolerance of the cold dress's even where both meet the issue's "
          f"figure: {over} (frame, figure) pairs over it in all.", "",
          "## Worst frame (max over the 24 frames): warm sequence vs cold dresses", "",
          "| garment × sequence | n | inside | crossing edge share | stretch p99 | stretch max "
          "| cusp share | adjust passes warm / cold (median) |",
          "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in data["cases"]:
        s, w, k = c["summary"], c["summary"]["worst_warm"], c["summary"]["worst_cold"]
        lines.append(
            f"| {c['garment']} × {c['sequence']} | {s['n_vertices']} | {w['inside']:.0f} / "
            f"{k['inside']:.0f} | {w['crossing_edge_share']:.4f} / {k['crossing_edge_share']:.4f}"
            f" | {w['stretch_p99']:.4f} / {k['stretch_p99']:.4f} | {w['stretch_max']:.3f} / "
            f"{k['stretch_max']:.3f} | {w['cusp_share']:.4f} / {k['cusp_share']:.4f} | "
            f"{s['warm_adjust_passes_median']:.0f} / {s['cold_adjust_passes_median']:.0f} |")
    lines += ["", "Temporal p99 of the cold dresses (for comparison; not a target): " + ", ".join(
        f"{c['garment']} × {c['sequence']} {_f(c['summary']['temporal_cold_p99_mm_max'])} mm"
        for c in data["cases"]) + "."]
    if data["memory"]:
        lines += ["", "## Peak memory: 24 vs 240 frames (separate subprocesses, lazy generator)", "",
              "| garment × sequence | peak RSS 24 frames MB | peak RSS 240 frames MB | growth MB "
              "| RSS before dressing MB | 240-frame time s | flat |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
        for m in data["memory"]:
            a, b = m["24"], m["240"]
            lines.append(f"| {m['garment']} × {m['sequence']} | {_f(a['peak']['vmhwm_mb'], 1)} | "
                     f"{_f(b['peak']['vmhwm_mb'], 1)} | {_f(m['growth_mb'], 1)} | "
                     f"{_f(b['before_dress']['vmhwm_mb'], 1)} | {_f(b['seconds'], 1)} | "
                     f"{_yes(m['met'])} |")
    lines += ["", "## Per frame (warm): temporal p99 mm / total ms / figures", ""]
    for c in data["cases"]:
        lines += [f"### {c['garment']} × {c['sequence']}", "",
              "| frame | temporal p99 mm | warm ms | cold ms | inside | crossing share | "
              "stretch p99 | stretch max | cusp share | passes warm / cold |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for w, k in zip(c["warm"], c["cold"]):
            f = w["figures"]
            t = "–" if w["temporal_p99_mm"] is None else _f(w["temporal_p99_mm"])
            lines.append(f"| {w['frame']}{' (masked)' if w['masked'] else ''} | {t} | "
                     f"{_f(w['total_ms'], 1)} | {_f(k['total_ms'], 1)} | {f['inside']} | "
                     f"{f['crossing_edge_share']:.4f} | {f['stretch_p99']:.4f} | "
                     f"{f['stretch_max']:.3f} | {f['cusp_share']:.4f} | "
                     f"{w['adjust_passes']} / {k['adjust_passes']} |")
        lines.append("")
    with atomic_write(path, "w") as fh:
        fh.write("\n".join(lines).rstrip() + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one garment on one sequence")
    ap.add_argument("--no-memory", action="store_true", help="skip the 24 vs 240 frame test")
    ap.add_argument("--options", default="{}", help="dress options as JSON (e.g. sequence_*)")
    ap.add_argument("--out", default=str(REPO / "bench"), help="output folder")
    ap.add_argument("--memory-child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    options = json.loads(args.options)
    if args.memory_child:
        body, garment, seq, n = args.memory_child.split(",")
        print(json.dumps(memory_child(body, garment, seq, int(n), options)))
        return 0
    if not ROOT.is_dir():
        print(f"sequence bench: no shared assets at {ROOT}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    cases = [(b, g, s) for b, gs in GARMENTS.items() for g in gs for s in SEQUENCES]
    mem_cases = MEMORY_CASES
    if args.quick:
        cases, mem_cases = cases[:1], MEMORY_CASES[:1]
    results = []
    for body, garment, seq in cases:
        c = run_case(body, garment, seq, options)
        s = c["summary"]
        print(f"{garment} x {seq}: temporal max {s['temporal_p99_mm_max']:.2f} mm, warm "
              f"{s['warm_median_ms']:.1f} ms vs cold {s['cold_median_ms']:.1f} ms, frame0 "
              f"{s['frame0_max_mm']:.3f} mm, met {s['met']}", flush=True)
        results.append(c)
    memory = []
    if not args.no_memory:
        for body, garment, seq in mem_cases:
            m = run_memory(body, garment, seq, options)
            print(f"memory {garment} x {seq}: 24 frames {m['24']['peak']['vmhwm_mb']:.1f} MB, "
                  f"240 frames {m['240']['peak']['vmhwm_mb']:.1f} MB", flush=True)
            memory.append(m)
    machine = machine_line()
    data = {
        "quick": args.quick, "options": options, "machine": machine,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "targets": {"temporal_p99_mm": TEMPORAL_TARGET_MM, "frame0_mm": FRAME0_TARGET_MM,
                    "speedup": SPEEDUP_TARGET, "quality_tolerance": TOLERANCE,
                    "drape_figures": DRAPE_FIGURES},
        "cases": results, "memory": memory, "elapsed_s": time.perf_counter() - t0,
    }
    write_results(Path(args.out), "sequence_results.json", "SEQUENCE.md", data, write_markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
