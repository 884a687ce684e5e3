"""Files other tools read: ``analyze --out .vtp/.csv``, ``Analysis.to_pyvista`` and round trips."""

from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from congviz import analyze
from congviz.cli import main
from congviz.core.export import CSV_COLUMNS, read_csv, write_result
from congviz.scene.export import CELL_ARRAYS

ROOT = Path(__file__).resolve().parents[2]
TORUS = str(ROOT / "assets" / "torus.obj")

ELLIPSOID = str(ROOT / "assets" / "ellipsoid.obj")


@pytest.fixture(scope="module")
def result():
    return analyze(ELLIPSOID, normality=2)


def test_to_pyvista_has_the_face_quantities_and_point_normals(result):
    poly = result.to_pyvista()
    assert isinstance(poly, pv.PolyData)
    assert poly.n_cells == result.mesh.n_faces and poly.n_points == result.mesh.n_vertices
    assert set(CELL_ARRAYS) <= set(poly.cell_data.keys())
    for q in ("H", "K", "k1", "k2", "beta", "residual"):
        np.testing.assert_array_equal(poly.cell_data[q], getattr(result, q))
    assert poly.cell_data["dir1"].shape == (result.mesh.n_faces, 3)
    np.testing.assert_array_equal(poly.cell_data["dir2"], result.dir2)
    # the optimised congruence e_i are the active point normals
    np.testing.assert_array_equal(poly.point_normals, result.normals)
    np.testing.assert_array_equal(poly.faces.reshape(-1, 4)[:, 1:], result.mesh.faces)
    # pyvista's own curvature filter runs on it (the point of handing over a PolyData), and on an
    # ellipsoid its mean curvature correlates with ours (opposite sign convention: VTK's H = +1/R)
    theirs = poly.cell_data_to_point_data().curvature("mean")
    ours = poly.cell_data_to_point_data().point_data["H"]
    assert np.corrcoef(theirs, ours)[0, 1] < -0.8


def test_vtp_round_trip_through_pyvista_read(result, tmp_path):
    path = tmp_path / "e.vtp"
    write_result(result, path)
    back = pv.read(path)
    assert back.n_cells == result.mesh.n_faces
    for name in CELL_ARRAYS:
        np.testing.assert_array_equal(back.cell_data[name], getattr(result, name))  # binary: bit-exact
    np.testing.assert_array_equal(back.point_data["normals"], result.normals)
    assert back.point_data.active_normals_name == "normals"
    np.testing.assert_array_equal(back.points, result.mesh.vertices)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_csv_has_one_row_per_face_and_round_trips(result, tmp_path):
    path = tmp_path / "e.csv"
    write_result(result, path)
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header) == CSV_COLUMNS
    d = read_csv(path)
    np.testing.assert_array_equal(d["face"], np.arange(result.mesh.n_faces))
    np.testing.assert_array_equal(np.column_stack([d["bx"], d["by"], d["bz"]]), result.mesh.face_barycenters)
    for q in ("H", "K", "k1", "k2", "beta", "residual"):
        np.testing.assert_array_equal(d[q], getattr(result, q))  # %.17g round-trips doubles
    pd = pytest.importorskip("pandas")  # the usual reader of such a table
    df = pd.read_csv(path)
    assert len(df) == result.mesh.n_faces and list(df.columns) == list(CSV_COLUMNS)


def test_analyze_out_vtp_and_csv_from_the_cli(tmp_path, capsys):
    for suffix in (".vtp", ".csv"):
        out = tmp_path / f"t{suffix}"
        assert main(["analyze", TORUS, "--out", str(out), "--quiet"]) == 0
        assert capsys.readouterr().out == ""  # --quiet: no report
        assert out.stat().st_size > 0
    ref = analyze(TORUS)
    np.testing.assert_allclose(pv.read(tmp_path / "t.vtp").cell_data["K"], ref.K, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(read_csv(tmp_path / "t.csv")["H"], ref.H, rtol=1e-12, atol=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.vtp"]


def test_analyze_out_rejects_unknown_formats(tmp_path, capsys):
    assert main(["analyze", TORUS, "--out", str(tmp_path / "t.xlsx")]) == 2
    err = capsys.readouterr().err
    assert "t.xlsx" in err and ".vtp" in err and ".csv" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_failed_write_leaves_the_old_file_and_no_temporary(result, tmp_path, monkeypatch):
    from congviz.core import export
    from congviz.core.atomic import OutputError

    path = tmp_path / "e.csv"
    path.write_text("old")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(export.np, "savetxt", boom)
    with pytest.raises(OutputError, match="e.csv"):
        write_result(result, path)
    assert path.read_text() == "old"
    assert list(tmp_path.iterdir()) == [path]
