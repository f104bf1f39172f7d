"""UVs per vertex, as glTF stores them: split at the UV seams that run through vertices."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..weld import exact_copies

__all__ = ["SeamSplit", "per_vertex_uv", "seam_split", "without_seam_copies"]


@dataclass(frozen=True)
class SeamSplit:
    """A mesh with one UV per vertex, its vertices copied where a UV seam runs through them.

    Attributes
    ----------
    source : (k,) int64
        The mesh vertex each output vertex is: ``arange(n)`` first (the mesh's own vertices,
        in its order), then one copy per extra UV of a seam vertex, in the order their first
        corner appears in the faces.
    faces : (m, 3) int64
        The triangles over the ``k`` output vertices (same order and winding).
    uv : (k, 2) float64
        The UV of each output vertex (OBJ convention, ``v`` up); ``(0, 0)`` for a vertex no
        face uses.
    """

    source: np.ndarray
    faces: np.ndarray
    uv: np.ndarray


def seam_split(n_vertices: int, faces: np.ndarray, texcoords: np.ndarray,
               face_texcoords: np.ndarray) -> SeamSplit:
    """One output vertex per distinct (vertex, UV) pair of the corners.

    Each vertex keeps the UV of its first corner (in face order) and its index; every other
    UV it carries gets a copy appended after the ``n`` vertices. Corners count as the same
    UV when their UV values are equal (two ``vt`` entries of the same value are one).

    Parameters
    ----------
    n_vertices : int
    faces : (m, 3) int, indices into the ``n`` vertices
    texcoords : (t, 2+) float
    face_texcoords : (m, 3) int, each triangle corner's index into ``texcoords``

    Returns
    -------
    SeamSplit
        Without seams through vertices, ``source = arange(n)`` and ``faces`` as given.
    """
    f = np.asarray(faces, dtype=np.int64).ravel()
    tex = np.asarray(texcoords, dtype=np.float64)[:, :2]
    _, value = exact_copies(tex)  # one id per UV value: two vt entries of it are one
    corner_tex = np.asarray(face_texcoords, dtype=np.int64).ravel()
    key = f * (int(value.max(initial=0)) + 1) + value[corner_tex]  # one (vertex, UV) pair
    order = np.argsort(key, kind="stable")
    fs, ks = f[order], key[order]
    new = np.ones(len(f), dtype=bool)
    new[1:] = ks[1:] != ks[:-1]
    group = np.empty(len(f), dtype=np.int64)
    group[order] = np.cumsum(new) - 1
    count = int(np.count_nonzero(new))
    first = order[new]  # each group's first corner: the sort is stable
    vertex = fs[new]
    # Per vertex (its groups are consecutive: the key sorts by vertex first), the group of
    # its first corner keeps the vertex's index.
    starts = np.flatnonzero(np.r_[True, vertex[1:] != vertex[:-1]])
    lowest = np.minimum.reduceat(first, starts) if count else first[:0]
    primary = first == np.repeat(lowest, np.diff(np.r_[starts, count]))
    index = np.empty(count, dtype=np.int64)
    index[primary] = vertex[primary]
    extra = np.flatnonzero(~primary)
    extra = extra[np.argsort(first[extra], kind="stable")]
    index[extra] = n_vertices + np.arange(len(extra))
    source = np.concatenate([np.arange(n_vertices, dtype=np.int64), vertex[extra]])
    out_uv = np.zeros((len(source), 2))
    out_uv[index[group]] = tex[corner_tex]
    return SeamSplit(source, index[group].reshape(-1, 3), out_uv)


def per_vertex_uv(n_vertices: int, faces: np.ndarray, texcoords: np.ndarray | None,
                  face_texcoords: np.ndarray | None) -> np.ndarray | None:
    """The UV of each vertex ``(n, 2) float64`` when all corners of every vertex carry the
    same UV (an OBJ whose UV seams are split into separate vertices, or a mesh read from
    glTF or PLY); ``None`` when some vertex has two (a seam through a vertex: see
    :func:`seam_split`), or without UVs. A vertex no face uses gets ``(0, 0)``.

    Parameters
    ----------
    n_vertices : int
    faces : (m, 3) int
    texcoords : (k, 2) float or None
    face_texcoords : (m, 3) int or None, each triangle corner's index into ``texcoords``.
    """
    if texcoords is None or face_texcoords is None:
        return None
    split = seam_split(n_vertices, faces, texcoords, face_texcoords)
    return split.uv if len(split.source) == n_vertices else None


def without_seam_copies(vertices: np.ndarray, n_vertices: int) -> np.ndarray | None:
    """The first ``n_vertices`` rows of ``vertices (k, 3)`` when every row after them is a
    copy of one of them (a glTF written by :func:`seam_split`: a seam vertex's copies sit at
    its position exactly); ``vertices`` as given when ``k == n``; else ``None``."""
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) == n_vertices:
        return v
    if len(v) < n_vertices or n_vertices == 0:
        return None
    own = np.ascontiguousarray(v[:n_vertices]).view(np.dtype((np.void, 24))).ravel()
    rest = np.ascontiguousarray(v[n_vertices:]).view(np.dtype((np.void, 24))).ravel()
    return v[:n_vertices] if np.isin(rest, own).all() else None
