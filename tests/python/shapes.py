"""Procedural test shapes shared by the test modules: tubes along +y and their bending."""

from __future__ import annotations

import numpy as np


def tube(radius: float, length: float, rings: int, segs: int, y0: float = 0.0,
         closed: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A tube along +y, outward winding; capped (closed) or open."""
    ys = np.linspace(y0, y0 + length, rings + 1)
    ph = np.linspace(0, 2 * np.pi, segs, endpoint=False)
    v = np.array([[radius * np.cos(p), y, -radius * np.sin(p)] for y in ys for p in ph])
    f = []
    for i in range(rings):
        for j in range(segs):
            a, b = i * segs + j, i * segs + (j + 1) % segs
            c, d = a + segs, b + segs
            f += [[a, b, d], [a, d, c]]
    if closed:
        c0, c1 = len(v), len(v) + 1
        v = np.vstack([v, [0, y0, 0], [0, y0 + length, 0]])
        top = rings * segs
        for j in range(segs):
            f += [[c0, (j + 1) % segs, j], [c1, top + j, top + (j + 1) % segs]]
    f = np.array(f)
    # Orient outward (positive signed volume for the closed tube; radial normals if open).
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    centre = v[f].mean(1)
    radial = centre * np.array([1, 0, 1])
    if (n * radial).sum() < 0:
        f = f[:, [0, 2, 1]]
    return v, f


def bend(v: np.ndarray, length: float, angle: float) -> np.ndarray:
    """Bend the +y axis into an arc of `angle` radians (same topology)."""
    r = length / angle
    th = v[:, 1] / length * angle
    out = np.empty_like(v)
    out[:, 0] = r * (1 - np.cos(th)) + v[:, 0] * np.cos(th)
    out[:, 1] = r * np.sin(th) - v[:, 0] * np.sin(th)
    out[:, 2] = v[:, 2]
    return out


def tube_layers() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """A closed body tube (r = 5 cm, 0.6 m) and two open tubes over its middle, inner (r =
    5.6 cm) and outer (r = 6.2 cm) of other tessellations: ``(body, inner, outer)``, each
    ``(vertices, faces)``."""
    return (tube(0.05, 0.6, 60, 40), tube(0.056, 0.3, 24, 32, y0=0.15, closed=False),
            tube(0.062, 0.3, 20, 28, y0=0.15, closed=False))
