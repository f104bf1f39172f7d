"""Skinned glTF 2.0 avatars (``.glb`` / ``.gltf``): the body mesh and its animation as frames.

A game or web avatar (Ready Player Me, VRM, a Mixamo character exported from Blender) is
one glTF file: a mesh skinned to a joint hierarchy (``JOINTS_n`` / ``WEIGHTS_n``, inverse
bind matrices) and animations of the joints' translation, rotation and scale. Read here
without any glTF library (the format is a JSON document and binary buffers):

- :func:`read_gltf_skinned_mesh` — the skinned mesh with the most vertices (an avatar's
  body beside its eyes and teeth; its primitives concatenated in order) in world space as
  the file stores it, UVs (``TEXCOORD_0``) kept: the rest body;
- :func:`read_gltf_animation` — that mesh posed by an animation at its key times (a baked
  animation) or at a steady rate (sparse keys; STEP, LINEAR with quaternion slerp,
  CUBICSPLINE), by linear blend skinning as
  the glTF specification defines it (``Σ w · global(joint) · inverseBind · v``): the body
  frames, in the same vertex order.

Morph targets (blend shapes) are not applied; sparse accessors and compressed geometry
(Draco, meshopt) are refused.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MeshFormatError, RedressError

#: What a malformed document raises from deep inside (a missing key, an index past a
#: list, a string where a number belongs, a node cycle, a view past its buffer).
_MALFORMED = (KeyError, IndexError, TypeError, ValueError, AttributeError, OverflowError,
              RecursionError, struct.error)

__all__ = ["SkinnedAnimation", "gltf_has_skin", "read_gltf_animation", "read_gltf_skinned_mesh"]

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
               5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@contextlib.contextmanager
def _guard(path: object) -> Iterator[None]:
    """One error for a malformed glTF, whatever deep inside it trips over."""
    try:
        yield
    except RedressError:
        raise
    except _MALFORMED as exc:
        raise MeshFormatError(f"{path}: malformed glTF ({type(exc).__name__}: {exc})") from None


class _Gltf:
    """A parsed glTF document with its buffers."""

    def __init__(self, path: Path) -> None:
        self.path = path
        raw = path.read_bytes()
        bin_chunk = None
        if raw[:4] == b"glTF":
            if len(raw) < 20:
                raise MeshFormatError(f"{path}: truncated GLB header")
            _, version, _ = struct.unpack_from("<4sII", raw, 0)
            if version != 2:
                raise MeshFormatError(f"{path}: glTF version {version}, only 2 is read")
            offset, chunks = 12, []
            while offset + 8 <= len(raw):
                size, kind = struct.unpack_from("<II", raw, offset)
                chunks.append((kind, raw[offset + 8:offset + 8 + size]))
                offset += 8 + size
            text = next((c for k, c in chunks if k == 0x4E4F534A), None)
            bin_chunk = next((c for k, c in chunks if k == 0x004E4942), None)
            if text is None:
                raise MeshFormatError(f"{path}: GLB without a JSON chunk")
        else:
            text = raw
        try:
            self.doc: dict[str, Any] = json.loads(text)
        except (ValueError, UnicodeDecodeError) as exc:
            raise MeshFormatError(f"{path}: not a glTF document ({exc})") from None
        packed = {"KHR_draco_mesh_compression", "EXT_meshopt_compression"}
        used = packed.intersection(self.doc.get("extensionsUsed", []))
        if used:  # their accessors hold no data of their own: refused, not read as zeros
            raise MeshFormatError(f"{path}: compressed geometry ({', '.join(sorted(used))}) is "
                                  "not read; export the avatar without mesh compression")
        self._bin = bin_chunk
        # Read on first use: telling whether a file holds a skin needs the JSON only.
        self._buffers: dict[int, bytes] = {}

    def buffer(self, i: int) -> bytes:
        """Buffer ``i``'s bytes (the GLB's binary chunk, a data URI or a file beside)."""
        if i not in self._buffers:
            self._buffers[i] = self._buffer(self.doc["buffers"][i])
        return self._buffers[i]

    def _buffer(self, b: dict) -> bytes:
        uri = b.get("uri")
        if uri is None:
            if self._bin is None:
                raise MeshFormatError(f"{self.path}: a buffer without data")
            return self._bin
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        file = self.path.parent / uri
        if not file.is_file():
            raise MeshFormatError(f"{self.path}: buffer file {uri} not found")
        return file.read_bytes()

    def accessor(self, i: int) -> np.ndarray:
        """Accessor ``i`` as ``(count, width)`` float64 (normalized integers scaled to
        [0, 1] or [-1, 1], others as stored)."""
        acc = self.doc["accessors"][i]
        if "sparse" in acc:
            raise MeshFormatError(f"{self.path}: sparse accessor {i} is not supported")
        dtype = np.dtype(_COMPONENTS[acc["componentType"]]).newbyteorder("<")
        width, count = _WIDTH[acc["type"]], acc["count"]
        if "bufferView" not in acc:
            return np.zeros((count, width))
        view = self.doc["bufferViews"][acc["bufferView"]]
        data = self.buffer(view["buffer"])
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        item = dtype.itemsize * width
        stride = view.get("byteStride") or item
        if start + stride * (count - 1) + item > len(data):
            raise MeshFormatError(f"{self.path}: accessor {i} runs past its buffer")
        a = np.ndarray((count, width), dtype=dtype, buffer=data, offset=start,
                       strides=(stride, dtype.itemsize)).astype(np.float64)
        if acc.get("normalized") and dtype.kind in "iu":
            a = np.maximum(a / np.iinfo(dtype).max, -1.0)
        return a

    def local(self, node: dict, pose: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """A node's local 4×4 matrix (column vectors), with ``pose`` overriding its
        ``translation`` / ``rotation`` (x, y, z, w) / ``scale``."""
        if "matrix" in node and not pose:
            return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
        t = np.asarray((pose or {}).get("translation", node.get("translation", [0, 0, 0])))
        q = np.asarray((pose or {}).get("rotation", node.get("rotation", [0, 0, 0, 1])))
        s = np.asarray((pose or {}).get("scale", node.get("scale", [1, 1, 1])))
        m = np.eye(4)
        m[:3, :3] = _quat_matrix(q) * s
        m[:3, 3] = t
        return m

    def globals(self, poses: dict[int, dict[str, np.ndarray]]) -> list[np.ndarray]:
        """Every node's world matrix with ``poses[node]`` overriding its TRS."""
        nodes = self.doc.get("nodes", [])
        parent = [-1] * len(nodes)
        for k, nd in enumerate(nodes):
            for c in nd.get("children", []):
                parent[c] = k
        out: list[np.ndarray | None] = [None] * len(nodes)

        def world(k: int) -> np.ndarray:
            if out[k] is None:
                m = self.local(nodes[k], poses.get(k))
                out[k] = m if parent[k] < 0 else world(parent[k]) @ m
            return out[k]  # type: ignore[return-value]

        return [world(k) for k in range(len(nodes))]


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / max(np.linalg.norm(q), 1e-300)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    d = float(a @ b)
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + u * (b - a)
    else:
        th = np.arccos(d)
        q = (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)
    return q / np.linalg.norm(q)


def _sample(times: np.ndarray, values: np.ndarray, mode: str, t: float,
            rotation: bool) -> np.ndarray:
    """A sampler's value at time ``t`` (clamped to its key range)."""
    cubic = mode == "CUBICSPLINE"
    v = values.reshape(len(times), 3, -1)[:, 1] if cubic else values
    if t <= times[0]:
        return v[0]
    if t >= times[-1]:
        return v[-1]
    k = int(np.searchsorted(times, t, side="right") - 1)
    dt = times[k + 1] - times[k]
    u = (t - times[k]) / dt
    if mode == "STEP":
        return v[k]
    if cubic:  # glTF Appendix C: Hermite with the out-tangent of k and in-tangent of k + 1
        tri = values.reshape(len(times), 3, -1)
        u2, u3 = u * u, u * u * u
        out = ((2 * u3 - 3 * u2 + 1) * tri[k, 1] + (u3 - 2 * u2 + u) * dt * tri[k, 2]
               + (-2 * u3 + 3 * u2) * tri[k + 1, 1] + (u3 - u2) * dt * tri[k + 1, 0])
        return out / np.linalg.norm(out) if rotation else out
    return _slerp(v[k], v[k + 1], u) if rotation else v[k] + u * (v[k + 1] - v[k])


def _skinned_mesh(g: _Gltf, n_vertices: int | None) -> dict:
    """The node of the skinned mesh with ``n_vertices`` vertices (the first), else of the
    one with the most."""
    found = []
    for k, nd in enumerate(g.doc.get("nodes", [])):
        if "mesh" in nd and "skin" in nd:
            prims = g.doc["meshes"][nd["mesh"]]["primitives"]
            n = sum(g.doc["accessors"][p["attributes"]["POSITION"]]["count"] for p in prims)
            found.append((n, k, nd))
    if not found:
        raise MeshFormatError(f"{g.path}: no skinned mesh (a node with a mesh and a skin)")
    if n_vertices is not None:
        for n, _, nd in found:
            if n == n_vertices:
                return nd
    return max(found, key=lambda f: (f[0], -f[1]))[2]


def _open(path: str | os.PathLike[str]) -> _Gltf:
    p = Path(path)
    if not p.is_file():
        raise MeshFormatError(f"glTF file not found: {p}")
    with _guard(p):
        g = _Gltf(p)
        if not isinstance(g.doc, dict):
            raise MeshFormatError(f"{p}: a glTF document is a JSON object")
        return g


def gltf_has_skin(path: str | os.PathLike[str]) -> bool:
    """Whether a glTF file holds a skinned mesh (False for an unreadable one)."""
    try:
        g = _open(path)
        with _guard(path):
            return any("mesh" in nd and "skin" in nd for nd in g.doc.get("nodes", []))
    except MeshFormatError:
        return False


class _Skin:
    """A skinned mesh's rest positions, triangles, UVs and per-vertex joints and weights."""

    def __init__(self, g: _Gltf, node: dict) -> None:
        skin = g.doc["skins"][node["skin"]]
        self.joints = skin["joints"]
        self.ibm = (g.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
                    if "inverseBindMatrices" in skin
                    else np.tile(np.eye(4), (len(self.joints), 1, 1)))
        verts, faces, uvs, jts, wts = [], [], [], [], []
        for prim in g.doc["meshes"][node["mesh"]]["primitives"]:
            if prim.get("mode", 4) != 4:
                raise MeshFormatError(f"{g.path}: a primitive of mode {prim['mode']} "
                                      "(only triangles are read)")
            a = prim["attributes"]
            v = g.accessor(a["POSITION"])
            base = sum(len(x) for x in verts)
            idx = (g.accessor(prim["indices"]).astype(np.int64).ravel() if "indices" in prim
                   else np.arange(len(v)))
            faces.append(idx.reshape(-1, 3) + base)
            uvs.append(g.accessor(a["TEXCOORD_0"]) if "TEXCOORD_0" in a else None)
            sets = sorted(int(k.split("_")[1]) for k in a if k.startswith("JOINTS_"))
            if not sets:
                raise MeshFormatError(f"{g.path}: a skinned primitive without JOINTS_0")
            jts.append(np.hstack([g.accessor(a[f"JOINTS_{k}"]) for k in sets]).astype(np.int64))
            wts.append(np.hstack([g.accessor(a[f"WEIGHTS_{k}"]) for k in sets]))
            verts.append(v)
        self.rest = np.concatenate(verts)
        self.faces = np.concatenate(faces)
        self.uv = np.concatenate(uvs) if all(u is not None for u in uvs) else None
        self.j = np.concatenate(jts)
        w = np.concatenate(wts)
        if self.j.max(initial=0) >= len(self.joints) or self.j.min(initial=0) < 0:
            raise MeshFormatError(f"{g.path}: a joint index past the skin's "
                                  f"{len(self.joints)} joints")
        self.w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)

    def posed(self, world: list[np.ndarray]) -> np.ndarray:
        """Linear blend skinning with the nodes' world matrices ``world``: ``(n, 3)``."""
        mats = np.stack([world[jt] @ b for jt, b in zip(self.joints, self.ibm)])[:, :3, :]
        vh = np.hstack([self.rest, np.ones((len(self.rest), 1))])
        per = np.einsum("nkab,nb->nka", mats[self.j], vh)  # each influence on its vertex
        return np.einsum("nk,nka->na", self.w, per)


def _skin_of(g: _Gltf, n_vertices: int | None) -> _Skin:
    with _guard(g.path):
        return _Skin(g, _skinned_mesh(g, n_vertices))


def read_gltf_skinned_mesh(path: str | os.PathLike[str], n_vertices: int | None = None):
    """The skinned mesh of a glTF avatar as a :class:`redress.io.mesh.MeshData`: skinned
    with the joints as the file stores them (what a viewer shows before any animation), its
    primitives concatenated in order, UVs from ``TEXCOORD_0``. The mesh: the one with
    ``n_vertices`` vertices, else the one with the most."""
    from .mesh import MeshData, validate_mesh

    g = _open(path)
    skin = _skin_of(g, n_vertices)
    with _guard(g.path):
        mesh = MeshData(skin.posed(g.globals({})), skin.faces, path=g.path)
    if skin.uv is not None:
        mesh.texcoords, mesh.face_texcoords = skin.uv, skin.faces.copy()
    validate_mesh(mesh.vertices, mesh.faces, str(g.path))
    return mesh


#: Frame rate of an animation whose keys are not evenly spaced (sparse keyframes), when
#: none is asked for.
RESAMPLE_FPS = 30.0


def _frame_times(keys: np.ndarray, fps: float | None) -> tuple[np.ndarray, float | None]:
    """Frame times from the channels' key times ``keys`` (sorted, unique) and a requested
    rate: the keys themselves when evenly spaced and no other rate is asked for."""
    if len(keys) < 2:
        return keys, None
    steps = np.diff(keys)
    even = steps.max() <= 1.01 * steps.min()
    own = float(1.0 / np.mean(steps)) if even else None
    if fps is None and own is not None:
        return keys, own
    rate = float(fps) if fps is not None else RESAMPLE_FPS
    if own is not None and abs(rate - own) <= 1e-6 * own:
        return keys, own
    count = int(np.floor((keys[-1] - keys[0]) * rate + 1e-9)) + 1
    return keys[0] + np.arange(count) / rate, rate


class SkinnedAnimation:
    """A glTF avatar's skinned mesh posed by one of its animations, frame by frame (each
    frame computed when asked for: memory does not grow with the animation's length).

    Attributes
    ----------
    times : (f,) float64
        The frame times, seconds: the channels' key times when they are evenly spaced (a
        baked animation), else every ``1 / fps`` from the first key to the last (``fps``
        given, else :data:`RESAMPLE_FPS`); one 0 without animation.
    fps : float or None
        The frames' rate (None for a single frame).
    n_vertices : int
        Vertices of the skinned mesh (the order of :func:`read_gltf_skinned_mesh`).
    """

    def __init__(self, path: str | os.PathLike[str], n_vertices: int | None = None,
                 animation: int | str = 0, fps: float | None = None) -> None:
        g = self._g = _open(path)
        self._skin = _skin_of(g, n_vertices)
        self.n_vertices = len(self._skin.rest)
        with _guard(g.path):
            anims = g.doc.get("animations", [])
            self._channels = []
            if anims:
                names = [a.get("name", "") for a in anims]
                k = names.index(animation) if animation in names else animation
                if not isinstance(k, int) or not 0 <= k < len(anims):
                    listed = ", ".join(f"{i}: {n!r}" for i, n in enumerate(names))
                    raise MeshFormatError(f"{g.path}: no animation {animation!r} "
                                          f"(it has {listed})")
                an = anims[k]
                for ch in an["channels"]:
                    what = ch["target"].get("path")
                    if (what not in ("translation", "rotation", "scale")
                            or "node" not in ch["target"]):
                        continue  # morph weights: not applied
                    smp = an["samplers"][ch["sampler"]]
                    self._channels.append((ch["target"]["node"], what,
                                           g.accessor(smp["input"]).ravel(),
                                           g.accessor(smp["output"]),
                                           smp.get("interpolation", "LINEAR")))
            keys = (np.unique(np.concatenate([c[2] for c in self._channels]))
                    if self._channels else np.zeros(1))
        self.times, self.fps = _frame_times(keys, fps)

    def __len__(self) -> int:
        return len(self.times)

    def frame(self, i: int) -> np.ndarray:
        """The skinned mesh at ``times[i]``, ``(n, 3)`` float64 world positions."""
        t = float(self.times[i])
        with _guard(self._g.path):
            poses: dict[int, dict[str, np.ndarray]] = {}
            for nd, what, ts, vals, mode in self._channels:
                poses.setdefault(nd, {})[what] = _sample(ts, vals, mode, t, what == "rotation")
            out = self._skin.posed(self._g.globals(poses))
        if not np.isfinite(out).all():
            raise MeshFormatError(f"{self._g.path}: the animation poses vertices at non-finite "
                                  f"positions at {t} s")
        return out


def read_gltf_animation(path: str | os.PathLike[str], n_vertices: int | None = None,
                        animation: int | str = 0, fps: float | None = None) -> np.ndarray:
    """The skinned mesh of a glTF avatar posed by ``animation`` (its index, or its name) at
    the frame times of :class:`SkinnedAnimation` (which computes them one at a time),
    ``(f, n, 3)`` float64 world positions in the vertex order of
    :func:`read_gltf_skinned_mesh` (a file without animations gives one frame: the joints
    as stored)."""
    a = SkinnedAnimation(path, n_vertices, animation, fps)
    return np.stack([a.frame(i) for i in range(len(a))])
