"""USD point caches: the ASCII writer checked by Pixar's own reader and validators."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from redress.errors import InvalidMeshError, MeshFormatError, MeshMismatchError
from redress.io import UsdaWriter, read_frames, read_mesh, read_usd_frames, write_usda
from redress.io.usd import usd_identifier

DATA = Path(__file__).resolve().parents[2] / "python" / "redress" / "data" / "female"
FACES = np.array([[0, 1, 2], [0, 2, 3]])


def _frames(k: int = 5, n: int = 4, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(k, n, 3))


def test_usda_read_back_by_pixar_usd(tmp_path: Path) -> None:
    """Every frame's points, the triangles, the UVs, the extents and the layer's timing
    and unit as USD itself reads them (the bundled garment, which has UVs)."""
    pxr = pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdValidation

    g = read_mesh(DATA / "female_sportsuit01.obj")
    frames = np.stack([g.vertices + [0.0, 0.01 * k, 0.0] for k in range(4)])
    path = tmp_path / "shirt.usda"
    write_usda(path, frames, g.faces, fps=30, meters_per_unit=0.01, texcoords=g.texcoords,
               face_texcoords=g.face_texcoords, name="female_sportsuit01")
    stage = Usd.Stage.Open(str(path))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 3)
    assert stage.GetTimeCodesPerSecond() == 30
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    mesh = UsdGeom.Mesh(stage.GetDefaultPrim())
    assert mesh.GetPath() == pxr.Sdf.Path("/female_sportsuit01")
    np.testing.assert_array_equal(np.asarray(mesh.GetFaceVertexCountsAttr().Get()), 3)
    np.testing.assert_array_equal(np.asarray(mesh.GetFaceVertexIndicesAttr().Get()),
                                  g.faces.ravel())
    assert list(mesh.GetPointsAttr().GetTimeSamples()) == [0, 1, 2, 3]
    for k in range(4):
        pts = np.asarray(mesh.GetPointsAttr().Get(k))
        np.testing.assert_array_equal(pts, frames[k].astype(np.float32))
        ext = np.asarray(mesh.GetExtentAttr().Get(k))
        np.testing.assert_array_equal(ext, [pts.min(axis=0), pts.max(axis=0)])
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.GetInterpolation() == "faceVarying"
    np.testing.assert_array_equal(np.asarray(st.GetIndices()), g.face_texcoords.ravel())
    np.testing.assert_allclose(np.asarray(st.Get()), g.texcoords, atol=1e-7)
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    assert not errors, [e.GetMessage() for e in errors]
    np.testing.assert_array_equal(read_usd_frames(path), frames.astype(np.float32))


def test_usda_body_frames_read_as_a_sequence(tmp_path: Path) -> None:
    pytest.importorskip("pxr")
    fr = _frames()
    write_usda(tmp_path / "body.usd", fr, FACES)
    seq = read_frames(tmp_path / "body.usd", n_vertices=4)
    assert len(seq) == 5
    np.testing.assert_allclose(np.stack(list(seq)), fr, atol=1e-6)
    with pytest.raises(MeshMismatchError, match="5"):
        read_frames(tmp_path / "body.usd", n_vertices=5)
    write_usda(tmp_path / "one.usda", fr[0], FACES)  # a single mesh: one frame
    assert len(read_frames(tmp_path / "one.usda")) == 1


def test_usda_layer_text(tmp_path: Path) -> None:
    """The layer as text (no USD library needed): header, one time sample per frame."""
    p = tmp_path / "a.usda"
    with UsdaWriter(p, FACES, fps=25, name="3d shirt-v2") as w:
        for v in _frames(k=3):
            w.append(v)
    text = p.read_text()
    assert text.startswith("#usda 1.0\n(")
    for line in ('defaultPrim = "_3d_shirt_v2"', "endTimeCode = 2", "timeCodesPerSecond = 25",
                 'upAxis = "Y"', 'def Mesh "_3d_shirt_v2"', "faceVertexIndices = [0, 1, 2, 0, 2, 3]"):
        assert line in text, line
    body = text.split("points.timeSamples = {")[1]
    assert [ln.split(":")[0].strip() for ln in body.splitlines() if ": [(" in ln] == ["0", "1", "2"]
    assert usd_identifier("") == "garment" and usd_identifier("ok_1") == "ok_1"


def test_usda_writer_refuses_bad_frames_and_leaves_nothing(tmp_path: Path) -> None:
    p = tmp_path / "x.usda"
    w = UsdaWriter(p, FACES)
    with pytest.raises(MeshMismatchError, match="frame 0"):
        w.append(np.zeros((3, 3)))  # face index 3 past the vertices
    bad = np.zeros((4, 3))
    bad[2, 1] = np.nan
    with pytest.raises(InvalidMeshError, match="frame 0 is not finite"):
        w.append(bad)
    w.close()  # no frame: no file
    assert not list(tmp_path.iterdir())
    with pytest.raises(RuntimeError), UsdaWriter(p, FACES):
        raise RuntimeError
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="positive"):
        UsdaWriter(p, FACES, fps=0)
    with pytest.raises(MeshMismatchError):
        write_usda(p, np.zeros((0, 4, 3)), FACES)
    assert not list(tmp_path.iterdir())


def test_reading_usd_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(MeshFormatError, match="not found"):
        read_usd_frames(tmp_path / "missing.usd")
    write_usda(tmp_path / "a.usda", _frames(k=2), FACES)
    monkeypatch.setitem(sys.modules, "pxr", None)  # as without usd-core
    with pytest.raises(MeshFormatError, match="pip install usd-core"):
        read_usd_frames(tmp_path / "a.usda")
    monkeypatch.undo()
    pytest.importorskip("pxr")
    (tmp_path / "junk.usda").write_text("not a layer\n")
    with pytest.raises(MeshFormatError, match="junk.usda"):
        read_usd_frames(tmp_path / "junk.usda")
    (tmp_path / "empty.usda").write_text('#usda 1.0\n\ndef Xform "x"\n{\n}\n')
    with pytest.raises(MeshFormatError, match="no Mesh"):
        read_usd_frames(tmp_path / "empty.usda")


def test_usd_mesh_round_trip_and_polygons(tmp_path: Path) -> None:
    """A garment written by ``write_mesh`` reads back with its triangles and UVs; a USD
    mesh of quads (authored with USD itself, UVs per vertex) is split into fans."""
    pytest.importorskip("pxr")
    from pxr import Sdf, Usd, UsdGeom, Vt
    from redress.io import write_mesh

    g = read_mesh(DATA / "female_sportsuit01.obj")
    write_mesh(tmp_path / "g.usda", g.vertices, template=g, meters_per_unit=0.01)
    back = read_mesh(tmp_path / "g.usda")
    np.testing.assert_allclose(back.vertices, g.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, g.faces)
    np.testing.assert_array_equal(back.face_texcoords, g.face_texcoords)
    np.testing.assert_allclose(back.texcoords, g.texcoords, atol=1e-7)

    stage = Usd.Stage.CreateNew(str(tmp_path / "quads.usda"))
    m = UsdGeom.Mesh.Define(stage, "/grid")
    pts = [(x, y, 0.0) for y in range(3) for x in range(3)]
    quads = [(0, 1, 4, 3), (1, 2, 5, 4), (3, 4, 7, 6), (4, 5, 8, 7)]
    m.CreatePointsAttr(pts)
    m.CreateFaceVertexCountsAttr([4] * 4)
    m.CreateFaceVertexIndicesAttr([i for q in quads for i in q])
    st = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                              UsdGeom.Tokens.vertex)
    st.Set(Vt.Vec2fArray([(x / 2, y / 2) for x, y, _ in pts]))
    stage.GetRootLayer().Save()
    q = read_mesh(tmp_path / "quads.usda")
    expect = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    np.testing.assert_array_equal(q.faces, expect)
    np.testing.assert_array_equal(q.face_texcoords, expect)
    np.testing.assert_allclose(q.texcoords[q.faces[5]], np.asarray(pts)[q.faces[5], :2] / 2)


def test_dress_and_batch_write_usd(tmp_path: Path) -> None:
    """``redress dress --output OUT.usda`` and ``redress batch --format usda``: the positions
    of the OBJ route (to float32); garment and bodies given as USD dress alike (their
    positions rounded to float32 on the way in, a few vertices move)."""
    pytest.importorskip("pxr")
    from redress.cli import main
    from redress.io import write_mesh

    fast = ["--drape-steps", "0", "--relax-iterations", "0"]
    garment, rest, run = (DATA / f"{n}.obj" for n in ("female_sportsuit01", "rest", "run01"))
    args = ["dress", "--garment", str(garment), "--body-rest", str(rest), "--body-posed",
            str(run), *fast]
    assert main([*args, "--output", str(tmp_path / "out.usda")]) == 0
    assert main([*args, "--output", str(tmp_path / "out.obj")]) == 0
    a, b = read_mesh(tmp_path / "out.usda"), read_mesh(tmp_path / "out.obj")
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)
    np.testing.assert_array_equal(a.face_texcoords, b.face_texcoords)
    assert main(["batch", "--garment", str(garment), "--body-rest", str(rest), "--poses",
                 str(run), "--output", str(tmp_path / "batch"), "--format", "usda", *fast,
                 "--quiet"]) == 0
    np.testing.assert_allclose(read_mesh(tmp_path / "batch" / "run01.usda").vertices,
                               b.vertices, atol=1e-6)
    for src, name in ((garment, "g"), (rest, "rest"), (run, "run01")):
        m = read_mesh(src)
        write_mesh(tmp_path / f"{name}.usda", m.vertices, template=m)
    assert main(["dress", "--garment", str(tmp_path / "g.usda"), "--body-rest",
                 str(tmp_path / "rest.usda"), "--body-posed", str(tmp_path / "run01.usda"),
                 *fast, "--output", str(tmp_path / "from_usd.obj")]) == 0
    # Inputs rounded to float32 move a few vertices the adjustment passes set apart (8 of
    # 5,391 coordinates by up to 1.2 mm when written); the rest stay within 0.1 mm.
    d = np.linalg.norm(read_mesh(tmp_path / "from_usd.obj").vertices - b.vertices, axis=1)
    assert np.percentile(d, 99) < 1e-4 and d.max() < 5e-3, (np.percentile(d, 99), d.max())


def test_usd_points_are_read_in_world_space(tmp_path: Path) -> None:
    """A mesh under a moved and turned parent is read where a viewer shows it."""
    pytest.importorskip("pxr")
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / "xf.usda"))
    root = UsdGeom.Xform.Define(stage, "/root")
    root.AddTranslateOp().Set(Gf.Vec3d(1.0, 2.0, 3.0))
    root.AddRotateZOp().Set(90.0)
    m = UsdGeom.Mesh.Define(stage, "/root/tri")
    m.CreatePointsAttr([(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.GetRootLayer().Save()
    expect = np.array([[1.0, 3.0, 3.0], [0.0, 2.0, 3.0], [1.0, 2.0, 4.0]])
    np.testing.assert_allclose(read_mesh(tmp_path / "xf.usda").vertices, expect, atol=1e-12)
    np.testing.assert_allclose(read_usd_frames(tmp_path / "xf.usda")[0], expect, atol=1e-12)


def _skinned_strip(path: Path) -> np.ndarray:
    """A UsdSkel 'leg': a strip of 8 points bound to a hip and a knee joint (the knee 1 m
    up), an animation that turns the knee 90° about z at time 1, and a 3-point 'eye' mesh
    beside it. Returns the strip's rest points."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdSkel.Root.Define(stage, "/char")
    skel = UsdSkel.Skeleton.Define(stage, "/char/skel")
    joints = ["hip", "hip/knee"]
    knee = Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))
    skel.CreateJointsAttr(joints)
    skel.CreateBindTransformsAttr([Gf.Matrix4d(1), knee])
    skel.CreateRestTransformsAttr([Gf.Matrix4d(1), knee])
    anim = UsdSkel.Animation.Define(stage, "/char/skel/anim")
    anim.CreateJointsAttr(joints)
    turn = Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), 90).GetQuat())
    for t, q in ((0, Gf.Quatf(1, 0, 0, 0)), (1, turn)):
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([(0, 0, 0), (0, 1, 0)]), t)
        anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0), q]), t)
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([(1, 1, 1), (1, 1, 1)]))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()])
    pts = np.array([(x, y, 0.0) for x in (0.1, -0.1) for y in (0.0, 0.5, 1.5, 2.0)])
    mesh = UsdGeom.Mesh.Define(stage, "/char/leg")
    mesh.CreatePointsAttr([tuple(q) for q in pts])
    mesh.CreateFaceVertexCountsAttr([4, 4, 4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 1).Set([0 if y < 1 else 1 for y in pts[:, 1]])
    binding.CreateJointWeightsPrimvar(False, 1).Set([1.0] * len(pts))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    eye = UsdGeom.Mesh.Define(stage, "/char/eye")
    eye.CreatePointsAttr([(0, 3, 0), (0.1, 3, 0), (0, 3.1, 0)])
    eye.CreateFaceVertexCountsAttr([3])
    eye.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(1)
    stage.GetRootLayer().Save()
    return pts


def test_usdskel_avatar_is_posed_by_its_animation(tmp_path: Path) -> None:
    """Body frames from a UsdSkel avatar: its skinning evaluated at every time code (the
    knee's points turned about the knee), the body picked by its vertex count among the
    meshes, the file left as it was; read as a mesh it is the bind pose."""
    pytest.importorskip("pxr")
    path = tmp_path / "avatar.usda"
    rest = _skinned_strip(path)
    before = path.read_bytes()
    frames = read_frames(path, n_vertices=8)
    assert len(frames) == 2
    np.testing.assert_allclose(frames[0], rest, atol=1e-6)
    turned = rest.copy()
    up = rest[:, 1] >= 1  # (x, y) about the knee (0, 1): (x, y - 1) -> (1 - y, x)
    turned[up, 0], turned[up, 1] = 1.0 - rest[up, 1], 1.0 + rest[up, 0]
    np.testing.assert_allclose(frames[1], turned, atol=1e-6)
    assert path.read_bytes() == before
    np.testing.assert_allclose(read_mesh(path).vertices, rest, atol=1e-7)  # the larger mesh
    assert len(read_frames(path, n_vertices=3)) == 1  # the eye, not animated


def test_sequence_outputs_play_at_the_frames_own_rate(tmp_path: Path) -> None:
    """Body frames from a 30 fps USD layer: without --fps the dressed USD plays at 30 fps
    too (the sequence's JSON says so); --fps still overrides it."""
    pytest.importorskip("pxr")
    from pxr import Usd
    from redress.cli import main

    rest, run = read_mesh(DATA / "rest.obj"), read_mesh(DATA / "run01.obj")
    write_usda(tmp_path / "body.usda", np.stack([rest.vertices, run.vertices]), rest.faces,
               fps=30)
    assert read_frames(tmp_path / "body.usda").fps == 30
    args = ["sequence", "--garment", str(DATA / "female_sportsuit01.obj"), "--body-rest",
            str(DATA / "rest.obj"), "--frames", str(tmp_path / "body.usda"), "--quiet",
            "--drape-steps", "0", "--relax-iterations", "0"]
    for extra, rate in (([], 30), (["--fps", "12"], 12)):
        out = tmp_path / f"g{rate}.usda"
        assert main([*args, "--output", str(out), *extra]) == 0
        assert Usd.Stage.Open(str(out)).GetTimeCodesPerSecond() == rate


def test_redress_inspect_usd(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    from redress.cli import main

    write_usda(tmp_path / "a.usda", _frames(k=3), FACES, fps=25)
    monkeypatch.setitem(sys.modules, "pxr", None)  # without usd-core: one clear error
    assert main(["inspect", str(tmp_path / "a.usda")]) == 2
    assert "usd-core" in capsys.readouterr().err
    monkeypatch.undo()
    pytest.importorskip("pxr")
    assert main(["inspect", str(tmp_path / "a.usda")]) == 0
    out = capsys.readouterr().out
    assert "USD mesh /garment: 4 points, 3 time samples" in out and "3 of 4 vertices, 25 fps" in out
