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
from congviz.core.vec import cross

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


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("...j,...j->...", x, x))[..., None]
    return x / np.maximum(n, _EPS)


def _corner_sum(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``x[faces].sum(axis=1)`` without the ``F×3×3`` gather."""
    return x[faces[:, 0]] + x[faces[:, 1]] + x[faces[:, 2]]


def _beta_degrees(fn: np.ndarray, msum: np.ndarray, fn_len=None, m_len=None) -> np.ndarray:
    """β in degrees from the face normals ``fn`` and the sums ``msum`` of the corner normals."""
    fn_len = np.sqrt(_dot(fn, fn)) if fn_len is None else fn_len
    m_len = np.sqrt(_dot(msum, msum)) if m_len is None else m_len
    cosb = _dot(fn, msum) / np.maximum(fn_len * m_len, _EPS)
    return np.degrees(np.arccos(np.clip(cosb, -1.0, 1.0)))


@mesh_first
def beta_angles(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Angle β (degrees) between the congruence line at the barycenter and the face normal (Fig. 5, 8)."""
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    a0 = vertices[faces[:, 0]]
    fn = cross(vertices[faces[:, 1]] - a0, vertices[faces[:, 2]] - a0)
    return _beta_degrees(fn, _corner_sum(np.asarray(normals, dtype=np.float64), faces))


def _rows_cross(x, y):
    """Cross products of 3-vectors stored component-major (``x``, ``y``: three length-``F`` rows)."""
    return (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])


def _rows_dot(x, y):
    """Dot products of 3-vectors stored component-major."""
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


def _eigvec2(p, q, r, s, k):
    """Unit eigenvector ``(v1, v2)`` of each 2×2 ``[[p, q], [r, s]]`` for the eigenvalue ``k``: the
    better conditioned of the candidates ``(q, k − p)`` and ``(k − s, r)``, ``(1, 0)`` where both vanish."""
    ap, bs = k - p, k - s
    na, nb = np.sqrt(q * q + ap * ap), np.sqrt(bs * bs + r * r)
    use_a = na >= nb
    v0, v1 = np.where(use_a, q, bs), np.where(use_a, ap, r)
    nv = np.maximum(na, nb)
    tiny = ~(nv > 1e-12 * (np.abs(p) + np.abs(q) + np.abs(r) + np.abs(s) + _EPS))
    v0, v1 = np.where(tiny, 1.0, v0), np.where(tiny, 0.0, v1)
    nrm = np.sqrt(v0 * v0 + v1 * v1)
    v0, v1 = v0 / nrm, v1 / nrm
    return v0, v1


def _rows_eigvec(p, q, r, s, k, t1, t2):
    """The unit eigenvector ``v1 t1 + v2 t2`` (three rows) of each 2×2 operator (given by its four
    entries) for the eigenvalue ``k``, the frames ``t1, t2`` component-major."""
    v0, v1 = _eigvec2(p, q, r, s, k)
    return tuple(v0 * t1[c] + v1 * t2[c] for c in range(3))


def _as_rows(x) -> np.ndarray:
    """Three component rows (``3×F``) → the ``F×3`` array of the results."""
    return np.ascontiguousarray(np.stack(x, axis=1))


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
    # the corners' differences (a12 = a1 − a2 = −d1, a13 = −d2), face normals and frames, stored
    # component-major (three contiguous rows over the faces); every quantity is a dot product of two
    # of them, written out per component (no 2×2 batched algebra)
    at, et = np.ascontiguousarray(a.T), np.ascontiguousarray(e.T)
    i0, i1, i2 = faces[:, 0], faces[:, 1], faces[:, 2]
    a0, e0, e1, e2 = (np.take(x, i, axis=1) for x, i in ((at, i0), (et, i0), (et, i1), (et, i2)))
    d1, d2 = np.take(at, i1, axis=1) - a0, np.take(at, i2, axis=1) - a0
    g1, g2 = e1 - e0, e2 - e0
    fn = _rows_cross(d1, d2)
    fn_len = np.sqrt(_rows_dot(fn, fn))
    msum = e0 + e1 + e2
    m_len = np.sqrt(_rows_dot(msum, msum))
    if proj_version == 2:
        n = tuple(c / np.maximum(fn_len, _EPS) for c in fn)
    else:
        n = tuple(c / np.maximum(m_len, _EPS) for c in msum)
    dn = _rows_dot(d1, n)
    t1 = tuple(d1[c] - dn * n[c] for c in range(3))
    t1_len = np.maximum(np.sqrt(_rows_dot(t1, t1)), _EPS)
    t1 = tuple(c / t1_len for c in t1)
    t2 = _rows_cross(n, t1)
    cosb = _rows_dot(fn, msum) / np.maximum(fn_len * m_len, _EPS)
    beta = np.degrees(np.arccos(np.clip(cosb, -1.0, 1.0)))
    # 2D coordinates in the frame of a12, a13 (columns of A) and of e12, e13 (columns of E)
    A00, A01, A10, A11 = -_rows_dot(t1, d1), -_rows_dot(t1, d2), -_rows_dot(t2, d1), -_rows_dot(t2, d2)
    E00, E01, E10, E11 = -_rows_dot(t1, g1), -_rows_dot(t1, g2), -_rows_dot(t2, g1), -_rows_dot(t2, g2)
    detA = A00 * A11 - A01 * A10
    safe = np.where(np.abs(detA) > _EPS, detA, np.nan)
    # Λ = −E A⁻¹ (2×2 inverse written out: A⁻¹ = [[A11, −A01], [−A10, A00]] / det A)
    L00 = -(E00 * A11 - E01 * A10) / safe
    L01 = -(E01 * A00 - E00 * A01) / safe
    L10 = -(E10 * A11 - E11 * A10) / safe
    L11 = -(E11 * A00 - E10 * A01) / safe
    K = (E00 * E11 - E01 * E10) / safe
    mixed = (A00 * E11 - A10 * E01) + (E00 * A11 - E10 * A01)
    H = -0.5 * mixed / safe
    disc = H * H - K
    # |H² − K| within rounding of H² is an umbilic (k1 = k2 = H), not a complex pair
    umb = np.abs(disc) <= UMBILIC_DISC_TOL * (H * H)
    complex_eigen = (disc < 0) & ~umb
    root = np.sqrt(np.where(umb, 0.0, np.maximum(disc, 0.0)))
    k1, k2 = H + root, H - root
    dir1 = _rows_eigvec(L00, L01, L10, L11, k1, t1, t2)
    dir2 = _rows_eigvec(L00, L01, L10, L11, k2, t1, t2)
    # Where the two eigenvectors coincide numerically (umbilic / complex), use the orthogonal one.
    degenerate = np.abs(_rows_dot(dir1, dir2)) > 1.0 - 1e-9
    ortho = _rows_cross(n, dir1)
    dir2 = tuple(np.where(degenerate, o, d) for o, d in zip(ortho, dir2, strict=True))
    L = np.empty((len(faces), 2, 2))
    L[:, 0, 0], L[:, 0, 1], L[:, 1, 0], L[:, 1, 1] = L00, L01, L10, L11
    frame = np.empty((len(faces), 2, 3))
    for c in range(3):
        frame[:, 0, c], frame[:, 1, c] = t1[c], t2[c]
    return FaceCurvatures(
        H=H,
        K=K,
        k1=k1,
        k2=k2,
        dir1=_as_rows(dir1),
        dir2=_as_rows(dir2),
        shape_operator=L,
        frame=frame,
        normal=_as_rows(n),
        asymmetry=0.5 * np.abs(L01 - L10),
        complex_eigen=complex_eigen,
        beta=beta,
        residual=face_normality_residuals(a, faces, e, version),
        version=int(version),
    )


#: Patches for :func:`patch_curvatures`: the face alone (Eq. 13 as in the paper), the face and its
#: (up to) three edge neighbours, all faces sharing a vertex with it, or the Steiner ratios of its
#: three vertex stars ("vertex"), of the same stars with curved edges ("curved",
#: :func:`curved_edge_terms`) or of their 2-4-ring neighbourhoods ("ringN", for noisy meshes)
#: interpolated to the face (:func:`vertex_star_curvatures`).
PATCHES = ("face", "edges", "star", "vertex", "curved", "ring2", "ring3", "ring4")


def patch_reach(patch: str) -> int:
    """How many face rings around a face its patch value reads (1: the faces sharing a vertex with
    it). ``"curved"`` reads 3: its stars' edges use the shape operators of the stars' vertices'
    neighbours (:func:`curved_edge_terms`); 1 where those are given (``bows`` of
    :func:`patch_curvatures`)."""
    if patch.startswith("ring"):
        return int(patch[4:])
    return 3 if patch == "curved" else 1


def face_patch_matrix(faces: np.ndarray, n_vertices: int, patch: str):
    """Sparse ``F×F`` 0/1 matrix: row ``f`` marks the faces of ``f``'s patch (``f`` included)."""
    from congviz.core.scipy_sparse import sp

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


def _barycentric_rows(c0, c1, c2, q):
    """Barycentric coordinates (three rows) of the points ``q`` w.r.t. the triangles ``c0 c1 c2``
    (all component-major: three rows each), in each triangle's plane (least squares); NaN where the
    triangle is degenerate: its height below 1e-6 of its longest side (``det`` = 4 area² below
    1e-12 × the longest side⁴; two corners that coincide to rounding make a tiny side, and a test
    relative to ``a c`` would then pass on rounding noise)."""
    d1 = tuple(c1[k] - c0[k] for k in range(3))
    d2 = tuple(c2[k] - c0[k] for k in range(3))
    dq = tuple(q[k] - c0[k] for k in range(3))
    a, b, c = _rows_dot(d1, d1), _rows_dot(d1, d2), _rows_dot(d2, d2)
    p1, p2 = _rows_dot(d1, dq), _rows_dot(d2, dq)
    det = a * c - b * b
    longest = np.maximum(np.maximum(a, c), a + c - 2.0 * b)  # the third side² is |d2 − d1|²
    det = np.where(det > 1e-12 * (longest * longest + _EPS), det, np.nan)
    l1, l2 = (c * p1 - b * p2) / det, (a * p2 - b * p1) / det
    return 1.0 - l1 - l2, l1, l2


class _FaceDiffs:
    """The per-face vectors the patch formulas share, gathered once and stored component-major
    (three contiguous rows over the faces): ``d1 = a1 − a0``, ``d2 = a2 − a0`` (so ``a12 = −d1``,
    ``a13 = −d2``), the normals' ``g1 = e1 − e0``, ``g2 = e2 − e0``, the face area vectors
    ``fn = d1 × d2 = a12 × a13``, the areas and the barycenters."""

    def __init__(self, a: np.ndarray, faces: np.ndarray, e: np.ndarray | None = None):
        at = np.ascontiguousarray(np.asarray(a, dtype=np.float64).T)
        i0, i1, i2 = (np.ascontiguousarray(faces[:, k]) for k in range(3))
        a0, a1, a2 = (np.take(at, i, axis=1) for i in (i0, i1, i2))
        self.d1, self.d2 = a1 - a0, a2 - a0
        self.fn = np.array(_rows_cross(self.d1, self.d2))
        self.area = 0.5 * np.sqrt(_rows_dot(self.fn, self.fn))
        self.barycenter = (a0 + a1 + a2) / 3.0
        if e is not None:
            et = np.ascontiguousarray(np.asarray(e, dtype=np.float64).T)
            e0 = np.take(et, i0, axis=1)
            self.g1, self.g2 = np.take(et, i1, axis=1) - e0, np.take(et, i2, axis=1) - e0


def _star_sums(P, fd: _FaceDiffs, extra=None, curved=None):
    """``P @ [a12 × a13, e12 × e13, a12 × e13 + e12 × a13, |f| · barycenter, |f|, extra]`` in one
    sparse product (``P``: vertex × face; ``extra``: further ``F×k`` columns; ``curved``: the three
    ``3×F`` terms of :func:`curved_edge_terms` added to the first three columns)."""
    mixed = np.add(_rows_cross(fd.d1, fd.g2), _rows_cross(fd.g1, fd.d2))
    cols = [fd.fn, np.array(_rows_cross(fd.g1, fd.g2)), mixed, fd.area * fd.barycenter, fd.area[None]]
    if curved is not None:
        cols[0], cols[1], cols[2] = cols[0] + curved[0], cols[1] + curved[1], cols[2] + curved[2]
    X = np.concatenate(cols, axis=0).T  # F×13
    if extra is not None:
        X = np.concatenate([X, extra], axis=1)
    return np.asarray(P @ np.ascontiguousarray(X))


def _star_ratios(S):
    """``(H_v, K_v, centroid_v, ok_v)`` from the patch sums of :func:`_star_sums` (its first 13 columns)."""
    S_a, S_g, S_m = S[:, 0:3], S[:, 3:6], S[:, 6:9]
    n = _unit(S_a)
    area, gauss, mixed = (_dot(n, x) for x in (S_a, S_g, S_m))
    ok = (area > 1e-300) & np.isfinite(gauss) & np.isfinite(mixed)  # no area, or non-finite normals
    safe = np.where(ok, area, np.nan)
    centroid = S[:, 9:12] / np.maximum(S[:, 12], _EPS)[:, None]
    return -0.5 * mixed / safe, gauss / safe, centroid, ok


def curved_edge_terms(a: np.ndarray, faces: np.ndarray, e: np.ndarray, S: np.ndarray):
    """The corrections ``(ΔA, ΔG, ΔM)`` (three ``3×F`` arrays) of the area, Gauss and mixed columns of
    :func:`_star_sums` when every edge of the mesh is a curve of second order instead of a segment.

    Over a patch the Steiner sums (Eq. 12, 13 in one projection plane) telescope to its boundary
    polygon and to the polygon of the normals at its vertices (:func:`vertex_star_curvatures`). On
    the surface, the normals along an edge ``a_i a_j`` do not run along the segment ``e_i e_j`` but
    along a curve that bows out of it by ``b = (S_j − S_i) d / 8`` in the tangent plane
    (``d = a_j − a_i``, ``S`` the shape operators as 3×3 tensors, ``de = −S da``: the midpoint of the
    cubic Hermite curve with the end derivatives ``−S_i d``, ``−S_j d``) and by ``|e_j − e_i|² / 8``
    along the mean normal ``m`` (unit normals); the surface curve itself bows out of the segment by
    ``p = ((e_j − e_i) · d / 8) m``. A parabolic bow adds ``4/3 · bow × chord`` to a polygon's doubled
    area (``Σ x_i × y_j``): the Gauss sum gets ``4/3 b × (e_j − e_i)``, the mixed one
    ``4/3 (b × d + p × (e_j − e_i))``, the area ``4/3 p × d``. Summed over the three edges of each
    face, the interior edges of any patch cancel (each is traversed once either way) and only its
    boundary's remain. Without them a star's Steiner ratio is first-order accurate on an irregular
    star (the straight chords of the normal polygon), with exact bows second-order (docs/accuracy.md
    measures both); on a sphere (``S_i = S_j``, ``e = a / R``) the normal and the position bows are
    in the ratio of the parallel surfaces and leave the ratios as they are.
    """
    # the corners' positions, normals and operators, gathered once per corner (15 rows each)
    X = np.ascontiguousarray(np.concatenate([a.T, e.T, S.T], axis=0))
    corner = [np.take(X, np.ascontiguousarray(faces[:, k]), axis=1) for k in range(3)]
    F = faces.shape[0]
    dA, dG, dM = np.zeros((3, F)), np.zeros((3, F)), np.zeros((3, F))
    for k in range(3):  # the edge from corner k to corner k + 1
        ci, cj = corner[k], corner[(k + 1) % 3]
        d, l, dS = cj[0:3] - ci[0:3], cj[3:6] - ci[3:6], cj[6:15] - ci[6:15]
        m = ci[3:6] + cj[3:6]
        m /= np.maximum(np.sqrt(_rows_dot(m, m)), _EPS)
        b = np.array([dS[3 * r] * d[0] + dS[3 * r + 1] * d[1] + dS[3 * r + 2] * d[2] for r in range(3)])
        b -= _rows_dot(b, m) * m  # 8 × the tangential bow; the normal bows are along m:
        s_b, s_p = _rows_dot(l, l), _rows_dot(l, d)  # 8 × those of the normals and of the positions
        md, ml = _rows_cross(m, d), _rows_cross(m, l)
        bl, bd = _rows_cross(b, l), _rows_cross(b, d)
        for c in range(3):
            dA[c] += s_p * md[c]
            dG[c] += bl[c] + s_b * ml[c]
            dM[c] += bd[c] + s_b * md[c] + s_p * ml[c]
    return tuple(np.nan_to_num(x * (4.0 / 3.0 / 8.0)) for x in (dA, dG, dM))


def _ring_matrix(faces: np.ndarray, V: int, rings: int, incidence=None):
    """Vertex × face 0/1 matrix of the faces within ``rings`` rings of every vertex (1: its star)."""
    if rings <= 1:
        return incidence if incidence is not None else vertex_face_matrix_of(faces, V)
    from congviz.core.scipy_sparse import sp

    def ones(M):  # M's structure, entries 1 in int8, its indices in their order (astype would sort them)
        return sp.csr_matrix((np.ones(M.nnz, dtype=np.int8), M.indices, M.indptr), shape=M.shape)

    P = vertex_face_matrix_of(faces, V, dtype=np.int32)
    VV = ones((P @ P.T).tocsr())  # (counted in int32: a fan of more faces than an int8 holds stays nonzero)
    # 0/1 in int8: an entry of VV @ P counts the corners of a face next to the vertex (at most 3), and
    # the products move an eighth of the bytes of float64 (~10 % less time for the 4-ring matrix)
    P = ones(P)
    for _ in range(rings - 1):
        P = (VV @ P).tocsr()
        P.data[:] = 1
    return P.tocsr()


def vertex_star_curvatures(vertices, faces, normals, rings: int = 1, *, incidence=None, _diffs=None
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
    meshes the two differ by O(h)). ``ok_v`` is False where the patch has no area. ``incidence``:
    the mesh's ``V×F`` vertex-face matrix (:func:`congviz.core.mesh.vertex_face_matrix_of`), if the
    caller has it.
    """
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    fd = _diffs if _diffs is not None else _FaceDiffs(a, faces, np.asarray(normals, dtype=np.float64))
    # every bracket [n, x, y] = n · (x × y) with one n per patch: the patch sums are P @ (x × y)
    return _star_ratios(_star_sums(_ring_matrix(faces, a.shape[0], rings, incidence), fd))


def _vertex_patch_weights(a: np.ndarray, faces: np.ndarray, centroid: np.ndarray, ok: np.ndarray,
                          barycenter: np.ndarray | None = None) -> np.ndarray:
    """``F×3`` weights of the three vertex-star values at the face's barycenter: linear interpolation
    between the stars' centroids (coordinates clipped to [−0.5, 1.5] so that a thin triangle of
    centroids cannot extrapolate far), the plain mean where that is degenerate. ``barycenter``: the
    faces' barycenters component-major (``3×F``; computed if not given)."""
    if barycenter is None:
        barycenter = np.ascontiguousarray(np.asarray(a, dtype=np.float64)[faces].mean(axis=1).T)
    ct = np.ascontiguousarray(centroid.T)
    corners = [np.take(ct, np.ascontiguousarray(faces[:, i]), axis=1) for i in range(3)]
    lam = [np.clip(x, -0.5, 1.5) for x in _barycentric_rows(*corners, barycenter)]
    tot = lam[0] + lam[1] + lam[2]
    lam = [x / tot for x in lam]
    bad = ~(np.isfinite(lam[0]) & np.isfinite(lam[1]) & np.isfinite(lam[2]))
    oks = [np.take(ok, faces[:, i]) for i in range(3)]
    lam = [np.where(o, np.where(bad, 1.0 / 3.0, x), 0.0) for x, o in zip(lam, oks, strict=True)]
    s = lam[0] + lam[1] + lam[2]
    big = np.abs(s) > 1e-12
    den = np.where(big, s, 1.0)
    return np.stack([np.where(big, x / den, np.nan) for x in lam], axis=1)


def _smoothed_tensors(VF, faces: np.ndarray, means: np.ndarray) -> np.ndarray:
    """``V×9`` shape operators for the edges' bows (:func:`curved_edge_terms`): the stars' area-weighted
    means of the faces' ``Tᵀ Λ T`` (``means``: their sums and the star areas, ``V×10``) averaged once
    more over the stars (every face carries the mean of its three vertices'). Only their differences
    along an edge enter, and a face's Eq. 13 operator carries O(h) errors that depend on its shape:
    the second mean keeps those from reading as a gradient. Zero where undefined (no bow)."""
    Sv = means[:, :9] / np.where(means[:, 9] > 0, means[:, 9], np.nan)[:, None]
    good = np.all(np.isfinite(Sv), axis=1)
    Sv = np.where(good[:, None], Sv, 0.0)
    g = good.astype(np.float64)
    Sf = Sv[faces[:, 0]] + Sv[faces[:, 1]] + Sv[faces[:, 2]]
    nf = g[faces[:, 0]] + g[faces[:, 1]] + g[faces[:, 2]]
    Sf = np.where(nf[:, None] > 0, Sf / np.maximum(nf, 1.0)[:, None], 0.0)
    cnt = np.asarray(VF @ (nf > 0).astype(np.float64))
    out = np.asarray(VF @ Sf) / np.maximum(cnt, 1.0)[:, None]
    return np.where(cnt[:, None] > 0, out, 0.0)


def _face_tensor_columns(curv: FaceCurvatures, area: np.ndarray) -> np.ndarray:
    """``F×10``: ``|f| Tᵀ Λ T`` (the face's shape operator as a 3×3 tensor, nine entries) and ``|f|``,
    zero on faces without finite curvatures."""
    t1 = [np.ascontiguousarray(curv.frame[:, 0, k]) for k in range(3)]
    t2 = [np.ascontiguousarray(curv.frame[:, 1, k]) for k in range(3)]
    ok = np.isfinite(curv.H) & np.isfinite(curv.K) & np.all(np.isfinite(curv.shape_operator), axis=(1, 2))
    Lm = [np.where(ok, curv.shape_operator[:, i, j], 0.0) for i in (0, 1) for j in (0, 1)]
    w = np.where(ok, area, 0.0)
    return np.concatenate([w[None] * _frame_to_3d_rows(*Lm, t1, t2), w[None]], axis=0).T


def bow_tensors(vertices, faces, curv: FaceCurvatures) -> np.ndarray:
    """The ``V×9`` shape operators that bow the edges of the ``"curved"`` patch (:func:`_smoothed_tensors`)."""
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    VF = vertex_face_matrix_of(faces, a.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.asarray(VF @ np.ascontiguousarray(_face_tensor_columns(curv, _FaceDiffs(a, faces).area)))
        return _smoothed_tensors(VF, faces, means)


def _frame_to_3d_rows(L00, L01, L10, L11, t1, t2) -> np.ndarray:
    """``Tᵀ Λ T`` as nine rows (``9×F``, entry ``3i + j``), ``Λ`` given by its entries and the
    frames component-major."""
    r1 = [L00 * t1[k] + L01 * t2[k] for k in range(3)]  # row t1 of Λ T
    r2 = [L10 * t1[k] + L11 * t2[k] for k in range(3)]
    out = np.empty((9, len(L00)))
    for i in range(3):
        for j in range(3):
            np.add(t1[i] * r1[j], t2[i] * r2[j], out=out[3 * i + j])
    return out


def _frame_from_3d_rows(S, t1, t2):
    """``T S Tᵀ`` as its four entries, ``S`` given as nine rows (entry ``3i + j``) and the frames
    component-major."""
    q1 = [S[3 * i] * t1[0] + S[3 * i + 1] * t1[1] + S[3 * i + 2] * t1[2] for i in range(3)]
    q2 = [S[3 * i] * t2[0] + S[3 * i + 1] * t2[1] + S[3 * i + 2] * t2[2] for i in range(3)]
    return _rows_dot(t1, q1), _rows_dot(t1, q2), _rows_dot(t2, q1), _rows_dot(t2, q2)


@mesh_first
def patch_curvatures(vertices, faces, curv: FaceCurvatures, patch: str = "edges", normals=None, *,
                     bows=None) -> FaceCurvatures:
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
    on irregular triangles that the area-weighted means keep (docs/accuracy.md). ``patch="curved"``:
    the vertex stars with every edge a curve of second order (:func:`curved_edge_terms`), which
    removes the stars' own first-order error (the straight chords of the normal polygon).
    ``k1, k2 = H ± √(H² − K)``; the principal directions are those of the patch mean of the faces'
    shape operators (as 3×3 tensors ``Tᵀ Λ T``, area-weighted, for "vertex" over each star and
    interpolated alike) projected back into the face's frame (``shape_operator`` is that mean).
    Per-face data (``beta``, ``residual``, ``asymmetry``, ``frame``, ``normal``) are kept.
    ``patch="face"`` returns ``curv`` unchanged. ``bows``: the ``V×9`` operators of the curved edges
    (:func:`bow_tensors`), if the caller has them (a block of a big mesh takes them from the whole).
    """
    if patch == "face":
        return curv
    if patch not in PATCHES:
        raise ValueError(f"unknown patch {patch!r}; choose one of {', '.join(PATCHES)}")
    from congviz.core.scipy_sparse import sp

    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    F, V = len(faces), a.shape[0]
    star = patch in ("vertex", "curved") or patch.startswith("ring")
    if star and normals is None:
        raise ValueError(f"patch {patch!r} needs the congruence normals")
    # the faces' frames and shape operators component-major; the operators as 3×3 tensors Tᵀ Λ T
    t1 = [np.ascontiguousarray(curv.frame[:, 0, k]) for k in range(3)]
    t2 = [np.ascontiguousarray(curv.frame[:, 1, k]) for k in range(3)]
    ok = np.isfinite(curv.H) & np.isfinite(curv.K) & np.all(np.isfinite(curv.shape_operator), axis=(1, 2))
    Lm = [np.where(ok, curv.shape_operator[:, i, j], 0.0) for i in (0, 1) for j in (0, 1)]
    S3 = _frame_to_3d_rows(*Lm, t1, t2)  # 9×F
    if star:
        fd = _FaceDiffs(a, faces, np.asarray(normals, dtype=np.float64))
        w = np.where(ok, fd.area, 0.0)
        rings = int(patch[4:]) if patch.startswith("ring") else 1
        VF = vertex_face_matrix_of(faces, V)  # one incidence for the stars and the tensor means
        tensors = np.concatenate([w[None] * S3, w[None]], axis=0).T  # F×10: |f| Tᵀ Λ T and |f|
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # overflow / no area: NaN
            if patch == "curved":  # the stars' tensors first: the edges' bows need them
                means = np.asarray(VF @ np.ascontiguousarray(tensors))
                if bows is None:
                    bows = _smoothed_tensors(VF, faces, means)
                sums = _star_sums(VF, fd, curved=curved_edge_terms(a, faces, np.asarray(normals, dtype=np.float64),
                                                                   np.asarray(bows, dtype=np.float64)))
            elif rings == 1:  # the stars' Steiner sums and the tensor means in one product
                sums = _star_sums(VF, fd, extra=tensors)
                means = sums[:, 13:]
            else:
                sums = _star_sums(_ring_matrix(faces, V, rings), fd)
                means = np.asarray(VF @ np.ascontiguousarray(tensors))
            Hv, Kv, centroid, vok = _star_ratios(sums)
            lam = _vertex_patch_weights(a, faces, centroid, vok, fd.barycenter)
            wsum = means[:, 9]
            Sv = means[:, :9] / np.where(wsum > 0, wsum, np.nan)[:, None]
        W = sp.csr_matrix((np.nan_to_num(lam).reshape(-1), faces.reshape(-1), np.arange(0, 3 * F + 1, 3)),
                          shape=(F, V))  # face ← its three vertices
        no_star = ~np.all(np.isfinite(lam), axis=1)  # none of the three vertices has a patch: NaN, not 0
        vals = np.concatenate([Hv[:, None], Kv[:, None], Sv], axis=1)
        y = np.asarray(W @ np.nan_to_num(vals))
        y[no_star] = np.nan
        H, K = np.ascontiguousarray(y[:, 0]), np.ascontiguousarray(y[:, 1])
        S = np.ascontiguousarray(y[:, 2:].T)
    else:
        w = np.where(ok, _FaceDiffs(a, faces).area, 0.0)
        M = face_patch_matrix(faces, V, patch)
        cols = np.concatenate([(w * np.where(ok, curv.H, 0.0))[None], (w * np.where(ok, curv.K, 0.0))[None],
                               w[None] * S3, w[None]], axis=0).T
        y = np.asarray(M @ np.ascontiguousarray(cols))
        safe = np.where(y[:, 11] > 0, y[:, 11], np.nan)
        H, K = y[:, 0] / safe, y[:, 1] / safe
        S = np.ascontiguousarray((y[:, 2:11] / safe[:, None]).T)
    L00, L01, L10, L11 = _frame_from_3d_rows(S, t1, t2)
    disc = H * H - K
    root = np.sqrt(np.maximum(disc, 0.0))
    k1, k2 = H + root, H - root
    hl = 0.5 * (L00 + L11)
    kl = L00 * L11 - L01 * L10
    rl = np.sqrt(np.maximum(hl * hl - kl, 0.0))
    n0, n1, n2, n3 = (np.nan_to_num(x) for x in (L00, L01, L10, L11))
    dir1 = _rows_eigvec(n0, n1, n2, n3, np.nan_to_num(hl + rl), t1, t2)
    nrm = [np.ascontiguousarray(curv.normal[:, k]) for k in range(3)]
    dir2 = _rows_cross(nrm, dir1)
    L = np.empty((F, 2, 2))
    L[:, 0, 0], L[:, 0, 1], L[:, 1, 0], L[:, 1, 1] = L00, L01, L10, L11
    return FaceCurvatures(
        H=H, K=K, k1=k1, k2=k2, dir1=_as_rows(dir1), dir2=_as_rows(dir2), shape_operator=L, frame=curv.frame,
        normal=curv.normal, asymmetry=curv.asymmetry, complex_eigen=disc < 0, beta=curv.beta,
        residual=curv.residual, version=curv.version,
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
