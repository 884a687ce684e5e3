"""Conjugate gradients, preconditioners and the Gauss-Newton solves of the optimiser (core/linalg.py)."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from congviz.core import linalg as L
from congviz.core import surfaces as S
from congviz.core.curvature import face_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.normals import vertex_normals
from congviz.core.optimize import _NormalMatrix, _reduced_jacobian, optimize_normals


def _spd(n, seed, cond=1e3, sparse=False):
    rng = np.random.default_rng(seed)
    if sparse:
        B = sp.random(n, n, density=4.0 / n, random_state=seed, format="csr")
        return (B @ B.T + sp.eye(n) / cond).tocsr()
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (Q * np.geomspace(1.0, 1.0 / cond, n)) @ Q.T


@given(st.integers(0, 10_000), st.integers(2, 60))
@settings(max_examples=30, deadline=None)
def test_cg_solves_spd_systems(seed, n):
    A = _spd(n, seed)
    b = np.random.default_rng(seed + 1).standard_normal(n)
    res = L.conjugate_gradients(A, b, rtol=1e-10, maxiter=10 * n)
    assert res.converged and not res.indefinite
    assert np.linalg.norm(A @ res.x - b) <= 1e-10 * np.linalg.norm(b) * 1.0001
    np.testing.assert_allclose(res.x, np.linalg.solve(A, b), rtol=0, atol=1e-6 * np.abs(np.linalg.solve(A, b)).max())


def test_cg_warm_start_preconditioner_and_flags():
    A = _spd(300, 3, cond=1e4, sparse=True)
    b = np.random.default_rng(0).standard_normal(300)
    x_ref = np.linalg.solve(A.toarray(), b)
    plain = L.conjugate_gradients(A, b, rtol=1e-9, maxiter=5000)
    jac = L.conjugate_gradients(A, b, lambda r: r / A.diagonal(), rtol=1e-9, maxiter=5000)
    for res in (plain, jac):
        assert res.converged
        np.testing.assert_allclose(res.x, x_ref, atol=1e-6 * np.abs(x_ref).max())
    # the exact solution as a start needs no iteration; a near one needs fewer
    assert L.conjugate_gradients(A, b, x0=x_ref, rtol=1e-6).iterations == 0
    near = L.conjugate_gradients(A, b, x0=x_ref + 1e-6, rtol=1e-9, maxiter=5000)
    assert near.converged and near.iterations < plain.iterations
    # an iteration cap is reported, not hidden
    capped = L.conjugate_gradients(A, b, rtol=1e-12, maxiter=3)
    assert not capped.converged and capped.iterations == 3
    # atol wins over rtol when larger
    loose = L.conjugate_gradients(A, b, rtol=1e-12, atol=0.5 * np.linalg.norm(b), maxiter=5000)
    assert loose.converged and np.linalg.norm(A @ loose.x - b) <= 0.5 * np.linalg.norm(b)


def test_cg_stops_at_negative_curvature_and_callbacks_can_cancel():
    A = np.diag([1.0, 2.0, -3.0])
    res = L.conjugate_gradients(A, np.ones(3), rtol=1e-12)
    assert res.indefinite and not res.converged
    calls = []

    def cb(_x):
        calls.append(1)
        if len(calls) == 2:
            raise L.Cancelled

    with pytest.raises(L.Cancelled):
        L.conjugate_gradients(_spd(50, 1), np.ones(50), rtol=1e-12, callback=cb)
    assert len(calls) == 2


@pytest.mark.parametrize("k", [2, 3, 6])
@given(seed=st.integers(0, 10_000))
@settings(max_examples=15, deadline=None)
def test_block_jacobi_inverts_block_diagonal_matrices(k, seed):
    rng = np.random.default_rng(seed)
    V = 7
    G = rng.standard_normal((V, k, k))
    blocks = np.einsum("vij,vkj->vik", G, G) + 0.1 * np.eye(k)
    apply = L.block_jacobi(blocks)
    x = rng.standard_normal(V * k)
    Bx = np.einsum("vij,vj->vi", blocks, x.reshape(V, k)).reshape(-1)
    np.testing.assert_allclose(apply(Bx), x, rtol=1e-7, atol=1e-9)
    # symmetric positive definite as a preconditioner must be
    y = rng.standard_normal(V * k)
    assert x @ apply(x) > 0
    np.testing.assert_allclose(y @ apply(x), x @ apply(y), rtol=1e-9, atol=1e-12)


def test_tangent_bases_are_orthonormal_and_right_handed():
    rng = np.random.default_rng(5)
    e = rng.standard_normal((500, 3))
    e[:5] = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0.95, 0.1, 0]]  # near the helper switch too
    T = L.tangent_bases(e)
    u = e / np.linalg.norm(e, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("vkd,vld->vkl", T, T), np.broadcast_to(np.eye(2), (500, 2, 2)), atol=1e-14)
    np.testing.assert_allclose(np.einsum("vkd,vd->vk", T, u), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.cross(T[:, 0], T[:, 1]), u, atol=1e-14)


def _irregular_ellipsoid(n=900, seed=2):
    """Random points on an ellipsoid, convex hull (irregular, with slivers)."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    hull = ConvexHull(p)
    faces = hull.simplices.copy()
    # orient outwards
    c = p[faces].mean(axis=1)
    nrm = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    flip = np.einsum("ij,ij->i", nrm, c) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return TriMesh(p * [1.0, 0.8, 0.6], faces)


def _system(mesh, mu, version=2):
    a = mesh.vertices / mesh.mean_edge_length
    e = vertex_normals(mesh, "area")
    V = len(a)
    free_index = np.arange(V)
    J = _reduced_jacobian(a, mesh.faces, e, version, mesh.edges, L.tangent_bases(e), free_index)
    return J, _NormalMatrix(J, mu)


@pytest.mark.parametrize("mu", [1e-3, 1.0, 100.0])
def test_normal_matrix_assembly_blocks_and_cholesky_agree(mu):
    mesh = _irregular_ellipsoid(300)
    J, A = _system(mesh, mu)
    n = J.shape[1]
    dense = (J.T @ J).toarray() + mu * np.eye(n)
    # matrix-free product, diagonal blocks and the assembled lower triangle are the same matrix
    x = np.random.default_rng(0).standard_normal(n)
    np.testing.assert_allclose(A @ x, dense @ x, rtol=1e-12, atol=1e-12)
    d = np.array([dense[2 * v:2 * v + 2, 2 * v:2 * v + 2] for v in range(n // 2)])
    np.testing.assert_allclose(A.blocks(), d, rtol=1e-12, atol=1e-14)
    low = L.normal_matrix_lower(J, mu).tocsr()
    low.sum_duplicates()
    np.testing.assert_allclose(low.toarray(), np.tril(dense), rtol=1e-12, atol=1e-13)
    # the factor solves the system; as a preconditioner CG then needs one or two iterations
    C = A.preconditioner("cholesky")
    np.testing.assert_allclose(dense @ C(x), x, rtol=0, atol=1e-8 * np.abs(x).max() * max(1.0, mu))
    res = L.conjugate_gradients(A, x, C, rtol=1e-10)
    assert res.converged and res.iterations <= 2
    bj = L.conjugate_gradients(A, x, A.preconditioner("block-jacobi"), rtol=1e-10, maxiter=10_000)
    assert bj.converged
    np.testing.assert_allclose(bj.x, res.x, rtol=0, atol=1e-7 * np.abs(res.x).max())


def test_normal_matrix_lower_with_repeated_columns_in_a_row():
    # two entries of a row in the same column (a fixed vertex mapped onto column 0 with zero data,
    # or a genuine repeat) must add up like J's own sum
    indptr = np.array([0, 4, 8])
    indices = np.array([0, 1, 0, 2, 3, 3, 1, 2])
    data = np.array([1.0, 2.0, 3.0, -1.0, 0.5, 0.25, 2.0, 1.5])
    J = sp.csr_matrix((data, indices, indptr), shape=(2, 4))
    low = L.normal_matrix_lower(J, 0.1).tocsr()
    low.sum_duplicates()
    np.testing.assert_allclose(low.toarray(), np.tril((J.T @ J).toarray() + 0.1 * np.eye(4)), atol=1e-14)


def test_cholesky_honours_a_cancel_request():
    J, A = _system(_irregular_ellipsoid(200), 1e-3)
    with pytest.raises(L.Cancelled):
        L.SparseCholesky(L.normal_matrix_lower(J, A.shift), cancel=lambda: True)


def test_supernodal_cholesky_solves_like_cholespys_factor():
    """CHOLMOD's supernodal factor (through the binding of cholespy's own CHOLMOD) solves the same
    systems as cholespy's simplicial one, to rounding, with duplicate COO entries summed; the structs'
    layout checks pass on the cholespy this project installs."""
    assert L.supernodal_available()
    J, A = _system(_irregular_ellipsoid(400), 1e-3)
    lower = L.normal_matrix_lower(J, A.shift)  # duplicates not summed
    n = J.shape[1]
    dense = (J.T @ J).toarray() + 1e-3 * np.eye(n)
    simplicial, supernodal = L.SparseCholesky(lower), L.SparseCholesky(lower, supernodal=True)
    assert supernodal.supernodal and not simplicial.supernodal
    rng = np.random.default_rng(7)
    for _ in range(3):  # the solves reuse CHOLMOD's vectors: every call gives its own answer
        b = rng.standard_normal(n)
        x = supernodal(b)
        np.testing.assert_allclose(dense @ x, b, rtol=0, atol=1e-9 * np.abs(b).max())
        np.testing.assert_allclose(x, simplicial(b), rtol=0, atol=1e-10 * np.abs(x).max())
    with pytest.raises(L.Cancelled):
        L.SparseCholesky(lower, cancel=lambda: True, supernodal=True)


def test_supernodal_cholesky_refuses_an_indefinite_matrix_and_frees_its_factors():
    import gc
    import weakref

    low = sp.coo_matrix((np.array([1.0, 2.0, 1.0]), (np.array([0, 1, 1]), np.array([0, 0, 1]))), shape=(2, 2))
    with pytest.raises(ValueError, match="positive definite"):
        L.SparseCholesky(low, supernodal=True)
    M = sp.random(300, 300, density=0.02, random_state=np.random.default_rng(1))
    spd = sp.tril(M @ M.T + sp.identity(300)).tocoo()
    f = L.SparseCholesky(spd, supernodal=True)
    gone = weakref.ref(f._solver)
    del f
    gc.collect()
    assert gone() is None


def test_supernodal_analysis_is_reused_for_the_same_pattern_only():
    """:class:`SupernodalAnalysis`: a factor of a matrix with the analysed pattern reuses the ordering and
    the supernodes (the same object) and is the factor of its own values; another pattern gets its own
    analysis; the analysis outlives the factor it came from."""
    import gc

    J, A = _system(_irregular_ellipsoid(400), 1e-3)
    n = J.shape[1]
    first = L.SparseCholesky(L.normal_matrix_lower(J, A.shift), supernodal=True)
    assert isinstance(first.analysis, L.SupernodalAnalysis)
    J2 = J.copy()
    J2.data *= np.random.default_rng(2).uniform(0.5, 2.0, J2.data.size)
    second = L.SparseCholesky(L.normal_matrix_lower(J2, A.shift), supernodal=True, analysis=first.analysis)
    assert second.analysis is first.analysis
    dense2 = (J2.T @ J2).toarray() + 1e-3 * np.eye(n)
    b = np.random.default_rng(3).standard_normal(n)
    np.testing.assert_allclose(dense2 @ second(b), b, rtol=0, atol=1e-9 * np.abs(b).max())
    M = sp.random(n, n, density=0.01, random_state=np.random.default_rng(4))
    other = M @ M.T + sp.identity(n)
    third = L.SparseCholesky(sp.tril(other).tocoo(), supernodal=True, analysis=first.analysis)
    assert third.analysis is not first.analysis
    np.testing.assert_allclose(other @ third(b), b, rtol=0, atol=1e-9 * np.abs(b).max())
    analysis = first.analysis
    del first, second
    gc.collect()
    again = L.SparseCholesky(L.normal_matrix_lower(J2, A.shift), supernodal=True, analysis=analysis)
    assert again.analysis is analysis
    np.testing.assert_allclose(dense2 @ again(b), b, rtol=0, atol=1e-9 * np.abs(b).max())
    assert L.SparseCholesky(L.normal_matrix_lower(J, A.shift)).analysis is None  # simplicial: none


_BLAS_PROBE = """
import ctypes, json, sys
import numpy as np, scipy.sparse as sp
if sys.argv[1] == "cholespy-first":
    import cholespy._cholespy_core  # noqa: F401
from congviz.core import linalg as L
found = L.optimised_blas()
loadable = []
for name in L.OPTIMISED_BLAS:
    try:
        ctypes.CDLL(name)
        loadable.append(name)
    except OSError:
        pass
bound = None
if found:  # CHOLMOD's symbol lookup (the global scope first) finds the loaded library's dgemm_
    address = lambda lib: ctypes.cast(lib.dgemm_, ctypes.c_void_p).value
    bound = address(ctypes.CDLL(None)) == address(ctypes.CDLL(found))
M = sp.random(1500, 1500, density=0.004, random_state=np.random.default_rng(3))
A = (M @ M.T + sp.identity(1500)).tocsr()
f = L.SparseCholesky(sp.tril(A).tocoo(), supernodal=True)
b = np.linspace(-1.0, 1.0, 1500)
x = f(b)
print(json.dumps({"found": found, "loadable": loadable, "bound": bound, "x": x.tolist(),
                  "residual": float(np.abs(A @ x - b).max())}))
"""


def _blas_probe(blas=None, mode="plain"):
    import json
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != L.BLAS_VARIABLE}
    if blas is not None:
        env[L.BLAS_VARIABLE] = blas
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE, mode], capture_output=True, text=True, env=env,
                         timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def test_an_optimised_blas_runs_under_the_supernodal_factor_with_the_same_solves():
    """:func:`optimised_blas`: a system OpenBLAS / MKL, where one loads, is loaded globally before cholespy's
    module and CHOLMOD's BLAS calls bind to it; ``CONGVIZ_BLAS=none`` keeps the reference BLAS; both
    factors solve the same system to rounding; a ``CONGVIZ_BLAS`` that does not load is one warning and the
    reference BLAS; with cholespy imported first nothing is loaded."""
    plain, _ = _blas_probe()
    reference, _ = _blas_probe("none")
    assert reference["found"] is None
    if plain["loadable"]:
        assert plain["found"] == plain["loadable"][0] and plain["bound"] is True
    else:
        assert plain["found"] is None
    for run in (plain, reference):
        assert run["residual"] < 1e-10
    np.testing.assert_allclose(plain["x"], reference["x"], rtol=1e-10, atol=1e-12)
    bad, err = _blas_probe("/no/such/libblas.so")
    assert bad["found"] is None and bad["residual"] < 1e-10
    lines = [ln for ln in err.splitlines() if "CONGVIZ_BLAS=/no/such/libblas.so" in ln]
    assert len(lines) == 1 and "reference BLAS" in lines[0]
    late, _ = _blas_probe(mode="cholespy-first")
    assert late["found"] is None and late["residual"] < 1e-10


def _reference(mesh, e0, mu, version=2):
    """The minimiser to a far tighter tolerance, with exact (Cholesky) Gauss-Newton solves."""
    return optimize_normals(mesh.vertices, mesh.faces, e0, version=version, regularization=mu,
                            boundary_mask=mesh.boundary_vertex_mask, gradient_tolerance=1e-10, tolerance=0.0,
                            max_iterations=300, solver_rtol=1e-12, preconditioner="cholesky")


@pytest.mark.parametrize("mu", [1e-3, 1e-1, 10.0, 100.0])
@pytest.mark.parametrize("make", ["irregular-ellipsoid", "torus", "saddle"])
def test_default_solve_reaches_the_reference_minimiser(make, mu):
    mesh = {"irregular-ellipsoid": lambda: _irregular_ellipsoid(700), "torus": lambda: S.torus_mesh(30, 15),
            "saddle": lambda: S.saddle_mesh(14)}[make]()
    e0 = vertex_normals(mesh, "area")
    ref = _reference(mesh, e0, mu)
    assert ref.converged and ref.iterations < 300
    rep = optimize_normals(mesh.vertices, mesh.faces, e0, regularization=mu, boundary_mask=mesh.boundary_vertex_mask)
    assert rep.converged and rep.iterations < 30 and rep.cg_iterations > 0
    ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", rep.normals, ref.normals), -1, 1)))
    H = face_curvatures(mesh.vertices, mesh.faces, rep.normals, 2).H
    Hr = face_curvatures(mesh.vertices, mesh.faces, ref.normals, 2).H
    dH = np.sqrt(np.mean((H - Hr) ** 2) / np.mean(Hr ** 2))
    phi = rep.c + mu * np.sum((rep.normals - e0) ** 2)
    phi_ref = ref.c + mu * np.sum((ref.normals - e0) ** 2)
    print(f"{make} mu={mu}: {rep.iterations} GN steps, {rep.cg_iterations} CG; angle to reference max "
          f"{ang.max():.1e} deg, H {dH:.1e}, objective +{(phi - phi_ref) / phi_ref:.1e}")
    assert phi >= phi_ref * (1 - 1e-12)  # the reference is the minimum
    assert (phi - phi_ref) <= 1e-4 * phi_ref
    assert dH < 5e-3 and ang.max() < 0.5


def test_riemannian_hessian_at_large_mu_needs_no_more_steps_and_reaches_the_minimiser():
    # the sphere-curvature term matters when μ dominates: plain Gauss-Newton then converges linearly
    mesh = _irregular_ellipsoid(1500, seed=7)
    e0 = vertex_normals(mesh, "area")
    ref = _reference(mesh, e0, 100.0)
    out = {}
    for hessian in ("gauss-newton", "riemannian"):
        rep = optimize_normals(mesh.vertices, mesh.faces, e0, regularization=100.0, hessian=hessian)
        assert rep.converged
        out[hessian] = (rep.iterations, np.abs(rep.normals - ref.normals).max())
    print(out)
    assert out["riemannian"][0] <= out["gauss-newton"][0]
    assert out["riemannian"][1] < 1e-5 and out["gauss-newton"][1] < 1e-5  # both at the minimiser
    with pytest.raises(ValueError, match="hessian"):
        optimize_normals(mesh.vertices, mesh.faces, e0, hessian="newton")
    with pytest.raises(ValueError, match="preconditioner"):
        optimize_normals(mesh.vertices, mesh.faces, e0, preconditioner="amg")


@pytest.mark.parametrize("version", [2, 3])
def test_linear_jacobian_equals_the_normality_jacobians(version):
    from congviz.core.normality import jacobian_v2, jacobian_v3, residual_coefficients
    from congviz.core.optimize import _linear_jacobian

    mesh = _irregular_ellipsoid(200)
    a, e = mesh.vertices, vertex_normals(mesh, "area")
    idx, coeff = residual_coefficients(a, mesh.faces, e, version, mesh.edges)
    D = _linear_jacobian(idx, coeff, mesh.n_vertices)
    ref = jacobian_v2(a, mesh.faces) if version == 2 else jacobian_v3(a, mesh.edges, mesh.n_vertices)
    assert D.shape == ref.shape
    np.testing.assert_allclose(D.toarray(), ref.toarray(), rtol=0, atol=1e-15)


def _frame_setup(mesh, version, scrambled_slots=False):
    """Scaled vertices, area normals, tangent bases, the free vertices in slot order and their index."""
    a = mesh.vertices / mesh.mean_edge_length
    e = vertex_normals(mesh, "area")
    V = len(a)
    free = np.flatnonzero(~mesh.boundary_vertex_mask)
    slots = np.random.default_rng(version).permutation(free) if scrambled_slots else free
    free_index = np.full(V, -1, dtype=np.int64)
    free_index[slots] = np.arange(slots.size)
    return a, e, L.tangent_bases(e), slots, free_index


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("open_mesh", [False, True])
def test_matrix_free_normal_matrix_equals_the_assembled_one(version, open_mesh):
    from congviz.core.normality import residual_coefficients
    from congviz.core.optimize import _linear_jacobian, _TangentNormalMatrix, _vertex_moments

    # closed: every vertex free in the mesh's order (no gathers); open: fixed boundary, scrambled slots
    mesh = S.saddle_mesh(12) if open_mesh else _irregular_ellipsoid(300)
    a, e, T, slots, free_index = _frame_setup(mesh, version, scrambled_slots=open_mesh)
    V, n = len(a), slots.size
    J = _reduced_jacobian(a, mesh.faces, e, version, mesh.edges, T, free_index)
    idx, coeff = residual_coefficients(a, mesh.faces, e, version, mesh.edges)
    D = _linear_jacobian(idx, coeff, V)
    Dp = _linear_jacobian(idx, coeff, V, planar=True)
    # the planar D is D with its columns 3i + d moved to i + d·V
    perm = (3 * np.arange(V)[None, :] + np.arange(3)[:, None]).reshape(-1)
    np.testing.assert_array_equal(Dp.toarray(), D.toarray()[:, perm])
    # J = D · blockdiag(T_vᵀ) on the free columns
    B = sp.lil_matrix((3 * V, 2 * n))
    for s, v in enumerate(slots):
        B[3 * v:3 * v + 3, 2 * s:2 * s + 2] = T[v].T
    np.testing.assert_allclose(J.toarray(), (D @ B.tocsr()).toarray(), rtol=0, atol=1e-14)
    # the same frames planar give the same J
    F = L.tangent_frames(e.T)
    np.testing.assert_array_equal(F, T.transpose(1, 2, 0))
    Jf = _reduced_jacobian(a, mesh.faces, e, version, mesh.edges, None, free_index, frames=F)
    np.testing.assert_array_equal(Jf.toarray(), J.toarray())
    shift = np.random.default_rng(1).uniform(0.5, 2.0, 2 * n)  # interleaved (x_1, x_2 per vertex)
    planar = np.concatenate([shift[0::2], shift[1::2]])
    A = _NormalMatrix(J, shift)
    Fm = _TangentNormalMatrix(Dp, F[:, :, slots], None if not open_mesh else slots,
                              tuple(m[slots] for m in _vertex_moments(idx, coeff, V)), planar)
    x = np.random.default_rng(2).standard_normal(2 * n)
    ref = A @ x
    got = Fm @ np.concatenate([x[0::2], x[1::2]])
    np.testing.assert_allclose(np.stack([got[:n], got[n:]], 1).reshape(-1), ref, rtol=0,
                               atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(Fm.blocks(), A.blocks(), rtol=0, atol=1e-12 * np.abs(A.blocks()).max())
    assert Fm.mean_diagonal() == pytest.approx(A.mean_diagonal(), rel=1e-12)
    w = np.arange(n, dtype=float)
    np.testing.assert_array_equal(A.vertex_shift(w)[0::2], w)
    np.testing.assert_array_equal(Fm.vertex_shift(w)[n:], w)
    # the planar block-Jacobi preconditioner is the interleaved one, reordered
    y = A.preconditioner("block-jacobi")(x)
    yp = Fm.preconditioner("block-jacobi")(np.concatenate([x[0::2], x[1::2]]))
    np.testing.assert_allclose(np.stack([yp[:n], yp[n:]], 1).reshape(-1), y, rtol=0, atol=1e-12 * np.abs(y).max())
    with pytest.raises(ValueError, match="block-Jacobi"):
        Fm.preconditioner("cholesky")


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("make", ["irregular-ellipsoid", "torus"])
def test_cg_prediction_bounds_the_spectrum_and_the_plain_cg_iterations(version, make):
    from congviz.core.normality import residual_coefficients
    from congviz.core.optimize import _predicted_cg_iterations, _vertex_moments

    mesh = _irregular_ellipsoid(300) if make == "irregular-ellipsoid" else S.torus_mesh(20, 10)
    a, e, T, slots, free_index = _frame_setup(mesh, version)
    J = _reduced_jacobian(a, mesh.faces, e, version, mesh.edges, T, free_index)
    idx, coeff = residual_coefficients(a, mesh.faces, e, version, mesh.edges)
    moments = _vertex_moments(idx, coeff, len(a))
    JJ = (J.T @ J).toarray()
    lam = np.linalg.eigvalsh(JJ).max()
    bound = idx.shape[1] * float((moments[0] + moments[1] + moments[2]).max())
    assert lam <= bound * (1 + 1e-12)  # λ_max(JᵀJ) ≤ C · max tr S_v
    assert bound < 3.0 * lam  # and not a vacuous bound (measured: 1.8-2.3x)
    fixed = np.zeros(len(a), dtype=bool)
    previous = 0.0
    for mu in (100.0, 10.0, 1.0, 0.1):
        predicted = _predicted_cg_iterations(moments, idx.shape[1], fixed, mu, 1e-5)
        for seed in range(3):
            b = np.random.default_rng(seed).standard_normal(len(JJ))
            res = L.conjugate_gradients(JJ + mu * np.eye(len(JJ)), b, rtol=1e-5)
            assert res.converged and res.iterations <= predicted, (mu, res.iterations, predicted)
        assert predicted > previous  # more iterations as μ drops
        previous = predicted
    assert _predicted_cg_iterations(moments, idx.shape[1], fixed, 0.0, 1e-5) == float("inf")


def test_planar_tangent_coordinates_round_trip_and_equal_the_bases_products():
    from congviz.core.optimize import _planar_from_tangent, _planar_tangent

    rng = np.random.default_rng(4)
    T = L.tangent_bases(rng.standard_normal((200, 3)))
    F = T.transpose(1, 2, 0).copy()
    X = rng.standard_normal((200, 3))
    x = _planar_tangent(F, X.T.copy())
    np.testing.assert_allclose(x, np.einsum("vkd,vd->kv", T, X).reshape(-1), rtol=0, atol=1e-15)
    back = _planar_from_tangent(F, x).T
    np.testing.assert_allclose(back, np.einsum("kv,vkd->vd", x.reshape(2, -1), T), rtol=0, atol=1e-15)
    # back and forth is the projection onto the tangent planes
    u = np.cross(T[:, 0], T[:, 1])
    np.testing.assert_allclose(back, X - np.einsum("vd,vd->v", X, u)[:, None] * u, rtol=0, atol=1e-14)


def test_tangent_bases_keep_their_helper_axis_and_scale_free_input():
    rng = np.random.default_rng(8)
    e = rng.standard_normal((400, 3)) * rng.uniform(0.1, 10.0, (400, 1))
    T = L.tangent_bases(e)
    u = e / np.linalg.norm(e, axis=1, keepdims=True)
    near_x = np.abs(u[:, 0]) >= 0.9
    # t1 = normalize(e × helper): orthogonal to x̂ unless e is near x̂, then to ŷ
    np.testing.assert_allclose(T[~near_x, 0, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(T[near_x, 0, 1], 0.0, atol=1e-15)
    ref = np.cross(u, np.where(near_x[:, None], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]))
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    np.testing.assert_allclose(T[:, 0], ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(T[:, 1], np.cross(u, ref), rtol=0, atol=1e-15)


def test_polling_runs_the_step_and_stops_on_a_cancel_while_it_runs():
    """``polling`` returns the step's value or its exception; a cancel set while the step is still
    running raises ``Cancelled`` before the step ends (the step is then left to finish)."""
    import threading

    from congviz.core.linalg import Cancelled, polling

    assert polling(lambda: 41 + 1, None) == 42
    assert polling(lambda: 41 + 1, threading.Event()) == 42
    with pytest.raises(ZeroDivisionError):
        polling(lambda: 1 / 0, threading.Event())
    release, polls = threading.Event(), []

    def cancel():
        polls.append(release.is_set())
        return len(polls) >= 3

    with pytest.raises(Cancelled):
        polling(lambda: release.wait(30), cancel, "step")
    assert not any(polls)  # every poll came while the step was still running
    release.set()
    stopped = threading.Event()
    stopped.set()
    with pytest.raises(Cancelled):  # a cancel set before the step: it does not start
        polling(lambda: pytest.fail("ran"), stopped)


def test_a_cancelled_steps_thread_can_be_waited_for():
    """After a cancel the step's helper thread runs on; ``wait_for_steps`` returns once it ended."""
    import threading

    from congviz.core import linalg
    from congviz.core.linalg import Cancelled, polling, wait_for_steps

    started, release, ended = threading.Event(), threading.Event(), threading.Event()

    def step():
        started.set()
        release.wait(30)
        ended.set()

    with pytest.raises(Cancelled):
        polling(step, started.is_set)
    assert not ended.is_set() and linalg._STEPS
    release.set()
    wait_for_steps(30)
    assert ended.is_set() and not linalg._STEPS


def test_waiting_for_steps_while_other_threads_start_theirs():
    """``wait_for_steps`` never meets a listed step that has not started (a race the app's monkey hit:
    one worker ending while another starts a step)."""
    import threading

    from congviz.core.linalg import polling, wait_for_steps

    errors, stop = [], threading.Event()

    def starter():
        try:
            for _ in range(200):
                polling(lambda: sum(range(200)), threading.Event())
        except BaseException as exc:  # noqa: BLE001
            errors.append(exc)

    def waiter():
        try:
            while not stop.is_set():
                wait_for_steps(5)
        except BaseException as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=starter) for _ in range(3)]
    w = threading.Thread(target=waiter)
    w.start()
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    stop.set()
    w.join(60)
    assert not errors, errors


def test_release_free_memory_returns_the_heap_holes():
    """After many small arrays are freed with one still alive above them, trimming the allocator's
    free pages lowers the resident memory (Linux/glibc; elsewhere a no-op that says so)."""
    import sys

    from congviz.core.linalg import release_free_memory

    def rss():
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * 4096

    if not sys.platform.startswith("linux"):
        assert release_free_memory() is False
        return
    release_free_memory()
    big = np.ones(4_000_000)
    del big  # a freed 32 MB block raises glibc's mmap threshold to its size
    arrays = [np.ones(100_000) for _ in range(400)]  # 0.8 MB each: below that threshold, on the heap
    keep = np.ones(100_000)  # noqa: F841  (allocated above them: the heap cannot shrink from its top)
    del arrays
    before = rss()
    release_free_memory()
    assert rss() < before - 100 * 2**20


def _cg_with_scipy_products(A, b, precondition, rtol, atol=0.0, maxiter=5000):
    """The textbook preconditioned CG with fresh temporaries (the reference of the in-place loop)."""
    x = np.zeros_like(b)
    r = b.copy()
    bound = max(rtol * float(np.sqrt(L.dot(b, b))), atol)
    z = precondition(r)
    p = z.copy()
    rz = L.dot(r, z)
    for k in range(1, maxiter + 1):
        Ap = A @ p
        alpha = rz / L.dot(p, Ap)
        x += alpha * p
        r -= alpha * Ap
        if np.sqrt(L.dot(r, r)) <= bound:
            return x, k
        z = precondition(r)
        rz_new = L.dot(r, z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    return x, maxiter


def _strided_block_jacobi(blocks):
    """The 2×2 block-Jacobi preconditioner as strided products on the interleaved unknowns."""
    ia, ib, ic = L._inverse_2x2(blocks[:, 0, 0], 0.5 * (blocks[:, 0, 1] + blocks[:, 1, 0]), blocks[:, 1, 1])

    def apply(x):
        X = x.reshape(-1, 2)
        y = np.empty_like(X)
        np.multiply(ia, X[:, 0], out=y[:, 0])
        y[:, 0] += ib * X[:, 1]
        np.multiply(ib, X[:, 0], out=y[:, 1])
        y[:, 1] += ic * X[:, 1]
        return y.reshape(-1)

    return apply


@given(seed=st.integers(0, 10_000))
@settings(max_examples=20, deadline=None)
def test_csr_matvec_and_the_2x2_preconditioner_give_scipys_numbers_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 40)), int(rng.integers(1, 40))
    A = sp.random(m, n, density=0.3, random_state=seed, format="csr")
    x = rng.standard_normal(n)
    assert np.array_equal(L.csr_matvec(A, x), A @ x)
    assert np.array_equal(L.csr_matvec(A.T.tocsr(), A @ x), A.T @ (A @ x))  # the CSC view's product too
    # inputs the kernel does not take go through scipy's product
    assert np.array_equal(L.csr_matvec(A, np.repeat(x, 2)[::2]), A @ x)
    assert np.array_equal(L.csr_matvec(A.astype(np.float32), x), A.astype(np.float32) @ x)
    with pytest.raises(ValueError):
        L.csr_matvec(A, np.ones(n + 1))
    V = int(rng.integers(1, 30))
    G = rng.standard_normal((V, 2, 2))
    blocks = np.einsum("vij,vkj->vik", G, G) + 0.1 * np.eye(2)
    y = rng.standard_normal(2 * V)
    assert np.array_equal(L.block_jacobi(blocks)(y), _strided_block_jacobi(blocks)(y))


@pytest.mark.parametrize("mu", [1e-3, 100.0])
def test_the_normal_matrix_and_cg_give_the_textbook_numbers_bit_for_bit(mu):
    # the CSR transpose, the direct kernel, the in-place CG updates and the contiguous preconditioner
    # change how the numbers are formed, not which: the same sums in the same order
    mesh = _irregular_ellipsoid(300)
    J, A = _system(mesh, mu)
    p = np.random.default_rng(1).standard_normal(J.shape[1])
    assert np.array_equal(A @ p, J.T @ (J @ p) + A.shift * p)
    b = np.random.default_rng(2).standard_normal(J.shape[1])
    x_ref, k_ref = _cg_with_scipy_products(A, b, _strided_block_jacobi(A.blocks()), rtol=1e-8)
    res = L.conjugate_gradients(A, b, A.preconditioner("block-jacobi"), rtol=1e-8)
    assert res.iterations == k_ref > 5 and np.array_equal(res.x, x_ref)
