"""Files of the fit report: npz, PNG, PLY, GLB, HTML (all references resolvable)."""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
from redress.errors import MeshMismatchError, RedressError
from redress.report import (
    ReportEntry,
    compare_report,
    fit_maps,
    write_fit_report,
    write_html,
    write_ply,
)

HAS_GLB = importlib.util.find_spec("redress.io.glb") is not None
ASSETS = Path(
    os.environ.get(
        "REDRESS_SHARED_ASSETS", Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"
    )
)
SIZE = (96, 144)


def dressed(seed: int = 0):
    """A sphere 'body' and a looser, randomly stretched sphere 'garment'."""
    rng = np.random.default_rng(seed)
    body = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    rest = trimesh.creation.icosphere(subdivisions=2, radius=0.32)
    posed = rest.vertices * (1 + rng.uniform(0, 0.15, size=(len(rest.vertices), 1)))
    sd = np.linalg.norm(posed, axis=1) - 0.3
    pinched = np.zeros(len(posed), bool)
    pinched[:5] = True
    return body, rest, posed, sd, pinched


def src_paths(html: str) -> list[str]:
    return re.findall(r'src="([^"]+)"', html)


def test_fit_maps_and_npz(tmp_path):
    _, rest, posed, sd, pinched = dressed()
    maps = fit_maps(rest.vertices, posed, rest.faces, sd, pinched)
    assert maps.stretch.shape == (len(posed),) and maps.edge_stretch.shape == (len(maps.edges),)
    assert maps.stretch.max() > 0.01
    path = maps.save_npz(tmp_path / "m.npz")
    with np.load(path) as data:
        for key in ("curvature_deg", "stretch", "signed_distance", "vertices", "faces",
                    "edge_stretch", "edges", "pinched"):
            np.testing.assert_array_equal(data[key], getattr(maps, key))
    with pytest.raises(MeshMismatchError):
        fit_maps(rest.vertices, posed, rest.faces, sd[:-1], pinched)


def test_ply_round_trip(tmp_path):
    _, rest, posed, _, _ = dressed()
    colors = np.random.default_rng(1).integers(0, 256, size=(len(posed), 3), dtype=np.uint8)
    path = write_ply(tmp_path / "g.ply", posed, rest.faces, colors)
    back = trimesh.load(path, process=False)
    assert len(back.vertices) == len(posed) and len(back.faces) == len(rest.faces)
    np.testing.assert_allclose(back.vertices, posed, atol=1e-6)
    np.testing.assert_array_equal(back.faces, rest.faces)
    np.testing.assert_array_equal(back.visual.vertex_colors[:, :3], colors)


def test_write_html_escapes_and_checks_images(tmp_path):
    (tmp_path / "a.png").write_bytes(b"png")
    rows = [{"garment": "<shirt>", "pose": "run & jump", "inside_count": 3,
             "stretch_p99_pct": 4.5678, "timings_ms": {"dress": 12.34}}]
    path = write_html(tmp_path / "report.html", "T <1>", rows, [("cap <b>", "a.png")], "n & m")
    text = path.read_text()
    assert "&lt;shirt&gt;" in text and "run &amp; jump" in text and "<shirt>" not in text
    assert "4.57" in text and "dress: 12.3" in text and "n &amp; m" in text
    assert src_paths(text) == ["a.png"]
    assert "<script" not in text and "http" not in text
    with pytest.raises(RedressError):
        write_html(tmp_path / "r2.html", "t", rows, [("x", "missing.png")])


def test_write_fit_report(tmp_path):
    body, rest, posed, sd, pinched = dressed()
    maps = fit_maps(rest.vertices, posed, rest.faces, sd, pinched)
    entry = ReportEntry("shirt", "run 01", maps, body.vertices, body.faces,
                        {"clearance_error_mm": 1.5, "timings_ms": {"dress": 3.0}})
    if HAS_GLB:
        html_path = write_fit_report(tmp_path / "out", [entry], size=SIZE, notes="demo")
    else:
        with pytest.warns(UserWarning, match="glb"):
            html_path = write_fit_report(tmp_path / "out", [entry], size=SIZE, notes="demo")
    out = html_path.parent
    stem = "shirt__run_01"
    for name in ("curvature", "strain", "clearance"):
        assert (out / f"{stem}_{name}.png").stat().st_size > 1000
    assert (out / f"{stem}.npz").is_file() and (out / f"{stem}.ply").is_file()
    text = html_path.read_text()
    refs = src_paths(text)
    assert len(refs) == 3 and all((out / r).is_file() for r in refs)
    assert "1.50" in text  # clearance error from the figures
    assert f"<td class=\"num\">{int((sd < 0).sum())}</td>" in text  # derived inside count
    assert f"<td class=\"num\">{int(pinched.sum())}</td>" in text
    assert not list(out.glob(".*.tmp"))


@pytest.mark.skipif(not HAS_GLB, reason="redress.io.glb not written yet (io helper)")
def test_glb_round_trip(tmp_path):
    body, rest, posed, sd, pinched = dressed()
    maps = fit_maps(rest.vertices, posed, rest.faces, sd, pinched)
    write_fit_report(tmp_path, [ReportEntry("g", "p", maps, body.vertices, body.faces)],
                     size=SIZE)
    scene = trimesh.load(tmp_path / "g__p.glb", process=False)
    counts = sorted(len(g.vertices) for g in scene.geometry.values())
    assert counts == sorted([len(body.vertices), len(posed)])


def test_compare_report(tmp_path):
    body, rest, posed, sd, _ = dressed()
    other = posed * 1.02
    html_path = compare_report(
        tmp_path, (body.vertices, body.faces), (rest.vertices, rest.faces),
        {"redress": posed, "other tool": other},
        {"redress": sd, "other tool": np.linalg.norm(other, axis=1) - 0.3},
        garment="shirt", pose="run", size=SIZE,
    )
    text = html_path.read_text()
    refs = src_paths(text)
    assert len(refs) == 3 and all((tmp_path / r).is_file() for r in refs)
    assert "run [redress]" in text and "run [other tool]" in text
    assert (tmp_path / "shirt__run__other_tool.npz").is_file()
    with pytest.raises(MeshMismatchError):
        compare_report(tmp_path, (body.vertices, body.faces), (rest.vertices, rest.faces),
                       {"a": posed}, {}, size=SIZE)


@pytest.mark.skipif(not (ASSETS / "makehuman").is_dir(), reason="shared assets absent")
def test_real_garment_report(tmp_path):
    from scipy.spatial import cKDTree

    base = ASSETS / "makehuman/female"

    def load(rel):
        return trimesh.load(base / rel, process=False, maintain_order=True)

    body, garment = load("poses/run01.obj"), load("garments/female_sportsuit01.obj")
    posed = np.asarray(load("baseline_makehuman/female_sportsuit01__run01.obj").vertices)
    assert posed.shape == garment.vertices.shape
    # approximate signed distance: offset along the normal of the nearest body vertex
    _, near = cKDTree(body.vertices).query(posed)
    sd = np.einsum("ij,ij->i", posed - body.vertices[near], body.vertex_normals[near])
    maps = fit_maps(garment.vertices, posed, garment.faces, sd, np.zeros(len(posed), bool))
    assert 0 < np.median(np.abs(maps.edge_stretch)) < 0.2  # the baseline has outliers
    html_path = write_fit_report(
        tmp_path, [ReportEntry("sportsuit", "run01", maps, body.vertices, body.faces)],
        size=(256, 384),
    )
    assert all((tmp_path / r).is_file() for r in src_paths(html_path.read_text()))
