"""``congviz minimal`` and ``congviz analyze --minimal``: the H = 0 congruence search on the command line."""

import json

import numpy as np
import pytest
import pyvista as pv

from congviz.cli import main
from congviz.core.export import MINIMAL_CSV_COLUMNS, read_csv
from congviz.core.io.writers import write_obj
from congviz.core.minimal import minimal_sample


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    d = tmp_path_factory.mktemp("minimal")
    out = {}
    for name in ("catenoid", "helicoid"):
        s = minimal_sample(name, 10)
        out[name] = write_obj(d / f"{name}.obj", s.mesh.vertices, s.mesh.faces, s.normals)
    return out


def test_minimal_json_reports_found_on_the_catenoid_and_not_on_the_helicoid(samples, capsys):
    assert main(["minimal", str(samples["catenoid"]), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["found"] and s["normals"] == "file" and s["h_H_max"] <= 1e-6 < s["h_H_max_initial"]
    assert main(["minimal", str(samples["helicoid"]), "--json", "--path"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert not s["found"] and s["normal_turn_max"] > 20 and len(s["path"]) == 4
    assert [p["mu"] for p in s["path"]] == [1e-2, 1e-4, 1e-6, 1e-8]


def test_minimal_text_report_and_outputs(samples, tmp_path, capsys):
    csv, vtp, npz = tmp_path / "h.csv", tmp_path / "h.vtp", tmp_path / "h.npz"
    for out in (csv, vtp, npz):
        assert main(["minimal", str(samples["helicoid"]), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "H = 0 normal congruence: not found" in text and "failing faces" in text and "normal turn" in text
    d = read_csv(csv)
    assert tuple(d) == MINIMAL_CSV_COLUMNS and len(d["face"]) == 2 * 20 * 5  # helicoid: 2n × n/2 cells
    poly = pv.read(vtp)
    assert {"H", "h_H", "relative_residual", "failing"} <= set(poly.cell_data.keys())
    np.testing.assert_allclose(poly.cell_data["h_H"], d["h_H"], rtol=1e-12)
    with np.load(npz) as z:
        assert json.loads(str(z["summary_json"]))["found"] is False
        assert z["normals"].shape == z["normals_initial"].shape


def test_analyze_minimal_runs_the_same_search(samples, capsys):
    assert main(["analyze", "--minimal", str(samples["catenoid"])]) == 0
    assert "H = 0 normal congruence: found" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--mu", "-1"], "--mu must be a finite number >= 0"),
    (["--out", "x.txt"], "unknown output format"),
])
def test_minimal_bad_requests_are_one_line_errors(samples, capsys, args, message, tmp_path):
    extra = [a if a != "x.txt" else str(tmp_path / "x.txt") for a in args]
    assert main(["minimal", str(samples["catenoid"]), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_minimal_on_a_missing_file(tmp_path, capsys):
    assert main(["minimal", str(tmp_path / "nope.obj")]) == 2
    err = capsys.readouterr().err
    assert "nope.obj" in err and "Traceback" not in err
