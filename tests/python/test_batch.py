"""``Binding.dress_batch`` and ``redress batch``: many poses, each equal to its own dress."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import redress
from redress.cli import main
from redress.errors import InvalidMeshError, MeshMismatchError
from redress.io import read_frames, read_mesh, write_mesh

DATA = Path(redress.__file__).parent / "data" / "female"
GARMENT, REST, RUN, FIGHT = (DATA / f"{n}.obj"
                             for n in ("female_sportsuit01", "rest", "run01", "fight01"))


@pytest.fixture(scope="module")
def poses() -> np.ndarray:
    rest, run, fight = (read_mesh(p).vertices for p in (REST, RUN, FIGHT))
    return np.stack([run, fight, 0.5 * (rest + run), 0.5 * (run + fight), rest])


@pytest.fixture(scope="module")
def binding():
    return redress.bind(GARMENT, REST)


def test_dress_batch_equals_one_dress_per_pose(binding, poses: np.ndarray) -> None:
    singles = [binding.dress(p) for p in poses[::-1]][::-1]  # order must not matter
    for chunk in (2, None):
        batch = list(binding.dress_batch(poses, chunk=chunk))
        assert len(batch) == len(poses)
        for one, many in zip(singles, batch):
            assert np.array_equal(one.vertices, many.vertices)
            assert np.array_equal(one.pinched, many.pinched)
            assert one.report["stretch_p99"] == many.report["stretch_p99"]
            assert many.timings_ms["total"] > 0


def test_dress_batch_reads_lazily_by_chunks(binding, poses: np.ndarray) -> None:
    pulled = []

    def source():
        for k, p in enumerate(poses):
            pulled.append(k)
            yield p

    it = binding.dress_batch(source(), chunk=2, drape_steps=0)
    next(it)
    assert pulled == [0, 1]
    assert len(list(it)) == len(poses) - 1


def test_dress_batch_names_the_bad_pose(binding, poses: np.ndarray) -> None:
    short = [poses[0], poses[1], poses[2][:-1]]
    it = binding.dress_batch(short, chunk=1, drape_steps=0)
    assert len([next(it), next(it)]) == 2  # the poses before it are dressed
    with pytest.raises(MeshMismatchError, match="pose 2"):
        next(it)
    bad = poses.copy()
    bad[3, 10, 1] = np.nan
    with pytest.raises(InvalidMeshError, match="pose 3"):
        list(binding.dress_batch(bad, chunk=2, drape_steps=0))  # the core names it


def _batch_args(out: Path, *poses: Path) -> list[str]:
    return ["batch", "--garment", str(GARMENT), "--body-rest", str(REST), "--poses",
            *map(str, poses), "--output", str(out), "--quiet", "--drape-steps", "0"]


def test_batch_cli_writes_one_mesh_per_pose(tmp_path: Path, poses: np.ndarray) -> None:
    stack = tmp_path / "blends.npz"
    np.savez(stack, vertices=poses[2:4])
    out, rep = tmp_path / "out", tmp_path / "r.json"
    args = _batch_args(out, RUN, FIGHT, stack) + ["--report", str(rep), "--figures"]
    assert main(args) == 0
    names = ["blends_0000", "blends_0001", "fight01", "run01"]
    assert sorted(p.stem for p in out.iterdir()) == names
    g, o = read_mesh(GARMENT), read_mesh(out / "fight01.obj")
    assert np.array_equal(g.faces, o.faces) and np.array_equal(g.face_texcoords,
                                                               o.face_texcoords)
    one = redress.bind(GARMENT, REST).dress(FIGHT, drape_steps=0)
    assert np.allclose(o.vertices, one.vertices, atol=1e-8)  # %.9g text
    data = json.loads(rep.read_text())
    assert data["n_poses"] == 4 and not data["interrupted"]
    assert [p["name"] for p in data["per_pose"]] == ["run01", "fight01", *names[:2]]
    # run01.obj has its mask beside it; the blends have none
    assert [p["self_contact_mask"] for p in data["per_pose"]] == [True, True, False, False]
    assert data["summary"]["poses_per_second"] > 0
    assert data["summary"]["inside"]["max"] == 0


def test_batch_cli_fit_report_shows_every_pose(tmp_path: Path) -> None:
    rdir = tmp_path / "rep"
    assert main(_batch_args(tmp_path / "out", RUN, FIGHT) + ["--report-dir", str(rdir)]) == 0
    html = (rdir / "report.html").read_text()
    for pose in ("run01", "fight01"):
        assert (rdir / f"female_sportsuit01__{pose}_strain.png").is_file()
        assert f"female_sportsuit01__{pose}_strain.png" in html


def test_batch_cli_npz_output_reads_back(tmp_path: Path) -> None:
    out = tmp_path / "all.npz"
    assert main(_batch_args(out, RUN, FIGHT)) == 0
    frames = read_frames(out)
    assert len(frames) == 2 and frames[1].shape == (len(read_mesh(GARMENT).vertices), 3)
    assert list(np.load(out)["names"]) == ["run01", "fight01"]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("redress: error: ")
    return err[0]


def test_batch_cli_checks_every_pose_before_writing(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(_batch_args(out, RUN, GARMENT)) == 2  # a garment is not a posed body
    assert "female_sportsuit01.obj: frame 0 has 1797 vertices" in _one_error_line(capsys)
    assert main(_batch_args(out, RUN, RUN)) == 2
    assert "two poses would be written as 'run01'" in _one_error_line(capsys)
    assert main(_batch_args(tmp_path / "x.obj", RUN)) == 2
    assert "must be a .npz file or a folder" in _one_error_line(capsys)
    assert not out.exists() and not (tmp_path / "x.obj").exists()


@pytest.mark.parametrize("out_name", ["out", "g.npz"])
def test_batch_cli_a_pose_refused_in_a_later_chunk_leaves_no_output(
        tmp_path: Path, capsys, out_name: str) -> None:
    """Regression (foundation issue, bad input): a pose the core refuses (here a mirror
    image; a collapsed pose likewise) in a later chunk stopped the run with exit 2 but left
    the folder output with the poses of the chunks before it."""
    run = read_mesh(RUN)
    mirrored = tmp_path / "mirrored.obj"
    write_mesh(mirrored, run.vertices * [-1.0, 1.0, 1.0], faces=run.faces)
    out = tmp_path / out_name
    args = _batch_args(out, RUN, FIGHT, mirrored) + ["--chunk", "1"]
    assert main(args) == 2
    assert "pose 2: posed body is a mirror image" in _one_error_line(capsys)
    assert not out.exists()


def test_batch_cli_interrupt_keeps_poses_done(tmp_path: Path, monkeypatch) -> None:
    from redress import quality

    real, calls = quality.figures, []

    def figures(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(quality, "figures", figures)
    out, rep = tmp_path / "g.npz", tmp_path / "r.json"
    assert main(_batch_args(out, RUN, FIGHT) + ["--figures", "--report", str(rep)]) == 130
    assert len(read_frames(out)) == 1
    assert json.loads(rep.read_text())["interrupted"] is True
