"""Mesh files read into vertices, polygons and per-vertex normals (then :mod:`~congviz.core.io.repair`).

OBJ and OFF are parsed here, because trimesh silently mangles awkward files (BOM, CR-only line
ends, tabs, OBJ index 0, two-number ``v`` lines, OFF faces with more than four vertices); trimesh
parses PLY, STL and GLB/GLTF (``process=False``, through its public loaders only).
"""

from __future__ import annotations

import io as _io
import os
import re
import stat
import warnings as _warnings
from pathlib import Path

import numpy as np

from congviz.core.io import fast
from congviz.core.io.common import SUPPORTED_EXTENSIONS, Flat, MeshError
from congviz.core.io.headers import HEAD_BYTES, check_head, read_head
from congviz.core.io.repair import repair
from congviz.core.mesh import TriMesh


def load_mesh(path) -> tuple[TriMesh, list[str]]:
    """Read, validate and repair the mesh file ``path``.

    Returns the repaired :class:`TriMesh` (``name`` = file name, ``vertex_normals_file`` set when
    the file has per-vertex normals) and the list of repair announcements (one line each,
    ``"<path>: <repair>"``). Raises :class:`MeshError` when the file cannot be used.
    """
    label = os.fspath(path)
    p = Path(label)
    _check_path(p, label)
    ext = p.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        what = f"'{p.suffix}'" if p.suffix else "(the file name has no extension)"
        raise MeshError(label, f"unknown mesh format {what}; supported: {', '.join(SUPPORTED_EXTENSIONS)}")
    try:
        return _load(p, label, ext)
    except MemoryError:  # a valid header over a body too large for this machine
        raise MeshError(label, "too large to load into memory") from None


def _load(p: Path, label: str, ext: str) -> tuple[TriMesh, list[str]]:
    data = _read_bytes(p, label, ext)
    if not data or data.isspace():  # (no stripped copy of a big file)
        raise MeshError(label, "file is empty" if not data else "file is empty (only whitespace)")
    index_base = 0
    tables, tried = None, False
    if ext in (".obj", ".off"):
        if b"\x00" not in data and b"\r" not in data:  # judged on the bytes: no decoded copy yet
            body = memoryview(data)[3:] if data.startswith(b"\xef\xbb\xbf") else data
            if ext == ".obj":
                _check_obj_has_faces(body, label)
                if b"\\\n" not in data:  # (no line continuations) a plain file: its tables from the bytes
                    tables, tried = _obj_tables_fast(body), True
            else:
                _check_off_header(bytes(body[:HEAD_BYTES]).decode("utf-8", "replace"), label, len(body))
    if tables is not None:
        vertices, vn, fields, f_sizes, f_lines, f_nv, f_nvn, slashed = tables
        vertices, polygons, normals, warnings = _obj_from_tables(vertices, vn, None, f_sizes, f_lines, f_nv, f_nvn,
                                                                 slashed, None, label, fields)
        index_base = 1
    elif ext in (".obj", ".off"):
        text = _decode_text(data, label, ext[1:].upper())
        del data  # the text alone from here: a rejected file costs its size twice at most, not three times
        if ext == ".obj":
            vertices, polygons, normals, warnings = _parse_obj(text, label, try_tables=not tried)
            index_base = 1
        else:
            simple = _off_tables_fast(text.encode("utf-8"))
            if simple is not None:
                (vertices, polygons), normals, warnings = simple, None, []
            else:
                vertices, polygons, normals, warnings = _parse_off(text, label)
    else:  # .ply, .stl, .glb, .gltf: the common layouts without trimesh, the rest with it
        simple = fast.read_ply(data) if ext == ".ply" else fast.read_binary_stl(data) if ext == ".stl" else None
        if simple is not None:
            (vertices, polygons, normals), warnings = simple, []
        else:
            vertices, polygons, normals, warnings = _load_with_trimesh(data, ext, p, label)
    mesh, more = repair(vertices, polygons, label=label, name=p.name, normals=normals, index_base=index_base)
    return mesh, warnings + more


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


def _read_bytes(p: Path, label: str, ext: str) -> bytes:
    """The bytes the parser of ``ext`` needs, after the file's head and size agree
    (:func:`congviz.core.io.headers.check_head`): garbage is rejected before it is read."""
    try:
        with open(p, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            head = read_head(fh)
            if size == 0 or (not head.strip() and size <= len(head)):
                return head
            limit = check_head(head, size, ext, label)
            return fh.read(limit)
    except PermissionError:
        raise MeshError(label, "permission denied (cannot read the file)") from None
    except IsADirectoryError:
        raise MeshError(label, "is a directory, not a mesh file") from None
    except MemoryError:
        raise MeshError(label, "too large to read into memory") from None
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


def _numbers(text: str, count: int, dtype) -> np.ndarray | None:
    """The ``count`` whitespace-separated numbers of ``text`` parsed in C (``np.fromstring``), or
    ``None`` when the text holds anything else (then the count does not match)."""
    with _warnings.catch_warnings():  # (the module's functions name their lists of messages "warnings")
        _warnings.simplefilter("ignore")  # "string ... could not be read to its end": a mismatch, handled
        try:
            out = np.fromstring(text, dtype=dtype, sep=" ")
        except (ValueError, OverflowError):
            return None
    return out if out.size == count else None


def _rows_of(b: np.ndarray, starts: np.ndarray, ends: np.ndarray, skip: int) -> np.ndarray:
    """The bytes of the lines ``[start + skip, end]`` (each line's text after its keyword and its
    newline, if it has one), concatenated."""
    if len(starts) and bool((starts[1:] == ends[:-1] + 1).all()):  # one run of lines (the usual file)
        run = b[starts[0]:ends[-1] + 1]
        keep = np.ones(run.size, dtype=bool)
        keep[(starts - starts[0])[:, None] + np.arange(skip)] = False  # the keywords
        return run[keep]
    mark = np.zeros(b.size + 1, dtype=np.int32)
    mark[starts + skip] += 1  # (distinct lines: no index twice in one assignment)
    mark[np.minimum(ends + 1, b.size)] -= 1
    return b[np.cumsum(mark[:-1]) > 0]


def _three_fields(rows: np.ndarray, n_rows: int) -> str | None:
    """``rows`` (the bytes of ``n_rows`` lines, each ending in a newline but perhaps the last) as text
    when every row is three fields split by single spaces, else ``None``."""
    if rows.size == 0 or n_rows == 0:
        return None
    body = rows[:-1] if rows[-1] == 10 else rows
    sp, nl = body == 32, body == 10
    if body.size == 0 or sp[0] or sp[-1] or nl[-1] or bool(((body == 9) | (body == 13)).any()):
        return None
    if bool((sp[1:] & (sp[:-1] | nl[:-1])).any()) or bool((sp[:-1] & nl[1:]).any()):
        return None  # two spaces, or a space next to a line end
    row_starts = np.r_[0, np.flatnonzero(nl) + 1]  # (the last byte is no newline: every start is inside)
    per_row = np.add.reduceat(sp, row_starts, dtype=np.int32)  # a newline is not a space: the row's count
    if per_row.size != n_rows or not bool((per_row == 2).all()):
        return None
    try:
        return body.tobytes().decode("ascii")
    except UnicodeDecodeError:
        return None


def _obj_tables_fast(text: str | bytes):
    """The tables of :func:`_parse_obj`'s line loop for plain files, or ``None`` (then the loop
    runs): every line empty, a comment (``#`` first), an ignored keyword line, or ``v``, ``vn`` or
    a triangle ``f`` with three single-space separated fields of one corner form, and every face
    index positive. The lines are told apart by their first bytes and each table's numbers parsed
    in C in one call, all on the file's bytes (the loop costs ~3 µs per line, ~0.3 s for a
    56k-face scan); the numbers are those of the loop (``float``/``int`` of each token; anything
    else falls back to the loop, which also names the line of an error)."""
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    b = np.frombuffer(data, dtype=np.uint8)
    nl = np.flatnonzero(b == 10)
    starts, ends = np.r_[0, nl + 1], np.r_[nl, b.size]  # a line is [start, end), its newline at end
    lens = ends - starts
    pad = np.r_[b, np.zeros(3, dtype=np.uint8)]
    c0, c1, c2 = (np.where(lens > k, pad[np.minimum(starts + k, b.size)], 0) for k in range(3))
    is_v = (c0 == ord("v")) & (c1 == 32)
    is_vn = (c0 == ord("v")) & (c1 == ord("n")) & (c2 == 32)
    is_f = (c0 == ord("f")) & (c1 == 32)
    is_vt = (c0 == ord("v")) & (c1 == ord("t")) & (c2 == 32)  # (ignored, and as many as the vertices)
    rest = np.flatnonzero(~(is_v | is_vn | is_f | is_vt) & (lens > 0) & (c0 != ord("#")))
    for r in rest:
        if bytes(b[starts[r]:ends[r]]).split(b" ", 1)[0].decode("utf-8", "replace") not in _OBJ_IGNORED:
            return None
    n_v, n_vn, n_f = int(is_v.sum()), int(is_vn.sum()), int(is_f.sum())
    if not n_v or not n_f:
        return None
    v_txt = _three_fields(_rows_of(b, starts[is_v], ends[is_v], 2), n_v)
    vn_txt = _three_fields(_rows_of(b, starts[is_vn], ends[is_vn], 3), n_vn) if n_vn else ""
    f_txt = _three_fields(_rows_of(b, starts[is_f], ends[is_f], 2), n_f)
    if v_txt is None or vn_txt is None or f_txt is None or any(c in t for t in (v_txt, vn_txt) for c in "#/"):
        return None
    vertices = _numbers(v_txt, 3 * n_v, np.float64)
    vn = _numbers(vn_txt, 3 * n_vn, np.float64) if n_vn else np.zeros(0)
    if vertices is None or vn is None:
        return None
    if "#" in f_txt:
        return None
    n = 3 * n_f
    n_slash = f_txt.count("/")
    slashed = n_slash > 0
    if not slashed:
        k = 1
    elif n_slash == 2 * n:
        k, f_txt = 3, f_txt.replace("//", "/0/")
    elif n_slash == n:
        k = 2
    else:
        return None
    fields = _numbers(f_txt.replace("/", " "), k * n, np.int64)
    if fields is None or not ((fields.reshape(n, k)[:, 0] > 0) & (fields.reshape(n, k)[:, 0] <= n_v)).all():
        return None  # negative or bad indices: the loop knows the lines (to count back, to name them)
    fields = fields.reshape(n, k) if slashed else fields
    # f_lines/f_nv/f_nvn only serve error messages and negative indices: not needed here
    zeros = np.zeros(n_f, dtype=np.int64)
    return vertices.reshape(-1, 3), vn.reshape(-1, 3), fields, np.full(n_f, 3), zeros, zeros, zeros, slashed


#: (face line, vertex line, first token of a line) for str and for bytes texts
_OBJ_SCAN = {kind: (re.compile(t(r"^[ \t]*fo?[ \t]"), re.M), re.compile(t(r"^[ \t]*v[ \t]"), re.M),
                    re.compile(t(r"^[ \t]*([^\s#]\S*|#)"), re.M))
             for kind, t in ((str, str), (bytes, str.encode))}


def _check_obj_has_faces(text, label: str) -> None:
    """Reject a text without face lines before it is decoded and its lines are tabulated (a 200 MB
    file of vertices or of prose would cost gigabytes of Python rows), with the line loop's
    messages. ``text``: the file's bytes (or a view of them), lines ending in ``\\n``."""
    is_str = isinstance(text, str)
    face_line, vertex_line, first_token = _OBJ_SCAN[str if is_str else bytes]
    if face_line.search(text):
        return
    if vertex_line.search(text):
        n_v = sum(1 for _ in vertex_line.finditer(text))
        raise MeshError(label, f"no faces (the file has {n_v} vertices but no 'f' lines)")
    n_comment = 0
    for m in first_token.finditer(text):
        kw = m.group(1) if is_str else bytes(m.group(1)).decode("utf-8", "replace")
        if kw == "#":
            n_comment += 1
        elif kw not in _OBJ_IGNORED and kw not in ("v", "vn", "f", "fo"):
            ln = (text.count("\n", 0, m.start()) if is_str else bytes(text[: m.start()]).count(b"\n")) + 1
            kw = kw if len(kw) <= 20 else kw[:20] + "..."
            raise MeshError(label, f"not an OBJ mesh: no 'v' or 'f' lines (line {ln} starts with {kw!r})")
    if n_comment:
        raise MeshError(label, "no mesh data: the file contains only comments")
    raise MeshError(label, "no vertices and no faces")


def _parse_obj(text: str, label: str, try_tables: bool = True):
    if "\\\n" in text:  # line continuation
        text = text.replace("\\\n", " ")
    _check_obj_has_faces(text, label)
    fast = _obj_tables_fast(text) if try_tables else None  # (False: the same text's bytes had no tables)
    if fast is not None:
        vertices, vn, fields, f_sizes, f_lines, f_nv, f_nvn, slashed = fast
        return _obj_from_tables(vertices, vn, None, f_sizes, f_lines, f_nv, f_nvn, slashed, None, label, fields)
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
    return _obj_from_tables(vertices, vn_rows, f_tokens, f_sizes, f_lines, f_nv, f_nvn, slashed, bad_vn, label)


def _obj_from_tables(vertices, vn_rows, f_tokens, f_sizes, f_lines, f_nv, f_nvn, slashed, bad_vn, label,
                     fields=None):
    """Faces, indices and normals of an OBJ file from the tables of its lines (:func:`_parse_obj`);
    ``fields``: the face tokens already parsed (:func:`_obj_tables_fast`: one corner form)."""
    nV = len(vertices)
    if not len(f_sizes):
        raise MeshError(label, f"no faces (the file has {nV} vertices but no 'f' lines)")

    sizes = np.asarray(f_sizes, dtype=np.int64)
    face_of_corner = np.repeat(np.arange(len(sizes)), sizes)
    vn_idx = None
    if fields is not None and not slashed:
        idx = fields
    elif slashed:
        fields = _split_slashed(f_tokens) if fields is None else fields
        if fields is not None:  # fast path: every corner has the same v/vt/vn form
            idx = fields[:, 0]
            if fields.shape[1] == 3 and len(vn_rows):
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
    _check_index_range(idx, (idx0 < 0) | (idx0 >= nV), face_of_corner, f_lines, label, f"the file has {nV} vertices")

    warnings: list[str] = []
    normals = None
    if len(vn_rows):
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
            elif slashed and f_tokens is not None and any(len(t.split("/")) > 2 for t in f_tokens):
                warnings.append(
                    f"{label}: ignoring the normals from the file (only some face corners reference a normal)"
                )
            elif len(vn) == nV:
                normals = vn  # one 'vn' per 'v', faces do not reference them: the usual implicit pairing
    return vertices, Flat(idx0, sizes), normals, warnings


def _check_index_range(idx, bad, face_of_corner, f_lines, label, detail: str) -> None:
    """Reject the first face vertex index flagged ``bad``, naming its line and ``detail``."""
    if bad.any():
        c = int(np.flatnonzero(bad)[0])
        raise MeshError(label, f"line {f_lines[face_of_corner[c]]}: face vertex index {int(idx[c])} is out of "
                               f"range ({detail})")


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


def _off_lines(text: str):
    """``(line number, tokens)`` of the non-empty lines of an OFF text, comments removed, lazily."""
    start, lineno = 0, 0
    while start <= len(text):
        end = text.find("\n", start)
        end = len(text) if end < 0 else end
        lineno += 1
        line = text[start:end]
        if "#" in line:
            line = line.split("#", 1)[0]
        toks = line.split()
        if toks:
            yield lineno, toks
        start = end + 1


def _check_off_header(text: str, label: str, length: int | None = None) -> None:
    """The header and counts of an OFF text judged from its first lines, before all its lines are
    split (a 200 MB text that is not OFF would cost gigabytes of Python lists): the messages of
    :func:`_parse_off`, and counts the text is too short to hold."""
    head = _off_lines(text)
    first = next(head, None)
    if first is None:
        if length is not None and length > len(text):
            return  # only comments in the head of a longer file: the parser reads on
        raise MeshError(label, "no mesh data: the file contains only comments")
    lineno, s = first
    m = _OFF_HEADER.match(s[0])
    counts = s
    if m:
        counts = s[1:]
        if not counts and not (m.group(4) or m.group(5)) and not (len(s) > 1 and s[1].upper() == "BINARY"):
            nxt = next(head, None)
            if nxt is None:
                return  # _parse_off says what is missing
            lineno, counts = nxt
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (ValueError, IndexError):
        if not m:
            raise MeshError(label, "not an OFF file (no 'OFF' header)") from None
        return
    # the least text a vertex ("0 0 0\n") and a triangle ("3 0 1 2\n") take
    length = len(text) if length is None else length  # ``text`` may be the head of a longer file
    if nv >= 0 and nf >= 0 and 6 * nv + 8 * nf > length:
        raise MeshError(label, f"line {lineno}: the header announces {nv} vertices and {nf} faces, more than "
                               f"the file's {length} characters can hold")


def _off_tables_fast(data: bytes):
    """``(vertices, polygons)`` of a plain OFF file, or ``None`` (then the line loop runs): no
    comments, an ``OFF`` line, a counts line, then exactly the announced vertex lines of three numbers
    and triangle lines ``3 i j k`` with indices in range, each table parsed in C in one call."""
    if b"#" in data or b"\r" in data:
        return None
    b = np.frombuffer(data, dtype=np.uint8)
    ws = (b == 32) | (b == 9) | (b == 10)
    first = ~ws & np.r_[True, ws[:-1]]  # the first byte of every token
    nl = np.flatnonzero(b == 10)
    starts, ends = np.r_[0, nl + 1], np.r_[nl, b.size]
    cs = np.r_[0, np.cumsum(first)]
    tokens = cs[ends] - cs[starts]
    lines = np.flatnonzero(tokens > 0)
    if len(lines) < 4 or bytes(b[starts[lines[0]]:ends[lines[0]]]).split() != [b"OFF"]:
        return None
    counts = bytes(b[starts[lines[1]]:ends[lines[1]]]).split()
    if len(counts) != 3 or not all(c.isdigit() for c in counts):
        return None
    nv, nf = int(counts[0]), int(counts[1])
    if nv < 3 or nf < 1 or len(lines) != 2 + nv + nf:
        return None
    vl, fl = lines[2:2 + nv], lines[2 + nv:]
    if not (bool((tokens[vl] == 3).all()) and bool((tokens[fl] == 4).all())):
        return None
    try:
        v_txt = bytes(b[starts[vl[0]]:ends[vl[-1]]]).decode("ascii")
        f_txt = bytes(b[starts[fl[0]]:ends[fl[-1]]]).decode("ascii")
    except UnicodeDecodeError:
        return None
    vertices, f = _numbers(v_txt, 3 * nv, np.float64), _numbers(f_txt, 4 * nf, np.int64)
    if vertices is None or f is None:
        return None
    f = f.reshape(nf, 4)
    if not bool((f[:, 0] == 3).all()) or not bool(((f[:, 1:] >= 0) & (f[:, 1:] < nv)).all()):
        return None
    return vertices.reshape(nv, 3), Flat(np.ascontiguousarray(f[:, 1:]).reshape(-1), np.full(nf, 3, dtype=np.int64))


def _parse_off(text: str, label: str):
    _check_off_header(text, label)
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
    _check_index_range(idx, (idx < 0) | (idx >= nv), face_of_corner, f_lines, label,
                       f"the file has {nv} vertices, indices 0..{nv - 1}")
    return vertices, Flat(idx, sizes), normals, []


# ====================================================================== trimesh formats
def _load_with_trimesh(data: bytes, ext: str, p: Path, label: str):
    import trimesh  # here: trimesh (~0.3 s to import) loads only for the formats congviz does not parse itself

    ftype = ext[1:]
    fmt = ftype.upper()
    try:
        if ftype in ("glb", "gltf"):
            loaded = _load_gltf_scene(trimesh, data, ftype, p)
        else:
            loaded = trimesh.load(_io.BytesIO(data), file_type=ftype, process=False)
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
    warnings: list[str] = []
    if not parts and ftype == "ply":
        strips = _ply_strips_part(loaded, label)
        if strips is not None:
            part, n_strips = strips
            parts.append(part)
            warnings.append(f"{label}: read {n_strips} triangle strip{'s' * (n_strips != 1)} as "
                            f"{len(part[1][1])} triangles")
    if not parts:
        raise MeshError(label, f"no faces: no triangle mesh found (not a valid {fmt} mesh file?)")
    if len(parts) == 1:
        vertices, polygons, normals = parts[0]
    else:
        warnings.append(f"{label}: flattened {len(parts)} meshes of the scene into one mesh")
        offs = np.cumsum([0] + [len(q[0]) for q in parts])
        vertices = np.concatenate([q[0] for q in parts])
        idx = np.concatenate([q[1][0] + o for q, o in zip(parts, offs[:-1], strict=True)])
        sizes = np.concatenate([q[1][1] for q in parts])
        polygons = Flat(idx, sizes)
        normals = None
        if all(q[2] is not None for q in parts):
            normals = np.concatenate([q[2] for q in parts])
    return vertices, polygons, normals, warnings


#: metadata key under which :func:`_load_gltf_scene` keeps each geometry's normals from the file.
_FILE_NORMALS = "congviz_vertex_normals"


def _load_gltf_scene(trimesh, data: bytes, ftype: str, p: Path):
    """A GLB/GLTF file as a ``trimesh.Scene`` through trimesh's public loaders, each geometry's
    ``NORMAL`` attribute (if any) kept in its ``metadata[_FILE_NORMALS]``."""
    from trimesh.exchange import gltf  # (trimesh is imported by the caller, late)

    if ftype == "gltf":
        kw = gltf.load_gltf(_io.BytesIO(data), resolver=trimesh.resolvers.FilePathResolver(str(p)), process=False)
    else:
        kw = gltf.load_glb(_io.BytesIO(data), process=False)
    for g in (kw.get("geometry") or {}).values():
        if isinstance(g, dict) and g.get("vertex_normals") is not None:
            g.setdefault("metadata", {})[_FILE_NORMALS] = np.asarray(g["vertex_normals"], dtype=np.float64)
    return trimesh.load_scene(kw)


def _trimesh_part(g, T):
    """``(vertices, (indices, sizes), normals)`` of one trimesh geometry, transformed by ``T``."""
    vertices = np.asarray(g.vertices, dtype=np.float64)
    faces = np.asarray(g.faces, dtype=np.int64).reshape(-1, 3)
    polygons = Flat(faces.reshape(-1), np.full(len(faces), 3, dtype=np.int64))
    normals = None
    raw = g.metadata.get("_ply_raw") if isinstance(g.metadata, dict) else None
    if raw is not None:
        vertices, polygons, normals = _from_ply_raw(raw, vertices, polygons)
    else:
        given = g.metadata.get(_FILE_NORMALS) if isinstance(g.metadata, dict) else None
        if given is not None and np.shape(given) == vertices.shape:
            normals = np.asarray(given, dtype=np.float64)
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
            polygons = Flat(arr.reshape(-1), np.full(len(arr), arr.shape[1], dtype=np.int64))
        else:
            seqs = [np.asarray(q, dtype=np.int64).reshape(-1) for q in lists]
            sizes = np.array([len(q) for q in seqs], dtype=np.int64)
            idx = np.concatenate(seqs) if seqs else np.zeros(0, dtype=np.int64)
            polygons = Flat(idx, sizes)
    except (KeyError, TypeError, ValueError, StopIteration, AttributeError):
        pass
    return vertices, polygons, normals


def _ply_strips_part(loaded, label: str):
    """A PLY with a ``tristrips`` element (Cyberware scans; trimesh reads it as points): its strips
    as triangles, ``((vertices, polygons, None), n_strips)``, or ``None`` without strips."""
    meta = getattr(loaded, "metadata", None)
    raw = meta.get("_ply_raw") if isinstance(meta, dict) else None
    if not isinstance(raw, dict) or "tristrips" not in raw:
        return None
    try:
        vd = raw["vertex"]["data"]
        vertices = np.stack([np.asarray(vd[c], dtype=np.float64).reshape(-1) for c in ("x", "y", "z")], axis=1)
        lists = raw["tristrips"]["data"]["vertex_indices"]
        if isinstance(lists, np.ndarray) and lists.dtype.names:
            lists = lists[lists.dtype.names[-1]]
        rows = [np.asarray(q, dtype=np.int64).reshape(-1) for q in lists]
    except (KeyError, TypeError, ValueError, AttributeError):
        raise MeshError(label, "triangle strips ('tristrips') that cannot be read") from None
    tri = strips_to_triangles(rows)
    return (vertices, Flat(tri.reshape(-1), np.full(len(tri), 3, dtype=np.int64)), None), len(rows)


def strips_to_triangles(strips) -> np.ndarray:
    """Triangles ``T×3`` of triangle strips (each a vertex sequence, ``-1`` restarting a strip):
    triangle ``i`` of a run is ``(s[i], s[i+1], s[i+2])``, its first two corners swapped when ``i``
    is odd so that all keep the run's winding; triangles with a repeated vertex (the strips' turns)
    are dropped."""
    seqs = [np.r_[np.asarray(q, dtype=np.int64).reshape(-1), -1] for q in strips]
    if not seqs:
        return np.zeros((0, 3), dtype=np.int64)
    s = np.concatenate(seqs)
    if len(s) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    pos = np.arange(len(s))
    run_start = np.maximum.accumulate(np.where(s < 0, pos + 1, 0))  # first index of each run
    a, b, c = s[:-2], s[1:-1], s[2:]
    ok = (a >= 0) & (b >= 0) & (c >= 0)
    odd = ((pos[:-2] - run_start[:-2]) % 2) == 1
    t = np.stack([np.where(odd, b, a), np.where(odd, a, b), c], axis=1)[ok]
    keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    return t[keep]


def _reverse_polygons(idx: np.ndarray, sizes: np.ndarray):
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    ends = starts + sizes - 1
    face = np.repeat(np.arange(len(sizes)), sizes)
    pos = np.arange(len(idx)) - starts[face]
    return Flat(idx[ends[face] - pos], sizes)

