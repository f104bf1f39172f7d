"""The public dressing API: :func:`bind`, :class:`Binding`, :class:`DressResult`, :func:`dress`.

Frames and units: every position is in metres, in the body's own frame (the bundled
MakeHuman data is +Y up, facing +Z). Arrays of points are ``(n, 3) float64``; faces are
``(m, 3) int64``, 0-based.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np

from . import _core
from .errors import InvalidMeshError, InvalidOptionError, MeshMismatchError, from_core
from .io.mesh import MeshData, check_face_indices, check_same_triangles, read_mesh
from .weld import Weld

__all__ = [
    "MeshLike", "Binding", "DressResult", "UNITS", "bind", "dress", "as_mesh", "unit_scale",
    "signed_volume", "position_adjust", "drape",
]

MeshLike = Union[str, os.PathLike, MeshData, "trimesh.Trimesh", tuple]  # noqa: F821

_BIND_KEYS = {"anchor", "clearance", "repair", "repair_iterations", "threshold", "relax_iterations",
              "proxy_above", "proxy_vertices", "unit"}
#: Garments with more vertices than this are dressed through a proxy (``proxy_above``).
DEFAULT_PROXY_ABOVE: int = _core.PROXY_ABOVE
#: Bind options that are also the binding's defaults for dressing.
_SHARED_KEYS = {"clearance", "threshold", "relax_iterations"}


def as_mesh(mesh: Any, what: str = "mesh") -> MeshData:
    """Turn a path, a :class:`MeshData`, a ``trimesh.Trimesh`` or ``(vertices, faces)``
    into a :class:`MeshData` with ``vertices (n, 3) float64`` and ``faces (m, 3) int64``."""
    if isinstance(mesh, MeshData):
        data = mesh
    elif isinstance(mesh, (str, os.PathLike)):
        data = read_mesh(mesh)
    elif hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        data = MeshData(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    elif isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        data = MeshData(np.asarray(mesh[0]), np.asarray(mesh[1]))
    else:
        raise InvalidMeshError(
            f"{what} must be a path, a trimesh.Trimesh, a MeshData or (vertices, faces)"
        )
    v = np.ascontiguousarray(data.vertices, dtype=np.float64)
    f = np.asarray(data.faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidMeshError(f"{what} vertices must have shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InvalidMeshError(f"{what} faces must have shape (m, 3), got {f.shape}")
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise InvalidMeshError(f"{what} faces must be integers, got {f.dtype}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    # Before any use: the body's winding and the weld index vertices by these faces.
    check_face_indices(len(v), f, what)
    if data.vertices is v and data.faces is f:
        return data
    return MeshData(v, f, data.texcoords, data.face_texcoords, None, data.path,
                    data.polygon_sizes)


def _is_points(body: Any) -> bool:
    """Whether ``body`` is bare positions (an array, or a list that is not ``(v, f)``)."""
    return isinstance(body, np.ndarray) or (isinstance(body, (list, tuple)) and len(body) != 2)


def _points(body: Any, what: str) -> np.ndarray:
    if _is_points(body):
        v = np.ascontiguousarray(body, dtype=np.float64)
    else:
        v = as_mesh(body, what).vertices
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidMeshError(f"{what} must have shape (n, 3), got {v.shape}")
    return v


def posed_points(body_posed: Any, body_rest: MeshData, what: str = "posed body") -> np.ndarray:
    """The positions ``(nb, 3)`` of a posed body given as a path, mesh or array, checked
    against ``body_rest``: the same vertex count and, when the pose comes as a mesh, the
    same triangles (a mesh of the same size but another topology was dressed as garbage)."""
    if _is_points(body_posed):
        v, faces = _points(body_posed, what), None
    else:
        m = as_mesh(body_posed, what)
        v, faces = _points(m.vertices, what), m.faces
    nb = len(body_rest.vertices)
    if v.shape[0] != nb:
        raise MeshMismatchError(f"{what} has {v.shape[0]} vertices but the rest body has {nb}")
    if faces is not None:
        check_same_triangles(faces, body_rest.faces, what)
    return v


def check_handedness(vertices: np.ndarray, body_rest: MeshData, what: str = "posed body") -> None:
    """Refuse positions ``(nb, 3)`` of the rest body's triangles that are its mirror image
    (an axis flipped between left- and right-handed exports): the enclosed volume changes
    sign. The dressing paths have the core make this check as they dress; this asks the same
    core rule for the others (a report scores a result against the pose it is given)."""
    _call(_core.check_handedness, np.ascontiguousarray(body_rest.vertices, dtype=np.float64),
          np.ascontiguousarray(body_rest.faces, dtype=np.int64),
          np.ascontiguousarray(vertices, dtype=np.float64), what)


def _call(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except _core.CoreError as exc:
        raise from_core(exc) from None


#: Strain-relaxation iterations of a dress when neither the call nor the binding names them
#: (the core's default).
DRESS_RELAX_ITERATIONS = 25

#: Metres per unit of the length units :func:`bind` understands by name.
UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}

#: Stretch p99 of the repaired rest garment against the garment as given beyond which
#: :func:`bind` warns. Measured: the shared MakeHuman garments 0.013–0.037 alone, 0.052–0.139
#: as layers (``bench/LAYERS.md``); the bundled sportsuit shrunk to 0.9 of its size about its
#: centre, 0.54.
REPAIR_STRETCH_WARNING = 0.25

#: Rest bodies shorter or taller than this (metres) get a warning that the unit looks wrong.
PLAUSIBLE_HEIGHT_M = (0.3, 3.0)


def unit_scale(unit: str | float) -> float:
    """Metres per unit of ``unit``: a name of :data:`UNITS` or a positive number."""
    if isinstance(unit, str):
        if unit not in UNITS:
            raise InvalidOptionError(f"unit must be one of {sorted(UNITS)} or metres per unit, "
                                     f"got {unit!r}")
        return UNITS[unit]
    try:
        scale = float(unit)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"unit must be a name or a number, got {unit!r}") from None
    if not (np.isfinite(scale) and scale > 0):
        raise InvalidOptionError(f"unit must be positive metres per unit, got {unit!r}")
    return scale


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume enclosed by a closed mesh ``(n, 3)`` / ``(m, 3)``, in the vertices' unit
    cubed: positive when its triangles wind counter-clockwise seen from outside."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = (v[np.asarray(faces)[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def outward_faces(vertices: np.ndarray, faces: np.ndarray, what: str,
                  stacklevel: int = 2) -> np.ndarray:
    """``faces (m, 3)`` wound outward: flipped, with a warning naming ``what``, when the
    closed mesh they make with ``vertices (n, 3)`` has a negative signed volume (inside and
    outside follow the winding); the same array otherwise."""
    if not len(faces):
        return faces
    check_face_indices(len(vertices), np.asarray(faces), what)
    with np.errstate(all="ignore"):
        vol = signed_volume(vertices, faces)
    if not vol < 0:
        return faces  # (a NaN volume is from coordinates the core refuses by name)
    warnings.warn(f"the {what}'s triangles face inward (signed volume {vol:.4g}): using them "
                  "flipped", stacklevel=stacklevel + 1)
    return np.ascontiguousarray(np.asarray(faces)[:, ::-1])


def _outward(body: MeshData, what: str) -> MeshData:
    """``body`` with its triangles wound outward (see :func:`outward_faces`)."""
    faces = outward_faces(body.vertices, body.faces, what, stacklevel=4)
    if faces is body.faces:
        return body
    return MeshData(body.vertices, faces, body.texcoords,
                    None if body.face_texcoords is None else body.face_texcoords[:, ::-1].copy(),
                    body.normals, body.path)


def _check_height(body: MeshData, scale: float, unit: str | float) -> None:
    """Warn when the rest body's height in metres suggests another unit."""
    if not len(body.vertices):
        return
    height = float(np.ptp(body.vertices, axis=0).max()) * scale
    lo, hi = PLAUSIBLE_HEIGHT_M
    if lo <= height <= hi or not 1e-9 <= height <= 1e6:
        return  # (a body of no size, or of an absurd one, is refused by the core's checks)
    raw = height / scale
    guess = min(UNITS, key=lambda name: abs(np.log(raw * UNITS[name] / 1.7)))
    fits = lo <= raw * UNITS[guess] <= hi
    hint = f"; the meshes look like {guess!r}: pass unit={guess!r}" if fits else ""
    warnings.warn(f"the rest body is {height:.3g} m tall with unit={unit!r}{hint} (lengths, "
                  "clearances and the drape's physics are in metres)", stacklevel=4)


@dataclass
class DressResult:
    """One dressed pose.

    Attributes
    ----------
    vertices : (n, 3) float64, metres
        The dressed garment, in the garment's own vertex order.
    faces : (m, 3) int64
        The garment's triangles.
    pinched : (n,) bool
        Vertices pinched where the posed body overlaps itself (kept outside the part
        they are bound to, counted apart in ``report``).
    timings_ms : dict[str, float]
        Milliseconds per stage (``refit``, ``conform``, ``position_adjust``, ``recovery``,
        ``drape``, ``relax``; through a proxy also ``wrap``, the transfer, with the proxy's
        stages and the garment's own recovery and relaxation added to theirs) and
        ``total``, measured in-process.
    report : dict
        Quality figures: ``inside`` (vertices inside the posed body, pinched excluded;
        over layers, inside the body or behind a layer), ``inside_body`` (the body alone),
        ``crossing_layer_edges`` (edges through a layer beneath; 0 without layers),
        ``pinched``, ``stretch_p99``, ``stretch_max``, ``adjust_residual`` and more.
    body_vertices : (nb, 3) float64
        The posed body the garment was dressed on.
    """

    vertices: np.ndarray
    faces: np.ndarray
    pinched: np.ndarray
    timings_ms: dict[str, float]
    report: dict[str, Any]
    body_vertices: np.ndarray
    conformed: np.ndarray = field(repr=False)
    velocities: np.ndarray = field(repr=False)
    binding: Binding = field(repr=False)

    def save(self, path: str | os.PathLike) -> None:
        """Write the dressed garment (OBJ and USD keep the garment's UVs and faces)."""
        from .io.mesh import write_mesh

        write_mesh(path, self.vertices, template=self.binding.garment,
                   meters_per_unit=self.binding.unit_scale)

    def maps(self):
        """Per-vertex fit maps (curvature, strain, signed distance): a ``FitMaps``."""
        from .quality import fit_maps

        return fit_maps(self)


def _reduced(weld: Weld | None, per_vertex: np.ndarray) -> np.ndarray:
    """``per_vertex (n, ...)`` at the merged vertices of ``weld`` (as is without one)."""
    return np.asarray(per_vertex) if weld is None else weld.reduce(per_vertex)


def _expanded(weld: Weld | None, per_merged: np.ndarray) -> np.ndarray:
    """Values at the merged vertices of ``weld`` spread to every copy (as is without one)."""
    return np.asarray(per_merged) if weld is None else weld.expand(per_merged)


def _open_edge_count(faces: np.ndarray) -> int:
    """Edges of ``faces (m, 3)`` used by exactly one triangle (0 for a closed mesh)."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    from .report._mesh import unique_pairs

    return int((unique_pairs(e)[2] == 1).sum())


class SequencePlan:
    """The options of each frame of a sequence and the warm start carried between frames.

    ``options`` are dress options plus the ``sequence_*`` ones (see
    :meth:`Binding.dress_sequence`); ``binding_options`` the binding's own (its default
    relaxation). ``first`` holds the first frame's options (a full dress), ``later`` the
    reduced budget of every later frame.
    """

    def __init__(self, options: dict[str, Any], binding_options: dict[str, Any]):
        first = dict(options)
        seq = {k: first.pop(k) for k in list(first) if k in _SEQUENCE_KEYS}
        _check_sequence_options(seq)
        later = dict(first)
        later["rounds"] = seq.get("sequence_rounds", 0)
        later["adjust_passes"] = seq.get("sequence_adjust_passes", 20)
        later["drape_steps"] = seq.get("sequence_drape_steps", 1)
        relax = seq.get("sequence_relax_iterations")
        if relax is None:
            full = first.get("relax_iterations",
                             binding_options.get("relax_iterations", DRESS_RELAX_ITERATIONS))
            relax = min(15, int(full))
        later["relax_iterations"] = relax
        later["inertia"] = float(seq.get("sequence_inertia", SEQUENCE_INERTIA))
        #: Options of the first frame.
        self.first = first
        #: Options of every later frame.
        self.later = later
        self.velocity_scale = float(seq.get("sequence_velocity_scale", 0.5))
        self.correction_scale = float(seq.get("sequence_correction_scale", 1.0))

    def warm(self, prev: DressResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The warm start of the frame after ``prev``: its correction carried over the
        conformed pose, its conformed positions and its scaled velocities."""
        carried = prev.conformed + self.correction_scale * (prev.vertices - prev.conformed)
        return carried, prev.conformed, self.velocity_scale * prev.velocities


def _check_sequence_options(seq: dict[str, Any]) -> None:
    """Refuse a bad ``sequence_*`` value before the first frame is dressed (the core would
    only see it at the second, after a frame had been handed out)."""
    for key, value in seq.items():
        if key in _SEQUENCE_COUNTS:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise InvalidOptionError(f"{key} must be a whole number >= 0, got {value!r}")
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise InvalidOptionError(f"{key} must be a number, got {value!r}") from None
        # Shares of a pull, of the last frame's velocities, of its correction: past the
        # whole of it they overshoot, and far past it the warm start overflows.
        if isinstance(value, bool) or not 0.0 <= x <= 1.0:
            raise InvalidOptionError(f"{key} must be in [0, 1], got {value!r}")


_SEQUENCE_COUNTS = frozenset({
    "sequence_rounds", "sequence_adjust_passes", "sequence_drape_steps",
    "sequence_relax_iterations",
})

#: Default ``sequence_inertia``: the pull of each warm frame's relaxation toward its warm
#: start. The relaxation's Anderson acceleration converges further toward that pull than
#: the Chebyshev iterations it replaced, for which 0.08 was chosen; measured with it
#: (``bench/sequence.py`` on the 8 shared sequences: worst-frame temporal p99, mean over
#: the sequences of the worst frame's stretch p99, frame × figure misses; then the 24
#: held-out transitions of ``bench/heldout.py``: mean of the per-sequence worst temporal
#: p99, the largest, mean last-frame stretch p99): 0.08 (Chebyshev) 3.77 mm, 0.1454, 103 |
#: 8.32, 14.17 mm, 0.2021; 0.08 (Anderson) 3.68 mm, 0.1470 | 8.18, 15.83 mm, 0.2114; 0.06
#: 3.77 mm, 0.1416, 90 | 8.65, 14.93 mm, 0.2106; 0.04 3.84 mm, 0.1377, 77 | 8.58, 13.79 mm,
#: 0.1968; 0.03 3.93 mm, 0.1366, 78 | 8.57, 14.15 mm, 0.1983; 0.02 4.00 mm, 0.1345, 68 |
#: 8.97, 18.48 mm, 0.1899. (The held-out figures move by chance between neighbouring
#: values: a fold that flips.) The outer layer of a layered sequence, relaxed by the
#: Chebyshev iterations, keeps 0.08 (:mod:`redress.layers`).
SEQUENCE_INERTIA = 0.04

_SEQUENCE_KEYS = frozenset({
    "sequence_rounds", "sequence_adjust_passes", "sequence_drape_steps",
    "sequence_relax_iterations", "sequence_velocity_scale", "sequence_correction_scale",
    "sequence_inertia",
})


class Binding:
    """A garment bound to a rest body: built once, dressed onto any pose of that body.

    Use :func:`bind` to make one.
    """

    def __init__(self, garment: MeshData, body_rest: MeshData, options: dict[str, Any],
                 layers: list[tuple[np.ndarray, np.ndarray]] | None = None,
                 start: np.ndarray | None = None):
        """``layers``: garments worn underneath at rest, inner to outer, as ``(vertices
        (n_k, 3), faces (m_k, 3))``; the garment is kept outside them and the body.
        ``start``: positions ``(n, 3)`` (the meshes' unit) the rest repair starts from
        instead of the garment's own (which stay the rest shape its stretch is measured
        against); a layer pressed under the one worn over it starts there."""
        unknown = set(options) - _BIND_KEYS
        if unknown:
            from .errors import InvalidOptionError

            raise InvalidOptionError(f"unknown bind option(s): {sorted(unknown)}")
        self.garment = garment
        # Inside and outside come from the body's winding: an inside-out body (a mirrored
        # export) put 1624 of female_sportsuit01's 1797 vertices inside it in fight02.
        body_rest = _outward(body_rest, "rest body")
        self.body_rest = body_rest
        self.options = dict(options)
        unit = self.options.get("unit", "m")
        #: Metres per unit of the meshes given and returned (``unit`` option; 1 for metres).
        self.unit_scale = unit_scale(unit)
        _check_height(body_rest, self.unit_scale, unit)
        # A body split at seams (or an STL soup) is dressed against its merged vertices.
        self._body_weld = Weld.of(body_rest.vertices, body_rest.faces)
        body_faces = body_rest.faces if self._body_weld is None else self._body_weld.faces
        open_edges = _open_edge_count(body_faces)
        if open_edges:
            warnings.warn(
                f"the rest body is not closed ({open_edges} edges with one triangle): "
                "inside/outside near its holes is unreliable", stacklevel=3,
            )
        k = self.unit_scale
        core_options = {key: v for key, v in options.items() if key != "unit"}
        # Coincident vertices (STL corners, glTF seams) are dressed as one: see redress.weld.
        self._weld = Weld.of(garment.vertices, garment.faces)
        self._layer_welds = [Weld.of(v, f) for v, f in (layers or [])]
        core_layers = None if layers is None else [
            (_reduced(w, np.asarray(v)) * k, f if w is None else w.faces)
            for (v, f), w in zip(layers, self._layer_welds)
        ]
        core_start = None
        if start is not None:
            core_start = np.asarray(start, dtype=np.float64)
            if core_start.shape != garment.vertices.shape:
                raise MeshMismatchError(
                    f"start positions have shape {core_start.shape}, the garment "
                    f"{garment.vertices.shape}"
                )
            core_start = np.ascontiguousarray(_reduced(self._weld, core_start) * k)
        self._core = _call(
            _core.Binding, _reduced(self._weld, garment.vertices) * k,
            garment.faces if self._weld is None else self._weld.faces,
            _reduced(self._body_weld, body_rest.vertices) * k, body_faces, core_options,
            core_layers, core_start,
        )
        self._warn_if_repair_stretched()

    def _warn_if_repair_stretched(self) -> None:
        """Warn when the rest repair had to stretch the garment far to get it outside the
        rest body (:data:`REPAIR_STRETCH_WARNING`): every pose inherits that stretch.

        The stretch of :func:`redress.report.strain.edge_stretch`, written out here so that
        binding does not import the report package (and matplotlib with it).
        """
        e, rest, bound = self.edges, self.rest_vertices, self.bound_vertices
        if len(e) == 0:
            return
        l0 = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
        l1 = np.linalg.norm(bound[e[:, 0]] - bound[e[:, 1]], axis=1)
        p99 = float(np.percentile(np.maximum(l1 / np.maximum(l0, 1e-300) - 1.0, 0.0), 99))
        if p99 > REPAIR_STRETCH_WARNING:
            warnings.warn(
                f"the rest repair stretched the garment by {100 * p99:.0f}% (stretch p99) to "
                "get it outside the rest body and any layer under it: it looks made for a "
                "smaller body (or a slimmer layer beneath), and every pose inherits that "
                "stretch", stacklevel=4,
            )

    @property
    def faces(self) -> np.ndarray:
        """Garment triangles ``(m, 3) int64``."""
        return self.garment.faces

    @property
    def rest_vertices(self) -> np.ndarray:
        """The garment as given ``(n, 3)``: the reference for rest lengths and stretch."""
        return self.garment.vertices

    @property
    def bound_vertices(self) -> np.ndarray:
        """The garment after the rest repair ``(n, 3)``, in the meshes' unit."""
        return _expanded(self._weld, self._core.bound_vertices) / self.unit_scale

    @property
    def edges(self) -> np.ndarray:
        """Unique garment edges ``(e, 2) int64``; where vertices coincide (see
        :attr:`connected_faces`) each edge is given once, between first copies."""
        e = self._core.edges
        return e if self._weld is None else self._weld.first[e]

    @property
    def connected_faces(self) -> np.ndarray:
        """The triangles ``(m, 3)`` with each vertex replaced by the first vertex at its
        position: :attr:`faces` with its seams closed (an STL's or glTF's split corners
        joined), the topology the garment is dressed with; :attr:`faces` itself when no
        two vertices coincide."""
        return self.faces if self._weld is None else self._weld.connected_faces()

    @property
    def repair_report(self) -> dict[str, Any]:
        """How much the rest repair moved the garment (counts; distances in metres)."""
        return dict(self._core.repair_report)

    @property
    def proxy_vertex_count(self) -> int:
        """Vertices of the proxy the garment is dressed through (0: dressed itself); see
        the ``proxy_above`` option of :func:`bind`."""
        return int(self._core.proxy_vertex_count)

    @property
    def proxy(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The proxy the garment is dressed through, or ``None``: the garment vertex of each
        proxy vertex ``(p,) int64`` and the proxy's triangles ``(q, 3) int64`` over those
        ``p`` vertices (``rest_vertices[ids]`` with these faces is the proxy as given)."""
        out = self._core.proxy
        if out is None:
            return None
        ids, faces = out
        return (ids if self._weld is None else self._weld.first[ids]), faces

    @property
    def anchors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The distance map: body triangle ``(n,)``, barycentric ``(n, 3)``, local offset
        ``(n, 3)`` (tangent, bitangent, normal; metres, whatever the meshes' unit)."""
        return tuple(_expanded(self._weld, a) for a in self._core.anchors)

    def _body(self, body_posed: Any) -> np.ndarray:
        return posed_points(body_posed, self.body_rest)

    def dress(self, body_posed: Any, **options: Any) -> DressResult:
        """Dress the garment onto ``body_posed`` (a path, mesh or ``(nb, 3)`` positions of
        the rest body's topology).

        Options: ``rotation`` ('frame' | 'normal'), ``clearance`` (m, default 0.002),
        ``threshold`` (stretch bound, default 0.01), ``compression`` (compression bound,
        default 0.3), ``adjust_passes``, ``omega``, ``rounds``, ``edge_recovery``,
        ``untangle_iterations``, ``drape_steps`` (default 5; 0 = off),
        ``relax_iterations`` (global strain relaxation after the drape, default 25; 0 =
        off; the binding's own value when it was bound with one), ``inertia`` (with a warm
        start only, as in :meth:`dress_sequence`: the relaxation's pull toward it, in
        [0, 1], default 0), ``stretch_cap`` (single garments: edges stretched beyond it
        are shortened at the end, within what keeps the garment out of the body; default
        0.2, 0 = off) and ``cap_passes`` (default 50), ``cusp_steps`` (single garments:
        steps smoothing the sharpest folds before the closing recovery, default 6; 0 = off),
        ``crossing_repair`` (with ``edge_recovery``: last, the edges still through the body
        or a layer beneath get local lifts kept only where they leave fewer crossings;
        default ``True``, about 4–5% of a dress), ``wrap_relax_iterations`` (a garment bound
        through a proxy, see :func:`bind`: strain relaxation of the wrapped garment itself
        before its recovery; default ``None``: 3 for a garment of at most 50,000 vertices,
        0 above, where its cost would take a 100k-vertex dress from about 110 ms to about
        280; the shared garments subdivided to 34–39k vertices: stretch p99 0.14–0.33
        without it, 0.09–0.29 with 3),
        every other option going to the proxy's dress, ``fabric``
        ('woven' | 'stretchy'), drape parameters (``dt``, ``density``,
        ``stretch_stiffness``, ``shear_stiffness``, ``bend_stiffness``, ``damping``,
        ``gravity``, ``friction``, ``cg_iterations``, ``cg_tolerance``, ``strain_passes``,
        ``compression_stiffness``), ``threads`` (0 = all cores). Unknown options raise
        :class:`~redress.errors.InvalidOptionError`.
        """
        return self._dress(self._body(body_posed), options, None)

    def dress_batch(self, poses: Iterable[Any] | np.ndarray, *, chunk: int | None = None,
                    **options: Any) -> Iterator[DressResult]:
        """Dress many poses, in parallel over the poses; yields one result per pose, in order.

        Each result is bit-identical to :meth:`dress` of that pose alone (every pose is
        dressed cold), but the cores each take a pose instead of sharing one: on 2 cores
        1.4–1.8× the throughput of a loop of :meth:`dress` on all cores, 1.6–2.2× of one on
        one core (the 4 shared garments × 53 poses each, ``bench/BATCH.md``; noisy machine).

        Parameters
        ----------
        poses
            A ``(k, nb, 3)`` array, or any iterable of posed bodies (paths, meshes or
            ``(nb, 3)`` positions of the rest body's topology), read lazily.
        chunk
            Poses dressed together (default: 4 per core); memory holds one chunk of
            inputs and results, whatever the number of poses.
        **options
            As :meth:`dress`; ``threads`` (0 = all cores) sets how many poses run at once.

        Raises
        ------
        MeshMismatchError, InvalidMeshError
            For a pose of the wrong vertex count or with non-finite positions, naming it
            (``pose <index>``); the poses of earlier chunks have been yielded by then.
        """
        if chunk is None:
            chunk = 4 * max(1, int(options.get("threads") or 0) or (os.cpu_count() or 1))
        if int(chunk) < 1:
            raise InvalidOptionError(f"chunk must be at least 1, got {chunk}")
        options = self._with_binding_defaults(options)
        batch: list[np.ndarray] = []
        start = 0
        for k, pose in enumerate(poses):
            try:
                batch.append(self._body(pose))
            except (MeshMismatchError, InvalidMeshError) as exc:
                raise type(exc)(f"pose {k}: {exc}") from None
            if len(batch) == int(chunk):
                yield from self._dress_chunk(batch, options, start)
                start, batch = start + len(batch), []
        if batch:
            yield from self._dress_chunk(batch, options, start)

    def _dress_chunk(self, bodies: list[np.ndarray], options: dict[str, Any],
                     start: int) -> Iterator[DressResult]:
        try:
            merged = [_reduced(self._body_weld, b) for b in bodies]
            outs = _call(self._core.dress_batch, np.stack(merged) * self.unit_scale, options)
        except (MeshMismatchError, InvalidMeshError) as exc:
            # the core counts poses from the chunk's first
            msg = re.sub(r"\bpose (\d+)", lambda m: f"pose {start + int(m.group(1))}", str(exc))
            raise type(exc)(msg) from None
        for body, out in zip(bodies, outs):
            yield self._result(body, out)

    def _with_binding_defaults(self, options: dict[str, Any]) -> dict[str, Any]:
        if "relax_iterations" in self.options and "relax_iterations" not in options:
            options = {**options, "relax_iterations": self.options["relax_iterations"]}
        return options

    def _result(self, body: np.ndarray, out: dict[str, Any]) -> DressResult:
        """A result in the meshes' unit from the core's output (metres)."""
        k = 1.0 / self.unit_scale
        w = self._weld
        return DressResult(
            vertices=_expanded(w, out["vertices"]) * k, faces=self.faces,
            pinched=_expanded(w, out["pinched"]),
            timings_ms=dict(out["timings_ms"]), report=dict(out["report"]),
            body_vertices=body, conformed=_expanded(w, out["conformed"]) * k,
            velocities=_expanded(w, out["velocities"]) * k, binding=self,
        )

    def _dress(self, body: np.ndarray, options: dict[str, Any], warm,
               layers: list[np.ndarray] | None = None) -> DressResult:
        options = self._with_binding_defaults(options)
        k = self.unit_scale
        if warm is not None:
            warm = tuple(_reduced(self._weld, np.asarray(a)) * k for a in warm)
        if layers is not None:
            # (a count unlike the binding's is left for the core to name)
            welds = self._layer_welds if len(layers) == len(self._layer_welds) else [None] * len(layers)
            layers = [_reduced(w, np.asarray(v)) * k for v, w in zip(layers, welds)]
        core_body = _reduced(self._body_weld, body) * k
        return self._result(body, _call(self._core.dress, core_body, options, warm, layers))

    def dress_sequence(
        self, frames: Iterable[np.ndarray] | np.ndarray, **options: Any
    ) -> Iterator[DressResult]:
        """Dress frame after frame, each warm-started from the previous result.

        ``frames`` is a ``(f, nb, 3)`` array or any iterable of ``(nb, 3)`` positions.
        After the first frame the iteration budget is reduced (``sequence_rounds``,
        ``sequence_adjust_passes``, ``sequence_drape_steps``, ``sequence_relax_iterations``
        override it; defaults no adjustment/recovery round before the drape (the closing
        recovery after it stays), 20 passes, 1 drape step, 15 relaxation iterations (none
        if the binding dresses without)), velocities carry over so the drape is
        continuous (``sequence_velocity_scale`` scales them, in [0, 1], default 0.5;
        ``sequence_correction_scale``, in [0, 1], scales the previous frame's correction carried over
        the conformed pose, default 1: the whole correction; at 0.9 a tenth of it had to be
        found again every frame, a slip of a tenth of the correction, which on held-out
        transitions to harder poses (``bench/HELDOUT.md``) is centimetres: there the
        worst frame's temporal p99 fell 14.9 → 10.4 mm and the last frame's stretch p99
        was lower in 12 of 12 cases, on the shared sequences the worst-frame stretch p99
        in 7 of 8 for 0.05–0.6 mm more temporal p99), and the relaxation of each later frame is pulled
        toward that warm start (``sequence_inertia``, in [0, 1], default
        :data:`SEQUENCE_INERTIA` = 0.04; 0 = off). Measured in ``bench/SEQUENCE.md`` on
        the 8 shared sequences, with the Chebyshev-accelerated relaxation of then (what
        its Anderson acceleration changed is under :data:`SEQUENCE_INERTIA`): without inertia
        the garment slipped up to 8 mm over a shoulder in one frame (worst frame of the
        temporal measure 5.85 mm on male_casualsuit03 × run01); inertia 0.08 with 15
        (accelerated) relaxation iterations keeps every sequence under 4.5 mm with warm
        frames 2.1–2.5× faster than cold ones; with the plain relaxation it took 0.15 and
        left the warm frames' stretch p99 up to ~0.07 above a cold dress of the same frame,
        now up to ~0.05 (the garment keeps to where the last frame put it). No round
        before the drape (it was 1): warm/cold 1.98–2.37× → 2.33–2.77× and the worst
        frame's temporal p99 4.42 → 3.26 mm (that round pushed vertices about frame by
        frame), for a worst-frame stretch p99 0.002–0.015 higher. The other side of the
        trade: ``sequence_inertia=0, sequence_relax_iterations=25`` brings the warm frames
        closer to cold dresses (frames beyond the ``bench/SEQUENCE.md`` tolerance of a cold
        dress on the 8 shared sequences: 91 → 34, warm/cold 2.06–2.53×) but lets the garment
        slip further on hard motions (held-out transitions of ``bench/HELDOUT.md``: worst
        frame 10.35 → 15.79 mm, mean of the per-sequence worst 8.12 → 9.73 mm). Yields one
        :class:`DressResult` per frame; memory does not grow with the length of the
        sequence.
        """
        plan = SequencePlan(options, self.options)
        prev: DressResult | None = None
        for k, frame in enumerate(frames):
            body = self._body(frame)
            if prev is None:
                prev = self._dress(body, plan.first, None)
            else:
                prev = self._dress(body, plan.later, plan.warm(prev))
            prev.report["frame"] = k
            yield prev


def bind(garment: MeshLike, body_rest: MeshLike, **options: Any) -> Binding:
    """Bind ``garment`` to ``body_rest`` (rest repair + distance map).

    Parameters
    ----------
    garment, body_rest
        A path, a ``trimesh.Trimesh``, a :class:`MeshData` or ``(vertices, faces)``.
    **options
        ``unit`` (the meshes' length unit: 'm' (default), 'dm', 'cm', 'mm', 'in', 'ft' or
        metres per unit; every mesh given to and returned by the binding is in it, while
        clearances, reported distances and the drape's physics stay in metres — a rest
        body that is not 0.3–3 m tall in that unit gets a warning naming the likely one),
        ``anchor`` ('surface' | 'vertex'), ``clearance`` (m, default 0.002), ``repair``
        (default True), ``repair_iterations``, ``threshold``, ``relax_iterations``
        (default 40: the strain relaxation the rest fit is settled with; given here, it is
        also the binding's default for :meth:`Binding.dress`, whose own default is 25),
        ``proxy_above`` (default 20000; 0 = never) and ``proxy_vertices`` (default 3000):
        a garment with more vertices than ``proxy_above`` (not in :func:`bind_layers`) is
        dressed through a proxy — the garment simplified to about ``proxy_vertices``
        vertices (meshoptimizer), which gets the whole pipeline — and wrapped onto it
        (each vertex follows a moving-least-squares fit of the proxy vertices around it,
        faded back to the proxy triangle under it where the two disagree), then
        kept outside the posed body by a recovery of its own vertices and edges. The wrap
        keeps a large garment's dress to a few proxy-sized passes and one search of its
        own vertices; :attr:`Binding.proxy_vertex_count` says whether it is used.
    """
    g = as_mesh(garment, "garment")
    b = as_mesh(body_rest, "rest body")
    return Binding(g, b, options)


def dress(garment: MeshLike, body_rest: MeshLike, body_posed: MeshLike, **options: Any) -> DressResult:
    """Bind and dress in one call; options are split between :func:`bind` and
    :meth:`Binding.dress` (``clearance``, ``threshold`` and ``relax_iterations`` go to
    both)."""
    bind_opts = {k: v for k, v in options.items() if k in _BIND_KEYS}
    dress_opts = {k: v for k, v in options.items() if k not in _BIND_KEYS - _SHARED_KEYS}
    return bind(garment, body_rest, **bind_opts).dress(body_posed, **dress_opts)


def position_adjust(
    vertices: np.ndarray, rest_vertices: np.ndarray, faces: np.ndarray, *,
    threshold: float = 0.01, max_passes: int = 200, omega: float = 1.5,
    pinned: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Provot position adjustment of ``vertices (n, 3)`` so every edge of ``faces`` stays
    within ``±threshold`` of its length in ``rest_vertices (n, 3)``.

    Gauss–Seidel passes with over-relaxation ``omega`` until converged or ``max_passes``;
    ``pinned (n,) bool`` vertices do not move. Returns the new vertices and a dict with
    ``passes``, ``residual`` (largest strain beyond the band) and ``violations``.
    """
    if isinstance(max_passes, bool) or not isinstance(max_passes, (int, np.integer)) or max_passes < 0:
        raise InvalidOptionError(f"max_passes must be a whole number >= 0, got {max_passes!r}")
    rest = as_mesh((rest_vertices, faces), "rest garment")
    x = _points(vertices, "vertices")
    if x.shape != rest.vertices.shape:
        raise MeshMismatchError(f"vertices {x.shape} and rest vertices {rest.vertices.shape} differ")
    from .report.strain import edges

    weld = Weld.of(rest.vertices, rest.faces)  # coincident vertices move as one
    r = _reduced(weld, rest.vertices)
    e = edges(rest.faces if weld is None else weld.faces)
    l0 = np.linalg.norm(r[e[:, 1]] - r[e[:, 0]], axis=1)
    w = np.ones(len(x)) if pinned is None else (~np.asarray(pinned, dtype=bool)).astype(np.float64)
    out, rep = _call(_core.position_adjust, np.ascontiguousarray(_reduced(weld, x)),
                     np.ascontiguousarray(e, dtype=np.int64), np.ascontiguousarray(l0),
                     np.ascontiguousarray(_reduced(weld, w)), threshold, max_passes, omega)
    return _expanded(weld, out), dict(rep)


def drape(
    result: DressResult, *, steps: int = 5, **options: Any
) -> DressResult:
    """Run ``steps`` more drape steps on a dressed result against its posed body.

    Options are the drape options of :meth:`Binding.dress` (``fabric``, ``dt``,
    ``density``, stiffnesses, ``damping``, ``gravity``, ``friction``, ``cg_iterations``,
    ``cg_tolerance``, ``strain_passes``, ``clearance``, ``threshold``). Pinched vertices
    stay. Returns a new :class:`DressResult` whose report holds the drape figures.
    """
    b = result.binding
    opts = {"drape_steps": steps, **options}
    w = b._weld

    def merged(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(_reduced(w, a))

    x, v, rep = _call(
        _core.drape, merged(b.rest_vertices), b.faces if w is None else w.faces,
        merged(result.vertices), merged(result.velocities), result.body_vertices,
        b.body_rest.faces, merged(result.pinched), opts,
    )
    x, v = _expanded(w, x), _expanded(w, v)
    report = dict(result.report)
    report.update({f"drape_{k}": val for k, val in rep.items()})
    return DressResult(
        vertices=x, faces=result.faces, pinched=result.pinched, timings_ms=dict(result.timings_ms),
        report=report, body_vertices=result.body_vertices, conformed=result.conformed,
        velocities=v, binding=b,
    )
