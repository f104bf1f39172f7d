"""Time the working tree against an earlier commit, interleaved in one process.

The machines this runs on drift in speed by up to half within minutes (other tenants; CPU
time swings as much as wall time), so two benchmark runs one after the other compare the
machine's moods more than the code. This builds ``REV``'s native module as a wheel in a
scratch folder (its own git worktree and Cargo target folder, about 1.5 minutes), installs
it there under the package name ``redress_base``, binds the same garment with both, and
alternates their dresses one by one; the figure to read is the median of the per-pair time
ratios (new / base), with each side's median and quality.

    .venv/bin/python bench/ab.py HEAD~3                      # female_sportsuit01 x run01
    .venv/bin/python bench/ab.py 11f4901 --levels 3 --threads 0 --runs 20
    .venv/bin/python bench/ab.py main~1 --garment male_casualsuit03 --pose fight02

``--levels`` subdivides the garment (midpoint, as ``make bench``'s scaling series). Reads
the bundled data (``female_sportsuit01``, ``run01`` / ``fight01``) or, for other garments
and poses, ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from common import SHARED, load  # noqa: E402
from scaling import subdivide  # noqa: E402

BUNDLED = REPO / "python" / "redress" / "data"


def build_base(rev: str, scratch: Path) -> Path:
    """Build ``rev``'s wheel in ``scratch`` and unpack it as the package ``redress_base``;
    returns the folder to put on ``sys.path``."""
    tree = scratch / "tree"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-f", str(tree), rev],
                   check=True, capture_output=True)
    try:
        env = {**os.environ, "CARGO_TARGET_DIR": str(scratch / "target")}
        maturin = Path(sys.executable).parent / "maturin"
        subprocess.run([str(maturin), "build", "--release", "-m",
                        str(tree / "crates" / "redress-py" / "Cargo.toml"), "-o",
                        str(scratch / "wheel")], check=True, env=env, capture_output=True)
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)],
                       check=False, capture_output=True)
    wheel = next((scratch / "wheel").glob("*.whl"))
    unpacked = scratch / "unpacked"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(unpacked)
    site = scratch / "site"
    site.mkdir()
    shutil.move(str(unpacked / "redress"), str(site / "redress_base"))
    return site


def inputs(garment: str, pose: str, levels: int):
    """(garment (v, f), rest body path, posed body vertices) from the bundled data when it
    has them, else the shared assets."""
    body = "female" if garment.startswith("female") else "male"
    bundled = BUNDLED / body
    if (bundled / f"{garment}.obj").is_file() and (bundled / f"{pose}.obj").is_file():
        g, rest, posed = bundled / f"{garment}.obj", bundled / "rest.obj", bundled / f"{pose}.obj"
    else:
        root = SHARED / "makehuman" / body
        g = root / "garments" / f"{garment}.obj"
        rest, posed = root / "body" / "rest.obj", root / "poses" / f"{pose}.obj"
        if not g.is_file():
            raise SystemExit(f"ab: no {garment} × {pose} in the bundled data or at {SHARED}")
    v, f = load(g)
    if levels:
        v, f = subdivide(v, f, levels)
    return (v, f), rest, load(posed)[0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the commit to time against (any git revision)")
    ap.add_argument("--garment", default="female_sportsuit01")
    ap.add_argument("--pose", default="run01")
    ap.add_argument("--levels", type=int, default=0, help="rounds of midpoint subdivision")
    ap.add_argument("--runs", type=int, default=30, help="dresses per side (default 30)")
    ap.add_argument("--threads", type=int, default=1, help="0 = all cores (default 1)")
    args = ap.parse_args(argv)
    garment, rest, posed = inputs(args.garment, args.pose, args.levels)
    with tempfile.TemporaryDirectory(prefix="redress-ab-") as tmp:
        print(f"building {args.rev} ...", flush=True)
        sys.path.insert(0, str(build_base(args.rev, Path(tmp))))
        base = importlib.import_module("redress_base")
        import redress

        sides = {"base": base, "new": redress}
        bindings = {k: m.bind(garment, rest) for k, m in sides.items()}
        times: dict[str, list[float]] = {k: [] for k in sides}
        last = {}
        for b in bindings.values():
            b.dress(posed, threads=args.threads)  # models built, caches warm
        for _ in range(args.runs):
            for k, b in bindings.items():
                t = time.perf_counter()
                last[k] = b.dress(posed, threads=args.threads)
                times[k].append(1e3 * (time.perf_counter() - t))
    print(f"{args.garment} ×{args.levels} ({len(garment[0])} vertices) × {args.pose}, "
          f"threads {args.threads}, {args.runs} pairs")
    for k in sides:
        a, rep = np.array(times[k]), last[k].report
        print(f"  {k:4s} median {np.median(a):8.2f} ms (min {a.min():.2f}), stretch p99 "
              f"{rep['stretch_p99']:.4f}, max {rep['stretch_max']:.3f}, inside {rep['inside']}")
    ratio = np.median(np.array(times["new"]) / np.array(times["base"]))
    print(f"  new / base, median of the pairs: {ratio:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
