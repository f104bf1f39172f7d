"""UVs through glTF, which keeps one per vertex: kept where the mesh allows it, else a warning."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from redress.io import MeshData, open_frame_sink, read_mesh, write_mesh
from redress.io.vertex_uv import per_vertex_uv, seam_split, without_seam_copies


def _grid(seam: bool) -> MeshData:
    """A 3×3-vertex grid whose corners index a shuffled copy of per-vertex UVs; with
    ``seam``, vertex 4 (the middle) gets another UV in one of its corners."""
    xs, ys = np.meshgrid(np.arange(3.0), np.arange(3.0))
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(9)], axis=1) * 0.1
    f = np.array([(r * 3 + c, r * 3 + c + 1, r * 3 + c + 4) for r in range(2) for c in range(2)]
                 + [(r * 3 + c, r * 3 + c + 4, r * 3 + c + 3) for r in range(2)
                    for c in range(2)])
    uv_of_vertex = np.random.default_rng(2).random((9, 2))
    order = np.random.default_rng(3).permutation(9)  # UVs stored in another order
    texcoords = np.vstack([uv_of_vertex[order], [[0.9, 0.9]]])
    face_tex = np.argsort(order)[f]
    if seam:
        k = int(np.argwhere(f == 4)[0, 0])
        face_tex[k, list(f[k]).index(4)] = 9
    return MeshData(v, f, texcoords, face_tex)


def test_per_vertex_uv_where_every_corner_agrees() -> None:
    m = _grid(seam=False)
    uv = per_vertex_uv(len(m.vertices), m.faces, m.texcoords, m.face_texcoords)
    np.testing.assert_array_equal(uv[m.faces], m.texcoords[m.face_texcoords])
    seam = _grid(seam=True)
    assert per_vertex_uv(9, seam.faces, seam.texcoords, seam.face_texcoords) is None
    assert per_vertex_uv(9, m.faces, None, None) is None


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_keeps_per_vertex_uvs_in_vertex_order(tmp_path: Path, suffix: str) -> None:
    m = _grid(seam=False)
    out = tmp_path / f"g{suffix}"
    moved = m.vertices + np.array([0.0, 0.0, 0.05])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_mesh(out, moved, template=m)
    back = read_mesh(out)
    np.testing.assert_allclose(back.vertices, moved, atol=1e-6)
    np.testing.assert_array_equal(back.faces, m.faces)
    np.testing.assert_allclose(back.texcoords[back.face_texcoords],
                               m.texcoords[m.face_texcoords], atol=1e-6)


def _random_seamed(rng: np.random.Generator, n: int = 40, m: int = 70) -> MeshData:
    """Random triangles over ``n`` vertices whose corners take one of a few UVs per vertex
    (seams through some vertices; some UVs stored twice under other ``vt`` indices)."""
    f = np.array([rng.choice(n, 3, replace=False) for _ in range(m)])
    choices = rng.random((n, 3, 2))
    texcoords = np.vstack([choices.reshape(-1, 2), choices.reshape(-1, 2)])
    pick = np.where(rng.random(f.shape) < 0.7, 0, rng.integers(1, 3, f.shape))
    dup = rng.random(f.shape) < 0.3  # the same UV through its second vt entry
    face_tex = f * 3 + pick + np.where(dup, 3 * n, 0)
    return MeshData(rng.random((n, 3)), f, texcoords, face_tex)


def test_seam_split_against_a_loop_over_the_corners() -> None:
    rng = np.random.default_rng(24)
    for _ in range(20):
        m = _random_seamed(rng)
        n = len(m.vertices)
        s = seam_split(n, m.faces, m.texcoords, m.face_texcoords)
        corner_uv = m.texcoords[m.face_texcoords]
        np.testing.assert_array_equal(s.source[:n], np.arange(n))
        np.testing.assert_array_equal(s.source[s.faces], m.faces)
        np.testing.assert_array_equal(s.uv[s.faces], corner_uv)
        # The loop: one output vertex per distinct (vertex, UV value); the first corner's
        # UV stays with the vertex, the others are copies in the order they first appear.
        seen: dict[tuple, int] = {}
        first_uv: dict[int, tuple] = {}
        extra = []
        for (v, uv) in zip(m.faces.ravel().tolist(), map(tuple, corner_uv.reshape(-1, 2))):
            first_uv.setdefault(v, uv)
            if (v, uv) not in seen:
                seen[(v, uv)] = v if first_uv[v] == uv else n + len(extra)
                if seen[(v, uv)] >= n:
                    extra.append(v)
        assert len(s.source) == n + len(extra)
        np.testing.assert_array_equal(s.source[n:], extra)
        want = np.array([seen[(v, uv)] for v, uv in
                         zip(m.faces.ravel().tolist(), map(tuple, corner_uv.reshape(-1, 2)))])
        np.testing.assert_array_equal(s.faces.ravel(), want)


def test_seam_split_keeps_a_mesh_without_seams() -> None:
    m = _grid(seam=False)
    s = seam_split(9, m.faces, m.texcoords, m.face_texcoords)
    np.testing.assert_array_equal(s.source, np.arange(9))
    np.testing.assert_array_equal(s.faces, m.faces)
    # A UV stored twice, once as -0.0: one value, so no copy.
    tex = np.vstack([m.texcoords, [[0.0, 0.5]], [[-0.0, 0.5]]])
    face_tex = np.full_like(m.face_texcoords, len(tex) - 2)
    face_tex[0, 0] = len(tex) - 1
    assert len(seam_split(9, m.faces, tex, face_tex).source) == 9


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_copies_seam_vertices_and_keeps_their_uvs(tmp_path: Path, suffix: str) -> None:
    # Regression (quads, thread strain and glTF UVs session): a glTF output of a garment
    # with UV seams through vertices (every shared MakeHuman OBJ) lost all its UVs.
    m = _grid(seam=True)
    moved = m.vertices + np.array([0.0, 0.0, 0.05])
    out = tmp_path / f"g{suffix}"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_mesh(out, moved, template=m)
    back = read_mesh(out)
    assert len(back.vertices) == 10  # the middle vertex twice, its copy last
    np.testing.assert_allclose(back.vertices[:9], moved, atol=1e-6)
    np.testing.assert_allclose(back.vertices[9], moved[4], atol=1e-6)
    np.testing.assert_allclose(back.vertices[back.faces], moved[m.faces], atol=1e-6)
    np.testing.assert_allclose(back.texcoords[back.face_texcoords],
                               m.texcoords[m.face_texcoords], atol=1e-6)
    np.testing.assert_allclose(without_seam_copies(back.vertices, 9), moved, atol=1e-6)


def test_without_seam_copies_refuses_other_vertices() -> None:
    v = np.random.default_rng(5).random((6, 3))
    assert without_seam_copies(np.vstack([v, v[[2, 0]]]), 6) is not None
    assert without_seam_copies(np.vstack([v, v[[2]] + 1e-3]), 6) is None
    assert without_seam_copies(v[:5], 6) is None
    np.testing.assert_array_equal(without_seam_copies(v, 6), v)


def test_animated_glb_keeps_per_vertex_uvs(tmp_path: Path) -> None:
    m = _grid(seam=False)
    with open_frame_sink(tmp_path / "seq.glb", m.faces, template=m) as sink:
        for k in range(3):
            sink.append(m.vertices + 0.01 * k)
    back = read_mesh(tmp_path / "seq.glb")  # the base frame
    np.testing.assert_allclose(back.texcoords[back.face_texcoords],
                               m.texcoords[m.face_texcoords], atol=1e-6)


def test_animated_glb_copies_seam_vertices_in_every_frame(tmp_path: Path) -> None:
    import json
    import struct

    m = _grid(seam=True)
    frames = [m.vertices + np.array([0.0, 0.01 * k, 0.0]) for k in range(3)]
    with open_frame_sink(tmp_path / "seq.glb", m.faces, template=m) as sink:
        for v in frames:
            sink.append(v)
    back = read_mesh(tmp_path / "seq.glb")  # the base frame
    np.testing.assert_allclose(back.vertices[:9], frames[0], atol=1e-6)
    np.testing.assert_allclose(back.texcoords[back.face_texcoords],
                               m.texcoords[m.face_texcoords], atol=1e-6)
    raw = (tmp_path / "seq.glb").read_bytes()
    (n_json,) = struct.unpack_from("<I", raw, 12)
    doc = json.loads(raw[20:20 + n_json])
    blob = raw[20 + n_json + 8:]
    targets = doc["meshes"][0]["primitives"][0]["targets"]
    base = back.vertices
    for k, t in enumerate(targets, start=1):
        acc = doc["accessors"][t["POSITION"]]
        view = doc["bufferViews"][acc["bufferView"]]
        delta = np.frombuffer(blob, np.float32, acc["count"] * 3,
                              view["byteOffset"]).reshape(-1, 3)
        np.testing.assert_allclose((base + delta)[:9], frames[k], atol=1e-6)
        np.testing.assert_allclose((base + delta)[9], frames[k][4], atol=1e-6)


def test_cli_says_a_warning_in_one_line(tmp_path: Path, capsys) -> None:
    import redress
    from redress.cli import main

    d = Path(redress.__file__).parent / "data" / "female"
    out = tmp_path / "dressed.obj"
    # Metres taken for decimetres: a body 0.159 m tall, which the CLI says in one line.
    assert main(["dress", "--garment", str(d / "female_sportsuit01.obj"), "--body-rest",
                 str(d / "rest.obj"), "--body-posed", str(d / "run01.obj"), "--output",
                 str(out), "--drape-steps", "0", "--unit", "dm"]) == 0
    err = capsys.readouterr().err
    assert "redress: warning: the rest body is 0.159 m tall" in err and "Warning:" not in err
    assert out.is_file()


def test_cli_glb_output_keeps_the_uvs_and_reports_back(tmp_path: Path, capsys) -> None:
    import redress
    from redress.cli import main

    d = Path(redress.__file__).parent / "data" / "female"  # UV seams through vertices
    garment = read_mesh(d / "female_sportsuit01.obj")
    common = ["--garment", str(d / "female_sportsuit01.obj"), "--body-rest",
              str(d / "rest.obj"), "--body-posed", str(d / "run01.obj")]
    for suffix in (".glb", ".obj"):
        assert main(["dress", *common, "--output", str(tmp_path / f"d{suffix}"),
                     "--drape-steps", "0"]) == 0
    assert "warning" not in capsys.readouterr().err
    glb, obj = read_mesh(tmp_path / "d.glb"), read_mesh(tmp_path / "d.obj")
    n = len(garment.vertices)
    assert len(glb.vertices) > n
    np.testing.assert_allclose(glb.vertices[:n], obj.vertices, atol=1e-6)
    np.testing.assert_allclose(glb.texcoords[glb.face_texcoords],
                               garment.texcoords[garment.face_texcoords], atol=1e-6)
    assert main(["report", *common, "--result", str(tmp_path / "d.glb"), "--out",
                 str(tmp_path / "report")]) == 0


def test_inspect_says_whether_a_gltf_output_keeps_the_uvs(tmp_path: Path, capsys) -> None:
    from redress.cli import main
    from redress.inspect_file import inspect_file

    per_vertex, seam = tmp_path / "per_vertex.obj", tmp_path / "seam.obj"
    write_mesh(per_vertex, _grid(seam=False))
    write_mesh(seam, _grid(seam=True))
    assert inspect_file(per_vertex)["mesh"]["uvs_per_vertex"] is True
    assert inspect_file(seam)["mesh"]["uvs_per_vertex"] is False
    assert main(["inspect", str(seam)]) == 0
    assert "seams through vertices" in capsys.readouterr().out
