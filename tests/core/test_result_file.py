"""Damaged result files (``.npz``): one line each, bounded memory (:mod:`congviz.core.result_file`)."""

from __future__ import annotations

import io
import json
import tracemalloc
import zipfile

import numpy as np
import pytest
import trimesh

from congviz import analyze
from congviz.core.analysis import Analysis, AnalysisError
from congviz.core.mesh import TriMesh


@pytest.fixture(scope="module")
def arrays():
    m = trimesh.creation.icosphere(1)
    return analyze(TriMesh(m.vertices, m.faces), max_iterations=2).to_arrays()


def save(path, arrays, **changes):
    d = dict(arrays)
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    np.savez_compressed(path, **d)
    return path


def assert_one_line(path, fragment):
    with pytest.raises(AnalysisError) as exc:
        Analysis.load(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg
    assert fragment in msg, msg


def test_a_good_file_loads(tmp_path, arrays):
    r = Analysis.load(save(tmp_path / "ok.npz", arrays))
    np.testing.assert_array_equal(r.H, arrays["H"])


def test_a_truncated_copy(tmp_path, arrays):
    good = save(tmp_path / "ok.npz", arrays).read_bytes()
    for n in (len(good) // 2, len(good) - 30, 100):
        p = tmp_path / f"cut{n}.npz"
        p.write_bytes(good[:n])
        assert_one_line(p, "truncated or damaged result file")


def test_not_an_archive(tmp_path):
    p = tmp_path / "text.npz"
    p.write_text("hello")
    assert_one_line(p, "not an .npz archive")


@pytest.mark.parametrize("key, value, fragment", [
    ("settings_json", np.array("{not json"), "settings_json is not valid JSON"),
    ("settings_json", np.array(json.dumps({"normality": 7})), "bad settings_json"),
    ("summary_json", np.array("[1, 2]"), "summary_json must be a JSON object, got list"),
    ("summary_json", np.array(json.dumps({"iterations": "many"})), "'iterations' is str"),
    ("summary_json", np.array("[" * 100000 + "]" * 100000), "summary_json is not valid JSON"),
    ("history", np.zeros(4), "array 'history' has shape (4,), expected k×2"),
    ("H", np.zeros(3), "array 'H' has shape (3,), expected F"),
    ("faces", None, "missing faces"),
    ("vertices", np.zeros((42, 3), dtype=np.int64), "array 'vertices' has dtype int64, expected floats"),
])
def test_damaged_members(tmp_path, arrays, key, value, fragment):
    assert_one_line(save(tmp_path / "bad.npz", arrays, **{key: value}), fragment)


def test_face_indices_out_of_range_and_negative(tmp_path, arrays):
    f = np.array(arrays["faces"])
    f[3, 1] = len(arrays["vertices"]) + 5
    assert_one_line(save(tmp_path / "big.npz", arrays, faces=f), "face index 47 out of range")
    f = np.array(arrays["faces"])
    f[0, 0] = -1
    assert_one_line(save(tmp_path / "neg.npz", arrays, faces=f), "face index -1 out of range")


def _with_member(path, arrays, key, raw: bytes):
    buf = io.BytesIO()
    np.savez(buf, **{k: v for k, v in arrays.items() if k != key})
    with zipfile.ZipFile(buf, "a") as zf:
        zf.writestr(key + ".npy", raw)
    path.write_bytes(buf.getvalue())
    return path


def test_a_header_claiming_1e12_rows_allocates_nothing(tmp_path, arrays):
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False,
                                               "shape": (10 ** 12,)})
    p = _with_member(tmp_path / "claim.npz", arrays, "H", hdr.getvalue() + b"\0" * 64)
    tracemalloc.start()
    try:
        assert_one_line(p, "its header announces shape (1000000000000,)")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20


def test_a_zip_bomb_is_refused_before_it_expands(tmp_path):
    V, F = 2_000_000, 4_000_000
    shapes = {"vertices": (V, 3), "normals": (V, 3), "normals_initial": (V, 3), "faces": (F, 3),
              "H": (F,), "K": (F,), "k1": (F,), "k2": (F,), "beta": (F,), "residual": (F,),
              "dir1": (F, 3), "dir2": (F, 3)}
    p = tmp_path / "bomb.npz"
    chunk = b"\0" * (1 << 22)
    with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, shape in shapes.items():
            dt = np.dtype("<i8" if key == "faces" else "<f8")
            hdr = io.BytesIO()
            np.lib.format.write_array_header_1_0(hdr, {"descr": dt.str, "fortran_order": False, "shape": shape})
            n = int(np.prod(shape)) * dt.itemsize
            with zf.open(key + ".npy", "w", force_zip64=True) as fh:
                fh.write(hdr.getvalue())
                for i in range(0, n, len(chunk)):
                    fh.write(chunk[: min(len(chunk), n - i)])
    assert p.stat().st_size < 3 << 20
    tracemalloc.start()
    try:
        assert_one_line(p, "more than 200× expansion")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20
