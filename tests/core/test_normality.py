"""Normality residuals (Eqs. 7, 7*, 11) and their analytic Jacobians vs finite differences."""

import numpy as np
import pytest

from congviz.core import normality as N
from congviz.core.surfaces import icosphere_mesh, torus_mesh


def _random_congruence(seed=0, subdiv=1):
    rng = np.random.default_rng(seed)
    m = icosphere_mesh(subdiv)
    a = m.vertices + 0.05 * rng.standard_normal(m.vertices.shape)
    e = m.vertices + 0.2 * rng.standard_normal(m.vertices.shape)
    return a, m.faces, e


def _fd_jacobian(fun, x, h=1e-6):
    x = np.array(x, dtype=float)
    cols = []
    for k in range(x.size):
        xp, xm = x.copy().reshape(-1), x.copy().reshape(-1)
        xp[k] += h
        xm[k] -= h
        cols.append((fun(xp.reshape(x.shape)) - fun(xm.reshape(x.shape))) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("version", [1, 2, 3])
def test_jacobian_wrt_normals_matches_finite_differences(version):
    a, f, e = _random_congruence(1)
    J = N.normality_jacobian(a, f, e, version).toarray()
    Jfd = _fd_jacobian(lambda x: N.normality_residuals(a, f, x, version), e)
    assert J.shape == Jfd.shape
    np.testing.assert_allclose(J, Jfd, atol=1e-7, rtol=1e-6)


@pytest.mark.parametrize("version", [1, 2, 3])
def test_jacobian_wrt_vertices_matches_finite_differences(version):
    a, f, e = _random_congruence(2)
    J = N.vertex_jacobian(a, f, e, version).toarray()
    Jfd = _fd_jacobian(lambda x: N.normality_residuals(x, f, e, version), a)
    np.testing.assert_allclose(J, Jfd, atol=1e-7, rtol=1e-6)


def test_unit_jacobian_matches_finite_differences():
    _, _, e = _random_congruence(3)
    J = N.unit_jacobian(e).toarray()
    np.testing.assert_allclose(J, _fd_jacobian(N.unit_residuals, e), atol=1e-7)


def test_vertex_jacobian_rejects_unknown_versions():
    a, f, e = _random_congruence(4)
    with pytest.raises(ValueError):
        N.vertex_jacobian(a, f, e, 4)


def test_version2_equals_the_printed_form_of_eq_7star():
    a, f, e = _random_congruence(5)
    i, j, k = f.T
    printed = np.einsum("ij,ij->i", a[j] - a[i], e[k] - e[i]) - np.einsum("ij,ij->i", a[k] - a[i], e[j] - e[i])
    np.testing.assert_allclose(N.normality_residuals(a, f, e, 2), printed, atol=1e-12)


def test_version1_is_version2_of_the_projected_triangles():
    a, f, e = _random_congruence(6)
    n = N.projection_normals(a, f, e, 1)
    r1 = N.normality_residuals(a, f, e, 1)
    for q in range(0, len(f), 7):
        P = np.eye(3) - np.outer(n[q], n[q])
        ap, ep = a[f[q]] @ P, e[f[q]] @ P
        expected = (ap[1] - ap[0]) @ (ep[2] - ep[0]) - (ap[2] - ap[0]) @ (ep[1] - ep[0])
        assert r1[q] == pytest.approx(expected, abs=1e-12)


def test_constant_field_is_normal_in_versions_1_and_2():
    a, f, _ = _random_congruence(7)
    e = np.tile([0.3, -0.2, 0.9], (a.shape[0], 1))
    assert np.abs(N.normality_residuals(a, f, e, 2)).max() < 1e-12
    assert np.abs(N.normality_residuals(a, f, e, 1)).max() < 1e-12
    assert np.abs(N.normality_residuals(a, f, e, 3)).max() > 1e-3  # version 3 is not fooled


def test_sphere_normals_satisfy_all_versions_exactly():
    m = icosphere_mesh(2, radius=2.0)
    e = m.vertices / 2.0
    for v in (1, 2, 3):
        assert np.abs(N.normality_residuals(m.vertices, m.faces, e, v)).max() < 1e-12


def test_version3_has_one_residual_per_unique_edge():
    m = torus_mesh(12, 6)
    e = np.random.default_rng(0).standard_normal(m.vertices.shape)
    r = N.normality_residuals(m.vertices, m.faces, e, 3)
    assert r.shape == (m.n_edges,)
    assert N.face_normality_residuals(m.vertices, m.faces, e, 3).shape == (m.n_faces,)


def test_bad_version_is_rejected():
    a, f, e = _random_congruence(8)
    with pytest.raises(ValueError, match="1, 2 or 3"):
        N.normality_residuals(a, f, e, 4)


def test_eq7star_residuals_sum_to_zero_on_closed_meshes():
    """Σ_f r_f ≡ 0 for Eq. 7* on a closed mesh, for any e: the coefficient of e_c summed over the faces
    around c is the closed link polygon's edge sum. So J Jᵀ is singular there (optimize.project_to_normality)."""
    a, f, e = _random_congruence(3, subdiv=2)
    r = N.normality_residuals(a, f, e, 2)
    assert abs(r.sum()) < 1e-12 * np.abs(r).sum()
    m = torus_mesh(12, 6)
    rng = np.random.default_rng(4)
    r = N.normality_residuals(m.vertices, m.faces, rng.standard_normal(m.vertices.shape), 2)
    assert abs(r.sum()) < 1e-12 * np.abs(r).sum()
    # not on an open mesh: the boundary links do not close
    keep = m.faces[: len(m.faces) // 2]
    r = N.normality_residuals(m.vertices, keep, rng.standard_normal(m.vertices.shape), 2)
    assert abs(r.sum()) > 1e-3 * np.abs(r).sum()


def test_relative_residuals_are_the_inspectors_eq6_relative_and_scale_free():
    from congviz.core.focal import face_geometry

    a, f, e = _random_congruence(5, subdiv=1)
    rel = N.relative_residuals(a, f, e, 2)
    for fi in (0, 7, 33, 61):
        assert rel[fi] == pytest.approx(face_geometry(a, f, e, fi).eq6_relative, rel=1e-12)
    for v in (1, 2, 3):
        rv = N.relative_residuals(a, f, e, v)
        np.testing.assert_allclose(N.relative_residuals(7.5 * a, f, 0.2 * e, v), rv, rtol=1e-10)
        assert np.all(rv > 0)
    m = icosphere_mesh(2)
    for v in (1, 2, 3):  # the sphere's normals are exactly normal in every version
        assert N.relative_residuals(m.vertices, m.faces, m.vertices, v).max() < 1e-13
    const = np.tile([0.0, 0.0, 1.0], (m.n_vertices, 1))
    assert np.all(N.relative_residuals(m.vertices, m.faces, const, 2) == 0.0)


def test_opposite_edge_coefficients_equal_the_corner_differences():
    from congviz.core.normality import _opposite, _opposite_edges
    from congviz.core.optimize import _mean_edge_length
    from congviz.core.surfaces import irregular_ellipsoid_mesh

    m = irregular_ellipsoid_mesh(400)
    a, f = np.asarray(m.vertices), np.asarray(m.faces)
    G = _opposite_edges(a, f)
    np.testing.assert_array_equal(G, _opposite(a[f]))  # the same subtractions, bit for bit
    # of e_i it is a_k − a_j, and the three close up around the face
    np.testing.assert_array_equal(G[:, 0], a[f[:, 2]] - a[f[:, 1]])
    np.testing.assert_allclose(G.sum(axis=1), 0.0, atol=1e-15)
    assert _opposite_edges(a, f[:0]).shape == (0, 3, 3)
    assert _mean_edge_length(a, m.edges) == pytest.approx(
        float(np.linalg.norm(a[m.edges[:, 1]] - a[m.edges[:, 0]], axis=1).mean()), rel=1e-15)
