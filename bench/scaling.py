"""Scaling of redress with garment and body size: midpoint subdivision of the bundled
female garment (levels 1..4: about 7k, 28k, 113k, 450k vertices) and of the rest and posed
body (levels 1, 2: about 107k and 428k triangles). Each size runs in its own subprocess so
its peak memory (``VmHWM``) is its own.

Worker usage (internal): ``python bench/scaling.py --worker case.npz runs threads``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import BUNDLED, load, summary  # noqa: E402

STAGES = ("bind", "conform", "position_adjust", "recovery", "drape", "relax", "wrap", "total")


def _status_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return -1


def subdivide(vertices: np.ndarray, faces: np.ndarray, levels: int):
    """``levels`` rounds of midpoint subdivision (each triangle into four)."""
    for _ in range(levels):
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def worker(path: str, runs: int, threads: int) -> dict:
    """Bind and dress the meshes in ``path`` (npz: gv, gf, bv, bf, pv); times and memory."""
    from redress.api import bind

    d = np.load(path)
    gv, gf, bv, bf, pv = (d[k] for k in ("gv", "gf", "bv", "bf", "pv"))
    rss0 = _status_kb("VmRSS")
    t = time.perf_counter()
    b = bind((gv, gf), (bv, bf))
    samples = {s: [] for s in STAGES}
    bind_ms = 1e3 * (time.perf_counter() - t)
    for _ in range(runs):
        r = b.dress(pv, threads=threads)
        samples["bind"].append(bind_ms)
        for s in STAGES[1:]:
            samples[s].append(float(r.timings_ms.get(s, 0.0)))
    return {"garment_vertices": len(gv), "garment_triangles": len(gf),
            "body_triangles": len(bf), "runs": runs, "threads": threads,
            "stages_ms": {s: summary(v) for s, v in samples.items()},
            "rss_before_bind_mb": rss0 / 1024, "peak_rss_mb": _status_kb("VmHWM") / 1024,
            "peak_delta_mb": (_status_kb("VmHWM") - rss0) / 1024,
            "inside": int(r.report.get("inside", -1)),
            "stretch_p99": float(r.report.get("stretch_p99", float("nan"))),
            "proxy_vertices": int(b.proxy_vertex_count)}


def _run_size(tmp: Path, name: str, meshes: dict, runs: int, threads: int,
              timeout: float) -> dict:
    path = tmp / f"{name}.npz"
    np.savez(path, **meshes)
    t = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, __file__, "--worker", str(path), str(runs),
                            str(threads)], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"name": name, "error": f"timed out after {timeout:.0f} s"}
    if p.returncode != 0:
        return {"name": name, "error": p.stderr.strip()[-2000:]}
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["name"] = name
    out["wall_s"] = time.perf_counter() - t
    return out


def fit_exponent(sizes: list[float], times: list[float]) -> float:
    """Least-squares slope of log(time) against log(size)."""
    with np.errstate(divide="ignore"):  # a stage a size does not run (0 ms) is left out
        x, y = np.log(np.asarray(sizes, float)), np.log(np.asarray(times, float))
    ok = np.isfinite(x) & np.isfinite(y)
    return float(np.polyfit(x[ok], y[ok], 1)[0]) if ok.sum() >= 2 else float("nan")


def scaling(quick: bool, runs: int, big_runs: int, threads: int = 0, log=print) -> dict:
    """Run the garment and body scaling series; returns sizes, figures and exponents."""
    root = BUNDLED / "female"
    gv, gf = load(root / "female_sportsuit01.obj")
    bv, bf = load(root / "rest.obj")
    pv, _ = load(root / "run01.obj")
    glevels = [1, 2] if quick else [1, 2, 3, 4]
    blevels = [] if quick else [1, 2]
    out = {"garment": "female_sportsuit01", "pose": "run01", "threads": threads,
           "garment_series": [], "body_series": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for lv in glevels:
            sv, sf = subdivide(gv, gf, lv)
            n = big_runs if lv >= 4 else runs
            log(f"  scaling: garment level {lv} ({len(sv)} vertices), {n} runs")
            r = _run_size(tmp, f"garment_l{lv}", {"gv": sv, "gf": sf, "bv": bv, "bf": bf,
                                                  "pv": pv}, n, threads, 1800)
            r["level"] = lv
            out["garment_series"].append(r)
        for lv in blevels:
            sbv, sbf = subdivide(bv, bf, lv)
            spv, _ = subdivide(pv, bf, lv)
            n = big_runs if lv >= 2 else runs
            log(f"  scaling: body level {lv} ({len(sbf)} triangles), {n} runs")
            r = _run_size(tmp, f"body_l{lv}", {"gv": gv, "gf": gf, "bv": sbv, "bf": sbf,
                                               "pv": spv}, n, threads, 1800)
            r["level"] = lv
            out["body_series"].append(r)
    good = [r for r in out["garment_series"] if "error" not in r]
    out["exponents"] = {s: fit_exponent([r["garment_vertices"] for r in good],
                                        [r["stages_ms"][s]["median"] for r in good])
                        for s in STAGES}
    goodb = [r for r in out["body_series"] if "error" not in r]
    out["body_exponents"] = {s: fit_exponent([r["body_triangles"] for r in goodb],
                                             [r["stages_ms"][s]["median"] for r in goodb])
                             for s in STAGES} if len(goodb) >= 2 else {}
    return out


def plot(result: dict, path: Path) -> None:
    """Log–log plot of per-stage median time against garment vertices (and body triangles)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = [("garment_series", "garment_vertices", "garment vertices")]
    if any("error" not in r for r in result["body_series"]):
        series.append(("body_series", "body_triangles", "body triangles"))
    fig, axes = plt.subplots(1, len(series), figsize=(6 * len(series), 4.5), squeeze=False)
    for ax, (key, size, label) in zip(axes[0], series):
        rows = [r for r in result[key] if "error" not in r]
        x = [r[size] for r in rows]
        for s in STAGES:
            y = [max(r["stages_ms"][s]["median"], 1e-3) for r in rows]
            ax.loglog(x, y, "o-", label=s, lw=2.5 if s == "total" else 1.2)
        if key == "garment_series" and len(x) >= 2:
            ref = [rows[0]["stages_ms"]["total"]["median"] * (v / x[0]) for v in x]
            ax.loglog(x, ref, "k:", label="linear (slope 1)")
            from redress.api import DEFAULT_PROXY_ABOVE

            ax.axvline(DEFAULT_PROXY_ABOVE, color="grey", ls="--", lw=1,
                       label="proxy above (dressed through it)")
        ax.set_xlabel(label)
        ax.set_ylabel("median time, ms")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"redress scaling (threads={result['threads'] or 'all'})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--worker":
        print(json.dumps(worker(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))))
    else:
        print(json.dumps(scaling(quick="--quick" in sys.argv, runs=3, big_runs=3), indent=1))
