"""UVs through glTF, which keeps one per vertex: kept where the mesh allows it, else a warning."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from redress.io import MeshData, open_frame_sink, read_mesh, write_mesh
from redress.io.vertex_uv import per_vertex_uv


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


def test_gltf_says_when_a_seam_loses_the_uvs(tmp_path: Path) -> None:
    m = _grid(seam=True)
    with pytest.warns(UserWarning, match="UVs not written"):
        write_mesh(tmp_path / "g.glb", m.vertices, template=m)
    assert read_mesh(tmp_path / "g.glb").texcoords is None


def test_animated_glb_keeps_per_vertex_uvs(tmp_path: Path) -> None:
    m = _grid(seam=False)
    with open_frame_sink(tmp_path / "seq.glb", m.faces, template=m) as sink:
        for k in range(3):
            sink.append(m.vertices + 0.01 * k)
    back = read_mesh(tmp_path / "seq.glb")  # the base frame
    np.testing.assert_allclose(back.texcoords[back.face_texcoords],
                               m.texcoords[m.face_texcoords], atol=1e-6)


def test_cli_says_a_warning_in_one_line(tmp_path: Path, capsys) -> None:
    import redress
    from redress.cli import main

    d = Path(redress.__file__).parent / "data" / "female"  # UV seams through vertices
    out = tmp_path / "dressed.glb"
    assert main(["dress", "--garment", str(d / "female_sportsuit01.obj"), "--body-rest",
                 str(d / "rest.obj"), "--body-posed", str(d / "run01.obj"), "--output",
                 str(out), "--drape-steps", "0"]) == 0
    err = capsys.readouterr().err
    assert f"redress: warning: {out}: UVs not written" in err and "Warning:" not in err
    assert out.is_file()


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
