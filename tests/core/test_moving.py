"""Joint optimisation of vertices and normals (congviz.core.moving): Table 1 "moving vertices", Fig. 11.

Measured numbers are printed (run with ``-s``).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from congviz.core import moving as M
from congviz.core.curvature import face_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.noise import add_noise
from congviz.core.normals import vertex_normals
from congviz.core.optimize import optimize_normals
from congviz.core.surfaces import (
    cylinder_mesh,
    ellipsoid,
    ellipsoid_mesh,
    grid_faces,
    icosphere_mesh,
    irregular_torus_mesh,
    relative_rms_error,
    sphere,
    torus_mesh,
)

#: Fig. 11 reproduction weights: with the paper's literal fairing weights (1e-6, 1e-4) at unit edge
#: length the vertices hardly move (measured below), so the denoising test also uses stronger fairing.
DENOISE = {"mesh_fairing": 1.0, "normal_fairing": 0.1}
#: H error bounds (percent) of the "denoise" preset on icosphere(3): noise 0.1, 0.3, 0 (measured: see the test).
DENOISE_SPHERE_BOUNDS = (5.0, 10.0, 3.0)


def disk_with_holes(n: int = 16, bump: float = 0.3) -> TriMesh:
    """A bumpy height field over a disk with three holes cut out by removing grid faces (χ = −2)."""
    x = np.linspace(-1, 1, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    v = np.stack([X.ravel(), Y.ravel(), bump * (1 - X.ravel() ** 2 - Y.ravel() ** 2)], 1)
    f = grid_faces(n, n, False, False)
    b = v[f].mean(axis=1)
    keep = b[:, 0] ** 2 + b[:, 1] ** 2 < 0.95**2
    for cx, cy, r in [(0.4, 0.1, 0.2), (-0.35, 0.3, 0.18), (-0.1, -0.45, 0.2)]:
        keep &= (b[:, 0] - cx) ** 2 + (b[:, 1] - cy) ** 2 > r**2
    f = f[keep]
    used = np.unique(f)
    remap = -np.ones(len(v), dtype=np.int64)
    remap[used] = np.arange(len(used))
    f = remap[f].copy()
    m = TriMesh(v[used], f.copy())
    flip = m.face_cross[:, 2] < 0
    f[flip] = f[flip][:, ::-1]
    return TriMesh(v[used], f, name="disk-with-holes")


# ----------------------------------------------------------------------------- Jacobians
def _numeric_jacobian(fun, x, h=1e-6):
    cols = []
    for k in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        cols.append((fun(xp) - fun(xm)) / (2 * h))
    return np.stack(cols, axis=1)


def _count_calls(monkeypatch, name: str) -> list:
    """Wraps ``congviz.core.moving.<name>`` so that every call appends to the returned list."""
    real = getattr(M, name)
    calls: list = []

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(M, name, counting)
    return calls


@pytest.mark.parametrize("version", [1, 2, 3])
def test_jacobian_finite_differences(version):
    m = torus_mesh(8, 6)
    rng = np.random.default_rng(0)
    e0 = vertex_normals(m) + 0.1 * rng.normal(size=(m.n_vertices, 3))
    w = M.resolve_weights({"normal_proximity": 0.3})
    prob = M._Problem(m.vertices / m.mean_edge_length, m.faces, e0, version, w)
    x = np.concatenate([prob.a0.ravel(), e0.ravel()]) + 0.01 * rng.normal(size=6 * m.n_vertices)
    J = prob.jacobian(x).toarray()
    Jn = _numeric_jacobian(prob.residual, x)
    off = 0
    for name, t in prob.terms(x).items():
        blk = slice(off, off + t.size)
        assert np.abs(J[blk] - Jn[blk]).max() < 1e-7 * max(1.0, np.abs(J[blk]).max()), name
        off += t.size
    assert off == J.shape[0]
    # the exported building blocks agree with the assembled ones
    a, e = prob.split(x)
    Ja, Je = M.orthogonality_jacobians(a, m.faces, e)
    fun_a = lambda y: M.orthogonality_residuals(y.reshape(-1, 3), m.faces, e).ravel()  # noqa: E731
    fun_e = lambda y: M.orthogonality_residuals(a, m.faces, y.reshape(-1, 3)).ravel()  # noqa: E731
    assert np.abs(Ja.toarray() - _numeric_jacobian(fun_a, a.ravel())).max() < 1e-8
    assert np.abs(Je.toarray() - _numeric_jacobian(fun_e, e.ravel())).max() < 1e-8


def test_only_one_engine_remains():
    m = torus_mesh(8, 6)
    with pytest.raises(ValueError, match="hessian"):
        M.optimize_mesh_and_normals(m, hessian="newton")
    assert not hasattr(M._Problem, "second_order") and not hasattr(M, "vertex_jacobian_v2")


def test_laplacian_rows_sum_to_zero_and_boundary_uses_boundary_neighbours():
    m = disk_with_holes(10)
    L = M.umbrella_laplacian(m.faces, m.n_vertices)
    assert np.allclose(np.asarray(L.sum(axis=1)).ravel(), 0.0)
    b = np.flatnonzero(m.boundary_vertex_mask)
    assert np.all(np.diff(L[b].indptr) == 3)  # itself and its two boundary neighbours


# ----------------------------------------------------------------------------- Table 1
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_torus_moving_vertices_drops_c_by_orders_of_magnitude(seed, monkeypatch):
    """Holds for every symmetry-breaking perturbation, not one chosen minimum. With the paper's
    weights the drop comes mostly from turning the normals (~35° on average; some seeds flip a few);
    with a weaker proximity (1e-3) the vertices do the work and the normals stay within ~20°."""
    monkeypatch.setattr(M, "_PERTURBATION_SEED", seed)
    m = torus_mesh(16, 8)  # coarse, like the paper's torus (fixed-vertex c of order 1)
    e0 = vertex_normals(m)
    fixed = optimize_normals(m.vertices, m.faces, e0, version=2)
    rep = M.optimize_mesh_and_normals(m, e0, version=2, max_iterations=80)
    weak = M.optimize_mesh_and_normals(m, e0, version=2, weights={"proximity": 1e-3}, max_iterations=80)
    h = m.mean_edge_length

    def turned(r):
        u = r.normals / np.linalg.norm(r.normals, axis=1)[:, None]
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", u, e0), -1, 1)))

    print(f"\ntorus {m.n_faces} faces v2 seed {seed}: fixed c={fixed.c:.2e}; moving (paper weights) c={rep.c:.2e} "
          f"n={rep.n:.2e} ({rep.iterations} it), displacement max {rep.displacement_max / h:.4f} h, normals "
          f"turned {turned(rep).mean():.0f}° mean, {rep.n_flipped} flipped; proximity 1e-3: c={weak.c:.2e}, "
          f"displacement max {weak.displacement_max / h:.3f} h, turned {turned(weak).mean():.1f}° mean "
          f"{turned(weak).max():.1f}° max")
    assert fixed.c > 0.1
    assert rep.c < 1e-2 * fixed.c and weak.c < 1e-3 * fixed.c
    assert 0 < rep.n < 1e-3  # unit length is a penalty: small but nonzero, as in Table 1
    assert rep.displacement_max < 0.05 * h  # the mesh stays close to the input
    assert weak.displacement_max < 0.2 * h and weak.n_flipped == 0 and turned(weak).max() < 25
    assert rep.vertices.shape == m.vertices.shape and rep.normals.shape == m.vertices.shape
    assert not rep.cancelled
    assert rep.history[0][0] == pytest.approx(rep.c_initial) and len(rep.history) == rep.iterations + 1


@pytest.mark.slow
def test_disk_with_holes_moving_vertices():
    """Paper convention (boundary normals fixed). The fixed-vertex residual is the d.o.f. deficit
    −(2χ − b); the vertices can remove it only where proximity is weak against the vertex gain
    ``|∂r/∂a| ~ hκ`` (docs/moving-vertices.md, "Why moving vertices hardly lower c"): with the
    paper's proximity 1/4 the converged minimum keeps most of it, with proximity 1e-3 ``c`` drops
    by two orders of magnitude."""
    m = disk_with_holes(16)
    assert m.degrees_of_freedom < 0
    e0 = vertex_normals(m)
    b = m.boundary_vertex_mask
    h = m.mean_edge_length
    fixed = optimize_normals(m.vertices, m.faces, e0, version=2, boundary_mask=b, regularization=0.0)
    paper = M.optimize_mesh_and_normals(m, e0, version=2, max_iterations=100)
    weak = M.optimize_mesh_and_normals(m, e0, version=2, weights="weak-proximity", max_iterations=100)
    free = M.optimize_mesh_and_normals(m, e0, version=2, free_boundary=True, max_iterations=40)
    fixed_free = optimize_normals(m.vertices, m.faces, e0, version=2, boundary_mask=b, free_boundary=True,
                                  regularization=0.0)
    print(f"\ndisk with holes {m.n_faces} faces, d.o.f. {m.degrees_of_freedom}, boundary normals fixed: "
          f"fixed vertices (mu = 0) c={fixed.c:.2e}; moving, paper weights c={paper.c:.2e} "
          f"(displacement max {paper.displacement_max / h:.3f} h); moving, proximity 1e-3 c={weak.c:.2e} "
          f"(max {weak.displacement_max / h:.3f} h, RMS {weak.displacement_rms / h:.3f} h, {weak.iterations} it)"
          f"\n  free boundary normals: fixed vertices c={fixed_free.c:.2e}, moving c={free.c:.2e}")
    assert paper.converged and weak.converged
    # paper weights: a converged minimum that keeps most of the deficit (measured 0.88 of it)
    assert 0.5 * fixed.c < paper.c < fixed.c
    # weak proximity: the vertices do remove it (measured 110x), moving less than a quarter edge
    assert weak.c < 1e-2 * fixed.c
    assert weak.displacement_max < 0.3 * h and weak.displacement_rms < 0.1 * h
    # boundary normals stay fixed unless free_boundary
    assert np.allclose(paper.normals[b], e0[b]) and np.allclose(weak.normals[b], e0[b])
    assert not np.allclose(free.normals[b], e0[b])
    # freeing the boundary normals removes the deficit without moving the vertices (the d.o.f. count)
    assert free.c < 1e-2 * fixed.c and fixed_free.c < 1e-2 * fixed.c
    assert free.displacement_max < 0.05 * h


@pytest.mark.parametrize("version", [1, 3])
def test_other_versions_reduce_the_residual(version):
    m = torus_mesh(16, 8)
    e0 = vertex_normals(m)
    fixed = optimize_normals(m.vertices, m.faces, e0, version=version)
    rep = M.optimize_mesh_and_normals(m, e0, version=version, max_iterations=30)
    print(f"\ntorus v{version}: fixed c={fixed.c:.2e}, moving c={rep.c:.2e} n={rep.n:.2e}")
    assert rep.c < 0.1 * fixed.c
    assert rep.version == version


# ----------------------------------------------------------------------------- Fig. 11
def _cylinder_errors(mesh, normals, inner):
    c = face_curvatures(mesh.vertices, mesh.faces, normals, 2)
    eH = float(np.sqrt(np.mean((c.H[inner] + 0.5) ** 2)) / 0.5)  # truth H = −1/(2r), r = 1
    eK = float(np.sqrt(np.mean(c.K[inner] ** 2)) / 0.25)  # truth K = 0, relative to H²
    return eH, eK, c


@pytest.mark.slow
def test_noisy_cylinder_is_restored():
    m = cylinder_mesh(32, 16, r=1.0, height=2.0)
    h = m.mean_edge_length
    noisy, nn = add_noise(m, vertex_sigma=0.15, normal_sigma=0.1, seed=3)
    inner = np.abs(m.face_barycenters[:, 2]) < 0.6
    eH0, eK0, _ = _cylinder_errors(noisy, vertex_normals(noisy), inner)
    eH0f, eK0f, _ = _cylinder_errors(noisy, nn, inner)

    paper = M.optimize_mesh_and_normals(noisy, nn, version=2, free_boundary=True, max_iterations=30)
    eH1, eK1, _ = _cylinder_errors(noisy.with_vertices(paper.vertices), paper.normals, inner)
    rep = M.optimize_mesh_and_normals(noisy, nn, version=2, free_boundary=True, weights=DENOISE, max_iterations=30)
    pre = M.optimize_mesh_and_normals(noisy, nn, version=2, free_boundary=True, weights="denoise", max_iterations=30)
    eHp, eKp, _ = _cylinder_errors(noisy.with_vertices(pre.vertices), pre.normals, inner)
    out = noisy.with_vertices(rep.vertices)
    eH, eK, curv = _cylinder_errors(out, rep.normals, inner)
    d_in = np.sqrt(np.mean(np.sum((noisy.vertices - m.vertices) ** 2, axis=1))) / h
    d_out = np.sqrt(np.mean(np.sum((rep.vertices - m.vertices) ** 2, axis=1))) / h
    print(f"\nnoisy cylinder {m.n_faces} faces (vertex 0.15 h, normal 0.1 rad), relative RMS errors of H, K:"
          f"\n  noisy mesh, estimated normals  H {eH0:.3f} K {eK0:.3f}"
          f"\n  noisy mesh, noisy normals      H {eH0f:.3f} K {eK0f:.3f}"
          f"\n  paper weights                  H {eH1:.3f} K {eK1:.3f} (displacement max "
          f"{paper.displacement_max / h:.3f} h)"
          f"\n  {DENOISE}  H {eH:.3f} K {eK:.3f} (displacement max {rep.displacement_max / h:.3f} h,"
          f" rms {rep.displacement_rms / h:.3f} h; distance to the clean mesh rms {d_in:.3f} h -> {d_out:.3f} h)"
          f"\n  preset 'denoise'               H {eHp:.3f} K {eKp:.3f} (displacement max "
          f"{pre.displacement_max / h:.3f} h)")
    assert eHp < 0.1 * eH0 and eKp < 0.25 * eK0
    assert eHp < 0.25 * eH1 and eKp < 0.25 * eK1  # far better than the paper's literal weights
    assert eH1 < 0.6 * eH0 and eK1 < 0.6 * eK0
    assert eH < 0.1 * eH0 and eK < 0.1 * eK0
    assert d_out < 0.6 * d_in
    assert rep.displacement_max < 1.0 * h  # bounded: at most one edge length
    # principal directions: k1 ≈ 0 along the rulings (axis), k2 ≈ −1/r along the circles
    far = inner & ~curv.umbilic(0.2)
    assert np.median(np.abs(curv.dir1[far, 2])) > 0.95
    assert np.median(np.abs(curv.dir2[far, 2])) < 0.1
    _check_principal_lines(out, curv, h)


def _check_principal_lines(mesh, curv, h):
    try:
        from congviz.core import lines as L
    except ImportError:  # pragma: no cover - lines module not there
        return
    bc = mesh.face_barycenters
    seeds_f = np.flatnonzero((np.abs(bc[:, 2]) < 0.3) & ~curv.umbilic(0.2))[::25][:8]
    seeds = L.seeds_from(mesh, seeds_f)
    rulings = L.trace_lines(mesh, L.principal_field(curv, "max"), seeds)
    circles = L.trace_lines(mesh, L.principal_field(curv, "min"), seeds)
    for line in rulings.lines():
        if len(line) > 4:
            phi = np.unwrap(np.arctan2(line[:, 1], line[:, 0]))
            assert np.ptp(phi) < 0.25 * max(np.ptp(line[:, 2]), h)  # follows the axis direction
    for line in circles.lines():
        if len(line) > 4:
            phi = np.unwrap(np.arctan2(line[:, 1], line[:, 0]))
            assert np.ptp(line[:, 2]) < 0.25 * max(np.ptp(phi), 0.1)  # stays at one height


@pytest.mark.slow
def test_denoise_preset_on_noisy_spheres():
    """The "denoise" preset (docs/moving-vertices.md, "Denoising"): much better than the paper's
    weights on noisy meshes, and still accurate without noise."""
    base, surf = icosphere_mesh(3), sphere()
    errs = {}
    for sigma in (0.0, 0.1, 0.3):
        rng = np.random.default_rng(0)
        noise = sigma * base.mean_edge_length * rng.standard_normal(base.vertices.shape)
        mesh = base.with_vertices(base.vertices + noise)
        for name in ("paper", "denoise"):
            rep = M.optimize_mesh_and_normals(mesh, weights=name, max_iterations=30)
            moved = mesh.with_vertices(rep.vertices)
            c = face_curvatures(moved.vertices, moved.faces, rep.normals, 2)
            Ht, Kt = surf.curvature(surf.project(moved.face_barycenters))
            errs[name, sigma] = (100 * relative_rms_error(c.H, Ht), 100 * relative_rms_error(c.K, Kt))
    print("\nicosphere(3) H / K error % (noise 0 / 0.1 / 0.3 h): " + "; ".join(
        f"{n} " + " ".join(f"{errs[n, s][0]:.2f}/{errs[n, s][1]:.2f}" for s in (0.0, 0.1, 0.3))
        for n in ("paper", "denoise")))
    for sigma, bound in ((0.1, DENOISE_SPHERE_BOUNDS[0]), (0.3, DENOISE_SPHERE_BOUNDS[1])):
        assert errs["denoise", sigma][0] < bound and errs["denoise", sigma][0] < 0.5 * errs["paper", sigma][0]
        assert errs["denoise", sigma][1] < 2 * bound and errs["denoise", sigma][1] < 0.5 * errs["paper", sigma][1]
    assert errs["denoise", 0.0][0] < DENOISE_SPHERE_BOUNDS[2]


def test_weight_presets():
    from congviz.core.analysis import AnalysisError, parse_weights

    assert M.resolve_weights(None, "paper") == M.DEFAULT_WEIGHTS == M.resolve_weights(None)
    w = M.resolve_weights({"proximity": 0.5}, "denoise")
    assert w["mesh_fairing"] == M.WEIGHT_PRESETS["denoise"]["mesh_fairing"] > 1.0 and w["proximity"] == 0.5
    assert set(M.WEIGHT_PRESETS["denoise"]) == set(M.DEFAULT_WEIGHTS)
    assert M.WEIGHT_PRESETS["weak-proximity"] == {**M.DEFAULT_WEIGHTS, "proximity": 1e-3}
    with pytest.raises(ValueError, match="preset"):
        M.resolve_weights(None, "bogus")
    assert dict(parse_weights("denoise,proximity=0.5")) == w == dict(parse_weights("proximity=0.5, denoise"))
    assert dict(parse_weights("denoise")) == M.WEIGHT_PRESETS["denoise"]
    assert dict(parse_weights("proximity=0.5")) == {"proximity": 0.5}
    with pytest.raises(AnalysisError):
        parse_weights("bogus")
    with pytest.raises(AnalysisError):
        parse_weights("paper,denoise")
    rep = M.optimize_mesh_and_normals(torus_mesh(12, 6), weights="denoise", max_iterations=2)
    assert rep.weights == M.WEIGHT_PRESETS["denoise"]


@pytest.mark.slow
def test_bregman_step_gives_back_the_fairing_bias():
    """One Bregman step of the normal fairing (``bregman_steps=1``, the ``denoise`` preset): the second
    solve penalises ``|L (e − e_1)|²``, so |H| is no longer pulled towards a constant. On a noisy
    ellipsoid (regular mesh, axes 1 : 0.75 : 0.5, H varies by 3×) the H error drops by a third."""
    from congviz.core.facewise import blockwise_face_curvatures

    base, surf = ellipsoid_mesh(3), ellipsoid()
    rng = np.random.default_rng(0)
    mesh = base.with_vertices(base.vertices + 0.1 * base.mean_edge_length * rng.standard_normal(base.vertices.shape))
    e0 = vertex_normals(mesh, "area")
    out = {}
    for steps in (0, 1):
        seen = []
        rep = M.optimize_mesh_and_normals(mesh, e0, weights={**M.WEIGHT_PRESETS["denoise"], "bregman_steps": steps},
                                          free_boundary=True, progress=seen.append)
        moved = mesh.with_vertices(rep.vertices)
        c = blockwise_face_curvatures(moved.vertices, moved.faces, rep.normals, 2, "ring3")
        Ht, _ = surf.curvature(surf.project(moved.face_barycenters))
        # the bias: |H| too small where it is largest (regression slope of the estimate on the truth < 1)
        slope = np.polyfit(Ht, c.H, 1)[0]
        out[steps] = (100 * relative_rms_error(c.H, Ht), slope, rep)
        # progress counts on through the Bregman solve, and the report sums both solves
        assert [p.iteration for p in seen] == list(range(1, rep.iterations + 1))
        assert rep.converged and rep.weights["bregman_steps"] == steps
    (e0_, s0, r0), (e1, s1, r1) = out[0], out[1]
    print(f"\nellipsoid_mesh(3), noise 0.1: H error {e0_:.2f} % -> {e1:.2f} % with one Bregman step, "
          f"slope of H on the truth {s0:.3f} -> {s1:.3f}, iterations {r0.iterations} -> {r1.iterations}")
    assert e1 < 0.8 * e0_
    assert s0 < s1 <= 1.05 and abs(1 - s1) < 0.75 * abs(1 - s0)
    assert r1.iterations > r0.iterations and r1.c_initial == pytest.approx(r0.c_initial)
    # with the same data the first solve is the same: the Bregman step starts where bregman_steps=0 ends
    np.testing.assert_allclose(r1.history[: len(r0.history)], r0.history, rtol=1e-9, atol=1e-30)


def test_bregman_steps_are_whole_numbers():
    assert M.resolve_weights({"bregman_steps": 2})["bregman_steps"] == 2
    for bad in (0.5, 11, -1):
        with pytest.raises(ValueError, match="bregman_steps"):
            M.resolve_weights({"bregman_steps": bad})
    # without normal fairing there is nothing to give back: the step is skipped
    m = torus_mesh(12, 6)
    a = M.optimize_mesh_and_normals(m, weights={"normal_fairing": 0.0, "bregman_steps": 1}, max_iterations=4)
    b = M.optimize_mesh_and_normals(m, weights={"normal_fairing": 0.0}, max_iterations=4)
    assert a.iterations == b.iterations and np.array_equal(a.vertices, b.vertices)


# ----------------------------------------------------------------------------- API details
def test_progress_cancel_and_weights():
    m = torus_mesh(12, 6)
    seen = []
    rep = M.optimize_mesh_and_normals(m, progress=seen.append, max_iterations=5)
    assert [p.iteration for p in seen] == list(range(1, rep.iterations + 1))
    assert seen[-1].c == pytest.approx(rep.c)
    ev = threading.Event()
    ev.set()
    rep2 = M.optimize_mesh_and_normals(m, cancel=ev)
    assert rep2.cancelled and rep2.iterations == 0 and np.allclose(rep2.vertices, m.vertices)
    calls = []

    def stop_after_two(p):
        calls.append(p)

    rep3 = M.optimize_mesh_and_normals(m, progress=stop_after_two, cancel=lambda: len(calls) >= 2)
    assert rep3.cancelled and rep3.iterations == 2
    with pytest.raises(ValueError, match="unknown weight"):
        M.optimize_mesh_and_normals(m, weights={"bogus": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        M.optimize_mesh_and_normals(m, weights={"unit": -1.0})
    with pytest.raises(ValueError, match="version"):
        M.optimize_mesh_and_normals(m, version=4)


def test_scale_invariance_and_file_units():
    m = torus_mesh(12, 6)
    e0 = vertex_normals(m)
    r1 = M.optimize_mesh_and_normals(m, e0, max_iterations=3)
    r2 = M.optimize_mesh_and_normals(m.transformed(scale=7.0), e0, max_iterations=3)
    assert r2.c == pytest.approx(r1.c, rel=1e-4)
    assert np.allclose(r2.vertices, 7.0 * r1.vertices, atol=1e-6)
    assert r2.displacement_max == pytest.approx(7.0 * r1.displacement_max, rel=1e-4)


def test_normal_proximity_anchors_the_normals():
    m = cylinder_mesh(16, 8)
    noisy, nn = add_noise(m, 0.0, 0.1, seed=0)
    free = M.optimize_mesh_and_normals(noisy, nn, free_boundary=True, max_iterations=15)
    held = M.optimize_mesh_and_normals(noisy, nn, free_boundary=True, max_iterations=15,
                                       weights={"normal_proximity": 10.0})
    dev = lambda r: np.linalg.norm(r.normals - nn, axis=1).mean()  # noqa: E731
    assert dev(held) < 0.5 * dev(free)


def test_direct_and_cg_agree():
    m = torus_mesh(10, 6)
    e0 = vertex_normals(m)
    a = M.optimize_mesh_and_normals(m, e0, solver="direct", hessian="gauss-newton", max_iterations=8)
    b = M.optimize_mesh_and_normals(m, e0, solver="cg", hessian="gauss-newton", max_iterations=8,
                                    solver_rtol=1e-12)
    assert a.solver == "direct" and b.solver == "cg"
    assert b.c == pytest.approx(a.c, rel=1e-3)


def test_noise_tool():
    m = cylinder_mesh(24, 8)
    n0 = vertex_normals(m)
    noisy, nn = add_noise(m, vertex_sigma=0.2, normal_sigma=0.05, seed=5)
    d = noisy.vertices - m.vertices
    assert np.std(d) == pytest.approx(0.2 * m.mean_edge_length, rel=0.15)
    assert np.allclose(np.linalg.norm(nn, axis=1), 1.0)
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", nn, n0), -1, 1))
    assert np.sqrt(np.mean(ang**2)) == pytest.approx(np.sqrt(2) * 0.05, rel=0.15)
    assert np.allclose(noisy.vertex_normals_file, nn)
    again, nn2 = add_noise(m, 0.2, 0.05, seed=5)
    assert np.array_equal(again.vertices, noisy.vertices) and np.array_equal(nn2, nn)
    same, nn3 = add_noise(m, 0.0, 0.0, seed=1)
    assert np.array_equal(same.vertices, m.vertices) and np.allclose(nn3, n0)
    with pytest.raises(ValueError):
        add_noise(m, -1.0, 0.0)


def test_normal_factor_solver_agrees_and_needs_fewer_cg_iterations():
    """``cg-factor`` (the normals' turns preconditioned by their sparse Cholesky factor) reaches the
    same minimum as the direct solver and the block-Jacobi CG, in a fraction of the CG iterations."""
    m = irregular_torus_mesh(600)
    noisy, _ = add_noise(m, 0.1, 0.0, seed=3)
    kw = dict(weights="denoise", free_boundary=True, max_iterations=40)
    d = M.optimize_mesh_and_normals(noisy, solver="direct", **kw)
    b = M.optimize_mesh_and_normals(noisy, solver="cg", **kw)
    f = M.optimize_mesh_and_normals(noisy, solver="cg-factor", **kw)
    assert f.solver == "cg-factor" and f.converged
    assert f.objective == pytest.approx(d.objective, rel=1e-6)
    assert np.abs(f.vertices - d.vertices).max() < 1e-3 * noisy.mean_edge_length
    H = [face_curvatures(r.vertices, noisy.faces, r.normals).H for r in (d, f)]
    assert np.sqrt(np.mean((H[1] - H[0]) ** 2)) < 1e-3 * np.sqrt(np.mean(H[0] ** 2))
    assert f.cg_iterations < 0.5 * b.cg_iterations


def test_normal_factor_solver_keeps_fixed_normals_and_cancels():
    m = disk_with_holes()
    noisy, _ = add_noise(m, 0.05, 0.0, seed=1)
    e0 = vertex_normals(noisy)
    r = M.optimize_mesh_and_normals(noisy, e0, weights="denoise", solver="cg-factor", max_iterations=10)
    bnd = noisy.boundary_vertex_mask
    assert bnd.any() and np.allclose(r.normals[bnd], e0[bnd], rtol=0, atol=1e-12)
    assert r.c < 0.5 * r.c_initial
    calls = []
    r2 = M.optimize_mesh_and_normals(noisy, e0, weights="denoise", solver="cg-factor", progress=calls.append,
                                     cancel=lambda: len(calls) >= 1)
    assert r2.cancelled and r2.iterations == 1


def test_normal_factor_falls_back_to_the_blocks_when_not_positive_definite(monkeypatch):
    m = irregular_torus_mesh(200)
    noisy, _ = add_noise(m, 0.1, 0.0, seed=0)
    ref = M.optimize_mesh_and_normals(noisy, weights="denoise", solver="cg", max_iterations=5)

    def refuse(*args, **kwargs):
        raise ValueError("Matrix is not positive definite!")

    monkeypatch.setattr(M, "_NormalFactor", refuse)
    r = M.optimize_mesh_and_normals(noisy, weights="denoise", solver="cg-factor", max_iterations=5)
    # the same preconditioner; "cg-factor" applies the orthogonality rows unstored (other rounding)
    assert r.iterations == ref.iterations and r.objective == pytest.approx(ref.objective, rel=1e-7)


def _state(mesh, version, seed=1, weights=None):
    """A perturbed state ``x``, its problem and local frames ``B`` on ``mesh`` (unit edge length)."""
    from congviz.core.linalg import tangent_bases

    rng = np.random.default_rng(seed)
    V = mesh.n_vertices
    w = M.resolve_weights(weights or {"mesh_fairing": 3.0, "normal_fairing": 0.03, "orthogonality": 0.01,
                                      "normal_proximity": 0.2})
    a0 = mesh.vertices / mesh.mean_edge_length
    e = vertex_normals(mesh) + 0.1 * rng.standard_normal((V, 3))
    prob = M._Problem(a0, mesh.faces, e, version, w)
    x = np.concatenate([(a0 + 0.05 * rng.standard_normal(a0.shape)).ravel(), e.ravel()])
    rho, u = M._polar(e)
    T = tangent_bases(u).transpose(0, 2, 1)
    B = np.concatenate([T * rho[:, None, None], u[:, :, None]], axis=2)
    return prob, x, B


@pytest.mark.parametrize("version", [1, 2, 3])
def test_compact_blocks_equal_those_of_the_assembled_jacobian(version):
    """The vertices' 3×3 blocks, the lengths' diagonal and the tangential block of ``ĴᵀĴ`` from the
    per-face coefficients equal those of the assembled Jacobian (version 2 for the blocks; the
    tangential block for every version)."""
    import scipy.sparse as sp

    mesh = irregular_torus_mesh(300)
    prob, x, B = _state(mesh, version)
    V = prob.V
    J = prob.jacobian(x)
    pattern = M._BlockPattern(J, V)
    ref = pattern.blocks(J.data, B, 3)
    if version == 2:
        blocks, rho = M.compact_blocks(prob, x, B)
        assert np.abs(blocks - ref).max() < 1e-12 * np.abs(ref).max()
        assert np.abs(rho - pattern.rho_diagonal).max() < 1e-12 * pattern.rho_diagonal.max()
        assert np.allclose(pattern.blocks(J.data, B, 6)[:, 5, 5], rho, rtol=1e-12, atol=0)
    # reference: the tangential columns of J diag(I, B) restricted to the 1-ring terms' rows
    rows, start = [], 0
    for term, n in prob.row_counts().items():
        if term not in ("proximity", "mesh_fairing", "normal_fairing"):
            rows.append(np.arange(start, start + n))
        start += n
    op = M._GNOperator(J, B, np.ones(6 * V), V)
    cols = []
    for v in range(V):
        for t in range(2):
            p = np.zeros(6 * V)
            p[3 * V + 3 * v + t] = 1.0
            cols.append((J @ op.expand(p))[np.concatenate(rows)])
    Jt = np.array(cols).T
    lower = M._tangential_lower(prob, x, B, np.zeros(2 * V)).toarray()
    assert np.abs(lower - np.tril(Jt.T @ Jt)).max() < 1e-12 * np.abs(lower).max()
    assert sp.isspmatrix_coo(M._tangential_lower(prob, x, B, np.ones(2 * V)))


def test_reused_normal_factor_maps_the_tangent_frames_exactly():
    """At one state, a factor built in the frames ``T`` and mapped to frames turned by any angle per
    vertex (``refresh``) applies the same preconditioner as a factor built in the turned frames:
    the map ``C_v = T_fᵀ T_v`` is exact for a change of frames."""
    mesh = irregular_torus_mesh(300)
    prob, x, B = _state(mesh, 2)
    V = prob.V
    free = np.ones(6 * V)
    blocks, rho = M.compact_blocks(prob, x, B)
    phi = np.random.default_rng(4).uniform(0, 2 * np.pi, V)
    c, s = np.cos(phi), np.sin(phi)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # V×2×2
    B2 = B.copy()
    B2[:, :, :2] = np.einsum("vdi,vij->vdj", B[:, :, :2], R)
    old = M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4)
    old.refresh(blocks, rho, B2, free, 1e-4)
    new = M._NormalFactor(prob, x, blocks, rho, B2, free, 1e-4)
    y = np.random.default_rng(5).standard_normal(6 * V)
    assert np.allclose(old(y), new(y), rtol=1e-9, atol=1e-12 * np.abs(new(y)).max())
    # a second refresh in the factor's own frames gives back the unmapped preconditioner
    old.refresh(blocks, rho, B, free, 1e-4)
    base = M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4)
    assert np.allclose(old(y), base(y), rtol=1e-9, atol=1e-12 * np.abs(base(y)).max())


def test_supernodal_normal_factor_applies_the_same_preconditioner_and_reaches_the_same_minimum(monkeypatch):
    """:data:`SUPERNODAL_FACTOR_MIN_ROWS`: the normals' factor by CHOLMOD's supernodal method applies the same
    preconditioner as cholespy's simplicial factor (to rounding), also deferred and then factorised,
    and the denoise preset ends at the same minimum in the same steps."""
    mesh = irregular_torus_mesh(300)
    prob, x, B = _state(mesh, 2)
    V = prob.V
    free = np.ones(6 * V)
    blocks, rho = M.compact_blocks(prob, x, B)
    y = np.random.default_rng(6).standard_normal(6 * V)
    applied = {}
    for supernodal in (False, True):
        monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS", 0 if supernodal else None)
        f = M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4)
        deferred = M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4, deferred=True)
        deferred.factorize()
        assert f.factor.supernodal == supernodal and deferred.factor.supernodal == supernodal
        applied[supernodal] = f(y), deferred(y)
    for a, b in zip(applied[False], applied[True], strict=True):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-10 * np.abs(a).max())

    noisy, _ = add_noise(ellipsoid_mesh(3), 0.1, 0.0, seed=2)
    runs = {}
    for supernodal in (False, True):
        monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS", 0 if supernodal else None)
        runs[supernodal] = M.optimize_mesh_and_normals(noisy, weights="denoise", free_boundary=True,
                                                       solver="cg-factor")
    r0, r1 = runs[False], runs[True]
    assert r1.iterations == r0.iterations
    assert r1.objective == pytest.approx(r0.objective, rel=1e-7)
    assert np.abs(r1.vertices - r0.vertices).max() < 1e-6 * noisy.mean_edge_length
    # the size rule: cholespy's factor below the threshold of rows, the supernodal one from it on (on an
    # optimised BLAS the lower of the two thresholds)
    monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS_OPTIMISED_BLAS", 10**9)
    monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS", 2 * V + 2)
    assert not M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4).factor.supernodal
    monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS", 2 * V)
    assert M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4).factor.supernodal
    monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS", 2 * V + 2)
    monkeypatch.setattr(M, "SUPERNODAL_FACTOR_MIN_ROWS_OPTIMISED_BLAS", 2 * V)
    on_optimised = M._NormalFactor(prob, x, blocks, rho, B, free, 1e-4).factor.supernodal
    assert on_optimised == (M.optimised_blas() is not None)


def test_factor_reuse_reaches_the_same_denoised_surface_with_fewer_factorizations(monkeypatch):
    """With the factor reused over steps and solves (``FACTOR_REUSE``) the denoise preset ends at the
    same minimum as with a new factor every step, and the H error against the exact ellipsoid is
    the same; fewer factorisations are built."""
    surf = ellipsoid()
    clean = ellipsoid_mesh(3)
    noisy, _ = add_noise(clean, 0.1, 0.0, seed=2)
    built = _count_calls(monkeypatch, "_NormalFactor")
    runs = {}
    for reuse in (False, True):
        monkeypatch.setattr(M, "FACTOR_REUSE", reuse)
        built.clear()
        r = M.optimize_mesh_and_normals(noisy, weights="denoise", free_boundary=True, solver="cg-factor",
                                        solver_rtol=1e-5, tolerance=1e-12)
        H = face_curvatures(r.vertices, noisy.faces, r.normals).H
        b = r.vertices[noisy.faces].mean(axis=1)
        runs[reuse] = (r, relative_rms_error(H, surf.curvature(surf.project(b))[0]), len(built))
    (r0, e0, n0), (r1, e1, n1) = runs[False], runs[True]
    print(f"factor reuse: H error {e0:.4f} → {e1:.4f}, factorisations {n0} → {n1}, "
          f"steps {r0.iterations} → {r1.iterations}")
    assert r1.objective == pytest.approx(r0.objective, rel=1e-7)
    assert np.abs(r1.vertices - r0.vertices).max() < 1e-3 * noisy.mean_edge_length
    assert abs(e1 - e0) < 1e-3 * e0
    assert n1 < n0


@pytest.mark.parametrize("weights", [None, {"orthogonality": 0.0}, {"normal_proximity": 0.0, "mesh_fairing": 0.0}])
def test_jacobian_from_its_layout_equals_the_assembled_one(weights):
    """Version 2: the Jacobian filled into the pattern built at the first state equals the one
    assembled block by block at another state, entry for entry."""
    mesh = irregular_torus_mesh(500)
    prob, x, _ = _state(mesh, 2, weights=weights)
    prob.jacobian(x)
    assert prob._layout and prob._layout.ok
    x2 = x + 0.01 * np.random.default_rng(3).standard_normal(x.size)
    J, R = prob.jacobian(x2), prob.assembled_jacobian(x2)
    assert J.shape == R.shape and J.nnz == R.nnz
    assert abs(J - R).max() == 0.0


@pytest.mark.parametrize("weights", [None, {"mesh_fairing": 3.0, "normal_fairing": 0.03},
                                     {"orthogonality": 0.0}, {"normal_proximity": 0.0, "mesh_fairing": 0.0}])
def test_stacked_jacobian_applies_the_assembled_one(weights):
    """Version 2 with ``stacked``: the Jacobian whose quadratic terms' rows are applied from ``L`` and
    whose orthogonality rows from the faces' edges and mean normals (not stored) gives the products
    ``J dx`` and ``Jᵀ y`` of the one assembled block by block, its rows are that matrix entry for
    entry, and ``J dx`` is the derivative of the residual vector (central differences)."""
    import weakref

    mesh = irregular_torus_mesh(400)
    prob, x, _ = _state(mesh, 2, weights=weights)
    rng = np.random.default_rng(11)
    x2 = x + 0.02 * rng.standard_normal(x.size)
    J, R = prob.jacobian(x2, stacked=True), prob.assembled_jacobian(x2)
    assert isinstance(J, M._StackedJacobian) and J.shape == R.shape
    # stored: the normality and unit-length rows only
    F, V = mesh.n_faces, mesh.n_vertices
    assert J.stored_entries == 18 * F + 3 * V < 0.5 * R.nnz
    assert abs(J.tocsr() - R).max() < 1e-15 * abs(R).max()
    for _ in range(3):
        dx, y = rng.standard_normal(R.shape[1]), rng.standard_normal(R.shape[0])
        assert np.abs(J @ dx - R @ dx).max() < 1e-12 * np.abs(R @ dx).max()
        assert np.abs(J.T @ y - R.T @ y).max() < 1e-12 * np.abs(R.T @ y).max()
        h = 1e-6
        fd = (prob.residual(x2 + h * dx) - prob.residual(x2 - h * dx)) / (2 * h)
        assert np.abs(J @ dx - fd).max() < 1e-6 * np.abs(fd).max()
    # no reference cycle: a step's Jacobian is freed as soon as it is dropped (not by the collector)
    ref = weakref.ref(J)
    del J
    assert ref() is None


def test_a_new_factor_is_built_after_the_old_one_is_released(monkeypatch):
    """When a step builds a new normals' factor, the old one is no longer held (two factors and the
    new one's matrix at once were the memory's peak)."""
    import gc
    import weakref

    noisy, _ = add_noise(irregular_torus_mesh(600), 0.1, 0.0, seed=3)
    alive_at_build = []
    refs = []
    original = M._NormalFactor.__init__

    def init(self, *args, **kw):
        gc.collect()
        alive_at_build.append(sum(r() is not None for r in refs))
        original(self, *args, **kw)
        refs.append(weakref.ref(self))

    monkeypatch.setattr(M._NormalFactor, "__init__", init)
    monkeypatch.setattr(M, "DEFER_FACTOR", False)
    monkeypatch.setattr(M, "FACTOR_REUSE", False)  # a new factor every step
    M.optimize_mesh_and_normals(noisy, weights="denoise", free_boundary=True, solver="cg-factor", max_iterations=4)
    assert len(alive_at_build) >= 3
    assert max(alive_at_build) == 0


def test_cancellable_run_in_a_worker_process_matches_and_cancels(monkeypatch):
    """Above ``CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES`` a cancellable run goes to a child process
    (congviz.core.moving_worker): the same result as the run in this process, the progress reports
    forwarded; a cancel after the first step kills the child and returns its last accepted state."""
    m = irregular_torus_mesh(400)
    noisy, _ = add_noise(m, 0.1, 0.0, seed=4)
    kw = dict(weights="denoise", free_boundary=True, max_iterations=8)
    here = M.optimize_mesh_and_normals(noisy, **kw)
    monkeypatch.setattr(M, "CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES", 10)
    calls = []
    there = M.optimize_mesh_and_normals(noisy, progress=calls.append, cancel=threading.Event(), **kw)
    assert there.solver == here.solver and there.iterations == here.iterations == len(calls)
    assert there.objective == pytest.approx(here.objective, rel=1e-10)
    assert np.allclose(there.vertices, here.vertices, rtol=0, atol=1e-9 * noisy.mean_edge_length)
    assert [p.iteration for p in calls] == list(range(1, len(calls) + 1))
    # the stops of --denoise reach the child
    stops = dict(kw, normals_deviation_stop=0.0, step_tolerance=M.DENOISE_STEP_TOLERANCE)
    here_s = M.optimize_mesh_and_normals(noisy, **stops)
    there_s = M.optimize_mesh_and_normals(noisy, cancel=threading.Event(), **stops)
    assert here_s.settled and there_s.settled and there_s.iterations == here_s.iterations < here.iterations
    stop = threading.Event()
    seen = []

    def progress(p):
        seen.append(p)
        stop.set()

    cut = M.optimize_mesh_and_normals(noisy, progress=progress, cancel=stop, **kw)
    assert cut.cancelled and not cut.converged and cut.iterations >= 1
    assert cut.iterations < here.iterations
    # the state of an accepted step: moved vertices, not the input
    assert np.abs(cut.vertices - noisy.vertices).max() > 1e-3 * noisy.mean_edge_length


def test_worker_process_failure_is_a_clear_error(monkeypatch, tmp_path):
    from congviz.core import moving_worker

    m = irregular_torus_mesh(200)
    monkeypatch.setattr(M, "CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES", 10)
    monkeypatch.setattr(moving_worker.sys, "executable", str(tmp_path / "no-python"))
    with pytest.raises(RuntimeError, match="worker process"):
        M.optimize_mesh_and_normals(m, weights="denoise", cancel=threading.Event(), max_iterations=2)


def test_jacobian_from_its_layout_matches_finite_differences():
    """The version-2 Jacobian filled into its pattern is the derivative of the residual vector
    (central differences along random directions)."""
    mesh = irregular_torus_mesh(300)
    prob, x, _ = _state(mesh, 2)
    prob.jacobian(x)  # builds the layout at x
    rng = np.random.default_rng(7)
    x2 = x + 0.02 * rng.standard_normal(x.size)
    J = prob.jacobian(x2)
    assert prob._layout
    for _ in range(3):
        d = rng.standard_normal(x.size)
        h = 1e-6
        fd = (prob.residual(x2 + h * d) - prob.residual(x2 - h * d)) / (2 * h)
        assert np.abs(J @ d - fd).max() < 1e-6 * np.abs(fd).max()


# ----------------------------------------------------------------------------- the denoise stops
def _noisy_ellipsoid():
    noisy, _ = add_noise(ellipsoid_mesh(3), 0.1, 0.0, seed=2)
    return noisy, ellipsoid()


def _surface_distance(surf, points) -> float:
    """RMS distance of ``points`` to the exact surface."""
    return float(np.sqrt(np.mean(np.sum((points - surf.project(points)) ** 2, axis=1))))


def test_normals_deviation_stop_ends_once_the_vertices_settle():
    """``normals_deviation_stop``: a threshold the normals never exceed changes nothing (bit for bit);
    one they always exceed ends the run at the first step that moves no vertex by
    ``VERTICES_SETTLED`` edge lengths, without the Bregman solve, with vertices as close to the exact
    ellipsoid as the full run's (the caller re-estimates the normals from them)."""
    noisy, surf = _noisy_ellipsoid()
    kw = dict(weights="denoise", free_boundary=True)
    full = M.optimize_mesh_and_normals(noisy, **kw)
    never = M.optimize_mesh_and_normals(noisy, normals_deviation_stop=180.0, **kw)
    early = M.optimize_mesh_and_normals(noisy, normals_deviation_stop=0.0, **kw)
    h = noisy.mean_edge_length
    d_full, d_early = _surface_distance(surf, full.vertices), _surface_distance(surf, early.vertices)
    print(f"\nnormals_deviation_stop: steps {full.iterations} → {early.iterations}, distance to the ellipsoid "
          f"{d_full / h:.4f} → {d_early / h:.4f} h (noisy {_surface_distance(surf, noisy.vertices) / h:.4f} h)")
    assert never.iterations == full.iterations and not never.settled and not full.settled
    np.testing.assert_array_equal(never.vertices, full.vertices)
    assert early.settled and early.converged and early.iterations < full.iterations
    assert np.abs(early.vertices - full.vertices).max() < 0.05 * h
    assert d_early < 1.05 * d_full


def _solve_lengths(monkeypatch):
    """Records the Gauss-Newton steps of every solve of the next runs."""
    lengths, real = [], M._gauss_newton

    def counting(*a, **k):
        out = real(*a, **k)
        lengths.append(out[2])
        return out

    monkeypatch.setattr(M, "_gauss_newton", counting)
    return lengths


def test_step_tolerance_ends_the_first_solve_only(monkeypatch):
    """``step_tolerance`` ends a solve that a Bregman solve follows after a step below it (a huge
    tolerance: after one step), never the last solve (without a Bregman step: the same run bit for
    bit); ``--denoise``'s value leaves the H error against the exact ellipsoid within 1 % of the
    run without it."""
    noisy, surf = _noisy_ellipsoid()
    lengths = _solve_lengths(monkeypatch)
    kw = dict(weights="denoise", free_boundary=True)

    def h_error(r):
        b = r.vertices[noisy.faces].mean(axis=1)
        return relative_rms_error(face_curvatures(r.vertices, noisy.faces, r.normals).H,
                                  surf.curvature(surf.project(b))[0])

    full = M.optimize_mesh_and_normals(noisy, **kw)
    full_lengths = list(lengths)
    lengths.clear()
    loose = M.optimize_mesh_and_normals(noisy, step_tolerance=M.DENOISE_STEP_TOLERANCE, **kw)
    loose_lengths = list(lengths)
    lengths.clear()
    M.optimize_mesh_and_normals(noisy, step_tolerance=10.0, **kw)
    assert lengths[0] == 1 and len(lengths) == 2
    print(f"\nstep tolerance: steps per solve {full_lengths} → {loose_lengths}, H error "
          f"{100 * h_error(full):.3f} → {100 * h_error(loose):.3f} %")
    assert loose_lengths[0] <= full_lengths[0] and loose.converged
    assert abs(h_error(loose) - h_error(full)) < 0.01 * h_error(full)
    one = {"weights": {**M.WEIGHT_PRESETS["denoise"], "bregman_steps": 0}, "free_boundary": True}
    a = M.optimize_mesh_and_normals(noisy, **one)
    b = M.optimize_mesh_and_normals(noisy, step_tolerance=10.0, **one)
    assert a.iterations == b.iterations > 1
    np.testing.assert_array_equal(a.vertices, b.vertices)


def test_faired_normals_deviation_is_the_median_angle():
    """The median angle to the area-weighted normals: 0 for those normals (any length), the tilt for
    normals all tilted by it, 180° for the flipped ones."""
    mesh = icosphere_mesh(2)
    n = mesh.area_weighted_normals
    assert M.faired_normals_deviation(mesh, 3.0 * n) == pytest.approx(0.0, abs=1e-5)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = np.cross(n, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    tilt = np.radians(12.0)
    assert M.faired_normals_deviation(mesh, np.cos(tilt) * n + np.sin(tilt) * t) == pytest.approx(12.0, abs=1e-6)
    assert M.faired_normals_deviation(mesh, -n) == pytest.approx(180.0, abs=1e-5)


def test_deferred_factor_uses_the_diagonal_blocks_of_its_matrix_and_reaches_the_same_minimum(monkeypatch):
    """Before the first factor the turns are preconditioned by the 2×2 diagonal blocks of the factor's
    matrix (equal to those of the dense matrix); factorising only when CG needs more iterations
    reaches the same minimum with no more factorisations."""
    from congviz.core.linalg import block_jacobi

    mesh = irregular_torus_mesh(300)
    prob, x, B = _state(mesh, 2)
    V = prob.V
    lower = M._tangential_lower(prob, x, B, np.ones(2 * V))
    dense = lower.toarray()
    dense = dense + np.tril(dense, -1).T
    blocks = np.stack([dense[2 * v:2 * v + 2, 2 * v:2 * v + 2] for v in range(V)])
    y = np.random.default_rng(0).standard_normal(2 * V)
    np.testing.assert_allclose(M._diagonal_blocks_inverse(lower, V)(y), block_jacobi(blocks)(y), rtol=1e-12)

    noisy, _ = add_noise(ellipsoid_mesh(3), 0.1, 0.0, seed=2)
    built = _count_calls(monkeypatch, "SparseCholesky")
    runs = {}
    for defer in (False, True):
        monkeypatch.setattr(M, "DEFER_FACTOR", defer)
        built.clear()
        r = M.optimize_mesh_and_normals(noisy, weights="denoise", free_boundary=True, solver="cg-factor")
        runs[defer] = (r, len(built))
    (r0, n0), (r1, n1) = runs[False], runs[True]
    print(f"\ndeferred factor: factorisations {n0} → {n1}, steps {r0.iterations} → {r1.iterations}")
    assert r1.objective == pytest.approx(r0.objective, rel=1e-7)
    assert np.abs(r1.vertices - r0.vertices).max() < 1e-3 * noisy.mean_edge_length
    assert n1 <= n0


@pytest.mark.parametrize("boundary", [False, True])
def test_fairing_ring_is_the_compensated_one_ring_of_the_normal_fairing(boundary):
    """:func:`_fairing_ring` is ``LᵀL`` on the diagonal and the edges with the row sums of its dropped
    (non-negative) 2-ring entries added to the diagonal: positive semidefinite and zero on constant
    fields; :func:`_tangential_lower` adds it, ``⊗ I₃`` projected into the frames ``ρ_v T_v``, to the
    1-ring terms, and the factor's matrix stays positive definite."""
    mesh = disk_with_holes(8) if boundary else irregular_torus_mesh(300)
    prob, x, B = _state(mesh, 2)
    V = prob.V
    edges, c, diagonal = M._fairing_ring(prob)
    G = np.zeros((V, V))
    G[edges[:, 0], edges[:, 1]] = G[edges[:, 1], edges[:, 0]] = -c
    G[np.arange(V), np.arange(V)] = diagonal
    LtL = (prob.L.T @ prob.L).toarray()
    ring = np.eye(V, dtype=bool)
    ring[edges[:, 0], edges[:, 1]] = ring[edges[:, 1], edges[:, 0]] = True
    dropped = np.where(ring, 0.0, LtL)
    assert dropped.min() >= 0.0 and dropped.max() > 0.0
    expected = np.where(ring, LtL, 0.0) + np.diag(dropped.sum(axis=1))
    np.testing.assert_allclose(G, expected, rtol=0, atol=1e-14)
    assert np.abs(G @ np.ones(V)).max() < 1e-13 and np.linalg.eigvalsh(G).min() > -1e-12
    Pi = np.zeros((3 * V, 2 * V))
    for v in range(V):
        Pi[3 * v:3 * v + 3, 2 * v:2 * v + 2] = B[v, :, :2]
    base = M._tangential_lower(prob, x, B, np.zeros(2 * V)).toarray()
    with_ring = M._tangential_lower(prob, x, B, np.zeros(2 * V), 0.7).toarray()
    ref = np.tril(0.7 * Pi.T @ np.kron(G, np.eye(3)) @ Pi)
    assert np.abs(with_ring - base - ref).max() < 1e-12 * np.abs(ref).max()
    lower = M._tangential_lower(prob, x, B, np.full(2 * V, 1e-6), M._FAIRING_SHARE * prob.w["normal_fairing"])
    full = lower.toarray()
    assert np.linalg.eigvalsh(full + np.tril(full, -1).T).min() > 0.0


def test_fairing_ring_in_the_factor_saves_cg_iterations_and_reaches_the_same_minimum(monkeypatch):
    """The normals' factor with the fairing's 1-ring matrix against the factor with only a share of the
    fairing's diagonal (what it replaced): the same minimum of a small ``denoise`` run, fewer CG
    iterations (docs/moving-vertices.md "Scan scale")."""
    noisy, _ = add_noise(torus_mesh(40, 20), 0.1, 0.0, seed=3)
    runs = {}
    real = M._tangential_lower
    for ring in (True, False):
        if not ring:
            def diagonal_share(prob, x, B, shift, fairing=0.0):
                rho2 = np.einsum("vi,vi->v", B[:, :, 0], B[:, :, 0])
                return real(prob, x, B, shift + np.repeat(fairing * M._fairing_column_sums(prob) * rho2, 2))

            monkeypatch.setattr(M, "_tangential_lower", diagonal_share)
        runs[ring] = M.optimize_mesh_and_normals(noisy, weights="denoise", free_boundary=True, solver="cg-factor")
    new, old = runs[True], runs[False]
    print(f"\nfairing ring in the factor: CG iterations {old.cg_iterations} → {new.cg_iterations}, "
          f"steps {old.iterations} → {new.iterations}")
    assert new.objective == pytest.approx(old.objective, rel=1e-5)
    assert np.abs(new.vertices - old.vertices).max() < 1e-2 * noisy.mean_edge_length
    assert new.cg_iterations < old.cg_iterations


@pytest.mark.parametrize("chunk", [1, 3, 1 << 16])
def test_lower_pattern_places_every_group_entry_in_the_lower_triangle(chunk, monkeypatch):
    """:func:`_lower_pattern` (built from the sorted vertex pairs, not the entries, a block of groups at a
    time): sorted row-major entries without repeats, and values summed into its targets give the dense
    lower triangle of the same sums, for groups of 3 and 4 corners, a group with a repeated vertex, the
    fairing's edges, an unreferenced vertex and the diagonal."""
    monkeypatch.setattr(M, "_PATTERN_CHUNK", chunk)
    V = 9  # vertex 8 is in no group
    groups = [np.array([[0, 1, 2], [2, 1, 3], [3, 4, 2], [5, 5, 6]]), np.array([[6, 7, 0, 2], [1, 4, 7, 3]])]
    edges = np.array([[1, 0], [2, 0], [2, 1], [7, 6], [6, 5], [8, 3]])

    class _Prob:
        pass

    prob = _Prob()
    prob.V = V
    rows, cols, targets = M._lower_pattern(prob, groups, edges)
    n = 2 * V
    keys = rows.astype(np.int64) * n + cols
    assert np.all(rows >= cols) and np.all(np.diff(keys) > 0)
    rng = np.random.default_rng(0)
    dense, data = np.zeros((n, n)), np.zeros(rows.size)
    for g, target in zip(groups, targets, strict=False):
        ids = (2 * g[:, :, None] + np.arange(2)).reshape(len(g), -1)
        il, jl = np.tril_indices(ids.shape[1])
        vals = rng.standard_normal((len(g), il.size))
        data += np.bincount(target, vals.reshape(-1), minlength=rows.size)
        r, c = ids[:, il], ids[:, jl]
        np.add.at(dense, (np.maximum(r, c), np.minimum(r, c)), vals)
    blocks = rng.standard_normal((len(edges), 2, 2))
    data += np.bincount(targets[-2], blocks.reshape(-1), minlength=rows.size)
    for (v, w), b in zip(edges, blocks, strict=True):
        dense[2 * v:2 * v + 2, 2 * w:2 * w + 2] += b
    diagonal = rng.standard_normal(n)
    data += np.bincount(targets[-1], diagonal, minlength=rows.size)
    dense[np.arange(n), np.arange(n)] += diagonal
    built = np.zeros((n, n))
    built[rows, cols] = data
    np.testing.assert_allclose(built, dense, rtol=0, atol=1e-14)
    assert M._lower_pattern(prob, groups, edges) is prob._lower  # built once
