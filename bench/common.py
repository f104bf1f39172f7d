"""Shared helpers of the benchmark suite: data discovery, mesh loading, summary statistics,
machine description and quality figures (fast Rust-backed ones when available)."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "python" / "redress" / "data"
SHARED = Path(os.environ.get("REDRESS_SHARED_ASSETS", REPO / ".." / "shared" / "assets"))

SHARED_GARMENTS = {
    "female": ["female_sportsuit01", "female_casualsuit01"],
    "male": ["male_casualsuit01", "male_casualsuit03"],
}
SHARED_POSES = ["run01", "fight01", "fight02", "standing02", "fly01"]
BUNDLED_GARMENTS = {"female": ["female_sportsuit01"], "male": ["male_casualsuit03"]}
BUNDLED_POSES = ["run01", "fight01"]


def load(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) float64 and faces (m, 3) int64, keeping the OBJ ``v`` order."""
    import trimesh  # here, not at import: the sequence bench's memory children never load it

    m = trimesh.load(path, process=False, maintain_order=True)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


@dataclass
class Case:
    """One garment on one body in one pose (paths; meshes loaded lazily by :func:`meshes`)."""

    body: str
    garment: str
    pose: str
    root: Path
    shared: bool

    @property
    def name(self) -> str:
        return f"{self.garment} x {self.pose}"

    def path(self, what: str) -> Path:
        """Path of ``rest``, ``garment``, ``pose``, ``mask``, ``skin``, ``matrices``, ``lbs``."""
        r, g, p = self.root, self.garment, self.pose
        if self.shared:
            return {
                "rest": r / "body" / "rest.obj", "garment": r / "garments" / f"{g}.obj",
                "pose": r / "poses" / f"{p}.obj", "mask": r / "poses" / f"{p}_selfcontact.npy",
                "skin": r / "body" / "skin.npz", "matrices": r / "poses" / f"{p}.npz",
                "lbs": r / "baseline_makehuman_lbs" / f"{g}__{p}.obj",
            }[what]
        return {"rest": r / "rest.obj", "garment": r / f"{g}.obj", "pose": r / f"{p}.obj",
                "mask": r / f"{p}_selfcontact.npy"}[what]


def cases(quick: bool) -> tuple[list[Case], str]:
    """The garment × pose cases and the data source name (``shared`` or ``bundled``)."""
    shared = not quick and (SHARED / "makehuman" / "female" / "body" / "rest.obj").is_file()
    if shared:
        garments, poses = SHARED_GARMENTS, SHARED_POSES
    else:
        garments, poses = BUNDLED_GARMENTS, BUNDLED_POSES
    out = []
    for body, gs in garments.items():
        root = SHARED / "makehuman" / body if shared else BUNDLED / body
        out += [Case(body, g, p, root, shared) for g in gs for p in poses]
    return out, "shared" if shared else "bundled"


def summary(values: list[float]) -> dict:
    """Median, p10, p90, quartiles, min, max and count of ``values``."""
    a = np.asarray(values, dtype=np.float64)
    q = np.percentile(a, [10, 25, 50, 75, 90])
    return {"median": float(q[2]), "p10": float(q[0]), "p90": float(q[4]), "q1": float(q[1]),
            "q3": float(q[3]), "min": float(a.min()), "max": float(a.max()), "n": len(a)}


def timed_ms(fn: Callable[[], object]) -> tuple[float, object]:
    """Wall time of one call (ms, perf_counter) and its result."""
    t = time.perf_counter()
    out = fn()
    return 1e3 * (time.perf_counter() - t), out


def machine() -> dict:
    """CPU model, core count, platform, date and git commit."""
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], cwd=REPO,
                                    capture_output=True, text=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = "unknown", False
    try:
        load = [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        load = []
    return {"cpu_model": model, "cores": os.cpu_count(), "platform": platform.platform(),
            "load_average_at_start": load,
            "python": platform.python_version(), "numpy": np.__version__,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "git_commit": commit, "git_dirty": dirty}


def quality_backend() -> str:
    """``redress.quality`` (Rust winding numbers) when importable, else the numpy oracle."""
    try:
        from redress import quality  # noqa: F401

        if hasattr(quality, "figures_for_vertices"):
            return "redress.quality"
    except Exception:  # noqa: BLE001 - a half-written module must not stop the bench
        pass
    return "redress.reference.metrics.quality_figures"


_KEYS = ("inside", "inside_total", "in_zone", "pinched", "crossing_edges",
         "crossing_edge_share", "stretch_p99", "stretch_max", "clearance_error_mm",
         "min_distance_mm", "cusp_share", "nan")


def quality(vertices: np.ndarray, binding, body_vertices: np.ndarray, body_faces: np.ndarray,
            mask: np.ndarray | None, pinched: np.ndarray | None = None) -> dict:
    """Quality figures of a dressed garment ``vertices`` (n, 3) on the posed body.

    ``binding`` is the redress :class:`~redress.api.Binding` (for the rest garment and faces);
    ``pinched`` (n,) bool (redress only) is left out of the clearance error.
    Returns the figures named in ``_KEYS`` (those the backend provides) plus ``ms``.
    """
    t = time.perf_counter()
    q = None
    if quality_backend() == "redress.quality":
        try:
            from redress.quality import figures_for_vertices

            q = dict(figures_for_vertices(vertices, binding, body_vertices, body_faces, mask,
                                          pinched=pinched))
        except Exception:  # noqa: BLE001 - fall back to the oracle
            q = None
    if q is None:
        from redress.reference import quality_figures

        q = quality_figures(binding.rest_vertices, binding.faces, vertices, body_vertices,
                            body_faces, mask)
    out = {k: q[k] for k in _KEYS if k in q}
    for k, v in q.items():
        if k not in out and isinstance(v, (int, float)):
            out[k] = v
    out["ms"] = 1e3 * (time.perf_counter() - t)
    return out


def machine_line() -> str:
    """One line naming the CPU, cores, platform, Python and numpy (for the bench reports)."""
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
            f"{platform.platform()}; Python {platform.python_version()}, numpy {np.__version__}")


def page_head(title: str, script: str, raw: str, data: dict) -> list[str]:
    """The first lines of a generated bench page: its title, where it comes from, its raw
    figures ``raw`` (a file beside it), and ``data``'s machine and date."""
    return [f"# {title}", "",
            f"Generated by `bench/{script}`; do not edit by hand. Raw figures: [`{raw}`]({raw}).",
            "", f"- Machine: {data['machine']}", f"- Date: {data['date']}"]


def write_results(out: Path, json_name: str, md_name: str, data: dict,
                  render: Callable[[Path, dict], None]) -> None:
    """Write ``data`` as ``out/json_name`` and, through ``render``, ``out/md_name``
    (each atomically), and say so."""
    import json

    from redress.io.atomic import atomic_write

    with atomic_write(out / json_name, "w") as fh:
        json.dump(data, fh, indent=1, default=float)
    render(out / md_name, data)
    print(f"wrote {out / json_name} and {out / md_name} ({data['elapsed_s']:.0f} s)")


def figures_main(argv: list[str] | None, doc: str, name: str, selector: tuple[str, str, str],
                 run: Callable[[dict, dict, str], list[dict]],
                 summary: Callable[[list[dict]], str]) -> int:
    """The command line of the quick figures tools (``bench/figures.py``,
    ``bench/layer_figures.py``): dress options and bind options as JSON, one selector
    ``(flag, default, help)`` handed to ``run`` as a string, ``--json``; prints the rows'
    summary line. Returns the exit status (1 without the shared assets or without rows)."""
    import argparse
    import json
    import sys

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--options", default="{}", help="dress options, JSON")
    ap.add_argument("--bind-options", default="{}", help="bind options, JSON")
    flag, default, help_text = selector
    ap.add_argument(flag, default=default, help=help_text)
    ap.add_argument("--json", help="also write the rows and summary here")
    args = ap.parse_args(argv)
    if not (SHARED / "makehuman").is_dir():
        print(f"{name}: no shared assets at {SHARED}", file=sys.stderr)
        return 1
    rows = run(json.loads(args.options), json.loads(args.bind_options),
               getattr(args, flag.lstrip("-").replace("-", "_")))
    if not rows:
        print(f"{name}: no case matches", file=sys.stderr)
        return 1
    line = summary(rows)
    print(line)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": line}, indent=1))
    return 0
