"""The numpy PLY / binary STL readers give what trimesh's loaders give, and hand the rest to trimesh."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from congviz.core.io import fast, load_mesh
from congviz.core.io.readers import _load_with_trimesh
from congviz.core.surfaces import icosphere_mesh

RNG = np.random.default_rng(0)


def ply_bytes(fmt, vprops, vdata, fprops, fdata, extra_header=""):
    """A PLY file: ``vprops`` ``[(name, type)]`` with rows ``vdata``; ``fprops`` ``[(name, type)]`` or
    ``(name, "list", count_t, item_t)`` with rows ``fdata`` (a list property's value a sequence)."""
    head = ["ply", f"format {fmt} 1.0", "comment made by a test", f"element vertex {len(vdata)}"]
    head += [f"property {t} {n}" for n, t in vprops]
    head += [f"element face {len(fdata)}"]
    head += [f"property list {p[2]} {p[3]} {p[0]}" if p[1] == "list" else f"property {p[1]} {p[0]}" for p in fprops]
    head = "\n".join(head) + "\n" + extra_header + "end_header\n"
    codes = {"uchar": "u1", "char": "i1", "short": "i2", "ushort": "u2", "int": "i4", "uint": "u4",
             "float": "f4", "double": "f8"}
    if fmt == "ascii":
        real = ("float", "double")
        num = {t: (lambda x: repr(float(x))) if t in real else (lambda x: str(int(x))) for _, t in vprops}
        rows = [" ".join(num[t](x) for (_, t), x in zip(vprops, r, strict=True)) for r in vdata]
        for r in fdata:
            out = []
            for p, x in zip(fprops, r, strict=True):
                out += [str(len(x)), *map(str, x)] if p[1] == "list" else [str(x)]
            rows.append(" ".join(out))
        return head.encode() + ("\n".join(rows) + "\n").encode()
    o = ">" if fmt == "binary_big_endian" else "<"
    body = b"".join(np.array(x, dtype=o + codes[t]).tobytes()
                    for r in vdata for (_, t), x in zip(vprops, r, strict=True))
    for r in fdata:
        for p, x in zip(fprops, r, strict=True):
            if p[1] == "list":
                body += np.array(len(x), dtype=o + codes[p[2]]).tobytes() + np.array(x, dtype=o + codes[p[3]]).tobytes()
            else:
                body += np.array(x, dtype=o + codes[p[1]]).tobytes()
    return head.encode() + body


def sphere_rows(normals=False, colour=False):
    s = icosphere_mesh(1)
    props = [("x", "float"), ("y", "float"), ("z", "float")]
    cols = [s.vertices.astype(np.float32)]
    if normals:
        props += [("nx", "float"), ("ny", "float"), ("nz", "float")]
        cols.append(s.vertices.astype(np.float32))
    if colour:
        props += [("red", "uchar"), ("green", "uchar"), ("blue", "uchar")]
        cols.append(RNG.integers(0, 255, (len(s.vertices), 3)))
    return s, props, [tuple(r) for r in np.hstack(cols)]


def trimesh_reading(data, ext, tmp_path):
    v, polys, n, w = _load_with_trimesh(data, ext, tmp_path / f"m{ext}", f"m{ext}")
    return v, polys, n


def assert_same(a, b):
    (va, pa, na), (vb, pb, nb) = a, b
    np.testing.assert_array_equal(va, vb)
    np.testing.assert_array_equal(pa.indices, pb.indices)
    np.testing.assert_array_equal(pa.sizes, pb.sizes)
    assert (na is None) == (nb is None)
    if na is not None:
        np.testing.assert_array_equal(na, nb)


LAYOUTS = {
    "binary little endian": ("binary_little_endian", dict(), [("vertex_indices", "list", "uchar", "int")]),
    "binary big endian": ("binary_big_endian", dict(), [("vertex_indices", "list", "uchar", "int")]),
    "ascii": ("ascii", dict(), [("vertex_indices", "list", "uchar", "int")]),
    "normals and colours": ("binary_little_endian", dict(normals=True, colour=True),
                            [("vertex_indices", "list", "uchar", "uint")]),
    "ascii normals": ("ascii", dict(normals=True), [("vertex_index", "list", "uchar", "int")]),
    "face properties": ("binary_little_endian", dict(), [("flags", "uchar"), ("vertex_indices", "list", "int", "int"),
                                                         ("quality", "float")]),
    "ascii face properties": ("ascii", dict(), [("flags", "uchar"), ("vertex_indices", "list", "uchar", "int"),
                                                ("quality", "float")]),
}


@pytest.mark.parametrize("layout", LAYOUTS)
def test_ply_read_as_trimesh_reads_it(layout, tmp_path):
    fmt, kw, fprops = LAYOUTS[layout]
    s, vprops, vrows = sphere_rows(**kw)
    frows = []
    for f in s.faces:
        frows.append(tuple(7 if p[0] == "flags" else 0.5 if p[0] == "quality" else tuple(f) for p in fprops))
    data = ply_bytes(fmt, vprops, vrows, fprops, frows)
    mine = fast.read_ply(data)
    assert mine is not None
    assert_same(mine, trimesh_reading(data, ".ply", tmp_path))
    assert mine[0].dtype == np.float64 and mine[1].indices.dtype == np.int64


def test_ply_quads_and_double_coordinates(tmp_path):
    box = trimesh.creation.box()
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    vprops = [("x", "double"), ("y", "double"), ("z", "double")]
    for fmt in ("ascii", "binary_little_endian"):
        data = ply_bytes(fmt, vprops, [tuple(r) for r in box.vertices * 1e9 + 0.1],
                         [("vertex_indices", "list", "uchar", "int")], [(q,) for q in quads])
        mine = fast.read_ply(data)
        assert mine is not None and list(mine[1].sizes) == [4] * 6
        assert_same(mine, trimesh_reading(data, ".ply", tmp_path))


def test_ply_layouts_left_to_trimesh():
    s, vprops, vrows = sphere_rows()
    tri = [("vertex_indices", "list", "uchar", "int")]
    frows = [(tuple(f),) for f in s.faces]
    ok = ply_bytes("binary_little_endian", vprops, vrows, tri, frows)
    assert fast.read_ply(ok) is not None
    mixed = frows[:-1] + [((0, 1, 2, 3),)]
    wide = ply_bytes("binary_little_endian", vprops, vrows, [("vertex_indices", "list", "int", "int")], frows)
    at = wide.index(b"end_header\n") + len(b"end_header\n") + 12 * len(vrows)  # the first face's count
    huge_count = wide[:at] + np.array(2**30, dtype="<i4").tobytes() + wide[at + 4:]
    cases = {
        "mixed polygon sizes": ply_bytes("binary_little_endian", vprops, vrows, tri, mixed),
        "mixed polygon sizes, ascii": ply_bytes("ascii", vprops, vrows, tri, mixed),
        "trailing bytes": ok + b"\x00" * 7,
        "truncated": ok[:-5],
        "another element": ply_bytes("binary_little_endian", vprops, vrows, tri, frows,
                                     extra_header="element edge 0\nproperty int vertex1\n"),
        "no z": ply_bytes("ascii", vprops[:2], [r[:2] for r in vrows], tri, frows),
        "not a ply": b"solid x\n" + ok[3:],
        "ascii with words": ply_bytes("ascii", vprops, vrows, tri, frows) + b"junk\n",
        "fractional index": ply_bytes("ascii", vprops, vrows, tri, frows).replace(b"\n3 0 ", b"\n3 0.5 ", 1),
        "nan corner count": ply_bytes("ascii", vprops, vrows, tri, frows).replace(b"\n3 0 ", b"\nnan 0 ", 1),
        "huge corner count": ply_bytes("ascii", vprops, vrows, tri, frows).replace(b"\n3 0 ", b"\n1e300 0 ", 1),
        "binary huge corner count": huge_count,
    }
    for what, data in cases.items():
        assert fast.read_ply(data) is None, what


def test_binary_stl_read_as_trimesh_reads_it(tmp_path):
    m = trimesh.creation.icosphere(1)
    data = m.export(file_type="stl")
    mine = fast.read_binary_stl(data)
    assert mine is not None and len(mine[1].sizes) == len(m.faces)
    assert_same(mine, trimesh_reading(data, ".stl", tmp_path))
    ascii_stl = m.export(file_type="stl_ascii").encode()
    assert fast.read_binary_stl(ascii_stl) is None
    assert fast.read_binary_stl(data[:-3]) is None


def test_files_loaded_alike_with_and_without_trimesh(tmp_path):
    """load_mesh (repairs and warnings included) on the numpy path equals the trimesh path."""
    s, vprops, vrows = sphere_rows(normals=True)
    data = ply_bytes("binary_little_endian", vprops, vrows, [("vertex_indices", "list", "uchar", "int")],
                     [(tuple(f),) for f in s.faces])
    p = tmp_path / "s.ply"
    p.write_bytes(data)
    m, w = load_mesh(p)
    from congviz.core.io.repair import repair

    v, polys, n = trimesh_reading(data, ".ply", tmp_path)
    m2, w2 = repair(v, polys, label=str(p), name=p.name, normals=n, index_base=0)
    np.testing.assert_array_equal(m.vertices, m2.vertices)
    np.testing.assert_array_equal(m.faces, m2.faces)
    np.testing.assert_array_equal(m.vertex_normals_file, m2.vertex_normals_file)
    assert w == w2


def test_reading_a_binary_ply_or_stl_does_not_import_trimesh(tmp_path):
    m = trimesh.creation.icosphere(2)
    (tmp_path / "a.ply").write_bytes(m.export(file_type="ply", encoding="binary"))
    (tmp_path / "a.stl").write_bytes(m.export(file_type="stl"))
    code = ("import sys; from congviz.core.io import load_mesh; "
            f"[load_mesh(r'{tmp_path}/' + n) for n in ('a.ply', 'a.stl')]; print('trimesh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).parent)
    assert out.stdout.strip() == "False"
