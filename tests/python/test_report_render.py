"""Software renderer and figure composition of redress.report."""

from __future__ import annotations

import time

import numpy as np
import pytest
import trimesh
from PIL import Image
from redress.errors import InvalidOptionError, MeshMismatchError
from redress.report import curvature_scale, figure_png, render_views

W, H = 128, 192


def scene():
    """Grey 'body' sphere (r = 0.3) and a red patch in front of its +X/+Z side."""
    body = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    patch = trimesh.creation.box(extents=(0.1, 0.1, 0.02))
    patch.apply_translation((0.15, 0.0, 0.3))
    return body, patch


def red_mask(img: np.ndarray) -> np.ndarray:
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 40) & (g == 0) & (b == 0)


def test_views_are_oriented_and_depth_tested():
    body, patch = scene()
    colors = np.tile([255, 0, 0], (len(patch.vertices), 1)).astype(np.uint8)
    front, back, side = render_views(
        body.vertices, body.faces, patch.vertices, patch.faces, colors, size=(W, H)
    )
    for img in (front, back, side):
        assert img.shape == (H, W, 3) and img.dtype == np.uint8
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # shaded, not flat
    cols = np.nonzero(red_mask(front))[1]
    assert cols.size > 50 and cols.min() > W / 2  # +X is image right seen from the front
    assert not red_mask(back).any()  # the patch sits in front: hidden by the body from behind
    side_cols = np.nonzero(red_mask(side))[1]
    assert side_cols.size > 0 and side_cols.max() < W / 2  # +Z is image left seen from +X
    corner = front[0, 0]
    assert corner.tolist() == [255, 255, 255]  # background
    grey = front[H // 2, W // 2 - 20]
    assert grey[0] == grey[1] == grey[2] and 50 < grey[0] < 255  # body light grey, shaded


def test_render_rejects_bad_input():
    body, patch = scene()
    with pytest.raises(MeshMismatchError):
        render_views(body.vertices, body.faces, patch.vertices, patch.faces, np.zeros((3, 3)))
    with pytest.raises(InvalidOptionError):
        render_views(body.vertices, body.faces, patch.vertices, patch.faces,
                     np.zeros((len(patch.vertices), 3), np.uint8), views=("top",))


def test_render_speed_30k_triangles():
    body = trimesh.creation.icosphere(subdivisions=5, radius=0.3)  # 20480 faces
    garment = trimesh.creation.icosphere(subdivisions=4, radius=0.31)  # 5120 faces
    cloth = trimesh.creation.cylinder(radius=0.32, height=0.4, sections=600)  # ~2400 faces
    gv = np.vstack([garment.vertices, cloth.vertices])
    gf = np.vstack([garment.faces, cloth.faces + len(garment.vertices)])
    colors = np.full((len(gv), 3), 90, np.uint8)
    start = time.perf_counter()
    (img,) = render_views(body.vertices, body.faces, gv, gf, colors, views=("front",))
    elapsed = time.perf_counter() - start
    assert img.shape == (768, 512, 3)
    assert elapsed < 2.0, f"one 512x768 view of {len(body.faces) + len(gf)} triangles: {elapsed}"


def test_figure_png(tmp_path):
    body, patch = scene()
    colors = curvature_scale().colors(np.linspace(0, 90, len(patch.vertices)))
    images = render_views(body.vertices, body.faces, patch.vertices, patch.faces, colors,
                          size=(W, H))
    out = figure_png(tmp_path / "sub" / "fig.png", images, "title <x>", curvature_scale(),
                     "legend text", captions=["front", "back", "side"])
    assert out.is_file() and out.stat().st_size > 1000
    img = np.asarray(Image.open(out).convert("RGB"))
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10
    assert not list(out.parent.glob(".*tmp"))  # no temporary left
    tuple_bar = figure_png(tmp_path / "t.png", images[:1], "t", ("viridis", 0, 1, "x (m)"))
    assert tuple_bar.stat().st_size > 1000
