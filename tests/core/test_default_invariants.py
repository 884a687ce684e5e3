"""The default run's safety on meshes it was not tuned on: every real model in the repository, a
clean marching-cubes mesh of an analytic surface, and generated meshes of the kinds users open
(coarse grids and random points, CAD-like shapes, many small parts).

On every mesh, default settings: no optimised normal turns by more than 90° from its initial normal
(a flip is a wrong normal, not a trade-off), the Gauss-Newton run converges before the iteration cap,
and every face of non-zero area has finite H, K, k1 and k2, or the run's warnings say how many do not.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.analysis import analyze
from congviz.core.io import load_mesh
from congviz.core.noise import add_noise

ASSETS = Path(__file__).resolve().parents[2] / "assets"
REAL = [ASSETS / "bunny.obj"] + sorted((ASSETS / "real").glob("*.obj")) + sorted((ASSETS / "corpus").glob("*.obj"))

def _noisy_asset(name: str, sigma: float):
    path = next(p for p in REAL if p.name == name)
    return add_noise(load_mesh(path)[0], vertex_sigma=sigma, seed=1)[0]


def _marching_cubes(surf, faces):
    return S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, faces))[0]


#: Generated meshes: name → builder (as in benchmarks/make_corpus.py).
GENERATED = {
    "marching-cubes blobby 8k": lambda: _marching_cubes(S.blobby(), 8000),
    "marching-cubes torus 5k": lambda: _marching_cubes(S.torus(), 5000),
    "marching-cubes torus 5k, vertices unprojected": lambda: S.marching_cubes_mesh(
        S.torus(), S.marching_cubes_resolution(S.torus(), 5000), project=False)[0],
    "coarse torus grid 16x8": lambda: S.torus_mesh(16, 8),
    "coarse random torus 150 points": lambda: S.irregular_torus_mesh(150, seed=150),
    "coarse random ellipsoid 150 points": lambda: S.irregular_ellipsoid_mesh(150, seed=150),
    "CAD-like voxel union": lambda: S.voxel_union(S.BRACKET_CELLS),
    "CAD-like capped cylinder": S.capped_cylinder,
    "15 small parts": S.small_parts,
    # white vertex noise, where the weak proximity lets normality turn normals (the turn guard's work)
    "noisy spot 0.1": lambda: _noisy_asset("spot.obj", 0.1),
    "noisy irregular torus 0.3": lambda: add_noise(S.irregular_torus_mesh(1500, seed=2), vertex_sigma=0.3, seed=4)[0],
}
CASES = [p.name for p in REAL] + list(GENERATED)

_RESULTS: dict[str, object] = {}


def _default_run(case: str):
    """The default analysis of a case, computed once for the three tests."""
    if case not in _RESULTS:
        source = GENERATED[case]() if case in GENERATED else next(p for p in REAL if p.name == case)
        _RESULTS[case] = analyze(source)
    return _RESULTS[case]


def test_the_cases_cover_the_real_models():
    names = {p.name for p in REAL}
    assert {"bunny.obj", "spot.obj", "fandisk.obj", "teapot.obj", "suzanne.obj", "beetle-alt.obj"} <= names
    assert len(names) >= 9


@pytest.mark.parametrize("case", CASES)
def test_no_optimised_normal_turns_more_than_90_degrees(case):
    r = _default_run(case)
    turn = r.normal_turn
    assert np.isfinite(turn).all(), f"{case}: {int((~np.isfinite(turn)).sum())} normals not finite"
    over = int((turn > 90.0).sum())
    assert over == 0, f"{case}: {over} of {turn.size} normals turned > 90° (max {turn.max():.1f}°)"


@pytest.mark.parametrize("case", CASES)
def test_the_default_run_converges_before_the_cap(case):
    r = _default_run(case)
    assert r.converged, f"{case}: not converged after {r.iterations} iterations (cap {r.settings.max_iterations})"
    assert not any("iteration cap" in w for w in r.warnings), f"{case}: {r.warnings}"
    # one solve (the turn limit is a constraint of that solve, not a second one)
    assert r.iterations < r.settings.max_iterations, f"{case}: {r.iterations} iterations, at the cap"


@pytest.mark.parametrize("case", CASES)
def test_every_face_of_nonzero_area_has_finite_curvatures_or_a_warning_counts_them(case):
    r = _default_run(case)
    finite = np.isfinite(r.H) & np.isfinite(r.K) & np.isfinite(r.k1) & np.isfinite(r.k2)
    bad = int((~finite & (r.mesh.face_areas > 0)).sum())
    if bad:
        said = [w for w in r.warnings if re.search(rf"(?<![\d.]){bad}(?![\d.])", w)
                and re.search(r"finite|NaN|undefined", w, re.IGNORECASE)]
        assert said, f"{case}: {bad} faces of non-zero area without finite H, K, k1, k2, and no warning counts them"


@pytest.mark.parametrize("name, build", [("regular torus grid", lambda: S.torus_mesh(48, 24)),
                                         ("icosphere", lambda: S.icosphere_mesh(3))])
def test_the_default_run_does_not_depend_on_the_order_of_the_vertices(name, build):
    """On grids many vertices are equally near a vertex; the jet fit takes all that are as near as its
    24th neighbour, so the same mesh stored in another vertex order has the same curvatures (to the
    solver's tolerance; a k-d tree's choice among the tied ones moved H by 5e-4 - 2e-3 of its range)."""
    from congviz.core.mesh import TriMesh

    mesh = build()
    perm = np.random.default_rng(0).permutation(mesh.n_vertices)
    shuffled = TriMesh(mesh.vertices[perm], np.argsort(perm)[mesh.faces])
    a, b = analyze(mesh).curvatures, analyze(shuffled).curvatures
    scale = np.nanmax(np.abs(a.H))
    np.testing.assert_allclose(b.H, a.H, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(b.K, a.K, rtol=0, atol=1e-6 * scale**2)
