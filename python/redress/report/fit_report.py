"""Fit maps of a dressed garment and the files of a fit report (npz, PNG, PLY, GLB, HTML).

Per garment/pose entry :func:`write_fit_report` writes, into ``out_dir``:

* ``<garment>__<pose>.npz``: the maps (:meth:`FitMaps.save_npz`);
* ``<garment>__<pose>_{curvature,strain,clearance}.png``: front/back/side renderings, and
  ``_{strain_u,strain_v,shear}.png`` (stretch along the pattern's threads, and the change of
  the angle between them) for a garment with UVs;
* ``<garment>__<pose>.ply``: binary PLY of the garment coloured by strain;
* ``<garment>__<pose>.glb``: garment coloured by strain + body grey (needs ``redress.io.glb``);

and one ``report.html`` with the summary table and all pictures.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from io import BytesIO
from pathlib import Path

import numpy as np
from tqdm import tqdm

from redress.errors import MeshMismatchError
from redress.io.polygons import polygon_edges
from redress.report._files import write_bytes_atomic
from redress.report._mesh import as_mesh
from redress.report.colormap import (
    BODY_GREY,
    ColorScale,
    clearance_scale,
    curvature_scale,
    mark_pinched,
    shear_scale,
    strain_scale,
)
from redress.report.curvature import curvature_deg, cusp_share
from redress.report.fabric_strain import fabric_strain, face_to_vertex
from redress.report.html import write_html
from redress.report.render import ViewRenderer, figure_png
from redress.report.strain import edge_stretch, edges, stretch_summary, vertex_stretch

__all__ = [
    "MAPS",
    "FitMaps",
    "ReportEntry",
    "compare_report",
    "fit_maps",
    "summary_row",
    "write_fit_report",
    "write_ply",
]

MAPS = ("curvature", "strain", "clearance")
#: Maps added for a garment with UVs (:mod:`redress.report.fabric_strain`).
FABRIC_MAPS = ("strain_u", "strain_v", "shear")


@dataclass
class FitMaps:
    """Per-vertex fit maps of one posed garment.

    Attributes
    ----------
    vertices : (n, 3) float64, posed garment, metres.
    faces : (m, 3) int64.
    curvature_deg : (n,) float64, :func:`~redress.report.curvature.curvature_deg`.
    stretch : (n,) float64, signed vertex stretch (``l / l0 - 1`` of the incident edge of
        largest magnitude, :func:`~redress.report.strain.vertex_stretch`).
    edge_stretch : (e,) float64, signed ``l / l0 - 1`` per edge of ``edges``.
    edges : (e, 2) int64, unique sorted edges.
    signed_distance : (n,) float64, metres to the posed body surface, negative inside.
    pinched : (n,) bool, vertices the core reports as pinched between body parts.
    cusp_share : float, fraction of interior edges whose dihedral angle grew > 45 deg.
    strain_u, strain_v : (n,) float64 or None, signed stretch of a thread along the
        pattern's ``u`` / ``v`` axis (weft / warp with the grain along ``v``), the rest-area
        weighted mean over the vertex's triangles (:func:`~redress.report.fabric_strain.
        fabric_strain`); NaN where no triangle has usable UVs; ``None`` without UVs.
    shear_deg : (n,) float64 or None, change of the angle between those threads, degrees.
    """

    vertices: np.ndarray
    faces: np.ndarray
    curvature_deg: np.ndarray
    stretch: np.ndarray
    edge_stretch: np.ndarray
    edges: np.ndarray
    signed_distance: np.ndarray
    pinched: np.ndarray
    cusp_share: float = 0.0
    strain_u: np.ndarray | None = None
    strain_v: np.ndarray | None = None
    shear_deg: np.ndarray | None = None

    @property
    def map_names(self) -> tuple[str, ...]:
        """The maps a report pictures: :data:`MAPS`, and :data:`FABRIC_MAPS` with UVs."""
        return MAPS + (FABRIC_MAPS if self.strain_u is not None else ())

    def save_npz(self, path: str | os.PathLike) -> Path:
        """Save all maps to a compressed ``.npz`` (atomically); keys are the field names."""
        buf = BytesIO()
        np.savez_compressed(
            buf,
            **{k: getattr(self, k) for k in (
                "vertices", "faces", "curvature_deg", "stretch", "edge_stretch", "edges",
                "signed_distance", "pinched",
            )},
            **{k: getattr(self, k) for k in ("strain_u", "strain_v", "shear_deg")
               if getattr(self, k) is not None},
            cusp_share=np.float64(self.cusp_share),
        )
        return write_bytes_atomic(path, buf.getvalue())


def fit_maps(
    rest_garment_vertices: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    signed_distance: np.ndarray,
    pinched: np.ndarray,
    cusp_threshold_deg: float = 45.0,
    texcoords: np.ndarray | None = None,
    face_texcoords: np.ndarray | None = None,
    polygon_sizes: np.ndarray | None = None,
) -> FitMaps:
    """Compute the fit maps of a posed garment.

    Parameters
    ----------
    rest_garment_vertices, vertices : (n, 3) float64
        The garment at rest and dressed on the posed body, metres.
    faces : (m, 3) int
    signed_distance : (n,) float64
        Metres from each posed garment vertex to the posed body, negative inside
        (the caller computes it with the core).
    pinched : (n,) bool
    cusp_threshold_deg : float
        Dihedral growth counted by :func:`~redress.report.curvature.cusp_share`.
    texcoords, face_texcoords : (k, 2) float64, (m, 3) int, optional
        The garment's UVs: with them, the strain along the pattern's threads
        (:attr:`FitMaps.strain_u`, :attr:`FitMaps.strain_v`, :attr:`FitMaps.shear_deg`).
    polygon_sizes : (p,) int, optional
        The faces are the fans of polygons of these sizes
        (:attr:`redress.io.mesh.MeshData.polygon_sizes`): the edges measured are the
        polygons' sides, not the fans' diagonals.
    """
    rest, f = as_mesh(rest_garment_vertices, faces)
    v, _ = as_mesh(vertices, f)
    n = len(v)
    sd = np.asarray(signed_distance, dtype=np.float64).ravel()
    pin = np.asarray(pinched, dtype=bool).ravel()
    for name, arr in (("rest vertices", rest), ("signed_distance", sd), ("pinched", pin)):
        if len(arr) != n:
            raise MeshMismatchError(f"{name} has {len(arr)} rows for {n} garment vertices")
    e = edges(f) if polygon_sizes is None else polygon_edges(f, polygon_sizes, "garment")
    es = edge_stretch(rest, v, e)
    maps = FitMaps(
        vertices=v, faces=f, curvature_deg=curvature_deg(v, f),
        stretch=vertex_stretch(es, e, n), edge_stretch=es, edges=e,
        signed_distance=sd, pinched=pin, cusp_share=cusp_share(rest, v, f, cusp_threshold_deg),
    )
    if texcoords is not None and face_texcoords is not None:
        su, sv, shear = fabric_strain(rest, v, f, texcoords, face_texcoords)
        area = 0.5 * np.linalg.norm(np.cross(rest[f[:, 1]] - rest[f[:, 0]],
                                             rest[f[:, 2]] - rest[f[:, 0]]), axis=1)
        maps.strain_u, maps.strain_v, maps.shear_deg = (
            face_to_vertex(x, f, n, area) for x in (su, sv, shear))
    return maps


@dataclass
class ReportEntry:
    """One garment dressed on one pose.

    ``figures`` holds the quality figures of the run under the keys of
    :data:`redress.report.html.COLUMNS` (e.g. ``inside_count``, ``clearance_error_mm``,
    ``timings_ms``); given values override the ones derived from ``maps``.
    """

    garment: str
    pose: str
    maps: FitMaps
    body_vertices: np.ndarray
    body_faces: np.ndarray
    figures: dict = field(default_factory=dict)


def summary_row(garment: str, pose: str, maps: FitMaps, figures: Mapping | None = None) -> dict:
    """Summary-table row: values derived from ``maps``, overridden by ``figures``.

    Derived: inside count (signed distance < 0), pinched count, stretch p99/max of the
    positive edge stretch (%), cusp measure (%); with UVs, the p99 over vertices of the
    positive u and v thread stretch (%) and of the thread shear's magnitude (deg).
    Clearance error and timings come only from ``figures``.
    """
    s = stretch_summary(maps.edge_stretch)
    row = {
        "garment": garment, "pose": pose,
        "inside_count": int((maps.signed_distance < 0).sum()),
        "pinched_count": int(maps.pinched.sum()),
        "stretch_p99_pct": 100 * s["p99"], "stretch_max_pct": 100 * s["max"],
        "cusp_pct": 100 * maps.cusp_share,
    }
    for key, values in (("strain_u_p99_pct", maps.strain_u), ("strain_v_p99_pct", maps.strain_v)):
        finite = values[np.isfinite(values)] if values is not None else np.empty(0)
        if finite.size:
            row[key] = 100 * float(np.percentile(np.maximum(finite, 0.0), 99))
    if maps.shear_deg is not None and np.isfinite(maps.shear_deg).any():
        row["shear_p99_deg"] = float(np.nanpercentile(np.abs(maps.shear_deg), 99))
    row.update(figures or {})
    return row


def _scales(max_ratio: float) -> dict[str, ColorScale]:
    strain = strain_scale(max_ratio)
    thread = replace(strain, label="thread length / rest length (%)")
    return {"curvature": curvature_scale(), "strain": strain, "clearance": clearance_scale(),
            "strain_u": thread, "strain_v": thread, "shear": shear_scale()}


def _map_colors(maps: FitMaps, scales: Mapping[str, ColorScale]) -> dict[str, np.ndarray]:
    colors = {
        "curvature": scales["curvature"].colors(maps.curvature_deg),
        "strain": mark_pinched(scales["strain"].colors(100 * (1 + maps.stretch)), maps.pinched),
        "clearance": mark_pinched(
            scales["clearance"].colors(1000 * maps.signed_distance), maps.pinched
        ),
    }
    for name in ("strain_u", "strain_v"):
        values = getattr(maps, name)
        if values is not None:
            colors[name] = mark_pinched(scales[name].colors(100 * (1 + values)), maps.pinched)
    if maps.shear_deg is not None:
        colors["shear"] = mark_pinched(scales["shear"].colors(np.abs(maps.shear_deg)),
                                       maps.pinched)
    return colors


def _legend(max_ratio: float) -> dict[str, str]:
    return {
        "curvature": "Largest angle between the normals of two triangles sharing a vertex; "
        "0-90 deg (clipped above).",
        "strain": f"Per vertex: l/l0 of the incident edge with the largest |l/l0 - 1|; bands of "
        f"5 % from 100 % to {100 * max_ratio:.0f} %; compression shows as the first band. "
        "Magenta: pinched vertices.",
        "clearance": "Signed distance of garment vertices to the posed body, -10..+30 mm; red "
        "= inside the body. Magenta: pinched vertices.",
        **{name: f"Stretch of a thread along the pattern's {axis} axis ({thread} with the "
           f"grain along v), l/l0, mean over the vertex's triangles; bands of 5 % from 100 % "
           f"to {100 * max_ratio:.0f} %; grey: no usable UVs. Magenta: pinched vertices."
           for name, axis, thread in (("strain_u", "u", "weft"), ("strain_v", "v", "warp"))},
        "shear": "How far the angle between the pattern's u and v threads moved from its rest "
        "value (bias stretch), degrees, mean over the vertex's triangles; 0-30 deg (clipped "
        "above); grey: no usable UVs. Magenta: pinched vertices.",
    }


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name) or "_"


def write_ply(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray,
              colors: np.ndarray) -> Path:
    """Binary little-endian PLY with float32 positions and RGBA uint8 vertex colours.

    ``colors`` is ``(n, 3)`` or ``(n, 4)`` uint8; written atomically.
    """
    v, f = as_mesh(vertices, faces)
    c = np.asarray(colors, dtype=np.uint8)
    if c.shape[0] != len(v) or c.shape[1] not in (3, 4):
        raise MeshMismatchError(f"colors must have shape ({len(v)}, 3 or 4), got {c.shape}")
    vert = np.empty(len(v), dtype=[("xyz", "<f4", 3), ("rgba", "u1", 4)])
    vert["xyz"] = v
    vert["rgba"][:, :3] = c[:, :3]
    vert["rgba"][:, 3] = c[:, 3] if c.shape[1] == 4 else 255
    face = np.empty(len(f), dtype=[("n", "u1"), ("idx", "<i4", 3)])
    face["n"], face["idx"] = 3, f
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment redress fit report\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    return write_bytes_atomic(path, header.encode("ascii") + vert.tobytes() + face.tobytes())


def _write_glb(path: Path, name: str, maps: FitMaps, colors: np.ndarray,
               body_vertices: np.ndarray, body_faces: np.ndarray) -> Path | None:
    try:
        from redress.io.glb import GlbMesh, write_glb
    except ImportError:
        warnings.warn("redress.io.glb is not available: GLB not written", stacklevel=3)
        return None
    alpha = np.full((len(colors), 1), 255, np.uint8)
    grey = np.tile(np.r_[BODY_GREY, 255].astype(np.uint8), (len(body_vertices), 1))
    write_glb(path, [
        GlbMesh("body", np.asarray(body_vertices, float), np.asarray(body_faces, np.int64), grey),
        GlbMesh(name, maps.vertices, maps.faces, np.hstack([colors, alpha])),
    ])
    return path


def write_fit_report(
    out_dir: str | os.PathLike,
    entries: Sequence[ReportEntry],
    *,
    max_ratio: float = 1.2,
    views: Sequence[str] = ("front", "back", "side"),
    size: tuple[int, int] = (512, 768),
    title: str = "redress fit report",
    notes: str = "",
) -> Path:
    """Write the per-entry files and ``report.html`` into ``out_dir``; return the HTML path.

    ``max_ratio`` is the top of the strain scale (``l / l0``, 1.2 = 120 %). A progress
    bar shows when there are more than 3 entries.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scales, legend = _scales(max_ratio), _legend(max_ratio)
    rows, images = [], []
    for entry in tqdm(entries, desc="fit report", unit="entry", disable=len(entries) <= 3):
        stem = f"{_safe(entry.garment)}__{_safe(entry.pose)}"
        maps = entry.maps
        entry.maps.save_npz(out / f"{stem}.npz")
        colors = _map_colors(maps, scales)
        renderer = ViewRenderer(entry.body_vertices, entry.body_faces, maps.vertices,
                                maps.faces, views, size)
        for name in maps.map_names:
            png = f"{stem}_{name}.png"
            caption = f"{entry.garment} / {entry.pose}: {name}"
            figure_png(out / png, renderer.images(colors[name]), caption, scales[name],
                       legend[name], captions=list(views))
            images.append((caption, png))
        write_ply(out / f"{stem}.ply", maps.vertices, maps.faces, colors["strain"])
        _write_glb(out / f"{stem}.glb", entry.garment, maps, colors["strain"],
                   entry.body_vertices, entry.body_faces)
        rows.append(summary_row(entry.garment, entry.pose, maps, entry.figures))
    return write_html(out / "report.html", title, rows, images, notes)


def compare_report(
    out_dir: str | os.PathLike,
    pose_body: tuple[np.ndarray, np.ndarray],
    rest_garment: tuple[np.ndarray, np.ndarray],
    results: Mapping[str, np.ndarray],
    signed_distances: Mapping[str, np.ndarray],
    *,
    pinched: Mapping[str, np.ndarray] | None = None,
    figures: Mapping[str, Mapping] | None = None,
    garment: str = "garment",
    pose: str = "pose",
    max_ratio: float = 1.2,
    views: Sequence[str] = ("front", "back", "side"),
    size: tuple[int, int] = (512, 768),
    title: str | None = None,
    notes: str = "",
    uv: tuple[np.ndarray, np.ndarray] | None = None,
    polygon_sizes: np.ndarray | None = None,
) -> Path:
    """Side-by-side report of several results (e.g. redress vs another tool) for one pose.

    Parameters
    ----------
    pose_body : (vertices (nb, 3), faces (mb, 3)) of the posed body.
    rest_garment : (vertices (n, 3), faces (m, 3)) of the garment at rest.
    results : label -> posed garment vertices (n, 3), same topology as ``rest_garment``.
    signed_distances : label -> (n,) metres to the posed body, negative inside.
    pinched : label -> (n,) bool (default: none pinched).
    figures : label -> quality figures for the summary row (see :class:`ReportEntry`).
    uv : (texcoords (k, 2), face_texcoords (m, 3)) of the garment, optional: with them the
        maps of the strain along the pattern's threads too.
    polygon_sizes : (p,) int of a polygon garment, optional (see :func:`fit_maps`).

    Writes ``<garment>__<pose>__<label>.npz`` per result, one
    ``compare__<garment>__<pose>_<map>.png`` per map holding every result's views side by
    side (same scales), and ``report.html``; returns the HTML path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    body_v, body_f = pose_body
    rest_v, faces = rest_garment
    scales, legend = _scales(max_ratio), _legend(max_ratio)
    stem = f"{_safe(garment)}__{_safe(pose)}"
    names = MAPS + (FABRIC_MAPS if uv is not None else ())
    rows, pictures = [], {name: [] for name in names}
    captions: list[str] = []
    for label, verts in results.items():
        if label not in signed_distances:
            raise MeshMismatchError(f"no signed distances given for result {label!r}")
        pin = (pinched or {}).get(label, np.zeros(len(verts), bool))
        texcoords, face_texcoords = uv if uv is not None else (None, None)
        maps = fit_maps(rest_v, verts, faces, signed_distances[label], pin,
                        texcoords=texcoords, face_texcoords=face_texcoords,
                        polygon_sizes=polygon_sizes)
        maps.save_npz(out / f"{stem}__{_safe(label)}.npz")
        colors = _map_colors(maps, scales)
        renderer = ViewRenderer(body_v, body_f, maps.vertices, maps.faces, views, size)
        for name in names:
            pictures[name].extend(renderer.images(colors[name]))
        captions.extend(f"{label}: {view}" for view in views)
        rows.append(summary_row(garment, f"{pose} [{label}]", maps, (figures or {}).get(label)))
    images = []
    for name in names:
        png = f"compare__{stem}_{name}.png"
        caption = f"{garment} / {pose}: {name} ({' vs '.join(results)})"
        figure_png(out / png, pictures[name], caption, scales[name], legend[name], captions)
        images.append((caption, png))
    return write_html(out / "report.html", title or f"{garment} / {pose}: comparison", rows,
                      images, notes)
