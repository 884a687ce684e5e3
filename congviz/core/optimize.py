"""Optimisation of estimated vertex normals into a discrete normal congruence (Sect. 5).

Minimises, over unit vectors ``e_i`` with the vertices fixed,

    Φ(e) = Σ r(e)² + μ Σ_i |e_i − e⁰_i|²,

where ``r`` are the normality residuals of version 1, 2 or 3 (Eqs. 7, 7*, 11) and the second
term is a proximity regulariser to the initial (estimated) normals. The regulariser is needed:
any constant field ``e_i = const`` satisfies Eqs. 7 and 7* exactly, so without it meshes with few
degrees of freedom (d.o.f. = 2χ − b ≤ 0: tori, disks with holes) reach zero residual by rotating
the normals far from the surface. How ``μ`` trades normality for accuracy: docs/method.md.

Unit length is kept exactly: each Gauss-Newton step works in the tangent planes of the current
``e_i`` (two unknowns per free vertex) and retracts by normalisation, so ``n = 0`` to machine
precision, as in the paper's Table 1. Everything is done at unit average edge length (the mesh is
scaled internally), so ``c`` and ``μ`` are the paper's scale. Boundary normals are fixed by
default on open meshes ("Degrees of freedom"). The linear systems (SPD, ``2V_free`` unknowns) are
solved inexactly by conjugate gradients (:mod:`congviz.core.linalg`) with a 2×2 block-Jacobi
preconditioner (``preconditioner="cholesky"``: an exact sparse Cholesky factor instead, for
reference solves; it blocks the interpreter while it factorises, see docs/performance.md).
How the systems are applied is chosen from a bound on their condition (:func:`_predicted_cg_iterations`):
when ``μ`` dominates ``JᵀJ`` (the clean-mesh default μ = 100: 2-8 CG iterations) through ``D = ∂r/∂e``
and the tangent bases, with nothing assembled per step (:class:`_TangentNormalMatrix`); otherwise the
reduced Jacobian is assembled with the unknowns in bandwidth order (:func:`_reduced_jacobian`). Both
give the same steps up to round-off (tests/core/test_linalg.py, tests/core/test_optimize.py).

:func:`project_to_normality` and :func:`exact_normal_congruence` (``exact_normality``) take the result to
``r = 0`` (μ → 0): minimum-norm Gauss-Newton on the constraint, moving the vertices too where the normals
alone cannot (tori, open meshes; Sect. 5 "Degrees of freedom and topology", Table 1; docs/method.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from congviz.core.graph import reverse_cuthill_mckee
from congviz.core.linalg import (
    Cancelled,
    SparseCholesky,
    block_jacobi,
    block_jacobi_planar,
    conjugate_gradients,
    csr_matvec,
    dot,
    is_cancelled,
    normal_matrix_lower,
    polling,
    tangent_bases,
    tangent_frames,
)
from congviz.core.mesh import TriMesh, half_edges_of
from congviz.core.normality import (
    normality_residuals,
    relative_residuals,
    residual_coefficients,
    residuals_v1,
    unique_edges,
    vertex_jacobian,
)
from congviz.core.scipy_sparse import sp
from congviz.core.signatures import mesh_first

#: Default proximity weight μ at unit average edge length (docs/method.md, "The proximity weight").
DEFAULT_REGULARIZATION = 1e-3
#: Gauss-Newton matrix of the steps (docs/performance.md; benchmarks/bench.py).
DEFAULT_HESSIAN = "auto"
#: ``hessian="auto"`` adds the sphere-curvature term from this μ on (measured: half the Gauss-Newton
#: steps at μ = 10 and 100 on the real models, closer to the minimiser; at μ = 1e-3 on clean meshes it
#: stops farther from it, so plain Gauss-Newton there), and at every μ under a turn limit
#: (``max_turn``): the normals then turn by up to the limit, where the term ``e·∇Φ`` is large (at
#: σ = 0.3 on the real models: 10-24 steps instead of 9-27, H closer to the clean model's on spot)
RIEMANNIAN_FROM_MU = 1.0
#: Inexact-Newton forcing of the later steps. A relative forcing (e.g. 1e-2) saves 25-70 % of the
#: CG iterations at μ = 1e-3 but then the gradient test stops farther from the minimiser (irregular
#: ellipsoid: objective +5.7e-4 instead of +1.3e-5 above a tight reference): None keeps the
#: absolute rule. The default run's noisy treatment passes its own
#: (:data:`congviz.core.policy.NOISY_FORCING`, docs/noise-rule.md "The solve under noise").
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
    #: the vertices whose normal ends within :data:`CAP_NEAR_DEGREES` of the turn limit ``max_turn``
    #: (held there by it), or None without a limit
    held: np.ndarray | None = None

    @property
    def n_flipped(self) -> int:
        return int(np.count_nonzero(self.flipped))


# (Cancelled, conjugate_gradients and tangent_bases are re-exported: callers import them from here.)
_is_cancelled = is_cancelled
_dot = dot


#: Predicted CG iterations per Gauss-Newton step (:func:`_predicted_cg_iterations`) above which the
#: unknowns are put in bandwidth order first (it costs about as much as 10-15 CG iterations and
#: saves a third of each on a scrambled mesh; at μ = 100 CG needs 2-8 iterations and it never pays)
ORDER_FROM_CG = 30
#: ``max_turn``: a normal this close (degrees) to the limit whose gradient points out of it is held
#: in that direction (the ε-active set of a projected Newton method). With ε = 0 a normal projected
#: onto the limit leaves it at the next step and comes back (the iteration never settles: no run of
#: the real models at σ = 0.3 converged in 30 steps); 1° or 5° both converge in 10-25.
CAP_NEAR_DEGREES = 1.0
#: Weight of the held direction in the Gauss-Newton matrix of a normal at the limit (the step along it
#: is ~1e-6 of the others; the block-Jacobi preconditioner absorbs it exactly, per vertex).
CAP_STIFFNESS = 1e6
#: Levenberg-Marquardt damping of the steps, ``λ`` added to the Gauss-Newton matrix and adapted by the
#: ratio ρ of the actual to the model's decrease of Φ (Nielsen's rule). It starts at 0 (clean meshes:
#: ρ ≈ 1, plain Gauss-Newton steps) and from the first poor step on is at least ``LM_MIN · min(μ, 1)``:
#: a normal that normality leaves nearly free has the Hessian ``μ``, and a step of ``|g|/μ`` radians
#: (tens of radians at μ = 1e-3) that the linear model of the unit-sphere retraction cannot predict
#: (where μ ≥ 1 dominates the Hessian the steps are short anyway, and 100 damps enough).
LM_MIN = 100.0
#: A step is rejected (and tried again, shorter) until ``λ`` reaches this times max(μ, 1).
LM_MAX = 1e8
#: A full step that decreases Φ by more than this times the model's prediction is tried at twice,
#: four times ... (up to ``EXTEND_MAX``) its length while Φ keeps decreasing.
EXTEND_FROM_RHO = 1.2
EXTEND_MAX = 8.0


def _from_slots(x: np.ndarray, sel, V: int) -> np.ndarray:
    """A per-slot array as a per-vertex one (fixed vertices False)."""
    if sel is None:
        return x
    out = np.zeros(V, dtype=x.dtype)
    out[sel] = x
    return out


def _mean_edge_length(a, edges) -> float:
    """Mean length of the unique ``edges`` (the internal unit of length; computed per coordinate)."""
    d = np.take(a, edges[:, 1], axis=0)
    d -= np.take(a, edges[:, 0], axis=0)
    return float(np.sqrt(np.einsum("ij,ij->i", d, d)).mean()) if len(d) else float("nan")


def _predicted_cg_iterations(moments, per_row, fixed, mu_low, rtol) -> float:
    """An upper estimate of the CG iterations of a Gauss-Newton system ``Jᵀ J + S`` (``S ≥ mu_low``).

    With ``per_row`` coefficients per residual, ``(Σ_c y_c)² ≤ per_row Σ_c y_c²`` gives
    ``|J x|² ≤ per_row Σ_v x_vᵀ T_v S_v T_vᵀ x_v``, so ``λ_max(Jᵀ J) ≤ per_row · max_v tr S_v``
    (``S_v``: :func:`_vertex_moments`, over the free vertices); with ``κ ≤ 1 + λ_max/mu_low`` CG
    reduces the error by ``2((√κ − 1)/(√κ + 1))^k``. It only chooses how the systems are applied
    (:class:`_TangentNormalMatrix` or an assembled reduced Jacobian in bandwidth order): a
    round-off difference, never another solution.
    """
    if not mu_low > 0:
        return float("inf")
    trace = moments[0] + moments[1] + moments[2]
    q = np.sqrt(1.0 + per_row * float(trace[~fixed].max(initial=0.0)) / mu_low)
    if q <= 1.0 + 1e-12:
        return 1.0
    return float(np.log(2.0 / rtol) / np.log((q + 1.0) / (q - 1.0)))


def _planar_tangent(F, H) -> np.ndarray:
    """``[H·t1 | H·t2]`` (``2n``): the tangent coordinates of the vectors ``H`` (``3×n``, planar) in the
    frames ``F`` (``2×3×n``, :func:`~congviz.core.linalg.tangent_frames`)."""
    n = H.shape[1]
    out = np.empty(2 * n)
    for k in range(2):
        o = out[k * n:(k + 1) * n]
        np.multiply(F[k, 0], H[0], out=o)
        o += F[k, 1] * H[1]
        o += F[k, 2] * H[2]
    return out


def _planar_from_tangent(F, x) -> np.ndarray:
    """``3×n`` vectors ``x_1 t1 + x_2 t2`` from the planar tangent coordinates ``x = [x_1 | x_2]``."""
    n = F.shape[2]
    x1, x2 = x[:n], x[n:]
    out = np.empty((3, n))
    for d in range(3):
        np.multiply(F[0, d], x1, out=out[d])
        out[d] += F[1, d] * x2
    return out


def _setup_poll(cancel) -> None:
    if is_cancelled(cancel):
        raise Cancelled


def _bandwidth_order(faces, free, V, cancel=None) -> np.ndarray:
    """The free vertices in reverse Cuthill-McKee order of the mesh graph (SciPy's order, without
    loading ``scipy.sparse.csgraph``: :func:`congviz.core.graph.reverse_cuthill_mckee`)."""
    if free.size < 3:
        return free

    def graph():
        he = half_edges_of(faces)
        G = sp.csr_matrix((np.ones(len(he)), (he[:, 0], he[:, 1])), shape=(V, V))
        return (G + G.T).tocsr()

    G = polling(graph, cancel, "optimisation")
    perm = polling(lambda: reverse_cuthill_mckee(G.indptr, G.indices), cancel, "optimisation")
    is_free = np.zeros(V, dtype=bool)
    is_free[free] = True
    return perm[is_free[perm]].astype(np.int64)


def _residual_order(idx, free_index) -> np.ndarray:
    """Residual rows sorted by the smallest unknown they involve."""
    big = np.iinfo(np.int64).max
    key = None
    for c in range(idx.shape[1]):  # per column: 1-D loops over the rows
        fi = np.take(free_index, idx[:, c])
        fi = np.where(fi >= 0, fi, big)
        key = fi if key is None else np.minimum(key, fi)
    return np.argsort(key, kind="stable")


#: Residual rows per block of the Jacobian set-up (a cancel point per block: ~50 ms at 1M faces).
_ROW_BLOCK = 131072


def _coefficients(a, faces, e, version, edges, cancel=None):
    """:func:`residual_coefficients` in blocks of faces (versions 1, 2) or edges (version 3),
    polling ``cancel`` between them."""
    rows = edges if version == 3 else faces
    if len(rows) <= _ROW_BLOCK:
        return residual_coefficients(a, faces, e, version, edges)
    coeff = np.empty(rows.shape + (3,))  # idx is ``rows`` itself
    for s in range(0, len(rows), _ROW_BLOCK):
        if is_cancelled(cancel):
            raise Cancelled
        b = rows[s : s + _ROW_BLOCK]
        coeff[s : s + _ROW_BLOCK] = (residual_coefficients(a, b, e, version, b) if version == 3
                                     else residual_coefficients(a, b, e, version))[1]
    return rows, coeff


def _block_columns(idx, k, cancel=None, index_map=None, planar=None):
    """CSR column indices ``k·m(idx[q, c]) + d`` (``d < k``) of rows whose entries come ``k`` per
    index, and the matching ``indptr`` (``m`` = ``index_map``, default the identity), computed in
    row blocks with a cancel poll each; int32 where they fit (no conversion in ``csr_matrix``).
    ``planar=n``: the columns ``m(idx[q, c]) + d·n`` instead (coordinate-major unknowns)."""
    R, C = idx.shape
    top = k * (int(idx.max(initial=0)) + 1) if index_map is None else k * (int(index_map.max(initial=0)) + 1)
    if planar is not None:
        top = max(top, k * int(planar))
    dt = np.int32 if max(top, C * k * R) < 2**31 - 1 else np.int64
    cols = np.empty((R, C, k), dtype=dt)
    for s in range(0, R, _ROW_BLOCK):
        if is_cancelled(cancel):
            raise Cancelled
        i = idx[s : s + _ROW_BLOCK].reshape(-1)
        i = (i if index_map is None else np.take(index_map, i)).astype(dt)
        if planar is None:
            i *= k
        out = cols[s : s + _ROW_BLOCK].reshape(-1, k)
        for d in range(k):  # one long (strided) loop per d, not k-element inner loops
            np.add(i, d if planar is None else d * planar, out=out[:, d])
    return cols.reshape(-1), np.arange(0, C * k * R + 1, C * k, dtype=dt)


def _linear_jacobian(idx, coeff, V, cancel=None, cache=None, planar=False) -> sp.csr_matrix:
    """``∂r/∂e`` (``R × 3V``, CSR built directly) from the compact form of :func:`residual_coefficients`.

    Equals :func:`jacobian_v2` / :func:`jacobian_v3` (tests/core/test_linalg.py) without their
    COO → CSR conversion, which is the slowest part of the set-up at 1M faces. ``cache`` (a dict)
    keeps the column pattern for later calls with the same ``idx`` (version 1, every step).
    ``planar``: columns ``i + d·V`` (``e`` as the rows of a ``3×V`` array) instead of ``3 i + d``.
    """
    R, C = idx.shape
    if cache is not None and "dcols" in cache:
        cols, indptr = cache["dcols"]
    else:
        cols, indptr = _block_columns(idx, 3, cancel, planar=V if planar else None)
        if cache is not None:
            cache["dcols"] = cols, indptr
    return sp.csr_matrix((np.ascontiguousarray(coeff, dtype=float).reshape(-1), cols, indptr), shape=(R, 3 * V))


def _reduced_jacobian(a, faces, e, version, edges, T, free_index, row_order=None, cache=None,
                      cancel=None, coefficients=None, frames=None) -> sp.csr_matrix:
    """``∂r/∂x`` for the tangent coordinates ``x`` of the free vertices (``e_v + T_v x_v``).

    Built directly in CSR form from :func:`residual_coefficients` (no sparse-sparse products,
    which are slow and hold the GIL for long, stalling the app's event loop); rows in
    ``row_order`` when given. ``cache`` (a dict kept by the caller over the Gauss-Newton steps)
    keeps the sparsity pattern, and for versions 2 and 3 (linear in ``e``) the coefficients.
    ``cancel`` is polled between blocks of rows (:class:`Cancelled`). ``coefficients``: the
    ``(idx, coeff)`` of :func:`residual_coefficients` at ``e`` already in ``row_order`` (version 1).
    ``frames``: the bases in planar form (:func:`~congviz.core.linalg.tangent_frames`) instead of ``T``.
    """
    cache = {} if cache is None else cache
    if coefficients is not None:
        cache["idx"], cache["coeff"] = coefficients
    elif "idx" not in cache or version == 1:
        idx, coeff = _coefficients(a, faces, e, version, edges, cancel)
        if row_order is not None:
            idx, coeff = idx[row_order], coeff[row_order]
        cache["idx"], cache["coeff"] = idx, coeff
    idx, coeff = cache["idx"], cache["coeff"]
    R, C = idx.shape
    if "cols" not in cache:
        cache["fixed"] = free_index[idx] < 0
        cache["any_fixed"] = bool(cache["fixed"].any())
        cache["cols"], cache["indptr"] = _block_columns(idx, 2, cancel, np.maximum(free_index, 0))
        cache["nf"] = int((free_index >= 0).sum())
    data = np.empty((R, C, 2))
    Tk = T.reshape(-1, 6).T if frames is None else frames.reshape(6, -1)  # Tk[j]: component j of every basis
    for s in range(0, R, _ROW_BLOCK):  # in blocks: a cancel point each
        if is_cancelled(cancel):
            raise Cancelled
        i = idx[s : s + _ROW_BLOCK].reshape(-1)
        g = coeff[s : s + _ROW_BLOCK].reshape(-1, 3)
        out = data[s : s + _ROW_BLOCK].reshape(-1, 2)
        for k in range(2):  # data[q, c, k] = coeff[q, c] · T[idx[q, c], k], per coordinate
            o = out[:, k]
            np.multiply(g[:, 0], np.take(Tk[3 * k], i), out=o)
            o += g[:, 1] * np.take(Tk[3 * k + 1], i)
            o += g[:, 2] * np.take(Tk[3 * k + 2], i)
    if cache["any_fixed"]:
        data[cache["fixed"]] = 0.0
    return sp.csr_matrix((data.reshape(-1), cache["cols"], cache["indptr"]), shape=(R, 2 * cache["nf"]))


class _NormalMatrix:
    """``Jᵀ J + diag(shift)`` applied without forming it (two sparse matvecs).

    ``shift`` is ``μ`` (plus LM damping) per unknown, minus the clipped curvature term of the
    sphere constraint (see :func:`optimize_normals`).
    """

    def __init__(self, J: sp.csr_matrix, shift):
        # Jᵀ stored as CSR (one transposition, ~1 ms at 50k unknowns, against the CSC view's slower
        # scattering product in every CG iteration; built only for the long solves, :data:`ORDER_FROM_CG`):
        # the same sums in the same order, so the same numbers
        self.J, self.JT = J, J.T.tocsr()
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

    def vertex_shift(self, w) -> np.ndarray:
        """The per-vertex ``w`` (slot order) on both unknowns of each vertex, in this matrix's layout."""
        return np.repeat(w, 2)

    def __matmul__(self, p: np.ndarray) -> np.ndarray:
        out = csr_matvec(self.JT, csr_matvec(self.J, p))
        out += self.shift * p
        return out

    def blocks(self) -> np.ndarray:
        """``n×2×2`` diagonal blocks of the matrix."""
        s = self.shift.reshape(-1, 2)
        B = np.empty((len(self.b00), 2, 2))
        np.add(self.b00, s[:, 0], out=B[:, 0, 0])
        np.add(self.b11, s[:, 1], out=B[:, 1, 1])
        B[:, 0, 1] = self.b01
        B[:, 1, 0] = self.b01
        return B

    def preconditioner(self, kind: str, cancel=None):
        if kind == "cholesky":
            return SparseCholesky(normal_matrix_lower(self.J, self.shift), cancel=cancel)
        return block_jacobi(self.blocks())


def _vertex_moments(idx, coeff, V, cancel=None) -> tuple[np.ndarray, ...]:
    """``S_v = Σ coeff[q, c] coeff[q, c]ᵀ`` over the entries with ``idx[q, c] = v``: its six
    components ``(xx, yy, zz, xy, xz, yz)``, each of length ``V``. With the tangent basis ``T_v``,
    ``T_v S_v T_vᵀ`` is the 2×2 diagonal block of ``Jᵀ J`` (``J = ∂r/∂x``, :class:`_TangentNormalMatrix`)."""
    i = idx.reshape(-1)
    g = coeff.reshape(-1, 3)
    out = []
    for p, q in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
        if is_cancelled(cancel):  # a poll between the sums (~30 ms each at 1M faces)
            raise Cancelled
        out.append(np.bincount(i, g[:, p] * g[:, q], minlength=V))
    return tuple(out)


class _TangentNormalMatrix(_NormalMatrix):
    """``Jᵀ J + diag(shift)`` with ``J = ∂r/∂x = D · blockdiag(T_vᵀ)`` never built: ``D = ∂r/∂e``
    (``R × 3V``, CSR, planar columns ``i + d·V``: :func:`_linear_jacobian`) and the tangent frames
    ``F`` (``2×3×n``, planar: :func:`~congviz.core.linalg.tangent_frames`) of the free vertices
    (``sel``: their vertex indices in slot order, ``None`` for all vertices in order). The unknowns
    are planar too, ``x = [x_1 | x_2]``. ``moments`` (:func:`_vertex_moments` at the free vertices)
    give the 2×2 diagonal blocks ``T_v S_v T_vᵀ``.

    Each product costs two matvecs with ``D`` (3 entries per coefficient instead of ``J``'s 2) but
    nothing is assembled per Gauss-Newton step: the cheaper choice when CG needs few iterations.
    Same matrix as :class:`_NormalMatrix` of :func:`_reduced_jacobian` up to the order of the
    unknowns (tests/core/test_linalg.py).
    """

    def __init__(self, D: sp.csr_matrix, F: np.ndarray, sel, moments, shift):
        self.D, self.DT, self.F, self.sel = D, D.T, F, sel
        self.V = D.shape[1] // 3
        self.cancel = None  # polled inside every product (set by the optimiser)
        n = F.shape[2]
        xx, yy, zz, xy, xz, yz = moments

        def apply_S(u):  # S_v u_v per vertex, planar
            sx = xx * u[0]
            sx += xy * u[1]
            sx += xz * u[2]
            sy = xy * u[0]
            sy += yy * u[1]
            sy += yz * u[2]
            sz = xz * u[0]
            sz += yz * u[1]
            sz += zz * u[2]
            return sx, sy, sz

        def inner(u, w):
            out = u[0] * w[0]
            out += u[1] * w[1]
            out += u[2] * w[2]
            return out

        S1 = apply_S(F[0])
        self.b00, self.b01 = inner(F[0], S1), inner(F[1], S1)
        self.b11 = inner(F[1], apply_S(F[1]))
        self.shift = np.broadcast_to(np.asarray(shift, dtype=float), (2 * n,)).copy()
        self.shape = (2 * n, 2 * n)

    def vertex_shift(self, w) -> np.ndarray:
        return np.concatenate([w, w])

    def blocks(self) -> np.ndarray:
        """``n×2×2`` diagonal blocks of the matrix (per vertex, whatever the layout of the unknowns)."""
        n = len(self.b00)
        B = np.empty((n, 2, 2))
        np.add(self.b00, self.shift[:n], out=B[:, 0, 0])
        np.add(self.b11, self.shift[n:], out=B[:, 1, 1])
        B[:, 0, 1] = self.b01
        B[:, 1, 0] = self.b01
        return B

    def __matmul__(self, p: np.ndarray) -> np.ndarray:
        X = _planar_from_tangent(self.F, p)
        if self.sel is not None:
            if not hasattr(self, "_full"):
                self._full = np.zeros((3, self.V))  # the fixed vertices' entries stay 0
            for d in range(3):
                self._full[d][self.sel] = X[d]
            X = self._full
        y = self.D @ X.reshape(-1)
        if _is_cancelled(self.cancel):  # a poll inside the product (~0.1 s at 1M faces)
            raise Cancelled
        G = (self.DT @ y).reshape(3, -1)
        out = _planar_tangent(self.F, G if self.sel is None else np.take(G, self.sel, axis=1))
        out += self.shift * p
        return out

    def preconditioner(self, kind: str, cancel=None):
        if kind != "block-jacobi":
            raise ValueError("the matrix-free normal matrix has the block-Jacobi preconditioner only")
        n = len(self.b00)
        return block_jacobi_planar(self.b00 + self.shift[:n], self.b01, self.b11 + self.shift[n:])


class _Rank1Added:
    """``A + Σ_v w_v u_v u_vᵀ`` (one 2×2 rank-1 block per free vertex) added to a normal matrix ``A``
    (:class:`_NormalMatrix` interleaved or :class:`_TangentNormalMatrix` planar); its diagonal
    blocks (the preconditioner) include the term."""

    def __init__(self, A, w, u1, u2, planar: bool):
        self.A, self.w, self.u1, self.u2, self.planar = A, np.asarray(w, dtype=float), u1, u2, planar
        self.shape = A.shape
        A.b00 = A.b00 + self.w * u1 * u1
        A.b01 = A.b01 + self.w * u1 * u2
        A.b11 = A.b11 + self.w * u2 * u2
        # the term lives at the vertices with w ≠ 0 (those on the turn limit): gathered there, the same
        # sums as over all vertices (where w = 0 they add nothing)
        at = np.flatnonzero(self.w)
        n = u1.size
        self._at = (at, n + at) if planar else (2 * at, 2 * at + 1)
        self._w, self._u1, self._u2 = self.w[at], np.asarray(u1)[at], np.asarray(u2)[at]

    def __matmul__(self, p):
        out = self.A @ p
        i1, i2 = self._at
        s = self._w * (self._u1 * p[i1] + self._u2 * p[i2])
        out[i1] += s * self._u1
        out[i2] += s * self._u2
        return out

    def preconditioner(self, kind, cancel=None):
        return self.A.preconditioner(kind, cancel)


@mesh_first(fill={'edges': 'edges', 'boundary_mask': 'boundary_vertex_mask'})
def optimize_normals(
    vertices,
    faces,
    initial_normals,
    *,
    version: int = 2,
    regularization=DEFAULT_REGULARIZATION,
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
    start=None,
    max_turn: float | None = None,
) -> OptimizeReport:
    """Optimise ``initial_normals`` into a discrete normal congruence of the chosen version.

    ``regularization`` is μ, one number or one per vertex (a stronger pull to ``e⁰`` where the
    initial normals are trusted more). ``start``: unit normals to start the iteration from (a warm
    start, e.g. the solution for another μ; fixed normals stay ``e⁰``); ``None``: ``e⁰``.
    ``max_turn`` (degrees): no normal turns farther than this from ``e⁰``, a constraint of the
    minimisation (projected Gauss-Newton): a step that would take a normal past it ends on its
    limit (the great circle from ``e⁰`` through the new normal), and a normal at the limit that the
    gradient pushes outwards keeps that direction fixed in the next step (:data:`CAP_NEAR_DEGREES`);
    the convergence test is then on the projected gradient. The objective is the same throughout,
    so the tests below keep their meaning; the report's ``held`` marks the normals at the limit.
    ``vertices`` in any unit (scaled internally to unit average edge length); ``boundary_mask``
    marks boundary vertices (their normals stay fixed unless ``free_boundary``; ``None``: the
    boundary of ``faces``). ``progress`` is
    called after every iteration with a :class:`Progress`; ``cancel`` is a ``threading.Event`` or
    a callable returning True to stop: the report then has ``cancelled=True`` and the best normals
    so far (the initial ones, with ``c`` and ``n`` NaN, when the set-up is cancelled; it polls too).
    Stops when the gradient has dropped by ``gradient_tolerance`` (relative to the first iteration's),
    the objective stalls (relative decrease below ``tolerance``), no step decreases it (the damping
    at :data:`LM_MAX`) or after ``max_iterations`` (every Gauss-Newton solve counts, also a rejected
    one). Steps are damped by Levenberg-Marquardt where the model predicts them badly (:data:`LM_MIN`).
    ``edges`` (the unique edges, e.g. ``TriMesh.edges``) saves recomputing them.

    Linear solves: the first Gauss-Newton system is solved to ``solver_rtol``; later ones to ``forcing``
    relative to their own gradient (inexact Newton), but never looser than a tenth of the stopping
    threshold, until a step is predicted badly (the Levenberg-Marquardt damping is on: the iteration has
    left Newton's regime, and what is left are the flat directions that a truncated CG resolves last),
    then, as with ``forcing=None``, to an absolute ``min(solver_rtol, gradient_tolerance/10)·|g₀|``
    (tighter and slower). ``hessian="riemannian"`` (versions 2, 3) adds the curvature term of the
    unit-sphere constraint to the Gauss-Newton matrix, ``−(e_i·∇_i Φ/2) I`` in the tangent plane of
    ``e_i``, clipped to ``μ/2`` so the matrix stays positive definite (``≥ μ/2 I``); it cuts the
    Gauss-Newton steps when ``μ`` is large (``"auto"``: from ``μ ≥ RIEMANNIAN_FROM_MU`` and under a turn
    limit, else ``"gauss-newton"``). ``preconditioner``: ``"block-jacobi"`` or ``"cholesky"`` (exact
    factor, for reference solves; holds the interpreter while it factorises).
    Returns an :class:`OptimizeReport`.
    """
    if version not in (1, 2, 3):
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    mu_v = np.asarray(regularization, dtype=np.float64)
    if mu_v.ndim > 1 or not np.all(mu_v >= 0):
        raise ValueError("regularization must be >= 0 (a number, or one per vertex)")
    mu_base = (float(mu_v.min()) if mu_v.size else 0.0) if mu_v.ndim else float(mu_v)
    if hessian not in ("auto", "gauss-newton", "riemannian"):
        raise ValueError(f"hessian must be 'auto', 'gauss-newton' or 'riemannian', got {hessian!r}")
    if hessian == "auto":
        hessian = "riemannian" if mu_base >= RIEMANNIAN_FROM_MU or max_turn is not None else "gauss-newton"
    if preconditioner not in ("block-jacobi", "cholesky"):
        raise ValueError(f"preconditioner must be 'block-jacobi' or 'cholesky', got {preconditioner!r}")
    t0 = time.perf_counter()
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    e_in = np.asarray(initial_normals, dtype=np.float64)
    norms = np.sqrt(np.einsum("ij,ij->i", e_in, e_in))[:, None]
    if not np.all(norms > 0) or not np.all(np.isfinite(e_in)):
        raise ValueError("initial normals must be finite and nonzero")
    # Unit vectors are taken as they are (so fixed boundary normals stay bit-identical).
    e0 = np.where(np.abs(norms - 1.0) < 1e-12, e_in, e_in / norms)
    V = a.shape[0]
    edges = unique_edges(faces) if edges is None else np.asarray(edges, dtype=np.int64)
    a = a / _mean_edge_length(a, edges)
    fixed = np.zeros(V, dtype=bool)
    if not free_boundary:
        if boundary_mask is None:  # the boundary of ``faces`` (never silently free)
            boundary_mask = TriMesh(vertices, faces).boundary_vertex_mask
        fixed |= np.asarray(boundary_mask, dtype=bool)
    referenced = np.zeros(V, dtype=bool)
    referenced[faces.reshape(-1)] = True
    fixed |= ~referenced
    free = np.flatnonzero(~fixed)
    if mu_v.ndim and mu_v.shape != (V,):
        raise ValueError(f"regularization per vertex needs {V} values, got {mu_v.shape[0]}")
    mu = mu_base  # the smallest weight: the CG prediction's bound and the report's μ

    # The set-up polls ``cancel`` too (it takes seconds at 1M faces): a cancel there returns the
    # initial normals unchanged.
    try:
        # the residual coefficients at e0: all of D = ∂r/∂e for Eqs. 7* and 11 (linear in e), the first
        # step's for Eq. 7 (then recomputed at every step). The normals are kept planar (3×V: one
        # contiguous row per coordinate), and D's columns match (i + d·V).
        e0T = np.ascontiguousarray(e0.T)
        idx0, coeff0 = _coefficients(a, faces, e0, version, edges, cancel)
        jac_cache: dict = {}
        D = _linear_jacobian(idx0, coeff0, V, cancel, jac_cache, planar=True)
        if version == 1:
            def residual(eT):
                return residuals_v1(a, faces, np.ascontiguousarray(eT.T))  # (gathers of rows: AoS)
        else:
            def residual(eT):
                return D @ eT.reshape(-1)  # Eqs. 7* and 11 are linear: r = D e

        # Few CG iterations expected (μ large against JᵀJ): the normal matrix is applied through D and
        # the tangent frames (nothing assembled per step) in the mesh's order. Many: the reduced Jacobian
        # is assembled, with the unknowns in reverse Cuthill-McKee order and the residuals sorted by
        # their first unknown (the sparse products then touch memory nearly in order: ~1.5x faster CG
        # on scrambled meshes).
        _setup_poll(cancel)
        mu_low = 0.5 * mu if hessian == "riemannian" and version != 1 else mu
        moments = _vertex_moments(idx0, coeff0, V, cancel)  # constant for the linear residuals
        _setup_poll(cancel)
        long_cg = free.size >= 3 and _predicted_cg_iterations(moments, idx0.shape[1], fixed, mu_low,
                                                              solver_rtol) > ORDER_FROM_CG
        matrix_free = not long_cg and preconditioner == "block-jacobi"
        if long_cg:
            slots = _bandwidth_order(faces, free, V, cancel)
            _setup_poll(cancel)
            free_index = np.full(V, -1, dtype=np.int64)
            free_index[slots] = np.arange(slots.size)
            row_order = polling(lambda: _residual_order(idx0, free_index), cancel, "optimisation")
            jac_cache["idx"], jac_cache["coeff"] = polling(
                lambda: (np.take(idx0, row_order, axis=0), np.take(coeff0, row_order, axis=0)), cancel, "optimisation")
        else:
            slots, row_order = free, None
            free_index = np.full(V, -1, dtype=np.int64)
            free_index[slots] = np.arange(slots.size)
            jac_cache["idx"], jac_cache["coeff"] = idx0, coeff0
        # ``sel``: the free vertices in slot order, or None when that is every vertex in order (no gathers)
        sel = None if slots.size == V and row_order is None else slots
        _setup_poll(cancel)
    except Cancelled:
        return OptimizeReport(normals=e0.copy(), version=int(version), c=float("nan"), n=float("nan"),
                              c_initial=float("nan"), iterations=0, seconds=time.perf_counter() - t0,
                              converged=False, cancelled=True, flipped=np.zeros(V, dtype=bool),
                              regularization=mu, free_boundary=bool(free_boundary), history=[])

    def at_slots(X):  # planar 3×V (or a per-vertex array) → the free vertices in slot order
        return X if sel is None else np.take(X, sel, axis=-1)

    def unit_error(eT):
        u = eT[0] * eT[0]
        u += eT[1] * eT[1]
        u += eT[2] * eT[2]
        u -= 1.0
        return dot(u, u)

    def planar_dot(X, Y):
        out = X[0] * Y[0]
        out += X[1] * Y[1]
        out += X[2] * Y[2]
        return out

    eT = e0T.copy()
    if start is not None:
        st = np.asarray(start, dtype=np.float64)
        st = st / np.linalg.norm(st, axis=1, keepdims=True)
        for d in range(3):
            eT[d][free] = st[free, d]
    e0s = at_slots(e0T)
    # μ per free vertex in slot order (a scalar when uniform: the common case stays scalar arithmetic)
    mus = mu if not mu_v.ndim else np.ascontiguousarray(at_slots(mu_v))
    uniform = not mu_v.ndim
    capped = max_turn is not None
    if capped:
        t_lim = float(np.cos(np.radians(max_turn) - 1e-9))  # (just inside: turn_angles never reads > max_turn)
        s_lim = float(np.sqrt(1.0 - t_lim * t_lim))
        t_near = float(np.cos(np.radians(max(max_turn - CAP_NEAR_DEGREES, 0.0))))

    def onto_cap(m):
        # the normals turned farther than ``max_turn`` from e0, moved back to the limit along the great
        # circle from e0 (the closest point of the allowed cap)
        if not capped:
            return m
        t = planar_dot(m, e0s)
        out = t < t_lim
        if out.any():
            w = m[:, out] - t[out] * e0s[:, out]
            w /= np.maximum(np.sqrt(planar_dot(w, w)), 1e-300)
            m[:, out] = t_lim * e0s[:, out] + s_lim * w
        return m
    r = residual(eT)
    c_now = c_initial = dot(r, r)
    phi = c_initial  # e = e0: no proximity term
    g_reference = None  # the convergence test's reference gradient: the first step's, or e0's when warm-started
    if start is not None:
        r0 = residual(e0T)
        c_initial = dot(r0, r0)
        H0 = at_slots((D.T @ r0).reshape(3, V))
        P0 = H0 - planar_dot(e0s, H0) * e0s
        g_reference = float(np.sqrt(dot(P0.reshape(-1), P0.reshape(-1))))
        d_start = at_slots(eT) - e0s
        phi = c_now + (mu * dot(d_start.reshape(-1), d_start.reshape(-1)) if uniform
                       else dot(mus, planar_dot(d_start, d_start)))
    history = [(c_initial, unit_error(eT))]
    damping = 0.0 if version != 1 else 1e-6
    nu = 2.0
    lm = 0.0  # Levenberg-Marquardt damping of the steps, adapted by the ratio of actual to predicted decrease
    cg_total = 0
    converged = cancelled = False
    it = 0
    if free.size == 0:
        converged = True
    try:
        while not converged and it < max_iterations:
            if _is_cancelled(cancel):
                raise Cancelled
            if version == 1 and it > 0:  # Eq. 7 is not linear: D at the current normals
                idx, coeff = _coefficients(a, faces, np.ascontiguousarray(eT.T), version, edges, cancel)
                D = _linear_jacobian(idx, coeff, V, cancel, jac_cache, planar=True)
                jac_cache["idx"], jac_cache["coeff"] = (idx, coeff) if row_order is None else (
                    np.take(idx, row_order, axis=0), np.take(coeff, row_order, axis=0))
                if _is_cancelled(cancel):
                    raise Cancelled
            # the gradient (halved) of Φ at the free vertices, Hs = (Dᵀ r + μ (e − e0))_s; its tangent part
            # P = Hs − (e·Hs) e gives the convergence test without tangent frames
            es = at_slots(eT)
            ds = es - e0s
            Hs = at_slots((D.T @ r).reshape(3, V))  # D's rows in the mesh's order, as r
            if uniform and mu:
                Hs += mu * ds
            elif not uniform:
                Hs += mus * ds
            lam = planar_dot(es, Hs)
            active = None
            if capped:  # at the cap with the gradient pointing out of it: that direction is held
                t = planar_dot(es, e0s)
                on = t <= t_near
                if on.any():
                    inward = e0s - t * es
                    inward /= np.maximum(np.sqrt(planar_dot(inward, inward)), 1e-300)
                    gd = planar_dot(Hs, inward)
                    active = on & (gd > 0)
                    if active.any():
                        Hs = Hs - np.where(active, gd, 0.0) * inward
                    else:
                        active = None
            P = Hs - lam * es
            gn = float(np.sqrt(dot(P.reshape(-1), P.reshape(-1))))

            def cb(_xk):
                nonlocal cg_total
                cg_total += 1
                if _is_cancelled(cancel):
                    raise Cancelled

            if gn == 0.0:
                converged = True
                break
            if it == 0:
                g_first = gn if g_reference is None else max(gn, g_reference)
                if gn <= gradient_tolerance * g_first:  # a warm start already at the minimiser
                    converged = True
                    break
            elif gn <= gradient_tolerance * g_first:
                # Versions 2 and 3 are quadratic up to the retraction: one step usually lands here.
                converged = True
                break
            if _is_cancelled(cancel):
                raise Cancelled
            F = polling(partial(tangent_frames, eT), cancel, "optimisation")
            Fs = at_slots(F)
            g = _planar_tangent(Fs, Hs)  # [x_1 | x_2] per free vertex
            n_free = Fs.shape[2]
            if matrix_free:
                if version == 1 and it > 0:
                    moments = _vertex_moments(jac_cache["idx"], jac_cache["coeff"], V, cancel)
                A = polling(partial(_TangentNormalMatrix, D, Fs, sel, tuple(at_slots(m) for m in moments), mu),
                            cancel, "optimisation")
                A.cancel = cancel
                if not uniform:
                    A.shift = A.vertex_shift(mus)
            else:  # assembled: the unknowns interleaved (x_1, x_2 of a vertex side by side)
                g = g.reshape(2, n_free).T.reshape(-1)
                # building J and its blocks is the longest stretch between CG iterations: polled while it runs
                JT = polling(partial(_reduced_jacobian, a, faces, eT.T, version, edges, None, free_index, row_order,
                                     jac_cache, cancel, coefficients=(jac_cache["idx"], jac_cache["coeff"]), frames=F),
                             cancel, "optimisation")
                A = polling(partial(_NormalMatrix, JT, mu), cancel, "optimisation")
                if not uniform:
                    A.shift = A.vertex_shift(mus)
            if _is_cancelled(cancel):
                raise Cancelled
            if damping:
                A.shift += damping * A.mean_diagonal()
            if hessian == "riemannian" and version != 1:
                # Weingarten term of the sphere constraint: λ_i = e_i · (Dᵀ r + μ (e − e0))_i
                A.shift -= A.vertex_shift(np.minimum(lam, 0.5 * mus))
            if lm:
                A.shift += lm
            if active is not None:
                u = _planar_tangent(Fs, inward)
                A = _Rank1Added(A, CAP_STIFFNESS * active, u[:n_free], u[n_free:], matrix_free)
            M = A.preconditioner(preconditioner, cancel)
            if _is_cancelled(cancel):
                raise Cancelled
            if it == 0:
                rtol, atol = solver_rtol, solver_rtol * 1e-3 * g_first
            elif forcing is None or lm:
                # an absolute 1/10 of the stopping threshold (also once the damping is on: see the docstring)
                rtol, atol = solver_rtol, min(solver_rtol, 0.1 * gradient_tolerance) * g_first
            else:
                rtol, atol = forcing, 0.1 * gradient_tolerance * g_first
            x = conjugate_gradients(A, -g, M, rtol=rtol, atol=atol, callback=cb).x
            # the model's decrease of Φ for the full step (g: the halved gradient; λ|x|² from the damping)
            pred = -dot(g, x) + lm * dot(x, x)
            if not matrix_free:
                x = x.reshape(n_free, 2).T.reshape(-1)
            step_s = _planar_from_tangent(Fs, x)
            def trial(alpha, es=es, step_s=step_s, eT=eT):  # the retracted, limited step of length alpha: Φ
                moved = es + alpha * step_s if alpha != 1.0 else es + step_s
                moved /= np.sqrt(planar_dot(moved, moved))
                moved = onto_cap(moved)
                if sel is None:
                    e_new = moved
                else:
                    e_new = eT.copy()
                    for d in range(3):
                        e_new[d][sel] = moved[d]
                r_new = residual(e_new)
                c_new = dot(r_new, r_new)
                d_new = moved - e0s
                if uniform:
                    phi_new = c_new + mu * dot(d_new.reshape(-1), d_new.reshape(-1))
                else:
                    phi_new = c_new + dot(mus, planar_dot(d_new, d_new))
                return e_new, r_new, c_new, phi_new

            # Backtracking on the retracted step (rarely needed: versions 2/3 are nearly quadratic).
            alpha = 1.0
            while True:
                e_new, r_new, c_new, phi_new = trial(alpha)
                if phi_new <= phi or alpha < 0.1:
                    break
                alpha *= 0.5
            # Levenberg-Marquardt: the damping follows the ratio of actual to predicted decrease
            rho = (phi - phi_new) / pred if pred > 0 and alpha == 1.0 else -1.0
            if rho < 0.25:
                lm = max(lm * nu, LM_MIN * min(mu, 1.0))
                nu *= 2.0
            else:
                lm = lm * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
            if rho > EXTEND_FROM_RHO:
                # the model underestimates the decrease (a nearly free normal drifting along a valley whose
                # curvature on the sphere is below the model's): longer steps along the same direction
                while alpha < EXTEND_MAX:
                    longer = trial(2.0 * alpha)
                    if not longer[3] < phi_new:
                        break
                    alpha *= 2.0
                    e_new, r_new, c_new, phi_new = longer
            if phi_new > phi and lm < LM_MAX * max(mu, 1.0):  # rejected: a shorter step from the same point
                it += 1
                continue
            if phi_new > phi:  # no decrease possible: at a (numerical) minimum
                converged = True
                break
            it += 1
            rel = (phi - phi_new) / max(phi, 1e-300)
            eT, r, phi, c_now = e_new, r_new, phi_new, c_new
            cn = (c_now, unit_error(eT))
            history.append(cn)
            if progress is not None:
                progress(Progress(it, max_iterations, cn[0], cn[1], phi, time.perf_counter() - t0))
            if rel < tolerance or float(np.abs(step_s).max(initial=0.0)) < 1e-10:
                converged = True
    except Cancelled:
        cancelled = True
    e = np.ascontiguousarray(eT.T)
    flipped = planar_dot(eT, e0T) < 0.0
    return OptimizeReport(
        normals=e,
        version=int(version),
        c=c_now,
        n=unit_error(eT),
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
        held=_from_slots(planar_dot(at_slots(eT), e0s) <= t_near, sel, V) if capped else None,
    )


#: Target of :func:`project_to_normality` (``exact_normality``): the largest relative normality residual
#: per face (:func:`congviz.core.normality.relative_residuals`) it aims for, a tenth of the inspector's
#: ``NORMAL_TOL`` = 1e-6, so that every face's principal trihedron (Prop. 3.2) counts as orthogonal.
EXACT_TOLERANCE = 1e-7
#: Weight of the vertex displacements against the normals' turn (radians) in the step norm of
#: :func:`project_to_normality` with ``move_vertices=True``, at unit mean edge length: moving a vertex by
#: one mean edge length costs as much as turning its normal by ``VERTEX_WEIGHT`` radians.
VERTEX_WEIGHT = 1.0


@dataclass
class ProjectionReport:
    """Result of :func:`project_to_normality`.

    ``relative_*`` are the per-face relative residuals (:func:`~congviz.core.normality.relative_residuals`)
    before and after; ``turn_*`` the angles (degrees) between the final normals and the reference normals;
    ``vertex_shift_*`` the vertex displacements in mean edge lengths (0 unless ``move_vertices``).
    ``reached``: every face at most ``tolerance``. ``reason`` says why it stopped.
    """

    normals: np.ndarray
    vertices: np.ndarray | None
    version: int
    reached: bool
    tolerance: float
    relative_max: float
    relative_median: float
    relative_max_initial: float
    relative_median_initial: float
    c: float
    c_initial: float
    turn_mean: float
    turn_max: float
    vertex_shift_max: float
    vertex_shift_mean: float
    iterations: int
    seconds: float
    cancelled: bool
    moved_vertices: bool
    reason: str
    history: list[tuple[float, float]] = field(default_factory=list)
    #: faces whose residual involves fixed (boundary) unknowns only and misses the tolerance: no free
    #: normal or vertex can change it (Eq. 11 on a boundary edge, both normals fixed)
    pinned_faces: int = 0
    #: fraction of the faces at most ``tolerance``
    faces_reached: float = 0.0


def _projection_jacobian(a, faces, e, version, edges, free, free_index, move, weight, cache):
    """``∂r/∂(x, z)`` at ``(a, e)``: ``x`` the tangent coordinates of the free normals
    (``e_v → normalize(e_v + T_v x_v)``, columns ``2 s + k``), ``z = weight · δa`` of the free vertices
    (columns ``2 n + 3 s + d``, only when ``move``); ``s`` the vertex's slot in ``free``.

    The normal part is :func:`residual_coefficients` (Eqs. 7, 7*, 11) times the tangent bases; the
    vertex part :func:`~congviz.core.normality.vertex_jacobian` divided by ``weight``. Both are
    finite-difference checked in tests/core/test_optimize.py.
    """
    T = tangent_bases(e)
    idx, coeff = residual_coefficients(a, faces, e, version, edges)
    R, C = idx.shape
    fi = free_index[idx]
    ok = fi >= 0
    data = np.einsum("rcd,rckd->rck", coeff, T[idx])
    rows = np.broadcast_to(np.arange(R)[:, None, None], (R, C, 2))
    cols = 2 * fi[:, :, None] + np.arange(2)
    m = np.broadcast_to(ok[:, :, None], (R, C, 2))
    n = free.size
    Je = sp.csr_matrix((data[m], (rows[m], cols[m])), shape=(R, 2 * n))
    if not move:
        return Je, T
    if "acols" not in cache:
        cache["acols"] = (3 * free[:, None] + np.arange(3)).reshape(-1)
    Ja = vertex_jacobian(a, faces, e, version, edges)[:, cache["acols"]] / weight
    return sp.hstack([Je, Ja], format="csr"), T


def _solve_dual(J, rhs, lam):
    """``(J Jᵀ + lam I)⁻¹ rhs`` by a sparse Cholesky factor (``cholespy``); ``None`` if it fails."""
    A = (J @ J.T).tocoo()
    keep = A.row >= A.col
    R = J.shape[0]
    d = np.arange(R)
    lower = sp.coo_matrix((np.r_[A.data[keep], np.full(R, lam)], (np.r_[A.row[keep], d], np.r_[A.col[keep], d])),
                          shape=(R, R))
    try:
        y = SparseCholesky(lower)(rhs)
    except Exception:  # noqa: BLE001 - CHOLMOD reports a non-positive pivot as a generic error
        return None
    return y if np.all(np.isfinite(y)) else None


@mesh_first(fill={'edges': 'edges', 'boundary_mask': 'boundary_vertex_mask'})
def project_to_normality(
    vertices,
    faces,
    normals,
    *,
    reference_normals=None,
    version: int = 2,
    move_vertices: bool = False,
    vertex_weight: float = VERTEX_WEIGHT,
    free_boundary: bool = False,
    boundary_mask=None,
    tolerance: float = EXACT_TOLERANCE,
    max_iterations: int = 30,
    cancel=None,
    edges=None,
    least_change: bool = False,
    max_turn: float | None = None,
) -> ProjectionReport:
    """Make ``normals`` an exact discrete normal congruence by minimum-norm Gauss-Newton on ``r = 0``.

    The residuals ``r`` are the version's normality conditions at unit mean edge length (Eq. 7 for
    version 1, Eq. 7* for version 2, Eq. 11 for version 3), the unknowns the tangent coordinates ``x``
    of the free normals (``e_v → normalize(e_v + T_v x_v)``: ``|e_i| = 1`` exactly) and, with
    ``move_vertices``, ``z = w δa`` of the free vertices. With ``J = ∂r/∂(x, z)`` each step is the
    smallest correction that zeroes the linearised residual,

        step = −Jᵀ (J Jᵀ + λ I)⁻¹ r,

    solved with a sparse Cholesky factor of ``J Jᵀ + λ I`` (``R × R``, ``R`` the number of residuals).
    ``λ`` (relative to the mean diagonal of ``J Jᵀ``) starts at 1e-12: on closed meshes ``Σ_f r_f ≡ 0``
    for Eq. 7* (the opposite edges around a vertex close up), so ``J Jᵀ`` is singular. The step is
    halved (down to 1/16) until ``|r|`` decreases; when no length does, ``λ`` grows (Levenberg-Marquardt).
    Started from the proximity solution of :func:`optimize_normals` (``μ`` small, so ``r`` small),
    the corrections are small and the convergence quadratic. ``least_change=True`` adds the offset
    ``d`` from ``reference_normals`` (and the input vertices): ``step = −d + Jᵀ (J Jᵀ + λ I)⁻¹ (J d − r)``,
    the closest point of the linearised constraint set to the reference; it converges only linearly
    (the curvature of the constraints is left out) and is not the default.

    Degrees of freedom (Sect. 5, "Degrees of freedom and topology"): ``2χ − b`` with the boundary
    normals fixed. On sphere-like closed meshes (``2V`` unknowns, ``2V − 4`` faces) exact solutions exist
    next to good normals; on a torus (``F = 2V``) the Jacobian is singular or nearly so
    (docs/method.md: the regular 48×24 torus has three null directions beside ``Σ r ≡ 0``, and the
    residual has components along them) and on open meshes with fixed boundary normals there are more
    equations than unknowns, so the normals alone cannot reach ``r = 0`` near the surface normals
    (the iteration stalls, or reaches it only after turning the normals by tens of degrees). With
    ``move_vertices`` the vertices move too (``vertex_weight``: moving a vertex by one mean edge length
    costs as much as turning its normal by that many radians), as the paper does to reach zero residual
    (Table 1, "moving vertices"). Boundary vertices and their normals stay fixed unless ``free_boundary``.

    Stops when the largest relative residual (:func:`congviz.core.normality.relative_residuals`) is at
    most ``tolerance`` (``reached``), when ``|r|`` stalls (less than 1 % decrease over three steps, or
    ``λ`` above 1e-2 of the mean diagonal), when the mean turn of the free normals from
    ``reference_normals`` (default: the input normals) exceeds ``max_turn`` degrees, or after
    ``max_iterations`` steps; ``reason`` says which. ``cancel`` is polled between steps. Returns a
    :class:`ProjectionReport`.
    """
    if version not in (1, 2, 3):
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    if not vertex_weight > 0:
        raise ValueError("vertex_weight must be > 0")
    t0 = time.perf_counter()
    a_in = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    e_in = np.asarray(normals, dtype=np.float64)
    if not np.all(np.isfinite(e_in)) or not np.all(np.linalg.norm(e_in, axis=1) > 0):
        raise ValueError("normals must be finite and nonzero")
    e = e_in / np.linalg.norm(e_in, axis=1, keepdims=True)
    ref = e.copy() if reference_normals is None else np.asarray(reference_normals, dtype=np.float64)
    ref = ref / np.linalg.norm(ref, axis=1, keepdims=True)
    V = a_in.shape[0]
    edges = unique_edges(faces) if edges is None else np.asarray(edges, dtype=np.int64)
    scale = float(np.linalg.norm(a_in[edges[:, 1]] - a_in[edges[:, 0]], axis=1).mean())
    a0 = a_in / scale
    a = a0.copy()
    fixed = np.zeros(V, dtype=bool)
    if not free_boundary:
        if boundary_mask is None:
            boundary_mask = TriMesh(vertices, faces).boundary_vertex_mask
        fixed |= np.asarray(boundary_mask, dtype=bool)
    referenced = np.zeros(V, dtype=bool)
    referenced[faces.reshape(-1)] = True
    fixed |= ~referenced
    free = np.flatnonzero(~fixed)
    free_index = np.full(V, -1, dtype=np.int64)
    free_index[free] = np.arange(free.size)
    w = float(vertex_weight)
    move = bool(move_vertices)
    n = free.size

    fx = free_index[faces] < 0
    if version == 3:  # a face with an edge between two fixed vertices
        pinned = (fx[:, 0] & fx[:, 1]) | (fx[:, 1] & fx[:, 2]) | (fx[:, 2] & fx[:, 0])
    else:
        pinned = fx.all(axis=1)

    def measure(a, e):
        r = normality_residuals(a, faces, e, version, edges)
        rel = relative_residuals(a, faces, e, version)
        return r, rel

    r, rel = measure(a, e)
    c_initial, rel0 = dot(r, r), rel.copy()
    stuck = pinned & (rel0 > tolerance)
    n_stuck = int(stuck.sum())
    history = [(c_initial, float(rel.max(initial=0.0)))]
    cache: dict = {}
    it, lam_rel, reason, cancelled = 0, 1e-12, "", False
    recent = [float(np.sqrt(c_initial))]
    while True:
        if float(rel[~stuck].max(initial=0.0)) <= tolerance:
            reason = f"every face's relative residual ≤ {tolerance:.0e}"
            if n_stuck:
                reason = (f"every face's relative residual ≤ {tolerance:.0e} except on {n_stuck} faces whose "
                          f"residual involves fixed boundary normals only (free them: --free-boundary)")
            break
        if it >= max_iterations:
            reason = f"stopped after {max_iterations} steps"
            break
        if n == 0:
            reason = "no free normals"
            break
        if is_cancelled(cancel):
            cancelled, reason = True, "cancelled"
            break
        J, T = _projection_jacobian(a, faces, e, version, edges, free, free_index, move, w, cache)
        de = np.einsum("vkd,vd->vk", T[free], e[free] - ref[free]).reshape(-1)
        d = np.r_[de, w * (a[free] - a0[free]).reshape(-1)] if move else de
        diag = float(np.asarray(J.multiply(J).sum(axis=1)).mean()) or 1.0
        accepted = False
        while not accepted and lam_rel <= 1e-2:
            y = _solve_dual(J, (J @ d if least_change else 0.0) - r, lam_rel * diag)
            if y is None:
                lam_rel *= 100.0
                continue
            x = J.T @ y - (d if least_change else 0.0)
            alpha = 1.0
            while alpha >= 1.0 / 16:  # backtracking on |r|: the retraction and the a-e cross term are quadratic
                e_new, a_new = e.copy(), a
                moved = e[free] + alpha * np.einsum("vk,vkd->vd", x[: 2 * n].reshape(-1, 2), T[free])
                e_new[free] = moved / np.linalg.norm(moved, axis=1, keepdims=True)
                if move:
                    a_new = a.copy()
                    a_new[free] += alpha * x[2 * n:].reshape(-1, 3) / w
                r_new, rel_new = measure(a_new, e_new)
                if np.all(np.isfinite(r_new)) and dot(r_new, r_new) < dot(r, r):
                    accepted = True
                    break
                alpha *= 0.5
            if accepted:
                lam_rel = max(lam_rel * 0.1, 1e-12) if alpha == 1.0 else lam_rel
            else:
                lam_rel *= 100.0
        if not accepted:
            reason = "no step reduces the residual (λ at its cap): a local minimum of |r| with r ≠ 0"
            break
        it += 1
        a, e, r, rel = a_new, e_new, r_new, rel_new
        if max_turn is not None and free.size:
            cosines = np.clip(np.einsum("ij,ij->i", e[free], ref[free]), -1.0, 1.0)
            if float(np.degrees(np.arccos(cosines)).mean()) > max_turn:
                reason = (f"the normals would turn more than {max_turn:g}° on average from the reference: "
                          f"the exact congruence near them needs other normals")
                break
        history.append((dot(r, r), float(rel.max(initial=0.0))))
        recent.append(float(np.sqrt(dot(r, r))))
        if len(recent) > 3 and recent[-1] > 0.99 * recent[-4] and float(rel[~stuck].max(initial=0.0)) > tolerance:
            reason = "the residual stalls (less than 1 % decrease over three steps)"
            break
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", e, ref), -1.0, 1.0)))[referenced]
    shift = np.linalg.norm(a - a0, axis=1)[referenced]
    return ProjectionReport(
        normals=e, vertices=a * scale if move else None, version=int(version),
        reached=bool(float(rel.max(initial=0.0)) <= tolerance), tolerance=float(tolerance),
        relative_max=float(rel.max(initial=0.0)), relative_median=float(np.median(rel)) if rel.size else 0.0,
        relative_max_initial=float(rel0.max(initial=0.0)),
        relative_median_initial=float(np.median(rel0)) if rel0.size else 0.0,
        c=dot(r, r), c_initial=c_initial, turn_mean=float(turn.mean()) if turn.size else 0.0,
        turn_max=float(turn.max(initial=0.0)), vertex_shift_max=float(shift.max(initial=0.0)),
        vertex_shift_mean=float(shift.mean()) if shift.size else 0.0, iterations=it,
        seconds=time.perf_counter() - t0, cancelled=cancelled, moved_vertices=move, reason=reason, history=history,
        pinned_faces=n_stuck, faces_reached=float(np.mean(rel <= tolerance)) if rel.size else 1.0,
    )


#: Mean turn (degrees) beyond the proximity solution that the normals-only projection of
#: :func:`exact_normal_congruence` may take; past it the vertices move too (docs/method.md: on the torus
#: and on irregular meshes the normals-only exact congruences are 10-40° away).
EXACT_MAX_TURN = 1.0
_EQUATION = {1: "Eq. 7", 2: "Eq. 7*", 3: "Eq. 11"}


@dataclass
class ExactReport:
    """Result of :func:`exact_normal_congruence`: the chosen attempt's normals (and moved vertices, in
    the input's units, or ``None``), whether every face reached the tolerance, and ``message``: the
    user-facing note (``None`` when the normals alone reached it)."""

    normals: np.ndarray
    vertices: np.ndarray | None
    reached: bool
    cancelled: bool
    chosen: ProjectionReport
    attempts: list[ProjectionReport]
    message: str | None
    seconds: float


@mesh_first(fill={'edges': 'edges', 'boundary_mask': 'boundary_vertex_mask'})
def exact_normal_congruence(
    vertices,
    faces,
    normals,
    *,
    version: int = 2,
    free_boundary: bool = False,
    boundary_mask=None,
    allow_moving: bool = True,
    tolerance: float = EXACT_TOLERANCE,
    max_turn: float = EXACT_MAX_TURN,
    cancel=None,
    edges=None,
) -> ExactReport:
    """The paper's normal congruence (``exact_normality``): every face's relative residual ≤ ``tolerance``.

    ``normals`` should be the proximity solution of :func:`optimize_normals` (small ``μ``). First the
    normals alone are projected onto ``r = 0`` (:func:`project_to_normality`, at most ``max_turn``
    degrees of mean turn); where that fails (tori, open meshes with fixed boundary normals, irregular
    meshes whose nearby exact congruences are far: Sect. 5, "Degrees of freedom and topology") and
    ``allow_moving``, the vertices move too, as in the paper's Table 1. The attempt with more faces at
    most ``tolerance`` (then the smaller largest residual) is kept; ``message`` names what happened
    (the residual reached, the vertex shift).
    """
    t0 = time.perf_counter()
    kw = dict(version=version, free_boundary=free_boundary, boundary_mask=boundary_mask, tolerance=tolerance,
              cancel=cancel, edges=edges)
    eq = _EQUATION[int(version)]
    p1 = project_to_normality(vertices, faces, normals, max_turn=max_turn, **kw)
    attempts, best = [p1], p1
    if not p1.reached and not p1.cancelled and allow_moving:
        p2 = project_to_normality(vertices, faces, normals, move_vertices=True, **kw)
        attempts.append(p2)
        if p2.cancelled or (p2.faces_reached, -p2.relative_max) > (p1.faces_reached, -p1.relative_max):
            best = p2
    cancelled = any(p.cancelled for p in attempts)
    message = None
    if best.reached and best.moved_vertices:
        message = (f"exact normality: the normals alone cannot satisfy {eq} on every face here ({p1.reason}; "
                   f"largest relative residual {p1.relative_max:.1e}); the vertices moved by up to "
                   f"{best.vertex_shift_max:.2g} mean edge lengths (mean {best.vertex_shift_mean:.2g}) to bring "
                   f"every face to ≤ {tolerance:.0e}")
    elif not best.reached and not cancelled:
        message = (f"exact normality not reached: the relative {eq} residual is {best.relative_max:.2g} at most "
                   f"(median {best.relative_median:.2g}; target {tolerance:.0e}; {100 * best.faces_reached:.0f} % "
                   f"of the faces reach it) "
                   f"{'with moving vertices' if best.moved_vertices else 'with the normals alone'}: "
                   f"{best.reason}; the principal trihedra are approximate on the faces above NORMAL_TOL = 1e-6")
        if best.pinned_faces and "--free-boundary" not in best.reason:
            message += (f" ({best.pinned_faces} faces have residuals among fixed boundary normals only: "
                        f"--free-boundary frees them)")
    return ExactReport(normals=best.normals, vertices=best.vertices, reached=best.reached, cancelled=cancelled,
                       chosen=best, attempts=attempts, message=message, seconds=time.perf_counter() - t0)
