"""redress.quality against the numpy oracle redress.reference.metrics.quality_figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import redress
from redress import quality
from redress.reference.metrics import quality_figures

DATA = Path(redress.__file__).parent / "data"


@pytest.fixture(scope="module")
def dressed() -> tuple[redress.DressResult, np.ndarray]:
    d = DATA / "female"
    binding = redress.bind(d / "female_sportsuit01.obj", d / "rest.obj")
    result = binding.dress(d / "fight01.obj", drape_steps=0)
    return result, np.load(d / "fight01_selfcontact.npy")


def test_figures_match_reference(dressed) -> None:
    result, mask = dressed
    b = result.binding
    fig = quality.figures(result, mask)
    ref = quality_figures(b.rest_vertices, b.faces, result.vertices, result.body_vertices,
                          b.body_rest.faces, mask)
    for key in ("inside", "inside_total", "in_zone", "crossing_edges", "nan", "n_edges"):
        assert fig[key] == ref[key], key
    for key in ("crossing_edge_share", "stretch_p99", "stretch_max"):
        assert fig[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    # cusp share is measured against the repaired rest garment, the oracle against the input
    assert fig["cusp_share"] == pytest.approx(
        redress.report.cusp_share(b.bound_vertices, result.vertices, b.faces))
    assert fig["pinched"] == int(result.pinched.sum())
    assert 0 <= fig["clearance_error_mm"] <= 2.0 + 1e-9


def test_clearance_error_and_inside_on_known_offsets(dressed) -> None:
    """Garment moved onto the body surface: clearance error = clearance, no crossing."""
    result, _ = dressed
    b = result.binding
    sd, tri, closest = quality.signed_distance(result.body_vertices, b.body_rest.faces,
                                               result.vertices)
    assert np.isfinite(sd).all() and (tri >= 0).all()
    fig = quality.figures_for_vertices(closest, b, result.body_vertices, b.body_rest.faces,
                                       clearance=0.004)
    assert fig["clearance_error_mm"] == pytest.approx(4.0, abs=1e-3)
    # pushed 1 cm inward along (closest - vertex): every vertex of the sample is inside
    inward = closest + 0.01 * (closest - result.vertices) / np.linalg.norm(
        closest - result.vertices, axis=1, keepdims=True).clip(1e-12)
    outside = sd > 0.003
    g = np.where(outside[:, None], inward, result.vertices)
    fig = quality.figures_for_vertices(g, b, result.body_vertices, b.body_rest.faces)
    exact_inside = fig["inside_total"]
    fast = quality.figures_for_vertices(g, b, result.body_vertices, b.body_rest.faces,
                                        exact=False)
    assert exact_inside >= 0.9 * outside.sum()
    assert abs(fast["inside_total"] - exact_inside) <= 0.02 * len(g)


def test_nan_vertices_counted_not_raised(dressed) -> None:
    result, _ = dressed
    b = result.binding
    g = result.vertices.copy()
    g[[3, 7]] = np.nan
    fig = quality.figures_for_vertices(g, b, result.body_vertices, b.body_rest.faces)
    assert fig["nan"] == 2
    assert np.isfinite(fig["stretch_p99"])


def test_rest_garment_as_reference_and_fit_maps(dressed) -> None:
    result, _ = dressed
    b = result.binding
    fig = quality.figures_for_vertices(b.rest_vertices, b.garment, b.body_rest.vertices,
                                       b.body_rest.faces)
    assert fig["stretch_max"] == 0.0 and fig["cusp_share"] == 0.0
    maps = result.maps()
    assert maps.signed_distance.shape == (len(result.vertices),)
    assert np.array_equal(maps.pinched, result.pinched)
    with pytest.raises(redress.MeshMismatchError):
        quality.figures_for_vertices(b.rest_vertices[:-1], b, b.body_rest.vertices,
                                     b.body_rest.faces)
