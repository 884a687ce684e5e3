"""Tests of the comparison estimators (jet fitting, normal cycles) against analytic curvatures.

Errors are relative RMS over vertices away from boundaries, ``rms(est − true) / max|true|``, as in
docs/accuracy.md. Signs follow docs/conventions.md (outward sphere: ``H = −1/R``, ``K = 1/R²``).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from congviz.core.curvature import FaceCurvatures
from congviz.core.estimators import (
    VertexCurvatures,
    estimate_face_curvatures,
    jet_fit_curvatures,
    normal_cycle_curvatures,
    ring_matrix,
    vertex_to_face,
)
from congviz.core.mesh import TriMesh

# ------------------------------------------------------------------------------------ analytic meshes


def _orient_outward(v, f):
    """Flip the winding if the signed volume is negative (closed meshes)."""
    c = v[f]
    vol = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum()
    return f if vol > 0 else f[:, ::-1].copy()


def sphere_mesh(subdivisions: int, radius: float = 1.0) -> TriMesh:
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    v = np.asarray(s.vertices, dtype=float)
    return TriMesh(v, _orient_outward(v, np.asarray(s.faces)))


def ellipsoid_mesh(subdivisions: int, axes=(1.0, 0.75, 0.5)) -> TriMesh:
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = np.asarray(s.vertices, dtype=float) * np.asarray(axes)
    return TriMesh(v, _orient_outward(v, np.asarray(s.faces)))


def _grid_faces(nu: int, nv: int, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Two triangles per grid quad, counter-clockwise in the (u, v) parameter plane."""
    iu = np.arange(nu if wrap_u else nu - 1)
    jv = np.arange(nv if wrap_v else nv - 1)
    I, J = np.meshgrid(iu, jv, indexing="ij")
    I, J = I.ravel(), J.ravel()

    def vid(i, j):
        return (i % nu) * nv + (j % nv)

    a, b, c, d = vid(I, J), vid(I + 1, J), vid(I + 1, J + 1), vid(I, J + 1)
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def torus_mesh(nu: int, nv: int, R: float = 1.0, r: float = 0.4):
    """Torus ``((R + r cos v) cos u, (R + r cos v) sin u, r sin v)``, outward, and its (u, v) per vertex."""
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    U, Vv = np.meshgrid(u, v, indexing="ij")
    U, Vv = U.ravel(), Vv.ravel()
    pts = np.stack([(R + r * np.cos(Vv)) * np.cos(U), (R + r * np.cos(Vv)) * np.sin(U), r * np.sin(Vv)], 1)
    f = _orient_outward(pts, _grid_faces(nu, nv, True, True))
    return TriMesh(pts, f), U, Vv


def torus_truth(v, R: float = 1.0, r: float = 0.4):
    """docs/conventions.md signs: tube circle ``−1/r`` (along v, meridians), parallel ``−cos v/(R + r cos v)``."""
    k_par = -np.cos(v) / (R + r * np.cos(v))
    k_mer = -np.ones_like(v) / r
    return 0.5 * (k_par + k_mer), k_par * k_mer


def saddle_mesh(n: int, half: float = 1.0):
    """``z = (x² − y²)/2`` on ``[−half, half]²``, an ``n×n`` grid, normals upward (winding)."""
    x = np.linspace(-half, half, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    X, Y = X.ravel(), Y.ravel()
    pts = np.stack([X, Y, 0.5 * (X * X - Y * Y)], 1)
    f = _grid_faces(n, n, False, False)
    return TriMesh(pts, f)


def saddle_truth(p):
    x, y = p[:, 0], p[:, 1]
    fx, fy, fxx, fyy = x, -y, 1.0, -1.0
    W2 = 1 + fx * fx + fy * fy
    H = ((1 + fy * fy) * fxx + (1 + fx * fx) * fyy) / (2 * W2**1.5)
    K = (fxx * fyy) / W2**2
    return H, K


def ellipsoid_truth(p, axes=(1.0, 0.75, 0.5)):
    """Implicit ``Σ x_i²/a_i² = 1``: ``H = −(|g|² tr Hs − gᵀ Hs g)/(2|g|³)``, ``K = gᵀ adj(Hs) g/|g|⁴``."""
    a2 = np.asarray(axes) ** 2
    g = 2 * p / a2
    hs = 2 / a2
    g2 = (g * g).sum(1)
    H = -(g2 * hs.sum() - (g * g * hs).sum(1)) / (2 * g2**1.5)
    adj = np.array([hs[1] * hs[2], hs[0] * hs[2], hs[0] * hs[1]])
    K = (g * g * adj).sum(1) / g2**2
    return H, K


def rel_rms(est, true, mask=None):
    if mask is not None:
        est, true = est[mask], true[mask]
    return float(np.sqrt(np.mean((est - true) ** 2)) / np.max(np.abs(true)))


def surface_case(name: str, level: int):
    """``(mesh, H_true, K_true, eval_mask)`` at resolution level 0 (coarse) or 1 (fine)."""
    if name == "sphere":
        m = sphere_mesh(3 + level)
        n = m.n_vertices
        return m, -np.ones(n), np.ones(n), np.ones(n, dtype=bool)
    if name == "ellipsoid":
        m = ellipsoid_mesh(3 + level)
        H, K = ellipsoid_truth(m.vertices)
        return m, H, K, np.ones(m.n_vertices, dtype=bool)
    if name == "torus":
        nu, nv = [(64, 32), (128, 64)][level]
        m, _, v = torus_mesh(nu, nv)
        H, K = torus_truth(v)
        return m, H, K, np.ones(m.n_vertices, dtype=bool)
    if name == "saddle":
        m = saddle_mesh([41, 81][level])
        H, K = saddle_truth(m.vertices)
        inner = np.all(np.abs(m.vertices[:, :2]) <= 0.7, axis=1)
        return m, H, K, inner
    raise ValueError(name)


def _random_rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _jittered_ellipsoid(seed: int = 0) -> TriMesh:
    """Ellipsoid with a tiny vertex jitter: breaks the distance ties of the icosphere's kNN."""
    m = ellipsoid_mesh(3)
    rng = np.random.default_rng(seed)
    return m.with_vertices(m.vertices + 1e-3 * m.mean_edge_length * rng.normal(size=m.vertices.shape))


def _estimate(method: str, mesh: TriMesh) -> VertexCurvatures:
    return jet_fit_curvatures(mesh) if method == "jet" else normal_cycle_curvatures(mesh)


# ------------------------------------------------------------------------------------ accuracy

# Measured relative RMS errors (percent) at the two resolutions of ``surface_case``
# (sphere/ellipsoid: icosphere 3 / 4 subdivisions = 1280 / 5120 faces; torus 64×32 / 128×64 grid =
# 4096 / 16384 faces; saddle 41² / 81² grid, vertices with |x|, |y| <= 0.7), defaults
# (jet: 24 nearest neighbours, degree 3, PCA frame; normal cycles: 2 rings):
#   method  surface     H coarse / fine     K coarse / fine
#   jet     sphere      3.83 / 0.92         7.81 / 1.84
#   jet     ellipsoid   4.13 / 1.05         4.87 / 1.22
#   jet     torus       6.39 / 1.52         4.04 / 0.96
#   jet     saddle      0.25 / 0.068        0.091 / 0.023
#   nc      sphere      3.05 / 0.80         6.00 / 1.60
#   nc      ellipsoid   4.54 / 1.26         7.00 / 2.07
#   nc      torus       2.66 / 0.72         7.39 / 1.99
#   nc      saddle      0.90 / 0.23         1.34 / 0.34
# Tolerances below are these with a 1.5× margin; both methods converge like h² (the error drops
# about 4× per halving of the edge length), asserted as "fine < 0.4 × coarse".
TOLERANCES = {
    ("jet", "sphere"): ((3.83, 0.92), (7.81, 1.84)),
    ("jet", "ellipsoid"): ((4.13, 1.05), (4.87, 1.22)),
    ("jet", "torus"): ((6.39, 1.52), (4.04, 0.96)),
    ("jet", "saddle"): ((0.25, 0.068), (0.091, 0.023)),
    ("normal-cycles", "sphere"): ((3.05, 0.80), (6.00, 1.60)),
    ("normal-cycles", "ellipsoid"): ((4.54, 1.26), (7.00, 2.07)),
    ("normal-cycles", "torus"): ((2.66, 0.72), (7.39, 1.99)),
    ("normal-cycles", "saddle"): ((0.90, 0.23), (1.34, 0.34)),
}


@pytest.mark.parametrize("method,surface", sorted(TOLERANCES))
def test_accuracy_and_convergence(method, surface):
    (h_tol, k_tol) = TOLERANCES[(method, surface)]
    errs = []
    for level in (0, 1):
        mesh, H, K, mask = surface_case(surface, level)
        vc = _estimate(method, mesh)
        eh, ek = 100 * rel_rms(vc.H, H, mask), 100 * rel_rms(vc.K, K, mask)
        print(f"{method} {surface} level {level} ({mesh.n_faces} faces): H {eh:.3f}%  K {ek:.3f}%")
        assert eh <= 1.5 * h_tol[level]
        assert ek <= 1.5 * k_tol[level]
        errs.append((eh, ek))
    assert errs[1][0] < 0.4 * errs[0][0]
    assert errs[1][1] < 0.4 * errs[0][1]


def test_jet_ring_neighbourhood_and_degree():
    mesh, H, K, mask = surface_case("torus", 0)
    vc = jet_fit_curvatures(mesh, ring=2)
    assert 100 * rel_rms(vc.H, H) < 5.7  # measured 3.80
    assert 100 * rel_rms(vc.K, K) < 3.7  # measured 2.46
    # A 1-ring has ~7 vertices, fewer than the 10 cubic coefficients: falls back to nearest neighbours.
    vc1 = jet_fit_curvatures(mesh, ring=1)
    assert np.all(np.isfinite(vc1.H))
    # Degree 4 on the same neighbourhoods is still consistent.
    vc4 = jet_fit_curvatures(mesh, k_neighbors=30, degree=4)
    assert 100 * rel_rms(vc4.H, H) < 10.0


def test_ring_matrix():
    mesh = sphere_mesh(1)
    R1 = ring_matrix(mesh, 1).toarray()
    A = mesh.vertex_adjacency.toarray() > 0
    np.testing.assert_array_equal(R1 > 0, A | np.eye(mesh.n_vertices, dtype=bool))
    R2 = ring_matrix(mesh, 2).toarray() > 0
    np.testing.assert_array_equal(R2, (R1 @ R1) > 0)


# ------------------------------------------------------------------------------------ signs, frames


@pytest.mark.parametrize("method", ["jet", "normal-cycles"])
def test_sphere_sign_convention(method):
    R = 2.0
    mesh = sphere_mesh(4, radius=R)
    vc = _estimate(method, mesh)
    assert np.all(vc.H < 0) and np.all(vc.K > 0)
    np.testing.assert_allclose(vc.H, -1 / R, rtol=0.02)
    np.testing.assert_allclose(vc.K, 1 / R**2, rtol=0.04)
    assert np.all(vc.k1 >= vc.k2)
    np.testing.assert_allclose(vc.k1 + vc.k2, 2 * vc.H, atol=1e-12)
    outward = mesh.vertices / R
    assert np.all(np.einsum("ij,ij->i", vc.normal, outward) > 0.999)
    # Reversed winding: normals inward, H flips, K stays.
    flipped = TriMesh(mesh.vertices, mesh.faces[:, ::-1])
    vf = _estimate(method, flipped)
    np.testing.assert_allclose(vf.H, -vc.H, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(vf.K, vc.K, rtol=1e-6, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", vf.normal, outward) < -0.999)


@pytest.mark.parametrize("method", ["jet", "normal-cycles"])
def test_frames_are_orthonormal(method):
    mesh, *_ = surface_case("ellipsoid", 0)
    vc = _estimate(method, mesh)
    for a in (vc.dir1, vc.dir2, vc.normal):
        np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-12)
    for a, b in ((vc.dir1, vc.dir2), (vc.dir1, vc.normal), (vc.dir2, vc.normal)):
        assert np.abs(np.einsum("ij,ij->i", a, b)).max() < 1e-10


@pytest.mark.parametrize("method", ["jet", "normal-cycles"])
def test_rigid_and_scale_invariance(method):
    mesh = _jittered_ellipsoid()
    base = _estimate(method, mesh)
    Rm = _random_rotation(3)
    moved = mesh.transformed(rotation=Rm, translation=[0.3, -2.0, 5.0])
    vm = _estimate(method, moved)
    scale = np.abs(base.H).max()
    np.testing.assert_allclose(vm.H, base.H, atol=1e-8 * scale)
    np.testing.assert_allclose(vm.K, base.K, atol=1e-8 * scale**2)
    # Directions rotate with the mesh (line fields: compare up to sign, away from umbilics).
    ok = (base.k1 - base.k2) > 1e-2 * scale
    d = np.abs(np.einsum("ij,ij->i", vm.dir1[ok], base.dir1[ok] @ Rm.T))
    assert d.min() > 1 - 1e-6
    s = 3.7
    vs = _estimate(method, mesh.transformed(scale=s))
    np.testing.assert_allclose(vs.H, base.H / s, atol=1e-8 * scale / s)
    np.testing.assert_allclose(vs.K, base.K / s**2, atol=1e-8 * scale**2 / s**2)
    np.testing.assert_allclose(vs.k1, base.k1 / s, atol=1e-8 * scale / s)


@pytest.mark.parametrize("method", ["jet", "normal-cycles"])
def test_torus_principal_directions(method):
    """dir1 (k1 = parallel curvature) follows the parallels, dir2 (k2 = −1/r) the meridians."""
    mesh, U, Vv = torus_mesh(64, 32)
    vc = _estimate(method, mesh)
    t_par = np.stack([-np.sin(U), np.cos(U), 0 * U], 1)
    t_mer = np.stack([-np.sin(Vv) * np.cos(U), -np.sin(Vv) * np.sin(U), np.cos(Vv)], 1)
    dev1 = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", vc.dir1, t_par)), 0, 1)))
    dev2 = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", vc.dir2, t_mer)), 0, 1)))
    print(f"{method}: mean deviation dir1/parallels {dev1.mean():.4f}°, dir2/meridians {dev2.mean():.4f}°")
    # Measured: jet 0.0008° / 0.066°, normal cycles 0.20° / 0.22° (max 0.32°).
    assert dev1.mean() < 0.5 and dev2.mean() < 0.5
    assert dev1.max() < 2.0 and dev2.max() < 2.0


def test_open_saddle_boundary_is_finite():
    mesh = saddle_mesh(21)
    for method in ("jet", "normal-cycles"):
        vc = _estimate(method, mesh)
        for a in vc.arrays().values():
            assert np.all(np.isfinite(a))
        # Normals follow the winding (upwards for this grid).
        assert np.all(vc.normal[:, 2] > 0)
    H, K = saddle_truth(mesh.vertices[[220]])  # the centre vertex (0, 0)
    vc = jet_fit_curvatures(mesh)
    assert abs(vc.K[220] - K[0]) < 1e-2 and abs(vc.H[220]) < 1e-2


def test_agrees_with_libigl():
    igl = pytest.importorskip("igl")
    mesh, H, K, _ = surface_case("ellipsoid", 1)
    _, _, k1, k2, *_ = igl.principal_curvature(mesh.vertices, mesh.faces)
    H_igl = -0.5 * (k1 + k2)  # libigl's sign is opposite to docs/conventions.md
    for method in ("jet", "normal-cycles"):
        vc = _estimate(method, mesh)
        assert 100 * rel_rms(vc.H, H_igl) < 5.0
        assert 100 * rel_rms(vc.K, k1 * k2) < 8.0


# ------------------------------------------------------------------------------------ to faces


@pytest.mark.parametrize("method", ["jet", "normal-cycles"])
def test_estimate_face_curvatures(method):
    nu, nv = 64, 32
    mesh, _, _ = torus_mesh(nu, nv)
    fc = estimate_face_curvatures(mesh, method=method)
    assert isinstance(fc, FaceCurvatures) and fc.version == 0
    F = mesh.n_faces
    assert fc.shape_operator.shape == (F, 2, 2) and fc.frame.shape == (F, 2, 3)
    assert not fc.complex_eigen.any() and not fc.asymmetry.any() and not fc.residual.any()
    np.testing.assert_allclose(fc.normal, mesh.face_normals)
    # Shape operator: symmetric, trace 2H, eigenpairs (k1, dir1), (k2, dir2) in the face frame.
    S = fc.shape_operator
    np.testing.assert_allclose(S[:, 0, 1], S[:, 1, 0])
    np.testing.assert_allclose(np.trace(S, axis1=1, axis2=2), 2 * fc.H, atol=1e-12)
    for k, d in ((fc.k1, fc.dir1), (fc.k2, fc.dir2)):
        d2 = np.einsum("fkj,fj->fk", fc.frame, d)
        np.testing.assert_allclose(np.einsum("fij,fj->fi", S, d2), k[:, None] * d2, atol=1e-10)
        assert np.abs(np.einsum("ij,ij->i", d, fc.normal)).max() < 1e-12
    # Face values against the analytic torus at the barycenters (v from the barycenter).
    b = mesh.face_barycenters
    v = np.arctan2(b[:, 2], np.hypot(b[:, 0], b[:, 1]) - 1.0)
    H, K = torus_truth(v)
    assert 100 * rel_rms(fc.H, H) < 10.0
    assert 100 * rel_rms(fc.K, K) < 12.0
    assert fc.beta.max() < 5.0


def test_vertex_to_face_line_field_averaging():
    """Flipping the signs of vertex directions (a line field) does not change the face directions."""
    mesh, *_ = surface_case("ellipsoid", 0)
    vc = jet_fit_curvatures(mesh)
    flips = np.where(np.random.default_rng(1).random(mesh.n_vertices) < 0.5, -1.0, 1.0)[:, None]
    vf = VertexCurvatures(**{**vc.arrays(), "dir1": vc.dir1 * flips, "dir2": vc.dir2 * flips}, method="jet")
    a, b = vertex_to_face(vc, mesh), vertex_to_face(vf, mesh)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", a["dir1"], b["dir1"])), 1.0, atol=1e-12)
    np.testing.assert_allclose(a["H"], vc.H[mesh.faces].mean(axis=1))
    # Face dir1 is close to the corner directions (no cancellation).
    c = np.abs(np.einsum("fcj,fj->fc", vc.dir1[mesh.faces], a["dir1"]))
    ok = (vc.k1 - vc.k2)[mesh.faces].min(axis=1) > 0.1
    assert c[ok].min() > 0.8 and np.median(c[ok]) > 0.99  # measured 0.88 / 0.998


def test_unknown_method():
    with pytest.raises(ValueError):
        estimate_face_curvatures(sphere_mesh(1), method="quadric")


def test_jet_fit_and_analyze_can_be_cancelled_before_the_optimiser():
    """A cancel during the jet fit (the longest stretch before the optimiser on big meshes) stops it."""
    import threading

    from congviz.core.analysis import analyze
    from congviz.core.linalg import Cancelled

    mesh = sphere_mesh(3)
    ev = threading.Event()
    assert np.all(np.isfinite(jet_fit_curvatures(mesh, cancel=ev).H))  # not set: a full fit
    ev.set()
    with pytest.raises(Cancelled):
        jet_fit_curvatures(mesh, cancel=ev)
    with pytest.raises(Cancelled):
        analyze(mesh, cancel=ev)  # jet-fit initial normals: nothing to return yet
    # area normals skip the fit only if nothing needs it; with an explicit mu and patch the optimiser
    # itself sees the flag and stops, and analyze computes no curvatures for a cancelled run
    with pytest.raises(Cancelled):
        analyze(mesh, normals="area", regularization=1e-3, patch="face", cancel=ev)


def test_batched_jet_fit_equals_a_plain_per_vertex_fit(monkeypatch):
    """The batched algebra (covariance as PᵀP − ssᵀ/n, matmul normal equations, blocks and query
    chunks) against the textbook fit written out for single vertices: PCA of the centred
    neighbourhood, ``np.linalg.lstsq`` of the height function, curvatures of the graph at 0."""
    from scipy.spatial import cKDTree

    from congviz.core import estimators as est
    from congviz.core.surfaces import irregular_torus_mesh

    mesh = irregular_torus_mesh(1500)
    rng = np.random.default_rng(3)
    mesh = TriMesh(mesh.vertices + 0.05 * mesh.mean_edge_length * rng.standard_normal(mesh.vertices.shape),
                   mesh.faces)
    monkeypatch.setattr(est, "_JET_BLOCK", 100)  # many blocks (each its own query), a partial last one
    vc, res = jet_fit_curvatures(mesh, with_residual=True)
    pts, vn = mesh.vertices, est.area_weighted_vertex_normals(mesh)
    tree = cKDTree(pts)
    expo = [(d - j, j) for d in range(4) for j in range(d + 1)]
    for i in rng.choice(mesh.n_vertices, 40, replace=False):
        _, nb = tree.query(pts[i], k=25)
        P = pts[nb] - pts[i]
        Q = P - P.mean(axis=0)
        _, vecs = np.linalg.eigh(Q.T @ Q)
        ez = vecs[:, 0] * np.sign(vecs[:, 0] @ vn[i])
        ex = vecs[:, 2] - (vecs[:, 2] @ ez) * ez
        ex /= np.linalg.norm(ex)
        ey = np.cross(ez, ex)
        x, y, z = P @ ex, P @ ey, P @ ez
        h = np.sqrt((x * x + y * y).sum() / 24)
        A = np.stack([(x / h) ** a * (y / h) ** b for a, b in expo], axis=1)
        c, *_ = np.linalg.lstsq(A, z / h, rcond=None)
        rms = np.sqrt(((z / h - A @ c) ** 2).sum() / (25 - 10)) * h
        spread = np.sqrt(((z - z.mean()) ** 2).mean())
        c = c * h ** (1.0 - np.array([a + b for a, b in expo]))
        fx, fy, fxx, fxy, fyy = c[1], c[2], 2 * c[3], c[4], 2 * c[5]
        W = np.sqrt(1 + fx * fx + fy * fy)
        E, F, G, L, M, N = 1 + fx * fx, fx * fy, 1 + fy * fy, fxx / W, fxy / W, fyy / W
        H = 0.5 * (E * N - 2 * F * M + G * L) / (E * G - F * F)
        K = (L * N - M * M) / (E * G - F * F)
        normal = (-fx * ex - fy * ey + ez) / W
        assert vc.H[i] == pytest.approx(H, rel=1e-7, abs=1e-9)
        assert vc.K[i] == pytest.approx(K, rel=1e-7, abs=1e-9)
        np.testing.assert_allclose(vc.normal[i], normal, atol=1e-9)
        offset = c[0]  # the vertex's signed offset from its jet (the constant term, real units)
        np.testing.assert_allclose(res[i], [rms, spread, offset], rtol=1e-7, atol=1e-12)


# ------------------------------------------------------------------------------------ batched kernels


def test_batched_cholesky_solve_matches_lapack_and_flags_breakdowns():
    from congviz.core.estimators import _cholesky_solve_soa

    rng = np.random.default_rng(3)
    B = rng.normal(size=(500, 10, 25))
    M = B @ np.swapaxes(B, 1, 2)
    rhs = rng.normal(size=(500, 10))
    soa = np.ascontiguousarray(np.moveaxis(M, 0, -1))  # entry-major, as the jet fit builds it
    x, bad = _cholesky_solve_soa(soa.copy(), np.ascontiguousarray(rhs.T))
    ref = np.linalg.solve(M, rhs[..., None])[..., 0]
    assert not bad.any()
    assert np.max(np.abs(x.T - ref)) < 1e-10 * np.max(np.abs(ref))
    # an indefinite system breaks the factorisation: flagged (the jet fit then solves it by LU)
    soa2 = soa.copy()
    soa2[:, :, 7] = -soa2[:, :, 7]
    _, bad2 = _cholesky_solve_soa(soa2, np.ascontiguousarray(rhs.T))
    assert bad2[7] and bad2.sum() == 1


def test_jet_least_squares_matches_lstsq_with_padding_and_singular_systems():
    """The normal equations from the monomial sums (one dot product per summed exponent) solve the
    same least-squares problems as LAPACK's lstsq on the design matrices, padded rows (w = 0) left
    out, and their residuals are those of the fit; a singular system (all points on a line) takes
    the fallback and still returns a least-squares solution."""
    from congviz.core.estimators import _jet_least_squares, _monomial_exponents

    rng = np.random.default_rng(5)
    V, m = 60, 25
    expo = _monomial_exponents(3)
    u, v = rng.normal(size=(V, m)), rng.normal(size=(V, m))
    w = np.ones((V, m))
    w[::3, 18:] = 0.0  # padded neighbourhoods
    v[5] = 0.7 * u[5]  # collinear points: the cubic in (u, v) is not determined
    z = rng.normal(size=(V, m)) * w
    c, res = _jet_least_squares(u, v, w, z, expo)
    for i in range(V):
        keep = w[i] > 0
        D = np.stack([u[i, keep] ** a * v[i, keep] ** b for a, b in expo], axis=1)
        ref, *_ = np.linalg.lstsq(D, z[i, keep], rcond=None)
        fit = D @ c[i]
        if i == 5:  # many solutions: the same fitted values (least squares), not the same coefficients
            assert np.max(np.abs(fit - D @ ref)) < 1e-6
        else:
            assert np.max(np.abs(c[i] - ref)) < 1e-8 * max(1.0, np.max(np.abs(ref)))
        np.testing.assert_allclose(res[i, keep], z[i, keep] - fit, atol=1e-9)
        assert np.all(res[i, ~keep] == 0.0)


def test_pca_axes_match_eigh_and_flag_degenerate_neighbourhoods():
    from congviz.core.estimators import _pca_axes

    rng = np.random.default_rng(5)
    # flat-ish point clouds (the jet fit's neighbourhoods) and generic ones
    P = rng.normal(size=(300, 25, 3)) * np.array([1.0, 0.6, 0.05])
    P[150:] = rng.normal(size=(150, 25, 3))
    R, _ = np.linalg.qr(rng.normal(size=(300, 3, 3)))
    P = P @ R
    C = np.swapaxes(P, 1, 2) @ P
    emin, emax, bad = _pca_axes(C)
    w, vecs = np.linalg.eigh(C)
    assert not bad.any()
    assert np.all(1.0 - np.abs(np.einsum("vj,vj->v", emin, vecs[:, :, 0])) < 1e-12)
    gap = (w[:, 2] - w[:, 1]) / w[:, 2]
    well = gap > 1e-3
    assert np.all(1.0 - np.abs(np.einsum("vj,vj->v", emax, vecs[:, :, 2]))[well] < 1e-10)
    assert np.allclose(np.linalg.norm(emin, axis=1), 1.0) and np.allclose(np.linalg.norm(emax, axis=1), 1.0)
    # collinear and single-point neighbourhoods: no plane
    line = np.linspace(0, 1, 25)[:, None] * np.array([1.0, 2.0, 3.0])
    deg = np.stack([line.T @ line, np.zeros((3, 3))])
    assert np.all(_pca_axes(deg)[2])


def test_threaded_jet_fit_equals_one_thread_and_stops_on_cancel(monkeypatch):
    """The blocks on two threads (48 blocks of 63 vertices; one thread: 47 of 64) give the one-thread
    result bit for bit; a cancel in the calling
    thread stops both (the helper after its current block) and raises Cancelled."""
    from congviz.core import estimators as est
    from congviz.core.linalg import Cancelled
    from congviz.core.surfaces import irregular_torus_mesh

    mesh = irregular_torus_mesh(3000)
    monkeypatch.setattr(est, "_JET_BLOCK", 64)
    monkeypatch.setattr(est, "JET_THREADS", 1)
    one, r1 = jet_fit_curvatures(mesh, with_residual=True)
    monkeypatch.setattr(est, "JET_THREADS", 2)
    helpers = []
    fit = est._jet_block

    def spy(*a, **k):  # which threads ran blocks
        import threading

        helpers.append(threading.current_thread().name)
        return fit(*a, **k)

    monkeypatch.setattr(est, "_jet_block", spy)
    two, r2 = jet_fit_curvatures(mesh, with_residual=True)
    for name in ("H", "K", "k1", "k2", "dir1", "normal"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    np.testing.assert_array_equal(r1, r2)
    assert len(helpers) == len(range(0, mesh.n_vertices, est._block_size(mesh.n_vertices, 2)))  # every block once

    calls = []

    def cancel_at_5():
        calls.append(1)
        return len(calls) >= 5

    with pytest.raises(Cancelled):
        jet_fit_curvatures(mesh, cancel=cancel_at_5)
    assert len(calls) == 5  # polled in the calling thread only, and not after it said stop

    import threading

    started = threading.Event()

    def boom(*a, **k):  # an error in a helper's block reaches the caller
        if threading.current_thread().name.startswith("congviz-jet"):
            started.set()
            raise RuntimeError("helper failed")
        started.wait(10.0)  # the calling thread leaves blocks to the helper
        return fit(*a, **k)

    monkeypatch.setattr(est, "_jet_block", boom)
    with pytest.raises(RuntimeError, match="helper failed"):
        jet_fit_curvatures(mesh)


def test_jet_blocks_are_even_and_cover_the_vertices():
    """The jet fit's blocks: at most _JET_BLOCK vertices, as many as a multiple of the threads, of
    equal size (only the last one shorter), covering 0..n exactly once."""
    from congviz.core.estimators import _JET_BLOCK, _block_size

    def _block_starts(n, threads, block=None):
        return list(range(0, n, _block_size(n, threads, block))) if n > 0 else []

    for n in (1, 2, 5, 882, 2930, 4097, 49928, 100_003):
        for threads in (1, 2, 3):
            starts = _block_starts(n, threads)
            ends = starts[1:] + [n]
            sizes = [e - s for s, e in zip(starts, ends, strict=True)]
            assert starts[0] == 0 and all(x > 0 for x in sizes) and sum(sizes) == n
            assert max(sizes) <= max(_JET_BLOCK, 1)
            assert max(sizes) - min(sizes) < len(starts)  # ceil(n / count): only the last one shorter
            assert sizes[:-1] == [sizes[0]] * (len(sizes) - 1)
            if n >= threads:
                assert len(starts) % threads == 0 or len(starts) == n
    assert _block_starts(0, 2) == []
    assert _block_starts(4096, 2) == [0, 2048]
    assert _block_starts(4097, 2, block=2048) == [0, 1025, 2050, 3075]


def test_jet_residuals_at_a_sample_are_the_full_fits_residuals():
    from congviz.core import surfaces as S
    from congviz.core.estimators import jet_fit_curvatures, jet_residuals_at

    m = S.irregular_torus_mesh(900, seed=3)
    sample = np.array([0, 5, 17, 200, 451, m.n_vertices - 1])
    for k in (24, 48):
        _, full = jet_fit_curvatures(m, k_neighbors=k, with_residual=True)
        np.testing.assert_allclose(jet_residuals_at(m, sample, k_neighbors=k), full[sample], rtol=1e-9, atol=1e-15)
    assert jet_residuals_at(m, np.array([], dtype=int)).shape == (0, 3)
