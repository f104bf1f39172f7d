"""Fixed-range colour scales for the fit maps (scalar -> RGB uint8).

Each :class:`ColorScale` works in *display units* (percent, degrees, millimetres), so the
same object colours the mesh and draws the colour bar of the figure. Ranges are fixed
(not data-driven) so pictures of different poses and tools compare directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.colors import Colormap, ListedColormap

from redress.errors import InvalidOptionError

__all__ = [
    "BODY_GREY",
    "PINCHED_MAGENTA",
    "ColorScale",
    "clearance_colors",
    "clearance_scale",
    "curvature_colors",
    "curvature_scale",
    "mark_pinched",
    "shear_scale",
    "strain_colors",
    "strain_scale",
]

BODY_GREY = np.array([200, 200, 200], dtype=np.uint8)
PINCHED_MAGENTA = np.array([255, 0, 255], dtype=np.uint8)
_NAN_GREY = (0.5, 0.5, 0.5, 1.0)


@dataclass(frozen=True)
class ColorScale:
    """A colour map over a fixed range ``[vmin, vmax]`` in display units.

    Values outside the range clip to the end colours; NaN maps to mid grey.
    """

    cmap: Colormap
    vmin: float
    vmax: float
    label: str

    def colors(self, values: np.ndarray) -> np.ndarray:
        """Colours of ``values`` (display units) as an ``(n, 3) uint8`` array."""
        x = np.asarray(values, dtype=np.float64).ravel()
        t = np.clip((x - self.vmin) / (self.vmax - self.vmin), 0.0, 1.0)
        rgba = self.cmap(np.where(np.isnan(x), 0.0, t))
        rgba[np.isnan(x)] = _NAN_GREY
        return np.round(rgba[:, :3] * 255).astype(np.uint8)


def strain_scale(max_ratio: float = 1.2, band: float = 0.05, cmap: str = "turbo") -> ColorScale:
    """Banded strain scale like fashion tools: ``l / l0`` from 100 % to ``max_ratio``.

    Each band spans ``band`` (5 % by default); compression (< 100 %) shows as the first
    band and stretch beyond ``max_ratio`` as the last.
    """
    n_bands = (max_ratio - 1.0) / band
    if not (max_ratio > 1.0 and band > 0 and abs(n_bands - round(n_bands)) < 1e-6):
        raise InvalidOptionError(
            f"max_ratio - 1 ({max_ratio - 1:g}) must be a positive multiple of band ({band:g})"
        )
    n = round(n_bands)
    base = matplotlib.colormaps[cmap]
    listed = ListedColormap(base(np.linspace(0.1, 0.95, n)), name=f"strain_{n}")
    return ColorScale(listed, 100.0, 100.0 * max_ratio, "edge length / rest length (%)")


def curvature_scale(vmax_deg: float = 90.0, cmap: str = "magma") -> ColorScale:
    """Curvature scale, 0 to ``vmax_deg`` degrees."""
    return ColorScale(matplotlib.colormaps[cmap], 0.0, vmax_deg, "curvature (deg)")


def shear_scale(vmax_deg: float = 30.0, cmap: str = "viridis") -> ColorScale:
    """Shear scale: how far the angle between a pattern's threads moved, 0 to ``vmax_deg``."""
    return ColorScale(matplotlib.colormaps[cmap], 0.0, vmax_deg, "thread angle change (deg)")


def clearance_scale(vmin_mm: float = -10.0, vmax_mm: float = 30.0) -> ColorScale:
    """Diverging signed-distance scale in mm: red inside the body, white at 0, blue outside.

    The two halves of ``RdBu`` are stretched separately so 0 mm sits at white even
    though the range is asymmetric.
    """
    if not vmin_mm < 0 < vmax_mm:
        raise InvalidOptionError(f"clearance range must straddle 0, got [{vmin_mm}, {vmax_mm}]")
    x = np.linspace(vmin_mm, vmax_mm, 256)
    t = np.where(x < 0, 0.5 - 0.5 * x / vmin_mm, 0.5 + 0.5 * x / vmax_mm)
    listed = ListedColormap(matplotlib.colormaps["RdBu"](t), name="clearance")
    return ColorScale(listed, vmin_mm, vmax_mm, "signed distance to body (mm)")


def strain_colors(stretch: np.ndarray, max_ratio: float = 1.2, band: float = 0.05) -> np.ndarray:
    """Colours of signed stretch ``l / l0 - 1`` (fraction) on the banded strain scale."""
    return strain_scale(max_ratio, band).colors(100.0 * (1.0 + np.asarray(stretch, float)))


def curvature_colors(curvature: np.ndarray, vmax_deg: float = 90.0) -> np.ndarray:
    """Colours of curvature in degrees, 0 to ``vmax_deg``."""
    return curvature_scale(vmax_deg).colors(curvature)


def clearance_colors(
    signed_distance: np.ndarray, vmin_mm: float = -10.0, vmax_mm: float = 30.0
) -> np.ndarray:
    """Colours of signed distance to the body, given in **metres** (negative = inside)."""
    return clearance_scale(vmin_mm, vmax_mm).colors(1000.0 * np.asarray(signed_distance, float))


def mark_pinched(colors: np.ndarray, pinched: np.ndarray) -> np.ndarray:
    """Copy of ``colors`` ``(n, 3) uint8`` with the ``pinched`` ``(n,) bool`` vertices magenta."""
    out = np.array(colors, dtype=np.uint8, copy=True)
    out[np.asarray(pinched, dtype=bool)] = PINCHED_MAGENTA
    return out
