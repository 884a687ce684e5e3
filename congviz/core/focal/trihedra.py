"""One face's principal trihedra (Prop. 3.2), their apices and apex line (Eq. 10, Prop. 3.3) and the
adapted frame of Eq. 8. Functions take one face (``a``, ``e`` of shape ``3×3``) unless said otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from congviz.core.focal.eq5 import (
    DEGENERATE,
    ELLIPTIC,
    as_face,
    congruence_point,
    face_parametrization,
    normal_line,
    plane_normal,
    reference_point,
    torsal_directions,
)
from congviz.core.vec import TINY, cross, dot, norm, plane_basis, unit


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
    a, e = as_face(a, e)
    if a.ndim != 2:
        raise ValueError("principal_trihedron takes one face (3×3 arrays)")
    lam = float(lam)
    n = plane_normal(a, e, lam)
    p = face_parametrization(a, e)
    nan3 = np.full(3, np.nan)
    if norm(n) <= 1e-12 * float(norm(cross(p.a_u, p.a_v))) + TINY:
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
    nh = unit(n)
    kind = int(td.kind)
    if umbilic and kind != DEGENERATE and bool(nl.valid):
        d = unit(nl.direction)
        t1 = cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 = unit(t1)
        t2 = cross(d, t1)
        pn = np.vstack([nh, cross(d, t1), cross(d, t2)])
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


def apex(a, e, lam, normal=None):
    """Apex ``c_λ = x(u_λ, v_λ, λ)`` of the trihedron of ``P_λ`` (Eq. 10), broadcast over λ.

    Returns ``(points (..., 3), valid (...))``; ``valid`` is False where ``ν_λ = 0`` (no line is
    parallel to ``n_λ``: the apex is at infinity) or ``P_λ`` degenerates. ``normal``: ``(n_λ, N_λ)``
    (:func:`plane_normal`, :func:`normal_line`) when the caller has them already.
    """
    a, e = as_face(a, e)
    lam = np.asarray(lam, dtype=float)
    n, nl = normal if normal is not None else (None, None)
    if n is None:
        n = plane_normal(a, e, lam)
        nl = normal_line(a, e, n)
    pts = congruence_point(a, e, nl.u, nl.v, lam)
    p = face_parametrization(a, e)
    ok = nl.valid & (norm(n) > 1e-12 * norm(cross(p.a_u, p.a_v)))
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


def apex_line_lams(a, e, lams=None) -> np.ndarray:
    """The λ at which :func:`apex_line` samples the apices: ``lams`` (default 11 values in
    ``[−S, S]``, ``S`` = λ moving one face size), flattened, then 0 (for ``c_0``)."""
    if lams is None:
        lams = float(face_parametrization(*as_face(a, e)).lam_scale) * np.linspace(-1.0, 1.0, 11)
    return np.append(np.asarray(lams, dtype=float).ravel(), 0.0)


def apex_line(a, e, lams=None, normal=None) -> ApexLine | None:
    """Fit the line of the apices ``c_λ`` (Prop. 3.3) for one face; ``None`` if undetermined.

    ``lams`` default: 11 values in ``[−S, S]`` (``S`` = λ moving one face size). ``point`` is the
    apex ``c_0`` of the face plane (the foot of the normal line), ``direction`` unit with
    ``<direction, n_0> ≥ 0``. ``normal``: ``(n_λ, N_λ)`` at :func:`apex_line_lams` when the caller
    has them already (batched with other λ: row by row the same numbers).
    """
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    S = float(p.lam_scale)
    L = float(p.size)
    if lams is None:
        lams = S * np.linspace(-1.0, 1.0, 11)
    lams = np.asarray(lams, dtype=float)
    # the samples and c_0 in one batched call (row by row the same numbers as two calls)
    allpts, allok = apex(a, e, np.append(lams.ravel(), 0.0), normal)
    pts, ok = allpts[:-1].reshape(lams.shape + (3,)), allok[:-1].reshape(lams.shape)
    c0, ok0 = allpts[-1], allok[-1]
    ref = c0 if bool(ok0) else reference_point(a, e, 1 / 3, 1 / 3)
    keep = ok & (norm(pts - ref) <= 1e3 * L)
    P = pts[keep]
    if len(P) < 2:
        return None
    m = P.mean(axis=0)
    _, sv, Vt = np.linalg.svd(P - m)
    if sv[0] <= 1e-12 * L:
        return None
    d = Vt[0]
    n0 = cross(p.a_u, p.a_v)
    if dot(d, n0) < 0:
        d = -d
    point = m + dot(ref - m, d) * d if bool(ok0) else m
    rel = P - point
    dist = norm(rel - np.outer(rel @ d, d))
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
    a, e = as_face(a, e)
    p = face_parametrization(a, e)
    nl = normal_line(a, e)
    if not bool(nl.valid):
        return None
    s = float(nl.s)
    n = unit(cross(p.a_u, p.a_v))
    f1, f2 = plane_basis(n)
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
    t2 = cross(n, t1)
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

