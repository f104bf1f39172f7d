"""The ``redress`` command line: outputs, reports and one-line errors without partial files."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import redress
from redress.cli import main
from redress.io import read_frames, read_mesh, read_pc2, write_mesh
from redress.io.vertex_uv import seam_split

DATA = Path(redress.__file__).parent / "data" / "female"
GARMENT, REST, RUN = (DATA / f"{n}.obj" for n in ("female_sportsuit01", "rest", "run01"))
FAST = ["--drape-steps", "0"]


def _dress_args(out: Path, garment: Path = GARMENT, posed: Path = RUN, rest: Path = REST):
    return ["dress", "--garment", str(garment), "--body-rest", str(rest),
            "--body-posed", str(posed), "--output", str(out)]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("redress: error: ")
    return err[0]


def test_dress_default_options_keeps_topology_and_uvs(tmp_path: Path, capsys) -> None:
    out, rep = tmp_path / "out.obj", tmp_path / "r.json"
    assert main(_dress_args(out) + ["--report", str(rep)]) == 0
    text, src = out.read_text(), GARMENT.read_text()
    for kw in ("v ", "vt ", "f "):
        assert sum(ln.startswith(kw) for ln in text.splitlines()) == \
            sum(ln.startswith(kw) for ln in src.splitlines()), kw
    g, o = read_mesh(GARMENT), read_mesh(out)
    assert np.array_equal(g.faces, o.faces) and np.array_equal(g.face_texcoords, o.face_texcoords)
    data = json.loads(rep.read_text())
    assert data["timings_ms"]["dress"] > 0 and "total" in data["timings_ms"]["core"]
    assert data["garment"] == "female_sportsuit01" and data["pose"] == "run01"
    assert {"inside", "crossing_edges", "stretch_p99", "clearance_error_mm"} <= set(
        data["figures"])
    assert "moved" in data["repair"] and "inside" in data["report"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.obj", "r.json"]  # no temp left


def test_dress_closing_options_reach_the_core(tmp_path: Path) -> None:
    out, rep = tmp_path / "out.obj", tmp_path / "r.json"
    assert main(_dress_args(out) + ["--report", str(rep)]) == 0
    assert json.loads(rep.read_text())["report"]["cusp_moves"] > 0
    args = _dress_args(out) + ["--report", str(rep), "--cusp-steps", "0", "--stretch-cap", "0"]
    assert main(args) == 0
    assert json.loads(rep.read_text())["report"]["cusp_moves"] == 0


def test_no_crossing_repair_reaches_the_dress_options(tmp_path: Path) -> None:
    # The flag becomes the dress option, and a dress given it runs and reports its count.
    # (On the bundled run01 the repair moves nothing either way: that it acts is checked in
    # tests/python/test_layers.py and crates/redress-core/tests/crossing_repair.rs.)
    from redress.cli import _options, _parser

    out, rep = tmp_path / "out.obj", tmp_path / "r.json"
    args = _dress_args(out) + ["--report", str(rep)]
    assert "crossing_repair" not in _options(_parser().parse_args(args))[1]
    assert _options(_parser().parse_args(args + ["--no-crossing-repair"]))[1] == {
        "crossing_repair": False}
    assert main(args + ["--no-crossing-repair"]) == 0
    assert json.loads(rep.read_text())["report"]["repair_moves"] == 0


def _bad_garment(tmp_path: Path, kind: str) -> Path:
    p = tmp_path / f"{kind}.obj"
    lines = GARMENT.read_text().splitlines()
    if kind == "garbage":
        p.write_text("this is not an obj file\n\x00\x01 garbage\n")
    elif kind == "nan":
        i = next(k for k, ln in enumerate(lines) if ln.startswith("v "))
        lines[i] = "v nan 0.1 0.2"
        p.write_text("\n".join(lines) + "\n")
    elif kind == "empty":
        p.write_text("")
    elif kind == "past":
        lines.append("f 1 2 999999")
        p.write_text("\n".join(lines) + "\n")
    elif kind == "centimetres":  # the garment in cm, the bodies in m
        g = read_mesh(GARMENT)
        write_mesh(p, 100.0 * g.vertices, template=g)
    return p


@pytest.mark.parametrize("kind", ["missing", "garbage", "nan", "empty", "past", "mismatch",
                                  "centimetres", "mirrored"])
def test_bad_input_one_line_no_output(tmp_path: Path, capsys, kind: str) -> None:
    out = tmp_path / "out" / "dressed.obj"
    garment, posed = GARMENT, RUN
    if kind == "missing":
        garment = tmp_path / "nope.obj"
    elif kind == "mismatch":  # posed body with its last vertex (and faces using it) removed
        body = read_mesh(RUN)
        n = len(body.vertices) - 1
        posed = tmp_path / "posed.obj"
        write_mesh(posed, body.vertices[:n], faces=body.faces[(body.faces < n).all(axis=1)])
    elif kind == "mirrored":  # the pose exported with its x axis flipped
        body = read_mesh(RUN)
        posed = tmp_path / "posed.obj"
        write_mesh(posed, body.vertices * [-1.0, 1.0, 1.0], faces=body.faces)
    else:
        garment = _bad_garment(tmp_path, kind)
    rc = main(_dress_args(out, garment, posed) + ["--report", str(tmp_path / "r.json")] + FAST)
    assert rc == 2
    line = _one_error_line(capsys)
    if kind == "mismatch":
        assert "vertices" in line
    if kind == "centimetres":
        assert "size of the rest body" in line
    if kind == "mirrored":
        assert "mirror image of the rest body" in line
    assert not out.exists() and not (tmp_path / "r.json").exists()
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_a_posed_body_of_other_triangles_is_refused(tmp_path: Path, capsys) -> None:
    """Regression (issue: foundation, bad input): a posed mesh with the rest body's vertex
    count but other triangles was dressed as a pose (exit 0, an output written)."""
    run = read_mesh(RUN)
    other = tmp_path / "other.obj"
    write_mesh(other, run.vertices, np.vstack([run.faces[1:], [[0, 5, 9]]]))
    out = tmp_path / "out.obj"
    assert main(_dress_args(out, posed=other)) == 2
    assert "other triangles than the rest body" in _one_error_line(capsys)
    assert not out.exists()


def test_an_output_that_is_an_input_is_refused(tmp_path: Path, capsys) -> None:
    """Regression (issue: foundation, CLI): ``--output G`` with ``--garment G`` replaced the
    garment file by its dressed pose (exit 0), and every later run bound that instead."""
    g = tmp_path / "g.obj"
    g.write_bytes(GARMENT.read_bytes())
    assert main(_dress_args(tmp_path / "." / "g.obj", garment=g)) == 2
    assert "is also the --garment input" in _one_error_line(capsys)
    assert g.read_bytes() == GARMENT.read_bytes()
    posed = tmp_path / "run01.obj"
    posed.write_bytes(RUN.read_bytes())
    assert main(_dress_args(tmp_path / "out.obj", garment=g, posed=posed)
                + ["--report", str(posed)]) == 2
    assert "is also the --body-posed input" in _one_error_line(capsys)
    assert posed.read_bytes() == RUN.read_bytes() and not (tmp_path / "out.obj").exists()


def test_usage_errors_are_one_line(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["dress", "--garment", str(GARMENT)])
    assert exc.value.code == 2
    _one_error_line(capsys)
    rc = main(_dress_args(tmp_path / "a.obj") + ["--output", str(tmp_path / "b.obj")])
    assert rc == 2 and "--output" in _one_error_line(capsys)


@pytest.mark.parametrize("argv", [[], ["dress"], ["report"], ["sequence"], ["demo"]])
def test_help_exits_zero(argv: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    assert "usage: redress" in capsys.readouterr().out


def test_python_m_redress_help() -> None:
    proc = subprocess.run([sys.executable, "-m", "redress", "--help"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0 and "sequence" in proc.stdout


@pytest.fixture(scope="module")
def frames_npz(tmp_path_factory) -> Path:
    rest, run = read_mesh(REST).vertices, read_mesh(RUN).vertices
    p = tmp_path_factory.mktemp("frames") / "body.npz"
    np.savez(p, vertices=np.stack([rest, 0.5 * (rest + run), run]))
    return p


def _sequence_args(frames: Path, out: Path, report: Path | None = None) -> list[str]:
    args = ["sequence", "--garment", str(GARMENT), "--body-rest", str(REST),
            "--frames", str(frames), "--output", str(out), "--quiet", *FAST]
    return args + (["--report", str(report)] if report else [])


@pytest.mark.parametrize("suffix", [".npz", ".pc2", ".glb", ".usda"])
def test_sequence_formats(tmp_path: Path, frames_npz: Path, suffix: str) -> None:
    out, rep = tmp_path / f"garment{suffix}", tmp_path / "seq.json"
    assert main(_sequence_args(frames_npz, out, rep)) == 0
    n = len(read_mesh(GARMENT).vertices)
    if suffix == ".npz":
        frames = read_frames(out)
        assert len(frames) == 3 and frames[2].shape == (n, 3)
    elif suffix == ".pc2":
        assert read_pc2(out).shape == (3, n, 3)
    elif suffix == ".usda":
        assert out.read_text().startswith("#usda 1.0")
        if importlib.util.find_spec("pxr") is not None:
            assert read_frames(out).n_vertices == n and len(read_frames(out)) == 3
    else:
        g = pygltflib.GLTF2.load(str(out))
        assert len(g.meshes[0].primitives[0].targets) == 2  # frames after the base
        # The garment's vertices, then a copy of each seam vertex per extra UV it carries.
        m = read_mesh(GARMENT)
        copies = len(seam_split(n, m.faces, m.texcoords, m.face_texcoords).source) - n
        assert copies > 0
        assert g.accessors[g.meshes[0].primitives[0].attributes.POSITION].count == n + copies
    data = json.loads(rep.read_text())
    assert data["n_frames"] == 3 and not data["interrupted"]
    assert data["per_frame"][0]["temporal_p99_mm"] is None
    assert all(f["temporal_p99_mm"] >= 0 for f in data["per_frame"][1:])
    assert data["summary"]["frames"] == 3 and "inside" in data["summary"]


def _tube_layers(tmp_path: Path) -> tuple[Path, Path, Path, Path]:
    """A closed tube body, two open tubes over it (OBJ) and a bending sequence (npz)."""
    from shapes import bend, tube_layers

    shapes = tube_layers()
    body_v = shapes[0][0]
    paths = []
    for name, (v, f) in zip(("body", "inner", "outer"), shapes):
        paths.append(tmp_path / f"{name}.obj")
        write_mesh(paths[-1], v, faces=f)
    frames = tmp_path / "bend.npz"
    np.savez(frames, vertices=np.stack([body_v] + [bend(body_v, 0.6, a)
                                                   for a in (np.pi / 8, np.pi / 4)]))
    return (*paths, frames)


def test_sequence_layers_write_one_output_per_garment(tmp_path: Path) -> None:
    body, inner, outer, frames = _tube_layers(tmp_path)
    out_in, out_out, rep = tmp_path / "in.pc2", tmp_path / "out.npz", tmp_path / "seq.json"
    assert main(["sequence", "--garment", str(inner), "--garment", str(outer), "--body-rest",
                 str(body), "--frames", str(frames), "--output", str(out_in), "--output",
                 str(out_out), "--report", str(rep), "--quiet"]) == 0
    assert read_pc2(out_in).shape == (3, len(read_mesh(inner).vertices), 3)
    assert len(read_frames(out_out)) == 3
    assert read_frames(out_out)[2].shape == (len(read_mesh(outer).vertices), 3)
    data = json.loads(rep.read_text())
    assert data["n_frames"] == 3 and [g["garment"] for g in data["layers"]] == ["inner", "outer"]
    for layer in data["layers"]:
        assert len(layer["per_frame"]) == 3 and layer["per_frame"][0]["temporal_p99_mm"] is None
        assert all(f["temporal_p99_mm"] >= 0 for f in layer["per_frame"][1:])
    assert all(f["report"]["layer"]["crossing_inner_edges"] == 0
               for f in data["layers"][1]["per_frame"])


def test_sequence_split_pieces_writes_one_output_in_the_mesh_order(tmp_path: Path) -> None:
    body, inner, outer, frames = _tube_layers(tmp_path)
    a, b = read_mesh(outer), read_mesh(inner)  # outer piece first: the order is found
    both = tmp_path / "both.obj"
    write_mesh(both, np.vstack([a.vertices, b.vertices]),
               faces=np.vstack([a.faces, b.faces + len(a.vertices)]))
    out, rep = tmp_path / "both.npz", tmp_path / "seq.json"
    assert main(["sequence", "--garment", str(both), "--body-rest", str(body), "--frames",
                 str(frames), "--output", str(out), "--split-pieces", "--report", str(rep),
                 "--quiet"]) == 0
    written = read_frames(out)
    assert len(written) == 3 and written[0].shape == (len(a.vertices) + len(b.vertices), 3)
    frame = json.loads(rep.read_text())["per_frame"][2]
    assert frame["report"]["order"] == [1, 0]
    assert frame["report"]["layers"][1]["crossing_inner_edges"] == 0


def test_sequence_layers_report_dir_has_one_report_per_layer(tmp_path: Path) -> None:
    body, inner, outer, frames = _tube_layers(tmp_path)
    rdir = tmp_path / "rep"
    assert main(["sequence", "--garment", str(inner), "--garment", str(outer), "--body-rest",
                 str(body), "--frames", str(frames), "--output", str(tmp_path / "a.npz"),
                 "--output", str(tmp_path / "b.npz"), "--report-dir", str(rdir),
                 "--report-frames", "2", "--quiet"]) == 0
    for name in ("inner", "outer"):
        assert (rdir / name / "report.html").is_file()
        assert len(list((rdir / name / "maps").glob("frame_*.npz"))) == 3
    index = (rdir / "index.html").read_text()
    assert 'href="inner/report.html"' in index and 'href="outer/report.html"' in index


def test_sequence_layers_stop_together_on_interrupt(tmp_path: Path, monkeypatch) -> None:
    body, inner, outer, frames = _tube_layers(tmp_path)
    _interrupt_figures_at(monkeypatch, 4)  # scoring the outer layer of frame 1
    out_in, out_out = tmp_path / "in.npz", tmp_path / "out.npz"
    assert main(["sequence", "--garment", str(inner), "--garment", str(outer), "--body-rest",
                 str(body), "--frames", str(frames), "--output", str(out_in), "--output",
                 str(out_out), "--quiet"]) == 130
    assert len(read_frames(out_in)) == len(read_frames(out_out)) == 1


def test_sequence_layers_need_one_output_each(tmp_path: Path, capsys) -> None:
    body, inner, outer, frames = _tube_layers(tmp_path)
    out = tmp_path / "in.npz"
    assert main(["sequence", "--garment", str(inner), "--garment", str(outer), "--body-rest",
                 str(body), "--frames", str(frames), "--output", str(out), "--quiet"]) != 0
    assert "2 --garment but 1 --output" in _one_error_line(capsys)
    assert not out.exists()


def test_sequence_budget_options_reach_the_warm_frames(tmp_path: Path, frames_npz: Path,
                                                      capsys) -> None:
    rep = tmp_path / "seq.json"
    args = [*_sequence_args(frames_npz, tmp_path / "g.npz", rep)]
    assert main(args) == 0
    default = json.loads(rep.read_text())["per_frame"]
    assert main([*args, "--sequence-relax-iterations", "3", "--sequence-drape-steps", "0"]) == 0
    given = json.loads(rep.read_text())["per_frame"]
    assert [f["report"]["relax_iterations"] for f in default[1:]] == [15, 15]
    assert [f["report"]["relax_iterations"] for f in given[1:]] == [3, 3]
    assert all(f["report"]["drape_steps"] == 0 for f in given[1:])
    out = tmp_path / "bad.npz"
    capsys.readouterr()
    assert main([*_sequence_args(frames_npz, out), "--sequence-inertia", "2"]) != 0
    assert "inertia" in _one_error_line(capsys) and not out.exists()


def _interrupt_figures_at(monkeypatch, call: int) -> None:
    """Ctrl-C while scoring the ``call``-th frame (after it was dressed)."""
    from redress import quality

    real, calls = quality.figures, []

    def figures(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(quality, "figures", figures)


def test_sequence_interrupt_keeps_frames_done(tmp_path: Path, frames_npz: Path,
                                              monkeypatch) -> None:
    _interrupt_figures_at(monkeypatch, 3)
    out, rep = tmp_path / "g.npz", tmp_path / "seq.json"
    assert main(_sequence_args(frames_npz, out, rep)) == 130
    assert len(read_frames(out)) == 2
    assert json.loads(rep.read_text())["interrupted"] is True


@pytest.mark.parametrize("out_name", ["frames_out", "g.npz", "g.pc2", "g.glb", "g.usda"])
def test_sequence_bad_frame_midway_leaves_no_output(tmp_path: Path, capsys,
                                                    out_name: str) -> None:
    """Regression (sequences issue, bad input): a folder of frames whose third frame holds a
    NaN stopped with an error but left the folder output with the two frames done (the
    other formats wrote nothing); now nothing is left."""
    frames = tmp_path / "frames"
    frames.mkdir()
    rest_text, run_text = REST.read_text(), RUN.read_text()
    (frames / "f000.obj").write_text(rest_text)
    (frames / "f001.obj").write_text(run_text)
    lines = rest_text.splitlines()
    i = [k for k, ln in enumerate(lines) if ln.startswith("v ")][10]
    lines[i] = "v nan 0 0"
    (frames / "f002.obj").write_text("\n".join(lines) + "\n")
    out = tmp_path / out_name
    assert main(_sequence_args(frames, out)) == 2
    assert "f002.obj: vertex 10 is not finite" in _one_error_line(capsys)
    assert not out.exists()


def _brute_vertex_stretch(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per vertex, the signed ``l / l0 - 1`` of largest magnitude over its edges (a loop)."""
    best = np.zeros(len(rest))
    for f in faces:
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            s = np.linalg.norm(posed[a] - posed[b]) / np.linalg.norm(rest[a] - rest[b]) - 1
            for v in (a, b):
                if abs(s) > abs(best[v]) or (abs(s) == abs(best[v]) and s > best[v]):
                    best[v] = s
    return best


def test_sequence_report_dir_maps_every_frame_and_pictures_samples(tmp_path: Path,
                                                                    frames_npz: Path) -> None:
    # Issue "Animation sequences": a strip of pictures over time and the curvature/strain
    # map per frame.
    out, rdir = tmp_path / "g.npz", tmp_path / "rep"
    args = _sequence_args(frames_npz, out) + ["--report-dir", str(rdir), "--report-frames", "2"]
    assert main(args) == 0
    dressed, garment = read_frames(out), read_mesh(GARMENT)
    for k in range(3):
        with np.load(rdir / "maps" / f"frame_{k:04d}.npz") as m:
            assert np.allclose(m["vertices"], dressed[k], atol=1e-6)
            assert m["curvature_deg"].shape == m["stretch"].shape == (len(garment.vertices),)
            if k == 2:  # the strain map against a loop over the triangles
                brute = _brute_vertex_stretch(garment.vertices, m["vertices"], garment.faces)
                assert np.allclose(m["stretch"], brute, atol=1e-9)
    srcs = _images_exist(rdir / "report.html")
    assert {"strip_strain.png", "strip_curvature.png", "timeline.png", "strain.gif"} <= set(srcs)
    from PIL import Image

    with Image.open(rdir / "strain.gif") as gif:
        assert gif.n_frames == 3  # every frame of a short sequence is played
    # The 3D preview: body and garment as morph animations over the same 3 frames, the
    # garment coloured by its largest strain over them.
    g = pygltflib.GLTF2.load(str(rdir / "preview.glb"))
    assert [n.name for n in g.nodes] == ["body", GARMENT.stem]
    prims = [m.primitives[0] for m in g.meshes]
    assert [len(p.targets) for p in prims] == [2, 2]
    assert g.accessors[prims[1].attributes.POSITION].count == len(garment.vertices)
    assert "preview.glb" in (rdir / "report.html").read_text()
    # 2 frames pictured, evenly spaced over 3: the first and the last; the garment has
    # UVs, so the threads' stretch and shear are pictured too (and stripped over time).
    maps = ("curvature", "strain", "strain_u", "strain_v", "shear")
    assert sorted(s for s in srcs if s.startswith("frame_")) == sorted(
        f"frame_{k:04d}_{m}.png" for k in (0, 2) for m in maps)
    assert {f"strip_{m}.png" for m in maps} <= set(srcs)
    with np.load(rdir / "maps" / "frame_0002.npz") as m:
        assert np.isfinite(m["strain_u"]).any() and m["shear_deg"].shape == m["stretch"].shape
    assert (rdir / "report.html").read_text().count("<tr>") >= 4  # header + 3 frames


def test_sequence_report_bad_frames_count_writes_nothing(tmp_path: Path, frames_npz: Path,
                                                          capsys) -> None:
    out, rdir = tmp_path / "g.npz", tmp_path / "rep"
    args = _sequence_args(frames_npz, out) + ["--report-dir", str(rdir), "--report-frames", "0"]
    assert main(args) != 0
    assert "--report-frames" in _one_error_line(capsys)
    assert not out.exists() and not rdir.exists()


def test_sequence_report_of_an_interrupted_sequence(tmp_path: Path, frames_npz: Path,
                                                    monkeypatch) -> None:
    _interrupt_figures_at(monkeypatch, 3)
    out, rdir = tmp_path / "g.npz", tmp_path / "rep"
    args = _sequence_args(frames_npz, out) + ["--report-dir", str(rdir), "--report-frames", "3"]
    assert main(args) == 130
    assert sorted(p.name for p in (rdir / "maps").iterdir()) == ["frame_0000.npz",
                                                                "frame_0001.npz"]
    assert "2 of 3 frames" in (rdir / "report.html").read_text()
    _images_exist(rdir / "report.html")


def _images_exist(html: Path) -> list[str]:
    srcs = re.findall(r'src="([^"]+)"', html.read_text())
    assert srcs and all((html.parent / s).is_file() for s in srcs)
    return srcs


def test_report_and_compare(tmp_path: Path) -> None:
    ours, other = tmp_path / "ours.obj", tmp_path / "other.obj"
    assert main(_dress_args(ours) + FAST) == 0
    garment = read_mesh(GARMENT)  # 'other tool': the rest garment, unmoved
    write_mesh(other, garment.vertices, template=garment)
    common = ["--garment", str(GARMENT), "--body-rest", str(REST), "--body-posed", str(RUN)]
    rdir = tmp_path / "rep"
    assert main(["report", *common, "--result", str(ours), "--out", str(rdir),
                 "--self-contact", str(DATA / "run01_selfcontact.npy")]) == 0
    # curvature, strain, clearance, and the garment's UVs give the u, v thread strain, shear
    assert len(_images_exist(rdir / "report.html")) == 6
    assert "inside" in json.loads((rdir / "figures.json").read_text())["figures"]["ours"]
    cdir = tmp_path / "cmp"
    assert main(["report", *common, "--compare", str(ours), str(other), "--labels", "redress",
                 "makehuman", "--out", str(cdir)]) == 0
    _images_exist(cdir / "report.html")
    figs = json.loads((cdir / "figures.json").read_text())["figures"]
    assert figs["makehuman"]["stretch_max"] == 0.0
    assert figs["makehuman"]["inside"] > figs["redress"]["inside"]


def test_report_refuses_a_mirrored_pose(tmp_path: Path, capsys) -> None:
    """Regression (fit report issue, bad input): a report against a posed body with an axis
    flipped scored the result against an inside-out body (243 vertices 'inside' for the
    rest garment); the dressing paths already refused such a pose."""
    run = read_mesh(RUN)
    mirrored = tmp_path / "mirrored.obj"
    write_mesh(mirrored, run.vertices * [-1.0, 1.0, 1.0], faces=run.faces)
    rdir = tmp_path / "rep"
    assert main(["report", "--garment", str(GARMENT), "--body-rest", str(REST), "--body-posed",
                 str(mirrored), "--result", str(GARMENT), "--out", str(rdir)]) == 2
    assert "mirrored.obj is a mirror image of the rest body" in _one_error_line(capsys)
    assert not rdir.exists()


@pytest.mark.skipif(importlib.util.find_spec("redress.layers") is None,
                    reason="redress.layers (multi-layer / piece binding) is not written yet")
def test_dress_layers_and_pieces(tmp_path: Path) -> None:
    oa, ob, op = (tmp_path / n for n in ("a.obj", "b.obj", "p.obj"))
    args = _dress_args(oa) + ["--garment", str(GARMENT), "--output", str(ob)] + FAST
    assert main(args + ["--report", str(tmp_path / "l.json")]) == 0
    n = len(read_mesh(GARMENT).vertices)
    assert len(read_mesh(oa).vertices) == n == len(read_mesh(ob).vertices)
    report = json.loads((tmp_path / "l.json").read_text())["layers"]
    assert len(report) == 2
    # The same garment twice: the inner copy lies on the outer one, so it is pressed under
    # it at rest; the outermost layer has nothing over it.
    assert report[0]["inner_yield"]["pressed"] > 0 and report[1]["inner_yield"] == {}
    assert main(args + ["--no-inner-yield", "--report", str(tmp_path / "n.json")]) == 0
    plain = json.loads((tmp_path / "n.json").read_text())["layers"]
    assert plain[0]["inner_yield"] == {}
    assert main(_dress_args(op) + ["--split-pieces"] + FAST) == 0
    assert np.array_equal(read_mesh(op).faces, read_mesh(GARMENT).faces)


def test_demo_quick(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--quick"]) == 0
    table = capsys.readouterr().out
    for stem in ("female_sportsuit01__run01", "male_casualsuit03__run01"):
        assert stem.split("__")[0] in table
        assert (out / f"{stem}.obj").is_file()
        assert "figures" in json.loads((out / f"{stem}.json").read_text())
    assert len(_images_exist(out / "report.html")) == 2 * 6  # both garments have UVs
    assert "report:" in table


def test_outputs_it_cannot_write_or_would_overwrite_are_refused_first(tmp_path: Path,
                                                                      capsys) -> None:
    assert main(_dress_args(tmp_path / "o.xyz") + FAST) == 2
    assert "unsupported output format '.xyz'" in _one_error_line(capsys)
    same = tmp_path / "same.obj"
    args = ["dress", "--garment", str(GARMENT), "--garment", str(GARMENT), "--body-rest",
            str(REST), "--body-posed", str(RUN), "--output", str(same), "--output",
            str(tmp_path / "sub" / ".." / "same.obj")]
    assert main(args + FAST) == 2
    assert "given twice" in _one_error_line(capsys)
    assert not same.exists()
    assert main(_dress_args(tmp_path / "t.obj") + ["--threads", "-1"] + FAST) == 2
    assert "threads must be a whole number >= 0, got -1" in _one_error_line(capsys)
