"""The optimisation into a normal congruence (Sect. 5) and the accuracy of its face curvatures.

Accuracy is relative RMS error over faces, relative to max |true value| (docs/accuracy.md), against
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
    """Constant fields satisfy Eq. 7*: with μ = 0 the normals leave the surface (why the proximity term is there)."""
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
    # a given μ: the optimiser's result as it is, its flips reported
    res = analyze(S.icosphere_mesh(2), normality=3, regularization=100.0)
    assert res.n_flipped == 5
    assert any("flipped" in w for w in res.warnings)
    # the default run's turn guard holds them: no normal ends turned by more than 90°
    res = analyze(S.icosphere_mesh(2), normality=3)
    assert res.n_flipped == 0 and res.guarded_vertices >= 5 and not any("flipped" in w for w in res.warnings)
    assert np.all(np.einsum("ij,ij->i", res.normals, res.normals_initial) > 0)


def test_boundary_mask_none_keeps_the_boundary_of_the_faces_fixed():
    """``boundary_mask=None`` means the faces' own boundary, not a free boundary."""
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


# -- exact normality: minimum-norm Gauss-Newton onto r = 0 ------------------------------

@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("move", [False, True])
def test_projection_jacobian_matches_finite_differences(version, move):
    from congviz.core.linalg import tangent_bases
    from congviz.core.normality import unique_edges
    from congviz.core.optimize import _projection_jacobian

    rng = np.random.default_rng(7)
    m = S.icosphere_mesh(1)
    a = m.vertices + 0.05 * rng.standard_normal(m.vertices.shape)
    e = m.vertices + 0.2 * rng.standard_normal(m.vertices.shape)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    f, edges, V = m.faces, unique_edges(m.faces), m.n_vertices
    free = np.setdiff1d(np.arange(V), [0, 5])  # two fixed vertices: their columns are absent
    free_index = np.full(V, -1)
    free_index[free] = np.arange(free.size)
    w = 2.5
    J, T = _projection_jacobian(a, f, e, version, edges, free, free_index, move, w, {})
    np.testing.assert_allclose(T, tangent_bases(e))
    n = free.size

    def res(q):
        ee, aa = e.copy(), a.copy()
        moved = e[free] + np.einsum("vk,vkd->vd", q[: 2 * n].reshape(-1, 2), T[free])
        ee[free] = moved / np.linalg.norm(moved, axis=1, keepdims=True)
        if move:
            aa[free] += q[2 * n:].reshape(-1, 3) / w
        return normality_residuals(aa, f, ee, version, edges)

    q0 = np.zeros(J.shape[1])
    assert J.shape == (len(res(q0)), (5 if move else 2) * n)
    h = 1e-6
    fd = np.stack([(res(q0 + h * np.eye(q0.size)[k]) - res(q0 - h * np.eye(q0.size)[k])) / (2 * h)
                   for k in range(q0.size)], axis=1)
    np.testing.assert_allclose(J.toarray(), fd, atol=1e-7, rtol=1e-6)


@pytest.mark.slow
def test_regular_torus_jacobian_has_null_directions_that_carry_the_residual():
    """Why the normals alone cannot be exact on a torus: F = 2V equations for 2V tangent unknowns, and at
    the exact surface normals J has four null directions (Σ r ≡ 0 and three more on the even grid) in
    which r has 5-30 % of its norm: no first-order correction removes it."""
    from congviz.core.linalg import tangent_bases
    from congviz.core.normality import unique_edges
    from congviz.core.optimize import _projection_jacobian

    m = S.torus_mesh(20, 10)
    a = m.vertices / m.mean_edge_length
    e = S.torus().normal(m.vertices)
    e *= np.sign(np.sum(e * vertex_normals(m, "area")))
    V = m.n_vertices
    J, _ = _projection_jacobian(a, m.faces, e, 2, unique_edges(m.faces), np.arange(V), np.arange(V), False, 1.0, {})
    assert J.shape == (2 * V, 2 * V)
    U, s, _ = np.linalg.svd(J.toarray())
    assert np.all(s[-4:] < 1e-12 * s[0]) and s[-5] > 1e-6 * s[0]
    r = normality_residuals(a, m.faces, e, 2)
    share = np.linalg.norm(U[:, -4:].T @ r) / np.linalg.norm(r)
    assert share > 0.05
    assert tangent_bases(e).shape == (V, 2, 3)


def _relative(an):
    from congviz.core.normality import relative_residuals

    return relative_residuals(an.mesh.vertices / an.mesh.mean_edge_length, an.mesh.faces, an.normals,
                              an.settings.normality)


def test_exact_normality_on_the_icosphere_needs_the_normals_alone():
    from congviz.core.focal import NORMAL_TOL

    m = S.icosphere_mesh(3)
    before = analyze(m, regularization=1e-4, patch="face")  # the proximity solution alone, without the projection
    assert _relative(before).max() > NORMAL_TOL
    an = analyze(m, exact_normality=True)
    rel = _relative(an)
    assert rel.max() <= 1e-7 and an.summary()["faces_normal"] == 1.0
    assert an.vertices_initial is None and not any("exact normality" in w for w in an.warnings)
    assert an.normal_turn.max() < 1.0
    Ht, Kt = S.sphere().curvature(S.sphere().project(m.face_barycenters))
    for q, truth in (("H", Ht), ("K", Kt)):  # exactness costs no accuracy here (per-face patch, 1280 faces:
        err, err0 = (S.relative_rms_error(getattr(x, q), truth) for x in (an, before))  # H ~0.5 %, K ~1 %)
        assert err < 1.05 * err0 and err < 0.015


@pytest.mark.slow
def test_exact_normality_gives_orthogonal_principal_trihedra_on_the_ellipsoid():
    from congviz.core.focal import NORMAL_TOL, TRIHEDRON_TOL, face_geometry

    m = S.ellipsoid_mesh(3)
    an = analyze(m, exact_normality=True)
    assert an.summary()["faces_normal"] == 1.0
    fgs = [face_geometry(an.mesh.vertices, an.mesh.faces, an.normals, f) for f in range(0, m.n_faces, 9)]
    assert all(fg.eq6_relative <= NORMAL_TOL for fg in fgs)
    ok = [fg.trihedron_exists for fg in fgs if not fg.umbilic]
    assert len(ok) > 100 and all(ok)
    assert all(fg.trihedron_orthogonality <= TRIHEDRON_TOL for fg in fgs if fg.trihedron_exists)


@pytest.mark.parametrize("version", [1, 2, 3])
def test_exact_normality_on_the_torus_moves_the_vertices_and_says_so(version):
    m = S.torus_mesh(48, 24)
    an = analyze(m, exact_normality=True, normality=version)
    rel = _relative(an)
    assert rel.max() <= 1e-7
    assert an.vertices_initial is not None
    d = an.displacement_stats()
    # Eq. 11: E = 3V rows, more to move (from the grid's symmetric jet normals ~0.4 edge lengths)
    assert 0 < d["max_edge"] < (0.5 if version == 3 else 0.1)
    notes = [w for w in an.warnings if "exact normality" in w]
    assert len(notes) == 1 and "normals alone cannot" in notes[0] and "vertices moved" in notes[0]
    assert np.all(np.isfinite(an.H)) and np.all(np.isfinite(an.K))


def test_exact_normality_that_cannot_be_reached_says_how_far_it_got():
    from congviz.core.optimize import exact_normal_congruence

    m = S.torus_mesh(48, 24)
    mu = analyze(m, regularization=1e-4, patch="face")
    ex = exact_normal_congruence(m, mu.normals, allow_moving=False)
    assert not ex.reached and ex.vertices is None and len(ex.attempts) == 1
    p = ex.chosen
    assert p.relative_max > 1e-4 and p.reason
    assert "not reached" in ex.message and f"{p.relative_max:.2g}" in ex.message and "normals alone" in ex.message


def test_projection_polls_cancel_and_keeps_unit_normals():
    from congviz.core.optimize import project_to_normality

    m = S.icosphere_mesh(2)
    e0 = vertex_normals(m, "area")
    ev = threading.Event()
    ev.set()
    p = project_to_normality(m, e0, cancel=ev)
    assert p.cancelled and p.iterations == 0
    np.testing.assert_allclose(p.normals, e0 / np.linalg.norm(e0, axis=1, keepdims=True))
    p = project_to_normality(m, e0, tolerance=1e-9)
    assert p.reached and p.relative_max <= 1e-9 and p.c < 1e-20 * max(p.c_initial, 1.0)
    np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-14)
    with pytest.raises(ValueError):
        project_to_normality(m, e0, version=4)


def test_eq11_on_fixed_boundary_edges_is_out_of_reach_and_said_so():
    """Version 3 with fixed boundary normals: the residual of an edge between two boundary vertices
    depends on fixed data only. The rest reaches the tolerance (moving vertices); the message names the
    faces and the way out (--free-boundary), which then reaches every face."""
    from congviz.core.optimize import exact_normal_congruence

    m = S.saddle_mesh(12)
    mu = analyze(m, regularization=1e-4, patch="face", normality=3)
    ex = exact_normal_congruence(m, mu.normals, version=3)
    nb = int(m.boundary_vertex_mask.sum())
    assert not ex.reached and ex.chosen.moved_vertices and ex.chosen.pinned_faces == nb
    assert ex.chosen.faces_reached >= 1 - nb / m.n_faces - 1e-12
    assert "--free-boundary" in ex.message and "not reached" in ex.message
    free = exact_normal_congruence(m, mu.normals, version=3, free_boundary=True)
    assert free.reached and free.chosen.pinned_faces == 0


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("case", ["irregular-ellipsoid", "saddle-fixed", "saddle-free"])
def test_matrix_free_and_assembled_solves_reach_the_same_normals(monkeypatch, version, case):
    """The CG prediction only chooses how the Gauss-Newton systems are applied: at μ = 100 through
    D and the tangent bases in the mesh's order, at μ = 1e-3 assembled in bandwidth order; forcing
    the other way gives the same normals: to round-off at μ = 100; at μ = 1e-3 to the tolerance of the
    inexact CG solves (other unknown order, other round-off over hundreds of CG iterations)."""
    from congviz.core import optimize

    mesh = S.irregular_ellipsoid_mesh(900) if case == "irregular-ellipsoid" else S.saddle_mesh(16)
    e0 = vertex_normals(mesh, "area")
    calls = {"free": 0, "order": 0}
    for name, key in (("_TangentNormalMatrix", "free"), ("_bandwidth_order", "order")):
        inner = getattr(optimize, name)

        def spy(*a, _inner=inner, _key=key, **k):
            calls[_key] += 1
            return _inner(*a, **k)

        monkeypatch.setattr(optimize, name, spy)

    def run(mu):
        return optimize.optimize_normals(mesh.vertices, mesh.faces, e0, version=version, regularization=mu,
                                         free_boundary=case == "saddle-free", boundary_mask=mesh.boundary_vertex_mask)

    for mu, forced, tol in ((100.0, -1.0, 1e-13), (1e-3, float("inf"), 1e-3)):
        calls.update(free=0, order=0)
        ref = run(mu)
        assert (calls["free"] > 0) == (mu == 100.0) and (calls["order"] > 0) == (mu == 1e-3), calls
        monkeypatch.setattr(optimize, "ORDER_FROM_CG", forced)
        calls.update(free=0, order=0)
        other = run(mu)
        assert (calls["free"] > 0) == (mu != 100.0) and (calls["order"] > 0) == (mu != 1e-3), calls
        monkeypatch.setattr(optimize, "ORDER_FROM_CG", 30)
        assert ref.converged and other.converged and ref.iterations == other.iterations
        np.testing.assert_allclose(other.normals, ref.normals, rtol=0, atol=tol)
        phi = [r.c + mu * np.sum((r.normals - e0) ** 2) for r in (ref, other)]
        assert phi[1] == pytest.approx(phi[0], rel=1e-12 if mu == 100.0 else 1e-5)
        assert ref.c < ref.c_initial and ref.n < 1e-20


def test_regularization_per_vertex_generalises_the_scalar():
    m = S.irregular_torus_mesh(800)
    rng = np.random.default_rng(1)
    e0 = m.area_weighted_normals + 0.1 * rng.normal(size=(m.n_vertices, 3))
    for mu in (1e-3, 1.0):
        a = optimize_normals(m.vertices, m.faces, e0, regularization=mu)
        b = optimize_normals(m.vertices, m.faces, e0, regularization=np.full(m.n_vertices, mu))
        assert a.iterations == b.iterations
        np.testing.assert_allclose(b.normals, a.normals, atol=1e-12)
    # a strong pull on every other vertex holds those normals near e0, the weak one lets the rest turn
    w = np.where(np.arange(m.n_vertices) % 2 == 0, 1e-3, 100.0)
    c = optimize_normals(m.vertices, m.faces, e0, regularization=w)
    e0n = e0 / np.linalg.norm(e0, axis=1, keepdims=True)
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", c.normals, e0n), -1, 1)))
    assert c.converged and turn[1::2].mean() < 0.1 * turn[::2].mean()
    with pytest.raises(ValueError, match="per vertex"):
        optimize_normals(m.vertices, m.faces, e0, regularization=np.ones(3))
    with pytest.raises(ValueError, match=">= 0"):
        optimize_normals(m.vertices, m.faces, e0, regularization=-w)


def test_a_warm_start_at_the_minimiser_stops_at_once():
    m = S.irregular_ellipsoid_mesh(600, seed=3)
    rng = np.random.default_rng(2)
    e0 = m.area_weighted_normals + 0.05 * rng.normal(size=(m.n_vertices, 3))
    a = optimize_normals(m.vertices, m.faces, e0, regularization=1e-2)
    b = optimize_normals(m.vertices, m.faces, e0, regularization=1e-2, start=a.normals)
    assert a.converged and b.converged and b.iterations <= 1
    np.testing.assert_allclose(b.normals, a.normals, atol=1e-4)
    assert b.c_initial == pytest.approx(a.c_initial)  # c of e0, not of the start


def test_max_turn_stops_the_normals_that_would_turn_over_at_the_limit():
    from congviz.core.noise import add_noise
    from congviz.core.normals import vertex_normals

    m = add_noise(S.irregular_torus_mesh(1500, seed=2), vertex_sigma=0.3, seed=4)[0]
    e0 = vertex_normals(m, "jet")
    free = optimize_normals(m.vertices, m.faces, e0, regularization=1e-2)
    held = optimize_normals(m.vertices, m.faces, e0, regularization=1e-2, max_turn=60.0)

    def turn(r):
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", r.normals, e0), -1, 1)))

    assert turn(free).max() > 90.0  # weak proximity: normality alone turns some normals over
    assert turn(held).max() <= 60.0 + 1e-6 and held.held.any() and not held.flipped.any()
    assert held.converged
    assert free.held is None
    # the held normals are the ones that would turn past the limit, and they end on it
    assert np.count_nonzero(held.held) < 0.5 * m.n_vertices
    assert np.all(turn(held)[held.held] > 58.0)


@pytest.mark.parametrize("planar", [True, False], ids=["planar", "interleaved"])
def test_the_cap_term_gathered_at_its_vertices_gives_the_full_sums(planar):
    # the rank-1 blocks of the normals on the turn limit, applied where w ≠ 0 only: the numbers of the
    # same term formed over every vertex
    from congviz.core.optimize import _Rank1Added

    rng = np.random.default_rng(3)
    n = 500

    class Diagonal:
        shape = (2 * n, 2 * n)
        b00, b01, b11 = np.ones(n), np.zeros(n), np.ones(n)

        def __matmul__(self, p):
            return 2.0 * p

    w = np.where(rng.random(n) < 0.1, 1e3, 0.0)
    u1, u2 = rng.standard_normal(n), rng.standard_normal(n)
    A = _Rank1Added(Diagonal(), w, u1, u2, planar)
    p = rng.standard_normal(2 * n)
    ref = 2.0 * p
    if planar:
        s = w * (u1 * p[:n] + u2 * p[n:])
        ref[:n] += s * u1
        ref[n:] += s * u2
    else:
        s = w * (u1 * p[0::2] + u2 * p[1::2])
        ref[0::2] += s * u1
        ref[1::2] += s * u2
    assert np.array_equal(A @ p, ref)
    assert np.array_equal(A.A.b00, 1.0 + w * u1 * u1) and np.array_equal(A.A.b01, w * u1 * u2)
