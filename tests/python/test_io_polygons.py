"""Polygon faces (quads, n-gons): dressed as their fans, written back as they were stored."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from redress.errors import InvalidMeshError
from redress.io import MeshData, read_mesh, write_mesh
from redress.io.polygons import collapsed_corners, fan_offsets, polygon_corners
from shapes import bend, tube


def _polygons(rng: np.random.Generator, count: int, n_vertices: int) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Random polygon sizes (3–8) and corner indices."""
    sizes = rng.integers(3, 9, size=count)
    return sizes, rng.integers(0, n_vertices, size=int(sizes.sum()))


def test_polygon_corners_undo_the_fan_of_any_sizes() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        sizes, corners = _polygons(rng, int(rng.integers(1, 40)), 500)
        fan = fan_offsets(sizes)
        assert fan.shape == (int((sizes - 2).sum()), 3)
        # The fan is the brute-force one: (c0, cj, cj+1) per polygon, in order.
        start = np.cumsum(sizes) - sizes
        expect = [(s, s + j, s + j + 1) for s, k in zip(start, sizes) for j in range(1, k - 1)]
        np.testing.assert_array_equal(fan, expect)
        np.testing.assert_array_equal(polygon_corners(corners[fan], sizes), corners)


def test_polygon_sizes_that_do_not_fit_the_triangles_are_an_error(tmp_path: Path) -> None:
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(InvalidMeshError, match="do not split"):
        polygon_corners(tri, np.array([5]))
    with pytest.raises(InvalidMeshError, match="do not split"):
        polygon_corners(tri, np.array([2, 4]))
    m = MeshData(np.zeros((4, 3)) + np.eye(4, 3), tri, polygon_sizes=np.array([3, 3, 3]))
    with pytest.raises(InvalidMeshError, match="do not split"):
        write_mesh(tmp_path / "never-written.obj", m)
    assert not (tmp_path / "never-written.obj").exists()


OBJ_MIXED = (
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv 3 0.5 0\nv 1.5 2 0\n"
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\nvt 0.2 0.8\n"
    "f 1/1 2/2 3/3 4/4\n"          # a quad
    "f 2/2 5/5 3/3\n"              # a triangle
    "f 5/5 7/6 6/1 8/2 3/3\n"      # a pentagon
)


def _face_lines(path: Path) -> list[str]:
    return [ln for ln in path.read_text().splitlines() if ln.startswith("f ")]


def test_obj_keeps_quads_and_ngons_with_their_uvs(tmp_path: Path) -> None:
    src = tmp_path / "mixed.obj"
    src.write_text(OBJ_MIXED)
    m = read_mesh(src)
    np.testing.assert_array_equal(m.polygon_sizes, [4, 3, 5])
    assert m.faces.shape == (6, 3) and m.face_texcoords.shape == (6, 3)
    out = tmp_path / "out.obj"
    write_mesh(out, m.vertices + 1.0, template=m)
    assert _face_lines(out) == _face_lines(src)
    back = read_mesh(out)
    np.testing.assert_array_equal(back.faces, m.faces)
    np.testing.assert_array_equal(back.face_texcoords, m.face_texcoords)
    np.testing.assert_allclose(back.vertices, m.vertices + 1.0, atol=1e-9)
    # A mesh of triangles stays one: no polygon sizes, the triangles written as they are.
    tri = tmp_path / "tri.obj"
    tri.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert read_mesh(tri).polygon_sizes is None
    # Faces given explicitly replace the template's, polygons and all.
    write_mesh(out, m.vertices, faces=m.faces, template=m)
    assert len(_face_lines(out)) == 6


def test_ply_writes_the_fans(tmp_path: Path) -> None:
    """PLY keeps triangles: trimesh, which reads it, would split quads its own way."""
    m = MeshData(np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3]]), polygon_sizes=np.array([4]))
    out = tmp_path / "quad.ply"
    write_mesh(out, m)
    np.testing.assert_array_equal(read_mesh(out).faces, m.faces)


def test_usd_keeps_the_polygons_and_their_uvs(tmp_path: Path) -> None:
    pytest.importorskip("pxr")
    src = tmp_path / "mixed.obj"
    src.write_text(OBJ_MIXED)
    m = read_mesh(src)
    out = tmp_path / "out.usda"
    write_mesh(out, m.vertices, template=m)
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out))  # held: its prims die with it
    mesh = UsdGeom.Mesh(stage.GetDefaultPrim())
    assert list(mesh.GetFaceVertexCountsAttr().Get()) == [4, 3, 5]
    assert list(mesh.GetFaceVertexIndicesAttr().Get()) == [0, 1, 2, 3, 1, 4, 2, 4, 6, 5, 7, 2]
    back = read_mesh(out)
    np.testing.assert_array_equal(back.polygon_sizes, [4, 3, 5])
    np.testing.assert_array_equal(back.faces, m.faces)
    np.testing.assert_allclose(back.texcoords[back.face_texcoords],
                               m.texcoords[m.face_texcoords], atol=1e-6)


def _quad_sleeve_obj(path: Path) -> None:
    """An open tube of quads (r = 6 cm) with per-corner UVs, over the test body's middle."""
    v, _ = tube(0.06, 0.3, 12, 24, y0=0.15, closed=False)
    rings, segs = 12, 24
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v]
    lines += [f"vt {j / segs:.6g} {i / rings:.6g}" for i in range(rings + 1)
              for j in range(segs + 1)]
    for i in range(rings):
        for j in range(segs):
            a, b = i * segs + j, i * segs + (j + 1) % segs
            ta, tb = i * (segs + 1) + j, i * (segs + 1) + j + 1
            # outward: (a, c, d, b) around the +y axis, as the tube's own triangles
            q = [(a, ta), (a + segs, ta + segs + 1), (b + segs, tb + segs + 1), (b, tb)]
            lines.append("f " + " ".join(f"{p + 1}/{t + 1}" for p, t in q))
    path.write_text("\n".join(lines) + "\n")


def test_dress_cli_writes_the_garments_quads_back(tmp_path: Path) -> None:
    body_v, body_f = tube(0.05, 0.6, 60, 40)
    rest, posed = tmp_path / "rest.obj", tmp_path / "posed.obj"
    write_mesh(rest, body_v, body_f)
    write_mesh(posed, bend(body_v, 0.6, 1.0), body_f)
    garment = tmp_path / "sleeve.obj"
    _quad_sleeve_obj(garment)
    out = tmp_path / "dressed.obj"
    run = subprocess.run(
        [sys.executable, "-m", "redress", "dress", "--garment", str(garment), "--body-rest",
         str(rest), "--body-posed", str(posed), "--output", str(out)],
        capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert _face_lines(out) == _face_lines(garment)
    dressed, source = read_mesh(out), read_mesh(garment)
    np.testing.assert_array_equal(dressed.polygon_sizes, np.full(12 * 24, 4))
    # the garment moved with the bend, its UVs stayed
    assert np.abs(dressed.vertices - source.vertices).max() > 0.01
    np.testing.assert_array_equal(dressed.face_texcoords, source.face_texcoords)


def test_sequence_sinks_keep_the_templates_polygons(tmp_path: Path) -> None:
    from redress.io import open_frame_sink

    src = tmp_path / "mixed.obj"
    src.write_text(OBJ_MIXED)
    m = read_mesh(src)
    frames = [m.vertices + 0.01 * k for k in range(3)]
    with open_frame_sink(tmp_path / "frames", m.faces, template=m) as sink:
        for f in frames:
            sink.append(f)
    written = sorted((tmp_path / "frames").glob("frame_*.obj"))
    assert len(written) == 3 and all(_face_lines(p) == _face_lines(src) for p in written)
    if importlib.util.find_spec("pxr") is not None:  # usd-core installed
        with open_frame_sink(tmp_path / "seq.usda", m.faces, template=m) as sink:
            for f in frames:
                sink.append(f)
        np.testing.assert_array_equal(read_mesh(tmp_path / "seq.usda").polygon_sizes, [4, 3, 5])


def test_inspect_counts_the_polygons(tmp_path: Path) -> None:
    from redress.inspect_file import inspect_file

    src = tmp_path / "mixed.obj"
    src.write_text(OBJ_MIXED)
    facts = inspect_file(src)["mesh"]
    assert facts["polygons"] == {3: 1, 4: 1, 5: 1} and facts["triangles"] == 6


def test_a_triangle_stored_as_a_quad_is_read_as_the_triangle(tmp_path: Path) -> None:
    """Issue: some exporters write a triangle as (a, b, c, c); its fan's second triangle
    repeats a vertex and the whole garment was refused as degenerate."""
    rng = np.random.default_rng(5)
    sizes, corners = _polygons(rng, 30, 200)
    # collapse one corner of every other polygon of more than three corners
    start = np.cumsum(sizes) - sizes
    hit = [k for k in range(len(sizes)) if sizes[k] > 3][::2]
    for k in hit:
        corners[start[k] + 2] = corners[start[k] + 1]
    keep = ~collapsed_corners(corners, sizes)
    assert (~keep).sum() >= len(hit)  # the collapsed ones (and any repeat rng made)
    # brute force: a polygon's corner is dropped when it equals the one before it
    for s0, n in zip(start, sizes):
        poly = corners[s0:s0 + n]
        dropped = [poly[j] == poly[j - 1] for j in range(n)]
        if n > 3 and n - sum(dropped) >= 3:
            np.testing.assert_array_equal(~keep[s0:s0 + n], dropped)
        else:
            assert keep[s0:s0 + n].all()
    src = tmp_path / "collapsed.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                   "vt 0 1\nf 1/1 2/2 3/3 3/3\nf 1/1 3/3 4/4\nf 2/2 5/1 5/1 5/1 3/3\n")
    m = read_mesh(src)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    np.testing.assert_array_equal(m.face_texcoords, [[0, 1, 2], [0, 2, 3], [1, 0, 2]])
    assert m.polygon_sizes is None  # every face is a triangle once read
    # A polygon of fewer than three distinct corners keeps them all: degenerate as stored,
    # for the binding to refuse by name ("repeats a vertex").
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 2 2\n")
    np.testing.assert_array_equal(read_mesh(tmp_path / "flat.obj").faces, [[0, 1, 1]] * 2)


def test_usd_triangle_stored_as_a_quad_keeps_its_face_varying_uvs(tmp_path: Path) -> None:
    pytest.importorskip("pxr")
    from pxr import Sdf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / "q.usda"))
    m = UsdGeom.Mesh.Define(stage, "/m")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([4, 3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 2, 0, 2, 3])
    st = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                              UsdGeom.Tokens.faceVarying)
    st.Set([(0.0, 0.0), (0.1, 0.0), (0.2, 0.0), (0.3, 0.0), (0.4, 0.0), (0.5, 0.0), (0.6, 0.0)])
    stage.Save()
    r = read_mesh(tmp_path / "q.usda")
    np.testing.assert_array_equal(r.faces, [[0, 1, 2], [0, 2, 3]])
    assert r.polygon_sizes is None
    # the dropped corner was the fourth of the first face: UVs 0.0 0.1 0.2 | 0.4 0.5 0.6
    np.testing.assert_allclose(r.texcoords[r.face_texcoords][:, :, 0],
                               [[0.0, 0.1, 0.2], [0.4, 0.5, 0.6]], atol=1e-6)


def test_polygon_edges_are_the_sides_without_the_fans_diagonals() -> None:
    from redress.io.polygons import polygon_edges

    rng = np.random.default_rng(9)
    sizes, corners = _polygons(rng, 25, 300)
    start = np.cumsum(sizes) - sizes
    brute = {tuple(sorted((int(c[j]), int(c[(j + 1) % len(c)]))))
             for c in (corners[s0:s0 + n] for s0, n in zip(start, sizes))
             for j in range(len(c))}
    got = polygon_edges(corners[fan_offsets(sizes)], sizes)
    assert {tuple(e) for e in got.tolist()} == brute and len(got) == len(brute)


def test_a_quad_garments_figures_measure_its_quads_sides(tmp_path: Path) -> None:
    """Sheared quads: their sides keep their length, the fans' diagonals do not; the
    figures and the strain map read the sides."""
    from redress.quality import figures_for_vertices
    from redress.report.fit_report import fit_maps

    src = tmp_path / "sheet.obj"
    k = 6
    lines = [f"v {x / (k - 1):.6g} {y / (k - 1):.6g} 0.3" for y in range(k) for x in range(k)]
    lines += [f"f {r * k + c + 1} {r * k + c + 2} {(r + 1) * k + c + 2} {(r + 1) * k + c + 1}"
              for r in range(k - 1) for c in range(k - 1)]
    src.write_text("\n".join(lines) + "\n")
    sheet = read_mesh(src)
    a = np.radians(20)  # rotate every vertical side about its lower end: a pure shear
    sheared = sheet.vertices.copy()
    sheared[:, 0] += np.sin(a) * sheet.vertices[:, 1]
    sheared[:, 1] = np.cos(a) * sheet.vertices[:, 1]
    body_v, body_f = tube(0.05, 0.2, 8, 16)  # far from the sheet
    f = figures_for_vertices(sheared, sheet, body_v, body_f)
    assert f["n_edges"] == 2 * k * (k - 1) and f["stretch_max"] < 1e-12
    as_triangles = MeshData(sheet.vertices, sheet.faces)
    assert figures_for_vertices(sheared, as_triangles, body_v, body_f)["stretch_max"] > 0.1
    maps = fit_maps(sheet.vertices, sheared, sheet.faces, np.ones(len(sheared)),
                    np.zeros(len(sheared), bool), polygon_sizes=sheet.polygon_sizes)
    np.testing.assert_allclose(maps.stretch, 0.0, atol=1e-12)


def test_a_bound_quad_garments_figures_count_its_quads_sides(tmp_path: Path) -> None:
    import redress
    from redress.quality import figures

    body_v, body_f = tube(0.05, 0.6, 60, 40)
    garment = tmp_path / "sleeve.obj"
    _quad_sleeve_obj(garment)
    b = redress.bind(garment, (body_v, body_f))
    r = b.dress(bend(body_v, 0.6, 1.0), drape_steps=0)
    rings, segs = 12, 24
    assert figures(r)["n_edges"] == (rings + 1) * segs + rings * segs  # no diagonals
    assert len(b.edges) == (rings + 1) * segs + 2 * rings * segs  # the solver's springs
