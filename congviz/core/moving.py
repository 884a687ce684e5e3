"""Joint optimisation of the vertices ``a_i`` and the congruence vectors ``e_i`` (Sect. 5, Table 1, Fig. 11).

With the vertices fixed a torus or a disk with holes has no freedom left (d.o.f. = 2χ − b ≤ 0).
Letting the vertices move restores it (Table 1, "moving vertices") and, with the same functional,
repairs noisy meshes (Fig. 11). :func:`optimize_mesh_and_normals` minimises, at **unit average edge
length** (the mesh is scaled internally; vertices are returned in file units),

    Φ(a, e) = w_normality     Σ_f r_f(a, e)²                    normality, Eq. 7* (v2; v1, v3 selectable)
            + w_unit          Σ_i (|e_i|² − 1)²                 unit length, a *penalty*
            + w_proximity     Σ_i |a_i − a⁰_i|²                 proximity to the input vertices
            + w_normal_prox.  Σ_i |e_i − e⁰_i|²                 proximity to the input normals (default 0)
            + w_mesh_fairing  Σ_i |(L a)_i|²                    Laplacian fairing of the mesh
            + w_normal_fairing Σ_i |(L e)_i|²                   Laplacian fairing of the normals
            + w_orthogonality Σ_f Σ_q (2/3) <a_{q+1} − a_q, m_f>²  congruence line ⟂ face at barycenter

with default weights :data:`DEFAULT_WEIGHTS` = 1, 1, 1/4, 0, 1e-6, 1e-4, 1e-4 (the paper's Fig. 11
values). Notes on the terms:

- ``e`` is *not* kept on the unit sphere (unlike :func:`congviz.core.optimize.optimize_normals`):
  unit length is a penalty, so ``n = Σ (|e_i|² − 1)²`` ends up small but nonzero, as in Table 1.
- ``L`` is the uniform (umbrella) Laplacian ``(L x)_i = x_i − mean_{j ∈ N(i)} x_j``; at boundary
  vertices ``N(i)`` are the neighbours along the boundary (a curve Laplacian), so fairing does not
  shrink open boundaries.
- Orthogonality: ``m_f = (e_i + e_j + e_k) / 3`` is the direction of the congruence line at the
  face barycenter (docs/conventions.md, ``beta``); the residuals are its dot products with the three edge
  vectors of the face, scaled by ``sqrt(2/3)`` so that on an equilateral unit face the term is
  ``|m_f|² sin² β``. Bilinear in ``(a, e)``, like version-2 normality.
- **Proximity to the input data.** The paper (Fig. 11) says "proximity to the input data (weight
  1/4)" without saying whether the data includes the normals. congviz applies it to the
  **vertices only**: the input normals are the starting point of the optimisation but are not
  anchored, because noisy input normals would otherwise pin the noise (and the moving-vertex rows of
  Table 1 need the normals free). An anchor to the input normals is available as the separate
  weight ``normal_proximity`` (default 0); its target is ``target_normals`` if given, else the
  initial normals (which are the file's normals with ``--normals file``).
- Boundary: as in the paper the normals of boundary vertices stay fixed unless ``free_boundary``;
  boundary *vertices* always move (held by the proximity term).

Method (``hessian="auto"`` or ``"gauss-newton"``, the default engine): Levenberg-Marquardt /
Gauss-Newton on the local unknowns ``(δa_v, δt_v, δρ_v)`` with ``e_v = ρ_v u_v``: the unit
directions ``u_v`` are retracted (normalised) after each step, so large rotations of the normals
stay cheap. ``JᵀJ`` is applied matrix-free (``J`` and its CSC transpose, no sparse-sparse
products); CG (BLAS-free) is preconditioned by the inverse 6×6 per-vertex blocks (``a_v``,
``e_v``) and solved inexactly (forcing ``solver_rtol·[1, 100]`` scaled by the gradient).
Symmetry breaking: the free initial normals get a deterministic perturbation of size 1e-6
(:data:`_PERTURBATION`, fixed seed), because on perfectly regular tori the symmetric state is a
saddle that Gauss-Newton cannot leave. On the coarse test torus the minimum reached after it
depends on that perturbation (the landscape has many nearby minima with the normals rotated by
~35° on average, up to ~80-120°). ``hessian="newton"`` keeps the older LM with the exact Hessian.
Measured (scripts/bench_moving.py, noisy tori, 2 cores, idle): paper weights 10k faces 7.1 s to
convergence (11 it; before: 25 s for 10 it), 100k faces 45 s (6 it, 1.1 GB; before: 180 s for
5 it); the ``"denoise"`` preset 1.9 s and 24 s (4 it).

Older method (``hessian="newton"``): Levenberg-Marquardt on all residuals with analytic
sparse Jacobians (``scipy.sparse``),
``(H + λI) δ = −Jᵀr``. With ``hessian="auto"`` (default) ``H = JᵀJ`` (Gauss-Newton) until the
relative decrease per step drops below 1 %, then the exact Hessian ``JᵀJ + Σ w r ∇²r`` (exact
for versions 2 and 3, whose residuals are bilinear; version 1 stays Gauss-Newton); a Newton step
whose shifted Hessian is not positive definite, or that does not decrease Φ, falls back to the
Gauss-Newton step of the same λ. The linear systems (6 unknowns per vertex) are solved by
preconditioned conjugate gradients with 3×3 block-Jacobi (``solver="cg"``; the CG stops at
directions of non-positive curvature) or by SuperLU (``solver="direct"``). ``"auto"`` uses CG
except for tiny meshes: SuperLU's fill-in on these systems (2-ring stencil, 6 unknowns per vertex)
makes it far slower. Measured (``scripts/bench_moving.py``, noisy tori, 2 cores): 2304 faces,
3.3-3.9 s per factorisation against 0.15 s for CG to 1e-6; 10k faces, 10 iterations: CG (rtol
1e-3, the default: inexact steps reach the same ``c``) 25 s and 240 MiB peak RSS, SuperLU 145 s
and 1.5 GiB; 100k faces, 5 CG iterations: 180 s, 1.4 GiB (machine shared with other jobs).

Findings (tests/core/test_moving.py prints them). Coarse torus (256 faces): ``c`` drops from
5.2e-1 (fixed vertices) to ~2e-5 for every symmetry-breaking seed, with displacements below 1 % of
the edge length, but mostly by turning the normals (~35° on average, a few flip on some seeds);
with ``proximity=1e-3`` (preset ``"weak-proximity"``) it drops to ~1e-6 with the vertices doing
the work (0.1 h) and the normals within 17°. Disk with holes, boundary normals fixed (the paper's
convention; ``scripts/disk_study.py``): the fixed-vertex residual is the d.o.f. deficit −(2χ − b)
(the left null space of ``∂r/∂e`` has exactly that dimension), spread over all faces with ~60 %
on the faces with two boundary vertices. Moving vertices can remove it only as far as the vertex
gain allows: ``|∂r/∂a| ~ hκ`` (σ ~ 5e-3…7e-2 at unit edge length on the deficit subspace) is far
below ``√proximity``, so with proximity 1/4 the optimum keeps ``(w / (σ² + w))²`` ≈ 88–99 % of it
(a converged minimum; the linearised model matches within 1 %), while proximity 1e-3 removes it
(306-face test disk: 7.2e-3 → 6.5e-5, displacement ≤ 0.21 h; proximity 1e-4: 1e-6). The paper's
Table 1 drop (1.9e-2 → 4.0e-5) therefore implies a weaker proximity than Fig. 11's 1/4 (its Table
1 weights are not stated) or free boundary normals: freeing them removes the deficit with fixed
vertices too (< 1° of turn). With the paper's literal fairing weights the vertices
of a noisy mesh hardly move (the fairing terms are tiny against proximity 1/4 at unit edge
length: displacements ≤ 0.06 h), so normals are smoothed but the mesh is not.

Denoising (issue 5; ``scripts/denoise_study.py``, the docs/benchmarks.md protocol: icosphere(4),
ellipsoid(4), torus 70×70, Gaussian vertex noise 0 / 0.1 / 0.3 h, face H error in percent on the
moved mesh). The preset ``WEIGHT_PRESETS["denoise"]`` (``mesh_fairing=3, normal_fairing=0.03``,
the rest as in the paper) gives H errors sphere 1.2 / 1.5 / 2.9, ellipsoid 1.2 / 1.3 / 2.4,
torus 7.0 / 7.3 / 9.5, against the paper's weights 0.13 / 11 / 53, 1.1 / 7.9 / 53,
6.9 / 36 / 243 and libigl (face-averaged, same meshes) 2.7 / 10 / 28, 1.6 / 5.5 / 15,
6.7 / 12 / 32. The price on clean meshes: the sphere goes from 0.13 to 1.2 % (the umbrella
fairing redistributes the vertices tangentially by ~0.05 h and the normals lag behind); the
torus floor of ~7 % is that of the version-2 optimisation on this anisotropic mesh (with fixed
vertices too: 6.9 %, while Eq. 13 on the unoptimised area-weighted normals gives 0.33 %), so
torus errors do not drop below it here. The squared umbrella energy ``|L a|²`` barely
shrinks curved surfaces (its gradient along a uniform normal offset is O(h²/R²)), so no
cotangent or anti-shrinkage correction was needed. What did not work: strong orthogonality
pins the normals to the noisy faces (with the preset plus ``orthogonality=0.01`` the sphere at
noise 0.3 has 23 % instead of 2.9 %); "normal filtering, then the vertices follow" (the paper's
mesh fairing, ``normal_fairing`` and ``orthogonality`` 1-10) leaves the vertex noise in: sphere
13-18 % at noise 0.1, 170-210 % at 0.3; a fairing of the normal component ``<(L a)_i, e_i>²`` lets the normals turn
tangent to the surface (H errors > 100 % even without noise). Lower proximity (0.05) helps the
tori slightly (7.4 / 8.0 at 0.1 / 0.3) but hurts the noisy cylinder (15 % instead of 6 %).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from congviz.core.linalg import Cancelled, block_jacobi, conjugate_gradients, dot, is_cancelled
from congviz.core.mesh import TriMesh
from congviz.core.normality import (
    VERSIONS,
    jacobian_v1,
    jacobian_v2,
    jacobian_v3,
    residuals_v1,
    residuals_v2,
    residuals_v3,
    unique_edges,
)
from congviz.core.optimize import Progress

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
}

#: Named weight sets (``resolve_weights(preset=...)``, ``--weights denoise,proximity=0.5``).
#: ``"denoise"`` (scripts/denoise_study.py, module docstring "Findings"): strong umbrella fairing
#: of the mesh and moderate fairing of the normals, everything else as in the paper.
#: ``"weak-proximity"``: the paper's weights with proximity 1e-3, for Table 1's goal (a normal
#: congruence with the normals near the surface) where the d.o.f. count is ≤ 0 (tori, open meshes
#: with boundary normals fixed): the vertices then move by up to ~0.2 edge lengths.
WEIGHT_PRESETS: dict[str, dict[str, float]] = {
    "paper": dict(DEFAULT_WEIGHTS),
    "denoise": {**DEFAULT_WEIGHTS, "mesh_fairing": 3.0, "normal_fairing": 0.03},
    "weak-proximity": {**DEFAULT_WEIGHTS, "proximity": 1e-3},
}

#: ``solver="auto"`` uses the direct factorisation up to this many unknowns (6 per vertex), CG above.
DIRECT_SOLVER_MAX_UNKNOWNS = 3_000

_ORTH_SCALE = np.sqrt(2.0 / 3.0)
_EPS = 1e-300
#: Size and seed of the symmetry-breaking perturbation of the initial free normals (see the docstring).
_PERTURBATION = 1e-6
#: The Gauss-Newton engine stops when the gradient (local unknowns) has dropped by this factor.
_GRADIENT_TOLERANCE = 1e-9
_PERTURBATION_SEED = 0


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
        w[k] = v
    return w


def umbrella_laplacian(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """``V×V`` uniform Laplacian ``x_i − mean_{j∈N(i)} x_j``; boundary vertices use boundary neighbours.

    Vertices without neighbours get an empty row.
    """
    faces = np.asarray(faces, dtype=np.int64)
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=0)
    key = np.sort(he, axis=1)
    edges, count = np.unique(key, axis=0, return_counts=True)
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


def _opposite(x: np.ndarray) -> np.ndarray:
    """Per-face corner coefficients ``[x_k − x_j, x_i − x_k, x_j − x_i]`` from ``F×3×3`` corner values."""
    return np.stack([x[:, 2] - x[:, 1], x[:, 0] - x[:, 2], x[:, 1] - x[:, 0]], axis=1)


def vertex_jacobian_v1(a, faces, e) -> sp.csr_matrix:
    """``∂r/∂a`` of version 1 (Eq. 7): linear in ``a``.

    With ``Ē_c = (I − n nᵀ) e_c`` (``n`` the normalised ``e_i + e_j + e_k``) the residual is the
    version-2 expression in ``(a, Ē)``, so ``∂r/∂a_c = −[Ē_k − Ē_j, Ē_i − Ē_k, Ē_j − Ē_i]_c``.
    """
    E = np.asarray(e, dtype=np.float64)[faces]
    m = E.sum(axis=1)
    n = m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), _EPS)
    Ep = E - np.einsum("fcd,fd->fc", E, n)[:, :, None] * n[:, None, :]
    return _face_coeff_matrix(faces, -_opposite(Ep), np.asarray(a).shape[0])


def vertex_jacobian_v2(a, faces, e) -> sp.csr_matrix:
    """``∂r/∂a`` of Eq. 7*: ``r(a, e) = −r(e, a)``."""
    return _face_coeff_matrix(faces, -_opposite(np.asarray(e, dtype=np.float64)[faces]), np.asarray(a).shape[0])


def vertex_jacobian_v3(a, edges, e) -> sp.csr_matrix:
    """``∂r/∂a`` of Eq. 11 per unique edge: ``∂r/∂a_j = e_i + e_j = −∂r/∂a_i``."""
    e = np.asarray(e, dtype=np.float64)
    s = e[edges[:, 0]] + e[edges[:, 1]]
    R = edges.shape[0]
    rows = np.repeat(np.arange(R), 6)
    cols = np.concatenate([3 * edges[:, :1] + np.arange(3), 3 * edges[:, 1:] + np.arange(3)], axis=1).reshape(-1)
    return sp.csr_matrix((np.concatenate([-s, s], axis=1).reshape(-1), (rows, cols)), shape=(R, 3 * e.shape[0]))


def orthogonality_residuals(a, faces, e) -> np.ndarray:
    """``F×3`` residuals ``sqrt(2/3) <a_{q+1} − a_q, (e_i + e_j + e_k)/3>`` (edge q from corner q to q+1)."""
    c = np.asarray(a, dtype=np.float64)[faces]
    m = np.asarray(e, dtype=np.float64)[faces].mean(axis=1)
    d = np.roll(c, -1, axis=1) - c  # d[:, q] = a_{q+1} − a_q
    return _ORTH_SCALE * np.einsum("fqd,fd->fq", d, m)


def orthogonality_jacobians(a, faces, e) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """``(∂o/∂a, ∂o/∂e)`` of :func:`orthogonality_residuals` (rows ``3 f + q``)."""
    a = np.asarray(a, dtype=np.float64)
    V = a.shape[0]
    F = faces.shape[0]
    c = a[faces]
    m = np.asarray(e, dtype=np.float64)[faces].mean(axis=1)
    d = np.roll(c, -1, axis=1) - c
    # ∂o_q/∂a: +m at corner q+1, −m at corner q
    ca = np.zeros((F, 3, 3, 3))  # face, row q, corner, xyz
    for q in range(3):
        ca[:, q, (q + 1) % 3] += _ORTH_SCALE * m
        ca[:, q, q] -= _ORTH_SCALE * m
    # ∂o_q/∂e_c = sqrt(2/3) d_q / 3 for every corner c
    ce = np.repeat((_ORTH_SCALE / 3.0) * d[:, :, None, :], 3, axis=2)
    rf = np.repeat(faces[:, None, :], 3, axis=1).reshape(-1, 3)  # rows 3f+q: corners of face f
    return (_face_coeff_matrix(rf, ca.reshape(-1, 3, 3), V), _face_coeff_matrix(rf, ce.reshape(-1, 3, 3), V))


def _block_jacobi3(A: sp.csr_matrix):
    """Inverse of the 3×3 diagonal blocks of ``A`` (size a multiple of 3) as a preconditioner."""
    n = A.shape[0]
    d0, d1, d2 = A.diagonal(0), A.diagonal(1), A.diagonal(2)
    B = np.empty((n // 3, 3, 3))
    B[:, 0, 0], B[:, 1, 1], B[:, 2, 2] = d0[0::3], d0[1::3], d0[2::3]
    B[:, 0, 1] = B[:, 1, 0] = d1[0::3]
    B[:, 1, 2] = B[:, 2, 1] = d1[1::3]
    B[:, 0, 2] = B[:, 2, 0] = d2[0::3]
    return block_jacobi(B)


class _Problem:
    """Residual blocks and Jacobians at unit edge length; variables ``x = [a (3V), e (3V)]``."""

    def __init__(self, a0, faces, e_target, version, weights):
        self.a0 = a0
        self.faces = faces
        self.V = a0.shape[0]
        self.version = version
        self.w = weights
        self.sw = {k: np.sqrt(v) for k, v in weights.items()}
        self.edges = unique_edges(faces) if version == 3 else None
        self.L = umbrella_laplacian(faces, self.V)
        self.e_target = e_target
        self.active = [k for k in ("normality", "unit", "proximity", "normal_proximity", "mesh_fairing",
                                   "normal_fairing", "orthogonality") if weights[k] > 0 or k in ("normality", "unit")]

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
                out[k] = (self.L @ e).reshape(-1)
            elif k == "orthogonality":
                out[k] = orthogonality_residuals(a, self.faces, e).reshape(-1)
        return out

    def residual(self, x) -> np.ndarray:
        t = self.terms(x)
        return np.concatenate([self.sw[k] * t[k] for k in self.active])

    def jacobian(self, x) -> sp.csr_matrix:
        a, e = self.split(x)
        V, f = self.V, self.faces
        I3 = sp.identity(3, format="csr")
        blocks = []
        for k in self.active:
            if k == "normality":
                if self.version == 1:
                    Ja, Je = vertex_jacobian_v1(a, f, e), jacobian_v1(a, f, e)
                elif self.version == 2:
                    Ja, Je = vertex_jacobian_v2(a, f, e), jacobian_v2(a, f, V)
                else:
                    Ja, Je = vertex_jacobian_v3(a, self.edges, e), jacobian_v3(a, self.edges, V)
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

    def second_order(self, x) -> sp.csr_matrix | None:
        """``Σ_k w_k r_k ∇²r_k`` (the part of the Hessian that Gauss-Newton drops), ``6V×6V``.

        Exact for versions 2 and 3 (bilinear normality), unit length and orthogonality (the other
        terms are linear); ``None`` for version 1 (whose steps stay Gauss-Newton).
        """
        if self.version == 1:
            return None
        a, e = self.split(x)
        V, f = self.V, self.faces
        rows, cols, vals = [], [], []  # coupling C[a-vertex, e-vertex]
        if self.w["normality"] > 0:
            rho = self.w["normality"] * self.normality(a, e)
            if self.version == 2:
                i, j, k = f[:, 0], f[:, 1], f[:, 2]
                for p_, q_, sgn in ((k, i, 1), (j, i, -1), (i, j, 1), (k, j, -1), (j, k, 1), (i, k, -1)):
                    rows.append(p_)
                    cols.append(q_)
                    vals.append(sgn * rho)
            else:
                i, j = self.edges[:, 0], self.edges[:, 1]
                for p_, q_, sgn in ((j, i, 1), (j, j, 1), (i, i, -1), (i, j, -1)):
                    rows.append(p_)
                    cols.append(q_)
                    vals.append(sgn * rho)
        if self.w["orthogonality"] > 0:
            rho = self.w["orthogonality"] * orthogonality_residuals(a, f, e) * (_ORTH_SCALE / 3.0)  # F×3
            for q in range(3):
                for c in range(3):
                    rows += [f[:, (q + 1) % 3], f[:, q]]
                    cols += [f[:, c], f[:, c]]
                    vals += [rho[:, q], -rho[:, q]]
        C = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(V, V)) \
            if vals else sp.csr_matrix((V, V))
        Cae = sp.kron(C, sp.identity(3), format="csr")
        U = 2.0 * self.w["unit"] * (np.einsum("ij,ij->i", e, e) - 1.0)
        Dee = sp.diags(np.repeat(U, 3))
        return sp.bmat([[None, Cae], [Cae.T, Dee]], format="csr")

    def objective(self, x) -> float:
        r = self.residual(x)
        return float(r @ r)


def _solve(A: sp.csr_matrix, b: np.ndarray, solver: str, rtol: float, cancel, stats: dict, P=None):
    """Solve ``A x = b``; returns ``(x, ok)`` with ``ok = False`` when ``A`` is not positive definite.

    ``P`` (default ``A``) is the positive definite matrix whose 3×3 diagonal blocks precondition CG.
    """
    stats["solves"] += 1
    if solver == "direct":
        try:
            lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular pivot
            return np.zeros_like(b), False
        # no pivoting on a symmetric matrix: the signs of U's diagonal give the inertia (Sylvester)
        return lu.solve(b), bool(np.all(lu.U.diagonal() > 0))

    def cb():
        stats["cg_iterations"] += 1
        if _is_cancelled(cancel):
            raise Cancelled

    res = conjugate_gradients(A, b, _block_jacobi3(A if P is None else P), rtol=rtol, maxiter=5000,
                              callback=lambda _x: cb())
    return res.x, not res.indefinite


# ------------------------------------------------------------------------------ Gauss-Newton engine
def _orthonormal_tangents(u: np.ndarray) -> np.ndarray:
    """``V×3×2`` orthonormal bases (as columns) of the planes orthogonal to the unit ``u_i``."""
    helper = np.where(np.abs(u[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t1 = np.cross(u, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(u, t1)
    return np.stack([t1, t2], axis=2)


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

    def blocks(self, data: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``V×6×6`` diagonal blocks of ``Ĵᵀ Ĵ`` with ``Ĵ = J diag(I, B_v)`` (``B``: ``V×3×3``)."""
        G = np.zeros((self.n_groups, 6))
        G[self.inv, self.slot] = data
        G[:, 3:] = np.einsum("kj,kjl->kl", G[:, 3:], B[self.group_vertex])
        out = np.empty((self.V, 6, 6))
        for s in range(6):
            for t in range(s, 6):
                out[:, s, t] = out[:, t, s] = np.bincount(self.group_vertex, G[:, s] * G[:, t], minlength=self.V)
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


def _polar(e: np.ndarray):
    rho = np.linalg.norm(e, axis=1)
    u = e / np.where(rho > 0, rho, 1.0)[:, None]
    u[rho == 0] = (1.0, 0.0, 0.0)
    return rho, u


def _gauss_newton(prob, x, free, *, use, rtol, max_iterations, tolerance, progress, cancel, t0, c_n, stats,
                  history):
    """Levenberg-Marquardt / Gauss-Newton on ``(a, ρ, u)`` with the unit vectors ``u_v`` retracted.

    Returns ``(x, phi, iterations, converged)``; on :class:`Cancelled` the last accepted state is in
    ``stats["x"]``, ``stats["phi"]``, ``stats["iterations"]``.
    """
    V = prob.V
    r = prob.residual(x)
    phi = float(r @ r)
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
        T = _orthonormal_tangents(u)
        B = np.concatenate([T * rho[:, None, None], u[:, :, None]], axis=2)  # V×3×3: [ρ t1, ρ t2, u]
        J = prob.jacobian(x)
        if pattern is None or not pattern.matches(J):
            pattern = _BlockPattern(J, V)
        op = _GNOperator(J, B, free, V)
        g = op.reduce(J.T @ r)
        gnorm = float(np.sqrt(_dot(g, g)))
        if g_first is None:
            g_first = gnorm
        if gnorm <= _GRADIENT_TOLERANCE * g_first or gnorm == 0.0:
            converged = True
            break
        blocks = pattern.blocks(J.data, B)
        accepted = False
        while not accepted:
            op.lam = lam
            stats["solves"] += 1
            if use == "direct":
                step = spla.spsolve(op.assembled().tocsc(), -g) * free
            else:
                # inexact Newton (Eisenstat-Walker-like forcing): loose solves while far away
                # (only for the default-like tolerances: a tight solver_rtol is honoured as given)
                eta = rtol * min(100.0, max(1.0, 100.0 * gnorm / g_first)) if rtol >= 1e-6 else rtol
                step = conjugate_gradients(op, -g, _block_preconditioner(blocks, free, lam), rtol=eta,
                                           atol=1e-3 * rtol * g_first, maxiter=5000, callback=lambda _x: cb()).x
            if np.all(np.isfinite(step)) and _dot(g, step) < 0.0:
                x_new = _retract(x, step, T, rho, u, V, free)
                r_new = prob.residual(x_new)
                phi_new = float(r_new @ r_new)
                if phi_new < phi:
                    accepted = True
                    break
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
        x, r, phi = x_new, r_new, phi_new
        stats["x"], stats["phi"], stats["iterations"] = x, phi, it
        cn = c_n(x)
        history.append(cn)
        if progress is not None:
            progress(Progress(it, max_iterations, cn[0], cn[1], phi, time.perf_counter() - t0))
        if rel < tolerance or float(np.abs(step).max()) < 1e-12:
            converged = True
            break
    return x, phi, it, converged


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
) -> MovingReport:
    """Optimise the vertices and the normals of ``mesh`` jointly (module docstring: the functional).

    ``initial_normals`` (``V×3``, default: area-weighted vertex normals) start the optimisation;
    ``weights`` override :data:`DEFAULT_WEIGHTS` by name (or name a preset of
    :data:`WEIGHT_PRESETS`, e.g. ``"denoise"``); ``version`` picks the normality term
    (1: Eq. 7, 2: Eq. 7*, 3: Eq. 11). Boundary normals (``boundary_mask``, default the mesh's
    boundary vertices) stay fixed unless ``free_boundary``. ``target_normals`` is the anchor of the
    ``normal_proximity`` term (default: the initial normals). ``solver`` is ``"direct"``, ``"cg"``
    or ``"auto"``. ``progress`` receives a :class:`congviz.core.optimize.Progress` after every
    accepted step; ``cancel`` (``threading.Event`` or callable) stops early with ``cancelled=True``
    and the last accepted state. Returns a :class:`MovingReport`.
    """
    if version not in VERSIONS:
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    if hessian not in ("auto", "newton", "gauss-newton", "auto-legacy"):
        raise ValueError(f"hessian must be 'auto', 'newton' or 'gauss-newton', got {hessian!r}")
    if solver not in ("auto", "direct", "cg"):
        raise ValueError(f"solver must be 'auto', 'direct' or 'cg', got {solver!r}")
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
    Pm = sp.diags(free)
    fixed_diag = sp.diags(1.0 - free)
    n_unknowns = int(free.sum())
    use = solver
    if use == "auto":
        use = "direct" if n_unknowns <= DIRECT_SOLVER_MAX_UNKNOWNS else "cg"

    x = np.concatenate([a0.reshape(-1), e_init.reshape(-1)])
    r = prob.residual(x)
    phi = float(r @ r)

    def c_n(xv):
        a, e = prob.split(xv)
        rn = prob.normality(a, e)
        un = np.einsum("ij,ij->i", e, e) - 1.0
        return float(rn @ rn), float(un @ un)

    c_initial, n_initial = c_n(x)
    history = [(c_initial, n_initial)]
    lam = 1e-4
    newton = hessian == "newton" and version != 1
    stats = {"solves": 0, "cg_iterations": 0}
    switch_rel = 1e-2
    it = 0
    converged = cancelled = False
    if n_unknowns == 0:
        converged = True
    try:
        if not converged and not newton and hessian != "auto-legacy":
            # Symmetry breaking: on perfectly regular meshes (tori of revolution) the symmetric state
            # is a saddle whose escape directions have zero gradient; a tiny deterministic
            # perturbation of the free normals (1e-6, fixed seed) lets the descent leave it.
            d = np.random.default_rng(_PERTURBATION_SEED).standard_normal((V, 3)) * _PERTURBATION
            d[e_fixed] = 0.0
            x_start, x = x, x.copy()
            x[3 * V:] += d.reshape(-1)
            stats.update(x=x_start, phi=phi, iterations=0)
            x, phi, it, converged = _gauss_newton(
                prob, x, free, use=use, rtol=solver_rtol, max_iterations=max_iterations, tolerance=tolerance,
                progress=progress, cancel=cancel, t0=t0, c_n=c_n, stats=stats, history=history)
        while not converged and it < max_iterations and (newton or hessian == "auto-legacy"):
            if _is_cancelled(cancel):
                raise Cancelled
            J = prob.jacobian(x) @ Pm
            g = J.T @ r
            gnorm = float(np.abs(g).max()) if g.size else 0.0
            if gnorm < 1e-14:
                converged = True
                break
            JTJ = (J.T @ J).tocsr()
            S = prob.second_order(x) if newton else None
            H_newton = (JTJ + Pm @ S @ Pm).tocsr() if S is not None else None
            accepted = False
            while not accepted:
                shift = sp.identity(6 * V, format="csr") * lam + fixed_diag
                A_gn = (JTJ + shift).tocsr()
                for H in ((H_newton, JTJ) if H_newton is not None else (JTJ,)):
                    if _is_cancelled(cancel):
                        raise Cancelled
                    A = A_gn if H is JTJ else (H + shift).tocsr()
                    step, ok = _solve(A, -g, use, solver_rtol, cancel, stats, A_gn)
                    step *= free
                    if not (ok and np.all(np.isfinite(step)) and float(g @ step) < 0.0):
                        continue
                    x_new = x + step
                    r_new = prob.residual(x_new)
                    phi_new = float(r_new @ r_new)
                    if phi_new < phi:
                        accepted = True
                        break
                if accepted:
                    lam = max(lam / 3.0, 1e-9)
                else:
                    lam *= 8.0
                    if lam > 1e8:
                        break
            it += 1
            if not accepted:
                converged = True  # no decrease possible: at a numerical minimum
                break
            rel = (phi - phi_new) / max(phi, _EPS)
            if hessian == "auto" and version != 1 and not newton and rel < switch_rel:
                newton = True  # Gauss-Newton has found the basin; finish with exact Newton steps
            x, r, phi = x_new, r_new, phi_new
            cn = c_n(x)
            history.append(cn)
            if progress is not None:
                progress(Progress(it, max_iterations, cn[0], cn[1], phi, time.perf_counter() - t0))
            if rel < tolerance or float(np.abs(step).max()) < 1e-12:
                converged = True
    except Cancelled:
        cancelled = True
        if "x" in stats:  # cancelled inside the Gauss-Newton engine: its last accepted state
            x, phi, it = stats["x"], stats["phi"], stats["iterations"]

    a, e = prob.split(x)
    c, n = c_n(x)
    terms = {k: float(v @ v) for k, v in prob.terms(x).items()}
    disp = np.linalg.norm(a - a0, axis=1) * scale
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
        displacement_max=float(disp.max()) if V else 0.0,
        displacement_rms=float(np.sqrt(np.mean(disp**2))) if V else 0.0,
        edge_length=scale,
        solver=use,
        solves=stats["solves"],
        cg_iterations=stats["cg_iterations"],
        history=history,
    )
