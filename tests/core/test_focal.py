"""Focal geometry of one face's congruence: Props. 3.2, 3.3, 4.2, Eqs. 1, 3, 8-10, Fig. 2, 5, 6."""

from __future__ import annotations

import json

import numpy as np
import pytest

from congviz.core import focal as fc
from congviz.core.curvature import face_curvatures
from congviz.core.focal.orthogonal import _beta_stats
from congviz.core.normality import face_normality_residuals
from congviz.core.vec import plane_basis as _plane_basis
from congviz.scene import focal_samplers as fs

ONE = np.array([[0, 1, 2]])


# ----------------------------------------------------------------------------------- constructions
def random_rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1
    return Q


def adapted_face(rng, k1=None, k2=None):
    """A version-2-normal face from the adapted parametrisation (8), then a random rigid motion.

    Returns ``a, e, (κ1, κ2, a, b)`` with the triangle at random points of P_0.
    """
    if k1 is None:
        k1, k2 = rng.uniform(-2, 2, 2)
    A, B = rng.uniform(-1, 1, 2)
    while True:
        uv = rng.uniform(-0.4, 0.4, (3, 2))
        cr = (uv[1, 0] - uv[0, 0]) * (uv[2, 1] - uv[0, 1]) - (uv[1, 1] - uv[0, 1]) * (uv[2, 0] - uv[0, 0])
        if abs(cr) > 0.05:
            break
    if cr < 0:  # counter-clockwise seen from +z (the normal side)
        uv = uv[[0, 2, 1]]
    a = np.c_[uv, np.zeros(3)]
    e = np.c_[-k1 * uv[:, 0], -k2 * uv[:, 1], A * uv[:, 0] + B * uv[:, 1] + 1]
    Q = random_rotation(rng)
    t = rng.normal(size=3)
    return a @ Q.T + t, e @ Q.T, (k1, k2, A, B)


def projected_face(rng):
    """Random a's and e's, e projected onto the hyperplane of Eq. 7* (one linear equation)."""
    a = rng.normal(size=(3, 3))
    n = np.cross(a[1] - a[0], a[2] - a[0])
    n /= np.linalg.norm(n)
    e = n + 0.4 * rng.normal(size=(3, 3))
    G = np.stack([a[2] - a[1], a[0] - a[2], a[1] - a[0]])  # coefficients of e_i in Eq. 7*
    e = e - (np.sum(G * e) / np.sum(G * G)) * G
    return a, e


def normal_faces(seed, count=8):
    rng = np.random.default_rng(seed)
    out = []
    for q in range(count):
        if q % 2:
            out.append(projected_face(rng))
        else:
            out.append(adapted_face(rng)[:2])
    return out


def _subdivide(v, f):
    edges: dict = {}
    verts = list(v)
    newf = []

    def mid(i, j):
        key = (min(i, j), max(i, j))
        if key not in edges:
            m = verts[i] + verts[j]
            verts.append(m / np.linalg.norm(m))
            edges[key] = len(verts) - 1
        return edges[key]

    for i, j, k in f:
        a, b, c = mid(i, j), mid(j, k), mid(k, i)
        newf += [[i, a, c], [j, b, a], [k, c, b], [a, b, c]]
    return np.array(verts), np.array(newf)


def icosphere(subdivisions=2, radius=1.0):
    t = (1 + 5**0.5) / 2
    v = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float,
    )  # fmt: skip
    f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
         [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
    )  # fmt: skip
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(subdivisions):
        v, f = _subdivide(v, f)
    return radius * v, f


def cylinder(nu=24, nv=5, r=1.5, height=2.0):
    th = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    z = np.linspace(-height / 2, height / 2, nv)
    TH, Z = np.meshgrid(th, z, indexing="ij")
    V = np.c_[r * np.cos(TH).ravel(), r * np.sin(TH).ravel(), Z.ravel()]
    E = np.c_[np.cos(TH).ravel(), np.sin(TH).ravel(), np.zeros(V.shape[0])]

    def idx(i, j):
        return (i % nu) * nv + j

    F = []
    for i in range(nu):
        for j in range(nv - 1):
            F += [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)], [idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]]
    return V, np.array(F), E


def _parallel(x, y):
    x = x / np.linalg.norm(x)
    y = y / np.linalg.norm(y)
    return np.linalg.norm(np.cross(x, y))


# ----------------------------------------------------------------------------------------- tests
def test_constructions_are_version2_normal():
    for a, e in normal_faces(0):
        assert abs(face_normality_residuals(a, ONE, e, 2)[0]) < 1e-12


def test_adapted_frame_recovers_eq8_parameters():
    rng = np.random.default_rng(1)
    for _ in range(5):
        a, e, (k1, k2, A, B) = adapted_face(rng)
        fr = fc.adapted_frame(a, e)
        assert fr is not None and fr.asymmetry < 1e-12
        assert np.isclose(fr.scale, 1.0)
        (ka, kb), (aa, bb) = (fr.kappa1, fr.kappa2), (fr.a, fr.b)
        if k1 < k2:  # the frame orders κ1 ≥ κ2; then t2 = n × t1 may flip the sign of b
            k1, k2, A, B = k2, k1, B, A
        assert np.allclose([ka, kb], [k1, k2], atol=1e-10)
        assert np.isclose(abs(aa), abs(A), atol=1e-10) and np.isclose(abs(bb), abs(B), atol=1e-10)
        c = face_curvatures(a, ONE, e, 2)
        assert np.allclose([c.k1[0], c.k2[0]], [k1, k2], atol=1e-10)


@pytest.mark.parametrize("seed", [2, 3])
def test_prop32_principal_trihedra_orthogonal(seed):
    """Prop. 3.2: for several λ, P_λ and the focal planes of N_λ are mutually orthogonal."""
    for a, e in normal_faces(seed):
        S = float(fc.face_parametrization(a, e).lam_scale)
        for lam in S * np.array([-0.7, -0.25, 0.0, 0.1, 0.4, 0.9]):
            tri = fc.principal_trihedron(a, e, lam)
            assert tri.valid
            assert tri.orthogonality < 1e-8
            # N_λ is orthogonal to P_λ and passes through the apex
            assert _parallel(tri.line_direction, fc.plane_normal(a, e, lam)) < 1e-9
            n = tri.plane_normals[0]
            assert abs(n @ (tri.apex - fc.plane_vertices(a, e, lam)[0])) < 1e-9


def test_non_normal_face_has_no_principal_trihedron():
    rng = np.random.default_rng(4)
    found = 0
    for _ in range(20):
        a, e = projected_face(rng)
        e2 = e + 0.03 * rng.normal(size=(3, 3))
        fg = fc.face_geometry(a, ONE, e2, 0)
        assert not fg.trihedron_exists
        assert fg.eq6_relative > 1e-4
        assert any("no principal trihedron" in s for s in fg.notes)
        if np.isfinite(fg.trihedron_orthogonality):
            assert fg.trihedron_orthogonality > 1e-5
            found += 1
    assert found > 5


@pytest.mark.parametrize("seed", [5, 6])
def test_prop33_apex_moves_on_a_straight_line(seed):
    for a, e in normal_faces(seed):
        al = fc.apex_line(a, e)
        assert al is not None and al.straightness < 1e-8
        fr = fc.adapted_frame(a, e)
        d_eq10 = fr.axes.T @ np.array([fr.kappa2 * fr.a, fr.kappa1 * fr.b, fr.kappa1 * fr.kappa2])
        assert _parallel(al.direction, d_eq10) < 1e-8
        # the line passes through the foot of the normal line (c_0)
        assert np.linalg.norm(np.cross(al.point - fr.origin, al.direction)) < 1e-9


def test_eq9_eq10_in_the_adapted_frame():
    """Apex c_λ (Eq. 10) and N_λ ∩ P_0 (Eq. 9) from the general 3×3 solve match the closed forms."""
    rng = np.random.default_rng(7)
    for _ in range(4):
        a, e, _ = adapted_face(rng)
        fr = fc.adapted_frame(a, e)
        for lt in (-0.6, -0.2, 0.3, 0.8):  # adapted λ̃ = s λ
            lam = lt / fr.scale
            c, ok = fc.apex(a, e, lam)
            assert ok
            assert np.allclose(fr.to_local(c), fr.apex(lt), atol=1e-9)
            nl = fc.normal_line(a, e, fc.plane_normal(a, e, lam))
            assert np.allclose(fr.to_local(nl.foot)[:2], fr.conic_uv(lt), atol=1e-9)
        lams, pts, ok, segs = fs.normals_conic(a, e, n_samples=60)
        y = fr.to_local(pts[ok])
        assert np.abs(y[:, 2]).max() < 1e-9  # in P_0
        assert segs  # something to draw


@pytest.mark.parametrize("seed", [8, 9])
def test_prop42_focal_points_at_inverse_principal_curvatures(seed):
    faces = normal_faces(seed, 10)
    a = np.concatenate([f[0] for f in faces])
    e = np.concatenate([f[1] for f in faces])
    F = np.arange(len(a)).reshape(-1, 3)
    curv = face_curvatures(a, F, e, 2)
    chk = fc.focal_distance_check(a, F, e, curv)
    assert np.all(chk.normal_line.valid)
    assert np.allclose(chk.measured, 1.0 / np.c_[curv.k1, curv.k2], rtol=1e-8)
    assert chk.curvature_error.max() < 1e-8
    # distance from the face plane = λ <e(u0,v0), n>
    s = np.einsum("ij,ij->i", chk.normal_line.direction, curv.normal)
    assert np.allclose(chk.distance, chk.measured * s[:, None])
    for fi in range(3):
        fg = fc.face_geometry(a, F, e, fi)
        fd = fg.focal_distances
        assert np.allclose(fd["measured"], fd["expected"], rtol=1e-8)
        assert fg.trihedron_exists and fg.trihedron_orthogonality < 1e-8


def test_torsal_directions_on_normal_line_are_principal_directions():
    for a, e in normal_faces(10):
        c = face_curvatures(a, ONE, e, 2)
        nl = fc.normal_line(a, e)
        td = fc.torsal_directions(a, e, nl.u, nl.v)
        assert td.kind == fc.HYPERBOLIC
        assert _parallel(td.tangents[0], c.dir1[0]) < 1e-7
        assert _parallel(td.tangents[1], c.dir2[0]) < 1e-7
        assert np.allclose(td.curvature, [c.k1[0], c.k2[0]], rtol=1e-8)
        # torsal planes contain the line
        assert np.abs(td.plane_normals @ nl.direction).max() < 1e-9


def test_eq1_and_eq3_classify_lines_alike():
    rng = np.random.default_rng(11)
    a = rng.normal(size=(40, 3, 3))
    e = np.array([0, 0, 1.0]) + 0.6 * rng.normal(size=(40, 3, 3))
    u, v = rng.uniform(0, 0.5, (2, 40))
    M = fc.torsal_matrix(a, e, u, v)
    c2, c1, c0 = fc.focal_coefficients(a, e, u, v)
    assert np.allclose(-4 * np.linalg.det(M), c1 * c1 - 4 * c2 * c0, rtol=1e-8, atol=1e-12)
    td = fc.torsal_directions(a, e, u, v)
    fp = fc.focal_points(a, e, u, v)
    assert np.array_equal(td.kind, fp.kind)
    assert {fc.HYPERBOLIC, fc.ELLIPTIC} <= set(np.unique(fp.kind))
    # real focal points solve Eq. 3; torsal directions solve Eq. 1
    lam = np.where(fp.finite, fp.lam, 0.0)
    val = c2[:, None] * lam**2 + c1[:, None] * lam + c0[:, None]
    assert np.abs(np.where(fp.finite, val, 0.0)).max() < 1e-9
    q = np.einsum("fki,fij,fkj->fk", td.uv, M, td.uv)
    assert np.abs(np.where(td.real, q, 0.0)).max() < 1e-9
    assert not np.isnan(fp.lam[fp.real]).any()
    assert np.isnan(fp.lam[~fp.real]).all()


def test_focal_quadratic_degenerate_cases():
    c2 = np.array([0.0, 1.0, 1.0, 0.0, 1.0])
    c1 = np.array([1.0, 0.0, 2.0, 0.0, -3.0])
    c0 = np.array([2.0, 1.0, 1.0, 0.0, 2.0])
    lam, real, kind = fc.solve_focal_quadratic(c2, c1, c0)
    assert lam[0, 0] == -2.0 and np.isinf(lam[0, 1]) and kind[0] == fc.HYPERBOLIC  # c2 = 0: one at infinity
    assert kind[1] == fc.ELLIPTIC and not real[1].any()
    assert kind[2] == fc.PARABOLIC and np.allclose(lam[2], [-1, -1])
    assert kind[3] == fc.DEGENERATE and not real[3].any()
    assert np.allclose(lam[4], [1, 2])


def test_sphere_congruence_focal_points_at_center():
    R = 2.5
    V, F = icosphere(2, R)
    E = V / R  # exact: every face is normal, all lines pass through the center
    assert np.abs(face_normality_residuals(V, F, E, 2)).max() < 1e-12
    chk = fc.focal_distance_check(V, F, E)
    assert np.allclose(chk.measured, -R) and np.allclose(chk.expected, -R)
    a, e = V[F], E[F]
    nl = fc.normal_line(a, e)
    for fr in (fc.focal_points(a, e, nl.u, nl.v), fc.barycenter_focal_points(a, e)):
        assert np.all(fr.finite)
        assert np.abs(fr.points).max() < 1e-9
        assert np.all(fr.kind == fc.PARABOLIC)  # double focal point
    fg = fc.face_geometry(V, F, E, 17)
    assert fg.umbilic and not fg.parabolic and fg.trihedron_exists
    assert fg.torsal_kind == "degenerate"
    assert np.allclose(fg.H, -1 / R) and np.allclose(fg.K, 1 / R**2)
    assert all(np.linalg.norm(p) < 1e-9 for _, p in fg.focal_points)
    assert fs.monge_cone(a[17], e[17]).degenerate
    json.dumps(fg.to_dict())


def test_cylinder_one_focal_point_at_infinity_other_on_axis():
    V, F, E = cylinder()
    chk = fc.focal_distance_check(V, F, E)
    assert np.all(np.isinf(chk.expected[:, 0])) and np.allclose(chk.expected[:, 1], -1.5)
    assert np.all(np.isinf(chk.measured[:, 0])) and np.allclose(chk.measured[:, 1], -1.5)
    for fi in (0, 7, 30):
        fg = fc.face_geometry(V, F, E, fi)
        assert fg.parabolic and fg.e_dependent and not fg.normal_line_unique
        fin = [p for lam, p in fg.focal_points if np.isfinite(lam)]
        inf = [lam for lam, p in fg.focal_points if p is None]
        assert len(fin) == 1 and len(inf) == 1 and np.isinf(inf[0])
        assert np.hypot(fin[0][0], fin[0][1]) < 1e-9  # on the axis
        d = fg.to_dict()
        s = json.dumps(d)
        assert "NaN" not in s and "Infinity" not in s
        assert d["focal_points"][1] == {"lambda": None, "at_infinity": True, "point": None}
        assert d["focal_distances"]["expected"][0] is None


def test_monge_cone_equation_and_footnote():
    rng = np.random.default_rng(12)
    for _ in range(4):
        a, e, _ = adapted_face(rng)
        fr = fc.adapted_frame(a, e)
        mc = fs.monge_cone(a, e, n_rulings=50)
        assert not mc.degenerate
        assert np.abs(mc.equation(mc.rulings)).max() < 1e-10
        grid = mc.surface(np.zeros(3), 1.0, n_s=5).reshape(-1, 3)
        grid = grid[np.linalg.norm(grid, axis=1) > 1e-6]
        assert np.abs(mc.equation(grid)).max() < 1e-10
        # tangent planes n_λ · x = 0 contain their rulings; normals satisfy the footnote equation
        assert np.abs(np.einsum("ij,ij->i", mc.rulings, mc.plane_normals)).max() < 1e-10
        assert np.abs(fr.footnote(fr.to_local_dir(mc.plane_normals))).max() < 1e-9
        assert np.abs(mc.polar_equation(mc.plane_normals)).max() < 1e-9
        # Monge property: every principal trihedron, moved to the origin, is circumscribed
        for lam in (-0.3, 0.2, 0.6):
            tri = fc.principal_trihedron(a, e, lam)
            assert np.abs(fr.footnote(fr.to_local_dir(tri.plane_normals))).max() < 1e-9
        # a random plane is not tangent
        assert abs(fr.footnote(np.array([0.3, -0.5, 0.81]))) > 1e-3


def test_focal_surface_regression_curve_and_parabola():
    rng = np.random.default_rng(13)
    a, e = projected_face(rng)
    lams = np.linspace(-1, 1, 9)
    r, t, ok = fs.regression_curve(a, e, lams)
    assert ok.all()
    n = fc.plane_normal(a, e, lams)
    base = fc.plane_vertices(a, e, lams)[:, 0]
    assert np.abs(np.einsum("ij,ij->i", n, r - base)).max() < 1e-9  # T_λ ∈ P_λ
    assert np.abs(np.diff(r, 4, axis=0)).max() < 1e-8  # a cubic polynomial curve
    h = 1e-5
    dr = (fs.regression_curve(a, e, lams + h)[0] - fs.regression_curve(a, e, lams - h)[0]) / (2 * h)
    assert max(_parallel(x, y) for x, y in zip(dr, t, strict=True)) < 1e-5
    grid, okg = fs.focal_surface(a, e, lams=lams, n_s=5)
    assert grid.shape == (9, 5, 3) and okg.all()
    # the regression parabola of P_λ lies in P_λ and is a parabola
    lam = 0.3
    x, okp, segs = fs.regression_parabola(a, e, lam, n_samples=80)
    nn = fc.plane_normal(a, e, lam)
    p0 = fc.plane_vertices(a, e, lam)[0]
    X = x[okp] - p0
    assert np.abs(X @ nn).max() / np.linalg.norm(nn) < 1e-8
    t1, t2 = _plane_basis(nn)
    X = X[np.linalg.norm(X, axis=1) < 20]
    u, v = X @ t1, X @ t2
    M = np.c_[u * u, u * v, v * v, u, v, np.ones_like(u)]
    _, sv, Vt = np.linalg.svd(M / np.linalg.norm(M, axis=0))
    assert sv[-1] < 1e-9 * sv[0]
    c = Vt[-1] / np.linalg.norm(M, axis=0)
    A, B, C = c[0], c[1], c[2]
    assert abs(B * B - 4 * A * C) < 1e-6 * (B * B + 4 * abs(A * C))
    assert segs


def test_orthogonal_mesh_recovers_perturbed_sphere():
    V, F = icosphere(2, 1.0)
    E = V.copy()
    om0 = fc.orthogonal_mesh(V, F, E)
    # e = a/R is not orthogonal to the faces at their barycenters (non-equilateral faces), the
    # offsets reduce beta a bit
    assert om0.stats["mean"] <= _beta_stats(om0.beta_before)["mean"]
    assert np.abs(om0.lam).max() < 0.05 and abs(om0.lam.sum()) < 1e-9
    rng = np.random.default_rng(14)
    d = 0.03 * rng.normal(size=len(V))
    om = fc.orthogonal_mesh(V + d[:, None] * E, F, E)
    assert _beta_stats(om.beta_before)["max"] > 10
    assert om.stats["max"] < om0.stats["max"] + 1e-3
    assert abs(om.stats["median"] - om0.stats["median"]) < 1e-3
    shift = om.lam + d - om0.lam
    assert np.ptp(shift) < 1e-3  # recovered up to a constant offset
    assert set(om.stats) == {"max", "mean", "median"}


def test_face_geometry_dict_and_errors():
    a, e = projected_face(np.random.default_rng(15))
    fg = fc.face_geometry(a, ONE, e, 0)
    d = json.loads(json.dumps(fg.to_dict()))
    for key in ("H", "K", "k1", "k2", "dir1", "dir2", "beta", "residual", "focal_points", "focal_distances",
                "torsal_directions", "trihedron_orthogonality", "apex_line", "umbilic", "parabolic"):  # fmt: skip
        assert key in d
    assert len(d["focal_points"]) == 2 and len(d["torsal_directions"]) == 2
    assert d["apex_line"]["direction"] is not None
    fg1 = fc.face_geometry(a, ONE, e, 0, version=1)
    assert [lam for lam, _ in fg1.focal_points] == [lam for lam, _ in fg1.focal_points_barycenter]
    assert [lam for lam, _ in fg.focal_points] == [lam for lam, _ in fg.focal_points_normal]
    with pytest.raises(IndexError):
        fc.face_geometry(a, ONE, e, 1)
    with pytest.raises(ValueError):
        fc.face_geometry(a, ONE, e, 0, version=4)


def test_planes_and_offsets():
    a, e = projected_face(np.random.default_rng(16))
    P = fc.plane_vertices(a, e, [0.0, 0.5])
    assert np.allclose(P[0], a) and np.allclose(P[1], a + 0.5 * e)
    pt, n = fc.plane(a, e, 0.5)
    assert np.allclose(pt, P[1].mean(axis=0)) and np.isclose(np.linalg.norm(n), 1)
    assert np.abs((P[1] - pt) @ n).max() < 1e-12
    assert np.allclose(fc.offset_vertices(a, e, 0.5), P[1])
    A0, A1, A2 = fc.plane_normal_coefficients(a, e)
    assert np.allclose(fc.plane_normal(a, e, 0.7), A0 + 0.7 * A1 + 0.49 * A2)


def test_face_geometry_to_dict_is_generated_from_the_fields():
    """to_dict = asdict + one cleaning rule: every field is there (two renamed), nothing needs cleaning again."""
    import dataclasses

    a, e = projected_face(np.random.default_rng(21))
    fg = fc.face_geometry(a, ONE, e, 0)
    d = fg.to_dict()
    names = {f.name for f in dataclasses.fields(fg)}
    assert set(d) == (names - {"face_index"}) | {"face"}
    assert fc.jsonable(d) == d  # already clean: the CLI can print it as it is
    assert json.loads(json.dumps(d, allow_nan=False)) == d
    assert d["trihedron"]["lambda"] == fg.trihedron.lam and d["apex_line"]["direction"] == list(fg.apex_line.direction)
    lam, point = fg.focal_points[0]  # focal points and the apex line still unpack as tuples
    assert d["focal_points"][0] == {"lambda": lam, "point": list(point), "at_infinity": False}
    assert fc.jsonable(np.array([1.0, np.nan])) is None and fc.jsonable(np.inf) is None
    assert fc.jsonable(fc.LineKind.PARABOLIC) == 1 and type(fc.jsonable(np.int64(3))) is int


def test_fast_cross_norm_and_plane_basis_are_numpys_to_the_bit():
    """The lab's drag frames call these few-vector helpers hundreds of times: their cheaper forms
    must give exactly numpy's numbers (np.cross, np.linalg.norm, linalg.tangent_bases)."""
    from congviz.core.linalg import tangent_bases
    from congviz.core.vec import cross as _cross
    from congviz.core.vec import norm as _norm

    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(7, 5, 3)), rng.normal(size=(5, 3))
    assert np.array_equal(_cross(x, y), np.cross(x, y))  # broadcast
    assert np.array_equal(_cross(x[0, 0], y[1]), np.cross(x[0, 0], y[1]))  # one pair
    assert np.array_equal(_cross(x[0, 0], y), np.cross(x[0, 0], y))
    assert np.array_equal(_cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0])
    assert np.array_equal(_norm(x), np.linalg.norm(x, axis=-1))
    assert _norm(x[0, 0]) == np.linalg.norm(x[0, 0])
    n = rng.normal(size=(40, 3))
    n[3] = [0.95, 0.1, 0.0]  # |n̂_x| > 0.9: the other helper axis
    t1, t2 = _plane_basis(n)
    T = tangent_bases(n)
    assert np.array_equal(t1, T[:, 0]) and np.array_equal(t2, T[:, 1])
    t1b, t2b = _plane_basis(n.reshape(4, 10, 3))  # leading axes kept
    assert np.array_equal(t1b.reshape(-1, 3), t1) and np.array_equal(t2b.reshape(-1, 3), t2)


def test_apex_line_point_is_the_apex_of_the_face_plane():
    """apex_line batches its samples and c_0 into one apex call: the point is still c_0 and the
    samples are the apices at their λ."""
    a, e = normal_faces(11)[0]  # a normal face: c_0 lies on the fitted line
    al = fc.apex_line(a, e)
    c0, ok0 = fc.apex(a, e, 0.0)
    assert bool(ok0)
    assert np.linalg.norm(al.point - c0) < 1e-9
    pts, ok = fc.apex(a, e, al.lams)
    assert np.all(ok) and np.array_equal(pts, al.samples)
