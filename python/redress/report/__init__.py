"""Fit-report layer: curvature, strain and clearance maps, renderings, PLY/GLB, HTML.

Pure Python (numpy, matplotlib, tqdm); the signed distances and pinched masks come from
the core. Entry points: :func:`fit_maps`, :func:`write_fit_report`, :func:`compare_report`,
:class:`SequenceReport`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# Names load their module on first use (PEP 562): `redress.quality` needs the curvature and
# strain helpers on every dress, and importing matplotlib with the rest took 185 ms of each
# `redress dress` run.
_SOURCES = {
    "redress.report.colormap": ("ColorScale", "clearance_colors", "clearance_scale",
                                "curvature_colors", "curvature_scale", "mark_pinched",
                                "strain_colors", "strain_scale"),
    "redress.report.curvature": ("curvature_deg", "cusp_share"),
    "redress.report.fit_report": ("FitMaps", "ReportEntry", "compare_report", "fit_maps",
                                  "summary_row", "write_fit_report", "write_ply"),
    "redress.report.html": ("write_html",),
    "redress.report.render": ("ViewRenderer", "figure_png", "render_views"),
    "redress.report.sequence_report": ("SequenceReport", "sampled_frames"),
    "redress.report.strain": ("edge_stretch", "edges", "stretch_summary", "vertex_stretch"),
}
_MODULE_OF = {name: module for module, names in _SOURCES.items() for name in names}

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'redress.report' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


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
