"""Binary glTF 2.0 (``.glb``) export, written by hand: static meshes and baked animation.

Each :class:`GlbMesh` becomes a node with float32 positions (with min/max), computed
vertex normals, uint32 indices, optional ``COLOR_0`` (normalized uint8 VEC4) and a
shared double-sided PBR material (metallic 0, roughness 0.8). A mesh with
``morph_frames`` gets one morph target per frame after the first (``POSITION``
deltas from frame 0, the base) and an animation channel on the node's ``weights``
that switches (``STEP``) or blends (``LINEAR``) between them at ``frame_times``;
this plays in browser glTF viewers (three.js, Babylon, model-viewer) and imports
into Blender as shape keys.

Size: every frame stores a full delta array, ``12 * n`` bytes per frame (plus a
``k * (k - 1)`` float32 weight table), so e.g. 240 frames of a 13k-vertex body is
~38 MB. That is accepted; use ``.pc2`` for long sequences. Morph targets carry no
normal deltas, so shading uses the base pose's normals.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidMeshError, InvalidOptionError, MeshMismatchError
from .atomic import atomic_write
from .mesh import validate_mesh

__all__ = ["GlbMesh", "vertex_normals", "write_glb"]

_FLOAT, _UBYTE, _UINT = 5126, 5121, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclass
class GlbMesh:
    """One mesh of a ``.glb`` scene.

    Attributes
    ----------
    name : str
    vertices : (n, 3) float
        Static positions (ignored when ``morph_frames`` is given: frame 0 is the base).
    faces : (m, 3) int
    colors : (n, 3|4) uint8, or float in [0, 1], or None
        Per-vertex colours.
    morph_frames : (k, n, 3) float or None
        Absolute positions per animation frame.
    frame_times : (k,) float seconds or None
        Time of each frame; defaults to ``arange(k) / 24``.
    uv : (n, 2) float or None
        Per-vertex UVs (OBJ convention, ``v`` up; written as glTF's ``TEXCOORD_0``, whose
        ``v`` runs down).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None = None
    morph_frames: np.ndarray | None = None
    frame_times: np.ndarray | None = None
    uv: np.ndarray | None = None


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, (n, 3) float32; isolated vertices get +Z."""
    v = np.asarray(vertices, dtype=np.float64)
    fn = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    length = np.linalg.norm(vn, axis=1)
    vn[length == 0] = (0.0, 0.0, 1.0)
    length[length == 0] = 1.0
    return (vn / length[:, None]).astype(np.float32)


def _rgba8(colors: np.ndarray, n: int, name: str) -> np.ndarray:
    c = np.asarray(colors)
    if c.ndim != 2 or c.shape[0] != n or c.shape[1] not in (3, 4):
        raise MeshMismatchError(f"glb mesh {name!r}: colors must be ({n}, 3|4), got {c.shape}")
    if c.dtype.kind == "f":
        c = np.clip(np.rint(c * 255.0), 0, 255)
    out = np.full((n, 4), 255, dtype=np.uint8)
    out[:, : c.shape[1]] = c
    return out


def _material(name: str, grey: float) -> dict:
    """Double-sided PBR material (metallic 0, roughness 0.8); COLOR_0 multiplies it."""
    return {"name": name, "doubleSided": True, "pbrMetallicRoughness": {
        "baseColorFactor": [grey, grey, grey, 1.0], "metallicFactor": 0.0,
        "roughnessFactor": 0.8}}


class _Builder:
    """Accumulates bufferViews/accessors over one binary buffer (4-byte aligned)."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, data: np.ndarray, ctype: int, atype: str, target: int | None = None,
            minmax: bool = False, normalized: bool = False) -> int:
        data = np.ascontiguousarray(data)
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": data.nbytes}
        if target is not None:
            view["target"] = target
        self.blob += data.tobytes()
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": ctype,
               "count": int(data.shape[0]), "type": atype}
        if normalized:
            acc["normalized"] = True
        if minmax:
            flat = data.reshape(data.shape[0], -1)
            acc["min"] = flat.min(axis=0).astype(float).tolist()
            acc["max"] = flat.max(axis=0).astype(float).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def write_glb(path: str | os.PathLike[str], meshes: list[GlbMesh],
              interpolation: str = "LINEAR") -> None:
    """Write ``meshes`` to a binary glTF 2.0 file atomically.

    Parameters
    ----------
    path
        Output ``.glb`` file.
    meshes
        Meshes to write, one node each (Y-up, metres, as glTF expects).
    interpolation
        ``"LINEAR"`` (blend consecutive frames) or ``"STEP"`` for morph animations.

    Raises
    ------
    InvalidMeshError, MeshMismatchError
        Bad geometry, or colours / frames whose vertex count differs from the mesh.
    InvalidOptionError
        Unknown interpolation, or frame times not strictly increasing.
    """
    if interpolation not in ("LINEAR", "STEP"):
        raise InvalidOptionError(f"interpolation must be LINEAR or STEP, got {interpolation!r}")
    if not meshes:
        raise InvalidMeshError(f"{path}: no meshes to write")
    b = _Builder()
    gl_meshes, nodes, samplers, channels = [], [], [], []
    for mi, m in enumerate(meshes):
        faces = np.asarray(m.faces, dtype=np.int64)
        frames = None if m.morph_frames is None else np.asarray(m.morph_frames, np.float64)
        if frames is not None:
            if frames.ndim != 3 or frames.shape[2] != 3 or len(frames) == 0:
                raise MeshMismatchError(f"glb mesh {m.name!r}: morph_frames must be (k, n, 3), "
                                        f"got {frames.shape}")
            base = frames[0]
        else:
            base = np.asarray(m.vertices, dtype=np.float64)
        validate_mesh(base, faces, f"glb mesh {m.name!r}")
        if frames is not None and not np.isfinite(frames).all():
            bad = int(np.argmax(~np.isfinite(frames).all(axis=(1, 2))))
            raise InvalidMeshError(f"glb mesh {m.name!r}: morph frame {bad} is not finite")
        n = len(base)
        attrs = {
            "POSITION": b.add(base.astype(np.float32), _FLOAT, "VEC3", _ARRAY_BUFFER, True),
            "NORMAL": b.add(vertex_normals(base, faces), _FLOAT, "VEC3", _ARRAY_BUFFER),
        }
        if m.colors is not None:
            attrs["COLOR_0"] = b.add(_rgba8(m.colors, n, m.name), _UBYTE, "VEC4", _ARRAY_BUFFER,
                                     normalized=True)
        if m.uv is not None:
            uv = np.asarray(m.uv, dtype=np.float64)
            if uv.shape != (n, 2) or not np.isfinite(uv).all():
                raise MeshMismatchError(f"glb mesh {m.name!r}: uv must be finite ({n}, 2), "
                                        f"got {uv.shape}")
            attrs["TEXCOORD_0"] = b.add(np.c_[uv[:, 0], 1.0 - uv[:, 1]].astype(np.float32),
                                        _FLOAT, "VEC2", _ARRAY_BUFFER)
        prim = {"attributes": attrs, "material": int(m.colors is not None), "mode": 4,
                "indices": b.add(faces.astype(np.uint32).ravel(), _UINT, "SCALAR",
                                 _ELEMENT_ARRAY_BUFFER, True)}
        gl_mesh: dict = {"name": m.name, "primitives": [prim]}
        if frames is not None and len(frames) > 1:
            k = len(frames)
            base32 = base.astype(np.float32)
            prim["targets"] = [
                {"POSITION": b.add(frames[i].astype(np.float32) - base32, _FLOAT, "VEC3",
                                   _ARRAY_BUFFER, True)}
                for i in range(1, k)
            ]
            gl_mesh["weights"] = [0.0] * (k - 1)
            gl_mesh["extras"] = {"targetNames": [f"frame_{i:04d}" for i in range(1, k)]}
            times = (np.arange(k) / 24.0 if m.frame_times is None
                     else np.asarray(m.frame_times, dtype=np.float64).ravel())
            if times.shape != (k,) or not (np.diff(times) > 0).all():
                raise InvalidOptionError(f"glb mesh {m.name!r}: frame_times must be {k} "
                                         "strictly increasing seconds")
            weights = np.zeros((k, k - 1), dtype=np.float32)
            weights[np.arange(1, k), np.arange(k - 1)] = 1.0  # frame i -> target i-1 only
            samplers.append({
                "input": b.add(times.astype(np.float32), _FLOAT, "SCALAR", minmax=True),
                "output": b.add(weights.ravel(), _FLOAT, "SCALAR"),
                "interpolation": interpolation,
            })
            channels.append({"sampler": len(samplers) - 1,
                             "target": {"node": mi, "path": "weights"}})
        gl_meshes.append(gl_mesh)
        nodes.append({"name": m.name, "mesh": mi})
    doc: dict = {
        "asset": {"version": "2.0", "generator": "redress"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": gl_meshes,
        "materials": [_material("grey", 0.8), _material("vertex_colors", 1.0)],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": len(b.blob) + (-len(b.blob) % 4)}],
    }
    if channels:
        doc["animations"] = [{"name": "redress", "samplers": samplers, "channels": channels}]
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    binary = bytes(b.blob) + b"\0" * (-len(b.blob) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with atomic_write(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, total))
        f.write(struct.pack("<I4s", len(js), b"JSON") + js)
        f.write(struct.pack("<I4s", len(binary), b"BIN\0") + binary)
