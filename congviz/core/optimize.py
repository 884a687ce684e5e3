"""Optimisation of estimated vertex normals into a discrete normal congruence (Sect. 5).

Minimises, over unit vectors ``e_i`` with the vertices fixed,

    Φ(e) = Σ r(e)² + μ Σ_i |e_i − e⁰_i|²,

where ``r`` are the normality residuals of version 1, 2 or 3 (Eqs. 7, 7*, 11) and the second
term is a proximity regulariser to the initial (estimated) normals. The regulariser is needed:
any constant field ``e_i = const`` satisfies Eqs. 7 and 7* exactly, so without it meshes with few
degrees of freedom (d.o.f. = 2χ − b ≤ 0: tori, disks with holes) reach zero residual by rotating
the normals far from the surface. The default ``μ`` comes from ``scripts/regularization_study.py``.

Unit length is kept exactly: each Gauss-Newton step works in the tangent planes of the current
``e_i`` (two unknowns per free vertex) and retracts by normalisation, so ``n = 0`` to machine
precision, as in the paper's Table 1. Everything is done at unit average edge length (the mesh is
scaled internally), so ``c`` and ``μ`` are the paper's scale. Boundary normals are fixed by
default on open meshes ("Degrees of freedom"). The linear systems (SPD, ``2V_free`` unknowns) are
solved inexactly by conjugate gradients (:mod:`congviz.core.linalg`) with a 2×2 block-Jacobi
preconditioner (``preconditioner="cholesky"``: an exact sparse Cholesky factor instead, for
reference solves; it blocks the interpreter while it factorises, see the README's Speed section).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from congviz.core.linalg import (
    Cancelled,
    SparseCholesky,
    block_jacobi,
    conjugate_gradients,
    dot,
    is_cancelled,
    normal_matrix_lower,
    tangent_bases,
)
from congviz.core.mesh import half_edges_of
from congviz.core.normality import (
    residual_coefficients,
    residuals_v1,
    unique_edges,
    unit_residuals,
)
from congviz.core.signatures import mesh_first

#: Default proximity weight μ at unit average edge length (see scripts/regularization_study.py).
DEFAULT_REGULARIZATION = 1e-3
#: Gauss-Newton matrix of the steps (README, Speed; scripts/bench.py).
DEFAULT_HESSIAN = "auto"
#: ``hessian="auto"`` adds the sphere-curvature term from this μ on (measured: half the Gauss-Newton
#: steps at μ = 10 and 100 on the real models, closer to the minimiser; at μ = 1e-3 it stops
#: farther from it, so plain Gauss-Newton there)
RIEMANNIAN_FROM_MU = 1.0
#: Inexact-Newton forcing of the later steps. A relative forcing (e.g. 1e-2) saves 25-70 % of the
#: CG iterations at μ = 1e-3 but then the gradient test stops farther from the minimiser (irregular
#: ellipsoid: objective +5.7e-4 instead of +1.3e-5 above a tight reference): None keeps the
#: absolute rule.
DEFAULT_FORCING: float | None = None


@dataclass(frozen=True)
class Progress:
    """One iteration's state, passed to the progress callback."""

    iteration: int
    max_iterations: int
    c: float
    n: float
    objective: float
    seconds: float


@dataclass
class OptimizeReport:
    """Result of :func:`optimize_normals`. ``c`` and ``n`` as in docs/conventions.md (unit edge length)."""

    normals: np.ndarray
    version: int
    c: float
    n: float
    c_initial: float
    iterations: int
    seconds: float
    converged: bool
    cancelled: bool
    flipped: np.ndarray
    regularization: float
    free_boundary: bool
    history: list[tuple[float, float]] = field(default_factory=list)
    #: conjugate-gradient iterations over all Gauss-Newton steps
    cg_iterations: int = 0

    @property
    def n_flipped(self) -> int:
        return int(np.count_nonzero(self.flipped))


# (Cancelled, conjugate_gradients and tangent_bases are imported from here by older code and scripts.)
_is_cancelled = is_cancelled
_dot = dot


def _setup_poll(cancel) -> None:
    if is_cancelled(cancel):
        raise Cancelled


def _bandwidth_order(faces, free, V, cancel=None) -> np.ndarray:
    """The free vertices in reverse Cuthill-McKee order of the mesh graph."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    if free.size < 3:
        return free
    he = half_edges_of(faces)
    G = sp.csr_matrix((np.ones(len(he)), (he[:, 0], he[:, 1])), shape=(V, V))
    _setup_poll(cancel)
    G = (G + G.T).tocsr()
    _setup_poll(cancel)
    perm = reverse_cuthill_mckee(G, symmetric_mode=True)
    is_free = np.zeros(V, dtype=bool)
    is_free[free] = True
    return perm[is_free[perm]].astype(np.int64)


def _residual_order(idx, free_index) -> np.ndarray:
    """Residual rows sorted by the smallest unknown they involve."""
    fi = free_index[idx]
    key = np.where(fi >= 0, fi, np.iinfo(np.int64).max).min(axis=1)
    return np.argsort(key, kind="stable")


#: Residual rows per block of the Jacobian set-up (a cancel point per block: ~50 ms at 1M faces).
_ROW_BLOCK = 131072


def _coefficients(a, faces, e, version, edges, cancel=None):
    """:func:`residual_coefficients` in blocks of faces (versions 1, 2) or edges (version 3),
    polling ``cancel`` between them."""
    rows = edges if version == 3 else faces
    if len(rows) <= _ROW_BLOCK:
        return residual_coefficients(a, faces, e, version, edges)
    idx, coeff = [], []
    for s in range(0, len(rows), _ROW_BLOCK):
        if is_cancelled(cancel):
            raise Cancelled
        b = rows[s : s + _ROW_BLOCK]
        i, c = residual_coefficients(a, b, e, version, b) if version == 3 else residual_coefficients(a, b, e, version)
        idx.append(i)
        coeff.append(c)
    return np.concatenate(idx), np.concatenate(coeff)


def _block_columns(idx, k, cancel=None, index_map=None):
    """CSR column indices ``k·m(idx[q, c]) + d`` (``d < k``) of rows whose entries come ``k`` per
    index, and the matching ``indptr`` (``m`` = ``index_map``, default the identity), computed in
    row blocks with a cancel poll each; int32 where they fit (no conversion in ``csr_matrix``)."""
    R, C = idx.shape
    top = k * (int(idx.max(initial=0)) + 1) if index_map is None else k * (int(index_map.max(initial=0)) + 1)
    dt = np.int32 if max(top, C * k * R) < 2**31 - 1 else np.int64
    cols = np.empty((R, C, k), dtype=dt)
    step = np.arange(k, dtype=dt)
    for s in range(0, R, _ROW_BLOCK):
        if is_cancelled(cancel):
            raise Cancelled
        i = idx[s : s + _ROW_BLOCK]
        i = i if index_map is None else index_map[i]
        np.add((k * i).astype(dt)[:, :, None], step, out=cols[s : s + _ROW_BLOCK])
    return cols.reshape(-1), np.arange(0, C * k * R + 1, C * k, dtype=dt)


def _linear_jacobian(idx, coeff, V, cancel=None) -> sp.csr_matrix:
    """``∂r/∂e`` (``R × 3V``, CSR built directly) from the compact form of :func:`residual_coefficients`.

    Equals :func:`jacobian_v2` / :func:`jacobian_v3` (tests/core/test_linalg.py) without their
    COO → CSR conversion, which is the slowest part of the set-up at 1M faces.
    """
    R, C = idx.shape
    cols, indptr = _block_columns(idx, 3, cancel)
    return sp.csr_matrix((np.ascontiguousarray(coeff, dtype=float).reshape(-1), cols, indptr), shape=(R, 3 * V))


def _reduced_jacobian(a, faces, e, version, edges, T, free_index, row_order=None, cache=None,
                      cancel=None) -> sp.csr_matrix:
    """``∂r/∂x`` for the tangent coordinates ``x`` of the free vertices (``e_v + T_v x_v``).

    Built directly in CSR form from :func:`residual_coefficients` (no sparse-sparse products,
    which are slow and hold the GIL for long, stalling the app's event loop); rows in
    ``row_order`` when given. ``cache`` (a dict kept by the caller over the Gauss-Newton steps)
    keeps the sparsity pattern, and for versions 2 and 3 (linear in ``e``) the coefficients.
    ``cancel`` is polled between blocks of rows (:class:`Cancelled`).
    """
    cache = {} if cache is None else cache
    if "idx" not in cache or version == 1:
        idx, coeff = _coefficients(a, faces, e, version, edges, cancel)
        if row_order is not None:
            idx, coeff = idx[row_order], coeff[row_order]
        cache["idx"], cache["coeff"] = idx, coeff
    idx, coeff = cache["idx"], cache["coeff"]
    R, C = idx.shape
    if "cols" not in cache:
        cache["fixed"] = free_index[idx] < 0
        cache["cols"], cache["indptr"] = _block_columns(idx, 2, cancel, np.maximum(free_index, 0))
        cache["nf"] = int((free_index >= 0).sum())
    data = np.empty((R, C, 2))
    for s in range(0, R, _ROW_BLOCK):  # in blocks: a cancel point each, and T[idx] stays small
        if is_cancelled(cancel):
            raise Cancelled
        b = slice(s, s + _ROW_BLOCK)
        np.einsum("rcd,rckd->rck", coeff[b], T[idx[b]], out=data[b])  # R×C×2
    data[cache["fixed"]] = 0.0
    return sp.csr_matrix((data.reshape(-1), cache["cols"], cache["indptr"]), shape=(R, 2 * cache["nf"]))


class _NormalMatrix:
    """``Jᵀ J + diag(shift)`` applied without forming it (two sparse matvecs).

    ``shift`` is ``μ`` (plus LM damping) per unknown, minus the clipped curvature term of the
    sphere constraint (see :func:`optimize_normals`).
    """

    def __init__(self, J: sp.csr_matrix, shift):
        self.J, self.JT = J, J.T  # J.T is a CSC view: its matvec needs no conversion
        n = J.shape[1] // 2
        rows = J.indices.reshape(-1) // 2
        pair = J.data.reshape(-1, 2)  # entries come in (x, y) pairs per residual and vertex
        vert = rows.reshape(-1, 2)[:, 0]
        # 2×2 diagonal blocks of JᵀJ, accumulated per free vertex
        self.b00 = np.bincount(vert, pair[:, 0] ** 2, minlength=n)
        self.b11 = np.bincount(vert, pair[:, 1] ** 2, minlength=n)
        self.b01 = np.bincount(vert, pair[:, 0] * pair[:, 1], minlength=n)
        self.shift = np.broadcast_to(np.asarray(shift, dtype=float), (2 * n,)).copy()
        self.shape = (2 * n, 2 * n)

    def mean_diagonal(self) -> float:
        return float(np.mean(np.r_[self.b00, self.b11])) if self.b00.size else 0.0

    def __matmul__(self, p: np.ndarray) -> np.ndarray:
        return self.JT @ (self.J @ p) + self.shift * p

    def blocks(self) -> np.ndarray:
        """``n×2×2`` diagonal blocks of the matrix."""
        s = self.shift.reshape(-1, 2)
        return np.stack([np.stack([self.b00 + s[:, 0], self.b01], -1),
                         np.stack([self.b01, self.b11 + s[:, 1]], -1)], -2)

    def preconditioner(self, kind: str, cancel=None):
        if kind == "cholesky":
            return SparseCholesky(normal_matrix_lower(self.J, self.shift), cancel=cancel)
        return block_jacobi(self.blocks())


@mesh_first(fill={'edges': 'edges', 'boundary_mask': 'boundary_vertex_mask'})
def optimize_normals(
    vertices,
    faces,
    initial_normals,
    *,
    version: int = 2,
    regularization: float = DEFAULT_REGULARIZATION,
    free_boundary: bool = False,
    boundary_mask=None,
    max_iterations: int = 30,
    tolerance: float = 1e-10,
    solver_rtol: float = 1e-5,
    gradient_tolerance: float = 1e-4,
    progress: Callable[[Progress], None] | None = None,
    cancel=None,
    edges=None,
    hessian: str = DEFAULT_HESSIAN,
    forcing: float | None = DEFAULT_FORCING,
    preconditioner: str = "block-jacobi",
) -> OptimizeReport:
    """Optimise ``initial_normals`` into a discrete normal congruence of the chosen version.

    ``vertices`` in any unit (scaled internally to unit average edge length); ``boundary_mask``
    marks boundary vertices (their normals stay fixed unless ``free_boundary``; ``None``: the
    boundary of ``faces``). ``progress`` is
    called after every iteration with a :class:`Progress`; ``cancel`` is a ``threading.Event`` or
    a callable returning True to stop: the report then has ``cancelled=True`` and the best normals
    so far (the initial ones, with ``c`` and ``n`` NaN, when the set-up is cancelled; it polls too).
    Stops when the gradient has dropped by ``gradient_tolerance`` (relative to the first iteration's),
    the objective stalls (relative decrease below ``tolerance``) or after ``max_iterations``.
    ``edges`` (the unique edges, e.g. ``TriMesh.edges``) saves recomputing them.

    Linear solves: the first Gauss-Newton system is solved to ``solver_rtol``; later ones to
    ``forcing`` relative to their own gradient (inexact Newton), but never looser than a tenth of the
    stopping threshold (``forcing=None``: an absolute ``min(solver_rtol, gradient_tolerance/10)·|g₀|``,
    the rule before issue 12). ``hessian="riemannian"`` (versions 2, 3) adds the curvature term of
    the unit-sphere constraint to the Gauss-Newton matrix, ``−(e_i·∇_i Φ/2) I`` in the tangent
    plane of ``e_i``, clipped to ``μ/2`` so the matrix stays positive definite (``≥ μ/2 I``); it
    cuts the Gauss-Newton steps when ``μ`` is large (``"auto"``: from ``μ ≥ RIEMANNIAN_FROM_MU``,
    else ``"gauss-newton"``). ``preconditioner``: ``"block-jacobi"`` or
    ``"cholesky"`` (exact factor, for reference solves; holds the interpreter while it factorises).
    Returns an :class:`OptimizeReport`.
    """
    if version not in (1, 2, 3):
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    if not regularization >= 0:
        raise ValueError("regularization must be >= 0")
    if hessian not in ("auto", "gauss-newton", "riemannian"):
        raise ValueError(f"hessian must be 'auto', 'gauss-newton' or 'riemannian', got {hessian!r}")
    if hessian == "auto":
        hessian = "riemannian" if regularization >= RIEMANNIAN_FROM_MU else "gauss-newton"
    if preconditioner not in ("block-jacobi", "cholesky"):
        raise ValueError(f"preconditioner must be 'block-jacobi' or 'cholesky', got {preconditioner!r}")
    t0 = time.perf_counter()
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    e_in = np.asarray(initial_normals, dtype=np.float64)
    norms = np.linalg.norm(e_in, axis=1, keepdims=True)
    if not np.all(norms > 0) or not np.all(np.isfinite(e_in)):
        raise ValueError("initial normals must be finite and nonzero")
    # Unit vectors are taken as they are (so fixed boundary normals stay bit-identical).
    e0 = np.where(np.abs(norms - 1.0) < 1e-12, e_in, e_in / norms)
    V = a.shape[0]
    edges = unique_edges(faces) if edges is None else np.asarray(edges, dtype=np.int64)
    scale = float(np.linalg.norm(a[edges[:, 1]] - a[edges[:, 0]], axis=1).mean())
    a = a / scale
    fixed = np.zeros(V, dtype=bool)
    if not free_boundary:
        if boundary_mask is None:  # the boundary of ``faces`` (never silently free)
            from congviz.core.mesh import TriMesh

            boundary_mask = TriMesh(vertices, faces).boundary_vertex_mask
        fixed |= np.asarray(boundary_mask, dtype=bool)
    referenced = np.zeros(V, dtype=bool)
    referenced[faces.reshape(-1)] = True
    fixed |= ~referenced
    free = np.flatnonzero(~fixed)
    mu = float(regularization)

    # The set-up polls ``cancel`` too (it takes seconds at 1M faces): a cancel there returns the
    # initial normals unchanged.
    try:
        if version == 1:
            def residual(e):
                return residuals_v1(a, faces, e)
        else:
            # Eqs. 7* and 11 are linear in e: one set of coefficients gives D and the reduced Jacobians
            idx0, coeff0 = _coefficients(a, faces, e0, version, edges, cancel)
            D = _linear_jacobian(idx0, coeff0, V, cancel)

            def residual(e):
                return D @ e.reshape(-1)  # Eqs. 7* and 11 are linear: r = D e

        # Unknowns in reverse Cuthill-McKee order and residuals sorted by their first unknown: the
        # sparse products then touch memory nearly in order (~1.5x faster CG on scrambled meshes).
        _setup_poll(cancel)
        slots = _bandwidth_order(faces, free, V, cancel)
        _setup_poll(cancel)
        free_index = np.full(V, -1, dtype=np.int64)
        free_index[slots] = np.arange(slots.size)
        row_order = _residual_order(faces if version != 3 else edges, free_index)
        jac_cache: dict = {}
        if version != 1:
            _setup_poll(cancel)
            jac_cache["idx"], jac_cache["coeff"] = idx0[row_order], coeff0[row_order]
        _setup_poll(cancel)

        def objective(e, r):
            d = e[free] - e0[free]
            return float(r @ r + mu * np.einsum("ij,ij->", d, d))
    except Cancelled:
        return OptimizeReport(normals=e0.copy(), version=int(version), c=float("nan"), n=float("nan"),
                              c_initial=float("nan"), iterations=0, seconds=time.perf_counter() - t0,
                              converged=False, cancelled=True, flipped=np.zeros(V, dtype=bool),
                              regularization=mu, free_boundary=bool(free_boundary), history=[])

    e = e0.copy()
    r = residual(e)
    phi = objective(e, r)
    c_initial = float(r @ r)
    history = [(c_initial, float(np.sum(unit_residuals(e) ** 2)))]
    damping = 0.0 if version != 1 else 1e-6
    cg_total = 0
    converged = cancelled = False
    it = 0
    if free.size == 0:
        converged = True
    try:
        while not converged and it < max_iterations:
            if _is_cancelled(cancel):
                raise Cancelled
            T = tangent_bases(e)
            if _is_cancelled(cancel):
                raise Cancelled
            Ts, ds = T[slots], e[slots] - e0[slots]  # the free vertices in slot order, gathered once
            if version == 1:
                JT = _reduced_jacobian(a, faces, e, version, edges, T, free_index, row_order, jac_cache, cancel)
                g = JT.T @ r[row_order]
            else:  # linear residual r = D e: the gradient needs no new Jacobian (cheap convergence test)
                JT = None
                Gs = (D.T @ r).reshape(V, 3)[slots]
                g = np.einsum("vkd,vd->vk", Ts, Gs).reshape(-1)
            g = g + mu * np.einsum("vkd,vd->vk", Ts, ds).reshape(-1)

            def cb(_xk):
                nonlocal cg_total
                cg_total += 1
                if _is_cancelled(cancel):
                    raise Cancelled

            gn = float(np.sqrt(dot(g, g)))
            if gn == 0.0:
                converged = True
                break
            if it == 0:
                g_first = gn
            elif gn <= gradient_tolerance * g_first:
                # Versions 2 and 3 are quadratic up to the retraction: one step usually lands here.
                converged = True
                break
            if JT is None:
                if _is_cancelled(cancel):
                    raise Cancelled
                JT = _reduced_jacobian(a, faces, e, version, edges, T, free_index, row_order, jac_cache, cancel)
                if _is_cancelled(cancel):  # building J is the longest stretch between CG iterations
                    raise Cancelled
            A = _NormalMatrix(JT, mu)
            if _is_cancelled(cancel):
                raise Cancelled
            if damping:
                A.shift += damping * A.mean_diagonal()
            if hessian == "riemannian" and version != 1:
                # Weingarten term of the sphere constraint: λ_i = e_i · (Dᵀ r + μ (e − e0))_i
                lam = np.einsum("vd,vd->v", e[slots], Gs + mu * ds)
                A.shift -= np.repeat(np.minimum(lam, 0.5 * mu), 2)
            M = A.preconditioner(preconditioner, cancel)
            if _is_cancelled(cancel):
                raise Cancelled
            if it == 0:
                rtol, atol = solver_rtol, solver_rtol * 1e-3 * g_first
            elif forcing is None:
                # the rule before issue 12: an absolute 1/10 of the stopping threshold
                rtol, atol = solver_rtol, min(solver_rtol, 0.1 * gradient_tolerance) * g_first
            else:
                rtol, atol = forcing, 0.1 * gradient_tolerance * g_first
            x = conjugate_gradients(A, -g, M, rtol=rtol, atol=atol, callback=cb).x
            step = np.zeros((V, 3))
            step[slots] = np.einsum("vk,vkd->vd", x.reshape(-1, 2), Ts)
            # Backtracking on the retracted step (rarely needed: versions 2/3 are nearly quadratic).
            alpha = 1.0
            while True:
                e_new = e.copy()
                moved = e[free] + alpha * step[free]
                e_new[free] = moved / np.linalg.norm(moved, axis=1, keepdims=True)
                r_new = residual(e_new)
                phi_new = objective(e_new, r_new)
                if phi_new <= phi or alpha < 0.1:
                    break
                alpha *= 0.5
            if phi_new > phi:  # no decrease possible: at a (numerical) minimum
                converged = True
                break
            it += 1
            rel = (phi - phi_new) / max(phi, 1e-300)
            e, r, phi = e_new, r_new, phi_new
            cn = (float(r @ r), float(np.sum(unit_residuals(e) ** 2)))
            history.append(cn)
            if progress is not None:
                progress(Progress(it, max_iterations, cn[0], cn[1], phi, time.perf_counter() - t0))
            if rel < tolerance or float(np.abs(step).max()) < 1e-10:
                converged = True
    except Cancelled:
        cancelled = True
    flipped = np.einsum("ij,ij->i", e, e0) < 0.0
    return OptimizeReport(
        normals=e,
        version=int(version),
        c=float(r @ r),
        n=float(np.sum(unit_residuals(e) ** 2)),
        c_initial=c_initial,
        iterations=it,
        seconds=time.perf_counter() - t0,
        converged=converged,
        cancelled=cancelled,
        flipped=flipped,
        regularization=mu,
        free_boundary=bool(free_boundary),
        history=history,
        cg_iterations=cg_total,
    )
