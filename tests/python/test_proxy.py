"""Large garments dressed through a simplified proxy and wrapped onto it (issue: benchmark
suite, the 100k-vertex target). Judged by ``redress.quality`` (winding number, segment
tests), not the core's counters, on the bundled garment subdivided once (7k vertices) with
the proxy threshold lowered to it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import redress
import trimesh
from redress.cli import main
from redress.errors import InvalidOptionError
from redress.quality import figures

DATA = Path(redress.__file__).parent / "data" / "female"
PROXY = {"proxy_above": 5000, "proxy_vertices": 1800}


@pytest.fixture(scope="module")
def fine() -> tuple[np.ndarray, np.ndarray]:
    g = redress.read_mesh(DATA / "female_sportsuit01.obj")
    v, f = trimesh.remesh.subdivide(g.vertices, g.faces)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


@pytest.fixture(scope="module")
def proxied(fine) -> redress.Binding:
    return redress.bind(fine, DATA / "rest.obj", **PROXY)


def _pose(name: str) -> tuple[np.ndarray, np.ndarray]:
    return (redress.read_mesh(DATA / f"{name}.obj").vertices,
            np.load(DATA / f"{name}_selfcontact.npy"))


def test_issue_benchmark_suite_a_large_garment_is_dressed_through_its_proxy(
        proxied, fine) -> None:
    assert 1000 <= proxied.proxy_vertex_count <= 3000
    ids, faces = proxied.proxy
    assert len(ids) == proxied.proxy_vertex_count and len(np.unique(ids)) == len(ids)
    assert ids.max() < len(fine[0]) and faces.max() < len(ids) and faces.min() >= 0
    itself = redress.bind(fine, DATA / "rest.obj", proxy_above=0)
    assert itself.proxy_vertex_count == 0 and itself.proxy is None
    for name in ("run01", "fight01"):
        posed, mask = _pose(name)
        r = proxied.dress(posed)
        assert r.vertices.shape == fine[0].shape and "wrap" in r.timings_ms
        f = figures(r, mask)
        assert f["nan"] == 0 and f["inside"] == 0, f
        assert f["crossing_edge_share"] <= 0.005, f
        # The proxy holds its own edges, not its triangles' shape: a garment that followed
        # only the proxy triangle under it stretched with its shear (measured at this size:
        # run01 0.207, fight01 0.238, against 0.103 and 0.145 dressed itself); the moving
        # least squares wrap spreads it (0.140 and 0.188), relaxing the wrapped garment
        # (3 iterations by default at this size) takes the rest back.
        g = figures(itself.dress(posed), mask)
        w = figures(proxied.dress(posed, wrap_relax_iterations=0), mask)
        assert w["stretch_p99"] <= g["stretch_p99"] + 0.07, (w["stretch_p99"], g["stretch_p99"])
        assert f["stretch_p99"] < w["stretch_p99"], (f["stretch_p99"], w["stretch_p99"])
        h = figures(proxied.dress(posed, wrap_relax_iterations=6), mask)
        assert h["inside"] == 0 and h["crossing_edge_share"] <= 0.005, h
        assert h["stretch_p99"] <= g["stretch_p99"] + 0.05, (h["stretch_p99"], g["stretch_p99"])


def test_the_proxy_takes_a_warm_sequence(proxied) -> None:
    rest = redress.read_mesh(DATA / "rest.obj").vertices
    posed, mask = _pose("run01")
    frames = [rest + (posed - rest) * t for t in (0.0, 0.5, 1.0)]
    results = list(proxied.dress_sequence(frames))
    assert len(results) == 3
    last = figures(results[-1], mask)
    assert last["inside"] == 0 and last["nan"] == 0, last
    # The warm frames' smaller budgets leave the last frame within a few centimetres of a
    # cold dress, as for a garment dressed itself (the bundled garment: 30 mm).
    cold = proxied.dress(posed).vertices
    assert np.abs(results[-1].vertices - cold).max() < 0.05


def test_wrap_relaxation_lowers_the_stretch(proxied) -> None:
    posed, mask = _pose("fight01")
    base = figures(proxied.dress(posed, wrap_relax_iterations=0), mask)["stretch_p99"]
    relaxed = figures(proxied.dress(posed, wrap_relax_iterations=3), mask)
    assert relaxed["inside"] == 0 and relaxed["stretch_p99"] < base, (relaxed, base)
    # By default a garment this size (7k vertices) gets those 3 iterations, one over 50k
    # none (measured by `bench/proxy_figures.py`).
    assert figures(proxied.dress(posed), mask)["stretch_p99"] == relaxed["stretch_p99"]


def test_bad_proxy_options_are_named(fine) -> None:
    with pytest.raises(InvalidOptionError, match="proxy_vertices"):
        redress.bind(fine, DATA / "rest.obj", proxy_above=10, proxy_vertices=50)
    with pytest.raises(InvalidOptionError, match="proxy_above"):
        redress.bind(fine, DATA / "rest.obj", proxy_above=-1)


def test_cli_takes_the_proxy_options(tmp_path: Path, fine) -> None:
    g = tmp_path / "fine.obj"
    redress.write_mesh(g, redress.MeshData(vertices=fine[0], faces=fine[1]))
    out, rep = tmp_path / "out.obj", tmp_path / "r.json"
    args = ["dress", "--garment", str(g), "--body-rest", str(DATA / "rest.obj"),
            "--body-posed", str(DATA / "run01.obj"), "--output", str(out), "--report", str(rep),
            "--proxy-above", "5000", "--proxy-vertices", "1000"]
    assert main(args) == 0
    assert redress.read_mesh(out).vertices.shape == fine[0].shape
    assert "wrap" in json.loads(rep.read_text())["timings_ms"]["core"]


def test_inspect_says_a_large_garment_is_dressed_through_a_proxy(tmp_path: Path, fine,
                                                                  capsys) -> None:
    g = tmp_path / "fine.obj"
    v, f = trimesh.remesh.subdivide(*fine)  # 28k vertices, over the default threshold
    redress.write_mesh(g, redress.MeshData(vertices=np.asarray(v), faces=np.asarray(f)))
    assert main(["inspect", str(g), str(DATA / "female_sportsuit01.obj")]) == 0
    out = capsys.readouterr().out
    assert out.count("dressed through a simplified proxy") == 1

