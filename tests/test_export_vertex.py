"""The curvatures at the vertices in files other tools read (``.vtp`` point data, ``.ply`` vertex
properties, the per-vertex ``.csv``) and on the command line (``--at vertices``)."""

import json
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
import trimesh

from congviz import analyze
from congviz.cli import main
from congviz.core.export import VERTEX_CSV_COLUMNS, read_csv, write_result
from congviz.scene.export import POINT_ARRAYS

ROOT = Path(__file__).resolve().parents[1]
ELLIPSOID = str(ROOT / "assets" / "ellipsoid.obj")
SADDLE = str(ROOT / "assets" / "saddle.obj")


@pytest.fixture(scope="module")
def result():
    return analyze(SADDLE)


def test_to_pyvista_and_vtp_carry_the_vertex_curvatures_as_point_data(result, tmp_path):
    poly = result.to_pyvista()
    for name in POINT_ARRAYS:
        np.testing.assert_array_equal(poly.point_data[name], getattr(result.vertex, name))
    np.testing.assert_array_equal(poly.cell_data["H"], result.H)  # the face values keep their name
    write_result(result, tmp_path / "s.vtp")
    back = pv.read(tmp_path / "s.vtp")
    for name in POINT_ARRAYS:
        np.testing.assert_array_equal(back.point_data[name], getattr(result.vertex, name))
    np.testing.assert_array_equal(back.point_data["normals"], result.normals)


def test_ply_has_vertex_curvature_properties_that_trimesh_reads(result, tmp_path):
    path = write_result(result, tmp_path / "s.ply")
    m = trimesh.load(path, process=False)
    raw = m.metadata["_ply_raw"]
    v = raw["vertex"]["data"]
    assert v.dtype.names == ("x", "y", "z", "nx", "ny", "nz", "H", "K", "k1", "k2")
    for q in ("H", "K", "k1", "k2"):
        np.testing.assert_array_equal(v[q], getattr(result.vertex, q))
    np.testing.assert_array_equal(np.column_stack([v["nx"], v["ny"], v["nz"]]), result.normals)
    np.testing.assert_array_equal(m.faces, result.mesh.faces)
    np.testing.assert_array_equal(raw["face"]["data"]["K"], result.K)


def test_vertex_csv_has_one_row_per_vertex_and_round_trips(result, tmp_path):
    path = write_result(result, tmp_path / "s.csv", at="vertices")
    assert tuple(path.read_text().splitlines()[0].split(",")) == VERTEX_CSV_COLUMNS
    d = read_csv(path)
    np.testing.assert_array_equal(d["vertex"], np.arange(result.mesh.n_vertices))
    np.testing.assert_array_equal(np.column_stack([d["x"], d["y"], d["z"]]), result.mesh.vertices)
    for q in ("H", "K", "k1", "k2", "gauss_defect"):
        np.testing.assert_array_equal(d[q], getattr(result.vertex, q))
    np.testing.assert_array_equal(np.column_stack([d["dir1_x"], d["dir1_y"], d["dir1_z"]]), result.vertex.dir1)


def test_write_result_rejects_an_unknown_at(result, tmp_path):
    from congviz.core.analysis import AnalysisError

    with pytest.raises(AnalysisError, match="at must be one of faces, vertices"):
        write_result(result, tmp_path / "s.csv", at="edges")
    assert not list(tmp_path.iterdir())


def test_analyze_at_vertices_writes_the_vertex_csv_and_reports_vertex_ranges(tmp_path, capsys):
    out = tmp_path / "e.csv"
    assert main(["analyze", ELLIPSOID, "--at", "vertices", "--out", str(out), "--json", "--quiet"]) == 0
    s = json.loads(capsys.readouterr().out)
    ref = analyze(ELLIPSOID)
    assert s["at"] == "vertices" and s["vertex"]["rings"] == 1 and s["vertex"]["undefined"] == 0
    assert s["vertex"]["H"]["max"] == pytest.approx(float(np.nanmax(ref.vertex.H)), rel=1e-12)
    np.testing.assert_allclose(read_csv(out)["K"], ref.vertex.K, rtol=1e-12)
    assert main(["analyze", ELLIPSOID, "--at", "vertices"]) == 0
    text = capsys.readouterr().out
    assert "H at vertices (stars): min" in text and "K at vertices (stars)" in text


def test_render_at_vertices_and_its_errors(tmp_path, capsys):
    out = tmp_path / "v.png"
    assert main(["render", SADDLE, "--show", "K", "--at", "vertices", "--size", "200x150", "--out", str(out)]) == 0
    assert "K at vertices" in capsys.readouterr().out and out.stat().st_size > 0
    assert main(["render", SADDLE, "--show", "beta", "--at", "vertices", "--out", str(tmp_path / "b.png")]) == 2
    err = capsys.readouterr().err
    assert "beta has no vertex values" in err and "Traceback" not in err
    assert not (tmp_path / "b.png").exists()


def test_the_cli_vertex_choices_are_the_scenes():
    from congviz.cli.render import VERTEX_SHOW
    from congviz.core.export import AT_CHOICES, FACE_SCALARS
    from congviz.scene import mesh as scene_mesh

    assert scene_mesh.AT_CHOICES == AT_CHOICES
    assert VERTEX_SHOW == tuple(q for q in scene_mesh.VERTEX_QUANTITIES if q in FACE_SCALARS)


def test_analysis_save_ply_carries_the_vertex_curvatures_too(tmp_path):
    """The app's Save results (``Analysis.save(".ply")``) writes what ``write_result`` writes."""
    r = analyze(ROOT / "assets" / "icosphere.obj")
    path = r.save(tmp_path / "r.ply")
    data = trimesh.load(path, process=False).metadata["_ply_raw"]["vertex"]["data"]
    for q in ("H", "K", "k1", "k2"):
        assert np.allclose(data[q], getattr(r.vertex, q), equal_nan=True)
