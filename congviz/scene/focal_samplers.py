"""Samplers of one face's focal geometry for drawing (numpy only): the conic ``N_λ ∩ P_α`` (Eq. 9,
Fig. 7a), the Monge cone (footnote of Eq. 8, Fig. 6), the focal surface, its regression curve and the
regression parabolas (Fig. 2). They build the inspector's and the lab's objects
(:mod:`congviz.scene.focal`, :mod:`congviz.scene.lab`); the maths they sample is in
:mod:`congviz.core.focal`. Each takes one face (``a``, ``e`` of shape ``3×3``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from congviz.core.focal.eq5 import (
    as_face,
    congruence_point,
    face_parametrization,
    normal_line,
    plane_normal,
    plane_normal_coefficients,
)
from congviz.core.vec import TINY, cross, dot, norm, unit


# ------------------------------------------------------------------------ Eq. 9: the conic N_λ ∩ P_α
def _theta_lams(S, n):
    th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n + 1)[:-1] + 0.5 * np.pi / n
    return S * np.tan(th)


def segments(points, ok, center, radius):
    """Split a sampled curve into polylines where it is invalid or leaves the ball."""
    points = np.asarray(points, dtype=float)
    keep = np.asarray(ok & (norm(points - center) <= radius), dtype=bool)
    idx = np.flatnonzero(keep)
    if len(idx) == 0:
        return []
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)  # the runs of consecutive kept samples
    return [points[r] for r in runs if len(r) >= 2]


def normals_conic_lams(a, e, n_samples=400) -> np.ndarray:
    """The λ of :func:`normals_conic`'s samples (``λ = S tan θ``, θ evenly spaced, mid-cells)."""
    return _theta_lams(float(face_parametrization(*as_face(a, e)).lam_scale), n_samples)


def normals_conic(a, e, alpha=0.0, n_samples=400, radius=None, normal=None):
    """The conic ``{N_λ ∩ P_α}`` (Eq. 9, Fig. 7a), sampled over all λ (``λ = S tan θ``).

    Returns ``(lams, points, valid)`` (points NaN where invalid) and ``segments``: polylines
    clipped to a ball of ``radius`` (default ``3 L``) around the barycenter, ready to draw.
    ``normal``: ``(n_λ, N_λ)`` at :func:`normals_conic_lams` when the caller has them already.
    """
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    lams = _theta_lams(float(p.lam_scale), n_samples)
    if normal is None:
        n = plane_normal(a, e, lams)
        nl = normal_line(a, e, n)
    else:
        nl = normal[1]
    ok = nl.valid
    pts = congruence_point(a, e, nl.u, nl.v, np.full_like(lams, float(alpha)))
    pts = np.where(ok[:, None], pts, np.nan)
    center = congruence_point(a, e, 1 / 3, 1 / 3, float(alpha))
    radius = 3.0 * float(p.size) if radius is None else float(radius)
    segs = segments(np.nan_to_num(pts), ok, center, radius)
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
        den = dot(x, x) * (A1 @ A1 + 4 * np.linalg.norm(A0) * np.linalg.norm(A2))
        return (y1 * y1 - 4 * y0 * y2) / np.maximum(den, TINY)

    def polar_equation(self, n):
        """Normalised ``nᵀ B⁻ᵀ J B⁻¹ n`` (zero on the normals ``n_λ``; ``B = [A0 A1 A2]``)."""
        n = unit(np.asarray(n, dtype=float))
        B = np.stack(list(self.A), axis=1)
        c = np.linalg.solve(B, n.T).T if n.ndim > 1 else np.linalg.solve(B, n)
        return (c[..., 1] ** 2 - c[..., 0] * c[..., 2]) / np.maximum(dot(c, c), TINY)

    def surface(self, apex_point, height, n_s=9):
        """Grid ``(n_rulings, n_s, 3)`` of the double cone ``apex + s r`` for ``s ∈ [−h, h]``."""
        s = np.linspace(-height, height, n_s)
        return np.asarray(apex_point, dtype=float)[None, None, :] + s[None, :, None] * self.rulings[:, None, :]


def monge_cone(a, e, n_rulings=96) -> MongeCone:
    """Sample the Monge cone (Eq. 8 footnote) of one face by its rulings ``n_λ × n_λ'``.

    ``λ = S tan θ`` with ``θ ∈ [−π/2, π/2]`` (homogeneously, so ``λ = ∞`` is included and the
    first and last rulings coincide: the sampled surface closes up).
    """
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    S = float(p.lam_scale)
    A0, A1, A2 = plane_normal_coefficients(a, e)
    A1, A2 = A1 * S, A2 * S * S
    sc = max(np.linalg.norm(A0), np.linalg.norm(A1), np.linalg.norm(A2), TINY)
    A = np.stack([A0, A1, A2]) / sc
    th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n_rulings)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    A0, A1, A2 = A
    r = c * c * cross(A0, A1) + 2 * s * c * cross(A0, A2) + s * s * cross(A1, A2)
    nrm = c * c * A0 + s * c * A1 + s * s * A2
    sv = np.linalg.svd(A, compute_uv=False)
    degenerate = bool(sv[-1] <= 1e-9 * sv[0]) or bool(np.min(norm(r)) <= 1e-12)
    with np.errstate(divide="ignore"):
        lams = np.where(np.abs(c[:, 0]) > 1e-15, S * s[:, 0] / np.where(np.abs(c[:, 0]) > 1e-15, c[:, 0], 1), np.inf)
    return MongeCone(A=A, lams=lams, rulings=unit(r), plane_normals=unit(nrm), degenerate=degenerate)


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
    ok = np.abs(det) > 1e-12 * np.maximum(scale, TINY)
    Msafe = np.where(ok[..., None, None], M, np.eye(3))
    x = np.linalg.solve(Msafe, r[..., None])[..., 0]
    return np.where(ok[..., None], x, np.nan), ok


def regression_curve(a, e, lams):
    """Points ``r(λ)`` of the cubic regression curve of the family ``P_λ`` (Fig. 2b: ``P_λ`` touches it
    at ``T_λ = r(λ)``), from ``P_λ ∩ P_λ' ∩ P_λ''``, and unit tangents ``n_λ × n_λ'``.

    Returns ``(points (n,3), tangents (n,3), ok (n))``.
    """
    a, e = as_face(a, e)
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
    return x, unit(cross(n, n1)), ok


def focal_surface(a, e, lams=None, n_lam=60, n_s=13, extent=None):
    """The focal surface ``F`` of the face's congruence (Fig. 2b): the tangent surface of the cubic
    ``r(λ)``, sampled as a grid ``(n_lam, n_s, 3)`` of ``r(λ) + s t(λ)``, ``s ∈ [−h, h]`` (the two sheets
    are ``s > 0`` and ``s < 0``). Default λ range ``[−2S, 2S]``, ``h = extent`` (default ``2 L``).

    Returns ``(grid, ok)``, ``ok`` per λ.
    """
    a, e = as_face(a, e)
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
    a, e = as_face(a, e)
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
    return x, ok, segments(np.nan_to_num(x), ok, center, radius)

