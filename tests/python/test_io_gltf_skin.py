"""Skinned glTF avatars: the skinned body and its animation as body frames, against the
analytic pose of a two-joint leg."""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from redress.errors import MeshFormatError
from redress.io import read_frames, read_mesh
from redress.io.gltf_skin import gltf_has_skin, read_gltf_animation

#: A strip of 8 points: the lower four on the hip joint, the upper four on the knee (1 m up).
LEG = np.array([(x, y, 0.0) for x in (0.1, -0.1) for y in (0.0, 0.5, 1.5, 2.0)])
QUADS = [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6)]
TURN = [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]  # 90 degrees about z, (x, y, z, w)


class _Pack:
    """glTF buffers, views and accessors packed by hand, written as ``.glb`` or ``.gltf``."""

    def __init__(self) -> None:
        self.blobs: list[bytes] = []
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, a: np.ndarray, ctype: int, kind: str) -> int:
        data = np.ascontiguousarray(a).tobytes()
        offset = sum(len(b) for b in self.blobs)
        self.blobs.append(data + b"\0" * (-len(data) % 4))
        self.views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        self.accessors.append({"bufferView": len(self.views) - 1, "componentType": ctype,
                               "count": len(a), "type": kind})
        return len(self.accessors) - 1

    def write(self, path: Path, doc: dict) -> None:
        doc = {**doc, "asset": {"version": "2.0"}, "accessors": self.accessors,
               "bufferViews": self.views}
        data = b"".join(self.blobs)
        if path.suffix == ".gltf":
            (path.parent / f"{path.stem}.bin").write_bytes(data)
            doc["buffers"] = [{"uri": f"{path.stem}.bin", "byteLength": len(data)}]
            path.write_text(json.dumps(doc))
            return
        doc["buffers"] = [{"byteLength": len(data)}]
        text = json.dumps(doc).encode()
        text += b" " * (-len(text) % 4)
        body = (struct.pack("<II", len(text), 0x4E4F534A) + text
                + struct.pack("<II", len(data), 0x004E4942) + data)
        path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)


def _leg_glb(path: Path, interpolation: str = "LINEAR", lift: float = 0.0) -> None:
    """A glTF avatar by hand: the leg skinned to a hip and a knee, an animation turning the
    knee 90 degrees about z from time 0 to 1 (and the hip ``lift`` up, STEP, at time 1), an
    unskinned 'eye' triangle beside it, UVs on the leg; ``.glb`` or ``.gltf`` by suffix."""
    pack = _Pack()
    add = pack.add
    tris = np.array([t for a, b, c, d in QUADS for t in ((a, b, c), (a, c, d))], np.uint16)
    up = LEG[:, 1] >= 1
    joints = np.zeros((8, 4), np.uint8)
    joints[up, 0] = 1
    weights = np.zeros((8, 4), np.float32)
    weights[:, 0] = 1.0
    ibm = np.stack([np.eye(4), np.eye(4)])  # as glTF stores them: column after column
    ibm[1, 3, 1] = -1.0  # the knee's: a translation by (0, -1, 0), in the fourth column
    prim = {"attributes": {"POSITION": add(LEG.astype(np.float32), 5126, "VEC3"),
                           "JOINTS_0": add(joints, 5121, "VEC4"),
                           "WEIGHTS_0": add(weights, 5126, "VEC4"),
                           "TEXCOORD_0": add(LEG[:, :2].astype(np.float32) / 2, 5126, "VEC2")},
            "indices": add(tris.ravel(), 5123, "SCALAR")}
    eye = {"attributes": {"POSITION": add(np.array([[0, 3, 0], [0.1, 3, 0], [0, 3.1, 0]],
                                                   np.float32), 5126, "VEC3")}}
    times = add(np.array([0.0, 1.0], np.float32), 5126, "SCALAR")
    if interpolation == "CUBICSPLINE":  # (in-tangent, value, out-tangent) per key, flat
        zero = [0.0, 0.0, 0.0, 0.0]
        keys = np.array([zero, [0, 0, 0, 1], zero, zero, TURN, zero], np.float32)
    else:
        keys = np.array([[0, 0, 0, 1], TURN], np.float32)
    pack.write(path, {
        "scene": 0, "scenes": [{"nodes": [0, 2, 3]}],
        "nodes": [{"name": "hip", "children": [1]},
                  {"name": "knee", "translation": [0, 1, 0]},
                  {"name": "leg", "mesh": 0, "skin": 0},
                  {"name": "eye", "mesh": 1}],
        "meshes": [{"primitives": [prim]}, {"primitives": [eye]}],
        "skins": [{"joints": [0, 1],
                   "inverseBindMatrices": add(ibm.reshape(2, 16).astype(np.float32),
                                              5126, "MAT4")}],
        "animations": [{"name": "kick",
                        "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                                     {"sampler": 1, "target": {"node": 0, "path": "translation"}}],
                        "samplers": [{"input": times, "interpolation": interpolation,
                                      "output": add(keys, 5126, "VEC4")},
                                     {"input": times, "interpolation": "STEP",
                                      "output": add(np.array([[0, 0, 0], [0, lift, 0]],
                                                             np.float32), 5126, "VEC3")}]}],
    })


def _turned(u: float, lift: float = 0.0) -> np.ndarray:
    """The leg with the knee turned by ``u`` of 90 degrees about z (through the knee)."""
    a = u * np.pi / 2
    out = LEG.copy()
    up = LEG[:, 1] >= 1
    x, y = LEG[up, 0], LEG[up, 1] - 1
    out[up, 0], out[up, 1] = np.cos(a) * x - np.sin(a) * y, 1 + np.sin(a) * x + np.cos(a) * y
    out[:, 1] += lift
    return out


@pytest.mark.parametrize("name", ["leg.glb", "leg.gltf"])
def test_skinned_avatar_frames_match_the_analytic_pose(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    _leg_glb(path, lift=0.25)
    assert gltf_has_skin(path)
    body = read_mesh(path)  # the skinned leg, not the eye; its UVs kept
    np.testing.assert_allclose(body.vertices, LEG, atol=1e-7)
    assert len(body.faces) == 6
    np.testing.assert_allclose(body.texcoords, LEG[:, :2] / 2, atol=1e-7)
    frames = read_frames(path, n_vertices=8)
    assert len(frames) == 2
    np.testing.assert_allclose(frames[0], LEG, atol=1e-6)
    np.testing.assert_allclose(frames[1], _turned(1.0, lift=0.25), atol=1e-6)


def test_linear_and_cubic_rotations_between_keys(tmp_path: Path) -> None:
    """Half-way keys: LINEAR is a slerp (45 degrees); CUBICSPLINE with flat tangents and
    these two keys gives the Hermite blend of the quaternions, normalized."""
    from redress.io.gltf_skin import _sample

    times = np.array([0.0, 1.0])
    q = _sample(times, np.array([[0, 0, 0, 1], TURN]), "LINEAR", 0.5, True)
    np.testing.assert_allclose(q, [0, 0, np.sin(np.pi / 8), np.cos(np.pi / 8)], atol=1e-12)
    zero = [0.0] * 4
    tri = np.array([zero, [0, 0, 0, 1], zero, zero, TURN, zero])
    qc = _sample(times, tri, "CUBICSPLINE", 0.5, True)
    mid = 0.5 * (np.array([0, 0, 0, 1]) + np.array(TURN))
    np.testing.assert_allclose(qc, mid / np.linalg.norm(mid), atol=1e-12)
    path = tmp_path / "c.glb"
    _leg_glb(path, "CUBICSPLINE")
    np.testing.assert_allclose(read_gltf_animation(path)[1], _turned(1.0), atol=1e-6)


def test_unskinned_and_malformed_gltf(tmp_path: Path) -> None:
    import trimesh

    static = tmp_path / "static.glb"
    trimesh.creation.box().export(static)
    assert not gltf_has_skin(static)
    assert len(read_frames(static)) == 1  # a plain mesh stays one frame
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF" + struct.pack("<II", 2, 40) + b"\0" * 8)
    assert not gltf_has_skin(bad)
    with pytest.raises(MeshFormatError):
        read_gltf_animation(bad)
    with pytest.raises(MeshFormatError, match="no skinned mesh"):
        read_gltf_animation(static)
    path = tmp_path / "leg.glb"
    _leg_glb(path)
    np.testing.assert_array_equal(read_gltf_animation(path, animation="kick"),
                                  read_gltf_animation(path))
    with pytest.raises(MeshFormatError, match="no animation 3 .it has 0: 'kick'"):
        read_gltf_animation(path, animation=3)
    with pytest.raises(MeshFormatError, match="no animation 'walk'"):
        read_frames(path, animation="walk")
    gltf = tmp_path / "draco.gltf"
    _leg_glb(gltf)
    doc = json.loads(gltf.read_text())
    doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    gltf.write_text(json.dumps(doc))
    with pytest.raises(MeshFormatError, match="compressed geometry"):
        read_gltf_animation(gltf)


@pytest.mark.parametrize("break_it", [
    lambda d: d["nodes"][1].update(children=[0]),          # a cycle: hip -> knee -> hip
    lambda d: d["nodes"][0].update(children=[9]),          # a child past the nodes
    lambda d: d["animations"][0]["channels"][0].update(target=None),
    lambda d: d["nodes"][1].update(translation={"x": 1}),  # a dict where numbers belong
    lambda d: d["accessors"][0].update(count=10**6),       # a view past its buffer
    lambda d: d["buffers"][0].update(uri=7),
])
def test_malformed_gltf_is_one_clear_error(tmp_path: Path, break_it) -> None:
    """Regression (found by a fuzz of the avatar reader: 16 kinds of raw TypeError,
    IndexError, AttributeError, RecursionError on broken documents): whatever is broken,
    the reader raises MeshFormatError naming the file."""
    path = tmp_path / "leg.gltf"
    _leg_glb(path)
    doc = json.loads(path.read_text())
    break_it(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(MeshFormatError, match="leg.gltf"):
        list(read_gltf_animation(path))


ASSETS = Path(os.environ.get("REDRESS_SHARED_ASSETS",
                             Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"))


def _quaternion(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(r)
    if t > 0:
        w = np.sqrt(1 + t) / 2
        return np.array([(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
                         (r[1, 0] - r[0, 1]) / (4 * w), w])
    k = int(np.argmax(np.diag(r)))
    i, j = (k + 1) % 3, (k + 2) % 3
    s = np.sqrt(1 + r[k, k] - r[i, i] - r[j, j]) * 2
    q = np.zeros(4)
    q[k], q[i], q[j] = s / 4, (r[i, k] + r[k, i]) / s, (r[j, k] + r[k, j]) / s
    q[3] = (r[j, i] - r[i, j]) / s
    return q


@pytest.mark.skipif(not (ASSETS / "makehuman").is_dir(), reason="shared assets absent")
def test_makehuman_body_as_a_skinned_avatar(tmp_path: Path) -> None:
    """The shared female body as a glTF avatar (163 joints, up to 9 influences a vertex, so
    three JOINTS/WEIGHTS sets; each joint's animation the transition's skinning matrices):
    the frames read back are the sequence's own LBS vertices."""
    root = ASSETS / "makehuman" / "female"
    rest = read_mesh(root / "body" / "rest.obj")
    skin = np.load(root / "body" / "skin.npz")
    seq = np.load(root / "sequences" / "run01_transition.npz")
    w = skin["weights"]
    order = np.argsort(-w, axis=1)[:, :12]
    joints = order.astype(np.uint8)
    weights = np.take_along_axis(w, order, axis=1).astype(np.float32)
    pack = _Pack()
    attrs = {"POSITION": pack.add(rest.vertices.astype(np.float32), 5126, "VEC3")}
    for k in range(3):
        attrs[f"JOINTS_{k}"] = pack.add(joints[:, 4 * k:4 * k + 4].copy(), 5121, "VEC4")
        attrs[f"WEIGHTS_{k}"] = pack.add(weights[:, 4 * k:4 * k + 4].copy(), 5126, "VEC4")
    prim = {"attributes": attrs,
            "indices": pack.add(rest.faces.astype(np.uint32).ravel(), 5125, "SCALAR")}
    mats = seq["skin_matrices"].astype(np.float64)  # (f, J, 4, 4), column vectors
    n_joints = mats.shape[1]
    times = pack.add(seq["t"].astype(np.float32), 5126, "SCALAR")
    samplers, channels = [], []
    for j in range(n_joints):
        rot = np.array([_quaternion(m[:3, :3]) for m in mats[:, j]], np.float32)
        samplers += [{"input": times, "output": pack.add(rot, 5126, "VEC4")},
                     {"input": times, "output": pack.add(mats[:, j, :3, 3].astype(np.float32),
                                                         5126, "VEC3")}]
        channels += [{"sampler": 2 * j, "target": {"node": j, "path": "rotation"}},
                     {"sampler": 2 * j + 1, "target": {"node": j, "path": "translation"}}]
    path = tmp_path / "female.glb"
    pack.write(path, {
        "scene": 0, "scenes": [{"nodes": list(range(n_joints + 1))}],
        "nodes": [{"name": str(n)} for n in skin["joint_names"]]
        + [{"name": "body", "mesh": 0, "skin": 0}],
        "meshes": [{"primitives": [prim]}],
        "skins": [{"joints": list(range(n_joints))}],  # inverse bind matrices: identity
        "animations": [{"channels": channels, "samplers": samplers}],
    })
    frames = read_frames(path, n_vertices=len(rest.vertices))
    assert len(frames) == 24
    for k in (0, 11, 23):
        np.testing.assert_allclose(frames[k], seq["vertices"][k], atol=2e-5)
    # The avatar as rest body and frames on the command line: the garment dressed as from
    # the OBJ rest body and the npz frames (float32 inputs move a few vertices a little).
    from redress.cli import main

    garment = root / "garments" / "female_sportsuit01.obj"
    fast = ["--drape-steps", "0", "--relax-iterations", "0", "--quiet"]
    assert main(["sequence", "--garment", str(garment), "--body-rest", str(path), "--frames",
                 str(path), "--output", str(tmp_path / "a.npz"), *fast]) == 0
    assert main(["sequence", "--garment", str(garment), "--body-rest", str(root / "body" /
                 "rest.obj"), "--frames", str(root / "sequences" / "run01_transition.npz"),
                 "--output", str(tmp_path / "b.npz"),
                 *fast]) == 0
    assert main(["sequence", "--garment", str(garment), "--frames", str(path), "--output",
                 str(tmp_path / "c.npz"), *fast]) == 0  # the avatar is its own rest body
    np.testing.assert_array_equal(np.load(tmp_path / "c.npz")["vertices"],
                                  np.load(tmp_path / "a.npz")["vertices"])
    a, b = np.load(tmp_path / "a.npz")["vertices"], np.load(tmp_path / "b.npz")["vertices"]
    assert a.shape == (24, len(read_mesh(garment).vertices), 3)
    d = np.linalg.norm(a - b, axis=2)
    assert np.percentile(d, 99) < 1e-3, np.percentile(d, 99)
    out = tmp_path / "batch"
    assert main(["batch", "--garment", str(garment), "--body-rest", str(path), "--poses",
                 str(path), "--output", str(out), *fast]) == 0
    assert sorted(q.name for q in out.iterdir())[::23] == ["female_0000.obj", "female_0023.obj"]


def test_frame_times_keep_baked_keys_and_resample_sparse_ones() -> None:
    from redress.io.gltf_skin import RESAMPLE_FPS, _frame_times

    baked = np.arange(5) / 30.0
    t, fps = _frame_times(baked, None)
    np.testing.assert_array_equal(t, baked)
    assert fps == pytest.approx(30.0)
    t, fps = _frame_times(np.array([0.0, 0.1, 1.0]), None)  # sparse keyframes
    assert fps == RESAMPLE_FPS and len(t) == 31 and t[-1] == pytest.approx(1.0)
    t, fps = _frame_times(baked, 10.0)  # another rate asked for
    np.testing.assert_allclose(t, [0.0, 0.1])
    assert _frame_times(np.zeros(1), None)[1] is None


def test_redress_inspect_lists_meshes_and_animations(tmp_path: Path, capsys) -> None:
    """`redress inspect`: counts and closure of a mesh, an avatar's skinned meshes and
    animations, and a clear non-zero exit for a missing file."""
    from redress.cli import main

    path = tmp_path / "leg.glb"
    _leg_glb(path)
    rest = Path(__file__).resolve().parents[2] / "python" / "redress" / "data" / "female" / "rest.obj"
    assert main(["inspect", str(rest), str(path)]) == 0
    out = capsys.readouterr().out
    assert "13380 vertices, 26756 triangles, 1 piece, no UVs, closed, wound outward" in out
    assert "8 vertices, 6 triangles" in out and "skinned meshes: 'leg'" in out
    assert "animation 0 'kick': 2 frames, 1 fps, 1 s" in out
    assert main(["inspect", "--json", str(path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["mesh"]["closed"] is False and info["mesh"]["open_edges"] == 8
    assert info["animation"]["animations"][0]["name"] == "kick"
    assert main(["inspect", str(tmp_path / "missing.obj")]) == 2
    assert "not found" in capsys.readouterr().err


def test_animation_option_needs_a_gltf_avatar(tmp_path: Path, capsys) -> None:
    from redress.cli import main

    data = Path(__file__).resolve().parents[2] / "python" / "redress" / "data" / "female"
    frames = tmp_path / "f.npz"
    np.savez(frames, vertices=read_mesh(data / "rest.obj").vertices[None])
    assert main(["sequence", "--garment", str(data / "female_sportsuit01.obj"), "--body-rest",
                 str(data / "rest.obj"), "--frames", str(frames), "--output",
                 str(tmp_path / "o.npz"), "--animation", "walk", "--quiet"]) == 2
    assert "--animation" in capsys.readouterr().err and not (tmp_path / "o.npz").exists()
    assert main(["sequence", "--garment", str(data / "female_sportsuit01.obj"), "--frames",
                 str(frames), "--output", str(tmp_path / "o.npz"), "--quiet"]) == 2
    assert "--body-rest is needed" in capsys.readouterr().err
