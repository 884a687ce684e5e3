"""A mesh file judged by its first bytes and its size, before anything is read into memory.

Garbage (gigabytes of zeros named ``.ply``), truncated downloads and headers that announce more
elements than the file can hold are rejected after reading at most :data:`HEAD_BYTES`, so a rejected
file costs a small, fixed amount of memory; the parsers read the rest only when the header and the
size agree. :func:`read_limit` says how many bytes the parser needs (a binary STL's trailing bytes
beyond its triangles are not read).
"""

from __future__ import annotations

import json
import struct

from congviz.core.io.common import MeshError

#: Bytes read to judge a file (a PLY header, an STL's count, a GLB's header, text vs binary).
HEAD_BYTES = 1 << 16
#: Sizes in bytes of the PLY scalar types.
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}
#: The smallest ASCII record of one number ("0" and a separator).
_ASCII_NUMBER = 2
#: Trailing bytes a binary STL may carry beyond its announced triangles before the count is doubted.
STL_SLACK = 4096


def read_head(fh) -> bytes:
    """The first :data:`HEAD_BYTES` of the open file ``fh`` (left at its start again)."""
    head = fh.read(HEAD_BYTES)
    fh.seek(0)
    return head


def check_head(head: bytes, size: int, ext: str, label: str) -> int:
    """Judge a file by its ``head`` and ``size``; returns how many bytes the parser should read
    (``size``, or less for a binary STL with trailing bytes). Raises :class:`MeshError` (one line)."""
    if ext in (".obj", ".off"):
        if b"\x00" in head:
            raise MeshError(label, f"contains binary data; not a text {ext[1:].upper()} file")
        return size
    if ext == ".ply":
        _check_ply(head, size, label)
        return size
    if ext == ".stl":
        return _check_stl(head, size, label)
    if ext == ".glb":
        _check_glb(head, size, label)
    if ext == ".gltf" and b"\x00" in head:
        raise MeshError(label, "contains binary data; not a GLTF (JSON) file (a binary glTF is .glb)")
    return size


# ---------------------------------------------------------------------------------- PLY
def _check_ply(head: bytes, size: int, label: str) -> None:
    if not head.startswith(b"ply"):
        what = "starts with zero bytes" if head[:16].strip(b"\x00") == b"" else "no 'ply' header line"
        raise MeshError(label, f"not a PLY file ({what})")
    end = head.find(b"end_header")
    if end < 0:
        raise MeshError(label, f"not a valid PLY file (no 'end_header' in the first {HEAD_BYTES // 1024} KB)")
    nl = head.find(b"\n", end)
    body = size - (nl + 1 if nl >= 0 else end + len(b"end_header"))
    try:
        text = head[:end].decode("ascii")
    except UnicodeDecodeError:
        raise MeshError(label, "not a valid PLY file (the header is not ASCII text)") from None
    fmt = None
    elements: list[list] = []  # [name, count, fixed bytes, list count sizes, n numbers (ascii)]
    for line in text.replace("\r", "\n").split("\n"):
        s = line.split()
        if not s or s[0] in ("ply", "comment", "obj_info"):
            continue
        if s[0] == "format" and len(s) >= 2:
            fmt = s[1]
        elif s[0] == "element" and len(s) == 3:
            try:
                count = int(s[2])
            except ValueError:
                raise MeshError(label, f"not a valid PLY file (element {s[1]!r} has count {s[2][:20]!r})") from None
            if count < 0:
                raise MeshError(label, f"not a valid PLY file (element {s[1]!r} has a negative count)")
            elements.append([s[1], count, 0, 0, 0])
        elif s[0] == "property" and elements:
            el = elements[-1]
            if len(s) >= 5 and s[1] == "list":
                el[3] += _PLY_SIZES.get(s[2], 1)
                el[4] += 1
            elif len(s) >= 3:
                el[2] += _PLY_SIZES.get(s[1], 1)
                el[4] += 1
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise MeshError(label, f"not a valid PLY file (format {fmt!r}; expected ascii or binary)")
    # the least each element needs: fixed properties, and a count (ASCII: one number) per list
    if fmt == "ascii":
        need = sum(count * _ASCII_NUMBER * n_numbers for _, count, _, _, n_numbers in elements)
    else:
        need = sum(count * (fixed + lists) for _, count, fixed, lists, _ in elements)
    if need > body:
        counts = ", ".join(f"{count} {_plural(name) if count != 1 else name}" for name, count, *_ in elements[:3])
        raise MeshError(label, f"truncated or damaged PLY file: the header announces {counts} (at least "
                               f"{need} bytes of data) but the file has {max(body, 0)} bytes after its header")


# ---------------------------------------------------------------------------------- STL
def _check_stl(head: bytes, size: int, label: str) -> int:
    if size < 84:
        if head.lstrip().lower().startswith(b"solid"):
            return size  # a tiny ASCII STL: the parser says what is wrong with it
        raise MeshError(label, f"not a valid STL file ({size} bytes; a binary STL has at least 84)")
    (n,) = struct.unpack("<I", head[80:84])
    expected = 84 + 50 * n
    if head.lstrip().lower().startswith(b"solid") and (expected != size or b"facet" in head[:1024].lower()):
        if b"\x00" in head:
            raise MeshError(label, "contains binary data after an ASCII 'solid' line; not a valid STL file")
        if b"facet" not in head.lower() and size > len(head):
            raise MeshError(label, f"not a valid STL file: neither ASCII (no 'facet' in its first "
                                   f"{HEAD_BYTES // 1024} KB) nor binary (its count announces {n} triangles, "
                                   f"{expected} bytes, but the file has {size})")
        return size  # ASCII STL (a binary one may begin with "solid" too: then its count matches)
    if n == 0:
        raise MeshError(label, f"binary STL with 0 triangles in its header ({size} bytes of data ignored)"
                        if size > 84 else "binary STL with no triangles")
    if size < expected:
        raise MeshError(label, f"truncated binary STL: the header announces {n} triangles ({expected} bytes) but "
                               f"the file has {size} bytes")
    if size > expected + STL_SLACK:
        raise MeshError(label, f"damaged binary STL: the header announces {n} triangles ({expected} bytes) but the "
                               f"file has {size} bytes")
    return expected


# ---------------------------------------------------------------------------------- GLB
def _check_glb(head: bytes, size: int, label: str) -> None:
    if len(head) < 20 or head[:4] != b"glTF":
        raise MeshError(label, "not a GLB file (no 'glTF' magic)")
    _, length = struct.unpack("<II", head[4:12])
    if length > size:
        raise MeshError(label, f"truncated GLB file: its header announces {length} bytes but the file has {size}")
    chunk_len, chunk_type = struct.unpack("<II", head[12:20])
    if chunk_type != 0x4E4F534A or 20 + chunk_len > length:  # "JSON"
        raise MeshError(label, "damaged GLB file (its first chunk is not a JSON chunk that fits the file)")
    if 20 + chunk_len <= len(head):
        try:
            json.loads(head[20:20 + chunk_len].decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise MeshError(label, "damaged GLB file (its JSON chunk is not valid JSON)") from None


def _plural(name: str) -> str:
    """The PLY element names' plurals (vertex → vertices, face → faces, edge → edges)."""
    return name[:-2] + "ices" if name.endswith("ex") else name + "s"
