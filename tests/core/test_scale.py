"""Meshes at any representable size: exact power-of-two normalisation, 1/length curvature scaling,
one-line rejections beyond the floating-point range (:mod:`congviz.core.scale`)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from congviz import analyze
from congviz.core import scale
from congviz.core.io import MeshError, load_mesh, repair_mesh
from congviz.core.mesh import TriMesh

SPHERE = trimesh.creation.icosphere(2)


def _obj(path, V, F):
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in V]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def unit_result():
    return analyze(TriMesh(SPHERE.vertices, SPHERE.faces))


def test_power_of_two_is_exact_and_nearest():
    for x in (1.0, 3.0, 0.7, 1e-200, 1e300, 2.0 ** 700):
        p = scale.power_of_two(x)
        assert math.frexp(p)[0] == 0.5  # a power of two
        assert abs(math.log2(x / p)) <= 0.5 + 1e-12


@pytest.mark.parametrize("k", [-450, -120, 40, 300, 480])
def test_power_of_two_scales_give_the_unit_result_scaled(unit_result, k):
    s = 2.0 ** k
    r = analyze(TriMesh(SPHERE.vertices * s, SPHERE.faces))
    u = unit_result
    np.testing.assert_allclose(r.H * s, u.H, rtol=1e-12)
    np.testing.assert_allclose(r.k1 * s, u.k1, rtol=1e-12)
    np.testing.assert_allclose(r.K * s * s, u.K, rtol=1e-12)
    np.testing.assert_allclose(r.beta, u.beta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.residual / s, u.residual, rtol=1e-9, atol=1e-15)
    assert r.residual_c == pytest.approx(u.residual_c, rel=1e-9)
    np.testing.assert_array_equal(r.mesh.vertices, SPHERE.vertices * s)  # file units, untouched
    s_json = r.summary()
    assert s_json["beta_max"] is not None and np.isfinite(s_json["H"]["mean"])


@pytest.mark.parametrize("factor", [1e-140, 1e-100, 1e80, 1e100, 1e150])
def test_decimal_scales_in_a_file_give_curvature_over_length(tmp_path, unit_result, factor):
    """An icosphere of radius ``factor`` written in decimal (cubes of its coordinates overflow or
    underflow at these sizes) has H = −1/factor and K = 1/factor², as well as the unit sphere does
    (the regular icosphere's neighbourhoods tie, so its decimal rounding moves the estimates within
    their error)."""
    path = _obj(tmp_path / "ico.obj", SPHERE.vertices * factor, SPHERE.faces)
    r = analyze(path)
    assert np.isfinite(r.H).all() and np.isfinite(r.K).all()
    err_h = np.abs(unit_result.H + 1).max()
    err_k = np.abs(unit_result.K - 1).max()
    assert np.abs(r.H * factor + 1).max() < 2 * err_h + 1e-3
    assert np.abs(r.K * factor ** 2 - 1).max() < 2 * err_k + 1e-3
    assert r.beta.max() < 5.0


def test_optimised_vertices_come_back_in_file_units(tmp_path):
    s = 2.0 ** 200
    r = analyze(TriMesh(SPHERE.vertices * s, SPHERE.faces), move_vertices=True, max_iterations=3)
    u = analyze(TriMesh(SPHERE.vertices, SPHERE.faces), move_vertices=True, max_iterations=3)
    np.testing.assert_array_equal(r.vertices_initial, SPHERE.vertices * s)
    np.testing.assert_allclose(r.mesh.vertices / s, u.mesh.vertices, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.H * s, u.H, rtol=1e-9)
    d, du = r.displacement_stats(), u.displacement_stats()
    assert d["max_edge"] == pytest.approx(du["max_edge"], rel=1e-9)


@pytest.mark.parametrize("factor", [1e155, 1e300])
def test_coordinates_beyond_the_range_are_one_line(tmp_path, factor):
    path = _obj(tmp_path / "huge.obj", SPHERE.vertices * factor, SPHERE.faces)
    with pytest.raises(MeshError, match="too large to compute with") as exc:
        load_mesh(path)
    assert "\n" not in str(exc.value) and "huge.obj" in str(exc.value)


def test_an_obj_with_1e308_is_one_line(tmp_path):
    path = tmp_path / "max.obj"
    path.write_text("v -1e308 0 0\nv 1e308 0 0\nv 0 1e308 0\nv 0 0 1e308\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n")
    with pytest.raises(MeshError, match="too large"):
        load_mesh(path)


def test_a_mesh_too_small_for_its_gaussian_curvature_is_one_line(tmp_path):
    path = _obj(tmp_path / "tiny.obj", SPHERE.vertices * 1e-200, SPHERE.faces)
    with pytest.raises(MeshError, match="too small to compute with"):
        load_mesh(path)
    with pytest.raises(MeshError, match="too small"):
        analyze(TriMesh(SPHERE.vertices * 1e-200, SPHERE.faces))


def test_repair_decisions_do_not_depend_on_the_scale():
    """Merging, degenerate faces and orientation at 1e-140 and 1e140 as at 1 (the tests form
    products and cubes of coordinates, which would underflow or overflow there)."""
    V = np.r_[SPHERE.vertices, SPHERE.vertices[:5]]  # 5 duplicates
    F = np.r_[SPHERE.faces[:, ::-1], [[0, 0, 1]]]  # inward, one degenerate face
    m1, w1 = repair_mesh(V, F)
    for s in (1e-140, 1e140):
        ms, ws = repair_mesh(V * s, F)
        np.testing.assert_array_equal(ms.faces, m1.faces)
        np.testing.assert_array_equal(ms.vertices, m1.vertices * s)
        assert len(ws) == len(w1)


def test_a_trimesh_mesh_is_accepted_by_analyze():
    r = analyze(trimesh.creation.icosphere(2))
    assert r.mesh.n_faces == 320 and np.isfinite(r.H).all()
