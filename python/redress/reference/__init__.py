"""Plain numpy/scipy reference implementations: speed baseline, test oracles and peers.

* :class:`PaperReference`: Zhong 2008's per-pose pipeline (bind, conform, adjust, recover).
* :class:`StepsReference`: the same pipeline with redress's own steps (closest surface
  points, angle-weighted pseudo-normal signs).
* :class:`SkinningTransfer`: skin-weight transfer from the body + linear blend skinning.
* metrics: :func:`winding_number`, :func:`segments_cross_mesh`, :func:`closest_point_naive`,
  :func:`self_contact_zone`, :func:`quality_figures`.
* closest points: :func:`closest_point_on_surface`, :func:`closest_point_near_centroids`,
  :func:`closest_point_on_triangles`.
"""

from .closest import (
    closest_point_naive,
    closest_point_near_centroids,
    closest_point_on_surface,
    closest_point_on_triangles,
)
from .metrics import (
    quality_figures,
    segments_cross_mesh,
    self_contact_zone,
    winding_number,
)
from .paper import PaperReference, minimal_rotation_apply, position_adjustment
from .skinning_transfer import SkinningTransfer
from .steps import StepsReference, angle_weighted_normals, feature_normals

__all__ = [
    "PaperReference",
    "SkinningTransfer",
    "StepsReference",
    "angle_weighted_normals",
    "closest_point_naive",
    "closest_point_near_centroids",
    "closest_point_on_surface",
    "closest_point_on_triangles",
    "feature_normals",
    "minimal_rotation_apply",
    "position_adjustment",
    "quality_figures",
    "segments_cross_mesh",
    "self_contact_zone",
    "winding_number",
]
