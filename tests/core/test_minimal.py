"""The minimal-surface tools (:mod:`congviz.core.minimal`) against truth: the samples' exact normals,
Eq. 13, finite differences, and the known answers of the H = 0 search."""

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.curvature import face_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.minimal import (
    H_TOL,
    RESIDUAL_TOL,
    SAMPLE_NAMES,
    TURN_TOL,
    analyze_minimal,
    cotangent_laplacian,
    face_mean_curvature,
    mean_curvature_normal,
    minimal_congruence,
    minimal_jacobian,
    minimal_path,
    minimal_residuals,
    minimal_sample,
    pinkall_polthier,
)
from congviz.core.vertex_curvature import vertex_curvatures


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_the_samples_exact_normals_give_vanishing_mean_curvature_under_refinement(name):
    """Analytic H = 0: Eq. 13 on the exact normals, and the vertex Steiner ratios, tend to 0."""
    face, vertex = [], []
    for n in (8, 16, 32):
        s = minimal_sample(name, n)
        np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, rtol=1e-12)
        c = face_curvatures(s.mesh, s.normals)
        k = np.sqrt(np.abs(c.K))  # the curvature scale of the surface there
        face.append(np.median(np.abs(c.H) / k))
        q = vertex_curvatures(s.mesh, s.normals)
        inner = ~s.mesh.boundary_vertex_mask
        vertex.append(np.max(np.abs(q.H[inner])))
    assert face[2] < face[1] < face[0] and face[2] < 0.6 * face[1], face  # O(h) per face (Eq. 13)
    # the vertex ratios: better than first order (a factor 4 over two halvings of h)
    assert vertex[2] < vertex[1] / 2 and vertex[1] < vertex[0] / 2 and vertex[2] < vertex[0] / 5, vertex


def test_mean_curvature_coefficients_reproduce_eq13():
    mesh = S.irregular_torus_mesh(400)
    rng = np.random.default_rng(1)
    e = S.torus().normal(mesh.vertices) + 0.1 * rng.standard_normal(mesh.vertices.shape)
    np.testing.assert_allclose(face_mean_curvature(mesh.vertices, mesh.faces, e),
                               face_curvatures(mesh, e, version=2).H, rtol=1e-9, atol=1e-9)
    # a constant field is a normal congruence with H = 0 (and so the trivial solution of the search)
    const = np.tile([0.3, -0.2, 0.9], (mesh.n_vertices, 1))
    np.testing.assert_allclose(face_mean_curvature(mesh.vertices, mesh.faces, const), 0.0, atol=1e-12)


def test_minimal_jacobian_matches_finite_differences():
    s = minimal_sample("enneper", 5)
    a = s.mesh.vertices / s.mesh.mean_edge_length
    rng = np.random.default_rng(2)
    e = s.normals + 0.05 * rng.standard_normal(s.normals.shape)
    e0 = s.normals
    J = minimal_jacobian(a, s.mesh.faces, e, 0.3, 2.0, 0.7).toarray()
    eps = 1e-6
    num = np.empty_like(J)
    flat = e.reshape(-1)
    for k in range(flat.size):
        p, m = flat.copy(), flat.copy()
        p[k] += eps
        m[k] -= eps
        num[:, k] = (minimal_residuals(a, s.mesh.faces, p.reshape(-1, 3), e0, 0.3, 2.0, 0.7)
                     - minimal_residuals(a, s.mesh.faces, m.reshape(-1, 3), e0, 0.3, 2.0, 0.7)) / (2 * eps)
    np.testing.assert_allclose(J, num, atol=1e-7)


def test_the_catenoid_grid_has_an_h0_normal_congruence_near_its_normals():
    s = minimal_sample("catenoid", 16)
    rep = minimal_congruence(s.mesh, s.normals)
    assert rep.found
    assert rep.h_H_max <= H_TOL and np.max(rep.relative_residual) <= RESIDUAL_TOL
    assert np.max(rep.normal_turn) < 1.0 and rep.c < 1e-10 < rep.c_initial
    # it is not the trivial constant field: the lines still turn with the surface
    assert np.min(np.einsum("ij,ij->i", rep.normals / rep.length[:, None], s.normals)) > 0.99


def test_the_helicoid_has_none_near_its_normals_and_the_report_says_where():
    s = minimal_sample("helicoid", 16)
    path = minimal_path(s.mesh, s.normals)
    turns = [float(np.max(r.normal_turn)) for r in path]
    hH = [r.h_H_max for r in path]
    assert hH == sorted(hH, reverse=True) and turns[0] < turns[-1]  # μ ↓: conditions ↑, distance ↑
    last = path[-1]
    assert not last.found and turns[-1] > 4 * TURN_TOL
    sm = last.summary(s.mesh)
    assert sm["faces_failing"] == int(np.count_nonzero(last.faces_failing))
    assert sm["faces_failing_at_boundary"] + sm["faces_failing_inside"] == sm["faces_failing"]


def test_a_sphere_is_not_minimal():
    m = S.icosphere_mesh(2)
    n = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    rep = minimal_congruence(m, n, mu=1e-4)
    assert not rep.found
    # H = 0 on a closed convex surface only by leaving the normals far behind
    assert rep.h_H_max > 10 * H_TOL or np.max(rep.normal_turn) > TURN_TOL


def test_fixed_boundary_keeps_the_boundary_normals():
    s = minimal_sample("scherk", 8)
    rep = minimal_congruence(s.mesh, s.normals, free_boundary=False, mu=1e-6)
    b = s.mesh.boundary_vertex_mask
    np.testing.assert_allclose(rep.normals[b], s.normals[b], rtol=0, atol=1e-14)
    assert not np.allclose(rep.normals[~b], s.normals[~b])


def test_the_unit_length_term_keeps_the_vectors_unit():
    s = minimal_sample("catenoid", 8)
    free = minimal_congruence(s.mesh, s.normals, mu=1e-6)
    unit = minimal_congruence(s.mesh, s.normals, mu=1e-6, weight_unit=1.0)
    assert np.ptp(unit.length) < 0.5 * np.ptp(free.length)
    assert unit.c > free.c  # unit lengths and H = 0 conflict on the catenoid


def test_cotangent_laplacian_is_the_area_gradient():
    s = minimal_sample("enneper", 4)
    mesh = s.mesh
    g = -(cotangent_laplacian(mesh) @ mesh.vertices)  # ∂ area / ∂ a
    eps = 1e-6
    rng = np.random.default_rng(0)
    for i in rng.choice(mesh.n_vertices, 5, replace=False):
        for k in range(3):
            p, m = np.array(mesh.vertices), np.array(mesh.vertices)
            p[i, k] += eps
            m[i, k] -= eps
            num = (TriMesh(p, mesh.faces).face_areas.sum() - TriMesh(m, mesh.faces).face_areas.sum()) / (2 * eps)
            assert g[i, k] == pytest.approx(num, rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("name", ["catenoid", "enneper"])
def test_pinkall_polthier_reaches_a_discrete_minimal_surface_with_the_boundary_fixed(name):
    s = minimal_sample(name, 12)
    pp, steps = pinkall_polthier(s.mesh, iterations=300)
    inner = ~s.mesh.boundary_vertex_mask
    before = np.max(np.linalg.norm(mean_curvature_normal(s.mesh), axis=1)[inner])
    after = np.max(np.linalg.norm(mean_curvature_normal(pp), axis=1)[inner])
    assert after < before / 20, (before, after, steps)
    np.testing.assert_array_equal(pp.vertices[~inner], s.mesh.vertices[~inner])
    assert pp.face_areas.sum() <= s.mesh.face_areas.sum()  # area minimisation


def test_pinkall_polthier_needs_a_boundary():
    with pytest.raises(ValueError, match="boundary"):
        pinkall_polthier(S.icosphere_mesh(1))


def test_analyze_minimal_reads_the_file_normals_and_reports_bad_requests(tmp_path):
    from congviz.core.analysis import AnalysisError
    from congviz.core.io.writers import write_obj

    s = minimal_sample("catenoid", 10)
    path = write_obj(tmp_path / "c.obj", s.mesh.vertices, s.mesh.faces, s.normals)
    r = analyze_minimal(path)
    assert r.normals_source == "file" and r.summary()["found"]
    bare = write_obj(tmp_path / "b.obj", s.mesh.vertices, s.mesh.faces)
    assert analyze_minimal(bare).normals_source == "jet"
    with pytest.raises(AnalysisError, match="no vertex normals"):
        analyze_minimal(bare, normals="file")
    with pytest.raises(AnalysisError, match="mu must be"):
        analyze_minimal(path, mu=-1.0)
