"""Mesh input: every rejection and every repair of :mod:`congviz.core.io`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from congviz.core.io import MeshError, load_mesh, repair_mesh
from congviz.core.io import readers as cio
from congviz.core.mesh import TriMesh

BUNNY = Path(__file__).resolve().parents[2] / "assets" / "bunny.obj"  # copy of ../shared/meshes/bunny.obj

# ---------------------------------------------------------------------- fixtures / helpers
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
# outward, counter-clockwise seen from outside
CUBE_QUADS = np.array(
    [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]], dtype=np.int64
)
CUBE_TRIS = np.concatenate([CUBE_QUADS[:, [0, 1, 2]], CUBE_QUADS[:, [0, 2, 3]]])

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])


def obj_text(V, F, one_based=True) -> str:
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in np.asarray(V, dtype=float)]
    b = 1 if one_based else 0
    lines += ["f " + " ".join(str(int(i) + b) for i in f) for f in F]
    return "\n".join(lines) + "\n"


def write(tmp_path: Path, name: str, content) -> Path:
    p = tmp_path / name
    if isinstance(content, str):
        p.write_bytes(content.encode("utf-8"))
    else:
        p.write_bytes(content)
    return p


def signed_volume(m: TriMesh) -> float:
    c = m.face_corners
    return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)


def assert_clean(m: TriMesh, idempotent: bool = True) -> None:
    """Manifold, consistently wound, no degenerate faces; repairing again changes nothing."""
    assert (m.edge_face_count <= 2).all()
    he = m.half_edges
    assert len(np.unique(he, axis=0)) == len(he), "a directed edge occurs twice: inconsistent winding"
    assert (m.face_areas > 0).all()
    if not idempotent:  # split bow-ties are merged again, then split again
        return
    again, warnings = repair_mesh(m.vertices, m.faces)
    assert [w for w in warnings if "connected components" not in w] == []
    np.testing.assert_array_equal(again.faces, m.faces)
    np.testing.assert_array_equal(again.vertices, m.vertices)


def err(path_or_call) -> MeshError:
    with pytest.raises(MeshError) as ei:
        if callable(path_or_call):
            path_or_call()
        else:
            load_mesh(path_or_call)
    e = ei.value
    assert "\n" not in str(e)
    assert str(e) == f"{e.path}: {e.message}"
    return e


def icosphere(sub=2) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=sub)


# ---------------------------------------------------------------------- MeshError
def test_mesh_error_format():
    e = MeshError("a/b.obj", "no faces\n(really)")
    assert e.path == "a/b.obj"
    assert e.message == "no faces (really)"
    assert str(e) == "a/b.obj: no faces (really)"
    assert isinstance(e, Exception)


# ---------------------------------------------------------------------- path rejections
def test_missing_file(tmp_path):
    p = tmp_path / "nope.obj"
    e = err(p)
    assert e.path == str(p)
    assert "no such file" in e.message


def test_missing_parent_directory(tmp_path):
    p = tmp_path / "nodir" / "nope.obj"
    e = err(p)
    assert "no such file" in e.message and "does not exist" in e.message


def test_directory(tmp_path):
    d = tmp_path / "dir.obj"
    d.mkdir()
    e = err(d)
    assert str(d) in str(e) and "is a directory" in e.message


def test_path_under_a_file(tmp_path):
    f = write(tmp_path, "x.obj", obj_text(TETRA_V, TETRA_F))
    e = err(f / "y.obj")
    assert str(f / "y.obj") in str(e)
    assert "is a file, not a directory" in e.message and "x.obj" in e.message


def test_missing_vs_directory_vs_under_file_differ(tmp_path):
    f = write(tmp_path, "x.obj", obj_text(TETRA_V, TETRA_F))
    (tmp_path / "d").mkdir()
    msgs = {err(tmp_path / "nope.obj").message, err(tmp_path / "d").message, err(f / "y.obj").message}
    assert len(msgs) == 3


def test_unreadable_file_simulated(tmp_path, monkeypatch):
    p = write(tmp_path, "secret.obj", obj_text(TETRA_V, TETRA_F))

    def deny(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cio, "open", deny, raising=False)
    e = err(p)
    assert str(p) in str(e) and "permission denied" in e.message


@pytest.mark.parametrize("ext", [".obj", ".off", ".ply", ".stl", ".glb"])
def test_empty_file(tmp_path, ext):
    p = write(tmp_path, "empty" + ext, b"")
    e = err(p)
    assert "empty" in e.message


#: One-file rejections: (case, file name, content, phrases the one-line message must contain).
REJECTIONS = [
    ("whitespace_only_file", "blank.obj", " \n\t\r\n  \n", ("empty",)),
    ("comment_only_off", "c.off", "# nothing here\n# at all\n", ("only comments",)),
    ("garbage_text_obj", "g.obj", "hello world\nthis is not a mesh\n", ("not an OBJ mesh",)),
    ("garbage_off", "g.off", "hello world\nnot an off file\n", ("OFF",)),
    ("no_faces", "pts.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", ("no faces", "3 vertices")),
    ("negative_index_out_of_range_obj", "neg.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n",
     ("line 3", "-3", "out of range")),
    ("obj_index_zero_is_invalid", "zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
     ("index 0", "invalid", "start at 1")),
    ("index_out_of_range_off", "oor.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ("index 3", "out of range")),
    ("negative_index_off", "neg.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n", ("out of range",)),
    ("obj_vertex_with_two_numbers", "v2.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n",
     ("line 2", "2 coordinate", "expected 3")),
    ("obj_invalid_number", "bad.obj", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", ("line 2", "invalid number")),
    ("obj_invalid_face_index", "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 z\n",
     ("line 4", "invalid face vertex index")),
    ("off_truncated", "t.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n", ("4 vertices",)),
    ("off_no_faces", "t.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", ("no faces",)),
    ("only_two_vertex_faces", "lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\nf 2 3\n",
     ("all 2 faces are degenerate",)),
]


@pytest.mark.parametrize(("case", "name", "content", "phrases"), REJECTIONS, ids=[r[0] for r in REJECTIONS])
def test_rejected_file_names_the_problem(tmp_path, case, name, content, phrases):
    e = err(write(tmp_path, name, content))
    for phrase in phrases:
        assert phrase in e.message, (case, e.message)


@pytest.mark.parametrize("name", ["mesh.xyz", "mesh.txt", "mesh"])
def test_unknown_format(tmp_path, name):
    e = err(write(tmp_path, name, obj_text(TETRA_V, TETRA_F)))
    assert "unknown mesh format" in e.message and ".obj" in e.message


# ---------------------------------------------------------------------- content rejections
def test_comment_only_obj(tmp_path):
    e = err(write(tmp_path, "c.obj", "# just\n# comments\n\n#\n"))
    assert "only comments" in e.message


def test_garbage_binary_obj(tmp_path):
    rng = np.random.default_rng(0)
    e = err(write(tmp_path, "g.obj", rng.integers(0, 256, 4000, dtype=np.uint8).tobytes() + b"\x00"))
    assert "binary" in e.message


@pytest.mark.parametrize("ext", [".ply", ".stl", ".glb"])
def test_garbage_trimesh_formats(tmp_path, ext):
    e = err(write(tmp_path, "g" + ext, b"garbage garbage garbage\n" * 50))
    assert e.path.endswith("g" + ext)
    assert ext[1:].upper() in e.message


def test_no_faces_repair_mesh():
    e = err(lambda: repair_mesh(TETRA_V, np.zeros((0, 3), dtype=int), name="t"))
    assert e.path == "t" and "no faces" in e.message


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_nonfinite_coordinates_obj(tmp_path, bad):
    text = obj_text(TETRA_V, TETRA_F).replace("v 0.0 0.0 1.0", f"v 0.0 {bad} 1.0")
    assert bad in text
    e = err(write(tmp_path, "nan.obj", text))
    assert "NaN or infinite" in e.message and "vertex 4" in e.message  # 1-based in OBJ


def test_nonfinite_coordinates_repair_mesh():
    V = TETRA_V.copy()
    V[2, 1] = np.nan
    e = err(lambda: repair_mesh(V, TETRA_F))
    assert e.path == "mesh" and "NaN" in e.message and "vertex 2" in e.message


def test_nonfinite_coordinates_ply(tmp_path):
    text = (
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 nan 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n"
    )
    e = err(write(tmp_path, "nan.ply", text))
    assert "NaN" in e.message


def test_index_out_of_range_obj(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"
    e = err(write(tmp_path, "oor.obj", text))
    assert "line 4" in e.message and "index 4" in e.message and "out of range" in e.message


def test_index_out_of_range_ply(tmp_path):
    text = (
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"
    )
    e = err(write(tmp_path, "oor.ply", text))
    assert "index 7" in e.message and "out of range" in e.message


def test_index_out_of_range_repair_mesh():
    e = err(lambda: repair_mesh(TETRA_V, [[0, 1, 2], [0, 1, 9]], name="m"))
    assert "face 1" in e.message and "9" in e.message and "out of range" in e.message


def test_repair_mesh_2d_vertices():
    e = err(lambda: repair_mesh(np.zeros((3, 2)), [[0, 1, 2]]))
    assert "2-D" in e.message


def test_all_faces_degenerate(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 1 2\n"
    e = err(write(tmp_path, "flat.obj", text))
    assert "all 3 faces are degenerate" in e.message


def test_all_faces_degenerate_by_merging():
    V = np.array([[0, 0, 0], [1e-14, 0, 0], [1, 0, 0], [1, 1e-14, 0]])
    e = err(lambda: repair_mesh(V, [[0, 1, 2], [0, 2, 3]], name="m"))
    assert "degenerate" in e.message


def test_non_manifold_edge(tmp_path):
    # three triangles on the edge (0,0,0)-(1,0,0)
    V = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], dtype=float)
    F = [[0, 1, 2], [1, 0, 3], [0, 1, 4]]
    e = err(write(tmp_path, "fin.obj", obj_text(V, F)))
    assert "not manifold" in e.message
    assert "1 edge is shared by more than 2 faces" in e.message
    assert "shared by 3 faces" in e.message
    assert "(0, 0, 0)" in e.message and "(1, 0, 0)" in e.message
    assert "vertex 1 " in e.message and "vertex 2 " in e.message  # OBJ numbering


def test_non_manifold_edges_counted():
    # two cubes glued along... two fins: edges shared by 3 and by 4 faces
    V = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1], [0.5, 0, -1], [2, 0, 0]], float)
    F = [[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5], [1, 6, 2], [6, 1, 3], [1, 6, 4]]
    e = err(lambda: repair_mesh(V, F, name="fins"))
    assert "2 edges are shared by more than 2 faces" in e.message


def test_non_orientable_mobius():
    n = 12
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    V, F = [], []
    for a in t:
        for s in (-0.3, 0.3):
            V.append([(1 + s * np.cos(a / 2)) * np.cos(a), (1 + s * np.cos(a / 2)) * np.sin(a), s * np.sin(a / 2)])
    for i in range(n):
        a0, b0 = 2 * i, 2 * i + 1
        if i < n - 1:
            a1, b1 = 2 * i + 2, 2 * i + 3
        else:
            a1, b1 = 1, 0  # the half twist
        F += [[a0, a1, b1], [a0, b1, b0]]
    e = err(lambda: repair_mesh(np.array(V), F, name="mobius"))
    assert "not orientable" in e.message


# ---------------------------------------------------------------------- repairs
def test_clean_mesh_has_no_warnings(tmp_path):
    m, w = load_mesh(write(tmp_path, "cube.obj", obj_text(CUBE_V, CUBE_TRIS)))
    assert w == []
    assert m.name == "cube.obj" and m.n_vertices == 8 and m.n_faces == 12
    np.testing.assert_array_equal(m.faces, CUBE_TRIS)
    np.testing.assert_array_equal(m.vertices, CUBE_V)
    assert m.vertex_normals_file is None
    assert_clean(m)


def test_quads_triangulated(tmp_path):
    m, w = load_mesh(write(tmp_path, "cube.obj", obj_text(CUBE_V, CUBE_QUADS)))
    assert any("triangulated 6 quads into 12 triangles" in x for x in w)
    assert all(x.startswith(str(tmp_path / "cube.obj") + ": ") for x in w)
    assert m.n_faces == 12 and m.n_vertices == 8 and m.is_closed
    assert signed_volume(m) == pytest.approx(1.0)
    np.testing.assert_allclose(m.face_areas, 0.5)
    assert_clean(m)


def test_quads_triangulated_repair_mesh_array():
    m, w = repair_mesh(CUBE_V, CUBE_QUADS, name="cube")
    assert m.n_faces == 12 and signed_volume(m) == pytest.approx(1.0)
    assert w == ["cube: triangulated 6 quads into 12 triangles"]


def test_concave_quad(tmp_path):
    # a dart: vertex 2 is reflex; the fan from vertex 0 would overlap
    V = np.array([[0, 0, 0], [2, 0, 0], [0.6, 0.6, 0], [0, 2, 0]], float)  # reflex at 2
    m, w = repair_mesh(V, [[1, 2, 3, 0]], name="dart")
    poly_area = 0.5 * abs(np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1]))
    assert m.face_areas.sum() == pytest.approx(poly_area)
    assert (m.face_normals[:, 2] > 0).all()


def _pentagon_area(P):
    x, y = P[:, 0], P[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize("start", range(5))
def test_concave_pentagon(tmp_path, start):
    # an arrow head: reflex vertex at (1, 0.5); starting the polygon anywhere must work
    P = np.array([[0, 0, 0], [1, 0.5, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], float)
    P = np.roll(P, start, axis=0)
    text = obj_text(P, [[0, 1, 2, 3, 4]])
    m, w = load_mesh(write(tmp_path, "pent.obj", text))
    assert m.n_faces == 3
    assert any("triangulated 1 polygon with more than 4 sides into 3 triangles" in x for x in w)
    assert m.face_areas.sum() == pytest.approx(abs(_pentagon_area(P)))
    assert (m.face_normals[:, 2] > 0.999).all()  # winding of the polygon kept, no fold-over
    assert_clean(m)


def test_concave_polygon_tilted_and_nonplanar():
    # a concave star-like hexagon in a tilted plane, with a little noise off the plane
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    r = np.where(np.arange(12) % 2 == 0, 1.0, 0.4)
    P2 = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros(12)], axis=1)
    area = _pentagon_area(P2)
    rng = np.random.default_rng(1)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R *= np.sign(np.linalg.det(R))
    P = P2 @ R.T + [5, -3, 2]
    m, _ = repair_mesh(P, [list(range(12))])
    assert m.n_faces == 10
    assert m.face_areas.sum() == pytest.approx(area)
    normal = R[:, 2]
    assert (m.face_normals @ normal > 0.999).all()


def test_large_concave_polygon_single_path():
    # a comb with > 64 corners uses the one-polygon ear clipper
    teeth = 40
    top = []
    for i in range(teeth):  # left to right along the top: tooth, then a notch down to y = 0.3
        top += [[2 * i, 1, 0], [2 * i + 1, 1, 0], [2 * i + 1, 0.3, 0]]
    top = top[:-1]
    P = np.array([[0, 0, 0], [2 * teeth - 1, 0, 0]] + top[::-1], float)
    area = _pentagon_area(P)
    assert area > 0 and len(P) > 64
    m, _ = repair_mesh(P, [list(range(len(P)))])
    assert m.n_faces == len(P) - 2
    assert m.face_areas.sum() == pytest.approx(area)
    assert (m.face_normals[:, 2] > 0.999).all()


def test_mixed_polygon_sizes_keep_face_order():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0], [3, 0.5, 0]], float)
    polys = [[0, 1, 2, 3], [1, 4, 5, 2], [4, 6, 5]]
    m, w = repair_mesh(V, polys)
    assert m.n_faces == 5
    # faces of the first quad come first, the triangle last
    assert set(m.faces[-1]) == {4, 6, 5}
    assert m.face_areas.sum() == pytest.approx(2.5)


def test_short_faces_removed():
    m, w = repair_mesh(TETRA_V, [*TETRA_F.tolist(), [0, 1]])
    assert m.n_faces == 4
    assert any("removed 1 degenerate face" in x for x in w)


def test_duplicate_vertices_merged(tmp_path):
    # "triangle soup" cube: every face with its own 3 vertices
    V = CUBE_V[CUBE_TRIS.reshape(-1)]
    F = np.arange(36).reshape(12, 3)
    m, w = load_mesh(write(tmp_path, "soup.obj", obj_text(V, F)))
    assert m.n_vertices == 8 and m.n_faces == 12 and m.is_closed
    assert any("merged 28 duplicate vertices" in x for x in w)
    assert signed_volume(m) == pytest.approx(1.0)
    assert_clean(m)


def test_near_duplicate_vertices_merged_relative():
    V = np.vstack([CUBE_V, CUBE_V[0] + [1e-12, 0, 0]]) * 1e6
    F = CUBE_TRIS.copy()
    F[F == 0] = 8
    F[0] = CUBE_TRIS[0]  # one face uses the original vertex 0, the others its near copy
    m, w = repair_mesh(V, F)
    assert m.n_vertices == 8 and m.is_closed
    assert any("merged 1 duplicate vertex" in x for x in w)


def test_close_but_distinct_vertices_kept():
    # 1e-8 of the diagonal apart: well above the merge tolerance
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-8, 0, 0]], float)
    m, w = repair_mesh(V, [[0, 1, 2], [3, 2, 1]])
    assert m.n_vertices == 4 and not any("merged" in x for x in w)


@pytest.mark.parametrize("scale", [1e12, 1e-12])
def test_tiny_and_huge_scale_survive(tmp_path, scale):
    s = icosphere(3)
    V = s.vertices * scale + 3 * scale
    m, w = load_mesh(write(tmp_path, "scaled.obj", obj_text(V, s.faces)))
    assert w == []
    assert m.n_vertices == len(s.vertices) and m.n_faces == len(s.faces)
    np.testing.assert_array_equal(m.faces, s.faces)
    np.testing.assert_allclose(m.vertices, V, rtol=1e-15)
    assert m.is_closed and signed_volume(m) > 0


@pytest.mark.parametrize("scale", [1e12, 1e-12])
def test_tiny_and_huge_scale_soup_merged(scale):
    s = icosphere(2)
    V = s.vertices[s.faces.reshape(-1)] * scale
    m, w = repair_mesh(V, np.arange(len(V)).reshape(-1, 3))
    assert m.n_vertices == len(s.vertices) and m.n_faces == len(s.faces)
    assert m.is_closed


def test_unreferenced_vertices_dropped(tmp_path):
    V = np.vstack([[9, 9, 9], TETRA_V, [[5, 5, 5], [6, 6, 6]]])
    m, w = load_mesh(write(tmp_path, "unref.obj", obj_text(V, TETRA_F + 1)))
    assert m.n_vertices == 4
    np.testing.assert_array_equal(m.vertices, TETRA_V)
    np.testing.assert_array_equal(m.faces, TETRA_F)
    assert any("dropped 3 unreferenced vertices" in x for x in w)


def test_degenerate_faces_removed(tmp_path):
    # a sliver (collinear, with a midpoint vertex) and a face with a repeated index
    V = np.vstack([TETRA_V, [[0.5, 0, 0]]])
    F = [*TETRA_F.tolist(), [0, 4, 1], [1, 1, 2]]
    m, w = load_mesh(write(tmp_path, "deg.obj", obj_text(V, F)))
    assert m.n_faces == 4 and m.n_vertices == 4 and m.is_closed
    assert any("removed 2 degenerate faces" in x for x in w)
    assert any("dropped 1 unreferenced vertex" in x for x in w)


def test_degenerate_tolerance_is_relative():
    # a perfectly valid thin triangle far below the absolute scale of 1e-12 stays
    s = 1e-15
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1e-3, 0]]) * s
    m, w = repair_mesh(V, [[0, 1, 2]])
    assert m.n_faces == 1 and w == []


def test_duplicate_faces_removed():
    F = [*TETRA_F.tolist(), TETRA_F[1].tolist(), TETRA_F[2][::-1].tolist(), np.roll(TETRA_F[3], 1).tolist()]
    m, w = repair_mesh(TETRA_V, F, name="t")
    assert m.n_faces == 4
    assert "t: removed 3 duplicate faces" in w
    assert m.is_closed and signed_volume(m) > 0
    assert_clean(m)


def test_inconsistent_winding_fixed(tmp_path):
    s = icosphere(2)
    rng = np.random.default_rng(3)
    F = s.faces.copy()
    flip = rng.random(len(F)) < 0.3
    F[flip] = F[flip][:, ::-1]
    m, w = load_mesh(write(tmp_path, "flipped.obj", obj_text(s.vertices, F)))
    assert any(f"fixed inconsistent winding: flipped {int(flip.sum())} faces" in x for x in w)
    assert m.n_faces == len(F)
    # every face now wound like the (outward) original
    orig = {tuple(np.roll(f, -np.argmin(f))) for f in s.faces}
    got = {tuple(np.roll(f, -np.argmin(f))) for f in m.faces}
    assert got == orig
    assert signed_volume(m) > 0
    assert_clean(m)


def test_majority_flipped_closed_mesh_made_outward():
    s = icosphere(2)
    F = s.faces.copy()
    F[5:] = F[5:, ::-1]  # most faces inward
    m, w = repair_mesh(s.vertices, F, name="s")
    assert any("fixed inconsistent winding: flipped 5 faces" in x for x in w)
    assert any("reversed the orientation of 1 of 1 closed component" in x for x in w)
    assert signed_volume(m) > 0
    assert_clean(m)


def test_inward_closed_mesh_made_outward(tmp_path):
    m, w = load_mesh(write(tmp_path, "inward.obj", obj_text(CUBE_V, CUBE_TRIS[:, ::-1])))
    assert signed_volume(m) == pytest.approx(1.0)
    assert len(w) == 1 and "reversed the orientation of 1 of 1 closed component" in w[0]
    assert "outward" in w[0]
    assert_clean(m)


def test_open_mesh_winding_fixed_and_not_reoriented():
    # a 6×6 grid with one flipped triangle: the majority (+z) wins, no outward rule on open meshes
    n = 6
    xs, ys = np.meshgrid(np.arange(n), np.arange(n))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1).astype(float)
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j + 1, (i + 1) * n + j
            F += [[a, b, c], [a, c, d]]
    F = np.array(F)
    F[7] = F[7, ::-1]
    m, w = repair_mesh(V, F)
    assert any("flipped 1 face" in x for x in w) and not any("reversed" in x for x in w)
    assert (m.face_normals[:, 2] > 0).all()
    assert not m.is_closed
    assert_clean(m)


def test_bow_tie_split():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    m, w = repair_mesh(V, [[0, 1, 2], [0, 3, 4]], name="bt")
    assert m.n_vertices == 6 and m.n_faces == 2
    assert "bt: split 1 non-manifold vertex (bow-ties) into 2 separate copies" in w
    assert "bt: the mesh has 2 connected components (all kept)" in w
    np.testing.assert_array_equal(m.vertices[m.faces[0][0]], m.vertices[m.faces[1][0]])
    assert m.faces[0][0] != m.faces[1][0]
    assert_clean(m, idempotent=False)


def test_bow_tie_two_tetrahedra(tmp_path):
    # two closed tetrahedra sharing one vertex; the second one inside out
    V2 = -TETRA_V[1:]
    V = np.vstack([TETRA_V, V2])
    F2 = np.where(TETRA_F == 0, 0, TETRA_F + 3)
    F = np.vstack([TETRA_F, F2])  # the mirror makes the second one inward
    m, w = load_mesh(write(tmp_path, "bt.obj", obj_text(V, F)))
    assert m.n_vertices == 8 and m.n_faces == 8
    assert any("split 1 non-manifold vertex" in x for x in w)
    assert any("2 connected components" in x for x in w)
    assert any("reversed the orientation of 1 of 2 closed components" in x for x in w)
    assert m.is_closed
    assert signed_volume(TriMesh(m.vertices, m.faces[:4])) > 0
    assert signed_volume(TriMesh(m.vertices, m.faces[4:])) > 0
    assert_clean(m, idempotent=False)


def test_bow_tie_fan_of_three():
    # three triangles sharing only the centre vertex: 2 extra copies
    V = [[0, 0, 0]]
    F = []
    for k in range(3):
        a = 2 * np.pi * k / 3
        V += [[np.cos(a), np.sin(a), 0], [np.cos(a + 0.5), np.sin(a + 0.5), 0]]
        F.append([0, 1 + 2 * k, 2 + 2 * k])
    m, w = repair_mesh(np.array(V), F)
    assert m.n_vertices == 9
    assert any("split 1 non-manifold vertex (bow-ties) into 3 separate copies" in x for x in w)


def test_several_components_kept(tmp_path):
    V = np.vstack([CUBE_V, CUBE_V + 3, CUBE_V - 3])
    F = np.vstack([CUBE_TRIS, CUBE_TRIS + 8, CUBE_TRIS[:, ::-1] + 16])
    m, w = load_mesh(write(tmp_path, "three.obj", obj_text(V, F)))
    assert m.n_vertices == 24 and m.n_faces == 36
    assert any("the mesh has 3 connected components (all kept)" in x for x in w)
    assert any("reversed the orientation of 1 of 3 closed components" in x for x in w)
    for k in range(3):
        assert signed_volume(TriMesh(m.vertices, m.faces[12 * k : 12 * k + 12])) == pytest.approx(1.0)


# ---------------------------------------------------------------------- OBJ robustness
def cube_obj_with_normals(form="v//vn") -> str:
    lines = [f"v {x} {y} {z}" for x, y, z in CUBE_V]
    lines += [f"vt {x} {y}" for x, y, z in CUBE_V]
    n = CUBE_V - 0.5
    lines += [f"vn {x} {y} {z}" for x, y, z in n]
    for f in CUBE_TRIS + 1:
        if form == "v//vn":
            lines.append("f " + " ".join(f"{i}//{i}" for i in f))
        elif form == "v/vt/vn":
            lines.append("f " + " ".join(f"{i}/{i}/{i}" for i in f))
        elif form == "mixed":
            lines.append(f"f {f[0]}/{f[0]}/{f[0]} {f[1]}//{f[1]} {f[2]}/{f[2]}/{f[2]}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("form", ["v//vn", "v/vt/vn", "mixed"])
def test_obj_vn_kept(tmp_path, form):
    m, w = load_mesh(write(tmp_path, "n.obj", cube_obj_with_normals(form)))
    assert w == []
    assert m.vertex_normals_file is not None
    expect = (CUBE_V - 0.5) / np.linalg.norm(CUBE_V - 0.5, axis=1, keepdims=True)
    np.testing.assert_allclose(m.vertex_normals_file, expect)


def test_obj_vn_follow_merge_and_drop(tmp_path):
    # an extra unreferenced vertex first: vertex i+1 carries normal i
    lines = ["v 7 7 7"] + [ln for ln in cube_obj_with_normals().splitlines() if not ln.startswith("f ")]
    for f in CUBE_TRIS + 2:
        lines.append("f " + " ".join(f"{i}//{i - 1}" for i in f))
    m, w = load_mesh(write(tmp_path, "n2.obj", "\n".join(lines)))
    assert m.n_vertices == 8 and any("dropped 1 unreferenced vertex" in x for x in w)
    expect = (CUBE_V - 0.5) / np.linalg.norm(CUBE_V - 0.5, axis=1, keepdims=True)
    np.testing.assert_allclose(m.vertex_normals_file, expect)


def test_obj_vn_per_face_ignored(tmp_path):
    # flat shading: the same vertex carries a different normal in different faces
    lines = [f"v {x} {y} {z}" for x, y, z in TETRA_V]
    lines += ["vn 0 0 -1", "vn 0 -1 0", "vn 1 1 1", "vn -1 0 0"]
    for k, f in enumerate(TETRA_F + 1):
        lines.append("f " + " ".join(f"{i}//{k + 1}" for i in f))
    m, w = load_mesh(write(tmp_path, "flat.obj", "\n".join(lines)))
    assert m.vertex_normals_file is None
    assert any("ignoring the normals" in x and "different normals" in x for x in w)


def test_obj_vn_partially_referenced_ignored(tmp_path):
    text = obj_text(TETRA_V, []) + "vn 0 0 1\nf 1//1 3//1 2//1\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"
    m, w = load_mesh(write(tmp_path, "part.obj", text))
    assert m.vertex_normals_file is None and m.n_faces == 4
    assert any("only some face corners" in x for x in w)


def test_obj_implicit_vn(tmp_path):
    text = "".join(f"v {x} {y} {z}\nvn {x - 0.5} {y - 0.5} {z - 0.5}\n" for x, y, z in CUBE_V)
    text += "".join("f " + " ".join(str(i) for i in f) + "\n" for f in CUBE_TRIS + 1)
    m, w = load_mesh(write(tmp_path, "impl.obj", text))
    assert m.vertex_normals_file is not None and w == []


def test_obj_bom_cr_tabs_negative_and_comments(tmp_path):
    body = [
        "# exported by something",
        "o\tthing",
        "v\t0 0 0",
        "v  1\t0   0",
        "v 0 1 0   # trailing comment",
        "v 0 0 1",
        "vt 0 0",
        "s off",
        "usemtl x",
        "f\t-4 -2 -3",
        "f -4/1 -3/1 -1/1",
        "f 2 3 \\",
        "  4",
        "f 1 4 3",
    ]
    for eol in ("\r", "\r\n", "\n"):
        data = b"\xef\xbb\xbf" + eol.join(body).encode()
        m, w = load_mesh(write(tmp_path, "awkward.obj", data))
        assert m.n_vertices == 4 and m.n_faces == 4, eol
        np.testing.assert_array_equal(m.vertices, TETRA_V)
        np.testing.assert_array_equal(m.faces, TETRA_F)
        assert w == []


def test_obj_forward_reference(tmp_path):
    # faces may reference vertices defined later in the file
    text = "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in TETRA_V)
    m, w = load_mesh(write(tmp_path, "fwd.obj", text))
    assert m.n_faces == 4 and m.is_closed and w == []


def test_obj_lines_and_points_ignored(tmp_path):
    text = obj_text(TETRA_V, TETRA_F) + "l 1 2\np 3\n"
    m, w = load_mesh(write(tmp_path, "l.obj", text))
    assert m.n_faces == 4 and w == []


# ---------------------------------------------------------------------- OFF
def test_off_polygons_with_more_than_4_vertices(tmp_path):
    # a pentagonal prism: two pentagons and five quads
    ang = np.linspace(0, 2 * np.pi, 5, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    V = np.vstack([np.c_[ring, np.zeros(5)], np.c_[ring, np.ones(5)]])
    faces = [[4, 3, 2, 1, 0], [5, 6, 7, 8, 9]] + [[i, (i + 1) % 5, (i + 1) % 5 + 5, i + 5] for i in range(5)]
    lines = ["OFF", "# a comment", f"{len(V)} {len(faces)} 0", ""]
    lines += [f"{x} {y} {z}" for x, y, z in V]
    lines += [f"{len(f)} " + " ".join(map(str, f)) + " 255 0 0" for f in faces]
    m, w = load_mesh(write(tmp_path, "prism.off", "\n".join(lines)))
    assert m.n_faces == 2 * 3 + 5 * 2 and m.n_vertices == 10 and m.is_closed
    assert any("triangulated 5 quads and 2 polygons with more than 4 sides into 16 triangles" in x for x in w)
    area = 2.5 * np.sin(2 * np.pi / 5)
    assert signed_volume(m) == pytest.approx(area)
    assert_clean(m)


def test_off_variants(tmp_path):
    # counts on the header line, COFF colours, CR line ends
    lines = ["COFF 4 4 6"] + [f"{x} {y} {z} 1 0 0 1" for x, y, z in TETRA_V]
    lines += ["3 " + " ".join(map(str, f)) for f in TETRA_F]
    m, w = load_mesh(write(tmp_path, "c.off", "\r".join(lines)))
    assert m.n_faces == 4 and w == [] and m.vertex_normals_file is None
    # NOFF: per-vertex normals
    lines = ["NOFF", "4 4 0"] + [f"{x} {y} {z} {x - 0.3} {y - 0.3} {z - 0.3}" for x, y, z in TETRA_V]
    lines += ["3 " + " ".join(map(str, f)) for f in TETRA_F]
    m, w = load_mesh(write(tmp_path, "n.off", "\n".join(lines)))
    assert m.vertex_normals_file is not None
    np.testing.assert_allclose(np.linalg.norm(m.vertex_normals_file, axis=1), 1.0)


# ---------------------------------------------------------------------- round trips via trimesh export
@pytest.mark.parametrize("ftype", ["ply", "stl", "off", "glb", "obj"])
def test_round_trip_trimesh_export(tmp_path, ftype):
    s = icosphere(2)
    s.vertex_normals  # noqa: B018 - cache them so that exporters that can, write them
    p = tmp_path / f"sphere.{ftype}"
    data = s.export(file_type=ftype)
    p.write_bytes(data.encode() if isinstance(data, str) else data)
    m, w = load_mesh(p)
    assert m.n_vertices == len(s.vertices) and m.n_faces == len(s.faces)
    assert m.is_closed and signed_volume(m) == pytest.approx(s.volume, rel=1e-5)
    if ftype == "stl":
        assert len(w) == 1 and "merged" in w[0]  # STL stores every triangle's own corners
    else:
        assert w == []
        np.testing.assert_allclose(m.vertices, s.vertices, atol=1e-6)
    if ftype in ("ply", "glb"):
        assert m.vertex_normals_file is not None
        np.testing.assert_allclose(m.vertex_normals_file, s.vertex_normals, atol=1e-5)
    assert_clean(m)


def test_ply_quads_and_normals(tmp_path):
    lines = [
        "ply",
        "format ascii 1.0",
        "element vertex 8",
        "property double x",
        "property double y",
        "property double z",
        "property float nx",
        "property float ny",
        "property float nz",
        "element face 6",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    lines += [f"{x} {y} {z} {x - 0.5} {y - 0.5} {z - 0.5}" for x, y, z in CUBE_V]
    lines += ["4 " + " ".join(map(str, f)) for f in CUBE_QUADS]
    m, w = load_mesh(write(tmp_path, "cube.ply", "\n".join(lines) + "\n"))
    assert m.n_faces == 12 and signed_volume(m) == pytest.approx(1.0)
    assert any("triangulated 6 quads" in x for x in w)
    assert m.vertex_normals_file is not None
    assert_clean(m)


def test_ply_binary_float64_large_scale(tmp_path):
    s = icosphere(2)
    t = trimesh.Trimesh(s.vertices * 1e12, s.faces, process=False)
    p = tmp_path / "big.ply"
    p.write_bytes(t.export(file_type="ply", encoding="binary"))
    m, w = load_mesh(p)
    assert m.n_vertices == len(s.vertices) and m.n_faces == len(s.faces) and w == []


def test_glb_scene_flattened(tmp_path):
    a = trimesh.creation.box()
    b = trimesh.creation.box()
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a", transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    scene.add_geometry(b, node_name="b", transform=trimesh.transformations.scale_matrix(2.0))
    p = tmp_path / "scene.glb"
    p.write_bytes(scene.export(file_type="glb"))
    m, w = load_mesh(p)
    assert m.n_faces == 24 and m.n_vertices == 16
    assert any("flattened 2 meshes" in x for x in w)
    assert any("2 connected components" in x for x in w)
    assert signed_volume(m) == pytest.approx(1.0 + 8.0)
    assert m.vertices[:, 0].max() == pytest.approx(3.5)


def test_glb_mirror_transform_keeps_outward(tmp_path):
    scene = trimesh.Scene()
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    scene.add_geometry(trimesh.creation.box(), node_name="a", transform=mirror)
    p = tmp_path / "mirror.glb"
    p.write_bytes(scene.export(file_type="glb"))
    m, w = load_mesh(p)
    assert signed_volume(m) == pytest.approx(1.0)
    assert not any("reversed" in x for x in w)


# ---------------------------------------------------------------------- repair_mesh input forms
def test_repair_mesh_input_forms():
    for polys in (TETRA_F, TETRA_F.tolist(), [tuple(f) for f in TETRA_F], TETRA_F.astype(float)):
        m, w = repair_mesh(TETRA_V.tolist(), polys, name="t")
        assert w == [] and m.name == "t"
        np.testing.assert_array_equal(m.faces, TETRA_F)
    e = err(lambda: repair_mesh(TETRA_V, TETRA_F + 0.5))
    assert "integers" in e.message


def test_repair_mesh_normals_carried_and_averaged():
    V = CUBE_V[CUBE_TRIS.reshape(-1)]
    N = V - 0.5
    m, w = repair_mesh(V, np.arange(36).reshape(12, 3), vertex_normals=N)
    assert m.n_vertices == 8
    expect = (m.vertices - 0.5) / np.linalg.norm(m.vertices - 0.5, axis=1, keepdims=True)
    np.testing.assert_allclose(m.vertex_normals_file, expect)


def test_repair_is_vectorised_on_a_big_soup():
    s = icosphere(5)  # 20k faces
    V = s.vertices[s.faces.reshape(-1)]
    F = np.arange(len(V)).reshape(-1, 3)
    F[::3] = F[::3, ::-1]
    m, w = repair_mesh(V, F)  # timing: benchmarks/bench.py, not a timed assertion
    assert m.n_vertices == len(s.vertices) and m.is_closed and signed_volume(m) > 0


# ---------------------------------------------------------------------- the bunny
def test_bunny_loads_clean():
    m, w = load_mesh(BUNNY)
    assert m.name == "bunny.obj"
    assert m.n_vertices == 28088 and m.n_faces == 56172
    assert w == []  # this bunny is clean: one closed, outward, manifold component
    assert m.is_closed and signed_volume(m) > 0
    assert m.vertex_normals_file is not None
    from scipy.sparse.csgraph import connected_components

    n_comp, _ = connected_components(m.vertex_adjacency, directed=False)
    assert n_comp == 1
    # the file normals point outward, like the winding
    fn = m.vertex_normals_file
    est = m.vertex_face_matrix @ m.face_cross
    assert (np.einsum("ij,ij->i", fn, est) > 0).mean() > 0.95


def test_repair_mesh_tuple_of_two_faces():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    m, w = repair_mesh(V, (np.array([0, 1, 2]), np.array([0, 2, 3])))
    assert m.n_faces == 2 and w == []


def test_obj_short_vn_line_ignores_normals(tmp_path):
    text = cube_obj_with_normals().replace("vn -0.5 -0.5 -0.5", "vn -0.5 -0.5")
    m, w = load_mesh(write(tmp_path, "vn.obj", text))
    assert m.vertex_normals_file is None and m.n_faces == 12
    assert any("ignoring the normals" in x and "'vn' has 2 number(s)" in x for x in w)


def test_gltf_with_external_buffer(tmp_path):
    s = icosphere(1)
    files = s.export(file_type="gltf")
    for fname, data in files.items():
        (tmp_path / fname).write_bytes(data if isinstance(data, bytes) else data.encode())
    gltf = next(tmp_path / k for k in files if k.endswith(".gltf"))
    m, w = load_mesh(gltf)
    assert m.n_faces == len(s.faces) and m.is_closed and signed_volume(m) > 0


def test_polygon_with_repeated_corner():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    m, w = repair_mesh(V, [[0, 1, 1, 2, 3]])
    assert m.face_areas.sum() == pytest.approx(1.0)
    assert any("degenerate" in x for x in w)


# ---------------------------------------------------------------------- writers
def test_write_obj_round_trips_bit_for_bit(tmp_path):
    from congviz.core.io import write_obj
    from congviz.core.surfaces import irregular_torus_mesh

    m = irregular_torus_mesh(500, seed=5)
    n = m.area_weighted_normals
    p = write_obj(tmp_path / "t.obj", m.vertices, m.faces, n, comment="two\nlines")
    back, w = load_mesh(p)
    assert w == []
    np.testing.assert_array_equal(back.vertices, m.vertices)
    np.testing.assert_array_equal(back.faces, m.faces)
    np.testing.assert_allclose(back.vertex_normals_file, n, rtol=0, atol=1e-15)
    assert p.read_text().startswith("# two\n# lines\nv ")
    plain, _ = load_mesh(write_obj(tmp_path / "p.obj", m.vertices, m.faces))
    assert plain.vertex_normals_file is None and np.array_equal(plain.faces, m.faces)
    from congviz.core.atomic import OutputError

    with pytest.raises(OutputError, match="nope"):
        write_obj(tmp_path / "nope" / "x.obj", m.vertices, m.faces)


@pytest.mark.parametrize("text", [
    "# plain\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng part\ns off\nf 1 2 3\nf 1 3 4\n",
    "v 0 0 0\nvn 0 0 1\nv 1 0 0\nvn 0 0 1\nv 0 1 0\nvn 0 0 1\nf 1//1 2//2 3//3\n",
    "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n",
    "v 0 0 0\nv 1 0\nv 0 1 0 0\nv 0 0 1\nf 1 2 3\n",     # the counts add up, the rows do not: the loop
    "v 0 0 0\nv 1  0 0\nv 0 1 0\nf 1 2 3\n",             # a double space: the loop
    "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n",      # CRLF: the loop
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",           # negative indices: the loop
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3 4\n",   # a quad: the loop
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nfoo bar\nf 1 2 3\n",     # an unknown keyword: the loop
    "v 0 0 0\nv 1 0 0\nv \nf 1 2 3\n",                  # an empty vertex line last: the loop's error
    "v 0 0 0\nvt 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",     # vertex lines in two runs
])
def test_the_fast_obj_path_reads_what_the_line_loop_reads(text):
    """Plain files take the tabulated path; anything else falls back to the line loop, and either
    way the mesh (or the error) is the loop's."""
    from congviz.core.io import readers

    def outcome(disable_fast):
        orig = readers._obj_tables_fast
        if disable_fast:
            readers._obj_tables_fast = lambda _text: None
        try:
            return readers._parse_obj(text, "m.obj")
        except MeshError as exc:
            return str(exc)
        finally:
            readers._obj_tables_fast = orig

    fast, loop = outcome(False), outcome(True)
    if isinstance(loop, str):
        assert fast == loop
    else:
        def same(a, b):
            if isinstance(a, tuple | list) and not isinstance(a, str):
                assert len(a) == len(b)
                for x, y in zip(a, b, strict=True):
                    same(x, y)
            elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                np.testing.assert_array_equal(a, b)
            else:
                assert a == b

        same(fast, loop)


def test_plain_obj_files_take_the_tabulated_path():
    from congviz.core.io import readers

    assert readers._obj_tables_fast("# c\nv 0 0 0\nv 1 0 0\nv 0 1 0\ng a\nf 1 2 3\n") is not None
    assert readers._obj_tables_fast("v 0 0 0\nv 1 0\nv 0 1 0 0\nf 1 2 3\n") is None
    assert readers._obj_tables_fast(Path(__file__).parents[2].joinpath("assets", "torus.obj").read_text()) is not None


def test_unique_rows_fast_answer_matches_the_sort():
    """The hash test that skips the lexsort ('all rows distinct') agrees with comparing the rows."""
    from congviz.core.io import repair as rp

    rng = np.random.default_rng(3)
    for A in (rng.normal(size=(500, 3)), rng.integers(0, 40, size=(800, 3)), np.zeros((5, 3)),
              np.r_[rng.normal(size=(300, 3)), rng.normal(size=(1, 3))]):
        distinct = len(np.unique(A, axis=0)) == len(A)
        assert rp._all_rows_distinct(A) == distinct  # (no hash collision among these few rows)
        group, first = rp._unique_rows(A)
        _, ref_first, ref_inv = np.unique(A, axis=0, return_index=True, return_inverse=True)
        assert len(first) == len(ref_first) and np.array_equal(np.sort(ref_first), first)
        # rows of one group are equal, groups numbered by first occurrence
        assert np.array_equal(A[first][group], A)
        assert np.array_equal(group[first], np.arange(len(first)))
    dup = rng.normal(size=(100, 3))
    assert not rp._all_rows_distinct(np.r_[dup, dup[:1]])


@pytest.mark.parametrize("text", [
    "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n",
    "OFF\n\n4 4 6\n0 0 0\n1 0 0\n\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2",  # blank lines, no last newline
    "OFF\n4 4 0\n0 0 0 9\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n",  # an extra column: the loop
    "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 9\n",  # out of range: the loop's error
    "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n4 0 1 2 3\n",  # a quad: the loop
    "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n# the end\n",  # a comment
])
def test_the_fast_off_path_reads_what_the_line_loop_reads(text):
    from congviz.core.io import readers

    def outcome(fast):
        try:
            got = readers._off_tables_fast(text.encode()) if fast else None
            if got is not None:
                return got[0], got[1].indices, got[1].sizes
            v, polys, _, _ = readers._parse_off(text, "m.off")
            return v, polys.indices, polys.sizes
        except MeshError as exc:
            return str(exc)

    fast, loop = outcome(True), outcome(False)
    if isinstance(loop, str):
        assert fast == loop
    else:
        for a, b in zip(fast, loop, strict=True):
            np.testing.assert_array_equal(a, b)
    if text.startswith("OFF\n4 4 0\n0 0 0\n1") and text.endswith("3 0 3 2\n"):
        assert readers._off_tables_fast(text.encode()) is not None  # the plain file takes the fast path


_CUBE_OBJ = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nvn 0 0 1\nvt 0 0\ns off\n"
             "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\n"
             "f 4 1 5\nf 4 5 8\n")
_CUBE_OFF = "OFF\n8 12 0\n" + "".join(line[2:] + "\n" for line in _CUBE_OBJ.splitlines() if line.startswith("v ")) + \
    "".join("3 " + " ".join(str(int(t) - 1) for t in line.split()[1:]) + "\n"
            for line in _CUBE_OBJ.splitlines() if line.startswith("f "))
#: what a mutated field becomes: numbers in other notations, out-of-range and negative indices, corner forms
_FIELDS = ["1e3", "-0", "+1", ".5", "1.", "nan", "inf", "1e400", "0x1", "1_0", "9", "-1", "0", "12", "1E-2",
           "2.5e+1", "1d0", "1/1", "1//1", "1/1/1", "-1/-1/-1", "4294967297", "x", "", "#", "vn", "f"]


def _mutated(text: str, rng) -> str:
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(lines))
        op = rng.random()
        if op < 0.6:  # one field of a line
            parts = lines[i].split(" ")
            parts[rng.randrange(len(parts))] = rng.choice(_FIELDS)
            lines[i] = " ".join(parts)
        elif op < 0.8:
            del lines[i]
        else:
            lines.insert(i, " ".join(rng.choice(_FIELDS) for _ in range(rng.randint(1, 4))))
    return "\n".join(lines) + rng.choice(["\n", "", " \n"])


@pytest.mark.parametrize("ext", ["obj", "off"])
def test_the_fast_tables_read_mutated_files_as_the_line_loop_does(ext, tmp_path, monkeypatch):
    """300 small files with a field, a line or a new line of other tokens changed: where the byte-level
    tables of OBJ or OFF accept a file, the loader gives exactly what the line-by-line parser gives
    (vertices, faces, file normals, warnings); where either refuses, both refuse with a MeshError."""
    import random

    from congviz.core.io import readers

    rng = random.Random(ext)
    name = "_obj_tables_fast" if ext == "obj" else "_off_tables_fast"
    fast_taken = 0
    for k in range(300):
        p = tmp_path / f"m{k}.{ext}"
        p.write_text(_mutated(_CUBE_OBJ if ext == "obj" else _CUBE_OFF, rng))
        outcomes = []
        for disable in (False, True):
            with monkeypatch.context() as m:
                if disable:
                    m.setattr(readers, name, lambda *_a, **_k: None)
                try:
                    mesh, warnings = load_mesh(p)
                    outcomes.append((mesh.vertices, mesh.faces, mesh.vertex_normals_file, warnings))
                except MeshError:
                    outcomes.append(None)
        fast, loop = outcomes
        fast_taken += getattr(readers, name)(p.read_bytes()) is not None
        assert (fast is None) == (loop is None), p.read_text()
        if fast is not None:
            for a, b in zip(fast[:3], loop[:3], strict=True):
                assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True), p.read_text()
            assert fast[3] == loop[3]
    assert fast_taken >= 10  # the mutations reach the fast path, not only the loop
