"""Face curvatures (Eq. 13), the shape operator (Prop. 4.1), signs and invariances."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from congviz.core.curvature import face_curvatures
from congviz.core.surfaces import cylinder_mesh, icosphere_mesh


def _random_faces(rng, F, noise=0.3):
    """Random non-degenerate faces with normals roughly along the face normal."""
    a = rng.standard_normal((F, 3, 3))
    n = np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    e = n[:, None, :] + noise * rng.standard_normal((F, 3, 3))
    e /= np.linalg.norm(e, axis=2, keepdims=True)
    faces = np.arange(3 * F).reshape(F, 3)
    return a.reshape(-1, 3), faces, e.reshape(-1, 3)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), version=st.sampled_from([1, 2]))
def test_prop_4_1_trace_det_and_eigenpairs(seed, version):
    rng = np.random.default_rng(seed)
    a, f, e = _random_faces(rng, 50)
    c = face_curvatures(a, f, e, version)
    L = c.shape_operator
    ok = np.isfinite(c.H)
    np.testing.assert_allclose(np.trace(L, axis1=1, axis2=2)[ok], 2 * c.H[ok], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(L)[ok], c.K[ok], rtol=1e-8, atol=1e-8)
    real = ok & ~c.complex_eigen
    np.testing.assert_allclose((c.k1 + c.k2)[real], 2 * c.H[real], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose((c.k1 * c.k2)[real], c.K[real], rtol=1e-7, atol=1e-7)
    assert np.all(c.k1[real] >= c.k2[real])
    # dir_i (3D) in the frame are eigenvectors: Λ v = k v
    for k, d in ((c.k1, c.dir1), (c.k2, c.dir2)):
        v = np.einsum("fkj,fj->fk", c.frame, d)
        Lv = np.einsum("fij,fj->fi", L, v)
        sel = real & (np.abs(c.k1 - c.k2) > 1e-6 * (np.abs(c.k1) + np.abs(c.k2) + 1e-12))
        np.testing.assert_allclose(Lv[sel], (k[:, None] * v)[sel], atol=1e-6 * (1 + np.abs(L[sel]).max()))
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)


def test_shape_operator_maps_edges_as_defined():
    """Λ(ā_i − ā_j) = −(ē_i − ē_j) (docs/conventions.md fixes the printed ā_i − ā_i)."""
    rng = np.random.default_rng(3)
    a, f, e = _random_faces(rng, 20)
    c = face_curvatures(a, f, e, 2)
    ca, ce = a[f], e[f]
    for i, j in ((0, 1), (1, 2), (2, 0)):
        da = np.einsum("fkj,fj->fk", c.frame, ca[:, i] - ca[:, j])
        de = np.einsum("fkj,fj->fk", c.frame, ce[:, i] - ce[:, j])
        np.testing.assert_allclose(np.einsum("fij,fj->fi", c.shape_operator, da), -de, atol=1e-9)


def test_version2_shape_operator_symmetric_iff_face_is_normal():
    rng = np.random.default_rng(4)
    a, f, e = _random_faces(rng, 200)
    c = face_curvatures(a, f, e, 2)
    area2 = np.linalg.norm(np.cross(a[f][:, 1] - a[f][:, 0], a[f][:, 2] - a[f][:, 0]), axis=1)
    # |Λ12 − Λ21| · (twice the area) = |residual of Eq. 7*|
    np.testing.assert_allclose(2 * c.asymmetry * area2, np.abs(c.residual), rtol=1e-8, atol=1e-10)


def test_sphere_sign_convention_and_values():
    R = 3.0
    m = icosphere_mesh(3, radius=R)
    c = face_curvatures(m.vertices, m.faces, m.vertices / R, 2)
    np.testing.assert_allclose(c.H, -1 / R, rtol=1e-10)
    np.testing.assert_allclose(c.K, 1 / R**2, rtol=1e-10)
    assert np.abs(c.residual).max() < 1e-12
    # reversed normals flip H but not K
    c2 = face_curvatures(m.vertices, m.faces[:, ::-1], -m.vertices / R, 2)
    np.testing.assert_allclose(c2.H, 1 / R, rtol=1e-10)
    np.testing.assert_allclose(c2.K, 1 / R**2, rtol=1e-10)


def test_cylinder_is_parabolic_with_ruling_direction():
    r = 2.0
    m = cylinder_mesh(48, 8, r=r)
    e = m.vertices * np.array([1, 1, 0]) / r
    c = face_curvatures(m.vertices, m.faces, e, 2)
    np.testing.assert_allclose(c.H, -1 / (2 * r), rtol=1e-3)
    assert np.abs(c.K).max() < 1e-10
    # k1 = 0 belongs to the ruling (z axis); k2 = -1/r to the circles
    assert np.abs(c.k1).max() < 1e-9
    assert np.abs(np.abs(c.dir1[:, 2]) - 1).max() < 1e-6


def _random_rotation(rng):
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("version", [1, 2])
def test_invariance_under_rigid_motion_and_scaling(version):
    rng = np.random.default_rng(5)
    a, f, e = _random_faces(rng, 100, noise=0.1)
    c = face_curvatures(a, f, e, version)
    R, t, s = _random_rotation(rng), rng.standard_normal(3), 3.7
    c2 = face_curvatures(s * a @ R.T + t, f, e @ R.T, version)
    np.testing.assert_allclose(c2.H, c.H / s, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(c2.K, c.K / s**2, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(c2.beta, c.beta, atol=1e-7)
    np.testing.assert_allclose(c2.dir1, c.dir1 @ R.T, atol=1e-6)


def test_vertex_star_ratios_are_exact_for_the_sphere_on_any_triangulation():
    # e_i = a_i / R: every (projected) normal polygon is the position polygon scaled by 1/R, so the
    # Steiner ratios of every star are K = 1/R², H = -1/R exactly, however irregular the mesh
    from congviz.core.curvature import patch_curvatures, vertex_star_curvatures
    from congviz.core.surfaces import irregular_ellipsoid_mesh

    R = 2.5
    m = irregular_ellipsoid_mesh(600, axes=(R, R, R), seed=3)
    e = m.vertices / R
    Hv, Kv, centroid, ok = vertex_star_curvatures(m.vertices, m.faces, e)
    assert ok.all()
    np.testing.assert_allclose(Hv, -1 / R, rtol=1e-12)
    np.testing.assert_allclose(Kv, 1 / R**2, rtol=1e-12)
    # the centroid of a star is the area-weighted mean of its faces' barycenters
    star = np.flatnonzero((m.faces == 7).any(axis=1))
    c3 = m.vertices[m.faces[star]]
    w = np.linalg.norm(np.cross(c3[:, 1] - c3[:, 0], c3[:, 2] - c3[:, 0]), axis=1)
    np.testing.assert_allclose(centroid[7], (w[:, None] * c3.mean(axis=1)).sum(axis=0) / w.sum())
    c = patch_curvatures(m.vertices, m.faces, face_curvatures(m.vertices, m.faces, e, 2), "vertex", normals=e)
    np.testing.assert_allclose(c.H, -1 / R, rtol=1e-10)
    np.testing.assert_allclose(c.K, 1 / R**2, rtol=1e-10)
    with pytest.raises(ValueError, match="normals"):
        patch_curvatures(m.vertices, m.faces, face_curvatures(m.vertices, m.faces, e, 2), "vertex")


def test_patch_weights_call_a_centroid_triangle_with_coinciding_corners_degenerate():
    """The stars' centroids of two vertices whose ring patches hold the same faces coincide to
    rounding: the triangle of centroids has a side of ~1e-16 and its barycentric coordinates are
    rounding noise (1e14 and more), so it is degenerate (height below 1e-6 of its longest side) and
    the face takes the plain mean; a thin triangle just above that, and a fine one, interpolate."""
    from congviz.core.curvature import _barycentric_rows, _vertex_patch_weights

    rows = lambda *p: tuple(np.array([x[k] for x in p]) for k in range(3))  # noqa: E731
    c0, c1 = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    q = np.array([0.3, 0.2, 0.0])
    for h, finite in ((1e-16, False), (3e-7, False), (1e-5, True), (0.5, True)):
        c2 = np.array([0.0, h, 0.0]) if h > 1e-12 else c0 + np.array([1e-16, 2e-16, -1e-16])
        lam = np.array(_barycentric_rows(rows(c0), rows(c1), rows(c2), rows(q)))[:, 0]
        assert np.all(np.isfinite(lam)) == finite, h
        if finite:  # the coordinates reproduce the point's projection into the plane
            np.testing.assert_allclose(lam[0] * c0 + lam[1] * c1 + lam[2] * c2, [0.3, 0.2, 0.0], atol=1e-9)
    # through _vertex_patch_weights: a face whose first and third star centroids coincide
    a = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = np.array([[0, 1, 2]])
    centroid = np.array([[0.1, 0.1, 0.0], [0.6, 0.1, 0.0], [0.1, 0.1, 1e-17]])
    w = _vertex_patch_weights(a, faces, centroid, np.ones(3, dtype=bool))
    np.testing.assert_allclose(w, [[1 / 3, 1 / 3, 1 / 3]])


def _perturbed_torus_normals(m):
    rng = np.random.default_rng(0)
    e = m.vertices - np.c_[m.vertices[:, :2] / np.linalg.norm(m.vertices[:, :2], axis=1, keepdims=True), np.zeros(
        m.n_vertices)]
    return e / np.linalg.norm(e, axis=1, keepdims=True) + 0.02 * rng.standard_normal(e.shape)


@pytest.mark.parametrize("patch", ["vertex", "curved"])
def test_star_patches_are_rigid_invariant_and_scale_covariant(patch):
    from congviz.core.curvature import patch_curvatures
    from congviz.core.surfaces import irregular_torus_mesh

    m = irregular_torus_mesh(500, seed=2)
    e = _perturbed_torus_normals(m)
    Q, _ = np.linalg.qr(np.random.default_rng(1).standard_normal((3, 3)))
    s = 3.0

    def run(a, n):
        return patch_curvatures(a, m.faces, face_curvatures(a, m.faces, n, 2), patch, normals=n)

    c0 = run(m.vertices, e)
    c1 = run(s * m.vertices @ Q.T + 1.0, e @ Q.T)
    np.testing.assert_allclose(c1.H, c0.H / s, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(c1.K, c0.K / s**2, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", c1.dir1, c0.dir1 @ Q.T)), 1.0, atol=1e-6)


def _damaged_sphere_patch(patch: str):
    """An icosphere with a zero-area face and a NaN normal at vertex 5, and its ``patch`` curvatures."""
    from congviz.core.curvature import patch_curvatures
    from congviz.core.surfaces import icosphere_mesh

    m = icosphere_mesh(2)
    a = m.vertices.copy()
    e = a / np.linalg.norm(a, axis=1, keepdims=True)
    f = m.faces.copy()
    f[0] = [f[0, 0], f[0, 1], f[0, 1]]  # zero area
    e[5] = np.nan
    with np.errstate(all="ignore"):
        return a, f, patch_curvatures(a, f, face_curvatures(a, f, e, 2), patch, normals=e)


def test_vertex_patch_survives_degenerate_faces_and_bad_normals():
    # a zero-area face and a vertex with a NaN normal: the faces around them get values from the
    # other vertices' stars or NaN, never a silent 0 or an exception
    a, f, c = _damaged_sphere_patch("vertex")
    fine = ~(f == 5).any(axis=1)
    good = np.isfinite(c.H)
    assert good[fine].mean() > 0.9
    np.testing.assert_allclose(c.H[good & fine], -1.0, rtol=1e-9)
    np.testing.assert_allclose(c.K[good & fine], 1.0, rtol=1e-9)
    # a face at the bad vertex is either NaN or interpolated from its two good vertices (exact here)
    at5 = (f == 5).any(axis=1) & good
    np.testing.assert_allclose(c.H[at5], -1.0, rtol=1e-9)


def _curved_and_vertex(m, e):
    from congviz.core.curvature import patch_curvatures

    fc = face_curvatures(m.vertices, m.faces, e, 2)
    return (patch_curvatures(m.vertices, m.faces, fc, "curved", normals=e),
            patch_curvatures(m.vertices, m.faces, fc, "vertex", normals=e))


def test_curved_patch_is_second_order_on_the_sphere_with_any_triangulation():
    # e_i = a_i / R: the normal and position bows are in the ratio of the parallel surfaces, so only
    # the estimated tangential bow (from the stars' Eq. 13 operators) is left: O(h²), halving h quarters
    # its RMS
    from congviz.core.surfaces import irregular_ellipsoid_mesh

    R = 2.5
    errs = []
    for n in (600, 2400):
        m = irregular_ellipsoid_mesh(n, axes=(R, R, R), seed=3)
        c, _ = _curved_and_vertex(m, m.vertices / R)
        assert np.all(np.isfinite(c.H)) and np.all(np.isfinite(c.K))
        assert np.abs(c.H * R + 1).max() < 1e-2 and np.abs(c.K * R * R - 1).max() < 2e-2
        errs.append((np.sqrt(np.mean((c.H * R + 1) ** 2)), np.sqrt(np.mean((c.K * R * R - 1) ** 2))))
    assert errs[0][0] < 1e-3 and errs[0][1] < 2e-3, errs
    assert errs[1][0] < errs[0][0] / 3 and errs[1][1] < errs[0][1] / 3, errs


@pytest.mark.parametrize("surface", ["torus", "ellipsoid"])
def test_curved_patch_removes_the_first_order_error_of_irregular_stars(surface):
    # exact surface normals, so only the patch's own error is measured: on random points the straight
    # chords of a star's normal polygon leave an O(h) error (the vertex patch converges like h), the
    # curved edges remove it; below the vertex patch at both sizes and falling faster under refinement
    from congviz.core import surfaces as S

    surf = S.torus() if surface == "torus" else S.ellipsoid()
    make = S.irregular_torus_mesh if surface == "torus" else S.irregular_ellipsoid_mesh
    err = {}
    for n in (2000, 8000):
        m = make(n, seed=1)
        e = surf.normal(m.vertices)
        Ht, Kt = surf.curvature(surf.project(m.face_barycenters))
        c, v = _curved_and_vertex(m, e)
        err[n] = [(S.relative_rms_error(x.H, Ht), S.relative_rms_error(x.K, Kt)) for x in (c, v)]
        (hc, kc), (hv, kv) = err[n]
        assert hc < hv and kc < kv, (n, err[n])
    for q in (0, 1):  # H, K: the curved patch's error falls by more than the vertex patch's
        assert err[2000][0][q] / err[8000][0][q] > err[2000][1][q] / err[8000][1][q], err


def test_curved_patch_is_not_the_vertex_patch():
    """The bows change the values (on an irregular torus with perturbed normals)."""
    from congviz.core.curvature import patch_curvatures
    from congviz.core.surfaces import irregular_torus_mesh

    m = irregular_torus_mesh(500, seed=2)
    e = _perturbed_torus_normals(m)
    c, v = (patch_curvatures(m.vertices, m.faces, face_curvatures(m.vertices, m.faces, e, 2), patch, normals=e)
            for patch in ("curved", "vertex"))
    assert np.max(np.abs(c.H - v.H)) > 1e-3 * np.max(np.abs(v.H))


def test_curved_patch_survives_degenerate_faces_and_bad_normals():
    a, f, c = _damaged_sphere_patch("curved")
    far = ~(f == 5).any(axis=1) & ~(f == f[0, 0]).any(axis=1) & ~(f == f[0, 1]).any(axis=1)
    assert np.isfinite(c.H[far]).mean() > 0.9
    good = far & np.isfinite(c.H)
    np.testing.assert_allclose(c.H[good], -1.0, rtol=0.05)
    np.testing.assert_allclose(c.K[good], 1.0, rtol=0.1)


def _float_ring_matrix(faces, V, rings):
    """The k-ring vertex × face matrix by float32 products (the reference of the int8 one)."""
    from congviz.core.mesh import vertex_face_matrix_of

    P = vertex_face_matrix_of(faces, V).astype(np.float32)
    VV = (P @ P.T).tocsr()
    for _ in range(rings - 1):
        P = (VV @ P).tocsr()
        P.data[:] = 1.0
    return P


@pytest.mark.parametrize("rings", [2, 3, 4])
def test_the_int8_ring_matrices_are_the_float_ones_and_give_the_same_sums(rings):
    from congviz.core.curvature import _ring_matrix
    from congviz.core.surfaces import irregular_torus_mesh

    # a fan of 300 triangles around one vertex (more faces than an int8 counts) next to a torus
    n = 300
    fan_f = np.c_[np.full(n, n), np.arange(n), (np.arange(n) + 1) % n]
    torus = irregular_torus_mesh(800, seed=3)
    faces = np.r_[np.asarray(torus.faces), fan_f + torus.n_vertices]
    V = torus.n_vertices + n + 1
    ref = _float_ring_matrix(faces, V, rings)
    R = _ring_matrix(faces, V, rings)
    assert R.dtype == np.int8 and np.all(R.data == 1)
    assert np.array_equal(R.indptr, ref.indptr) and np.array_equal(R.indices, ref.indices)
    X = np.random.default_rng(rings).standard_normal((len(faces), 13))
    assert np.array_equal(R @ X, ref @ X)
    assert R[torus.n_vertices + n].nnz == n  # the fan's centre: all its faces, whatever the ring
