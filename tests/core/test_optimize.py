"""The optimisation into a normal congruence (Sect. 5) and the accuracy of its face curvatures.

Accuracy is relative RMS error over faces, relative to max |true value| (docs/benchmarks.md), against
the analytic surfaces at the barycenters projected onto the surface.
"""

import threading
from pathlib import Path

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.analysis import analyze
from congviz.core.curvature import face_curvatures
from congviz.core.normality import normality_residuals
from congviz.core.normals import vertex_normals
from congviz.core.optimize import optimize_normals


def _errors(mesh, surf, normals, mask=None):
    x = surf.project(mesh.face_barycenters)
    Ht, Kt = surf.curvature(x)
    c = face_curvatures(mesh.vertices, mesh.faces, normals, 2)
    return 100 * S.relative_rms_error(c.H, Ht, mask), 100 * S.relative_rms_error(c.K, Kt, mask)


def _optimised(mesh, **kw):
    e0 = vertex_normals(mesh, "area")
    return optimize_normals(mesh.vertices, mesh.faces, e0, boundary_mask=mesh.boundary_vertex_mask, **kw)


CASES = {
    # name: (coarse mesh, fine mesh, surface, (H tol %, K tol %) on the fine mesh)
    "sphere": (lambda: S.icosphere_mesh(3), lambda: S.icosphere_mesh(4), S.sphere(), (0.2, 0.2)),
    "ellipsoid": (lambda: S.ellipsoid_mesh(3), lambda: S.ellipsoid_mesh(4), S.ellipsoid(), (1.0, 1.5)),
    "torus": (lambda: S.torus_mesh(56, 28), lambda: S.torus_mesh(110, 55), S.torus(), (3.0, 4.0)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_version2_curvatures_match_analytic_and_converge(name):
    coarse, fine, surf, (tol_h, tol_k) = CASES[name]
    errs = []
    for make in (coarse, fine):
        m = make()
        rep = _optimised(m)
        assert rep.converged and not rep.cancelled
        assert rep.c < rep.c_initial
        errs.append(_errors(m, surf, rep.normals))
    (h0, k0), (h1, k1) = errs
    print(f"{name}: H {h0:.3f}% -> {h1:.3f}%, K {k0:.3f}% -> {k1:.3f}%")
    assert h1 < tol_h and k1 < tol_k
    assert h1 < h0 and k1 < k0


def test_saddle_patch_converges_away_from_the_boundary():
    surf = S.saddle()
    errs = []
    for n in (16, 32):
        m = S.saddle_mesh(n)
        inner = np.all(np.abs(m.face_barycenters[:, :2]) < 0.6, axis=1)
        rep = _optimised(m)
        # boundary normals are fixed by default
        bd = m.boundary_vertex_mask
        np.testing.assert_array_equal(rep.normals[bd], vertex_normals(m, "area")[bd])
        errs.append(_errors(m, surf, rep.normals, inner))
    (h0, k0), (h1, k1) = errs
    assert k1 < 1.5 and k1 < 0.6 * k0
    assert h1 < 0.6 * h0


def test_unit_length_is_exact_and_residual_drops():
    m = S.torus_mesh(40, 20)
    rep = _optimised(m)
    assert rep.n < 1e-20
    np.testing.assert_allclose(np.linalg.norm(rep.normals, axis=1), 1.0, atol=1e-13)
    assert rep.c < 0.5 * rep.c_initial
    assert len(rep.history) == rep.iterations + 1


def test_no_regularisation_drifts_on_a_torus_and_regularisation_prevents_it():
    """Constant fields satisfy Eq. 7*: with μ = 0 the normals leave the surface (the core issue)."""
    m = S.torus_mesh(40, 20)
    free = _optimised(m, regularization=0.0, max_iterations=60)
    reg = _optimised(m)
    fn_angle = lambda e: np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", e, vertex_normals(m)), -1, 1))).mean()  # noqa: E731
    assert free.c < reg.c
    assert fn_angle(reg.normals) < 2.0
    assert fn_angle(free.normals) > 2 * fn_angle(reg.normals)


@pytest.mark.parametrize("version", [1, 3])
def test_versions_1_and_3_reduce_their_residuals(version):
    m = S.ellipsoid_mesh(2)
    e0 = vertex_normals(m)
    rep = optimize_normals(m.vertices, m.faces, e0, version=version)
    a = m.vertices / m.mean_edge_length
    r = normality_residuals(a, m.faces, rep.normals, version)
    assert rep.c == pytest.approx(float(r @ r), rel=1e-9)
    assert rep.c < 0.5 * rep.c_initial
    assert rep.n < 1e-20


def test_progress_and_cancellation():
    m = S.icosphere_mesh(3)
    e0 = vertex_normals(m)
    seen = []
    rep = optimize_normals(m.vertices, m.faces, e0, progress=seen.append)
    assert [p.iteration for p in seen] == list(range(1, rep.iterations + 1))
    assert all(p.max_iterations == 30 for p in seen)

    ev = threading.Event()
    ev.set()
    rep = optimize_normals(m.vertices, m.faces, e0, cancel=ev)
    assert rep.cancelled and rep.iterations == 0
    np.testing.assert_allclose(rep.normals, e0)

    ev = threading.Event()
    rep = optimize_normals(m.vertices, m.faces, e0, cancel=ev, progress=lambda p: ev.set())
    assert rep.cancelled and rep.iterations == 1


def test_free_boundary_moves_boundary_normals():
    m = S.saddle_mesh(10)
    e0 = vertex_normals(m)
    rep = optimize_normals(m.vertices, m.faces, e0, boundary_mask=m.boundary_vertex_mask, free_boundary=True)
    assert np.abs(rep.normals[m.boundary_vertex_mask] - e0[m.boundary_vertex_mask]).max() > 1e-6


@pytest.mark.parametrize("normals", ["jet", "area"])
def test_analysis_invariant_under_rigid_motion_and_scaling(normals):
    # Irregular points: the default jet-fit normals take the 24 nearest neighbours, and on a
    # symmetric icosphere ties in the distances are broken differently in a rotated frame.
    m = S.irregular_ellipsoid_mesh(700, seed=3) if normals == "jet" else S.ellipsoid_mesh(3)
    q, _ = np.linalg.qr(np.random.default_rng(1).standard_normal((3, 3)))
    q *= np.sign(np.linalg.det(q))
    s = 250.0
    r1 = analyze(m, normals=normals)
    r2 = analyze(m.transformed(scale=s, rotation=q, translation=[10.0, -3.0, 7.0]), normals=normals)
    # equal up to the inexact solves (CG rtol 1e-5, gradient tolerance 1e-4), whose iterates
    # depend on the frame
    tol = 1e-4
    np.testing.assert_allclose(r2.H, r1.H / s, rtol=0, atol=tol * np.abs(r1.H).max() / s)
    np.testing.assert_allclose(r2.K, r1.K / s**2, rtol=0, atol=tol * np.abs(r1.K).max() / s**2)
    np.testing.assert_allclose(r2.beta, r1.beta, atol=1e-3)
    assert r2.residual_c == pytest.approx(r1.residual_c, rel=2e-3)


def test_flipped_normals_are_reported(monkeypatch):
    import congviz.core.analysis as A

    real = A.optimize_normals

    def flipping(*args, **kw):
        rep = real(*args, **kw)
        rep.normals[:5] *= -1
        rep.flipped = np.einsum("ij,ij->i", rep.normals, args[2]) < 0
        return rep

    monkeypatch.setattr(A, "optimize_normals", flipping)
    res = analyze(S.icosphere_mesh(2), normality=3)
    assert res.n_flipped == 5
    assert any("flipped" in w for w in res.warnings)


def test_boundary_mask_none_keeps_the_boundary_of_the_faces_fixed():
    """``boundary_mask=None`` means the faces' own boundary, not a free boundary (issue 16, item 7)."""
    from congviz.core.io import load_mesh
    from congviz.core.normals import vertex_normals

    m, _ = load_mesh(Path(__file__).resolve().parents[2] / "assets" / "saddle.obj")
    e0 = vertex_normals(m, "area")
    b = m.boundary_vertex_mask
    implicit = optimize_normals(m.vertices, m.faces, e0)
    explicit = optimize_normals(m.vertices, m.faces, e0, boundary_mask=b)
    free = optimize_normals(m.vertices, m.faces, e0, free_boundary=True)
    np.testing.assert_array_equal(implicit.normals, explicit.normals)
    np.testing.assert_array_equal(implicit.normals[b], e0[b])
    assert np.abs(free.normals[b] - e0[b]).max() > 1e-6  # freed, they do move
