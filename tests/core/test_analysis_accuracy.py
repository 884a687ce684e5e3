"""The default analysis on irregular triangulations, noisy data and real models.

Errors are relative RMS over faces (|est − true| / max |true|, %), as in benchmarks/accuracy.py and
docs/accuracy.md; the anchors are congviz's jet fit (24 neighbours, degree 3) and libigl's
``principal_curvature``, both averaged to faces, on the same meshes.
"""

from pathlib import Path

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.analysis import (
    CLEAN_REGULARIZATION,
    EXACT_REGULARIZATION,
    NOISY_REGULARIZATION,
    Analysis,
    analyze,
    denoise_settings,
)
from congviz.core.curvature import beta_angles
from congviz.core.estimators import estimate_face_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.policy import noise_patch

ASSETS = Path(__file__).resolve().parents[2] / "assets"
IRREGULAR = {
    "ellipsoid": (lambda: S.irregular_ellipsoid_mesh(2500), S.ellipsoid()),
    "torus": (lambda: S.irregular_torus_mesh(3000), S.torus()),
}


def _err(mesh, surf, H, K):
    Ht, Kt = surf.curvature(surf.project(mesh.face_barycenters))
    return 100 * S.relative_rms_error(H, Ht), 100 * S.relative_rms_error(K, Kt)


#: Seed of the vertex noise on the IRREGULAR meshes: not their points' seed 0. With seed 0 the noise
#: was the irregular ellipsoid's own Gaussian point vectors, radial and outward (docs/accuracy.md).
NOISE_SEED = 1


def _noisy(mesh, sigma=0.1, seed=NOISE_SEED):
    rng = np.random.default_rng(seed)
    v = mesh.vertices + sigma * mesh.mean_edge_length * rng.standard_normal(mesh.vertices.shape)
    return TriMesh(v, mesh.faces, name=mesh.name)


def _igl(mesh):
    igl = pytest.importorskip("igl")
    _, _, k1, k2, *_ = igl.principal_curvature(mesh.vertices, mesh.faces)
    return (-0.5 * (k1 + k2))[mesh.faces].mean(axis=1), (k1 * k2)[mesh.faces].mean(axis=1)


@pytest.mark.parametrize("name", sorted(IRREGULAR))
def test_irregular_meshes_are_closed_outward_and_have_slivers(name):
    make, surf = IRREGULAR[name]
    m = make()
    chi = m.n_vertices - m.n_edges + m.n_faces
    assert chi == (2 if name == "ellipsoid" else 0)
    assert not m.boundary_vertex_mask.any()
    # every face is wound with the outward normal, and its vertices lie on the surface
    n = surf.normal(m.face_barycenters)
    assert np.all(np.einsum("ij,ij->i", n, m.face_cross) > 0)
    f, _, _ = surf.value_grad_hess(m.vertices)
    assert np.abs(f).max() < 1e-10
    q = S.face_quality(m)
    assert 0.06 < np.mean(q < 0.3) < 0.15 and q.min() < 0.05
    # seeded: the same mesh every time
    np.testing.assert_array_equal(make().faces, m.faces)


@pytest.mark.parametrize("name", sorted(IRREGULAR))
def test_default_is_at_least_as_accurate_as_jet_fit_on_clean_irregular_meshes(name):
    make, surf = IRREGULAR[name]
    m = make()
    r = analyze(m)
    s = r.summary()
    assert not s["noisy"] and s["regularization"] == CLEAN_REGULARIZATION and s["patch"] == "curved"
    assert not r.warnings and r.converged
    h, k = _err(m, surf, r.H, r.K)
    j = estimate_face_curvatures(m, "jet")
    hj, kj = _err(m, surf, j.H, j.K)
    hl, _ = _err(m, surf, *_igl(m))
    print(f"{name}: default H {h:.3f} K {k:.3f}; jet H {hj:.3f} K {kj:.3f}; libigl H {hl:.3f}")
    assert h <= hj and h <= hl
    assert k <= kj
    # the vertex-star Steiner ratios beat the area-weighted means over edge neighbours, which keep
    # the per-face O(h) error of Eq. 13 on irregular triangles (the ``edges`` patch)
    e = analyze(m, patch="edges")
    he, ke = _err(m, surf, e.H, e.K)
    assert h < 0.85 * he and k < 0.85 * ke
    # the paper's set-up (area normals, mu 1e-3, per face) is an order of magnitude worse here
    old = analyze(m, normals="area", regularization=1e-3, patch="face")
    assert _err(m, surf, old.H, old.K)[0] > 4 * h


@pytest.mark.parametrize("n_points, seed", [(3000, 5), (6000, 1)])
def test_default_beats_jet_fit_on_other_irregular_tori(n_points, seed):
    # another sample and a finer one: the jet fit's K converges fast here (O(h²)), the Steiner
    # ratios interpolated from the star centroids keep up
    m, surf = S.irregular_torus_mesh(n_points, seed=seed), S.torus()
    r = analyze(m)
    j = estimate_face_curvatures(m, "jet")
    (h, k), (hj, kj) = _err(m, surf, r.H, r.K), _err(m, surf, j.H, j.K)
    assert h <= hj and k <= kj, (h, k, hj, kj)


def test_default_keeps_the_regular_meshes_accurate():
    for m, surf, tol in ((S.icosphere_mesh(4), S.sphere(), 0.2), (S.ellipsoid_mesh(4), S.ellipsoid(), 1.0),
                         (S.torus_mesh(110, 55), S.torus(), 3.0)):
        r = analyze(m)
        h, k = _err(m, surf, r.H, r.K)
        assert h < tol and k < tol, (m.name, h, k)


def test_exact_normality_is_one_switch_away():
    m = S.irregular_ellipsoid_mesh(1200, seed=2)
    d = analyze(m)
    x = analyze(m, exact_normality=True)
    sd, sx = d.summary(), x.summary()
    assert sx["regularization"] == EXACT_REGULARIZATION and sx["patch"] == "face"
    assert sx["regularization_rule"] == "exact" and sd["regularization_rule"] == "auto"
    # the trade-off: a much more normal congruence, bought with larger turns of the normals
    assert x.residual_c < 0.05 * d.residual_c
    assert sx["normal_turn_mean"] > 10 * sd["normal_turn_mean"]
    # a given μ wins over the rule
    assert analyze(m, exact_normality=True, regularization=0.5).summary()["regularization"] == 0.5


def test_tradeoff_is_reported_in_summary_and_npz(tmp_path):
    m = S.irregular_torus_mesh(800, seed=4)
    r = analyze(m)
    s = r.summary()
    for key in ("residual_c_initial", "residual_c", "beta_mean_initial", "beta_max_initial", "beta_mean",
                "normal_turn_mean", "normal_turn_max", "regularization", "patch", "noise_level", "noise_ratio"):
        assert s[key] is not None, key
    np.testing.assert_allclose(r.beta_initial, beta_angles(m.vertices, m.faces, r.normals_initial))
    assert s["beta_mean_initial"] == pytest.approx(float(np.mean(r.beta_initial)))
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", r.normals, r.normals_initial), -1, 1)))
    assert s["normal_turn_mean"] == pytest.approx(float(turn.mean()), rel=1e-6, abs=1e-9)
    assert s["residual_c"] < s["residual_c_initial"]
    r.save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz", allow_pickle=False) as z:
        np.testing.assert_allclose(z["beta_initial"], r.beta_initial)
        np.testing.assert_allclose(z["normal_turn"], r.normal_turn)
    back = Analysis.load(tmp_path / "r.npz")
    assert back.summary()["normal_turn_mean"] == pytest.approx(s["normal_turn_mean"])
    assert back.summary()["residual_c_initial"] == pytest.approx(s["residual_c_initial"])
    assert back.patch == "curved" and back.regularization == CLEAN_REGULARIZATION


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(IRREGULAR))
def test_noisy_irregular_meshes_default_and_denoise(name):
    make, surf = IRREGULAR[name]
    m = _noisy(make())
    j = estimate_face_curvatures(m, "jet")
    best = min(_err(m, surf, j.H, j.K)[0], _err(m, surf, *_igl(m))[0])
    r = analyze(m)
    s = r.summary()
    # white noise of 0.1 edge lengths: μ near the rule's floor (inverse-variance weighting), 3-ring patches
    assert s["noisy"] and NOISY_REGULARIZATION <= s["regularization"] < 0.005
    assert s["patch"] == noise_patch(r.noise.patch_level) and s["patch"] in ("ring3", "ring4")
    assert any("--denoise" in w for w in r.warnings)
    h = _err(m, surf, r.H, r.K)[0]
    dn = analyze(m, denoise_settings())
    assert dn.settings.move_vertices and dn.settings.free_boundary
    # the only warning is the repair of a few initial normals (noise folds a few tiny triangles, so the
    # area-weighted normal that orients the jet points inward there): turned over before the
    # optimisation, they point outward, and no optimised normal flips
    assert all(w.startswith(f"{m.name}: ") and "initial normal" in w or "jet-fit normal" in w for w in dn.warnings)
    assert not any("flipped" in w for w in r.warnings + dn.warnings)
    assert dn.repaired_normals <= 10 and not dn.flipped.any()
    out = surf.normal(surf.project(m.vertices))
    assert np.all(np.einsum("ij,ij->i", dn.normals_initial, out) > 0)
    hd = _err(dn.mesh, surf, dn.H, dn.K)[0]
    assert dn.patch == "ring3" and dn.summary()["weights"]["bregman_steps"] == 1
    print(f"{name} noise 0.1: default {h:.2f} %, denoise {hd:.2f} %, better anchor {best:.2f} %")
    assert h <= 2 * best
    # --denoise at most half of the better of jet fit and libigl (measured: ellipsoid 2.20 vs
    # libigl 4.78 %, torus 4.01 vs 19.6 %); on the torus the default's 4-ring average is as good in H
    # (3.71 against 4.01 %, K 6.53 against 6.26 %), on the ellipsoid --denoise is far better (2.2 vs 3.42 %)
    assert hd <= 0.5 * best and hd < 1.1 * h
    # the Bregman step is what gets there on the ellipsoid (without it: 2.57 %, ring2 patch)
    old = analyze(m, denoise_settings(weights="bregman_steps=0"), patch="ring2")
    assert hd < _err(old.mesh, surf, old.H, old.K)[0]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["irregular torus 0.3", "irregular ellipsoid 0.3", "open cylinder 0.1"])
def test_noisy_default_is_within_twice_the_better_anchor(case):
    # the default on noisy data: flagged (a warning naming --denoise), averaged over 3-4 rings
    # (Steiner ratios, telescoping to the ring's boundary), within 2x the better of jet fit and libigl
    if case.startswith("open"):
        clean, surf = S.cylinder_mesh(64, 32), S.cylinder()
    else:
        clean, surf = IRREGULAR[case.split()[1]][0](), IRREGULAR[case.split()[1]][1]
    m = _noisy(clean, float(case.split()[-1]))
    r = analyze(m)
    assert r.summary()["noisy"] and any("--denoise" in w for w in r.warnings)
    assert r.patch == noise_patch(r.noise.patch_level) and r.patch in ("ring3", "ring4")
    j = estimate_face_curvatures(m, "jet")
    Ht, _ = surf.curvature(surf.project(m.face_barycenters))  # H only: the cylinder's K is 0
    h, hj, hl = (100 * S.relative_rms_error(x[0], Ht) for x in ((r.H, r.K), (j.H, j.K), _igl(m)))
    print(f"{case}: default H {h:.2f} %, jet {hj:.2f} %, libigl {hl:.2f} %")
    assert h <= 2 * min(hj, hl)
    # the old noisy patch (area-weighted means over the vertex star) was far worse at 0.3
    if case == "irregular torus 0.3":
        old = analyze(m, patch="star")
        assert h < 0.5 * 100 * S.relative_rms_error(old.H, Ht)


@pytest.mark.parametrize("sigma, flagged", [(0.003, False), (0.03, True)])
def test_mild_noise_is_seen_by_the_offset_correlation(sigma, flagged):
    # σ 0.003-0.03 edge lengths: the residual ratio stays below a real scan's, but the vertices' offsets
    # from their jets are anti-correlated between neighbours: the white part of the residual is σ
    m = _noisy(S.irregular_ellipsoid_mesh(1500, seed=1), sigma, seed=0)
    r = analyze(m)
    s = r.summary()
    assert s["noise_ratio"] < 0.45 and s["noise_correlation"] < -0.3
    assert 0.5 * sigma < s["noise_white_level"] < 1.5 * sigma
    assert r.patch == noise_patch(r.noise.patch_level) and r.patch.startswith("ring")
    assert s["noisy"] == flagged
    assert any("--denoise" in w for w in r.warnings) == flagged
    assert s["regularization"] == pytest.approx(min(100.0, max(1e-3, 1e-5 / s["noise_white_level"] ** 2)))
    clean = analyze(S.irregular_ellipsoid_mesh(1500, seed=1)).summary()
    assert not clean["noisy"] and clean["noise_correlation"] > 0.3 and clean["noise_white_level"] == 0.0
    # a clean mesh written with 4 decimals (1e-3 edge lengths of rounding) is white but far below any
    # noise that matters: μ stays at the clean value
    q = TriMesh(np.round(S.irregular_ellipsoid_mesh(1500, seed=1).vertices, 4), m.faces)
    sq = analyze(q).summary()
    assert not sq["noisy"] and sq["patch"] == "curved" and sq["regularization"] == CLEAN_REGULARIZATION


def test_the_noise_rule_is_continuous_in_the_white_noise_level():
    from congviz.core.policy import NoiseEstimate, default_treatment, noise_patch, noise_regularization

    levels = np.geomspace(1e-4, 1.0, 200)
    mu = np.array([noise_regularization(w) for w in levels])
    assert np.all(np.diff(mu) <= 0) and mu[0] == CLEAN_REGULARIZATION and mu[-1] == NOISY_REGULARIZATION
    # no jump: neighbouring levels (1.05x apart) give μ within 1.1² of each other
    assert np.all(mu[:-1] / mu[1:] <= 1.05**2 * 1.0001)
    order = ["curved", "ring2", "ring3", "ring4"]
    ranks = [order.index(noise_patch(w)) for w in levels]
    assert ranks == sorted(ranks) and ranks[0] == 0 and ranks[-1] == 3
    # correlated residuals (detail, creases, coarse triangles) are no noise, however large
    assert NoiseEstimate(level=0.3, ratio=1.0, correlation=0.5).white_level == 0.0
    t = default_treatment(NoiseEstimate(level=0.3, ratio=1.0, correlation=0.5))
    assert t.regularization == CLEAN_REGULARIZATION and t.patch == "curved" and not t.noisy
    # anti-correlated ones are, in proportion to their share of the correlation
    assert NoiseEstimate(0.1, 0.6, -0.55).white_level == pytest.approx(0.1)
    assert NoiseEstimate(0.1, 0.6, -0.1375).white_level == pytest.approx(0.05)


def test_a_real_model_is_not_flagged():
    from congviz.core.io import load_mesh

    m, _ = load_mesh(ASSETS / "real" / "spot.obj")
    s = analyze(m).summary()
    assert not s["noisy"] and s["noise_correlation"] > 0.3 and s["patch"] == "curved"


def test_noise_detector_separates_noise_from_coarse_clean_meshes():
    coarse = S.irregular_torus_mesh(300, seed=5)  # ~8 edges around the tube: coarse, not noisy
    assert not analyze(coarse).summary()["noisy"]
    noisy = _noisy(S.icosphere_mesh(3))
    r = analyze(noisy)
    assert r.summary()["noisy"] and r.summary()["noise_ratio"] > 0.45


@pytest.mark.slow
def test_real_models_track_the_jet_fit():
    from scipy.stats import spearmanr

    from congviz.core.io import load_mesh

    paths = [ASSETS / "bunny.obj"] + sorted((ASSETS / "real").glob("*.obj"))
    rhos = {}
    for p in paths:
        m, _ = load_mesh(p)
        r = analyze(m)
        assert r.converged and not r.summary()["noisy"], p.name
        j = estimate_face_curvatures(m, "jet")
        ok = np.isfinite(r.H) & np.isfinite(j.H)
        rhos[p.stem] = spearmanr(r.H[ok], j.H[ok])[0]
    print(rhos)
    assert len(rhos) >= 6
    assert np.mean(list(rhos.values())) >= 0.8
    assert min(rhos.values()) > 0.6  # fandisk (CAD creases) is the lowest


def test_noisy_open_mesh_frees_the_boundary_normals():
    from congviz.core.noise import add_noise

    clean = S.cylinder_mesh(48, 24)
    noisy, _ = add_noise(clean, vertex_sigma=0.1, normal_sigma=0.0, seed=3)
    h_true = -0.5  # radius 1
    r = analyze(noisy)
    s = r.summary()
    assert s["noisy"] and s["free_boundary"] and not r.settings.free_boundary
    fixed = analyze(noisy, regularization=NOISY_REGULARIZATION)  # μ given: the noise rule is off
    assert not fixed.summary()["free_boundary"]

    def err(a):
        return float(np.sqrt(np.nanmean((a.H - h_true) ** 2)) / abs(h_true))

    # the same μ, only the boundary fixed: ~10 % more H error along the boundary's noise
    fixed_same_mu = analyze(noisy, regularization=r.regularization)
    assert not fixed_same_mu.summary()["free_boundary"]
    assert err(r) < 0.95 * err(fixed_same_mu) and err(r) < 0.95 * err(fixed)
    assert not analyze(clean).summary()["free_boundary"]  # clean: the paper's convention


def test_a_coarse_lattice_whose_residuals_alternate_is_not_noise():
    # a 320-face icosphere: the jet residuals anti-correlate between neighbouring vertices like white
    # noise (so the second fit runs), but they grow with the fit's scale like a smooth surface's
    r = analyze(S.icosphere_mesh(2))
    s = r.summary()
    assert s["noise_correlation"] < 0.0 and s["noise_scale_ratio"] > 3.0
    assert s["noise_white_level"] == 0.0 and s["patch"] == "curved" and s["regularization"] == CLEAN_REGULARIZATION
    # white noise keeps its residual at both scales
    noisy = analyze(_noisy(S.icosphere_mesh(4), 0.05, seed=2)).summary()
    assert noisy["noise_scale_ratio"] < 1.3 and noisy["noise_white_level"] > 0.03
    # a clean real model never runs the second fit (its offsets are correlated)
    from congviz.core.io import load_mesh

    spot = analyze(load_mesh(ASSETS / "real" / "spot.obj")[0]).summary()
    assert spot["noise_scale_ratio"] is None and spot["noise_white_level"] == 0.0


MARCHING_CUBES = {"sphere": S.sphere(), "ellipsoid": S.ellipsoid(), "torus": S.torus(), "blobby": S.blobby()}


def _marching_cubes_errors(surf, faces):
    m = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, faces))[0]
    r = analyze(m)
    j = estimate_face_curvatures(m, "jet")
    return r, _err(m, surf, r.H, r.K), _err(m, surf, j.H, j.K)


@pytest.mark.parametrize("name", sorted(MARCHING_CUBES))
def test_default_beats_the_jet_fit_on_clean_marching_cubes_meshes(name):
    # slivers, valence 3-9, tiny stars beside big ones, vertices on the surface: the default (curved
    # vertex stars) is below the jet fit in H and K (docs/accuracy.md, the marching-cubes table)
    r, (h, k), (hj, kj) = _marching_cubes_errors(MARCHING_CUBES[name], 5000)
    assert r.patch == "curved" and r.converged and not r.warnings
    assert h < hj and k < kj, (name, h, k, hj, kj)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["torus", "blobby"])
def test_default_on_marching_cubes_meshes_converges_under_refinement(name):
    # the two surfaces whose 80k-face meshes had K above the jet fit with straight star edges
    # (torus 0.200 against 0.165 %, blobby 0.092 against 0.088 %)
    errs = [_marching_cubes_errors(MARCHING_CUBES[name], n)[1:] for n in (5000, 20000, 80000)]
    for (coarse, _), (fine, _) in zip(errs[:-1], errs[1:], strict=True):
        assert fine[0] < 0.6 * coarse[0] and fine[1] < 0.6 * coarse[1], errs
    (h, k), (hj, kj) = errs[-1]
    assert h < 0.8 * hj and k < 0.9 * kj, errs
