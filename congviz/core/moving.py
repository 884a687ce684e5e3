"""Joint optimisation of the vertices ``a_i`` and the congruence vectors ``e_i`` (Sect. 5, Table 1, Fig. 11).

:func:`optimize_mesh_and_normals` minimises, at unit average edge length, the weighted sum of
normality (Eq. 7 / 7* / 11), a unit-length penalty, proximity to the input vertices (and, optional,
normals), umbrella fairing of the mesh and of the normals, and orthogonality of the congruence
line to the face (weights :data:`DEFAULT_WEIGHTS`, the paper's Fig. 11 values; presets
:data:`WEIGHT_PRESETS`), by Levenberg-Marquardt / Gauss-Newton on local unknowns
``(δa_v, δt_v, δρ_v)`` with ``e_v = ρ_v u_v`` (unit directions retracted), ``JᵀJ`` matrix-free (for
version 2 ``J`` filled into its pattern, built once; with the factor only its normality and unit
rows stored, the rest applied from coefficients, :class:`_StackedJacobian`) and CG preconditioned by a sparse Cholesky
factor of the normals' tangential block, reused over steps and solves (or 6×6 block-Jacobi);
``bregman_steps`` (weights) more solves with the normal fairing taken relative to the last
solution, ``|L (e − e_k)|²`` (Bregman iteration; the ``denoise`` preset has one). A cancellable run
on a large mesh goes to a child process (:mod:`congviz.core.moving_worker`).
The functional, the method, the measurements (Table 1, the disk with holes, denoising, the Bregman
step) and what did not work are in docs/moving-vertices.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from congviz.core.linalg import (
    Cancelled,
    SparseCholesky,
    block_jacobi,
    conjugate_gradients,
    dot,
    is_cancelled,
    optimised_blas,
    release_free_memory,
    tangent_bases,
)
from congviz.core.mesh import TriMesh, edges_of
from congviz.core.normality import (
    VERSIONS,
    _opposite_edges,
    jacobian_v1,
    jacobian_v2,
    jacobian_v3,
    residual_coefficients,
    residuals_v1,
    residuals_v2,
    residuals_v3,
    unique_edges,
    vertex_jacobian,
)
from congviz.core.optimize import Progress
from congviz.core.scipy_sparse import sp

_dot, _is_cancelled = dot, is_cancelled

#: Default weights at unit average edge length (the paper, Fig. 11).
DEFAULT_WEIGHTS: dict[str, float] = {
    "normality": 1.0,
    "unit": 1.0,
    "proximity": 0.25,
    "normal_proximity": 0.0,
    "mesh_fairing": 1e-6,
    "normal_fairing": 1e-4,
    "orthogonality": 1e-4,
    "bregman_steps": 0,
}

#: Entries of the weights that are not terms of Φ: the number of Bregman steps of the normal fairing.
STEP_COUNTS = ("bregman_steps",)

#: Named weight sets (``resolve_weights(preset=...)``, ``--weights denoise,proximity=0.5``).
#: ``"denoise"`` (docs/moving-vertices.md "Denoising"): strong umbrella fairing
#: of the mesh and moderate fairing of the normals, everything else as in the paper, and one Bregman
#: step of the normal fairing (which gives back the fairing's bias towards constant H).
#: ``"weak-proximity"``: the paper's weights with proximity 1e-3, for Table 1's goal (a normal
#: congruence with the normals near the surface) where the d.o.f. count is ≤ 0 (tori, open meshes
#: with boundary normals fixed): the vertices then move by up to ~0.2 edge lengths.
WEIGHT_PRESETS: dict[str, dict[str, float]] = {
    "paper": dict(DEFAULT_WEIGHTS),
    "denoise": {**DEFAULT_WEIGHTS, "mesh_fairing": 3.0, "normal_fairing": 0.03, "bregman_steps": 1},
    "weak-proximity": {**DEFAULT_WEIGHTS, "proximity": 1e-3},
}

#: ``solver="auto"`` uses the direct factorisation up to this many unknowns (6 per vertex), CG above.
DIRECT_SOLVER_MAX_UNKNOWNS = 3_000

_ORTH_SCALE = np.sqrt(2.0 / 3.0)
#: A face's next and previous corner (``np.take`` along the corners: a third of ``np.roll``'s time)
_NEXT, _PREVIOUS = np.array([1, 2, 0]), np.array([2, 0, 1])


def _edge_vectors(c: np.ndarray) -> np.ndarray:
    """``d[:, q] = c_{q+1} − c_q`` of per-face corner values ``c`` (``F×3×…``): edge ``q`` from corner ``q``."""
    return np.take(c, _NEXT, axis=1) - c


def _face_means(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``F×3``: the mean of the vertex vectors ``x`` over each face's corners."""
    faces = np.asarray(faces)
    return (x[faces[:, 0]] + x[faces[:, 1]] + x[faces[:, 2]]) / 3.0
_EPS = 1e-300
#: Size and seed of the symmetry-breaking perturbation of the initial free normals (see the docstring).
_PERTURBATION = 1e-6
#: The Gauss-Newton engine stops when the gradient (local unknowns) has dropped by this factor.
_GRADIENT_TOLERANCE = 1e-9
_PERTURBATION_SEED = 0
#: ``solver="auto"`` preconditions the normals' turns by a sparse Cholesky factor (:class:`_NormalFactor`,
#: ``"cg-factor"``) up to this many vertices, by the 6×6 blocks above (``"cg"``): with the factor
#: reused over steps (three factorisations a run at 30k-100k faces) it covers the million-face
#: meshes (docs/moving-vertices.md "Scan scale"; the 6×6 blocks were 4.6× slower at 300k faces).
NORMAL_FACTOR_MAX_VERTICES = 600_000
#: ... and up to this many in this process when the caller can cancel (the app): the factorisation
#: holds the interpreter lock (measured: 0.68 s of a 0.81 s build at 50k vertices, 0.14 s of 0.18 s at
#: 15k), so a cancel waits for it. Above, with :data:`WORKER_PROCESS`, the optimisation runs in a child
#: process that a cancel kills (:mod:`congviz.core.moving_worker`); without, the 6×6 block-Jacobi CG.
CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES = 15_000
WORKER_PROCESS = True
#: Reuse the normals' factor over Gauss-Newton steps and solves (mapped to each step's tangent frames)
#: until a step needs more than ``FACTOR_REBUILD_GROWTH ×`` the CG iterations of the step it was built
#: for, plus ``FACTOR_REBUILD_SLACK`` (docs/moving-vertices.md "Scan scale").
FACTOR_REUSE = True
FACTOR_REBUILD_GROWTH = 2.0
FACTOR_REBUILD_SLACK = 10
#: ... and only after a step whose RMS turn of the normals (radians) was below this: while the state
#: moves far (the first steps from noisy data) an old factor costs more CG iterations than a new one.
FACTOR_REUSE_TURN = 0.05
#: Without a factor yet (a run's first steps), :class:`_NormalFactor` first preconditions the turns by
#: its matrix's 2×2 diagonal blocks and factorises only when CG needs more than this many iterations
#: (the first step from the noisy data, λ large and the forcing loose, needs a few: a factorisation
#: then costs more than the whole step; docs/moving-vertices.md "Scan scale").
DEFER_FACTOR = True
DEFERRED_FACTOR_ITERATIONS = 10
#: :class:`_NormalFactor` factorises with CHOLMOD's supernodal method (``SparseCholesky(supernodal=True)``)
#: instead of ``cholespy``'s simplicial one when its matrix has at least this many rows (two per
#: vertex): the same factor, in dense blocks, and the same solves (docs/moving-vertices.md "The factor by
#: CHOLMOD's supernodal method": 7.5 → 4.0-4.4 s at 150k vertices, 62 → 22 s at 500k; at 50k vertices
#: both take 1.2 s and the supernodal solves were slower). ``None``: never.
SUPERNODAL_FACTOR_MIN_ROWS: int | None = 200_000
#: ... and from this many rows on an optimised BLAS (:func:`congviz.core.linalg.optimised_blas`), where the
#: supernodal factorisation is 5× faster and its solves are as fast (docs/moving-vertices.md "An optimised
#: BLAS under the factor": the noisy bunny 9.4-10.4 → 7.1-7.7 s, 100k faces 11.2-12.3 → 8.6-8.9 s).
SUPERNODAL_FACTOR_MIN_ROWS_OPTIMISED_BLAS = 0
#: Groups (faces) per block in :func:`_lower_pattern` and :func:`_tangential_lower`: their temporaries
#: (21 int64 or float64 entries a face) stay small at a million faces.
_PATTERN_CHUNK = 1 << 16
#: Share of the normal fairing's 1-ring matrix (:func:`_fairing_ring`: ``LᵀL`` with its 2-ring entries
#: moved onto the diagonal) in :class:`_NormalFactor` (docs/moving-vertices.md "Scan scale").
_FAIRING_SHARE = 0.5
#: ``normals_deviation_stop``: the vertices count as settled after a step that moved none of them by
#: this many mean edge lengths (docs/moving-vertices.md "Real models").
VERTICES_SETTLED = 1e-2
#: ... and the normals' deviation exceeds the threshold by more than this many times its fall in the
#: last step (a tail of steps contracting by 3/4 or faster takes off at most three times the last one).
DEVIATION_MARGIN = 3.0
#: ``step_tolerance`` of ``--denoise`` (the analysis passes it): a solve that a Bregman solve follows
#: ends after a step that moved no vertex by this many mean edge lengths and turned no normal by this
#: many radians; its result only sets the next solve's start and fairing target (docs/moving-vertices.md
#: "Real models").
DENOISE_STEP_TOLERANCE = 1e-2


@dataclass
class MovingReport:
    """Result of :func:`optimize_mesh_and_normals`.

    ``vertices`` in file units, ``normals`` the optimised ``e_i`` (not renormalised: ``c`` and ``n``
    are the Table 1 sums at unit average edge length for exactly these vectors). ``terms`` holds the
    unweighted sums of squares of every term at the end, ``displacement_max``/``displacement_rms``
    the vertex motion in file units, ``edge_length`` the input's mean edge length (file units).
    """

    vertices: np.ndarray
    normals: np.ndarray
    vertices_initial: np.ndarray
    normals_initial: np.ndarray
    version: int
    c: float
    n: float
    c_initial: float
    n_initial: float
    objective: float
    terms: dict[str, float]
    iterations: int
    seconds: float
    converged: bool
    cancelled: bool
    flipped: np.ndarray
    weights: dict[str, float]
    free_boundary: bool
    displacement_max: float
    displacement_rms: float
    edge_length: float
    solver: str
    solves: int = 0
    cg_iterations: int = 0
    history: list[tuple[float, float]] = field(default_factory=list)
    #: ended by ``normals_deviation_stop`` (the vertices settled, the normals off the moved surface)
    settled: bool = False

    @property
    def n_flipped(self) -> int:
        return int(np.count_nonzero(self.flipped))


# ------------------------------------------------------------------------------ helpers
def resolve_weights(weights: Mapping[str, float] | None, preset: str | None = None) -> dict[str, float]:
    """The weights of ``preset`` (:data:`WEIGHT_PRESETS`, default the paper's) updated by ``weights``.

    Raises ``ValueError`` for unknown presets or names and for negative values.
    """
    if preset is None:
        w = dict(DEFAULT_WEIGHTS)
    elif preset in WEIGHT_PRESETS:
        w = dict(WEIGHT_PRESETS[preset])
    else:
        raise ValueError(f"unknown weight preset {preset!r}; choose from {', '.join(WEIGHT_PRESETS)}")
    for k, v in dict(weights or {}).items():
        if k not in DEFAULT_WEIGHTS:
            raise ValueError(f"unknown weight {k!r}; choose from {', '.join(DEFAULT_WEIGHTS)}")
        v = float(v)
        if not np.isfinite(v) or v < 0:
            raise ValueError(f"weight {k} must be a finite number >= 0, got {v!r}")
        if k in STEP_COUNTS and (v != int(v) or v > 10):
            raise ValueError(f"{k} must be a whole number from 0 to 10, got {v!r}")
        w[k] = v
    return w


def umbrella_laplacian(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """``V×V`` uniform Laplacian ``x_i − mean_{j∈N(i)} x_j``; boundary vertices use boundary neighbours.

    Vertices without neighbours get an empty row.
    """
    faces = np.asarray(faces, dtype=np.int64)
    edges, he_edge = edges_of(faces, n_vertices)
    count = np.bincount(he_edge, minlength=len(edges))
    bnd_edges = edges[count == 1]
    on_bnd = np.zeros(n_vertices, dtype=bool)
    on_bnd[bnd_edges.reshape(-1)] = True
    # interior vertices: all edges; boundary vertices: boundary edges only
    keep_all = edges
    i = np.r_[keep_all[:, 0], keep_all[:, 1]]
    j = np.r_[keep_all[:, 1], keep_all[:, 0]]
    sel = ~on_bnd[i]
    ib = np.r_[bnd_edges[:, 0], bnd_edges[:, 1]]
    jb = np.r_[bnd_edges[:, 1], bnd_edges[:, 0]]
    rows = np.r_[i[sel], ib]
    cols = np.r_[j[sel], jb]
    W = sp.csr_matrix((np.ones(rows.shape[0]), (rows, cols)), shape=(n_vertices, n_vertices))
    deg = np.asarray(W.sum(axis=1)).reshape(-1)
    inv = np.where(deg > 0, 1.0 / np.maximum(deg, 1.0), 0.0)
    has = (deg > 0).astype(float)
    return (sp.diags(has) - sp.diags(inv) @ W).tocsr()


def _face_coeff_matrix(faces: np.ndarray, coeff: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """``R × 3V`` from per-row, per-corner 3-vectors ``coeff`` (R×3×3) on the corners ``faces`` (R×3)."""
    R = faces.shape[0]
    rows = np.repeat(np.arange(R), 9)
    cols = (3 * faces[:, :, None] + np.arange(3)[None, None, :]).reshape(-1)
    return sp.csr_matrix((coeff.reshape(-1), (rows, cols)), shape=(R, 3 * n_vertices))


def orthogonality_residuals(a, faces, e) -> np.ndarray:
    """``F×3`` residuals ``sqrt(2/3) <a_{q+1} − a_q, (e_i + e_j + e_k)/3>`` (edge q from corner q to q+1)."""
    c = np.asarray(a, dtype=np.float64)[faces]
    m = _face_means(np.asarray(e, dtype=np.float64), faces)
    d = _edge_vectors(c)  # d[:, q] = a_{q+1} − a_q
    return _ORTH_SCALE * np.einsum("fqd,fd->fq", d, m)


def _orthogonality_coefficients(a, faces, e):
    """``(rf, ca, ce)``: the corners ``rf`` (``3F×3``) of the rows ``3 f + q`` of
    :func:`orthogonality_residuals` and their coefficient vectors in ``a`` and ``e`` (``3F×3×3``)."""
    a = np.asarray(a, dtype=np.float64)
    F = faces.shape[0]
    c = a[faces]
    m = _face_means(np.asarray(e, dtype=np.float64), faces)
    d = _edge_vectors(c)
    # ∂o_q/∂a: +m at corner q+1, −m at corner q
    ca = np.zeros((F, 3, 3, 3))  # face, row q, corner, xyz
    for q in range(3):
        ca[:, q, (q + 1) % 3] += _ORTH_SCALE * m
        ca[:, q, q] -= _ORTH_SCALE * m
    # ∂o_q/∂e_c = sqrt(2/3) d_q / 3 for every corner c
    ce = np.repeat((_ORTH_SCALE / 3.0) * d[:, :, None, :], 3, axis=2)
    rf = np.repeat(faces[:, None, :], 3, axis=1).reshape(-1, 3)  # rows 3f+q: corners of face f
    return rf, ca.reshape(-1, 3, 3), ce.reshape(-1, 3, 3)


def orthogonality_jacobians(a, faces, e) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """``(∂o/∂a, ∂o/∂e)`` of :func:`orthogonality_residuals` (rows ``3 f + q``)."""
    V = np.asarray(a).shape[0]
    rf, ca, ce = _orthogonality_coefficients(a, faces, e)
    return _face_coeff_matrix(rf, ca, V), _face_coeff_matrix(rf, ce, V)


class _JacobianLayout:
    """The constant sparsity pattern of the version-2 Jacobian, filled from the terms' coefficients.

    Every block of ``J`` (rows: the active terms, columns ``[a, e]``) is built once from its
    coefficient array filled with running numbers; the assembled matrix's data then says where
    every coefficient goes (``target``), and each later Jacobian is the coefficient arrays
    scattered there one by one: no sparse assembly per step (which cost as much as the CG's
    products).
    """

    def __init__(self, prob, terms=None):
        self.prob = prob
        #: the terms whose rows the pattern holds (default: every active term)
        self.terms = list(prob.active if terms is None else terms)
        V = prob.V
        total, blocks = 0, []
        for build, size in zip(self._builders(prob, self.terms), self._sizes(prob, self.terms), strict=True):
            blocks.append(build(np.arange(total + 1, total + size + 1, dtype=np.float64)))
            total += size
        Jid = sp.bmat([[blocks[2 * i], blocks[2 * i + 1]] for i in range(len(blocks) // 2)], format="csr")
        del blocks
        dtype = np.int32 if total < 2**31 else np.int64
        Jid.data -= 1.0  # in place: at a million faces every copy of the data is ~0.8 GB
        perm = Jid.data.astype(dtype)  # entry i of J is coefficient perm[i]
        Jid.data = np.empty(0)
        seen = np.zeros(total, dtype=bool)
        seen[perm] = True
        #: every coefficient lands in one entry of J (no entries summed, e.g. on a face with a repeated vertex)
        self.ok = perm.size == total and bool(seen.all())
        del seen
        #: where every coefficient goes: the coefficient arrays are scattered one by one (no concatenation)
        self.target = np.empty(total, dtype=dtype)
        if self.ok:
            self.target[perm] = np.arange(total, dtype=dtype)
        del perm
        self.indices, self.indptr, self.shape = Jid.indices, Jid.indptr, (Jid.shape[0], 6 * V)

    @staticmethod
    def _sizes(prob, terms):
        """Lengths of :meth:`_raw`'s arrays."""
        V, F = prob.V, prob.faces.shape[0]
        n = {"normality": (9 * F, 9 * F), "unit": (0, 3 * V), "proximity": (3 * V, 0),
             "normal_proximity": (0, 3 * V), "mesh_fairing": (3 * prob.L.nnz, 0),
             "normal_fairing": (0, 3 * prob.L.nnz), "orthogonality": (27 * F, 27 * F)}
        return [m for k in terms for m in n[k]]

    @staticmethod
    def _builders(prob, terms):
        V, f = prob.V, prob.faces
        rf = np.repeat(f[:, None, :], 3, axis=1).reshape(-1, 3)
        unit_rows, unit_cols = np.repeat(np.arange(V), 3), np.arange(3 * V)
        kron = sp.kron(prob.L, sp.identity(3, format="csr"), format="csr")
        eye = sp.identity(3 * V, format="csr")

        def empty(rows):
            return lambda d: sp.csr_matrix((rows, 3 * V))

        def like(M):
            return lambda d: sp.csr_matrix((d, M.indices, M.indptr), shape=M.shape)

        out = []
        for k in terms:
            if k == "normality":
                out += [lambda d: _face_coeff_matrix(f, d.reshape(-1, 3, 3), V)] * 2
            elif k == "unit":
                out += [empty(V), lambda d: sp.csr_matrix((d, (unit_rows, unit_cols)), shape=(V, 3 * V))]
            elif k == "proximity":
                out += [like(eye), empty(3 * V)]
            elif k == "normal_proximity":
                out += [empty(3 * V), like(eye)]
            elif k == "mesh_fairing":
                out += [like(kron), empty(3 * V)]
            elif k == "normal_fairing":
                out += [empty(3 * V), like(kron)]
            else:  # orthogonality
                out += [lambda d: _face_coeff_matrix(rf, d.reshape(-1, 3, 3), V)] * 2
        return out

    def _raw(self, prob, x):
        """The coefficient arrays of every block (weighted), one at a time in the builders' order
        (the constant blocks' arrays kept from the first call)."""
        a, e = prob.split(x)
        V, f, sw = prob.V, prob.faces, prob.sw
        const = self.__dict__.setdefault("_const", {})
        none = np.empty(0)
        for k in self.terms:
            w = sw[k]
            if k == "normality":
                yield (-w * _opposite_edges(e, f)).reshape(-1)
                yield (w * _opposite_edges(a, f)).reshape(-1)
            elif k == "unit":
                yield none
                yield (2.0 * w) * e.reshape(-1)
            elif k in ("proximity", "normal_proximity", "mesh_fairing", "normal_fairing"):
                if k not in const:
                    const[k] = (np.full(3 * V, w) if "proximity" in k else
                                w * sp.kron(prob.L, sp.identity(3, format="csr"), format="csr").data)
                first = k in ("proximity", "mesh_fairing")
                yield const[k] if first else none
                yield none if first else const[k]
            else:
                _, ca, ce = _orthogonality_coefficients(a, f, e)
                del ce  # rebuilt below once ca is consumed: one 3F×9 array fewer alive at the peak
                yield w * ca.reshape(-1)
                del ca
                c = a[f]
                yield w * np.repeat((_ORTH_SCALE / 3.0) * _edge_vectors(c)[:, :, None, :], 3,
                                    axis=2).reshape(-1)

    def jacobian(self, x) -> sp.csr_matrix:
        data = np.empty(self.target.size)
        start = 0
        for piece in self._raw(self.prob, x):
            data[self.target[start:start + piece.size]] = piece
            start += piece.size
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)


class _OrthogonalityRows:
    """The orthogonality rows of ``J`` (weighted, ``3 f + q``) applied without storing them.

    ``o_fq = √(2/3) <d_q, m_f>`` with ``d_q = a_{q+1} − a_q`` and ``m_f`` the mean of the face's
    ``e``: ``J_o dx = k (p_{q+1} − p_q + <d_q, δm_f>)`` with ``p_c = <δa_c, m_f>`` (``k = √w √(2/3)``),
    and ``J_oᵀ y`` gives corner ``c`` the vertex part ``k m_f (y_{c−1} − y_c)`` and the normal part
    ``(k/3) Σ_q y_q d_q``. ``p`` is a sparse product ``P`` with 3 entries per corner (``m_f``), ``δm``
    one with the constant averaging matrix ``A`` of the corners, ``<d_q, ·>`` a block-diagonal ``D``:
    18 numbers per face change per step instead of the 54 entries of these rows, more than half of
    ``J`` (docs/moving-vertices.md "Memory").
    """

    def __init__(self, a, e, faces, weight: float, pattern=None):
        self.faces, self.V, self.k = faces, a.shape[0], float(np.sqrt(weight)) * _ORTH_SCALE
        F, V = faces.shape[0], self.V
        c = a[faces]
        self.d = _edge_vectors(c)  # F×3 (q)×3
        self.m = _face_means(e, faces)
        self.pattern = pattern if pattern is not None else self.constant_pattern(faces, V)
        corner_cols, face_cols, indptr, self.A = self.pattern
        #: row 3 f + c: ⟨·, m_f⟩ on the coordinates of corner c
        self.P = sp.csr_matrix((np.repeat(self.m, 3, axis=0).reshape(-1), corner_cols, indptr), shape=(3 * F, 3 * V))
        #: row 3 f + q: ⟨d_q, ·⟩ on the face's three numbers (block-diagonal)
        self.D = sp.csr_matrix((self.d.reshape(-1), face_cols, indptr), shape=(3 * F, 3 * F))
        self.shape = (3 * F, 6 * V)

    @staticmethod
    def constant_pattern(faces, V: int):
        """``(columns of P, columns of D, their row pointer, A)``: what stays the same at every step.
        ``A`` (``3F×3V``) averages the face's corners, row ``3 f + t`` for coordinate ``t``."""
        F = faces.shape[0]
        dtype = np.int32 if 3 * V < 2**31 and 9 * F < 2**31 else np.int64
        t = np.arange(3)
        corner_cols = (3 * faces[:, :, None] + t[None, None, :]).reshape(-1).astype(dtype)
        face_cols = np.repeat(3 * np.arange(F, dtype=dtype)[:, None] + t.astype(dtype)[None, :], 3, axis=0).reshape(-1)
        indptr = np.arange(0, 9 * F + 1, 3, dtype=dtype)
        mean_cols = (3 * faces[:, None, :] + t[None, :, None]).reshape(-1).astype(dtype)
        A = sp.csr_matrix((np.full(9 * F, 1.0 / 3.0), mean_cols, indptr), shape=(3 * F, 3 * V))
        return corner_cols, face_cols, indptr, A

    def matvec(self, dx: np.ndarray) -> np.ndarray:
        V = self.V
        p = (self.P @ dx[: 3 * V]).reshape(-1, 3)
        out = np.take(p, _NEXT, axis=1)
        out -= p
        out = out.reshape(-1)
        out += self.D @ (self.A @ dx[3 * V:])
        out *= self.k
        return out

    def rmatvec_add(self, y: np.ndarray, out: np.ndarray) -> None:
        """``out += J_oᵀ y``."""
        V = self.V
        y3 = y.reshape(-1, 3)
        z = np.take(y3, _PREVIOUS, axis=1)  # corner c: y_{c−1} − y_c
        z -= y3
        z *= self.k
        out[: 3 * V] += self.P.T @ z.reshape(-1)
        out[3 * V:] += self.A.T @ (self.D.T @ (self.k * y))

    def tocsr(self) -> sp.csr_matrix:
        """The rows as a sparse matrix (what :func:`orthogonality_jacobians` gives, weighted)."""
        rf = np.repeat(self.faces[:, None, :], 3, axis=1).reshape(-1, 3)
        F = self.faces.shape[0]
        ca = np.zeros((F, 3, 3, 3))
        for q in range(3):
            ca[:, q, (q + 1) % 3] += self.k * self.m
            ca[:, q, q] -= self.k * self.m
        ce = np.repeat((self.k / 3.0) * self.d[:, :, None, :], 3, axis=2)
        return sp.hstack([_face_coeff_matrix(rf, ca.reshape(-1, 3, 3), self.V),
                          _face_coeff_matrix(rf, ce.reshape(-1, 3, 3), self.V)], format="csr")


class _StoredRows:
    """Rows of ``J`` held as a sparse matrix (the terms filled into :class:`_JacobianLayout`)."""

    def __init__(self, J: sp.csr_matrix):
        self.J, self.JT, self.shape = J, J.T, J.shape  # J.T: a CSC view, its product needs no conversion

    def matvec(self, dx: np.ndarray) -> np.ndarray:
        return self.J @ dx

    def rmatvec_add(self, y: np.ndarray, out: np.ndarray) -> None:
        out += self.JT @ y

    def tocsr(self) -> sp.csr_matrix:
        return self.J


class _ConstantRows:
    """The rows ``√w M x`` of a quadratic term, ``M`` the identity (proximity) or the umbrella
    Laplacian ``L`` (fairing), on the vertices (``part`` 0) or the normals (1), applied to the
    ``V×3`` coordinates: ``L`` once instead of the ``3·nnz(L)`` entries of ``L ⊗ I₃`` in ``J``."""

    def __init__(self, sw: float, L: sp.csr_matrix | None, part: int, V: int):
        self.sw, self.L, self.V = float(sw), L, V
        self.cols = slice(3 * V * part, 3 * V * (part + 1))
        self.LT = None if L is None else L.T
        self.shape = (3 * V, 6 * V)

    def matvec(self, dx: np.ndarray) -> np.ndarray:
        x = dx[self.cols]
        out = x * self.sw if self.L is None else (self.L @ x.reshape(self.V, 3)).reshape(-1)
        if self.L is not None:
            out *= self.sw
        return out

    def rmatvec_add(self, y: np.ndarray, out: np.ndarray) -> None:
        if self.L is None:
            out[self.cols] += self.sw * y
        else:
            out[self.cols] += self.sw * (self.LT @ y.reshape(self.V, 3)).reshape(-1)

    def tocsr(self) -> sp.csr_matrix:
        M = sp.identity(3 * self.V, format="csr") if self.L is None else sp.kron(self.L, sp.identity(3), format="csr")
        empty = sp.csr_matrix((3 * self.V, 3 * self.V))
        return sp.hstack([self.sw * M, empty] if self.cols.start == 0 else [empty, self.sw * M], format="csr")


class _StackedJacobian:
    """``J`` as a stack of row blocks in the order of the terms: the normality and unit-length rows
    filled into their pattern (:class:`_StoredRows`), the quadratic terms' rows by
    :class:`_ConstantRows`, the orthogonality rows by :class:`_OrthogonalityRows`: a fifth of the
    entries of ``J`` stored (docs/moving-vertices.md "Memory"). Supports ``J @ dx``, ``J.T @ y`` and
    :meth:`tocsr` (tests, the rare fallbacks)."""

    def __init__(self, blocks: list):
        self.blocks = blocks
        self.shape = (sum(b.shape[0] for b in blocks), blocks[0].shape[1])
        self.T = _TransposedStack(blocks, self.shape[1])  # no reference back to self (a cycle)

    @property
    def stored_entries(self) -> int:
        return sum(b.J.nnz for b in self.blocks if isinstance(b, _StoredRows))

    def __matmul__(self, dx: np.ndarray) -> np.ndarray:
        return np.concatenate([b.matvec(dx) for b in self.blocks])

    def tocsr(self) -> sp.csr_matrix:
        return sp.vstack([b.tocsr() for b in self.blocks], format="csr")

    def toarray(self) -> np.ndarray:
        return self.tocsr().toarray()


class _TransposedStack:
    """``Jᵀ`` of a :class:`_StackedJacobian`."""

    def __init__(self, blocks: list, n: int):
        self.blocks, self.n = blocks, n

    def __matmul__(self, y: np.ndarray) -> np.ndarray:
        out = np.zeros(self.n)
        start = 0
        for b in self.blocks:
            b.rmatvec_add(y[start:start + b.shape[0]], out)
            start += b.shape[0]
        return out


class _Problem:
    """Residual blocks and Jacobians at unit edge length; variables ``x = [a (3V), e (3V)]``."""

    def __init__(self, a0, faces, e_target, version, weights):
        self.a0 = a0
        #: ``b`` of the normal fairing ``|L e − b|²`` (0; ``L e_k`` in a Bregman step)
        self.normal_fairing_target = 0.0
        self.faces = faces
        self.V = a0.shape[0]
        self.version = version
        self.w = weights
        self.sw = {k: np.sqrt(v) for k, v in weights.items()}
        self.edges = unique_edges(faces) if version == 3 else None
        self.L = umbrella_laplacian(faces, self.V)
        self.e_target = e_target
        self._layout = self._layout_rest = self._orth_pattern = None
        self.active = [k for k in ("normality", "unit", "proximity", "normal_proximity", "mesh_fairing",
                                   "normal_fairing", "orthogonality") if weights[k] > 0 or k in ("normality", "unit")]

    def row_counts(self) -> dict[str, int]:
        """Number of residuals of every active term, in the order of :meth:`residual`'s blocks."""
        V, F = self.V, self.faces.shape[0]
        n = {"normality": F if self.version != 3 else self.edges.shape[0], "unit": V, "orthogonality": 3 * F}
        return {k: n.get(k, 3 * V) for k in self.active}

    def split(self, x):
        V = self.V
        return x[: 3 * V].reshape(V, 3), x[3 * V:].reshape(V, 3)

    def normality(self, a, e):
        if self.version == 1:
            return residuals_v1(a, self.faces, e)
        if self.version == 2:
            return residuals_v2(a, self.faces, e)
        return residuals_v3(a, self.edges, e)

    def terms(self, x) -> dict[str, np.ndarray]:
        """Unweighted residual vectors of every active term."""
        a, e = self.split(x)
        out = {}
        for k in self.active:
            if k == "normality":
                out[k] = self.normality(a, e)
            elif k == "unit":
                out[k] = np.einsum("ij,ij->i", e, e) - 1.0
            elif k == "proximity":
                out[k] = (a - self.a0).reshape(-1)
            elif k == "normal_proximity":
                out[k] = (e - self.e_target).reshape(-1)
            elif k == "mesh_fairing":
                out[k] = (self.L @ a).reshape(-1)
            elif k == "normal_fairing":
                out[k] = (self.L @ e - self.normal_fairing_target).reshape(-1)
            elif k == "orthogonality":
                out[k] = orthogonality_residuals(a, self.faces, e).reshape(-1)
        return out

    def residual(self, x) -> np.ndarray:
        t = self.terms(x)
        return np.concatenate([self.sw[k] * t[k] for k in self.active])

    def jacobian(self, x, stacked: bool = False):
        """``J`` at ``x``; for version 2 from :class:`_JacobianLayout` (the pattern built once), with
        ``stacked`` (and orthogonality on) as a :class:`_StackedJacobian` (its orthogonality rows not stored)."""
        if self.version == 2:
            if stacked:
                if self._layout_rest is None:
                    layout = _JacobianLayout(self, ["normality", "unit"])
                    self._layout_rest = layout if layout.ok else False
                if self._layout_rest:
                    return self._stacked_jacobian(x)
            if self._layout is None:
                layout = _JacobianLayout(self)
                self._layout = layout if layout.ok else False
            if self._layout:
                return self._layout.jacobian(x)
        return self.assembled_jacobian(x)

    def _stacked_jacobian(self, x) -> _StackedJacobian:
        """The blocks of :class:`_StackedJacobian` in the order of :attr:`active` (normality and unit
        length first, orthogonality last)."""
        blocks = [_StoredRows(self._layout_rest.jacobian(x))]
        for k in self.active[2:]:
            if k == "orthogonality":
                a, e = self.split(x)
                orth = _OrthogonalityRows(a, e, self.faces, self.w[k], self._orth_pattern)
                self._orth_pattern = orth.pattern
                blocks.append(orth)
            else:
                blocks.append(_ConstantRows(self.sw[k], self.L if "fairing" in k else None,
                                            int(k in ("normal_proximity", "normal_fairing")), self.V))
        return _StackedJacobian(blocks)

    def assembled_jacobian(self, x) -> sp.csr_matrix:
        """``J`` at ``x`` assembled block by block."""
        a, e = self.split(x)
        V, f = self.V, self.faces
        I3 = sp.identity(3, format="csr")
        blocks = []
        for k in self.active:
            if k == "normality":
                Ja = vertex_jacobian(a, f, e, self.version, edges=self.edges)
                if self.version == 1:
                    Je = jacobian_v1(a, f, e)
                elif self.version == 2:
                    Je = jacobian_v2(a, f, V)
                else:
                    Je = jacobian_v3(a, self.edges, V)
            elif k == "unit":
                rows = np.repeat(np.arange(V), 3)
                Ja = sp.csr_matrix((V, 3 * V))
                Je = sp.csr_matrix((2.0 * e.reshape(-1), (rows, np.arange(3 * V))), shape=(V, 3 * V))
            elif k == "proximity":
                Ja, Je = sp.identity(3 * V, format="csr"), sp.csr_matrix((3 * V, 3 * V))
            elif k == "normal_proximity":
                Ja, Je = sp.csr_matrix((3 * V, 3 * V)), sp.identity(3 * V, format="csr")
            elif k == "mesh_fairing":
                Ja, Je = sp.kron(self.L, I3, format="csr"), sp.csr_matrix((3 * V, 3 * V))
            elif k == "normal_fairing":
                Ja, Je = sp.csr_matrix((3 * V, 3 * V)), sp.kron(self.L, I3, format="csr")
            else:  # orthogonality
                Ja, Je = orthogonality_jacobians(a, f, e)
            blocks.append([self.sw[k] * Ja, self.sw[k] * Je])
        return sp.bmat(blocks, format="csr")

    def objective(self, x) -> float:
        r = self.residual(x)
        return dot(r, r)


# ------------------------------------------------------------------------------ compact blocks of ĴᵀĴ
def _scatter_blocks(idx: np.ndarray, C: np.ndarray, V: int) -> np.ndarray:
    """``V×3×3``: ``Σ C_qc C_qcᵀ`` over the rows ``q`` and corners ``c`` with ``idx[q, c] = v``
    (``C``: ``Q×k×3``, ``idx``: ``Q×k``)."""
    flat, Cf = idx.reshape(-1), C.reshape(-1, 3)
    out = np.empty((V, 3, 3))
    for s in range(3):
        for t in range(s, 3):
            out[:, s, t] = out[:, t, s] = np.bincount(flat, Cf[:, s] * Cf[:, t], minlength=V)
    return out


def _fairing_column_sums(prob) -> np.ndarray:
    """``Σ_r L_rv²`` per vertex (the diagonal of ``LᵀL``)."""
    if getattr(prob, "_l2", None) is None:
        prob._l2 = np.asarray(prob.L.multiply(prob.L).sum(axis=0)).reshape(-1)
    return prob._l2


def _fairing_edges(prob) -> np.ndarray:
    """The mesh's ``E×2`` edges ``(v, w)`` with ``v > w`` (cached): the 2×2 blocks of the normal fairing's
    1-ring in the factor's pattern (:func:`_lower_pattern`, :func:`_fairing_ring`)."""
    if getattr(prob, "_edges_vw", None) is None:
        prob._edges_vw = np.ascontiguousarray(unique_edges(prob.faces)[:, ::-1])  # sorted pairs, reversed
    return prob._edges_vw


def _fairing_ring(prob) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(edges, c, diagonal)``: the normal fairing's ``LᵀL`` restricted to the 1-ring pattern, with the
    row sums of its dropped 2-ring entries added to the diagonal, as the weighted graph Laplacian
    ``Σ_e c_e (δ_v − δ_w)(δ_v − δ_w)ᵀ`` over the ``E×2`` ``edges`` ``e = (v, w)`` (``v > w``),
    ``c_e = −(LᵀL)_vw``, whose diagonal is ``Σ_{e∋v} c_e`` (the rows of ``LᵀL`` sum to 0). It is
    ``LᵀL + (D − E)`` with ``E ≥ 0`` the dropped entries and ``D`` their row sums (a diagonally
    compensated drop), hence positive semidefinite, and it vanishes on constant fields like ``LᵀL``."""
    cached = getattr(prob, "_ring", None)
    if cached is None:
        edges = _fairing_edges(prob)
        LtL = (prob.L.T @ prob.L).tocsr()
        LtL.sort_indices()
        # (LᵀL)_vw of every edge by one search in the sorted (row, column) keys; 0 where it is no entry
        # (an edge between two boundary vertices that is not a boundary edge, with no common neighbour)
        keys = np.repeat(np.arange(prob.V, dtype=np.int64), np.diff(LtL.indptr)) * prob.V + LtL.indices
        wanted = edges[:, 0].astype(np.int64) * prob.V + edges[:, 1]
        at = np.minimum(np.searchsorted(keys, wanted), max(keys.size - 1, 0))
        c = -np.where(keys[at] == wanted, LtL.data[at], 0.0) if keys.size else np.zeros(len(edges))
        del LtL, keys, wanted, at
        cached = prob._ring = (edges, c, np.bincount(edges.reshape(-1), np.repeat(c, 2), minlength=prob.V))
    return cached


def compact_blocks(prob, x: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices' ``V×3×3`` diagonal blocks of ``ĴᵀĴ`` and the diagonal of the lengths ``ρ_v``
    (``Ĵ = J diag(I, B_v)``), from the per-face coefficients of the terms (no Jacobian, no pattern):
    for version 2 the same numbers as :meth:`_BlockPattern.blocks` (``n = 3``) and its
    ``rho_diagonal``, in a fraction of the time and memory (docs/moving-vertices.md "Scan scale")."""
    a, e = prob.split(x)
    V, faces, w = prob.V, prob.faces, prob.w
    u = B[:, :, 2]
    l2 = _fairing_column_sums(prob)
    blocks = np.zeros((V, 3, 3))
    rho = np.zeros(V)
    # normality (Eq. 7*): ∂r/∂a_c = −(opposite edges of e)_c, ∂r/∂e_c = (opposite edges of a)_c
    blocks += w["normality"] * _scatter_blocks(faces, _opposite_edges(e, faces), V)
    Ge = _opposite_edges(a, faces)
    rho += w["normality"] * np.bincount(faces.reshape(-1), np.einsum("fcd,fcd->fc", Ge, u[faces]).reshape(-1) ** 2,
                                        minlength=V)
    # unit length: ∂/∂e_v = 2 e_v, so ⟨2 e_v, u_v⟩² = 4 ρ_v²
    rho += w["unit"] * 4.0 * np.einsum("vd,vd->v", e, u) ** 2
    blocks += (w["proximity"] + w["mesh_fairing"] * l2)[:, None, None] * np.eye(3)[None]
    rho += w["normal_proximity"] + w["normal_fairing"] * l2
    if w["orthogonality"] > 0:
        # ∂o_q/∂a: ±√(2/3) m_f at the ends of edge q (each corner: two rows), ∂o_q/∂e_c = √(2/3) d_q / 3
        m = _face_means(e, faces)
        mm = (2.0 * _ORTH_SCALE**2) * np.einsum("fi,fj->fij", m, m)
        flat = faces.reshape(-1)
        for s_ in range(3):
            for t in range(s_, 3):
                blocks[:, s_, t] += w["orthogonality"] * np.bincount(flat, np.repeat(mm[:, s_, t], 3), minlength=V)
                if t != s_:
                    blocks[:, t, s_] = blocks[:, s_, t]
        c = a[faces]
        d = _edge_vectors(c)  # F×3 (q)×3
        du = np.matmul(u[faces], d.transpose(0, 2, 1))  # ⟨d_q, u_c⟩ (F×c×q)
        rho += w["orthogonality"] * (_ORTH_SCALE / 3.0) ** 2 * np.bincount(flat, (du**2).sum(axis=2).reshape(-1),
                                                                          minlength=V)
    return blocks, rho


def _tangential_lower(prob, x: np.ndarray, B: np.ndarray, shift: np.ndarray, fairing: float = 0.0) -> sp.coo_matrix:
    """Lower triangle of the tangential ``2V×2V`` block of ``ĴᵀĴ`` from the 1-ring terms (normality,
    orthogonality, normal proximity; unit length has no tangential part), plus ``fairing`` times the
    normal fairing's 1-ring matrix :func:`_fairing_ring` (``⊗ I₃``) in the tangent frames, plus
    ``diag(shift)``: per face (version 3: per edge for normality) the lower entries of the outer
    products of the compact coefficients of the tangential unknowns, the normality row and the three
    orthogonality rows summed column by column, and one ``2×2`` block per edge of the fairing, summed
    into the pattern of :func:`_lower_pattern` (built once): what :class:`_NormalFactor` factors. No
    ``6×6`` matrix per face and no sort per build."""
    a, e = prob.split(x)
    V, faces, w = prob.V, prob.faces, prob.w
    Tt = B[:, :, :2]  # V×3×2: ρ t1, ρ t2
    idx, coeff = residual_coefficients(a, faces, e, prob.version, edges=prob.edges)
    groups = [(idx, [(np.einsum("qcd,qcdt->qct", coeff, Tt[idx]), w["normality"])])]
    del coeff
    if w["orthogonality"] > 0:
        cf = a[faces]
        d = _edge_vectors(cf)
        Tf = Tt[faces]
        orth = [((_ORTH_SCALE / 3.0) * np.einsum("fd,fcdt->fct", d[:, q], Tf), w["orthogonality"]) for q in range(3)]
        del Tf
        if prob.version != 3:  # the normality rows are per face too
            groups[0][1].extend(orth)
        else:
            groups.append((faces, orth))
        del orth
    rows, cols, targets = _lower_pattern(prob, [g[0] for g in groups], _fairing_edges(prob))
    data = np.zeros(rows.size)
    rho2 = np.einsum("vi,vi->v", Tt[:, :, 0], Tt[:, :, 0])
    if fairing > 0.0:
        edges, c, ring_diagonal = _fairing_ring(prob)
        # Πᵀ (the ring ⊗ I₃) Π with Π = diag(ρ_v T_v): −c_e (ρ_v T_v)ᵀ (ρ_w T_w) per edge, ρ_v² Σ c_e on the diagonal
        blocks = np.matmul(Tt[edges[:, 0]].transpose(0, 2, 1), Tt[edges[:, 1]])
        blocks *= -fairing * c[:, None, None]
        data += np.bincount(targets[-2], blocks.reshape(-1), minlength=rows.size)
        del blocks
        shift = shift + fairing * np.repeat(ring_diagonal * rho2, 2)
    for (gidx, terms), target in zip(groups, targets, strict=False):
        # per group the Gram matrix Σ_t w_t c_t c_tᵀ of its rows' coefficients (2k×2k), a block of groups
        # at a time (its temporaries), and its lower entries in the order of the targets
        Q, il, jl = gidx.shape[0], *np.tril_indices(2 * gidx.shape[1])
        vals = np.empty((Q, il.size))
        for lo in range(0, Q, _PATTERN_CHUNK):
            Cw = np.stack([np.sqrt(wt) * C[lo:lo + _PATTERN_CHUNK].reshape(-1, 2 * gidx.shape[1])
                           for C, wt in terms], axis=1)
            vals[lo:lo + _PATTERN_CHUNK] = np.einsum("qti,qtj->qij", Cw, Cw)[:, il, jl]
        del terms
        data += np.bincount(target, vals.reshape(-1), minlength=rows.size)
        del vals
    groups.clear()
    data += np.bincount(targets[-1], shift + w["normal_proximity"] * np.repeat(rho2, 2), minlength=rows.size)
    return sp.coo_matrix((data, (rows, cols)), shape=(2 * V, 2 * V))


def _lower_pattern(prob, groups: list[np.ndarray], edges: np.ndarray):
    """``(rows, cols, targets)`` of :func:`_tangential_lower`, built once per problem: the distinct
    lower-triangle entries (row-major) of the ``2V×2V`` tangential block that the corner sets
    ``groups`` (``Q×k`` vertex indices, one per group), the ``E×2`` ``edges`` (``v > w``) and the
    diagonal touch, and for every group (then the ``2×2`` blocks ``(v, w)`` of the edges; last the
    diagonal) where each of its lower ``2k×2k`` entries per row lands.

    The pattern is made of ``2×2`` blocks: one per distinct vertex pair ``v > w`` (sorted) and the
    diagonal blocks' lower triangles. Row ``2v + i`` holds the pairs of ``v`` in order (columns
    ``2w, 2w + 1``), then ``2v .. 2v + i``, so an entry's place follows from its pair's index: only
    the vertex pairs are sorted, not the entries (a seventh as many keys)."""
    cached = getattr(prob, "_lower", None)
    if cached is not None:
        return cached
    V, n = prob.V, 2 * prob.V
    slots = [np.triu_indices(gidx.shape[1], 1) for gidx in groups]
    pair_keys = [(np.maximum(g[:, s], g[:, t]) * V + np.minimum(g[:, s], g[:, t])).reshape(-1)
                 for g, (s, t) in zip((np.asarray(g, dtype=np.int64) for g in groups), slots, strict=True)]
    edges = np.asarray(edges, dtype=np.int64)
    pair_keys.append(edges[:, 0] * V + edges[:, 1])
    sizes = np.cumsum([k.size for k in pair_keys])[:-1]
    keys, inverse = np.unique(np.concatenate(pair_keys), return_inverse=True)
    del pair_keys
    pv, pw = keys // V, keys % V
    off = pv != pw  # a group with a repeated vertex: that "pair" is a diagonal block
    low_count = np.bincount(pv[off], minlength=V)  # off-diagonal pairs per vertex
    first = np.concatenate([[0], np.cumsum(low_count)[:-1]])  # index (among those pairs) of v's first
    rank = np.full(keys.size, -1, dtype=np.int64)
    rank[off] = np.arange(int(off.sum())) - first[pv[off]]
    row_len = (2 * low_count[:, None] + np.arange(1, 3)[None, :]).reshape(-1)  # rows 2v, 2v + 1
    indptr = np.concatenate([[0], np.cumsum(row_len)])
    dtype = np.int32 if n < 2**31 and indptr[-1] < 2**31 else np.int64

    def place(vh, i, vl, j, pair):
        """Positions of the lower entries (2 vh + i, 2 vl + j) (vh ≥ vl; ``pair``: index in ``keys``)."""
        diagonal = vh == vl
        col = np.where(diagonal, 2 * low_count[vh], 2 * rank[pair]) + j
        return (indptr[2 * vh + i] + col).astype(dtype)

    targets = []
    for g, (s, t), inv in zip(groups, slots, np.split(inverse, sizes)[:-1], strict=False):
        g = np.asarray(g, dtype=np.int64)
        Q, k = g.shape
        inv = inv.reshape(Q, -1)
        il, jl = np.tril_indices(2 * k)  # the group's lower entries in its 2k unknowns
        r_slot, c_slot, ir, jc = il // 2, jl // 2, il % 2, jl % 2
        out = np.empty((Q, il.size), dtype=dtype)
        for lo in range(0, Q, _PATTERN_CHUNK):  # a block of groups at a time: int64 temporaries stay small
            gq, hi = g[lo:lo + _PATTERN_CHUNK], min(Q, lo + _PATTERN_CHUNK)
            pair_of = np.zeros((hi - lo, k, k), dtype=np.int64)  # pair index of the slots (s, t)
            pair_of[:, s, t] = pair_of[:, t, s] = inv[lo:hi]
            vr, vc = gq[:, r_slot], gq[:, c_slot]  # groups × entries
            swap = vr < vc  # the entry lies above the diagonal: its mirror is stored
            vh, vl = np.where(swap, vc, vr), np.where(swap, vr, vc)
            i, j = np.where(swap, jc, ir), np.where(swap, ir, jc)
            # a diagonal entry (same vertex) with i < j (the slot pair's mirror) is stored as (j, i)
            lo_first = (vh == vl) & (i < j)
            i, j = np.where(lo_first, j, i), np.where(lo_first, i, j)
            out[lo:hi] = place(vh, i, vl, j, pair_of[:, r_slot, c_slot])
        targets.append(out.reshape(-1))
    edge_pair = np.split(inverse, sizes)[-1]
    # entry (e, i, j) of the edges' blocks: (2v + i, 2w + j)
    targets.append(place(*np.broadcast_arrays(edges[:, 0, None, None], np.arange(2)[None, :, None],
                                              edges[:, 1, None, None], np.arange(2)[None, None, :],
                                              edge_pair[:, None, None])).reshape(-1))
    diag = np.arange(n)
    targets.append((indptr[diag] + 2 * low_count[diag // 2] + diag % 2).astype(dtype))
    # the pattern itself: every pair's 2×2 block and every diagonal block's lower triangle
    cols = np.empty(int(indptr[-1]), dtype=dtype)
    po = np.flatnonzero(off)
    for i in range(2):
        for j in range(2):
            cols[indptr[2 * pv[po] + i] + 2 * rank[po] + j] = 2 * pw[po] + j
    v = np.arange(V)
    for i, j in ((0, 0), (1, 0), (1, 1)):
        cols[indptr[2 * v + i] + 2 * low_count[v] + j] = 2 * v + j
    rows = np.repeat(np.arange(n, dtype=dtype), row_len)
    prob._lower = (rows, cols, targets)
    return prob._lower


def displacement_stats(vertices, vertices_initial) -> tuple[float, float]:
    """Largest and RMS distance of the moved ``vertices`` from ``vertices_initial`` (0 without vertices)."""
    disp = np.linalg.norm(np.asarray(vertices) - np.asarray(vertices_initial), axis=1)
    return (float(disp.max()), float(np.sqrt(np.mean(disp**2)))) if disp.size else (0.0, 0.0)


def faired_normals_deviation(mesh: TriMesh, normals) -> float:
    """Median angle (degrees) between ``normals`` and the area-weighted vertex normals of ``mesh``."""
    n = np.asarray(normals, dtype=np.float64)
    length = np.linalg.norm(n, axis=1)
    cos = np.einsum("ij,ij->i", n, mesh.area_weighted_normals) / np.where(length > 0, length, np.nan)
    return float(np.nanmedian(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))) if len(n) else 0.0


# ------------------------------------------------------------------------------ Gauss-Newton engine
class _BlockPattern:
    """Groups the nonzeros of ``J`` (columns ``[a (3V), e (3V)]``) by (row, vertex), for the 6×6 blocks of JᵀJ."""

    def __init__(self, J: sp.csr_matrix, V: int):
        self.indptr, self.indices = J.indptr.copy(), J.indices.copy()
        rows = np.repeat(np.arange(J.shape[0], dtype=np.int64), np.diff(J.indptr))
        cols = J.indices.astype(np.int64)
        is_e = cols >= 3 * V
        vert = np.where(is_e, cols - 3 * V, cols) // 3
        self.slot = cols % 3 + 3 * is_e
        uniq, self.inv = np.unique(rows * V + vert, return_inverse=True)
        self.group_vertex = uniq % V
        self.n_groups = uniq.size
        self.V = V

    def matches(self, J: sp.csr_matrix) -> bool:
        return np.array_equal(J.indptr, self.indptr) and np.array_equal(J.indices, self.indices)

    def blocks(self, data: np.ndarray, B: np.ndarray, n: int = 6) -> np.ndarray:
        """``V×n×n`` diagonal blocks of ``Ĵᵀ Ĵ`` with ``Ĵ = J diag(I, B_v)`` (``B``: ``V×3×3``); ``n = 3``:
        the vertices' blocks only."""
        G = np.zeros((self.n_groups, 6))
        G[self.inv, self.slot] = data
        if n == 6:
            G[:, 3:] = np.einsum("kj,kjl->kl", G[:, 3:], B[self.group_vertex])
        out = np.empty((self.V, n, n))
        for s in range(n):
            for t in range(s, n):
                out[:, s, t] = out[:, t, s] = np.bincount(self.group_vertex, G[:, s] * G[:, t], minlength=self.V)
        if n == 3:
            # the diagonal of the lengths ρ_v (their column of Ĵ is J's e_v columns times u_v = B_v[:, 2])
            g_rho = np.einsum("kj,kj->k", G[:, 3:], B[self.group_vertex, :, 2])
            self.rho_diagonal = np.bincount(self.group_vertex, g_rho * g_rho, minlength=self.V)
        return out


class _GNOperator:
    """``Ĵᵀ Ĵ + λ I`` applied matrix-free, ``Ĵ = J diag(I, B_v) P`` (``P``: mask of the free unknowns).

    ``B_v = [ρ_v t1_v, ρ_v t2_v, u_v]`` maps the local unknowns of ``e_v = ρ_v u_v`` (a tangent
    rotation of ``u_v`` and a change of length ``ρ_v``) to ``de_v``. No sparse-sparse products.
    """

    def __init__(self, J: sp.csr_matrix, B: np.ndarray, free: np.ndarray, V: int):
        self.J, self.JT = J, J.T  # J.T is a CSC view: its matvec needs no conversion
        self.B, self.free, self.V = B, free, V
        self.lam = 0.0

    def expand(self, p: np.ndarray) -> np.ndarray:
        """Local unknowns → ``dx = [da, de]``."""
        V = self.V
        p = p * self.free
        de = np.einsum("vij,vj->vi", self.B, p[3 * V:].reshape(V, 3)).reshape(-1)
        return np.concatenate([p[: 3 * V], de])

    def reduce(self, g: np.ndarray) -> np.ndarray:
        """Gradient in ``x`` → gradient in the local unknowns."""
        V = self.V
        ge = np.einsum("vij,vi->vj", self.B, g[3 * V:].reshape(V, 3)).reshape(-1)
        return np.concatenate([g[: 3 * V], ge]) * self.free

    def __matmul__(self, p: np.ndarray) -> np.ndarray:
        return self.reduce(self.JT @ (self.J @ self.expand(p))) + self.lam * p

    def assembled(self) -> sp.csr_matrix:
        """``Ĵᵀ Ĵ + λ I`` as a sparse matrix (for the direct solver; small meshes only)."""
        V = self.V
        vi, i, j = np.arange(V)[:, None, None], np.arange(3)[None, :, None], np.arange(3)[None, None, :]
        rows = np.r_[np.arange(3 * V), (3 * V + 3 * vi + i + 0 * j).reshape(-1)]
        cols = np.r_[np.arange(3 * V), (3 * V + 3 * vi + j + 0 * i).reshape(-1)]
        vals = np.r_[np.ones(3 * V), self.B.reshape(-1)]
        E = sp.csr_matrix((vals, (rows, cols)), shape=(6 * V, 6 * V)) @ sp.diags(self.free)
        Jh = self.J @ E
        A = (Jh.T @ Jh).tocsr() + sp.diags(self.lam + (1.0 - self.free))
        return A.tocsr()


def _block_preconditioner(blocks: np.ndarray, free: np.ndarray, lam: float):
    """Inverse of the per-vertex 6×6 blocks (unknowns ``a_v`` and ``e_v``) of the shifted normal matrix."""
    V = blocks.shape[0]
    fm = np.concatenate([free[: 3 * V].reshape(V, 3), free[3 * V:].reshape(V, 3)], axis=1)
    Bk = blocks * fm[:, :, None] * fm[:, None, :]
    Bk = Bk + np.eye(6)[None] * (lam + (1.0 - fm))[:, :, None]
    # robust against (near-)singular blocks
    Bk += np.eye(6)[None] * (1e-12 * np.abs(Bk).max(axis=(1, 2)) + 1e-300)[:, None, None]
    Binv = np.linalg.inv(Bk) * fm[:, :, None] * fm[:, None, :]

    def apply(x):
        y = np.concatenate([x[: 3 * V].reshape(V, 3), x[3 * V:].reshape(V, 3)], axis=1)
        z = np.einsum("vij,vj->vi", Binv, y)
        return np.concatenate([z[:, :3].reshape(-1), z[:, 3:].reshape(-1)])

    return apply


class _NormalFactor:
    """Preconditioner of :func:`_gauss_newton`'s steps: the normals' turns by a sparse Cholesky factor.

    The slow modes of the joint system are tangential turns of the normals (the normality residual
    barely sees a tilt shared by a face's corners; only the weak orthogonality and fairing terms
    hold it), which the 6×6 per-vertex blocks cannot resolve. The factor is that of the tangential
    block of ``ĴᵀĴ`` (unknowns ``δt_v``, two per vertex) built from the terms with the 1-ring pattern
    of the mesh (normality, unit length, orthogonality, normal proximity) plus :data:`_FAIRING_SHARE`
    of the normal fairing ``w LᵀL`` with its 2-ring entries moved onto the diagonal
    (:func:`_fairing_ring`; the 2-ring coupling would double the factor's cost): it keeps the
    fairing's coupling of neighbouring turns, which is what holds the smooth turn fields, the slowest
    modes; the lengths ``δρ_v`` and the vertices are preconditioned by their diagonal (3×3 for the
    vertices) blocks.
    """

    def __init__(self, prob, x, blocks: np.ndarray, rho_diagonal: np.ndarray, B: np.ndarray, free: np.ndarray,
                 lam: float, cancel=None, deferred: bool = False):
        V = self.V = prob.V
        fa, fe = free[: 3 * V].reshape(V, 3), free[3 * V:].reshape(V, 3)
        shift = lam + (1.0 - fe[:, :2].reshape(-1))
        lower = _tangential_lower(prob, x, B, shift, _FAIRING_SHARE * prob.w["normal_fairing"])
        if is_cancelled(cancel):
            raise Cancelled
        #: ``deferred``: the turns by the 2×2 diagonal blocks of the matrix until :meth:`factorize`
        self.deferred = deferred
        if deferred:
            self.lower = lower
            self.factor = _diagonal_blocks_inverse(lower, V)
        else:
            self.factor = _factorize(prob, lower, cancel)
        self.prob = prob
        del lower
        self.ft = fe[:, :2].reshape(-1)
        #: the tangent frames (columns, V×3×2) of the factor's unknowns ``δt_v``
        self.frames = B[:, :, :2] / np.maximum(np.linalg.norm(B[:, :, 0], axis=1), _EPS)[:, None, None]
        self.map = None
        self.rho_inv = fe[:, 2] / (rho_diagonal + lam)
        self._vertex_blocks(blocks, fa, lam)

    def factorize(self, cancel=None) -> None:
        """The sparse Cholesky factor of a deferred preconditioner's matrix (``ValueError`` if it is not
        positive definite in floating point: the diagonal blocks stay)."""
        self.factor = _factorize(self.prob, self.lower, cancel)
        self.deferred = False
        del self.lower

    def _vertex_blocks(self, blocks, fa, lam):
        Ba = blocks[:, :3, :3] * fa[:, :, None] * fa[:, None, :] + np.eye(3)[None] * (lam + (1.0 - fa))[:, :, None]
        Ba += np.eye(3)[None] * (1e-12 * np.abs(Ba).max(axis=(1, 2)) + 1e-300)[:, None, None]
        self.Ba_inv = np.linalg.inv(Ba) * fa[:, :, None] * fa[:, None, :]

    def refresh(self, blocks: np.ndarray, rho_diagonal: np.ndarray, B: np.ndarray, free: np.ndarray,
                lam: float) -> None:
        """Reuse the factor at a later state: the vertices' 3×3 blocks ``blocks`` and the lengths'
        diagonal ``rho_diagonal`` of this step, and the map of this step's tangent frames (``B``) onto the
        factor's: ``C_v = T_fᵀ T_v`` (2×2), so the factor acts on ``C δt`` and its answer goes back by
        ``Cᵀ`` (the frames of :func:`tangent_bases` jump where the helper axis switches; a state that
        moved a little keeps the factor's turns wherever the frames are mapped)."""
        V = self.V
        fa, fe = free[: 3 * V].reshape(V, 3), free[3 * V:].reshape(V, 3)
        self._vertex_blocks(blocks, fa, lam)
        self.rho_inv = fe[:, 2] / (rho_diagonal + lam)
        T = B[:, :, :2] / np.maximum(np.linalg.norm(B[:, :, 0], axis=1), _EPS)[:, None, None]
        self.map = np.einsum("vdi,vdj->vij", self.frames, T)  # C_v = T_fᵀ T_v

    def __call__(self, y: np.ndarray) -> np.ndarray:
        V = self.V
        za = np.matmul(self.Ba_inv, y[: 3 * V].reshape(V, 3, 1))[:, :, 0]
        ye = y[3 * V:].reshape(V, 3)
        yt = ye[:, :2] if self.map is None else np.einsum("vij,vj->vi", self.map, ye[:, :2])
        zt = (self.factor(np.ascontiguousarray(yt).reshape(-1) * self.ft) * self.ft).reshape(V, 2)
        if self.map is not None:
            zt = np.einsum("vji,vj->vi", self.map, zt)
        ze = np.concatenate([zt, (ye[:, 2] * self.rho_inv)[:, None]], axis=1)
        return np.concatenate([za.reshape(-1), ze.reshape(-1)])


def _factorize(prob, lower: sp.coo_matrix, cancel) -> SparseCholesky:
    """The normals' factor of ``lower``; a supernodal one reuses the analysis (ordering, supernodes) of
    the run's earlier factors, whose pattern (:func:`_lower_pattern`) is the same."""
    factor = SparseCholesky(lower, cancel=cancel, supernodal=_supernodal(prob.V),
                            analysis=getattr(prob, "_factor_analysis", None))
    prob._factor_analysis = factor.analysis
    return factor


def _supernodal(V: int) -> bool:
    """Whether the normals' factor of ``V`` vertices is CHOLMOD's supernodal one
    (:data:`SUPERNODAL_FACTOR_MIN_ROWS`, or :data:`SUPERNODAL_FACTOR_MIN_ROWS_OPTIMISED_BLAS` on an
    optimised BLAS; ``None``: never)."""
    rows = SUPERNODAL_FACTOR_MIN_ROWS
    if rows is None:
        return False
    if optimised_blas() is not None:
        rows = min(rows, SUPERNODAL_FACTOR_MIN_ROWS_OPTIMISED_BLAS)
    return 2 * V >= rows


def _diagonal_blocks_inverse(lower: sp.coo_matrix, V: int):
    """``y ↦ D⁻¹ y`` with ``D`` the 2×2 diagonal blocks of the symmetric matrix whose lower triangle
    (duplicates summed) is ``lower``."""
    L = sp.csr_matrix(lower, shape=(2 * V, 2 * V))  # (duplicates summed)
    a, b = L.diagonal(), L.diagonal(-1)[0::2]  # b: the entries (2v + 1, 2v)
    blocks = np.empty((V, 2, 2))
    blocks[:, 0, 0], blocks[:, 1, 1] = a[0::2], a[1::2]
    blocks[:, 0, 1] = blocks[:, 1, 0] = b
    return block_jacobi(blocks)


def _factor_preconditioner(prob, x, J, blocks, rho_diagonal, B, free, lam, cancel, stats):
    """The step's preconditioner for ``solver="cg-factor"``: the last :class:`_NormalFactor` (kept in
    ``stats["factor"]``) mapped to this step's frames, or a new one when there is none, when
    :data:`FACTOR_REUSE` is off, after a step that turned the normals by :data:`FACTOR_REUSE_TURN`
    or more, or when the reused factor's last CG count exceeded
    :data:`FACTOR_REBUILD_GROWTH` times that of the step it was built for (plus
    :data:`FACTOR_REBUILD_SLACK`)."""
    old = stats.get("factor")
    if (FACTOR_REUSE and old is not None
            and stats.get("turn", np.inf) < FACTOR_REUSE_TURN
            and stats.get("factor_last", 0) <= FACTOR_REBUILD_GROWTH * old[1] + FACTOR_REBUILD_SLACK):
        old[0].refresh(blocks, rho_diagonal, B, free, lam)
        return old[0]
    first = old is None
    # the old factor goes before the new one is built: two factors and the new one's matrix at once
    # were the peak of the memory (docs/moving-vertices.md "Memory")
    old = stats.pop("factor", None)
    del old
    release_free_memory()
    try:
        # no factor yet (the first steps): the diagonal blocks first, the factor only if CG needs more
        # than DEFERRED_FACTOR_ITERATIONS iterations with them (the first step of a run needs a few)
        f = _NormalFactor(prob, x, blocks, rho_diagonal, B, free, lam, cancel, deferred=DEFER_FACTOR and first)
    except ValueError:  # not positive definite in floating point: the 6×6 blocks instead
        Jc = J.tocsr() if isinstance(J, _StackedJacobian) else J
        return _block_preconditioner(_BlockPattern(Jc, prob.V).blocks(Jc.data, B), free, lam)
    if f.deferred:
        return f
    stats["factor"] = [f, None]
    return f


def _count_factor_iterations(stats, n: int) -> None:
    """Records the CG count of a step preconditioned by the kept factor (the first one after a build
    is the factor's reference count)."""
    if "factor" not in stats:
        return
    if stats["factor"][1] is None:
        stats["factor"][1] = max(n, 1)
    stats["factor_last"] = n


def _polar(e: np.ndarray):
    rho = np.linalg.norm(e, axis=1)
    u = e / np.where(rho > 0, rho, 1.0)[:, None]
    u[rho == 0] = (1.0, 0.0, 0.0)
    return rho, u


def _gauss_newton(prob, x, free, *, use, rtol, max_iterations, tolerance, progress, cancel, t0, c_n, stats,
                  history, it_offset=0, it_total=None, step_tolerance=0.0, last=True):
    """Levenberg-Marquardt / Gauss-Newton on ``(a, ρ, u)`` with the unit vectors ``u_v`` retracted.

    Returns ``(x, phi, iterations, converged)``; on :class:`Cancelled` the last accepted state is in
    ``stats["x"]``, ``stats["phi"]``, ``stats["iterations"]``.
    """
    V = prob.V
    r = prob.residual(x)
    phi = dot(r, r)
    lam = 1e-4
    pattern = None
    it = 0
    converged = False
    g_first = None

    def cb():
        stats["cg_iterations"] += 1
        if _is_cancelled(cancel):
            raise Cancelled

    while it < max_iterations:
        if _is_cancelled(cancel):
            raise Cancelled
        a, e = prob.split(x)
        rho, u = _polar(e)
        T = tangent_bases(u).transpose(0, 2, 1)  # V×3×2: the tangent basis as columns
        B = np.concatenate([T * rho[:, None, None], u[:, :, None]], axis=2)  # V×3×3: [ρ t1, ρ t2, u]
        J = op = None  # the last step's Jacobian goes before the new one is made
        release_free_memory()  # and the heap's holes of the last step with it (docs/moving-vertices.md "Memory")
        compact = use == "cg-factor" and prob.version == 2
        J = prob.jacobian(x, stacked=compact)
        if not compact and (pattern is None or not pattern.matches(J)):
            pattern = _BlockPattern(J, V)
        op = _GNOperator(J, B, free, V)
        g = op.reduce(J.T @ r)
        gnorm = float(np.sqrt(_dot(g, g)))
        if g_first is None:
            g_first = gnorm
        if gnorm <= _GRADIENT_TOLERANCE * g_first or gnorm == 0.0:
            converged = True
            break
        if compact:
            blocks, rho_diagonal = compact_blocks(prob, x, B)
        else:
            blocks = pattern.blocks(J.data, B, 3 if use == "cg-factor" else 6)
            rho_diagonal = getattr(pattern, "rho_diagonal", None)
        accepted = False
        precondition = None
        while not accepted:
            op.lam = lam
            stats["solves"] += 1
            if use == "direct":
                import scipy.sparse.linalg as spla  # here: it loads scipy.linalg, a tenth of every start-up

                step = spla.spsolve(op.assembled().tocsc(), -g) * free
            elif use == "cg-factor":
                # the factor is reused over steps (and solves) while its CG counts stay near those of
                # the step it was built for (docs/moving-vertices.md "Scan scale"); a rejected step's
                # retry (a larger λ) keeps it
                if precondition is None:
                    precondition = _factor_preconditioner(prob, x, J, blocks, rho_diagonal, B, free, lam, cancel,
                                                          stats)
                eta = rtol * min(100.0, max(1.0, 100.0 * gnorm / g_first)) if rtol >= 1e-6 else rtol
                trial = getattr(precondition, "deferred", False)
                res = conjugate_gradients(op, -g, precondition, rtol=eta, atol=1e-3 * rtol * g_first,
                                          maxiter=DEFERRED_FACTOR_ITERATIONS if trial else 5000,
                                          callback=lambda _x: cb())
                if trial and not res.converged and not res.indefinite:
                    try:
                        precondition.factorize(cancel)
                        stats["factor"] = [precondition, None]
                    except ValueError:  # not positive definite: the diagonal blocks go on
                        pass
                    res = conjugate_gradients(op, -g, precondition, rtol=eta, atol=1e-3 * rtol * g_first,
                                              maxiter=5000, callback=lambda _x: cb(), x0=res.x)
                step = res.x
                _count_factor_iterations(stats, res.iterations)
            else:
                # inexact Newton (Eisenstat-Walker-like forcing): loose solves while far away
                # (only for the default-like tolerances: a tight solver_rtol is honoured as given)
                eta = rtol * min(100.0, max(1.0, 100.0 * gnorm / g_first)) if rtol >= 1e-6 else rtol
                step = conjugate_gradients(op, -g, _block_preconditioner(blocks, free, lam), rtol=eta,
                                           atol=1e-3 * rtol * g_first, maxiter=5000, callback=lambda _x: cb()).x
            if np.all(np.isfinite(step)) and _dot(g, step) < 0.0:
                x_new = _retract(x, step, T, rho, u, V, free)
                r_new = prob.residual(x_new)
                phi_new = dot(r_new, r_new)
                if phi_new < phi:
                    accepted = True
                    break
            if np.all(np.isfinite(step)) and -_dot(g, step) < tolerance * phi:
                break  # the model promises less than the objective tolerance: converged
            lam *= 8.0
            if lam > 1e8:
                break
            if _is_cancelled(cancel):
                raise Cancelled
        it += 1
        if not accepted:
            converged = True
            it -= 1
            break
        lam = max(lam / 3.0, 1e-10)
        rel = (phi - phi_new) / max(phi, _EPS)
        turn = step[3 * V:].reshape(V, 3)[:, :2]
        stats["turn"] = float(np.sqrt(_dot(turn.reshape(-1), turn.reshape(-1)) / max(V, 1)))
        x, r, phi = x_new, r_new, phi_new
        stats["x"], stats["phi"], stats["iterations"] = x, phi, it_offset + it
        if "on_step" in stats:
            stats["on_step"](x)
        cn = c_n(x)
        history.append(cn)
        if progress is not None:
            progress(Progress(it_offset + it, it_total or max_iterations, cn[0], cn[1], phi, time.perf_counter() - t0))
        if rel < tolerance or float(np.abs(step).max()) < 1e-12:
            converged = True
            break
        if step_tolerance > 0.0 and _largest_change(step, V) < step_tolerance:
            converged = True
            break
        if "deviation" in stats and _settled(stats, x, float(np.abs(step[: 3 * V]).max())):
            # the caller will discard these normals and the vertices have settled: the last solve ends
            # the run; an earlier one ends, and the next solve's first step decides again
            stats["stopped"] = last
            converged = True
            break
    return x, phi, it, converged


def _settled(stats, x: np.ndarray, moved: float) -> bool:
    """``normals_deviation_stop`` after a step that moved the vertices by at most ``moved``: they moved
    by less than :data:`VERTICES_SETTLED` and the normals' deviation exceeds the threshold by more
    than :data:`DEVIATION_MARGIN` times its fall over the step (the most a contracting tail of steps
    could still take off). The deviation (a pass over the faces) is computed only once the vertices
    move by less than ten times the bound, and a step without the last one's never stops."""
    if moved >= 10.0 * VERTICES_SETTLED:
        stats["deviation_last"] = None
        return False
    last, deviation = stats.get("deviation_last"), stats["deviation"](x)
    stats["deviation_last"] = deviation
    return (last is not None and moved < VERTICES_SETTLED
            and deviation - stats["deviation_stop"] > DEVIATION_MARGIN * max(last - deviation, 0.0))


def _largest_change(step: np.ndarray, V: int) -> float:
    """The largest vertex motion (edge lengths) and normal turn (radians) of a step in local unknowns."""
    turn = step[3 * V:].reshape(V, 3)[:, :2]
    moved = float(np.abs(step[: 3 * V]).max(initial=0.0))
    return max(moved, float(np.sqrt(np.einsum("vi,vi->v", turn, turn).max(initial=0.0))))


def _retract(x, step, T, rho, u, V, free):
    """``a + δa``; ``e = (ρ + δρ) normalise(u + T δt)`` (fixed normals stay bit-identical)."""
    p_e = step[3 * V:].reshape(V, 3)
    un = u + np.einsum("vij,vj->vi", T, p_e[:, :2])
    un /= np.linalg.norm(un, axis=1, keepdims=True)
    e_new = (rho + p_e[:, 2])[:, None] * un
    fixed = free[3 * V::3] == 0
    e_new[fixed] = x[3 * V:].reshape(V, 3)[fixed]
    return np.concatenate([x[: 3 * V] + step[: 3 * V], e_new.reshape(-1)])


# ------------------------------------------------------------------------------ API
def optimize_mesh_and_normals(
    mesh: TriMesh,
    initial_normals=None,
    *,
    version: int = 2,
    weights: Mapping[str, float] | str | None = None,
    free_boundary: bool = False,
    boundary_mask=None,
    target_normals=None,
    max_iterations: int = 50,
    tolerance: float = 1e-9,
    solver: str = "auto",
    hessian: str = "auto",
    solver_rtol: float = 1e-3,
    progress: Callable[[Progress], None] | None = None,
    cancel=None,
    normals_deviation_stop: float | None = None,
    step_tolerance: float = 0.0,
    _on_step: Callable[[np.ndarray, np.ndarray], None] | None = None,
) -> MovingReport:
    """Optimise the vertices and the normals of ``mesh`` jointly (docs/moving-vertices.md: the functional).

    ``initial_normals`` (``V×3``, default: area-weighted vertex normals) start the optimisation;
    ``weights`` override :data:`DEFAULT_WEIGHTS` by name (or name a preset of
    :data:`WEIGHT_PRESETS`, e.g. ``"denoise"``); ``version`` picks the normality term
    (1: Eq. 7, 2: Eq. 7*, 3: Eq. 11). Boundary normals (``boundary_mask``, default the mesh's
    boundary vertices) stay fixed unless ``free_boundary``. ``target_normals`` is the anchor of the
    ``normal_proximity`` term (default: the initial normals). ``solver`` is ``"direct"``, ``"cg"``
    (6×6 block-Jacobi), ``"cg-factor"`` (the normals' turns by a sparse Cholesky factor,
    :class:`_NormalFactor`) or ``"auto"`` (direct on tiny meshes, then ``"cg-factor"`` up to
    :data:`NORMAL_FACTOR_MAX_VERTICES`, or :data:`CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES` when
    ``cancel`` is given, then ``"cg"``); ``hessian`` (``"auto"`` or ``"gauss-newton"``) names the
    one engine (the older exact-Hessian engine is gone, docs/moving-vertices.md). ``progress`` receives a
    :class:`congviz.core.optimize.Progress` after every accepted step; ``cancel``
    (``threading.Event`` or callable) stops early with ``cancelled=True`` and the last accepted
    state. With ``cancel`` and more than :data:`CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES` vertices
    (``solver="auto"``, :data:`WORKER_PROCESS`) the optimisation runs in a child process
    (:mod:`congviz.core.moving_worker`) with the factor, and a cancel stops it at once.
    ``normals_deviation_stop`` (degrees; the analysis passes it for ``--denoise``, which then
    re-estimates normals that left the moved surface from the vertices): a solve ends after a step
    that moved no vertex by :data:`VERTICES_SETTLED` edge lengths while :func:`faired_normals_deviation`
    of the normals exceeds it by more than :data:`DEVIATION_MARGIN` times its fall in that step; the
    last solve's stop ends the run with ``settled=True``, because the later steps would only turn
    normals that the caller discards. ``step_tolerance``
    (0: off; ``--denoise``: :data:`DENOISE_STEP_TOLERANCE`) ends a solve that a Bregman solve
    follows after a step that moved no vertex by that many edge lengths and turned no normal by that
    many radians (the last solve keeps ``tolerance``). Returns a
    :class:`MovingReport`.
    """
    if version not in VERSIONS:
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    if hessian not in ("auto", "gauss-newton"):
        raise ValueError(f"hessian must be 'auto' or 'gauss-newton' (the same engine), got {hessian!r}")
    if solver not in ("auto", "direct", "cg", "cg-factor"):
        raise ValueError(f"solver must be 'auto', 'direct', 'cg' or 'cg-factor', got {solver!r}")
    w = resolve_weights(None, preset=weights) if isinstance(weights, str) else resolve_weights(weights)
    t0 = time.perf_counter()
    faces = np.asarray(mesh.faces, dtype=np.int64)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    V = verts.shape[0]
    if initial_normals is None:
        from congviz.core.normals import vertex_normals

        initial_normals = vertex_normals(mesh, "area")
    e_init = np.array(initial_normals, dtype=np.float64)
    if e_init.shape != (V, 3):
        raise ValueError(f"initial_normals must be V×3 = {V}×3, got {e_init.shape}")
    norm = np.linalg.norm(e_init, axis=1, keepdims=True)
    e_init = e_init / np.where(norm > 0, norm, 1.0)
    e_tgt = e_init if target_normals is None else np.asarray(target_normals, dtype=np.float64)
    if e_tgt.shape != (V, 3):
        raise ValueError("target_normals must be V×3")
    # before any set-up of the problem: the child does its own, and this process stays responsive
    if cancel is not None and solver == "auto" and WORKER_PROCESS and V > CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES:
        from congviz.core.moving_worker import optimize_in_worker

        options = dict(version=int(version), weights=w, free_boundary=bool(free_boundary),
                       boundary_mask=None if boundary_mask is None else np.asarray(boundary_mask, dtype=bool),
                       target_normals=None if target_normals is None else e_tgt, max_iterations=int(max_iterations),
                       tolerance=float(tolerance), solver_rtol=float(solver_rtol),
                       normals_deviation_stop=None if normals_deviation_stop is None else float(normals_deviation_stop),
                       step_tolerance=float(step_tolerance))
        return optimize_in_worker(mesh, e_init, options, progress=progress, cancel=cancel)

    scale = float(mesh.mean_edge_length) or 1.0
    a0 = verts / scale
    prob = _Problem(a0, faces, e_tgt, int(version), w)

    # variable mask: unreferenced vertices and (unless free_boundary) boundary normals are fixed
    referenced = np.zeros(V, dtype=bool)
    referenced[faces.reshape(-1)] = True
    e_fixed = ~referenced
    if not free_boundary:
        bm = mesh.boundary_vertex_mask if boundary_mask is None else np.asarray(boundary_mask, dtype=bool)
        e_fixed = e_fixed | bm
    free = np.concatenate([np.repeat(referenced, 3), np.repeat(~e_fixed, 3)]).astype(float)
    n_unknowns = int(free.sum())
    use = solver
    if use == "auto":
        use = "direct" if n_unknowns <= DIRECT_SOLVER_MAX_UNKNOWNS else (
            "cg-factor" if V <= (NORMAL_FACTOR_MAX_VERTICES if cancel is None else
                                 CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES) else "cg")

    x = np.concatenate([a0.reshape(-1), e_init.reshape(-1)])
    r = prob.residual(x)
    phi = dot(r, r)

    def c_n(xv):
        a, e = prob.split(xv)
        rn = prob.normality(a, e)
        un = np.einsum("ij,ij->i", e, e) - 1.0
        return float(rn @ rn), float(un @ un)

    c_initial, n_initial = c_n(x)
    history = [(c_initial, n_initial)]
    stats = {"solves": 0, "cg_iterations": 0}
    if _on_step is not None:
        stats["on_step"] = lambda xv: _on_step(prob.split(xv)[0] * scale, prob.split(xv)[1])
    if normals_deviation_stop is not None:
        def deviation(xv):  # scale-invariant: the unit-length vertices will do
            a_, e_ = prob.split(xv)
            return faired_normals_deviation(mesh.with_vertices(a_), e_)

        stats["deviation"], stats["deviation_stop"] = deviation, float(normals_deviation_stop)
    it = 0
    converged = cancelled = False
    if n_unknowns == 0:
        converged = True
    try:
        if not converged:
            # Symmetry breaking: on perfectly regular meshes (tori of revolution) the symmetric state
            # is a saddle whose escape directions have zero gradient; a tiny deterministic
            # perturbation of the free normals (1e-6, fixed seed) lets the descent leave it.
            d = np.random.default_rng(_PERTURBATION_SEED).standard_normal((V, 3)) * _PERTURBATION
            d[e_fixed] = 0.0
            x_start, x = x, x.copy()
            x[3 * V:] += d.reshape(-1)
            stats.update(x=x_start, phi=phi, iterations=0)
            steps = int(w["bregman_steps"]) if w["normal_fairing"] > 0 else 0
            total = max_iterations * (1 + steps)
            def solve(x, it_offset=0, last=True):
                return _gauss_newton(
                    prob, x, free, use=use, rtol=solver_rtol, max_iterations=max_iterations, tolerance=tolerance,
                    progress=progress, cancel=cancel, t0=t0, c_n=c_n, stats=stats, history=history,
                    it_offset=it_offset, it_total=total,
                    step_tolerance=0.0 if last else step_tolerance, last=last)

            x, phi, it, converged = solve(x, last=steps == 0)
            for k in range(0 if stats.get("stopped") else steps):
                # Bregman step (iterated Tikhonov, docs/moving-vertices.md "Bregman step"): the fairing
                # penalises only the change of L e from the last solution, |L (e − e_k)|², so the
                # curvature variation it flattened (L e ∝ ∇H tangentially) is given back
                prob.normal_fairing_target = prob.L @ prob.split(x)[1]
                x, phi, it_k, conv_k = solve(x, it_offset=it, last=k == steps - 1)
                it += it_k
                converged = converged and conv_k
    except Cancelled:
        cancelled = True
        if "x" in stats:  # cancelled inside the Gauss-Newton engine: its last accepted state
            x, phi, it = stats["x"], stats["phi"], stats["iterations"]

    a, e = prob.split(x)
    c, n = c_n(x)
    terms = {k: float(v @ v) for k, v in prob.terms(x).items()}
    disp_max, disp_rms = displacement_stats(a * scale, verts)
    flipped = np.einsum("ij,ij->i", e, e_init) < 0.0
    return MovingReport(
        vertices=a * scale,
        normals=e.copy(),
        vertices_initial=verts.copy(),
        normals_initial=e_init,
        version=int(version),
        c=c,
        n=n,
        c_initial=c_initial,
        n_initial=n_initial,
        objective=phi,
        terms=terms,
        iterations=it,
        seconds=time.perf_counter() - t0,
        converged=converged,
        cancelled=cancelled,
        flipped=flipped,
        weights=w,
        free_boundary=bool(free_boundary),
        displacement_max=disp_max,
        displacement_rms=disp_rms,
        edge_length=scale,
        solver=use,
        solves=stats["solves"],
        cg_iterations=stats["cg_iterations"],
        history=history,
        settled=bool(stats.get("stopped", False)),
    )
