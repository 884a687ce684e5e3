"""Degenerate cases of :mod:`congviz.core.focal` reported right: umbilic tolerance,
version-1 Prop. 4.2 on the barycenter line, one Eq. 1 / Eq. 3 classification, trihedra of
near-umbilic faces, invalid normal lines, planar faces."""

from __future__ import annotations

import numpy as np

from congviz.core import focal as fc
from congviz.core.curvature import face_curvatures
from congviz.core.lab import make_normal
from congviz.core.optimize import optimize_normals
from congviz.core.surfaces import icosphere_mesh

ONE = np.array([[0, 1, 2]])


def _vertex_normals(V, F):
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N = np.zeros_like(V)
    for c in range(3):
        np.add.at(N, F[:, c], fn)
    return N / np.linalg.norm(N, axis=1, keepdims=True)


def test_exact_sphere_normals_are_umbilic_not_complex():
    m = icosphere_mesh(3, radius=2.0)
    E = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    c = face_curvatures(m.vertices, m.faces, E, 2)
    assert not c.complex_eigen.any()
    assert c.umbilic(1e-9).all()
    assert np.allclose(c.k1, -0.5, rtol=1e-12) and np.array_equal(c.k1, c.k2)
    fg = fc.face_geometry(m.vertices, m.faces, E, 7)
    assert not fg.complex_eigen and fg.umbilic
    assert not any("far from normal" in n for n in fg.notes)
    assert fg.trihedron_exists and fg.trihedron_orthogonality < 1e-9


def test_clearly_complex_faces_still_flagged():
    a = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    e = np.array([[0.0, 0, 1], [0, 0.3, 1], [-0.3, 0, 1]])  # a rotation: no real eigenvalues
    c = face_curvatures(a, ONE, e, 2)
    assert c.complex_eigen[0]


def test_version1_prop42_on_the_barycenter_line():
    rng = np.random.default_rng(5)
    for _ in range(5):
        a = rng.normal(size=(3, 3))
        n = np.cross(a[1] - a[0], a[2] - a[0])
        e = n / np.linalg.norm(n) + 0.3 * rng.normal(size=(3, 3))
        e = make_normal(a, e, 1).e
        curv = face_curvatures(a, ONE, e, 1)
        chk = fc.focal_distance_check(a, ONE, e, curv)  # version taken from the curvatures
        assert chk.curvature_error[0] < 1e-10
        assert np.allclose(1.0 / chk.measured[0], [curv.k1[0], curv.k2[0]], rtol=1e-10)
        # the face-normal line is the wrong line for version 1
        wrong = fc.focal_distance_check(a, ONE, e, curv, version=2)
        assert wrong.curvature_error[0] > 1e-6
        fg = fc.face_geometry(a, ONE, e, 0, version=1)
        assert fg.focal_distances["line"] == "barycenter"
        assert fg.focal_distances["curvature_error"] < 1e-10


def test_eq1_and_eq3_classify_alike_on_near_umbilic_faces():
    m = icosphere_mesh(4)
    V, F = m.vertices, m.faces
    E = optimize_normals(V, F, _vertex_normals(V, F), version=2).normals
    a, e = V[F], E[F]
    for u, v in ((fc.normal_line(a, e).u, fc.normal_line(a, e).v), (np.full(len(F), 1 / 3), np.full(len(F), 1 / 3))):
        k3 = fc.focal_points(a, e, u, v).kind
        k1 = fc.torsal_directions(a, e, u, v).kind
        assert np.array_equal(k1 == fc.HYPERBOLIC, k3 == fc.HYPERBOLIC)
        assert np.array_equal(k1 == fc.ELLIPTIC, k3 == fc.ELLIPTIC)
        # a double focal point is a single torsal direction or an umbilic line (all directions)
        assert np.all(np.isin(k1[k3 == fc.PARABOLIC], [fc.PARABOLIC, fc.DEGENERATE]))
    # trihedra: "exists" only where the reported planes really are orthogonal
    for f in range(0, len(F), 40):
        fg = fc.face_geometry(V, F, E, f)
        if fg.trihedron_exists:
            assert fg.trihedron_orthogonality <= fc.TRIHEDRON_TOL


def test_focal_distance_check_invalid_normal_line_is_nan():
    a = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    e = np.array([[1.0, 0, 0], [1, 0.1, 0], [1, 0, 0.1]])  # e(u, v) = (1, 0.1u, 0.1v) is never ∥ (0, 0, 1)
    assert not bool(fc.normal_line(a, e).valid)
    chk = fc.focal_distance_check(a, ONE, e)
    assert np.all(np.isnan(chk.measured)) and np.all(np.isnan(chk.distance))
    assert np.isnan(chk.curvature_error[0])


def test_planar_face_with_constant_normals_both_at_infinity():
    a = np.array([[0.0, 0, 0], [1, 0, 0], [0.3, 0.8, 0]])
    e = np.tile([0.0, 0.0, 1.0], (3, 1))
    fg = fc.face_geometry(a, ONE, e, 0)
    assert fg.parabolic
    assert any("both focal points are at infinity" in n for n in fg.notes)
    assert not any("one focal point" in n for n in fg.notes)
    assert all(np.isinf(x) for x in fg.focal_distances["expected"])
