"""What a mesh or animation file holds, as redress reads it (``redress inspect``).

Before a dress: which mesh of an avatar redress takes, how many frames an animation gives
and at what rate, which animations a glTF file has, whether a mesh is closed and wound
outward, and how tall it is in metres for a few units (a centimetre export read as metres
is a body 170 m tall).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MeshFormatError

__all__ = ["inspect_file"]


def _mesh_facts(path: Path) -> dict[str, Any]:
    from .api import DEFAULT_PROXY_ABOVE, UNITS, _open_edge_count, signed_volume
    from .io.mesh import read_mesh
    from .layers import connected_pieces

    m = read_mesh(path)
    size = np.ptp(m.vertices, axis=0)
    open_edges = _open_edge_count(m.faces)
    facts: dict[str, Any] = {
        "vertices": int(len(m.vertices)), "triangles": int(len(m.faces)),
        "uvs": bool(m.has_uv), "pieces": int(connected_pieces(m.faces, len(m.vertices)).max() + 1),
        "open_edges": open_edges, "size": [float(x) for x in size],
        "height_if": {u: float(size.max() * UNITS[u]) for u in ("m", "cm", "mm", "dm", "in")},
        # As a single garment (before seams are welded): dressed through a proxy by default.
        "proxy": bool(len(m.vertices) > DEFAULT_PROXY_ABOVE),
    }
    if m.has_uv:
        from .io.vertex_uv import per_vertex_uv

        # glTF stores one UV per vertex: a seam through a vertex is lost there.
        facts["uvs_per_vertex"] = per_vertex_uv(len(m.vertices), m.faces, m.texcoords,
                                                m.face_texcoords) is not None
    if m.polygon_sizes is not None:
        # Faces of more than three corners: dressed as their fans, written back as they are.
        sizes, counts = np.unique(m.polygon_sizes, return_counts=True)
        facts["polygons"] = {int(k): int(c) for k, c in zip(sizes, counts)}
    if open_edges == 0:
        vol = signed_volume(m.vertices, m.faces)
        facts["closed"] = True
        facts["wound"] = "outward" if vol > 0 else "inward (a mirrored export?)"
    else:
        facts["closed"] = False
    return facts


def _animation_facts(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    out: dict[str, Any] = {}
    if suffix in (".glb", ".gltf"):
        from .io.gltf_skin import SkinnedAnimation, _open, gltf_has_skin

        if not gltf_has_skin(path):
            return out
        g = _open(path)
        anims = []
        for k, a in enumerate(g.doc.get("animations", [])):
            s = SkinnedAnimation(path, animation=k)
            anims.append({"index": k, "name": a.get("name", ""), "frames": len(s),
                          "fps": s.fps, "seconds": float(s.times[-1] - s.times[0])})
        skinned = [{"name": nd.get("name", ""), "mesh": nd["mesh"]}
                   for nd in g.doc.get("nodes", []) if "mesh" in nd and "skin" in nd]
        out = {"skinned_meshes": skinned, "animations": anims}
    elif suffix in (".usd", ".usda", ".usdc", ".usdz"):
        from .io.frames import read_frames
        from .io.usd import _open_stage

        stage = _open_stage(path, skinned=False)  # names a missing usd-core
        from pxr import Usd, UsdGeom

        meshes = []
        for q in stage.Traverse():
            if q.IsA(UsdGeom.Mesh):
                attr = UsdGeom.Mesh(q).GetPointsAttr()
                pts = attr.Get(Usd.TimeCode.EarliestTime())
                meshes.append({"path": str(q.GetPath()), "points": 0 if pts is None else len(pts),
                               "time_samples": len(attr.GetTimeSamples())})
        seq = read_frames(path)
        out = {"meshes": meshes, "frames": len(seq), "vertices_per_frame": seq.n_vertices,
               "fps": seq.fps}
    elif suffix in (".npz", ".npy", ".pc2") or path.is_dir():
        from .io.frames import read_frames

        seq = read_frames(path)
        out = {"frames": len(seq), "vertices_per_frame": seq.n_vertices, "fps": seq.fps}
    return out


def inspect_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What ``path`` holds for redress: ``mesh`` facts (counts, UVs, pieces, open edges,
    closed and winding, size and the height it would have in a few units) where it reads as
    a mesh, ``animation`` facts (frames, rate; a glTF avatar's skinned meshes and
    animations) where it holds frames.

    Raises
    ------
    RedressError
        A file redress cannot read at all (named).
    """
    p = Path(path)
    if not p.exists():
        raise MeshFormatError(f"not found: {p}")
    info: dict[str, Any] = {"path": str(p)}
    errors = []
    if p.is_file():
        try:
            info["mesh"] = _mesh_facts(p)
        except MeshFormatError as exc:
            errors.append(exc)
    try:
        anim = _animation_facts(p)
        if anim:
            info["animation"] = anim
    except MeshFormatError as exc:
        errors.append(exc)
    if len(info) == 1:
        raise errors[0] if errors else MeshFormatError(f"{p}: neither a mesh nor frames")
    return info
