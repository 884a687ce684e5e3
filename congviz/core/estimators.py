"""Comparison curvature estimators: 3rd-order jet fitting and normal cycles (per vertex, then to faces).

These are the two methods the paper compares its face curvatures with (Fig. 9, Fig. 10):

- :func:`jet_fit_curvatures` — osculating jet / "Monge via jet fitting" (Cazals & Pouget 2005, what
  CGAL implements): per vertex a local frame (PCA of the neighbourhood, or the area-weighted vertex
  normal), a least-squares fit of a bivariate polynomial height function ``z = f(x, y)`` of degree
  ``degree`` (3 by default) to the neighbourhood, and the Weingarten map of the fitted surface at
  ``(0, 0)`` with its first-order terms (``I⁻¹ II``, not just the Hessian).
- :func:`normal_cycle_curvatures` — Cohen-Steiner & Morvan's normal-cycle curvature tensor
  ``T(B) = 1/|B| Σ_e β(e) |e ∩ B| ê êᵀ`` over a ``rings``-ring neighbourhood ``B`` of each vertex,
  analysed in the tangent plane with the classic swap (the eigenvector of the largest eigenvalue is
  the direction of *minimum* curvature, so ``dir1`` is orthogonal to it).

:func:`vertex_to_face` and :func:`estimate_face_curvatures` average the per-vertex results to faces
so they compare face by face with congviz's Eq. 13 face curvatures (:mod:`congviz.core.curvature`).

Sign convention (docs/conventions.md): normals are oriented along the mesh winding (area-weighted face
normals accumulated at the vertices; outward on a consistently wound closed mesh), and curvatures
are taken with respect to that normal in the Steiner-formula sense, so an outward-oriented sphere
of radius R has ``H = −1/R`` and ``K = 1/R²``. libigl, VTK, MeshLab and CGAL report the opposite
sign of ``H`` (and of ``k1``, ``k2``, with ``k1``/``k2`` swapped).

Everything is vectorised (NumPy batched linear algebra, SciPy sparse matrices, a k-d tree);
there is no Python loop over vertices or faces. Pure NumPy/SciPy: no Qt or VTK imports.
"""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields

import numpy as np

from congviz.core.curvature import FaceCurvatures
from congviz.core.linalg import Cancelled, is_cancelled, polling
from congviz.core.mesh import TriMesh
from congviz.core.nearest import NeighbourTree, k_nearest
from congviz.core.scipy_sparse import sp

_EPS = 1e-300
METHODS = ("jet", "normal-cycles")


@dataclass(frozen=True)
class VertexCurvatures:
    """Per-vertex curvatures of a comparison estimator (all arrays have ``V`` rows).

    ``H``, ``K``, ``k1 >= k2`` in 1/length of the mesh as given, docs/conventions.md signs (outward sphere:
    ``H = −1/R``); ``dir1``, ``dir2`` unit tangent 3-vectors of the principal directions of ``k1``,
    ``k2`` (line fields: the sign is arbitrary); ``normal`` the unit normal the curvatures refer to,
    oriented along the mesh winding. ``method`` names the estimator.
    """

    H: np.ndarray
    K: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    dir1: np.ndarray
    dir2: np.ndarray
    normal: np.ndarray
    method: str = ""

    @property
    def n_vertices(self) -> int:
        return int(self.H.shape[0])

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "method"}


# ---------------------------------------------------------------------------------------- helpers
def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.maximum(n, _EPS)


def _as_mesh(mesh) -> TriMesh:
    if isinstance(mesh, TriMesh):
        return mesh
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        return TriMesh(mesh.vertices, mesh.faces)
    v, f = mesh
    return TriMesh(v, f)


def area_weighted_vertex_normals(mesh: TriMesh) -> np.ndarray:
    """Unit area-weighted vertex normals (winding side): :attr:`TriMesh.area_weighted_normals`, writable copy."""
    return np.array(mesh.area_weighted_normals)


def _perpendicular(n: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to each unit row of ``n`` (stable choice of helper axis)."""
    helper = np.zeros_like(n)
    ax = np.argmin(np.abs(n), axis=1)
    helper[np.arange(len(n)), ax] = 1.0
    t = helper - np.einsum("ij,ij->i", helper, n)[:, None] * n
    return _unit(t)


def ring_matrix(mesh: TriMesh, rings: int) -> sp.csr_matrix:
    """Sparse ``V×V`` 0/1 matrix: entry ``(i, j)`` is 1 when ``j`` is at most ``rings`` edges from ``i``."""
    if rings < 0:
        raise ValueError(f"rings must be >= 0, got {rings}")
    V = mesh.n_vertices
    step = (mesh.vertex_adjacency + sp.identity(V, format="csr")).tocsr()
    step.data[:] = 1.0
    R = sp.identity(V, format="csr")
    for _ in range(int(rings)):  # loop over ring count only (sparse products)
        R = (R @ step).tocsr()
        R.data[:] = 1.0
    return R


def _padded_rows(R: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """CSR rows as a padded index array ``V×m`` (padding repeats the row index) and a validity mask."""
    R = R.tocsr()
    R.sort_indices()
    V = R.shape[0]
    counts = np.diff(R.indptr)
    m = int(counts.max()) if V else 0
    idx = np.repeat(np.arange(V), m).reshape(V, m) if m else np.zeros((V, 0), dtype=np.int64)
    mask = np.zeros((V, m), dtype=bool)
    rows = np.repeat(np.arange(V), counts)
    cols = np.arange(R.nnz) - np.repeat(R.indptr[:-1], counts)
    idx[rows, cols] = R.indices
    mask[rows, cols] = True
    return idx, mask


def _monomial_exponents(degree: int) -> np.ndarray:
    """``(a, b)`` exponents of ``x^a y^b`` for total degree ``0..degree`` (CGAL order)."""
    return np.array([(d - j, j) for d in range(degree + 1) for j in range(d + 1)], dtype=np.int64)


def _jet_neighbourhoods(mesh: TriMesh, k_neighbors: int | None, ring: int, n_min: int):
    """Padded ``ring``-ring neighbourhoods ``(idx, mask)`` of every vertex (the vertex itself
    included); vertices with fewer than ``n_min`` take their ``n_min`` nearest neighbours instead."""
    V = mesh.n_vertices
    pts = mesh.vertices
    idx, mask = _padded_rows(ring_matrix(mesh, int(ring)))
    counts = mask.sum(axis=1)
    short = np.flatnonzero(counts < n_min)
    if short.size:
        # Too few ring vertices for the fit (small valence / boundary): use nearest neighbours there.
        m = max(idx.shape[1], n_min)
        if m > idx.shape[1]:
            pad = m - idx.shape[1]
            idx = np.concatenate([idx, np.repeat(idx[:, :1], pad, axis=1)], axis=1)
            mask = np.concatenate([mask, np.zeros((V, pad), dtype=bool)], axis=1)
        kk = min(n_min, V)
        nn = k_nearest(pts, kk, pts[short])
        idx[short] = short[:, None]
        mask[short] = False
        idx[short, :kk] = nn
        mask[short, :kk] = True
    return idx, mask


def _principal_from_fundamental_forms(E, F, G, L, M, N):
    """``H, K, k1, k2`` and the parameter-space eigenvector of ``k1`` of ``I⁻¹ II`` (batched)."""
    det_i = np.maximum(E * G - F * F, _EPS)
    H = 0.5 * (E * N - 2.0 * F * M + G * L) / det_i
    K = (L * N - M * M) / det_i
    root = np.sqrt(np.maximum(H * H - K, 0.0))
    k1, k2 = H + root, H - root
    # (II − k1 I) v = 0: two candidate rows; take the better conditioned one.
    va = np.stack([-(M - k1 * F), L - k1 * E], axis=1)
    vb = np.stack([N - k1 * G, -(M - k1 * F)], axis=1)
    na, nb = np.linalg.norm(va, axis=1), np.linalg.norm(vb, axis=1)
    v = np.where((na >= nb)[:, None], va, vb)
    nv = np.maximum(na, nb)
    scale = np.abs(L) + np.abs(M) + np.abs(N) + np.abs(k1) * (E + np.abs(F) + G) + _EPS
    umb = nv <= 1e-12 * scale
    v = np.where(umb[:, None], np.array([1.0, 0.0]), v)
    return H, K, k1, k2, v


def _null_vector(C: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors spanning the null space of ``C − λ I`` (``V×3×3`` symmetric, ``λ`` an
    eigenvalue of each): the largest of the three cross products of its rows, and that product's
    squared norm (0 where the eigenvalue is not simple)."""
    a, b, c = C[:, 0, 0] - lam, C[:, 1, 1] - lam, C[:, 2, 2] - lam
    d, e, f = C[:, 0, 1], C[:, 0, 2], C[:, 1, 2]
    # rows (a, d, e), (d, b, f), (e, f, c): their pairwise cross products
    cand = np.empty((len(C), 3, 3))
    cand[:, 0] = np.stack([d * f - e * b, e * d - a * f, a * b - d * d], axis=1)  # r0 × r1
    cand[:, 1] = np.stack([d * c - e * f, e * e - a * c, a * f - d * e], axis=1)  # r0 × r2
    cand[:, 2] = np.stack([b * c - f * f, f * e - d * c, d * f - b * e], axis=1)  # r1 × r2
    nrm = np.einsum("vkj,vkj->vk", cand, cand)
    best = np.argmax(nrm, axis=1)
    rows = np.arange(len(C))
    n2 = nrm[rows, best]
    return cand[rows, best] / np.sqrt(np.maximum(n2, _EPS))[:, None], n2


def _pca_axes(C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e_min, e_max, degenerate)``: unit eigenvectors of the smallest and the largest eigenvalue
    of the symmetric positive semi-definite ``3×3`` matrices ``C`` (``V×3×3``) in closed form, and a
    mask of the degenerate ones (middle eigenvalue ≲ 1e-12 × the largest: a collinear or
    single-point neighbourhood, no plane; or all three equal).

    The eigenvalues by the trigonometric formula (Smith 1961: ``λ = q + 2p cos(φ + 2πk/3)`` with
    ``q = tr C / 3``, ``p² = ‖C − qI‖²_F / 6``, ``cos 3φ = det((C − qI)/p) / 2``), each eigenvector as
    the largest cross product of two rows of ``C − λ I`` (:func:`_null_vector`). The error of
    ``e_min`` is rounding × ``λ_max / (λ_mid − λ_min)``, as LAPACK's; ``e_max`` is ill-defined where
    ``λ_max ≈ λ_mid`` (it is only the frame's x axis). One batched ``eigh`` per 3×3 matrix costs
    several times more.
    """
    a, b, c = C[:, 0, 0], C[:, 1, 1], C[:, 2, 2]
    d, e, f = C[:, 0, 1], C[:, 0, 2], C[:, 1, 2]
    q = (a + b + c) / 3.0
    aq, bq, cq = a - q, b - q, c - q
    p = np.sqrt((aq * aq + bq * bq + cq * cq + 2.0 * (d * d + e * e + f * f)) / 6.0)
    det = aq * (bq * cq - f * f) - d * (d * cq - f * e) + e * (d * f - bq * e)
    with np.errstate(invalid="ignore", divide="ignore"):  # C = q I (p = 0): flagged below
        phi = np.arccos(np.clip(0.5 * det / (p * p * p), -1.0, 1.0)) / 3.0
        lmax = q + 2.0 * p * np.cos(phi)
        lmin = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
        vmin, n2 = _null_vector(C, lmin)
        vmax, _ = _null_vector(C, lmax)
    # λ_mid from the sum of the 2×2 principal minors (λ_max λ_mid + λ_min (λ_max + λ_mid)): exact to
    # rounding where the trigonometric λ_mid loses half the digits (a double eigenvalue near 0)
    minors = (a * b - d * d) + (a * c - e * e) + (b * c - f * f)
    bad = ~(minors > 1e-12 * lmax * lmax) | ~(n2 > 0.0) | ~(p > 0.0)
    return vmin, vmax, bad


def _cholesky_solve_soa(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solutions ``x`` (``n×V``) of the symmetric positive definite systems ``A[:, :, v] x = b[:, v]``
    stored entry-major (``A`` is ``n×n×V``, every entry a contiguous row over the systems; only its
    lower triangle is read) by Cholesky factorisation ``A = L Lᵀ`` and two triangular solves, each
    step one array operation on all ``V`` systems, and a mask of the systems whose factorisation broke
    down (a pivot that is not positive and finite; their ``x`` is garbage).

    ``np.linalg.solve`` runs LAPACK once per system, which for 10×10 systems costs ~3× more than
    the arithmetic.
    """
    n = A.shape[0]
    L = np.empty_like(A)
    with np.errstate(invalid="ignore", divide="ignore"):  # a broken-down factorisation: flagged below
        for j in range(n):
            d = A[j, j] - np.einsum("kv,kv->v", L[j, :j], L[j, :j]) if j else A[j, j].copy()
            np.sqrt(d, out=d)
            L[j, j] = d
            if j + 1 < n:
                t = A[j + 1 :, j] - np.einsum("ikv,kv->iv", L[j + 1 :, :j], L[j, :j]) if j else A[j + 1 :, j]
                L[j + 1 :, j] = t / d
        diag = L[np.arange(n), np.arange(n)]
        bad = ~np.all(np.isfinite(diag) & (diag > 0.0), axis=0)
        y = np.empty_like(b)
        for i in range(n):
            y[i] = (b[i] - np.einsum("kv,kv->v", L[i, :i], y[:i])) / L[i, i]
        x = np.empty_like(b)
        for i in range(n - 1, -1, -1):
            x[i] = (y[i] - np.einsum("kv,kv->v", L[i + 1 :, i], x[i + 1 :])) / L[i, i]
    return x, bad


def _jet_least_squares(u, v, w, zw, expo):
    """Coefficients ``c`` (``V×n``) of the least-squares jets ``zw ≈ Σ_k c_k w u^a_k v^b_k`` and the
    residuals (``V×m``).

    The design rows ``w u^a v^b`` (``n×V×m``, one contiguous ``V×m`` array per monomial, each one
    product of a lower one) give the normal equations entry-major: as ``w`` is 0/1 the entry of a
    pair of rows is the sum of the monomial of the summed exponents, so each monomial sum up to degree
    ``2·degree`` is one dot product of two rows (28 for degree 3, not 55 entries). A tiny
    Tikhonov term only matters for rank-deficient neighbourhoods; the systems are solved by
    :func:`_cholesky_solve_soa`, those where it breaks down (numerically singular) by LU
    (``np.linalg.solve``), and if that fails too, by per-system ``lstsq`` (SVD).
    """
    ab = [tuple(x) for x in expo.tolist()]
    n, nb, m = len(ab), u.shape[0], u.shape[1]
    pos = {x: k for k, x in enumerate(ab)}
    rows = np.empty((n, nb, m))
    for k, (a, b) in enumerate(ab):
        if a == 0 and b == 0:
            rows[k] = w
        elif b > 0:
            np.multiply(rows[pos[(a, b - 1)]], v, out=rows[k])
        else:
            np.multiply(rows[pos[(a - 1, b)]], u, out=rows[k])
    sums = {}
    for p, (ap, bp) in enumerate(ab):
        for q in range(p + 1):
            key = (ap + ab[q][0], bp + ab[q][1])
            if key not in sums:
                sums[key] = np.einsum("vm,vm->v", rows[p], rows[q])
    A = np.empty((n, n, nb))
    for p, (ap, bp) in enumerate(ab):
        for q in range(p + 1):
            A[p, q] = sums[(ap + ab[q][0], bp + ab[q][1])]
            A[q, p] = A[p, q]
    rhs = np.einsum("kvm,vm->kv", rows, zw)
    tr = np.einsum("iiv->v", A) / n
    A[np.arange(n), np.arange(n)] += 1e-12 * np.maximum(tr, _EPS)
    c, bad = _cholesky_solve_soa(A, rhs)
    if bad.any():
        idx = np.flatnonzero(bad)
        M = np.moveaxis(A[:, :, idx], -1, 0)
        try:
            c[:, idx] = np.linalg.solve(M, rhs[:, idx].T[..., None])[..., 0].T
        except np.linalg.LinAlgError:
            for i in idx:
                c[:, i] = np.linalg.lstsq(rows[:, i].T, zw[i], rcond=None)[0]
    res = zw - np.einsum("kv,kvm->vm", c, rows)
    return np.ascontiguousarray(c.T), res


def _jet_block(pts_t, vn_all, idx, mask, start, expo, frame):
    """Fitted jet coefficients (real units) and local frames of the vertices ``start..start+len(idx)``
    (``pts_t`` the ``3×N`` coordinates).

    Coordinates stored component-major (three ``V×m`` arrays: neighbours' x, y, z), so each step
    (the neighbourhoods' covariances, the projections onto the local frames, the monomials, the
    normal equations and the residuals) is a few contiguous array operations.
    """
    nb = len(idx)
    w = mask.astype(np.float64)
    full = bool(mask.all())  # k nearest neighbours: no padding, the weights are all 1
    vn = vn_all[start : start + nb]
    # the neighbours centred at the vertex, one V×m array per coordinate
    P = [c[idx] - c[start : start + nb, None] for c in pts_t]
    if not full:
        for c in P:
            c *= w
    wsum = w.sum(axis=1)

    if frame == "pca":
        # covariance Σ (p − p̄)(p − p̄)ᵀ = Σ p pᵀ − (Σ p)(Σ p)ᵀ / n (p centred at the vertex, so no
        # cancellation worth the name; the eigenvectors' error is rounding / spectral gap either way)
        cnt = np.maximum(wsum, 1.0)
        ps = [c.sum(axis=1) for c in P]
        C = np.empty((nb, 3, 3))
        for i in range(3):
            for j in range(i + 1):
                C[:, i, j] = np.einsum("vm,vm->v", P[i], P[j]) - ps[i] * (ps[j] / cnt)
                C[:, j, i] = C[:, i, j]
        ez, ex, bad = _pca_axes(C)
        # Degenerate PCA (collinear neighbourhood: no plane): fall back to the vertex normal.
        ez = np.where(bad[:, None], vn, ez)
    else:
        ez = vn
        ex = _perpendicular(vn)
    flip = np.where(np.einsum("ij,ij->i", ez, vn) < 0.0, -1.0, 1.0)
    ez = ez * flip[:, None]
    ex = _unit(ex - np.einsum("ij,ij->i", ex, ez)[:, None] * ez)
    ex = np.where(~(np.linalg.norm(ex, axis=1) >= 0.5)[:, None], _perpendicular(ez), ex)  # NaN too
    ey = np.cross(ez, ex)

    # local coordinates (x, y, z) of the neighbours: projections onto the frame
    x, y, z = (P[0] * t[:, 0:1] + P[1] * t[:, 1:2] + P[2] * t[:, 2:3] for t in (ex, ey, ez))
    cnt = np.maximum(wsum - 1.0, 1.0)  # the vertex itself is at distance 0
    h = np.sqrt((x * x + y * y).sum(axis=1) / cnt)
    h = np.where(h > 0, h, 1.0)
    hinv = (1.0 / h)[:, None]
    u, v, zz = x * hinv, y * hinv, z * hinv

    zw = zz if full else zz * w  # padded neighbours are zeroed through the weights
    c, res = _jet_least_squares(u, v, w, zw, expo)
    # RMS height residual of the fit (real units): O(h⁴ |∇³f|) on smooth data, ~σ with vertex noise σ.
    dof = np.maximum(wsum - len(expo), 1.0)
    rms = np.sqrt((res * res).sum(axis=1) / dof) * h
    zc = zz - zw.sum(axis=1, keepdims=True) / np.maximum(wsum, 1.0)[:, None]
    if not full:
        zc *= w
    spread = np.sqrt((zc * zc).sum(axis=1) / np.maximum(wsum, 1.0)) * h
    rms = np.stack([rms, spread, c[:, 0] * h], axis=1)  # + the vertex's signed offset from its jet
    # Undo the scaling: the coefficient of x^a y^b in real units is c'_ab h^(1-a-b).
    c = c * h[:, None] ** (1.0 - expo.sum(axis=1))[None, :]
    return c, ex, ey, ez, rms


def _jet_curvatures(c, ex, ey, ez, rms):
    """Curvatures, principal directions and normal of the fitted jets (coefficients in CGAL order:
    1, x, y, x², xy, y², ...) in world coordinates, and the fit residuals passed through."""
    fx, fy = c[:, 1], c[:, 2]
    fxx, fxy, fyy = 2.0 * c[:, 3], c[:, 4], 2.0 * c[:, 5]
    W = np.sqrt(1.0 + fx * fx + fy * fy)
    E, F, G = 1.0 + fx * fx, fx * fy, 1.0 + fy * fy
    L, M, N = fxx / W, fxy / W, fyy / W
    H, K, k1, k2, vpar = _principal_from_fundamental_forms(E, F, G, L, M, N)
    # Tangent vectors x_u = (1, 0, f_x), x_v = (0, 1, f_y) and the normal, back to world coordinates.
    t_loc = np.stack([vpar[:, 0], vpar[:, 1], vpar[:, 0] * fx + vpar[:, 1] * fy], axis=1)
    n_loc = np.stack([-fx, -fy, np.ones(len(c))], axis=1) / W[:, None]
    basis = np.stack([ex, ey, ez], axis=1)  # V×3(local axis)×3(world)
    dir1 = _unit(np.einsum("vk,vkj->vj", t_loc, basis))
    normal = _unit(np.einsum("vk,vkj->vj", n_loc, basis))
    dir2 = _unit(np.cross(normal, dir1))
    return H, K, k1, k2, dir1, dir2, normal, rms


#: Vertices per jet-fit block at most (its nearest-neighbour query and its fit: ~20 ms; a cancel
#: point before each block the calling thread takes). The blocks are of equal size, as many as a
#: multiple of the threads, so that on small meshes the threads share the work evenly.
_JET_BLOCK = 2048


def _block_size(n: int, threads: int, block: int | None = None) -> int:
    """Vertices per block: ``n`` split into ``ceil(n / block)`` blocks (default :data:`_JET_BLOCK`),
    that count rounded up to a multiple of ``threads``, of equal size (only the last one shorter)."""
    block = _JET_BLOCK if block is None else int(block)
    t = max(1, int(threads))
    count = math.ceil(max(math.ceil(n / block), 1) / t) * t
    return max(math.ceil(n / min(count, max(n, 1))), 1)


#: Threads of the jet fit (the calling thread and helpers): NumPy and the k-d tree release the GIL
#: in their loops, so two blocks run at once on two cores; 1 runs everything in the calling thread.
#: ``CONGVIZ_JET_THREADS`` overrides it (a batch's worker processes set it to 1).
JET_THREADS = max(1, int(os.environ.get("CONGVIZ_JET_THREADS") or min(2, os.cpu_count() or 1)))


def _run_blocks(fn, items, cancel, threads: int, what: str) -> list:
    """``[fn(x) for x in items]`` on ``threads`` threads (the calling thread and helpers taking the
    next item in turn), polling ``cancel`` in the calling thread before every item it takes (so a
    poll comes every ~one item's time, and the polls are the caller's: the app's worker and
    ``benchmarks/bench.py`` see them); a cancel stops the helpers after their current item and raises
    :class:`~congviz.core.linalg.Cancelled`. The results do not depend on ``threads``."""
    out = [None] * len(items)
    if threads <= 1 or len(items) < 2:
        for i, x in enumerate(items):
            if is_cancelled(cancel):
                raise Cancelled(f"{what} cancelled")
            out[i] = fn(x)
        return out
    lock, stop, nxt = threading.Lock(), threading.Event(), [0]

    def take() -> int:
        with lock:
            i = nxt[0]
            nxt[0] += 1
        return i

    def helper() -> None:
        while not stop.is_set():
            i = take()
            if i >= len(items):
                return
            out[i] = fn(items[i])

    with ThreadPoolExecutor(max_workers=threads - 1, thread_name_prefix="congviz-jet") as pool:
        helpers = [pool.submit(helper) for _ in range(threads - 1)]
        try:
            while True:
                if is_cancelled(cancel):
                    raise Cancelled(f"{what} cancelled")
                i = take()
                if i >= len(items):
                    break
                out[i] = fn(items[i])
        except BaseException:
            stop.set()  # the helpers finish their current item; the with-block waits for them
            raise
        for h in helpers:
            h.result()  # a helper's exception
    return out


def jet_fit_curvatures(
    mesh,
    k_neighbors: int = 24,
    ring: int | None = None,
    degree: int = 3,
    frame: str = "pca",
    with_residual: bool = False,
    cancel=None,
) -> VertexCurvatures:
    """Per-vertex curvatures by osculating-jet fitting (Cazals-Pouget, CGAL "Monge via jet fitting").

    Neighbourhood of each vertex: the vertex and its ``k_neighbors`` nearest vertices (default 24,
    as in docs/accuracy.md; with the whole group of equally near vertices that the 24th would split,
    so that on grids the fit does not depend on the order of the vertices), or, when ``ring`` is
    given, the vertices at most ``ring`` edges away (vertices whose ring holds fewer points than the
    polynomial has coefficients fall back to nearest neighbours). ``frame="pca"`` takes the fitting
    direction ``z`` as the eigenvector of the smallest eigenvalue of the neighbourhood covariance
    (CGAL); ``frame="normal"`` uses the area-weighted vertex normal. Either way ``z`` is flipped to
    the winding side.

    In the local frame centred at the vertex (coordinates pre-scaled by the RMS neighbour distance)
    the polynomial ``z = Σ_{a+b<=degree} c_ab x^a y^b`` (constant term included, as in CGAL) is fitted
    by unweighted least squares (batched normal equations), and the curvatures are those of the graph at
    ``(0, 0)``: ``I = [[1+f_x², f_x f_y], [f_x f_y, 1+f_y²]]``, ``II = Hess f / √(1+f_x²+f_y²)``,
    principal curvatures the eigenvalues of ``I⁻¹ II`` (docs/conventions.md sign: with ``z`` outward a sphere
    gives ``−1/R``), directions the tangent images ``v₁ x_u + v₂ x_v`` of its eigenvectors, and the
    normal that of the fitted surface. With ``with_residual`` returns ``(curvatures, residual)``,
    ``residual`` a ``V×3`` array: per vertex the RMS height residual of the fit, the RMS spread
    of the neighbours' heights about their mean and the signed height of the fitted jet at the
    vertex (its offset from the vertex along the fitting direction; length units; the noise detector of
    :mod:`congviz.core.analysis`). ``cancel`` (a ``threading.Event`` or a callable) is polled between
    blocks of vertices; when it is set :class:`congviz.core.linalg.Cancelled` is raised.
    """
    mesh = _as_mesh(mesh)
    if mesh.n_vertices == 0:
        z1, z3 = np.zeros(0), np.zeros((0, 3))
        vc = VertexCurvatures(H=z1, K=z1, k1=z1, k2=z1, dir1=z3, dir2=z3, normal=z3, method="jet")
        return (vc, np.zeros((0, 3))) if with_residual else vc
    if degree < 2:
        raise ValueError("jet fitting needs degree >= 2 to estimate curvature")
    if frame not in ("pca", "normal"):
        raise ValueError(f"frame must be 'pca' or 'normal', got {frame!r}")
    expo = _monomial_exponents(int(degree))
    n_coef = len(expo)
    pts = mesh.vertices
    pts_t = np.ascontiguousarray(np.asarray(pts, dtype=np.float64).T)  # 3×V: one contiguous row per coordinate
    V = mesh.n_vertices
    vn = polling(lambda: area_weighted_vertex_normals(mesh), cancel, "jet fit")
    if ring is None:  # k nearest neighbours
        k = min(max(int(k_neighbors) + 1, n_coef), V)
        # one query over all vertices (the tree's own threads) before the blocks
        knn, knn_mask = polling(lambda: NeighbourTree(pts).query_whole_groups(pts, k, np.uint32),
                                cancel, "jet fit")
    else:
        idx_all, mask_all = _jet_neighbourhoods(mesh, k_neighbors, ring, n_coef)

    size = _block_size(V, JET_THREADS)

    def fit(s: int):
        e = min(s + size, V)
        if ring is None:
            idx = knn[s:e].astype(np.int64)
            mask = np.ones_like(idx, dtype=bool) if knn_mask is None else knn_mask[s:e]
        else:
            idx, mask = idx_all[s:e], mask_all[s:e]
        return _jet_curvatures(*_jet_block(pts_t, vn, idx, mask, s, expo, frame))

    # Blocks of vertices keep the working set in cache (the loop is over blocks, not vertices) and
    # run on JET_THREADS threads; the app's worker and batches can stop the fit between any two
    # blocks (linalg.Cancelled).
    parts = _run_blocks(fit, list(range(0, V, size)), cancel, JET_THREADS, "jet fit")
    H, K, k1, k2, dir1, dir2, normal, fit_rms = (np.concatenate(p) for p in zip(*parts, strict=True))
    vc = VertexCurvatures(H=H, K=K, k1=k1, k2=k2, dir1=dir1, dir2=dir2, normal=normal, method="jet")
    return (vc, fit_rms) if with_residual else vc


def jet_residuals_at(mesh, vertices, k_neighbors: int = 48, degree: int = 3, *, with_curvatures: bool = False):
    """The jet fit's residuals (the ``V×3`` array of :func:`jet_fit_curvatures` with ``with_residual``)
    at the given ``vertices`` only, each fitted through its ``k_neighbors`` nearest neighbours: a fit
    at another scale on a sample of the mesh (the noise rule's scale test, :mod:`congviz.core.policy`).
    ``with_curvatures``: also the fitted jets' principal curvatures, ``(residuals, k1, k2)``."""
    sub = np.asarray(vertices, dtype=np.int64).reshape(-1)
    expo = _monomial_exponents(int(degree))
    V = mesh.n_vertices
    k = min(int(k_neighbors) + 1, V)
    if sub.size == 0 or k < len(expo):
        res = np.full((sub.size, 3), np.nan)
        return (res, res[:, 0].copy(), res[:, 0].copy()) if with_curvatures else res
    pts = np.asarray(mesh.vertices, dtype=np.float64)
    idx, mask = NeighbourTree(pts).query_whole_groups(pts[sub], k)
    # the sample first, so that the fit's block of centres is 0..n-1 (the kernel takes a contiguous block)
    rest = np.ones(V, dtype=bool)
    rest[sub] = False
    perm = np.concatenate([sub, np.flatnonzero(rest)])
    inv = np.empty(V, dtype=np.int64)
    inv[perm] = np.arange(V)
    pts_t = np.ascontiguousarray(pts[perm].T)
    vn = area_weighted_vertex_normals(mesh)[perm]
    fitted = _jet_block(pts_t, vn, inv[idx], np.ones_like(idx, dtype=bool) if mask is None else mask, 0, expo, "pca")
    if not with_curvatures:
        return fitted[4]
    _, _, k1, k2, *_ = _jet_curvatures(*fitted)
    return fitted[4], k1, k2


# ---------------------------------------------------------------------------------------- normal cycles
def edge_dihedral_angles(mesh: TriMesh) -> np.ndarray:
    """Signed dihedral angle per edge in docs/conventions.md sign: negative on convex edges (outward normals).

    The magnitude is the angle between the two face normals; boundary edges get 0.
    """
    ef = mesh.edge_faces
    beta = np.zeros(mesh.n_edges)
    inner = np.flatnonzero(ef[:, 1] >= 0)
    f0, f1 = ef[inner, 0], ef[inner, 1]
    n0, n1 = mesh.face_normals[f0], mesh.face_normals[f1]
    cos = np.einsum("ij,ij->i", n0, n1)
    sin = np.linalg.norm(np.cross(n0, n1), axis=1)
    theta = np.arctan2(sin, cos)
    bc = mesh.face_barycenters
    convex = np.einsum("ij,ij->i", n1 - n0, bc[f1] - bc[f0]) > 0.0
    beta[inner] = np.where(convex, -theta, theta)
    return beta


def normal_cycle_curvatures(mesh, rings: int = 2) -> VertexCurvatures:
    """Per-vertex curvatures from the normal-cycle curvature tensor (Cohen-Steiner & Morvan 2003).

    Per edge the tensor ``β(e) |e| ê êᵀ`` (``β`` the signed dihedral angle, docs/conventions.md sign) is split
    half to each endpoint; the ``rings``-ring sum of these (a sparse ring matrix applied to the
    per-vertex sums, so edges inside the ring count fully and edges leaving it by half, i.e.
    ``|e ∩ B|``) is divided by the ring's barycentric area ``|B|``. The tensor is restricted to the
    tangent plane of the area-weighted vertex normal; with eigenvalues ``λ_max >= λ_min`` and
    eigenvector ``u_max`` of ``λ_max`` the classic swap gives ``k1 = λ_max`` with
    ``dir1 = normal × u_max`` and ``k2 = λ_min`` with ``dir2 = u_max``.
    """
    mesh = _as_mesh(mesh)
    if rings < 1:
        raise ValueError("normal cycles need rings >= 1")
    V = mesh.n_vertices
    e = mesh.edges
    beta = edge_dihedral_angles(mesh)
    d = mesh.vertices[e[:, 1]] - mesh.vertices[e[:, 0]]
    length = np.linalg.norm(d, axis=1)
    dh = d / np.maximum(length, _EPS)[:, None]
    wgt = beta * length
    iu, ju = np.triu_indices(3)
    Te = wgt[:, None] * dh[:, iu] * dh[:, ju]  # E×6 (xx, xy, xz, yy, yz, zz)
    nE = len(e)
    inc = sp.csr_matrix(
        (np.full(2 * nE, 0.5), (np.r_[e[:, 0], e[:, 1]], np.r_[np.arange(nE), np.arange(nE)])),
        shape=(V, nE),
    )
    Tv = inc @ Te
    Av = np.asarray(mesh.vertex_face_matrix @ mesh.face_areas).reshape(-1) / 3.0
    R = ring_matrix(mesh, int(rings))
    TB = np.asarray(R @ Tv)
    AB = np.asarray(R @ Av).reshape(-1)
    TB /= np.maximum(AB, _EPS)[:, None]
    T = np.empty((V, 3, 3))
    T[:, iu, ju] = TB
    T[:, ju, iu] = TB

    n = area_weighted_vertex_normals(mesh)
    t1 = _perpendicular(n)
    t2 = np.cross(n, t1)
    a = np.einsum("vi,vij,vj->v", t1, T, t1)
    b = np.einsum("vi,vij,vj->v", t1, T, t2)
    cc = np.einsum("vi,vij,vj->v", t2, T, t2)
    half = 0.5 * (a + cc)
    root = np.sqrt((0.5 * (a - cc)) ** 2 + b * b)
    lmax, lmin = half + root, half - root
    va = np.stack([b, lmax - a], axis=1)
    vb = np.stack([lmax - cc, b], axis=1)
    na, nb = np.linalg.norm(va, axis=1), np.linalg.norm(vb, axis=1)
    v2 = np.where((na >= nb)[:, None], va, vb)
    umb = np.maximum(na, nb) <= 1e-12 * (np.abs(a) + np.abs(b) + np.abs(cc) + _EPS)
    v2 = np.where(umb[:, None], np.array([1.0, 0.0]), v2)
    v2 = _unit(v2)
    u_max = _unit(v2[:, :1] * t1 + v2[:, 1:] * t2)
    dir1 = _unit(np.cross(n, u_max))
    k1, k2 = lmax, lmin
    return VertexCurvatures(
        H=0.5 * (k1 + k2), K=k1 * k2, k1=k1, k2=k2, dir1=dir1, dir2=u_max, normal=n, method="normal-cycles"
    )


# ---------------------------------------------------------------------------------------- to faces
def vertex_to_face(vc: VertexCurvatures, mesh) -> dict[str, np.ndarray]:
    """Average per-vertex curvatures to faces (arrays named as in :class:`FaceCurvatures`).

    ``H``, ``K``, ``k1``, ``k2`` are the means over the three corners (so ``k1 + k2 = 2H`` still
    holds; ``K`` is the mean of the corners' ``K``, not ``k1 k2`` of the means). ``dir1`` is averaged
    as a line field: the corners' directions are sign-aligned to the first corner's, summed and
    projected into the face plane; ``dir2 = normal × dir1``. ``normal`` is the unit face normal
    (winding side), ``frame`` the face-plane basis ``(t1, t2)`` (``t1`` along the first edge,
    ``t1 × t2 = normal``, as in :func:`congviz.core.curvature.face_curvatures`), ``shape_operator`` the
    symmetric ``2×2`` matrix ``k1 d1 d1ᵀ + k2 d2 d2ᵀ`` in that frame, ``vertex_normal`` the unit mean
    of the corners' normals and ``beta`` its angle to the face normal in degrees.
    """
    mesh = _as_mesh(mesh)
    f = mesh.faces
    H = vc.H[f].mean(axis=1)
    K = vc.K[f].mean(axis=1)
    k1 = vc.k1[f].mean(axis=1)
    k2 = vc.k2[f].mean(axis=1)
    n = mesh.face_normals
    d = vc.dir1[f]  # F×3×3
    sgn = np.sign(np.einsum("fcj,fj->fc", d, d[:, 0]))
    sgn[sgn == 0] = 1.0
    d1 = np.einsum("fc,fcj->fj", sgn, d)
    d1 = d1 - np.einsum("ij,ij->i", d1, n)[:, None] * n
    c = mesh.face_corners
    e0 = c[:, 1] - c[:, 0]
    t1 = _unit(e0 - np.einsum("ij,ij->i", e0, n)[:, None] * n)
    t2 = np.cross(n, t1)
    tiny = np.linalg.norm(d1, axis=1) <= 1e-12 * np.maximum(np.linalg.norm(d, axis=2).sum(axis=1), _EPS)
    d1 = np.where(tiny[:, None], t1, d1)
    d1 = _unit(d1)
    d2 = np.cross(n, d1)
    cs = np.einsum("ij,ij->i", d1, t1)
    sn = np.einsum("ij,ij->i", d1, t2)
    S = np.empty((len(f), 2, 2))
    S[:, 0, 0] = k1 * cs * cs + k2 * sn * sn
    S[:, 1, 1] = k1 * sn * sn + k2 * cs * cs
    S[:, 0, 1] = S[:, 1, 0] = (k1 - k2) * cs * sn
    vn = _unit(vc.normal[f].sum(axis=1))
    cosb = np.clip(np.einsum("ij,ij->i", vn, n), -1.0, 1.0)
    return {
        "H": H,
        "K": K,
        "k1": k1,
        "k2": k2,
        "dir1": d1,
        "dir2": d2,
        "shape_operator": S,
        "frame": np.stack([t1, t2], axis=1),
        "normal": np.array(n),
        "vertex_normal": vn,
        "beta": np.degrees(np.arccos(cosb)),
    }


def vertex_curvatures(mesh, method: str = "jet", **kw) -> VertexCurvatures:
    """Dispatch to :func:`jet_fit_curvatures` (``"jet"``) or :func:`normal_cycle_curvatures`."""
    if method == "jet":
        return jet_fit_curvatures(mesh, **kw)
    if method in ("normal-cycles", "normal_cycles", "nc"):
        return normal_cycle_curvatures(mesh, **kw)
    raise ValueError(f"unknown estimator {method!r}; expected one of {METHODS}")


def estimate_face_curvatures(mesh, method: str = "jet", **kw) -> FaceCurvatures:
    """Face curvatures of a comparison estimator, as a :class:`FaceCurvatures` (``version=0``).

    Per-vertex estimates (``method="jet"`` or ``"normal-cycles"``, keyword arguments passed on)
    averaged to faces by :func:`vertex_to_face`. ``asymmetry`` and ``residual`` are zeros,
    ``complex_eigen`` is all False, ``beta`` is the angle between the averaged estimator normal
    and the face normal.
    """
    mesh = _as_mesh(mesh)
    return face_curvatures_of(vertex_curvatures(mesh, method, **kw), mesh)


def face_curvatures_of(vc: VertexCurvatures, mesh) -> FaceCurvatures:
    """:func:`vertex_to_face` of ``vc`` as a :class:`FaceCurvatures` (see :func:`estimate_face_curvatures`)."""
    mesh = _as_mesh(mesh)
    fa = vertex_to_face(vc, mesh)
    nF = mesh.n_faces
    return FaceCurvatures(
        H=fa["H"],
        K=fa["K"],
        k1=fa["k1"],
        k2=fa["k2"],
        dir1=fa["dir1"],
        dir2=fa["dir2"],
        shape_operator=fa["shape_operator"],
        frame=fa["frame"],
        normal=fa["normal"],
        asymmetry=np.zeros(nF),
        complex_eigen=np.zeros(nF, dtype=bool),
        beta=fa["beta"],
        residual=np.zeros(nF),
        version=0,
    )
