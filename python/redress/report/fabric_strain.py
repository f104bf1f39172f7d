"""Strain along the fabric's own directions: the pattern's ``u`` and ``v`` axes.

A garment's UV layout is its sewing pattern: within a panel, ``u`` and ``v`` run along the
fabric's threads (with the grain line along ``v``, as usual, ``u`` is the weft and ``v``
the warp). Cloth stretches very differently along the threads and across them, so a
designer reads strain per direction (as CLO and Marvelous Designer show it), which an
edge's ``l / l0`` mixes up. Per triangle, the map from pattern to garment is affine: its
columns ``∂X/∂u`` and ``∂X/∂v`` are where a unit thread along ``u`` or ``v`` goes, at
rest and posed; the ratio of their lengths is that thread's stretch, and the change of the
angle between them is the shear. The UV scale cancels in every figure.
"""

from __future__ import annotations

import numpy as np

from redress.errors import MeshMismatchError

__all__ = ["fabric_strain", "face_to_vertex", "uv_directions"]

#: A UV triangle whose area is below this share of the square of its longest UV edge is
#: treated as degenerate (its directions undefined): its figures are NaN.
_MIN_UV_SHAPE = 1e-8


def uv_directions(positions: np.ndarray, faces: np.ndarray, texcoords: np.ndarray,
                  face_texcoords: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle, ``∂X/∂u`` and ``∂X/∂v`` ``(m, 3)`` (positions' unit per UV unit) and
    whether the UV triangle is usable ``(m,) bool`` (directions are 0 where it is not).

    Parameters
    ----------
    positions : (n, 3) float64
    faces : (m, 3) int
    texcoords : (k, 2) float64
    face_texcoords : (m, 3) int, each triangle corner's index into ``texcoords``.
    """
    x = np.asarray(positions, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    uv = np.asarray(texcoords, dtype=np.float64)[:, :2][np.asarray(face_texcoords, np.int64)]
    e1, e2 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
    d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    longest = np.max(np.stack([(d1 ** 2).sum(1), (d2 ** 2).sum(1),
                               ((d2 - d1) ** 2).sum(1)]), axis=0)
    ok = np.abs(det) > _MIN_UV_SHAPE * longest
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    # [e1 e2] · [d1 d2]^-1, column by column
    du = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    dv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    return du, dv, ok


def fabric_strain(rest_vertices: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                  texcoords: np.ndarray, face_texcoords: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle ``(m,)``: the stretch of a thread along ``u`` and along ``v``
    (``l / l0 − 1``, signed: negative is compression) and the shear, the change of the
    angle between the two threads in degrees (positive: the angle opened). NaN where the
    UV triangle or the rest triangle is degenerate.

    Parameters
    ----------
    rest_vertices, vertices : (n, 3) float64
        The garment as made and as dressed (same unit).
    faces : (m, 3) int
    texcoords, face_texcoords : (k, 2) float64, (m, 3) int
        The pattern (UVs) and each triangle corner's index into it.
    """
    rest = np.asarray(rest_vertices, dtype=np.float64)
    cur = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    ft = np.asarray(face_texcoords, dtype=np.int64)
    if rest.shape != cur.shape:
        raise MeshMismatchError(f"rest {rest.shape} and deformed {cur.shape} vertices differ")
    if ft.shape != f.shape:
        raise MeshMismatchError(f"face_texcoords {ft.shape} do not match faces {f.shape}")
    ru, rv, ok = uv_directions(rest, f, texcoords, ft)
    pu, pv, _ = uv_directions(cur, f, texcoords, ft)
    lu0, lv0 = np.linalg.norm(ru, axis=1), np.linalg.norm(rv, axis=1)
    ok &= (lu0 > 0) & (lv0 > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        su = np.linalg.norm(pu, axis=1) / lu0 - 1.0
        sv = np.linalg.norm(pv, axis=1) / lv0 - 1.0
        shear = _angle_deg(pu, pv) - _angle_deg(ru, rv)
    nan = np.full(len(f), np.nan)
    return np.where(ok, su, nan), np.where(ok, sv, nan), np.where(ok, shear, nan)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between the rows of ``a`` and ``b`` ``(m, 3)``, degrees."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(1)))


def face_to_vertex(values: np.ndarray, faces: np.ndarray, n_vertices: int,
                   weights: np.ndarray | None = None) -> np.ndarray:
    """Per vertex ``(n,)``: the mean of ``values`` ``(m,)`` over its triangles, weighted by
    ``weights`` ``(m,)`` (e.g. rest areas; default equal), NaN values left out; NaN for a
    vertex with no triangle of a finite value."""
    val = np.asarray(values, dtype=np.float64).ravel()
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(val) != len(f):
        raise MeshMismatchError(f"{len(val)} values for {len(f)} triangles")
    w = np.ones(len(f)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    w = np.where(np.isfinite(val), w, 0.0)
    num = np.bincount(f.ravel(), np.repeat(np.nan_to_num(val) * w, 3), n_vertices)
    den = np.bincount(f.ravel(), np.repeat(w, 3), n_vertices)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)
