"""OBJ/PLY reading and writing, error typing, and atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from redress.errors import InvalidMeshError, MeshFormatError, MeshMismatchError
from redress.io import MeshData, atomic_dir, atomic_write, read_mesh, write_mesh

ASSETS = Path(
    os.environ.get("REDRESS_SHARED_ASSETS")
    or Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"
)
SPORTSUIT = ASSETS / "makehuman/female/garments/female_sportsuit01.obj"
BODY = ASSETS / "makehuman/female/body"


def _grid(rng: np.random.Generator) -> MeshData:
    """A 4x4-vertex grid with per-corner UVs (3 UV islands split at seams)."""
    xs, ys = np.meshgrid(np.arange(4.0), np.arange(4.0))
    v = np.stack([xs.ravel(), ys.ravel(), rng.normal(size=16)], axis=1) * 0.1
    quads = [(r * 4 + c, r * 4 + c + 1, r * 4 + c + 5, r * 4 + c + 4)
             for r in range(3) for c in range(3)]
    f = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    uv = rng.random((40, 2))
    ft = rng.integers(0, 40, size=f.shape)
    return MeshData(v, f, uv, ft)


def test_obj_round_trip_keeps_order_uvs_faces(tmp_path: Path) -> None:
    m = _grid(np.random.default_rng(0))
    out = tmp_path / "g.obj"
    write_mesh(out, m, header="test\nsecond line")
    r = read_mesh(out)
    np.testing.assert_allclose(r.vertices, m.vertices, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r.faces, m.faces)
    np.testing.assert_allclose(r.texcoords, m.texcoords, atol=1e-9)
    np.testing.assert_array_equal(r.face_texcoords, m.face_texcoords)
    assert r.path == out and r.faces.dtype == np.int64
    # dressed positions written with the template keep the template's faces and UVs
    moved = m.vertices + 0.5
    write_mesh(out, moved, template=r)
    r2 = read_mesh(out)
    np.testing.assert_allclose(r2.vertices, moved, atol=1e-9)
    np.testing.assert_array_equal(r2.face_texcoords, m.face_texcoords)
    with pytest.raises(MeshMismatchError):
        write_mesh(out, moved[:-1], template=r)


def test_obj_corner_forms_negative_indices_and_polygons(tmp_path: Path) -> None:
    p = tmp_path / "forms.obj"
    p.write_text(
        "# comment\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\ng grp\nusemtl m\ns off\n"
        "f 1 2 3\nf 1//1 3//1 4//1\nf -5/1/1 -4/2/1 -1/3/1\nf\t1 2 3 4 5  \n"
    )
    m = read_mesh(p)
    assert m.vertices.shape == (5, 3)
    np.testing.assert_array_equal(
        m.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4], [0, 1, 2], [0, 2, 3], [0, 3, 4]])
    assert m.face_texcoords is None  # not every corner has a vt
    q = tmp_path / "quad.obj"
    q.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                 "f 1/4 2/3 3/2 4/1\n")
    mq = read_mesh(q)
    np.testing.assert_array_equal(mq.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(mq.face_texcoords, [[3, 2, 1], [3, 1, 0]])


@pytest.mark.parametrize(
    ("text", "exc", "needle"),
    [
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 zero 1\nf 1 2 3\n", MeshFormatError, ":4:"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", MeshFormatError, ":4:"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nbogus 1\nf 1 2 3\n", MeshFormatError, ":4:"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", MeshFormatError, ":4:"),
        ("v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n", InvalidMeshError, "vertex 2"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n", InvalidMeshError, ":5:"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", InvalidMeshError, "index -4"),
        ("v 0 0 0\n", InvalidMeshError, "no faces"),
        ("# nothing\n", InvalidMeshError, "no vertices"),
        # Regression (robustness sweep, session 24): an index past int64 raised a bare
        # OverflowError from numpy, a traceback on the CLI.
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n", InvalidMeshError,
         ":4: face corner '99999999999999999999999' indexes past"),
    ],
)
def test_obj_errors_are_typed(tmp_path: Path, text: str, exc: type, needle: str) -> None:
    p = tmp_path / "bad.obj"
    p.write_text(text)
    with pytest.raises(exc, match=needle):
        read_mesh(p)


def test_obj_with_a_byte_order_mark_reads_as_without(tmp_path: Path) -> None:
    # Regression (robustness sweep, session 24): the BOM Windows editors put first made
    # the first line an "unknown OBJ statement".
    text = "# garment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    (tmp_path / "plain.obj").write_text(text, encoding="utf-8")
    (tmp_path / "bom.obj").write_text(text, encoding="utf-8-sig")
    a, b = read_mesh(tmp_path / "plain.obj"), read_mesh(tmp_path / "bom.obj")
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)


def test_missing_file_and_bad_write_leave_nothing(tmp_path: Path) -> None:
    with pytest.raises(MeshFormatError, match="not found"):
        read_mesh(tmp_path / "nope.obj")
    (tmp_path / "folder.obj").mkdir()
    with pytest.raises(MeshFormatError, match="is a folder"):
        read_mesh(tmp_path / "folder.obj")
    (tmp_path / "folder.obj").rmdir()
    (tmp_path / "flat.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\n"
                                        b"property float x\nend_header\n1\n2\n3\n")
    with pytest.raises(MeshFormatError, match="no 'y' in it"):
        read_mesh(tmp_path / "flat.ply")
    (tmp_path / "flat.ply").unlink()
    v = np.zeros((3, 3))
    for faces, vv in (([[0, 1, 3]], v), ([[0, 1, 2]], np.array([[0, 0, 0], [1, 0, 0], [np.inf, 0, 0]]))):
        for ext in (".obj", ".ply"):
            with pytest.raises(InvalidMeshError):
                write_mesh(tmp_path / f"o{ext}", vv, np.array(faces))
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_removes_temp_on_error(tmp_path: Path) -> None:
    target = tmp_path / "x.bin"
    with pytest.raises(RuntimeError), atomic_write(target) as f:
        f.write(b"partial")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt), atomic_write(target, "w") as f:
        f.write("new")
        raise KeyboardInterrupt
    assert target.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1
    with atomic_write(target, "w") as f:
        f.write("new")
    assert target.read_text() == "new"
    d = tmp_path / "folder"
    with pytest.raises(ValueError), atomic_dir(d) as t:
        (t / "a.txt").write_text("a")
        raise ValueError
    assert not d.exists()
    for content in ("a", "b"):
        with atomic_dir(d) as t:
            (t / "a.txt").write_text(content)
    assert (d / "a.txt").read_text() == "b" and sorted(p.name for p in tmp_path.iterdir()) == [
        "folder", "x.bin"]


def test_ply_round_trip_with_colors(tmp_path: Path) -> None:
    m = _grid(np.random.default_rng(1))
    colors = np.random.default_rng(2).integers(0, 256, (16, 4), dtype=np.uint8)
    out = tmp_path / "g.ply"
    write_mesh(out, m.vertices, m.faces, colors=colors, header="made by test")
    r = read_mesh(out)
    np.testing.assert_allclose(r.vertices, m.vertices.astype(np.float32), atol=0)
    np.testing.assert_array_equal(r.faces, m.faces)
    tm = trimesh.load(out, process=False)
    np.testing.assert_array_equal(tm.visual.vertex_colors, colors)
    write_mesh(tmp_path / "g.stl", m)  # trimesh fallback
    assert len(read_mesh(tmp_path / "g.stl").faces) == len(m.faces)


@pytest.mark.skipif(not SPORTSUIT.is_file(), reason="shared assets not available")
def test_sportsuit_asset_round_trip(tmp_path: Path) -> None:
    m = read_mesh(SPORTSUIT)
    tm = trimesh.load(SPORTSUIT, process=False, maintain_order=True)
    assert m.vertices.shape == (1797, 3) == tm.vertices.shape
    assert m.faces.shape == (3436, 3)
    np.testing.assert_allclose(m.vertices, tm.vertices, atol=1e-12)
    assert m.has_uv and m.face_texcoords.shape == (3436, 3)
    write_mesh(tmp_path / "s.obj", m.vertices, template=m)
    r = read_mesh(tmp_path / "s.obj")
    np.testing.assert_allclose(r.vertices, m.vertices, atol=1e-9)
    np.testing.assert_array_equal(r.faces, m.faces)
    np.testing.assert_array_equal(r.face_texcoords, m.face_texcoords)
    np.testing.assert_allclose(r.texcoords, m.texcoords, atol=1e-9)


@pytest.mark.skipif(not (BODY / "rest_quads.obj").is_file(), reason="shared assets not available")
def test_body_quads_fan_match_triangulated_asset() -> None:
    tri, quads = read_mesh(BODY / "rest.obj"), read_mesh(BODY / "rest_quads.obj")
    assert tri.vertices.shape == (13380, 3)
    np.testing.assert_array_equal(tri.faces, quads.faces)
    np.testing.assert_array_equal(tri.vertices, quads.vertices)


def test_obj_line_continuation_joins_and_keeps_line_numbers(tmp_path: Path) -> None:
    p = tmp_path / "cont.obj"
    p.write_text("v 0 0 0\nv 1 0 \\\n 0\nv 1 1 0\nf 1 2 \\\n3\nq bad\n")
    with pytest.raises(MeshFormatError, match=r"cont\.obj:7: unknown OBJ statement 'q bad'"):
        read_mesh(p)
    p.write_text("v 0 0 0\nv 1 0 \\\n 0\nv 1 1 0\nf 1 2 \\\n3\n")
    m = read_mesh(p)
    assert m.vertices.tolist() == [[0, 0, 0], [1, 0, 0], [1, 1, 0]]
    assert m.faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".off", ".stl", ".glb", ".gltf"])
def test_every_mesh_suffix_writes_what_reads_back(tmp_path: Path, suffix: str) -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.5]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    p = tmp_path / f"m{suffix}"
    write_mesh(p, v, faces=f)
    m = read_mesh(p)
    # STL keeps no shared vertices: compare the triangles' corners
    np.testing.assert_allclose(m.vertices[m.faces], v[f], atol=1e-6)
