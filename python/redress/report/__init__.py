"""Fit-report layer: curvature, strain and clearance maps, renderings, PLY/GLB, HTML.

Pure Python (numpy, matplotlib, tqdm); the signed distances and pinched masks come from
the core. Entry points: :func:`fit_maps`, :func:`write_fit_report`, :func:`compare_report`,
:class:`SequenceReport`.
"""

from redress.report.colormap import (
    ColorScale,
    clearance_colors,
    clearance_scale,
    curvature_colors,
    curvature_scale,
    mark_pinched,
    strain_colors,
    strain_scale,
)
from redress.report.curvature import curvature_deg, cusp_share
from redress.report.fit_report import (
    FitMaps,
    ReportEntry,
    compare_report,
    fit_maps,
    summary_row,
    write_fit_report,
    write_ply,
)
from redress.report.html import write_html
from redress.report.render import ViewRenderer, figure_png, render_views
from redress.report.sequence_report import SequenceReport, sampled_frames
from redress.report.strain import edge_stretch, edges, stretch_summary, vertex_stretch

__all__ = [
    "ColorScale",
    "FitMaps",
    "ReportEntry",
    "SequenceReport",
    "ViewRenderer",
    "clearance_colors",
    "clearance_scale",
    "compare_report",
    "curvature_colors",
    "curvature_deg",
    "curvature_scale",
    "cusp_share",
    "edge_stretch",
    "edges",
    "figure_png",
    "fit_maps",
    "mark_pinched",
    "render_views",
    "sampled_frames",
    "strain_colors",
    "strain_scale",
    "stretch_summary",
    "summary_row",
    "vertex_stretch",
    "write_fit_report",
    "write_html",
    "write_ply",
]
