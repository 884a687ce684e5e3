"""The turn guard under heavy white noise: the default run converges in one solve before the
iteration cap and no optimised normal turns by more than 90° (docs/noise-rule.md, "Safety").

At σ = 0.3 mean edge lengths the noise rule gives the weakest pull (μ = 1e-3): normality alone then
decides most normals, and would turn many of them over. The limit of 89° is a constraint of the
minimisation (projected Gauss-Newton), so the objective never changes under the iteration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.analysis import analyze
from congviz.core.io import load_mesh
from congviz.core.noise import add_noise
from congviz.core.normals import vertex_normals
from congviz.core.optimize import CAP_NEAR_DEGREES, optimize_normals
from congviz.core.policy import NOISY_REGULARIZATION, TURN_GUARD_DEGREES, turn_angles

SPOT = Path(__file__).resolve().parents[2] / "assets" / "real" / "spot.obj"


@pytest.fixture(scope="module")
def heavy_spot():
    """The default run on a real model (5.9k faces) under vertex noise of 0.3 mean edge lengths."""
    return analyze(add_noise(load_mesh(SPOT)[0], vertex_sigma=0.3, seed=1)[0])


def test_heavy_noise_gets_the_weakest_pull(heavy_spot):
    assert heavy_spot.regularization == pytest.approx(NOISY_REGULARIZATION)


def test_heavy_noise_converges_before_the_cap(heavy_spot):
    r = heavy_spot
    assert r.converged, f"not converged after {r.iterations} Gauss-Newton steps"
    assert r.iterations < r.settings.max_iterations  # one solve, within the cap of one
    assert not any("iteration cap" in w for w in r.warnings)


def test_heavy_noise_flips_no_normal_and_the_limit_holds_some(heavy_spot):
    r = heavy_spot
    turn = r.normal_turn
    assert np.isfinite(turn).all()
    assert turn.max() <= TURN_GUARD_DEGREES + 1e-6
    assert r.n_flipped == 0 and not any("flipped" in w for w in r.warnings)
    # the limit did work: normals end on it (normality alone turns them over, next test)
    assert r.guarded_vertices > 0
    assert np.count_nonzero(turn > TURN_GUARD_DEGREES - CAP_NEAR_DEGREES - 1e-9) <= r.guarded_vertices


@pytest.fixture(scope="module")
def noisy_torus():
    m = add_noise(S.irregular_torus_mesh(1500, seed=2), vertex_sigma=0.3, seed=4)[0]
    return m, vertex_normals(m, "jet")


def test_the_turn_limit_is_a_constraint_not_a_reweighting(noisy_torus):
    m, e0 = noisy_torus
    free = optimize_normals(m.vertices, m.faces, e0, regularization=1e-3)
    limited = optimize_normals(m.vertices, m.faces, e0, regularization=1e-3, max_turn=60.0)
    assert turn_angles(e0, free.normals).max() > 90.0  # without it normality turns normals over
    turn = turn_angles(e0, limited.normals)
    assert turn.max() <= 60.0 + 1e-6
    assert limited.converged and limited.iterations < 30
    # the held normals sit at the limit, not pulled back to their estimates (the proximity is unchanged)
    held = limited.held
    assert held.any() and np.all(turn[held] >= 60.0 - CAP_NEAR_DEGREES - 1e-9)
    assert limited.regularization == pytest.approx(1e-3)


def test_without_a_limit_no_normal_is_held(noisy_torus):
    m, e0 = noisy_torus
    assert optimize_normals(m.vertices, m.faces, e0, regularization=1e-3, max_iterations=3).held is None
