"""Headless software rendering of a garment on a body (numpy z-buffer rasteriser).

Orthographic cameras (metres, +Y up, the character faces +Z, +X = character's left):

* ``front``: camera at +Z looking along -Z; image right = +X.
* ``back``: camera at -Z looking along +Z; image right = -X.
* ``side``: camera at +X looking along -X; image right = -Z (the character faces left).

All views share one scale and vertical framing, so they compose side by side.
Triangles are drawn two-sided (garments are open surfaces) with vertex colours
interpolated barycentrically and Lambert shading from interpolated vertex normals.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from redress.errors import InvalidOptionError, MeshMismatchError
from redress.report._files import write_bytes_atomic
from redress.report._mesh import as_mesh
from redress.report.colormap import BODY_GREY, ColorScale

__all__ = ["VIEWS", "ViewRenderer", "figure_png", "render_views"]

# rows: image right, image up, towards the camera
VIEWS: dict[str, np.ndarray] = {
    "front": np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]),
    "back": np.array([[-1.0, 0, 0], [0, 1, 0], [0, 0, -1]]),
    "side": np.array([[0, 0, -1.0], [0, 1, 0], [1, 0, 0]]),
}
_LIGHT = np.array([0.3, 0.5, 1.0]) / np.linalg.norm([0.3, 0.5, 1.0])  # camera frame
_AMBIENT = 0.3
_GARMENT_BIAS = 1e-4  # metres towards the camera: the garment wins exact ties with skin
_FRAGMENT_BUDGET = 4_000_000  # candidate pixels evaluated at once


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # area weighted
    idx = f.ravel()
    acc = np.stack(
        [np.bincount(idx, np.repeat(cross[:, k], 3), minlength=len(v)) for k in range(3)], 1
    )
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)


def _spans(tri: np.ndarray, t: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float column range ``[xl, xr]`` where row centre ``py + 0.5`` crosses triangle ``t``."""
    yc = py + 0.5
    xl, xr = np.full(len(t), np.inf), np.full(len(t), -np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        (xa, ya), (xb, yb) = tri[t, a].T, tri[t, b].T
        cross = (np.minimum(ya, yb) <= yc) & (yc <= np.maximum(ya, yb)) & (ya != yb)
        x = xa + (yc - ya) * (xb - xa) / np.where(ya != yb, yb - ya, 1.0)
        xl = np.where(cross, np.minimum(xl, x), xl)
        xr = np.where(cross, np.maximum(xr, x), xr)
    return xl, xr


def _rasterize(
    xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Z-buffer: per pixel the nearest triangle id (-1: none) and barycentrics ``(H*W, 3)``.

    ``xy`` are pixel coordinates (x right, y down; pixel centres at +0.5), ``depth`` grows
    towards the camera. Vectorised over triangles: each triangle's bounding box is cut into
    rows, each row into the span the triangle covers (so slivers cost no more than their
    pixels), and the candidate pixels are tested with barycentric coordinates.
    """
    tri = xy[faces]  # (m, 3, 2)
    x0, y0 = tri[:, 0, 0], tri[:, 0, 1]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area2 = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    ix0 = np.maximum(np.ceil(tri[..., 0].min(1) - 0.5), 0).astype(np.int64)
    ix1 = np.minimum(np.floor(tri[..., 0].max(1) - 0.5), width - 1).astype(np.int64)
    iy0 = np.maximum(np.ceil(tri[..., 1].min(1) - 0.5), 0).astype(np.int64)
    iy1 = np.minimum(np.floor(tri[..., 1].max(1) - 0.5), height - 1).astype(np.int64)
    rows = np.where((ix1 >= ix0) & (iy1 >= iy0) & (np.abs(area2) > 1e-12), iy1 - iy0 + 1, 0)
    # one entry per (triangle, pixel row)
    t_row = np.repeat(np.arange(len(faces)), rows)
    py_row = iy0[t_row] + np.arange(len(t_row)) - np.repeat(np.cumsum(rows) - rows, rows)
    xl, xr = _spans(tri, t_row, py_row)
    pad = 1e-6  # widen spans a little; the barycentric test below decides
    with np.errstate(invalid="ignore"):
        cl = np.maximum(np.ceil(xl - 0.5 - pad), ix0[t_row])
        cr = np.minimum(np.floor(xr - 0.5 + pad), ix1[t_row])
    count = np.where(np.isfinite(cl) & np.isfinite(cr), cr - cl + 1, 0).clip(0).astype(np.int64)
    cl = np.where(count > 0, cl, 0).astype(np.int64)
    zbuf = np.full(width * height, -np.inf)
    tri_id = np.full(width * height, -1, dtype=np.int64)
    bary = np.zeros((width * height, 3))
    live = np.flatnonzero(count)
    cum = np.cumsum(count[live])
    total = int(cum[-1]) if len(cum) else 0
    bounds = np.searchsorted(cum, np.arange(_FRAGMENT_BUDGET, total, _FRAGMENT_BUDGET))
    zf = depth[faces]
    for chunk in np.split(live, bounds):
        if len(chunk) == 0:
            continue
        c = count[chunk]
        r = np.repeat(chunk, c)
        t = t_row[r]
        px = cl[r] + np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)
        py = py_row[r]
        dx, dy = px + 0.5 - x0[t], py + 0.5 - y0[t]
        w1 = (dx * e2[t, 1] - e2[t, 0] * dy) / area2[t]
        w2 = (e1[t, 0] * dy - dx * e1[t, 1]) / area2[t]
        w0 = 1.0 - w1 - w2
        inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
        t, px, py = t[inside], px[inside], py[inside]
        w0, w1, w2 = w0[inside], w1[inside], w2[inside]
        z = w0 * zf[t, 0] + w1 * zf[t, 1] + w2 * zf[t, 2]
        pix = py * width + px
        order = np.lexsort((-z, pix))  # nearest first within each pixel
        pix_s = pix[order]
        first = order[np.r_[True, pix_s[1:] != pix_s[:-1]]] if len(pix_s) else order
        win = first[z[first] > zbuf[pix[first]]]
        zbuf[pix[win]] = z[win]
        tri_id[pix[win]] = t[win]
        bary[pix[win]] = np.stack([w0[win], w1[win], w2[win]], 1)
    return tri_id, bary


class ViewRenderer:
    """Rasterise body + garment once per view; shade with any garment colouring.

    Parameters
    ----------
    body_vertices : (nb, 3) float64, body_faces : (mb, 3) int
    garment_vertices : (ng, 3) float64, garment_faces : (mg, 3) int
        Metres, same frame for both.
    views : sequence of str
        Names from :data:`VIEWS`.
    size : (width, height)
        Image size in pixels.
    extent : (horizontal, vertical) metres the picture spans, or ``None`` (fit the meshes).
        A fixed extent keeps the scale of pictures of different frames the same (an
        animation does not zoom); the meshes stay centred.
    """

    def __init__(
        self,
        body_vertices: np.ndarray,
        body_faces: np.ndarray,
        garment_vertices: np.ndarray,
        garment_faces: np.ndarray,
        views: Sequence[str] = ("front", "back", "side"),
        size: tuple[int, int] = (512, 768),
        extent: tuple[float, float] | None = None,
    ) -> None:
        bv, bf = as_mesh(body_vertices, body_faces)
        gv, gf = as_mesh(garment_vertices, garment_faces)
        unknown = [v for v in views if v not in VIEWS]
        if unknown:
            raise InvalidOptionError(f"unknown views {unknown}; choose from {sorted(VIEWS)}")
        width, height = int(size[0]), int(size[1])
        if width < 1 or height < 1:
            raise InvalidOptionError(f"image size must be positive, got {size}")
        self.size, self.views = (width, height), tuple(views)
        self.n_body, self.n_garment = len(bv), len(gv)
        verts = np.concatenate([bv, gv])
        faces = np.concatenate([bf, gf + len(bv)])
        normals = _vertex_normals(verts, faces)
        lo, hi = verts.min(0), verts.max(0)
        if extent is None:
            extent = (max(hi[0] - lo[0], hi[2] - lo[2]), hi[1] - lo[1])
        self.extent = (float(extent[0]), float(extent[1]))
        scale = 0.92 * min(width / max(self.extent[0], 1e-9), height / max(self.extent[1], 1e-9))
        centre = (lo + hi) / 2
        bias = np.r_[np.zeros(len(bv)), np.full(len(gv), _GARMENT_BIAS)]
        self._faces = faces
        self._rasters = []
        for name in self.views:
            rot = VIEWS[name]
            cam = (verts - centre) @ rot.T
            xy = np.stack([width / 2 + scale * cam[:, 0], height / 2 - scale * cam[:, 1]], 1)
            tri_id, bary = _rasterize(xy, cam[:, 2] + bias, faces, width, height)
            hit = np.flatnonzero(tri_id >= 0)
            corners = faces[tri_id[hit]]
            n = np.einsum("pk,pkd->pd", bary[hit], normals[corners] @ rot.T)
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
            shade = _AMBIENT + (1 - _AMBIENT) * np.abs(n @ _LIGHT)
            self._rasters.append((hit, corners, bary[hit], shade))

    def images(self, garment_colors: np.ndarray, background: int = 255) -> list[np.ndarray]:
        """Shaded ``(H, W, 3) uint8`` images, one per view; body light grey.

        ``garment_colors`` is ``(ng, 3) uint8`` (one colour per garment vertex).
        """
        gc = np.asarray(garment_colors)
        if gc.shape != (self.n_garment, 3):
            raise MeshMismatchError(
                f"garment_colors must have shape ({self.n_garment}, 3), got {gc.shape}"
            )
        colors = np.concatenate([np.tile(BODY_GREY, (self.n_body, 1)), gc]).astype(np.float64)
        width, height = self.size
        out = []
        for hit, corners, bary, shade in self._rasters:
            img = np.full((width * height, 3), float(background))
            img[hit] = np.einsum("pk,pkd->pd", bary, colors[corners]) * shade[:, None]
            out.append(np.clip(np.round(img), 0, 255).astype(np.uint8).reshape(height, width, 3))
        return out


def render_views(
    body_vertices: np.ndarray,
    body_faces: np.ndarray,
    garment_vertices: np.ndarray,
    garment_faces: np.ndarray,
    garment_colors: np.ndarray,
    views: Sequence[str] = ("front", "back", "side"),
    size: tuple[int, int] = (512, 768),
) -> list[np.ndarray]:
    """Render body (light grey) + garment (``garment_colors`` ``(ng, 3) uint8``).

    Returns one ``(height, width, 3) uint8`` image per view, ``size = (width, height)``.
    See :class:`ViewRenderer` to shade one rasterisation with several colourings.
    """
    n_garment = np.shape(garment_vertices)[0]
    if np.shape(garment_colors) != (n_garment, 3):  # fail before the costly rasterisation
        raise MeshMismatchError(
            f"garment_colors must have shape ({n_garment}, 3), got {np.shape(garment_colors)}"
        )
    renderer = ViewRenderer(body_vertices, body_faces, garment_vertices, garment_faces, views, size)
    return renderer.images(garment_colors)


def figure_png(
    path: str | os.PathLike,
    images: Sequence[np.ndarray],
    title: str,
    colorbar: ColorScale | tuple,
    legend: str = "",
    captions: Sequence[str] | None = None,
) -> Path:
    """Compose ``images`` side by side with a colour bar and legend; save a PNG atomically.

    Parameters
    ----------
    path : output PNG.
    images : ``(H, W, 3) uint8`` images (e.g. from :func:`render_views`).
    title : figure title.
    colorbar : :class:`ColorScale` or ``(cmap, vmin, vmax, label)`` with the range in
        real units (``cmap`` a matplotlib colormap, its name, or a list of colours).
    legend : text under the pictures (what the colours mean, thresholds, units).
    captions : one caption per image (default: none).
    """
    import matplotlib  # Figure without pyplot: renders with Agg, no global backend change
    from matplotlib.colors import Colormap, ListedColormap, Normalize
    from matplotlib.figure import Figure

    if isinstance(colorbar, ColorScale):
        cmap, vmin, vmax, label = colorbar.cmap, colorbar.vmin, colorbar.vmax, colorbar.label
    else:
        cmap, vmin, vmax, label = colorbar
        if isinstance(cmap, str):
            cmap = matplotlib.colormaps[cmap]
        elif not isinstance(cmap, Colormap):
            cmap = ListedColormap(cmap)
    if not images:
        raise InvalidOptionError("figure_png needs at least one image")
    n = len(images)
    h, w = images[0].shape[:2]
    panel_w = 3.0
    fig = Figure(figsize=(panel_w * n + 1.2, panel_w * h / w + 1.3), dpi=110)
    grid = fig.add_gridspec(1, n + 1, width_ratios=[1] * n + [0.06], left=0.02, right=0.92,
                            top=0.88, bottom=0.14, wspace=0.05)
    for k, img in enumerate(images):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(img)
        ax.set_axis_off()
        if captions is not None:
            ax.set_title(captions[k], fontsize=9)
    from matplotlib import cm

    mappable = cm.ScalarMappable(Normalize(vmin, vmax), cmap)
    bar = fig.colorbar(mappable, cax=fig.add_subplot(grid[0, n]))
    if isinstance(cmap, ListedColormap) and cmap.N <= 12:  # banded scale: tick every band
        bar.set_ticks(np.linspace(vmin, vmax, cmap.N + 1))
    bar.set_label(label)
    fig.suptitle(title)
    if legend:
        fig.text(0.02, 0.03, legend, fontsize=8, va="bottom", wrap=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return write_bytes_atomic(path, buf.getvalue())
