"""Face curvatures and the face shape operator of a discrete congruence (Sect. 4, Eq. 13).

Sign convention (docs/conventions.md, Steiner formula Eq. 12): normals point from ``A^0`` to ``A^t``
(``t > 0``); with **outward** normals a sphere of radius R has ``H = -1/R`` and ``K = 1/R²``.

Everything is vectorised over faces. Works in whatever length unit the vertices are given in:
Eq. 13 is scale covariant (``H ~ 1/s``, ``K ~ 1/s²``) as long as the ``e_i`` are unit-ish.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from congviz.core.mesh import vertex_face_matrix_of
from congviz.core.normality import face_normality_residuals
from congviz.core.signatures import mesh_first

_EPS = 1e-300


#: relative tolerance of the discriminant ``H² − K``: within ``±tol · H²`` the face is umbilic
#: (exact sphere normals give ``K − H²`` of order 1e-16 · H²), beyond ``−tol · H²`` complex.
UMBILIC_DISC_TOL = 1e-10

@dataclass(frozen=True)
class FaceCurvatures:
    """Per-face curvature quantities (all arrays have ``F`` rows).

    ``H``, ``K``, ``k1 >= k2`` in 1/length of the mesh as given; ``dir1``, ``dir2`` unit 3-vectors
    (eigenvectors of the shape operator for ``k1``, ``k2``) in the projection plane, which is the
    face plane for version 2; ``frame`` the orthonormal basis ``(t1, t2)`` of that plane
    (``t1 × t2 = normal``) in which ``shape_operator`` (``F×2×2``, Λ with
    ``Λ(ā_i − ā_j) = −(ē_i − ē_j)``) is written; ``normal`` the projection direction ``n``;
    ``asymmetry`` = |Λ₁₂ − Λ₂₁| / 2 (zero exactly when the face satisfies Eq. 6* in version 2);
    ``complex_eigen`` marks faces where H² < K beyond rounding (the non-normal part makes the
    eigenvalues complex; there k1 = k2 = H); faces with ``|H² − K| ≤ UMBILIC_DISC_TOL · H²`` are
    umbilic (k1 = k2 = H exactly), not complex; ``beta`` the angle in degrees between ``e_i + e_j + e_k`` and the face
    normal; ``residual`` the face's normality residual of the chosen version.
    """

    H: np.ndarray
    K: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    dir1: np.ndarray
    dir2: np.ndarray
    shape_operator: np.ndarray
    frame: np.ndarray
    normal: np.ndarray
    asymmetry: np.ndarray
    complex_eigen: np.ndarray
    beta: np.ndarray
    residual: np.ndarray
    version: int

    @property
    def n_faces(self) -> int:
        return int(self.H.shape[0])

    def umbilic(self, tol: float = 1e-3) -> np.ndarray:
        """Faces with ``k1 − k2 <= tol · max(|k1|, |k2|)`` (principal directions undefined)."""
        scale = np.maximum(np.abs(self.k1), np.abs(self.k2))
        return (self.k1 - self.k2) <= tol * scale + _EPS

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "version"}


@mesh_first
def beta_angles(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Angle β (degrees) between the congruence line at the barycenter and the face normal (Fig. 5, 8)."""
    c = vertices[faces]
    fn = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    m = normals[faces].sum(axis=1)
    cosb = np.einsum("ij,ij->i", fn, m) / np.maximum(
        np.linalg.norm(fn, axis=1) * np.linalg.norm(m, axis=1), _EPS
    )
    return np.degrees(np.arccos(np.clip(cosb, -1.0, 1.0)))


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.maximum(n, _EPS)


@mesh_first
def face_curvatures(vertices, faces, normals, version: int = 2) -> FaceCurvatures:
    """H, K, principal curvatures/directions and shape operator of every face (Eq. 13, Prop. 4.1).

    ``K = [n, e12, e13] / [n, a12, a13]``, ``2H = −([n, a12, e13] + [n, e12, a13]) / [n, a12, a13]``
    (docs/conventions.md: the second bracket needs ``n``), with ``n`` the projection direction of the chosen
    version (1 or 2; version 3 uses the version-2 projection).
    """
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    e = np.asarray(normals, dtype=np.float64)
    proj_version = 1 if version == 1 else 2
    ca, ce = a[faces], e[faces]
    # projection normals, frames and beta angles on one gather
    d1 = ca[:, 1] - ca[:, 0]
    fn = np.cross(d1, ca[:, 2] - ca[:, 0])
    fn_len = np.linalg.norm(fn, axis=1)
    msum = ce.sum(axis=1)
    m_len = np.linalg.norm(msum, axis=1)
    if proj_version == 2:
        n = fn / np.maximum(fn_len, _EPS)[:, None]
    else:
        n = msum / np.maximum(m_len, _EPS)[:, None]
    t1 = _unit(d1 - np.einsum("ij,ij->i", d1, n)[:, None] * n)
    frame = np.stack([t1, np.cross(n, t1)], axis=1)
    cosb = np.einsum("ij,ij->i", fn, msum) / np.maximum(fn_len * m_len, _EPS)
    beta = np.degrees(np.arccos(np.clip(cosb, -1.0, 1.0)))
    a12, a13 = ca[:, 0] - ca[:, 1], ca[:, 0] - ca[:, 2]
    e12, e13 = ce[:, 0] - ce[:, 1], ce[:, 0] - ce[:, 2]
    # 2D coordinates in the frame: columns are the difference vectors.
    T = frame  # F×2×3
    A = np.stack([np.einsum("fkj,fj->fk", T, a12), np.einsum("fkj,fj->fk", T, a13)], axis=2)
    E = np.stack([np.einsum("fkj,fj->fk", T, e12), np.einsum("fkj,fj->fk", T, e13)], axis=2)
    detA = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    safe = np.where(np.abs(detA) > _EPS, detA, np.nan)
    # Λ = −E A⁻¹ (2×2 inverse written out).
    Ainv = np.empty_like(A)
    Ainv[:, 0, 0] = A[:, 1, 1]
    Ainv[:, 1, 1] = A[:, 0, 0]
    Ainv[:, 0, 1] = -A[:, 0, 1]
    Ainv[:, 1, 0] = -A[:, 1, 0]
    Ainv /= safe[:, None, None]
    L = -np.einsum("fij,fjk->fik", E, Ainv)
    detE = E[:, 0, 0] * E[:, 1, 1] - E[:, 0, 1] * E[:, 1, 0]
    K = detE / safe
    mixed = (A[:, 0, 0] * E[:, 1, 1] - A[:, 1, 0] * E[:, 0, 1]) + (
        E[:, 0, 0] * A[:, 1, 1] - E[:, 1, 0] * A[:, 0, 1]
    )
    H = -0.5 * mixed / safe
    disc = H * H - K
    # |H² − K| within rounding of H² is an umbilic (k1 = k2 = H), not a complex pair
    umb = np.abs(disc) <= UMBILIC_DISC_TOL * (H * H)
    complex_eigen = (disc < 0) & ~umb
    root = np.sqrt(np.where(umb, 0.0, np.maximum(disc, 0.0)))
    k1, k2 = H + root, H - root
    dir1 = _eigvec3(L, k1, T)
    dir2 = _eigvec3(L, k2, T)
    # Where the two eigenvectors coincide numerically (umbilic / complex), use the orthogonal one.
    degenerate = np.abs(np.einsum("ij,ij->i", dir1, dir2)) > 1.0 - 1e-9
    dir2 = np.where(degenerate[:, None], np.cross(n, dir1), dir2)
    asym = 0.5 * np.abs(L[:, 0, 1] - L[:, 1, 0])
    return FaceCurvatures(
        H=H,
        K=K,
        k1=k1,
        k2=k2,
        dir1=dir1,
        dir2=dir2,
        shape_operator=L,
        frame=frame,
        normal=n,
        asymmetry=asym,
        complex_eigen=complex_eigen,
        beta=beta,
        residual=face_normality_residuals(a, faces, e, version),
        version=int(version),
    )


def _eigvec3(L: np.ndarray, k: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Unit eigenvector (as a 3-vector ``v1 t1 + v2 t2``) of each 2×2 ``L`` for eigenvalue ``k``."""
    p, q, r, s = L[:, 0, 0], L[:, 0, 1], L[:, 1, 0], L[:, 1, 1]
    v_a = np.stack([q, k - p], axis=1)
    v_b = np.stack([k - s, r], axis=1)
    na, nb = np.linalg.norm(v_a, axis=1), np.linalg.norm(v_b, axis=1)
    v = np.where((na >= nb)[:, None], v_a, v_b)
    nv = np.maximum(na, nb)
    tiny = ~(nv > 1e-12 * (np.abs(p) + np.abs(q) + np.abs(r) + np.abs(s) + _EPS))
    v = np.where(tiny[:, None], np.array([1.0, 0.0]), v)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return np.einsum("fk,fkj->fj", v, T)


#: Patches for :func:`patch_curvatures`: the face alone (Eq. 13 as in the paper), the face and its
#: (up to) three edge neighbours, all faces sharing a vertex with it, or the Steiner ratios of its
#: three vertex stars ("vertex") or of their 2-4-ring neighbourhoods ("ringN", for noisy meshes)
#: interpolated to the face (:func:`vertex_star_curvatures`).
PATCHES = ("face", "edges", "star", "vertex", "ring2", "ring3", "ring4")


def face_patch_matrix(faces: np.ndarray, n_vertices: int, patch: str):
    """Sparse ``F×F`` 0/1 matrix: row ``f`` marks the faces of ``f``'s patch (``f`` included)."""
    import scipy.sparse as sp

    faces = np.asarray(faces, dtype=np.int64)
    F = faces.shape[0]
    if patch == "face":
        return sp.identity(F, format="csr")
    if patch not in ("edges", "star"):
        raise ValueError(f"face_patch_matrix: patch must be face, edges or star, got {patch!r}")
    VF = vertex_face_matrix_of(faces, n_vertices)
    M = (VF.T @ VF).tocsr()  # number of shared vertices
    M.data = (M.data >= (2 if patch == "edges" else 1)).astype(np.float64)
    M.eliminate_zeros()
    return M


def _barycentric(P: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (``F×3``) of the points ``q`` w.r.t. the triangles ``P`` (``F×3×3``),
    in each triangle's plane (least squares); NaN where the triangle is degenerate."""
    d1, d2, dq = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0], q - P[:, 0]
    a, b, c = (np.einsum("ij,ij->i", x, y) for x, y in ((d1, d1), (d1, d2), (d2, d2)))
    p1, p2 = np.einsum("ij,ij->i", d1, dq), np.einsum("ij,ij->i", d2, dq)
    det = a * c - b * b
    det = np.where(det > 1e-12 * (a * c + _EPS), det, np.nan)
    l1, l2 = (c * p1 - b * p2) / det, (a * p2 - b * p1) / det
    return np.stack([1.0 - l1 - l2, l1, l2], axis=1)


def vertex_star_curvatures(vertices, faces, normals, rings: int = 1
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(H_v, K_v, centroid_v, ok_v)``: the congruence's curvatures over every vertex's patch (Eq. 12/13).

    The patch of ``v`` is its star (``rings=1``) or the faces within ``rings`` rings. The Steiner
    formula over the patch with *one* projection direction ``n`` (the unit area vector of the
    patch, ``Σ_f a12 × a13``): ``K_v = Σ_f [n, e12, e13] / Σ_f [n, a12, a13]`` and
    ``2 H_v = −Σ_f ([n, a12, e13] + [n, e12, a13]) / Σ_f [n, a12, a13]`` over its faces ``f``. With
    one plane the sums telescope to the patch's boundary: ``K_v`` is the area of the boundary's
    normal polygon over the area of the boundary polygon (both projected), so the per-face O(h)
    errors of Eq. 13 (and, over more rings, the noise of interior vertices) cancel. The ratio
    estimates the curvature at the patch's area centroid (returned), not at ``v`` (on irregular
    meshes the two differ by O(h)). ``ok_v`` is False where the patch has no area.
    """
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    e = np.asarray(normals, dtype=np.float64)
    ca, ce = a[faces], e[faces]
    a12, a13 = ca[:, 0] - ca[:, 1], ca[:, 0] - ca[:, 2]
    e12, e13 = ce[:, 0] - ce[:, 1], ce[:, 0] - ce[:, 2]
    crosses = (np.cross(a12, a13), np.cross(e12, e13), np.cross(a12, e13) + np.cross(e12, a13))
    V = a.shape[0]
    P = vertex_face_matrix_of(faces, V).astype(np.float32)  # 0/1: float32 halves the k-ring matrices
    if rings > 1:
        VV = (P @ P.T).tocsr()
        for _ in range(rings - 1):
            P = (VV @ P).tocsr()
            P.data[:] = 1.0
    P = P.tocsr()
    face_area = 0.5 * np.linalg.norm(crosses[0], axis=1)
    # every bracket [n, x, y] = n · (x × y) with one n per patch: the patch sums are P @ (x × y)
    S_a, S_g, S_m = (np.asarray(P @ x) for x in crosses)
    n = _unit(S_a)
    area, gauss, mixed = (np.einsum("ij,ij->i", n, x) for x in (S_a, S_g, S_m))
    ok = (area > 1e-300) & np.isfinite(gauss) & np.isfinite(mixed)  # no area, or non-finite normals
    safe = np.where(ok, area, np.nan)
    centroid = np.asarray(P @ (face_area[:, None] * ca.mean(axis=1))) / np.maximum(P @ face_area, _EPS)[:, None]
    return -0.5 * mixed / safe, gauss / safe, centroid, ok


def _vertex_patch_weights(a: np.ndarray, faces: np.ndarray, centroid: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``F×3`` weights of the three vertex-star values at the face's barycenter: linear interpolation
    between the stars' centroids (coordinates clipped to [−0.5, 1.5] so that a thin triangle of
    centroids cannot extrapolate far), the plain mean where that is degenerate."""
    lam = _barycentric(centroid[faces], a[faces].mean(axis=1))
    lam = np.clip(lam, -0.5, 1.5)
    lam = lam / lam.sum(axis=1, keepdims=True)
    bad = ~np.all(np.isfinite(lam), axis=1)
    lam[bad] = 1.0 / 3.0
    lam = np.where(ok[faces], lam, 0.0)
    s = lam.sum(axis=1, keepdims=True)
    return np.where(np.abs(s) > 1e-12, lam / np.where(np.abs(s) > 1e-12, s, 1.0), np.nan)


@mesh_first
def patch_curvatures(vertices, faces, curv: FaceCurvatures, patch: str = "edges", normals=None) -> FaceCurvatures:
    """Face curvatures of the congruence over a small patch around each face (Steiner formula).

    By the Steiner formula (Eq. 12) the parallel-surface area of a union of faces is the sum of
    the faces' ones, so for ``patch="edges"`` (the face and its edge neighbours) and ``"star"``
    (every face sharing a vertex with it) the patch's mean and Gauss curvature are the
    **area-weighted means** of the faces' Eq. 13 values: ``H_P = Σ_f |f| H_f / Σ_f |f|``, likewise
    ``K_P``. ``patch="vertex"`` (needs the congruence ``normals``) takes the Steiner ratios of the
    three vertex stars in one projection plane each (:func:`vertex_star_curvatures`; ``"ring2"`` -
    ``"ring4"``: of their 2-4-ring neighbourhoods, which average out vertex noise) and
    interpolates them linearly from the stars' centroids to the face's barycenter: one plane per
    star makes the sums telescope to the star's boundary, which cancels the per-face O(h) errors
    on irregular triangles that the area-weighted means keep (docs/accuracy.md).
    ``k1, k2 = H ± √(H² − K)``; the principal directions are those of the patch mean of the faces'
    shape operators (as 3×3 tensors ``Tᵀ Λ T``, area-weighted, for "vertex" over each star and
    interpolated alike) projected back into the face's frame (``shape_operator`` is that mean).
    Per-face data (``beta``, ``residual``, ``asymmetry``, ``frame``, ``normal``) are kept.
    ``patch="face"`` returns ``curv`` unchanged.
    """
    if patch == "face":
        return curv
    if patch not in PATCHES:
        raise ValueError(f"unknown patch {patch!r}; choose one of {', '.join(PATCHES)}")
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    c = a[faces]
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    ok = np.isfinite(curv.H) & np.isfinite(curv.K) & np.all(np.isfinite(curv.shape_operator), axis=(1, 2))
    w = np.where(ok, area, 0.0)
    T = curv.frame
    S3 = np.einsum("fai,fab,fbj->fij", T, np.where(ok[:, None, None], curv.shape_operator, 0.0), T).reshape(-1, 9)
    if patch == "vertex" or patch.startswith("ring"):
        if normals is None:
            raise ValueError(f"patch {patch!r} needs the congruence normals")
        rings = 1 if patch == "vertex" else int(patch[4:])
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # overflow / no area: NaN
            Hv, Kv, centroid, vok = vertex_star_curvatures(a, faces, normals, rings)
            lam = _vertex_patch_weights(a, faces, centroid, vok)
            VF = vertex_face_matrix_of(faces, a.shape[0])
            wsum = VF @ w
            Sv = (VF @ (w[:, None] * S3)) / np.where(wsum > 0, wsum, np.nan)[:, None]

        import scipy.sparse as sp

        W = sp.csr_matrix((np.nan_to_num(lam).reshape(-1), faces.reshape(-1), np.arange(0, 3 * len(faces) + 1, 3)),
                          shape=(len(faces), a.shape[0]))  # face ← its three vertices

        no_star = ~np.all(np.isfinite(lam), axis=1)  # none of the three vertices has a patch: NaN, not 0

        def interp(x):
            y = W @ np.nan_to_num(x)
            y[no_star] = np.nan
            return y

        H, K = interp(Hv), interp(Kv)
        S3 = interp(Sv)
    else:
        M = face_patch_matrix(faces, a.shape[0], patch)
        wsum = M @ w
        safe = np.where(wsum > 0, wsum, np.nan)

        def mean(x):
            return (M @ (w * np.where(ok, x, 0.0))) / safe

        H, K = mean(curv.H), mean(curv.K)
        S3 = (M @ (w[:, None] * S3)) / safe[:, None]
    L = np.einsum("fai,fij,fbj->fab", T, S3.reshape(-1, 3, 3), T)
    disc = H * H - K
    root = np.sqrt(np.maximum(disc, 0.0))
    k1, k2 = H + root, H - root
    hl = 0.5 * (L[:, 0, 0] + L[:, 1, 1])
    kl = L[:, 0, 0] * L[:, 1, 1] - L[:, 0, 1] * L[:, 1, 0]
    rl = np.sqrt(np.maximum(hl * hl - kl, 0.0))
    dir1 = _eigvec3(np.nan_to_num(L), np.nan_to_num(hl + rl), T)
    dir2 = np.cross(curv.normal, dir1)
    return FaceCurvatures(
        H=H, K=K, k1=k1, k2=k2, dir1=dir1, dir2=dir2, shape_operator=L, frame=curv.frame, normal=curv.normal,
        asymmetry=curv.asymmetry, complex_eigen=disc < 0, beta=curv.beta, residual=curv.residual,
        version=curv.version,
    )


#: Curvatures with ``|κ| · h < ROUNDOFF`` (``h`` the mean edge length) are floating-point round-off,
#: not signal: a tilted plane gets ``|κ| h ≈ 1e-13`` (an axis-aligned one exactly 0), and a real
#: curvature that small would be a radius of 1e9 edge lengths. They count as 0 (in the scene's
#: colours and in the traced lines).
ROUNDOFF = 1e-9


def roundoff_threshold(mesh) -> float:
    """The curvature (1/length) below which a face's curvatures are round-off: ``ROUNDOFF / h``."""
    h = float(mesh.mean_edge_length)
    return ROUNDOFF / h if h > 0 and np.isfinite(h) else 0.0


def without_roundoff(curv: FaceCurvatures, mesh) -> FaceCurvatures:
    """``curv`` with round-off set to 0 (``curv`` itself when there is none).

    A face whose principal curvatures are both below :func:`roundoff_threshold` gets H = K = k1 =
    k2 = 0 and a zero shape operator (no principal or asymptotic lines through it); elsewhere
    K = k1·k2 is set to 0 where the smaller |k_i| is round-off (a cylinder's K).
    """
    from dataclasses import replace

    tau = roundoff_threshold(mesh)
    k1, k2 = np.asarray(curv.k1, dtype=float), np.asarray(curv.k2, dtype=float)
    flat = np.maximum(np.abs(k1), np.abs(k2)) < tau
    parabolic = np.minimum(np.abs(k1), np.abs(k2)) < tau
    if not (flat.any() or parabolic.any()):
        return curv

    def zero(x, where):
        x = np.array(x, dtype=float, copy=True)
        x[where] = 0.0
        return x

    return replace(curv, H=zero(curv.H, flat), K=zero(curv.K, flat | parabolic), k1=zero(k1, flat),
                   k2=zero(k2, flat), shape_operator=zero(curv.shape_operator, flat))
