"""Mesh input: read a mesh file, validate it and repair it into a manifold :class:`TriMesh`.

trimesh parses PLY, STL and GLB/GLTF (loaded with ``process=False``); OBJ and OFF are parsed
here, because trimesh silently mangles awkward files (BOM, CR-only line ends, tabs, OBJ index 0,
two-number ``v`` lines, OFF faces with more than four vertices). Validation and repair never
rely on trimesh: every tolerance is relative to the size of the mesh, so a valid mesh at 1e12
or 1e-12 scale survives intact.

Rejections raise :class:`MeshError` (``str(err)`` is one line ``"<path>: <problem>"``); repairs
are announced as one-line warning strings and the loading goes on.

Repairs, in order: polygons triangulated (ear clipping in each polygon's best-fit plane),
duplicate vertices merged (tolerance ``1e-10`` × bounding-box diagonal), degenerate and
duplicate faces removed, unreferenced vertices dropped, non-manifold vertices (bow-ties) split,
inconsistent winding fixed per component, several components kept, closed components oriented
outward (positive signed volume).

This module imports neither Qt nor VTK.
"""

from __future__ import annotations

import io as _io
import os
import re
import stat
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from congviz.core.mesh import TriMesh

__all__ = ["MeshError", "load_mesh", "repair_mesh", "SUPPORTED_EXTENSIONS", "MERGE_TOLERANCE"]

#: File extensions :func:`load_mesh` reads (lower case).
SUPPORTED_EXTENSIONS = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf")
#: Vertices closer than this times the bounding-box diagonal are merged.
MERGE_TOLERANCE = 1e-10
#: A face is degenerate when ``|cross| <= DEGENERATE_TOLERANCE * (longest edge)²``.
DEGENERATE_TOLERANCE = 1e-12

_EAR_BATCH_MAX = 64  # polygons with more sides are ear-clipped one at a time


class _Flat(NamedTuple):
    """Polygons as one flat index array and the corner count of each polygon (internal form)."""

    indices: np.ndarray
    sizes: np.ndarray


class MeshError(Exception):
    """A mesh file (or in-memory mesh) that cannot be used; ``str(err)`` is ``"path: message"``."""

    def __init__(self, path, message: str):
        self.path = str(path)
        self.message = " ".join(str(message).split())  # always one line
        super().__init__(f"{self.path}: {self.message}")

    def __str__(self) -> str:
        return f"{self.path}: {self.message}"


# ====================================================================== public API
def load_mesh(path) -> tuple[TriMesh, list[str]]:
    """Read, validate and repair the mesh file ``path``.

    Returns the repaired :class:`TriMesh` (``name`` = file name, ``vertex_normals_file`` set when
    the file has per-vertex normals) and the list of repair announcements (one line each,
    ``"<path>: <repair>"``). Raises :class:`MeshError` when the file cannot be used.
    """
    label = os.fspath(path)
    p = Path(label)
    _check_path(p, label)
    data = _read_bytes(p, label)
    if not data.strip():
        raise MeshError(label, "file is empty" if not data else "file is empty (only whitespace)")
    ext = p.suffix.lower()
    index_base = 0
    if ext == ".obj":
        vertices, polygons, normals, warnings = _parse_obj(data, label)
        index_base = 1
    elif ext == ".off":
        vertices, polygons, normals, warnings = _parse_off(data, label)
    elif ext in (".ply", ".stl", ".glb", ".gltf"):
        vertices, polygons, normals, warnings = _load_with_trimesh(data, ext, p, label)
    else:
        what = f"'{p.suffix}'" if p.suffix else "(the file name has no extension)"
        raise MeshError(label, f"unknown mesh format {what}; supported: {', '.join(SUPPORTED_EXTENSIONS)}")
    mesh, more = _repair(vertices, polygons, label=label, name=p.name, normals=normals, index_base=index_base)
    return mesh, warnings + more


def repair_mesh(vertices, polygons, *, name: str = "", vertex_normals=None) -> tuple[TriMesh, list[str]]:
    """Validate and repair an in-memory mesh.

    ``vertices``: ``V×3`` coordinates; ``polygons``: a list of vertex-index sequences (any sizes
    >= 3) or an ``F×k`` integer array, indices 0-based. ``vertex_normals``: optional ``V×3``
    normals to carry along (averaged where vertices are merged). Returns the repaired
    :class:`TriMesh` and the list of repair announcements; raises :class:`MeshError`.
    """
    return _repair(vertices, polygons, label=name or "mesh", name=name, normals=vertex_normals, index_base=0)


# ====================================================================== paths and bytes
def _check_path(p: Path, label: str) -> None:
    try:
        st = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        blocker = _file_ancestor(p)
        if blocker is not None:
            raise MeshError(label, f"no such file: '{blocker}' is a file, not a directory") from None
        parent = p.parent
        if str(parent) not in ("", ".") and not parent.exists():
            raise MeshError(label, f"no such file (directory '{parent}' does not exist)") from None
        raise MeshError(label, "no such file") from None
    except PermissionError:
        raise MeshError(label, "permission denied (cannot access the file)") from None
    except OSError as e:
        raise MeshError(label, f"cannot access the file ({e.strerror or e})") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshError(label, "is a directory, not a mesh file")
    if not stat.S_ISREG(st.st_mode):
        raise MeshError(label, "not a regular file")


def _file_ancestor(p: Path) -> Path | None:
    """The first proper ancestor of ``p`` that exists and is not a directory, if any."""
    for anc in reversed(p.parents):
        if str(anc) in ("", "."):
            continue
        try:
            st = os.stat(anc)
        except OSError:
            return None
        if not stat.S_ISDIR(st.st_mode):
            return anc
    return None


def _read_bytes(p: Path, label: str) -> bytes:
    try:
        with open(p, "rb") as fh:
            return fh.read()
    except PermissionError:
        raise MeshError(label, "permission denied (cannot read the file)") from None
    except IsADirectoryError:
        raise MeshError(label, "is a directory, not a mesh file") from None
    except OSError as e:
        raise MeshError(label, f"cannot read the file ({e.strerror or e})") from None


def _decode_text(data: bytes, label: str, fmt: str) -> str:
    if b"\x00" in data:
        raise MeshError(label, f"contains binary data; not a text {fmt} file")
    text = data.decode("utf-8-sig", errors="replace")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text


# ====================================================================== OBJ
_OBJ_IGNORED = frozenset(
    "vt vp g o s usemtl mtllib l p cstype deg bmat step curv curv2 surf parm trim hole scrv sp end "
    "con mg bevel c_interp d_interp lod maplib usemap shadow_obj trace_obj ctech stech".split()
)


def _parse_obj(data: bytes, label: str):
    text = _decode_text(data, label, "OBJ")
    if "\\\n" in text:  # line continuation
        text = text.replace("\\\n", " ")
    v_rows: list[tuple[float, float, float]] = []
    vn_rows: list[list[str]] = []
    f_tokens: list[str] = []
    f_sizes: list[int] = []
    f_lines: list[int] = []
    f_nv: list[int] = []  # vertices defined before the face (for negative indices)
    f_nvn: list[int] = []
    slashed = False
    bad_vn = None
    n_comment = n_unknown = 0
    first_unknown = None
    for lineno, line in enumerate(text.split("\n"), 1):
        s = line.split()
        if not s:
            continue
        kw = s[0]
        if kw[0] == "#":
            n_comment += 1
            continue
        if "#" in line:
            s = line.split("#", 1)[0].split()
            if not s:
                continue
            kw = s[0]
        if kw == "v":
            if len(s) < 4:
                raise MeshError(label, f"line {lineno}: vertex has {len(s) - 1} coordinate(s), expected 3 (x y z)")
            try:
                v_rows.append((float(s[1]), float(s[2]), float(s[3])))
            except ValueError:
                _check_floats(s[1:4], lineno, label, "vertex")
                raise
        elif kw == "f" or kw == "fo":
            toks = s[1:]
            f_tokens.extend(toks)
            f_sizes.append(len(toks))
            f_lines.append(lineno)
            f_nv.append(len(v_rows))
            f_nvn.append(len(vn_rows))
            if not slashed and "/" in line:
                slashed = True
        elif kw == "vn":
            if len(s) < 4 and bad_vn is None:
                bad_vn = f"line {lineno}: 'vn' has {len(s) - 1} number(s), expected 3"
            vn_rows.append((s[1:4] + ["nan", "nan", "nan"])[:3])
        elif kw in _OBJ_IGNORED:
            pass
        else:
            n_unknown += 1
            if first_unknown is None:
                first_unknown = (lineno, kw)
    if not v_rows and not f_sizes:
        if n_unknown:
            ln, kw = first_unknown
            kw = kw if len(kw) <= 20 else kw[:20] + "..."
            raise MeshError(label, f"not an OBJ mesh: no 'v' or 'f' lines (line {ln} starts with {kw!r})")
        if n_comment:
            raise MeshError(label, "no mesh data: the file contains only comments")
        raise MeshError(label, "no vertices and no faces")
    vertices = np.array(v_rows, dtype=np.float64).reshape(-1, 3)
    nV = len(vertices)
    if not f_sizes:
        raise MeshError(label, f"no faces (the file has {nV} vertices but no 'f' lines)")

    sizes = np.asarray(f_sizes, dtype=np.int64)
    face_of_corner = np.repeat(np.arange(len(sizes)), sizes)
    vn_idx = None
    if slashed:
        fields = _split_slashed(f_tokens)
        if fields is not None:  # fast path: every corner has the same v/vt/vn form
            idx = fields[:, 0]
            if fields.shape[1] == 3 and vn_rows:
                vn_idx = fields[:, 2]
        else:
            parts = [t.split("/") for t in f_tokens]
            v_str = [q[0] for q in parts]
            vn_str = [q[2] if len(q) > 2 and q[2] else "" for q in parts]
            idx = _parse_ints(v_str, face_of_corner, f_lines, label, "face vertex index")
            if vn_rows and all(vn_str):
                vn_idx = _parse_ints(vn_str, face_of_corner, f_lines, label, "face normal index")
    else:
        idx = _parse_ints(f_tokens, face_of_corner, f_lines, label, "face vertex index")

    # OBJ indices: 1-based; negative ones count back from the last vertex defined so far; 0 is invalid
    nv_at = np.asarray(f_nv, dtype=np.int64)[face_of_corner]
    if (idx == 0).any():
        c = int(np.flatnonzero(idx == 0)[0])
        raise MeshError(
            label,
            f"line {f_lines[face_of_corner[c]]}: face vertex index 0 is invalid "
            "(OBJ indices start at 1; negative indices count back from the last vertex)",
        )
    idx0 = np.where(idx > 0, idx - 1, nv_at + idx)
    bad = (idx0 < 0) | (idx0 >= nV)
    if bad.any():
        c = int(np.flatnonzero(bad)[0])
        raise MeshError(
            label,
            f"line {f_lines[face_of_corner[c]]}: face vertex index {int(idx[c])} is out of range "
            f"(the file has {nV} vertices)",
        )

    warnings: list[str] = []
    normals = None
    if vn_rows:
        try:
            vn = np.array(vn_rows, dtype=np.float64).reshape(-1, 3)
        except ValueError:
            vn = None
            warnings.append(f"{label}: ignoring the normals from the file ('vn' lines with invalid numbers)")
        if bad_vn is not None:
            vn = None
            warnings.append(f"{label}: ignoring the normals from the file ({bad_vn})")
        if vn is not None:
            if vn_idx is not None:
                nvn_at = np.asarray(f_nvn, dtype=np.int64)[face_of_corner]
                j = np.where(vn_idx > 0, vn_idx - 1, nvn_at + vn_idx)
                if (vn_idx == 0).any() or (j < 0).any() or (j >= len(vn)).any():
                    warnings.append(f"{label}: ignoring the normals from the file (normal index out of range)")
                else:
                    normals, msg = _corner_normals_to_vertex(vn[j], idx0, nV)
                    if msg:
                        warnings.append(f"{label}: ignoring the normals from the file ({msg})")
            elif slashed and any(len(t.split("/")) > 2 for t in f_tokens):
                warnings.append(
                    f"{label}: ignoring the normals from the file (only some face corners reference a normal)"
                )
            elif len(vn) == nV:
                normals = vn  # one 'vn' per 'v', faces do not reference them: the usual implicit pairing
    return vertices, _Flat(idx0, sizes), normals, warnings


def _split_slashed(tokens: list[str]) -> np.ndarray | None:
    """``N×2`` (``v/vt``) or ``N×3`` (``v/vt/vn``, ``v//vn``) integers when all corners share one form."""
    joined = " ".join(tokens)
    n_slash = joined.count("/")
    n = len(tokens)
    if n_slash == 2 * n:
        k = 3
        joined = joined.replace("//", "/0/")
    elif n_slash == n:
        k = 2
    else:
        return None
    items = joined.replace("/", " ").split()
    if len(items) != k * n:
        return None
    try:
        return np.array(items, dtype=np.int64).reshape(n, k)
    except (ValueError, OverflowError):
        return None


def _check_floats(tokens, lineno, label, what):
    for t in tokens:
        try:
            float(t)
        except ValueError:
            raise MeshError(label, f"line {lineno}: invalid number {t[:20]!r} in {what}") from None


def _parse_ints(tokens, face_of_corner, f_lines, label, what) -> np.ndarray:
    try:
        return np.array(tokens, dtype=np.int64) if tokens else np.zeros(0, dtype=np.int64)
    except (ValueError, OverflowError):
        for c, t in enumerate(tokens):
            try:
                int(t)
            except ValueError:
                raise MeshError(label, f"line {f_lines[face_of_corner[c]]}: invalid {what} {t[:20]!r}") from None
        raise MeshError(label, f"invalid {what}") from None


def _corner_normals_to_vertex(corner_n: np.ndarray, corner_v: np.ndarray, nV: int):
    """Per-vertex normals from per-corner ones, or ``(None, reason)`` when they disagree."""
    normals = np.zeros((nV, 3))
    normals[corner_v] = corner_n  # the last corner wins; checked below
    dev = np.abs(normals[corner_v] - corner_n).max(axis=1)
    scale = np.abs(corner_n).max(axis=1)
    bad = dev > 1e-6 * np.maximum(scale, 1e-300)
    if bad.any():
        n_bad = np.unique(corner_v[bad]).size
        return None, f"{n_bad} vertices have different normals in different faces"
    return normals, None


# ====================================================================== OFF
_OFF_HEADER = re.compile(r"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def _parse_off(data: bytes, label: str):
    text = _decode_text(data, label, "OFF")
    lines = []
    for lineno, line in enumerate(text.split("\n"), 1):
        if "#" in line:
            line = line.split("#", 1)[0]
        s = line.split()
        if s:
            lines.append((lineno, s))
    if not lines:
        raise MeshError(label, "no mesh data: the file contains only comments")
    k = 0
    lineno, s = lines[0]
    m = _OFF_HEADER.match(s[0])
    has_normals = False
    if m:
        if m.group(4) or m.group(5):
            raise MeshError(label, f"unsupported OFF variant '{s[0]}' (only 3-D OFF is read)")
        if len(s) > 1 and s[1].upper() == "BINARY":
            raise MeshError(label, "binary OFF is not supported")
        has_normals = bool(m.group(3))
        counts = s[1:]
        k = 1
        if not counts:
            if len(lines) < 2:
                raise MeshError(label, "no vertex/face counts after the OFF header")
            lineno, counts = lines[1]
            k = 2
    else:
        counts = s  # header-less OFF: the first line holds the counts
        k = 1
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (ValueError, IndexError):
        if not m:
            raise MeshError(label, "not an OFF file (no 'OFF' header)") from None
        got = " ".join(counts)[:40]
        raise MeshError(label, f"line {lineno}: expected vertex and face counts, got {got!r}") from None
    if nv < 0 or nf < 0:
        raise MeshError(label, f"line {lineno}: negative vertex or face count")
    if len(lines) < k + nv:
        raise MeshError(label, f"the header announces {nv} vertices but the file has only {len(lines) - k} lines")
    vrows = lines[k : k + nv]
    ncol = 6 if has_normals else 3
    for ln, row in vrows:
        if len(row) < ncol:
            raise MeshError(label, f"line {ln}: vertex has {len(row)} number(s), expected {ncol}")
    try:
        vals = np.array([row[:ncol] for _, row in vrows], dtype=np.float64).reshape(-1, ncol)
    except ValueError:
        for ln, row in vrows:
            _check_floats(row[:ncol], ln, label, "vertex")
        raise
    vertices = vals[:, :3]
    normals = vals[:, 3:6] if has_normals else None
    frows = lines[k + nv : k + nv + nf]
    if len(frows) < nf:
        raise MeshError(label, f"the header announces {nf} faces but the file has only {len(frows)}")
    if nf == 0:
        raise MeshError(label, f"no faces (the file has {nv} vertices and 0 faces)")
    sizes = np.empty(nf, dtype=np.int64)
    toks: list[str] = []
    for i, (ln, row) in enumerate(frows):
        try:
            n = int(row[0])
        except ValueError:
            raise MeshError(label, f"line {ln}: invalid face size {row[0][:20]!r}") from None
        if n < 0 or len(row) < n + 1:
            raise MeshError(label, f"line {ln}: face announces {n} vertices but lists {len(row) - 1}")
        sizes[i] = n
        toks.extend(row[1 : n + 1])
    face_of_corner = np.repeat(np.arange(nf), sizes)
    f_lines = [ln for ln, _ in frows]
    idx = _parse_ints(toks, face_of_corner, f_lines, label, "face vertex index")
    bad = (idx < 0) | (idx >= nv)
    if bad.any():
        c = int(np.flatnonzero(bad)[0])
        raise MeshError(
            label,
            f"line {f_lines[face_of_corner[c]]}: face vertex index {int(idx[c])} is out of range "
            f"(the file has {nv} vertices, indices 0..{nv - 1})",
        )
    return vertices, _Flat(idx, sizes), normals, []


# ====================================================================== trimesh formats
def _load_with_trimesh(data: bytes, ext: str, p: Path, label: str):
    import trimesh

    ftype = ext[1:]
    fmt = ftype.upper()
    kwargs = {}
    if ftype == "gltf":
        kwargs["resolver"] = trimesh.resolvers.FilePathResolver(str(p))
    try:
        loaded = trimesh.load(_io.BytesIO(data), file_type=ftype, process=False, **kwargs)
    except Exception as e:  # trimesh raises many kinds of errors on bad input
        msg = " ".join(str(e).split())[:200] or type(e).__name__
        raise MeshError(label, f"cannot read the {fmt} file ({msg})") from None

    parts = []  # (vertices, polygons, normals)
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            T, geom_name = loaded.graph[node]
            g = loaded.geometry.get(geom_name)
            if isinstance(g, trimesh.Trimesh):
                parts.append(_trimesh_part(g, np.asarray(T, dtype=np.float64)))
    elif isinstance(loaded, trimesh.Trimesh):
        parts.append(_trimesh_part(loaded, None))
    elif isinstance(loaded, (list, tuple)):
        for g in loaded:
            if isinstance(g, trimesh.Trimesh):
                parts.append(_trimesh_part(g, None))
    if not parts:
        raise MeshError(label, f"no faces: no triangle mesh found (not a valid {fmt} mesh file?)")
    warnings: list[str] = []
    if len(parts) == 1:
        vertices, polygons, normals = parts[0]
    else:
        warnings.append(f"{label}: flattened {len(parts)} meshes of the scene into one mesh")
        offs = np.cumsum([0] + [len(q[0]) for q in parts])
        vertices = np.concatenate([q[0] for q in parts])
        idx = np.concatenate([q[1][0] + o for q, o in zip(parts, offs[:-1], strict=True)])
        sizes = np.concatenate([q[1][1] for q in parts])
        polygons = _Flat(idx, sizes)
        normals = None
        if all(q[2] is not None for q in parts):
            normals = np.concatenate([q[2] for q in parts])
    return vertices, polygons, normals, warnings


def _trimesh_part(g, T):
    """``(vertices, (indices, sizes), normals)`` of one trimesh geometry, transformed by ``T``."""
    vertices = np.asarray(g.vertices, dtype=np.float64)
    faces = np.asarray(g.faces, dtype=np.int64).reshape(-1, 3)
    polygons = _Flat(faces.reshape(-1), np.full(len(faces), 3, dtype=np.int64))
    normals = None
    raw = g.metadata.get("_ply_raw") if isinstance(g.metadata, dict) else None
    if raw is not None:
        vertices, polygons, normals = _from_ply_raw(raw, vertices, polygons)
    else:
        try:
            cached = g._cache.cache.get("vertex_normals")
        except AttributeError:  # pragma: no cover - trimesh internals changed
            cached = None
        if cached is not None and np.shape(cached) == vertices.shape:
            normals = np.asarray(cached, dtype=np.float64)
    if T is not None and not np.allclose(T, np.eye(4)):
        A = T[:3, :3]
        vertices = vertices @ A.T + T[:3, 3]
        if normals is not None:
            normals = normals @ np.linalg.inv(A)  # inverse transpose, applied to rows
        if np.linalg.det(A) < 0:  # a mirror: keep the winding meaning "outside"
            polygons = _reverse_polygons(*polygons)
    return vertices, polygons, normals


def _from_ply_raw(raw, vertices, polygons):
    """Vertices, polygons (untriangulated) and ``nx ny nz`` from trimesh's raw PLY elements."""
    normals = None
    try:
        vd = raw["vertex"]["data"]
        cols = [np.asarray(vd[c], dtype=np.float64).reshape(-1) for c in ("x", "y", "z")]
        vertices = np.stack(cols, axis=1)
        names = vd.dtype.names if hasattr(vd, "dtype") and vd.dtype.names else list(vd.keys())
        if all(c in names for c in ("nx", "ny", "nz")):
            normals = np.stack([np.asarray(vd[c], dtype=np.float64).reshape(-1) for c in ("nx", "ny", "nz")], 1)
    except (KeyError, TypeError, ValueError, AttributeError):
        return vertices, polygons, None
    try:
        fd = raw["face"]["data"]
        names = fd.dtype.names if hasattr(fd, "dtype") and fd.dtype.names else list(fd.keys())
        key = next(k for k in ("vertex_indices", "vertex_index") if k in names)
        lists = fd[key]
        if isinstance(lists, np.ndarray) and lists.dtype.names:  # binary PLY: (count, indices) records
            lists = lists[lists.dtype.names[-1]]
        if isinstance(lists, np.ndarray) and lists.dtype != object:
            arr = np.asarray(lists, dtype=np.int64)
            arr = arr.reshape(len(arr), -1)
            polygons = _Flat(arr.reshape(-1), np.full(len(arr), arr.shape[1], dtype=np.int64))
        else:
            seqs = [np.asarray(q, dtype=np.int64).reshape(-1) for q in lists]
            sizes = np.array([len(q) for q in seqs], dtype=np.int64)
            idx = np.concatenate(seqs) if seqs else np.zeros(0, dtype=np.int64)
            polygons = _Flat(idx, sizes)
    except (KeyError, TypeError, ValueError, StopIteration, AttributeError):
        pass
    return vertices, polygons, normals


def _reverse_polygons(idx: np.ndarray, sizes: np.ndarray):
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    ends = starts + sizes - 1
    face = np.repeat(np.arange(len(sizes)), sizes)
    pos = np.arange(len(idx)) - starts[face]
    return _Flat(idx[ends[face] - pos], sizes)


# ====================================================================== repair
def _as_flat_polygons(polygons, label):
    """``(indices, sizes)`` from a tuple ``(indices, sizes)``, an ``F×k`` array or a list of sequences."""
    if isinstance(polygons, _Flat):
        return np.asarray(polygons[0], dtype=np.int64), np.asarray(polygons[1], dtype=np.int64)
    if isinstance(polygons, np.ndarray) and polygons.dtype != object:
        arr = polygons
        if arr.size == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if arr.ndim != 2:
            raise MeshError(label, f"faces must be an F×k index array, got shape {arr.shape}")
        flat = _to_index_array(arr.reshape(-1), label)
        return flat, np.full(arr.shape[0], arr.shape[1], dtype=np.int64)
    seqs = [np.asarray(q).reshape(-1) for q in polygons]
    if not seqs:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    sizes = np.array([len(q) for q in seqs], dtype=np.int64)
    flat = _to_index_array(np.concatenate(seqs), label)
    return flat, sizes


def _to_index_array(a: np.ndarray, label) -> np.ndarray:
    if a.dtype.kind in "iu":
        return a.astype(np.int64)
    if a.dtype.kind == "f" or a.dtype.kind == "b":
        af = a.astype(np.float64)
        if not np.isfinite(af).all() or (af != np.round(af)).any():
            raise MeshError(label, "face indices must be integers")
        return af.astype(np.int64)
    try:
        return a.astype(np.int64)
    except (TypeError, ValueError):
        raise MeshError(label, "face indices must be integers") from None


def _fmt_point(p) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in p) + ")"


def _repair(vertices, polygons, *, label: str, name: str, normals, index_base: int):
    warnings: list[str] = []

    def warn(msg: str) -> None:
        warnings.append(f"{label}: {msg}")

    # ------------------------------------------------------------ vertices
    try:
        V = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(label, "vertex coordinates are not numbers") from None
    if V.size == 0:
        V = V.reshape(0, 3)
    if V.ndim != 2 or V.shape[1] != 3:
        if V.ndim == 2 and V.shape[1] == 2:
            raise MeshError(label, "vertices are 2-D (x y); need 3 coordinates (x y z)")
        raise MeshError(label, f"vertices must be V×3, got shape {V.shape}")
    nV0 = len(V)
    finite = np.isfinite(V).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise MeshError(
            label,
            f"{bad.size} vertices have NaN or infinite coordinates "
            f"(e.g. vertex {int(bad[0]) + index_base}: {_fmt_point(V[bad[0]])})",
        )
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != V.shape:
            raise MeshError(label, f"vertex normals must have the shape of the vertices {V.shape}, got {normals.shape}")
        if not np.isfinite(normals).all():
            warn("ignoring the normals from the file (NaN or infinite values)")
            normals = None
        else:
            nn = np.linalg.norm(normals, axis=1, keepdims=True)
            normals = normals / np.where(nn > 0, nn, 1.0)

    # ------------------------------------------------------------ faces
    idx, sizes = _as_flat_polygons(polygons, label)
    nF0 = len(sizes)
    if nF0 == 0:
        raise MeshError(label, f"no faces (the mesh has {nV0} vertices but no faces)")
    if idx.size:
        bad = (idx < 0) | (idx >= nV0)
        if bad.any():
            c = int(np.flatnonzero(bad)[0])
            f = int(np.searchsorted(np.cumsum(sizes), c, side="right"))
            raise MeshError(
                label,
                f"face {f} has vertex index {int(idx[c])}, out of range (the mesh has {nV0} vertices)",
            )

    orig = np.arange(nV0)  # file index of each current vertex (for messages)

    # polygons with fewer than 3 corners are degenerate
    n_short = int((sizes < 3).sum())
    tri, n_poly = _triangulate(V, idx, sizes)
    if n_poly:
        n_quads = int((sizes == 4).sum())
        n_big = n_poly - n_quads
        what = " and ".join(
            s
            for s in (
                f"{n_quads} quad{'s' * (n_quads != 1)}" if n_quads else "",
                f"{n_big} polygon{'s' * (n_big != 1)} with more than 4 sides" if n_big else "",
            )
            if s
        )
        n_tri_new = int((sizes[sizes > 3] - 2).sum())
        warn(f"triangulated {what} into {n_tri_new} triangles")
    if len(tri) == 0:
        raise MeshError(label, f"all {nF0} faces are degenerate (fewer than 3 vertices)")

    # ------------------------------------------------------------ unreferenced (1st pass)
    n_unref = 0
    used = np.zeros(nV0, dtype=bool)
    used[tri.reshape(-1)] = True
    if not used.all():
        n_unref += int((~used).sum())
        V, tri, normals, orig = _compact(V, tri, normals, orig, used)

    # ------------------------------------------------------------ duplicate vertices
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    tol = MERGE_TOLERANCE * diag
    remap, n_groups = _merge_map(V, tol)
    if n_groups < len(V):
        n_merged = len(V) - n_groups
        first = np.full(n_groups, len(V), dtype=np.int64)
        np.minimum.at(first, remap, np.arange(len(V)))
        if normals is not None:
            acc = np.zeros((n_groups, 3))
            np.add.at(acc, remap, normals)
            nn = np.linalg.norm(acc, axis=1, keepdims=True)
            normals = np.where(nn > 0, acc / np.where(nn > 0, nn, 1.0), normals[first])
        V = V[first]
        orig = orig[first]
        tri = remap[tri]
        noun = "vertices" if n_merged != 1 else "vertex"
        warn(f"merged {n_merged} duplicate {noun} (tolerance {MERGE_TOLERANCE:g} × bounding-box diagonal)")

    # ------------------------------------------------------------ degenerate faces
    rep = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    c = V[tri]
    e0 = c[:, 1] - c[:, 0]
    e1 = c[:, 2] - c[:, 0]
    e2 = c[:, 2] - c[:, 1]
    cr = np.linalg.norm(np.cross(e0, e1), axis=1)
    lmax2 = np.maximum(np.maximum((e0 * e0).sum(1), (e1 * e1).sum(1)), (e2 * e2).sum(1))
    degenerate = rep | (cr <= DEGENERATE_TOLERANCE * lmax2)
    n_deg = int(degenerate.sum()) + n_short
    if degenerate.all():
        raise MeshError(label, f"all {nF0} faces are degenerate (zero area or repeated vertices)")
    if n_deg:
        tri = tri[~degenerate]
        warn(f"removed {n_deg} degenerate face{'s' * (n_deg != 1)} (zero area or repeated vertices)")

    # ------------------------------------------------------------ duplicate faces
    _, first_f = _unique_rows(np.sort(tri, axis=1))
    if len(first_f) < len(tri):
        n_dup = len(tri) - len(first_f)
        tri = tri[first_f]
        warn(f"removed {n_dup} duplicate face{'s' * (n_dup != 1)}")

    # ------------------------------------------------------------ unreferenced (2nd pass)
    used = np.zeros(len(V), dtype=bool)
    used[tri.reshape(-1)] = True
    if not used.all():
        n_unref += int((~used).sum())
        V, tri, normals, orig = _compact(V, tri, normals, orig, used)
    if n_unref:
        warn(f"dropped {n_unref} unreferenced vert{'ices' if n_unref != 1 else 'ex'}")

    # ------------------------------------------------------------ edges: manifoldness
    F = len(tri)
    nV = len(V)
    he = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=0)  # h = c*F + f
    lo = np.minimum(he[:, 0], he[:, 1])
    hi = np.maximum(he[:, 0], he[:, 1])
    ekey = lo * nV + hi
    order = np.argsort(ekey, kind="stable")
    sk = ekey[order]
    start = np.r_[True, sk[1:] != sk[:-1]]
    run_id = np.cumsum(start) - 1
    counts = np.bincount(run_id)
    if (counts > 2).any():
        nm = np.flatnonzero(counts > 2)
        h0 = order[np.flatnonzero(start)[nm[0]]]
        a, b = int(lo[h0]), int(hi[h0])
        n_nm = nm.size
        raise MeshError(
            label,
            f"not manifold: {n_nm} edge{'s are' if n_nm != 1 else ' is'} shared by more than 2 faces "
            f"(e.g. the edge between vertex {int(orig[a]) + index_base} {_fmt_point(V[a])} and vertex "
            f"{int(orig[b]) + index_base} {_fmt_point(V[b])} is shared by {int(counts[nm[0]])} faces)",
        )
    # pairs of half-edges on interior edges (consecutive in sorted order)
    pair = np.flatnonzero(~start[1:]) if len(sk) > 1 else np.zeros(0, dtype=np.int64)
    h1 = order[pair]
    h2 = order[pair + 1]
    f1 = h1 % F
    f2 = h2 % F
    same_dir = he[h1, 0] == he[h2, 0]  # both faces traverse the edge the same way: inconsistent

    # ------------------------------------------------------------ bow-ties
    def corner_end(h):
        return ((h // F + 1) % 3) * F + h % F

    ca = np.where(same_dir, h2, corner_end(h2))  # corner of f2 at he[h1, 0]
    cb = np.where(same_dir, corner_end(h2), h2)  # corner of f2 at he[h1, 1]
    rows = np.r_[h1, corner_end(h1)]
    cols = np.r_[ca, cb]
    n_corner = 3 * F
    G = sp.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_corner, n_corner))
    n_fans, fan = connected_components(G, directed=False)
    if n_fans > nV:
        corner_v = tri.T.reshape(-1)  # corner c*F+f -> vertex tri[f, c]
        fan_v = np.zeros(n_fans, dtype=np.int64)
        fan_v[fan] = corner_v
        fans_per_v = np.bincount(fan_v, minlength=nV)
        n_bow = int((fans_per_v > 1).sum())
        new_order = np.lexsort((np.arange(n_fans), fan_v))  # by vertex, then fan
        new_id = np.empty(n_fans, dtype=np.int64)
        new_id[new_order] = np.arange(n_fans)
        V = V[fan_v[new_order]]
        orig = orig[fan_v[new_order]]
        if normals is not None:
            normals = normals[fan_v[new_order]]
        tri = new_id[fan].reshape(3, F).T.copy()
        he = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=0)
        warn(
            f"split {n_bow} non-manifold vert{'ices' if n_bow != 1 else 'ex'} (bow-ties) into "
            f"{n_bow + n_fans - nV} separate copies"
        )
        nV = len(V)

    # ------------------------------------------------------------ winding
    ones = np.ones(len(f1), dtype=np.int8)
    n_comp, comp = connected_components(sp.coo_matrix((ones, (f1, f2)), shape=(F, F)), directed=False)
    # orientation double cover: node f = face as given, f+F = face flipped
    a_ = np.where(same_dir, f2 + F, f2)
    b_ = np.where(same_dir, f2, f2 + F)
    D = sp.coo_matrix((np.r_[ones, ones], (np.r_[f1, f1 + F], np.r_[a_, b_])), shape=(2 * F, 2 * F))
    _, lab = connected_components(D, directed=False)
    if (lab[:F] == lab[F:]).any():
        f = int(np.flatnonzero(lab[:F] == lab[F:])[0])
        nbad = int(np.unique(comp[lab[:F] == lab[F:]]).size)
        raise MeshError(
            label,
            f"not orientable: {nbad} component{'s are' if nbad != 1 else ' is'} one-sided (like a Möbius "
            f"strip), e.g. the one with the face at {_fmt_point(V[tri[f]].mean(axis=0))}",
        )
    ref = np.full(n_comp, F, dtype=np.int64)
    np.minimum.at(ref, comp, np.arange(F))
    flip = lab[:F] != lab[ref[comp]]
    n_flip_c = np.bincount(comp, weights=flip, minlength=n_comp)
    n_face_c = np.bincount(comp, minlength=n_comp)
    invert = n_flip_c > n_face_c - n_flip_c  # keep the majority orientation of each component
    flip ^= invert[comp]
    n_flip = int(flip.sum())
    if n_flip:
        tri[flip] = tri[flip][:, [0, 2, 1]]
        warn(f"fixed inconsistent winding: flipped {n_flip} face{'s' * (n_flip != 1)}")

    if n_comp > 1:
        warn(f"the mesh has {n_comp} connected components (all kept)")

    # ------------------------------------------------------------ outward orientation
    paired = np.zeros(3 * F, dtype=bool)
    paired[h1] = True
    paired[h2] = True
    open_face = ~paired.reshape(3, F).all(axis=0)
    has_boundary = np.bincount(comp, weights=open_face, minlength=n_comp) > 0
    if not has_boundary.all():
        center = 0.5 * (V.max(axis=0) + V.min(axis=0))
        c = V[tri] - center
        vol6 = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2]))
        vol = np.bincount(comp, weights=vol6, minlength=n_comp)
        size = np.bincount(comp, weights=np.abs(vol6), minlength=n_comp)
        inward = ~has_boundary & (vol < -1e-9 * size)
        if inward.any():
            fl = inward[comp]
            tri[fl] = tri[fl][:, [0, 2, 1]]
            k = int(inward.sum())
            n_closed = int((~has_boundary).sum())
            warn(
                f"reversed the orientation of {k} of {n_closed} closed component{'s' * (n_closed != 1)} "
                "so that the normals point outward"
            )

    mesh = TriMesh(V, tri, name=name, vertex_normals_file=normals)
    return mesh, warnings


def _compact(V, tri, normals, orig, used):
    new = np.cumsum(used) - 1
    tri = new[tri]
    V = V[used]
    orig = orig[used]
    if normals is not None:
        normals = normals[used]
    return V, tri, normals, orig


def _unique_rows(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of ``A`` (``N×k``): group of each row, numbered by first occurrence, and the
    first row of each group (ascending)."""
    n = len(A)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.lexsort(A.T[::-1])  # stable: equal rows stay in file order
    S = A[order]
    start = np.r_[True, (S[1:] != S[:-1]).any(axis=1)]
    run = np.cumsum(start) - 1
    first_of_run = order[start]
    rank = np.empty(len(first_of_run), dtype=np.int64)
    rank[np.argsort(first_of_run)] = np.arange(len(first_of_run))
    group = np.empty(n, dtype=np.int64)
    group[order] = rank[run]
    return group, np.sort(first_of_run)


def _merge_map(V: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    """Map every vertex to its group of vertices within ``tol``; groups numbered by first occurrence."""
    n = len(V)
    remap, first = _unique_rows(V + 0.0)  # exact duplicates (+0.0 turns -0.0 into 0.0)
    U = V[first]
    if tol > 0 and len(U) > 1:
        pairs = cKDTree(U).query_pairs(tol, output_type="ndarray")
        if len(pairs):
            m = len(U)
            G = sp.coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
            _, lab = connected_components(G, directed=False)
            fst = np.full(lab.max() + 1, m, dtype=np.int64)
            np.minimum.at(fst, lab, np.arange(m))
            r2 = np.empty(len(fst), dtype=np.int64)
            r2[np.argsort(fst, kind="stable")] = np.arange(len(fst))
            remap = r2[lab][remap]
    n_groups = int(remap.max()) + 1 if n else 0
    return remap, n_groups


# ====================================================================== triangulation
def _triangulate(V: np.ndarray, idx: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, int]:
    """Triangles ``T×3`` from flat polygons (in polygon order) and the number of polygons split."""
    starts = np.r_[0, np.cumsum(sizes)[:-1]].astype(np.int64)
    is_tri = sizes == 3
    if is_tri.all():
        return idx.reshape(-1, 3).copy(), 0
    out_f = []
    out_t = []
    tf = np.flatnonzero(is_tri)
    if tf.size:
        out_f.append(tf)
        out_t.append(idx[starts[tf, None] + np.arange(3)])
    n_poly = 0
    for n in np.unique(sizes[sizes > 3]):
        n = int(n)
        fs = np.flatnonzero(sizes == n)
        n_poly += fs.size
        loc = idx[starts[fs, None] + np.arange(n)]  # B×n vertex indices
        if n <= _EAR_BATCH_MAX:
            chunk = max(1, 4_000_000 // (n * n))
            for s in range(0, len(fs), chunk):
                L = loc[s : s + chunk]
                x, y = _project_polygons(V[L])
                ears = _ear_clip_batch(x, y)  # B×(n-2)×3 local corner indices
                B = len(L)
                out_t.append(np.take_along_axis(L[:, None, :], ears.reshape(B, 1, -1), axis=2).reshape(-1, 3))
                out_f.append(np.repeat(fs[s : s + chunk], n - 2))
        else:
            for i, f in enumerate(fs):
                x, y = _project_polygons(V[loc[i]][None])
                ears = _ear_clip_single(x[0], y[0])
                out_t.append(loc[i][ears])
                out_f.append(np.full(len(ears), f))
    if not out_f:  # only polygons with fewer than 3 corners
        return np.zeros((0, 3), dtype=np.int64), 0
    fsrc = np.concatenate(out_f)
    tris = np.concatenate(out_t).astype(np.int64)
    return tris[np.argsort(fsrc, kind="stable")], n_poly


def _project_polygons(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """2-D coordinates (``B×n`` each) of polygons ``B×n×3`` in their best-fit (Newell) planes.

    The basis is right-handed with the Newell normal, so the polygons come out counter-clockwise.
    """
    c = P - P.mean(axis=1, keepdims=True)
    nrm = np.cross(c, np.roll(c, -1, axis=1)).sum(axis=1)
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(ln > 0, nrm / np.where(ln > 0, ln, 1.0), np.array([0.0, 0.0, 1.0]))
    axis = np.eye(3)[np.argmin(np.abs(nrm), axis=1)]
    u = np.cross(nrm, axis)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(nrm, u)
    x = np.einsum("bnk,bk->bn", c, u)
    y = np.einsum("bnk,bk->bn", c, w)
    return x, y


def _ear_clip_batch(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ear clipping of ``B`` counter-clockwise polygons with ``n`` corners at once: ``B×(n-2)×3``."""
    B, n = x.shape
    ext = np.maximum(np.ptp(x, axis=1), np.ptp(y, axis=1))
    eps = (1e-12 * ext * ext)[:, None]
    rem = np.tile(np.arange(n), (B, 1))
    rows = np.arange(B)[:, None]
    tris = []
    for m in range(n, 3, -1):
        xr = x[rows, rem]
        yr = y[rows, rem]
        xp, yp = np.roll(xr, 1, axis=1), np.roll(yr, 1, axis=1)
        xn, yn = np.roll(xr, -1, axis=1), np.roll(yr, -1, axis=1)
        cr = (xr - xp) * (yn - yp) - (yr - yp) * (xn - xp)  # B×m, > 0: convex corner
        convex = cr > eps
        # does remaining point s (axis 2) lie in the ear triangle (prev, t, next) of candidate t (axis 1)?
        X = xr[:, None, :]
        Y = yr[:, None, :]
        P0x, P0y = xp[:, :, None], yp[:, :, None]
        P1x, P1y = xr[:, :, None], yr[:, :, None]
        P2x, P2y = xn[:, :, None], yn[:, :, None]
        e = eps[:, :, None]
        d1 = (P1x - P0x) * (Y - P0y) - (P1y - P0y) * (X - P0x)
        d2 = (P2x - P1x) * (Y - P1y) - (P2y - P1y) * (X - P1x)
        d3 = (P0x - P2x) * (Y - P2y) - (P0y - P2y) * (X - P2x)
        inside = (d1 >= -e) & (d2 >= -e) & (d3 >= -e)
        same = ((X == P0x) & (Y == P0y)) | ((X == P1x) & (Y == P1y)) | ((X == P2x) & (Y == P2y))
        blocked = (inside & ~same).any(axis=2)
        ear = convex & ~blocked
        has = ear.any(axis=1)
        t = np.where(has, ear.argmax(axis=1), cr.argmax(axis=1))
        b = np.arange(B)
        tris.append(np.stack([rem[b, t - 1], rem[b, t], rem[b, (t + 1) % m]], axis=1))
        keep = np.ones((B, m), dtype=bool)
        keep[b, t] = False
        rem = rem[keep].reshape(B, m - 1)
    tris.append(rem)
    return np.stack(tris, axis=1)


def _ear_clip_single(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ear clipping of one counter-clockwise polygon (for polygons with many corners)."""
    n = len(x)
    ext = max(np.ptp(x), np.ptp(y))
    eps = 1e-12 * ext * ext
    rem = list(range(n))
    tris = []

    def corner_cross(i0, i1, i2):
        return (x[i1] - x[i0]) * (y[i2] - y[i0]) - (y[i1] - y[i0]) * (x[i2] - x[i0])

    while len(rem) > 3:
        m = len(rem)
        ra = np.asarray(rem)
        xr, yr = x[ra], y[ra]
        best_t, best_cr = 0, -np.inf
        for t in range(m):
            i0, i1, i2 = rem[t - 1], rem[t], rem[(t + 1) % m]
            c = corner_cross(i0, i1, i2)
            if c > best_cr:
                best_t, best_cr = t, c
            if c <= eps:
                continue
            d1 = (x[i1] - x[i0]) * (yr - y[i0]) - (y[i1] - y[i0]) * (xr - x[i0])
            d2 = (x[i2] - x[i1]) * (yr - y[i1]) - (y[i2] - y[i1]) * (xr - x[i1])
            d3 = (x[i0] - x[i2]) * (yr - y[i2]) - (y[i0] - y[i2]) * (xr - x[i2])
            inside = (d1 >= -eps) & (d2 >= -eps) & (d3 >= -eps)
            same = np.zeros(m, dtype=bool)
            for i in (i0, i1, i2):
                same |= (xr == x[i]) & (yr == y[i])
            if not (inside & ~same).any():
                best_t = t
                break
        t = best_t
        tris.append((rem[t - 1], rem[t], rem[(t + 1) % m]))
        del rem[t]
    tris.append(tuple(rem))
    return np.asarray(tris, dtype=np.int64)
