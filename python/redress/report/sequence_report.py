"""The fit report of a dressed sequence, written frame by frame as the frames are dressed.

Into ``out_dir`` :class:`SequenceReport` writes:

* ``maps/frame_<k>.npz``: the fit maps of every frame (:meth:`FitMaps.save_npz`: per-vertex
  curvature, strain, signed distance, pinched);
* ``frame_<k>_{strain,curvature}.png``: front/back/side renderings of the sampled frames
  (evenly spaced, first and last included); with the garment's UVs also
  ``frame_<k>_{strain_u,strain_v,shear}.png``, the stretch along the pattern's threads and
  their shear (:data:`redress.report.fit_report.FABRIC_MAPS`);
* ``strip_<map>.png`` for each of those maps: the sampled frames side by side (front
  view), the garment over time;
* ``timeline.png``: stretch p99 (and the threads' u and v p99 and shear p99, with UVs),
  cusp share, temporal measure, inside count and time per frame, over the frames;
* ``strain.gif``: the strain map played over the sequence (front view; at most
  :data:`GIF_FRAMES` frames, evenly spaced, at the sequence's frame rate);
* ``preview.glb``: the body and the garment animated over the same frames (morph
  targets), the garment coloured by the largest strain each vertex reaches in them: turn
  it around in a browser's glTF viewer or in Blender;
* ``report.html``: the strips, the timeline, one summary row per frame and the sampled maps.

Memory holds one front image per sampled frame, a few numbers per frame and the positions
of at most :data:`GIF_FRAMES` frames (the preview), whatever the length of the sequence.
"""

from __future__ import annotations

import os
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from redress.errors import InvalidOptionError
from redress.report._files import write_bytes_atomic
from redress.report.colormap import mark_pinched
from redress.report.fit_report import FABRIC_MAPS, FitMaps, _legend, _map_colors, _scales, summary_row
from redress.report.html import write_html
from redress.report.render import ViewRenderer, figure_png

__all__ = ["SequenceReport", "sampled_frames"]

#: Maps drawn per sampled frame and in the strips (and :data:`FABRIC_MAPS` with UVs).
SEQUENCE_MAPS = ("strain", "curvature")
#: Target of the temporal measure drawn on the timeline (mm, the sequences issue).
TEMPORAL_TARGET_MM = 5.0
#: Most frames in the animated strain map (a long sequence is played with a stride).
GIF_FRAMES = 60
#: Size of the animated map's pictures, pixels.
GIF_SIZE = (240, 360)


def sampled_frames(n_frames: int, count: int) -> list[int]:
    """``count`` frame indices spread evenly over ``n_frames`` (first and last included)."""
    if n_frames <= 0 or count <= 0:
        return []
    return sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, min(count, n_frames))})


class SequenceReport:
    """Stream the frames of a dressed sequence into a fit report folder.

    Parameters
    ----------
    out_dir : folder to write into (created).
    garment : garment name, for titles and the summary table.
    n_frames : frames in the sequence (to spread the sampled frames; the report of a
        sequence stopped early covers the frames added).
    samples : frames rendered (evenly spaced, first and last included).
    max_ratio : top of the strain scale (``l / l0``, 1.2 = 120 %).
    size : ``(width, height)`` of each rendered view, pixels.
    fps : frame rate of the sequence (the animated map plays at it, stride included).
    """

    def __init__(self, out_dir: str | os.PathLike, garment: str, n_frames: int, *,
                 samples: int = 8, max_ratio: float = 1.2,
                 size: tuple[int, int] = (384, 576), fps: float = 24.0) -> None:
        if samples < 1:
            raise InvalidOptionError(f"a sequence report pictures at least 1 frame "
                                     f"(--report-frames), got {samples}")
        self.out = Path(out_dir)
        if self.out.exists() and not self.out.is_dir():
            raise InvalidOptionError(f"report folder {self.out} is a file")
        (self.out / "maps").mkdir(parents=True, exist_ok=True)
        self.garment, self.n_frames, self.size = garment, int(n_frames), size
        self.samples = set(sampled_frames(self.n_frames, samples))
        self.stride = max(1, -(-self.n_frames // GIF_FRAMES))
        self.fps = fps if fps > 0 else 24.0
        self.gif: list[Any] = []
        #: The preview's frames: (time s, body (nb, 3), garment (n, 3)) float32, and the
        #: largest strain (l / l0 - 1) each garment vertex reached in them.
        self.preview: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.preview_faces: tuple[np.ndarray, np.ndarray] | None = None
        self.worst_stretch: np.ndarray | None = None
        self.gif_extent: tuple[float, float] | None = None
        self.scales = _scales(max_ratio)
        self.legend = _legend(max_ratio)
        self.rows: list[dict] = []
        self.series: dict[str, list[float]] = {k: [] for k in (
            "stretch_p99_pct", "cusp_pct", "temporal_p99_mm", "inside_count", "ms",
            "strain_u_p99_pct", "strain_v_p99_pct", "shear_p99_deg")}
        self.front: dict[str, list[tuple[int, np.ndarray]]] = {
            m: [] for m in SEQUENCE_MAPS + FABRIC_MAPS}
        self.pictures: list[tuple[str, str]] = []
        self.written: list[Path] = []

    def add(self, frame: int, maps: FitMaps, body_vertices: np.ndarray,
            body_faces: np.ndarray, figures: dict[str, Any] | None = None,
            temporal_mm: float | None = None) -> None:
        """Add frame ``frame``: its maps (``redress.quality.fit_maps``), the posed body
        ``(nb, 3)`` with its faces, table figures (keys of
        :data:`redress.report.html.COLUMNS`, e.g. ``timings_ms``) and the temporal measure
        from the frame before (mm; ``None`` on the first)."""
        stem = f"frame_{frame:04d}"
        self.written.append(maps.save_npz(self.out / "maps" / f"{stem}.npz"))
        row = summary_row(self.garment, f"frame {frame}", maps, figures)
        self.rows.append(row)
        ms = row.get("timings_ms")
        if isinstance(ms, dict):
            ms = ms.get("total")
        for key, value in (("stretch_p99_pct", row["stretch_p99_pct"]),
                           ("cusp_pct", row["cusp_pct"]), ("inside_count", row["inside_count"]),
                           ("temporal_p99_mm", temporal_mm), ("ms", ms),
                           *((k, row.get(k)) for k in ("strain_u_p99_pct", "strain_v_p99_pct",
                                                       "shear_p99_deg"))):
            self.series[key].append(np.nan if value is None else float(value))
        if frame % self.stride == 0:
            self._gif_frame(frame, maps, body_vertices, body_faces)
            self._preview_frame(frame, maps, body_vertices, body_faces)
        if frame not in self.samples:
            return
        colors = _map_colors(maps, self.scales)
        views = ("front", "back", "side")
        renderer = ViewRenderer(body_vertices, body_faces, maps.vertices, maps.faces, views,
                                self.size)
        for name in (m for m in SEQUENCE_MAPS + FABRIC_MAPS if m in colors):
            images = renderer.images(colors[name])
            png = f"{stem}_{name}.png"
            caption = f"{self.garment}, frame {frame}: {name}"
            self.written.append(figure_png(self.out / png, images, caption, self.scales[name],
                                           self.legend[name], captions=list(views)))
            self.pictures.append((caption, png))
            self.front[name].append((frame, images[0]))

    def _strain_colors(self, maps: FitMaps) -> np.ndarray:
        return mark_pinched(self._strain_colors_of(maps.stretch), maps.pinched)

    def _gif_frame(self, frame: int, maps: FitMaps, body_vertices: np.ndarray,
                   body_faces: np.ndarray) -> None:
        from PIL import Image, ImageDraw

        colors = self._strain_colors(maps)
        # One scale for the whole animation: the first frame's extent with room to move.
        renderer = ViewRenderer(body_vertices, body_faces, maps.vertices, maps.faces,
                                ("front",), GIF_SIZE, extent=self.gif_extent)
        if self.gif_extent is None:
            self.gif_extent = (1.3 * renderer.extent[0], 1.1 * renderer.extent[1])
            renderer = ViewRenderer(body_vertices, body_faces, maps.vertices, maps.faces,
                                    ("front",), GIF_SIZE, extent=self.gif_extent)
        img = renderer.images(colors)[0]
        pic = Image.fromarray(img)
        ImageDraw.Draw(pic).text((6, 6), f"frame {frame}", fill=(0, 0, 0))
        self.gif.append(pic.convert("P", palette=Image.Palette.ADAPTIVE, colors=255))

    def _preview_frame(self, frame: int, maps: FitMaps, body_vertices: np.ndarray,
                       body_faces: np.ndarray) -> None:
        self.preview.append((frame / self.fps, np.asarray(body_vertices, np.float32),
                             np.asarray(maps.vertices, np.float32)))
        self.preview_faces = (np.asarray(body_faces), np.asarray(maps.faces))
        s = np.asarray(maps.stretch, np.float64)
        self.worst_stretch = s if self.worst_stretch is None else np.maximum(
            self.worst_stretch, s)

    def _write_preview(self, path: Path) -> Path:
        from redress.io.glb import GlbMesh, write_glb

        times = np.array([t for t, _, _ in self.preview])
        body_f, garment_f = self.preview_faces  # type: ignore[misc]
        colors = self._strain_colors_of(self.worst_stretch)
        grey = np.full((len(self.preview[0][1]), 3), 200, np.uint8)
        write_glb(path, [
            GlbMesh("body", self.preview[0][1], body_f, colors=grey,
                    morph_frames=np.stack([b for _, b, _ in self.preview]), frame_times=times),
            GlbMesh(self.garment, self.preview[0][2], garment_f, colors=colors,
                    morph_frames=np.stack([g for _, _, g in self.preview]), frame_times=times),
        ])
        return path

    def _strain_colors_of(self, stretch: np.ndarray | None) -> np.ndarray:
        return self.scales["strain"].colors(100 * (1 + np.asarray(stretch)))

    def abort(self) -> None:
        """Remove the files written so far (a sequence that failed leaves no report)."""
        for path in self.written:
            path.unlink(missing_ok=True)
        self.written.clear()
        for folder in (self.out / "maps", self.out):
            try:
                folder.rmdir()  # only if empty: never a folder holding the user's files
            except OSError:
                pass

    def close(self, notes: str = "") -> Path:
        """Write the strips, the timeline and ``report.html``; return the HTML's path."""
        strips = []
        for name in SEQUENCE_MAPS + FABRIC_MAPS:
            shots = self.front[name]
            if not shots:
                continue
            png = f"strip_{name}.png"
            caption = f"{self.garment} over the sequence: {name} (front)"
            figure_png(self.out / png, [img for _, img in shots], caption, self.scales[name],
                       self.legend[name], captions=[f"frame {k}" for k, _ in shots])
            strips.append((caption, png))
        images = strips
        if self.gif:
            buf = BytesIO()
            self.gif[0].save(buf, format="GIF", save_all=True, append_images=self.gif[1:],
                             duration=max(20, int(round(1000 * self.stride / self.fps))), loop=0)
            self.written.append(write_bytes_atomic(self.out / "strain.gif", buf.getvalue()))
            images = images + [(f"{self.garment}: strain over the sequence (front, every "
                                f"{self.stride} frame{'s' if self.stride > 1 else ''})",
                                "strain.gif")]
        if self.rows:
            self._timeline(self.out / "timeline.png")
            images = images + [(f"{self.garment}: figures per frame", "timeline.png")]
        if len(self.preview) > 1:
            self.written.append(self._write_preview(self.out / "preview.glb"))
            notes = (notes + "\n" if notes else "") + (
                f"preview.glb: body and garment over {len(self.preview)} frames (every "
                f"{self.stride}), the garment coloured by the largest strain each vertex "
                "reaches; open it in a browser glTF viewer or in Blender.")
        return write_html(self.out / "report.html",
                          f"redress sequence report: {self.garment}, {len(self.rows)} of "
                          f"{self.n_frames} frames", self.rows, images + self.pictures, notes)

    def _timeline(self, path: Path) -> Path:
        from matplotlib.figure import Figure

        s = {k: np.asarray(v, dtype=np.float64) for k, v in self.series.items()}
        frames = np.arange(len(self.rows))
        stretch = [("stretch_p99_pct", "stretch p99 (%)"), ("cusp_pct", "cusp measure (%)")]
        threads = [(k, label) for k, label in (("strain_u_p99_pct", "thread u p99 (%)"),
                                               ("strain_v_p99_pct", "thread v p99 (%)"))
                   if np.isfinite(s[k]).any()]
        shear = [("shear_p99_deg", "thread shear p99 (deg)")]
        panels = (
            (*stretch, *threads),
            *((tuple(shear),) if np.isfinite(s["shear_p99_deg"]).any() else ()),
            (("temporal_p99_mm", "temporal p99 (mm)"),),
            (("inside_count", "inside count"),),
            (("ms", "time per frame (ms)"),),
        )
        fig = Figure(figsize=(8.0, 2.0 * len(panels)), dpi=100)
        axes = fig.subplots(len(panels), 1, sharex=True)
        for ax, lines in zip(axes, panels):
            for key, label in lines:
                ax.plot(frames, s[key], marker=".", label=label)
            if lines[0][0] == "temporal_p99_mm":
                ax.axhline(TEMPORAL_TARGET_MM, color="0.5", ls="--", lw=1,
                           label=f"target {TEMPORAL_TARGET_MM:g} mm")
            if lines[0][0] == "inside_count":
                ax.set_ylim(bottom=0, top=max(1.0, float(np.nanmax(s["inside_count"], initial=0))
                                              * 1.1))
            ax.legend(fontsize=8, loc="upper left")
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("frame")
        fig.suptitle(f"{self.garment}: figures per frame")
        fig.tight_layout()
        buf = BytesIO()
        fig.savefig(buf, format="png")
        return write_bytes_atomic(path, buf.getvalue())
