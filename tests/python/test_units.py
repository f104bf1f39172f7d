"""Meshes in other length units (``unit`` option): the same dress as in metres."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import redress
from redress.cli import main
from redress.errors import InvalidOptionError
from redress.io import read_mesh, write_mesh
from redress.quality import figures

DATA = Path(redress.__file__).parent / "data" / "female"


@pytest.fixture(scope="module")
def meshes():
    return tuple(read_mesh(DATA / f"{n}.obj") for n in ("female_sportsuit01", "rest", "run01"))


@pytest.fixture(scope="module")
def metres(meshes):
    g, r, p = meshes
    b = redress.bind(g, r)
    return b, b.dress(p, drape_steps=2)


def _scaled(mesh, k):
    return (mesh.vertices * k, mesh.faces)


def test_a_power_of_two_unit_dresses_exactly_as_metres(meshes, metres) -> None:
    # Half-metre units scale exactly in binary: the core sees the very same numbers.
    g, r, p = meshes
    b = redress.bind(_scaled(g, 2.0), _scaled(r, 2.0), unit=0.5)
    res = b.dress(p.vertices * 2.0, drape_steps=2)
    assert np.array_equal(res.vertices, 2.0 * metres[1].vertices)
    assert np.array_equal(b.bound_vertices, 2.0 * metres[0].bound_vertices)
    seq = list(b.dress_sequence(np.stack([r.vertices, p.vertices]) * 2.0, drape_steps=2))
    ref = list(metres[0].dress_sequence(np.stack([r.vertices, p.vertices]), drape_steps=2))
    assert np.array_equal(seq[1].vertices, 2.0 * ref[1].vertices)
    batch = list(b.dress_batch(p.vertices[None] * 2.0, drape_steps=2))
    assert np.array_equal(batch[0].vertices, res.vertices)


def test_centimetres_give_the_metre_figures(meshes, metres) -> None:
    g, r, p = meshes
    res = redress.bind(_scaled(g, 100.0), _scaled(r, 100.0), unit="cm").dress(
        p.vertices * 100.0, drape_steps=2)
    fm, fc = figures(metres[1]), figures(res)
    # rounding in the unit change moves the iterations a little, not the quality
    assert fc["inside"] == fm["inside"]
    assert abs(fc["stretch_p99"] - fm["stretch_p99"]) < 0.01
    assert abs(fc["min_distance_mm"] - fm["min_distance_mm"]) < 0.05  # mm, not cm·10
    assert np.percentile(np.linalg.norm(res.vertices / 100 - metres[1].vertices, axis=1),
                         99) < 0.002


def test_a_body_of_implausible_height_warns_with_the_likely_unit(meshes) -> None:
    g, r, _ = meshes
    with pytest.warns(UserWarning, match="look like 'cm': pass unit='cm'"):
        redress.bind(_scaled(g, 100.0), _scaled(r, 100.0), repair=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        redress.bind(_scaled(g, 1000.0), _scaled(r, 1000.0), unit="mm", repair=False)


@pytest.mark.parametrize("unit", ["furlong", 0.0, -1.0, float("nan"), "1"])
def test_bad_units_are_refused(meshes, unit) -> None:
    g, r, _ = meshes
    with pytest.raises(InvalidOptionError, match="unit"):
        redress.bind(g, r, unit=unit)


def test_cli_unit_option(tmp_path: Path, meshes, metres) -> None:
    g, r, p = meshes
    paths = {}
    for name, mesh in (("g", g), ("r", r), ("p", p)):
        paths[name] = tmp_path / f"{name}_mm.obj"
        write_mesh(paths[name], mesh.vertices * 1000.0, template=mesh)
    out, rep = tmp_path / "out.obj", tmp_path / "rep.json"
    assert main(["dress", "--garment", str(paths["g"]), "--body-rest", str(paths["r"]),
                 "--body-posed", str(paths["p"]), "--output", str(out), "--report", str(rep),
                 "--unit", "mm", "--drape-steps", "2"]) == 0
    v = read_mesh(out).vertices
    assert np.percentile(np.linalg.norm(v / 1000 - metres[1].vertices, axis=1), 99) < 0.002
    fig = json.loads(rep.read_text())["figures"]
    assert abs(fig["min_distance_mm"] - figures(metres[1])["min_distance_mm"]) < 0.05
    with pytest.raises(SystemExit) as exc:  # a usage error, as argparse reports them
        main(["dress", "--garment", str(paths["g"]), "--body-rest", str(paths["r"]),
              "--body-posed", str(paths["p"]), "--output", str(out), "--unit", "parsec"])
    assert exc.value.code == 2
