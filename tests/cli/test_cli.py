"""The ``congviz`` command line: analyze/inspect/lines, rejections (exit 2) and announced repairs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from congviz.cli import main

ROOT = Path(__file__).resolve().parents[2]
TORUS = str(ROOT / "assets" / "torus.obj")
SPHERE = str(ROOT / "assets" / "icosphere.obj")

TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_analyze_json_has_the_documented_fields(capsys):
    code, out, err = run(["analyze", SPHERE, "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    for key in ("faces", "vertices", "normality", "residual_c", "residual_n", "iterations", "seconds",
                "beta_max", "beta_mean", "beta_median", "H", "K"):
        assert key in d
    assert d["faces"] == 5120 and d["normality"] == 2
    assert set(d["H"]) == {"min", "max", "mean"}
    # unit sphere, outward normals: H = -1, K = 1 (paper's sign, docs/conventions.md)
    assert d["H"]["mean"] == pytest.approx(-1.0, rel=5e-3)
    assert d["K"]["mean"] == pytest.approx(1.0, rel=1e-2)


def test_analyze_npz_has_the_documented_keys_and_loads_back(tmp_path, capsys):
    out = tmp_path / "r.npz"
    code, _, err = run(["analyze", TORUS, "--normality", "1", "--out", str(out)], capsys)
    assert code == 0, err
    with np.load(out, allow_pickle=False) as z:
        for key, shape in (("vertices", (4608, 3)), ("faces", (9216, 3)), ("normals", (4608, 3)),
                           ("normals_initial", (4608, 3)), ("H", (9216,)), ("K", (9216,)), ("k1", (9216,)),
                           ("k2", (9216,)), ("dir1", (9216, 3)), ("dir2", (9216, 3)), ("beta", (9216,)),
                           ("residual", (9216,))):
            assert z[key].shape == shape, key
        np.testing.assert_allclose(np.linalg.norm(z["normals"], axis=1), 1.0, atol=1e-12)
    from congviz.core.analysis import Analysis

    a = Analysis.load(out)
    assert a.settings.normality == 1 and a.mesh.n_faces == 9216


def test_ply_export_is_readable_by_trimesh(tmp_path, capsys):
    import trimesh

    out = tmp_path / "r.ply"
    assert run(["analyze", SPHERE, "--out", str(out)], capsys)[0] == 0
    m = trimesh.load(out, process=False)
    assert m.faces.shape == (5120, 3)
    raw = m.metadata["_ply_raw"]["face"]["data"]
    assert {"H", "K", "k1", "k2", "beta", "residual"} <= set(raw.dtype.names)
    assert np.mean(raw["H"]) == pytest.approx(-1.0, rel=5e-3)


def test_existing_output_is_replaced_atomically(tmp_path, capsys, monkeypatch):
    out = tmp_path / "r.npz"
    out.write_bytes(b"old content")
    assert run(["analyze", SPHERE, "--out", str(out)], capsys)[0] == 0
    assert out.read_bytes()[:2] == b"PK"
    # a failure while writing leaves the previous file as it was and no temporary file behind
    good = out.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    code, _, err = run(["analyze", SPHERE, "--out", str(out)], capsys)
    assert code == 2 and err.strip() == f"congviz: error: {out}: cannot write: disk full"
    assert out.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]


def test_nothing_written_without_out(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(["analyze", SPHERE], capsys)[0] == 0
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "name, text, fragment",
    [
        ("empty.obj", "", "empty"),
        ("comments.obj", "# nothing here\n# at all\n", ""),
        ("garbage.obj", "hello world\nthis is not a mesh\n", ""),
        ("noface.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "face"),
        ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "nan"),
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "range"),
        ("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "0"),
        ("twod.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", "v"),
        ("degenerate.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "degenerate"),
        ("nonmanifold.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n",
         "manifold"),
        ("mesh.xyz", "1 2 3\n", "format"),
    ],
)
def test_bad_files_give_one_line_and_exit_2(tmp_path, capsys, name, text, fragment):
    path = write(tmp_path, name, text)
    code, out, err = run(["analyze", path], capsys)
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("warning:")]
    assert len(lines) == 1, err
    assert name in lines[0]
    assert fragment.lower() in lines[0].lower()
    assert "Traceback" not in err


def test_missing_directory_and_path_under_a_file(tmp_path, capsys):
    f = write(tmp_path, "t.obj", TETRA)
    msgs = []
    for path in (str(tmp_path / "missing.obj"), str(tmp_path), f + "/x.obj"):
        code, _, err = run(["analyze", path], capsys)
        assert code == 2 and path in err
        msgs.append(err)
    assert len(set(msgs)) == 3  # three different explanations


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nf 1 4 3 2\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n",
         "triangulated"),
        (TETRA + "v 0 0 0\nf 5 2 4\n", "duplicate"),
        (TETRA + "v 5 5 5\n", "unreferenced"),
        (TETRA.replace("f 1 2 4", "f 1 4 2"), "wind"),
        (TETRA + "f 1 1 2\n", "degenerate"),
        (TETRA + "v 3 0 0\nv 4 0 0\nv 3 1 0\nv 3 0 1\nf 5 7 6\nf 5 6 8\nf 5 8 7\nf 6 7 8\n", "component"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 2\nf 1 3 4\nf 2 4 3\n", "outward"),
    ],
)
def test_repairs_are_announced_and_analysis_goes_on(tmp_path, capsys, text, fragment):
    path = write(tmp_path, "m.obj", text)
    code, out, err = run(["analyze", path, "--json"], capsys)
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert any(fragment in w.lower() for w in warnings), err
    assert json.loads(out)["faces"] >= 4


def test_bow_tie_is_split(tmp_path, capsys):
    # two tetrahedra sharing one vertex
    text = TETRA + "v -1 0 0\nv 0 -1 0\nv 0 0 -1\nf 1 5 6\nf 1 6 7\nf 1 7 5\nf 5 7 6\n"
    code, out, err = run(["analyze", write(tmp_path, "bow.obj", text), "--json"], capsys)
    assert code == 0, err
    assert "split" in err.lower()


def test_bad_settings_exit_2(capsys):
    code, _, err = run(["analyze", SPHERE, "--regularization", "-1"], capsys)
    assert code == 2 and "regularization" in err
    code, _, err = run(["analyze", SPHERE, "--normals", "file"], capsys)
    assert code == 2 and "normals" in err
    code, _, err = run(["analyze", SPHERE, "--out", "/nonexistent-dir/x.npz"], capsys)
    assert code == 2 and "does not exist" in err


def test_inspect_prints_the_face_geometry(capsys):
    code, out, err = run(["inspect", SPHERE, "--face", "7", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    for key in ("H", "K", "k1", "k2", "dir1", "dir2", "beta", "residual", "focal_points", "focal_distances",
                "torsal_directions", "trihedron_orthogonality", "apex_line", "umbilic", "parabolic"):
        assert key in d, key
    assert d["H"] == pytest.approx(-1.0, rel=2e-2)
    code, _, err = run(["inspect", SPHERE, "--face", "99999"], capsys)
    assert code == 2 and "face 99999" in err


def test_inspect_explains_an_approximately_normal_face_like_the_app(capsys):
    """Under the default μ the congruence is only approximately normal: `inspect` says so in the app
    inspector's words (the trade-off and the switch), not a bare "Eq. 6* fails"."""
    from congviz.core.analysis import analyze
    from congviz.core.normality import relative_residuals

    an = analyze(SPHERE)  # the face farthest from normal (Eq. 6*) under the default μ
    face = int(np.argmax(relative_residuals(an.mesh.vertices / an.mesh.mean_edge_length, an.mesh.faces,
                                            an.normals, an.settings.normality)))
    code, out, err = run(["inspect", SPHERE, "--face", str(face), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["eq6_relative"] > 1e-6
    notes = " ".join(json.loads(out)["notes"])
    assert "Eq. 6* fails" not in notes
    assert "only approximately" in notes and "--exact-normality" in notes


def test_lines_writes_vtp_and_npz(tmp_path, capsys):
    for kind, suffix in (("principal", ".vtp"), ("asymptotic", ".npz"), ("torsal", ".npz")):
        out = tmp_path / f"l{suffix}"
        mesh = str(ROOT / "assets" / ("saddle.obj" if kind == "asymptotic" else "torus.obj"))
        code, stdout, err = run(["lines", mesh, "--kind", kind, "--out", str(out)], capsys)
        assert code == 0, err
        assert out.exists() and out.stat().st_size > 1000
        assert int(stdout.split(":")[1].split()[0]) > 5  # number of lines
    code, _, err = run(["lines", TORUS, "--spacing", "0"], capsys)
    assert code == 2


@pytest.mark.slow
def test_version_help_and_no_traceback_in_a_real_process(tmp_path):
    exe = [sys.executable, "-m", "congviz"]
    r = subprocess.run(exe + ["--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("congviz ")
    for cmd in ("analyze", "inspect", "lines", "view"):
        r = subprocess.run(exe + [cmd, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and "usage: congviz " + cmd in r.stdout
    r = subprocess.run(exe + ["analyze", str(tmp_path / "nope.obj")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_headless_commands_do_not_import_qt_or_vtk():
    code = (f"import sys; from congviz.cli import main; main(['analyze', {SPHERE!r}]); "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('PyQt5', 'PySide6', 'qtpy', 'vtk', 'vtkmodules', 'pyvista')]; "
            "print(bad)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noisy"])
def test_analyze_does_not_import_scipy_spatial_nor_linalg(noisy, tmp_path):
    """The default run's k-d trees are pykdtree's, its connected components and the noisy solve's
    bandwidth order numpy's: scipy.spatial (Qhull, distances, rotations, scipy.special) would add
    about a fifth of a second to every start-up, scipy.sparse.csgraph (which loads
    scipy.sparse.linalg and scipy.linalg) a tenth."""
    path = SPHERE
    if noisy:  # judged noisy: μ < 1, the long CG solves in bandwidth order
        from congviz.core import surfaces as S
        from congviz.core.noise import add_noise

        m = add_noise(S.icosphere_mesh(4), vertex_sigma=0.1, seed=1)[0]
        path = str(tmp_path / "noisy.obj")
        with open(path, "w") as f:
            f.writelines(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in np.asarray(m.vertices))
            f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in np.asarray(m.faces))
    heavy = ("scipy.spatial", "scipy.special", "scipy.linalg", "scipy.sparse.linalg", "scipy.sparse.csgraph")
    code = (f"import sys; from congviz.cli import main; assert main(['analyze', {path!r}, '--quiet']) == 0; "
            f"print(sorted(m for m in sys.modules if m.startswith({heavy!r})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_analyze_does_not_import_the_numpy_submodules_scipy_copies():
    """SciPy's array-API view of NumPy would import numpy.testing, f2py, ma and polynomial at start-up
    (a third of the imports' time); the core imports scipy.sparse with them hidden
    (:mod:`congviz.core.scipy_sparse`), and NumPy's own namespace is whole again afterwards."""
    lazy = ("numpy.testing", "numpy.f2py", "numpy.polynomial", "importlib.metadata")
    code = (f"import sys; from congviz.cli import main; assert main(['analyze', {SPHERE!r}, '--quiet']) == 0; "
            "import numpy as np; assert 'testing' in np.__all__ and 'f2py' in dir(np); "
            f"print(sorted(m for m in sys.modules if m.startswith({lazy!r})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_analyze_reports_the_tradeoff_and_the_switches(tmp_path, capsys):
    code, out, err = run(["analyze", SPHERE, "--json"], capsys)
    d = json.loads(out)
    assert code == 0 and d["normals"] == "jet" and d["regularization_rule"] == "auto"
    assert d["regularization"] == 100.0 and d["patch"] == "curved" and not d["noisy"]
    for key in ("residual_c_initial", "beta_mean_initial", "normal_turn_mean", "normal_turn_max", "noise_ratio"):
        assert isinstance(d[key], float), key
    code, out, err = run(["analyze", SPHERE], capsys)
    assert code == 0 and "trade-off: μ 100 (auto), patch curved: c " in out and "mean normal turn" in out
    code, out, err = run(["analyze", SPHERE, "--exact-normality", "--json"], capsys)
    x = json.loads(out)
    assert x["exact_normality"] and x["regularization"] == 1e-4 and x["patch"] == "face"
    assert x["residual_c"] < d["residual_c"]
    code, out, err = run(["analyze", SPHERE, "--patch", "star", "--regularization", "0.5", "--json"], capsys)
    assert json.loads(out)["patch"] == "star" and json.loads(out)["regularization"] == 0.5


@pytest.mark.slow
def test_analyze_denoise_flag_and_noise_warning(tmp_path, capsys):
    from congviz.core.mesh import TriMesh
    from congviz.core.surfaces import icosphere_mesh

    m = icosphere_mesh(3)
    rng = np.random.default_rng(0)
    noisy = TriMesh(m.vertices + 0.1 * m.mean_edge_length * rng.standard_normal(m.vertices.shape), m.faces)
    path = tmp_path / "noisy.obj"
    path.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in noisy.vertices)
                    + "".join(f"f {a} {b} {c}\n" for a, b, c in noisy.faces + 1))
    code, out, err = run(["analyze", str(path), "--json", "--out", str(tmp_path / "plain.npz")], capsys)
    d = json.loads(out)
    assert code == 0 and d["noisy"] and d["free_boundary"] and d["regularization"] < 3e-3
    assert any(line.startswith("warning: ") and "--denoise" in line for line in err.splitlines())
    code, out, err = run(["analyze", str(path), "--denoise", "--json", "--out", str(tmp_path / "dn.npz")], capsys)
    s = json.loads(out)
    assert code == 0 and s["move_vertices"] and s["free_boundary"] and s["displacement"]["max"] > 0
    assert s["weights"]["mesh_fairing"] == 3.0 and "--denoise" not in err

    def h_err(name):  # unit icosphere: H = -1
        with np.load(tmp_path / name) as z:
            return float(np.sqrt(np.mean((z["H"] + 1.0) ** 2)))

    # the plain run averages over 3 rings on noisy meshes (1.5 %); --denoise still beats it (1.1 %)
    assert h_err("dn.npz") < 0.85 * h_err("plain.npz") and h_err("plain.npz") < 0.03
