"""Frame sequences (npz/npy/pc2/usd/folder) and frame sinks (npz/pc2/glb/usda/folder)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest
from redress.errors import InvalidOptionError, MeshFormatError, MeshMismatchError
from redress.io import (
    MeshData,
    natural_key,
    open_frame_sink,
    read_frames,
    read_mesh,
    read_pc2,
    write_mesh,
    write_pc2,
)

FACES = np.array([[0, 1, 2], [0, 2, 3]])


def _frames(k: int = 6, n: int = 4, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(k, n, 3))


@pytest.mark.parametrize("compressed", [False, True])
def test_npz_frames(tmp_path: Path, compressed: bool) -> None:
    fr = _frames().astype(np.float32)
    p = tmp_path / "s.npz"
    (np.savez_compressed if compressed else np.savez)(p, faces=FACES, vertices=fr)
    seq = read_frames(p, n_vertices=4)
    assert len(seq) == 6 and seq.n_vertices == 4
    got = list(seq)
    assert got[0].dtype == np.float64
    np.testing.assert_array_equal(np.stack(got), fr)
    np.testing.assert_array_equal(seq[-1], fr[-1])
    with pytest.raises(MeshMismatchError, match="frame 0 has 4 vertices, expected 5"):
        read_frames(p, n_vertices=5)
    np.savez(tmp_path / "bad.npz", vertices=np.zeros((2, 4, 2)))
    with pytest.raises(MeshMismatchError):
        read_frames(tmp_path / "bad.npz")
    # another name for the only positions-shaped array is fine (see the test below)
    np.savez(tmp_path / "nokey.npz", verts=fr)
    np.testing.assert_array_equal(np.stack(list(read_frames(tmp_path / "nokey.npz"))), fr)


def test_pc2_and_npy_frames(tmp_path: Path) -> None:
    fr = _frames()
    write_pc2(tmp_path / "s.pc2", fr)
    np.save(tmp_path / "s.npy", fr)
    for name, atol in (("s.pc2", 1e-6), ("s.npy", 0)):
        seq = read_frames(tmp_path / name, 4)
        np.testing.assert_allclose(np.stack(list(seq)), fr, atol=atol)
    with pytest.raises(MeshFormatError, match="not found"):
        read_frames(tmp_path / "missing.pc2")


def test_folder_natural_sort_and_mismatch(tmp_path: Path) -> None:
    fr = _frames(k=12)
    folder = tmp_path / "seq"
    for i in range(12):
        write_mesh(folder / f"frame_{i}.obj", fr[i], FACES)
    (folder / "notes.txt").write_text("ignored")
    assert sorted(["f10", "f2", "f1"], key=natural_key) == ["f1", "f2", "f10"]
    seq = read_frames(folder, 4)
    assert len(seq) == 12
    np.testing.assert_allclose(np.stack(list(seq)), fr, atol=1e-8)  # frame_2 before frame_10
    write_mesh(folder / "frame_7.obj", np.zeros((5, 3)), FACES)
    with pytest.raises(MeshMismatchError, match=r"frame 7 \(frame_7.obj\)"):
        list(read_frames(folder, 4))
    with pytest.raises(MeshFormatError):
        read_frames(tmp_path / "empty_dir_missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(MeshFormatError, match="no"):
        read_frames(tmp_path / "empty")


@pytest.mark.parametrize("ext", [".npz", ".pc2", ".glb", ".usda", "/"])
def test_sinks_interrupted_keep_frames_done(tmp_path: Path, ext: str) -> None:
    fr = _frames(k=8)
    template = MeshData(fr[0], FACES, np.random.default_rng(3).random((6, 2)),
                        np.array([[0, 1, 2], [3, 4, 5]]))
    path = str(tmp_path / "out") + ext
    with pytest.raises(KeyboardInterrupt), open_frame_sink(path, FACES, template, fps=10) as s:
        for i in range(8):
            if i == 5:
                raise KeyboardInterrupt
            s.append(fr[i])
    assert s.n_frames == 5
    expect = fr[:5]
    if ext == ".npz":
        with np.load(path) as z:
            np.testing.assert_allclose(z["vertices"], expect, atol=1e-6)
            assert z["vertices"].dtype == np.float32
            np.testing.assert_array_equal(z["faces"], FACES)
        np.testing.assert_allclose(np.stack(list(read_frames(path))), expect, atol=1e-6)
    elif ext == ".pc2":
        np.testing.assert_allclose(read_pc2(path), expect, atol=1e-6)
    elif ext == ".usda":
        pytest.importorskip("pxr")
        np.testing.assert_allclose(np.stack(list(read_frames(path))), expect, atol=1e-6)
    elif ext == ".glb":
        g = pygltflib.GLTF2.load(path)
        assert len(g.meshes[0].primitives[0].targets) == 4
        t = g.accessors[g.animations[0].samplers[0].input]
        assert t.count == 5 and t.max == pytest.approx([0.4])
    else:
        names = sorted(q.name for q in Path(path).iterdir())
        assert names == [f"frame_{i:04d}.obj" for i in range(5)]
        m = read_mesh(Path(path) / "frame_0004.obj")
        np.testing.assert_allclose(m.vertices, fr[4], atol=1e-8)
        np.testing.assert_array_equal(m.face_texcoords, template.face_texcoords)
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]


def test_sink_validation(tmp_path: Path) -> None:
    with pytest.raises(InvalidOptionError):
        open_frame_sink(tmp_path / "x.abc", FACES)
    with open_frame_sink(tmp_path / "x.npz", FACES) as s:
        with pytest.raises(MeshMismatchError, match="frame 0"):
            s.append(np.zeros((3, 3)))  # face index 3 out of range
        s.append(np.zeros((4, 3)))
        with pytest.raises(MeshMismatchError, match="frame 1"):
            s.append(np.zeros((5, 3)))
    assert np.load(tmp_path / "x.npz")["vertices"].shape == (1, 4, 3)
    with pytest.raises(RuntimeError), open_frame_sink(tmp_path / "y.pc2", FACES):
        raise RuntimeError
    assert sorted(q.name for q in tmp_path.iterdir()) == ["x.npz"]


@pytest.mark.parametrize("suffix", [".npz", ".npy"])
def test_a_stack_of_no_frames_is_refused(tmp_path: Path, suffix: str) -> None:
    # Found with `redress sequence` on an empty stack: it wrote nothing, said "0 of 0
    # frames written" and exited 0.
    p = tmp_path / f"empty{suffix}"
    empty = np.zeros((0, 4, 3))
    if suffix == ".npz":
        np.savez(p, vertices=empty)
    else:
        np.save(p, empty)
    with pytest.raises(MeshFormatError, match="no frames"):
        read_frames(p)


@pytest.mark.parametrize("compressed", [False, True])
def test_npz_without_vertices_key_takes_its_only_positions_array(tmp_path: Path,
                                                                 compressed: bool) -> None:
    fr = _frames()
    p = tmp_path / "poses.npz"
    (np.savez_compressed if compressed else np.savez)(p, poses=fr, t=np.arange(len(fr)))
    seq = read_frames(p, 4)
    assert len(seq) == len(fr) and np.array_equal(np.stack(list(seq)), fr)
    np.savez(p, a=fr, b=fr)
    with pytest.raises(MeshFormatError, match=r"several arrays .*\['a', 'b'\]"):
        read_frames(p, 4)
    np.savez(p, t=np.arange(3.0))
    with pytest.raises(MeshFormatError, match=r"no 'vertices' array \(it holds \['t'\]\)"):
        read_frames(p, 4)
    np.savez(p, poses=fr)
    with pytest.raises(MeshMismatchError):
        read_frames(p, 5)


def test_mesh_frames_with_other_triangles_are_refused(tmp_path: Path) -> None:
    """Regression (issue: sequences, inputs): a folder frame of the rest body's vertex count
    but other triangles was dressed as a pose of it. Another order, start or winding of the
    same triangles is the same pose."""
    fr = _frames(3)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    write_mesh(tmp_path / "f_0.obj", fr[0], faces)
    write_mesh(tmp_path / "f_1.obj", fr[1], faces[::-1, ::-1])
    write_mesh(tmp_path / "f_2.obj", fr[2], np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 0]]))
    seq = read_frames(tmp_path, n_vertices=4, faces=faces)
    np.testing.assert_allclose(seq[1], fr[1], rtol=1e-6)
    with pytest.raises(MeshMismatchError, match=r"frame 2 \(.*f_2\.obj\) has other triangles"):
        seq[2]
    assert len(list(read_frames(tmp_path, n_vertices=4))) == 3  # without faces: positions only
    with pytest.raises(MeshMismatchError, match="other triangles"):
        read_frames(tmp_path / "f_2.obj", n_vertices=4, faces=faces)
