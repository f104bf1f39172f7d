"""Strain along the pattern's threads (u, v) against analytic answers and a brute-force
thread, and in the fit maps and reports of a dressed garment with UVs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from redress.errors import MeshMismatchError
from redress.report.fabric_strain import fabric_strain, face_to_vertex, uv_directions


def _sheet(k: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """A k×k-vertex unit square in the xy plane, triangulated."""
    xs, ys = np.meshgrid(np.linspace(0, 1, k), np.linspace(0, 1, k))
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(k * k)], axis=1)
    f = [(r * k + c, r * k + c + 1, (r + 1) * k + c + 1) for r in range(k - 1)
         for c in range(k - 1)]
    f += [(r * k + c, (r + 1) * k + c + 1, (r + 1) * k + c) for r in range(k - 1)
          for c in range(k - 1)]
    return v, np.array(f)


def _rotation(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def test_a_stretch_along_the_threads_reads_on_its_axis_only() -> None:
    v, f = _sheet()
    uv = v[:, :2] * 3.0 + 0.5  # UV scale and offset cancel
    posed = v * np.array([1.1, 0.95, 1.0])  # 10% along u, 5% shorter along v
    su, sv, shear = fabric_strain(v, posed, f, uv, f)
    np.testing.assert_allclose(su, 0.1, atol=1e-12)
    np.testing.assert_allclose(sv, -0.05, atol=1e-12)
    np.testing.assert_allclose(shear, 0.0, atol=1e-9)
    # A rigid motion of the posed sheet changes nothing.
    q, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    su2, sv2, shear2 = fabric_strain(v, posed @ q.T + 0.3, f, uv, f)
    np.testing.assert_allclose(np.c_[su2, sv2, shear2], np.c_[su, sv, shear], atol=1e-9)


def test_threads_at_an_angle_and_shear_read_analytically() -> None:
    v, f = _sheet()
    # The pattern's axes turned 30 degrees from x, y: a thread along u runs along (cos, sin).
    uv = v[:, :2] @ _rotation(-30).T
    posed = v * np.array([1.2, 1.0, 1.0])
    su, sv, _ = fabric_strain(v, posed, f, uv, f)
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    np.testing.assert_allclose(su, np.hypot(1.2 * c, s) - 1, atol=1e-12)
    np.testing.assert_allclose(sv, np.hypot(1.2 * s, c) - 1, atol=1e-12)
    # Simple shear x += k y, threads along x and y: the angle closes by atan(k).
    k = 0.25
    sheared = v.copy()
    sheared[:, 0] += k * v[:, 1]
    su, sv, shear = fabric_strain(v, sheared, f, v[:, :2], f)
    np.testing.assert_allclose(su, 0.0, atol=1e-12)
    np.testing.assert_allclose(sv, np.hypot(1, k) - 1, atol=1e-12)
    np.testing.assert_allclose(shear, -np.degrees(np.arctan(k)), atol=1e-9)


def test_thread_stretch_equals_a_brute_force_thread_in_each_triangle() -> None:
    rng = np.random.default_rng(7)
    v, f = _sheet(8)
    rest = v + rng.normal(scale=0.02, size=v.shape)  # a curved garment
    posed = rest * 1.05 + rng.normal(scale=0.03, size=v.shape)
    uv = v[:, :2] @ _rotation(17).T * 2.0 + rng.normal(scale=0.005, size=(len(v), 2))
    su, sv, _ = fabric_strain(rest, posed, f, uv, f)
    for t in rng.choice(len(f), 20, replace=False):
        tri_uv = uv[f[t]]
        centre = tri_uv.mean(axis=0)
        for axis, got in ((np.array([1.0, 0.0]), su[t]), (np.array([0.0, 1.0]), sv[t])):
            ends = [centre - 1e-3 * axis, centre + 1e-3 * axis]
            # barycentric coordinates of the thread's ends in the UV triangle
            m = np.c_[tri_uv[1] - tri_uv[0], tri_uv[2] - tri_uv[0]]
            bary = [np.r_[1 - w.sum(), w] for w in (np.linalg.solve(m, e - tri_uv[0])
                                                     for e in ends)]
            length = [np.linalg.norm(bary[1] @ x[f[t]] - bary[0] @ x[f[t]])
                      for x in (rest, posed)]
            assert got == pytest.approx(length[1] / length[0] - 1, abs=1e-9)


def test_a_thread_stretches_between_its_triangles_principal_stretches() -> None:
    rng = np.random.default_rng(11)
    v, f = _sheet(6)
    rest = v + rng.normal(scale=0.03, size=v.shape)
    posed = rest @ rng.normal(scale=0.3, size=(3, 3)).T + rest
    uv = rng.random((len(v), 2))
    su, sv, _ = fabric_strain(rest, posed, f, uv, f)
    for t in range(len(f)):
        x0, x1 = rest[f[t]], posed[f[t]]
        e0 = np.c_[x0[1] - x0[0], x0[2] - x0[0]]
        q, r = np.linalg.qr(e0)  # an orthonormal frame of the rest triangle
        grad = np.c_[x1[1] - x1[0], x1[2] - x1[0]] @ np.linalg.inv(r)
        lo, hi = np.linalg.svd(grad, compute_uv=False)[[1, 0]]
        for s in (su[t], sv[t]):
            if np.isfinite(s):
                assert lo - 1 - 1e-9 <= s <= hi - 1 + 1e-9


def test_degenerate_uvs_read_nan_and_vertices_average_the_rest() -> None:
    v, f = _sheet(3)
    uv = v[:, :2].copy()
    bad = f[0]
    uv_corners = np.arange(len(f) * 3).reshape(-1, 3)
    texcoords = uv[f].reshape(-1, 2)
    texcoords[uv_corners[0]] = uv[bad[0]]  # the first triangle's UVs collapse to a point
    su, sv, shear = fabric_strain(v, v * 1.1, f, texcoords, uv_corners)
    assert np.isnan(su[0]) and np.isnan(sv[0]) and np.isnan(shear[0])
    np.testing.assert_allclose(su[1:], 0.1, atol=1e-12)
    _, _, ok = uv_directions(v, f, texcoords, uv_corners)
    assert not ok[0] and ok[1:].all()
    per_vertex = face_to_vertex(su, f, len(v))
    np.testing.assert_allclose(per_vertex, 0.1, atol=1e-12)  # NaN left out, none left bare
    assert np.isnan(face_to_vertex(np.full(len(f), np.nan), f, len(v))).all()
    with pytest.raises(MeshMismatchError):
        fabric_strain(v, v, f, texcoords, uv_corners[:-1])


def test_dressed_garment_maps_and_report_show_the_thread_strain(tmp_path: Path) -> None:
    import redress
    from redress.quality import fit_maps
    from redress.report import ReportEntry, write_fit_report

    d = Path(redress.__file__).parent / "data" / "female"  # the bundled demo data
    b = redress.bind(d / "female_sportsuit01.obj", d / "rest.obj")
    r = b.dress(d / "fight01.obj")
    maps = fit_maps(r)
    assert maps.strain_u is not None and maps.strain_u.shape == (len(r.vertices),)
    assert np.isfinite(maps.strain_u).mean() > 0.99
    # The maps are the garment's own threads, per vertex the rest-area weighted mean.
    g, f = b.garment, b.connected_faces
    su, _, _ = fabric_strain(b.rest_vertices, r.vertices, f, g.texcoords, g.face_texcoords)
    rest = b.rest_vertices
    area = np.linalg.norm(np.cross(rest[f[:, 1]] - rest[f[:, 0]], rest[f[:, 2]] - rest[f[:, 0]]),
                          axis=1)
    np.testing.assert_allclose(maps.strain_u, face_to_vertex(su, f, len(rest), area),
                               rtol=0, atol=1e-12, equal_nan=True)
    html = write_fit_report(tmp_path, [ReportEntry("sportsuit", "fight01", maps,
                                                   r.body_vertices, b.body_rest.faces)],
                            views=("front",), size=(96, 128))
    text = html.read_text()
    assert "u thread stretch p99" in text and "sportsuit__fight01_strain_v.png" in text
    assert "sportsuit__fight01_shear.png" in text and "thread shear p99" in text
    assert (tmp_path / "sportsuit__fight01_strain_u.png").is_file()
    saved = np.load(tmp_path / "sportsuit__fight01.npz")
    np.testing.assert_array_equal(saved["strain_v"], maps.strain_v)


def test_quality_figures_give_the_thread_percentiles_with_uvs() -> None:
    import redress
    from redress.io import MeshData, read_mesh
    from redress.quality import figures, figures_for_vertices

    d = Path(redress.__file__).parent / "data" / "female"
    garment = read_mesh(d / "female_sportsuit01.obj")
    b = redress.bind(garment, d / "rest.obj")
    r = b.dress(d / "run01.obj", drape_steps=0)
    f = figures(r)
    su, sv, shear = fabric_strain(b.rest_vertices, r.vertices, b.connected_faces,
                                  garment.texcoords, garment.face_texcoords)
    ok = np.isfinite(su)
    assert f["thread_u_p99"] == pytest.approx(np.percentile(np.maximum(su[ok], 0), 99))
    assert f["thread_shear_p99_deg"] == pytest.approx(np.percentile(np.abs(shear[ok]), 99))
    # scored against the garment file itself (another tool's result), the same figures
    g = figures_for_vertices(r.vertices, garment, r.body_vertices, b.body_rest.faces)
    assert "thread_v_p99" in g
    bare = MeshData(garment.vertices, garment.faces)  # no UVs: no thread figures
    assert "thread_u_p99" not in figures_for_vertices(r.vertices, bare, r.body_vertices,
                                                      b.body_rest.faces)
