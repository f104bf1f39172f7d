"""Hand-written GLB: decoded with pygltflib (accessors by hand) and loaded by trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh
from redress.errors import InvalidOptionError, MeshMismatchError
from redress.io import GlbMesh, vertex_normals, write_glb

_DTYPES = {5126: np.float32, 5125: np.uint32, 5121: np.uint8}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}


def _accessor(g: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    assert view.byteOffset % 4 == 0
    blob = g.binary_blob()
    dt = np.dtype(_DTYPES[acc.componentType])
    start = view.byteOffset + (acc.byteOffset or 0)
    n = acc.count * _WIDTH[acc.type]
    return np.frombuffer(blob, dtype=dt, count=n, offset=start).reshape(acc.count, -1)


def _box() -> tuple[np.ndarray, np.ndarray]:
    tm = trimesh.creation.box()
    return np.asarray(tm.vertices), np.asarray(tm.faces, dtype=np.int64)


def test_static_glb(tmp_path: Path) -> None:
    v, f = _box()
    colors = np.random.default_rng(0).integers(0, 256, (len(v), 3), dtype=np.uint8)
    p = tmp_path / "s.glb"
    write_glb(p, [GlbMesh("box", v, f, colors=colors), GlbMesh("box2", v + 3, f)])
    raw = p.read_bytes()
    assert raw[:4] == b"glTF" and int.from_bytes(raw[8:12], "little") == len(raw)
    g = pygltflib.GLTF2.load(str(p))
    prim = g.meshes[0].primitives[0]
    np.testing.assert_allclose(_accessor(g, prim.attributes.POSITION), v, atol=1e-7)
    np.testing.assert_array_equal(_accessor(g, prim.indices).reshape(-1, 3), f)
    np.testing.assert_array_equal(_accessor(g, prim.attributes.COLOR_0)[:, :3], colors)
    normals = _accessor(g, prim.attributes.NORMAL)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-6)
    assert g.accessors[prim.attributes.POSITION].min == pytest.approx(v.min(0).tolist())
    mat = g.materials[prim.material]
    assert mat.doubleSided and mat.pbrMetallicRoughness.metallicFactor == 0
    scene = trimesh.load(p, process=False)
    assert sum(len(m.vertices) for m in scene.geometry.values()) == 2 * len(v)


def test_morph_glb_reproduces_frames(tmp_path: Path) -> None:
    v, f = _box()
    rng = np.random.default_rng(1)
    frames = v[None] + rng.normal(scale=0.1, size=(5, len(v), 3))
    times = np.array([0.0, 0.5, 1.0, 1.25, 2.0])
    p = tmp_path / "m.glb"
    write_glb(p, [GlbMesh("cloth", v, f, morph_frames=frames, frame_times=times)],
              interpolation="STEP")
    g = pygltflib.GLTF2.load(str(p))
    prim = g.meshes[0].primitives[0]
    base = _accessor(g, prim.attributes.POSITION)
    assert len(prim.targets) == 4
    anim = g.animations[0]
    sampler = anim.samplers[anim.channels[0].sampler]
    assert anim.channels[0].target.path == "weights" and sampler.interpolation == "STEP"
    np.testing.assert_allclose(_accessor(g, sampler.input).ravel(), times, atol=1e-7)
    weights = _accessor(g, sampler.output).reshape(5, 4)
    for k in range(5):
        deltas = sum(weights[k, t] * _accessor(g, prim.targets[t]["POSITION"])
                     for t in range(4))
        np.testing.assert_allclose(base + deltas, frames[k], atol=1e-6)
    assert len(trimesh.load(p, process=False).geometry["cloth"].vertices) == len(v)


def test_glb_validation(tmp_path: Path) -> None:
    v, f = _box()
    with pytest.raises(MeshMismatchError):
        write_glb(tmp_path / "a.glb", [GlbMesh("x", v, f, colors=np.zeros((3, 3)))])
    with pytest.raises(InvalidOptionError):
        write_glb(tmp_path / "a.glb", [GlbMesh("x", v, f, morph_frames=np.stack([v, v]),
                                               frame_times=np.array([1.0, 1.0]))])
    assert list(tmp_path.iterdir()) == []
    n = vertex_normals(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]]),
                       np.array([[0, 1, 2]]))
    np.testing.assert_allclose(n, [[0, 0, 1]] * 4)
