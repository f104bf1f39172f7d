"""Peer: skin-weight transfer + linear blend skinning (Blender Data Transfer + Armature).

Each garment vertex copies the skin weights of its closest body surface point (barycentric
blend of the closest triangle's three vertex weights, "nearest face interpolated") and is then
posed by linear blend skinning: ``g' = Σ_j w_j M_j [g, 1]``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InvalidMeshError, MeshMismatchError
from ._mesh import as_vertices
from .closest import closest_point_on_surface

__all__ = ["SkinningTransfer"]


class SkinningTransfer:
    """Weight transfer from the body + LBS. Build with :meth:`bind`, pose with :meth:`pose`.

    Attributes
    ----------
    weights : scipy.sparse.csr_matrix (n, J), rows sum to 1.
    vertices : (n, 3) float64 rest garment.
    """

    def __init__(self) -> None:
        raise TypeError("use SkinningTransfer.bind(...)")

    @classmethod
    def bind(
        cls,
        garment_vertices: np.ndarray,
        body_rest_vertices: np.ndarray,
        body_faces: np.ndarray,
        weights: np.ndarray,
        k: int = 16,
        drop_below: float = 1e-6,
    ) -> SkinningTransfer:
        """Transfer weights (nb, J) dense from the body to the garment (n, 3) at rest.

        Blended weights below ``drop_below`` are dropped and rows renormalised.
        """
        self = object.__new__(cls)
        g = as_vertices(garment_vertices, "garment_vertices")
        b = as_vertices(body_rest_vertices, "body_rest_vertices")
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim != 2 or len(w) != len(b):
            raise MeshMismatchError(f"weights shape {w.shape} does not match {len(b)} vertices")
        faces = np.asarray(body_faces, dtype=np.int64)
        _, tri, _, bary = closest_point_on_surface(b, faces, g, k)
        dense = np.einsum("ij,ijk->ik", bary, w[faces[tri]])
        dense[dense < drop_below] = 0.0
        total = dense.sum(axis=1, keepdims=True)
        if (total <= 0).any():
            raise InvalidMeshError("some garment vertices received no skin weight")
        self.weights = sp.csr_matrix(dense / total)
        self.vertices = g
        return self

    def pose(self, skin_matrices: np.ndarray) -> np.ndarray:
        """Linear blend skinning with (J, 4, 4) skin matrices; returns (n, 3) float64.

        One sparse product blends the affine rows: ``T = W (n, J) @ M[:, :3, :] (J, 12)``, then
        ``g' = T[:, :, :3] g + T[:, :, 3]``.
        """
        m = np.asarray(skin_matrices, dtype=np.float64)
        if m.shape != (self.weights.shape[1], 4, 4):
            raise MeshMismatchError(f"skin_matrices shape {m.shape}, need "
                                    f"({self.weights.shape[1]}, 4, 4)")
        t = (self.weights @ m[:, :3, :].reshape(len(m), 12)).reshape(-1, 3, 4)
        return np.einsum("ijk,ik->ij", t[:, :, :3], self.vertices) + t[:, :, 3]
