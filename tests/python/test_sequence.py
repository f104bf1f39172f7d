"""``Binding.dress_sequence`` on the bundled female data: a 6-frame rest -> run01 blend.

Bounds were measured on this data (female_sportsuit01, 1797 vertices) and given margin:
frame 0 vs ``bound_vertices`` now < 0.01 mm (bind settles the garment through the whole dress
pipeline, drape included, and the drape compensates the rest load; it was 5.8 / 3.1); temporal p99 per frame
5.4-20.3 mm warm (28.4 mm for cold dresses) while the bound body points move 123 mm p99 a
frame; warm frames 59-80 adjust passes vs 108-240 cold.
"""

from __future__ import annotations

from collections.abc import Iterator
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import redress
from redress.io.mesh import read_mesh

N_FRAMES = 6


@pytest.fixture(scope="module")
def data() -> dict:
    root = Path(str(resources.files("redress") / "data" / "female"))
    rest = read_mesh(root / "rest.obj")
    pose = read_mesh(root / "run01.obj")
    binding = redress.bind(root / "female_sportsuit01.obj", rest)
    frames = np.stack([(1.0 - t) * rest.vertices + t * pose.vertices
                       for t in np.linspace(0.0, 1.0, N_FRAMES)])
    return {"binding": binding, "frames": frames, "results": list(binding.dress_sequence(frames))}


def _bound(binding, body: np.ndarray) -> np.ndarray:
    tri, bary, _ = binding.anchors
    return np.einsum("nk,nkd->nd", bary, body[binding.body_rest.faces[tri]])


def test_dress_sequence_is_lazy(data: dict) -> None:
    binding, frames = data["binding"], data["frames"]
    pulled: list[int] = []

    def source() -> Iterator[np.ndarray]:
        for k, f in enumerate(frames):
            pulled.append(k)
            yield f

    it = binding.dress_sequence(source())
    assert iter(it) is it
    assert pulled == []  # nothing is computed before the first frame is asked for
    first = next(it)
    assert pulled == [0]
    assert first.report["frame"] == 0
    second = next(it)
    assert pulled == [0, 1] and second.report["frame"] == 1
    it.close()


def test_one_result_per_frame(data: dict) -> None:
    results = data["results"]
    assert [r.report["frame"] for r in results] == list(range(N_FRAMES))
    for r, f in zip(results, data["frames"]):
        assert r.vertices.shape == data["binding"].rest_vertices.shape
        assert np.isfinite(r.vertices).all()
        np.testing.assert_array_equal(r.body_vertices, f)


def test_frame0_close_to_bound_vertices(data: dict) -> None:
    d = np.linalg.norm(data["results"][0].vertices - data["binding"].bound_vertices, axis=1)
    # Issue target: within 1 mm.
    assert d.max() < 0.001


def test_temporal_measure(data: dict) -> None:
    binding, frames, results = data["binding"], data["frames"], data["results"]
    for k in range(1, N_FRAMES):
        b0, b1 = _bound(binding, frames[k - 1]), _bound(binding, frames[k])
        rel = (results[k].vertices - results[k - 1].vertices) - (b1 - b0)
        temporal = np.percentile(np.linalg.norm(rel, axis=1), 99)
        motion = np.percentile(np.linalg.norm(b1 - b0, axis=1), 99)
        assert temporal < 0.030, (k, temporal)
        assert temporal < 0.25 * motion, (k, temporal, motion)


def test_warm_frames_use_fewer_adjust_passes(data: dict) -> None:
    binding, frames, results = data["binding"], data["frames"], data["results"]
    cold = redress.bind(binding.garment, binding.body_rest)
    for k in range(1, N_FRAMES):
        c = cold.dress(frames[k])
        assert results[k].report["adjust_passes"] < c.report["adjust_passes"], k
        assert results[k].report["inside"] == 0


def test_sequence_budget_options(data: dict) -> None:
    binding, frames = data["binding"], data["frames"][:3]
    rs = list(binding.dress_sequence(frames, sequence_rounds=1, sequence_adjust_passes=5,
                                     sequence_drape_steps=0))
    for r in rs[1:]:
        assert r.report["adjust_passes"] <= 5
        assert r.report["drape_steps"] == 0


def test_sequence_inertia_holds_the_garment_to_the_warm_start(data: dict) -> None:
    # The relaxation's pull toward the warm start: with full inertia warm frames move
    # less relative to their bound body points than without, on average over the frames
    # (measured: 7.2 vs 8.1 mm; the last frame, where the closing recovery moves most, is
    # about even: 12.5 vs 12.4 mm, so the worst frame is no test of the inertia).
    binding, frames = data["binding"], data["frames"]

    def temporal(results: list) -> float:
        per_frame = []
        for k in range(1, len(results)):
            b0, b1 = _bound(binding, frames[k - 1]), _bound(binding, frames[k])
            rel = (results[k].vertices - results[k - 1].vertices) - (b1 - b0)
            per_frame.append(float(np.percentile(np.linalg.norm(rel, axis=1), 99)))
        return float(np.mean(per_frame))

    free = list(binding.dress_sequence(frames, sequence_inertia=0.0))
    held = list(binding.dress_sequence(frames, sequence_inertia=1.0))
    assert temporal(held) < temporal(free)
    for r in held:
        assert r.report["inside"] == 0


def test_inertia_out_of_range_is_refused(data: dict) -> None:
    from redress.errors import InvalidOptionError

    with pytest.raises(InvalidOptionError, match="inertia"):
        data["binding"].dress(data["frames"][1], inertia=1.5)
