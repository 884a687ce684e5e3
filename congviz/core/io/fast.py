"""PLY and binary STL files of the common layouts, read with numpy alone.

Scans and CAD exports mostly come as a PLY of one ``vertex`` and one ``face`` element (every face
with the same corner count) or as a binary STL; those are read here, in one ``np.frombuffer`` or
``np.fromstring`` each, without importing trimesh (~0.3 s of start-up on a command that reads one
file). Anything else (other elements, triangle strips, mixed polygon sizes, damaged bodies) gets
``None``, and the caller reads the file with trimesh, which then also says what is wrong with it.
"""

from __future__ import annotations

import warnings as _warnings

import numpy as np

from congviz.core.io.common import Flat

#: numpy types of the PLY scalar types (both spellings of the format's names).
_PLY_TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2", "ushort": "u2",
              "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_INDEX_NAMES = ("vertex_indices", "vertex_index")
#: Polygons with more corners than this go to trimesh (whose errors then name the file's problem).
_MAX_CORNERS = 1024


def read_ply(data: bytes):
    """``(vertices, polygons, normals)`` of a PLY file with a ``vertex`` element (scalar properties,
    ``x y z`` and optionally ``nx ny nz``) followed by a ``face`` element (one list of vertex indices
    of the same length on every face, scalar properties beside it), or ``None``."""
    header = _ply_header(data)
    if header is None:
        return None
    fmt, (nv, vprops), (nf, fprops), start = header
    names = [p[0] for p in vprops]
    if not {"x", "y", "z"} <= set(names) or len(set(names)) != len(names):
        return None
    lists = [i for i, p in enumerate(fprops) if p[1] == "list"]
    if len(lists) != 1 or fprops[lists[0]][0] not in _INDEX_NAMES:
        return None
    if fmt == "ascii":
        read = _ply_ascii(data[start:], nv, vprops, nf, fprops, lists[0])
    else:
        read = _ply_binary(data, start, ">" if fmt == "binary_big_endian" else "<", nv, vprops, nf, fprops, lists[0])
    if read is None:
        return None
    vcols, corners = read
    vertices = np.stack([vcols["x"], vcols["y"], vcols["z"]], axis=1)
    normals = None
    if all(c in vcols for c in ("nx", "ny", "nz")):
        normals = np.stack([vcols["nx"], vcols["ny"], vcols["nz"]], axis=1)
    k = corners.shape[1]
    return vertices, Flat(corners.reshape(-1), np.full(len(corners), k, dtype=np.int64)), normals


def _ply_header(data: bytes):
    """``(format, (n_vertices, vertex properties), (n_faces, face properties), body offset)`` or ``None``;
    a property is ``(name, type)`` or ``(name, "list", count type, item type)``."""
    end = data.find(b"end_header", 0, 1 << 16)
    if not data.startswith(b"ply") or end < 0:
        return None
    nl = data.find(b"\n", end)
    if nl < 0 or data[end + len(b"end_header"):nl].strip(b"\r \t"):
        return None
    try:
        lines = data[:end].decode("ascii").replace("\r", "\n").split("\n")
    except UnicodeDecodeError:
        return None
    fmt = None
    elements: list[tuple[str, int, list]] = []
    for line in lines[1:]:
        s = line.split()
        if not s or s[0] in ("comment", "obj_info"):
            continue
        if s[0] == "format" and len(s) == 3 and s[2] == "1.0" and fmt is None:
            fmt = s[1]
        elif s[0] == "element" and len(s) == 3 and s[2].isdigit():
            elements.append((s[1], int(s[2]), []))
        elif s[0] == "property" and elements and len(s) == 3 and s[1] in _PLY_TYPES:
            elements[-1][2].append((s[2], _PLY_TYPES[s[1]]))
        elif (s[0] == "property" and elements and len(s) == 5 and s[1] == "list" and s[2] in _PLY_TYPES
              and s[3] in _PLY_TYPES and _PLY_TYPES[s[2]][0] in "iu" and _PLY_TYPES[s[3]][0] in "iu"):
            elements[-1][2].append((s[4], "list", _PLY_TYPES[s[2]], _PLY_TYPES[s[3]]))
        else:
            return None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        return None
    if [e[0] for e in elements] != ["vertex", "face"] or elements[0][1] == 0 or elements[1][1] == 0:
        return None
    if any(p[1] == "list" for p in elements[0][2]):
        return None
    (_, nv, vprops), (_, nf, fprops) = elements
    return fmt, (nv, vprops), (nf, fprops), nl + 1


def _ply_binary(data: bytes, start: int, order: str, nv: int, vprops, nf: int, fprops, li: int):
    vtype = np.dtype([(name, order + t) for name, t in vprops])
    fstart = start + nv * vtype.itemsize
    name, _, count_t, item_t = fprops[li]
    before = np.dtype([(p[0], order + p[1]) for p in fprops[:li]]).itemsize
    if len(data) < fstart + before + np.dtype(count_t).itemsize:
        return None
    k = int(np.frombuffer(data, dtype=order + count_t, count=1, offset=fstart + before)[0])
    if not 3 <= k <= _MAX_CORNERS:
        return None
    fields = [(p[0], order + p[1]) for p in fprops[:li]] + [("_count", order + count_t), (name, order + item_t, (k,))]
    fields += [(p[0], order + p[1]) for p in fprops[li + 1:]]
    ftype = np.dtype(fields)
    if len({f[0] for f in fields}) != len(fields) or len(data) != fstart + nf * ftype.itemsize:
        return None
    v = np.frombuffer(data, dtype=vtype, count=nv, offset=start)
    f = np.frombuffer(data, dtype=ftype, count=nf, offset=fstart)
    if not bool((f["_count"] == k).all()):
        return None
    vcols = {c: v[c].astype(np.float64) for c in ("x", "y", "z", "nx", "ny", "nz") if c in vtype.names}
    return vcols, f[name].astype(np.int64)


def _ply_ascii(body: bytes, nv: int, vprops, nf: int, fprops, li: int):
    if b"\x00" in body:
        return None
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")  # "string ... could not be read to its end": not the simple layout
        try:
            numbers = np.fromstring(body.decode("ascii", "replace"), dtype=np.float64, sep=" ")
        except (ValueError, OverflowError):
            return None
    nvp = len(vprops)
    if numbers.size <= nv * nvp:
        return None
    v = numbers[:nv * nvp].reshape(nv, nvp)
    rest = numbers[nv * nvp:]
    k = rest[li]
    if not (3 <= k <= _MAX_CORNERS) or k != int(k):
        return None
    width = len(fprops) + int(k)
    if rest.size != nf * width:
        return None
    rows = rest.reshape(nf, width)
    corners = rows[:, li + 1:li + 1 + int(k)]
    if not bool((rows[:, li] == k).all()) or not bool((corners == np.round(corners)).all()):
        return None
    if np.abs(corners).max() >= 2.0 ** 53:
        return None
    names = [p[0] for p in vprops]
    vcols = {c: v[:, names.index(c)].copy() for c in ("x", "y", "z", "nx", "ny", "nz") if c in names}
    return vcols, corners.astype(np.int64)


def read_binary_stl(data: bytes):
    """``(vertices, triangles, None)`` of a binary STL (three corners per triangle, unshared, as the
    format stores them), or ``None`` for an ASCII STL or a body that does not match its count."""
    if len(data) < 84:
        return None
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    if n == 0 or len(data) != 84 + 50 * n:
        return None
    head = data[:80].lstrip().lower()
    if head.startswith(b"solid") and b"facet" in data[:1024].lower():
        return None  # ASCII that happens to match a count
    rec = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    tri = np.frombuffer(data, dtype=rec, count=n, offset=84)
    vertices = tri["corners"].reshape(-1, 3).astype(np.float64)
    return vertices, Flat(np.arange(3 * n, dtype=np.int64), np.full(n, 3, dtype=np.int64)), None
