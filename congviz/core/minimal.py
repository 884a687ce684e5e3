"""The paper's open question on minimal surfaces: a normal congruence with H = 0 on every face.

Sect. 6 of the paper: "It seems difficult to gain nice geometric properties from the condition of
vanishing mean curvature. Nevertheless one of the known constructions of discrete minimal surfaces
might be equipped with a canonical normal congruence such that, when our theory is applied, mean
curvature vanishes." This module makes that testable:

* :func:`minimal_samples`: pieces of the catenoid, helicoid, Enneper and Scherk surfaces as
  triangulated (u, v) grids with their **exact** unit normals (every one has H = 0);
* :func:`pinkall_polthier`: discrete minimal surfaces by area minimisation with a fixed boundary
  (Pinkall & Polthier 1993: ``A_{k+1}`` minimises the Dirichlet energy over ``A_k``, the cotangent
  Laplace system with ``A_k``'s weights; its fixed point has vanishing discrete mean curvature
  normal at every interior vertex);
* :func:`minimal_congruence`: on a fixed mesh, least squares over the congruence ``e`` of

      Σ_f r_f²  +  w_H Σ_f (h H_f)²  +  μ Σ_i |e_i − e⁰_i|²  (+ w_n Σ_i (|e_i|² − 1)², off by default)

  at unit mean edge length ``h`` (``r_f`` Eq. 7*, ``H_f`` Eq. 13 in the face plane). Both are
  linear in ``e`` on a fixed mesh, so without the unit-length term the functional is quadratic and
  Gauss-Newton (Levenberg-Marquardt damped, for the optional unit-length term) ends after one step;
  as μ → 0 its minimiser tends to the projection of ``e⁰`` onto the congruences that satisfy both
  conditions exactly (the null space of the stacked linear conditions). :func:`minimal_path` runs
  a sequence of μ. It reports how close it gets (Table 1's ``c``, max ``|H_f| · h``, the normal
  turn) and where it fails (the faces above the tolerances).

Why it is hard (and what the numbers mean): on a fixed mesh with ``V`` vertices and ``F ≈ 2V``
faces, normality alone is ``F`` linear conditions on ``2V`` tangential unknowns (d.o.f. 2χ − b,
Sect. 5), and H = 0 adds ``F`` more. Any *constant* field ``e`` satisfies both trivially (it is far
from the normals: the proximity term rules it out), so a congruence that is normal, has H = 0 and
stays near the surface normals exists only where the mesh is special.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.linalg import splu, spsolve

from congviz.core.estimators import jet_fit_curvatures
from congviz.core.focal import NORMAL_TOL
from congviz.core.io import load_mesh
from congviz.core.linalg import Cancelled, is_cancelled
from congviz.core.mesh import TriMesh
from congviz.core.normality import jacobian_v2, relative_residuals, residuals_v2
from congviz.core.normals import METHODS, vertex_normals
from congviz.core.scipy_sparse import sp
from congviz.core.settings import AnalysisError
from congviz.core.surfaces import grid_faces

_EPS = 1e-300
#: A congruence counts as found when every face has ``|H_f| · h`` at most this (at unit mean edge
#: length; the exact normals of the smooth samples give 1e-3 - 1e-2 at a few thousand faces) ...
H_TOL = 1e-6
#: ... every face's relative normality residual at most this (:data:`congviz.core.focal.NORMAL_TOL`:
#: the inspector's "normal" faces, whose principal trihedra are orthogonal) ...
RESIDUAL_TOL = NORMAL_TOL
#: ... and no vertex normal turned more than this many degrees from the starting normals (a constant
#: field satisfies both conditions trivially).
TURN_TOL = 5.0
#: Default proximity μ at unit mean edge length: small enough that the conditions win where they
#: can be met near the normals (the eigenvalues of the conditions' normal matrix below it are
#: what the search can give up), large enough that the sparse solve stays accurate.
DEFAULT_MU = 1e-8
#: The μ sequence of :func:`minimal_path` (the trade-off between the conditions and the normals).
MU_PATH = (1e-2, 1e-4, 1e-6, 1e-8)
#: Default weight of Σ (h H_f)² relative to the normality residuals.
DEFAULT_WEIGHT_H = 1.0
SAMPLE_NAMES = ("catenoid", "helicoid", "enneper", "scherk")


# ------------------------------------------------------------------------------- the smooth samples
@dataclass(frozen=True)
class MinimalSample:
    """A triangulated piece of a minimal surface with its exact unit normals (``V×3``)."""

    mesh: TriMesh
    normals: np.ndarray
    name: str


def _grid(nu: int, nv: int, wrap_u: bool):
    return grid_faces(nu, nv, wrap_u, False)


def _parametric(name: str, n: int):
    """``(x(u, v), x_u, x_v, faces)`` on an ``n``-ish grid for the sample ``name``."""
    if name == "catenoid":  # (cosh v cos u, cosh v sin u, v), v ∈ [−1, 1], closed in u
        nu, nv = 2 * n, n
        u = np.arange(nu) * 2 * np.pi / nu
        v = np.linspace(-1.0, 1.0, nv + 1)
        U, W = (x.reshape(-1) for x in np.meshgrid(u, v, indexing="ij"))
        x = np.stack([np.cosh(W) * np.cos(U), np.cosh(W) * np.sin(U), W], 1)
        xu = np.stack([-np.cosh(W) * np.sin(U), np.cosh(W) * np.cos(U), 0 * U], 1)
        xv = np.stack([np.sinh(W) * np.cos(U), np.sinh(W) * np.sin(U), 1 + 0 * U], 1)
        return x, xu, xv, _grid(nu, nv, True)
    if name == "helicoid":  # (v cos u, v sin u, u / 2), u ∈ [−π, π], v ∈ [0.2, 1.2]
        nu, nv = 2 * n, n // 2
        u = np.linspace(-np.pi, np.pi, nu + 1)
        v = np.linspace(0.2, 1.2, nv + 1)
        U, W = (x.reshape(-1) for x in np.meshgrid(u, v, indexing="ij"))
        x = np.stack([W * np.cos(U), W * np.sin(U), 0.5 * U], 1)
        xu = np.stack([-W * np.sin(U), W * np.cos(U), 0.5 + 0 * U], 1)
        xv = np.stack([np.cos(U), np.sin(U), 0 * U], 1)
        return x, xu, xv, _grid(nu, nv, False)
    if name == "enneper":  # (u − u³/3 + u v², v − v³/3 + u² v, u² − v²), (u, v) ∈ [−1, 1]²
        t = np.linspace(-1.0, 1.0, n + 1)
        U, W = (x.reshape(-1) for x in np.meshgrid(t, t, indexing="ij"))
        x = np.stack([U - U**3 / 3 + U * W**2, W - W**3 / 3 + U**2 * W, U**2 - W**2], 1)
        xu = np.stack([1 - U**2 + W**2, 2 * U * W, 2 * U], 1)
        xv = np.stack([2 * U * W, 1 - W**2 + U**2, -2 * W], 1)
        return x, xu, xv, _grid(n, n, False)
    if name == "scherk":  # Scherk's first surface z = log(cos y / cos x), |x|, |y| ≤ 1.2
        t = np.linspace(-1.2, 1.2, n + 1)
        U, W = (x.reshape(-1) for x in np.meshgrid(t, t, indexing="ij"))
        x = np.stack([U, W, np.log(np.cos(W) / np.cos(U))], 1)
        xu = np.stack([1 + 0 * U, 0 * U, np.tan(U)], 1)
        xv = np.stack([0 * U, 1 + 0 * U, -np.tan(W)], 1)
        return x, xu, xv, _grid(n, n, False)
    raise ValueError(f"unknown minimal surface {name!r} (choose {', '.join(SAMPLE_NAMES)})")


def minimal_sample(name: str, n: int = 24) -> MinimalSample:
    """The sample ``name`` (:data:`SAMPLE_NAMES`) on a grid of about ``n`` cells a side, faces wound
    along ``x_u × x_v``, normals the exact unit ``x_u × x_v / |x_u × x_v|``."""
    x, xu, xv, faces = _parametric(name, int(n))
    normals = np.cross(xu, xv)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mesh = TriMesh(x, faces, name=name)
    flip = np.einsum("ij,ij->i", mesh.face_cross, normals[faces].sum(axis=1)) < 0
    if flip.any():
        f = faces.copy()
        f[flip] = f[flip][:, ::-1]
        mesh = TriMesh(x, f, name=name)
    return MinimalSample(mesh=mesh, normals=normals, name=name)


def minimal_samples(n: int = 24) -> list[MinimalSample]:
    """Every sample of :data:`SAMPLE_NAMES` at resolution ``n``."""
    return [minimal_sample(s, n) for s in SAMPLE_NAMES]


# ----------------------------------------------------------------- Pinkall–Polthier area minimisation
def cotangent_laplacian(mesh: TriMesh) -> sp.csr_matrix:
    """The symmetric ``V×V`` cotangent matrix ``L`` (``(L x)_i = ½ Σ_j (cot α_ij + cot β_ij)(x_j − x_i)``):
    ``−L x`` is the gradient of the area at the vertices (Pinkall & Polthier, Eq. 2)."""
    a = mesh.vertices
    f = mesh.faces
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = f[:, (k + 1) % 3], f[:, (k + 2) % 3], f[:, k]
        u, w = a[i] - a[o], a[j] - a[o]
        cot = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(np.cross(u, w), axis=1), _EPS)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
    V = mesh.n_vertices
    W = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(V, V))
    return (W - sp.diags(np.asarray(W.sum(axis=1)).ravel())).tocsr()


def mean_curvature_normal(mesh: TriMesh) -> np.ndarray:
    """The discrete mean curvature normal ``(L a)_i / A_i`` (``A_i`` a third of the star's area):
    zero at the interior vertices of a discrete minimal surface; its length is ``2|H|``."""
    star = np.bincount(mesh.faces.reshape(-1), np.repeat(mesh.face_areas / 3.0, 3), mesh.n_vertices)
    return (cotangent_laplacian(mesh) @ mesh.vertices) / np.maximum(star, _EPS)[:, None]


def discrete_mean_curvature(mesh: TriMesh) -> float:
    """``max |(L a)_i| / A_i · h`` over the interior vertices: the largest discrete mean curvature
    normal at unit mean edge length (0 on a discrete minimal surface)."""
    inner = ~mesh.boundary_vertex_mask
    if not inner.any():
        return 0.0
    return float(np.max(np.linalg.norm(mean_curvature_normal(mesh), axis=1)[inner]) * mesh.mean_edge_length)


def pinkall_polthier(mesh: TriMesh, iterations: int = 200, tol: float = 1e-9, patience: int = 20,
                     cancel=None) -> tuple[TriMesh, int]:
    """Area minimisation with the boundary fixed (Pinkall & Polthier 1993): ``A_{k+1}`` solves the
    cotangent Laplace system of ``A_k`` (``L_k a = 0`` at interior vertices, the boundary kept).

    Returns the iterate with the smallest :func:`discrete_mean_curvature` and the number of steps
    taken. It stops when that is below ``tol``, or when ``patience`` steps in a row did not lower
    it: past the discrete minimal surface the iteration keeps lowering the area by sliding vertices
    tangentially (triangles degenerate), which raises the mean curvature normal again. Needs
    boundary vertices (a closed mesh has none to hold it).
    """
    boundary = mesh.boundary_vertex_mask
    if not boundary.any():
        raise ValueError(f"{mesh.name or 'mesh'}: area minimisation needs a boundary to keep fixed")
    inner = np.flatnonzero(~boundary)
    fixed = np.flatnonzero(boundary)
    a = np.array(mesh.vertices, dtype=np.float64)
    best, best_hn, since = mesh, discrete_mean_curvature(mesh), 0
    cur = mesh
    k = 0
    while k < int(iterations):
        k += 1
        if is_cancelled(cancel):
            raise Cancelled("area minimisation cancelled")
        L = cotangent_laplacian(cur)
        Lii = L[inner][:, inner].tocsc()
        rhs = -(L[inner][:, fixed] @ a[fixed])
        a = a.copy()
        a[inner] = spsolve(Lii, rhs)
        cur = mesh.with_vertices(a)
        hn = discrete_mean_curvature(cur)
        if hn < best_hn:
            best, best_hn, since = cur, hn, 0
        else:
            since += 1
        if best_hn < tol or since >= patience:
            break
    return best, k


# ------------------------------------------------------------------------------ the H = 0 search
def mean_curvature_coefficients(a: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``F×3×3``: ``H_f = Σ_c ⟨C_fc, e_c⟩`` (Eq. 13 with ``n`` the unit face normal, fixed vertices).

    ``2H [n, a12, a13] = −((n × a12) · e13 + (a13 × n) · e12)`` with ``e12 = e0 − e1``,
    ``e13 = e0 − e2``, so the corner coefficients are ``C_1 = (a13 × n) / 2D``,
    ``C_2 = (n × a12) / 2D``, ``C_0 = −C_1 − C_2`` with ``D = [n, a12, a13]`` (a constant ``e`` has H = 0).
    """
    a = np.asarray(a, dtype=np.float64)
    c = a[faces]
    a12, a13 = c[:, 0] - c[:, 1], c[:, 0] - c[:, 2]
    cr = np.cross(a12, a13)
    D2 = np.linalg.norm(cr, axis=1)
    n = cr / np.maximum(D2, _EPS)[:, None]
    den = np.where(D2 > _EPS, 2.0 * D2, np.nan)[:, None]
    C1 = np.cross(a13, n) / den
    C2 = np.cross(n, a12) / den
    return np.stack([-C1 - C2, C1, C2], axis=1)


def face_mean_curvature(a, faces, e) -> np.ndarray:
    """``H_f`` of Eq. 13 in the face plane (version 2), through :func:`mean_curvature_coefficients`."""
    C = mean_curvature_coefficients(a, faces)
    return np.einsum("fcj,fcj->f", C, np.asarray(e, dtype=np.float64)[faces])


def _coefficient_matrix(faces, C, V) -> sp.csr_matrix:
    F = faces.shape[0]
    rows = np.repeat(np.arange(F), 9)
    cols = (3 * faces[:, :, None] + np.arange(3)[None, None, :]).reshape(-1)
    return sp.csr_matrix((np.nan_to_num(C).reshape(-1), (rows, cols)), shape=(F, 3 * V))


def minimal_residuals(a, faces, e, e0, mu: float, weight_h: float, weight_unit: float = 1.0) -> np.ndarray:
    """The stacked residual vector ``[r_f, √w_H H_f, √w_n (|e_i|² − 1), √μ (e_i − e⁰_i)]`` (unit
    edge length ``a``): its squared norm is the functional of :func:`minimal_congruence`."""
    e = np.asarray(e, dtype=np.float64)
    return np.concatenate([
        residuals_v2(a, faces, e),
        np.sqrt(weight_h) * face_mean_curvature(a, faces, e),
        np.sqrt(weight_unit) * (np.einsum("ij,ij->i", e, e) - 1.0),
        np.sqrt(mu) * (e - e0).reshape(-1),
    ])


def minimal_jacobian(a, faces, e, mu: float, weight_h: float, weight_unit: float = 1.0) -> sp.csr_matrix:
    """``∂/∂e`` (``3V`` columns, ``e`` flattened row-major) of :func:`minimal_residuals`."""
    e = np.asarray(e, dtype=np.float64)
    V = e.shape[0]
    Jr = jacobian_v2(a, faces, V)
    JH = np.sqrt(weight_h) * _coefficient_matrix(faces, mean_curvature_coefficients(a, faces), V)
    rows = np.repeat(np.arange(V), 3)
    Ju = sp.csr_matrix((np.sqrt(weight_unit) * 2.0 * e.reshape(-1), (rows, np.arange(3 * V))), shape=(V, 3 * V))
    Jp = np.sqrt(mu) * sp.identity(3 * V, format="csr")
    return sp.vstack([Jr, JH, Ju, Jp]).tocsr()


@dataclass
class MinimalReport:
    """What :func:`minimal_congruence` found. Per face: ``H`` (file units), ``h_H = |H_f| · h``,
    ``relative_residual`` (:func:`congviz.core.normality.relative_residuals`); per vertex
    ``normal_turn`` (degrees from the starting normals); ``c`` is Table 1's Σ r_f² at unit edge
    length; ``*_initial`` the same for the starting normals. ``found``: every face within
    :data:`H_TOL` and :data:`RESIDUAL_TOL` with no normal turned beyond :data:`TURN_TOL`."""

    normals: np.ndarray
    normals_initial: np.ndarray
    H: np.ndarray
    h_H: np.ndarray
    relative_residual: np.ndarray
    normal_turn: np.ndarray
    #: per vertex ``|e_i|`` (the search may shorten the vectors; H = 0 and normality do not depend on a common scale)
    length: np.ndarray
    c: float
    c_initial: float
    h_H_max_initial: float
    iterations: int
    converged: bool
    mu: float
    weight_h: float
    free_boundary: bool
    history: list = field(default_factory=list)

    @property
    def h_H_max(self) -> float:
        return float(np.nanmax(self.h_H)) if self.h_H.size else 0.0

    @property
    def faces_failing(self) -> np.ndarray:
        """Faces where H = 0 or normality is not met (the tolerances of :data:`H_TOL`, :data:`RESIDUAL_TOL`)."""
        return ~((self.h_H <= H_TOL) & (self.relative_residual <= RESIDUAL_TOL))

    @property
    def found(self) -> bool:
        turn = float(np.nanmax(self.normal_turn)) if self.normal_turn.size else 0.0
        return bool(not self.faces_failing.any() and turn <= TURN_TOL)

    def summary(self, mesh: TriMesh | None = None) -> dict:
        t = self.normal_turn[np.isfinite(self.normal_turn)]
        out = {
            "found": self.found,
            "residual_c_initial": self.c_initial, "residual_c": self.c,
            "h_H_max_initial": self.h_H_max_initial, "h_H_max": self.h_H_max,
            "h_H_rms": float(np.sqrt(np.nanmean(self.h_H**2))) if self.h_H.size else 0.0,
            "relative_residual_max": float(np.nanmax(self.relative_residual)) if self.h_H.size else 0.0,
            "normal_turn_mean": float(t.mean()) if t.size else 0.0,
            "normal_turn_max": float(t.max()) if t.size else 0.0,
            "length_min": float(np.min(self.length)) if self.length.size else 0.0,
            "length_max": float(np.max(self.length)) if self.length.size else 0.0,
            "faces_failing": int(np.count_nonzero(self.faces_failing)),
            "iterations": self.iterations, "converged": self.converged,
            "mu": self.mu, "weight_h": self.weight_h, "free_boundary": self.free_boundary,
        }
        if mesh is not None:
            on_boundary = mesh.boundary_vertex_mask[mesh.faces].any(axis=1)
            fail = self.faces_failing
            out["faces"] = mesh.n_faces
            out["faces_failing_at_boundary"] = int(np.count_nonzero(fail & on_boundary))
            out["faces_failing_inside"] = int(np.count_nonzero(fail & ~on_boundary))
        return out


def _turn_degrees(e0, e) -> np.ndarray:
    d = np.einsum("ij,ij->i", e0, e) / np.maximum(np.linalg.norm(e0, axis=1) * np.linalg.norm(e, axis=1), _EPS)
    return np.degrees(np.arccos(np.clip(d, -1.0, 1.0)))


def minimal_congruence(mesh: TriMesh, normals, *, mu: float = DEFAULT_MU, weight_h: float = DEFAULT_WEIGHT_H,
                       weight_unit: float = 0.0, free_boundary: bool = True, max_iterations: int = 30,
                       tol: float = 1e-14,
                       progress: Callable[[int, float], None] | None = None, cancel=None) -> MinimalReport:
    """Look for a normal congruence with H = 0 on every face of the fixed ``mesh`` near ``normals``.

    Parameters
    ----------
    mesh : TriMesh
        The fixed mesh ``A``.
    normals : (V, 3) float
        The starting congruence ``e⁰`` (estimated or exact unit normals); also the proximity target.
    mu : float
        Proximity weight μ at unit mean edge length (small: closer to the conditions, further from ``e⁰``).
    weight_h : float
        Weight ``w_H`` of ``Σ (h H_f)²`` beside the normality residuals (Eq. 7*).
    weight_unit : float
        Weight ``w_n`` of the unit-length residuals ``|e_i|² − 1`` (0: off; H = 0 and normality are
        both invariant under scaling ``e``, so lengths are a choice, not a condition).
    free_boundary : bool
        Optimise the boundary normals too (default); else they stay at ``e⁰``.
    max_iterations, tol
        Gauss-Newton / Levenberg-Marquardt steps, and the relative decrease of the functional that stops them.
    progress, cancel
        ``progress(iteration, cost)`` after each step; ``cancel`` polled between steps (:class:`Cancelled`).

    Returns
    -------
    MinimalReport
    """
    for name, w in (("mu", mu), ("weight_h", weight_h), ("weight_unit", weight_unit)):
        if not (np.isfinite(w) and w >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {w!r}")
    h = mesh.mean_edge_length
    a = mesh.vertices / h
    faces = mesh.faces
    e0 = np.array(normals, dtype=np.float64)
    if e0.shape != (mesh.n_vertices, 3) or not np.isfinite(e0).all():
        raise ValueError(f"normals must be a finite V×3 array ({mesh.n_vertices}×3), got shape {e0.shape}")
    e0 /= np.maximum(np.linalg.norm(e0, axis=1, keepdims=True), _EPS)
    free = np.ones(mesh.n_vertices, bool) if free_boundary else ~mesh.boundary_vertex_mask
    cols = (3 * np.flatnonzero(free)[:, None] + np.arange(3)).reshape(-1)
    e = e0.copy()

    def cost_of(x):
        r = minimal_residuals(a, faces, x, e0, mu, weight_h, weight_unit)
        return float(r @ r), r

    cost, r = cost_of(e)
    history = [cost]
    lam = 1e-12 if weight_unit == 0 else 1e-8  # quadratic without the unit term: the Gauss-Newton step is exact
    converged = False
    it = 0
    for it in range(1, int(max_iterations) + 1):
        if is_cancelled(cancel):
            raise Cancelled("minimal-surface search cancelled")
        J = minimal_jacobian(a, faces, e, mu, weight_h, weight_unit)[:, cols].tocsc()
        JtJ = (J.T @ J).tocsc()
        g = J.T @ r
        diag = JtJ.diagonal()
        accepted = False
        for _ in range(12):  # Levenberg-Marquardt: raise the damping until the step lowers the cost
            A = (JtJ + sp.diags(lam * np.maximum(diag, 1e-12))).tocsc()
            step = splu(A).solve(-g)
            trial = e.copy()
            trial.reshape(-1)[cols] += step
            c_new, r_new = cost_of(trial)
            if c_new <= cost:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged = True  # no descent direction left at machine precision
            break
        decrease = (cost - c_new) / max(cost, _EPS)
        e, r, cost = trial, r_new, c_new
        lam = max(lam / 10.0, 1e-12)
        history.append(cost)
        if progress is not None:
            progress(it, cost)
        if decrease < tol:
            converged = True
            break
    H0 = face_mean_curvature(a, faces, e0)
    Hu = face_mean_curvature(a, faces, e)
    c0 = residuals_v2(a, faces, e0)
    c1 = residuals_v2(a, faces, e)
    return MinimalReport(
        normals=e, normals_initial=e0, H=Hu / h, h_H=np.abs(Hu), relative_residual=relative_residuals(a, faces, e, 2),
        normal_turn=_turn_degrees(e0, e), c=float(c1 @ c1), c_initial=float(c0 @ c0),
        length=np.linalg.norm(e, axis=1),
        h_H_max_initial=float(np.nanmax(np.abs(H0))) if H0.size else 0.0, iterations=it, converged=converged,
        mu=float(mu), weight_h=float(weight_h), free_boundary=bool(free_boundary), history=history,
    )


def minimal_path(mesh: TriMesh, normals, mus=MU_PATH, **kw) -> list[MinimalReport]:
    """:func:`minimal_congruence` for each μ of ``mus`` (largest first): the trade-off between the
    conditions (c, max |H|·h) and the distance to the starting normals (the normal turn)."""
    return [minimal_congruence(mesh, normals, mu=float(mu), **kw) for mu in mus]


# ------------------------------------------------------------------------------ the analysis mode
@dataclass
class MinimalAnalysis:
    """``congviz minimal`` / :func:`analyze_minimal`: the mesh, where its starting normals came
    from, and the search's :class:`MinimalReport`."""

    mesh: TriMesh
    report: MinimalReport
    normals_source: str
    source: str = ""
    warnings: tuple = ()

    def summary(self) -> dict:
        return {"mesh": self.mesh.name, "faces": self.mesh.n_faces, "vertices": self.mesh.n_vertices,
                "normals": self.normals_source, **self.report.summary(self.mesh), "warnings": list(self.warnings)}

    def face_table(self) -> dict[str, np.ndarray]:
        """Per-face columns (the ``.csv``): face, barycenter, H, |H|·h, relative residual, failing."""
        b = self.mesh.face_barycenters
        rep = self.report
        return {"face": np.arange(self.mesh.n_faces), "bx": b[:, 0], "by": b[:, 1], "bz": b[:, 2], "H": rep.H,
                "h_H": rep.h_H, "relative_residual": rep.relative_residual,
                "failing": rep.faces_failing.astype(np.float64)}

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything for an ``.npz``: the mesh, both congruences, the per-face and per-vertex results."""
        rep = self.report
        return {"vertices": self.mesh.vertices, "faces": self.mesh.faces, "normals": rep.normals,
                "normals_initial": rep.normals_initial, "H": rep.H, "h_H": rep.h_H,
                "relative_residual": rep.relative_residual, "failing": rep.faces_failing,
                "normal_turn": rep.normal_turn, "length": rep.length,
                "summary_json": np.array(json.dumps(self.summary()))}


def analyze_minimal(source, *, normals: str = "auto", mu: float = DEFAULT_MU, weight_h: float = DEFAULT_WEIGHT_H,
                    weight_unit: float = 0.0, free_boundary: bool = True, max_iterations: int = 30, progress=None,
                    cancel=None) -> MinimalAnalysis:
    """Load ``source`` (a path or a :class:`TriMesh`) and run :func:`minimal_congruence` from its
    normals: ``normals="auto"`` takes the file's vertex normals when it has them (the samples of
    ``assets/minimal`` carry their exact normals), else the jet fit; ``"file"``, ``"jet"``,
    ``"area"`` force one."""

    warnings: list[str] = []
    if isinstance(source, TriMesh):
        mesh, src = source, source.name
    else:
        mesh, warnings = load_mesh(source)
        src = str(source)
    if normals == "auto":
        normals = "file" if mesh.vertex_normals_file is not None else "jet"
    if normals not in METHODS:
        raise AnalysisError(f"unknown normals {normals!r} (choose auto, {', '.join(METHODS)})")
    if normals == "file" and mesh.vertex_normals_file is None:
        raise AnalysisError(f"{mesh.name or src}: the file has no vertex normals (use --normals jet)")
    if mesh.n_faces == 0:
        raise AnalysisError(f"{mesh.name or src}: the mesh has no faces")
    if normals == "jet":  # the default analysis' estimate, with its cancel polls
        e0 = np.array(jet_fit_curvatures(mesh, cancel=cancel).normal)
        bad = ~np.isfinite(e0).all(axis=1)
        e0[bad] = vertex_normals(mesh, "area")[bad]
    else:
        e0 = vertex_normals(mesh, normals)
    try:
        rep = minimal_congruence(mesh, e0, mu=mu, weight_h=weight_h, weight_unit=weight_unit,
                                 free_boundary=free_boundary, max_iterations=max_iterations, progress=progress,
                                 cancel=cancel)
    except ValueError as exc:
        raise AnalysisError(f"{mesh.name or src}: {exc}") from None
    return MinimalAnalysis(mesh=mesh, report=rep, normals_source=normals, source=src, warnings=tuple(warnings))


def minimal_text(s: dict) -> str:
    """The report of ``congviz minimal`` in three lines (CLI and app)."""
    verdict = "found" if s["found"] else "not found"
    where = ""
    if not s["found"] and "faces_failing_inside" in s:
        where = (f"; failing faces: {s['faces_failing']} of {s['faces']} ({s['faces_failing_at_boundary']} touching "
                 f"the boundary, {s['faces_failing_inside']} inside)")
    return (f"H = 0 normal congruence: {verdict} (μ {s['mu']:g}, w_H {s['weight_h']:g}, {s['iterations']} iterations)"
            f"\nresidual c {s['residual_c_initial']:.3e} → {s['residual_c']:.3e}, "
            f"max |H|·h {s['h_H_max_initial']:.3e} → {s['h_H_max']:.3e}, "
            f"max relative residual {s['relative_residual_max']:.2e}"
            f"\nnormal turn: mean {s['normal_turn_mean']:.3f}°, max {s['normal_turn_max']:.3f}°{where}")
