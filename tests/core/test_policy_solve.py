"""How the default run solves under noise: the inexact-Newton forcing of the noisy treatment
(docs/noise-rule.md, "The solve under noise").

Where the rule's μ is below 1 the later Gauss-Newton steps solve their CG systems to a tenth of
their own gradient: the outer iteration converges only linearly there, so tighter inner solves buy
no accuracy. On clean meshes, with the user's μ and for the paper's exact normality nothing changes.
"""

from __future__ import annotations

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.noise import add_noise
from congviz.core.normals import vertex_normals
from congviz.core.optimize import optimize_normals
from congviz.core.policy import (
    NOISY_FORCING,
    NOISY_SOLVER_RTOL,
    TURN_GUARD_DEGREES,
    NoiseEstimate,
    default_treatment,
    turn_angles,
)

#: white noise of 0.1 mean edge lengths as the noise estimate reads it (σ_w ≈ 0.1: μ = 1e-3)
WHITE = NoiseEstimate(level=0.1, ratio=0.5, correlation=-0.55, scale_ratio=1.05)
#: a clean mesh: positive neighbour correlation, σ_w = 0 (μ = 100)
CLEAN = NoiseEstimate(level=0.02, ratio=0.3, correlation=0.6)


def test_the_noisy_treatment_solves_inexactly():
    t = default_treatment(WHITE)
    assert t.regularization < 1.0
    assert t.forcing == NOISY_FORCING and t.solver_rtol == NOISY_SOLVER_RTOL


@pytest.mark.parametrize("kw", [dict(), dict(regularization=1e-3), dict(exact_normality=True)],
                         ids=["clean", "given-mu", "exact"])
def test_clean_meshes_given_mu_and_exact_normality_keep_the_absolute_rule(kw):
    t = default_treatment(WHITE if kw else CLEAN, **kw)
    assert t.forcing is None and t.solver_rtol == 1e-5


@pytest.fixture(scope="module")
def noisy_torus_solves():
    """A 3k-face irregular torus under vertex noise of 0.1 mean edge lengths, solved as the default
    run does (μ = 1e-3, free boundary, turn limit), with and without the forcing, and tightly."""
    m = add_noise(S.irregular_torus_mesh(1500, seed=2), vertex_sigma=0.1, seed=4)[0]
    e0 = vertex_normals(m, "jet")
    kw = dict(regularization=1e-3, max_turn=TURN_GUARD_DEGREES, free_boundary=True)
    absolute = optimize_normals(m.vertices, m.faces, e0, solver_rtol=NOISY_SOLVER_RTOL, **kw)
    forced = optimize_normals(m.vertices, m.faces, e0, solver_rtol=NOISY_SOLVER_RTOL, forcing=NOISY_FORCING, **kw)
    tight = optimize_normals(m.vertices, m.faces, e0, solver_rtol=1e-10, gradient_tolerance=1e-10,
                             max_iterations=300, **kw)
    return e0, absolute, forced, tight


def _phi(rep, e0, mu=1e-3):
    return rep.c + mu * float(np.sum((rep.normals - e0) ** 2))


def test_the_forcing_saves_cg_work(noisy_torus_solves):
    _, absolute, forced, tight = noisy_torus_solves
    assert tight.converged and absolute.converged and forced.converged
    assert forced.cg_iterations < 0.8 * absolute.cg_iterations


def test_the_forcing_ends_next_to_the_minimiser(noisy_torus_solves):
    e0, absolute, forced, tight = noisy_torus_solves
    # the normals carry noise of degrees; both runs end within a tenth of a degree (RMS) of the minimiser
    for rep in (absolute, forced):
        d = turn_angles(tight.normals, rep.normals)
        assert np.sqrt(np.mean(d**2)) < 0.1 and d.max() < 1.0
        # and Φ within 3e-4 (relative) of its minimum
        assert 0.0 <= _phi(rep, e0) - _phi(tight, e0) < 3e-4 * _phi(tight, e0)


def _solve_tolerances(monkeypatch, mesh, e0, **kw):
    """The ``rtol`` of every CG solve of :func:`optimize_normals`, in order."""
    import congviz.core.optimize as O

    seen = []
    cg = O.conjugate_gradients

    def recording(*args, **kwargs):
        seen.append(kwargs["rtol"])
        return cg(*args, **kwargs)

    monkeypatch.setattr(O, "conjugate_gradients", recording)
    rep = optimize_normals(mesh.vertices, mesh.faces, e0, **kw)
    return rep, seen


def test_the_forcing_ends_at_the_first_badly_predicted_step(monkeypatch):
    # heavy noise: the first steps turn normals far, the model mispredicts one and the damping turns on;
    # from then on the solves are absolute again (the flat directions left are what CG resolves last)
    m = add_noise(S.irregular_torus_mesh(1500, seed=2), vertex_sigma=0.3, seed=4)[0]
    e0 = vertex_normals(m, "jet")
    rep, rtols = _solve_tolerances(monkeypatch, m, e0, regularization=1e-3, max_turn=TURN_GUARD_DEGREES,
                                   free_boundary=True, solver_rtol=NOISY_SOLVER_RTOL, forcing=NOISY_FORCING)
    assert rtols[0] == NOISY_SOLVER_RTOL
    later = rtols[1:]
    assert NOISY_FORCING in later and NOISY_SOLVER_RTOL in later
    first_absolute = later.index(NOISY_SOLVER_RTOL)
    assert all(r == NOISY_FORCING for r in later[:first_absolute])
    assert all(r == NOISY_SOLVER_RTOL for r in later[first_absolute:])


def test_without_damping_every_later_solve_is_forced(monkeypatch, noisy_torus_solves):
    e0 = noisy_torus_solves[0]
    m = add_noise(S.irregular_torus_mesh(1500, seed=2), vertex_sigma=0.1, seed=4)[0]
    _, rtols = _solve_tolerances(monkeypatch, m, e0, regularization=1e-3, max_turn=TURN_GUARD_DEGREES,
                                 free_boundary=True, solver_rtol=NOISY_SOLVER_RTOL, forcing=NOISY_FORCING)
    assert len(rtols) > 2 and all(r == NOISY_FORCING for r in rtols[1:])
