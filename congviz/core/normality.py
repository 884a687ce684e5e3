"""Normality residuals of a discrete line congruence and their analytic sparse Jacobians.

A congruence is given by vertices ``a_i`` and vectors ``e_i`` (``b_i = a_i + e_i``). Per face
``(i, j, k)``:

- version 2 (Eq. 7*): ``r = <a_j − a_i, e_k − e_i> − <a_k − a_i, e_j − e_i>``
  ``= <a_k − a_j, e_i> + <a_i − a_k, e_j> + <a_j − a_i, e_k>`` — linear in ``e``;
- version 1 (Eq. 7): the same after projecting ``a`` and ``e`` onto the plane orthogonal to
  ``n = normalize(e_i + e_j + e_k)`` (Prop. 3.1); nonlinear in ``e``;
- version 3 (Eq. 11): one residual per *unique edge* ``(i, j)``: ``<a_j − a_i, e_j + e_i>``.

The unit-length residual is ``|e_i|² − 1`` per vertex. Jacobians are ``scipy.sparse.csr_matrix``
with respect to ``e`` flattened row-major (column ``3 i + d``) or, in :func:`vertex_jacobian`,
with respect to the vertices ``a``.
"""

from __future__ import annotations

import numpy as np

from congviz.core.mesh import edges_of
from congviz.core.scipy_sparse import sp

VERSIONS = (1, 2, 3)
_EPS = 1e-300


def _check_version(version: int) -> int:
    if version not in VERSIONS:
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    return int(version)


def unique_edges(faces: np.ndarray) -> np.ndarray:
    """``E×2`` unique undirected edges of ``faces`` (sorted pairs, lexicographic order):
    :func:`congviz.core.mesh.edges_of`, the kernel :attr:`TriMesh.edges` caches."""
    return edges_of(faces)[0]


def _opposite(c: np.ndarray) -> np.ndarray:
    """``[c_k − c_j, c_i − c_k, c_j − c_i]`` per face from ``F×3×3`` corner values."""
    return np.stack([c[:, 2] - c[:, 1], c[:, 0] - c[:, 2], c[:, 1] - c[:, 0]], axis=1)


def _opposite_edges(a: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``F×3×3``: for corner c the coefficient vector of ``e_c`` in the version-2 residual
    (of ``e_i`` it is ``a_k − a_j``, of ``e_j`` ``a_i − a_k``, of ``e_k`` ``a_j − a_i``).

    Two gathers of the rolled corners and one subtraction in place: the same numbers as
    :func:`_opposite` of ``a[faces]``, without its strided copies (3-element inner loops)."""
    faces = np.asarray(faces)
    G = np.take(a, faces[:, [2, 0, 1]], axis=0)
    G -= np.take(a, faces[:, [1, 2, 0]], axis=0)
    return G


def projection_normals(a, faces, e, version: int = 2) -> np.ndarray:
    """Unit projection direction per face: face normal (v2, v3) or normalised ``e_i+e_j+e_k`` (v1)."""
    if version == 1:
        m = e[faces].sum(axis=1)
    else:
        c = a[faces]
        m = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    return m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), _EPS)


def residuals_v2(a, faces, e) -> np.ndarray:
    """Eq. 7* per face."""
    G = _opposite_edges(a, faces)
    return np.einsum("fcd,fcd->f", G, e[faces])


def _v1_terms(G, E, coefficients=False):
    """Eq. 7 from the version-2 coefficients ``G`` and the corner normals ``E`` (both ``F×3×3``):
    the residual per face and, with ``coefficients``, ``∂r/∂e_c`` (:func:`jacobian_v1`).

    Per coordinate (1-D loops over the faces): ``m = Σ_c E_c``, ``n = m/|m|``,
    ``r = Σ_c <G_c, E_c> − Σ_c <G_c, n><E_c, n>``; ``∂r/∂e_c = G_c − <G_c, n> n − 2 (I − n nᵀ) S n / |m|``
    with ``S = sym(Σ_c G_c E_cᵀ)``.
    """
    Gp, Ep = np.ascontiguousarray(G.transpose(1, 2, 0)), np.ascontiguousarray(E.transpose(1, 2, 0))
    g = [[Gp[c, d] for d in range(3)] for c in range(3)]  # contiguous rows: one pass of the memory each
    q = [[Ep[c, d] for d in range(3)] for c in range(3)]
    m = [q[0][d] + q[1][d] + q[2][d] for d in range(3)]
    mn = np.maximum(np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]), _EPS)
    inv = 1.0 / mn
    n = [m[d] * inv for d in range(3)]

    def proj(x):  # <x, n>
        out = x[0] * n[0]
        out += x[1] * n[1]
        out += x[2] * n[2]
        return out

    gn = [proj(g[c]) for c in range(3)]
    r = np.zeros(G.shape[0])
    for c in range(3):
        for d in range(3):
            r += g[c][d] * q[c][d]
        r -= gn[c] * proj(q[c])
    if not coefficients:
        return r
    # M = Σ_c G_c E_cᵀ, Sn = sym(M) n
    M = [[g[0][i] * q[0][j] + g[1][i] * q[1][j] + g[2][i] * q[2][j] for j in range(3)] for i in range(3)]
    Sn = [0.5 * ((M[i][0] + M[0][i]) * n[0] + (M[i][1] + M[1][i]) * n[1] + (M[i][2] + M[2][i]) * n[2])
          for i in range(3)]
    sn = proj(Sn)
    w = [(Sn[d] - sn * n[d]) * (2.0 * inv) for d in range(3)]
    out = np.empty_like(Gp)
    for c in range(3):
        for d in range(3):
            o = out[c, d]
            np.subtract(g[c][d], gn[c] * n[d], out=o)
            o -= w[d]
    return r, np.ascontiguousarray(out.transpose(2, 0, 1))


def residuals_v1(a, faces, e) -> np.ndarray:
    """Eq. 7 per face (projection along the barycenter line)."""
    return _v1_terms(_opposite_edges(a, faces), np.take(np.asarray(e, dtype=np.float64), faces, axis=0))


def residuals_v3(a, edges, e) -> np.ndarray:
    """Eq. 11 per edge."""
    d = a[edges[:, 1]] - a[edges[:, 0]]
    return np.einsum("ij,ij->i", d, e[edges[:, 0]] + e[edges[:, 1]])


def normality_residuals(a, faces, e, version: int = 2, edges=None) -> np.ndarray:
    """Normality residuals of the chosen version (per face for v1/v2, per unique edge for v3)."""
    version = _check_version(version)
    a = np.asarray(a, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    if version == 1:
        return residuals_v1(a, faces, e)
    if version == 2:
        return residuals_v2(a, faces, e)
    return residuals_v3(a, unique_edges(faces) if edges is None else edges, e)


def face_normality_residuals(a, faces, e, version: int = 2) -> np.ndarray:
    """One number per face: the signed residual (v1, v2) or the RMS of its three edge residuals (v3)."""
    version = _check_version(version)
    if version != 3:
        return normality_residuals(a, faces, e, version)
    c, E = a[faces], e[faces]
    r = np.stack(
        [np.einsum("fd,fd->f", c[:, (q + 1) % 3] - c[:, q], E[:, (q + 1) % 3] + E[:, q]) for q in range(3)],
        axis=1,
    )
    return np.sqrt((r * r).mean(axis=1))


def relative_residuals(a, faces, e, version: int = 2) -> np.ndarray:
    """Scale-free normality residual per face: :func:`face_normality_residuals` of the version
    divided by ``|a_u| |e_v| + |a_v| |e_u|`` (``a_u = a_j − a_i``, ``e_u = e_j − e_i``, ...).

    For version 2 this is the relative Eq. 6* residual of the inspector
    (:func:`congviz.core.focal.face_geometry`'s ``eq6_relative``): a face counts as normal, and its
    principal trihedron (Prop. 3.2) as orthogonal, when it is at most
    :data:`congviz.core.focal.NORMAL_TOL`. The denominator bounds each term of Eq. 7*, so the ratio
    does not depend on the size of the face or on the curvature. Faces with constant ``e``
    (``|e_u| + |e_v| ≤ 1e-12 |e_i|``) are normal trivially and get 0.
    """
    version = _check_version(version)
    a = np.asarray(a, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    c, E = a[faces], e[faces]
    nu, nv = np.linalg.norm(c[:, 1] - c[:, 0], axis=1), np.linalg.norm(c[:, 2] - c[:, 0], axis=1)
    eu, ev = np.linalg.norm(E[:, 1] - E[:, 0], axis=1), np.linalg.norm(E[:, 2] - E[:, 0], axis=1)
    r = np.abs(face_normality_residuals(a, faces, e, version))
    rel = r / np.maximum(nu * ev + nv * eu, _EPS)
    return np.where(eu + ev <= 1e-12 * np.linalg.norm(E[:, 0], axis=1), 0.0, rel)


def unit_residuals(e) -> np.ndarray:
    """``|e_i|² − 1`` per vertex."""
    return np.einsum("ij,ij->i", e, e) - 1.0


def _face_jacobian(faces, coeff, n_vertices) -> sp.csr_matrix:
    """Assemble ``F × 3V`` from per-face, per-corner 3-vector coefficients ``coeff`` (F×3×3)."""
    F = faces.shape[0]
    rows = np.repeat(np.arange(F), 9)
    cols = (3 * faces[:, :, None] + np.arange(3)[None, None, :]).reshape(-1)
    return sp.csr_matrix((coeff.reshape(-1), (rows, cols)), shape=(F, 3 * n_vertices))


def jacobian_v2(a, faces, n_vertices=None) -> sp.csr_matrix:
    """``∂r/∂e`` of Eq. 7* (constant: the residual is linear in ``e``)."""
    V = a.shape[0] if n_vertices is None else n_vertices
    return _face_jacobian(faces, _opposite_edges(a, faces), V)


def jacobian_v1(a, faces, e) -> sp.csr_matrix:
    """``∂r/∂e`` of Eq. 7.

    With ``G_c`` the version-2 coefficients, ``m = Σ e_c``, ``n = m/|m|`` and
    ``S = sym(Σ_c G_c e_cᵀ)``: ``∂r/∂e_c = G_c − <G_c, n> n − 2 (I − n nᵀ) S n / |m|``.
    """
    return _face_jacobian(faces, _coefficients_v1(a, faces, e), a.shape[0])


def residual_coefficients(a, faces, e, version: int = 2, edges=None):
    """The Jacobian in compact form: ``(idx, coeff)`` with ``∂r_q/∂e_{idx[q, c]} = coeff[q, c]``.

    ``idx`` is ``F×3`` (faces; versions 1, 2) or ``E×2`` (edges; version 3), ``coeff`` the matching
    ``…×3`` vectors. Solvers build their reduced Jacobians from it without sparse products.
    """
    version = _check_version(version)
    if version == 2:
        return faces, _opposite_edges(a, faces)
    if version == 1:
        return faces, _coefficients_v1(a, faces, e)
    edges = unique_edges(faces) if edges is None else edges
    d = a[edges[:, 1]] - a[edges[:, 0]]
    return edges, np.stack([d, d], axis=1)


def _coefficients_v1(a, faces, e) -> np.ndarray:
    return _v1_terms(_opposite_edges(a, faces), np.take(np.asarray(e, dtype=np.float64), faces, axis=0),
                     coefficients=True)[1]


def jacobian_v3(a, edges, n_vertices=None) -> sp.csr_matrix:
    """``∂r/∂e`` of Eq. 11 (constant)."""
    V = a.shape[0] if n_vertices is None else n_vertices
    d = a[edges[:, 1]] - a[edges[:, 0]]
    Ecount = edges.shape[0]
    rows = np.repeat(np.arange(Ecount), 6)
    cols = np.concatenate([3 * edges[:, :1] + np.arange(3), 3 * edges[:, 1:] + np.arange(3)], axis=1).reshape(-1)
    data = np.concatenate([d, d], axis=1).reshape(-1)
    return sp.csr_matrix((data, (rows, cols)), shape=(Ecount, 3 * V))


def normality_jacobian(a, faces, e, version: int = 2, edges=None) -> sp.csr_matrix:
    """``∂r/∂e`` (rows as :func:`normality_residuals`, columns ``3 i + d``)."""
    version = _check_version(version)
    a = np.asarray(a, dtype=np.float64)
    if version == 1:
        return jacobian_v1(a, faces, np.asarray(e, dtype=np.float64))
    if version == 2:
        return jacobian_v2(a, faces)
    return jacobian_v3(a, unique_edges(faces) if edges is None else edges)


def unit_jacobian(e) -> sp.csr_matrix:
    """``∂(|e_i|² − 1)/∂e``: ``V × 3V`` with ``2 e_iᵀ`` in row i."""
    V = e.shape[0]
    rows = np.repeat(np.arange(V), 3)
    cols = np.arange(3 * V)
    return sp.csr_matrix((2.0 * e.reshape(-1), (rows, cols)), shape=(V, 3 * V))


def vertex_jacobian(a, faces, e, version: int = 2, edges=None) -> sp.csr_matrix:
    """``∂r/∂a`` of every version, columns ``3 i + d`` (the joint optimisation of
    :mod:`congviz.core.moving` uses it).

    Version 2 is symmetric in the roles of ``a`` and ``e`` up to sign: ``r(a, e) = −r(e, a)``,
    so ``∂r/∂a_c`` are the version-2 coefficients built from ``e`` with a minus sign. Version 1 is
    linear in ``a``: with ``Ē_c = (I − n nᵀ) e_c`` (``n`` the normalised ``e_i + e_j + e_k``) the
    residual is the version-2 expression in ``(a, Ē)``, so ``∂r/∂a_c = −[Ē_k − Ē_j, Ē_i − Ē_k,
    Ē_j − Ē_i]_c``. For version 3 (per unique edge), ``∂r/∂a_j = e_i + e_j = −∂r/∂a_i``.
    """
    version = _check_version(version)
    a = np.asarray(a, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if version == 1:
        E = e[faces]
        m = E.sum(axis=1)
        n = m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), _EPS)
        Ep = E - np.einsum("fcd,fd->fc", E, n)[:, :, None] * n[:, None, :]
        return _face_jacobian(faces, -_opposite(Ep), a.shape[0])
    if version == 2:
        return _face_jacobian(faces, -_opposite_edges(e, faces), a.shape[0])
    edges = unique_edges(faces) if edges is None else edges  # version 3
    s = e[edges[:, 0]] + e[edges[:, 1]]
    Ecount = edges.shape[0]
    rows = np.repeat(np.arange(Ecount), 6)
    cols = np.concatenate([3 * edges[:, :1] + np.arange(3), 3 * edges[:, 1:] + np.arange(3)], axis=1).reshape(-1)
    data = np.concatenate([-s, s], axis=1).reshape(-1)
    return sp.csr_matrix((data, (rows, cols)), shape=(Ecount, 3 * a.shape[0]))
