"""The Steiner patch follows the resolution (docs/noise-rule.md, "The patch follows the resolution").

A vertex offset δ costs ~δ / r² in the curvature of a patch of radius r, the patch's smoothing bias
grows like r² κ² ΔH (H varying by ΔH on the length scale 1/κ): the best radius is ``(σ_w / b)^(1/4)``
edge lengths with ``b = (h κ)² h ΔH``, so at a given white-noise level σ_w the patch grows as the mesh
refines (b falls like h³). Raw marching-cubes vertices (off the surface by O(h²)) are the case that
matters: their σ_w falls like h, b like h³.
"""

from __future__ import annotations

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.mesh import TriMesh
from congviz.core.noise import add_noise
from congviz.core.policy import (
    PATCH_BY_NOISE,
    REFERENCE_BIAS_SCALE,
    NoiseEstimate,
    default_treatment,
    noise_estimate,
    noise_patch,
)

ORDER = [p for _, p in PATCH_BY_NOISE]


def _rank(patch: str) -> int:
    return ORDER.index(patch)


def _estimate(scale: float, variation: float | None = None) -> NoiseEstimate:
    """White noise of 0.004 edge lengths on a mesh of ``h κ`` = ``scale`` (``h ΔH`` = ``variation``,
    default ``scale``: H varying as much as κ)."""
    return NoiseEstimate(0.004, 0.5, -0.55, 1.05, curvature_scale=scale,
                         curvature_variation=scale if variation is None else variation)


def test_the_patch_level_grows_as_the_mesh_refines_and_never_shrinks():
    base = NoiseEstimate(0.004, 0.5, -0.55, 1.05)  # white noise of 0.004 edge lengths
    scales = np.geomspace(0.5, 0.005, 60)  # h κ: coarse to fine
    levels = np.array([_estimate(s).patch_level for s in scales])
    assert np.all(np.diff(levels) >= 0)  # monotone in the resolution
    assert np.all(levels >= base.white_level)  # never a smaller patch than σ_w alone gives
    assert levels[0] == pytest.approx(base.white_level)  # coarse meshes: the measured thresholds stand
    # σ_w / b scaling: halving h (b = (h κ)² h ΔH) below the reference multiplies the level by 8
    half = _estimate(REFERENCE_BIAS_SCALE / 2).patch_level
    assert half == pytest.approx(8 * base.white_level)
    # a curvature that varies less (ΔH smaller at the same κ) is smoothed less by a patch: larger patch
    assert _estimate(0.04, 0.004).patch_level == pytest.approx(10 * _estimate(0.04).patch_level)
    assert noise_patch(_estimate(0.1, 0.0).patch_level) == "ring4"  # constant H: no bias at all
    ranks = [_rank(noise_patch(w)) for w in levels]
    assert ranks == sorted(ranks) and ranks[0] == _rank("ring2") and ranks[-1] == _rank("ring4")
    # a clean mesh stays clean at any resolution, and without a scale the rule is σ_w's alone
    assert NoiseEstimate(0.01, 0.5, 0.6, float("nan"), 0.001, 0.001).patch_level == 0.0
    assert NoiseEstimate(0.004, 0.5, -0.55, 1.05).patch_level == pytest.approx(base.white_level)
    assert default_treatment(_estimate(0.01)).patch == "ring4"


def test_the_curvature_scale_is_invariant_under_rigid_motion_and_scaling():
    m, _ = S.marching_cubes_mesh(S.ellipsoid(), S.marching_cubes_resolution(S.ellipsoid(), 5000), project=False)
    n = noise_estimate(m)
    R = np.linalg.qr(np.random.default_rng(3).standard_normal((3, 3)))[0]
    moved = TriMesh(3.0 * m.vertices @ R.T + np.array([1.0, -2.0, 5.0]), m.faces)
    n2 = noise_estimate(moved)
    assert np.isfinite(n.curvature_scale) and n.curvature_scale > 0
    assert n2.curvature_scale == pytest.approx(n.curvature_scale, rel=1e-6)
    assert n2.curvature_variation == pytest.approx(n.curvature_variation, rel=1e-6)
    assert n2.patch_level == pytest.approx(n.patch_level, rel=1e-6)


def test_the_chosen_ring_grows_under_refinement_on_a_raw_marching_cubes_mesh():
    """The raw marching-cubes torus: σ_w halves with h, yet the 2-ring of the coarse mesh grows to the
    3-ring on the fine one, where the 2-ring's H error is twice the 3-ring's (docs/noise-rule.md)."""
    surf = S.torus()
    out = []
    for faces in (5000, 80000):
        m, _ = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, faces), project=False)
        n = noise_estimate(m)
        out.append((n, default_treatment(n).patch))
    (coarse, p_coarse), (fine, p_fine) = out
    assert fine.white_level < coarse.white_level  # σ_w alone would give the fine mesh a smaller patch
    assert noise_patch(fine.white_level) == "ring2"
    assert fine.curvature_scale < 0.3 * coarse.curvature_scale  # h κ falls with h
    assert fine.bias_scale < 0.03 * coarse.bias_scale  # b like h³
    assert p_coarse == "ring2" and _rank(p_fine) > _rank(p_coarse)


def test_a_sphere_has_no_curvature_variation():
    """Constant H: a patch of any size is unbiased, so white noise gets the largest patch at once."""
    m, _ = S.marching_cubes_mesh(S.sphere(), S.marching_cubes_resolution(S.sphere(), 5000), project=False)
    n = noise_estimate(m)
    assert n.curvature_scale == pytest.approx(m.mean_edge_length, rel=0.05)  # the unit sphere: h κ = h
    assert n.curvature_variation < 0.02 * n.curvature_scale
    assert noise_patch(n.white_level) == "ring2" and default_treatment(n).patch == "ring4"


@pytest.mark.parametrize("sigma", [0.1, 0.3])
@pytest.mark.parametrize("name", ["icosphere", "irregular torus", "marching-cubes ellipsoid"])
def test_a_noisy_mesh_keeps_its_ring_and_its_curvature_scale(name, sigma):
    """Noise does not inflate the 48-neighbour fit's κ much (at most 50 % here, where the 24-neighbour
    fit's grows 1.5-2.5×), and whatever it does, white noise keeps the patch σ_w gives it."""
    make = {"icosphere": lambda: S.icosphere_mesh(4), "irregular torus": lambda: S.irregular_torus_mesh(3000),
            "marching-cubes ellipsoid": lambda: S.marching_cubes_mesh(
                S.ellipsoid(), S.marching_cubes_resolution(S.ellipsoid(), 20000))[0]}[name]
    clean = make()
    m, _ = add_noise(clean, vertex_sigma=sigma, seed=1)
    n = noise_estimate(m)
    assert noise_patch(n.patch_level) == noise_patch(n.white_level) == "ring4"
    assert default_treatment(n).patch == "ring4"
    # κ of the noisy mesh against the clean one's at the same (noisy) edge length
    kappa = n.curvature_scale / m.mean_edge_length
    clean_fit = noise_estimate(add_noise(clean, vertex_sigma=0.01, seed=1)[0])
    kappa0 = clean_fit.curvature_scale / clean.mean_edge_length
    assert 0.95 < kappa / kappa0 < 1.5


def test_the_noise_decision_does_not_depend_on_the_order_of_the_vertices():
    """The scale test's sample is picked by the vertices' coordinates, not their indices: a noisy mesh
    and its reordered copy get the same estimate to round-off (with a sample by index the scale ratio
    moved by ~0.5 %), and the sample is a spread-out part of the mesh, not a block of it."""
    from congviz.core.policy import SCALE_TEST_SAMPLE, scale_test_sample

    mesh, _ = add_noise(S.irregular_ellipsoid_mesh(12000, seed=3), 0.1, 0.0, seed=4)
    perm = np.random.default_rng(5).permutation(mesh.n_vertices)
    shuffled = TriMesh(mesh.vertices[perm], np.argsort(perm)[mesh.faces])
    a, b = noise_estimate(mesh), noise_estimate(shuffled)
    assert mesh.n_vertices > SCALE_TEST_SAMPLE and np.isfinite(a.scale_ratio)
    for field in ("level", "ratio", "correlation", "scale_ratio", "curvature_scale", "curvature_variation"):
        assert getattr(b, field) == pytest.approx(getattr(a, field), rel=1e-9, abs=1e-12), field
    sample = scale_test_sample(mesh.vertices, SCALE_TEST_SAMPLE)
    assert sample.size == SCALE_TEST_SAMPLE and np.all(np.diff(sample) > 0)
    assert np.array_equal(np.sort(perm[scale_test_sample(shuffled.vertices, SCALE_TEST_SAMPLE)]), sample)
    # spread over the surface: every octant around the centre holds about its share
    octant = ((mesh.vertices[sample] - mesh.vertices.mean(axis=0)) > 0) @ np.array([1, 2, 4])
    assert np.bincount(octant, minlength=8).min() > 0.6 * SCALE_TEST_SAMPLE / 8
    assert np.array_equal(scale_test_sample(mesh.vertices[:100], SCALE_TEST_SAMPLE), np.arange(100))
