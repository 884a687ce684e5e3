"""``congviz noise``: round trip through an OBJ with normals, and one-line errors with exit status 2."""

from __future__ import annotations

import numpy as np
import pytest

from congviz.cli import main
from congviz.core.io import load_mesh
from congviz.core.surfaces import cylinder_mesh


@pytest.fixture
def cylinder_obj(tmp_path):
    m = cylinder_mesh(16, 6)
    p = tmp_path / "cyl.obj"
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in m.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in m.faces]
    p.write_text("\n".join(lines) + "\n")
    return m, p


def test_noise_round_trip(cylinder_obj, tmp_path, capsys):
    m, p = cylinder_obj
    out = tmp_path / "noisy.obj"
    assert main(["noise", str(p), "--vertex", "0.1", "--normal", "0.05", "--seed", "4", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    noisy, _ = load_mesh(out)
    assert noisy.n_faces == m.n_faces and noisy.n_vertices == m.n_vertices
    assert noisy.vertex_normals_file is not None
    assert np.allclose(np.linalg.norm(noisy.vertex_normals_file, axis=1), 1.0)
    d = noisy.vertices - m.vertices
    assert 0 < np.abs(d).max() < 0.1 * m.mean_edge_length * 8
    # same seed, same file
    out2 = tmp_path / "noisy2.obj"
    assert main(["noise", str(p), "--vertex", "0.1", "--normal", "0.05", "--seed", "4", "--out", str(out2)]) == 0
    assert out.read_text() == out2.read_text()
    # zero noise reproduces the mesh (up to printing) and writes the estimated normals
    out3 = tmp_path / "clean.obj"
    assert main(["noise", str(p), "--out", str(out3)]) == 0
    clean, _ = load_mesh(out3)
    assert np.allclose(clean.vertices, m.vertices)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["{missing}", "--out", "{out}"], "missing.obj"),
        (["{mesh}", "--out", "{tmp}/nofolder/x.obj"], "does not exist"),
        (["{mesh}", "--out", "{tmp}/x.ply"], "unknown output format"),
        (["{bad}", "--out", "{out}"], "bad.obj"),
    ],
)
def test_noise_errors_exit_2(cylinder_obj, tmp_path, capsys, args, needle):
    _, p = cylinder_obj
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")
    subst = {"mesh": str(p), "missing": str(tmp_path / "missing.obj"), "out": str(tmp_path / "o.obj"),
             "tmp": str(tmp_path), "bad": str(bad)}
    argv = ["noise"] + [a.format(**subst) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_noise_negative_sigma_is_a_usage_error(cylinder_obj, capsys, tmp_path):
    _, p = cylinder_obj
    with pytest.raises(SystemExit) as exc:
        main(["noise", str(p), "--vertex", "-1", "--out", str(tmp_path / "o.obj")])
    assert exc.value.code == 2
    assert "must be a finite number >= 0" in capsys.readouterr().err


@pytest.mark.slow
def test_analyze_move_vertices_reports_displacement(cylinder_obj, tmp_path, capsys):
    """``analyze --move-vertices``: c, n, displacement (file units and edge lengths), time; the npz
    holds the moved ``vertices`` and the input ``vertices_initial``."""
    import json

    from congviz.core.analysis import Analysis

    m, p = cylinder_obj
    noisy = tmp_path / "noisy.obj"
    assert main(["noise", str(p), "--vertex", "0.1", "--normal", "0.05", "--seed", "2", "--out", str(noisy)]) == 0
    capsys.readouterr()
    out = tmp_path / "r.npz"
    argv = ["analyze", str(noisy), "--normals", "file", "--move-vertices", "--weights", "denoise",
            "--free-boundary", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "vertices moved: max" in text and "mean edge lengths" in text
    assert main(argv[:-2] + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["move_vertices"] and d["weights"]["mesh_fairing"] == 3.0 and d["seconds"] > 0
    disp = d["displacement"]
    assert 0 < disp["rms"] <= disp["max"] and disp["max_edge"] < 1.0  # stays within an edge length
    a = Analysis.load(out)
    moved = np.linalg.norm(a.mesh.vertices - a.vertices_initial, axis=1)
    assert moved.max() == pytest.approx(disp["max"], rel=1e-9)
    noisy_mesh, _ = load_mesh(noisy)
    assert np.allclose(a.vertices_initial, noisy_mesh.vertices)
    # file units: a 10× larger mesh moves 10× as far, the same in edge lengths
    big = tmp_path / "big.obj"
    big.write_text("".join(f"v {x * 10:.17g} {y * 10:.17g} {z * 10:.17g}\n" for x, y, z in noisy_mesh.vertices)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in noisy_mesh.faces))
    assert main(["analyze", str(big), "--move-vertices", "--weights", "denoise", "--free-boundary", "--json"]) == 0
    d_big = json.loads(capsys.readouterr().out)["displacement"]
    d_area = json.loads((main(["analyze", str(noisy), "--move-vertices", "--weights", "denoise",
                               "--free-boundary", "--json"]), capsys.readouterr().out)[1])["displacement"]
    assert d_big["max"] == pytest.approx(10 * d_area["max"], rel=1e-4)
    assert d_big["max_edge"] == pytest.approx(d_area["max_edge"], rel=1e-4)
    # fixed vertices: no displacement entry; a bad weight is a one-line error, exit 2
    assert main(["analyze", str(noisy), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["displacement"] is None
    assert main(["analyze", str(noisy), "--move-vertices", "--weights", "bogus=1"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "bogus" in err


def test_analyze_accepts_a_weight_preset_name(cylinder_obj):
    from congviz.core.analysis import AnalysisError, analyze, parse_weights

    m, _ = cylinder_obj
    a = analyze(m, move_vertices=True, free_boundary=True, weights="denoise", max_iterations=3)
    assert dict(a.settings.weights) == dict(parse_weights("denoise"))
    with pytest.raises(AnalysisError, match="weights"):
        analyze(m, move_vertices=True, weights="nonsense")
