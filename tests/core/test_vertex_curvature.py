"""Curvatures at the vertices (Remark 4.3, :mod:`congviz.core.vertex_curvature`) against analytic truth."""

import numpy as np
import pytest

from congviz import analyze
from congviz.core import surfaces as S
from congviz.core.curvature import vertex_star_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.vertex_curvature import rings_of_patch, vertex_curvatures


def _errors(mesh, surf, q):
    Ht, Kt = surf.curvature(mesh.vertices)
    return S.relative_rms_error(q.H, Ht), S.relative_rms_error(q.K, Kt)


@pytest.mark.parametrize("make", [lambda: S.icosphere_mesh(3, radius=2.0),
                                  lambda: S.irregular_ellipsoid_mesh(800, axes=(2.0, 2.0, 2.0))])
def test_sphere_exact_normals_give_the_exact_curvatures_and_an_exact_shape_operator(make):
    mesh = make()
    R = 2.0
    q = vertex_curvatures(mesh, mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True))
    np.testing.assert_allclose(q.H, -1.0 / R, rtol=1e-10)
    np.testing.assert_allclose(q.K, 1.0 / R**2, rtol=1e-10)
    # e = a / R is affine over every star: Λ_v = −(1/R) I, so det Λ_v = K_v (no defect)
    np.testing.assert_allclose(q.shape_operator, np.broadcast_to(-np.eye(2) / R, q.shape_operator.shape), atol=1e-10)
    np.testing.assert_allclose(q.gauss_defect, 0.0, atol=1e-10)
    assert q.ok.all() and not q.complex_eigen.any()


def test_trace_of_the_vertex_shape_operator_is_twice_the_steiner_mean_curvature():
    mesh = S.irregular_torus_mesh(800)
    rng = np.random.default_rng(3)
    e = S.torus().normal(mesh.vertices) + 0.05 * rng.standard_normal(mesh.vertices.shape)  # any congruence
    q = vertex_curvatures(mesh, e, location="centroid")
    Hv, Kv, _, _ = vertex_star_curvatures(mesh.vertices, mesh.faces, e)
    np.testing.assert_allclose(np.trace(q.shape_operator, axis1=1, axis2=2), 2 * Hv, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(q.H, Hv, rtol=1e-12)
    np.testing.assert_allclose(q.K, Kv, rtol=1e-12)
    np.testing.assert_allclose(q.k1 + q.k2, 2 * q.H, rtol=1e-9, atol=1e-12)
    assert np.all(q.k1 >= q.k2)
    # the determinant is not K: the unnatural part of a vertex shape operator (Remark 4.3)
    assert np.nanmax(np.abs(q.gauss_defect)) > 1e-3


@pytest.mark.parametrize("name, make, surf, factor", [
    ("ellipsoid", lambda k: S.ellipsoid_mesh(k), S.ellipsoid(), 3.0),
    ("torus", lambda k: S.torus_mesh(12 * 2**k, 6 * 2**k), S.torus(), 3.0),
    # random points: no nested refinement, the worst slivers differ from level to level
    ("irregular ellipsoid", lambda k: S.irregular_ellipsoid_mesh(150 * 4**k), S.ellipsoid(), 2.2),
])
def test_vertex_curvatures_converge_under_refinement_with_exact_normals(name, make, surf, factor):
    errs = [_errors(m, surf, vertex_curvatures(m, surf.normal(m.vertices))) for m in (make(k) for k in (2, 3, 4))]
    for (h0, k0), (h1, k1) in zip(errs, errs[1:], strict=False):
        # h halves: O(h²) divides the error by 4, O(h) by 2
        assert h1 < h0 / factor and k1 < k0 / factor, (name, errs)
    # over two halvings of h, better than first order (a factor 4) on every mesh type
    assert errs[0][0] > 6 * errs[-1][0] and errs[0][1] > 6 * errs[-1][1], (name, errs)
    assert errs[-1][0] < 0.005 and errs[-1][1] < 0.005, (name, errs)


def test_moving_the_ratios_to_the_vertices_helps_on_irregular_meshes():
    mesh = S.irregular_ellipsoid_mesh(2500)
    e = S.ellipsoid().normal(mesh.vertices)
    at_vertex = _errors(mesh, S.ellipsoid(), vertex_curvatures(mesh, e, location="vertex"))
    at_centroid = _errors(mesh, S.ellipsoid(), vertex_curvatures(mesh, e, location="centroid"))
    assert at_vertex[0] < 0.5 * at_centroid[0] and at_vertex[1] < 0.5 * at_centroid[1]


def test_vertex_curvatures_of_the_default_analysis_converge_on_a_torus():
    errs = []
    for n in (24, 48, 96):
        r = analyze(S.torus_mesh(2 * n, n))
        errs.append(_errors(r.mesh, S.torus(), r.vertex))
    for (h0, k0), (h1, k1) in zip(errs, errs[1:], strict=False):
        assert h1 < h0 / 2.5 and k1 < k0 / 2.5, errs
    assert errs[-1][0] < 0.003, errs


def test_principal_directions_follow_the_torus_meridians_and_parallels():
    mesh = S.torus_mesh(96, 48)
    q = vertex_curvatures(mesh, S.torus().normal(mesh.vertices))
    x = mesh.vertices
    u = np.arctan2(x[:, 1], x[:, 0])
    parallel = np.stack([-np.sin(u), np.cos(u), np.zeros_like(u)], axis=1)
    # k2 = −1/r (the tube's circle, along the meridian) < k1 = −cos v / (R + r cos v): dir1 ∥ the parallels
    assert np.median(np.abs(np.einsum("ij,ij->i", q.dir1, parallel))) > 0.999
    assert np.max(np.abs(np.einsum("ij,ij->i", q.dir2, parallel))) < 0.1
    np.testing.assert_allclose(np.einsum("ij,ij->i", q.dir1, q.dir2), 0.0, atol=1e-9)
    np.testing.assert_allclose(q.k2, -1 / 0.4, rtol=0.01)


def test_rigid_motion_and_scale_covariance():
    mesh = S.irregular_torus_mesh(600)
    e = S.torus().normal(mesh.vertices)
    q = vertex_curvatures(mesh, e)
    th = 0.7
    Rz = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1.0]])
    Rx = np.array([[1.0, 0, 0], [0, np.cos(1.1), -np.sin(1.1)], [0, np.sin(1.1), np.cos(1.1)]])
    Q = Rz @ Rx
    s = 3.5
    moved = TriMesh(s * mesh.vertices @ Q.T + [1.0, -2.0, 5.0], mesh.faces)
    q2 = vertex_curvatures(moved, e @ Q.T)
    np.testing.assert_allclose(q2.H, q.H / s, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(q2.K, q.K / s**2, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", q2.dir1, q.dir1 @ Q.T)), 1.0, atol=1e-6)


def test_vertices_without_a_star_are_undefined_not_zero():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5.0]])
    mesh = TriMesh(v, np.array([[0, 1, 2]]))
    q = vertex_curvatures(mesh, np.tile([0, 0, 1.0], (4, 1)))
    assert list(q.ok) == [True, True, True, False]
    assert np.isnan(q.H[3]) and np.isnan(q.K[3]) and np.isnan(q.dir1[3]).all()
    assert q.H[0] == 0.0 and q.K[0] == 0.0  # a plane with constant normals


def test_bad_arguments_are_clear_errors():
    mesh = S.icosphere_mesh(1)
    with pytest.raises(ValueError, match="location"):
        vertex_curvatures(mesh, mesh.vertices, location="face")
    with pytest.raises(ValueError, match="rings"):
        vertex_curvatures(mesh, mesh.vertices, rings=0)
    with pytest.raises(ValueError, match="normals"):
        vertex_curvatures(mesh, mesh.vertices[:-1])


def test_result_vertex_is_cached_read_only_and_follows_the_face_patch():
    r = analyze(S.icosphere_mesh(3))
    assert r.vertex is r.vertex and r.vertex.rings == 1
    assert not r.vertex.H.flags.writeable
    with pytest.raises(ValueError):
        r.vertex.H[0] = 1.0
    np.testing.assert_allclose(r.vertex.H, -1.0, atol=1.5e-2)  # jet-fit normals on 1280 faces
    assert rings_of_patch("ring3") == 3 and rings_of_patch("vertex") == 1
    rng = np.random.default_rng(0)
    base = S.icosphere_mesh(4)
    noisy = analyze(TriMesh(base.vertices + 0.2 * base.mean_edge_length * rng.standard_normal(base.vertices.shape),
                            base.faces))
    assert noisy.patch.startswith("ring") and noisy.vertex.rings == rings_of_patch(noisy.patch)
