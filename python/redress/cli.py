"""Command-line interface: ``redress dress | batch | report | sequence | demo``.

Every user error (a :class:`~redress.errors.RedressError`, a missing or unreadable file)
prints one line ``redress: error: <message>`` on stderr and exits with code 2; every file
is written atomically, so an error never leaves a partial output. Ctrl-C exits with 130
(``redress sequence`` and ``redress batch`` first close their output on the frames or
poses done).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Sequence
from contextlib import ExitStack, suppress
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .errors import InvalidOptionError, MeshFormatError, MeshMismatchError, RedressError

__all__ = ["main"]

#: Bundled demo cases: (body folder, garment stem); poses are :data:`DEMO_POSES`.
DEMO_CASES = (("female", "female_sportsuit01"), ("male", "male_casualsuit03"))
DEMO_POSES = ("run01", "fight01")


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one ``redress: error:`` line, exit code 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"redress: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(2)


# ----------------------------------------------------------------------------- helpers


def _ms(t0: float) -> float:
    return 1000.0 * (time.perf_counter() - t0)


def _jsonable(x: Any) -> Any:
    """Numpy scalars/arrays and paths -> plain JSON values (non-finite floats -> None)."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    return x


def _write_json(path: str | Path, data: dict) -> None:
    from .io.atomic import atomic_write

    with atomic_write(path, "w") as f:
        json.dump(_jsonable(data), f, indent=2)
        f.write("\n")


def _read_mask(path: str | None, n: int) -> np.ndarray | None:
    """Self-contact mask ``(n,)`` bool from a ``.npy`` file, or None."""
    if path is None:
        return None
    p = Path(path)
    if not p.is_file():
        raise MeshFormatError(f"self-contact mask not found: {p}")
    try:
        mask = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise MeshFormatError(f"cannot read self-contact mask {p}: {exc}") from None
    mask = np.asarray(mask).ravel()
    if mask.shape != (n,):
        raise MeshMismatchError(f"self-contact mask {p} has {mask.size} entries, body has {n}")
    return mask.astype(bool)


def _posed(path: str, rest: Any) -> np.ndarray:
    """Posed body vertices from ``path``: the rest body's vertex count and triangles."""
    from .api import posed_points
    from .io.mesh import read_mesh

    return posed_points(read_mesh(path), rest, f"posed body {path}")


def _options(args: argparse.Namespace) -> tuple[dict, dict]:
    """(bind options, dress options) given on the command line."""
    bind_opts = {k: getattr(args, k, None) for k in ("clearance", "threshold", "anchor",
                                                     "relax_iterations", "proxy_above",
                                                     "proxy_vertices", "unit")}
    dress_opts = {k: getattr(args, k, None) for k in (
        "clearance", "threshold", "compression", "drape_steps", "fabric", "rotation", "threads",
        "relax_iterations", "stretch_cap", "cusp_steps", "wrap_relax_iterations",
        "crossing_repair")}
    return ({k: v for k, v in bind_opts.items() if v is not None},
            {k: v for k, v in dress_opts.items() if v is not None})


def _table_figures(fig: dict, timings_ms: Any) -> dict:
    """Quality figures under the keys of the HTML summary table."""
    return {"inside_count": fig["inside"], "pinched_count": fig["pinched"],
            "stretch_p99_pct": 100 * fig["stretch_p99"],
            "stretch_max_pct": 100 * fig["stretch_max"],
            "clearance_error_mm": fig["clearance_error_mm"], "cusp_pct": 100 * fig["cusp_share"],
            "timings_ms": timings_ms}


def _entry(garment: str, pose: str, result: Any, fig: dict) -> Any:
    from .quality import fit_maps
    from .report import ReportEntry

    return ReportEntry(garment, pose, fit_maps(result), result.body_vertices,
                       result.binding.body_rest.faces,
                       _table_figures(fig, result.timings_ms.get("total")))


# ----------------------------------------------------------------------------- dress


def _check_outputs(garments: list[str], outputs: list[str]) -> None:
    """One ``--output`` per ``--garment``, no path twice (the second would overwrite)."""
    if len(outputs) != len(garments):
        raise InvalidOptionError(f"{len(garments)} --garment but {len(outputs)} --output given")
    seen: dict[Path, str] = {}
    for o in outputs:
        key = Path(o).expanduser().resolve()
        if key in seen:
            raise InvalidOptionError(f"--output {o} given twice (it is also {seen[key]})"
                                     if seen[key] != o else f"--output {o} given twice")
        seen[key] = o


def _cmd_dress(args: argparse.Namespace) -> int:
    from .api import bind
    from .io.mesh import WRITE_SUFFIXES, read_mesh, write_mesh
    from .quality import figures

    garments, outputs = args.garment, args.output
    _check_outputs(garments, outputs)
    for o in outputs:  # before any work: a dress is not wasted on a file it cannot write
        if Path(o).suffix.lower() not in WRITE_SUFFIXES:
            raise InvalidOptionError(f"unsupported output format {Path(o).suffix!r} for {o} "
                                     f"(use one of {', '.join(WRITE_SUFFIXES)})")
    if args.split_pieces and len(garments) != 1:
        raise InvalidOptionError("--split-pieces takes exactly one --garment")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    meshes = [read_mesh(g) for g in garments]
    rest = read_mesh(args.body_rest)
    posed = _posed(args.body_posed, rest)
    timings["read"] = _ms(t0)
    bind_opts, dress_opts = _options(args)
    t0 = time.perf_counter()
    if args.split_pieces or len(meshes) > 1:
        from . import layers  # written by the lead; imported only when needed

        layer_opts = {**bind_opts, "inner_yield": not args.no_inner_yield}
        binder = (layers.bind_pieces(meshes[0], rest, order=None, **layer_opts)
                  if args.split_pieces else layers.bind_layers(meshes, rest, **layer_opts))
        timings["bind"] = _ms(t0)
        t0 = time.perf_counter()
        results = binder.dress(posed, **dress_opts)
        results = [results] if args.split_pieces else list(results)
    else:
        binding = bind(meshes[0], rest, **bind_opts)
        timings["bind"] = _ms(t0)
        t0 = time.perf_counter()
        results = [binding.dress(posed, **dress_opts)]
    timings["dress"] = _ms(t0)
    t0 = time.perf_counter()
    mask = _read_mask(args.self_contact, len(rest.vertices))
    figs = [figures(r, mask) for r in results]
    timings["figures"] = _ms(t0)
    t0 = time.perf_counter()
    for mesh, result, out in zip(meshes, results, outputs):
        write_mesh(out, result.vertices, template=mesh,
                   meters_per_unit=result.binding.unit_scale)
    timings["write"] = _ms(t0)
    pose = Path(args.body_posed).stem
    names = [Path(g).stem for g in garments]
    if args.report_dir:
        from .report import write_fit_report

        html = write_fit_report(args.report_dir, [
            _entry(n, pose, r, f) for n, r, f in zip(names, results, figs)])
        print(f"fit report: {html}", file=sys.stderr)
    if args.report:
        layers_json = [{"garment": n, "output": o, "timings_ms": r.timings_ms,
                        "report": r.report, "repair": r.binding.repair_report, "figures": f}
                       for n, o, r, f in zip(names, outputs, results, figs)]
        data = {"pose": pose, "body_rest": args.body_rest, "body_posed": args.body_posed,
                **layers_json[0], "timings_ms": {**timings, "core": results[0].timings_ms}}
        if len(layers_json) > 1:
            data["garment"] = names
            data["layers"] = layers_json
            for entry, y in zip(layers_json, binder.yield_reports):
                entry["inner_yield"] = y
        _write_json(args.report, data)
    where = "outside self-contact" if args.self_contact else "incl. self-contact zones"
    for n, f in zip(names, figs):
        print(f"{n} / {pose}: inside {f['inside']} ({where}), pinched {f['pinched']}, stretch p99 "
              f"{100 * f['stretch_p99']:.1f} %, crossing edges "
              f"{100 * f['crossing_edge_share']:.2f} %, dress {timings['dress']:.0f} ms",
              file=sys.stderr)
    return 0


# ----------------------------------------------------------------------------- report


def _cmd_report(args: argparse.Namespace) -> int:
    from .api import check_handedness
    from .io.mesh import read_mesh
    from .io.vertex_uv import without_seam_copies
    from .quality import figures_for_vertices, signed_distance
    from .report import ReportEntry, compare_report, write_fit_report
    from .report import fit_maps as maps_of

    garment = read_mesh(args.garment)
    rest = read_mesh(args.body_rest)
    body_v = _posed(args.body_posed, rest)
    check_handedness(body_v, rest, f"posed body {args.body_posed}")
    body_f = rest.faces
    mask = _read_mask(args.self_contact, len(body_v))
    if args.compare:
        paths = args.compare
        labels = args.labels or [Path(p).stem for p in paths]
        if len(labels) != len(paths):
            raise InvalidOptionError(f"{len(paths)} results but {len(labels)} --labels")
        if len(set(labels)) != len(labels):
            raise InvalidOptionError(f"--labels must be distinct, got {labels}")
    elif args.result:
        paths, labels = [args.result], [Path(args.result).stem]
    else:
        raise InvalidOptionError("give --result RESULT.obj or --compare A.obj B.obj")
    from .api import unit_scale

    scale = unit_scale(args.unit if args.unit is not None else "m")
    results, sds, figs = {}, {}, {}
    for label, p in zip(labels, paths):
        found = read_mesh(p).vertices
        # A glTF result may carry copies of its seam vertices after the garment's own.
        v = without_seam_copies(found, len(garment.vertices))
        if v is None:
            raise MeshMismatchError(
                f"result {p} has {len(found)} vertices but the garment has "
                f"{len(garment.vertices)}")
        fig = figures_for_vertices(v, garment, body_v, body_f, mask, unit=args.unit)
        results[label], sds[label] = v, signed_distance(body_v, body_f, v)[0] * scale
        figs[label] = fig
    gname, pose = Path(args.garment).stem, Path(args.body_posed).stem
    uv = (garment.texcoords, garment.face_texcoords) if garment.has_uv else None
    if args.compare:
        html = compare_report(
            args.out, (body_v, body_f), (garment.vertices, garment.faces), results, sds,
            figures={k: _table_figures(f, None) for k, f in figs.items()},
            garment=gname, pose=pose, max_ratio=args.max_strain, uv=uv,
            polygon_sizes=garment.polygon_sizes)
    else:
        label = labels[0]
        texcoords, face_texcoords = uv if uv is not None else (None, None)
        maps = maps_of(garment.vertices, results[label], garment.faces, sds[label],
                       np.zeros(len(garment.vertices), bool), texcoords=texcoords,
                       face_texcoords=face_texcoords, polygon_sizes=garment.polygon_sizes)
        html = write_fit_report(args.out, [ReportEntry(
            gname, pose, maps, body_v, body_f, _table_figures(figs[label], None))],
            max_ratio=args.max_strain)
    _write_json(Path(args.out) / "figures.json",
                {"garment": gname, "pose": pose, "results": dict(zip(labels, paths)),
                 "figures": figs})
    for label, f in figs.items():
        print(f"{label}: inside {f['inside']}, crossing edges {f['crossing_edges']}, stretch "
              f"p99 {100 * f['stretch_p99']:.1f} %, clearance error "
              f"{f['clearance_error_mm']:.2f} mm", file=sys.stderr)
    print(f"report: {html}")
    return 0


# ----------------------------------------------------------------------------- sequence


def _bound_points(anchors: tuple, body_v: np.ndarray, body_f: np.ndarray) -> np.ndarray:
    """Body points ``(n, 3)`` the garment vertices are bound to: barycentric on triangles."""
    tri, bary = np.asarray(anchors[0]), np.asarray(anchors[1])
    return np.einsum("nk,nkj->nj", bary, body_v[body_f[tri]])


def temporal_p99_mm(prev_garment: np.ndarray, garment: np.ndarray, prev_bound: np.ndarray,
                    bound: np.ndarray, unit_scale: float = 1.0) -> float:
    """p99 over vertices of |garment displacement - bound body point displacement|, mm
    (positions in a unit of ``unit_scale`` metres)."""
    d = (garment - prev_garment) - (bound - prev_bound)
    return float(1000.0 * unit_scale * np.percentile(np.linalg.norm(d, axis=1), 99))


def _summary(per_frame: list[dict]) -> dict:
    """Mean and max over frames of the numeric per-frame figures."""
    out: dict[str, Any] = {"frames": len(per_frame)}
    if not per_frame:
        return out
    keys = [k for k, v in per_frame[0]["figures"].items() if isinstance(v, (int, float))]
    for k in keys:
        vals = np.array([f["figures"][k] for f in per_frame], dtype=float)
        out[k] = {"mean": float(np.nanmean(vals)), "max": float(np.nanmax(vals))}
    temp = [f["temporal_p99_mm"] for f in per_frame if f["temporal_p99_mm"] is not None]
    if temp:
        out["temporal_p99_mm"] = {"mean": float(np.mean(temp)), "max": float(np.max(temp))}
    ms = np.array([f["timings_ms"]["total"] for f in per_frame])
    out["frame_ms"] = {"mean": float(ms.mean()), "max": float(ms.max())}
    return out


class _DeferredInterrupt:
    """Holds Ctrl-C back while every output of one frame is appended (so the files of
    several layers stop on the same frame), then raises it."""

    def __enter__(self) -> _DeferredInterrupt:
        import signal
        import threading

        self.hit = False
        self.old = None
        if threading.current_thread() is threading.main_thread():
            self.old = signal.signal(signal.SIGINT, self._hold)
        return self

    def _hold(self, signum: int, frame: Any) -> None:
        self.hit = True

    def __exit__(self, *exc: object) -> None:
        import signal

        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
        if self.hit:
            raise KeyboardInterrupt


def _animation(text: str) -> int | str:
    """``--animation``: an index when it is a number, else a name."""
    return int(text) if text.isdigit() else text


def _cmd_sequence(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from . import quality
    from .io.frames import open_frame_sink, read_frames
    from .io.mesh import read_mesh

    garments, outputs = args.garment, args.output
    _check_outputs(garments, outputs)
    if args.split_pieces and len(garments) != 1:
        raise InvalidOptionError("--split-pieces takes exactly one --garment")
    meshes = [read_mesh(g) for g in garments]
    if args.body_rest is None:
        avatar = Path(args.frames).suffix.lower() in (".glb", ".gltf", ".usd", ".usda", ".usdc",
                                                      ".usdz")
        if not avatar:
            raise InvalidOptionError("--body-rest is needed unless --frames is an avatar file "
                                     "(.glb/.gltf/.usd*) holding the body")
        args.body_rest = args.frames  # its body as stored: the bind pose
    rest = read_mesh(args.body_rest)
    if args.animation != "0" and Path(args.frames).suffix.lower() not in (".glb", ".gltf"):
        raise InvalidOptionError(f"--animation picks one of a glTF avatar's animations; "
                                 f"{args.frames} is not a .glb/.gltf file")
    frames = read_frames(args.frames, n_vertices=len(rest.vertices), faces=rest.faces,
                         animation=_animation(args.animation))
    if args.fps is None:  # the animation's own rate (USD, glTF), else 24
        args.fps = frames.fps or 24.0
    mask = _read_mask(args.self_contact, len(rest.vertices))
    bind_opts, dress_opts = _options(args)
    for key in ("inertia", "relax_iterations", "drape_steps", "rounds", "adjust_passes"):
        value = getattr(args, f"sequence_{key}", None)
        if value is not None:
            dress_opts[f"sequence_{key}"] = value
    t0 = time.perf_counter()
    stream, anchors, repairs, scale = _sequence_stream(args, meshes, rest, frames, bind_opts,
                                                       dress_opts)
    bind_ms = _ms(t0)
    names = [Path(g).stem for g in garments]
    layered = len(outputs) > 1
    per_frame: list[list[dict]] = [[] for _ in outputs]
    interrupted = False
    reports: list[Any] = []
    if args.report_dir:
        from .report import SequenceReport

        # Layers of the same file name get their position in front: one folder each.
        folders = [f"{k}_{n}" if names.count(n) > 1 else n for k, n in enumerate(names)]
        reports = [SequenceReport(Path(args.report_dir) / d if layered else args.report_dir, n,
                                  len(frames), samples=args.report_frames, fps=args.fps)
                   for d, n in zip(folders, names)]
    sinks = [open_frame_sink(o, m.faces, template=m, fps=args.fps, meters_per_unit=scale)
             for o, m in zip(outputs, meshes)]
    t_start = time.perf_counter()
    prev: list[Any] = [None] * len(outputs)
    try:
        with tqdm(total=len(frames), unit="frame", desc="dressing", file=sys.stderr,
                  disable=args.quiet) as bar:
            t0 = time.perf_counter()
            for results in stream:
                dress_ms = _ms(t0)
                rows = []
                for i, result in enumerate(results):
                    fig = quality.figures(result, mask, exact=args.exact)
                    bound = _bound_points(anchors[i], result.body_vertices, rest.faces)
                    temporal = None if prev[i] is None else temporal_p99_mm(
                        prev[i][0], result.vertices, prev[i][1], bound, scale)
                    rows.append({"frame": len(per_frame[i]), "timings_ms": {
                        **result.timings_ms, "total": dress_ms}, "figures": fig,
                        "temporal_p99_mm": temporal, "report": result.report})
                    prev[i] = (result.vertices, bound)
                with _DeferredInterrupt():
                    for sink, result, rows_i, row in zip(sinks, results, per_frame, rows):
                        sink.append(result.vertices)
                        rows_i.append(row)
                # After the outputs: a report never holds a frame its output lacks.
                for report, result, row in zip(reports, results, rows):
                    report.add(row["frame"], quality.fit_maps(result), result.body_vertices,
                               rest.faces, _table_figures(row["figures"], dress_ms),
                               row["temporal_p99_mm"])
                bar.update(1)
                t0 = time.perf_counter()
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        for sink in sinks:
            sink.abort()
        for report in reports:
            report.abort()
        raise
    for sink in sinks:
        sink.close()
    total_ms = _ms(t_start)
    pages = [report.close() for report in reports]
    if layered and pages:
        pages = [_layer_index(Path(args.report_dir), names, pages)]
    for page in pages:
        print(f"sequence report: {page}", file=sys.stderr)
    done = len(per_frame[0])
    if args.report:
        entries = [{"garment": n, "output": o, "repair": r, "summary": _summary(pf),
                    "per_frame": pf}
                   for n, o, r, pf in zip(names, outputs, repairs, per_frame)]
        data = {**entries[0], "frames": args.frames, "fps": args.fps,
                "interrupted": interrupted, "n_frames": done,
                "timings_ms": {"bind": bind_ms, "total": total_ms}}
        if layered:
            data.update(garment=names, output=outputs, layers=entries)
            for k in ("repair", "summary", "per_frame"):
                data.pop(k)
        _write_json(args.report, data)
    rate = done / max(total_ms / 1000.0, 1e-9)
    print(f"{'interrupted: ' if interrupted else ''}{done} of {len(frames)} frames "
          f"written to {', '.join(outputs)} ({rate:.1f} frames/s)", file=sys.stderr)
    return 130 if interrupted else 0


def _layer_index(folder: Path, names: list[str], pages: list[Path]) -> Path:
    """``folder/index.html`` linking each layer's sequence report (inner first)."""
    import html

    from .report._files import write_bytes_atomic

    items = "".join(
        f'<li><a href="{html.escape(p.relative_to(folder).as_posix())}">{html.escape(n)}</a></li>'
        for n, p in zip(names, pages))
    text = ("<!doctype html><meta charset='utf-8'><title>redress layered sequence</title>"
            "<h1>redress layered sequence</h1><p>One report per layer, inner first:</p>"
            f"<ol>{items}</ol>")
    return write_bytes_atomic(folder / "index.html", text.encode())


def _sequence_stream(args: argparse.Namespace, meshes: list[Any], rest: Any, frames: Any,
                     bind_opts: dict, dress_opts: dict) -> tuple[Any, list, list, float]:
    """Bind and start the lazy per-frame dressing: (iterator of per-frame result lists,
    one per output; the body anchors of each output for the temporal measure; each
    output's repair report; metres per mesh unit)."""
    if args.split_pieces or len(meshes) > 1:
        from . import layers

        layer_opts = {**bind_opts, "inner_yield": not args.no_inner_yield}
        if args.split_pieces:
            pieces = layers.bind_pieces(meshes[0], rest, order=None, **layer_opts)
            bound = np.empty_like(meshes[0].vertices)
            for idx, b in zip(pieces.piece_vertices, pieces.layers.bindings):
                bound[idx] = b.bound_vertices
            stream = ([r] for r in pieces.dress_sequence(frames, **dress_opts))
            repairs = [[b.repair_report for b in pieces.layers.bindings]]
            return (stream, [layers.body_anchors(bound, rest)], repairs,
                    pieces.layers.bindings[0].unit_scale)
        lb = layers.bind_layers(meshes, rest, **layer_opts)
        anchors = [layers.body_anchors(b.bound_vertices, rest) for b in lb.bindings]
        return (lb.dress_sequence(frames, **dress_opts), anchors,
                [b.repair_report for b in lb.bindings], lb.bindings[0].unit_scale)
    from .api import bind

    binding = bind(meshes[0], rest, **bind_opts)
    stream = ([r] for r in binding.dress_sequence(frames, **dress_opts))
    return stream, [binding.anchors], [binding.repair_report], binding.unit_scale


# ----------------------------------------------------------------------------- batch

#: Poses held in memory between the check pass and the dressing pass (beyond it, each pose
#: is read twice: once to check every input before anything is written, once to dress).
BATCH_CACHE_BYTES = 512 * 2**20


class _Poses:
    """The posed bodies of ``redress batch``: every ``--poses`` input opened as frames,
    one output name per pose (a mesh file's stem; a stack's stem and index)."""

    def __init__(self, paths: Sequence[str], n_vertices: int, faces: np.ndarray) -> None:
        from .io.frames import read_frames
        from .io.usd import USD_SUFFIXES

        self.items: list[tuple[str, str, Any, int]] = []  # (name, source, frames, index)
        for path in paths:
            frames = read_frames(path, n_vertices=n_vertices, faces=faces)
            p = Path(path)
            if p.is_dir():
                names = [Path(n).stem for n in frames.names]
            elif (p.suffix.lower() in (".npz", ".npy", ".pc2", ".glb", ".gltf", *USD_SUFFIXES)
                  and len(frames) > 1):
                names = [f"{p.stem}_{i:04d}" for i in range(len(frames))]
            else:
                names = [p.stem]
            self.items += [(n, f"{path}" + (f"[{i}]" if len(frames) > 1 and not p.is_dir()
                                            else ""), frames, i) for i, n in enumerate(names)]
        seen: dict[str, str] = {}
        for name, source, _, _ in self.items:
            if name in seen:
                raise InvalidOptionError(f"two poses would be written as {name!r}: "
                                         f"{seen[name]} and {source}")
            seen[name] = source
        self._cache: list[np.ndarray] | None = None
        if len(self.items) * n_vertices * 24 <= BATCH_CACHE_BYTES:
            self._cache = []

    def __len__(self) -> int:
        return len(self.items)

    def check(self) -> None:
        """Read every pose once (shape, finite values), keeping them if they fit."""
        for _, _, frames, i in self.items:
            v = frames[i]
            if self._cache is not None:
                self._cache.append(v)

    def __iter__(self):
        for k, (_, _, frames, i) in enumerate(self.items):
            yield self._cache[k] if self._cache else frames[i]


def _mask_beside(source: str, n: int) -> np.ndarray | None:
    """``<stem>_selfcontact.npy`` next to a pose mesh file, if there is one."""
    p = Path(source)
    m = p.with_name(f"{p.stem}_selfcontact.npy")
    return _read_mask(str(m), n) if p.is_file() and m.is_file() else None


def _batch_summary(per_pose: list[dict], wall_s: float) -> dict:
    out: dict[str, Any] = {"poses": len(per_pose), "wall_s": wall_s,
                           "poses_per_second": len(per_pose) / max(wall_s, 1e-9)}
    if per_pose:
        for key in ("inside", "pinched", "stretch_p99", "stretch_max"):
            vals = np.array([p["report"][key] for p in per_pose], dtype=float)
            out[key] = {"median": float(np.median(vals)), "max": float(vals.max()),
                        "worst_pose": per_pose[int(np.argmax(vals))]["name"]}
        ms = np.array([p["timings_ms"]["total"] for p in per_pose])
        out["dress_ms"] = {"median": float(np.median(ms)), "max": float(ms.max())}
    return out


def _cmd_batch(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from . import quality
    from .api import bind
    from .io.atomic import atomic_write
    from .io.mesh import read_mesh, write_mesh

    if args.chunk is not None and args.chunk < 1:
        raise InvalidOptionError(f"--chunk must be at least 1, got {args.chunk}")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    garment = read_mesh(args.garment)
    rest = read_mesh(args.body_rest)
    poses = _Poses(args.poses, len(rest.vertices), rest.faces)
    poses.check()
    fallback_mask = _read_mask(args.self_contact, len(rest.vertices))
    timings["read"] = _ms(t0)
    out = Path(args.output)
    stacked = out.suffix.lower() == ".npz"
    if not stacked and out.suffix:
        raise InvalidOptionError(f"--output must be a .npz file or a folder, got {out}")
    bind_opts, dress_opts = _options(args)
    t0 = time.perf_counter()
    binding = bind(garment, rest, **bind_opts)
    timings["bind"] = _ms(t0)
    created = not stacked and not out.exists()
    if not stacked:
        out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    per_pose: list[dict] = []
    done: list[np.ndarray] = []
    report_entries: list[Any] = []
    gname = Path(args.garment).stem
    interrupted = False
    t_start = time.perf_counter()
    try:
        with tqdm(total=len(poses), unit="pose", desc="dressing", file=sys.stderr,
                  disable=args.quiet) as bar:
            results = binding.dress_batch(iter(poses), chunk=args.chunk, **dress_opts)
            for (name, source, _, _), result in zip(poses.items, results):
                entry: dict[str, Any] = {"name": name, "source": source,
                                         "timings_ms": result.timings_ms,
                                         "report": result.report}
                if args.figures or args.report_dir:
                    mask = _mask_beside(source, len(rest.vertices))
                    mask = fallback_mask if mask is None else mask
                    entry["figures"] = quality.figures(result, mask, exact=False)
                    entry["self_contact_mask"] = mask is not None
                rep = _entry(gname, name, result, entry["figures"]) if args.report_dir else None
                # a pose counts as done once written: the reports list exactly those
                if stacked:
                    done.append(result.vertices.astype(np.float32))
                else:
                    path = out / f"{name}.{args.format}"
                    write_mesh(path, result.vertices, template=garment,
                               meters_per_unit=binding.unit_scale)
                    written.append(path)
                    entry["output"] = str(path)
                per_pose.append(entry)
                if rep is not None:
                    report_entries.append(rep)
                bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        # A pose refused by the core (collapsed, another size, mirrored: checks the reading
        # pass does not make) stops the run after earlier chunks were written: leave nothing.
        for path in written:
            path.unlink(missing_ok=True)
        if created:
            with suppress(OSError):
                out.rmdir()
        raise
    wall_s = time.perf_counter() - t_start
    timings["dress"] = 1000.0 * wall_s
    if stacked and done:
        names = np.array([p["name"] for p in per_pose])
        with atomic_write(out, "wb") as f:  # uncompressed: read_frames memory-maps it
            np.savez(f, vertices=np.stack(done), faces=garment.faces, names=names)
    if report_entries:
        from .report import write_fit_report

        html = write_fit_report(args.report_dir, report_entries,
                                title=f"redress batch: {gname} in {len(per_pose)} poses")
        print(f"fit report: {html}", file=sys.stderr)
    s = _batch_summary(per_pose, wall_s)
    if args.report:
        _write_json(args.report, {
            "garment": gname, "body_rest": args.body_rest,
            "output": str(out), "interrupted": interrupted, "n_poses": len(per_pose),
            "options": dress_opts, "timings_ms": timings, "repair": binding.repair_report,
            "summary": s, "per_pose": per_pose})
    worst = (f"; inside {int(sum(p['report']['inside'] for p in per_pose))} in all, stretch "
             f"p99 worst {100 * s['stretch_p99']['max']:.1f} % ({s['stretch_p99']['worst_pose']})"
             if per_pose else "")
    print(f"{'interrupted: ' if interrupted else ''}{len(per_pose)} of {len(poses)} poses "
          f"written to {out} ({s['poses_per_second']:.1f} poses/s){worst}", file=sys.stderr)
    return 130 if interrupted else 0


# ----------------------------------------------------------------------------- demo


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .api import DEFAULT_PROXY_ABOVE
    from .inspect_file import inspect_file

    for path in args.files:
        info = inspect_file(path)
        if args.json:
            print(json.dumps(_jsonable(info)))
            continue
        print(info["path"])
        m = info.get("mesh")
        if m:
            closed = (f"closed, wound {m['wound']}" if m["closed"]
                      else f"open ({m['open_edges']} border edges)")
            print(f"  mesh: {m['vertices']} vertices, {m['triangles']} triangles, "
                  f"{m['pieces']} piece{'s' if m['pieces'] != 1 else ''}, "
                  f"{_uv_words(m)}, {closed}")
            h = m["height_if"]
            print(f"  size {' x '.join(f'{x:.4g}' for x in m['size'])} (file units): "
                  f"{h['m']:.3g} m tall if in metres, {h['cm']:.3g} m if in centimetres, "
                  f"{h['mm']:.3g} m if in millimetres")
            if "polygons" in m:
                kinds = ", ".join(f"{c} of {k} corners" for k, c in m["polygons"].items())
                print(f"  faces as stored: {kinds}; dressed as triangles, written back as "
                      "they are (OBJ, USD)")
            if m["proxy"]:
                print(f"  as a garment: over {DEFAULT_PROXY_ABOVE} vertices, dressed through a "
                      "simplified proxy and wrapped onto it (--proxy-above 0 to dress it itself)")
        a = info.get("animation")
        if a and "animations" in a:
            names = ", ".join(repr(s["name"]) for s in a["skinned_meshes"])
            print(f"  skinned meshes: {names}")
            for an in a["animations"]:
                fps = f"{an['fps']:.4g} fps" if an["fps"] else "one frame"
                print(f"  animation {an['index']} {an['name']!r}: {an['frames']} frames, "
                      f"{fps}, {an['seconds']:.3g} s")
        elif a:
            for mesh in a.get("meshes", []):
                print(f"  USD mesh {mesh['path']}: {mesh['points']} points, "
                      f"{mesh['time_samples']} time samples")
            fps = f", {a['fps']:.4g} fps" if a["fps"] else ""
            print(f"  frames: {a['frames']} of {a['vertices_per_frame']} vertices{fps}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .api import bind
    from .io.mesh import read_mesh, write_mesh
    from .quality import figures
    from .report import write_fit_report

    out = Path(args.out)
    poses = DEMO_POSES[:1] if args.quick else DEMO_POSES
    dress_opts = {"drape_steps": 0} if args.quick else {}
    entries, rows = [], []
    with ExitStack() as stack:
        data = stack.enter_context(resources.as_file(resources.files("redress") / "data"))
        for body, gname in DEMO_CASES:
            garment = read_mesh(data / body / f"{gname}.obj")
            rest = read_mesh(data / body / "rest.obj")
            t0 = time.perf_counter()
            binding = bind(garment, rest)
            bind_ms = _ms(t0)
            for pose in poses:
                posed = _posed(str(data / body / f"{pose}.obj"), rest)
                mask_path = data / body / f"{pose}_selfcontact.npy"
                mask = _read_mask(str(mask_path), len(rest.vertices)) if mask_path.is_file() \
                    else None
                t0 = time.perf_counter()
                result = binding.dress(posed, **dress_opts)
                ms = _ms(t0)
                fig = figures(result, mask, exact=not args.quick)
                stem = f"{gname}__{pose}"
                write_mesh(out / f"{stem}.obj", result.vertices, template=garment)
                _write_json(out / f"{stem}.json", {
                    "garment": gname, "pose": pose,
                    "timings_ms": {"bind": bind_ms, "dress": ms, "core": result.timings_ms},
                    "report": result.report, "repair": binding.repair_report,
                    "figures": fig})
                entries.append(_entry(gname, pose, result, fig))
                rows.append((gname, pose, fig, ms))
    html = write_fit_report(out, entries, title="redress demo fit report")
    head = f"{'garment':<20} {'pose':<8} {'inside':>6} {'pinched':>7} {'p99 %':>7} " \
           f"{'max %':>7} {'cross %':>7} {'ms':>7}"
    print(head)
    for gname, pose, f, ms in rows:
        print(f"{gname:<20} {pose:<8} {f['inside']:>6d} {f['pinched']:>7d} "
              f"{100 * f['stretch_p99']:>7.2f} {100 * f['stretch_max']:>7.2f} "
              f"{100 * f['crossing_edge_share']:>7.2f} {ms:>7.0f}")
    print(f"report: {html}")
    return 0


# ----------------------------------------------------------------------------- parser


def _unit(text: str) -> str | float:
    """``--unit``: a unit name or metres per unit."""
    from .api import UNITS

    if text in UNITS:
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"use one of {', '.join(UNITS)} or metres per unit, not {text!r}") from None


def _unit_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--unit", type=_unit, metavar="U",
                   help="length unit of the meshes: m (default), dm, cm, mm, in, ft or metres "
                   "per unit (clearances and reported distances stay in metres / mm)")


def _dress_options(p: argparse.ArgumentParser, drape: bool = True) -> None:
    _unit_option(p)
    p.add_argument("--clearance", type=float, help="garment/body clearance in metres "
                   "(default 0.002)")
    p.add_argument("--threshold", type=float, help="largest edge stretch position adjustment "
                   "and strain control allow (default 0.01 = 1%%)")
    p.add_argument("--compression", type=float, help="largest edge compression allowed "
                   "(default 0.3: cloth buckles rather than compresses)")
    p.add_argument("--anchor", choices=("surface", "vertex"),
                   help="bind to the closest body surface point (default) or vertex (the paper)")
    p.add_argument("--rotation", choices=("frame", "normal"),
                   help="turn offsets with the full local frame (default) or the normal only")
    if drape:
        p.add_argument("--drape-steps", type=int, help="drape steps (default 5; 0 = off)")
    p.add_argument("--relax-iterations", type=int, help="global strain relaxation iterations "
                   "after the drape (default 25 per pose, 40 for the rest fit; 0 = off; "
                   "single garments only)")
    p.add_argument("--stretch-cap", type=float, help="edges stretched beyond this are "
                   "shortened at the end where the body allows (default 0.2 = 20%%; 0 = off; "
                   "single garments only)")
    p.add_argument("--cusp-steps", type=int, help="steps smoothing the sharpest folds "
                   "(default 6; 0 = off; single garments only)")
    p.add_argument("--no-crossing-repair", dest="crossing_repair", action="store_false",
                   default=None, help="skip the last repair of edges still through the body "
                   "or a layer beneath (about 4-5%% of a dress)")
    p.add_argument("--fabric", choices=("woven", "stretchy"), help="drape fabric preset")
    p.add_argument("--proxy-above", type=int, metavar="N",
                   help="dress garments of more than N vertices through a simplified proxy "
                   "and wrap them onto it (default 20000; 0 = never; single garments only)")
    p.add_argument("--proxy-vertices", type=int, metavar="N",
                   help="vertices of that proxy (default 3000)")
    p.add_argument("--wrap-relax-iterations", type=int, metavar="N",
                   help="strain relaxation of a proxied garment itself once wrapped "
                   "(default 3 up to 50,000 garment vertices, 0 above)")
    p.add_argument("--threads", type=int, help="worker threads (0 = all cores)")
    p.add_argument("--self-contact", metavar="MASK.npy",
                   help="(nb,) bool body self-contact mask for the quality figures")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="redress", description="Dress a garment fitted on a body at rest "
                     "onto the same body in other poses (Zhong 2008).")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"redress {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("dress", help="dress garment(s) onto one posed body",
                       description="Dress a garment (or layers, or pieces) onto a posed body.")
    p.add_argument("--garment", action="append", required=True, metavar="G",
                   help="garment mesh fitted on the rest body (repeat for layers, inner first)")
    p.add_argument("--body-rest", required=True, metavar="R", help="rest body mesh")
    p.add_argument("--body-posed", required=True, metavar="P", help="posed body mesh")
    p.add_argument("--output", action="append", required=True, metavar="OUT",
                   help="dressed garment file (one per --garment; keeps faces, UVs, order; OBJ "
                   "and USD keep quads and n-gons too)")
    p.add_argument("--report", metavar="REPORT.json", help="write timings and figures as JSON")
    p.add_argument("--report-dir", metavar="DIR", help="write the full fit report (HTML...)")
    p.add_argument("--split-pieces", action="store_true",
                   help="split one garment into its connected pieces, layered")
    p.add_argument("--no-inner-yield", action="store_true",
                   help="layers: keep inner layers as modelled at rest (by default an inner "
                        "layer lying above the one over it is pressed under it, and the outer "
                        "layer is pushed out only by what is left)")
    _dress_options(p)
    p.set_defaults(run=_cmd_dress)

    p = sub.add_parser("batch", help="dress one garment onto many posed bodies, in parallel",
                       description="Dress one garment onto many poses (each dressed cold, "
                       "one pose per core). Every input is checked before anything is "
                       "written; the output is a folder of meshes named after the poses "
                       "or one .npz (vertices (k, n, 3), faces, names).")
    p.add_argument("--garment", required=True, metavar="G", help="garment at rest")
    p.add_argument("--body-rest", required=True, metavar="R", help="rest body mesh")
    p.add_argument("--poses", required=True, nargs="+", metavar="P",
                   help="posed bodies: mesh files, folders of OBJ/PLY, or .npz ('vertices') "
                   "/ .npy / .pc2 / .usd stacks, an animated glTF avatar")
    p.add_argument("--output", required=True, metavar="OUT",
                   help="folder (one mesh per pose) or .npz")
    p.add_argument("--format", choices=("obj", "ply", "usda"), default="obj",
                   help="mesh format in an output folder (default obj; obj and usda keep "
                   "faces, quads included, and UVs)")
    p.add_argument("--report", metavar="REPORT.json", help="per-pose figures and summary")
    p.add_argument("--figures", action="store_true",
                   help="also score every pose (crossing edges, cusps, clearance; a "
                   "<pose>_selfcontact.npy beside a pose file is used)")
    p.add_argument("--report-dir", metavar="DIR", help="write the fit report of every pose "
                   "(strain, curvature and clearance pictures, HTML table; about 1 s a pose)")
    p.add_argument("--chunk", type=int, help="poses dressed together (default 4 per core)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _dress_options(p)
    p.set_defaults(run=_cmd_batch)

    p = sub.add_parser("report", help="score and picture a dressed result from any tool",
                       description="Score and picture one result (--result) or several side "
                       "by side (--compare A.obj B.obj --labels a b).")
    p.add_argument("--garment", required=True, metavar="G", help="garment at rest")
    p.add_argument("--body-rest", required=True, metavar="R", help="rest body mesh")
    p.add_argument("--body-posed", required=True, metavar="P", help="posed body mesh")
    p.add_argument("--result", metavar="RESULT.obj", help="posed garment to score")
    p.add_argument("--compare", nargs="+", metavar="RESULT.obj", help="results to compare")
    p.add_argument("--labels", nargs="+", metavar="LABEL", help="one label per --compare file")
    p.add_argument("--out", required=True, metavar="DIR", help="report folder")
    p.add_argument("--self-contact", metavar="MASK.npy", help="(nb,) bool self-contact mask")
    p.add_argument("--max-strain", type=float, default=1.2,
                   help="top of the strain colour scale, l/l0 (default 1.2)")
    _unit_option(p)
    p.set_defaults(run=_cmd_report)

    p = sub.add_parser("sequence", help="dress garment(s) onto a sequence of body frames",
                       description="Dress frame after frame (warm-started); the output "
                       "suffix picks the format: .npz, .pc2, .glb, .usda or a folder of OBJ. "
                       "Several --garment are layers, inner first, one --output each.")
    p.add_argument("--garment", action="append", required=True, metavar="G",
                   help="garment at rest (repeat for layers, inner first)")
    p.add_argument("--body-rest", metavar="R",
                   help="rest body mesh (default, for frames from an avatar file: the "
                   "avatar's body as stored)")
    p.add_argument("--frames", required=True, metavar="F",
                   help="body frames: .npz ('vertices'), .npy, .pc2, .usd (needs usd-core), "
                   "an animated glTF avatar, or a folder of OBJ/PLY")
    p.add_argument("--output", action="append", required=True, metavar="OUT",
                   help=".npz, .pc2, .glb, .usda or folder (one per --garment)")
    p.add_argument("--animation", default="0", metavar="A",
                   help="with --frames AVATAR.glb: the animation to play, its index or "
                   "name (default 0)")
    p.add_argument("--split-pieces", action="store_true",
                   help="split one garment into its connected pieces, layered")
    p.add_argument("--no-inner-yield", action="store_true",
                   help="layers: keep inner layers as modelled at rest")
    g = p.add_argument_group("warm frames (after the first; see Binding.dress_sequence)")
    g.add_argument("--sequence-inertia", type=float, metavar="X",
                   help="pull of the relaxation toward the warm start, in [0, 1] (default 0.04; "
                   "0 with --sequence-relax-iterations 25 gives stretch closer to a cold dress "
                   "for more slip on hard motions)")
    g.add_argument("--sequence-relax-iterations", type=int, metavar="N",
                   help="relaxation iterations (default 15)")
    g.add_argument("--sequence-drape-steps", type=int, metavar="N", help="drape steps (default 1)")
    g.add_argument("--sequence-rounds", type=int, metavar="N",
                   help="adjustment/recovery rounds before the drape (default 0)")
    g.add_argument("--sequence-adjust-passes", type=int, metavar="N",
                   help="position-adjustment passes per round (default 20)")
    p.add_argument("--report", metavar="REPORT.json", help="per-frame figures and summary")
    p.add_argument("--report-dir", metavar="DIR",
                   help="write the sequence's fit report: strain and curvature maps of every "
                   "frame (npz), pictures of sampled frames, strips over time, a timeline of "
                   "the figures, report.html")
    p.add_argument("--report-frames", type=int, default=8, metavar="K",
                   help="frames pictured in the report, evenly spaced (default 8)")
    p.add_argument("--fps", type=float, default=None,
                   help="frames per second of the outputs (default: the frames' own rate "
                   "where their format records one, USD or glTF, else 24)")
    p.add_argument("--exact", action="store_true",
                   help="count inside vertices by winding number (slower)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _dress_options(p)
    p.set_defaults(run=_cmd_sequence)

    p = sub.add_parser("inspect", help="what a mesh or animation file holds, as redress "
                       "reads it",
                       description="Counts, UVs, pieces, whether a mesh is closed and wound "
                       "outward, its height in a few units; for animations the frames and "
                       "rate, and a glTF avatar's skinned meshes and animations.")
    p.add_argument("files", nargs="+", metavar="FILE", help="mesh, frames or avatar files")
    p.add_argument("--json", action="store_true", help="one JSON object per file")
    p.set_defaults(run=_cmd_inspect)

    p = sub.add_parser("demo", help="dress the bundled garments in the bundled poses",
                       description="Dress the bundled garments on the bundled bodies and "
                       "write OBJ, JSON and a fit report.")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--quick", action="store_true", help="one pose, no drape, fast figures")
    p.set_defaults(run=_cmd_demo)
    return parser


#: Arguments that name files the command reads, and ones that name files it writes.
_INPUT_ARGS = ("garment", "body_rest", "body_posed", "frames", "poses", "result", "compare",
               "self_contact")
_OUTPUT_ARGS = ("output", "report")


def _paths(args: argparse.Namespace, names: Sequence[str]) -> list[tuple[str, str]]:
    """``(flag, path)`` of every path given to the arguments ``names``."""
    out = []
    for name in names:
        value = getattr(args, name, None)
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, str):
                out.append(("--" + name.replace("_", "-"), v))
    return out


def _same_file(a: str, b: str) -> bool:
    pa, pb = Path(a).expanduser(), Path(b).expanduser()
    try:
        return os.path.samefile(pa, pb)
    except OSError:  # (one does not exist yet)
        return pa.resolve() == pb.resolve()


def _check_inputs_kept(args: argparse.Namespace) -> None:
    """Refuse an output that is one of the inputs: ``--output G`` with ``--garment G``
    replaced the garment by its dressed pose, and every later run bound that instead."""
    inputs = _paths(args, _INPUT_ARGS)
    for flag, out in _paths(args, _OUTPUT_ARGS):
        for in_flag, src in inputs:
            if _same_file(out, src):
                raise InvalidOptionError(f"{flag} {out} is also the {in_flag} input: writing it "
                                         "would overwrite the input")


def _uv_words(facts: dict) -> str:
    """How ``redress inspect`` says what a mesh's UVs are."""
    if not facts["uvs"]:
        return "no UVs"
    if facts.get("uvs_per_vertex"):
        return "UVs (one per vertex)"
    return "UVs (seams through vertices: a .glb/.gltf output copies those vertices)"


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file=None, line: str | None = None) -> None:
    sys.stderr.write("redress: warning: " + " ".join(str(message).split()) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``redress`` command line; return the exit code (0 ok, 2 error, 130 Ctrl-C)."""
    args = _parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            # A warning is a line of the tool's, as its errors are, not a traceback's.
            warnings.showwarning = _show_warning
            _check_inputs_kept(args)
            return int(args.run(args))
    except RedressError as exc:
        msg = str(exc)
    except OSError as exc:
        msg = f"{exc.filename}: {exc.strerror}" if exc.filename and exc.strerror else str(exc)
    except ImportError as exc:
        msg = f"this command needs a module that is missing: {exc}"
    except KeyboardInterrupt:
        sys.stderr.write("redress: interrupted\n")
        return 130
    sys.stderr.write("redress: error: " + " ".join(msg.split()) + "\n")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
