"""Batched Eq. 5 maths of a face's piece of congruence (Sect. 2-4): planes, focal points, torsal lines.

A face with corners ``a_i, a_j, a_k`` and congruence vectors ``e_i, e_j, e_k`` carries the piece of
line congruence (Eq. 5)

    x(u, v, λ) = a(u, v) + λ e(u, v),   a(u, v) = a_i + u a_ji + v a_ki,   e(u, v) = e_i + u e_ji + v e_ki,

with ``a_ji = a_j − a_i`` (so ``a_u = a_j − a_i``, ``a_v = a_k − a_i``, ``e_u = e_j − e_i``,
``e_v = e_k − e_i``; the barycenter is ``(u, v) = (1/3, 1/3)``). Here: the planes ``P_λ``, the
torsal directions (Eq. 1), the focal points (Eq. 3), the normal line of Prop. 3.2 and the
Prop. 4.2 check. Every function broadcasts over leading ``...`` axes: ``a`` and ``e`` have shape
``(..., 3, 3)`` (rows = corners ``i, j, k``), so the same call serves one face and all faces.

Degenerate cases are explicit: focal points at infinity are ``λ = ±inf`` with ``finite`` False;
complex focal points / torsal directions (elliptic lines) are masked by ``real`` False and their
slots hold NaN *only* behind that mask. Conventions (signs, misprints): ``docs/conventions.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from congviz.core.curvature import face_curvatures
from congviz.core.signatures import mesh_first
from congviz.core.vec import TINY, cross, det3, dot, norm, plane_basis, unit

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
#: relative discriminant ``|D| <= DOUBLE_ROOT_TOL · (c1² + 4|c2 c0|)`` below which Eq. 3 (and so Eq. 1)
#: has a double root.
DOUBLE_ROOT_TOL = 1e-12


class LineKind(IntEnum):
    """The kind of a congruence line (Eq. 1 and Eq. 3 give the same classification).

    The one enum of line kinds in congviz: :mod:`congviz.core.lines` classifies its torsal faces
    with it (:func:`torsal_directions`) and names its stop reasons after :attr:`label`.
    """

    DEGENERATE = -1  #: every point (Eq. 3) / every direction (Eq. 1) is focal / torsal
    ELLIPTIC = 0  #: no real focal points / torsal directions
    PARABOLIC = 1  #: one double focal point / torsal direction
    HYPERBOLIC = 2  #: two distinct real focal points / torsal directions

    @property
    def label(self) -> str:
        return self.name.lower()


DEGENERATE, ELLIPTIC, PARABOLIC, HYPERBOLIC = (LineKind.DEGENERATE, LineKind.ELLIPTIC, LineKind.PARABOLIC,
                                              LineKind.HYPERBOLIC)
KIND_NAMES = {k: k.label for k in LineKind}
# the same values as plain ints, for numpy expressions: numpy probes an IntEnum member for its array
# protocols through Enum's slow attribute lookup on every use (~20 times per torsal_directions call)
_DEG, _ELL, _PAR, _HYP = (int(k) for k in (DEGENERATE, ELLIPTIC, PARABOLIC, HYPERBOLIC))


def quadratic_kind(D, Dscale, degenerate, double_tol=DOUBLE_ROOT_TOL):
    """:class:`LineKind` of a real quadratic from its discriminant ``D`` (the one classification rule).

    ``|D| <= double_tol · Dscale``: a double root (:data:`PARABOLIC`); ``D < 0`` otherwise: complex
    roots (:data:`ELLIPTIC`); else two real roots (:data:`HYPERBOLIC`); :data:`DEGENERATE` where
    ``degenerate`` (the quadratic vanishes identically). Used by Eq. 3 (:func:`solve_focal_quadratic`)
    and, through it, by Eq. 1 (:func:`torsal_directions`) and the torsal lines of
    :func:`congviz.core.lines.torsal_fields`.
    """
    D = np.asarray(D, dtype=float)
    double = np.abs(D) <= double_tol * np.asarray(Dscale, dtype=float)
    return np.where(degenerate, _DEG, np.where(double, _PAR, np.where(D < 0, _ELL, _HYP)))


# ---------------------------------------------------------------------------------------- helpers
def as_face(a, e):
    """``a`` and ``e`` as float arrays of shape ``(..., 3, 3)`` (rows = corners); a clear error otherwise."""
    a = np.asarray(a, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    if a.shape[-2:] != (3, 3) or e.shape[-2:] != (3, 3):
        raise ValueError(f"a and e must be (..., 3, 3), got {a.shape} and {e.shape}")
    return a, e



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
        return (norm(self.a_u) + norm(self.a_v) + norm(a_w)) / 3.0

    @property
    def e_scale(self) -> np.ndarray:
        """``|e(1/3, 1/3)|`` (≈ 1 for unit vertex vectors)."""
        return norm(self.e0 + (self.e_u + self.e_v) / 3.0)

    @property
    def lam_scale(self) -> np.ndarray:
        """``S = L / |e|``: the λ that moves a point by about one face size."""
        return self.size / np.maximum(self.e_scale, TINY)


def face_parametrization(a, e) -> FaceParametrization:
    """Eq. 5 for faces ``a`` (corner rows ``a_i, a_j, a_k``) and congruence vectors ``e``."""
    a, e = as_face(a, e)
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
    a, e = as_face(a, e)
    lam = np.asarray(lam, dtype=float)[..., None, None]
    return a + lam * e


def plane_normal(a, e, lam):
    """Unnormalised normal ``n_λ = x_u × x_v = (a_u + λ e_u) × (a_v + λ e_v)`` of ``P_λ`` (Eq. 8).

    Quadratic in λ: ``n_λ = A0 + λ A1 + λ² A2`` (see :func:`plane_normal_coefficients`).
    """
    p = face_parametrization(a, e)
    lam = np.asarray(lam, dtype=float)[..., None]
    return cross(p.a_u + lam * p.e_u, p.a_v + lam * p.e_v)


def plane_normal_coefficients(a, e):
    """``(A0, A1, A2)`` with ``n_λ = A0 + λ A1 + λ² A2``: ``A0 = a_u×a_v``,
    ``A1 = a_u×e_v + e_u×a_v``, ``A2 = e_u×e_v`` (Eq. 8 in general coordinates)."""
    p = face_parametrization(a, e)
    return (
        cross(p.a_u, p.a_v),
        cross(p.a_u, p.e_v) + cross(p.e_u, p.a_v),
        cross(p.e_u, p.e_v),
    )


def plane(a, e, lam):
    """``(point, unit normal)`` of ``P_λ``: the point is the barycenter ``x(1/3, 1/3, λ)``."""
    return congruence_point(a, e, 1.0 / 3.0, 1.0 / 3.0, lam), unit(plane_normal(a, e, lam))


def offset_vertices(vertices, normals, t):
    """Vertices ``a_i^t = a_i + t e_i`` of the offset mesh ``A^t`` (Sect. 4)."""
    return np.asarray(vertices, dtype=float) + float(t) * np.asarray(normals, dtype=float)


# ------------------------------------------------------------------------------- Eq. 3: focal points
def focal_coefficients(a, e, u, v):
    """Coefficients ``(c2, c1, c0)`` of Eq. 3 on the line ``L(u, v)``:

    ``[x_u, x_v, x_λ] = [e_u, e_v, e] λ² + ([a_u, e_v, e] + [e_u, a_v, e]) λ + [a_u, a_v, e]``.
    """
    return _focal_coefficients(face_parametrization(a, e), line_direction(a, e, u, v))


def _focal_coefficients(p: FaceParametrization, d):
    c2 = det3(p.e_u, p.e_v, d)
    c1 = det3(p.a_u, p.e_v, d) + det3(p.e_u, p.a_v, d)
    c0 = det3(p.a_u, p.a_v, d)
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


def solve_focal_quadratic(c2, c1, c0, lam_scale=1.0, double_tol=DOUBLE_ROOT_TOL):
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
    deg = m <= TINY * 1e10
    ms = np.where(deg, 1.0, m)
    c2, c1, c0 = c2 / ms, c1 / ms, c0 / ms
    D = c1 * c1 - 4.0 * c2 * c0
    Dscale = c1 * c1 + 4.0 * np.abs(c2 * c0)
    double = np.abs(D) <= double_tol * Dscale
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
    return mu * S[..., None], real, quadratic_kind(D, Dscale, deg, double_tol)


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
    a, _ = as_face(a, e)
    third = np.full(a.shape[:-2], 1.0 / 3.0)
    return focal_points(a, e, third, third)


# ----------------------------------------------------------------------------- Eq. 1: torsal directions
def torsal_matrix(a, e, u, v):
    """``M = [[A, B/2], [B/2, C]]`` of Eq. 1 at ``(u, v)`` (docs/conventions.md: the printed matrix drops 1/2):
    ``A = [e_u, a_u, e]``, ``B = [e_u, a_v, e] + [e_v, a_u, e]``, ``C = [e_v, a_v, e]``."""
    return _torsal_matrix(face_parametrization(a, e), line_direction(a, e, u, v))


def _torsal_matrix(p: FaceParametrization, d):
    A = det3(p.e_u, p.a_u, d)
    B = det3(p.e_u, p.a_v, d) + det3(p.e_v, p.a_u, d)
    C = det3(p.e_v, p.a_v, d)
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


def torsal_parameters(a, e, u, v, tol=1e-9, double_tol=DOUBLE_ROOT_TOL):
    """The roots ``(u_t, v_t)`` of Eq. 1 on ``L(u, v)`` and their :class:`LineKind`, unordered.

    Returns ``(kind (...), uv (..., 2, 2))``: the two unit parameter directions (the single one twice
    for :data:`PARABOLIC`, an eigenbasis for :data:`DEGENERATE`, meaningless for :data:`ELLIPTIC`).
    The classification is the one of the roots of Eq. 3 on the same line (:func:`quadratic_kind`
    with the relative double-root tolerance ``double_tol``); :func:`torsal_directions` adds the
    3D tangents, the torsal planes and the ordering.
    """
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    d = p.e0 + u[..., None] * p.e_u + v[..., None] * p.e_v  # e(u, v)
    kind, uv, _ = _torsal_roots(p, d, tol, double_tol)
    return kind, uv


def _torsal_roots(p: FaceParametrization, d, tol, double_tol):
    """``(kind, uv, degenerate)`` of Eq. 1 for the parametrisation ``p`` and line directions ``d``."""
    M = _torsal_matrix(p, d)
    sigma = norm(d) * (norm(p.a_u) + norm(p.a_v)) * (norm(p.e_u) + norm(p.e_v))
    flat = sigma <= 1e-14 * norm(d) ** 2 * p.size
    Mn = M / np.where(flat, 1.0, sigma)[..., None, None]
    w, Q = np.linalg.eigh(Mn)  # ascending
    s = np.max(np.abs(w), axis=-1)
    lo, hi = w[..., 0], w[..., 1]
    # One classification for Eq. 1 and Eq. 3: the real/double/complex decision is the one of the
    # focal quadratic (Eq. 3) on the same line (its discriminant is proportional to −det M).
    # Where Eq. 3 has a double root, M is either of rank one (one torsal direction: parabolic) or
    # vanishes to first order with both eigenvalues comparable (umbilic line: every direction is
    # torsal, DEGENERATE).
    _, _, k3 = solve_focal_quadratic(*_focal_coefficients(p, d), p.lam_scale, double_tol)
    ratio = np.minimum(np.abs(lo), np.abs(hi)) / np.maximum(s, TINY)
    umb_like = (lo * hi < 0) & (ratio > UMBILIC_FORM_RATIO)
    deg = flat | (s <= tol) | (((k3 == _PAR) | (k3 == _DEG)) & umb_like)
    hyper = ~deg & (k3 == _HYP)
    para = ~deg & ((k3 == _PAR) | (k3 == _DEG))
    kind = np.where(deg, _DEG, np.where(hyper, _HYP, np.where(para, _PAR, _ELL)))
    q0, q1 = Q[..., :, 0], Q[..., :, 1]
    sh = np.sqrt(np.maximum(hi, 0.0))[..., None]
    sl = np.sqrt(np.maximum(-lo, 0.0))[..., None]
    t_plus = sh * q0 + sl * q1
    t_minus = sh * q0 - sl * q1
    # parabolic: the null direction; degenerate: the eigenbasis (any pair)
    null = np.where((np.abs(lo) <= np.abs(hi))[..., None], q0, q1)
    t_plus = np.where(para[..., None], null, np.where(deg[..., None], q0, t_plus))
    t_minus = np.where(para[..., None], null, np.where(deg[..., None], q1, t_minus))
    return kind, unit(np.stack([t_plus, t_minus], axis=-2)), deg


def torsal_directions(a, e, u, v, lam_ref=0.0, tol=1e-9, double_tol=DOUBLE_ROOT_TOL) -> TorsalDirections:
    """Torsal directions and torsal (focal) planes of ``L(u, v)`` from Eq. 1, classified as
    hyperbolic / parabolic / elliptic (``kind``; the classification of the roots of Eq. 3,
    :func:`quadratic_kind`, with the relative double-root tolerance ``double_tol``)."""
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    lam_ref = np.asarray(lam_ref, dtype=float)
    d = p.e0 + u[..., None] * p.e_u + v[..., None] * p.e_v  # e(u, v)
    kind, uv, deg = _torsal_roots(p, d, tol, double_tol)
    real = np.stack([kind != _ELL] * 2, axis=-1)
    xu = p.a_u + lam_ref[..., None] * p.e_u
    xv = p.a_v + lam_ref[..., None] * p.e_v
    tang = uv[..., 0:1] * xu[..., None, :] + uv[..., 1:2] * xv[..., None, :]
    a_t = uv[..., 0:1] * p.a_u[..., None, :] + uv[..., 1:2] * p.a_v[..., None, :]
    e_t = uv[..., 0:1] * p.e_u[..., None, :] + uv[..., 1:2] * p.e_v[..., None, :]
    dd = d[..., None, :]
    # focal curvature ρ of each direction: e × (ρ a_t + e_t) = 0
    ea, ee = cross(dd, a_t), cross(dd, e_t)
    ea2 = dot(ea, ea)
    rho = np.where(ea2 > TINY, -dot(ea, ee) / np.where(ea2 > TINY, ea2, 1.0), np.inf)
    rho = np.where(np.abs(rho) * p.lam_scale[..., None] <= INFINITY_TOL, 0.0, rho)
    # order by decreasing ρ (for real, distinct directions)
    swap = (rho[..., 1] > rho[..., 0]) & (kind == _HYP)
    order = np.where(swap[..., None], np.array([1, 0]), np.array([0, 1]))
    uv = np.take_along_axis(uv, order[..., None], axis=-2)
    tang = np.take_along_axis(tang, order[..., None], axis=-2)
    rho = np.take_along_axis(rho, order, axis=-1)
    tang_u = unit(tang)
    # torsal plane normal e × tangent; if the tangent is ∥ e (focal point at λ_ref) use e_t instead
    pn = cross(dd, tang_u)
    e_t = np.take_along_axis(e_t, order[..., None], axis=-2)
    small = norm(pn) <= 1e-9 * norm(dd)
    pn = np.where(small[..., None], cross(dd, unit(e_t)), pn)
    if deg.any():
        # degenerate: every plane through the line is torsal; return an orthogonal pair
        t1 = tang_u[..., 0, :]
        n_line = unit(d)
        t1p = unit(t1 - dot(t1, n_line)[..., None] * n_line)
        t2p = cross(n_line, t1p)
        alt = np.stack([t1p, t2p], axis=-2)
        tang_u = np.where(deg[..., None, None], alt, tang_u)
        pn = np.where(deg[..., None, None], cross(dd, alt), pn)
    pn = unit(pn)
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
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    if n is None:
        n = cross(p.a_u, p.a_v)
    n = np.broadcast_to(np.asarray(n, dtype=float), np.broadcast_shapes(np.shape(n), p.a0.shape))
    nh = unit(n)
    t1, t2 = plane_basis(nh)
    eb = p.e0 + (p.e_u + p.e_v) / 3.0
    shape = nh.shape[:-1]
    eb = np.broadcast_to(eb, shape + (3,))
    eu = np.broadcast_to(p.e_u, shape + (3,))
    ev = np.broadcast_to(p.e_v, shape + (3,))
    E = np.stack([np.stack([dot(t1, eu), dot(t1, ev)], -1), np.stack([dot(t2, eu), dot(t2, ev)], -1)], -2)
    rhs = -np.stack([dot(t1, eb), dot(t2, eb)], -1)
    U, sv, Vt = np.linalg.svd(E)
    cut = tol * np.maximum(norm(eb), TINY)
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
    dn = norm(d)
    s = dot(d, nh)
    res = norm(cross(d, nh)) / np.maximum(dn, TINY)
    unique = keep.all(axis=-1)
    valid = (res <= 1e-6) & (np.abs(s) > 1e-9 * np.maximum(norm(eb), TINY))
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
        nh = unit(d)  # the projection direction of version 1 (Prop. 3.1)
        valid = norm(d) > TINY
    else:
        u, v, d = nl.u, nl.v, nl.direction
        nh = unit(cross(p.a_u, p.a_v))
        valid = nl.valid
    fp = focal_points(a, e, u, v)
    lam, mk = _match_two(k, fp.lam)
    scale = np.maximum(np.max(np.abs(k), axis=-1), TINY)
    err = np.max(np.abs(mk - k), axis=-1) / scale
    kz = np.abs(k) * p.lam_scale[..., None] <= INFINITY_TOL
    expected = np.where(kz, np.inf, _inv(k))
    s = dot(d, nh)[..., None]
    with np.errstate(invalid="ignore"):
        dist = lam * s
    bad = ~np.asarray(valid, dtype=bool)
    lam = np.where(bad[..., None], np.nan, lam)
    dist = np.where(bad[..., None], np.nan, dist)
    err = np.where(bad, np.nan, err)
    return FocalDistanceCheck(expected=expected, measured=lam, distance=dist, curvature_error=err, normal_line=nl)

