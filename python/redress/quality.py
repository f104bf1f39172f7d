"""Quality figures and fit maps of a dressed garment, computed with the native core.

:func:`figures` scores a :class:`~redress.api.DressResult`; :func:`figures_for_vertices`
scores any posed garment (e.g. another tool's output) the same way; :func:`fit_maps` gives
the per-vertex maps of :mod:`redress.report`. The numpy oracle of the same figures is
:func:`redress.reference.metrics.quality_figures`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core
from .errors import MeshMismatchError, from_core
from .io.mesh import MeshData
from .io.polygons import polygon_edges
from .report.curvature import cusp_share
from .report.strain import edges as unique_edges

if TYPE_CHECKING:
    from .api import Binding, DressResult
    from .report.fit_report import FitMaps

__all__ = ["DEFAULT_CLEARANCE", "figures", "figures_for_vertices", "fit_maps", "signed_distance"]

#: Clearance (metres) used when the binding's options do not give one.
DEFAULT_CLEARANCE = 0.002


def _core_call(fn, *args):
    try:
        return fn(*args)
    except _core.CoreError as exc:
        raise from_core(exc) from None


def signed_distance(
    body_vertices: np.ndarray, body_faces: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance of ``points`` ``(p, 3)`` to the closed body mesh.

    Returns ``(distance (p,) metres, negative inside; closest triangle (p,) int64; closest
    point (p, 3))``. Non-finite points get ``nan`` distance, triangle -1 and ``nan`` point.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(pts).all(axis=1)
    dist = np.full(len(pts), np.nan)
    tri = np.full(len(pts), -1, dtype=np.int64)
    closest = np.full((len(pts), 3), np.nan)
    if ok.any():
        bv = np.ascontiguousarray(body_vertices, dtype=np.float64)
        bf = np.ascontiguousarray(body_faces, dtype=np.int64)
        d, t, c = _core_call(_core.signed_distance, bv, bf, np.ascontiguousarray(pts[ok]))
        dist[ok], tri[ok], closest[ok] = d, t, c
    return dist, tri, closest


def fit_maps(result: DressResult) -> FitMaps:
    """Per-vertex fit maps of a dressed result (curvature, strain, signed distance; with
    the garment's UVs, the strain along its pattern's threads).

    Stretch is measured against the garment as given (``binding.rest_vertices``); the cusp
    share against the repaired rest garment (``binding.bound_vertices``).
    """
    b = result.binding
    sd, _, _ = signed_distance(result.body_vertices, b.body_rest.faces, result.vertices)
    sd = sd * b.unit_scale  # metres, whatever the meshes' unit
    from .report.fit_report import fit_maps as _fit_maps

    g = getattr(b, "garment", None)
    uv = ((g.texcoords, g.face_texcoords) if g is not None and g.has_uv
          and len(g.face_texcoords) == len(b.connected_faces) else (None, None))
    sizes = _polygon_sizes(b)
    maps = _fit_maps(b.rest_vertices, result.vertices, b.connected_faces, sd, result.pinched,
                     texcoords=uv[0], face_texcoords=uv[1], polygon_sizes=sizes)
    maps.cusp_share = cusp_share(b.bound_vertices, result.vertices, b.connected_faces)
    return maps


def _reference(binding: Binding | MeshData) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray, float, float]:
    """(rest vertices, faces, edges, cusp reference, clearance, metres per unit) of a
    binding or rest garment."""
    if isinstance(binding, MeshData):
        v = np.asarray(binding.vertices, dtype=np.float64)
        sizes = binding.polygon_sizes
        e = (unique_edges(binding.faces) if sizes is None
             else polygon_edges(binding.faces, sizes, "garment"))
        return v, binding.faces, e, v, DEFAULT_CLEARANCE, 1.0
    clearance = float(binding.options.get("clearance", DEFAULT_CLEARANCE))
    return (binding.rest_vertices, binding.connected_faces, _garment_edges(binding),
            binding.bound_vertices, clearance, binding.unit_scale)


def _polygon_sizes(binding: Binding) -> np.ndarray | None:
    """The polygon sizes of a binding's garment whose fans are its ``connected_faces``
    (:attr:`redress.io.mesh.MeshData.polygon_sizes`), or ``None`` (triangles)."""
    g = getattr(binding, "garment", None)
    sizes = None if g is None else g.polygon_sizes
    if sizes is None or int((np.asarray(sizes) - 2).sum()) != len(binding.connected_faces):
        return None
    return sizes


def _garment_edges(binding: Binding) -> np.ndarray:
    """The garment's edges the figures measure: a polygon garment's sides (not the
    diagonals of the fans it is dressed as), else every triangle edge."""
    sizes = _polygon_sizes(binding)
    if sizes is None:
        return np.asarray(binding.edges)
    return polygon_edges(binding.connected_faces, sizes, "garment")


def figures_for_vertices(
    vertices: np.ndarray,
    binding: Binding | MeshData,
    body_vertices: np.ndarray,
    body_faces: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    pinched: np.ndarray | None = None,
    clearance: float | None = None,
    exact: bool = True,
    unit: str | float | None = None,
) -> dict[str, Any]:
    """Quality figures of a posed garment ``vertices`` ``(n, 3)`` on a posed body.

    Parameters
    ----------
    vertices : (n, 3) float64
        The dressed garment (any tool), in the garment's vertex order.
    binding : Binding or MeshData
        The binding it came from, or simply the rest garment (then the rest garment is
        also the cusp reference and the clearance is :data:`DEFAULT_CLEARANCE`).
    body_vertices : (nb, 3) float64
        The posed body.
    body_faces : (mb, 3) int64
    mask : (nb,) bool, optional
        Body self-contact vertices. A garment vertex is in the zone when its closest body
        triangle touches a masked vertex; an edge when either end is.
    pinched : (n,) bool, optional
        Vertices left out of the clearance error (default: none).
    clearance : float, optional
        Target clearance in metres (default: the binding's, else 2 mm).
    exact : bool
        ``True``: inside = generalized winding number > 0.5 (robust, slower); ``False``:
        inside = negative signed distance (pseudo-normal sign).
    unit : str or float, optional
        Length unit of the meshes (as :func:`redress.bind`; default: the binding's, metres
        for a rest garment); distances are reported in metres / millimetres regardless.

    Returns
    -------
    dict
        ``inside`` (outside the zone), ``inside_total``, ``in_zone``, ``pinched``,
        ``crossing_edges`` (outside the zone), ``crossing_edge_share`` (over all unique
        edges), ``stretch_p99``, ``stretch_max`` (``max(l / l0 - 1, 0)`` per edge),
        ``clearance_error_mm`` (mean over non-pinched vertices of
        ``max(clearance - distance, 0)``), ``min_distance_mm``, ``cusp_share``, ``nan``,
        ``n_vertices``, ``n_edges``; for a garment with UVs also ``thread_u_p99``,
        ``thread_v_p99`` (99th percentiles over triangles of ``max(s, 0)``, the stretch of
        a thread along the pattern's u / v axis) and ``thread_shear_p99_deg`` (of the
        shear's magnitude; :func:`redress.report.fabric_strain.fabric_strain`).
    """
    rest, faces, edges, cusp_ref, clr, scale = _reference(binding)
    clr = clr if clearance is None else float(clearance)
    if unit is not None:
        from .api import unit_scale

        scale = unit_scale(unit)
    g = np.asarray(vertices, dtype=np.float64)
    if g.shape != rest.shape:
        raise MeshMismatchError(f"garment has shape {g.shape}, the rest garment {rest.shape}")
    bv = np.ascontiguousarray(body_vertices, dtype=np.float64)
    bf = np.ascontiguousarray(body_faces, dtype=np.int64)
    from .api import outward_faces

    bf = outward_faces(bv, bf, "posed body", stacklevel=2)
    pin = np.zeros(len(g), bool) if pinched is None else np.asarray(pinched, bool).ravel()
    if pin.shape != (len(g),):
        raise MeshMismatchError(f"pinched has shape {pin.shape}, need ({len(g)},)")
    finite = np.isfinite(g).all(axis=1)
    dist, tri, _ = signed_distance(bv, bf, g)
    dist = dist * scale  # metres
    zone = np.zeros(len(g), dtype=bool)
    if mask is not None:
        m = np.asarray(mask, dtype=bool).ravel()
        if m.shape != (len(bv),):
            raise MeshMismatchError(f"self-contact mask has shape {m.shape}, need ({len(bv)},)")
        zone[finite] = m[bf[tri[finite]]].any(axis=1)
    inside = np.zeros(len(g), dtype=bool)
    if finite.any():
        if exact:
            w = _core_call(_core.winding_number, bv, bf, np.ascontiguousarray(g[finite]))
            inside[finite] = np.asarray(w) > 0.5
        else:
            inside[finite] = dist[finite] < 0
    a, b = g[edges[:, 0]], g[edges[:, 1]]
    ok_e = finite[edges[:, 0]] & finite[edges[:, 1]]
    cross = np.zeros(len(edges), dtype=bool)
    if ok_e.any():
        cross[ok_e] = _core_call(_core.segments_cross, bv, bf, np.ascontiguousarray(a[ok_e]),
                                 np.ascontiguousarray(b[ok_e]))
    cross &= ~zone[edges[:, 0]] & ~zone[edges[:, 1]]
    l0 = np.linalg.norm(rest[edges[:, 1]] - rest[edges[:, 0]], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        stretch = np.maximum(np.linalg.norm(b - a, axis=1) / l0 - 1.0, 0.0)
    ok_s = np.isfinite(stretch)
    keep = ~pin & finite
    err = np.maximum(clr - dist[keep], 0.0)
    with np.errstate(invalid="ignore"):
        cusp = cusp_share(cusp_ref, np.where(finite[:, None], g, cusp_ref), faces)
    return {
        "inside": int((inside & ~zone).sum()),
        "inside_total": int(inside.sum()),
        "in_zone": int(zone.sum()),
        "pinched": int(pin.sum()),
        "crossing_edges": int(cross.sum()),
        "crossing_edge_share": float(cross.sum() / max(len(edges), 1)),
        "stretch_p99": float(np.percentile(stretch[ok_s], 99)) if ok_s.any() else float("nan"),
        "stretch_max": float(stretch[ok_s].max()) if ok_s.any() else float("nan"),
        "clearance_error_mm": float(1000.0 * err.mean()) if err.size else 0.0,
        "min_distance_mm": float(1000.0 * np.nanmin(dist)) if finite.any() else float("nan"),
        "cusp_share": float(cusp),
        "nan": int((~finite).sum()),
        "n_vertices": int(len(g)),
        "n_edges": int(len(edges)),
        **_thread_figures(binding, rest, g, faces),
    }


def _thread_figures(binding: Binding | MeshData, rest: np.ndarray, g: np.ndarray,
                    faces: np.ndarray) -> dict[str, float]:
    """``thread_u_p99``, ``thread_v_p99``, ``thread_shear_p99_deg`` of a garment with UVs
    (see :func:`figures_for_vertices`); nothing without UVs."""
    mesh = binding if isinstance(binding, MeshData) else getattr(binding, "garment", None)
    if mesh is None or not mesh.has_uv or len(mesh.face_texcoords) != len(faces):
        return {}
    from .report.fabric_strain import fabric_strain

    su, sv, shear = fabric_strain(rest, g, faces, mesh.texcoords, mesh.face_texcoords)
    ok = np.isfinite(su) & np.isfinite(sv) & np.isfinite(shear)
    if not ok.any():
        return {}
    return {"thread_u_p99": float(np.percentile(np.maximum(su[ok], 0.0), 99)),
            "thread_v_p99": float(np.percentile(np.maximum(sv[ok], 0.0), 99)),
            "thread_shear_p99_deg": float(np.percentile(np.abs(shear[ok]), 99))}


def figures(
    result: DressResult, selfcontact_mask: np.ndarray | None = None, exact: bool = True
) -> dict[str, Any]:
    """Quality figures of one dressed result (see :func:`figures_for_vertices`).

    ``selfcontact_mask`` ``(nb,)`` bool marks body self-contact vertices (e.g. the bundled
    ``<pose>_selfcontact.npy``); the result's own ``pinched`` vertices are left out of the
    clearance error.
    """
    b = result.binding
    return figures_for_vertices(
        result.vertices, b, result.body_vertices, b.body_rest.faces, selfcontact_mask,
        pinched=result.pinched, exact=exact,
    )
