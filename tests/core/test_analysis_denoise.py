"""``--denoise`` on models with features a few edges wide: the faired normals leave the moved surface,
and the congruence is re-estimated from the moved vertices (analysis.FAIRED_NORMALS_MAX_DEVIATION)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import spearmanr

import congviz.core.moving as moving
from congviz.core import surfaces as S
from congviz.core.analysis import FAIRED_NORMALS_MAX_DEVIATION, analyze, denoise_settings, faired_normals_deviation
from congviz.core.estimators import estimate_face_curvatures
from congviz.core.io import load_mesh
from congviz.core.mesh import TriMesh

ASSETS = Path(__file__).resolve().parents[2] / "assets"


def _tilted(normals: np.ndarray, degrees: float) -> np.ndarray:
    """Every normal turned by ``degrees`` towards a tangent direction."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = np.cross(normals, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    a = np.radians(degrees)
    return np.cos(a) * normals + np.sin(a) * t


@pytest.mark.parametrize("tilt, refit", [(3.0, False), (20.0, True)])
def test_faired_normals_far_from_the_moved_surface_are_re_estimated(monkeypatch, tilt, refit):
    """A moving-vertex result whose normals are ``tilt`` degrees off the moved surface: kept below the
    tolerance, replaced above it by the default congruence of the moved mesh (its jet normals, μ rule,
    patch), with a warning that says so."""
    mesh = S.icosphere_mesh(3)
    shift = 1.0 + 0.01 * np.sin(5 * mesh.vertices[:, 0])
    moved_vertices = mesh.vertices * shift[:, None]
    real = moving.optimize_mesh_and_normals

    def fake(m, e0, **kw):
        rep = real(m, e0, **{**kw, "max_iterations": 0})
        moved = TriMesh(moved_vertices, m.faces)
        return replace(rep, vertices=moved_vertices, normals=_tilted(moved.area_weighted_normals, tilt))

    monkeypatch.setattr(moving, "optimize_mesh_and_normals", fake)
    r = analyze(mesh, denoise_settings())
    moved = TriMesh(moved_vertices, mesh.faces)
    assert faired_normals_deviation(moved, _tilted(moved.area_weighted_normals, tilt)) == pytest.approx(tilt, abs=0.01)
    assert np.allclose(r.mesh.vertices, moved_vertices)
    notes = [w for w in r.warnings if "left the surface" in w]
    if not refit:
        assert tilt < FAIRED_NORMALS_MAX_DEVIATION and not notes and np.isnan(r.regularization)
        np.testing.assert_allclose(r.normals, _tilted(moved.area_weighted_normals, tilt))
        return
    assert len(notes) == 1 and "jet-fit normals" in notes[0]
    ref = analyze(moved)  # the default run on the moved mesh
    np.testing.assert_allclose(r.normals, ref.normals, atol=1e-12)
    np.testing.assert_allclose(r.H, ref.H, rtol=1e-9, atol=1e-12)
    assert r.patch == ref.patch and r.regularization == ref.regularization
    assert faired_normals_deviation(r.mesh, r.normals) < 1.0


@pytest.mark.slow
def test_denoise_on_a_noisy_real_model_tracks_the_clean_model():
    """spot with vertex noise of 0.1 edge lengths: the faired normals are ~17° off the moved surface
    (the ears and horns are a few edges wide), so the congruence is re-estimated; its H then ranks the
    faces like the clean model's jet fit (measured ρ 0.962, the faired congruence's own 0.373) and
    better than the default run on the noisy mesh (0.902)."""
    clean, _ = load_mesh(ASSETS / "real" / "spot.obj")
    ref = estimate_face_curvatures(clean, "jet").H
    rng = np.random.default_rng(1)
    noisy = TriMesh(clean.vertices + 0.1 * clean.mean_edge_length * rng.standard_normal(clean.vertices.shape),
                    clean.faces, name="spot")
    dn = analyze(noisy, denoise_settings())
    d = analyze(noisy)
    assert any("left the surface" in w for w in dn.warnings)
    rho_dn = spearmanr(dn.H, ref, nan_policy="omit")[0]
    rho_d = spearmanr(d.H, ref, nan_policy="omit")[0]
    print(f"spot 0.1: --denoise ρ {rho_dn:.3f}, default ρ {rho_d:.3f}")
    assert rho_dn >= 0.93 and rho_dn > rho_d
    assert faired_normals_deviation(dn.mesh, dn.normals) < 5.0
    assert not any("unreliable" in w for w in dn.warnings)


@pytest.mark.parametrize("denoise", [True, False])
def test_denoise_passes_its_stops_to_the_optimiser(monkeypatch, denoise):
    """``--denoise`` (faired normals) ends the optimisation once the vertices settled with the normals
    beyond the deviation it re-estimates, and ends its first solve by the step tolerance; a
    moving-vertex run with the paper's weights keeps every step."""
    seen = {}
    real = moving.optimize_mesh_and_normals

    def spy(m, e0, **kw):
        seen.update(kw)
        return real(m, e0, **kw)

    monkeypatch.setattr(moving, "optimize_mesh_and_normals", spy)
    mesh = S.icosphere_mesh(2)
    analyze(mesh, denoise_settings() if denoise else None, **({} if denoise else {"move_vertices": True}))
    if denoise:
        assert seen["normals_deviation_stop"] == FAIRED_NORMALS_MAX_DEVIATION
        assert seen["step_tolerance"] == moving.DENOISE_STEP_TOLERANCE > 0.0
    else:
        assert seen["normals_deviation_stop"] is None and seen["step_tolerance"] == 0.0
