"""Plain numpy/scipy reading of Zhong 2008's per-pose dressing pipeline (speed baseline, oracle).

Y. Zhong, "Fast Virtual Garment Dressing on Posed Human Model", 2008:

1. **Bind** (rest pose, once): per garment vertex g the nearest body vertex Q (a cKDTree stands
   in for the paper's AABB trees), the offset ``g - Q`` and the body normal n at Q
   (area-weighted vertex normal). Optionally (``closest="surface"``) Q is the closest point on
   the body surface (triangle + barycentric weights) and n the barycentric blend of the vertex
   normals. Unique garment edges and their rest lengths are recorded for step 3.
2. **Mesh conforming** (eq. 2): ``g' = Q' + R(n -> n') (g - Q)``, Q', n' the same point and
   normal on the posed body, R the minimal rotation taking n to n' (Rodrigues).
3. **Position adjustment** (Provot 1995): every edge whose length is beyond ``(1 ± threshold)``
   times its rest length is reset to that bound by moving both end points symmetrically; the
   corrections are accumulated per vertex (Jacobi) and averaged by count; repeated.
4. **Penetration recovery**: nearest *posed* body vertex Q (new cKDTree), normal n; g is inside
   when ``n · (g - Q) < 0`` and is then put on the normal, at the same distance from Q
   (paper), at least ``clearance``: ``g = Q + n · max(|g - Q|, clearance)``. Recovery and
   position adjustment alternate for a few rounds; a final recovery ends the pipeline.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InvalidOptionError, MeshMismatchError
from ._mesh import as_faces, as_vertices, unique_edges, vertex_normals
from .closest import closest_point_on_surface

__all__ = ["PaperReference", "minimal_rotation_apply", "position_adjustment"]


def minimal_rotation_apply(n: np.ndarray, n2: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Apply R(n -> n2), the minimal rotation taking unit n onto unit n2, to v; all (k, 3).

    Rodrigues with the unnormalised axis ``a = n × n2``, ``c = n · n2``:
    ``R v = c v + a × v + a (a · v) / (1 + c)``. For ``n ≈ -n2`` (c < -1 + 1e-9) the rotation is
    the half turn about an axis perpendicular to n: ``R v = 2 k (k · v) - v``.
    """
    c = np.einsum("ij,ij->i", n, n2)
    a = np.cross(n, n2)
    out = np.empty_like(v)
    ok = c > -1.0 + 1e-9
    ao, vo = a[ok], v[ok]
    out[ok] = (c[ok, None] * vo + np.cross(ao, vo)
               + ao * (np.einsum("ij,ij->i", ao, vo) / (1.0 + c[ok]))[:, None])
    if not ok.all():
        m = n[~ok]
        # any axis perpendicular to n: cross with the coordinate axis least aligned with n
        e = np.eye(3)[np.argmin(np.abs(m), axis=1)]
        k = np.cross(m, e)
        k /= np.linalg.norm(k, axis=1, keepdims=True)
        vb = v[~ok]
        out[~ok] = 2.0 * k * np.einsum("ij,ij->i", k, vb)[:, None] - vb
    return out


def position_adjustment(
    x: np.ndarray, edges: np.ndarray, rest: np.ndarray, threshold: float, iterations: int
) -> np.ndarray:
    """Provot's length resetting, vectorised Jacobi, in place on x (n, 3); returns x.

    Each pass: edges with ``l / l0 > 1 + threshold`` (or ``< 1 - threshold``) want length
    ``(1 ± threshold) l0``; each end point receives half the length error along the edge; the
    corrections of a vertex are summed (``np.add.at``) and divided by their count.
    """
    e0, e1 = edges[:, 0], edges[:, 1]
    n = len(x)
    for _ in range(iterations):
        d = x[e1] - x[e0]
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        hi = length > (1.0 + threshold) * rest
        lo = (length < (1.0 - threshold) * rest) & (length > 0)
        sel = np.flatnonzero(hi | lo)
        if len(sel) == 0:
            break
        target = np.where(hi[sel], 1.0 + threshold, 1.0 - threshold) * rest[sel]
        corr = d[sel] * (0.5 * (length[sel] - target) / length[sel])[:, None]
        acc = np.zeros_like(x)
        np.add.at(acc, e0[sel], corr)
        np.add.at(acc, e1[sel], -corr)
        count = np.bincount(e0[sel], minlength=n) + np.bincount(e1[sel], minlength=n)
        x += acc / np.maximum(count, 1)[:, None]
    return x


class PaperReference:
    """Zhong 2008 per-pose dressing in plain numpy/scipy. Build with :meth:`bind`.

    Attributes
    ----------
    timings_ms : dict, per-stage wall times of the last :meth:`dress` (``conform``, ``adjust``,
        ``recover``, ``total``; ms, ``time.perf_counter``).
    """

    def __init__(self) -> None:
        raise TypeError("use PaperReference.bind(...)")

    @classmethod
    def bind(
        cls,
        garment_vertices: np.ndarray,
        garment_faces: np.ndarray,
        body_rest_vertices: np.ndarray,
        body_faces: np.ndarray,
        closest: str = "vertex",
        k: int = 16,
    ) -> PaperReference:
        """Record the rest-pose distance map (paper step B).

        Parameters
        ----------
        garment_vertices : (n, 3) float64, garment fitted on the rest body, metres.
        garment_faces : (mg, 3) int64.
        body_rest_vertices : (nb, 3) float64; body_faces : (mb, 3) int64.
        closest : ``"vertex"`` (paper: nearest body vertex) or ``"surface"`` (closest point on
            the body surface, candidates from the ``k`` nearest vertices).
        """
        if closest not in ("vertex", "surface"):
            raise InvalidOptionError(f"closest must be 'vertex' or 'surface', got {closest!r}")
        self = object.__new__(cls)
        g = as_vertices(garment_vertices, "garment_vertices")
        b = as_vertices(body_rest_vertices, "body_rest_vertices")
        self.body_faces = as_faces(body_faces, len(b), "body_faces")
        self.edges = unique_edges(as_faces(garment_faces, len(g), "garment_faces"))
        d = g[self.edges[:, 1]] - g[self.edges[:, 0]]
        self.rest_lengths = np.sqrt(np.einsum("ij,ij->i", d, d))
        self.n_body = len(b)
        self.closest = closest
        normals = vertex_normals(b, self.body_faces)
        tree = cKDTree(b)
        if closest == "vertex":
            _, self.index = tree.query(g)
            q, self.normal = b[self.index], normals[self.index]
        else:
            _, self.tri, q, self.bary = closest_point_on_surface(b, self.body_faces, g, k, tree)
            self.normal = self._blend(normals)
            self.normal /= np.linalg.norm(self.normal, axis=1, keepdims=True)
        self.offset = g - q
        self.timings_ms: dict[str, float] = {}
        return self

    def _blend(self, per_vertex: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ijk->ik", self.bary, per_vertex[self.body_faces[self.tri]])

    def dress(
        self,
        body_posed_vertices: np.ndarray,
        pa_iterations: int = 3,
        recovery_rounds: int = 3,
        threshold: float = 0.01,
        clearance: float = 0.002,
    ) -> np.ndarray:
        """Dress the garment on the posed body (same topology as the rest body).

        Parameters
        ----------
        body_posed_vertices : (nb, 3) float64, metres.
        pa_iterations : position-adjustment passes after conforming and after each recovery
            but the last (the sequence is conform, adjust, (recover, adjust) x
            recovery_rounds, recover).
        recovery_rounds : recovery + adjustment rounds before the final recovery.
        threshold : allowed relative edge-length change (paper: 0.01).
        clearance : minimum distance from the body of a recovered vertex, metres.

        Returns
        -------
        (n, 3) float64 garment vertices; per-stage times in :attr:`timings_ms`.
        """
        if pa_iterations < 0 or recovery_rounds < 0 or not 0 <= threshold < 1 or clearance < 0:
            raise InvalidOptionError("need pa_iterations, recovery_rounds >= 0, "
                                     "0 <= threshold < 1, clearance >= 0")
        b = as_vertices(body_posed_vertices, "body_posed_vertices")
        if len(b) != self.n_body:
            raise MeshMismatchError(f"posed body has {len(b)} vertices, rest body {self.n_body}")
        t0 = time.perf_counter()
        normals = vertex_normals(b, self.body_faces)
        if self.closest == "vertex":
            q, n2 = b[self.index], normals[self.index]
        else:
            q, n2 = self._blend(b), self._blend(normals)
            n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
        x = q + minimal_rotation_apply(self.normal, n2, self.offset)
        t1 = time.perf_counter()
        adjust = recover = 0.0
        self._posed = None  # the posed body's search structures, made by the first recovery
        for _ in range(recovery_rounds + 1):
            s = time.perf_counter()
            position_adjustment(x, self.edges, self.rest_lengths, threshold, pa_iterations)
            s2 = time.perf_counter()
            adjust += s2 - s
            self._recover(x, b, normals, clearance)
            recover += time.perf_counter() - s2
        t2 = time.perf_counter()
        self.timings_ms = {"conform": 1e3 * (t1 - t0), "adjust": 1e3 * adjust,
                           "recover": 1e3 * recover, "total": 1e3 * (t2 - t0)}
        return x

    def _recover(self, x: np.ndarray, b: np.ndarray, normals: np.ndarray,
                 clearance: float) -> None:
        """Paper step 4 in place on ``x`` (n, 3): nearest posed vertex, its normal's side."""
        if self._posed is None:
            self._posed = cKDTree(b)
        _, j = self._posed.query(x)
        d = x - b[j]
        nj = normals[j]
        inside = np.einsum("ij,ij->i", nj, d) < 0
        dist = np.maximum(np.linalg.norm(d[inside], axis=1), clearance)
        x[inside] = b[j[inside]] + nj[inside] * dist[:, None]
