"""Self-contained HTML fit report (inline CSS, no scripts, no network)."""

from __future__ import annotations

import html
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from redress.errors import RedressError
from redress.report._files import write_bytes_atomic

__all__ = ["COLUMNS", "write_html"]

#: (row key, column header, number format); values are already in the header's unit.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("garment", "garment", "{}"),
    ("pose", "pose", "{}"),
    ("inside_count", "inside count", "{:d}"),
    ("pinched_count", "pinched count", "{:d}"),
    ("stretch_p99_pct", "stretch p99 (%)", "{:.2f}"),
    ("stretch_max_pct", "stretch max (%)", "{:.2f}"),
    ("strain_u_p99_pct", "u thread stretch p99 (%)", "{:.2f}"),
    ("strain_v_p99_pct", "v thread stretch p99 (%)", "{:.2f}"),
    ("shear_p99_deg", "thread shear p99 (deg)", "{:.1f}"),
    ("clearance_error_mm", "clearance error (mm)", "{:.2f}"),
    ("cusp_pct", "cusp measure (%)", "{:.3f}"),
    ("timings_ms", "timings (ms)", "{:.1f}"),
)

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;color:#222;max-width:1600px}
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #bbb;padding:4px 8px}
th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}pre{background:#f6f6f6;padding:1em;white-space:pre-wrap}
"""


def _cell(value: object, fmt: str) -> str:
    if value is None:
        return "&ndash;"
    if isinstance(value, Mapping):  # e.g. timings: {"stage": ms}
        return "<br>".join(
            f"{html.escape(str(k))}: {_cell(v, fmt)}" for k, v in value.items()
        )
    try:
        return html.escape(fmt.format(value))
    except (ValueError, TypeError):
        return html.escape(str(value))


def write_html(
    path: str | os.PathLike,
    title: str,
    rows: Sequence[Mapping[str, object]],
    images: Sequence[tuple[str, str]],
    notes: str = "",
) -> Path:
    """Write one self-contained ``report.html``.

    Parameters
    ----------
    path : output HTML file (written atomically).
    title : page title (escaped).
    rows : one dict per garment/pose with the keys of :data:`COLUMNS`; missing values
        show as a dash; ``timings_ms`` may be a number or a ``{stage: ms}`` dict.
    images : ``(caption, png_path)`` with ``png_path`` relative to the HTML's folder.
    notes : free text shown preformatted at the end (escaped).

    Raises
    ------
    RedressError
        A referenced image does not exist or its path is not relative.
    """
    path = Path(path)
    for _, rel in images:
        if Path(rel).is_absolute() or not (path.parent / rel).is_file():
            raise RedressError(f"report image {rel!r} missing next to {path}")
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in COLUMNS)
    body_rows = []
    for row in rows:
        cells = []
        for key, _, fmt in COLUMNS:
            cls = "" if key in ("garment", "pose") else ' class="num"'
            cells.append(f"<td{cls}>{_cell(row.get(key), fmt)}</td>")
        body_rows.append("<tr>" + "".join(cells) + "</tr>")
    figures = "\n".join(
        f'<figure><img src="{html.escape(Path(rel).as_posix(), quote=True)}" '
        f'alt="{html.escape(cap, quote=True)}"><figcaption>{html.escape(cap)}</figcaption></figure>'
        for cap, rel in images
    )
    notes_html = f"<h2>Notes</h2><pre>{html.escape(notes)}</pre>" if notes else ""
    doc = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>\n"
        f"<h1>{html.escape(title)}</h1>\n<h2>Summary</h2>\n"
        f"<table><thead><tr>{head}</tr></thead><tbody>\n" + "\n".join(body_rows)
        + f"\n</tbody></table>\n<h2>Maps</h2>\n{figures}\n{notes_html}\n</body></html>\n"
    )
    return write_bytes_atomic(path, doc.encode("utf-8"))
