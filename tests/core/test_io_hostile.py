"""Hostile mesh files: judged by their header and size before they are read (bounded memory),
one-line messages for what the header says, triangle strips read."""

from __future__ import annotations

import struct
import tracemalloc

import numpy as np
import pytest
import trimesh

from congviz.core.io import MeshError, load_mesh
from congviz.core.io.readers import strips_to_triangles

BIG = 64 << 20  # a sparse file: costs no disk, and reading it would cost 64 MB


def sparse(path, size, head=b""):
    with open(path, "wb") as fh:
        fh.write(head)
        fh.truncate(size)
    return path


def peak_bytes_of(fn):
    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak


@pytest.mark.parametrize("ext, fragment", [
    (".ply", "not a PLY file (starts with zero bytes)"),
    (".stl", "binary STL with 0 triangles"),
    (".obj", "contains binary data"),
    (".off", "contains binary data"),
    (".glb", "not a GLB file"),
])
def test_zeros_are_rejected_without_reading_the_file(tmp_path, ext, fragment):
    path = sparse(tmp_path / f"zeros{ext}", BIG)

    def load():
        with pytest.raises(MeshError, match=fragment.replace("(", r"\(").replace(")", r"\)")) as exc:
            load_mesh(path)
        assert "\n" not in str(exc.value) and str(path) in str(exc.value)

    assert peak_bytes_of(load) < 2 << 20


def test_a_ply_header_announcing_more_than_the_file_holds(tmp_path):
    header = (b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\n"
              b"property float y\nproperty float z\nelement face 5\nproperty list uchar int vertex_indices\n"
              b"end_header\n")
    path = sparse(tmp_path / "claims.ply", 4096, header)
    with pytest.raises(MeshError, match="announces 1000000000000 vertices"):
        load_mesh(path)
    ascii_header = header.replace(b"binary_little_endian", b"ascii")
    path = tmp_path / "claims_ascii.ply"
    path.write_bytes(ascii_header + b"0 0 0\n" * 10)
    with pytest.raises(MeshError, match="truncated or damaged PLY file"):
        load_mesh(path)


def _binary_stl(n_tri: int, n_claimed: int) -> bytes:
    m = trimesh.creation.icosphere(1)
    tris = m.vertices[m.faces][:n_tri].astype("<f4")
    recs = b"".join(struct.pack("<3f", 0, 0, 0) + t.tobytes() + b"\x00\x00" for t in tris)
    return b"binary".ljust(80, b" ") + struct.pack("<I", n_claimed) + recs


def test_binary_stl_count_and_size_disagree(tmp_path):
    good = tmp_path / "good.stl"
    good.write_bytes(_binary_stl(80, 80))
    assert load_mesh(good)[0].n_faces == 80
    short = tmp_path / "short.stl"
    short.write_bytes(_binary_stl(40, 80))
    with pytest.raises(MeshError, match=r"truncated binary STL: the header announces 80 triangles \(4084 bytes\) "
                                        r"but the file has 2084 bytes"):
        load_mesh(short)
    long = tmp_path / "long.stl"
    sparse(long, BIG, _binary_stl(80, 80))
    with pytest.raises(MeshError, match="damaged binary STL: the header announces 80 triangles"):
        load_mesh(long)
    padded = tmp_path / "padded.stl"
    padded.write_bytes(_binary_stl(80, 80) + b"\x00" * 100)  # a few trailing bytes: read, not judged
    assert load_mesh(padded)[0].n_faces == 80


def test_unknown_extension_is_rejected_before_reading(tmp_path):
    path = sparse(tmp_path / "zeros.bin", BIG)
    assert peak_bytes_of(lambda: pytest.raises(MeshError, load_mesh, path)) < 2 << 20


def test_tristrip_ply_is_read_as_triangles(tmp_path):
    """Cyberware-style scans store ``tristrips``: valid PLY, read as triangles."""
    grid = np.array([[x, y, 0.1 * x * y] for y in range(3) for x in range(4)], dtype=float)
    # two strips over a 4×3 grid of vertices, joined by -1
    strip = [0, 4, 1, 5, 2, 6, 3, 7, -1, 4, 8, 5, 9, 6, 10, 7, 11]
    text = ("ply\nformat ascii 1.0\nelement vertex 12\nproperty float x\nproperty float y\nproperty float z\n"
            "element tristrips 1\nproperty list int int vertex_indices\nend_header\n"
            + "\n".join(" ".join(map(str, v)) for v in grid) + "\n"
            + f"{len(strip)} " + " ".join(map(str, strip)) + "\n")
    path = tmp_path / "strips.ply"
    path.write_text(text)
    mesh, warnings = load_mesh(path)
    assert mesh.n_faces == 12
    assert any("read 1 triangle strip as 12 triangles" in w for w in warnings)
    # one consistent winding: every interior edge is traversed once each way
    he = mesh.half_edges
    assert len(np.unique(he, axis=0)) == len(he)
    assert not any("flipped" in w for w in warnings)


def test_strips_to_triangles_alternates_and_drops_turns():
    t = strips_to_triangles([[0, 1, 2, 3, 3, 4]])
    np.testing.assert_array_equal(t, [[0, 1, 2], [2, 1, 3]])  # (3,3,x) turns dropped
    assert strips_to_triangles([]).shape == (0, 3)


@pytest.mark.parametrize("name, line, fragment", [
    ("vertices.obj", b"v 0.5 1.5 2.5\n", "no faces (the file has"),
    ("prose.obj", b"lorem ipsum dolor\n", "not an OBJ mesh"),
    ("prose.off", b"lorem ipsum dolor\n", "not an OFF file"),
    ("prose.stl", b"solid lorem ipsum\n", "neither ASCII"),
])
def test_a_rejected_text_file_costs_its_size_once(tmp_path, name, line, fragment):
    """Judged before its lines are tabulated (Python rows of a 200 MB text cost gigabytes): a
    rejected file costs at most its size again (here 16 MB)."""
    path = tmp_path / name
    path.write_bytes(line * ((16 << 20) // len(line)))

    def load():
        with pytest.raises(MeshError, match=fragment.replace("(", r"\(")):
            load_mesh(path)

    assert peak_bytes_of(load) < 1.2 * path.stat().st_size


def test_an_off_header_announcing_more_than_the_text_holds(tmp_path):
    path = tmp_path / "claims.off"
    path.write_text("OFF\n1000000 2000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(MeshError, match="announces 1000000 vertices and 2000000 faces"):
        load_mesh(path)
