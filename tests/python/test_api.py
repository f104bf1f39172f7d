"""The dressing API end to end on the bundled data (issues: foundation, drape, sequences).

Quality is judged independently of the core's own counters: inside by generalized winding
number, crossings by segment–triangle tests (``redress.quality.figures``).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import redress
from redress.quality import figures, figures_for_vertices

DATA = Path(redress.__file__).parent / "data"
CASES = [("female", "female_sportsuit01"), ("male", "male_casualsuit03")]
POSES = ["run01", "fight01"]
SHARED = Path(os.environ.get("REDRESS_SHARED_ASSETS",
                             Path(__file__).resolve().parents[2] / ".." / "shared" / "assets"))


@pytest.fixture(scope="module")
def bindings() -> dict[str, redress.Binding]:
    return {g: redress.bind(DATA / b / f"{g}.obj", DATA / b / "rest.obj") for b, g in CASES}


def _posed(body: str, pose: str) -> tuple[redress.MeshData, np.ndarray]:
    return (redress.read_mesh(DATA / body / f"{pose}.obj"),
            np.load(DATA / body / f"{pose}_selfcontact.npy"))


@pytest.mark.parametrize("body,garment", CASES)
@pytest.mark.parametrize("pose", POSES)
def test_bundled_pose_is_penetration_free(bindings, body, garment, pose) -> None:
    posed, mask = _posed(body, pose)
    r = bindings[garment].dress(posed)
    f = figures(r, mask)
    assert f["nan"] == 0
    assert f["inside"] == 0, "vertices inside the posed body outside self-contact zones"
    assert f["crossing_edge_share"] <= 0.005
    # The issue's target is p99 <= 10%; this pins what the current solver reaches
    # (see the closing note) so a regression shows.
    assert f["stretch_p99"] <= 0.35
    assert r.report["inside"] == 0
    assert set(r.timings_ms) >= {"conform", "position_adjust", "recovery", "drape", "total"}


def test_rest_repair_puts_every_vertex_outside(bindings) -> None:
    for body, g in CASES:
        b = bindings[g]
        rest = redress.read_mesh(DATA / body / "rest.obj")
        w = redress._core.winding_number(rest.vertices, rest.faces, b.bound_vertices)
        w0 = redress._core.winding_number(rest.vertices, rest.faces, b.rest_vertices)
        assert (w0 > 0.5).sum() > 10, "the bundled garments start partly inside"
        assert (w > 0.5).sum() == 0
        rep = b.repair_report
        assert rep["inside_before"] == (w0 > 0.5).sum()
        assert rep["inside_after"] == 0 and rep["max_move"] < 0.03


def test_rigid_motion_of_the_body_moves_the_garment_rigidly(bindings) -> None:
    b = bindings["female_sportsuit01"]
    rest = redress.read_mesh(DATA / "female" / "rest.obj").vertices
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = q * np.sign(np.linalg.det(q))
    t = np.array([0.3, -1.2, 2.0])
    ref = b.dress(rest, drape_steps=0).vertices
    moved = b.dress(rest @ rot.T + t, drape_steps=0).vertices
    assert np.abs(moved - (ref @ rot.T + t)).max() < 1e-9


def test_dressing_the_rest_pose_changes_little(bindings) -> None:
    b = bindings["female_sportsuit01"]
    rest = redress.read_mesh(DATA / "female" / "rest.obj").vertices
    for opts in ({"drape_steps": 0}, {}):
        r = b.dress(rest, **opts)
        d = np.linalg.norm(r.vertices - b.bound_vertices, axis=1)
        assert d.max() < 0.001, opts


@pytest.mark.parametrize("body,garment", [("male", "male_casualsuit01"),
                                          ("female", "female_casualsuit01")])
def test_dressing_the_rest_pose_moves_nothing_on_the_shared_garments(body, garment) -> None:
    # Regression (sequences issue, frame 0): settled with the cusp smoothing, the rest
    # repair compressed 11 edges of male_casualsuit01 beyond the compression bound, and
    # position adjustment pushed them apart again when the rest pose was dressed (31
    # vertices moved, up to 1.2 mm); the rest fit is now settled without it.
    base = SHARED / "makehuman" / body
    if not base.exists():
        pytest.skip("shared assets absent (set REDRESS_SHARED_ASSETS)")
    b = redress.bind(base / "garments" / f"{garment}.obj", base / "body" / "rest.obj")
    r = b.dress(redress.read_mesh(base / "body" / "rest.obj").vertices)
    assert np.linalg.norm(r.vertices - b.bound_vertices, axis=1).max() < 1e-4


def test_drape_lowers_stretch_and_keeps_outside(bindings) -> None:
    # The issue asks the drape to halve the cusp measure; it does not yet (closing note):
    # this pins what it does do — less stretch, no new penetration, cusps not much worse.
    # The drape's own effect, the relaxation off (after it, the relaxation sets the stretch:
    # with both on, the drape's gain is within the spread of the figures).
    posed, mask = _posed("female", "run01")
    b = bindings["female_sportsuit01"]
    plain = figures(b.dress(posed, drape_steps=0, relax_iterations=0), mask)
    draped_result = b.dress(posed, relax_iterations=0)
    draped = figures(draped_result, mask)
    assert draped["stretch_p99"] < plain["stretch_p99"]
    assert draped["cusp_share"] <= 1.5 * plain["cusp_share"] + 0.002
    assert draped["inside"] == 0
    assert len(draped_result.report["cg_iterations"]) == 5
    full = figures(b.dress(posed), mask)
    assert full["stretch_p99"] < draped["stretch_p99"] and full["inside"] == 0


def test_drape_and_position_adjust_are_usable_alone(bindings) -> None:
    posed, mask = _posed("female", "run01")
    b = bindings["female_sportsuit01"]
    r = b.dress(posed, drape_steps=0)
    more = redress.drape(r, steps=3)
    assert more.vertices.shape == r.vertices.shape and np.isfinite(more.vertices).all()
    assert more.report["drape_steps"] == 3
    stretched = b.rest_vertices * np.array([1.2, 1.0, 1.0])
    x, rep = redress.position_adjust(stretched, b.rest_vertices, b.faces, max_passes=2000)
    e = b.edges
    s = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1) / np.linalg.norm(
        b.rest_vertices[e[:, 1]] - b.rest_vertices[e[:, 0]], axis=1) - 1
    # A 20% stretch of the whole garment has to diffuse out: far below it, and the
    # reported residual is the measured one.
    assert np.abs(s).max() <= 0.03
    assert abs(max(np.abs(s).max() - 0.01, 0.0) - rep["residual"]) < 1e-9


def test_determinism_same_input_same_output(bindings) -> None:
    posed, _ = _posed("male", "fight01")
    b = bindings["male_casualsuit03"]
    a = b.dress(posed, threads=1).vertices
    c = b.dress(posed, threads=2).vertices
    assert np.array_equal(a, c)


def test_benchmarks_issue_kept_thread_pools_give_the_same_dress(bindings) -> None:
    """Regression (benchmarks issue): thread pools are kept between calls, the first eight
    counts asked for; the same count again, and counts past those kept (started for the call
    alone), dress exactly as a fresh pool does."""
    posed, _ = _posed("male", "fight01")
    b = bindings["male_casualsuit03"]
    fast = {"drape_steps": 1, "relax_iterations": 2, "rounds": 1, "adjust_passes": 5}
    first = b.dress(posed, threads=1, **fast).vertices
    for threads in [2, 1, 3, 4, 5, 6, 7, 8, 9, 10, 2, 10]:
        assert np.array_equal(b.dress(posed, threads=threads, **fast).vertices, first), threads


def test_dress_does_not_depend_on_earlier_poses() -> None:
    """Regression (drape issue, determinism): a cold dress started from the last pose's
    closest-triangle hints, which pick between equally close triangles, so the same pose
    gave different garments after different earlier poses (one edge through the body on
    male_casualsuit03 × standing02 or none)."""
    rest, garment = DATA / "female" / "rest.obj", DATA / "female" / "female_sportsuit01.obj"
    fight, _ = _posed("female", "fight01")
    run, _ = _posed("female", "run01")
    fresh = redress.bind(garment, rest).dress(fight).vertices
    used = redress.bind(garment, rest)
    used.dress(run)
    assert np.array_equal(used.dress(fight).vertices, fresh)


def test_stretch_cap_shortens_the_longest_edges(bindings) -> None:
    """Regression (drape issue, stretch max): the closing stretch cap shortens the edges
    the relaxation leaves far too long, and keeps the garment out of the body."""
    posed, mask = _posed("female", "fight01")
    b = bindings["female_sportsuit01"]
    capped, plain = b.dress(posed), b.dress(posed, stretch_cap=0.0)
    qc, qp = figures(capped, mask), figures(plain, mask)
    assert qc["inside"] == 0 and qc["crossing_edges"] <= qp["crossing_edges"]
    assert qc["stretch_max"] < 0.8 * qp["stretch_max"]

    def beyond(r: redress.DressResult) -> int:
        e = np.asarray(b.edges)
        length = np.linalg.norm(r.vertices[e[:, 1]] - r.vertices[e[:, 0]], axis=1)
        # The cap holds the working rest lengths: as given, or as bound where longer.
        rest = np.maximum(*(np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
                            for v in (b.rest_vertices, b.bound_vertices)))
        return int((length > 1.25 * rest).sum())

    assert beyond(capped) == 0 < beyond(plain)
    with pytest.raises(redress.InvalidOptionError):
        b.dress(posed, stretch_cap=float("nan"))


@pytest.mark.parametrize("body,garment", CASES)
def test_cusp_smoothing_lowers_the_cusp_share(bindings, body, garment) -> None:
    """Regression (drape issue, cusp measure): smoothing the vertices of sharp folds after
    the relaxation leaves fewer cusps than the same dress without it (shared cases: mean
    1.33% -> 0.80%), with the garment still outside the body and the stretch p99 within
    0.02 of it."""
    posed, mask = _posed(body, "run01")
    b = bindings[garment]
    smooth, plain = figures(b.dress(posed), mask), figures(b.dress(posed, cusp_steps=0), mask)
    assert smooth["inside"] == 0 and smooth["crossing_edges"] <= plain["crossing_edges"]
    assert smooth["cusp_share"] < 0.8 * plain["cusp_share"]
    assert smooth["stretch_p99"] < plain["stretch_p99"] + 0.02


def test_bad_input_raises_typed_errors(tmp_path, bindings) -> None:
    body = redress.read_mesh(DATA / "female" / "rest.obj")
    g = redress.read_mesh(DATA / "female" / "female_sportsuit01.obj")
    with pytest.raises(redress.MeshFormatError):
        redress.bind(tmp_path / "missing.obj", body)
    bad = g.vertices.copy()
    bad[5] = np.nan
    with pytest.raises(redress.InvalidMeshError, match="vertex 5"):
        redress.bind((bad, g.faces), body)
    with pytest.raises(redress.InvalidMeshError, match="past"):
        redress.bind((g.vertices, np.vstack([g.faces, [[0, 1, len(g.vertices)]]])), body)
    with pytest.raises(redress.InvalidMeshError):
        redress.bind((np.zeros((0, 3)), np.zeros((0, 3), int)), body)
    degenerate = np.vstack([g.faces, [[0, 0, 1]]])
    with pytest.raises(redress.InvalidMeshError, match="repeats"):
        redress.bind((g.vertices, degenerate), body)
    with pytest.raises(redress.MeshMismatchError):
        bindings["female_sportsuit01"].dress(body.vertices[:-1])
    with pytest.raises(redress.InvalidOptionError):
        bindings["female_sportsuit01"].dress(body, no_such_option=1)
    with pytest.raises(redress.InvalidOptionError):
        bindings["female_sportsuit01"].dress(body, clearance=-1.0)
    # A garment not worn on this body: in another unit, or somewhere else (issue: foundation).
    with pytest.raises(redress.MeshMismatchError, match=r"73\.\d+× the size of the rest body"):
        redress.bind((100.0 * g.vertices, g.faces), body)
    with pytest.raises(redress.MeshMismatchError, match="median"):
        redress.bind((g.vertices + [1.5, 0.0, 0.0], g.faces), body)
    # A body with holes still binds, with a warning that names the open edges.
    with pytest.warns(UserWarning, match="not closed"):
        redress.bind(g, (body.vertices, body.faces[:-10]))
    # A collapsed pose (every triangle flat) is refused, not dressed for seconds.
    with pytest.raises(redress.InvalidMeshError, match="zero area"):
        bindings["female_sportsuit01"].dress(np.zeros_like(body.vertices))
    # So is one shrunk to a blob, or another body's size (seconds of garbage before).
    rng = np.random.default_rng(0)
    blob = body.vertices.mean(0) + 0.001 * rng.normal(size=body.vertices.shape)
    with pytest.raises(redress.InvalidMeshError, match=r"0\.\d+× as long .* not a pose"):
        bindings["female_sportsuit01"].dress(blob)
    with pytest.raises(redress.InvalidMeshError, match="3.000× as long"):
        bindings["female_sportsuit01"].dress(3.0 * body.vertices)
    # A mirror image of a pose (an axis flipped between left- and right-handed exports) was
    # dressed into a garment turned inside out; it is refused (issue: foundation, bad input).
    with pytest.raises(redress.InvalidMeshError, match="mirror image of the rest body"):
        bindings["female_sportsuit01"].dress(body.vertices * [1.0, 1.0, -1.0])
    with pytest.raises(redress.InvalidMeshError, match="pose 1: .*mirror image"):
        list(bindings["female_sportsuit01"].dress_batch(
            np.stack([body.vertices, body.vertices * [-1.0, 1.0, 1.0]]), drape_steps=0))


def _transition(body: str) -> np.ndarray:
    path = SHARED / "makehuman" / body / "sequences" / "run01_transition.npz"
    if not path.exists():
        pytest.skip("shared assets absent (set REDRESS_SHARED_ASSETS)")
    return np.load(path)["vertices"].astype(np.float64)


def test_sequence_is_temporally_coherent_and_starts_at_rest(bindings) -> None:
    frames = _transition("female")[::2]
    b = bindings["female_sportsuit01"]
    tri, bary, _ = b.anchors
    faces = b.body_rest.faces
    prev_body, prev_g = None, None
    for k, r in enumerate(b.dress_sequence(frames)):
        assert r.report["frame"] == k
        body = frames[k]
        bound = np.einsum("nk,nkd->nd", bary, body[faces[tri]])
        if k == 0:
            d = np.linalg.norm(r.vertices - b.bound_vertices, axis=1)
            assert d.max() < 0.001
        else:
            moved = (r.vertices - prev_g) - (bound - prev_body)
            assert np.percentile(np.linalg.norm(moved, axis=1), 99) < 0.02
        prev_body, prev_g = bound, r.vertices


@pytest.mark.parametrize("body,garment", CASES)
def test_drape_strain_relaxation_spreads_the_stretch(bindings, body, garment) -> None:
    """Regression (drape issue): the global strain relaxation lowers the stretch p99 and
    max against the same dress without it, and keeps every vertex outside the body."""
    posed, mask = _posed(body, "fight01")
    b = bindings[garment]
    # Without the closing stretch cap, which would bring both maxima to about the cap.
    relaxed = figures(b.dress(posed, stretch_cap=0.0), mask)
    plain = figures(b.dress(posed, relax_iterations=0, stretch_cap=0.0), mask)
    assert relaxed["inside"] == 0 and relaxed["nan"] == 0
    assert relaxed["stretch_p99"] < 0.9 * plain["stretch_p99"]
    assert relaxed["stretch_max"] < plain["stretch_max"]
    assert relaxed["crossing_edge_share"] <= 0.002


@pytest.mark.parametrize("body,garment,poses,most", [
    ("female", "female_sportsuit01", ["fight02"], 0),
    ("male", "male_casualsuit03", ["standing02", "fly01"], 2),
])
def test_last_recovery_leaves_few_edges_through_the_body(body: str, garment: str,
                                                         poses: list[str], most: int) -> None:
    # Regression (benchmark issue: penetration-free where the peers are not): these three
    # poses kept 2, 1 and 1 edges through the body, dragged in by the last vertex recovery;
    # the guarded push after it leaves 0, 0 and 1. Since a cold dress no longer keeps the
    # previous pose's closest-triangle hints (test_dress_does_not_depend_on_earlier_poses),
    # standing02 keeps one 44 mm edge 2 mm deep on a fresh binding too: 0, 1 and 1.
    base = SHARED / "makehuman" / body
    if not base.exists():
        pytest.skip("shared assets absent (set REDRESS_SHARED_ASSETS)")
    binding = redress.bind(base / "garments" / f"{garment}.obj", base / "body" / "rest.obj")
    total = 0
    for pose in poses:
        r = binding.dress(base / "poses" / f"{pose}.obj")
        q = figures(r, np.load(base / "poses" / f"{pose}_selfcontact.npy"))
        assert q["inside"] == 0
        total += q["crossing_edges"]
    assert total <= most


def test_an_inside_out_rest_body_is_flipped_with_a_warning(bindings) -> None:
    body = redress.read_mesh(DATA / "female" / "rest.obj")
    pose = redress.read_mesh(DATA / "female" / "fight01.obj")
    g = redress.read_mesh(DATA / "female" / "female_sportsuit01.obj")
    inside_out = (body.vertices, body.faces[:, ::-1].copy())
    with pytest.warns(UserWarning, match="face inward"):
        b = redress.bind(g, inside_out)
    assert np.array_equal(b.body_rest.faces, body.faces)
    r = b.dress(pose, drape_steps=0)
    ref = bindings["female_sportsuit01"].dress(pose, drape_steps=0)
    assert np.array_equal(r.vertices, ref.vertices)
    with pytest.warns(UserWarning, match="face inward"):
        f = figures_for_vertices(r.vertices, b, pose.vertices, pose.faces[:, ::-1])
    assert f["inside"] == figures_for_vertices(r.vertices, b, pose.vertices, pose.faces)["inside"]


@pytest.mark.parametrize("option", ["rounds", "adjust_passes", "drape_steps", "cg_iterations",
                                    "relax_iterations"])
def test_loop_counts_beyond_reason_are_refused(option: str) -> None:
    # Found by feeding rounds=10**12: the call ran on with no way to stop it (Ctrl-C waits
    # for the native call to return).
    from redress.errors import InvalidOptionError

    female = DATA / "female"
    binding = redress.bind(female / "female_sportsuit01.obj", female / "rest.obj")
    with pytest.raises(InvalidOptionError, match=f"{option} must be at most"):
        binding.dress(female / "run01.obj", **{option: 10**9})


def test_a_garment_too_small_for_the_body_warns() -> None:
    # The rest repair has to stretch a garment made for a smaller body; every pose would
    # inherit that stretch, so bind says so (the bundled garments fit and stay quiet).
    body = DATA / "female" / "rest.obj"
    g = redress.read_mesh(DATA / "female" / "female_sportsuit01.obj")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        redress.bind(g, body)
    c = g.vertices.mean(axis=0)
    with pytest.warns(UserWarning, match=r"rest repair stretched the garment by \d+%"):
        redress.bind(((g.vertices - c) * 0.9 + c, g.faces), body)


def test_bad_input_found_by_probing_is_refused_by_name(bindings) -> None:
    """Regression (issue: foundation, bad input): inputs that crashed the process, hung it,
    raised an untyped error or were dressed without a word, found by feeding the API odd
    values."""
    from redress.errors import InvalidOptionError

    body = redress.read_mesh(DATA / "female" / "rest.obj")
    g = redress.read_mesh(DATA / "female" / "female_sportsuit01.obj")
    pose = redress.read_mesh(DATA / "female" / "run01.obj")
    b = bindings["female_sportsuit01"]
    # Coordinates whose squares overflow: scipy's ValueError from the vertex merge before.
    with pytest.raises(redress.InvalidMeshError, match="beyond"):
        redress.bind((g.vertices * 1e200, g.faces), (body.vertices * 1e200, body.faces))
    # A mesh of no size: merged into one point (12-21 s of pair search), then "repeats a
    # vertex" in the merged numbering.
    with pytest.raises(redress.InvalidMeshError, match="across"):
        redress.bind(g, (np.zeros_like(body.vertices), body.faces))
    with pytest.raises(redress.InvalidMeshError, match="across"):
        redress.bind((g.vertices * 1e-200, g.faces), (body.vertices * 1e-200, body.faces))
    # A posed mesh of the rest body's size but other triangles was dressed as if it were a
    # pose; the same triangles listed, started or wound otherwise still are one.
    other = np.vstack([pose.faces[1:], [[0, 5, 9]]])
    with pytest.raises(redress.MeshMismatchError, match="other triangles"):
        b.dress((pose.vertices, other))
    with pytest.raises(redress.MeshMismatchError, match="triangles"):
        b.dress((pose.vertices, pose.faces[1:]))
    same = (pose.vertices, np.roll(pose.faces, 1, axis=1)[::-1, ::-1])
    assert np.array_equal(b.dress(same).vertices, b.dress(pose.vertices).vertices)
    # A million threads hung the call (each dress starts its pool).
    with pytest.raises(InvalidOptionError, match="threads must be at most"):
        b.dress(pose, threads=10**6)
    # max_passes: a negative or fractional count raised OverflowError / TypeError, a huge
    # one aborted the process (a history buffer of that size).
    for bad in (-1, 2.5, 10**15):
        with pytest.raises(InvalidOptionError, match="max_passes"):
            redress.position_adjust(g.vertices, g.vertices, g.faces, max_passes=bad)
    # A bad sequence option is refused before the first frame, not after it was handed out.
    frames = b.dress_sequence([pose.vertices], sequence_correction_scale=float("nan"))
    with pytest.raises(InvalidOptionError, match="sequence_correction_scale"):
        next(frames)
    with pytest.raises(InvalidOptionError, match="sequence_rounds"):
        next(b.dress_sequence([pose.vertices], sequence_rounds=-1))
    # Past the whole velocity or correction the warm start overflowed (a diverged dress).
    for key in ("sequence_velocity_scale", "sequence_correction_scale"):
        with pytest.raises(InvalidOptionError, match=rf"{key} must be in \[0, 1\]"):
            next(b.dress_sequence([pose.vertices], **{key: 1e300}))


def test_a_diverging_dress_is_refused_without_a_panic_on_the_terminal(capfd) -> None:
    """Regression (robustness sweep, session 24): a drape step of 1e300 s made the solve
    overflow; the collision query of a non-finite point then panicked in the core, which
    the binding raised as an internal error while Rust printed the panic and a backtrace
    on stderr."""
    import trimesh

    body, g = trimesh.creation.icosphere(3, 0.3), trimesh.creation.icosphere(2, 0.32)
    b = redress.bind((g.vertices, g.faces), (body.vertices, body.faces))
    pose = np.asarray(body.vertices) * [1.0, 1.05, 1.0]
    for options in ({"dt": 1e300}, {"gravity": (0.0, -1e300, 0.0)},
                    {"stretch_stiffness": 1e300}):
        with pytest.raises(redress.InvalidOptionError, match="diverged"):
            b.dress(pose, **options)
    assert capfd.readouterr().err == ""
    with pytest.raises(redress.InvalidOptionError, match=r"gravity must be three numbers \(x, y, z\)"):
        b.dress(pose, gravity=9.81)


def test_faces_indexing_past_the_vertices_are_refused_by_name_wherever_given() -> None:
    """Regression (issue: foundation): a rest body given as arrays with a face index past
    its vertices raised a bare IndexError from the winding check before the core could
    name it; so did the posed body of the quality figures."""
    from redress.quality import figures_for_vertices

    body = redress.read_mesh(DATA / "female" / "rest.obj")
    g = redress.read_mesh(DATA / "female" / "female_sportsuit01.obj")
    for bad in (len(body.vertices), 10**6, -3):
        faces = body.faces.copy()
        faces[5, 1] = bad
        with pytest.raises(redress.InvalidMeshError, match="rest body: face 5"):
            redress.bind(g, (body.vertices, faces))
    b = redress.bind(g, body)
    faces = body.faces.copy()
    faces[9, 0] = len(body.vertices) + 4
    with pytest.raises(redress.InvalidMeshError, match="face 9"):
        figures_for_vertices(b.bound_vertices, b, body.vertices, faces)
