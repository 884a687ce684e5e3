"""benchmarks/corpus.py and benchmarks/make_corpus.py: the corpus is generated and measured, a bad file is a row."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def corpus():
    return _module("corpus")


@pytest.fixture(scope="module")
def make_corpus():
    return _module("make_corpus")


def test_generated_cad_shapes_load_as_closed_manifolds(make_corpus, tmp_path):
    from congviz.core.io import load_mesh

    paths = make_corpus.write(tmp_path, ["cad"])
    assert {p.stem for p in paths} >= {"cad-rounded-box", "cad-capped-cylinder", "cad-small-parts"}
    for p in paths:
        m, warnings = load_mesh(p)
        comps = 15 if p.stem == "cad-small-parts" else 1
        assert m.n_vertices - m.edges.shape[0] + m.n_faces == 2 * comps, p.name  # closed, genus 0 parts
        assert all("connected components" in w for w in warnings), (p.name, warnings)
        assert not (tmp_path / f"{p.stem}.truth.json").exists()


def test_real_family_adds_noise_to_the_models_and_subdivides_stand_ins(make_corpus, tmp_path, monkeypatch):
    """The ``real`` family: every model of assets/ with 0.1 mean edge lengths of vertex noise (the
    same faces, the vertices moved by about that much), and the Loop stand-ins with 4^k faces."""
    import numpy as np

    from congviz.core.io import load_mesh

    monkeypatch.setattr(make_corpus, "STANDIN", [("spot", 1)])  # one level: the test stays fast
    paths = {p.stem: p for p in make_corpus.write(tmp_path, ["real"])}
    assert {"bunny-noise0.1", "spot-noise0.1", "teapot-noise0.1", "spotx4"} <= set(paths)
    clean, _ = load_mesh(make_corpus.ASSETS / "real" / "spot.obj")
    noisy, _ = load_mesh(paths["spot-noise0.1"])
    assert np.array_equal(noisy.faces, clean.faces)
    rms = np.sqrt(((noisy.vertices - clean.vertices) ** 2).sum(axis=1).mean()) / clean.mean_edge_length
    assert 0.1 < rms < 0.25  # three coordinates of σ = 0.1 each: √3·0.1
    fine, _ = load_mesh(paths["spotx4"])
    assert fine.n_faces == 4 * clean.n_faces
    assert not any(tmp_path.glob("*.truth.json"))


def test_corpus_rows_with_truth_and_a_failed_file(corpus, make_corpus, tmp_path):
    from congviz.core import surfaces as S
    from congviz.core.io.writers import write_obj

    m = S.torus_mesh(24, 12)
    write_obj(tmp_path / "t.obj", m.vertices, m.faces)
    (tmp_path / "t.truth.json").write_text(json.dumps({"surface": {"name": "torus", "kind": "torus",
                                                                   "params": [1.0, 0.4]}}))
    (tmp_path / "broken.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")  # truncated
    rows, _ = corpus.run(corpus.mesh_files([str(tmp_path)]),
                         type("A", (), {"repeat": 1, "timeout": 300, "single_run": True, "no_libigl": False}))
    by = {r["mesh"]: r for r in rows}
    assert set(by) == {"t.obj", "broken.off"}
    assert "broken.off" in by["broken.off"]["error"] and "exit 2" in by["broken.off"]["error"]
    t = by["t.obj"]
    assert "error" not in t, t.get("error")
    assert t["faces"] == 576 and t["components"] == 1 and t["nonfinite_faces"] == 0
    assert "noisy" in t["noise"] and 0 <= t["turn_mean"] <= t["turn_max"]
    assert -1 <= t["rho_jet"] <= 1 and t["seconds"] > 0 and t["ratio"] > 0
    # the errors of the whole processes are those of the same runs in this process
    import igl

    from congviz.core.analysis import analyze
    from congviz.core.io import load_mesh

    mesh, _ = load_mesh(tmp_path / "t.obj")
    surf = S.torus()
    Ht, Kt = surf.curvature(surf.project(mesh.face_barycenters))
    _, _, k1, k2, *_ = igl.principal_curvature(mesh.vertices, mesh.faces)
    expected = {"error_default": analyze(mesh), "error_jet": analyze(mesh, method="jet"),
                "error_libigl": type("R", (), {"H": (-0.5 * (k1 + k2))[mesh.faces].mean(axis=1),
                                               "K": (k1 * k2)[mesh.faces].mean(axis=1)})}
    for key, r in expected.items():
        assert t[key]["H"] == pytest.approx(100 * S.relative_rms_error(r.H, Ht), rel=1e-6), key
        assert t[key]["K"] == pytest.approx(100 * S.relative_rms_error(r.K, Kt), rel=1e-6), key
    s = corpus.summarize(rows)
    assert s["failed"] == ["broken.off"] and s["meshes"] == 2
    text = corpus.markdown(rows, s)
    assert "| t.obj |" in text and "**failed**" in text and "| t.obj | torus |" in text


def test_noise_fields_are_read_by_name(corpus):
    s = {"noise_level": 0.1, "noisy": True, "noise_treatment": "rings", "patch": "ring3", "faces": 10, "H": {}}
    assert set(corpus.noise_fields(s)) == {"noise_level", "noisy", "noise_treatment", "patch"}


def test_accuracy_marching_cubes_family(capsys):
    """The marching-cubes rows of the accuracy script: one row per mesh, errors per method, the default's ratios."""
    path = next(p for p in (ROOT / "benchmarks" / "accuracy.py", ROOT / "scripts" / "accuracy.py") if p.exists())
    spec = importlib.util.spec_from_file_location("accuracy", path)
    acc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(acc)
    assert acc.main(["--family", "marching-cubes", "--sizes", "1500", "--surfaces", "torus", "--noise", "0",
                     "--methods", "default,jet", "--raw", "--markdown"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("| torus")]
    assert len(lines) == 2 and lines[1].startswith("| torus raw |")
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        d_h, j_h = float(cells[2].split("/")[0]), float(cells[3].split("/")[0])
        assert float(cells[4]) == pytest.approx(d_h / j_h, abs=0.01)
