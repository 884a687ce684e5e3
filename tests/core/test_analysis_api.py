"""The Python API validates its settings in one place and returns read-only results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import congviz
from congviz.core.analysis import Analysis, AnalysisError, AnalysisSettings

ICOSPHERE = Path(__file__).resolve().parents[2] / "assets" / "icosphere.obj"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"normalty": 2}, "did you mean 'normality'"),
        ({"regularization": "1e-3"}, "regularization must be a number"),
        ({"regularization": -1.0}, "regularization must be a finite number >= 0"),
        ({"weights": {"bogus": 1}}, "unknown weight 'bogus'"),  # checked without move_vertices too
        ({"weights": {"bogus": 1}, "move_vertices": True}, "unknown weight 'bogus'"),
        ({"weights": 3}, "weights must be a preset name"),
        ({"normality": True}, "normality version must be 1, 2 or 3"),
        ({"max_iterations": 2.5}, "max_iterations must be an integer"),
        ({"free_boundary": "yes"}, "free_boundary must be True or False"),
        ({"weights": {"proximity": "x"}}, "weights must be a preset name"),
        ({"settings": "v2"}, "settings must be AnalysisSettings, a mapping or None"),
        ({"settings": {"normalty": 1}}, "did you mean 'normality'"),
        ({"settings": {"normality": 4}}, "normality version must be 1, 2 or 3"),
    ],
)
def test_bad_settings_are_one_line_analysis_errors(overrides, message):
    with pytest.raises(AnalysisError, match=message) as info:
        congviz.analyze(ICOSPHERE, **overrides)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("source", [None, 3, ["v 0 0 0"]])
def test_a_source_that_is_neither_a_path_nor_a_mesh_is_an_analysis_error(source):
    with pytest.raises(AnalysisError, match="source must be a mesh file path or a TriMesh"):
        congviz.analyze(source)


def test_settings_as_a_mapping_are_the_same_settings():
    a = congviz.analyze(ICOSPHERE, {"normality": 1, "patch": "face"}, max_iterations=2)
    assert a.settings == AnalysisSettings(normality=1, patch="face", max_iterations=2)
    with pytest.raises(AnalysisError, match="settings must be a mapping"):
        AnalysisSettings.from_dict([("normality", 1)])


def test_weights_in_any_form_give_the_same_hashable_settings():
    pairs = (("normal_fairing", 0.03), ("proximity", 0.5))
    forms = [dict(pairs), list(pairs), pairs, "normal_fairing=0.03,proximity=0.5"]
    settings = [AnalysisSettings(weights=w) for w in forms]
    assert all(s == settings[0] for s in settings) and len({hash(s) for s in settings}) == 1
    assert settings[0].weights == pairs


def test_results_are_read_only_and_asymmetry_is_a_shortcut():
    r = congviz.analyze(ICOSPHERE)
    for a in (r.normals, r.normals_initial, r.H, r.K, r.dir1, r.beta, r.residual, r.asymmetry):
        assert not a.flags.writeable
    with pytest.raises(ValueError):
        r.H[0] = 0.0
    assert r.asymmetry is r.curvatures.asymmetry


def test_load_recomputes_missing_diagnostics_instead_of_zeros(tmp_path):
    r = congviz.analyze(ICOSPHERE, patch="face")
    path = r.save(tmp_path / "r.npz")
    with np.load(path, allow_pickle=False) as z:
        trimmed = {k: z[k] for k in z.files if k not in ("shape_operator", "frame", "asymmetry")}
    np.savez(tmp_path / "trimmed.npz", **trimmed)
    back = Analysis.load(tmp_path / "trimmed.npz")
    np.testing.assert_allclose(back.curvatures.shape_operator, r.curvatures.shape_operator, atol=1e-12)
    np.testing.assert_allclose(back.asymmetry, r.asymmetry, atol=1e-12)
    assert np.abs(back.curvatures.shape_operator).max() > 0.5  # a unit sphere's Λ ≈ I, not zeros


def test_a_result_is_frozen_and_with_source_makes_a_labelled_copy():
    import dataclasses

    r = congviz.analyze(ICOSPHERE)
    for name, value in (("source", "x"), ("warnings", ["w"]), ("residual_c", 0.0), ("curvatures", None)):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(r, name, value)
    assert isinstance(r.warnings, tuple) and isinstance(r.history, tuple)
    assert all(isinstance(h, tuple) and len(h) == 2 for h in r.history)
    s = r.with_source("scan.ply", ["scan.ply: 2 duplicate faces removed"])
    assert s.source == "scan.ply" and s.warnings[0] == "scan.ply: 2 duplicate faces removed"
    assert s.warnings[1:] == r.warnings and r.source == str(ICOSPHERE)  # the original is unchanged
    assert s.H is r.H and s.mesh is r.mesh  # a copy of the record, not of the arrays
    with pytest.raises(AttributeError):
        s.warnings.append("more")  # a tuple
    assert repr(r).startswith("<Analysis icosphere.obj: 5120 faces, congruence, normality v2, c = ")
    assert len(repr(r)) < 200  # a line, not the arrays


def test_one_attribute_per_quantity_and_a_by_name_lookup():
    from congviz.core.analysis import QUANTITIES

    r = congviz.analyze(ICOSPHERE)
    for q in QUANTITIES:
        assert r.quantity(q) is getattr(r, q) is getattr(r.curvatures, q)
        assert getattr(r, q).shape == (r.mesh.n_faces,)
    with pytest.raises(KeyError, match="unknown quantity 'mean'"):
        r.quantity("mean")
    assert Analysis.H.__doc__ and "Eq. 13" in Analysis.H.__doc__


@pytest.mark.parametrize(("method", "normals", "fits"),
                         [("jet", "jet", 1), ("jet", "area", 1),
                          ("normal-cycles", "area", 0), ("normal-cycles", "jet", 1)])
def test_comparison_methods_fit_once(monkeypatch, method, normals, fits):
    """``method="jet"`` runs the jet fit once (it ran twice with other initial normals), the normal
    cycles once, and the result is the estimator's own face means."""
    from congviz.core import estimators

    counts = {"jet": 0, "nc": 0}
    jet, nc = estimators.jet_fit_curvatures, estimators.normal_cycle_curvatures

    def counted_jet(*a, **k):
        counts["jet"] += 1
        return jet(*a, **k)

    def counted_nc(*a, **k):
        counts["nc"] += 1
        return nc(*a, **k)

    monkeypatch.setattr(estimators, "jet_fit_curvatures", counted_jet)
    monkeypatch.setattr(estimators, "normal_cycle_curvatures", counted_nc)
    r = congviz.analyze(ICOSPHERE, method=method, normals=normals)
    assert counts["jet"] == fits and counts["nc"] == (method == "normal-cycles")
    monkeypatch.undo()
    ref = estimators.estimate_face_curvatures(r.mesh, method)
    np.testing.assert_allclose(r.H, ref.H, rtol=1e-12, atol=1e-12)
    assert abs(np.median(r.H) + 1.0) < 0.05  # unit sphere, outward normals: H = -1


def test_load_rejects_a_file_missing_the_result_arrays(tmp_path):
    r = congviz.analyze(ICOSPHERE)
    path = r.save(tmp_path / "r.npz")
    with np.load(path, allow_pickle=False) as z:
        trimmed = {k: z[k] for k in z.files if k not in ("H", "normals")}
    np.savez(tmp_path / "trimmed.npz", **trimmed)
    with pytest.raises(AnalysisError, match=r"trimmed.npz: not a congviz result file \(missing normals, H\)"):
        Analysis.load(tmp_path / "trimmed.npz")
    back = Analysis.load(path)
    np.testing.assert_array_equal(back.H, r.H)
    assert back.warnings == r.warnings and back.history == r.history


def test_core_functions_take_the_mesh_first_like_trimesh():
    import trimesh

    from congviz.core.curvature import beta_angles, face_curvatures, patch_curvatures
    from congviz.core.focal import face_geometry
    from congviz.core.optimize import optimize_normals

    r = congviz.analyze(ICOSPHERE)
    m, e = r.mesh, r.normals
    old, new = face_curvatures(m.vertices, m.faces, e, 2), face_curvatures(m, e, 2)
    np.testing.assert_array_equal(old.H, new.H)
    np.testing.assert_array_equal(face_curvatures(trimesh.Trimesh(m.vertices, m.faces, process=False), e).K, old.K)
    np.testing.assert_array_equal(beta_angles(m, e), beta_angles(m.vertices, m.faces, e))
    star = patch_curvatures(m.vertices, m.faces, old, "star")
    np.testing.assert_array_equal(patch_curvatures(m, old, "star").H, star.H)
    a = optimize_normals(m, r.normals_initial, regularization=1e-3, max_iterations=3)
    b = optimize_normals(m.vertices, m.faces, r.normals_initial, regularization=1e-3, max_iterations=3,
                         edges=m.edges, boundary_mask=m.boundary_vertex_mask)
    np.testing.assert_array_equal(a.normals, b.normals)
    assert face_geometry(m, e, 7).to_dict()["H"] == face_geometry(m.vertices, m.faces, e, 7).to_dict()["H"]


def test_any_settings_are_valid_or_one_analysis_error():
    """Whatever is passed, settings are either built (and hashable, and round-trip through
    to_dict/from_dict) or refused with one AnalysisError line: never a TypeError or ValueError."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from congviz.core.analysis import settings_with

    values = st.one_of(st.none(), st.booleans(), st.integers(-3, 40), st.floats(allow_nan=True),
                       st.text(max_size=8), st.sampled_from(["jet", "area", "face", "star", "auto", "denoise",
                                                             "congruence", "normal-cycles", "1e-3"]),
                       st.lists(st.tuples(st.sampled_from(["proximity", "bogus"]), st.floats()), max_size=2),
                       st.dictionaries(st.sampled_from(["proximity", "mesh_fairing", "x"]), st.floats(), max_size=2))
    names = st.sampled_from([*AnalysisSettings.__dataclass_fields__, "normalty", "weight"])

    @settings(max_examples=300, deadline=None)
    @given(st.dictionaries(names, values, max_size=4))
    def check(overrides):
        try:
            s = settings_with(None, **overrides)
        except AnalysisError as exc:
            assert "\n" not in str(exc) and str(exc)
            return
        assert hash(s) == hash(AnalysisSettings.from_dict(s.to_dict()))
        assert AnalysisSettings.from_dict(s.to_dict()) == s

    check()


def test_righted_initial_normals_are_not_reported_as_unreliable(monkeypatch):
    """An inverted initial normal (against its 1-ring) that the optimiser turns back into line with its
    ring is flipped but not a failure of the version: no "unreliable" warning; a flip that leaves a
    normal against its ring still warns (above)."""
    import congviz.core.analysis as A
    from congviz.core import surfaces as S
    from congviz.core.normals import neighbour_agreement

    m = S.icosphere_mesh(2)
    true = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    agree = neighbour_agreement(m.faces, true)
    assert np.all(agree > 0.9)
    bad = true.copy()
    bad[[3, 40, 77]] *= -1
    agree = neighbour_agreement(m.faces, bad)
    assert np.all(agree[[3, 40, 77]] < -0.9) and np.count_nonzero(agree < 0) == 3
    real = A.optimize_normals

    def righting(*args, **kw):  # started from the inverted normals, ended at the true ones
        rep = real(*args, **kw)
        rep.normals = true.copy()
        rep.flipped = np.einsum("ij,ij->i", rep.normals, args[2]) < 0
        return rep

    monkeypatch.setattr(A, "optimize_normals", righting)
    monkeypatch.setattr(A, "vertex_normals", lambda mesh, method: bad.copy())
    # a given μ: the optimiser rights them itself, a flip that is no failure of the version
    res = A.analyze(m, normals="area", regularization=1.0)
    assert res.n_flipped == 3 and np.array_equal(np.flatnonzero(res.flipped), [3, 40, 77])
    assert not any("flipped" in w for w in res.warnings)
    # the default run rights them before the optimisation: nothing has to turn by 180°
    res = A.analyze(m, normals="area")
    assert res.repaired_normals == 3 and res.n_flipped == 0
    np.testing.assert_allclose(res.normals_initial, true, atol=1e-12)


def test_a_run_stopped_by_the_iteration_cap_says_so():
    """A run that hits max_iterations before converging warns (the CLI prints it, the app shows it),
    naming the cap and the option; a converged run does not."""
    from congviz.core import surfaces as S

    m = S.irregular_ellipsoid_mesh(800)
    from congviz.core.analysis import analyze

    capped = analyze(m, regularization=1e-3, max_iterations=1)
    assert not capped.converged
    msg = [w for w in capped.warnings if "iteration cap" in w]
    assert len(msg) == 1 and "(1 Gauss-Newton step per solve)" in msg[0] and "--max-iterations" in msg[0]
    assert capped.summary()["warnings"] == list(capped.warnings)
    done = analyze(m)
    assert done.converged and not any("iteration cap" in w for w in done.warnings)
