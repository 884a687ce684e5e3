"""Focal geometry of one face's piece of congruence (Sect. 2-4 of the paper).

A face with corners ``a_i, a_j, a_k`` and congruence vectors ``e_i, e_j, e_k`` carries the piece of
line congruence (Eq. 5)

    x(u, v, λ) = a(u, v) + λ e(u, v),   a(u, v) = a_i + u a_ji + v a_ki,   e(u, v) = e_i + u e_ji + v e_ki,

with ``a_ji = a_j − a_i`` (so ``a_u = a_j − a_i``, ``a_v = a_k − a_i``, ``e_u = e_j − e_i``,
``e_v = e_k − e_i``; the barycenter is ``(u, v) = (1/3, 1/3)``). This module computes its planes
``P_λ``, torsal directions (Eq. 1), focal points (Eq. 3), the normal line of Prop. 3.2, principal
trihedra and their apex (Eqs. 8-10, Prop. 3.3), the Monge cone (footnote of Eq. 8), the focal
surface and the regression parabolas (Fig. 2), the orthogonal mesh of Fig. 5 and the Prop. 4.2
check. Conventions (signs, misprints) follow ``docs/conventions.md``.

Array conventions: a face is given by ``a`` and ``e`` of shape ``(..., 3, 3)`` (rows = corners
``i, j, k``); the point functions broadcast over the leading ``...`` axes, so the same function
serves one face (``3×3``) and all faces (``F×3×3``). Sampling functions (cones, conics, focal
surface) take a single face.

Degenerate cases are explicit: focal points at infinity are ``λ = ±inf`` (``numpy.inf``) with
``finite`` False; complex focal points / torsal directions (elliptic lines) are masked by
``real`` False and their slots hold NaN *only* behind that mask; undetermined objects carry a
``valid``/``unique`` flag. :class:`FaceGeometry` collects everything for one face and
:meth:`FaceGeometry.to_dict` is JSON-serialisable (``None`` for infinity/undefined).

Pure numpy/scipy: no Qt, no VTK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from congviz.core.curvature import beta_angles, face_curvatures
from congviz.core.normality import face_normality_residuals
from congviz.core.signatures import mesh_first

_TINY = 1e-300
#: |μ| ≥ 1/INFINITY_TOL (μ = λ in units of the face size) counts as a focal point at infinity.
INFINITY_TOL = 1e-9
#: relative tolerance for "parabolic" (min|k| ≤ tol·max|k|) and linearly dependent e_i.
PARABOLIC_TOL = 1e-6
#: relative tolerance for "umbilic" (k1 − k2 ≤ tol·max|k|), as FaceCurvatures.umbilic.
UMBILIC_TOL = 1e-3
#: relative Eq. 6* residual below which a face counts as version-2 normal.
NORMAL_TOL = 1e-6
#: a double root of Eq. 3 whose Eq. 1 form has eigenvalues of opposite sign with |small/large| above
#: this ratio is an umbilic line (every direction torsal), not a parabolic one.
UMBILIC_FORM_RATIO = 1e-3
#: max |cos| between the planes up to which a computed trihedron of a normal face counts as principal.
TRIHEDRON_TOL = 1e-3

# line / quadratic kinds (Eq. 1 and Eq. 3 give the same classification)
DEGENERATE = -1  #: every point (Eq. 3) / every direction (Eq. 1) is focal / torsal
ELLIPTIC = 0  #: no real focal points / torsal directions
PARABOLIC = 1  #: one double focal point / torsal direction
HYPERBOLIC = 2  #: two distinct real focal points / torsal directions
KIND_NAMES = {DEGENERATE: "degenerate", ELLIPTIC: "elliptic", PARABOLIC: "parabolic", HYPERBOLIC: "hyperbolic"}


# ---------------------------------------------------------------------------------------- helpers
def _dot(x, y):
    return np.einsum("...i,...i->...", x, y)


def _det3(x, y, z):
    """``[x, y, z]`` (triple product), broadcast."""
    return _dot(x, np.cross(y, z))


def _norm(x):
    return np.linalg.norm(x, axis=-1)


def _unit(x):
    n = _norm(x)[..., None]
    return x / np.maximum(n, _TINY)


def _plane_basis(n):
    """Orthonormal ``t1, t2`` with ``t1 × t2 = n̂`` for (batched) nonzero ``n``."""
    n = _unit(np.asarray(n, dtype=float))
    ref = np.where((np.abs(n[..., 0]) < 0.9)[..., None], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = _unit(ref - _dot(ref, n)[..., None] * n)
    t2 = np.cross(n, t1)
    return t1, t2


def _as_face(a, e):
    a = np.asarray(a, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    if a.shape[-2:] != (3, 3) or e.shape[-2:] != (3, 3):
        raise ValueError(f"a and e must be (..., 3, 3), got {a.shape} and {e.shape}")
    return a, e


def _f(x):
    """JSON float: ``None`` for non-finite."""
    x = float(x)
    return x if math.isfinite(x) else None


def _vec(x):
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):
        return None
    return [float(c) for c in x]


# ---------------------------------------------------------------------------------- Eq. 5, P_λ, A^t
@dataclass(frozen=True)
class FaceParametrization:
    """The affine data of Eq. 5: ``a(u,v) = a0 + u a_u + v a_v``, ``e(u,v) = e0 + u e_u + v e_v``."""

    a0: np.ndarray
    a_u: np.ndarray
    a_v: np.ndarray
    e0: np.ndarray
    e_u: np.ndarray
    e_v: np.ndarray

    @property
    def size(self) -> np.ndarray:
        """Face size ``L`` (mean edge length), the length unit used for tolerances and sampling."""
        a_w = self.a_v - self.a_u
        return (_norm(self.a_u) + _norm(self.a_v) + _norm(a_w)) / 3.0

    @property
    def e_scale(self) -> np.ndarray:
        """``|e(1/3, 1/3)|`` (≈ 1 for unit vertex vectors)."""
        return _norm(self.e0 + (self.e_u + self.e_v) / 3.0)

    @property
    def lam_scale(self) -> np.ndarray:
        """``S = L / |e|``: the λ that moves a point by about one face size."""
        return self.size / np.maximum(self.e_scale, _TINY)


def face_parametrization(a, e) -> FaceParametrization:
    """Eq. 5 for faces ``a`` (corner rows ``a_i, a_j, a_k``) and congruence vectors ``e``."""
    a, e = _as_face(a, e)
    return FaceParametrization(
        a0=a[..., 0, :],
        a_u=a[..., 1, :] - a[..., 0, :],
        a_v=a[..., 2, :] - a[..., 0, :],
        e0=e[..., 0, :],
        e_u=e[..., 1, :] - e[..., 0, :],
        e_v=e[..., 2, :] - e[..., 0, :],
    )


def reference_point(a, e, u, v):
    """``a(u, v)`` (Eq. 5)."""
    p = face_parametrization(a, e)
    u = np.asarray(u, dtype=float)[..., None]
    v = np.asarray(v, dtype=float)[..., None]
    return p.a0 + u * p.a_u + v * p.a_v


def line_direction(a, e, u, v):
    """``e(u, v)``, the direction of the congruence line ``L(u, v)`` (Eq. 5)."""
    p = face_parametrization(a, e)
    u = np.asarray(u, dtype=float)[..., None]
    v = np.asarray(v, dtype=float)[..., None]
    return p.e0 + u * p.e_u + v * p.e_v


def congruence_point(a, e, u, v, lam):
    """``x(u, v, λ) = a(u, v) + λ e(u, v)`` (Eq. 5)."""
    lam = np.asarray(lam, dtype=float)[..., None]
    return reference_point(a, e, u, v) + lam * line_direction(a, e, u, v)


def plane_vertices(a, e, lam):
    """Vertices ``(1 − λ) a_i + λ b_i = a_i + λ e_i`` spanning the plane ``P_λ`` (``(..., 3, 3)``)."""
    a, e = _as_face(a, e)
    lam = np.asarray(lam, dtype=float)[..., None, None]
    return a + lam * e


def plane_normal(a, e, lam):
    """Unnormalised normal ``n_λ = x_u × x_v = (a_u + λ e_u) × (a_v + λ e_v)`` of ``P_λ`` (Eq. 8).

    Quadratic in λ: ``n_λ = A0 + λ A1 + λ² A2`` (see :func:`plane_normal_coefficients`).
    """
    p = face_parametrization(a, e)
    lam = np.asarray(lam, dtype=float)[..., None]
    return np.cross(p.a_u + lam * p.e_u, p.a_v + lam * p.e_v)


def plane_normal_coefficients(a, e):
    """``(A0, A1, A2)`` with ``n_λ = A0 + λ A1 + λ² A2``: ``A0 = a_u×a_v``,
    ``A1 = a_u×e_v + e_u×a_v``, ``A2 = e_u×e_v`` (Eq. 8 in general coordinates)."""
    p = face_parametrization(a, e)
    return (
        np.cross(p.a_u, p.a_v),
        np.cross(p.a_u, p.e_v) + np.cross(p.e_u, p.a_v),
        np.cross(p.e_u, p.e_v),
    )


def plane(a, e, lam):
    """``(point, unit normal)`` of ``P_λ``: the point is the barycenter ``x(1/3, 1/3, λ)``."""
    return congruence_point(a, e, 1.0 / 3.0, 1.0 / 3.0, lam), _unit(plane_normal(a, e, lam))


def offset_vertices(vertices, normals, t):
    """Vertices ``a_i^t = a_i + t e_i`` of the offset mesh ``A^t`` (Sect. 4)."""
    return np.asarray(vertices, dtype=float) + float(t) * np.asarray(normals, dtype=float)


# ------------------------------------------------------------------------------- Eq. 3: focal points
def focal_coefficients(a, e, u, v):
    """Coefficients ``(c2, c1, c0)`` of Eq. 3 on the line ``L(u, v)``:

    ``[x_u, x_v, x_λ] = [e_u, e_v, e] λ² + ([a_u, e_v, e] + [e_u, a_v, e]) λ + [a_u, a_v, e]``.
    """
    p = face_parametrization(a, e)
    d = line_direction(a, e, u, v)
    c2 = _det3(p.e_u, p.e_v, d)
    c1 = _det3(p.a_u, p.e_v, d) + _det3(p.e_u, p.a_v, d)
    c0 = _det3(p.a_u, p.a_v, d)
    return c2, c1, c0


@dataclass(frozen=True)
class FocalRoots:
    """Real roots λ of Eq. 3 on some lines (arrays broadcast over the lines, last axis = 2 roots).

    ``lam``: finite roots ascending first, infinite roots (``±inf``) last; NaN only where ``real``
    is False. ``kind``: :data:`HYPERBOLIC` (two distinct real), :data:`PARABOLIC` (double root),
    :data:`ELLIPTIC` (complex pair), :data:`DEGENERATE` (Eq. 3 vanishes identically).
    ``points``: ``x(u, v, λ)`` (NaN where not real and finite).
    """

    lam: np.ndarray
    real: np.ndarray
    finite: np.ndarray
    kind: np.ndarray
    points: np.ndarray
    u: np.ndarray
    v: np.ndarray


def solve_focal_quadratic(c2, c1, c0, lam_scale=1.0):
    """Real roots of ``c2 λ² + c1 λ + c0 = 0`` (Eq. 3) with explicit infinities.

    Works in ``μ = λ / lam_scale`` with the numerically stable formula ``q = −(c1 + sgn(c1)√D)/2``,
    roots ``q/c2`` and ``c0/q``. A root with ``|μ| ≥ 1/INFINITY_TOL`` (``c2 → 0``: parabolic line,
    e.g. a cylinder) is ``±inf``. Returns ``(lam (...,2), real (...,2), kind (...))``.
    """
    S = np.asarray(lam_scale, dtype=float)
    c2 = np.asarray(c2, dtype=float) * S * S
    c1 = np.asarray(c1, dtype=float) * S
    c0 = np.asarray(c0, dtype=float)
    c2, c1, c0 = np.broadcast_arrays(c2, c1, c0)
    m = np.maximum(np.maximum(np.abs(c2), np.abs(c1)), np.abs(c0))
    deg = m <= _TINY * 1e10
    ms = np.where(deg, 1.0, m)
    c2, c1, c0 = c2 / ms, c1 / ms, c0 / ms
    D = c1 * c1 - 4.0 * c2 * c0
    Dscale = c1 * c1 + 4.0 * np.abs(c2 * c0)
    double = np.abs(D) <= 1e-12 * Dscale
    complex_ = (D < 0) & ~double
    sq = np.sqrt(np.where(double | complex_, 0.0, np.maximum(D, 0.0)))
    sgn = np.where(c1 >= 0, 1.0, -1.0)
    q = -0.5 * (c1 + sgn * sq)
    big = 1.0 / INFINITY_TOL
    with np.errstate(divide="ignore", invalid="ignore"):
        muA = np.where(np.abs(c2) * big > np.abs(q), q / np.where(c2 == 0, 1.0, c2), np.inf)
        muB = np.where(np.abs(q) * big > np.abs(c0), c0 / np.where(q == 0, 1.0, q), np.inf)
    # q == 0 happens only for c1 = 0 and D = 0, i.e. c2 c0 = 0: a double root at 0 or at infinity.
    qzero = q == 0
    zero_double = qzero & (np.abs(c2) >= np.abs(c0))
    muA = np.where(qzero, np.where(zero_double, 0.0, np.inf), muA)
    muB = np.where(qzero, np.where(zero_double, 0.0, np.inf), muB)
    # also treat "both roots beyond the horizon" uniformly
    muA = np.where(np.abs(muA) >= big, np.inf, muA)
    muB = np.where(np.abs(muB) >= big, np.inf, muB)
    lo = np.where(np.abs(muA) <= np.abs(muB), muA, muB)
    hi = np.where(np.abs(muA) <= np.abs(muB), muB, muA)
    # order: finite ascending, infinite last
    both_finite = np.isfinite(lo) & np.isfinite(hi)
    first = np.where(both_finite, np.minimum(lo, hi), lo)
    second = np.where(both_finite, np.maximum(lo, hi), hi)
    mu = np.stack([first, second], axis=-1)
    real = np.stack([~complex_ & ~deg] * 2, axis=-1)
    mu = np.where(real, mu, np.nan)
    kind = np.where(deg, DEGENERATE, np.where(complex_, ELLIPTIC, np.where(double, PARABOLIC, HYPERBOLIC)))
    return mu * S[..., None], real, kind


def focal_points(a, e, u, v) -> FocalRoots:
    """Focal points of the lines ``L(u, v)``: the real roots λ of Eq. 3 and ``x(u, v, λ)``."""
    p = face_parametrization(a, e)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    c2, c1, c0 = focal_coefficients(a, e, u, v)
    lam, real, kind = solve_focal_quadratic(c2, c1, c0, p.lam_scale)
    finite = real & np.isfinite(lam)
    base = reference_point(a, e, u, v)[..., None, :]
    d = line_direction(a, e, u, v)[..., None, :]
    pts = base + np.where(finite, lam, 0.0)[..., None] * d
    pts = np.where(finite[..., None], pts, np.nan)
    return FocalRoots(lam=lam, real=real, finite=finite, kind=kind, points=pts, u=u, v=v)


def barycenter_focal_points(a, e) -> FocalRoots:
    """Focal points of the line ``L(1/3, 1/3)`` through the barycenters (the blue line of Fig. 2a)."""
    a, _ = _as_face(a, e)
    third = np.full(a.shape[:-2], 1.0 / 3.0)
    return focal_points(a, e, third, third)


# ----------------------------------------------------------------------------- Eq. 1: torsal directions
def torsal_matrix(a, e, u, v):
    """``M = [[A, B/2], [B/2, C]]`` of Eq. 1 at ``(u, v)`` (docs/conventions.md: the printed matrix drops 1/2):
    ``A = [e_u, a_u, e]``, ``B = [e_u, a_v, e] + [e_v, a_u, e]``, ``C = [e_v, a_v, e]``."""
    p = face_parametrization(a, e)
    d = line_direction(a, e, u, v)
    A = _det3(p.e_u, p.a_u, d)
    B = _det3(p.e_u, p.a_v, d) + _det3(p.e_v, p.a_u, d)
    C = _det3(p.e_v, p.a_v, d)
    return np.stack([np.stack([A, 0.5 * B], -1), np.stack([0.5 * B, C], -1)], -2)


@dataclass(frozen=True)
class TorsalDirections:
    """Torsal directions (Eq. 1) of lines ``L(u, v)`` (last axis of ``uv``/``tangents`` = 2 directions).

    ``uv``: parameter directions ``(u_t, v_t)`` (unit); ``tangents``: unit 3D tangents
    ``x_u u_t + x_v v_t`` at ``λ = lam_ref``; ``plane_normals``: unit normals of the torsal (= focal)
    planes spanned by ``e(u, v)`` and the tangent; ``curvature``: ``ρ = 1/λ`` of the focal point that
    belongs to each direction (the regression point of its developable, ``0`` when at infinity);
    directions are ordered by decreasing ``ρ`` (so on the normal line they match ``k1 ≥ k2``,
    Prop. 4.1). ``real`` masks the directions that exist; for :data:`PARABOLIC` both slots hold the
    single direction, for :data:`DEGENERATE` (every direction torsal, umbilic-like) an arbitrary
    orthonormal pair is returned with ``real`` True.
    """

    kind: np.ndarray
    uv: np.ndarray
    tangents: np.ndarray
    plane_normals: np.ndarray
    curvature: np.ndarray
    real: np.ndarray


def torsal_directions(a, e, u, v, lam_ref=0.0, tol=1e-9) -> TorsalDirections:
    """Torsal directions and torsal (focal) planes of ``L(u, v)`` from Eq. 1, classified as
    hyperbolic / parabolic / elliptic (``kind``; same classification as the roots of Eq. 3)."""
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    lam_ref = np.asarray(lam_ref, dtype=float)
    d = line_direction(a, e, u, v)
    M = torsal_matrix(a, e, u, v)
    sigma = _norm(d) * (_norm(p.a_u) + _norm(p.a_v)) * (_norm(p.e_u) + _norm(p.e_v))
    flat = sigma <= 1e-14 * _norm(d) ** 2 * p.size
    Mn = M / np.where(flat, 1.0, sigma)[..., None, None]
    w, Q = np.linalg.eigh(Mn)  # ascending
    s = np.max(np.abs(w), axis=-1)
    lo, hi = w[..., 0], w[..., 1]
    # One classification for Eq. 1 and Eq. 3: the real/double/complex decision is the one of the
    # focal quadratic (Eq. 3) on the same line (its discriminant is proportional to −det M).
    # Where Eq. 3 has a double root, M is either of rank one (one torsal direction: parabolic) or
    # vanishes to first order with both eigenvalues comparable (umbilic line: every direction is
    # torsal, DEGENERATE).
    _, _, k3 = solve_focal_quadratic(*focal_coefficients(a, e, u, v), p.lam_scale)
    ratio = np.minimum(np.abs(lo), np.abs(hi)) / np.maximum(s, _TINY)
    umb_like = (lo * hi < 0) & (ratio > UMBILIC_FORM_RATIO)
    deg = flat | (s <= tol) | (((k3 == PARABOLIC) | (k3 == DEGENERATE)) & umb_like)
    hyper = ~deg & (k3 == HYPERBOLIC)
    para = ~deg & ((k3 == PARABOLIC) | (k3 == DEGENERATE))
    kind = np.where(deg, DEGENERATE, np.where(hyper, HYPERBOLIC, np.where(para, PARABOLIC, ELLIPTIC)))
    q0, q1 = Q[..., :, 0], Q[..., :, 1]
    sh = np.sqrt(np.maximum(hi, 0.0))[..., None]
    sl = np.sqrt(np.maximum(-lo, 0.0))[..., None]
    t_plus = sh * q0 + sl * q1
    t_minus = sh * q0 - sl * q1
    # parabolic: the null direction; degenerate: the eigenbasis (any pair)
    null = np.where((np.abs(lo) <= np.abs(hi))[..., None], q0, q1)
    t_plus = np.where(para[..., None], null, np.where(deg[..., None], q0, t_plus))
    t_minus = np.where(para[..., None], null, np.where(deg[..., None], q1, t_minus))
    uv = _unit(np.stack([t_plus, t_minus], axis=-2))
    real = np.stack([kind != ELLIPTIC] * 2, axis=-1)
    xu = p.a_u + lam_ref[..., None] * p.e_u
    xv = p.a_v + lam_ref[..., None] * p.e_v
    tang = uv[..., 0:1] * xu[..., None, :] + uv[..., 1:2] * xv[..., None, :]
    a_t = uv[..., 0:1] * p.a_u[..., None, :] + uv[..., 1:2] * p.a_v[..., None, :]
    e_t = uv[..., 0:1] * p.e_u[..., None, :] + uv[..., 1:2] * p.e_v[..., None, :]
    dd = d[..., None, :]
    # focal curvature ρ of each direction: e × (ρ a_t + e_t) = 0
    ea, ee = np.cross(dd, a_t), np.cross(dd, e_t)
    ea2 = _dot(ea, ea)
    rho = np.where(ea2 > _TINY, -_dot(ea, ee) / np.where(ea2 > _TINY, ea2, 1.0), np.inf)
    rho = np.where(np.abs(rho) * p.lam_scale[..., None] <= INFINITY_TOL, 0.0, rho)
    # order by decreasing ρ (for real, distinct directions)
    swap = (rho[..., 1] > rho[..., 0]) & (kind == HYPERBOLIC)
    order = np.where(swap[..., None], np.array([1, 0]), np.array([0, 1]))
    uv = np.take_along_axis(uv, order[..., None], axis=-2)
    tang = np.take_along_axis(tang, order[..., None], axis=-2)
    rho = np.take_along_axis(rho, order, axis=-1)
    tang_u = _unit(tang)
    # torsal plane normal e × tangent; if the tangent is ∥ e (focal point at λ_ref) use e_t instead
    pn = np.cross(dd, tang_u)
    e_t = np.take_along_axis(e_t, order[..., None], axis=-2)
    small = _norm(pn) <= 1e-9 * _norm(dd)
    pn = np.where(small[..., None], np.cross(dd, _unit(e_t)), pn)
    if deg.any():
        # degenerate: every plane through the line is torsal; return an orthogonal pair
        t1 = tang_u[..., 0, :]
        n_line = _unit(d)
        t1p = _unit(t1 - _dot(t1, n_line)[..., None] * n_line)
        t2p = np.cross(n_line, t1p)
        alt = np.stack([t1p, t2p], axis=-2)
        tang_u = np.where(deg[..., None, None], alt, tang_u)
        pn = np.where(deg[..., None, None], np.cross(dd, alt), pn)
    pn = _unit(pn)
    nanm = ~real[..., None]
    return TorsalDirections(
        kind=kind,
        uv=np.where(nanm, np.nan, uv),
        tangents=np.where(nanm, np.nan, tang_u),
        plane_normals=np.where(nanm, np.nan, pn),
        curvature=np.where(real, rho, np.nan),
        real=real,
    )


# ------------------------------------------------------------------ Prop. 3.2: the line orthogonal to P_λ
@dataclass(frozen=True)
class NormalLine:
    """The congruence line ``L(u, v)`` parallel to a given normal ``n`` (Prop. 3.2, Eq. 9).

    ``u, v``: parameters; ``foot`` = ``a(u, v)`` (on ``P_0``); ``direction`` = ``e(u, v)``;
    ``s = <e(u, v), n̂>``; ``residual`` = sine of the angle between ``e(u, v)`` and ``n``;
    ``unique`` False when the solutions form a line in the (u, v) plane (``K = 0``: parabolic face,
    the lines along it are all parallel; the one nearest the barycenter is returned); ``valid``
    False when no line is parallel to ``n`` (then ``(u, v)`` is the least-squares best).
    """

    u: np.ndarray
    v: np.ndarray
    foot: np.ndarray
    direction: np.ndarray
    s: np.ndarray
    residual: np.ndarray
    unique: np.ndarray
    valid: np.ndarray


def normal_line(a, e, n=None, tol=1e-9) -> NormalLine:
    """Solve ``e(u, v) ∥ n`` (Prop. 3.2: ``n = (1−u−v) e_1 + u e_2 + v e_3`` up to scale).

    ``n`` defaults to the face normal ``a_u × a_v`` (the normal line ``L(u_0, v_0)`` of Prop. 4.2);
    pass ``n_λ`` (:func:`plane_normal`) for ``N_λ``. Projecting onto the plane ⟂ ``n`` gives the 2×2
    system ``ē_u du + ē_v dv = −ē(1/3, 1/3)`` around the barycenter, solved by a pseudo-inverse
    (``det [ē_u, ē_v] ∝ K``), so parabolic faces give the solution nearest the barycenter.
    """
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    if n is None:
        n = np.cross(p.a_u, p.a_v)
    n = np.broadcast_to(np.asarray(n, dtype=float), np.broadcast_shapes(np.shape(n), p.a0.shape))
    nh = _unit(n)
    t1, t2 = _plane_basis(nh)
    eb = p.e0 + (p.e_u + p.e_v) / 3.0
    shape = nh.shape[:-1]
    eb = np.broadcast_to(eb, shape + (3,))
    eu = np.broadcast_to(p.e_u, shape + (3,))
    ev = np.broadcast_to(p.e_v, shape + (3,))
    E = np.stack([np.stack([_dot(t1, eu), _dot(t1, ev)], -1), np.stack([_dot(t2, eu), _dot(t2, ev)], -1)], -2)
    rhs = -np.stack([_dot(t1, eb), _dot(t2, eb)], -1)
    U, sv, Vt = np.linalg.svd(E)
    cut = tol * np.maximum(_norm(eb), _TINY)
    keep = sv > cut[..., None]
    inv = np.where(keep, 1.0 / np.where(keep, sv, 1.0), 0.0)
    y = np.einsum("...ji,...j->...i", U, rhs) * inv
    duv = np.einsum("...ji,...j->...i", Vt, y)
    u = 1.0 / 3.0 + duv[..., 0]
    v = 1.0 / 3.0 + duv[..., 1]
    a0 = np.broadcast_to(p.a0, shape + (3,))
    foot = (
        a0 + u[..., None] * np.broadcast_to(p.a_u, shape + (3,)) + v[..., None] * np.broadcast_to(p.a_v, shape + (3,))
    )
    d = np.broadcast_to(p.e0, shape + (3,)) + u[..., None] * eu + v[..., None] * ev
    dn = _norm(d)
    s = _dot(d, nh)
    res = _norm(np.cross(d, nh)) / np.maximum(dn, _TINY)
    unique = keep.all(axis=-1)
    valid = (res <= 1e-6) & (np.abs(s) > 1e-9 * np.maximum(_norm(eb), _TINY))
    return NormalLine(u=u, v=v, foot=foot, direction=d, s=s, residual=res, unique=unique, valid=valid)


# ------------------------------------------------------------------------------ Prop. 4.2 (batched)
@dataclass(frozen=True)
class FocalDistanceCheck:
    """Prop. 4.2 per face: λ of the normal line's focal points vs ``1/k_i``.

    ``expected`` (F×2): ``1/k1, 1/k2`` (``±inf`` where ``k_i = 0``); ``measured`` (F×2): the roots of
    Eq. 3 on ``L(u_0, v_0)``, matched to ``expected`` (NaN only where not real); ``distance``
    (F×2): signed distance of the focal points from the face plane, ``λ <e(u_0, v_0), n̂>``
    (Prop. 4.2 is exact in λ; the distance equals ``λ`` when ``|e(u_0, v_0)| = 1``);
    ``curvature_error`` (F): ``max_i |1/measured_i − k_i| / max|k|`` (0 for exact agreement).
    """

    expected: np.ndarray
    measured: np.ndarray
    distance: np.ndarray
    curvature_error: np.ndarray
    normal_line: NormalLine


def _inv(x):
    with np.errstate(divide="ignore"):
        return np.where(x == 0, np.inf, 1.0 / np.where(x == 0, 1.0, x))


def _match_two(expected_k, measured_lam):
    """Order measured roots so that ``1/measured`` best matches ``expected_k`` (both ``...×2``)."""
    mk = _inv(measured_lam)  # ±inf λ → 0 curvature
    mk = np.where(np.isnan(measured_lam), np.nan, np.where(np.isinf(measured_lam), 0.0, mk))
    d_same = np.abs(mk[..., 0] - expected_k[..., 0]) + np.abs(mk[..., 1] - expected_k[..., 1])
    d_swap = np.abs(mk[..., 1] - expected_k[..., 0]) + np.abs(mk[..., 0] - expected_k[..., 1])
    swap = d_swap < d_same
    lam = np.where(swap[..., None], measured_lam[..., ::-1], measured_lam)
    kk = np.where(swap[..., None], mk[..., ::-1], mk)
    return lam, kk


@mesh_first
def focal_distance_check(vertices, faces, normals, curvatures=None, version=None) -> FocalDistanceCheck:
    """Prop. 4.2 for every face: the roots λ of Eq. 3 against ``1/k_i``.

    The line is the normal line ``L(u_0, v_0)`` ⟂ face for versions 2 and 3, the barycenter line
    ``L(1/3, 1/3)`` for version 1 (its projection direction; there λ = 1/κ holds for v1-normal
    faces). ``version`` defaults to that of ``curvatures`` (2 when none are given). Faces whose line
    is undefined (no congruence line ⟂ the face) get NaN everywhere, not a number.
    """
    a = np.asarray(vertices, dtype=float)[np.asarray(faces)]
    e = np.asarray(normals, dtype=float)[np.asarray(faces)]
    if version is None:
        version = getattr(curvatures, "version", 2) if curvatures is not None else 2
    curv = curvatures if curvatures is not None else face_curvatures(vertices, faces, normals, version)
    k = np.stack([curv.k1, curv.k2], axis=-1)
    p = face_parametrization(a, e)
    nl = normal_line(a, e)
    if version == 1:
        third = np.full(a.shape[:-2], 1.0 / 3.0)
        u, v = third, third
        d = line_direction(a, e, u, v)
        nh = _unit(d)  # the projection direction of version 1 (Prop. 3.1)
        valid = _norm(d) > _TINY
    else:
        u, v, d = nl.u, nl.v, nl.direction
        nh = _unit(np.cross(p.a_u, p.a_v))
        valid = nl.valid
    fp = focal_points(a, e, u, v)
    lam, mk = _match_two(k, fp.lam)
    scale = np.maximum(np.max(np.abs(k), axis=-1), _TINY)
    err = np.max(np.abs(mk - k), axis=-1) / scale
    kz = np.abs(k) * p.lam_scale[..., None] <= INFINITY_TOL
    expected = np.where(kz, np.inf, _inv(k))
    s = _dot(d, nh)[..., None]
    with np.errstate(invalid="ignore"):
        dist = lam * s
    bad = ~np.asarray(valid, dtype=bool)
    lam = np.where(bad[..., None], np.nan, lam)
    dist = np.where(bad[..., None], np.nan, dist)
    err = np.where(bad, np.nan, err)
    return FocalDistanceCheck(expected=expected, measured=lam, distance=dist, curvature_error=err, normal_line=nl)


# ------------------------------------------------------------------- principal trihedra (Prop. 3.2, 3.3)
@dataclass(frozen=True)
class Trihedron:
    """The (principal, for a normal face) trihedron of ``P_λ`` (Prop. 3.2).

    ``plane_normals`` (3×3 rows): ``n̂_λ`` of ``P_λ`` and the two focal planes of ``N_λ``;
    ``apex`` ``c_λ = N_λ ∩ P_λ = x(u_λ, v_λ, λ)`` (Eq. 10); ``tangents``: the two edges of the
    trihedron inside ``P_λ`` (principal directions of ``P_λ``); ``orthogonality``: max |cos| between
    the three planes (0 for a principal trihedron; NaN when ``valid`` is False); ``kind``: the
    torsal kind of ``N_λ``; ``umbilic``: every plane through ``N_λ`` is torsal (pair chosen).
    """

    lam: float
    apex: np.ndarray
    uv: tuple
    line_direction: np.ndarray
    plane_normals: np.ndarray
    tangents: np.ndarray
    orthogonality: float
    kind: int
    umbilic: bool
    valid: bool


def principal_trihedron(a, e, lam, umbilic=False) -> Trihedron:
    """Trihedron of ``P_λ`` for one face: the plane ``P_λ`` and the focal planes of the line
    ``N_λ = L(u_λ, v_λ) ∥ n_λ`` (found by solving ``e(u, v) ∝ n_λ``, no adapted frame needed).

    ``umbilic`` True (an umbilic face): every plane through ``N_λ`` counts as torsal and an
    orthogonal pair is chosen, as for a line whose Eq. 1 form vanishes (:data:`DEGENERATE`)."""
    a, e = _as_face(a, e)
    if a.ndim != 2:
        raise ValueError("principal_trihedron takes one face (3×3 arrays)")
    lam = float(lam)
    n = plane_normal(a, e, lam)
    p = face_parametrization(a, e)
    nan3 = np.full(3, np.nan)
    if _norm(n) <= 1e-12 * float(_norm(np.cross(p.a_u, p.a_v))) + _TINY:
        return Trihedron(
            lam,
            nan3,
            (math.nan, math.nan),
            nan3,
            np.full((3, 3), np.nan),
            np.full((2, 3), np.nan),
            math.nan,
            DEGENERATE,
            False,
            False,
        )
    nl = normal_line(a, e, n)
    u, v = float(nl.u), float(nl.v)
    apex = congruence_point(a, e, u, v, lam)
    td = torsal_directions(a, e, u, v, lam_ref=lam)
    nh = _unit(n)
    kind = int(td.kind)
    if umbilic and kind != DEGENERATE and bool(nl.valid):
        d = _unit(nl.direction)
        t1 = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 = _unit(t1)
        t2 = np.cross(d, t1)
        pn = np.vstack([nh, np.cross(d, t1), np.cross(d, t2)])
        G = np.abs(pn @ pn.T)
        orth = float(max(G[0, 1], G[0, 2], G[1, 2]))
        return Trihedron(lam, apex, (u, v), nl.direction, pn, np.stack([t1, t2]), orth, DEGENERATE, True, True)
    ok = bool(nl.valid) and kind != ELLIPTIC
    if not ok:
        return Trihedron(
            lam,
            apex,
            (u, v),
            nl.direction,
            np.vstack([nh, np.full((2, 3), np.nan)]),
            np.full((2, 3), np.nan),
            math.nan,
            kind,
            False,
            False,
        )
    pn = np.vstack([nh, td.plane_normals])
    G = np.abs(pn @ pn.T)
    orth = float(max(G[0, 1], G[0, 2], G[1, 2]))
    return Trihedron(lam, apex, (u, v), nl.direction, pn, td.tangents, orth, kind, kind == DEGENERATE, True)


def apex(a, e, lam):
    """Apex ``c_λ = x(u_λ, v_λ, λ)`` of the trihedron of ``P_λ`` (Eq. 10), broadcast over λ.

    Returns ``(points (..., 3), valid (...))``; ``valid`` is False where ``ν_λ = 0`` (no line is
    parallel to ``n_λ``: the apex is at infinity) or ``P_λ`` degenerates.
    """
    a, e = _as_face(a, e)
    lam = np.asarray(lam, dtype=float)
    n = plane_normal(a, e, lam)
    nl = normal_line(a, e, n)
    pts = congruence_point(a, e, nl.u, nl.v, lam)
    p = face_parametrization(a, e)
    ok = nl.valid & (_norm(n) > 1e-12 * _norm(np.cross(p.a_u, p.a_v)))
    return np.where(ok[..., None], pts, np.nan), ok


@dataclass(frozen=True)
class ApexLine:
    """Straight line carrying the apices ``c_λ`` (Prop. 3.3). ``straightness``: max distance of
    the sampled apices from the line, in units of the face size (≈ 0 for a normal face)."""

    point: np.ndarray
    direction: np.ndarray
    straightness: float
    samples: np.ndarray
    lams: np.ndarray


def apex_line(a, e, lams=None) -> ApexLine | None:
    """Fit the line of the apices ``c_λ`` (Prop. 3.3) for one face; ``None`` if undetermined.

    ``lams`` default: 11 values in ``[−S, S]`` (``S`` = λ moving one face size). ``point`` is the
    apex ``c_0`` of the face plane (the foot of the normal line), ``direction`` unit with
    ``<direction, n_0> ≥ 0``.
    """
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    S = float(p.lam_scale)
    L = float(p.size)
    if lams is None:
        lams = S * np.linspace(-1.0, 1.0, 11)
    lams = np.asarray(lams, dtype=float)
    pts, ok = apex(a, e, lams)
    c0, ok0 = apex(a, e, 0.0)
    ref = c0 if bool(ok0) else reference_point(a, e, 1 / 3, 1 / 3)
    keep = ok & (_norm(pts - ref) <= 1e3 * L)
    P = pts[keep]
    if len(P) < 2:
        return None
    m = P.mean(axis=0)
    _, sv, Vt = np.linalg.svd(P - m)
    if sv[0] <= 1e-12 * L:
        return None
    d = Vt[0]
    n0 = np.cross(p.a_u, p.a_v)
    if _dot(d, n0) < 0:
        d = -d
    point = m + _dot(ref - m, d) * d if bool(ok0) else m
    rel = P - point
    dist = _norm(rel - np.outer(rel @ d, d))
    return ApexLine(point=point, direction=d, straightness=float(dist.max() / L), samples=P, lams=lams[keep])


# --------------------------------------------------------------------------- adapted frame (Eqs. 8-10)
@dataclass(frozen=True)
class AdaptedFrame:
    """The adapted coordinate system of Eq. 8 for a face.

    Origin = foot of the normal line ``a(u_0, v_0)``; axes rows ``(t1, t2, n)`` (principal directions
    and face normal, right-handed); the congruence is rescaled to ``ẽ = e / s`` with
    ``s = <e(u_0, v_0), n>`` so that ``ẽ(origin) = (0, 0, 1)``; then in adapted coordinates
    ``ẽ(x, y) = (−κ1 x − c12 y, −c21 x − κ2 y, a x + b y + 1)`` where ``c12, c21`` vanish for a
    version-2-normal face (``asymmetry`` = ``|c12 − c21| / 2``). Adapted ``λ̃ = s λ``, ``κ̃ = κ / s``.
    """

    origin: np.ndarray
    axes: np.ndarray
    kappa1: float
    kappa2: float
    a: float
    b: float
    scale: float
    asymmetry: float

    def to_local(self, x):
        return (np.asarray(x, dtype=float) - self.origin) @ self.axes.T

    def to_local_dir(self, x):
        return np.asarray(x, dtype=float) @ self.axes.T

    def to_world(self, y):
        return np.asarray(y, dtype=float) @ self.axes + self.origin

    def plane_normal(self, lam_adapted):
        """``n_λ`` of Eq. 8 (adapted coordinates)."""
        k1, k2, A, B = self.kappa1, self.kappa2, self.a, self.b
        lam = np.asarray(lam_adapted, dtype=float)
        return np.stack([A * lam * (k2 * lam - 1), B * lam * (k1 * lam - 1), (k1 * lam - 1) * (k2 * lam - 1)], -1)

    def nu(self, lam_adapted):
        """``ν_λ`` of Eq. 9."""
        k1, k2, A, B = self.kappa1, self.kappa2, self.a, self.b
        lam = np.asarray(lam_adapted, dtype=float)
        return (
            k1 * k2 * (k1 * lam - 1) * (k2 * lam - 1)
            + A * A * k2 * lam * (k2 * lam - 1)
            + B * B * k1 * lam * (k1 * lam - 1)
        )

    def conic_uv(self, lam_adapted):
        """``(u_λ, v_λ)`` of Eq. 9 (adapted plane coordinates of ``N_λ ∩ P_0``)."""
        k1, k2, A, B = self.kappa1, self.kappa2, self.a, self.b
        lam = np.asarray(lam_adapted, dtype=float)
        nu = self.nu(lam)
        return A * lam * k2 * (1 - k2 * lam) / nu, B * lam * k1 * (1 - k1 * lam) / nu

    def apex(self, lam_adapted):
        """``c_λ`` of Eq. 10 (adapted coordinates)."""
        k1, k2, A, B = self.kappa1, self.kappa2, self.a, self.b
        lam = np.asarray(lam_adapted, dtype=float)
        f = lam * (1 - k1 * lam) * (1 - k2 * lam) / self.nu(lam)
        return f[..., None] * np.array([k2 * A, k1 * B, k1 * k2])

    def footnote(self, n_local):
        """``(κ1 − κ2) n1 n2 − a n2 n3 + b n1 n3`` (footnote of Eq. 8): zero on the normals of the
        planes ``P_λ`` (the orthogonal polar cone of the Monge cone)."""
        n = np.asarray(n_local, dtype=float)
        return (
            (self.kappa1 - self.kappa2) * n[..., 0] * n[..., 1]
            - self.a * n[..., 1] * n[..., 2]
            + self.b * n[..., 0] * n[..., 2]
        )


def adapted_frame(a, e) -> AdaptedFrame | None:
    """The adapted frame of Eq. 8 for one face (``None`` if the normal line is undetermined)."""
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    nl = normal_line(a, e)
    if not bool(nl.valid):
        return None
    s = float(nl.s)
    n = _unit(np.cross(p.a_u, p.a_v))
    f1, f2 = _plane_basis(n)
    F = np.stack([f1, f2])
    Abar = np.stack([F @ p.a_u, F @ p.a_v], axis=1)  # 2×2 columns
    Etil = np.stack([p.e_u, p.e_v], axis=1) / s  # 3×2
    G = Etil @ np.linalg.inv(Abar)  # ẽ(x) = ẽ(x0) + G x̄  (x̄ in f-coords)
    Gt = np.vstack([F @ G, n @ G])  # rows: f1, f2, n components
    Lam = -Gt[:2]  # shape operator of ẽ (Λ/s)
    sym = 0.5 * (Lam + Lam.T)
    w, V = np.linalg.eigh(sym)
    k1, k2 = float(w[1]), float(w[0])
    v1 = V[:, 1]
    t1 = v1[0] * f1 + v1[1] * f2
    t2 = np.cross(n, t1)
    R2 = np.stack([F @ t1, F @ t2], axis=1)  # f-coords of t1, t2
    grad = Gt[2] @ R2
    return AdaptedFrame(
        origin=nl.foot,
        axes=np.stack([t1, t2, n]),
        kappa1=k1,
        kappa2=k2,
        a=float(grad[0]),
        b=float(grad[1]),
        scale=s,
        asymmetry=float(0.5 * abs(Lam[0, 1] - Lam[1, 0])),
    )


# ------------------------------------------------------------------------ Eq. 9: the conic N_λ ∩ P_α
def _theta_lams(S, n):
    th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n + 1)[:-1] + 0.5 * np.pi / n
    return S * np.tan(th)


def _segments(points, ok, center, radius):
    """Split a sampled curve into polylines where it is invalid or leaves the ball."""
    keep = ok & (_norm(points - center) <= radius)
    segs, cur = [], []
    for x, k in zip(points, keep, strict=True):
        if k:
            cur.append(x)
        elif cur:
            segs.append(np.array(cur))
            cur = []
    if cur:
        segs.append(np.array(cur))
    return [s for s in segs if len(s) >= 2]


def normals_conic(a, e, alpha=0.0, n_samples=400, radius=None):
    """The conic ``{N_λ ∩ P_α}`` (Eq. 9, Fig. 7a), sampled over all λ (``λ = S tan θ``).

    Returns ``(lams, points, valid)`` (points NaN where invalid) and ``segments``: polylines
    clipped to a ball of ``radius`` (default ``3 L``) around the barycenter, ready to draw.
    """
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    lams = _theta_lams(float(p.lam_scale), n_samples)
    n = plane_normal(a, e, lams)
    nl = normal_line(a, e, n)
    ok = nl.valid
    pts = congruence_point(a, e, nl.u, nl.v, np.full_like(lams, float(alpha)))
    pts = np.where(ok[:, None], pts, np.nan)
    center = congruence_point(a, e, 1 / 3, 1 / 3, float(alpha))
    radius = 3.0 * float(p.size) if radius is None else float(radius)
    segs = _segments(np.nan_to_num(pts), ok, center, radius)
    return lams, pts, ok, segs


# ----------------------------------------------------------------------- Monge cone (footnote, Fig. 6)
@dataclass(frozen=True)
class MongeCone:
    """The directing cone of the focal surface, tangent to the planes ``n_λ · x = 0`` (Fig. 6).

    With ``n_λ = A0 + λ A1 + λ² A2`` (:func:`plane_normal_coefficients`, ``λ`` scaled by ``S``) the
    plane ``n_λ · x = 0`` touches the cone along the ruling ``n_λ × n_λ'``, and the cone is
    ``(A1·x)² − 4 (A0·x)(A2·x) = 0`` (the λ-discriminant: a double root means tangency); its
    normals satisfy the footnote equation (see :meth:`AdaptedFrame.footnote`,
    :meth:`polar_equation`). ``degenerate`` when ``A0, A1, A2`` are linearly dependent (umbilic,
    sphere: the planes form a pencil or are parallel and there is no proper cone).
    """

    A: np.ndarray
    lams: np.ndarray
    rulings: np.ndarray
    plane_normals: np.ndarray
    degenerate: bool

    def equation(self, x):
        """Normalised ``((A1·x)² − 4 (A0·x)(A2·x)) / (|x|² (|A1|² + 4|A0||A2|))``."""
        x = np.asarray(x, dtype=float)
        A0, A1, A2 = self.A
        y0, y1, y2 = x @ A0, x @ A1, x @ A2
        den = _dot(x, x) * (A1 @ A1 + 4 * np.linalg.norm(A0) * np.linalg.norm(A2))
        return (y1 * y1 - 4 * y0 * y2) / np.maximum(den, _TINY)

    def polar_equation(self, n):
        """Normalised ``nᵀ B⁻ᵀ J B⁻¹ n`` (zero on the normals ``n_λ``; ``B = [A0 A1 A2]``)."""
        n = _unit(np.asarray(n, dtype=float))
        B = np.stack(list(self.A), axis=1)
        c = np.linalg.solve(B, n.T).T if n.ndim > 1 else np.linalg.solve(B, n)
        return (c[..., 1] ** 2 - c[..., 0] * c[..., 2]) / np.maximum(_dot(c, c), _TINY)

    def surface(self, apex_point, height, n_s=9):
        """Grid ``(n_rulings, n_s, 3)`` of the double cone ``apex + s r`` for ``s ∈ [−h, h]``."""
        s = np.linspace(-height, height, n_s)
        return np.asarray(apex_point, dtype=float)[None, None, :] + s[None, :, None] * self.rulings[:, None, :]


def monge_cone(a, e, n_rulings=96) -> MongeCone:
    """Sample the Monge cone (Eq. 8 footnote) of one face by its rulings ``n_λ × n_λ'``.

    ``λ = S tan θ`` with ``θ ∈ [−π/2, π/2]`` (homogeneously, so ``λ = ∞`` is included and the
    first and last rulings coincide: the sampled surface closes up).
    """
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    S = float(p.lam_scale)
    A0, A1, A2 = plane_normal_coefficients(a, e)
    A1, A2 = A1 * S, A2 * S * S
    sc = max(np.linalg.norm(A0), np.linalg.norm(A1), np.linalg.norm(A2), _TINY)
    A = np.stack([A0, A1, A2]) / sc
    th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n_rulings)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    A0, A1, A2 = A
    r = c * c * np.cross(A0, A1) + 2 * s * c * np.cross(A0, A2) + s * s * np.cross(A1, A2)
    nrm = c * c * A0 + s * c * A1 + s * s * A2
    sv = np.linalg.svd(A, compute_uv=False)
    degenerate = bool(sv[-1] <= 1e-9 * sv[0]) or bool(np.min(_norm(r)) <= 1e-12)
    with np.errstate(divide="ignore"):
        lams = np.where(np.abs(c[:, 0]) > 1e-15, S * s[:, 0] / np.where(np.abs(c[:, 0]) > 1e-15, c[:, 0], 1), np.inf)
    return MongeCone(A=A, lams=lams, rulings=_unit(r), plane_normals=_unit(nrm), degenerate=degenerate)


# ---------------------------------------------------------------- focal surface and parabolas (Fig. 2)
def _plane_polys(a, e):
    """``n(λ) = A0 + λA1 + λ²A2`` and ``d(λ) = n(λ)·(a0 + λ e0) = D0 + D1 λ + D2 λ² + D3 λ³``:
    ``P_λ = {x : n(λ)·x = d(λ)}``."""
    p = face_parametrization(a, e)
    A0, A1, A2 = plane_normal_coefficients(a, e)
    D = np.array([A0 @ p.a0, A1 @ p.a0 + A0 @ p.e0, A2 @ p.a0 + A1 @ p.e0, A2 @ p.e0])
    return (A0, A1, A2), D


def _solve3(M, r):
    """Batched 3×3 solve; rows where ``M`` is singular → NaN with ``ok`` False."""
    M = np.asarray(M, dtype=float)
    det = np.linalg.det(M)
    scale = np.prod(np.linalg.norm(M, axis=-1), axis=-1)
    ok = np.abs(det) > 1e-12 * np.maximum(scale, _TINY)
    Msafe = np.where(ok[..., None, None], M, np.eye(3))
    x = np.linalg.solve(Msafe, r[..., None])[..., 0]
    return np.where(ok[..., None], x, np.nan), ok


def regression_curve(a, e, lams):
    """Points ``r(λ)`` of the cubic regression curve of the family ``P_λ`` (Fig. 2b: ``P_λ`` touches it
    at ``T_λ = r(λ)``), from ``P_λ ∩ P_λ' ∩ P_λ''``, and unit tangents ``n_λ × n_λ'``.

    Returns ``(points (n,3), tangents (n,3), ok (n))``.
    """
    a, e = _as_face(a, e)
    (A0, A1, A2), D = _plane_polys(a, e)
    lam = np.asarray(lams, dtype=float)[..., None]
    n = A0 + lam * A1 + lam * lam * A2
    n1 = A1 + 2 * lam * A2
    n2 = np.broadcast_to(2 * A2, n.shape)
    lam0 = lam[..., 0]
    d = D[0] + D[1] * lam0 + D[2] * lam0**2 + D[3] * lam0**3
    d1 = D[1] + 2 * D[2] * lam0 + 3 * D[3] * lam0**2
    d2 = 2 * D[2] + 6 * D[3] * lam0
    M = np.stack([n, n1, n2], axis=-2)
    x, ok = _solve3(M, np.stack([d, d1, d2], axis=-1))
    return x, _unit(np.cross(n, n1)), ok


def focal_surface(a, e, lams=None, n_lam=60, n_s=13, extent=None):
    """The focal surface ``F`` of the face's congruence (Fig. 2b): the tangent surface of the cubic
    ``r(λ)``, sampled as a grid ``(n_lam, n_s, 3)`` of ``r(λ) + s t(λ)``, ``s ∈ [−h, h]`` (the two sheets
    are ``s > 0`` and ``s < 0``). Default λ range ``[−2S, 2S]``, ``h = extent`` (default ``2 L``).

    Returns ``(grid, ok)``, ``ok`` per λ.
    """
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    if lams is None:
        lams = float(p.lam_scale) * np.linspace(-2.0, 2.0, n_lam)
    h = 2.0 * float(p.size) if extent is None else float(extent)
    r, t, ok = regression_curve(a, e, lams)
    s = np.linspace(-h, h, n_s)
    grid = r[:, None, :] + s[None, :, None] * t[:, None, :]
    return grid, ok


def regression_parabola(a, e, lam, n_samples=200, radius=None):
    """The regression parabola ``r_λ ⊂ P_λ`` (Fig. 2a) of the planar developable ``{P_λ ∩ P_β}_β``:
    points ``P_λ ∩ P_β ∩ P_β'`` for ``β = λ + S tan θ`` (``β = λ`` gives ``T_λ = r(λ)``).

    Returns ``(points (n,3) NaN where invalid, ok, segments)``; segments are clipped to ``radius``
    (default ``3 L``) around the barycenter of ``P_λ``.
    """
    a, e = _as_face(a, e)
    p = face_parametrization(a, e)
    S = float(p.lam_scale)
    lam = float(lam)
    (A0, A1, A2), D = _plane_polys(a, e)
    th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n_samples + 2)[1:-1]
    beta = lam + S * np.tan(th)
    bb = beta[:, None]
    nb = A0 + bb * A1 + bb * bb * A2
    nb1 = A1 + 2 * bb * A2
    db = D[0] + D[1] * beta + D[2] * beta**2 + D[3] * beta**3
    db1 = D[1] + 2 * D[2] * beta + 3 * D[3] * beta**2
    nl = A0 + lam * A1 + lam * lam * A2
    dl = D[0] + D[1] * lam + D[2] * lam**2 + D[3] * lam**3
    M = np.stack([np.broadcast_to(nl, nb.shape), nb, nb1], axis=-2)
    x, ok = _solve3(M, np.stack([np.full_like(beta, dl), db, db1], axis=-1))
    T, _, okT = regression_curve(a, e, [lam])
    near = np.abs(beta - lam) <= 1e-6 * S
    x = np.where(near[:, None] & okT[0], T[0], x)
    ok = ok | (near & okT[0])
    center = congruence_point(a, e, 1 / 3, 1 / 3, lam)
    radius = 3.0 * float(p.size) if radius is None else float(radius)
    return x, ok, _segments(np.nan_to_num(x), ok, center, radius)


# ------------------------------------------------------------------------- Fig. 5: the orthogonal mesh
@dataclass(frozen=True)
class OrthogonalMesh:
    """``a*_i = a_i + λ_i e_i`` whose faces are (least-squares) orthogonal to the congruence line at
    their barycenters (Fig. 5). ``beta`` per face on ``a*`` (degrees), ``beta_before`` on ``a``;
    ``stats``: max / mean / median of ``beta`` (the paper reports 4.1°, 0.9°, 0.8°)."""

    vertices: np.ndarray
    lam: np.ndarray
    beta: np.ndarray
    beta_before: np.ndarray
    stats: dict = field(default_factory=dict)


def _beta_stats(b):
    return {"max": float(np.max(b)), "mean": float(np.mean(b)), "median": float(np.median(b))}


@mesh_first
def orthogonal_mesh(vertices, faces, normals, regularization=1e-3, fixed=None) -> OrthogonalMesh:
    """Solve for ``λ_i`` (Fig. 5) by sparse least squares.

    One linear equation per face edge: ``<a*_j − a*_i, d_f> = 0`` with ``d_f = unit(e_i + e_j + e_k)``,
    i.e. ``λ_j <e_j, d_f> − λ_i <e_i, d_f> = −<a_j − a_i, d_f>``, plus the small damping
    ``regularization · λ_i = 0`` (dimensionless: the edge rows have coefficients ≈ 1), and the free
    constant offset is fixed by the hard constraint ``Σ λ_i = 0`` (mean offset zero; a free constant
    would drift to a focal surface where the faces collapse and the residuals vanish trivially).
    Solved by the sparse KKT / normal equations; ``fixed`` (vertex indices) pins ``λ_i = 0`` instead
    of the mean constraint.
    """
    a = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    e = np.asarray(normals, dtype=float)
    V, F = a.shape[0], f.shape[0]
    d = _unit(e[f].sum(axis=1))
    rows, cols, vals, rhs = [], [], [], []
    for c in range(3):
        i, j = f[:, c], f[:, (c + 1) % 3]
        r = np.arange(F) + c * F
        rows += [r, r]
        cols += [j, i]
        vals += [_dot(e[j], d), -_dot(e[i], d)]
        rhs.append(-_dot(a[j] - a[i], d))
    Amat = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * F, V))
    b = np.concatenate(rhs)
    w = float(regularization)
    N = (Amat.T @ Amat + (w * w) * sp.identity(V)).tocsr()
    g = Amat.T @ b
    free = np.ones(V, dtype=bool)
    if fixed is not None and len(fixed):
        free[np.asarray(fixed)] = False
    idx = np.flatnonzero(free)
    Nf = N[idx][:, idx]
    lam = np.zeros(V)
    if fixed is not None and len(fixed):
        lam[idx] = spla.spsolve(Nf.tocsc(), g[idx])
    else:
        # KKT system with the constraint Σ λ_i = 0 (mean offset zero: the constant offset would
        # otherwise drift towards a focal surface, where the faces collapse and the residuals vanish)
        one = sp.csr_matrix(np.ones((1, len(idx))))
        K = sp.bmat([[Nf, one.T], [one, None]]).tocsc()
        sol = spla.spsolve(K, np.concatenate([g[idx], [0.0]]))
        lam[idx] = sol[:-1]
    lam = np.asarray(lam, dtype=float)
    astar = a + lam[:, None] * e
    beta = beta_angles(astar, f, e)
    beta0 = beta_angles(a, f, e)
    return OrthogonalMesh(vertices=astar, lam=lam, beta=beta, beta_before=beta0, stats=_beta_stats(beta))


# ------------------------------------------------------------------------------- one face, everything
@dataclass
class FaceGeometry:
    """Everything the face inspector shows for one face (see :func:`face_geometry`).

    Curvatures (Eq. 13, paper signs: outward normals give ``H = −1/R`` on a sphere): ``H, K, k1, k2,
    dir1, dir2``; ``beta`` (deg), ``residual`` (normality residual of ``version``),
    ``eq6_residual`` (Eq. 7* residual) and ``eq6_relative`` (it divided by
    ``|a_u||e_v| + |a_v||e_u|``). ``normal_line_uv``, ``normal_line_point`` (foot on the face
    plane), ``normal_line_direction``: the line ``L(u_0, v_0)`` ⟂ face (Prop. 3.2).
    ``focal_points``: list of ``(λ, point)`` on the *primary line* — the normal line for version 2
    and 3, the barycenter line for version 1 — with ``point`` None and ``λ = ±inf`` at infinity;
    ``focal_points_normal`` / ``focal_points_barycenter`` both lines. ``focal_distances``: Prop. 4.2,
    ``expected`` = ``[1/k1, 1/k2]``, ``measured`` = matched λ's, ``distance`` from the face plane.
    ``torsal_directions``: unit tangents of the torsal directions on the primary line (ordered like
    ``k1, k2``), ``torsal_kind`` its class. ``trihedron_exists``: the face is version-2 normal
    (Prop. 3.2); ``trihedron_orthogonality``: max |cos| between the three planes of the trihedron of
    ``P_0`` (``trihedron_orthogonality_max`` over several λ); ``apex_line``: ``(point, direction)``
    (Prop. 3.3), ``apex_line_straightness``. Flags ``umbilic``, ``parabolic``, ``e_dependent``;
    ``notes`` explain degeneracies in words.
    """

    face_index: int
    version: int
    corners: np.ndarray
    vectors: np.ndarray
    normal: np.ndarray
    size: float
    H: float
    K: float
    k1: float
    k2: float
    dir1: np.ndarray
    dir2: np.ndarray
    beta: float
    residual: float
    eq6_residual: float
    eq6_relative: float
    normal_line_uv: tuple
    normal_line_point: np.ndarray
    normal_line_direction: np.ndarray
    normal_line_valid: bool
    normal_line_unique: bool
    focal_points: list
    focal_points_normal: list
    focal_points_barycenter: list
    line_kind: str
    focal_distances: dict
    torsal_directions: list
    torsal_kind: str
    trihedron_exists: bool
    trihedron: Trihedron | None
    trihedron_orthogonality: float
    trihedron_orthogonality_max: float
    apex_line: tuple | None
    apex_line_straightness: float | None
    umbilic: bool
    parabolic: bool
    e_dependent: bool
    complex_eigen: bool
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-serialisable summary (floats, lists; ``None`` for infinity / undefined)."""

        def fp(lst):
            out = []
            for lam, pt in lst:
                out.append({"lambda": _f(lam), "at_infinity": bool(math.isinf(lam)), "point": _vec(pt)})
            return out

        fd = self.focal_distances
        tri = None
        if self.trihedron is not None:
            tri = {
                "lambda": _f(self.trihedron.lam),
                "apex": _vec(self.trihedron.apex),
                "plane_normals": [_vec(x) for x in self.trihedron.plane_normals],
                "valid": bool(self.trihedron.valid),
            }
        return {
            "face": int(self.face_index),
            "version": int(self.version),
            "corners": [_vec(x) for x in self.corners],
            "normal": _vec(self.normal),
            "H": _f(self.H),
            "K": _f(self.K),
            "k1": _f(self.k1),
            "k2": _f(self.k2),
            "dir1": _vec(self.dir1),
            "dir2": _vec(self.dir2),
            "beta": _f(self.beta),
            "residual": _f(self.residual),
            "eq6_residual": _f(self.eq6_residual),
            "eq6_relative": _f(self.eq6_relative),
            "normal_line": {
                "uv": [_f(self.normal_line_uv[0]), _f(self.normal_line_uv[1])],
                "point": _vec(self.normal_line_point),
                "direction": _vec(self.normal_line_direction),
                "valid": bool(self.normal_line_valid),
                "unique": bool(self.normal_line_unique),
            },
            "line_kind": self.line_kind,
            "focal_points": fp(self.focal_points),
            "focal_points_normal": fp(self.focal_points_normal),
            "focal_points_barycenter": fp(self.focal_points_barycenter),
            "focal_distances": {
                "line": fd.get("line", "normal"),
                "expected": [_f(x) for x in fd["expected"]],
                "measured": [_f(x) for x in fd["measured"]],
                "distance": [_f(x) for x in fd["distance"]],
                "curvature_error": _f(fd["curvature_error"]),
            },
            "torsal_directions": [_vec(t) for t in self.torsal_directions],
            "torsal_kind": self.torsal_kind,
            "trihedron_exists": bool(self.trihedron_exists),
            "trihedron": tri,
            "trihedron_orthogonality": _f(self.trihedron_orthogonality),
            "trihedron_orthogonality_max": _f(self.trihedron_orthogonality_max),
            "apex_line": None
            if self.apex_line is None
            else {"point": _vec(self.apex_line[0]), "direction": _vec(self.apex_line[1])},
            "apex_line_straightness": None if self.apex_line_straightness is None else _f(self.apex_line_straightness),
            "umbilic": bool(self.umbilic),
            "parabolic": bool(self.parabolic),
            "e_dependent": bool(self.e_dependent),
            "complex_eigen": bool(self.complex_eigen),
            "notes": list(self.notes),
        }


def _fp_list(fr: FocalRoots):
    out = []
    for q in range(2):
        if not bool(fr.real[q]):
            continue
        lam = float(fr.lam[q])
        out.append((lam, fr.points[q].copy() if bool(fr.finite[q]) else None))
    return out


@mesh_first
def face_geometry(
    vertices, faces, normals, face_index, version=2, trihedron_lams=None, normal_tol=NORMAL_TOL
) -> FaceGeometry:
    """Collect the focal geometry of face ``face_index`` (all of Sect. 2-4 for one face).

    ``vertices`` V×3, ``faces`` F×3, ``normals`` V×3 (the congruence vectors ``e_i``), ``version``
    the normality version used for the curvatures and the residual (1, 2 or 3). The principal
    trihedron "exists" when the relative Eq. 6* residual is at most ``normal_tol`` (otherwise the
    trihedron of ``P_0`` is still computed and its non-orthogonality reported). Raises
    ``IndexError`` for a bad face index, ``ValueError`` for a bad version.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    normals = np.asarray(normals, dtype=float)
    F = faces.shape[0]
    fi = int(face_index)
    if not 0 <= fi < F:
        raise IndexError(f"face index {face_index} out of range (mesh has {F} faces)")
    if version not in (1, 2, 3):
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    f1 = faces[fi : fi + 1]
    curv = face_curvatures(vertices, f1, normals, version)
    a = vertices[faces[fi]]
    e = normals[faces[fi]]
    p = face_parametrization(a, e)
    L = float(p.size)
    S = float(p.lam_scale)
    notes: list[str] = []
    n0 = _unit(np.cross(p.a_u, p.a_v))
    k1, k2 = float(curv.k1[0]), float(curv.k2[0])
    kmax = max(abs(k1), abs(k2))
    umbilic = bool(curv.umbilic(UMBILIC_TOL)[0]) and not bool(curv.complex_eigen[0])
    parabolic = bool(min(abs(k1), abs(k2)) <= PARABOLIC_TOL * kmax) or kmax * S <= INFINITY_TOL
    dete = abs(float(np.linalg.det(e)))
    e_dep = dete <= PARABOLIC_TOL * float(_norm(p.e0) * _norm(p.e_u) * _norm(p.e_v)) + _TINY
    r2 = float(face_normality_residuals(vertices, f1, normals, 2)[0])
    rel = abs(r2) / max(float(_norm(p.a_u) * _norm(p.e_v) + _norm(p.a_v) * _norm(p.e_u)), _TINY)
    if float(_norm(p.e_u) + _norm(p.e_v)) <= 1e-12 * float(_norm(p.e0)):
        rel = 0.0  # constant e: Eq. 6* holds trivially
    is_normal = rel <= normal_tol
    if bool(curv.complex_eigen[0]):
        notes.append("shape operator has complex eigenvalues (face far from normal): k1 = k2 = H")
    if umbilic and not (kmax * S <= INFINITY_TOL):
        notes.append("umbilic face (k1 ≈ k2): principal and torsal directions are not determined")
    planar = kmax * S <= INFINITY_TOL
    if planar:
        notes.append("planar face (k1 ≈ k2 ≈ 0, e.g. constant normals): both focal points are at infinity")
    elif parabolic:
        notes.append("parabolic face (a principal curvature ≈ 0): one focal point of the normal line is at infinity")
    if e_dep:
        notes.append("e_i are linearly dependent (det ≈ 0): Prop. 3.2 is not in its generic case")

    # normal line and its focal points (Prop. 3.2, 4.2)
    nl = normal_line(a, e)
    u0, v0 = float(nl.u), float(nl.v)
    if not bool(nl.valid):
        notes.append("no congruence line is orthogonal to the face (ν_0 = 0): normal line undefined")
    elif not bool(nl.unique):
        notes.append(
            "the lines orthogonal to the face form a 1-parameter family (K = 0); the one nearest the barycenter is used"
        )
    fpn = focal_points(a, e, u0, v0)
    fpb = barycenter_focal_points(a, e)
    # Prop. 4.2 on the line of the version: the normal line (v2, v3), the barycenter line (v1)
    chk = focal_distance_check(vertices, f1, normals, curv, version=version)
    cerr = float(chk.curvature_error[0])
    focal_distances = {
        "line": "barycenter" if version == 1 else "normal",
        "expected": [float(x) for x in chk.expected[0]],
        "measured": [float(x) for x in chk.measured[0]],
        "distance": [float(x) for x in chk.distance[0]],
        "curvature_error": cerr,
    }

    primary_bary = version == 1
    prim_u, prim_v = (1 / 3, 1 / 3) if primary_bary else (u0, v0)
    td = torsal_directions(a, e, prim_u, prim_v)
    torsal = [td.tangents[q].copy() for q in range(2) if bool(td.real[q])]
    if int(td.kind) == PARABOLIC:
        torsal = torsal[:1]
    fpp = fpb if primary_bary else fpn
    line_kind = KIND_NAMES[int(fpp.kind)]

    # trihedra (Prop. 3.2) and apex line (Prop. 3.3)
    # umbilic faces: every plane through the normal line is torsal, the trihedron is any orthogonal one
    tri0 = principal_trihedron(a, e, 0.0, umbilic=umbilic) if bool(nl.valid) else None
    orth0 = tri0.orthogonality if (tri0 is not None and tri0.valid) else math.nan
    if trihedron_lams is None:
        trihedron_lams = S * np.array([-0.5, -0.2, 0.0, 0.3, 0.7])
    orths = []
    for lam in trihedron_lams:
        t = principal_trihedron(a, e, float(lam))
        if t.valid:
            orths.append(t.orthogonality)
    orth_max = float(max(orths)) if orths else math.nan
    al = apex_line(a, e)
    tri_ok = bool(is_normal and tri0 is not None and tri0.valid and orth0 <= TRIHEDRON_TOL)
    if is_normal and tri0 is not None and tri0.valid and not tri_ok:
        notes.append(
            f"Eq. 6* holds (relative {rel:.3g}) but the face is nearly umbilic: its torsal directions are "
            f"ill-conditioned and the computed trihedron has max |cos| = {orth0:.3g}; no principal trihedron reported"
        )
    if not is_normal:
        why = (
            f"the trihedron of P_0 has max |cos| = {orth0:.3g} between its planes"
            if math.isfinite(orth0)
            else "the line orthogonal to P_0 has no real focal planes (elliptic)"
        )
        notes.append(f"no principal trihedron: Eq. 6* fails (residual {r2:.3g}, relative {rel:.3g}); {why}")
    return FaceGeometry(
        face_index=fi,
        version=int(version),
        corners=a.copy(),
        vectors=e.copy(),
        normal=n0,
        size=L,
        H=float(curv.H[0]),
        K=float(curv.K[0]),
        k1=k1,
        k2=k2,
        dir1=curv.dir1[0].copy(),
        dir2=curv.dir2[0].copy(),
        beta=float(curv.beta[0]),
        residual=float(curv.residual[0]),
        eq6_residual=r2,
        eq6_relative=float(rel),
        normal_line_uv=(u0, v0),
        normal_line_point=nl.foot.copy(),
        normal_line_direction=nl.direction.copy(),
        normal_line_valid=bool(nl.valid),
        normal_line_unique=bool(nl.unique),
        focal_points=_fp_list(fpp),
        focal_points_normal=_fp_list(fpn),
        focal_points_barycenter=_fp_list(fpb),
        line_kind=line_kind,
        focal_distances=focal_distances,
        torsal_directions=torsal,
        torsal_kind=KIND_NAMES[int(td.kind)],
        trihedron_exists=tri_ok,
        trihedron=tri0,
        trihedron_orthogonality=float(orth0),
        trihedron_orthogonality_max=orth_max,
        apex_line=None if al is None else (al.point, al.direction),
        apex_line_straightness=None if al is None else al.straightness,
        umbilic=umbilic,
        parabolic=bool(parabolic),
        e_dependent=bool(e_dep),
        complex_eigen=bool(curv.complex_eigen[0]),
        notes=notes,
    )
