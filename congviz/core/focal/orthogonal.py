"""The orthogonal mesh of Fig. 5: vertices moved along the congruence so that the faces are (in the
least-squares sense) orthogonal to the congruence lines at their barycenters."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from congviz.core.curvature import beta_angles
from congviz.core.scipy_sparse import sp
from congviz.core.signatures import mesh_first
from congviz.core.vec import dot, unit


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
    d = unit(e[f].sum(axis=1))
    rows, cols, vals, rhs = [], [], [], []
    for c in range(3):
        i, j = f[:, c], f[:, (c + 1) % 3]
        r = np.arange(F) + c * F
        rows += [r, r]
        cols += [j, i]
        vals += [dot(e[j], d), -dot(e[i], d)]
        rhs.append(-dot(a[j] - a[i], d))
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
    import scipy.sparse.linalg as spla  # here: it loads scipy.linalg, a tenth of every command's start-up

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

