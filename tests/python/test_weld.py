"""Coincident vertices (STL corners, seams split by a file format) are dressed as one
(regression, issue: foundation — an STL garment came apart by up to 40 mm with a report of
almost no stretch)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import redress
from redress.layers import bind_pieces
from redress.quality import figures, figures_for_vertices
from redress.weld import Weld

DATA = Path(redress.__file__).parent / "data" / "female"


def _soup(mesh: redress.MeshData) -> tuple[np.ndarray, np.ndarray]:
    """Every triangle with its own three corners, as an STL file stores it."""
    return mesh.vertices[mesh.faces].reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3)


def _seam(mesh: redress.MeshData) -> tuple[np.ndarray, np.ndarray]:
    """The vertices shared by the triangles left and right of x = 0 split in two, as a
    glTF export splits them at a UV seam; the right side's copies come last."""
    v, f = mesh.vertices, mesh.faces.copy()
    right = v[f].mean(axis=1)[:, 0] > 0
    shared = np.intersect1d(f[right].ravel(), f[~right].ravel())
    copy = np.full(len(v), -1)
    copy[shared] = len(v) + np.arange(len(shared))
    fr = f[right]
    f[right] = np.where(copy[fr] >= 0, copy[fr], fr)
    return np.vstack([v, v[shared]]), f


def test_weld_of_a_quad_soup() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    w = Weld.of(v, f)
    assert w is not None
    assert w.first.tolist() == [0, 1, 2, 5]
    assert w.inverse.tolist() == [0, 1, 2, 0, 2, 3]
    assert w.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert w.connected_faces().tolist() == [[0, 1, 2], [0, 2, 5]]
    assert np.array_equal(w.expand(w.reduce(v)), v)
    assert Weld.of(v[[0, 1, 2, 5]], np.array([[0, 1, 2], [0, 2, 3]])) is None


def _seam_rounded(mesh: redress.MeshData) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_seam` with the copies rounded to float32, as an exporter writes them."""
    v, f = _seam(mesh)
    n = len(mesh.vertices)
    v[n:] = v[n:].astype(np.float32)
    return v, f


def test_a_triangles_own_close_corners_are_not_merged() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-9, 0, 0]], float)
    assert Weld.of(v, np.array([[0, 1, 2], [3, 1, 2]])) is not None  # copies: merged
    assert Weld.of(v, np.array([[0, 3, 2], [3, 1, 2]])) is None  # an edge: kept apart


@pytest.mark.parametrize("split", [_soup, _seam, _seam_rounded])
def test_split_garment_dresses_shut(split) -> None:
    g = redress.read_mesh(DATA / "female_sportsuit01.obj")
    sv, sf = split(g)
    pose = redress.read_mesh(DATA / "fight01.obj")
    whole = redress.bind(g, DATA / "rest.obj").dress(pose)
    b = redress.bind((sv, sf), DATA / "rest.obj")
    r = b.dress(pose)
    assert r.vertices.shape == sv.shape and r.faces is b.faces
    w = Weld.of(sv, sf)
    # every copy of a vertex lands where the others do: the seams stay shut
    assert np.array_equal(r.vertices, w.expand(w.reduce(r.vertices)))
    assert np.array_equal(b.bound_vertices, w.expand(w.reduce(b.bound_vertices)))
    f, fw = figures(r), figures(whole)
    assert f["inside"] == 0 and f["nan"] == 0
    # the same garment as the OBJ, so about the same fit (the sweep order differs)
    assert abs(f["stretch_p99"] - fw["stretch_p99"]) < 0.03
    assert f["cusp_share"] < 2 * fw["cusp_share"] + 0.005
    # sequences carry the warm start through the merge
    frames = np.stack([redress.read_mesh(DATA / "rest.obj").vertices, pose.vertices])
    for res in b.dress_sequence(frames):
        assert np.array_equal(res.vertices, w.expand(w.reduce(res.vertices)))


def test_pieces_of_a_soup_are_the_meshs_pieces() -> None:
    g = redress.read_mesh(DATA / "female_sportsuit01.obj")
    whole = bind_pieces(g, DATA / "rest.obj")
    soup = bind_pieces(_soup(g), DATA / "rest.obj")
    assert len(soup.order) == len(whole.order) == 2


def test_body_split_at_every_corner_is_dressed_as_closed() -> None:
    # An STL body: without the merge every edge is a border ("not closed" warned) and
    # inside/outside at edges and corners rests on single-triangle normals.
    rest = redress.read_mesh(DATA / "rest.obj")
    pose = redress.read_mesh(DATA / "fight01.obj")
    g = redress.read_mesh(DATA / "female_sportsuit01.obj")
    rv, rf = _soup(rest)
    pv = pose.vertices[rest.faces].reshape(-1, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = redress.bind(g, (rv, rf))
    r = b.dress(pv)
    assert r.body_vertices.shape == pv.shape
    whole = redress.bind(g, rest).dress(pose)
    mask = np.load(DATA / "fight01_selfcontact.npy")
    f = figures_for_vertices(r.vertices, b, pose.vertices, pose.faces, mask, pinched=r.pinched)
    fw = figures(whole, mask)
    assert f["inside"] == 0 and f["crossing_edges"] == 0
    assert abs(f["stretch_p99"] - fw["stretch_p99"]) < 0.01
    with pytest.raises(redress.MeshMismatchError, match="vertices"):
        b.dress(pose.vertices)  # the merged count is the binding's business, not the caller's


def test_position_adjust_keeps_the_copies_of_a_soup_together() -> None:
    g = redress.read_mesh(DATA / "female_sportsuit01.obj")
    sv, sf = _soup(g)
    out, rep = redress.position_adjust(1.05 * sv, sv, sf, max_passes=300)
    w = Weld.of(sv, sf)
    assert np.array_equal(out, w.expand(w.reduce(out)))
    e = np.unique(np.sort(w.connected_faces()[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1),
                  axis=0)
    s = np.linalg.norm(out[e[:, 0]] - out[e[:, 1]], axis=1) / np.linalg.norm(
        sv[e[:, 0]] - sv[e[:, 1]], axis=1) - 1.0
    assert rep["residual"] < 0.01 and s.max() <= 0.01 + rep["residual"] + 1e-9


def test_cli_glb_garment_with_uv_seams_comes_out_shut(tmp_path: Path) -> None:
    # trimesh splits the OBJ's vertices at its UV seams when it writes a GLB (1957 for 1797)
    import trimesh
    from redress.cli import main

    glb = tmp_path / "garment.glb"
    trimesh.load(DATA / "female_sportsuit01.obj", process=True).export(glb)
    g = redress.read_mesh(glb)
    w = Weld.of(g.vertices, g.faces)
    assert w is not None and len(w.first) < len(g.vertices)
    out = tmp_path / "dressed.glb"
    assert main(["dress", "--garment", str(glb), "--body-rest", str(DATA / "rest.obj"),
                 "--body-posed", str(DATA / "fight01.obj"), "--output", str(out),
                 "--drape-steps", "1"]) == 0
    r = redress.read_mesh(out)
    assert r.vertices.shape == g.vertices.shape
    gap = np.linalg.norm(r.vertices - w.expand(w.reduce(r.vertices)), axis=1)
    assert gap.max() < 1e-6  # float32 in the file


def test_the_grid_check_before_the_pair_search_never_misses_a_pair() -> None:
    """The eight shifted grids that spare most binds the pair search (and its scipy import)
    answer "maybe" whenever two points are within reach, checked by brute force."""
    from redress.weld import _may_have_near_pairs
    from scipy.spatial.distance import pdist

    r = 1e-3
    rng = np.random.default_rng(7)
    for trial in range(200):
        pts = rng.uniform(0.0, 0.05, (60, 3))
        if trial % 2:
            # Plant a pair within reach, in any direction, anywhere against the grid.
            d = rng.normal(size=3)
            pts[1] = pts[0] + d / np.linalg.norm(d) * r * rng.uniform(0.0, 1.0)
        near = pdist(pts).min() <= r
        if near:
            assert _may_have_near_pairs(pts, r), trial
    lattice = np.stack(np.meshgrid(*[np.arange(8) * 10 * r] * 3), -1).reshape(-1, 3)
    assert not _may_have_near_pairs(lattice + 0.3 * r, r)


def test_a_near_copy_is_still_merged() -> None:
    g = redress.read_mesh(DATA / "female_sportsuit01.obj")
    v = np.vstack([g.vertices, g.vertices[:1] + 1e-7])
    f = np.vstack([g.faces, [[len(g.vertices), 1, 2]]])
    w = Weld.of(v, f)
    assert w is not None and w.inverse[-1] == w.inverse[0]
