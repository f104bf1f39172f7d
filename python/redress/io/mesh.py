"""Triangle mesh files: read and write OBJ (own parser), PLY and trimesh formats.

The OBJ reader keeps the ``v`` statements' order and count exactly (vertices are
never split at UV seams), so a garment written back with :func:`write_mesh` and
its template keeps its vertex order, faces and UVs. Polygons with more than
three corners are fan-triangulated ``(a,b,c),(a,c,d),...`` like the bundled
assets. Parsing is vectorised with numpy: the 13 380-vertex MakeHuman body loads
in about 30 ms.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidMeshError, MeshFormatError, MeshMismatchError
from .atomic import atomic_write
from .polygons import collapsed_corners, fan_offsets, polygon_corners
from .vertex_uv import seam_split

__all__ = ["MESH_SUFFIXES", "WRITE_SUFFIXES", "MeshData", "check_same_triangles", "read_mesh",
           "validate_mesh", "write_mesh"]

#: File suffixes :func:`read_mesh` accepts.
MESH_SUFFIXES = (".obj", ".ply", ".off", ".stl", ".glb", ".gltf", ".usd", ".usda", ".usdc", ".usdz")
#: Mesh suffixes :func:`write_mesh` writes (USD as ASCII only).
WRITE_SUFFIXES = (".obj", ".ply", ".off", ".stl", ".glb", ".gltf", ".usda", ".usd")

# OBJ statements that carry nothing redress needs; they are skipped silently.
_OBJ_IGNORED = frozenset([
    "vn", "vp", "l", "p", "o", "g", "s", "usemtl", "mtllib", "cstype", "deg", "bmat",
    "step", "curv", "curv2", "surf", "parm", "trim", "hole", "scrv", "sp", "end", "con",
    "mg", "lod", "usemap", "maplib", "shadow_obj", "trace_obj", "ctech", "stech", "bevel",
    "c_interp", "d_interp", "call", "csh",
])


@dataclass
class MeshData:
    """A triangle mesh as stored in a file.

    Attributes
    ----------
    vertices : (n, 3) float64
        Positions in metres, in file order.
    faces : (m, 3) int64
        0-based vertex indices of each triangle.
    texcoords : (k, 2) float64 or None
        UV coordinates (OBJ ``vt``), indexed by ``face_texcoords``.
    face_texcoords : (m, 3) int64 or None
        0-based index into ``texcoords`` for each triangle corner.
    normals : (n, 3) float64 or None
        Optional; redress ignores them (the OBJ reader does not parse ``vn``).
    path : Path or None
        The file the mesh was read from.
    polygon_sizes : (p,) int64 or None
        Corner count of each face as stored, when the file had faces of more than three
        corners (quads, n-gons): ``faces`` are then their fans, polygon after polygon
        (:mod:`redress.io.polygons`), and the OBJ and USD writers put the polygons
        back. ``None`` for a mesh of triangles.
    """

    vertices: np.ndarray
    faces: np.ndarray
    texcoords: np.ndarray | None = None
    face_texcoords: np.ndarray | None = None
    normals: np.ndarray | None = None
    path: Path | None = None
    polygon_sizes: np.ndarray | None = None

    @property
    def has_uv(self) -> bool:
        """True when both ``texcoords`` and ``face_texcoords`` are present."""
        return self.texcoords is not None and self.face_texcoords is not None


def validate_mesh(vertices: np.ndarray, faces: np.ndarray, where: str = "mesh") -> None:
    """Raise :class:`InvalidMeshError` unless ``vertices``/``faces`` form a usable mesh.

    Checks shapes ``(n, 3)``/``(m, 3)``, non-emptiness, finite coordinates (naming the
    first bad vertex) and face indices in ``[0, n)`` (naming the first bad face).
    """
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise InvalidMeshError(f"{where}: vertices must be (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InvalidMeshError(f"{where}: faces must be (m, 3), got {faces.shape}")
    if len(vertices) == 0:
        raise InvalidMeshError(f"{where}: mesh has no vertices")
    if len(faces) == 0:
        raise InvalidMeshError(f"{where}: mesh has no faces")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidMeshError(f"{where}: vertex {i} is not finite: {vertices[i].tolist()}")
    check_face_indices(len(vertices), faces, where)


def check_face_indices(n: int, faces: np.ndarray, where: str = "mesh") -> None:
    """Raise :class:`InvalidMeshError` naming the first of ``faces (m, 3)`` with an index
    outside ``[0, n)``."""
    out = ((faces < 0) | (faces >= n)).any(axis=1)
    if out.any():
        j = int(np.argmax(out))
        raise InvalidMeshError(f"{where}: face {j} {faces[j].tolist()} indexes past the {n} vertices")


# ----------------------------------------------------------------------------- OBJ reading


def _floats(lines: list[str], ncols: int, lineno: list[int], path: Path, what: str) -> np.ndarray:
    """Parse ``kw x y [z ...]`` lines into an (len(lines), ncols) float64 array."""
    if not lines:
        return np.zeros((0, ncols))
    try:  # fast path (C parser); fails on ragged rows or a bad token
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = np.loadtxt(lines, usecols=range(1, ncols + 1), ndmin=2, comments="#")
        if out.shape == (len(lines), ncols):
            return out
    except ValueError:
        pass
    out = np.zeros((len(lines), ncols))
    for i, line in enumerate(lines):  # slow path: extra columns (w, colours) or a bad token
        parts = line.split("#", 1)[0].split()
        try:
            if len(parts) < ncols + 1 and not (what == "vt" and len(parts) == 2):
                raise ValueError
            vals = [float(t) for t in parts[1 : ncols + 1]]
            out[i, : len(vals)] = vals
        except ValueError:
            raise MeshFormatError(
                f"{path}:{lineno[i]}: cannot parse {what} statement: {line.strip()!r}"
            ) from None
    return out


#: OBJ indices at or beyond this magnitude are refused before they reach int64 arrays.
_INDEX_LIMIT = 2**62


def _face_tokens_fast(lines: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Vectorised face parsing for single-space separated lines; None if not applicable."""
    joined = "\n".join(lines)
    if "\t" in joined or "#" in joined:
        return None
    # with single spaces, count(" ") >= corners on every line; equal sums => equal per line
    counts = np.fromiter((ln.count(" ") for ln in lines), dtype=np.int64, count=len(lines))
    ncorner = int(counts.sum())
    nslash = joined.count("/")
    if nslash == 0:
        k = 1
    elif nslash in (ncorner, 2 * ncorner):
        k = nslash // ncorner + 1
    else:
        return None
    body = joined.replace("f ", " ").replace("//", "/0/").replace("/", " ")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            flat = np.fromstring(body, dtype=np.int64, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    if flat.size != k * ncorner or (np.abs(flat) >= _INDEX_LIMIT).any():
        return None  # (numpy clips an index past int64: the slow path names it)
    flat = flat.reshape(-1, k)
    return flat[:, 0], (flat[:, 1] if k > 1 else np.zeros(ncorner, np.int64)), counts


def _face_tokens(
    lines: list[str], lineno: list[int], path: Path
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return per-corner raw OBJ ``(v, vt)`` indices (vt 0 = absent) and corners per line."""
    fast = _face_tokens_fast(lines)
    if fast is not None and (fast[2] >= 3).all():
        return fast
    # slow path: tabs, comments, mixed corner styles or a malformed line; name the line
    v_all: list[int] = []
    t_all: list[int] = []
    counts = np.empty(len(lines), dtype=np.int64)
    for i, (line, n) in enumerate(zip(lines, lineno)):
        toks = line.split("#", 1)[0].split()[1:]
        if len(toks) < 3:
            raise MeshFormatError(f"{path}:{n}: face with fewer than 3 vertices: {line!r}")
        counts[i] = len(toks)
        for tok in toks:
            parts = tok.split("/")
            try:
                if len(parts) > 3 or parts[0] == "":
                    raise ValueError
                v, t = int(parts[0]), int(parts[1]) if len(parts) > 1 and parts[1] else 0
            except ValueError:
                raise MeshFormatError(
                    f"{path}:{n}: cannot parse face corner {tok!r} in {line.strip()!r}"
                ) from None
            if max(abs(v), abs(t)) >= _INDEX_LIMIT:  # (it would overflow the index arrays)
                raise InvalidMeshError(f"{path}:{n}: face corner {tok!r} indexes past any "
                                       "vertex a file can hold")
            v_all.append(v)
            t_all.append(t)
    return np.array(v_all, dtype=np.int64), np.array(t_all, dtype=np.int64), counts


def _resolve(raw: np.ndarray, defined: np.ndarray, total: int, kind: str,
             lineno: np.ndarray, path: Path) -> np.ndarray:
    """OBJ 1-based / negative (relative) indices -> 0-based; 0 and out-of-range raise."""
    idx = np.where(raw < 0, defined + raw, raw - 1)
    bad = (raw == 0) | (idx < 0) | (idx >= total)
    if bad.any():
        c = int(np.argmax(bad))
        raise InvalidMeshError(
            f"{path}:{int(lineno[c])}: face {kind} index {int(raw[c])} is out of range "
            f"(the file has {total} {kind} entries)"
        )
    return idx


def _joined_lines(text: str) -> Iterator[tuple[int, str]]:
    """``(line number, line)`` of an OBJ text, a line ending in a backslash joined with the
    next (the format's continuation), numbered by its first line."""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        no, line = i + 1, lines[i]
        while line.endswith("\\") and i + 1 < len(lines):
            i += 1
            line = line[:-1] + " " + lines[i]
        yield no, line
        i += 1


def _read_obj(path: Path) -> MeshData:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise MeshFormatError(f"cannot read mesh file {path}: {exc}") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark, as Windows editors write
    v_lines: list[str] = []
    vt_lines: list[str] = []
    f_lines: list[str] = []
    v_no: list[int] = []
    vt_no: list[int] = []
    f_no: list[int] = []
    f_nv: list[int] = []  # vertices defined before each face line (for negative indices)
    f_nt: list[int] = []
    continued = "\\\n" in text or "\\\r" in text
    for no, line in _joined_lines(text) if continued else enumerate(text.splitlines(), 1):
        head = line[:3]
        if head[:2] == "v ":
            v_lines.append(line)
            v_no.append(no)
        elif head[:2] == "f ":
            f_lines.append(line)
            f_no.append(no)
            f_nv.append(len(v_lines))
            f_nt.append(len(vt_lines))
        elif head == "vt ":
            vt_lines.append(line)
            vt_no.append(no)
        else:
            s = line.strip()
            if not s or s[0] == "#":
                continue
            kw = s.split(None, 1)[0]
            if kw == "v" or kw == "f" or kw == "vt":  # tab-separated statement
                norm = " ".join(s.split())
                {"v": v_lines, "f": f_lines, "vt": vt_lines}[kw].append(norm)
                {"v": v_no, "f": f_no, "vt": vt_no}[kw].append(no)
                if kw == "f":
                    f_nv.append(len(v_lines))
                    f_nt.append(len(vt_lines))
            elif kw not in _OBJ_IGNORED:
                raise MeshFormatError(f"{path}:{no}: unknown OBJ statement {s[:60]!r}")
    vertices = _floats(v_lines, 3, v_no, path, "v")
    texcoords = _floats(vt_lines, 2, vt_no, path, "vt") if vt_lines else None
    if len(vertices) == 0:
        raise InvalidMeshError(f"{path}: mesh has no vertices")
    if not f_lines:
        raise InvalidMeshError(f"{path}: mesh has no faces")
    raw_v, raw_t, counts = _face_tokens(f_lines, f_no, path)
    rep_lineno = np.repeat(np.asarray(f_no), counts)
    vi = _resolve(raw_v, np.repeat(np.asarray(f_nv), counts), len(vertices), "vertex",
                  rep_lineno, path)
    use_uv = texcoords is not None and bool((raw_t != 0).all())
    if use_uv:
        ti = _resolve(raw_t, np.repeat(np.asarray(f_nt), counts), len(texcoords), "texcoord",
                      rep_lineno, path)
    counts = np.asarray(counts, dtype=np.int64)
    drop = collapsed_corners(vi, counts)
    if drop.any():
        poly = np.repeat(np.arange(len(counts)), counts)
        counts = counts - np.bincount(poly, drop, len(counts)).astype(np.int64)
        vi = vi[~drop]
        if use_uv:
            ti = ti[~drop]
    corner = fan_offsets(counts)
    faces = vi[corner]
    sizes = counts if int(np.max(counts)) > 3 else None
    mesh = MeshData(vertices, faces, texcoords, ti[corner] if use_uv else None, None, path,
                    sizes)
    validate_mesh(mesh.vertices, mesh.faces, str(path))
    return mesh


def _read_trimesh(path: Path) -> MeshData:
    import trimesh

    try:
        tm = trimesh.load(path, process=False, force="mesh")
    except KeyError as exc:  # a field the format needs is missing (a PLY without 'y')
        raise MeshFormatError(f"cannot parse mesh file {path}: no {exc} in it") from None
    except Exception as exc:  # noqa: BLE001 - trimesh raises assorted types on bad files
        raise MeshFormatError(f"cannot parse mesh file {path}: {exc}") from None
    vertices = np.asarray(tm.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(tm.faces, dtype=np.int64).reshape(-1, 3)
    uv = getattr(getattr(tm, "visual", None), "uv", None)
    mesh = MeshData(vertices, faces, path=path)
    if uv is not None and len(uv) == len(vertices):
        mesh.texcoords = np.asarray(uv, dtype=np.float64)[:, :2]
        mesh.face_texcoords = faces.copy()
    validate_mesh(vertices, faces, str(path))
    return mesh


def read_mesh(path: str | os.PathLike[str]) -> MeshData:
    """Read a triangle mesh.

    Parameters
    ----------
    path
        ``.obj`` (own parser, exact vertex order and count, UVs kept); ``.ply``
        (ASCII or binary), ``.off``, ``.stl``, ``.glb`` via ``trimesh`` with
        ``process=False`` (a skinned glTF avatar: its skinned mesh with the most
        vertices, :func:`redress.io.gltf_skin.read_gltf_skinned_mesh`); a USD layer (its
        mesh with the most points, polygons split into fans, UVs kept:
        :func:`redress.io.usd.read_usd_mesh`, needs ``usd-core``).

    Returns
    -------
    MeshData

    Raises
    ------
    MeshFormatError
        File missing, unreadable, or a line that cannot be parsed (file:line named).
    InvalidMeshError
        No vertices or faces, a non-finite vertex, or a face index out of range.
    """
    p = Path(path)
    if not p.is_file():
        raise MeshFormatError(f"{p} is a folder, not a mesh file" if p.is_dir()
                              else f"mesh file not found: {p}")
    suffix = p.suffix.lower()
    if suffix == ".obj":
        return _read_obj(p)
    if suffix in (".usd", ".usda", ".usdc", ".usdz"):
        from .usd import read_usd_mesh

        return read_usd_mesh(p)
    if suffix in (".glb", ".gltf"):
        from .gltf_skin import gltf_has_skin, read_gltf_skinned_mesh

        if gltf_has_skin(p):  # an avatar: its skinned body, as frames will pose it
            return read_gltf_skinned_mesh(p)
    if suffix not in MESH_SUFFIXES:
        raise MeshFormatError(
            f"unsupported mesh format {suffix!r} for {p} (use one of {', '.join(MESH_SUFFIXES)})"
        )
    return _read_trimesh(p)


# ----------------------------------------------------------------------------- writing


def _ply_bytes(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None,
               header: str | None) -> bytes:
    """Binary little-endian PLY: float32 xyz, optional uchar rgb[a], int32 triangles."""
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    lines = ["ply", "format binary_little_endian 1.0"]
    lines += [f"comment {c}" for c in (header or "").splitlines()]
    lines += [f"element vertex {len(vertices)}", "property float x", "property float y",
              "property float z"]
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape not in ((len(vertices), 3), (len(vertices), 4)):
            raise InvalidMeshError(f"colors must be (n, 3|4) for n={len(vertices)}, "
                                   f"got {colors.shape}")
        names = "rgba"[: colors.shape[1]]
        fields += [(c, "u1") for c in names]
        lines += [f"property uchar {nm}" for nm in ("red", "green", "blue", "alpha")[: len(names)]]
    lines += [f"element face {len(faces)}", "property list uchar int vertex_indices",
              "end_header"]
    vert = np.empty(len(vertices), dtype=fields)
    for k, c in enumerate("xyz"):
        vert[c] = vertices[:, k]
    if colors is not None:
        if colors.dtype.kind == "f":
            colors = np.clip(np.rint(colors * 255.0), 0, 255)
        for k, c in enumerate("rgba"[: colors.shape[1]]):
            vert[c] = colors[:, k]
    face = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = faces
    return ("\n".join(lines) + "\n").encode("ascii") + vert.tobytes() + face.tobytes()


def _obj_polygons(faces: np.ndarray, face_texcoords: np.ndarray | None,
                  sizes: np.ndarray) -> str:
    """The ``f`` lines of the polygons of ``sizes`` whose fans are ``faces``."""
    corners = polygon_corners(faces, sizes) + 1
    if face_texcoords is None:
        tokens = corners.astype(str)
    else:
        uv = polygon_corners(face_texcoords, sizes) + 1
        tokens = np.char.add(np.char.add(corners.astype(str), "/"), uv.astype(str))
    ends = np.cumsum(sizes)
    words = tokens.tolist()
    return "".join("f " + " ".join(words[e - k:e]) + "\n"
                   for e, k in zip(ends.tolist(), sizes.tolist()))


def _obj_text(vertices: np.ndarray, faces: np.ndarray, texcoords: np.ndarray | None,
              face_texcoords: np.ndarray | None, header: str | None,
              sizes: np.ndarray | None = None) -> str:
    parts = [f"# {c}\n" for c in (header or "").splitlines()]
    parts.append(("v %.9g %.9g %.9g\n" * len(vertices)) % tuple(vertices.ravel()))
    with_uv = texcoords is not None and face_texcoords is not None
    if with_uv:
        parts.append(("vt %.9g %.9g\n" * len(texcoords)) % tuple(texcoords[:, :2].ravel()))
    if sizes is not None:
        parts.append(_obj_polygons(faces, face_texcoords if with_uv else None, sizes))
    elif with_uv:
        inter = np.empty((len(faces), 6), dtype=np.int64)
        inter[:, 0::2] = faces + 1
        inter[:, 1::2] = face_texcoords + 1
        parts.append(("f %d/%d %d/%d %d/%d\n" * len(faces)) % tuple(inter.ravel()))
    else:
        parts.append(("f %d %d %d\n" * len(faces)) % tuple((faces + 1).ravel()))
    return "".join(parts)


def write_mesh(
    path: str | os.PathLike[str],
    mesh: MeshData | np.ndarray,
    faces: np.ndarray | None = None,
    template: MeshData | None = None,
    header: str | None = None,
    colors: np.ndarray | None = None,
    meters_per_unit: float = 1.0,
) -> None:
    """Write a triangle mesh atomically; the format follows the suffix.

    Parameters
    ----------
    path
        ``.obj`` (``v``/``vt``/``f v/vt`` text, ``%.9g`` precision), ``.ply`` (binary
        little endian, float32 positions, optional colours), ``.usda`` / ``.usd`` (a USD
        mesh, UVs kept: :func:`redress.io.usd.write_usda`), or any other suffix
        ``trimesh`` can export (``.glb`` / ``.gltf`` keep the UVs: glTF holds one per
        vertex, so a vertex a UV seam runs through gets a copy per extra UV, appended
        after the mesh's own vertices, which keep their order:
        :func:`redress.io.vertex_uv.seam_split`).
    mesh
        A :class:`MeshData`, or an ``(n, 3)`` vertex array.
    faces : (m, 3) int, optional
        Faces when ``mesh`` is an array; defaults to ``template.faces``.
    template
        Mesh whose faces and UVs are reused (e.g. the rest garment, when writing
        its dressed positions): output keeps the template's faces, UVs and vertex order;
        OBJ and USD also its polygons (:attr:`MeshData.polygon_sizes`), the other formats
        their triangles (PLY too: trimesh, which reads it here, splits quads its own way
        and misreads faces of mixed sizes).
    header
        Comment lines written at the top (OBJ ``#``, PLY ``comment``).
    colors : (n, 3|4) uint8 or float in [0, 1], optional
        Per-vertex colours (PLY only; ignored by OBJ).
    meters_per_unit
        Metres per unit of the positions (USD's ``metersPerUnit``; other formats have none).

    Raises
    ------
    MeshMismatchError
        Vertex or face count differs from ``template``.
    InvalidMeshError
        Empty mesh, non-finite vertex or face index out of range.
    """
    texcoords = face_texcoords = sizes = None
    if isinstance(mesh, MeshData):
        vertices = mesh.vertices
        if faces is None:
            faces, sizes = mesh.faces, mesh.polygon_sizes
        texcoords, face_texcoords = mesh.texcoords, mesh.face_texcoords
    else:
        vertices = mesh
    vertices = np.asarray(vertices, dtype=np.float64)
    if template is not None:
        if len(vertices) != len(template.vertices):
            raise MeshMismatchError(f"{path}: {len(vertices)} vertices but the template "
                                    f"{template.path or ''} has {len(template.vertices)}")
        if faces is None:
            faces, sizes = template.faces, template.polygon_sizes
        if template.has_uv and len(faces) == len(template.faces):
            texcoords, face_texcoords = template.texcoords, template.face_texcoords
    if faces is None:
        raise InvalidMeshError(f"{path}: write_mesh needs faces (or a template)")
    faces = np.asarray(faces, dtype=np.int64)
    validate_mesh(vertices, faces, str(path))
    if sizes is not None:
        sizes = np.asarray(sizes, dtype=np.int64)  # the OBJ and USD writers check they fit
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        text = _obj_text(vertices, faces, texcoords, face_texcoords, header, sizes)
        with atomic_write(path, "w") as f:
            f.write(text)
    elif suffix == ".ply":
        data = _ply_bytes(vertices, faces, colors, header)
        with atomic_write(path, "wb") as f:
            f.write(data)
    elif suffix in (".usda", ".usd"):
        from .usd import write_usda

        write_usda(path, vertices, faces, meters_per_unit=meters_per_unit, texcoords=texcoords,
                   face_texcoords=face_texcoords, name=Path(path).stem, polygon_sizes=sizes)
    else:
        import trimesh

        kind = suffix.lstrip(".")
        if kind in ("glb", "gltf") and texcoords is not None and face_texcoords is not None:
            # glTF keeps one UV per vertex: seam vertices get copies after the garment's own.
            split = seam_split(len(vertices), faces, texcoords, face_texcoords)
            tm = trimesh.Trimesh(vertices[split.source], split.faces, process=False)
            tm.visual = trimesh.visual.TextureVisuals(uv=split.uv)
        else:
            tm = trimesh.Trimesh(vertices, faces, process=False)
        # glTF as one file: its buffers embedded (else trimesh returns several files)
        extra = {"embed_buffers": True} if kind == "gltf" else {}
        try:
            data = tm.export(file_type=kind, **extra)
        except (ValueError, NotImplementedError, KeyError) as exc:
            raise MeshFormatError(f"cannot write {path}: {exc}") from None
        if isinstance(data, dict):
            if len(data) != 1:
                raise MeshFormatError(f"cannot write {path}: the format needs several files")
            data = next(iter(data.values()))
        with atomic_write(path, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)


def check_same_triangles(faces: np.ndarray, rest_faces: np.ndarray, what: str) -> None:
    """Raise :class:`MeshMismatchError` when a posed mesh's triangles ``faces (m, 3)`` are
    not the rest body's ``rest_faces (m, 3)``; ``what`` names the posed mesh.

    Only the set of corner triples counts (the rest faces are the ones used): an export
    that lists the triangles in another order, or starts or winds them differently, is
    the same pose."""
    f, r = np.asarray(faces).reshape(-1, 3), np.asarray(rest_faces).reshape(-1, 3)
    if f.shape != r.shape:
        raise MeshMismatchError(
            f"{what} has {len(f)} triangles but the rest body has {len(r)}: not a pose of it")

    def rows(x: np.ndarray) -> np.ndarray:
        x = np.sort(x, axis=1)
        return x[np.lexsort(x.T[::-1])]

    if np.array_equal(f, r) or np.array_equal(rows(f), rows(r)):
        return
    missing = ~_rows_in(np.sort(r, axis=1), np.sort(f, axis=1))
    k = int(np.flatnonzero(missing)[0]) if missing.any() else 0
    raise MeshMismatchError(
        f"{what} has other triangles than the rest body ({int(missing.sum())} of the rest "
        f"body's are not in it, the first: triangle {k}, vertices "
        f"{tuple(int(i) for i in r[k])}): not a pose of the rest body (if only the "
        "triangulation differs and the vertices are the rest body's, in its order, pass the "
        "positions alone, an (n, 3) array)")


def _rows_in(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each row of ``a`` (m, 3) ints, whether it is a row of ``b``."""
    n = int(max(a.max(initial=0), b.max(initial=0))) + 1
    if n**3 >= 2**63:  # (over two million vertices: the packed key would overflow)
        have = set(map(tuple, b.tolist()))
        return np.array([t in have for t in map(tuple, a.tolist())], dtype=bool)

    def key(x: np.ndarray) -> np.ndarray:
        x = x.astype(np.int64)
        return (x[:, 0] * n + x[:, 1]) * n + x[:, 2]

    return np.isin(key(a), key(b))
