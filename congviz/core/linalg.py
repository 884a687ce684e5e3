"""Linear algebra of the Gauss-Newton steps: conjugate gradients and their preconditioners.

The optimisers (:mod:`congviz.core.optimize`, :mod:`congviz.core.moving`) solve SPD systems
``(Jᵀ J + μ I) x = −g`` in tangent coordinates (two unknowns per free normal, Sect. 5). This
module holds what they share:

- :func:`conjugate_gradients`: preconditioned CG (BLAS-free dot products, warm start, a callback
  per iteration so the caller can report progress or cancel, a stop at non-positive curvature);
- :func:`block_jacobi`: the inverse of the ``k×k`` diagonal blocks of the matrix (one block per
  vertex) as a preconditioner;
- :class:`SparseCholesky`: an exact factorisation (``cholespy``, CHOLMOD) of the assembled normal
  matrix, as a CG preconditioner for reference solves (it holds the interpreter lock while it
  factorises, so the app cannot cancel it: not the default); with ``supernodal=True`` CHOLMOD's
  supernodal method, called through ``ctypes`` in cholespy's own library (:class:`_SupernodalCholmod`),
  on a system OpenBLAS or MKL where one is found (:func:`optimised_blas`), its analysis kept for the
  later factors of a pattern (:class:`SupernodalAnalysis`);
- :func:`normal_matrix_lower`: ``Jᵀ J + shift`` assembled (lower triangle) straight from the
  compact row form of ``J`` (a fixed number of nonzeros per row), with no sparse-sparse product;
- :func:`tangent_bases`: orthonormal bases of the tangent planes of unit vectors.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from congviz.core.scipy_sparse import sp


class Cancelled(Exception):
    """Raised when the caller's cancellation flag is set."""


def is_cancelled(cancel) -> bool:
    """``cancel`` is ``None``, a ``threading.Event`` or a callable returning True to stop."""
    if cancel is None:
        return False
    if hasattr(cancel, "is_set"):
        return bool(cancel.is_set())
    return bool(cancel())


#: Seconds between the polls of :func:`polling` while its step runs.
POLL_INTERVAL = 0.02
#: The helper threads of :func:`polling` still running (a cancelled step finishes on its own).
_STEPS: set = set()
_STEPS_LOCK = threading.Lock()


def polling(fn: Callable, cancel, what: str = "computation"):
    """``fn()``, with ``cancel`` polled every :data:`POLL_INTERVAL` while it runs (raises
    :class:`Cancelled`). For the single passes over a big mesh that cannot poll inside (a k-d tree
    build, a sparse matrix assembly, a sort: each several tenths of a second at 1M faces): ``fn``
    runs in a helper thread — NumPy, SciPy's k-d tree and sparse tools release the interpreter lock
    in those loops — and on a cancel its result is dropped (it is a pure computation). Without a
    ``cancel``, simply ``fn()``."""
    if cancel is None:
        return fn()
    if is_cancelled(cancel):
        raise Cancelled(f"{what} cancelled")
    done = threading.Event()
    result: dict = {}

    def run():
        try:
            result["value"] = fn()
        except BaseException as exc:  # handed to the caller
            result["error"] = exc
        finally:
            done.set()
            with _STEPS_LOCK:
                _STEPS.discard(threading.current_thread())

    step = threading.Thread(target=run, name="congviz-step", daemon=True)
    step.start()
    with _STEPS_LOCK:  # only started steps are listed (another thread may wait for them at once)
        if not done.is_set():  # (a step that already ended has taken itself off, or never will be on)
            _STEPS.add(step)
    while not done.wait(POLL_INTERVAL):
        if is_cancelled(cancel):
            raise Cancelled(f"{what} cancelled")
    if "error" in result:
        raise result["error"]
    return result["value"]


def wait_for_steps(timeout: float | None = None) -> None:
    """Wait until the helper threads of cancelled :func:`polling` steps have ended (the app's worker
    does, after it has reported the cancel: Python's cyclic collector must not run in a thread of
    its own while the GUI thread owns it)."""
    with _STEPS_LOCK:
        steps = list(_STEPS)
    for step in steps:
        step.join(timeout)


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """``x · y`` without BLAS.

    Not ``np.dot``: a threaded BLAS ``ddot`` slows down by an order of magnitude when the cores are
    shared (e.g. with the app's render thread); einsum's own loop does not, and needs no temporary.
    """
    return float(np.einsum("i,i->", x, y))


try:  # the kernel behind ``csr_matrix @ vector`` (scipy's own call), without the dispatch around it
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec_kernel
except ImportError:  # pragma: no cover - another scipy layout: the public product
    _csr_matvec_kernel = None


def csr_matvec(A: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """``A @ x`` for a float64 CSR matrix and a contiguous float64 vector: the same kernel and the same
    numbers as scipy's product, without its type dispatch (~15 µs a call, a few percent of a CG
    iteration at 50k unknowns)."""
    if (_csr_matvec_kernel is None or A.data.dtype != np.float64 or x.dtype != np.float64 or x.ndim != 1
            or not x.flags.c_contiguous or A.indices.dtype != A.indptr.dtype):
        return A @ x
    m, n = A.shape
    if x.shape[0] != n:
        raise ValueError(f"dimension mismatch: {A.shape} @ {x.shape}")
    out = np.zeros(m)
    _csr_matvec_kernel(m, n, A.indptr, A.indices, A.data, x, out)
    return out


def tangent_components(x, y, z):
    """``(t1x, t1y, t1z, t2x, t2y, t2z)`` of :func:`tangent_bases` for the vectors ``(x, y, z)``."""
    inv = 1.0 / np.sqrt(x * x + y * y + z * z)
    x, y, z = x * inv, y * inv, z * inv
    use_x = np.abs(x) < 0.9
    # e × x̂ = (0, z, −y); e × ŷ = (−z, 0, x)
    t1x = np.where(use_x, 0.0, -z)
    t1y = np.where(use_x, z, 0.0)
    t1z = np.where(use_x, -y, x)
    s = 1.0 / np.sqrt(t1x * t1x + t1y * t1y + t1z * t1z)
    t1x *= s
    t1y *= s
    t1z *= s
    return t1x, t1y, t1z, y * t1z - z * t1y, z * t1x - x * t1z, x * t1y - y * t1x


def tangent_bases(e: np.ndarray) -> np.ndarray:
    """``V×2×3`` orthonormal bases ``(t1, t2)`` of the planes orthogonal to the ``e_i`` (normalised first).

    ``t1 = normalize(e × h)`` with the helper ``h = x̂`` (``|e_x| < 0.9``) or ``ŷ``, ``t2 = e × t1``
    (so ``t1 × t2 = e``). Computed per coordinate (1-D loops over the vertices; ``np.cross`` on
    ``V×3`` arrays runs 3-element inner loops).
    """
    e = np.asarray(e, dtype=np.float64)
    T = np.empty((e.shape[0], 2, 3))
    for q, t in enumerate(tangent_components(e[:, 0], e[:, 1], e[:, 2])):
        T[:, q // 3, q % 3] = t
    return T


def tangent_frames(e_planar: np.ndarray) -> np.ndarray:
    """:func:`tangent_bases` in planar form: ``2×3×V`` (``frames[k, d] = T[:, k, d]``, each a
    contiguous row) for the vectors given as the rows of a ``3×V`` array."""
    x, y, z = (np.asarray(c, dtype=np.float64) for c in e_planar)
    F = np.empty((2, 3, x.shape[0]))
    for q, t in enumerate(tangent_components(x, y, z)):
        F[q // 3, q % 3] = t
    return F


class CGResult(NamedTuple):
    x: np.ndarray
    iterations: int
    converged: bool
    #: stopped at a direction ``p`` with ``pᵀ A p <= 0`` (``A`` not positive definite)
    indefinite: bool = False


def conjugate_gradients(A, b, precondition: Callable[[np.ndarray], np.ndarray] | None = None, *, rtol=1e-5,
                        atol=0.0, maxiter=5000, callback=None, x0=None) -> CGResult:
    """Preconditioned CG for SPD ``A`` (anything with ``A @ p``), from ``x0`` (default 0).

    Stops when ``|b − A x| <= max(rtol |b|, atol)`` or after ``maxiter`` iterations
    (``converged=False``). ``precondition(r)`` applies an SPD approximation of ``A⁻¹`` (identity
    if None). ``callback(x)`` is called every iteration (it may raise, e.g. :class:`Cancelled`).
    At a direction of non-positive curvature it stops with the iterate so far and
    ``indefinite=True``.
    """
    if x0 is None:
        x = np.zeros_like(b)
        r = b.copy()
    else:
        x = np.array(x0, dtype=float)
        r = b - A @ x
    bound = max(rtol * float(np.sqrt(dot(b, b))), atol)
    if np.sqrt(dot(r, r)) <= bound:
        return CGResult(x, 0, True)
    z = r.copy() if precondition is None else precondition(r)
    p = z.copy()
    rz = dot(r, z)
    tmp = np.empty_like(p)  # alpha·p and alpha·Ap, formed in place (the same numbers)
    for k in range(1, maxiter + 1):
        Ap = A @ p
        pAp = dot(p, Ap)
        if not pAp > 0.0:  # not SPD along p (e.g. an exact Hessian): stop with what we have
            return CGResult(x, k, False, True)
        alpha = rz / pAp
        x += np.multiply(alpha, p, out=tmp)
        r -= np.multiply(alpha, Ap, out=tmp)
        if callback is not None:
            callback(x)
        if np.sqrt(dot(r, r)) <= bound:
            return CGResult(x, k, True)
        z = r.copy() if precondition is None else precondition(r)
        rz_new = dot(r, z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    return CGResult(x, maxiter, False)


def block_jacobi(blocks: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Preconditioner ``x ↦ blockdiag(B_v)⁻¹ x`` from the ``V×k×k`` SPD diagonal blocks ``B_v``.

    The unknowns are ordered vertex by vertex (``k`` consecutive entries per block). Blocks that
    are (near-)singular are regularised by ``1e-12`` of their largest entry.
    """
    blocks = np.asarray(blocks, dtype=float)
    V, k, _ = blocks.shape
    if k == 2:  # closed form, the hot case (tangent coordinates of the normals)
        ia, ib, ic = _inverse_2x2(blocks[:, 0, 0], 0.5 * (blocks[:, 0, 1] + blocks[:, 1, 0]), blocks[:, 1, 1])
        # y = diag · x + off · (x with the two entries of each block swapped): contiguous products
        # instead of strided ones on the interleaved unknowns (the same sums: ia x0 + ib x1, ic x1 + ib x0)
        diag = np.empty(2 * V)
        diag[0::2], diag[1::2] = ia, ic
        off = np.repeat(ib, 2)

        def apply2(x):
            X = x.reshape(-1, 2)
            y = np.empty_like(x)
            swapped = y.reshape(-1, 2)
            swapped[:, 0], swapped[:, 1] = X[:, 1], X[:, 0]
            y *= off
            y += np.multiply(diag, x, out=np.empty_like(x))
            return y

        return apply2
    reg = blocks + np.eye(k)[None] * (1e-12 * np.abs(blocks).max(axis=(1, 2)) + 1e-300)[:, None, None]
    inv = np.linalg.inv(reg)

    def apply(x):
        return np.einsum("vij,vj->vi", inv, x.reshape(V, k)).reshape(-1)

    return apply


def _inverse_2x2(a, b, c):
    """``(ia, ib, ic)``: the inverse of the symmetric blocks ``[[a, b], [b, c]]`` (near-singular ones:
    determinant 1, see :func:`block_jacobi`)."""
    det = a * c - b * b
    tiny = 1e-12 * np.maximum(np.abs(a), np.abs(c))
    det = np.where(np.abs(det) > tiny * tiny + 1e-300, det, 1.0)
    return c / det, -b / det, a / det


def block_jacobi_planar(b00, b01, b11) -> Callable[[np.ndarray], np.ndarray]:
    """:func:`block_jacobi` of the 2×2 blocks ``[[b00, b01], [b01, b11]]`` for unknowns stored planar,
    ``x = [x_0 | x_1]`` (all first coordinates, then all second ones), the same numbers."""
    ia, ib, ic = _inverse_2x2(np.asarray(b00, dtype=float), np.asarray(b01, dtype=float),
                              np.asarray(b11, dtype=float))

    def apply(x):
        X = x.reshape(2, -1)
        y = np.empty_like(X)
        np.multiply(ia, X[0], out=y[0])
        y[0] += ib * X[1]
        np.multiply(ib, X[0], out=y[1])
        y[1] += ic * X[1]
        return y.reshape(-1)

    return apply


def normal_matrix_lower(J: sp.csr_matrix, shift) -> sp.coo_matrix:
    """Lower triangle of ``Jᵀ J + diag(shift)`` (COO, duplicates not summed) for :class:`SparseCholesky`.

    ``J`` must have the same number of stored entries in every row (the compact form the
    optimisers build: ``2C`` entries per residual). Assembled from the per-row outer products,
    with no sparse-sparse product (those hold the GIL for long).
    """
    R, n = J.shape
    w = int(J.indptr[1] - J.indptr[0]) if R else 0
    if R and not np.all(np.diff(J.indptr) == w):
        raise ValueError("normal_matrix_lower needs the same number of entries in every row of J")
    cols = J.indices.reshape(R, w).astype(np.int32)
    data = J.data.reshape(R, w)
    ii, jj = np.tril_indices(w)
    ci, cj = cols[:, ii], cols[:, jj]
    vals = data[:, ii] * data[:, jj]
    # put every product in the lower triangle of the matrix
    lo, hi = np.minimum(ci, cj), np.maximum(ci, cj)
    # a product with ii != jj but equal columns appears once in the triangle and once mirrored
    vals = np.where((ii != jj)[None, :] & (lo == hi), 2.0 * vals, vals)
    diag = np.arange(n, dtype=np.int32)
    rows = np.concatenate([hi.reshape(-1), diag])
    colsl = np.concatenate([lo.reshape(-1), diag])
    vals = np.concatenate([vals.reshape(-1), np.broadcast_to(np.asarray(shift, dtype=float), (n,))])
    return sp.coo_matrix((vals, (rows, colsl)), shape=(n, n))


def cholesky_available() -> bool:
    try:
        _cholespy()
    except ImportError:  # pragma: no cover - cholespy is a dependency
        return False
    return True


class SparseCholesky:
    """``A = L Lᵀ`` of a sparse SPD matrix (``cholespy``, CHOLMOD), given its lower triangle (COO).

    Calling it applies ``A⁻¹`` (a preconditioner, or an exact solve). ``cancel`` is checked before
    and after the factorisation; cholespy's factorisation holds the interpreter lock (measured:
    0.85 s at 56k faces, 70 s at 0.9M faces on 2 cores), so it is not the default solver.
    ``supernodal``: CHOLMOD's supernodal factorisation (:class:`_SupernodalCholmod`, which releases the
    lock) instead of ``cholespy``'s simplicial one, the same factor to rounding (``ValueError`` likewise
    when ``A`` is not positive definite), where the binding is available (:func:`supernodal_available`);
    ``analysis``: the :class:`SupernodalAnalysis` of an earlier factor, reused when ``A`` has its pattern.
    """

    def __init__(self, lower: sp.coo_matrix, *, cancel=None, supernodal: bool = False,
                 analysis: SupernodalAnalysis | None = None):
        if is_cancelled(cancel):
            raise Cancelled
        self.n = lower.shape[0]
        self.supernodal = bool(supernodal) and self.n > 0 and supernodal_available()
        #: the supernodal factor's :class:`SupernodalAnalysis` (``analysis`` when it has this pattern), else None
        self.analysis = None
        if self.supernodal:
            self._solver = _SupernodalCholmod(lower, analysis)
            self.analysis = self._solver.analysis
        else:
            cholespy = _cholespy()
            CholeskySolverD, MatrixType = cholespy.CholeskySolverD, cholespy.MatrixType
            self._solver = CholeskySolverD(self.n, lower.row.astype(np.int32), lower.col.astype(np.int32),
                                           np.ascontiguousarray(lower.data, dtype=float), MatrixType.COO)
        if is_cancelled(cancel):
            raise Cancelled

    def __call__(self, b: np.ndarray) -> np.ndarray:
        if self.supernodal:
            return self._solver.solve(b)
        x = np.empty_like(b, dtype=float)
        self._solver.solve(np.ascontiguousarray(b, dtype=float), x)
        return x


# ---------------------------------------------------------------- CHOLMOD's supernodal factor (ctypes)
# ``cholespy`` factorises with CHOLMOD's simplicial (column-by-column) method; its extension module
# exports the whole of CHOLMOD (the supernodal module included), whose supernodal method does the
# same factorisation in dense blocks (BLAS-3). The binding below calls those functions directly. The
# offsets are those of CHOLMOD's (int) structs before SuiteSparse 7.2; they are checked against the
# defaults that ``cholmod_start`` writes and the fields ``cholmod_allocate_*`` fill, and any mismatch
# (another CHOLMOD in a later ``cholespy``) leaves ``cholespy``'s own path in use.
_CHOLMOD_SUPERNODAL = 2  # Common->supernodal: CHOLMOD_SIMPLICIAL 0, CHOLMOD_AUTO 1, CHOLMOD_SUPERNODAL 2
_COMMON_BYTES = 1 << 16  # more than the struct's size (about 2.5 kB in CHOLMOD 3-4)
_OFF_SUPERNODAL, _OFF_ZRELAX, _OFF_NRELAX, _OFF_PRINT = 48, 80, 104, 144
_CHOLMOD = None


# ------------------------------------------------------------------ an optimised BLAS under CHOLMOD
# ``cholespy``'s wheel links the reference BLAS and LAPACK, on which the dense blocks of the supernodal
# factorisation run about five times slower than on OpenBLAS (docs/moving-vertices.md "An optimised BLAS
# under the factor"). An LP64 BLAS of the system loaded into the global symbol scope before cholespy's
# module takes the place of those libraries for it: the dynamic linker looks up CHOLMOD's ``dgemm_``,
# ``dsyrk_``, ``dtrsm_``, ``dpotrf_`` there first. NumPy's and SciPy's own OpenBLAS (prefixed names) are
# untouched, and so are the simplicial factor (no BLAS) and every result but the last digits of the
# supernodal one.
#: Optimised BLAS libraries (sonames, in this order) that :func:`optimised_blas` loads when found: OpenBLAS
#: (Debian's ``libopenblas0``), Intel's MKL (``libmkl_rt``, also in the ``mkl`` wheel's ``lib``).
OPTIMISED_BLAS = ("libopenblas.so.0", "libmkl_rt.so.2", "libmkl_rt.so")
#: The environment variable naming the BLAS to load instead (a path or a soname; ``none``: none).
BLAS_VARIABLE = "CONGVIZ_BLAS"
_BLAS: str | None | bool = False  # False: not looked for yet


def optimised_blas() -> str | None:
    """The optimised BLAS that CHOLMOD's supernodal factorisation runs on (its path or soname), or ``None``
    (the reference BLAS of cholespy's wheel): :data:`OPTIMISED_BLAS` or ``$CONGVIZ_BLAS``, loaded
    globally at the first call, which must come before cholespy's module is imported (:func:`_cholespy`;
    afterwards ``None``). It runs on one thread unless ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` or
    ``OMP_NUM_THREADS`` is set: a mesh's supernodes are small, and the optimiser's other work is
    single-threaded. A ``$CONGVIZ_BLAS`` that does not load is a warning, and the reference BLAS stays."""
    global _BLAS
    if _BLAS is not False:
        return _BLAS
    _BLAS = None
    import os
    import sys

    wanted = os.environ.get(BLAS_VARIABLE, "").strip()
    if wanted.lower() == "none" or "cholespy._cholespy_core" in sys.modules or not sys.platform.startswith("linux"):
        return None
    import ctypes

    for name in (wanted,) if wanted else OPTIMISED_BLAS:
        try:
            lib = ctypes.CDLL(name, mode=ctypes.RTLD_GLOBAL)
            lib.dgemm_, lib.dpotrf_  # noqa: B018 - the Fortran BLAS and LAPACK that CHOLMOD calls
        except (OSError, AttributeError) as err:
            if wanted:
                import warnings

                warnings.warn(f"{BLAS_VARIABLE}={wanted}: not an LP64 BLAS with LAPACK ({err}); "
                              "the reference BLAS stays", RuntimeWarning, stacklevel=2)
            continue
        if not any(os.environ.get(v) for v in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")):
            for setter in ("openblas_set_num_threads", "MKL_Set_Num_Threads"):
                if hasattr(lib, setter):
                    getattr(lib, setter)(1)
        _BLAS = name
        break
    return _BLAS


def _cholespy():
    """``cholespy`` with its extension module, imported after :func:`optimised_blas` had its chance."""
    optimised_blas()
    import cholespy
    import cholespy._cholespy_core  # noqa: F401

    return cholespy


def _cholmod():
    """The CHOLMOD functions of ``cholespy``'s extension module (``False`` if unavailable)."""
    global _CHOLMOD
    if _CHOLMOD is not None:
        return _CHOLMOD
    _CHOLMOD = False
    try:
        import ctypes

        core = _cholespy()._cholespy_core

        lib = ctypes.CDLL(core.__file__)
        vp, i, sz = ctypes.c_void_p, ctypes.c_int, ctypes.c_size_t
        for name, res, args in (
                ("cholmod_start", i, [vp]), ("cholmod_finish", i, [vp]),
                ("cholmod_allocate_sparse", vp, [sz, sz, sz, i, i, i, i, vp]), ("cholmod_free_sparse", i, [vp, vp]),
                ("cholmod_allocate_dense", vp, [sz, sz, sz, i, vp]), ("cholmod_free_dense", i, [vp, vp]),
                ("cholmod_analyze", vp, [vp, vp]), ("cholmod_factorize", i, [vp, vp, vp]),
                ("cholmod_free_factor", i, [vp, vp]), ("cholmod_copy_factor", vp, [vp, vp]),
                ("cholmod_change_factor", i, [i, i, i, i, i, vp, vp]),
                ("cholmod_solve2", i, [i, vp, vp, vp, vp, vp, vp, vp, vp])):
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = res, args
        common = ctypes.create_string_buffer(_COMMON_BYTES)
        lib.cholmod_start(common)
        try:
            f64 = np.frombuffer(common, np.float64, 6, 0)  # dbound, grow0, grow1, (grow2, maxrank), switch
            sizes = np.frombuffer(common, np.uint64, 2, 24)  # grow2, maxrank
            ints = np.frombuffer(common, np.int32, 2, _OFF_SUPERNODAL)  # supernodal, final_asis
            relax = np.frombuffer(common, np.float64, 3, _OFF_ZRELAX), np.frombuffer(common, np.uint64, 3, _OFF_NRELAX)
            print_level = int(np.frombuffer(common, np.int32, 1, _OFF_PRINT)[0])
            ok = (f64[1] == 1.2 and f64[2] == 1.2 and f64[5] == 40.0 and tuple(sizes) == (5, 8)
                  and tuple(ints) == (1, 1) and tuple(relax[0]) == (0.8, 0.1, 0.05)
                  and tuple(relax[1]) == (4, 16, 48) and print_level == 3)
            if ok:  # the structs that the binding fills
                A = lib.cholmod_allocate_sparse(3, 3, 5, 1, 1, -1, 1, common)
                D = lib.cholmod_allocate_dense(3, 1, 3, 1, common)
                ok = (A is not None and D is not None
                      and tuple((ctypes.c_size_t * 3).from_address(A)) == (3, 3, 5)
                      and tuple((ctypes.c_int * 6).from_address(A + 64)) == (-1, 0, 1, 0, 1, 1)
                      and tuple((ctypes.c_size_t * 4).from_address(D)) == (3, 1, 3, 3)
                      and tuple((ctypes.c_int * 2).from_address(D + 48)) == (1, 0))
                for free, ptr in ((lib.cholmod_free_sparse, A), (lib.cholmod_free_dense, D)):
                    if ptr is not None:
                        free(ctypes.byref(ctypes.c_void_p(ptr)), common)
        finally:
            lib.cholmod_finish(common)
        if ok:
            _CHOLMOD = lib
    except (ImportError, OSError, AttributeError):  # pragma: no cover - cholespy is a dependency
        pass
    return _CHOLMOD


def supernodal_available() -> bool:
    """Whether :class:`SparseCholesky` can use CHOLMOD's supernodal factorisation."""
    return bool(_cholmod())


class _SupernodalCholmod:
    """CHOLMOD's supernodal ``L Lᵀ`` (its ordering as chosen by ``cholmod_analyze``) of the symmetric
    matrix with lower triangle ``lower`` and its solves, through :func:`_cholmod`'s functions. The
    factor lives in CHOLMOD's memory until this object goes.

    The supernodes are not amalgamated (no explicit zeros in ``L``). On the reference BLAS the factor
    is converted to the simplicial form once it is computed: CHOLMOD's supernodal solve makes a BLAS
    call per supernode, and the supernodes of a mesh's matrix are small, so there it solves 12-60 %
    slower than the simplicial one (docs/moving-vertices.md "Scan scale"); on an optimised BLAS
    (:func:`optimised_blas`) it solves 10 % faster and stays supernodal."""

    def __init__(self, lower: sp.coo_matrix, analysis: SupernodalAnalysis | None = None):
        import ctypes

        lib = self._lib = _cholmod()
        n = self.n = lower.shape[0]
        A = sp.csc_matrix(lower)  # duplicates summed
        A.sum_duplicates()
        A.sort_indices()
        indptr = np.ascontiguousarray(A.indptr, dtype=np.int32)
        indices = np.ascontiguousarray(A.indices, dtype=np.int32)
        data = np.ascontiguousarray(A.data, dtype=np.float64)
        nnz = data.size
        del A
        self._common = ctypes.create_string_buffer(_COMMON_BYTES)
        self._L = self._B = None
        self._X, self._Y, self._E = ctypes.c_void_p(), ctypes.c_void_p(), ctypes.c_void_p()
        lib.cholmod_start(self._common)
        ctypes.c_int.from_buffer(self._common, _OFF_SUPERNODAL).value = _CHOLMOD_SUPERNODAL
        ctypes.c_int.from_buffer(self._common, _OFF_PRINT).value = 0  # no warnings on the standard output
        for k in range(3):  # Common->zrelax, nrelax: only fundamental supernodes
            ctypes.c_double.from_buffer(self._common, _OFF_ZRELAX + 8 * k).value = 0.0
            ctypes.c_size_t.from_buffer(self._common, _OFF_NRELAX + 8 * k).value = 0
        Ap = lib.cholmod_allocate_sparse(n, n, nnz, 1, 1, -1, 1, self._common)  # sorted, packed, lower, real
        if Ap is None:
            raise MemoryError("CHOLMOD could not allocate the matrix")
        try:
            p, i, _nz, x = (ctypes.c_void_p * 4).from_address(Ap + 24)
            ctypes.memmove(p, indptr.ctypes.data, indptr.nbytes)
            ctypes.memmove(i, indices.ctypes.data, indices.nbytes)
            ctypes.memmove(x, data.ctypes.data, data.nbytes)
            del data
            if analysis is not None and analysis.matches(indptr, indices):
                self._L = lib.cholmod_copy_factor(analysis.symbolic, self._common)
            else:
                analysis = None
                self._L = lib.cholmod_analyze(Ap, self._common)
            if self._L is None:
                raise MemoryError("CHOLMOD's analysis failed")
            #: the analysis (kept or new) for the next matrix of this pattern
            self.analysis = analysis or SupernodalAnalysis(self._L, indptr, indices)
            del indptr, indices
            done = lib.cholmod_factorize(Ap, self._L, self._common)
        finally:
            lib.cholmod_free_sparse(ctypes.byref(ctypes.c_void_p(Ap)), self._common)
        if not done:
            raise MemoryError("CHOLMOD's factorisation failed")
        if (ctypes.c_size_t * 2).from_address(self._L)[1] < n:  # L->minor: the first failed pivot
            raise ValueError("the matrix is not positive definite")
        # to the simplicial, packed L Lᵀ (CHOLMOD_REAL, to_ll, not super, packed, monotonic)
        if optimised_blas() is None and not lib.cholmod_change_factor(1, 1, 0, 1, 1, self._L, self._common):
            raise MemoryError("CHOLMOD could not convert the factor")
        self._B = lib.cholmod_allocate_dense(n, 1, n, 1, self._common)
        if self._B is None:
            raise MemoryError("CHOLMOD could not allocate a vector")

    def solve(self, b: np.ndarray) -> np.ndarray:
        import ctypes

        b = np.ascontiguousarray(b, dtype=np.float64)
        ctypes.memmove(ctypes.c_void_p.from_address(self._B + 32).value, b.ctypes.data, 8 * self.n)
        ok = self._lib.cholmod_solve2(0, self._L, self._B, None, ctypes.byref(self._X), None,
                                      ctypes.byref(self._Y), ctypes.byref(self._E), self._common)
        if not ok:
            raise MemoryError("CHOLMOD's solve failed")
        x = np.empty(self.n)
        ctypes.memmove(x.ctypes.data, ctypes.c_void_p.from_address(self._X.value + 32).value, 8 * self.n)
        return x

    def __del__(self):
        import ctypes

        lib = getattr(self, "_lib", None)
        if not lib or getattr(self, "_common", None) is None:
            return
        if self._L is not None:
            lib.cholmod_free_factor(ctypes.byref(ctypes.c_void_p(self._L)), self._common)
        if self._B is not None:
            lib.cholmod_free_dense(ctypes.byref(ctypes.c_void_p(self._B)), self._common)
        for handle in (self._X, self._Y, self._E):
            if handle.value:
                lib.cholmod_free_dense(ctypes.byref(handle), self._common)
        lib.cholmod_finish(self._common)
        self._common = None


class SupernodalAnalysis:
    """CHOLMOD's analysis of a sparsity pattern: its fill-reducing ordering (the better of AMD and METIS)
    and the supernodes, as a symbolic factor, kept for the factorisations of later matrices with the same
    pattern (``SparseCholesky(..., analysis=)``): at a million rows the analysis takes 7 s and a
    factorisation on OpenBLAS 3 s (docs/moving-vertices.md "An optimised BLAS under the factor")."""

    def __init__(self, symbolic, indptr: np.ndarray, indices: np.ndarray):
        import ctypes

        lib = self._lib = _cholmod()
        self._common = ctypes.create_string_buffer(_COMMON_BYTES)
        lib.cholmod_start(self._common)
        ctypes.c_int.from_buffer(self._common, _OFF_PRINT).value = 0
        self.symbolic = lib.cholmod_copy_factor(symbolic, self._common)
        if self.symbolic is None:
            lib.cholmod_finish(self._common)
            self._common = None
            raise MemoryError("CHOLMOD could not copy its analysis")
        self._pattern = self._digest(indptr, indices)

    @staticmethod
    def _digest(indptr: np.ndarray, indices: np.ndarray) -> tuple:
        import hashlib

        h = hashlib.blake2b(np.ascontiguousarray(indptr, dtype=np.int32), digest_size=32)
        h.update(np.ascontiguousarray(indices, dtype=np.int32))
        return indptr.size, indices.size, h.digest()

    def matches(self, indptr: np.ndarray, indices: np.ndarray) -> bool:
        """Whether a matrix (CSC, lower triangle, sorted, duplicates summed) has this pattern (by a
        BLAKE2 digest of its index arrays: the arrays themselves are 4 bytes an entry)."""
        return self._digest(indptr, indices) == self._pattern

    def __del__(self):
        import ctypes

        if getattr(self, "_common", None) is None:
            return
        self._lib.cholmod_free_factor(ctypes.byref(ctypes.c_void_p(self.symbolic)), self._common)
        self._lib.cholmod_finish(self._common)
        self._common = None


def release_free_memory() -> bool:
    """Give the allocator's free pages back to the system (glibc ``malloc_trim``; a no-op elsewhere).

    Arrays below glibc's mmap threshold (which grows to 32 MB after the first large frees) live on the
    heap; an optimiser that makes and drops such arrays every step leaves free holes there that count
    in the resident memory until trimmed. Returns whether anything was released.
    """
    global _MALLOC_TRIM
    if _MALLOC_TRIM is None:
        try:
            import ctypes

            _MALLOC_TRIM = ctypes.CDLL("libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _MALLOC_TRIM = False
    return bool(_MALLOC_TRIM(0)) if _MALLOC_TRIM else False


_MALLOC_TRIM = None
