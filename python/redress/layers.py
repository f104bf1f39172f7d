"""Multi-layer dressing: garments worn over each other, inner to outer, no layer crossing.

Each layer is bound (core ``Binding`` with ``layers``) over the layers beneath it (their
repaired rest positions) and dressed against the posed body and those layers already
dressed. The collider keeps every surface apart: the closed body with its pseudo-normal
sign, and each inner layer as an open surface whose side is the one-sided sign of the
closest feature's pseudo-normal with the layer's outward orientation, trusted off its
border and within 3 cm. A vertex or an edge is pushed out of whichever surface it
violates, the outermost first. A layer's distance map refers to whichever is closest at
rest — the body or a layer below it.

Two ways to layer: separate garments (:func:`bind_layers`), or the connected pieces of one
mesh (:func:`bind_pieces`), ordered by their rest distance to the body and written back in
the mesh's own vertex order.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from .api import (
    DRESS_RELAX_ITERATIONS,
    Binding,
    DressResult,
    MeshLike,
    SequencePlan,
    _call,
    as_mesh,
    posed_points,
)
from .errors import InvalidMeshError, InvalidOptionError
from .io.mesh import MeshData
from .weld import Weld

__all__ = ["LayeredBinding", "PiecesBinding", "bind_layers", "bind_pieces", "connected_pieces"]


def _stack(parts: list[tuple[np.ndarray, np.ndarray]]) -> MeshData:
    """One mesh from several ``(vertices (n, 3), faces (m, 3))`` parts, faces re-indexed."""
    verts, faces, base = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + base)
        base += len(v)
    return MeshData(np.concatenate(verts), np.concatenate(faces))


@dataclass
class LayerReport:
    """Per-layer figures of one dressed pose."""

    inside_body: int
    pinched: int
    crossing_inner: int
    stretch_p99: float
    stretch_max: float


def _facing_out(vertices: np.ndarray, faces: np.ndarray, body: MeshData) -> np.ndarray:
    """``faces`` with every triangle wound to face away from the body.

    A layer's inside/outside is the one-sided sign of its own normals, but real garments
    carry inward-facing faces (hem and collar linings: 1–9% of the bundled garments' faces),
    which would flip the sign there; as a collider each face is turned to face outward.
    """
    centre = vertices[faces].mean(axis=1)
    _, _, closest = _call(_core.signed_distance, body.vertices, body.faces, centre)
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    inward = (n * (centre - closest)).sum(axis=1) < 0
    out = faces.copy()
    out[inward] = out[inward][:, [0, 2, 1]]
    return out


def _yielded(garment: MeshData, outer: list[tuple[MeshData, np.ndarray]], body: MeshData,
             options: dict[str, Any],
             layer_clearance: float) -> tuple[np.ndarray | None, dict[str, Any]]:
    """``garment`` pressed under each of the ``outer`` garments (as modelled, inner to
    outer, each with its faces wound away from the body: :func:`_facing_out`) where it lies
    above one at rest, kept outside the body (``_core.layer_yield``):
    where an inner layer is the looser one (a wide sleeve under a narrow cuff), it gives way
    instead of stretching the outer layer over it. Returns the start positions of its rest
    repair (the meshes' unit; ``None`` if nothing moved) and what moved (metres)."""
    if not outer:
        return None, {}
    from .api import unit_scale

    k = unit_scale(options.get("unit", "m"))
    body_clearance = float(options.get("clearance", 0.002))
    x = garment.vertices * k
    total = {"pressed": 0, "above_after": 0, "max_move": 0.0}
    for o, faces in outer:
        x, rep = _call(_core.layer_yield, x, garment.faces, o.vertices * k, faces,
                       body.vertices * k, body.faces, layer_clearance, body_clearance)
        total["pressed"] += int(rep["pressed"])
        total["above_after"] += int(rep["above_after"])
    total["max_move"] = float(np.linalg.norm(x - garment.vertices * k, axis=1).max())
    if total["pressed"] == 0:
        return None, total
    return x / k, total


#: Relaxation iterations of a layer worn under another in the warm frames of a sequence
#: (see :meth:`LayeredBinding.dress_sequence`).
INNER_SEQUENCE_RELAX_ITERATIONS = 15

#: ``sequence_inertia`` of the outermost of several layers in the warm frames of a sequence
#: (a single garment's default is :data:`redress.api.SEQUENCE_INERTIA`; the outer layer's
#: relaxation keeps the Chebyshev iterations, with which this was measured).
OUTER_SEQUENCE_INERTIA = 0.08


class LayeredBinding:
    """Garments bound inner → outer to one rest body. Make one with :func:`bind_layers`."""

    def __init__(self, garments: list[MeshData], body_rest: MeshData, options: dict[str, Any],
                 layer_clearance: float = 0.001, inner_yield: bool = True):
        if not garments:
            raise InvalidOptionError("bind_layers needs at least one garment")
        if not 0.0 <= layer_clearance < 0.1:
            raise InvalidOptionError(f"layer_clearance must be in [0, 0.1) m, got {layer_clearance}")
        from .api import _outward

        body_rest = _outward(body_rest, "rest body")  # once here, not once per layer
        self.body_rest = body_rest
        self.layer_clearance = layer_clearance
        self.bindings: list[Binding] = []
        #: Per layer, what pressing it under the layers over it did (empty dicts for the
        #: outermost layer and without ``inner_yield``).
        self.yield_reports: list[dict[str, Any]] = []
        inner: list[tuple[np.ndarray, np.ndarray]] = []
        # Each garment as modelled, wound outward once: the ceiling of every layer under it.
        ceilings = ([(g, _facing_out(g.vertices, g.faces, body_rest)) for g in garments[1:]]
                    if inner_yield else [])
        for k, g in enumerate(garments):
            start, report = (
                _yielded(g, ceilings[k:], body_rest, options, layer_clearance)
                if inner_yield else (None, {})
            )
            self.yield_reports.append(report)
            # No strain relaxation at rest: the settle is the rest repair. Dressing relaxes
            # the outermost layer only (see `dress`).
            opts = {"relax_iterations": 0, **options}
            if k > 0:
                # Keep at least the layer clearance from inner layers (and the body clearance).
                opts["clearance"] = max(options.get("clearance", 0.002), layer_clearance)
            self.bindings.append(Binding(g, body_rest, opts, layers=list(inner), start=start))
            bound = self.bindings[-1].bound_vertices
            inner.append((bound, _facing_out(bound, g.faces, body_rest)))

    @property
    def repair_reports(self) -> list[dict[str, Any]]:
        """How much the rest repair moved each layer (against the body and inner layers)."""
        return [b.repair_report for b in self.bindings]

    def _posed(self, body_posed: Any) -> np.ndarray:
        return posed_points(body_posed, self.body_rest)

    def _layer_options(self, k: int, options: dict[str, Any]) -> dict[str, Any]:
        """The dress options of layer ``k`` (inner first) for the options ``options`` given."""
        # No stretch cap in layers either (the core applies it only where nothing lies
        # beneath): capping the inner layer alone moved it under the outer one, whose
        # edges crossing it rose from 0.099% to 0.157% on average (shared pairs × 5
        # poses, bench/layers.py).
        opts = {"stretch_cap": 0.0, **options}
        # No strain relaxation for a layer worn under another: the relaxed inner slides
        # over the body (female pair × fight02: bunched 17% at the shoulders) under outer
        # vertices bound to the body there, which end up to 20 mm behind it (shared
        # pairs × 5 poses, mean outer edges through the inner: 0.099% unrelaxed, 0.55%
        # inner relaxed). The outermost layer relaxes like a single garment: its stretch
        # p99 mean 0.47 → 0.30 with edges through the inner 0.080% → 0.072% (with the
        # core's closing layer edge pushes; settled at rest with the relaxation too,
        # 0.30 and 0.10%; bench/layer_figures.py).
        if k + 1 == len(self.bindings):
            opts.setdefault("relax_iterations", DRESS_RELAX_ITERATIONS)
        else:
            opts["relax_iterations"] = 0
        if k > 0:
            opts["clearance"] = max(options.get("clearance", 0.002), self.layer_clearance)
        return opts

    def dress(self, body_posed: Any, **options: Any) -> list[DressResult]:
        """Dress every layer, inner first; returns one :class:`DressResult` per layer, each
        with ``report['layer']`` figures added (inside body, crossing inner layers)."""
        body = self._posed(body_posed)
        results: list[DressResult] = []
        for k, b in enumerate(self.bindings):
            r = b._dress(body, self._layer_options(k, options), None,
                         layers=[x.vertices for x in results])
            r.report["layer"] = self._layer_figures(k, r)
            results.append(r)
        return results

    def dress_sequence(self, frames: Iterable[np.ndarray] | np.ndarray,
                       **options: Any) -> Iterator[list[DressResult]]:
        """Dress every layer frame after frame; yields one list of :class:`DressResult`
        (inner first) per frame.

        Each frame is dressed layer by layer as :meth:`dress` does, over the layers under
        it in the same frame, and each layer is warm-started from its own previous frame
        with the reduced budget of :meth:`redress.Binding.dress_sequence` (the same
        ``sequence_*`` options); a layer under another, unrelaxed in a single dress, is
        relaxed in the warm frames (:data:`INNER_SEQUENCE_RELAX_ITERATIONS`, no inertia,
        unless ``sequence_relax_iterations`` / ``sequence_inertia`` say otherwise).
        ``frames``: a ``(f, nb, 3)`` array or any iterable of ``(nb, 3)`` body positions;
        nothing is computed before a frame is asked for and memory does not grow with the
        sequence.
        """
        plans = [SequencePlan(self._layer_options(k, options), b.options)
                 for k, b in enumerate(self.bindings)]
        for plan in plans[:-1]:
            # A layer worn under another is dressed unrelaxed (see `_layer_options`), but a
            # warm frame starts where the last one left it and relaxes without sliding far:
            # measured on the shared pairs × (run01, fight01) transitions (bench/layers.py),
            # unrelaxed inner layers slipped up to 5.6 mm a frame (outer 5.9 mm) with inner
            # stretch p99 up to 0.227; relaxed (15 iterations, no inertia) 4.1 mm (outer
            # 4.7 mm), 0.170, outer edges through the inner on average 0.073% → 0.023%
            # (female × run01) and within 0.02% elsewhere, warm frames 2.3–2.5× faster
            # than cold ones. With inertia 0.08 the female × fight01 outer slipped 5.8 mm.
            if "sequence_relax_iterations" not in options:
                plan.later["relax_iterations"] = INNER_SEQUENCE_RELAX_ITERATIONS
            if "sequence_inertia" not in options:
                plan.later["inertia"] = 0.0
        if "sequence_inertia" not in options and len(plans) > 1:
            # The outer layer relaxes by the Chebyshev iterations, for which 0.08 was
            # measured (see `redress.api.SEQUENCE_INERTIA`).
            plans[-1].later["inertia"] = OUTER_SEQUENCE_INERTIA
        prev: list[DressResult] | None = None
        for f, frame in enumerate(frames):
            body = self._posed(frame)
            results: list[DressResult] = []
            for k, (b, plan) in enumerate(zip(self.bindings, plans)):
                under = [x.vertices for x in results]
                if prev is None:
                    r = b._dress(body, plan.first, None, layers=under)
                else:
                    r = b._dress(body, plan.later, plan.warm(prev[k]), layers=under)
                r.report["layer"] = self._layer_figures(k, r)
                r.report["frame"] = f
                results.append(r)
            prev = results
            yield results

    @staticmethod
    def _layer_figures(k: int, r: DressResult) -> dict[str, Any]:
        # The core counts these on the posed surfaces it already holds (rebuilding a body
        # and a layer hierarchy here cost ~10% of a two-layer dress).
        rep = r.report
        return {
            "index": k,
            "inside_body": int(rep["inside_body"]),
            "pinched": int(r.pinched.sum()),
            "crossing_inner_edges": int(rep["crossing_layer_edges"]),
            "stretch_p99": float(rep["stretch_p99"]),
            "stretch_max": float(rep["stretch_max"]),
        }


def _finite(mesh: MeshData, what: str) -> MeshData:
    """``mesh``, after checking its positions are finite. Checked before the layers or
    pieces are compared with each other: the first use of a garment's positions there named
    only a query point ("points vertex 3356", a face centre)."""
    bad = np.flatnonzero(~np.isfinite(mesh.vertices).all(axis=1))
    if len(bad):
        raise InvalidMeshError(f"{what} vertex {bad[0]} has a non-finite coordinate (NaN or inf)")
    return mesh


def bind_layers(garments: list[MeshLike], body_rest: MeshLike, *, layer_clearance: float = 0.001,
                inner_yield: bool = True, **options: Any) -> LayeredBinding:
    """Bind garments ``[inner, ..., outer]`` to ``body_rest``.

    At rest every layer is repaired to lie outside the body and outside every layer under
    it (the repair reports say how much each moved). With ``inner_yield`` (default) an
    inner layer that lies above a layer worn over it is first pressed under it, toward the
    body (its cloth buckles), so the outer layer is pushed out only by what is left
    (``yield_reports`` say how much moved). Options are those of :func:`redress.bind`;
    ``layer_clearance`` (m, default 0.001) is the least gap between layers: the yield
    presses an inner layer that far under the one over it, and every layer over another
    keeps ``max(clearance, layer_clearance)`` from it at rest and in a pose (one clearance
    for every surface its pushes leave; so below the body clearance, 2 mm by default, it
    does not narrow the gap: a 1 mm gap measured 9 → 7 of the 10 shared layered poses
    within 0.1% of outer edges through the inner, for no lower stretch p99).
    """
    gs = [_finite(as_mesh(g, f"garment {k}"), f"garment {k}") for k, g in enumerate(garments)]
    return LayeredBinding(gs, as_mesh(body_rest, "rest body"), options, layer_clearance,
                          inner_yield)


def body_anchors(bound: np.ndarray, body_rest: MeshData) -> tuple[np.ndarray, np.ndarray]:
    """The rest body point each garment vertex belongs to, for measures that follow the
    body (the temporal measure of sequences): the closest point on ``body_rest`` to its
    repaired rest position ``bound`` ``(n, 3)``, as (triangle ``(n,) int64``, barycentric
    ``(n, 3)``). A layer's own distance map may refer to the layer beneath instead."""
    from .reference.closest import closest_point_on_triangles

    p = np.ascontiguousarray(bound, dtype=np.float64)
    _, tri, _ = _call(_core.signed_distance, body_rest.vertices, body_rest.faces, p)
    corners = body_rest.vertices[body_rest.faces[tri]]
    _, bary = closest_point_on_triangles(p, corners[:, 0], corners[:, 1], corners[:, 2])
    return np.asarray(tri, dtype=np.int64), bary


def connected_pieces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected component label ``(n,) int64`` of every vertex (union–find over edges)."""
    parent = np.arange(n_vertices)

    def find(i: np.ndarray) -> np.ndarray:
        while True:
            p = parent[i]
            if np.array_equal(p, i):
                return i
            parent[i] = parent[p]
            i = parent[i]

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    changed = True
    while changed:
        a, b = find(e[:, 0]), find(e[:, 1])
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        changed = bool((lo != hi).any())
        np.minimum.at(parent, hi, lo)
    roots = find(np.arange(n_vertices))
    _, labels = np.unique(roots, return_inverse=True)
    return labels.astype(np.int64)


class PiecesBinding:
    """One mesh whose connected pieces lie over each other, dressed as layers."""

    def __init__(self, mesh: MeshData, body_rest: MeshData, order: list[int] | None,
                 options: dict[str, Any], layer_clearance: float, inner_yield: bool = True):
        self.mesh = mesh
        # Pieces are connected through coincident vertices too (a seam split by the file).
        weld = Weld.of(mesh.vertices, mesh.faces)
        labels = (connected_pieces(mesh.faces, len(mesh.vertices)) if weld is None else
                  connected_pieces(weld.faces, len(weld.first))[weld.inverse])
        #: As :attr:`redress.Binding.connected_faces` and :attr:`redress.Binding.edges`, for
        #: the merged results' figures (once here, not once per dressed pose).
        self.connected_faces = mesh.faces if weld is None else weld.connected_faces()
        from .report.strain import edges

        self.edges = edges(self.connected_faces)
        n_pieces = int(labels.max()) + 1
        d, _, _ = _call(_core.signed_distance, body_rest.vertices, body_rest.faces, mesh.vertices)
        from .api import unit_scale

        reach = 0.03 / unit_scale(options.get("unit", "m"))  # 3 cm in the meshes' unit
        depth = _overlap_depth(mesh, labels, n_pieces, np.abs(d), reach)
        self.order = list(order) if order is not None else list(np.argsort(depth, kind="stable"))
        if sorted(self.order) != list(range(n_pieces)):
            raise InvalidOptionError(f"order must be a permutation of the {n_pieces} pieces")
        self.piece_vertices: list[np.ndarray] = []
        garments = []
        for p in self.order:
            idx = np.flatnonzero(labels == p)
            remap = np.full(len(mesh.vertices), -1)
            remap[idx] = np.arange(len(idx))
            fmask = labels[mesh.faces[:, 0]] == p
            garments.append(MeshData(mesh.vertices[idx], remap[mesh.faces[fmask]]))
            self.piece_vertices.append(idx)
        self.layers = LayeredBinding(garments, body_rest, options, layer_clearance, inner_yield)

    def dress(self, body_posed: Any, **options: Any) -> DressResult:
        """Dress all pieces as layers; one :class:`DressResult` in the mesh's vertex order
        (``report['layers']`` holds the per-piece figures)."""
        return self._merged(self.layers.dress(body_posed, **options))

    def dress_sequence(self, frames: Iterable[np.ndarray] | np.ndarray,
                       **options: Any) -> Iterator[DressResult]:
        """:meth:`LayeredBinding.dress_sequence` over the pieces; one
        :class:`DressResult` in the mesh's vertex order per frame."""
        for f, results in enumerate(self.layers.dress_sequence(frames, **options)):
            merged = self._merged(results)
            merged.report["frame"] = f
            yield merged

    def _merged(self, results: list[DressResult]) -> DressResult:
        """The pieces' results as one in the mesh's vertex order."""
        n = len(self.mesh.vertices)
        v = np.empty((n, 3))
        pinched = np.zeros(n, dtype=bool)
        for idx, r in zip(self.piece_vertices, results):
            v[idx] = r.vertices
            pinched[idx] = r.pinched
        timings = {k: sum(r.timings_ms[k] for r in results) for k in results[0].timings_ms}
        report = {
            "inside": sum(r.report["inside"] for r in results),
            "pinched": int(pinched.sum()),
            "layers": [r.report["layer"] for r in results],
            "order": [int(p) for p in self.order],
        }
        bound = np.empty((n, 3))
        for idx, b in zip(self.piece_vertices, self.layers.bindings):
            bound[idx] = b.bound_vertices
        first = results[0]
        return DressResult(
            vertices=v, faces=self.mesh.faces, pinched=pinched, timings_ms=timings,
            report=report, body_vertices=first.body_vertices, conformed=v.copy(),
            velocities=np.zeros_like(v), binding=_WholeMesh(self, bound),
        )


class _WholeMesh:
    """What a merged pieces result needs of a binding: the whole mesh as given and repaired."""

    def __init__(self, pieces: PiecesBinding, bound: np.ndarray):
        layers = pieces.layers
        self.garment = pieces.mesh
        self.rest_vertices = pieces.mesh.vertices
        self.faces = pieces.mesh.faces
        self.bound_vertices = bound
        self.body_rest = layers.body_rest
        self.options = layers.bindings[0].options
        self.unit_scale = layers.bindings[0].unit_scale
        self.connected_faces = pieces.connected_faces
        self.edges = pieces.edges


def _overlap_depth(mesh: MeshData, labels: np.ndarray, n_pieces: int, body_distance: np.ndarray,
                   reach: float = 0.03) -> list[float]:
    """Per piece, its mean distance to the body where it overlaps another piece (vertices
    within ``reach`` (the meshes' unit) of another piece's surface): the piece farther out there is the outer
    one. A piece that overlaps nothing gets its mean distance over all its vertices."""
    near = np.zeros(len(mesh.vertices), dtype=bool)
    for q in range(n_pieces):
        fq = mesh.faces[labels[mesh.faces[:, 0]] == q]
        others = np.flatnonzero(labels != q)
        if len(fq) == 0 or len(others) == 0:
            continue
        dq, _, _ = _call(_core.signed_distance, mesh.vertices, fq, mesh.vertices[others])
        near[others[np.abs(dq) < reach]] = True
    out = []
    for p in range(n_pieces):
        sel = labels == p
        zone = sel & near
        out.append(float(body_distance[zone if zone.any() else sel].mean()))
    return out


def bind_pieces(mesh: MeshLike, body_rest: MeshLike, order: list[int] | None = None, *,
                layer_clearance: float = 0.001, inner_yield: bool = True,
                **options: Any) -> PiecesBinding:
    """Treat the connected pieces of ``mesh`` as layers, inner → outer by their rest distance
    to the body where they overlap each other (or the given ``order`` of piece indices,
    pieces numbered by their lowest vertex index); ``layer_clearance`` and ``inner_yield`` as
    in :func:`bind_layers`."""
    return PiecesBinding(_finite(as_mesh(mesh, "garment"), "garment"),
                         as_mesh(body_rest, "rest body"), order,
                         options, layer_clearance, inner_yield)
