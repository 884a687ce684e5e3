"""Curvatures of the congruence at the vertices (Remark 4.3): Steiner ratios over vertex stars.

Remark 4.3 of the paper: "another straightforward extension is to curvatures at vertices, which
however does not lead to a shape operator in such a natural manner". congviz defines them so:

* **H and K** at a vertex ``v`` are the Steiner ratios (Eq. 12/13) of the congruence over the
  vertex's star (or its ``rings``-ring neighbourhood), all faces projected onto *one* plane, the
  star's: its unit normal ``n_v`` is the direction of ``Σ_f a12 × a13``.
  ``K_v = Σ_f [n, e12, e13] / Σ_f [n, a12, a13]``,
  ``2 H_v = −Σ_f ([n, a12, e13] + [n, e12, a13]) / Σ_f [n, a12, a13]``
  (:func:`congviz.core.curvature.vertex_star_curvatures`). The sums telescope to the star's
  boundary polygon, so per-face O(h) errors cancel.
* **The vertex shape operator** ``Λ_v`` is the mean of the faces' shape operators (Prop. 4.1),
  each face projected onto the star's plane, weighted by its projected area ``[n, a12, a13] / 2``:
  ``Λ_v = Σ_f [n, a12, a13] Λ_f / Σ_f [n, a12, a13]``. ``[n, a12, a13] Λ_f`` is polynomial in the
  data (the adjugate of the face's 2×2 coordinate matrix), so ``Λ_v`` is defined wherever the star
  has projected area, and ``tr Λ_v = 2 H_v`` exactly (the mixed bracket of Eq. 13 is linear).
  Its determinant is **not** ``K_v``: K is quadratic in the congruence, a mean of operators has no
  reason to keep the mean of their determinants. This is the unnatural part the remark warns of;
  ``gauss_defect = det Λ_v − K_v`` measures it per vertex (zero for a congruence that is affine
  over the star, e.g. the exact normals of a sphere; O(h) on curved surfaces sampled by meshes).
* **Principal curvatures** ``k1 ≥ k2`` are ``H_v ± √(H_v² − K_v)`` (the Steiner values; where
  ``H_v² < K_v`` beyond rounding, ``complex_eigen`` is set and ``k1 = k2 = H_v``), the principal
  directions the eigenvectors of the symmetric part of ``Λ_v`` (``dir1`` for the larger eigenvalue).

A Steiner ratio estimates the curvature at its patch's area centroid, which on irregular meshes is
O(h) away from ``v``. With ``location="vertex"`` (the default) H and K are moved from the centroids
to the vertices by a first-order correction: the gradient of each quantity in the star's plane,
fitted by least squares to the values at the centroids of the vertex and its edge neighbours.
``location="centroid"`` returns the plain ratios.

Sign convention as for the faces (docs/conventions.md): outward normals, a sphere of radius R has
``H_v = −1/R``, ``K_v = 1/R²``. Everything is vectorised over faces and vertices (sparse sums).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from congviz.core.curvature import (
    ROUNDOFF,
    UMBILIC_DISC_TOL,
    _FaceDiffs,
    _ring_matrix,
    _star_ratios,
    _star_sums,
)
from congviz.core.mesh import TriMesh, vertex_face_matrix_of

_EPS = 1e-300
#: ``location`` choices of :func:`vertex_curvatures`.
LOCATIONS = ("vertex", "centroid")
#: Quantities of :class:`VertexQuantities` that are scalars (one value per vertex): exports, CLI, app.
VERTEX_SCALARS = ("H", "K", "k1", "k2", "gauss_defect", "asymmetry")


@dataclass(frozen=True, eq=False)
class VertexQuantities:
    """The congruence's curvatures at the vertices (all arrays have ``V`` rows; read-only).

    ``H``, ``K``, ``k1 ≥ k2`` in 1/length of the mesh as given (outward sphere: ``H = −1/R``);
    ``dir1``, ``dir2`` unit 3-vectors in the star's plane (eigenvectors of the symmetric part of
    ``shape_operator``; line fields, the sign is arbitrary); ``normal`` the unit normal ``n_v`` of
    the star's plane; ``frame`` (``V×2×3``) an orthonormal basis ``(t1, t2)`` of that plane with
    ``t1 × t2 = n_v``, in which ``shape_operator`` (``V×2×2``, Λ_v) is written; ``asymmetry``
    ``|Λ₁₂ − Λ₂₁| / 2``; ``gauss_defect`` ``det Λ_v − K_v`` (both at the patch centroid);
    ``complex_eigen`` where ``H² < K`` beyond rounding; ``centroid`` the area centroid of the patch
    the Steiner ratios refer to; ``ok`` False where the patch has no projected area (isolated
    vertices, degenerate stars: NaN there); ``rings`` the patch size (1: the star); ``location``
    ``"vertex"`` or ``"centroid"``.
    """

    H: np.ndarray
    K: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    dir1: np.ndarray
    dir2: np.ndarray
    normal: np.ndarray
    frame: np.ndarray
    shape_operator: np.ndarray
    asymmetry: np.ndarray
    gauss_defect: np.ndarray
    complex_eigen: np.ndarray
    centroid: np.ndarray
    ok: np.ndarray
    rings: int = 1
    location: str = "vertex"

    def __post_init__(self):
        for f in fields(self):
            x = getattr(self, f.name)
            if isinstance(x, np.ndarray):
                x.flags.writeable = False

    @property
    def n_vertices(self) -> int:
        return int(self.H.shape[0])

    def quantity(self, name: str) -> np.ndarray:
        """A per-vertex quantity by name (:data:`VERTEX_SCALARS`, ``dir1``, ``dir2``)."""
        if name not in VERTEX_SCALARS + ("dir1", "dir2"):
            raise KeyError(f"unknown vertex quantity {name!r} (choose {', '.join(VERTEX_SCALARS)}, dir1, dir2)")
        return getattr(self, name)

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray)}


def _tangent_frames(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``t1, t2`` (``V×3`` each) with ``t1 × t2 = n`` for unit ``n`` (``V×3``)."""
    helper = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = helper - np.einsum("ij,ij->i", helper, n)[:, None] * n
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), _EPS)
    return t1, np.cross(n, t1)


def _operator_columns(fd: _FaceDiffs) -> np.ndarray:
    """``F×18``: the outer products ``g1 ⊗ d2`` and ``g2 ⊗ d1`` per face (``= e12 ⊗ a13``, ``e13 ⊗ a12``)."""
    cols = [fd.g1[i] * fd.d2[j] for i in range(3) for j in range(3)]
    cols += [fd.g2[i] * fd.d1[j] for i in range(3) for j in range(3)]
    return np.stack(cols, axis=1)


def _star_operators(M: np.ndarray, n: np.ndarray, t1: np.ndarray, t2: np.ndarray, area2: np.ndarray):
    """``Λ_v`` in the frames ``(t1, t2)`` (``V×2×2``) from the star sums ``M`` (``V×18``) of
    :func:`_operator_columns`.

    ``[n, a12, a13] Λ_f = e12 ⊗ (n × a13) − e13 ⊗ (n × a12)`` restricted to the plane (the adjugate
    form of ``Λ_f = −E A⁻¹``), so ``Σ_f [n, a12, a13] Λ_f = P (M1 − M2) Cᵀ`` with ``C x = n × x``,
    ``P`` the projection onto the plane; ``area2 = Σ_f [n, a12, a13]``.
    """
    D = (M[:, :9] - M[:, 9:]).reshape(-1, 3, 3)  # Σ e12 ⊗ a13 − e13 ⊗ a12
    # frame entries ⟨t_r, D Cᵀ t_s⟩ = ⟨t_r, D (t_s × n)⟩ (Cᵀ x = −n × x = x × n)
    t = np.stack([t1, t2], axis=1)  # V×2×3
    w = np.cross(t, n[:, None, :])  # t_s × n: t1 × n = −t2, t2 × n = t1
    L = np.einsum("vri,vij,vsj->vrs", t, D, w)
    return L / np.where(np.abs(area2) > _EPS, area2, np.nan)[:, None, None]


def _to_vertices(values: np.ndarray, centroid: np.ndarray, points: np.ndarray, n: np.ndarray, ok: np.ndarray,
                 edges: np.ndarray) -> np.ndarray:
    """``values`` (``V×k``, known at the patch centroids) moved to ``points`` by a first-order
    Taylor step, the gradient in each vertex's plane (normal ``n``) fitted by least squares over
    the vertex's edge neighbours' centroids; vertices whose fit is degenerate keep their value."""
    V = len(values)
    t1, t2 = _tangent_frames(np.nan_to_num(n))
    i, j = np.concatenate([edges[:, 0], edges[:, 1]]), np.concatenate([edges[:, 1], edges[:, 0]])
    good = ok[i] & ok[j]
    i, j = i[good], j[good]
    d = centroid[j] - centroid[i]
    du, dv = np.einsum("ij,ij->i", d, t1[i]), np.einsum("ij,ij->i", d, t2[i])
    dq = values[j] - values[i]  # m×k
    m00 = np.bincount(i, du * du, V)
    m01 = np.bincount(i, du * dv, V)
    m11 = np.bincount(i, dv * dv, V)
    b0 = np.stack([np.bincount(i, du * dq[:, c], V) for c in range(values.shape[1])], axis=1)
    b1 = np.stack([np.bincount(i, dv * dq[:, c], V) for c in range(values.shape[1])], axis=1)
    det = m00 * m11 - m01 * m01
    well = det > 1e-6 * (m00 + m11) ** 2 + _EPS  # neighbours' centroids spread in two directions
    sdet = np.where(well, det, 1.0)
    g0 = (m11[:, None] * b0 - m01[:, None] * b1) / sdet[:, None]
    g1 = (m00[:, None] * b1 - m01[:, None] * b0) / sdet[:, None]
    off = points - centroid
    ou, ov = np.einsum("ij,ij->i", off, t1), np.einsum("ij,ij->i", off, t2)
    step = g0 * ou[:, None] + g1 * ov[:, None]
    return np.where((well & ok)[:, None], values + step, values)


def vertex_curvatures(mesh: TriMesh, normals, rings: int = 1, location: str = "vertex") -> VertexQuantities:
    """The congruence's H, K, k1, k2, principal directions and shape operator at every vertex.

    Parameters
    ----------
    mesh : TriMesh
        The mesh ``A`` (``V`` vertices, ``F`` faces).
    normals : (V, 3) float
        The congruence vectors ``e_i`` (approximate unit normals).
    rings : int
        The patch of each vertex: 1 its star, ``k`` the faces within ``k`` rings (noisy meshes).
    location : {"vertex", "centroid"}
        Where H and K refer to: moved to the vertex (first order), or the patch centroids.

    Returns
    -------
    VertexQuantities
        See the module docstring for the definitions (Eqs. 12-13, Prop. 4.1, Remark 4.3).
    """
    if location not in LOCATIONS:
        raise ValueError(f"location must be one of {', '.join(LOCATIONS)}, got {location!r}")
    rings = int(rings)
    if rings < 1:
        raise ValueError(f"rings must be >= 1, got {rings}")
    a = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    e = np.asarray(normals, dtype=np.float64)
    if e.shape != a.shape:
        raise ValueError(f"normals must be V×3 ({a.shape}), got {e.shape}")
    V = a.shape[0]
    fd = _FaceDiffs(a, faces, e)
    P = _ring_matrix(faces, V, rings, vertex_face_matrix_of(faces, V) if rings == 1 else None)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        S = _star_sums(P, fd, extra=_operator_columns(fd))
        H, K, centroid, ok = _star_ratios(S)
        n = S[:, 0:3] / np.maximum(np.linalg.norm(S[:, 0:3], axis=1, keepdims=True), _EPS)
        area2 = np.einsum("ij,ij->i", n, S[:, 0:3])  # Σ_f [n, a12, a13] (twice the projected area)
        t1, t2 = _tangent_frames(n)
        L = _star_operators(S[:, 13:], n, t1, t2, area2)
        detL = L[:, 0, 0] * L[:, 1, 1] - L[:, 0, 1] * L[:, 1, 0]
        gauss_defect = np.where(ok, detL - K, np.nan)  # both at the patch centroid
        if location == "vertex" and V:
            HK = _to_vertices(np.stack([H, K], axis=1), centroid, a, n, ok, mesh.edges)
            H, K = HK[:, 0], HK[:, 1]
    H, K = np.where(ok, H, np.nan), np.where(ok, K, np.nan)
    L = np.where(ok[:, None, None], L, np.nan)
    disc = H * H - K
    umb = np.abs(disc) <= UMBILIC_DISC_TOL * H * H
    complex_eigen = (disc < 0) & ~umb
    root = np.sqrt(np.where(umb, 0.0, np.maximum(disc, 0.0)))
    k1, k2 = H + root, H - root
    # round-off (a plane's ratios of 1e-13 / h): 0, as for the faces (curvature.ROUNDOFF)
    h = mesh.mean_edge_length if mesh.n_faces else 0.0
    tau = ROUNDOFF / h if h > 0 and np.isfinite(h) else 0.0
    flat = np.maximum(np.abs(k1), np.abs(k2)) < tau
    parabolic = np.minimum(np.abs(k1), np.abs(k2)) < tau
    H, k1, k2 = (np.where(flat, 0.0, x) for x in (H, k1, k2))
    K = np.where(flat | parabolic, 0.0, K)
    # principal directions: eigenvectors of the symmetric part of Λ_v (eigh: ascending eigenvalues)
    sym = 0.5 * (L + np.swapaxes(L, 1, 2))
    _, vec = np.linalg.eigh(np.nan_to_num(sym))
    frame = np.stack([t1, t2], axis=1)  # V×2×3
    dir1 = np.einsum("vr,vri->vi", vec[:, :, 1], frame)
    dir2 = np.einsum("vr,vri->vi", vec[:, :, 0], frame)
    bad = ~ok
    dir1[bad], dir2[bad] = np.nan, np.nan
    return VertexQuantities(
        H=H, K=K, k1=k1, k2=k2, dir1=dir1, dir2=dir2, normal=np.where(ok[:, None], n, np.nan), frame=frame,
        shape_operator=L, asymmetry=0.5 * np.abs(L[:, 0, 1] - L[:, 1, 0]), gauss_defect=gauss_defect,
        complex_eigen=complex_eigen, centroid=centroid, ok=ok, rings=rings, location=location,
    )


def rings_of_patch(patch: str) -> int:
    """The vertex patch matching a face patch name of :data:`congviz.core.curvature.PATCHES`:
    ``"ringN"`` → N rings, anything else the star."""
    return int(patch[4:]) if patch.startswith("ring") else 1


def vertex_table(q: VertexQuantities, vertices) -> dict[str, np.ndarray]:
    """Columns of the per-vertex CSV: ``vertex, x, y, z``, the scalars, ``dir1``/``dir2`` components."""
    v = np.asarray(vertices, dtype=np.float64)
    cols = {"vertex": np.arange(len(v)), "x": v[:, 0], "y": v[:, 1], "z": v[:, 2]}
    for name in VERTEX_SCALARS:
        cols[name] = np.asarray(getattr(q, name), dtype=np.float64)
    for d in ("dir1", "dir2"):
        for k, c in enumerate("xyz"):
            cols[f"{d}_{c}"] = np.asarray(getattr(q, d)[:, k], dtype=np.float64)
    return cols


__all__ = ["LOCATIONS", "VERTEX_SCALARS", "VertexQuantities", "rings_of_patch", "vertex_curvatures", "vertex_table"]
